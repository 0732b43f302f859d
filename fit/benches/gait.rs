//! Benchmarks recorded in docs/PERFORMANCE.md: one gait cycle of the thesis model with the
//! coordination controller, one fixed-point solve, and the D-SLIP test model.

use gaitlab_fit::biped::sim::biped_fixed_point;
use gaitlab_fit::biped::{BipedParams, Dynamics, RunOptions, Simulator};
use gaitlab_fit::control::{Controller, Coordination};
use gaitlab_fit::dslip::{Dslip, DslipParams};
use gaitlab_fit::poincare::{NewtonOptions, fixed_point};

fn main() {
    divan::main();
}

const X_STAR: [f64; 4] = [
    -0.1967150596224,
    0.9665977263498,
    1.1589263046410,
    -0.1473263882972,
];

#[divan::bench(args = [1e-8, 1e-10, 1e-12])]
fn biped_gait_cycle(tol: f64) {
    let dy = Dynamics::new(BipedParams::default());
    let ctrl = Controller::Coordination(Coordination::reference());
    let opts = RunOptions {
        tolerance: tol,
        ..RunOptions::prototype()
    };
    let r = Simulator::new(&dy, &ctrl, opts).run(divan::black_box(&X_STAR));
    assert!(r.failure.is_none());
}

#[divan::bench(sample_count = 10)]
fn biped_fixed_point_solve() {
    let dy = Dynamics::new(BipedParams::default());
    let ctrl = Controller::Coordination(Coordination::reference());
    let fp = biped_fixed_point(
        &dy,
        &ctrl,
        RunOptions::prototype(),
        divan::black_box(&Coordination::REFERENCE_SECTION),
        &NewtonOptions::default(),
    )
    .unwrap();
    assert!(fp.spectral_radius < 1.0);
}

#[divan::bench]
fn dslip_step() {
    let w = Dslip::new(DslipParams::anchors(20_000.0, 69.0));
    w.step(divan::black_box(&[0.990359, 1.2433, 0.0])).unwrap();
}

#[divan::bench]
fn dslip_fixed_point_solve() {
    let w = Dslip::new(DslipParams::anchors(20_000.0, 69.0));
    let mut map = |x: &[f64]| w.map_fixed_energy(840.0, x);
    fixed_point(
        &mut map,
        divan::black_box(&[0.99, 0.0]),
        &NewtonOptions::default(),
    )
    .unwrap();
}
