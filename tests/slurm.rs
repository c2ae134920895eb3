//! `spheroid sweep --slurm` on a real single-node Slurm (scripts/slurm-local.sh):
//! a 4-task job array of tiny runs gives exactly the results of the same sweep
//! run locally. Skipped, with a message saying why, only when Slurm is not
//! installed or cannot be started here (.ci/run installs it).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const AGG: &str = spheroid::testkit::FIXTURE50;
const BIN: &str = env!("CARGO_BIN_EXE_spheroid");
const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/slurm-local.sh");

/// The local cluster; stopped on drop (also when the test fails).
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
}

impl Cluster {
    fn start(dir: &Path) -> Result<Cluster, String> {
        // Ports of our own, so a cluster left over elsewhere does not answer.
        let base = 20000 + (std::process::id() % 10000) * 2;
        let o = Command::new("bash")
            .arg(SCRIPT)
            .arg("start")
            .arg(dir)
            .env("SLURM_LOCAL_CTLD_PORT", base.to_string())
            .env("SLURM_LOCAL_SLURMD_PORT", (base + 1).to_string())
            .output()
            .map_err(|e| format!("cannot run {SCRIPT}: {e}"))?;
        if !o.status.success() {
            return Err(format!(
                "{SCRIPT} start failed (exit {:?}): {}",
                o.status.code(),
                String::from_utf8_lossy(&o.stderr).trim()
            ));
        }
        Ok(Cluster {
            dir: dir.to_path_buf(),
            conf: dir.join("slurm.conf"),
        })
    }

    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new("bash")
            .arg(SCRIPT)
            .arg("stop")
            .arg(&self.dir)
            .output();
    }
}

fn check(o: &Output, what: &str) {
    assert!(
        o.status.success(),
        "{what}: exit {:?}\n{}\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn summary_without_wall(path: &Path) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("wall_seconds");
    v.as_object_mut().unwrap().remove("cpu_seconds");
    v
}

#[test]
fn slurm_job_array_matches_a_local_sweep() {
    let tmp = tempfile::tempdir().unwrap();
    let started = Instant::now();
    let cluster = match Cluster::start(&tmp.path().join("slurm")) {
        Ok(c) => c,
        Err(why) => {
            println!("SKIPPED slurm_job_array_matches_a_local_sweep: no local Slurm here: {why}");
            eprintln!("SKIPPED slurm_job_array_matches_a_local_sweep: no local Slurm here: {why}");
            return;
        }
    };
    let sweep = tmp.path().join("s.toml");
    std::fs::write(
        &sweep,
        format!(
            "replicas = 2\n[base]\nseed = 11\n[base.mesh]\ninitial = \"{AGG}\"\n\
             [base.proliferation]\nk0 = 0.5\n[base.run]\ntarget_cells = 54\nt_max = 3.0\n\
             [grid]\n\"proliferation.lambda\" = [1, 2]\n\"mechanics.gamma_lni\" = [0.1111111111111111, 9]\n"
        ),
    )
    .unwrap();
    let on_slurm = tmp.path().join("slurm-out");
    let o = cluster
        .cmd(BIN)
        .args([
            "sweep",
            sweep.to_str().unwrap(),
            "--out",
            on_slurm.to_str().unwrap(),
            "--slurm",
            "--tasks",
            "4",
            "--time",
            "00:05:00",
        ])
        .output()
        .unwrap();
    check(&o, "sweep --slurm");
    let job = String::from_utf8_lossy(&o.stdout).trim().to_string();
    assert!(job.parse::<u64>().is_ok(), "the job id is printed: '{job}'");

    // Wait for the array (squeue; sbatch --wait polls too slowly).
    let deadline = Instant::now() + Duration::from_secs(100);
    loop {
        let q = cluster
            .cmd("squeue")
            .args(["-h", "-j", &job])
            .output()
            .unwrap();
        if q.status.success() && String::from_utf8_lossy(&q.stdout).trim().is_empty() {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the job array did not finish in time"
        );
        std::thread::sleep(Duration::from_millis(300));
    }
    let show = cluster
        .cmd("scontrol")
        .args(["show", "job", &job, "-o"])
        .output()
        .unwrap();
    check(&show, "scontrol show job");
    let text = String::from_utf8_lossy(&show.stdout);
    let tasks: Vec<&str> = text
        .lines()
        .filter(|l| l.contains("ArrayTaskId="))
        .collect();
    assert_eq!(tasks.len(), 4, "4 array tasks:\n{text}");
    for t in &tasks {
        assert!(
            t.contains("JobState=COMPLETED") && t.contains("ExitCode=0:0"),
            "{t}"
        );
    }
    let o = Command::new(BIN)
        .args(["collect", on_slurm.to_str().unwrap()])
        .output()
        .unwrap();
    check(&o, "collect (slurm)");

    // The same sweep, locally.
    let local = tmp.path().join("local-out");
    let o = Command::new(BIN)
        .args([
            "sweep",
            sweep.to_str().unwrap(),
            "--out",
            local.to_str().unwrap(),
            "--jobs",
            "2",
            "--quiet",
        ])
        .output()
        .unwrap();
    check(&o, "sweep (local)");
    let o = Command::new(BIN)
        .args(["collect", local.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    check(&o, "collect (local)");

    let man: spheroid::study::Manifest =
        serde_json::from_slice(&std::fs::read(on_slurm.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(man.runs.len(), 8);
    for r in &man.runs {
        let (a, b) = (on_slurm.join(&r.folder), local.join(&r.folder));
        let sa = summary_without_wall(&a.join("summary.json"));
        assert_eq!(sa["status"], "finished", "{}", r.folder);
        assert_eq!(
            sa,
            summary_without_wall(&b.join("summary.json")),
            "{}",
            r.folder
        );
        assert!(
            std::fs::read(a.join("final.vt3d")).unwrap()
                == std::fs::read(b.join("final.vt3d")).unwrap(),
            "{}: final.vt3d differs",
            r.folder
        );
    }
    assert_eq!(
        std::fs::read_to_string(on_slurm.join("collected.csv")).unwrap(),
        std::fs::read_to_string(local.join("collected.csv")).unwrap()
    );
    drop(cluster);
    eprintln!(
        "slurm test: {:.1} s including cluster start and stop",
        started.elapsed().as_secs_f64()
    );
}
