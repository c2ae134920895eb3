//! The preconditioner `M = D + 2κ G Gᵀ`, applied exactly through Woodbury:
//! ```text
//! M⁻¹ = D⁻¹ − D⁻¹ G S⁻¹ Gᵀ D⁻¹,    S = I/(2κ) + Gᵀ D⁻¹ G,
//! ```
//! `S` an `n_cells × n_cells` sparse SPD matrix (two cells couple when they
//! touch a common block of `D`), factorized every step by faer's sparse
//! Cholesky; its symbolic analysis (AMD ordering, supernodes) is kept while the
//! topology and the blocks of `D` stay the same.
//!
//! `D` is the block diagonal of `shift·I + B` over *clusters*: the vertices
//! joined by edges shorter than `merge·ℓ_th` form one dense block (their
//! transverse stiffness `γ/L` couples the two ends, which a 3×3 block cannot
//! see); every other vertex is its own 3×3 block. Each block is a principal
//! submatrix of the SPD `shift·I + B`, so it is SPD; it is inverted densely.

use super::gauss_newton::{Layout, StepMatrix};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use nalgebra::DMatrix;

/// Why the preconditioner could not be built.
#[derive(Clone, Debug, PartialEq)]
pub struct PrecondError(pub String);

/// The Woodbury preconditioner with its reusable pattern and factor.
#[derive(Default)]
pub struct Woodbury {
    /// Cluster of every dof; clusters as dof lists.
    cl: Clusters,
    /// Dense inverse of each cluster's block (`3k × 3k`, column-major).
    inv_ptr: Vec<usize>,
    inv: Vec<f64>,
    /// The cells touching each cluster, and per cluster the S-value index of
    /// each of their lower pairs.
    clc_ptr: Vec<u32>,
    clc: Vec<u32>,
    clp_ptr: Vec<u32>,
    clp: Vec<u32>,
    // S, lower CSC.
    s_col_ptr: Vec<usize>,
    s_row: Vec<usize>,
    s_val: Vec<f64>,
    s_diag: Vec<usize>,
    key: Option<(u64, u64)>,
    /// Counts topology changes (part of the pattern key).
    generation: u64,
    symbolic: Option<SymbolicCholesky<usize>>,
    l_values: Vec<f64>,
    mem: Option<MemBuffer>,
    par: Option<Par>,
    // Scratch.
    y: Vec<f64>,
    w: Vec<f64>,
    v: Vec<f64>,
    gc: Vec<f64>,
    yc: Vec<f64>,
    /// Symbolic analyses done.
    pub analyses: u64,
    /// Largest cluster (vertices).
    pub largest_cluster: usize,
}

impl std::fmt::Debug for Woodbury {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Woodbury")
            .field("clusters", &self.cl.len())
            .field("nnz_s", &self.s_row.len())
            .finish_non_exhaustive()
    }
}

fn find(p: &mut [u32], mut x: u32) -> u32 {
    while p[x as usize] != x {
        p[x as usize] = p[p[x as usize] as usize];
        x = p[x as usize];
    }
    x
}

/// The clusters of `n` unknown triples joined by the edges `k` with
/// `short(k)` (union–find): the root of each triple, the smallest triple of
/// its cluster, written into `root` (the partition [`Woodbury::build`] and
/// [`super::StepMatrix::fill_within`] take).
pub fn cluster_roots(
    n: usize,
    edge_ends: &[[u32; 2]],
    short: impl Fn(usize) -> bool,
    root: &mut Vec<u32>,
) {
    root.clear();
    root.extend(0..n as u32);
    for (k, &[a, b]) in edge_ends.iter().enumerate() {
        if short(k) {
            let (ra, rb) = (find(root, a), find(root, b));
            if ra != rb {
                let (lo, hi) = (ra.min(rb), ra.max(rb));
                root[hi as usize] = lo;
            }
        }
    }
    for i in 0..n as u32 {
        let r = find(root, i);
        root[i as usize] = r;
    }
}

impl Woodbury {
    /// The cluster (block of `D`) of every unknown triple.
    pub fn cluster_of(&self) -> &[u32] {
        &self.cl.of
    }

