//! `gaitlab gait design|show`: design a stable periodic gait of the biped (thesis §2.3.3) and
//! draw one (thesis Figure 8 and the GRF over a cycle). The science is
//! `gaitlab_fit::gait::design`; this reads the inputs, runs the design on a rayon pool of
//! `--jobs` threads, and writes gait.json (schema: docs/outputs.md) and the figures atomically.
//!
//! Exit codes: 0 a gait was written; 1 bad input (file, field, flag); 2 the design ran but
//! found no feasible gait (nothing is written to `--out`; the violated constraints go to
//! stderr and, with `--report`, to a JSON report).

use super::{Failure, Outcome};
use crate::atomic;
use crate::figures;
use gaitlab_fit::biped::{BipedParams, Dynamics, TouchdownModel};
use gaitlab_fit::control::{Coordination, Gains};
use gaitlab_fit::gait::Gait;
use gaitlab_fit::gait::design::{
    ACCEPT_VIOLATION, DesignError, DesignOutcome, DesignSettings, GaitDesign,
    compliant_default_guess, default_guess, design, design_constraint_names, encode, table2,
};
use gaitlab_fit::gait::metrics::GaitMetrics;
use gaitlab_fit::optim::sqp::{IterationRecord, Start};
use serde::Serialize;
use serde_json::json;
use sha2::{Digest, Sha256};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args)]
pub struct GaitArgs {
    #[command(subcommand)]
    pub command: GaitCommand,
}

#[derive(clap::Subcommand)]
pub enum GaitCommand {
    /// Design a stable periodic gait (thesis §2.3.3): SQP on the Bézier coefficients (the AL
    /// fixed point solved by Newton at every evaluation), min Σ∫u² dt / step length subject
    /// to speed, step length, stability, range-of-motion and contact constraints; writes
    /// gait.json.
    Design(DesignArgs),
    /// Draw a gait: DIR/gait_cycle.png (thesis Fig. 8), DIR/gait_grf.png and
    /// DIR/gait_summary.json (metrics against Table 2).
    Show(ShowArgs),
}

#[derive(clap::Args)]
pub struct DesignArgs {
    /// Model parameters (TOML; missing keys take Table 1's "Model" column). Default: the
    /// `--from` gait's model, else Table 1.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Target average speed, m/s (default: the settings', 0.846 = Table 2's step × cadence).
    #[arg(long, allow_hyphen_values = true)]
    pub speed: Option<f64>,
    /// Target mean step length, m (default: the settings', Table 2's 0.5).
    #[arg(long, conflicts_with = "free_step_length", allow_hyphen_values = true)]
    pub step_length: Option<f64>,
    /// Leave the step length free (no step-length equality).
    #[arg(long)]
    pub free_step_length: bool,
    /// Start from this gait.json (its patterns and fixed point) instead of the default guess
    /// (fit/models/design_start_075.json, a 0.75 m/s periodic gait; with a `touchdown =
    /// "compliant"` model fit/models/compliant_start_096.json); its gains are kept. Or from
    /// the `--report` of a design that stopped infeasible: it goes on from that design's last
    /// point, with its model and gains.
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// SQP iteration limit (per design phase).
    #[arg(long)]
    pub max_iterations: Option<usize>,
    /// Design settings (TOML with the fields of `DesignSettings`, docs/outputs.md; missing
    /// keys take the defaults). Flags override it.
    #[arg(long)]
    pub settings: Option<PathBuf>,
    /// Threads for the finite-difference gradients (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// When the design is infeasible, write the report (constraints, z, status) here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Output gait.json.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(clap::Args)]
pub struct ShowArgs {
    /// The gait (gait.json).
    pub gait: PathBuf,
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: &GaitArgs) -> Result<Outcome, Failure> {
    match &args.command {
        GaitCommand::Design(a) => design_cmd(a),
        GaitCommand::Show(a) => show(a),
    }
}

fn abs(p: &Path) -> PathBuf {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}

/// A path's canonical form, or (when it does not exist yet) its absolute form.
fn canon(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| abs(p))
}

