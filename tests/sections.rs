//! A steadier S (`analysis::sections`): the reduced perimeter over six
//! central sections, on shapes whose sections are known exactly.

use spheroid::analysis::sections::{s_mean_std, s_over_sections, section_directions};
use spheroid::mesh::Vec3;
use spheroid::testkit::icosphere;
use std::f64::consts::PI;

/// `S` of the central section normal to `n` of the ellipsoid with semi-axes
/// `axes`: the section is an ellipse whose semi-axes are `1/√μ` for the
/// eigenvalues `μ` of the ellipsoid's form `diag(1/a²)` restricted to the
/// plane; its perimeter by Ramanujan's second formula (relative error below
/// 1e-9 for these ratios).
fn ellipsoid_section_s(axes: [f64; 3], n: Vec3) -> f64 {
    let n = n.normalize();
    let a = if n.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let u = (a - n * a.dot(&n)).normalize();
    let v = n.cross(&u);
    let q = |x: &Vec3, y: &Vec3| {
        (0..3)
            .map(|k| x[k] * y[k] / (axes[k] * axes[k]))
            .sum::<f64>()
    };
    let (p, r, s) = (q(&u, &u), q(&u, &v), q(&v, &v));
    let mid = 0.5 * (p + s);
    let d = (0.25 * (p - s).powi(2) + r * r).sqrt();
    let (big, small) = (1.0 / (mid - d).sqrt(), 1.0 / (mid + d).sqrt());
    let h = ((big - small) / (big + small)).powi(2);
    let perimeter = PI * (big + small) * (1.0 + 3.0 * h / (10.0 + (4.0 - 3.0 * h).sqrt()));
    perimeter / (2.0 * PI * (big * small).sqrt())
}

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (
        m,
        (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt(),
    )
}

#[test]
fn sphere_approximations_have_s_near_one_in_every_direction() {
    let mut errors = Vec::new();
    for levels in [2, 3, 4] {
        let m = icosphere(levels, [1.0; 3]);
        let st = s_over_sections(&m).unwrap().unwrap();
        for s in st.values {
            assert!(s > 1.0 && s < 1.02, "level {levels}: S = {s}");
        }
        let (mean, std) = mean_std(&st.values);
        assert!((st.mean - mean).abs() < 1e-15 && (st.std - std).abs() < 1e-15);
        assert!(st.std < 0.2 * (st.mean - 1.0), "level {levels}: {st:?}");
        assert_eq!(s_mean_std(&m), Some((st.mean, st.std)));
        errors.push(st.mean - 1.0);
    }
    // Finer approximations are rounder: the excess over 1 shrinks about 4× a level.
    assert!(
        errors[1] < 0.5 * errors[0] && errors[2] < 0.5 * errors[1],
        "{errors:?}"
    );
    assert!(errors[2] < 1e-3, "{errors:?}");
}

#[test]
fn an_ellipsoid_has_the_exact_section_values_and_their_spread() {
    for axes in [[1.0, 1.0, 2.0], [1.0, 1.5, 2.5], [3.0, 1.0, 1.0]] {
        let m = icosphere(5, axes);
        let st = s_over_sections(&m).unwrap().unwrap();
        let exact: Vec<f64> = section_directions()
            .iter()
            .map(|&n| ellipsoid_section_s(axes, n))
            .collect();
        for (k, (got, want)) in st.values.iter().zip(&exact).enumerate() {
            assert!(
                (got - want).abs() < 2e-3 * want,
                "axes {axes:?}, direction {k}: S = {got}, exact {want}"
            );
        }
        let (mean, std) = mean_std(&exact);
        assert!(
            (st.mean - mean).abs() < 2e-3,
            "{axes:?}: {} vs {mean}",
            st.mean
        );
        assert!(
            (st.std - std).abs() < 0.1 * std,
            "{axes:?}: {} vs {std}",
            st.std
        );
        // The sections differ: one section alone is a poor sample.
        assert!(std > 0.01, "{axes:?}: {std}");
    }
}

#[test]
fn sections_closer_to_the_long_axis_of_an_elongated_body_are_rounder() {
    // The body (1, 1, 2) seen along each direction: the sections holding the
    // long axis are the least round.
    let axes = [1.0, 1.0, 2.0];
    let st = s_over_sections(&icosphere(4, axes)).unwrap().unwrap();
    let d = section_directions();
    for k in 0..6 {
        for j in 0..6 {
            // Closer to the long axis: a rounder section, a smaller S.
            if d[k].z.abs() > d[j].z.abs() + 0.1 {
                assert!(st.values[k] < st.values[j], "{k} vs {j}: {:?}", st.values);
            }
        }
    }
}

/// Two unit cubes, `[0, 1]³` and the same shifted by 3 along x: a tissue
/// whose centre lies in the gap between them.
fn two_cubes() -> spheroid::mesh::Mesh {
    let cube = spheroid::testkit::cube_block(1);
    let mut pos = Vec::new();
    let mut faces = Vec::new();
    for (cell, dx) in [(0, 0.0), (1, 3.0)] {
        let b = pos.len();
        pos.extend(cube.positions().iter().map(|p| p + Vec3::new(dx, 0.0, 0.0)));
        for f in cube.faces() {
            // The loop outward for the cube.
            let mut l: Vec<usize> = cube.face_vertices(f).iter().map(|v| b + v.idx()).collect();
            if cube.face_cells(f)[0].1.f() < 0.0 {
                l.reverse();
            }
            faces.push((l, cell, None));
        }
    }
    let m = spheroid::mesh::Mesh::from_polygons(pos, &faces, 2).unwrap();
    for c in m.cells() {
        assert!((spheroid::geometry::cell_volume(&m, c) - 1.0).abs() < 1e-12);
    }
    m
}

#[test]
fn s_over_sections_is_undefined_when_a_section_is_empty() {
    let m = two_cubes();
    // The sections containing the x axis cut both cubes; the one normal to
    // (1, φ, 0) passes through the gap only.
    let centre = spheroid::geometry::tissue_centre(&m);
    let s = |n: Vec3| {
        spheroid::analysis::cross_section(&m, centre, n)
            .unwrap()
            .reduced_perimeter()
    };
    let d = section_directions();
    assert!(s(d[0]).is_some() && s(d[1]).is_some());
    assert_eq!(s(d[2]), None);
    assert_eq!(s_over_sections(&m).unwrap(), None);
    assert_eq!(s_mean_std(&m), None);
}
