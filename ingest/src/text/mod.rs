//! Text formats: OpenSim TRC markers ([`trc`]), OpenSim MOT/STO ground reactions ([`mot`]),
//! vendor force-plate CSV ([`forcecsv`]), read into the typed trial model and written back, and
//! Motion Analysis analog ASCII ([`anc`]) with its force-plate calibration ([`cal`]), read only.
//!
//! This module owns what the three share: the error type [`TextError`] (every error names the
//! file and, where there is one, the 1-based line), reading a file as text (gzip by a `.gz`
//! suffix), number parsing with gaps as NaN, number formatting for the writers, and the one rule
//! that turns a time column into a uniform [`TimeBase`]:
//!
//! * The rate is the one the header states (TRC `DataRate`, MOT/STO `DataRate=`), else it is
//!   estimated as `(n − 1) / (t_last − t_first)` and snapped to the nearest whole hertz when that
//!   is within 1e-4 of the estimate. Files print their time stamps rounded (OpenSim's
//!   `subject01_walk1_grf.mot` is 600 Hz printed to 0.1 ms, so its steps read 0.0016/0.0017 s and
//!   the raw estimate is 599.988 Hz); snapping recovers the clock the lab actually ran.
//! * Every stamp must then lie within 10 % of a sample period of `t_first + i / rate`. Rounding
//!   to the printed digits stays far inside that (3 % for the MOT above, 2 % for a 60 Hz TRC
//!   printed to 1 ms); jittered or gapped clocks do not, and are rejected with
//!   [`TextError::NonUniformTime`] naming the line. gaitlab does not resample: ingest must not
//!   filter or guess, so a non-uniform export has to be fixed at its source.

pub mod anc;
pub mod cal;
pub mod forcecsv;
pub mod mot;
pub mod trc;

use crate::trial::TimeBase;
use std::io::Read;
use std::path::{Path, PathBuf};

/// A text file that cannot be read into the trial model. Every variant names the file; those
/// tied to a place name the 1-based line.
#[derive(Debug, thiserror::Error)]
pub enum TextError {
    #[error("{}: cannot read the file: {source}", .path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: the gzip stream is {detail}", .path.display())]
    Gzip { path: PathBuf, detail: String },
    #[error("{}: not {expected}: {found}", .path.display())]
    WrongFormat {
        path: PathBuf,
        expected: &'static str,
        found: String,
    },
    #[error("{}: line {line}: {message}", .path.display())]
    Syntax {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{}: line {line}: column \"{column}\": expected a number, found \"{value}\"", .path.display())]
    NonNumeric {
        path: PathBuf,
        line: usize,
        column: String,
        value: String,
    },
    #[error("{}: line {line}: missing column \"{column}\": {detail}", .path.display())]
    MissingColumn {
        path: PathBuf,
        line: usize,
        column: String,
        detail: String,
    },
    #[error("{}: truncated at line {line}: expected {expected}", .path.display())]
    Truncated {
        path: PathBuf,
        line: usize,
        expected: String,
    },
    #[error(
        "{}: line {line}: time {time_s} s is not on a uniform {rate_hz} Hz clock (expected {expected_s} s \
         within 10 % of a sample period); gaitlab does not resample, export at a constant rate",
        .path.display()
    )]
    NonUniformTime {
        path: PathBuf,
        line: usize,
        time_s: f64,
        expected_s: f64,
        rate_hz: f64,
    },
    #[error("{}: line {line}: column \"{column}\": unknown unit \"{unit}\" (known: {known})", .path.display())]
    UnknownUnit {
        path: PathBuf,
        line: usize,
        column: String,
        unit: String,
        known: &'static str,
    },
}

impl TextError {
    pub(crate) fn syntax(path: &Path, line: usize, message: impl Into<String>) -> TextError {
        TextError::Syntax {
            path: path.to_path_buf(),
            line,
            message: message.into(),
        }
    }
}

/// Reads a whole file as UTF-8 text, gunzipping it first when its name ends in `.gz`, and drops
/// a leading byte-order mark (spreadsheet exports often carry one, and it would otherwise stick
/// to the first column name).
pub(crate) fn read_text(path: &Path) -> Result<String, TextError> {
    let io = |source| TextError::Io {
        path: path.to_path_buf(),
        source,
    };
    let raw = std::fs::read(path).map_err(io)?;
    let is_gz = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gz"));
    let bytes = if is_gz {
        let mut out = Vec::new();
        flate2::read::GzDecoder::new(raw.as_slice())
            .read_to_end(&mut out)
            .map_err(|e| {
                // A cut-off gzip stream surfaces as UnexpectedEof; say so rather than "I/O error".
                let detail = if e.kind() == std::io::ErrorKind::UnexpectedEof {
                    "cut short: the compressed data ends early (a truncated file)".to_string()
                } else {
                    format!("damaged: {e}")
                };
                TextError::Gzip {
                    path: path.to_path_buf(),
                    detail,
                }
            })?;
        out
    } else {
        raw
    };
    let mut text = String::from_utf8(bytes).map_err(|e| TextError::WrongFormat {
        path: path.to_path_buf(),
        expected: "a text file",
        found: format!(
            "invalid UTF-8 at byte {} (a binary file?)",
            e.utf8_error().valid_up_to()
        ),
    })?;
    if text.starts_with('\u{feff}') {
        text.drain(..3);
    }
    Ok(text)
}

