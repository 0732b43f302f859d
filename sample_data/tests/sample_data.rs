//! The bundled sample data: deterministic, reproducing the committed sessions, and physically
//! consistent when read back through gaitlab-ingest's readers (not only in memory).
//!
//! Tolerances, and why:
//! * vertical impulse per stride vs m·g·T: 1 % (the bound). The generator balances it
//!   exactly; what remains is plate noise (2 N rms → ≈ 0.05 N·s per stride, < 0.01 %), the
//!   trapezoid on 0.5 ms samples, and the 0.01 N quantisation.
//! * net AP impulse per stride at steady speed: 2 % of that stride's propulsive impulse (the
//!   issue's bound); the generator makes it zero up to the same noise.
//! * force peaks: the bands of the issue / biomech-anchors §5, measured on the read-back signal
//!   after a 40-sample (20 ms) moving average, which removes the 50 Hz hum exactly and the noise
//!   to ≈ 0.3 N.

use gaitlab_ingest::forceplate::lab_wrench;
use gaitlab_ingest::session::{Session, load_session};
use gaitlab_ingest::trial::{Side, Trial};
use gaitlab_sample_data::gait::{G, PLATE_RATE_HZ};
use gaitlab_sample_data::signals::{PLATE_NOISE_N, PLATE_OFFSETS, belt_of};
use gaitlab_sample_data::{Synthesis, TrialKind, generate_all, subjects, synthesize};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// One generation shared by the tests of this binary (generating takes a few seconds).
fn generated() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("sample-data-a");
        if dir.exists() {
            std::fs::remove_dir_all(&dir).unwrap();
        }
        generate_all(&dir).unwrap();
        dir
    })
}

fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p)
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_path_buf())
            }
        }
    }
    out.sort();
    out
}

#[test]
fn two_generations_are_byte_identical_and_match_the_committed_sessions() {
    let a = generated();
    let b = Path::new(env!("CARGO_TARGET_TMPDIR")).join("sample-data-b");
    if b.exists() {
        std::fs::remove_dir_all(&b).unwrap();
    }
    let written = generate_all(&b).unwrap();
    let files = files_under(a);
    assert_eq!(files, files_under(&b));
    assert_eq!(
        written.len(),
        files.len(),
        "generate_all reports every file it wrote"
    );
    assert!(
        files
            .iter()
            .all(|f| !f.to_string_lossy().contains(".partial")),
        "no temporary folder left"
    );
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("sessions");
    for f in &files {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(x == y, "{} differs between two generations", f.display());
        let c = std::fs::read(committed.join(f)).unwrap_or_else(|e| {
            panic!("committed sample_data/sessions/{} missing ({e}); regenerate with `gaitlab sample-data`", f.display())
        });
        assert!(
            c == x,
            "sample_data/sessions/{} differs from what the generator writes now",
            f.display()
        );
    }
    // Regenerating over an existing folder replaces it atomically, leaving no side folders.
    generate_all(&b).unwrap();
    assert_eq!(files, files_under(&b));
}

#[test]
fn the_committed_size_stays_small() {
    let total: u64 = files_under(generated())
        .iter()
        .map(|f| std::fs::metadata(generated().join(f)).unwrap().len())
        .sum();
    assert!(total < 25_000_000, "sample sessions take {total} bytes");
}

/// Per subject: the loaded session and, per trial, the in-memory synthesis and the trial read
/// back from the files.
type ReadBack = Vec<(Session, Vec<(Synthesis, Trial)>)>;

/// Every trial of every subject, read back through the session loader and ingest's readers.
fn read_back() -> &'static ReadBack {
    static DATA: OnceLock<ReadBack> = OnceLock::new();
    DATA.get_or_init(|| {
        subjects()
            .iter()
            .map(|s| {
                let session = load_session(&generated().join(s.id)).unwrap();
                let trials = TrialKind::ALL
                    .iter()
                    .map(|&k| {
                        let cfg = session
                            .config
                            .trials
                            .iter()
                            .find(|t| t.name == k.name())
                            .unwrap();
                        let trial = gaitlab_ingest::read::read_trial(&session, cfg).unwrap();
                        (synthesize(s, k).unwrap(), trial)
                    })
                    .collect();
                (session, trials)
            })
            .collect()
    })
}

