//! Model fit (issue #3 step 3, docs/subject-fit.md "Model fit"): the subject's scaled model
//! made to walk the subject's Baseline — the gait design's SQP with the subject's speed and
//! step length as equalities, the measured coordination curves and stance as a weighted least
//! squares ([`Tracking`]) plus a weighted torque cost, subject to every design constraint and
//! stability.
//!
//! The start: a stable gait of the library ([`LIBRARY`], gaits of docs/results) mapped to the
//! subject by dynamic similarity (lengths × L, masses × M, time × √L: the same gait in
//! Froude-scaled units, exact for a geometrically similar model) and continued in the model's
//! parameters from that similar model to the subject's ([`continue_to_model`]); then, where the
//! subject walks faster or with longer steps than the start, a speed and step-length
//! continuation without the stability bound (an unstable orbit's design is better conditioned
//! in the reduced space, `gait::nested`), then the design at the subject's targets with it,
//! and last the same from there with the curves over the gait cycle (hip and knee flexion,
//! vertical and AP GRF) added to the least squares ([`CycleTracking`]).

use crate::biped::{BipedParams, RunResult, Sample};
use crate::control::{Coordination, Gains};
use crate::gait::design::{
    ACCEPT_VIOLATION, ConstraintRow, DesignError, DesignOutcome, DesignSettings, GaitDesign,
    StabilityMeasure, Tracking, decode, design, encode, polish_run_options,
};
use crate::gait::{Gait, SolveError, evaluate_frozen, solve_gait, solve_gait_at_speed};
use crate::optim::sqp::{IterationRecord, SlowProgress, SqpStatus, Start};
use crate::poincare::NewtonOptions;
use crate::subject::coordination::MeasuredCoordination;
use serde::Serialize;

/// The start gaits: (name, gait.json text). Stable compliant-touchdown gaits: of Table 1's
/// model at 0.96 and 0.865 m/s (docs/RESULTS.md, docs/results/compliant_design.sh), and of
/// Winter's 70 kg, 1.75 m model at 1.10 m/s with 0.60 m steps, a human's Froude speed and
/// step (docs/results/compliant_110_design.sh).
pub const LIBRARY: [(&str, &str); 3] = [
    (
        "stable_compliant_096",
        include_str!("../../../docs/results/stable_compliant_096_gait.json"),
    ),
    (
        "stable_compliant_0865",
        include_str!("../../../docs/results/stable_compliant_0865_gait.json"),
    ),
    (
        "stable_compliant_110_w70",
        include_str!("../../../docs/results/stable_compliant_110_w70_gait.json"),
    ),
];

/// The design problem of library gait `k` under the fit's design settings
/// ([`ModelFitSettings::default`]), at the gait's own speed with its step length free, and the
/// gait's design vector: the fit's evaluations as the probes and tests measure them.
pub fn library_design(k: usize) -> (GaitDesign, Vec<f64>) {
    let (name, text) = LIBRARY[k];
    let g = Gait::from_json(text, name).expect("the library gaits are valid");
    let design = GaitDesign::new(
        g.model,
        g.coordination.gains,
        DesignSettings {
            speed_m_s: g.metrics.speed_m_s,
            step_length_m: None,
            ..ModelFitSettings::default().design
        },
    );
    (design, encode(&g.coordination, &g.fixed_point))
}

/// What the fitted gait must walk: the subject's Baseline.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FitTargets {
    /// Mean walking speed (the belt's) [m/s].
    pub speed_m_s: f64,
    /// Step length [m]: on a treadmill, speed × step time = 60 · speed / cadence (the lab's
    /// marker step length is reported beside it, not fitted).
    pub step_length_m: f64,
    /// Mean of both sides' stance [% of the cycle].
    pub stance_pct: f64,
}

/// The assisted side's measured mean stride, as the analysis reports it: 0–100 % from heel
/// strike to heel strike at [`CYCLE_POINTS`] points, NaN where the lab has no mean.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredStride {
    /// Hip and knee flexion [deg] (docs/conventions.md).
    pub hip_flexion_deg: Vec<f64>,
    pub knee_flexion_deg: Vec<f64>,
    /// Vertical and AP (+ forward) GRF [BW].
    pub vertical_grf_bw: Vec<f64>,
    pub ap_grf_bw: Vec<f64>,
}

/// The assisted leg's measured mean stride against the design cycle's
/// ([`cycle_of_run`]), with the weights of their mean squared
/// residuals:
///
/// ```text
/// f += w_angle · (RMS_hip² + RMS_knee²) / (1°)²  +  w_grf · (RMS_vertical² + RMS_AP²) / (0.05 BW)²
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct CycleTracking {
    pub measured: MeasuredStride,
    pub angle_weight: f64,
    pub grf_weight: f64,
}

/// The GRF unit of [`CycleTracking`]'s weight [BW].
pub const CYCLE_GRF_UNIT_BW: f64 = 0.05;

impl CycleTracking {
    /// The weighted sum of squares of `sim` against the measured curves; a measured curve with
    /// no finite point adds nothing.
    pub fn cost(&self, sim: &SimulatedCycle) -> f64 {
        let ms = |s: &[f64], m: &[f64]| curve_rms(s, m).map_or(0.0, |r| r * r);
        let m = &self.measured;
        self.angle_weight
            * (ms(&sim.hip_flexion_deg, &m.hip_flexion_deg)
                + ms(&sim.knee_flexion_deg, &m.knee_flexion_deg))
            + self.grf_weight
                * (ms(&sim.vertical_grf_bw, &m.vertical_grf_bw) + ms(&sim.ap_grf_bw, &m.ap_grf_bw))
                / (CYCLE_GRF_UNIT_BW * CYCLE_GRF_UNIT_BW)
    }
}

