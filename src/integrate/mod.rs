//! Time integration of the overdamped dynamics `η dr_i/dt = −∇_i W` (MODEL.md §3).
//!
//! **Explicit Euler** (the reference): `r ← r + (dt/η) F(r)`, `dt = 1e-3` as in
//! the published runs. Units: `τ = η/Γ0 = 1`, so `η = 1`. The semi-implicit
//! stepper is in [`SemiImplicit`]; [`compare`] cross-validates the two and
//! measures their time to solution, [`scaling`] the solver's cost and memory
//! against the tissue size.

pub mod compare;
mod explicit;
mod implicit;
pub mod scaling;

pub use explicit::{relax, Explicit, StepError};
pub use implicit::{
    bench_solver, bench_solvers, explicit_step_ms, solver_candidates, EventLimits, ImplicitError,
    LinearSolver, SemiImplicit, SolverBenchRow, SolverStats,
};
