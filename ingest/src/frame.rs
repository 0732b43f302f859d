//! The gaitlab lab frame and the mapping of a file's axes into it.
//!
//! Inside gaitlab every vector is in one right-handed lab frame:
//! **x forward** (the walking direction, i.e. against the belt's motion), **y up**, **z to the
//! subject's right**. The sagittal plane is x–y; a positive rotation about +z turns +x towards
//! +y (right-hand rule). Files use their own frames (C3D labs are usually Z up; OpenSim is
//! already Y up, X forward); a session's `lab.axes` says, for each gaitlab axis, which signed
//! file axis it is, e.g. `x = "+X", y = "+Z", z = "-Y"`.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// One signed file axis, written `+X`, `-Y`, `Z` (sign optional, `+` assumed).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct SignedAxis {
    /// 0, 1, 2 for the file's X, Y, Z.
    pub index: usize,
    /// +1.0 or −1.0.
    pub sign: f64,
}

impl FromStr for SignedAxis {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        let (sign, rest) = match t.as_bytes().first() {
            Some(b'+') => (1.0, &t[1..]),
            Some(b'-') => (-1.0, &t[1..]),
            _ => (1.0, t),
        };
        let index = match rest.to_ascii_uppercase().as_str() {
            "X" => 0,
            "Y" => 1,
            "Z" => 2,
            _ => {
                return Err(format!(
                    "expected a signed file axis like \"+X\", \"-Y\" or \"Z\", found \"{s}\""
                ));
            }
        };
        Ok(SignedAxis { index, sign })
    }
}

impl TryFrom<String> for SignedAxis {
    type Error = String;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<SignedAxis> for String {
    fn from(a: SignedAxis) -> String {
        a.to_string()
    }
}

impl fmt::Display for SignedAxis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = if self.sign < 0.0 { '-' } else { '+' };
        write!(f, "{s}{}", ["X", "Y", "Z"][self.index])
    }
}

/// Which signed file axis each gaitlab axis (x forward, y up, z right) is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisMap {
    pub x: SignedAxis,
    pub y: SignedAxis,
    pub z: SignedAxis,
}

impl AxisMap {
    /// The file frame already is gaitlab's (OpenSim: X forward, Y up, Z right).
    pub const IDENTITY: AxisMap = AxisMap {
        x: SignedAxis {
            index: 0,
            sign: 1.0,
        },
        y: SignedAxis {
            index: 1,
            sign: 1.0,
        },
        z: SignedAxis {
            index: 2,
            sign: 1.0,
        },
    };

    /// Checks the map is a proper rotation: each file axis used once and right-handed
    /// (a mirror would flip every moment and the sign of θ).
    pub fn validate(&self) -> Result<(), String> {
        let idx = [self.x.index, self.y.index, self.z.index];
        if idx[0] == idx[1] || idx[1] == idx[2] || idx[0] == idx[2] {
            return Err(format!(
                "each file axis must be used once, found x = {}, y = {}, z = {}",
                self.x, self.y, self.z
            ));
        }
        if (self.rotation_det() - 1.0).abs() > 1e-12 {
            return Err(format!(
                "x = {}, y = {}, z = {} is a mirror image (left-handed); flip the sign of one axis",
                self.x, self.y, self.z
            ));
        }
        Ok(())
    }

    /// The 3×3 matrix R with lab = R · file (rows are gaitlab axes).
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        let mut r = [[0.0; 3]; 3];
        for (row, a) in [self.x, self.y, self.z].iter().enumerate() {
            r[row][a.index] = a.sign;
        }
        r
    }

    fn rotation_det(&self) -> f64 {
        let m = self.matrix();
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    }

    /// A file-frame vector in the lab frame.
    pub fn to_lab(&self, v: [f64; 3]) -> [f64; 3] {
        [
            self.x.sign * v[self.x.index],
            self.y.sign * v[self.y.index],
            self.z.sign * v[self.z.index],
        ]
    }

    /// A lab-frame vector in the file frame (the inverse rotation, used by writers).
    pub fn to_file(&self, v: [f64; 3]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (lab_i, a) in [self.x, self.y, self.z].iter().enumerate() {
            out[a.index] = a.sign * v[lab_i];
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(x: &str, y: &str, z: &str) -> AxisMap {
        AxisMap {
            x: x.parse().unwrap(),
            y: y.parse().unwrap(),
            z: z.parse().unwrap(),
        }
    }

    #[test]
    fn z_up_lab_maps_and_inverts() {
        // A typical C3D lab: X forward, Y left, Z up.
        let m = map("+X", "+Z", "-Y");
        m.validate().unwrap();
        let file = [1.0, 2.0, 3.0];
        assert_eq!(m.to_lab(file), [1.0, 3.0, -2.0]);
        assert_eq!(m.to_file(m.to_lab(file)), file);
    }

    #[test]
    fn mirror_and_repeats_are_rejected() {
        assert!(
            map("+X", "+Z", "+Y")
                .validate()
                .unwrap_err()
                .contains("mirror")
        );
        assert!(
            map("+X", "+X", "+Y")
                .validate()
                .unwrap_err()
                .contains("once")
        );
        assert!("W".parse::<SignedAxis>().is_err());
    }
}