/// Lab-frame GRF per plate from the read-back raw channels, planted offsets removed.
fn grf(trial: &Trial) -> Vec<Vec<[f64; 3]>> {
    trial
        .plates
        .iter()
        .enumerate()
        .map(|(p, plate)| {
            let mut plate = plate.clone();
            let c = &mut plate.channels;
            for (j, ch) in [
                &mut c.fx_n,
                &mut c.fy_n,
                &mut c.fz_n,
                &mut c.mx_nm,
                &mut c.my_nm,
                &mut c.mz_nm,
            ]
            .into_iter()
            .enumerate()
            {
                ch.iter_mut().for_each(|x| *x -= PLATE_OFFSETS[p][j]);
            }
            lab_wrench(&plate, 20.0)
                .unwrap()
                .iter()
                .map(|w| w.grf_n)
                .collect()
        })
        .collect()
}

/// Trapezoid integral of component `c` of the summed plates over [t0, t1] (sample-exact ends
/// by linear interpolation).
fn impulse(grfs: &[Vec<[f64; 3]>], c: usize, t0: f64, t1: f64) -> f64 {
    let f = |k: usize| grfs.iter().map(|g| g[k][c]).sum::<f64>();
    let at = |t: f64| {
        let x = t * PLATE_RATE_HZ;
        let k = x.floor() as usize;
        f(k) + (x - k as f64) * (f(k + 1) - f(k))
    };
    let (k0, k1) = (
        (t0 * PLATE_RATE_HZ).ceil() as usize,
        (t1 * PLATE_RATE_HZ).floor() as usize,
    );
    let dt = 1.0 / PLATE_RATE_HZ;
    let mut sum = 0.5 * (at(t0) + f(k0)) * (k0 as f64 * dt - t0)
        + 0.5 * (f(k1) + at(t1)) * (t1 - k1 as f64 * dt);
    for k in k0..k1 {
        sum += 0.5 * (f(k) + f(k + 1)) * dt;
    }
    sum
}

#[test]
fn sessions_load_and_every_trial_reads_back() {
    for (session, trials) in read_back() {
        for (syn, trial) in trials {
            assert_eq!(trial.plates.len(), 2, "{}", session.dir.display());
            let n = syn.trial.plates[0].channels.len();
            assert_eq!(trial.plates[0].channels.len(), n);
            let m = trial.markers.as_ref().unwrap();
            assert_eq!(m.frames(), n / 20);
            assert_eq!(m.labels.len(), 12);
            // The plates lie under the belts: plate 1 left (z < 0), plate 2 right.
            for (plate, side) in trial.plates.iter().zip([Side::Left, Side::Right]) {
                assert!(plate.corners_m.iter().all(|c| belt_of(c[2]) == side));
                assert_eq!(plate.time.rate_hz, PLATE_RATE_HZ);
            }
        }
    }
}

#[test]
fn vertical_impulse_per_stride_is_body_weight_times_stride_time() {
    for (session, trials) in read_back() {
        let m = session.config.subject.body_mass_kg;
        for (syn, trial) in trials {
            let g = grf(trial);
            for s in &syn.strides {
                let want = m * G * (s.end_s - s.start_s);
                let got = impulse(&g, 1, s.start_s, s.end_s);
                assert!(
                    ((got - want) / want).abs() < 0.01,
                    "{} {} {} stride at {:.3} s: ∫Fy = {got:.2} N·s, m·g·T = {want:.2}",
                    session.config.subject.id,
                    syn.truth.name,
                    s.side,
                    s.start_s
                );
            }
        }
    }
}

