//! A steadier `S`: the reduced perimeter over a fixed set of central sections.
//!
//! One section (normal to `analysis.section_normal`) samples a lobulated
//! spheroid's outline in one plane only, so its `S` is noisy from run to run.
//! Here `S` is measured on the sections through the tissue centre (the vertex
//! mean, as [`super::central_section`]) normal to the **six five-fold axes of
//! the regular icosahedron**, `(0, ±1, φ)`, `(±1, φ, 0)`, `(φ, 0, ±1)`
//! normalised (`φ` the golden ratio). These are the most evenly spread six
//! directions: any two make the same angle, `arccos(1/√5) ≈ 63.4°`, and their
//! projectors sum to `2 I`, so no axis of the tissue is favoured. The reported
//! values are the mean of the six `S` and their standard deviation
//! (denominator `n − 1 = 5`); like `S` of one section
//! ([`super::CrossSection::reduced_perimeter`]) they are `None` when
//! undefined: when any of the six sections is empty (or does not close).

use super::section::{central_section, SectionError};
use crate::mesh::{Mesh, Vec3};

/// How many directions [`section_directions`] has.
pub const N_DIRECTIONS: usize = 6;

/// The six section normals (unit vectors), in a fixed order.
pub fn section_directions() -> [Vec3; N_DIRECTIONS] {
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    [
        Vec3::new(0.0, 1.0, g),
        Vec3::new(0.0, -1.0, g),
        Vec3::new(1.0, g, 0.0),
        Vec3::new(-1.0, g, 0.0),
        Vec3::new(g, 0.0, 1.0),
        Vec3::new(g, 0.0, -1.0),
    ]
    .map(|v| v.normalize())
}

/// `S` over the central sections of [`section_directions`], every one of
/// them defined.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectionStats {
    /// `S` of each section, in the order of [`section_directions`].
    pub values: [f64; N_DIRECTIONS],
    /// Their mean.
    pub mean: f64,
    /// Their standard deviation, denominator `n − 1`.
    pub std: f64,
}

/// `S` of the six central sections, their mean and standard deviation;
/// `None` when a section is empty.
pub fn s_over_sections(mesh: &Mesh) -> Result<Option<SectionStats>, SectionError> {
    let mut values = [0.0; N_DIRECTIONS];
    for (k, n) in section_directions().into_iter().enumerate() {
        match central_section(mesh, n)?.reduced_perimeter() {
            Some(s) => values[k] = s,
            None => return Ok(None),
        }
    }
    let n = N_DIRECTIONS as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (n - 1.0);
    Ok(Some(SectionStats {
        values,
        mean,
        std: var.sqrt(),
    }))
}

/// The mean and standard deviation of [`s_over_sections`]; `None` when a
/// section is empty or does not close.
pub fn s_mean_std(mesh: &Mesh) -> Option<(f64, f64)> {
    s_over_sections(mesh)
        .ok()
        .flatten()
        .map(|s| (s.mean, s.std))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_directions_are_unit_and_equiangular() {
        let d = section_directions();
        let mut sum = nalgebra::Matrix3::<f64>::zeros();
        for (i, a) in d.iter().enumerate() {
            assert!((a.norm() - 1.0).abs() < 1e-15);
            sum += a * a.transpose();
            for b in &d[i + 1..] {
                assert!((a.dot(b).abs() - 1.0 / 5f64.sqrt()).abs() < 1e-15);
            }
        }
        assert!((sum - nalgebra::Matrix3::<f64>::identity() * 2.0).norm() < 1e-14);
    }
}
