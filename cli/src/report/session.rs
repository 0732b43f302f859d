//! One session's `report.html`: subject and protocol, the methods and conventions actually
//! used (from `summary.settings`, so the report cannot disagree with the run), metric tables
//! per trial, the speed–push-off correlation, the figures, and every warning and error.
//!
//! Stages that do not exist yet (model fit residuals, controller parameters) have no section:
//! the report shows only what was computed.

use super::{VERSION, num, render};
use crate::figures::{Made, SessionFigures};
use base64::Engine;
use gaitlab_analysis::pipeline::{
    CorrelationResult, G_M_S2, PerSide, SessionSummary, TrialAnalysis, TrialMetrics,
};
use gaitlab_ingest::session::{BeltSpeed, Session, Sex};
use gaitlab_ingest::trial::Side;
use serde::Serialize;

/// What a session report is made from.
pub struct ReportInput<'a> {
    pub session: &'a Session,
    pub summary: &'a SessionSummary,
    pub analyses: &'a [(String, Result<TrialAnalysis, String>)],
    pub figures: &'a SessionFigures,
    /// Errors of the session outside its trials (e.g. an output that could not be written).
    pub errors: &'a [String],
    /// Link summary.json and the tables: only when they were written from these same inputs.
    pub data_links: bool,
    /// The session's fit/subject_fit.json, when the fit is current.
    pub fit: Option<&'a serde_json::Value>,
    /// The session's export/controller.json, when the export is current.
    pub controller: Option<&'a serde_json::Value>,
    /// The fit's folder (its figures: Fig. 9 and the Poincaré eigenvalues), when the fit is
    /// current.
    pub fit_dir: Option<std::path::PathBuf>,
}

#[derive(Serialize)]
struct KeyValue {
    key: String,
    value: String,
}

fn kv(key: impl Into<String>, value: impl Into<String>) -> KeyValue {
    KeyValue {
        key: key.into(),
        value: value.into(),
    }
}

#[derive(Serialize)]
struct ProtocolRow {
    name: String,
    mode: String,
    belt_speed: String,
    speed: String,
    files: Vec<String>,
    /// "analysed", or why the trial could not be analysed.
    status: String,
    ok: bool,
}

#[derive(Serialize)]
struct Method {
    topic: &'static str,
    text: String,
}

/// A metrics table: rows of metrics, two columns (left, right) per trial; per-trial values
/// (speed) span both.
#[derive(Serialize)]
struct MetricsTable {
    trials: Vec<String>,
    rows: Vec<MetricRow>,
}

#[derive(Serialize)]
struct MetricRow {
    label: &'static str,
    unit: &'static str,
    /// One cell per trial (spanning both sides) or two per trial (left, right).
    per_trial: bool,
    cells: Vec<String>,
}

#[derive(Serialize)]
struct SimpleTable {
    head: Vec<String>,
    rows: Vec<Vec<String>>,
}

#[derive(Serialize)]
struct FigureView {
    title: String,
    caption: String,
    /// `data:image/png;base64,…`: the report is one self-contained file.
    src: String,
    /// The same PNG beside the report, for reuse in slides and papers.
    file: String,
    width: u32,
    height: u32,
}

#[derive(Serialize)]
struct OmittedView {
    title: String,
    reason: String,
}

#[derive(Serialize)]
struct TrialSection {
    name: String,
    anchor: String,
    figures: Vec<FigureView>,
    omitted: Vec<OmittedView>,
    strides: SimpleTable,
    warnings: Vec<String>,
    error: Option<String>,
}

#[derive(Serialize)]
struct CorrelationView {
    defined: bool,
    rows: Vec<KeyValue>,
    reason: String,
}

#[derive(Serialize)]
struct View {
    version: &'static str,
    id: String,
    status: &'static str,
    errors: Vec<String>,
    subject: Vec<KeyValue>,
    lab: Vec<KeyValue>,
    protocol: Vec<ProtocolRow>,
    methods: Vec<Method>,
    correlation: CorrelationView,
    metrics: MetricsTable,
    symmetry: SimpleTable,
    similarity: SimpleTable,
    session_figures: Vec<FigureView>,
    session_omitted: Vec<OmittedView>,
    trials: Vec<TrialSection>,
    session_warnings: Vec<String>,
    data_links: bool,
    fit: Option<FitView>,
    controller: Option<ControllerView>,
}

