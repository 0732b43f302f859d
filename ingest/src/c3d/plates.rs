//! FORCE_PLATFORM parameters and channels into gaitlab [`ForcePlate`]s.
//!
//! Per plate the file gives TYPE, CORNERS (4 × 3, file frame, POINT:UNITS), ORIGIN (plate
//! axes) and CHANNEL (1-based analog channels), and for TYPE 4 a CAL_MATRIX. What gaitlab keeps:
//! corners in the lab frame (m), the six components Fx Fy Fz Mx My Mz about the sensor origin in
//! plate axes (N, N·m), and `origin_m`, the sensor origin relative to the surface centre.
//!
//! ORIGIN sign. The C3D manual defines ORIGIN as the surface centre relative to the sensor
//! origin; with the plate's z pointing down that has z < 0, but Vicon and others write z > 0.
//! ezc3d (pyomeca/ezc3d, `src/modules/ForcePlatforms.cpp`, `ForcePlatform::extractOrigin`)
//! negates the whole vector for TYPE 2 and 4 when `ORIGIN.z > 0`, then takes moments about the
//! centre as `M + F × ORIGIN`; we apply the same normalisation, and since gaitlab's `origin_m`
//! points the other way (sensor relative to centre) we store `origin_m = −ORIGIN`, in metres.
//! For TYPE 3 (Kistler) ORIGIN holds the sensor offsets a, b and the surface height az0 < 0
//! (Kistler's manual; ezc3d's `extractData`): only az0's sign is normalised, a and b are kept,
//! and the sensor origin is the centre of the sensor plane, so `origin_m = (0, 0, −az0)`.
//!
//! Types: 2 (six components) as they are; 3 (Kistler eight channels fx12 fx34 fy14 fy23 fz1..fz4)
//! combined into six components with ezc3d's formulas (its CAL_MATRIX is ignored, as ezc3d
//! does; its FPCOPPOLY CoP correction is kept, in metres, for [`crate::forceplate::lab_wrench`]
//! to apply as ezc3d does); 4 (six raw channels) multiplied by
//! the 6 × 6 CAL_MATRIX stored column-major (element (i, j) at `j·dims[0] + i`, as ezc3d reads
//! it). TYPE 1 (CoP channels) and others are errors: they are not six-component data.
//!
//! Force sign. In the files we have from three vendors the loaded plate (z down) reads Fz < 0:
//! walking2.c3d (Vicon) has raw Fz = −948 N at t = 2.8 s, which ezc3d and OpenSim rotate into
//! +948 N *upward* in the lab (OpenSim's std_walking2_grfs.sto, f1_3). So C3D plate channels are
//! the plate's reaction on the subject, in plate axes, and ezc3d/OpenSim's "force" is the ground
//! reaction on the body. gaitlab's [`PlateChannels`] hold the force and moment the subject
//! applies **to the plate** (trial.rs), so all six components are negated on reading
//! ([`REACTION_SIGN`]) and on writing; [`crate::forceplate::lab_wrench`] then gives exactly
//! ezc3d's force and CoP, and its free moment (on the body, about lab up) equals OpenSim's
//! free-moment column for a Z-up file (tests/c3d_realdata.rs checks all three).
//!
//! Units. TYPE 2 channels say theirs in ANALOG:UNITS: force "N" (or blank), moments "Nmm",
//! "N.mm", "N·mm" (×0.001), "Nm", "N.m" (×1) or blank (N × POINT:UNITS, the convention ezc3d's
//! CoP maths assumes). TYPE 3 and 4 outputs are in N and N × POINT:UNITS by construction.

use super::C3dError;
use super::bytes::Bytes;
use super::reader::Layout;
use crate::frame::AxisMap;
use crate::trial::{ForcePlate, PlateChannels, PlateType, TimeBase};

/// File channel = REACTION_SIGN × gaitlab channel (and back): C3D plate channels are the
/// reaction of the plate on the subject, gaitlab's [`PlateChannels`] the action on the plate.
pub const REACTION_SIGN: f64 = -1.0;

