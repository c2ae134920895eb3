//! The starting tissue of a run: what `mesh.initial` says, made the one way
//! every caller makes it (`spheroid run`, `sweep`, `ensemble`, `compare` and
//! the Python package), so a configuration and seed fix the start.
//!
//! A generated aggregate ([`crate::init::generate`], seeded with `seed`) is
//! relaxed to rest ([`crate::relax`], criterion `mesh.relax_max_force`)
//! unless `mesh.relax = false`; a mesh file is read and used as given.
//! [`start_record`] is what a run folder's `start.json` says of it
//! ([`write_record`] writes it).

use crate::io::config::{Config, InitialMesh};
use crate::io::output::RunFolder;
use crate::mesh::Mesh;
use crate::relax::{RelaxError, RelaxOptions, RelaxReport};
use crate::run::Progress;
use crate::sim::SimParams;

/// Why a start could not be made.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The aggregate could not be generated.
    #[error("generating a {cells}-cell aggregate: {source}")]
    Generate {
        /// The requested cell count (`mesh.cells`).
        cells: usize,
        /// The generator's error.
        source: crate::init::InitError,
    },
    /// The mesh file could not be read (bad input).
    #[error(transparent)]
    Read(#[from] crate::io::InputError),
    /// The aggregate could not be relaxed.
    #[error("relaxing the aggregate: {0}")]
    Relax(RelaxError),
}

impl StartError {
    /// Whether the error is the user's input (a command exits with code 2):
    /// an unreadable or invalid mesh file, or an option out of range.
    pub fn is_input(&self) -> bool {
        match self {
            StartError::Generate { source, .. } => {
                matches!(source, crate::init::InitError::Option { .. })
            }
            StartError::Read(_) => true,
            StartError::Relax(e) => matches!(e, RelaxError::Option { .. }),
        }
    }
}

/// The starting tissue of `cfg`, and the report of its relaxation (`None`
/// for a mesh file, or with `mesh.relax = false`). The relaxation evaluates
/// its forces on the caller's rayon pool when `parallel` (the same mesh to
/// the bit) and reports its progress to `progress`.
pub fn initial_mesh(
    cfg: &Config,
    parallel: bool,
    progress: &mut dyn Progress,
) -> Result<(Mesh, Option<RelaxReport>), StartError> {
    match &cfg.mesh.initial {
        InitialMesh::Generate => {
            let m = crate::init::generate(cfg.mesh.cells, cfg.seed).map_err(|source| {
                StartError::Generate {
                    cells: cfg.mesh.cells,
                    source,
                }
            })?;
            if !cfg.mesh.relax {
                return Ok((m, None));
            }
            let (m, r) = relax(m, cfg, cfg.mesh.relax_max_force, parallel, progress)
                .map_err(StartError::Relax)?;
            Ok((m, Some(r)))
        }
        InitialMesh::File(p) => Ok((crate::io::read_mesh(p)?, None)),
    }
}

/// Relax `mesh` to rest under the mechanics of `cfg` until no vertex force
/// exceeds `max_force` ([`crate::relax::relax_with`], the other options at
/// their defaults).
pub fn relax(
    mesh: Mesh,
    cfg: &Config,
    max_force: f64,
    parallel: bool,
    progress: &mut dyn Progress,
) -> Result<(Mesh, RelaxReport), RelaxError> {
    let opts = RelaxOptions {
        max_force,
        ..Default::default()
    };
    crate::relax::relax_with(
        mesh,
        &SimParams::from_config(cfg),
        &opts,
        parallel,
        progress,
    )
}

/// `start.json` of a run from `mesh`, the start of `cfg`: where it came from
/// (a generated aggregate with its seed, or the mesh file), its size, and
/// its relaxation's `report`.
pub fn start_record(cfg: &Config, mesh: &Mesh, report: Option<RelaxReport>) -> serde_json::Value {
    let source = match &cfg.mesh.initial {
        InitialMesh::Generate => serde_json::json!({
            "generated": { "cells": cfg.mesh.cells, "seed": cfg.seed },
        }),
        InitialMesh::File(p) => serde_json::json!({ "file": p.display().to_string() }),
    };
    serde_json::json!({
        "source": source,
        "cells": mesh.n_cells(),
        "vertices": mesh.n_vertices(),
        "relaxation": report.map(|r| serde_json::json!({
            "max_force_criterion": cfg.mesh.relax_max_force,
            "report": r,
        })),
    })
}

/// The file of a run folder that records its start.
pub const START_FILE: &str = "start.json";

/// Write `record` ([`start_record`]) as `folder`'s `start.json`, durably and
/// atomically.
pub fn write_record(folder: &RunFolder, record: &serde_json::Value) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(record).expect("a JSON value serializes") + "\n";
    folder.write(START_FILE, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::NoProgress;

    fn small(cells: usize, relax: bool) -> Config {
        Config::default()
            .with_overrides(&[format!("mesh.cells={cells}"), format!("mesh.relax={relax}")])
            .unwrap()
    }

    #[test]
    fn a_generated_start_is_the_seeded_aggregate_relaxed() {
        let cfg = small(20, true);
        let (m, report) = initial_mesh(&cfg, false, &mut NoProgress).unwrap();
        let raw = crate::init::generate(20, cfg.seed).unwrap();
        let (want, want_report) =
            relax(raw, &cfg, cfg.mesh.relax_max_force, false, &mut NoProgress).unwrap();
        assert_eq!(report, Some(want_report));
        assert!(report.unwrap().max_force <= cfg.mesh.relax_max_force || !report.unwrap().reached);
        assert_eq!(m.positions(), want.positions());
        crate::mesh::validate(&m).unwrap();
        let rec = start_record(&cfg, &m, report);
        assert_eq!(rec["source"]["generated"]["seed"], cfg.seed);
        assert_eq!(rec["cells"], m.n_cells());
        assert_eq!(rec["relaxation"]["report"]["steps"], report.unwrap().steps);
        let dir = tempfile::tempdir().unwrap();
        write_record(&RunFolder::new(dir.path()), &rec).unwrap();
        let text = std::fs::read_to_string(dir.path().join(START_FILE)).unwrap();
        assert!(text.ends_with("}\n"), "{text}");
        assert_eq!(
            serde_json::from_str::<serde_json::Value>(&text).unwrap(),
            rec
        );
    }

    #[test]
    fn without_relaxation_the_start_is_the_aggregate_and_a_file_is_read() {
        let cfg = small(20, false);
        let (m, report) = initial_mesh(&cfg, false, &mut NoProgress).unwrap();
        assert!(report.is_none());
        assert_eq!(
            m.positions(),
            crate::init::generate(20, cfg.seed).unwrap().positions()
        );
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("start.vt3d");
        crate::io::vt3d::write(&m, &path).unwrap();
        let cfg = cfg
            .with_overrides(&[format!("mesh.initial={}", path.display())])
            .unwrap();
        let (read, report) = initial_mesh(&cfg, false, &mut NoProgress).unwrap();
        assert!(report.is_none());
        assert_eq!(read.n_cells(), m.n_cells());
        assert_eq!(
            start_record(&cfg, &read, None)["relaxation"],
            serde_json::Value::Null
        );
        let missing = cfg
            .with_overrides(&[format!(
                "mesh.initial={}",
                dir.path().join("no.vt3d").display()
            )])
            .unwrap();
        let e = initial_mesh(&missing, false, &mut NoProgress).unwrap_err();
        assert!(e.is_input(), "{e}");
        assert!(e.to_string().contains("no.vt3d"), "{e}");
    }
}
