use super::*;
use crate::biped::sim::biped_fixed_point;
use crate::gait::reference_gait;
use crate::poincare::NewtonOptions;
use std::sync::OnceLock;

/// The reference gait (G3 of research/biped-spike.md, prototype contact rules), solved once.
fn gait() -> &'static Gait {
    static G: OnceLock<Gait> = OnceLock::new();
    G.get_or_init(|| reference_gait().expect("the reference gait solves"))
}

#[test]
fn export_load_reconstructs_the_controllers_bit_for_bit() {
    let g = gait();
    let e = export(g, DEFAULT_SETPOINT_RATE_HZ).unwrap();
    let text = e.file.to_json();
    let l = from_json(&text, "controller.json").unwrap();
    assert_eq!(l.model, g.model);
    assert_eq!(l.coordination, g.coordination);
    assert_eq!(l.start_section, g.fixed_point);
    assert_eq!(l.run_options, g.run_options());
    // the set-point controller is the gait's own (Gait::setpoint_controller records the same
    // 1 kHz cycle)
    assert_eq!(
        l.setpoint,
        g.setpoint_controller(Some(DEFAULT_SETPOINT_RATE_HZ))
            .unwrap()
    );
    // the file parses back to the same value
    let again: ControllerFile = serde_json::from_str(&text).unwrap();
    assert_eq!(again, e.file);
    // Bézier degree 5, two assisted rows and one unassisted row; times inside the cycle
    assert_eq!(e.file.coordination.swings[0].bezier_degree, 5);
    assert_eq!(e.file.coordination.swings[1].coefficients_rad.len(), 1);
    let a = &e.file.setpoint.assisted;
    assert_eq!(a.t_s.len(), a.samples);
    assert!(a.t_s.windows(2).all(|w| w[1] > w[0]));
    assert!(*a.t_s.last().unwrap() < g.metrics.cycle_time_s);
}

#[test]
fn export_load_simulate_reproduces_the_fixed_point() {
    let g = gait();
    let e = export(g, DEFAULT_SETPOINT_RATE_HZ).unwrap();
    let l = from_json(&e.file.to_json(), "controller.json").unwrap();
    let dy = Dynamics::new(l.model);
    let ctrl = l.coordination_controller();
    // Newton from a guess 0.01 % off the stored point: the loaded controller's fixed point is the
    // gait's (both solved to ‖P(x) − x‖ < 1e-11; the map's contraction ρ ≈ 0.86 makes the
    // distance between them ~1e-11/(1 − ρ)).
    let guess = l.start_section.map(|v| v * (1.0 + 1e-4));
    let fp =
        biped_fixed_point(&dy, &ctrl, l.run_options, &guess, &NewtonOptions::default()).unwrap();
    for i in 0..4 {
        assert!(
            (fp.x[i] - g.fixed_point[i]).abs() < 1e-9,
            "{i}: {} vs {}",
            fp.x[i],
            g.fixed_point[i]
        );
    }
    assert!((fp.spectral_radius - g.spectral_radius).abs() < 1e-6);
    // one return map from the stored point lands on it
    let p = Simulator::new(&dy, &ctrl, l.run_options)
        .return_map(&l.start_section)
        .unwrap();
    for i in 0..4 {
        assert!((p[i] - g.fixed_point[i]).abs() < 1e-9);
    }
}

#[test]
fn loaded_setpoint_controller_walks_the_same_cycle_as_the_in_memory_one() {
    let g = gait();
    let e = export(g, DEFAULT_SETPOINT_RATE_HZ).unwrap();
    let l = from_json(&e.file.to_json(), "controller.json").unwrap();
    let dy = Dynamics::new(g.model);
    let mem = Controller::SetPoint(
        g.setpoint_controller(Some(DEFAULT_SETPOINT_RATE_HZ))
            .unwrap(),
    );
    let a = Simulator::new(&dy, &mem, g.run_options()).return_map(&g.fixed_point);
    let b =
        Simulator::new(&dy, &l.setpoint_controller(), l.run_options).return_map(&l.start_section);
    assert_eq!(a, b);
}

