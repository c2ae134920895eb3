//! Solver cost against tissue size, and the memory a semi-implicit run needs.
//!
//! # Memory of the factor
//!
//! The symbolic Cholesky analysis (AMD ordering, elimination tree,
//! supernodes) gives the exact number of stored values of `L` before any
//! numeric work; it is cheap next to the numeric factorization (at 2000
//! cells about 1.5 s against 20 s) and needs little memory. The estimate of
//! a semi-implicit run's memory is
//! ```text
//! explicit run (24 KiB per cell + 16 MB)  +  matrix (A_BYTES_PER_NNZ · nnz(A))
//!   +  factor (8 bytes · nnz(L) + faer's scratch), the factor only for solvers that have one,
//! ```
//! with `A_BYTES_PER_NNZ` covering the block values, the scalar CSC copy and
//! the scatter maps (calibrated against `VmHWM`). For a run that grows, the
//! factor of the final tissue is extrapolated from the start with
//! `nnz(L) ∝ cells^FILL_EXPONENT` (fitted to nnz(L) of generated spheroids of
//! 500 and 2000 cells).
//!
//! # Peak memory measurement
//!
//! [`bench_size`] reads the process's `VmHWM` (peak resident set, from
//! `/proc/self/status`) after the size's steps. It is a high-water mark of
//! the whole process, so it is the peak of the largest size measured so far;
//! sizes are meant to be measured in ascending order.

use crate::energy::hessian::{Approximation, Hessian};
use crate::energy::{EnergyParams, Mechanics};
use crate::integrate::{ImplicitError, LinearSolver, Scheme, SemiImplicit};
use crate::mesh::Vec3;
use crate::tissue::Tissue;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymmetricOrdering,
};
use faer::{Par, Side};
use std::time::Instant;

/// Bytes per stored nonzero of the lower-triangular matrix (block values,
/// scalar CSC values and indices, scatter maps).
pub const A_BYTES_PER_NNZ: u64 = 48;
/// Exponent of the growth of nnz(L) with the cell count (fit: 494 cells
/// 10.4M, 1992 cells 116M).
pub const FILL_EXPONENT: f64 = 1.73;

/// Sizes of the semi-implicit system of one tissue, from an assembly and a
/// symbolic analysis.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct FactorEstimate {
    pub cells: usize,
    pub vertices: usize,
    pub unknowns: usize,
    /// Stored nonzeros of `A` (lower triangle).
    pub nnz_a: usize,
    /// Stored values of `L`.
    pub nnz_l: usize,
    /// faer's scratch for the numeric factorization and the solve.
    pub scratch_bytes: u64,
    /// First assembly (pattern build included), seconds.
    pub assembly_s: f64,
    /// Symbolic analysis, seconds.
    pub symbolic_s: f64,
}

impl FactorEstimate {
    /// Bytes of the factor and its scratch.
    pub fn factor_bytes(&self) -> u64 {
        8 * self.nnz_l as u64 + self.scratch_bytes
    }

    /// Bytes of the matrix.
    pub fn matrix_bytes(&self) -> u64 {
        A_BYTES_PER_NNZ * self.nnz_a as u64
    }

    /// Estimated peak memory of a semi-implicit run with `scheme` on this
    /// tissue (module docs).
    pub fn run_bytes(&self, scheme: &Scheme) -> u64 {
        let base = crate::io::config::memory_for_cells(self.cells);
        base + self.matrix_bytes()
            + if needs_factor(scheme) {
                self.factor_bytes()
            } else {
                0
            }
    }

    /// The estimate scaled to a tissue of `cells` cells (matrix ∝ cells,
    /// factor ∝ cells^FILL_EXPONENT).
    pub fn scaled_to(&self, cells: usize) -> FactorEstimate {
        let r = cells as f64 / self.cells.max(1) as f64;
        let lin = |x: usize| (x as f64 * r).round() as usize;
        let fill = r.powf(FILL_EXPONENT);
        FactorEstimate {
            cells,
            vertices: lin(self.vertices),
            unknowns: lin(self.unknowns),
            nnz_a: lin(self.nnz_a),
            nnz_l: (self.nnz_l as f64 * fill).round() as usize,
            scratch_bytes: (self.scratch_bytes as f64 * fill).round() as u64,
            ..*self
        }
    }
}

