//! The direct step's solve: `(shift·I + M) Δr = F` with `M = D + 2κ G Gᵀ`,
//! by Woodbury,
//! ```text
//! (D' + 2κGGᵀ)⁻¹ = D'⁻¹ − D'⁻¹ G S⁻¹ Gᵀ D'⁻¹,   S = I/(2κ) + Gᵀ D'⁻¹ G,
//! ```
//! `D' = shift·I + D`. Nothing of `B` outside the clusters is assembled: `D`'s
//! blocks (one per cluster of short-edge vertices, 3×3 for every other
//! vertex) are built straight from the edges and from the faces with a corner
//! in a cluster of two or more ([`super::StepMatrix::fill_within`] is the
//! reference assembly of the same matrix, over `B`'s whole pattern).
//!
//! `S` (cells × cells, two cells coupled where they touch a common cluster)
//! is formed row by row as a sparse product (Gustavson: a dense accumulator
//! and the list of touched columns, no sorting) and solved by conjugate
//! gradients with its diagonal as the preconditioner, to a relative residual
//! of [`S_TOL`] ([`SSolver::Cg`]), or factorized by faer's sparse Cholesky
//! on a symbolic analysis kept across steps ([`SSolver::Cholesky`],
//! [`super::cholesky`]). Which one is cheaper is measured by `spheroid
//! bench-solver` (docs/integrators.md, "Solving S").
//!
//! The pattern comes in two parts, so that a step whose partition moved (at
//! most steps of a growing tissue some edge crosses `merge·ℓ_th`) rebuilds
//! only what the clusters of two or more vertices touch:
//! - **the layout's part**, kept while the layout stays: every vertex's own
//!   3×3 block (at `9d` in `blk`), `G` restricted to a lone vertex (its row of
//!   `G` as it is), `S`'s pattern (two cells coupled where they share a
//!   vertex, both triangles by rows, the diagonal first) and the entries of
//!   each vertex's cell pairs;
//! - **the partition's part**: the clusters of two or more vertices (*multi*
//!   clusters), their dense blocks after the lone ones in `blk`, their cells
//!   and `G` restricted to them, their cell pairs' entries (in `S`'s pattern,
//!   or extra entries for the cells they couple that share no vertex), the
//!   edges and faces with a vertex in one. A vertex in a multi cluster keeps
//!   its lone slots, unused while it is there.
//!
//! Each step refills the values. Every loop runs in a fixed order, so a step
//! is bitwise reproducible.

use super::cholesky::{SCholesky, SEntries};
use super::clusters::Clusters;
use super::gauss_newton::{edge_piece, FaceGn, Layout, Pieces, StepMatrix};
use super::pcg::Pcg;
use super::SSolver;
use crate::energy::EnergyParams;
use crate::tissue::Tissue;
use nalgebra::{DMatrix, Matrix3};
use std::collections::HashMap;

/// CG on `S` stops at `‖S w − u‖ ≤ S_TOL ‖u‖`.
pub const S_TOL: f64 = 1e-8;
/// CG iterations on `S` before the trial fails.
pub const S_MAX_ITER: u32 = 2000;

const NONE: u32 = u32::MAX;

/// `blk[at..]` (a `3×3` block of a column-major matrix of order `m`, at
/// `(at, m)` from [`Direct`]'s `diag` or `off`) `+= scale · q`.
#[inline]
fn add_at(blk: &mut [f64], (at, m): (usize, usize), q: &Matrix3<f64>, scale: f64) {
    let b = &mut blk[at..at + 2 * m + 3];
    for s in 0..3 {
        for r in 0..3 {
            b[s * m + r] += scale * q[(r, s)];
        }
    }
}

/// Memory of the direct step's structures per cell (layout, `G`, `D`'s
/// blocks, `S`, the second evaluation), on top of an explicit run's
/// (`io::config::MEMORY_BYTES_PER_CELL`; the sum is
/// `io::config::memory_for_direct_step`). Measured by
/// `spheroid bench-solver` (its `peak_rss_mb` column): a peak resident set of 430 MB at
/// 10,017 cells for the whole process (generation, relaxation, the tissue's
/// copies and the step), 43 KB per cell in all; with the explicit run's
/// 24 KiB, 32 KiB more per cell covers it with room.
pub const BYTES_PER_CELL: u64 = 32 * 1024;

