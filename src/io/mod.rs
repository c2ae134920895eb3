//! Input and output: configuration, the `.vt3d` text format, VTK XML files,
//! run folders, checkpoints and decision lists.

pub mod checkpoint;
pub mod config;
pub mod decisions;
pub mod lock;
pub mod output;
pub mod vt3d;
pub mod vtu;

use std::path::{Path, PathBuf};

/// The mesh file formats, named by a file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// The `.vt3d` text format ([`vt3d`]).
    Vt3d,
    /// VTK XML unstructured grid, `.vtu` ([`vtu`]).
    Vtu,
}

impl MeshFormat {
    /// The format a file name asks for by its extension (any case); an
    /// error naming the file for any other name, so that a writer can check
    /// it before doing the work.
    pub fn of(path: &Path) -> Result<Self, InputError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("vt3d") => Ok(MeshFormat::Vt3d),
            Some("vtu") => Ok(MeshFormat::Vtu),
            _ => Err(InputError::file(
                path,
                "unknown mesh format: the file name must end in .vt3d or .vtu",
            )),
        }
    }
}

/// Read a mesh by extension (`.vt3d` or `.vtu`).
pub fn read_mesh(path: &Path) -> Result<crate::mesh::Mesh, InputError> {
    match MeshFormat::of(path)? {
        MeshFormat::Vt3d => vt3d::read(path),
        MeshFormat::Vtu => vtu::read(path),
    }
}

/// A problem with a user's input file: names the file and, where known, the line.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// A problem at a line of a text file.
    #[error("{}: line {line}: {msg}", file.display())]
    Line {
        /// The file.
        file: PathBuf,
        /// The line, from 1.
        line: usize,
        /// What is wrong there.
        msg: String,
    },
    /// A problem with the file as a whole (its format, its mesh).
    #[error("{}: {msg}", file.display())]
    File {
        /// The file.
        file: PathBuf,
        /// What is wrong with it.
        msg: String,
    },
    /// The file could not be read.
    #[error("{}: {source}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

impl InputError {
    /// A problem with `file` as a whole.
    pub fn file(file: &Path, msg: impl Into<String>) -> Self {
        InputError::File {
            file: file.to_path_buf(),
            msg: msg.into(),
        }
    }
    /// A problem at `line` (from 1) of `file`.
    pub fn line(file: &Path, line: usize, msg: impl Into<String>) -> Self {
        InputError::Line {
            file: file.to_path_buf(),
            line,
            msg: msg.into(),
        }
    }
}

/// Write a file durably and atomically: to a temporary sibling, `fsync`,
/// rename over the target, `fsync` of the folder (created if needed). The
/// one file writer of the crate: a reader never sees a partial file, and a
/// crash leaves the old file or the new one.
pub fn write_durably(file: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let dir = file
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = file
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, file)?;
    // The rename is durable only once the folder's entry is on disk.
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}
