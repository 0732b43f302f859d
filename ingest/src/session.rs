//! Session folders: one subject's `session.toml` and trial files (docs/session-format.md).
//!
//! [`SessionConfig`] is the validated, typed form of `session.toml`; writers (the sample-data
//! generator) serialise it, and [`load_session`] reads and validates a folder, reporting every
//! problem at once — each with its file and field — rather than only the first.

use crate::frame::AxisMap;
use crate::trial::Side;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The session.toml format version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SessionConfig {
    pub format_version: u32,
    pub subject: Subject,
    pub lab: Lab,
    pub trials: Vec<TrialConfig>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Subject {
    pub id: String,
    pub body_mass_kg: f64,
    pub height_m: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub age_years: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sex: Option<Sex>,
    /// The side the subject pushes off with; it is the model's unassisted side.
    pub pushoff_side: Side,
    /// Measured segment lengths (optional), m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub segment_lengths_m: Option<SegmentLengths>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sex {
    Female,
    Male,
    Other,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SegmentLengths {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thigh: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shank: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub foot: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub leg: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lab {
    /// Which signed file axis each gaitlab axis is (x forward, y up, z right).
    pub axes: AxisMap,
    /// Which plate (1-based, in file order) lies under which belt.
    pub plates: Vec<PlateConfig>,
    /// Marker labels per side.
    pub markers: BTreeMap<Side, MarkerMapping>,
    /// Column mapping for force-plate CSV files (absent: the default Bertec-style layout).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force_csv: Option<ForceCsvColumns>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlateConfig {
    /// 1-based plate number in the trial files.
    pub number: u32,
    /// The belt (side) the plate lies under.
    pub side: Side,
    /// Working-surface corners in the file's frame, m, C3D order — needed when the files do
    /// not carry geometry (CSV, MOT, MCAP may carry it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub corners_m: Option<[[f64; 3]; 4]>,
    /// Sensor origin relative to the surface centre, plate axes, m (see `ForcePlate::origin_m`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub origin_m: Option<[f64; 3]>,
}

/// The marker labels that give each landmark on one side.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct MarkerMapping {
    pub pelvis: String,
    pub hip: String,
    pub knee: String,
    pub ankle: String,
    pub heel: String,
    pub toe: String,
}

impl MarkerMapping {
    pub const LANDMARKS: [&'static str; 6] = ["pelvis", "hip", "knee", "ankle", "heel", "toe"];

    pub fn labels(&self) -> [(&'static str, &str); 6] {
        [
            ("pelvis", &self.pelvis),
            ("hip", &self.hip),
            ("knee", &self.knee),
            ("ankle", &self.ankle),
            ("heel", &self.heel),
            ("toe", &self.toe),
        ]
    }
}

/// Force CSV layout: the time column and, per plate, its six component columns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ForceCsvColumns {
    pub time: String,
    /// Per plate number, the columns Fx Fy Fz Mx My Mz in that order.
    pub plates: BTreeMap<String, [String; 6]>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrialMode {
    /// Belts at a fixed speed.
    Normal,
    /// Belts follow one side's push-off (thesis §3.1).
    PushoffAdaptive,
}

impl TrialMode {
    pub fn as_str(self) -> &'static str {
        match self {
            TrialMode::Normal => "normal",
            TrialMode::PushoffAdaptive => "pushoff-adaptive",
        }
    }
}

/// Belt speed: a constant, or the analog channel that records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum BeltSpeed {
    Constant { belt_speed_m_s: f64 },
    Channel { belt_speed_channel: String },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialConfig {
    pub name: String,
    pub mode: TrialMode,
    #[serde(flatten)]
    pub belt_speed: BeltSpeed,
    /// Paths relative to the session folder: one `.c3d`; or a `.trc` plus a force file
    /// (`.csv`, `.csv.gz`, `.mot`); or one `.mcap`.
    pub files: Vec<PathBuf>,
}
