//! `spheroid compare` and `spheroid bench-solver`: first-order convergence
//! through the comparison's library function, the growing case, the memory
//! estimate of the factor, the new configuration keys, and the commands end
//! to end (files, exit codes, the refusal of a semi-implicit run that would
//! not fit in memory).
use spheroid::energy::EnergyParams;
use spheroid::experiments::compare::{
    case_start, compare, log_slope, max_dev_points, time_to_solution, Case, CompareOptions,
    CompareRow,
};
use spheroid::experiments::scaling::estimate_factor;
use spheroid::integrate::{LinearSolver, Scheme, SemiImplicit};
use spheroid::io::config::{Config, ImplicitSolver};
use spheroid::sim::SimParams;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn aggregate_path() -> String {
    spheroid::testkit::FIXTURE50.to_string()
}

fn aggregate() -> spheroid::mesh::Mesh {
    spheroid::io::vt3d::read(Path::new(&aggregate_path())).unwrap()
}

/// A smooth relaxation of aggregate50: weak face tensions, no line tension
/// and rearrangements effectively off (`l_th = 1e-6`), so that no event
/// happens over the compared time and every run keeps the reference's
/// topology.
fn smooth_config() -> Config {
    Config::default()
        .with_overrides(&[
            "mechanics.gamma_surface=0.1".into(),
            "mechanics.gamma_bulk=0.1".into(),
            "mechanics.gamma_lni=0.1".into(),
            "activity.gamma0=0.0".into(),
            "rearrangement.l_th=1e-6".into(),
            "rearrangement.l_new=1e-7".into(),
        ])
        .unwrap()
}

#[test]
fn the_mechanics_only_deviation_falls_at_first_order_in_dt() {
    let cfg = smooth_config();
    let dts = vec![2.5e-4, 5e-4, 1e-3, 2e-3];
    let opts = CompareOptions {
        cases: vec![Case::Relax],
        dts: dts.clone(),
        explicit_dts: None,
        t_end: 0.1,
        ref_dt: 1e-5,
        methods: vec![Scheme::EventLimited(LinearSolver::Direct)],
        budget_s: None,
    };
    let rows = compare(&cfg, &aggregate(), &opts, &mut |_| {}).unwrap();
    assert_eq!(rows.len(), 1 + dts.len());
    assert_eq!(rows[0].method, "reference");
    for r in &rows[1..] {
        assert!(r.completed && r.topology_match, "{r:?}");
        assert_eq!((r.i_to_h, r.h_to_i, r.divisions), (0, 0, 0));
        assert_eq!(r.factorizations, r.steps, "direct: one LLᵀ per step");
    }
    // First order in the RMS vertex deviation and in v. (The largest single
    // vertex deviation is not a smooth function of dt on the fixture: its
    // shortest edges, 0.0045 and 0.0085 long, make a few vertices stiff, so
    // the maximum is dominated by them and only bounded below.)
    let pts = max_dev_points(&rows, "relax", "implicit/direct");
    let series = |f: fn(&CompareRow) -> f64| -> Vec<(f64, f64)> {
        rows.iter()
            .filter(|r| r.method == "implicit/direct")
            .map(|r| (r.dt, f(r)))
            .collect()
    };
    for (name, pts) in [
        ("rms deviation", series(|r| r.rms_dev)),
        ("v deviation", series(|r| r.v_rel_dev.abs())),
    ] {
        let k = log_slope(&pts).unwrap();
        eprintln!("{name} {pts:?}, slope {k:.3}");
        assert!(
            (0.8..=1.2).contains(&k),
            "{name}: slope {k}, points {pts:?}"
        );
    }
    eprintln!("max deviation {pts:?}");
    assert!(
        pts.last().unwrap().1 > pts[0].1,
        "the largest vertex deviation does not grow with dt: {pts:?}"
    );
    // The deviations are small against the motion itself.
    let (mut sim, p) = case_start(&cfg, &aggregate(), Case::Relax);
    let start = sim.tissue.mesh.positions().to_vec();
    for _ in 0..100 {
        sim.step(&SimParams { dt: 1e-3, ..p }).unwrap();
    }
    let m = &sim.tissue.mesh;
    let moved = m
        .vertices()
        .map(|v| (m.pos(v) - start[v.idx()]).norm())
        .fold(0.0, f64::max);
    let worst = pts.iter().map(|p| p.1).fold(0.0, f64::max);
    assert!(moved > 20.0 * worst, "motion {moved}, deviation {worst}");
}