#[test]
fn ap_impulse_balances_at_steady_speed_and_is_positive_while_the_pa_belt_accelerates() {
    for (session, trials) in read_back() {
        for (syn, trial) in trials {
            let g = grf(trial);
            let plan = &syn.walker.dynamics.plan;
            if plan.kind != TrialKind::PushoffAdaptive {
                for s in &syn.strides {
                    let net = impulse(&g, 0, s.start_s, s.end_s);
                    assert!(
                        net.abs() < 0.02 * s.propulsive_impulse_n_s,
                        "{} {}: stride at {:.2} s has net AP impulse {net:.3} N·s vs propulsion {:.2}",
                        session.config.subject.id,
                        syn.truth.name,
                        s.start_s,
                        s.propulsive_impulse_n_s
                    );
                }
            } else {
                // Over the whole belt acceleration the subject gains on the belt: m·Δu > 0.
                let (t1, t2) = (plan.belt.t1_s, plan.belt.t2_s);
                let strides: Vec<_> = syn
                    .strides
                    .iter()
                    .filter(|s| s.side == Side::Left && s.start_s >= t1 && s.end_s <= t2)
                    .collect();
                let (a, b) = (
                    strides.first().unwrap().start_s,
                    strides.last().unwrap().end_s,
                );
                let net = impulse(&g, 0, a, b);
                let m = session.config.subject.body_mass_kg;
                // Plate noise integrated over the window: 2 N rms on each plate's Fx.
                let sigma = PLATE_NOISE_N * (2.0 * (b - a) * PLATE_RATE_HZ).sqrt() / PLATE_RATE_HZ;
                assert!(
                    net > 4.0 * sigma,
                    "{}: net AP impulse over the PA acceleration {net:.3} N·s",
                    session.config.subject.id
                );
                // It is what the lab-frame CoM gained (to the generator's exactness).
                let dv = syn.walker.dynamics.com_vel_m_s[((b * PLATE_RATE_HZ).round() as i64
                    - syn.walker.dynamics.grid_start)
                    as usize][0]
                    - syn.walker.dynamics.com_vel_m_s[((a * PLATE_RATE_HZ).round() as i64
                        - syn.walker.dynamics.grid_start)
                        as usize][0];
                assert!(
                    (net - m * dv).abs() < 4.0 * sigma,
                    "net {net:.3} vs m·Δv {:.3} (σ {sigma:.3})",
                    m * dv
                );
            }
        }
    }
}

/// 40-sample moving average (20 ms: one mains period).
fn smooth(x: &[f64]) -> Vec<f64> {
    let w = 40;
    (0..x.len())
        .map(|k| {
            let (a, b) = (k.saturating_sub(w / 2), (k + w / 2).min(x.len()));
            x[a..b].iter().sum::<f64>() / (b - a) as f64
        })
        .collect()
}

#[test]
fn force_curves_have_healthy_shapes_in_body_weight_bands() {
    for (session, trials) in read_back() {
        let bw = session.config.subject.body_mass_kg * G;
        for (syn, trial) in trials {
            let g = grf(trial);
            let fy: Vec<Vec<f64>> = g
                .iter()
                .map(|p| smooth(&p.iter().map(|f| f[1]).collect::<Vec<_>>()))
                .collect();
            let fx: Vec<Vec<f64>> = g
                .iter()
                .map(|p| smooth(&p.iter().map(|f| f[0]).collect::<Vec<_>>()))
                .collect();
            let n = fy[0].len();
            let mut checked = 0;
            for c in &syn.contacts {
                let near_crossover = syn.contacts.iter().any(|o| {
                    o.crossover
                        && o.heel_strike_s < c.toe_off_s + 0.05
                        && o.toe_off_s > c.heel_strike_s - 0.05
                });
                let (k0, k1) = (
                    (c.heel_strike_s * PLATE_RATE_HZ) as usize + 1,
                    (c.toe_off_s * PLATE_RATE_HZ) as usize,
                );
                if c.heel_strike_s < 0.1 || k1 + 100 >= n || near_crossover {
                    continue;
                }
                let p = if c.side == Side::Left { 0 } else { 1 };
                let mid = (k0 + k1) / 2;
                let q = (k1 - k0) / 8;
                let peak1 = fy[p][k0..mid].iter().cloned().fold(f64::MIN, f64::max) / bw;
                let peak2 = fy[p][mid..k1].iter().cloned().fold(f64::MIN, f64::max) / bw;
                let valley = fy[p][mid - q..mid + q]
                    .iter()
                    .cloned()
                    .fold(f64::MAX, f64::min)
                    / bw;
                let brake = fx[p][k0..k1].iter().cloned().fold(f64::MAX, f64::min) / bw;
                let prop = fx[p][k0..k1].iter().cloned().fold(f64::MIN, f64::max) / bw;
                let what = format!(
                    "{} {} {} stance at {:.2} s",
                    session.config.subject.id, syn.truth.name, c.side, c.heel_strike_s
                );
                assert!(
                    (1.03..=1.32).contains(&peak1.max(peak2)),
                    "{what}: vertical peak {peak1:.3}/{peak2:.3} BW"
                );
                assert!(
                    (0.68..=0.87).contains(&valley) && valley < peak1.min(peak2) - 0.1,
                    "{what}: valley {valley:.3} BW"
                );
                assert!(
                    (-0.32..=-0.09).contains(&brake),
                    "{what}: braking peak {brake:.3} BW"
                );
                assert!(
                    (0.09..=0.32).contains(&prop),
                    "{what}: propulsion peak {prop:.3} BW"
                );
                checked += 1;
            }
            assert!(
                checked >= 16,
                "{} {}: only {checked} stances checked",
                session.config.subject.id,
                syn.truth.name
            );
        }
    }
}

