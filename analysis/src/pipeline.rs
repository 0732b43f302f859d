//! One trial and one session, end to end: plates and markers in, metrics out.
//!
//! The order is fixed and reported in every output (docs/conventions.md):
//! 1. per plate, remove the offset measured over the plate's unloaded samples (on by default:
//!    on a treadmill each plate is unloaded through its side's swing, ≥ 30 % of the trial);
//! 2. filter the plate channels (30 Hz) and marker coordinates (6 Hz), zero-lag Butterworth;
//! 3. resolve each plate's wrench in the lab frame (CoP and free moment only above 20 N);
//! 4. contacts, cross-overs, strides per side ([`crate::events`], [`crate::strides`]);
//! 5. per stride: timing, step length, joint-angle peaks, GRF peaks, push-off, θ;
//! 6. per side: the mean over used strides; per trial: speed.
//!
//! Values that cannot be computed are `None` with a warning saying why, never NaN.

use crate::events::{Contact, EventSettings, detect_contacts, flag_crossovers, kinematic_contacts};
use crate::filter::{FilterSettings, KINEMATIC_CUTOFF_HZ, KINETIC_CUTOFF_HZ, zero_lag_lowpass};
use crate::kinematics::{JointAngles, Landmarks, joint_angles};
use crate::progression::{
    COORDINATION_POINTS, CoordinationCurve, CurveSimilarity, TOE_OFF_COP_MIN_LOAD_BW, Trajectory,
    cop_at_toe_off, normalised_phase, resample_on_phase, similarity, theta, theta_at,
};
use crate::pushoff::{effective_pushoff_impulse, propulsion};
use crate::strides::{
    MeanCycle, Stride, StrideSet, mean_cycle, normalise, sample_at, sample_with, segment,
};
use gaitlab_ingest::forceplate::lab_wrench;
use gaitlab_ingest::session::{BeltSpeed, Lab, Subject, TrialConfig, TrialMode};
use gaitlab_ingest::trial::{PlateChannels, Side, TimeBase, Trial};
use serde::Serialize;
use std::collections::BTreeMap;

/// Standard gravity for body-weight normalisation, m/s² (docs/conventions.md).
pub const G_M_S2: f64 = 9.81;

/// Every setting the analysis uses, reported in its outputs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct AnalysisSettings {
    pub events: EventSettings,
    pub filter: FilterSettings,
    pub kinematic_cutoff_hz: f64,
    pub kinetic_cutoff_hz: f64,
    /// Remove each plate's offset measured over its unloaded samples.
    pub zero_plates: bool,
}

impl Default for AnalysisSettings {
    fn default() -> Self {
        AnalysisSettings {
            events: EventSettings::default(),
            filter: FilterSettings::default(),
            kinematic_cutoff_hz: KINEMATIC_CUTOFF_HZ,
            kinetic_cutoff_hz: KINETIC_CUTOFF_HZ,
            zero_plates: true,
        }
    }
}

/// Per-side value, serialised as `{"left": x, "right": y}`; an absent side is omitted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PerSide<T> {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub left: Option<T>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub right: Option<T>,
}

impl<T: Copy> PerSide<T> {
    pub fn get(&self, side: Side) -> Option<T> {
        match side {
            Side::Left => self.left,
            Side::Right => self.right,
        }
    }
    pub fn set(&mut self, side: Side, v: Option<T>) {
        match side {
            Side::Left => self.left = v,
            Side::Right => self.right = v,
        }
    }
}

/// One stride's values (a row of the per-stride table).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StrideMetrics {
    pub side: Side,
    pub heel_strike_s: f64,
    pub stride_time_s: f64,
    pub stance_pct: f64,
    pub double_support_pct: f64,
    pub step_length_m: Option<f64>,
    pub peak_hip_flexion_deg: Option<f64>,
    pub peak_knee_flexion_deg: Option<f64>,
    pub vertical_peak1_bw: Option<f64>,
    pub vertical_valley_bw: Option<f64>,
    pub vertical_peak2_bw: Option<f64>,
    pub ap_braking_peak_bw: Option<f64>,
    pub ap_propulsive_peak_bw: Option<f64>,
    pub propulsive_impulse_n_s: Option<f64>,
    pub theta_f_deg: Option<f64>,
    pub i_epo_n_s: Option<f64>,
    /// θ at the start and end of this side's single support (the other foot's toe-off and
    /// heel strike), deg.
    pub theta_ss_start_deg: Option<f64>,
    pub theta_ss_end_deg: Option<f64>,
    /// Walking speed over the stride: mean belt speed + the pelvis's mean forward velocity, m/s.
    pub speed_m_s: Option<f64>,
}

/// The per-trial metrics, named as in summary.json `trials[]` (docs/outputs.md).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialMetrics {
    pub name: String,
    pub mode: &'static str,
    pub speed_m_s: Option<f64>,
    pub belt_speed_m_s: Option<f64>,
    pub cadence_steps_min: PerSide<f64>,
    pub step_length_m: PerSide<f64>,
    pub stride_length_m: PerSide<f64>,
    pub stride_time_s: PerSide<f64>,
    pub stance_pct: PerSide<f64>,
    pub swing_pct: PerSide<f64>,
    pub double_support_pct: PerSide<f64>,
    pub peak_hip_flexion_deg: PerSide<f64>,
    pub peak_knee_flexion_deg: PerSide<f64>,
    pub vertical_peak1_bw: PerSide<f64>,
    pub vertical_peak2_bw: PerSide<f64>,
    pub vertical_valley_bw: PerSide<f64>,
    pub ap_braking_peak_bw: PerSide<f64>,
    pub ap_propulsive_peak_bw: PerSide<f64>,
    pub propulsive_impulse_n_s: PerSide<f64>,
    pub theta_f_deg: PerSide<f64>,
    /// θ at the start (θ_s) and end of single support, deg (thesis §3.4).
    pub theta_ss_start_deg: PerSide<f64>,
    pub theta_ss_end_deg: PerSide<f64>,
    pub i_epo_n_s: PerSide<f64>,
    pub i_epo_bw_s: PerSide<f64>,
    pub strides_used: PerSide<usize>,
    pub strides_rejected: PerSide<usize>,
    /// Symmetry index 200·(L − R)/(L + R) %, per metric.
    pub symmetry_index_pct: BTreeMap<&'static str, f64>,
}

