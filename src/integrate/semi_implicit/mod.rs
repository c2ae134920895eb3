//! The semi-implicit step that pays (MODEL.md §3): linearly implicit backward
//! Euler,
//! ```text
//! (η/dt · I + H̃(r_n)) Δr = F(r_n),   H̃ = B + 2κ G Gᵀ,   r_{n+1} = r_n + Δr,
//! ```
//! with `B` the Gauss–Newton face-area and exact edge pieces (PSD by
//! construction, [`gauss_newton`]) and the volume term as the low-rank
//! `2κ G Gᵀ`, solved by PCG ([`pcg`]) preconditioned with
//! `M = D + 2κGGᵀ` applied through Woodbury on the cell graph ([`woodbury`],
//! faer's sparse Cholesky of `S` every step) — the `"woodbury_cg"` variant.
//! The default, `"woodbury"`, is the direct step ([`direct`]): it solves with
//! `M` itself (a W-method), assembling only `D`'s cluster blocks, and solves
//! `S` by CG. `η/dt · I + H̃` is SPD for every `dt > 0`; any bounded PSD `H̃`
//! keeps the step first-order consistent with explicit Euler.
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
//! catch), a non-finite value, a PCG solve that did not converge — or when the
//! error estimate exceeds the tolerance.
//!
//! # Error estimate and step size
//!
//! The local error of linearly implicit Euler is `≈ dt²/2 · r̈`. With
//! `"woodbury_cg"` the estimate is `e = ½ A⁻¹ (F − Δr/dt)` (`= ½ A⁻¹ H̃ Δr`,
//! `A = I/dt + M` the preconditioner: `≈ ½ dt² H̃F` for slow modes, bounded by
//! `½ Δr` for stiff ones; Shampine's filtered estimate, one more application
//! of `A⁻¹`, no solve). With the direct step (`"woodbury"`), whose matrix
//! leaves couplings of `B` out, it is `e = ½ A⁻¹ (F(r + Δr) − F(r))` — the
//! filtered difference to the trapezoidal step, from one more force
//! evaluation, which sees every force. `err` is the RMS over the vertices of
//! `|e_i|` (or the largest, [`ErrorNorm`]) against `error_tol`; the step
//! size comes from a PI controller ([`controller`]) and is carried from step to
//! step in the checkpointed [`ControllerState`].

// NaN-aware tests (`!(x > 0.0)`) and index loops over parallel vectors.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod controller;
pub mod direct;
pub mod gauss_newton;
pub mod pcg;
pub mod woodbury;

pub use controller::{ControllerState, StepCounts};
pub use direct::Direct;
pub use gauss_newton::{Layout, Pieces, StepMatrix};
pub use woodbury::Woodbury;

use super::ImplicitError;
use crate::energy::{EnergyParams, EnergyTerms, Mechanics};
use crate::mesh::{EdgeId, Vec3};
use crate::tissue::Tissue;
use std::time::Instant;

