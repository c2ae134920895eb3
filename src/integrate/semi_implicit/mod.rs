//! The semi-implicit step (docs/model.md §3, docs/integrators.md):
//! linearly implicit backward Euler on the stiff parts of the energy,
//! ```text
//! (η/dt · I + M) Δr = F(r_n),   M = D + 2κ G Gᵀ,   r_{n+1} = r_n + Δr,
//! ```
//! `G` the vertices × cells matrix of the volume gradients (the volume term's
//! Gauss–Newton part, low rank, never multiplied out) and `D` block diagonal
//! over *clusters* (the vertices joined by edges shorter than `merge · ℓ_th`
//! share a dense block) with the Gauss–Newton face-area and exact edge pieces
//! inside each cluster ([`gauss_newton`], PSD by construction). Every coupling
//! of `B` (the area and edge parts) between clusters is left to the explicit
//! part: a W-method, first-order for any bounded matrix, and `M` holds exactly
//! the two stiff parts, volume and short edges. `η/dt · I + M` is SPD for
//! every `dt > 0`. It is solved directly through Woodbury on the cell graph
//! ([`direct`]): `S = I/(2κ) + Gᵀ D'⁻¹ G` (cells × cells) by CG or by faer's
//! sparse Cholesky on a kept symbolic analysis ([`cholesky`], [`SSolver`]).
//!
//! # Events and rejections
//!
//! No event limits: events are handled after the step by the run loop (edges
//! that ended below `ℓ_th` having shrunk, or whose direction reversed, are
//! rearrangement candidates: [`Stepper::candidates`], [`Stepper::reversed`];
//! cells at or above the division volume divide). A trial step is rejected
//! and retried only when it cannot be repaired — a non-positive cell volume,
//! an inverted face (its vector area reversed; faces smaller than
//! `(2ℓ_th)²` are left to the rearrangements, as explicit Euler leaves them), an edge that reversed and came
//! out longer than `ℓ_th` (passed through zero farther than the sweep can
//! catch), a non-finite value, a solve of `S` that failed — or when the
//! error estimate exceeds the tolerance.
//!
//! # Error estimate and step size
//!
//! The local error of linearly implicit Euler is `≈ dt²/2 · r̈`. The
//! estimate is `e = ½ A⁻¹ (F(r + Δr) − F(r))` (`A = I/dt + M`): the filtered
//! difference to the trapezoidal step (Shampine's filtering by one more
//! application of `A⁻¹`), from one more force evaluation, which sees every
//! force, also the couplings `M` leaves out. `err` is the RMS over the
//! vertices of `|e_i|` (or the largest, [`ErrorNorm`]) against `error_tol`;
//! the step size comes from a PI controller ([`controller`]) and is carried
//! from step to step in the checkpointed [`ControllerState`].

// NaN-aware tests (`!(x > 0.0)`) and index loops over parallel vectors.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod cholesky;
pub mod clusters;
pub mod controller;
pub mod direct;
pub mod gauss_newton;
pub mod pcg;

pub use controller::{ControllerState, StepCounts};
pub use direct::Direct;
pub use gauss_newton::{Layout, Pieces, StepMatrix};

use super::ImplicitError;
use crate::energy::{EnergyParams, EnergyTerms, Mechanics};
use crate::mesh::{EdgeId, Vec3};
use crate::tissue::Tissue;

/// Parameters of the semi-implicit step (config keys `integrator.*`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Tolerance of the local error estimate (in the norm [`Params::norm`], in
    /// units of `V0^(1/3)`).
    pub error_tol: f64,
    /// The smallest step (a step that needs less stops the run).
    pub dt_min: f64,
    /// The largest step.
    pub dt_max: f64,
    /// Vertices joined by edges shorter than `merge · l_th` share a block of `D`.
    pub merge: f64,
    /// Edges shorter than `cone · l_th` get the isotropic majorant `γI/L`
    /// (see [`gauss_newton`]).
    pub cone: f64,
    /// Faces narrower than `thin · l_th` (width `2|a|/L_max`) get the area's
    /// majorant `Γ JᵀJ/|t|` (see [`gauss_newton`]).
    pub thin: f64,
    /// Rearrangement threshold `ℓ_th`.
    pub l_th: f64,
    /// How `S` is solved (config key `integrator.s_solver`).
    pub s_solver: SSolver,
    /// How the vertex errors make one number.
    pub norm: ErrorNorm,
    /// Let needles flip as the explicit loop does (config key
    /// `integrator.allow_needle_flips`): no rejection for a face thinner
    /// than `2 l_th` (width `2|a|/L_max` at the start) whose vector area
    /// reverses, nor for a reversed edge that started below `l_th` or
    /// belongs to a triangle (no I → H transforms it).
    pub allow_needle_flips: bool,
}

