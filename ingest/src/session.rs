//! Session folders: one subject's `session.toml` and trial files (docs/session-format.md).
//!
//! [`SessionConfig`] is the validated, typed form of `session.toml`; writers (the sample-data
//! generator) serialise it, and [`load_session`] reads and validates a folder, reporting every
//! problem at once — each with its file and field — rather than only the first.

use crate::frame::AxisMap;
use crate::trial::Side;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The session.toml format version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SessionConfig {
    pub format_version: u32,
    pub subject: Subject,
    pub lab: Lab,
    pub trials: Vec<TrialConfig>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Subject {
    pub id: String,
    pub body_mass_kg: f64,
    pub height_m: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub age_years: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sex: Option<Sex>,
    /// The side the subject pushes off with; it is the model's unassisted side.
    pub pushoff_side: Side,
    /// Measured segment lengths (optional), m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub segment_lengths_m: Option<SegmentLengths>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sex {
    Female,
    Male,
    Other,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SegmentLengths {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thigh: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shank: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub foot: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub leg: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lab {
    /// Which signed file axis each gaitlab axis is (x forward, y up, z right).
    pub axes: AxisMap,
    /// Which plate (1-based, in file order) lies under which belt.
    pub plates: Vec<PlateConfig>,
    /// Marker labels per side.
    pub markers: BTreeMap<Side, MarkerMapping>,
    /// Column mapping for force-plate CSV files (absent: the default Bertec-style layout).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force_csv: Option<ForceCsvColumns>,
    /// Joint-angle channels the files carry (e.g. Plug-in Gait's `LKneeAngles`), used instead
    /// of the marker-derived angles where given.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub angles: Option<BTreeMap<Side, AngleMapping>>,
}

/// Which angle channels give a side's sagittal joint angles (their first component, degrees,
/// flexion / dorsiflexion positive, as Plug-in Gait writes them).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct AngleMapping {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hip: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub knee: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ankle: Option<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlateConfig {
    /// 1-based plate number in the trial files.
    pub number: u32,
    /// The belt (side) the plate lies under.
    pub side: Side,
    /// Working-surface corners in the file's frame, m, C3D order — needed when the files do
    /// not carry geometry (CSV, MOT, MCAP may carry it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub corners_m: Option<[[f64; 3]; 4]>,
    /// Sensor origin relative to the surface centre, plate axes, m (see `ForcePlate::origin_m`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub origin_m: Option<[f64; 3]>,
}

/// The marker labels that give each landmark on one side.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct MarkerMapping {
    pub pelvis: String,
    pub hip: String,
    pub knee: String,
    pub ankle: String,
    pub heel: String,
    pub toe: String,
}

impl MarkerMapping {
    pub const LANDMARKS: [&'static str; 6] = ["pelvis", "hip", "knee", "ankle", "heel", "toe"];

    pub fn labels(&self) -> [(&'static str, &str); 6] {
        [
            ("pelvis", &self.pelvis),
            ("hip", &self.hip),
            ("knee", &self.knee),
            ("ankle", &self.ankle),
            ("heel", &self.heel),
            ("toe", &self.toe),
        ]
    }
}

/// Force CSV layout: the time column and, per plate, its six component columns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ForceCsvColumns {
    pub time: String,
    /// Per plate number, the columns Fx Fy Fz Mx My Mz in that order.
    pub plates: BTreeMap<String, [String; 6]>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrialMode {
    /// Belts at a fixed speed.
    Normal,
    /// Belts follow one side's push-off (thesis §3.1).
    PushoffAdaptive,
}

impl TrialMode {
    pub fn as_str(self) -> &'static str {
        match self {
            TrialMode::Normal => "normal",
            TrialMode::PushoffAdaptive => "pushoff-adaptive",
        }
    }
}

/// Belt speed: a constant, or the analog channel that records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum BeltSpeed {
    Constant { belt_speed_m_s: f64 },
    Channel { belt_speed_channel: String },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialConfig {
    pub name: String,
    pub mode: TrialMode,
    #[serde(flatten)]
    pub belt_speed: BeltSpeed,
    /// Paths relative to the session folder: one `.c3d`; or a `.trc` plus a force file
    /// (`.csv`, `.csv.gz`, `.mot`); or one `.mcap`.
    pub files: Vec<PathBuf>,
}

// ---------------------------------------------------------------------------------------------
// Loading and validation.
//
// serde stops at the first error, and a lab fixing a session.toml wants the whole list, so the
// loader walks the parsed TOML table itself and collects every problem before giving up.

use std::fmt;
use std::path::Path;
use toml::Value;

/// The name of the file that makes a folder a session.
pub const SESSION_FILE: &str = "session.toml";

/// One thing wrong with a session: the file, the field (a TOML path such as
/// `trials[2].mode`, or empty for the file as a whole) and what was expected.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Problem {
    pub file: PathBuf,
    pub field: String,
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}: {}", self.file.display(), self.message)
        } else {
            write!(
                f,
                "{}: field `{}`: {}",
                self.file.display(),
                self.field,
                self.message
            )
        }
    }
}

