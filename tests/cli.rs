//! The command-line program end to end: a run writes every file of its
//! folder, bad input exits with code 2 and a one-line message.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn spheroid(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spheroid"))
        .args(args)
        .output()
        .expect("spawn spheroid")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spheroid-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn aggregate() -> String {
    spheroid::testkit::FIXTURE50.to_string()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The files named in the first column of the "A run's folder" table of
/// docs/outputs.md (`NNNNN` read as the first snapshot's number).
fn documented_run_folder_files() -> Vec<String> {
    let doc =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/outputs.md")).unwrap();
    let section = doc
        .split("\n## A run's folder")
        .nth(1)
        .expect("docs/outputs.md has a run-folder section");
    let section = section.split("\n## ").next().unwrap();
    let mut files = Vec::new();
    for row in section.lines().filter(|l| l.starts_with("| `")) {
        let first = row.split('|').nth(1).unwrap();
        for name in first.split('`').skip(1).step_by(2) {
            files.push(name.replace("NNNNN", "00000"));
        }
    }
    assert!(files.len() >= 10, "{files:?}");
    files
}

#[test]
fn a_growing_run_writes_every_output_file() {
    let out = tmp("run");
    let o = spheroid(&[
        "run",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--set",
        "run.target_cells=60",
        "--set",
        "run.output_every=2",
        "--set",
        "proliferation.k0=0.2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "config.toml",
        "timeseries.csv",
        "sides.csv",
        "timing.csv",
        "summary.json",
        "snapshots.pvd",
        "final.vt3d",
        "cross_section.svg",
        "cross_section.png",
        "view3d.svg",
        "view3d.png",
        "view3d_cut.svg",
        "view3d_cut.png",
        "checkpoint.cbor",
        "snapshots/snap_00000.vtu",
    ] {
        assert!(out.join(f).is_file(), "missing {f}");
    }
    // Every file of the documented run folder is there.
    for f in documented_run_folder_files() {
        assert!(
            out.join(&f).is_file(),
            "docs/outputs.md lists {f}, the run did not write it"
        );
    }
    // The PNGs are PNGs of their SVG's size (scaled).
    for f in ["cross_section", "view3d", "view3d_cut"] {
        let png = std::fs::read(out.join(format!("{f}.png"))).unwrap();
        let (w, h) = spheroid::analysis::raster::png_size(&png).expect("a PNG header");
        let svg = std::fs::read_to_string(out.join(format!("{f}.svg"))).unwrap();
        let s = spheroid::analysis::raster::PNG_SCALE as f64;
        let dim = |key: &str| {
            let at = svg.find(&format!(" {key}=\"")).unwrap() + key.len() + 3;
            let end = svg[at..].find('"').unwrap() + at;
            (svg[at..end].parse::<f64>().unwrap() * s).ceil() as u32
        };
        assert_eq!((w, h), (dim("width"), dim("height")), "{f}.png");
    }
    let ts = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert!(
        ts.starts_with("t,cells,living,necrotic,volume,area,v,S,energy,divisions,i_to_h,h_to_i")
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "finished");
    let cells = summary["cells"].as_u64().unwrap();
    assert!(cells >= 60, "{cells}");
    let divisions = summary["divisions"].as_u64().unwrap();
    let start = spheroid::io::vt3d::read(&out.join("final.vt3d")).unwrap();
    assert_eq!(start.n_cells() as u64, cells);
    // Each division adds one cell (generated start: cells − divisions cells).
    let first: Vec<&str> = ts.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(first[1].parse::<u64>().unwrap() + divisions, cells);
    // start.json: the generated start, its size, and its relaxation to rest.
    let start: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("start.json")).unwrap()).unwrap();
    assert_eq!(start["source"]["generated"]["cells"], 50, "{start}");
    assert_eq!(
        start["source"]["generated"]["seed"], summary["seed"],
        "{start}"
    );
    assert_eq!(
        start["cells"].as_u64().unwrap(),
        first[1].parse::<u64>().unwrap()
    );
    let relax = &start["relaxation"];
    let criterion = relax["max_force_criterion"].as_f64().unwrap();
    let r = &relax["report"];
    let (before, after) = (
        r["max_force_before"].as_f64().unwrap(),
        r["max_force"].as_f64().unwrap(),
    );
    assert!(after < before, "{start}");
    if r["reached"].as_bool().unwrap() {
        assert!(after <= criterion, "{start}");
    } else {
        assert!(after <= spheroid::relax::DEFAULT_ACCEPT_FORCE, "{start}");
    }
    assert!(r["steps"].as_u64().unwrap() > 0, "{start}");
    for key in [
        "v",
        "S",
        "side_histogram",
        "i_to_h",
        "h_to_i",
        "wall_seconds",
        "cpu_seconds",
        "steps",
        "t",
    ] {
        assert!(!summary[key].is_null(), "summary lacks {key}");
    }
    let v = summary["v"].as_f64().unwrap();
    assert!(v > 0.5 && v <= 1.0, "v = {v}");
    let svg = std::fs::read_to_string(out.join("cross_section.svg")).unwrap();
    assert!(
        svg.contains("<svg") && svg.contains("<path"),
        "no cells drawn"
    );
    // The snapshots are readable polyhedral VTU files.
    let m = spheroid::io::vtu::read(&out.join("snapshots/snap_00000.vtu")).unwrap();
    assert!(m.n_cells() >= 50);
    // The resolved config reloads to the same values.
    let cfg = spheroid::io::config::Config::load(Some(&out.join("config.toml")), &[]).unwrap();
    assert_eq!(cfg.run.target_cells, 60);
    // A second run into the same folder is refused: nothing is overwritten.
    let again = spheroid(&["run", "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(again.status.code(), Some(2));
    assert!(stderr(&again).contains("already exists"));
    // Analyze recomputes the measurements and draws the plots.
    let a = spheroid(&["analyze", out.to_str().unwrap(), "--quiet"]);
    assert!(a.status.success(), "{}", stderr(&a));
    assert!(out.join("analysis.csv").is_file());
    for f in [
        "plots/cells.svg",
        "plots/cells.png",
        "analysis/section_00000.svg",
        "analysis/section_00000.png",
        "analysis/view3d.svg",
        "analysis/view3d.png",
        "analysis/view3d_cut.svg",
        "analysis/view3d_cut.png",
    ] {
        assert!(out.join(f).is_file(), "analyze did not write {f}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn forces_prints_the_energy_terms_and_writes_one_row_per_vertex() {
    let out = tmp("forces");
    std::fs::create_dir_all(&out).unwrap();
    let csv = out.join("forces.csv");
    let o = spheroid(&["forces", &aggregate(), "--out", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (a, v, l, t) = (
        json["area"].as_f64().unwrap(),
        json["volume"].as_f64().unwrap(),
        json["line"].as_f64().unwrap(),
        json["total"].as_f64().unwrap(),
    );
    assert!((a + v + l - t).abs() < 1e-9 * t);
    // Volumes 0.96–0.99 against V0 = 1 with κ = 100: between 50·100·0.01² and 50·100·0.04².
    assert!(v > 0.5 && v < 8.0, "{v}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("vertex,fx,fy,fz"));
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 232);
    // Forces sum to zero (translation invariance).
    let mut s = [0.0f64; 3];
    for r in &rows {
        let f: Vec<f64> = r.split(',').skip(1).map(|x| x.parse().unwrap()).collect();
        for k in 0..3 {
            s[k] += f[k];
        }
    }
    assert!(s.iter().all(|x| x.abs() < 1e-9), "{s:?}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn convert_round_trips_between_vt3d_and_vtu() {
    let out = tmp("convert");
    std::fs::create_dir_all(&out).unwrap();
    let vtu = out.join("a.vtu");
    let back = out.join("b.vt3d");
    assert!(spheroid(&["convert", &aggregate(), vtu.to_str().unwrap()])
        .status
        .success());
    assert!(
        spheroid(&["convert", vtu.to_str().unwrap(), back.to_str().unwrap()])
            .status
            .success()
    );
    let a = spheroid::io::vt3d::read(Path::new(&aggregate())).unwrap();
    let b = spheroid::io::vt3d::read(&back).unwrap();
    assert_eq!(a.n_cells(), b.n_cells());
    assert_eq!(a.n_faces(), b.n_faces());
    let va: f64 = a
        .cells()
        .map(|c| spheroid::geometry::cell_volume(&a, c))
        .sum();
    let vb: f64 = b
        .cells()
        .map(|c| spheroid::geometry::cell_volume(&b, c))
        .sum();
    assert!((va - vb).abs() < 1e-10 * va);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn init_generates_a_valid_seeded_aggregate() {
    let out = tmp("init");
    std::fs::create_dir_all(&out).unwrap();
    let a = out.join("a.vt3d");
    let b = out.join("b.vt3d");
    for p in [&a, &b] {
        let o = spheroid(&[
            "init",
            "--cells",
            "120",
            "--seed",
            "7",
            "--out",
            p.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let m = spheroid::io::vt3d::read(&a).unwrap();
    assert!((96..=144).contains(&m.n_cells()), "{}", m.n_cells());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_input_exits_with_code_2_and_names_the_problem() {
    let out = tmp("bad");
    std::fs::create_dir_all(&out).unwrap();
    let cfg = out.join("bad.toml");
    std::fs::write(&cfg, "[mechanics]\ngama_lni = 9\n").unwrap();
    let run_out = out.join("r");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                "run".into(),
                cfg.display().to_string(),
                "--out".into(),
                run_out.display().to_string(),
            ],
            "mechanics.gama_lni",
        ),
        (
            vec![
                "run".into(),
                "--out".into(),
                run_out.display().to_string(),
                "--set".into(),
                "integrator.dt=-1".into(),
            ],
            "integrator.dt",
        ),
        (
            vec![
                "run".into(),
                "--out".into(),
                run_out.display().to_string(),
                "--set".into(),
                "mesh.initial=/nonexistent.vt3d".into(),
            ],
            "/nonexistent.vt3d",
        ),
        (
            vec![
                "convert".into(),
                "/nonexistent.vt3d".into(),
                out.join("x.vtu").display().to_string(),
            ],
            "/nonexistent.vt3d",
        ),
        (
            vec![
                "convert".into(),
                aggregate(),
                out.join("x.obj").display().to_string(),
            ],
            "x.obj",
        ),
        (
            vec![
                "forces".into(),
                cfg.display().to_string(),
                "--out".into(),
                out.join("f.csv").display().to_string(),
            ],
            "bad.toml",
        ),
        (
            vec![
                "init".into(),
                "--cells".into(),
                "0".into(),
                "--out".into(),
                out.join("z.vt3d").display().to_string(),
            ],
            "--cells",
        ),
        (
            vec!["resume".into(), out.join("nothing").display().to_string()],
            "checkpoint",
        ),
        (vec!["frobnicate".into()], "frobnicate"),
    ];
    for (args, needle) in cases {
        let refs: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
        let o = spheroid(&refs);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    assert!(!run_out.exists(), "a failed run left a folder behind");
    let _ = std::fs::remove_dir_all(&out);
}

/// A long growth: the default configuration grown to
/// 300 cells, every invariant checked at every output (and on reading
/// `final.vt3d` back).
#[test]
fn the_default_run_grows_a_valid_spheroid_to_300_cells() {
    let out = tmp("grow300");
    let o = spheroid(&[
        "run",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--threads",
        "2",
        "--set",
        "run.target_cells=300",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "finished");
    assert!(summary["cells"].as_u64().unwrap() >= 300);
    assert!(summary["divisions"].as_u64().unwrap() >= 240);
    let m = spheroid::io::vt3d::read(&out.join("final.vt3d")).unwrap();
    assert!(m.n_cells() >= 300);
    let layers = spheroid::biology::layers(&m);
    // λ = 1: a necrotic core has formed.
    assert!(m
        .cells()
        .any(|c| layers[c.idx()].depth().is_some_and(|l| l > 1)));
    let _ = std::fs::remove_dir_all(&out);
}

/// `init --threads` relaxes on a pool (the same mesh, byte for byte), a pool
/// of no threads is refused, and `run` refuses a folder in use before it
/// generates and relaxes its start (which shows its progress, so stderr would
/// say "relaxed"): at 2000 cells that relaxation takes half a minute. What a
/// run that stopped before its first output leaves is an empty folder, and
/// a failed start removes the folder the run made.
#[test]
fn init_relaxes_on_threads_and_run_checks_its_folder_before_relaxing() {
    let out = tmp("init_threads");
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    let (a, b) = (out.join("a.vt3d"), out.join("b.vt3d"));
    let o = spheroid(&["init", "--cells", "60", "--out", a.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let args = ["init", "--cells", "60", "--threads", "2", "--quiet"];
    let o = spheroid(&[&args[..], &["--out", b.to_str().unwrap()]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let o = spheroid(&["init", "--cells", "60", "--threads", "0", "--out", "x.vt3d"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--threads"), "{}", stderr(&o));
    let busy = out.join("busy");
    std::fs::create_dir_all(&busy).unwrap();
    std::fs::write(busy.join("mine.txt"), "a user's file").unwrap();
    let o = spheroid(&[
        "run",
        "--out",
        busy.to_str().unwrap(),
        "--set",
        "mesh.cells=2000",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(err.contains("already exists"), "{err}");
    assert!(!err.contains("relaxed"), "relaxed before checking: {err}");
    assert_eq!(
        std::fs::read_to_string(busy.join("mine.txt")).unwrap(),
        "a user's file"
    );
    // What a run stopped while relaxing its start leaves (its lock file and
    // an empty snapshots folder) is taken as an empty folder.
    let left = out.join("left");
    std::fs::create_dir_all(left.join("snapshots")).unwrap();
    std::fs::write(left.join(".lock"), "12345\n").unwrap();
    let o = spheroid(&[
        "run",
        "--out",
        left.to_str().unwrap(),
        "--set",
        "run.t_max=0.002",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(left.join("summary.json").is_file());
    // A start that cannot be read removes the folder the run made for it.
    let gone = out.join("gone");
    let o = spheroid(&[
        "run",
        "--out",
        gone.to_str().unwrap(),
        "--set",
        "mesh.initial=no_such_mesh.vt3d",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!gone.exists(), "a failed start left its folder behind");
    let _ = std::fs::remove_dir_all(&out);
}
