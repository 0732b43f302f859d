//! The thesis's asymmetric biped (chapter 2.1): parameters ([`params`]), equations of motion
//! per domain ([`dynamics`]), impacts and changes of representation ([`impact`]), and the
//! hybrid domains with their guards ([`phases`]).

pub mod dynamics;
pub mod impact;
pub mod params;
pub mod phases;
pub mod sim;

pub use dynamics::{Dynamics, Factor, Mode, NQ, Terms, Toes};
pub use params::{BipedParams, ParamsError, TouchdownModel};
pub use sim::{
    Failure, FailureKind, PhaseName, RunOptions, RunResult, Sample, Simulator, StartBelowGround,
    StepRecord, Touchdown, deviate,
};
