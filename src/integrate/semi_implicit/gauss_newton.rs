//! The step matrix `H̃ = B + 2κ G Gᵀ` in pieces that are positive by
//! construction (docs/model.md §3, docs/integrators.md): no eigendecomposition anywhere.
//!
//! - **Face area (Gauss–Newton).** A fan triangle `(p0, p1, p2) = (c, r_k,
//!   r_{k+1})` has vector area `t = ½ (p1 − p0) × (p2 − p0)` and area `|t|`;
//!   `∇²|t| = Jᵀ P J / |t| + n̂·∇²t` with `J = ∂t/∂(p0, p1, p2)` (blocks
//!   `½ [e_a]×`, `e_a = p_{a−1} − p_{a+1}`), `P = I − n̂n̂ᵀ`. The first part is
//!   PSD; the second (bilinear in the points, indefinite) is dropped. The chain
//!   rule through `c = Σ_j r_j / n` is linear, so the face's sum stays PSD.
//!   On a *thin* face (width `2|a|/L_max` below `thin_below`, `|a|` its area,
//!   `L_max` its longest side: a needle) the area is near the tip of its
//!   cone, as a short edge's length is near its own: `P` removes the
//!   curvature along `n̂`, so a corner moving in the face's plane across its
//!   opposite side meets no resistance in the linearized step, which throws
//!   it through and inverts the face. Thin faces get `Jᵀ J / |t|` instead,
//!   the Hessian of the quadratic majorant `|t|²/(2|t₀|) + |t₀|/2` of `|t|`
//!   (the edges' reweighting, below, for the area): PSD, and at least the
//!   Gauss–Newton part (`P ⪯ I`).
//! - **Edge.** `γ_e ∇²L_e = γ_e [[Q, −Q], [−Q, Q]]`, `Q = (I − d̂d̂ᵀ)/L`: exact
//!   and PSD for `γ_e ≥ 0` (negative tensions are clamped at 0, as the model
//!   never has them). On a *short* edge (`L < cone_below`) the line energy is
//!   the tip of a cone, `γ|d|`, whose gradient flips at `d = 0`: a linearized
//!   step there throws the two ends through each other. Short edges get
//!   `Q = I/L` instead, the Hessian of the quadratic majorant
//!   `γ(|d|²/(2L) + L/2)` of the cone (the reweighting of IRLS): exact
//!   transversally, and the axial stiffness `γ/L` keeps an edge that cannot
//!   rearrange (too young, part of a triangle, topologically blocked) near
//!   zero length instead of jumping across it, as the exact flow does.
//! - **Volume.** `2κ ∇V_m ∇V_mᵀ` kept as the low-rank product `2κ G Gᵀ`, `G`
//!   the vertices × cells matrix whose column `m` is `∇V_m`; never assembled.
//!   The pressure curvature `p_m ∇²V_m` is dropped (indefinite).
//!
//! `B` holds the face and edge parts as 3×3 blocks over the vertex pairs that
//! share a face (every edge lies in a face), lower triangle, diagonal block
//! first in each block column. The pattern and the scatter maps are built once
//! per topology ([`Layout`]); each step refills the values.

use crate::energy::EnergyParams;
use crate::mesh::{CellId, EdgeId, FaceId, Vec3, VertexId};
use crate::tissue::Tissue;
use nalgebra::Matrix3;

pub(crate) const NONE: u32 = u32::MAX;

/// The flattened topology with the patterns of `B` and `G` (per topology).
#[derive(Clone, Debug, Default)]
pub struct Layout {
    key: Option<(u64, usize, bool)>,
    /// Unique per build (process-wide): what was derived from one build
    /// stays valid while the id is the same.
    id: u64,
    /// Unknown triple of each vertex slot (`NONE` if dead).
    pub(crate) dof_of_slot: Vec<u32>,
    /// The vertex of each unknown triple.
    pub(crate) vertices: Vec<VertexId>,
    pub(crate) faces: Vec<FaceId>,
    pub(crate) face_ptr: Vec<u32>,
    /// Corner dofs of each face, in loop order.
    pub(crate) face_dof: Vec<u32>,
    pub(crate) cells: Vec<CellId>,
    pub(crate) cell_ptr: Vec<u32>,
    /// Per cell-face: the face's index in `faces` and `Σ`.
    pub(crate) cell_face: Vec<u32>,
    pub(crate) cell_sign: Vec<f64>,
    pub(crate) edges: Vec<EdgeId>,
    /// Tail and head dofs of each edge.
    pub(crate) edge_ends: Vec<[u32; 2]>,
    // B: lower block CSC.
    pub(crate) bcol_ptr: Vec<u32>,
    pub(crate) brow: Vec<u32>,
    /// Per face the `n × n` corner pairs: the block index when the pair lies
    /// in the lower triangle (row dof ≥ column dof), else `NONE`.
    face_pair_ptr: Vec<u32>,
    face_pair: Vec<u32>,
    /// Per edge its blocks (tail, tail), (head, head) and the off-diagonal one.
    edge_blocks: Vec<[u32; 3]>,
    // G: per cell its sorted dofs; per cell-face corner the local index.
    pub(crate) g_ptr: Vec<u32>,
    pub(crate) g_row: Vec<u32>,
    g_corner: Vec<u32>,
    /// Per dof the G entries in its row: `(cell, index into g_row)`.
    pub(crate) vg_ptr: Vec<u32>,
    pub(crate) vg: Vec<(u32, u32)>,
    /// Per entry of `g_row` its place in `vg` (the inverse of `vg`'s second
    /// part).
    pub(crate) g_at: Vec<u32>,
    /// Per cell slot, kept across builds: its corners ([`CellCorners`]).
    cells_cache: CellCorners,
    // Scratch of `build`: the layout face of each face slot.
    face_index: Vec<u32>,
}

