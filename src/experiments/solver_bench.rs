//! The semi-implicit step's cost against the tissue size and the volume
//! stiffness, with `S` solved by CG and by the Cholesky on its kept analysis
//! (`spheroid bench-solver`, `benches/solver.rs`), against an explicit step
//! on the same tissue.
//!
//! # What is timed
//!
//! [`bench_step`] takes `warmup` semi-implicit steps on a copy of the tissue
//! (the error controller finds its step) and then `steps` measured ones,
//! single-threaded, with the stepper's timers (each part of a step) and its
//! counters. Times are the calling thread's CPU time where the kernel reports
//! it ([`thread_clock`]), so other processes on a loaded machine do not
//! inflate them. Peak memory is the process's `VmHWM` (a high-water mark of
//! the whole process: the peak of the largest tissue measured so far, so
//! sizes are measured in ascending order).

use crate::energy::{EnergyParams, Mechanics};
use crate::integrate::{semi_implicit, ImplicitError};
use crate::tissue::Tissue;
use std::fmt::Write as _;

/// Mean time (ms) of an explicit Euler step on a copy of `t` (over `steps`
/// steps, at least one, after one untimed step that prepares), in this
/// thread's CPU time ([`thread_clock`]).
pub fn explicit_ms(t: &Tissue, p: &EnergyParams, steps: usize) -> Result<f64, ImplicitError> {
    let mut t = t.clone();
    let mut mech = Mechanics::new();
    let mut ex = crate::integrate::Explicit::new();
    ex.step(&mut t, &mut mech, p, 1e-7)?;
    let t0 = thread_clock();
    for _ in 0..steps.max(1) {
        ex.step(&mut t, &mut mech, p, 1e-7)?;
    }
    Ok((thread_clock() - t0) * 1e3 / steps.max(1) as f64)
}

/// Seconds of this thread's CPU time (the clock of the semi-implicit
/// step's timers).
pub use crate::integrate::semi_implicit::now as thread_clock;

/// The cost of the semi-implicit step on one tissue ([`bench_step`]): sizes,
/// counters, and times in ms per accepted step.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StepBench {
    /// Cells of the tissue.
    pub cells: usize,
    /// Its volume stiffness `κ_V`.
    pub kappa_v: f64,
    /// `"cg"` or `"cholesky"`.
    pub s_solver: String,
    /// The mean step taken.
    pub mean_dt: f64,
    /// 3 × the vertices.
    pub unknowns: usize,
    /// Stored values of `D`'s cluster blocks.
    pub nnz_d: usize,
    /// Stored values of `G` (the cells' volume gradients).
    pub nnz_g: usize,
    /// `S`'s lower triangle with the diagonal.
    pub nnz_s: usize,
    /// The Cholesky's kept pattern (the two-ring) and its factor (0 for CG).
    pub nnz_p: usize,
    /// Stored values of the Cholesky factor `L_S` (0 for CG).
    pub nnz_l: usize,
    /// Vertices of the largest cluster block of `D`.
    pub largest_cluster: usize,
    /// Accepted steps measured.
    pub steps: u64,
    /// Trial steps rejected (error estimate or failure).
    pub rejected: u64,
    /// Solves with `S` and the CG iterations per solve.
    pub solves: u64,
    /// CG iterations per solve (0 for the Cholesky).
    pub cg_per_solve: f64,
    /// Symbolic analyses and numeric factorizations of `S`.
    pub analyses: u64,
    /// Numeric factorizations of `S`.
    pub factorizations: u64,
    /// The force evaluation at the start of the step.
    pub forces_ms: f64,
    /// The layout and the patterns of `D` and `S`, rebuilt when the
    /// topology or the clusters changed.
    pub topology_ms: f64,
    /// `G`, the clusters and `D`'s values.
    pub assembly_ms: f64,
    /// `D'⁻¹` and `S`'s values.
    pub precond_ms: f64,
    /// Symbolic analysis of `S` (0 while the kept one serves).
    pub symbolic_ms: f64,
    /// Numeric factorization of `S`.
    pub numeric_ms: f64,
    /// The Woodbury solves (CG or the triangular solves).
    pub solve_ms: f64,
    /// The second force evaluation, the checks and the candidates.
    pub checks_ms: f64,
    /// The whole step.
    pub step_ms: f64,
    /// One explicit Euler step on the same tissue.
    pub explicit_step_ms: f64,
    /// `step_ms / explicit_step_ms`.
    pub explicit_steps_per_step: f64,
    /// `VmHWM` after the measurement, MB.
    pub peak_rss_mb: f64,
}

