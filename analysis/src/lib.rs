//! gaitlab-analysis: from a typed trial to the numbers a gait lab reports.
//!
//! Filtering (zero-lag Butterworth), gait events, strides and cycles, joint angles, the
//! gait-progression angle θ, push-off impulse and I_EPO, gait metrics and statistics. It works
//! on [`gaitlab_ingest::trial::Trial`] values and returns typed structs.
//!
//! It must not know file formats or the walking model, and it must not link polars: tables are
//! written at the edge (the `cli` crate).

pub mod events;
pub mod strides;

pub mod filter;
pub mod kinematics;
pub mod pipeline;
pub mod progression;
pub mod pushoff;
pub mod stats;
