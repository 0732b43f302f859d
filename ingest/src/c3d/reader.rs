//! The C3D reader: header and parameters into a data layout, the data section into a [`Trial`].
//!
//! Data section (C3D manual): frame after frame, each holding every point as X, Y, Z and a
//! residual word, then the analog samples of that frame (samples-per-frame rows of every
//! channel). Integer files store 16-bit words (coordinates × POINT:SCALE), float files 32-bit
//! floats (already scaled). The residual word's sign says whether the point is valid: < 0 is a
//! gap and becomes NaN here. Analog values are `(raw − OFFSET) · SCALE · GEN_SCALE`. The frame
//! count is the header's, unless the trial is longer than 16-bit words allow (TRIAL:
//! ACTUAL_START_FIELD / ACTUAL_END_FIELD as two 16-bit halves, or POINT:LONG_FRAMES); the whole
//! data section must lie inside the file before anything is allocated for it.

use super::bytes::{Bytes, Processor};
use super::header::Header;
use super::params::Parameters;
use super::plates;
use super::{C3dError, C3dInfo};
use crate::frame::AxisMap;
use crate::trial::{AnalogChannel, AngleChannel, FileEvent, MarkerSet, Side, TimeBase, Trial};

/// Everything needed to decode the data section, derived from the header and parameters.
pub struct Layout {
    pub header: Header,
    pub params: Parameters,
    pub float: bool,
    pub points: usize,
    pub point_scale: f64,
    /// Metres per file length unit (POINT:UNITS).
    pub unit_m: f64,
    pub point_units: String,
    pub point_labels: Vec<String>,
    pub point_rate_hz: f64,
    pub first_frame: u64,
    pub frames: usize,
    pub channels: usize,
    pub samples_per_frame: usize,
    pub analog_labels: Vec<String>,
    pub analog_units: Vec<String>,
    pub analog_scale: Vec<f64>,
    pub analog_offset: Vec<f64>,
    pub gen_scale: f64,
    pub unsigned_analog: bool,
    pub data_offset: usize,
    pub frame_bytes: usize,
}

impl Layout {
    pub fn first_time_s(&self) -> f64 {
        (self.first_frame.max(1) - 1) as f64 / self.point_rate_hz
    }
    pub fn analog_rate_hz(&self) -> f64 {
        self.point_rate_hz * self.samples_per_frame as f64
    }
}

/// Metres per unit for a POINT:UNITS string.
pub fn length_unit_m(units: &str) -> Option<f64> {
    match units.trim().to_ascii_lowercase().as_str() {
        "mm" => Some(1e-3),
        "cm" => Some(1e-2),
        "m" => Some(1.0),
        _ => None,
    }
}

fn first_param_record_offset(p: &Parameters, group: &str, name: &str) -> usize {
    p.get(group, name).map_or(0, |x| x.offset)
}