/// Per cell slot: its vertex slots, sorted and each once, and per corner of
/// its faces (in the order of its faces and their loops) the place of the
/// corner's vertex among them. Kept across topologies: an update reads again
/// only the cells the mesh's change log names and the cells on the faces it
/// names (a face's loop can change without its cells being logged); all of
/// them for another mesh or a log that does not reach back. Pools grown to
/// twice what the live cells use are compacted (copied, not read again).
#[derive(Clone, Debug, Default)]
pub(crate) struct CellCorners {
    /// The mesh's lineage and topology version it is for.
    key: Option<(u64, u64)>,
    /// Per cell slot `[verts start, len, local start, len]` into the pools.
    span: Vec<[u32; 4]>,
    verts: Vec<u32>,
    local: Vec<u32>,
    // Scratch: per cell slot whether to read it, per vertex slot a marker.
    dirty: Vec<bool>,
    mark: Vec<u32>,
    /// Updates that read every cell.
    pub(crate) full_reads: u64,
}

impl CellCorners {
    fn update(&mut self, m: &crate::mesh::Mesh) {
        let nc = m.cell_capacity();
        let changes = self
            .key
            .and_then(|(lineage, version)| m.changes_since(lineage, version));
        let old = self.span.len();
        self.span.resize(nc, [0; 4]);
        self.dirty.clear();
        self.dirty.resize(nc, changes.is_none());
        match changes {
            Some(ch) => {
                // Slots beyond the old capacity are new cells (logged too).
                for d in &mut self.dirty[old.min(nc)..] {
                    *d = true;
                }
                for c in ch.cells() {
                    if let Some(d) = self.dirty.get_mut(c.idx()) {
                        *d = true;
                    }
                }
                for f in ch.faces() {
                    if m.face_alive(f) {
                        for &(c, _) in m.face_cells(f) {
                            self.dirty[c.idx()] = true;
                        }
                    }
                }
            }
            None => {
                self.verts.clear();
                self.local.clear();
                self.full_reads += 1;
            }
        }
        self.mark.clear();
        self.mark.resize(m.vertex_capacity(), NONE);
        for c in m.cells() {
            if self.dirty[c.idx()] {
                self.read(m, c);
            }
        }
        self.key = Some((m.lineage(), m.topology_version()));
        let used: usize = m.cells().map(|c| self.span[c.idx()][1] as usize).sum();
        if self.verts.len() > 2 * used + 4096 {
            self.compact(m);
        }
    }

    /// The pools with only the live cells' spans, in slot order.
    fn compact(&mut self, m: &crate::mesh::Mesh) {
        let (mut verts, mut local) = (Vec::new(), Vec::new());
        for c in m.cells() {
            let [vs, vl, ls, ll] = self.span[c.idx()];
            let s = [verts.len() as u32, vl, local.len() as u32, ll];
            verts.extend_from_slice(&self.verts[vs as usize..(vs + vl) as usize]);
            local.extend_from_slice(&self.local[ls as usize..(ls + ll) as usize]);
            self.span[c.idx()] = s;
        }
        self.verts = verts;
        self.local = local;
    }

    /// Read cell `c` from the mesh into the pools' ends.
    fn read(&mut self, m: &crate::mesh::Mesh, c: CellId) {
        let vs = self.verts.len();
        for &(f, _) in m.cell_faces(c) {
            for &v in m.face_vertices(f) {
                if self.mark[v.idx()] == NONE {
                    self.mark[v.idx()] = 0;
                    self.verts.push(v.0);
                }
            }
        }
        self.verts[vs..].sort_unstable();
        for (i, &v) in self.verts[vs..].iter().enumerate() {
            self.mark[v as usize] = i as u32;
        }
        let ls = self.local.len();
        for &(f, _) in m.cell_faces(c) {
            for &v in m.face_vertices(f) {
                self.local.push(self.mark[v.idx()]);
            }
        }
        for &v in &self.verts[vs..] {
            self.mark[v as usize] = NONE;
        }
        self.span[c.idx()] = [
            vs as u32,
            (self.verts.len() - vs) as u32,
            ls as u32,
            (self.local.len() - ls) as u32,
        ];
    }
}

impl Layout {
    /// Rebuild if the topology changed; returns whether it did.
    pub fn update(&mut self, t: &Tissue) -> bool {
        self.update_for(t, true)
    }

    /// [`Layout::update`], with `B`'s block pattern only when `with_b` (the
    /// direct step assembles its cluster blocks without it).
    pub fn update_for(&mut self, t: &Tissue, with_b: bool) -> bool {
        let key = (t.mesh.topology_version(), t.mesh.vertex_capacity(), with_b);
        if self.key == Some(key) {
            return false;
        }
        self.build(t, with_b);
        self.key = Some(key);
        true
    }

