//! Anthropometric scaling (issue #3, part 1): [`BipedParams`] from body mass and height by
//! Winter (2009), *Biomechanics and Motor Control of Human Movement*, 4th ed., Table 4.1
//! (segment mass fractions, COM positions from the proximal end, radii of gyration about the
//! COM, as fractions of segment length) and Figure 4.1 (segment lengths as fractions of
//! height, after Drillis & Contini), and from measured segment lengths where session.toml has
//! them; leg stiffness from a stance's force and leg compression, or a body-weight / leg-length
//! scaling of Table 1's 20 kN/m.
//!
//! The model's structure is kept: the SLIP leg's mass, COM and inertia are those of the
//! straight two-link leg, and its rest length is thigh + shank, so
//! [`BipedParams::swap_is_exact`] holds; the hip point mass is the rest of the body. Choices
//! and their consequences: docs/subject-fit.md.

use crate::biped::BipedParams;
use serde::Serialize;

/// One segment's row of Winter's Table 4.1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Segment {
    /// Segment mass / total body mass.
    pub mass_fraction: f64,
    /// COM distance from the proximal end / segment length.
    pub com_from_proximal: f64,
    /// Radius of gyration about the COM / segment length.
    pub gyration_about_com: f64,
}

/// Winter 2009 Table 4.1, "Thigh" (greater trochanter → femoral condyles).
pub const WINTER_THIGH: Segment = Segment {
    mass_fraction: 0.100,
    com_from_proximal: 0.433,
    gyration_about_com: 0.323,
};

/// Winter 2009 Table 4.1, "Leg" (femoral condyles → medial malleolus), the model's shank.
pub const WINTER_SHANK: Segment = Segment {
    mass_fraction: 0.0465,
    com_from_proximal: 0.433,
    gyration_about_com: 0.302,
};

/// Winter 2009 Fig. 4.1: height of the greater trochanter (hip joint) / body height.
pub const HIP_HEIGHT_OF_HEIGHT: f64 = 0.530;
/// Knee (femoral condyles) height / body height.
pub const KNEE_HEIGHT_OF_HEIGHT: f64 = 0.285;
/// Ankle (malleolus) height / body height.
pub const ANKLE_HEIGHT_OF_HEIGHT: f64 = 0.039;

/// Table 1's model stiffness [N/m] for its 80 kg, 1 m leg: the fallback's reference.
pub const TABLE1_STIFFNESS_N_M: f64 = 20_000.0;
/// Table 1's model body mass [kg] (64 + 2 × 8).
pub const TABLE1_MASS_KG: f64 = 80.0;
/// Table 1's model leg length [m].
pub const TABLE1_LEG_M: f64 = 1.0;

/// Fraction of the rest length at which a hip counts as fallen (Table 1's 0.6 m of 1 m).
pub const FALL_HEIGHT_OF_LEG: f64 = 0.6;

/// Measured lengths (session.toml `[subject.segment_lengths_m]`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct MeasuredLengths {
    /// Hip joint → knee joint [m].
    pub thigh_m: Option<f64>,
    /// Knee joint → ankle joint [m].
    pub shank_m: Option<f64>,
    /// Hip joint → floor, standing (the model's leg length) [m].
    pub leg_m: Option<f64>,
}

impl MeasuredLengths {
    /// The lengths session.toml's `[subject.segment_lengths_m]` gives (`foot` is not used: the
    /// model has no feet).
    pub fn from_session(s: Option<&gaitlab_ingest::session::SegmentLengths>) -> Self {
        s.map_or_else(Self::default, |s| Self {
            thigh_m: s.thigh,
            shank_m: s.shank,
            leg_m: s.leg,
        })
    }
}

/// [`scale`] for a session's subject (body mass, height, measured lengths).
pub fn scale_subject(
    subject: &gaitlab_ingest::session::Subject,
    stiffness_n_m: Option<f64>,
) -> Result<Scaled, ScalingError> {
    scale(
        subject.body_mass_kg,
        subject.height_m,
        &MeasuredLengths::from_session(subject.segment_lengths_m.as_ref()),
        stiffness_n_m,
    )
}

/// Why parameters could not be scaled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScalingError {
    /// A value outside its range.
    #[error("subject scaling: {name} = {value}: {why}")]
    Invalid {
        /// what
        name: &'static str,
        /// value
        value: f64,
        /// expected
        why: &'static str,
    },
}

/// Where each scaled value came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scaled {
    /// The parameters.
    pub params: BipedParams,
    /// `measured` or `winter_2009` per length (thigh, shank, leg).
    pub length_sources: [&'static str; 3],
    /// `estimated` or `table1_scaled`.
    pub stiffness_source: &'static str,
    /// Anatomical shank (knee → ankle) [m]; the model's shank runs knee → ground
    /// (`params.shank_length_m` = leg − thigh).
    pub anatomical_shank_m: f64,
}

