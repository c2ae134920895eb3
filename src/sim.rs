//! The simulation driver: one time step of the full model, in a fixed order.
//!
//! A step of length `dt`:
//!
//! 1. forces at the current positions and the integrator's move (explicit
//!    Euler, or the semi-implicit step of `integrator.kind`; the
//!    lengths, areas and cell volumes of this evaluation serve the
//!    candidates of steps 4 and 5);
//! 2. start of growth (random), then growth of the preferred volumes (a cell
//!    grows in the step it starts);
//! 3. the active edge tensions' Ornstein–Uhlenbeck update (random);
//! 4. the rearrangement sweep (I→H, H→I);
//! 5. division of every cell whose volume after the move and the sweep
//!    reached the division volume, growing or not (ascending cell order;
//!    random cleavage planes, `division.plane`);
//! 6. layers and face classes recomputed after each rearrangement and after
//!    the step's divisions.
//!
//! This is the original code's order (`tissue.simulate`: start of growth,
//! growth, move, tensions, transitions, divisions) up to where a step begins:
//! its growth comes before the move of the same step, ours after the move of
//! the previous one (docs/fidelity.md).
//!
//! All randomness comes from one seeded generator, consumed in this order, so
//! a seed fixes the trajectory whatever the thread count. A simulation that
//! follows a [`DecisionList`] ([`Simulation::follow`]) takes the growth
//! starts and the cleavage planes' vectors from it instead. New edges (from
//! divisions and rearrangements) draw their tension from the stationary law
//! `N(γ0, σ_e²)` of their Ornstein–Uhlenbeck process, `σ_e` judged from the
//! layers after the rewrite (a division's new daughter counts with its
//! parent's layer until the layers are recomputed after all of the step's
//! divisions).

use crate::biology::proliferation::{self, DecisionList, ListedDivision, ProliferationParams};
use crate::biology::{edge_sigma, stationary_draw, ActivityParams, LivingEdges};
use crate::energy::{EnergyParams, EnergyTerms, Mechanics};
use crate::integrate::semi_implicit::{self, ControllerState};
use crate::integrate::{Explicit, ImplicitError, Scheme, StepError, Stepper};
use crate::mesh::{CellId, EdgeId};
use crate::rewrite::{
    divide_listed, divide_random, near_vertex_eps, PlaneRule, RearrangementParams, Rearranger,
    SweepReport,
};
use crate::tissue::{Layer, Tissue};
use rand::SeedableRng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

/// Every parameter of the dynamics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimParams {
    /// Face tensions and volume stiffness (docs/model.md §2).
    pub energy: EnergyParams,
    /// Growth and division; owns the proliferative depth `λ`.
    pub proliferation: ProliferationParams,
    /// Active edge tensions: amplitude `σ`, persistence `τ_m`, baseline `γ0`.
    pub activity: ActivityParams,
    /// Rearrangements: threshold `ℓ_th`, new length `ℓ_new`, minimum age.
    pub rearrangement: RearrangementParams,
    /// Cleavage-plane draws before a division is postponed.
    pub max_division_tries: usize,
    /// How the cleavage plane's rotation about the radial axis is drawn.
    pub plane: PlaneRule,
    /// Time step (the largest one, for the semi-implicit integrator).
    pub dt: f64,
    /// Explicit Euler or a semi-implicit step, with its solver or parameters.
    pub scheme: Scheme,
    /// Steps between spatial renumberings of the tissue
    /// ([`Simulation::renumber_spatially`]; 0: never).
    pub renumber_every: u64,
}

impl SimParams {
    /// The parameters of a configuration (each group built by its
    /// [`crate::io::config::Config`] method: the one place they are read).
    pub fn from_config(c: &crate::io::config::Config) -> Self {
        Self {
            energy: c.energy_params(),
            proliferation: c.proliferation_params(),
            activity: c.activity_params(),
            rearrangement: c.rearrangement_params(),
            max_division_tries: c.division.max_tries,
            plane: c.division.plane,
            dt: c.dt(),
            scheme: c.scheme(),
            renumber_every: c.mesh.renumber_every,
        }
    }
}

/// Event counters of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counters {
    /// Steps taken.
    pub steps: u64,
    /// Cells divided.
    pub divisions: u64,
    /// Divisions put off because no valid cleavage plane was found.
    pub postponed_divisions: u64,
    /// I→H transitions made (docs/model.md §6).
    pub i_to_h: u64,
    /// H→I transitions made (docs/model.md §6).
    pub h_to_i: u64,
    /// Triggered transitions that a topological rule rejected.
    pub rejected_transitions: u64,
    /// Semi-implicit steps retried with a smaller step after a failed
    /// factorization or solution.
    #[serde(default)]
    pub step_retries: u64,
}

