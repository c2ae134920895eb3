//! The exact Hessian of the energy, assembled into a block-sparse pattern
//! (docs/model.md §2): the reference that the finite-difference checks
//! (`tests/hessian.rs`) hold against the analytic forces, and that the
//! semi-implicit step's Gauss–Newton pieces are checked against
//! (`tests/semi_implicit.rs`). No integrator uses it: the semi-implicit step
//! assembles its own PSD pieces ([`crate::integrate::semi_implicit`]).
//!
//! # Decomposition
//!
//! With `p_m = 2κ(V_m − V0_m)` the pressure of cell `m`,
//! ```text
//! ∇²W = Σ_f M_f  +  Σ_m 2κ ∇V_m ∇V_mᵀ  +  Σ_e γ_e ∇²L_e,
//! M_f = Γ_f ∇²A_f  +  Σ_{m ∋ f} p_m Σ_mf ∇²V_f(o_m).
//! ```
//! `V_f(o) = Σ_k ⅙ det(c − o, r_k − o, r_{k+1} − o)` is the face's share of a
//! cell volume, taken about the centre `o_m` of each adjacent cell (the mean of
//! its face centres). The `o` dependence sums to zero over a closed cell, so any
//! per-cell origin gives the exact `∇²V_m`; the cell's own centre keeps the
//! local pieces small and independent of where the tissue sits. Every term is
//! local: `M_f` couples the vertices of face `f`, the Gauss–Newton term those
//! of cell `m`, the edge term its two ends.
//!
//! # Local Hessians
//!
//! Each fan triangle `(p0, p1, p2) = (c, r_k, r_{k+1})` of a face contributes
//! (indices cyclic, `e_a = p_{a−1} − p_{a+1}`, `t = ½ (p1 − p0) × (p2 − p0)`,
//! `n̂ = t/|t|`, `P = I − n̂n̂ᵀ`, `[x]×` the cross-product matrix):
//! ```text
//! ∂²|t|/∂p_a∂p_b = −¼ [e_a]× P [e_b]× / |t|  +  S_ab,
//!     S_{a,a+1} = −½ [n̂]×,  S_{a+1,a} = ½ [n̂]×,  S_aa = 0;
//! ∂²V_tet/∂p_a∂p_{a+1} = −⅙ [q_{a+2}]×,  q_a = p_a − o,  diagonal blocks 0.
//! ```
//! The face centre `c = Σ_j r_j / n` is linear in the vertices, so the chain
//! rule only spreads the `c` rows and columns evenly (`1/n`) over the face.
//! Edge: `∇²L = [[Q, −Q], [−Q, Q]]`, `Q = (I − d̂d̂ᵀ)/L`.
//!
//! # Pattern and storage
//!
//! Unknowns are the live vertices in slot order, three per vertex. The block
//! pattern (every vertex pair sharing a cell, lower triangle) is built once
//! per topology; each assembly refills dense 3×3 block values through maps
//! precomputed per face, cell and edge. The local face matrices are computed
//! in parallel chunks and scattered in a fixed order, so the result does not
//! depend on the number of threads.

use super::{EnergyParams, EnergyTerms, Mechanics, NONE};
use crate::mesh::{Vec3, VertexId};
use crate::tissue::Tissue;
use nalgebra::Matrix3;
use rayon::prelude::*;

const FACE_CHUNK: usize = 256;

/// Block-sparse symmetric Hessian with a per-topology pattern.
#[derive(Clone, Debug, Default)]
pub struct Hessian {
    key: Option<[u64; 5]>,
    pattern_builds: u64,
    assemblies: u64,
    // Unknowns.
    dof_of_slot: Vec<u32>,
    vertices: Vec<VertexId>,
    // Lower block pattern (block columns j, rows i ≥ j, diagonal first).
    bcol_ptr: Vec<u32>,
    brow: Vec<u32>,
    bcol: Vec<u32>,
    bval: Vec<[f64; 9]>,
    diag_block: Vec<u32>,
    // Scatter maps: per face the n×n ordered pairs (NONE where the pair lies in
    // the upper triangle), per cell its sorted dofs and its n(n+1)/2 pairs,
    // per edge its three blocks.
    face_pair_ptr: Vec<usize>,
    face_pair: Vec<u32>,
    face_mat_ptr: Vec<usize>,
    face_mat: Vec<f64>,
    cell_vptr: Vec<u32>,
    cell_dof: Vec<u32>,
    cell_corner_local: Vec<u32>,
    cell_pair_ptr: Vec<usize>,
    cell_pair: Vec<u32>,
    edge_blocks: Vec<[u32; 3]>,
    // Per-assembly scratch.
    cell_centre: Vec<Vec3>,
    cell_grad: Vec<Vec3>,
}

