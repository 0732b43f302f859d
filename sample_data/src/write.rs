//! Writing session folders: each subject's trial files in its lab's format, `session.toml`
//! (a serialised [`SessionConfig`]) and `truth.json`, built in a temporary folder next to the
//! destination and renamed into place, so a session folder is never seen half-written.
//!
//! File names: `<trial>.c3d`; `<trial>.trc` + `<trial>_forces.csv.gz`; `<trial>.mcap`. A
//! TRC + force-CSV lab cannot record an analog channel, so that subject's PA trial (the one
//! trial that needs the recorded belt speed) is written as a C3D in the same lab axes.

use crate::protocol::{FileFormat, SubjectSpec, TrialKind, subjects};
use crate::signals::{belt_of, marker_label, plate_geometry};
use crate::truth::{NoStrides, SessionTruth, SubjectTruth};
use crate::{Synthesis, synthesize};
use gaitlab_ingest::session::{
    BeltSpeed, FORMAT_VERSION, Lab, MarkerMapping, PlateConfig, SegmentLengths, SessionConfig,
    Subject, TrialConfig,
};
use gaitlab_ingest::trial::Side;
use std::collections::BTreeMap;
use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Why the sample data could not be generated.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    #[error(transparent)]
    Reach(#[from] crate::kinematics::ReachError),
    #[error(transparent)]
    NoStrides(#[from] NoStrides),
    #[error("{}: {source}", .path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: cannot write MCAP: {message}", .path.display())]
    Mcap { path: PathBuf, message: String },
    #[error("session.toml of {id}: {source}")]
    Toml {
        id: String,
        #[source]
        source: toml::ser::Error,
    },
    #[error("truth.json of {id}: {source}")]
    Json {
        id: String,
        #[source]
        source: serde_json::Error,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> GenerateError + '_ {
    move |source| GenerateError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes every bundled session into `out_dir/<ID>/` and returns the files written, in order.
pub fn generate_all(out_dir: &Path) -> Result<Vec<PathBuf>, GenerateError> {
    fs::create_dir_all(out_dir).map_err(io_err(out_dir))?;
    let mut written = Vec::new();
    for subject in subjects() {
        written.extend(write_session(&subject, out_dir)?);
    }
    Ok(written)
}

/// How one trial of a subject is stored.
fn trial_format(subject: &SubjectSpec, kind: TrialKind) -> FileFormat {
    match (subject.format, kind) {
        (FileFormat::TrcForceCsv, TrialKind::PushoffAdaptive) => FileFormat::C3d,
        (f, _) => f,
    }
}

/// Writes one subject's session folder `out_dir/<ID>/` atomically; returns its files.
pub fn write_session(subject: &SubjectSpec, out_dir: &Path) -> Result<Vec<PathBuf>, GenerateError> {
    let tmp = out_dir.join(format!(".{}.partial", subject.id));
    if tmp.exists() {
        fs::remove_dir_all(&tmp).map_err(io_err(&tmp))?;
    }
    fs::create_dir_all(&tmp).map_err(io_err(&tmp))?;

    let mut names = Vec::new();
    let mut trials = Vec::new();
    let mut truths = Vec::new();
    for kind in TrialKind::ALL {
        let syn = synthesize(subject, kind)?;
        let files = write_trial(subject, kind, &syn, &tmp)?;
        names.extend(files.iter().cloned());
        trials.push(trial_config(subject, kind, files));
        truths.push(syn.truth);
    }

    let config = session_config(subject, trials);
    let toml_text = toml::to_string(&config).map_err(|source| GenerateError::Toml {
        id: subject.id.into(),
        source,
    })?;
    write_file(&tmp.join("session.toml"), toml_text.as_bytes())?;
    names.push(PathBuf::from("session.toml"));

    let truth = SessionTruth {
        id: subject.id.to_string(),
        subject: SubjectTruth {
            mass_kg: subject.mass_kg,
            height_m: subject.height_m,
            pushoff_side: subject.pushoff_side,
        },
        trials: truths,
    };
    let mut json = serde_json::to_string_pretty(&truth).map_err(|source| GenerateError::Json {
        id: subject.id.into(),
        source,
    })?;
    json.push('\n');
    write_file(&tmp.join("truth.json"), json.as_bytes())?;
    names.push(PathBuf::from("truth.json"));

    // Swap the finished folder in: the old one (if any) is moved aside first, so at every
    // moment the destination is either the complete old session or the complete new one.
    let dest = out_dir.join(subject.id);
    let old = out_dir.join(format!(".{}.old", subject.id));
    if old.exists() {
        fs::remove_dir_all(&old).map_err(io_err(&old))?;
    }
    if dest.exists() {
        fs::rename(&dest, &old).map_err(io_err(&dest))?;
    }
    fs::rename(&tmp, &dest).map_err(io_err(&dest))?;
    if old.exists() {
        fs::remove_dir_all(&old).map_err(io_err(&old))?;
    }
    Ok(names.into_iter().map(|n| dest.join(n)).collect())
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), GenerateError> {
    fs::write(path, bytes).map_err(io_err(path))
}

fn create(path: &Path) -> Result<BufWriter<fs::File>, GenerateError> {
    Ok(BufWriter::new(
        fs::File::create(path).map_err(io_err(path))?,
    ))
}

/// Writes one trial's files into `dir`; returns their names relative to it.
fn write_trial(
    subject: &SubjectSpec,
    kind: TrialKind,
    syn: &Synthesis,
    dir: &Path,
) -> Result<Vec<PathBuf>, GenerateError> {
    let name = kind.name();
    let trial = &syn.trial;
    match trial_format(subject, kind) {
        FileFormat::C3d => {
            let rel = PathBuf::from(format!("{name}.c3d"));
            let path = dir.join(&rel);
            let mut out = create(&path)?;
            gaitlab_ingest::c3d::write(trial, &subject.axes, &mut out).map_err(io_err(&path))?;
            out.flush().map_err(io_err(&path))?;
            Ok(vec![rel])
        }
        FileFormat::TrcForceCsv => {
            let trc = PathBuf::from(format!("{name}.trc"));
            let path = dir.join(&trc);
            let mut out = create(&path)?;
            let markers = trial
                .markers
                .as_ref()
                .expect("synthesised trials have markers");
            gaitlab_ingest::text::trc::write(markers, &subject.axes, &mut out)
                .map_err(io_err(&path))?;
            out.flush().map_err(io_err(&path))?;

            let csv = PathBuf::from(format!("{name}_forces.csv.gz"));
            let path = dir.join(&csv);
            let mut gz = gaitlab_ingest::text::forcecsv::gzip_writer(create(&path)?);
            gaitlab_ingest::text::forcecsv::write(&trial.plates, &mut gz).map_err(io_err(&path))?;
            gz.finish()
                .map_err(io_err(&path))?
                .flush()
                .map_err(io_err(&path))?;
            Ok(vec![trc, csv])
        }
        FileFormat::Mcap => {
            let rel = PathBuf::from(format!("{name}.mcap"));
            let path = dir.join(&rel);
            let out = create(&path)?;
            gaitlab_ingest::mcap_io::write(trial, out).map_err(|e| GenerateError::Mcap {
                path: path.clone(),
                message: e.to_string(),
            })?;
            Ok(vec![rel])
        }
    }
}

fn trial_config(subject: &SubjectSpec, kind: TrialKind, files: Vec<PathBuf>) -> TrialConfig {
    let belt_speed = match kind {
        TrialKind::PushoffAdaptive => BeltSpeed::Channel {
            belt_speed_channel: "belt_speed".into(),
        },
        _ => BeltSpeed::Constant {
            belt_speed_m_s: kind.start_belt_speed_m_s(subject),
        },
    };
    TrialConfig {
        name: kind.name().into(),
        mode: kind.mode(),
        belt_speed,
        files,
    }
}

/// The session.toml of a subject. Plate geometry is stated only where some trial file carries
/// none (the force CSV), in the file frame.
pub fn session_config(subject: &SubjectSpec, trials: Vec<TrialConfig>) -> SessionConfig {
    let body = crate::kinematics::Body::of(subject);
    let needs_geometry = subject.format == FileFormat::TrcForceCsv;
    let plates = [Side::Left, Side::Right]
        .into_iter()
        .enumerate()
        .map(|(i, side)| {
            let g = plate_geometry(side, crate::gait::PLATE_RATE_HZ, 0);
            debug_assert_eq!(belt_of(g.corners_m[0][2]), side);
            PlateConfig {
                number: i as u32 + 1,
                side,
                corners_m: needs_geometry.then(|| g.corners_m.map(|c| subject.axes.to_file(c))),
                origin_m: needs_geometry.then_some(g.origin_m),
            }
        })
        .collect();
    let mapping = |side: Side| MarkerMapping {
        pelvis: marker_label(side, "pelvis"),
        hip: marker_label(side, "hip"),
        knee: marker_label(side, "knee"),
        ankle: marker_label(side, "ankle"),
        heel: marker_label(side, "heel"),
        toe: marker_label(side, "toe"),
    };
    let markers = BTreeMap::from([
        (Side::Left, mapping(Side::Left)),
        (Side::Right, mapping(Side::Right)),
    ]);
    SessionConfig {
        format_version: FORMAT_VERSION,
        subject: Subject {
            id: subject.id.into(),
            body_mass_kg: subject.mass_kg,
            height_m: subject.height_m,
            age_years: Some(subject.age_years),
            sex: Some(subject.sex),
            pushoff_side: subject.pushoff_side,
            segment_lengths_m: Some(SegmentLengths {
                thigh: Some(round_mm(body.thigh_m)),
                shank: Some(round_mm(body.shank_m)),
                foot: Some(round_mm(body.foot_m)),
                leg: Some(round_mm(body.leg_m())),
            }),
        },
        lab: Lab {
            axes: subject.axes,
            plates,
            markers,
            force_csv: None,
            angles: None,
        },
        trials,
    }
}

fn round_mm(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}
