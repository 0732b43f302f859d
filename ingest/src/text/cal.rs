//! Motion Analysis force-plate calibration files (`forcepla.cal`, written by EVaRT/Cortex).
//!
//! The file lists the plates one after the other, each as (whitespace separated numbers, one
//! group per line; the layout BTK's `btkCALForcePlateFileIO.cpp` reads):
//!
//! 1. the plate number, 1, 2, … in order;
//! 2. three numbers: a scale (not used, as BTK does not use it), the plate's extent along its
//!    own x axis and along its own y axis, in cm;
//! 3. six lines of six numbers: the calibration matrix, row `i` giving output `i`
//!    (Fx Fy Fz in N, Mx My Mz in N·m) per unit of raw channel `j` — gaitlab reads 6 × 6
//!    matrices only (C3D type 4; BTK also knows 6 × 8 and 12-channel plates);
//! 4. the true origin (the sensor origin relative to the centre of the working surface, in the
//!    plate's axes), cm;
//! 5. the centre of the working surface in the lab (file) frame, cm;
//! 6. three lines of three numbers: the orientation. BTK reads them into a column-major 3 × 3
//!    matrix `R` (so line `k` is column `k`, the lab-frame direction of the plate's axis `k`)
//!    and places the plate with `lab = R·plate + centre`.
//!
//! The working surface is the rectangle `(±x/2, ±y/2, 0)` in plate axes; its corners in C3D
//! order (corner 1 in the +x +y quadrant, then −x +y, −x −y, +x −y) are mapped with `R` and the
//! centre, exactly as BTK builds FORCE_PLATFORM:CORNERS from a CAL file, then into the gaitlab
//! lab frame through the session's axes. BTK writes the C3D ORIGIN as −10 × the CAL origin (mm:
//! the surface centre relative to the sensor, as the C3D manual defines it); gaitlab's
//! [`ForcePlate::origin_m`](crate::trial::ForcePlate::origin_m) is the sensor relative to the
//! centre, i.e. the CAL origin itself, in metres.

use super::{TextError, read_text};
use crate::frame::AxisMap;
use std::path::Path;

/// One plate of a CAL file, as the file gives it (file frame, cm).
#[derive(Clone, Debug, PartialEq)]
pub struct CalPlate {
    /// The plate number the file gives (1-based).
    pub number: u32,
    /// The 1-based line of the plate number, for error messages.
    pub line: usize,
    /// The unused scale, then the extents along the plate's x and y axes, cm.
    pub dimensions_cm: [f64; 3],
    /// Output `i` (Fx Fy Fz N, Mx My Mz N·m) per unit of raw channel `j`: `matrix[i][j]`.
    pub matrix: [[f64; 6]; 6],
    /// The sensor origin relative to the centre of the working surface, plate axes, cm.
    pub origin_cm: [f64; 3],
    /// The centre of the working surface in the file's lab frame, cm.
    pub centre_cm: [f64; 3],
    /// Plate-to-file rotation: column `k` (the file's line `k` of the block) is the file-frame
    /// direction of plate axis `k`.
    pub rotation: [[f64; 3]; 3],
}

impl CalPlate {
    /// The four corners of the working surface in the gaitlab lab frame, metres, C3D order.
    pub fn corners_m(&self, axes: &AxisMap) -> [[f64; 3]; 4] {
        let (hx, hy) = (self.dimensions_cm[1] / 2.0, self.dimensions_cm[2] / 2.0);
        let local = [[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]];
        local.map(|[x, y]| {
            let r = &self.rotation;
            let file_cm: [f64; 3] =
                std::array::from_fn(|k| r[k][0] * x + r[k][1] * y + self.centre_cm[k]);
            // cm → m; the file frame's axes into the lab's.
            axes.to_lab(file_cm.map(|v| v / 100.0))
        })
    }

    /// The sensor origin relative to the surface centre, plate axes, metres.
    pub fn origin_m(&self) -> [f64; 3] {
        self.origin_cm.map(|v| v / 100.0)
    }
}

/// Reads a CAL file: its plates in file order.
pub fn read(path: &Path) -> Result<Vec<CalPlate>, TextError> {
    let text = read_text(path)?;
    parse(path, &text)
}

