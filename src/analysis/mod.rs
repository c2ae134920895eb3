//! Shape measures of a spheroid (docs/model.md §8) and pictures of it.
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
//! * **A steadier `S`** ([`sections`]): the mean and standard deviation of `S`
//!   over the central sections normal to six evenly spread directions.
//!
//! [`svg`] draws a cross-section; [`plots`] draws a run's time series;
//! [`view3d`] draws the tissue in 3D; [`raster`] turns the SVG pictures into PNG;
//! [`movie`] makes an animated movie of a run from its snapshots.

pub mod movie;
pub mod plots;
pub mod raster;
pub mod section;
pub mod sections;
pub mod svg;
pub mod view3d;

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

/// The shape measures a run records at each output time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeMeasures {
    /// `V`, the sum of the cell volumes.
    pub volume: f64,
    /// `A`, the exterior area.
    pub area: f64,
    /// `v = 6 √π V / A^{3/2}`.
    pub v: f64,
    /// `S` of the section through the tissue centre normal to `z` (`None` if empty).
    pub s: Option<f64>,
    /// The mean of `S` over the three central sections normal to `x`, `y`, `z`
    /// (less noisy than one section; `None` if any is empty).
    pub s_mean_xyz: Option<f64>,
}

/// Volume, exterior area, `v` and `S` of a tissue.
pub fn shape_measures(mesh: &Mesh) -> Result<ShapeMeasures, SectionError> {
    let volume = tissue_volume(mesh);
    let area = exterior_area(mesh);
    let centre = crate::geometry::tissue_centre(mesh);
    let mut s_axes = [None; 3];
    for (k, n) in [
        crate::mesh::Vec3::x(),
        crate::mesh::Vec3::y(),
        crate::mesh::Vec3::z(),
    ]
    .into_iter()
    .enumerate()
    {
        s_axes[k] = cross_section(mesh, centre, n)?.reduced_perimeter();
    }
    let s_mean_xyz = match s_axes {
        [Some(a), Some(b), Some(c)] => Some((a + b + c) / 3.0),
        _ => None,
    };
    Ok(ShapeMeasures {
        volume,
        area,
        v: reduced_volume_of(volume, area),
        s: s_axes[2],
        s_mean_xyz,
    })
}