/// Weights and limits of the model fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ModelFitSettings {
    /// The design's limits (torque, clearance, contact, stability margin …); speed and step
    /// length are set from the targets.
    pub design: DesignSettings,
    /// [`Tracking::joint_weight`].
    pub joint_weight: f64,
    /// [`Tracking::stance_pct`]'s weight.
    pub stance_weight: f64,
    /// [`Tracking::step_length_m`]'s weight (the step length is fitted by least squares, the
    /// speed is an equality: as an equality with the stability bound the step-length row
    /// stalled the line search 0.8 mm short, measured on a model session).
    pub step_weight: f64,
    /// [`Tracking::effort_weight`].
    pub effort_weight: f64,
    /// Largest relative change of speed or step length per continuation stage.
    pub max_stage_change: f64,
    /// Steps of the parameter continuation from the similar model to the subject's.
    pub homotopy_steps: usize,
    /// When a continuation stage stops: it only hands the next stage a start, which the
    /// design's restoration makes feasible (violations below 0.05).
    pub continuation_progress: SlowProgress,
    /// When the final stage stops short of the KKT test: feasible, and the tracking cost no
    /// longer falling.
    pub final_progress: SlowProgress,
    /// [`CycleTracking::angle_weight`] and [`CycleTracking::grf_weight`] of the cycle stage,
    /// which adds the curves over the gait cycle to the final stage's least squares.
    pub cycle_angle_weight: f64,
    pub cycle_grf_weight: f64,
    /// The cycle stage's iteration limit (it runs one design phase).
    pub cycle_iterations: usize,
}

impl Default for ModelFitSettings {
    fn default() -> Self {
        Self {
            design: DesignSettings {
                stability_measure: StabilityMeasure::SpectralRadius,
                // ρ ≤ 0.99: a designed gait (docs/results, ρ 0.98 at its margin) fits inside
                // the bound, not on it
                stability_margin: 0.01,
                compliant_impulse_margin: 0.001,
                // ~2 s each on 2 cores: a fit's time budget (docs/PERFORMANCE.md). Measured on
                // S01: its final stage still lowering the cost 1–2 % per iteration, 0.50 → 0.21
                // in 40 iterations and → 0.17 in 60
                max_iterations: 40,
                // keep every stage among near-stable orbits: from ρ ≈ 2, where an uncapped
                // stage ends, the final stage's stability bound stalled (measured on a model
                // session: the gradient of ρ not evaluable on either side at ρ 1.5)
                phase1_stability_cap: Some(PHASE1_STABILITY_CAP),
                // 1.5× cheaper evaluations than the design's 1e-11, and the gradients move by
                // 1.7e-3 (relative, worst row) from those at 1e-12, against the 10 % the
                // finite differences through shifted fixed points are off by anyway; the
                // fitted gait is polished at the report's tolerance (`--example tol_probe`,
                // docs/PERFORMANCE.md)
                tolerance: 1e-10,
                ..DesignSettings::default()
            },
            joint_weight: 1e-3,
            stance_weight: 1e-3,
            step_weight: 1e-2,
            effort_weight: 0.1,
            max_stage_change: 0.05,
            homotopy_steps: 10,
            // f is mostly the joint tracking, w Σ RMS²: 1 % of it over 5 iterations is 0.5 %
            // of the RMS (< 0.1° of the 5–24° the patterns sit from the data), where the
            // solves crept for 40–45 iterations of ~2 s (measured on S01)
            continuation_progress: SlowProgress {
                window: 5,
                min_decrease: 0.01,
                max_violation: 1e-3,
            },
            // within 1e-4 the design's restoration makes the point feasible (measured on
            // S03: the final stage crept at violations 1e-5–4e-5 for 25 iterations)
            final_progress: SlowProgress {
                window: 5,
                min_decrease: 0.01,
                max_violation: 1e-4,
            },
            // as the θ-curves' 1e-3 per (1°)²; 1e-3 per (0.05 BW)² of force
            cycle_angle_weight: 1e-3,
            cycle_grf_weight: 1e-3,
            cycle_iterations: 15,
        }
    }
}

/// The cap on the spectral radius of every stage before the final bound (ρ ≤ 0.99).
pub const PHASE1_STABILITY_CAP: f64 = 1.25;

/// One SQP stage of the fit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitStage {
    /// `stabilise` (the start at its own speed, without the data), `continuation`, `final`
    /// or `cycle` (the final stage's least squares with the curves over the gait cycle, from
    /// the final stage's gait).
    pub kind: &'static str,
    pub speed_m_s: f64,
    pub step_length_m: f64,
    /// Whether the stability bound was imposed.
    pub stability: bool,
    /// SQP iterations (both design phases).
    pub iterations: usize,
    /// How the stage's last SQP optimisation stopped (`converged`, `slow_progress`,
    /// `max_iterations`, …; a restoration after it keeps its reason); `None` when the solve
    /// could not run.
    pub status: Option<SqpStatus>,
    /// Largest constraint violation at its end (scaled as in the problem; NaN when the solve
    /// could not run; null in JSON).
    pub violation: f64,
    /// Wall time [s].
    pub seconds: f64,
}

/// A fitted gait with how it was found.
#[derive(Debug, Clone)]
pub struct ModelFit {
    /// The gait (frozen patterns, fixed point, spectrum, metrics), contact checks on.
    pub gait: Gait,
    /// The library gait it started from.
    pub start: &'static str,
    /// The start after the parameter continuation (before it is stabilised): spectral radius
    /// and speed.
    pub start_spectral_radius: f64,
    pub start_speed_m_s: f64,
    pub stages: Vec<FitStage>,
    /// The final design's constraints (name, value, multiplier).
    pub constraints: Vec<ConstraintRow>,
    /// RMS [deg] of the gait's patterns against the measured curves: assisted hip, assisted
    /// knee, unassisted hip (the model's coordinates).
    pub coordination_rms_deg: [f64; 3],
    /// Whether ρ ≤ 1 − margin was reached; false for a gait accepted stable (ρ < 1) inside the
    /// margin ([`stable_within_margin`]).
    pub stability_margin_met: bool,
    /// Whether the gait is the cycle stage's (the curves over the gait cycle fitted); false
    /// when no measured stride was given or the cycle stage did not end at a feasible, stable
    /// gait, and the gait is the final stage's.
    pub cycle_fitted: bool,
}