/// The direct step's matrix and its Woodbury solve.
#[derive(Debug, Default)]
pub struct Direct {
    // The layout's part.
    /// The layout's id the layout's part was built for.
    base_of: Option<u64>,
    /// Unknown triples (vertices) and cells of that layout.
    nv: usize,
    nc: usize,
    /// `S`'s pattern: per cell the cells it shares a vertex with (itself
    /// first), both triangles.
    s_ptr: Vec<u32>,
    s_col: Vec<u32>,
    /// Per vertex, for each pair `a ≤ b` of its cells (row-major upper, in
    /// the order of its row of `G`), the entries `(a, b)` and `(b, a)`.
    lpair_ptr: Vec<usize>,
    lpair: Vec<[u32; 2]>,
    // The partition's part.
    pattern_roots: Vec<u32>,
    /// The multi clusters (per vertex its cluster and place, `NONE` for a
    /// lone one; per cluster its vertices, ascending). Multi cluster `c`
    /// has its block at `mblk_ptr[c]` in `blk`, its cells
    /// `mclc[mclc_ptr[c]..]`, `G` restricted to it (`3k × q`, column-major)
    /// from triple `mgc_ptr[c]` of `gc`, its cell pairs' entries
    /// `mpair[mpair_ptr[c]..]`.
    mcl: Clusters,
    mblk_ptr: Vec<usize>,
    mclc_ptr: Vec<u32>,
    mclc: Vec<u32>,
    mgc_ptr: Vec<usize>,
    mpair_ptr: Vec<usize>,
    mpair: Vec<[u32; 2]>,
    /// `(value of G, triple of gc)` for the multi clusters' nonzeros.
    mg_patch: Vec<(u32, u32)>,
    /// Entries of `S` outside its pattern (cells coupled only through a
    /// multi cluster), both triangles: rows and columns; their values follow
    /// the pattern's in `s_val`.
    sx_row: Vec<u32>,
    sx_col: Vec<u32>,
    /// Per edge where its piece goes in `blk`: the blocks `(a, a)`, `(b, b)`,
    /// `(a, b)` and `(b, a)` (the last two `NONE` across clusters), and the
    /// orders of `a`'s and `b`'s clusters; the edges changed from the
    /// lone-vertex entries (restored at the next partition).
    edge_at: Vec<[u32; 6]>,
    edge_patched: Vec<u32>,
    /// The faces with a corner in a multi cluster, and per face its corner
    /// pairs `(i, j)` in one cluster with where their block starts in `blk`
    /// and the cluster's order: `[at, m, i, j]`, in row-major order.
    area_faces: Vec<u32>,
    area_ptr: Vec<u32>,
    area_at: Vec<[u32; 4]>,
    /// Patterns built (the layout or the partition changed).
    pub pattern_builds: u64,
    // Values.
    /// `D`'s blocks without the shift (lone, then multi), and the inverses
    /// of the blocks with the shift.
    blk: Vec<f64>,
    inv: Vec<f64>,
    /// `G` by cluster (lone part, then multi part) and `D'⁻¹` times it.
    gc: Vec<f64>,
    yc: Vec<f64>,
    /// `S`'s values (pattern, then extra entries); its inverse diagonal.
    s_val: Vec<f64>,
    s_dinv: Vec<f64>,
    two_kappa: f64,
    // Scratch.
    edge_q: Vec<Option<Matrix3<f64>>>,
    gn: FaceGn,
    at_col: Vec<u32>,
    y: Vec<f64>,
    w: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
    pcg: Pcg,
    /// The Cholesky of `S` on its kept analysis, and whether it has taken
    /// the current pattern of `S`.
    chol: SCholesky,
    chol_has_pattern: bool,
    /// How `S` was solved at the last factor.
    solver: Option<SSolver>,
    /// Largest cluster (vertices) of the last assembly.
    pub largest_cluster: usize,
}

impl Direct {
    /// Stored nonzeros of `S`'s lower triangle with the diagonal (both
    /// triangles are stored).
    pub fn nnz_s(&self) -> usize {
        (self.s_col.len() + self.sx_row.len() + self.nc) / 2
    }

    /// Stored values of `D`'s blocks (every vertex's own, and the multi
    /// clusters').
    pub fn nnz_d(&self) -> usize {
        self.blk.len()
    }

    /// Stored nonzeros of the kept pattern of `S`'s Cholesky (lower
    /// triangle; 0 without one).
    pub fn nnz_p(&self) -> usize {
        self.chol.nnz_p()
    }