/// Whether `scheme` keeps a Cholesky factor of the full matrix (the
/// error-controlled step factorizes only the cell-graph matrix `S`, which is
/// small; block-Jacobi CG factorizes nothing).
pub fn needs_factor(scheme: &Scheme) -> bool {
    match scheme {
        Scheme::EventLimited(s) => !matches!(s, LinearSolver::BlockJacobiPcg { .. }),
        Scheme::Explicit | Scheme::Controlled(_) => false,
    }
}

/// Assemble the matrix of `t` once and run the symbolic analysis.
pub fn estimate_factor(t: &Tissue, p: &EnergyParams) -> Result<FactorEstimate, ImplicitError> {
    estimate(t, p, true)
}

/// The sizes for `scheme`: with the symbolic analysis only if it keeps a
/// factor (otherwise `nnz_l` and the scratch are 0).
pub fn estimate_for(
    t: &Tissue,
    p: &EnergyParams,
    scheme: &Scheme,
) -> Result<FactorEstimate, ImplicitError> {
    estimate(t, p, needs_factor(scheme))
}

fn estimate(t: &Tissue, p: &EnergyParams, symbolic: bool) -> Result<FactorEstimate, ImplicitError> {
    let t0 = Instant::now();
    let mut h = Hessian::new();
    let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
    h.assemble(
        t,
        &mut Mechanics::new(),
        p,
        Approximation::Projected,
        &mut f,
    );
    let assembly_s = t0.elapsed().as_secs_f64();
    if !symbolic {
        return Ok(FactorEstimate {
            cells: t.mesh.n_cells(),
            vertices: h.vertices().len(),
            unknowns: h.n_unknowns(),
            nnz_a: h.nnz_lower(),
            nnz_l: 0,
            scratch_bytes: 0,
            assembly_s,
            symbolic_s: 0.0,
        });
    }
    let t1 = Instant::now();
    let sym = factorize_symbolic_cholesky(
        h.lower_pattern(),
        Side::Lower,
        SymmetricOrdering::Amd,
        CholeskySymbolicParams::default(),
    )
    .map_err(|e| ImplicitError::Factorization {
        time: t.time,
        dt: f64::NAN,
        reason: format!("symbolic analysis: {e:?}"),
    })?;
    let symbolic_s = t1.elapsed().as_secs_f64();
    let scratch = faer::dyn_stack::StackReq::any_of(&[
        sym.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        sym.solve_in_place_scratch::<f64>(1, Par::Seq),
    ]);
    Ok(FactorEstimate {
        cells: t.mesh.n_cells(),
        vertices: h.vertices().len(),
        unknowns: h.n_unknowns(),
        nnz_a: h.nnz_lower(),
        nnz_l: sym.len_val(),
        scratch_bytes: scratch.unaligned_bytes_required() as u64,
        assembly_s,
        symbolic_s,
    })
}

/// One size of `spheroid bench-solver`: times in milliseconds (assembly,
/// numeric factorization and solve per step, averaged over the steps after
/// the first; symbolic once).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ScalingRow {
    pub cells: usize,
    pub threads: usize,
    pub vertices: usize,
    pub unknowns: usize,
    pub nnz_a: usize,
    pub nnz_l: usize,
    /// Estimated bytes of factor + scratch, MB (8 bytes per value of `L`).
    pub factor_mb_est: f64,
    pub assembly_ms: f64,
    pub symbolic_ms: f64,
    pub numeric_ms: f64,
    pub solve_ms: f64,
    /// Explicit Euler step on the same tissue (forces + move).
    pub explicit_step_ms: f64,
    /// `(assembly + numeric + solve) / explicit step`.
    pub explicit_steps_per_direct_step: f64,
    /// `VmHWM` of the process after this size, MB.
    pub peak_rss_mb: f64,
    /// Rise of `VmHWM` during this size, MB.
    pub peak_rss_rise_mb: f64,
    /// Why the size was not measured (it would not fit).
    pub skipped: Option<String>,
}