pub fn layout(bytes: &[u8], file: &str) -> Result<Layout, C3dError> {
    let b = Bytes { data: bytes, file };
    if bytes.is_empty() {
        return Err(b.err(
            0,
            "a C3D file (at least a 512-byte header)",
            "an empty file",
        ));
    }
    let param_block = b.u8(0, "the parameter block number")?;
    let key = b.u8(1, "the C3D key byte")?;
    if key != 0x50 {
        return Err(b.err(
            1,
            "the C3D key byte 0x50",
            format!("0x{key:02x} (not a C3D file)"),
        ));
    }
    if param_block < 2 {
        return Err(b.err(
            0,
            "a parameter section starting at block 2 or later",
            format!("block {param_block}"),
        ));
    }
    let param_start = (param_block as usize - 1) * 512;
    let params = Parameters::parse(&b, param_start)?;
    let p = params.processor;
    let header = Header::parse(&b, p)?;

    let float = header.scale < 0.0;
    let points = header.points as usize;
    let point_scale = match params
        .floats("POINT", "SCALE")
        .and_then(|v| v.first().copied())
    {
        Some(s) if s != 0.0 => s.abs(),
        _ => (header.scale as f64).abs(),
    };

    let mut point_rate_hz = header.frame_rate as f64;
    if !(point_rate_hz.is_finite() && point_rate_hz > 0.0) {
        point_rate_hz = params
            .floats("POINT", "RATE")
            .and_then(|v| v.first().copied())
            .unwrap_or(f64::NAN);
    }
    if !(point_rate_hz.is_finite() && point_rate_hz > 0.0) {
        return Err(b.err(
            20,
            "a positive frame rate in the header (or POINT:RATE)",
            format!("{}", header.frame_rate),
        ));
    }

    // Frame range. 32-bit TRIAL fields and POINT:LONG_FRAMES only take over when the 16-bit
    // header words cannot hold the range (they saturate at 65535).
    let field32 = |name: &str| {
        params.counts("TRIAL", name).and_then(|v| {
            // Two 16-bit halves; anything else (negative, too short) is not a frame number.
            match v.as_slice() {
                [lo, hi, ..] if (0..=65535).contains(lo) && (0..=65535).contains(hi) => {
                    Some((*lo + 65536 * *hi) as u64)
                }
                _ => None,
            }
        })
    };
    let start32 = field32("ACTUAL_START_FIELD");
    let end32 = field32("ACTUAL_END_FIELD");
    let mut first_frame = (header.first_frame as u64).max(1);
    match start32 {
        Some(s) if s > 65535 || header.first_frame == 65535 => first_frame = s,
        _ => {}
    }
    let frames = match end32 {
        Some(e) if e > 65535 || header.last_frame == 65535 => {
            if e + 1 < first_frame {
                return Err(b.err(
                    first_param_record_offset(&params, "TRIAL", "ACTUAL_END_FIELD"),
                    format!("TRIAL:ACTUAL_END_FIELD at or after the first frame {first_frame}"),
                    format!("{e}"),
                ));
            }
            e + 1 - first_frame
        }
        _ => {
            if (header.last_frame as u64) + 1 < first_frame {
                return Err(b.err(
                    8,
                    format!("a last frame at or after the first frame {first_frame}"),
                    format!("last frame {}", header.last_frame),
                ));
            }
            let header_frames = header.last_frame as u64 + 1 - first_frame;
            // POINT:LONG_FRAMES (a float) carries the count when the header word saturates.
            match params
                .floats("POINT", "LONG_FRAMES")
                .and_then(|v| v.first().copied())
            {
                Some(lf)
                    if header.last_frame == 65535
                        && lf.is_finite()
                        && lf > header_frames as f64
                        && lf < u32::MAX as f64 =>
                {
                    lf as u64
                }
                _ => header_frames,
            }
        }
    };

    let (unit_m, point_units) = if points > 0 {
        let units = params.string("POINT", "UNITS").ok_or_else(|| {
            b.err(
                param_start,
                "a POINT:UNITS parameter (\"mm\", \"cm\" or \"m\")",
                "no such parameter",
            )
        })?;
        let u = length_unit_m(&units).ok_or_else(|| {
            b.err(
                first_param_record_offset(&params, "POINT", "UNITS"),
                "POINT:UNITS \"mm\", \"cm\" or \"m\"",
                format!("\"{units}\""),
            )
        })?;
        (u, units)
    } else {
        let units = params.string("POINT", "UNITS").unwrap_or_default();
        (length_unit_m(&units).unwrap_or(1e-3), units)
    };

    let mut point_labels = params.strings_multi("POINT", "LABELS").unwrap_or_default();
    if point_labels.len() < points {
        return Err(b.err(
            first_param_record_offset(&params, "POINT", "LABELS"),
            format!("{points} POINT:LABELS (one per point in the header)"),
            format!("{}", point_labels.len()),
        ));
    }
    point_labels.truncate(points);

    let samples_per_frame = header.analog_samples_per_frame as usize;
    let total = header.analog_per_frame as usize;
    let channels = if total == 0 {
        0
    } else if samples_per_frame == 0 || !total.is_multiple_of(samples_per_frame) {
        return Err(b.err(
            18,
            format!("analog samples per frame that divide the {total} analog values per frame"),
            format!("{samples_per_frame}"),
        ));
    } else {
        total / samples_per_frame
    };

    let group_off = |name: &str| first_param_record_offset(&params, "ANALOG", name);
    let (
        mut analog_labels,
        mut analog_units,
        mut analog_scale,
        mut analog_offset,
        mut gen_scale,
        mut unsigned_analog,
    ) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), 1.0, false);
    if channels > 0 {
        analog_labels = params.strings_multi("ANALOG", "LABELS").unwrap_or_default();
        if analog_labels.len() < channels {
            return Err(b.err(
                group_off("LABELS"),
                format!("{channels} ANALOG:LABELS"),
                format!("{}", analog_labels.len()),
            ));
        }
        analog_labels.truncate(channels);
        analog_units = params.strings_multi("ANALOG", "UNITS").unwrap_or_default();
        analog_units.resize(channels, String::new());
        analog_scale = params.floats_multi("ANALOG", "SCALE").unwrap_or_default();
        if analog_scale.len() < channels {
            return Err(b.err(
                group_off("SCALE"),
                format!("{channels} ANALOG:SCALE values"),
                format!("{}", analog_scale.len()),
            ));
        }
        analog_scale.truncate(channels);
        unsigned_analog = params
            .string("ANALOG", "FORMAT")
            .is_some_and(|f| f.trim().eq_ignore_ascii_case("UNSIGNED"));
        let raw_offsets = if unsigned_analog {
            // Unsigned data come with unsigned offsets (e.g. 2048 for a 12-bit converter).
            let mut v = params.counts("ANALOG", "OFFSET").unwrap_or_default();
            for k in 2.. {
                match params.counts("ANALOG", &format!("OFFSET{k}")) {
                    Some(x) => v.extend(x),
                    None => break,
                }
            }
            v
        } else {
            params.ints_multi("ANALOG", "OFFSET").unwrap_or_default()
        };
        if raw_offsets.len() < channels {
            return Err(b.err(
                group_off("OFFSET"),
                format!("{channels} ANALOG:OFFSET values"),
                format!("{}", raw_offsets.len()),
            ));
        }
        analog_offset = raw_offsets
            .into_iter()
            .take(channels)
            .map(|v| v as f64)
            .collect();
        gen_scale = params
            .floats("ANALOG", "GEN_SCALE")
            .and_then(|v| v.first().copied())
            .ok_or_else(|| {
                b.err(
                    param_start,
                    "an ANALOG:GEN_SCALE parameter",
                    "no such parameter",
                )
            })?;
    }

    if header.data_start == 0 {
        return Err(b.err(16, "a data start block ≥ 1", "0"));
    }
    let data_offset = (header.data_start as usize - 1) * 512;
    let word = if float { 4 } else { 2 };
    let frame_bytes = (points * 4 + total) * word;
    let need = (frames as usize).checked_mul(frame_bytes);
    let available = bytes.len().saturating_sub(data_offset);
    match need {
        Some(n) if n <= available => {}
        _ => {
            return Err(b.err(
                data_offset,
                format!("{frames} frames of {frame_bytes} bytes in the data section"),
                format!("{available} bytes before the end of the file"),
            ));
        }
    }

    Ok(Layout {
        header,
        float,
        points,
        point_scale,
        unit_m,
        point_units,
        point_labels,
        point_rate_hz,
        first_frame,
        frames: frames as usize,
        channels,
        samples_per_frame,
        analog_labels,
        analog_units,
        analog_scale,
        analog_offset,
        gen_scale,
        unsigned_analog,
        data_offset,
        frame_bytes,
        params,
    })
}

