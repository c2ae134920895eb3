//! Studies at scale: parameter sweeps (a grid × replicas), their expansion
//! into run folders with derived seeds, sharding for clusters (Slurm job
//! arrays) and the aggregation of finished runs into tables and plots.
//!
//! [`spec`] reads a sweep file and expands it ([`Sweep`], [`RunSpec`],
//! [`derive_seed`]); [`manifest`] is the expanded list written as
//! `sweep.json`; [`collect`](mod@collect) aggregates finished runs; [`slurm`] writes the
//! job-array script; [`bars`] draws grouped bar charts. Running the
//! simulations is the command line's job (`spheroid sweep`, in `cli`).

pub mod bars;
pub mod collect;
pub mod manifest;
pub mod slurm;
pub mod spec;

pub use collect::{collect, CollectError, Collected, RunStatus};
pub use manifest::{Manifest, MANIFEST};
pub use spec::{derive_seed, parse_shard, shard_indices, RunSpec, Sweep, SweepError};
