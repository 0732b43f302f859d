//! Sagittal joint angles from the session's marker mapping (docs/conventions.md).
//!
//! All angles are in the lab's sagittal plane (x forward, y up), in radians, flexion positive.
//! Segment angles are measured from the downward vertical, positive when the distal end is
//! ahead (+x) of the proximal end:
//!
//! - hip flexion `= φ_thigh` (hip → knee; relative to the lab vertical, since one marker per side
//!   cannot give the pelvis's sagittal tilt);
//! - knee flexion `= φ_thigh − φ_shank` (shank = knee → ankle);
//! - ankle dorsiflexion `= ψ_foot − φ_shank`, where ψ_foot is the heel → toe line's pitch (toe
//!   up positive). Without a static trial this includes the markers' constant offset.

use gaitlab_ingest::session::MarkerMapping;
use gaitlab_ingest::trial::{MarkerSet, TimeBase};
use serde::Serialize;
use std::f64::consts::PI;

/// The landmark trajectories of one side, lab frame, m; NaN in gaps.
#[derive(Clone, Debug, PartialEq)]
pub struct Landmarks {
    pub time: TimeBase,
    pub pelvis: Vec<[f64; 3]>,
    pub hip: Vec<[f64; 3]>,
    pub knee: Vec<[f64; 3]>,
    pub ankle: Vec<[f64; 3]>,
    pub heel: Vec<[f64; 3]>,
    pub toe: Vec<[f64; 3]>,
}

/// A label the mapping names but the marker set does not have.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("marker \"{label}\" (the {landmark} in lab.markers) is not in the trial's markers")]
pub struct MissingMarker {
    pub landmark: &'static str,
    pub label: String,
}

impl Landmarks {
    pub fn from_markers(
        markers: &MarkerSet,
        mapping: &MarkerMapping,
    ) -> Result<Landmarks, MissingMarker> {
        let get = |landmark: &'static str, label: &str| {
            markers
                .index_of(label)
                .map(|i| markers.positions_m[i].clone())
                .ok_or(MissingMarker {
                    landmark,
                    label: label.to_string(),
                })
        };
        Ok(Landmarks {
            time: markers.time,
            pelvis: get("pelvis", &mapping.pelvis)?,
            hip: get("hip", &mapping.hip)?,
            knee: get("knee", &mapping.knee)?,
            ankle: get("ankle", &mapping.ankle)?,
            heel: get("heel", &mapping.heel)?,
            toe: get("toe", &mapping.toe)?,
        })
    }

    pub fn frames(&self) -> usize {
        self.hip.len()
    }
}

/// Angle of the segment from `proximal` to `distal` from the downward vertical, positive
/// when the distal end is ahead (+x).
pub fn segment_angle(proximal: [f64; 3], distal: [f64; 3]) -> f64 {
    (distal[0] - proximal[0]).atan2(proximal[1] - distal[1])
}

/// Wraps an angle difference into (−π, π].
fn wrap(a: f64) -> f64 {
    let mut a = a % (2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

/// Joint angles of one side at every marker frame, rad; NaN where a marker is missing.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointAngles {
    pub hip_flexion_rad: Vec<f64>,
    pub knee_flexion_rad: Vec<f64>,
    pub ankle_dorsiflexion_rad: Vec<f64>,
}

pub fn joint_angles(l: &Landmarks) -> JointAngles {
    let n = l.frames();
    let mut a = JointAngles {
        hip_flexion_rad: Vec::with_capacity(n),
        knee_flexion_rad: Vec::with_capacity(n),
        ankle_dorsiflexion_rad: Vec::with_capacity(n),
    };
    for i in 0..n {
        let thigh = segment_angle(l.hip[i], l.knee[i]);
        let shank = segment_angle(l.knee[i], l.ankle[i]);
        let foot = (l.toe[i][1] - l.heel[i][1]).atan2(l.toe[i][0] - l.heel[i][0]);
        a.hip_flexion_rad.push(thigh);
        a.knee_flexion_rad.push(wrap(thigh - shank));
        a.ankle_dorsiflexion_rad.push(wrap(foot - shank));
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deg(x: f64) -> f64 {
        x.to_radians()
    }

    #[test]
    fn hand_built_pose_gives_its_angles() {
        // Thigh 30° forward of vertical, shank 20° behind vertical (knee 50°), foot pitched 10°
        // toe-up: ankle = 10° − (−20°) = 30° dorsiflexion.
        let hip = [0.0, 0.9, 0.1];
        let knee = [
            hip[0] + 0.45 * deg(30.0).sin(),
            hip[1] - 0.45 * deg(30.0).cos(),
            0.1,
        ];
        let ankle = [
            knee[0] + 0.42 * deg(-20.0).sin(),
            knee[1] - 0.42 * deg(-20.0).cos(),
            0.1,
        ];
        let heel = [ankle[0] - 0.05, ankle[1] - 0.06, 0.1];
        let toe = [
            heel[0] + 0.2 * deg(10.0).cos(),
            heel[1] + 0.2 * deg(10.0).sin(),
            0.1,
        ];
        let l = Landmarks {
            time: TimeBase {
                rate_hz: 100.0,
                first_time_s: 0.0,
            },
            pelvis: vec![hip],
            hip: vec![hip],
            knee: vec![knee],
            ankle: vec![ankle],
            heel: vec![heel],
            toe: vec![toe],
        };
        let a = joint_angles(&l);
        assert!((a.hip_flexion_rad[0] - deg(30.0)).abs() < 1e-12);
        assert!((a.knee_flexion_rad[0] - deg(50.0)).abs() < 1e-12);
        assert!((a.ankle_dorsiflexion_rad[0] - deg(30.0)).abs() < 1e-12);
    }

    #[test]
    fn hip_extension_and_knee_hyperextension_are_negative() {
        let hip = [0.0, 1.0, 0.0];
        let knee = [-0.1, 0.55, 0.0];
        // The ankle 0.026 m behind the knee: the shank leans back less than the thigh.
        let ankle = [-0.1 + 0.3 * deg(-5.0).sin(), 0.1, 0.0];
        assert!(segment_angle(hip, knee) < 0.0);
        let thigh = segment_angle(hip, knee);
        let shank = segment_angle(knee, ankle);
        assert!(
            wrap(thigh - shank) < 0.0,
            "shank ahead of thigh line = hyperextension"
        );
        assert_eq!(wrap(3.0 * PI), PI);
    }
}