/// Why a fit failed.
#[derive(Debug, thiserror::Error)]
pub enum ModelFitError {
    #[error(
        "model fit: no start: the library gait {start} has no periodic gait under the \
         subject's parameters (continuation stopped at {reached:.0} % of the way: {why})"
    )]
    Start {
        start: &'static str,
        reached: f64,
        why: SolveError,
    },
    #[error("model fit: {0}")]
    Design(#[from] DesignError),
}

/// `p` with every length × `l`, mass × `m`, inertia × m l², stiffness × m / l (Froude
/// similarity; gravity, friction and the contact threshold kept).
pub fn similar_model(p: &BipedParams, l: f64, m: f64) -> BipedParams {
    BipedParams {
        hip_mass_kg: p.hip_mass_kg * m,
        thigh_mass_kg: p.thigh_mass_kg * m,
        shank_mass_kg: p.shank_mass_kg * m,
        slip_mass_kg: p.slip_mass_kg * m,
        thigh_length_m: p.thigh_length_m * l,
        shank_length_m: p.shank_length_m * l,
        thigh_com_m: p.thigh_com_m * l,
        shank_com_m: p.shank_com_m * l,
        slip_com_m: p.slip_com_m * l,
        thigh_inertia_kg_m2: p.thigh_inertia_kg_m2 * m * l * l,
        shank_inertia_kg_m2: p.shank_inertia_kg_m2 * m * l * l,
        slip_inertia_kg_m2: p.slip_inertia_kg_m2 * m * l * l,
        stiffness_n_m: p.stiffness_n_m * m / l,
        rest_length_m: p.rest_length_m * l,
        fall_height_m: p.fall_height_m * l,
        ..*p
    }
}

/// The model a fraction `lam` of the way from `a` to `b`: segment values interpolated, the
/// SLIP leg's mass, COM and inertia those of the straight two-link leg (as both ends have
/// them), so the swap stays exact along the way.
pub fn blend_models(a: &BipedParams, b: &BipedParams, lam: f64) -> BipedParams {
    let f = |u: f64, v: f64| u + lam * (v - u);
    BipedParams {
        hip_mass_kg: f(a.hip_mass_kg, b.hip_mass_kg),
        thigh_mass_kg: f(a.thigh_mass_kg, b.thigh_mass_kg),
        shank_mass_kg: f(a.shank_mass_kg, b.shank_mass_kg),
        thigh_length_m: f(a.thigh_length_m, b.thigh_length_m),
        shank_length_m: f(a.shank_length_m, b.shank_length_m),
        thigh_com_m: f(a.thigh_com_m, b.thigh_com_m),
        shank_com_m: f(a.shank_com_m, b.shank_com_m),
        thigh_inertia_kg_m2: f(a.thigh_inertia_kg_m2, b.thigh_inertia_kg_m2),
        shank_inertia_kg_m2: f(a.shank_inertia_kg_m2, b.shank_inertia_kg_m2),
        stiffness_n_m: f(a.stiffness_n_m, b.stiffness_n_m),
        rest_length_m: f(a.rest_length_m, b.rest_length_m),
        fall_height_m: f(a.fall_height_m, b.fall_height_m),
        ..*b
    }
    .with_slip_as_straight_leg()
}

/// Speed and step length in leg lengths and Froude units: (v / √(g l0), L / l0).
pub fn dimensionless(speed_m_s: f64, step_m: f64, p: &BipedParams) -> (f64, f64) {
    let l0 = p.rest_length_m;
    (speed_m_s / (p.gravity_m_s2 * l0).sqrt(), step_m / l0)
}

/// The library gait nearest the targets in dimensionless speed and step length.
pub fn nearest_start(model: &BipedParams, t: &FitTargets) -> (&'static str, Gait) {
    let (v, s) = dimensionless(t.speed_m_s, t.step_length_m, model);
    LIBRARY
        .iter()
        .map(|(name, text)| {
            let g = Gait::from_json(text, name).expect("the library gaits are valid (tested)");
            let (gv, gs) = dimensionless(g.metrics.speed_m_s, g.metrics.step_length_m, &g.model);
            (((gv - v) / v).abs() + ((gs - s) / s).abs(), *name, g)
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, n, g)| (n, g))
        .expect("the library is not empty")
}

/// `g` carried to `model`: the Froude-similar model of `g`'s at `model`'s leg length and mass,
/// its fixed point and gains scaled (lengths × L, speeds × √L, ε × √L), then continued in the
/// parameters to `model` in `steps` equal steps (each halved up to 4 times where Newton fails).
/// The patterns are re-matched at each swing start along the way.
pub fn continue_to_model(
    g: &Gait,
    model: &BipedParams,
    steps: usize,
) -> Result<Gait, (f64, SolveError)> {
    let l = model.rest_length_m / g.model.rest_length_m;
    let m = model.total_mass() / g.model.total_mass();
    let from = BipedParams {
        touchdown: model.touchdown,
        ..similar_model(&g.model, l, m)
    };
    let mut c: Coordination = g.coordination.clone();
    c.gains.epsilon *= l.sqrt();
    c.assisted.match_start = true;
    c.unassisted.match_start = true;
    let x = g.fixed_point;
    let mut guess = [x[0] * l, x[1] * l, x[2] * l.sqrt(), x[3] * l.sqrt()];
    // at the similar model's speed: the speed mode is the one the model change excites most
    // (`solve_gait_at_speed`)
    let speed = g.metrics.speed_m_s * l.sqrt();
    let opts = g.run_options();
    let newton = NewtonOptions::default();
    let (mut lam, mut h, mut delta) = (0.0, 1.0 / steps.max(1) as f64, 0.0);
    let mut last = None;
    while lam < 1.0 {
        let next = (lam + h).min(1.0);
        let p = blend_models(&from, model, next);
        match solve_gait_at_speed(p, &c, &guess, delta, speed, opts, &newton) {
            Ok((gait, d)) => {
                guess = gait.fixed_point;
                delta = d;
                lam = next;
                last = Some(gait);
            }
            Err(e) if h < 1.0 / (16.0 * steps.max(1) as f64) => return Err((100.0 * lam, e)),
            Err(_) => h *= 0.5,
        }
    }
    match last {
        Some(gait) => Ok(gait),
        // steps = 0 or the model is the similar one: solve it once
        None => solve_gait_at_speed(*model, &c, &guess, 0.0, speed, opts, &newton)
            .map(|(g, _)| g)
            .map_err(|e| (0.0, e)),
    }
}