#[test]
fn the_cross_over_lands_on_the_wrong_plate() {
    let mut found = 0;
    for (session, trials) in read_back() {
        for (syn, trial) in trials {
            let g = grf(trial);
            for c in syn.contacts.iter().filter(|c| c.crossover) {
                found += 1;
                let own = if c.side == Side::Left { 0 } else { 1 };
                // Single support of the crossing foot: after the other foot's toe-off, before its
                // next heel strike.
                let other: Vec<_> = syn.contacts.iter().filter(|o| o.side != c.side).collect();
                let off = other
                    .iter()
                    .map(|o| o.toe_off_s)
                    .filter(|&t| t > c.heel_strike_s)
                    .fold(f64::MAX, f64::min);
                let on = other
                    .iter()
                    .map(|o| o.heel_strike_s)
                    .filter(|&t| t > off)
                    .fold(f64::MAX, f64::min);
                let k = (((off + on) * 0.5) * PLATE_RATE_HZ) as usize;
                let bw = session.config.subject.body_mass_kg * G;
                assert!(
                    g[own][k][1].abs() < 20.0,
                    "own plate should be unloaded, reads {:.1} N",
                    g[own][k][1]
                );
                assert!(
                    g[1 - own][k][1] > 0.6 * bw,
                    "the other plate carries the crossing foot"
                );
                // In double support just after it lands, the other plate carries both feet.
                let ds = ((c.heel_strike_s + 0.03) * PLATE_RATE_HZ) as usize;
                let w = lab_wrench(&trial.plates[1 - own], 20.0).unwrap();
                assert!(g[1 - own][ds][1] > 0.9 * bw && w[k].cop_m[2].is_finite());
                // The crossing stance's strides (either side) are rejected in the truth.
                let rejected = syn.strides.iter().filter(|s| s.rejected).count();
                assert!(
                    rejected >= 2
                        && syn.truth.strides_rejected.left + syn.truth.strides_rejected.right
                            == rejected
                );
            }
        }
        let _ = session;
    }
    assert!(found >= 1, "at least one planted cross-over");
}

#[test]
fn marker_gaps_are_nan_and_nothing_else_is() {
    let mut long = 0;
    for (_, trials) in read_back() {
        for (syn, trial) in trials {
            let m = trial.markers.as_ref().unwrap();
            for (i, label) in m.labels.iter().enumerate() {
                let mut expected = vec![false; m.frames()];
                for g in syn.gaps.iter().filter(|g| &g.label == label) {
                    expected[g.start..g.start + g.frames]
                        .iter_mut()
                        .for_each(|e| *e = true);
                }
                for (j, p) in m.positions_m[i].iter().enumerate() {
                    assert_eq!(
                        p.iter().any(|x| x.is_nan()),
                        expected[j],
                        "{label} frame {j}"
                    );
                }
            }
            assert!(syn.gaps.iter().filter(|g| g.frames <= 10).count() >= 3);
            long += syn.gaps.iter().filter(|g| g.frames > 10).count();
        }
    }
    assert!(long >= 1);
}

