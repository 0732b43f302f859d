//! Subject fitting (issue #3, thesis §6.2.1): a participant's analysed data in, the model's
//! pieces out.
//!
//! - [`coordination`]: Bézier coordination patterns fitted to the subject's mean curves by
//!   constrained least squares (clarabel), with residuals.
//!
//! Conventions and derivations: docs/subject-fit.md.

pub mod coordination;
