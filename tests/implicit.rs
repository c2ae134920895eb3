//! The semi-implicit integrator: SPD systems at every step size, reuse of the
//! symbolic analysis, event limits, convergence to explicit Euler, stability
//! far beyond the explicit limit, and agreement of the linear solvers.
use spheroid::energy::{EnergyParams, Mechanics};
use spheroid::integrate::{EventLimits, Explicit, LinearSolver, SemiImplicit};
use spheroid::mesh::Vec3;
use spheroid::tissue::Tissue;

use spheroid::testkit::{fixture50 as aggregate, jiggle as perturb};

/// A smooth mechanics-only relaxation of aggregate50: preferred volumes drawn
/// in [1, 1.5], weak face tensions and no line tension. (With the default
/// tensions, edges of the aggregate shorter than `l_th` collapse within
/// `t ≈ 0.01`; without the run loop's I→H transitions the trajectory then
/// passes through zero-length edges, where the forces are not smooth and no
/// integrator has an order.)
fn relaxing() -> (Tissue, EnergyParams) {
    spheroid::testkit::relaxing50()
}

fn min_volume(t: &Tissue) -> f64 {
    t.mesh
        .cells()
        .map(|c| spheroid::geometry::cell_volume(&t.mesh, c))
        .fold(f64::INFINITY, f64::min)
}

fn max_deviation(a: &Tissue, b: &Tissue) -> f64 {
    a.mesh
        .vertices()
        .map(|v| (a.mesh.pos(v) - b.mesh.pos(v)).norm())
        .fold(0.0, f64::max)
}

#[test]
fn the_system_is_spd_at_every_step_size_on_stressed_and_perturbed_tissues() {
    let mut cases = Vec::new();
    let mut stressed = aggregate();
    for x in stressed.target_volume.iter_mut() {
        *x = 2.0;
    }
    for x in stressed.edge_tension.iter_mut() {
        *x = 10.0;
    }
    let strong = EnergyParams {
        gamma_surface: 9.0,
        gamma_bulk: 5.0,
        gamma_lni: 9.0,
        ..EnergyParams::default()
    };
    cases.push(("stressed", stressed, strong));
    for seed in 0..3 {
        let mut t = aggregate();
        perturb(&mut t, 0.3, seed);
        cases.push(("perturbed", t, EnergyParams::default()));
    }
    let mut st = SemiImplicit::new(LinearSolver::Direct);
    st.limits = None;
    let mut steps = 0;
    for (name, t, p) in &cases {
        for dt in [1e-4, 1e-3, 1e-2, 1e-1, 1.0] {
            let mut t = t.clone();
            let before = t.mesh.positions().to_vec();
            st.step(&mut t, &mut Mechanics::new(), p, dt)
                .unwrap_or_else(|e| panic!("{name}, dt {dt}: {e}"));
            steps += 1;
            let moved = t.mesh.positions().iter().zip(&before).any(|(a, b)| a != b);
            assert!(moved, "{name}, dt {dt}: nothing moved");
            assert!(t
                .mesh
                .positions()
                .iter()
                .all(|r| r.iter().all(|x| x.is_finite())));
        }
    }
    // Every case shares one topology: one symbolic analysis for all steps.
    assert_eq!(st.stats().analyses, 1);
    assert_eq!(st.stats().factorizations, steps);
}

#[test]
fn the_symbolic_analysis_is_redone_only_when_the_topology_changes() {
    let (mut t, p) = relaxing();
    let mut mech = Mechanics::new();
    let mut st = SemiImplicit::new(LinearSolver::Direct);
    st.limits = None;
    for _ in 0..4 {
        st.step(&mut t, &mut mech, &p, 1e-2).unwrap();
    }
    assert_eq!((st.stats().analyses, st.stats().factorizations), (1, 4));
    assert_eq!(st.hessian().pattern_builds(), 1);
    // A topological change (a vertex added and removed) invalidates both.
    let v = t.mesh.add_vertex(Vec3::new(0.0, 0.0, 0.0));
    t.mesh.remove_vertex(v);
    for _ in 0..3 {
        st.step(&mut t, &mut mech, &p, 1e-2).unwrap();
    }
    assert_eq!((st.stats().analyses, st.stats().factorizations), (2, 7));
    assert_eq!(st.hessian().pattern_builds(), 2);
    assert!(st.factor_nnz() >= st.hessian().nnz_lower());
}

/// Only one kind of limit switched on at a time.
fn only(limits: EventLimits) -> Option<EventLimits> {
    Some(limits)
}