/// Measure one tissue: the estimate, then (if the factor fits in
/// `available` bytes) `steps` direct semi-implicit steps of `dt = 1e-2`
/// with `threads` threads for faer and for the forces. Run it inside a rayon
/// pool of `threads` threads.
pub fn bench_size(
    t: &Tissue,
    p: &EnergyParams,
    threads: usize,
    steps: usize,
    available: Option<u64>,
) -> Result<ScalingRow, ImplicitError> {
    let hwm0 = crate::sys::peak_rss_bytes().unwrap_or(0);
    let est = estimate_factor(t, p)?;
    let mb = |b: u64| b as f64 / 1e6;
    let mut row = ScalingRow {
        cells: est.cells,
        threads,
        vertices: est.vertices,
        unknowns: est.unknowns,
        nnz_a: est.nnz_a,
        nnz_l: est.nnz_l,
        factor_mb_est: mb(est.factor_bytes()),
        assembly_ms: f64::NAN,
        symbolic_ms: est.symbolic_s * 1e3,
        numeric_ms: f64::NAN,
        solve_ms: f64::NAN,
        explicit_step_ms: f64::NAN,
        explicit_steps_per_direct_step: f64::NAN,
        peak_rss_mb: f64::NAN,
        peak_rss_rise_mb: f64::NAN,
        skipped: None,
    };
    let need = est.run_bytes(&Scheme::EventLimited(LinearSolver::Direct));
    if let Some(avail) = available.filter(|&a| need > a) {
        row.skipped = Some(format!(
            "the factor needs about {:.1} GB (run {:.1} GB), more than the {:.1} GB available",
            est.factor_bytes() as f64 / 1e9,
            need as f64 / 1e9,
            avail as f64 / 1e9
        ));
        return Ok(row);
    }
    let par = if threads > 1 {
        Par::rayon(threads)
    } else {
        Par::Seq
    };
    let mut tt = t.clone();
    let mut mech = Mechanics::new();
    mech.parallel = threads > 1;
    let mut st = SemiImplicit::new(LinearSolver::Direct);
    st.limits = None;
    st.par = par;
    let steps = steps.max(2);
    st.step(&mut tt, &mut mech, p, 1e-2)?;
    let s1 = *st.stats();
    for _ in 1..steps {
        st.step(&mut tt, &mut mech, p, 1e-2)?;
    }
    let s = *st.stats();
    let per = |a: f64, b: f64| (a - b) * 1e3 / (steps - 1) as f64;
    row.assembly_ms = per(s.assembly_s, s1.assembly_s);
    row.numeric_ms = per(s.numeric_s, s1.numeric_s);
    row.solve_ms = per(s.solve_s, s1.solve_s);
    row.symbolic_ms = s.symbolic_s * 1e3;
    let hwm1 = crate::sys::peak_rss_bytes().unwrap_or(0);
    row.peak_rss_mb = mb(hwm1);
    row.peak_rss_rise_mb = mb(hwm1.saturating_sub(hwm0));
    drop(st);
    row.explicit_step_ms = explicit_ms(t, p, threads > 1, 20)?;
    row.explicit_steps_per_direct_step =
        (row.assembly_ms + row.numeric_ms + row.solve_ms) / row.explicit_step_ms;
    Ok(row)
}