/// No output inside a session folder (one holding session.toml, an input of `run`).
fn refuse_session_folder(flag: &str, out: &Path) -> Result<(), Failure> {
    if let Some(s) = abs(out)
        .ancestors()
        .skip(1)
        .find(|a| a.join("session.toml").is_file())
    {
        return Err(Failure::Input(format!(
            "{flag} {} is inside the session folder {}; gaitlab never writes into input folders",
            out.display(),
            s.display()
        )));
    }
    Ok(())
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The gait, with the SHA-256 of its bytes.
fn load_gait(path: &Path) -> Result<(Gait, String), Failure> {
    let (text, sha) = read_with_sha(path)?;
    Ok((parse_gait(path, &text)?, sha))
}

/// A file's UTF-8 text and the SHA-256 of its bytes (provenance names its inputs by it).
fn read_with_sha(path: &Path) -> Result<(String, String), Failure> {
    let bytes = std::fs::read(path)
        .map_err(|e| Failure::Input(format!("{}: cannot read: {e}", path.display())))?;
    let sha = sha256_hex(&bytes);
    let text = String::from_utf8(bytes)
        .map_err(|_| Failure::Input(format!("{}: not UTF-8 text", path.display())))?;
    Ok((text, sha))
}

fn parse_gait(path: &Path, text: &str) -> Result<Gait, Failure> {
    Gait::from_json(text, &path.display().to_string()).map_err(|e| Failure::Input(e.to_string()))
}

/// A `--from` start: a gait.json, or the report of an infeasible design (its last point).
struct FromStart {
    model: BipedParams,
    z: Vec<f64>,
    gains: Gains,
    sha: String,
    /// A report resumed (else a gait).
    resumed: bool,
}

impl FromStart {
    /// provenance's `start.kind`.
    fn kind(&self) -> &'static str {
        if self.resumed { "from_report" } else { "from" }
    }

    fn what(&self) -> &'static str {
        if self.resumed { "report" } else { "gait" }
    }
}

fn load_from(path: &Path) -> Result<FromStart, Failure> {
    let (text, sha) = read_with_sha(path)?;
    let is_report = serde_json::from_str::<serde_json::Value>(&text)
        .is_ok_and(|v| v["tool"] == "gaitlab gait design" && v["outcome"] == "infeasible");
    if !is_report {
        let g = parse_gait(path, &text)?;
        return Ok(FromStart {
            model: g.model,
            z: encode(&g.coordination, &g.fixed_point),
            gains: g.coordination.gains,
            sha,
            resumed: false,
        });
    }
    #[derive(serde::Deserialize)]
    struct Resumable {
        model: BipedParams,
        gains: Gains,
        z: Vec<f64>,
    }
    let r: Resumable = serde_json::from_str(&text).map_err(|e| {
        Failure::Input(format!(
            "{}: an infeasibility report without a resumable point (needs `model`, `gains` and `z`; reports of earlier gaitlab versions lack the first two): {e}",
            path.display()
        ))
    })?;
    let n = gaitlab_fit::gait::design::Layout::N;
    if r.z.len() != n || !r.z.iter().all(|v| v.is_finite()) {
        return Err(Failure::Input(format!(
            "{}: field `z`: expected {n} finite numbers, found {}",
            path.display(),
            r.z.len()
        )));
    }
    r.model
        .validate()
        .map_err(|e| Failure::Input(format!("{}: field `model`: {e}", path.display())))?;
    Ok(FromStart {
        model: r.model,
        z: r.z,
        gains: r.gains,
        sha,
        resumed: true,
    })
}

fn read_text(path: &Path) -> Result<String, Failure> {
    std::fs::read_to_string(path)
        .map_err(|e| Failure::Input(format!("{}: cannot read: {e}", path.display())))
}