/// The model fit's section: Table 2 (measured against simulated), the gait, the residuals and
/// Fig. 9.
#[derive(Serialize)]
struct FitView {
    trial: String,
    table: SimpleTable,
    gait: Vec<KeyValue>,
    model: Vec<KeyValue>,
    residuals: Vec<KeyValue>,
    figures: Vec<FigureView>,
}

/// The exported controller's parameters.
#[derive(Serialize)]
struct ControllerView {
    rows: Vec<KeyValue>,
    swings: SimpleTable,
}

/// Renders `report.html`.
pub fn render_session(input: &ReportInput<'_>) -> Result<String, String> {
    render("report.html", &view(input))
}

fn figure_views(made: &[Made]) -> (Vec<FigureView>, Vec<OmittedView>) {
    let mut figs = Vec::new();
    let mut omitted = Vec::new();
    for m in made {
        match m {
            Made::Figure(f) => figs.push(FigureView {
                title: f.title.clone(),
                caption: f.caption.clone(),
                src: format!(
                    "data:image/png;base64,{}",
                    base64::engine::general_purpose::STANDARD.encode(&f.png)
                ),
                file: format!("figures/{}", f.file),
                // Shown at the logical size; the PNG has twice the pixels for sharpness.
                width: f.width_px / crate::figures::style::SCALE,
                height: f.height_px / crate::figures::style::SCALE,
            }),
            Made::Omitted(o) => omitted.push(OmittedView {
                title: o.title.clone(),
                reason: o.reason.clone(),
            }),
        }
    }
    (figs, omitted)
}

/// An HTML id for a trial's section (ASCII letters and digits, so it is a valid fragment).
fn anchor(i: usize, name: &str) -> String {
    let s: String = name.chars().filter(char::is_ascii_alphanumeric).collect();
    format!("trial-{}-{s}", i + 1)
}

fn side_name(s: Side) -> String {
    s.to_string()
}