/// Parameters of the semi-implicit step (config keys `integrator.*`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Tolerance of the local error estimate (in the norm [`Params::norm`], in
    /// units of `V0^(1/3)`).
    pub error_tol: f64,
    /// Bounds of the step.
    pub dt_min: f64,
    pub dt_max: f64,
    /// PCG stops at `‖r‖ ≤ cg_tol ‖F‖`.
    pub cg_tol: f64,
    /// CG iterations before the trial step is rejected.
    pub max_cg: u32,
    /// Vertices joined by edges shorter than `merge · l_th` share a block of `D`.
    pub merge: f64,
    /// Edges shorter than `cone · l_th` get the isotropic majorant `γI/L`
    /// (see [`gauss_newton`]).
    pub cone: f64,
    /// Rearrangement threshold `ℓ_th`.
    pub l_th: f64,
    /// The step matrix: `true` solves with `M = D + 2κGGᵀ` itself (the
    /// couplings of `B` between clusters are left to the explicit part: a
    /// W-method, first-order for any bounded matrix), directly by Woodbury,
    /// with the error estimate from the forces at the end of the step;
    /// `false` solves `B + 2κGGᵀ` by CG preconditioned with `M`.
    pub direct: bool,
    /// How the vertex errors make one number.
    pub norm: ErrorNorm,
    /// Let needles flip as the explicit loop does (config key
    /// `integrator.allow_needle_flips`): no rejection for a face thinner
    /// than `2 l_th` (width `2|a|/L_max` at the start) whose vector area
    /// reverses, nor for a reversed edge that started below `l_th` or
    /// belongs to a triangle (no I → H transforms it).
    pub allow_needle_flips: bool,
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
            cg_tol: DEFAULT_CG_TOL,
            max_cg: 200,
            merge: 3.0,
            cone: 1.0,
            l_th: crate::rewrite::transitions::DEFAULT_L_TH,
            direct: true,
            norm: ErrorNorm::Rms,
            allow_needle_flips: false,
        }
    }
}

/// Trial steps before a step gives up.
pub const MAX_TRIALS: u32 = 60;

/// Defaults of the config keys (see the README for how they were chosen).
pub const DEFAULT_ERROR_TOL: f64 = 1e-3;
pub const DEFAULT_DT_MIN: f64 = 1e-7;
/// The largest step resolves the life of fresh elements: a new edge is
/// `2ℓ_new = 0.002` long and a new triangle's edges `≈ 0.0017`, they may not
/// transform again for `min_age = 0.02`, and whether they then do depends on
/// how they grew or shrank meanwhile. The error estimate, an RMS over the
/// tissue, does not see the few vertices of those elements: with steps of
/// 7–9e-3 (what it allows at κ_V = 10², 10³) one sweep per step makes 14 %
/// more I → H and H → I, and a lower `v`, than explicit Euler at dt = 1e-4.
/// `dt_max` = 4e-3 is the largest of 1e-3, 3e-3, 4e-3 and 5e-3 with a margin
/// at κ_V = 10² (n = 12; 5e-3 sits at the 2-standard-error bound); with it
/// the counts and `v` are those of the reference at κ_V = 10², 10³ and 10⁴
/// (README → Semi-implicit integrator, stiff cells).
pub const DEFAULT_DT_MAX: f64 = 4e-3;
pub const DEFAULT_CG_TOL: f64 = 1e-2;

/// Counters and accumulated timings (seconds).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Stats {
    pub steps: u64,
    /// Trial steps rejected by the error estimate.
    pub rejected_error: u64,
    /// Trial steps that failed outright (volume, face, edge, non-finite, CG).
    pub rejected_failure: u64,
    pub cg_iterations: u64,
    pub analyses: u64,
    pub forces_s: f64,
    /// `B` and `G` values.
    pub assembly_s: f64,
    /// `D⁻¹` blocks and `S` values.
    pub precond_s: f64,
    pub symbolic_s: f64,
    /// Numeric Cholesky of `S`.
    pub factor_s: f64,
    /// PCG (products and preconditioner applications).
    pub solve_s: f64,
    /// Error estimate, checks and candidates.
    pub checks_s: f64,
    pub largest_cluster: usize,
}

/// Why a trial step failed.
#[derive(Debug)]
enum Failure {
    Hard(String),
}

