//! `spheroid ensemble` end to end: 2 replicas × 2 methods of a generated
//! ~60-cell aggregate grown by a few cells (about 1 τ), then the same command
//! with one more method (only its runs run; the finished ones are skipped);
//! a deliberately coarse reference reported as not converged against its
//! half step.

use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_spheroid");

/// The ensemble of the first test: explicit Euler at 1e-3 the reference,
/// not checked against its half step.
fn ensemble(out: &Path, methods: &str, extra: &[&str]) -> Output {
    let mut e = vec!["--reference", "explicit:1e-3", "--no-reference-check"];
    e.extend_from_slice(extra);
    ensemble_with(out, methods, 2, &e)
}

fn ensemble_with(out: &Path, methods: &str, replicas: u32, extra: &[&str]) -> Output {
    let replicas = replicas.to_string();
    let mut args = vec![
        "ensemble",
        "--out",
        out.to_str().unwrap(),
        "--replicas",
        &replicas,
        "--methods",
        methods,
        "--jobs",
        "2",
        "--quiet",
        "--set",
        "mesh.cells=60",
        "--set",
        "proliferation.k0=1",
        "--set",
        "run.target_cells=63",
        "--set",
        "run.t_max=4",
        "--set",
        "run.output_every=0.5",
        "--set",
        "run.checkpoint_every=0.5",
    ];
    args.extend_from_slice(extra);
    Command::new(BIN)
        .args(&args)
        .output()
        .expect("the spheroid binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn ensemble_writes_the_comparison_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ens");
    let o = ensemble(&out, "explicit:2e-3", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "ensemble.csv",
        "ensemble.md",
        "ensemble.svg",
        "ensemble.png",
        "summary.json",
        "start.vt3d",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let runs = ["explicit-1e-3", "explicit-2e-3"]
        .iter()
        .flat_map(|m| ["rep00", "rep01"].map(|r| out.join(m).join(r)))
        .collect::<Vec<_>>();
    let mut seeds = std::collections::BTreeSet::new();
    for r in &runs {
        let s: serde_json::Value = serde_json::from_str(&read(&r.join("summary.json"))).unwrap();
        assert_eq!(s["status"], "finished", "{}", r.display());
        assert!(s["cells"].as_u64().unwrap() >= 63);
        seeds.insert(s["seed"].as_u64().unwrap());
        let cpu: f64 = read(&r.join("cpu_seconds.txt")).trim().parse().unwrap();
        assert!(cpu > 0.0 && cpu < 60.0, "{cpu}");
        // Every run starts from the one generated tissue.
        assert!(read(&r.join("config.toml")).contains("start.vt3d"));
    }
    assert_eq!(seeds.len(), 4, "every replica has its own seed");
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    assert_eq!(summary["reference"], "explicit:1e-3");
    assert!(summary["reference_half_step"].is_null());
    let methods = summary["methods"].as_array().unwrap();
    assert_eq!(methods.len(), 2);
    for m in methods {
        assert_eq!(m["finished"], 2);
        assert!(m["cpu_seconds"]["mean"].as_f64().unwrap() > 0.0);
        let rate = m["stats"]["i_to_h_rate"]["mean"].as_f64().unwrap();
        assert!(rate.is_finite() && rate >= 0.0);
        let t = m["stats"]["t_target"]["mean"].as_f64().unwrap();
        assert!(t > 0.0 && t <= 4.0, "{t}");
        let f = ["f5", "f6", "f7"]
            .iter()
            .map(|k| m["stats"][k]["mean"].as_f64().unwrap())
            .sum::<f64>();
        assert!(f > 0.0 && f <= 1.0 + 1e-12);
    }
    // The reference equals itself; the integrator's counters are read.
    assert_eq!(methods[0]["verdict"], "equal");
    let steps = methods[0]["counters"]["steps"].as_f64().unwrap();
    let mean_dt = methods[0]["counters"]["mean_dt"].as_f64().unwrap();
    assert!(
        steps > 100.0 && (mean_dt - 1e-3).abs() < 1e-9,
        "{steps} {mean_dt}"
    );
    assert_eq!(methods[0]["counters"]["rejected"], 0.0);
    let csv = read(&out.join("ensemble.csv"));
    assert_eq!(csv.lines().count(), 3);
    assert!(csv
        .lines()
        .nth(1)
        .unwrap()
        .starts_with("explicit:1e-3,explicit,0.001,2,2,0,0,"));
    let md = read(&out.join("ensemble.md"));
    assert!(md.contains("| statistic | reference converged | explicit:1e-3 | explicit:2e-3 |"));
    assert!(read(&out.join("ensemble.svg")).contains("<svg"));

    // Again with one more method: the finished runs are skipped (their
    // summaries and CPU records untouched), only the new method's run.
    let before: Vec<(String, String)> = runs
        .iter()
        .map(|r| {
            (
                read(&r.join("summary.json")),
                read(&r.join("cpu_seconds.txt")),
            )
        })
        .collect();
    // A config.toml written differently (as by another version of the
    // program) that reads back as the same configuration is accepted.
    let cfg = runs[0].join("config.toml");
    let text = read(&cfg);
    let stripped: String = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(stripped, text);
    std::fs::write(&cfg, &stripped).unwrap();
    let o = ensemble(&out, "explicit:2e-3,explicit:1.5e-3", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    for (r, b) in runs.iter().zip(&before) {
        assert_eq!(read(&r.join("summary.json")), b.0);
        assert_eq!(
            read(&r.join("cpu_seconds.txt")),
            b.1,
            "{} ran again",
            r.display()
        );
    }
    for r in ["rep00", "rep01"] {
        let s = read(&out.join("explicit-1.5e-3").join(r).join("summary.json"));
        assert!(s.contains("\"finished\""));
    }
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    assert_eq!(summary["methods"].as_array().unwrap().len(), 3);

    // --report-only runs nothing; a changed base configuration is refused.
    let o = ensemble(&out, "explicit:2e-3,explicit:1e-4", &["--report-only"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!out.join("explicit-1e-4").exists());
    let s: serde_json::Value = serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    assert_eq!(s["methods"][2]["pending"], 2);
    let o = ensemble(&out, "explicit:2e-3", &["--set", "mechanics.kappa_v=50"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("config.toml"), "{}", stderr(&o));
}

/// Explicit Euler at 3e-3 samples the rearrangement rule too coarsely: its
/// rates differ from those at 1.5e-3, its half step, by 3.3 (I → H) and 12.7
/// (H → I) combined standard errors (σ = 0.2, 4 replicas, 2 τ). As the reference it is
/// reported as not converged in them, and no method is called equal or not
/// on them.
#[test]
fn a_coarse_reference_is_reported_as_not_converged() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("coarse");
    let o = ensemble_with(
        &out,
        "explicit:3e-3",
        4,
        &[
            "--reference",
            "explicit:3e-3",
            "--set",
            "activity.sigma=0.2",
            "--set",
            "run.target_cells=100000",
            "--set",
            "run.t_max=2",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("explicit-1.5e-3/rep03/summary.json").is_file());
    let s: serde_json::Value = serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    assert_eq!(s["reference"], "explicit:3e-3");
    assert_eq!(s["reference_half_step"], "explicit:1.5e-3");
    for rate in ["i_to_h_rate", "h_to_i_rate"] {
        assert_eq!(s["reference_converged"][rate], false, "{rate}");
        let z = s["methods"][1]["stats"][rate]["z"].as_f64().unwrap();
        assert!(z > 2.0, "{rate}: z = {z}");
        for m in s["methods"].as_array().unwrap() {
            assert_eq!(m["stats"][rate]["verdict"], "unconverged", "{rate}");
            assert_eq!(m["rates_verdict"], "unconverged");
        }
    }
    // No run reaches the target: the time to it is undefined, not a
    // difference.
    assert_eq!(s["methods"][1]["stats"]["t_target"]["verdict"], "undefined");
    assert_eq!(s["cheapest_equal"]["rates"]["any"], serde_json::Value::Null);
    let md = read(&out.join("ensemble.md"));
    assert!(md.contains("| I→H per cell per τ | **no** |"), "{md}");
    assert!(md.contains("explicit:1.5e-3, by more than 2 combined standard errors"));
}

#[test]
fn bad_methods_are_input_errors() {
    let tmp = tempfile::tempdir().unwrap();
    for (methods, word) in [
        ("explicit:fast", "explicit:fast"),
        ("explicit", "no time step"),
        ("explicit:1e-3,explicit:0.001", "twice"),
        ("explicit:2e-3:integrator.nokey=1", "integrator.nokey"),
    ] {
        let o = ensemble(&tmp.path().join("x"), methods, &[]);
        assert_eq!(o.status.code(), Some(2), "{methods}: {}", stderr(&o));
        assert!(stderr(&o).contains(word), "{methods}: {}", stderr(&o));
    }
    // A reference without a step of its own has no half step.
    let o = ensemble_with(
        &tmp.path().join("y"),
        "explicit:1e-3",
        2,
        &["--reference", "implicit:auto"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--reference"), "{}", stderr(&o));
}
