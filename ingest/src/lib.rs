//! gaitlab-ingest: lab files in, one typed trial model out.
//!
//! This crate owns the session folder format (`session.toml`, see docs/session-format.md), the
//! typed trial model every later stage works on ([`trial`]), and the readers and writers of the
//! lab formats (C3D, force-plate CSV, OpenSim TRC/MOT, MCAP). It maps each file's axes into the
//! gaitlab lab frame ([`frame`]) through the session's lab settings.
//!
//! It must not filter, detect events or guess: a value the file does not carry is absent, a gap
//! is NaN, and a file that does not say what we need is an error naming the file and field.

pub mod forceplate;
pub mod frame;
pub mod session;
pub mod trial;
