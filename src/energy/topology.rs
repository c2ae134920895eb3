//! The flattened topology of a tissue: the part of a force evaluation that
//! depends on the mesh's connectivity, the face classes and the tension
//! parameters only. [`super::Mechanics`] builds it once per topology (the way
//! faer keeps a factorization's symbolic part) and every evaluation reads it;
//! the per-evaluation buffers (positions, areas, volumes, gradients) are
//! [`super::Buffers`], sized from it.
//!
//! Layout (see the module docs of [`super`]): live faces in a dense order (by
//! vertex count, then slot; in large tissues within blocks of slots), dealt
//! into lane groups of four faces with the same count; cells by slot with
//! their faces as dense indices; live edges in a dense order, in rows of
//! four; per vertex slot its corners and edges in fixed-size slots, the rest
//! in a list.

use super::EnergyParams;
use crate::mesh::FaceId;
use crate::tissue::Tissue;

/// Faces, cells and vertices are processed in chunks of this many elements;
/// chunks of one pass are independent, so any split gives the same bits.
pub(crate) const CHUNK: usize = 512;
/// An index that is absent (a dead slot).
pub(crate) const NONE: u32 = u32::MAX;
/// Marks, in a vertex's edge list, an edge whose tail is the vertex.
pub(crate) const TAIL: u32 = 1 << 31;
/// Marks, in a vertex's further corners and edges, an edge.
pub(crate) const EDGE: u32 = 1 << 30;
/// A vertex's corners and edges held in fixed-size slots (more go to a list).
pub(crate) const VERTEX_CORNERS: usize = 6;
pub(crate) const VERTEX_EDGES: usize = 4;

#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct VertexSlots {
    /// Corners as `4 × corner row + lane`.
    pub(crate) corners: [u32; VERTEX_CORNERS],
    /// Edges as dense edge indices, `TAIL` set where the vertex is the tail.
    pub(crate) edges: [u32; VERTEX_EDGES],
}

/// In tissues of at least `BLOCKED_FACES` face slots (about 37,000 cells),
/// the faces are ordered by vertex count within blocks of `FACE_BLOCK` slots
/// rather than over all of them: the slots follow the Z-order curve after a
/// renumbering, so the vertices a block's lane groups gather lie close
/// together in memory instead of being swept once per vertex count (at 10⁵
/// cells a force evaluation 131 → 98 ms). Smaller tissues keep one block
/// (the order and so the bits of earlier versions; there blocks gain nothing).
const BLOCKED_FACES: usize = 1 << 18;
const FACE_BLOCK: usize = 8192;

/// The face passes work on chunks of this many lane groups (≈ `CHUNK` faces).
pub(crate) const GROUP_CHUNK: usize = CHUNK / 4;

/// Four faces with `n` vertices each, side by side in the lanes of the kernel.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Group {
    pub(crate) n: u32,
    /// First dense face; the group's faces are `face..face + used`.
    pub(crate) face: u32,
    /// Lanes in use (1 to 4); the others repeat the last face.
    pub(crate) used: u32,
    /// First row in `lane_ring`.
    pub(crate) ring: u32,
    /// First corner row (in `grad`).
    pub(crate) row: u32,
}

/// What `prepare` reads of a face's cells, by slot.
#[derive(Clone, Copy, Debug, Default)]
struct SlotFace {
    cells: [u32; 2],
    signs: [f64; 2],
}

/// What [`Topology::build`] keeps of the mesh between builds, by slot: each
/// face's vertex loop and cells, each cell's faces, read from the mesh only
/// for the faces and cells a change touched ([`crate::mesh::Mesh::changes_since`]);
/// the mesh's per-element lists are scattered in memory, these are compact.
#[derive(Clone, Debug, Default)]
struct PrepareScratch {
    /// The live face slots by vertex count, then slot, within blocks of slots
    /// (the dense order), and the counting sort's cursor per vertex count.
    order: Vec<u32>,
    size_start: Vec<u32>,
    /// Per vertex slot: corners and edges placed so far (saturating: past
    /// the fixed slots only "more" matters).
    filled: Vec<[u8; 2]>,
    /// Corners and edges beyond a vertex's slots, as (vertex, entry).
    extra: Vec<(u32, u32)>,
    /// Per face slot: where its vertex loop starts in `slot_verts` and its
    /// length (0: no live face).
    slot_ptr: Vec<u32>,
    slot_len: Vec<u32>,
    slot_verts: Vec<u32>,
    slot_face: Vec<SlotFace>,
    /// Per cell slot: its faces (slot and Σ) in `cell_pool`, start and length.
    cell_span: Vec<(u32, u32)>,
    cell_pool: Vec<(u32, f64)>,
    /// Live corners and cell faces at the last full read (the pools are read
    /// again in full when they outgrow twice that).
    corners: usize,
    cell_faces: usize,
}

