//! The aggregate generator: valid tissues of the requested size, unit mean
//! cell volume, one exterior face per surface cell, reproducible from the seed.

use rand::SeedableRng;
use spheroid::geometry::cell_volume;
use spheroid::init::{generate, generate_with, AggregateOptions, InitError};
use spheroid::io::vt3d;
use spheroid::mesh::validate;
use std::time::Instant;

fn check_aggregate(n: usize, seed: u64) -> String {
    let t0 = Instant::now();
    let m = generate(n, seed).unwrap_or_else(|e| panic!("N = {n}, seed {seed}: {e}"));
    let dt = t0.elapsed().as_secs_f64();
    validate(&m).unwrap_or_else(|e| panic!("N = {n}, seed {seed}: {e}"));
    let nc = m.n_cells();
    assert!(
        (nc as f64 - n as f64).abs() <= 0.2 * n as f64,
        "N = {n}, seed {seed}: {nc} cells"
    );
    let vols: Vec<f64> = m.cells().map(|c| cell_volume(&m, c)).collect();
    let mean = vols.iter().sum::<f64>() / nc as f64;
    assert!((mean - 1.0).abs() < 0.01, "N = {n}: mean volume {mean}");
    // No sliver cells (the generator rejects < 0.1 before its rescale ≥ 1).
    let min = vols.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(min > 0.1, "N = {n}: smallest cell volume {min}");
    let mut surface = 0;
    for c in m.cells() {
        let k = m.exterior_faces_of(c).count();
        assert!(k <= 1, "N = {n}: {c} has {k} exterior faces");
        surface += k;
    }
    assert!(surface > 0 && surface < nc);
    let text = vt3d::to_string(&m);
    assert_eq!(
        text,
        vt3d::to_string(&generate(n, seed).unwrap()),
        "N = {n}: not reproducible"
    );
    assert_ne!(
        text,
        vt3d::to_string(&generate(n, seed + 1).unwrap()),
        "N = {n}: seed ignored"
    );
    format!(
        "N = {n}: {nc} cells, {} vertices, {} edges, {} faces, {surface} surface cells, {dt:.3} s",
        m.n_vertices(),
        m.n_edges(),
        m.n_faces()
    )
}

#[test]
fn aggregate_of_50() {
    println!("{}", check_aggregate(50, 1));
}

#[test]
fn aggregate_of_500() {
    println!("{}", check_aggregate(500, 2));
}

#[test]
fn aggregate_of_5000() {
    println!("{}", check_aggregate(5000, 3));
}

#[test]
fn many_small_aggregates_are_valid() {
    for seed in 100..120 {
        let m = generate(50, seed).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        validate(&m).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        assert!(
            (40..=60).contains(&m.n_cells()),
            "seed {seed}: {} cells",
            m.n_cells()
        );
    }
}

#[test]
fn parallel_and_serial_runs_agree() {
    let mut o = AggregateOptions::new(800);
    let (a, ia) = generate_with(&o, &mut rand_pcg::Pcg64::seed_from_u64(9)).unwrap();
    o.parallel = false;
    let (b, ib) = generate_with(&o, &mut rand_pcg::Pcg64::seed_from_u64(9)).unwrap();
    assert_eq!(ia, ib);
    assert_eq!(vt3d::to_string(&a), vt3d::to_string(&b));
}

#[test]
fn bad_options_are_errors() {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(0);
    assert!(matches!(
        generate(3, 0),
        Err(InitError::Option { key: "n_cells", .. })
    ));
    let mut o = AggregateOptions::new(50);
    o.diameter = f64::NAN;
    assert!(matches!(
        generate_with(&o, &mut rng),
        Err(InitError::Option {
            key: "diameter",
            ..
        })
    ));
}

/// Sizes and timings for the report: `cargo test --release --test init -- --ignored --nocapture`.
#[test]
#[ignore]
fn report_sizes_and_timings() {
    for (n, seed) in [(50, 1), (500, 2), (5000, 3), (50_000, 4)] {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let t0 = Instant::now();
        let (m, info) = generate_with(&AggregateOptions::new(n), &mut rng).unwrap();
        let dt = t0.elapsed().as_secs_f64();
        let surface = m.cells().filter(|&c| m.is_surface_cell(c)).count();
        println!(
            "N = {n}: {} cells, {} V, {} E, {} F, {surface} surface; {dt:.3} s; {info:?}",
            m.n_cells(),
            m.n_vertices(),
            m.n_edges(),
            m.n_faces()
        );
    }
}
