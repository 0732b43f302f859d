//! gaitlab-ingest: lab files in, one typed trial model out.
//!
//! This crate owns the session folder format (`session.toml`, see docs/session-format.md), the
//! typed trial model every later stage works on ([`trial`]), the force-plate maths
//! ([`forceplate`]), and the readers and writers of the lab formats: [`c3d`], the text formats
//! in [`text`] (OpenSim TRC and MOT/STO, force-plate CSV, Motion Analysis ANC + CAL) and
//! [`mcap_io`]. It maps each file's
//! axes into the gaitlab lab frame ([`frame`]) through the session's lab settings.
//!
//! It must not filter, detect events or guess: a value the file does not carry is absent, a gap
//! is NaN, and a file that does not say what we need is an error naming the file and field.

pub mod c3d;
pub mod forceplate;
pub mod frame;
pub mod mcap_io;
pub mod read;
pub mod session;
pub mod text;
pub mod trial;