/// Parses CAL text; `path` is used in error messages only.
pub fn parse(path: &Path, text: &str) -> Result<Vec<CalPlate>, TextError> {
    // Non-blank lines with their 1-based line numbers.
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty())
        .peekable();
    let last_line = text.lines().count();
    let mut plates = Vec::new();
    while lines.peek().is_some() {
        let want = plates.len() as u32 + 1;
        let what = |item: &str| format!("plate {want}'s {item}");
        let (line, number) = numbers(path, &mut lines, 1, &what("number"), last_line)?;
        if number[0] != want as f64 {
            let found = number[0];
            let message = if plates.is_empty() {
                format!("expected the first plate's number 1, found {found} (not a CAL file?)")
            } else {
                format!(
                    "expected plate number {want} (plates are numbered 1, 2, … in order), found {found}"
                )
            };
            return Err(TextError::syntax(path, line, message));
        }
        let (_, d) = numbers(
            path,
            &mut lines,
            3,
            &what("scale and x, y extents (cm)"),
            last_line,
        )?;
        if d[1] <= 0.0 || d[2] <= 0.0 {
            return Err(TextError::syntax(
                path,
                line + 1,
                format!(
                    "plate {want}'s extents must be positive (cm), found {} and {}",
                    d[1], d[2]
                ),
            ));
        }
        let mut matrix = [[0.0; 6]; 6];
        for (i, row) in matrix.iter_mut().enumerate() {
            let (_, v) = numbers(
                path,
                &mut lines,
                6,
                &what(&format!(
                    "calibration matrix row {} of 6 (gaitlab reads 6 × 6 matrices)",
                    i + 1
                )),
                last_line,
            )?;
            row.copy_from_slice(&v);
        }
        let (_, o) = numbers(path, &mut lines, 3, &what("true origin (cm)"), last_line)?;
        let (_, c) = numbers(
            path,
            &mut lines,
            3,
            &what("centre in the lab (cm)"),
            last_line,
        )?;
        let mut rotation = [[0.0; 3]; 3];
        for k in 0..3 {
            let (rl, v) = numbers(
                path,
                &mut lines,
                3,
                &what(&format!("orientation line {} of 3", k + 1)),
                last_line,
            )?;
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if (n - 1.0).abs() > 1e-3 {
                return Err(TextError::syntax(
                    path,
                    rl,
                    format!(
                        "plate {want}'s orientation line {} must be a unit vector, found length {n}",
                        k + 1
                    ),
                ));
            }
            for (row, x) in rotation.iter_mut().zip(v) {
                row[k] = x;
            }
        }
        plates.push(CalPlate {
            number: want,
            line,
            dimensions_cm: [d[0], d[1], d[2]],
            matrix,
            origin_cm: [o[0], o[1], o[2]],
            centre_cm: [c[0], c[1], c[2]],
            rotation,
        });
    }
    if plates.is_empty() {
        return Err(TextError::Truncated {
            path: path.to_path_buf(),
            line: last_line + 1,
            expected: "at least one plate (a plate number, then its dimensions, matrix, origin, centre and orientation)".into(),
        });
    }
    Ok(plates)
}

/// The next non-blank line as exactly `n` finite numbers.
fn numbers<'a>(
    path: &Path,
    lines: &mut impl Iterator<Item = (usize, &'a str)>,
    n: usize,
    what: &str,
    last_line: usize,
) -> Result<(usize, Vec<f64>), TextError> {
    let Some((line, text)) = lines.next() else {
        return Err(TextError::Truncated {
            path: path.to_path_buf(),
            line: last_line + 1,
            expected: what.to_string(),
        });
    };
    let fields: Vec<&str> = text.split_whitespace().collect();
    if fields.len() != n {
        return Err(TextError::syntax(
            path,
            line,
            format!(
                "expected {what}: {n} number{}, found {} fields",
                if n == 1 { "" } else { "s" },
                fields.len()
            ),
        ));
    }
    let mut out = Vec::with_capacity(n);
    for (k, f) in fields.iter().enumerate() {
        match f.parse::<f64>() {
            Ok(v) if v.is_finite() => out.push(v),
            _ => {
                return Err(TextError::NonNumeric {
                    path: path.to_path_buf(),
                    line,
                    column: format!("{what}, value {}", k + 1),
                    value: f.to_string(),
                });
            }
        }
    }
    Ok((line, out))
}

#[cfg(test)]
mod tests {
    use super::*;

    const ONE: &str = "1\n25 60 90\n1 0 0 0 0 0\n0 1 0 0 0 0\n0 0 1 0 0 0\n0 0 0 1 0 0\n0 0 0 0 1 0\n0 0 0 0 0 1\n0.1 0.2 5\n10 20 0\n0 -1 0\n-1 0 0\n0 0 -1\n";

    #[test]
    fn corners_follow_btk_construction() {
        let p = parse(Path::new("f.cal"), ONE).unwrap();
        assert_eq!(p.len(), 1);
        let c = p[0].corners_m(&AxisMap::IDENTITY);
        // Corner 1 = R·(30, 45, 0) + (10, 20, 0) cm = (−45 + 10, −30 + 20, 0) cm.
        assert!((c[0][0] + 0.35).abs() < 1e-12 && (c[0][1] + 0.10).abs() < 1e-12);
        // Corner 3 = R·(−30, −45, 0) + centre = (55, 50, 0) cm.
        assert!((c[2][0] - 0.55).abs() < 1e-12 && (c[2][1] - 0.50).abs() < 1e-12);
        assert_eq!(p[0].origin_m(), [0.001, 0.002, 0.05]);
    }

    #[test]
    fn bad_cal_input_names_the_line() {
        let f = Path::new("f.cal");
        // Truncated after the matrix.
        let cut: String = ONE.lines().take(8).map(|l| format!("{l}\n")).collect();
        let e = parse(f, &cut).unwrap_err();
        assert!(matches!(e, TextError::Truncated { line: 9, .. }), "{e}");
        assert!(e.to_string().contains("true origin"), "{e}");
        // A 5-wide matrix row.
        let bad = ONE.replace("0 0 1 0 0 0\n", "0 0 1 0 0\n");
        let e = parse(f, &bad).unwrap_err();
        assert!(matches!(e, TextError::Syntax { line: 5, .. }), "{e}");
        // Non-numeric.
        let bad = ONE.replace("10 20 0", "10 x 0");
        let e = parse(f, &bad).unwrap_err();
        assert!(matches!(e, TextError::NonNumeric { line: 10, .. }), "{e}");
        // Wrong plate number.
        let two = format!("{ONE}3\n");
        let e = parse(f, &two).unwrap_err();
        assert!(matches!(e, TextError::Syntax { line: 14, .. }), "{e}");
        // Empty.
        assert!(matches!(parse(f, "\n\n"), Err(TextError::Truncated { .. })));
    }
}