/// Every problem found in one session folder.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SessionError {
    pub dir: PathBuf,
    pub problems: Vec<Problem>,
}

impl fmt::Display for SessionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.problems.len();
        write!(
            f,
            "session {} has {n} problem{}:",
            self.dir.display(),
            if n == 1 { "" } else { "s" }
        )?;
        for p in &self.problems {
            write!(f, "\n  - {p}")?;
        }
        Ok(())
    }
}

impl std::error::Error for SessionError {}

/// A validated session: its folder and its configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct Session {
    pub dir: PathBuf,
    pub config: SessionConfig,
}

impl Session {
    /// The session's id (the subject id).
    pub fn id(&self) -> &str {
        &self.config.subject.id
    }

    /// A trial file's full path.
    pub fn path_of(&self, file: &Path) -> PathBuf {
        self.dir.join(file)
    }
}

/// What a trial's files provide, by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileRole {
    /// `.c3d`: markers and plates.
    C3d,
    /// `.trc`: markers.
    Trc,
    /// `.csv` or `.csv.gz`: raw force-plate channels.
    ForceCsv,
    /// `.mot` or `.sto`: resolved ground reactions.
    Mot,
    /// `.mcap`: markers and plates.
    Mcap,
    /// `.anc`: Motion Analysis analog counts (plates through a `.cal`, docs/formats.md).
    Anc,
    /// `.cal`: Motion Analysis force-plate calibration for an `.anc`.
    Cal,
}

impl FileRole {
    pub fn of(path: &Path) -> Option<FileRole> {
        let name = path.file_name()?.to_str()?.to_ascii_lowercase();
        if name.ends_with(".c3d") {
            Some(FileRole::C3d)
        } else if name.ends_with(".trc") {
            Some(FileRole::Trc)
        } else if name.ends_with(".csv") || name.ends_with(".csv.gz") {
            Some(FileRole::ForceCsv)
        } else if name.ends_with(".mot") || name.ends_with(".sto") {
            Some(FileRole::Mot)
        } else if name.ends_with(".mcap") {
            Some(FileRole::Mcap)
        } else if name.ends_with(".anc") {
            Some(FileRole::Anc)
        } else if name.ends_with(".cal") {
            Some(FileRole::Cal)
        } else {
            None
        }
    }
}

/// The accepted combinations of a trial's files, in words for error messages.
const FILE_COMBINATIONS: &str = "one .c3d; or one .trc plus one force file (.csv, .csv.gz, .mot or .sto); \
     or one .trc plus one .anc (with its .cal, or forcepla.cal beside the .anc); or one .mcap";

struct Ctx<'a> {
    file: &'a Path,
    problems: Vec<Problem>,
}

