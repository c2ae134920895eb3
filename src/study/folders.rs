//! A study's output folder: `DIR/sweep.json` and one folder per run with its
//! resolved `config.toml`, written before anything runs ([`prepare`]); which
//! runs are still to do ([`pending`]); and the reason of a run that failed
//! without a summary ([`record_failure`]). The schedulers (the command line's
//! process per run, the Python package's threads) share them, so a folder
//! prepared by one is resumed by the other.

use super::collect::{run_result, FAILED};
use super::manifest::{Manifest, MANIFEST};
use super::spec::Sweep;
use crate::io::config::Config;
use crate::run::RunStatus;
use std::path::{Path, PathBuf};

/// Why a study's folder could not be prepared.
#[derive(Debug, thiserror::Error)]
pub enum PrepareError {
    /// A file or folder could not be written or created.
    #[error("{}: {what}: {source}", file.display())]
    Io {
        /// The file or folder.
        file: PathBuf,
        /// What could not be done to it.
        what: &'static str,
        /// The system's error.
        source: std::io::Error,
    },
    /// `sweep.json` is there but is not a manifest.
    #[error("{}: not a sweep manifest: {msg}", file.display())]
    NotManifest {
        /// The `sweep.json`.
        file: PathBuf,
        /// The JSON reader's message.
        msg: String,
    },
    /// The folder holds another sweep's runs.
    #[error("{}: holds a different sweep (from {from})", dir.display())]
    DifferentSweep {
        /// The study's folder.
        dir: PathBuf,
        /// The sweep file its manifest names.
        from: String,
    },
    /// A run's `config.toml` holds another configuration; `why` is the
    /// caller's reason.
    #[error("{}: {why}", file.display())]
    Differs {
        /// The run's `config.toml`.
        file: PathBuf,
        /// The caller's reason.
        why: String,
    },
}

impl PrepareError {
    /// Whether the error is the user's input (the folder belongs to
    /// something else), not a failure to write.
    pub fn is_input(&self) -> bool {
        !matches!(self, PrepareError::Io { .. })
    }
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), PrepareError> {
    crate::io::write_durably(path, bytes).map_err(|source| PrepareError::Io {
        file: path.to_path_buf(),
        what: "cannot write",
        source,
    })
}

/// Write `out/sweep.json` and the `config.toml` of the runs of `sweep` with
/// indices `selected` (into [`Sweep::runs`]). A folder that holds the same
/// sweep keeps its files (its manifest is rewritten if only its description
/// changed, e.g. the sweep file moved); a folder that holds a different
/// sweep, or a run whose `config.toml` reads as another configuration than
/// the expansion, is refused.
pub fn prepare(sweep: &Sweep, out: &Path, selected: &[usize]) -> Result<(), PrepareError> {
    std::fs::create_dir_all(out).map_err(|source| PrepareError::Io {
        file: out.to_path_buf(),
        what: "cannot create the folder",
        source,
    })?;
    let man = Manifest::from_sweep(sweep);
    let man_path = out.join(MANIFEST);
    let same_sweep =
        |old: &Manifest| old.points == man.points && old.runs == man.runs && old.keys == man.keys;
    match std::fs::read(&man_path) {
        Ok(bytes) => {
            let old: Manifest =
                serde_json::from_slice(&bytes).map_err(|e| PrepareError::NotManifest {
                    file: man_path.clone(),
                    msg: e.to_string(),
                })?;
            if !same_sweep(&old) {
                return Err(PrepareError::DifferentSweep {
                    dir: out.to_path_buf(),
                    from: old.sweep_file,
                });
            }
            if old != man {
                write(&man_path, man.to_json().as_bytes())?;
            }
        }
        Err(_) => write(&man_path, man.to_json().as_bytes())?,
    }
    let runs = sweep.runs();
    for &i in selected {
        let r = &runs[i];
        // Equivalent text is accepted: a run folder written by an earlier
        // version, whose configuration lacks a key added since with its
        // default, belongs to the same sweep.
        write_run_config(
            &out.join(&r.folder).join("config.toml"),
            &r.config,
            true,
            "differs from the sweep's expansion (was the sweep file changed?)",
        )?;
    }
    Ok(())
}

/// Write a run's `config.toml` (and its folder), or keep the one there if it
/// holds the same text — or, with `accept_equivalent`, text that reads back
/// as the same configuration (written by another version of the program);
/// any other content is refused ([`PrepareError::Differs`] with `differs`).
pub fn write_run_config(
    path: &Path,
    config: &Config,
    accept_equivalent: bool,
    differs: &str,
) -> Result<(), PrepareError> {
    let text = config.to_toml_string();
    match std::fs::read_to_string(path) {
        Ok(old) if old == text => Ok(()),
        Ok(old)
            if accept_equivalent
                && Config::from_toml_str(&old, "").ok().as_ref() == Some(config) =>
        {
            Ok(())
        }
        Ok(_) => Err(PrepareError::Differs {
            file: path.to_path_buf(),
            why: differs.to_string(),
        }),
        Err(_) => write(path, text.as_bytes()),
    }
}

/// The runs of a study still to do, from its folders' state.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Pending {
    /// The folders to run, in the order given (a failed run's `failed.txt`
    /// removed when it is retried).
    pub queue: Vec<String>,
    /// Runs that had finished before.
    pub finished: usize,
    /// Runs that had failed before and are skipped (without `retry_failed`).
    pub skipped_failed: usize,
}

