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

use crate::energy::{EnergyParams, EnergyTerms, Mechanics};
use crate::mesh::Vec3;
use crate::tissue::Tissue;

/// The steppers behind one type. Both report failures as one error type,
/// [`ImplicitError`] (an explicit step can only meet a non-finite force);
/// nothing moves on an error.
#[derive(Debug)]
pub enum Stepper {
    /// Explicit Euler.
    Explicit(Explicit),
    /// Linearly implicit backward Euler with its event limits.
    SemiImplicit(Box<SemiImplicit>),
}

impl Stepper {
    /// One step of at most `dt` (the semi-implicit stepper may take a shorter
    /// one): the energy at the start of the step and the step taken.
    pub fn step(
        &mut self,
        t: &mut Tissue,
        mech: &mut Mechanics,
        p: &EnergyParams,
        dt: f64,
    ) -> Result<(EnergyTerms, f64), ImplicitError> {
        match self {
            Stepper::Explicit(s) => Ok((s.step(t, mech, p, dt)?, dt)),
            Stepper::SemiImplicit(s) => {
                let terms = s.step(t, mech, p, dt)?;
                Ok((terms, s.last_dt()))
            }
        }
    }

    /// The forces of the last explicit step (by vertex slot); `None` for the
    /// semi-implicit stepper.
    pub fn forces(&self) -> Option<&[Vec3]> {
        match self {
            Stepper::Explicit(s) => Some(s.forces()),
            Stepper::SemiImplicit(_) => None,
        }
    }

    /// Counters and timings of the semi-implicit stepper.
    pub fn stats(&self) -> Option<&SolverStats> {
        match self {
            Stepper::Explicit(_) => None,
            Stepper::SemiImplicit(s) => Some(s.stats()),
        }
    }

    pub fn is_implicit(&self) -> bool {
        matches!(self, Stepper::SemiImplicit(_))
    }
}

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