impl Ctx<'_> {
    fn report(&mut self, field: impl Into<String>, message: impl Into<String>) {
        self.problems.push(Problem {
            file: self.file.to_path_buf(),
            field: field.into(),
            message: message.into(),
        });
    }

    /// Reports keys of `table` that are not in `known` (a misspelt key is otherwise silently
    /// ignored and its default used).
    fn unknown_keys(&mut self, table: &toml::Table, path: &str, known: &[&str]) {
        for key in table.keys() {
            if !known.contains(&key.as_str()) {
                self.report(
                    join(path, key),
                    format!("unknown field; expected one of: {}", known.join(", ")),
                );
            }
        }
    }

    fn table<'t>(
        &mut self,
        parent: &'t toml::Table,
        path: &str,
        key: &str,
    ) -> Option<&'t toml::Table> {
        match parent.get(key) {
            None => {
                self.report(join(path, key), "missing; expected a table");
                None
            }
            Some(Value::Table(t)) => Some(t),
            Some(v) => {
                self.report(
                    join(path, key),
                    format!("expected a table, found {}", v.type_str()),
                );
                None
            }
        }
    }

    fn string(&mut self, t: &toml::Table, path: &str, key: &str, required: bool) -> Option<String> {
        match t.get(key) {
            None if required => {
                self.report(join(path, key), "missing; expected a string");
                None
            }
            None => None,
            Some(Value::String(s)) if s.trim().is_empty() => {
                self.report(join(path, key), "is empty; expected a non-empty string");
                None
            }
            Some(Value::String(s)) => Some(s.clone()),
            Some(v) => {
                self.report(
                    join(path, key),
                    format!("expected a string, found {}", v.type_str()),
                );
                None
            }
        }
    }

    fn number(&mut self, t: &toml::Table, path: &str, key: &str, required: bool) -> Option<f64> {
        let field = join(path, key);
        let x = match t.get(key) {
            None if required => {
                self.report(field, "missing; expected a number");
                return None;
            }
            None => return None,
            Some(Value::Float(x)) => *x,
            Some(Value::Integer(i)) => *i as f64,
            Some(v) => {
                self.report(field, format!("expected a number, found {}", v.type_str()));
                return None;
            }
        };
        if !x.is_finite() {
            self.report(field, format!("expected a finite number, found {x}"));
            return None;
        }
        Some(x)
    }

    fn positive(
        &mut self,
        t: &toml::Table,
        path: &str,
        key: &str,
        required: bool,
        unit: &str,
    ) -> Option<f64> {
        let x = self.number(t, path, key, required)?;
        if x <= 0.0 {
            self.report(
                join(path, key),
                format!("must be greater than zero ({unit}), found {x}"),
            );
            return None;
        }
        Some(x)
    }

    fn side(&mut self, t: &toml::Table, path: &str, key: &str) -> Option<Side> {
        let s = self.string(t, path, key, true)?;
        match s.parse::<Side>() {
            Ok(side) => Some(side),
            Err(e) => {
                self.report(join(path, key), format!("unknown side: {e}"));
                None
            }
        }
    }

    fn vec3(&mut self, v: &Value, field: &str) -> Option<[f64; 3]> {
        let arr = match v {
            Value::Array(a) if a.len() == 3 => a,
            _ => {
                self.report(field, "expected an array of 3 numbers [x, y, z] in metres");
                return None;
            }
        };
        let mut out = [0.0; 3];
        for (k, x) in arr.iter().enumerate() {
            out[k] = match x {
                Value::Float(f) if f.is_finite() => *f,
                Value::Integer(i) => *i as f64,
                _ => {
                    self.report(format!("{field}[{k}]"), "expected a finite number (m)");
                    return None;
                }
            };
        }
        Some(out)
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// Reads and validates the session in `dir`, reporting every problem found.
pub fn load_session(dir: &Path) -> Result<Session, SessionError> {
    let file = dir.join(SESSION_FILE);
    let fail = |field: &str, message: String| SessionError {
        dir: dir.to_path_buf(),
        problems: vec![Problem {
            file: file.clone(),
            field: field.to_string(),
            message,
        }],
    };
    let text = match std::fs::read_to_string(&file) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(fail(
                "",
                format!(
                    "missing: a session folder needs a {SESSION_FILE} (see docs/session-format.md)"
                ),
            ));
        }
        Err(e) => return Err(fail("", format!("cannot be read: {e}"))),
    };
    let root: toml::Table = match text.parse() {
        Ok(t) => t,
        Err(e) => {
            return Err(fail(
                "",
                format!("is not valid TOML: {}", e.to_string().trim_end()),
            ));
        }
    };
    let mut cx = Ctx {
        file: &file,
        problems: Vec::new(),
    };
    let config = validate(&mut cx, dir, &root);
    match config {
        Some(config) if cx.problems.is_empty() => Ok(Session {
            dir: dir.to_path_buf(),
            config,
        }),
        _ => Err(SessionError {
            dir: dir.to_path_buf(),
            problems: cx.problems,
        }),
    }
}

