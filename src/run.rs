//! A whole run: the simulation plus its outputs, checkpoints and stopping rules.
//!
//! The run writes a row of measurements (and a snapshot) at `t = 0` and every
//! `run.output_every`, a checkpoint every `run.checkpoint_every`, and stops
//! when the tissue reaches `run.target_cells` or the time reaches `run.t_max`.
//! Everything the loop needs to continue — the tissue, the generator, the
//! counters, the rows written so far, the next output and checkpoint times —
//! is in [`RunState`], which the checkpoint stores whole; `resume` therefore
//! continues exactly as if the run had not been interrupted.
//!
//! Checkpoints ([`crate::io::checkpoint`]) are written at `t = 0`, every
//! `run.checkpoint_every` and at the end, durably and atomically. On resume
//! the tables and the snapshot collection are rewritten from the checkpointed
//! rows, and snapshots that the interrupted process wrote after its last
//! checkpoint are removed (the resumed run writes them again, identically).
//!
//! **Failures.** A step that meets a non-finite force, an inverted or
//! vanishing cell or an exploding displacement ([`SimError`]) stops the run,
//! and a state is checked ([`Simulation::check_state`]) before every output
//! and checkpoint, so no damaged state is ever written. The run then goes
//! back to its last good state, the checkpoint on disk: the tables, snapshots,
//! `final.vt3d` and the picture are rewritten from it, and `summary.json`
//! names the cause, time and entity of the failure (`status`, `failure`); the
//! checkpoint itself is left as it was. The explicit scheme is deterministic,
//! so retrying from that state would fail the same way: the run stops (exit
//! code 1). A stepper that can shorten its step retries inside its own step
//! a bounded number of times before it reports a failure.

use crate::analysis;
use crate::analysis::raster::PNG_SCALE;
use crate::io::checkpoint::{self, CheckpointError};
use crate::io::config::Config;
use crate::io::output::{sides_csv, timeseries_csv, Observation, RunFolder};
use crate::io::{vt3d, vtu};
use crate::sim::{SimError, SimParams, Simulation};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Name of the checkpoint file in a run folder.
pub const CHECKPOINT: &str = "checkpoint.cbor";

/// What stopped a failed run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailureInfo {
    /// `non-finite force`, `inverted cell`, `vanishing cell`, `exploding step`.
    pub cause: String,
    /// Simulated time of the failing step.
    pub t: f64,
    /// Steps taken before the failing one.
    pub step: u64,
    /// The entity at fault (`v12`, `c3`).
    pub entity: String,
    pub message: String,
    /// Time of the last good state that the folder holds.
    pub restored_t: f64,
}

/// Where a run stands. `summary.json` writes it as its `status` string
/// ([`RunStatus::as_str`]: `running`, `finished`, or the reason the run
/// stopped); a checkpoint stores it as before, nothing while running and the
/// string otherwise.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum RunStatus {
    /// Not started, running, or interrupted (resumable).
    #[default]
    Pending,
    Finished,
    /// Stopped, with the reason.
    Failed(String),
}

impl RunStatus {
    /// The `status` string of `summary.json`.
    pub fn as_str(&self) -> &str {
        match self {
            RunStatus::Pending => "running",
            RunStatus::Finished => "finished",
            RunStatus::Failed(reason) => reason,
        }
    }
}

impl Serialize for RunStatus {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            RunStatus::Pending => s.serialize_none(),
            other => s.serialize_some(other.as_str()),
        }
    }
}

impl<'de> Deserialize<'de> for RunStatus {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Ok(match Option::<String>::deserialize(d)? {
            None => RunStatus::Pending,
            Some(s) if s == "finished" => RunStatus::Finished,
            Some(reason) => RunStatus::Failed(reason),
        })
    }
}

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
    /// Wall time spent on this run, over all its sessions (updated at
    /// checkpoints and at the end).
    pub wall_seconds: f64,
    /// CPU time (user + system, all threads) spent on this run, over all its
    /// sessions, updated with `wall_seconds`.
    #[serde(default)]
    pub cpu_seconds: f64,
    /// Running, finished, or stopped with a reason.
    pub status: RunStatus,
    /// Why the run failed, if it did.
    #[serde(default)]
    pub failure: Option<FailureInfo>,
    /// Wall-clock time at each output (not part of the trajectory: a resumed
    /// run's timings differ, its results do not).
    #[serde(default)]
    pub timing: Vec<Timing>,
    #[serde(skip)]
    session: Option<Session>,
}