/// How the cell-graph system `S` of the step is solved (config key
/// `integrator.s_solver`). CG is the default: it was the cheaper at every
/// size and volume stiffness measured (docs/integrators.md, "Solving S").
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SSolver {
    /// Conjugate gradients with the diagonal of `S` as the preconditioner.
    Cg,
    /// faer's sparse Cholesky, its symbolic analysis kept across steps on
    /// the cell graph's two-ring ([`cholesky`]).
    Cholesky,
}

/// The norm of the error estimate over the vertices (config key
/// `integrator.error_norm`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ErrorNorm {
    /// The largest vertex error: every vertex's motion within the tolerance.
    Max,
    /// The root mean square over the vertices (the usual norm of ODE
    /// solvers): the tissue's motion on average, local fast events (fresh
    /// edges) left to the stability of the implicit step.
    Rms,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            error_tol: DEFAULT_ERROR_TOL,
            dt_min: DEFAULT_DT_MIN,
            dt_max: DEFAULT_DT_MAX,
            merge: 3.0,
            cone: 1.0,
            thin: 2.0,
            l_th: crate::rewrite::transitions::DEFAULT_L_TH,
            s_solver: SSolver::Cg,
            norm: ErrorNorm::Rms,
            allow_needle_flips: false,
        }
    }
}

/// Seconds of this thread's CPU time, the clock of the step's timers
/// ([`Stats`]): other processes on a loaded machine do not inflate it (the
/// wall clock where the kernel does not report it).
pub fn now() -> f64 {
    crate::sys::thread_cpu_seconds().unwrap_or_else(|| {
        use std::sync::OnceLock;
        static START: OnceLock<std::time::Instant> = OnceLock::new();
        START
            .get_or_init(std::time::Instant::now)
            .elapsed()
            .as_secs_f64()
    })
}

/// Trial steps before a step gives up.
pub const MAX_TRIALS: u32 = 60;

/// Defaults of the config keys (docs/integrators.md says how they were
/// chosen).
pub const DEFAULT_ERROR_TOL: f64 = 1e-3;
/// Default of `integrator.dt_min`.
pub const DEFAULT_DT_MIN: f64 = 1e-7;
/// The largest step resolves the life of fresh elements: a new edge is
/// `2ℓ_new = 0.002` long and a new triangle's edges `≈ 0.0017`, they may not
/// transform again for `min_age = 0.02`, and whether they then do depends on
/// how they grew or shrank meanwhile. The error estimate, an RMS over the
/// tissue, does not see the few vertices of those elements: with steps of
/// 7–9e-3 (what it allows at κ_V = 10², 10³) one sweep per step makes 14 %
/// more I → H and H → I, and a lower `v`, than explicit Euler at dt = 1e-4.
/// `dt_max` = 4e-3 is the largest of 1e-3, 3e-3, 4e-3 and 5e-3 with a margin
/// at κ_V = 10² (docs/integrators.md).
pub const DEFAULT_DT_MAX: f64 = 4e-3;

