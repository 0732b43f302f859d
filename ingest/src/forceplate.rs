//! Force-plate maths: plate channels ⇄ the ground reaction wrench in the lab frame.
//!
//! A 6-component plate reports the force `f` and moment `m` the subject applies **to the
//! plate**, in plate axes, about the plate's sensor origin. gaitlab reports the **ground
//! reaction on the body** (`grf = −R·f`), the centre of pressure on the working surface and the
//! free moment about the lab vertical, all in the lab frame.
//!
//! Plate axes come from the corners in C3D order: x̂ ∥ c1 − c2, ŷ ∥ c2 − c3, ẑ = x̂ × ŷ. The
//! sensor origin is `o = centre + R·origin_m` (see [`ForcePlate::origin_m`]). With `r` the CoP
//! relative to `o` in plate axes, `r_z = −origin_z` (the surface plane) and the in-plane moment
//! about the CoP zero:
//!   r_x = (r_z·f_x − m_y) / f_z,   r_y = (m_x + r_z·f_y) / f_z,
//!   t_z = m_z − (r_x·f_y − r_y·f_x)     (the free moment on the plate, about ẑ).
//! For r_z = 0 this is the textbook CoP = (−M_y/F_z, M_x/F_z). A plate with a Kistler CoP
//! correction ([`ForcePlate::cop_polynomial`], C3D FPCOPPOLY) then has its CoP moved by
//! [`cop_correction_m`] before the free moment is taken about it. CoP and free moment are defined
//! only where the vertical load reaches the threshold (default
//! [`DEFAULT_FORCE_THRESHOLD_N`]); below it they are NaN, never a division blow-up.

use crate::trial::{ForcePlate, PlateChannels};

/// The default vertical-force threshold for contact and CoP, N.
pub const DEFAULT_FORCE_THRESHOLD_N: f64 = 20.0;

/// A plate's orientation and position in the lab frame, derived from its corners and origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlateFrame {
    /// Columns are the plate's x̂, ŷ, ẑ in lab coordinates: lab = rot · plate.
    pub rot: [[f64; 3]; 3],
    /// Centre of the working surface, lab frame, m.
    pub centre_m: [f64; 3],
    /// Sensor origin, lab frame, m.
    pub sensor_origin_m: [f64; 3],
    /// The surface plane's z in plate axes relative to the sensor origin (= −origin_z), m.
    pub surface_z_m: f64,
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}
fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = norm(a);
    [a[0] / n, a[1] / n, a[2] / n]
}

impl PlateFrame {
    /// The frame of a plate; `None` when the corners are degenerate (coincident or collinear).
    pub fn of(plate: &ForcePlate) -> Option<PlateFrame> {
        let c = plate.corners_m;
        let ex_raw = sub(c[0], c[1]);
        let ey_raw = sub(c[1], c[2]);
        if norm(ex_raw) < 1e-9 || norm(ey_raw) < 1e-9 {
            return None;
        }
        let ex = unit(ex_raw);
        // Re-orthogonalise ŷ against x̂ so slightly skewed surveyed corners still give a rotation.
        let d = ex[0] * ey_raw[0] + ex[1] * ey_raw[1] + ex[2] * ey_raw[2];
        let ey_o = sub(ey_raw, [d * ex[0], d * ex[1], d * ex[2]]);
        if norm(ey_o) < 1e-9 {
            return None;
        }
        let ey = unit(ey_o);
        let ez = cross(ex, ey);
        let rot = [
            [ex[0], ey[0], ez[0]],
            [ex[1], ey[1], ez[1]],
            [ex[2], ey[2], ez[2]],
        ];
        let mut centre = [0.0; 3];
        for corner in &c {
            for k in 0..3 {
                centre[k] += corner[k] / 4.0;
            }
        }
        let o = plate.origin_m;
        let ro = mul(&rot, o);
        Some(PlateFrame {
            rot,
            centre_m: centre,
            sensor_origin_m: [centre[0] + ro[0], centre[1] + ro[1], centre[2] + ro[2]],
            surface_z_m: -o[2],
        })
    }

