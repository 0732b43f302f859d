//! The C3D writer: a [`Trial`] as a C3D file that ezc3d, BTK, Nexus and this module read back.
//!
//! Layout written (deterministic: no clock, no host data; every padding byte zero):
//! - block 1: the header (parameter section at block 2, no header events, key 12345 for
//!   four-character event labels); block 2 onwards: parameters; then the data.
//! - POINT: file-frame coordinates in mm (`axes` inverted), UNITS "mm", SCALE −0.1 (negative =
//!   float data; the magnitude is the residual unit), RATE, FRAMES, LONG_FRAMES, LABELS
//!   (LABELS2… past 255). The residual word is 0 for a valid point and −1 for a gap (any NaN
//!   coordinate), whose coordinates are written as 0 as Vicon does.
//! - ANALOG: each plate's Fx Fy Fz (N) and Mx My Mz (N·mm, as Vicon Nexus writes them, so
//!   readers that assume C3D's usual N·mm get the right CoP), with C3D's sign (the plate's
//!   reaction on the subject, i.e. minus gaitlab's channels; see [`super::plates`]),
//!   labelled `Force.Fx<n>` … `Moment.Mz<n>`, then the trial's extra analog channels with
//!   their units. SCALE 1, OFFSET 0, GEN_SCALE 1, FORMAT "SIGNED"; float values are the channel
//!   values themselves. The analog rate must be an integer multiple of the point rate (samples
//!   per frame).
//! - FORCE_PLATFORM: USED, TYPE 2 for every plate (TYPE 3 and 4 plates are already resolved
//!   into six components in a [`Trial`]), ZERO 0 0 (no baseline to subtract), CORNERS and ORIGIN
//!   in mm (ORIGIN = surface centre relative to the sensor, the C3D manual's sign, i.e.
//!   `−origin_m`), CHANNEL, and LABELS (the plate labels; other readers ignore it).
//! - EVENT (when the trial has events): USED, LABELS, CONTEXTS "Left"/"Right"/"General", TIMES as
//!   (minutes, seconds) pairs.
//! - TRIAL: ACTUAL_START_FIELD / ACTUAL_END_FIELD, each as two 16-bit halves (low first), so
//!   trials past 65535 frames and late first frames survive. MANUFACTURER: gaitlab.
//!
//! Marker and analog clocks must start at the same time, a whole number of point frames from 0.
//! Anything C3D cannot hold is an `InvalidInput` error naming the field, never silently changed.

use super::bytes::Processor;
use super::header::Header;
use super::params::{GroupOut, Value, encode as encode_params};
use super::plates::REACTION_SIGN;
use crate::frame::AxisMap;
use crate::trial::{Side, TimeBase, Trial};
use std::io;

/// The number format of the data section.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Float,
    /// 16-bit integers with per-file point scale and per-channel analog scale (used by tests to
    /// exercise the integer reader; gaitlab writes float files).
    Int,
}

fn invalid(msg: impl Into<String>) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, msg.into())
}

/// A list parameter split into NAME, NAME2, … chunks of at most 255 entries.
fn split<T: Clone>(
    name: &str,
    values: &[T],
    make: impl Fn(Vec<T>) -> Value,
) -> Vec<(String, Value, String)> {
    let mut out = Vec::new();
    let chunks: Vec<&[T]> = if values.is_empty() {
        vec![&[]]
    } else {
        values.chunks(255).collect()
    };
    for (k, chunk) in chunks.into_iter().enumerate() {
        let n = if k == 0 {
            name.to_string()
        } else {
            format!("{name}{}", k + 1)
        };
        out.push((n, make(chunk.to_vec()), String::new()));
    }
    out
}