/// Settings from the TOML (if any) with the flags on top, checked.
fn settings(a: &DesignArgs) -> Result<DesignSettings, Failure> {
    let mut s = match &a.settings {
        Some(p) => toml::from_str::<DesignSettings>(&read_text(p)?).map_err(|e| {
            Failure::Input(format!(
                "{}: not a design settings TOML: {}",
                p.display(),
                e.to_string().trim_end()
            ))
        })?,
        None => DesignSettings::default(),
    };
    if let Some(v) = a.speed {
        s.speed_m_s = v;
    }
    if let Some(v) = a.step_length {
        s.step_length_m = Some(v);
    }
    if a.free_step_length {
        s.step_length_m = None;
    }
    if let Some(n) = a.max_iterations {
        s.max_iterations = n;
    }
    let src = a
        .settings
        .as_ref()
        .map_or("settings".to_string(), |p| p.display().to_string());
    let bad = |field: &str, what: &str| {
        Failure::Input(format!(
            "{src}: field `{field}` (or its flag): expected {what}"
        ))
    };
    s.validate().map_err(|(field, what)| bad(field, what))?;
    Ok(s)
}

fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

/// How much a constraint is violated: |c| for an equality, max(0, −c) for an inequality.
fn violation(is_eq: bool, v: f64) -> f64 {
    if is_eq { v.abs() } else { (-v).max(0.0) }
}

/// The constraint table as JSON rows with their kind.
fn constraint_rows(s: &DesignSettings, table: &[(String, f64, f64)]) -> Vec<serde_json::Value> {
    let (eq, _) = design_constraint_names(s);
    table
        .iter()
        .enumerate()
        .map(|(k, (name, value, multiplier))| {
            let is_eq = k < eq.len();
            json!({
                "name": name,
                "kind": if is_eq { "equality" } else { "inequality" },
                "value": value,
                "multiplier": multiplier,
                "violation": violation(is_eq, *value),
            })
        })
        .collect()
}

/// Total function evaluations over the log's solves (the design runs up to two SQP solves;
/// each restarts its iteration and evaluation counters), with the last solve's final count.
fn total_evaluations(log: &[IterationRecord], last_solve: usize) -> usize {
    let mut total = 0;
    let mut prev: Option<&IterationRecord> = None;
    for r in log {
        if let Some(p) = prev
            && r.iteration <= p.iteration
        {
            total += p.evaluations;
        }
        prev = Some(r);
    }
    total + last_solve
}

/// Number of SQP solves in the log (each restarts `iteration`: the two phases and their
/// restoration solves).
fn solves(log: &[IterationRecord]) -> usize {
    1 + log
        .windows(2)
        .filter(|w| w[1].iteration <= w[0].iteration)
        .count()
}

