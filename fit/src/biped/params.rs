//! Immutable parameters of the thesis biped (Table 1, "Model" column, SI units) and their TOML
//! form. Mass distribution: every link is a uniform rod (COM at mid-length, J = m l²/12), which
//! is what Table 1's inertias are (4·0.5²/12 = 0.0833, 8·1²/12 = 0.667), and what makes the
//! two-link ↔ SLIP change of representation at a straight knee exact (docs/MODEL.md).

use serde::{Deserialize, Serialize};

/// How a swing foot lands (docs/MODEL.md, "Touchdown").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TouchdownModel {
    /// The thesis's inelastic impact (§2.1.1, eqs. 9–13): the foot is pinned in both
    /// directions, so a straight leg loses the whole hip velocity along it.
    #[default]
    Rigid,
    /// A massless, compliant toe (the classic SLIP): only the foot's velocity across the leg
    /// is stopped (the leg's rotation jumps); along the leg the spring takes the motion up, so
    /// the new spring starts compressing at the hip's speed along it. The modelling
    /// alternative docs/RESULTS.md measures.
    Compliant,
}

/// Model parameters. Read once, shared by every run (`&BipedParams`); never mutated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BipedParams {
    /// Hip point mass M [kg].
    pub hip_mass_kg: f64,
    /// Assisted thigh mass [kg].
    pub thigh_mass_kg: f64,
    /// Assisted shank mass [kg].
    pub shank_mass_kg: f64,
    /// Assisted thigh length [m].
    pub thigh_length_m: f64,
    /// Assisted shank length [m].
    pub shank_length_m: f64,
    /// Assisted thigh inertia about its COM [kg m²].
    pub thigh_inertia_kg_m2: f64,
    /// Assisted shank inertia about its COM [kg m²].
    pub shank_inertia_kg_m2: f64,
    /// Thigh COM distance from the hip [m].
    pub thigh_com_m: f64,
    /// Shank COM distance from the knee [m].
    pub shank_com_m: f64,
    /// SLIP leg mass (unassisted leg; assisted leg in stance) [kg].
    pub slip_mass_kg: f64,
    /// SLIP leg inertia about its COM [kg m²].
    pub slip_inertia_kg_m2: f64,
    /// SLIP leg COM distance from the hip, fixed while the spring compresses [m].
    pub slip_com_m: f64,
    /// SLIP stiffness k [N/m].
    pub stiffness_n_m: f64,
    /// SLIP natural length l0 [m]; also the rigid length of a swinging SLIP leg.
    pub rest_length_m: f64,
    /// Gravity [m/s²].
    pub gravity_m_s2: f64,
    /// Coulomb friction coefficient at the toes.
    pub friction_mu: f64,
    /// A hip below this height is a fall [m].
    pub fall_height_m: f64,
    /// Normal force below which a toe counts as unloaded for the friction check [N] (the
    /// lab's contact threshold).
    pub contact_threshold_n: f64,
    /// How a swing foot lands (default: the thesis's rigid impact).
    pub touchdown: TouchdownModel,
}

impl Default for BipedParams {
    fn default() -> Self {
        Self {
            hip_mass_kg: 64.0,
            thigh_mass_kg: 4.0,
            shank_mass_kg: 4.0,
            thigh_length_m: 0.5,
            shank_length_m: 0.5,
            thigh_inertia_kg_m2: 4.0 * 0.25 / 12.0,
            shank_inertia_kg_m2: 4.0 * 0.25 / 12.0,
            thigh_com_m: 0.25,
            shank_com_m: 0.25,
            slip_mass_kg: 8.0,
            slip_inertia_kg_m2: 8.0 / 12.0,
            slip_com_m: 0.5,
            stiffness_n_m: 20_000.0,
            rest_length_m: 1.0,
            gravity_m_s2: 9.81,
            friction_mu: 0.8,
            fall_height_m: 0.6,
            contact_threshold_n: 20.0,
            touchdown: TouchdownModel::Rigid,
        }
    }
}

/// A parameter file that could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    /// TOML syntax or unknown field.
    #[error("model TOML: {0}")]
    Toml(#[from] toml::de::Error),
    /// A value outside its physical range.
    #[error("model parameter {name} = {value} is not valid: {why}")]
    Invalid {
        /// field
        name: &'static str,
        /// value
        value: f64,
        /// reason
        why: &'static str,
    },
}

impl BipedParams {
    /// Parse a TOML table (every field optional; missing ones take Table 1's values).
    pub fn from_toml(text: &str) -> Result<Self, ParamsError> {
        let p: Self = toml::from_str(text)?;
        p.validate()?;
        Ok(p)
    }

    /// Total mass [kg].
    pub fn total_mass(&self) -> f64 {
        self.hip_mass_kg + self.thigh_mass_kg + self.shank_mass_kg + self.slip_mass_kg
    }

    /// Body weight [N].
    pub fn body_weight(&self) -> f64 {
        self.total_mass() * self.gravity_m_s2
    }

