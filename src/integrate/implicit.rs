//! Semi-implicit (linearly implicit backward Euler) integration (docs/model.md §3,
//! docs/integrators.md).
//!
//! One step solves
//! ```text
//! (η/dt · I + H̃(r_n)) Δr = F(r_n),    r_{n+1} = r_n + Δr,
//! ```
//! with `H̃` the positive semi-definite approximation of the Hessian from
//! [`crate::energy::hessian`] (edge tensions frozen over the step). The matrix
//! is SPD for every `dt`, so the sparse Cholesky factorization `LLᵀ` exists.
//! For `dt → 0` the step is `Δr = dt F + O(dt²)`: first order, consistent with
//! explicit Euler.
//!
//! # Linear algebra
//!
//! The block pattern is built once per topology; faer's symbolic analysis
//! (AMD ordering, elimination tree, supernodes) is redone only when that
//! pattern changes. [`LinearSolver`] chooses what happens each step:
//! - `Direct`: numeric `LLᵀ` of the current matrix and one solve;
//! - `FrozenPcg`: the last numeric factor (of an older matrix) preconditions
//!   conjugate gradients on the current one; refactorized every
//!   `refactor_every` steps, or when PCG needs more than `max_iter` iterations;
//! - `BlockJacobiPcg`: no factorization; CG preconditioned by the inverses of
//!   the 3×3 diagonal blocks, with products by the assembled block matrix.
//!
//! # Event safety
//!
//! A step is rejected and retried with `dt/2` (up to `max_halvings` times)
//! when it would take an edge that was at least `seen_below` (≥ `l_th`) long
//! more than `edge_margin` below `l_th` or reverse its direction, push a cell volume
//! from below `v_div` above `v_div + volume_margin`, make a volume
//! non-positive, or move a vertex farther than `max_displacement`. The step
//! then actually taken is [`SemiImplicit::last_dt`]; `t.time` advances by it,
//! so the caller sees and handles the event at the next check.

use crate::energy::hessian::{Approximation, Hessian};
use crate::energy::{EnergyParams, EnergyTerms, Mechanics};
use crate::mesh::{CellId, EdgeId, Vec3, VertexId};
use crate::tissue::Tissue;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymmetricOrdering,
};
use faer::{Conj, MatMut, Par, Side};
use std::time::Instant;

/// Why a semi-implicit step could not be taken. Nothing moves on an error.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum ImplicitError {
    #[error("non-finite force on {vertex} at t = {time}")]
    NonFiniteForce { vertex: VertexId, time: f64 },
    #[error("sparse Cholesky failed at t = {time} (dt = {dt}): {reason}")]
    Factorization { time: f64, dt: f64, reason: String },
    #[error("non-finite displacement of {vertex} at t = {time} (dt = {dt})")]
    NonFiniteSolution {
        vertex: VertexId,
        time: f64,
        dt: f64,
    },
    #[error("step rejected {halvings} times at t = {time} (last dt = {dt}): {reason}")]
    StepTooSmall {
        time: f64,
        dt: f64,
        halvings: u32,
        reason: String,
    },
}

/// How the linear system of each step is solved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LinearSolver {
    /// Numeric factorization and a direct solve every step.
    Direct,
    /// PCG preconditioned by a factorization kept over several steps.
    FrozenPcg {
        refactor_every: u32,
        tol: f64,
        max_iter: u32,
    },
    /// PCG preconditioned by the 3×3 diagonal blocks.
    BlockJacobiPcg { tol: f64, max_iter: u32 },
    /// A lagged matrix (W-method): `H̃` is assembled and factorized every
    /// `refactor_every` steps (and whenever `dt` or the topology changes); the
    /// steps between only evaluate forces and solve with the stored factor.
    /// Still first-order consistent (any bounded matrix is) and SPD.
    Lagged { refactor_every: u32 },
}