/// Take `warmup` semi-implicit steps with `params` on a copy of `t`, then
/// measure `steps` more (module docs); `kappa_v` is the one of `p`, recorded.
pub fn bench_step(
    t: &Tissue,
    p: &EnergyParams,
    params: semi_implicit::Params,
    warmup: usize,
    steps: usize,
) -> Result<StepBench, ImplicitError> {
    let dt0 = params.dt_max.min(1e-3);
    let mut tt = t.clone();
    let mut mech = Mechanics::new();
    let mut st = semi_implicit::Stepper::new(params);
    let mut ctl = semi_implicit::ControllerState::default();
    for _ in 0..warmup {
        st.step(&mut tt, &mut mech, p, &mut ctl, dt0)?;
    }
    let s0 = *st.stats();
    let c0 = thread_clock();
    let time0 = tt.time;
    for _ in 0..steps.max(1) {
        st.step(&mut tt, &mut mech, p, &mut ctl, dt0)?;
    }
    let cpu_ms = (thread_clock() - c0) * 1e3;
    let s = *st.stats();
    let n = (s.steps - s0.steps).max(1) as f64;
    let per = |a: f64, b: f64| (a - b) * 1e3 / n;
    let explicit_step_ms = explicit_ms(&tt, p, 50)?;
    let solves = s.solves - s0.solves;
    let d = st.direct();
    Ok(StepBench {
        cells: tt.mesh.n_cells(),
        kappa_v: p.kappa_v,
        s_solver: format!("{:?}", params.s_solver).to_lowercase(),
        mean_dt: (tt.time - time0) / n,
        unknowns: st.layout().n_unknowns(),
        nnz_d: d.nnz_d(),
        nnz_g: st.layout().nnz_g(),
        nnz_s: d.nnz_s(),
        nnz_p: d.nnz_p(),
        nnz_l: d.nnz_l(),
        largest_cluster: s.largest_cluster,
        steps: s.steps - s0.steps,
        rejected: (s.rejected_error + s.rejected_failure)
            - (s0.rejected_error + s0.rejected_failure),
        solves,
        cg_per_solve: (s.cg_iterations - s0.cg_iterations) as f64 / solves.max(1) as f64,
        analyses: s.analyses - s0.analyses,
        factorizations: s.factorizations - s0.factorizations,
        forces_ms: per(s.forces_s, s0.forces_s),
        topology_ms: per(s.topology_s, s0.topology_s),
        assembly_ms: per(s.assembly_s, s0.assembly_s),
        precond_ms: per(s.precond_s, s0.precond_s),
        symbolic_ms: per(s.symbolic_s, s0.symbolic_s),
        numeric_ms: per(s.factor_s, s0.factor_s),
        solve_ms: per(s.solve_s, s0.solve_s),
        checks_ms: per(s.checks_s, s0.checks_s),
        step_ms: cpu_ms / n,
        explicit_step_ms,
        explicit_steps_per_step: cpu_ms / n / explicit_step_ms,
        peak_rss_mb: crate::sys::peak_rss_bytes().map_or(f64::NAN, |b| b as f64 / 1e6),
    })
}

