//! gaitlab-fit: the thesis's asymmetric biped and everything done with it.
//!
//! The immutable model (parameters, geometry) is kept apart from per-run workspace data, so
//! simulations run in parallel and the inner loop does not allocate. Hybrid dynamics are
//! continuous domains + guards + reset maps, each tested on its own.
//!
//! It must not read lab files or draw: it takes analysis results and returns typed results.
