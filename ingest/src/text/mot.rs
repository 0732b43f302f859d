//! OpenSim MOT/STO ground-reaction files: read into [`WrenchStream`]s (lab frame, force on the
//! body), write back.
//!
//! Layout: header lines up to `endheader` (the old `name …`/`datacolumns N`/`datarows N`/
//! `range a b` form and the OpenSim 4 `version=1`/`nRows=N`/`nColumns=N`/`inDegrees=yes|no`
//! form; an optional `DataRate=` states the rate), one whitespace-separated line of column
//! names, then the data rows. Units are OpenSim's: force N, point (CoP) m, torque N·m.
//!
//! Columns are grouped per applied force by their names, in either OpenSim style:
//! `{P}force{M}_v{x,y,z}` (force), `{P}force{M}_p{x,y,z}` (point) and `{P}torque{M}_{x,y,z}`
//! (`moment` is accepted for `torque`), where the prefix `P` and infix `M` carry the tag:
//! `ground_force_vx` / `l_ground_force_vx` (Gait2354 tutorial style) or `ground_force_r_vx` /
//! `ground_force_l_vx` (Rajagopal style). A tag token `r`/`right` or `l`/`left` gives the side;
//! the untagged group of the tutorial style is the right foot when the only other group is the
//! left one (that is how OpenSim's Gait2354 external-loads file applies it), else it has no side.
//! All nine columns of a group must be present.
//!
//! What the reader keeps: force and point mapped into the lab frame; the point is NaN where the
//! file's force is exactly zero (OpenSim writes arbitrary points there, e.g. 2.58 m in
//! `subject01_walk1_grf.mot`; a point of application of no force is undefined). The free moment
//! is the lab-vertical component of the torque. [`WrenchStream`] has no field for the torque's
//! horizontal components (up to 2.5 N·m in `subject01_walk1_grf.mot`), so they are not carried.
//! `inDegrees` concerns rotational coordinates only; ground reactions are never angles, so it
//! changes nothing here, but a file without force columns (an inverse-kinematics `.mot` with
//! `inDegrees=yes`) is reported as the wrong kind of MOT. The clock follows [`crate::text`].
//!
//! The writer uses the Rajagopal style (`ground_force_{tag}_…`, tag `r`/`l` for streams labelled
//! by their side, else the label), prints every number exactly (shortest round-trip form: a MOT
//! is what `gaitlab convert` hands to OpenSim, so it must carry the plate maths' full precision),
//! states `DataRate=` and the force convention, and is byte-deterministic. All
//! streams must share one clock, since a MOT file has one time column.

use super::{TextError, fmt_exact, parse_number, read_text, uniform_time_base};
use crate::frame::AxisMap;
use crate::trial::{Side, WrenchStream};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// Which quantity of a group a column is.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Quantity {
    Force,
    Point,
    Torque,
}

/// Splits a column name into its group key (prefix, infix), quantity and axis, if it is a
/// ground-reaction column.
fn classify(name: &str) -> Option<((String, String), Quantity, usize)> {
    let lower = name.to_ascii_lowercase();
    let axis = match lower.as_bytes().last()? {
        b'x' => 0,
        b'y' => 1,
        b'z' => 2,
        _ => return None,
    };
    let body = &lower[..lower.len() - 1];
    let (stem, quantity, word) = if let Some(stem) = body.strip_suffix("_v") {
        (stem, Quantity::Force, "force")
    } else if let Some(stem) = body.strip_suffix("_p") {
        (stem, Quantity::Point, "force")
    } else if let Some(stem) = body.strip_suffix('_') {
        let word = if stem.contains("torque") {
            "torque"
        } else {
            "moment"
        };
        (stem, Quantity::Torque, word)
    } else {
        return None;
    };
    let at = stem.rfind(word)?;
    Some((
        (stem[..at].to_string(), stem[at + word.len()..].to_string()),
        quantity,
        axis,
    ))
}