#[test]
fn truth_events_cadence_and_stance_agree_with_the_noise_free_forces() {
    for s in subjects() {
        for k in TrialKind::ALL {
            let syn = synthesize(&s, k).unwrap();
            for c in &syn.contacts {
                let st = &syn.walker.dynamics.stances[c.stance];
                // The 20 N crossings bracket the loaded samples.
                assert!(
                    (st.fy(c.heel_strike_s) - 20.0).abs() < 1e-6
                        && (st.fy(c.toe_off_s) - 20.0).abs() < 1e-6
                );
                assert!(st.fy(c.heel_strike_s - 1e-4) < 20.0 && st.fy(c.toe_off_s + 1e-4) < 20.0);
            }
            for side in Side::BOTH {
                let used: Vec<_> = syn
                    .strides
                    .iter()
                    .filter(|x| x.side == side && !x.rejected)
                    .collect();
                let mean_t =
                    used.iter().map(|x| x.end_s - x.start_s).sum::<f64>() / used.len() as f64;
                assert!((syn.truth.cadence_steps_min.get(side) - 120.0 / mean_t).abs() < 1e-4);
                let stance = used
                    .iter()
                    .map(|x| {
                        100.0 * (syn.contacts[x.contact].toe_off_s - x.start_s)
                            / (x.end_s - x.start_s)
                    })
                    .sum::<f64>()
                    / used.len() as f64;
                assert!((syn.truth.stance_pct.get(side) - stance).abs() < 1e-4);
                let complete =
                    syn.truth.strides_used.get(side) + syn.truth.strides_rejected.get(side);
                assert!(
                    complete >= 10 && used.len() >= 8,
                    "{} {}: {complete} complete strides",
                    s.id,
                    k.name()
                );
                // Heel on the belt at heel strike; toe leaves it at toe-off.
                for x in &used {
                    let hs = syn.walker.foot(side, x.start_s);
                    assert!(
                        hs.heel[1].abs() < 1e-9,
                        "heel at the belt surface at heel strike"
                    );
                    let to = syn.contacts[x.contact].toe_off_s;
                    assert!(syn.walker.foot(side, to).toe[1].abs() < 1e-9);
                    assert!(syn.walker.foot(side, to + 0.05).toe[1] > 0.0);
                }
            }
        }
    }
}

#[test]
fn metrics_change_with_speed_as_in_healthy_adults() {
    for s in subjects() {
        let t: Vec<_> = TrialKind::ALL
            .iter()
            .map(|&k| synthesize(&s, k).unwrap().truth)
            .collect();
        let [base, pa, f20, f40, f60] = [&t[0], &t[1], &t[2], &t[3], &t[4]];
        for side in Side::BOTH {
            let rising = |f: &dyn Fn(&gaitlab_sample_data::TrialTruth) -> f64| {
                [base, f20, f40, f60].windows(2).all(|w| f(w[1]) > f(w[0]))
            };
            assert!(rising(&|x| x.speed_m_s));
            assert!(
                rising(&|x| x.cadence_steps_min.get(side)),
                "{} cadence",
                s.id
            );
            assert!(
                rising(&|x| x.step_length_m.get(side)),
                "{} step length",
                s.id
            );
            assert!(
                rising(&|x| -x.theta_f_deg.get(side)),
                "{} trailing-limb angle",
                s.id
            );
            assert!(rising(&|x| x.i_epo_bw_s.get(side)), "{} I_EPO", s.id);
            assert!(
                rising(&|x| -x.stance_pct.get(side)),
                "{} stance shortens",
                s.id
            );
            for x in [base, pa, f20, f40, f60] {
                assert!((55.0..=68.0).contains(&x.stance_pct.get(side)));
                assert!((90.0..=140.0).contains(&x.cadence_steps_min.get(side)));
                assert!(
                    (55.0..=85.0).contains(&x.peak_knee_flexion_deg.get(side)),
                    "{} knee",
                    s.id
                );
                assert!(x.theta_f_deg.get(side) < 0.0 && x.i_epo_n_s.get(side) > 0.0);
            }
        }
        // Baseline matches the subject's self-selected speed; PA is faster, and its push-off
        // side pushes harder than at Baseline.
        assert!((base.speed_m_s - s.self_selected_speed_m_s).abs() < 0.01);
        assert!(pa.speed_m_s > base.speed_m_s + 0.05);
        let p = s.pushoff_side;
        assert!(pa.propulsive_impulse_n_s.get(p) > 1.2 * base.propulsive_impulse_n_s.get(p));
        assert!(pa.propulsive_impulse_n_s.get(p) > 1.15 * pa.propulsive_impulse_n_s.get(p.other()));
    }
}

