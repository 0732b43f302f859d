//! `gaitlab simulate`: run the thesis's biped and write every sample and step.
//!
//! `--out` decides the format by its extension: `.csv` or `.parquet` (per-sample rows, plus
//! `<stem>_steps.<ext>` with one row per step), or `.mcap` for replay in Foxglove: a
//! `foxglove.SceneUpdate` channel drawing the legs in 3D (Foxglove's frame is z up, so the
//! model's sagittal (x, y) becomes (x, 0, y), the assisted leg drawn 0.1 m to the side), a
//! `/biped/state` channel with every sample's fields for plots, and `/biped/steps`.

use super::scenario::BelowGround;
use super::{Failure, Outcome};
use crate::atomic;
use crate::tables::Table;
use gaitlab_fit::biped::{BipedParams, PhaseName, RunOptions, RunResult, Sample, StepRecord};
use gaitlab_fit::control::{Coordination, SetPoint};
use gaitlab_fit::simulate::{ControllerSpec, SimulationSpec, simulate};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerArg {
    Coordination,
    Setpoint,
    Passive,
}

#[derive(clap::Args)]
pub struct SimulateArgs {
    /// Model parameters (TOML; missing keys take Table 1's "Model" column,
    /// fit/models/thesis_table1.toml). Default: the `--gait` file's model, else Table 1.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// A gait (gait.json: `coordination` patterns and the `fixed_point` on S_AL); default: the
    /// reference gait of research/biped-spike.md (G3).
    #[arg(long)]
    pub gait: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = ControllerArg::Coordination)]
    pub controller: ControllerArg,
    /// Steps to simulate.
    #[arg(long, default_value_t = 10)]
    pub steps: usize,
    /// Deviation of the assisted hip at AL, % of its nominal value.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub perturb_hip_pct: f64,
    /// Deviation of the assisted knee at AL, degrees.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub perturb_knee_deg: f64,
    /// A deviated assisted foot that starts below the ground: a toe scuff at t = 0, or let it
    /// pass up through the ground (as `gaitlab scenario stabilization --start-below-ground`).
    #[arg(long, value_enum, default_value = "scuff")]
    pub start_below_ground: BelowGround,
    /// Push-off impulse at UL along the unassisted leg, body-weight seconds.
    #[arg(long, default_value_t = 0.0)]
    pub impulse_bw_s: f64,
    /// First step that gets the push-off impulse.
    #[arg(long, default_value_t = 0)]
    pub impulse_from_step: usize,
    /// Zero-order-hold rate of the set-point controller, Hz (e.g. 1000, a robot's servo
    /// loop); without it the set point is continuous, as in the scenarios.
    #[arg(long)]
    pub setpoint_rate_hz: Option<f64>,
    /// Output sample period, s (0: every integrator step).
    #[arg(long, default_value_t = 0.005)]
    pub sample_period_s: f64,
    /// Integration tolerance.
    #[arg(long, default_value_t = 1e-10)]
    pub tolerance: f64,
    /// Physical contact checks (toe scuffing, flight, friction, negative GRF). The reference
    /// gait is the prototype's and needs them off; a designed gait.json runs with them on.
    #[arg(long, value_parser = ["on", "off"])]
    pub contact_checks: Option<String>,
    /// Output: FILE.csv, FILE.parquet or FILE.mcap.
    #[arg(long)]
    pub out: PathBuf,
}

/// The parts of gait.json the simulator needs (the full schema: docs/outputs.md).
#[derive(Deserialize)]
struct GaitFile {
    /// The model the gait was designed for: its patterns and fixed point belong to it.
    model: BipedParams,
    coordination: Coordination,
    fixed_point: [f64; 4],
}

fn read_gait(path: &Path) -> Result<GaitFile, Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::Input(format!("{}: cannot read: {e}", path.display())))?;
    serde_json::from_str(&text).map_err(|e| {
        Failure::Input(format!(
            "{}: line {}: not a gait.json (expected `model`, `coordination` and `fixed_point`): {e}",
            path.display(),
            e.line()
        ))
    })
}

