use super::*;
use crate::biped::{Dynamics, PhaseName, RunOptions, Simulator};
use crate::control::{Controller, Coordination};

#[test]
fn thesis_table1_subject_masses_from_winter_fractions() {
    // Table 1 "Subject": thigh 8.26 kg, shank 3.84 kg, SLIP leg 12.1 kg, lengths 0.476 /
    // 0.432 m, l0 1.04 m. The thesis gives no body mass; Winter's fractions give one body mass
    // for both segments: 8.26 / 0.100 = 82.6 kg and 3.84 / 0.0465 = 82.6 kg.
    let measured = MeasuredLengths {
        thigh_m: Some(0.476),
        shank_m: Some(0.432),
        leg_m: Some(1.04),
    };
    let s = scale(82.6, 1.80, &measured, None).unwrap();
    let p = s.params;
    assert!(
        (p.thigh_mass_kg - 8.26).abs() < 0.005,
        "{}",
        p.thigh_mass_kg
    );
    assert!(
        (p.shank_mass_kg - 3.84).abs() < 0.005,
        "{}",
        p.shank_mass_kg
    );
    assert!((p.slip_mass_kg - 12.1).abs() < 0.05, "{}", p.slip_mass_kg);
    assert_eq!((p.thigh_length_m, p.rest_length_m), (0.476, 1.04));
    assert_eq!(s.anatomical_shank_m, 0.432);
    assert_eq!(s.length_sources, ["measured"; 3]);
    // the model's shank runs knee → ground: 1.04 − 0.476
    assert!((p.shank_length_m - 0.564).abs() < 1e-12);
    assert!(p.swap_is_exact(1e-12));
    // Hand-computed Winter values: J = m (ρ l)², COM 0.433 l. Table 1's inertias (0.143,
    // 0.061) are smaller than Winter's (0.195, 0.065): the thesis did not use Winter's radii.
    let jt = 0.100 * 82.6 * (0.323f64 * 0.476).powi(2);
    let js = 0.0465 * 82.6 * (0.302f64 * 0.432).powi(2);
    assert!((p.thigh_inertia_kg_m2 - jt).abs() < 1e-12 && (jt - 0.1953).abs() < 1e-4);
    assert!((p.shank_inertia_kg_m2 - js).abs() < 1e-12 && (js - 0.0654).abs() < 1e-4);
    assert!((p.thigh_com_m - 0.433 * 0.476).abs() < 1e-12);
    // straight-leg COM and inertia, by hand: c = (8.26·0.2061 + 3.841·(0.476 + 0.1871))/12.101
    let (mt, ms) = (8.26, 0.0465 * 82.6);
    let (ct, cs) = (0.433 * 0.476, 0.476 + 0.433 * 0.432);
    let c = (mt * ct + ms * cs) / (mt + ms);
    assert!((p.slip_com_m - c).abs() < 1e-12 && (c - 0.3510).abs() < 1e-3);
    let j = jt + mt * (c - ct).powi(2) + js + ms * (cs - c).powi(2);
    // 0.81 kg m² against Table 1's 0.77 (its smaller segment inertias)
    assert!(
        (p.slip_inertia_kg_m2 - j).abs() < 1e-12 && (j - 0.808).abs() < 2e-3,
        "{j}"
    );
    // the hip is the rest of the body, feet included: 82.6 − 2 · 12.1 = 58.4 kg (Table 1 has
    // 56.2 = 82.6 · (1 − 2 · 0.161) to 0.2 kg: it leaves the feet out of the body)
    assert!((p.hip_mass_kg - 58.4).abs() < 0.01 && (p.total_mass() - 82.6).abs() < 1e-12);
    // stiffness fallback 20 kN/m · 82.6/80 / 1.04 = 19.86 kN/m against the subject's 20.5
    assert!(
        (p.stiffness_n_m - 19_855.77).abs() < 0.01,
        "{}",
        p.stiffness_n_m
    );
    assert_eq!(s.stiffness_source, "table1_scaled");
}

