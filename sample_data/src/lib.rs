//! gaitlab-sample-data: the deterministic generator of the bundled sample sessions.
//!
//! It synthesises physically consistent treadmill walking (two belts, one 6-component plate
//! each at 2000 Hz, markers at 100 Hz) for several synthetic subjects following the thesis's
//! five-trial protocol, writes each subject in a different lab format through
//! `gaitlab-ingest`'s writers, and records the true values in `truth.json`.
//!
//! It must not depend on the analysis: the truth is what the generator built, not what the
//! analysis measures.
