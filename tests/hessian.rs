//! Hessians of every energy term against finite differences of the analytic
//! forces, and positivity of the projected approximation.
use spheroid::energy::hessian::{Approximation, Hessian};
use spheroid::energy::{EnergyParams, Mechanics};
use spheroid::mesh::Vec3;
use spheroid::tissue::Tissue;

use spheroid::testkit::{fixture50 as aggregate, perturb};

/// The energy terms switched on one at a time, then all together.
fn term_params(t: &Tissue) -> Vec<(&'static str, EnergyParams, Vec<f64>)> {
    let base = EnergyParams {
        kappa_v: 100.0,
        gamma_surface: 2.0,
        gamma_lni: 9.0,
        gamma_bulk: 1.0,
    };
    let off = EnergyParams {
        kappa_v: 0.0,
        gamma_surface: 0.0,
        gamma_lni: 0.0,
        gamma_bulk: 0.0,
    };
    let zero = vec![0.0; t.edge_tension.len()];
    vec![
        (
            "area",
            EnergyParams {
                kappa_v: 0.0,
                ..base
            },
            zero.clone(),
        ),
        (
            "volume",
            EnergyParams {
                kappa_v: 100.0,
                ..off
            },
            zero,
        ),
        ("line", off, t.edge_tension.clone()),
        ("all", base, t.edge_tension.clone()),
    ]
}

/// Largest deviation between the assembled exact Hessian and central
/// differences of the analytic forces, relative to the largest entry.
fn hessian_error(t: &Tissue, p: &EnergyParams, h: f64) -> f64 {
    let mut mech = Mechanics::new();
    let mut hess = Hessian::new();
    let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
    hess.assemble(t, &mut mech, p, Approximation::Exact, &mut f);
    let n = hess.n_unknowns();
    let mut tt = t.clone();
    let (mut fp, mut fm) = (f.clone(), f.clone());
    let mut e = vec![0.0; n];
    let mut col = vec![0.0; n];
    let (mut worst, mut scale): (f64, f64) = (0.0, 0.0);
    for j in 0..n {
        let v = hess.vertices()[j / 3];
        let x0 = tt.mesh.positions()[v.idx()][j % 3];
        tt.mesh.positions_mut()[v.idx()][j % 3] = x0 + h;
        mech.forces(&tt, p, &mut fp);
        tt.mesh.positions_mut()[v.idx()][j % 3] = x0 - h;
        mech.forces(&tt, p, &mut fm);
        tt.mesh.positions_mut()[v.idx()][j % 3] = x0;
        e[j] = 1.0;
        hess.mul_vec(0.0, &e, &mut col);
        e[j] = 0.0;
        for i in 0..n {
            let w = hess.vertices()[i / 3].idx();
            let fd = -(fp[w][i % 3] - fm[w][i % 3]) / (2.0 * h);
            worst = worst.max((fd - col[i]).abs());
            scale = scale.max(col[i].abs());
            // Stored entries and the product agree (symmetric storage).
            assert_eq!(hess.entry(i, j), col[i]);
        }
    }
    worst / scale.max(1e-300)
}

/// Finite-difference step.
const H: f64 = 1e-6;

#[test]
fn every_term_matches_finite_differences_on_the_aggregate() {
    let t = aggregate();
    for (name, p, tension) in term_params(&t) {
        let mut t = t.clone();
        t.edge_tension = tension;
        let err = hessian_error(&t, &p, H);
        eprintln!("aggregate, {name}: relative error {err:.2e}");
        assert!(err < 1e-5, "{name}: relative error {err:e}");
    }
}

#[test]
fn every_term_matches_finite_differences_when_perturbed() {
    for seed in 0..3 {
        let mut t = aggregate();
        perturb(&mut t, 0.2, seed);
        for (name, p, tension) in term_params(&t) {
            let mut t = t.clone();
            t.edge_tension = tension;
            let err = hessian_error(&t, &p, H);
            eprintln!("seed {seed}, {name}: relative error {err:.2e}");
            assert!(err < 1e-5, "seed {seed}, {name}: relative error {err:e}");
        }
    }
}

/// The exact Hessian of a stressed tissue is indefinite; its projection is not.
#[test]
fn projection_is_positive_semidefinite_where_the_hessian_is_not() {
    let mut t = aggregate();
    perturb(&mut t, 0.3, 11);
    for x in t.target_volume.iter_mut() {
        *x = 2.0;
    }
    let p = EnergyParams {
        gamma_surface: 9.0,
        ..EnergyParams::default()
    };
    let mut mech = Mechanics::new();
    let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
    let mut exact = Hessian::new();
    let mut proj = Hessian::new();
    exact.assemble(&t, &mut mech, &p, Approximation::Exact, &mut f);
    proj.assemble(&t, &mut mech, &p, Approximation::Projected, &mut f);
    let n = exact.n_unknowns();
    let dense = |h: &Hessian| nalgebra::DMatrix::from_fn(n, n, |r, c| h.entry(r, c));
    let eig_exact = nalgebra::SymmetricEigen::new(dense(&exact)).eigenvalues;
    let eig_proj = nalgebra::SymmetricEigen::new(dense(&proj)).eigenvalues;
    let max = eig_proj.max();
    assert!(
        eig_exact.min() < -0.1 * max,
        "the exact Hessian looked definite: {}",
        eig_exact.min()
    );
    assert!(
        eig_proj.min() > -1e-12 * max,
        "negative eigenvalue {} (largest {max})",
        eig_proj.min()
    );
    // Same pattern, built once each.
    assert_eq!(exact.nnz_lower(), proj.nnz_lower());
    assert_eq!(proj.pattern_builds(), 1);
}

#[test]
fn one_and_many_threads_give_the_same_matrix() {
    let mut t = aggregate();
    perturb(&mut t, 0.1, 3);
    let p = EnergyParams::default();
    let mut a = Hessian::new();
    let mut b = Hessian::new();
    let mut ma = Mechanics::new();
    let mut mb = Mechanics::new();
    mb.parallel = true;
    let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
    a.assemble(&t, &mut ma, &p, Approximation::Projected, &mut f);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(|| b.assemble(&t, &mut mb, &p, Approximation::Projected, &mut f));
    let (va, vb) = (
        a.lower_csc(0.0).val().to_vec(),
        b.lower_csc(0.0).val().to_vec(),
    );
    assert_eq!(va, vb);
}
