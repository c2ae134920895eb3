//! `spheroid`: a 3D vertex-model simulator for growing tumor spheroids.
//!
//! Cells are polyhedra with a free outer surface; they grow and divide by a
//! graph rewrite of the polyhedral mesh, rearrange by 3D topological
//! transitions, and feel active, fluctuating edge tensions. `docs/model.md`
//! states the model and its algorithms.
//!
//! Modules follow the model: [`mesh`] (topology store and validation),
//! [`geometry`] (measures), [`energy`] (terms and forces), [`integrate`]
//! (the steppers), [`experiments`] (integrator comparisons and benchmarks), [`rewrite`] (division, I→H, H→I), [`biology`] (layers,
//! proliferation, growth, active tensions), [`init`] (aggregates),
//! [`analysis`] (shape measures, cross-sections), [`io`] (files). The
//! command line is the binary's own module (`src/cli/`), outside the library.
// `unsafe` is allowed in three places only, each with its SAFETY note: calling
// the force kernel compiled for AVX2/AVX-512 after checking that the CPU has
// it (`energy::v4::simd_fn`), the cache prefetch hint (`energy::v4::prefetch`)
// and the thread CPU clock (`sys::thread_cpu_seconds`).
#![deny(unsafe_code)]
// Every public item is documented (clippy's `-D warnings` in CI makes a gap an error).
#![warn(missing_docs)]

/// For tests: `(name, Debug text)` of the named fields of `$s`, to compare an
/// incrementally kept structure with a fresh one field by field.
#[cfg(test)]
macro_rules! debug_fields {
    ($s:expr; $($f:ident),* $(,)?) => { vec![$((stringify!($f), format!("{:?}", $s.$f))),*] };
}

pub mod analysis;
pub mod biology;
pub mod energy;
pub mod experiments;
pub mod geometry;
pub mod hooks;
pub mod init;
pub mod integrate;
pub mod io;
pub mod mesh;
pub mod relax;
pub mod rewrite;
pub mod run;
pub mod sim;
pub mod start;
pub mod study;
pub mod sys;
#[cfg(any(test, feature = "testkit"))]
pub mod testkit;
pub mod tissue;