/// Counters and accumulated timings (seconds) of one stepper (they start
/// afresh with it; a run's counters are in its [`ControllerState`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Accepted steps.
    pub steps: u64,
    /// Trial steps rejected by the error estimate.
    pub rejected_error: u64,
    /// Trial steps that failed outright (volume, face, edge, non-finite, S).
    pub rejected_failure: u64,
    /// CG iterations on `S`, and the solves with `S` (two per trial that
    /// reaches the error estimate: the step's and the estimate's).
    pub cg_iterations: u64,
    /// Solves with `S`.
    pub solves: u64,
    /// Numeric Cholesky factorizations of `S`.
    pub factorizations: u64,
    /// Symbolic analyses of `S`.
    pub analyses: u64,
    /// The force evaluations at the start of the steps.
    pub forces_s: f64,
    /// What a change of topology or of the clusters rebuilds: the layout
    /// (the flattened topology) and the patterns of `D` and `S`.
    pub topology_s: f64,
    /// Layouts built (one per step whose topology changed).
    pub layouts: u64,
    /// `G`, the clusters and `D`'s values.
    pub assembly_s: f64,
    /// `D'⁻¹` blocks and `S`'s values.
    pub precond_s: f64,
    /// Symbolic analyses of `S`.
    pub symbolic_s: f64,
    /// Numeric Cholesky factorizations of `S`.
    pub factor_s: f64,
    /// The Woodbury solves (CG on `S`, or the triangular solves), the error
    /// estimate's too.
    pub solve_s: f64,
    /// The second force evaluation, the checks and the candidates.
    pub checks_s: f64,
    /// Vertices of the largest cluster block of `D` so far.
    pub largest_cluster: usize,
}

/// Why a trial step failed.
#[derive(Debug)]
enum Failure {
    Hard(String),
}

/// The semi-implicit stepper: caches (layout, matrix, factor) that a step
/// rebuilds when needed; its state proper is the [`ControllerState`] the
/// caller keeps.
#[derive(Debug, Default)]
pub struct Stepper {
    /// Its parameters.
    pub params: Params,
    layout: Layout,
    mat: StepMatrix,
    /// The step's matrix and its Woodbury solve.
    direct: Direct,
    forces: Vec<Vec3>,
    rhs: Vec<f64>,
    x: Vec<f64>,
    est: Vec<f64>,
    old_pos: Vec<Vec3>,
    old_area: Vec<Vec3>,
    new_area: Vec<Vec3>,
    /// The positions at the end of a trial, by unknown triple.
    new_pos: Vec<Vec3>,
    roots: Vec<u32>,
    /// The evaluation at the end of a trial (the error estimate's), with the
    /// step's topology.
    end_buf: crate::energy::Buffers,
    end_forces: Vec<Vec3>,
    diff: Vec<f64>,
    candidates: Vec<EdgeId>,
    reversed: Vec<EdgeId>,
    stats: Stats,
    last_error: f64,
}

impl Stepper {
    /// A stepper with these parameters and empty caches.
    pub fn new(params: Params) -> Self {
        Self {
            params,
            ..Default::default()
        }
    }

    /// Its counters and timings.
    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// The unknowns' layout of the last step (clusters, vertex order).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The step's matrix and solve (after a step).
    pub fn direct(&self) -> &Direct {
        &self.direct
    }

    /// Edges of the last accepted step that ended shorter than `ℓ_th` or
    /// reversed (ascending slot order).
    pub fn candidates(&self) -> &[EdgeId] {
        &self.candidates
    }

    /// Edges of the last accepted step whose direction reversed (ascending).
    pub fn reversed(&self) -> &[EdgeId] {
        &self.reversed
    }