/// Why the simulation stopped mid-step.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum SimError {
    /// The explicit step failed (a non-finite force).
    #[error(transparent)]
    Step(#[from] StepError),
    /// A cell whose volume is not above [`MIN_CELL_VOLUME`]: inverted
    /// (negative), vanishing, or not finite.
    #[error("{cause}: {cell} has volume {volume:e} at t = {time}", cause = if *volume < 0.0 { "inverted cell" } else { "vanishing cell" })]
    BadVolume {
        /// The cell.
        cell: crate::mesh::CellId,
        /// Its volume, in `V0`.
        volume: f64,
        /// Simulated time at the start of the step, in `τ`.
        time: f64,
    },
    /// A tissue that breaks an invariant of the mesh (`run.validate_every`).
    #[error("invalid tissue at t = {time}: {msg}")]
    InvalidTissue {
        /// Simulated time, in `τ`.
        time: f64,
        /// The [`crate::mesh::MeshError`]'s message, naming the element.
        msg: String,
    },
    /// A step that would move a vertex further than [`MAX_STEP_DISPLACEMENT`].
    #[error(
        "exploding step at t = {time}: {vertex} moved {displacement:e} > {MAX_STEP_DISPLACEMENT}{hint}",
        hint = if *time == 0.0 {
            " (the starting tissue is far from mechanical rest: relax it first, `spheroid relax MESH --out RELAXED.vt3d`, or lower integrator.dt)"
        } else {
            " (lower integrator.dt)"
        }
    )]
    Exploding {
        /// The vertex that moved farthest.
        vertex: crate::mesh::VertexId,
        /// Its displacement, in `V0^(1/3)`.
        displacement: f64,
        /// Simulated time at the start of the step, in `τ`.
        time: f64,
    },
    /// The semi-implicit step failed (after its retries).
    #[error(transparent)]
    Implicit(#[from] ImplicitError),
    /// A followed [`DecisionList`] without the decision the step needs.
    #[error("{msg} at t = {time}")]
    Decisions {
        /// What the list lacks (the cell, the step or the attempt).
        msg: String,
        /// Simulated time at the start of the step, in `τ`.
        time: f64,
    },
}

impl SimError {
    /// A short name of the failure.
    pub fn cause(&self) -> &'static str {
        match self {
            SimError::Step(StepError::NonFiniteForce { .. }) => "non-finite force",
            SimError::BadVolume { volume, .. } if *volume < 0.0 => "inverted cell",
            SimError::BadVolume { .. } => "vanishing cell",
            SimError::Exploding { .. } => "exploding step",
            SimError::InvalidTissue { .. } => "invalid tissue",
            SimError::Decisions { .. } => "decision list",
            SimError::Implicit(e) => match e {
                ImplicitError::NonFiniteForce { .. } => "non-finite force",
                ImplicitError::Factorization { .. } => "failed factorization",
                ImplicitError::StepTooSmall { .. } => "step too small",
            },
        }
    }
    /// The entity at fault (`vertex 12`, `cell 3`, `tissue`, …).
    pub fn entity(&self) -> String {
        match self {
            SimError::Step(StepError::NonFiniteForce { vertex, .. }) => vertex.to_string(),
            SimError::BadVolume { cell, .. } => cell.to_string(),
            SimError::Exploding { vertex, .. } => vertex.to_string(),
            // The message names the element.
            SimError::InvalidTissue { .. } => "tissue".into(),
            SimError::Decisions { .. } => "the decision list".into(),
            SimError::Implicit(e) => match e {
                ImplicitError::NonFiniteForce { vertex, .. } => vertex.to_string(),
                ImplicitError::Factorization { .. } => "the step matrix".into(),
                ImplicitError::StepTooSmall { .. } => "the step".into(),
            },
        }
    }
    /// The simulated time of the failing state.
    pub fn time(&self) -> f64 {
        match self {
            SimError::Step(StepError::NonFiniteForce { time, .. }) => *time,
            SimError::BadVolume { time, .. }
            | SimError::Exploding { time, .. }
            | SimError::InvalidTissue { time, .. }
            | SimError::Decisions { time, .. } => *time,
            SimError::Implicit(e) => match e {
                ImplicitError::NonFiniteForce { time, .. }
                | ImplicitError::Factorization { time, .. }
                | ImplicitError::StepTooSmall { time, .. } => *time,
            },
        }
    }
}

