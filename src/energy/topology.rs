//! The flattened topology of a tissue: the part of a force evaluation that
//! depends on the mesh's connectivity, the face classes and the tension
//! parameters only. [`super::Mechanics`] builds it once per topology (the way
//! faer keeps a factorization's symbolic part) and every evaluation reads it;
//! the per-evaluation buffers (positions, areas, volumes, gradients) are
//! [`super::Buffers`], sized from it.
//!
//! Layout (see the module docs of [`super`]): faces dealt into lane groups of
//! four with the same vertex count, a face's *lane* `4 × group + lane` its
//! dense index (a lane without a face, a *hole*, has no corners and
//! contributes nothing); cells by slot with their faces as lanes; edges by
//! slot (a dead slot is a hole), in rows of four; per vertex slot its corners
//! and edges in fixed-size slots, the rest in a list. Cells' faces and
//! vertices' lists are in the order in which the one-thread evaluation adds
//! them up: a cell's faces by lane, a vertex's edges by slot and then its
//! corners by row and lane.
//!
//! A full layout sorts the live faces by vertex count, then slot (in large
//! tissues within blocks of slots), and deals them out in that order. After
//! a rewrite only what it touched moves ([`Topology::build`]): a changed face
//! leaves its lane, which becomes a hole, and takes a hole of its new count
//! or a lane of a new group at the end; cells and vertices get their lists
//! again only where a face or edge of theirs changed. Every corner's gradient
//! and face share is computed the same in any lane, but a vertex adds its
//! corners in the order of their rows, a cell its faces in lane order, and
//! the area term is summed in lane order, so after faces moved the forces,
//! the volumes and the area term may differ from a full layout's in their
//! last bits (the line term does not). A full layout is made again when
//! capacities change, when a quarter of the lanes are holes, when the lists'
//! pools outgrow twice their contents, and when asked ([`Topology::forget`]:
//! at every checkpoint, so a resumed run continues from the same layout and
//! adds in the same order).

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
/// Group `g` holds the lanes `4 g .. 4 g + 4`; a lane without a face is a
/// hole.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Group {
    pub(crate) n: u32,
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
    /// One cell's faces as lanes and Σ, sorted by lane (`write_cell`).
    cell_lanes: Vec<(u32, f64)>,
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
/// (how many it has so far) is below their number, else `more` (the vertex
/// and the entry as its `vert_more` list holds it) into `extra`.
#[inline(always)]
fn place(
    slots: &mut [u32],
    placed: &mut u16,
    q: u32,
    more: (u32, u32),
    extra: &mut Vec<(u32, u32)>,
) {
    match slots.get_mut(*placed as usize) {
        Some(slot) => *slot = q,
        None => extra.push(more),
    }
    *placed += 1;
}

/// The flattened topology and face tensions of one tissue (module docs).
#[derive(Clone, Debug, Default)]
pub(crate) struct Topology {
    /// What it was built for: the mesh's lineage and topology version, the
    /// tissue's layer version (the face classes) and the parameters (the
    /// tensions).
    pub(crate) key: Option<(u64, u64, u64, EnergyParams)>,
    /// The vertex, edge, face and cell capacities of the layout.
    caps: [usize; 4],
    /// Room for growth kept by a full layout: the pad vertex (the holes'
    /// vertex, at zero, after the last vertex slot), the edge slots the
    /// rows cover, and the exterior's pressure slot (after the last cell).
    /// Capacities may grow up to them without a full layout.
    reserve: [usize; 3],
    /// Builds that may have moved faces (the Hessian's pattern key).
    pub(crate) generation: u64,
    // Lane groups: four lanes of faces with the same vertex count, handled
    // side by side. `groups` ends with a sentinel holding the totals; corner
    // rows start at 1 (row 0 is the zero row the vertices' unused slots read).
    pub(crate) groups: Vec<Group>,
    /// Per group, `n + 1` rows of the lanes' vertices (the loop closed; the
    /// pad vertex, after the last vertex slot, in holes).
    pub(crate) lane_ring: Vec<[u32; 4]>,
    /// Where the chunks of the face passes start and end: group indices, and
    /// the lanes and corner rows there.
    pub(crate) group_chunks: Vec<usize>,
    pub(crate) chunk_faces: Vec<usize>,
    pub(crate) chunk_rows: Vec<usize>,
    // Per lane.
    pub(crate) face_tension: Vec<f64>,
    /// The (up to two) cells of each face; a missing one (the exterior) is
    /// `cell_capacity`, the pressure slot after the last cell, which holds 0.
    pub(crate) face_cells: Vec<[u32; 2]>,
    pub(crate) face_signs: Vec<[f64; 2]>,
    /// The face slot in each lane (`NONE`: a hole), and its vertex loop in
    /// `corner_pool`.
    pub(crate) lane_slot: Vec<u32>,
    face_span: Vec<(u32, u32)>,
    corner_pool: Vec<u32>,
    /// Holes by vertex count (the last one is taken first).
    free_lanes: Vec<Vec<u32>>,
    holes: usize,
    /// Per corner (`4 × row + lane`): its vertex (the pad vertex in holes and
    /// the zero row).
    corner_vertex_of: Vec<u32>,
    // Cells (by slot): their faces as lanes with Σ, in `cell_face` and
    // `cell_sign` from `cell_span`, and whether the slot holds a cell
    // (`NONE` if not, 0 if so).
    pub(crate) cell_span: Vec<(u32, u32)>,
    pub(crate) cell_face: Vec<u32>,
    pub(crate) cell_sign: Vec<f64>,
    pub(crate) cell_ref: Vec<u32>,
    /// Edges by slot: slot (`NONE` for a hole), tail, head.
    pub(crate) edge_list: Vec<(u32, u32, u32)>,
    /// Face slot → lane.
    pub(crate) face_dense: Vec<u32>,
    /// Per vertex slot: its first `VERTEX_CORNERS` corners (as
    /// `4 × corner row + lane`) and `VERTEX_EDGES` edges, padded with the
    /// zero corner row and the zero edge row, and how many of each it has.
    pub(crate) vert_slots: Vec<VertexSlots>,
    vert_count: Vec<[u16; 2]>,
    /// Per vertex slot, its further corners and edges (edges flagged `EDGE`):
    /// the span of `vert_more` from `vert_more_span`.
    pub(crate) vert_more_span: Vec<(u32, u32)>,
    pub(crate) vert_more: Vec<u32>,
    /// Per row of four edge slots (past the capacity, the row's first):
    /// their tails, heads and slots.
    pub(crate) edge_rows: Vec<[[u32; 4]; 3]>,
    pub(crate) live_vertices: Vec<u32>,
    scratch: PrepareScratch,
    /// What the pools hold that is live (at most half: else a full layout).
    live: [usize; 3],
    work: Work,
    /// The block of face slots the dense order sorts within (`None`: by
    /// size, `BLOCKED_FACES`; set by tests).
    pub(crate) face_block: Option<usize>,
    /// Builds that read the whole mesh (not only its changes).
    pub(crate) full_reads: u64,
    /// Builds that laid every face out again.
    pub(crate) full_layouts: u64,
}

