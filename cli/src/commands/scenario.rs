//! `gaitlab scenario stabilization|speed`: the thesis's two scenarios on a gait.json. The
//! science is `gaitlab_fit::scenario`; this reads the gait, calls it on a rayon pool of
//! `--jobs` threads, and writes DIR/<scenario>.json and the figures atomically. Conventions
//! and schemas: docs/scenarios.md and docs/outputs.md.

use super::{Failure, Outcome};
use crate::atomic;
use crate::figures::{self, Figure};
use gaitlab_fit::biped::StartBelowGround;
use gaitlab_fit::gait::Gait;
use gaitlab_fit::scenario::speed::{SpeedSettings, run_speed};
use gaitlab_fit::scenario::stabilization::{StabilizationSettings, run_stabilization};
use gaitlab_fit::scenario::{GridAxis, SPEED_TOLERANCE, STABILIZATION_TOLERANCE};
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct ScenarioArgs {
    #[command(subcommand)]
    pub command: ScenarioCommand,
}

#[derive(clap::Subcommand)]
pub enum ScenarioCommand {
    /// Scenario I (thesis §2.4.2, Fig. 10): hip × knee deviations at AL, 50 steps per
    /// controller; tolerable = no failure and peak |u| < 100 N·m.
    Stabilization(StabilizationArgs),
    /// Scenario II (thesis §2.4.3, Figs. 11–13, 15a): push-off impulses at every UL from the
    /// fifth step; steady speed, cadence, step length; Δspeed against impulse with R².
    Speed(SpeedArgs),
}

/// What both scenarios take.
#[derive(clap::Args)]
pub struct Common {
    /// The gait (gait.json, as `gaitlab gait design` writes it).
    #[arg(long)]
    pub gait: PathBuf,
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Steps per run.
    #[arg(long, default_value_t = 50)]
    pub steps: usize,
    /// Zero-order-hold rate of the set-point controller, Hz (a robot's servo loop, e.g.
    /// 1000); without it the set point is continuous.
    #[arg(long)]
    pub setpoint_rate_hz: Option<f64>,
    /// τ of the set-point controller's nearest-point metric |Δq|² + τ²|Δq̇|², s (0: the
    /// thesis's eq. 59, position alone); without it the gait's `setpoint_metric_tau_s`, else
    /// ε·Kd/Kp (docs/MODEL.md choice 13).
    #[arg(long)]
    pub setpoint_metric_tau_s: Option<f64>,
    /// Threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(clap::Args)]
pub struct StabilizationArgs {
    #[command(flatten)]
    pub common: Common,
    /// Hip deviations at AL, % of the nominal hip angle: LO:HI:STEP (must contain 0).
    #[arg(long, default_value = "-100:50:5", allow_hyphen_values = true)]
    pub hip_range: String,
    /// Knee deviations at AL, degrees: LO:HI:STEP (must contain 0).
    #[arg(long, default_value = "-45:45:3", allow_hyphen_values = true)]
    pub knee_range: String,
    /// A deviation is tolerable when the run survives with peak |u| below this, N·m.
    #[arg(long, default_value_t = 100.0)]
    pub torque_limit_nm: f64,
    /// Integration tolerance (rtol = atol).
    #[arg(long, default_value_t = STABILIZATION_TOLERANCE)]
    pub tolerance: f64,
    /// A deviation that puts the assisted foot below the ground at AL: a toe scuff at
    /// t = 0, or a foot that passes up through the ground (the thesis's negative hip range
    /// needs it; docs/scenarios.md).
    #[arg(long, value_enum, default_value = "scuff")]
    pub start_below_ground: BelowGround,
}

/// `--start-below-ground`, named as stabilization.json's `settings.start_below_ground`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum BelowGround {
    Scuff,
    #[value(name = "pass_through")]
    PassThrough,
}

