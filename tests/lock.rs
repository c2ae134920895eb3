//! One process per run folder: `run`, `resume` and each run of a
//! `sweep` hold an OS advisory lock on the folder's `.lock`.
use spheroid::io::lock::{LockError, RunLock, LOCK_FILE};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_spheroid");
const AGG: &str = spheroid::testkit::FIXTURE50;

fn wait_for(what: &str, mut ok: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ok() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A run that goes on until it is killed: the 50-cell fixture, no growth,
/// no time limit reached within the test.
fn start_long_run(dir: &Path) -> std::process::Child {
    Command::new(BIN)
        .args(["run", "--quiet", "--out"])
        .arg(dir)
        .arg("--set")
        .arg(format!("mesh.initial=\"{AGG}\""))
        .args([
            "--set",
            "proliferation.k0=0",
            "--set",
            "run.t_max=1e6",
            "--set",
            "run.checkpoint_every=0.01",
            "--set",
            "run.output_every=1000",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

#[test]
fn resume_of_a_running_run_exits_2_and_a_killed_runs_lock_is_gone() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("r");
    let mut child = start_long_run(&dir);
    let pid = child.id();
    // The run has written its pid into the lock and its first checkpoint.
    wait_for("the lock and a checkpoint", || {
        std::fs::read_to_string(dir.join(LOCK_FILE)).is_ok_and(|s| s.trim() == pid.to_string())
            && dir.join("checkpoint.cbor").exists()
    });
    let o = Command::new(BIN)
        .args(["resume", "--quiet"])
        .arg(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("pid {pid}")) && err.contains(&dir.display().to_string()),
        "{err}"
    );
    // A second `run` on the same folder is refused the same way.
    let o = Command::new(BIN)
        .args(["run", "--quiet", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(matches!(
        RunLock::acquire(&dir),
        Err(LockError::Held { pid: Some(p), .. }) if p == pid
    ));
    // Killed (no cleanup): the operating system has released the lock, and
    // the run resumes.
    child.kill().unwrap();
    child.wait().unwrap();
    drop(RunLock::acquire(&dir).expect("the killed run's lock is gone"));
    let mut again = Command::new(BIN)
        .args(["resume", "--quiet"])
        .arg(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for("the resumed run's lock", || {
        std::fs::read_to_string(dir.join(LOCK_FILE))
            .is_ok_and(|s| s.trim() == again.id().to_string())
    });
    again.kill().unwrap();
    again.wait().unwrap();
}

#[test]
fn two_concurrent_sweeps_on_one_folder_run_each_run_exactly_once() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(
        &file,
        format!(
            "replicas = 3\n[base]\nseed = 5\n[base.mesh]\ninitial = \"{AGG}\"\n\
             [base.proliferation]\nk0 = 0.5\n[base.run]\ntarget_cells = 54\nt_max = 1.0\n\
             output_every = 0.5\ncheckpoint_every = 0.5\n\
             [grid]\n\"proliferation.lambda\" = [1, 2]\n"
        ),
    )
    .unwrap();
    let out = tmp.path().join("out");
    let sweep = || {
        Command::new(BIN)
            .arg("sweep")
            .arg(&file)
            .arg("--out")
            .arg(&out)
            .args(["--jobs", "2"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (sweep(), sweep());
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let (ea, eb) = (
        String::from_utf8_lossy(&a.stderr),
        String::from_utf8_lossy(&b.stderr),
    );
    // The folder is expanded once; the loser of that race may stop with
    // exit 2 before running anything, else both finish.
    assert!(a.status.success() || b.status.success(), "{ea}\n{eb}");
    let mut runs = 0;
    // Run folders are `out/POINT/repNN`.
    let folders = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| std::fs::read_dir(e.unwrap().path()).ok())
        .flatten()
        .map(|e| e.unwrap().path());
    for d in folders {
        if !d.join("config.toml").exists() {
            continue;
        }
        runs += 1;
        let log = std::fs::read_to_string(d.join("log.txt")).unwrap_or_default();
        let starts = log.lines().filter(|l| l.starts_with("running ")).count();
        assert_eq!(starts, 1, "{}: started {starts} times\n{log}", d.display());
        let s: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["status"], "finished", "{}", d.display());
    }
    assert_eq!(runs, 6);
}