/// The measured curves as [`Tracking::rows`]: (θ [rad, the model's sign], y [rad]) per row —
/// assisted hip, assisted knee, unassisted hip.
pub fn tracking_rows(m: &MeasuredCoordination) -> [(Vec<f64>, Vec<f64>); 3] {
    [
        (m.assisted.theta_rad(), m.assisted.rows[0].clone()),
        (m.assisted.theta_rad(), m.assisted.rows[1].clone()),
        (m.unassisted.theta_rad(), m.unassisted.rows[0].clone()),
    ]
}

/// PD gains tried before the final stage: ε (s) × Kd around the library's 0.07 s, 1.
const GAIN_GRID: ([f64; 5], [f64; 3]) = ([0.04, 0.05, 0.06, 0.07, 0.08], [1.0, 1.5, 2.0]);

/// The gains of [`GAIN_GRID`] (or `current`) under which the gait of `z` is steadiest, the
/// smallest spectral radius of its frozen patterns. The orbit itself does not depend on the
/// gains (the frozen patterns hold y ≡ 0 along it, so the PD terms vanish there; the probe
/// `--example gain_scan` shows residuals ≤ 2e-12 across the grid): only how fast a deviation
/// dies does. Measured on S02's last continuation gait: ρ 1.074 at ε 0.068 s, 1.040 at 0.05 s.
fn steadiest_gains(model: &BipedParams, z: &[f64], current: Gains) -> Gains {
    let (c, x) = decode(z, current);
    // the gait as gait.json reports it
    let opts = polish_run_options();
    let Ok(g) = solve_gait(*model, &c, &x, opts, &NewtonOptions::default()) else {
        return current;
    };
    let rho = |gains: Gains| {
        let mut c = g.coordination.clone();
        c.gains = gains;
        evaluate_frozen(
            g.model,
            c,
            g.fixed_point,
            g.run_options(),
            &NewtonOptions::default(),
        )
        .map_or(f64::INFINITY, |e| e.spectral_radius)
    };
    let mut best = (rho(current), current);
    for eps in GAIN_GRID.0 {
        for kd in GAIN_GRID.1 {
            let gains = Gains {
                epsilon: eps,
                kd,
                ..current
            };
            let r = rho(gains);
            if r < best.0 {
                best = (r, gains);
            }
        }
    }
    best.1
}

/// One design solve from `z` with its stage's record (`kind`, the speed and stability of the
/// problem's settings, the target step length, iterations, the largest violation at its end —
/// NaN when the solve could not run — and wall time).
fn run_stage(
    kind: &'static str,
    step_length_m: f64,
    problem: &mut GaitDesign,
    z: &[f64],
    on_iteration: &(dyn Fn(&IterationRecord) + Sync),
) -> (Result<DesignOutcome, DesignError>, FitStage) {
    let t = std::time::Instant::now();
    let count = std::sync::atomic::AtomicUsize::new(0);
    let counted = |r: &IterationRecord| {
        count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        on_iteration(r)
    };
    let from = Start {
        x: z.to_vec(),
        ..Start::default()
    };
    let outcome = design(problem, &from, &counted);
    let (status, violation) = match &outcome {
        Ok(o) => (
            Some(o.sqp.status),
            crate::optim::sqp::violation_inf(&o.sqp.value),
        ),
        Err(DesignError::Infeasible {
            status, violation, ..
        }) => (Some(*status), *violation),
        Err(_) => (None, f64::NAN),
    };
    let stage = FitStage {
        kind,
        speed_m_s: problem.settings.speed_m_s,
        step_length_m,
        stability: problem.settings.impose_stability,
        iterations: count.load(std::sync::atomic::Ordering::Relaxed),
        status,
        violation,
        seconds: t.elapsed().as_secs_f64(),
    };
    (outcome, stage)
}

/// How far above a final stage's ρ, stopped inside the stability margin, the cycle stage may
/// go (S02: its final ρ 0.9985; the cap stays ≤ 1).
const CYCLE_RHO_SLACK: f64 = 2e-4;

/// Restarts of the final stage from where it stopped infeasible.
const FINAL_RESTARTS: usize = 2;

