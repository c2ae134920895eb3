//! Kill-and-resume: a run SIGKILLed at a random moment and resumed from its
//! checkpoint gives bitwise the same folder as the same run uninterrupted
//! (apart from wall-clock times).

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_spheroid");

/// Growth and fluctuations on, so divisions and rearrangements happen and
/// every random draw matters. The semi-implicit runs take a larger (adaptive) step and stop earlier: a
/// step costs a sparse factorization.
fn args(kind: &str) -> Vec<String> {
    let per_kind: &[&str] = if kind == "implicit" {
        &["integrator.dt=0.01", "run.target_cells=65"]
    } else {
        &["run.target_cells=90"]
    };
    [
        "mesh.cells=50",
        "activity.sigma=0.2",
        "proliferation.k0=0.5",
        "run.checkpoint_every=0.5",
        "run.output_every=1",
        // Spatial renumberings between the checkpoints too (every 0.2 τ of
        // explicit Euler).
        "mesh.renumber_every=200",
    ]
    .iter()
    .chain(per_kind)
    .map(|s| s.to_string())
    .chain(std::iter::once(format!("integrator.kind={kind}")))
    .flat_map(|s| ["--set".to_string(), s])
    .collect()
}

fn start(out: &Path, kind: &str) -> Child {
    Command::new(BIN)
        .arg("run")
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(args(kind))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start spheroid")
}

fn finish(child: Child) {
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "run failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn resume(dir: &Path) {
    let out = Command::new(BIN)
        .arg("resume")
        .arg(dir)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "resume failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A pseudo-random delay from the clock (the test should not always kill at
/// the same point of the run).
fn random_delay(max_ms: u64) -> Duration {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos() as u64;
    Duration::from_millis(nanos.wrapping_mul(2654435761) % max_ms.max(1))
}

/// Start a run, wait for its first checkpoint, SIGKILL it after a random
/// delay; returns whether it was killed mid-run (false: it finished first).
fn run_and_kill(dir: &Path, kind: &str, max_delay_ms: u64) -> bool {
    let mut child = start(dir, kind);
    let ck = dir.join(spheroid::run::CHECKPOINT);
    let t0 = Instant::now();
    while !ck.exists() {
        assert!(t0.elapsed() < Duration::from_secs(60), "no checkpoint");
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(random_delay(max_delay_ms));
    if child.try_wait().unwrap().is_some() {
        return false;
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    !dir.join("summary.json").exists()
}

/// Every file of a run folder that must agree, by relative path: the
/// seed-fixed results and the resolved configuration.
fn contents(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = spheroid::testkit::run_results(dir);
    out.insert(
        "config.toml".into(),
        std::fs::read(dir.join("config.toml")).unwrap(),
    );
    // No temporary file may be left behind.
    for e in std::fs::read_dir(dir).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!n.contains(".tmp"), "leftover temporary file {n}");
    }
    out
}

fn check_kind(kind: &str, trials: &[(usize, usize)], min_divisions: u64) {
    let tmp = tempfile::tempdir().unwrap();
    let reference = tmp.path().join("reference");
    let t0 = Instant::now();
    finish(start(&reference, kind));
    let run_ms = t0.elapsed().as_millis() as u64;
    let want = contents(&reference);
    assert!(want.keys().filter(|k| k.starts_with("snapshots/")).count() >= 3);
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(reference.join("summary.json")).unwrap()).unwrap();
    assert!(
        summary["divisions"].as_u64().unwrap() >= min_divisions,
        "{summary}"
    );
    let transitions = summary["i_to_h"].as_u64().unwrap() + summary["h_to_i"].as_u64().unwrap();
    assert!(transitions > 0, "{summary}");

    // Killed once, and killed twice (the second time while resuming).
    for &(trial, kills) in trials {
        let dir = tmp.path().join(format!("killed{trial}"));
        let mut killed = false;
        for attempt in 0..5 {
            let _ = std::fs::remove_dir_all(&dir);
            if run_and_kill(&dir, kind, (run_ms * 3 / 4) >> attempt) {
                killed = true;
                break;
            }
        }
        assert!(killed, "the run always finished before the kill");
        if kills == 2 {
            // Resume in the background and kill that too, once it has moved on.
            let mut child = Command::new(BIN)
                .arg("resume")
                .arg(&dir)
                .arg("--quiet")
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            std::thread::sleep(random_delay(run_ms / 3));
            let _ = child.kill();
            child.wait().unwrap();
        }
        if !dir.join("summary.json").exists()
            || std::fs::read_to_string(dir.join("summary.json"))
                .map(|s| !s.contains("\"finished\""))
                .unwrap_or(true)
        {
            resume(&dir);
        }
        let got = contents(&dir);
        assert_eq!(
            want.keys().collect::<Vec<_>>(),
            got.keys().collect::<Vec<_>>(),
            "trial {trial}: different files"
        );
        for (name, bytes) in &want {
            assert!(
                bytes == &got[name],
                "trial {trial}: {name} differs after kill and resume"
            );
        }
    }
}

#[test]
fn killed_explicit_run_resumes_bitwise() {
    check_kind("explicit", &[(0, 1), (1, 2)], 20);
}

#[test]
fn killed_implicit_run_resumes_bitwise() {
    check_kind("implicit", &[(0, 1)], 8);
}