fn validate(cx: &mut Ctx, dir: &Path, root: &toml::Table) -> Option<SessionConfig> {
    cx.unknown_keys(root, "", &["format_version", "subject", "lab", "trials"]);
    let version = match root.get("format_version") {
        None => {
            cx.report(
                "format_version",
                format!("missing; expected {FORMAT_VERSION}"),
            );
            None
        }
        Some(Value::Integer(v)) if *v == FORMAT_VERSION as i64 => Some(FORMAT_VERSION),
        Some(v) => {
            cx.report(
                "format_version",
                format!("this gaitlab reads format {FORMAT_VERSION}, found {v}"),
            );
            None
        }
    };
    let subject = cx
        .table(root, "", "subject")
        .and_then(|t| validate_subject(cx, t));
    let lab = cx.table(root, "", "lab").and_then(|t| validate_lab(cx, t));
    let trials = validate_trials(cx, dir, root, lab.as_ref());
    Some(SessionConfig {
        format_version: version?,
        subject: subject?,
        lab: lab?,
        trials: trials?,
    })
}

fn validate_subject(cx: &mut Ctx, t: &toml::Table) -> Option<Subject> {
    let p = "subject";
    cx.unknown_keys(
        t,
        p,
        &[
            "id",
            "body_mass_kg",
            "height_m",
            "age_years",
            "sex",
            "pushoff_side",
            "segment_lengths_m",
        ],
    );
    let id = cx.string(t, p, "id", true);
    if let Some(id) = &id
        && (id.contains(['/', '\\']) || id.starts_with('.'))
    {
        cx.report(
            "subject.id",
            format!("\"{id}\" cannot name an output folder; use letters, digits, - and _"),
        );
    }
    let mass = cx.positive(t, p, "body_mass_kg", true, "kg");
    let height = cx.positive(t, p, "height_m", true, "m");
    if let Some(h) = height
        && h > 3.0
    {
        cx.report(
            "subject.height_m",
            format!("{h} m is not a human height; is it in cm? expected metres"),
        );
    }
    let age = cx.positive(t, p, "age_years", false, "years");
    let sex = match cx.string(t, p, "sex", false).as_deref() {
        None => None,
        Some("female") => Some(Sex::Female),
        Some("male") => Some(Sex::Male),
        Some("other") => Some(Sex::Other),
        Some(s) => {
            cx.report(
                "subject.sex",
                format!("expected \"female\", \"male\" or \"other\", found \"{s}\""),
            );
            None
        }
    };
    let side = cx.side(t, p, "pushoff_side");
    let segments = match t.get("segment_lengths_m") {
        None => None,
        Some(Value::Table(s)) => {
            let sp = "subject.segment_lengths_m";
            cx.unknown_keys(s, sp, &["thigh", "shank", "foot", "leg"]);
            Some(SegmentLengths {
                thigh: cx.positive(s, sp, "thigh", false, "m"),
                shank: cx.positive(s, sp, "shank", false, "m"),
                foot: cx.positive(s, sp, "foot", false, "m"),
                leg: cx.positive(s, sp, "leg", false, "m"),
            })
        }
        Some(v) => {
            cx.report(
                "subject.segment_lengths_m",
                format!("expected a table, found {}", v.type_str()),
            );
            None
        }
    };
    Some(Subject {
        id: id?,
        body_mass_kg: mass?,
        height_m: height?,
        age_years: age,
        sex,
        pushoff_side: side?,
        segment_lengths_m: segments,
    })
}

