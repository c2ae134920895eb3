//! Time integration of the overdamped dynamics `η dr_i/dt = −∇_i W` (MODEL.md §3).
//!
//! **Explicit Euler** (the reference): `r ← r + (dt/η) F(r)`, `dt = 1e-3` as in
//! the published runs. Units: `τ = η/Γ0 = 1`, so `η = 1`. The semi-implicit
//! stepper is in [`SemiImplicit`]. This module holds the steppers only; the
//! experiments on them (cross-validation, time to solution, solver cost) are
//! in [`crate::experiments`].

mod explicit;
mod implicit;

pub use explicit::{relax, Explicit, StepError};
pub use implicit::{EventLimits, ImplicitError, LinearSolver, SemiImplicit, SolverStats};

/// A failed explicit step as a failed semi-implicit one (both leave the
/// positions unchanged); the one place this mapping is written.
impl From<StepError> for ImplicitError {
    fn from(e: StepError) -> Self {
        match e {
            StepError::NonFiniteForce { vertex, time } => {
                ImplicitError::NonFiniteForce { vertex, time }
            }
        }
    }
}