impl From<BelowGround> for StartBelowGround {
    fn from(b: BelowGround) -> Self {
        match b {
            BelowGround::Scuff => StartBelowGround::Scuff,
            BelowGround::PassThrough => StartBelowGround::PassThrough,
        }
    }
}

#[derive(clap::Args)]
pub struct SpeedArgs {
    #[command(flatten)]
    pub common: Common,
    /// Push-off impulses, BW·s: LO:HI:STEP or a comma list (0,0.002,0.004).
    #[arg(long, default_value = "0:0.01:0.001")]
    pub impulses: String,
    /// First step (0-based, every swing a step) whose UL gets the impulse; 4 = the fifth step.
    #[arg(long, default_value_t = 4)]
    pub from_step: usize,
    /// Steady state = the mean over the last this many steps (even).
    #[arg(long, default_value_t = 10)]
    pub steady_steps: usize,
    /// Integration tolerance (rtol = atol).
    #[arg(long, default_value_t = SPEED_TOLERANCE)]
    pub tolerance: f64,
}

/// LO:HI:STEP.
fn parse_axis(flag: &str, s: &str) -> Result<GridAxis, Failure> {
    let parts: Vec<&str> = s.split(':').collect();
    let nums: Option<Vec<f64>> = parts.iter().map(|p| p.trim().parse().ok()).collect();
    match nums.as_deref() {
        Some([lo, hi, step]) => Ok(GridAxis {
            lo: *lo,
            hi: *hi,
            step: *step,
        }),
        _ => Err(Failure::Input(format!(
            "--{flag} {s}: expected LO:HI:STEP, e.g. -100:50:5"
        ))),
    }
}

fn parse_impulses(s: &str) -> Result<Vec<f64>, Failure> {
    if s.contains(':') {
        let a = parse_axis("impulses", s)?;
        return a
            .values("impulses")
            .map_err(|e| Failure::Input(format!("--impulses {s}: {e}")));
    }
    s.split(',')
        .map(|p| {
            p.trim().parse::<f64>().map_err(|_| {
                Failure::Input(format!(
                    "--impulses {s}: `{p}` is not a number (expected LO:HI:STEP or a comma list)"
                ))
            })
        })
        .collect()
}

/// The gait, with the SHA-256 of its bytes for provenance.
fn load_gait(path: &Path) -> Result<(Gait, String), Failure> {
    let g = Gait::load(path).map_err(|e| Failure::Input(e.to_string()))?;
    let bytes = std::fs::read(path)
        .map_err(|e| Failure::Input(format!("{}: cannot read: {e}", path.display())))?;
    let hash = Sha256::digest(&bytes);
    let hex = hash.iter().map(|b| format!("{b:02x}")).collect();
    Ok((g, hex))
}

/// The output folder must not be a file, must not be inside a session folder (one holding
/// session.toml, an input of `run`), and no output may replace the gait.
fn check_out(out: &Path, gait: &Path, files: &[&str]) -> Result<(), Failure> {
    if out.exists() && !out.is_dir() {
        return Err(Failure::Input(format!(
            "--out {} exists and is not a folder",
            out.display()
        )));
    }
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let out_abs = abs(out);
    if let Some(s) = out_abs
        .ancestors()
        .find(|a| a.join("session.toml").is_file())
    {
        return Err(Failure::Input(format!(
            "--out {} is inside the session folder {}; gaitlab never writes into input folders",
            out.display(),
            s.display()
        )));
    }
    let gait_abs = std::fs::canonicalize(gait).unwrap_or_else(|_| abs(gait));
    for f in files {
        let p = out_abs.join(f);
        if std::fs::canonicalize(&p).unwrap_or(p) == gait_abs {
            return Err(Failure::Input(format!(
                "--out {}: writing {f} would replace the input gait {}",
                out.display(),
                gait.display()
            )));
        }
    }
    Ok(())
}

