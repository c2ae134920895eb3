//! Initial conditions: disordered aggregates by Voronoi tessellation
//! (docs/model.md §9).
//!
//! # Recipe
//!
//! 1. **Packing.** Random sequential addition of hard spheres of diameter
//!    `d = 0.5` ([`AggregateOptions::diameter`]) in a cube `[-h, h]³` at one
//!    sphere per unit volume. The published aggregates used 512 spheres in a
//!    cube of side 8, which is this density; here the cube is sized to the
//!    request: `h = R₀ + margin` (margin 1 by default), with
//!    `R₀ = (3N / 4π)^{1/3} + 0.75` the expected selection radius for `N`
//!    cells (measured: the offset is about the farthest-vertex distance of a
//!    surface cell beyond its generator), so the sphere count is `(2h)³`:
//!    526 for 50 cells (the published 512), 2378 for 500, ≈ 2.4 N for large
//!    `N`. At 50 cells the selection radius comes out ≈ 3, as published.
//!    Cells touching the cube are never used, so the cube only has to hold
//!    every generator whose cell could be selected.
//! 2. **Voronoi tessellation** of the centres, clipped to the cube
//!    (the `voronoi` submodule, our own: see below).
//! 3. **Selection.** Among the cells that do not touch the cube, keep those
//!    whose vertices all lie in the ball `|x| ≤ R` about the cube's centre,
//!    with `R` the `N`-th smallest farthest-vertex distance, so exactly `N`
//!    cells pass.
//! 4. **Surface rebuild.** All faces of a kept cell towards dropped cells
//!    merge into its single exterior face; vertices left with two edges are
//!    removed and their edges merged. Where that would break an invariant of
//!    the tissue (an exterior patch that is a ring or in several pieces, two
//!    faces sharing two edges, a face with fewer than three vertices), cells at
//!    the boundary are added or dropped until none remains
//!    (the `surface` submodule states the local tests, which are necessary
//!    and sufficient, and the repair rule). The repair changes the
//!    count by a few percent, so the selection is redone with the ball's
//!    count corrected by the difference (at most 8 balls, same tessellation)
//!    and the result nearest `N` is kept: usually exactly `N` cells, else a
//!    few cells off (about 1 % at 500 cells and more, a few % at 50).
//! 5. **Rescale** about the centre so the mean cell volume is 1, and check
//!    the result with [`crate::mesh::validate`].
//!
//! # Why our own Voronoi code
//!
//! The surface rebuild is pure combinatorics on the tessellation, so the
//! tessellation must be combinatorially exact and consistent between cells.
//! Each cell is clipped independently, and each vertex is named by the sorted
//! quadruple of the generators (or box walls) whose planes meet there; two
//! cells agree on a vertex by name, not by comparing rounded coordinates. The
//! rare near-degenerate configuration (a vertex within `1e-9` of a cutting
//! plane, i.e. five nearly co-spherical generators, or two cells disagreeing
//! on a shared face) is detected, not guessed:
//! the packing is redrawn from the same random stream (so the result stays a
//! function of the seed), as is a packing whose surface cannot be repaired,
//! up to [`AggregateOptions::max_packings`] times. This needs no geometry
//! crate, and the cost is `O(N)`: each cell meets only the generators
//! within twice its radius, found through a uniform grid. Cells are clipped
//! in parallel (rayon, [`AggregateOptions::parallel`]); they are assembled in
//! index order, so the result does not depend on the thread count.
//!
//! # Determinism
//!
//! Every loop runs in index order; hash maps are used only for lookups. The
//! same options and seed give the same mesh, element by element.

mod packing;
mod surface;
mod voronoi;

use crate::mesh::{validate, Mesh};
use rand::{Rng, SeedableRng};

/// Why an aggregate could not be generated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InitError {
    /// An option is out of range.
    #[error("aggregate option `{key}`: {msg}")]
    Option {
        /// The [`AggregateOptions`] field.
        key: &'static str,
        /// What is wrong with its value.
        msg: String,
    },
    /// The hard spheres do not fit in the cube.
    #[error("random sequential packing placed only {placed} of {wanted} spheres in {draws} draws")]
    Packing {
        /// Spheres placed.
        placed: usize,
        /// Spheres wanted.
        wanted: usize,
        /// Random positions drawn.
        draws: u64,
    },
    /// Every packing tried was degenerate or gave an unrepairable surface.
    #[error("no valid aggregate after {attempts} packings; last: {last}")]
    Failed {
        /// Packings tried ([`AggregateOptions::max_packings`]).
        attempts: usize,
        /// Why the last one failed.
        last: String,
    },
}

/// How to generate an aggregate.
#[derive(Clone, Debug, PartialEq)]
pub struct AggregateOptions {
    /// Requested number of cells (the result is within a few percent).
    pub n_cells: usize,
    /// Hard-sphere diameter of the packing, in units of the mean generator
    /// spacing (one sphere per unit volume). Published: 0.5.
    pub diameter: f64,
    /// Width of the layer of generators between the expected selection ball
    /// and the cube's walls, in the same units.
    pub margin: f64,
    /// How many packings to try before giving up.
    pub max_packings: usize,
    /// Compute Voronoi cells on the rayon thread pool (same result either way).
    pub parallel: bool,
}

impl AggregateOptions {
    /// The published recipe for `n_cells` cells.
    pub fn new(n_cells: usize) -> Self {
        AggregateOptions {
            n_cells,
            diameter: 0.5,
            margin: 1.0,
            max_packings: 20,
            parallel: true,
        }
    }