/// N·m per unit of a moment channel, given the length unit of the file (m).
fn moment_unit_nm(unit: &str, length_unit_m: f64) -> Option<f64> {
    let u: String = unit
        .trim()
        .chars()
        .filter(|c| !matches!(c, ' ' | '.' | '*' | '·' | '-'))
        .collect();
    match u.to_ascii_lowercase().as_str() {
        "" => Some(length_unit_m),
        "nmm" => Some(1e-3),
        "nm" => Some(1.0),
        _ => None,
    }
}

fn force_unit_n(unit: &str) -> Option<f64> {
    match unit.trim().to_ascii_lowercase().as_str() {
        "" | "n" => Some(1.0),
        "kn" => Some(1e3),
        _ => None,
    }
}

/// Plate `i`'s twelve FPCOPPOLY coefficients (values 12·i … 12·i + 11, the order ezc3d reads
/// them), converted from a CoP in file length units (`unit_m` metres each) to one in metres:
/// a term of degree d in the CoP scales by `unit_m^(1−d)`. `Ok(None)` when the file has no
/// FPCOPPOLY, fewer values than this plate needs (nothing to apply), or all twelve zero; `Err`
/// names a non-finite value.
fn kistler_cop_polynomial(all: &[f64], i: usize, unit_m: f64) -> Result<Option<[f64; 12]>, String> {
    let Some(v) = all.get(12 * i..12 * i + 12) else {
        return Ok(None);
    };
    if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
        return Err(format!("{bad}"));
    }
    if v.iter().all(|&x| x == 0.0) {
        return Ok(None);
    }
    // Degrees of the terms of Δx (and, swapping x and y, Δy): P1 x³y⁴, P2 x³y², P3 x³, P4 xy⁴,
    // P5 xy², P6 x.
    const DEGREE: [i32; 6] = [7, 5, 3, 5, 3, 1];
    Ok(Some(std::array::from_fn(|k| {
        v[k] * unit_m.powi(1 - DEGREE[k % 6])
    })))
}

