//! Semi-implicit solver candidates against each other on one tissue: sizes
//! and times per step of each linear solver (`benches/solver.rs`), and the
//! cost of the error-controlled step against an explicit step
//! (`bench-solver --woodbury`, `examples/semi_implicit_cost.rs`).

use super::scaling::explicit_ms;
use crate::energy::{EnergyParams, Mechanics};
use crate::integrate::{semi_implicit, ImplicitError, LinearSolver, SemiImplicit};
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

/// The cost of the error-controlled step on one tissue (see
/// [`bench_semi_implicit`]); times in ms
/// per step.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BenchRow {
    pub cells: usize,
    /// [`semi_implicit::Params::direct`].
    pub direct: bool,
    /// The mean step taken.
    pub dt: f64,
    pub unknowns: usize,
    /// Stored 3×3 blocks of `B` times 9 (lower triangle with the diagonal);
    /// for the direct step, the stored values of `D`'s cluster blocks.
    pub nnz_b: usize,
    pub nnz_g: usize,
    /// `S`'s lower triangle with the diagonal.
    pub nnz_s: usize,
    /// Its Cholesky factor (0 for the direct step, which solves `S` by CG).
    pub nnz_l_s: usize,
    pub largest_cluster: usize,
    pub steps: u64,
    pub rejected: u64,
    pub cg_per_step: f64,
    pub forces_ms: f64,
    pub assembly_ms: f64,
    /// `D⁻¹` blocks and `S` values.
    pub precond_ms: f64,
    pub factor_ms: f64,
    pub solve_ms: f64,
    pub checks_ms: f64,
    pub step_ms: f64,
    pub explicit_step_ms: f64,
    /// `step_ms / explicit_step_ms`.
    pub force_evaluations_per_step: f64,
}

/// Run `steps` steps of the default semi-implicit step (error-controlled,
/// `dt_max = dt`) on a copy of `t` after `warmup` steps, single threaded, and
/// report sizes, the mean step taken and the cost per step against an
/// explicit step.
pub fn bench_semi_implicit(
    t: &Tissue,
    p: &EnergyParams,
    params: semi_implicit::Params,
    warmup: usize,
    steps: usize,
) -> Result<BenchRow, ImplicitError> {
    let dt = params.dt_max;
    let mut tt = t.clone();
    let mut mech = Mechanics::new();
    let mut st = semi_implicit::Stepper::new(params);
    let mut ctl = semi_implicit::ControllerState::default();
    for _ in 0..warmup {
        st.step(&mut tt, &mut mech, p, &mut ctl, dt)?;
    }
    let s0 = *st.stats();
    // The step's CPU time on this thread, as the explicit step's below.
    let t0 = super::scaling::thread_clock();
    let time0 = tt.time;
    for _ in 0..steps.max(1) {
        st.step(&mut tt, &mut mech, p, &mut ctl, dt)?;
    }
    let mean_dt = (tt.time - time0) / steps.max(1) as f64;
    let wall = (super::scaling::thread_clock() - t0) * 1e3;
    let s = *st.stats();
    let n = (s.steps - s0.steps).max(1) as f64;
    let per = |a: f64, b: f64| (a - b) * 1e3 / n;
    // One explicit step (a force evaluation and the move) on the same tissue.
    let explicit_ms = explicit_ms(&tt, p, false, 50)?;
    let step_ms = wall / n;
    // The direct step assembles D's cluster blocks only and solves S by CG
    // (no factor).
    let (nnz_b, nnz_s, nnz_l_s) = if params.direct {
        (st.direct().nnz_d(), st.direct().nnz_s(), 0)
    } else {
        let pre = st.preconditioner();
        (9 * st.layout().n_blocks(), pre.nnz_s(), pre.nnz_l())
    };
    Ok(BenchRow {
        cells: tt.mesh.n_cells(),
        direct: params.direct,
        dt: mean_dt,
        unknowns: st.layout().n_unknowns(),
        nnz_b,
        nnz_g: st.layout().nnz_g(),
        nnz_s,
        nnz_l_s,
        largest_cluster: s.largest_cluster,
        steps: s.steps - s0.steps,
        rejected: (s.rejected_error + s.rejected_failure)
            - (s0.rejected_error + s0.rejected_failure),
        cg_per_step: (s.cg_iterations - s0.cg_iterations) as f64 / n,
        forces_ms: per(s.forces_s, s0.forces_s),
        assembly_ms: per(s.assembly_s, s0.assembly_s),
        precond_ms: per(s.precond_s, s0.precond_s),
        factor_ms: per(s.factor_s + s.symbolic_s, s0.factor_s + s0.symbolic_s),
        solve_ms: per(s.solve_s, s0.solve_s),
        checks_ms: per(s.checks_s, s0.checks_s),
        step_ms,
        explicit_step_ms: explicit_ms,
        force_evaluations_per_step: step_ms / explicit_ms,
    })
}

/// The rows of `bench-solver --woodbury` (thread count, row, peak memory in
/// MB) as CSV.
pub fn semi_implicit_csv(rows: &[(usize, BenchRow, f64)]) -> String {
    use std::fmt::Write as _;
    let mut s = String::from("cells,threads,variant,mean_dt,unknowns,nnz_b,nnz_g,nnz_s,nnz_l_s,largest_cluster,steps,rejected,cg_per_step,forces_ms,assembly_ms,precond_ms,factor_ms,solve_ms,checks_ms,step_ms,explicit_step_ms,explicit_steps_per_step,peak_rss_mb\n");
    for (th, r, mb) in rows {
        let _ = writeln!(
            s,
            "{},{th},{},{:.4e},{},{},{},{},{},{},{},{},{:.2},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.4},{:.2},{mb:.0}",
            r.cells,
            if r.direct { "direct" } else { "cg" },
            r.dt,
            r.unknowns,
            r.nnz_b,
            r.nnz_g,
            r.nnz_s,
            r.nnz_l_s,
            r.largest_cluster,
            r.steps,
            r.rejected,
            r.cg_per_step,
            r.forces_ms,
            r.assembly_ms,
            r.precond_ms,
            r.factor_ms,
            r.solve_ms,
            r.checks_ms,
            r.step_ms,
            r.explicit_step_ms,
            r.force_evaluations_per_step
        );
    }
    s
}
