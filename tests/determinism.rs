//! Determinism: the same seed gives bitwise the same run with 1 and 2
//! threads, and whether the start is generated or read back from the
//! `.vt3d` file that `spheroid init` wrote.

use spheroid::testkit::run_results;
use std::path::Path;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_spheroid");

fn run(dir: &Path, threads: &str, sets: &[&str]) {
    let mut cmd = Command::new(BIN);
    cmd.args(["run", "--quiet", "--threads", threads, "--out"])
        .arg(dir);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn assert_same(a: &Path, b: &Path) {
    let (x, y) = (run_results(a), run_results(b));
    assert_eq!(x.keys().collect::<Vec<_>>(), y.keys().collect::<Vec<_>>());
    for (k, v) in &x {
        assert!(
            v == &y[k],
            "{k} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

const ACTIVE: [&str; 4] = [
    "activity.sigma=0.2",
    "proliferation.k0=0.5",
    "run.output_every=0.1",
    "run.target_cells=100000",
];

#[test]
fn one_and_two_threads_give_the_same_run() {
    let tmp = tempfile::tempdir().unwrap();
    // Two spatial renumberings within the 250 steps.
    let mut sets = vec![
        "mesh.cells=800",
        "run.t_max=0.25",
        "seed=5",
        "mesh.renumber_every=100",
    ];
    sets.extend(ACTIVE);
    let (a, b) = (tmp.path().join("t1"), tmp.path().join("t2"));
    run(&a, "1", &sets);
    run(&b, "2", &sets);
    // Big enough for the parallel force kernel (above 4096 faces).
    let head = std::fs::read_to_string(a.join("final.vt3d")).unwrap();
    let faces: usize = head.split_whitespace().nth(2).unwrap().parse().unwrap();
    assert!(faces > 4096, "only {faces} faces");
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["steps"], 250);
    assert!(
        s["i_to_h"].as_u64().unwrap() + s["h_to_i"].as_u64().unwrap() > 0,
        "{s}"
    );
    assert_same(&a, &b);
}

#[test]
fn a_start_read_back_from_its_file_gives_the_same_run() {
    let tmp = tempfile::tempdir().unwrap();
    let start = tmp.path().join("start.vt3d");
    let out = Command::new(BIN)
        .args(["init", "--cells", "120", "--seed", "9", "--out"])
        .arg(&start)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut common = vec!["seed=9", "run.t_max=2.0"];
    common.extend(ACTIVE);
    let (a, b) = (tmp.path().join("generated"), tmp.path().join("from_file"));
    let mut gen = common.clone();
    gen.push("mesh.cells=120");
    run(&a, "1", &gen);
    let initial = format!("mesh.initial={}", start.display());
    let mut file = common.clone();
    file.push(&initial);
    run(&b, "1", &file);
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("summary.json")).unwrap()).unwrap();
    assert!(s["divisions"].as_u64().unwrap() > 0, "{s}");
    assert_same(&a, &b);
}
