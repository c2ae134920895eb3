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
//! of [`S_TOL`]. A sparse Cholesky of `S` was measured against it (the
//! `woodbury_cg` variant keeps one, [`super::Woodbury`]): its fill grows
//! faster than the cells (`nnz(L)/nnz(S)` ≈ 20 at 2000 cells, ≈ 33 at 5000)
//! and its symbolic analysis is redone at nearly every step of a rearranging
//! tissue, while CG on `S` costs a few dozen products with ≈ 15 nonzeros per
//! row (README → Semi-implicit integrator).
//!
//! The pattern — the clusters' blocks, the cells of each cluster, where each
//! value of `G` goes in `G` by cluster, `S`'s rows and the entries of each
//! cluster's cell pairs — depends on the layout and the partition only: it
//! is kept while both stay (the partition moves at most steps of a growing
//! tissue, as some edge crosses `merge·ℓ_th`; then it is rebuilt in one
//! pass), and each step refills the values.
//!
//! Every loop runs in a fixed order, so a step is bitwise reproducible.

use super::gauss_newton::{
    edge_piece, multi_of, offsets_by_key, FaceGn, Layout, Pieces, StepMatrix,
};
use super::woodbury::Clusters;
use crate::energy::EnergyParams;
use crate::tissue::Tissue;
use nalgebra::{DMatrix, Matrix3};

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
/// `spheroid bench-solver --woodbury`: a peak resident set of 430 MB at
/// 10,017 cells for the whole process (generation, relaxation, the tissue's
/// copies and the step), 43 KB per cell in all; with the explicit run's
/// 24 KiB, 32 KiB more per cell covers it with room.
pub const BYTES_PER_CELL: u64 = 32 * 1024;

/// The direct step's matrix and its Woodbury solve.
#[derive(Clone, Debug, Default)]
pub struct Direct {
    /// The clusters (blocks of `D`).
    cl: Clusters,
    /// `D`'s block of each cluster (`3k × 3k`, column-major), without the
    /// shift; its inverse with the shift.
    blk_ptr: Vec<usize>,
    blk: Vec<f64>,
    inv: Vec<f64>,
    /// The cells touching each cluster, `G` restricted to the cluster
    /// (`3k × q`, column `j` the gradient of its cell `j`) and `D'⁻¹` times it.
    clc_ptr: Vec<u32>,
    clc: Vec<u32>,
    gc_ptr: Vec<usize>,
    gc: Vec<f64>,
    yc: Vec<f64>,
    /// Per cell: the clusters it touches, with its place in each.
    inc_ptr: Vec<u32>,
    inc: Vec<(u32, u32)>,
    /// Per cluster, for each pair `a ≤ b` of its cells, the two entries of
    /// `S` they add to (`(a, b)` and `(b, a)`).
    pair_ptr: Vec<usize>,
    pair: Vec<[u32; 2]>,
    /// `S`, both triangles, by rows (columns unsorted); its inverse diagonal.
    s_ptr: Vec<u32>,
    s_col: Vec<u32>,
    s_val: Vec<f64>,
    s_dinv: Vec<f64>,
    two_kappa: f64,
    /// Per triple: where its diagonal block starts in `blk`, and its
    /// cluster's order `3k` (the column stride).
    diag: Vec<(usize, usize)>,
    /// Per triple of `gc` (cluster order: column, then vertex) the index of
    /// its value in `G` (`NONE`: the vertex is not a corner of the cell),
    /// and per value of `G` its triple in `gc`.
    gc_src: Vec<u32>,
    gc_dst: Vec<u32>,
    /// Per triple: in a cluster of two or more.
    multi: Vec<bool>,
    /// What the pattern was built for: the layout's id and the partition.
    pattern_of: Option<u64>,
    pattern_roots: Vec<u32>,
    /// Patterns built (the layout or the partition changed).
    pub pattern_builds: u64,
    /// Per edge where its piece goes in `blk`: the blocks `(a, a)`, `(b, b)`,
    /// `(a, b)` and `(b, a)` (the last two `NONE` across clusters), and the
    /// orders of `a`'s and `b`'s clusters.
    edge_at: Vec<[u32; 6]>,
    edge_q: Vec<Option<Matrix3<f64>>>,
    /// The faces with a corner in a cluster of two or more, and per face its
    /// corner pairs `(i, j)` in one cluster with where their block starts in
    /// `blk` and the cluster's order: `[at, m, i, j]`, in row-major order.
    area_faces: Vec<u32>,
    area_ptr: Vec<u32>,
    area_at: Vec<[u32; 4]>,
    // Scratch.
    fill: Vec<u32>,
    gn: FaceGn,
    at_col: Vec<u32>,
    y: Vec<f64>,
    w: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
    cg: [Vec<f64>; 4],
    /// Largest cluster (vertices) of the last assembly.
    pub largest_cluster: usize,
}