    /// Stored values of `S`'s Cholesky factor (0 without one).
    pub fn nnz_l(&self) -> usize {
        self.chol.nnz_l()
    }

    /// Symbolic analyses and numeric factorizations of `S` so far.
    pub fn analyses(&self) -> u64 {
        self.chol.analyses
    }

    /// Numeric factorizations of `S` so far.
    pub fn factorizations(&self) -> u64 {
        self.chol.factorizations
    }

    fn n_multi(&self) -> usize {
        self.mblk_ptr.len().saturating_sub(1)
    }

    /// The pattern for the layout `lay` and the clusters `roots`
    /// ([`super::clusters::cluster_roots`]): the layout's part rebuilt when
    /// the layout changed, the partition's part when either changed, nothing
    /// when neither did ([`Direct::assemble`] calls it too).
    pub fn update_pattern(&mut self, lay: &Layout, roots: &[u32]) {
        let new_layout = self.base_of != Some(lay.id());
        if new_layout {
            self.build_base(lay);
            self.base_of = Some(lay.id());
        }
        if new_layout || self.pattern_roots != roots {
            self.build_multi(lay, roots, new_layout);
            self.pattern_roots.clear();
            self.pattern_roots.extend_from_slice(roots);
            self.pattern_builds += 1;
            self.chol_has_pattern = false;
        }
    }

    /// The per-step part: the clusters (`roots`), `D`'s blocks without the
    /// shift, and `G` by cluster. `mat` holds `G` ([`StepMatrix::fill_g`]).
    /// The pattern is brought up to date first ([`Direct::update_pattern`]);
    /// the values are refilled every call.
    pub fn assemble(
        &mut self,
        lay: &Layout,
        mat: &StepMatrix,
        t: &Tissue,
        p: &EnergyParams,
        pieces: Pieces,
        roots: &[u32],
    ) {
        self.two_kappa = mat.two_kappa;
        self.update_pattern(lay, roots);
        // D's blocks: the edge pieces, and the face-area pieces of the faces
        // with a corner in a multi cluster, inside the clusters.
        self.blk.fill(0.0);
        let pos = &mat.dof_pos;
        let at = |d: u32| pos[d as usize];
        if pieces.edges {
            // In two passes, each with few scattered accesses: the pieces in
            // the edges' order, then their sums into the blocks (in the same
            // order, to the same bits).
            self.edge_q.clear();
            for (k, &e) in lay.edges.iter().enumerate() {
                let [a, b] = lay.edge_ends[k];
                self.edge_q.push(edge_piece(
                    t.edge_tension[e.idx()],
                    at(b) - at(a),
                    pieces.cone_below,
                ));
            }
            for (q, tg) in self.edge_q.iter().zip(&self.edge_at) {
                let Some(q) = q else {
                    continue;
                };
                add_at(&mut self.blk, (tg[0] as usize, tg[4] as usize), q, 1.0);
                add_at(&mut self.blk, (tg[1] as usize, tg[5] as usize), q, 1.0);
                if tg[2] != NONE {
                    add_at(&mut self.blk, (tg[2] as usize, tg[4] as usize), q, -1.0);
                    add_at(&mut self.blk, (tg[3] as usize, tg[4] as usize), q, -1.0);
                }
            }
        }
        if pieces.area {
            let mut gn = std::mem::take(&mut self.gn);
            for (w, &f) in self.area_faces.iter().enumerate() {
                let f = f as usize;
                let corners = lay.face(f);
                let gamma = p.face_tension(t.face_class[lay.faces[f].idx()]);
                if !gn.compute(corners.len(), |k| at(corners[k]), gamma, pieces.thin_below) {
                    continue;
                }
                let (s, e) = (self.area_ptr[w] as usize, self.area_ptr[w + 1] as usize);
                for &[at, m, i, j] in &self.area_at[s..e] {
                    let q = gn.block(i as usize, j as usize);
                    add_at(&mut self.blk, (at as usize, m as usize), &q, 1.0);
                }
            }
            self.gn = gn;
        }
        // G by cluster: every value of G to its lone vertex's place, then the
        // multi clusters' (the pattern's other entries stay zero).
        for (g, &at) in mat.gval.iter().zip(&lay.g_at) {
            let at = 3 * at as usize;
            self.gc[at..at + 3].copy_from_slice(g.as_slice());
        }
        for &(k, at) in &self.mg_patch {
            let at = 3 * at as usize;
            self.gc[at..at + 3].copy_from_slice(mat.gval[k as usize].as_slice());
        }
    }