/// Fit `model` to the targets, the subject's measured coordination and (when given) the
/// assisted side's mean stride; see the module docs.
pub fn fit_model(
    model: BipedParams,
    measured: &MeasuredCoordination,
    stride: Option<&MeasuredStride>,
    targets: &FitTargets,
    settings: &ModelFitSettings,
    on_iteration: &(dyn Fn(&IterationRecord) + Sync),
) -> Result<ModelFit, ModelFitError> {
    let (start, library_gait) = nearest_start(&model, targets);
    let g0 = continue_to_model(&library_gait, &model, settings.homotopy_steps).map_err(
        |(reached, why)| ModelFitError::Start {
            start,
            reached,
            why,
        },
    )?;
    let mut gains = g0.coordination.gains;
    let tracking = Tracking {
        rows: tracking_rows(measured),
        joint_weight: settings.joint_weight,
        stance_pct: Some((targets.stance_pct, settings.stance_weight)),
        step_length_m: Some((targets.step_length_m, settings.step_weight)),
        effort_weight: settings.effort_weight,
        cycle: None,
    };
    // An unstable start is stabilised first, at its own speed and without the data, with the
    // final bound from the first iteration: the fit then starts feasible and stays among
    // stable orbits. (Reaching stability from the least-squares optimum of an unstable family
    // stalled: the final stage stopped 4e-3–1e-2 above the bound on model sessions.) A start
    // that is stable already goes straight on (measured on S01, ρ 0.995: the stabilisation
    // took 64 s and ended 2e-3 infeasible, the fit then converged from the carried start).
    let bound = 1.0 - settings.design.stability_margin;
    let (carried_rho, carried_speed) = (g0.spectral_radius, g0.metrics.speed_m_s);
    let z0 = encode(&g0.coordination, &g0.fixed_point);
    let mut stages = Vec::new();
    let (mut z, g0) = if carried_rho < 1.0 {
        (z0, g0)
    } else {
        let mut stabilise = GaitDesign::new(
            model,
            gains,
            DesignSettings {
                speed_m_s: g0.metrics.speed_m_s,
                step_length_m: None,
                impose_stability: true,
                phase1_stability_cap: Some(bound),
                slow_progress: Some(settings.final_progress),
                ..settings.design
            },
        );
        let (outcome, first) = run_stage(
            "stabilise",
            g0.metrics.step_length_m,
            &mut stabilise,
            &z0,
            on_iteration,
        );
        stages.push(first);
        // where the stabilisation fails the fit goes on from the carried start (its later
        // stages cap ρ and the last one bounds it)
        match outcome {
            Ok(o) => (o.sqp.x, o.gait),
            Err(_) => (z0, g0),
        }
    };
    let (v0, l0) = (g0.metrics.speed_m_s, g0.metrics.step_length_m);
    let change = ((targets.speed_m_s - v0) / v0)
        .abs()
        .max(((targets.step_length_m - l0) / l0).abs());
    let n = (change / settings.max_stage_change).ceil().max(1.0) as usize;
    // the final stage is restarted from where it stopped, up to twice (a solve can end early
    // when the domain's edge is within a finite-difference step, SqpStatus::GradientFailed;
    // a restart's first gradient is taken at a different anchor)
    let mut restarts = 0;
    let mut k = 0;
    // the final stage's gait, constraints, whether the margin was met, its z and problem
    let mut finished = None;
    while k < n {
        k += 1;
        let last = k == n;
        let w = k as f64 / n as f64;
        let (v, l) = (
            v0 + w * (targets.speed_m_s - v0),
            l0 + w * (targets.step_length_m - l0),
        );
        if last && restarts == 0 {
            // the final stage runs with the steadiest PD gains of its start (measured on S02:
            // with the library's it stalled 2.1e-2 above the bound, with ε 0.06 s 8.5e-3)
            gains = steadiest_gains(&model, &z, gains);
        }
        let mut problem = GaitDesign::new(
            model,
            gains,
            DesignSettings {
                speed_m_s: v,
                step_length_m: None,
                impose_stability: last,
                phase1_stability_cap: if last {
                    Some(bound)
                } else {
                    settings.design.phase1_stability_cap
                },
                slow_progress: Some(if last {
                    settings.final_progress
                } else {
                    settings.continuation_progress
                }),
                ..settings.design
            },
        );
        problem.tracking = Some(Tracking {
            step_length_m: Some((l, settings.step_weight)),
            ..tracking.clone()
        });
        let kind = if last { "final" } else { "continuation" };
        let (outcome, stage) = run_stage(kind, l, &mut problem, &z, on_iteration);
        if std::env::var_os("GAITLAB_FIT_DEBUG").is_some() {
            match &outcome {
                Ok(o) => eprintln!(
                    "stage {k}/{n}: ok {:?} rho {}",
                    o.sqp.status, o.gait.spectral_radius
                ),
                Err(DesignError::Infeasible {
                    status,
                    violation,
                    worst,
                    ..
                }) => eprintln!("stage {k}/{n}: infeasible {status:?} {violation:e} {worst}"),
                Err(e) => eprintln!("stage {k}/{n}: {e}"),
            }
        }
        match outcome {
            Ok(o) => {
                stages.push(stage);
                if last {
                    finished = Some((o.gait, o.constraints, true, o.sqp.x, problem));
                    break;
                }
                z = o.sqp.x;
            }
            Err(DesignError::Infeasible {
                status,
                violation,
                worst,
                constraints,
                z: zi,
            }) if last => {
                // stopped inside the margin with a stable gait meeting every other constraint:
                // accepted (two restarts moved S02's by 6e-6)
                if let Some(g) = stable_within_margin(&problem, &zi, &constraints) {
                    stages.push(stage);
                    finished = Some((g, constraints, false, zi, problem));
                    break;
                }
                stages.push(stage);
                // tried again from where it stopped
                if restarts < FINAL_RESTARTS {
                    z = zi;
                } else {
                    return Err(DesignError::Infeasible {
                        status,
                        violation,
                        worst,
                        constraints,
                        z: zi,
                    }
                    .into());
                }
                restarts += 1;
                k -= 1;
            }
            // a continuation stage may end short of its targets: the next starts from there
            Err(DesignError::Infeasible { z: zi, .. }) => {
                stages.push(stage);
                z = zi;
            }
            Err(e) => return Err(e.into()),
        }
    }
    let (mut gait, mut constraints, margin_met, z_final, last) =
        finished.expect("the loop ends at the final stage's gait or returns");
    // The cycle stage: the final least squares with the curves over the gait cycle added,
    // from the final stage's gait. Run last, from a stable feasible gait: with the curves in
    // every stage S02's fit failed, 9.1e-2 above the ρ bound (docs/subject-fit.md).
    let mut cycle_fitted = false;
    if let Some(stride) = stride {
        // one design phase, ρ capped where the final stage left it: ≤ 0.99, or where that
        // stopped inside the margin (S02) the start's own ρ as the design measures it, plus
        // CYCLE_RHO_SLACK to move in (a second phase would stall there again)
        let mut problem = GaitDesign::new(
            model,
            last.gains,
            DesignSettings {
                max_iterations: settings.cycle_iterations,
                impose_stability: false,
                phase1_stability_cap: Some(bound),
                ..last.settings
            },
        );
        if !margin_met && let Ok(p) = problem.point(&z_final) {
            problem.settings.phase1_stability_cap =
                Some((p.spectral_radius + CYCLE_RHO_SLACK).clamp(bound, 1.0));
        }
        problem.tracking = Some(Tracking {
            cycle: Some(CycleTracking {
                measured: stride.clone(),
                angle_weight: settings.cycle_angle_weight,
                grf_weight: settings.cycle_grf_weight,
            }),
            ..tracking.clone()
        });
        let (outcome, stage) = run_stage(
            "cycle",
            targets.step_length_m,
            &mut problem,
            &z_final,
            on_iteration,
        );
        stages.push(stage);
        // feasible, so within the final stage's ρ (whose margin it meets as that did) and
        // stable; else the final stage's gait stands (the stage records why)
        if let Ok(o) = outcome
            && o.gait.spectral_radius < 1.0
        {
            (gait, constraints, cycle_fitted) = (o.gait, o.constraints, true);
        }
    }
    Ok(ModelFit {
        // the gait's patterns are frozen at the fixed point: the rows it runs
        coordination_rms_deg: tracking
            .rms_deg(&gait.coordination)
            .map(|r| r.unwrap_or(f64::NAN)),
        gait,
        start,
        start_spectral_radius: carried_rho,
        start_speed_m_s: carried_speed,
        stages,
        constraints,
        stability_margin_met: margin_met,
        cycle_fitted,
    })
}

