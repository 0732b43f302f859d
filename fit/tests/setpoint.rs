//! The set-point controller (thesis §2.4.1, docs/MODEL.md choice 13) on the recorded stable
//! gait: started on its own nominal it must follow it — held, with an error that vanishes
//! with the discretisation (the nominal table's spacing and the hold period, here equal);
//! continuous, with the error of the smooth path fitted to the table.

use gaitlab_fit::biped::{Dynamics, PhaseName, RunOptions, Sample, Simulator};
use gaitlab_fit::control::{Controller, SetPoint};
use gaitlab_fit::gait::Gait;

fn stable_gait() -> Gait {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../docs/results/stable_0633_gait.json");
    Gait::load(&p).unwrap()
}

/// Largest |q_c(set point) − q_c(coordination)| over the samples both runs share, per swing:
/// (assisted swing: hip and knee, unassisted swing: hip), with the nominal recorded and the
/// torque held every `period_s` (`continuous`: the set point re-projected at every
/// evaluation instead).
fn tracking_error(g: &Gait, period_s: f64, continuous: bool) -> (f64, f64) {
    let dy = Dynamics::new(g.model);
    let opts = RunOptions {
        steps: 2,
        sample_period_s: period_s,
        ..g.run_options()
    };
    let nominal = Simulator::new(&dy, &g.coordination_controller(), opts).run(&g.fixed_point);
    assert!(nominal.failure.is_none());
    let sp = Controller::SetPoint(SetPoint::from_nominal(
        &nominal.samples,
        g.coordination.gains,
        (!continuous).then_some(1.0 / period_s),
    ));
    let run = Simulator::new(&dy, &sp, opts).run(&g.fixed_point);
    assert!(run.failure.is_none(), "{:?}", run.failure);
    assert_eq!(run.steps.len(), 2);
    let qc = |s: &Sample| -> [f64; 2] {
        match s.phase {
            PhaseName::AS => [
                s.phi_thigh_rad - s.phi_unassisted_rad,
                s.phi_shank_rad - s.phi_thigh_rad,
            ],
            _ => [s.phi_unassisted_rad - s.phi_thigh_rad, 0.0],
        }
    };
    let mut worst = [0.0f64; 2];
    for a in &run.samples {
        let side = match a.phase {
            PhaseName::AS => 0,
            PhaseName::US => 1,
            _ => continue,
        };
        // both runs sample on the same absolute grid k·period
        let Some(b) = nominal
            .samples
            .iter()
            .find(|b| b.phase == a.phase && (b.t_s - a.t_s).abs() < 1e-9)
        else {
            continue;
        };
        let (x, y) = (qc(a), qc(b));
        worst[side] = worst[side]
            .max((x[0] - y[0]).abs())
            .max((x[1] - y[1]).abs());
    }
    (worst[0], worst[1])
}

#[test]
fn set_point_follows_a_nominal_that_turns_back() {
    // The unassisted hip of this gait dips, rises 3 mrad and then swings forward. The thesis's
    // whole-path closest point in q_c held it at the turning point for the whole swing (error
    // 0.84 rad by touchdown); along the path it follows. A zero-order hold on a table of the
    // same spacing is a first-order method: a quarter of the period, a quarter of the error
    // (measured ratios 0.25 assisted, 0.18 unassisted).
    let g = stable_gait();
    let (as_1ms, us_1ms) = tracking_error(&g, 1e-3, false);
    let (as_q, us_q) = tracking_error(&g, 2.5e-4, false);
    assert!(
        us_1ms < 0.011,
        "unassisted hip off its nominal by {us_1ms} rad at 1 kHz"
    );
    assert!(
        as_1ms < 0.0012,
        "assisted joints off their nominal by {as_1ms} rad at 1 kHz"
    );
    assert!(
        as_q / as_1ms > 0.2 && as_q / as_1ms < 0.3,
        "assisted error ratio {} (first order: 0.25)",
        as_q / as_1ms
    );
    assert!(
        us_q / us_1ms < 0.3,
        "unassisted error ratio {} (first order: 0.25)",
        us_q / us_1ms
    );
}

#[test]
fn the_continuous_set_point_follows_its_nominal_to_the_path_s_accuracy() {
    // The same nominal (1 ms samples) as one smooth path per swing and the set point projected
    // onto it at every evaluation: no hold and no table spacing is left, so the run reproduces
    // the coordination cycle to the path fit's accuracy carried through a swing, far below the
    // held controller's 1e-3 rad. On gait (6) of docs/RESULTS.md both swings; on the
    // stable gait above the assisted swing only — its unassisted hip turns back within 3 mrad
    // and the nearest point of the path then lies on the other branch at the swing's first
    // instant (docs/MODEL.md choice 13), which the held controller's walk along the table
    // avoids.
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../docs/results/stable_both_087_gait.json");
    let both = Gait::load(&p).unwrap();
    let (a, u) = tracking_error(&both, 1e-3, true);
    // measured 1.7e-12 and 1.1e-5 rad (the unassisted error grows smoothly through the
    // swing's last 60 ms, where |u3| nears 98 N m, with the same torques to 1e-3 N m)
    assert!(
        a < 1e-9,
        "gait (6): assisted joints off their nominal by {a} rad"
    );
    assert!(
        u < 3e-5,
        "gait (6): unassisted hip off its nominal by {u} rad"
    );
    // measured 2.3e-10 and 0.15 rad
    let (a, u) = tracking_error(&stable_gait(), 1e-3, true);
    assert!(a < 1e-8, "assisted joints off their nominal by {a} rad");
    assert!(u > 0.1, "the unassisted swing kept to its branch ({u} rad)");
}
