//! One process per run folder: an OS advisory lock on `DIR/.lock`.
//!
//! `run`, `resume` and each run of a `sweep` hold an exclusive `flock` on the
//! folder's `.lock` file while they work on the folder. The operating system
//! releases it when the process ends, however it ends (a killed run needs no
//! cleanup; a stale `.lock` file is harmless: only the lock counts, not the
//! file). The holder writes its process id into the file, so a second
//! process can say who holds the folder.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The lock file's name inside a run folder.
pub const LOCK_FILE: &str = ".lock";

/// Why a run folder could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds the folder.
    #[error("{}: another process (pid {}) is running this folder", dir.display(), pid.map_or("unknown".to_string(), |p| p.to_string()))]
    Held {
        /// The run folder.
        dir: PathBuf,
        /// The holder's process id, as it wrote it (`None` if unreadable).
        pid: Option<u32>,
    },
    /// The lock file could not be opened or locked.
    #[error("{}: cannot lock the folder: {source}", dir.display())]
    Io {
        /// The run folder.
        dir: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// An exclusive hold on a run folder, released when dropped (or when the
/// process dies).
#[derive(Debug)]
pub struct RunLock {
    _file: File,
    dir: PathBuf,
}

impl RunLock {
    /// Lock `dir` (which must exist) for this process, or say who holds it.
    pub fn acquire(dir: &Path) -> Result<RunLock, LockError> {
        let io = |source| LockError::Io {
            dir: dir.to_path_buf(),
            source,
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(dir.join(LOCK_FILE))
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut s = String::new();
                let _ = file.read_to_string(&mut s);
                return Err(LockError::Held {
                    dir: dir.to_path_buf(),
                    pid: s.trim().parse().ok(),
                });
            }
            Err(TryLockError::Error(e)) => return Err(io(e)),
        }
        file.set_len(0).map_err(io)?;
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        writeln!(file, "{}", std::process::id()).map_err(io)?;
        file.flush().map_err(io)?;
        Ok(RunLock {
            _file: file,
            dir: dir.to_path_buf(),
        })
    }

    /// The locked folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_a_held_folder_names_the_holder() {
        let d = tempfile::tempdir().unwrap();
        let first = RunLock::acquire(d.path()).unwrap();
        // A second open file description conflicts even in the same process.
        match RunLock::acquire(d.path()) {
            Err(LockError::Held { pid, dir }) => {
                assert_eq!(pid, Some(std::process::id()));
                assert_eq!(dir, d.path());
            }
            other => panic!("expected Held, got {other:?}"),
        }
        assert_eq!(first.dir(), d.path());
        drop(first);
        // Released on drop: the folder can be locked again.
        RunLock::acquire(d.path()).unwrap();
    }
}
