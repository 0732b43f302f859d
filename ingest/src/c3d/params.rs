//! The C3D parameter section: groups and typed parameters, parsed from bytes and encoded back.
//!
//! Layout (C3D manual, "The parameter section"): four bytes (two reserved, the number of
//! 512-byte blocks, the processor type 83 + n), then a chain of records. Each record starts
//! with a signed name length (negative = locked) and a signed id (negative = group, positive =
//! parameter of group |id|), the name, and a 16-bit offset from that offset field to the next
//! record (0 = last record). Groups then hold a description; parameters a data type (−1 char,
//! 1 byte, 2 int16, 4 float), dimensions and the data, then a description. Names are
//! case-insensitive, so they are stored upper-case. Every length is checked against the
//! section's bytes; data is copied only from slices that exist, so no length field can cause
//! an allocation larger than the file.

use super::C3dError;
use super::bytes::{Bytes, Processor};

/// A parameter's stored data type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Char,
    Byte,
    Int,
    Float,
}

impl Kind {
    fn from_code(c: i8) -> Option<Kind> {
        match c {
            -1 => Some(Kind::Char),
            1 => Some(Kind::Byte),
            2 => Some(Kind::Int),
            4 => Some(Kind::Float),
            _ => None,
        }
    }
    fn code(self) -> i8 {
        match self {
            Kind::Char => -1,
            Kind::Byte => 1,
            Kind::Int => 2,
            Kind::Float => 4,
        }
    }
    fn size(self) -> usize {
        match self {
            Kind::Char | Kind::Byte => 1,
            Kind::Int => 2,
            Kind::Float => 4,
        }
    }
}

/// One parameter with its raw data (decoded on demand with the file's processor).
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    pub name: String,
    pub kind: Kind,
    pub dims: Vec<usize>,
    pub data: Vec<u8>,
    pub description: String,
    /// Byte offset of the record in the file, for error messages.
    pub offset: usize,
}

/// One group and its parameters, in file order.
#[derive(Clone, Debug, PartialEq)]
pub struct Group {
    pub name: String,
    pub description: String,
    pub params: Vec<Param>,
}

/// The whole parameter section.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameters {
    pub processor: Processor,
    pub groups: Vec<Group>,
}

/// A typed value for the writer.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A list of strings, padded to a common length (dims `[len, n]`); a scalar string
    /// (dims `[len]`) when there is one and `scalar` is set.
    Strings {
        values: Vec<String>,
        scalar: bool,
    },
    Ints {
        values: Vec<i16>,
        dims: Vec<usize>,
    },
    Floats {
        values: Vec<f32>,
        dims: Vec<usize>,
    },
}

fn latin(bytes: &[u8]) -> String {
    // C3D strings are ASCII, space-padded; some writers pad with NUL. Bytes that form valid
    // UTF-8 (gaitlab writes labels as UTF-8) are read as such; anything else keeps each byte as
    // its Latin-1 code point, since the format promises no encoding.
    let s = match std::str::from_utf8(bytes) {
        Ok(s) => s.to_string(),
        Err(_) => bytes.iter().map(|&b| b as char).collect(),
    };
    s.trim_end_matches([' ', '\0']).to_string()
}

impl Param {
    /// Values as f64 whatever the stored type (int16 as signed).
    pub fn floats(&self, p: Processor) -> Vec<f64> {
        match self.kind {
            Kind::Float => self
                .data
                .chunks_exact(4)
                .map(|c| p.f32_from([c[0], c[1], c[2], c[3]]) as f64)
                .collect(),
            Kind::Int => self
                .data
                .chunks_exact(2)
                .map(|c| p.i16_from([c[0], c[1]]) as f64)
                .collect(),
            Kind::Byte => self.data.iter().map(|&b| b as f64).collect(),
            Kind::Char => Vec::new(),
        }
    }

    /// Integer values: int16 read as signed, floats rounded.
    pub fn ints(&self, p: Processor) -> Vec<i64> {
        match self.kind {
            Kind::Int => self
                .data
                .chunks_exact(2)
                .map(|c| p.i16_from([c[0], c[1]]) as i64)
                .collect(),
            _ => self
                .floats(p)
                .into_iter()
                .map(|v| v.round() as i64)
                .collect(),
        }
    }

    /// Counts: int16 read as unsigned (C3D writers store counts up to 65535 in int16 words).
    pub fn counts(&self, p: Processor) -> Vec<i64> {
        match self.kind {
            Kind::Int => self
                .data
                .chunks_exact(2)
                .map(|c| p.u16_from([c[0], c[1]]) as i64)
                .collect(),
            _ => self.ints(p),
        }
    }