/// Time-normalised mean ± SD curves of one side (0–100 % of the stride).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SideCycles {
    pub vertical_grf_bw: MeanCycle,
    pub ap_grf_bw: MeanCycle,
    pub hip_flexion_deg: MeanCycle,
    pub knee_flexion_deg: MeanCycle,
    pub ankle_dorsiflexion_deg: MeanCycle,
    /// θ over the stance (0–100 % of heel strike to toe-off, not of the stride), deg.
    pub theta_stance_deg: MeanCycle,
}

/// Everything the analysis of one trial gives.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialAnalysis {
    pub metrics: TrialMetrics,
    pub strides: Vec<StrideMetrics>,
    pub cycles: BTreeMap<Side, SideCycles>,
    /// Assisted hip and knee against the unassisted θ (thesis Fig. 14); absent without markers.
    pub coordination: Option<CoordinationCurve>,
    /// Per side, the mean of the 20 largest AP GRF samples of that side's plate, N (the PA
    /// trial's visual target when this is the Baseline, thesis §3.1).
    pub agrf_top20_mean_n: PerSide<f64>,
    pub warnings: Vec<String>,
}

/// Why a trial could not be analysed at all.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum AnalysisError {
    #[error("trial {trial}: {message}")]
    Trial { trial: String, message: String },
}

/// One vertical / AP force source with its lab-frame wrench, filtered.
struct Source {
    side: Side,
    time: TimeBase,
    grf: [Vec<f64>; 3],
    cop: Vec<[f64; 3]>,
}

fn subtract_offsets(ch: &mut PlateChannels, vertical_on_plate: &[f64]) -> Option<[f64; 6]> {
    // The unloaded samples: the lowest 20 % of the vertical load. They must form a tight
    // cluster (an unloaded plate reads its offset ± noise), else the plate never unloads and
    // the offset cannot be measured.
    let n = vertical_on_plate.len();
    let mut idx: Vec<usize> = (0..n)
        .filter(|&i| vertical_on_plate[i].is_finite())
        .collect();
    if idx.len() < 100 {
        return None;
    }
    idx.sort_by(|&a, &b| vertical_on_plate[a].total_cmp(&vertical_on_plate[b]));
    let low = &idx[..idx.len() / 5];
    let spread = vertical_on_plate[low[low.len() - 1]] - vertical_on_plate[low[0]];
    if spread > 40.0 {
        return None;
    }
    let med = |v: &[f64]| {
        let mut x: Vec<f64> = low.iter().map(|&i| v[i]).collect();
        x.sort_by(f64::total_cmp);
        x[x.len() / 2]
    };
    let off = [
        med(&ch.fx_n),
        med(&ch.fy_n),
        med(&ch.fz_n),
        med(&ch.mx_nm),
        med(&ch.my_nm),
        med(&ch.mz_nm),
    ];
    for (v, o) in [
        &mut ch.fx_n,
        &mut ch.fy_n,
        &mut ch.fz_n,
        &mut ch.mx_nm,
        &mut ch.my_nm,
        &mut ch.mz_nm,
    ]
    .into_iter()
    .zip(off)
    {
        v.iter_mut().for_each(|x| *x -= o);
    }
    Some(off)
}

fn filt(
    signal: &[f64],
    rate_hz: f64,
    cutoff_hz: f64,
    s: &AnalysisSettings,
    what: &str,
    warnings: &mut Vec<String>,
) -> Vec<f64> {
    match zero_lag_lowpass(signal, rate_hz, cutoff_hz, s.filter) {
        Ok(f) => {
            if !f.short_runs.is_empty() {
                warnings.push(format!(
                    "{what}: {} run(s) between gaps too short to filter were left out (NaN)",
                    f.short_runs.len()
                ));
            }
            f.values
        }
        Err(e) => {
            warnings.push(format!("{what}: not filtered ({e}); left out"));
            vec![f64::NAN; signal.len()]
        }
    }
}