/// The CSV columns of [`StepBench`] rows, in order.
pub const CSV_HEADER: &str = "cells,kappa_v,s_solver,mean_dt,unknowns,nnz_d,nnz_g,nnz_s,nnz_p,nnz_l,largest_cluster,steps,rejected,solves,cg_per_solve,analyses,factorizations,forces_ms,topology_ms,assembly_ms,precond_ms,symbolic_ms,numeric_ms,solve_ms,checks_ms,step_ms,explicit_step_ms,explicit_steps_per_step,peak_rss_mb";

/// `bench-solver` rows as CSV.
pub fn csv(rows: &[StepBench]) -> String {
    let mut s = format!("{CSV_HEADER}\n");
    for r in rows {
        let _ = writeln!(
            s,
            "{},{:e},{},{:.4e},{},{},{},{},{},{},{},{},{},{},{:.2},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.5},{:.2},{:.0}",
            r.cells,
            r.kappa_v,
            r.s_solver,
            r.mean_dt,
            r.unknowns,
            r.nnz_d,
            r.nnz_g,
            r.nnz_s,
            r.nnz_p,
            r.nnz_l,
            r.largest_cluster,
            r.steps,
            r.rejected,
            r.solves,
            r.cg_per_solve,
            r.analyses,
            r.factorizations,
            r.forces_ms,
            r.topology_ms,
            r.assembly_ms,
            r.precond_ms,
            r.symbolic_ms,
            r.numeric_ms,
            r.solve_ms,
            r.checks_ms,
            r.step_ms,
            r.explicit_step_ms,
            r.explicit_steps_per_step,
            r.peak_rss_mb
        );
    }
    s
}

/// Log-log plot of the time per step against the cell count: the whole
/// step and `S`'s part (numeric factorization and solves, or CG) for each
/// solver and volume stiffness, and the explicit step.
pub fn svg(rows: &[StepBench]) -> String {
    use crate::analysis::plots::{LinePlot, Series};
    const PALETTE: [&str; 8] = [
        "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
    ];
    let mut keys: Vec<(String, String)> = rows
        .iter()
        .map(|r| (format!("{:e}", r.kappa_v), r.s_solver.clone()))
        .collect();
    keys.sort();
    keys.dedup();
    let log = |pts: Vec<(f64, f64)>| -> Vec<(f64, f64)> {
        pts.into_iter()
            .filter(|(x, y)| *x > 0.0 && *y > 0.0 && y.is_finite())
            .map(|(x, y)| (x.log10(), y.log10()))
            .collect()
    };
    let mut series = Vec::new();
    for (i, (kappa, solver)) in keys.iter().enumerate() {
        let of = |r: &&StepBench| format!("{:e}", r.kappa_v) == *kappa && r.s_solver == *solver;
        let colour = PALETTE[i % PALETTE.len()];
        let step = log(rows
            .iter()
            .filter(of)
            .map(|r| (r.cells as f64, r.step_ms))
            .collect());
        let s_part = log(rows
            .iter()
            .filter(of)
            .map(|r| (r.cells as f64, r.numeric_ms + r.solve_ms))
            .collect());
        let mut a = Series::line(&format!("step, κ_V = {kappa}, {solver}"), colour, step);
        a.markers = true;
        series.push(a);
        series.push(Series::line(
            &format!("S: factor + solves, κ_V = {kappa}, {solver}"),
            colour,
            s_part,
        ));
    }
    let mut cells: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (r.cells as f64, r.explicit_step_ms))
        .collect();
    cells.sort_by(|a, b| a.0.total_cmp(&b.0));
    cells.dedup_by(|a, b| a.0 == b.0);
    series.push(Series::line("explicit step", "#7f7f7f", log(cells)));
    LinePlot {
        title: "semi-implicit step against size (log-log; CPU ms per step)".into(),
        x_label: "log10 cells".into(),
        y_label: "log10 CPU ms per step".into(),
        series,
    }
    .to_svg()
}
