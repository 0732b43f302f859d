//! Subject fitting (issue #3, thesis §6.2.1): a participant's analysed data in, the model's
//! pieces out.
//!
//! - [`coordination`]: Bézier coordination patterns fitted to the subject's mean curves by
//!   constrained least squares (clarabel), with residuals.
//! - [`scaling`]: model parameters from body mass, height and measured segment lengths
//!   (Winter 2009), leg stiffness from a stance's force and compression.
//! - [`model_fit`]: the scaled model made to walk the subject's Baseline (speed, step length,
//!   stance and the coordination curves), subject to the design's constraints and stability.
//! - [`synth`]: the other direction, for the round trip: a treadmill session (plates and
//!   markers in a C3D) synthesised from a gait of the model, with its exact metrics.
//!
//! Conventions and derivations: docs/subject-fit.md.

pub mod coordination;
pub mod model_fit;
pub mod scaling;
pub mod synth;