fn pool(jobs: Option<usize>) -> Result<rayon::ThreadPool, Failure> {
    if jobs == Some(0) {
        return Err(Failure::Input("--jobs must be at least 1".into()));
    }
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = jobs {
        b = b.num_threads(n);
    }
    b.build()
        .map_err(|e| Failure::Input(format!("cannot start {jobs:?} threads: {e}")))
}

/// The JSON document: what ran, on what, then the library's result.
#[derive(Serialize)]
struct Document<'a, T: Serialize> {
    scenario: &'static str,
    gaitlab_version: &'static str,
    /// The command line, for re-running.
    command: String,
    gait_path: String,
    gait_sha256: String,
    #[serde(flatten)]
    result: &'a T,
}

fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

fn write_outputs<T: Serialize>(
    out: &Path,
    json_name: &str,
    doc: &Document<'_, T>,
    figs: &[Figure],
) -> Result<(), Failure> {
    let mut text = serde_json::to_string_pretty(doc)
        .map_err(|e| Failure::Input(format!("{json_name}: cannot serialise: {e}")))?;
    text.push('\n');
    let write = |name: &str, bytes: &[u8]| {
        let p = out.join(name);
        atomic::write_file(&p, bytes)
            .map_err(|e| Failure::Input(format!("{}: cannot write: {e}", p.display())))
    };
    for f in figs {
        write(&f.file, &f.png)?;
    }
    write(json_name, text.as_bytes())
}

fn progress_bar(n: usize, quiet: bool) -> indicatif::ProgressBar {
    if quiet {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(n as u64);
    if let Ok(s) =
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} (eta {eta})")
    {
        pb.set_style(s);
    }
    pb
}

pub fn run(args: &ScenarioArgs) -> Result<Outcome, Failure> {
    match &args.command {
        ScenarioCommand::Stabilization(a) => stabilization(a),
        ScenarioCommand::Speed(a) => speed(a),
    }
}

fn stabilization(a: &StabilizationArgs) -> Result<Outcome, Failure> {
    let c = &a.common;
    let settings = StabilizationSettings {
        steps: c.steps,
        hip_dev_pct: parse_axis("hip-range", &a.hip_range)?,
        knee_dev_deg: parse_axis("knee-range", &a.knee_range)?,
        torque_limit_nm: a.torque_limit_nm,
        setpoint_rate_hz: c.setpoint_rate_hz,
        setpoint_metric_tau_s: c.setpoint_metric_tau_s,
        tolerance: a.tolerance,
        start_below_ground: a.start_below_ground.into(),
    };
    let files: Vec<String> = gaitlab_fit::scenario::ControllerKind::ALL
        .iter()
        .map(|&k| figures::stabilization::file(k))
        .chain(["stabilization.json".to_string()])
        .collect();
    check_out(
        &c.out,
        &c.gait,
        &files.iter().map(String::as_str).collect::<Vec<_>>(),
    )?;
    let (gait, sha) = load_gait(&c.gait)?;
    let pool = pool(c.jobs)?;
    let n = |axis: &GridAxis| ((axis.hi - axis.lo) / axis.step).round().max(0.0) as usize + 1;
    let pb = progress_bar(
        2 * n(&settings.hip_dev_pct) * n(&settings.knee_dev_deg),
        c.quiet,
    );
    let result = pool
        .install(|| run_stabilization(&gait, &settings, &|| pb.inc(1)))
        .map_err(|e| Failure::Input(format!("{}: {e}", c.gait.display())))?;
    pb.finish_and_clear();
    let figs = figures::stabilization::maps(&result)
        .map_err(|e| Failure::Input(format!("stabilization figures: cannot draw: {e}")))?;
    let doc = Document {
        scenario: "stabilization",
        gaitlab_version: env!("CARGO_PKG_VERSION"),
        command: command_line(),
        gait_path: c.gait.display().to_string(),
        gait_sha256: sha,
        result: &result,
    };
    write_outputs(&c.out, "stabilization.json", &doc, &figs)?;
    for s in &result.controllers {
        let r = |v: Option<gaitlab_fit::scenario::ValueRange>| {
            v.map_or("none".to_string(), |v| format!("[{}, {}]", v.lo, v.hi))
        };
        println!(
            "{}: tolerable hip {} %, knee {} deg; survived hip {} %, knee {} deg; {} of {} points tolerable",
            s.controller.name(),
            r(s.tolerable_hip_range_pct),
            r(s.tolerable_knee_range_deg),
            r(s.survived_hip_range_pct),
            r(s.survived_knee_range_deg),
            s.tolerable_points,
            s.grid_points
        );
    }
    print_setpoint_map(&result.gait, settings.setpoint_rate_hz);
    println!("wrote {}", c.out.join("stabilization.json").display());
    Ok(Outcome::AllOk)
}

