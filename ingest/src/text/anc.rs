//! Motion Analysis analog ASCII files (`.anc`, EVaRT/Cortex), alone or with the plates'
//! calibration file ([`super::cal`]), into the trial model.
//!
//! Layout (tab separated; read as BTK's `btkANCFileIO.cpp` reads it):
//!
//! ```text
//! File_Type:  Analog R/C ASCII  Generation#:  2
//! Board_Type: National PCI-6071E  Polarity: Bipolar
//! Trial_Name: gait  Trial#: 2  Duration(Sec.): 5.345000  #Channels: 28
//! BitDepth: 12  PreciseRate: 1000.000000
//! (four blank lines)
//! Name   f1x   f1y   …
//! Rate   1000  1000  …
//! Range  10000 10000 …      (mV)
//! 0.000000  30  8  0  …     (time, then one value per channel)
//! ```
//!
//! There are `⌊Duration × PreciseRate⌋ + 1` data rows (BTK's count); fewer is a truncated file,
//! more, a wrong row count, and a row with other than one field per channel plus the time is an
//! error naming its line. Every channel's rate must equal PreciseRate (gaitlab does not
//! resample); the time column must lie on that clock (the rule of [`crate::text`]) and its first
//! stamp is the trial's first time. Only Bipolar boards are read, as BTK reads only those.
//!
//! **Counts to volts**, as BTK does (`ANxFileIOStoreHeader`): Generation 2 files hold integer
//! A/D counts and `V = count · 2 · Range_mV / 1000 / 2^BitDepth`; Generation 1 files hold values
//! scaled by `2^BitDepth / Range`. (BTK divides by 2^BitDepth where Motion Analysis's own C3D
//! export uses 2^BitDepth − 1: BTK's `Gait.c3d` stores the same counts with ANALOG:SCALE
//! −0.12210012 = −25 · 20 / 4095 where the ANC reading gives −25 · 20 / 4096, so every analog
//! value and force read from the ANC is 4095/4096 of the C3D's — 2.4e-4 relative.)
//!
//! **Plate channels** are found by name, case-insensitively, for the CAL's plate number `n`:
//! `F{n}X F{n}Y F{n}Z M{n}X M{n}Y M{n}Z`, or `FX{n} … MZ{n}`, or `FP{n}FX … FP{n}MZ`, or (plate
//! 1 only) `FX … MZ` — the spellings BTK recognises. Their volts become the calibration
//! matrix's input unit, µV per volt of excitation, with BTK's stated assumption of an amplifier
//! gain of 4000 and a 10 V excitation (the ANC does not record either): `u = V · 10⁶ / (4000 ·
//! 10) = 25 · V`. BTK also negates them so that the matrix gives the plate's reaction on the
//! subject (C3D's sign); gaitlab's channels are the action on the plate, the negation of that,
//! so `channels = matrix · u`. The plate is TYPE 4 ([`PlateType::Calibrated6`]) with the CAL's
//! corners and origin. Channels that are not a plate's stay analog channels in volts.
//!
//! **Which CAL.** A session names it among the trial's files (`files = ["Gait.trc",
//! "Gait.anc", "Forcepla.cal"]`); without one the trial uses `forcepla.cal` (any letter case)
//! in the ANC's folder, the name Motion Analysis software gives it ([`default_cal_path`]).

use super::cal::{self, CalPlate};
use super::{TextError, read_text, uniform_time_base};
use crate::frame::AxisMap;
use crate::trial::{AnalogChannel, ForcePlate, PlateChannels, PlateType, TimeBase, Trial};
use std::path::{Path, PathBuf};

/// BTK's assumed force-plate amplifier gain for ANC plate channels.
pub const BTK_PLATE_GAIN: f64 = 4000.0;
/// BTK's assumed force-plate excitation voltage for ANC plate channels, V.
pub const BTK_PLATE_EXCITATION_V: f64 = 10.0;

/// One analog channel of an ANC file.
#[derive(Clone, Debug, PartialEq)]
pub struct AncChannel {
    pub label: String,
    pub rate_hz: f64,
    /// The channel's ± range, mV.
    pub range_mv: f64,
    /// Volts per stored unit (a count, for Generation 2).
    pub volts_per_unit: f64,
    /// The channel's samples in volts.
    pub volts: Vec<f64>,
}

/// An ANC file read into volts.
#[derive(Clone, Debug, PartialEq)]
pub struct AncFile {
    pub generation: u8,
    pub board_type: String,
    pub bit_depth: u32,
    pub time: TimeBase,
    /// 1-based line of the `Name` row, for error messages about channels.
    pub name_line: usize,
    pub channels: Vec<AncChannel>,
}

