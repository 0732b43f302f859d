//! Development probe (docs/RESULTS.md, "A compliant biped grown from the D-SLIP walker"): the
//! D-SLIP fixed point at env K [N/m], ALPHA [deg], E [J] → coordination patterns that land each
//! swing leg straight at the D-SLIP's touchdown angle (knee flexion FLEX [rad] mid-swing) →
//! the compliant-touchdown biped (RIGID=1: the thesis's impact) with Table 1's leg masses and
//! inertias scaled by μ (the hip mass keeps the total at 80 kg), continued from μ = MU0 to 1 in
//! N steps. Without TARGET each μ is solved by the plain fixed-point Newton; with TARGET [m/s]
//! by an augmented Newton whose fifth unknown is an offset δ of both hip rows' landing value
//! and fifth equation the mean speed. PROBE=1 prints one return map, its spectrum and the steps
//! from the D-SLIP's liftoff state; DEBUG=1 does so where the augmented Newton stalls.
//! Gaits are written to /tmp/slip_mu*.json and /tmp/slip_v_mu*.json.
use gaitlab_fit::biped::{BipedParams, RunOptions, TouchdownModel};
use gaitlab_fit::control::{Coordination, Gains, SwingPattern};
use gaitlab_fit::dslip::{Dslip, DslipParams};
use gaitlab_fit::gait::solve_gait;
use gaitlab_fit::poincare::{NewtonOptions, fixed_point};

fn env(k: &str, d: f64) -> f64 {
    std::env::var(k).map_or(d, |v| v.parse().unwrap())
}

fn model(mu: f64) -> BipedParams {
    let m = 4.0 * mu;
    BipedParams {
        hip_mass_kg: 80.0 - 4.0 * m,
        thigh_mass_kg: m,
        shank_mass_kg: m,
        thigh_inertia_kg_m2: m * 0.25 / 12.0,
        shank_inertia_kg_m2: m * 0.25 / 12.0,
        slip_mass_kg: 2.0 * m,
        slip_inertia_kg_m2: 2.0 * m / 12.0,
        touchdown: if std::env::var_os("RIGID").is_some() {
            TouchdownModel::Rigid
        } else {
            TouchdownModel::Compliant
        },
        ..BipedParams::default()
    }
}

/// One line: spectrum, metrics, peak torques, GRF humps.
fn describe(g: &gaitlab_fit::gait::Gait) -> String {
    let m = &g.metrics;
    let u = &m.peak_torque;
    format!(
        "rho {:.4} eig {:.4?} x {:.4?} speed {:.4} step {:.4}/{:.4} cad {:.2} stance {:.1} hip {:.1} knee {:.1} u [{:.0}, {:.0}, {:.0}] humps {}/{}",
        g.spectral_radius,
        g.eigenvalues,
        g.fixed_point,
        m.speed_m_s,
        m.step_length_assisted_m,
        m.step_length_unassisted_m,
        m.cadence_steps_min,
        m.stance_pct,
        m.peak_hip_deg,
        m.peak_knee_deg,
        u.hip_assisted_nm,
        u.knee_assisted_nm,
        u.hip_unassisted_nm,
        m.vertical_grf_peaks_assisted,
        m.vertical_grf_peaks_unassisted
    )
}