fn speed(a: &SpeedArgs) -> Result<Outcome, Failure> {
    let c = &a.common;
    let settings = SpeedSettings {
        steps: c.steps,
        impulses_bw_s: parse_impulses(&a.impulses)?,
        push_off_from_step: a.from_step,
        steady_steps: a.steady_steps,
        setpoint_rate_hz: c.setpoint_rate_hz,
        setpoint_metric_tau_s: c.setpoint_metric_tau_s,
        tolerance: a.tolerance,
    };
    check_out(
        &c.out,
        &c.gait,
        &[
            "speed.json",
            figures::speed::STEPS_FILE,
            figures::speed::CADENCE_FILE,
            figures::speed::DELTA_FILE,
        ],
    )?;
    let (gait, sha) = load_gait(&c.gait)?;
    let pool = pool(c.jobs)?;
    let result = pool
        .install(|| run_speed(&gait, &settings))
        .map_err(|e| Failure::Input(format!("{}: {e}", c.gait.display())))?;
    let figs = figures::speed::figures(&result)
        .map_err(|e| Failure::Input(format!("speed figures: cannot draw: {e}")))?;
    let doc = Document {
        scenario: "speed",
        gaitlab_version: env!("CARGO_PKG_VERSION"),
        command: command_line(),
        gait_path: c.gait.display().to_string(),
        gait_sha256: sha,
        result: &result,
    };
    write_outputs(&c.out, "speed.json", &doc, &figs)?;
    for f in &result.fits {
        let failed = result
            .runs
            .iter()
            .filter(|r| r.controller == f.controller && !r.survived)
            .count();
        match (f.slope, f.r2) {
            (Some(s), Some(r2)) => println!(
                "{}: Δspeed = {s:.4} m/s per BW·s · impulse, R² {r2:.4} over {} runs ({failed} failed)",
                f.controller.name(),
                f.n
            ),
            _ => println!(
                "{}: no fit ({} surviving runs, {failed} failed)",
                f.controller.name(),
                f.n
            ),
        }
    }
    print_setpoint_map(&result.gait, settings.setpoint_rate_hz);
    println!("wrote {}", c.out.join("speed.json").display());
    Ok(Outcome::AllOk)
}

/// The set-point controller's own return map at the gait's fixed point: above 1 it drifts off
/// the nominal gait even undeviated, which explains its failures better than any grid point.
fn print_setpoint_map(gait: &gaitlab_fit::scenario::GaitInfo, rate_hz: Option<f64>) {
    let mut how = rate_hz.map_or("continuous".to_string(), |r| format!("held at {r} Hz"));
    if let Some(t) = gait.setpoint_metric_tau_s {
        how.push_str(&format!(", metric τ {t} s"));
    }
    match gait.setpoint_spectral_radius {
        Some(rho) if rho >= 1.0 => println!(
            "set-point map ({how}): spectral radius {rho:.3} at the gait's fixed point — unstable, the set-point controller leaves even the undeviated gait"
        ),
        Some(rho) => {
            println!("set-point map ({how}): spectral radius {rho:.3} at the gait's fixed point")
        }
        None => println!("set-point map ({how}): its Jacobian could not be evaluated"),
    }
}
