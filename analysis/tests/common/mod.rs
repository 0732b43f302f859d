//! Shared helpers of the golden-data tests: the input-signal recipe of
//! `tests/data/make_filter_refs.py`, reproduced bit for bit, and data-file loading.

#![allow(dead_code)]

use std::io::Read;
use std::path::PathBuf;

pub fn data_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("data")
        .join(name)
}

pub fn read_json(name: &str) -> serde_json::Value {
    let path = data_path(name);
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let text = if name.ends_with(".gz") {
        let mut s = String::new();
        flate2::read::GzDecoder::new(&bytes[..])
            .read_to_string(&mut s)
            .expect("gzip");
        s
    } else {
        String::from_utf8(bytes).expect("utf-8")
    };
    serde_json::from_str(&text).expect("json")
}

pub fn parse_bits(hex: &str) -> f64 {
    f64::from_bits(u64::from_str_radix(hex, 16).expect("hex bits"))
}

/// The generator's signal: LCG noise plus three rotating phasors, using only IEEE-exact
/// operations so that Python and Rust produce identical samples.
pub fn recipe_signal(n: usize, seed: u64, osc: &[(f64, f64); 3]) -> Vec<f64> {
    let mut state = seed;
    let mut ph = [(1.0f64, 0.0f64); 3];
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let u = (state >> 11) as f64 * 2f64.powi(-53) - 0.5;
        let x = ((((250.0 + 0.01 * i as f64) + 40.0 * ph[0].0) + 15.0 * ph[1].1) + 5.0 * ph[2].0)
            + 2.0 * u;
        out.push(x);
        for (k, (c, s)) in ph.iter_mut().enumerate() {
            let (cc, ss) = osc[k];
            let (c0, s0) = (*c, *s);
            *c = c0 * cc - s0 * ss;
            *s = s0 * cc + c0 * ss;
        }
    }
    out
}

pub fn oscillators(v: &serde_json::Value) -> [(f64, f64); 3] {
    let o = v["oscillators"].as_array().expect("oscillators");
    let get = |k: usize| {
        (
            parse_bits(o[k][0].as_str().unwrap()),
            parse_bits(o[k][1].as_str().unwrap()),
        )
    };
    [get(0), get(1), get(2)]
}

pub fn f64s(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|e| e.as_f64().expect("number"))
        .collect()
}

pub fn opt_f64s(v: &serde_json::Value) -> Vec<Option<f64>> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|e| e.as_f64())
        .collect()
}

pub fn range(x: &[f64]) -> f64 {
    let max = x.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let min = x.iter().cloned().fold(f64::INFINITY, f64::min);
    max - min
}
