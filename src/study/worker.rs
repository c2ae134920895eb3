//! One run of a study in its folder, as every scheduler runs it (the command
//! line's worker processes, `spheroid sweep --run-one`; the Python package's
//! threads): holding the folder's lock, it starts the run from its
//! `config.toml`, or resumes it from its checkpoint when there is one
//! (starting over, which gives the same run, if the checkpoint cannot be
//! read), and writes what `spheroid run` writes. A finished run is left as
//! it is; a folder another process holds is left untouched.

use super::collect::run_result;
use crate::io::config::{Config, ConfigError};
use crate::io::lock::{LockError, RunLock};
use crate::io::output::RunFolder;
use crate::run::{NoProgress, RunError, RunState, RunStatus, CHECKPOINT};
use crate::sim::Simulation;
use crate::start::StartError;
use std::io::Write;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

/// What [`run_one`] did.
#[derive(Debug)]
pub enum Worked {
    /// The run finished.
    Finished {
        /// It had finished before: nothing was run.
        before: bool,
    },
    /// The caller stopped it after a step: the folder is as a killed run
    /// leaves it, and running it again goes on exactly.
    Stopped,
    /// Another process holds the folder: nothing was done.
    Held(LockError),
}

/// Why a run could not be done.
#[derive(Debug, thiserror::Error)]
pub enum RunOneError {
    /// The folder's `config.toml` is missing or invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The start could not be made (a mesh file that cannot be read, an
    /// aggregate that cannot be generated or relaxed).
    #[error(transparent)]
    Start(#[from] StartError),
    /// The folder cannot be locked.
    #[error(transparent)]
    Lock(LockError),
    /// A file of the folder cannot be written.
    #[error("{}: {what}: {source}", file.display())]
    Io {
        /// The file or folder.
        file: PathBuf,
        /// What could not be done to it.
        what: &'static str,
        /// The system's error.
        source: std::io::Error,
    },
    /// The run stopped: the dynamics failed (its `summary.json` says why)
    /// or an output could not be written.
    #[error(transparent)]
    Run(#[from] RunError),
}

impl RunOneError {
    /// Whether the error is the user's input (the configuration or the
    /// start's mesh file), not a failure of the run.
    pub fn is_input(&self) -> bool {
        match self {
            RunOneError::Config(_) => true,
            RunOneError::Start(e) => e.is_input(),
            _ => false,
        }
    }
}

/// Start or resume the run in `folder` and run it to its end (see the
/// module docs). `log` gets a line for every start of work and a warning
/// when a checkpoint is unusable (the command line's worker writes them to
/// the run's `log.txt`). `stop` is asked after every step whether to stop
/// ([`RunState::execute_until`]). The run evaluates its forces on the
/// calling thread. A failed run's `summary.json` says why
/// ([`RunOneError::Run`]).
pub fn run_one(
    folder: &Path,
    log: &mut dyn Write,
    stop: impl FnMut(&RunState) -> ControlFlow<()>,
) -> Result<Worked, RunOneError> {
    let _lock = match RunLock::acquire(folder) {
        Ok(l) => l,
        Err(e @ LockError::Held { .. }) => return Ok(Worked::Held(e)),
        Err(e) => return Err(RunOneError::Lock(e)),
    };
    if run_result(folder).status == RunStatus::Finished {
        return Ok(Worked::Finished { before: true });
    }
    // A log that cannot be written must not stop the run.
    let _ = writeln!(
        log,
        "running {} (pid {})",
        folder.display(),
        std::process::id()
    );
    let run_folder = RunFolder::new(folder);
    let resumed = if folder.join(CHECKPOINT).exists() {
        match RunState::load(folder) {
            Ok(s) => Some(s),
            Err(e) => {
                let _ = writeln!(log, "warning: {e}; starting the run over");
                None
            }
        }
    } else {
        None
    };
    let mut state = match resumed {
        Some(s) if s.status == RunStatus::Finished => return Ok(Worked::Finished { before: true }),
        Some(mut s) => {
            s.status = RunStatus::Pending;
            s.restore_folder(&run_folder)?;
            s
        }
        None => {
            let cfg = Config::load(Some(&folder.join("config.toml")), &[])?;
            let (mesh, relaxation) = crate::start::initial_mesh(&cfg, false, &mut NoProgress)?;
            let snapshots = folder.join("snapshots");
            std::fs::create_dir_all(&snapshots).map_err(|source| RunOneError::Io {
                file: snapshots,
                what: "cannot create the folder",
                source,
            })?;
            let record = crate::start::start_record(&cfg, &mesh, relaxation);
            crate::start::write_record(&run_folder, &record).map_err(|source| RunOneError::Io {
                file: run_folder.path(crate::start::START_FILE),
                what: "cannot write",
                source,
            })?;
            let (sim, _) = Simulation::begin(&cfg, mesh);
            RunState::new(cfg, sim)
        }
    };
    if let Some(choice) = state.config.integrator_choice() {
        let _ = writeln!(log, "{choice}");
    }
    state.sim.set_parallel(false);
    Ok(if state.execute_until(&run_folder, stop)? {
        Worked::Finished { before: false }
    } else {
        Worked::Stopped
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A prepared folder of a short run with divisions and checkpoints.
    fn prepared(dir: &Path) -> PathBuf {
        let cfg = Config::default()
            .with_overrides(
                &[
                    "mesh.cells=12",
                    "proliferation.k0=0.5",
                    "run.target_cells=15",
                    "run.t_max=0.6",
                    "run.output_every=0.2",
                    "run.checkpoint_every=0.2",
                ]
                .map(String::from),
            )
            .unwrap();
        let folder = dir.join("run");
        super::super::folders::write_run_config(&folder.join("config.toml"), &cfg, false, "")
            .unwrap();
        folder
    }

    fn summary(folder: &Path) -> serde_json::Value {
        let mut v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(folder.join("summary.json")).unwrap()).unwrap();
        let o = v.as_object_mut().unwrap();
        o.remove("wall_seconds");
        o.remove("cpu_seconds");
        v
    }

    #[test]
    fn a_stopped_run_goes_on_to_the_run_left_alone_and_a_finished_one_is_kept() {
        let dir = tempfile::tempdir().unwrap();
        let whole = prepared(&dir.path().join("whole"));
        let mut log = Vec::new();
        let w = run_one(&whole, &mut log, |_| ControlFlow::Continue(())).unwrap();
        assert!(matches!(w, Worked::Finished { before: false }), "{w:?}");
        let log = String::from_utf8(log).unwrap();
        assert!(log.starts_with("running "), "{log}");
        for f in ["start.json", "timeseries.csv", "final.vt3d", CHECKPOINT] {
            assert!(whole.join(f).is_file(), "{f}");
        }
        let want = summary(&whole);
        assert_eq!(want["status"], "finished");
        assert!(want["steps"].as_u64().unwrap() > 300, "{want}");

        let parts = prepared(&dir.path().join("parts"));
        let stop_at = |n: u64| {
            move |s: &RunState| {
                if s.sim.counters.steps >= n {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            }
        };
        let w = run_one(&parts, &mut std::io::sink(), stop_at(250)).unwrap();
        assert!(matches!(w, Worked::Stopped), "{w:?}");
        assert!(!parts.join("summary.json").exists());
        // Resumed from the checkpoint before step 250, stopped again, then run out.
        let w = run_one(&parts, &mut std::io::sink(), stop_at(450)).unwrap();
        assert!(matches!(w, Worked::Stopped), "{w:?}");
        let w = run_one(&parts, &mut std::io::sink(), |_| ControlFlow::Continue(())).unwrap();
        assert!(matches!(w, Worked::Finished { before: false }), "{w:?}");
        assert_eq!(summary(&parts), want);
        for f in ["timeseries.csv", "sides.csv", "start.json", "final.vt3d"] {
            assert_eq!(
                std::fs::read(parts.join(f)).unwrap(),
                std::fs::read(whole.join(f)).unwrap(),
                "{f}"
            );
        }
        // Finished: nothing is run again.
        let before = std::fs::read(whole.join("summary.json")).unwrap();
        let w = run_one(&whole, &mut std::io::sink(), |_| panic!("ran again")).unwrap();
        assert!(matches!(w, Worked::Finished { before: true }), "{w:?}");
        assert_eq!(std::fs::read(whole.join("summary.json")).unwrap(), before);
    }

    #[test]
    fn an_unreadable_checkpoint_starts_the_run_over_and_bad_input_is_input() {
        let dir = tempfile::tempdir().unwrap();
        let folder = prepared(dir.path());
        let w = run_one(&folder, &mut std::io::sink(), |s| {
            if s.sim.counters.steps >= 100 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
        .unwrap();
        assert!(matches!(w, Worked::Stopped));
        std::fs::write(folder.join(CHECKPOINT), b"damaged").unwrap();
        let mut log = Vec::new();
        run_one(&folder, &mut log, |_| ControlFlow::Continue(())).unwrap();
        let log = String::from_utf8(log).unwrap();
        assert!(
            log.contains("warning: ") && log.contains("starting the run over"),
            "{log}"
        );
        assert_eq!(summary(&folder)["status"], "finished");

        let bad = dir.path().join("bad");
        std::fs::create_dir_all(&bad).unwrap();
        std::fs::write(
            bad.join("config.toml"),
            "[mesh]\ninitial = \"no/such.vt3d\"\n",
        )
        .unwrap();
        let e = run_one(&bad, &mut std::io::sink(), |_| ControlFlow::Continue(())).unwrap_err();
        assert!(
            e.is_input() && e.to_string().contains("no/such.vt3d"),
            "{e}"
        );
        std::fs::remove_file(bad.join("config.toml")).unwrap();
        let e = run_one(&bad, &mut std::io::sink(), |_| ControlFlow::Continue(())).unwrap_err();
        assert!(e.is_input() && e.to_string().contains("config.toml"), "{e}");
    }

    #[test]
    fn a_held_folder_is_left_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let folder = prepared(dir.path());
        let _held = RunLock::acquire(&folder).unwrap();
        let w = run_one(&folder, &mut std::io::sink(), |_| panic!("ran")).unwrap();
        assert!(matches!(w, Worked::Held(_)), "{w:?}");
        assert!(!folder.join("start.json").exists());
    }
}