fn sources(
    trial: &Trial,
    lab: &Lab,
    s: &AnalysisSettings,
    warnings: &mut Vec<String>,
) -> Result<Vec<Source>, String> {
    let mut out = Vec::new();
    let side_of = |number: usize| {
        lab.plates
            .iter()
            .find(|p| p.number as usize == number)
            .map(|p| p.side)
    };
    for (i, plate) in trial.plates.iter().enumerate() {
        let Some(side) = side_of(i + 1) else {
            warnings.push(format!(
                "plate {} ({}) is not in lab.plates; ignored",
                i + 1,
                plate.label
            ));
            continue;
        };
        let mut p = plate.clone();
        if s.zero_plates {
            let raw = lab_wrench(&p, f64::INFINITY)
                .ok_or(format!("plate {} has degenerate corners", i + 1))?;
            let vertical: Vec<f64> = raw.iter().map(|w| w.grf_n[1]).collect();
            match subtract_offsets(&mut p.channels, &vertical) {
                Some(off) => warnings.push(format!(
                    "plate {} offset removed (Fx Fy Fz {:.1} {:.1} {:.1} N, plate axes)",
                    i + 1,
                    off[0],
                    off[1],
                    off[2]
                )),
                None => warnings.push(format!(
                    "plate {}: no unloaded window found; offset not removed",
                    i + 1
                )),
            }
        }
        let rate = p.time.rate_hz;
        let c = &mut p.channels;
        let what = |k: &str| format!("plate {} {k}", i + 1);
        for (v, name) in [
            (&mut c.fx_n, "Fx"),
            (&mut c.fy_n, "Fy"),
            (&mut c.fz_n, "Fz"),
            (&mut c.mx_nm, "Mx"),
            (&mut c.my_nm, "My"),
            (&mut c.mz_nm, "Mz"),
        ] {
            *v = filt(v, rate, s.kinetic_cutoff_hz, s, &what(name), warnings);
        }
        let w = lab_wrench(&p, s.events.threshold_n)
            .ok_or(format!("plate {} has degenerate corners", i + 1))?;
        out.push(Source {
            side,
            time: p.time,
            grf: [0, 1, 2].map(|k| w.iter().map(|x| x.grf_n[k]).collect()),
            cop: w.iter().map(|x| x.cop_m).collect(),
        });
    }
    for (i, ws) in trial.wrenches.iter().enumerate() {
        let number = trial.plates.len() + i + 1;
        let Some(side) = side_of(number) else {
            warnings.push(format!(
                "force set {number} ({}) is not in lab.plates; ignored",
                ws.label
            ));
            continue;
        };
        let rate = ws.time.rate_hz;
        let grf = [0, 1, 2].map(|k| {
            let v: Vec<f64> = ws.grf_n.iter().map(|g| g[k]).collect();
            filt(
                &v,
                rate,
                s.kinetic_cutoff_hz,
                s,
                &format!("force set {number} GRF"),
                warnings,
            )
        });
        let cop = ws
            .cop_m
            .iter()
            .zip(&grf[1])
            .map(|(c, &fy)| {
                if fy >= s.events.threshold_n {
                    *c
                } else {
                    [f64::NAN; 3]
                }
            })
            .collect();
        out.push(Source {
            side,
            time: ws.time,
            grf,
            cop,
        });
    }
    Ok(out)
}

fn mean(v: impl IntoIterator<Item = f64>) -> Option<f64> {
    let v: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn filtered_landmarks(
    l: &Landmarks,
    s: &AnalysisSettings,
    side: Side,
    warnings: &mut Vec<String>,
) -> Landmarks {
    let rate = l.time.rate_hz;
    let f = |v: &Vec<[f64; 3]>, name: &str, warnings: &mut Vec<String>| -> Vec<[f64; 3]> {
        let cols: Vec<Vec<f64>> = (0..3)
            .map(|k| {
                let c: Vec<f64> = v.iter().map(|p| p[k]).collect();
                filt(
                    &c,
                    rate,
                    s.kinematic_cutoff_hz,
                    s,
                    &format!("{side} {name} marker"),
                    warnings,
                )
            })
            .collect();
        (0..v.len())
            .map(|i| [cols[0][i], cols[1][i], cols[2][i]])
            .collect()
    };
    Landmarks {
        time: l.time,
        pelvis: f(&l.pelvis, "pelvis", warnings),
        hip: f(&l.hip, "hip", warnings),
        knee: f(&l.knee, "knee", warnings),
        ankle: f(&l.ankle, "ankle", warnings),
        heel: f(&l.heel, "heel", warnings),
        toe: f(&l.toe, "toe", warnings),
    }
}

fn max_over(signal: &[f64], time: &TimeBase, a: f64, b: f64) -> Option<f64> {
    let i0 = ((a - time.first_time_s) * time.rate_hz).ceil().max(0.0) as usize;
    let i1 = (((b - time.first_time_s) * time.rate_hz).floor().max(0.0) as usize)
        .min(signal.len().saturating_sub(1));
    let m = (i0..=i1)
        .filter_map(|i| signal.get(i).copied())
        .filter(|x| x.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    m.is_finite().then_some(m)
}

/// Vertical double-hump and AP peaks of one stance, in BW.
fn grf_peaks(src: &Source, c: &Contact, bw: f64) -> [Option<f64>; 5] {
    let fy = &src.grf[1][c.start_index..c.end_index];
    let fx = &src.grf[0][c.start_index..c.end_index];
    let n = fy.len();
    if n < 10 {
        return [None; 5];
    }
    let fin = |v: &[f64], f: fn(f64, f64) -> f64, init: f64| {
        let m = v.iter().copied().filter(|x| x.is_finite()).fold(init, f);
        m.is_finite().then_some(m / bw)
    };
    // First peak in the first half, second in the second half; the valley between them.
    let (h1, h2) = (&fy[..n / 2], &fy[n / 2..]);
    let p1 = h1
        .iter()
        .enumerate()
        .filter(|(_, x)| x.is_finite())
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, _)| i);
    let p2 = h2
        .iter()
        .enumerate()
        .filter(|(_, x)| x.is_finite())
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, _)| i + n / 2);
    let valley = match (p1, p2) {
        (Some(a), Some(b)) if b > a + 1 => fin(&fy[a..=b], f64::min, f64::INFINITY),
        _ => None,
    };
    [
        fin(h1, f64::max, f64::NEG_INFINITY),
        valley,
        fin(h2, f64::max, f64::NEG_INFINITY),
        fin(fx, f64::min, f64::INFINITY),
        fin(fx, f64::max, f64::NEG_INFINITY),
    ]
}

/// Replaces marker-derived angles by the angle channels the file carries, where the session
/// maps them (`lab.angles`): their first component (sagittal, degrees, Plug-in Gait's flexion-
/// positive convention), filtered like the markers (6 Hz) and sampled at the marker frames.
#[allow(clippy::too_many_arguments)]
fn file_angles(
    trial: &Trial,
    map: &gaitlab_ingest::session::AngleMapping,
    time: &TimeBase,
    frames: usize,
    side: Side,
    s: &AnalysisSettings,
    out: &mut JointAngles,
    warnings: &mut Vec<String>,
) {
    for (joint, label, target) in [
        ("hip", &map.hip, &mut out.hip_flexion_rad),
        ("knee", &map.knee, &mut out.knee_flexion_rad),
        ("ankle", &map.ankle, &mut out.ankle_dorsiflexion_rad),
    ] {
        let Some(label) = label else { continue };
        let Some(ch) = trial.angle(label) else {
            warnings.push(format!("{side} {joint}: angle channel \"{label}\" (lab.angles) is not in the trial; the marker-derived angle is used"));
            continue;
        };
        let raw: Vec<f64> = ch.values_deg.iter().map(|v| v[0]).collect();
        let filtered = filt(
            &raw,
            ch.time.rate_hz,
            s.kinematic_cutoff_hz,
            s,
            &format!("{side} {joint} angle channel"),
            warnings,
        );
        *target = (0..frames)
            .map(|i| sample_at(&filtered, &ch.time, time.time_s(i)).to_radians())
            .collect();
    }
}