/// Limits that keep a large step from jumping over an event.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventLimits {
    /// Rearrangement threshold `l_th`.
    pub l_th: f64,
    /// Edges shorter than this at the start of a step are not limited: the
    /// caller examines them after the step anyway (the run loop's
    /// rearrangement candidates are the edges shorter than `2 l_th` at the
    /// start of the step). At least `l_th`.
    pub seen_below: f64,
    /// How far below `l_th` an edge may land in one step from above it.
    pub edge_margin: f64,
    /// Division volume.
    pub v_div: f64,
    /// How far above `v_div` a volume may land in one step from below it.
    pub volume_margin: f64,
    /// Largest displacement of one vertex in one step.
    pub max_displacement: f64,
    /// Reject a step that raises the energy (at the frozen tensions and
    /// preferred volumes of the step, the exact flow never does).
    pub monotone: bool,
    /// Retries with `dt/2` before giving up.
    pub max_halvings: u32,
}

impl Default for EventLimits {
    fn default() -> Self {
        Self {
            l_th: crate::rewrite::transitions::DEFAULT_L_TH,
            seen_below: crate::rewrite::transitions::DEFAULT_L_TH,
            edge_margin: 0.005,
            v_div: 2.0,
            volume_margin: 0.01,
            max_displacement: 0.05,
            monotone: true,
            max_halvings: 30,
        }
    }
}

/// Counters and accumulated timings (seconds).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct SolverStats {
    /// Accepted steps.
    pub steps: u64,
    /// Rejected trial steps (each retried with `dt/2`).
    pub rejections: u64,
    /// Rejections by cause: a vertex moving more than `max_displacement`,
    /// an edge crossing `l_th` (or reversing), a volume crossing `v_div` or
    /// turning non-positive, the energy rising.
    pub rejected_displacement: u64,
    pub rejected_edge: u64,
    pub rejected_volume: u64,
    pub rejected_energy: u64,
    /// Symbolic analyses (once per topology).
    pub analyses: u64,
    /// Numeric factorizations.
    pub factorizations: u64,
    /// Triangular solves (direct, or as a preconditioner).
    pub solves: u64,
    /// CG iterations.
    pub cg_iterations: u64,
    pub assembly_s: f64,
    pub symbolic_s: f64,
    pub numeric_s: f64,
    pub solve_s: f64,
    /// Whole CG loops (including their preconditioner solves).
    pub cg_s: f64,
}

/// Semi-implicit stepper with its reusable matrix, factorization and buffers.
pub struct SemiImplicit {
    /// The linear solver used each step.
    pub solver: LinearSolver,
    /// Event limits; `None` takes every step whole.
    pub limits: Option<EventLimits>,
    /// Parallelism of faer's factorization and solve.
    pub par: Par,
    hess: Hessian,
    symbolic: Option<SymbolicCholesky<usize>>,
    symbolic_key: Option<[u64; 5]>,
    l_values: Vec<f64>,
    /// `1/dt` of the matrix in `l_values` (`None` when it is not usable).
    factor_shift: Option<f64>,
    since_factor: u32,
    since_assembly: u32,
    mem: MemBuffer,
    forces: Vec<Vec3>,
    rhs: Vec<f64>,
    x: Vec<f64>,
    cg: [Vec<f64>; 4],
    old_pos: Vec<Vec3>,
    new_pos: Vec<Vec3>,
    old_len: Vec<f64>,
    old_vol: Vec<f64>,
    stats: SolverStats,
    last_dt: f64,
}

impl std::fmt::Debug for SemiImplicit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SemiImplicit")
            .field("solver", &self.solver)
            .field("limits", &self.limits)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl Default for SemiImplicit {
    fn default() -> Self {
        Self::new(LinearSolver::Direct)
    }
}

impl SemiImplicit {
    pub fn new(solver: LinearSolver) -> Self {
        Self {
            solver,
            limits: Some(EventLimits::default()),
            par: Par::Seq,
            hess: Hessian::new(),
            symbolic: None,
            symbolic_key: None,
            l_values: Vec::new(),
            factor_shift: None,
            since_factor: 0,
            since_assembly: 0,
            mem: MemBuffer::new(StackReq::EMPTY),
            forces: Vec::new(),
            rhs: Vec::new(),
            x: Vec::new(),
            cg: Default::default(),
            old_pos: Vec::new(),
            new_pos: Vec::new(),
            old_len: Vec::new(),
            old_vol: Vec::new(),
            stats: SolverStats::default(),
            last_dt: 0.0,
        }
    }