/// The tag of a group: its prefix without the trailing `ground_`, and its infix, joined.
fn tag_of(key: &(String, String)) -> String {
    let p = key
        .0
        .strip_suffix("ground_")
        .unwrap_or(&key.0)
        .trim_matches('_');
    let m = key.1.trim_matches('_');
    [p, m]
        .iter()
        .filter(|s| !s.is_empty())
        .copied()
        .collect::<Vec<_>>()
        .join("_")
}

fn side_of_tag(tag: &str) -> Option<Side> {
    let mut left = false;
    let mut right = false;
    for t in tag.split(['_', '.', '-']) {
        match t.to_ascii_lowercase().as_str() {
            "l" | "left" => left = true,
            "r" | "right" => right = true,
            _ => {}
        }
    }
    match (left, right) {
        (true, false) => Some(Side::Left),
        (false, true) => Some(Side::Right),
        _ => None,
    }
}

struct Group {
    tag: String,
    /// Column index per quantity (force, point, torque) and axis.
    cols: [[Option<usize>; 3]; 3],
}

/// Reads a MOT/STO file's ground reactions and maps them into the lab frame through `axes`.
pub fn read(path: &Path, axes: &AxisMap) -> Result<Vec<WrenchStream>, TextError> {
    let text = read_text(path)?;
    parse(path, &text, axes)
}

