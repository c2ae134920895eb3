//! The flattened topology of a tissue: the part of a force evaluation that
//! depends on the mesh's connectivity, the face classes and the tension
//! parameters only. [`super::Mechanics`] builds it once per topology (the way
//! faer keeps a factorization's symbolic part) and every evaluation reads it;
//! the per-evaluation buffers (positions, areas, volumes, gradients) are
//! [`super::Buffers`], sized from it.
//!
//! Layout (see the module docs of [`super`]): live faces in a dense order (by
//! vertex count, then slot), dealt into lane groups of four faces with the
//! same count; cells by slot with their faces as dense indices; live edges
//! in a dense order, in rows of four; per vertex slot its corners and edges in
//! fixed-size slots, the rest in a list.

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

/// What `prepare` reads of a face, by slot.
#[derive(Clone, Copy, Debug, Default)]
struct SlotFace {
    tension: f64,
    cells: [u32; 2],
    signs: [f64; 2],
}

/// Reusable scratch of [`Topology::build`].
#[derive(Clone, Debug, Default)]
struct PrepareScratch {
    by_size: Vec<Vec<FaceId>>,
    /// Per vertex slot: corners and edges placed so far.
    filled: Vec<[u32; 2]>,
    /// Corners and edges beyond a vertex's slots, as (vertex, entry).
    extra: Vec<(u32, u32)>,
    slot_ptr: Vec<u32>,
    slot_verts: Vec<u32>,
    slot_face: Vec<SlotFace>,
}

/// The flattened topology and face tensions of one tissue (module docs).
#[derive(Clone, Debug, Default)]
pub(crate) struct Topology {
    /// What it was built for: the mesh's topology version, the tissue's
    /// layer version (the face classes) and the parameters (the tensions).
    key: Option<(u64, u64, EnergyParams)>,
    // Faces (dense index over live faces, by vertex count, then slot); a face's
    // corners are the slots `face_ptr[i]..face_ptr[i + 1]`.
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
    /// Per row of four dense edges (the last row repeats its last edge):
    /// their tails, heads and slots.
    pub(crate) edge_rows: Vec<[[u32; 4]; 3]>,
    pub(crate) live_vertices: Vec<u32>,
    scratch: PrepareScratch,
}

impl Topology {
    /// Whether this is the topology of `t` with the tensions of `p`.
    pub(crate) fn is_for(&self, t: &Tissue, p: &EnergyParams) -> bool {
        self.key == Some((t.mesh.topology_version(), t.layer_version, *p))
    }

