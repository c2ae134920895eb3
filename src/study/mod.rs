//! Studies at scale: parameter sweeps (a grid × replicas), their expansion
//! into run folders with derived seeds, sharding for clusters (Slurm job
//! arrays) and the aggregation of finished runs into tables and plots.
//!
//! [`spec`] reads a sweep file and expands it ([`Sweep`], [`RunSpec`],
//! [`derive_seed`]); [`manifest`] is the expanded list written as
//! `sweep.json`; [`folders`] prepares the output folder and says which runs
//! are still to do; [`worker`] does one run in its folder; [`collect`](mod@collect)
//! aggregates finished runs; [`slurm`] writes the job-array script; [`bars`]
//! draws grouped bar charts. Scheduling the runs is the callers' part: the
//! command line runs each in a process of its own (`spheroid sweep`), the
//! Python package on threads of its process (`spheroid.sweep`).

pub mod bars;
pub mod collect;
pub mod folders;
pub mod manifest;
pub mod slurm;
pub mod spec;
pub mod worker;

pub use collect::{collect, CollectError, Collected, RunStatus};
pub use folders::{pending, prepare, record_failure, write_run_config, Pending, PrepareError};
pub use manifest::{Manifest, MANIFEST};
pub use spec::{derive_seed, parse_shard, shard_indices, RunSpec, Sweep, SweepError};
pub use worker::{run_one, RunOneError, Worked};