pub fn info(bytes: &[u8], file: &str) -> Result<C3dInfo, C3dError> {
    let l = layout(bytes, file)?;
    let p = &l.params;
    let manufacturer = ["COMPANY", "SOFTWARE", "VERSION_LABEL"]
        .iter()
        .filter_map(|n| p.string("MANUFACTURER", n))
        .filter(|s| !s.is_empty())
        .collect::<Vec<_>>()
        .join(" ");
    let n_plates = p
        .counts("FORCE_PLATFORM", "USED")
        .and_then(|v| v.first().copied())
        .unwrap_or(0)
        .max(0) as usize;
    let mut plate_types = p.ints("FORCE_PLATFORM", "TYPE").unwrap_or_default();
    plate_types.truncate(n_plates);
    Ok(C3dInfo {
        processor: p.processor.name(),
        float_data: l.float,
        point_rate_hz: l.point_rate_hz,
        first_frame: l.first_frame,
        frames: l.frames as u64,
        first_time_s: l.first_time_s(),
        point_units: l.point_units.clone(),
        point_labels: l.point_labels.clone(),
        analog_rate_hz: l.analog_rate_hz(),
        analog_samples_per_frame: l.samples_per_frame,
        analog_labels: l.analog_labels.clone(),
        analog_units: l.analog_units.clone(),
        plate_types,
        events: read_events(&l).len(),
        manufacturer,
        parameters: p
            .groups
            .iter()
            .flat_map(|g| {
                g.params
                    .iter()
                    .map(move |x| format!("{}:{}", g.name, x.name))
            })
            .collect(),
    })
}

