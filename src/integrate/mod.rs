//! Time integration of the overdamped dynamics `η dr_i/dt = −∇_i W` (docs/model.md §3).
//!
//! **Explicit Euler** (the reference): `r ← r + (dt/η) F(r)`, `dt = 1e-3` as in
//! the published runs. Units: `τ = η/Γ0 = 1`, so `η = 1`. The default
//! semi-implicit step is [`semi_implicit`] (Gauss–Newton pieces,
//! Woodbury-preconditioned CG, error control); [`SemiImplicit`] is the
//! full-matrix stepper with event limits kept for cross-validation. This module holds the steppers only; the
//! experiments on them (cross-validation, time to solution, solver cost) are
//! in [`crate::experiments`].

mod explicit;
mod implicit;
pub mod semi_implicit;

pub use explicit::{relax, Explicit, StepError};
pub use implicit::{EventLimits, ImplicitError, LinearSolver, SemiImplicit, SolverStats};

use crate::energy::{EnergyParams, EnergyTerms, Mechanics};
use crate::tissue::Tissue;
use semi_implicit::ControllerState;

/// The time-stepping scheme of a run: the config keys `integrator.kind` and
/// `integrator.solver` ([`crate::io::config::Config::scheme`]), and a method
/// of [`crate::experiments::compare`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scheme {
    /// Explicit Euler (`kind = "explicit"`).
    Explicit,
    /// Linearly implicit backward Euler with event limits, its full matrix
    /// solved by the given solver ([`SemiImplicit`]; `kind = "implicit"`,
    /// solver `"direct"`, `"lagged"`, `"frozen_pcg"` or `"block_jacobi"`).
    EventLimited(LinearSolver),
    /// The error-controlled semi-implicit step with its parameters
    /// ([`semi_implicit`]; `kind = "implicit"`, solver `"woodbury"`).
    Controlled(semi_implicit::Params),
}

impl Scheme {
    /// Whether the scheme is semi-implicit.
    pub fn is_implicit(&self) -> bool {
        !matches!(self, Scheme::Explicit)
    }

    /// The name of its linear solver (`None` for explicit Euler).
    pub fn solver_name(&self) -> Option<String> {
        match self {
            Scheme::Explicit => None,
            Scheme::EventLimited(s) => Some(s.to_string()),
            Scheme::Controlled(_) => Some("woodbury".into()),
        }
    }
}

/// `explicit`, or `implicit/` and the solver's name (`implicit/direct`,
/// `implicit/woodbury`, …): the method column of the comparisons' tables.
impl std::fmt::Display for Scheme {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.solver_name() {
            None => write!(f, "explicit"),
            Some(s) => write!(f, "implicit/{s}"),
        }
    }
}

/// The steppers behind one type. Both report failures as one error type,
/// [`ImplicitError`] (an explicit step can only meet a non-finite force);
/// nothing moves on an error.
#[derive(Debug)]
pub enum Stepper {
    /// Explicit Euler.
    Explicit(Explicit),
    /// Linearly implicit backward Euler with its event limits (the
    /// full-matrix solvers).
    SemiImplicit(Box<SemiImplicit>),
    /// The error-controlled semi-implicit step ([`semi_implicit`], solver
    /// `"woodbury"`): no event limits, its step from the controller.
    Controlled(Box<semi_implicit::Stepper>),
}

impl Stepper {
    /// One step: the energy at the start of the step and the step taken.
    /// Explicit Euler takes `dt`; the event-limited stepper at most `dt`; the
    /// error-controlled one the step in `ctl` (`dt` when `ctl` holds none) and
    /// leaves the next one there.
    pub fn step(
        &mut self,
        t: &mut Tissue,
        mech: &mut Mechanics,
        p: &EnergyParams,
        dt: f64,
        ctl: &mut ControllerState,
    ) -> Result<(EnergyTerms, f64), ImplicitError> {
        match self {
            Stepper::Explicit(s) => Ok((s.step(t, mech, p, dt)?, dt)),
            Stepper::SemiImplicit(s) => {
                let terms = s.step(t, mech, p, dt)?;
                Ok((terms, s.last_dt()))
            }
            Stepper::Controlled(s) => s.step(t, mech, p, ctl, dt),
        }
    }

    /// The explicit stepper (`None` for the semi-implicit ones).
    pub fn explicit(&self) -> Option<&Explicit> {
        match self {
            Stepper::Explicit(s) => Some(s),
            Stepper::SemiImplicit(_) | Stepper::Controlled(_) => None,
        }
    }

    /// Counters and timings of the semi-implicit stepper.
    pub fn stats(&self) -> Option<&SolverStats> {
        match self {
            Stepper::Explicit(_) | Stepper::Controlled(_) => None,
            Stepper::SemiImplicit(s) => Some(s.stats()),
        }
    }

    /// The error-controlled stepper, if this is it.
    pub fn controlled(&self) -> Option<&semi_implicit::Stepper> {
        match self {
            Stepper::Controlled(s) => Some(s),
            _ => None,
        }
    }

    /// Whether this stepper is the kind `scheme` selects (its solver and
    /// parameters aside).
    pub fn is_for(&self, scheme: &Scheme) -> bool {
        matches!(
            (self, scheme),
            (Stepper::Explicit(_), Scheme::Explicit)
                | (Stepper::SemiImplicit(_), Scheme::EventLimited(_))
                | (Stepper::Controlled(_), Scheme::Controlled(_))
        )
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