fn view(input: &ReportInput<'_>) -> View {
    let cfg = &input.session.config;
    let summary = input.summary;
    let subj = &cfg.subject;
    let bw = subj.body_mass_kg * G_M_S2;
    let mut subject = vec![
        kv("Subject id", subj.id.clone()),
        kv(
            "Body mass",
            format!(
                "{:.1} kg (body weight BW = m·g = {bw:.1} N)",
                subj.body_mass_kg
            ),
        ),
        kv("Height", format!("{:.2} m", subj.height_m)),
        kv(
            "Push-off side",
            format!(
                "{} (the unassisted side; the {} side is the assisted one)",
                side_name(subj.pushoff_side),
                side_name(subj.pushoff_side.other())
            ),
        ),
    ];
    if let Some(a) = subj.age_years {
        subject.push(kv("Age", format!("{a:.0} years")));
    }
    if let Some(s) = subj.sex {
        subject.push(kv(
            "Sex",
            match s {
                Sex::Female => "female",
                Sex::Male => "male",
                Sex::Other => "other",
            },
        ));
    }
    subject.push(kv(
        "Session folder",
        input.session.dir.display().to_string(),
    ));

    let axes = &cfg.lab.axes;
    let mut lab = vec![kv(
        "Axes",
        format!(
            "gaitlab x (forward) = file {}, y (up) = file {}, z (right) = file {}",
            axes.x, axes.y, axes.z
        ),
    )];
    for p in &cfg.lab.plates {
        lab.push(kv(
            format!("Force plate {}", p.number),
            format!("under the {} belt", side_name(p.side)),
        ));
    }

    let protocol = cfg
        .trials
        .iter()
        .map(|t| {
            let analysis = input
                .analyses
                .iter()
                .find(|(n, _)| n == &t.name)
                .map(|(_, r)| r);
            let (status, ok) = match analysis {
                Some(Ok(_)) => ("analysed".to_string(), true),
                Some(Err(e)) => (format!("not analysed: {e}"), false),
                None => ("not analysed".to_string(), false),
            };
            let speed = summary
                .trials
                .iter()
                .find(|m| m.name == t.name)
                .and_then(|m| m.speed_m_s);
            ProtocolRow {
                name: t.name.clone(),
                mode: t.mode.as_str().to_string(),
                belt_speed: match &t.belt_speed {
                    BeltSpeed::Constant { belt_speed_m_s } => {
                        format!("{belt_speed_m_s:.3} m/s (constant)")
                    }
                    BeltSpeed::Channel { belt_speed_channel } => {
                        format!("recorded in channel “{belt_speed_channel}”")
                    }
                },
                speed: speed
                    .map(|v| format!("{v:.3} m/s"))
                    .unwrap_or_else(|| "–".into()),
                files: t.files.iter().map(|f| f.display().to_string()).collect(),
                status,
                ok,
            }
        })
        .collect();

    let (session_figures, session_omitted) = figure_views(&input.figures.session);
    let trials = input
        .analyses
        .iter()
        .enumerate()
        .map(|(i, (name, r))| {
            let (figures, omitted) = input
                .figures
                .trials
                .iter()
                .find(|t| &t.trial == name)
                .map(|t| figure_views(&t.figures))
                .unwrap_or_default();
            let (strides, warnings, error) = match r {
                Ok(a) => (stride_counts(&a.metrics), a.warnings.clone(), None),
                Err(e) => (
                    SimpleTable {
                        head: vec![],
                        rows: vec![],
                    },
                    vec![],
                    Some(e.clone()),
                ),
            };
            TrialSection {
                name: name.clone(),
                anchor: anchor(i, name),
                figures,
                omitted,
                strides,
                warnings,
                error,
            }
        })
        .collect();
    // Session-level warnings: those not already listed under a trial (the summary prefixes
    // each trial warning with "<trial>: ").
    let trial_warning = |w: &str| {
        input.analyses.iter().any(|(n, r)| {
            w.strip_prefix(n.as_str())
                .and_then(|rest| rest.strip_prefix(": "))
                .is_some_and(|rest| match r {
                    Ok(a) => a.warnings.iter().any(|x| x == rest),
                    Err(e) => rest.strip_prefix("not analysed: ") == Some(e.as_str()),
                })
        })
    };
    let session_warnings = summary
        .warnings
        .iter()
        .filter(|w| !trial_warning(w))
        .cloned()
        .collect();
    let trial_errors = input.analyses.iter().any(|(_, r)| r.is_err());

    View {
        version: VERSION,
        id: summary.id.clone(),
        status: if input.errors.is_empty() && !trial_errors {
            "ok"
        } else {
            "failed"
        },
        errors: input.errors.to_vec(),
        subject,
        lab,
        protocol,
        methods: methods(summary),
        correlation: correlation(summary),
        metrics: metrics_table(&summary.trials),
        symmetry: symmetry_table(&summary.trials),
        similarity: similarity_table(summary),
        session_figures,
        session_omitted,
        trials,
        session_warnings,
        data_links: input.data_links,
        fit: input.fit.map(|f| fit_view(f, input.fit_dir.as_deref())),
        controller: input.controller.map(controller_view),
    }
}

/// A number of a JSON document, formatted, or "–".
fn jnum(v: &serde_json::Value, digits: usize) -> String {
    num(v.as_f64(), digits)
}

/// A PNG's size in pixels from its IHDR chunk (PNG spec §11.2.2: bytes 16–23 of every PNG).
fn png_size(png: &[u8]) -> Option<(u32, u32)> {
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (png.len() >= 24 && png.starts_with(b"\x89PNG\r\n\x1a\n") && &png[12..16] == b"IHDR")
        .then(|| (be(&png[16..20]), be(&png[20..24])))
}