#[test]
fn the_growing_case_divides_and_flags_diverging_topologies() {
    let cfg = Config::default()
        .with_overrides(&[format!("mesh.initial=\"{}\"", aggregate_path())])
        .unwrap();
    let opts = CompareOptions {
        cases: vec![Case::Grow],
        dts: vec![2e-3, 2e-2],
        explicit_dts: None,
        t_end: 0.5,
        ref_dt: 1e-3,
        methods: vec![
            Scheme::Explicit,
            Scheme::EventLimited(LinearSolver::BlockJacobiPcg {
                tol: 1e-8,
                max_iter: 5000,
            }),
        ],
        budget_s: None,
    };
    let rows = compare(&cfg, &aggregate(), &opts, &mut |_| {}).unwrap();
    let reference = &rows[0];
    assert!(reference.divisions > 0, "no division: {reference:?}");
    for r in &rows[1..] {
        // Deviations exist exactly where the topology matches.
        assert_eq!(r.max_dev.is_finite(), r.topology_match, "{r:?}");
        assert!(r.v_rel_dev.is_finite() && r.energy_rel_dev.is_finite());
    }
    let semi: Vec<_> = rows
        .iter()
        .filter(|r| r.method.starts_with("implicit"))
        .collect();
    assert!(
        semi.iter().all(|r| r.completed && r.divisions > 0),
        "{semi:?}"
    );
    assert_eq!(semi[0].factorizations, 0, "block Jacobi does not factorize");
    assert!(semi.iter().all(|r| r.cg_iterations > 0));
    // The same start twice gives the same rows (the comparison is deterministic).
    let again = compare(&cfg, &aggregate(), &opts, &mut |_| {}).unwrap();
    for (a, b) in rows.iter().zip(&again) {
        assert_eq!((a.steps, a.divisions, a.v), (b.steps, b.divisions, b.v));
    }
    // Time to solution: only finished runs within the tolerance count.
    for t in time_to_solution(&rows, 0.01) {
        if let Some(dt) = t.dt {
            let r = rows
                .iter()
                .find(|r| r.method == t.method && r.dt == dt)
                .unwrap();
            assert!(r.completed && r.v_rel_dev <= 0.01);
        }
    }
}

#[test]
fn the_symbolic_estimate_is_the_factor_the_stepper_allocates() {
    let t = spheroid::biology::new_tissue(aggregate(), 1.0, 1);
    let p = EnergyParams::default();
    let est = estimate_factor(&t, &p).unwrap();
    let mut st = SemiImplicit::new(LinearSolver::Direct);
    st.limits = None;
    let mut tt = t.clone();
    st.step(&mut tt, &mut spheroid::energy::Mechanics::new(), &p, 1e-2)
        .unwrap();
    assert_eq!(est.nnz_l, st.factor_nnz());
    assert_eq!(est.nnz_a, st.hessian().nnz_lower());
    assert!(est.factor_bytes() >= 8 * est.nnz_l as u64);
    let big = est.scaled_to(10 * est.cells);
    assert!(
        big.nnz_l > 10 * est.nnz_l,
        "fill grows faster than the size"
    );
    let bj = LinearSolver::BlockJacobiPcg {
        tol: 1e-8,
        max_iter: 10,
    };
    let direct = Scheme::EventLimited(LinearSolver::Direct);
    assert!(est.run_bytes(&Scheme::EventLimited(bj)) < est.run_bytes(&direct));
}