/// The clocks at the start of the current session of a run.
#[derive(Clone, Debug)]
struct Session {
    start: Instant,
    wall0: f64,
    /// The process's CPU seconds at the start (`None` where `/proc` is missing).
    process_cpu: Option<f64>,
    cpu0: f64,
}

impl Session {
    fn new(wall0: f64, cpu0: f64) -> Self {
        Self {
            start: Instant::now(),
            wall0,
            process_cpu: crate::sys::process_cpu_seconds(),
            cpu0,
        }
    }

    /// Wall and CPU seconds of the run so far.
    fn clocks(&self) -> (f64, f64) {
        let cpu = match (self.process_cpu, crate::sys::process_cpu_seconds()) {
            (Some(a), Some(b)) => self.cpu0 + (b - a),
            _ => self.cpu0,
        };
        (self.wall0 + self.start.elapsed().as_secs_f64(), cpu)
    }
}

/// Why the loop stopped before its end.
enum Stop {
    Sim(SimError),
    Write(RunError),
}

impl From<RunError> for Stop {
    fn from(e: RunError) -> Self {
        Stop::Write(e)
    }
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

/// The files written when a run ends (stale if a resumed run has not ended).
pub(crate) const FINAL_FILES: [&str; 8] = [
    "summary.json",
    "final.vt3d",
    "cross_section.svg",
    "cross_section.png",
    "view3d.svg",
    "view3d.png",
    "view3d_cut.svg",
    "view3d_cut.png",
];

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
            cpu_seconds: 0.0,
            status: RunStatus::Pending,
            failure: None,
            timing: Vec::new(),
            session: None,
        }
    }

    /// Read and check the checkpoint of the run in `dir`.
    pub fn load(dir: &std::path::Path) -> Result<RunState, CheckpointError> {
        let file = dir.join(CHECKPOINT);
        let mut state: RunState = checkpoint::load(&file)?;
        let bad = |msg: String| CheckpointError::Invalid {
            file: file.clone(),
            msg,
        };
        state.config.validate().map_err(|e| bad(e.to_string()))?;
        let t = &state.sim.tissue;
        let m = &t.mesh;
        let lens = [
            ("target_volume", t.target_volume.len(), m.cell_capacity()),
            ("growing", t.growing.len(), m.cell_capacity()),
            ("layer", t.layer.len(), m.cell_capacity()),
            ("edge_tension", t.edge_tension.len(), m.edge_capacity()),
            ("edge_birth", t.edge_birth.len(), m.edge_capacity()),
            ("face_birth", t.face_birth.len(), m.face_capacity()),
        ];
        for (name, len, want) in lens {
            if len != want {
                return Err(bad(format!(
                    "tissue property '{name}' has {len} entries for {want} slots"
                )));
            }
        }
        crate::mesh::validate(m)
            .map_err(|e| bad(format!("the checkpointed tissue is invalid: {e}")))?;
        if state.rows.len() != state.snapshots.len() || state.rows.len() as u64 != state.next_output
        {
            return Err(bad("rows, snapshots and output counter disagree".into()));
        }
        // The face classes are not stored: classify from the stored layers.
        let lambda = state.config.proliferation.lambda;
        crate::biology::classify_faces(&mut state.sim.tissue, lambda);
        Ok(state)
    }

    /// Make a resumed run's folder agree with its state: the tables and the
    /// snapshot collection rewritten from the checkpointed rows, and files
    /// written after the checkpoint (later snapshots, a stale summary,
    /// temporary files) removed.
    pub fn restore_folder(&self, folder: &RunFolder) -> Result<(), RunError> {
        self.write_tables(folder)?;
        let keep: std::collections::BTreeSet<&str> =
            self.snapshots.iter().map(|(_, f)| f.as_str()).collect();
        for dir in [folder.dir.clone(), folder.path("snapshots")] {
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            for entry in entries.flatten() {
                let name = entry.file_name().to_string_lossy().into_owned();
                let rel = if dir == folder.dir {
                    name.clone()
                } else {
                    format!("snapshots/{name}")
                };
                let stale_snapshot = rel.starts_with("snapshots/snap_")
                    && rel.ends_with(".vtu")
                    && !keep.contains(rel.as_str());
                let temporary = name.starts_with('.') && name.contains(".tmp");
                let stale_final =
                    self.status == RunStatus::Pending && FINAL_FILES.contains(&rel.as_str());
                if stale_snapshot || temporary || stale_final {
                    std::fs::remove_file(entry.path()).map_err(werr(&rel))?;
                }
            }
        }
        Ok(())
    }

    pub fn params(&self) -> SimParams {
        SimParams::from_config(&self.config)
    }

    fn done(&self) -> bool {
        let t = &self.sim.tissue;
        t.mesh.n_cells() >= self.config.run.target_cells
            || self.config.run.t_max.is_some_and(|t_max| t.time >= t_max)
    }

    /// Run until a stopping rule holds, writing outputs into `folder`.
    /// `progress` is called after every step with the state.
    pub fn execute(
        &mut self,
        folder: &RunFolder,
        progress: impl FnMut(&RunState),
    ) -> Result<(), RunError> {
        let params = self.params();
        self.session = Some(Session::new(self.wall_seconds, self.cpu_seconds));
        match self.run_loop(folder, &params, progress) {
            Ok(()) => {
                self.status = RunStatus::Finished;
                self.tick();
                self.finish_files(folder, &params)?;
                self.checkpoint(folder)?;
                if self.config.run.movie {
                    self.make_movie(folder)?;
                }
                Ok(())
            }
            Err(Stop::Write(e)) => Err(e),
            Err(Stop::Sim(e)) => {
                self.tick();
                self.fail(folder, e)
            }
        }
    }

    /// Bring `wall_seconds` and `cpu_seconds` up to now.
    fn tick(&mut self) {
        if let Some(s) = &self.session {
            (self.wall_seconds, self.cpu_seconds) = s.clocks();
        }
    }

    /// `run.movie`: the movie of the finished run, all three views
    /// ([`analysis::movie`]); a snapshot it skips is reported on stderr.
    fn make_movie(&self, folder: &RunFolder) -> Result<(), RunError> {
        let opts = analysis::movie::MovieOptions::default();
        let report =
            analysis::movie::make_movie(&folder.dir, &opts, |_, _, _| {}).map_err(|e| {
                RunError::Write {
                    file: format!("movie_{}.gif", opts.view.name()),
                    source: std::io::Error::other(e.to_string()),
                }
            })?;
        for w in &report.warnings {
            eprintln!("warning: movie: {w}");
        }
        Ok(())
    }

    fn run_loop(
        &mut self,
        folder: &RunFolder,
        params: &SimParams,
        mut progress: impl FnMut(&RunState),
    ) -> Result<(), Stop> {
        let eps = 0.5 * params.dt;
        let out_every = self.config.run.output_every;
        let ck_every = self.config.run.checkpoint_every;
        if self.rows.is_empty() {
            self.sim.check_start().map_err(Stop::Sim)?;
            self.output(folder, params)?;
            // The first good state: what a failure goes back to.
            self.checkpoint(folder)?;
        }
        while !self.done() {
            self.sim.step(params).map_err(Stop::Sim)?;
            let t = self.sim.tissue.time;
            let out = t >= self.next_output as f64 * out_every - eps;
            let ck = t >= self.next_checkpoint as f64 * ck_every - eps;
            let val_every = self.config.run.validate_every;
            let at_validation =
                val_every > 0.0 && (t / val_every).floor() > ((t - params.dt) / val_every).floor();
            if out || at_validation {
                // A full check of every invariant: a broken tissue stops the
                // run before it is written anywhere.
                crate::mesh::validate(&self.sim.tissue.mesh).map_err(|e| {
                    Stop::Sim(SimError::InvalidTissue {
                        time: t,
                        msg: e.to_string(),
                    })
                })?;
            }
            if out || ck {
                // Nothing damaged is ever written.
                self.sim.check_state().map_err(Stop::Sim)?;
            }
            if out {
                self.output(folder, params)?;
            }
            if ck {
                self.next_checkpoint += 1;
                self.tick();
                self.checkpoint(folder)?;
            }
            progress(self);
        }
        self.sim.check_state().map_err(Stop::Sim)?;
        let last_t = self.rows.last().map(|r| r.t);
        if last_t != Some(self.sim.tissue.time) {
            self.output(folder, params)?;
        }
        Ok(())
    }

    /// Go back to the last good state (the checkpoint on disk), rewrite the
    /// folder's files from it and record the failure (see the module docs).
    fn fail(&mut self, folder: &RunFolder, e: SimError) -> Result<(), RunError> {
        let (wall, cpu) = (self.wall_seconds, self.cpu_seconds);
        let good = Self::load(&folder.dir).map_err(|ce| RunError::Write {
            file: CHECKPOINT.into(),
            source: std::io::Error::other(format!(
                "{e}; and the last good state cannot be read back: {ce}"
            )),
        })?;
        let info = FailureInfo {
            cause: e.cause().into(),
            t: e.time(),
            step: self.sim.counters.steps,
            entity: e.entity(),
            message: e.to_string(),
            restored_t: good.sim.tissue.time,
        };
        *self = good;
        (self.wall_seconds, self.cpu_seconds) = (wall, cpu);
        self.status = RunStatus::Failed(format!(
            "failed: {} at t = {} ({}); the folder holds the last good state, t = {}",
            info.cause, info.t, info.entity, info.restored_t
        ));
        self.failure = Some(info);
        self.restore_folder(folder)?;
        let params = self.params();
        self.finish_files(folder, &params)?;
        Err(RunError::Numerical {
            t: e.time(),
            reason: e.to_string(),
        })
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
            let layer = t.layer[c.idx()];
            if let Some(l) = layer.depth().map(|l| l as usize) {
                if census.len() < l {
                    census.resize(l, 0);
                }
                census[l - 1] += 1;
            }
            if crate::biology::proliferation::is_living(layer, lambda) {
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
            s: or_nan(shape.reduced_perimeter),
            energy,
            divisions: c.divisions,
            i_to_h: c.i_to_h,
            h_to_i: c.h_to_i,
            layer_census: census,
            side_histogram: shape.side_histogram,
            s_mean: or_nan(shape.s_mean),
            s_std: or_nan(shape.s_std),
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
        self.rows.push(obs);
        self.next_output += 1;
        self.timing.push(Timing {
            t: self.sim.tissue.time,
            cells: self.sim.tissue.mesh.n_cells(),
            steps: self.sim.counters.steps,
            wall_seconds: self
                .session
                .as_ref()
                .map_or(self.wall_seconds, |s| s.clocks().0),
        });
        self.write_tables(folder)
    }

    /// The time series, side table and snapshot collection, from the rows.
    fn write_tables(&self, folder: &RunFolder) -> Result<(), RunError> {
        vtu::write_pvd(&folder.path("snapshots.pvd"), &self.snapshots)
            .map_err(werr("snapshots.pvd"))?;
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

    /// Write the checkpoint (durably and atomically: the previous one stays
    /// until the new one is complete). The run then lays its topology out
    /// afresh, as a run resumed from this checkpoint does, so both add up
    /// their forces, volumes and area term in the same order from here on.
    pub fn checkpoint(&mut self, folder: &RunFolder) -> Result<(), RunError> {
        checkpoint::save(&*self, &folder.path(CHECKPOINT)).map_err(|e| RunError::Write {
            file: CHECKPOINT.into(),
            source: std::io::Error::other(e.to_string()),
        })?;
        self.sim.forget_layout();
        Ok(())
    }

    /// The summary of the current state.
    pub fn summary(&self) -> serde_json::Value {
        let last = self.rows.last().cloned().unwrap_or_default();
        let c = &self.sim.counters;
        serde_json::json!({
            "status": self.status.as_str(),
            "cells": self.sim.tissue.mesh.n_cells(),
            "t": self.sim.tissue.time,
            "steps": c.steps,
            "v": last.v,
            "S": last.s,
            "S6_mean": last.s_mean,
            "S6_std": last.s_std,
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
            "step_retries": c.step_retries,
            "integrator": self
                .sim
                .integrator_summary(self.config.integrator_choice().map(|c| c.to_string())),
            "seed": self.config.seed,
            "wall_seconds": self.wall_seconds,
            "cpu_seconds": self.cpu_seconds,
            "failure": self.failure,
        })
    }

    fn finish_files(&mut self, folder: &RunFolder, params: &SimParams) -> Result<(), RunError> {
        let t = &self.sim.tissue;
        vt3d::write(&t.mesh, &folder.path("final.vt3d")).map_err(werr("final.vt3d"))?;
        let lambda = params.proliferation.lambda;
        let svg = cross_section_picture(t, lambda, &self.config);
        write_picture(&folder.path("cross_section.svg"), &svg, PNG_SCALE)?;
        for (name, svg) in view_pictures(&t.mesh, &t.layer, lambda, &self.config, t.time, None) {
            write_picture(&folder.path(&format!("{name}.svg")), &svg, PNG_SCALE)?;
        }
        let summary = serde_json::to_string_pretty(&self.summary()).unwrap_or_default();
        folder
            .write("summary.json", summary.as_bytes())
            .map_err(werr("summary.json"))
    }
}

/// The shape measures of one state; a measure that is undefined is `None`.
struct Shape {
    volume: f64,
    area: f64,
    reduced_volume: f64,
    reduced_perimeter: Option<f64>,
    side_histogram: std::collections::BTreeMap<usize, usize>,
    /// `S` over the six central sections of [`analysis::sections`]: mean, std.
    s_mean: Option<f64>,
    s_std: Option<f64>,
}

/// An undefined measure as the run's tables and checkpoints record it: NaN
/// (written `NaN` in the CSV tables, `null` in `summary.json`).
fn or_nan(x: Option<f64>) -> f64 {
    x.unwrap_or(f64::NAN)
}

/// `V`, `A`, `v`, side numbers, `S` of the central section normal to
/// `normal` (`None` when the section is empty or does not close) and the
/// mean and standard deviation of `S` over [`analysis::sections`].
fn measure(m: &crate::mesh::Mesh, normal: crate::mesh::Vec3) -> Shape {
    let volume = analysis::tissue_volume(m);
    let area = analysis::exterior_area(m);
    let s = analysis::central_section(m, normal)
        .ok()
        .and_then(|x| x.reduced_perimeter());
    let (s_mean, s_std) = analysis::sections::s_mean_std(m).unzip();
    Shape {
        volume,
        area,
        reduced_volume: analysis::reduced_volume_of(volume, area),
        reduced_perimeter: s,
        side_histogram: analysis::side_histogram(m),
        s_mean,
        s_std,
    }
}

/// The per-cell data of a snapshot.
fn cell_data(t: &crate::tissue::Tissue, lambda: u32) -> Vec<(&'static str, vtu::CellValues)> {
    use vtu::CellValues::*;
    let m = &t.mesh;
    let cells: Vec<_> = m.cells().collect();
    // The snapshots' `layer` column: the depth, 0 for none.
    let layer: Vec<i64> = cells
        .iter()
        .map(|c| t.layer[c.idx()].depth().map_or(0, i64::from))
        .collect();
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
    layers: &[crate::tissue::Layer],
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

/// The 3D views `view3d` (the outside) and `view3d_cut` (the cells below the
/// centre's `z`) as SVG (a note in their place if they cannot be drawn),
/// framed on the tissue or with the camera and scale of `frame`.
pub fn view_pictures(
    m: &crate::mesh::Mesh,
    layers: &[crate::tissue::Layer],
    lambda: u32,
    config: &Config,
    time: f64,
    frame: Option<&analysis::view3d::Frame>,
) -> [(&'static str, String); 2] {
    analysis::view3d::standard_views_framed(m, layers, lambda, &legend(config, m, time), frame)
        .unwrap_or_else(
        |e| {
            let note = format!(
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"600\" height=\"60\"><text x=\"10\" y=\"30\">no 3D view: {}</text></svg>\n",
                analysis::svg::escape(&e.to_string())
            );
            [("view3d", note.clone()), ("view3d_cut", note)]
        },
    )
}

/// Write a picture as SVG and, beside it, as PNG at `scale` px per SVG unit
/// (both atomically).
fn write_picture(path: &std::path::Path, svg: &str, scale: f32) -> Result<(), RunError> {
    analysis::raster::write_svg_and_png(path, svg, scale).map_err(|e| {
        let (file, source) = match e {
            analysis::raster::PictureError::Io { file, source } => (file, source),
            analysis::raster::PictureError::Raster { file, source } => {
                (file, std::io::Error::other(source.to_string()))
            }
        };
        RunError::Write {
            file: file.display().to_string(),
            source,
        }
    })
}

/// `spheroid analyze DIR`: recompute the measurements of every snapshot of a
/// run (`analysis.csv`), draw each snapshot's cross-section
/// (`analysis/section_NNNNN.svg`) and 3D views (`analysis/view3d_NNNNN.svg`,
/// `analysis/view3d_cut_NNNNN.svg`, with the fixed camera and scale of the
/// run's movie, [`analysis::movie::fix_frame`]), the 3D views of the last
/// snapshot framed on it (`analysis/view3d.svg`, `analysis/view3d_cut.svg`)
/// and the time-series plots (`plots/*.svg`); every picture also as PNG
/// beside its SVG.
pub fn analyze_folder(
    dir: &std::path::Path,
    progress: &mut dyn Progress,
) -> Result<(), AnalyzeError> {
    let cfg_path = dir.join("config.toml");
    let text = std::fs::read_to_string(&cfg_path).map_err(|source| crate::io::InputError::Io {
        file: cfg_path.clone(),
        source,
    })?;
    let config = Config::from_toml_str(&text, &cfg_path.display().to_string())?;
    let lambda = config.proliferation.lambda;
    let pvd = dir.join("snapshots.pvd");
    let snaps = crate::io::output::read_pvd(&pvd)?;
    let normal = config.analysis.unit_section_normal();
    let mut csv = String::from("t,file,cells,living,necrotic,volume,area,v,S,S6_mean,S6_std\n");
    let out_dir = dir.join("analysis");
    // The movie's fixed camera and scale (every snapshot read once more).
    let frame = analysis::movie::fix_frame(dir, &snaps, |_, _, _| {})
        .ok()
        .map(|r| r.frame);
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
            "{t},{file},{},{living},{},{},{},{},{},{},{}\n",
            m.n_cells(),
            m.n_cells() - living,
            sh.volume,
            sh.area,
            sh.reduced_volume,
            or_nan(sh.reduced_perimeter),
            or_nan(sh.s_mean),
            or_nan(sh.s_std)
        ));
        let svg = section_picture(&m, &layers, lambda, &config, *t);
        let name = out_dir.join(format!("section_{k:05}.svg"));
        write_picture(&name, &svg, analysis::raster::SNAPSHOT_PNG_SCALE)?;
        for (name, svg) in view_pictures(&m, &layers, lambda, &config, *t, frame.as_ref()) {
            let file = out_dir.join(format!("{name}_{k:05}.svg"));
            write_picture(&file, &svg, analysis::raster::SNAPSHOT_PNG_SCALE)?;
        }
        if k + 1 == snaps.len() {
            for (name, svg) in view_pictures(&m, &layers, lambda, &config, *t, None) {
                write_picture(&out_dir.join(format!("{name}.svg")), &svg, PNG_SCALE)?;
            }
        }
        progress.update(k as u64 + 1, snaps.len() as u64, file);
    }
    let out = dir.join("analysis.csv");
    crate::io::write_durably(&out, csv.as_bytes()).map_err(werr(&out.display().to_string()))?;
    let plots =
        analysis::plots::write_timeseries_plots(&dir.join("timeseries.csv"), &dir.join("plots"))?;
    progress.finish(&format!(
        "{} snapshots analysed; {} plots in {}",
        snaps.len(),
        plots.len(),
        dir.join("plots").display()
    ));
    Ok(())
}

/// Why [`analyze_folder`] stopped: a bad input (the folder's configuration,
/// snapshot collection or a snapshot) or an output it could not write.
#[derive(Debug, thiserror::Error)]
pub enum AnalyzeError {
    #[error(transparent)]
    Input(#[from] crate::io::InputError),
    #[error(transparent)]
    Config(#[from] crate::io::config::ConfigError),
    #[error(transparent)]
    Write(#[from] RunError),
}

impl AnalyzeError {
    /// Whether the error is the user's input (the command exits with code 2).
    pub fn is_input(&self) -> bool {
        matches!(self, AnalyzeError::Input(_) | AnalyzeError::Config(_))
    }
}

/// Where a long library operation reports how far it is (the command line
/// draws a bar; [`NoProgress`] ignores it).
pub trait Progress {
    /// `pos` of `total` units done; `msg` names the current one.
    fn update(&mut self, pos: u64, total: u64, msg: &str);
    /// The work is done.
    fn finish(&mut self, msg: &str);
}

/// A [`Progress`] that reports nothing.
pub struct NoProgress;

impl Progress for NoProgress {
    fn update(&mut self, _: u64, _: u64, _: &str) {}
    fn finish(&mut self, _: &str) {}
}