/// The belt speed signal: a constant, or the analog channel that records it.
#[derive(Clone, Copy)]
enum Belt<'a> {
    Constant(f64),
    Channel(&'a gaitlab_ingest::trial::AnalogChannel),
    Unknown,
}

impl Belt<'_> {
    fn of<'t>(trial: &'t Trial, cfg: &TrialConfig) -> Belt<'t> {
        match &cfg.belt_speed {
            BeltSpeed::Constant { belt_speed_m_s } => Belt::Constant(*belt_speed_m_s),
            BeltSpeed::Channel { belt_speed_channel } => trial
                .analog(belt_speed_channel)
                .map_or(Belt::Unknown, Belt::Channel),
        }
    }

    /// Mean belt speed over [a, b], m/s.
    fn mean_over(&self, a: f64, b: f64) -> Option<f64> {
        match self {
            Belt::Constant(v) => Some(*v),
            Belt::Channel(ch) => {
                let i0 = ((a - ch.time.first_time_s) * ch.time.rate_hz)
                    .ceil()
                    .max(0.0) as usize;
                let i1 = (((b - ch.time.first_time_s) * ch.time.rate_hz)
                    .floor()
                    .max(0.0) as usize)
                    .min(ch.values.len().saturating_sub(1));
                mean((i0..=i1).filter_map(|i| ch.values.get(i).copied()))
            }
            Belt::Unknown => None,
        }
    }
}

/// The belt speed over the trial: the constant, or the channel's mean.
fn belt_speed(trial: &Trial, cfg: &TrialConfig, warnings: &mut Vec<String>) -> Option<f64> {
    match Belt::of(trial, cfg) {
        Belt::Constant(v) => Some(v),
        Belt::Channel(ch) => mean(ch.values.iter().copied()),
        Belt::Unknown => {
            if let BeltSpeed::Channel { belt_speed_channel } = &cfg.belt_speed {
                warnings.push(format!(
                    "belt speed channel \"{belt_speed_channel}\" is not in the trial; speed unknown"
                ));
            }
            None
        }
    }
}

/// Mean forward velocity of the pelvis over the recording, from its first and last finite
/// samples (the exact mean of the derivative), averaged over both sides' pelvis markers.
fn pelvis_velocity(landmarks: &BTreeMap<Side, Landmarks>) -> Option<f64> {
    mean(landmarks.values().filter_map(|l| {
        let fin: Vec<(usize, f64)> = l
            .pelvis
            .iter()
            .enumerate()
            .filter(|(_, p)| p[0].is_finite())
            .map(|(i, p)| (i, p[0]))
            .collect();
        let (&(i0, x0), &(i1, x1)) = (fin.first()?, fin.last()?);
        (i1 > i0).then(|| (x1 - x0) / ((i1 - i0) as f64 / l.time.rate_hz))
    }))
}

