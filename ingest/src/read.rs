//! Reading one trial of a session: its files, by their roles, into one [`Trial`].
//!
//! The session loader has already checked that the files exist and form an accepted
//! combination (docs/session-format.md); this module calls the right readers and joins their
//! parts. Every error names the file (and the line or byte offset the reader found).

use crate::session::{FileRole, Session, TrialConfig};
use crate::text::forcecsv::PlateGeometry;
use crate::trial::Trial;

/// Why a trial's files could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error(transparent)]
    C3d(#[from] crate::c3d::C3dError),
    #[error(transparent)]
    Text(#[from] crate::text::TextError),
    #[error(transparent)]
    Mcap(#[from] crate::mcap_io::McapError),
    #[error("trial {trial}: {message}")]
    Session { trial: String, message: String },
}

/// Reads the files of `trial` in `session` into one trial model (lab frame).
pub fn read_trial(session: &Session, trial: &TrialConfig) -> Result<Trial, ReadError> {
    let lab = &session.config.lab;
    let axes = &lab.axes;
    let mut out = Trial::default();
    // An .anc's plates come through the trial's .cal, else forcepla.cal beside the .anc.
    let cal = trial
        .files
        .iter()
        .find(|f| FileRole::of(f) == Some(FileRole::Cal))
        .map(|f| session.path_of(f));
    for rel in &trial.files {
        let path = session.path_of(rel);
        match FileRole::of(rel) {
            Some(FileRole::C3d) => out = crate::c3d::read(&path, axes)?,
            Some(FileRole::Mcap) => out = crate::mcap_io::read(&path)?,
            Some(FileRole::Trc) => out.markers = Some(crate::text::trc::read(&path, axes)?),
            Some(FileRole::Mot) => out.wrenches = crate::text::mot::read(&path, axes)?,
            Some(FileRole::ForceCsv) => {
                let mut plates = lab.plates.clone();
                plates.sort_by_key(|p| p.number);
                let mut geometry = Vec::new();
                for (i, p) in plates.iter().enumerate() {
                    if p.number as usize != i + 1 {
                        return Err(ReadError::Session {
                            trial: trial.name.clone(),
                            message: format!(
                                "a force CSV needs plates numbered 1, 2, … in lab.plates; plate {} is missing",
                                i + 1
                            ),
                        });
                    }
                    geometry.push(PlateGeometry::from_config(p).ok_or_else(|| {
                        ReadError::Session {
                            trial: trial.name.clone(),
                            message: format!(
                                "lab.plates: plate {} has no corners_m, which a force CSV needs",
                                p.number
                            ),
                        }
                    })?);
                }
                out.plates =
                    crate::text::forcecsv::read(&path, &geometry, lab.force_csv.as_ref(), axes)?;
            }
            Some(FileRole::Anc) => {
                let cal = cal
                    .clone()
                    .or_else(|| crate::text::anc::default_cal_path(&path))
                    .ok_or_else(|| ReadError::Session {
                        trial: trial.name.clone(),
                        message: format!(
                            "{} needs its force-plate calibration: list the .cal among the files, or put forcepla.cal beside it",
                            path.display()
                        ),
                    })?;
                let t = crate::text::anc::read_trial(&path, Some(&cal), axes)?;
                out.plates = t.plates;
                out.analogs = t.analogs;
            }
            Some(FileRole::Cal) => {}
            None => {
                return Err(ReadError::Session {
                    trial: trial.name.clone(),
                    message: format!("{} has an unknown format", path.display()),
                });
            }
        }
    }
    Ok(out)
}