fn fit_view(f: &serde_json::Value, fit_dir: Option<&std::path::Path>) -> FitView {
    let (m, s, r) = (
        &f["metrics"]["measured"],
        &f["metrics"]["simulated"],
        &f["residuals"]["metrics_pct"],
    );
    let rows = [
        ("Speed", "m/s", "speed_m_s", 3),
        ("Cadence", "steps/min", "cadence_steps_min", 1),
        ("Step length", "m", "step_length_m", 3),
        ("Stance", "% of cycle", "stance_pct", 1),
        ("Peak hip flexion (assisted)", "deg", "peak_hip_deg", 1),
        ("Peak knee flexion (assisted)", "deg", "peak_knee_deg", 1),
    ]
    .into_iter()
    .map(|(label, unit, key, d)| {
        vec![
            label.to_string(),
            unit.to_string(),
            jnum(&m[key], d),
            jnum(&s[key], d),
            jnum(&r[key], 1),
        ]
    })
    .collect();
    let g = &f["gait"];
    let u = &g["peak_torque_nm"];
    let o = &f["optimisation"];
    let gait = vec![
        kv(
            "Stability",
            format!(
                "spectral radius of the return map's Jacobian ρ = {} (stable below 1)",
                jnum(&g["spectral_radius"], 4)
            ),
        ),
        kv(
            "Fixed point",
            format!(
                "residual |P(x) − x| = {:.1e}",
                g["fixed_point_residual"].as_f64().unwrap_or(f64::NAN)
            ),
        ),
        kv(
            "Peak torques",
            format!(
                "assisted hip {} N m, assisted knee {} N m, unassisted hip {} N m",
                jnum(&u["hip_assisted_nm"], 1),
                jnum(&u["knee_assisted_nm"], 1),
                jnum(&u["hip_unassisted_nm"], 1)
            ),
        ),
        kv(
            "Optimisation",
            format!(
                "from the library gait {} (ρ {} at {} m/s once carried to the subject), {} stages, {} s; the curves over the gait cycle {}",
                o["start"].as_str().unwrap_or("–"),
                jnum(&o["start_spectral_radius"], 3),
                jnum(&o["start_speed_m_s"], 3),
                o["stages"].as_array().map_or(0, Vec::len),
                jnum(&o["seconds"], 0),
                match g["cycle_fitted"].as_bool() {
                    Some(true) => "fitted (the cycle stage's gait)",
                    Some(false) => "not fitted (the final stage's gait)",
                    None => "–",
                }
            ),
        ),
    ];
    let md = &f["model"];
    let src = &f["model_sources"];
    let model = vec![
        kv(
            "Segments",
            format!(
                "hip (trunk) {} kg; thigh {} m, {} kg; shank {} m, {} kg; leg rest length {} m",
                jnum(&md["hip_mass_kg"], 2),
                jnum(&md["thigh_length_m"], 3),
                jnum(&md["thigh_mass_kg"], 2),
                jnum(&md["shank_length_m"], 3),
                jnum(&md["shank_mass_kg"], 2),
                jnum(&md["rest_length_m"], 3)
            ),
        ),
        kv(
            "Leg stiffness",
            format!(
                "{} kN/m ({})",
                num(md["stiffness_n_m"].as_f64().map(|k| k / 1000.0), 2),
                src["stiffness"].as_str().unwrap_or("–")
            ),
        ),
        kv(
            "Sources",
            format!(
                "scaling {}; thigh {}, shank {}, leg {}; touchdown {}",
                src["scaling"].as_str().unwrap_or("–"),
                src["lengths"]["thigh"].as_str().unwrap_or("–"),
                src["lengths"]["shank"].as_str().unwrap_or("–"),
                src["lengths"]["leg"].as_str().unwrap_or("–"),
                src["touchdown"].as_str().unwrap_or("–")
            ),
        ),
    ];
    let c = &f["residuals"]["coordination_rms_deg"];
    let oc = &f["residuals"]["over_cycle_rms"];
    let residuals = vec![
        kv(
            "Coordination patterns (RMS against the measured θ-curves)",
            format!(
                "assisted hip {}°, assisted knee {}°, unassisted hip {}°",
                jnum(&c["assisted_hip"], 2),
                jnum(&c["assisted_knee"], 2),
                jnum(&c["unassisted_hip"], 2)
            ),
        ),
        kv(
            "Over the gait cycle (RMS against the measured mean)",
            format!(
                "assisted hip {}°, knee {}°; vertical GRF {} BW (assisted), {} BW (unassisted); AP GRF {} BW, {} BW",
                jnum(&oc["assisted_hip_flexion_deg"], 2),
                jnum(&oc["assisted_knee_flexion_deg"], 2),
                jnum(&oc["assisted_vertical_grf_bw"], 3),
                jnum(&oc["unassisted_vertical_grf_bw"], 3),
                jnum(&oc["assisted_ap_grf_bw"], 3),
                jnum(&oc["unassisted_ap_grf_bw"], 3)
            ),
        ),
    ];
    let shown = [
        (
            crate::figures::fit::FILE,
            "Model against the subject over the gait cycle (thesis Fig. 9)".to_string(),
            format!(
                "The fitted gait's assisted leg (hip and knee flexion, vertical and AP GRF) against the {} side's measured mean ± 1 SD, 0 % = its heel strike.",
                f["assisted_side"].as_str().unwrap_or("assisted")
            ),
        ),
        (
            crate::figures::eigenvalues::FILE,
            "The fitted gait's Poincaré eigenvalues in the unit circle".to_string(),
            format!(
                "The eigenvalues of the fitted gait's return map (section at the assisted lift-off, patterns frozen) against the unit circle and the fit's bound ρ ≤ {} (dashed); spectral radius {}.",
                num(
                    f["optimisation"]["settings"]["design"]["stability_margin"]
                        .as_f64()
                        .map(|m| 1.0 - m),
                    2
                ),
                jnum(&f["gait"]["spectral_radius"], 4)
            ),
        ),
    ];
    let figures = shown
        .into_iter()
        .filter_map(|(file, title, caption)| {
            let png = std::fs::read(fit_dir?.join("figures").join(file)).ok()?;
            let (w, h) = png_size(&png)?;
            Some(FigureView {
                title,
                caption,
                src: format!(
                    "data:image/png;base64,{}",
                    base64::engine::general_purpose::STANDARD.encode(&png)
                ),
                file: format!("fit/figures/{file}"),
                width: w / crate::figures::style::SCALE,
                height: h / crate::figures::style::SCALE,
            })
        })
        .collect();
    FitView {
        trial: f["trial"].as_str().unwrap_or("–").to_string(),
        table: SimpleTable {
            head: ["Quantity", "Unit", "Measured", "Model", "Difference %"]
                .map(String::from)
                .to_vec(),
            rows,
        },
        gait,
        model,
        residuals,
        figures,
    }
}

