//! The starting tissue of a run (docs/model.md §9): the configuration's
//! generated aggregate, relaxed to rest unless `mesh.relax = false`, or its
//! mesh file as given; and the record of where it came from (`start.json`
//! of a run folder, docs/outputs.md).

use crate::init::InitError;
use crate::io::config::{Config, InitialMesh};
use crate::io::InputError;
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
        source: InitError,
    },
    /// The generated aggregate could not be relaxed to rest.
    #[error("relaxing the aggregate: {0}")]
    Relax(RelaxError),
    /// The mesh file could not be read.
    #[error(transparent)]
    Read(#[from] InputError),
}

impl StartError {
    /// Whether the error is the user's input (a mesh file, an option out of
    /// range) rather than a failure of the generator or the relaxation.
    pub fn is_input(&self) -> bool {
        match self {
            StartError::Generate { source, .. } => matches!(source, InitError::Option { .. }),
            StartError::Relax(e) => matches!(e, RelaxError::Option { .. }),
            StartError::Read(_) => true,
        }
    }
}

/// Relax `m` to rest under the mechanics of `cfg` ([`crate::relax`]), until
/// its largest vertex force is at most `max_force`; `parallel` computes the
/// forces on the current rayon pool (the same mesh on any number of threads).
pub fn relax_mesh(
    m: Mesh,
    cfg: &Config,
    max_force: f64,
    parallel: bool,
    progress: &mut dyn Progress,
) -> Result<(Mesh, RelaxReport), RelaxError> {
    let opts = RelaxOptions {
        max_force,
        ..Default::default()
    };
    crate::relax::relax_with(m, &SimParams::from_config(cfg), &opts, parallel, progress)
}

/// The starting tissue of `cfg` and its relaxation's report (`None`: a mesh
/// file, or `mesh.relax = false`).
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
            relax_mesh(m, cfg, cfg.mesh.relax_max_force, parallel, progress)
                .map(|(m, r)| (m, Some(r)))
                .map_err(StartError::Relax)
        }
        InitialMesh::File(p) => Ok((crate::io::read_mesh(p)?, None)),
    }
}

/// The record of a start `m` of `cfg`: where it came from (a generated
/// aggregate with its seed and its relaxation's report, or the mesh file) and
/// its size.
pub fn start_record(cfg: &Config, m: &Mesh, report: Option<&RelaxReport>) -> serde_json::Value {
    let source = match &cfg.mesh.initial {
        InitialMesh::Generate => serde_json::json!({
            "generated": { "cells": cfg.mesh.cells, "seed": cfg.seed },
        }),
        InitialMesh::File(p) => serde_json::json!({ "file": p.display().to_string() }),
    };
    serde_json::json!({
        "source": source,
        "cells": m.n_cells(),
        "vertices": m.n_vertices(),
        "relaxation": report.map(|r| serde_json::json!({
            "max_force_criterion": cfg.mesh.relax_max_force,
            "report": r,
        })),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::NoProgress;

    #[test]
    fn a_generated_start_is_relaxed_and_recorded() {
        let mut cfg = Config::default();
        cfg.mesh.cells = 20;
        cfg.seed = 3;
        let (m, report) = initial_mesh(&cfg, false, &mut NoProgress).unwrap();
        crate::mesh::validate(&m).unwrap();
        let r = report.expect("a generated start is relaxed by default");
        assert!(r.max_force <= cfg.mesh.relax_max_force || !r.reached);
        let rec = start_record(&cfg, &m, Some(&r));
        assert_eq!(rec["source"]["generated"]["seed"], 3);
        assert_eq!(rec["cells"], m.n_cells());
        assert_eq!(rec["relaxation"]["report"]["steps"], r.steps);
        // The same configuration gives the same start.
        let (m2, _) = initial_mesh(&cfg, false, &mut NoProgress).unwrap();
        assert_eq!(
            crate::sys::fnv1a(format!("{:?}", m.positions()).as_bytes()),
            crate::sys::fnv1a(format!("{:?}", m2.positions()).as_bytes())
        );
        cfg.mesh.relax = false;
        assert!(initial_mesh(&cfg, false, &mut NoProgress)
            .unwrap()
            .1
            .is_none());
    }

    #[test]
    fn a_missing_mesh_file_is_bad_input() {
        let mut cfg = Config::default();
        cfg.mesh.initial = InitialMesh::File("/nonexistent/start.vt3d".into());
        let e = initial_mesh(&cfg, false, &mut NoProgress).unwrap_err();
        assert!(e.is_input(), "{e}");
        assert!(e.to_string().contains("/nonexistent/start.vt3d"), "{e}");
    }
}