    /// Every array a build makes, by name (for tests: an updated layout
    /// against a fresh one).
    #[cfg(test)]
    pub(crate) fn arrays(&self) -> Vec<(&'static str, String)> {
        debug_fields!(
            self;
            dof_of_slot,
            vertices,
            faces,
            face_ptr,
            face_dof,
            cells,
            cell_ptr,
            cell_face,
            cell_sign,
            edges,
            edge_ends,
            bcol_ptr,
            brow,
            face_pair_ptr,
            face_pair,
            edge_blocks,
            g_ptr,
            g_row,
            g_corner,
            vg_ptr,
            vg,
            g_at
        )
    }

    /// Cell reads of every cell so far (the rest read only the changes).
    #[cfg(test)]
    pub(crate) fn full_cell_reads(&self) -> u64 {
        self.cells_cache.full_reads
    }

    /// Unique per build of the layout (0 before the first): structures
    /// derived from it (the direct step's pattern) are kept while it stays.
    pub(crate) fn id(&self) -> u64 {
        self.id
    }

    /// The vertex of each unknown triple.
    pub fn vertices(&self) -> &[VertexId] {
        &self.vertices
    }

    /// The edges, with their tail and head unknown triples.
    pub fn edges(&self) -> (&[EdgeId], &[[u32; 2]]) {
        (&self.edges, &self.edge_ends)
    }

    /// Number of scalar unknowns.
    pub fn n_unknowns(&self) -> usize {
        3 * self.vertices.len()
    }

    /// Cells of the step (the columns of `G`).
    pub fn n_cells(&self) -> usize {
        self.cells.len()
    }

    /// Stored 3×3 blocks of `B` (lower triangle with the diagonal).
    pub fn n_blocks(&self) -> usize {
        self.brow.len()
    }

    /// Stored nonzeros of `G` (three per vertex–cell incidence).
    pub fn nnz_g(&self) -> usize {
        3 * self.g_row.len()
    }

    /// The corners (unknown triples) of layout face `f`.
    pub(crate) fn face(&self, f: usize) -> &[u32] {
        &self.face_dof[self.face_ptr[f] as usize..self.face_ptr[f + 1] as usize]
    }

    /// The block index of `(row, col)` in `B` (either order), if stored.
    pub(crate) fn block(&self, a: u32, b: u32) -> Option<(usize, bool)> {
        let (r, c, tr) = if a >= b { (a, b, false) } else { (b, a, true) };
        let (s, e) = (
            self.bcol_ptr[c as usize] as usize,
            self.bcol_ptr[c as usize + 1] as usize,
        );
        self.brow[s..e].binary_search(&r).ok().map(|k| (s + k, tr))
    }

