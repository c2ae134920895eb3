//! Topological rewrites: cell division, I→H and H→I.

pub mod division;

pub use division::{
    divide, divide_random, division_plane, near_vertex_eps, Division, DivisionError, DEFAULT_EPS,
};