/// Parses one numeric field; an empty field or any spelling of NaN is a gap (NaN).
/// `None` means the field is not a number at all.
pub(crate) fn parse_number(field: &str) -> Option<f64> {
    let t = field.trim();
    if t.is_empty() {
        return Some(f64::NAN);
    }
    // Rust's parser is correctly rounded and accepts "NaN"/"nan"/"inf"; MATLAB-style "-nan"
    // and "1.#QNAN" do not occur in the formats read here.
    t.parse::<f64>().ok()
}

/// `{}` is Rust's shortest representation that parses back to the same bits; NaN is written
/// `NaN`, which every reader here (and OpenSim's) reads back as a gap.
pub(crate) fn fmt_exact(x: f64) -> String {
    if x.is_nan() {
        "NaN".to_string()
    } else {
        format!("{x}")
    }
}

/// Fixed decimals for bulky columns; `-0.00` is written `0.00` so equal data give equal bytes
/// whatever the sign of a rounded-away residue.
pub(crate) fn fmt_fixed(x: f64, decimals: usize) -> String {
    if x.is_nan() {
        return "NaN".to_string();
    }
    let s = format!("{x:.decimals$}");
    if s.starts_with('-') && s[1..].bytes().all(|b| b == b'0' || b == b'.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// The uniform clock of a time column (see the module comment for the rule).
/// `lines[i]` is the 1-based line of `times[i]`, `stated_rate_hz` the header's rate with its
/// line, and `end_line` the line after the last, for the error messages.
pub(crate) fn uniform_time_base(
    path: &Path,
    times: &[f64],
    lines: &[usize],
    stated_rate_hz: Option<(f64, usize)>,
    end_line: usize,
) -> Result<TimeBase, TextError> {
    let Some(&t0) = times.first() else {
        return Err(TextError::Truncated {
            path: path.to_path_buf(),
            line: end_line,
            expected: "at least one data row".into(),
        });
    };
    if !t0.is_finite() {
        return Err(TextError::syntax(
            path,
            lines[0],
            format!("the first time stamp must be a number, found {t0}"),
        ));
    }
    let rate = match stated_rate_hz {
        Some((r, _)) if r.is_finite() && r > 0.0 => r,
        Some((r, line)) => {
            return Err(TextError::syntax(
                path,
                line,
                format!("the header's data rate must be positive, found {r}"),
            ));
        }
        None => {
            let n = times.len();
            if n < 2 {
                return Err(TextError::Truncated {
                    path: path.to_path_buf(),
                    line: lines[0] + 1,
                    expected: "a second data row (one time stamp does not give a rate, and the header states none)"
                        .into(),
                });
            }
            let span = times[n - 1] - t0;
            if span.is_nan() || span <= 0.0 {
                return Err(TextError::syntax(
                    path,
                    lines[n - 1],
                    format!(
                        "time must increase, but the last stamp {} s is not after the first {t0} s",
                        times[n - 1]
                    ),
                ));
            }
            let est = (n - 1) as f64 / span;
            let whole = est.round();
            if whole > 0.0 && (whole - est).abs() <= 1e-4 * est {
                whole
            } else {
                est
            }
        }
    };
    let tol = 0.1 / rate;
    for (i, (&t, &line)) in times.iter().zip(lines).enumerate() {
        let expected = t0 + i as f64 / rate;
        let deviation = (t - expected).abs();
        if deviation.is_nan() || deviation > tol {
            return Err(TextError::NonUniformTime {
                path: path.to_path_buf(),
                line,
                time_s: t,
                expected_s: expected,
                rate_hz: rate,
            });
        }
    }
    Ok(TimeBase {
        rate_hz: rate,
        first_time_s: t0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounded_600_hz_stamps_snap_to_600() {
        // 600 Hz printed to 0.1 ms, as OpenSim's subject01_walk1_grf.mot is.
        let times: Vec<f64> = (0..9009)
            .map(|i| ((i as f64 / 600.0) * 1e4).round() / 1e4)
            .collect();
        let lines: Vec<usize> = (0..times.len()).map(|i| i + 7).collect();
        let tb = uniform_time_base(Path::new("x.mot"), &times, &lines, None, 9016).unwrap();
        assert_eq!(
            tb,
            TimeBase {
                rate_hz: 600.0,
                first_time_s: 0.0
            }
        );
    }

    #[test]
    fn jitter_and_gaps_are_rejected_with_the_line() {
        let mut times: Vec<f64> = (0..100).map(|i| i as f64 * 0.01).collect();
        for t in times.iter_mut().skip(50) {
            *t += 0.01; // one dropped sample
        }
        let lines: Vec<usize> = (1..=100).collect();
        let err = uniform_time_base(Path::new("x.csv"), &times, &lines, Some((100.0, 1)), 101)
            .unwrap_err();
        assert!(
            matches!(err, TextError::NonUniformTime { line: 51, .. }),
            "{err}"
        );
    }

    #[test]
    fn fixed_format_has_no_negative_zero() {
        assert_eq!(fmt_fixed(-0.001, 2), "0.00");
        assert_eq!(fmt_fixed(-0.005001, 2), "-0.01");
        assert_eq!(fmt_fixed(f64::NAN, 2), "NaN");
        assert_eq!(fmt_exact(0.1 + 0.2), "0.30000000000000004");
    }
}
