//! Topology store for polyhedral cells and its validation.
//!
//! A tissue is a set of vertices (positions: the only degrees of freedom),
//! oriented edges (tail → head), faces (closed loops of edges, each traversed
//! with a sign `σ`) and cells (closed surfaces of faces, each with a sign `Σ`:
//! `+1` when the face's right-hand normal points out of the cell). A face is
//! stored once; the two cells that share it see it with opposite `Σ`. A face
//! bounded by a single cell is an *exterior* face: its other side is the
//! exterior, which every query that asks "which regions are around this
//! element" reports as [`Region::Exterior`], a virtual cell.

pub mod geometry;
mod ids;
mod order;
mod store;
mod validate;

pub use ids::{CellId, EdgeId, FaceId, Region, Sign, VertexId};
pub use order::morton_order;
pub use store::{Changes, Edge, Mesh, Renumbering, Vec3};
pub use validate::{validate, validate_scope, validate_with, Entity, Scope, ValidateOptions};

/// Why a mesh is not a valid tissue.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum MeshError {
    /// An invariant of a valid tissue (docs/model.md §1) fails at the named element.
    #[error("{entity} {what}")]
    Violation {
        /// The element at which the invariant fails.
        entity: Entity,
        /// The broken invariant, as a phrase about `entity`.
        what: String,
    },
    /// The mesh cannot be built at all.
    #[error("{0}")]
    Invalid(String),
}