/// The plates of a file and the analog channels (0-based) they use.
pub fn extract(
    l: &Layout,
    b: &Bytes,
    analog: &mut [Vec<f64>],
    time: TimeBase,
    axes: &AxisMap,
) -> Result<(Vec<ForcePlate>, Vec<usize>), C3dError> {
    let p = &l.params;
    let at = |name: &str| p.get("FORCE_PLATFORM", name).map_or(0, |x| x.offset);
    let n = p
        .counts("FORCE_PLATFORM", "USED")
        .and_then(|v| v.first().copied())
        .unwrap_or(0)
        .max(0) as usize;
    if n == 0 {
        return Ok((Vec::new(), Vec::new()));
    }
    if n > 65535 {
        // Only a float-typed USED can say this; no plate arrays could hold it.
        return Err(b.err(
            at("USED"),
            "FORCE_PLATFORM:USED of at most 65535",
            format!("{n}"),
        ));
    }
    let need = |name: &str, per: usize| -> Result<Vec<f64>, C3dError> {
        let v = p.floats("FORCE_PLATFORM", name).unwrap_or_default();
        if v.len() < per * n {
            return Err(b.err(
                at(name),
                format!("{} values of FORCE_PLATFORM:{name} for {n} plates", per * n),
                format!("{}", v.len()),
            ));
        }
        Ok(v)
    };
    let types = need("TYPE", 1)?;
    let corners = need("CORNERS", 12)?;
    let origins = need("ORIGIN", 3)?;
    let channel_param = p.get("FORCE_PLATFORM", "CHANNEL").ok_or_else(|| {
        b.err(
            at("USED"),
            "a FORCE_PLATFORM:CHANNEL parameter",
            "no such parameter",
        )
    })?;
    let stride = channel_param.dims.first().copied().unwrap_or(1).max(1);
    let channel_ids = channel_param.ints(p.processor);
    let labels = p.strings("FORCE_PLATFORM", "LABELS").unwrap_or_default();
    let cal = p.get("FORCE_PLATFORM", "CAL_MATRIX");
    let cop_poly = p.floats("FORCE_PLATFORM", "FPCOPPOLY").unwrap_or_default();

    // How many plate channel slots name each analog channel. A plate whose channels no other
    // slot names takes its columns and turns them into its six components in place (no copy, no
    // fresh pages: half the reader's memory traffic on a plate file); a shared channel is copied.
    let mut uses = vec![0u32; analog.len()];
    for (i, t) in types.iter().take(n).enumerate() {
        let n_ch = match t.round() as i64 {
            3 => 8,
            _ => 6,
        };
        for k in 0..n_ch.min(stride) {
            if let Some(&id) = channel_ids.get(stride * i + k)
                && id >= 1
                && (id as usize) <= analog.len()
            {
                uses[id as usize - 1] += 1;
            }
        }
    }

    let mut plates = Vec::with_capacity(n);
    let mut used = Vec::new();
    for i in 0..n {
        let type_code = types[i].round() as i64;
        let (plate_type, n_ch) = match type_code {
            2 => (PlateType::SixComponent, 6),
            3 => (PlateType::Kistler8, 8),
            4 => (PlateType::Calibrated6, 6),
            _ => {
                return Err(b.err(
                    at("TYPE"),
                    format!("FORCE_PLATFORM:TYPE 2, 3 or 4 for plate {}", i + 1),
                    format!("type {type_code}"),
                ));
            }
        };
        if stride < n_ch || channel_ids.len() < stride * (i + 1) {
            return Err(b.err(
                at("CHANNEL"),
                format!("{n_ch} FORCE_PLATFORM:CHANNEL entries for plate {}", i + 1),
                format!("dimensions {:?}", channel_param.dims),
            ));
        }
        let mut ch = Vec::with_capacity(n_ch);
        for k in 0..n_ch {
            let id = channel_ids[stride * i + k];
            if id < 1 || id as usize > analog.len() {
                return Err(b.err(
                    at("CHANNEL"),
                    format!(
                        "analog channel numbers 1 to {} for plate {}",
                        analog.len(),
                        i + 1
                    ),
                    format!("{id}"),
                ));
            }
            ch.push(id as usize - 1);
        }
        used.extend_from_slice(&ch);

        let u = l.unit_m;
        let mut c = [[0.0; 3]; 4];
        for (k, corner) in c.iter_mut().enumerate() {
            let o = 12 * i + 3 * k;
            *corner = axes.to_lab([corners[o] * u, corners[o + 1] * u, corners[o + 2] * u]);
        }
        let mut org = [origins[3 * i], origins[3 * i + 1], origins[3 * i + 2]];
        let origin_m;
        let mut cop_polynomial = None;
        let len = analog[ch[0]].len();
        // The plate's columns, owned: taken when no other slot names them, else copied. Sample
        // `s` of the six components is written over sample `s` of the first six columns once
        // all of the sample's inputs have been read.
        let mut cols: Vec<Vec<f64>> = ch
            .iter()
            .map(|&c| {
                if uses[c] == 1 {
                    std::mem::take(&mut analog[c])
                } else {
                    analog[c].clone()
                }
            })
            .collect();
        // The file's channels are the plate's reaction on the subject; gaitlab keeps the
        // action on the plate (see the module docs), hence REACTION_SIGN.
        let put = |cols: &mut [Vec<f64>], s: usize, f: [f64; 3], m: [f64; 3]| {
            for (k, x) in [f[0], f[1], f[2], m[0], m[1], m[2]].into_iter().enumerate() {
                cols[k][s] = REACTION_SIGN * x;
            }
        };
        match plate_type {
            PlateType::Kistler8 => {
                cop_polynomial = kistler_cop_polynomial(&cop_poly, i, u).map_err(|found| {
                    b.err(
                        at("FPCOPPOLY"),
                        format!(
                            "12 finite FORCE_PLATFORM:FPCOPPOLY values for TYPE-3 plate {}",
                            i + 1
                        ),
                        found,
                    )
                })?;
                org[2] = -org[2].abs();
                origin_m = [0.0, 0.0, -org[2] * u];
                let (a, bb) = (org[0] * u, org[1] * u);
                // `s` indexes eight parallel channel columns at once; no single iterator fits.
                for s in 0..len {
                    let v: [f64; 8] = std::array::from_fn(|k| cols[k][s]);
                    let f = [v[0] + v[1], v[2] + v[3], v[4] + v[5] + v[6] + v[7]];
                    let m = [
                        bb * (v[4] + v[5] - v[6] - v[7]),
                        a * (v[5] + v[6] - v[4] - v[7]),
                        bb * (v[1] - v[0]) + a * (v[2] - v[3]),
                    ];
                    put(&mut cols, s, f, m);
                }
            }
            PlateType::SixComponent | PlateType::Calibrated6 => {
                if org[2] > 0.0 {
                    org = [-org[0], -org[1], -org[2]];
                }
                origin_m = [-org[0] * u, -org[1] * u, -org[2] * u];
                let (fu, mu) = if plate_type == PlateType::SixComponent {
                    let mut fu = [0.0; 3];
                    let mut mu = [0.0; 3];
                    for k in 0..3 {
                        let unit = &l.analog_units[ch[k]];
                        fu[k] = force_unit_n(unit).ok_or_else(|| {
                            b.err(
                                p.get("ANALOG", "UNITS").map_or(0, |x| x.offset),
                                format!("a force unit \"N\" for analog channel {}", ch[k] + 1),
                                format!("\"{unit}\""),
                            )
                        })?;
                        let unit = &l.analog_units[ch[k + 3]];
                        mu[k] = moment_unit_nm(unit, u).ok_or_else(|| {
                            b.err(
                                p.get("ANALOG", "UNITS").map_or(0, |x| x.offset),
                                format!(
                                    "a moment unit \"Nmm\" or \"Nm\" for analog channel {}",
                                    ch[k + 3] + 1
                                ),
                                format!("\"{unit}\""),
                            )
                        })?;
                    }
                    (fu, mu)
                } else {
                    ([1.0; 3], [u; 3])
                };
                let matrix = if plate_type == PlateType::Calibrated6 {
                    let cp = cal.ok_or_else(|| {
                        b.err(
                            at("TYPE"),
                            format!("a FORCE_PLATFORM:CAL_MATRIX for TYPE-4 plate {}", i + 1),
                            "none",
                        )
                    })?;
                    let d = &cp.dims;
                    let vals = cp.floats(p.processor);
                    let (r, cc) = (
                        d.first().copied().unwrap_or(0),
                        d.get(1).copied().unwrap_or(0),
                    );
                    if d.len() < 2 || r < 6 || cc < 6 || vals.len() < r * cc * (i + 1) {
                        return Err(b.err(
                            cp.offset,
                            format!("a 6 × 6 FORCE_PLATFORM:CAL_MATRIX for plate {}", i + 1),
                            format!("dimensions {d:?}"),
                        ));
                    }
                    let mut m = [[0.0; 6]; 6];
                    for (row, mrow) in m.iter_mut().enumerate() {
                        for (col, x) in mrow.iter_mut().enumerate() {
                            *x = vals[r * cc * i + col * r + row];
                        }
                    }
                    Some(m)
                } else {
                    None
                };
                if let Some(m) = &matrix {
                    // `s` indexes six parallel channel columns at once.
                    for s in 0..len {
                        let raw: [f64; 6] = std::array::from_fn(|k| cols[k][s]);
                        let v: [f64; 6] =
                            std::array::from_fn(|row| (0..6).map(|k| m[row][k] * raw[k]).sum());
                        put(
                            &mut cols,
                            s,
                            [v[0] * fu[0], v[1] * fu[1], v[2] * fu[2]],
                            [v[3] * mu[0], v[4] * mu[1], v[5] * mu[2]],
                        );
                    }
                } else {
                    // Six independent columns: scale each in place (the same two products per
                    // value as the matrix branch, so the same bits).
                    let factors = [fu[0], fu[1], fu[2], mu[0], mu[1], mu[2]];
                    for (col, unit) in cols.iter_mut().zip(factors) {
                        for x in col.iter_mut() {
                            *x = REACTION_SIGN * (*x * unit);
                        }
                    }
                }
            }
        }
        plates.push(ForcePlate {
            label: labels
                .get(i)
                .filter(|s| !s.is_empty())
                .cloned()
                .unwrap_or_else(|| format!("FP{}", i + 1)),
            time,
            plate_type,
            corners_m: c,
            origin_m,
            channels: {
                cols.truncate(6);
                let mut it = cols.into_iter();
                let mut next = || it.next().unwrap_or_default();
                PlateChannels {
                    fx_n: next(),
                    fy_n: next(),
                    fz_n: next(),
                    mx_nm: next(),
                    my_nm: next(),
                    mz_nm: next(),
                }
            },
            cop_polynomial,
        });
    }
    used.sort_unstable();
    used.dedup();
    Ok((plates, used))
}
