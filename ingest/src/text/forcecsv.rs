//! Force-plate CSV exports (Bertec, AMTI and lab-made): a time column plus Fx Fy Fz Mx My Mz per
//! plate, read into [`ForcePlate`]s with raw channels in plate axes; and the writer for them.
//!
//! What the reader accepts, and why each choice is not a guess:
//! * **Delimiter**: tab or semicolon when the first lines contain one (neither occurs inside a
//!   number, whereas a comma may be a decimal comma), else comma, else runs of spaces. With a tab
//!   or semicolon delimiter a field such as `1,25` is read as 1.25 (European spreadsheets).
//! * **Line ends**: LF, CRLF or CR; a UTF-8 byte-order mark is dropped; `.gz` files are
//!   gunzipped (by the suffix).
//! * **Header**: the data start at the first all-numeric row. Of the text rows above it, the
//!   header is the one that names the time column and the plate components (rows above the
//!   header are vendor preamble and are skipped; a leading `%` or `#` on the header is dropped).
//!   A text row right below the header is a units row. No text row at all means **no header**:
//!   then the columns are positional — time, then six per plate in plate order — and there must
//!   be exactly `1 + 6 × plates` of them.
//! * **Column names** (without [`ForceCsvColumns`]): the time column is `Time`/`t`/`Timestamp`/
//!   `Seconds` (any case, unit allowed); a component column is `Fx`…`Mz` or `ForX`…`MomZ`, with
//!   the plate number anywhere around it and optional words `Force`, `Moment`, `FP`, `Plate`,
//!   `Platform` and punctuation: `Fx1`, `FP1.Fx`, `Force.Fx1`, `Fx_1`, `1:Fx`, `FP2.ForX`, `F1X`.
//!   Without any plate number the columns are plate 1. Columns for plates beyond the geometry
//!   list are ignored (session.toml says which plates are used); a plate in the list whose six
//!   columns are not all present is a [`TextError::MissingColumn`].
//! * **With [`ForceCsvColumns`]**: names are matched exactly, then ignoring the unit and case;
//!   for a file without a header, names must be 1-based column numbers ("1", "2", …).
//! * **Units** from a `(…)` or `[…]` suffix or the units row: time s or ms; force N, kN or lbf;
//!   moment N·m or N·mm (written `N.m`, `Nm`, `N*m`, `N-m`, `N·m`, `N.mm`, `Nmm`, …). A column
//!   without a unit is in s, N or N·m (the AMTI/Bertec default); an unknown unit is an error.
//! * Empty fields and `NaN` are gaps (NaN). The clock follows the rule of [`crate::text`].
//!
//! Plates are labelled by their 1-based number ("1", "2", …), the key [`ForceCsvColumns`] uses.
//! Moments are about the sensor origin, in plate axes, as the plate reports them; corners come
//! from the geometry (file frame, mapped into the lab frame through the session's axes).
//!
//! The writer prints `Time (s),Fx1 (N),…,Mz1 (N.m),Fx2 (N),…`, time exactly and forces with 2
//! decimals (0.01 N) and moments with 4 (1e-4 N·m): below any plate's noise floor, and it keeps
//! the bundled sample data small. It is byte-deterministic; [`gzip_writer`] wraps it in a gzip
//! stream with no time stamp so `.csv.gz` files are deterministic too.

use super::{TextError, fmt_exact, fmt_fixed, parse_number, read_text, uniform_time_base};
use crate::frame::AxisMap;
use crate::session::{ForceCsvColumns, PlateConfig};
use crate::trial::{ForcePlate, PlateChannels, PlateType};
use std::io::Write;
use std::path::Path;

/// Decimals the writer prints: force (N) and moment (N·m).
pub const WRITE_DECIMALS_FORCE_N: usize = 2;
pub const WRITE_DECIMALS_MOMENT_NM: usize = 4;

/// Where a plate is, for files that do not say: its working-surface corners in the **file's**
/// frame (m, C3D order) and its sensor origin relative to the surface centre (plate axes, m;
/// see [`ForcePlate::origin_m`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlateGeometry {
    pub corners_m: [[f64; 3]; 4],
    pub origin_m: [f64; 3],
}

impl PlateGeometry {
    /// The geometry a session's plate entry gives, when it gives one (the origin defaults to the
    /// surface centre when only corners are stated).
    pub fn from_config(p: &PlateConfig) -> Option<PlateGeometry> {
        Some(PlateGeometry {
            corners_m: p.corners_m?,
            origin_m: p.origin_m.unwrap_or([0.0; 3]),
        })
    }
}