fn spec(a: &SimulateArgs) -> Result<(SimulationSpec, Option<SetPoint>), Failure> {
    let (gait_model, coordination, start, designed) = match &a.gait {
        Some(p) => {
            let g = read_gait(p)?;
            (Some(g.model), g.coordination, g.fixed_point, true)
        }
        None => (
            None,
            Coordination::reference(),
            Coordination::REFERENCE_SECTION,
            false,
        ),
    };
    let model = match &a.model {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| Failure::Input(format!("{}: cannot read: {e}", p.display())))?;
            BipedParams::from_toml(&text)
                .map_err(|e| Failure::Input(format!("{}: {e}", p.display())))?
        }
        None => gait_model.unwrap_or_default(),
    };
    let contact_checks = match a.contact_checks.as_deref() {
        Some("on") => true,
        Some(_) => false,
        None => designed,
    };
    let run = RunOptions {
        steps: a.steps,
        tolerance: a.tolerance,
        sample_period_s: a.sample_period_s,
        hip_deviation_pct: a.perturb_hip_pct,
        knee_deviation_deg: a.perturb_knee_deg,
        push_off_bw_s: a.impulse_bw_s,
        push_off_from_step: a.impulse_from_step,
        contact_checks,
        start_below_ground: a.start_below_ground.into(),
        ..RunOptions::default()
    };
    let mut s = SimulationSpec {
        model,
        controller: ControllerSpec::Coordination(coordination.clone()),
        run,
        start_section: start,
    };
    let setpoint = match a.controller {
        ControllerArg::Coordination => None,
        ControllerArg::Passive => {
            s.controller = ControllerSpec::Passive;
            None
        }
        ControllerArg::Setpoint => {
            // The nominal trajectory is the coordination gait itself, recorded at 1 kHz.
            let nominal = SimulationSpec {
                run: RunOptions {
                    steps: 2,
                    sample_period_s: 0.001,
                    hip_deviation_pct: 0.0,
                    knee_deviation_deg: 0.0,
                    push_off_bw_s: 0.0,
                    ..run
                },
                ..s.clone()
            };
            let r = simulate(&nominal);
            if let Some(f) = r.failure {
                return Err(Failure::Input(format!(
                    "the nominal gait for the set-point controller does not walk: {f}"
                )));
            }
            if let Some(rate) = a.setpoint_rate_hz
                && !(rate.is_finite() && rate > 0.0)
            {
                return Err(Failure::Input(format!(
                    "--setpoint-rate-hz {rate}: expected a finite rate > 0 Hz"
                )));
            }
            Some(SetPoint::from_nominal(
                &r.samples,
                coordination.gains,
                a.setpoint_rate_hz,
            ))
        }
    };
    Ok((s, setpoint))
}

fn run_spec(s: &SimulationSpec, setpoint: Option<SetPoint>) -> RunResult {
    match setpoint {
        None => simulate(s),
        Some(sp) => {
            let dy = gaitlab_fit::biped::Dynamics::new(s.model);
            let ctrl = gaitlab_fit::control::Controller::SetPoint(sp);
            gaitlab_fit::biped::Simulator::new(&dy, &ctrl, s.run).run(&s.start_section)
        }
    }
}

/// Rows of plain serialisable structs as a table, columns in the structs' field order: numbers
/// become f64 columns, the rest text. (The csv serialiser gives the field order; serde_json's
/// maps would sort the names.)
fn table<T: serde::Serialize>(rows: &[T]) -> Result<Table, String> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(true)
        .from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| format!("table: {e}"))?;
    }
    let bytes = w.into_inner().map_err(|e| format!("table: {e}"))?;
    let mut rdr = csv::Reader::from_reader(bytes.as_slice());
    let names: Vec<String> = rdr
        .headers()
        .map_err(|e| format!("table: {e}"))?
        .iter()
        .map(str::to_string)
        .collect();
    let records: Vec<csv::StringRecord> = rdr
        .records()
        .collect::<Result<_, _>>()
        .map_err(|e| format!("table: {e}"))?;
    let mut t = Table::default();
    for (k, name) in names.iter().enumerate() {
        let cells: Vec<&str> = records.iter().map(|r| r.get(k).unwrap_or("")).collect();
        let numbers: Vec<Option<f64>> = cells.iter().map(|c| c.parse::<f64>().ok()).collect();
        if !cells.is_empty() && numbers.iter().all(Option::is_some) {
            t.f64(name, numbers);
        } else {
            t.str(name, cells.iter().map(|c| c.to_string()).collect());
        }
    }
    Ok(t)
}

