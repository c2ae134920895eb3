//! `spheroid compare` and `spheroid bench-solver`: first-order convergence
//! through the comparison's library function, the growing case, the
//! semi-implicit step's own counters, its stability on the steps it takes,
//! the integrator keys (`"auto"` among them), and the commands end to end
//! (files, exit codes, the refusal of a semi-implicit run that would not fit
//! in memory).
use spheroid::experiments::compare::{
    case_start, compare, log_slope, max_dev_points, time_to_solution, Case, CompareOptions,
    CompareRow,
};
use spheroid::integrate::semi_implicit::{self, SSolver};
use spheroid::integrate::Scheme;
use spheroid::io::config::Config;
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
    let dts = vec![6.25e-5, 1.25e-4, 2.5e-4, 5e-4];
    let opts = CompareOptions {
        cases: vec![Case::Relax],
        dts: dts.clone(),
        explicit_dts: None,
        t_end: 0.1,
        ref_dt: 2.5e-6,
        methods: vec![cfg.implicit_scheme()],
        budget_s: None,
    };
    let rows = compare(&cfg, &aggregate(), &opts, &mut |_| {}).unwrap();
    assert_eq!(rows.len(), 1 + dts.len());
    assert_eq!(rows[0].method, "reference");
    for r in &rows[1..] {
        assert!(r.completed && r.topology_match, "{r:?}");
        assert_eq!((r.i_to_h, r.h_to_i, r.divisions), (0, 0, 0));
        // The step pinned to dt: every step dt long, none rejected; S by CG
        // (the default at κ_V = 10²), two solves per step.
        assert_eq!(r.steps, (0.1 / r.dt).round() as u64, "{r:?}");
        assert!((r.mean_dt - r.dt).abs() < 1e-9 * r.dt, "{r:?}");
        assert_eq!((r.rejected_failure, r.rejected_error), (0, 0), "{r:?}");
        assert!(r.cg_iterations >= 2 * r.steps, "{r:?}");
        assert_eq!((r.factorizations, r.analyses), (0, 0), "{r:?}");
    }
    // First order in v. (The vertex deviations are not a power of dt on the
    // fixture: a few vertices by its shortest edges, 0.0045 and 0.0085 long,
    // deviate by ≈ 2e-6 whatever the step, with explicit Euler as well, so
    // the RMS and the largest vertex deviation are only bounded and growing.)
    let pts = max_dev_points(&rows, "relax", "semi-implicit");
    let series = |f: fn(&CompareRow) -> f64| -> Vec<(f64, f64)> {
        rows.iter()
            .filter(|r| r.method == "semi-implicit")
            .map(|r| (r.dt, f(r)))
            .collect()
    };
    let v = series(|r| r.v_rel_dev.abs());
    let k = log_slope(&v).unwrap();
    eprintln!("v deviation {v:?}, slope {k:.3}");
    assert!(
        (0.8..=1.2).contains(&k),
        "v deviation: slope {k}, points {v:?}"
    );
    let rms = series(|r| r.rms_dev);
    eprintln!("rms deviation {rms:?}");
    assert!(
        rms.windows(2).all(|w| w[1].1 > w[0].1),
        "the RMS deviation does not grow with dt: {rms:?}"
    );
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
        dts: vec![1e-3, 2e-3],
        explicit_dts: None,
        t_end: 0.5,
        ref_dt: 1e-3,
        methods: vec![Scheme::Explicit, cfg.implicit_scheme()],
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
        .filter(|r| r.method == "semi-implicit")
        .collect();
    assert!(
        semi.iter().all(|r| r.completed && r.divisions > 0),
        "{semi:?}"
    );
    assert!(semi
        .iter()
        .all(|r| r.cg_iterations > 0 && r.factorizations == 0));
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

