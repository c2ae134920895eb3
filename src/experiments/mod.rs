//! Experiments on the integrators, above the simulation: they may use the
//! configuration, the run loop ([`crate::sim`]) and the analysis.
//!
//! - [`compare`]: the semi-implicit integrator against explicit Euler from
//!   the same start, its stability on the steps it takes, and the
//!   integrators' time to solution (`spheroid compare`);
//! - [`ensemble`]: integrators compared on ensemble statistics of replicas
//!   against a converged reference (`spheroid ensemble`);
//! - [`solver_bench`]: the semi-implicit step's cost and its solves of `S`
//!   against the tissue size and the volume stiffness (`spheroid
//!   bench-solver`, `benches/solver.rs`).

pub mod compare;
pub mod ensemble;
pub mod solver_bench;