    fn build(&mut self, t: &Tissue, with_b: bool) {
        static BUILDS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        self.id = BUILDS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let m = &t.mesh;
        self.dof_of_slot.clear();
        self.dof_of_slot.resize(m.vertex_capacity(), NONE);
        self.vertices.clear();
        for v in m.vertices() {
            self.dof_of_slot[v.idx()] = self.vertices.len() as u32;
            self.vertices.push(v);
        }
        let dof = |v: VertexId| self.dof_of_slot[v.idx()];
        let mut face_index = std::mem::take(&mut self.face_index);
        face_index.clear();
        face_index.resize(m.face_capacity(), NONE);
        self.faces.clear();
        self.face_ptr.clear();
        self.face_dof.clear();
        self.face_ptr.push(0);
        for f in m.faces() {
            face_index[f.idx()] = self.faces.len() as u32;
            self.faces.push(f);
            self.face_dof
                .extend(m.face_vertices(f).iter().map(|&v| dof(v)));
            self.face_ptr.push(self.face_dof.len() as u32);
        }
        self.cells.clear();
        self.cell_ptr.clear();
        self.cell_face.clear();
        self.cell_sign.clear();
        self.cell_ptr.push(0);
        for c in m.cells() {
            self.cells.push(c);
            for &(f, s) in m.cell_faces(c) {
                self.cell_face.push(face_index[f.idx()]);
                self.cell_sign.push(s.f());
            }
            self.cell_ptr.push(self.cell_face.len() as u32);
        }
        self.face_index = face_index;
        self.edges.clear();
        self.edge_ends.clear();
        for e in m.edges() {
            let ed = m.edge(e);
            self.edges.push(e);
            self.edge_ends.push([dof(ed.tail), dof(ed.head)]);
        }
        // B's pattern: the diagonal and every corner pair of every face.
        let n = self.vertices.len();
        self.bcol_ptr.clear();
        self.brow.clear();
        self.face_pair_ptr.clear();
        self.face_pair.clear();
        self.edge_blocks.clear();
        if with_b {
            let mut pairs: Vec<(u32, u32)> = (0..n as u32).map(|i| (i, i)).collect();
            for f in 0..self.faces.len() {
                let d = &self.face_dof[self.face_ptr[f] as usize..self.face_ptr[f + 1] as usize];
                for &a in d {
                    for &b in d {
                        if a > b {
                            pairs.push((b, a)); // (col, row)
                        }
                    }
                }
            }
            for &[a, b] in &self.edge_ends {
                pairs.push((a.min(b), a.max(b)));
            }
            pairs.sort_unstable();
            pairs.dedup();
            offsets_by_key(
                n,
                pairs.iter().map(|&(c, _)| c as usize),
                &mut self.bcol_ptr,
            );
            self.brow.clear();
            self.brow.extend(pairs.iter().map(|&(_, r)| r));
            self.face_pair_ptr.clear();
            self.face_pair.clear();
            self.face_pair_ptr.push(0);
            for f in 0..self.faces.len() {
                let (s, e) = (self.face_ptr[f] as usize, self.face_ptr[f + 1] as usize);
                for ia in s..e {
                    for ib in s..e {
                        let (a, b) = (self.face_dof[ia], self.face_dof[ib]);
                        let k = if a >= b {
                            self.block(a, b).map_or(NONE, |x| x.0 as u32)
                        } else {
                            NONE
                        };
                        self.face_pair.push(k);
                    }
                }
                self.face_pair_ptr.push(self.face_pair.len() as u32);
            }
            self.edge_blocks.clear();
            for k in 0..self.edge_ends.len() {
                let [a, b] = self.edge_ends[k];
                let da = self.bcol_ptr[a as usize];
                let db = self.bcol_ptr[b as usize];
                let off = self.block(a, b).map_or(NONE, |x| x.0 as u32);
                self.edge_blocks.push([da, db, off]);
            }
            // G's pattern.
        }
        self.g_ptr.clear();
        self.g_row.clear();
        self.g_corner.clear();
        self.g_ptr.push(0);
        // Each cell's sorted vertex slots and its corners' places among them
        // come from the per-cell cache, refreshed for the cells a change
        // touched; the dofs number the live vertices in slot order, so a row
        // of slots in order is a row of dofs in order.
        self.cells_cache.update(m);
        for &c in &self.cells {
            let [vs, vl, ls, ll] = self.cells_cache.span[c.idx()];
            let start = self.g_row.len() as u32;
            self.g_row.extend(
                self.cells_cache.verts[vs as usize..(vs + vl) as usize]
                    .iter()
                    .map(|&v| self.dof_of_slot[v as usize]),
            );
            self.g_corner.extend(
                self.cells_cache.local[ls as usize..(ls + ll) as usize]
                    .iter()
                    .map(|&k| start + k),
            );
            self.g_ptr.push(self.g_row.len() as u32);
        }
        offsets_by_key(n, self.g_row.iter().map(|&r| r as usize), &mut self.vg_ptr);
        let mut fill = self.vg_ptr.clone();
        self.vg.clear();
        self.vg.resize(self.g_row.len(), (0, 0));
        self.g_at.clear();
        self.g_at.resize(self.g_row.len(), 0);
        for c in 0..self.cells.len() {
            for k in self.g_ptr[c] as usize..self.g_ptr[c + 1] as usize {
                let r = self.g_row[k] as usize;
                self.vg[fill[r] as usize] = (c as u32, k as u32);
                self.g_at[k] = fill[r];
                fill[r] += 1;
            }
        }
    }
}

/// The values of `B` (3×3 column-major blocks) and `G` (one vector per
/// vertex–cell incidence) at the current positions.
#[derive(Clone, Debug, Default)]
pub struct StepMatrix {
    pub(crate) bval: Vec<[f64; 9]>,
    pub(crate) gval: Vec<Vec3>,
    /// `2κ`.
    pub(crate) two_kappa: f64,
    face_grad: Vec<Vec3>,
    corner_pos: Vec<Vec3>,
    /// The positions by unknown triple at the last [`StepMatrix::fill_g`].
    pub(crate) dof_pos: Vec<Vec3>,
    /// Per unknown triple: in a cluster of two or more ([`StepMatrix::fill_within`]).
    multi: Vec<bool>,
    gn: FaceGn,
}

/// The offsets of a grouping by key (the first pass of a counting sort):
/// `ptr` gets `n + 1` entries, `ptr[k]..ptr[k + 1]` the places of key `k`
/// (each key `< n`) when the items are laid out by key, in their order.
pub(crate) fn offsets_by_key(n: usize, keys: impl Iterator<Item = usize>, ptr: &mut Vec<u32>) {
    ptr.clear();
    ptr.resize(n + 1, 0);
    for k in keys {
        ptr[k + 1] += 1;
    }
    for i in 0..n {
        ptr[i + 1] += ptr[i];
    }
}

/// Marks the unknown triples in clusters of two or more (`root` from
/// [`super::clusters::cluster_roots`]).
pub(crate) fn multi_of(root: &[u32], multi: &mut Vec<bool>) {
    multi.clear();
    multi.resize(root.len(), false);
    for (i, &ri) in root.iter().enumerate() {
        if ri as usize != i {
            multi[i] = true;
            multi[ri as usize] = true;
        }
    }
}