const COMPONENTS: [&str; 6] = ["Fx", "Fy", "Fz", "Mx", "My", "Mz"];

/// Reads a force-plate CSV. `plates[i]` is the geometry of plate number `i + 1`.
pub fn read(
    path: &Path,
    plates: &[PlateGeometry],
    columns: Option<&ForceCsvColumns>,
    axes: &AxisMap,
) -> Result<Vec<ForcePlate>, TextError> {
    let text = read_text(path)?;
    parse(path, &text, plates, columns, axes)
}

/// One parsed row with its 1-based line.
struct Row {
    line: usize,
    fields: Vec<String>,
}

fn detect_delimiter(text: &str) -> Option<u8> {
    let head: Vec<&str> = text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .take(20)
        .collect();
    let count = |c: char| head.iter().map(|l| l.matches(c).count()).sum::<usize>();
    let (tabs, semis, commas) = (count('\t'), count(';'), count(','));
    if tabs > 0 || semis > 0 {
        Some(if tabs >= semis { b'\t' } else { b';' })
    } else if commas > 0 {
        Some(b',')
    } else {
        None
    }
}

fn split_rows(path: &Path, text: &str) -> Result<(Vec<Row>, Option<u8>), TextError> {
    let delim = detect_delimiter(text);
    let mut rows = Vec::new();
    match delim {
        Some(d) => {
            let mut rdr = csv::ReaderBuilder::new()
                .delimiter(d)
                .has_headers(false)
                .flexible(true)
                .trim(csv::Trim::All)
                .from_reader(text.as_bytes());
            let mut rec = csv::StringRecord::new();
            loop {
                match rdr.read_record(&mut rec) {
                    Ok(false) => break,
                    Ok(true) => {
                        let line = rec.position().map_or(0, |p| p.line() as usize);
                        if rec.iter().all(str::is_empty) {
                            continue;
                        }
                        let mut fields: Vec<String> = rec.iter().map(str::to_string).collect();
                        // A trailing delimiter gives an empty last field, not a column.
                        while fields.len() > 1 && fields.last().is_some_and(String::is_empty) {
                            fields.pop();
                        }
                        rows.push(Row { line, fields });
                    }
                    Err(e) => {
                        let line = e.position().map_or(0, |p| p.line() as usize);
                        return Err(TextError::syntax(
                            path,
                            line,
                            format!("cannot split the row: {e}"),
                        ));
                    }
                }
            }
        }
        None => {
            for (i, l) in text.lines().enumerate() {
                if !l.trim().is_empty() {
                    rows.push(Row {
                        line: i + 1,
                        fields: l.split_whitespace().map(str::to_string).collect(),
                    });
                }
            }
        }
    }
    Ok((rows, delim))
}

/// A number, with a decimal comma accepted when the delimiter cannot be a comma.
fn number(field: &str, delim: Option<u8>) -> Option<f64> {
    parse_number(field).or_else(|| {
        if delim != Some(b',') && field.matches(',').count() == 1 && !field.contains('.') {
            parse_number(&field.replace(',', "."))
        } else {
            None
        }
    })
}

fn is_numeric_row(r: &Row, delim: Option<u8>) -> bool {
    !r.fields[0].is_empty() && r.fields.iter().all(|f| number(f, delim).is_some())
}

/// Splits `Fz (N)` / `Fz [N]` into its name and unit.
fn split_unit(header: &str) -> (String, Option<String>) {
    let h = header.trim();
    for (open, close) in [('(', ')'), ('[', ']')] {
        if h.ends_with(close)
            && let Some(at) = h.rfind(open)
        {
            return (
                h[..at].trim().to_string(),
                Some(h[at + 1..h.len() - 1].trim().to_string()),
            );
        }
    }
    (h.to_string(), None)
}

fn alnum_lower(s: &str) -> String {
    s.chars()
        .filter(char::is_ascii_alphanumeric)
        .map(|c| c.to_ascii_lowercase())
        .collect()
}

fn is_time_name(name: &str) -> bool {
    matches!(
        alnum_lower(name).as_str(),
        "time" | "t" | "times" | "timestamp" | "seconds" | "sec" | "timesec"
    )
}