fn no_limits() -> EventLimits {
    EventLimits {
        l_th: 0.01,
        seen_below: 0.01,
        edge_margin: 0.005,
        v_div: f64::INFINITY,
        volume_margin: 0.0,
        max_displacement: f64::INFINITY,
        monotone: false,
        max_halvings: 30,
    }
}

#[test]
fn a_cell_does_not_jump_past_the_division_volume() {
    let (mut t, p) = relaxing();
    let c = t.mesh.cells().next().unwrap();
    t.target_volume[c.idx()] = 4.0;
    let v0 = spheroid::geometry::cell_volume(&t.mesh, c);
    let dt = 1.0;
    // Without the limiter the cell overshoots the division volume 2.
    let mut free = t.clone();
    let mut st = SemiImplicit::new(LinearSolver::Direct);
    st.limits = None;
    st.step(&mut free, &mut Mechanics::new(), &p, dt).unwrap();
    let v_free = spheroid::geometry::cell_volume(&free.mesh, c);
    assert!(v_free > 2.5, "no jump to guard against: {v0} -> {v_free}");
    let mut st = SemiImplicit::new(LinearSolver::Direct);
    st.limits = only(EventLimits {
        v_div: 2.0,
        volume_margin: 0.01,
        ..no_limits()
    });
    st.step(&mut t, &mut Mechanics::new(), &p, dt).unwrap();
    let v1 = spheroid::geometry::cell_volume(&t.mesh, c);
    assert!(v1 > v0 && v1 <= 2.01, "{v0} -> {v1}");
    assert!(st.last_dt() < dt && st.stats().rejections > 0);
    assert!((t.time - st.last_dt()).abs() < 1e-15);
}

#[test]
fn an_edge_does_not_jump_through_the_rearrangement_threshold() {
    let mut t = aggregate();
    let p = EnergyParams::default();
    // The edge nearest 0.1 in length, pulled by a strong line tension. Along
    // the edge the line term has no curvature, so one linearly implicit step
    // moves its ends by about dt·γ and can take it through zero length.
    let e = t
        .mesh
        .edges()
        .min_by(|&a, &b| {
            let da = (t.mesh.edge_length(a) - 0.1).abs();
            let db = (t.mesh.edge_length(b) - 0.1).abs();
            da.total_cmp(&db)
        })
        .unwrap();
    t.edge_tension[e.idx()] = 30.0;
    let l0 = t.mesh.edge_length(e);
    let dir = |t: &Tissue| {
        let ed = t.mesh.edge(e);
        t.mesh.pos(ed.head) - t.mesh.pos(ed.tail)
    };
    let d0 = dir(&t);
    let dt = 0.1;
    let mut free = t.clone();
    let mut st = SemiImplicit::new(LinearSolver::Direct);
    st.limits = None;
    st.step(&mut free, &mut Mechanics::new(), &p, dt).unwrap();
    let l_free = free.mesh.edge_length(e);
    let jumped = l_free < 0.005 || dir(&free).dot(&d0) <= 0.0;
    assert!(jumped, "no jump to guard against: {l0} -> {l_free}");
    let mut st = SemiImplicit::new(LinearSolver::Direct);
    st.limits = only(no_limits());
    let mut mech = Mechanics::new();
    // Step until the edge is below the threshold: it is caught on the way.
    let mut l = l0;
    let mut steps = 0;
    while l >= 0.01 && steps < 100 {
        st.step(&mut t, &mut mech, &p, dt).unwrap();
        l = t.mesh.edge_length(e);
        steps += 1;
        assert!(dir(&t).dot(&d0) > 0.0, "step {steps}: the edge reversed");
    }
    assert!(
        (0.005..0.01).contains(&l),
        "edge length {l} after {steps} steps"
    );
    assert!(st.stats().rejections > 0);
}

/// Least-squares slope of log(err) against log(dt).
fn slope(dts: &[f64], errs: &[f64]) -> f64 {
    let pts: Vec<(f64, f64)> = dts.iter().copied().zip(errs.iter().copied()).collect();
    spheroid::experiments::compare::log_slope(&pts).unwrap_or(f64::NAN)
}