    /// The layout's part of the pattern (see the module docs).
    fn build_base(&mut self, lay: &Layout) {
        let (nv, nc) = (lay.vertices.len(), lay.n_cells());
        self.nv = nv;
        self.nc = nc;
        let row = |d: usize| &lay.vg[lay.vg_ptr[d] as usize..lay.vg_ptr[d + 1] as usize];
        // S's pattern row by row (Gustavson: a marker per column, no
        // sorting), the diagonal first; the entries of every vertex's pairs.
        self.lpair_ptr.clear();
        self.lpair_ptr.push(0);
        for d in 0..nv {
            let q = row(d).len();
            self.lpair_ptr.push(self.lpair_ptr[d] + q * (q + 1) / 2);
        }
        self.lpair.clear();
        self.lpair.resize(self.lpair_ptr[nv], [0, 0]);
        self.at_col.clear();
        self.at_col.resize(nc, NONE);
        self.s_ptr.clear();
        self.s_ptr.push(0);
        self.s_col.clear();
        for a in 0..nc {
            let row0 = self.s_col.len();
            self.at_col[a] = row0 as u32;
            self.s_col.push(a as u32);
            // (Cell a's vertices ascending, with a's place in each one's
            // row of G.)
            for k in lay.g_ptr[a] as usize..lay.g_ptr[a + 1] as usize {
                let d = lay.g_row[k] as usize;
                let ja = (lay.g_at[k] - lay.vg_ptr[d]) as usize;
                let cells = row(d);
                for (jb, &(b, _)) in cells.iter().enumerate() {
                    let mut slot = self.at_col[b as usize];
                    if slot == NONE {
                        slot = self.s_col.len() as u32;
                        self.at_col[b as usize] = slot;
                        self.s_col.push(b);
                    }
                    let (lo, hi, side) = if ja <= jb { (ja, jb, 0) } else { (jb, ja, 1) };
                    let p = self.lpair_ptr[d] + lo * cells.len() - lo * (lo + 1) / 2 + hi;
                    self.lpair[p][side] = slot;
                }
            }
            for &b in &self.s_col[row0..] {
                self.at_col[b as usize] = NONE;
            }
            self.s_ptr.push(self.s_col.len() as u32);
        }
        // Every vertex's own block; the edges' lone entries.
        self.blk.clear();
        self.blk.resize(9 * nv, 0.0);
        self.edge_at.clear();
        self.edge_at.extend(
            lay.edge_ends
                .iter()
                .map(|&[a, b]| [9 * a, 9 * b, NONE, NONE, 3, 3]),
        );
        self.edge_patched.clear();
        self.gc.clear();
        self.gc.resize(3 * lay.vg.len(), 0.0);
    }

    /// Where the diagonal block of triple `d` starts in `blk`, with its
    /// cluster's order.
    fn diag(&self, d: u32) -> (usize, usize) {
        let c = self.mcl.of[d as usize];
        if c == NONE {
            return (9 * d as usize, 3);
        }
        let c = c as usize;
        let m = 3 * (self.mcl.ptr[c + 1] - self.mcl.ptr[c]) as usize;
        let l = 3 * self.mcl.loc[d as usize] as usize;
        (self.mblk_ptr[c] + l * m + l, m)
    }

    /// Whether triples `a` and `b` lie in one cluster.
    fn together(&self, a: u32, b: u32) -> bool {
        a == b
            || (self.mcl.of[a as usize] != NONE
                && self.mcl.of[a as usize] == self.mcl.of[b as usize])
    }