/// Analyses one trial.
pub fn analyse_trial(
    trial: &Trial,
    cfg: &TrialConfig,
    subject: &Subject,
    lab: &Lab,
    s: &AnalysisSettings,
) -> Result<TrialAnalysis, AnalysisError> {
    let err = |message: String| AnalysisError::Trial {
        trial: cfg.name.clone(),
        message,
    };
    let mut warnings = Vec::new();
    let bw = subject.body_mass_kg * G_M_S2;
    let srcs = sources(trial, lab, s, &mut warnings).map_err(err)?;

    // Markers and angles.
    let mut landmarks = BTreeMap::new();
    let mut angles: BTreeMap<Side, JointAngles> = BTreeMap::new();
    match &trial.markers {
        None => warnings.push(
            "the trial has no markers: no joint angles, step length, θ or speed drift".into(),
        ),
        Some(m) => {
            for side in Side::BOTH {
                match Landmarks::from_markers(m, &lab.markers[&side]) {
                    Ok(l) => {
                        let f = filtered_landmarks(&l, s, side, &mut warnings);
                        let mut a = joint_angles(&f);
                        if let Some(map) = lab.angles.as_ref().and_then(|m| m.get(&side)) {
                            file_angles(
                                trial,
                                map,
                                &f.time,
                                f.frames(),
                                side,
                                s,
                                &mut a,
                                &mut warnings,
                            );
                        }
                        angles.insert(side, a);
                        landmarks.insert(side, f);
                    }
                    Err(e) => warnings.push(format!("{side}: {e}")),
                }
            }
        }
    }
    // Contacts of every source, cross-overs judged over all of them; without plates, events
    // from the markers (Zeni et al. 2008).
    let mut contacts: Vec<Contact> = Vec::new();
    for (i, src) in srcs.iter().enumerate() {
        contacts.extend(detect_contacts(
            &src.grf[1],
            &src.time,
            i,
            src.side,
            &s.events,
        ));
    }
    if srcs.is_empty() {
        if landmarks.is_empty() {
            return Err(err("no force plate is mapped to a side in lab.plates and there are no markers to find events from".into()));
        }
        warnings.push("no force plates: gait events from the markers (Zeni et al. 2008); no GRF, push-off or θ".into());
        for (side, l) in &landmarks {
            contacts.extend(kinematic_contacts(
                &l.heel, &l.toe, &l.pelvis, &l.time, *side, &s.events,
            ));
        }
    }
    let crossovers = flag_crossovers(&mut contacts, &s.events);
    if crossovers > 0 {
        warnings.push(format!("{crossovers} cross-over contact(s) (both feet on one belt) found; their strides are excluded"));
    }
    let stride_sets: BTreeMap<Side, StrideSet> = Side::BOTH
        .iter()
        .map(|&side| (side, segment(&contacts, side, &s.events)))
        .collect();

    if let (Some(m), Some(src)) = (&trial.markers, srcs.first()) {
        let marker_end = m.time.time_s(m.frames().saturating_sub(1));
        let force_end = src.time.time_s(src.grf[1].len().saturating_sub(1));
        if marker_end + 0.5 < force_end || m.time.first_time_s > src.time.first_time_s + 0.5 {
            warnings.push(format!(
                "markers cover {:.2}–{:.2} s of the {:.2}–{:.2} s force recording: marker-based values (angles, step length, θ, I_EPO) come from the strides inside it",
                m.time.first_time_s, marker_end, src.time.first_time_s, force_end
            ));
        }
    }
    let belt = belt_speed(trial, cfg, &mut warnings);
    let drift = pelvis_velocity(&landmarks);
    let speed = belt.map(|b| b + drift.unwrap_or(0.0));
    if belt.is_some() && drift.is_none() {
        warnings.push("no pelvis trajectory: speed is the belt speed alone".into());
    }

    let mut rows = Vec::new();
    let mut cycles = BTreeMap::new();
    for side in Side::BOTH {
        let set = &stride_sets[&side];
        let mut grf_v = Vec::new();
        let mut grf_ap = Vec::new();
        let mut hip_c = Vec::new();
        let mut knee_c = Vec::new();
        let mut ankle_c = Vec::new();
        let mut theta_c = Vec::new();
        for st in &set.used {
            let c = &contacts[st.contact];
            let src = srcs.get(c.plate);
            rows.push(stride_metrics(
                st,
                c,
                src,
                side,
                &landmarks,
                &angles,
                bw,
                Belt::of(trial, cfg),
            ));
            if let Some(src) = src {
                grf_v.push(
                    normalise(
                        &src.grf[1],
                        &src.time,
                        st.heel_strike_s,
                        st.next_heel_strike_s,
                    )
                    .map(|x| x / bw),
                );
                grf_ap.push(
                    normalise(
                        &src.grf[0],
                        &src.time,
                        st.heel_strike_s,
                        st.next_heel_strike_s,
                    )
                    .map(|x| x / bw),
                );
            }
            if let (Some(src), Some(l)) = (src, landmarks.get(&side)) {
                // θ at every plate sample of the stance, then on 101 points of the stance.
                let hip = Trajectory {
                    time: &l.time,

                    points_m: &l.hip,
                };
                let c = &contacts[st.contact];
                let end = c.end_index.min(src.cop.len());
                if end > c.start_index + 1 {
                    let tb = TimeBase {
                        rate_hz: src.time.rate_hz,
                        first_time_s: src.time.time_s(c.start_index),
                    };
                    let th: Vec<f64> = (c.start_index..end)
                        .map(|i| theta(src.cop[i], hip.at(src.time.time_s(i))).to_degrees())
                        .collect();
                    // From the first to the last loaded sample (the 20 N crossings lie between samples).
                    theta_c.push(normalise(
                        &th,
                        &tb,
                        tb.first_time_s,
                        src.time.time_s(end - 1),
                    ));
                }
            }
            if let (Some(a), Some(l)) = (angles.get(&side), landmarks.get(&side)) {
                let deg = |v: &[f64]| {
                    normalise(v, &l.time, st.heel_strike_s, st.next_heel_strike_s)
                        .map(f64::to_degrees)
                };
                hip_c.push(deg(&a.hip_flexion_rad));
                knee_c.push(deg(&a.knee_flexion_rad));
                ankle_c.push(deg(&a.ankle_dorsiflexion_rad));
            }
        }
        if !set.used.is_empty() {
            cycles.insert(
                side,
                SideCycles {
                    vertical_grf_bw: mean_cycle(&grf_v),
                    ap_grf_bw: mean_cycle(&grf_ap),
                    hip_flexion_deg: mean_cycle(&hip_c),
                    knee_flexion_deg: mean_cycle(&knee_c),
                    ankle_dorsiflexion_deg: mean_cycle(&ankle_c),
                    theta_stance_deg: mean_cycle(&theta_c),
                },
            );
        } else {
            warnings.push(format!("{side}: no usable stride"));
        }
    }
    let metrics = trial_metrics(cfg, speed, belt, &rows, &stride_sets, bw);
    let coordination = coordination_curve(
        subject.pushoff_side,
        &stride_sets,
        &contacts,
        &srcs,
        &landmarks,
        &angles,
    );
    let mut agrf_top20_mean_n = PerSide::default();
    for side in Side::BOTH {
        let samples: Vec<f64> = srcs
            .iter()
            .filter(|x| x.side == side)
            .flat_map(|x| x.grf[0].iter().copied())
            .collect();
        agrf_top20_mean_n.set(
            side,
            crate::pushoff::visual_target_n(&samples, crate::pushoff::VISUAL_TARGET_SAMPLES),
        );
    }
    Ok(TrialAnalysis {
        agrf_top20_mean_n,
        metrics,
        strides: rows,
        cycles,
        coordination,
        warnings,
    })
}