/// Events: the EVENT group when it has any, otherwise the header's event slots.
fn read_events(l: &Layout) -> Vec<FileEvent> {
    let p = &l.params;
    let labels = p.strings("EVENT", "LABELS").unwrap_or_default();
    let times = p.floats("EVENT", "TIMES").unwrap_or_default();
    let used = p
        .counts("EVENT", "USED")
        .and_then(|v| v.first().copied())
        .map_or(labels.len(), |u| u.max(0) as usize);
    let n = used.min(labels.len()).min(times.len() / 2);
    if n > 0 {
        let contexts = p.strings("EVENT", "CONTEXTS").unwrap_or_default();
        return (0..n)
            .map(|i| FileEvent {
                label: labels[i].clone(),
                // "General" (and any other context) is not a side.
                side: contexts.get(i).and_then(|c| c.parse::<Side>().ok()),
                // TIMES holds (minutes, seconds) pairs, so long captures keep float precision.
                time_s: 60.0 * times[2 * i] + times[2 * i + 1],
            })
            .collect();
    }
    l.header
        .events
        .iter()
        .map(|e| FileEvent {
            label: e.label.clone(),
            side: None,
            time_s: e.time_s as f64,
        })
        .collect()
}

pub fn read_trial(bytes: &[u8], file: &str, axes: &AxisMap) -> Result<Trial, C3dError> {
    axes.validate().map_err(|e| C3dError::Format {
        file: file.to_string(),
        offset: 0,
        expected: "a right-handed axis map (lab.axes)".into(),
        found: e,
    })?;
    let l = layout(bytes, file)?;
    let p: Processor = l.params.processor;
    let b = Bytes { data: bytes, file };
    let time = TimeBase {
        rate_hz: l.point_rate_hz,
        first_time_s: l.first_time_s(),
    };
    let analog_time = TimeBase {
        rate_hz: l.analog_rate_hz(),
        first_time_s: l.first_time_s(),
    };

    // Points POINT:ANGLES names are joint angles in degrees, not positions: they are kept raw.
    let angle_labels = l
        .params
        .strings_multi("POINT", "ANGLES")
        .unwrap_or_default();
    let is_angle: Vec<bool> = l
        .point_labels
        .iter()
        .map(|p| angle_labels.iter().any(|a| a.trim() == p.trim()))
        .collect();
    // Every point and channel has a label in the parameter section, so a count larger than the
    // file is corrupt; without this a file with no samples per frame could ask for billions of
    // empty channels (found by fuzzing).
    if l.points > bytes.len() || l.channels > bytes.len() {
        return Err(C3dError::Format {
            file: file.to_string(),
            offset: 0,
            expected: format!(
                "at most {} points and analog channels (the file's size)",
                bytes.len()
            ),
            found: format!("{} points, {} channels", l.points, l.channels),
        });
    }
    let mut raw_angles: Vec<Vec<[f64; 3]>> = vec![Vec::new(); l.points];
    // `vec![v; n]` builds `v` even for n = 0, so the capacities are taken only for what exists:
    // a file with no points or channels may claim any number of (empty) frames (found by fuzzing).
    let point_capacity = if l.points > 0 { l.frames } else { 0 };
    // One allocation per column, each of its final size (`vec![Vec::with_capacity(n); k]` would
    // clone the first, and a clone has no spare capacity: k − 1 columns would then grow by
    // doubling, copying themselves and faulting in fresh pages at every step).
    let mut positions: Vec<Vec<[f64; 3]>> = (0..l.points)
        .map(|_| Vec::with_capacity(point_capacity))
        .collect();
    let n_analog = if l.channels > 0 {
        l.frames * l.samples_per_frame
    } else {
        0
    };
    let mut analog: Vec<Vec<f64>> = (0..l.channels)
        .map(|_| Vec::with_capacity(n_analog))
        .collect();
    // The layout checked that the data section fits in the buffer; a file with no frames may
    // name a data block past its end (found by fuzzing), which is then simply empty.
    let data = bytes
        .get(l.data_offset..l.data_offset + l.frames * l.frame_bytes)
        .unwrap_or(&[]);
    let mut out = Columns {
        positions: &mut positions,
        raw_angles: &mut raw_angles,
        analog: &mut analog,
    };
    // One monomorphic decoding loop per word format (each closure below is its own type), so
    // the per-value conversion is inlined rather than dispatched on the format and processor
    // for every word. Intel and DEC store integers alike (little-endian); DEC floats are VAX.
    macro_rules! run {
        ($point:expr, $analog:expr) => {
            decode_frames(&l, data, axes, &is_angle, &mut out, $point, $analog)
        };
    }
    let be = p == Processor::Mips;
    match (l.float, l.unsigned_analog) {
        (true, _) => {
            match p {
                Processor::Intel => run!(
                    |b: [u8; 4]| f32::from_le_bytes(b) as f64,
                    |b: [u8; 4]| f32::from_le_bytes(b) as f64
                ),
                Processor::Mips => {
                    run!(
                        |b: [u8; 4]| f32::from_be_bytes(b) as f64,
                        |b: [u8; 4]| f32::from_be_bytes(b) as f64
                    )
                }
                Processor::Dec => run!(
                    |b: [u8; 4]| Processor::Dec.f32_from(b) as f64,
                    |b: [u8; 4]| Processor::Dec.f32_from(b) as f64
                ),
            }
        }
        (false, false) if be => {
            run!(
                |b: [u8; 2]| i16::from_be_bytes(b) as f64,
                |b: [u8; 2]| i16::from_be_bytes(b) as f64
            )
        }
        (false, false) => {
            run!(
                |b: [u8; 2]| i16::from_le_bytes(b) as f64,
                |b: [u8; 2]| i16::from_le_bytes(b) as f64
            )
        }
        (false, true) if be => {
            run!(
                |b: [u8; 2]| i16::from_be_bytes(b) as f64,
                |b: [u8; 2]| u16::from_be_bytes(b) as f64
            )
        }
        (false, true) => {
            run!(
                |b: [u8; 2]| i16::from_le_bytes(b) as f64,
                |b: [u8; 2]| u16::from_le_bytes(b) as f64
            )
        }
    }

    let (plates, used) = plates::extract(&l, &b, &mut analog, analog_time, axes)?;
    let analogs = analog
        .into_iter()
        .enumerate()
        .filter(|(c, _)| !used.contains(c))
        .map(|(c, values)| AnalogChannel {
            label: l.analog_labels[c].clone(),
            unit: l.analog_units[c].clone(),
            time: analog_time,
            values,
        })
        .collect();
    let angles = raw_angles
        .into_iter()
        .enumerate()
        .filter(|(k, _)| is_angle[*k])
        .map(|(k, values_deg)| AngleChannel {
            label: l.point_labels[k].clone(),
            time,
            values_deg,
        })
        .collect();
    // Angle points are not marker positions; every other point is kept in file order.
    let (labels, positions_m): (Vec<String>, Vec<Vec<[f64; 3]>>) = l
        .point_labels
        .iter()
        .cloned()
        .zip(positions)
        .zip(&is_angle)
        .filter(|(_, a)| !**a)
        .map(|(p, _)| p)
        .unzip();
    let markers = if l.points > 0 {
        Some(MarkerSet {
            time,
            labels,
            positions_m,
        })
    } else {
        None
    };
    Ok(Trial {
        plates,
        wrenches: Vec::new(),
        markers,
        analogs,
        events: read_events(&l),
        angles,
    })
}

