//! A whole run: the simulation plus its outputs, checkpoints and stopping rules.
//!
//! The run writes a row of measurements (and a snapshot) at `t = 0` and every
//! `run.output_every`, a checkpoint every `run.checkpoint_every`, and stops
//! when the tissue reaches `run.target_cells` or the time reaches `run.t_max`.
//! Everything the loop needs to continue — the tissue, the generator, the
//! counters, the rows written so far, the next output and checkpoint times —
//! is in [`RunState`], which the checkpoint stores whole; `resume` therefore
//! continues exactly as if the run had not been interrupted.

use crate::io::config::Config;
use crate::io::output::{sides_csv, timeseries_csv, Observation, RunFolder};
use crate::io::{vt3d, vtu};
use crate::sim::{SimParams, Simulation};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Name of the checkpoint file in a run folder.
pub const CHECKPOINT: &str = "checkpoint.json";

/// Everything a run needs to continue.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunState {
    pub config: Config,
    pub sim: Simulation,
    pub rows: Vec<Observation>,
    /// `(time, file)` of every snapshot written.
    pub snapshots: Vec<(f64, String)>,
    /// Index `k` of the next output time `k · output_every`.
    pub next_output: u64,
    /// Index `k` of the next checkpoint time `k · checkpoint_every`.
    pub next_checkpoint: u64,
    /// Wall time spent before the current session of this run.
    pub wall_seconds: f64,
    /// `None` while running; `"finished"` or the reason the run stopped.
    pub status: Option<String>,
}

/// Why a run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The dynamics failed (the last good state is on disk).
    #[error("the simulation stopped at t = {t}: {reason}")]
    Numerical { t: f64, reason: String },
    /// An output file could not be written.
    #[error("{file}: {source}")]
    Write {
        file: String,
        source: std::io::Error,
    },
}

fn werr(file: &str) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Write {
        file: file.to_string(),
        source,
    }
}

impl RunState {
    pub fn new(config: Config, sim: Simulation) -> Self {
        Self {
            config,
            sim,
            rows: Vec::new(),
            snapshots: Vec::new(),
            next_output: 0,
            next_checkpoint: 1,
            wall_seconds: 0.0,
            status: None,
        }
    }

    pub fn params(&self) -> SimParams {
        SimParams::from_config(&self.config)
    }

    fn done(&self) -> bool {
        let t = &self.sim.tissue;
        t.mesh.n_cells() >= self.config.run.target_cells || t.time >= self.config.run.t_max
    }

    /// Run until a stopping rule holds, writing outputs into `folder`.
    /// `progress` is called after every step with the state.
    pub fn execute(
        &mut self,
        folder: &RunFolder,
        mut progress: impl FnMut(&RunState),
    ) -> Result<(), RunError> {
        let params = self.params();
        let start = Instant::now();
        let wall0 = self.wall_seconds;
        let eps = 0.5 * params.dt;
        let out_every = self.config.run.output_every;
        let ck_every = self.config.run.checkpoint_every;
        if self.rows.is_empty() {
            self.output(folder, &params)?;
        }
        while !self.done() {
            if let Err(e) = self.sim.step(&params) {
                let t = self.sim.tissue.time;
                self.wall_seconds = wall0 + start.elapsed().as_secs_f64();
                self.status = Some(format!("failed at t = {t}: {e}"));
                // The step left the tissue as it was: it is the last good state.
                self.finish_files(folder, &params)?;
                return Err(RunError::Numerical {
                    t,
                    reason: e.to_string(),
                });
            }
            let t = self.sim.tissue.time;
            if t >= self.next_output as f64 * out_every - eps {
                self.output(folder, &params)?;
            }
            if t >= self.next_checkpoint as f64 * ck_every - eps {
                self.next_checkpoint += 1;
                self.wall_seconds = wall0 + start.elapsed().as_secs_f64();
                self.checkpoint(folder)?;
            }
            progress(self);
        }
        let last_t = self.rows.last().map(|r| r.t);
        if last_t != Some(self.sim.tissue.time) {
            self.output(folder, &params)?;
        }
        self.status = Some("finished".into());
        self.wall_seconds = wall0 + start.elapsed().as_secs_f64();
        self.finish_files(folder, &params)
    }

    /// Measure the current state.
    pub fn observe(&mut self, params: &SimParams) -> Observation {
        let energy = self.sim.energy(params).total();
        let t = &self.sim.tissue;
        let m = &t.mesh;
        let lambda = params.proliferation.lambda;
        let mut census: Vec<usize> = Vec::new();
        let (mut living, mut necrotic) = (0, 0);
        for c in m.cells() {
            let l = t.layer[c.idx()] as usize;
            if l >= 1 {
                if census.len() < l {
                    census.resize(l, 0);
                }
                census[l - 1] += 1;
            }
            if l >= 1 && l as u32 <= lambda {
                living += 1;
            } else {
                necrotic += 1;
            }
        }
        let shape = measure(t, lambda, self.config.analysis.unit_section_normal());
        let c = &self.sim.counters;
        Observation {
            t: t.time,
            steps: c.steps,
            cells: m.n_cells(),
            living,
            necrotic,
            volume: shape.volume,
            area: shape.area,
            v: shape.reduced_volume,
            s: shape.reduced_perimeter,
            energy,
            divisions: c.divisions,
            i_to_h: c.i_to_h,
            h_to_i: c.h_to_i,
            layer_census: census,
            side_histogram: shape.side_histogram,
        }
    }