    fn check(&self) -> Result<(), InitError> {
        let bad = |key, msg: &str| {
            Err(InitError::Option {
                key,
                msg: msg.to_string(),
            })
        };
        if self.n_cells < MIN_CELLS || self.n_cells > MAX_CELLS {
            return Err(InitError::Option {
                key: "n_cells",
                msg: format!("{} is outside {MIN_CELLS}..={MAX_CELLS}", self.n_cells),
            });
        }
        if !(self.diameter >= 0.0 && self.diameter < 0.8) {
            return bad("diameter", "must be in [0, 0.8) (RSA jams near 0.9)");
        }
        if !(self.margin >= 0.5 && self.margin <= 10.0) {
            return bad("margin", "must be in [0.5, 10]");
        }
        if self.max_packings == 0 {
            return bad("max_packings", "must be at least 1");
        }
        Ok(())
    }
}

/// Fewest cells accepted (generation is tested down to this size; smaller
/// aggregates are all surface and rarely valid).
pub const MIN_CELLS: usize = 10;
/// Most cells accepted (peak memory is about 13 kB per cell).
pub const MAX_CELLS: usize = 2_000_000;

/// Facts about a generated aggregate.
#[derive(Clone, Debug, PartialEq)]
pub struct AggregateInfo {
    /// Packings drawn (the last one succeeded).
    pub packings: usize,
    /// Spheres in the packing.
    pub spheres: usize,
    /// Half-side of the cube, before rescaling.
    pub half_side: f64,
    /// Selection radius `R`, before rescaling.
    pub radius: f64,
    /// Cells added by the surface repair.
    pub added: usize,
    /// Cells dropped by the surface repair.
    pub dropped: usize,
    /// Length scale applied to reach unit mean cell volume.
    pub scale: f64,
}

/// A disordered aggregate of about `n_cells` cells, from `seed`, by the
/// published recipe (see the module docs).
pub fn generate(n_cells: usize, seed: u64) -> Result<Mesh, InitError> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    generate_with(&AggregateOptions::new(n_cells), &mut rng).map(|(m, _)| m)
}

/// A disordered aggregate drawn with `rng`, and facts about how it was made.
pub fn generate_with(
    opts: &AggregateOptions,
    rng: &mut impl Rng,
) -> Result<(Mesh, AggregateInfo), InitError> {
    opts.check()?;
    let n = opts.n_cells as f64;
    let r0 = (3.0 * n / (4.0 * std::f64::consts::PI)).cbrt() + 0.75;
    let h = r0 + opts.margin;
    let spheres = (8.0 * h * h * h).round() as usize;
    let mut last = String::new();
    for attempt in 1..=opts.max_packings {
        let pts = packing::rsa(spheres, h, opts.diameter, rng)?;
        let t = match voronoi::tessellate(&pts, h, opts.parallel) {
            Ok(t) => t,
            Err(d) => {
                last = format!(
                    "degenerate Voronoi tessellation at generator {}",
                    d.generator
                );
                continue;
            }
        };
        let built = select(&t, opts.n_cells);
        let (mut m, radius, added, dropped) = match built {
            Ok(x) => x,
            Err(e) => {
                last = e;
                continue;
            }
        };
        let scale = rescale(&mut m);
        if let Err(e) = validate(&m) {
            last = format!("the rebuilt tissue is invalid: {e}");
            continue;
        }
        let info = AggregateInfo {
            packings: attempt,
            spheres,
            half_side: h,
            radius,
            added,
            dropped,
            scale,
        };
        return Ok((m, info));
    }
    Err(InitError::Failed {
        attempts: opts.max_packings,
        last,
    })
}

/// The repaired selection whose final count is nearest `n_cells`: the repair
/// changes the count a little, so the ball's count is corrected by the
/// difference and the selection redone (a few times at most, same
/// tessellation). Returns the mesh, radius, and cells added and dropped.
fn select(t: &voronoi::Tessellation, n_cells: usize) -> Result<(Mesh, f64, usize, usize), String> {
    let mut tried: Vec<usize> = Vec::new();
    let mut best: Option<(usize, surface::Selection, f64)> = None;
    let mut last_err = String::new();
    let mut ask = n_cells;
    for _ in 0..8 {
        if tried.contains(&ask) {
            ask += 1;
        }
        tried.push(ask);
        let (mut sel, radius) = surface::Selection::ball(t, ask)?;
        if let Err(e) = sel.repair() {
            // A different ball (one more cell) has a different surface.
            last_err = e;
            ask += 1;
            continue;
        }
        let got = sel.kept.iter().filter(|&&k| k).count();
        let miss = got.abs_diff(n_cells);
        if best.as_ref().is_none_or(|b| miss < b.0) {
            best = Some((miss, sel, radius));
        }
        if miss <= (n_cells / 200).max(1) {
            break;
        }
        ask = (ask + n_cells).saturating_sub(got).max(MIN_CELLS);
    }
    let Some((_, sel, radius)) = best else {
        return Err(last_err);
    };
    let m = sel.build()?;
    Ok((m, radius, sel.added, sel.dropped))
}

/// Scale positions about the origin to unit mean cell volume; returns the scale.
fn rescale(m: &mut Mesh) -> f64 {
    let n = m.n_cells();
    let total: f64 = m.cells().map(|c| crate::geometry::cell_volume(m, c)).sum();
    if n == 0 || total.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return 1.0;
    }
    let s = (n as f64 / total).cbrt();
    for p in m.positions_mut() {
        *p *= s;
    }
    s
}