impl Direct {
    /// Stored nonzeros of `S`'s lower triangle with the diagonal (as
    /// [`super::Woodbury::nnz_s`]; both triangles are stored).
    pub fn nnz_s(&self) -> usize {
        (self.s_col.len() + self.s_dinv.len()) / 2
    }

    /// Stored values of `D`'s cluster blocks.
    pub fn nnz_d(&self) -> usize {
        self.blk.len()
    }

    /// The per-step part: the clusters (`roots`, [`super::cluster_roots`]),
    /// `D`'s blocks without the shift, and `G` by cluster. `mat` holds `G`
    /// ([`StepMatrix::fill_g`]). The pattern (the clusters and their blocks,
    /// their cells, where `G`'s values go, `S`'s rows) is rebuilt only when
    /// the layout or the partition changed since the last call; the values
    /// are refilled every call.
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
        if self.pattern_of != Some(lay.id()) || self.pattern_roots != roots {
            self.build_pattern(lay, roots);
            self.pattern_of = Some(lay.id());
            self.pattern_roots.clear();
            self.pattern_roots.extend_from_slice(roots);
            self.pattern_builds += 1;
        }
        // D's blocks: the edge pieces, and the face-area pieces of the faces
        // with a corner in a cluster of two or more, inside the clusters.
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
                if !gn.compute(corners.len(), |k| at(corners[k]), gamma) {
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
        // G restricted to each cluster: G's values in their order, each to
        // its place (the pattern's other entries stay zero).
        for (g, &at) in mat.gval.iter().zip(&self.gc_dst) {
            let at = 3 * at as usize;
            self.gc[at..at + 3].copy_from_slice(g.as_slice());
        }
    }

