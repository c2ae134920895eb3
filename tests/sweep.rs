//! `spheroid sweep` and `spheroid collect`, end to end with tiny runs
//! (the 50-cell aggregate grown to a few more cells or for 3 time units).

use spheroid::study::{derive_seed, shard_indices, Manifest, Sweep};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const AGG: &str = spheroid::testkit::FIXTURE50;
const BIN: &str = env!("CARGO_BIN_EXE_spheroid");

/// A 2 × 2 grid × `replicas` of tiny runs, plus `extra` appended to the file.
fn sweep_text(replicas: u32, extra: &str) -> String {
    format!(
        "replicas = {replicas}\n[base]\nseed = 5\n[base.mesh]\ninitial = \"{AGG}\"\n\
         [base.proliferation]\nk0 = 0.5\n[base.run]\ntarget_cells = 54\nt_max = 3.0\noutput_every = 1.0\ncheckpoint_every = 1.0\n\
         [grid]\n\"proliferation.lambda\" = [1, 2]\n\"mechanics.gamma_lni\" = [1.0, 9]\n{extra}"
    )
}

fn write_sweep(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("s.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn spheroid(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("the spheroid binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn manifest(out: &Path) -> Manifest {
    serde_json::from_slice(&std::fs::read(out.join("sweep.json")).unwrap()).unwrap()
}

fn summary(folder: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(folder.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn expansion_names_seeds_and_configs() {
    let tmp = tempfile::tempdir().unwrap();
    let file = write_sweep(
        tmp.path(),
        &sweep_text(
            3,
            "[[point]]\n\"mechanics.gamma_surface\" = 2.0\n\"mechanics.gamma_lni\" = 9.0\n",
        ),
    );
    let out = tmp.path().join("out");
    let o = spheroid(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--expand-only",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = manifest(&out);
    let names: Vec<&str> = m.points.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "gamma_lni=1_lambda=1",
            "gamma_lni=1_lambda=2",
            "gamma_lni=9_lambda=1",
            "gamma_lni=9_lambda=2",
            "gamma_lni=9_gamma_surface=2"
        ]
    );
    assert_eq!(m.runs.len(), 15);
    assert_eq!(
        m.keys,
        [
            "mechanics.gamma_lni",
            "mechanics.gamma_surface",
            "proliferation.lambda"
        ]
    );
    // The extra point's values for keys it does not set come from [base] (the defaults here).
    assert_eq!(m.points[4].values["proliferation.lambda"], 1);
    assert_eq!(m.points[0].values["mechanics.gamma_surface"], 1.0);
    let seeds: BTreeSet<u64> = m.runs.iter().map(|r| r.seed).collect();
    assert_eq!(seeds.len(), 15, "every run has its own seed");
    for r in &m.runs {
        let p = &m.points[r.point];
        assert_eq!(r.folder, format!("{}/rep{:02}", p.name, r.replica));
        assert_eq!(r.seed, derive_seed(5, &p.name, r.replica));
        let cfg =
            spheroid::io::config::Config::load(Some(&out.join(&r.folder).join("config.toml")), &[])
                .unwrap();
        assert_eq!(cfg.seed, r.seed);
        assert_eq!(cfg.run.target_cells, 54);
        let lni = p.values["mechanics.gamma_lni"].as_f64().unwrap();
        assert_eq!(cfg.mechanics.gamma_lni, lni);
    }
    // Deterministic: the same file expands to the same folders anywhere.
    let out2 = tmp.path().join("out2");
    let o = spheroid(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
        "--expand-only",
    ]);
    assert!(o.status.success());
    assert_eq!(manifest(&out2).runs, m.runs);
    let f = &m.runs[7].folder;
    assert_eq!(
        std::fs::read(out.join(f).join("config.toml")).unwrap(),
        std::fs::read(out2.join(f).join("config.toml")).unwrap()
    );
    // Adding a grid value leaves the seeds of the points already there unchanged.
    let bigger = Sweep::parse(&sweep_text(3, "").replace("[1, 2]", "[1, 2, 3]"), &file).unwrap();
    let before = Sweep::parse(&sweep_text(3, ""), &file).unwrap();
    let seed_of = |s: &Sweep, folder: &str| {
        s.runs()
            .into_iter()
            .find(|r| r.folder == folder)
            .map(|r| r.seed)
    };
    assert_eq!(
        seed_of(&bigger, "gamma_lni=9_lambda=2/rep01"),
        seed_of(&before, "gamma_lni=9_lambda=2/rep01")
    );
    // A different sweep in the same folder is refused.
    let other = write_sweep(tmp.path(), &sweep_text(2, ""));
    let o = spheroid(&[
        "sweep",
        other.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--expand-only",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("different sweep"), "{}", stderr(&o));
}

#[test]
fn bad_sweep_files_name_the_file_and_key() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    for (text, key) in [
        (sweep_text(2, "colour = 3\n"), "colour"),
        (
            sweep_text(2, "").replace("mechanics.gamma_lni", "mechanics.gamma_lin"),
            "gamma_lin",
        ),
        (
            sweep_text(2, "").replace("[1.0, 9]", "[1.0, -9]"),
            "mechanics.gamma_lni",
        ),
        (
            sweep_text(2, "").replace("[1, 2]", "[1, 2.5]"),
            "proliferation.lambda",
        ),
        (
            sweep_text(2, "").replace("[1, 2]", "[]"),
            "proliferation.lambda",
        ),
        (
            sweep_text(2, "").replace("target_cells = 54", "target_cels = 54"),
            "target_cels",
        ),
        (
            sweep_text(2, "").replace("replicas = 2", "replicas = \"two\""),
            "replicas",
        ),
        (
            sweep_text(2, "[[point]]\n\"activity.sigmaa\" = 0.1\n"),
            "sigmaa",
        ),
    ] {
        let file = write_sweep(tmp.path(), &text);
        let o = spheroid(&[
            "sweep",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{key}: {e}");
        assert!(e.contains("s.toml") && e.contains(key), "{key}: {e}");
        assert_eq!(e.lines().count(), 1, "one line: {e}");
    }
    assert!(!out.exists(), "nothing is written for a bad sweep file");
    let file = write_sweep(tmp.path(), &sweep_text(2, ""));
    let o = spheroid(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--shard",
        "2/2",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--shard"), "{}", stderr(&o));
}

#[test]
fn local_run_resume_and_collect() {
    let tmp = tempfile::tempdir().unwrap();
    let file = write_sweep(tmp.path(), &sweep_text(2, ""));
    let out = tmp.path().join("out");
    let args = [
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "2",
    ];
    let o = spheroid(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = manifest(&out);
    assert_eq!(m.runs.len(), 8);
    for r in &m.runs {
        let s = summary(&out.join(&r.folder));
        assert_eq!(s["status"], "finished", "{}", r.folder);
        assert_eq!(s["seed"].as_u64(), Some(r.seed));
    }
    // A sweep's run is the same simulation as `spheroid run` of its config.toml.
    let r = &m.runs[5];
    let single = tmp.path().join("single");
    let o = spheroid(&[
        "run",
        out.join(&r.folder).join("config.toml").to_str().unwrap(),
        "--out",
        single.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(single.join("final.vt3d")).unwrap(),
        std::fs::read(out.join(&r.folder).join("final.vt3d")).unwrap()
    );
    // Different seeds give different runs.
    let (a, b) = (
        summary(&out.join(&m.runs[4].folder)),
        summary(&out.join(&m.runs[5].folder)),
    );
    assert!(
        a["v"] != b["v"] && a["divisions"].as_u64() > Some(0),
        "{a} {b}"
    );

    // Re-running skips finished runs: their files stay as they are.
    let summaries: Vec<Vec<u8>> = m
        .runs
        .iter()
        .map(|r| std::fs::read(out.join(&r.folder).join("summary.json")).unwrap())
        .collect();
    // Make one run unfinished: no summary, checkpoint not marked finished.
    let victim = out.join(&m.runs[2].folder);
    std::fs::remove_file(victim.join("summary.json")).unwrap();
    let mut state = spheroid::run::RunState::load(&victim).unwrap();
    assert_eq!(state.status, spheroid::run::RunStatus::Finished);
    state.status = spheroid::run::RunStatus::Pending;
    state
        .checkpoint(&spheroid::io::output::RunFolder::new(&victim))
        .unwrap();
    let o = spheroid(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    for (i, r) in m.runs.iter().enumerate() {
        let now = std::fs::read(out.join(&r.folder).join("summary.json")).unwrap();
        if i == 2 {
            // Resumed from the checkpoint: the same final state.
            let (mut a, mut b) = (
                summary(&out.join(&r.folder)),
                serde_json::from_slice::<serde_json::Value>(&summaries[i]).unwrap(),
            );
            for k in ["wall_seconds", "cpu_seconds"] {
                a[k] = 0.into();
                b[k] = 0.into();
            }
            assert_eq!(a, b);
        } else {
            assert_eq!(now, summaries[i], "{} was run again", r.folder);
        }
    }

    // collect
    let o = spheroid(&["collect", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("collected.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 5, "header + 4 points:\n{csv}");
    let header: Vec<&str> = lines[0].split(',').collect();
    for col in [
        "mechanics.gamma_lni",
        "proliferation.lambda",
        "point",
        "replicas",
        "v_mean",
        "v_std",
        "S_mean",
        "S_std",
        "cells_mean",
        "cells_std",
        "t_mean",
        "t_std",
        "divisions_mean",
        "S6_mean_mean",
        "S6_mean_std",
        "S6_std_mean",
        "S6_std_std",
    ] {
        assert!(header.contains(&col), "{col} in {header:?}");
    }
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for (p, line) in m.points.iter().zip(&lines[1..]) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f[col("point")], p.name);
        assert_eq!(f[col("replicas")], "2");
        for key in ["v", "S6_mean"] {
            let vs: Vec<f64> = m
                .runs
                .iter()
                .filter(|r| m.points[r.point].name == p.name)
                .map(|r| summary(&out.join(&r.folder))[key].as_f64().unwrap())
                .collect();
            let mean = (vs[0] + vs[1]) / 2.0;
            let std = (vs[0] - vs[1]).abs() / 2f64.sqrt();
            let got_mean: f64 = f[col(&format!("{key}_mean"))].parse().unwrap();
            let got_std: f64 = f[col(&format!("{key}_std"))].parse().unwrap();
            assert!(
                (got_mean - mean).abs() < 1e-12 && (got_std - std).abs() < 1e-12,
                "{key}: {line}"
            );
        }
    }
    // The tables describe themselves: every run's and point's parameters as
    // columns under their configuration keys, fixed ones included.
    let num = |s: &str| {
        s.parse::<f64>()
            .unwrap_or_else(|_| panic!("not a number: '{s}'"))
    };
    for (p, line) in m.points.iter().zip(&lines[1..]) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(num(f[col("mechanics.kappa_v")]), 100.0, "{line}");
        assert_eq!(num(f[col("proliferation.k0")]), 0.5, "{line}");
        assert_eq!(f[col("proliferation.profile")], "exponential", "{line}");
        for key in ["mechanics.gamma_lni", "proliferation.lambda"] {
            assert_eq!(
                num(f[col(key)]),
                p.values[key].as_f64().unwrap(),
                "{key}: {line}"
            );
        }
    }
    let runs_csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let rl: Vec<&str> = runs_csv.lines().collect();
    assert_eq!(rl.len(), 1 + m.runs.len(), "{runs_csv}");
    let rh: Vec<&str> = rl[0].split(',').collect();
    let rcol = |name: &str| {
        rh.iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("{name} in {rh:?}"))
    };
    assert_eq!(rcol("S6_mean"), rcol("S") + 1, "S6_mean beside S: {rh:?}");
    for r in &m.runs {
        let line = rl
            .iter()
            .find(|l| l.starts_with(&format!("{},", r.folder)))
            .unwrap();
        let f: Vec<&str> = line.split(',').collect();
        let s = summary(&out.join(&r.folder));
        assert_eq!(f[rcol("seed")], r.seed.to_string(), "{line}");
        assert_eq!(num(f[rcol("mechanics.gamma_surface")]), 1.0, "{line}");
        let lni = m.points[r.point].values["mechanics.gamma_lni"]
            .as_f64()
            .unwrap();
        assert_eq!(num(f[rcol("mechanics.gamma_lni")]), lni, "{line}");
        assert_eq!(
            num(f[rcol("S6_mean")]),
            s["S6_mean"].as_f64().unwrap(),
            "{line}"
        );
        assert!(num(f[rcol("cpu_seconds")]) > 0.0, "{line}");
    }
    for plot in [
        "v.svg",
        "S.svg",
        "S6_mean.svg",
        "bars_v.svg",
        "bars_S.svg",
        "bars_S6_mean.svg",
    ] {
        let svg = std::fs::read_to_string(out.join("plots").join(plot)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{plot}"
        );
        // One legend entry per Γ_LNI curve.
        for curve in ["Γ_LNI=1", "Γ_LNI=9"] {
            assert!(
                svg.contains(&format!("\n{curve}\n</text>")),
                "{plot}: {curve}"
            );
        }
        assert!(
            spheroid::analysis::raster::svg_to_png(&svg, 1.0).is_ok(),
            "{plot}"
        );
    }
    let sides: Vec<_> = std::fs::read_dir(out.join("plots"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("sides_"))
        .collect();
    assert_eq!(sides.len(), 2, "one side-number plot per Γ_LNI");
    assert!(
        out.join("plots/sides_gamma_lni=9.svg").exists(),
        "ASCII file names from the short keys"
    );
    let sides_csv = std::fs::read_to_string(out.join("sides.csv")).unwrap();
    // The mean fractions of each point add up to 1.
    let sum: f64 = sides_csv
        .lines()
        .skip(1)
        .filter(|l| l.starts_with("gamma_lni=1_lambda=1,"))
        .map(|l| l.split(',').nth(2).unwrap().parse::<f64>().unwrap())
        .sum();
    assert!((sum - 1.0).abs() < 1e-12, "{sum}");
}

#[test]
fn a_failed_run_is_recorded_and_the_others_finish() {
    let tmp = tempfile::tempdir().unwrap();
    let text = "replicas = 2\n[base]\n[base.mesh]\ninitial = \"AGG\"\n[base.run]\ntarget_cells = 53\nt_max = 2.0\n\
                [grid]\n\"mesh.initial\" = [\"AGG\", \"no/such/mesh.vt3d\"]\n"
        .replace("AGG", AGG);
    let file = write_sweep(tmp.path(), &text);
    let out = tmp.path().join("out");
    let args = [
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "2",
        "--quiet",
    ];
    let o = spheroid(&args);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("2 of 4 runs failed"), "{}", stderr(&o));
    let m = manifest(&out);
    let (mut ok, mut bad) = (0, 0);
    for r in &m.runs {
        let dir = out.join(&r.folder);
        if r.folder.contains("no-such") {
            let why = std::fs::read_to_string(dir.join("failed.txt")).unwrap();
            assert!(
                why.contains("no/such/mesh.vt3d") && why.contains("exit code 2"),
                "{why}"
            );
            bad += 1;
        } else {
            assert_eq!(summary(&dir)["status"], "finished");
            ok += 1;
        }
    }
    assert_eq!((ok, bad), (2, 2));
    // A second pass skips the failed runs (and says so), unless asked to retry them.
    let o = spheroid(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = spheroid(&[&args[..], &["--retry-failed"]].concat());
    assert_eq!(o.status.code(), Some(1));
    // collect works on what finished and counts the failures.
    let o = spheroid(&["collect", out.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("collected.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 2);
    let bad_row = rows.iter().find(|l| l.contains("no-such")).unwrap();
    assert!(
        bad_row.contains(",2,0,2,nan,nan"),
        "runs 2, replicas 0, failed 2: {bad_row}"
    );
    let runs_csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(
        runs_csv.matches(",failed: exit code 2").count(),
        2,
        "{runs_csv}"
    );
}

#[test]
fn shards_partition_the_runs() {
    for (n_runs, n) in [(8, 3), (10, 4), (3, 5), (7, 1)] {
        let shards: Vec<Vec<usize>> = (0..n).map(|i| shard_indices(n_runs, i, n)).collect();
        let mut all: Vec<usize> = shards.concat();
        all.sort();
        assert_eq!(
            all,
            (0..n_runs).collect::<Vec<_>>(),
            "disjoint and complete"
        );
        let sizes: Vec<usize> = shards.iter().map(Vec::len).collect();
        assert!(
            sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 1,
            "{sizes:?}"
        );
    }
    // Two shards run locally: each does only its own runs, together all of them.
    let tmp = tempfile::tempdir().unwrap();
    let file = write_sweep(tmp.path(), &sweep_text(1, ""));
    let out = tmp.path().join("out");
    let run = |shard: &str| {
        let o = spheroid(&[
            "sweep",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--shard",
            shard,
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    };
    run("1/2");
    let m = manifest(&out);
    let done = |i: usize| out.join(&m.runs[i].folder).join("summary.json").exists();
    assert_eq!(
        (0..4).map(done).collect::<Vec<_>>(),
        [false, true, false, true]
    );
    assert!(
        !out.join(&m.runs[0].folder).exists(),
        "shard 1/2 leaves shard 0's folders alone"
    );
    run("0/2");
    assert!((0..4).all(done));
}

#[test]
fn slurm_script_without_submitting() {
    let tmp = tempfile::tempdir().unwrap();
    let file = write_sweep(tmp.path(), &sweep_text(3, ""));
    let out = tmp.path().join("out");
    let o = spheroid(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--slurm",
        "--no-submit",
        "--tasks",
        "5",
        "--cpus-per-task",
        "2",
        "--time",
        "00:10:00",
        "--mem",
        "1G",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = std::fs::read_to_string(out.join("slurm/sweep.sbatch")).unwrap();
    for want in [
        "#SBATCH --array=0-4",
        "#SBATCH --cpus-per-task=2",
        "#SBATCH --time=00:10:00",
        "#SBATCH --mem=1G",
        "--shard \"${SLURM_ARRAY_TASK_ID}/5\"",
    ] {
        assert!(s.contains(want), "{want} in\n{s}");
    }
    assert!(
        s.contains(BIN) || s.contains(&std::fs::canonicalize(BIN).unwrap().display().to_string())
    );
    // Every run's folder is ready before the job starts.
    assert_eq!(manifest(&out).runs.len(), 12);
    assert!(manifest(&out)
        .runs
        .iter()
        .all(|r| out.join(&r.folder).join("config.toml").exists()));
}

#[test]
fn validation_sweep_files_expand() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("validation");
    let studies = ["lni_lambda", "gamma", "gamma_half", "profile", "sigma"];
    let full_runs = [1500, 300, 900, 1800, 600];
    for (study, runs) in studies.iter().zip(full_runs) {
        let full = Sweep::load(&dir.join("full").join(format!("{study}.toml"))).unwrap();
        assert_eq!((full.replicas, full.runs().len()), (50, runs), "{study}");
        assert!(
            full.points
                .iter()
                .all(|p| p.config.run.target_cells == 2000),
            "{study}"
        );
        let quick = Sweep::load(&dir.join("quick").join(format!("{study}.toml"))).unwrap();
        assert!(
            quick.runs().len() <= 24,
            "{study}: quick means at most 24 runs"
        );
        assert!(
            quick
                .points
                .iter()
                .all(|p| p.config.run.target_cells <= 300),
            "{study}"
        );
        // The quick sweep's points are points of the full one.
        let full_names: BTreeSet<&str> = full.points.iter().map(|p| p.name.as_str()).collect();
        for p in &quick.points {
            assert!(full_names.contains(p.name.as_str()), "{study}: {}", p.name);
        }
    }
}
