//! `gaitlab convert FILE --out DIR [--axes X,Y,Z]`: any supported trial file to OpenSim's
//! formats — `<stem>.trc` for the markers and `<stem>.mot` for each plate's ground reaction
//! (force on the body, CoP, free moment) in OpenSim's column conventions. The conversion gait
//! labs do most: a C3D becomes OpenSim input.
//!
//! OpenSim expects Y up and X forward. `--axes` says which signed file axis is gaitlab's x
//! (forward), y (up) and z (right), e.g. `--axes +X,+Z,-Y` for a Z-up lab walking along +X;
//! without it the file's own axes are kept (as OpenSim's own C3D reader does), which is only
//! right for a Y-up file — so a file whose plates are not horizontal in the mapped frame is
//! refused with a message saying what to pass, rather than converted with a wrong vertical.

use super::{Failure, Outcome};
use crate::atomic;
use gaitlab_ingest::forceplate::{DEFAULT_FORCE_THRESHOLD_N, PlateFrame, lab_wrench};
use gaitlab_ingest::frame::{AxisMap, SignedAxis};
use gaitlab_ingest::session::FileRole;
use gaitlab_ingest::trial::{Trial, WrenchStream};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct ConvertArgs {
    /// A C3D, MCAP, TRC or MOT/STO trial file.
    pub file: PathBuf,
    /// Output folder for <stem>.trc and <stem>.mot.
    #[arg(long)]
    pub out: PathBuf,
    /// The signed file axes that are gaitlab's x (forward), y (up), z (right), e.g. +X,+Z,-Y.
    #[arg(long, allow_hyphen_values = true)]
    pub axes: Option<String>,
    /// Vertical force below which CoP and free moment are undefined (written as 0), N.
    #[arg(long, default_value_t = DEFAULT_FORCE_THRESHOLD_N)]
    pub threshold_n: f64,
}

fn axes(a: Option<&str>) -> Result<AxisMap, Failure> {
    let Some(a) = a else {
        return Ok(AxisMap::IDENTITY);
    };
    let a: Vec<&str> = a.split(',').collect();
    if a.len() != 3 {
        return Err(Failure::Input(format!(
            "--axes: expected three signed axes X,Y,Z such as +X,+Z,-Y, found {}",
            a.len()
        )));
    }
    let p = |s: &&str| {
        s.parse::<SignedAxis>()
            .map_err(|e| Failure::Input(format!("--axes: {e}")))
    };
    let m = AxisMap {
        x: p(&a[0])?,
        y: p(&a[1])?,
        z: p(&a[2])?,
    };
    m.validate()
        .map_err(|e| Failure::Input(format!("--axes: {e}")))?;
    Ok(m)
}

fn stem(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let lower = name.to_ascii_lowercase();
    for ext in [
        ".csv.gz", ".c3d", ".mcap", ".trc", ".mot", ".sto", ".csv", ".anc",
    ] {
        if lower.ends_with(ext) {
            return name[..name.len() - ext.len()].to_string();
        }
    }
    name
}

/// The plates' ground reactions as OpenSim-ready streams (CoP and free moment 0 where unloaded,
/// as OpenSim's tools expect numbers in every cell).
pub fn plate_streams(trial: &Trial, threshold_n: f64) -> Result<Vec<WrenchStream>, String> {
    let mut out = Vec::new();
    for (i, p) in trial.plates.iter().enumerate() {
        let frame = PlateFrame::of(p)
            .ok_or_else(|| format!("plate {} ({}) has degenerate corners", i + 1, p.label))?;
        let normal = frame.to_lab([0.0, 0.0, 1.0]);
        if normal[1].abs() < 0.99 {
            return Err(format!(
                "plate {} is not horizontal in the output frame (its normal is {normal:.3?}): the file is not Y up; \
                 pass --axes with the file axes that are forward, up and right (e.g. --axes +X,+Z,-Y for a Z-up lab)",
                i + 1
            ));
        }
        let w = lab_wrench(p, threshold_n)
            .ok_or_else(|| format!("plate {}: degenerate corners", i + 1))?;
        out.push(WrenchStream {
            label: format!("{}", i + 1),
            side: None,
            time: p.time,
            grf_n: w.iter().map(|x| x.grf_n).collect(),
            cop_m: w
                .iter()
                .map(|x| {
                    if x.cop_m[0].is_finite() {
                        x.cop_m
                    } else {
                        [0.0; 3]
                    }
                })
                .collect(),
            free_moment_nm: w
                .iter()
                .map(|x| {
                    if x.free_moment_nm.is_finite() {
                        x.free_moment_nm
                    } else {
                        0.0
                    }
                })
                .collect(),
        });
    }
    Ok(out)
}