fn validate_lab(cx: &mut Ctx, t: &toml::Table) -> Option<Lab> {
    cx.unknown_keys(
        t,
        "lab",
        &["axes", "plates", "markers", "force_csv", "angles"],
    );
    let axes = cx.table(t, "lab", "axes").and_then(|a| {
        cx.unknown_keys(a, "lab.axes", &["x", "y", "z"]);
        let mut get = |k: &str| {
            let s = cx.string(a, "lab.axes", k, true)?;
            match s.parse::<crate::frame::SignedAxis>() {
                Ok(ax) => Some(ax),
                Err(e) => {
                    cx.report(format!("lab.axes.{k}"), e);
                    None
                }
            }
        };
        let (x, y, z) = (get("x"), get("y"), get("z"));
        let map = AxisMap {
            x: x?,
            y: y?,
            z: z?,
        };
        match map.validate() {
            Ok(()) => Some(map),
            Err(e) => {
                cx.report("lab.axes", e);
                None
            }
        }
    });
    let plates = validate_plates(cx, t);
    let markers = cx.table(t, "lab", "markers").and_then(|m| {
        cx.unknown_keys(m, "lab.markers", &["left", "right"]);
        let mut out = BTreeMap::new();
        let mut ok = true;
        for side in Side::BOTH {
            let path = format!("lab.markers.{side}");
            let Some(st) = cx.table(m, "lab.markers", side.as_str()) else {
                ok = false;
                continue;
            };
            cx.unknown_keys(st, &path, &MarkerMapping::LANDMARKS);
            let mut labels = Vec::new();
            for lm in MarkerMapping::LANDMARKS {
                labels.push(cx.string(st, &path, lm, true));
            }
            if labels.iter().any(Option::is_none) {
                ok = false;
                continue;
            }
            let l: Vec<String> = labels.into_iter().flatten().collect();
            out.insert(
                side,
                MarkerMapping {
                    pelvis: l[0].clone(),
                    hip: l[1].clone(),
                    knee: l[2].clone(),
                    ankle: l[3].clone(),
                    heel: l[4].clone(),
                    toe: l[5].clone(),
                },
            );
        }
        ok.then_some(out)
    });
    let force_csv = match t.get("force_csv") {
        None => None,
        Some(Value::Table(fc)) => validate_force_csv(cx, fc),
        Some(v) => {
            cx.report(
                "lab.force_csv",
                format!("expected a table, found {}", v.type_str()),
            );
            None
        }
    };
    let angles = match t.get("angles") {
        None => None,
        Some(Value::Table(at)) => {
            cx.unknown_keys(at, "lab.angles", &["left", "right"]);
            let mut out = BTreeMap::new();
            for side in Side::BOTH {
                let path = format!("lab.angles.{side}");
                match at.get(side.as_str()) {
                    None => {}
                    Some(Value::Table(st)) => {
                        cx.unknown_keys(st, &path, &["hip", "knee", "ankle"]);
                        out.insert(
                            side,
                            AngleMapping {
                                hip: cx.string(st, &path, "hip", false),
                                knee: cx.string(st, &path, "knee", false),
                                ankle: cx.string(st, &path, "ankle", false),
                            },
                        );
                    }
                    Some(v) => {
                        cx.report(&path, format!("expected a table, found {}", v.type_str()))
                    }
                }
            }
            Some(out)
        }
        Some(v) => {
            cx.report(
                "lab.angles",
                format!("expected a table, found {}", v.type_str()),
            );
            None
        }
    };
    Some(Lab {
        angles,
        axes: axes?,
        plates: plates?,
        markers: markers?,
        force_csv,
    })
}