/// The gait of a final stage that stopped inside the stability margin — every constraint met
/// but the spectral radius's (the speed within [`SPEED_TOLERANCE`]), and the polished gait
/// stable (ρ < 1) — or None. The margin is a
/// target (docs/subject-fit.md); stability is the requirement. Measured on S02 (1.2 m/s): the
/// final stage's line search stalls 1e-3–2e-3 above whatever bound it is given (ρ 0.992 under
/// ρ ≤ 0.99, 0.9957 under ρ ≤ 0.995), where ρ's two largest eigenvalues trade places.
fn stable_within_margin(
    problem: &GaitDesign,
    z: &[f64],
    constraints: &[ConstraintRow],
) -> Option<Gait> {
    let (eq_names, _) = crate::gait::design::design_constraint_names(&problem.settings);
    let others_met = constraints.iter().all(|(name, v, _)| {
        if name == STABILITY_ROW {
            true
        } else if name == SPEED_ROW {
            // the speed is a target of the fit, its residual reported: 0.1 % of it
            v.abs() <= SPEED_TOLERANCE * problem.settings.speed_m_s
        } else if eq_names.contains(&name.as_str()) {
            v.abs() <= ACCEPT_VIOLATION
        } else {
            *v >= -ACCEPT_VIOLATION
        }
    });
    if !others_met {
        return None;
    }
    let (c, x) = decode(z, problem.gains);
    let newton = NewtonOptions {
        tol: 1e-12,
        ..NewtonOptions::default()
    };
    solve_gait(problem.model, &c, &x, problem.polish_options(), &newton)
        .ok()
        .filter(|g| g.spectral_radius < 1.0 && g.fixed_point_residual <= 1e-9)
}

/// The design's names of its stability row (NEC2) and its speed row (NEC3).
const STABILITY_ROW: &str = "spectral radius";
const SPEED_ROW: &str = "speed";

/// How far from its target speed a gait accepted inside the stability margin may walk,
/// relative (S02: 2.5e-4 m/s of 1.2 m/s, where the line search traded speed for ρ).
const SPEED_TOLERANCE: f64 = 1e-3;

/// Points of a simulated cycle curve (0, 1, …, 100 % of the cycle), as the analysis's mean
/// cycles.
pub const CYCLE_POINTS: usize = 101;

/// One cycle of a gait as the lab reports a side's stride: 0 % = the assisted leg's touchdown
/// (AI, the lab's heel strike), 100 % = its next one; the assisted leg's hip and knee flexion
/// [deg] as markers on the model would show them (`synth::lab_leg_angles_deg`: in stance the
/// SLIP leg is the two-link leg spanning the spring's length, its knee flexed), and per leg the
/// vertical and AP (+ forward) GRF [BW], sampled every 1 ms and interpolated to
/// [`CYCLE_POINTS`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimulatedCycle {
    pub hip_flexion_deg: Vec<f64>,
    pub knee_flexion_deg: Vec<f64>,
    pub vertical_grf_bw: Vec<f64>,
    pub ap_grf_bw: Vec<f64>,
    /// The unassisted leg's, over the same cycle (0 % = the assisted touchdown).
    pub unassisted_vertical_grf_bw: Vec<f64>,
    pub unassisted_ap_grf_bw: Vec<f64>,
}

/// The assisted stride of `g` ([`SimulatedCycle`]) from one cycle sampled every 1 ms; `None`
/// if the cycle does not complete.
pub fn simulated_cycle(g: &Gait) -> Option<SimulatedCycle> {
    use crate::biped::{Dynamics, RunOptions, Simulator};
    let dy = Dynamics::new(g.model);
    let ctrl = g.coordination_controller();
    let opts = RunOptions {
        steps: 2,
        sample_period_s: 0.001,
        ..g.run_options()
    };
    let r = Simulator::new(&dy, &ctrl, opts).run(&g.fixed_point);
    cycle_of_run(&r, &g.model)
}

