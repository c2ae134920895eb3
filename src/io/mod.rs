//! Input and output: configuration, the `.vt3d` text format, VTK XML files,
//! run folders and checkpoints.

pub mod checkpoint;
pub mod config;
pub mod lock;
pub mod output;
pub mod vt3d;
pub mod vtu;

use std::path::{Path, PathBuf};

/// A problem with a user's input file: names the file and, where known, the line.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error("{}: line {line}: {msg}", file.display())]
    Line {
        file: PathBuf,
        line: usize,
        msg: String,
    },
    #[error("{}: {msg}", file.display())]
    File { file: PathBuf, msg: String },
    #[error("{}: {source}", file.display())]
    Io {
        file: PathBuf,
        source: std::io::Error,
    },
}

impl InputError {
    pub fn file(file: &Path, msg: impl Into<String>) -> Self {
        InputError::File {
            file: file.to_path_buf(),
            msg: msg.into(),
        }
    }
    pub fn line(file: &Path, line: usize, msg: impl Into<String>) -> Self {
        InputError::Line {
            file: file.to_path_buf(),
            line,
            msg: msg.into(),
        }
    }
}

/// Write a file atomically: to a temporary sibling, then rename over the target.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(d) = dir {
        std::fs::create_dir_all(d)?;
    }
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}