fn validate_plates(cx: &mut Ctx, t: &toml::Table) -> Option<Vec<PlateConfig>> {
    let arr = match t.get("plates") {
        None => {
            cx.report(
                "lab.plates",
                "missing; expected [[lab.plates]] entries saying which plate is under which belt",
            );
            return None;
        }
        Some(Value::Array(a)) if !a.is_empty() => a,
        Some(_) => {
            cx.report(
                "lab.plates",
                "expected a non-empty array of tables ([[lab.plates]])",
            );
            return None;
        }
    };
    let mut out = Vec::new();
    let mut ok = true;
    for (i, v) in arr.iter().enumerate() {
        let path = format!("lab.plates[{i}]");
        let Value::Table(pt) = v else {
            cx.report(&path, "expected a table with number and side");
            ok = false;
            continue;
        };
        cx.unknown_keys(pt, &path, &["number", "side", "corners_m", "origin_m"]);
        let number = match pt.get("number") {
            Some(Value::Integer(n)) if *n >= 1 && *n <= u32::MAX as i64 => Some(*n as u32),
            Some(v) => {
                cx.report(
                    join(&path, "number"),
                    format!("expected a plate number ≥ 1, found {v}"),
                );
                None
            }
            None => {
                cx.report(
                    join(&path, "number"),
                    "missing; expected the plate's 1-based number in the trial files",
                );
                None
            }
        };
        if let Some(n) = number
            && out.iter().any(|p: &PlateConfig| p.number == n)
        {
            cx.report(join(&path, "number"), format!("plate {n} is listed twice"));
        }
        let side = cx.side(pt, &path, "side");
        let corners = match pt.get("corners_m") {
            None => None,
            Some(Value::Array(c)) if c.len() == 4 => {
                let cs: Vec<_> = c
                    .iter()
                    .enumerate()
                    .map(|(k, v)| cx.vec3(v, &format!("{path}.corners_m[{k}]")))
                    .collect();
                if cs.iter().all(Option::is_some) {
                    let cs: Vec<[f64; 3]> = cs.into_iter().flatten().collect();
                    Some([cs[0], cs[1], cs[2], cs[3]])
                } else {
                    ok = false;
                    None
                }
            }
            Some(_) => {
                cx.report(
                    join(&path, "corners_m"),
                    "expected 4 corners [[x, y, z], …] in metres, C3D order",
                );
                ok = false;
                None
            }
        };
        let origin = pt.get("origin_m").and_then(|v| {
            let r = cx.vec3(v, &join(&path, "origin_m"));
            ok &= r.is_some();
            r
        });
        match (number, side) {
            (Some(number), Some(side)) => out.push(PlateConfig {
                number,
                side,
                corners_m: corners,
                origin_m: origin,
            }),
            _ => ok = false,
        }
    }
    ok.then_some(out)
}

fn validate_force_csv(cx: &mut Ctx, t: &toml::Table) -> Option<ForceCsvColumns> {
    let p = "lab.force_csv";
    cx.unknown_keys(t, p, &["time", "plates"]);
    let time = cx.string(t, p, "time", true);
    let plates_t = cx.table(t, p, "plates")?;
    let mut plates = BTreeMap::new();
    for (k, v) in plates_t {
        let field = format!("{p}.plates.{k}");
        if k.parse::<u32>().map_or(true, |n| n == 0) {
            cx.report(&field, "expected a plate number ≥ 1 as the key");
            continue;
        }
        match v {
            Value::Array(a) if a.len() == 6 && a.iter().all(|c| matches!(c, Value::String(_))) => {
                let cols: Vec<String> = a
                    .iter()
                    .map(|c| c.as_str().unwrap_or_default().to_string())
                    .collect();
                plates.insert(k.clone(), [0, 1, 2, 3, 4, 5].map(|i| cols[i].clone()));
            }
            _ => cx.report(&field, "expected 6 column names [Fx, Fy, Fz, Mx, My, Mz]"),
        }
    }
    Some(ForceCsvColumns {
        time: time?,
        plates,
    })
}