fn controller_view(c: &serde_json::Value) -> ControllerView {
    let co = &c["coordination"];
    let sp = &c["setpoint"];
    let gains = |g: &serde_json::Value| {
        format!(
            "Kp {}, Kd {}, ε {}",
            jnum(&g["kp"], 3),
            jnum(&g["kd"], 3),
            jnum(&g["epsilon"], 4)
        )
    };
    let rows = vec![
        kv(
            "File",
            format!(
                "export/controller.json ({} version {}); nominal trajectories in export/nominal_assisted.csv, export/nominal_unassisted.csv and export/nominal.mcap",
                c["schema"].as_str().unwrap_or("–"),
                c["format_version"]
            ),
        ),
        kv(
            "Units",
            "angles rad, angular velocity rad/s, torque N m, time s",
        ),
        kv("Coordination control gains", gains(&co["gains"])),
        kv(
            "Torque limit",
            match c["torque_limit_nm"].as_f64() {
                Some(u) => format!("{u:.0} N m"),
                None => "none (the gait's peaks are listed per joint in controller.json)".into(),
            },
        ),
        kv(
            "Set-point strategy",
            format!(
                "{} + {} nominal samples at {} Hz (zero-order hold), gains {}",
                sp["assisted"]["samples"],
                sp["unassisted"]["samples"],
                jnum(&sp["rate_hz"], 0),
                gains(&sp["gains"])
            ),
        ),
        kv(
            "Nominal gait",
            format!(
                "{} m/s, {} steps/min, ρ {}",
                jnum(&c["gait"]["speed_m_s"], 3),
                jnum(&c["gait"]["cadence_steps_min"], 1),
                jnum(&c["gait"]["spectral_radius"], 4)
            ),
        ),
    ];
    let mut swing_rows = Vec::new();
    for sw in co["swings"].as_array().into_iter().flatten() {
        let pv = &sw["phase_variable"];
        let joints: Vec<&str> = sw["joints"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|j| j.as_str())
            .collect();
        for (j, coeffs) in joints
            .iter()
            .zip(sw["coefficients_rad"].as_array().into_iter().flatten())
        {
            swing_rows.push(vec![
                sw["swing"].as_str().unwrap_or("–").to_string(),
                j.to_string(),
                format!(
                    "{} from {} to {} rad",
                    pv["angle"].as_str().unwrap_or("–"),
                    jnum(&pv["theta_start_rad"], 4),
                    jnum(&pv["theta_end_rad"], 4)
                ),
                sw["bezier_degree"].to_string(),
                coeffs
                    .as_array()
                    .into_iter()
                    .flatten()
                    .map(|x| jnum(x, 4))
                    .collect::<Vec<_>>()
                    .join(", "),
            ]);
        }
    }
    ControllerView {
        rows,
        swings: SimpleTable {
            head: [
                "Swing",
                "Joint",
                "Phase variable",
                "Bézier degree",
                "Coefficients (rad)",
            ]
            .map(String::from)
            .to_vec(),
            rows: swing_rows,
        },
    }
}