/// The semi-implicit stepper: caches (layout, matrix, preconditioner) that a
/// step rebuilds when needed; its state proper is the [`ControllerState`]
/// the caller keeps.
#[derive(Debug, Default)]
pub struct Stepper {
    pub params: Params,
    layout: Layout,
    mat: StepMatrix,
    pre: Woodbury,
    /// The direct step's matrix and solve.
    direct: Direct,
    pcg: pcg::Pcg,
    forces: Vec<Vec3>,
    rhs: Vec<f64>,
    x: Vec<f64>,
    est: Vec<f64>,
    old_pos: Vec<Vec3>,
    old_area: Vec<Vec3>,
    new_area: Vec<Vec3>,
    /// The positions at the end of a trial, by unknown triple.
    new_pos: Vec<Vec3>,
    centres: Vec<Vec3>,
    roots: Vec<u32>,
    /// The evaluation at the end of a trial (direct mode's error estimate),
    /// with the step's topology.
    end_buf: crate::energy::Buffers,
    end_forces: Vec<Vec3>,
    diff: Vec<f64>,
    candidates: Vec<EdgeId>,
    reversed: Vec<EdgeId>,
    stats: Stats,
    last_error: f64,
}

impl Stepper {
    pub fn new(params: Params) -> Self {
        Self {
            params,
            ..Default::default()
        }
    }

    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    pub fn matrix(&self) -> &StepMatrix {
        &self.mat
    }

    /// The direct step's matrix (after a direct step).
    pub fn direct(&self) -> &Direct {
        &self.direct
    }

    pub fn preconditioner(&self) -> &Woodbury {
        &self.pre
    }

    /// The forces at the start of the last step (by vertex slot).
    pub fn forces(&self) -> &[Vec3] {
        &self.forces
    }