fn validate_trials(
    cx: &mut Ctx,
    dir: &Path,
    root: &toml::Table,
    lab: Option<&Lab>,
) -> Option<Vec<TrialConfig>> {
    let arr = match root.get("trials") {
        None => {
            cx.report("trials", "missing; expected at least one [[trials]] entry");
            return None;
        }
        Some(Value::Array(a)) if !a.is_empty() => a,
        Some(_) => {
            cx.report(
                "trials",
                "expected a non-empty array of tables ([[trials]])",
            );
            return None;
        }
    };
    let mut out = Vec::new();
    let mut ok = true;
    let mut names: Vec<String> = Vec::new();
    for (i, v) in arr.iter().enumerate() {
        let path = format!("trials[{i}]");
        let Value::Table(tt) = v else {
            cx.report(&path, "expected a table");
            ok = false;
            continue;
        };
        cx.unknown_keys(
            tt,
            &path,
            &[
                "name",
                "mode",
                "belt_speed_m_s",
                "belt_speed_channel",
                "files",
            ],
        );
        let name = cx.string(tt, &path, "name", true);
        if let Some(n) = &name {
            if names.iter().any(|m| m.eq_ignore_ascii_case(n)) {
                cx.report(
                    join(&path, "name"),
                    format!("duplicate trial name \"{n}\"; trial names must be unique"),
                );
            }
            names.push(n.clone());
        }
        let mode = match cx.string(tt, &path, "mode", true).as_deref() {
            None => None,
            Some("normal") => Some(TrialMode::Normal),
            Some("pushoff-adaptive") => Some(TrialMode::PushoffAdaptive),
            Some(m) => {
                cx.report(
                    join(&path, "mode"),
                    format!(
                        "unknown trial mode \"{m}\"; expected \"normal\" or \"pushoff-adaptive\""
                    ),
                );
                None
            }
        };
        let speed = cx.positive(tt, &path, "belt_speed_m_s", false, "m/s");
        let channel = cx.string(tt, &path, "belt_speed_channel", false);
        let belt = match (speed, channel, tt.contains_key("belt_speed_m_s")) {
            (Some(_), Some(_), _) => {
                cx.report(
                    &path,
                    "give either belt_speed_m_s or belt_speed_channel, not both",
                );
                None
            }
            (Some(v), None, _) => Some(BeltSpeed::Constant { belt_speed_m_s: v }),
            (None, Some(c), _) => Some(BeltSpeed::Channel {
                belt_speed_channel: c,
            }),
            (None, None, true) => None, // already reported as invalid
            (None, None, false) => {
                if !tt.contains_key("belt_speed_channel") {
                    cx.report(&path, "missing belt speed; expected belt_speed_m_s (m/s) or belt_speed_channel (an analog channel name)");
                }
                None
            }
        };
        let files = validate_files(cx, dir, tt, &path, lab);
        match (name, mode, belt, files) {
            (Some(name), Some(mode), Some(belt_speed), Some(files)) => out.push(TrialConfig {
                name,
                mode,
                belt_speed,
                files,
            }),
            _ => ok = false,
        }
    }
    ok.then_some(out)
}

