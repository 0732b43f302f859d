//! The synthetic subjects and the thesis protocol (chapter 3.1): who walks, the five trials and
//! their belt speeds, the file format each subject is written in, the seeds, and where the
//! planted artefacts (a cross-over step, a long marker gap) go.
//!
//! Everything here is a fixed table: changing a number changes the bundled sessions, so the
//! determinism test against `sample_data/sessions/` will say so.

use gaitlab_ingest::frame::AxisMap;
use gaitlab_ingest::session::{Sex, TrialMode};
use gaitlab_ingest::trial::Side;

/// How a subject's trials are written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileFormat {
    /// One float C3D per trial (markers, plates, the belt-speed analog channel).
    C3d,
    /// An OpenSim TRC (markers) plus a gzipped force-plate CSV per trial.
    TrcForceCsv,
    /// One MCAP per trial.
    Mcap,
}

/// The five trials of the thesis protocol.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TrialKind {
    Baseline,
    PushoffAdaptive,
    Fast20,
    Fast40,
    Fast60,
}

impl TrialKind {
    /// The protocol order (the order the trials appear in session.toml and truth.json).
    pub const ALL: [TrialKind; 5] = [
        TrialKind::Baseline,
        TrialKind::PushoffAdaptive,
        TrialKind::Fast20,
        TrialKind::Fast40,
        TrialKind::Fast60,
    ];

    /// The trial name used in session.toml, truth.json and the file names.
    pub fn name(self) -> &'static str {
        match self {
            TrialKind::Baseline => "Baseline",
            TrialKind::PushoffAdaptive => "PA",
            TrialKind::Fast20 => "20Fast",
            TrialKind::Fast40 => "40Fast",
            TrialKind::Fast60 => "60Fast",
        }
    }

    pub fn mode(self) -> TrialMode {
        match self {
            TrialKind::PushoffAdaptive => TrialMode::PushoffAdaptive,
            _ => TrialMode::Normal,
        }
    }

    /// Belt speed at the start of the trial as a multiple of the self-selected speed.
    pub fn speed_factor(self) -> f64 {
        match self {
            TrialKind::Baseline | TrialKind::PushoffAdaptive => 1.0,
            TrialKind::Fast20 => 1.2,
            TrialKind::Fast40 => 1.4,
            TrialKind::Fast60 => 1.6,
        }
    }

    /// The belt speed at the start of the trial for a subject, m/s, rounded to 1 µm/s so it is
    /// written as the short decimal it is (1.1 × 1.6 is 1.7600000000000002 in binary).
    pub fn start_belt_speed_m_s(self, subject: &SubjectSpec) -> f64 {
        (subject.self_selected_speed_m_s * self.speed_factor() * 1e6).round() / 1e6
    }

    /// A small number distinguishing the trials' random streams.
    pub fn ordinal(self) -> u64 {
        match self {
            TrialKind::Baseline => 0,
            TrialKind::PushoffAdaptive => 1,
            TrialKind::Fast20 => 2,
            TrialKind::Fast40 => 3,
            TrialKind::Fast60 => 4,
        }
    }
}

/// A planted cross-over step: the first stance of `side` whose contact is at or after
/// `after_s` lands on the other side's belt.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossover {
    pub trial: TrialKind,
    pub side: Side,
    pub after_s: f64,
}

/// A planted long marker gap (longer than the usual ≤ 10-frame interpolation limit).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LongGap {
    pub trial: TrialKind,
    pub marker: &'static str,
    pub start_s: f64,
    pub frames: usize,
}

/// One synthetic subject.
#[derive(Clone, Debug, PartialEq)]
pub struct SubjectSpec {
    pub id: &'static str,
    pub sex: Sex,
    pub age_years: f64,
    pub mass_kg: f64,
    pub height_m: f64,
    pub pushoff_side: Side,
    /// Self-selected (Baseline) walking speed v0, m/s.
    pub self_selected_speed_m_s: f64,
    /// Cadence at v0, steps/min.
    pub cadence_at_v0_steps_min: f64,
    pub format: FileFormat,
    /// The file axes of this lab: which signed file axis each gaitlab axis is.
    pub axes: AxisMap,
    pub seed: u64,
    pub crossover: Crossover,
    pub long_gap: LongGap,
}

/// The bundled subjects. S01 is close to the thesis's participant (§3.2, Table 2: 1.0 m/s,
/// 105 steps/min, 0.56 m steps).
pub fn subjects() -> Vec<SubjectSpec> {
    let z_up = AxisMap {
        x: "+X".parse().expect("axis"),
        y: "+Z".parse().expect("axis"),
        z: "-Y".parse().expect("axis"),
    };
    vec![
        SubjectSpec {
            id: "S01",
            sex: Sex::Female,
            age_years: 28.0,
            mass_kg: 58.0,
            height_m: 1.65,
            pushoff_side: Side::Right,
            self_selected_speed_m_s: 1.0,
            cadence_at_v0_steps_min: 105.0,
            format: FileFormat::C3d,
            axes: z_up,
            seed: 0x5350_0001,
            crossover: Crossover {
                trial: TrialKind::Fast40,
                side: Side::Left,
                after_s: 5.0,
            },
            long_gap: LongGap {
                trial: TrialKind::Baseline,
                marker: "LASI",
                start_s: 6.3,
                frames: 42,
            },
        },
        SubjectSpec {
            id: "S02",
            sex: Sex::Male,
            age_years: 34.0,
            mass_kg: 78.0,
            height_m: 1.80,
            pushoff_side: Side::Left,
            self_selected_speed_m_s: 1.2,
            cadence_at_v0_steps_min: 108.0,
            format: FileFormat::TrcForceCsv,
            axes: AxisMap::IDENTITY,
            seed: 0x5350_0002,
            crossover: Crossover {
                trial: TrialKind::Fast20,
                side: Side::Right,
                after_s: 6.0,
            },
            long_gap: LongGap {
                trial: TrialKind::Fast40,
                marker: "RKNE",
                start_s: 4.1,
                frames: 35,
            },
        },
        SubjectSpec {
            id: "S03",
            sex: Sex::Other,
            age_years: 41.0,
            mass_kg: 70.0,
            height_m: 1.75,
            pushoff_side: Side::Right,
            self_selected_speed_m_s: 1.1,
            cadence_at_v0_steps_min: 107.0,
            format: FileFormat::Mcap,
            axes: AxisMap::IDENTITY,
            seed: 0x5350_0003,
            crossover: Crossover {
                trial: TrialKind::Baseline,
                side: Side::Right,
                after_s: 7.0,
            },
            long_gap: LongGap {
                trial: TrialKind::PushoffAdaptive,
                marker: "LTOE",
                start_s: 8.2,
                frames: 28,
            },
        },
    ]
}
