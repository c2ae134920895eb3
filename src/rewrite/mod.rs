//! Topological rewrites: cell division, I→H and H→I.

pub mod division;
pub mod transitions;

pub use division::{
    divide, divide_random, division_plane, near_vertex_eps, Division, DivisionError, DEFAULT_EPS,
};
pub use transitions::{
    h_to_i, h_to_i_allowed, i_to_h, i_to_h_allowed, sweep_candidates, HToI, IToH,
    RearrangementParams, Rearranger, RejectionMemo, SweepReport, TransitionError,
};
