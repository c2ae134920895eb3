//! Active OU edge tensions (docs/model.md §7) on the published aggregate.

use rand::SeedableRng;
use rand_pcg::Pcg64;
use spheroid::biology::{edge_sigma, stationary_draw, update_tensions, ActivityParams};
use spheroid::mesh::{EdgeId, Region};
use spheroid::tissue::Tissue;

use spheroid::testkit::fixture50_mesh as load;

fn tissue() -> Tissue {
    spheroid::biology::new_tissue(load(), 1.0, 1)
}

/// Long stationary series: σ = 0.3, γ0 = 1, τ_m = 1, dt = 0.1, every cell
/// living, started from the stationary law, 20 000 steps × 450 edges.
///
/// Clamping: P(N(1, 0.3²) < 0) = Φ(−3.33) ≈ 4.3e-4 per sample, and the shift
/// of the mean it causes, σ(φ(a) − aΦ(−a)) with a = 1/σ, is ≈ 3e-5, far below
/// the standard error of the mean (≈ 4.5e-4), so the free OU law applies.
///
/// Tolerances: with independent edges and autocorrelation e^{−t/τ_m}, the
/// effective sample size is n_eff ≈ E·N·dt/(2τ_m) = 450·1000 = 4.5e5. Mean:
/// SE = σ/sqrt(n_eff); variance: SE = σ² sqrt(2/n_eff) (conservative: the
/// squares decorrelate twice as fast); both asserted within 4 SE. The
/// autocorrelation ρ(k) at lag k steps is asserted within 5 of its Bartlett
/// standard error for an AR(1) with φ = e^{−dt/τ_m}:
/// Var ρ̂_k ≈ [(1+φ²)(1−φ^{2k})/(1−φ²) − 2kφ^{2k}] / n, n = E·N.
#[test]
fn stationary_mean_variance_and_autocorrelation() {
    let p = ActivityParams {
        sigma: 0.3,
        tau_m: 1.0,
        gamma0: 1.0,
    };
    let dt = 0.1;
    let steps = 20_000usize;
    let lags = [1usize, 5, 10, 20];
    let maxlag = 20usize;
    let mut t = tissue();
    let mut rng = Pcg64::seed_from_u64(7);
    let edges: Vec<EdgeId> = t.mesh.edges().collect();
    for &e in &edges {
        t.edge_tension[e.idx()] = stationary_draw(p.gamma0, p.sigma, &mut rng);
    }
    let ne = edges.len();
    // Ring buffer of the last maxlag+1 deviations of each edge.
    let mut hist = vec![0.0f64; ne * (maxlag + 1)];
    let mut sum = 0.0;
    let mut sum2 = 0.0;
    let mut cov = vec![0.0f64; lags.len()];
    let mut ncov = vec![0usize; lags.len()];
    let mut n = 0usize;
    for step in 0..steps {
        update_tensions(&mut t, &p, 100, dt, &mut rng);
        for (i, &e) in edges.iter().enumerate() {
            let x = t.edge_tension[e.idx()];
            let d = x - p.gamma0;
            sum += x;
            sum2 += d * d;
            n += 1;
            let row = &mut hist[i * (maxlag + 1)..(i + 1) * (maxlag + 1)];
            row[step % (maxlag + 1)] = d;
            for (j, &k) in lags.iter().enumerate() {
                if step >= k {
                    cov[j] += d * row[(step - k) % (maxlag + 1)];
                    ncov[j] += 1;
                }
            }
        }
    }
    let mean = sum / n as f64;
    let var = sum2 / n as f64 - (mean - p.gamma0).powi(2);
    let n_eff = ne as f64 * steps as f64 * dt / (2.0 * p.tau_m);
    let se_mean = p.sigma / n_eff.sqrt();
    let se_var = p.sigma.powi(2) * (2.0 / n_eff).sqrt();
    println!("mean {mean:.6} (SE {se_mean:.2e}), variance {var:.6} (SE {se_var:.2e})");
    assert!(
        (mean - p.gamma0).abs() < 4.0 * se_mean,
        "mean {mean} vs γ0 {} (4 SE = {})",
        p.gamma0,
        4.0 * se_mean
    );
    assert!(
        (var - p.sigma.powi(2)).abs() < 4.0 * se_var,
        "variance {var} vs σ² {} (4 SE = {})",
        p.sigma.powi(2),
        4.0 * se_var
    );
    let phi = (-dt / p.tau_m).exp();
    for (j, &k) in lags.iter().enumerate() {
        let rho = (cov[j] / ncov[j] as f64) / (sum2 / n as f64);
        let expect = (-(k as f64) * dt / p.tau_m).exp();
        let p2k = phi.powi(2 * k as i32);
        let bart = ((1.0 + phi * phi) * (1.0 - p2k) / (1.0 - phi * phi) - 2.0 * k as f64 * p2k)
            / ncov[j] as f64;
        let se = bart.sqrt();
        println!("lag {k}: ρ {rho:.5}, exp(−lag/τ) {expect:.5}, SE {se:.1e}");
        assert!(
            (rho - expect).abs() < 5.0 * se,
            "lag {k}: autocorrelation {rho} vs {expect} (5 SE = {})",
            5.0 * se
        );
    }
}