    /// One accepted step from the state in `ctl` (its `dt` the step to try;
    /// 0 takes `dt0`). Returns the energy at the start and the step taken;
    /// `t.time` advances by it, `ctl` holds the next step and the run's
    /// counters. Afterwards `mech` holds the evaluation at the start of the
    /// step. On an error nothing moves.
    pub fn step(
        &mut self,
        t: &mut Tissue,
        mech: &mut Mechanics,
        p: &EnergyParams,
        ctl: &mut ControllerState,
        dt0: f64,
    ) -> Result<(EnergyTerms, f64), ImplicitError> {
        let par = self.params;
        let t0 = now();
        mech.prepare(t, p);
        self.forces.resize(t.mesh.vertex_capacity(), Vec3::zeros());
        let terms = mech.forces(t, p, &mut self.forces);
        for v in t.mesh.vertices() {
            let f = self.forces[v.idx()];
            if !(f.x.is_finite() && f.y.is_finite() && f.z.is_finite()) {
                return Err(ImplicitError::NonFiniteForce {
                    vertex: v,
                    time: t.time,
                });
            }
        }
        let t1 = now();
        self.stats.forces_s += t1 - t0;
        self.stats.layouts += u64::from(self.layout.update_for(t, false));
        let tl = now();
        let pieces = Pieces {
            cone_below: par.cone * par.l_th,
            thin_below: par.thin * par.l_th,
            ..Pieces::default()
        };
        // G, and the positions by unknown triple.
        self.mat.fill_g(&self.layout, t, p);
        let lay = &self.layout;
        let dof_pos = &self.mat.dof_pos;
        // The clusters of D (one partition for the step's every trial): the
        // vertices joined by edges shorter than merge · ℓ_th.
        let short = |k: usize| {
            let [a, b] = lay.edge_ends[k];
            (dof_pos[b as usize] - dof_pos[a as usize]).norm() < par.merge * par.l_th
        };
        clusters::cluster_roots(lay.vertices.len(), &lay.edge_ends, short, &mut self.roots);
        let tp = now();
        self.direct.update_pattern(&self.layout, &self.roots);
        let topology = now() - tp + (tl - t1);
        self.stats.topology_s += topology;
        self.direct
            .assemble(&self.layout, &self.mat, t, p, pieces, &self.roots);
        self.stats.largest_cluster = self.stats.largest_cluster.max(self.direct.largest_cluster);
        let lay = &self.layout;
        self.rhs.clear();
        for &v in &lay.vertices {
            let f = self.forces[v.idx()];
            self.rhs.extend_from_slice(&[f.x, f.y, f.z]);
        }
        self.old_pos.clear();
        self.old_pos.extend_from_slice(t.mesh.positions());
        // The start's vector areas: the force evaluation's.
        self.old_area.clear();
        self.old_area
            .extend(lay.faces.iter().map(|&f| mech.face_vec_area_of(f, None)));
        self.stats.assembly_s += now() - t1 - topology;
        let mut dt = if ctl.dt > 0.0 { ctl.dt } else { dt0 };
        dt = dt.clamp(par.dt_min, par.dt_max);
        let mut attempts = 0u32;
        let before = self.stats;
        loop {
            attempts += 1;
            match self.trial(t, mech, p, dt) {
                Ok(rho) if rho <= 1.0 => {
                    // Accepted.
                    let tc = now();
                    self.collect_candidates(t);
                    let next = controller::after_accept(dt, rho, ctl.prev_rho);
                    ctl.dt = next.clamp(par.dt_min, par.dt_max);
                    ctl.prev_rho = rho.max(1e-4);
                    ctl.last_dt = dt;
                    t.time += dt;
                    self.stats.steps += 1;
                    self.stats.checks_s += now() - tc;
                    let s = &self.stats;
                    let c = &mut ctl.counts;
                    c.steps += 1;
                    c.rejected_error += s.rejected_error - before.rejected_error;
                    c.rejected_failure += s.rejected_failure - before.rejected_failure;
                    c.cg_iterations += s.cg_iterations - before.cg_iterations;
                    c.factorizations += s.factorizations - before.factorizations;
                    c.analyses += s.analyses - before.analyses;
                    return Ok((terms, dt));
                }
                Ok(rho) => {
                    self.stats.rejected_error += 1;
                    t.mesh.positions_mut().copy_from_slice(&self.old_pos);
                    let reason = format!(
                        "error estimate {:.3e} > integrator.error_tol = {:.3e}",
                        self.last_error, par.error_tol
                    );
                    let next = controller::after_reject(dt, rho);
                    dt = self.next_trial(t, dt, next, attempts, reason)?;
                }
                Err(Failure::Hard(reason)) => {
                    self.stats.rejected_failure += 1;
                    t.mesh.positions_mut().copy_from_slice(&self.old_pos);
                    let next = controller::after_failure(dt);
                    dt = self.next_trial(t, dt, next, attempts, reason)?;
                }
            }
        }
    }

