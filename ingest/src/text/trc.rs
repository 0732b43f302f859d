//! OpenSim / Motion Analysis TRC marker files: read into a [`MarkerSet`] (lab frame, metres),
//! write back (file frame, millimetres).
//!
//! Layout (tab separated): line 1 `PathFileType 4 (X/Y/Z) name`; line 2 the header keys and
//! line 3 their values (`DataRate`, `NumFrames`, `NumMarkers`, `Units`, …; some writers pad the
//! values with extra tabs, so both lines are split on any whitespace); line 4 `Frame#`, `Time`
//! and the marker labels, each followed by two empty fields; line 5 the `X1 Y1 Z1 …` names;
//! then optional blank lines and one row per frame. A gap is an empty field (or `NaN`); a marker
//! with any empty coordinate is a gap in all three, since a half-seen marker is not a position.
//!
//! `Units` may be mm, cm or m. `NumMarkers` may exceed the number of labels (Motion Analysis
//! exports count unnamed trailing trajectories): the unnamed ones cannot be referred to and are
//! ignored. Fewer data rows than `NumFrames` is a truncated file; the clock follows the rule of
//! [`crate::text`] with `DataRate` as the stated rate.
//!
//! The writer prints positions in mm with 3 decimals (1 µm, far below optical mocap noise, and it
//! keeps the bundled sample data small), time with the shortest exact representation, `DataRate`
//! exactly, and gaps as empty fields — byte-deterministic for equal input.

use super::{TextError, fmt_exact, fmt_fixed, parse_number, read_text, uniform_time_base};
use crate::frame::AxisMap;
use crate::trial::MarkerSet;
use std::io::Write;
use std::path::Path;

/// Decimals of the millimetre values the writer prints (1 µm).
pub const WRITE_DECIMALS_MM: usize = 3;

/// Reads a TRC file and maps its positions into the lab frame through `axes`, in metres.
pub fn read(path: &Path, axes: &AxisMap) -> Result<MarkerSet, TextError> {
    let text = read_text(path)?;
    parse(path, &text, axes)
}