impl PrepareScratch {
    /// Read face `f` from the mesh (nothing if it is dead).
    fn read_face(&mut self, m: &crate::mesh::Mesh, f: FaceId) {
        let i = f.idx();
        if !m.face_alive(f) {
            self.slot_len[i] = 0;
            return;
        }
        let verts = m.face_vertices(f);
        self.slot_ptr[i] = self.slot_verts.len() as u32;
        self.slot_len[i] = verts.len() as u32;
        self.slot_verts.extend(verts.iter().map(|v| v.0));
        let sf = &mut self.slot_face[i];
        // The exterior: `NONE` here, the pressure slot after the last cell
        // (which moves with the cell capacity) in the built arrays.
        sf.cells = [NONE; 2];
        sf.signs = [0.0; 2];
        for (k, &(c, s)) in m.face_cells(f).iter().take(2).enumerate() {
            sf.cells[k] = c.0;
            sf.signs[k] = s.f();
        }
    }

    /// Read cell `c` from the mesh (no faces if it is dead).
    fn read_cell(&mut self, m: &crate::mesh::Mesh, c: crate::mesh::CellId) {
        if !m.cell_alive(c) {
            self.cell_span[c.idx()] = (0, 0);
            return;
        }
        let faces = m.cell_faces(c);
        self.cell_span[c.idx()] = (self.cell_pool.len() as u32, faces.len() as u32);
        self.cell_pool
            .extend(faces.iter().map(|&(f, s)| (f.0, s.f())));
    }

    /// Bring the per-slot copies up to date with `m`: in full (`changes`
    /// `None`, or the pools grown too large), else for the faces and cells
    /// touched.
    fn update(&mut self, m: &crate::mesh::Mesh, changes: Option<crate::mesh::Changes<'_>>) {
        let (nf, nc) = (m.face_capacity(), m.cell_capacity());
        let changes = changes.filter(|_| {
            self.slot_verts.len() <= 2 * self.corners + 4096
                && self.cell_pool.len() <= 2 * self.cell_faces + 4096
        });
        self.slot_ptr.resize(nf, 0);
        self.slot_len.resize(nf, 0);
        self.slot_face.resize(nf, SlotFace::default());
        self.cell_span.resize(nc, (0, 0));
        match changes {
            Some(ch) => {
                for f in ch.faces() {
                    self.read_face(m, f);
                }
                for c in ch.cells() {
                    self.read_cell(m, c);
                }
            }
            None => {
                self.slot_verts.clear();
                self.cell_pool.clear();
                for i in 0..nf {
                    self.read_face(m, FaceId::from_idx(i));
                }
                for i in 0..nc {
                    self.read_cell(m, crate::mesh::CellId::from_idx(i));
                }
                self.corners = self.slot_verts.len();
                self.cell_faces = self.cell_pool.len();
            }
        }
    }
}

/// A vertex's next corner or edge `q`: into its fixed `slots` while `placed`
/// (how many it has so far, saturating) is below their number, else `more`
/// (the vertex and the entry as its `vert_more` list holds it) into `extra`.
#[inline(always)]
fn place(
    slots: &mut [u32],
    placed: &mut u8,
    q: u32,
    more: (u32, u32),
    extra: &mut Vec<(u32, u32)>,
) {
    match slots.get_mut(*placed as usize) {
        Some(slot) => *slot = q,
        None => extra.push(more),
    }
    *placed = placed.saturating_add(1);
}