fn strings(v: Vec<String>) -> Value {
    Value::Strings {
        values: v,
        scalar: false,
    }
}
fn one_string(s: &str) -> Value {
    Value::Strings {
        values: vec![s.to_string()],
        scalar: true,
    }
}
fn int(v: u16) -> Value {
    Value::Ints {
        values: vec![v as i16],
        dims: vec![],
    }
}
fn float(v: f32) -> Value {
    Value::Floats {
        values: vec![v],
        dims: vec![],
    }
}
fn p(name: &str, v: Value) -> (String, Value, String) {
    (name.to_string(), v, String::new())
}
fn to_u16(v: usize, what: &str) -> io::Result<u16> {
    u16::try_from(v).map_err(|_| invalid(format!("{what} is {v}; C3D stores at most 65535")))
}
/// A 32-bit count as C3D's two 16-bit halves, low half first.
fn halves(v: u64) -> Value {
    Value::Ints {
        values: vec![
            (v & 0xffff) as u16 as i16,
            ((v >> 16) & 0xffff) as u16 as i16,
        ],
        dims: vec![2],
    }
}
/// f32 with −0.0 made +0.0, so equal values always give equal bytes.
fn f32c(v: f64) -> f32 {
    (v as f32) + 0.0
}

struct Channel<'a> {
    label: String,
    unit: String,
    values: &'a [f64],
    /// File value = channel value × factor (−1 for the reaction sign, ×1000 for N·m → N·mm).
    factor: f64,
}

