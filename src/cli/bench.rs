//! `spheroid bench-solver`: the semi-implicit solver's cost against the
//! spheroid size (the library side is [`spheroid::experiments::scaling`]), and the
//! memory check of semi-implicit runs.

use super::Failure;
use anyhow::{anyhow, Context};
use spheroid::experiments::scaling::{
    bench_size, estimate_for, needs_factor, scaling_csv, scaling_svg,
};
use spheroid::integrate::{semi_implicit, Scheme};
use spheroid::io::config::Config;
use spheroid::mesh::Mesh;
use spheroid::sim::SimParams;
use std::path::PathBuf;

/// Options of `spheroid bench-solver`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Output folder (created if needed; bench_solver.csv and bench_solver.svg in it are overwritten).
    #[arg(long)]
    pub out: PathBuf,
    /// Cell counts of the generated spheroids (`spheroid init --cells N`), measured in ascending order.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "50,200,500,2000,5000,10000"
    )]
    pub sizes: Vec<usize>,
    /// Thread counts (faer and the force evaluation).
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    pub threads: Vec<usize>,
    /// Direct semi-implicit steps per size (at least 2; the first, with the pattern build, is not timed).
    #[arg(long, default_value_t = 3)]
    pub steps: usize,
    /// Memory (GB) a size may use; a size whose estimated run memory (factor included) exceeds it is skipped (default: the machine's available memory).
    #[arg(long)]
    pub max_memory: Option<f64>,
    /// Seed of the generated spheroids.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
    /// Instead of the event-limited stepper's table: the error-controlled
    /// default (`integrator.solver = "woodbury"`, direct and CG variants) per
    /// size and thread count, each size relaxed 0.2 τ by explicit Euler first,
    /// into DIR/woodbury.csv (unknowns, nnz(B), nnz(G), nnz(S), nnz(L_S),
    /// the mean step, rejections, CG iterations, per-step times of forces,
    /// assembly, D⁻¹ and S, Cholesky of S, solve and checks, the step against
    /// an explicit step, peak memory).
    #[arg(long)]
    pub woodbury: bool,
}

pub fn run(a: BenchArgs) -> Result<(), Failure> {
    if a.sizes.is_empty() || a.sizes.contains(&0) {
        return Err(Failure::input(anyhow!("--sizes: need cell counts >= 1")));
    }
    if a.threads.is_empty() || a.threads.contains(&0) {
        return Err(Failure::input(anyhow!(
            "--threads: need thread counts >= 1"
        )));
    }
    if a.max_memory.is_some_and(|g| !(g.is_finite() && g > 0.0)) {
        return Err(Failure::input(anyhow!(
            "--max-memory: must be a number of GB > 0"
        )));
    }
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create the folder", a.out.display()))
        .map_err(Failure::Other)?;
    let p = SimParams::from_config(&Config::default()).energy;
    let mut sizes = a.sizes.clone();
    sizes.sort_unstable();
    sizes.dedup();
    let mut rows = Vec::new();
    let mut woodbury_rows = Vec::new();
    for n in sizes {
        let need = spheroid::io::config::memory_for_cells(n);
        if available_memory().is_some_and(|m| need > m) {
            eprintln!("{n} cells: skipped (the tissue alone would not fit in memory)");
            continue;
        }
        let mesh = spheroid::init::generate(n, a.seed)
            .map_err(|e| Failure::other(anyhow!("generating a {n}-cell spheroid: {e}")))?;
        let d = Config::default();
        let mut t = spheroid::biology::new_tissue(mesh, d.activity.gamma0, d.proliferation.lambda);
        if a.woodbury {
            spheroid::integrate::relax(&mut t, &p, 1e-3, 0.2)
                .map_err(|e| Failure::other(anyhow!("relaxing the {n}-cell spheroid: {e}")))?;
            for &th in &a.threads {
                let pool = spheroid::sys::thread_pool(th).map_err(Failure::other)?;
                for direct in [true, false] {
                    let params = semi_implicit::Params {
                        dt_max: 0.05,
                        direct,
                        ..Default::default()
                    };
                    let r = pool
                        .install(|| {
                            spheroid::experiments::solver_bench::bench_semi_implicit(
                                &t,
                                &p,
                                params,
                                10,
                                a.steps.max(2),
                            )
                        })
                        .map_err(|e| Failure::other(anyhow!("{n} cells, {th} thread(s): {e}")))?;
                    let mb = spheroid::sys::peak_rss_bytes().map_or(f64::NAN, |b| b as f64 / 1e6);
                    if !a.quiet {
                        eprintln!(
                            "{} cells, {th} thread(s), {}: mean dt {:.2e}, {:.1} explicit steps per step, VmHWM {mb:.0} MB",
                            r.cells,
                            if direct { "direct" } else { "cg" },
                            r.dt,
                            r.force_evaluations_per_step
                        );
                    }
                    woodbury_rows.push((th, r, mb));
                    let p = a.out.join("woodbury.csv");
                    spheroid::io::write_durably(
                        &p,
                        spheroid::experiments::solver_bench::semi_implicit_csv(&woodbury_rows)
                            .as_bytes(),
                    )
                    .with_context(|| format!("{}: cannot write", p.display()))
                    .map_err(Failure::Other)?;
                }
            }
            continue;
        }
        for &th in &a.threads {
            let pool = spheroid::sys::thread_pool(th).map_err(Failure::other)?;
            let avail = match a.max_memory {
                Some(g) => Some((g * 1e9) as u64),
                None => available_memory(),
            };
            let row = pool
                .install(|| bench_size(&t, &p, th, a.steps, avail))
                .map_err(|e| Failure::other(anyhow!("{n} cells, {th} thread(s): {e}")))?;
            if let Some(why) = &row.skipped {
                eprintln!("{} cells, {th} thread(s): skipped: {why}", row.cells);
            } else if !a.quiet {
                eprintln!(
                    "{} cells, {th} thread(s): {} unknowns, nnz(A) {}, nnz(L) {}, assembly {:.1} ms, symbolic {:.1} ms, numeric {:.1} ms, solve {:.2} ms, explicit step {:.3} ms, VmHWM {:.0} MB",
                    row.cells, row.unknowns, row.nnz_a, row.nnz_l, row.assembly_ms, row.symbolic_ms,
                    row.numeric_ms, row.solve_ms, row.explicit_step_ms, row.peak_rss_mb
                );
            }
            let skipped = row.skipped.is_some();
            rows.push(row);
            let write = |name: &str, text: &str| -> Result<(), Failure> {
                let p = a.out.join(name);
                spheroid::io::write_durably(&p, text.as_bytes())
                    .with_context(|| format!("{}: cannot write", p.display()))
                    .map_err(Failure::Other)
            };
            // Written after every size, so a long benchmark leaves its results so far.
            write("bench_solver.csv", &scaling_csv(&rows))?;
            write("bench_solver.svg", &scaling_svg(&rows))?;
            if skipped {
                break;
            }
        }
    }
    Ok(())
}