/// The edge piece `γ(I − d̂d̂ᵀ)/L` of an edge `d` with tension `gamma`
/// (clamped at 0), `γI/L` below `cone_below` (see the module docs); `None`
/// where it vanishes.
pub(crate) fn edge_piece(gamma: f64, d: Vec3, cone_below: f64) -> Option<Matrix3<f64>> {
    let g = gamma.max(0.0);
    let l = d.norm();
    if g == 0.0 || !l.is_finite() {
        return None;
    }
    if l < cone_below {
        // A floor keeps a zero-length edge finite.
        Some(Matrix3::identity() * (g / l.max(1e-3 * cone_below)))
    } else if !(l > 0.0) {
        None
    } else {
        let dh = d / l;
        Some((Matrix3::identity() - dh * dh.transpose()) * (g / l))
    }
}

/// The Gauss–Newton part of one face's area term `Γ A_f` over its corners
/// (the fan about the vertex mean `c`, chained through `c = Σ r_j / n`).
#[derive(Clone, Debug, Default)]
pub(crate) struct FaceGn {
    n: usize,
    /// The corner–corner part, nonzero only for a corner with itself
    /// (`diag[k]`) and with the next one (`next[k]` = block `(k, k+1)`; its
    /// transpose is `(k+1, k)`): each fan triangle couples its two corners.
    diag: Vec<Matrix3<f64>>,
    next: Vec<Matrix3<f64>>,
    c_row: Vec<Matrix3<f64>>,
    s_cc: Matrix3<f64>,
}

impl FaceGn {
    /// The pieces of a face with `n` corners at `at(k)` and tension `gamma`;
    /// `false` where they vanish.
    /// Faces narrower than `thin_below` get the majorant (module docs).
    pub(crate) fn compute(
        &mut self,
        n: usize,
        at: impl Fn(usize) -> Vec3,
        gamma: f64,
        thin_below: f64,
    ) -> bool {
        if gamma == 0.0 {
            return false;
        }
        self.n = n;
        let mut c = Vec3::zeros();
        let (mut area, mut longest) = (Vec3::zeros(), 0.0f64);
        for k in 0..n {
            let (p, q) = (at(k), at(if k + 1 == n { 0 } else { k + 1 }));
            c += p;
            area += p.cross(&q);
            longest = longest.max((q - p).norm());
        }
        c /= n as f64;
        // (P's part: 1 on a face of usual width, 0 on a thin one.)
        let keep_p = if narrower_than(0.5 * area.norm(), longest, thin_below) {
            0.0
        } else {
            1.0
        };
        self.diag.clear();
        self.diag.resize(n, Matrix3::zeros());
        self.next.clear();
        self.next.resize(n, Matrix3::zeros());
        self.c_row.clear();
        self.c_row.resize(n, Matrix3::zeros());
        let mut s_cc = Matrix3::zeros();
        for k in 0..n {
            let kn = if k + 1 == n { 0 } else { k + 1 };
            let pts = [c, at(k), at(kn)];
            let t = 0.5 * (pts[1] - pts[0]).cross(&(pts[2] - pts[0]));
            let tn = t.norm();
            if !(tn > 0.0) {
                continue;
            }
            let nh = t / tn;
            // J_a = ½ [e_a]×; h_ab = Γ/|t| J_aᵀ P J_b
            //   = Γ/(4|t|) [(e_a·e_b) I − e_b e_aᵀ − (n̂×e_a)(n̂×e_b)ᵀ].
            let e = [pts[2] - pts[1], pts[0] - pts[2], pts[1] - pts[0]];
            let u = [nh.cross(&e[0]), nh.cross(&e[1]), nh.cross(&e[2])];
            let w = 0.25 * gamma / tn;
            let h = |a: usize, b: usize| {
                (Matrix3::identity() * e[a].dot(&e[b])
                    - e[b] * e[a].transpose()
                    - u[a] * u[b].transpose() * keep_p)
                    * w
            };
            s_cc += h(0, 0);
            self.c_row[k] += h(0, 1);
            self.c_row[kn] += h(0, 2);
            self.diag[k] += h(1, 1);
            // (h(2, 1) = h(1, 2)ᵀ to the last bit.)
            self.next[k] += h(1, 2);
            self.diag[kn] += h(2, 2);
        }
        let inv_n = 1.0 / n as f64;
        self.s_cc = s_cc * (inv_n * inv_n);
        true
    }

    /// Block `(i, j)` (corners) of the face's Gauss–Newton matrix.
    pub(crate) fn block(&self, i: usize, j: usize) -> Matrix3<f64> {
        let inv_n = 1.0 / self.n as f64;
        let after = |k: usize| if k + 1 == self.n { 0 } else { k + 1 };
        let local = if i == j {
            self.diag[i]
        } else if j == after(i) {
            self.next[i]
        } else if i == after(j) {
            self.next[j].transpose()
        } else {
            Matrix3::zeros()
        };
        local + self.s_cc + self.c_row[j] * inv_n + self.c_row[i].transpose() * inv_n
    }
}

/// Whether a face of area `area` and longest side `longest` is narrower
/// than `width` (its width `2 area / longest`: for a triangle the height on
/// its longest side, for a rectangle twice its width).
pub(crate) fn narrower_than(area: f64, longest: f64, width: f64) -> bool {
    2.0 * area < width * longest
}

/// The cross-product matrix `[x]×` (`[x]× y = x × y`).
#[cfg(test)]
fn skew(x: Vec3) -> Matrix3<f64> {
    Matrix3::new(0.0, -x.z, x.y, x.z, 0.0, -x.x, -x.y, x.x, 0.0)
}