/// Rewrites the committed `sample_data/sessions/` (until `gaitlab sample-data` exists, run
/// `cargo test -p gaitlab-sample-data --test sample_data -- --ignored regenerate`). Every
/// regeneration adds bytes to git history: only after a deliberate generator change.
#[test]
#[ignore]
fn regenerate_committed_sessions() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("sessions");
    let written = generate_all(&dir).unwrap();
    assert!(!written.is_empty());
}

#[test]
fn the_linkage_stays_above_the_belt_and_the_com_oscillates_like_walking() {
    for s in subjects() {
        for k in TrialKind::ALL {
            let syn = synthesize(&s, k).unwrap();
            let w = &syn.walker;
            let d = &w.dynamics;
            let n = d.plan.plate_samples as i64;
            let ys: Vec<f64> = (0..n).map(|k| d.com_at(k)[1]).collect();
            let p2p = ys.iter().cloned().fold(f64::MIN, f64::max)
                - ys.iter().cloned().fold(f64::MAX, f64::min);
            assert!(
                (0.015..=0.055).contains(&p2p),
                "{} {}: CoM vertical excursion {p2p:.3} m",
                s.id,
                k.name()
            );
            for kk in (0..n).step_by(4) {
                let t = kk as f64 / PLATE_RATE_HZ;
                for side in Side::BOTH {
                    let f = w.foot(side, t);
                    assert!(
                        f.heel[1] > -1e-9 && f.toe[1] > -1e-9,
                        "{} {} {side} foot below the belt at {t:.3} s",
                        s.id,
                        k.name()
                    );
                    // Mid-swing (≥ 60 ms from any contact of this foot) the toe clears the belt.
                    let near = d.stances.iter().any(|st| {
                        st.side == side && t > st.contact_s - 0.06 && t < st.end_s() + 0.06
                    });
                    if !near {
                        assert!(
                            f.toe[1] > 0.008,
                            "{} {} {side}: toe clearance {:.4} m at {t:.3} s",
                            s.id,
                            k.name(),
                            f.toe[1]
                        );
                    }
                    let leg = w.leg(side, t);
                    let knee = leg.knee_flexion_deg();
                    assert!((3.9..=90.0).contains(&knee), "knee {knee:.1}° at {t:.3} s");
                }
            }
            // The CoP stays under the foot and on the plate of the belt it is on.
            for st in d
                .stances
                .iter()
                .filter(|st| st.contact_s > 0.0 && st.end_s() < d.plan.duration_s())
            {
                for q in 1..20 {
                    let t = st.contact_s + st.duration_s * q as f64 / 20.0;
                    let cop = w.cop(st, t);
                    let f = w.foot(st.side, t);
                    assert!(
                        cop[0] >= f.heel[0].min(f.toe[0]) - 1e-9
                            && cop[0] <= f.heel[0].max(f.toe[0]) + 1e-9
                    );
                    assert!(cop[0].abs() < 0.85 && cop[2].abs() > 0.02 && cop[2].abs() < 0.52);
                    assert_eq!(belt_of(cop[2]) == st.side, !st.crossover);
                }
            }
        }
    }
}