fn parse(path: &Path, text: &str, axes: &AxisMap) -> Result<Vec<WrenchStream>, TextError> {
    let lines: Vec<&str> = text
        .lines()
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .collect();
    let Some(end) = lines
        .iter()
        .position(|l| l.trim().eq_ignore_ascii_case("endheader"))
    else {
        return Err(TextError::WrongFormat {
            path: path.to_path_buf(),
            expected: "an OpenSim MOT/STO file",
            found: "no \"endheader\" line".into(),
        });
    };
    let mut n_rows: Option<(usize, usize)> = None;
    let mut n_cols: Option<(usize, usize)> = None;
    let mut stated_rate = None;
    let mut in_degrees = false;
    for (i, line) in lines[..end].iter().enumerate().skip(1) {
        let line_no = i + 1;
        let (key, value) = match line.split_once('=') {
            Some((k, v)) => (k.trim(), v.trim()),
            None => {
                let mut it = line.split_whitespace();
                (it.next().unwrap_or(""), it.next().unwrap_or(""))
            }
        };
        let count = |v: &str| -> Result<usize, TextError> {
            v.parse::<usize>().map_err(|_| TextError::NonNumeric {
                path: path.to_path_buf(),
                line: line_no,
                column: key.to_string(),
                value: v.to_string(),
            })
        };
        match key.to_ascii_lowercase().as_str() {
            "nrows" | "datarows" => n_rows = Some((count(value)?, line_no)),
            "ncolumns" | "datacolumns" => n_cols = Some((count(value)?, line_no)),
            "datarate" => {
                let rate = value.parse::<f64>().map_err(|_| TextError::NonNumeric {
                    path: path.to_path_buf(),
                    line: line_no,
                    column: key.to_string(),
                    value: value.to_string(),
                })?;
                stated_rate = Some((rate, line_no));
            }
            "indegrees" => {
                in_degrees = match value.to_ascii_lowercase().as_str() {
                    "yes" => true,
                    "no" => false,
                    _ => {
                        return Err(TextError::syntax(
                            path,
                            line_no,
                            format!("inDegrees must be \"yes\" or \"no\", found \"{value}\""),
                        ));
                    }
                }
            }
            _ => {}
        }
    }
    let Some(names_at) = (end + 1..lines.len()).find(|&i| !lines[i].trim().is_empty()) else {
        return Err(TextError::Truncated {
            path: path.to_path_buf(),
            line: lines.len() + 1,
            expected: "the column-name line after endheader".into(),
        });
    };
    let names: Vec<&str> = lines[names_at].split_whitespace().collect();
    if let Some((n, line)) = n_cols
        && n != names.len()
    {
        return Err(TextError::syntax(
            path,
            names_at + 1,
            format!(
                "{} column names but line {line} says {n} columns",
                names.len()
            ),
        ));
    }
    let time_col = names
        .iter()
        .position(|n| n.eq_ignore_ascii_case("time"))
        .ok_or_else(|| TextError::MissingColumn {
            path: path.to_path_buf(),
            line: names_at + 1,
            column: "time".into(),
            detail: "a MOT/STO file needs a time column".into(),
        })?;

    let mut groups: Vec<Group> = Vec::new();
    let mut by_key: BTreeMap<(String, String), usize> = BTreeMap::new();
    for (c, name) in names.iter().enumerate() {
        let Some((key, q, axis)) = classify(name) else {
            continue;
        };
        let g = *by_key.entry(key.clone()).or_insert_with(|| {
            groups.push(Group {
                tag: tag_of(&key),
                cols: [[None; 3]; 3],
            });
            groups.len() - 1
        });
        let slot = &mut groups[g].cols[q as usize][axis];
        if slot.is_some() {
            return Err(TextError::syntax(
                path,
                names_at + 1,
                format!("column \"{name}\" appears twice"),
            ));
        }
        *slot = Some(c);
    }
    // A torque-only group (a tag that has no force columns) is not a ground reaction.
    groups.retain(|g| g.cols[Quantity::Force as usize].iter().any(Option::is_some));
    if groups.is_empty() {
        let hint = if in_degrees {
            " (inDegrees=yes: this looks like a kinematics file)"
        } else {
            ""
        };
        return Err(TextError::WrongFormat {
            path: path.to_path_buf(),
            expected: "a ground-reaction MOT/STO file",
            found: format!("no …force_vx/vy/vz columns among {names:?}{hint}"),
        });
    }
    // Every group needs all nine columns; resolve them to indices once.
    let mut resolved: Vec<[[usize; 3]; 3]> = Vec::with_capacity(groups.len());
    for g in &groups {
        let mut cols = [[0usize; 3]; 3];
        for (q, qname) in [
            (Quantity::Force, "force_v"),
            (Quantity::Point, "force_p"),
            (Quantity::Torque, "torque_"),
        ] {
            for (axis, a) in ["x", "y", "z"].iter().enumerate() {
                cols[q as usize][axis] = g.cols[q as usize][axis].ok_or_else(|| {
                    let group = if g.tag.is_empty() { "ground" } else { &g.tag };
                    TextError::MissingColumn {
                        path: path.to_path_buf(),
                        line: names_at + 1,
                        column: format!("{qname}{a} of group \"{group}\""),
                        detail: "each applied force needs force, point and torque columns for x, y and z"
                            .into(),
                    }
                })?;
            }
        }
        resolved.push(cols);
    }

    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut times = Vec::new();
    let mut time_lines = Vec::new();
    let data: Vec<usize> = (names_at + 1..lines.len())
        .filter(|&i| !lines[i].trim().is_empty())
        .collect();
    for (k, &i) in data.iter().enumerate() {
        let line_no = i + 1;
        let fields: Vec<&str> = lines[i].split_whitespace().collect();
        if fields.len() != names.len() {
            if k + 1 == data.len() && fields.len() < names.len() {
                return Err(TextError::Truncated {
                    path: path.to_path_buf(),
                    line: line_no,
                    expected: format!(
                        "{} fields in the last row, found {}",
                        names.len(),
                        fields.len()
                    ),
                });
            }
            return Err(TextError::syntax(
                path,
                line_no,
                format!("expected {} fields, found {}", names.len(), fields.len()),
            ));
        }
        let mut row = Vec::with_capacity(fields.len());
        for (c, f) in fields.iter().enumerate() {
            // MOT has no empty fields (whitespace-split), so a gap is an explicit NaN.
            let v = parse_number(f).ok_or_else(|| TextError::NonNumeric {
                path: path.to_path_buf(),
                line: line_no,
                column: names[c].to_string(),
                value: f.to_string(),
            })?;
            row.push(v);
        }
        if !row[time_col].is_finite() {
            return Err(TextError::NonNumeric {
                path: path.to_path_buf(),
                line: line_no,
                column: names[time_col].to_string(),
                value: fields[time_col].to_string(),
            });
        }
        times.push(row[time_col]);
        time_lines.push(line_no);
        rows.push(row);
    }
    if let Some((n, line)) = n_rows
        && rows.len() != n
    {
        if rows.len() < n {
            return Err(TextError::Truncated {
                path: path.to_path_buf(),
                line: lines.len() + 1,
                expected: format!("{n} data rows (line {line}), found {}", rows.len()),
            });
        }
        return Err(TextError::syntax(
            path,
            line,
            format!("says {n} rows but the file has {}", rows.len()),
        ));
    }
    let time = uniform_time_base(path, &times, &time_lines, stated_rate, lines.len() + 1)?;

    let left_present = groups
        .iter()
        .any(|g| side_of_tag(&g.tag) == Some(Side::Left));
    let untagged_is_right = groups.len() == 2 && left_present;
    let mut out = Vec::with_capacity(groups.len());
    for (g, cols) in groups.iter().zip(&resolved) {
        let side = if g.tag.is_empty() {
            untagged_is_right.then_some(Side::Right)
        } else {
            side_of_tag(&g.tag)
        };
        let label = match (g.tag.to_ascii_lowercase().as_str(), side) {
            ("r" | "right", _) | ("", Some(Side::Right)) => "right".to_string(),
            ("l" | "left", _) => "left".to_string(),
            ("", _) => "ground".to_string(),
            _ => g.tag.clone(),
        };
        let col = |q: Quantity, row: &[f64]| -> [f64; 3] {
            let c = cols[q as usize];
            [row[c[0]], row[c[1]], row[c[2]]]
        };
        let mut w = WrenchStream {
            label,
            side,
            time,
            grf_n: Vec::with_capacity(rows.len()),
            cop_m: Vec::with_capacity(rows.len()),
            free_moment_nm: Vec::with_capacity(rows.len()),
        };
        for row in &rows {
            let f = col(Quantity::Force, row);
            let p = col(Quantity::Point, row);
            let t = col(Quantity::Torque, row);
            w.grf_n.push(axes.to_lab(f));
            w.cop_m.push(if f == [0.0; 3] {
                [f64::NAN; 3]
            } else {
                axes.to_lab(p)
            });
            w.free_moment_nm.push(axes.to_lab(t)[1]);
        }
        out.push(w);
    }
    Ok(out)
}

