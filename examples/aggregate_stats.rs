//! Facts about starting aggregates, side by side: cell count, surface cells,
//! cell-volume spread, the aggregate's reduced volume `v`, the exterior
//! faces' side numbers and the largest vertex force under the default
//! mechanics. Used for the table of generated, relaxed aggregates in
//! benches/results/relax/ and to compare them with a user's own aggregate.
//!
//! `cargo run --release --example aggregate_stats -- MESH.vt3d [MESH …]`
use spheroid::analysis::{reduced_volume, side_distribution, side_histogram};
use spheroid::geometry::cell_volume;
use spheroid::io::config::Config;
use spheroid::sim::SimParams;
use std::path::Path;

fn main() {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() {
        eprintln!("usage: aggregate_stats MESH.vt3d [MESH …]");
        std::process::exit(2);
    }
    let cfg = Config::load(None, &[]).expect("the default configuration");
    let p = SimParams::from_config(&cfg);
    println!(
        "mesh,cells,vertices,surface_cells,vol_min,vol_max,vol_mean,vol_sd,v,ext_faces,mean_sides,f4,f5,f6,f7,f8plus,max_force"
    );
    for path in paths {
        let m = match spheroid::io::vt3d::read(Path::new(&path)) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("{path}: {e}");
                std::process::exit(2);
            }
        };
        let vols: Vec<f64> = m.cells().map(|c| cell_volume(&m, c)).collect();
        let n = vols.len() as f64;
        let mean = vols.iter().sum::<f64>() / n;
        let sd = (vols.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let (lo, hi) = vols
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let surface = m.cells().filter(|&c| m.is_surface_cell(c)).count();
        let total: usize = side_histogram(&m).values().sum();
        let dist = side_distribution(&m);
        let frac = |k: usize| dist.get(&k).copied().unwrap_or(0.0);
        let f8: f64 = dist.range(8..).map(|(_, &f)| f).sum();
        let mean_sides: f64 = dist.iter().map(|(&k, &f)| k as f64 * f).sum();
        let t =
            spheroid::biology::new_tissue(m.clone(), cfg.activity.gamma0, cfg.proliferation.lambda);
        let (fmax, _) = spheroid::relax::max_force(&t, &p);
        println!(
            "{path},{},{},{surface},{lo:.4},{hi:.4},{mean:.4},{sd:.4},{:.4},{total},{mean_sides:.3},{:.3},{:.3},{:.3},{:.3},{f8:.3},{fmax:.2}",
            m.n_cells(),
            m.n_vertices(),
            reduced_volume(&m),
            frac(4),
            frac(5),
            frac(6),
            frac(7),
        );
    }
}
