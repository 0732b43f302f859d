//! From the noise-free walker to what the lab's instruments record: two treadmill plates (one
//! per belt) with raw 6-component channels, 12 markers at 100 Hz, and the belt-speed channel —
//! with the artefacts of a real lab planted on top.
//!
//! Artefacts (all seeded, all documented in docs/sample-data.md):
//! * plates: a constant offset per channel (tens of N on Fz, different per plate), 50 Hz mains
//!   hum (1.5 N on forces, proportional on moments), white noise 2 N rms on forces and
//!   0.4 N·m rms on moments (2 N at a 0.2 m lever);
//! * markers: 0.5 mm rms noise per coordinate; three short gaps (3–10 frames) per trial and one
//!   long gap per subject, as NaN in all three coordinates;
//! * the belt-speed encoder: 3 mm/s rms noise.
//!
//! A foot is on the plate of the belt under it (by the sign of its lateral position), so a
//! cross-over step puts both feet on one plate during double support.

use crate::gait::{PLATE_RATE_HZ, SAMPLES_PER_FRAME, gauss};
use crate::kinematics::Walker;
use crate::protocol::SubjectSpec;
use gaitlab_ingest::forceplate::channels_from_lab;
use gaitlab_ingest::trial::{
    AnalogChannel, ForcePlate, MarkerSet, PlateChannels, PlateType, Side, TimeBase, Trial,
};
use rand::Rng;

/// The treadmill: belts 1.7 m long (x ∈ [−0.85, 0.85]) and 0.5 m wide, 4 cm apart.
pub const PLATE_HALF_LENGTH_M: f64 = 0.85;
pub const PLATE_INNER_EDGE_M: f64 = 0.02;
pub const PLATE_WIDTH_M: f64 = 0.5;

/// Planted constant offsets per plate, channels Fx Fy Fz (N) Mx My Mz (N·m), plate axes.
/// Plate 2's Fz offset is positive: an unloaded right belt reads +18 N vertical.
pub const PLATE_OFFSETS: [[f64; 6]; 2] = [
    [3.2, -2.4, -15.0, 0.8, -1.1, 0.3],
    [-4.1, 1.7, 18.0, -0.6, 1.4, -0.2],
];
pub const PLATE_NOISE_N: f64 = 2.0;
pub const PLATE_NOISE_NM: f64 = 0.4;
pub const HUM_N: f64 = 1.5;
pub const HUM_NM: f64 = 0.3;
pub const MAINS_HZ: f64 = 50.0;
pub const MARKER_NOISE_M: f64 = 0.0005;
pub const BELT_NOISE_M_S: f64 = 0.003;

/// Recorded resolutions, as an acquisition system's fixed-point export would have them: far
/// below each signal's noise, and they keep the bundled files small (noise digits beyond the
/// resolution do not compress).
pub const FORCE_RESOLUTION_N: f64 = 0.01;
pub const MOMENT_RESOLUTION_NM: f64 = 1e-4;
pub const MARKER_RESOLUTION_M: f64 = 1e-5;
pub const BELT_RESOLUTION_M_S: f64 = 1e-4;

/// `x` rounded to a multiple of `step` (a power of ten; NaN stays NaN). Dividing by the whole
/// number 1/step gives the double nearest to k·step, which prints in its shortest form.
pub fn quantize(x: f64, step: f64) -> f64 {
    let per_unit = (1.0 / step).round();
    (x * per_unit).round() / per_unit
}

fn quantize_plate(p: &mut ForcePlate) {
    let c = &mut p.channels;
    for ch in [&mut c.fx_n, &mut c.fy_n, &mut c.fz_n] {
        ch.iter_mut()
            .for_each(|x| *x = quantize(*x, FORCE_RESOLUTION_N));
    }
    for ch in [&mut c.mx_nm, &mut c.my_nm, &mut c.mz_nm] {
        ch.iter_mut()
            .for_each(|x| *x = quantize(*x, MOMENT_RESOLUTION_NM));
    }
}

/// Marker labels (Plug-in-Gait-like) per landmark, in file order.
pub const MARKER_LABELS: [&str; 12] = [
    "LASI", "RASI", "LHJC", "RHJC", "LKNE", "LANK", "LHEE", "LTOE", "RKNE", "RANK", "RHEE", "RTOE",
];

/// The label of a landmark ("pelvis", "hip", "knee", "ankle", "heel", "toe") on one side.
pub fn marker_label(side: Side, landmark: &str) -> String {
    let prefix = if side == Side::Left { "L" } else { "R" };
    let suffix = match landmark {
        "pelvis" => "ASI",
        "hip" => "HJC",
        "knee" => "KNE",
        "ankle" => "ANK",
        "heel" => "HEE",
        "toe" => "TOE",
        other => panic!("unknown landmark {other}"),
    };
    format!("{prefix}{suffix}")
}

