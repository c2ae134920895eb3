//! Shared fixtures for the tests and benchmarks (not part of the simulator):
//! the project's own relaxed 50-cell aggregate (`tests/data/relaxed50.vt3d`),
//! seeded perturbations of a tissue, and a block of unit cubes.
//!
//! The functions panic when the fixture is missing: they serve tests only.
use crate::mesh::{Mesh, Vec3};
use crate::tissue::Tissue;
use rand::{RngExt, SeedableRng};
use std::path::Path;

/// The project's 50-cell fixture, a generated aggregate relaxed to rest, made
/// by `spheroid init --cells 50 --seed 14 --out tests/data/relaxed50.vt3d`
/// (50 cells: 232 vertices, 464 edges, 283 faces; 45 surface cells; cell
/// volumes 0.967–0.988; `tests/fixture.rs` checks that the command still
/// makes it).
pub const FIXTURE50: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/relaxed50.vt3d");

/// The command-line arguments of `spheroid` that made [`FIXTURE50`].
pub const FIXTURE50_COMMAND: [&str; 5] = ["init", "--cells", "50", "--seed", "14"];

/// The 50-cell fixture's mesh.
pub fn fixture50_mesh() -> Mesh {
    crate::io::vt3d::read(Path::new(FIXTURE50))
        .unwrap_or_else(|e| panic!("test fixture {FIXTURE50}: {e}"))
}

/// The 50-cell fixture as a tissue (every `γ_e = 1`, every `V0 = 1`;
/// layers and face classes at `λ = 1`).
pub fn fixture50() -> Tissue {
    crate::biology::new_tissue(fixture50_mesh(), 1.0, 1)
}

/// Move every vertex by a uniform random vector in `[−amp/2, amp/2]³`.
pub fn jiggle(t: &mut Tissue, amp: f64, seed: u64) {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    jiggle_with(t, amp, &mut rng);
}

fn jiggle_with(t: &mut Tissue, amp: f64, rng: &mut rand_pcg::Pcg64) {
    for v in t.mesh.vertices().collect::<Vec<_>>() {
        let d = Vec3::new(
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
        );
        t.mesh.positions_mut()[v.idx()] += amp * d;
    }
}

/// [`jiggle`], then preferred volumes uniform in `[1, 2)` and edge tensions
/// uniform in `[0.5, 1.5)`: every energy term away from its symmetric values.
pub fn perturb(t: &mut Tissue, amp: f64, seed: u64) {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    jiggle_with(t, amp, &mut rng);
    for x in t.target_volume.iter_mut() {
        *x = 1.0 + rng.random::<f64>();
    }
    for x in t.edge_tension.iter_mut() {
        *x = 0.5 + rng.random::<f64>();
    }
}

/// The files of a finished run folder that a seed fixes, by relative path:
/// tables, pictures, snapshots and the final tissue, plus `summary.json`
/// without its wall time. (`config.toml` is left out: it names the folder's
/// own settings, such as the thread count.)
pub fn run_results(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let read = |p: &Path| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut out = std::collections::BTreeMap::new();
    // The files a run writes when it ends (`summary.json` is read below) and
    // its tables.
    let finals = crate::run::FINAL_FILES
        .into_iter()
        .filter(|&n| n != "summary.json");
    for name in finals.chain(["timeseries.csv", "sides.csv", "snapshots.pvd"]) {
        out.insert(name.to_string(), read(&dir.join(name)));
    }
    let snapshots = dir.join("snapshots");
    for e in
        std::fs::read_dir(&snapshots).unwrap_or_else(|e| panic!("{}: {e}", snapshots.display()))
    {
        let p = e.unwrap().path();
        let name = format!("snapshots/{}", p.file_name().unwrap().to_string_lossy());
        out.insert(name, read(&p));
    }
    let mut summary: serde_json::Value =
        serde_json::from_slice(&read(&dir.join("summary.json"))).unwrap();
    summary.as_object_mut().unwrap().remove("wall_seconds");
    out.insert("summary.json".into(), summary.to_string().into_bytes());
    out
}

/// An `n × n × n` block of unit cubes; cell `(i, j, k)` has index `i + n(j + n k)`.
pub fn cube_block(n: usize) -> Mesh {
    let q = n + 1;
    let vid = |i: usize, j: usize, k: usize| i + q * (j + q * k);
    let mut pos = Vec::new();
    for k in 0..q {
        for j in 0..q {
            for i in 0..q {
                pos.push(Vec3::new(i as f64, j as f64, k as f64));
            }
        }
    }
    let cid = |i: usize, j: usize, k: usize| i + n * (j + n * k);
    let mut faces = Vec::new();
    // Faces normal to each axis at every grid plane; the loop's normal
    // points along +axis, out of the cell below and into the cell above.
    for axis in 0..3 {
        for a in 0..=n {
            for b in 0..n {
                for c in 0..n {
                    let at = |u: usize, v: usize| match axis {
                        0 => vid(a, b + u, c + v),
                        1 => vid(c + v, a, b + u),
                        _ => vid(b + u, c + v, a),
                    };
                    let cell = |x: usize| match axis {
                        0 => cid(x, b, c),
                        1 => cid(c, x, b),
                        _ => cid(b, c, x),
                    };
                    let loop_ = vec![at(0, 0), at(1, 0), at(1, 1), at(0, 1)];
                    let below = (a > 0).then(|| cell(a - 1));
                    let above = (a < n).then(|| cell(a));
                    match (below, above) {
                        (Some(i), o) => faces.push((loop_, i, o)),
                        (None, Some(o)) => faces.push((loop_.into_iter().rev().collect(), o, None)),
                        (None, None) => unreachable!(),
                    }
                }
            }
        }
    }
    Mesh::from_polygons(pos, &faces, n * n * n).unwrap()
}