fn validate_files(
    cx: &mut Ctx,
    dir: &Path,
    tt: &toml::Table,
    path: &str,
    lab: Option<&Lab>,
) -> Option<Vec<PathBuf>> {
    let field = join(path, "files");
    let arr = match tt.get("files") {
        None => {
            cx.report(&field, format!("missing; expected {FILE_COMBINATIONS}"));
            return None;
        }
        Some(Value::Array(a)) => a,
        Some(v) => {
            cx.report(
                &field,
                format!("expected an array of file paths, found {}", v.type_str()),
            );
            return None;
        }
    };
    let mut files = Vec::new();
    let mut roles = Vec::new();
    let mut ok = true;
    for (k, v) in arr.iter().enumerate() {
        let f = format!("{field}[{k}]");
        let Value::String(s) = v else {
            cx.report(
                &f,
                "expected a file path (a string, relative to the session folder)",
            );
            ok = false;
            continue;
        };
        let rel = PathBuf::from(s);
        if rel.is_absolute()
            || rel
                .components()
                .any(|c| matches!(c, std::path::Component::ParentDir))
        {
            cx.report(
                &f,
                format!("\"{s}\" must be a path inside the session folder"),
            );
            ok = false;
            continue;
        }
        let full = dir.join(&rel);
        if !full.is_file() {
            cx.report(&f, format!("file \"{}\" does not exist", full.display()));
            ok = false;
        }
        match FileRole::of(&rel) {
            Some(role) => roles.push(role),
            None => {
                cx.report(&f, format!("\"{s}\" has an unknown format; expected .c3d, .trc, .csv, .csv.gz, .mot, .sto, .mcap, .anc or .cal"));
                ok = false;
            }
        }
        files.push(rel);
    }
    if !ok {
        return None;
    }
    roles.sort_by_key(|r| *r as u8);
    let valid = matches!(
        roles.as_slice(),
        [FileRole::C3d]
            | [FileRole::Mcap]
            | [FileRole::Trc, FileRole::ForceCsv]
            | [FileRole::Trc, FileRole::Mot]
            | [FileRole::Trc, FileRole::Anc]
            | [FileRole::Trc, FileRole::Anc, FileRole::Cal]
    );
    if !valid {
        cx.report(
            &field,
            format!("unsupported combination of files; expected {FILE_COMBINATIONS}"),
        );
        return None;
    }
    if roles.as_slice() == [FileRole::Trc, FileRole::Anc]
        && let Some(anc) = files
            .iter()
            .find(|f| FileRole::of(f) == Some(FileRole::Anc))
        && crate::text::anc::default_cal_path(&dir.join(anc)).is_none()
    {
        cx.report(
            &field,
            format!(
                "{} needs its force-plate calibration: list the .cal among the files, or put forcepla.cal beside it",
                anc.display()
            ),
        );
        return None;
    }
    if roles.contains(&FileRole::ForceCsv)
        && let Some(lab) = lab
    {
        // A CSV carries neither corners nor the sensor origin; the origin decides where the
        // moments are taken about, so it is required rather than assumed.
        for (i, p) in lab.plates.iter().enumerate() {
            for (key, missing) in [
                ("corners_m", p.corners_m.is_none()),
                ("origin_m", p.origin_m.is_none()),
            ] {
                if missing {
                    cx.report(
                        format!("lab.plates[{i}].{key}"),
                        format!(
                            "missing; {field} has a force CSV, which carries no plate geometry"
                        ),
                    );
                }
            }
        }
    }
    Some(files)
}

/// Finds session folders under each path: a folder with a session.toml, or a parent of
/// several (searched recursively, sorted, output folders not descended into twice).
pub fn discover_sessions(paths: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut found = Vec::new();
    for p in paths {
        if !p.exists() {
            return Err(format!("{} does not exist", p.display()));
        }
        if !p.is_dir() {
            return Err(format!(
                "{} is not a folder; expected a session folder or a parent of several",
                p.display()
            ));
        }
        let before = found.len();
        walk(p, &mut found, 0);
        if found.len() == before {
            return Err(format!(
                "no session folder (a folder with {SESSION_FILE}) found under {}",
                p.display()
            ));
        }
    }
    found.sort();
    found.dedup();
    Ok(found)
}

fn walk(dir: &Path, found: &mut Vec<PathBuf>, depth: usize) {
    if dir.join(SESSION_FILE).is_file() {
        found.push(dir.to_path_buf());
        return;
    }
    // Session trees are shallow; the bound keeps a symlink loop from running forever.
    if depth >= 6 {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut subdirs: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    subdirs.sort();
    for d in subdirs {
        walk(&d, found, depth + 1);
    }
}
