//! C3D: reading lab C3D files into a [`Trial`] and writing a [`Trial`] as C3D.
//!
//! This module owns the whole C3D format: the header ([`header`]), the parameter section
//! ([`params`]), the processor formats ([`bytes`]), the data section and its conversion into
//! gaitlab's trial model ([`reader`]), the force-platform parameters ([`plates`]) and the writer
//! ([`writer`]).
//!
//! Reading maps the file's axes into the gaitlab lab frame through an [`AxisMap`]: markers and
//! plate corners go to metres in the lab frame (gaps NaN: a residual word < 0 marks an invalid
//! point), plate channels stay in plate axes converted to N and N·m, and every clock starts at
//! the file's real first frame. It neither filters nor subtracts a baseline
//! (FORCE_PLATFORM:ZERO is not applied, as ezc3d and OpenSim do not apply it either).
//!
//! Conventions that the readers of other tools make differently (documented in
//! docs/session-format.md by the lead):
//! - FORCE_PLATFORM:ORIGIN is, per the C3D manual, the surface centre relative to the sensor
//!   origin in plate axes, which for a plate whose z points down has z < 0. Many writers (Vicon
//!   Nexus among them) store it with z > 0; like ezc3d we then negate the whole vector. gaitlab's
//!   [`ForcePlate::origin_m`](crate::trial::ForcePlate::origin_m) is the opposite vector (sensor
//!   relative to centre), so `origin_m = −ORIGIN_normalised` in metres. See [`plates`].
//! - C3D plate channels are the plate's reaction on the subject (a loaded z-down plate reads
//!   Fz < 0); gaitlab's plate channels are the action on the plate, so the reader and writer
//!   negate all six. ezc3d's and OpenSim's C3D force output (e.g. std_walking2_grfs.sto) is the
//!   ground reaction on the body in the file frame: `f_sto = axes.to_file(grf)` for gaitlab's
//!   [`crate::forceplate::lab_wrench`] `grf`, CoP likewise (mm), and OpenSim's free moment
//!   (N·mm, about file +Z) equals gaitlab's free moment on the body about lab up when lab up is
//!   file +Z. Tests check all of this against OpenSim's reference output.
//! - Labels are kept as written (trailing blanks trimmed): duplicate labels (BTK's Gait.c3d
//!   repeats RKNE, RANK…) stay duplicates, in file order. Event times are absolute, on the same
//!   clock as `first_time_s`.
//!
//! Limits: FORCE_PLATFORM TYPE 1 and types above 4 are refused (not six-component data); TYPE
//! 3/4 plates are resolved to six components on reading, so the writer writes every plate as
//! TYPE 2 and a TYPE-3 plate's CoP polynomial (FPCOPPOLY, kept in
//! [`ForcePlate::cop_polynomial`](crate::trial::ForcePlate::cop_polynomial) and applied by the
//! force-plate maths as ezc3d applies it) is not written.

pub mod bytes;
pub mod header;
pub mod params;
pub mod plates;
pub mod reader;
pub mod writer;

use crate::frame::AxisMap;
use crate::trial::Trial;
use std::fmt;
use std::path::Path;

/// Why a C3D file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum C3dError {
    /// The file could not be opened or read.
    #[error("{file}: cannot read the file: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// The bytes are not what the C3D format (or gaitlab's use of it) requires here.
    #[error("{file}: at byte {offset}: expected {expected}, found {found}")]
    Format {
        file: String,
        offset: u64,
        expected: String,
        found: String,
    },
}

impl C3dError {
    /// The byte offset the error refers to (`None` for I/O errors).
    pub fn offset(&self) -> Option<u64> {
        match self {
            C3dError::Io { .. } => None,
            C3dError::Format { offset, .. } => Some(*offset),
        }
    }
}

/// Reads a C3D file. `axes` says which signed file axis each gaitlab axis is.
pub fn read(path: &Path, axes: &AxisMap) -> Result<Trial, C3dError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| C3dError::Io {
        file: name.clone(),
        source,
    })?;
    read_bytes(&bytes, &name, axes)
}

/// Reads C3D bytes; `file_name` is used in error messages only.
pub fn read_bytes(bytes: &[u8], file_name: &str, axes: &AxisMap) -> Result<Trial, C3dError> {
    reader::read_trial(bytes, file_name, axes)
}

/// Writes a trial as an Intel, float-format C3D (see [`writer`] for the layout and the checks
/// that reject trials C3D cannot hold). The bytes depend only on the trial and `axes`.
pub fn write<W: std::io::Write>(trial: &Trial, axes: &AxisMap, out: &mut W) -> std::io::Result<()> {
    let bytes = writer::encode(trial, axes, writer::Format::Float, bytes::Processor::Intel)?;
    out.write_all(&bytes)
}

/// A summary of a C3D file's header and parameters (for `gaitlab inspect`).
#[derive(Clone, Debug, PartialEq)]
pub struct C3dInfo {
    /// "Intel", "DEC" or "MIPS".
    pub processor: &'static str,
    /// True for float data (negative POINT:SCALE), false for 16-bit integers.
    pub float_data: bool,
    pub point_rate_hz: f64,
    /// 1-based number of the first stored frame.
    pub first_frame: u64,
    pub frames: u64,
    pub first_time_s: f64,
    pub point_units: String,
    pub point_labels: Vec<String>,
    pub analog_rate_hz: f64,
    pub analog_samples_per_frame: usize,
    pub analog_labels: Vec<String>,
    pub analog_units: Vec<String>,
    /// FORCE_PLATFORM:TYPE of each plate.
    pub plate_types: Vec<i64>,
    pub events: usize,
    /// MANUFACTURER COMPANY, SOFTWARE and version, joined by spaces, when present.
    pub manufacturer: String,
    /// Every parameter as "GROUP:NAME", in file order.
    pub parameters: Vec<String>,
}

impl fmt::Display for C3dInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "processor      {} ({} data)",
            self.processor,
            if self.float_data { "float" } else { "integer" }
        )?;
        if !self.manufacturer.is_empty() {
            writeln!(f, "written by     {}", self.manufacturer)?;
        }
        writeln!(
            f,
            "points         {} at {} Hz, {} frames from frame {} (t = {} s), units {}",
            self.point_labels.len(),
            self.point_rate_hz,
            self.frames,
            self.first_frame,
            self.first_time_s,
            self.point_units
        )?;
        writeln!(
            f,
            "analog         {} channels at {} Hz ({} samples per frame)",
            self.analog_labels.len(),
            self.analog_rate_hz,
            self.analog_samples_per_frame
        )?;
        writeln!(
            f,
            "force plates   {} (types {:?})",
            self.plate_types.len(),
            self.plate_types
        )?;
        writeln!(f, "events         {}", self.events)?;
        write!(f, "parameters     {}", self.parameters.len())
    }
}

/// The header and parameter summary of C3D bytes, without decoding the data section.
pub fn info_bytes(bytes: &[u8], file_name: &str) -> Result<C3dInfo, C3dError> {
    reader::info(bytes, file_name)
}

/// The header and parameter summary of a C3D file.
pub fn info(path: &Path) -> Result<C3dInfo, C3dError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| C3dError::Io {
        file: name.clone(),
        source,
    })?;
    info_bytes(&bytes, &name)
}

#[cfg(test)]
mod tests;