#[test]
fn height_only_scaling_uses_winter_length_fractions() {
    let s = scale(75.0, 1.80, &MeasuredLengths::default(), Some(21_000.0)).unwrap();
    let p = s.params;
    assert!((p.thigh_length_m - 0.245 * 1.80).abs() < 1e-12);
    assert!((s.anatomical_shank_m - 0.246 * 1.80).abs() < 1e-12);
    assert!((p.rest_length_m - 0.530 * 1.80).abs() < 1e-12);
    assert!((p.thigh_length_m + p.shank_length_m - p.rest_length_m).abs() < 1e-15);
    assert!((p.fall_height_m - 0.6 * p.rest_length_m).abs() < 1e-15);
    assert_eq!(p.stiffness_n_m, 21_000.0);
    assert_eq!(s.stiffness_source, "estimated");
    assert_eq!(s.length_sources, ["winter_2009"; 3]);
    assert!(p.swap_is_exact(1e-12));
    // thigh and shank measured, leg not: leg = thigh + shank + ankle height (0.039 H)
    let m = MeasuredLengths {
        thigh_m: Some(0.43),
        shank_m: Some(0.42),
        leg_m: None,
    };
    let p = scale(75.0, 1.80, &m, None).unwrap().params;
    assert!((p.rest_length_m - (0.85 + 0.039 * 1.80)).abs() < 1e-12);
    // the fallback reproduces Table 1's model: 80 kg, 1 m → 20 kN/m
    assert_eq!(fallback_stiffness_n_m(80.0, 1.0), 20_000.0);
}

#[test]
fn the_sample_subject_s01_scales_with_its_measured_lengths() {
    // sample_data/sessions/S01/session.toml: 58 kg, 1.65 m, thigh 0.404, shank 0.406, leg 0.875
    let m = MeasuredLengths {
        thigh_m: Some(0.404),
        shank_m: Some(0.406),
        leg_m: Some(0.875),
    };
    let s = scale(58.0, 1.65, &m, None).unwrap();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sessions/S01");
    let session = gaitlab_ingest::session::load_session(&dir).unwrap();
    assert_eq!(scale_subject(&session.config.subject, None).unwrap(), s);
    assert!(s.params.swap_is_exact(1e-12));
    assert!((s.params.total_mass() - 58.0).abs() < 1e-12);
    assert!((s.params.shank_length_m - 0.471).abs() < 1e-12);
}

#[test]
fn implausible_subjects_are_errors_naming_the_value() {
    let none = MeasuredLengths::default();
    for (m, h) in [
        (0.0, 1.7),
        (f64::NAN, 1.7),
        (70.0, 0.3),
        (70.0, f64::INFINITY),
    ] {
        assert!(scale(m, h, &none, None).is_err());
    }
    let short = MeasuredLengths {
        thigh_m: Some(0.5),
        leg_m: Some(0.52),
        ..Default::default()
    };
    let e = scale(70.0, 1.7, &short, None).unwrap_err().to_string();
    assert!(e.contains("leg_m") && e.contains("0.52"), "{e}");
    assert!(scale(70.0, 1.7, &none, Some(-5.0)).is_err());
}