/// `(component index 0..6, plate number or None)` of a component column name.
fn classify_component(name: &str) -> Option<(usize, Option<u32>)> {
    let s = alnum_lower(name);
    let long = ["forx", "fory", "forz", "momx", "momy", "momz"];
    let short = ["fx", "fy", "fz", "mx", "my", "mz"];
    let mut found = None;
    for (table, len) in [(&long, 4), (&short, 2)] {
        let hits: Vec<(usize, usize)> = table
            .iter()
            .enumerate()
            .filter_map(|(c, t)| s.find(t).map(|at| (c, at)))
            .collect();
        if hits.len() == 1 {
            found = Some((hits[0].0, hits[0].1, len));
            break;
        }
        if hits.len() > 1 {
            return None;
        }
    }
    let rest = match found {
        Some((c, at, len)) => {
            let rest = format!("{}{}", &s[..at], &s[at + len..]);
            return plate_number(&rest).map(|n| (c, n));
        }
        None => s,
    };
    // `F1X` / `M2Z` (Motion Analysis and some C3D exports): letter, digits, axis.
    let b = rest.as_bytes();
    if b.len() >= 3
        && (b[0] == b'f' || b[0] == b'm')
        && b[1..b.len() - 1].iter().all(u8::is_ascii_digit)
    {
        let axis = match b[b.len() - 1] {
            b'x' => 0,
            b'y' => 1,
            b'z' => 2,
            _ => return None,
        };
        let n: u32 = rest[1..rest.len() - 1].parse().ok()?;
        return Some((if b[0] == b'f' { axis } else { 3 + axis }, Some(n)));
    }
    None
}

/// The plate number in what is left of a component column's name once the component is removed:
/// digits plus the optional words; anything else means it is some other column.
fn plate_number(rest: &str) -> Option<Option<u32>> {
    let mut r = rest.to_string();
    for word in ["forceplate", "platform", "plate", "force", "moment", "fp"] {
        r = r.replace(word, "");
    }
    if r.is_empty() {
        return Some(None);
    }
    if r.bytes().all(|b| b.is_ascii_digit()) {
        return r.parse().ok().map(Some);
    }
    None
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Time,
    Force,
    Moment,
}

fn unit_scale(unit: Option<&str>, kind: Kind) -> Result<f64, &'static str> {
    let Some(u) = unit else { return Ok(1.0) };
    let norm: String = u
        .chars()
        .filter(|c| !matches!(c, ' ' | '.' | '·' | '*' | '-' | '⋅'))
        .collect::<String>()
        .to_ascii_lowercase();
    match kind {
        Kind::Time => match norm.as_str() {
            "s" | "sec" | "" => Ok(1.0),
            "ms" => Ok(1e-3),
            _ => Err("s, ms"),
        },
        Kind::Force => match norm.as_str() {
            "n" | "" => Ok(1.0),
            "kn" => Ok(1e3),
            "lbf" => Ok(4.4482216152605),
            _ => Err("N, kN, lbf"),
        },
        Kind::Moment => match norm.as_str() {
            "nm" | "" => Ok(1.0),
            "nmm" => Ok(1e-3),
            "knm" => Ok(1e3),
            _ => Err("N·m, N·mm, kN·m"),
        },
    }
}

