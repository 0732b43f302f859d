//! MCAP trials: gaitlab's own MCAP trial schema written and read back exactly, and a lister that
//! names the channels of any MCAP (ROS 1/2, Foxglove, …) without decoding their messages.
//!
//! The schema is documented in docs/mcap-schema.md; in short: a metadata record `gaitlab.trial`
//! marks the file; every channel is JSON-encoded (`json` messages, `jsonschema` schemas); one
//! channel per force plate (`/force_plate/{n}`, raw six channels in plate axes, geometry and
//! clock in the channel metadata), one for the marker set (`/markers`, lab frame, m), one per
//! resolved wrench (`/wrench/{n}`), one per extra analog channel (`/analog/{n}`), and `/events`.
//! Samples are batched ([`PLATE_BATCH`] plate samples per message = 10 ms at 2000 Hz) so files
//! stay small; chunks are zstd-compressed.
//!
//! Exactness: every float is written in its shortest round-trip form and read with a correctly
//! rounded parser (serde_json's `float_roundtrip`), so a trial reads back bit for bit. NaN (a gap)
//! is JSON `null`; infinities are refused on write because JSON cannot carry them. The sample
//! clock is exact from the channel metadata (`rate_hz`, `first_time_s`) and each message's
//! `first_sample`; `log_time` is derived from it (ns, clamped at 0) for viewers only.
//!
//! Determinism: no clocks are read, messages are ordered by (log_time, channel, sequence), and
//! zstd runs single-threaded (its multi-threaded framing depends on the worker count), so equal
//! trials give equal bytes.
//!
//! Reading walks the records itself (with the `mcap` crate parsing each record and chunk) so
//! every error can name the byte offset of the record, or of the chunk that holds it.

use crate::trial::{
    AnalogChannel, FileEvent, ForcePlate, MarkerSet, PlateChannels, PlateType, Side, TimeBase,
    Trial, WrenchStream,
};
use mcap::records::{MessageHeader, Metadata, Record};
use serde::{Deserialize, Serialize, de::DeserializeOwned};
use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

/// Plate samples per message (10 ms at 2000 Hz).
pub const PLATE_BATCH: usize = 20;
/// Analog and wrench samples per message.
pub const ANALOG_BATCH: usize = 20;
/// Marker frames per message (one frame, so a viewer shows one message per frame).
pub const MARKER_BATCH: usize = 1;
/// The metadata record that marks a gaitlab trial, and the version of the schema it holds.
pub const TRIAL_METADATA: &str = "gaitlab.trial";
pub const FORMAT_VERSION: u32 = 1;

const SCHEMA_PLATE: &str = "gaitlab.ForcePlateSamples";
const SCHEMA_MARKERS: &str = "gaitlab.MarkerFrames";
const SCHEMA_WRENCH: &str = "gaitlab.WrenchSamples";
const SCHEMA_ANALOG: &str = "gaitlab.AnalogSamples";
const SCHEMA_EVENT: &str = "gaitlab.Event";

/// An MCAP that cannot be written, read or listed.
#[derive(Debug, thiserror::Error)]
pub enum McapError {
    #[error("{}: cannot read the file: {source}", .path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: not an MCAP file: the first 8 bytes are not the MCAP magic", .path.display())]
    NotMcap { path: PathBuf },
    #[error("{}: truncated at byte {offset}: expected {expected}", .path.display())]
    Truncated {
        path: PathBuf,
        offset: u64,
        expected: String,
    },
    #[error("{}: byte {offset}: malformed {what}: {source}", .path.display())]
    Corrupt {
        path: PathBuf,
        offset: u64,
        what: String,
        #[source]
        source: mcap::McapError,
    },
    #[error("{}: not a gaitlab trial MCAP: {reason}", .path.display())]
    NotGaitlab { path: PathBuf, reason: String },
    #[error("{}: byte {offset}: channel {topic}: {problem}", .path.display())]
    BadChannel {
        path: PathBuf,
        offset: u64,
        topic: String,
        problem: String,
    },
    #[error("{}: byte {offset}: {what}", .path.display())]
    Unexpected {
        path: PathBuf,
        offset: u64,
        what: String,
    },
    #[error("cannot write the trial as MCAP: {0}")]
    InvalidTrial(String),
    #[error("writing MCAP: {0}")]
    Write(#[from] mcap::McapError),
}

/// One channel of an MCAP as [`list_channels`] reports it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    /// `None` for a channel without a schema.
    pub schema_name: Option<String>,
    pub schema_encoding: Option<String>,
    pub message_count: u64,
}

