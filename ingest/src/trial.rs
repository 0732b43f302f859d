//! The typed trial model: what one recorded trial holds once its files are read.
//!
//! Data, time base, events and units travel together (after kineticstoolkit's TimeSeries).
//! Vectors are in the gaitlab lab frame (see [`crate::frame`]) unless a field says otherwise;
//! raw force-plate channels stay in the plate's own axes, as the plate measured them. Gaps are
//! NaN, never zero. Field names carry their unit (`_m`, `_n`, `_nm`, `_s`, `_hz`).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A body side as written in lab files and session.toml.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Left,
    Right,
}

impl Side {
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

impl fmt::Display for Side {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Side {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "left" | "l" => Ok(Side::Left),
            "right" | "r" => Ok(Side::Right),
            _ => Err(format!("expected \"left\" or \"right\", found \"{s}\"")),
        }
    }
}

/// A uniform sampling clock: sample `i` is at `first_time_s + i / rate_hz`.
/// `first_time_s` is the file's real first frame (a C3D that starts at frame 101 of a
/// 100 Hz capture starts at 1.0 s), never silently reset to zero.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimeBase {
    pub rate_hz: f64,
    pub first_time_s: f64,
}

impl TimeBase {
    pub fn time_s(&self, i: usize) -> f64 {
        self.first_time_s + i as f64 / self.rate_hz
    }
    pub fn dt_s(&self) -> f64 {
        1.0 / self.rate_hz
    }
}

/// Marker trajectories sampled on one clock.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarkerSet {
    pub time: TimeBase,
    pub labels: Vec<String>,
    /// `positions_m[marker][frame]`, lab frame, metres; NaN where the marker was not seen.
    pub positions_m: Vec<Vec<[f64; 3]>>,
}

impl MarkerSet {
    pub fn frames(&self) -> usize {
        self.positions_m.first().map_or(0, Vec::len)
    }
    pub fn index_of(&self, label: &str) -> Option<usize> {
        self.labels.iter().position(|l| l == label)
    }
}

/// The kind of force plate, as C3D's FORCE_PLATFORM:TYPE names them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlateType {
    /// Type 2: six channels Fx Fy Fz Mx My Mz about the sensor origin (AMTI, Bertec).
    SixComponent,
    /// Type 3: Kistler eight channels (fx12 fx34 fy14 fy23 fz1 fz2 fz3 fz4).
    Kistler8,
    /// Type 4: six raw channels through a 6×6 calibration matrix.
    Calibrated6,
}

/// The six components a 6-component plate reports, in the plate's own axes: the force and
/// moment the subject applies **to the plate** (the ground reaction on the body is minus this),
/// moments about the plate's sensor origin. N and N·m.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlateChannels {
    pub fx_n: Vec<f64>,
    pub fy_n: Vec<f64>,
    pub fz_n: Vec<f64>,
    pub mx_nm: Vec<f64>,
    pub my_nm: Vec<f64>,
    pub mz_nm: Vec<f64>,
}

impl PlateChannels {
    pub fn len(&self) -> usize {
        self.fz_n.len()
    }
    pub fn is_empty(&self) -> bool {
        self.fz_n.is_empty()
    }
}

/// One force plate with its geometry and channels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ForcePlate {
    pub label: String,
    pub time: TimeBase,
    pub plate_type: PlateType,
    /// The four corners of the working surface in the lab frame, metres, in C3D order
    /// (corner 1 in the plate's +x +y quadrant, then 2: −x +y, 3: −x −y, 4: +x −y).
    pub corners_m: [[f64; 3]; 4],
    /// The sensor origin relative to the centre of the working surface, in plate axes,
    /// metres: `sensor_origin = surface_centre + R·origin_m`. For a plate whose ẑ points down
    /// into the floor the sensor lies below the surface, so `origin_m[2] > 0`. Readers convert
    /// their file's convention into this one (see docs/session-format.md).
    pub origin_m: [f64; 3],
    pub channels: PlateChannels,
    /// Kistler's CoP correction (C3D FORCE_PLATFORM:FPCOPPOLY, TYPE-3 plates): twelve
    /// coefficients P1…P12 for the CoP in **metres** relative to the surface centre in plate
    /// axes (readers convert from the file's length unit); applied by
    /// [`crate::forceplate::lab_wrench`], see [`crate::forceplate::cop_correction_m`].
    /// `None` for plates without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cop_polynomial: Option<[f64; 12]>,
}

/// A ground reaction already resolved into force, CoP and free moment by the exporting software
/// (OpenSim MOT/STO, some vendor CSVs): lab frame, force **on the body**.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WrenchStream {
    pub label: String,
    /// The foot (or belt) the file assigns this reaction to, when it says.
    pub side: Option<Side>,
    pub time: TimeBase,
    pub grf_n: Vec<[f64; 3]>,
    /// NaN where the file's CoP is undefined (unloaded).
    pub cop_m: Vec<[f64; 3]>,
    /// Free moment about the lab vertical, N·m.
    pub free_moment_nm: Vec<f64>,
}

/// An extra analog channel (belt speed, EMG, a trigger) with its unit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AnalogChannel {
    pub label: String,
    /// The unit as the file states it (e.g. "m/s", "V"); empty when the file states none.
    pub unit: String,
    pub time: TimeBase,
    pub values: Vec<f64>,
}

/// A joint angle the exporting software computed and stored in the file (e.g. Plug-in Gait's
/// `LKneeAngles` in a C3D), in the file's own three components and degrees: for Plug-in Gait
/// the first is sagittal flexion (positive), then ab/adduction and rotation. Never axis-mapped
/// or scaled; NaN in gaps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AngleChannel {
    pub label: String,
    pub time: TimeBase,
    pub values_deg: Vec<[f64; 3]>,
}

/// An event the file carries (e.g. a foot strike marked in Nexus).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FileEvent {
    pub label: String,
    pub side: Option<Side>,
    pub time_s: f64,
}

/// Everything one trial's files hold, read and mapped into the lab frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    pub plates: Vec<ForcePlate>,
    /// Reactions given already resolved (files without raw plate channels).
    pub wrenches: Vec<WrenchStream>,
    pub markers: Option<MarkerSet>,
    pub analogs: Vec<AnalogChannel>,
    pub events: Vec<FileEvent>,
    /// Joint angles the file carries (C3D POINT:ANGLES); empty for most formats.
    #[serde(default)]
    pub angles: Vec<AngleChannel>,
}

impl Trial {
    pub fn analog(&self, label: &str) -> Option<&AnalogChannel> {
        self.analogs.iter().find(|a| a.label == label)
    }

    pub fn angle(&self, label: &str) -> Option<&AngleChannel> {
        self.angles.iter().find(|a| a.label == label)
    }
}
