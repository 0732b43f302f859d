//! The gait.json value: what a designed (or fitted) gait is, and how it is checked on load.
//!
//! The patterns are stored **frozen** (`match_start = false`): α_0, α_1 and θ_s are the values
//! the re-matching controller settles on at the fixed point, so the stored controller is the
//! one a device runs and the one whose Poincaré Jacobian the spectrum describes.

use crate::biped::{BipedParams, Dynamics, RunOptions, Simulator};
use crate::control::{Controller, Coordination, SetPoint};
use serde::{Deserialize, Serialize};
use std::path::Path;

use super::metrics::GaitMetrics;

/// Version of the gait.json layout; bumped on any incompatible change.
pub const GAIT_FORMAT_VERSION: u32 = 1;

/// A periodic gait of the biped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gait {
    /// Layout version ([`GAIT_FORMAT_VERSION`]).
    pub format_version: u32,
    /// Model parameters the gait was found for.
    pub model: BipedParams,
    /// Coordination patterns (frozen: `match_start = false`) and gains.
    pub coordination: Coordination,
    /// Fixed point on S_AL: (x − z_U [m], y [m], ẋ [m/s], ẏ [m/s]).
    pub fixed_point: [f64; 4],
    /// ‖P(x*) − x*‖∞ with the stored controller.
    pub fixed_point_residual: f64,
    /// Eigenvalues of the Poincaré map's Jacobian as [re, im] pairs.
    pub eigenvalues: Vec<[f64; 2]>,
    /// Largest eigenvalue modulus.
    pub spectral_radius: f64,
    /// Design cost Σ∫u² dt / step length over one cycle [N² m s / m = N² s].
    pub cost: f64,
    /// Integration tolerance the gait was computed at (rtol = atol).
    pub tolerance: f64,
    /// Whether the physical contact checks were on (docs/MODEL.md, `RunOptions`).
    pub contact_checks: bool,
    /// Metrics of one cycle of the gait.
    #[serde(flatten)]
    pub metrics: GaitMetrics,
    /// How the gait was obtained (free-form: command, target, iterations, status).
    #[serde(default)]
    pub provenance: serde_json::Value,
    /// τ [s] of the set-point controller's nearest-point metric this gait is meant for (the
    /// design's `setpoint_metric_tau_s`; [`SetPoint::metric_tau_s`]); absent: ε·Kd/Kp.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub setpoint_metric_tau_s: Option<f64>,
}

/// Why a gait.json could not be used.
#[derive(Debug, thiserror::Error)]
pub enum GaitError {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: line {line}, column {column}: not a gait.json: {message}")]
    Parse {
        path: String,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{path}: field `{field}`: {message}")]
    Invalid {
        path: String,
        field: &'static str,
        message: String,
    },
}

impl Gait {
    /// Read and check a gait.json.
    pub fn load(path: &Path) -> Result<Gait, GaitError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| GaitError::Read {
            path: p.clone(),
            source,
        })?;
        Self::from_json(&text, &p)
    }

    /// Parse and check gait.json text; `path` names the source in errors.
    pub fn from_json(text: &str, path: &str) -> Result<Gait, GaitError> {
        let g: Gait = serde_json::from_str(text).map_err(|e| GaitError::Parse {
            path: path.to_string(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
        let bad = |field, message: String| GaitError::Invalid {
            path: path.to_string(),
            field,
            message,
        };
        if g.format_version != GAIT_FORMAT_VERSION {
            return Err(bad(
                "format_version",
                format!(
                    "expected {GAIT_FORMAT_VERSION}, found {} (written by another gaitlab version)",
                    g.format_version
                ),
            ));
        }
        g.model
            .validate()
            .map_err(|e| bad("model", e.to_string()))?;
        crate::control::check_metric_tau_s(g.setpoint_metric_tau_s)
            .map_err(|m| bad("setpoint_metric_tau_s", m))?;
        if !g.fixed_point.iter().all(|v| v.is_finite()) {
            return Err(bad("fixed_point", "expected four finite numbers".into()));
        }
        for (field, pat, rows) in [
            ("coordination.assisted", &g.coordination.assisted, 2),
            ("coordination.unassisted", &g.coordination.unassisted, 1),
        ] {
            if pat.coefficients.len() != rows {
                return Err(bad(
                    field,
                    format!(
                        "expected {rows} coefficient rows, found {}",
                        pat.coefficients.len()
                    ),
                ));
            }
            if pat
                .coefficients
                .iter()
                .any(|r| r.len() < 2 || r.iter().any(|v| !v.is_finite()))
            {
                return Err(bad(
                    field,
                    "expected rows of ≥ 2 finite coefficients".into(),
                ));
            }
            if !(pat.theta_end_rad - pat.theta_start_rad).is_finite()
                || pat.theta_end_rad == pat.theta_start_rad
            {
                return Err(bad(field, "θ_s and θ_f must be finite and differ".into()));
            }
        }
        Ok(g)
    }

    /// JSON text (pretty, trailing newline).
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("a gait serialises");
        s.push('\n');
        s
    }

    /// Run options the gait was computed with (2 steps, no samples, no perturbation).
    pub fn run_options(&self) -> RunOptions {
        RunOptions {
            tolerance: self.tolerance,
            contact_checks: self.contact_checks,
            ..RunOptions::default()
        }
    }

    /// The coordination controller of the gait.
    pub fn coordination_controller(&self) -> Controller {
        Controller::Coordination(self.coordination.clone())
    }

    /// The set-point controller of the gait (thesis §2.4.1): the coordination gait's own
    /// cycle recorded at 1 kHz as the nominal trajectory, same gains, the gait's
    /// `setpoint_metric_tau_s`; held at `rate_hz`, or continuous (`None`).
    /// `None` if the gait does not complete a cycle.
    pub fn setpoint_controller(&self, rate_hz: Option<f64>) -> Option<SetPoint> {
        let dy = Dynamics::new(self.model);
        let ctrl = self.coordination_controller();
        let opts = RunOptions {
            sample_period_s: 0.001,
            ..self.run_options()
        };
        let r = Simulator::new(&dy, &ctrl, opts).run(&self.fixed_point);
        if r.failure.is_some() {
            return None;
        }
        Some(self.setpoint_on(&r.samples, rate_hz))
    }

    /// The gait's set-point controller on a recorded nominal cycle `samples`: the
    /// coordination controller's gains and torque limit, the gait's `setpoint_metric_tau_s`.
    pub fn setpoint_on(&self, samples: &[crate::biped::Sample], rate_hz: Option<f64>) -> SetPoint {
        let mut sp = SetPoint::from_nominal(samples, self.coordination.gains, rate_hz);
        sp.torque_limit_nm = self.coordination.torque_limit_nm;
        sp.metric_tau_s = self.setpoint_metric_tau_s;
        sp
    }
}