    /// The step of the next trial, or an error when none is left.
    fn next_trial(
        &self,
        t: &Tissue,
        dt: f64,
        next: f64,
        attempts: u32,
        reason: String,
    ) -> Result<f64, ImplicitError> {
        let dt_min = self.params.dt_min;
        if dt <= dt_min || attempts >= MAX_TRIALS {
            return Err(ImplicitError::StepTooSmall {
                time: t.time,
                dt,
                halvings: attempts,
                reason,
            });
        }
        Ok(next.max(dt_min))
    }

    /// One trial step of length `dt`: `Δr = (I/dt + M)⁻¹ F`, the move, the
    /// checks and the error estimate. Returns `ρ`.
    fn trial(
        &mut self,
        t: &mut Tissue,
        mech: &mut Mechanics,
        p: &EnergyParams,
        dt: f64,
    ) -> Result<f64, Failure> {
        let tp = now();
        let (analyses, factorizations) = (self.direct.analyses(), self.direct.factorizations());
        let factored = self
            .direct
            .factor(&self.layout, 1.0 / dt, self.params.s_solver);
        self.stats.analyses += self.direct.analyses() - analyses;
        self.stats.factorizations += self.direct.factorizations() - factorizations;
        let (symbolic_s, numeric_s) = factored.map_err(Failure::Hard)?;
        let ts = now();
        self.stats.symbolic_s += symbolic_s;
        self.stats.factor_s += numeric_s;
        self.stats.precond_s += (ts - tp) - symbolic_s - numeric_s;
        let n = self.layout.n_unknowns();
        self.x.clear();
        self.x.resize(n, 0.0);
        let it = self
            .direct
            .apply(&self.layout, &self.mat, &self.rhs, &mut self.x)
            .map_err(Failure::Hard)?;
        self.stats.cg_iterations += it as u64;
        self.stats.solves += 1;
        self.stats.solve_s += now() - ts;
        self.finish_trial(t, mech, p)
    }