    /// Stored nonzeros of `S` (lower triangle).
    pub fn nnz_s(&self) -> usize {
        self.s_row.len()
    }

    /// Stored values of `S`'s Cholesky factor.
    pub fn nnz_l(&self) -> usize {
        self.symbolic.as_ref().map_or(0, |s| s.len_val())
    }

    /// Build `D⁻¹` and `S` for `shift·I + B + 2κGGᵀ` and factorize `S`.
    /// `roots` is the cluster partition of the unknown triples
    /// ([`cluster_roots`]): each cluster is one block of `D`. Returns the seconds spent in `(blocks and S, symbolic, numeric)`.
    pub fn build(
        &mut self,
        lay: &Layout,
        mat: &StepMatrix,
        shift: f64,
        roots: &[u32],
        topo_changed: bool,
    ) -> Result<[f64; 3], PrecondError> {
        let t0 = std::time::Instant::now();
        let nc = lay.n_cells();
        self.cl.number(roots);
        let n_cl = self.cl.len();
        self.largest_cluster = self.cl.largest();
        // The partition as part of S's pattern key.
        let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
        for (i, &r) in roots.iter().enumerate() {
            if r as usize != i {
                hash ^= (i as u64) << 32 | r as u64;
                hash = hash.wrapping_mul(0x0100_0000_01b3);
            }
        }
        // Dense inverses of the cluster blocks of shift·I + B.
        self.inv_ptr.clear();
        self.inv_ptr.push(0);
        for c in 0..n_cl {
            let k = self.cl.size(c);
            self.inv_ptr.push(self.inv_ptr[c] + 9 * k * k);
        }
        self.inv.clear();
        self.inv.resize(self.inv_ptr[n_cl], 0.0);
        for c in 0..n_cl {
            let dofs = self.cl.dofs(c);
            let k = dofs.len();
            let out = &mut self.inv[self.inv_ptr[c]..self.inv_ptr[c + 1]];
            if k == 1 {
                let b = mat.b_block(lay, dofs[0], dofs[0]) + nalgebra::Matrix3::identity() * shift;
                let Some(bi) = b.try_inverse() else {
                    return Err(PrecondError(format!(
                        "singular diagonal block of {}",
                        lay.vertices[dofs[0] as usize]
                    )));
                };
                out.copy_from_slice(bi.as_slice());
                continue;
            }
            let mut a = DMatrix::<f64>::zeros(3 * k, 3 * k);
            for (p, &dp) in dofs.iter().enumerate() {
                for (q, &dq) in dofs.iter().enumerate() {
                    let b = mat.b_block(lay, dp, dq);
                    for r in 0..3 {
                        for s in 0..3 {
                            a[(3 * p + r, 3 * q + s)] = b[(r, s)];
                        }
                    }
                }
                for r in 0..3 {
                    a[(3 * p + r, 3 * p + r)] += shift;
                }
            }
            let Some(ch) = a.cholesky() else {
                return Err(PrecondError(format!(
                    "a block of {k} vertices is not positive definite"
                )));
            };
            out.copy_from_slice(ch.inverse().as_slice());
        }
        // S's pattern (per topology and cluster partition).
        if topo_changed {
            self.generation += 1;
        }
        let key = (self.generation, hash);
        let pattern_changed = self.key != Some(key);
        if pattern_changed {
            self.build_pattern(lay);
        }
        // S's values: I/(2κ) + Σ_clusters G_Cᵀ D_C⁻¹ G_C.
        self.s_val.clear();
        self.s_val.resize(self.s_row.len(), 0.0);
        for &d in &self.s_diag {
            self.s_val[d] = 1.0 / mat.two_kappa;
        }
        for c in 0..n_cl {
            let dofs = self.cl.dofs(c);
            let cells = &self.clc[self.clc_ptr[c] as usize..self.clc_ptr[c + 1] as usize];
            let (k, q) = (dofs.len(), cells.len());
            let m = 3 * k;
            self.gc.clear();
            self.gc.resize(m * q, 0.0);
            for (p, &dp) in dofs.iter().enumerate() {
                for &(cell, gk) in
                    &lay.vg[lay.vg_ptr[dp as usize] as usize..lay.vg_ptr[dp as usize + 1] as usize]
                {
                    let at = cells.binary_search(&cell).unwrap_or(0);
                    let g = mat.gval[gk as usize];
                    for r in 0..3 {
                        self.gc[at * m + 3 * p + r] = g[r];
                    }
                }
            }
            let inv = &self.inv[self.inv_ptr[c]..self.inv_ptr[c + 1]];
            self.yc.clear();
            self.yc.resize(m * q, 0.0);
            for j in 0..q {
                let gj = &self.gc[j * m..(j + 1) * m];
                let yj = &mut self.yc[j * m..(j + 1) * m];
                for (col, &g) in gj.iter().enumerate() {
                    if g != 0.0 {
                        let ic = &inv[col * m..(col + 1) * m];
                        for r in 0..m {
                            yj[r] += ic[r] * g;
                        }
                    }
                }
            }
            let pairs = &self.clp[self.clp_ptr[c] as usize..self.clp_ptr[c + 1] as usize];
            let mut at = 0;
            for a in 0..q {
                for b in 0..=a {
                    let ga = &self.gc[a * m..(a + 1) * m];
                    let yb = &self.yc[b * m..(b + 1) * m];
                    let s: f64 = ga.iter().zip(yb).map(|(x, y)| x * y).sum();
                    self.s_val[pairs[at] as usize] += s;
                    at += 1;
                }
            }
        }
        let t1 = std::time::Instant::now();
        let par = Par::Seq;
        if pattern_changed || self.symbolic.is_none() {
            let pat =
                SymbolicSparseColMatRef::new_checked(nc, nc, &self.s_col_ptr, None, &self.s_row);
            let sym = factorize_symbolic_cholesky(
                pat,
                Side::Lower,
                SymmetricOrdering::Amd,
                CholeskySymbolicParams::default(),
            )
            .map_err(|e| PrecondError(format!("symbolic analysis of S: {e:?}")))?;
            self.l_values.clear();
            self.l_values.resize(sym.len_val(), 0.0);
            let req = StackReq::any_of(&[
                sym.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
                sym.solve_in_place_scratch::<f64>(1, par),
            ]);
            self.mem = Some(MemBuffer::new(req));
            self.symbolic = Some(sym);
            self.key = Some(key);
            self.analyses += 1;
        }
        self.par = Some(par);
        let t2 = std::time::Instant::now();
        let (Some(sym), Some(mem)) = (self.symbolic.as_ref(), self.mem.as_mut()) else {
            return Err(PrecondError("no symbolic analysis of S".into()));
        };
        let pat = SymbolicSparseColMatRef::new_checked(nc, nc, &self.s_col_ptr, None, &self.s_row);
        let a = SparseColMatRef::new(pat, &self.s_val);
        sym.factorize_numeric_llt(
            &mut self.l_values,
            a,
            Side::Lower,
            LltRegularization::default(),
            par,
            MemStack::new(mem),
            Default::default(),
        )
        .map_err(|e| PrecondError(format!("Cholesky of S: {e:?}")))?;
        if self.l_values.iter().any(|x| !x.is_finite()) {
            return Err(PrecondError("non-finite Cholesky factor of S".into()));
        }
        let t3 = std::time::Instant::now();
        Ok([
            (t1 - t0).as_secs_f64(),
            (t2 - t1).as_secs_f64(),
            (t3 - t2).as_secs_f64(),
        ])
    }

