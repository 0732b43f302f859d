//! The 512-byte C3D header block: counts, frame range, scale, data start, rate, header events.
//!
//! Word n (1-based, 16-bit) sits at byte 2(n−1). Byte 1 is the parameter section's block, byte
//! 2 the key 0x50. Words 2–12 hold the point count, analog values per frame, first and last
//! frame, maximum interpolation gap, the point scale (float, negative = float data), the data
//! start block, analog samples per frame and the frame rate (float). Word 150 is 12345 when
//! event labels are four characters; word 151 the number of header events (≤ 18), their times
//! (floats, s) from byte 304, display flags from byte 376, labels from byte 396.

use super::C3dError;
use super::bytes::{Bytes, Processor};

/// An event stored in the header (older writers; Nexus and ezc3d leave these empty).
#[derive(Clone, Debug, PartialEq)]
pub struct HeaderEvent {
    pub label: String,
    pub time_s: f32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub param_block: u8,
    pub points: u16,
    pub analog_per_frame: u16,
    pub first_frame: u16,
    pub last_frame: u16,
    pub max_gap: u16,
    pub scale: f32,
    pub data_start: u16,
    pub analog_samples_per_frame: u16,
    pub frame_rate: f32,
    pub events: Vec<HeaderEvent>,
}

pub const HEADER_BYTES: usize = 512;

impl Header {
    pub fn parse(b: &Bytes, p: Processor) -> Result<Header, C3dError> {
        b.slice(0, HEADER_BYTES, "the C3D header block")?;
        let w = |n: usize, what: &str| b.u16(p, 2 * (n - 1), what);
        let f = |n: usize, what: &str| b.f32(p, 2 * (n - 1), what);
        let n_events = (w(151, "the header event count")? as usize).min(18);
        let mut events = Vec::new();
        for i in 0..n_events {
            let time_s = b.f32(p, 304 + 4 * i, "a header event time")?;
            let label = b.slice(396 + 4 * i, 4, "a header event label")?;
            let label: String = label.iter().map(|&c| c as char).collect();
            events.push(HeaderEvent {
                label: label.trim_end_matches([' ', '\0']).to_string(),
                time_s,
            });
        }
        Ok(Header {
            param_block: b.u8(0, "the parameter block number")?,
            points: w(2, "the point count")?,
            analog_per_frame: w(3, "the analog values per frame")?,
            first_frame: w(4, "the first frame")?,
            last_frame: w(5, "the last frame")?,
            max_gap: w(6, "the maximum interpolation gap")?,
            scale: f(7, "the point scale")?,
            data_start: w(9, "the data start block")?,
            analog_samples_per_frame: w(10, "the analog samples per frame")?,
            frame_rate: f(11, "the frame rate")?,
            events,
        })
    }

    /// The header block for a file with no header events, four-character event labels flagged
    /// as C3D asks and every reserved word zero (so the bytes are deterministic).
    pub fn encode(&self, p: Processor) -> [u8; HEADER_BYTES] {
        let mut out = [0u8; HEADER_BYTES];
        out[0] = self.param_block;
        out[1] = 0x50;
        let mut put = |n: usize, v: u16| out[2 * (n - 1)..2 * n].copy_from_slice(&p.u16_to(v));
        put(2, self.points);
        put(3, self.analog_per_frame);
        put(4, self.first_frame);
        put(5, self.last_frame);
        put(6, self.max_gap);
        put(9, self.data_start);
        put(10, self.analog_samples_per_frame);
        put(150, 12345);
        out[12..16].copy_from_slice(&p.f32_to(self.scale));
        out[20..24].copy_from_slice(&p.f32_to(self.frame_rate));
        out
    }
}
