//! Sessions synthesised from the walking model (the subject-fit round trip): a gait of
//! the thesis's biped (gait.json: model, coordination patterns, fixed point) walked on a
//! treadmill and recorded as a lab would — two belt plates at 2000 Hz and twelve markers at
//! 100 Hz in one C3D — with the gait itself and the simulator's own metrics beside it, so that
//! `process` (and later `fit`) can be checked against numbers known exactly.
//!
//! The plates' geometry and the rates come with the spec (`gaitlab sample-data --from-gait`
//! passes the bundled sessions' belt plates), so this crate needs no sample-data code.
//!
//! Conventions (docs/sample-data.md, "Model sessions"):
//! - lab frame x forward, y up, z right (identity axes); the treadmill carries the ground
//!   backwards at the gait's mean speed, so lab x = model x − v·t − x_hip(0);
//! - the assisted leg is the side that is not the push-off side; the feet walk at
//!   z = ∓[`FOOT_Z_M`] on the left and right belt plates;
//! - markers: `HJC` at the hip point, `KNE` at the knee (of a SLIP leg: where a thigh and
//!   shank spanning its hip–foot distance put it, bent forward), `ANK` at the
//!   model's point foot, `HEE`/`TOE` a level foot [`HEEL_BEHIND_M`] behind and [`TOE_AHEAD_M`]
//!   ahead of it, `ASI` [`ASIS_ABOVE_M`] above the hip; no noise, no gaps;
//! - plates: each foot's ground reaction (the simulator's, force on the body) at its point
//!   foot as the CoP, no free moment, no noise, no offset.

use crate::biped::{Dynamics, PhaseName, RunOptions, Sample, Simulator};
use crate::gait::Gait;
use gaitlab_ingest::forceplate::channels_from_lab;
use gaitlab_ingest::frame::AxisMap;
use gaitlab_ingest::session::{
    BeltSpeed, FORMAT_VERSION, Lab, MarkerMapping, PlateConfig, SegmentLengths, SessionConfig,
    Subject, TrialConfig, TrialMode,
};
use gaitlab_ingest::trial::{ForcePlate, MarkerSet, Side, TimeBase, Trial};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Lateral position of each foot's line of progression [m] (left −, right +).
pub const FOOT_Z_M: f64 = 0.1;
/// The heel marker behind the point foot [m].
pub const HEEL_BEHIND_M: f64 = 0.05;
/// The toe marker ahead of the point foot [m].
pub const TOE_AHEAD_M: f64 = 0.15;
/// Height of both foot markers above the point foot [m].
pub const FOOT_MARKER_HEIGHT_M: f64 = 0.02;
/// The pelvis (ASIS) marker above the hip point [m].
pub const ASIS_ABOVE_M: f64 = 0.08;
/// Largest drift of the simulated walk from its own fixed point over the trial (the gait must
/// be periodic, not only a start state) [section-state units].
pub const MAX_SECTION_DRIFT: f64 = 1e-6;

/// What to synthesise.
#[derive(Clone, Debug)]
pub struct ModelSessionSpec {
    pub id: String,
    pub gait: Gait,
    /// The push-off side; the model's unassisted leg walks there.
    pub pushoff_side: Side,
    /// Body height written to session.toml [m] (the model has none; the scaling tables relate
    /// it to the leg length).
    pub height_m: f64,
    /// Trial length [s].
    pub duration_s: f64,
    /// The left and right belt plates (geometry; their channels and clock are replaced).
    pub plates: [ForcePlate; 2],
    /// Plate sampling rate [Hz]; the simulator samples on this clock.
    pub plate_rate_hz: f64,
    /// Markers are recorded every this many plate samples.
    pub plate_samples_per_frame: usize,
}

/// The numbers the session was made with: the gait's own metrics (docs/outputs.md, gait.json).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelTruth {
    pub id: String,
    pub assisted_side: Side,
    pub belt_speed_m_s: f64,
    pub speed_m_s: f64,
    pub cadence_steps_min: f64,
    pub step_length_m: f64,
    pub step_length_assisted_m: f64,
    pub step_length_unassisted_m: f64,
    pub stance_pct: f64,
    pub stance_pct_assisted: f64,
    pub stance_pct_unassisted: f64,
    pub peak_hip_deg: f64,
    pub peak_knee_deg: f64,
    pub cycle_time_s: f64,
    /// Largest |section − fixed point| over the simulated cycles.
    pub section_drift: f64,
}