    /// The rest of a trial once `x` holds `Δr`: the move, the checks of what
    /// cannot be repaired and the error estimate. Returns `ρ`.
    fn finish_trial(
        &mut self,
        t: &mut Tissue,
        mech: &mut Mechanics,
        p: &EnergyParams,
    ) -> Result<f64, Failure> {
        let par = self.params;
        let tc = now();
        let lay = &self.layout;
        if let Some(i) = self.x.iter().position(|x| !x.is_finite()) {
            return Err(Failure::Hard(format!(
                "non-finite displacement of {}",
                lay.vertices[i / 3]
            )));
        }
        // Move and check what cannot be repaired.
        // (The new positions also by unknown triple, for the checks.)
        self.new_pos.clear();
        {
            let pos = t.mesh.positions_mut();
            for (i, &v) in lay.vertices.iter().enumerate() {
                pos[v.idx()] += Vec3::new(self.x[3 * i], self.x[3 * i + 1], self.x[3 * i + 2]);
                self.new_pos.push(pos[v.idx()]);
            }
        }
        // (The start's positions by unknown triple: `mat`'s, from `fill_g`.)
        // With `allow_needle_flips`, an edge that started below ℓ_th (a
        // candidate of the last sweep, not shrinking, too young or kept by a
        // topological rule) or belongs to a triangle (no I → H candidate
        // whatever its length: a needle's short edge flips through zero and
        // back) is left to the dynamics, as in the explicit loop; only an
        // edge that crossed the whole band below ℓ_th within the step, which
        // the sweep would have transformed, rejects it.
        let old = &self.mat.dof_pos;
        let mesh = &t.mesh;
        let exempt = |k: usize, d_old: &Vec3| {
            par.allow_needle_flips
                && (d_old.norm() < par.l_th
                    || mesh
                        .edge_faces(lay.edges[k])
                        .iter()
                        .any(|&f| mesh.face_edges(f).len() == 3))
        };
        for (k, &[a, b]) in lay.edge_ends.iter().enumerate() {
            let (a, b) = (a as usize, b as usize);
            let d_new = self.new_pos[b] - self.new_pos[a];
            let d_old = old[b] - old[a];
            if d_old != Vec3::zeros()
                && d_new.dot(&d_old) <= 0.0
                && d_new.norm() >= par.l_th
                && !exempt(k, &d_old)
            {
                let (va, vb) = (lay.vertices[a], lay.vertices[b]);
                self.stats.checks_s += now() - tc;
                return Err(Failure::Hard(format!(
                    "the edge {va}–{vb} would reverse from length {:.3e} and end {:.3e} long (≥ l_th)",
                    d_old.norm(),
                    d_new.norm()
                )));
            }
        }
        // The faces' vector areas and the cells' volumes at the end: from the
        // evaluation there (the error estimate's), which computes them anyway.
        self.end_forces
            .resize(t.mesh.vertex_capacity(), Vec3::zeros());
        mech.forces_into(t, p, &mut self.end_forces, &mut self.end_buf);
        self.new_area.clear();
        self.new_area.extend(
            lay.faces
                .iter()
                .map(|&f| mech.face_vec_area_of(f, Some(&self.end_buf))),
        );
        // A face whose vector area reversed; faces that were already tiny
        // (below (2 ℓ_th)²: shrinking triangles, fresh faces) are the
        // rearrangements' business, as in the explicit loop.
        // With `allow_needle_flips`, also thin ones (a width 2|a|/L_max below
        // 2 ℓ_th at the start: a needle whose short edges cannot transform,
        // e.g. a triangle with one short edge, flips through zero width and
        // back), as in the explicit loop, which checks no face.
        let small = (2.0 * par.l_th).powi(2);
        for f in 0..lay.faces.len() {
            let area = self.old_area[f].norm();
            if self.new_area[f].dot(&self.old_area[f]) <= 0.0
                && area > small
                && !(par.allow_needle_flips && is_thin(old, lay.face(f), area, par.l_th))
            {
                self.stats.checks_s += now() - tc;
                return Err(Failure::Hard(format!("{:?} would invert", lay.faces[f])));
            }
        }
        for c in 0..lay.cells.len() {
            let vol = self.end_buf.volume[lay.cells[c].idx()];
            if !(vol > 0.0) {
                self.stats.checks_s += now() - tc;
                return Err(Failure::Hard(format!(
                    "{} would get volume {vol:.3e}",
                    lay.cells[c]
                )));
            }
        }
        // e = ½ A⁻¹ (F(r + Δr) − F(r)): the filtered difference of the
        // explicit Euler step to the trapezoidal one, which sees the
        // couplings M leaves out.
        let mut diff = std::mem::take(&mut self.diff);
        diff.clear();
        for &v in &lay.vertices {
            let d = 0.5 * (self.end_forces[v.idx()] - self.forces[v.idx()]);
            diff.extend_from_slice(&[d.x, d.y, d.z]);
        }
        if let Some(i) = diff.iter().position(|x| !x.is_finite()) {
            self.diff = diff;
            self.stats.checks_s += now() - tc;
            return Err(Failure::Hard(format!(
                "non-finite force on {} after the step",
                lay.vertices[i / 3]
            )));
        }
        self.stats.checks_s += now() - tc;
        // (The estimate's solve counts as a solve.)
        let e = self.estimate(&diff);
        self.diff = diff;
        let err = e.map_err(Failure::Hard)?;
        self.last_error = err;
        Ok(err / par.error_tol)
    }

    /// The norm ([`ErrorNorm`]) over the vertices of `A⁻¹ d`.
    fn estimate(&mut self, d: &[f64]) -> Result<f64, String> {
        let n = d.len();
        self.est.clear();
        self.est.resize(n, 0.0);
        let ts = now();
        let it = self
            .direct
            .apply(&self.layout, &self.mat, d, &mut self.est)?;
        self.stats.cg_iterations += it as u64;
        self.stats.solves += 1;
        self.stats.solve_s += now() - ts;
        let mut err: f64 = 0.0;
        let mut sq = 0.0;
        for i in 0..n / 3 {
            let e = Vec3::new(self.est[3 * i], self.est[3 * i + 1], self.est[3 * i + 2]).norm();
            err = err.max(e);
            sq += e * e;
        }
        Ok(match self.params.norm {
            ErrorNorm::Max => err,
            ErrorNorm::Rms => (sq / (n / 3).max(1) as f64).sqrt(),
        })
    }

