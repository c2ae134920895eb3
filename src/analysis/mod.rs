//! Shape measures of a spheroid (MODEL.md §9) and pictures of it.
//!
//! * **Reduced volume** `v = 6 √π V / A^{3/2}` with `V = Σ_m V_m` the tissue's
//!   volume and `A = Σ_{f exterior} A_f` its exterior area (fan areas, as in
//!   [`crate::geometry`]). By the isoperimetric inequality `v ≤ 1`, with equality
//!   only for a sphere; a cube has `v = √(π/6) ≈ 0.724`.
//! * **Reduced perimeter** `S = P / √(4π A_cs)` of a plane section
//!   ([`section`]): `P` the outline's length, `A_cs` the area it encloses;
//!   `S ≥ 1`, with equality only for a circle.
//! * **Side numbers**: the exterior faces counted by their number of sides.
//!
//! [`svg`] draws a cross-section; [`plots`] draws a run's time series.

pub mod plots;
pub mod section;
pub mod svg;

pub use section::{
    central_section, cross_section, reduced_perimeter, CellSection, CrossSection, FaceCut, Plane,
    SectionError,
};

use crate::geometry::{cell_volume, face_area};
use crate::mesh::Mesh;
use std::collections::BTreeMap;

/// The tissue's volume, the sum of its cells' volumes.
pub fn tissue_volume(mesh: &Mesh) -> f64 {
    mesh.cells().map(|c| cell_volume(mesh, c)).sum()
}

/// The total area of the exterior faces.
pub fn exterior_area(mesh: &Mesh) -> f64 {
    mesh.faces()
        .filter(|&f| mesh.is_exterior_face(f))
        .map(|f| face_area(mesh, f))
        .sum()
}

/// `v = 6 √π V / A^{3/2}` (NaN for a mesh without exterior faces).
pub fn reduced_volume(mesh: &Mesh) -> f64 {
    reduced_volume_of(tissue_volume(mesh), exterior_area(mesh))
}

/// `v` from a volume and an area.
pub fn reduced_volume_of(volume: f64, area: f64) -> f64 {
    6.0 * std::f64::consts::PI.sqrt() * volume / area.powf(1.5)
}

/// Exterior faces by number of sides: `n ↦ count`.
pub fn side_histogram(mesh: &Mesh) -> BTreeMap<usize, usize> {
    let mut h = BTreeMap::new();
    for f in mesh.faces().filter(|&f| mesh.is_exterior_face(f)) {
        *h.entry(mesh.face_vertices(f).len()).or_insert(0) += 1;
    }
    h
}

/// The side-number distribution `f(n)`: the fraction of exterior faces with `n` sides.
pub fn side_distribution(mesh: &Mesh) -> BTreeMap<usize, f64> {
    let h = side_histogram(mesh);
    let total: usize = h.values().sum();
    h.into_iter()
        .map(|(n, k)| (n, k as f64 / total.max(1) as f64))
        .collect()
}
