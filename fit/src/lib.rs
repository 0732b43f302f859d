//! gaitlab-fit: the thesis's asymmetric biped and everything done with it.
//!
//! The immutable model (parameters, geometry) is kept apart from per-run workspace data, so
//! simulations run in parallel and the inner loop does not allocate. Hybrid dynamics are
//! continuous domains + guards + reset maps, each tested on its own.
//!
//! It must not read lab files or draw: it takes analysis results and returns typed results.
//!
//! - [`hybrid`]: generic machinery (Dormand–Prince 5(4) with dense output, RK4, guards with
//!   direction and arming, event location, zero-order hold).
//! - [`dslip`]: the point-mass D-SLIP walker, the machinery's test model (golden values).
//! - [`biped`]: the thesis model — parameters, dynamics, impacts, domains, runs.
//! - [`control`]: coordination, set-point and passive controllers.
//! - [`poincare`]: fixed points of return maps, Jacobians, spectra.
//! - [`optim`]: the SQP (damped BFGS, ℓ1 merit, elastic mode, clarabel QPs) for gait design.
//! - [`gait`]: a periodic gait as one value (gait.json) and its metrics.
//! - [`export`]: controller.json for a gait-training robot (both strategies) and back.
//! - [`scenario`]: the thesis's scenarios — gait stabilisation and speed modulation.
//! - [`simulate`]: the library side of `gaitlab simulate` (TOML spec → run → rows).
//! - [`subject`]: subject fitting — coordination patterns and model parameters from a
//!   subject's analysed data.
//!
//! Model, coordinates and every modelling choice: docs/MODEL.md.

// Index loops mirror the matrix notation of the equations (D_ij, J_rc); iterator chains would
// hide which index is which.
#![allow(clippy::needless_range_loop)]

pub mod biped;
pub mod control;
pub mod dslip;
pub mod export;
pub mod gait;
pub mod hybrid;
pub mod optim;
pub mod poincare;
pub mod scenario;
pub mod simulate;
pub mod subject;