/// Refuse a semi-implicit run whose matrix and factor (estimated from a
/// symbolic analysis of the start tissue, extrapolated to `peak_cells` for a
/// growing run) would not fit in the machine's available memory.
pub fn check_implicit_memory(
    cfg: &Config,
    mesh: &Mesh,
    scheme: &Scheme,
    peak_cells: usize,
    origin: &str,
) -> Result<(), Failure> {
    let Some(avail) = available_memory() else {
        return Ok(());
    };
    let gb = |b: u64| b as f64 / 1e9;
    if let Scheme::Controlled(semi) = scheme {
        if semi.direct {
            // The direct step holds no matrix beyond D's blocks, G and S:
            // linear in the cells, no assembly needed to know it.
            let cells = peak_cells.max(mesh.n_cells());
            let need = spheroid::io::config::memory_for_direct_step(cells);
            if need <= avail {
                return Ok(());
            }
            return Err(Failure::input(anyhow!(
                "{origin}: key 'integrator.kind': a semi-implicit run with integrator.solver = \"woodbury\" on {cells} cells needs about {:.1} GB, more than the {:.1} GB this machine has available (use a smaller tissue)",
                gb(need),
                gb(avail)
            )));
        }
    }
    let p = SimParams::from_config(cfg).energy;
    let t =
        spheroid::biology::new_tissue(mesh.clone(), cfg.activity.gamma0, cfg.proliferation.lambda);
    let est = estimate_for(&t, &p, scheme).map_err(Failure::other)?;
    let est = if peak_cells > est.cells {
        est.scaled_to(peak_cells)
    } else {
        est
    };
    let need = est.run_bytes(scheme);
    if need <= avail {
        return Ok(());
    }
    let factor = if needs_factor(scheme) {
        format!(
            "its Cholesky factor ({} values of L) needs about {:.1} GB",
            est.nnz_l,
            gb(est.factor_bytes())
        )
    } else {
        format!("its matrix needs about {:.1} GB", gb(est.matrix_bytes()))
    };
    Err(Failure::input(anyhow!(
        "{origin}: key 'integrator.kind': a semi-implicit run with integrator.solver = {} on {} cells{}: {factor}, about {:.1} GB in all, more than the {:.1} GB this machine has available (use integrator.kind = \"explicit\", integrator.solver = \"block_jacobi\" (no factor), or a smaller tissue)",
        scheme.solver_name().unwrap_or_default(),
        est.cells,
        if est.cells > t.mesh.n_cells() { " (the size the run grows to; nnz(L) extrapolated from the start tissue)" } else { "" },
        gb(need),
        gb(avail)
    )))
}

/// The machine's available memory, or the test hook
/// [`spheroid::hooks::MEMORY_LIMIT`] when it is set.
fn available_memory() -> Option<u64> {
    spheroid::hooks::memory_limit().or_else(spheroid::sys::available_memory)
}