/// Which of `folders` (relative to `out`) are still to run: the unfinished
/// ones, and the failed ones only with `retry_failed` (their `failed.txt`
/// is then removed, so they count as pending).
pub fn pending(out: &Path, folders: &[String], retry_failed: bool) -> Pending {
    let mut p = Pending::default();
    for f in folders {
        let dir = out.join(f);
        match run_result(&dir).status {
            RunStatus::Finished => p.finished += 1,
            RunStatus::Failed(_) if !retry_failed => p.skipped_failed += 1,
            RunStatus::Failed(_) => {
                let _ = std::fs::remove_file(dir.join(FAILED));
                p.queue.push(f.clone());
            }
            RunStatus::Pending => p.queue.push(f.clone()),
        }
    }
    p
}

/// Record why the run in `folder` failed (its `failed.txt`, which
/// [`run_result`] and `collect` read).
pub fn record_failure(folder: &Path, reason: &str) -> std::io::Result<()> {
    std::fs::write(folder.join(FAILED), format!("{reason}\n"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(dir: &Path, grid: &str) -> Sweep {
        let text = format!(
            "replicas = 2\n[base]\nmesh.cells = 10\nrun.target_cells = 12\n[grid]\n{grid}\n"
        );
        Sweep::parse(&text, &dir.join("s.toml")).unwrap()
    }

    #[test]
    fn prepare_writes_the_manifest_and_configs_and_refuses_another_sweep() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let s = sweep(dir.path(), "\"mechanics.gamma_lni\" = [1.0, 9.0]");
        let runs = s.runs();
        prepare(&s, &out, &[0, 3]).unwrap();
        let man: Manifest =
            serde_json::from_slice(&std::fs::read(out.join(MANIFEST)).unwrap()).unwrap();
        assert_eq!(man, Manifest::from_sweep(&s));
        for (i, r) in runs.iter().enumerate() {
            let path = out.join(&r.folder).join("config.toml");
            if i == 0 || i == 3 {
                let cfg = Config::load(Some(&path), &[]).unwrap();
                assert_eq!(cfg, r.config, "{}", r.folder);
                assert_eq!(cfg.seed, r.seed);
            } else {
                assert!(!path.exists(), "{} not selected", r.folder);
            }
        }
        // Again: the same files, untouched.
        let before = std::fs::read(out.join(&runs[0].folder).join("config.toml")).unwrap();
        prepare(&s, &out, &[0, 1, 2, 3]).unwrap();
        assert_eq!(
            std::fs::read(out.join(&runs[0].folder).join("config.toml")).unwrap(),
            before
        );
        // Another sweep into the same folder.
        let other = sweep(dir.path(), "\"mechanics.gamma_lni\" = [1.0, 3.0]");
        let e = prepare(&other, &out, &[0]).unwrap_err();
        assert!(matches!(e, PrepareError::DifferentSweep { .. }), "{e}");
        assert!(
            e.is_input() && e.to_string().contains("different sweep"),
            "{e}"
        );
        // A run folder of an earlier version, its configuration without a
        // key added since (which takes its default): the same run, kept.
        let path = out.join(&runs[0].folder).join("config.toml");
        let older: String = String::from_utf8(before.clone())
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with("s_solver ="))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_ne!(older.as_bytes(), &before[..]);
        std::fs::write(&path, &older).unwrap();
        prepare(&s, &out, &[0]).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), older);
        // A run's configuration changed by hand.
        let path = out.join(&runs[1].folder).join("config.toml");
        std::fs::write(&path, "seed = 1\n").unwrap();
        let e = prepare(&s, &out, &[1]).unwrap_err();
        assert!(e.is_input() && e.to_string().contains("differs"), "{e}");
        assert!(e.to_string().contains("config.toml"), "{e}");
        std::fs::write(out.join(MANIFEST), "{").unwrap();
        let e = prepare(&s, &out, &[0]).unwrap_err();
        assert!(
            e.is_input() && e.to_string().contains("not a sweep manifest"),
            "{e}"
        );
    }

    #[test]
    fn an_equivalent_config_is_kept_only_when_accepted() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r").join("config.toml");
        let cfg = Config::default();
        write_run_config(&path, &cfg, false, "x").unwrap();
        // The same configuration in other words (only the keys it changes).
        std::fs::write(&path, "[mechanics]\ngamma_lni = 9.0\n").unwrap();
        assert!(write_run_config(&path, &cfg, false, "differs").is_err());
        write_run_config(&path, &cfg, true, "differs").unwrap();
        let other = cfg.with_overrides(&["seed=7".into()]).unwrap();
        assert!(write_run_config(&path, &other, true, "differs").is_err());
    }

    #[test]
    fn pending_skips_finished_runs_and_failed_ones_unless_retried() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path();
        let folders: Vec<String> = ["a", "b", "c"].map(String::from).to_vec();
        for f in &folders {
            std::fs::create_dir_all(out.join(f)).unwrap();
        }
        std::fs::write(out.join("a/summary.json"), r#"{"status": "finished"}"#).unwrap();
        record_failure(&out.join("b"), "exit code 2: no mesh").unwrap();
        assert_eq!(
            run_result(&out.join("b")).status,
            RunStatus::Failed("exit code 2: no mesh".into())
        );
        let p = pending(out, &folders, false);
        assert_eq!(
            p,
            Pending {
                queue: vec!["c".into()],
                finished: 1,
                skipped_failed: 1
            }
        );
        let p = pending(out, &folders, true);
        assert_eq!(p.queue, ["b", "c"]);
        assert_eq!((p.finished, p.skipped_failed), (1, 0));
        assert!(!out.join("b").join(FAILED).exists());
    }
}