    fn build_pattern(&mut self, lay: &Layout) {
        let n_cl = self.cl.len();
        let nc = lay.n_cells();
        self.clc_ptr.clear();
        self.clc.clear();
        self.clc_ptr.push(0);
        let mut pairs: Vec<(u32, u32)> = (0..nc as u32).map(|c| (c, c)).collect();
        let mut cells = Vec::new();
        for c in 0..n_cl {
            cells.clear();
            for &d in self.cl.dofs(c) {
                for &(cell, _) in
                    &lay.vg[lay.vg_ptr[d as usize] as usize..lay.vg_ptr[d as usize + 1] as usize]
                {
                    cells.push(cell);
                }
            }
            cells.sort_unstable();
            cells.dedup();
            for (a, &ca) in cells.iter().enumerate() {
                for &cb in &cells[..a] {
                    pairs.push((cb, ca)); // (col, row), row > col
                }
            }
            self.clc.extend_from_slice(&cells);
            self.clc_ptr.push(self.clc.len() as u32);
        }
        pairs.sort_unstable();
        pairs.dedup();
        self.s_col_ptr.clear();
        self.s_col_ptr.resize(nc + 1, 0);
        self.s_row.clear();
        for &(c, r) in &pairs {
            self.s_col_ptr[c as usize + 1] += 1;
            self.s_row.push(r as usize);
        }
        for j in 0..nc {
            self.s_col_ptr[j + 1] += self.s_col_ptr[j];
        }
        self.s_diag.clear();
        self.s_diag.extend((0..nc).map(|j| self.s_col_ptr[j]));
        let find_s = |r: u32, c: u32| -> u32 {
            let (r, c) = if r >= c { (r, c) } else { (c, r) };
            let (s, e) = (self.s_col_ptr[c as usize], self.s_col_ptr[c as usize + 1]);
            (s + self.s_row[s..e].binary_search(&(r as usize)).unwrap_or(0)) as u32
        };
        let mut clp = Vec::new();
        let mut clp_ptr = vec![0u32];
        for c in 0..n_cl {
            let cells = &self.clc[self.clc_ptr[c] as usize..self.clc_ptr[c + 1] as usize];
            for a in 0..cells.len() {
                for b in 0..=a {
                    clp.push(find_s(cells[a], cells[b]));
                }
            }
            clp_ptr.push(clp.len() as u32);
        }
        self.clp = clp;
        self.clp_ptr = clp_ptr;
    }

