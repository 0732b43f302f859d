//! Gaits: a periodic walking pattern of the biped as one value — model, coordination patterns,
//! the fixed point on S_AL, its spectrum and its metrics — as written to gait.json (schema in
//! docs/outputs.md) and read back by `simulate --gait`, the scenarios, fitting and export.
//!
//! - [`design`]: the constrained design of a gait (thesis §2.3.3).
//! - [`nested`]: the design in the reduced space of the patterns (Newton fixed point per
//!   evaluation).
//! - [`file`]: the [`Gait`] type, its JSON form and its loader with typed errors.
//! - [`metrics`]: speed, cadence, step length, stance %, peak angles and torques of one cycle.
//! - [`solve`]: patterns → fixed point → frozen, evaluated [`Gait`].

pub mod design;
pub mod file;
pub mod metrics;
pub mod nested;
pub mod solve;

pub use file::{GAIT_FORMAT_VERSION, Gait, GaitError};
pub use metrics::{GaitMetrics, PeakTorques, cycle_metrics};
pub use solve::{
    SolveError, evaluate_frozen, freeze_run, reference_gait, shift_landing, solve_gait,
    solve_gait_at_speed,
};