fn design_cmd(a: &DesignArgs) -> Result<Outcome, Failure> {
    refuse_session_folder("--out", &a.out)?;
    if a.out.is_dir() {
        return Err(Failure::Input(format!(
            "--out {} is a folder; expected the gait.json file to write",
            a.out.display()
        )));
    }
    if let Some(f) = &a.from
        && canon(f) == canon(&a.out)
    {
        return Err(Failure::Input(format!(
            "--out {} would overwrite the --from gait; write the new gait elsewhere",
            a.out.display()
        )));
    }
    if let Some(r) = &a.report {
        refuse_session_folder("--report", r)?;
        if canon(r) == canon(&a.out) || a.from.as_ref().is_some_and(|f| canon(f) == canon(r)) {
            return Err(Failure::Input(format!(
                "--report {} must differ from --out and --from",
                r.display()
            )));
        }
    }
    if a.jobs == Some(0) {
        return Err(Failure::Input("--jobs must be at least 1".into()));
    }
    let settings = settings(a)?;
    let from = match &a.from {
        Some(p) => Some((p, load_from(p)?)),
        None => None,
    };
    let (model, model_source) = match (&a.model, &from) {
        (Some(p), _) => {
            let m = BipedParams::from_toml(&read_text(p)?)
                .map_err(|e| Failure::Input(format!("{}: {e}", p.display())))?;
            (m, p.display().to_string())
        }
        (None, Some((p, f))) => (f.model, format!("the --from {} {}", f.what(), p.display())),
        (None, None) => (
            BipedParams::default(),
            "Table 1 defaults (fit/models/thesis_table1.toml)".to_string(),
        ),
    };
    // the start, its provenance and how an error names it
    let (z0, gains, start_doc, start_name): (Vec<f64>, Gains, serde_json::Value, String) =
        match &from {
            Some((p, f)) => (
                f.z.clone(),
                f.gains,
                json!({"kind": f.kind(), "path": p.display().to_string(), "sha256": f.sha}),
                format!("--from {}", p.display()),
            ),
            None if model.touchdown == TouchdownModel::Compliant => {
                let (z, gains) = compliant_default_guess();
                (
                    z,
                    gains,
                    json!({"kind": "default_guess", "description": "the compliant model's default guess, fit/models/compliant_start_096.json: the D-SLIP walker's 0.96 m/s fixed point continued to Table 1's leg masses (unstable, |u| up to 243 N m, the assisted foot under the ground in mid-swing)"}),
                    "the compliant model's default guess (fit/models/compliant_start_096.json)"
                        .to_string(),
                )
            }
            None => (
                default_guess(),
                Coordination::reference().gains,
                json!({"kind": "default_guess", "description": "the 0.75 m/s periodic gait of fit/models/design_start_075.json (found from the reference gait G3 by speed continuation)"}),
                "the default guess (fit/models/design_start_075.json)".to_string(),
            ),
        };

    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = a.jobs {
        b = b.num_threads(n);
    }
    let pool = b
        .build()
        .map_err(|e| Failure::Input(format!("cannot start {:?} threads: {e}", a.jobs)))?;
    let pb = if a.quiet || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        let pb = indicatif::ProgressBar::new_spinner();
        if let Ok(s) = indicatif::ProgressStyle::with_template(
            "{spinner} SQP iteration {pos}, {elapsed}: {msg}",
        ) {
            pb.set_style(s);
        }
        pb.enable_steady_tick(std::time::Duration::from_millis(200));
        pb
    };
    // the iteration log as it happens (an infeasible design returns no log)
    let seen = std::sync::Mutex::new(Vec::<IterationRecord>::new());
    let on_iter = |r: &IterationRecord| {
        if let Ok(mut v) = seen.lock() {
            v.push(r.clone());
        }
        pb.inc(1);
        pb.set_message(format!("f = {:.5}, violation = {:.2e}", r.f, r.violation));
    };
    let mut problem = GaitDesign::new(model, gains, settings);
    let t0 = Instant::now();
    let result = pool.install(|| {
        design(
            &mut problem,
            &Start {
                x: z0.clone(),
                ..Default::default()
            },
            &on_iter,
        )
    });
    let wall_s = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let log = seen.into_inner().unwrap_or_default();

    match result {
        Ok(outcome) => {
            let ctx = Context {
                settings,
                model_source,
                start: start_doc,
                wall_s,
                jobs: pool.current_num_threads(),
                command: command_line(),
            };
            write_designed(&a.out, outcome, &ctx)?;
            Ok(Outcome::AllOk)
        }
        Err(DesignError::Infeasible {
            status,
            violation: worst_v,
            worst,
            constraints,
            z,
        }) => {
            let (eq, _) = design_constraint_names(&settings);
            let mut violated: Vec<(f64, &str, f64)> = constraints
                .iter()
                .enumerate()
                .map(|(k, (n, v, _))| (violation(k < eq.len(), *v), n.as_str(), *v))
                .filter(|(viol, _, _)| *viol > ACCEPT_VIOLATION)
                .collect();
            violated.sort_by(|x, y| y.0.total_cmp(&x.0));
            eprintln!(
                "gaitlab gait design: no feasible gait: the optimiser stopped ({status:?}) after {wall_s:.1} s with \
                 largest violation {worst_v:.3e} ({worst}); nothing was written to {}",
                a.out.display()
            );
            eprintln!(
                "violated constraints (violation = |c| for equalities, −c for inequalities c ≥ 0; accepted ≤ {ACCEPT_VIOLATION:e}):"
            );
            for (viol, n, v) in &violated {
                eprintln!("  {n:<26} violation {viol:.3e}  (value {v:.3e})");
            }
            if let Some(r) = &a.report {
                let doc = json!({
                    "tool": "gaitlab gait design",
                    "gaitlab_version": env!("CARGO_PKG_VERSION"),
                    "command": command_line(),
                    "outcome": "infeasible",
                    "status": status,
                    "largest_violation": worst_v,
                    "worst_constraint": worst,
                    "settings": settings,
                    "model_source": model_source,
                    "model": model,
                    "gains": gains,
                    "start": start_doc,
                    "wall_time_s": wall_s,
                    "jobs": pool.current_num_threads(),
                    "sqp": {
                        "status": status,
                        "solves": solves(&log),
                        "iterations": log.len(),
                    },
                    "constraints": constraint_rows(&settings, &constraints),
                    "z": z,
                    "iteration_log": log,
                });
                let mut text = serde_json::to_string_pretty(&doc)
                    .map_err(|e| Failure::Input(format!("report: cannot serialise: {e}")))?;
                text.push('\n');
                atomic::write_file(r, text.as_bytes())
                    .map_err(|e| Failure::Input(format!("{}: cannot write: {e}", r.display())))?;
                eprintln!("wrote the infeasibility report {}", r.display());
            }
            Ok(Outcome::SomeFailed)
        }
        Err(e @ DesignError::Final(_)) => {
            eprintln!(
                "gaitlab gait design: {e}; nothing was written to {}",
                a.out.display()
            );
            Ok(Outcome::SomeFailed)
        }
        Err(e @ DesignError::Sqp(_)) => Err(Failure::Input(format!(
            "{e} (start: {start_name}; a start must walk with the model, e.g. --from a gait of it)"
        ))),
    }
}

