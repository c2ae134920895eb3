//! Experiments on the integrators, above the simulation: they may use the
//! configuration, the run loop ([`crate::sim`]) and the analysis.
//!
//! - [`compare`]: the semi-implicit integrator against explicit Euler from
//!   the same start, and the integrators' time to solution (`spheroid compare`);
//! - [`ensemble`]: integrators compared on ensemble statistics of replicas
//!   (`spheroid ensemble`);
//! - [`scaling`]: the solver's cost and memory against the tissue size
//!   (`spheroid bench-solver`);
//! - [`solver_bench`]: the linear-solver candidates against each other on one
//!   tissue (`benches/solver.rs`).

pub mod compare;
pub mod ensemble;
pub mod scaling;
pub mod solver_bench;
