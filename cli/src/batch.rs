//! The per-session pipeline of `gaitlab process` and `gaitlab run`, and the batch around it:
//! load every session, refuse duplicate ids, then per session (in parallel) read every
//! trial, analyse, and run the requested stages — `process` (summary.json and the tables),
//! `fit` (the model fit, `fit/`), `export` (the fitted controller, `export/`) and `report`
//! (figures/*.png and report.html).
//!
//! One session's failure is its own: it is returned as that session's outcome, never a panic
//! or an early exit of the batch. `run` also keeps a stage's outputs when the session's inputs
//! are unchanged since they were written (a content hash kept in `DIR/<id>/.inputs-hash`),
//! unless forced; the export is redone whenever the fit was.

use crate::atomic;
use crate::controller_export;
use crate::figures::{self, SessionFigures};
use crate::report;
use crate::subject_fit;
use crate::tables::Table;
use gaitlab_analysis::pipeline::{
    AnalysisSettings, SessionSummary, TrialAnalysis, analyse_trial, summarise_session,
};
use gaitlab_fit::export::DEFAULT_SETPOINT_RATE_HZ;
use gaitlab_ingest::read::read_trial;
use gaitlab_ingest::session::{Session, SessionError, load_session};
use gaitlab_ingest::trial::Side;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// The stages that exist, in the order they run: the report comes last so it can show the
/// fit and the exported controller parameters.
pub const STAGES: [&str; 4] = ["process", "fit", "export", "report"];

/// Which stages to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Stages {
    /// summary.json and the tables.
    pub process: bool,
    /// The model fit (fit/: subject_fit.json, gait.json, Fig. 9, Table 2).
    pub fit: bool,
    /// The controller export of the fitted gait (export/: controller.json, CSV, MCAP).
    pub export: bool,
    /// figures/*.png and report.html.
    pub report: bool,
}

impl Stages {
    pub const PROCESS: Stages = Stages {
        process: true,
        fit: false,
        export: false,
        report: false,
    };

    /// Parses a comma-separated list such as `process,report`; an unknown or empty list is
    /// an error naming the valid stages.
    pub fn parse(list: &str) -> Result<Stages, String> {
        let mut s = Stages::default();
        for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            match name {
                "process" => s.process = true,
                "fit" => s.fit = true,
                "export" => s.export = true,
                "report" => s.report = true,
                other => {
                    return Err(format!(
                        "unknown stage \"{other}\" in --stages; the stages are: {}",
                        STAGES.join(", ")
                    ));
                }
            }
        }
        if s.names().is_empty() {
            return Err(format!(
                "--stages names no stage; the stages are: {}",
                STAGES.join(", ")
            ));
        }
        Ok(s)
    }

    /// The selected stages' names, in run order.
    pub fn names(&self) -> Vec<&'static str> {
        STAGES.iter().copied().filter(|n| self.has(n)).collect()
    }

    fn has(&self, name: &str) -> bool {
        match name {
            "process" => self.process,
            "fit" => self.fit,
            "export" => self.export,
            "report" => self.report,
            _ => false,
        }
    }
}

/// How a batch runs.
pub struct BatchOptions {
    pub settings: AnalysisSettings,
    pub stages: Stages,
    /// Keep outputs whose inputs are unchanged (`run`), recording the inputs' hash; `process`
    /// always recomputes and leaves the record alone.
    pub skip_unchanged: bool,
    /// Recompute even when the inputs are unchanged (`run --force`).
    pub force: bool,
    pub feedback: Feedback,
}

/// What the user sees while a batch runs (stderr; stdout is for results).
pub enum Feedback {
    /// Nothing but the final errors.
    Quiet,
    /// One line per session event (stderr is not a terminal: CI logs, pipes).
    Log,
    /// One progress bar per running session (stderr is a terminal).
    Bars(MultiProgress),
}

/// How one session went.
#[derive(Serialize)]
pub struct SessionOutcome {
    pub folder: PathBuf,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub id: Option<String>,
    /// `ok`, or `failed` when the session or one of its trials could not be processed.
    pub status: &'static str,
    pub errors: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub output: Option<PathBuf>,
    /// The session's report.html, when the report stage produced (or kept) it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub report: Option<PathBuf>,
    /// Each requested stage: `written`, `unchanged` (kept: same inputs), or `failed`.
    pub stages: BTreeMap<&'static str, &'static str>,
    pub seconds: f64,
    /// The session's summary.json as written (or as kept on disk when unchanged).
    #[serde(skip)]
    pub summary: Option<serde_json::Value>,
    /// The session's fit/subject_fit.json, when the fit is current (made from these inputs).
    #[serde(skip)]
    pub fit: Option<serde_json::Value>,
}