/// A point mass on a massless linear spring leg, pinned at the origin: RK4 from touchdown at
/// rest length until the leg is back at rest length (lift-off).
fn slip_stance(k: f64, mass: f64, l0: f64, angle: f64, v: [f64; 2]) -> Stance {
    let g = 9.81;
    let acc = |p: [f64; 2]| {
        let l = p[0].hypot(p[1]);
        let f = k * (l0 - l) / l;
        [f * p[0] / mass, f * p[1] / mass - g]
    };
    let mut x = [-l0 * angle.sin(), l0 * angle.cos(), v[0], v[1]];
    let dt = 1e-4;
    let mut s = Stance::default();
    for i in 0..20_000 {
        let l = x[0].hypot(x[1]);
        if i > 10 && l >= l0 {
            break;
        }
        let f = k * (l0 - l).max(0.0) / l;
        s.t_s.push(i as f64 * dt);
        s.hip_m.push([x[0], x[1]]);
        s.cop_m.push([0.0, 0.0]);
        s.grf_n.push([f * x[0], f * x[1]]);
        let d = |y: [f64; 4]| {
            let a = acc([y[0], y[1]]);
            [y[2], y[3], a[0], a[1]]
        };
        let add = |y: [f64; 4], k: [f64; 4], h: f64| {
            [
                y[0] + h * k[0],
                y[1] + h * k[1],
                y[2] + h * k[2],
                y[3] + h * k[3],
            ]
        };
        let k1 = d(x);
        let k2 = d(add(x, k1, dt / 2.0));
        let k3 = d(add(x, k2, dt / 2.0));
        let k4 = d(add(x, k3, dt));
        for j in 0..4 {
            x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
    }
    s
}

#[test]
fn stiffness_of_a_synthetic_slip_stance_is_recovered() {
    // 70 kg on an 18 kN/m, 0.95 m spring leg landing 0.3 rad ahead at 1.1 m/s forward, 0.2 m/s
    // down: the force along the leg over its compression is k at every sample, so the estimate
    // is k to rounding.
    let a = slip_stance(18_000.0, 70.0, 0.95, 0.3, [1.1, -0.2]);
    assert!(a.t_s.len() > 500, "{}", a.t_s.len());
    let k = stance_stiffness(&a, None).unwrap();
    assert!((k / 18_000.0 - 1.0).abs() < 1e-9, "{k}");
    // the median of three stances (18, 24, 30 kN/m); a stance without data is rejected
    let b = slip_stance(24_000.0, 70.0, 0.95, 0.25, [1.0, -0.1]);
    let c = slip_stance(30_000.0, 70.0, 0.95, 0.25, [1.0, -0.1]);
    let e = estimate_stiffness(&[a, b, c, Stance::default()], None).unwrap();
    assert!((e.stiffness_n_m / 24_000.0 - 1.0).abs() < 1e-9, "{e:?}");
    assert_eq!((e.per_stance_n_m.len(), e.rejected), (3, 1));
    assert!(estimate_stiffness(&[Stance::default()], None).is_none());
}

#[test]
fn stiffness_of_the_simulated_biped_is_recovered_from_its_samples() {
    // The thesis model (G3, Table 1's k = 20 kN/m, a massive SLIP leg): the unassisted leg's
    // stance from its samples — hip, toe = hip − r (sin φ, cos φ), GRF. The spring force is
    // along the leg and the leg lands at l0, so the estimate is k to the samples' rounding.
    let dy = Dynamics::new(BipedParams::default());
    let ctrl = Controller::Coordination(Coordination::reference());
    let opts = RunOptions {
        sample_period_s: 0.001,
        steps: 2,
        ..RunOptions::prototype()
    };
    let r = Simulator::new(&dy, &ctrl, opts).run(&Coordination::REFERENCE_SECTION);
    assert!(r.failure.is_none());
    // the unassisted leg is in stance from the start (AS) through DS1 and DS2 after US: take
    // the samples until the unassisted swing starts
    let mut st = stance_of(
        r.samples.iter().take_while(|s| s.phase != PhaseName::US),
        false,
    );
    // this stance starts at AL (mid-stance of the U leg), so the leg length at its first
    // sample is not l0: prepend the touchdown state (r = l0, foot at the same toe)
    let toe = st.cop_m[0];
    st.t_s.insert(0, st.t_s[0]);
    st.hip_m.insert(0, [toe[0], toe[1] + 1.0]);
    st.cop_m.insert(0, toe);
    st.grf_n.insert(0, [0.0, 0.0]);
    let k = stance_stiffness(&st, None).unwrap();
    assert!((k / 20_000.0 - 1.0).abs() < 1e-6, "{k}");
}

#[test]
fn stiffness_from_the_sample_session_s01() {
    use gaitlab_analysis::pipeline::{AnalysisSettings, analyse_trial};
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sessions/S01");
    let session = gaitlab_ingest::session::load_session(&dir).unwrap();
    let cfg = &session.config.trials[0];
    let trial = gaitlab_ingest::read::read_trial(&session, cfg).unwrap();
    let a = analyse_trial(
        &trial,
        cfg,
        &session.config.subject,
        &session.config.lab,
        &AnalysisSettings::default(),
    )
    .unwrap();
    for side in gaitlab_ingest::trial::Side::BOTH {
        let st = stances_from_trial(&trial, &session.config.lab, &a, side);
        let used = a.strides.iter().filter(|x| x.side == side).count();
        assert_eq!(st.len(), used);
        assert!(
            st.iter().all(|s| s.t_s.len() > 500),
            "a stance at 2 kHz lasts > 0.25 s"
        );
        eprintln!("{side:?}: {:?}", estimate_stiffness(&st, None));
    }
    // The synthetic subject's hip and forces do not come from a spring (docs/sample-data.md),
    // so there is no true k: the estimate is only checked to be a walking leg's (measured:
    // 7.5 kN/m, the left side's 11 stances; no right stance has ≥ 5 mm of hip-CoP
    // compression at its force peak) and used in place of the fallback
    // (20 kN/m · 58/80 / 0.875 m = 16.6 kN/m).
    let e = trial_stiffness(&trial, &session.config.lab, &a, None).unwrap();
    assert!((5_000.0..=60_000.0).contains(&e.stiffness_n_m), "{e:?}");
    // Against the standing leg length (as `gaitlab fit` estimates it) every stance of both
    // sides compresses (measured: 23 stances, 16.1–18.9 kN/m, median 17.0 kN/m, near the
    // fallback's 16.6: the touchdown length above misses the compression at the heel strike).
    let l0 = scale_subject(&session.config.subject, None)
        .unwrap()
        .params
        .rest_length_m;
    let e = trial_stiffness(&trial, &session.config.lab, &a, Some(l0)).unwrap();
    assert_eq!(e.rejected, 0);
    assert!((15_000.0..=20_000.0).contains(&e.stiffness_n_m), "{e:?}");
    let s = scale_subject(&session.config.subject, Some(e.stiffness_n_m)).unwrap();
    assert_eq!(s.stiffness_source, "estimated");
}

#[test]
fn stiffness_of_a_leg_landing_compressed_needs_the_rest_length() {
    // The round trip's generator (a compliant-touchdown gait whose assisted leg lands with
    // the knee bent, the thesis's map Γ: its spring starts compressed): the assisted leg's
    // stance from its samples, AI → AL (DS1, US, DS2).
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/fit/w70_gait.json");
    let g = crate::gait::Gait::load(&path).unwrap();
    let dy = Dynamics::new(g.model);
    let ctrl = g.coordination_controller();
    let opts = RunOptions {
        sample_period_s: 0.0005,
        steps: 2,
        ..g.run_options()
    };
    let r = Simulator::new(&dy, &ctrl, opts).run(&g.fixed_point);
    assert!(r.failure.is_none());
    let st = stance_of(
        r.samples
            .iter()
            .skip_while(|s| s.phase == PhaseName::AS)
            .take_while(|s| s.phase != PhaseName::AS),
        true,
    );
    let k = g.model.stiffness_n_m;
    // against l0 the estimate is the spring's k (to the samples' rounding, as above)
    let exact = stance_stiffness(&st, Some(g.model.rest_length_m)).unwrap();
    assert!((exact / k - 1.0).abs() < 1e-6, "{exact} vs {k}");
    // against the touchdown length it overestimates: the landing compression is missed
    let biased = stance_stiffness(&st, None).unwrap();
    assert!(biased / k - 1.0 > 0.05, "{biased} vs {k}");
}

/// A leg's stance from simulated samples: hip, its point foot hip − r (sin φ, cos φ) as the
/// CoP, its GRF (the assisted leg in stance is the SLIP at φ_thigh, r_assisted).
fn stance_of<'a>(
    samples: impl Iterator<Item = &'a crate::biped::Sample>,
    assisted: bool,
) -> Stance {
    let mut st = Stance::default();
    for s in samples {
        let (r, phi, grf) = if assisted {
            (
                s.r_assisted_m,
                s.phi_thigh_rad,
                [s.grf_assisted_x_n, s.grf_assisted_y_n],
            )
        } else {
            (
                s.r_unassisted_m,
                s.phi_unassisted_rad,
                [s.grf_unassisted_x_n, s.grf_unassisted_y_n],
            )
        };
        st.t_s.push(s.t_s);
        st.hip_m.push([s.x_hip_m, s.y_hip_m]);
        st.cop_m
            .push([s.x_hip_m - r * phi.sin(), s.y_hip_m - r * phi.cos()]);
        st.grf_n.push(grf);
    }
    st
}