fn leg_points(s: &Sample, model: &BipedParams) -> ([[f64; 3]; 2], [[f64; 3]; 3]) {
    let to3 = |p: [f64; 2], side: f64| [p[0], side, p[1]];
    let hip = [s.x_hip_m, s.y_hip_m];
    let toe_u = [
        hip[0] - s.r_unassisted_m * s.phi_unassisted_rad.sin(),
        hip[1] - s.r_unassisted_m * s.phi_unassisted_rad.cos(),
    ];
    let assisted = if s.phase == PhaseName::AS {
        // Two-link swing leg: hip → knee → foot (angles from the upward vertical at the distal end).
        let knee = [
            hip[0] - model.thigh_length_m * s.phi_thigh_rad.sin(),
            hip[1] - model.thigh_length_m * s.phi_thigh_rad.cos(),
        ];
        let foot = [
            knee[0] - model.shank_length_m * s.phi_shank_rad.sin(),
            knee[1] - model.shank_length_m * s.phi_shank_rad.cos(),
        ];
        [to3(hip, 0.1), to3(knee, 0.1), to3(foot, 0.1)]
    } else {
        let foot = [
            hip[0] - s.r_assisted_m * s.phi_thigh_rad.sin(),
            hip[1] - s.r_assisted_m * s.phi_thigh_rad.cos(),
        ];
        let mid = [(hip[0] + foot[0]) / 2.0, (hip[1] + foot[1]) / 2.0];
        [to3(hip, 0.1), to3(mid, 0.1), to3(foot, 0.1)]
    };
    ([to3(hip, 0.0), to3(toe_u, 0.0)], assisted)
}