/// The flattened topology and face tensions of one tissue (module docs).
#[derive(Clone, Debug, Default)]
pub(crate) struct Topology {
    /// What it was built for: the mesh's lineage and topology version, the
    /// tissue's layer version (the face classes) and the parameters (the
    /// tensions).
    key: Option<(u64, u64, u64, EnergyParams)>,
    // Faces (dense index over live faces, by vertex count, then slot, within
    // blocks of slots in large tissues); a face's corners are the slots
    // `face_ptr[i]..face_ptr[i + 1]`.
    pub(crate) face_ptr: Vec<u32>,
    pub(crate) corner_vertex: Vec<u32>,
    // Lane groups: four faces with the same vertex count, handled side by side
    // (the last group of a count repeats its last face in the unused lanes).
    // `groups` ends with a sentinel holding the totals.
    pub(crate) groups: Vec<Group>,
    /// Per group, `n + 1` rows of the lanes' vertices (the loop closed).
    pub(crate) lane_ring: Vec<[u32; 4]>,
    /// Per group, the lanes' dense faces.
    pub(crate) lane_face: Vec<[u32; 4]>,
    /// Per dense face: its place `4 × group + lane`.
    pub(crate) face_lane: Vec<u32>,
    /// Where the chunks of the face passes start and end: group indices, and
    /// the dense faces and corner rows there.
    pub(crate) group_chunks: Vec<usize>,
    pub(crate) chunk_faces: Vec<usize>,
    pub(crate) chunk_rows: Vec<usize>,
    pub(crate) face_tension: Vec<f64>,
    /// The (up to two) cells of each face; a missing one (the exterior) is
    /// `cell_capacity`, the pressure slot after the last cell, which holds 0.
    pub(crate) face_cells: Vec<[u32; 2]>,
    pub(crate) face_signs: Vec<[f64; 2]>,
    // Cells (by slot): their faces as dense face indices with Σ, and whether
    // the slot holds a cell (`NONE` if not, 0 if so).
    pub(crate) cell_ptr: Vec<u32>,
    pub(crate) cell_face: Vec<u32>,
    pub(crate) cell_sign: Vec<f64>,
    pub(crate) cell_ref: Vec<u32>,
    // Edges (dense over live edges): slot, tail, head.
    pub(crate) edge_list: Vec<(u32, u32, u32)>,
    // Slot → dense index of edges and faces.
    pub(crate) edge_dense: Vec<u32>,
    pub(crate) face_dense: Vec<u32>,
    /// Per vertex slot: its first `VERTEX_CORNERS` corners (as
    /// `4 × corner row + lane`) and `VERTEX_EDGES` edges, padded with the
    /// zero corner row and the zero edge row.
    pub(crate) vert_slots: Vec<VertexSlots>,
    /// Per vertex slot, its further corners and edges (edges flagged `EDGE`).
    pub(crate) vert_more_ptr: Vec<u32>,
    pub(crate) vert_more: Vec<u32>,
    /// Per row of four dense edges (the last row's unused lanes repeat its
    /// first edge):
    /// their tails, heads and slots.
    pub(crate) edge_rows: Vec<[[u32; 4]; 3]>,
    pub(crate) live_vertices: Vec<u32>,
    scratch: PrepareScratch,
    /// The block of face slots the dense order sorts within (`None`: by
    /// size, `BLOCKED_FACES`; set by tests).
    pub(crate) face_block: Option<usize>,
    /// Builds that read the whole mesh (not only its changes).
    pub(crate) full_reads: u64,
}

impl Topology {
    /// Whether this is the topology of `t` with the tensions of `p`.
    pub(crate) fn is_for(&self, t: &Tissue, p: &EnergyParams) -> bool {
        self.key == Some(Self::key_of(t, p))
    }

    fn key_of(t: &Tissue, p: &EnergyParams) -> (u64, u64, u64, EnergyParams) {
        (
            t.mesh.lineage(),
            t.mesh.topology_version(),
            t.layer_version,
            *p,
        )
    }