/// Table 1's 20 kN/m scaled to the subject: the relative leg stiffness k l0 / (m g) of Table 1's
/// model (20 000 · 1 / (80 · 9.81) = 25.5) kept, so k = 20 kN/m · (M / 80 kg) · (1 m / l0).
pub fn fallback_stiffness_n_m(body_mass_kg: f64, leg_m: f64) -> f64 {
    TABLE1_STIFFNESS_N_M * (body_mass_kg / TABLE1_MASS_KG) * (TABLE1_LEG_M / leg_m)
}

/// The body heights the scaling tables are used for [m] (an adult's).
pub const ADULT_HEIGHT_M: (f64, f64) = (1.0, 2.5);

fn check(name: &'static str, v: f64, lo: f64, hi: f64) -> Result<f64, ScalingError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(ScalingError::Invalid {
            name,
            value: v,
            why: "outside the plausible range of an adult (mass 20–300 kg, height 1–2.5 m, lengths 0.1–1.5 m)",
        })
    }
}

/// Model parameters of a subject of `body_mass_kg` and `height_m`, with measured lengths
/// where given and stiffness `stiffness_n_m` (None: [`fallback_stiffness_n_m`]).
///
/// - thigh l_t = measured or 0.245 H (0.530 − 0.285); anatomical shank l_s = measured or
///   0.246 H (0.285 − 0.039); leg L = measured, else l_t + l_s + 0.039 H where both segments
///   are measured, else 0.530 H;
/// - the model's shank runs from the knee to the ground: l_t + shank = L = l0 (the swap needs
///   it); its mass, COM (0.433 l_s from the knee) and inertia are the anatomical shank's;
/// - masses 0.100 M and 0.0465 M, COMs 0.433 of the segment from its proximal end,
///   J = m (ρ l)² with ρ = 0.323 (thigh), 0.302 (shank);
/// - SLIP leg: m = m_t + m_s, COM c = (m_t c_t + m_s (l_t + c_s)) / m from the hip, J about
///   its COM by the parallel-axis theorem — the straight two-link leg's;
/// - hip mass M − 2 (m_t + m_s): trunk, head, arms and both feet (the model has no feet).
pub fn scale(
    body_mass_kg: f64,
    height_m: f64,
    measured: &MeasuredLengths,
    stiffness_n_m: Option<f64>,
) -> Result<Scaled, ScalingError> {
    let m = check("body_mass_kg", body_mass_kg, 20.0, 300.0)?;
    let h = check("height_m", height_m, ADULT_HEIGHT_M.0, ADULT_HEIGHT_M.1)?;
    let len = |name, v: Option<f64>| v.map(|x| check(name, x, 0.1, 1.5)).transpose();
    let (mt, ms, ml) = (
        len("thigh_m", measured.thigh_m)?,
        len("shank_m", measured.shank_m)?,
        len("leg_m", measured.leg_m)?,
    );
    let src = |x: Option<f64>| {
        if x.is_some() {
            "measured"
        } else {
            "winter_2009"
        }
    };
    let lt = mt.unwrap_or((HIP_HEIGHT_OF_HEIGHT - KNEE_HEIGHT_OF_HEIGHT) * h);
    let ls = ms.unwrap_or((KNEE_HEIGHT_OF_HEIGHT - ANKLE_HEIGHT_OF_HEIGHT) * h);
    let leg = match (ml, mt, ms) {
        (Some(l), _, _) => l,
        (None, Some(_), Some(_)) => lt + ls + ANKLE_HEIGHT_OF_HEIGHT * h,
        _ => HIP_HEIGHT_OF_HEIGHT * h,
    };
    if leg <= lt + 0.05 {
        return Err(ScalingError::Invalid {
            name: "leg_m",
            value: leg,
            why: "must exceed the thigh length by more than 5 cm (the knee-to-ground shank)",
        });
    }
    let m_t = WINTER_THIGH.mass_fraction * m;
    let m_s = WINTER_SHANK.mass_fraction * m;
    let c_t = WINTER_THIGH.com_from_proximal * lt;
    let c_s = WINTER_SHANK.com_from_proximal * ls;
    let j_t = m_t * (WINTER_THIGH.gyration_about_com * lt).powi(2);
    let j_s = m_s * (WINTER_SHANK.gyration_about_com * ls).powi(2);
    let k = match stiffness_n_m {
        Some(k) => check_stiffness(k)?,
        None => fallback_stiffness_n_m(m, leg),
    };
    let params = BipedParams {
        hip_mass_kg: m - 2.0 * (m_t + m_s),
        thigh_mass_kg: m_t,
        shank_mass_kg: m_s,
        thigh_length_m: lt,
        shank_length_m: leg - lt,
        thigh_inertia_kg_m2: j_t,
        shank_inertia_kg_m2: j_s,
        thigh_com_m: c_t,
        shank_com_m: c_s,
        stiffness_n_m: k,
        rest_length_m: leg,
        fall_height_m: FALL_HEIGHT_OF_LEG * leg,
        ..BipedParams::default()
    }
    .with_slip_as_straight_leg();
    params.validate().map_err(|_| ScalingError::Invalid {
        name: "params",
        value: f64::NAN,
        why: "the scaled parameters are not a valid model",
    })?;
    Ok(Scaled {
        params,
        length_sources: [src(mt), src(ms), src(ml)],
        stiffness_source: if stiffness_n_m.is_some() {
            "estimated"
        } else {
            "table1_scaled"
        },
        anatomical_shank_m: ls,
    })
}

