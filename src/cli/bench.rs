//! `spheroid bench-solver`: the semi-implicit step's cost, with `S` solved by
//! CG and by the Cholesky on its kept analysis, against the spheroid size and
//! the volume stiffness (the library side is
//! [`spheroid::experiments::solver_bench`]), and the memory check of
//! semi-implicit runs.

use super::Failure;
use anyhow::{anyhow, Context};
use spheroid::experiments::solver_bench::{bench_step, csv, svg};
use spheroid::integrate::semi_implicit::{self, SSolver};
use spheroid::io::config::Config;
use spheroid::sim::SimParams;
use std::path::PathBuf;

/// Options of `spheroid bench-solver`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Output folder (created if needed; bench_solver.csv and bench_solver.svg in it are overwritten).
    #[arg(long)]
    pub out: PathBuf,
    /// Cell counts of the generated spheroids (`spheroid init --cells N`: generated and relaxed to rest), measured in ascending order.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "50,200,500,2000,5000,10000"
    )]
    pub sizes: Vec<usize>,
    /// Volume stiffnesses κ_V (mechanics.kappa_v) at which each size is measured.
    #[arg(long, value_delimiter = ',', default_value = "1e2,1e4,1e6")]
    pub kappa: Vec<f64>,
    /// Semi-implicit steps measured per size, κ_V and solver of S (after --warmup steps that let the error controller find its step).
    #[arg(long, default_value_t = 10)]
    pub steps: usize,
    /// Semi-implicit steps before the measured ones.
    #[arg(long, default_value_t = 10)]
    pub warmup: usize,
    /// Memory (GB) a size may use; a size whose estimated run memory exceeds it is skipped (default: the machine's available memory).
    #[arg(long)]
    pub max_memory: Option<f64>,
    /// Seed of the generated spheroids.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(a: BenchArgs) -> Result<(), Failure> {
    if a.sizes.is_empty() || a.sizes.contains(&0) {
        return Err(Failure::input(anyhow!("--sizes: need cell counts >= 1")));
    }
    if a.kappa.is_empty() || a.kappa.iter().any(|k| !(k.is_finite() && *k > 0.0)) {
        return Err(Failure::input(anyhow!(
            "--kappa: need volume stiffnesses > 0"
        )));
    }
    if a.steps == 0 {
        return Err(Failure::input(anyhow!("--steps: must be at least 1")));
    }
    if a.max_memory.is_some_and(|g| !(g.is_finite() && g > 0.0)) {
        return Err(Failure::input(anyhow!(
            "--max-memory: must be a number of GB > 0"
        )));
    }
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create the folder", a.out.display()))
        .map_err(Failure::Other)?;
    let d = Config::default();
    let p0 = SimParams::from_config(&d).energy;
    let avail = match a.max_memory {
        Some(g) => Some((g * 1e9) as u64),
        None => available_memory(),
    };
    let mut sizes = a.sizes.clone();
    sizes.sort_unstable();
    sizes.dedup();
    let mut rows = Vec::new();
    let write = |name: &str, text: &str| -> Result<(), Failure> {
        let p = a.out.join(name);
        spheroid::io::write_durably(&p, text.as_bytes())
            .with_context(|| format!("{}: cannot write", p.display()))
            .map_err(Failure::Other)
    };
    for n in sizes {
        let need = spheroid::io::config::memory_for_direct_step(n);
        if avail.is_some_and(|m| need > m) {
            eprintln!(
                "{n} cells: skipped (a semi-implicit run needs about {:.1} GB)",
                need as f64 / 1e9
            );
            continue;
        }
        // The start `spheroid init` makes: generated, relaxed to rest.
        let mesh = spheroid::init::generate(n, a.seed)
            .map_err(|e| Failure::other(anyhow!("generating a {n}-cell spheroid: {e}")))?;
        let (mesh, _) =
            spheroid::relax::relax(mesh, &SimParams::from_config(&d), &Default::default())
                .map_err(|e| Failure::other(anyhow!("relaxing the {n}-cell spheroid: {e}")))?;
        let t = spheroid::biology::new_tissue(mesh, d.activity.gamma0, d.proliferation.lambda);
        for &kappa_v in &a.kappa {
            let p = spheroid::energy::EnergyParams { kappa_v, ..p0 };
            for s_solver in [SSolver::Cg, SSolver::Cholesky] {
                let params = semi_implicit::Params {
                    s_solver,
                    ..d.integrator.semi_implicit_params(d.rearrangement.l_th)
                };
                let r = bench_step(&t, &p, params, a.warmup, a.steps).map_err(|e| {
                    Failure::other(anyhow!("{n} cells, κ_V = {kappa_v:e}, {s_solver:?}: {e}"))
                })?;
                if !a.quiet {
                    eprintln!(
                        "{} cells, κ_V = {kappa_v:e}, {}: mean dt {:.2e}, {:.1} CG it./solve, S {} / P {} / L {}, step {:.2} ms ({:.1} explicit steps: forces {:.2}, topology {:.2}, assembly {:.2}, D⁻¹ + S {:.2}, symbolic {:.2}, numeric {:.2}, solves {:.2}, checks {:.2}), VmHWM {:.0} MB",
                        r.cells, r.s_solver, r.mean_dt, r.cg_per_solve, r.nnz_s, r.nnz_p, r.nnz_l,
                        r.step_ms, r.explicit_steps_per_step, r.forces_ms, r.topology_ms, r.assembly_ms,
                        r.precond_ms, r.symbolic_ms, r.numeric_ms, r.solve_ms, r.checks_ms,
                        r.peak_rss_mb
                    );
                }
                rows.push(r);
                // Written after every measurement, so a long benchmark leaves
                // its results so far.
                write("bench_solver.csv", &csv(&rows))?;
                write("bench_solver.svg", &svg(&rows))?;
            }
        }
    }
    Ok(())
}

/// Refuse a semi-implicit run that would not fit in the machine's available
/// memory: its structures (`D`'s blocks, `G`, `S`, the second evaluation)
/// are linear in the cells, so the estimate needs no assembly
/// ([`spheroid::io::config::memory_for_direct_step`] for the largest tissue
/// of the run, `peak_cells`).
pub fn check_implicit_memory(peak_cells: usize, origin: &str) -> Result<(), Failure> {
    let Some(avail) = available_memory() else {
        return Ok(());
    };
    let need = spheroid::io::config::memory_for_direct_step(peak_cells);
    if need <= avail {
        return Ok(());
    }
    let gb = |b: u64| b as f64 / 1e9;
    Err(Failure::input(anyhow!(
        "{origin}: key 'integrator.kind': a semi-implicit run on {peak_cells} cells needs about {:.1} GB, more than the {:.1} GB this machine has available (use a smaller tissue, or integrator.kind = \"explicit\")",
        gb(need),
        gb(avail)
    )))
}

/// The machine's available memory, or the test hook
/// [`spheroid::hooks::MEMORY_LIMIT`] when it is set.
fn available_memory() -> Option<u64> {
    spheroid::hooks::memory_limit().or_else(spheroid::sys::available_memory)
}