impl AncFile {
    pub fn samples(&self) -> usize {
        self.channels.first().map_or(0, |c| c.volts.len())
    }

    /// The six channels (Fx Fy Fz Mx My Mz, 0-based) of plate `number`, by BTK's spellings.
    pub fn plate_channels(&self, number: u32) -> Option<[usize; 6]> {
        const C: [(char, char); 6] = [
            ('F', 'X'),
            ('F', 'Y'),
            ('F', 'Z'),
            ('M', 'X'),
            ('M', 'Y'),
            ('M', 'Z'),
        ];
        let n = number;
        let spellings: [fn(u32, char, char) -> String; 3] = [
            |n, a, b| format!("{a}{n}{b}"),
            |n, a, b| format!("{a}{b}{n}"),
            |n, a, b| format!("FP{n}{a}{b}"),
        ];
        let find = |name: &str| {
            self.channels
                .iter()
                .position(|c| c.label.trim().eq_ignore_ascii_case(name))
        };
        for spell in spellings {
            let found: Vec<Option<usize>> = C.iter().map(|&(a, b)| find(&spell(n, a, b))).collect();
            if found.iter().all(Option::is_some) {
                return Some(std::array::from_fn(|k| found[k].unwrap_or(0)));
            }
        }
        if n == 1 {
            let found: Vec<Option<usize>> =
                C.iter().map(|&(a, b)| find(&format!("{a}{b}"))).collect();
            if found.iter().all(Option::is_some) {
                return Some(std::array::from_fn(|k| found[k].unwrap_or(0)));
            }
        }
        None
    }
}

/// Reads an ANC file into volts.
pub fn read(path: &Path) -> Result<AncFile, TextError> {
    let text = read_text(path)?;
    parse(path, &text)
}

/// `forcepla.cal` (any letter case) in the ANC's folder, when there is one.
pub fn default_cal_path(anc: &Path) -> Option<PathBuf> {
    let dir = match anc.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut found: Vec<PathBuf> = std::fs::read_dir(&dir)
        .ok()?
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.file_name()
                .to_str()
                .is_some_and(|n| n.eq_ignore_ascii_case("forcepla.cal"))
        })
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .collect();
    found.sort();
    found.into_iter().next()
}

/// Reads an ANC file and, with `cal`, its plates: plates as TYPE 4 (lab frame through `axes`)
/// and every other channel as an analog channel in volts. Without a CAL every channel is an
/// analog channel.
pub fn read_trial(anc: &Path, cal: Option<&Path>, axes: &AxisMap) -> Result<Trial, TextError> {
    let file = read(anc)?;
    let plates = match cal {
        Some(c) => cal::read(c)?,
        None => Vec::new(),
    };
    to_trial(anc, &file, &plates, axes)
}

/// Joins an ANC file and CAL plates into a trial (`anc` names the file in errors).
pub fn to_trial(
    anc: &Path,
    file: &AncFile,
    cal_plates: &[CalPlate],
    axes: &AxisMap,
) -> Result<Trial, TextError> {
    let scale = 1e6 / (BTK_PLATE_GAIN * BTK_PLATE_EXCITATION_V);
    let mut used = vec![false; file.channels.len()];
    let mut plates = Vec::with_capacity(cal_plates.len());
    for p in cal_plates {
        let ch = file.plate_channels(p.number).ok_or_else(|| TextError::MissingColumn {
            path: anc.to_path_buf(),
            line: file.name_line,
            column: format!("F{0}X F{0}Y F{0}Z M{0}X M{0}Y M{0}Z", p.number),
            detail: format!(
                "the calibration file has plate {} (line {}), so the ANC needs its six channels \
                 (also spelt FX{0}…MZ{0} or FP{0}FX…FP{0}MZ)",
                p.number, p.line
            ),
        })?;
        for &c in &ch {
            used[c] = true;
        }
        let cols: [&[f64]; 6] = ch.map(|c| file.channels[c].volts.as_slice());
        let n = file.samples();
        let m = &p.matrix;
        let mut out: [Vec<f64>; 6] = std::array::from_fn(|_| Vec::with_capacity(n));
        // `s` indexes six parallel channel columns at once.
        #[allow(clippy::needless_range_loop)]
        for s in 0..n {
            let u: [f64; 6] = std::array::from_fn(|k| cols[k][s] * scale);
            for (row, o) in out.iter_mut().enumerate() {
                o.push((0..6).map(|k| m[row][k] * u[k]).sum());
            }
        }
        let [fx_n, fy_n, fz_n, mx_nm, my_nm, mz_nm] = out;
        plates.push(ForcePlate {
            label: format!("FP{}", p.number),
            time: file.time,
            plate_type: PlateType::Calibrated6,
            corners_m: p.corners_m(axes),
            origin_m: p.origin_m(),
            cop_polynomial: None,
            channels: PlateChannels {
                fx_n,
                fy_n,
                fz_n,
                mx_nm,
                my_nm,
                mz_nm,
            },
        });
    }
    let analogs = file
        .channels
        .iter()
        .zip(&used)
        .filter(|(_, u)| !**u)
        .map(|(c, _)| AnalogChannel {
            label: c.label.clone(),
            unit: "V".into(),
            time: file.time,
            values: c.volts.clone(),
        })
        .collect();
    Ok(Trial {
        plates,
        analogs,
        ..Trial::default()
    })
}