#[test]
fn resuming_a_finished_run_changes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let out = Command::new(BIN)
        .args(["run", "--quiet", "--out"])
        .arg(&dir)
        .args([
            "--set",
            "run.target_cells=55",
            "--set",
            "proliferation.k0=0.5",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let before = contents(&dir);
    resume(&dir);
    assert_eq!(before, contents(&dir));
}

/// A run with a fault injected at step 1700 (t = 1.7; checkpoints every 0.5,
/// outputs every 0.2): exit code 1, a one-line message, `summary.json`
/// naming cause, time and entity, and the folder rolled back consistently to
/// the last good checkpoint (t = 1.5).
fn faulty_run(fault: &str, cause: &str, dir: &Path) {
    let out = Command::new(BIN)
        .args(["run", "--quiet", "--out"])
        .arg(dir)
        .args(args("explicit"))
        .args(["--set", "run.output_every=0.2"])
        .env("SPHEROID_INJECT_FAULT", format!("{fault}@1700"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{fault}: {stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains(cause), "{fault}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    let status = summary["status"].as_str().unwrap();
    assert!(status.starts_with(&format!("failed: {cause}")), "{status}");
    let f = &summary["failure"];
    assert_eq!(f["cause"], cause);
    assert_eq!(f["step"], 1700);
    assert!((f["t"].as_f64().unwrap() - 1.7).abs() < 1e-9, "{f}");
    let entity = f["entity"].as_str().unwrap();
    assert!(entity.starts_with('v') || entity.starts_with('c'), "{f}");
    assert!(status.contains(entity), "{status}");
    // The folder holds the last good state, t = 1.5, consistently.
    let good = spheroid::run::RunState::load(dir).expect("the last good checkpoint");
    let t_good = good.sim.tissue.time;
    assert!((t_good - 1.5).abs() < 1e-9, "{t_good}");
    assert_eq!(f["restored_t"].as_f64(), Some(t_good));
    assert_eq!(summary["t"].as_f64(), Some(t_good));
    assert_eq!(summary["steps"], 1500);
    let ts = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    assert_eq!(ts.lines().count() - 1, good.rows.len());
    let last_t: f64 = ts
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    // Outputs every 0.2: the last row kept is t = 1.4 (the 1.6 row was after the checkpoint).
    assert!(last_t <= t_good && last_t > t_good - 0.2, "{last_t}");
    let snaps = std::fs::read_dir(dir.join("snapshots")).unwrap().count();
    assert_eq!(
        snaps,
        good.snapshots.len(),
        "snapshots after the checkpoint left behind"
    );
    let pvd = std::fs::read_to_string(dir.join("snapshots.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), snaps);
    let fin = spheroid::io::vt3d::read(&dir.join("final.vt3d")).unwrap();
    spheroid::mesh::validate(&fin).unwrap();
    assert_eq!(fin.n_cells(), good.sim.tissue.mesh.n_cells());
    assert_eq!(
        std::fs::read_to_string(dir.join("final.vt3d")).unwrap(),
        spheroid::io::vt3d::to_string(&good.sim.tissue.mesh)
    );
}

#[test]
fn non_finite_force_stops_at_the_last_good_state() {
    let tmp = tempfile::tempdir().unwrap();
    faulty_run("nonfinite", "non-finite force", &tmp.path().join("run"));
}

#[test]
fn inverted_cell_stops_at_the_last_good_state() {
    let tmp = tempfile::tempdir().unwrap();
    faulty_run("inverted", "inverted cell", &tmp.path().join("run"));
}

#[test]
fn vanishing_cell_stops_at_the_last_good_state() {
    let tmp = tempfile::tempdir().unwrap();
    faulty_run("vanishing", "vanishing cell", &tmp.path().join("run"));
}

/// After the failure the folder is resumable: without the fault the resumed
/// run ends exactly like a run that never failed.
#[test]
fn exploding_step_stops_and_the_folder_resumes_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    faulty_run("exploding", "exploding step", &dir);
    resume(&dir);
    let reference = tmp.path().join("reference");
    let out = Command::new(BIN)
        .args(["run", "--quiet", "--out"])
        .arg(&reference)
        .args(args("explicit"))
        .args(["--set", "run.output_every=0.2"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let (want, got) = (contents(&reference), contents(&dir));
    assert_eq!(
        want.keys().collect::<Vec<_>>(),
        got.keys().collect::<Vec<_>>()
    );
    for (name, bytes) in &want {
        if name == "summary.json" {
            continue; // differs only by the recorded failure, checked below
        }
        assert!(bytes == &got[name], "{name} differs");
    }
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "finished");
}

/// Semi-implicit: a factorization that keeps failing stops the run at its
/// last good state, naming the cause; one that fails once is retried with
/// half the step and the run goes on.
#[test]
fn failed_factorization_is_retried_then_stops() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |name: &str, fault: &str| {
        let dir = tmp.path().join(name);
        let out = Command::new(BIN)
            .args(["run", "--quiet", "--out"])
            .arg(&dir)
            .args(args("implicit"))
            .args(["--set", "run.target_cells=56"])
            .env("SPHEROID_INJECT_FAULT", fault)
            .output()
            .unwrap();
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
        (out, summary, dir)
    };
    let (out, s, _) = run("once", "factorization-once@60");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(s["status"], "finished");
    assert_eq!(s["step_retries"], 1);
    let (out, s, dir) = run("always", "factorization@60");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("Cholesky failed"), "{err}");
    assert_eq!(s["failure"]["cause"], "failed factorization");
    assert!(s["status"]
        .as_str()
        .unwrap()
        .starts_with("failed: failed factorization"));
    let good = spheroid::run::RunState::load(&dir).unwrap();
    assert_eq!(s["t"].as_f64(), Some(good.sim.tissue.time));
    assert!(good.sim.tissue.time < s["failure"]["t"].as_f64().unwrap());
}
