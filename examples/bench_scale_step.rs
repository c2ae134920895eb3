//! Whole run-loop steps (`Simulation::step`) of large spheroids, for the
//! scaling figures of docs/performance.md:
//! `cargo run --release --example bench_scale_step -- CELLS STEPS THREADS [MESH]`.
//!
//! The tissue is a generated aggregate (`init::generate(CELLS, 1)`) after a
//! brief preparation, the same at every size: `relax::relax` (explicit Euler
//! with a displacement limit of 0.01 per step, rearrangements on, mechanics
//! only) for `PREP_TAU` τ (default 0.2) instead of its 20 τ, accepted whatever
//! its largest force then. It is **not** at rest. With `MESH`, the mesh is read
//! instead (a relaxed start such as `spheroid init`'s) and not prepared;
//! `SAVE=FILE.vt3d` writes the prepared mesh (to time several builds from it).
//! Then the default configuration with σ = 0.2 (as `examples/bench_run_step.rs`;
//! explicit Euler, `integrator.dt` = `DT`, default 1e-3) takes `WARMUP`
//! (default 50) steps and `STEPS` timed steps inside a rayon pool of `THREADS`.
//!
//! Prints one `key=value` line: seconds of generation and preparation (wall
//! and process CPU), ms per timed step (wall and CPU), the timed steps'
//! transitions and divisions per step, the largest vertex force after the
//! preparation and the warm-up, the timed steps after which the mesh's change
//! log had been dropped (its caches then rebuild in full), the load average
//! before and after the timed steps, and `VmHWM` (peak resident set) after
//! each phase, in MB.
use std::time::Instant;

fn env<T: std::str::FromStr>(key: &str, default: T) -> T {
    std::env::var(key)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn cpu() -> f64 {
    spheroid::sys::process_cpu_seconds().unwrap_or(f64::NAN)
}

fn peak_mb() -> f64 {
    spheroid::sys::peak_rss_bytes().map_or(f64::NAN, |b| b as f64 / 1e6)
}

/// The 1-minute load average (`/proc/loadavg`).
fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_owned))
        .unwrap_or_else(|| "?".into())
}

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = a.first().and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let steps: usize = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(100);
    let threads: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let mesh_path = a.get(3).map(std::path::PathBuf::from);
    let prep_tau: f64 = env("PREP_TAU", 0.2);
    let warmup: usize = env("WARMUP", 50);
    let mut cfg = spheroid::io::config::Config::default();
    cfg.activity.sigma = 0.2;
    cfg.integrator.dt = env("DT", cfg.integrator.dt);
    let p = spheroid::sim::SimParams::from_config(&cfg);

    let (w, c) = (Instant::now(), cpu());
    let m = match &mesh_path {
        Some(path) => spheroid::io::vt3d::read(path).expect("mesh"),
        None => spheroid::init::generate(n, 1).expect("generate"),
    };
    let (gen_s, gen_cpu, gen_mb) = (w.elapsed().as_secs_f64(), cpu() - c, peak_mb());

    let (w, c) = (Instant::now(), cpu());
    let (m, prep) = if mesh_path.is_some() {
        (m, Default::default())
    } else {
        let opts = spheroid::relax::RelaxOptions {
            max_time: prep_tau,
            accept_force: f64::MAX,
            ..Default::default()
        };
        spheroid::relax::relax(m, &p, &opts).expect("preparation")
    };
    let (prep_s, prep_cpu, prep_mb) = (w.elapsed().as_secs_f64(), cpu() - c, peak_mb());
    if let Ok(save) = std::env::var("SAVE") {
        spheroid::io::vt3d::write(&m, std::path::Path::new(&save)).expect("save the mesh");
    }

    let (mut sim, p) = spheroid::sim::Simulation::begin(&cfg, m);
    let (w, c) = (Instant::now(), cpu());
    for _ in 0..warmup {
        sim.step(&p).expect("warm-up step");
    }
    let (warm_s, warm_cpu, warm_mb) = (w.elapsed().as_secs_f64(), cpu() - c, peak_mb());
    let warm_force = sim.last_max_force();

    let before = sim.counters;
    let cells = sim.tissue.mesh.n_cells();
    sim.set_parallel(threads > 1);
    let pool = spheroid::sys::thread_pool(threads).expect("pool");
    let load0 = load();
    // On stderr, for a profiler to attach to the timed steps only.
    eprintln!("timed steps start, pid {}", std::process::id());
    let (w, c) = (Instant::now(), cpu());
    // Steps after which the mesh's change log no longer reached back to the
    // step's start (it is dropped beyond a fixed number of entries): every
    // incremental cache then rebuilds in full.
    let mut log_dropped = 0;
    pool.install(|| {
        for _ in 0..steps {
            let m = &sim.tissue.mesh;
            let (lineage, version) = (m.lineage(), m.topology_version());
            sim.step(&p).expect("step");
            log_dropped += sim.tissue.mesh.changes_since(lineage, version).is_none() as usize;
        }
    });
    eprintln!("timed steps end");
    let per = |x: f64| 1e3 * x / steps as f64;
    let (ms, cpu_ms) = (per(w.elapsed().as_secs_f64()), per(cpu() - c));
    let load1 = load();
    let k = sim.counters;
    let rate = |now: u64, then: u64| (now - then) as f64 / steps as f64;
    println!(
        "cells={cells} end_cells={} vertices={} threads={threads} dt={} prep_tau={} \
         gen_s={gen_s:.2} gen_cpu_s={gen_cpu:.2} prep_s={prep_s:.1} prep_cpu_s={prep_cpu:.1} \
         prep_steps={} prep_i_to_h={} prep_h_to_i={} force_start={:.1} force_prepared={:.2} \
         warmup={warmup} warm_s={warm_s:.1} warm_cpu_s={warm_cpu:.1} force_warm={warm_force:.2} \
         steps={steps} ms_per_step={ms:.2} cpu_ms_per_step={cpu_ms:.2} us_per_cell_step={:.2} \
         log_dropped_steps={log_dropped} i_to_h_per_step={:.2} h_to_i_per_step={:.2} rejected_per_step={:.2} divisions_per_step={:.3} \
         load_before={load0} load_after={load1} \
         vmhwm_gen_mb={gen_mb:.0} vmhwm_prep_mb={prep_mb:.0} vmhwm_warm_mb={warm_mb:.0} vmhwm_mb={:.0}",
        sim.tissue.mesh.n_cells(),
        sim.tissue.mesh.n_vertices(),
        p.dt,
        if mesh_path.is_some() { 0.0 } else { prep_tau },
        prep.steps,
        prep.i_to_h,
        prep.h_to_i,
        prep.max_force_before,
        prep.max_force,
        1e3 * ms / cells as f64,
        rate(k.i_to_h, before.i_to_h),
        rate(k.h_to_i, before.h_to_i),
        rate(k.rejected_transitions, before.rejected_transitions),
        rate(k.divisions, before.divisions),
        peak_mb(),
    );
}