    /// The partition's part of the pattern for `roots` (see the module docs).
    fn build_multi(&mut self, lay: &Layout, roots: &[u32], new_layout: bool) {
        let nv = self.nv;
        let row = |d: usize| &lay.vg[lay.vg_ptr[d] as usize..lay.vg_ptr[d + 1] as usize];
        // The multi clusters, numbered by their smallest vertex (its root).
        let mut multi = Vec::new();
        super::gauss_newton::multi_of(roots, &mut multi);
        self.mcl.number_where(roots, |d| multi[d]);
        let n_multi = self.mcl.len();
        self.largest_cluster = self.mcl.largest().max(1);
        // Their blocks after the lone ones.
        self.mblk_ptr.clear();
        self.mblk_ptr.push(9 * nv);
        for c in 0..n_multi {
            let m = 3 * self.mcl.size(c);
            self.mblk_ptr.push(self.mblk_ptr[c] + m * m);
        }
        self.blk.resize(self.mblk_ptr[n_multi], 0.0);
        // The edges at a multi vertex (the others keep their lone entries).
        if !new_layout {
            for &k in &self.edge_patched {
                let [a, b] = lay.edge_ends[k as usize];
                self.edge_at[k as usize] = [9 * a, 9 * b, NONE, NONE, 3, 3];
            }
        }
        self.edge_patched.clear();
        // (One pass over the edges and one over the faces' corners find
        // what touches a multi vertex: cheaper than per-vertex lists.)
        for (k, &[a, b]) in lay.edge_ends.iter().enumerate() {
            if !(multi[a as usize] || multi[b as usize]) {
                continue;
            }
            let (da, db) = (self.diag(a), self.diag(b));
            let (ab, ba) = if self.together(a, b) {
                (self.off(a, b).0 as u32, self.off(b, a).0 as u32)
            } else {
                (NONE, NONE)
            };
            self.edge_at[k] = [da.0 as u32, db.0 as u32, ab, ba, da.1 as u32, db.1 as u32];
            self.edge_patched.push(k as u32);
        }
        // The faces with a corner in a multi cluster, in the layout's order,
        // and their corner pairs within one cluster.
        self.area_faces.clear();
        for f in 0..lay.faces.len() {
            if lay.face(f).iter().any(|&d| multi[d as usize]) {
                self.area_faces.push(f as u32);
            }
        }
        self.area_ptr.clear();
        self.area_ptr.push(0);
        self.area_at.clear();
        for w in 0..self.area_faces.len() {
            let corners = lay.face(self.area_faces[w] as usize);
            for (i, &a) in corners.iter().enumerate() {
                for (j, &b) in corners.iter().enumerate() {
                    if self.together(a, b) {
                        let (at, m) = self.off(a, b);
                        self.area_at.push([at as u32, m as u32, i as u32, j as u32]);
                    }
                }
            }
            self.area_ptr.push(self.area_at.len() as u32);
        }
        // The multi clusters' cells (first seen first) and G restricted to
        // them, after the lone part of gc.
        let lone = lay.vg.len();
        self.at_col.clear();
        self.at_col.resize(self.nc, NONE);
        self.mclc_ptr.clear();
        self.mclc_ptr.push(0);
        self.mclc.clear();
        self.mgc_ptr.clear();
        self.mgc_ptr.push(lone);
        self.mg_patch.clear();
        for c in 0..n_multi {
            let dofs = &self.mcl.dof[self.mcl.ptr[c] as usize..self.mcl.ptr[c + 1] as usize];
            let start = self.mclc.len();
            for &d in dofs {
                for &(cell, _) in row(d as usize) {
                    if self.at_col[cell as usize] == NONE {
                        self.at_col[cell as usize] = (self.mclc.len() - start) as u32;
                        self.mclc.push(cell);
                    }
                }
            }
            let (k, q) = (dofs.len(), self.mclc.len() - start);
            let g0 = self.mgc_ptr[c];
            for (pd, &d) in dofs.iter().enumerate() {
                for &(cell, gk) in row(d as usize) {
                    let j = self.at_col[cell as usize] as usize;
                    self.mg_patch.push((gk, (g0 + j * k + pd) as u32));
                }
            }
            for &cell in &self.mclc[start..] {
                self.at_col[cell as usize] = NONE;
            }
            self.mclc_ptr.push(self.mclc.len() as u32);
            self.mgc_ptr.push(g0 + k * q);
        }
        self.gc.resize(3 * self.mgc_ptr[n_multi], 0.0);
        self.gc[3 * lone..].fill(0.0);
        // The entries of each multi cluster's cell pairs: in S's pattern
        // where the two cells share a vertex, else extra entries (one pair of
        // them per cell pair, however many clusters couple it).
        let nb = self.s_col.len();
        self.sx_row.clear();
        self.sx_col.clear();
        let mut extra: HashMap<(u32, u32), u32> = HashMap::new();
        self.mpair_ptr.clear();
        self.mpair_ptr.push(0);
        self.mpair.clear();
        for c in 0..n_multi {
            let (s, e) = (self.mclc_ptr[c] as usize, self.mclc_ptr[c + 1] as usize);
            for ja in 0..e - s {
                let a = self.mclc[s + ja];
                let (r0, r1) = (
                    self.s_ptr[a as usize] as usize,
                    self.s_ptr[a as usize + 1] as usize,
                );
                for slot in r0..r1 {
                    self.at_col[self.s_col[slot] as usize] = slot as u32;
                }
                for jb in ja..e - s {
                    let b = self.mclc[s + jb];
                    let ab = self.at_col[b as usize];
                    let pair = if ab != NONE {
                        // (a = b only on the diagonal, whose second entry is
                        // not used.)
                        [ab, if a == b { ab } else { self.entry(b, a) }]
                    } else {
                        let key = (a.min(b), a.max(b));
                        let x = *extra.entry(key).or_insert_with(|| {
                            let x = self.sx_row.len() as u32;
                            self.sx_row.extend_from_slice(&[key.0, key.1]);
                            self.sx_col.extend_from_slice(&[key.1, key.0]);
                            x
                        });
                        let (lo, hi) = ((nb as u32) + x, (nb as u32) + x + 1);
                        if a < b {
                            [lo, hi]
                        } else {
                            [hi, lo]
                        }
                    };
                    self.mpair.push(pair);
                }
                for slot in r0..r1 {
                    self.at_col[self.s_col[slot] as usize] = NONE;
                }
            }
            self.mpair_ptr.push(self.mpair.len());
        }
    }

