//! Times the force kernel alone: `cargo run --release --example kernel -- MESH STEPS`.
use spheroid::energy::{EnergyParams, Mechanics};
use spheroid::mesh::Vec3;
use spheroid::tissue::Tissue;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).expect("usage: kernel MESH STEPS");
    let steps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    let mesh = spheroid::io::vt3d::read(std::path::Path::new(path)).expect("mesh");
    let t = Tissue::new(mesh, 1.0);
    let p = EnergyParams::default();
    let mut mech = Mechanics::new();
    mech.prepare(&t, &p);
    let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
    let start = Instant::now();
    let mut e = 0.0;
    for _ in 0..steps {
        e += mech.forces(&t, &p, &mut f).total();
    }
    let el = start.elapsed().as_secs_f64();
    // FNV-1a over the force bits: the same number means bitwise the same forces.
    let mut h: u64 = 0xcbf29ce484222325;
    for x in f.iter().flat_map(|v| v.iter()) {
        h ^= x.to_bits();
        h = h.wrapping_mul(0x100000001b3);
    }
    println!(
        "{} cells: {:.1} us per force evaluation (energy {e:.6e}, force hash {h:016x})",
        t.mesh.n_cells(),
        1e6 * el / steps as f64
    );
}
