//! `gaitlab inspect FILE [--json]`: what a lab file holds — format, rates, frames, duration,
//! channel and marker labels, plates (type, corners, origin), events, and per plate the mean
//! and peak vertical force. Field names are documented in docs/outputs.md.
//!
//! The file is read in its own axes (no session, so no axis mapping). A plate's vertical force
//! is the force along its normal, |Fz| in plate axes, which needs no knowledge of the lab's up.

use super::{Failure, Outcome};
use gaitlab_ingest::frame::AxisMap;
use gaitlab_ingest::session::FileRole;
use gaitlab_ingest::text::forcecsv::PlateGeometry;
use gaitlab_ingest::trial::{PlateType, Trial};
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct InspectArgs {
    /// A C3D, TRC, MOT/STO, force-plate CSV (.csv, .csv.gz) or MCAP file.
    pub file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
pub struct Inspection {
    pub file: String,
    pub format: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub markers: Option<MarkersInfo>,
    pub plates: Vec<PlateInfo>,
    pub force_sets: Vec<ForceSetInfo>,
    pub analogs: Vec<AnalogInfo>,
    pub events: Vec<EventInfo>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub mcap_channels: Vec<McapChannel>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

#[derive(Serialize)]
pub struct MarkersInfo {
    pub rate_hz: f64,
    pub frames: usize,
    pub first_time_s: f64,
    pub duration_s: f64,
    pub labels: Vec<String>,
    /// Samples (marker × frame) that are gaps.
    pub gap_samples: usize,
}

#[derive(Serialize)]
pub struct PlateInfo {
    pub label: String,
    #[serde(rename = "type")]
    pub plate_type: &'static str,
    pub rate_hz: f64,
    pub samples: usize,
    pub first_time_s: f64,
    pub duration_s: f64,
    pub corners_m: [[f64; 3]; 4],
    pub origin_m: [f64; 3],
    pub mean_vertical_n: f64,
    pub peak_vertical_n: f64,
}

#[derive(Serialize)]
pub struct ForceSetInfo {
    pub label: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub side: Option<String>,
    pub rate_hz: f64,
    pub samples: usize,
    pub first_time_s: f64,
    pub duration_s: f64,
    /// Along the file's +Y (OpenSim files are Y up).
    pub mean_vertical_n: f64,
    pub peak_vertical_n: f64,
}

#[derive(Serialize)]
pub struct AnalogInfo {
    pub label: String,
    pub unit: String,
    pub rate_hz: f64,
    pub samples: usize,
}

#[derive(Serialize)]
pub struct EventInfo {
    pub label: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub side: Option<String>,
    pub time_s: f64,
}

#[derive(Serialize)]
pub struct McapChannel {
    pub topic: String,
    pub message_encoding: String,
    pub schema_name: Option<String>,
    pub schema_encoding: Option<String>,
    pub message_count: u64,
}

fn mean_peak(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut sum, mut n, mut peak) = (0.0, 0usize, 0.0f64);
    for x in v.filter(|x| x.is_finite()) {
        sum += x;
        n += 1;
        peak = peak.max(x);
    }
    (if n > 0 { sum / n as f64 } else { 0.0 }, peak)
}

/// Reads a force CSV whose plate count is unknown: the most plates whose six columns are all
/// there (the reader rejects a listed plate with missing columns).
fn read_force_csv(path: &Path) -> Result<Trial, String> {
    let square = PlateGeometry {
        corners_m: [
            [0.25, 0.25, 0.0],
            [-0.25, 0.25, 0.0],
            [-0.25, -0.25, 0.0],
            [0.25, -0.25, 0.0],
        ],
        origin_m: [0.0; 3],
    };
    let mut first_err = None;
    for n in (1..=8).rev() {
        match gaitlab_ingest::text::forcecsv::read(path, &vec![square; n], None, &AxisMap::IDENTITY)
        {
            Ok(plates) => {
                return Ok(Trial {
                    plates,
                    ..Trial::default()
                });
            }
            Err(e) => {
                first_err.get_or_insert(e.to_string());
            }
        }
    }
    Err(first_err.unwrap_or_default())
}

pub fn inspect(path: &Path) -> Result<Inspection, String> {
    let id = AxisMap::IDENTITY;
    let role = FileRole::of(path).ok_or_else(|| {
        format!(
            "{}: unknown format; expected .c3d, .trc, .csv, .csv.gz, .mot, .sto, .mcap or .anc",
            path.display()
        )
    })?;
    let mut notes = Vec::new();
    let mut mcap_channels = Vec::new();
    let (format, trial) = match role {
        FileRole::C3d => {
            let info = gaitlab_ingest::c3d::info(path).map_err(|e| e.to_string())?;
            notes.push(format!(
                "processor {}, {} data, points in {}{}",
                info.processor,
                if info.float_data { "float" } else { "integer" },
                info.point_units,
                if info.manufacturer.is_empty() {
                    String::new()
                } else {
                    format!(", written by {}", info.manufacturer)
                }
            ));
            (
                "c3d",
                gaitlab_ingest::c3d::read(path, &id).map_err(|e| e.to_string())?,
            )
        }
        FileRole::Trc => (
            "trc",
            Trial {
                markers: Some(
                    gaitlab_ingest::text::trc::read(path, &id).map_err(|e| e.to_string())?,
                ),
                ..Trial::default()
            },
        ),
        FileRole::Mot => (
            "mot",
            Trial {
                wrenches: gaitlab_ingest::text::mot::read(path, &id).map_err(|e| e.to_string())?,
                ..Trial::default()
            },
        ),
        FileRole::Anc => {
            let cal = gaitlab_ingest::text::anc::default_cal_path(path);
            match &cal {
                Some(c) => notes.push(format!("plates from {}", c.display())),
                None => notes.push(
                    "no forcepla.cal beside the file: its plate channels are listed as analog channels in V".into(),
                ),
            }
            (
                "anc",
                gaitlab_ingest::text::anc::read_trial(path, cal.as_deref(), &id)
                    .map_err(|e| e.to_string())?,
            )
        }
        FileRole::Cal => {
            return Err(format!(
                "{}: a .cal holds only force-plate calibration; inspect the .anc it belongs to (forcepla.cal beside it is used)",
                path.display()
            ));
        }
        FileRole::ForceCsv => {
            notes.push("force CSVs carry no plate geometry: the corners and origin shown are a 0.5 m square at the origin, not the lab's (session.toml gives those)".into());
            ("force-csv", read_force_csv(path)?)
        }
        FileRole::Mcap => {
            let channels =
                gaitlab_ingest::mcap_io::list_channels(path).map_err(|e| e.to_string())?;
            mcap_channels = channels
                .into_iter()
                .map(|c| McapChannel {
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    schema_name: c.schema_name,
                    schema_encoding: c.schema_encoding,
                    message_count: c.message_count,
                })
                .collect();
            match gaitlab_ingest::mcap_io::read(path) {
                Ok(t) => ("mcap", t),
                Err(e) => {
                    notes.push(format!(
                        "not a gaitlab trial MCAP, channels listed only: {e}"
                    ));
                    ("mcap", Trial::default())
                }
            }
        }
    };
    let markers = trial.markers.as_ref().map(|m| MarkersInfo {
        rate_hz: m.time.rate_hz,
        frames: m.frames(),
        first_time_s: m.time.first_time_s,
        duration_s: m.frames().saturating_sub(1) as f64 / m.time.rate_hz,
        labels: m.labels.clone(),
        gap_samples: m
            .positions_m
            .iter()
            .flatten()
            .filter(|p| p.iter().any(|x| x.is_nan()))
            .count(),
    });
    let plates = trial
        .plates
        .iter()
        .map(|p| {
            let (mean, peak) = mean_peak(p.channels.fz_n.iter().map(|f| f.abs()));
            PlateInfo {
                label: p.label.clone(),
                plate_type: match p.plate_type {
                    PlateType::SixComponent => "6-component (C3D type 2)",
                    PlateType::Kistler8 => "Kistler 8-channel (C3D type 3)",
                    PlateType::Calibrated6 => "6-channel with calibration matrix (C3D type 4)",
                },
                rate_hz: p.time.rate_hz,
                samples: p.channels.len(),
                first_time_s: p.time.first_time_s,
                duration_s: p.channels.len().saturating_sub(1) as f64 / p.time.rate_hz,
                corners_m: p.corners_m,
                origin_m: p.origin_m,
                mean_vertical_n: mean,
                peak_vertical_n: peak,
            }
        })
        .collect();
    let force_sets = trial
        .wrenches
        .iter()
        .map(|w| {
            let (mean, peak) = mean_peak(w.grf_n.iter().map(|g| g[1]));
            ForceSetInfo {
                label: w.label.clone(),
                side: w.side.map(|s| s.to_string()),
                rate_hz: w.time.rate_hz,
                samples: w.grf_n.len(),
                first_time_s: w.time.first_time_s,
                duration_s: w.grf_n.len().saturating_sub(1) as f64 / w.time.rate_hz,
                mean_vertical_n: mean,
                peak_vertical_n: peak,
            }
        })
        .collect();
    Ok(Inspection {
        file: path.display().to_string(),
        format,
        markers,
        plates,
        force_sets,
        analogs: trial
            .analogs
            .iter()
            .map(|a| AnalogInfo {
                label: a.label.clone(),
                unit: a.unit.clone(),
                rate_hz: a.time.rate_hz,
                samples: a.values.len(),
            })
            .collect(),
        events: trial
            .events
            .iter()
            .map(|e| EventInfo {
                label: e.label.clone(),
                side: e.side.map(|s| s.to_string()),
                time_s: e.time_s,
            })
            .collect(),
        mcap_channels,
        notes,
    })
}

fn print_text(i: &Inspection) {
    println!("{}  ({})", i.file, i.format);
    for n in &i.notes {
        println!("  note: {n}");
    }
    if let Some(m) = &i.markers {
        println!(
            "  markers: {} at {} Hz, {} frames from {} s ({:.3} s), {} gap samples",
            m.labels.len(),
            m.rate_hz,
            m.frames,
            m.first_time_s,
            m.duration_s,
            m.gap_samples
        );
        println!("    {}", m.labels.join(", "));
    }
    for p in &i.plates {
        println!(
            "  plate {}: {}, {} Hz, {} samples ({:.3} s); vertical force mean {:.1} N, peak {:.1} N",
            p.label,
            p.plate_type,
            p.rate_hz,
            p.samples,
            p.duration_s,
            p.mean_vertical_n,
            p.peak_vertical_n
        );
        println!(
            "    corners (m) {:?}, origin (m) {:?}",
            p.corners_m, p.origin_m
        );
    }
    for w in &i.force_sets {
        println!(
            "  force set {} ({}): {} Hz, {} samples ({:.3} s); vertical force mean {:.1} N, peak {:.1} N",
            w.label,
            w.side.as_deref().unwrap_or("no side"),
            w.rate_hz,
            w.samples,
            w.duration_s,
            w.mean_vertical_n,
            w.peak_vertical_n
        );
    }
    for a in &i.analogs {
        println!(
            "  analog {} ({}): {} Hz, {} samples",
            a.label,
            if a.unit.is_empty() {
                "no unit"
            } else {
                &a.unit
            },
            a.rate_hz,
            a.samples
        );
    }
    for e in &i.events {
        println!(
            "  event {} {} at {:.4} s",
            e.label,
            e.side.as_deref().unwrap_or(""),
            e.time_s
        );
    }
    for c in &i.mcap_channels {
        println!(
            "  channel {} ({}, schema {}): {} messages",
            c.topic,
            c.message_encoding,
            c.schema_name.as_deref().unwrap_or("none"),
            c.message_count
        );
    }
}

pub fn run(a: &InspectArgs) -> Result<Outcome, Failure> {
    let i = inspect(&a.file).map_err(Failure::Input)?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&i).map_err(|e| Failure::Input(e.to_string()))?
        );
    } else {
        print_text(&i);
    }
    Ok(Outcome::AllOk)
}
