//! Areas, volumes and centres of the tissue's elements: the measures of
//! [`crate::mesh::geometry`], under their usual name. They are defined in the
//! mesh module because [`crate::mesh::validate`] checks cell volumes with
//! them (the mesh does not import anything above it).

pub use crate::mesh::geometry::*;