fn check_stiffness(k: f64) -> Result<f64, ScalingError> {
    if k.is_finite() && (1e3..=1e6).contains(&k) {
        Ok(k)
    } else {
        Err(ScalingError::Invalid {
            name: "stiffness_n_m",
            value: k,
            why: "expected 1 kN/m to 1 MN/m",
        })
    }
}

/// One stance of one leg, sagittal lab coordinates (x forward, y up), from touchdown to
/// lift-off: time [s], hip joint [m], contact point (CoP) [m], GRF on the body [N].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Stance {
    /// Sample times [s].
    pub t_s: Vec<f64>,
    /// Hip joint centre (x, y) [m].
    pub hip_m: Vec<[f64; 2]>,
    /// Centre of pressure (x, y) [m].
    pub cop_m: Vec<[f64; 2]>,
    /// Ground reaction force (x, y) [N].
    pub grf_n: Vec<[f64; 2]>,
}

/// A stiffness estimate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StiffnessEstimate {
    /// Median over the stances [N/m].
    pub stiffness_n_m: f64,
    /// Per stance [N/m].
    pub per_stance_n_m: Vec<f64>,
    /// Stances left out (no compression, gaps, too short).
    pub rejected: usize,
}

/// k of one stance: the peak of the force along the leg, F = GRF · (hip − CoP)/|hip − CoP|,
/// over the leg's compression at that sample, l_rest − l, with l_rest the subject's leg length
/// (`rest_length_m`, the usual k_leg = F_max / ΔL of spring-mass fits) or, without it, the
/// hip–CoP distance at touchdown. For a point-foot spring leg the GRF is along the leg and
/// F = k (l0 − l), so with l_rest = l0 this is exact, also for a leg that lands compressed (a
/// bent knee, the thesis's map Γ), where the touchdown length underestimates ΔL; at
/// mid-stance, where the force peaks, F ≈ the vertical GRF (the issue's "peak vertical force
/// over compression"). `None` without a compression of at least 5 mm.
pub fn stance_stiffness(s: &Stance, rest_length_m: Option<f64>) -> Option<f64> {
    let n = s.t_s.len();
    if n < 5 || s.hip_m.len() != n || s.cop_m.len() != n || s.grf_n.len() != n {
        return None;
    }
    let leg = |i: usize| {
        let d = [s.hip_m[i][0] - s.cop_m[i][0], s.hip_m[i][1] - s.cop_m[i][1]];
        let l = d[0].hypot(d[1]);
        (l, [d[0] / l, d[1] / l])
    };
    let l0 = rest_length_m.unwrap_or_else(|| leg(0).0);
    let mut best: Option<(f64, f64)> = None;
    for i in 0..n {
        let (l, u) = leg(i);
        let f = s.grf_n[i][0] * u[0] + s.grf_n[i][1] * u[1];
        if f.is_finite() && l.is_finite() && best.is_none_or(|b| f > b.0) {
            best = Some((f, l));
        }
    }
    let (f, l) = best?;
    let dl = l0 - l;
    (l0.is_finite() && dl >= 0.005 && f > 0.0).then(|| f / dl)
}

/// The median of the stances' estimates ([`stance_stiffness`] with `rest_length_m`); `None`
/// when no stance gives one.
pub fn estimate_stiffness(
    stances: &[Stance],
    rest_length_m: Option<f64>,
) -> Option<StiffnessEstimate> {
    let mut ks: Vec<f64> = stances
        .iter()
        .filter_map(|s| stance_stiffness(s, rest_length_m))
        .collect();
    if ks.is_empty() {
        return None;
    }
    let per = ks.clone();
    ks.sort_by(f64::total_cmp);
    let n = ks.len();
    let med = if n % 2 == 1 {
        ks[n / 2]
    } else {
        0.5 * (ks[n / 2 - 1] + ks[n / 2])
    };
    Some(StiffnessEstimate {
        stiffness_n_m: med,
        per_stance_n_m: per,
        rejected: stances.len() - n,
    })
}