impl SessionOutcome {
    fn failed(folder: &Path, errors: Vec<String>, t0: Instant) -> SessionOutcome {
        SessionOutcome {
            folder: folder.to_path_buf(),
            id: None,
            status: "failed",
            errors,
            output: None,
            report: None,
            stages: BTreeMap::new(),
            seconds: t0.elapsed().as_secs_f64(),
            summary: None,
            fit: None,
        }
    }

    /// The id, or the folder for a session whose session.toml could not be read.
    pub fn name(&self) -> String {
        self.id
            .clone()
            .unwrap_or_else(|| self.folder.display().to_string())
    }

    /// True when every stage was kept from an earlier run.
    pub fn unchanged(&self) -> bool {
        !self.stages.is_empty() && self.stages.values().all(|s| *s == "unchanged")
    }
}

/// Runs the requested stages over every session folder; returns the outcomes in folder order.
///
/// Sessions run [`rayon::current_num_threads`] at a time (`--jobs`), each on a worker thread
/// of its own with a rayon pool of its own of as many threads, which its parallel work (the
/// trials, the fit's finite differences) runs in. Why not one shared pool with the sessions as
/// its tasks: a session's thread waiting on its fit's finite differences steals work, and the
/// work it steals can be a whole other session, which it must finish before its own fit can go
/// on — which session waited on which varied from run to run (217 s and 327 s for sample_data
/// with fitting, the same build; docs/PERFORMANCE.md). With pools of their own the operating
/// system shares the cores between the sessions' threads, and a session in a sequential phase
/// (a line search) leaves its core to the other's parallel one. Results do not depend on it:
/// every session's work is deterministic.
pub fn run_sessions(folders: &[PathBuf], out: &Path, opts: &BatchOptions) -> Vec<SessionOutcome> {
    let loaded: Vec<(PathBuf, Result<Session, SessionError>)> = folders
        .par_iter()
        .map(|f| (f.clone(), load_session(f)))
        .collect();
    // Two sessions with one id would write the same DIR/<id>/: neither can be trusted, so
    // both fail with a message naming the other folder.
    let mut by_id: HashMap<String, Vec<PathBuf>> = HashMap::new();
    for (f, s) in &loaded {
        if let Ok(s) = s {
            by_id.entry(s.id().to_string()).or_default().push(f.clone());
        }
    }
    let total = loaded.len();
    let run_one = |i: usize| -> SessionOutcome {
        let (folder, session) = &loaded[i];
        let t0 = Instant::now();
        let mut tracker = Tracker::new(&opts.feedback, i + 1, total, folder);
        let outcome = match session {
            Err(e) => SessionOutcome::failed(
                folder,
                e.problems.iter().map(ToString::to_string).collect(),
                t0,
            ),
            Ok(s) => {
                let others: Vec<String> = by_id[s.id()]
                    .iter()
                    .filter(|f| *f != folder)
                    .map(|f| f.display().to_string())
                    .collect();
                if others.is_empty() {
                    process_session(s, out, opts, &mut tracker, t0)
                } else {
                    let mut o = SessionOutcome::failed(
                        folder,
                        vec![format!(
                            "subject.id \"{}\" is also the id of {}; each session needs its own id (its outputs go to {}/{})",
                            s.id(),
                            others.join(", "),
                            out.display(),
                            s.id()
                        )],
                        t0,
                    );
                    o.id = Some(s.id().to_string());
                    o
                }
            }
        };
        tracker.finish(&outcome);
        outcome
    };
    let threads = rayon::current_num_threads();
    let next = AtomicUsize::new(0);
    let mut outcomes: Vec<(usize, SessionOutcome)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads.min(total))
            .map(|_| {
                scope.spawn(|| {
                    // without a pool of its own (the system refused the threads) a worker
                    // runs its sessions in the surrounding one
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .ok();
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= total {
                            break mine;
                        }
                        let outcome = match &pool {
                            Some(p) => p.install(|| run_one(i)),
                            None => run_one(i),
                        };
                        mine.push((i, outcome));
                    }
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| {
                w.join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            })
            .collect()
    });
    outcomes.sort_by_key(|(i, _)| *i);
    outcomes.into_iter().map(|(_, o)| o).collect()
}