fn add_block(blk: &mut [f64; 9], m: &Matrix3<f64>, scale: f64) {
    for c in 0..3 {
        for r in 0..3 {
            blk[c * 3 + r] += scale * m[(r, c)];
        }
    }
}

/// Which pieces [`StepMatrix::fill`] includes (all, for the integrator).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pieces {
    /// The Gauss–Newton face-area blocks.
    pub area: bool,
    /// The edge-tension blocks.
    pub edges: bool,
    /// Edges shorter than this get the isotropic `γ I / L` instead of the exact
    /// `γ (I − d̂d̂ᵀ)/L` (0: none; see [`StepMatrix::fill`]).
    pub cone_below: f64,
    /// Faces narrower than this (width `2|a|/L_max`) get the majorant
    /// `Γ JᵀJ/|t|` instead of the Gauss–Newton `Γ JᵀPJ/|t|` (0: none; see
    /// the module docs).
    pub thin_below: f64,
}

impl Default for Pieces {
    fn default() -> Self {
        Self {
            area: true,
            edges: true,
            cone_below: 0.0,
            thin_below: 0.0,
        }
    }
}

impl StepMatrix {
    /// Refill `B` and `G` at the current positions of `t` (face tensions by
    /// class from the current layers, edge tensions frozen).
    pub fn fill(&mut self, lay: &Layout, t: &Tissue, p: &EnergyParams, pieces: Pieces) {
        self.fill_within(lay, t, p, pieces, None);
    }

    /// [`StepMatrix::fill`], with `roots` (a cluster root per unknown
    /// triple) only the matrix `D` of the direct step: the edge pieces'
    /// blocks inside a cluster, and the face-area pieces of the faces with a
    /// corner in a cluster of two or more vertices (the faces of short edges,
    /// where the area term is stiff), inside the clusters; every other block
    /// is left zero (the explicit part of the step).
    pub fn fill_within(
        &mut self,
        lay: &Layout,
        t: &Tissue,
        p: &EnergyParams,
        pieces: Pieces,
        roots: Option<&[u32]>,
    ) {
        self.fill_g(lay, t, p);
        let pos = t.mesh.positions();
        let at = |d: u32| pos[lay.vertices[d as usize].idx()];
        self.bval.clear();
        self.bval.resize(lay.brow.len(), [0.0; 9]);
        // The unknowns in clusters of two or more.
        if let Some(r) = roots {
            multi_of(r, &mut self.multi);
        }
        if pieces.area {
            let mut gn = std::mem::take(&mut self.gn);
            for (f, &fid) in lay.faces.iter().enumerate() {
                let corners = lay.face(f);
                if roots.is_some() && !corners.iter().any(|&d| self.multi[d as usize]) {
                    continue;
                }
                let gamma = p.face_tension(t.face_class[fid.idx()]);
                if !gn.compute(corners.len(), |k| at(corners[k]), gamma, pieces.thin_below) {
                    continue;
                }
                let n = corners.len();
                let pairs = &lay.face_pair
                    [lay.face_pair_ptr[f] as usize..lay.face_pair_ptr[f + 1] as usize];
                for i in 0..n {
                    for j in 0..n {
                        let bi = pairs[i * n + j];
                        if bi == NONE
                            || roots.is_some_and(|r| {
                                i != j && r[corners[i] as usize] != r[corners[j] as usize]
                            })
                        {
                            continue;
                        }
                        add_block(&mut self.bval[bi as usize], &gn.block(i, j), 1.0);
                    }
                }
            }
            self.gn = gn;
        }
        if pieces.edges {
            for (k, &e) in lay.edges.iter().enumerate() {
                let [a, b] = lay.edge_ends[k];
                let Some(qm) =
                    edge_piece(t.edge_tension[e.idx()], at(b) - at(a), pieces.cone_below)
                else {
                    continue;
                };
                let [ba, bb, bab] = lay.edge_blocks[k];
                add_block(&mut self.bval[ba as usize], &qm, 1.0);
                add_block(&mut self.bval[bb as usize], &qm, 1.0);
                if roots.is_none_or(|r| r[a as usize] == r[b as usize]) {
                    add_block(&mut self.bval[bab as usize], &qm, -1.0);
                }
            }
        }
    }

