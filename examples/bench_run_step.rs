//! Whole run-loop steps (`Simulation::step`) from the state of the `run_step`
//! benchmark (a relaxed generated spheroid, default configuration with
//! σ = 0.2, after 200 warm-up steps), for profiling and for checking that a
//! change keeps the trajectory's bits:
//! `cargo run --release --example bench_run_step -- CELLS STEPS [THREADS]`.
//! With a run folder instead of `CELLS` (`-- DIR STEPS [THREADS]`), from that
//! folder's checkpoint renumbered along the Z-order curve, as the run loop
//! stores it every `mesh.renumber_every` steps (the grown state of the
//! `run_step/*/grown*_renumbered` benchmark).
//! Prints the time per step, the counters and a hash of the final positions,
//! tensions and preferred volumes (equal hashes: the same trajectory).
//! `RENUMBER_EVERY=N` replaces the configuration's `mesh.renumber_every`
//! (0: never). `AGED=K` (with `RENUMBER_EVERY=0`): after the steps, K more
//! steps, alternated in blocks of 200, of that state as it is numbered and
//! of a copy renumbered along the Z-order curve (what renumbering gains
//! after that many steps).
use std::hash::{Hash, Hasher};
use std::time::Instant;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let first = a.first().map(String::as_str).unwrap_or("2000");
    let steps: usize = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let threads: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let (mut sim, p) = match first.parse::<usize>() {
        Ok(n) => {
            let mut cfg = spheroid::io::config::Config::default();
            cfg.activity.sigma = 0.2;
            let p = spheroid::sim::SimParams::from_config(&cfg);
            let m = spheroid::init::generate(n, 1).expect("generate");
            let (m, _) = spheroid::relax::relax(m, &p, &Default::default()).expect("relax");
            let (mut sim, p) = spheroid::sim::Simulation::begin(&cfg, m);
            for _ in 0..200 {
                sim.step(&p).expect("step");
            }
            (sim, p)
        }
        Err(_) => {
            let dir = std::path::Path::new(first);
            let state = spheroid::run::RunState::load(dir)
                .unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
            let p = state.params();
            let mut sim = state.sim;
            sim.renumber_spatially();
            (sim, p)
        }
    };
    let mut p = p;
    if let Some(n) = std::env::var("RENUMBER_EVERY")
        .ok()
        .and_then(|s| s.parse().ok())
    {
        p.renumber_every = n;
    }
    let before = sim.counters;
    let cells = sim.tissue.mesh.n_cells();
    sim.set_parallel(threads > 1);
    let pool = spheroid::sys::thread_pool(threads).expect("pool");
    let start = Instant::now();
    pool.install(|| {
        for _ in 0..steps {
            sim.step(&p).expect("step");
        }
    });
    let ms = 1e3 * start.elapsed().as_secs_f64() / steps as f64;
    if let Some(k) = std::env::var("AGED")
        .ok()
        .and_then(|s| s.parse::<usize>().ok())
    {
        let mut fresh = sim.clone();
        fresh.renumber_spatially();
        let (mut aged_s, mut fresh_s) = (0.0, 0.0);
        pool.install(|| {
            for _ in 0..k / 200 {
                for (s, t) in [(&mut sim, &mut aged_s), (&mut fresh, &mut fresh_s)] {
                    let at = Instant::now();
                    for _ in 0..200 {
                        s.step(&p).expect("step");
                    }
                    *t += at.elapsed().as_secs_f64();
                }
            }
        });
        let per = |t: f64| 1e3 * t / (k / 200 * 200) as f64;
        println!(
            "after {steps} steps: {:.3} ms per step as numbered, {:.3} renumbered (ratio {:.3})",
            per(aged_s),
            per(fresh_s),
            aged_s / fresh_s
        );
    }
    let c = sim.counters;
    let mut h = std::collections::hash_map::DefaultHasher::new();
    let t = &sim.tissue;
    for v in t.mesh.vertices() {
        let q = t.mesh.pos(v);
        (v.idx(), q.x.to_bits(), q.y.to_bits(), q.z.to_bits()).hash(&mut h);
    }
    for e in t.mesh.edges() {
        (e.idx(), t.edge_tension[e.idx()].to_bits()).hash(&mut h);
    }
    for x in &t.target_volume {
        x.to_bits().hash(&mut h);
    }
    let e = sim.last_energy().unwrap_or_default();
    println!(
        "{cells} -> {} cells, {threads} thread(s): {ms:.3} ms per step over {steps} steps; \
         i_to_h {} h_to_i {} divisions {} rejected {}; energy {:?}; hash {:016x}",
        t.mesh.n_cells(),
        c.i_to_h - before.i_to_h,
        c.h_to_i - before.h_to_i,
        c.divisions - before.divisions,
        c.rejected_transitions - before.rejected_transitions,
        (e.area, e.volume, e.line),
        h.finish()
    );
}