/// What gait.json's provenance records besides the outcome.
struct Context {
    settings: DesignSettings,
    model_source: String,
    start: serde_json::Value,
    wall_s: f64,
    jobs: usize,
    command: String,
}

/// The designed gait's provenance (docs/outputs.md).
fn provenance(outcome: &DesignOutcome, ctx: &Context) -> serde_json::Value {
    let log = &outcome.sqp.log;
    json!({
        "tool": "gaitlab gait design",
        "gaitlab_version": env!("CARGO_PKG_VERSION"),
        "command": ctx.command,
        "settings": ctx.settings,
        "model_source": ctx.model_source,
        "start": ctx.start,
        "sqp": {
            "status": outcome.sqp.status,
            "solves": solves(log),
            "iterations": log.len(),
            "evaluations": total_evaluations(log, outcome.sqp.evaluations),
        },
        "wall_time_s": ctx.wall_s,
        "jobs": ctx.jobs,
        "constraints": constraint_rows(&ctx.settings, &outcome.constraints),
        "iteration_log": log,
    })
}

/// Fills the provenance, writes gait.json atomically and prints the summary.
fn write_designed(out: &Path, outcome: DesignOutcome, ctx: &Context) -> Result<(), Failure> {
    let mut gait = outcome.gait.clone();
    gait.provenance = provenance(&outcome, ctx);
    atomic::write_file(out, gait.to_json().as_bytes())
        .map_err(|e| Failure::Input(format!("{}: cannot write: {e}", out.display())))?;
    print_summary(&gait);
    let log = &outcome.sqp.log;
    println!(
        "SQP {:?}: {} iterations in {} solve(s), {} evaluations, {:.1} s",
        outcome.sqp.status,
        log.len(),
        solves(log),
        total_evaluations(log, outcome.sqp.evaluations),
        ctx.wall_s
    );
    println!("wrote {}", out.display());
    Ok(())
}

/// One row of the Table 2 comparison.
#[derive(Serialize)]
pub struct Table2Row {
    pub metric: &'static str,
    pub unit: &'static str,
    pub gait: f64,
    pub table2: f64,
    /// (gait − Table 2) / Table 2.
    pub relative_difference: f64,
}