    /// `out ← D⁻¹ x`.
    fn apply_d_inv(&self, x: &[f64], out: &mut [f64]) {
        apply_block_inverse(&self.cl, &self.inv_ptr, &self.inv, x, out);
    }

    /// `z ← M⁻¹ r` (Woodbury).
    pub fn apply(&mut self, lay: &Layout, mat: &StepMatrix, r: &[f64], z: &mut [f64]) {
        let n = r.len();
        let nc = lay.n_cells();
        let mut y = std::mem::take(&mut self.y);
        let mut w = std::mem::take(&mut self.w);
        let mut v = std::mem::take(&mut self.v);
        y.resize(n, 0.0);
        w.resize(nc, 0.0);
        v.clear();
        v.resize(n, 0.0);
        self.apply_d_inv(r, &mut y);
        mat.mul_gt(lay, &y, &mut w);
        if let (Some(sym), Some(mem)) = (self.symbolic.as_ref(), self.mem.as_mut()) {
            let llt = LltRef::new(sym, &self.l_values);
            llt.solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(&mut w, nc, 1),
                self.par.unwrap_or(Par::Seq),
                MemStack::new(mem),
            );
        }
        mat.add_g(lay, &w, 1.0, &mut v);
        self.apply_d_inv(&v, z);
        for (zi, yi) in z.iter_mut().zip(&y) {
            *zi = yi - *zi;
        }
        self.y = y;
        self.w = w;
        self.v = v;
    }
}

/// The clusters of a partition of the unknown triples ([`cluster_roots`]),
/// numbered by their smallest triple; each cluster's triples ascending.
#[derive(Clone, Debug, Default)]
pub(crate) struct Clusters {
    /// Per triple: its cluster and its place in it.
    pub(crate) of: Vec<u32>,
    pub(crate) loc: Vec<u32>,
    /// Cluster `c` holds the triples `dof[ptr[c]..ptr[c + 1]]`.
    pub(crate) ptr: Vec<u32>,
    pub(crate) dof: Vec<u32>,
}

impl Clusters {
    /// Number the clusters of `root` (the root of each triple, the smallest
    /// of its cluster).
    pub(crate) fn number(&mut self, root: &[u32]) {
        self.number_where(root, |_| true);
    }