/// The counters a comparison reports are the semi-implicit step's own, for
/// either solver of `S`: with the Cholesky one numeric factorization per
/// step (the step pinned: one trial each) on a kept analysis, and no CG.
#[test]
fn the_default_steps_counters_are_its_own() {
    let cfg = smooth_config();
    let cholesky = cfg
        .clone()
        .with_overrides(&["integrator.s_solver=cholesky".into()])
        .unwrap();
    let opts = |m: Scheme| CompareOptions {
        cases: vec![Case::Relax],
        dts: vec![2e-3],
        explicit_dts: None,
        t_end: 0.05,
        ref_dt: 1e-3,
        methods: vec![m],
        budget_s: None,
    };
    let rows = compare(
        &cfg,
        &aggregate(),
        &opts(cholesky.implicit_scheme()),
        &mut |_| {},
    )
    .unwrap();
    let r = &rows[1];
    assert!(r.completed, "{r:?}");
    assert_eq!(r.steps, 25);
    assert_eq!(r.factorizations, r.steps, "{r:?}");
    assert_eq!(r.cg_iterations, 0, "{r:?}");
    assert!((1..=2).contains(&r.analyses), "the analysis is kept: {r:?}");
    // Explicit Euler has none of them.
    let rows = compare(&cfg, &aggregate(), &opts(Scheme::Explicit), &mut |_| {}).unwrap();
    let r = &rows[1];
    assert_eq!(
        (
            r.rejected_failure,
            r.rejected_error,
            r.cg_iterations,
            r.factorizations
        ),
        (0, 0, 0, 0)
    );
    assert_eq!(r.steps, 25);
}

/// The stability claim on the steps actually taken: at κ_V = 10⁴, where the
/// volume term bounds explicit Euler's step, the semi-implicit step pinned to
/// 10× and 100× the largest stable explicit step takes every step that long
/// (the smallest step taken is checked, not the step asked for) and relaxes
/// the aggregate with the energy falling at every step and no inverted cell.
#[test]
fn the_semi_implicit_step_is_stable_at_10_and_100_times_the_explicit_limit() {
    let cfg = Config::default()
        .with_overrides(&["mechanics.kappa_v=1e4".into()])
        .unwrap();
    let dts: Vec<f64> = (0..8).map(|k| 1e-5 * 2f64.powi(k)).collect();
    let (rows, limit) = spheroid::experiments::compare::stability_scan(
        &cfg,
        &aggregate(),
        &dts,
        cfg.implicit_scheme(),
        &[10.0, 100.0],
        0.05,
        &mut |r| eprintln!("{r:?}"),
    );
    let limit = limit.expect("explicit Euler stable at 1e-5");
    assert!(
        limit < dts[dts.len() - 1],
        "no explicit instability found up to {:e}",
        dts[dts.len() - 1]
    );
    let semi: Vec<_> = rows
        .iter()
        .filter(|r| r.method == "semi-implicit")
        .collect();
    assert_eq!(semi.len(), 2);
    for (r, k) in semi.iter().zip([10.0, 100.0]) {
        assert!(r.stable(), "{r:?}");
        assert!(r.min_volume > 0.0, "{r:?}");
        assert!(
            r.min_dt >= k * limit * (1.0 - 1e-9),
            "{k}× the limit asked, {:e} taken: {r:?}",
            r.min_dt
        );
    }
}