fn parse(path: &Path, text: &str, axes: &AxisMap) -> Result<MarkerSet, TextError> {
    let lines: Vec<&str> = text
        .lines()
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .collect();
    let line_at = |i: usize| lines.get(i).copied();
    let first = line_at(0).unwrap_or("");
    if !first.trim_start().starts_with("PathFileType") {
        return Err(TextError::WrongFormat {
            path: path.to_path_buf(),
            expected: "a TRC file",
            found: format!(
                "line 1 does not start with \"PathFileType\": \"{}\"",
                clip(first)
            ),
        });
    }
    let (Some(keys_line), Some(values_line)) = (line_at(1), line_at(2)) else {
        return Err(TextError::Truncated {
            path: path.to_path_buf(),
            line: lines.len() + 1,
            expected: "the header key and value lines (lines 2 and 3)".into(),
        });
    };
    let keys: Vec<&str> = keys_line.split_whitespace().collect();
    let values: Vec<&str> = values_line.split_whitespace().collect();
    let header = |name: &str| -> Result<&str, TextError> {
        let k = keys
            .iter()
            .position(|k| k.eq_ignore_ascii_case(name))
            .ok_or_else(|| TextError::MissingColumn {
                path: path.to_path_buf(),
                line: 2,
                column: name.to_string(),
                detail: format!("the header keys are {keys:?}"),
            })?;
        values.get(k).copied().ok_or_else(|| TextError::Truncated {
            path: path.to_path_buf(),
            line: 3,
            expected: format!("a value for header key {name} (value {} of line 3)", k + 1),
        })
    };
    let header_number = |name: &str| -> Result<f64, TextError> {
        let v = header(name)?;
        v.parse::<f64>().map_err(|_| TextError::NonNumeric {
            path: path.to_path_buf(),
            line: 3,
            column: name.to_string(),
            value: v.to_string(),
        })
    };
    let rate = header_number("DataRate")?;
    let num_frames = header_number("NumFrames")?;
    let num_markers = header_number("NumMarkers")?;
    let units = header("Units")?;
    let scale = match units.to_ascii_lowercase().as_str() {
        "mm" | "millimeters" | "millimetres" => 1e-3,
        "cm" | "centimeters" | "centimetres" => 1e-2,
        "m" | "meters" | "metres" => 1.0,
        _ => {
            return Err(TextError::UnknownUnit {
                path: path.to_path_buf(),
                line: 3,
                column: "Units".into(),
                unit: units.to_string(),
                known: "mm, cm, m",
            });
        }
    };
    let Some(label_line) = line_at(3) else {
        return Err(TextError::Truncated {
            path: path.to_path_buf(),
            line: 4,
            expected: "the Frame#/Time/marker label line".into(),
        });
    };
    let label_fields: Vec<&str> = label_line.split('\t').collect();
    if label_fields.len() < 2
        || !label_fields[0].trim().eq_ignore_ascii_case("Frame#")
        || !label_fields[1].trim().eq_ignore_ascii_case("Time")
    {
        return Err(TextError::syntax(
            path,
            4,
            format!(
                "expected \"Frame#<tab>Time<tab>labels…\", found \"{}\"",
                clip(label_line)
            ),
        ));
    }
    // Labels are the non-empty fields after Time; writers differ in how many tabs follow each.
    let labels: Vec<String> = label_fields[2..]
        .iter()
        .map(|s| s.trim())
        .filter(|s| !s.is_empty())
        .map(str::to_string)
        .collect();
    if (labels.len() as f64) > num_markers {
        return Err(TextError::syntax(
            path,
            4,
            format!(
                "{} marker labels but the header says NumMarkers {num_markers}",
                labels.len()
            ),
        ));
    }
    if line_at(4).is_none() {
        return Err(TextError::Truncated {
            path: path.to_path_buf(),
            line: 5,
            expected: "the X1/Y1/Z1 coordinate-name line".into(),
        });
    }

    let n_markers = labels.len();
    let mut positions: Vec<Vec<[f64; 3]>> = vec![Vec::new(); n_markers];
    let mut times = Vec::new();
    let mut time_lines = Vec::new();
    for (idx, line) in lines.iter().enumerate().skip(5) {
        let line_no = idx + 1;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split('\t').collect();
        if fields.len() < 2 {
            return Err(TextError::syntax(
                path,
                line_no,
                format!(
                    "expected Frame#, Time and coordinates separated by tabs, found \"{}\"",
                    clip(line)
                ),
            ));
        }
        let t = parse_number(fields[1])
            .filter(|t| t.is_finite())
            .ok_or_else(|| TextError::NonNumeric {
                path: path.to_path_buf(),
                line: line_no,
                column: "Time".into(),
                value: fields[1].to_string(),
            })?;
        times.push(t);
        time_lines.push(line_no);
        for (m, label) in labels.iter().enumerate() {
            let mut v = [0.0; 3];
            let mut gap = false;
            for (k, axis) in ["X", "Y", "Z"].iter().enumerate() {
                // Trailing empty fields are often trimmed by editors: a missing field is a gap.
                let field = fields.get(2 + 3 * m + k).copied().unwrap_or("");
                let x = parse_number(field).ok_or_else(|| TextError::NonNumeric {
                    path: path.to_path_buf(),
                    line: line_no,
                    column: format!("{label} {axis}{}", m + 1),
                    value: field.to_string(),
                })?;
                gap |= x.is_nan();
                v[k] = x * scale;
            }
            positions[m].push(if gap { [f64::NAN; 3] } else { axes.to_lab(v) });
        }
    }
    if (times.len() as f64) < num_frames {
        return Err(TextError::Truncated {
            path: path.to_path_buf(),
            line: lines.len() + 1,
            expected: format!("{num_frames} frames (NumFrames), found {}", times.len()),
        });
    }
    if (times.len() as f64) > num_frames {
        return Err(TextError::syntax(
            path,
            time_lines[num_frames as usize],
            format!("more data rows than the header's NumFrames {num_frames}"),
        ));
    }
    let time = uniform_time_base(path, &times, &time_lines, Some((rate, 3)), lines.len() + 1)?;
    Ok(MarkerSet {
        time,
        labels,
        positions_m: positions,
    })
}

/// The start of an offending line for a message, without trailing tabs.
fn clip(s: &str) -> String {
    s.chars()
        .take(60)
        .collect::<String>()
        .trim_end()
        .to_string()
}