/// Encodes a trial as C3D bytes.
pub fn encode(
    trial: &Trial,
    axes: &AxisMap,
    format: Format,
    proc_: Processor,
) -> io::Result<Vec<u8>> {
    axes.validate().map_err(invalid)?;

    // Clocks: every analog stream (plates and extra channels) must share one clock and length.
    let mut analog_clock: Option<(TimeBase, usize, String)> = None;
    let mut check_analog = |time: TimeBase, len: usize, what: String| -> io::Result<()> {
        match &analog_clock {
            None => {
                analog_clock = Some((time, len, what));
                Ok(())
            }
            Some((t, n, w)) => {
                if (t.rate_hz - time.rate_hz).abs() > 1e-9 * t.rate_hz
                    || (t.first_time_s - time.first_time_s).abs() > 1e-9
                    || *n != len
                {
                    Err(invalid(format!(
                        "{what} ({} Hz from {} s, {len} samples) does not share the clock of {w} ({} Hz from {} s, {n} samples); C3D analog channels share one clock",
                        time.rate_hz, time.first_time_s, t.rate_hz, t.first_time_s
                    )))
                } else {
                    Ok(())
                }
            }
        }
    };
    for plate in &trial.plates {
        let c = &plate.channels;
        let n = c.fz_n.len();
        if [
            c.fx_n.len(),
            c.fy_n.len(),
            c.mx_nm.len(),
            c.my_nm.len(),
            c.mz_nm.len(),
        ]
        .iter()
        .any(|&k| k != n)
        {
            return Err(invalid(format!(
                "plate {}: its six channels have different lengths",
                plate.label
            )));
        }
        if plate.origin_m[2] < 0.0 {
            return Err(invalid(format!(
                "plate {}: origin_m z = {} < 0 (sensor above the surface); C3D readers (ezc3d, BTK) flip a positive ORIGIN z, so this cannot be written unambiguously",
                plate.label, plate.origin_m[2]
            )));
        }
        check_analog(plate.time, n, format!("plate {}", plate.label))?;
    }
    for a in &trial.analogs {
        check_analog(
            a.time,
            a.values.len(),
            format!("analog channel {}", a.label),
        )?;
    }

    let (point_time, frames) = match (&trial.markers, &analog_clock) {
        (Some(m), _) => {
            let n = m.frames();
            if let Some(i) = m.positions_m.iter().position(|v| v.len() != n) {
                return Err(invalid(format!(
                    "marker {} has {} frames, the first marker {n}",
                    m.labels[i],
                    m.positions_m[i].len()
                )));
            }
            if m.labels.len() != m.positions_m.len() {
                return Err(invalid(format!(
                    "{} marker labels for {} trajectories",
                    m.labels.len(),
                    m.positions_m.len()
                )));
            }
            (m.time, n)
        }
        (None, Some((t, n, _))) => (*t, *n),
        (None, None) => {
            return Err(invalid(
                "the trial has no markers, plates or analog channels to write",
            ));
        }
    };
    let rate = point_time.rate_hz;
    if !(rate.is_finite() && rate > 0.0) {
        return Err(invalid(format!("point rate {rate} Hz is not positive")));
    }
    let spf = match &analog_clock {
        None => 0,
        Some((t, n, what)) => {
            let ratio = t.rate_hz / rate;
            let k = ratio.round();
            if k < 1.0 || (ratio - k).abs() > 1e-9 * ratio {
                return Err(invalid(format!(
                    "{what}: analog rate {} Hz is not an integer multiple of the point rate {rate} Hz",
                    t.rate_hz
                )));
            }
            if (t.first_time_s - point_time.first_time_s).abs() > 1e-9 {
                return Err(invalid(format!(
                    "{what} starts at {} s but the markers at {} s; C3D clocks start together",
                    t.first_time_s, point_time.first_time_s
                )));
            }
            let k = k as usize;
            if *n != frames * k {
                return Err(invalid(format!(
                    "{what} has {n} samples, expected {frames} frames × {k}"
                )));
            }
            k
        }
    };
    let start = point_time.first_time_s * rate;
    if !(start >= -1e-6 && start < u32::MAX as f64 && (start - start.round()).abs() <= 1e-6) {
        return Err(invalid(format!(
            "first time {} s is not a whole number of frames at {rate} Hz from 0",
            point_time.first_time_s
        )));
    }
    let first_frame = start.round() as u64 + 1;
    let last_frame = first_frame + frames as u64 - 1;
    // TRIAL:ACTUAL_*_FIELD hold 32 bits (two 16-bit halves).
    if last_frame > u32::MAX as u64 {
        return Err(invalid(format!(
            "frames {first_frame} to {last_frame} do not fit C3D's 32-bit frame numbers"
        )));
    }

    // Channels: plates first (six each), then the extra analog channels.
    let mut channels: Vec<Channel> = Vec::new();
    for (i, plate) in trial.plates.iter().enumerate() {
        let c = &plate.channels;
        let n = i + 1;
        for (label, unit, values, factor) in [
            (format!("Force.Fx{n}"), "N", &c.fx_n, REACTION_SIGN),
            (format!("Force.Fy{n}"), "N", &c.fy_n, REACTION_SIGN),
            (format!("Force.Fz{n}"), "N", &c.fz_n, REACTION_SIGN),
            (
                format!("Moment.Mx{n}"),
                "Nmm",
                &c.mx_nm,
                1000.0 * REACTION_SIGN,
            ),
            (
                format!("Moment.My{n}"),
                "Nmm",
                &c.my_nm,
                1000.0 * REACTION_SIGN,
            ),
            (
                format!("Moment.Mz{n}"),
                "Nmm",
                &c.mz_nm,
                1000.0 * REACTION_SIGN,
            ),
        ] {
            channels.push(Channel {
                label,
                unit: unit.to_string(),
                values,
                factor,
            });
        }
    }
    for a in &trial.analogs {
        channels.push(Channel {
            label: a.label.clone(),
            unit: a.unit.clone(),
            values: &a.values,
            factor: 1.0,
        });
    }

    let markers = trial.markers.as_ref();
    let n_points = markers.map_or(0, |m| m.labels.len());
    let file_mm = |v: [f64; 3]| {
        let f = axes.to_file(v);
        [f[0] * 1000.0, f[1] * 1000.0, f[2] * 1000.0]
    };

    // Scales: float files store values as they are; integer files use the smallest scale that
    // keeps the largest magnitude within ±32000.
    let int_scale = |max: f64| {
        if max > 0.0 && max.is_finite() {
            (max / 32000.0) as f32
        } else {
            1.0f32
        }
    };
    let point_scale: f32 = match format {
        Format::Float => -0.1,
        Format::Int => {
            let max = markers
                .map(|m| {
                    m.positions_m
                        .iter()
                        .flatten()
                        .map(|&v| file_mm(v))
                        .flat_map(|v| v.into_iter())
                        .filter(|x| x.is_finite())
                        .fold(0.0f64, |a, x| a.max(x.abs()))
                })
                .unwrap_or(0.0);
            int_scale(max)
        }
    };
    let analog_scale: Vec<f32> = channels
        .iter()
        .map(|c| match format {
            Format::Float => 1.0,
            Format::Int => int_scale(
                c.values
                    .iter()
                    .filter(|x| x.is_finite())
                    .fold(0.0f64, |a, &x| a.max((x * c.factor).abs())),
            ),
        })
        .collect();

    let analog_per_frame = to_u16(
        channels.len() * spf,
        "analog values per frame (channels × samples per frame)",
    )?;
    to_u16(n_points, "the number of markers")?;
    let spf16 = to_u16(spf, "analog samples per frame")?;

    let build = |data_start: u16| -> io::Result<Vec<u8>> {
        let mut groups = Vec::new();
        let labels: Vec<String> = markers.map_or(Vec::new(), |m| m.labels.clone());
        let mut point = vec![
            p("USED", int(n_points as u16)),
            p("SCALE", float(point_scale)),
            p("RATE", float(rate as f32)),
            p("DATA_START", int(data_start)),
            p("FRAMES", int(frames.min(65535) as u16)),
            p("LONG_FRAMES", float(frames as f32)),
            p("UNITS", one_string("mm")),
        ];
        point.extend(split("LABELS", &labels, strings));
        groups.push(GroupOut {
            id: 1,
            name: "POINT",
            description: "3-D point parameters",
            params: point,
        });

        let mut analog = vec![
            p("USED", int(channels.len() as u16)),
            p("RATE", float((rate * spf as f64) as f32)),
            p("GEN_SCALE", float(1.0)),
            p("FORMAT", one_string("SIGNED")),
        ];
        analog.extend(split(
            "LABELS",
            &channels.iter().map(|c| c.label.clone()).collect::<Vec<_>>(),
            strings,
        ));
        analog.extend(split(
            "UNITS",
            &channels.iter().map(|c| c.unit.clone()).collect::<Vec<_>>(),
            strings,
        ));
        analog.extend(split("SCALE", &analog_scale, |v| {
            let n = v.len();
            Value::Floats {
                values: v,
                dims: vec![n],
            }
        }));
        analog.extend(split("OFFSET", &vec![0i16; channels.len()], |v| {
            let n = v.len();
            Value::Ints {
                values: v,
                dims: vec![n],
            }
        }));
        groups.push(GroupOut {
            id: 2,
            name: "ANALOG",
            description: "Analog data parameters",
            params: analog,
        });

        let np = trial.plates.len();
        let mut corners = Vec::with_capacity(12 * np);
        let mut origins = Vec::with_capacity(3 * np);
        let mut chans = Vec::with_capacity(6 * np);
        for (i, plate) in trial.plates.iter().enumerate() {
            for c in &plate.corners_m {
                corners.extend(file_mm(*c).iter().map(|&x| f32c(x)));
            }
            origins.extend(plate.origin_m.iter().map(|&x| f32c(-x * 1000.0)));
            chans.extend((1..=6).map(|k| (6 * i + k) as i16));
        }
        if np > 255 {
            return Err(invalid(format!(
                "{np} force plates; C3D's parameter dimensions hold at most 255"
            )));
        }
        let fp = vec![
            p("USED", int(np as u16)),
            p(
                "TYPE",
                Value::Ints {
                    values: vec![2; np],
                    dims: vec![np],
                },
            ),
            p(
                "ZERO",
                Value::Ints {
                    values: vec![0, 0],
                    dims: vec![2],
                },
            ),
            p(
                "CORNERS",
                Value::Floats {
                    values: corners,
                    dims: vec![3, 4, np],
                },
            ),
            p(
                "ORIGIN",
                Value::Floats {
                    values: origins,
                    dims: vec![3, np],
                },
            ),
            p(
                "CHANNEL",
                Value::Ints {
                    values: chans,
                    dims: vec![6, np],
                },
            ),
            p(
                "LABELS",
                strings(trial.plates.iter().map(|x| x.label.clone()).collect()),
            ),
        ];
        groups.push(GroupOut {
            id: 3,
            name: "FORCE_PLATFORM",
            description: "Force platform parameters",
            params: fp,
        });

        if !trial.events.is_empty() {
            let ne = trial.events.len();
            if ne > 255 {
                return Err(invalid(format!(
                    "{ne} events; C3D's EVENT:TIMES holds at most 255"
                )));
            }
            let mut times = Vec::with_capacity(2 * ne);
            for e in &trial.events {
                if !e.time_s.is_finite() {
                    return Err(invalid(format!(
                        "event {} has time {} s",
                        e.label, e.time_s
                    )));
                }
                let minutes = (e.time_s / 60.0).floor();
                times.push(f32c(minutes));
                times.push(f32c(e.time_s - 60.0 * minutes));
            }
            let contexts = trial
                .events
                .iter()
                .map(|e| match e.side {
                    Some(Side::Left) => "Left".to_string(),
                    Some(Side::Right) => "Right".to_string(),
                    None => "General".to_string(),
                })
                .collect();
            groups.push(GroupOut {
                id: 4,
                name: "EVENT",
                description: "Event parameters",
                params: vec![
                    p("USED", int(ne as u16)),
                    p("CONTEXTS", strings(contexts)),
                    p(
                        "LABELS",
                        strings(trial.events.iter().map(|e| e.label.clone()).collect()),
                    ),
                    p(
                        "TIMES",
                        Value::Floats {
                            values: times,
                            dims: vec![2, ne],
                        },
                    ),
                ],
            });
        }
        groups.push(GroupOut {
            id: 5,
            name: "TRIAL",
            description: "Trial parameters",
            params: vec![
                p("ACTUAL_START_FIELD", halves(first_frame)),
                p(
                    "ACTUAL_END_FIELD",
                    halves(last_frame.max(first_frame.saturating_sub(1))),
                ),
            ],
        });
        groups.push(GroupOut {
            id: 6,
            name: "MANUFACTURER",
            description: "Software that wrote the file",
            params: vec![
                p("COMPANY", one_string("gaitlab")),
                p("SOFTWARE", one_string("gaitlab-ingest")),
                p("VERSION_LABEL", one_string(env!("CARGO_PKG_VERSION"))),
            ],
        });
        encode_params(proc_, &groups).map_err(invalid)
    };
    // DATA_START's value does not change the section's size, so encode once to count blocks.
    let blocks = build(0)?.len() / 512;
    let data_start = to_u16(2 + blocks, "the data start block")?;
    let params = build(data_start)?;

    let header = Header {
        param_block: 2,
        points: n_points as u16,
        analog_per_frame,
        first_frame: first_frame.min(65535) as u16,
        last_frame: if frames == 0 {
            (first_frame - 1).min(65535) as u16
        } else {
            last_frame.min(65535) as u16
        },
        max_gap: 0,
        scale: point_scale,
        data_start,
        analog_samples_per_frame: spf16,
        frame_rate: rate as f32,
        events: Vec::new(),
    };

    let word = match format {
        Format::Float => 4,
        Format::Int => 2,
    };
    let frame_bytes = (n_points * 4 + channels.len() * spf) * word;
    let mut out = Vec::with_capacity(512 + params.len() + frames * frame_bytes + 512);
    out.extend_from_slice(&header.encode(proc_));
    out.extend_from_slice(&params);
    let put = |out: &mut Vec<u8>, v: f64, scale: f32| match format {
        Format::Float => out.extend_from_slice(&proc_.f32_to(v as f32)),
        Format::Int => {
            let q = if v.is_finite() {
                (v / scale as f64).round().clamp(-32768.0, 32767.0) as i16
            } else {
                0
            };
            out.extend_from_slice(&proc_.u16_to(q as u16));
        }
    };
    for f in 0..frames {
        if let Some(m) = markers {
            for traj in &m.positions_m {
                let v = traj[f];
                if v.iter().all(|x| x.is_finite()) {
                    let mm = file_mm(v);
                    for x in mm {
                        put(&mut out, x + 0.0, point_scale);
                    }
                    put(&mut out, 0.0, 1.0);
                } else {
                    for _ in 0..3 {
                        put(&mut out, 0.0, 1.0);
                    }
                    put(&mut out, -1.0, 1.0);
                }
            }
        }
        for s in 0..spf {
            for (c, ch) in channels.iter().enumerate() {
                put(
                    &mut out,
                    ch.values[f * spf + s] * ch.factor,
                    analog_scale[c],
                );
            }
        }
    }
    // Pad the data to a whole block, as C3D files are read in 512-byte blocks.
    out.resize(out.len().div_ceil(512) * 512, 0);
    Ok(out)
}