    /// [`Clusters::number`] for the triples `keep` selects only (whole
    /// clusters: a cluster's triples are all kept or none); the others get
    /// cluster `u32::MAX`.
    pub(crate) fn number_where(&mut self, root: &[u32], keep: impl Fn(usize) -> bool) {
        let n = root.len();
        self.of.clear();
        self.of.resize(n, u32::MAX);
        self.loc.clear();
        self.loc.resize(n, 0);
        let mut sizes: Vec<u32> = Vec::new();
        for i in (0..n).filter(|&i| keep(i)) {
            let r = root[i] as usize;
            if self.of[r] == u32::MAX {
                self.of[r] = sizes.len() as u32;
                sizes.push(0);
            }
            let c = self.of[r];
            self.of[i] = c;
            self.loc[i] = sizes[c as usize];
            sizes[c as usize] += 1;
        }
        self.ptr.clear();
        self.ptr.push(0);
        for (c, &k) in sizes.iter().enumerate() {
            self.ptr.push(self.ptr[c] + k);
        }
        self.dof.clear();
        self.dof.resize(self.ptr[sizes.len()] as usize, 0);
        for i in 0..n {
            let c = self.of[i];
            if c != u32::MAX {
                self.dof[(self.ptr[c as usize] + self.loc[i]) as usize] = i as u32;
            }
        }
    }

    /// The number of clusters.
    pub(crate) fn len(&self) -> usize {
        self.ptr.len().saturating_sub(1)
    }

    /// The triples of cluster `c`.
    pub(crate) fn dofs(&self, c: usize) -> &[u32] {
        &self.dof[self.ptr[c] as usize..self.ptr[c + 1] as usize]
    }

    /// The triples in cluster `c`.
    pub(crate) fn size(&self, c: usize) -> usize {
        (self.ptr[c + 1] - self.ptr[c]) as usize
    }

    /// The largest cluster (triples).
    pub(crate) fn largest(&self) -> usize {
        (0..self.len()).map(|c| self.size(c)).max().unwrap_or(0)
    }
}

/// `out ← D⁻¹ x` for a block diagonal `D` over the clusters `cl`, the dense
/// inverse of cluster `c`'s block in `inv[inv_ptr[c]..inv_ptr[c + 1]]`
/// (column-major).
pub(crate) fn apply_block_inverse(
    cl: &Clusters,
    inv_ptr: &[usize],
    inv: &[f64],
    x: &[f64],
    out: &mut [f64],
) {
    for c in 0..cl.len() {
        let dofs = cl.dofs(c);
        let inv = &inv[inv_ptr[c]..inv_ptr[c + 1]];
        if let [i] = *dofs {
            apply_lone_block(i as usize, inv, x, out);
            continue;
        }
        apply_dense_block(dofs, inv, x, out);
    }
}

/// `out ← inv x` on the triple `i` alone (`inv` its 3×3 inverse,
/// column-major).
#[inline]
pub(crate) fn apply_lone_block(i: usize, inv: &[f64], x: &[f64], out: &mut [f64]) {
    let (a, b, c) = (x[3 * i], x[3 * i + 1], x[3 * i + 2]);
    for r in 0..3 {
        out[3 * i + r] = inv[r] * a + inv[3 + r] * b + inv[6 + r] * c;
    }
}

/// `out ← inv x` on the triples `dofs` of one cluster (`inv` its `3k × 3k`
/// inverse, column-major).
pub(crate) fn apply_dense_block(dofs: &[u32], inv: &[f64], x: &[f64], out: &mut [f64]) {
    let m = 3 * dofs.len();
    for (p, &dp) in dofs.iter().enumerate() {
        for r in 0..3 {
            let row = 3 * p + r;
            let mut s = 0.0;
            for (q, &dq) in dofs.iter().enumerate() {
                for cc in 0..3 {
                    s += inv[(3 * q + cc) * m + row] * x[3 * dq as usize + cc];
                }
            }
            out[3 * dp as usize + r] = s;
        }
    }
}
