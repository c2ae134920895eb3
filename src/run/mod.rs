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
use std::ops::ControlFlow;
use std::time::Instant;

mod analyze;
mod measures;
mod pictures;

pub use analyze::{analyze_folder, AnalyzeError};
pub use measures::cell_data;
use measures::{measure, or_nan};
pub use pictures::section_picture;
use pictures::{cross_section_picture, view_pictures, write_picture};

/// Name of the checkpoint file in a run folder.
pub const CHECKPOINT: &str = "checkpoint.cbor";

/// What stopped a failed run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailureInfo {
    /// [`SimError::cause`]: `non-finite force`, `inverted cell`, `vanishing
    /// cell`, `exploding step`, `invalid tissue`, `failed factorization`,
    /// `non-finite displacement` or `step too small`.
    pub cause: String,
    /// Simulated time of the failing step.
    pub t: f64,
    /// Steps taken before the failing one.
    pub step: u64,
    /// The entity at fault ([`SimError::entity`]: `vertex 12`, `cell 3`, …).
    pub entity: String,
    /// The error's full message.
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
    /// Reached `run.target_cells` or `run.t_max`.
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
    /// The run's resolved configuration.
    pub config: Config,
    /// The simulation: tissue, generator, counters.
    pub sim: Simulation,
    /// Every output row so far, one per output time (`timeseries.csv`).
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
    /// The caller's progress callback asked to stop.
    Stopped,
}

impl From<RunError> for Stop {
    fn from(e: RunError) -> Self {
        Stop::Write(e)
    }
}

/// The wall-clock time of one output.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Timing {
    /// Simulated time of the output (`τ`).
    pub t: f64,
    /// Cells at that time.
    pub cells: usize,
    /// Steps taken by then.
    pub steps: u64,
    /// Wall-clock seconds spent on the run by then, over all its sessions.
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
    Numerical {
        /// Simulated time of the failure (`τ`).
        t: f64,
        /// The failure's message.
        reason: String,
    },
    /// An output file could not be written.
    #[error("{file}: {source}")]
    Write {
        /// The file: its name in the run folder, or its path.
        file: String,
        /// The I/O error.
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
    /// A run of `config` from `sim`, before its first output: no rows, the
    /// first checkpoint due at `run.checkpoint_every`, status pending.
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
        Self::from_checkpoint_bytes(&checkpoint::read(&file)?, &file)
    }

    /// Decode and check a checkpoint's bytes ([`RunState::checkpoint_bytes`],
    /// or a `checkpoint.cbor` read from `file`, which errors name), as
    /// [`RunState::load`] does.
    pub fn from_checkpoint_bytes(
        bytes: &[u8],
        file: &std::path::Path,
    ) -> Result<RunState, CheckpointError> {
        let file = file.to_path_buf();
        let mut state: RunState = checkpoint::decode(bytes, &file)?;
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

    /// The dynamics' parameters of the run's configuration.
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
        mut progress: impl FnMut(&RunState),
    ) -> Result<(), RunError> {
        self.execute_until(folder, |s| {
            progress(s);
            ControlFlow::Continue(())
        })
        .map(|_| ())
    }

    /// [`RunState::execute`], where `progress` may also stop the run after
    /// any step ([`ControlFlow::Break`]): the state is then at that step's
    /// end, the folder as a killed run leaves it (its tables up to the last
    /// output, its checkpoint the last one), and executing again goes on
    /// exactly as if the run had not been stopped. Returns whether the run
    /// finished (`false`: it was stopped).
    pub fn execute_until(
        &mut self,
        folder: &RunFolder,
        progress: impl FnMut(&RunState) -> ControlFlow<()>,
    ) -> Result<bool, RunError> {
        let params = self.params();
        self.session = Some(Session::new(self.wall_seconds, self.cpu_seconds));
        match self.run_loop(folder, &params, progress) {
            Err(Stop::Stopped) => {
                self.tick();
                Ok(false)
            }
            Ok(()) => {
                self.status = RunStatus::Finished;
                self.tick();
                self.finish_files(folder, &params)?;
                self.checkpoint(folder)?;
                if self.config.run.movie {
                    self.make_movie(folder)?;
                }
                Ok(true)
            }
            Err(Stop::Write(e)) => Err(e),
            Err(Stop::Sim(e)) => {
                self.tick();
                self.fail(folder, e).map(|()| false)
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
        mut progress: impl FnMut(&RunState) -> ControlFlow<()>,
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
            let t_before = self.sim.tissue.time;
            self.sim.step(params).map_err(Stop::Sim)?;
            let t = self.sim.tissue.time;
            let out = t >= self.next_output as f64 * out_every - eps;
            let ck = t >= self.next_checkpoint as f64 * ck_every - eps;
            let val_every = self.config.run.validate_every;
            let at_validation =
                val_every > 0.0 && (t / val_every).floor() > (t_before / val_every).floor();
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
            if progress(self).is_break() {
                return Err(Stop::Stopped);
            }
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

    /// The bytes of a checkpoint of this state (those of `checkpoint.cbor`),
    /// and afterwards a fresh layout, as [`RunState::checkpoint`]: going on
    /// from here and from [`RunState::from_checkpoint_bytes`] of the bytes
    /// give the same bits.
    pub fn checkpoint_bytes(&mut self) -> Result<Vec<u8>, String> {
        let bytes = checkpoint::encode(&*self)?;
        self.sim.forget_layout();
        Ok(bytes)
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
