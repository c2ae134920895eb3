//! Time integration of the overdamped dynamics `η dr_i/dt = −∇_i W`
//! (docs/model.md §3; units `τ = η/Γ0 = 1`, so `η = 1`), and which
//! integrator a configuration picks (docs/integrators.md):
//!
//! - **explicit Euler** ([`Explicit`]): `r ← r + dt F(r)`, `dt = 1e-3` as in
//!   the published runs; its step is bounded by the volume stiffness
//!   (`dt ≲ 0.5/κ_V`) and by how often the rearrangement rule samples the
//!   edge lengths;
//! - **the semi-implicit step** ([`semi_implicit`]): linearly implicit
//!   backward Euler on the stiff parts of the energy (volume, short edges),
//!   solved through Woodbury on the cell graph, with error control;
//! - [`auto`]: the choice between them by the measured map.
//!
//! This module holds the steppers only; the experiments on them
//! (cross-validation, ensembles, solver cost) are in [`crate::experiments`].

pub mod auto;
mod explicit;
pub mod semi_implicit;

pub use explicit::{relax, Explicit, StepError};

use crate::energy::{EnergyParams, EnergyTerms, Mechanics};
use crate::mesh::VertexId;
use crate::tissue::Tissue;
use semi_implicit::ControllerState;

/// Why a step could not be taken. Nothing moves on an error.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum ImplicitError {
    /// A force was NaN or infinite.
    #[error("non-finite force on {vertex} at t = {time}")]
    NonFiniteForce {
        /// The vertex.
        vertex: VertexId,
        /// The time of the step.
        time: f64,
    },
    /// The sparse Cholesky of `S` failed.
    #[error("sparse Cholesky failed at t = {time} (dt = {dt}): {reason}")]
    Factorization {
        /// The time of the step.
        time: f64,
        /// The step tried.
        dt: f64,
        /// faer's reason.
        reason: String,
    },
    /// Every trial was rejected down to `integrator.dt_min`.
    #[error("step rejected {halvings} times at t = {time} (last dt = {dt}): {reason}")]
    StepTooSmall {
        /// The time of the step.
        time: f64,
        /// The last step tried.
        dt: f64,
        /// Rejections.
        halvings: u32,
        /// Why the last trial was rejected.
        reason: String,
    },
}

/// The time-stepping scheme of a run: the config keys `integrator.*`
/// ([`crate::io::config::Config::scheme`]), and a method of
/// [`crate::experiments::compare`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scheme {
    /// Explicit Euler (`kind = "explicit"`).
    Explicit,
    /// The error-controlled semi-implicit step with its parameters
    /// ([`semi_implicit`]; `kind = "implicit"`).
    SemiImplicit(semi_implicit::Params),
}

impl Scheme {
    /// Whether the scheme is semi-implicit.
    pub fn is_implicit(&self) -> bool {
        !matches!(self, Scheme::Explicit)
    }
}

/// `explicit` or `semi-implicit`: the method column of the comparisons'
/// tables.
impl std::fmt::Display for Scheme {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Scheme::Explicit => write!(f, "explicit"),
            Scheme::SemiImplicit(_) => write!(f, "semi-implicit"),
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
    /// The error-controlled semi-implicit step: its step from the controller.
    SemiImplicit(Box<semi_implicit::Stepper>),
}

impl Stepper {
    /// One step: the energy at the start of the step and the step taken.
    /// Explicit Euler takes `dt`; the semi-implicit step the step in `ctl`
    /// (`dt` when `ctl` holds none) and leaves the next one there.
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
            Stepper::SemiImplicit(s) => s.step(t, mech, p, ctl, dt),
        }
    }

    /// The explicit stepper (`None` for the semi-implicit one).
    pub fn explicit(&self) -> Option<&Explicit> {
        match self {
            Stepper::Explicit(s) => Some(s),
            Stepper::SemiImplicit(_) => None,
        }
    }

    /// The semi-implicit stepper, if this is it.
    pub fn semi_implicit(&self) -> Option<&semi_implicit::Stepper> {
        match self {
            Stepper::SemiImplicit(s) => Some(s),
            Stepper::Explicit(_) => None,
        }
    }

    /// Whether this stepper is the kind `scheme` selects (its parameters
    /// aside).
    pub fn is_for(&self, scheme: &Scheme) -> bool {
        matches!(
            (self, scheme),
            (Stepper::Explicit(_), Scheme::Explicit)
                | (Stepper::SemiImplicit(_), Scheme::SemiImplicit(_))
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