/// The coordination curve over the unassisted side's used strides: during each unassisted
/// single support (the assisted swing, from the assisted toe-off to the assisted heel strike),
/// s = (θ − θ_s)/(θ_f − θ_s) with θ of the unassisted stance leg at every marker frame.
fn coordination_curve(
    unassisted: Side,
    sets: &BTreeMap<Side, StrideSet>,
    contacts: &[Contact],
    srcs: &[Source],
    landmarks: &BTreeMap<Side, Landmarks>,
    angles: &BTreeMap<Side, JointAngles>,
) -> Option<CoordinationCurve> {
    let (lu, aa, la) = (
        landmarks.get(&unassisted)?,
        angles.get(&unassisted.other())?,
        landmarks.get(&unassisted.other())?,
    );
    let hip = Trajectory {
        time: &lu.time,

        points_m: &lu.hip,
    };
    let mut curves = Vec::new();
    for st in &sets[&unassisted].used {
        let Some(src) = srcs.get(contacts[st.contact].plate) else {
            continue;
        };
        let cop_at = |t: f64| {
            let i = ((t - src.time.first_time_s) * src.time.rate_hz).round();
            if i >= 0.0 && (i as usize) < src.cop.len() {
                src.cop[i as usize]
            } else {
                [f64::NAN; 3]
            }
        };
        let (t0, t1) = (st.other_toe_off_s, st.other_heel_strike_s);
        let (th_s, th_f) = (theta(cop_at(t0), hip.at(t0)), theta(cop_at(t1), hip.at(t1)));
        if !(th_s.is_finite() && th_f.is_finite()) || th_s == th_f {
            continue;
        }
        let f0 = ((t0 - la.time.first_time_s) * la.time.rate_hz)
            .ceil()
            .max(0.0) as usize;
        let f1 = (((t1 - la.time.first_time_s) * la.time.rate_hz)
            .floor()
            .max(0.0) as usize)
            .min(la.frames().saturating_sub(1));
        let mut samples: Vec<(f64, f64, f64)> = (f0..=f1)
            .filter_map(|f| {
                let t = la.time.time_s(f);
                let s = normalised_phase(theta(cop_at(t), hip.at(t)), th_s, th_f);
                let (h, k) = (
                    aa.hip_flexion_rad.get(f)?.to_degrees(),
                    aa.knee_flexion_rad.get(f)?.to_degrees(),
                );
                (s.is_finite() && h.is_finite() && k.is_finite()).then_some((s, h, k))
            })
            .collect();
        if samples.len() >= 5 {
            curves.push(resample_on_phase(&mut samples));
        }
    }
    if curves.is_empty() {
        return None;
    }
    let avg = |f: fn(&(f64, f64)) -> f64| -> Vec<f64> {
        (0..COORDINATION_POINTS)
            .map(|j| mean(curves.iter().map(|c| f(&c[j]))).unwrap_or(f64::NAN))
            .collect()
    };
    Some(CoordinationCurve {
        s: (0..COORDINATION_POINTS)
            .map(|j| j as f64 / (COORDINATION_POINTS - 1) as f64)
            .collect(),
        hip_flexion_deg: avg(|p| p.0),
        knee_flexion_deg: avg(|p| p.1),
        strides: curves.len(),
    })
}

// The stride's events, its force source, both sides' markers and angles, BW and the belt:
// grouping them into a struct would only rename the same eight things.
#[allow(clippy::too_many_arguments)]
fn stride_metrics(
    st: &Stride,
    c: &Contact,
    src: Option<&Source>,
    side: Side,
    landmarks: &BTreeMap<Side, Landmarks>,
    angles: &BTreeMap<Side, JointAngles>,
    bw: f64,
    belt: Belt,
) -> StrideMetrics {
    let dur = st.duration_s();
    // Pelvis forward velocity over the stride, both sides' pelvis markers averaged.
    let drift = mean(landmarks.values().filter_map(|l| {
        let x = |t: f64| sample_with(l.pelvis.len(), &l.time, t, |i| l.pelvis[i][0]);
        let v = (x(st.next_heel_strike_s) - x(st.heel_strike_s)) / dur;
        v.is_finite().then_some(v)
    }));
    let speed_m_s = belt
        .mean_over(st.heel_strike_s, st.next_heel_strike_s)
        .map(|b| b + drift.unwrap_or(0.0));
    let theta_ss = |t: f64| -> Option<f64> {
        let (src, l) = (src?, landmarks.get(&side)?);
        let hip = Trajectory {
            time: &l.time,

            points_m: &l.hip,
        };
        let th = theta_at(&src.cop, &src.time, t, &hip);
        th.is_finite().then(|| th.to_degrees())
    };
    let step_length_m = match (landmarks.get(&side), landmarks.get(&side.other())) {
        (Some(a), Some(b)) => {
            let x = |l: &Landmarks| {
                sample_with(l.heel.len(), &l.time, st.heel_strike_s, |i| l.heel[i][0])
            };
            let (xa, xb) = (x(a), x(b));
            let d = xa - xb;
            d.is_finite().then_some(d)
        }
        _ => None,
    };
    let (hip, knee) = match (angles.get(&side), landmarks.get(&side)) {
        (Some(a), Some(l)) => (
            max_over(
                &a.hip_flexion_rad,
                &l.time,
                st.heel_strike_s,
                st.next_heel_strike_s,
            )
            .map(f64::to_degrees),
            max_over(
                &a.knee_flexion_rad,
                &l.time,
                st.heel_strike_s,
                st.next_heel_strike_s,
            )
            .map(f64::to_degrees),
        ),
        _ => (None, None),
    };
    let peaks = src.map_or([None; 5], |src| grf_peaks(src, c, bw));
    let prop = src
        .and_then(|src| propulsion(&src.grf[0], &src.time, c.start_index, c.end_index, c.end_s))
        .map(|p| p.impulse_n_s);
    let theta_f = src.and_then(|src| {
        let l = landmarks.get(&side)?;
        let hip = Trajectory {
            time: &l.time,

            points_m: &l.hip,
        };
        let cop = cop_at_toe_off(
            &src.cop,
            &src.grf[1],
            &src.time,
            c.start_index,
            c.end_index,
            TOE_OFF_COP_MIN_LOAD_BW * bw,
            c.end_s,
        )?;
        let th = theta(cop, hip.at(c.end_s));
        th.is_finite().then_some(th)
    });
    StrideMetrics {
        side,
        heel_strike_s: st.heel_strike_s,
        stride_time_s: dur,
        stance_pct: 100.0 * st.stance_s() / dur,
        double_support_pct: 100.0 * st.double_support_s / dur,
        step_length_m,
        peak_hip_flexion_deg: hip,
        peak_knee_flexion_deg: knee,
        vertical_peak1_bw: peaks[0],
        vertical_valley_bw: peaks[1],
        vertical_peak2_bw: peaks[2],
        ap_braking_peak_bw: peaks[3],
        ap_propulsive_peak_bw: peaks[4],
        propulsive_impulse_n_s: prop,
        theta_f_deg: theta_f.map(f64::to_degrees),
        i_epo_n_s: match (prop, theta_f) {
            (Some(p), Some(t)) => Some(effective_pushoff_impulse(p, t)),
            _ => None,
        },
        theta_ss_start_deg: theta_ss(st.other_toe_off_s),
        theta_ss_end_deg: theta_ss(st.other_heel_strike_s),
        speed_m_s,
    }
}