/// The belt a lateral position lies over.
pub fn belt_of(z_m: f64) -> Side {
    if z_m < 0.0 { Side::Left } else { Side::Right }
}

/// The plate under one belt, lab frame, without channels. Plate axes: x̂ = lab +x, ŷ = lab +z,
/// so ẑ points down into the floor; the sensor origin sits ≈ 4 cm below the surface.
pub fn plate_geometry(belt: Side, rate_hz: f64, samples: usize) -> ForcePlate {
    let (z_min, z_max, number, origin) = match belt {
        Side::Left => (
            -PLATE_INNER_EDGE_M - PLATE_WIDTH_M,
            -PLATE_INNER_EDGE_M,
            1,
            [0.0012, -0.0008, 0.0405],
        ),
        Side::Right => (
            PLATE_INNER_EDGE_M,
            PLATE_INNER_EDGE_M + PLATE_WIDTH_M,
            2,
            [-0.0009, 0.0011, 0.0398],
        ),
    };
    let hx = PLATE_HALF_LENGTH_M;
    ForcePlate {
        label: format!("FP{number}"),
        time: TimeBase {
            rate_hz,
            first_time_s: 0.0,
        },
        plate_type: PlateType::SixComponent,
        corners_m: [
            [hx, 0.0, z_max],
            [-hx, 0.0, z_max],
            [-hx, 0.0, z_min],
            [hx, 0.0, z_min],
        ],
        origin_m: origin,
        cop_polynomial: None,
        channels: PlateChannels {
            fx_n: vec![0.0; samples],
            fy_n: vec![0.0; samples],
            fz_n: vec![0.0; samples],
            mx_nm: vec![0.0; samples],
            my_nm: vec![0.0; samples],
            mz_nm: vec![0.0; samples],
        },
    }
}

/// A marker gap: `frames` NaN frames of `label` from frame `start`.
#[derive(Clone, Debug, PartialEq)]
pub struct Gap {
    pub label: String,
    pub start: usize,
    pub frames: usize,
}

/// The noise-free plate channels (no offset, hum or noise) of both plates.
pub fn clean_plates(walker: &Walker) -> [ForcePlate; 2] {
    let n = walker.dynamics.plan.plate_samples;
    let mut plates = [
        plate_geometry(Side::Left, PLATE_RATE_HZ, n),
        plate_geometry(Side::Right, PLATE_RATE_HZ, n),
    ];
    for st in &walker.dynamics.stances {
        let k0 = ((st.contact_s * PLATE_RATE_HZ).ceil() as i64).max(0);
        let k1 = ((st.end_s() * PLATE_RATE_HZ).floor() as i64).min(n as i64 - 1);
        if k1 < k0 {
            continue;
        }
        let times: Vec<f64> = (k0..=k1).map(|k| k as f64 / PLATE_RATE_HZ).collect();
        let grf: Vec<[f64; 3]> = times
            .iter()
            .map(|&t| [st.fx(t), st.fy(t), st.fz(t)])
            .collect();
        let cop: Vec<[f64; 3]> = times.iter().map(|&t| walker.cop(st, t)).collect();
        let tz: Vec<f64> = times.iter().map(|&t| st.free_moment(t)).collect();
        let plate = &mut plates[if belt_of(st.foot_z_m) == Side::Left {
            0
        } else {
            1
        }];
        let ch =
            channels_from_lab(plate, &grf, &cop, &tz).expect("plate corners are not degenerate");
        let c = &mut plate.channels;
        for (j, k) in (k0 as usize..=k1 as usize).enumerate() {
            // Channels are linear in the load, so two feet on one plate simply add.
            c.fx_n[k] += ch.fx_n[j];
            c.fy_n[k] += ch.fy_n[j];
            c.fz_n[k] += ch.fz_n[j];
            c.mx_nm[k] += ch.mx_nm[j];
            c.my_nm[k] += ch.my_nm[j];
            c.mz_nm[k] += ch.mz_nm[j];
        }
    }
    plates
}

/// Adds offsets, mains hum and noise to raw plate channels.
fn add_plate_artefacts(plates: &mut [ForcePlate; 2], rng: &mut impl Rng) {
    for (p, plate) in plates.iter_mut().enumerate() {
        let phases: Vec<f64> = (0..6)
            .map(|_| rng.random_range(0.0..std::f64::consts::TAU))
            .collect();
        let c = &mut plate.channels;
        let channels: [&mut Vec<f64>; 6] = [
            &mut c.fx_n,
            &mut c.fy_n,
            &mut c.fz_n,
            &mut c.mx_nm,
            &mut c.my_nm,
            &mut c.mz_nm,
        ];
        for (j, ch) in channels.into_iter().enumerate() {
            let (hum, noise) = if j < 3 {
                (HUM_N, PLATE_NOISE_N)
            } else {
                (HUM_NM, PLATE_NOISE_NM)
            };
            for (k, x) in ch.iter_mut().enumerate() {
                let t = k as f64 / PLATE_RATE_HZ;
                *x += PLATE_OFFSETS[p][j]
                    + hum * (std::f64::consts::TAU * MAINS_HZ * t + phases[j]).sin()
                    + gauss(rng, noise);
            }
        }
    }
}