impl Hessian {
    /// An empty Hessian; [`Hessian::assemble`] fills it.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of scalar unknowns (three per live vertex).
    pub fn n_unknowns(&self) -> usize {
        3 * self.vertices.len()
    }

    /// The vertex of each unknown triple: unknowns `3i..3i+3` are the
    /// coordinates of `vertices()[i]`.
    pub fn vertices(&self) -> &[VertexId] {
        &self.vertices
    }

    /// Index of a vertex's unknown triple, if it is live.
    pub fn dof(&self, v: VertexId) -> Option<usize> {
        match self.dof_of_slot.get(v.idx()) {
            Some(&d) if d != NONE => Some(d as usize),
            _ => None,
        }
    }

    /// How many times the sparsity pattern was built (once per topology).
    pub fn pattern_builds(&self) -> u64 {
        self.pattern_builds
    }

    /// How many times values were assembled.
    pub fn assemblies(&self) -> u64 {
        self.assemblies
    }

    /// Number of stored 3×3 blocks (lower triangle, diagonal included).
    pub fn n_blocks(&self) -> usize {
        self.brow.len()
    }

    /// Evaluate energy and forces (into `forces`, by vertex slot) and assemble
    /// the Hessian at the current positions.
    pub fn assemble(
        &mut self,
        t: &Tissue,
        mech: &mut Mechanics,
        p: &EnergyParams,
        forces: &mut [Vec3],
    ) -> EnergyTerms {
        mech.prepare(t, p);
        let terms = mech.forces(t, p, forces);
        let key = self.key_for(t, mech);
        if self.key != Some(key) {
            self.build_pattern(t, mech);
            self.key = Some(key);
            self.pattern_builds += 1;
        }
        self.fill(t, mech, p);
        self.assemblies += 1;
        terms
    }

    /// The pattern key that `t` (flattened in a prepared `mech`) needs: equal
    /// to the stored one when the stored pattern fits.
    fn key_for(&self, t: &Tissue, mech: &Mechanics) -> [u64; 5] {
        [
            t.mesh.topology_version(),
            t.mesh.vertex_capacity() as u64,
            // The layout (faces move between lanes at every build).
            mech.topo.generation,
            mech.topo.face_tension.len() as u64,
            mech.topo.n_live_faces() as u64,
        ]
    }