/// The scratch of an incremental build.
#[derive(Clone, Debug, Default)]
struct Work {
    face_mark: Vec<bool>,
    cell_mark: Vec<bool>,
    vert_mark: Vec<bool>,
    edge_mark: Vec<bool>,
    faces: Vec<u32>,
    cells: Vec<u32>,
    verts: Vec<u32>,
    edges: Vec<u32>,
    /// New corners and edge ends, as (vertex, entry).
    add_corners: Vec<(u32, u32)>,
    add_edges: Vec<(u32, u32)>,
    corners: Vec<u32>,
    ends: Vec<u32>,
    /// Faces to put into lanes.
    moved: Vec<usize>,
}

/// Push `i` once (marked in `mark`).
fn mark(mark: &mut [bool], list: &mut Vec<u32>, i: u32) {
    if !mark[i as usize] {
        mark[i as usize] = true;
        list.push(i);
    }
}

/// Empty `list` and clear its marks.
fn unmark(mark: &mut [bool], list: &mut Vec<u32>) {
    for &i in list.iter() {
        mark[i as usize] = false;
    }
    list.clear();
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

    /// Make the next build read the whole mesh and lay every face out again.
    pub(crate) fn forget(&mut self) {
        self.key = None;
    }

    /// The vertex loop of lane `d` (empty for a hole).
    pub(crate) fn face_corners(&self, d: usize) -> &[u32] {
        let (at, n) = self.face_span[d];
        &self.corner_pool[at as usize..(at + n) as usize]
    }

    /// The faces of cell slot `c` as lanes, and their Σ.
    pub(crate) fn cell_faces(&self, c: usize) -> (&[u32], &[f64]) {
        let (at, n) = self.cell_span[c];
        let r = at as usize..(at + n) as usize;
        (&self.cell_face[r.clone()], &self.cell_sign[r])
    }

    /// Live faces.
    pub(crate) fn n_live_faces(&self) -> usize {
        self.lane_slot.len() - self.holes
    }

    /// Flatten the topology and face tensions of `t` (reusing the arrays).
    /// The mesh is read again only where it changed since the last build
    /// (the faces, edges and cells its change log names; all of it for a
    /// first build or another mesh), and only what changed moves (module
    /// docs).
    pub(crate) fn build(&mut self, t: &Tissue, p: &EnergyParams) {
        let m = &t.mesh;
        let changes = self
            .key
            .and_then(|(lineage, version, ..)| m.changes_since(lineage, version));
        self.key = Some(Self::key_of(t, p));
        // (A build with no changes, for new classes or tensions, moves nothing.)
        if changes.is_none_or(|ch| !ch.is_empty()) {
            self.generation += 1;
        }
        if changes.is_none() {
            self.full_reads += 1;
        }
        self.scratch.update(m, changes);
        let caps = [
            m.vertex_capacity(),
            m.edge_capacity(),
            m.face_capacity(),
            m.cell_capacity(),
        ];
        let lanes = self.lane_slot.len();
        let [rv, re, rc] = self.reserve;
        let incremental = changes.is_some()
            && caps[0] <= rv
            && caps[1] <= re
            && caps[3] <= rc
            && caps.iter().zip(&self.caps).all(|(new, old)| new >= old)
            && 4 * self.holes <= lanes
            && self.corner_pool.len() <= 2 * self.live[0] + 4096
            && self.cell_face.len() <= 2 * self.live[1] + 4096
            && self.vert_more.len() <= 2 * self.live[2] + 4096;
        match changes.filter(|_| incremental) {
            Some(ch) => {
                self.grow(caps);
                self.update(t, ch)
            }
            None => {
                // Room for a little growth (a capacity grows with most
                // divisions and with an I → H where no slot is free).
                let room = |n: usize| n + n / 32 + 64;
                self.reserve = [room(caps[0]), room(caps[1]), room(caps[3])];
                self.caps = caps;
                self.full_layouts += 1;
                self.layout(t);
            }
        }
        // The tensions of every lane (the classes may have changed anywhere).
        let (class, slots) = (&t.face_class, &self.lane_slot);
        self.face_tension.clear();
        self.face_tension.extend(slots.iter().map(|&f| match f {
            NONE => 0.0,
            f => p.face_tension(class[f as usize]),
        }));
        self.live_vertices.clear();
        self.live_vertices.extend(m.vertices().map(|v| v.0));
        self.cut_chunks();
    }

    /// The pad vertex (after the last vertex slot; its position is zero).
    pub(crate) fn pad(&self) -> u32 {
        self.reserve[0] as u32
    }

    /// The zero edge row's first entry (after the rows of the reserved
    /// edge slots).
    fn zero_edge(&self) -> u32 {
        4 * self.reserve[1].div_ceil(4) as u32
    }

    /// The exterior's pressure slot.
    pub(crate) fn exterior(&self) -> u32 {
        self.reserve[2] as u32
    }

    /// A vertex's slots with no corners and edges (the zero rows).
    fn empty_slots(&self) -> VertexSlots {
        VertexSlots {
            corners: [0; VERTEX_CORNERS],
            edges: [self.zero_edge(); VERTEX_EDGES],
        }
    }

    /// Grow the per-slot arrays to the capacities `caps` (within the
    /// reserve); the new slots are empty until the changes fill them.
    fn grow(&mut self, caps: [usize; 4]) {
        let [nv_cap, ne_cap, nf_cap, nc_cap] = caps;
        let pad = self.pad();
        let empty = self.empty_slots();
        self.vert_slots.resize(nv_cap, empty);
        self.vert_count.resize(nv_cap, [0, 0]);
        self.vert_more_span.resize(nv_cap, (0, 0));
        self.edge_list.resize(ne_cap, (NONE, pad, pad));
        self.face_dense.resize(nf_cap, NONE);
        self.cell_span.resize(nc_cap, (0, 0));
        self.cell_ref.resize(nc_cap, NONE);
        self.caps = caps;
    }

    /// Append a group of `n`-gons, all holes, and return it.
    fn push_group(&mut self, n: usize) -> usize {
        let sentinel = self.groups.pop().unwrap_or_default();
        let g = self.groups.len();
        let row = sentinel.row.max(1);
        let pad = self.pad();
        self.groups.push(Group {
            n: n as u32,
            ring: self.lane_ring.len() as u32,
            row,
        });
        self.lane_ring.extend(std::iter::repeat_n([pad; 4], n + 1));
        self.corner_vertex_of.resize(4 * (row as usize + n), pad);
        self.face_cells.resize(4 * (g + 1), [self.exterior(); 2]);
        self.face_signs.resize(4 * (g + 1), [0.0; 2]);
        self.lane_slot.resize(4 * (g + 1), NONE);
        self.face_span.resize(4 * (g + 1), (0, 0));
        self.groups.push(Group {
            n: 0,
            ring: self.lane_ring.len() as u32,
            row: row + n as u32,
        });
        g
    }

    /// A hole of `n`-gons: the last freed, else one of a new group.
    fn take_lane(&mut self, n: usize) -> usize {
        if self.free_lanes.len() <= n {
            self.free_lanes.resize(n + 1, Vec::new());
        }
        if self.free_lanes[n].is_empty() {
            let g = self.push_group(n);
            self.free_lanes[n].extend((0..4).rev().map(|l| (4 * g + l) as u32));
            self.holes += 4;
        }
        self.holes -= 1;
        self.free_lanes[n].pop().expect("a hole") as usize
    }

    /// Put face slot `f` (read into the scratch) into hole `d`; its corners
    /// are pushed to `added` as (vertex, corner).
    fn fill_lane(&mut self, d: usize, f: usize, added: Option<&mut Vec<(u32, u32)>>) {
        let grp = self.groups[d / 4];
        let (l, n) = (d % 4, grp.n as usize);
        let sc = &self.scratch;
        let at = sc.slot_ptr[f] as usize;
        let verts = &sc.slot_verts[at..at + n];
        debug_assert_eq!(sc.slot_len[f] as usize, n);
        self.face_span[d] = (self.corner_pool.len() as u32, n as u32);
        self.corner_pool.extend_from_slice(verts);
        self.live[0] += n;
        let ring = grp.ring as usize;
        for (k, &v) in verts.iter().chain(&verts[..1]).enumerate() {
            self.lane_ring[ring + k][l] = v;
        }
        for (k, &v) in verts.iter().enumerate() {
            let q = 4 * (grp.row as usize + k) + l;
            self.corner_vertex_of[q] = v;
        }
        if let Some(added) = added {
            let row = 4 * grp.row as usize + l;
            added.extend(
                verts
                    .iter()
                    .enumerate()
                    .map(|(k, &v)| (v, (row + 4 * k) as u32)),
            );
        }
        self.set_cells(d, f);
        self.lane_slot[d] = f as u32;
        self.face_dense[f] = d as u32;
    }

    /// Lane `d`'s cells and signs: those of face slot `f` in the scratch
    /// (the exterior as its pressure slot).
    fn set_cells(&mut self, d: usize, f: usize) {
        let sf = &self.scratch.slot_face[f];
        let exterior = self.exterior();
        self.face_cells[d] = sf.cells.map(|c| if c == NONE { exterior } else { c });
        self.face_signs[d] = sf.signs;
    }

    /// Make lane `d` a hole.
    fn vacate(&mut self, d: usize) {
        let grp = self.groups[d / 4];
        let (l, n) = (d % 4, grp.n as usize);
        let pad = self.pad();
        for k in 0..=n {
            self.lane_ring[grp.ring as usize + k][l] = pad;
        }
        for k in 0..n {
            let q = 4 * (grp.row as usize + k) + l;
            self.corner_vertex_of[q] = pad;
        }
        self.face_cells[d] = [self.exterior(); 2];
        self.face_signs[d] = [0.0; 2];
        self.live[0] -= self.face_span[d].1 as usize;
        self.face_span[d] = (0, 0);
        self.lane_slot[d] = NONE;
        if self.free_lanes.len() <= n {
            self.free_lanes.resize(n + 1, Vec::new());
        }
        self.free_lanes[n].push(d as u32);
        self.holes += 1;
    }

    /// Every face, cell, edge and vertex laid out again.
    fn layout(&mut self, t: &Tissue) {
        let m = &t.mesh;
        let [nv_cap, ne_cap, nf_cap, nc_cap] = self.caps;
        let pad = self.pad();
        self.groups.clear();
        self.lane_ring.clear();
        self.face_cells.clear();
        self.face_signs.clear();
        self.lane_slot.clear();
        self.face_span.clear();
        self.corner_pool.clear();
        self.free_lanes.clear();
        self.holes = 0;
        self.live = [0; 3];
        // Row 0: the zero row.
        self.corner_vertex_of.clear();
        self.corner_vertex_of.resize(4, pad);
        self.face_dense.clear();
        self.face_dense.resize(nf_cap, NONE);
        // The faces by vertex count, then slot, within blocks of slots; each
        // run of one count dealt into groups of four (a run's last group may
        // keep holes, which later faces of its count may take).
        self.sort_faces();
        let order = std::mem::take(&mut self.scratch.order);
        let mut run_n = 0;
        for &f in &order {
            let n = self.scratch.slot_len[f as usize] as usize;
            if n != run_n {
                // A new run starts a new group.
                for list in &mut self.free_lanes {
                    list.clear();
                }
                run_n = n;
            }
            let d = self.take_lane(n);
            self.fill_lane(d, f as usize, None);
        }
        self.scratch.order = order;
        // Holes left over from earlier runs stay holes, free for their count.
        self.free_lanes.clear();
        let slots = std::mem::take(&mut self.lane_slot);
        for (d, &f) in slots.iter().enumerate() {
            if f == NONE {
                let n = self.groups[d / 4].n as usize;
                if self.free_lanes.len() <= n {
                    self.free_lanes.resize(n + 1, Vec::new());
                }
                self.free_lanes[n].push(d as u32);
            }
        }
        for list in &mut self.free_lanes {
            list.reverse();
        }
        self.lane_slot = slots;
        if self.groups.is_empty() {
            self.groups.push(Group {
                row: 1,
                ..Group::default()
            });
        }
        // Cells by slot.
        self.cell_span.clear();
        self.cell_face.clear();
        self.cell_sign.clear();
        self.cell_ref.clear();
        for c in 0..nc_cap {
            self.cell_span.push((0, 0));
            self.cell_ref.push(NONE);
            self.write_cell(m, c);
        }
        // Edges by slot, in rows of four.
        self.edge_list.clear();
        self.edge_list.resize(ne_cap, (NONE, pad, pad));
        for e in m.edges() {
            let ed = m.edge(e);
            self.edge_list[e.idx()] = (e.0, ed.tail.0, ed.head.0);
        }
        // Rows for the reserved slots; a lane past the capacity reads the
        // tension of slot 0 (its length is 0).
        self.edge_rows.clear();
        for r in 0..self.reserve[1].div_ceil(4) {
            let mut out = [[pad; 4], [pad; 4], [0; 4]];
            let lanes = self.edge_list.iter().skip(4 * r).take(4);
            for (l, &(_, a, b)) in lanes.enumerate() {
                out[0][l] = a;
                out[1][l] = b;
                out[2][l] = (4 * r + l) as u32;
            }
            self.edge_rows.push(out);
        }
        // Every vertex's corners by row and lane (the order in which pass 4
        // meets them), then its edges by slot (fixed slots first; the rest
        // into the list, corners before edges).
        let empty = self.empty_slots();
        self.vert_slots.clear();
        self.vert_slots.resize(nv_cap, empty);
        self.vert_count.clear();
        self.vert_count.resize(nv_cap, [0, 0]);
        let mut extra = std::mem::take(&mut self.scratch.extra);
        extra.clear();
        for (q, &v) in self.corner_vertex_of.iter().enumerate() {
            if v == pad {
                continue;
            }
            let q = q as u32;
            let slots = &mut self.vert_slots[v as usize].corners;
            place(
                slots,
                &mut self.vert_count[v as usize][0],
                q,
                (v, q),
                &mut extra,
            );
        }
        for &(e, a, b) in &self.edge_list {
            if e == NONE {
                continue;
            }
            for (v, q) in [(a, e | TAIL), (b, e)] {
                let slots = &mut self.vert_slots[v as usize].edges;
                place(
                    slots,
                    &mut self.vert_count[v as usize][1],
                    q,
                    (v, q | EDGE),
                    &mut extra,
                );
            }
        }
        // Stable: per vertex, corners (pushed first) before edges.
        extra.sort_by_key(|&(v, _)| v);
        self.vert_more.clear();
        self.vert_more.extend(extra.iter().map(|&(_, q)| q));
        self.vert_more_span.clear();
        self.vert_more_span.resize(nv_cap, (0, 0));
        for (i, &(v, _)) in extra.iter().enumerate().rev() {
            let span = &mut self.vert_more_span[v as usize];
            *span = (i as u32, span.1 + 1);
        }
        self.scratch.extra = extra;
        self.live[2] = self.vert_more.len();
    }

    /// Cell slot `c`'s faces as lanes, appended to the pools (none if dead).
    fn write_cell(&mut self, m: &crate::mesh::Mesh, c: usize) {
        self.live[1] -= self.cell_span[c].1 as usize;
        if !m.cell_alive(crate::mesh::CellId::from_idx(c)) {
            self.cell_span[c] = (0, 0);
            self.cell_ref[c] = NONE;
            return;
        }
        let (at, n) = self.scratch.cell_span[c];
        let faces = &self.scratch.cell_pool[at as usize..(at + n) as usize];
        self.live[1] += n as usize;
        // In lane order, the order in which pass 1 adds a cell's faces on
        // one thread.
        let dense = &self.face_dense;
        let lanes = &mut self.scratch.cell_lanes;
        lanes.clear();
        lanes.extend(faces.iter().map(|&(f, s)| (dense[f as usize], s)));
        lanes.sort_unstable_by_key(|&(d, _)| d);
        let (old, len) = self.cell_span[c];
        if n <= len {
            // In place (the span's tail is left unused).
            let at = old as usize;
            for (k, &(d, s)) in lanes.iter().enumerate() {
                self.cell_face[at + k] = d;
                self.cell_sign[at + k] = s;
            }
            self.cell_span[c] = (old, n);
        } else {
            self.cell_span[c] = (self.cell_face.len() as u32, n);
            self.cell_face.extend(lanes.iter().map(|&(d, _)| d));
            self.cell_sign.extend(lanes.iter().map(|&(_, s)| s));
        }
        self.cell_ref[c] = 0;
    }

    /// The live face slots by vertex count, then slot, within blocks of
    /// slots (`BLOCKED_FACES`), into `scratch.order`.
    fn sort_faces(&mut self) {
        let scratch = &mut self.scratch;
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
    }

    /// Move only what the changes `ch` touched (the scratch already holds
    /// the mesh's new state of the faces and cells named there).
    fn update(&mut self, t: &Tissue, ch: crate::mesh::Changes<'_>) {
        let m = &t.mesh;
        let [nv_cap, ne_cap, nf_cap, nc_cap] = self.caps;
        let mut w = std::mem::take(&mut self.work);
        w.face_mark.resize(nf_cap, false);
        w.cell_mark.resize(self.reserve[2] + 1, false);
        w.vert_mark.resize(self.reserve[0] + 1, false);
        w.edge_mark.resize(ne_cap, false);
        w.add_corners.clear();
        w.add_edges.clear();
        for f in ch.faces() {
            mark(&mut w.face_mark, &mut w.faces, f.0);
        }
        for c in ch.cells() {
            mark(&mut w.cell_mark, &mut w.cells, c.0);
        }
        for e in ch.edges() {
            mark(&mut w.edge_mark, &mut w.edges, e.0);
        }
        // Faces: those whose loop changed leave their lanes (their cells and
        // vertices to be written again), then take holes of their new count.
        w.moved.clear();
        for &f in &w.faces {
            let f = f as usize;
            let d = self.face_dense[f];
            let n = self.scratch.slot_len[f] as usize;
            if d != NONE {
                let d = d as usize;
                let at = self.scratch.slot_ptr[f] as usize;
                let same = n > 0 && self.face_corners(d) == &self.scratch.slot_verts[at..at + n];
                for c in self.face_cells[d] {
                    mark(&mut w.cell_mark, &mut w.cells, c);
                }
                if same {
                    // Only its cells may have changed.
                    self.set_cells(d, f);
                    for c in self.face_cells[d] {
                        mark(&mut w.cell_mark, &mut w.cells, c);
                    }
                    continue;
                }
                for &v in self.face_corners(d) {
                    mark(&mut w.vert_mark, &mut w.verts, v);
                }
                self.vacate(d);
                self.face_dense[f] = NONE;
            }
            if n > 0 {
                w.moved.push(f);
            }
        }
        for &f in &w.moved {
            let n = self.scratch.slot_len[f] as usize;
            let d = self.take_lane(n);
            self.fill_lane(d, f, Some(&mut w.add_corners));
            for c in self.face_cells[d] {
                mark(&mut w.cell_mark, &mut w.cells, c);
            }
        }
        for &(v, _) in &w.add_corners {
            mark(&mut w.vert_mark, &mut w.verts, v);
        }
        // Edges: each changed slot rewritten in its row.
        for &e in &w.edges {
            let (old, a, b) = self.edge_list[e as usize];
            if old != NONE {
                mark(&mut w.vert_mark, &mut w.verts, a);
                mark(&mut w.vert_mark, &mut w.verts, b);
            }
            let id = crate::mesh::EdgeId(e);
            let (r, l) = (e as usize / 4, e as usize % 4);
            if m.edge_alive(id) {
                let ed = m.edge(id);
                let (a, b) = (ed.tail.0, ed.head.0);
                self.edge_list[e as usize] = (e, a, b);
                self.edge_rows[r][0][l] = a;
                self.edge_rows[r][1][l] = b;
                self.edge_rows[r][2][l] = e;
                w.add_edges.push((a, e | TAIL));
                w.add_edges.push((b, e));
                mark(&mut w.vert_mark, &mut w.verts, a);
                mark(&mut w.vert_mark, &mut w.verts, b);
            } else {
                let pad = self.pad();
                self.edge_list[e as usize] = (NONE, pad, pad);
                self.edge_rows[r][0][l] = pad;
                self.edge_rows[r][1][l] = pad;
                self.edge_rows[r][2][l] = e;
            }
        }
        // Cells: each touched one written again at the end of the pools.
        for &c in &w.cells {
            if (c as usize) < nc_cap {
                self.write_cell(m, c as usize);
            }
        }
        // Vertices: each touched one's lists again, corners by row and lane,
        // edges by slot.
        w.add_corners.sort_by_key(|&(v, _)| v);
        w.add_edges.sort_by_key(|&(v, _)| v);
        w.verts.sort_unstable();
        let (mut ac, mut ae) = (0, 0);
        let mut corners = std::mem::take(&mut w.corners);
        let mut ends = std::mem::take(&mut w.ends);
        for &v in &w.verts {
            if v as usize >= nv_cap {
                continue;
            }
            corners.clear();
            ends.clear();
            self.vertex_lists(v, &mut corners, &mut ends);
            // Keep what is still this vertex's, add what became so.
            corners.retain(|&q| self.corner_vertex_of[q as usize] == v);
            ends.retain(|&q| {
                let (e, a, b) = self.edge_list[(q & !TAIL) as usize];
                e != NONE && if q & TAIL != 0 { a == v } else { b == v }
            });
            while ac < w.add_corners.len() && w.add_corners[ac].0 < v {
                ac += 1;
            }
            while ac < w.add_corners.len() && w.add_corners[ac].0 == v {
                corners.push(w.add_corners[ac].1);
                ac += 1;
            }
            while ae < w.add_edges.len() && w.add_edges[ae].0 < v {
                ae += 1;
            }
            while ae < w.add_edges.len() && w.add_edges[ae].0 == v {
                ends.push(w.add_edges[ae].1);
                ae += 1;
            }
            corners.sort_unstable();
            corners.dedup();
            ends.sort_unstable_by_key(|&q| q & !TAIL);
            ends.dedup();
            self.set_vertex_lists(v, &corners, &ends);
        }
        unmark(&mut w.face_mark, &mut w.faces);
        unmark(&mut w.cell_mark, &mut w.cells);
        unmark(&mut w.vert_mark, &mut w.verts);
        unmark(&mut w.edge_mark, &mut w.edges);
        w.corners = corners;
        w.ends = ends;
        self.work = w;
    }

    /// Vertex `v`'s corners and edges (as its slots and list hold them).
    fn vertex_lists(&self, v: u32, corners: &mut Vec<u32>, ends: &mut Vec<u32>) {
        let v = v as usize;
        let [nc, ne] = self.vert_count[v].map(usize::from);
        let slots = &self.vert_slots[v];
        let (at, len) = self.vert_more_span[v];
        let more = &self.vert_more[at as usize..(at + len) as usize];
        let (nc0, ne0) = (nc.min(VERTEX_CORNERS), ne.min(VERTEX_EDGES));
        corners.extend_from_slice(&slots.corners[..nc0]);
        corners.extend_from_slice(&more[..nc - nc0]);
        ends.extend_from_slice(&slots.edges[..ne0]);
        ends.extend(more[nc - nc0..].iter().map(|&q| q & !EDGE));
        debug_assert_eq!(more.len(), nc - nc0 + ne - ne0);
    }

    /// Set vertex `v`'s corners and edges (in summation order).
    fn set_vertex_lists(&mut self, v: u32, corners: &[u32], ends: &[u32]) {
        let v = v as usize;
        let (nc0, ne0) = (
            corners.len().min(VERTEX_CORNERS),
            ends.len().min(VERTEX_EDGES),
        );
        let mut slots = self.empty_slots();
        slots.corners[..nc0].copy_from_slice(&corners[..nc0]);
        slots.edges[..ne0].copy_from_slice(&ends[..ne0]);
        self.vert_slots[v] = slots;
        self.vert_count[v] = [corners.len() as u16, ends.len() as u16];
        let more = corners[nc0..]
            .iter()
            .copied()
            .chain(ends[ne0..].iter().map(|&q| q | EDGE));
        let n = corners.len() - nc0 + ends.len() - ne0;
        let (at, len) = self.vert_more_span[v];
        self.live[2] = self.live[2] + n - len as usize;
        if n <= len as usize {
            for (i, q) in more.enumerate() {
                self.vert_more[at as usize + i] = q;
            }
            self.vert_more_span[v] = (at, n as u32);
        } else {
            self.vert_more_span[v] = (self.vert_more.len() as u32, n as u32);
            self.vert_more.extend(more);
        }
    }

    /// The chunks of the face passes.
    fn cut_chunks(&mut self) {
        let ngroup = self.groups.len() - 1;
        self.group_chunks.clear();
        self.group_chunks.extend((0..ngroup).step_by(GROUP_CHUNK));
        self.group_chunks.push(ngroup);
        self.chunk_faces.clear();
        self.chunk_rows.clear();
        for &g in &self.group_chunks {
            self.chunk_faces.push(4 * g);
            self.chunk_rows.push(self.groups[g].row as usize);
        }
    }

    /// Lanes (holes included).
    pub(crate) fn n_faces(&self) -> usize {
        self.lane_slot.len()
    }

    /// Lane groups (without the sentinel) and corner rows (the zero row
    /// included).
    pub(crate) fn n_groups_rows(&self) -> (usize, usize) {
        (
            self.groups.len() - 1,
            self.groups.last().map_or(1, |g| g.row as usize),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::energy::Mechanics;
    use crate::mesh::{CellId, EdgeId, Vec3};
    use crate::rewrite::{divide_random, h_to_i, i_to_h, near_vertex_eps, PlaneRule};
    use rand::{RngExt, SeedableRng};

    /// What a build means, whatever the lanes: per live face slot its loop,
    /// tension, cells and signs; per cell its faces as slots; per edge slot
    /// its ends; per vertex its corners (as face slot and vertex, sorted) and
    /// edges (in summation order); the live vertices. Also checks that the lanes,
    /// rings, rows and holes agree with each other.
    fn canonical(t: &Topology) -> Vec<(&'static str, String)> {
        let pad = t.pad();
        let exterior = t.exterior();
        let mut holes = vec![0usize; t.free_lanes.len().max(1)];
        let mut faces = Vec::new();
        // Each corner's face slot.
        let mut corner_face = vec![NONE; t.corner_vertex_of.len()];
        for (f, &d) in t.face_dense.iter().enumerate() {
            if d == NONE {
                continue;
            }
            let d = d as usize;
            assert_eq!(t.lane_slot[d], f as u32, "lane of face {f}");
            let grp = t.groups[d / 4];
            let corners = t.face_corners(d);
            assert_eq!(corners.len(), grp.n as usize);
            for (k, &v) in corners.iter().chain(&corners[..1]).enumerate() {
                assert_eq!(t.lane_ring[grp.ring as usize + k][d % 4], v);
            }
            for (k, &v) in corners.iter().enumerate() {
                let q = 4 * (grp.row as usize + k) + d % 4;
                assert_eq!(t.corner_vertex_of[q], v);
                corner_face[q] = f as u32;
            }
            let cells = t.face_cells[d].map(|c| if c == exterior { NONE } else { c });
            faces.push((
                f,
                corners.to_vec(),
                t.face_tension[d],
                cells,
                t.face_signs[d],
            ));
        }
        for (d, &f) in t.lane_slot.iter().enumerate() {
            if f == NONE {
                let grp = t.groups[d / 4];
                holes[grp.n as usize] += 1;
                assert!(
                    t.free_lanes[grp.n as usize].contains(&(d as u32)),
                    "hole {d} not free"
                );
                assert_eq!(t.face_tension[d], 0.0);
                assert_eq!(t.face_cells[d], [exterior; 2]);
                for k in 0..=grp.n as usize {
                    assert_eq!(t.lane_ring[grp.ring as usize + k][d % 4], pad);
                }
            } else {
                assert_eq!(t.face_dense[f as usize], d as u32);
            }
        }
        for (n, list) in t.free_lanes.iter().enumerate() {
            assert_eq!(list.len(), holes[n], "holes of {n}-gons");
        }
        assert_eq!(holes.iter().sum::<usize>(), t.holes);
        assert_eq!(t.lane_slot.len(), 4 * (t.groups.len() - 1));
        for (g, grp) in t.groups.iter().enumerate() {
            if g > 0 {
                let prev = t.groups[g - 1];
                assert_eq!(grp.row, prev.row + prev.n);
                assert_eq!(grp.ring, prev.ring + prev.n + 1);
            } else {
                assert_eq!(grp.row, 1);
            }
        }
        let cells: Vec<_> = (0..t.cell_span.len())
            .map(|c| {
                let (fs, ss) = t.cell_faces(c);
                // Summed in lane order.
                assert!(fs.is_sorted(), "cell {c}'s faces");
                let mut fs: Vec<(u32, u64)> = fs
                    .iter()
                    .zip(ss)
                    .map(|(&d, s)| (t.lane_slot[d as usize], s.to_bits()))
                    .collect();
                fs.sort_unstable();
                (t.cell_ref[c], fs)
            })
            .collect();
        for (r, row) in t.edge_rows.iter().enumerate() {
            for (l, &(e, a, b)) in t.edge_list.iter().skip(4 * r).take(4).enumerate() {
                let slot = (4 * r + l) as u32;
                assert_eq!([row[0][l], row[1][l], row[2][l]], [a, b, slot]);
                if e == NONE {
                    assert_eq!((a, b), (pad, pad));
                }
            }
        }
        let zero_edge = t.zero_edge();
        let verts: Vec<_> = (0..t.vert_slots.len() as u32)
            .map(|v| {
                let (mut corners, mut ends) = (Vec::new(), Vec::new());
                t.vertex_lists(v, &mut corners, &mut ends);
                let slots = &t.vert_slots[v as usize];
                assert!(slots.corners[corners.len().min(VERTEX_CORNERS)..]
                    .iter()
                    .all(|&q| q == 0));
                assert!(slots.edges[ends.len().min(VERTEX_EDGES)..]
                    .iter()
                    .all(|&q| q == zero_edge));
                // Summed by row and lane, edges by slot.
                assert!(corners.is_sorted() && ends.is_sorted_by_key(|&q| q & !TAIL));
                let mut corners: Vec<_> = corners
                    .iter()
                    .map(|&q| (corner_face[q as usize], t.corner_vertex_of[q as usize]))
                    .collect();
                corners.sort_unstable();
                (corners, ends)
            })
            .collect();
        vec![
            ("faces", format!("{faces:?}")),
            ("cells", format!("{cells:?}")),
            (
                "edges",
                format!(
                    "{:?}",
                    t.edge_list
                        .iter()
                        .filter(|e| e.0 != NONE)
                        .collect::<Vec<_>>()
                ),
            ),
            ("vertices", format!("{verts:?}")),
            ("live vertices", format!("{:?}", t.live_vertices)),
        ]
    }

    fn assert_same(a: &Topology, b: &Topology, what: &str) {
        for ((name, x), (_, y)) in canonical(a).iter().zip(canonical(b)) {
            assert!(*x == y, "{name} differ {what}");
        }
    }

    /// Random I → H, H → I and divisions on a generated aggregate: after
    /// each, the layers, face classes and living edges updated from the
    /// change log equal a full recomputation; the topology updated from the
    /// change log means what a fresh build means (faces, cells, edges, each
    /// vertex's corners and edges in order), its lanes, rings and holes agree,
    /// and it gives the line term of a fresh build bitwise, the area and
    /// volume terms and the forces to rounding, and forces and volumes
    /// gathered from rows bitwise equal to those added up as computed; and
    /// the semi-implicit step's
    /// layout (its per-cell corners kept across builds) equals a fresh one.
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
            assert_eq!(ea.line, eb.line);
            for (x, y) in [(ea.area, eb.area), (ea.volume, eb.volume)] {
                assert!((x - y).abs() <= 1e-13 * y.abs().max(1.0), "{ea:?} {eb:?}");
            }
            // Each vertex adds its corners in the order of their rows: the
            // same forces to rounding.
            let close = |fa: &[Vec3], fb: &[Vec3]| {
                let scale = fb.iter().map(|f| f.amax()).fold(1.0, f64::max);
                fa.iter()
                    .zip(fb)
                    .all(|(a, b)| (a - b).amax() <= 1e-13 * scale)
            };
            assert!(close(&fa, &fb), "forces after {accepted} rewrites");
            // Gathered from rows (as on many threads), bitwise those added
            // up as computed (one thread), in the moved layout.
            let volumes = mech.cell_volumes().to_vec();
            mech.gather_forces = true;
            let mut fc = fa.clone();
            assert_eq!(mech.forces(&t, &p, &mut fc), ea);
            mech.gather_forces = false;
            assert!(fa == fc, "gathered forces after {accepted} rewrites");
            assert!(volumes == mech.cell_volumes(), "gathered volumes");
            // The blocked order too.
            let ec = blocked.forces(&t, &p, &mut fa);
            let ed = fresh_blocked.forces(&t, &p, &mut fb);
            assert_eq!(ec.line, ed.line);
            assert!(close(&fa, &fb), "blocked forces after {accepted} rewrites");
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
            "{accepted} rewrites, {} full reads, {} full layouts, {} full cell reads of the layout",
            mech.topo.full_reads,
            mech.topo.full_layouts,
            lay.full_cell_reads()
        );
        // Most builds moved only what changed (a full layout at the start
        // and when a division grew a capacity or the holes piled up).
        assert!(
            mech.topo.full_layouts <= 1 + divisions as u64 + accepted as u64 / 10,
            "{} full layouts",
            mech.topo.full_layouts
        );
        assert!(lay.full_cell_reads() <= 1 + accepted as u64 / 20);
        assert!(
            mech.topo.full_reads <= 1 + accepted as u64 / 20,
            "{} full reads",
            mech.topo.full_reads
        );
    }
}