/// The gait's metrics beside Table 2 of the thesis.
pub fn table2_rows(m: &GaitMetrics) -> Vec<Table2Row> {
    [
        ("speed_m_s", "m/s", m.speed_m_s, table2::SPEED_M_S),
        ("step_length_m", "m", m.step_length_m, table2::STEP_LENGTH_M),
        (
            "cadence_steps_min",
            "steps/min",
            m.cadence_steps_min,
            table2::CADENCE_STEPS_MIN,
        ),
        ("stance_pct", "%", m.stance_pct, table2::STANCE_PCT),
        ("peak_hip_deg", "deg", m.peak_hip_deg, table2::PEAK_HIP_DEG),
        (
            "peak_knee_deg",
            "deg",
            m.peak_knee_deg,
            table2::PEAK_KNEE_DEG,
        ),
    ]
    .into_iter()
    .map(|(metric, unit, gait, t2)| Table2Row {
        metric,
        unit,
        gait,
        table2: t2,
        relative_difference: (gait - t2) / t2,
    })
    .collect()
}

fn print_summary(g: &Gait) {
    let m = &g.metrics;
    println!(
        "gait: speed {:.4} m/s, step {:.4} m (assisted {:.4}, unassisted {:.4}), cadence {:.2} steps/min, stance {:.2} %",
        m.speed_m_s,
        m.step_length_m,
        m.step_length_assisted_m,
        m.step_length_unassisted_m,
        m.cadence_steps_min,
        m.stance_pct
    );
    println!(
        "peaks: hip {:.2} deg, knee {:.2} deg, |u1| {:.2}, |u2| {:.2}, |u3| {:.2} N·m; vertical GRF humps {} / {} (assisted / unassisted)",
        m.peak_hip_deg,
        m.peak_knee_deg,
        m.peak_torque.hip_assisted_nm,
        m.peak_torque.knee_assisted_nm,
        m.peak_torque.hip_unassisted_nm,
        m.vertical_grf_peaks_assisted,
        m.vertical_grf_peaks_unassisted
    );
    println!(
        "spectral radius {:.4}, fixed-point residual {:.2e}, cost {:.2} N²·s",
        g.spectral_radius, g.fixed_point_residual, g.cost
    );
    println!("Table 2 comparison:");
    for r in table2_rows(m) {
        println!(
            "  {:<18} {:>9.4} vs {:>7.3} {:<9} ({:+.1} %)",
            r.metric,
            r.gait,
            r.table2,
            r.unit,
            100.0 * r.relative_difference
        );
    }
}

/// gait_summary.json.
#[derive(Serialize)]
struct Summary<'a> {
    gaitlab_version: &'static str,
    command: String,
    gait_path: String,
    gait_sha256: String,
    spectral_radius: f64,
    fixed_point_residual: f64,
    cost: f64,
    metrics: &'a GaitMetrics,
    /// The events of the drawn cycle, s from its AL.
    events: Vec<EventTime>,
    table2: Vec<Table2Row>,
    figures: Vec<FigureEntry>,
}

#[derive(Serialize)]
struct EventTime {
    event: &'static str,
    t_s: f64,
}

#[derive(Serialize)]
struct FigureEntry {
    file: String,
    title: String,
    caption: String,
    width_px: u32,
    height_px: u32,
}

const SUMMARY_FILE: &str = "gait_summary.json";