    /// Flatten the topology and face tensions of `t` (reusing the arrays).
    /// The mesh is read again only where it changed since the last build
    /// (the faces and cells its change log names; all of it for a first
    /// build or another mesh): the result is the same as from a fresh
    /// topology.
    pub(crate) fn build(&mut self, t: &Tissue, p: &EnergyParams) {
        let m = &t.mesh;
        let changes = self
            .key
            .and_then(|(lineage, version, ..)| m.changes_since(lineage, version));
        self.key = Some(Self::key_of(t, p));
        if changes.is_none() {
            self.full_reads += 1;
        }
        self.scratch.update(m, changes);
        let rows = self.build_faces(t, p);
        self.build_cells(m);
        // Fixed-size slots (the usual bulk vertex: six faces, four edges) keep
        // the vertex pass free of data-dependent loop exits; a vertex's
        // corners are in ascending (row, lane) order, its edges in ascending
        // dense order, and the ones beyond its slots go to its `vert_more`
        // list (corners, then edges). Unused slots point at the zero corner
        // row (after the last row) and the zero edge row (after the last
        // row of edges).
        let nv_cap = m.vertex_capacity();
        let zero_corner = 4 * rows;
        let zero_edge = 4 * m.n_edges().div_ceil(4) as u32;
        self.vert_slots.clear();
        self.vert_slots.resize(
            nv_cap,
            VertexSlots {
                corners: [zero_corner; VERTEX_CORNERS],
                edges: [zero_edge; VERTEX_EDGES],
            },
        );
        self.scratch.filled.clear();
        self.scratch.filled.resize(nv_cap, [0, 0]);
        self.scratch.extra.clear();
        self.build_groups();
        debug_assert_eq!(self.groups.last().map_or(0, |g| g.row), rows);
        self.build_edges(m);
        debug_assert_eq!(zero_edge, 4 * self.edge_rows.len() as u32);
        // Stable: per vertex, corners (pushed first) before edges.
        let extra = &mut self.scratch.extra;
        extra.sort_by_key(|&(v, _)| v);
        self.vert_more_ptr.clear();
        self.vert_more_ptr.resize(nv_cap + 1, 0);
        for &(v, _) in extra.iter() {
            self.vert_more_ptr[v as usize + 1] += 1;
        }
        for i in 0..nv_cap {
            self.vert_more_ptr[i + 1] += self.vert_more_ptr[i];
        }
        self.vert_more.clear();
        self.vert_more.extend(extra.iter().map(|&(_, q)| q));
        self.live_vertices.clear();
        self.live_vertices.extend(m.vertices().map(|v| v.0));
    }

    /// The faces in dense order (by vertex count, then by slot, within blocks
    /// of slots in large tissues: runs of faces with the same count keep the
    /// kernel's inner loops branch-predictable),
    /// their corners, tensions and cells. Returns the corner rows the lane
    /// groups will take (`n` per group of up to four `n`-gons).
    fn build_faces(&mut self, t: &Tissue, p: &EnergyParams) -> u32 {
        let m = &t.mesh;
        let scratch = &mut self.scratch;
        // A counting sort of the live slots by vertex count within each
        // block of slots (`BLOCKED_FACES`).
        let (count, order) = (&mut scratch.size_start, &mut scratch.order);
        order.clear();
        let nslot = scratch.slot_len.len();
        let block = match self.face_block {
            Some(b) => b,
            None if nslot >= BLOCKED_FACES => FACE_BLOCK,
            None => nslot,
        }
        .max(1);
        for (b, lens) in scratch.slot_len.chunks(block).enumerate() {
            count.fill(0);
            for &n in lens {
                let n = n as usize;
                if count.len() <= n {
                    count.resize(n + 1, 0);
                }
                count[n] += 1;
            }
            let mut at = order.len() as u32;
            for c in count.iter_mut().skip(1) {
                let here = *c;
                *c = at;
                at += here;
            }
            order.resize(at as usize, 0);
            for (i, &n) in lens.iter().enumerate() {
                if n != 0 {
                    let at = &mut count[n as usize];
                    order[*at as usize] = (b * block + i) as u32;
                    *at += 1;
                }
            }
        }
        // The corner rows of the lane groups `build_groups` will make: `n`
        // per group of up to four in each run of `n`-gons.
        let (mut rows, mut run, mut run_n) = (0u32, 0u32, 0u32);
        for &f in order.iter() {
            let n = scratch.slot_len[f as usize];
            if n != run_n {
                rows += run_n * run.div_ceil(4);
                (run, run_n) = (0, n);
            }
            run += 1;
        }
        rows += run_n * run.div_ceil(4);
        let dense_face = &mut self.face_dense;
        dense_face.clear();
        dense_face.resize(m.face_capacity(), NONE);
        self.face_ptr.clear();
        self.corner_vertex.clear();
        self.face_tension.clear();
        self.face_cells.clear();
        self.face_signs.clear();
        self.face_ptr.push(0);
        let exterior = m.cell_capacity() as u32;
        for (i, &f) in scratch.order.iter().enumerate() {
            let f = f as usize;
            dense_face[f] = i as u32;
            let at = scratch.slot_ptr[f] as usize;
            let n = scratch.slot_len[f] as usize;
            self.corner_vertex
                .extend_from_slice(&scratch.slot_verts[at..at + n]);
            self.face_ptr.push(self.corner_vertex.len() as u32);
            self.face_tension.push(p.face_tension(t.face_class[f]));
            let sf = &scratch.slot_face[f];
            self.face_cells
                .push(sf.cells.map(|c| if c == NONE { exterior } else { c }));
            self.face_signs.push(sf.signs);
        }
        rows
    }