    /// Strings: a char array of dims [len, n…] is n strings of `len` characters.
    pub fn strings(&self) -> Vec<String> {
        if self.kind != Kind::Char {
            return Vec::new();
        }
        match self.dims.first() {
            None => vec![latin(&self.data)],
            Some(&0) => Vec::new(),
            Some(&len) if self.dims.len() == 1 => {
                vec![latin(&self.data[..len.min(self.data.len())])]
            }
            Some(&len) => self.data.chunks(len).map(latin).collect(),
        }
    }
}

impl Parameters {
    pub fn group(&self, name: &str) -> Option<&Group> {
        self.groups.iter().find(|g| g.name == name)
    }

    pub fn get(&self, group: &str, name: &str) -> Option<&Param> {
        self.group(group)?.params.iter().find(|p| p.name == name)
    }

    pub fn floats(&self, group: &str, name: &str) -> Option<Vec<f64>> {
        self.get(group, name).map(|p| p.floats(self.processor))
    }

    pub fn ints(&self, group: &str, name: &str) -> Option<Vec<i64>> {
        self.get(group, name).map(|p| p.ints(self.processor))
    }

    pub fn counts(&self, group: &str, name: &str) -> Option<Vec<i64>> {
        self.get(group, name).map(|p| p.counts(self.processor))
    }

    pub fn strings(&self, group: &str, name: &str) -> Option<Vec<String>> {
        self.get(group, name).map(Param::strings)
    }

    pub fn string(&self, group: &str, name: &str) -> Option<String> {
        self.strings(group, name).and_then(|v| v.into_iter().next())
    }

    /// A per-channel list split over `NAME`, `NAME2`, `NAME3`… because one dimension holds at
    /// most 255 entries (Vicon's LABELS2, SCALE2… for more than 255 channels).
    pub fn strings_multi(&self, group: &str, name: &str) -> Option<Vec<String>> {
        let mut out = self.strings(group, name)?;
        for k in 2.. {
            match self.strings(group, &format!("{name}{k}")) {
                Some(v) => out.extend(v),
                None => break,
            }
        }
        Some(out)
    }

    pub fn floats_multi(&self, group: &str, name: &str) -> Option<Vec<f64>> {
        let mut out = self.floats(group, name)?;
        for k in 2.. {
            match self.floats(group, &format!("{name}{k}")) {
                Some(v) => out.extend(v),
                None => break,
            }
        }
        Some(out)
    }

    pub fn ints_multi(&self, group: &str, name: &str) -> Option<Vec<i64>> {
        let mut out = self.ints(group, name)?;
        for k in 2.. {
            match self.ints(group, &format!("{name}{k}")) {
                Some(v) => out.extend(v),
                None => break,
            }
        }
        Some(out)
    }

    /// Parses the parameter section that starts at byte `start`.
    pub fn parse(b: &Bytes, start: usize) -> Result<Parameters, C3dError> {
        let head = b.slice(start, 4, "the parameter section header")?;
        let processor = Processor::from_byte(head[3]).ok_or_else(|| {
            b.err(
                start + 3,
                "processor type 84 (Intel), 85 (DEC) or 86 (MIPS)",
                format!("{}", head[3]),
            )
        })?;
        // Records are followed by their own offsets until one says 0 (or a name length 0). A
        // record that does not parse is an error inside the section the header declares (byte
        // 3: its block count); past it, some writers leave a stale offset into other bytes, so
        // the chain simply ends there.
        let declared_end = match head[2] {
            0 => usize::MAX,
            n => start + 512 * n as usize,
        };
        let mut groups: Vec<(i16, Group)> = Vec::new();
        let mut params: Vec<(i16, Param)> = Vec::new();
        let mut pos = start + 4;
        while pos < b.data.len() {
            let (record, next) = match parse_record(b, processor, pos) {
                Ok(Some(r)) => r,
                Ok(None) => break,
                Err(_) if pos >= declared_end => break,
                Err(e) => return Err(e),
            };
            match record {
                Record::Group(id, g) => groups.push((id, g)),
                Record::Param(id, p) => params.push((id, p)),
                Record::Other => {}
            }
            match next {
                Next::Last => break,
                Next::At(n) => pos = n,
            }
        }
        let mut out = Parameters {
            processor,
            groups: Vec::new(),
        };
        for (id, mut g) in groups.iter().cloned() {
            // A group name defined twice keeps its first definition; its id's parameters still
            // attach to it so nothing the file holds is dropped.
            g.params = params
                .iter()
                .filter(|(pid, _)| *pid == id)
                .map(|(_, p)| p.clone())
                .collect();
            match out.groups.iter_mut().find(|x| x.name == g.name) {
                Some(existing) => existing.params.extend(g.params),
                None => out.groups.push(g),
            }
        }
        Ok(out)
    }
}