    /// The place of entry `(a, b)` in `S`'s pattern (symmetric: it holds
    /// `(a, b)` wherever it holds `(b, a)`).
    fn entry(&self, a: u32, b: u32) -> u32 {
        let (s, e) = (
            self.s_ptr[a as usize] as usize,
            self.s_ptr[a as usize + 1] as usize,
        );
        let k = self.s_col[s..e].iter().position(|&c| c == b);
        (s + k.expect("S's pattern is symmetric")) as u32
    }

    /// Where `D`'s block `(a, b)` (two triples of one cluster) starts in
    /// `blk`, with the cluster's order.
    fn off(&self, a: u32, b: u32) -> (usize, usize) {
        let (at, m) = self.diag(b);
        if a == b {
            return (at, m);
        }
        let (la, lb) = (
            self.mcl.loc[a as usize] as usize,
            self.mcl.loc[b as usize] as usize,
        );
        (at - 3 * lb + 3 * la, m)
    }

    /// `D`'s block `(a, b)` (zero where `a` and `b` lie in different
    /// clusters; for tests).
    pub fn block(&self, a: u32, b: u32) -> Matrix3<f64> {
        if !self.together(a, b) {
            return Matrix3::zeros();
        }
        let (at, m) = self.off(a, b);
        Matrix3::from_fn(|r, s| self.blk[at + s * m + r])
    }