/// Why a model session could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ModelSessionError {
    #[error("the gait does not walk {duration_s} s: {failure}")]
    Walk { duration_s: f64, failure: String },
    #[error(
        "the gait drifts {drift:.1e} from its fixed point within the trial (more than {MAX_SECTION_DRIFT:.0e}): it is not periodic"
    )]
    Drift { drift: f64 },
    #[error("the simulator's samples miss plate sample {index} (t = {t_s} s)")]
    Samples { index: usize, t_s: f64 },
    #[error("{}: {source}", .path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("session.toml: {0}")]
    Toml(#[from] toml::ser::Error),
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
}

/// Marker labels, per side prefix L/R.
const LANDMARKS: [(&str, &str); 6] = [
    ("pelvis", "ASI"),
    ("hip", "HJC"),
    ("knee", "KNE"),
    ("ankle", "ANK"),
    ("heel", "HEE"),
    ("toe", "TOE"),
];

fn label(side: Side, short: &str) -> String {
    let p = match side {
        Side::Left => "L",
        Side::Right => "R",
    };
    format!("{p}{short}")
}

/// One leg's landmarks in the model's sagittal plane (x, y): hip, knee, point foot.
fn leg_points(s: &Sample, assisted: bool, thigh_m: f64, shank_m: f64) -> [[f64; 2]; 3] {
    let hip = [s.x_hip_m, s.y_hip_m];
    // a leg's φ is measured from the upward vertical at its distal end, so the distal end is
    // hip − length·(sin φ, cos φ)
    let down = |p: [f64; 2], len: f64, phi: f64| [p[0] - len * phi.sin(), p[1] - len * phi.cos()];
    if assisted && s.phase == PhaseName::AS {
        let knee = down(hip, thigh_m, s.phi_thigh_rad);
        let foot = down(knee, shank_m, s.phi_shank_rad);
        return [hip, knee, foot];
    }
    let (phi, r) = if assisted {
        (s.phi_thigh_rad, s.r_assisted_m)
    } else {
        (s.phi_unassisted_rad, s.r_unassisted_m)
    };
    let foot = down(hip, r, phi);
    [hip, knee_on_leg_line(hip, foot, thigh_m, shank_m), foot]
}

/// Hip flexion and knee flexion [deg] of one leg as the lab measures them from its markers
/// (docs/conventions.md: thigh from the downward vertical, knee ahead positive; knee flexion
/// = thigh − shank angle), with the leg drawn as the model session draws it
/// ([`knee_on_leg_line`] for a SLIP leg): what `process` reads from a model session.
pub fn lab_leg_angles_deg(s: &Sample, assisted: bool, thigh_m: f64, shank_m: f64) -> (f64, f64) {
    let [hip, knee, foot] = leg_points(s, assisted, thigh_m, shank_m);
    let thigh = (knee[0] - hip[0]).atan2(hip[1] - knee[1]);
    let shank = (foot[0] - knee[0]).atan2(knee[1] - foot[1]);
    (thigh.to_degrees(), (thigh - shank).to_degrees())
}

/// The knee of a thigh and shank spanning hip → foot, bent forward: a SLIP leg of length r is
/// read as the two-link leg with that hip–foot distance (the thesis's map Γ at touchdown), so
/// the knee marker is continuous when a bent leg lands and a compressed stance leg shows knee
/// flexion; at r ≥ l_t + l_s the leg is straight.
fn knee_on_leg_line(hip: [f64; 2], foot: [f64; 2], thigh_m: f64, shank_m: f64) -> [f64; 2] {
    let d = [foot[0] - hip[0], foot[1] - hip[1]];
    let r = d[0].hypot(d[1]);
    let u = [d[0] / r, d[1] / r];
    // forward normal of the downward hip → foot line
    let n = [-u[1], u[0]];
    // angle at the hip between the thigh and the line (law of cosines)
    let cos_a =
        ((thigh_m * thigh_m + r * r - shank_m * shank_m) / (2.0 * thigh_m * r)).clamp(-1.0, 1.0);
    let sin_a = (1.0 - cos_a * cos_a).sqrt();
    [
        hip[0] + thigh_m * (cos_a * u[0] + sin_a * n[0]),
        hip[1] + thigh_m * (cos_a * u[1] + sin_a * n[1]),
    ]
}

