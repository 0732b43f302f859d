//! The library side of `gaitlab simulate`: a simulation specification read from TOML (model
//! parameters, controller, run options, start state on S_AL), the run itself, and the
//! per-sample and per-step rows as plain structs for the CLI to write.

use crate::biped::{BipedParams, Dynamics, ParamsError, RunOptions, RunResult, Simulator};
use crate::control::{Controller, Coordination};
use serde::{Deserialize, Serialize};

/// Which controller to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ControllerSpec {
    /// Zero torque.
    Passive,
    /// Interlimb coordination with the given patterns.
    Coordination(Coordination),
    /// The reference coordination gait (`Coordination::reference`).
    Reference,
}

/// Everything one simulation needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// Model parameters (missing fields: Table 1).
    #[serde(default)]
    pub model: BipedParams,
    /// Controller.
    #[serde(default = "default_controller")]
    pub controller: ControllerSpec,
    /// Run options.
    #[serde(default)]
    pub run: RunOptions,
    /// Start on S_AL: (x − z_U [m], y [m], ẋ [m/s], ẏ [m/s]).
    #[serde(default = "default_start")]
    pub start_section: [f64; 4],
}

fn default_controller() -> ControllerSpec {
    ControllerSpec::Reference
}

fn default_start() -> [f64; 4] {
    Coordination::REFERENCE_SECTION
}

impl Default for SimulationSpec {
    fn default() -> Self {
        Self {
            model: BipedParams::default(),
            controller: default_controller(),
            run: RunOptions::default(),
            start_section: default_start(),
        }
    }
}

impl SimulationSpec {
    /// Parse and validate a TOML specification.
    pub fn from_toml(text: &str) -> Result<Self, ParamsError> {
        let s: Self = toml::from_str(text)?;
        s.model.validate()?;
        Ok(s)
    }

    /// The controller to run.
    pub fn controller(&self) -> Controller {
        match &self.controller {
            ControllerSpec::Passive => Controller::Passive,
            ControllerSpec::Coordination(c) => Controller::Coordination(c.clone()),
            ControllerSpec::Reference => Controller::Coordination(Coordination::reference()),
        }
    }
}

/// Run a specification.
pub fn simulate(spec: &SimulationSpec) -> RunResult {
    let dy = Dynamics::new(spec.model);
    let ctrl = spec.controller();
    Simulator::new(&dy, &ctrl, spec.run).run(&spec.start_section)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_spec_runs_the_reference_gait() {
        let text = r#"
start_section = [-0.1967150596, 0.9665977263, 1.1589263046, -0.1473263883]

[model]
friction_mu = 0.8

[controller]
kind = "reference"

[run]
steps = 2
tolerance = 1e-10
sample_period_s = 0.01
contact_checks = false
"#;
        let spec = SimulationSpec::from_toml(text).unwrap();
        let r = simulate(&spec);
        assert!(r.failure.is_none(), "{:?}", r.failure);
        assert_eq!(r.steps.len(), 2);
        // one gait cycle of the reference gait is 0.992 s (research/biped-spike.md, G3)
        assert!((r.end_time_s - 0.992).abs() < 0.002);
        assert!(r.samples.len() >= 99);
        assert!(SimulationSpec::from_toml("[model]\nstiffness_n_m = 0.0").is_err());
    }
}
