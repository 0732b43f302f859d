//! Benchmarks of the thesis's scenarios (docs/PERFORMANCE.md): the full default Scenario I
//! grid (31 × 31 deviations × 2 controllers × 50 steps) and the default Scenario II sweep
//! (11 impulses × 2 controllers × 50 steps), on the reference gait G3 (research/biped-spike.md,
//! prototype contact rules), on rayon's global pool (all cores), plus one surviving 50-step
//! coordination run (the per-point cost when a gait's whole grid survives); and the same on
//! gait (6) of docs/RESULTS.md, the gait both controllers walk, with a grid whose every run
//! walks 50 steps.

use gaitlab_fit::biped::Dynamics;
use gaitlab_fit::gait::{Gait, reference_gait};
use gaitlab_fit::scenario::speed::{SpeedSettings, run_speed};
use gaitlab_fit::scenario::stabilization::{StabilizationSettings, run_point, run_stabilization};
use gaitlab_fit::scenario::{ControllerKind, controllers};
use std::sync::OnceLock;

fn main() {
    divan::main();
}

fn g3() -> &'static Gait {
    static G: OnceLock<Gait> = OnceLock::new();
    G.get_or_init(|| reference_gait().expect("G3 solves"))
}

#[divan::bench(sample_count = 3)]
fn stabilization_full_default_grid() {
    full_default_grid(g3());
}

/// The default Scenario I grid on `g`, both controllers.
fn full_default_grid(g: &Gait) {
    let s = StabilizationSettings::default();
    let r = run_stabilization(divan::black_box(g), &s, &|| {}).unwrap();
    assert_eq!(r.points.len(), 2 * 31 * 31);
}

#[divan::bench(sample_count = 5)]
fn speed_default_sweep() {
    let r = run_speed(divan::black_box(g3()), &SpeedSettings::default()).unwrap();
    assert_eq!(r.runs.len(), 22);
}

#[divan::bench(sample_count = 10)]
fn stabilization_one_surviving_coordination_point() {
    let g = g3();
    let dy = Dynamics::new(g.model);
    let ctrl = g.coordination_controller();
    let p = run_point(
        g,
        &dy,
        ControllerKind::Coordination,
        &ctrl,
        &StabilizationSettings::default(),
        divan::black_box(0.0),
        0.0,
    );
    assert!(p.survived);
}

/// The set-point controller's cost per step (divan's items = completed steps), continuous
/// (the scenarios' default: the set point projected onto the smooth nominal path at every
/// evaluation) and held at 1 kHz (its zero-order hold restarts the integrator every 1 ms). On
/// G3 every set-point run fails within a few steps; this measures the nominal run's steps up
/// to that failure.
#[divan::bench(sample_count = 10)]
fn setpoint_run_per_step(bencher: divan::Bencher) {
    setpoint_steps(bencher, None);
}

#[divan::bench(sample_count = 10)]
fn setpoint_held_1khz_run_per_step(bencher: divan::Bencher) {
    setpoint_steps(bencher, Some(1000.0));
}

fn setpoint_steps(bencher: divan::Bencher, rate_hz: Option<f64>) {
    let g = g3();
    let dy = Dynamics::new(g.model);
    let ctrl = gaitlab_fit::control::Controller::SetPoint(g.setpoint_controller(rate_hz).unwrap());
    let s = StabilizationSettings::default();
    let steps = run_point(g, &dy, ControllerKind::Setpoint, &ctrl, &s, 0.0, 0.0).steps_completed;
    bencher
        .counter(divan::counter::ItemsCount::new(steps))
        .bench(|| {
            run_point(
                g,
                &dy,
                ControllerKind::Setpoint,
                &ctrl,
                &s,
                divan::black_box(0.0),
                0.0,
            )
        });
}

/// A gait recorded in docs/results/, loaded from the file.
fn recorded(name: &str) -> Gait {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../docs/results")
        .join(name);
    Gait::load(&p).unwrap_or_else(|e| panic!("{name} loads: {e}"))
}

/// Gait (3) of docs/RESULTS.md (docs/results/stable_compliant_0865_gait.json), loaded once.
fn gait3() -> &'static Gait {
    static G: OnceLock<Gait> = OnceLock::new();
    G.get_or_init(|| recorded("stable_compliant_0865_gait.json"))
}

/// Gait (6) of docs/RESULTS.md (docs/results/stable_both_087_gait.json), the gait both
/// controllers walk, loaded once.
fn gait6() -> &'static Gait {
    static G: OnceLock<Gait> = OnceLock::new();
    G.get_or_init(|| recorded("stable_both_087_gait.json"))
}

/// The full default Scenario I grid on gait (6), where 182 coordination and 75 set-point
/// runs walk all 50 steps (the CLI's run, without its figures).
#[divan::bench(sample_count = 3)]
fn gait6_stabilization_full_default_grid() {
    full_default_grid(gait6());
}

/// A grid whose every point survives, measured rather than estimated: 31 × 31 runs of 50
/// steps per controller, each from gait (6)'s nominal state (every deviated run of the real
/// grid fails sooner or walks the same 50 steps), on rayon's global pool as the scenario runs.
#[divan::bench(sample_count = 1)]
fn gait6_every_point_surviving_grid() {
    use rayon::prelude::*;
    let g = gait6();
    let dy = Dynamics::new(g.model);
    let s = StabilizationSettings::default();
    let ctrls = controllers(g, s.setpoint_rate_hz, s.setpoint_metric_tau_s).unwrap();
    let walked: usize = (0..2 * 31 * 31)
        .into_par_iter()
        .map(|i| {
            let (kind, ctrl) = &ctrls[i % 2];
            run_point(g, &dy, *kind, ctrl, &s, divan::black_box(0.0), 0.0).steps_completed
        })
        .sum();
    assert_eq!(walked, 2 * 31 * 31 * 50);
}

/// One 50-step Scenario I run from gait (6)'s nominal state under each controller: the cost
/// of a grid point that survives, so 961 of each bound a grid whose every point survives.
#[divan::bench(args = ["coordination", "setpoint continuous"], sample_count = 10)]
fn gait6_surviving_point(bencher: divan::Bencher, which: &str) {
    let g = gait6();
    let dy = Dynamics::new(g.model);
    let s = StabilizationSettings::default();
    let [coordination, setpoint] =
        controllers(g, s.setpoint_rate_hz, s.setpoint_metric_tau_s).unwrap();
    let (kind, ctrl) = if which == "coordination" {
        coordination
    } else {
        setpoint
    };
    bencher.bench(|| {
        let p = run_point(g, &dy, kind, &ctrl, &s, divan::black_box(0.0), 0.0);
        assert!(p.survived && p.steps_completed == 50);
    });
}

/// One return map (a gait cycle) of gait (3) from its fixed point under each controller: the
/// coordination controller, the continuous set point and the set point held at 1 kHz.
#[divan::bench(args = ["coordination", "setpoint continuous", "setpoint held 1 kHz"], sample_count = 10)]
fn return_map_gait3(bencher: divan::Bencher, which: &str) {
    use gaitlab_fit::control::Controller;
    let g = gait3();
    let dy = Dynamics::new(g.model);
    let ctrl = match which {
        "coordination" => g.coordination_controller(),
        "setpoint continuous" => Controller::SetPoint(g.setpoint_controller(None).unwrap()),
        _ => Controller::SetPoint(g.setpoint_controller(Some(1000.0)).unwrap()),
    };
    let sim = gaitlab_fit::biped::Simulator::new(&dy, &ctrl, g.run_options());
    bencher.bench(|| sim.return_map(divan::black_box(&g.fixed_point)).unwrap());
}