    /// Cells by slot: their faces as dense face indices with Σ.
    fn build_cells(&mut self, m: &crate::mesh::Mesh) {
        let dense_face = &self.face_dense;
        self.cell_ptr.clear();
        self.cell_face.clear();
        self.cell_sign.clear();
        self.cell_ref.clear();
        self.cell_ptr.push(0);
        for slot in 0..m.cell_capacity() {
            if m.cell_alive(crate::mesh::CellId::from_idx(slot)) {
                let (at, n) = self.scratch.cell_span[slot];
                let faces = &self.scratch.cell_pool[at as usize..(at + n) as usize];
                self.cell_face
                    .extend(faces.iter().map(|&(f, _)| dense_face[f as usize]));
                self.cell_sign.extend(faces.iter().map(|&(_, s)| s));
                self.cell_ref.push(0);
            } else {
                self.cell_ref.push(NONE);
            }
            self.cell_ptr.push(self.cell_face.len() as u32);
        }
    }

    /// Live edges in slot order, in rows of four (the last row's unused
    /// lanes repeat its first edge), and into the slots of their two
    /// vertices (after the corners).
    fn build_edges(&mut self, m: &crate::mesh::Mesh) {
        let dense_edge = &mut self.edge_dense;
        dense_edge.clear();
        dense_edge.resize(m.edge_capacity(), NONE);
        self.edge_list.clear();
        self.edge_rows.clear();
        let (filled, extra) = (&mut self.scratch.filled, &mut self.scratch.extra);
        for (d, e) in m.edges().enumerate() {
            dense_edge[e.idx()] = d as u32;
            let ed = m.edge(e);
            let (a, b) = (ed.tail.0, ed.head.0);
            self.edge_list.push((e.0, a, b));
            for (v, q) in [(a, d as u32 | TAIL), (b, d as u32)] {
                let slots = &mut self.vert_slots[v as usize].edges;
                place(slots, &mut filled[v as usize][1], q, (v, q | EDGE), extra);
            }
            // The row is written in place, lane by lane: one assembled on
            // the stack and copied stalled on its narrow stores before the
            // wide loads (12 % of a flattening at 10⁵ cells). A new row
            // holds its first edge in every lane, so the last row's unused
            // lanes repeat that one.
            let l = d % 4;
            if l == 0 {
                self.edge_rows.push([[a; 4], [b; 4], [e.0; 4]]);
            } else if let Some(row) = self.edge_rows.last_mut() {
                row[0][l] = a;
                row[1][l] = b;
                row[2][l] = e.0;
            }
        }
    }

    /// Live faces.
    pub(crate) fn n_faces(&self) -> usize {
        self.face_tension.len()
    }

    /// Lane groups (without the sentinel) and corner rows.
    pub(crate) fn n_groups_rows(&self) -> (usize, usize) {
        (
            self.groups.len() - 1,
            self.groups.last().map_or(0, |g| g.row as usize),
        )
    }