pub fn run(a: &ConvertArgs) -> Result<Outcome, Failure> {
    let map = axes(a.axes.as_deref())?;
    let bad = |e: String| Failure::Input(e);
    let trial = match FileRole::of(&a.file) {
        Some(FileRole::C3d) => {
            gaitlab_ingest::c3d::read(&a.file, &map).map_err(|e| bad(e.to_string()))?
        }
        Some(FileRole::Mcap) => {
            gaitlab_ingest::mcap_io::read(&a.file).map_err(|e| bad(e.to_string()))?
        }
        Some(FileRole::Trc) => Trial {
            markers: Some(
                gaitlab_ingest::text::trc::read(&a.file, &map).map_err(|e| bad(e.to_string()))?,
            ),
            ..Trial::default()
        },
        Some(FileRole::Mot) => Trial {
            wrenches: gaitlab_ingest::text::mot::read(&a.file, &map)
                .map_err(|e| bad(e.to_string()))?,
            ..Trial::default()
        },
        Some(FileRole::Anc) => {
            let cal = gaitlab_ingest::text::anc::default_cal_path(&a.file).ok_or_else(|| {
                bad(format!(
                    "{}: no forcepla.cal beside it, so its plates have no calibration or geometry",
                    a.file.display()
                ))
            })?;
            gaitlab_ingest::text::anc::read_trial(&a.file, Some(&cal), &map)
                .map_err(|e| bad(e.to_string()))?
        }
        Some(FileRole::Cal) => {
            return Err(bad(format!(
                "{}: a .cal holds only force-plate calibration; convert the .anc it belongs to",
                a.file.display()
            )));
        }
        Some(FileRole::ForceCsv) => {
            return Err(bad(format!(
                "{}: a force CSV carries no plate geometry; convert the session's trial through its session.toml instead",
                a.file.display()
            )));
        }
        None => {
            return Err(bad(format!(
                "{}: unknown format; expected .c3d, .mcap, .trc, .mot, .sto or .anc",
                a.file.display()
            )));
        }
    };
    let mut streams = plate_streams(&trial, a.threshold_n)
        .map_err(|e| bad(format!("{}: {e}", a.file.display())))?;
    streams.extend(trial.wrenches.iter().cloned());
    let stem = stem(&a.file);
    let mut written = Vec::new();
    if let Some(m) = &trial.markers {
        let mut buf = Vec::new();
        gaitlab_ingest::text::trc::write(m, &AxisMap::IDENTITY, &mut buf)
            .map_err(|e| bad(format!("TRC: {e}")))?;
        let p = a.out.join(format!("{stem}.trc"));
        atomic::write_file(&p, &buf)
            .map_err(|e| bad(format!("cannot write {}: {e}", p.display())))?;
        written.push(p);
    }
    if !streams.is_empty() {
        let mut buf = Vec::new();
        gaitlab_ingest::text::mot::write(&streams, &AxisMap::IDENTITY, &mut buf)
            .map_err(|e| bad(format!("MOT: {e}")))?;
        let p = a.out.join(format!("{stem}.mot"));
        atomic::write_file(&p, &buf)
            .map_err(|e| bad(format!("cannot write {}: {e}", p.display())))?;
        written.push(p);
    }
    if written.is_empty() {
        return Err(bad(format!(
            "{}: no markers and no force plates to convert",
            a.file.display()
        )));
    }
    for p in written {
        println!("wrote {}", p.display());
    }
    Ok(Outcome::AllOk)
}