/// Mean time (ms) of an explicit Euler step on a copy of `t` (over `steps`
/// steps, at least one, after one untimed step that prepares): on one
/// thread its CPU time ([`thread_clock`], which other processes on a loaded
/// machine do not inflate), in parallel the wall time.
pub fn explicit_ms(
    t: &Tissue,
    p: &EnergyParams,
    parallel: bool,
    steps: usize,
) -> Result<f64, ImplicitError> {
    let mut t = t.clone();
    let mut mech = Mechanics::new();
    mech.parallel = parallel;
    let mut ex = crate::integrate::Explicit::new();
    ex.step(&mut t, &mut mech, p, 1e-5)?;
    let clock = if parallel { wall_clock } else { thread_clock };
    let t0 = clock();
    for _ in 0..steps.max(1) {
        ex.step(&mut t, &mut mech, p, 1e-5)?;
    }
    Ok((clock() - t0) * 1e3 / steps.max(1) as f64)
}

/// Seconds of this thread's CPU time (the wall clock where the kernel does
/// not report it).
pub fn thread_clock() -> f64 {
    crate::sys::thread_cpu_seconds().unwrap_or_else(wall_clock)
}

fn wall_clock() -> f64 {
    use std::sync::OnceLock;
    static START: OnceLock<Instant> = OnceLock::new();
    START.get_or_init(Instant::now).elapsed().as_secs_f64()
}

/// `bench-solver` rows as CSV.
pub fn scaling_csv(rows: &[ScalingRow]) -> String {
    use std::fmt::Write as _;
    let mut s = String::from(
        "cells,threads,vertices,unknowns,nnz_a,nnz_l,factor_mb_est,assembly_ms,symbolic_ms,numeric_ms,solve_ms,explicit_step_ms,explicit_steps_per_direct_step,peak_rss_mb,peak_rss_rise_mb,skipped\n",
    );
    let f = |x: f64| {
        if x.is_nan() {
            "NaN".to_string()
        } else {
            format!("{x:.4}")
        }
    };
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.cells,
            r.threads,
            r.vertices,
            r.unknowns,
            r.nnz_a,
            r.nnz_l,
            f(r.factor_mb_est),
            f(r.assembly_ms),
            f(r.symbolic_ms),
            f(r.numeric_ms),
            f(r.solve_ms),
            f(r.explicit_step_ms),
            f(r.explicit_steps_per_direct_step),
            f(r.peak_rss_mb),
            f(r.peak_rss_rise_mb),
            r.skipped.as_deref().unwrap_or("").replace([',', '\n'], ";"),
        );
    }
    s
}

/// Log-log plot of the per-step times against the cell count, one line per
/// quantity and thread count.
pub fn scaling_svg(rows: &[ScalingRow]) -> String {
    use crate::analysis::plots::{LinePlot, Series};
    let mut threads: Vec<usize> = rows.iter().map(|r| r.threads).collect();
    threads.sort_unstable();
    threads.dedup();
    type Quantity = (&'static str, fn(&ScalingRow) -> f64, &'static str);
    let quantities: [Quantity; 5] = [
        ("assembly", |r| r.assembly_ms, "#1f77b4"),
        ("symbolic", |r| r.symbolic_ms, "#2ca02c"),
        ("numeric LLᵀ", |r| r.numeric_ms, "#d62728"),
        ("solve", |r| r.solve_ms, "#9467bd"),
        ("explicit step", |r| r.explicit_step_ms, "#7f7f7f"),
    ];
    let mut series = Vec::new();
    for &th in &threads {
        for (name, get, colour) in quantities {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.threads == th && r.skipped.is_none())
                .map(|r| (r.cells as f64, get(r)))
                .filter(|(x, y)| *x > 0.0 && *y > 0.0 && y.is_finite())
                .map(|(x, y)| (x.log10(), y.log10()))
                .collect();
            if pts.is_empty() {
                continue;
            }
            let mut s = Series::line(&format!("{name}, {th} thread(s)"), colour, pts);
            s.markers = th == threads[0];
            series.push(s);
        }
    }
    LinePlot {
        title: "semi-implicit solver cost against size (log-log; ms per step)".into(),
        x_label: "log10 cells".into(),
        y_label: "log10 time per step (ms)".into(),
        series,
    }
    .to_svg()
}