/// Tab-separated `key:` / value pairs of a header line.
fn pairs(line: &str) -> Vec<(&str, &str)> {
    let t: Vec<&str> = line
        .split('\t')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .collect();
    t.windows(2)
        .filter(|w| w[0].ends_with(':'))
        .map(|w| (w[0], w[1]))
        .collect()
}

/// Parses ANC text; `path` is used in error messages only.
pub fn parse(path: &Path, text: &str) -> Result<AncFile, TextError> {
    let lines: Vec<&str> = text
        .lines()
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .collect();
    let wrong = |found: String| TextError::WrongFormat {
        path: path.to_path_buf(),
        expected: "a Motion Analysis ANC file",
        found,
    };
    let first = lines.first().copied().unwrap_or("");
    let head = pairs(first);
    if head.first() != Some(&("File_Type:", "Analog R/C ASCII")) {
        let shown: String = first.chars().take(60).collect();
        return Err(wrong(format!(
            "line 1 is not \"File_Type:<tab>Analog R/C ASCII<tab>Generation#:<tab>…\": \"{shown}\""
        )));
    }
    // The header: key/value pairs up to the Name row, each remembered with its line.
    let Some(name_idx) = lines
        .iter()
        .position(|l| l.split('\t').next().map(str::trim) == Some("Name"))
    else {
        return Err(TextError::Truncated {
            path: path.to_path_buf(),
            line: lines.len() + 1,
            expected: "the channel \"Name\" row after the header".into(),
        });
    };
    let mut keys: Vec<(&str, &str, usize)> = Vec::new();
    for (i, l) in lines[..name_idx].iter().enumerate() {
        keys.extend(pairs(l).into_iter().map(|(k, v)| (k, v, i + 1)));
    }
    let get = |key: &str| -> Result<(&str, usize), TextError> {
        keys.iter()
            .find(|(k, _, _)| *k == key)
            .map(|&(_, v, l)| (v, l))
            .ok_or_else(|| TextError::MissingColumn {
                path: path.to_path_buf(),
                line: name_idx + 1,
                column: key.to_string(),
                detail: "the ANC header (lines 1 to 4) must give it".into(),
            })
    };
    let num = |key: &str| -> Result<(f64, usize), TextError> {
        let (v, l) = get(key)?;
        match v.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok((x, l)),
            _ => Err(TextError::NonNumeric {
                path: path.to_path_buf(),
                line: l,
                column: key.trim_end_matches(':').to_string(),
                value: v.to_string(),
            }),
        }
    };
    let (gen_v, gen_line) = num("Generation#:")?;
    let generation = if gen_v == 1.0 {
        1u8
    } else if gen_v == 2.0 {
        2u8
    } else {
        return Err(TextError::syntax(
            path,
            gen_line,
            format!("expected ANC generation 1 or 2, found {gen_v}"),
        ));
    };
    let board_type = get("Board_Type:")
        .map(|(v, _)| v.to_string())
        .unwrap_or_default();
    let (polarity, pol_line) = get("Polarity:")?;
    if polarity != "Bipolar" {
        return Err(TextError::syntax(
            path,
            pol_line,
            format!(
                "expected Polarity Bipolar (the only one BTK or gaitlab reads), found \"{polarity}\""
            ),
        ));
    }
    let (duration_s, dur_line) = num("Duration(Sec.):")?;
    let (n_ch, ch_line) = num("#Channels:")?;
    let (bits, bits_line) = num("BitDepth:")?;
    let (rate_hz, rate_line) = num("PreciseRate:")?;
    if rate_hz <= 0.0 {
        return Err(TextError::syntax(
            path,
            rate_line,
            format!("PreciseRate must be positive, found {rate_hz}"),
        ));
    }
    if duration_s < 0.0 {
        return Err(TextError::syntax(
            path,
            dur_line,
            format!("Duration must not be negative, found {duration_s}"),
        ));
    }
    if !(bits.fract() == 0.0 && (1.0..=32.0).contains(&bits)) {
        return Err(TextError::syntax(
            path,
            bits_line,
            format!("BitDepth must be a whole number of bits from 1 to 32, found {bits}"),
        ));
    }
    if !(n_ch.fract() == 0.0 && n_ch >= 1.0) {
        return Err(TextError::syntax(
            path,
            ch_line,
            format!("#Channels must be a positive whole number, found {n_ch}"),
        ));
    }
    let n_ch = n_ch as usize;
    let bit_depth = bits as u32;

    // Name, Rate and Range rows.
    let row_fields = |idx: usize, key: &str| -> Result<Vec<&str>, TextError> {
        let Some(l) = lines.get(idx) else {
            return Err(TextError::Truncated {
                path: path.to_path_buf(),
                line: idx + 1,
                expected: format!("the \"{key}\" row"),
            });
        };
        let mut f: Vec<&str> = l.split('\t').map(str::trim).collect();
        if f.first().copied() != Some(key) {
            return Err(TextError::syntax(
                path,
                idx + 1,
                format!("expected the \"{key}\" row, found \"{}\"", f[0]),
            ));
        }
        f.remove(0);
        while f.last().is_some_and(|s| s.is_empty()) {
            f.pop();
        }
        if f.len() != n_ch {
            return Err(TextError::syntax(
                path,
                idx + 1,
                format!(
                    "the \"{key}\" row has {} entries but the header says #Channels {n_ch} (line {ch_line})",
                    f.len()
                ),
            ));
        }
        Ok(f)
    };
    let labels = row_fields(name_idx, "Name")?;
    let numbers = |idx: usize, key: &str| -> Result<Vec<f64>, TextError> {
        let f = row_fields(idx, key)?;
        f.iter()
            .zip(&labels)
            .map(|(v, label)| match v.parse::<f64>() {
                Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
                _ => Err(TextError::NonNumeric {
                    path: path.to_path_buf(),
                    line: idx + 1,
                    column: format!("{key} of {label}"),
                    value: v.to_string(),
                }),
            })
            .collect()
    };
    let rates = numbers(name_idx + 1, "Rate")?;
    let ranges = numbers(name_idx + 2, "Range")?;
    for (r, label) in rates.iter().zip(&labels) {
        if (r - rate_hz).abs() > 0.1 {
            return Err(TextError::syntax(
                path,
                name_idx + 2,
                format!(
                    "channel \"{label}\" runs at {r} Hz but PreciseRate is {rate_hz} Hz (line {rate_line}); gaitlab reads ANC files whose channels share one rate"
                ),
            ));
        }
    }
    let two_bits = 2f64.powi(bit_depth as i32);
    let volts_per_unit: Vec<f64> = ranges
        .iter()
        .map(|&r| {
            if generation == 1 {
                two_bits / r
            } else {
                2.0 * r / 1000.0 / two_bits
            }
        })
        .collect();

    // Data rows: ⌊Duration × rate⌋ + 1 of them (a product within 1e-6 of a whole number counts
    // as that number, so 5.345 × 1000 is 5345 however it rounds).
    let product = duration_s * rate_hz;
    let whole = product.round();
    let expected_rows = if (product - whole).abs() < 1e-6 {
        whole
    } else {
        product.floor()
    } + 1.0;
    let data_start = name_idx + 3;
    let mut volts: Vec<Vec<f64>> = (0..n_ch).map(|_| Vec::new()).collect();
    let mut times = Vec::new();
    let mut time_lines = Vec::new();
    for (i, l) in lines.iter().enumerate().skip(data_start) {
        if l.trim().is_empty() {
            continue;
        }
        let line = i + 1;
        let fields: Vec<&str> = l.split_whitespace().collect();
        if fields.len() != n_ch + 1 {
            return Err(TextError::syntax(
                path,
                line,
                format!(
                    "expected {} fields (the time and {n_ch} channels), found {}",
                    n_ch + 1,
                    fields.len()
                ),
            ));
        }
        if times.len() as f64 >= expected_rows {
            return Err(TextError::syntax(
                path,
                line,
                format!(
                    "more data rows than the header's Duration {duration_s} s × PreciseRate {rate_hz} Hz gives ({expected_rows} rows, line {dur_line})"
                ),
            ));
        }
        let parse = |k: usize, column: &str| match fields[k].parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(TextError::NonNumeric {
                path: path.to_path_buf(),
                line,
                column: column.to_string(),
                value: fields[k].to_string(),
            }),
        };
        times.push(parse(0, "time")?);
        time_lines.push(line);
        for (k, col) in volts.iter_mut().enumerate() {
            col.push(parse(k + 1, labels[k])? * volts_per_unit[k]);
        }
    }
    if (times.len() as f64) < expected_rows {
        return Err(TextError::Truncated {
            path: path.to_path_buf(),
            line: lines.len() + 1,
            expected: format!(
                "{expected_rows} data rows (Duration {duration_s} s × PreciseRate {rate_hz} Hz + 1, line {dur_line}), found {}",
                times.len()
            ),
        });
    }
    let time = uniform_time_base(
        path,
        &times,
        &time_lines,
        Some((rate_hz, rate_line)),
        lines.len() + 1,
    )?;
    let channels = labels
        .iter()
        .zip(volts)
        .enumerate()
        .map(|(k, (label, v))| AncChannel {
            label: label.to_string(),
            rate_hz: rates[k],
            range_mv: ranges[k],
            volts_per_unit: volts_per_unit[k],
            volts: v,
        })
        .collect();
    Ok(AncFile {
        generation,
        board_type,
        bit_depth,
        time,
        name_line: name_idx + 1,
        channels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn anc(rows: &[&str], duration: &str) -> String {
        let mut s = format!(
            "File_Type:\tAnalog R/C ASCII\tGeneration#:\t2\nBoard_Type:\tX\tPolarity:\tBipolar\n\
             Trial_Name:\tt\tTrial#:\t1\tDuration(Sec.):\t{duration}\t#Channels:\t2\n\
             BitDepth:\t12\tPreciseRate:\t100.000000\n\n\n\n\n\
             Name\ta\tb\t\nRate\t100\t100\t\nRange\t10000\t2500\t\n"
        );
        for r in rows {
            s.push_str(r);
            s.push('\n');
        }
        s
    }

    #[test]
    fn counts_to_volts_as_btk() {
        let f = parse(
            Path::new("x.anc"),
            &anc(&["0.000000\t2048\t-1\t", "0.010000\t1\t4\t"], "0.010000"),
        )
        .unwrap();
        assert_eq!(f.samples(), 2);
        assert_eq!(
            f.time,
            TimeBase {
                rate_hz: 100.0,
                first_time_s: 0.0
            }
        );
        // 2 · 10 V / 4096 per count; 2 · 2.5 V / 4096.
        assert_eq!(f.channels[0].volts, vec![10.0, 20.0 / 4096.0]);
        assert_eq!(f.channels[1].volts, vec![-5.0 / 4096.0, 20.0 / 4096.0]);
    }

    #[test]
    fn bad_anc_input_names_the_line() {
        let p = Path::new("x.anc");
        // Truncated: the header promises 3 rows.
        let e = parse(p, &anc(&["0.0\t1\t2", "0.01\t1\t2"], "0.02")).unwrap_err();
        assert!(
            matches!(e, TextError::Truncated { .. }) && e.to_string().contains("3 data rows"),
            "{e}"
        );
        // Wrong channel count in a row (line 13 is the second data row).
        let e = parse(p, &anc(&["0.0\t1\t2", "0.01\t1"], "0.01")).unwrap_err();
        assert!(matches!(e, TextError::Syntax { line: 13, .. }), "{e}");
        // Non-numeric count.
        let e = parse(p, &anc(&["0.0\t1\tx"], "0")).unwrap_err();
        assert!(
            matches!(e, TextError::NonNumeric { line: 12, ref column, .. } if column == "b"),
            "{e}"
        );
        // Too many rows.
        let e = parse(p, &anc(&["0.0\t1\t2", "0.01\t1\t2"], "0")).unwrap_err();
        assert!(matches!(e, TextError::Syntax { line: 13, .. }), "{e}");
        // Name row with the wrong number of channels.
        let bad = anc(&["0.0\t1\t2"], "0").replace("Name\ta\tb\t", "Name\ta\t");
        let e = parse(p, &bad).unwrap_err();
        assert!(matches!(e, TextError::Syntax { line: 9, .. }), "{e}");
        // Not an ANC.
        assert!(matches!(
            parse(p, "PathFileType\t4\n"),
            Err(TextError::WrongFormat { .. })
        ));
        assert!(matches!(parse(p, ""), Err(TextError::WrongFormat { .. })));
        // A time column off the clock.
        let e = parse(p, &anc(&["0.0\t1\t2", "0.05\t1\t2"], "0.01")).unwrap_err();
        assert!(
            matches!(e, TextError::NonUniformTime { line: 13, .. }),
            "{e}"
        );
    }
}
