//! Semi-implicit solver candidates against each other on one tissue: sizes
//! and times per step of each linear solver (`benches/solver.rs`).

use super::scaling::explicit_ms;
use crate::energy::{EnergyParams, Mechanics};
use crate::integrate::{ImplicitError, LinearSolver, SemiImplicit};
use crate::tissue::Tissue;
use std::time::Instant;

/// The solvers compared by [`bench_solver`], at relative residual `tol`.
pub fn solver_candidates(tol: f64) -> Vec<LinearSolver> {
    vec![
        LinearSolver::Direct,
        LinearSolver::FrozenPcg {
            refactor_every: 10,
            tol,
            max_iter: 30,
        },
        LinearSolver::FrozenPcg {
            refactor_every: 50,
            tol,
            max_iter: 30,
        },
        LinearSolver::BlockJacobiPcg {
            tol,
            max_iter: 5000,
        },
        LinearSolver::Lagged { refactor_every: 10 },
        LinearSolver::Lagged { refactor_every: 50 },
    ]
}

/// One row of a solver comparison: sizes, and times per step in milliseconds
/// (the symbolic analysis in total, as it is done once per topology).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SolverBenchRow {
    pub solver: String,
    pub dt: f64,
    pub cells: usize,
    pub unknowns: usize,
    /// Stored nonzeros of `A` (lower triangle).
    pub nnz_a: usize,
    /// Stored values of the Cholesky factor (0 if never factorized).
    pub nnz_l: usize,
    /// Steps completed.
    pub steps: usize,
    /// Why the run stopped early, if it did.
    pub error: Option<String>,
    pub factorizations: u64,
    pub cg_iterations_per_step: f64,
    /// Forces and matrix assembly (local Hessians, projection, scatter).
    pub assembly_ms: f64,
    pub symbolic_ms_total: f64,
    pub numeric_ms: f64,
    /// Triangular solves (direct, or as preconditioner).
    pub solve_ms: f64,
    /// CG loops, including their preconditioner solves.
    pub cg_ms: f64,
    /// Wall time of a whole step.
    pub step_ms: f64,
    /// Wall time of one explicit Euler step on the same tissue.
    pub explicit_step_ms: f64,
    /// `step_ms / explicit_step_ms`: explicit steps one semi-implicit step costs.
    pub explicit_steps_per_step: f64,
}

/// Run `steps` semi-implicit steps of `dt` (no event limits) on a copy of `t`
/// with `solver`, single-threaded, and report sizes and timings (per
/// completed step; a failed step ends the run and is reported in `error`);
/// `explicit_ms` is the explicit step time to compare with (see
/// [`explicit_ms`]).
pub fn bench_solver(
    t: &Tissue,
    p: &EnergyParams,
    solver: LinearSolver,
    dt: f64,
    steps: usize,
    explicit_ms: f64,
) -> Result<SolverBenchRow, ImplicitError> {
    let mut t = t.clone();
    let mut mech = Mechanics::new();
    let mut st = SemiImplicit::new(solver);
    st.limits = None;
    let t0 = Instant::now();
    let mut error = None;
    let mut done = 0;
    for _ in 0..steps.max(1) {
        if let Err(e) = st.step(&mut t, &mut mech, p, dt) {
            error = Some(e.to_string());
            break;
        }
        done += 1;
    }
    let steps = done.max(1);
    let wall = t0.elapsed().as_secs_f64() * 1e3;
    let s = st.stats();
    let per = |x: f64| x * 1e3 / steps as f64;
    let step_ms = wall / steps as f64;
    Ok(SolverBenchRow {
        solver: solver.to_string(),
        dt,
        cells: t.mesh.n_cells(),
        unknowns: st.hessian().n_unknowns(),
        nnz_a: st.hessian().nnz_lower(),
        nnz_l: st.factor_nnz(),
        steps: done,
        error,
        factorizations: s.factorizations,
        cg_iterations_per_step: s.cg_iterations as f64 / steps as f64,
        assembly_ms: per(s.assembly_s),
        symbolic_ms_total: s.symbolic_s * 1e3,
        numeric_ms: per(s.numeric_s),
        solve_ms: per(s.solve_s),
        cg_ms: per(s.cg_s),
        step_ms,
        explicit_step_ms: explicit_ms,
        explicit_steps_per_step: step_ms / explicit_ms,
    })
}

/// Compare every candidate of [`solver_candidates`] at each `dt`.
pub fn bench_solvers(
    t: &Tissue,
    p: &EnergyParams,
    dts: &[f64],
    steps: usize,
    tol: f64,
) -> Result<Vec<SolverBenchRow>, ImplicitError> {
    let explicit_ms = explicit_ms(t, p, false, 20)?;
    let mut rows = Vec::new();
    for &dt in dts {
        for solver in solver_candidates(tol) {
            rows.push(bench_solver(t, p, solver, dt, steps, explicit_ms)?);
        }
    }
    Ok(rows)
}
