//! One explicit step (forces + update) at several spheroid sizes, and one
//! whole step of the run loop (`Simulation::step`: forces, move, growth,
//! tensions, rearrangements, divisions) on relaxed generated spheroids and,
//! with `SPHEROID_BENCH_RUN=DIR` (a run folder with a checkpoint, e.g. the
//! README's first command, `spheroid run --out runs/demo`, the published growth to 2000
//! cells), from that grown state, and from the same state renumbered along
//! the Z-order curve (`mesh.renumber_every`).
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use spheroid::energy::{EnergyParams, Mechanics};
use spheroid::integrate::Explicit;
use spheroid::tissue::Tissue;

fn tissues() -> Vec<(String, Tissue)> {
    let mut out = vec![("aggregate50".to_string(), spheroid::testkit::fixture50())];
    for n in [500usize, 2000, 5000] {
        if let Ok(m) = spheroid::init::generate(n, 1) {
            out.push((
                format!("{}cells", m.n_cells()),
                spheroid::biology::new_tissue(m, 1.0, 1),
            ));
        }
    }
    out
}

fn bench_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("explicit_step");
    let p = EnergyParams::default();
    for (name, tissue) in tissues() {
        for threads in [1usize, 2] {
            let mut mech = Mechanics::new();
            mech.parallel = threads > 1;
            let mut st = Explicit::new();
            let pool = spheroid::sys::thread_pool(threads).unwrap();
            let id = BenchmarkId::new(format!("{threads}thread"), &name);
            // As in a run, the steps run inside the pool (one hand-over per
            // sample, not per step), each sample from a fresh copy of the
            // tissue with a step too small to change its shape.
            g.bench_function(id, |b| {
                b.iter_custom(|iters| {
                    let mut t = tissue.clone();
                    st.step(&mut t, &mut mech, &p, 1e-7).unwrap();
                    pool.install(|| {
                        let start = std::time::Instant::now();
                        for _ in 0..iters {
                            st.step(&mut t, &mut mech, &p, 1e-7).unwrap();
                        }
                        start.elapsed()
                    })
                })
            });
        }
    }
    g.finish();
}

/// A relaxed generated spheroid of about `n` cells, ready to run with the
/// default configuration (σ = 0.2, so the tensions fluctuate and edges
/// rearrange as in a study's run).
fn relaxed_run(n: usize) -> (spheroid::sim::Simulation, spheroid::sim::SimParams) {
    let mut cfg = spheroid::io::config::Config::default();
    cfg.activity.sigma = 0.2;
    let p = spheroid::sim::SimParams::from_config(&cfg);
    let m = spheroid::init::generate(n, 1).expect("generate");
    let (m, _) = spheroid::relax::relax(m, &p, &Default::default()).expect("relax");
    spheroid::sim::Simulation::begin(&cfg, m)
}

/// `run_step/{1,2}thread/NAME`: whole run-loop steps from `sim`, each sample
/// from a fresh copy of it.
fn bench_steps_from(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    start: &spheroid::sim::Simulation,
    p: &spheroid::sim::SimParams,
) {
    for threads in [1usize, 2] {
        let pool = spheroid::sys::thread_pool(threads).unwrap();
        let id = BenchmarkId::new(format!("{threads}thread"), name);
        g.bench_function(id, |b| {
            b.iter_custom(|iters| {
                let mut sim = start.clone();
                sim.set_parallel(threads > 1);
                pool.install(|| {
                    let t0 = std::time::Instant::now();
                    for _ in 0..iters {
                        sim.step(p).expect("step");
                    }
                    t0.elapsed()
                })
            })
        });
    }
}

fn bench_run_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("run_step");
    g.sample_size(20);
    for n in [500usize, 2000] {
        let (sim0, p) = relaxed_run(n);
        // A little way into the run, so growth and rearrangements are under way.
        let mut warm = sim0.clone();
        for _ in 0..200 {
            warm.step(&p).expect("step");
        }
        let name = format!("{}cells", warm.tissue.mesh.n_cells());
        bench_steps_from(&mut g, &name, &warm, &p);
    }
    // From a grown state (a run folder's checkpoint), as a study's run
    // steps at that size: its own configuration, tensions and V0.
    if let Some(dir) = std::env::var_os("SPHEROID_BENCH_RUN") {
        let dir = std::path::PathBuf::from(dir);
        let state = spheroid::run::RunState::load(&dir)
            .unwrap_or_else(|e| panic!("SPHEROID_BENCH_RUN={}: {e}", dir.display()));
        let p = state.params();
        let name = format!("grown{}cells", state.sim.tissue.mesh.n_cells());
        bench_steps_from(&mut g, &name, &state.sim, &p);
        // The same state renumbered along the Z-order curve, as the run
        // loop does every `mesh.renumber_every` steps: side by side with
        // the grown numbering.
        let mut renumbered = state.sim.clone();
        renumbered.renumber_spatially();
        bench_steps_from(&mut g, &format!("{name}_renumbered"), &renumbered, &p);
    }
    g.finish();
}

criterion_group!(benches, bench_step, bench_run_step);
criterion_main!(benches);
