//! Times the force kernel alone: `cargo run --release --example bench_kernel -- MESH STEPS`
//! (MESH a `.vt3d`, a snapshot `.vtu`, or `gen:N` for a generated, unrelaxed
//! aggregate of about N cells),
//! or whole explicit steps (forces + update, `dt = 1e-7`) with a third argument
//! `step` (or the flattening of the topology with `prepare`). Prints the fastest and the median of ten batches and a hash of the
//! forces' bits (equal hashes: bitwise equal forces). `THREADS=2` runs the
//! parallel passes in a pool of two threads; `RENUMBER=1` renumbers the
//! tissue along the Z-order curve first.
use spheroid::energy::{EnergyParams, Mechanics};
use spheroid::mesh::Vec3;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).expect("usage: bench_kernel MESH STEPS");
    let steps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    let gen = path.strip_prefix("gen:").and_then(|n| n.parse().ok());
    let path = std::path::Path::new(path);
    let mesh = match gen {
        Some(cells) => spheroid::init::generate(cells, 1).map_err(|e| e.to_string()),
        None => spheroid::io::read_mesh(path).map_err(|e| e.to_string()),
    }
    .expect("mesh");
    let mut t = spheroid::biology::new_tissue(mesh, 1.0, 1);
    // RENUMBER=1: store the tissue along the Z-order curve first, as the run
    // loop does every `mesh.renumber_every` steps.
    if std::env::var("RENUMBER").is_ok_and(|s| s == "1") {
        t.renumber_spatially();
    }
    let whole_steps = args.get(3).map(String::as_str) == Some("step");
    if args.get(3).map(String::as_str) == Some("prepare") {
        // Full rebuilds of the flat topology: the mesh read and every face
        // laid out again.
        let mut mech = Mechanics::new();
        let p = EnergyParams::default();
        let start = Instant::now();
        for _ in 0..steps {
            mech.forget_layout();
            mech.prepare(&t, &p);
        }
        let us = 1e6 * start.elapsed().as_secs_f64() / steps as f64;
        println!("{} cells: {us:.1} us per full prepare", t.mesh.n_cells());
        return;
    }
    let mut stepper = spheroid::integrate::Explicit::new();
    let p = EnergyParams::default();
    let mut mech = Mechanics::new();
    // THREADS=n: evaluate with the parallel passes in a pool of n threads.
    let threads: usize = std::env::var("THREADS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    mech.parallel = threads > 1;
    let pool = spheroid::sys::thread_pool(threads).expect("thread pool");
    mech.prepare(&t, &p);
    let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
    // Ten batches: the minimum is the figure least disturbed by other load.
    let mut e = 0.0;
    let mut per_eval = Vec::new();
    pool.install(|| {
        for _ in 0..10 {
            let start = Instant::now();
            for _ in 0..steps.div_ceil(10) {
                if whole_steps {
                    e += stepper
                        .step(&mut t, &mut mech, &p, 1e-7)
                        .expect("step")
                        .total();
                } else {
                    e += mech.forces(&t, &p, &mut f).total();
                }
            }
            per_eval.push(1e6 * start.elapsed().as_secs_f64() / steps.div_ceil(10) as f64);
        }
    });
    per_eval.sort_by(f64::total_cmp);
    // FNV-1a over the force bits: the same number means bitwise the same forces.
    let mut h: u64 = 0xcbf29ce484222325;
    for x in f.iter().flat_map(|v| v.iter()) {
        h ^= x.to_bits();
        h = h.wrapping_mul(0x100000001b3);
    }
    println!(
        "{} cells: {:.1} us per {} (min of 10 batches; median {:.1}) \
         (energy {e:.6e}, force hash {h:016x})",
        t.mesh.n_cells(),
        per_eval[0],
        if whole_steps {
            "explicit step"
        } else {
            "force evaluation"
        },
        per_eval[5]
    );
}