/// The trial (plates and markers in the lab frame) and the truth of `spec`.
pub fn synthesize_model_trial(
    spec: &ModelSessionSpec,
) -> Result<(Trial, ModelTruth), ModelSessionError> {
    let g = &spec.gait;
    let m = &g.metrics;
    let rate = spec.plate_rate_hz;
    let dt = 1.0 / rate;
    let n = (spec.duration_s * rate).round() as usize;
    let steps = 2 * ((spec.duration_s / m.cycle_time_s).ceil() as usize + 1);
    let dy = Dynamics::new(g.model);
    let opts = RunOptions {
        steps,
        sample_period_s: dt,
        ..g.run_options()
    };
    let r = Simulator::new(&dy, &g.coordination_controller(), opts).run(&g.fixed_point);
    if let Some(f) = r.failure {
        return Err(ModelSessionError::Walk {
            duration_s: spec.duration_s,
            failure: f.to_string(),
        });
    }
    // one section state per cycle (at every AL reached)
    let drift = r
        .sections
        .iter()
        .flat_map(|x| (0..4).map(move |i| (x[i] - g.fixed_point[i]).abs()))
        .fold(0.0, f64::max);
    if drift > MAX_SECTION_DRIFT {
        return Err(ModelSessionError::Drift { drift });
    }
    // one sample per plate instant k·dt (the simulator samples on that grid; a phase end may
    // add rows between, which are skipped)
    let mut at: Vec<Option<&Sample>> = vec![None; n];
    for s in &r.samples {
        let k = (s.t_s / dt).round();
        if (s.t_s - k * dt).abs() < 1e-9 && (k as usize) < n && at[k as usize].is_none() {
            at[k as usize] = Some(s);
        }
    }
    let samples: Vec<&Sample> = at
        .iter()
        .enumerate()
        .map(|(k, s)| {
            s.ok_or(ModelSessionError::Samples {
                index: k,
                t_s: k as f64 * dt,
            })
        })
        .collect::<Result<_, _>>()?;

    let v = m.speed_m_s;
    let x0 = samples[0].x_hip_m;
    let assisted_side = spec.pushoff_side.other();
    let side_z = |side: Side| match side {
        Side::Left => -FOOT_Z_M,
        Side::Right => FOOT_Z_M,
    };
    let (lt, ls) = (g.model.thigh_length_m, g.model.shank_length_m);
    let lab = |p: [f64; 2], t: f64, side: Side| [p[0] - v * t - x0, p[1], side_z(side)];

    // plates: index 0 under the left belt, 1 under the right
    let mut plates = spec.plates.clone();
    for p in plates.iter_mut() {
        p.time = TimeBase {
            rate_hz: rate,
            first_time_s: 0.0,
        };
    }
    for (p, side) in [Side::Left, Side::Right].into_iter().enumerate() {
        let assisted = side == assisted_side;
        let mut grf = Vec::with_capacity(n);
        let mut cop = Vec::with_capacity(n);
        for (k, s) in samples.iter().enumerate() {
            let f = if assisted {
                [s.grf_assisted_x_n, s.grf_assisted_y_n, 0.0]
            } else {
                [s.grf_unassisted_x_n, s.grf_unassisted_y_n, 0.0]
            };
            let foot = leg_points(s, assisted, lt, ls)[2];
            grf.push(f);
            cop.push(lab([foot[0], 0.0], k as f64 * dt, side));
        }
        let tz = vec![0.0; n];
        let ch = channels_from_lab(&plates[p], &grf, &cop, &tz)
            .expect("the belt plates' corners are not degenerate");
        // unloaded samples: the channels of a zero force are zero whatever the CoP
        plates[p].channels = ch;
    }

    // markers: every `every`-th plate sample
    let every = spec.plate_samples_per_frame.max(1);
    let frames = n / every;
    let mut labels = Vec::new();
    let mut positions: Vec<Vec<[f64; 3]>> = Vec::new();
    for side in [Side::Left, Side::Right] {
        let assisted = side == assisted_side;
        let mut rows: [Vec<[f64; 3]>; 6] = Default::default();
        for j in 0..frames {
            let k = j * every;
            let s = samples[k];
            let t = k as f64 * dt;
            let [hip, knee, foot] = leg_points(s, assisted, lt, ls);
            let pts = [
                [hip[0], hip[1] + ASIS_ABOVE_M],
                hip,
                knee,
                foot,
                [foot[0] - HEEL_BEHIND_M, foot[1] + FOOT_MARKER_HEIGHT_M],
                [foot[0] + TOE_AHEAD_M, foot[1] + FOOT_MARKER_HEIGHT_M],
            ];
            for (i, p) in pts.into_iter().enumerate() {
                rows[i].push(lab(p, t, side));
            }
        }
        for ((_, short), row) in LANDMARKS.iter().zip(rows) {
            labels.push(label(side, short));
            positions.push(row);
        }
    }
    let trial = Trial {
        plates: plates.to_vec(),
        markers: Some(MarkerSet {
            time: TimeBase {
                rate_hz: rate / every as f64,
                first_time_s: 0.0,
            },
            labels,
            positions_m: positions,
        }),
        ..Trial::default()
    };
    let truth = ModelTruth {
        id: spec.id.clone(),
        assisted_side,
        belt_speed_m_s: v,
        speed_m_s: m.speed_m_s,
        cadence_steps_min: m.cadence_steps_min,
        step_length_m: m.step_length_m,
        step_length_assisted_m: m.step_length_assisted_m,
        step_length_unassisted_m: m.step_length_unassisted_m,
        stance_pct: m.stance_pct,
        stance_pct_assisted: m.stance_pct_assisted,
        stance_pct_unassisted: m.stance_pct_unassisted,
        peak_hip_deg: m.peak_hip_deg,
        peak_knee_deg: m.peak_knee_deg,
        cycle_time_s: m.cycle_time_s,
        section_drift: drift,
    };
    Ok((trial, truth))
}