    /// The per-trial part: `D'⁻¹` and `S` for the step's `shift = 1/dt`,
    /// and with [`SSolver::Cholesky`] the factor of `S` (its pattern mapped
    /// into the kept analysis first, when it changed). Returns the seconds of
    /// the symbolic analysis of `S` (0 when none was needed) and of its
    /// numeric factorization.
    pub fn factor(
        &mut self,
        lay: &Layout,
        shift: f64,
        solver: SSolver,
    ) -> Result<(f64, f64), String> {
        let nv = self.nv;
        self.inv.clear();
        self.inv.resize(self.blk.len(), 0.0);
        for d in 0..nv {
            if self.mcl.of[d] != NONE {
                continue;
            }
            let b = Matrix3::from_column_slice(&self.blk[9 * d..9 * d + 9])
                + Matrix3::identity() * shift;
            let Some(bi) = b.try_inverse() else {
                return Err(format!("singular diagonal block of {}", lay.vertices[d]));
            };
            self.inv[9 * d..9 * d + 9].copy_from_slice(bi.as_slice());
        }
        for c in 0..self.n_multi() {
            let k = (self.mcl.ptr[c + 1] - self.mcl.ptr[c]) as usize;
            let m = 3 * k;
            let (s, e) = (self.mblk_ptr[c], self.mblk_ptr[c + 1]);
            let mut a = DMatrix::from_column_slice(m, m, &self.blk[s..e]);
            for r in 0..m {
                a[(r, r)] += shift;
            }
            let Some(ch) = a.cholesky() else {
                return Err(format!("a block of {k} vertices is not positive definite"));
            };
            self.inv[s..e].copy_from_slice(ch.inverse().as_slice());
        }
        // Y = D'⁻¹ G by cluster: the lone vertices' 3×3 products (unrolled),
        // then the multi clusters'.
        self.yc.clear();
        self.yc.resize(self.gc.len(), 0.0);
        for d in 0..nv {
            if self.mcl.of[d] != NONE {
                continue;
            }
            let inv = &self.inv[9 * d..9 * d + 9];
            let (g0, g1) = (3 * lay.vg_ptr[d] as usize, 3 * lay.vg_ptr[d + 1] as usize);
            for (gj, yj) in self.gc[g0..g1]
                .chunks_exact(3)
                .zip(self.yc[g0..g1].chunks_exact_mut(3))
            {
                let mut y = [0.0; 3];
                for col in 0..3 {
                    let g = gj[col];
                    if g != 0.0 {
                        for r in 0..3 {
                            y[r] += inv[3 * col + r] * g;
                        }
                    }
                }
                yj.copy_from_slice(&y);
            }
        }
        for c in 0..self.n_multi() {
            let m = 3 * (self.mcl.ptr[c + 1] - self.mcl.ptr[c]) as usize;
            let inv = &self.inv[self.mblk_ptr[c]..self.mblk_ptr[c + 1]];
            let (g0, g1) = (3 * self.mgc_ptr[c], 3 * self.mgc_ptr[c + 1]);
            for (gj, yj) in self.gc[g0..g1]
                .chunks_exact(m)
                .zip(self.yc[g0..g1].chunks_exact_mut(m))
            {
                for (col, &g) in gj.iter().enumerate() {
                    if g != 0.0 {
                        for (y, &x) in yj.iter_mut().zip(&inv[col * m..(col + 1) * m]) {
                            *y += x * g;
                        }
                    }
                }
            }
        }
        // S = I/(2κ) + Gᵀ Y: per cluster, each pair once.
        self.s_val.clear();
        self.s_val.resize(self.s_col.len() + self.sx_row.len(), 0.0);
        for d in 0..nv {
            if self.mcl.of[d] != NONE {
                continue;
            }
            let g0 = 3 * lay.vg_ptr[d] as usize;
            let q = (lay.vg_ptr[d + 1] - lay.vg_ptr[d]) as usize;
            let mut k = self.lpair_ptr[d];
            for ja in 0..q {
                let ga = &self.gc[g0 + 3 * ja..g0 + 3 * ja + 3];
                for jb in ja..q {
                    let yb = &self.yc[g0 + 3 * jb..g0 + 3 * jb + 3];
                    let x = ga[0] * yb[0] + ga[1] * yb[1] + ga[2] * yb[2];
                    let [s0, s1] = self.lpair[k];
                    self.s_val[s0 as usize] += x;
                    if ja != jb {
                        self.s_val[s1 as usize] += x;
                    }
                    k += 1;
                }
            }
        }
        for c in 0..self.n_multi() {
            let m = 3 * (self.mcl.ptr[c + 1] - self.mcl.ptr[c]) as usize;
            let q = (self.mclc_ptr[c + 1] - self.mclc_ptr[c]) as usize;
            let g0 = 3 * self.mgc_ptr[c];
            let mut k = self.mpair_ptr[c];
            for ja in 0..q {
                let ga = &self.gc[g0 + ja * m..g0 + (ja + 1) * m];
                for jb in ja..q {
                    let yb = &self.yc[g0 + jb * m..g0 + (jb + 1) * m];
                    let x: f64 = ga.iter().zip(yb).map(|(g, y)| g * y).sum();
                    let [s0, s1] = self.mpair[k];
                    self.s_val[s0 as usize] += x;
                    if ja != jb {
                        self.s_val[s1 as usize] += x;
                    }
                    k += 1;
                }
            }
        }
        self.s_dinv.clear();
        for a in 0..self.nc {
            let row0 = self.s_ptr[a] as usize;
            self.s_val[row0] += 1.0 / self.two_kappa;
            let d = self.s_val[row0];
            if !(d > 0.0 && d.is_finite()) {
                return Err(format!("S has diagonal {d:.3e} at {}", lay.cells[a]));
            }
            self.s_dinv.push(1.0 / d);
        }
        self.solver = Some(solver);
        let (mut symbolic_s, mut numeric_s) = (0.0, 0.0);
        if solver == SSolver::Cholesky {
            if !self.chol_has_pattern {
                let entries = SEntries {
                    ptr: &self.s_ptr,
                    col: &self.s_col,
                    extra_row: &self.sx_row,
                    extra_col: &self.sx_col,
                };
                symbolic_s = self.chol.take_pattern(entries, &lay.cells)?;
                self.chol_has_pattern = true;
            }
            let t0 = super::now();
            self.chol.factor(&self.s_val)?;
            numeric_s = super::now() - t0;
        }
        Ok((symbolic_s, numeric_s))
    }

