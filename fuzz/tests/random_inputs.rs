//! The fuzz targets' checks on stable Rust: random mutations (byte flips,
//! insertions, deletions, duplicated ranges, numbers swapped for extreme ones,
//! truncations) of seed inputs, for a bounded time.
//!
//! `cargo test --release --manifest-path fuzz/Cargo.toml -- --ignored` runs
//! each target for `FUZZ_SECONDS` (default 60); the quick test runs a few
//! hundred inputs each.

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;
use std::path::Path;
use std::time::{Duration, Instant};

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

fn seeds(exts: &[&str]) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let dir = root().join("tests/data/hostile");
    let mut names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    names.sort();
    for p in names {
        let ext = p.extension().map(|e| e.to_string_lossy().into_owned());
        if p.is_file() && ext.is_some_and(|e| exts.contains(&e.as_str())) {
            out.push(std::fs::read(&p).unwrap());
        }
    }
    if exts.contains(&"ckpt") {
        // A real checkpoint (whole file, and its payload alone).
        let m = spheroid::io::vt3d::read(&dir.join("valid.vt3d")).unwrap();
        let config = spheroid::io::config::Config::load(None, &[]).unwrap();
        let tissue = spheroid::tissue::Tissue::new(m, 1.0);
        let state = spheroid::run::RunState::new(config, spheroid::sim::Simulation::new(tissue, 1));
        let file = spheroid::io::checkpoint::encode(&state).unwrap();
        out.push(file[32..].to_vec());
        out.push(file);
    }
    if exts.contains(&"toml") {
        out.push(std::fs::read(root().join("configs/default.toml")).unwrap());
    }
    assert!(!out.is_empty());
    out
}

const EXTREMES: [&str; 10] = [
    "0", "-1", "4294967295", "18446744073709551616", "nan", "inf", "-0", "1e308", "1e-320",
    "99999999999",
];

fn mutate(input: &[u8], rng: &mut Pcg64) -> Vec<u8> {
    let mut v = input.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        let n = v.len();
        match rng.random_range(0..6) {
            0 if n > 0 => {
                let i = rng.random_range(0..n);
                v[i] ^= 1 << rng.random_range(0..8);
            }
            1 => {
                let i = rng.random_range(0..=n);
                v.insert(i, rng.random());
            }
            2 if n > 0 => {
                let a = rng.random_range(0..n);
                let b = (a + rng.random_range(1..=64)).min(n);
                v.drain(a..b);
            }
            3 if n > 0 => {
                let a = rng.random_range(0..n);
                let b = (a + rng.random_range(1..=256)).min(n);
                let chunk = v[a..b].to_vec();
                let at = rng.random_range(0..=v.len());
                v.splice(at..at, chunk);
            }
            4 if n > 0 => {
                // Replace a run of digits by an extreme number.
                let i = rng.random_range(0..n);
                if let Some(s) = (i..n).find(|&k| v[k].is_ascii_digit()) {
                    let e = (s..n).find(|&k| !v[k].is_ascii_digit()).unwrap_or(n);
                    let x = EXTREMES[rng.random_range(0..EXTREMES.len())].as_bytes();
                    v.splice(s..e, x.iter().copied());
                }
            }
            5 if n > 0 => v.truncate(rng.random_range(0..n)),
            _ => {}
        }
    }
    v
}

fn drive(target: fn(&[u8]), exts: &[&str], budget: Duration, max_inputs: usize) -> usize {
    let seeds = seeds(exts);
    let mut rng = Pcg64::seed_from_u64(0x5eed);
    let t0 = Instant::now();
    let mut n = 0;
    for s in &seeds {
        target(s);
    }
    while n < max_inputs && t0.elapsed() < budget {
        let s = &seeds[rng.random_range(0..seeds.len())];
        let input = mutate(s, &mut rng);
        target(&input);
        n += 1;
    }
    n
}

fn budget() -> Duration {
    let s = std::env::var("FUZZ_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(60);
    Duration::from_secs(s)
}

#[test]
fn quick_random_inputs_for_every_target() {
    let b = Duration::from_secs(20);
    drive(spheroid_fuzz::vt3d, &["vt3d"], b, 300);
    drive(spheroid_fuzz::vtu, &["vtu"], b, 300);
    drive(spheroid_fuzz::config, &["toml"], b, 300);
    drive(spheroid_fuzz::checkpoint, &["ckpt"], b, 300);
}

#[test]
#[ignore = "long: FUZZ_SECONDS per target"]
fn fuzz_vt3d() {
    let n = drive(spheroid_fuzz::vt3d, &["vt3d"], budget(), usize::MAX);
    eprintln!("vt3d: {n} inputs");
}

#[test]
#[ignore = "long: FUZZ_SECONDS per target"]
fn fuzz_vtu() {
    let n = drive(spheroid_fuzz::vtu, &["vtu"], budget(), usize::MAX);
    eprintln!("vtu: {n} inputs");
}

#[test]
#[ignore = "long: FUZZ_SECONDS per target"]
fn fuzz_config() {
    let n = drive(spheroid_fuzz::config, &["toml"], budget(), usize::MAX);
    eprintln!("config: {n} inputs");
}

#[test]
#[ignore = "long: FUZZ_SECONDS per target"]
fn fuzz_checkpoint() {
    let n = drive(spheroid_fuzz::checkpoint, &["ckpt"], budget(), usize::MAX);
    eprintln!("checkpoint: {n} inputs");
}