#[test]
fn csv_and_replay_rows_match_the_file() {
    let g = gait();
    let e = export(g, DEFAULT_SETPOINT_RATE_HZ).unwrap();
    let a = &e.file.setpoint.assisted;
    let csv = nominal_csv(a);
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "index,t_s,q_assisted_hip_rad,q_assisted_knee_rad,v_assisted_hip_rad_s,v_assisted_knee_rad_s,a_assisted_hip_rad_s2,a_assisted_knee_rad_s2"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), a.samples);
    assert_eq!(rows[7][2], a.position_rad[7][0]);
    assert_eq!(rows[7][7], a.acceleration_rad_s2[7][1]);
    let u = nominal_csv(&e.file.setpoint.unassisted);
    assert!(u.starts_with(
        "index,t_s,q_unassisted_hip_rad,v_unassisted_hip_rad_s,a_unassisted_hip_rad_s2\n"
    ));
    // replay rows: one per nominal sample; in the assisted swing s runs from 0 (frozen θ_s is
    // the swing's first θ) towards 1
    let r = nominal_rows(&e.nominal, &g.coordination);
    assert_eq!(r.len(), e.nominal.len());
    let first = r.iter().find(|x| x.phase == PhaseName::AS).unwrap();
    assert!(first.s.unwrap().abs() < 1e-9, "{:?}", first.s);
    assert!(
        r.iter()
            .filter(|x| x.phase == PhaseName::DS1)
            .all(|x| x.s.is_none())
    );
    // the set-point table's first assisted point is the replay's second AS sample
    let second = r
        .iter()
        .filter(|x| x.phase == PhaseName::AS)
        .nth(1)
        .unwrap();
    assert_eq!(second.assisted_hip_rad, a.position_rad[0][0]);
}

#[test]
fn a_bad_controller_file_names_the_field() {
    let g = gait();
    let e = export(g, DEFAULT_SETPOINT_RATE_HZ).unwrap();
    let v: serde_json::Value = serde_json::from_str(&e.file.to_json()).unwrap();
    let check = |f: &dyn Fn(&mut serde_json::Value), want: &str| {
        let mut w = v.clone();
        f(&mut w);
        let err = from_json(&w.to_string(), "c.json").unwrap_err().to_string();
        assert!(err.contains("c.json") && err.contains(want), "{err}");
    };
    check(&|w| w["format_version"] = 1.into(), "format_version");
    check(&|w| w["schema"] = "x".into(), "schema");
    check(
        &|w| w["coordination"]["swings"][1]["coefficients_rad"] = serde_json::json!([[0.1, 0.2]]),
        "coordination.swings[1].coefficients_rad",
    );
    check(
        &|w| {
            w["coordination"]["swings"][0]["phase_variable"]["theta_end_rad"] =
                w["coordination"]["swings"][0]["phase_variable"]["theta_start_rad"].clone()
        },
        "coordination.swings[0].phase_variable",
    );
    check(
        &|w| w["setpoint"]["assisted"]["samples"] = 3.into(),
        "setpoint.assisted",
    );
    // sample times that do not increase (the continuous set point's path needs them)
    check(
        &|w| w["setpoint"]["unassisted"]["t_s"][1] = w["setpoint"]["unassisted"]["t_s"][0].clone(),
        "setpoint.unassisted",
    );
    check(&|w| w["joints"][0]["name"] = "hip".into(), "joints");
    check(&|w| w["torque_limit_nm"] = (-1.0).into(), "torque_limit_nm");
    check(
        &|w| w["setpoint"]["metric_tau_s"] = (-1.0).into(),
        "setpoint.metric_tau_s",
    );
    check(&|w| w["model"]["stiffness_n_m"] = (-1.0).into(), "model");
    let err = from_json("{\n \"schema\": 3}", "c.json")
        .unwrap_err()
        .to_string();
    assert!(err.contains("line 2"), "{err}");
    assert!(export(g, 0.0).is_err());
}

/// A gait designed for a set-point metric (`setpoint_metric_tau_s`) exports it, and the file's
/// set-point controller takes its nearest point with it; a gait without one writes no field,
/// and its loaded controller uses ε·Kd/Kp (G3's gains: 0.1 × 2 / 1 = 0.2 s).
#[test]
fn the_set_point_metric_travels_with_the_export() {
    let g = gait();
    let plain = export(g, DEFAULT_SETPOINT_RATE_HZ).unwrap();
    let v: serde_json::Value = serde_json::from_str(&plain.file.to_json()).unwrap();
    assert!(v["setpoint"].get("metric_tau_s").is_none());
    let l = from_json(&plain.file.to_json(), "c.json").unwrap();
    assert_eq!(l.setpoint.metric_tau_s(), 0.2);
    let mut g2 = g.clone();
    g2.setpoint_metric_tau_s = Some(0.02);
    let e = export(&g2, DEFAULT_SETPOINT_RATE_HZ).unwrap();
    let v: serde_json::Value = serde_json::from_str(&e.file.to_json()).unwrap();
    assert_eq!(v["setpoint"]["metric_tau_s"], 0.02);
    let l = from_json(&e.file.to_json(), "c.json").unwrap();
    assert_eq!(l.setpoint.metric_tau_s(), 0.02);
    assert_eq!(
        l.setpoint,
        g2.setpoint_controller(Some(DEFAULT_SETPOINT_RATE_HZ))
            .unwrap()
    );
}
