//! `gaitlab filter IN.csv --rate HZ --cutoff HZ … --out OUT.csv`: zero-lag Butterworth
//! filtering of CSV columns, SciPy-compatible (`filtfilt`, or `sosfiltfilt` with `--sos`).
//!
//! The first column is time and is copied untouched, as is every column not selected. A
//! selected column with gaps (empty or NaN cells) is low-pass filtered with gaitlab's gap
//! handling (docs/conventions.md); other filter types refuse gaps, naming the column.

use super::{Failure, Outcome};
use crate::atomic;
use gaitlab_analysis::filter::{
    FilterKind, FilterSettings, butter, corrected_cutoff_hz, filtfilt, sosfiltfilt,
    zero_lag_lowpass,
};
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Kind {
    Low,
    High,
    Band,
}

#[derive(clap::Args)]
pub struct FilterArgs {
    /// Input CSV with a header row; the first column is time.
    pub input: PathBuf,
    /// Sampling rate, Hz.
    #[arg(long)]
    pub rate: f64,
    /// Cut-off, Hz; for a band-pass, the two edges as LOW,HIGH.
    #[arg(long, value_delimiter = ',', num_args = 1..=2)]
    pub cutoff: Vec<f64>,
    /// Butterworth order of one pass (the zero-lag result has twice this order).
    #[arg(long, default_value_t = 2)]
    pub order: usize,
    #[arg(long = "type", value_enum, default_value_t = Kind::Low)]
    pub kind: Kind,
    /// Columns to filter (header names, comma-separated); default: every column but the first.
    #[arg(long, value_delimiter = ',')]
    pub columns: Vec<String>,
    /// Correct the cut-off for the double pass (Winter/Robertson), low-pass only.
    #[arg(long)]
    pub correct_cutoff: bool,
    /// Use second-order sections (`sosfiltfilt`) instead of the transfer function (`filtfilt`).
    #[arg(long)]
    pub sos: bool,
    /// Output CSV (never the input file).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(a: &FilterArgs) -> Result<Outcome, Failure> {
    let input = a.input.display().to_string();
    let bad = |m: String| Failure::Input(m);
    if std::path::absolute(&a.out).ok() == std::path::absolute(&a.input).ok() {
        return Err(bad(format!(
            "--out {} is the input file; gaitlab never changes an input file",
            a.out.display()
        )));
    }
    let cutoff: gaitlab_analysis::filter::Cutoff = match (a.kind, a.cutoff.as_slice()) {
        (Kind::Band, [lo, hi]) => (*lo, *hi).into(),
        (Kind::Band, _) => return Err(bad("--type band needs --cutoff LOW,HIGH".into())),
        (_, [fc]) => (*fc).into(),
        _ => {
            return Err(bad(
                "--cutoff takes one frequency (two only with --type band)".into(),
            ));
        }
    };
    if a.correct_cutoff && a.kind != Kind::Low {
        return Err(bad(
            "--correct-cutoff applies to low-pass filters only".into()
        ));
    }
    let kind = match a.kind {
        Kind::Low => FilterKind::Lowpass,
        Kind::High => FilterKind::Highpass,
        Kind::Band => FilterKind::Bandpass,
    };
    let design_cutoff = match (a.correct_cutoff, cutoff) {
        (true, gaitlab_analysis::filter::Cutoff::Single(fc)) => {
            corrected_cutoff_hz(fc, a.rate, a.order)
                .map_err(|e| bad(e.to_string()))?
                .into()
        }
        _ => cutoff,
    };
    let design = butter(a.order, design_cutoff, kind, a.rate)
        .map_err(|e| bad(format!("filter design: {e}")))?;

    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_path(&a.input)
        .map_err(|e| bad(format!("{input}: cannot read: {e}")))?;
    let headers: Vec<String> = rdr
        .headers()
        .map_err(|e| bad(format!("{input}: line 1: {e}")))?
        .iter()
        .map(str::to_string)
        .collect();
    if headers.len() < 2 {
        return Err(bad(format!(
            "{input}: line 1: expected a time column and at least one data column"
        )));
    }
    let selected: Vec<usize> = if a.columns.is_empty() {
        (1..headers.len()).collect()
    } else {
        a.columns
            .iter()
            .map(|c| {
                headers
                    .iter()
                    .position(|h| h.trim() == c.trim())
                    .filter(|&i| i > 0)
                    .ok_or_else(|| {
                        bad(format!(
                            "{input}: line 1: no data column \"{c}\" (columns: {})",
                            headers[1..].join(", ")
                        ))
                    })
            })
            .collect::<Result<_, _>>()?
    };
    let mut text: Vec<Vec<String>> = Vec::new();
    let mut data: Vec<Vec<f64>> = vec![Vec::new(); headers.len()];
    for (row, rec) in rdr.records().enumerate() {
        let line = row + 2;
        let rec = rec.map_err(|e| bad(format!("{input}: line {line}: {e}")))?;
        if rec.len() != headers.len() {
            return Err(bad(format!(
                "{input}: line {line}: expected {} fields, found {}",
                headers.len(),
                rec.len()
            )));
        }
        for &c in &selected {
            let f = rec[c].trim();
            let v = if f.is_empty() || f.eq_ignore_ascii_case("nan") {
                f64::NAN
            } else {
                f.parse::<f64>().map_err(|_| {
                    bad(format!(
                        "{input}: line {line}: column \"{}\": expected a number, found \"{f}\"",
                        headers[c]
                    ))
                })?
            };
            data[c].push(v);
        }
        text.push(rec.iter().map(str::to_string).collect());
    }
    for &c in &selected {
        let x = &data[c];
        let filtered = if x.iter().any(|v| v.is_nan()) {
            if a.kind != Kind::Low {
                return Err(bad(format!(
                    "{input}: column \"{}\" has gaps; only low-pass filtering handles gaps",
                    headers[c]
                )));
            }
            let settings = FilterSettings {
                order_per_pass: a.order,
                cutoff_correction: a.correct_cutoff,
                ..FilterSettings::default()
            };
            let gaitlab_analysis::filter::Cutoff::Single(fc) = cutoff else {
                return Err(bad(format!(
                    "{input}: column \"{}\" has gaps; a band-pass cannot bridge them",
                    headers[c]
                )));
            };
            let r = zero_lag_lowpass(x, a.rate, fc, settings)
                .map_err(|e| bad(format!("{input}: column \"{}\": {e}", headers[c])))?;
            if !r.short_runs.is_empty() {
                eprintln!(
                    "{input}: column \"{}\": {} run(s) between gaps too short to filter are left empty",
                    headers[c],
                    r.short_runs.len()
                );
            }
            r.values
        } else if a.sos {
            sosfiltfilt(design.sos(), x)
                .map_err(|e| bad(format!("{input}: column \"{}\": {e}", headers[c])))?
        } else {
            filtfilt(design.ba(), x)
                .map_err(|e| bad(format!("{input}: column \"{}\": {e}", headers[c])))?
        };
        for (row, v) in filtered.iter().enumerate() {
            text[row][c] = if v.is_finite() {
                format!("{v}")
            } else {
                String::new()
            };
        }
    }
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(&headers).map_err(|e| bad(e.to_string()))?;
    for r in &text {
        w.write_record(r).map_err(|e| bad(e.to_string()))?;
    }
    let bytes = w.into_inner().map_err(|e| bad(e.to_string()))?;
    atomic::write_file(&a.out, &bytes)
        .map_err(|e| bad(format!("cannot write {}: {e}", a.out.display())))?;
    Ok(Outcome::AllOk)
}