#[test]
fn the_trajectory_converges_to_explicit_euler_at_first_order() {
    let (t0, p) = relaxing();
    let t_end = 0.2;
    let mut reference = t0.clone();
    let mut mech = Mechanics::new();
    let mut ex = Explicit::new();
    for _ in 0..20_000 {
        ex.step(&mut reference, &mut mech, &p, 1e-5).unwrap();
    }
    let dts: [f64; 4] = [1e-2, 5e-3, 2.5e-3, 1.25e-3];
    // The direct solve each step, and a matrix lagged over 10 steps.
    for solver in [
        LinearSolver::Direct,
        LinearSolver::Lagged { refactor_every: 10 },
    ] {
        let mut errs = Vec::new();
        for dt in dts {
            let mut t = t0.clone();
            let mut st = SemiImplicit::new(solver);
            st.limits = None;
            for _ in 0..(t_end / dt).round() as usize {
                st.step(&mut t, &mut mech, &p, dt).unwrap();
            }
            errs.push(max_deviation(&t, &reference));
        }
        let k = slope(&dts, &errs);
        eprintln!("{solver}: max deviation {errs:?}, slope {k:.3}");
        assert!(
            (0.8..=1.2).contains(&k),
            "{solver}: slope {k}, errors {errs:?}"
        );
        // The motion over T is much larger than the error.
        assert!(max_deviation(&t0, &reference) > 10.0 * errs[3]);
    }
}

/// Explicit Euler is stable at `dt` if over `T = 0.5` the energy falls at
/// every step and no cell inverts.
fn explicit_stable(dt: f64) -> bool {
    let (mut t, p) = relaxing();
    let mut mech = Mechanics::new();
    let mut ex = Explicit::new();
    let mut last = f64::INFINITY;
    for _ in 0..(0.5 / dt).ceil() as usize {
        match ex.step(&mut t, &mut mech, &p, dt) {
            Ok(e) if e.total() < last => last = e.total(),
            _ => return false,
        }
    }
    min_volume(&t) > 0.0
}

/// Duration of the semi-implicit runs: the main phase of the relaxation. (Later,
/// near t ≈ 4.7 at 10×, an edge that slowly collapses towards zero length —
/// no I→H here — lets W rise by 1e-5 in one step.)
const T_IMPLICIT: f64 = 2.5;

#[test]
fn semi_implicit_is_stable_at_10_and_100_times_the_explicit_limit() {
    let grid: Vec<f64> = (0..16).map(|k| 1e-3 * 1.25f64.powi(k)).collect();
    let first_unstable = grid.iter().position(|&dt| !explicit_stable(dt)).unwrap();
    assert!(
        first_unstable > 0,
        "explicit unstable already at {}",
        grid[0]
    );
    let dt_exp = grid[first_unstable - 1];
    eprintln!(
        "largest stable explicit dt {dt_exp:.3e} (unstable at {:.3e})",
        grid[first_unstable]
    );
    for (factor, solver) in [
        (10.0, LinearSolver::Direct),
        (100.0, LinearSolver::Direct),
        (10.0, LinearSolver::Lagged { refactor_every: 10 }),
        (100.0, LinearSolver::Lagged { refactor_every: 10 }),
    ] {
        let dt = factor * dt_exp;
        let (mut t, p) = relaxing();
        let mut mech = Mechanics::new();
        let mut st = SemiImplicit::new(solver);
        st.limits = None;
        let mut last = f64::INFINITY;
        let steps = (T_IMPLICIT / dt).ceil() as usize;
        for k in 0..steps {
            let e = st.step(&mut t, &mut mech, &p, dt).unwrap().total();
            assert!(
                e < last,
                "{factor}× (dt {dt:.3e}), step {k}: W rose from {last} to {e}"
            );
            last = e;
            assert!(min_volume(&t) > 0.0, "{factor}×, step {k}: a cell inverted");
        }
        mech.prepare(&t, &p);
        let w_end = mech.energy(&t, &p).total();
        assert!(w_end < last);
        eprintln!("{solver} {factor}× (dt {dt:.3e}): {steps} steps, W {w_end:.4}");
    }
}

#[test]
fn the_linear_solvers_agree() {
    let mut t = aggregate();
    perturb(&mut t, 0.1, 4);
    let p = EnergyParams::default();
    let solvers = [
        LinearSolver::Direct,
        LinearSolver::FrozenPcg {
            refactor_every: 5,
            tol: 1e-10,
            max_iter: 50,
        },
        LinearSolver::BlockJacobiPcg {
            tol: 1e-10,
            max_iter: 2000,
        },
    ];
    let mut ends = Vec::new();
    for solver in solvers {
        let mut t = t.clone();
        let mut st = SemiImplicit::new(solver);
        st.limits = None;
        let mut mech = Mechanics::new();
        for _ in 0..8 {
            st.step(&mut t, &mut mech, &p, 1e-2).unwrap();
        }
        ends.push((t, *st.stats()));
    }
    for (t, stats) in &ends[1..] {
        let d = max_deviation(t, &ends[0].0);
        assert!(d < 1e-7, "{stats:?}: deviation {d:e}");
    }
    // The frozen factor served several steps.
    assert!(ends[1].1.factorizations < 8, "{:?}", ends[1].1);
    assert_eq!(ends[2].1.factorizations, 0);
}