// ---------------------------------------------------------------------------------------------
// Message payloads. `Option<f64>` carries NaN as null.

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlateMsg {
    first_sample: u64,
    fx_n: Vec<Option<f64>>,
    fy_n: Vec<Option<f64>>,
    fz_n: Vec<Option<f64>>,
    mx_nm: Vec<Option<f64>>,
    my_nm: Vec<Option<f64>>,
    mz_nm: Vec<Option<f64>>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MarkerMsg {
    first_frame: u64,
    /// `[frame][marker][xyz]`.
    positions_m: Vec<Vec<[Option<f64>; 3]>>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WrenchMsg {
    first_sample: u64,
    grf_n: Vec<[Option<f64>; 3]>,
    cop_m: Vec<[Option<f64>; 3]>,
    free_moment_nm: Vec<Option<f64>>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct AnalogMsg {
    first_sample: u64,
    values: Vec<Option<f64>>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct EventMsg {
    label: String,
    side: Option<Side>,
    time_s: f64,
}

fn opt(x: f64) -> Option<f64> {
    if x.is_nan() { None } else { Some(x) }
}
fn opt3(v: [f64; 3]) -> [Option<f64>; 3] {
    v.map(opt)
}
fn val(x: Option<f64>) -> f64 {
    x.unwrap_or(f64::NAN)
}
fn val3(v: [Option<f64>; 3]) -> [f64; 3] {
    v.map(val)
}

const NUM: &str = r#"{"type":["number","null"]}"#;

fn json_schema(title: &str, description: &str, properties: &[(&str, String)]) -> Vec<u8> {
    let props: Vec<String> = properties
        .iter()
        .map(|(k, v)| format!("\"{k}\":{v}"))
        .collect();
    let required: Vec<String> = properties.iter().map(|(k, _)| format!("\"{k}\"")).collect();
    format!(
        r#"{{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"{title}","description":"{description}","type":"object","additionalProperties":false,"required":[{}],"properties":{{{}}}}}"#,
        required.join(","),
        props.join(",")
    )
    .into_bytes()
}

fn array_of(item: &str) -> String {
    format!(r#"{{"type":"array","items":{item}}}"#)
}

fn vec3() -> String {
    format!(r#"{{"type":"array","items":{NUM},"minItems":3,"maxItems":3}}"#)
}

const INDEX: &str = r#"{"type":"integer","minimum":0}"#;

// ---------------------------------------------------------------------------------------------
// Writing

fn invalid(m: String) -> McapError {
    McapError::InvalidTrial(m)
}

fn check_clock(what: &str, t: &TimeBase) -> Result<(), McapError> {
    if !(t.rate_hz.is_finite() && t.rate_hz > 0.0 && t.first_time_s.is_finite()) {
        return Err(invalid(format!(
            "{what}: clock {t:?} needs a positive rate and a finite first time"
        )));
    }
    Ok(())
}

fn check_values<'a>(
    what: &str,
    values: impl IntoIterator<Item = &'a f64>,
) -> Result<(), McapError> {
    if values.into_iter().any(|x| x.is_infinite()) {
        return Err(invalid(format!(
            "{what}: holds an infinite value, which JSON cannot carry"
        )));
    }
    Ok(())
}

fn log_time(t: &TimeBase, first: usize) -> u64 {
    ns(t.time_s(first))
}

fn ns(t_s: f64) -> u64 {
    // Viewers need a non-negative time; gaitlab itself re-derives time from the sample index.
    if t_s > 0.0 {
        (t_s * 1e9).round() as u64
    } else {
        0
    }
}

fn clock_meta(m: &mut BTreeMap<String, String>, t: &TimeBase, count_key: &str, count: usize) {
    m.insert("rate_hz".into(), format!("{}", t.rate_hz));
    m.insert("first_time_s".into(), format!("{}", t.first_time_s));
    m.insert(count_key.into(), count.to_string());
}

struct Pending {
    log_time: u64,
    channel: u16,
    sequence: u32,
    data: Vec<u8>,
}

fn push(
    pending: &mut Vec<Pending>,
    channel: u16,
    sequence: &mut u32,
    log_time: u64,
    data: Vec<u8>,
) {
    pending.push(Pending {
        log_time,
        channel,
        sequence: *sequence,
        data,
    });
    *sequence += 1;
}

/// Queues `n` samples of one channel as messages of `batch` samples each: `make(first, range)`
/// builds the message for samples `range` (whose first is `first`), stamped on `time`.
fn push_batched<T: Serialize>(
    pending: &mut Vec<Pending>,
    channel: u16,
    time: &TimeBase,
    n: usize,
    batch: usize,
    make: impl Fn(usize, std::ops::Range<usize>) -> T,
) -> Result<(), McapError> {
    let mut seq = 0;
    for first in (0..n).step_by(batch) {
        let msg = make(first, first..(first + batch).min(n));
        push(
            pending,
            channel,
            &mut seq,
            log_time(time, first),
            to_json(&msg)?,
        );
    }
    Ok(())
}

fn to_json<T: Serialize>(v: &T) -> Result<Vec<u8>, McapError> {
    serde_json::to_vec(v).map_err(|e| invalid(format!("cannot encode a message as JSON: {e}")))
}

fn plate_type_name(t: PlateType) -> String {
    serde_json::to_value(t)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// Writes `trial` as a gaitlab MCAP (see the module comment and docs/mcap-schema.md).
pub fn write<W: Write + Seek>(trial: &Trial, out: W) -> Result<(), McapError> {
    let opts = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .profile("gaitlab")
        .library("gaitlab-ingest");
    let mut w = opts.create(out)?;
    w.write_metadata(&Metadata {
        name: TRIAL_METADATA.into(),
        metadata: [("format_version".to_string(), FORMAT_VERSION.to_string())]
            .into_iter()
            .collect(),
    })?;
    let mut pending: Vec<Pending> = Vec::new();

    if !trial.plates.is_empty() {
        let schema = w.add_schema(
            SCHEMA_PLATE,
            "jsonschema",
            &json_schema(
                SCHEMA_PLATE,
                "Consecutive force-plate samples in plate axes: force and moment on the plate about the sensor origin (N, N·m); null is a gap.",
                &[
                    ("first_sample", INDEX.to_string()),
                    ("fx_n", array_of(NUM)),
                    ("fy_n", array_of(NUM)),
                    ("fz_n", array_of(NUM)),
                    ("mx_nm", array_of(NUM)),
                    ("my_nm", array_of(NUM)),
                    ("mz_nm", array_of(NUM)),
                ],
            ),
        )?;
        for (k, p) in trial.plates.iter().enumerate() {
            let what = format!("force plate {:?}", p.label);
            check_clock(&what, &p.time)?;
            let c = &p.channels;
            let n = c.len();
            if [
                c.fx_n.len(),
                c.fy_n.len(),
                c.mx_nm.len(),
                c.my_nm.len(),
                c.mz_nm.len(),
            ] != [n; 5]
            {
                return Err(invalid(format!(
                    "{what}: the six channels differ in length"
                )));
            }
            for ch in [&c.fx_n, &c.fy_n, &c.fz_n, &c.mx_nm, &c.my_nm, &c.mz_nm] {
                check_values(&what, ch)?;
            }
            if p.corners_m
                .iter()
                .flatten()
                .chain(&p.origin_m)
                .any(|x| !x.is_finite())
            {
                return Err(invalid(format!(
                    "{what}: corners and origin must be finite"
                )));
            }
            let mut meta = BTreeMap::new();
            meta.insert("index".into(), (k + 1).to_string());
            meta.insert("label".into(), p.label.clone());
            meta.insert("plate_type".into(), plate_type_name(p.plate_type));
            meta.insert(
                "corners_m".into(),
                String::from_utf8(to_json(&p.corners_m)?).unwrap_or_default(),
            );
            meta.insert(
                "origin_m".into(),
                String::from_utf8(to_json(&p.origin_m)?).unwrap_or_default(),
            );
            meta.insert(
                "axes".into(),
                "plate; corners in the lab frame (x forward, y up, z right)".into(),
            );
            clock_meta(&mut meta, &p.time, "samples", n);
            let id = w.add_channel(schema, &format!("/force_plate/{}", k + 1), "json", &meta)?;
            push_batched(&mut pending, id, &p.time, n, PLATE_BATCH, |first, r| {
                let conv = |v: &[f64]| v[r.clone()].iter().copied().map(opt).collect();
                PlateMsg {
                    first_sample: first as u64,
                    fx_n: conv(&c.fx_n),
                    fy_n: conv(&c.fy_n),
                    fz_n: conv(&c.fz_n),
                    mx_nm: conv(&c.mx_nm),
                    my_nm: conv(&c.my_nm),
                    mz_nm: conv(&c.mz_nm),
                }
            })?;
        }
    }

    if let Some(m) = &trial.markers {
        check_clock("marker set", &m.time)?;
        let frames = m.frames();
        if m.labels.len() != m.positions_m.len() || m.positions_m.iter().any(|p| p.len() != frames)
        {
            return Err(invalid(
                "marker set is ragged: every label needs one position per frame".into(),
            ));
        }
        check_values("marker set", m.positions_m.iter().flatten().flatten())?;
        let schema = w.add_schema(
            SCHEMA_MARKERS,
            "jsonschema",
            &json_schema(
                SCHEMA_MARKERS,
                "Consecutive marker frames: positions_m[frame][marker] = [x, y, z] in the gaitlab lab frame (x forward, y up, z right), m, in the order of the channel's labels; null is a gap.",
                &[("first_frame", INDEX.to_string()), ("positions_m", array_of(&array_of(&vec3())))],
            ),
        )?;
        let mut meta = BTreeMap::new();
        meta.insert(
            "labels".into(),
            String::from_utf8(to_json(&m.labels)?).unwrap_or_default(),
        );
        meta.insert("axes".into(), "lab (x forward, y up, z right), m".into());
        clock_meta(&mut meta, &m.time, "frames", frames);
        let id = w.add_channel(schema, "/markers", "json", &meta)?;
        push_batched(
            &mut pending,
            id,
            &m.time,
            frames,
            MARKER_BATCH,
            |first, r| MarkerMsg {
                first_frame: first as u64,
                positions_m: r
                    .map(|i| m.positions_m.iter().map(|track| opt3(track[i])).collect())
                    .collect(),
            },
        )?;
    }

    if !trial.wrenches.is_empty() {
        let schema = w.add_schema(
            SCHEMA_WRENCH,
            "jsonschema",
            &json_schema(
                SCHEMA_WRENCH,
                "Consecutive resolved ground reactions on the body, lab frame: force (N), centre of pressure (m, null where undefined), free moment about the lab vertical (N·m).",
                &[
                    ("first_sample", INDEX.to_string()),
                    ("grf_n", array_of(&vec3())),
                    ("cop_m", array_of(&vec3())),
                    ("free_moment_nm", array_of(NUM)),
                ],
            ),
        )?;
        for (k, s) in trial.wrenches.iter().enumerate() {
            let what = format!("wrench {:?}", s.label);
            check_clock(&what, &s.time)?;
            let n = s.grf_n.len();
            if s.cop_m.len() != n || s.free_moment_nm.len() != n {
                return Err(invalid(format!(
                    "{what}: force, CoP and free moment differ in length"
                )));
            }
            check_values(
                &what,
                s.grf_n
                    .iter()
                    .flatten()
                    .chain(s.cop_m.iter().flatten())
                    .chain(&s.free_moment_nm),
            )?;
            let mut meta = BTreeMap::new();
            meta.insert("index".into(), (k + 1).to_string());
            meta.insert("label".into(), s.label.clone());
            meta.insert(
                "side".into(),
                s.side.map_or(String::new(), |x| x.as_str().to_string()),
            );
            meta.insert("axes".into(), "lab (x forward, y up, z right)".into());
            clock_meta(&mut meta, &s.time, "samples", n);
            let id = w.add_channel(schema, &format!("/wrench/{}", k + 1), "json", &meta)?;
            push_batched(&mut pending, id, &s.time, n, ANALOG_BATCH, |first, r| {
                WrenchMsg {
                    first_sample: first as u64,
                    grf_n: s.grf_n[r.clone()].iter().map(|v| opt3(*v)).collect(),
                    cop_m: s.cop_m[r.clone()].iter().map(|v| opt3(*v)).collect(),
                    free_moment_nm: s.free_moment_nm[r].iter().copied().map(opt).collect(),
                }
            })?;
        }
    }

    if !trial.analogs.is_empty() {
        let schema = w.add_schema(
            SCHEMA_ANALOG,
            "jsonschema",
            &json_schema(
                SCHEMA_ANALOG,
                "Consecutive samples of one analog channel, in the unit of the channel's metadata; null is a gap.",
                &[("first_sample", INDEX.to_string()), ("values", array_of(NUM))],
            ),
        )?;
        for (k, a) in trial.analogs.iter().enumerate() {
            let what = format!("analog channel {:?}", a.label);
            check_clock(&what, &a.time)?;
            check_values(&what, &a.values)?;
            let n = a.values.len();
            let mut meta = BTreeMap::new();
            meta.insert("index".into(), (k + 1).to_string());
            meta.insert("label".into(), a.label.clone());
            meta.insert("unit".into(), a.unit.clone());
            clock_meta(&mut meta, &a.time, "samples", n);
            let id = w.add_channel(schema, &format!("/analog/{}", k + 1), "json", &meta)?;
            push_batched(&mut pending, id, &a.time, n, ANALOG_BATCH, |first, r| {
                AnalogMsg {
                    first_sample: first as u64,
                    values: a.values[r].iter().copied().map(opt).collect(),
                }
            })?;
        }
    }

    if !trial.events.is_empty() {
        let schema = w.add_schema(
            SCHEMA_EVENT,
            "jsonschema",
            &json_schema(
                SCHEMA_EVENT,
                "One event the source file carried (e.g. a foot strike marked in Nexus), time in s on the trial clock.",
                &[
                    ("label", r#"{"type":"string"}"#.to_string()),
                    ("side", r#"{"enum":["left","right",null]}"#.to_string()),
                    ("time_s", r#"{"type":"number"}"#.to_string()),
                ],
            ),
        )?;
        let mut meta = BTreeMap::new();
        meta.insert("count".into(), trial.events.len().to_string());
        let id = w.add_channel(schema, "/events", "json", &meta)?;
        let mut seq = 0;
        for e in &trial.events {
            if !e.time_s.is_finite() {
                return Err(invalid(format!("event {:?}: time must be finite", e.label)));
            }
            let msg = EventMsg {
                label: e.label.clone(),
                side: e.side,
                time_s: e.time_s,
            };
            push(&mut pending, id, &mut seq, ns(e.time_s), to_json(&msg)?);
        }
    }

    pending.sort_by_key(|p| (p.log_time, p.channel, p.sequence));
    for p in &pending {
        w.write_to_known_channel(
            &MessageHeader {
                channel_id: p.channel,
                sequence: p.sequence,
                log_time: p.log_time,
                publish_time: p.log_time,
            },
            &p.data,
        )?;
    }
    w.finish()?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Record scanning

/// Checks every length-prefixed field of a record against the bytes the record actually has.
///
/// mcap 0.26 parses records with binrw, which reserves a string's or byte array's length as the
/// file states it before reading, so one corrupt u32 makes a multi-gigabyte allocation (found by
/// fuzzing, ingest/fuzz/README.md). Walking the fields first keeps every allocation within the
/// file's size. Layouts: the MCAP specification's record definitions.
fn check_lengths(op: u8, body: &[u8]) -> Result<(), String> {
    struct Cur<'a> {
        b: &'a [u8],
        at: usize,
    }
    impl Cur<'_> {
        fn skip(&mut self, n: usize, what: &str) -> Result<(), String> {
            if self.b.len() - self.at < n {
                return Err(format!(
                    "{what} needs {n} bytes, {} remain",
                    self.b.len() - self.at
                ));
            }
            self.at += n;
            Ok(())
        }
        fn u32(&mut self, what: &str) -> Result<usize, String> {
            let at = self.at;
            self.skip(4, what)?;
            Ok(
                u32::from_le_bytes([self.b[at], self.b[at + 1], self.b[at + 2], self.b[at + 3]])
                    as usize,
            )
        }
        fn u64(&mut self, what: &str) -> Result<u64, String> {
            let at = self.at;
            self.skip(8, what)?;
            let mut a = [0u8; 8];
            a.copy_from_slice(&self.b[at..at + 8]);
            Ok(u64::from_le_bytes(a))
        }
        /// A u32-length-prefixed string or byte array.
        fn string(&mut self, what: &str) -> Result<(), String> {
            let n = self.u32(what)?;
            self.skip(n, what)
        }
        /// A u32-byte-length map of string → string.
        fn string_map(&mut self, what: &str) -> Result<(), String> {
            let n = self.u32(what)?;
            let end = self
                .at
                .checked_add(n)
                .filter(|e| *e <= self.b.len())
                .ok_or(format!("{what} of {n} bytes overruns the record"))?;
            let mut inner = Cur {
                b: &self.b[..end],
                at: self.at,
            };
            while inner.at < end {
                inner.string(what)?;
                inner.string(what)?;
            }
            self.at = end;
            Ok(())
        }
        /// A u32-byte-length array of fixed-size entries.
        fn fixed_array(&mut self, what: &str) -> Result<(), String> {
            let n = self.u32(what)?;
            self.skip(n, what)
        }
    }
    let mut c = Cur { b: body, at: 0 };
    match op {
        0x01 => {
            c.string("header profile")?;
            c.string("header library")?;
        }
        0x03 => {
            c.skip(2, "schema id")?;
            c.string("schema name")?;
            c.string("schema encoding")?;
            c.string("schema data")?;
        }
        0x04 => {
            c.skip(4, "channel ids")?;
            c.string("channel topic")?;
            c.string("channel message encoding")?;
            c.string_map("channel metadata")?;
        }
        0x06 => {
            c.skip(28, "chunk header")?;
            let clen = c.u32("chunk compression")?;
            c.skip(clen, "chunk compression")?;
            let uncompressed = clen == 0;
            let n = c.u64("chunk records length")?;
            if n > (body.len() - c.at) as u64 {
                return Err(format!("chunk records of {n} bytes overrun the record"));
            }
            // An uncompressed chunk's records are the file's own bytes: each must fit in the
            // chunk (mcap's reader subtracts their lengths from what remains without checking,
            // which overflows on a corrupt length — found by fuzzing).
            if uncompressed {
                let mut r = &body[c.at..c.at + n as usize];
                while !r.is_empty() {
                    if r.len() < 9 {
                        return Err(format!(
                            "a record header inside the chunk needs 9 bytes, {} remain",
                            r.len()
                        ));
                    }
                    let mut lb = [0u8; 8];
                    lb.copy_from_slice(&r[1..9]);
                    let len = u64::from_le_bytes(lb);
                    if len > (r.len() - 9) as u64 {
                        return Err(format!(
                            "a record of {len} bytes inside the chunk overruns it"
                        ));
                    }
                    check_lengths(r[0], &r[9..9 + len as usize])?;
                    r = &r[9 + len as usize..];
                }
            }
        }
        0x07 => {
            c.skip(2, "message index channel")?;
            c.fixed_array("message index records")?;
        }
        0x08 => {
            c.skip(32, "chunk index offsets")?;
            c.fixed_array("chunk index message index offsets")?;
            c.skip(8, "chunk index message index length")?;
            c.string("chunk index compression")?;
        }
        0x09 => {
            c.skip(16, "attachment times")?;
            c.string("attachment name")?;
            c.string("attachment media type")?;
            let n = c.u64("attachment data length")?;
            // The data, then a 4-byte CRC.
            if n.saturating_add(4) > (body.len() - c.at) as u64 {
                return Err(format!(
                    "attachment data of {n} bytes and its CRC overrun the record"
                ));
            }
        }
        0x0A => {
            c.skip(40, "attachment index fields")?;
            c.string("attachment index name")?;
            c.string("attachment index media type")?;
        }
        0x0B => {
            c.skip(42, "statistics counts and times")?;
            c.fixed_array("statistics channel message counts")?;
        }
        0x0C => {
            c.string("metadata name")?;
            c.string_map("metadata")?;
        }
        0x0D => {
            c.skip(16, "metadata index offsets")?;
            c.string("metadata index name")?;
        }
        _ => {}
    }
    Ok(())
}

/// Walks the file's records, unpacking chunks; calls `f(offset, record)` with the byte offset of
/// the record (or of the chunk holding it).
fn scan(
    path: &Path,
    bytes: &[u8],
    mut f: impl FnMut(u64, Record<'_>) -> Result<(), McapError>,
) -> Result<(), McapError> {
    let magic = mcap::MAGIC;
    if bytes.len() < magic.len() || &bytes[..magic.len()] != magic {
        return Err(McapError::NotMcap {
            path: path.to_path_buf(),
        });
    }
    let truncated = |offset: usize, expected: String| McapError::Truncated {
        path: path.to_path_buf(),
        offset: offset as u64,
        expected,
    };
    let mut off = magic.len();
    let mut first = true;
    loop {
        let remaining = bytes.len() - off;
        if remaining == 0 {
            return Err(truncated(
                off,
                "another record (the file ends before its footer)".into(),
            ));
        }
        if remaining < 9 {
            return Err(truncated(
                off,
                format!("a 9-byte record header, {remaining} bytes remain"),
            ));
        }
        let op = bytes[off];
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&bytes[off + 1..off + 9]);
        let len = u64::from_le_bytes(len_bytes);
        let avail = (remaining - 9) as u64;
        if len > avail {
            return Err(truncated(
                off,
                format!("a record of {len} bytes (opcode {op:#04x}), {avail} remain"),
            ));
        }
        let body = &bytes[off + 9..off + 9 + len as usize];
        let corrupt = |what: String, source| McapError::Corrupt {
            path: path.to_path_buf(),
            offset: off as u64,
            what,
            source,
        };
        check_lengths(op, body).map_err(|what| McapError::Unexpected {
            path: path.to_path_buf(),
            offset: off as u64,
            what: format!("record (opcode {op:#04x}): {what}"),
        })?;
        // Belt and braces: mcap's parser has panicked on malformed records (found by fuzzing,
        // ingest/fuzz/README.md); whatever check_lengths misses becomes an error, not a crash.
        let parsed = std::panic::catch_unwind(|| mcap::parse_record(op, body)).map_err(|_| {
            McapError::Unexpected {
                path: path.to_path_buf(),
                offset: off as u64,
                what: format!(
                    "a malformed record (opcode {op:#04x}) that the MCAP parser could not read"
                ),
            }
        })?;
        let record = parsed.map_err(|e| corrupt(format!("record (opcode {op:#04x})"), e))?;
        if first && !matches!(record, Record::Header(_)) {
            return Err(McapError::Unexpected {
                path: path.to_path_buf(),
                offset: off as u64,
                what: format!(
                    "expected the header record that starts every MCAP, found opcode {op:#04x}"
                ),
            });
        }
        first = false;
        let end = off + 9 + len as usize;
        match record {
            Record::Chunk { header, .. } => {
                // The mcap crate's ChunkReader sets no length limit, so a corrupt length inside a
                // chunk would make it allocate whatever the length says and abort the process.
                // Cap the decompressed size (generously: 64x the file, at least 16 MiB) and let
                // the sans-io reader, which honours the cap, unpack the chunk after checking its
                // CRC.
                let cap = (bytes.len() as u64)
                    .saturating_mul(64)
                    .max(16 << 20)
                    .min(usize::MAX as u64 / 2);
                if header.uncompressed_size > cap || header.compressed_size > len {
                    return Err(McapError::Unexpected {
                        path: path.to_path_buf(),
                        offset: off as u64,
                        what: format!(
                            "chunk claims {} bytes uncompressed from {} compressed; refusing more than {cap}",
                            header.uncompressed_size, header.compressed_size
                        ),
                    });
                }
                let opts = mcap::sans_io::LinearReaderOptions::default()
                    .with_skip_start_magic(true)
                    .with_skip_end_magic(true)
                    .with_validate_chunk_crcs(true)
                    .with_prevalidate_chunk_crcs(true)
                    .with_record_length_limit(cap as usize);
                let mut reader = mcap::sans_io::LinearReader::new_with_options(opts);
                let mut rest = &bytes[off..end];
                while let Some(event) = reader.next_event() {
                    match event.map_err(|e| corrupt("chunk".into(), e))? {
                        mcap::sans_io::LinearReadEvent::ReadRequest(need) => {
                            let n = need.min(rest.len());
                            reader.insert(n).copy_from_slice(&rest[..n]);
                            reader.notify_read(n);
                            rest = &rest[n..];
                        }
                        mcap::sans_io::LinearReadEvent::Record { data, opcode } => {
                            check_lengths(opcode, data).map_err(|what| McapError::Unexpected {
                                path: path.to_path_buf(),
                                offset: off as u64,
                                what: format!(
                                    "record (opcode {opcode:#04x}) inside the chunk: {what}"
                                ),
                            })?;
                            let inner = mcap::parse_record(opcode, data)
                                .map_err(|e| {
                                    corrupt(
                                        format!("record (opcode {opcode:#04x}) inside the chunk"),
                                        e,
                                    )
                                })?
                                .into_owned();
                            f(off as u64, inner)?;
                        }
                    }
                }
            }
            Record::Footer(_) => {
                let tail = &bytes[end..];
                if tail.len() < magic.len() {
                    return Err(truncated(
                        end,
                        "the closing MCAP magic after the footer".into(),
                    ));
                }
                if &tail[..magic.len()] != magic {
                    return Err(McapError::Unexpected {
                        path: path.to_path_buf(),
                        offset: end as u64,
                        what: "expected the closing MCAP magic after the footer".into(),
                    });
                }
                return Ok(());
            }
            other => f(off as u64, other)?,
        }
        off = end;
    }
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, McapError> {
    std::fs::read(path).map_err(|source| McapError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Lists the channels of any MCAP: topic, message encoding, schema name and encoding, and the
/// number of messages, in channel-id order. Messages are counted, not decoded, so any profile
/// and encoding works.
pub fn list_channels(path: &Path) -> Result<Vec<ChannelInfo>, McapError> {
    let bytes = read_bytes(path)?;
    let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    scan(path, &bytes, |_, rec| {
        match rec {
            Record::Schema { header, .. } => {
                schemas
                    .entry(header.id)
                    .or_insert((header.name, header.encoding));
            }
            Record::Channel(c) => {
                // Channels are repeated in the summary section; the first record stands.
                let schema = schemas.get(&c.schema_id).cloned();
                channels.entry(c.id).or_insert(ChannelInfo {
                    id: c.id,
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    schema_name: schema.as_ref().map(|s| s.0.clone()),
                    schema_encoding: schema.map(|s| s.1),
                    message_count: 0,
                });
            }
            Record::Message { header, .. } => *counts.entry(header.channel_id).or_insert(0) += 1,
            _ => {}
        }
        Ok(())
    })?;
    Ok(channels
        .into_values()
        .map(|mut c| {
            c.message_count = counts.get(&c.id).copied().unwrap_or(0);
            c
        })
        .collect())
}

// ---------------------------------------------------------------------------------------------
// Reading

struct Chan {
    offset: u64,
    topic: String,
    schema: Option<String>,
    encoding: String,
    metadata: BTreeMap<String, String>,
}

struct Msg {
    offset: u64,
    sequence: u32,
    data: Vec<u8>,
}

struct Ctx<'a> {
    path: &'a Path,
}

impl Ctx<'_> {
    fn bad(&self, offset: u64, topic: &str, problem: impl Into<String>) -> McapError {
        McapError::BadChannel {
            path: self.path.to_path_buf(),
            offset,
            topic: topic.to_string(),
            problem: problem.into(),
        }
    }

    fn meta<'c>(&self, c: &'c Chan, key: &str) -> Result<&'c str, McapError> {
        c.metadata
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| self.bad(c.offset, &c.topic, format!("metadata has no \"{key}\"")))
    }

    fn meta_parse<T: std::str::FromStr>(
        &self,
        c: &Chan,
        key: &str,
        what: &str,
    ) -> Result<T, McapError> {
        let v = self.meta(c, key)?;
        v.parse::<T>().map_err(|_| {
            self.bad(
                c.offset,
                &c.topic,
                format!("metadata \"{key}\" must be {what}, found \"{v}\""),
            )
        })
    }

    fn meta_json<T: DeserializeOwned>(
        &self,
        c: &Chan,
        key: &str,
        what: &str,
    ) -> Result<T, McapError> {
        let v = self.meta(c, key)?;
        serde_json::from_str(v).map_err(|e| {
            self.bad(
                c.offset,
                &c.topic,
                format!("metadata \"{key}\" must be {what}: {e}"),
            )
        })
    }

    fn clock(&self, c: &Chan, count_key: &str) -> Result<(TimeBase, usize), McapError> {
        let rate_hz: f64 = self.meta_parse(c, "rate_hz", "a number")?;
        let first_time_s: f64 = self.meta_parse(c, "first_time_s", "a number")?;
        if !(rate_hz.is_finite() && rate_hz > 0.0 && first_time_s.is_finite()) {
            return Err(self.bad(
                c.offset,
                &c.topic,
                format!("clock rate {rate_hz} Hz, first time {first_time_s} s is invalid"),
            ));
        }
        let n: usize = self.meta_parse(c, count_key, "a sample count")?;
        Ok((
            TimeBase {
                rate_hz,
                first_time_s,
            },
            n,
        ))
    }

    fn decode<T: DeserializeOwned>(&self, c: &Chan, m: &Msg) -> Result<T, McapError> {
        serde_json::from_slice(&m.data).map_err(|e| {
            self.bad(
                m.offset,
                &c.topic,
                format!(
                    "message {}: not a valid {}: {e}",
                    m.sequence,
                    c.schema.as_deref().unwrap_or("?")
                ),
            )
        })
    }

    /// Orders decoded batches by their first sample and checks they cover `0..n` exactly once.
    fn order<T>(
        &self,
        c: &Chan,
        n: usize,
        mut batches: Vec<(u64, usize, u64, T)>,
    ) -> Result<Vec<T>, McapError> {
        batches.sort_by_key(|b| b.0);
        let mut next = 0u64;
        let mut out = Vec::with_capacity(batches.len());
        for (first, len, offset, b) in batches {
            if first != next {
                let problem = if first > next {
                    format!("samples {next}..{first} are missing")
                } else {
                    format!("samples from {first} appear twice")
                };
                return Err(self.bad(offset, &c.topic, problem));
            }
            next += len as u64;
            out.push(b);
        }
        if next != n as u64 {
            return Err(self.bad(
                c.offset,
                &c.topic,
                format!("metadata says {n} samples, the messages hold {next}"),
            ));
        }
        Ok(out)
    }
}

/// Reads a gaitlab MCAP trial (written by [`write()`]) back into a [`Trial`].
pub fn read(path: &Path) -> Result<Trial, McapError> {
    let bytes = read_bytes(path)?;
    let mut profile = String::new();
    let mut marker_meta: Option<BTreeMap<String, String>> = None;
    let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
    let mut chans: BTreeMap<u16, Chan> = BTreeMap::new();
    let mut msgs: BTreeMap<u16, Vec<Msg>> = BTreeMap::new();
    scan(path, &bytes, |offset, rec| {
        match rec {
            Record::Header(h) => profile = h.profile,
            Record::Metadata(m) if m.name == TRIAL_METADATA => marker_meta = Some(m.metadata),
            Record::Schema { header, .. } => {
                schemas.entry(header.id).or_insert(header.name);
            }
            Record::Channel(c) => {
                let schema = schemas.get(&c.schema_id).cloned();
                chans.entry(c.id).or_insert(Chan {
                    offset,
                    topic: c.topic,
                    schema,
                    encoding: c.message_encoding,
                    metadata: c.metadata,
                });
            }
            Record::Message { header, data } => {
                msgs.entry(header.channel_id).or_default().push(Msg {
                    offset,
                    sequence: header.sequence,
                    data: data.into_owned(),
                })
            }
            _ => {}
        }
        Ok(())
    })?;
    let Some(meta) = marker_meta else {
        return Err(McapError::NotGaitlab {
            path: path.to_path_buf(),
            reason: format!(
                "no \"{TRIAL_METADATA}\" metadata record (profile \"{profile}\"); list its channels with list_channels instead"
            ),
        });
    };
    let version = meta.get("format_version").map(String::as_str).unwrap_or("");
    if version != FORMAT_VERSION.to_string() {
        return Err(McapError::NotGaitlab {
            path: path.to_path_buf(),
            reason: format!("format_version \"{version}\", this build reads {FORMAT_VERSION}"),
        });
    }

    let cx = Ctx { path };
    let mut trial = Trial::default();
    let mut plates: Vec<(usize, ForcePlate)> = Vec::new();
    let mut wrenches: Vec<(usize, WrenchStream)> = Vec::new();
    let mut analogs: Vec<(usize, AnalogChannel)> = Vec::new();
    for (id, c) in &chans {
        let list = msgs.remove(id).unwrap_or_default();
        let expect_schema = |name: &str| -> Result<(), McapError> {
            if c.encoding != "json" || c.schema.as_deref() != Some(name) {
                return Err(cx.bad(
                    c.offset,
                    &c.topic,
                    format!(
                        "expected json messages of schema {name}, found {} / {:?}",
                        c.encoding, c.schema
                    ),
                ));
            }
            Ok(())
        };
        let index = || cx.meta_parse::<usize>(c, "index", "a 1-based index");
        if c.topic.starts_with("/force_plate/") {
            expect_schema(SCHEMA_PLATE)?;
            let (time, n) = cx.clock(c, "samples")?;
            let type_name = cx.meta(c, "plate_type")?;
            let plate_type: PlateType = serde_json::from_value(serde_json::Value::String(
                type_name.to_string(),
            ))
            .map_err(|_| {
                cx.bad(
                    c.offset,
                    &c.topic,
                    format!("unknown plate_type \"{type_name}\""),
                )
            })?;
            let corners_m: [[f64; 3]; 4] =
                cx.meta_json(c, "corners_m", "four [x, y, z] corners")?;
            let origin_m: [f64; 3] = cx.meta_json(c, "origin_m", "an [x, y, z] origin")?;
            let mut batches = Vec::with_capacity(list.len());
            for m in &list {
                let b: PlateMsg = cx.decode(c, m)?;
                let len = b.fz_n.len();
                if [
                    b.fx_n.len(),
                    b.fy_n.len(),
                    b.mx_nm.len(),
                    b.my_nm.len(),
                    b.mz_nm.len(),
                ] != [len; 5]
                    || len == 0
                {
                    return Err(cx.bad(
                        m.offset,
                        &c.topic,
                        format!(
                            "message {}: the six arrays differ in length or are empty",
                            m.sequence
                        ),
                    ));
                }
                batches.push((b.first_sample, len, m.offset, b));
            }
            let mut ch = PlateChannels::default();
            for b in cx.order(c, n, batches)? {
                ch.fx_n.extend(b.fx_n.into_iter().map(val));
                ch.fy_n.extend(b.fy_n.into_iter().map(val));
                ch.fz_n.extend(b.fz_n.into_iter().map(val));
                ch.mx_nm.extend(b.mx_nm.into_iter().map(val));
                ch.my_nm.extend(b.my_nm.into_iter().map(val));
                ch.mz_nm.extend(b.mz_nm.into_iter().map(val));
            }
            let label = cx.meta(c, "label")?.to_string();
            plates.push((
                index()?,
                ForcePlate {
                    label,
                    time,
                    plate_type,
                    corners_m,
                    origin_m,
                    cop_polynomial: None,
                    channels: ch,
                },
            ));
        } else if c.topic == "/markers" {
            expect_schema(SCHEMA_MARKERS)?;
            let (time, n) = cx.clock(c, "frames")?;
            let labels: Vec<String> = cx.meta_json(c, "labels", "a list of marker labels")?;
            let mut batches = Vec::with_capacity(list.len());
            for m in &list {
                let b: MarkerMsg = cx.decode(c, m)?;
                if b.positions_m.is_empty() || b.positions_m.iter().any(|f| f.len() != labels.len())
                {
                    return Err(cx.bad(
                        m.offset,
                        &c.topic,
                        format!(
                            "message {}: every frame needs {} positions (one per label)",
                            m.sequence,
                            labels.len()
                        ),
                    ));
                }
                batches.push((b.first_frame, b.positions_m.len(), m.offset, b));
            }
            let mut positions_m: Vec<Vec<[f64; 3]>> = vec![Vec::new(); labels.len()];
            for b in cx.order(c, n, batches)? {
                for frame in b.positions_m {
                    for (track, p) in positions_m.iter_mut().zip(frame) {
                        track.push(val3(p));
                    }
                }
            }
            if trial.markers.is_some() {
                return Err(cx.bad(c.offset, &c.topic, "a second marker channel"));
            }
            trial.markers = Some(MarkerSet {
                time,
                labels,
                positions_m,
            });
        } else if c.topic.starts_with("/wrench/") {
            expect_schema(SCHEMA_WRENCH)?;
            let (time, n) = cx.clock(c, "samples")?;
            let side =
                match cx.meta(c, "side")? {
                    "" => None,
                    s => Some(s.parse::<Side>().map_err(|e| {
                        cx.bad(c.offset, &c.topic, format!("metadata \"side\": {e}"))
                    })?),
                };
            let mut batches = Vec::with_capacity(list.len());
            for m in &list {
                let b: WrenchMsg = cx.decode(c, m)?;
                let len = b.grf_n.len();
                if b.cop_m.len() != len || b.free_moment_nm.len() != len || len == 0 {
                    return Err(cx.bad(
                        m.offset,
                        &c.topic,
                        format!(
                            "message {}: the arrays differ in length or are empty",
                            m.sequence
                        ),
                    ));
                }
                batches.push((b.first_sample, len, m.offset, b));
            }
            let mut s = WrenchStream {
                label: cx.meta(c, "label")?.to_string(),
                side,
                time,
                grf_n: Vec::new(),
                cop_m: Vec::new(),
                free_moment_nm: Vec::new(),
            };
            for b in cx.order(c, n, batches)? {
                s.grf_n.extend(b.grf_n.into_iter().map(val3));
                s.cop_m.extend(b.cop_m.into_iter().map(val3));
                s.free_moment_nm
                    .extend(b.free_moment_nm.into_iter().map(val));
            }
            wrenches.push((index()?, s));
        } else if c.topic.starts_with("/analog/") {
            expect_schema(SCHEMA_ANALOG)?;
            let (time, n) = cx.clock(c, "samples")?;
            let mut batches = Vec::with_capacity(list.len());
            for m in &list {
                let b: AnalogMsg = cx.decode(c, m)?;
                if b.values.is_empty() {
                    return Err(cx.bad(
                        m.offset,
                        &c.topic,
                        format!("message {}: no values", m.sequence),
                    ));
                }
                batches.push((b.first_sample, b.values.len(), m.offset, b));
            }
            let mut values = Vec::new();
            for b in cx.order(c, n, batches)? {
                values.extend(b.values.into_iter().map(val));
            }
            let a = AnalogChannel {
                label: cx.meta(c, "label")?.to_string(),
                unit: cx.meta(c, "unit")?.to_string(),
                time,
                values,
            };
            analogs.push((index()?, a));
        } else if c.topic == "/events" {
            expect_schema(SCHEMA_EVENT)?;
            let n: usize = cx.meta_parse(c, "count", "an event count")?;
            let mut events: Vec<(u32, FileEvent)> = Vec::with_capacity(list.len());
            for m in &list {
                let e: EventMsg = cx.decode(c, m)?;
                events.push((
                    m.sequence,
                    FileEvent {
                        label: e.label,
                        side: e.side,
                        time_s: e.time_s,
                    },
                ));
            }
            if events.len() != n {
                return Err(cx.bad(
                    c.offset,
                    &c.topic,
                    format!("metadata says {n} events, found {}", events.len()),
                ));
            }
            // Sequence numbers keep the trial's own event order (messages are in time order).
            events.sort_by_key(|e| e.0);
            trial.events = events.into_iter().map(|e| e.1).collect();
        }
        // Other topics are not part of the gaitlab schema and carry nothing for the trial.
    }
    let sorted = |what: &str, idx: Vec<usize>| -> Result<(), McapError> {
        if idx.iter().enumerate().all(|(i, &k)| k == i + 1) {
            Ok(())
        } else {
            Err(McapError::NotGaitlab {
                path: path.to_path_buf(),
                reason: format!("{what} channels are numbered {idx:?}, expected 1.."),
            })
        }
    };
    plates.sort_by_key(|p| p.0);
    wrenches.sort_by_key(|p| p.0);
    analogs.sort_by_key(|p| p.0);
    sorted("force plate", plates.iter().map(|p| p.0).collect())?;
    sorted("wrench", wrenches.iter().map(|p| p.0).collect())?;
    sorted("analog", analogs.iter().map(|p| p.0).collect())?;
    trial.plates = plates.into_iter().map(|p| p.1).collect();
    trial.wrenches = wrenches.into_iter().map(|p| p.1).collect();
    trial.analogs = analogs.into_iter().map(|p| p.1).collect();
    Ok(trial)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    /// A small trial with every kind of content, awkward floats, gaps and a negative start time.
    pub(crate) fn sample_trial() -> Trial {
        let plate_time = TimeBase {
            rate_hz: 2000.0,
            first_time_s: -0.0125,
        };
        let n = 45; // not a multiple of the batch size
        let f = |k: f64| {
            (0..n)
                .map(|i| (i as f64 * 0.1 + k).sin() * 700.0 / 3.0)
                .collect::<Vec<f64>>()
        };
        let mut fx = f(0.1);
        fx[7] = f64::NAN;
        let plate = |label: &str, k: f64| ForcePlate {
            label: label.into(),
            time: plate_time,
            plate_type: PlateType::SixComponent,
            corners_m: [
                [0.5, 0.0, 1.6],
                [0.0, 0.0, 1.6],
                [0.0, 0.0, 1e-17],
                [0.5, 0.0, 0.0],
            ],
            origin_m: [0.001, -0.002, 0.0401],
            cop_polynomial: None,
            channels: PlateChannels {
                fx_n: fx.iter().map(|x| x * k).collect(),
                fy_n: f(0.2),
                fz_n: f(0.3),
                mx_nm: f(0.4),
                my_nm: f(0.5),
                mz_nm: f(0.6).iter().map(|x| x * 1e-5).collect(),
            },
        };
        Trial {
            angles: Vec::new(),
            plates: vec![plate("left belt", 1.0), plate("right belt", -1.0 / 7.0)],
            wrenches: vec![WrenchStream {
                label: "right".into(),
                side: Some(Side::Right),
                time: TimeBase {
                    rate_hz: 600.0,
                    first_time_s: 0.0,
                },
                grf_n: vec![[1.0 / 3.0, 700.0, -0.0]; 25],
                cop_m: vec![[f64::NAN, 0.0, 0.1]; 25],
                free_moment_nm: vec![std::f64::consts::PI; 25],
            }],
            markers: Some(MarkerSet {
                time: TimeBase {
                    rate_hz: 100.0,
                    first_time_s: 1.52,
                },
                labels: vec!["RHEE".into(), "L \"toe\"".into()],
                positions_m: vec![
                    vec![[0.1, 0.2, 0.3], [f64::NAN; 3], [1e-300, 2.5e300, -0.1]],
                    vec![[0.4, 0.5, 0.6]; 3],
                ],
            }),
            analogs: vec![AnalogChannel {
                label: "belt speed L".into(),
                unit: "m/s".into(),
                time: TimeBase {
                    rate_hz: 1000.0 / 3.0,
                    first_time_s: 0.0,
                },
                values: (0..41).map(|i| 1.0 + i as f64 / 3.0).collect(),
            }],
            events: vec![
                FileEvent {
                    label: "Foot Strike".into(),
                    side: Some(Side::Left),
                    time_s: 1.71,
                },
                FileEvent {
                    label: "Foot Strike".into(),
                    side: Some(Side::Right),
                    time_s: 1.1946,
                },
                FileEvent {
                    label: "Start".into(),
                    side: None,
                    time_s: -0.5,
                },
            ],
        }
    }

    fn bits(t: &Trial) -> String {
        // Debug prints every f64 in a form that distinguishes all bit patterns except NaN payloads.
        format!("{t:?}")
    }

    #[test]
    fn round_trip_is_bit_exact_and_bytes_are_deterministic() {
        let t = sample_trial();
        let mut a = Cursor::new(Vec::new());
        write(&t, &mut a).unwrap();
        let mut b = Cursor::new(Vec::new());
        write(&t, &mut b).unwrap();
        assert_eq!(a.get_ref(), b.get_ref());
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.mcap");
        std::fs::write(&path, a.get_ref()).unwrap();
        let back = read(&path).unwrap();
        assert_eq!(bits(&back), bits(&t));
        // Every float bit for bit (NaN compared as NaN).
        let same = |x: &f64, y: &f64| (x.is_nan() && y.is_nan()) || x.to_bits() == y.to_bits();
        for (p, q) in back.plates.iter().zip(&t.plates) {
            assert!(
                p.channels
                    .fx_n
                    .iter()
                    .zip(&q.channels.fx_n)
                    .all(|(x, y)| same(x, y))
            );
            assert!(
                p.channels
                    .mz_nm
                    .iter()
                    .zip(&q.channels.mz_nm)
                    .all(|(x, y)| same(x, y))
            );
            assert_eq!(p.time.first_time_s.to_bits(), q.time.first_time_s.to_bits());
        }
        assert_eq!(
            back.analogs[0].time.rate_hz.to_bits(),
            t.analogs[0].time.rate_hz.to_bits()
        );
        assert_eq!(back.wrenches[0].grf_n[0][2].to_bits(), (-0.0f64).to_bits());

        let list = list_channels(&path).unwrap();
        let summary: Vec<(&str, u64)> = list
            .iter()
            .map(|c| (c.topic.as_str(), c.message_count))
            .collect();
        assert_eq!(
            summary,
            [
                ("/force_plate/1", 3),
                ("/force_plate/2", 3),
                ("/markers", 3),
                ("/wrench/1", 2),
                ("/analog/1", 3),
                ("/events", 3)
            ]
        );
        assert!(
            list.iter().all(|c| c.message_encoding == "json"
                && c.schema_encoding.as_deref() == Some("jsonschema"))
        );
    }

    /// A hand-made gaitlab MCAP with one analog channel, to feed the reader bad content.
    fn one_analog_channel(samples: &str, payloads: &[&[u8]]) -> Vec<u8> {
        let mut out = Cursor::new(Vec::new());
        let mut w = mcap::WriteOptions::new()
            .compression_threads(0)
            .create(&mut out)
            .unwrap();
        w.write_metadata(&Metadata {
            name: TRIAL_METADATA.into(),
            metadata: [("format_version".to_string(), "1".to_string())]
                .into_iter()
                .collect(),
        })
        .unwrap();
        let schema = w.add_schema(SCHEMA_ANALOG, "jsonschema", b"{}").unwrap();
        let meta: BTreeMap<String, String> = [
            ("index", "1"),
            ("label", "belt"),
            ("unit", "m/s"),
            ("rate_hz", "100"),
            ("first_time_s", "0"),
            ("samples", samples),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        let ch = w.add_channel(schema, "/analog/1", "json", &meta).unwrap();
        for (i, p) in payloads.iter().enumerate() {
            let h = MessageHeader {
                channel_id: ch,
                sequence: i as u32,
                log_time: i as u64,
                publish_time: i as u64,
            };
            w.write_to_known_channel(&h, p).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        out.into_inner()
    }

    #[test]
    fn bad_channel_content_is_reported_with_topic_and_offset() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.mcap");
        let attempt = |bytes: Vec<u8>| {
            std::fs::write(&path, bytes).unwrap();
            read(&path).unwrap_err()
        };
        let ok = br#"{"first_sample":0,"values":[1.0,null]}"#;
        // A sample count no message backs (and far too large to allocate).
        let e = attempt(one_analog_channel("18446744073709551615", &[ok]));
        assert!(
            matches!(&e, McapError::BadChannel { topic, .. } if topic == "/analog/1"),
            "{e}"
        );
        assert!(e.to_string().contains("the messages hold 2"), "{e}");
        let e = attempt(one_analog_channel("many", &[ok]));
        assert!(
            e.to_string().contains("\"samples\" must be a sample count"),
            "{e}"
        );
        let e = attempt(one_analog_channel(
            "2",
            &[br#"{"first_sample":0,"values":"fast"}"#],
        ));
        assert!(
            matches!(e, McapError::BadChannel { offset, .. } if offset > 8),
            "{e}"
        );
        assert!(
            e.to_string().contains("not a valid gaitlab.AnalogSamples"),
            "{e}"
        );
        let e = attempt(one_analog_channel(
            "4",
            &[ok, br#"{"first_sample":1,"values":[3.0]}"#],
        ));
        assert!(e.to_string().contains("appear twice"), "{e}");
        let e = attempt(one_analog_channel(
            "4",
            &[br#"{"first_sample":2,"values":[3.0,4.0]}"#],
        ));
        assert!(e.to_string().contains("samples 0..2 are missing"), "{e}");
        std::fs::write(&path, one_analog_channel("2", &[ok])).unwrap();
        assert_eq!(read(&path).unwrap().analogs[0].values[0], 1.0);
    }

    #[test]
    fn empty_trial_round_trips() {
        let mut a = Cursor::new(Vec::new());
        write(&Trial::default(), &mut a).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("e.mcap");
        std::fs::write(&path, a.get_ref()).unwrap();
        assert_eq!(read(&path).unwrap(), Trial::default());
    }

    #[test]
    fn bad_files_are_typed_errors_with_offsets() {
        let mut a = Cursor::new(Vec::new());
        write(&sample_trial(), &mut a).unwrap();
        let good = a.into_inner();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.mcap");
        let attempt = |bytes: &[u8]| {
            std::fs::write(&path, bytes).unwrap();
            read(&path).unwrap_err()
        };
        let e = attempt(b"PAR1 not mcap");
        assert!(matches!(e, McapError::NotMcap { .. }), "{e}");
        let e = attempt(&good[..good.len() / 2]);
        assert!(
            matches!(e, McapError::Truncated { offset, .. } if offset > 8),
            "{e}"
        );
        assert!(e.to_string().contains("bad.mcap: truncated at byte"), "{e}");
        let e = attempt(&good[..good.len() - 3]);
        assert!(matches!(e, McapError::Truncated { .. }), "{e}");
        // A record length pointing past the end of the file.
        let mut broken = good.clone();
        broken[9..17].copy_from_slice(&u64::MAX.to_le_bytes());
        let e = attempt(&broken);
        assert!(matches!(e, McapError::Truncated { offset: 8, .. }), "{e}");

        // A well-formed MCAP that is not a gaitlab trial.
        let mut foreign = Cursor::new(Vec::new());
        let mut w = mcap::WriteOptions::new()
            .compression_threads(0)
            .create(&mut foreign)
            .unwrap();
        let ch = w.add_channel(0, "/imu", "cdr", &BTreeMap::new()).unwrap();
        w.write_to_known_channel(
            &MessageHeader {
                channel_id: ch,
                sequence: 0,
                log_time: 5,
                publish_time: 5,
            },
            b"xx",
        )
        .unwrap();
        w.finish().unwrap();
        drop(w);
        let e = attempt(foreign.get_ref());
        assert!(matches!(e, McapError::NotGaitlab { .. }), "{e}");
        let listed = list_channels(&path).unwrap();
        assert_eq!(
            (
                listed[0].topic.as_str(),
                listed[0].schema_name.clone(),
                listed[0].message_count
            ),
            ("/imu", None, 1)
        );

        // Infinite values cannot be written.
        let mut t = sample_trial();
        t.plates[0].channels.fz_n[3] = f64::INFINITY;
        assert!(matches!(
            write(&t, Cursor::new(Vec::new())),
            Err(McapError::InvalidTrial(_))
        ));
    }
}