/// With λ = 0 no cell is living: every σ_e = 0 and each tension follows
/// γ0 + (γ − γ0) e^{−n dt/τ_m} exactly (to rounding), whatever the draws.
#[test]
fn necrotic_edges_relax_exactly() {
    let p = ActivityParams {
        sigma: 0.3,
        tau_m: 1.5,
        gamma0: 1.0,
    };
    let dt = 0.05;
    let mut t = tissue();
    let mut rng = Pcg64::seed_from_u64(3);
    let edges: Vec<EdgeId> = t.mesh.edges().collect();
    for &e in &edges {
        t.edge_tension[e.idx()] = stationary_draw(p.gamma0, 0.5, &mut rng);
    }
    let start = t.edge_tension.clone();
    for &e in &edges {
        assert_eq!(edge_sigma(&t.mesh, &t.layer, 0, p.sigma, e), 0.0);
    }
    let steps = 60;
    for _ in 0..steps {
        update_tensions(&mut t, &p, 0, dt, &mut rng);
    }
    let decay = (-(steps as f64) * dt / p.tau_m).exp();
    for &e in &edges {
        let expect = p.gamma0 + (start[e.idx()] - p.gamma0) * decay;
        let got = t.edge_tension[e.idx()];
        assert!((got - expect).abs() < 1e-12, "{e}: {got} vs {expect}");
    }
}

/// `edge_sigma` is σ exactly on edges next to a living cell; with some cells
/// marked necrotic, those edges relax deterministically while the others
/// fluctuate, and the living edges get the same draws as when every cell
/// lives (one normal per live edge per step, whatever σ_e).
#[test]
fn mixed_layers_and_random_stream_independent_of_layers() {
    let p = ActivityParams {
        sigma: 0.3,
        tau_m: 1.0,
        gamma0: 1.0,
    };
    let dt = 0.1;
    let lambda = 1;
    let mut mixed = tissue();
    // Make some cells necrotic: every cell with an even id goes to layer 2.
    let cells: Vec<_> = mixed.mesh.cells().collect();
    for &c in &cells {
        if c.idx() % 2 == 0 {
            mixed.layer[c.idx()] = spheroid::tissue::Layer::new(2);
        }
    }
    let living = |t: &Tissue, e: EdgeId| {
        t.mesh.edge_regions(e).iter().any(|r| match r {
            Region::Cell(c) => t.layer[c.idx()]
                .depth()
                .is_some_and(|l| (1..=lambda).contains(&l)),
            Region::Exterior => false,
        })
    };
    let edges: Vec<EdgeId> = mixed.mesh.edges().collect();
    let (live, dead): (Vec<EdgeId>, Vec<EdgeId>) = edges.iter().partition(|&&e| living(&mixed, e));
    assert!(
        !live.is_empty() && !dead.is_empty(),
        "{} / {}",
        live.len(),
        dead.len()
    );
    for &e in &edges {
        let want = if living(&mixed, e) { p.sigma } else { 0.0 };
        assert_eq!(
            edge_sigma(&mixed.mesh, &mixed.layer, lambda, p.sigma, e),
            want,
            "{e}"
        );
    }
    let mut all = tissue();
    let mut r1 = Pcg64::seed_from_u64(11);
    let mut r2 = Pcg64::seed_from_u64(11);
    for _ in 0..200 {
        update_tensions(&mut mixed, &p, lambda, dt, &mut r1);
        update_tensions(&mut all, &p, 100, dt, &mut r2);
    }
    for &e in &live {
        assert_eq!(
            mixed.edge_tension[e.idx()].to_bits(),
            all.edge_tension[e.idx()].to_bits(),
            "{e}"
        );
    }
    for &e in &dead {
        // Started at γ0 and never pushed: stays at γ0 exactly.
        assert_eq!(mixed.edge_tension[e.idx()], p.gamma0, "{e}");
    }
    let moved = live
        .iter()
        .filter(|&&e| (mixed.edge_tension[e.idx()] - p.gamma0).abs() > 1e-3)
        .count();
    assert!(
        moved > live.len() / 2,
        "only {moved} of {} living edges moved",
        live.len()
    );
}

