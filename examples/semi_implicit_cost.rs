//! Cost of the default semi-implicit step against explicit Euler per size:
//! `cargo run --release --example semi_implicit_cost -- 500 2000` (cell
//! counts; env DT, default 1e-2). Each tissue is generated (`init`), relaxed
//! by explicit Euler for 0.2 τ, then 20 error-controlled steps (dt ≤ DT) warm up
//! and 20 are measured, single-threaded.
use spheroid::energy::EnergyParams;
use spheroid::experiments::solver_bench::bench_semi_implicit as bench;

fn main() {
    let dt: f64 = std::env::var("DT")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1e-2);
    let args: Vec<String> = std::env::args().skip(1).collect();
    let p = EnergyParams::default();
    println!("cells,direct,dt,unknowns,nnz_b,nnz_g,nnz_s,nnz_l_s,largest_cluster,steps,rejected,cg_per_step,forces_ms,assembly_ms,precond_ms,factor_ms,solve_ms,checks_ms,step_ms,explicit_step_ms,force_evaluations_per_step");
    for a in &args {
        // A cell count (a generated aggregate, relaxed 0.2 τ) or a run folder
        // (its checkpoint: a grown tissue with its V0 and tensions).
        let t = match a.parse::<usize>() {
            Ok(n) => {
                let mesh = spheroid::init::generate(n, 1).expect("generate");
                let mut t = spheroid::biology::new_tissue(mesh, 1.0, 1);
                spheroid::integrate::relax(&mut t, &p, 1e-3, 0.2).expect("relax");
                t
            }
            Err(_) => {
                spheroid::run::RunState::load(std::path::Path::new(a))
                    .expect("run folder")
                    .sim
                    .tissue
            }
        };
        for direct in [false, true]
            .into_iter()
            .filter(|d| std::env::var("MODE").map_or(true, |m| (m == "direct") == *d))
        {
            let norm = if std::env::var("NORM").is_ok_and(|n| n == "rms") {
                spheroid::integrate::semi_implicit::ErrorNorm::Rms
            } else {
                spheroid::integrate::semi_implicit::ErrorNorm::Max
            };
            let tol = std::env::var("TOL")
                .ok()
                .and_then(|s| s.parse().ok())
                .unwrap_or(1e-3);
            let params = spheroid::integrate::semi_implicit::Params {
                dt_max: dt,
                direct,
                norm,
                error_tol: tol,
                ..Default::default()
            };
            let r = bench(&t, &p, params, 20, 20).expect("bench");
            println!(
            "{},{},{},{},{},{},{},{},{},{},{},{:.2},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.4},{:.1}",
            r.cells, r.direct, r.dt, r.unknowns, r.nnz_b, r.nnz_g, r.nnz_s, r.nnz_l_s, r.largest_cluster,
            r.steps, r.rejected, r.cg_per_step, r.forces_ms, r.assembly_ms, r.precond_ms,
            r.factor_ms, r.solve_ms, r.checks_ms, r.step_ms, r.explicit_step_ms,
            r.force_evaluations_per_step
        );
        }
    }
}