    /// Counters and timings since construction.
    pub fn stats(&self) -> &SolverStats {
        &self.stats
    }

    /// The length of the last accepted step (≤ the `dt` asked for).
    pub fn last_dt(&self) -> f64 {
        self.last_dt
    }

    /// The forces at the start of the last step (by vertex slot).
    pub fn forces(&self) -> &[Vec3] {
        &self.forces
    }

    /// The assembled matrix of the last step (without the `1/dt` shift).
    pub fn hessian(&self) -> &Hessian {
        &self.hess
    }

    /// Stored nonzeros of the Cholesky factor (0 before the first analysis).
    pub fn factor_nnz(&self) -> usize {
        self.symbolic.as_ref().map_or(0, |s| s.len_val())
    }

    /// One step of at most `dt` (friction `η = 1`). Returns the energy at the
    /// start of the step; `t.time` advances by [`Self::last_dt`]. Afterwards
    /// `mech` holds the evaluation (volumes, edge lengths, face areas) at the
    /// start of the step, as after an explicit step. On an error nothing moves.
    pub fn step(
        &mut self,
        t: &mut Tissue,
        mech: &mut Mechanics,
        p: &EnergyParams,
        dt: f64,
    ) -> Result<EnergyTerms, ImplicitError> {
        let t0 = Instant::now();
        self.forces.resize(t.mesh.vertex_capacity(), Vec3::zeros());
        let lag = match self.solver {
            LinearSolver::Lagged { refactor_every } => Some(refactor_every),
            _ => None,
        };
        mech.prepare(t, p);
        let reuse = lag.is_some_and(|k| {
            self.since_assembly < k
                && self.factor_shift.is_some()
                && self.hess.pattern_key() == Some(self.hess.key_for(t, mech))
        });
        let terms = if reuse {
            mech.forces(t, p, &mut self.forces)
        } else {
            self.since_assembly = 0;
            if lag.is_some() {
                // The stored factor is of the previous matrix.
                self.factor_shift = None;
            }
            self.hess
                .assemble(t, mech, p, Approximation::Projected, &mut self.forces)
        };
        self.since_assembly += 1;
        self.stats.assembly_s += t0.elapsed().as_secs_f64();
        if let Some(bad) = self.forces.iter().enumerate().position(|(i, f)| {
            self.hess.dof(VertexId::from_idx(i)).is_some()
                && !(f.x.is_finite() && f.y.is_finite() && f.z.is_finite())
        }) {
            return Err(ImplicitError::NonFiniteForce {
                vertex: VertexId::from_idx(bad),
                time: t.time,
            });
        }
        // Block Jacobi keeps no factor: no analysis, no factor storage.
        let factored = !matches!(self.solver, LinearSolver::BlockJacobiPcg { .. });
        if factored && self.symbolic_key != self.hess.pattern_key() {
            let t1 = Instant::now();
            let sym = factorize_symbolic_cholesky(
                self.hess.lower_pattern(),
                Side::Lower,
                SymmetricOrdering::Amd,
                CholeskySymbolicParams::default(),
            )
            .map_err(|e| ImplicitError::Factorization {
                time: t.time,
                dt,
                reason: format!("symbolic analysis: {e:?}"),
            })?;
            self.l_values.clear();
            self.l_values.resize(sym.len_val(), 0.0);
            let req = StackReq::any_of(&[
                sym.factorize_numeric_llt_scratch::<f64>(self.par, Default::default()),
                sym.solve_in_place_scratch::<f64>(1, self.par),
            ]);
            self.mem = MemBuffer::new(req);
            self.symbolic = Some(sym);
            self.symbolic_key = self.hess.pattern_key();
            self.factor_shift = None;
            self.stats.analyses += 1;
            self.stats.symbolic_s += t1.elapsed().as_secs_f64();
        }
        let n = self.hess.n_unknowns();
        self.rhs.resize(n, 0.0);
        for (i, v) in self.hess.vertices().iter().enumerate() {
            let f = self.forces[v.idx()];
            self.rhs[3 * i..3 * i + 3].copy_from_slice(&[f.x, f.y, f.z]);
        }
        self.save_state(t, mech);
        let limits = self.limits;
        let mut h = dt;
        let mut halvings = 0;
        loop {
            self.solve(t.time, 1.0 / h)?;
            for (i, v) in self.hess.vertices().iter().enumerate() {
                let x = &self.x[3 * i..3 * i + 3];
                if !(x[0].is_finite() && x[1].is_finite() && x[2].is_finite()) {
                    return Err(ImplicitError::NonFiniteSolution {
                        vertex: *v,
                        time: t.time,
                        dt: h,
                    });
                }
            }
            let pos = t.mesh.positions_mut();
            for (i, v) in self.hess.vertices().iter().enumerate() {
                let x = &self.x[3 * i..3 * i + 3];
                pos[v.idx()] = self.old_pos[v.idx()] + Vec3::new(x[0], x[1], x[2]);
            }
            let Some(lim) = limits else { break };
            let w_new = mech.energy(t, p).total();
            let w_old = terms.total();
            let rose = lim.monotone && w_new > w_old + 1e-12 * w_old.abs();
            let verdict = if rose {
                Some((
                    Cause::Energy,
                    format!("the energy would rise from {w_old} to {w_new}"),
                ))
            } else {
                self.violation(t, mech, &lim)
            };
            match verdict {
                None => break,
                Some((cause, reason)) => {
                    self.stats.rejections += 1;
                    *match cause {
                        Cause::Displacement => &mut self.stats.rejected_displacement,
                        Cause::Edge => &mut self.stats.rejected_edge,
                        Cause::Volume => &mut self.stats.rejected_volume,
                        Cause::Energy => &mut self.stats.rejected_energy,
                    } += 1;
                    t.mesh.positions_mut().copy_from_slice(&self.old_pos);
                    if halvings == lim.max_halvings {
                        mech.energy(t, p);
                        return Err(ImplicitError::StepTooSmall {
                            time: t.time,
                            dt: h,
                            halvings,
                            reason,
                        });
                    }
                    halvings += 1;
                    h *= 0.5;
                }
            }
        }
        if limits.is_some() {
            // The checks evaluated `mech` at the new positions; give it back the
            // evaluation at the start of the step, as an explicit step leaves it
            // (the run loop judges shrinking edges and faces, and the volumes of
            // the step, from it).
            self.new_pos.clear();
            self.new_pos.extend_from_slice(t.mesh.positions());
            t.mesh.positions_mut().copy_from_slice(&self.old_pos);
            mech.energy(t, p);
            t.mesh.positions_mut().copy_from_slice(&self.new_pos);
        }
        t.time += h;
        self.last_dt = h;
        self.stats.steps += 1;
        Ok(terms)
    }

