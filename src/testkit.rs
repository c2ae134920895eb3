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

/// The smooth relaxation of the integrator convergence tests: the fixture
/// with preferred volumes drawn in `[1, 1.5)` (seed 1), zero line tension and
/// weak uniform face tensions `Γ = 0.1`, so it relaxes without rearranging
/// for a while.
pub fn relaxing50() -> (Tissue, crate::energy::EnergyParams) {
    let mut t = crate::biology::new_tissue(fixture50_mesh(), 0.0, 1);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
    for x in t.target_volume.iter_mut() {
        *x = 1.0 + 0.5 * rng.random::<f64>();
    }
    let g = 0.1;
    let p = crate::energy::EnergyParams {
        gamma_surface: g,
        gamma_bulk: g,
        gamma_lni: g,
        ..crate::energy::EnergyParams::default()
    };
    (t, p)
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
    summary.as_object_mut().unwrap().remove("cpu_seconds");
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

/// One cell bounded by a subdivided icosahedron (`levels` times) on the unit
/// sphere, stretched by `axes` (`[1.0; 3]`: the sphere).
pub fn icosphere(levels: usize, axes: [f64; 3]) -> Mesh {
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    let mut pos: Vec<Vec3> = [
        (-1.0, g, 0.0),
        (1.0, g, 0.0),
        (-1.0, -g, 0.0),
        (1.0, -g, 0.0),
        (0.0, -1.0, g),
        (0.0, 1.0, g),
        (0.0, -1.0, -g),
        (0.0, 1.0, -g),
        (g, 0.0, -1.0),
        (g, 0.0, 1.0),
        (-g, 0.0, -1.0),
        (-g, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut tris: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid: std::collections::BTreeMap<(usize, usize), usize> =
            std::collections::BTreeMap::new();
        let mut m = |a: usize, b: usize, pos: &mut Vec<Vec3>| -> usize {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                pos.push(((pos[a] + pos[b]) / 2.0).normalize());
                pos.len() - 1
            })
        };
        let mut next = Vec::with_capacity(4 * tris.len());
        for [a, b, c] in tris {
            let (ab, bc, ca) = (m(a, b, &mut pos), m(b, c, &mut pos), m(c, a, &mut pos));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        tris = next;
    }
    for p in &mut pos {
        *p = Vec3::new(axes[0] * p.x, axes[1] * p.y, axes[2] * p.z);
    }
    let faces: Vec<(Vec<usize>, usize, Option<usize>)> =
        tris.iter().map(|t| (t.to_vec(), 0, None)).collect();
    Mesh::from_polygons(pos, &faces, 1).unwrap()
}
