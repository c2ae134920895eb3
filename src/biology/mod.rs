//! Biology: layers, living and necrotic cells, proliferation, growth and
//! active edge tensions (docs/model.md §4, §5 and §7).
//!
//! **Layers.** `l = 1` for a cell that owns an exterior face; `l = n + 1` for a
//! cell that shares a face with a cell of layer `n` and has no smaller layer:
//! a breadth-first search over face adjacency from the surface cells. A cell
//! with `l ≤ λ` is living, deeper ones necrotic; necrosis follows the current
//! layer and is reversible.

mod layers;
mod tensions;

pub use crate::tissue::FaceClass;
pub use layers::{
    classify_faces, face_class, layers, new_tissue, update_layers, update_layers_from,
};
pub mod proliferation;
pub use tensions::{edge_sigma, stationary_draw, update_tensions, ActivityParams, LivingEdges};