    fn save_state(&mut self, t: &Tissue, mech: &Mechanics) {
        self.old_pos.clear();
        self.old_pos.extend_from_slice(t.mesh.positions());
        self.old_len.clear();
        self.old_len.resize(t.mesh.edge_capacity(), 0.0);
        for e in t.mesh.edges() {
            self.old_len[e.idx()] = t.mesh.edge_length(e);
        }
        self.old_vol.clear();
        self.old_vol.extend_from_slice(mech.cell_volumes());
    }

    /// Why the trial positions in `t` (volumes in `mech`) must be rejected.
    fn violation(
        &self,
        t: &Tissue,
        mech: &Mechanics,
        lim: &EventLimits,
    ) -> Option<(Cause, String)> {
        let m = &t.mesh;
        let pos = m.positions();
        for v in self.hess.vertices() {
            let d = (pos[v.idx()] - self.old_pos[v.idx()]).norm();
            if d > lim.max_displacement {
                return Some((
                    Cause::Displacement,
                    format!("{v} would move {d:.3e} > {:.3e}", lim.max_displacement),
                ));
            }
        }
        for e in m.edges() {
            let ed = m.edge(e);
            let l0 = self.old_len[e.idx()];
            if l0 < lim.l_th.max(lim.seen_below) {
                continue;
            }
            let d_new = pos[ed.head.idx()] - pos[ed.tail.idx()];
            let d_old = self.old_pos[ed.head.idx()] - self.old_pos[ed.tail.idx()];
            let l1 = d_new.norm();
            if l1 < lim.l_th - lim.edge_margin || d_new.dot(&d_old) <= 0.0 {
                return Some((Cause::Edge, edge_reason(e, l0, l1, lim.l_th)));
            }
        }
        let vol = mech.cell_volumes();
        for c in m.cells() {
            let (v0, v1) = (self.old_vol[c.idx()], vol[c.idx()]);
            if v1 <= 0.0 || (v0 < lim.v_div && v1 > lim.v_div + lim.volume_margin) {
                return Some((Cause::Volume, volume_reason(c, v0, v1)));
            }
        }
        None
    }