/// Where the data section's values go: per point its lab-frame positions (and, for angle
/// points, the raw values), per analog channel its scaled samples.
struct Columns<'a> {
    positions: &'a mut [Vec<[f64; 3]>],
    raw_angles: &'a mut [Vec<[f64; 3]>],
    analog: &'a mut [Vec<f64>],
}

/// Decodes every frame of the data section. `point_word` reads a point word as stored (a float
/// file's coordinate, or an integer file's 16-bit word before POINT:SCALE), `analog_word` an
/// analog word as stored (before OFFSET, SCALE and GEN_SCALE); `W` is the word size.
fn decode_frames<const W: usize>(
    l: &Layout,
    data: &[u8],
    axes: &AxisMap,
    is_angle: &[bool],
    out: &mut Columns,
    point_word: impl Fn([u8; W]) -> f64,
    analog_word: impl Fn([u8; W]) -> f64,
) {
    let arr = |c: &[u8]| -> [u8; W] { std::array::from_fn(|i| c[i]) };
    for frame in data.chunks_exact(l.frame_bytes.max(1)).take(l.frames) {
        let (pts, an) = frame.split_at(l.points * 4 * W);
        for (k, pt) in pts.chunks_exact(4 * W).enumerate() {
            // Four words per point (x, y, z, residual), decoded into a stack array: this loop
            // runs points × frames times, so it must not allocate.
            let mut w = [0.0f64; 4];
            for (wi, c) in w.iter_mut().zip(pt.chunks_exact(W)) {
                *wi = if l.float {
                    point_word(arr(c))
                } else {
                    point_word(arr(c)) * l.point_scale
                };
            }
            // The residual word: negative means "not valid" whatever the coordinates say. In
            // float files it is a float holding the integer word, whose sign is the float's.
            let residual = if l.float {
                w[3]
            } else {
                point_word(arr(&pt[3 * W..]))
            };
            if is_angle[k] {
                out.raw_angles[k].push(if residual < 0.0 {
                    [f64::NAN; 3]
                } else {
                    [w[0], w[1], w[2]]
                });
            }
            let v = if residual < 0.0 {
                [f64::NAN; 3]
            } else {
                axes.to_lab([w[0] * l.unit_m, w[1] * l.unit_m, w[2] * l.unit_m])
            };
            out.positions[k].push(v);
        }
        for sample in an
            .chunks_exact((l.channels * W).max(1))
            .take(l.samples_per_frame)
        {
            for ((raw, col), (off, scale)) in sample
                .chunks_exact(W)
                .zip(out.analog.iter_mut())
                .zip(l.analog_offset.iter().zip(&l.analog_scale))
            {
                col.push((analog_word(arr(raw)) - off) * scale * l.gen_scale);
            }
        }
    }
}