#[test]
fn the_solver_keys_map_to_linear_solvers_and_bad_values_name_the_key() {
    let c = Config::default();
    assert_eq!(c.integrator.solver, ImplicitSolver::Woodbury);
    assert_eq!(c.scheme(), Scheme::Explicit);
    let event_limited = Scheme::EventLimited;
    for (name, want) in [
        // The error-controlled step, its keys' defaults its own.
        (
            "woodbury",
            Scheme::Controlled(spheroid::integrate::semi_implicit::Params::default()),
        ),
        (
            "woodbury_cg",
            Scheme::Controlled(spheroid::integrate::semi_implicit::Params {
                direct: false,
                ..Default::default()
            }),
        ),
        ("direct", event_limited(LinearSolver::Direct)),
        (
            "lagged",
            event_limited(LinearSolver::Lagged { refactor_every: 7 }),
        ),
        (
            "frozen_pcg",
            event_limited(LinearSolver::FrozenPcg {
                refactor_every: 7,
                tol: 1e-6,
                max_iter: 30,
            }),
        ),
        (
            "block_jacobi",
            event_limited(LinearSolver::BlockJacobiPcg {
                tol: 1e-6,
                max_iter: 5000,
            }),
        ),
    ] {
        let c = Config::default()
            .with_overrides(&[
                format!("integrator.solver={name}"),
                "integrator.refactor_every=7".into(),
                "integrator.cg_tol=1e-6".into(),
            ])
            .unwrap();
        assert_eq!(c.implicit_scheme(), want, "{name}");
        let implicit = c
            .clone()
            .with_overrides(&["integrator.kind=implicit".into()])
            .unwrap();
        assert_eq!(implicit.scheme(), want, "{name}");
        let back = Config::from_toml_str(&c.to_toml_string(), "x").unwrap();
        assert_eq!(back, c);
    }
    for (set, key) in [
        ("integrator.solver=cholmod", "integrator.solver"),
        ("integrator.refactor_every=0", "integrator.refactor_every"),
        ("integrator.cg_tol=0", "integrator.cg_tol"),
        ("integrator.cg_tol=1.5", "integrator.cg_tol"),
    ] {
        let e = Config::default()
            .with_overrides(&[set.to_string()])
            .unwrap_err();
        assert!(e.to_string().contains(key), "{set}: {e}");
    }
}