    /// Solve `(shift·I + H̃) x = rhs` into `self.x` with the chosen solver.
    fn solve(&mut self, time: f64, shift: f64) -> Result<(), ImplicitError> {
        let n = self.hess.n_unknowns();
        self.x.resize(n, 0.0);
        match self.solver {
            LinearSolver::Direct => {
                self.factorize(time, shift)?;
                self.x.copy_from_slice(&self.rhs);
                self.apply_factor();
            }
            LinearSolver::FrozenPcg {
                refactor_every,
                tol,
                max_iter,
            } => {
                let stale = self.factor_shift.is_none() || self.since_factor >= refactor_every;
                if stale {
                    self.factorize(time, shift)?;
                }
                if !self.pcg(shift, tol, max_iter, true) && !stale {
                    // The old factor no longer preconditions well: refresh it.
                    self.factorize(time, shift)?;
                    if !self.pcg(shift, tol, max_iter, true) {
                        self.x.copy_from_slice(&self.rhs);
                        self.apply_factor();
                    }
                }
                self.since_factor += 1;
            }
            LinearSolver::BlockJacobiPcg { tol, max_iter } => {
                self.pcg(shift, tol, max_iter, false);
            }
            LinearSolver::Lagged { .. } => {
                if self.factor_shift != Some(shift) {
                    self.factorize(time, shift)?;
                }
                self.x.copy_from_slice(&self.rhs);
                self.apply_factor();
            }
        }
        Ok(())
    }

    fn factorize(&mut self, time: f64, shift: f64) -> Result<(), ImplicitError> {
        let t0 = Instant::now();
        let Some(sym) = self.symbolic.as_ref() else {
            return Err(ImplicitError::Factorization {
                time,
                dt: 1.0 / shift,
                reason: "no symbolic analysis".into(),
            });
        };
        let a = self.hess.lower_csc(shift);
        let res = sym.factorize_numeric_llt(
            &mut self.l_values,
            a,
            Side::Lower,
            LltRegularization::default(),
            self.par,
            MemStack::new(&mut self.mem),
            Default::default(),
        );
        self.stats.numeric_s += t0.elapsed().as_secs_f64();
        self.stats.factorizations += 1;
        if let Err(e) = res {
            self.factor_shift = None;
            return Err(ImplicitError::Factorization {
                time,
                dt: 1.0 / shift,
                reason: format!("{e:?}"),
            });
        }
        self.factor_shift = Some(shift);
        self.since_factor = 0;
        Ok(())
    }

    /// `self.x ← A_factor⁻¹ self.x` with the stored factor.
    fn apply_factor(&mut self) {
        let mut x = std::mem::take(&mut self.x);
        self.apply_factor_to(&mut x);
        self.x = x;
    }