/// The column tag the writer uses for a stream (see the module comment).
fn write_tag(w: &WrenchStream) -> std::io::Result<String> {
    let invalid = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
    if w.label.chars().any(char::is_whitespace) {
        return Err(invalid(format!(
            "wrench label {:?} holds whitespace, which MOT column names cannot",
            w.label
        )));
    }
    Ok(match w.side {
        Some(s) if w.label.is_empty() || w.label == s.as_str() => {
            if s == Side::Left { "l" } else { "r" }.to_string()
        }
        Some(s) if side_of_tag(&w.label) == Some(s) => w.label.clone(),
        Some(s) => format!("{}_{}", w.label, if s == Side::Left { "l" } else { "r" }),
        None if w.label.is_empty() || side_of_tag(&w.label).is_some() => {
            return Err(invalid(format!(
                "wrench label {:?} without a side would read back with a side (or as nothing); label it \
                 distinctly or give its side",
                w.label
            )));
        }
        None => w.label.clone(),
    })
}

/// Writes `wrenches` (lab frame) as an OpenSim MOT file in the file frame given by `axes`.
pub fn write<W: Write>(
    wrenches: &[WrenchStream],
    axes: &AxisMap,
    out: &mut W,
) -> std::io::Result<()> {
    let invalid = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
    let Some(first) = wrenches.first() else {
        return Err(invalid("no wrench streams to write".into()));
    };
    let n = first.grf_n.len();
    for w in wrenches {
        if w.time != first.time {
            return Err(invalid(format!(
                "stream {:?} has clock {:?} but {:?} has {:?}; a MOT file has one time column",
                w.label, w.time, first.label, first.time
            )));
        }
        if w.grf_n.len() != n || w.cop_m.len() != n || w.free_moment_nm.len() != n {
            return Err(invalid(format!(
                "stream {:?} does not have {n} samples in every field",
                w.label
            )));
        }
    }
    let tags: Vec<String> = wrenches.iter().map(write_tag).collect::<Result<_, _>>()?;
    for (i, t) in tags.iter().enumerate() {
        if tags[..i].contains(t) {
            return Err(invalid(format!(
                "two wrench streams would both be written as \"ground_force_{t}_…\""
            )));
        }
    }
    let mut w = std::io::BufWriter::new(out);
    writeln!(w, "ground_reactions")?;
    writeln!(w, "version=1")?;
    writeln!(w, "nRows={n}")?;
    writeln!(w, "nColumns={}", 1 + 9 * wrenches.len())?;
    writeln!(w, "inDegrees=no")?;
    writeln!(w, "DataRate={}", fmt_exact(first.time.rate_hz))?;
    // OpenSim ignores header lines it does not know; this one says what the columns are.
    writeln!(
        w,
        "gaitlab_convention=force on the body (ground reaction) N; point = centre of pressure m; torque = free moment at the CoP N.m"
    )?;
    writeln!(w, "endheader")?;
    write!(w, "time")?;
    for t in &tags {
        for a in ["x", "y", "z"] {
            write!(w, "\tground_force_{t}_v{a}")?;
        }
        for a in ["x", "y", "z"] {
            write!(w, "\tground_force_{t}_p{a}")?;
        }
        for a in ["x", "y", "z"] {
            write!(w, "\tground_torque_{t}_{a}")?;
        }
    }
    writeln!(w)?;
    for i in 0..n {
        write!(w, "{}", fmt_exact(first.time.time_s(i)))?;
        for s in wrenches {
            for x in axes.to_file(s.grf_n[i]) {
                write!(w, "\t{}", fmt_exact(x))?;
            }
            for x in axes.to_file(s.cop_m[i]) {
                write!(w, "\t{}", fmt_exact(x))?;
            }
            for x in axes.to_file([0.0, s.free_moment_nm[i], 0.0]) {
                write!(w, "\t{}", fmt_exact(x))?;
            }
        }
        writeln!(w)?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trial::TimeBase;

    fn streams() -> Vec<WrenchStream> {
        let time = TimeBase {
            rate_hz: 2000.0,
            first_time_s: 0.25,
        };
        let mk = |label: &str, side, s: f64| WrenchStream {
            label: label.into(),
            side,
            time,
            grf_n: vec![[10.0 * s, 700.25, -3.5], [0.0; 3], [1.0, 2.0, 3.0]],
            cop_m: vec![[0.123456, 0.0, 0.2 * s], [f64::NAN; 3], [0.5, 0.0, -0.1]],
            free_moment_nm: vec![1.2345 * s, 0.0, -0.5],
        };
        vec![
            mk("right", Some(Side::Right), 1.0),
            mk("left", Some(Side::Left), -1.0),
            mk("belt3", None, 2.0),
        ]
    }

    #[test]
    fn round_trip_keeps_labels_sides_and_values() {
        let axes = AxisMap {
            x: "+X".parse().unwrap(),
            y: "+Z".parse().unwrap(),
            z: "-Y".parse().unwrap(),
        };
        let s = streams();
        let mut buf = Vec::new();
        write(&s, &axes, &mut buf).unwrap();
        let text = String::from_utf8(buf.clone()).unwrap();
        assert!(
            text.contains("\tground_force_r_vx\t") && text.contains("\tground_torque_belt3_z\n")
        );
        let back = parse(Path::new("mem.mot"), &text, &axes).unwrap();
        assert_eq!(back.len(), 3);
        for (a, b) in back.iter().zip(&s) {
            assert_eq!((&a.label, a.side, a.time), (&b.label, b.side, b.time));
            for i in 0..3 {
                for k in 0..3 {
                    assert!((a.grf_n[i][k] - b.grf_n[i][k]).abs() <= 0.005);
                    let (p, q) = (a.cop_m[i][k], b.cop_m[i][k]);
                    assert!(
                        (p.is_nan() && q.is_nan()) || (p - q).abs() <= 0.5e-6,
                        "{p} {q}"
                    );
                }
                assert!((a.free_moment_nm[i] - b.free_moment_nm[i]).abs() <= 0.5e-4);
            }
        }
        let mut again = Vec::new();
        write(&back, &axes, &mut again).unwrap();
        assert_eq!(again, buf);
    }

    #[test]
    fn tutorial_style_columns_and_sides() {
        let text = "x.mot\ndatacolumns 19\ndatarows 2\nrange 0 0.01\nendheader\n\
            time ground_force_vx ground_force_vy ground_force_vz ground_force_px ground_force_py ground_force_pz \
            l_ground_force_vx l_ground_force_vy l_ground_force_vz l_ground_force_px l_ground_force_py l_ground_force_pz \
            ground_torque_x ground_torque_y ground_torque_z l_ground_torque_x l_ground_torque_y l_ground_torque_z\n\
            0 1 2 3 4 5 6 0 0 0 7 8 9 0.1 0.2 0.3 0.4 0.5 0.6\n\
            0.01 1 2 3 4 5 6 0 0 0 7 8 9 0.1 0.2 0.3 0.4 0.5 0.6\n";
        let w = parse(Path::new("x.mot"), text, &AxisMap::IDENTITY).unwrap();
        assert_eq!(
            (w[0].label.as_str(), w[0].side),
            ("right", Some(Side::Right))
        );
        assert_eq!((w[1].label.as_str(), w[1].side), ("left", Some(Side::Left)));
        assert_eq!(
            w[0].time,
            TimeBase {
                rate_hz: 100.0,
                first_time_s: 0.0
            }
        );
        assert_eq!(
            (w[0].grf_n[0], w[0].cop_m[0], w[0].free_moment_nm[0]),
            ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], 0.2)
        );
        // Zero force: the point is undefined.
        assert!(w[1].cop_m[0][0].is_nan());
        assert_eq!(w[1].free_moment_nm[0], 0.5);
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        let id = AxisMap::IDENTITY;
        let p = Path::new("bad.mot");
        let mut buf = Vec::new();
        write(&streams(), &id, &mut buf).unwrap();
        let good = String::from_utf8(buf).unwrap();

        let e = parse(p, "time fx\n0 1\n", &id).unwrap_err();
        assert!(matches!(e, TextError::WrongFormat { .. }), "{e}");
        let ik = "Coordinates\nversion=1\nnRows=1\nnColumns=2\ninDegrees=yes\nendheader\ntime knee_angle_r\n0 5\n";
        let e = parse(p, ik, &id).unwrap_err();
        assert!(e.to_string().contains("kinematics"), "{e}");

        let cut = &good[..good.len() - 20];
        let e = parse(p, cut, &id).unwrap_err();
        assert!(matches!(e, TextError::Truncated { line: 12, .. }), "{e}");

        let e = parse(p, &good.replacen("\t700.25\t", "\t7OO.25\t", 1), &id).unwrap_err();
        assert!(matches!(e, TextError::NonNumeric { line: 10, .. }), "{e}");
        assert!(e.to_string().contains("ground_force_r_vy"), "{e}");

        let e = parse(
            p,
            &good.replace("\tground_force_l_pz", "\tsomething_else"),
            &id,
        )
        .unwrap_err();
        assert!(matches!(e, TextError::MissingColumn { line: 9, .. }), "{e}");

        let e = parse(p, &good.replace("nRows=3", "nRows=4"), &id).unwrap_err();
        assert!(matches!(e, TextError::Truncated { .. }), "{e}");
    }
}