/// `integrator.kind = "auto"` by the map: explicit Euler at the published
/// κ_V = 10² (at its configured step), explicit Euler at its measured stable
/// bound where the configured step would be unstable, the semi-implicit step
/// where the map says it is cheaper, its `S` by CG (the default of
/// `integrator.s_solver`); removed keys and bad values are input errors naming
/// the key.
#[test]
fn the_integrator_keys_and_auto_pick_by_the_map() {
    let c = Config::default();
    assert_eq!(c.scheme(), Scheme::Explicit);
    let with = |sets: &[&str]| {
        Config::default()
            .with_overrides(&sets.iter().map(|s| s.to_string()).collect::<Vec<_>>())
            .unwrap()
    };
    let auto = with(&["integrator.kind=auto"]);
    assert_eq!(auto.scheme(), Scheme::Explicit);
    assert_eq!(auto.dt(), 1e-3);
    let line = auto.auto_choice().to_string();
    assert!(line.contains("picked explicit"), "{line}");
    let bound = spheroid::integrate::auto::explicit_stable_dt(1e3);
    let stiff = with(&["integrator.kind=auto", "mechanics.kappa_v=1e3"]);
    assert_eq!(stiff.scheme(), Scheme::Explicit);
    assert!(bound < 1e-3 && stiff.dt() == bound, "{}", stiff.dt());
    let k = spheroid::integrate::auto::SEMI_IMPLICIT_FROM_KAPPA;
    for kappa in [k, 1e6] {
        let c = with(&[
            "integrator.kind=auto",
            &format!("mechanics.kappa_v={kappa}"),
        ]);
        let Scheme::SemiImplicit(p) = c.scheme() else {
            panic!("κ_V = {kappa}: {:?}", c.scheme())
        };
        assert_eq!(p.s_solver, SSolver::Cg);
        assert_eq!(c.dt(), 1e-3);
        let line = c.auto_choice().to_string();
        assert!(line.contains("picked semi-implicit"), "{line}");
        // dt_min at most 1e-3/κ_V: the default 1e-7 at 10⁴, 1e-9 at 10⁶.
        let floor = spheroid::integrate::auto::DT_MIN_KAPPA / kappa;
        assert_eq!(p.dt_min, semi_implicit::DEFAULT_DT_MIN.min(floor));
        assert_eq!(
            line.contains("lowered"),
            floor < semi_implicit::DEFAULT_DT_MIN,
            "{line}"
        );
    }
    let c = with(&[
        "integrator.kind=auto",
        "mechanics.kappa_v=1e6",
        "integrator.dt_min=1e-10",
    ]);
    let Scheme::SemiImplicit(p) = c.scheme() else {
        panic!("{:?}", c.scheme())
    };
    assert_eq!(p.dt_min, 1e-10, "a smaller configured dt_min was raised");
    let below = with(&[
        "integrator.kind=auto",
        &format!("mechanics.kappa_v={}", 0.99 * k),
    ]);
    assert_eq!(below.scheme(), Scheme::Explicit);
    // The semi-implicit step's keys.
    let c = with(&[
        "integrator.kind=implicit",
        "integrator.s_solver=cholesky",
        "integrator.error_tol=2e-3",
    ]);
    assert_eq!(
        c.scheme(),
        Scheme::SemiImplicit(semi_implicit::Params {
            s_solver: SSolver::Cholesky,
            error_tol: 2e-3,
            ..Default::default()
        })
    );
    let back = Config::from_toml_str(&c.to_toml_string(), "x").unwrap();
    assert_eq!(back, c);
    for (set, key) in [
        ("integrator.s_solver=lu", "integrator.s_solver"),
        ("integrator.s_solver=auto", "integrator.s_solver"),
        ("integrator.kind=fast", "integrator.kind"),
        ("integrator.solver=woodbury", "integrator.solver"),
        ("integrator.refactor_every=7", "integrator.refactor_every"),
    ] {
        let e = Config::default()
            .with_overrides(&[set.to_string()])
            .unwrap_err();
        assert!(e.to_string().contains(key), "{set}: {e}");
    }
}

