//! Constrained optimisation for gait design and subject fitting: an SQP with a damped-BFGS
//! Hessian, an ℓ1-merit line search, an elastic mode for inconsistent linearisations, clarabel
//! for each QP subproblem and parallel finite-difference gradients ([`sqp`]).

pub mod sqp;

pub use sqp::{
    Evaluation, Gradients, IterationRecord, NotEvaluable, Problem, SlowProgress, SqpError,
    SqpResult, SqpSettings, SqpStatus, Start, solve, violation_inf,
};