/// A cell at or below this volume counts as vanished (`V0 = 1`; a generated
/// aggregate may start with cells of ~1e-7, which the volume term inflates).
pub const MIN_CELL_VOLUME: f64 = 1e-9;
/// Largest vertex displacement of one step (in units of `V0^(1/3)`); a larger
/// one means the step is unstable.
pub const MAX_STEP_DISPLACEMENT: f64 = 0.5;

/// A fault to inject into a step, to test the failure handling (the test
/// hook [`crate::hooks::INJECT_FAULT`]).
#[doc(hidden)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// A NaN line tension: non-finite forces.
    NonFiniteForce,
    /// A cell mirrored through its centre: negative volume.
    InvertedCell,
    /// A cell shrunk 10⁴-fold in size: volume ~1e-12.
    VanishingCell,
    /// A huge line tension: a step far beyond the displacement bound.
    ExplodingStep,
    /// The semi-implicit step's factorization fails this many times in a
    /// row (each failure is retried with half the step, up to
    /// [`MAX_IMPLICIT_RETRIES`] times). No effect with the explicit scheme.
    FailedFactorization { times: u32 },
}

/// Cells whose volume at the start of a step is at least this fraction of
/// the division volume have it measured again after the move and the sweep,
/// for the division trigger.
const DIVISION_REMEASURE: f64 = 0.9;

/// Retries of a semi-implicit step whose factorization or solution failed,
/// each with half the previous step, before the run stops.
pub const MAX_IMPLICIT_RETRIES: u32 = 4;

impl std::str::FromStr for Fault {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "nonfinite" => Ok(Fault::NonFiniteForce),
            "inverted" => Ok(Fault::InvertedCell),
            "vanishing" => Ok(Fault::VanishingCell),
            "exploding" => Ok(Fault::ExplodingStep),
            "factorization" => Ok(Fault::FailedFactorization { times: u32::MAX }),
            "factorization-once" => Ok(Fault::FailedFactorization { times: 1 }),
            _ => Err(format!(
                "unknown fault '{s}' (nonfinite, inverted, vanishing, exploding, factorization, factorization-once)"
            )),
        }
    }
}

/// The stepper, made at the first step: its buffers, matrix and
/// factorization are caches only (a step depends on the current state
/// alone), so a copy starts afresh.
#[derive(Default)]
struct StepperSlot(Option<Stepper>);

impl Clone for StepperSlot {
    fn clone(&self) -> Self {
        StepperSlot(None)
    }
}

impl std::fmt::Debug for StepperSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

/// A running simulation: the tissue, its generator and its counters.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Simulation {
    /// The state, free to read and change between steps; the caches keyed on
    /// the mesh's topology version rebuild after a topological change.
    pub tissue: Tissue,
    /// The one generator of every random draw (docs/model.md §3).
    pub rng: Pcg64,
    /// Event counts since the start of the run.
    pub counters: Counters,
    #[serde(skip)]
    mech: Mechanics,
    #[serde(skip)]
    stepper: StepperSlot,
    #[serde(skip)]
    last_energy: Option<EnergyTerms>,
    #[serde(skip)]
    rearranger: Rearranger,
    #[serde(skip)]
    living_edges: LivingEdges,
    #[serde(skip)]
    last_sweep: SweepReport,
    #[serde(skip)]
    fault: Option<(Fault, u64)>,
    #[serde(skip)]
    failing_factorizations: u32,
    /// The semi-implicit step's state (absent from explicit runs'
    /// checkpoints, which keep their bytes): the step to try next and the
    /// run's counters, so a resumed run equals an uninterrupted one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    controller: Option<ControllerState>,
    /// The decisions followed instead of the generator's
    /// ([`Simulation::follow`]; absent from other checkpoints, which keep
    /// their bytes), with the attempts spent so far.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    decisions: Option<DecisionList>,
    /// The largest vertex force at the start of the last explicit step.
    #[serde(skip)]
    last_max_force: f64,
    /// The mesh's topology version at the start of the last step: every
    /// cache has read the changes up to it, so the mesh forgets them.
    #[serde(skip)]
    read_through: u64,
}

impl Simulation {
    /// The start of a run of `cfg` from `mesh`: its parameters, and a
    /// simulation of the fresh tissue (every `V0 = 1`, tensions `γ0`) seeded
    /// with `seed`, prepared by [`Simulation::start`]. The one way a run
    /// begins (`spheroid run`, `sweep`, `compare`).
    pub fn begin(cfg: &crate::io::config::Config, mesh: crate::mesh::Mesh) -> (Self, SimParams) {
        let params = SimParams::from_config(cfg);
        let mut sim = Simulation::new(Tissue::new(mesh, cfg.activity.gamma0), cfg.seed);
        sim.start(&params);
        (sim, params)
    }

