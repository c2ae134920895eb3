//! Topological rewrites: cell division, I→H and H→I.

pub mod division;
mod h_to_i;
mod i_to_h;
mod sweep;
pub mod transitions;

pub use division::{
    divide, divide_listed, divide_random, division_plane, near_vertex_eps, Division, DivisionError,
    PlaneRule, DEFAULT_EPS,
};
pub use h_to_i::h_to_i;
pub use i_to_h::{i_to_h, i_to_h_allowed};
pub use sweep::{sweep_candidates, Rearranger, RejectionMemo, SweepReport};
pub use transitions::{HToI, IToH, RearrangementParams, TransitionError, REJECTION_RULES};