    /// The error estimate of the last accepted step.
    pub fn last_error(&self) -> f64 {
        self.last_error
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
    /// `t.time` advances by it, `ctl` holds the next step. Afterwards `mech`
    /// holds the evaluation at the start of the step. On an error nothing moves.
    pub fn step(
        &mut self,
        t: &mut Tissue,
        mech: &mut Mechanics,
        p: &EnergyParams,
        ctl: &mut ControllerState,
        dt0: f64,
    ) -> Result<(EnergyTerms, f64), ImplicitError> {
        let par = self.params;
        let t0 = Instant::now();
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
        let t1 = Instant::now();
        self.stats.forces_s += (t1 - t0).as_secs_f64();
        let topo_changed = self.layout.update_for(t, !par.direct);
        let pieces = Pieces {
            cone_below: par.cone * par.l_th,
            ..Pieces::default()
        };
        if par.direct {
            // G, and the positions by unknown triple.
            self.mat.fill_g(&self.layout, t, p);
        }
        let lay = &self.layout;
        let pos = t.mesh.positions();
        let dof_pos = &self.mat.dof_pos;
        // The clusters of D (one partition for the step's every trial): the
        // vertices joined by edges shorter than merge · ℓ_th.
        let short = |k: usize| {
            let [a, b] = lay.edge_ends[k];
            let d = if par.direct {
                dof_pos[b as usize] - dof_pos[a as usize]
            } else {
                pos[lay.vertices[b as usize].idx()] - pos[lay.vertices[a as usize].idx()]
            };
            d.norm() < par.merge * par.l_th
        };
        woodbury::cluster_roots(lay.vertices.len(), &lay.edge_ends, short, &mut self.roots);
        if par.direct {
            self.direct
                .assemble(&self.layout, &self.mat, t, p, pieces, &self.roots);
            self.stats.largest_cluster =
                self.stats.largest_cluster.max(self.direct.largest_cluster);
        } else {
            self.mat.fill(&self.layout, t, p, pieces);
        }
        let lay = &self.layout;
        self.rhs.clear();
        for &v in &lay.vertices {
            let f = self.forces[v.idx()];
            self.rhs.extend_from_slice(&[f.x, f.y, f.z]);
        }
        let pos = t.mesh.positions();
        self.old_pos.clear();
        self.old_pos.extend_from_slice(pos);
        if par.direct {
            // The start's vector areas: the force evaluation's.
            self.old_area.clear();
            self.old_area
                .extend(lay.faces.iter().map(|&f| mech.face_vec_area_of(f, None)));
        } else {
            face_areas(lay, pos, &mut self.centres, &mut self.old_area);
        }
        self.stats.assembly_s += t1.elapsed().as_secs_f64();
        let mut dt = if ctl.dt > 0.0 { ctl.dt } else { dt0 };
        dt = dt.clamp(par.dt_min, par.dt_max);
        let mut first = true;
        let mut attempts = 0u32;
        let cg_before = self.stats.cg_iterations;
        loop {
            attempts += 1;
            let shift = 1.0 / dt;
            let outcome = self.trial(t, mech, p, ctl, dt, shift, first && topo_changed);
            first = false;
            match outcome {
                Ok(rho) if rho <= 1.0 => {
                    // Accepted.
                    let tc = Instant::now();
                    self.collect_candidates(t);
                    // The CG variant's warm start (the direct step has none).
                    ctl.warm.clear();
                    if !par.direct {
                        ctl.warm.resize(t.mesh.vertex_capacity(), [0.0; 3]);
                        for (i, &v) in self.layout.vertices.iter().enumerate() {
                            ctl.warm[v.idx()] =
                                [self.x[3 * i], self.x[3 * i + 1], self.x[3 * i + 2]];
                        }
                    }
                    let next = controller::after_accept(dt, rho, ctl.prev_rho);
                    ctl.dt = next.clamp(par.dt_min, par.dt_max);
                    ctl.prev_rho = rho.max(1e-4);
                    ctl.last_dt = dt;
                    t.time += dt;
                    self.stats.steps += 1;
                    ctl.counts.steps += 1;
                    ctl.counts.cg_iterations += self.stats.cg_iterations - cg_before;
                    self.stats.checks_s += tc.elapsed().as_secs_f64();
                    return Ok((terms, dt));
                }
                Ok(rho) => {
                    self.stats.rejected_error += 1;
                    ctl.counts.rejected_error += 1;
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
                    ctl.counts.rejected_failure += 1;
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

    /// One trial step of length `dt`: solve, move, check. Returns `ρ`.
    #[allow(clippy::too_many_arguments)]
    fn trial(
        &mut self,
        t: &mut Tissue,
        mech: &mut Mechanics,
        p: &EnergyParams,
        ctl: &ControllerState,
        dt: f64,
        shift: f64,
        topo_changed: bool,
    ) -> Result<f64, Failure> {
        let par = self.params;
        if par.direct {
            // Δr = (I/dt + M)⁻¹ F with M the whole step matrix.
            let tp = Instant::now();
            self.direct
                .factor(&self.layout, shift)
                .map_err(Failure::Hard)?;
            let ts = Instant::now();
            self.stats.precond_s += (ts - tp).as_secs_f64();
            let n = self.layout.n_unknowns();
            self.x.clear();
            self.x.resize(n, 0.0);
            let it = self
                .direct
                .apply(&self.layout, &self.mat, &self.rhs, &mut self.x)
                .map_err(Failure::Hard)?;
            self.stats.cg_iterations += it as u64;
            self.stats.solve_s += ts.elapsed().as_secs_f64();
            return self.finish_trial(t, mech, p, dt);
        }
        let times = self
            .pre
            .build(&self.layout, &self.mat, shift, &self.roots, topo_changed)
            .map_err(|e| Failure::Hard(e.0))?;
        self.stats.precond_s += times[0];
        self.stats.symbolic_s += times[1];
        self.stats.factor_s += times[2];
        self.stats.analyses = self.pre.analyses;
        self.stats.largest_cluster = self.stats.largest_cluster.max(self.pre.largest_cluster);
        let ts = Instant::now();
        let lay = &self.layout;
        let n = lay.n_unknowns();
        self.x.clear();
        self.x.resize(n, 0.0);
        // Warm start: the last displacement scaled by the ratio of the steps.
        if ctl.last_dt > 0.0 && !ctl.warm.is_empty() {
            let s = dt / ctl.last_dt;
            for (i, &v) in lay.vertices.iter().enumerate() {
                if let Some(w) = ctl.warm.get(v.idx()) {
                    for r in 0..3 {
                        self.x[3 * i + r] = s * w[r];
                    }
                }
            }
        }
        let res = self.pcg.solve(
            lay,
            &self.mat,
            &mut self.pre,
            shift,
            &self.rhs,
            &mut self.x,
            par.cg_tol,
            par.max_cg,
        );
        self.stats.cg_iterations += res.iterations as u64;
        self.stats.solve_s += ts.elapsed().as_secs_f64();
        if !res.converged {
            return Err(Failure::Hard(format!(
                "PCG did not converge in {} iterations (relative residual {:.2e})",
                res.iterations, res.relative_residual
            )));
        }
        self.finish_trial(t, mech, p, dt)
    }

    /// The rest of a trial once `x` holds `Δr`: the error estimate, the move
    /// and the checks of what cannot be repaired. Returns `ρ`.
    fn finish_trial(
        &mut self,
        t: &mut Tissue,
        mech: &mut Mechanics,
        p: &EnergyParams,
        dt: f64,
    ) -> Result<f64, Failure> {
        let par = self.params;
        let tc = Instant::now();
        let lay = &self.layout;
        if let Some(i) = self.x.iter().position(|x| !x.is_finite()) {
            return Err(Failure::Hard(format!(
                "non-finite displacement of {}",
                lay.vertices[i / 3]
            )));
        }
        // Error estimate e = ½ M⁻¹ (F − Δr/dt) (= ½ M⁻¹ H̃ Δr); in direct
        // mode after the move, from the forces there.
        let mut diff = std::mem::take(&mut self.diff);
        let mut err: f64 = 0.0;
        if !par.direct {
            diff.clear();
            diff.extend(
                self.rhs
                    .iter()
                    .zip(&self.x)
                    .map(|(f, x)| 0.5 * (f - x / dt)),
            );
            err = self.estimate(&diff).map_err(Failure::Hard)?;
        }
        let lay = &self.layout;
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
                self.stats.checks_s += tc.elapsed().as_secs_f64();
                return Err(Failure::Hard(format!(
                    "the edge {va}–{vb} would reverse from length {:.3e} and end {:.3e} long (≥ l_th)",
                    d_old.norm(),
                    d_new.norm()
                )));
            }
        }
        // The faces' vector areas and the cells' volumes at the end: from the
        // direct step's evaluation there, which computes them anyway; else as
        // the energy does (fans about the face centres, volumes about the
        // vertex mean).
        let pos = t.mesh.positions();
        if par.direct {
            self.end_forces
                .resize(t.mesh.vertex_capacity(), Vec3::zeros());
            mech.forces_into(t, p, &mut self.end_forces, &mut self.end_buf);
            self.new_area.clear();
            self.new_area.extend(
                lay.faces
                    .iter()
                    .map(|&f| mech.face_vec_area_of(f, Some(&self.end_buf))),
            );
        } else {
            face_areas(lay, pos, &mut self.centres, &mut self.new_area);
        }
        // A face whose vector area reversed; faces that were already tiny
        // (below (2 ℓ_th)²: shrinking triangles, fresh faces) are the
        // rearrangements' business, as in the explicit loop.
        // With `allow_needle_flips`, also thin ones (a width 2|a|/L_max below
        // 2 ℓ_th at the start: a needle whose short edges cannot transform,
        // e.g. a triangle with one short edge, flips through zero width and
        // back), as in the explicit loop, which checks no face.
        let small = (2.0 * par.l_th).powi(2);
        let old_pos = &self.mat.dof_pos;
        for f in 0..lay.faces.len() {
            let area = self.old_area[f].norm();
            if self.new_area[f].dot(&self.old_area[f]) <= 0.0
                && area > small
                && !(par.allow_needle_flips && is_thin(old_pos, lay.face(f), area, par.l_th))
            {
                self.stats.checks_s += tc.elapsed().as_secs_f64();
                return Err(Failure::Hard(format!("{:?} would invert", lay.faces[f])));
            }
        }
        let mut o = Vec3::zeros();
        if !par.direct {
            for &v in &lay.vertices {
                o += pos[v.idx()];
            }
            o /= lay.vertices.len().max(1) as f64;
        }
        for c in 0..lay.cells.len() {
            let vol = if par.direct {
                self.end_buf.volume[lay.cells[c].idx()]
            } else {
                let mut vol = 0.0;
                for k in lay.cell_ptr[c] as usize..lay.cell_ptr[c + 1] as usize {
                    let f = lay.cell_face[k] as usize;
                    vol += lay.cell_sign[k] * (self.centres[f] - o).dot(&self.new_area[f]);
                }
                vol / 3.0
            };
            if !(vol > 0.0) {
                self.stats.checks_s += tc.elapsed().as_secs_f64();
                return Err(Failure::Hard(format!(
                    "{} would get volume {vol:.3e}",
                    lay.cells[c]
                )));
            }
        }
        if par.direct {
            // e = ½ M⁻¹ (F(r + Δr) − F(r)): the filtered difference of the
            // explicit Euler step to the trapezoidal one, which sees the
            // couplings M leaves out.
            diff.clear();
            for &v in &lay.vertices {
                let d = 0.5 * (self.end_forces[v.idx()] - self.forces[v.idx()]);
                diff.extend_from_slice(&[d.x, d.y, d.z]);
            }
            if let Some(i) = diff.iter().position(|x| !x.is_finite()) {
                self.diff = diff;
                self.stats.checks_s += tc.elapsed().as_secs_f64();
                return Err(Failure::Hard(format!(
                    "non-finite force on {} after the step",
                    lay.vertices[i / 3]
                )));
            }
            let e = self.estimate(&diff);
            self.diff = diff;
            err = e.map_err(Failure::Hard)?;
            self.stats.checks_s += tc.elapsed().as_secs_f64();
            self.last_error = err;
            return Ok(err / par.error_tol);
        }
        self.diff = diff;
        self.stats.checks_s += tc.elapsed().as_secs_f64();
        self.last_error = err;
        Ok(err / par.error_tol)
    }

    /// The norm ([`ErrorNorm`]) over the vertices of `A⁻¹ d`.
    fn estimate(&mut self, d: &[f64]) -> Result<f64, String> {
        let n = d.len();
        self.est.clear();
        self.est.resize(n, 0.0);
        if self.params.direct {
            let it = self
                .direct
                .apply(&self.layout, &self.mat, d, &mut self.est)?;
            self.stats.cg_iterations += it as u64;
        } else {
            self.pre.apply(&self.layout, &self.mat, d, &mut self.est);
        }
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

/// Face centres and vector areas (fan about the vertex mean) by layout face.
fn face_areas(lay: &Layout, pos: &[Vec3], centres: &mut Vec<Vec3>, areas: &mut Vec<Vec3>) {
    centres.clear();
    areas.clear();
    for f in 0..lay.faces.len() {
        let (c, a) = face_area(lay, pos, f);
        centres.push(c);
        areas.push(a);
    }
}

/// The centre (vertex mean) and vector area (fan about it) of layout face `f`.
fn face_area(lay: &Layout, pos: &[Vec3], f: usize) -> (Vec3, Vec3) {
    let d = lay.face(f);
    let n = d.len();
    let at = |k: usize| pos[lay.vertices[d[k] as usize].idx()];
    let mut c = Vec3::zeros();
    for k in 0..n {
        c += at(k);
    }
    c /= n as f64;
    let mut a = Vec3::zeros();
    for k in 0..n {
        let kn = if k + 1 == n { 0 } else { k + 1 };
        a += (at(k) - c).cross(&(at(kn) - c));
    }
    (c, 0.5 * a)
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
    2.0 * area < 2.0 * l_th * longest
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