    /// A simulation of `tissue` with its generator seeded by `seed` and zero
    /// counters; [`Simulation::start`] prepares a fresh tissue for its first
    /// step ([`Simulation::begin`] does both).
    pub fn new(tissue: Tissue, seed: u64) -> Self {
        Self {
            tissue,
            rng: Pcg64::seed_from_u64(seed),
            counters: Counters::default(),
            mech: Mechanics::new(),
            stepper: StepperSlot::default(),
            last_energy: None,
            rearranger: Rearranger::default(),
            living_edges: LivingEdges::default(),
            last_sweep: SweepReport::default(),
            fault: None,
            failing_factorizations: 0,
            controller: None,
            decisions: None,
            last_max_force: f64::NAN,
            read_through: 0,
        }
    }

    /// Damage the state at the start of step number `at_step` (0-based) in the
    /// way `kind` says, once; for tests of the failure handling.
    #[doc(hidden)]
    pub fn inject_fault(&mut self, kind: Fault, at_step: u64) {
        self.fault = Some((kind, at_step));
    }

    fn apply_fault(&mut self) {
        let Some((kind, at)) = self.fault else {
            return;
        };
        if self.counters.steps != at {
            return;
        }
        self.fault = None;
        let t = &mut self.tissue;
        let (Some(e), Some(c)) = (t.mesh.edges().next(), t.mesh.cells().next()) else {
            return;
        };
        let centre = crate::geometry::cell_centre(&t.mesh, c);
        let scale = match kind {
            Fault::NonFiniteForce => {
                t.edge_tension[e.idx()] = f64::NAN;
                return;
            }
            Fault::ExplodingStep => {
                t.edge_tension[e.idx()] = 1e9;
                return;
            }
            Fault::FailedFactorization { times } => {
                self.failing_factorizations = times;
                return;
            }
            Fault::InvertedCell => -1.0,
            Fault::VanishingCell => 1e-4,
        };
        for v in t.mesh.cell_vertices(c) {
            let p = t.mesh.pos(v);
            t.mesh.set_pos(v, centre + scale * (p - centre));
        }
    }

    /// The semi-implicit step (it retries internally). An injected
    /// factorization fault fails trials as a failed factorization of `S`
    /// would: each retried with half the step, up to [`MAX_IMPLICIT_RETRIES`]
    /// times. Returns the energy and the step taken.
    fn semi_implicit_step(&mut self, p: &SimParams) -> Result<(EnergyTerms, f64), SimError> {
        let ctl = self.controller.get_or_insert_with(ControllerState::default);
        let mut attempt = 0;
        while self.failing_factorizations > 0 {
            self.failing_factorizations -= 1;
            let dt = if ctl.dt > 0.0 { ctl.dt } else { p.dt };
            if attempt == MAX_IMPLICIT_RETRIES {
                return Err(ImplicitError::Factorization {
                    time: self.tissue.time,
                    dt,
                    reason: "injected fault".into(),
                }
                .into());
            }
            attempt += 1;
            ctl.dt = 0.5 * dt;
            self.counters.step_retries += 1;
        }
        let st = stepper_for(&mut self.stepper.0, p);
        Ok(st.step(&mut self.tissue, &mut self.mech, &p.energy, p.dt, ctl)?)
    }

    /// The first cell whose volume is not above [`MIN_CELL_VOLUME`], if any.
    pub fn check_volumes(&self, volumes: Option<&[f64]>) -> Result<(), SimError> {
        self.check_volumes_above(volumes, MIN_CELL_VOLUME)
    }

    fn check_volumes_above(&self, volumes: Option<&[f64]>, min: f64) -> Result<(), SimError> {
        let m = &self.tissue.mesh;
        for c in m.cells() {
            let v = match volumes {
                Some(vs) => vs[c.idx()],
                None => crate::geometry::cell_volume(m, c),
            };
            // NaN counts as bad too.
            if v.is_nan() || v <= min {
                return Err(SimError::BadVolume {
                    cell: c,
                    volume: v,
                    time: self.tissue.time,
                });
            }
        }
        Ok(())
    }

    /// Check the current state before it is written: every cell's volume,
    /// and every position finite.
    pub fn check_state(&self) -> Result<(), SimError> {
        self.check_state_above(MIN_CELL_VOLUME)
    }