    /// Flatten the topology and face tensions of `t` (reusing the arrays).
    pub(crate) fn build(&mut self, t: &Tissue, p: &EnergyParams) {
        self.key = Some((t.mesh.topology_version(), t.layer_version, *p));
        let m = &t.mesh;
        let mut dense_face = std::mem::take(&mut self.face_dense);
        dense_face.clear();
        dense_face.resize(m.face_capacity(), NONE);
        self.face_ptr.clear();
        self.corner_vertex.clear();
        self.face_tension.clear();
        self.face_cells.clear();
        self.face_signs.clear();
        self.face_ptr.push(0);
        // Dense face order: by vertex count, then by slot. Runs of faces with
        // the same count keep the kernel's inner loops branch-predictable.
        // The mesh is read once in slot order (its per-face lists are
        // scattered in memory), into compact slot-indexed scratch.
        let scratch = &mut self.scratch;
        scratch.by_size.iter_mut().for_each(Vec::clear);
        scratch.slot_ptr.clear();
        scratch.slot_ptr.resize(m.face_capacity() + 1, 0);
        scratch.slot_verts.clear();
        scratch.slot_face.clear();
        scratch
            .slot_face
            .resize(m.face_capacity(), SlotFace::default());
        for f in m.faces() {
            let verts = m.face_vertices(f);
            let n = verts.len();
            if scratch.by_size.len() <= n {
                scratch.by_size.resize_with(n + 1, Vec::new);
            }
            scratch.by_size[n].push(f);
            scratch.slot_ptr[f.idx()] = scratch.slot_verts.len() as u32;
            scratch.slot_verts.extend(verts.iter().map(|v| v.0));
            let class = t.face_class[f.idx()];
            let sf = &mut scratch.slot_face[f.idx()];
            sf.tension = p.face_tension(class);
            sf.cells = [m.cell_capacity() as u32; 2];
            sf.signs = [0.0; 2];
            for (k, &(c, s)) in m.face_cells(f).iter().take(2).enumerate() {
                sf.cells[k] = c.0;
                sf.signs[k] = s.f();
            }
        }
        for (i, &f) in scratch.by_size.iter().flatten().enumerate() {
            dense_face[f.idx()] = i as u32;
            let at = scratch.slot_ptr[f.idx()] as usize;
            let n = m.face_vertices(f).len();
            self.corner_vertex
                .extend_from_slice(&scratch.slot_verts[at..at + n]);
            self.face_ptr.push(self.corner_vertex.len() as u32);
            let sf = &scratch.slot_face[f.idx()];
            self.face_tension.push(sf.tension);
            self.face_cells.push(sf.cells);
            self.face_signs.push(sf.signs);
        }
        self.cell_ptr.clear();
        self.cell_face.clear();
        self.cell_sign.clear();
        self.cell_ref.clear();
        self.cell_ptr.push(0);
        for slot in 0..m.cell_capacity() {
            let c = crate::mesh::CellId::from_idx(slot);
            if m.cell_alive(c) {
                let faces = m.cell_faces(c);
                for &(f, s) in faces {
                    self.cell_face.push(dense_face[f.idx()]);
                    self.cell_sign.push(s.f());
                }
                self.cell_ref.push(0);
            } else {
                self.cell_ref.push(NONE);
            }
            self.cell_ptr.push(self.cell_face.len() as u32);
        }
        let mut dense_edge = std::mem::take(&mut self.edge_dense);
        dense_edge.clear();
        dense_edge.resize(m.edge_capacity(), NONE);
        self.edge_list.clear();
        for (i, e) in m.edges().enumerate() {
            dense_edge[e.idx()] = i as u32;
            let ed = m.edge(e);
            self.edge_list.push((e.0, ed.tail.0, ed.head.0));
        }
        self.build_groups();
        let nv_cap = m.vertex_capacity();
        // Fixed-size slots (the usual bulk vertex: six faces, four edges) keep
        // the vertex pass free of data-dependent loop exits; a vertex's
        // corners are in ascending (row, lane) order, its edges in ascending
        // dense order, and the ones beyond its slots go to its `vert_more`
        // list (corners, then edges).
        let zero_corner = 4 * self.groups.last().map_or(0, |g| g.row);
        let zero_edge = 4 * self.edge_list.len().div_ceil(4) as u32;
        self.vert_slots.clear();
        self.vert_slots.resize(
            nv_cap,
            VertexSlots {
                corners: [zero_corner; VERTEX_CORNERS],
                edges: [zero_edge; VERTEX_EDGES],
            },
        );
        let filled = &mut self.scratch.filled;
        filled.clear();
        filled.resize(nv_cap, [0, 0]);
        let extra = &mut self.scratch.extra;
        extra.clear();
        for grp in &self.groups[..self.groups.len() - 1] {
            let ring = &self.lane_ring[grp.ring as usize..grp.ring as usize + grp.n as usize];
            for (k, row) in ring.iter().enumerate() {
                for (l, &v) in row.iter().enumerate().take(grp.used as usize) {
                    let q = 4 * (grp.row + k as u32) + l as u32;
                    let n = &mut filled[v as usize][0];
                    match self.vert_slots[v as usize].corners.get_mut(*n as usize) {
                        Some(slot) => *slot = q,
                        None => extra.push((v, q)),
                    }
                    *n += 1;
                }
            }
        }
        for (d, &(_, a, b)) in self.edge_list.iter().enumerate() {
            for (v, q) in [(a, d as u32 | TAIL), (b, d as u32)] {
                let n = &mut filled[v as usize][1];
                match self.vert_slots[v as usize].edges.get_mut(*n as usize) {
                    Some(slot) => *slot = q,
                    None => extra.push((v, q | EDGE)),
                }
                *n += 1;
            }
        }
        // Stable: per vertex, corners (pushed first) before edges.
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
        self.edge_rows.clear();
        for row in self.edge_list.chunks(4) {
            let lane = |l: usize| row[l.min(row.len() - 1)];
            self.edge_rows.push([
                std::array::from_fn(|l| lane(l).1),
                std::array::from_fn(|l| lane(l).2),
                std::array::from_fn(|l| lane(l).0),
            ]);
        }
        self.live_vertices.clear();
        self.live_vertices.extend(m.vertices().map(|v| v.0));
        self.edge_dense = dense_edge;
        self.face_dense = dense_face;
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

    /// The lane groups of the dense faces (already ordered by vertex count).
    fn build_groups(&mut self) {
        self.groups.clear();
        self.lane_ring.clear();
        self.lane_face.clear();
        self.face_lane.clear();
        let nf = self.face_tension.len();
        let size = |f: usize| (self.face_ptr[f + 1] - self.face_ptr[f]) as usize;
        let mut f = 0;
        let mut row = 0;
        while f < nf {
            let n = size(f);
            let mut used = 1;
            while used < 4 && f + used < nf && size(f + used) == n {
                used += 1;
            }
            let lanes: [usize; 4] = std::array::from_fn(|l| f + l.min(used - 1));
            self.groups.push(Group {
                n: n as u32,
                face: f as u32,
                used: used as u32,
                ring: self.lane_ring.len() as u32,
                row,
            });
            for k in 0..=n {
                self.lane_ring
                    .push(lanes.map(|lf| self.corner_vertex[self.face_ptr[lf] as usize + k % n]));
            }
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
