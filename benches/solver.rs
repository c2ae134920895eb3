//! Semi-implicit linear solvers side by side (direct LLᵀ every step, a frozen
//! factor preconditioning CG, block-Jacobi CG) at several spheroid sizes.
//! `SOLVER_BENCH_SIZES=50,500,2000` picks the sizes (50 is the published
//! aggregate); `SOLVER_BENCH_STEPS` the steps per run.
use spheroid::energy::EnergyParams;
use spheroid::experiments::solver_bench::bench_solvers;

fn main() {
    let sizes: Vec<usize> = std::env::var("SOLVER_BENCH_SIZES")
        .unwrap_or_else(|_| "50,500".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let steps: usize = std::env::var("SOLVER_BENCH_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let p = EnergyParams::default();
    println!(
        "{:>6} {:>18} {:>7} {:>8} {:>9} {:>10} {:>5} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>5}",
        "cells", "solver", "dt", "unknowns", "nnz(A)", "nnz(L)", "fact", "cg it", "asm ms", "sym ms", "num ms",
        "solve ms", "cg ms", "step ms", "×explicit", "steps"
    );
    for n in sizes {
        let mesh = if n == 50 {
            spheroid::testkit::fixture50_mesh()
        } else {
            spheroid::init::generate(n, 1).expect("generate")
        };
        let t = spheroid::biology::new_tissue(mesh, 1.0, 1);
        {
            // Fill of the cell-clique pattern against the alternatives.
            let mut h = spheroid::energy::hessian::Hessian::new();
            let mut f = vec![spheroid::mesh::Vec3::zeros(); t.mesh.vertex_capacity()];
            let kind = spheroid::energy::hessian::Approximation::Projected;
            h.assemble(
                &t,
                &mut spheroid::energy::Mechanics::new(),
                &p,
                kind,
                &mut f,
            );
            let (face, star) = h.alternative_fill().expect("symbolic analysis");
            println!(
                "# {} cells: cell pattern nnz(A) {}; face pattern n {} nnz(A) {} nnz(L) {}; \
                 cell-star augmented n {} nnz(A) {} nnz(L) {}",
                t.mesh.n_cells(),
                h.nnz_lower(),
                face.unknowns,
                face.nnz_lower,
                face.nnz_factor,
                star.unknowns,
                star.nnz_lower,
                star.nnz_factor
            );
        }
        if std::env::var("SOLVER_BENCH_FILL_ONLY").is_ok() {
            continue;
        }
        let rows = bench_solvers(&t, &p, &[1e-2, 1e-1], steps, 1e-8).expect("bench");
        for r in rows {
            println!(
                "{:>6} {:>18} {:>7.0e} {:>8} {:>9} {:>10} {:>5} {:>7.1} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.0} {:>5}{}",
                r.cells, r.solver, r.dt, r.unknowns, r.nnz_a, r.nnz_l, r.factorizations,
                r.cg_iterations_per_step, r.assembly_ms, r.symbolic_ms_total, r.numeric_ms, r.solve_ms,
                r.cg_ms, r.step_ms, r.explicit_steps_per_step, r.steps,
                r.error.map(|e| format!("  stopped: {e}")).unwrap_or_default()
            );
        }
    }
}