/// The analyses of a session's trials, in session.toml order.
type Analyses = Vec<(String, Result<TrialAnalysis, String>)>;

/// Processes one loaded session, writing into `out/<id>/`.
fn process_session(
    session: &Session,
    out: &Path,
    opts: &BatchOptions,
    tracker: &mut Tracker,
    t0: Instant,
) -> SessionOutcome {
    let id = session.id().to_string();
    let dir = out.join(&id);
    let mut outcome = SessionOutcome::failed(&session.dir, Vec::new(), t0);
    outcome.id = Some(id.clone());
    outcome.output = Some(dir.clone());
    let requested = opts.stages.names();
    tracker.start(
        &id,
        session.config.trials.len() as u64 + requested.len() as u64,
    );

    let hash = opts
        .skip_unchanged
        .then(|| inputs_hash(session, &opts.settings))
        .flatten();
    let stamp = hash.as_ref().and_then(|h| {
        Stamp::read(&dir)
            .filter(|s| &s.hash == h)
            .map(|s| s.keep_existing(&dir))
    });
    if let Some(st) = &stamp
        && !opts.force
        && requested.iter().all(|r| st.has(r))
        && let Some(summary) = read_json(&dir.join("summary.json"))
    {
        outcome.status = "ok";
        outcome.summary = Some(summary);
        outcome.fit = st
            .has("fit")
            .then(|| read_json(&dir.join(FIT_DIR).join("subject_fit.json")))
            .flatten();
        outcome.stages = requested.iter().map(|s| (*s, "unchanged")).collect();
        if opts.stages.report {
            outcome.report = Some(dir.join("report.html"));
        }
        outcome.seconds = t0.elapsed().as_secs_f64();
        tracker.log("unchanged since the last run; outputs kept");
        return outcome;
    }
    // From here the outputs change: the record must not claim they match the inputs until
    // the run has finished and succeeded.
    if hash.is_some() {
        Stamp::remove(&dir);
    }

    let mut analyses: Analyses = Vec::new();
    for t in &session.config.trials {
        tracker.step(&format!("trial {}", t.name));
        let r = read_trial(session, t)
            .map_err(|e| e.to_string())
            .and_then(|trial| {
                analyse_trial(
                    &trial,
                    t,
                    &session.config.subject,
                    &session.config.lab,
                    &opts.settings,
                )
                .map_err(|e| e.to_string())
            });
        if let Err(e) = &r {
            outcome.errors.push(format!("trial {}: {e}", t.name));
        }
        analyses.push((t.name.clone(), r));
    }
    let summary = summarise_session(
        session.id(),
        &session.config.subject,
        &analyses,
        &opts.settings,
    );

    // Stages whose outputs stay valid (same inputs) although this run does not redo them;
    // a stage that runs replaces its entry.
    let mut current: BTreeMap<String, BTreeSet<String>> =
        stamp.map(|s| s.outputs).unwrap_or_default();
    // a stage made from these same inputs is kept unless forced (the fit takes minutes)
    let kept = |current: &BTreeMap<String, BTreeSet<String>>, stage: &str| {
        !opts.force && current.contains_key(stage)
    };
    if opts.stages.process {
        tracker.step("summary.json and tables");
        match write_outputs(&dir, &summary, &analyses) {
            Ok(written) => {
                outcome.stages.insert("process", "written");
                current.insert("process".into(), written.into_iter().collect());
            }
            Err(e) => {
                outcome.errors.push(e);
                outcome.stages.insert("process", "failed");
                current.remove("process");
            }
        }
    }
    let mut fit_written = false;
    if opts.stages.fit {
        tracker.step("model fit");
        if kept(&current, "fit") {
            outcome.stages.insert("fit", "unchanged");
        } else {
            let fit_dir = dir.join(FIT_DIR);
            let bar = tracker.bar.clone();
            let progress = move |r: &gaitlab_fit::optim::sqp::IterationRecord| {
                if let Some(b) = &bar {
                    b.set_message(format!("model fit: iteration {}", r.iteration));
                }
            };
            let r = subject_fit::default_trial(session)
                .and_then(|t| subject_fit::fit_session(session, t, None, &fit_dir, &progress));
            match r {
                Ok(_) => {
                    fit_written = true;
                    outcome.stages.insert("fit", "written");
                    current.insert("fit".into(), in_folder(FIT_DIR, &subject_fit::FIT_FILES));
                }
                Err(e) => {
                    outcome.errors.push(format!("fit: {e}"));
                    let files = (fit_dir.as_path(), &subject_fit::FIT_FILES[..]);
                    drop_stage("fit", "failed", files, &mut outcome, &mut current);
                }
            }
        }
    }
    if opts.stages.export {
        tracker.step("controller export");
        let export_dir = dir.join(EXPORT_DIR);
        if kept(&current, "export") && !fit_written {
            outcome.stages.insert("export", "unchanged");
        } else if !current.contains_key("fit") {
            // after a failed fit its error says why
            let status = if outcome.stages.get("fit") == Some(&"failed") {
                "skipped"
            } else {
                outcome.errors.push(format!(
                    "export: no fitted gait from these inputs in {}; add the fit stage \
                     (--stages fit,export)",
                    dir.join(FIT_DIR).display()
                ));
                "failed"
            };
            let files = (export_dir.as_path(), &controller_export::EXPORT_FILES[..]);
            drop_stage("export", status, files, &mut outcome, &mut current);
        } else {
            let gait = dir.join(FIT_DIR).join("gait.json");
            match controller_export::export_gait(&gait, &export_dir, DEFAULT_SETPOINT_RATE_HZ) {
                Ok(_) => {
                    outcome.stages.insert("export", "written");
                    current.insert(
                        "export".into(),
                        in_folder(EXPORT_DIR, &controller_export::EXPORT_FILES),
                    );
                }
                Err(e) => {
                    outcome.errors.push(format!("export: {e}"));
                    let files = (export_dir.as_path(), &controller_export::EXPORT_FILES[..]);
                    drop_stage("export", "failed", files, &mut outcome, &mut current);
                }
            }
        }
    }
    // the fit and export as the report shows them: only those made from these inputs
    let fit = current
        .contains_key("fit")
        .then(|| read_json(&dir.join(FIT_DIR).join("subject_fit.json")))
        .flatten();
    let controller = current
        .contains_key("export")
        .then(|| read_json(&dir.join(EXPORT_DIR).join("controller.json")))
        .flatten();
    if opts.stages.report {
        tracker.step("figures and report.html");
        let data_links = current.contains_key("process");
        match write_report(
            session,
            &dir,
            &summary,
            &analyses,
            &outcome.errors,
            data_links,
            ModelOutputs {
                fit: fit.as_ref(),
                controller: controller.as_ref(),
            },
        ) {
            Ok(written) => {
                outcome.stages.insert("report", "written");
                outcome.report = Some(dir.join("report.html"));
                current.insert("report".into(), written.into_iter().collect());
            }
            Err(e) => {
                outcome.errors.push(e);
                outcome.stages.insert("report", "failed");
                current.remove("report");
            }
        }
    }
    outcome.fit = fit;
    if outcome.errors.is_empty() {
        outcome.status = "ok";
        if let Some(h) = hash {
            // Only a fully successful session is recorded: a failed one is retried next run.
            let stamp = Stamp {
                hash: h,
                outputs: current,
            };
            if let Err(e) = stamp.write(&dir) {
                outcome.errors.push(e);
                outcome.status = "failed";
            }
        }
    }
    outcome.summary = serde_json::to_value(&summary).ok();
    outcome.seconds = t0.elapsed().as_secs_f64();
    outcome
}