enum Record {
    Group(i16, Group),
    Param(i16, Param),
    /// Id 0: neither group nor parameter; skipped.
    Other,
}

enum Next {
    Last,
    At(usize),
}

/// One group or parameter record at `pos`; `None` at a zero name length (end of the chain).
fn parse_record(
    b: &Bytes,
    processor: Processor,
    pos: usize,
) -> Result<Option<(Record, Next)>, C3dError> {
    let name_len = b.u8(pos, "a parameter record")? as i8;
    if name_len == 0 {
        return Ok(None);
    }
    let id = b.u8(pos + 1, "a group or parameter id")? as i8;
    let n = name_len.unsigned_abs() as usize;
    let name = latin(b.slice(pos + 2, n, "a group or parameter name")?).to_ascii_uppercase();
    let off_pos = pos + 2 + n;
    let next = b.i16(processor, off_pos, "the offset to the next record")?;
    let mut q = off_pos + 2;
    let record = if id < 0 {
        let dl = b.u8(q, "a group description length")? as usize;
        let description = latin(b.slice(q + 1, dl, "a group description")?);
        Record::Group(
            -(id as i16),
            Group {
                name,
                description,
                params: Vec::new(),
            },
        )
    } else if id > 0 {
        let code = b.u8(q, "a parameter data type")? as i8;
        let kind = Kind::from_code(code).ok_or_else(|| {
            b.err(
                q,
                format!("data type -1, 1, 2 or 4 for parameter {name}"),
                format!("{code}"),
            )
        })?;
        let nd = b.u8(q + 1, "a parameter dimension count")? as usize;
        let dims: Vec<usize> = b
            .slice(q + 2, nd, "parameter dimensions")?
            .iter()
            .map(|&d| d as usize)
            .collect();
        q += 2 + nd;
        // Each dimension is at most 255 and there are at most 255 of them, so the product
        // can overflow; checked arithmetic turns that into an error, and the slice
        // below bounds it by the file.
        let count = dims.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
        let len = count
            .and_then(|c| c.checked_mul(kind.size()))
            .ok_or_else(|| {
                b.err(
                    q,
                    format!("a data size that fits the file for parameter {name}"),
                    format!("dimensions {dims:?}"),
                )
            })?;
        let data = b
            .slice(q, len, &format!("the data of parameter {name}"))?
            .to_vec();
        q += len;
        // A missing description at the very end of a truncated section is tolerated;
        // the data itself was complete.
        let description = match b.u8(q, "a parameter description length") {
            Ok(dl) => b
                .slice(q + 1, dl as usize, "a parameter description")
                .map(latin)
                .unwrap_or_default(),
            Err(_) => String::new(),
        };
        Record::Param(
            id as i16,
            Param {
                name,
                kind,
                dims,
                data,
                description,
                offset: pos,
            },
        )
    } else {
        Record::Other
    };
    if next == 0 {
        return Ok(Some((record, Next::Last)));
    }
    if next < 0 {
        return Err(b.err(
            off_pos,
            "a positive offset to the next parameter record",
            format!("{next}"),
        ));
    }
    Ok(Some((record, Next::At(off_pos + next as usize))))
}

/// A group to write: id, name, description and its parameters (name, value, description).
pub struct GroupOut {
    pub id: i8,
    pub name: &'static str,
    pub description: &'static str,
    pub params: Vec<(String, Value, String)>,
}

fn encode_value(p: Processor, v: &Value) -> Result<(Kind, Vec<usize>, Vec<u8>), String> {
    Ok(match v {
        Value::Strings { values, scalar } => {
            let len = values.iter().map(|s| s.len()).max().unwrap_or(0).max(1);
            let mut data = Vec::with_capacity(len * values.len());
            for s in values {
                data.extend_from_slice(s.as_bytes());
                data.resize(data.len() + len - s.len(), b' ');
            }
            let dims = if *scalar && values.len() == 1 {
                vec![len]
            } else {
                vec![len, values.len()]
            };
            (Kind::Char, dims, data)
        }
        Value::Ints { values, dims } => (
            Kind::Int,
            dims.clone(),
            values.iter().flat_map(|&x| p.u16_to(x as u16)).collect(),
        ),
        Value::Floats { values, dims } => (
            Kind::Float,
            dims.clone(),
            values.iter().flat_map(|&x| p.f32_to(x)).collect(),
        ),
    })
}