    /// The lane groups of the dense faces (already ordered by vertex count),
    /// and each corner into its vertex's slots (in ascending row and lane).
    fn build_groups(&mut self) {
        self.groups.clear();
        self.lane_ring.clear();
        self.lane_face.clear();
        self.face_lane.clear();
        let (face_ptr, corner) = (&self.face_ptr, &self.corner_vertex);
        let (filled, extra) = (&mut self.scratch.filled, &mut self.scratch.extra);
        let nf = self.face_tension.len();
        let size = |f: usize| (face_ptr[f + 1] - face_ptr[f]) as usize;
        let mut f = 0;
        let mut row = 0;
        while f < nf {
            let n = size(f);
            let mut used = 1;
            while used < 4 && f + used < nf && size(f + used) == n {
                used += 1;
            }
            let lanes: [usize; 4] = std::array::from_fn(|l| f + l.min(used - 1));
            let first = lanes.map(|lf| face_ptr[lf] as usize);
            self.groups.push(Group {
                n: n as u32,
                face: f as u32,
                used: used as u32,
                ring: self.lane_ring.len() as u32,
                row,
            });
            for k in 0..n {
                let ring = first.map(|c| corner[c + k]);
                self.lane_ring.push(ring);
                for (l, &v) in ring.iter().enumerate().take(used) {
                    let q = 4 * (row + k as u32) + l as u32;
                    let slots = &mut self.vert_slots[v as usize].corners;
                    place(slots, &mut filled[v as usize][0], q, (v, q), extra);
                }
            }
            // The loop closed: the first corners again.
            self.lane_ring.push(first.map(|c| corner[c]));
            self.lane_face.push(lanes.map(|lf| lf as u32));
            let g = self.lane_face.len() as u32 - 1;
            self.face_lane.extend((0..used as u32).map(|l| 4 * g + l));
            row += n as u32;
            f += used;
        }
        self.groups.push(Group {
            n: 0,
            face: nf as u32,
            used: 0,
            ring: self.lane_ring.len() as u32,
            row,
        });
        let ngroup = self.groups.len() - 1;
        self.group_chunks.clear();
        self.group_chunks.extend((0..ngroup).step_by(GROUP_CHUNK));
        self.group_chunks.push(ngroup);
        self.chunk_faces.clear();
        self.chunk_rows.clear();
        for &g in &self.group_chunks {
            self.chunk_faces.push(self.groups[g].face as usize);
            self.chunk_rows.push(self.groups[g].row as usize);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::energy::Mechanics;
    use crate::mesh::{CellId, EdgeId, Vec3};
    use crate::rewrite::{divide_random, h_to_i, i_to_h, near_vertex_eps, PlaneRule};
    use rand::{RngExt, SeedableRng};

    /// Every array a build makes (not the key, not the scratch), by name.
    fn arrays(t: &Topology) -> Vec<(&'static str, String)> {
        debug_fields!(
            t;
            face_ptr,
            corner_vertex,
            groups,
            lane_ring,
            lane_face,
            face_lane,
            group_chunks,
            chunk_faces,
            chunk_rows,
            face_tension,
            face_cells,
            face_signs,
            cell_ptr,
            cell_face,
            cell_sign,
            cell_ref,
            edge_list,
            edge_dense,
            face_dense,
            vert_slots,
            vert_more_ptr,
            vert_more,
            edge_rows,
            live_vertices
        )
    }

    fn assert_same(a: &Topology, b: &Topology, what: &str) {
        for ((name, x), (_, y)) in arrays(a).iter().zip(arrays(b)) {
            assert!(*x == y, "{name} differs {what}");
        }
    }

    /// Random I → H, H → I and divisions on a generated aggregate: after
    /// each, the layers, face classes and living edges updated from the
    /// change log equal a full recomputation, and the topology rebuilt from the change log
    /// equals a fresh build, as do the forces (bitwise), and so does the
    /// semi-implicit step's layout (its per-cell corners kept across builds).
    #[test]
    fn incremental_layers_and_topology_equal_full_ones_after_random_rewrites() {
        let lambda = 2;
        let mut t = crate::biology::new_tissue(crate::init::generate(200, 3).unwrap(), 1.0, lambda);
        crate::testkit::perturb(&mut t, 0.05, 3);
        let p = crate::energy::EnergyParams::default();
        let mut mech = Mechanics::new();
        mech.prepare(&t, &p);
        let mut blocked = Mechanics::new();
        blocked.topo.face_block = Some(64);
        blocked.prepare(&t, &p);
        let mut living = crate::biology::LivingEdges::default();
        living.update(&t, lambda);
        let mut lay = crate::integrate::semi_implicit::Layout::default();
        lay.update(&t);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        let (mut accepted, mut layer_changes, mut divisions, mut flips) = (0, 0, 0, 0);
        let mut undo = None;
        for _ in 0..600 {
            let version = t.layer_version;
            let layers_before = t.layer.clone();
            let r: f64 = rng.random();
            let ok = if let Some(tri) = undo.take() {
                // Undo the last I → H: the layers it lowered rise again.
                t.mesh.face_alive(tri) && h_to_i(&mut t.mesh, tri, 1e-3).is_ok()
            } else if r < 0.6 {
                let edges: Vec<EdgeId> = t.mesh.edges().collect();
                let e = edges[rng.random_range(0..edges.len())];
                match i_to_h(&mut t.mesh, e, 1e-3) {
                    Ok(x) => {
                        if rng.random::<f64>() < 0.5 {
                            undo = Some(x.triangle);
                        }
                        true
                    }
                    Err(_) => false,
                }
            } else if r < 0.97 {
                let tri: Vec<_> = t
                    .mesh
                    .faces()
                    .filter(|&f| t.mesh.face_edges(f).len() == 3)
                    .collect();
                !tri.is_empty()
                    && h_to_i(&mut t.mesh, tri[rng.random_range(0..tri.len())], 1e-3).is_ok()
            } else {
                let cells: Vec<CellId> = t.mesh.cells().collect();
                let c = cells[rng.random_range(0..cells.len())];
                let centre = crate::geometry::tissue_centre(&t.mesh);
                let eps = near_vertex_eps(0.01);
                let d = divide_random(&mut t.mesh, c, centre, PlaneRule::Cube, &mut rng, 10, eps)
                    .is_ok();
                divisions += d as usize;
                d
            };
            if !ok {
                continue;
            }
            accepted += 1;
            t.sync_capacity();
            crate::biology::update_layers(&mut t, lambda);
            let full = crate::biology::layers(&t.mesh);
            assert_eq!(t.layer, full, "layers after {accepted} rewrites");
            for f in t.mesh.faces() {
                assert_eq!(
                    t.face_class[f.idx()],
                    crate::biology::face_class(&t.mesh, f, &t.layer, lambda),
                    "{f}"
                );
            }
            layer_changes += (t.layer != layers_before) as usize;
            let was: Vec<bool> = t.mesh.edges().map(|e| living.is_living(e)).collect();
            living.update(&t, lambda);
            for (k, e) in t.mesh.edges().enumerate() {
                let sigma = crate::biology::edge_sigma(&t.mesh, &t.layer, lambda, 1.0, e);
                assert_eq!(living.is_living(e), sigma > 0.0, "{e}");
                flips += (k < was.len() && was[k] != living.is_living(e)) as usize;
            }
            if t.layer == layers_before && t.layer_version != version {
                // Only classes may have changed: check that some did.
                assert!(t.mesh.faces().count() > 0);
            }
            mech.prepare(&t, &p);
            let mut fresh = Mechanics::new();
            fresh.prepare(&t, &p);
            assert_same(
                &mech.topo,
                &fresh.topo,
                &format!("after {accepted} rewrites"),
            );
            // The same with the faces sorted within blocks of slots (the
            // order of large tissues).
            blocked.prepare(&t, &p);
            let mut fresh_blocked = Mechanics::new();
            fresh_blocked.topo.face_block = Some(64);
            fresh_blocked.prepare(&t, &p);
            assert_same(
                &blocked.topo,
                &fresh_blocked.topo,
                &format!("blocked, after {accepted} rewrites"),
            );
            let mut fa = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
            let mut fb = fa.clone();
            let ea = mech.forces(&t, &p, &mut fa);
            let eb = fresh.forces(&t, &p, &mut fb);
            assert_eq!(ea, eb);
            assert!(fa == fb, "forces after {accepted} rewrites");
            lay.update(&t);
            let mut fresh_lay = crate::integrate::semi_implicit::Layout::default();
            fresh_lay.update(&t);
            for ((name, x), (_, y)) in lay.arrays().iter().zip(fresh_lay.arrays()) {
                assert!(*x == y, "layout {name} differs after {accepted} rewrites");
            }
        }
        assert!(
            accepted >= 100 && divisions >= 2,
            "{accepted} rewrites, {divisions} divisions"
        );
        assert!(layer_changes >= 5, "layers changed {layer_changes} times");
        // Edges that changed between living and necrotic with a layer change
        // (not only new edges).
        assert!(flips >= 5, "living edges changed {flips} times");
        // Nearly every build read only the changes (the whole mesh again only
        // when the copies' pools outgrew twice the mesh, or the log was trimmed).
        println!(
            "{accepted} rewrites, {} full reads, {} full cell reads of the layout",
            mech.topo.full_reads,
            lay.full_cell_reads()
        );
        assert!(lay.full_cell_reads() <= 1 + accepted as u64 / 20);
        assert!(
            mech.topo.full_reads <= 1 + accepted as u64 / 20,
            "{} full reads",
            mech.topo.full_reads
        );
    }
}