fn on_off(b: bool) -> &'static str {
    if b { "on" } else { "off" }
}

/// The methods paragraph, every number from the settings this run used.
fn methods(summary: &SessionSummary) -> Vec<Method> {
    let s = &summary.settings;
    let e = &s.events;
    let f = &s.filter;
    let push = summary.subject.pushoff_side;
    vec![
        Method { topic: "Software", text: format!("gaitlab {VERSION}; every setting below is also in summary.json (“settings”).") },
        Method {
            topic: "Lab frame",
            text: "Right-handed: x forward (the walking direction), y up, z to the subject's right; each file's axes are mapped into it by the session's lab.axes. \
                   Forces are the ground reaction on the body."
                .into(),
        },
        Method {
            topic: "Force-plate offsets",
            text: if s.zero_plates {
                "Removed per plate before filtering: the median of each channel over the plate's unloaded samples (the lowest 20 % of its vertical load, \
                 accepted only if they form a tight cluster)."
                    .into()
            } else {
                "Not removed.".into()
            },
        },
        Method {
            topic: "Filtering",
            text: format!(
                "Zero-lag Butterworth low-pass (forward and backward, SciPy-compatible edge padding), order {} per pass ({} zero-lag); \
                 kinematics (marker coordinates) {} Hz, kinetics (plate channels) {} Hz; cut-off correction for the double pass {}. \
                 Gaps of up to {} frames are bridged by a cubic spline before filtering; longer gaps split the signal into runs filtered separately and stay gaps (NaN).",
                f.order_per_pass,
                2 * f.order_per_pass,
                s.kinematic_cutoff_hz,
                s.kinetic_cutoff_hz,
                on_off(f.cutoff_correction),
                f.max_gap_frames
            ),
        },
        Method {
            topic: "Gait events",
            text: format!(
                "A contact lasts while the vertical GRF is at or above {} N (hysteresis ± {} N); contacts shorter than {} s are spikes, \
                 unloaded gaps shorter than {} s are closed. A contact longer than {}× the median stance carries both feet (a cross-over) \
                 and its strides are excluded. CoP and free moment only where the vertical GRF ≥ {} N. Without force plates, events come \
                 from the markers (Zeni et al. 2008).",
                e.threshold_n, e.hysteresis_n, e.min_stance_s, e.min_swing_s, e.crossover_stance_ratio, e.threshold_n
            ),
        },
        Method {
            topic: "Gait cycle",
            text: "Heel strike to the next heel strike of the same side, time-normalised to 101 points (0–100 %); curves are the mean ± 1 SD over the used strides.".into(),
        },
        Method {
            topic: "Body-weight normalisation",
            text: format!(
                "Forces / (m·g) in BW, impulses / (m·g) in BW·s (N·s → s), with g = {G_M_S2} m/s² and m = {:.1} kg.",
                summary.subject.mass_kg
            ),
        },
        Method {
            topic: "Joint angles",
            text: "Sagittal, flexion positive: hip = the thigh (hip → knee) from the downward vertical, positive with the knee ahead of the hip; \
                   knee = the angle between the thigh and shank (knee → ankle) directions; ankle dorsiflexion positive."
                .into(),
        },
        Method {
            topic: "Gait-progression angle θ",
            text: "Thesis §3.4: the angle between the vertical and the line from the stance foot's CoP to the stance-side hip, signed by the right-hand rule \
                   about lab +z: θ = atan2(−(x_hip − x_CoP), y_hip − y_CoP). θ > 0 early in stance (hip behind the CoP), θ < 0 at push-off; \
                   θ_f is θ at the last loaded sample of stance."
                .into(),
        },
        Method {
            topic: "Push-off impulse I_EPO",
            text: "Propulsive impulse = ∫ AP GRF from the braking-to-propulsion crossing to toe-off; I_EPO = propulsive impulse · sin(−θ_f) (thesis eq. 63), \
                   the impulse's projection on the trailing limb; reported in N·s and in BW·s."
                .into(),
        },
        Method {
            topic: "Speed",
            text: "Walking speed = mean belt speed (the session's constant or the belt-speed channel's mean) + mean forward velocity of the pelvis markers.".into(),
        },
        Method {
            topic: "Speed–push-off correlation",
            text: format!(
                "Pearson r over the trials between x = I_EPO of the push-off side ({push}, BW·s) and y = walking speed (m/s); two-sided p from Student's t \
                 with n − 2 degrees of freedom; 95 % CI of r by Fisher's z; least-squares line y = slope·x + intercept (thesis Fig. 15b). Undefined for n < 3 \
                 or a constant variable."
            ),
        },
        Method {
            topic: "Coordination curves",
            text: format!(
                "Thesis Fig. 14: during each {push} single support (the {} swing), the {} (assisted) hip and knee flexion against s = (θ − θ_s)/(θ_f − θ_s) \
                 of the {push} (unassisted) stance leg, resampled on s ∈ [0, 1] and averaged over strides; each trial compared with the Baseline by RMS \
                 difference and Pearson r.",
                push.other(),
                push.other()
            ),
        },
    ]
}