    /// (After the accepted trial: its positions by unknown triple are
    /// `new_pos`, the start's are `mat`'s.)
    fn collect_candidates(&mut self, t: &Tissue) {
        let lay = &self.layout;
        debug_assert!(lay
            .vertices
            .iter()
            .zip(&self.new_pos)
            .all(|(v, x)| t.mesh.positions()[v.idx()] == *x));
        let (new, old) = (&self.new_pos, &self.mat.dof_pos);
        self.candidates.clear();
        self.reversed.clear();
        for (k, &e) in lay.edges.iter().enumerate() {
            let [a, b] = lay.edge_ends[k];
            let (a, b) = (a as usize, b as usize);
            let d_new = new[b] - new[a];
            let d_old = old[b] - old[a];
            if d_old != Vec3::zeros() && d_new.dot(&d_old) <= 0.0 {
                self.reversed.push(e);
                self.candidates.push(e);
            } else if d_new.norm() < self.params.l_th {
                self.candidates.push(e);
            }
        }
        self.candidates.sort_unstable();
        self.reversed.sort_unstable();
    }
}

/// Whether the face with corners `c` (positions `pos`) and area `area` is
/// thinner than `2 l_th`: its width `2 area / L_max` (`L_max` its longest
/// side; for a triangle the height on it, for a rectangle twice its width)
/// below `2 l_th`.
fn is_thin(pos: &[Vec3], c: &[u32], area: f64, l_th: f64) -> bool {
    let longest = (0..c.len())
        .map(|k| {
            let next = if k + 1 == c.len() { 0 } else { k + 1 };
            (pos[c[next] as usize] - pos[c[k] as usize]).norm()
        })
        .fold(0.0, f64::max);
    gauss_newton::narrower_than(area, longest, 2.0 * l_th)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A needle triangle (one short side, height below 2 ℓ_th) is thin, a
    /// regular one and a square are not; the width is measured on the
    /// longest side.
    #[test]
    fn thin_faces_are_those_narrower_than_twice_l_th() {
        let l_th = 0.01;
        let area = |p: &[Vec3], c: &[u32]| {
            let mut a = Vec3::zeros();
            for k in 0..c.len() {
                let next = if k + 1 == c.len() { 0 } else { k + 1 };
                a += p[c[k] as usize].cross(&p[c[next] as usize]) / 2.0;
            }
            a.norm()
        };
        let tri = |h: f64| {
            vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(0.3, 0.0, 0.0),
                Vec3::new(0.3, h, 0.0),
            ]
        };
        let c = [0, 1, 2];
        // Height on the longest side (the hypotenuse) ≈ h for h ≪ 0.3.
        for (h, thin) in [(0.005, true), (0.019, true), (0.021, false), (0.2, false)] {
            let p = tri(h);
            assert_eq!(is_thin(&p, &c, area(&p, &c), l_th), thin, "h = {h}");
        }
        let square = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.05, 0.0, 0.0),
            Vec3::new(0.05, 0.05, 0.0),
            Vec3::new(0.0, 0.05, 0.0),
        ];
        let c = [0, 1, 2, 3];
        assert!(!is_thin(&square, &c, area(&square, &c), l_th));
        // A sliver rectangle 0.3 long is thin when 0.005 wide (the measure
        // 2|a|/L_max is twice a rectangle's width), not when 0.015 wide.
        for (w, thin) in [(0.005, true), (0.015, false)] {
            let sliver: Vec<Vec3> = square
                .iter()
                .map(|q| Vec3::new(6.0 * q.x, w / 0.05 * q.y, 0.0))
                .collect();
            assert_eq!(
                is_thin(&sliver, &c, area(&sliver, &c), l_th),
                thin,
                "w = {w}"
            );
        }
    }
}