    /// These parameters with the SLIP leg's mass, COM (from the hip) and inertia about its COM
    /// set to the straight two-link leg's (parallel-axis theorem), which makes the swap exact
    /// ([`Self::swap_is_exact`]).
    pub fn with_slip_as_straight_leg(self) -> Self {
        let (mt, ms) = (self.thigh_mass_kg, self.shank_mass_kg);
        let (lt, ct, cs) = (self.thigh_length_m, self.thigh_com_m, self.shank_com_m);
        let m = mt + ms;
        let c = (mt * ct + ms * (lt + cs)) / m;
        Self {
            slip_mass_kg: m,
            slip_com_m: c,
            slip_inertia_kg_m2: self.thigh_inertia_kg_m2
                + mt * (c - ct).powi(2)
                + self.shank_inertia_kg_m2
                + ms * (lt + cs - c).powi(2),
            ..self
        }
    }

    /// Whether the straight two-link leg has exactly the SLIP leg's mass distribution (same
    /// mass, COM and inertia about the hip), which makes the AL change of representation
    /// energy-conserving.
    pub fn swap_is_exact(&self, tol: f64) -> bool {
        let (m1, m2) = (self.thigh_mass_kg, self.shank_mass_kg);
        let (l1, c1, c2) = (self.thigh_length_m, self.thigh_com_m, self.shank_com_m);
        let mass = m1 + m2;
        let first = m1 * c1 + m2 * (l1 + c2);
        let second = self.thigh_inertia_kg_m2
            + m1 * c1 * c1
            + self.shank_inertia_kg_m2
            + m2 * (l1 + c2) * (l1 + c2);
        let ms = self.slip_mass_kg;
        let cs = self.slip_com_m;
        (mass - ms).abs() <= tol * ms
            && (first - ms * cs).abs() <= tol * ms * cs
            && (second - (self.slip_inertia_kg_m2 + ms * cs * cs)).abs() <= tol * second
            && (l1 + self.shank_length_m - self.rest_length_m).abs() <= tol
    }

    /// Check physical ranges.
    pub fn validate(&self) -> Result<(), ParamsError> {
        let pos: [(&'static str, f64); 14] = [
            ("contact_threshold_n", self.contact_threshold_n),
            ("hip_mass_kg", self.hip_mass_kg),
            ("thigh_mass_kg", self.thigh_mass_kg),
            ("shank_mass_kg", self.shank_mass_kg),
            ("thigh_length_m", self.thigh_length_m),
            ("shank_length_m", self.shank_length_m),
            ("thigh_inertia_kg_m2", self.thigh_inertia_kg_m2),
            ("shank_inertia_kg_m2", self.shank_inertia_kg_m2),
            ("slip_mass_kg", self.slip_mass_kg),
            ("slip_inertia_kg_m2", self.slip_inertia_kg_m2),
            ("stiffness_n_m", self.stiffness_n_m),
            ("rest_length_m", self.rest_length_m),
            ("gravity_m_s2", self.gravity_m_s2),
            ("friction_mu", self.friction_mu),
        ];
        for (name, value) in pos {
            if !(value.is_finite() && value > 0.0) {
                return Err(ParamsError::Invalid {
                    name,
                    value,
                    why: "must be finite and > 0",
                });
            }
        }
        for (name, value, max) in [
            ("thigh_com_m", self.thigh_com_m, self.thigh_length_m),
            ("shank_com_m", self.shank_com_m, self.shank_length_m),
            ("slip_com_m", self.slip_com_m, self.rest_length_m),
            ("fall_height_m", self.fall_height_m, self.rest_length_m),
        ] {
            if !(value.is_finite() && value >= 0.0 && value < max) {
                return Err(ParamsError::Invalid {
                    name,
                    value,
                    why: "must lie in [0, length of its link)",
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_table1_and_make_the_swap_exact() {
        let p = BipedParams::default();
        assert_eq!(p.total_mass(), 80.0);
        // Table 1 rounds the uniform-rod inertias to 0.083 and 0.667
        assert!((p.thigh_inertia_kg_m2 - 0.083).abs() < 5e-4);
        assert!((p.slip_inertia_kg_m2 - 0.667).abs() < 5e-4);
        assert!(p.swap_is_exact(1e-14));
    }

    #[test]
    fn toml_overrides_and_rejects_bad_values() {
        let p = BipedParams::from_toml("stiffness_n_m = 20500.0\nrest_length_m = 1.04").unwrap();
        assert_eq!(p.stiffness_n_m, 20500.0);
        assert_eq!(p.hip_mass_kg, 64.0);
        assert!(BipedParams::from_toml("stiffness_n_m = -1.0").is_err());
        assert!(BipedParams::from_toml("stifness = 1.0").is_err());
    }

    #[test]
    fn shipped_table1_file_is_the_default() {
        let text = include_str!("../../models/thesis_table1.toml");
        assert_eq!(
            BipedParams::from_toml(text).unwrap(),
            BipedParams::default()
        );
    }
}