    pub fn to_lab(&self, v: [f64; 3]) -> [f64; 3] {
        mul(&self.rot, v)
    }

    pub fn to_plate(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rot;
        [
            r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
            r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
            r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2],
        ]
    }
}

fn mul(r: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
        r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
        r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
    ]
}

/// The ground reaction wrench on the body at one sample, lab frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LabWrench {
    /// Ground reaction force on the body, N.
    pub grf_n: [f64; 3],
    /// Centre of pressure on the working surface, m; NaN below the threshold.
    pub cop_m: [f64; 3],
    /// Free moment on the body about the lab vertical (+y, right-hand rule), N·m; NaN below
    /// the threshold.
    pub free_moment_nm: f64,
}

/// Kistler's CoP correction (FPCOPPOLY, the definition ezc3d applies, following Kistler's
/// documentation: pyomeca/ezc3d `ForcePlatforms.cpp` and issue #253). With `(x, y)` the
/// uncorrected CoP relative to the surface centre in plate axes and `p` = P1…P12,
///   Δx = (P1·y⁴ + P2·y² + P3)·x³ + (P4·y⁴ + P5·y² + P6)·x,
///   Δy = (P7·x⁴ + P8·x² + P9)·y³ + (P10·x⁴ + P11·x² + P12)·y,
/// and the corrected CoP is `(x − Δx, y − Δy)`. Returns `(Δx, Δy)`; units follow `p` (gaitlab
/// stores them for metres, [`ForcePlate::cop_polynomial`]).
pub fn cop_correction_m(p: &[f64; 12], x: f64, y: f64) -> (f64, f64) {
    let (x2, y2) = (x * x, y * y);
    let (x4, y4) = (x2 * x2, y2 * y2);
    let dx = (p[0] * y4 + p[1] * y2 + p[2]) * x2 * x + (p[3] * y4 + p[4] * y2 + p[5]) * x;
    let dy = (p[6] * x4 + p[7] * x2 + p[8]) * y2 * y + (p[9] * x4 + p[10] * x2 + p[11]) * y;
    (dx, dy)
}

/// Lab-frame ground reaction wrench at every sample of a 6-component plate.
/// Returns `None` when the plate's corners are degenerate.
pub fn lab_wrench(plate: &ForcePlate, threshold_n: f64) -> Option<Vec<LabWrench>> {
    let frame = PlateFrame::of(plate)?;
    let ch = &plate.channels;
    let up_in_plate = frame.to_plate([0.0, 1.0, 0.0]);
    Some(
        (0..ch.len())
            .map(|i| {
                let f = [ch.fx_n[i], ch.fy_n[i], ch.fz_n[i]];
                let m = [ch.mx_nm[i], ch.my_nm[i], ch.mz_nm[i]];
                let f_lab = frame.to_lab(f);
                let grf = [-f_lab[0], -f_lab[1], -f_lab[2]];
                // Vertical load = downward force on the plate = upward GRF; NaN is unloaded.
                if grf[1].is_nan() || grf[1] < threshold_n {
                    return LabWrench {
                        grf_n: grf,
                        cop_m: [f64::NAN; 3],
                        free_moment_nm: f64::NAN,
                    };
                }
                let rz = frame.surface_z_m;
                let mut rx = (rz * f[0] - m[1]) / f[2];
                let mut ry = (m[0] + rz * f[1]) / f[2];
                if let Some(p) = &plate.cop_polynomial {
                    // The polynomial takes the CoP relative to the surface centre.
                    let o = plate.origin_m;
                    let (dx, dy) = cop_correction_m(p, rx + o[0], ry + o[1]);
                    rx -= dx;
                    ry -= dy;
                }
                let tz_plate = m[2] - (rx * f[1] - ry * f[0]);
                let r_lab = frame.to_lab([rx, ry, rz]);
                let o = frame.sensor_origin_m;
                // Torque on the plate is tz·ẑ; on the body it is minus that; project on lab up.
                let free = -tz_plate * up_in_plate[2];
                LabWrench {
                    grf_n: grf,
                    cop_m: [o[0] + r_lab[0], o[1] + r_lab[1], o[2] + r_lab[2]],
                    free_moment_nm: free,
                }
            })
            .collect(),
    )
}