/// The noise-free marker trajectories at 100 Hz, in [`MARKER_LABELS`] order.
pub fn clean_markers(walker: &Walker) -> MarkerSet {
    let frames = walker.dynamics.plan.plate_samples / SAMPLES_PER_FRAME;
    let rate = PLATE_RATE_HZ / SAMPLES_PER_FRAME as f64;
    let mut positions = vec![Vec::with_capacity(frames); MARKER_LABELS.len()];
    for j in 0..frames {
        let t = j as f64 / rate;
        let (l, r) = (walker.leg(Side::Left, t), walker.leg(Side::Right, t));
        let row = [
            l.asis, r.asis, l.hip, r.hip, l.knee, l.ankle, l.heel, l.toe, r.knee, r.ankle, r.heel,
            r.toe,
        ];
        for (m, p) in row.into_iter().enumerate() {
            positions[m].push(p);
        }
    }
    MarkerSet {
        time: TimeBase {
            rate_hz: rate,
            first_time_s: 0.0,
        },
        labels: MARKER_LABELS.iter().map(|s| s.to_string()).collect(),
        positions_m: positions,
    }
}

/// What the instruments recorded, and the artefacts planted in it.
#[derive(Clone, Debug)]
pub struct Recording {
    pub trial: Trial,
    pub gaps: Vec<Gap>,
}

/// Records a trial: clean signals plus artefacts.
pub fn record(subject: &SubjectSpec, walker: &Walker, rng: &mut impl Rng) -> Recording {
    let plan = &walker.dynamics.plan;
    let n = plan.plate_samples;
    let mut plates = clean_plates(walker);
    add_plate_artefacts(&mut plates, rng);

    let mut markers = clean_markers(walker);
    for track in markers.positions_m.iter_mut() {
        for p in track.iter_mut() {
            for x in p.iter_mut() {
                *x += gauss(rng, MARKER_NOISE_M);
            }
        }
    }
    let frames = markers.frames();
    // Short gaps (≤ 10 frames) on the distal markers, which treadmill handrails and the other
    // leg occlude most often; then the subject's one long gap.
    let candidates = [
        "LHEE", "RHEE", "LTOE", "RTOE", "LKNE", "RKNE", "LANK", "RANK",
    ];
    let mut gaps = Vec::new();
    for _ in 0..3 {
        let label = candidates[rng.random_range(0..candidates.len())];
        let len = rng.random_range(3..=10usize);
        let start = rng.random_range(100..frames - 100 - len);
        gaps.push(Gap {
            label: label.to_string(),
            start,
            frames: len,
        });
    }
    if subject.long_gap.trial == plan.kind {
        let g = subject.long_gap;
        gaps.push(Gap {
            label: g.marker.to_string(),
            start: (g.start_s * 100.0).round() as usize,
            frames: g.frames,
        });
    }
    for g in &gaps {
        let m = markers.index_of(&g.label).expect("gap on a known marker");
        for p in &mut markers.positions_m[m][g.start..g.start + g.frames] {
            *p = [f64::NAN; 3];
        }
    }

    let belt = AnalogChannel {
        label: "belt_speed".into(),
        unit: "m/s".into(),
        time: TimeBase {
            rate_hz: PLATE_RATE_HZ,
            first_time_s: 0.0,
        },
        values: (0..n)
            .map(|k| plan.belt.speed(k as f64 / PLATE_RATE_HZ) + gauss(rng, BELT_NOISE_M_S))
            .collect(),
    };
    let [mut left, mut right] = plates;
    quantize_plate(&mut left);
    quantize_plate(&mut right);
    for track in markers.positions_m.iter_mut() {
        for p in track.iter_mut() {
            *p = p.map(|x| quantize(x, MARKER_RESOLUTION_M));
        }
    }
    let mut belt = belt;
    belt.values
        .iter_mut()
        .for_each(|v| *v = quantize(*v, BELT_RESOLUTION_M_S));
    Recording {
        trial: Trial {
            plates: vec![left, right],
            wrenches: Vec::new(),
            markers: Some(markers),
            analogs: vec![belt],
            events: Vec::new(),
            angles: Vec::new(),
        },
        gaps,
    }
}