#[test]
fn seeded_runs_are_reproducible() {
    let p = ActivityParams {
        sigma: 0.4,
        tau_m: 1.0,
        gamma0: 1.0,
    };
    let run = |seed: u64| {
        let mut t = tissue();
        let mut rng = Pcg64::seed_from_u64(seed);
        for _ in 0..100 {
            update_tensions(&mut t, &p, 1, 0.01, &mut rng);
        }
        t.edge_tension
    };
    let a = run(5);
    let b = run(5);
    let c = run(6);
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(a.iter().zip(&c).any(|(x, y)| x != y));
}

/// Tensions never go negative, in the update or in the stationary draw,
/// even when the law puts much weight below 0.
#[test]
fn tensions_are_clamped_at_zero() {
    let p = ActivityParams {
        sigma: 1.0,
        tau_m: 1.0,
        gamma0: 0.1,
    };
    let mut t = tissue();
    let mut rng = Pcg64::seed_from_u64(1);
    let mut zeros = 0usize;
    let mut total = 0usize;
    for _ in 0..200 {
        update_tensions(&mut t, &p, 100, 0.1, &mut rng);
        for e in t.mesh.edges() {
            let g = t.edge_tension[e.idx()];
            assert!(g >= 0.0, "{e}: {g}");
            zeros += (g == 0.0) as usize;
            total += 1;
        }
    }
    // The clamp is active: a sizeable fraction sits exactly at 0.
    assert!(zeros as f64 > 0.1 * total as f64, "{zeros} of {total}");
    let n = 100_000;
    let mut nz = 0usize;
    for _ in 0..n {
        let g = stationary_draw(0.0, 1.0, &mut rng);
        assert!(g >= 0.0);
        nz += (g == 0.0) as usize;
    }
    // P(N(0,1) < 0) = 1/2; SE of the fraction = 0.5/sqrt(n) ≈ 1.6e-3.
    let frac = nz as f64 / n as f64;
    assert!((frac - 0.5).abs() < 5.0 * 0.5 / (n as f64).sqrt(), "{frac}");
}

/// The stationary draw has mean γ0 and standard deviation σ_e (σ_e = 0.2,
/// γ0 = 1: clamping probability Φ(−5) ≈ 3e-7, negligible). 4 SE tolerances
/// with independent draws: SE(mean) = σ/√n, SE(var) = σ²√(2/n).
#[test]
fn stationary_draw_has_the_stationary_law() {
    let mut rng = Pcg64::seed_from_u64(9);
    let n = 200_000;
    let s = 0.2;
    let xs: Vec<f64> = (0..n).map(|_| stationary_draw(1.0, s, &mut rng)).collect();
    let mean = xs.iter().sum::<f64>() / n as f64;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    assert!((mean - 1.0).abs() < 4.0 * s / (n as f64).sqrt(), "{mean}");
    assert!(
        (var - s * s).abs() < 4.0 * s * s * (2.0 / n as f64).sqrt(),
        "{var}"
    );
    assert_eq!(stationary_draw(1.3, 0.0, &mut rng), 1.3);
}