    /// The volume part alone: `G`'s values (the cells' volume gradients) and
    /// `2κ`.
    pub fn fill_g(&mut self, lay: &Layout, t: &Tissue, p: &EnergyParams) {
        // The positions by unknown triple (one pass in slot order; the face
        // loops below then read them with one index).
        let pos = t.mesh.positions();
        self.dof_pos.clear();
        self.dof_pos
            .extend(lay.vertices.iter().map(|v| pos[v.idx()]));
        let pos = &self.dof_pos;
        let at = |d: u32| pos[d as usize];
        self.two_kappa = 2.0 * p.kappa_v;
        // The tissue's vertex mean as the volume origin (keeps products small).
        let mut o = Vec3::zeros();
        for q in pos {
            o += q;
        }
        if !lay.vertices.is_empty() {
            o /= lay.vertices.len() as f64;
        }
        // Per-corner volume gradients of each face (∂V_f/∂r_j), then G.
        self.face_grad.clear();
        self.face_grad.resize(lay.face_dof.len(), Vec3::zeros());
        // (The corners' positions gathered once per face; no `%` in the
        // loops.)
        let mut ps = std::mem::take(&mut self.corner_pos);
        for f in 0..lay.faces.len() {
            let s = lay.face_ptr[f] as usize;
            let corners = lay.face(f);
            let n = corners.len();
            ps.clear();
            ps.extend(corners.iter().map(|&d| at(d)));
            let mut c = Vec3::zeros();
            for x in &ps {
                c += x;
            }
            c /= n as f64;
            let mut vec_area = Vec3::zeros();
            for k in 0..n {
                let kn = if k + 1 == n { 0 } else { k + 1 };
                vec_area += ps[k].cross(&ps[kn]);
            }
            vec_area *= 0.5;
            let co = (c - o) / 6.0;
            let shared = vec_area / (3.0 * n as f64);
            for k in 0..n {
                let next = ps[if k + 1 == n { 0 } else { k + 1 }];
                let prev = ps[if k == 0 { n - 1 } else { k - 1 }];
                self.face_grad[s + k] = (next - prev).cross(&co) + shared;
            }
        }
        self.corner_pos = ps;
        self.gval.clear();
        self.gval.resize(lay.g_row.len(), Vec3::zeros());
        let mut q = 0;
        for c in 0..lay.cells.len() {
            for k in lay.cell_ptr[c] as usize..lay.cell_ptr[c + 1] as usize {
                let f = lay.cell_face[k] as usize;
                let sg = lay.cell_sign[k];
                for s in lay.face_ptr[f] as usize..lay.face_ptr[f + 1] as usize {
                    self.gval[lay.g_corner[q] as usize] += sg * self.face_grad[s];
                    q += 1;
                }
            }
        }
    }

    /// `y = shift·x + B x` (lengths [`Layout::n_unknowns`]).
    pub fn mul_b(&self, lay: &Layout, shift: f64, x: &[f64], y: &mut [f64]) {
        for (yi, xi) in y.iter_mut().zip(x) {
            *yi = shift * xi;
        }
        let n = lay.vertices.len();
        for j in 0..n {
            let xj = [x[3 * j], x[3 * j + 1], x[3 * j + 2]];
            let (s, e) = (lay.bcol_ptr[j] as usize, lay.bcol_ptr[j + 1] as usize);
            let mut yj = [0.0; 3];
            for k in s..e {
                let i = lay.brow[k] as usize;
                let b = &self.bval[k];
                for r in 0..3 {
                    y[3 * i + r] += b[r] * xj[0] + b[3 + r] * xj[1] + b[6 + r] * xj[2];
                }
                if i != j {
                    let xi = [x[3 * i], x[3 * i + 1], x[3 * i + 2]];
                    for (c, yc) in yj.iter_mut().enumerate() {
                        *yc += b[3 * c] * xi[0] + b[3 * c + 1] * xi[1] + b[3 * c + 2] * xi[2];
                    }
                }
            }
            for c in 0..3 {
                y[3 * j + c] += yj[c];
            }
        }
    }

    /// `w = Gᵀ x` (length `n_cells`).
    pub fn mul_gt(&self, lay: &Layout, x: &[f64], w: &mut [f64]) {
        for (c, wc) in w.iter_mut().enumerate() {
            let mut s = 0.0;
            for k in lay.g_ptr[c] as usize..lay.g_ptr[c + 1] as usize {
                let i = lay.g_row[k] as usize;
                let g = &self.gval[k];
                s += g.x * x[3 * i] + g.y * x[3 * i + 1] + g.z * x[3 * i + 2];
            }
            *wc = s;
        }
    }

    /// `y += scale · G u`.
    pub fn add_g(&self, lay: &Layout, u: &[f64], scale: f64, y: &mut [f64]) {
        for (c, &uc) in u.iter().enumerate() {
            let a = scale * uc;
            for k in lay.g_ptr[c] as usize..lay.g_ptr[c + 1] as usize {
                let i = lay.g_row[k] as usize;
                let g = &self.gval[k];
                y[3 * i] += a * g.x;
                y[3 * i + 1] += a * g.y;
                y[3 * i + 2] += a * g.z;
            }
        }
    }

    /// Block `(i, j)` of `B` (zero outside the pattern).
    pub fn b_block(&self, lay: &Layout, i: u32, j: u32) -> Matrix3<f64> {
        match lay.block(i, j) {
            Some((k, tr)) => {
                let m = Matrix3::from_column_slice(&self.bval[k]);
                if tr {
                    m.transpose()
                } else {
                    m
                }
            }
            None => Matrix3::zeros(),
        }
    }

    /// The dense `B` (for tests on small tissues).
    pub fn dense_b(&self, lay: &Layout) -> nalgebra::DMatrix<f64> {
        let n = lay.n_unknowns();
        let mut a = nalgebra::DMatrix::zeros(n, n);
        let nv = lay.vertices.len();
        for j in 0..nv {
            for k in lay.bcol_ptr[j] as usize..lay.bcol_ptr[j + 1] as usize {
                let i = lay.brow[k] as usize;
                let b = Matrix3::from_column_slice(&self.bval[k]);
                for r in 0..3 {
                    for c in 0..3 {
                        a[(3 * i + r, 3 * j + c)] = b[(r, c)];
                        a[(3 * j + c, 3 * i + r)] = b[(r, c)];
                    }
                }
            }
        }
        a
    }

