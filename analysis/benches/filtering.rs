//! Benchmark: zero-lag filtering of 10^6 samples (a 500 s force-plate channel at 2000 Hz,
//! the kinetic default of 30 Hz, order 2 per pass). The input is the golden-data recipe
//! signal (seed 1), so `benches/scipy_filtfilt_timing.py` times SciPy on the same samples.
//! Results and commands: docs/PERFORMANCE.md, section "Filtering".

#[path = "../tests/common/mod.rs"]
mod common;

use divan::Bencher;
use gaitlab_analysis::filter::{
    FilterKind, FilterSettings, KINETIC_CUTOFF_HZ, butter, filtfilt, sosfiltfilt, zero_lag_lowpass,
};

const N: usize = 1_000_000;
const RATE_HZ: f64 = 2000.0;

fn main() {
    divan::main();
}

fn input() -> Vec<f64> {
    let osc = common::oscillators(&common::read_json("filter_refs.json.gz"));
    common::recipe_signal(N, 1, &osc)
}

/// The high-level entry point: gap scan, design, sosfiltfilt.
#[divan::bench(sample_count = 20)]
fn zero_lag_lowpass_1e6(bencher: Bencher) {
    let x = input();
    bencher.bench(|| {
        zero_lag_lowpass(
            divan::black_box(&x),
            RATE_HZ,
            KINETIC_CUTOFF_HZ,
            FilterSettings::default(),
        )
        .expect("filter")
    });
}

/// The same with 1 % of the samples missing in 5-frame gaps (spline bridging over the
/// whole channel, then filtering).
#[divan::bench(sample_count = 20)]
fn zero_lag_lowpass_1e6_with_gaps(bencher: Bencher) {
    let mut x = input();
    for start in (1000..N - 1000).step_by(500) {
        x[start..start + 5].fill(f64::NAN);
    }
    bencher.bench(|| {
        zero_lag_lowpass(
            divan::black_box(&x),
            RATE_HZ,
            KINETIC_CUTOFF_HZ,
            FilterSettings::default(),
        )
        .expect("filter")
    });
}

#[divan::bench(sample_count = 20)]
fn sosfiltfilt_1e6(bencher: Bencher) {
    let x = input();
    let f = butter(2, KINETIC_CUTOFF_HZ, FilterKind::Lowpass, RATE_HZ).expect("design");
    bencher.bench(|| sosfiltfilt(f.sos(), divan::black_box(&x)).expect("filter"));
}

#[divan::bench(sample_count = 20)]
fn filtfilt_ba_1e6(bencher: Bencher) {
    let x = input();
    let f = butter(2, KINETIC_CUTOFF_HZ, FilterKind::Lowpass, RATE_HZ).expect("design");
    bencher.bench(|| filtfilt(f.ba(), divan::black_box(&x)).expect("filter"));
}