/// The session's sub-folders of the fit and export stages.
pub const FIT_DIR: &str = "fit";
pub const EXPORT_DIR: &str = "export";

/// `files` of a stage that writes into `folder`, relative to the session's output folder.
fn in_folder(folder: &str, files: &[&str]) -> BTreeSet<String> {
    files.iter().map(|f| format!("{folder}/{f}")).collect()
}

/// Marks a stage that did not produce its outputs (`failed`, `skipped`): no longer current,
/// and its files left by an earlier run removed, so no output outlives the inputs it was made
/// from. `files` are the stage's folder and its files there.
fn drop_stage(
    stage: &'static str,
    status: &'static str,
    (dir, files): (&Path, &[&str]),
    outcome: &mut SessionOutcome,
    current: &mut BTreeMap<String, BTreeSet<String>>,
) {
    outcome.stages.insert(stage, status);
    current.remove(stage);
    for f in files {
        let p = dir.join(f);
        if let Err(e) = std::fs::remove_file(&p)
            && e.kind() != std::io::ErrorKind::NotFound
        {
            outcome
                .errors
                .push(format!("cannot remove the stale {}: {e}", p.display()));
        }
    }
}

fn read_json(path: &Path) -> Option<serde_json::Value> {
    serde_json::from_slice(&std::fs::read(path).ok()?).ok()
}