    /// `buf ← A_factor⁻¹ buf` with the stored factor.
    fn apply_factor_to(&mut self, buf: &mut [f64]) {
        let t0 = Instant::now();
        if let Some(sym) = self.symbolic.as_ref() {
            let llt = LltRef::new(sym, &self.l_values);
            let n = buf.len();
            llt.solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(buf, n, 1),
                self.par,
                MemStack::new(&mut self.mem),
            );
        }
        self.stats.solves += 1;
        self.stats.solve_s += t0.elapsed().as_secs_f64();
    }

    /// Preconditioned CG on `(shift·I + H̃) x = rhs` from `x = 0`, to a relative
    /// residual `tol`. Returns whether it converged.
    fn pcg(&mut self, shift: f64, tol: f64, max_iter: u32, with_factor: bool) -> bool {
        let t0 = Instant::now();
        let n = self.hess.n_unknowns();
        for v in self.cg.iter_mut() {
            v.clear();
            v.resize(n, 0.0);
        }
        let [mut r, mut z, mut d, mut q] = std::mem::take(&mut self.cg);
        let nb = n / 3;
        let jac: Vec<nalgebra::Matrix3<f64>> = if with_factor {
            Vec::new()
        } else {
            (0..nb)
                .map(|i| {
                    let b = self.hess.diagonal_block(i) + nalgebra::Matrix3::identity() * shift;
                    b.try_inverse()
                        .unwrap_or_else(|| nalgebra::Matrix3::identity() / shift)
                })
                .collect()
        };
        r.copy_from_slice(&self.rhs);
        self.x.iter_mut().for_each(|x| *x = 0.0);
        let b_norm = dot(&r, &r).sqrt();
        let mut converged = b_norm == 0.0;
        let precond = |this: &mut Self, r: &[f64], z: &mut [f64]| {
            if with_factor {
                z.copy_from_slice(r);
                this.apply_factor_to(z);
            } else {
                for i in 0..nb {
                    let v = jac[i] * Vec3::new(r[3 * i], r[3 * i + 1], r[3 * i + 2]);
                    z[3 * i..3 * i + 3].copy_from_slice(&[v.x, v.y, v.z]);
                }
            }
        };
        if !converged {
            precond(self, &r, &mut z);
            d.copy_from_slice(&z);
            let mut rz = dot(&r, &z);
            for _ in 0..max_iter {
                self.hess.mul_vec(shift, &d, &mut q);
                let alpha = rz / dot(&d, &q);
                for i in 0..n {
                    self.x[i] += alpha * d[i];
                    r[i] -= alpha * q[i];
                }
                self.stats.cg_iterations += 1;
                if dot(&r, &r).sqrt() <= tol * b_norm {
                    converged = true;
                    break;
                }
                precond(self, &r, &mut z);
                let rz_new = dot(&r, &z);
                let beta = rz_new / rz;
                rz = rz_new;
                for i in 0..n {
                    d[i] = z[i] + beta * d[i];
                }
            }
        }
        self.cg = [r, z, d, q];
        self.stats.cg_s += t0.elapsed().as_secs_f64();
        converged
    }
}

/// Why a trial step was rejected.
#[derive(Clone, Copy)]
enum Cause {
    Displacement,
    Edge,
    Volume,
    Energy,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn edge_reason(e: EdgeId, l0: f64, l1: f64, l_th: f64) -> String {
    format!("{e} would go from length {l0:.4e} to {l1:.4e} across l_th = {l_th}")
}

fn volume_reason(c: CellId, v0: f64, v1: f64) -> String {
    format!("{c} would go from volume {v0:.4} to {v1:.4}")
}

impl std::fmt::Display for LinearSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LinearSolver::Direct => write!(f, "direct"),
            LinearSolver::FrozenPcg { refactor_every, .. } => {
                write!(f, "frozen-pcg/{refactor_every}")
            }
            LinearSolver::BlockJacobiPcg { .. } => write!(f, "block-jacobi-pcg"),
            LinearSolver::Lagged { refactor_every } => write!(f, "lagged/{refactor_every}"),
        }
    }
}