fn spheroid(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_spheroid"));
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("spawn spheroid")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spheroid-compare-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn compare_and_bench_solver_write_their_tables_and_plots() {
    let out = tmp("cmp");
    let init = format!("mesh.initial=\"{}\"", aggregate_path());
    let o = spheroid(
        &[
            "compare",
            "--out",
            out.to_str().unwrap(),
            "--set",
            &init,
            "--dt",
            "5e-3,2e-2",
            "--t-end",
            "0.05",
            "--ref-dt",
            "1e-3",
            "--solver",
            "all",
            "--quiet",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("compare.csv")).unwrap();
    let mut lines = csv.lines();
    let head = lines.next().unwrap();
    for col in [
        "case",
        "dt",
        "max_dev",
        "rms_dev",
        "energy_rel_dev",
        "v_rel_dev",
        "wall_s",
    ] {
        assert!(head.split(',').any(|c| c == col), "{col} missing: {head}");
    }
    for col in ["steps", "factorizations", "cg_iterations", "topology_match"] {
        assert!(head.split(',').any(|c| c == col), "{col} missing: {head}");
    }
    // 2 cases × (reference + (explicit + 4 solvers) × 2 dt).
    assert_eq!(lines.count(), 2 * (1 + 5 * 2));
    let svg = std::fs::read_to_string(out.join("compare.svg")).unwrap();
    assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"));
    assert!(out.join("time_to_solution.csv").exists());
    assert!(out.join("summary.json").exists());

    let b = tmp("bench");
    let o = spheroid(
        &[
            "bench-solver",
            "--out",
            b.to_str().unwrap(),
            "--sizes",
            "50,200",
            "--threads",
            "1",
            "--steps",
            "2",
            "--quiet",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(b.join("bench_solver.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(
        csv.lines().skip(1).all(|l| l.ends_with(',')),
        "nothing skipped: {csv}"
    );
    assert!(b.join("bench_solver.svg").exists());
    // A size whose factor does not fit is skipped with a message, not a crash.
    let o = spheroid(
        &[
            "bench-solver",
            "--out",
            b.to_str().unwrap(),
            "--sizes",
            "200",
            "--threads",
            "1",
            "--max-memory",
            "0.02",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("skipped"));
    let csv = std::fs::read_to_string(b.join("bench_solver.csv")).unwrap();
    assert!(csv.lines().nth(1).unwrap().contains("more than"), "{csv}");
    // The error-controlled step's table: one row per size and variant, with
    // its sizes and a finite cost against the explicit step.
    let o = spheroid(
        &[
            "bench-solver",
            "--woodbury",
            "--out",
            b.to_str().unwrap(),
            "--sizes",
            "50",
            "--threads",
            "1",
            "--steps",
            "2",
            "--quiet",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(b.join("woodbury.csv")).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 2, "{csv}");
    assert_eq!(rows[0][col("variant")], "direct");
    assert_eq!(rows[1][col("variant")], "cg");
    for r in &rows {
        let nnz_s: usize = r[col("nnz_s")].parse().unwrap();
        let per: f64 = r[col("explicit_steps_per_step")].parse().unwrap();
        assert!(nnz_s >= 50, "{csv}");
        assert!(per.is_finite() && per > 1.0, "{csv}");
    }
    // The direct step solves S by CG and keeps no factor of it; the CG
    // variant factorizes S.
    let cg: f64 = rows[0][col("cg_per_step")].parse().unwrap();
    assert!(cg >= 1.0, "{csv}");
    assert_eq!(rows[0][col("nnz_l_s")], "0");
    assert!(
        rows[1][col("nnz_l_s")].parse::<usize>().unwrap() > 0,
        "{csv}"
    );
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn a_semi_implicit_run_whose_factor_would_not_fit_is_refused_at_start() {
    let out = tmp("refused");
    // A semi-implicit run with `sets` under `SPHEROID_MEMORY_LIMIT = limit`.
    let run = |sets: &[&str], limit: &str| {
        let mut args = vec![
            "run",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--set",
            "integrator.kind=implicit",
        ];
        for s in sets {
            args.extend(["--set", s]);
        }
        spheroid(&args, &[("SPHEROID_MEMORY_LIMIT", limit)])
    };
    // Refused with exit code 2, a message with every one of `words`, and
    // nothing written.
    let refused = |o: std::process::Output, words: &[&str]| {
        let msg = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{msg}");
        assert!(words.iter().all(|w| msg.contains(w)), "{msg}");
        assert!(!out.exists(), "nothing written for a refused run");
    };
    // 200 MB "available": the default run grows to 2000 cells, whose direct
    // factor (about 1 GB) does not fit; block Jacobi keeps no factor.
    refused(
        run(&["integrator.solver=direct"], "200000000"),
        &["integrator.kind", "factor"],
    );
    let o = run(
        &[
            "integrator.solver=block_jacobi",
            "run.t_max=0.02",
            "integrator.dt=0.01",
        ],
        "200000000",
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&out);
    // The default error-controlled step fits in 200 MB at 2000 cells; at
    // 50 MB it is refused, by its own (linear) estimate.
    refused(
        run(&[], "50000000"),
        &["integrator.kind", "woodbury", "2000 cells"],
    );
    assert!(
        spheroid::io::config::memory_for_direct_step(2000) < 200_000_000,
        "the 2000-cell default fits in 200 MB"
    );
}

/// Issue 8 item 6 at 500 cells (about 2 minutes of CPU in release; the output of
/// `spheroid compare --stability --set mesh.cells=500 …` is committed in
/// `benches/results/stability_500/`).
#[test]
#[ignore = "about 2 minutes in release"]
fn semi_implicit_is_stable_at_10_and_100_times_the_explicit_limit_at_500_cells() {
    let cfg = Config::default()
        .with_overrides(&["mesh.cells=500".into()])
        .unwrap();
    let mesh = spheroid::init::generate(500, cfg.seed).unwrap();
    let dts = [1e-3, 1.5e-3, 2e-3, 2.5e-3, 3e-3, 4e-3, 6e-3];
    let (rows, limit) = spheroid::experiments::compare::stability_scan(
        &cfg,
        &mesh,
        &dts,
        cfg.implicit_scheme(),
        &[10.0, 100.0],
        0.2,
        &mut |r| eprintln!("{r:?}"),
    );
    let limit = limit.expect("explicit Euler stable at 1e-3");
    assert!(limit < 6e-3, "no explicit instability found below 6e-3");
    let semi: Vec<_> = rows
        .iter()
        .filter(|r| r.method.starts_with("implicit"))
        .collect();
    assert_eq!(semi.len(), 2);
    for r in semi {
        assert!(r.stable(), "{r:?}");
        assert!(r.min_volume > 0.0, "{r:?}");
    }
}