fn scene(s: &Sample, model: &BipedParams) -> serde_json::Value {
    let (u, a) = leg_points(s, model);
    let ns = (s.t_s.fract() * 1e9).round() as u64;
    let stamp = serde_json::json!({"sec": s.t_s.trunc() as u64, "nsec": ns.min(999_999_999)});
    let pt = |p: &[f64; 3]| serde_json::json!({"x": p[0], "y": p[1], "z": p[2]});
    let line = |pts: &[[f64; 3]], rgba: [f64; 4]| {
        serde_json::json!({
            "type": 0, "pose": {"position": {"x": 0, "y": 0, "z": 0}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
            "thickness": 0.03, "scale_invariant": false, "points": pts.iter().map(pt).collect::<Vec<_>>(),
            "color": {"r": rgba[0], "g": rgba[1], "b": rgba[2], "a": rgba[3]}, "colors": [], "indices": []
        })
    };
    serde_json::json!({
        "deletions": [],
        "entities": [{
            "timestamp": stamp, "frame_id": "world", "id": "biped", "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": false, "metadata": [{"key": "phase", "value": format!("{:?}", s.phase)}],
            "arrows": [], "cubes": [], "cylinders": [], "triangles": [], "texts": [], "models": [],
            "spheres": [{"pose": {"position": pt(&u[0]), "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
                         "size": {"x": 0.12, "y": 0.12, "z": 0.12}, "color": {"r": 0.2, "g": 0.2, "b": 0.2, "a": 1}}],
            "lines": [line(&u, [0.85, 0.37, 0.0, 1.0]), line(&a, [0.0, 0.45, 0.7, 1.0])]
        }]
    })
}

fn write_mcap(path: &Path, r: &RunResult, model: &BipedParams) -> Result<(), String> {
    let mut buf = std::io::Cursor::new(Vec::new());
    let e = |x: mcap::McapError| format!("MCAP: {x}");
    {
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .create(&mut buf)
            .map_err(e)?;
        let meta = std::collections::BTreeMap::new();
        let object = br#"{"type":"object"}"#;
        let s_scene = w
            .add_schema("foxglove.SceneUpdate", "jsonschema", object)
            .map_err(e)?;
        let s_state = w
            .add_schema("gaitlab.BipedSample", "jsonschema", object)
            .map_err(e)?;
        let s_step = w
            .add_schema("gaitlab.BipedStep", "jsonschema", object)
            .map_err(e)?;
        let c_scene = w
            .add_channel(s_scene, "/biped/scene", "json", &meta)
            .map_err(e)?;
        let c_state = w
            .add_channel(s_state, "/biped/state", "json", &meta)
            .map_err(e)?;
        let c_step = w
            .add_channel(s_step, "/biped/steps", "json", &meta)
            .map_err(e)?;
        let put = |w: &mut mcap::Writer<_>, ch: u16, seq: u32, t_s: f64, v: &serde_json::Value| {
            let ns = (t_s.max(0.0) * 1e9).round() as u64;
            let header = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: seq,
                log_time: ns,
                publish_time: ns,
            };
            w.write_to_known_channel(&header, v.to_string().as_bytes())
        };
        for (i, s) in r.samples.iter().enumerate() {
            put(&mut w, c_scene, i as u32, s.t_s, &scene(s, model)).map_err(e)?;
            put(
                &mut w,
                c_state,
                i as u32,
                s.t_s,
                &serde_json::to_value(s).map_err(|x| x.to_string())?,
            )
            .map_err(e)?;
        }
        let mut t_end = 0.0;
        for (i, st) in r.steps.iter().enumerate() {
            t_end += st.step_time_s;
            put(
                &mut w,
                c_step,
                i as u32,
                t_end,
                &serde_json::to_value(st).map_err(|x| x.to_string())?,
            )
            .map_err(e)?;
        }
        w.finish().map_err(e)?;
    }
    atomic::write_file(path, &buf.into_inner())
        .map_err(|x| format!("cannot write {}: {x}", path.display()))
}

pub fn run(a: &SimulateArgs) -> Result<Outcome, Failure> {
    let ext = a
        .out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("csv" | "parquet" | "mcap")) {
        return Err(Failure::Input(format!(
            "--out {}: expected a .csv, .parquet or .mcap file",
            a.out.display()
        )));
    }
    let (s, setpoint) = spec(a)?;
    let r = run_spec(&s, setpoint);
    let bad = |m: String| Failure::Input(m);
    match ext.as_deref() {
        Some("mcap") => write_mcap(&a.out, &r, &s.model).map_err(bad)?,
        Some(x) => {
            let dir = a
                .out
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            let stem = a
                .out
                .file_stem()
                .and_then(|f| f.to_str())
                .unwrap_or("simulation");
            table(&r.samples)
                .and_then(|t| t.write_only(dir, stem, x))
                .map_err(bad)?;
            table::<StepRecord>(&r.steps)
                .and_then(|t| t.write_only(dir, &format!("{stem}_steps"), x))
                .map_err(bad)?;
        }
        None => return Err(bad("--out needs an extension".into())),
    }
    println!(
        "{:>4} {:>9} {:>9} {:>9} {:>11} {:>9}",
        "step", "time s", "length m", "speed m/s", "cadence/min", "peak Nm"
    );
    for st in &r.steps {
        let peak = st
            .peak_u_hip_assisted_nm
            .max(st.peak_u_knee_assisted_nm)
            .max(st.peak_u_hip_unassisted_nm);
        println!(
            "{:>4} {:>9.4} {:>9.4} {:>9.4} {:>11.2} {:>9.1}",
            st.step, st.step_time_s, st.step_length_m, st.speed_m_s, st.cadence_steps_min, peak
        );
    }
    println!(
        "wrote {} ({} samples, {} steps)",
        a.out.display(),
        r.samples.len(),
        r.steps.len()
    );
    match r.failure {
        None => Ok(Outcome::AllOk),
        Some(f) => {
            eprintln!("gaitlab simulate: the model failed: {f}");
            Ok(Outcome::SomeFailed)
        }
    }
}