/// The lab's stride ([`SimulatedCycle`]) of a run `r` of `model` over one cycle of a periodic
/// gait from its section (the assisted swing, its touchdown, the unassisted step): the samples
/// from the assisted touchdown on, then the assisted swing before it shifted by the period
/// (on the orbit they are the next cycle's), interpolated to [`CYCLE_POINTS`]. `None` if the
/// run failed or holds no complete cycle.
pub fn cycle_of_run(r: &RunResult, model: &BipedParams) -> Option<SimulatedCycle> {
    use crate::biped::PhaseName;
    if r.failure.is_some() || r.steps.len() < 2 {
        return None;
    }
    let period = r.steps[0].step_time_s + r.steps[1].step_time_s;
    let samples: Vec<&Sample> = r.samples.iter().filter(|s| s.step < 2).collect();
    let t0 = samples.iter().find(|s| s.phase == PhaseName::DS1)?.t_s;
    // (cycle fraction, sample), in order: the touchdown's samples first, the swing's wrapped.
    // Wrapped by phase, not by the sign of t − t0: the swing's last sample and the touchdown's
    // first share t0, and a landing leg's spring can carry force at once, so 0 % must be the
    // touchdown's side and 100 % the swing's whatever the rounding (else the curves, and the
    // fit's cost, jump between evaluations).
    let mut at: Vec<(f64, &Sample)> = samples
        .iter()
        .map(|s| {
            let w = (s.t_s - t0) / period;
            let swing = s.step == 0 && s.phase == PhaseName::AS;
            (if swing { w + 1.0 } else { w }, *s)
        })
        .collect();
    at.sort_by(|a, b| a.0.total_cmp(&b.0));
    if at.len() < 2 || period <= 0.0 {
        return None;
    }
    let bw = model.body_weight();
    let (lt, ls) = (model.thigh_length_m, model.shank_length_m);
    let curve = |f: &dyn Fn(&Sample) -> f64| -> Vec<f64> {
        (0..CYCLE_POINTS)
            .map(|j| {
                let w = j as f64 / (CYCLE_POINTS - 1) as f64;
                let k = at.partition_point(|(v, _)| *v < w);
                // before the first sample or past the last: the cycle's other end (periodic)
                let (a, b) = match k {
                    0 => return f(at[0].1),
                    k if k == at.len() => return f(at[at.len() - 1].1),
                    k => (at[k - 1], at[k]),
                };
                if b.0 == a.0 {
                    return f(b.1);
                }
                let u = (w - a.0) / (b.0 - a.0);
                f(a.1) + u * (f(b.1) - f(a.1))
            })
            .collect()
    };
    let lab = |s: &Sample| super::synth::lab_leg_angles_deg(s, true, lt, ls);
    Some(SimulatedCycle {
        hip_flexion_deg: curve(&|s| lab(s).0),
        knee_flexion_deg: curve(&|s| lab(s).1),
        vertical_grf_bw: curve(&|s| s.grf_assisted_y_n / bw),
        ap_grf_bw: curve(&|s| s.grf_assisted_x_n / bw),
        unassisted_vertical_grf_bw: curve(&|s| s.grf_unassisted_y_n / bw),
        unassisted_ap_grf_bw: curve(&|s| s.grf_unassisted_x_n / bw),
    })
}