fn correlation(summary: &SessionSummary) -> CorrelationView {
    match &summary.correlation.result {
        CorrelationResult::Defined(c) => CorrelationView {
            defined: true,
            rows: vec![
                kv("n (trials)", c.n.to_string()),
                kv("Pearson r", format!("{:.3}", c.r)),
                kv(
                    "95 % CI of r",
                    format!("[{:.3}, {:.3}]", c.ci95[0], c.ci95[1]),
                ),
                kv("p (two-sided)", crate::figures::p_value(c.p)),
                kv("R²", format!("{:.3}", c.r2)),
                kv("Slope", format!("{:.3} (m/s) per BW·s", c.slope)),
                kv("Intercept", format!("{:.3} m/s", c.intercept)),
            ],
            reason: String::new(),
        },
        CorrelationResult::Undefined { n, undefined } => CorrelationView {
            defined: false,
            rows: vec![kv("n (trials)", n.to_string())],
            reason: undefined.clone(),
        },
    }
}

type SideGetter = fn(&TrialMetrics) -> &PerSide<f64>;

fn metrics_table(trials: &[TrialMetrics]) -> MetricsTable {
    let per_side: [(&'static str, &'static str, SideGetter, usize); 20] = [
        ("Cadence", "steps/min", |m| &m.cadence_steps_min, 1),
        ("Step length", "m", |m| &m.step_length_m, 3),
        ("Stride length", "m", |m| &m.stride_length_m, 3),
        ("Stride time", "s", |m| &m.stride_time_s, 3),
        ("Stance", "% stride", |m| &m.stance_pct, 1),
        ("Swing", "% stride", |m| &m.swing_pct, 1),
        ("Double support", "% stride", |m| &m.double_support_pct, 1),
        ("Peak hip flexion", "deg", |m| &m.peak_hip_flexion_deg, 1),
        ("Peak knee flexion", "deg", |m| &m.peak_knee_flexion_deg, 1),
        ("Vertical GRF 1st peak", "BW", |m| &m.vertical_peak1_bw, 3),
        ("Vertical GRF valley", "BW", |m| &m.vertical_valley_bw, 3),
        ("Vertical GRF 2nd peak", "BW", |m| &m.vertical_peak2_bw, 3),
        ("AP GRF braking peak", "BW", |m| &m.ap_braking_peak_bw, 3),
        (
            "AP GRF propulsive peak",
            "BW",
            |m| &m.ap_propulsive_peak_bw,
            3,
        ),
        (
            "Propulsive impulse",
            "N·s",
            |m| &m.propulsive_impulse_n_s,
            2,
        ),
        ("θ at toe-off (θ_f)", "deg", |m| &m.theta_f_deg, 1),
        ("I_EPO", "N·s", |m| &m.i_epo_n_s, 3),
        ("I_EPO", "BW·s", |m| &m.i_epo_bw_s, 5),
        ("Strides used", "count", |_| &NONE, 0),
        ("Strides rejected", "count", |_| &NONE, 0),
    ];
    let mut rows = vec![
        MetricRow {
            label: "Walking speed",
            unit: "m/s",
            per_trial: true,
            cells: trials.iter().map(|t| num(t.speed_m_s, 3)).collect(),
        },
        MetricRow {
            label: "Belt speed",
            unit: "m/s",
            per_trial: true,
            cells: trials.iter().map(|t| num(t.belt_speed_m_s, 3)).collect(),
        },
    ];
    for (label, unit, get, digits) in per_side {
        let cells = match label {
            "Strides used" => counts(trials, |m| &m.strides_used),
            "Strides rejected" => counts(trials, |m| &m.strides_rejected),
            _ => trials
                .iter()
                .flat_map(|t| Side::BOTH.map(|s| num(get(t).get(s), digits)))
                .collect(),
        };
        rows.push(MetricRow {
            label,
            unit,
            per_trial: false,
            cells,
        });
    }
    MetricsTable {
        trials: trials.iter().map(|t| t.name.clone()).collect(),
        rows,
    }
}