fn show(a: &ShowArgs) -> Result<Outcome, Failure> {
    if a.out.exists() && !a.out.is_dir() {
        return Err(Failure::Input(format!(
            "--out {} exists and is not a folder",
            a.out.display()
        )));
    }
    refuse_session_folder("--out", &a.out.join("x"))?;
    let gait_c = canon(&a.gait);
    for f in [
        figures::gait::CYCLE_FILE,
        figures::gait::GRF_FILE,
        SUMMARY_FILE,
    ] {
        if canon(&a.out.join(f)) == gait_c {
            return Err(Failure::Input(format!(
                "--out {}: writing {f} would replace the input gait {}",
                a.out.display(),
                a.gait.display()
            )));
        }
    }
    let (gait, sha) = load_gait(&a.gait)?;
    let r = gaitlab_fit::gait::solve::cycle(
        &Dynamics::new(gait.model),
        &gait.coordination_controller(),
        gait.run_options(),
        &gait.fixed_point,
    );
    if let Some(f) = &r.failure {
        return Err(Failure::Input(format!(
            "{}: the gait does not complete a cycle with its stored controller: {f}",
            a.gait.display()
        )));
    }
    if r.steps.len() < 2 {
        return Err(Failure::Input(format!(
            "{}: the gait's cycle has {} steps, expected 2",
            a.gait.display(),
            r.steps.len()
        )));
    }
    let figs = figures::gait::figures(&gait, &r)
        .map_err(|e| Failure::Input(format!("gait figures: cannot draw: {e}")))?;
    let summary = Summary {
        gaitlab_version: env!("CARGO_PKG_VERSION"),
        command: command_line(),
        gait_path: a.gait.display().to_string(),
        gait_sha256: sha,
        spectral_radius: gait.spectral_radius,
        fixed_point_residual: gait.fixed_point_residual,
        cost: gait.cost,
        metrics: &gait.metrics,
        events: figures::gait::events(&r)
            .iter()
            .map(|&(event, t_s)| EventTime { event, t_s })
            .collect(),
        table2: table2_rows(&gait.metrics),
        figures: figs
            .iter()
            .map(|f| FigureEntry {
                file: f.file.clone(),
                title: f.title.clone(),
                caption: f.caption.clone(),
                width_px: f.width_px,
                height_px: f.height_px,
            })
            .collect(),
    };
    let mut text = serde_json::to_string_pretty(&summary)
        .map_err(|e| Failure::Input(format!("{SUMMARY_FILE}: cannot serialise: {e}")))?;
    text.push('\n');
    let write = |name: &str, bytes: &[u8]| {
        let p = a.out.join(name);
        atomic::write_file(&p, bytes)
            .map_err(|e| Failure::Input(format!("{}: cannot write: {e}", p.display())))
    };
    for f in &figs {
        write(&f.file, &f.png)?;
    }
    write(SUMMARY_FILE, text.as_bytes())?;
    print_summary(&gait);
    println!("wrote {}", a.out.display());
    Ok(Outcome::AllOk)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gaitlab_fit::gait::reference_gait;
    use gaitlab_fit::optim::sqp::{Evaluation, SqpResult, SqpStatus};

    fn record(iteration: usize, evaluations: usize) -> IterationRecord {
        IterationRecord {
            iteration,
            f: 1.0,
            violation: 0.0,
            kkt: 0.0,
            step: 0.0,
            alpha: 1.0,
            rho: 10.0,
            elastic: false,
            evaluations,
        }
    }

    #[test]
    fn evaluations_add_up_over_the_two_design_solves() {
        // solve 1: iterations 0..=2, 40 evaluations at its last record; solve 2 restarts
        let log = [
            record(0, 18),
            record(1, 30),
            record(2, 40),
            record(0, 18),
            record(1, 29),
        ];
        assert_eq!(solves(&log), 2);
        assert_eq!(total_evaluations(&log, 31), 40 + 31);
        assert_eq!(solves(&log[..3]), 1);
        assert_eq!(total_evaluations(&log[..3], 41), 41);
    }

    /// The success path on a gait the design did not produce (the reference G3, with a
    /// synthetic SQP result): gait.json is the gait with its provenance filled.
    #[test]
    fn a_designed_gait_is_written_with_its_provenance() {
        let g = reference_gait().unwrap();
        let settings = DesignSettings::default();
        let (eq, ineq) = design_constraint_names(&settings);
        let constraints: Vec<(String, f64, f64)> = eq
            .iter()
            .map(|n| (n.to_string(), -1e-9, 0.5))
            .chain(ineq.iter().map(|n| (n.to_string(), 0.25, 0.0)))
            .collect();
        let outcome = DesignOutcome {
            gait: g.clone(),
            sqp: SqpResult {
                status: SqpStatus::Converged,
                x: default_guess(),
                value: Evaluation {
                    f: 1.0,
                    eq: vec![0.0; eq.len()],
                    ineq: vec![0.25; ineq.len()],
                },
                lambda_eq: vec![0.5; eq.len()],
                lambda_ineq: vec![0.0; ineq.len()],
                log: vec![record(0, 18), record(1, 30), record(0, 18)],
                hessian: vec![],
                rho: 10.0,
                evaluations: 25,
            },
            constraints,
        };
        let ctx = Context {
            settings,
            model_source: "Table 1".into(),
            start: json!({"kind": "default_guess"}),
            wall_s: 1.5,
            jobs: 2,
            command: "gaitlab gait design --out g.json".into(),
        };
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("g.json");
        assert!(write_designed(&out, outcome, &ctx).is_ok());
        let back = Gait::load(&out).unwrap();
        assert_eq!(back.metrics, g.metrics);
        assert_eq!(back.fixed_point, g.fixed_point);
        let p = &back.provenance;
        assert_eq!(p["tool"], "gaitlab gait design");
        assert_eq!(p["gaitlab_version"], env!("CARGO_PKG_VERSION"));
        assert_eq!(p["command"], "gaitlab gait design --out g.json");
        assert_eq!(p["settings"]["speed_m_s"], settings.speed_m_s);
        assert_eq!(p["start"]["kind"], "default_guess");
        assert_eq!(p["sqp"]["status"], "converged");
        assert_eq!(p["sqp"]["solves"], 2);
        assert_eq!(p["sqp"]["iterations"], 3);
        assert_eq!(p["sqp"]["evaluations"], 30 + 25);
        assert_eq!(p["wall_time_s"], 1.5);
        assert_eq!(p["jobs"], 2);
        let rows = p["constraints"].as_array().unwrap();
        assert_eq!(rows.len(), eq.len() + ineq.len());
        assert_eq!(rows[0]["name"], "speed");
        assert_eq!(rows[0]["kind"], "equality");
        assert_eq!(rows[0]["violation"], 1e-9);
        assert_eq!(rows[eq.len()]["kind"], "inequality");
        assert_eq!(rows[eq.len()]["violation"], 0.0);
        assert_eq!(p["iteration_log"].as_array().unwrap().len(), 3);
        assert_eq!(p["iteration_log"][1]["evaluations"], 30);
        // every provenance field is documented in docs/outputs.md's gait design section
        let doc = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/outputs.md"),
        )
        .unwrap();
        let start = doc.find("## `gaitlab gait design").unwrap();
        let end = doc[start + 3..]
            .find("\n## ")
            .map_or(doc.len(), |e| start + 3 + e);
        let section = &doc[start..end];
        fn keys(v: &serde_json::Value, out: &mut Vec<String>) {
            match v {
                serde_json::Value::Object(m) => m.iter().for_each(|(k, x)| {
                    out.push(k.clone());
                    keys(x, out);
                }),
                serde_json::Value::Array(a) => a.iter().for_each(|x| keys(x, out)),
                _ => {}
            }
        }
        let mut ks = Vec::new();
        keys(p, &mut ks);
        for k in ks {
            assert!(
                section.contains(&format!("`{k}`")) || section.contains(&format!("`{k}[]`")),
                "provenance field `{k}` is not documented in docs/outputs.md"
            );
        }
    }

    #[test]
    fn table2_rows_are_relative_to_the_thesis() {
        let m = GaitMetrics {
            speed_m_s: 0.9515,
            step_length_m: 0.5,
            cadence_steps_min: 101.5,
            stance_pct: 56.7,
            peak_hip_deg: 32.7,
            peak_knee_deg: 62.2,
            ..GaitMetrics::default()
        };
        let r = table2_rows(&m);
        assert_eq!(r[0].metric, "speed_m_s");
        assert!((r[0].relative_difference - 0.1).abs() < 1e-12);
        assert_eq!(r[1].relative_difference, 0.0);
        assert!((r[3].relative_difference + 0.1).abs() < 1e-12);
    }
}
