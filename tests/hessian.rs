//! Hessians of every energy term against finite differences of the analytic
//! forces.
use spheroid::energy::hessian::Hessian;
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
    hess.assemble(t, &mut mech, p, &mut f);
    let n = hess.n_unknowns();
    let mut tt = t.clone();
    let (mut fp, mut fm) = (f.clone(), f.clone());
    let (mut worst, mut scale): (f64, f64) = (0.0, 0.0);
    for j in 0..n {
        let v = hess.vertices()[j / 3];
        let x0 = tt.mesh.positions()[v.idx()][j % 3];
        tt.mesh.positions_mut()[v.idx()][j % 3] = x0 + h;
        mech.forces(&tt, p, &mut fp);
        tt.mesh.positions_mut()[v.idx()][j % 3] = x0 - h;
        mech.forces(&tt, p, &mut fm);
        tt.mesh.positions_mut()[v.idx()][j % 3] = x0;
        for i in 0..n {
            let w = hess.vertices()[i / 3].idx();
            let fd = -(fp[w][i % 3] - fm[w][i % 3]) / (2.0 * h);
            // Column j from the symmetric storage (the lower triangle).
            let x = hess.entry(i, j);
            worst = worst.max((fd - x).abs());
            scale = scale.max(x.abs());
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
    a.assemble(&t, &mut ma, &p, &mut f);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(|| b.assemble(&t, &mut mb, &p, &mut f));
    let n = a.n_unknowns();
    assert_eq!(n, b.n_unknowns());
    let entries = |h: &Hessian| -> Vec<u64> {
        (0..n)
            .flat_map(|r| (0..n).map(move |c| (r, c)))
            .map(|(r, c)| h.entry(r, c).to_bits())
            .collect()
    };
    assert_eq!(entries(&a), entries(&b));
    assert!(a.n_blocks() > n / 3);
}