fn trial_metrics(
    cfg: &TrialConfig,
    speed: Option<f64>,
    belt: Option<f64>,
    rows: &[StrideMetrics],
    sets: &BTreeMap<Side, StrideSet>,
    bw: f64,
) -> TrialMetrics {
    let mut m = TrialMetrics {
        name: cfg.name.clone(),
        mode: match cfg.mode {
            TrialMode::Normal => "normal",
            TrialMode::PushoffAdaptive => "pushoff-adaptive",
        },
        speed_m_s: speed,
        belt_speed_m_s: belt,
        cadence_steps_min: PerSide::default(),
        step_length_m: PerSide::default(),
        stride_length_m: PerSide::default(),
        stride_time_s: PerSide::default(),
        stance_pct: PerSide::default(),
        swing_pct: PerSide::default(),
        double_support_pct: PerSide::default(),
        peak_hip_flexion_deg: PerSide::default(),
        peak_knee_flexion_deg: PerSide::default(),
        vertical_peak1_bw: PerSide::default(),
        vertical_peak2_bw: PerSide::default(),
        vertical_valley_bw: PerSide::default(),
        ap_braking_peak_bw: PerSide::default(),
        ap_propulsive_peak_bw: PerSide::default(),
        propulsive_impulse_n_s: PerSide::default(),
        theta_f_deg: PerSide::default(),
        theta_ss_start_deg: PerSide::default(),
        theta_ss_end_deg: PerSide::default(),
        i_epo_n_s: PerSide::default(),
        i_epo_bw_s: PerSide::default(),
        strides_used: PerSide::default(),
        strides_rejected: PerSide::default(),
        symmetry_index_pct: BTreeMap::new(),
    };
    for side in Side::BOTH {
        let r: Vec<&StrideMetrics> = rows.iter().filter(|r| r.side == side).collect();
        let avg = |f: fn(&StrideMetrics) -> Option<f64>| mean(r.iter().filter_map(|x| f(x)));
        let stride_time = avg(|x| Some(x.stride_time_s));
        m.strides_used.set(side, Some(sets[&side].used.len()));
        m.strides_rejected
            .set(side, Some(sets[&side].rejected_count()));
        m.stride_time_s.set(side, stride_time);
        m.cadence_steps_min
            .set(side, stride_time.map(|t| 120.0 / t));
        m.stride_length_m.set(
            side,
            match (stride_time, speed) {
                (Some(t), Some(v)) => Some(v * t),
                _ => None,
            },
        );
        m.step_length_m.set(side, avg(|x| x.step_length_m));
        m.stance_pct.set(side, avg(|x| Some(x.stance_pct)));
        m.swing_pct.set(side, avg(|x| Some(100.0 - x.stance_pct)));
        m.double_support_pct
            .set(side, avg(|x| Some(x.double_support_pct)));
        m.peak_hip_flexion_deg
            .set(side, avg(|x| x.peak_hip_flexion_deg));
        m.peak_knee_flexion_deg
            .set(side, avg(|x| x.peak_knee_flexion_deg));
        m.vertical_peak1_bw.set(side, avg(|x| x.vertical_peak1_bw));
        m.vertical_peak2_bw.set(side, avg(|x| x.vertical_peak2_bw));
        m.vertical_valley_bw
            .set(side, avg(|x| x.vertical_valley_bw));
        m.ap_braking_peak_bw
            .set(side, avg(|x| x.ap_braking_peak_bw));
        m.ap_propulsive_peak_bw
            .set(side, avg(|x| x.ap_propulsive_peak_bw));
        m.propulsive_impulse_n_s
            .set(side, avg(|x| x.propulsive_impulse_n_s));
        m.theta_f_deg.set(side, avg(|x| x.theta_f_deg));
        m.theta_ss_start_deg
            .set(side, avg(|x| x.theta_ss_start_deg));
        m.theta_ss_end_deg.set(side, avg(|x| x.theta_ss_end_deg));
        let iepo = avg(|x| x.i_epo_n_s);
        m.i_epo_n_s.set(side, iepo);
        m.i_epo_bw_s.set(side, iepo.map(|i| i / bw));
    }
    let si = |p: &PerSide<f64>| match (p.left, p.right) {
        (Some(l), Some(r)) if (l + r).abs() > 0.0 => Some(200.0 * (l - r) / (l + r)),
        _ => None,
    };
    for (name, p) in [
        ("step_length", &m.step_length_m),
        ("stance", &m.stance_pct),
        ("propulsive_impulse", &m.propulsive_impulse_n_s),
        ("peak_knee_flexion", &m.peak_knee_flexion_deg),
    ] {
        if let Some(v) = si(p) {
            m.symmetry_index_pct.insert(name, v);
        }
    }
    m
}