    fn build_pattern(&mut self, t: &Tissue, mech: &Mechanics) {
        let nv_cap = t.mesh.vertex_capacity();
        self.dof_of_slot.clear();
        self.dof_of_slot.resize(nv_cap, NONE);
        self.vertices.clear();
        for (i, &v) in mech.topo.live_vertices.iter().enumerate() {
            self.dof_of_slot[v as usize] = i as u32;
            self.vertices.push(VertexId(v));
        }
        let n = self.vertices.len();
        let dof = |slot: u32| self.dof_of_slot[slot as usize];
        // Cells: sorted dofs and the local index of every cell-face corner.
        self.cell_vptr.clear();
        self.cell_dof.clear();
        self.cell_corner_local.clear();
        self.cell_vptr.push(0);
        let mut local = Vec::new();
        for c in 0..mech.topo.cell_ref.len() {
            let start = self.cell_dof.len();
            if mech.topo.cell_ref[c] != NONE {
                local.clear();
                for &f in mech.topo.cell_faces(c).0 {
                    for &v in mech.topo.face_corners(f as usize) {
                        local.push(dof(v));
                    }
                }
                local.sort_unstable();
                local.dedup();
                self.cell_dof.extend_from_slice(&local);
                for &f in mech.topo.cell_faces(c).0 {
                    for &v in mech.topo.face_corners(f as usize) {
                        let d = dof(v);
                        let at = self.cell_dof[start..].binary_search(&d).unwrap_or(0);
                        self.cell_corner_local.push(at as u32);
                    }
                }
            }
            self.cell_vptr.push(self.cell_dof.len() as u32);
        }
        // Block pattern: every vertex pair sharing a cell, every edge, every diagonal.
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for i in 0..n as u32 {
            pairs.push((i, i));
        }
        for c in 0..self.cell_vptr.len() - 1 {
            let d = &self.cell_dof[self.cell_vptr[c] as usize..self.cell_vptr[c + 1] as usize];
            for (a, &da) in d.iter().enumerate() {
                for &db in &d[..a] {
                    pairs.push((db, da)); // (col, row), row > col
                }
            }
        }
        for &(e, a, b) in &mech.topo.edge_list {
            if e != NONE {
                let (da, db) = (dof(a), dof(b));
                pairs.push((da.min(db), da.max(db)));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        self.bcol_ptr.clear();
        self.brow.clear();
        self.bcol.clear();
        self.bcol_ptr.resize(n + 1, 0);
        for &(c, r) in &pairs {
            self.bcol_ptr[c as usize + 1] += 1;
            self.brow.push(r);
            self.bcol.push(c);
        }
        for j in 0..n {
            self.bcol_ptr[j + 1] += self.bcol_ptr[j];
        }
        self.diag_block.clear();
        self.diag_block.extend((0..n).map(|j| self.bcol_ptr[j]));
        let find = |bcol_ptr: &[u32], brow: &[u32], row: u32, col: u32| -> u32 {
            let (r, c) = if row >= col { (row, col) } else { (col, row) };
            let s = bcol_ptr[c as usize] as usize;
            let e = bcol_ptr[c as usize + 1] as usize;
            (s + brow[s..e].binary_search(&r).unwrap_or(0)) as u32
        };
        // Face maps.
        self.face_pair_ptr.clear();
        self.face_pair.clear();
        self.face_mat_ptr.clear();
        self.face_pair_ptr.push(0);
        self.face_mat_ptr.push(0);
        let nf = mech.topo.face_tension.len();
        for f in 0..nf {
            let corners = mech.topo.face_corners(f);
            for &va in corners {
                for &vb in corners {
                    let (da, db) = (dof(va), dof(vb));
                    // Block (row a, col b) is stored when a ≥ b.
                    if da >= db {
                        self.face_pair
                            .push(find(&self.bcol_ptr, &self.brow, da, db));
                    } else {
                        self.face_pair.push(NONE);
                    }
                }
            }
            self.face_pair_ptr.push(self.face_pair.len());
            let m = 3 * corners.len();
            self.face_mat_ptr.push(self.face_mat_ptr[f] + m * m);
        }
        self.face_mat.resize(self.face_mat_ptr[nf], 0.0);
        // Cell maps.
        self.cell_pair_ptr.clear();
        self.cell_pair.clear();
        self.cell_pair_ptr.push(0);
        for c in 0..self.cell_vptr.len() - 1 {
            let d = &self.cell_dof[self.cell_vptr[c] as usize..self.cell_vptr[c + 1] as usize];
            for (a, &da) in d.iter().enumerate() {
                for &db in &d[..=a] {
                    self.cell_pair
                        .push(find(&self.bcol_ptr, &self.brow, da, db));
                }
            }
            self.cell_pair_ptr.push(self.cell_pair.len());
        }
        self.edge_blocks.clear();
        for &(e, a, b) in &mech.topo.edge_list {
            if e == NONE {
                // A hole (never read).
                self.edge_blocks.push([NONE; 3]);
                continue;
            }
            let (da, db) = (dof(a), dof(b));
            self.edge_blocks.push([
                self.diag_block[da as usize],
                self.diag_block[db as usize],
                find(&self.bcol_ptr, &self.brow, da, db),
            ]);
        }
        self.bval.resize(self.brow.len(), [0.0; 9]);
    }

    fn fill(&mut self, t: &Tissue, mech: &Mechanics, p: &EnergyParams) {
        let pos = t.mesh.positions();
        let nc = mech.topo.cell_ref.len();
        // Cell centres (mean of face centres) and pressures.
        self.cell_centre.resize(nc, Vec3::zeros());
        for c in 0..nc {
            let faces = mech.topo.cell_faces(c).0;
            let mut o = Vec3::zeros();
            for &f in faces {
                o += mech.face_centre(f as usize).to3();
            }
            self.cell_centre[c] = if faces.is_empty() {
                o
            } else {
                o / faces.len() as f64
            };
        }
        // Pass 1: local face matrices, in parallel chunks (no scatter).
        {
            let nf = mech.topo.face_tension.len();
            let ctx = FaceHessCtx {
                mech,
                pos,
                cell_centre: &self.cell_centre,
            };
            let mut jobs: Vec<(usize, usize, &mut [f64])> = Vec::with_capacity(nf / FACE_CHUNK + 1);
            let mut rest = &mut self.face_mat[..];
            let mut f0 = 0;
            while f0 < nf {
                let f1 = (f0 + FACE_CHUNK).min(nf);
                let len = self.face_mat_ptr[f1] - self.face_mat_ptr[f0];
                let (a, b) = rest.split_at_mut(len);
                jobs.push((f0, f1, a));
                rest = b;
                f0 = f1;
            }
            let run = |job: &mut (usize, usize, &mut [f64])| {
                let (f0, f1) = (job.0, job.1);
                let mut off = 0;
                for f in f0..f1 {
                    let n = mech.topo.face_corners(f).len();
                    let len = 9 * n * n;
                    ctx.face(f, &mut job.2[off..off + len]);
                    off += len;
                }
            };
            if mech.parallel && nf > FACE_CHUNK {
                jobs.par_iter_mut().for_each(run);
            } else {
                jobs.iter_mut().for_each(run);
            }
        }
        // Pass 2: scatter in a fixed order.
        for b in self.bval.iter_mut() {
            *b = [0.0; 9];
        }
        let nf = mech.topo.face_tension.len();
        for f in 0..nf {
            let n = mech.topo.face_corners(f).len();
            let m = 3 * n;
            let mat = &self.face_mat[self.face_mat_ptr[f]..self.face_mat_ptr[f + 1]];
            let pairs = &self.face_pair[self.face_pair_ptr[f]..self.face_pair_ptr[f + 1]];
            for a in 0..n {
                for b in 0..n {
                    let bi = pairs[a * n + b];
                    if bi == NONE {
                        continue;
                    }
                    let blk = &mut self.bval[bi as usize];
                    // Column-major local matrix: entry (row, col) at col*m + row.
                    for cc in 0..3 {
                        for rr in 0..3 {
                            blk[cc * 3 + rr] += mat[(3 * b + cc) * m + 3 * a + rr];
                        }
                    }
                }
            }
        }
        // Gauss–Newton volume term 2κ ∇V_m ∇V_mᵀ.
        let mut k_corner = 0;
        let mut face_grad = Vec::new();
        for c in 0..nc {
            let (vs, ve) = (self.cell_vptr[c] as usize, self.cell_vptr[c + 1] as usize);
            let nloc = ve - vs;
            self.cell_grad.clear();
            self.cell_grad.resize(nloc, Vec3::zeros());
            let (faces, signs) = mech.topo.cell_faces(c);
            for (&f, &sg) in faces.iter().zip(signs) {
                mech.face_volume_gradient(f as usize, &mut face_grad);
                for gv in &face_grad {
                    let l = self.cell_corner_local[k_corner] as usize;
                    self.cell_grad[l] += sg * gv;
                    k_corner += 1;
                }
            }
            let pairs = &self.cell_pair[self.cell_pair_ptr[c]..self.cell_pair_ptr[c + 1]];
            let w = 2.0 * p.kappa_v;
            let mut q = 0;
            for a in 0..nloc {
                for b in 0..=a {
                    let blk = &mut self.bval[pairs[q] as usize];
                    let (ga, gb) = (self.cell_grad[a], self.cell_grad[b]);
                    for cc in 0..3 {
                        for rr in 0..3 {
                            blk[cc * 3 + rr] += w * ga[rr] * gb[cc];
                        }
                    }
                    q += 1;
                }
            }
        }
        // Edges at frozen tension.
        for (k, &(e, a, b)) in mech.topo.edge_list.iter().enumerate() {
            if e == NONE {
                continue;
            }
            let g = t.edge_tension[e as usize];
            let d = pos[b as usize] - pos[a as usize];
            let l = d.norm();
            if l <= 0.0 || g == 0.0 {
                continue;
            }
            let dh = d / l;
            let q = (Matrix3::identity() - dh * dh.transpose()) * (g / l);
            let [ba, bb, bab] = self.edge_blocks[k];
            for cc in 0..3 {
                for rr in 0..3 {
                    let x = q[(rr, cc)];
                    self.bval[ba as usize][cc * 3 + rr] += x;
                    self.bval[bb as usize][cc * 3 + rr] += x;
                    self.bval[bab as usize][cc * 3 + rr] -= x;
                }
            }
        }
    }

    /// Entry `(r, c)` of the matrix (zero outside the pattern).
    pub fn entry(&self, r: usize, c: usize) -> f64 {
        let (bi, bj, rr, cc) = if r / 3 >= c / 3 {
            (r / 3, c / 3, r % 3, c % 3)
        } else {
            (c / 3, r / 3, c % 3, r % 3)
        };
        let (s, e) = (self.bcol_ptr[bj] as usize, self.bcol_ptr[bj + 1] as usize);
        match self.brow[s..e].binary_search(&(bi as u32)) {
            Ok(k) => self.bval[s + k][cc * 3 + rr],
            Err(_) => 0.0,
        }
    }
}

struct FaceHessCtx<'a> {
    mech: &'a Mechanics,
    pos: &'a [Vec3],
    cell_centre: &'a [Vec3],
}

/// The cross-product matrix `[x]×` (`[x]× y = x × y`).
fn skew(x: Vec3) -> Matrix3<f64> {
    Matrix3::new(0.0, -x.z, x.y, x.z, 0.0, -x.x, -x.y, x.x, 0.0)
}

impl FaceHessCtx<'_> {
    /// The local matrix `M_f` of face `f` (column-major, `3n × 3n`).
    fn face(&self, f: usize, out: &mut [f64]) {
        let m = self.mech;
        let corners = m.topo.face_corners(f);
        let n = corners.len();
        if n == 0 {
            // A hole.
            return;
        }
        let dim = 3 * n;
        for x in out.iter_mut() {
            *x = 0.0;
        }
        let gamma = m.topo.face_tension[f];
        // Pressures and origins of the (up to two) cells, with Σ.
        let mut cells: [(f64, Vec3); 2] = [(0.0, Vec3::zeros()); 2];
        let mut ncell = 0;
        for k in 0..2 {
            let c = m.topo.face_cells[f][k];
            // A missing cell (the exterior) is the slot after the last one.
            if (c as usize) < m.topo.cell_ref.len() {
                cells[ncell] = (
                    m.topo.face_signs[f][k] * m.buf.pressure[c as usize],
                    self.cell_centre[c as usize],
                );
                ncell += 1;
            }
        }
        let c = m.face_centre(f).to3();
        let inv_n = 1.0 / n as f64;
        // Accumulated centre terms: S_cc and C_j (the c-row blocks per vertex).
        let mut s_cc = Matrix3::zeros();
        let mut c_row = vec![Matrix3::<f64>::zeros(); n];
        let add = |out: &mut [f64], i: usize, j: usize, b: &Matrix3<f64>| {
            for cc in 0..3 {
                for rr in 0..3 {
                    out[(3 * j + cc) * dim + 3 * i + rr] += b[(rr, cc)];
                }
            }
        };
        for k in 0..n {
            let kn = if k + 1 == n { 0 } else { k + 1 };
            let pts = [
                c,
                self.pos[corners[k] as usize],
                self.pos[corners[kn] as usize],
            ];
            let mut h = [[Matrix3::<f64>::zeros(); 3]; 3];
            // Area.
            let t = 0.5 * (pts[1] - pts[0]).cross(&(pts[2] - pts[0]));
            let tn = t.norm();
            if tn > 0.0 && gamma != 0.0 {
                let nh = t / tn;
                let pm = Matrix3::identity() - nh * nh.transpose();
                let e: [Matrix3<f64>; 3] = [
                    skew(pts[2] - pts[1]),
                    skew(pts[0] - pts[2]),
                    skew(pts[1] - pts[0]),
                ];
                let sn = skew(nh) * 0.5;
                for a in 0..3 {
                    for b in 0..3 {
                        h[a][b] -= e[a] * pm * e[b] * (0.25 * gamma / tn);
                    }
                    let b = (a + 1) % 3;
                    h[a][b] -= sn * gamma;
                    h[b][a] += sn * gamma;
                }
            }
            // Pressure times the tetrahedron volume about each cell's centre.
            for &(pr, o) in &cells[..ncell] {
                if pr == 0.0 {
                    continue;
                }
                for a in 0..3 {
                    let b = (a + 1) % 3;
                    let q = skew(pts[(a + 2) % 3] - o) * (pr / 6.0);
                    h[a][b] -= q;
                    h[b][a] += q;
                }
            }
            // Chain rule through c = Σ r_j / n.
            s_cc += h[0][0];
            c_row[k] += h[0][1];
            c_row[kn] += h[0][2];
            add(out, k, k, &h[1][1]);
            add(out, k, kn, &h[1][2]);
            add(out, kn, k, &h[2][1]);
            add(out, kn, kn, &h[2][2]);
        }
        let s_cc = s_cc * (inv_n * inv_n);
        for i in 0..n {
            for j in 0..n {
                let b = s_cc + c_row[j] * inv_n + c_row[i].transpose() * inv_n;
                add(out, i, j, &b);
            }
        }
    }
}