    /// [`Simulation::check_state`] for a starting tissue: only positive
    /// volumes are required (a generated or user-given aggregate may hold a
    /// very small cell, which the volume term inflates).
    pub fn check_start(&self) -> Result<(), SimError> {
        self.check_state_above(0.0)
    }

    fn check_state_above(&self, min_volume: f64) -> Result<(), SimError> {
        let m = &self.tissue.mesh;
        for v in m.vertices() {
            let p = m.pos(v);
            if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
                return Err(SimError::Step(StepError::NonFiniteForce {
                    vertex: v,
                    time: self.tissue.time,
                }));
            }
        }
        self.check_volumes_above(None, min_volume)
    }

    /// Prepare a fresh tissue: layers, and edge tensions drawn from the
    /// stationary law of their Ornstein–Uhlenbeck process.
    pub fn start(&mut self, p: &SimParams) {
        crate::biology::update_layers(&mut self.tissue, p.proliferation.lambda);
        if p.activity.sigma > 0.0 {
            let t = &mut self.tissue;
            let lambda = p.proliferation.lambda;
            for e in t.mesh.edges().collect::<Vec<_>>() {
                let s = edge_sigma(&t.mesh, &t.layer, lambda, p.activity.sigma, e);
                t.edge_tension[e.idx()] = stationary_draw(p.activity.gamma0, s, &mut self.rng);
            }
        }
    }

    /// Lay the topology out afresh at the next evaluation, as a simulation
    /// loaded from a checkpoint does: a run that goes on after writing a
    /// checkpoint calls this ([`crate::run::RunState::checkpoint`] does), so
    /// that it and its resumption add up their forces in the same order.
    pub fn forget_layout(&mut self) {
        self.mech.forget_layout();
    }

    /// Store the tissue along a space-filling curve for memory locality
    /// ([`Tissue::renumber_spatially`]). Every cache rebuilds from the
    /// renumbered mesh, as after loading a checkpoint. The run calls it every
    /// `mesh.renumber_every` steps ([`SimParams::renumber_every`]).
    pub fn renumber_spatially(&mut self) {
        self.tissue.renumber_spatially();
        self.read_through = self.tissue.mesh.topology_version();
    }

    /// Take the growth starts and the cleavage planes' vectors from `list`
    /// from now on, instead of drawing them ([`DecisionList`]: which cell
    /// starts in which step, the vectors `w` each division attempt tries).
    /// The planes are the cube rule's whatever `division.plane` says; the
    /// generator still draws the rest (the tensions' noise).
    pub fn follow(&mut self, list: DecisionList) {
        self.decisions = Some(list);
    }

    /// The followed decision list, with the division attempts made.
    pub fn decisions(&self) -> Option<&DecisionList> {
        self.decisions.as_ref()
    }

    /// Evaluate forces on the rayon pool of the caller (bitwise the same result).
    pub fn set_parallel(&mut self, on: bool) {
        self.mech.parallel = on;
    }

    /// Counters and timings of the semi-implicit stepper (`None` before
    /// its first step; they start afresh after a checkpoint is loaded, the
    /// run's own counters are [`Simulation::semi_implicit_counts`]).
    pub fn semi_implicit_stats(&self) -> Option<semi_implicit::Stats> {
        self.stepper
            .0
            .as_ref()
            .and_then(|st| st.semi_implicit())
            .map(|st| *st.stats())
    }

    /// The semi-implicit steps' counters over the whole run, resumed
    /// sessions included (`None` before its first semi-implicit step).
    pub fn semi_implicit_counts(&self) -> Option<semi_implicit::StepCounts> {
        self.controller.as_ref().map(|c| c.counts)
    }

    /// The edges whose direction reversed in the last semi-implicit step.
    pub fn semi_implicit_reversed(&self) -> &[crate::mesh::EdgeId] {
        self.stepper
            .0
            .as_ref()
            .and_then(|st| st.semi_implicit())
            .map_or(&[], |st| st.reversed())
    }

    /// The integrator's part of a run's `summary.json`: its kind, what
    /// `integrator.kind = "auto"` picked and why (`picked`, from
    /// [`crate::io::config::Config::integrator_choice`]; null for the other
    /// kinds), and the semi-implicit step's counters over the whole run (zero
    /// for explicit Euler): accepted steps, trial steps rejected (by the error
    /// estimate, for a failure, or retried after a failed factorization), CG
    /// iterations, factorizations and symbolic analyses of `S`.
    pub fn integrator_summary(&self, picked: Option<String>) -> serde_json::Value {
        let c = self
            .controller
            .as_ref()
            .map(|c| c.counts)
            .unwrap_or_default();
        serde_json::json!({
            "kind": if self.controller.is_some() { "implicit" } else { "explicit" },
            "picked": picked,
            "semi_implicit_steps": c.steps,
            "rejected": c.rejected_error + c.rejected_failure + self.counters.step_retries,
            "rejected_error": c.rejected_error,
            "rejected_failure": c.rejected_failure,
            "cg_iterations": c.cg_iterations,
            "factorizations": c.factorizations,
            "analyses": c.analyses,
        })
    }

    /// The step the error controller will try next (`None` before the first).
    pub fn next_dt(&self) -> Option<f64> {
        self.controller.as_ref().map(|c| c.dt)
    }

    /// The largest vertex force at the start of the last explicit step (NaN
    /// before the first one, and after a semi-implicit one).
    pub fn last_max_force(&self) -> f64 {
        self.last_max_force
    }

    /// The rearrangement sweep of the last step (with its bulk/surface split
    /// and rejections by rule).
    pub fn last_sweep(&self) -> SweepReport {
        self.last_sweep
    }

    /// The energy at the start of the last step.
    pub fn last_energy(&self) -> Option<EnergyTerms> {
        self.last_energy
    }

    /// The current energy (evaluated now).
    pub fn energy(&mut self, p: &SimParams) -> EnergyTerms {
        self.mech.prepare(&self.tissue, &p.energy);
        self.mech.energy(&self.tissue, &p.energy)
    }

    /// One step of the full model.
    ///
    /// On an error the state may be damaged: the run goes back to its last
    /// good checkpoint. Checked: finite forces, cell volumes at the start of
    /// the step (which the force evaluation computes anyway), and the step's
    /// largest displacement.
    ///
    /// Handles: the step's rearrangements remove vertices, edges and faces
    /// and reuse their slots (docs/model.md §6), and every
    /// [`SimParams::renumber_every`] steps every vertex, edge and face handle
    /// changes ([`Simulation::renumber_spatially`]); so a vertex, edge or
    /// face handle held across a step may name another element or none.
    /// Cells keep their handles (a division adds one).
    pub fn step(&mut self, p: &SimParams) -> Result<(), SimError> {
        self.apply_fault();
        self.tissue.mesh.forget_changes_through(self.read_through);
        self.read_through = self.tissue.mesh.topology_version();
        let time = self.tissue.time;
        let implicit = p.scheme.is_implicit();
        let (terms, h) = if implicit {
            self.last_max_force = f64::NAN;
            self.semi_implicit_step(p)?
        } else {
            // The sweep's candidates (`Rearranger::sweep`), listed by the
            // force evaluation as it measures the edges.
            self.mech.find_short_edges(2.0 * p.rearrangement.l_th);
            let st = stepper_for(&mut self.stepper.0, p);
            let mut unused = ControllerState::default();
            let (terms, _) = st.step(
                &mut self.tissue,
                &mut self.mech,
                &p.energy,
                p.dt,
                &mut unused,
            )?;
            // Explicit Euler moved every vertex by dt·F.
            let fmax = st.explicit().map_or(0.0, Explicit::largest_force);
            self.last_max_force = fmax;
            if fmax * p.dt > MAX_STEP_DISPLACEMENT {
                let worst = st.explicit().map(Explicit::largest_force_vertex);
                return Err(SimError::Exploding {
                    vertex: worst.unwrap_or(crate::mesh::VertexId::from_idx(0)),
                    displacement: fmax * p.dt,
                    time,
                });
            }
            (terms, p.dt)
        };
        self.check_volumes(Some(self.mech.cell_volumes()))
            .map_err(|e| match e {
                SimError::BadVolume { cell, volume, .. } => {
                    SimError::BadVolume { cell, volume, time }
                }
                e => e,
            })?;
        self.last_energy = Some(terms);
        // The biology advances by the step actually taken.
        let p = &SimParams { dt: h, ..*p };
        let t = &mut self.tissue;
        let lambda = p.proliferation.lambda;
        // Start of growth before growth, so a cell grows in the step it
        // starts (the original's `initialize_cell_growth`, `growth_FREE`).
        let step = self.counters.steps;
        match &self.decisions {
            None => proliferation::start_growth(
                t,
                &p.proliferation,
                p.dt,
                proliferation::draw(&mut self.rng),
            ),
            Some(list) => {
                proliferation::start_growth(t, &p.proliferation, p.dt, |c, _| list.starts(step, c))
            }
        };
        proliferation::grow(t, &p.proliferation, p.dt);
        self.living_edges
            .update_tensions(t, &p.activity, lambda, p.dt, &mut self.rng);
        let rng = &mut self.rng;
        // Candidates: edges that were short at the start of the step; their
        // previous lengths and areas come from that evaluation. After a large
        // error-controlled step also the edges that ended below ℓ_th or
        // reversed, whatever their length at the start (a reversed edge
        // counts as shrinking: its signed length fell through zero).
        let (extra, reversed) = match self.stepper.0.as_ref().and_then(|s| s.semi_implicit()) {
            Some(st) if implicit => (st.candidates(), st.reversed()),
            _ => (&[][..], &[][..]),
        };
        let rep = self.rearranger.sweep(
            t,
            &self.mech,
            &p.rearrangement,
            lambda,
            extra,
            reversed,
            |t, e| new_tension(t, e, p, None, rng),
        );
        self.last_sweep = rep;
        // Divisions after the rearrangements, judged by the volumes after the
        // move and the sweep (the original's order, docs/fidelity.md). The
        // sweep keeps every cell; a volume changes little in one step, so
        // only cells within 10 % of the division volume at the start of the
        // step are measured again (one further away that reached it would
        // divide one step late).
        let start = self.mech.cell_volumes();
        let near = DIVISION_REMEASURE * p.proliferation.division_volume;
        let ready = proliferation::ready_to_divide(
            t,
            |c| match start[c.idx()] {
                v if v >= near => crate::geometry::cell_volume(&t.mesh, c),
                v => v,
            },
            &p.proliferation,
        );
        if !ready.is_empty() {
            let centre = crate::geometry::tissue_centre(&t.mesh);
            let eps = near_vertex_eps(p.rearrangement.l_th);
            for c in ready {
                let tries = p.max_division_tries;
                let division = match self.decisions.as_mut() {
                    None => divide_random(&mut t.mesh, c, centre, p.plane, rng, tries, eps),
                    Some(list) => {
                        let (attempt, ws) = list
                            .next_attempt(c)
                            .map_err(|msg| SimError::Decisions { msg, time })?;
                        let r = divide_listed(&mut t.mesh, c, centre, &ws, eps);
                        let done = r.as_ref().ok();
                        list.record(ListedDivision {
                            step,
                            cell: c,
                            attempt,
                            taken: done.map(|(_, k)| *k),
                            daughter: done.map(|(d, _)| d.daughter),
                        });
                        r.map(|(d, _)| d)
                    }
                };
                match division {
                    Ok(d) => {
                        let born = Some((d.daughter, t.layer[d.parent.idx()]));
                        t.adopt_edges(&d.new_edges, |t, e| new_tension(t, e, p, born, rng));
                        t.adopt_faces(&d.new_faces);
                        t.adopt_cell(d.parent, 1.0);
                        t.adopt_cell(d.daughter, 1.0);
                        self.counters.divisions += 1;
                    }
                    Err(_) => self.counters.postponed_divisions += 1,
                }
            }
            crate::biology::update_layers(t, lambda);
        }
        self.counters.i_to_h += rep.i_to_h as u64;
        self.counters.h_to_i += rep.h_to_i as u64;
        self.counters.rejected_transitions += rep.rejected as u64;
        self.counters.steps += 1;
        if p.renumber_every > 0 && self.counters.steps.is_multiple_of(p.renumber_every) {
            self.renumber_spatially();
        }
        Ok(())
    }
}

