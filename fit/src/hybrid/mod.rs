//! Generic hybrid-system machinery: integrators with dense output ([`integrator`]) and
//! continuous domains with guards, event location and zero-order hold ([`events`]).
//! Nothing here knows about walking.

pub mod events;
pub mod integrator;

pub use events::{
    Arming, Direction, Domain, DomainEnd, EventSettings, GuardSpec, HybridError, Located,
    run_domain,
};
pub use integrator::{DenseStep, Dopri5, IntegrationError, Settings, rk4_integrate, rk4_step};