/// Writes `markers` as a TRC file in the file frame given by `axes`, millimetres.
pub fn write<W: Write>(markers: &MarkerSet, axes: &AxisMap, out: &mut W) -> std::io::Result<()> {
    let frames = markers.frames();
    if markers.labels.len() != markers.positions_m.len()
        || markers.positions_m.iter().any(|p| p.len() != frames)
    {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "marker set is ragged: every label needs one position per frame",
        ));
    }
    if let Some(bad) = markers
        .labels
        .iter()
        .find(|l| l.trim().is_empty() || l.contains(['\t', '\n', '\r']))
    {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("marker label {bad:?} is empty or holds a tab or line break"),
        ));
    }
    let rate = fmt_exact(markers.time.rate_hz);
    let n = markers.labels.len();
    let mut w = std::io::BufWriter::new(out);
    writeln!(w, "PathFileType\t4\t(X/Y/Z)\t")?;
    writeln!(
        w,
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames"
    )?;
    writeln!(w, "{rate}\t{rate}\t{frames}\t{n}\tmm\t{rate}\t1\t{frames}")?;
    write!(w, "Frame#\tTime")?;
    for label in &markers.labels {
        write!(w, "\t{label}\t\t")?;
    }
    writeln!(w)?;
    write!(w, "\t")?;
    for m in 1..=n {
        write!(w, "\tX{m}\tY{m}\tZ{m}")?;
    }
    writeln!(w)?;
    writeln!(w)?;
    for i in 0..frames {
        write!(w, "{}\t{}", i + 1, fmt_exact(markers.time.time_s(i)))?;
        for track in &markers.positions_m {
            let p = track[i];
            if p.iter().any(|x| !x.is_finite()) {
                write!(w, "\t\t\t")?;
            } else {
                let f = axes.to_file(p);
                for x in f {
                    write!(w, "\t{}", fmt_fixed(x * 1000.0, WRITE_DECIMALS_MM))?;
                }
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

    fn sample() -> MarkerSet {
        MarkerSet {
            time: TimeBase {
                rate_hz: 100.0,
                first_time_s: 1.52,
            },
            labels: vec!["R.Heel".into(), "L Toe".into()],
            positions_m: vec![
                vec![[0.1, 0.05, 0.2], [f64::NAN; 3], [0.1234567, -0.0001, 1.5]],
                vec![
                    [-0.3, 0.02, -0.1],
                    [-0.31, 0.021, -0.1],
                    [-0.32, 0.022, -0.1],
                ],
            ],
        }
    }

    #[test]
    fn round_trip_through_a_z_up_file_frame() {
        let axes = AxisMap {
            x: "+X".parse().unwrap(),
            y: "+Z".parse().unwrap(),
            z: "-Y".parse().unwrap(),
        };
        let m = sample();
        let mut buf = Vec::new();
        write(&m, &axes, &mut buf).unwrap();
        let text = String::from_utf8(buf.clone()).unwrap();
        let back = parse(Path::new("mem.trc"), &text, &axes).unwrap();
        assert_eq!(back.time, m.time);
        assert_eq!(back.labels, m.labels);
        for (a, b) in back
            .positions_m
            .iter()
            .flatten()
            .zip(m.positions_m.iter().flatten())
        {
            for k in 0..3 {
                assert!(
                    (a[k].is_nan() && b[k].is_nan()) || (a[k] - b[k]).abs() <= 0.5e-6,
                    "{a:?} vs {b:?}"
                );
            }
        }
        // Writing what was read gives the same bytes.
        let mut again = Vec::new();
        write(&back, &axes, &mut again).unwrap();
        assert_eq!(again, buf);
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        let id = AxisMap::IDENTITY;
        let p = Path::new("bad.trc");
        let mut buf = Vec::new();
        write(&sample(), &id, &mut buf).unwrap();
        let good = String::from_utf8(buf).unwrap();

        let e = parse(p, "time,fx\n0,1\n", &id).unwrap_err();
        assert!(matches!(e, TextError::WrongFormat { .. }), "{e}");

        let cut: String = good.lines().take(8).map(|l| format!("{l}\n")).collect();
        let e = parse(p, &cut, &id).unwrap_err();
        assert!(matches!(e, TextError::Truncated { .. }), "{e}");
        assert!(e.to_string().contains("3 frames"), "{e}");

        let bad = good.replacen("\t100.000\t50.000\t200.000", "\t100.000\tabc\t200.000", 1);
        let e = parse(p, &bad, &id).unwrap_err();
        assert!(matches!(e, TextError::NonNumeric { line: 7, .. }), "{e}");
        assert!(e.to_string().contains("R.Heel Y1"), "{e}");

        let e = parse(p, &good.replace("\tmm\t", "\tin\t"), &id).unwrap_err();
        assert!(matches!(e, TextError::UnknownUnit { .. }), "{e}");

        let e = parse(p, &good.replace("DataRate", "Rate"), &id).unwrap_err();
        assert!(matches!(e, TextError::MissingColumn { line: 2, .. }), "{e}");
    }
}