/// A stiff configuration that explodes with explicit Euler at the published
/// dt = 1e-3 runs with `integrator.kind = "auto"`, and its summary and log
/// say what was picked and why.
#[test]
fn auto_runs_a_stiff_configuration_that_explodes_at_the_published_step() {
    let out = tmp("auto");
    let init = format!("mesh.initial=\"{}\"", aggregate_path());
    let run = |kind: &str| {
        let kind = format!("integrator.kind={kind}");
        spheroid(
            &[
                "run",
                "--out",
                out.to_str().unwrap(),
                "--set",
                &init,
                "--set",
                "mechanics.kappa_v=1e4",
                "--set",
                &kind,
                "--set",
                "run.t_max=0.05",
                "--set",
                "run.output_every=0.05",
            ],
            &[],
        )
    };
    let o = run("explicit");
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success(),
        "explicit Euler at 1e-3 and κ_V = 1e4 ran"
    );
    assert!(log.contains("exploding"), "{log}");
    let _ = std::fs::remove_dir_all(&out);
    let o = run("auto");
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    assert!(
        log.contains("integrator.kind = \"auto\" picked semi-implicit"),
        "{log}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "finished");
    assert_eq!(s["integrator"]["kind"], "implicit");
    let picked = s["integrator"]["picked"].as_str().unwrap();
    assert!(picked.contains("mechanics.kappa_v"), "{s}");
    assert!(s["integrator"]["semi_implicit_steps"].as_u64().unwrap() > 0);
    let _ = std::fs::remove_dir_all(&out);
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
            "1e-3,2e-3",
            "--t-end",
            "0.05",
            "--ref-dt",
            "1e-3",
            "--quiet",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("compare.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "case",
        "dt",
        "max_dev",
        "rms_dev",
        "energy_rel_dev",
        "v_rel_dev",
        "wall_s",
        "steps",
        "mean_dt",
        "rejected_failure",
        "rejected_error",
        "cg_iterations",
        "factorizations",
        "topology_match",
    ] {
        assert!(head.contains(&col), "{col} missing: {head:?}");
    }
    // 2 cases × (reference + (explicit + semi-implicit) × 2 dt).
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2 * (1 + 2 * 2));
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    for r in rows.iter().filter(|r| r[col("method")] == "semi-implicit") {
        let cg: u64 = r[col("cg_iterations")].parse().unwrap();
        assert!(cg > 0, "the semi-implicit step's CG iterations: {r:?}");
    }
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
            "50",
            "--kappa",
            "1e2,1e6",
            "--steps",
            "3",
            "--warmup",
            "2",
            "--quiet",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(b.join("bench_solver.csv")).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    // One row per κ_V and solver of S.
    assert_eq!(rows.len(), 4, "{csv}");
    for r in &rows {
        let num = |c: &str| r[col(c)].parse::<f64>().unwrap();
        assert!(num("nnz_s") >= 50.0 && num("unknowns") > 0.0, "{csv}");
        let per = num("explicit_steps_per_step");
        assert!(per.is_finite() && per > 1.0, "{csv}");
        assert!(num("steps") >= 3.0 && num("peak_rss_mb") > 0.0, "{csv}");
        match r[col("s_solver")] {
            "cg" => {
                assert!(num("cg_per_solve") >= 1.0, "{csv}");
                assert_eq!((num("nnz_l"), num("factorizations")), (0.0, 0.0), "{csv}");
            }
            "cholesky" => {
                assert_eq!(num("cg_per_solve"), 0.0, "{csv}");
                assert!(num("nnz_l") >= num("nnz_s"), "{csv}");
                assert!(num("nnz_p") >= num("nnz_s"), "{csv}");
                assert!(num("factorizations") >= num("steps"), "{csv}");
            }
            s => panic!("solver {s}"),
        }
    }
    assert!(b.join("bench_solver.svg").exists());
    // A size that does not fit is skipped with a message, not a crash.
    let o = spheroid(
        &[
            "bench-solver",
            "--out",
            b.to_str().unwrap(),
            "--sizes",
            "200",
            "--max-memory",
            "0.001",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("skipped"));
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn a_semi_implicit_run_that_would_not_fit_is_refused_at_start() {
    let out = tmp("refused");
    let o = spheroid(
        &[
            "run",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--set",
            "integrator.kind=implicit",
        ],
        &[("SPHEROID_MEMORY_LIMIT", "50000000")],
    );
    // The default run grows to 2000 cells: refused at 50 MB by the
    // semi-implicit step's own (linear) estimate, with exit code 2 and
    // nothing written.
    let msg = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{msg}");
    assert!(
        msg.contains("integrator.kind") && msg.contains("2000 cells"),
        "{msg}"
    );
    assert!(!out.exists(), "nothing written for a refused run");
    assert!(
        spheroid::io::config::memory_for_direct_step(2000) < 200_000_000,
        "the 2000-cell default fits in 200 MB"
    );
}