/// The session.toml of a model session: one Baseline trial at the gait's speed.
pub fn model_session_config(spec: &ModelSessionSpec, file: PathBuf) -> SessionConfig {
    let p = &spec.gait.model;
    let mapping = |side: Side| {
        let l = |landmark: &str| {
            let short = LANDMARKS.iter().find(|(n, _)| *n == landmark).unwrap().1;
            label(side, short)
        };
        MarkerMapping {
            pelvis: l("pelvis"),
            hip: l("hip"),
            knee: l("knee"),
            ankle: l("ankle"),
            heel: l("heel"),
            toe: l("toe"),
        }
    };
    SessionConfig {
        format_version: FORMAT_VERSION,
        subject: Subject {
            id: spec.id.clone(),
            body_mass_kg: p.total_mass(),
            height_m: spec.height_m,
            age_years: None,
            sex: None,
            pushoff_side: spec.pushoff_side,
            // No shank: the model's runs from the knee to the ground, the anatomical one
            // (knee → ankle) is not in the model, so scaling takes Winter's 0.246 H, which
            // for a model scaled from this height gives its own shank mass, COM and inertia.
            segment_lengths_m: Some(SegmentLengths {
                thigh: Some(p.thigh_length_m),
                shank: None,
                foot: Some(HEEL_BEHIND_M + TOE_AHEAD_M),
                leg: Some(p.rest_length_m),
            }),
        },
        lab: Lab {
            axes: AxisMap::IDENTITY,
            plates: [Side::Left, Side::Right]
                .into_iter()
                .enumerate()
                .map(|(i, side)| PlateConfig {
                    number: i as u32 + 1,
                    side,
                    corners_m: None,
                    origin_m: None,
                })
                .collect(),
            markers: BTreeMap::from([
                (Side::Left, mapping(Side::Left)),
                (Side::Right, mapping(Side::Right)),
            ]),
            force_csv: None,
            angles: None,
        },
        trials: vec![TrialConfig {
            name: "Baseline".into(),
            mode: TrialMode::Normal,
            belt_speed: BeltSpeed::Constant {
                belt_speed_m_s: spec.gait.metrics.speed_m_s,
            },
            files: vec![file],
        }],
    }
}

/// Writes `out_dir/<id>/`: Baseline.c3d, session.toml, gait.json (the gait it was made from)
/// and model_truth.json, built in a temporary folder and renamed into place. Returns the
/// session folder.
pub fn write_model_session(
    spec: &ModelSessionSpec,
    out_dir: &Path,
) -> Result<PathBuf, ModelSessionError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ModelSessionError::Io { path, source }
    };
    let (trial, truth) = synthesize_model_trial(spec)?;
    let tmp = out_dir.join(format!(".{}.partial", spec.id));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
    }
    std::fs::create_dir_all(&tmp).map_err(io(&tmp))?;
    let c3d = tmp.join("Baseline.c3d");
    let mut out = std::io::BufWriter::new(std::fs::File::create(&c3d).map_err(io(&c3d))?);
    gaitlab_ingest::c3d::write(&trial, &AxisMap::IDENTITY, &mut out).map_err(io(&c3d))?;
    out.flush().map_err(io(&c3d))?;
    drop(out);
    let config = model_session_config(spec, PathBuf::from("Baseline.c3d"));
    let toml_path = tmp.join("session.toml");
    std::fs::write(&toml_path, toml::to_string(&config)?).map_err(io(&toml_path))?;
    let gait_path = tmp.join("gait.json");
    std::fs::write(&gait_path, serde_json::to_string_pretty(&spec.gait)? + "\n")
        .map_err(io(&gait_path))?;
    let truth_path = tmp.join("model_truth.json");
    std::fs::write(&truth_path, serde_json::to_string_pretty(&truth)? + "\n")
        .map_err(io(&truth_path))?;
    let dest = out_dir.join(&spec.id);
    if dest.exists() {
        std::fs::remove_dir_all(&dest).map_err(io(&dest))?;
    }
    std::fs::rename(&tmp, &dest).map_err(io(&dest))?;
    Ok(dest)
}