    /// The pattern for the layout `lay` and the partition `roots`: the
    /// clusters and their blocks, the cells of each cluster and where `G`'s
    /// values go in `gc`, and `S`'s rows with the entries of each cluster's
    /// cell pairs.
    fn build_pattern(&mut self, lay: &Layout, roots: &[u32]) {
        let nc = lay.n_cells();
        self.cl.number(roots);
        multi_of(roots, &mut self.multi);
        let n_cl = self.cl.len();
        self.blk_ptr.clear();
        self.blk_ptr.push(0);
        for c in 0..n_cl {
            let m = 3 * self.cl.size(c);
            self.blk_ptr.push(self.blk_ptr[c] + m * m);
        }
        self.largest_cluster = self.cl.largest();
        self.blk.clear();
        self.blk.resize(self.blk_ptr[n_cl], 0.0);
        // Where each triple's diagonal block starts, with its cluster's order.
        self.diag.clear();
        for d in 0..roots.len() {
            let c = self.cl.of[d] as usize;
            let m = 3 * self.cl.size(c);
            let pd = 3 * self.cl.loc[d] as usize;
            self.diag.push((self.blk_ptr[c] + pd * m + pd, m));
        }
        self.edge_at.clear();
        for &[a, b] in &lay.edge_ends {
            let (da, db) = (self.diag[a as usize], self.diag[b as usize]);
            let (ab, ba) = if self.cl.of[a as usize] == self.cl.of[b as usize] {
                (self.off(a, b).0 as u32, self.off(b, a).0 as u32)
            } else {
                (NONE, NONE)
            };
            self.edge_at
                .push([da.0 as u32, db.0 as u32, ab, ba, da.1 as u32, db.1 as u32]);
        }
        self.area_faces.clear();
        self.area_ptr.clear();
        self.area_ptr.push(0);
        self.area_at.clear();
        for f in 0..lay.faces.len() {
            let corners = lay.face(f);
            if !corners.iter().any(|&d| self.multi[d as usize]) {
                continue;
            }
            self.area_faces.push(f as u32);
            for (i, &a) in corners.iter().enumerate() {
                for (j, &b) in corners.iter().enumerate() {
                    if self.cl.of[a as usize] == self.cl.of[b as usize] {
                        let (at, m) = self.off(a, b);
                        self.area_at.push([at as u32, m as u32, i as u32, j as u32]);
                    }
                }
            }
            self.area_ptr.push(self.area_at.len() as u32);
        }
        // The cells of each cluster, and the source in G of each triple of
        // G restricted to the cluster (a lone vertex: its row of G as it is).
        self.at_col.clear();
        self.at_col.resize(nc, NONE);
        self.clc_ptr.clear();
        self.clc_ptr.push(0);
        self.clc.clear();
        self.gc_ptr.clear();
        self.gc_ptr.push(0);
        self.gc_src.clear();
        let row =
            |d: u32| &lay.vg[lay.vg_ptr[d as usize] as usize..lay.vg_ptr[d as usize + 1] as usize];
        for c in 0..n_cl {
            let dofs = self.cl.dofs(c);
            if let [d] = *dofs {
                for &(cell, gk) in row(d) {
                    self.clc.push(cell);
                    self.gc_src.push(gk);
                }
            } else {
                let start = self.clc.len();
                for &d in dofs {
                    for &(cell, _) in row(d) {
                        if self.at_col[cell as usize] == NONE {
                            self.at_col[cell as usize] = (self.clc.len() - start) as u32;
                            self.clc.push(cell);
                        }
                    }
                }
                let q = self.clc.len() - start;
                let k = dofs.len();
                let g0 = self.gc_src.len();
                self.gc_src.resize(g0 + k * q, NONE);
                for (pd, &d) in dofs.iter().enumerate() {
                    for &(cell, gk) in row(d) {
                        let j = self.at_col[cell as usize] as usize;
                        self.gc_src[g0 + j * k + pd] = gk;
                    }
                }
                for &cell in &self.clc[start..] {
                    self.at_col[cell as usize] = NONE;
                }
            }
            self.clc_ptr.push(self.clc.len() as u32);
            self.gc_ptr.push(3 * self.gc_src.len());
        }
        self.gc.clear();
        self.gc.resize(3 * self.gc_src.len(), 0.0);
        self.gc_dst.clear();
        self.gc_dst.resize(lay.g_row.len(), 0);
        for (i, &k) in self.gc_src.iter().enumerate() {
            if k != NONE {
                self.gc_dst[k as usize] = i as u32;
            }
        }
        // Per cell, the clusters it touches (counting sort, cluster order).
        offsets_by_key(nc, self.clc.iter().map(|&c| c as usize), &mut self.inc_ptr);
        let mut fill = std::mem::take(&mut self.fill);
        fill.clear();
        fill.extend_from_slice(&self.inc_ptr);
        self.inc.clear();
        self.inc.resize(self.clc.len(), (0, 0));
        for c in 0..n_cl {
            let (s, e) = (self.clc_ptr[c] as usize, self.clc_ptr[c + 1] as usize);
            for (j, &cell) in self.clc[s..e].iter().enumerate() {
                self.inc[fill[cell as usize] as usize] = (c as u32, j as u32);
                fill[cell as usize] += 1;
            }
        }
        self.fill = fill;
        // S's pattern row by row (Gustavson: a marker per column, no
        // sorting), the diagonal first in each row; the entry of every
        // cluster pair.
        self.pair_ptr.clear();
        self.pair_ptr.push(0);
        for c in 0..n_cl {
            let q = (self.clc_ptr[c + 1] - self.clc_ptr[c]) as usize;
            self.pair_ptr.push(self.pair_ptr[c] + q * (q + 1) / 2);
        }
        self.pair.clear();
        self.pair.resize(self.pair_ptr[n_cl], [0, 0]);
        self.s_ptr.clear();
        self.s_ptr.push(0);
        self.s_col.clear();
        for a in 0..nc {
            let row0 = self.s_col.len();
            self.at_col[a] = row0 as u32;
            self.s_col.push(a as u32);
            for &(c, ja) in &self.inc[self.inc_ptr[a] as usize..self.inc_ptr[a + 1] as usize] {
                let c = c as usize;
                let ja = ja as usize;
                let cells = &self.clc[self.clc_ptr[c] as usize..self.clc_ptr[c + 1] as usize];
                for (jb, &b) in cells.iter().enumerate() {
                    let mut slot = self.at_col[b as usize];
                    if slot == NONE {
                        slot = self.s_col.len() as u32;
                        self.at_col[b as usize] = slot;
                        self.s_col.push(b);
                    }
                    // Pair (lo, hi) of the cluster's cells, row-major upper.
                    let (lo, hi, side) = if ja <= jb { (ja, jb, 0) } else { (jb, ja, 1) };
                    let k = self.pair_ptr[c] + lo * cells.len() - lo * (lo + 1) / 2 + hi;
                    self.pair[k][side] = slot;
                }
            }
            for &b in &self.s_col[row0..] {
                self.at_col[b as usize] = NONE;
            }
            self.s_ptr.push(self.s_col.len() as u32);
        }
    }