/// The empty per-side value, for rows whose cells come from elsewhere.
static NONE: PerSide<f64> = PerSide {
    left: None,
    right: None,
};

fn counts(trials: &[TrialMetrics], get: fn(&TrialMetrics) -> &PerSide<usize>) -> Vec<String> {
    trials
        .iter()
        .flat_map(|t| {
            Side::BOTH.map(|s| {
                get(t)
                    .get(s)
                    .map(|c| c.to_string())
                    .unwrap_or_else(|| "–".into())
            })
        })
        .collect()
}

fn stride_counts(m: &TrialMetrics) -> SimpleTable {
    SimpleTable {
        head: vec![
            "Side".into(),
            "Strides used".into(),
            "Strides rejected".into(),
        ],
        rows: Side::BOTH
            .iter()
            .map(|&s| {
                let c = |p: &PerSide<usize>| {
                    p.get(s)
                        .map(|c| c.to_string())
                        .unwrap_or_else(|| "–".into())
                };
                vec![s.to_string(), c(&m.strides_used), c(&m.strides_rejected)]
            })
            .collect(),
    }
}

fn symmetry_table(trials: &[TrialMetrics]) -> SimpleTable {
    let keys = [
        ("step_length", "Step length"),
        ("stance", "Stance"),
        ("propulsive_impulse", "Propulsive impulse"),
        ("peak_knee_flexion", "Peak knee flexion"),
    ];
    SimpleTable {
        head: std::iter::once("Trial".to_string())
            .chain(keys.iter().map(|(_, l)| format!("{l} (%)")))
            .collect(),
        rows: trials
            .iter()
            .map(|t| {
                std::iter::once(t.name.clone())
                    .chain(
                        keys.iter()
                            .map(|(k, _)| num(t.symmetry_index_pct.get(k).copied(), 1)),
                    )
                    .collect()
            })
            .collect(),
    }
}

fn similarity_table(summary: &SessionSummary) -> SimpleTable {
    SimpleTable {
        head: [
            "Trial",
            "Reference",
            "Hip RMS difference (deg)",
            "Knee RMS difference (deg)",
            "Hip r",
            "Knee r",
        ]
        .map(String::from)
        .to_vec(),
        rows: summary
            .coordination_similarity
            .iter()
            .map(|s| {
                let c = &s.similarity;
                vec![
                    s.trial.clone(),
                    s.reference.clone(),
                    num(c.hip_rms_deg, 2),
                    num(c.knee_rms_deg, 2),
                    num(c.hip_r, 3),
                    num(c.knee_r, 3),
                ]
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::anchor;

    #[test]
    fn anchors_are_valid_fragments() {
        assert_eq!(anchor(0, "20Fast"), "trial-1-20Fast");
        assert_eq!(anchor(2, "a <b>"), "trial-3-ab");
    }
}