fn parse(
    path: &Path,
    text: &str,
    plates: &[PlateGeometry],
    columns: Option<&ForceCsvColumns>,
    axes: &AxisMap,
) -> Result<Vec<ForcePlate>, TextError> {
    if plates.is_empty() {
        return Err(TextError::syntax(
            path,
            0,
            "no plate geometry given; session.toml must list the plates",
        ));
    }
    let (rows, delim) = split_rows(path, text)?;
    let Some(first_data) = rows.iter().position(|r| is_numeric_row(r, delim)) else {
        return Err(TextError::WrongFormat {
            path: path.to_path_buf(),
            expected: "a force-plate CSV file",
            found: if rows.is_empty() {
                "the file is empty".into()
            } else {
                "no numeric data rows".into()
            },
        });
    };
    let text_rows = &rows[..first_data];

    // Column index and unit per needed channel: time, then plate p component c at 1 + 6p + c.
    let n_needed = 1 + 6 * plates.len();
    let mut col: Vec<usize> = Vec::with_capacity(n_needed);
    let mut names: Vec<String> = Vec::with_capacity(n_needed);
    let mut units: Vec<Option<String>> = vec![None; n_needed];
    let mut header_line = 0;

    if text_rows.is_empty() {
        // No header: positional, or numbered columns from the configuration.
        let width = rows[first_data].fields.len();
        if let Some(cfg) = columns {
            let num = |name: &str, what: String| -> Result<usize, TextError> {
                name.trim().parse::<usize>().ok().filter(|&n| n >= 1).map(|n| n - 1).ok_or_else(|| {
                    TextError::MissingColumn {
                        path: path.to_path_buf(),
                        line: rows[first_data].line,
                        column: name.to_string(),
                        detail: format!(
                            "{what} is configured by name, but the file has no header row; give 1-based column numbers"
                        ),
                    }
                })
            };
            col.push(num(&cfg.time, "the time column".into())?);
            for p in 1..=plates.len() {
                let set = plate_columns(path, cfg, p, rows[first_data].line)?;
                for (c, name) in set.iter().enumerate() {
                    col.push(num(name, format!("plate {p} {}", COMPONENTS[c]))?);
                }
            }
        } else {
            if width != n_needed {
                return Err(TextError::syntax(
                    path,
                    rows[first_data].line,
                    format!(
                        "no header row, so the columns must be time then Fx Fy Fz Mx My Mz per plate: \
                         expected {n_needed} columns for {} plate(s), found {width}",
                        plates.len()
                    ),
                ));
            }
            col.extend(0..n_needed);
        }
        names = col.iter().map(|c| format!("column {}", c + 1)).collect();
    } else {
        let header_at = match columns {
            Some(cfg) => text_rows
                .iter()
                .rposition(|r| find_named(&r.fields, &cfg.time).is_some()),
            None => text_rows.iter().rposition(|r| {
                r.fields
                    .iter()
                    .any(|f| is_time_name(&split_unit(strip_comment(f)).0))
                    && r.fields
                        .iter()
                        .any(|f| classify_component(&split_unit(f).0).is_some())
            }),
        };
        // The header may sit one row above the data (units row between) but no higher.
        let Some(header_at) = header_at.filter(|&h| h + 2 >= text_rows.len()) else {
            return Err(TextError::MissingColumn {
                path: path.to_path_buf(),
                line: text_rows.last().map_or(0, |r| r.line),
                column: columns.map_or("Time, Fx1 … Mz1".to_string(), |c| c.time.clone()),
                detail: "no text row just above the data names the time column and the force-plate components \
                         (the accepted names are listed in gaitlab_ingest::text::forcecsv)"
                    .into(),
            });
        };
        let header: Vec<String> = text_rows[header_at]
            .fields
            .iter()
            .map(|f| strip_comment(f).to_string())
            .collect();
        header_line = text_rows[header_at].line;
        let units_row = text_rows.get(header_at + 1);
        let missing = |column: String, detail: String| TextError::MissingColumn {
            path: path.to_path_buf(),
            line: header_line,
            column,
            detail,
        };
        if let Some(cfg) = columns {
            col.push(
                find_named(&header, &cfg.time)
                    .ok_or_else(|| missing(cfg.time.clone(), "time column".into()))?,
            );
            for p in 1..=plates.len() {
                let set = plate_columns(path, cfg, p, header_line)?;
                for (c, name) in set.iter().enumerate() {
                    col.push(find_named(&header, name).ok_or_else(|| {
                        missing(
                            name.clone(),
                            format!(
                                "plate {p} {} (lab.force_csv); the header is {header:?}",
                                COMPONENTS[c]
                            ),
                        )
                    })?);
                }
            }
        } else {
            let time = header
                .iter()
                .position(|f| is_time_name(&split_unit(f).0))
                .ok_or_else(|| missing("time".into(), format!("the header is {header:?}")))?;
            col.push(time);
            let mut table: Vec<[Option<usize>; 6]> = vec![[None; 6]; plates.len()];
            let classified: Vec<(usize, usize, Option<u32>)> = header
                .iter()
                .enumerate()
                .filter_map(|(i, f)| classify_component(&split_unit(f).0).map(|(c, n)| (i, c, n)))
                .collect();
            let numbered = classified.iter().any(|&(_, _, n)| n.is_some());
            for &(i, c, n) in &classified {
                let plate = match (n, numbered) {
                    (Some(n), _) => n as usize,
                    (None, false) => 1,
                    (None, true) => {
                        return Err(TextError::syntax(
                            path,
                            header_line,
                            format!(
                                "column \"{}\" has no plate number but other columns do",
                                header[i]
                            ),
                        ));
                    }
                };
                if plate == 0 || plate > plates.len() {
                    continue;
                }
                let slot = &mut table[plate - 1][c];
                if let Some(prev) = *slot {
                    return Err(TextError::syntax(
                        path,
                        header_line,
                        format!(
                            "columns \"{}\" and \"{}\" are both plate {plate} {}",
                            header[prev], header[i], COMPONENTS[c]
                        ),
                    ));
                }
                *slot = Some(i);
            }
            for (p, set) in table.iter().enumerate() {
                for (c, slot) in set.iter().enumerate() {
                    col.push(slot.ok_or_else(|| {
                        missing(
                            format!("{}{}", COMPONENTS[c], p + 1),
                            format!(
                                "plate {} needs Fx Fy Fz Mx My Mz; the header is {header:?}",
                                p + 1
                            ),
                        )
                    })?);
                }
            }
        }
        for (k, &c) in col.iter().enumerate() {
            let (name, unit) = split_unit(header.get(c).map_or("", String::as_str));
            names.push(if name.is_empty() {
                format!("column {}", c + 1)
            } else {
                header[c].clone()
            });
            units[k] = unit.or_else(|| {
                units_row
                    .and_then(|r| r.fields.get(c))
                    .map(|u| u.trim_matches(['(', ')', '[', ']']).to_string())
            });
        }
    }

    let mut scales = Vec::with_capacity(n_needed);
    for k in 0..n_needed {
        let kind = match k {
            0 => Kind::Time,
            k if (k - 1) % 6 < 3 => Kind::Force,
            _ => Kind::Moment,
        };
        let scale =
            unit_scale(units[k].as_deref(), kind).map_err(|known| TextError::UnknownUnit {
                path: path.to_path_buf(),
                line: header_line,
                column: names[k].clone(),
                unit: units[k].clone().unwrap_or_default(),
                known,
            })?;
        scales.push(scale);
    }

    let data = &rows[first_data..];
    let width_needed = col.iter().max().map_or(0, |m| m + 1);
    let mut values: Vec<Vec<f64>> = vec![Vec::with_capacity(data.len()); n_needed];
    let mut lines = Vec::with_capacity(data.len());
    for (k, r) in data.iter().enumerate() {
        if r.fields.len() < width_needed {
            let expected = format!("{width_needed} fields, found {}", r.fields.len());
            if k + 1 == data.len() {
                return Err(TextError::Truncated {
                    path: path.to_path_buf(),
                    line: r.line,
                    expected,
                });
            }
            return Err(TextError::syntax(
                path,
                r.line,
                format!("expected {expected}"),
            ));
        }
        for (j, &c) in col.iter().enumerate() {
            let f = &r.fields[c];
            let v = number(f, delim).ok_or_else(|| TextError::NonNumeric {
                path: path.to_path_buf(),
                line: r.line,
                column: names[j].clone(),
                value: f.clone(),
            })?;
            values[j].push(v * scales[j]);
        }
        lines.push(r.line);
    }
    if let Some(k) = values[0].iter().position(|t| !t.is_finite()) {
        return Err(TextError::NonNumeric {
            path: path.to_path_buf(),
            line: lines[k],
            column: names[0].clone(),
            value: data[k].fields[col[0]].clone(),
        });
    }
    let end_line = text.lines().count() + 1;
    let time = uniform_time_base(path, &values[0], &lines, None, end_line)?;

    let mut out = Vec::with_capacity(plates.len());
    let mut it = values.into_iter().skip(1);
    for (p, g) in plates.iter().enumerate() {
        let mut take = || it.next().unwrap_or_default();
        let channels = PlateChannels {
            fx_n: take(),
            fy_n: take(),
            fz_n: take(),
            mx_nm: take(),
            my_nm: take(),
            mz_nm: take(),
        };
        out.push(ForcePlate {
            label: (p + 1).to_string(),
            time,
            plate_type: PlateType::SixComponent,
            corners_m: g.corners_m.map(|c| axes.to_lab(c)),
            origin_m: g.origin_m,
            cop_polynomial: None,
            channels,
        });
    }
    Ok(out)
}