fn main() {
    let (k, alpha, e) = (env("K", 20000.0), env("ALPHA", 69.0), env("E", 840.0));
    let w = Dslip::new(DslipParams::anchors(k, alpha));
    let mut map = |x: &[f64]| w.map_fixed_energy(e, x);
    let fp = fixed_point(&mut map, &[env("Y0", 0.99), 0.0], &NewtonOptions::default()).unwrap();
    let vx = w.params.vx_at_vlo(e, fp.x[0], fp.x[1]).unwrap();
    let st = w.step(&[fp.x[0], vx, fp.x[1]]).unwrap();
    let speed = st.step_length / st.step_time;
    println!(
        "dslip: step {:.4} time {:.4} speed {:.4} lo {:?} td {:?}",
        st.step_length, st.step_time, speed, st.liftoff, st.touchdown
    );
    let lo = st.liftoff;
    let td = st.touchdown;
    let phi_lo = lo[0].atan2(lo[1]); // stance (front) leg at liftoff of the rear one
    let theta_f = td[0].atan2(td[1]) + env("DTHF", 0.0); // stance leg at the next touchdown
    let phi_land = -(std::f64::consts::FRAC_PI_2 - alpha.to_radians());
    let rear = lo[0] + st.step_length; // hip relative to the rear foot
    let phi_rear = rear.atan2(lo[1]);
    let end = phi_land - theta_f;
    let start = phi_rear - phi_lo;
    let mid = |f: f64| start + f * (end - start);
    let flex = env("FLEX", 1.0);
    let hf: Vec<f64> = std::env::var("HIPF").map_or(vec![0.5, 0.9, 1.0], |v| {
        v.split(',').map(|x| x.parse().unwrap()).collect()
    });
    let hip = vec![start, start, mid(hf[0]), mid(hf[1]), mid(hf[2]), end];
    let list = |k: &str, d: Vec<f64>| -> Vec<f64> {
        std::env::var(k).map_or(d, |v| v.split(',').map(|x| x.parse().unwrap()).collect())
    };
    let knee = list("KNEE", vec![flex, flex, 0.0]);
    let knee2 = list("KNEE2", knee.clone());
    let knee_at = |t: f64| -> Vec<f64> {
        let k: Vec<f64> = (0..3).map(|i| knee[i] + t * (knee2[i] - knee[i])).collect();
        vec![0.0, 0.0, k[0], k[1], k[2], 0.0]
    };
    let coordination = Coordination {
        assisted: SwingPattern {
            coefficients: vec![hip.clone(), knee_at(0.0)],
            theta_start_rad: phi_lo,
            theta_end_rad: theta_f,
            match_start: true,
        },
        unassisted: SwingPattern {
            coefficients: vec![hip],
            theta_start_rad: phi_lo,
            theta_end_rad: theta_f,
            match_start: true,
        },
        gains: Gains::default(),
        torque_limit_nm: None,
    };
    println!("theta {phi_lo:.4} → {theta_f:.4}, hip {start:.4} → {end:.4}");
    let opts = RunOptions {
        contact_checks: std::env::var_os("CHECKS").is_some(),
        ..RunOptions::default()
    };
    if std::env::var_os("PROBE").is_some() {
        probe_map(model(env("MU0", 0.02)), &coordination, &lo, opts);
        return;
    }
    if let Ok(v) = std::env::var("TARGET") {
        let v: f64 = v.parse().unwrap();
        let mut z: [f64; 5] = match std::env::var("ZFROM") {
            Ok(f) => serde_json::from_str(&std::fs::read_to_string(f).unwrap()).unwrap(),
            Err(_) => [lo[0], lo[1], lo[2], lo[3], 0.0],
        };
        let n = env("N", 10.0) as usize;
        let (mu0, mu1) = (env("MU0", 0.02), env("MU1", 1.0));
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let mu = mu0 + (mu1 - mu0) * t;
            let mut coordination = coordination.clone();
            coordination.assisted.coefficients[1] = knee_at(t);
            match augmented_newton(model(mu), &coordination, &mut z, v, opts) {
                Ok(res) => {
                    std::fs::write("/tmp/slip_z.json", serde_json::to_string(&z).unwrap()).unwrap();
                    let mut c = coordination.clone();
                    shift(&mut c, z[4]);
                    let x = [z[0], z[1], z[2], z[3]];
                    match solve_gait(model(mu), &c, &x, opts, &NewtonOptions::default()) {
                        Ok(g) => {
                            println!("mu {mu:.3} d {:.4} res {res:.1e} {}", z[4], describe(&g));
                            std::fs::write(format!("/tmp/slip_v_mu{i}.json"), g.to_json()).unwrap();
                        }
                        Err(e) => println!("mu {mu:.3} d {:.4} gait fail {e}", z[4]),
                    }
                }
                Err(e) => {
                    println!("mu {mu:.3} fail {e}");
                    break;
                }
            }
        }
        return;
    }
    let mut x = lo;
    let n = env("N", 10.0) as usize;
    let mu0 = env("MU0", 0.02);
    for i in 0..=n {
        let mu = mu0 + (1.0 - mu0) * i as f64 / n as f64;
        match solve_gait(
            model(mu),
            &coordination,
            &x,
            opts,
            &NewtonOptions::default(),
        ) {
            Ok(g) => {
                println!(
                    "mu {mu:.3} res {:.1e} {}",
                    g.fixed_point_residual,
                    describe(&g)
                );
                x = g.fixed_point;
                std::fs::write(format!("/tmp/slip_mu{i}.json"), g.to_json()).unwrap();
            }
            Err(err) => {
                println!("mu {mu:.3} fail {err}");
                break;
            }
        }
    }
}

