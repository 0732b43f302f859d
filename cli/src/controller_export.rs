//! A gait to the files a gait-training robot's controller loads (docs/controller-export.md),
//! the work shared by `gaitlab export` and `gaitlab run`'s export stage: `controller.json`
//! (schema docs/controller.schema.json), the set-point strategy's nominal trajectory as
//! `nominal_assisted.csv` and `nominal_unassisted.csv`, and `nominal.mcap` with the nominal
//! gait's joint trajectories for replay in Foxglove. Each file is written atomically,
//! controller.json last (its presence says the export is complete).

use crate::atomic;
use gaitlab_fit::export::{
    self, ASSISTED_CSV, CONTROLLER_FORMAT_VERSION, ControllerFile, Export, NominalRow,
    UNASSISTED_CSV,
};
use gaitlab_fit::gait::Gait;
use std::path::Path;

/// The files an export writes, relative to its output folder.
pub const EXPORT_FILES: [&str; 4] = [
    ASSISTED_CSV,
    UNASSISTED_CSV,
    "nominal.mcap",
    "controller.json",
];

/// A finished export.
pub struct ExportDone {
    pub file: ControllerFile,
    /// Samples in nominal.mcap.
    pub mcap_samples: usize,
}

/// JSON Schema (2020-12) of the `/nominal/joints` messages.
const JOINTS_SCHEMA: &str = r#"{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"gaitlab.NominalJoints","type":"object","required":["t_s","phase","theta_rad","s","assisted_hip_rad","assisted_knee_rad","unassisted_hip_rad","assisted_hip_rad_s","assisted_knee_rad_s","unassisted_hip_rad_s","assisted_hip_nm","assisted_knee_nm","unassisted_hip_nm","controlled"],"properties":{"t_s":{"type":"number","description":"time from the assisted lift-off at the fixed point, s"},"phase":{"enum":["AS","DS1","US","DS2"]},"theta_rad":{"type":["number","null"],"description":"phase variable of the swing in progress, rad"},"s":{"type":["number","null"],"description":"normalised phase (theta - theta_s)/(theta_f - theta_s)"},"assisted_hip_rad":{"type":"number","description":"phi_thigh - phi_unassisted"},"assisted_knee_rad":{"type":"number","description":"phi_shank - phi_thigh (flexion positive)"},"unassisted_hip_rad":{"type":"number","description":"phi_unassisted - phi_assisted"},"assisted_hip_rad_s":{"type":"number"},"assisted_knee_rad_s":{"type":"number"},"unassisted_hip_rad_s":{"type":"number"},"assisted_hip_nm":{"type":"number","description":"u1"},"assisted_knee_nm":{"type":"number","description":"u2"},"unassisted_hip_nm":{"type":"number","description":"u3"},"controlled":{"type":"array","items":{"type":"boolean"},"minItems":3,"maxItems":3,"description":"whether each joint's coordinate is enforced now"}}}"#;

/// Exports the gait read from `gait_file` into `out`.
pub fn export_gait(
    gait_file: &Path,
    out: &Path,
    setpoint_rate_hz: f64,
) -> Result<ExportDone, String> {
    let gait = Gait::load(gait_file).map_err(|e| e.to_string())?;
    let mut e = export::export(&gait, setpoint_rate_hz)
        .map_err(|x| format!("{}: {x}", gait_file.display()))?;
    if let Some(p) = e.file.provenance.as_object_mut() {
        p.insert("gait_file".into(), gait_file.display().to_string().into());
    }
    let write = |name: &str, bytes: &[u8]| {
        let p = out.join(name);
        atomic::write_file(&p, bytes).map_err(|x| format!("cannot write {}: {x}", p.display()))
    };
    write(
        ASSISTED_CSV,
        export::nominal_csv(&e.file.setpoint.assisted).as_bytes(),
    )?;
    write(
        UNASSISTED_CSV,
        export::nominal_csv(&e.file.setpoint.unassisted).as_bytes(),
    )?;
    let rows = export::nominal_rows(&e.nominal, &gait.coordination);
    write_mcap(&out.join("nominal.mcap"), &e, &rows)?;
    write("controller.json", e.file.to_json().as_bytes())?;
    Ok(ExportDone {
        file: e.file,
        mcap_samples: rows.len(),
    })
}

fn write_mcap(path: &Path, e: &Export, rows: &[NominalRow]) -> Result<(), String> {
    let mut buf = std::io::Cursor::new(Vec::new());
    let err = |x: mcap::McapError| format!("MCAP: {x}");
    {
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("gaitlab")
            .library("gaitlab export")
            .create(&mut buf)
            .map_err(err)?;
        let mut meta = std::collections::BTreeMap::new();
        meta.insert(
            "format_version".to_string(),
            CONTROLLER_FORMAT_VERSION.to_string(),
        );
        meta.insert(
            "setpoint_rate_hz".to_string(),
            e.file.setpoint.rate_hz.to_string(),
        );
        w.write_metadata(&mcap::records::Metadata {
            name: "gaitlab.controller".to_string(),
            metadata: meta,
        })
        .map_err(err)?;
        let schema = w
            .add_schema(
                "gaitlab.NominalJoints",
                "jsonschema",
                JOINTS_SCHEMA.as_bytes(),
            )
            .map_err(err)?;
        let mut chmeta = std::collections::BTreeMap::new();
        chmeta.insert(
            "sample_period_s".to_string(),
            export::NOMINAL_SAMPLE_PERIOD_S.to_string(),
        );
        chmeta.insert("units".to_string(), "rad, rad/s, N m, s".to_string());
        let ch = w
            .add_channel(schema, "/nominal/joints", "json", &chmeta)
            .map_err(err)?;
        for (i, r) in rows.iter().enumerate() {
            let ns = (r.t_s.max(0.0) * 1e9).round() as u64;
            let header = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i as u32,
                log_time: ns,
                publish_time: ns,
            };
            let body = serde_json::to_vec(r).map_err(|x| x.to_string())?;
            w.write_to_known_channel(&header, &body).map_err(err)?;
        }
        w.finish().map_err(err)?;
    }
    atomic::write_file(path, &buf.into_inner())
        .map_err(|x| format!("cannot write {}: {x}", path.display()))
}