/// RMS of `sim − measured` over the points where both are finite; `None` if there are none.
pub fn curve_rms(sim: &[f64], measured: &[f64]) -> Option<f64> {
    let d: Vec<f64> = sim
        .iter()
        .zip(measured)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (a - b).powi(2))
        .collect();
    (!d.is_empty()).then(|| (d.iter().sum::<f64>() / d.len() as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::subject::scaling::{MeasuredLengths, scale};

    /// The stride of one cycle from the section, its swing wrapped by the period, against
    /// the same stride sampled directly, contiguously, from the assisted touchdown of a
    /// three-step run on. On the orbit the two agree to the fixed point's residual
    /// (≤ 1e-9) carried through the curves; in the wrapped swing the 1 ms samples of the two
    /// runs fall at different instants, so their linear interpolations differ by up to
    /// ¼ |f''| (1 ms)² — 2.5e-3 for an angle's |f''| < 1e4 °/s² or a force's < 1e4 BW/s².
    #[test]
    fn a_wrapped_cycle_is_the_stride_sampled_from_the_touchdown() {
        use crate::biped::{Dynamics, PhaseName, RunOptions, Simulator};
        let (_, text) = LIBRARY[2];
        let g = Gait::from_json(text, "library").unwrap();
        let wrapped = simulated_cycle(&g).unwrap();
        let dy = Dynamics::new(g.model);
        let ctrl = g.coordination_controller();
        let r = Simulator::new(
            &dy,
            &ctrl,
            RunOptions {
                steps: 3,
                sample_period_s: 0.001,
                ..g.run_options()
            },
        )
        .run(&g.fixed_point);
        assert!(r.failure.is_none());
        let t0 = r
            .samples
            .iter()
            .find(|s| s.phase == PhaseName::DS1)
            .unwrap()
            .t_s;
        let period = g.metrics.cycle_time_s;
        let bw = g.model.body_weight();
        let (lt, ls) = (g.model.thigh_length_m, g.model.shank_length_m);
        // not 0 and 100 %: the touchdown itself, where a leg landing bent changes how the lab
        // draws it (its angles and force step), and the direct run's side of it is rounding's
        for j in [1, 10, 37, 50, 63, 90, 99] {
            let t = t0 + period * j as f64 / 100.0;
            let k = r
                .samples
                .partition_point(|s| s.t_s < t)
                .min(r.samples.len() - 1);
            let (a, b) = (&r.samples[k - 1], &r.samples[k]);
            let w = (t - a.t_s) / (b.t_s - a.t_s);
            let at = |f: &dyn Fn(&Sample) -> f64| f(a) + w * (f(b) - f(a));
            let lab = |s: &Sample| super::super::synth::lab_leg_angles_deg(s, true, lt, ls);
            let direct = [
                at(&|s| lab(s).0),
                at(&|s| lab(s).1),
                at(&|s| s.grf_assisted_y_n / bw),
                at(&|s| s.grf_assisted_x_n / bw),
                at(&|s| s.grf_unassisted_y_n / bw),
            ];
            let got = [
                wrapped.hip_flexion_deg[j],
                wrapped.knee_flexion_deg[j],
                wrapped.vertical_grf_bw[j],
                wrapped.ap_grf_bw[j],
                wrapped.unassisted_vertical_grf_bw[j],
            ];
            for (d, g) in direct.iter().zip(got) {
                assert!((d - g).abs() < 2.5e-3, "{j} %: {g} against {d}");
            }
        }
    }

    /// The cycle terms against a hand sum: measured = simulated + 2° (hip), −1° (knee),
    /// +0.1 BW (vertical), a NaN AP curve (adds nothing): w_a (4 + 1) + w_g (0.1 / 0.05)².
    #[test]
    fn the_cycle_terms_are_the_weighted_mean_squares_of_the_curves() {
        let (_, text) = LIBRARY[2];
        let sim = simulated_cycle(&Gait::from_json(text, "library").unwrap()).unwrap();
        let shift = |v: &[f64], d: f64| v.iter().map(|x| x + d).collect::<Vec<_>>();
        let tracking = CycleTracking {
            measured: MeasuredStride {
                hip_flexion_deg: shift(&sim.hip_flexion_deg, 2.0),
                knee_flexion_deg: shift(&sim.knee_flexion_deg, -1.0),
                vertical_grf_bw: shift(&sim.vertical_grf_bw, 0.1),
                ap_grf_bw: vec![f64::NAN; CYCLE_POINTS],
            },
            angle_weight: 1e-3,
            grf_weight: 2e-3,
        };
        let expected = 1e-3 * 5.0 + 2e-3 * 4.0;
        assert!(
            (tracking.cost(&sim) - expected).abs() < 1e-12,
            "{}",
            tracking.cost(&sim)
        );
    }

    #[test]
    fn the_library_gaits_load_and_are_stable() {
        for (name, text) in LIBRARY {
            let g = Gait::from_json(text, name).unwrap();
            assert!(g.spectral_radius < 1.0, "{name}: ρ {}", g.spectral_radius);
            assert_eq!(g.model.touchdown, crate::biped::TouchdownModel::Compliant);
        }
    }

    /// Froude similarity is a physical law of the model's equations: with every length × L,
    /// mass × M, inertia × M L², stiffness × M / L (gravity kept), time runs × √L, so the
    /// library gait's fixed point, scaled, is the similar model's to the solver's tolerance
    /// and its speed is × √L, its cadence × 1/√L, its step × L, stance and angles unchanged.
    #[test]
    fn a_gait_carried_to_a_froude_similar_model_keeps_its_dimensionless_metrics() {
        let (_, g) = nearest_start(
            &BipedParams::default(),
            &FitTargets {
                speed_m_s: 0.96,
                step_length_m: 0.48,
                stance_pct: 62.0,
            },
        );
        let (l, m) = (0.9, 0.8);
        let target = BipedParams {
            touchdown: g.model.touchdown,
            ..similar_model(&g.model, l, m)
        };
        assert!(target.swap_is_exact(1e-12));
        // zero continuation steps: the similar model is solved once from the scaled guess
        let h = continue_to_model(&g, &target, 1).unwrap();
        let (a, b) = (&g.metrics, &h.metrics);
        assert!((b.speed_m_s / a.speed_m_s - l.sqrt()).abs() < 1e-8);
        assert!((b.cadence_steps_min / a.cadence_steps_min - 1.0 / l.sqrt()).abs() < 1e-8);
        assert!((b.step_length_m / a.step_length_m - l).abs() < 1e-8);
        assert!((b.stance_pct - a.stance_pct).abs() < 1e-6);
        // peaks are taken on a 1 ms sample grid, which does not scale with time: at a peak
        // the error is ≤ ½ |q̈| (0.5 ms)² ≈ 1e-5 rad for |q̈| ~ 100 rad/s²
        assert!(
            (b.peak_knee_deg - a.peak_knee_deg).abs() < 1e-3,
            "{} {}",
            b.peak_knee_deg,
            a.peak_knee_deg
        );
        // torques scale with M g L (peaks over samples that do not map onto each other: a
        // torque peak is sharper than an angle's, 2.5e-5 of it measured)
        let u = b.peak_torque.max() / a.peak_torque.max();
        assert!((u - m * l).abs() < 1e-4, "{u}");
        // and the spectrum is the same (the return map is conjugate by the scaling)
        assert!((h.spectral_radius - g.spectral_radius).abs() < 1e-5);
    }

    /// The orbit does not depend on the PD gains: under the chosen ones the library gait's
    /// frozen patterns still have its fixed point (residual at the solver's level), and the
    /// chosen gains are at least as steady as its own.
    #[test]
    fn the_steadiest_gains_keep_the_orbit_and_do_not_raise_rho() {
        let (_, text) = LIBRARY[2];
        let g = Gait::from_json(text, "library").unwrap();
        let z = encode(&g.coordination, &g.fixed_point);
        let best = steadiest_gains(&g.model, &z, g.coordination.gains);
        let mut c = g.coordination.clone();
        c.gains = best;
        let e = evaluate_frozen(
            g.model,
            c,
            g.fixed_point,
            g.run_options(),
            &NewtonOptions::default(),
        )
        .unwrap();
        assert!(e.fixed_point_residual < 1e-9, "{}", e.fixed_point_residual);
        assert!(
            e.spectral_radius <= g.spectral_radius + 1e-9,
            "{} > {}",
            e.spectral_radius,
            g.spectral_radius
        );
    }

    /// The 1.10 m/s library gait carries to a Winter-scaled subject of other proportions
    /// (58 kg, 1.65 m: S01's) with the Table 1-scaled stiffness, and stays stable.
    #[test]
    fn the_110_library_gait_carries_stable_to_a_smaller_subject() {
        let (_, text) = LIBRARY[2];
        let g = Gait::from_json(text, "library").unwrap();
        let mut model = scale(58.0, 1.65, &MeasuredLengths::default(), None)
            .unwrap()
            .params;
        model.touchdown = crate::biped::TouchdownModel::Compliant;
        let h = continue_to_model(&g, &model, 10).unwrap();
        assert!(h.fixed_point_residual < 1e-9, "{}", h.fixed_point_residual);
        assert!(h.spectral_radius < 1.0, "ρ {}", h.spectral_radius);
        // at the similar gait's speed (held along the way): × √(l0'/l0)
        let v = g.metrics.speed_m_s * (model.rest_length_m / g.model.rest_length_m).sqrt();
        assert!(
            (h.metrics.speed_m_s - v).abs() < 1e-8,
            "{} vs {v}",
            h.metrics.speed_m_s
        );
    }

    #[test]
    fn a_blend_keeps_the_swap_exact_and_ends_at_both_models() {
        let a = BipedParams::default();
        let b = scale(70.0, 1.75, &MeasuredLengths::default(), None)
            .unwrap()
            .params;
        for lam in [0.0, 0.3, 1.0] {
            let p = blend_models(&a, &b, lam);
            assert!(p.swap_is_exact(1e-12), "{lam}");
        }
        let end = blend_models(&a, &b, 1.0);
        assert!((end.slip_inertia_kg_m2 - b.slip_inertia_kg_m2).abs() < 1e-12);
        assert!((end.hip_mass_kg - b.hip_mass_kg).abs() < 1e-12);
        let start = blend_models(&a, &b, 0.0);
        assert!((start.slip_inertia_kg_m2 - a.slip_inertia_kg_m2).abs() < 1e-12);
    }
}