    /// `out ← D'⁻¹ x`.
    fn apply_d_inv(&self, x: &[f64], out: &mut [f64]) {
        for d in 0..self.nv {
            if self.mcl.of[d] != NONE {
                continue;
            }
            super::clusters::apply_lone_block(d, &self.inv[9 * d..9 * d + 9], x, out);
        }
        for c in 0..self.n_multi() {
            let dofs = &self.mcl.dof[self.mcl.ptr[c] as usize..self.mcl.ptr[c + 1] as usize];
            let inv = &self.inv[self.mblk_ptr[c]..self.mblk_ptr[c + 1]];
            super::clusters::apply_dense_block(dofs, inv, x, out);
        }
    }

    /// `y ← S x`.
    fn mul_s(&self, x: &[f64], y: &mut [f64]) {
        for (a, ya) in y.iter_mut().enumerate() {
            let (s, e) = (self.s_ptr[a] as usize, self.s_ptr[a + 1] as usize);
            *ya = self.s_col[s..e]
                .iter()
                .zip(&self.s_val[s..e])
                .map(|(&b, &v)| v * x[b as usize])
                .sum();
        }
        let nb = self.s_col.len();
        for (i, (&a, &b)) in self.sx_row.iter().zip(&self.sx_col).enumerate() {
            y[a as usize] += self.s_val[nb + i] * x[b as usize];
        }
    }

    /// `w ← S⁻¹ u`: by CG (diagonal preconditioner, from zero), or by the
    /// factor. Returns the CG iterations (0 with the factor).
    fn solve_s(&mut self, u: &[f64], w: &mut [f64]) -> Result<u32, String> {
        match self.solver {
            Some(SSolver::Cholesky) => {
                w.copy_from_slice(u);
                self.chol.solve(w);
                Ok(0)
            }
            Some(SSolver::Cg) => {
                let mut pcg = std::mem::take(&mut self.pcg);
                let dinv = &self.s_dinv;
                let res = pcg.solve(
                    |x, y| self.mul_s(x, y),
                    |r, z| {
                        for ((z, r), d) in z.iter_mut().zip(r).zip(dinv) {
                            *z = d * r;
                        }
                    },
                    u,
                    w,
                    S_TOL,
                    S_MAX_ITER,
                );
                self.pcg = pcg;
                if res.converged {
                    Ok(res.iterations)
                } else {
                    Err(format!(
                        "CG on S did not converge in {} iterations (relative residual {:.2e})",
                        res.iterations, res.relative_residual
                    ))
                }
            }
            None => Err("S solved before it was formed".into()),
        }
    }

    /// `z ← (D' + 2κGGᵀ)⁻¹ r`; returns the CG iterations on `S`.
    pub fn apply(
        &mut self,
        lay: &Layout,
        mat: &StepMatrix,
        r: &[f64],
        z: &mut [f64],
    ) -> Result<u32, String> {
        let n = r.len();
        let nc = lay.n_cells();
        let mut y = std::mem::take(&mut self.y);
        let mut w = std::mem::take(&mut self.w);
        let mut u = std::mem::take(&mut self.u);
        let mut v = std::mem::take(&mut self.v);
        y.resize(n, 0.0);
        w.resize(nc, 0.0);
        u.resize(nc, 0.0);
        v.clear();
        v.resize(n, 0.0);
        self.apply_d_inv(r, &mut y);
        mat.mul_gt(lay, &y, &mut w);
        let res = self.solve_s(&w, &mut u);
        if res.is_ok() {
            mat.add_g(lay, &u, 1.0, &mut v);
            self.apply_d_inv(&v, z);
            for (zi, yi) in z.iter_mut().zip(&y) {
                *zi = yi - *zi;
            }
        }
        self.y = y;
        self.w = w;
        self.u = u;
        self.v = v;
        res
    }
}