/// The content hash of a session's inputs: gaitlab's version, the analysis settings,
/// session.toml and every trial file (by name and bytes). None when a file cannot be read;
/// the session then always runs, and the read error is reported by the trial reader.
fn inputs_hash(session: &Session, settings: &AnalysisSettings) -> Option<String> {
    let mut h = Sha256::new();
    let mut part = |label: &str, bytes: &[u8]| {
        // Length-prefixed, so no two different input sets hash the same byte stream.
        h.update((label.len() as u64).to_le_bytes());
        h.update(label.as_bytes());
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(bytes);
    };
    part("gaitlab", report::VERSION.as_bytes());
    part("settings", serde_json::to_string(settings).ok()?.as_bytes());
    part(
        "session.toml",
        &std::fs::read(session.dir.join("session.toml")).ok()?,
    );
    for t in &session.config.trials {
        for f in &t.files {
            part(
                &f.to_string_lossy(),
                &std::fs::read(session.path_of(f)).ok()?,
            );
        }
    }
    Some(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// `DIR/<id>/.inputs-hash`: which inputs the session's outputs were made from, and per stage
/// the files it wrote. A line-based text file, so a user can read it.
struct Stamp {
    hash: String,
    /// Stage name → the files it wrote, relative to the session's output folder.
    outputs: BTreeMap<String, BTreeSet<String>>,
}

impl Stamp {
    const FILE: &'static str = ".inputs-hash";

    fn read(dir: &Path) -> Option<Stamp> {
        let text = std::fs::read_to_string(dir.join(Self::FILE)).ok()?;
        let mut s = Stamp {
            hash: String::new(),
            outputs: BTreeMap::new(),
        };
        for line in text.lines() {
            let mut words = line.splitn(3, ' ');
            match (words.next(), words.next(), words.next()) {
                (Some("sha256"), Some(h), None) => s.hash = h.to_string(),
                (Some("stage"), Some(stage), None) => {
                    s.outputs.entry(stage.to_string()).or_default();
                }
                (Some("file"), Some(stage), Some(f)) => {
                    s.outputs
                        .entry(stage.to_string())
                        .or_default()
                        .insert(f.to_string());
                }
                _ => {}
            }
        }
        (!s.hash.is_empty()).then_some(s)
    }

    /// Drops the stages any of whose files has gone (deleted by hand, say).
    fn keep_existing(mut self, dir: &Path) -> Stamp {
        self.outputs
            .retain(|_, files| files.iter().all(|f| dir.join(f).is_file()));
        self
    }

    fn has(&self, stage: &str) -> bool {
        self.outputs.contains_key(stage)
    }

    fn write(&self, dir: &Path) -> Result<(), String> {
        let mut text = String::from(
            "# gaitlab: content hash of this session's inputs (session.toml, trial files, settings, gaitlab version).\n\
             # `gaitlab run` keeps the outputs below while the hash matches; delete this file or pass --force to redo them.\n",
        );
        text.push_str(&format!("sha256 {}\n", self.hash));
        for (stage, files) in &self.outputs {
            text.push_str(&format!("stage {stage}\n"));
            for f in files {
                text.push_str(&format!("file {stage} {f}\n"));
            }
        }
        let path = dir.join(Self::FILE);
        atomic::write_file(&path, text.as_bytes())
            .map_err(|e| format!("cannot write {}: {e}", path.display()))
    }

    fn remove(dir: &Path) {
        // Absent is the goal; any other failure shows up when the new record is written.
        let _ = std::fs::remove_file(dir.join(Self::FILE));
    }
}

/// Writes summary.json and the tables; returns the files written, relative to `dir`.
fn write_outputs(
    dir: &Path,
    summary: &SessionSummary,
    analyses: &Analyses,
) -> Result<Vec<String>, String> {
    let json = serde_json::to_string_pretty(summary).map_err(|e| format!("summary.json: {e}"))?;
    let path = dir.join("summary.json");
    atomic::write_file(&path, json.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    let tables = dir.join("tables");
    stride_table(summary, analyses).write(&tables, "strides")?;
    trial_table(summary).write(&tables, "trials")?;
    session_table(summary).write(&tables, "session")?;
    let mut files = vec!["summary.json".to_string()];
    for t in ["strides", "trials", "session"] {
        for ext in ["csv", "parquet"] {
            files.push(format!("tables/{t}.{ext}"));
        }
    }
    Ok(files)
}

/// The fit's subject_fit.json and the export's controller.json as a report shows them (each
/// only when current: made from the same inputs).
struct ModelOutputs<'a> {
    fit: Option<&'a serde_json::Value>,
    controller: Option<&'a serde_json::Value>,
}

/// Draws the figures into `dir/figures/` and writes `dir/report.html`; returns the files
/// written, relative to `dir`. PNGs left in `figures/` by an earlier run of other trials are
/// removed, so the folder always matches the report.
fn write_report(
    session: &Session,
    dir: &Path,
    summary: &SessionSummary,
    analyses: &Analyses,
    errors: &[String],
    data_links: bool,
    model: ModelOutputs<'_>,
) -> Result<Vec<String>, String> {
    let ModelOutputs { fit, controller } = model;
    let figs: SessionFigures = figures::session_figures(summary, analyses)?;
    let fig_dir = dir.join("figures");
    let mut files = Vec::new();
    for f in figs.all() {
        let path = fig_dir.join(&f.file);
        atomic::write_file(&path, &f.png)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        files.push(format!("figures/{}", f.file));
    }
    let keep: BTreeSet<&str> = figs.all().map(|f| f.file.as_str()).collect();
    if let Ok(entries) = std::fs::read_dir(&fig_dir) {
        for e in entries.filter_map(Result::ok) {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.ends_with(".png") && !keep.contains(name.as_str()) {
                std::fs::remove_file(e.path()).map_err(|err| {
                    format!(
                        "cannot remove the stale figure {}: {err}",
                        e.path().display()
                    )
                })?;
            }
        }
    }
    let html = report::render_session(&report::ReportInput {
        session,
        summary,
        analyses,
        figures: &figs,
        errors,
        data_links,
        fit,
        controller,
        fit_dir: fit.is_some().then(|| dir.join(FIT_DIR)),
    })?;
    let path = dir.join("report.html");
    atomic::write_file(&path, html.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    files.push("report.html".into());
    Ok(files)
}

/// A session's progress: a bar on a terminal, log lines otherwise, nothing when quiet.
struct Tracker {
    bar: Option<ProgressBar>,
    log: bool,
    prefix: String,
}

impl Tracker {
    fn new(feedback: &Feedback, index: usize, total: usize, folder: &Path) -> Tracker {
        let prefix = format!(
            "[{index}/{total}] {}",
            folder
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| folder.display().to_string())
        );
        match feedback {
            Feedback::Quiet => Tracker {
                bar: None,
                log: false,
                prefix,
            },
            Feedback::Log => Tracker {
                bar: None,
                log: true,
                prefix,
            },
            Feedback::Bars(multi) => {
                let bar = multi.add(ProgressBar::new(1));
                bar.set_style(
                    ProgressStyle::with_template(
                        "{prefix:.bold} [{bar:24}] {pos}/{len} {wide_msg}",
                    )
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
                );
                bar.set_prefix(prefix.clone());
                bar.set_message("loading session.toml");
                Tracker {
                    bar: Some(bar),
                    log: false,
                    prefix,
                }
            }
        }
    }

    /// Names the session by its id once loaded (when the folder is not already named so).
    fn start(&mut self, id: &str, steps: u64) {
        if !self.prefix.ends_with(&format!(" {id}")) {
            self.prefix = format!("{} ({id})", self.prefix);
        }
        if let Some(b) = &self.bar {
            b.set_prefix(self.prefix.clone());
            b.set_length(steps);
        }
    }

    fn step(&self, what: &str) {
        if let Some(b) = &self.bar {
            b.set_message(what.to_string());
            b.inc(1);
        } else if self.log {
            eprintln!("{}: {what}", self.prefix);
        }
    }

    fn log(&self, what: &str) {
        if let Some(b) = &self.bar {
            b.set_message(what.to_string());
        } else if self.log {
            eprintln!("{}: {what}", self.prefix);
        }
    }

    fn finish(&self, o: &SessionOutcome) {
        let msg = if o.status == "ok" {
            format!("ok in {:.2} s", o.seconds)
        } else {
            format!(
                "FAILED ({} error{})",
                o.errors.len(),
                if o.errors.len() == 1 { "" } else { "s" }
            )
        };
        if let Some(b) = &self.bar {
            if let Some(len) = b.length() {
                b.set_position(len);
            }
            b.finish_with_message(msg);
        } else if self.log {
            eprintln!("{}: {msg}", self.prefix);
        }
    }
}

fn stride_table(summary: &SessionSummary, analyses: &Analyses) -> Table {
    let rows: Vec<(&str, &gaitlab_analysis::pipeline::StrideMetrics)> = analyses
        .iter()
        .filter_map(|(n, r)| r.as_ref().ok().map(|a| (n, a)))
        .flat_map(|(n, a)| a.strides.iter().map(move |s| (n.as_str(), s)))
        .collect();
    let mut t = Table::default();
    let f = |g: fn(&gaitlab_analysis::pipeline::StrideMetrics) -> Option<f64>| {
        rows.iter().map(|(_, s)| g(s)).collect()
    };
    t.str("session", vec![summary.id.clone(); rows.len()])
        .str("trial", rows.iter().map(|(n, _)| n.to_string()).collect())
        .str(
            "side",
            rows.iter().map(|(_, s)| s.side.to_string()).collect(),
        )
        .f64("heel_strike_s", f(|s| Some(s.heel_strike_s)))
        .f64("stride_time_s", f(|s| Some(s.stride_time_s)))
        .f64("stance_pct", f(|s| Some(s.stance_pct)))
        .f64("double_support_pct", f(|s| Some(s.double_support_pct)))
        .f64("step_length_m", f(|s| s.step_length_m))
        .f64("peak_hip_flexion_deg", f(|s| s.peak_hip_flexion_deg))
        .f64("peak_knee_flexion_deg", f(|s| s.peak_knee_flexion_deg))
        .f64("vertical_peak1_bw", f(|s| s.vertical_peak1_bw))
        .f64("vertical_valley_bw", f(|s| s.vertical_valley_bw))
        .f64("vertical_peak2_bw", f(|s| s.vertical_peak2_bw))
        .f64("ap_braking_peak_bw", f(|s| s.ap_braking_peak_bw))
        .f64("ap_propulsive_peak_bw", f(|s| s.ap_propulsive_peak_bw))
        .f64("propulsive_impulse_n_s", f(|s| s.propulsive_impulse_n_s))
        .f64("theta_f_deg", f(|s| s.theta_f_deg))
        .f64("i_epo_n_s", f(|s| s.i_epo_n_s));
    t
}

fn trial_table(summary: &SessionSummary) -> Table {
    let rows: Vec<(&gaitlab_analysis::pipeline::TrialMetrics, Side)> = summary
        .trials
        .iter()
        .flat_map(|m| Side::BOTH.into_iter().map(move |s| (m, s)))
        .collect();
    let mut t = Table::default();
    use gaitlab_analysis::pipeline::{PerSide, TrialMetrics};
    let side =
        |g: fn(&TrialMetrics) -> &PerSide<f64>| rows.iter().map(|(m, s)| g(m).get(*s)).collect();
    let count = |g: fn(&TrialMetrics) -> &PerSide<usize>| {
        rows.iter()
            .map(|(m, s)| g(m).get(*s).map(|c| c as u64))
            .collect()
    };
    t.str("session", vec![summary.id.clone(); rows.len()])
        .str("trial", rows.iter().map(|(m, _)| m.name.clone()).collect())
        .str(
            "mode",
            rows.iter().map(|(m, _)| m.mode.to_string()).collect(),
        )
        .str("side", rows.iter().map(|(_, s)| s.to_string()).collect())
        .f64("speed_m_s", rows.iter().map(|(m, _)| m.speed_m_s).collect())
        .f64(
            "belt_speed_m_s",
            rows.iter().map(|(m, _)| m.belt_speed_m_s).collect(),
        )
        .f64("cadence_steps_min", side(|m| &m.cadence_steps_min))
        .f64("step_length_m", side(|m| &m.step_length_m))
        .f64("stride_length_m", side(|m| &m.stride_length_m))
        .f64("stride_time_s", side(|m| &m.stride_time_s))
        .f64("stance_pct", side(|m| &m.stance_pct))
        .f64("swing_pct", side(|m| &m.swing_pct))
        .f64("double_support_pct", side(|m| &m.double_support_pct))
        .f64("peak_hip_flexion_deg", side(|m| &m.peak_hip_flexion_deg))
        .f64("peak_knee_flexion_deg", side(|m| &m.peak_knee_flexion_deg))
        .f64("vertical_peak1_bw", side(|m| &m.vertical_peak1_bw))
        .f64("vertical_valley_bw", side(|m| &m.vertical_valley_bw))
        .f64("vertical_peak2_bw", side(|m| &m.vertical_peak2_bw))
        .f64("ap_braking_peak_bw", side(|m| &m.ap_braking_peak_bw))
        .f64("ap_propulsive_peak_bw", side(|m| &m.ap_propulsive_peak_bw))
        .f64(
            "propulsive_impulse_n_s",
            side(|m| &m.propulsive_impulse_n_s),
        )
        .f64("theta_f_deg", side(|m| &m.theta_f_deg))
        .f64("i_epo_n_s", side(|m| &m.i_epo_n_s))
        .f64("i_epo_bw_s", side(|m| &m.i_epo_bw_s))
        .u64("strides_used", count(|m| &m.strides_used))
        .u64("strides_rejected", count(|m| &m.strides_rejected));
    t
}

fn session_table(summary: &SessionSummary) -> Table {
    use gaitlab_analysis::pipeline::CorrelationResult;
    let c = match &summary.correlation.result {
        CorrelationResult::Defined(c) => Some(c),
        CorrelationResult::Undefined { .. } => None,
    };
    let mut t = Table::default();
    t.str("session", vec![summary.id.clone()])
        .f64("mass_kg", vec![Some(summary.subject.mass_kg)])
        .f64("height_m", vec![Some(summary.subject.height_m)])
        .str(
            "pushoff_side",
            vec![summary.subject.pushoff_side.to_string()],
        )
        .u64("trials", vec![Some(summary.trials.len() as u64)])
        .u64("correlation_n", vec![c.map(|c| c.n as u64)])
        .f64("correlation_r", vec![c.map(|c| c.r)])
        .f64("correlation_p", vec![c.map(|c| c.p)])
        .f64("correlation_r2", vec![c.map(|c| c.r2)])
        .f64("slope_m_s_per_bw_s", vec![c.map(|c| c.slope)])
        .f64("intercept_m_s", vec![c.map(|c| c.intercept)]);
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_parse_and_name_the_valid_ones() {
        let s = Stages::parse("report,process,export").unwrap();
        assert_eq!(
            s,
            Stages {
                process: true,
                fit: false,
                export: true,
                report: true
            }
        );
        assert_eq!(s.names(), ["process", "export", "report"]);
        assert_eq!(Stages::parse(" process ").unwrap(), Stages::PROCESS);
        let e = Stages::parse("process,fitt").unwrap_err();
        assert!(
            e.contains("\"fitt\"") && e.contains("process, fit, export, report"),
            "{e}"
        );
        assert!(
            Stages::parse("")
                .unwrap_err()
                .contains("process, fit, export, report")
        );
    }

    #[test]
    fn the_stamp_round_trips_and_forgets_stages_whose_files_went() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("summary.json"), "{}").unwrap();
        std::fs::create_dir(d.path().join("figures")).unwrap();
        std::fs::write(d.path().join("figures/a b.png"), "x").unwrap();
        let outputs: BTreeMap<String, BTreeSet<String>> = [
            ("process".to_string(), ["summary.json".to_string()].into()),
            (
                "report".to_string(),
                ["figures/a b.png".to_string(), "report.html".to_string()].into(),
            ),
        ]
        .into();
        Stamp {
            hash: "ab12".into(),
            outputs: outputs.clone(),
        }
        .write(d.path())
        .unwrap();
        let r = Stamp::read(d.path()).unwrap();
        assert_eq!((r.hash.as_str(), &r.outputs), ("ab12", &outputs));
        // report.html was never written: the report stage is not current, process still is.
        let r = r.keep_existing(d.path());
        assert!(r.has("process") && !r.has("report"));
        Stamp::remove(d.path());
        assert!(Stamp::read(d.path()).is_none());
    }
}