    /// Where `D`'s block `(a, b)` (two triples of one cluster) starts in
    /// `blk`, with the cluster's order.
    fn off(&self, a: u32, b: u32) -> (usize, usize) {
        let (a, b) = (a as usize, b as usize);
        let (at, m) = self.diag[b];
        (
            at - 3 * self.cl.loc[b] as usize + 3 * self.cl.loc[a] as usize,
            m,
        )
    }

    /// `D`'s block `(a, b)` (zero where `a` and `b` lie in different
    /// clusters; for tests).
    pub fn block(&self, a: u32, b: u32) -> Matrix3<f64> {
        if self.cl.of[a as usize] != self.cl.of[b as usize] {
            return Matrix3::zeros();
        }
        let (at, m) = self.off(a, b);
        Matrix3::from_fn(|r, s| self.blk[at + s * m + r])
    }

    /// The per-trial part: `D'⁻¹` and `S` for the step's `shift = 1/dt`.
    pub fn factor(&mut self, lay: &Layout, shift: f64) -> Result<(), String> {
        let n_cl = self.cl.len();
        self.inv.clear();
        self.inv.resize(self.blk.len(), 0.0);
        for c in 0..n_cl {
            let k = self.cl.size(c);
            let m = 3 * k;
            let (s, e) = (self.blk_ptr[c], self.blk_ptr[c + 1]);
            if k == 1 {
                let b = Matrix3::from_column_slice(&self.blk[s..e]) + Matrix3::identity() * shift;
                let Some(bi) = b.try_inverse() else {
                    return Err(format!(
                        "singular diagonal block of {}",
                        lay.vertices[self.cl.dof[self.cl.ptr[c] as usize] as usize]
                    ));
                };
                self.inv[s..e].copy_from_slice(bi.as_slice());
                continue;
            }
            let mut a = DMatrix::from_column_slice(m, m, &self.blk[s..e]);
            for r in 0..m {
                a[(r, r)] += shift;
            }
            let Some(ch) = a.cholesky() else {
                return Err(format!("a block of {k} vertices is not positive definite"));
            };
            self.inv[s..e].copy_from_slice(ch.inverse().as_slice());
        }
        // Y = D'⁻¹ G by cluster.
        self.yc.clear();
        self.yc.resize(self.gc.len(), 0.0);
        for c in 0..n_cl {
            let m = 3 * self.cl.size(c);
            let inv = &self.inv[self.blk_ptr[c]..self.blk_ptr[c + 1]];
            let (g0, g1) = (self.gc_ptr[c], self.gc_ptr[c + 1]);
            if m == 3 {
                // A lone vertex (most clusters): 3×3 products, unrolled, in
                // the general loop's order.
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
                continue;
            }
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
        // S = I/(2κ) + Gᵀ Y: per cluster (contiguous), each pair once.
        self.s_val.clear();
        self.s_val.resize(self.s_col.len(), 0.0);
        for c in 0..n_cl {
            let m = 3 * self.cl.size(c);
            let q = (self.clc_ptr[c + 1] - self.clc_ptr[c]) as usize;
            let g0 = self.gc_ptr[c];
            let mut k = self.pair_ptr[c];
            for ja in 0..q {
                let ga = &self.gc[g0 + ja * m..g0 + (ja + 1) * m];
                for jb in ja..q {
                    let yb = &self.yc[g0 + jb * m..g0 + (jb + 1) * m];
                    let x: f64 = ga.iter().zip(yb).map(|(g, y)| g * y).sum();
                    let [s0, s1] = self.pair[k];
                    self.s_val[s0 as usize] += x;
                    if ja != jb {
                        self.s_val[s1 as usize] += x;
                    }
                    k += 1;
                }
            }
        }
        let nc = lay.n_cells();
        self.s_dinv.clear();
        for a in 0..nc {
            let row0 = self.s_ptr[a] as usize;
            self.s_val[row0] += 1.0 / self.two_kappa;
            let d = self.s_val[row0];
            if !(d > 0.0 && d.is_finite()) {
                return Err(format!("S has diagonal {d:.3e} at {}", lay.cells[a]));
            }
            self.s_dinv.push(1.0 / d);
        }
        Ok(())
    }

    /// `out ← D'⁻¹ x`.
    fn apply_d_inv(&self, x: &[f64], out: &mut [f64]) {
        super::woodbury::apply_block_inverse(&self.cl, &self.blk_ptr, &self.inv, x, out);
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
    }

    /// `w ← S⁻¹ u` by CG (diagonal preconditioner, from zero). Returns the
    /// iterations.
    fn solve_s(&mut self, u: &[f64], w: &mut [f64]) -> Result<u32, String> {
        let n = u.len();
        let [mut r, mut z, mut d, mut q] = std::mem::take(&mut self.cg);
        for v in [&mut r, &mut z, &mut d, &mut q] {
            v.clear();
            v.resize(n, 0.0);
        }
        w.fill(0.0);
        r.copy_from_slice(u);
        let norm_u = u.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut out = Ok(0);
        if norm_u > 0.0 {
            for i in 0..n {
                z[i] = self.s_dinv[i] * r[i];
            }
            d.copy_from_slice(&z);
            let mut rz: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
            let mut it = 0;
            loop {
                let rr = r.iter().map(|x| x * x).sum::<f64>().sqrt();
                if rr <= S_TOL * norm_u {
                    out = Ok(it);
                    break;
                }
                if it >= S_MAX_ITER || !rr.is_finite() {
                    out = Err(format!(
                        "CG on S did not converge in {it} iterations (relative residual {:.2e})",
                        rr / norm_u
                    ));
                    break;
                }
                self.mul_s(&d, &mut q);
                let dq: f64 = d.iter().zip(&q).map(|(a, b)| a * b).sum();
                let alpha = rz / dq;
                for i in 0..n {
                    w[i] += alpha * d[i];
                    r[i] -= alpha * q[i];
                    z[i] = self.s_dinv[i] * r[i];
                }
                let rz_new: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
                let beta = rz_new / rz;
                rz = rz_new;
                for i in 0..n {
                    d[i] = z[i] + beta * d[i];
                }
                it += 1;
            }
        }
        self.cg = [r, z, d, q];
        out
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