#[allow(dead_code)]
pub fn probe_map(p: BipedParams, c: &Coordination, x: &[f64; 4], opts: RunOptions) {
    use gaitlab_fit::biped::{Dynamics, Simulator};
    use gaitlab_fit::control::Controller;
    let dy = Dynamics::new(p);
    let ctrl = Controller::Coordination(c.clone());
    let sim = Simulator::new(&dy, &ctrl, RunOptions { steps: 2, ..opts });
    let r = sim.return_map(x);
    println!("P(x) = {r:?}");
    let mut m = |s: &[f64]| sim.return_map(s);
    if let Ok(j) = gaitlab_fit::poincare::jacobian(&mut m, x, &NewtonOptions::default()) {
        println!("eig {:?}", gaitlab_fit::poincare::spectrum(&j));
    }
    let r = Simulator::new(
        &dy,
        &ctrl,
        RunOptions {
            steps: 2,
            sample_period_s: 0.001,
            ..opts
        },
    )
    .run(x);
    for s in &r.steps {
        println!("{s:?}");
    }
}

fn shift(c: &mut Coordination, d: f64) {
    for row in [
        &mut c.assisted.coefficients[0],
        &mut c.unassisted.coefficients[0],
    ] {
        row[4] += d;
        row[5] += d;
    }
}

/// Residual (P(x) − x, speed − v) of (x, δ), δ the landing-angle offset of both hip rows.
fn residual(
    p: BipedParams,
    c0: &Coordination,
    z: &[f64; 5],
    v: f64,
    opts: RunOptions,
) -> Result<[f64; 5], String> {
    use gaitlab_fit::biped::{Dynamics, Simulator};
    use gaitlab_fit::control::Controller;
    let mut c = c0.clone();
    shift(&mut c, z[4]);
    let dy = Dynamics::new(p);
    let ctrl = Controller::Coordination(c);
    let r =
        Simulator::new(&dy, &ctrl, RunOptions { steps: 2, ..opts }).run(&[z[0], z[1], z[2], z[3]]);
    if let Some(f) = r.failure {
        return Err(f.to_string());
    }
    let end = r.sections.last().ok_or("no section")?;
    let t: f64 = r.steps.iter().map(|s| s.step_time_s).sum();
    let d: f64 = r.steps.iter().map(|s| s.step_length_m).sum();
    Ok([
        end[0] - z[0],
        end[1] - z[1],
        end[2] - z[2],
        end[3] - z[3],
        d / t - v,
    ])
}

fn augmented_newton(
    p: BipedParams,
    c: &Coordination,
    z: &mut [f64; 5],
    v: f64,
    opts: RunOptions,
) -> Result<f64, String> {
    use nalgebra::{SMatrix, SVector};
    let norm = |r: &[f64; 5]| r.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut r = residual(p, c, z, v, opts)?;
    for _ in 0..40 {
        if norm(&r) < 1e-11 {
            return Ok(norm(&r));
        }
        let mut j = SMatrix::<f64, 5, 5>::zeros();
        for k in 0..5 {
            let h = 1e-6 * z[k].abs().max(0.1);
            let mut zp = *z;
            zp[k] += h;
            let mut zm = *z;
            zm[k] -= h;
            let (rp, rm) = (residual(p, c, &zp, v, opts)?, residual(p, c, &zm, v, opts)?);
            for i in 0..5 {
                j[(i, k)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        let dz = j
            .lu()
            .solve(&-SVector::<f64, 5>::from_column_slice(&r))
            .ok_or("singular")?;
        let mut a = 1.0;
        loop {
            let mut zn = *z;
            for k in 0..5 {
                zn[k] += a * dz[k];
            }
            if let Ok(rn) = residual(p, c, &zn, v, opts)
                && norm(&rn) < norm(&r)
            {
                *z = zn;
                r = rn;
                break;
            }
            a *= 0.5;
            if a < 1e-4 {
                if std::env::var_os("DEBUG").is_some() {
                    let mut c2 = c.clone();
                    shift(&mut c2, z[4]);
                    probe_map(p, &c2, &[z[0], z[1], z[2], z[3]], opts);
                }
                return Err(format!("stalled at {:.2e} r {r:?}", norm(&r)));
            }
        }
    }
    Err(format!("no convergence {:.2e}", norm(&r)))
}