    /// The dense `G` (for tests on small tissues).
    pub fn dense_g(&self, lay: &Layout) -> nalgebra::DMatrix<f64> {
        let mut g = nalgebra::DMatrix::zeros(lay.n_unknowns(), lay.n_cells());
        for c in 0..lay.cells.len() {
            for k in lay.g_ptr[c] as usize..lay.g_ptr[c + 1] as usize {
                let i = lay.g_row[k] as usize;
                for r in 0..3 {
                    g[(3 * i + r, c)] = self.gval[k][r];
                }
            }
        }
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed form of `[e_a]×ᵀ P [e_b]×` used in the face pass.
    #[test]
    fn the_closed_form_of_the_triangle_gauss_newton_block_matches_the_product() {
        let e = [
            Vec3::new(0.3, -0.2, 0.1),
            Vec3::new(-0.5, 0.4, 0.05),
            Vec3::new(0.2, -0.2, -0.15),
        ];
        let n = e[0].cross(&e[1]).normalize();
        let pm = Matrix3::identity() - n * n.transpose();
        for a in 0..3 {
            for b in 0..3 {
                let want = skew(e[a]).transpose() * pm * skew(e[b]);
                let got = Matrix3::identity() * e[a].dot(&e[b])
                    - e[b] * e[a].transpose()
                    - n.cross(&e[a]) * n.cross(&e[b]).transpose();
                assert!((want - got).amax() < 1e-14, "{a}{b}: {want} vs {got}");
            }
        }
    }

    /// A face's pieces as one dense `3n × 3n` matrix.
    fn dense(p: &[Vec3], gamma: f64, thin_below: f64) -> nalgebra::DMatrix<f64> {
        let n = p.len();
        let mut gn = FaceGn::default();
        assert!(gn.compute(n, |k| p[k], gamma, thin_below));
        nalgebra::DMatrix::from_fn(3 * n, 3 * n, |r, c| gn.block(r / 3, c / 3)[(r % 3, c % 3)])
    }

    /// On a needle (a triangle 0.0046 wide and 0.48 long) the Gauss–Newton
    /// piece has no curvature along the motion that closes it in its plane
    /// (its short side's ends moving towards each other across the long
    /// axis), which is why a long linearized step throws them through; the
    /// majorant has, and its curvature there is `Γ Σ |dt_k/ds|² / |t_k|`
    /// over the fan triangles (by central differences of the `t_k`). Both
    /// are PSD, the majorant exceeds the Gauss–Newton piece by a PSD
    /// matrix, and a face of usual width keeps the Gauss–Newton piece.
    #[test]
    fn a_thin_face_gets_the_area_majorant_with_curvature_along_its_closing() {
        let gamma = 1.3;
        let needle = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.48, 0.0023, 0.01),
            Vec3::new(0.48, -0.0023, 0.01),
        ];
        let x = nalgebra::DVector::from_vec(vec![0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 1.0, 0.0]);
        let gn = dense(&needle, gamma, 0.0);
        let maj = dense(&needle, gamma, 0.02);
        let eig = |a: &nalgebra::DMatrix<f64>| a.clone().symmetric_eigen().eigenvalues;
        let scale = maj.amax();
        assert!(eig(&gn).min() >= -1e-12 * scale);
        assert!(eig(&maj).min() >= -1e-12 * scale);
        let extra = &maj - &gn;
        assert!(extra.amax() > 1e-3 * scale);
        assert!(eig(&extra).min() >= -1e-12 * scale);
        let along = |a: &nalgebra::DMatrix<f64>| (x.transpose() * a * &x)[(0, 0)];
        assert!(along(&gn).abs() <= 1e-12 * scale, "{}", along(&gn));
        // Σ_k Γ |dt_k/ds|² / |t_k| along x.
        let fan = |s: f64| -> Vec<Vec3> {
            let q: Vec<Vec3> = (0..3)
                .map(|k| needle[k] + s * Vec3::new(x[3 * k], x[3 * k + 1], x[3 * k + 2]))
                .collect();
            let c = (q[0] + q[1] + q[2]) / 3.0;
            (0..3)
                .map(|k| 0.5 * (q[k] - c).cross(&(q[(k + 1) % 3] - c)))
                .collect()
        };
        let h = 1e-7;
        let (t0, tp, tm) = (fan(0.0), fan(h), fan(-h));
        let want: f64 = (0..3)
            .map(|k| gamma * ((tp[k] - tm[k]) / (2.0 * h)).norm_squared() / t0[k].norm())
            .sum();
        assert!(want > 0.0);
        assert!(
            (along(&maj) - want).abs() <= 1e-6 * want,
            "{} vs {want}",
            along(&maj)
        );
        let wide = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.3, 0.0, 0.0),
            Vec3::new(0.15, 0.26, 0.0),
        ];
        assert_eq!(dense(&wide, gamma, 0.02), dense(&wide, gamma, 0.0));
    }
}