/// The inverse of [`lab_wrench`]: the channels a plate reports for a given lab-frame ground
/// reaction (force on the body, CoP on the surface, free moment about the lab vertical).
/// Writers and the sample-data generator use it; the plate's ẑ must be vertical.
pub fn channels_from_lab(
    plate: &ForcePlate,
    grf_n: &[[f64; 3]],
    cop_m: &[[f64; 3]],
    free_moment_nm: &[f64],
) -> Option<PlateChannels> {
    let frame = PlateFrame::of(plate)?;
    let up_in_plate = frame.to_plate([0.0, 1.0, 0.0]);
    let o = frame.sensor_origin_m;
    let n = grf_n.len();
    let mut ch = PlateChannels {
        fx_n: Vec::with_capacity(n),
        fy_n: Vec::with_capacity(n),
        fz_n: Vec::with_capacity(n),
        mx_nm: Vec::with_capacity(n),
        my_nm: Vec::with_capacity(n),
        mz_nm: Vec::with_capacity(n),
    };
    for i in 0..n {
        let f = frame.to_plate([-grf_n[i][0], -grf_n[i][1], -grf_n[i][2]]);
        let r = frame.to_plate(sub(cop_m[i], o));
        // Moment on the plate about the CoP is purely normal: t·ẑ with t = −T_free·(ẑ·up).
        let t = -free_moment_nm[i] * up_in_plate[2];
        let rxf = cross(r, f);
        ch.fx_n.push(f[0]);
        ch.fy_n.push(f[1]);
        ch.fz_n.push(f[2]);
        ch.mx_nm.push(rxf[0]);
        ch.my_nm.push(rxf[1]);
        ch.mz_nm.push(t + rxf[2]);
    }
    Some(ch)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trial::{PlateType, TimeBase};

    /// A 0.5 m × 1.6 m treadmill plate centred at (0.8, 0, 0.25) with its z axis pointing down
    /// (as AMTI/Bertec plates are) and the sensor origin 40 mm below the surface.
    fn plate() -> ForcePlate {
        // Plate +x = lab +x, plate +y = lab +z (right) ⇒ plate z = x × y = lab −y (down).
        let (cx, cz, hx, hz) = (0.8, 0.25, 0.8, 0.25);
        ForcePlate {
            label: "belt".into(),
            time: TimeBase {
                rate_hz: 2000.0,
                first_time_s: 0.0,
            },
            plate_type: PlateType::SixComponent,
            corners_m: [
                [cx + hx, 0.0, cz + hz],
                [cx - hx, 0.0, cz + hz],
                [cx - hx, 0.0, cz - hz],
                [cx + hx, 0.0, cz - hz],
            ],
            origin_m: [0.0, 0.0, 0.04],
            cop_polynomial: None,
            channels: PlateChannels::default(),
        }
    }

    #[test]
    fn hand_derived_cop_and_free_moment() {
        // 700 N straight down on the plate at lab (1.0, 0, 0.3) plus a 100 N forward shear.
        // Plate axes: x = lab x, y = lab z, z = lab −y; sensor origin at lab (0.8, −0.04, 0.25).
        // Force on plate in plate axes: lab (−100, −700, 0)… the body pushes the plate
        // backward and down: f = (−100, 0, 700). r = CoP − o in plate axes = (0.2, 0.05, −0.04).
        let mut p = plate();
        let f = [-100.0, 0.0, 700.0];
        let r = [0.2, 0.05, -0.04];
        let m = cross(r, f); // free moment zero
        p.channels = PlateChannels {
            fx_n: vec![f[0]],
            fy_n: vec![f[1]],
            fz_n: vec![f[2]],
            mx_nm: vec![m[0]],
            my_nm: vec![m[1]],
            mz_nm: vec![m[2] + 3.0],
        };
        let w = lab_wrench(&p, DEFAULT_FORCE_THRESHOLD_N).unwrap()[0];
        assert!((w.grf_n[0] - 100.0).abs() < 1e-12 && (w.grf_n[1] - 700.0).abs() < 1e-12);
        assert!((w.cop_m[0] - 1.0).abs() < 1e-12, "{:?}", w.cop_m);
        assert!(w.cop_m[1].abs() < 1e-12 && (w.cop_m[2] - 0.3).abs() < 1e-12);
        // +3 N·m about plate z (down) on the plate = +3 about lab up on the body.
        assert!((w.free_moment_nm - 3.0).abs() < 1e-12);
    }

    #[test]
    fn inverse_round_trips_and_unloaded_is_nan() {
        let mut p = plate();
        let grf = vec![[30.0, 650.0, -12.0], [0.0, 5.0, 0.0]];
        let cop = vec![[0.4, 0.0, 0.1], [1.0, 0.0, 0.2]];
        let tz = vec![-1.5, 0.0];
        p.channels = channels_from_lab(&p, &grf, &cop, &tz).unwrap();
        let w = lab_wrench(&p, 20.0).unwrap();
        for k in 0..3 {
            assert!((w[0].grf_n[k] - grf[0][k]).abs() < 1e-10);
            assert!((w[0].cop_m[k] - cop[0][k]).abs() < 1e-12);
        }
        assert!((w[0].free_moment_nm - tz[0]).abs() < 1e-10);
        assert!(w[1].cop_m[0].is_nan() && w[1].free_moment_nm.is_nan());
    }

    #[test]
    fn kistler_cop_polynomial_by_hand() {
        // The plate and load of `hand_derived_cop_and_free_moment`: uncorrected CoP 0.2 m along
        // plate x and 0.05 m along plate y from the surface centre, free moment 3 N·m.
        let mut p = plate();
        let f = [-100.0, 0.0, 700.0];
        let r = [0.2, 0.05, -0.04];
        let m = cross(r, f);
        p.channels = PlateChannels {
            fx_n: vec![f[0]],
            fy_n: vec![f[1]],
            fz_n: vec![f[2]],
            mx_nm: vec![m[0]],
            my_nm: vec![m[1]],
            mz_nm: vec![m[2] + 3.0],
        };
        // P3 = 2 m⁻², P6 = 0.01, P8 = 1 m⁻², P12 = −0.02:
        //   Δx = P3·x³ + P6·x = 2·0.008 + 0.002 = 0.018 m,
        //   Δy = P8·x²·y³ + P12·y = 0.04·1.25e-4 − 0.001 = −0.000995 m,
        // so the CoP moves to plate (0.182, 0.050995) = lab (0.982, 0, 0.300995).
        let mut poly = [0.0; 12];
        (poly[2], poly[5], poly[7], poly[11]) = (2.0, 0.01, 1.0, -0.02);
        let (dx, dy) = cop_correction_m(&poly, 0.2, 0.05);
        assert!(
            (dx - 0.018).abs() < 1e-15 && (dy + 0.000995).abs() < 1e-15,
            "{dx} {dy}"
        );
        p.cop_polynomial = Some(poly);
        let w = lab_wrench(&p, DEFAULT_FORCE_THRESHOLD_N).unwrap()[0];
        assert!((w.cop_m[0] - 0.982).abs() < 1e-12, "{:?}", w.cop_m);
        assert!((w.cop_m[2] - 0.300995).abs() < 1e-12, "{:?}", w.cop_m);
        // Free moment about the corrected CoP: m_z = 3 + (r × f)_z = 3 + 5 = 8 N·m on the plate
        // about ẑ; minus (r' × f)_z = 100 · 0.050995 gives 2.9005, which is +2.9005 about lab up
        // on the body (ẑ points down).
        assert!(
            (w.free_moment_nm - 2.9005).abs() < 1e-12,
            "{}",
            w.free_moment_nm
        );
        // The force is untouched.
        assert!((w.grf_n[1] - 700.0).abs() < 1e-12);
    }

    #[test]
    fn degenerate_corners_give_none() {
        let mut p = plate();
        p.corners_m = [[0.0; 3]; 4];
        assert!(PlateFrame::of(&p).is_none());
    }
}