/// Pearson statistics of (x, y) pairs as a summary block.
pub fn correlate(x: &[f64], y: &[f64]) -> CorrelationSummary {
    CorrelationSummary {
        x: "i_epo_bw_s",
        y: "speed_m_s",
        result: match crate::stats::pearson(x, y) {
            Ok(c) => CorrelationResult::Defined(c),
            Err(u) => CorrelationResult::Undefined {
                n: x.len(),
                undefined: u.reason,
            },
        },
    }
}

/// The subject block of summary.json.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SubjectSummary {
    pub mass_kg: f64,
    pub height_m: f64,
    pub pushoff_side: Side,
}

/// The speed–push-off correlation over a session's trials (thesis Fig. 15b): x = I_EPO of the
/// push-off side in BW·s, y = walking speed in m/s.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CorrelationSummary {
    pub x: &'static str,
    pub y: &'static str,
    #[serde(flatten)]
    pub result: CorrelationResult,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum CorrelationResult {
    Defined(crate::stats::Correlation),
    Undefined { n: usize, undefined: String },
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialSimilarity {
    pub trial: String,
    pub reference: String,
    #[serde(flatten)]
    pub similarity: CurveSimilarity,
}

/// A session's summary.json (schema in docs/outputs.md).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SessionSummary {
    pub id: String,
    pub subject: SubjectSummary,
    pub trials: Vec<TrialMetrics>,
    pub correlation: CorrelationSummary,
    /// The same over every used stride of the push-off side in all trials (x = the stride's
    /// I_EPO in BW·s, y = the stride's speed).
    pub correlation_strides: CorrelationSummary,
    /// The (I_EPO BW·s, speed m/s) pairs behind `correlation_strides`, for pooling subjects.
    pub pushoff_stride_pairs: Vec<[f64; 2]>,
    /// The PA trial's visual target (thesis §3.1): the mean of the 20 largest AP GRF samples
    /// of the Baseline trial's push-off side, N; absent without a Baseline trial.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pa_visual_target_n: Option<f64>,
    /// Each trial's coordination curve against the Baseline's (the first trial when none is
    /// named Baseline): how much the assisted side's coupling to θ changes with speed.
    pub coordination_similarity: Vec<TrialSimilarity>,
    pub settings: AnalysisSettings,
    pub warnings: Vec<String>,
}

/// Builds the session summary from its analysed trials (a trial that failed is listed in
/// `failures` and left out of the correlation).
pub fn summarise_session(
    id: &str,
    subject: &Subject,
    trials: &[(String, Result<TrialAnalysis, String>)],
    s: &AnalysisSettings,
) -> SessionSummary {
    let side = subject.pushoff_side;
    let mut warnings = Vec::new();
    let mut metrics = Vec::new();
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for (name, r) in trials {
        match r {
            Ok(a) => {
                warnings.extend(a.warnings.iter().map(|w| format!("{name}: {w}")));
                if let (Some(i), Some(v)) = (a.metrics.i_epo_bw_s.get(side), a.metrics.speed_m_s) {
                    x.push(i);
                    y.push(v);
                } else {
                    warnings.push(format!("{name}: no I_EPO or speed on the push-off side; left out of the correlation"));
                }
                metrics.push(a.metrics.clone());
            }
            Err(e) => warnings.push(format!("{name}: not analysed: {e}")),
        }
    }
    // Stride-level pairs of the push-off side, over every trial.
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    let bw = subject.body_mass_kg * G_M_S2;
    for a in trials.iter().filter_map(|(_, r)| r.as_ref().ok()) {
        for st in a.strides.iter().filter(|st| st.side == side) {
            if let (Some(i), Some(v)) = (st.i_epo_n_s, st.speed_m_s) {
                xs.push(i / bw);
                ys.push(v);
            }
        }
    }
    let pushoff_stride_pairs: Vec<[f64; 2]> = xs.iter().zip(&ys).map(|(a, b)| [*a, *b]).collect();
    let correlation_strides = CorrelationSummary {
        x: "i_epo_bw_s",
        y: "speed_m_s",
        result: match crate::stats::pearson(&xs, &ys) {
            Ok(c) => CorrelationResult::Defined(c),
            Err(u) => CorrelationResult::Undefined {
                n: xs.len(),
                undefined: u.reason,
            },
        },
    };
    let pa_visual_target_n = trials
        .iter()
        .find(|(n, _)| n.eq_ignore_ascii_case("baseline"))
        .and_then(|(_, r)| r.as_ref().ok())
        .and_then(|a| a.agrf_top20_mean_n.get(side));
    let result = match crate::stats::pearson(&x, &y) {
        Ok(c) => CorrelationResult::Defined(c),
        Err(u) => CorrelationResult::Undefined {
            n: x.len(),
            undefined: u.reason,
        },
    };
    let ok: Vec<(&String, &TrialAnalysis)> = trials
        .iter()
        .filter_map(|(n, r)| r.as_ref().ok().map(|a| (n, a)))
        .collect();
    let reference = ok
        .iter()
        .find(|(n, _)| n.eq_ignore_ascii_case("baseline"))
        .or(ok.first())
        .copied();
    let mut coordination_similarity = Vec::new();
    if let Some((ref_name, ref_a)) = reference
        && let Some(rc) = &ref_a.coordination
    {
        for (n, a) in &ok {
            if let Some(c) = &a.coordination {
                coordination_similarity.push(TrialSimilarity {
                    trial: n.to_string(),
                    reference: ref_name.clone(),
                    similarity: similarity(c, rc),
                });
            }
        }
    }
    SessionSummary {
        correlation_strides,
        pushoff_stride_pairs,
        pa_visual_target_n,
        id: id.to_string(),
        coordination_similarity,
        subject: SubjectSummary {
            mass_kg: subject.body_mass_kg,
            height_m: subject.height_m,
            pushoff_side: side,
        },
        trials: metrics,
        correlation: CorrelationSummary {
            x: "i_epo_bw_s",
            y: "speed_m_s",
            result,
        },
        settings: *s,
        warnings,
    }
}