/// The stepper of `p` (made on first use, or when `p` changed the scheme).
fn stepper_for<'a>(slot: &'a mut Option<Stepper>, p: &SimParams) -> &'a mut Stepper {
    if slot.as_ref().is_some_and(|s| !s.is_for(&p.scheme)) {
        *slot = None;
    }
    let st = slot.get_or_insert_with(|| match p.scheme {
        Scheme::Explicit => Stepper::Explicit(Explicit::new()),
        Scheme::SemiImplicit(semi) => {
            Stepper::SemiImplicit(Box::new(semi_implicit::Stepper::new(semi)))
        }
    });
    if let (Stepper::SemiImplicit(s), Scheme::SemiImplicit(semi)) = (&mut *st, p.scheme) {
        s.params = semi;
    }
    st
}

/// The tension of a new edge: a draw from its stationary law (one normal
/// whatever its `σ_e`), with `σ_e` from [`new_edge_sigma`].
fn new_tension(
    t: &Tissue,
    e: EdgeId,
    p: &SimParams,
    born: Option<(CellId, Layer)>,
    rng: &mut Pcg64,
) -> f64 {
    stationary_draw(p.activity.gamma0, new_edge_sigma(t, e, p, born), rng)
}

/// `σ_e` of an edge a rewrite just made (docs/model.md §7): `σ` when the
/// edge belongs to a living cell by the current layers. A division's new
/// daughter has no layer until the layers are recomputed after the step's
/// divisions; `born = (daughter, parent's layer)` counts it as the half of
/// its parent that it is.
fn new_edge_sigma(t: &Tissue, e: EdgeId, p: &SimParams, born: Option<(CellId, Layer)>) -> f64 {
    let (lambda, sigma) = (p.proliferation.lambda, p.activity.sigma);
    let s = edge_sigma(&t.mesh, &t.layer, lambda, sigma, e);
    match born {
        Some((daughter, layer))
            if s == 0.0
                && proliferation::is_living(layer, lambda)
                && t.mesh
                    .edge_faces(e)
                    .iter()
                    .any(|&f| t.mesh.face_cells(f).iter().any(|&(c, _)| c == daughter)) =>
        {
            sigma
        }
        _ => s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every edge a division makes belongs to one of the two halves of a
    /// living cell, so it fluctuates (σ_e = σ), even where the new daughter's
    /// only other neighbours are necrotic and the daughter has no layer yet.
    #[test]
    fn a_divisions_new_edges_are_living_edges() {
        let mut cfg = crate::io::config::Config::default();
        cfg.activity.sigma = 0.3;
        let (mut sim, p) = Simulation::begin(&cfg, crate::testkit::fixture50_mesh());
        let t = &mut sim.tissue;
        let parent = t
            .mesh
            .cells()
            .find(|c| t.layer[c.idx()] == Layer::SURFACE)
            .unwrap();
        // Every other cell necrotic (λ = 1): only the parent's halves live.
        for c in t.mesh.cells().collect::<Vec<_>>() {
            if c != parent {
                t.layer[c.idx()] = Layer::new(2);
            }
        }
        let centre = crate::geometry::tissue_centre(&t.mesh);
        let mut rng = Pcg64::seed_from_u64(4);
        let d = divide_random(&mut t.mesh, parent, centre, p.plane, &mut rng, 20, 1e-5).unwrap();
        t.sync_capacity();
        let born = Some((d.daughter, t.layer[parent.idx()]));
        let by_layers_alone = d
            .new_edges
            .iter()
            .filter(|&&e| edge_sigma(&t.mesh, &t.layer, 1, 0.3, e) == 0.0)
            .count();
        assert!(by_layers_alone > 0, "the case does not test the daughter");
        for &e in &d.new_edges {
            assert_eq!(new_edge_sigma(t, e, &p, born), 0.3, "{e:?}");
        }
        // A rearrangement's edge among necrotic cells does not fluctuate.
        let necrotic_edge = t
            .mesh
            .edges()
            .find(|&e| edge_sigma(&t.mesh, &t.layer, 1, 0.3, e) == 0.0)
            .unwrap();
        assert_eq!(new_edge_sigma(t, necrotic_edge, &p, None), 0.0);
    }

    /// A run that writes a checkpoint lays its topology out afresh there
    /// ([`Simulation::forget_layout`]), as a run loaded from that checkpoint
    /// (every cache empty) does: from then on both give the same energies,
    /// bit for bit, although forces, volumes and the area term are summed in
    /// an order that follows the lanes, and the run's lanes had moved with
    /// its rewrites.
    #[test]
    fn after_a_checkpoint_the_run_and_its_resumption_sum_alike() {
        let mut cfg = crate::io::config::Config::default();
        cfg.activity.sigma = 0.2;
        let p = SimParams::from_config(&cfg);
        let m = crate::init::generate(300, 2).expect("generate");
        let (m, _) = crate::relax::relax(m, &p, &Default::default()).expect("relax");
        let (mut run, p) = Simulation::begin(&cfg, m);
        for _ in 0..300 {
            run.step(&p).expect("step");
        }
        let moved = run.mech.topo.generation - run.mech.topo.full_layouts;
        assert!(moved >= 5, "{moved} builds moved only what changed");
        let mut resumed = run.clone();
        resumed.mech = Mechanics::new();
        run.forget_layout();
        let mut builds = 0;
        for _ in 0..300 {
            let before = run.mech.topo.generation;
            run.step(&p).expect("step");
            resumed.step(&p).expect("step");
            builds += run.mech.topo.generation - before;
            let (a, b) = (run.last_energy().unwrap(), resumed.last_energy().unwrap());
            assert!(a == b, "{a:?} != {b:?}");
        }
        assert!(builds >= 5, "{builds} builds");
        assert!(run.tissue.mesh.positions() == resumed.tissue.mesh.positions());
    }
}
