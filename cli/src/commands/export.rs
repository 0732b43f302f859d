//! `gaitlab export FIT_DIR --out DIR`: a gait (FIT_DIR/gait.json, or a gait.json path) to the
//! files a gait-training robot's controller loads ([`crate::controller_export`],
//! docs/controller-export.md); nothing is written into the input folder.

use super::{Failure, Outcome};
use crate::controller_export::export_gait;
use gaitlab_fit::export::{ASSISTED_CSV, DEFAULT_SETPOINT_RATE_HZ, UNASSISTED_CSV};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct ExportArgs {
    /// A fit folder holding gait.json (written by `gaitlab fit` or `gaitlab gait design`), or a
    /// gait.json file.
    pub fit_dir: PathBuf,
    /// Output folder (created; must not be the input folder).
    #[arg(long)]
    pub out: PathBuf,
    /// Zero-order-hold rate of the set-point controller, Hz.
    #[arg(long, default_value_t = DEFAULT_SETPOINT_RATE_HZ)]
    pub setpoint_rate_hz: f64,
}

/// The gait.json an argument names.
fn gait_path(arg: &Path) -> Result<(PathBuf, PathBuf), Failure> {
    if arg.is_dir() {
        let p = arg.join("gait.json");
        if !p.is_file() {
            return Err(Failure::Input(format!(
                "{}: no gait.json in this folder; run `gaitlab fit SESSION --out {}` (or \
                 `gaitlab gait design … --out {}`) first, or pass a gait.json file",
                p.display(),
                arg.display(),
                arg.display()
            )));
        }
        Ok((p, arg.to_path_buf()))
    } else if arg.is_file() {
        let dir = arg
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."))
            .to_path_buf();
        Ok((arg.to_path_buf(), dir))
    } else {
        Err(Failure::Input(format!(
            "{}: no such file or folder; expected a fit folder holding gait.json (run `gaitlab \
             fit` or `gaitlab gait design` first) or a gait.json file",
            arg.display()
        )))
    }
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

pub fn run(a: &ExportArgs) -> Result<Outcome, Failure> {
    let (gait_file, input_dir) = gait_path(&a.fit_dir)?;
    if same_dir(&a.out, &input_dir) {
        return Err(Failure::Input(format!(
            "--out {}: is the input folder; outputs are never written into input folders",
            a.out.display()
        )));
    }
    let done = export_gait(&gait_file, &a.out, a.setpoint_rate_hz).map_err(Failure::Input)?;
    let f = &done.file;
    println!(
        "wrote {}: controller.json (Bézier degree {} / {}, set-point {} + {} points at {} Hz), \
         {ASSISTED_CSV}, {UNASSISTED_CSV}, nominal.mcap ({} samples); gait {:.3} m/s, ρ {:.3}",
        a.out.display(),
        f.coordination.swings[0].bezier_degree,
        f.coordination.swings[1].bezier_degree,
        f.setpoint.assisted.samples,
        f.setpoint.unassisted.samples,
        f.setpoint.rate_hz,
        done.mcap_samples,
        f.gait.speed_m_s,
        f.gait.spectral_radius,
    );
    Ok(Outcome::AllOk)
}
