//! Subject fitting (issue #3, thesis §6.2.1): a participant's analysed data in, the model's
//! pieces out.
//!
//! - [`coordination`]: Bézier coordination patterns fitted to the subject's mean curves by
//!   constrained least squares (clarabel), with residuals.
//! - [`scaling`]: model parameters from body mass, height and measured segment lengths
//!   (Winter 2009), leg stiffness from a stance's force and compression.
//!
//! Conventions and derivations: docs/subject-fit.md.

pub mod coordination;
pub mod scaling;