/// The stances of `side` in a trial (in memory, as read by ingest) at the analysis's events:
/// from each used stride's heel strike to its toe-off (heel strike + stance % of the stride),
/// at the side's plate's samples with a CoP (force above the contact threshold of 20 N): the
/// plate's GRF and CoP (ingest's lab-frame wrench, unfiltered), the side's hip-joint marker
/// linearly interpolated to the plate's clock, sagittal (x, y). Empty without the side's plate
/// or hip marker.
pub fn stances_from_trial(
    trial: &gaitlab_ingest::trial::Trial,
    lab: &gaitlab_ingest::session::Lab,
    analysis: &gaitlab_analysis::pipeline::TrialAnalysis,
    side: gaitlab_ingest::trial::Side,
) -> Vec<Stance> {
    let Some(cfg) = lab.plates.iter().find(|p| p.side == side) else {
        return Vec::new();
    };
    let Some(plate) = trial.plates.get((cfg.number as usize).wrapping_sub(1)) else {
        return Vec::new();
    };
    let (Some(markers), Some(map)) = (&trial.markers, lab.markers.get(&side)) else {
        return Vec::new();
    };
    let Some(hip) = markers.index_of(&map.hip) else {
        return Vec::new();
    };
    let Some(w) = gaitlab_ingest::forceplate::lab_wrench(plate, 20.0) else {
        return Vec::new();
    };
    let hip_at = |t: f64| -> [f64; 2] {
        let f = (t - markers.time.first_time_s) * markers.time.rate_hz;
        let (i, frac) = (f.floor(), f - f.floor());
        let p = &markers.positions_m[hip];
        if !(i >= 0.0 && (i as usize) + 1 < p.len()) {
            return [f64::NAN; 2];
        }
        let (a, b) = (p[i as usize], p[i as usize + 1]);
        [a[0] + frac * (b[0] - a[0]), a[1] + frac * (b[1] - a[1])]
    };
    let mut out = Vec::new();
    for st in analysis.strides.iter().filter(|x| x.side == side) {
        let (t0, t1) = (
            st.heel_strike_s,
            st.heel_strike_s + st.stance_pct / 100.0 * st.stride_time_s,
        );
        let i0 = ((t0 - plate.time.first_time_s) * plate.time.rate_hz)
            .ceil()
            .max(0.0) as usize;
        let i1 = (((t1 - plate.time.first_time_s) * plate.time.rate_hz)
            .floor()
            .max(0.0) as usize)
            .min(w.len().saturating_sub(1));
        let mut s = Stance::default();
        for i in i0..=i1 {
            let t = plate.time.time_s(i);
            let (h, c, g) = (hip_at(t), w[i].cop_m, w[i].grf_n);
            if h.iter()
                .chain(&c[..2])
                .chain(&g[..2])
                .all(|v| v.is_finite())
            {
                s.t_s.push(t);
                s.hip_m.push(h);
                s.cop_m.push([c[0], c[1]]);
                s.grf_n.push([g[0], g[1]]);
            }
        }
        out.push(s);
    }
    out
}

/// Plausible leg stiffness of walking adults [N/m]: an estimate outside is not used.
pub const PLAUSIBLE_STIFFNESS_N_M: (f64, f64) = (5_000.0, 60_000.0);

/// The leg stiffness for the model: the median estimate over both sides' stances
/// ([`stances_from_trial`], [`estimate_stiffness`]) when there is one within
/// [`PLAUSIBLE_STIFFNESS_N_M`], otherwise `None` (then [`scale`] uses
/// [`fallback_stiffness_n_m`]).
pub fn trial_stiffness(
    trial: &gaitlab_ingest::trial::Trial,
    lab: &gaitlab_ingest::session::Lab,
    analysis: &gaitlab_analysis::pipeline::TrialAnalysis,
    rest_length_m: Option<f64>,
) -> Option<StiffnessEstimate> {
    let stances: Vec<Stance> = gaitlab_ingest::trial::Side::BOTH
        .iter()
        .flat_map(|&side| stances_from_trial(trial, lab, analysis, side))
        .collect();
    let e = estimate_stiffness(&stances, rest_length_m)?;
    let (lo, hi) = PLAUSIBLE_STIFFNESS_N_M;
    (e.stiffness_n_m >= lo && e.stiffness_n_m <= hi).then_some(e)
}

#[cfg(test)]
mod tests;