fn push_i16(out: &mut Vec<u8>, p: Processor, v: usize) -> Result<(), String> {
    let v = i16::try_from(v)
        .map_err(|_| format!("a parameter record of {v} bytes exceeds C3D's 32767"))?;
    out.extend_from_slice(&p.u16_to(v as u16));
    Ok(())
}

fn push_name(out: &mut Vec<u8>, name: &str) -> Result<(), String> {
    if name.is_empty() || name.len() > 127 || !name.is_ascii() {
        return Err(format!(
            "parameter name \"{name}\" must be 1 to 127 ASCII characters"
        ));
    }
    out.push(name.len() as u8);
    Ok(())
}

fn push_desc(out: &mut Vec<u8>, desc: &str) -> Result<(), String> {
    if desc.len() > 255 {
        return Err(format!("description \"{desc}\" is longer than 255 bytes"));
    }
    out.push(desc.len() as u8);
    out.extend_from_slice(desc.as_bytes());
    Ok(())
}

/// Encodes a parameter section (its four-byte head included), padded to whole 512-byte blocks.
pub fn encode(p: Processor, groups: &[GroupOut]) -> Result<Vec<u8>, String> {
    let mut records: Vec<Vec<u8>> = Vec::new();
    for g in groups {
        let mut r = Vec::new();
        push_name(&mut r, g.name)?;
        r.push((-g.id) as u8);
        r.extend_from_slice(g.name.as_bytes());
        let body_start = r.len();
        r.extend_from_slice(&[0, 0]);
        push_desc(&mut r, g.description)?;
        records.push(finish(p, r, body_start)?);
        for (name, value, desc) in &g.params {
            let (kind, dims, data) = encode_value(p, value)?;
            if dims.len() > 255 || dims.iter().any(|&d| d > 255) {
                return Err(format!(
                    "{}:{name} has dimensions {dims:?}; C3D allows at most 255 per dimension",
                    g.name
                ));
            }
            let mut r = Vec::new();
            push_name(&mut r, name)?;
            r.push(g.id as u8);
            r.extend_from_slice(name.as_bytes());
            let body_start = r.len();
            r.extend_from_slice(&[0, 0]);
            r.push(kind.code() as u8);
            r.push(dims.len() as u8);
            r.extend(dims.iter().map(|&d| d as u8));
            r.extend_from_slice(&data);
            push_desc(&mut r, desc)?;
            records.push(finish(p, r, body_start)?);
        }
    }
    let mut body: Vec<u8> = Vec::new();
    let n = records.len();
    for (i, mut r) in records.into_iter().enumerate() {
        if i + 1 == n {
            // Offset 0 marks the last record (C3D manual).
            let off_at = record_offset_field(&r);
            r[off_at] = 0;
            r[off_at + 1] = 0;
        }
        body.extend_from_slice(&r);
    }
    let total = 4 + body.len();
    let blocks = total.div_ceil(512);
    if blocks > 255 {
        return Err(format!(
            "the parameter section needs {blocks} blocks; C3D allows 255"
        ));
    }
    let mut out = Vec::with_capacity(blocks * 512);
    // Bytes 1–2 are reserved; 0x50 in byte 2 mirrors the header's key, as Vicon and ezc3d write.
    out.extend_from_slice(&[1, 0x50, blocks as u8, p.to_byte()]);
    out.extend_from_slice(&body);
    out.resize(blocks * 512, 0);
    Ok(out)
}

/// The offset field's position in an encoded record: after the name-length byte, id byte and name.
fn record_offset_field(r: &[u8]) -> usize {
    2 + r[0] as usize
}

/// Fills in the offset field: bytes from the field's own start to the next record.
fn finish(p: Processor, mut r: Vec<u8>, off_at: usize) -> Result<Vec<u8>, String> {
    let mut tmp = Vec::new();
    push_i16(&mut tmp, p, r.len() - off_at)?;
    r[off_at] = tmp[0];
    r[off_at + 1] = tmp[1];
    Ok(r)
}