fn strip_comment(f: &str) -> &str {
    f.trim_start_matches(['%', '#']).trim()
}

/// A configured column name in a header: exact first, then ignoring unit and case.
fn find_named(header: &[String], name: &str) -> Option<usize> {
    let name = name.trim();
    header
        .iter()
        .position(|h| strip_comment(h) == name)
        .or_else(|| {
            let base = split_unit(name).0.to_lowercase();
            header
                .iter()
                .position(|h| split_unit(strip_comment(h)).0.to_lowercase() == base)
        })
}

fn plate_columns<'a>(
    path: &Path,
    cfg: &'a ForceCsvColumns,
    plate: usize,
    line: usize,
) -> Result<&'a [String; 6], TextError> {
    cfg.plates
        .iter()
        .find(|(k, _)| k.trim().parse::<usize>().ok() == Some(plate))
        .map(|(_, v)| v)
        .ok_or_else(|| TextError::MissingColumn {
            path: path.to_path_buf(),
            line,
            column: format!("plate {plate}"),
            detail: format!(
                "lab.force_csv.plates has no entry \"{plate}\" (it has {:?})",
                cfg.plates.keys().collect::<Vec<_>>()
            ),
        })
}

/// Writes `plates` as one CSV (see the module comment for the layout and resolution). All plates
/// must share one clock.
pub fn write<W: Write>(plates: &[ForcePlate], out: &mut W) -> std::io::Result<()> {
    let invalid = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
    let Some(first) = plates.first() else {
        return Err(invalid("no force plates to write".into()));
    };
    let n = first.channels.len();
    for p in plates {
        let c = &p.channels;
        if p.time != first.time {
            return Err(invalid(format!(
                "plate {:?} has clock {:?} but {:?} has {:?}; one CSV has one time column",
                p.label, p.time, first.label, first.time
            )));
        }
        if [
            c.fx_n.len(),
            c.fy_n.len(),
            c.fz_n.len(),
            c.mx_nm.len(),
            c.my_nm.len(),
            c.mz_nm.len(),
        ] != [n; 6]
        {
            return Err(invalid(format!(
                "plate {:?} does not have {n} samples in every channel",
                p.label
            )));
        }
    }
    let mut w = std::io::BufWriter::new(out);
    write!(w, "Time (s)")?;
    for k in 1..=plates.len() {
        write!(
            w,
            ",Fx{k} (N),Fy{k} (N),Fz{k} (N),Mx{k} (N.m),My{k} (N.m),Mz{k} (N.m)"
        )?;
    }
    writeln!(w)?;
    for i in 0..n {
        write!(w, "{}", fmt_exact(first.time.time_s(i)))?;
        for p in plates {
            let c = &p.channels;
            for x in [c.fx_n[i], c.fy_n[i], c.fz_n[i]] {
                write!(w, ",{}", fmt_fixed(x, WRITE_DECIMALS_FORCE_N))?;
            }
            for x in [c.mx_nm[i], c.my_nm[i], c.mz_nm[i]] {
                write!(w, ",{}", fmt_fixed(x, WRITE_DECIMALS_MOMENT_NM))?;
            }
        }
        writeln!(w)?;
    }
    w.flush()
}

