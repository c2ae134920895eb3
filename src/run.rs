//! A whole run: the simulation plus its outputs, checkpoints and stopping rules.
//!
//! The run writes a row of measurements (and a snapshot) at `t = 0` and every
//! `run.output_every`, a checkpoint every `run.checkpoint_every`, and stops
//! when the tissue reaches `run.target_cells` or the time reaches `run.t_max`.
//! Everything the loop needs to continue — the tissue, the generator, the
//! counters, the rows written so far, the next output and checkpoint times —
//! is in [`RunState`], which the checkpoint stores whole; `resume` therefore
//! continues exactly as if the run had not been interrupted.

use crate::analysis;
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
    /// Wall-clock time at each output (not part of the trajectory: a resumed
    /// run's timings differ, its results do not).
    #[serde(default)]
    pub timing: Vec<Timing>,
    #[serde(skip)]
    session_start: Option<(Instant, f64)>,
}

/// The wall-clock time of one output.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Timing {
    pub t: f64,
    pub cells: usize,
    pub steps: u64,
    pub wall_seconds: f64,
}

/// `timing.csv`: wall time at each output and the cost per step since the previous one.
fn timing_csv(rows: &[Timing]) -> String {
    let mut s = String::from("t,cells,steps,wall_seconds,ms_per_step\n");
    for (i, r) in rows.iter().enumerate() {
        let per = if i == 0 {
            f64::NAN
        } else {
            let p = &rows[i - 1];
            1e3 * (r.wall_seconds - p.wall_seconds)
                / (r.steps.saturating_sub(p.steps)).max(1) as f64
        };
        s.push_str(&format!(
            "{},{},{},{:.3},{:.4}\n",
            r.t, r.cells, r.steps, r.wall_seconds, per
        ));
    }
    s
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
            timing: Vec::new(),
            session_start: None,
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
        self.session_start = Some((start, wall0));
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
            let at_output = t >= self.next_output as f64 * out_every - eps;
            let val_every = self.config.run.validate_every;
            let at_validation =
                val_every > 0.0 && (t / val_every).floor() > ((t - params.dt) / val_every).floor();
            if at_output || at_validation {
                // A full check of every invariant: a broken tissue stops the
                // run before it is written anywhere.
                if let Err(e) = crate::mesh::validate(&self.sim.tissue.mesh) {
                    self.wall_seconds = wall0 + start.elapsed().as_secs_f64();
                    self.status = Some(format!("failed at t = {t}: invalid tissue: {e}"));
                    // Only the summary: the last checkpoint stays the last good state.
                    let summary = serde_json::to_string_pretty(&self.summary()).unwrap_or_default();
                    folder
                        .write("summary.json", summary.as_bytes())
                        .map_err(werr("summary.json"))?;
                    return Err(RunError::Numerical {
                        t,
                        reason: format!("invalid tissue: {e}"),
                    });
                }
            }
            if at_output {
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
        let shape = measure(m, self.config.analysis.unit_section_normal());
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
        vtu::write_pvd(&folder.path("snapshots.pvd"), &self.snapshots)
            .map_err(werr("snapshots.pvd"))?;
        self.rows.push(obs);
        self.next_output += 1;
        self.timing.push(Timing {
            t: self.sim.tissue.time,
            cells: self.sim.tissue.mesh.n_cells(),
            steps: self.sim.counters.steps,
            wall_seconds: self
                .session_start
                .map_or(self.wall_seconds, |(s, w0)| w0 + s.elapsed().as_secs_f64()),
        });
        folder
            .write("timing.csv", timing_csv(&self.timing).as_bytes())
            .map_err(werr("timing.csv"))?;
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
            "rejected_transitions": c.rejected_transitions,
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

/// `V`, `A`, `v`, side numbers and `S` of the central section normal to
/// `normal` (NaN when the section is empty or does not close).
fn measure(m: &crate::mesh::Mesh, normal: crate::mesh::Vec3) -> Shape {
    let volume = analysis::tissue_volume(m);
    let area = analysis::exterior_area(m);
    let s = analysis::central_section(m, normal)
        .ok()
        .and_then(|x| x.reduced_perimeter())
        .unwrap_or(f64::NAN);
    Shape {
        volume,
        area,
        reduced_volume: analysis::reduced_volume_of(volume, area),
        reduced_perimeter: s,
        side_histogram: analysis::side_histogram(m),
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
    let volume: Vec<f64> = cells
        .iter()
        .map(|&c| crate::geometry::cell_volume(m, c))
        .collect();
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

/// The legend of a cross-section picture: the parameters that shape a spheroid.
fn legend(config: &Config, m: &crate::mesh::Mesh, time: f64) -> Vec<(String, String)> {
    vec![
        ("cells".into(), m.n_cells().to_string()),
        ("t".into(), format!("{time:.2}")),
        ("Γ".into(), config.mechanics.gamma_surface.to_string()),
        ("Γ_LNI".into(), format!("{:.4}", config.mechanics.gamma_lni)),
        ("λ".into(), config.proliferation.lambda.to_string()),
        (
            "profile".into(),
            format!("{:?}", config.proliferation.profile).to_lowercase(),
        ),
        ("σ".into(), config.activity.sigma.to_string()),
        ("seed".into(), config.seed.to_string()),
    ]
}

/// The cross-section picture of a tissue (an SVG; a note in it if the section is empty).
pub fn section_picture(
    m: &crate::mesh::Mesh,
    layers: &[u32],
    lambda: u32,
    config: &Config,
    time: f64,
) -> String {
    let normal = config.analysis.unit_section_normal();
    match analysis::central_section(m, normal) {
        Ok(sec) => analysis::svg::cross_section_svg(
            &sec,
            &analysis::svg::classes_from_layers(layers, lambda),
            &legend(config, m, time),
        ),
        Err(e) => format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"600\" height=\"60\"><text x=\"10\" y=\"30\">no cross-section: {e}</text></svg>\n"
        ),
    }
}

fn cross_section_picture(t: &crate::tissue::Tissue, lambda: u32, config: &Config) -> String {
    section_picture(&t.mesh, &t.layer, lambda, config, t.time)
}

/// `spheroid analyze DIR`: recompute the measurements of every snapshot of a
/// run (`analysis.csv`), draw each snapshot's cross-section
/// (`analysis/section_NNNNN.svg`) and the time-series plots (`plots/*.svg`).
pub fn analyze_folder(dir: &std::path::Path, quiet: bool) -> Result<(), crate::cli::Failure> {
    use crate::cli::Failure;
    use anyhow::anyhow;
    let cfg_path = dir.join("config.toml");
    let text = std::fs::read_to_string(&cfg_path)
        .map_err(|e| Failure::input(anyhow!("{}: cannot read: {e}", cfg_path.display())))?;
    let config = Config::from_toml_str(&text, &cfg_path.display().to_string())?;
    let lambda = config.proliferation.lambda;
    let pvd = dir.join("snapshots.pvd");
    let snaps = read_pvd(&pvd)?;
    let normal = config.analysis.unit_section_normal();
    let mut csv = String::from("t,file,cells,living,necrotic,volume,area,v,S\n");
    let out_dir = dir.join("analysis");
    let mut bar = crate::cli::Progress::new(snaps.len() as u64, "snapshots", quiet);
    for (k, (t, file)) in snaps.iter().enumerate() {
        let path = dir.join(file);
        let m = vtu::read(&path)?;
        let layers = crate::biology::layers(&m);
        let living = m
            .cells()
            .filter(|c| crate::biology::proliferation::is_living(layers[c.idx()], lambda))
            .count();
        let sh = measure(&m, normal);
        csv.push_str(&format!(
            "{t},{file},{},{living},{},{},{},{},{}\n",
            m.n_cells(),
            m.n_cells() - living,
            sh.volume,
            sh.area,
            sh.reduced_volume,
            sh.reduced_perimeter
        ));
        let svg = section_picture(&m, &layers, lambda, &config, *t);
        let name = out_dir.join(format!("section_{k:05}.svg"));
        crate::io::write_atomic(&name, svg.as_bytes())
            .map_err(|e| Failure::other(anyhow!("{}: {e}", name.display())))?;
        bar.update(k as u64 + 1, snaps.len() as u64, file);
    }
    let out = dir.join("analysis.csv");
    crate::io::write_atomic(&out, csv.as_bytes())
        .map_err(|e| Failure::other(anyhow!("{}: {e}", out.display())))?;
    let plots =
        analysis::plots::write_timeseries_plots(&dir.join("timeseries.csv"), &dir.join("plots"))?;
    bar.finish(&format!(
        "{} snapshots analysed; {} plots in {}",
        snaps.len(),
        plots.len(),
        dir.join("plots").display()
    ));
    Ok(())
}

/// The `(time, file)` entries of a `.pvd` collection that `spheroid` wrote.
fn read_pvd(path: &std::path::Path) -> Result<Vec<(f64, String)>, crate::io::InputError> {
    use crate::io::InputError;
    let text = std::fs::read_to_string(path).map_err(|source| InputError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    let attr = |line: &str, key: &str| -> Option<String> {
        let at = line.find(&format!("{key}=\""))? + key.len() + 2;
        let end = line[at..].find('"')? + at;
        Some(line[at..end].to_string())
    };
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if !line.contains("<DataSet") {
            continue;
        }
        let t = attr(line, "timestep").and_then(|x| x.parse::<f64>().ok());
        let f = attr(line, "file");
        match (t, f) {
            (Some(t), Some(f)) if !f.contains("..") && !f.starts_with('/') => out.push((t, f)),
            _ => {
                return Err(InputError::line(
                    path,
                    i + 1,
                    "a DataSet entry needs a numeric timestep and a file inside the run folder",
                ))
            }
        }
    }
    Ok(out)
}