    fn output(&mut self, folder: &RunFolder, params: &SimParams) -> Result<(), RunError> {
        let obs = self.observe(params);
        let name = RunFolder::snapshot_name(self.snapshots.len());
        let t = &self.sim.tissue;
        let data = cell_data(t, params.proliferation.lambda);
        let path = folder.path(&name);
        vtu::write(&t.mesh, &data, &path).map_err(|e| RunError::Write {
            file: path.display().to_string(),
            source: std::io::Error::other(e.to_string()),
        })?;
        self.snapshots.push((obs.t, name));
        vtu::write_pvd(&folder.path("snapshots.pvd"), &self.snapshots).map_err(werr("snapshots.pvd"))?;
        self.rows.push(obs);
        self.next_output += 1;
        folder
            .write("timeseries.csv", timeseries_csv(&self.rows).as_bytes())
            .map_err(werr("timeseries.csv"))?;
        folder
            .write("sides.csv", sides_csv(&self.rows).as_bytes())
            .map_err(werr("sides.csv"))?;
        Ok(())
    }

    /// Write the checkpoint (atomically: the previous one stays until the new one is complete).
    pub fn checkpoint(&self, folder: &RunFolder) -> Result<(), RunError> {
        let json = serde_json::to_vec(self).map_err(|e| RunError::Write {
            file: CHECKPOINT.into(),
            source: std::io::Error::other(e),
        })?;
        folder.write(CHECKPOINT, &json).map_err(werr(CHECKPOINT))
    }

    /// The summary of the current state.
    pub fn summary(&self) -> serde_json::Value {
        let last = self.rows.last().cloned().unwrap_or_default();
        let c = &self.sim.counters;
        serde_json::json!({
            "status": self.status.clone().unwrap_or_else(|| "running".into()),
            "cells": self.sim.tissue.mesh.n_cells(),
            "t": self.sim.tissue.time,
            "steps": c.steps,
            "v": last.v,
            "S": last.s,
            "volume": last.volume,
            "area": last.area,
            "energy": last.energy,
            "living": last.living,
            "necrotic": last.necrotic,
            "layer_census": last.layer_census,
            "side_histogram": last.side_histogram,
            "divisions": c.divisions,
            "postponed_divisions": c.postponed_divisions,
            "i_to_h": c.i_to_h,
            "h_to_i": c.h_to_i,
            "seed": self.config.seed,
            "wall_seconds": self.wall_seconds,
        })
    }

    fn finish_files(&mut self, folder: &RunFolder, params: &SimParams) -> Result<(), RunError> {
        let t = &self.sim.tissue;
        vt3d::write(&t.mesh, &folder.path("final.vt3d")).map_err(werr("final.vt3d"))?;
        let svg = cross_section_picture(t, params.proliferation.lambda, &self.config);
        folder
            .write("cross_section.svg", svg.as_bytes())
            .map_err(werr("cross_section.svg"))?;
        let summary = serde_json::to_string_pretty(&self.summary()).unwrap_or_default();
        folder
            .write("summary.json", summary.as_bytes())
            .map_err(werr("summary.json"))?;
        self.checkpoint(folder)
    }
}

/// The shape measures of one state.
struct Shape {
    volume: f64,
    area: f64,
    reduced_volume: f64,
    reduced_perimeter: f64,
    side_histogram: std::collections::BTreeMap<usize, usize>,
}

fn measure(t: &crate::tissue::Tissue, _lambda: u32, _normal: crate::mesh::Vec3) -> Shape {
    let m = &t.mesh;
    let volume: f64 = m.cells().map(|c| crate::geometry::cell_volume(m, c)).sum();
    let mut area = 0.0;
    let mut side_histogram = std::collections::BTreeMap::new();
    for f in m.faces().filter(|&f| m.is_exterior_face(f)) {
        area += crate::geometry::face_area(m, f);
        *side_histogram.entry(m.face_edges(f).len()).or_insert(0) += 1;
    }
    Shape {
        volume,
        area,
        reduced_volume: 6.0 * std::f64::consts::PI.sqrt() * volume / area.powf(1.5),
        reduced_perimeter: f64::NAN,
        side_histogram,
    }
}

/// The per-cell data of a snapshot.
fn cell_data(t: &crate::tissue::Tissue, lambda: u32) -> Vec<(&'static str, vtu::CellValues)> {
    use vtu::CellValues::*;
    let m = &t.mesh;
    let cells: Vec<_> = m.cells().collect();
    let layer: Vec<i64> = cells.iter().map(|c| t.layer[c.idx()] as i64).collect();
    let necrotic: Vec<u8> = cells
        .iter()
        .map(|c| !crate::biology::proliferation::is_living(t.layer[c.idx()], lambda) as u8)
        .collect();
    let volume: Vec<f64> = cells.iter().map(|&c| crate::geometry::cell_volume(m, c)).collect();
    let target: Vec<f64> = cells.iter().map(|c| t.target_volume[c.idx()]).collect();
    let growing: Vec<u8> = cells.iter().map(|c| t.growing[c.idx()] as u8).collect();
    vec![
        ("layer", Int64(layer)),
        ("necrotic", UInt8(necrotic)),
        ("volume", Float64(volume)),
        ("target_volume", Float64(target)),
        ("growing", UInt8(growing)),
    ]
}

fn cross_section_picture(_t: &crate::tissue::Tissue, _lambda: u32, _config: &Config) -> String {
    String::from("<svg xmlns=\"http://www.w3.org/2000/svg\"/>")
}

/// `spheroid analyze DIR`.
pub fn analyze_folder(dir: &std::path::Path, _quiet: bool) -> Result<(), crate::cli::Failure> {
    Err(crate::cli::Failure::other(anyhow::anyhow!(
        "{}: analyze is not available yet",
        dir.display()
    )))
}