/// A gzip stream with no time stamp, no file name and a fixed OS byte, so equal input gives equal
/// `.csv.gz` bytes. Call `finish()` on it when done.
pub fn gzip_writer<W: Write>(out: W) -> flate2::write::GzEncoder<W> {
    flate2::GzBuilder::new()
        .mtime(0)
        .operating_system(255)
        .write(out, flate2::Compression::default())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trial::TimeBase;

    fn geometry() -> Vec<PlateGeometry> {
        let g = |x0: f64| PlateGeometry {
            corners_m: [
                [x0 + 0.5, 0.0, 1.6],
                [x0, 0.0, 1.6],
                [x0, 0.0, 0.0],
                [x0 + 0.5, 0.0, 0.0],
            ],
            origin_m: [0.0, 0.0, 0.04],
        };
        vec![g(0.0), g(0.5)]
    }

    fn plates() -> Vec<ForcePlate> {
        let time = TimeBase {
            rate_hz: 1000.0,
            first_time_s: 0.0,
        };
        geometry()
            .iter()
            .enumerate()
            .map(|(p, g)| ForcePlate {
                label: (p + 1).to_string(),
                time,
                plate_type: PlateType::SixComponent,
                corners_m: g.corners_m,
                origin_m: g.origin_m,
                cop_polynomial: None,
                channels: PlateChannels {
                    fx_n: vec![1.25, -3.0, f64::NAN, 0.0],
                    fy_n: vec![0.5, 0.25, 0.0, 0.0],
                    fz_n: vec![700.0 + p as f64, 650.5, 10.0, 0.0],
                    mx_nm: vec![12.3456, -1.0, 0.0, 0.0],
                    my_nm: vec![-7.5, 2.0, 0.0, 0.0],
                    mz_nm: vec![0.1234, 0.0, 0.0, -0.0001],
                },
            })
            .collect()
    }

    fn read_str(
        text: &str,
        n: usize,
        cols: Option<&ForceCsvColumns>,
    ) -> Result<Vec<ForcePlate>, TextError> {
        parse(
            Path::new("mem.csv"),
            text,
            &geometry()[..n],
            cols,
            &AxisMap::IDENTITY,
        )
    }

    #[test]
    fn round_trip_is_exact_at_the_written_resolution() {
        let p = plates();
        let mut buf = Vec::new();
        write(&p, &mut buf).unwrap();
        let text = String::from_utf8(buf.clone()).unwrap();
        assert!(
            text.starts_with(
                "Time (s),Fx1 (N),Fy1 (N),Fz1 (N),Mx1 (N.m),My1 (N.m),Mz1 (N.m),Fx2 (N)"
            )
        );
        let back = read_str(&text, 2, None).unwrap();
        // The written values are already on the 0.01 N / 1e-4 N·m grid, so they come back equal.
        for (a, b) in back.iter().zip(&p) {
            assert_eq!(
                (&a.label, a.time, a.corners_m, a.origin_m),
                (&b.label, b.time, b.corners_m, b.origin_m)
            );
            let (ca, cb) = (&a.channels, &b.channels);
            for (x, y) in ca
                .fx_n
                .iter()
                .zip(&cb.fx_n)
                .chain(ca.mz_nm.iter().zip(&cb.mz_nm))
            {
                assert!((x.is_nan() && y.is_nan()) || x == y, "{x} {y}");
            }
        }
        let mut again = Vec::new();
        write(&back, &mut again).unwrap();
        assert_eq!(again, buf);
    }

    #[test]
    fn header_variants() {
        // CRLF, semicolon with decimal commas, preamble, N·mm and ms units, FP1.Fx naming.
        let t = "Bertec export;v2\r\nSample rate;1000\r\n\
                 Time (ms);FP1.Fx (N);FP1.Fy (N);FP1.Fz (N);FP1.Mx (N.mm);FP1.My (N·mm);FP1.Mz (Nmm);COPx\r\n\
                 0;1,5;2;700;1000;-2000;30;0,1\r\n1;1,5;2;700;1000;-2000;30;0,1\r\n";
        let p = read_str(t, 1, None).unwrap();
        assert_eq!(
            p[0].time,
            TimeBase {
                rate_hz: 1000.0,
                first_time_s: 0.0
            }
        );
        assert_eq!(
            (
                p[0].channels.fx_n[0],
                p[0].channels.mx_nm[0],
                p[0].channels.my_nm[1]
            ),
            (1.5, 1.0, -2.0)
        );

        // Tab, units row, Force.Fx1 naming, kN.
        let t = "%Time\tForce.Fx1\tForce.Fy1\tForce.Fz1\tMoment.Mx1\tMoment.My1\tMoment.Mz1\n\
                 s\tkN\tkN\tkN\tN.m\tN.m\tN.m\n0\t0.001\t0\t0.7\t1\t2\t3\n0.5\t0.001\t0\t0.7\t1\t2\t3\n";
        let p = read_str(t, 1, None).unwrap();
        assert_eq!(
            (
                p[0].time.rate_hz,
                p[0].channels.fz_n[0],
                p[0].channels.fx_n[1]
            ),
            (2.0, 700.0, 1.0)
        );

        // Old Mac line ends (CR only).
        let p = read_str(
            "Time,Fx,Fy,Fz,Mx,My,Mz\r0,1,2,3,4,5,6\r0.01,1,2,3,4,5,7\r",
            1,
            None,
        )
        .unwrap();
        assert_eq!((p[0].time.rate_hz, p[0].channels.mz_nm[1]), (100.0, 7.0));

        // No header, comma, empty field as a gap.
        let t = "0.0,1,2,3,4,5,6\n0.01,,2,3,4,5,6\n";
        let p = read_str(t, 1, None).unwrap();
        assert!(p[0].channels.fx_n[1].is_nan());
        assert_eq!(p[0].time.rate_hz, 100.0);

        // Configured names (unit-insensitive) and configured column numbers without a header.
        let cfg = ForceCsvColumns {
            time: "Zeit".into(),
            plates: [(
                "1".to_string(),
                ["A", "B", "C", "D", "E", "F"].map(String::from),
            )]
            .into_iter()
            .collect(),
        };
        let t = "Zeit,F,E,D,C,B,A (kN)\n0,6,5,4,3,2,1\n1,6,5,4,3,2,1\n";
        let p = read_str(t, 1, Some(&cfg)).unwrap();
        assert_eq!(
            (p[0].channels.fx_n[0], p[0].channels.mz_nm[0]),
            (1000.0, 6.0)
        );
        let cfg_n = ForceCsvColumns {
            time: "1".into(),
            plates: [(
                "1".to_string(),
                ["7", "6", "5", "4", "3", "2"].map(String::from),
            )]
            .into_iter()
            .collect(),
        };
        let p = read_str(
            "0\t1\t2\t3\t4\t5\t6\n1\t1\t2\t3\t4\t5\t6\n",
            1,
            Some(&cfg_n),
        )
        .unwrap();
        assert_eq!(p[0].channels.fx_n[0], 6.0);
    }

    #[test]
    fn component_names() {
        for (name, want) in [
            ("Fx1", Some((0, Some(1)))),
            ("FP2.MomZ", Some((5, Some(2)))),
            ("Force.Fz3", Some((2, Some(3)))),
            ("1:My", Some((4, Some(1)))),
            ("F2Y", Some((1, Some(2)))),
            ("M1Z", Some((5, Some(1)))),
            ("Fz", Some((2, None))),
            ("Plate 2 Mx", Some((3, Some(2)))),
            ("COPx", None),
            ("EMG1", None),
        ] {
            assert_eq!(classify_component(name), want, "{name}");
        }
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        let e = read_str("Time,Fx,Fy,Fz,Mx,My\n0,1,2,3,4,5\n", 1, None).unwrap_err();
        assert!(matches!(e, TextError::MissingColumn { line: 1, .. }), "{e}");
        assert!(e.to_string().contains("Mz1"), "{e}");
        let e = read_str(
            "Time,Fx,Fy,Fz,Mx,My,Mz\n0,1,2,3,4,5,6\n0.1,1,2,x3,4,5,6\n",
            1,
            None,
        )
        .unwrap_err();
        assert!(matches!(e, TextError::NonNumeric { line: 3, .. }), "{e}");
        assert!(e.to_string().contains("\"Fz\""), "{e}");
        let e = read_str(
            "Time,Fx,Fy,Fz,Mx,My,Mz\n0,1,2,3,4,5,6\n0.1,1,2,3\n",
            1,
            None,
        )
        .unwrap_err();
        assert!(matches!(e, TextError::Truncated { line: 3, .. }), "{e}");
        let e = read_str(
            "Time,Fx (lbs),Fy,Fz,Mx,My,Mz\n0,1,2,3,4,5,6\n0.1,1,2,3,4,5,6\n",
            1,
            None,
        )
        .unwrap_err();
        assert!(matches!(e, TextError::UnknownUnit { .. }), "{e}");
        let e = read_str("0,1,2,3,4,5,6,7\n", 1, None).unwrap_err();
        assert!(e.to_string().contains("expected 7 columns"), "{e}");
        let e = read_str("hello world\n", 1, None).unwrap_err();
        assert!(matches!(e, TextError::WrongFormat { .. }), "{e}");
        let e = read_str(
            "Time,Fx,Fy,Fz,Mx,My,Mz\n0,1,2,3,4,5,6\n0.1,1,2,3,4,5,6\n0.35,1,2,3,4,5,6\n",
            1,
            None,
        )
        .unwrap_err();
        assert!(matches!(e, TextError::NonUniformTime { .. }), "{e}");
    }

    #[test]
    fn gzip_output_is_deterministic_and_readable() {
        let mut a = gzip_writer(Vec::new());
        write(&plates(), &mut a).unwrap();
        let a = a.finish().unwrap();
        let mut b = gzip_writer(Vec::new());
        write(&plates(), &mut b).unwrap();
        assert_eq!(a, b.finish().unwrap());
        assert_eq!(&a[4..8], &[0, 0, 0, 0]);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.csv.gz");
        std::fs::write(&path, &a).unwrap();
        let back = read(&path, &geometry(), None, &AxisMap::IDENTITY).unwrap();
        assert_eq!(back[1].channels.fz_n[0], 701.0);
        std::fs::write(&path, &a[..a.len() / 2]).unwrap();
        let e = read(&path, &geometry(), None, &AxisMap::IDENTITY).unwrap_err();
        assert!(matches!(e, TextError::Gzip { .. }), "{e}");
        assert!(e.to_string().contains("truncated"), "{e}");
    }
}
