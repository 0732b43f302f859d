//! `gaitlab sample-data --out DIR`: regenerate the bundled synthetic sessions; with
//! `--from-gait G.json`, synthesise one treadmill session from the walking model instead
//! (gaitlab_fit::subject::synth: the gait walked, recorded as plates and markers in a C3D on
//! the bundled sessions' belt plates).

use super::{Failure, Outcome};
use gaitlab_fit::subject::synth::{ModelSessionSpec, write_model_session};
use gaitlab_ingest::trial::Side;
use gaitlab_sample_data::gait::{PLATE_RATE_HZ, SAMPLES_PER_FRAME};
use gaitlab_sample_data::signals::plate_geometry;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct SampleDataArgs {
    /// Folder to write the sessions into (created; must not be an input folder).
    #[arg(long)]
    pub out: PathBuf,
    /// Synthesise one session from this gait.json (docs/sample-data.md, "Model sessions")
    /// instead of the bundled ones.
    #[arg(long)]
    pub from_gait: Option<PathBuf>,
    /// Model session: subject id (its folder name).
    #[arg(long, default_value = "M01", requires = "from_gait")]
    pub id: String,
    /// Model session: the push-off side (the model's unassisted leg walks there).
    #[arg(long, default_value = "right", requires = "from_gait")]
    pub pushoff_side: Side,
    /// Model session: body height written to session.toml, m (the model has none).
    #[arg(long, default_value_t = 1.887, requires = "from_gait")]
    pub height_m: f64,
    /// Model session: trial length, s.
    #[arg(long, default_value_t = 14.0, requires = "from_gait")]
    pub duration_s: f64,
}

pub fn run(a: &SampleDataArgs) -> Result<Outcome, Failure> {
    match &a.from_gait {
        None => bundled(&a.out),
        Some(g) => model_session(a, g),
    }
}

fn bundled(out: &Path) -> Result<Outcome, Failure> {
    let written = gaitlab_sample_data::generate_all(out).map_err(|e| {
        Failure::Input(format!(
            "cannot generate the sample data into {}: {e}",
            out.display()
        ))
    })?;
    for p in &written {
        println!("wrote {}", p.display());
    }
    Ok(Outcome::AllOk)
}

fn model_session(a: &SampleDataArgs, gait: &Path) -> Result<Outcome, Failure> {
    let g = gaitlab_fit::gait::Gait::load(gait).map_err(|e| Failure::Input(e.to_string()))?;
    if !(a.duration_s.is_finite() && a.duration_s > 0.0 && a.duration_s <= 600.0) {
        return Err(Failure::Input(format!(
            "--duration-s {}: expected a trial length in (0, 600] s",
            a.duration_s
        )));
    }
    let (lo, hi) = gaitlab_fit::subject::scaling::ADULT_HEIGHT_M;
    if !(lo..=hi).contains(&a.height_m) {
        return Err(Failure::Input(format!(
            "--height-m {}: expected an adult's height in metres ({lo}–{hi})",
            a.height_m
        )));
    }
    let spec = ModelSessionSpec {
        id: a.id.clone(),
        gait: g,
        pushoff_side: a.pushoff_side,
        height_m: a.height_m,
        duration_s: a.duration_s,
        plates: [
            plate_geometry(Side::Left, PLATE_RATE_HZ, 0),
            plate_geometry(Side::Right, PLATE_RATE_HZ, 0),
        ],
        plate_rate_hz: PLATE_RATE_HZ,
        plate_samples_per_frame: SAMPLES_PER_FRAME,
    };
    std::fs::create_dir_all(&a.out)
        .map_err(|e| Failure::Input(format!("cannot create {}: {e}", a.out.display())))?;
    let dir = write_model_session(&spec, &a.out).map_err(|e| {
        Failure::Input(format!(
            "cannot synthesise a session from {}: {e}",
            gait.display()
        ))
    })?;
    println!("wrote {}", dir.display());
    Ok(Outcome::AllOk)
}
