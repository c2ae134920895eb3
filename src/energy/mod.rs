//! The energy of the tissue and its forces (MODEL.md §2).
//!
//! ```text
//! W = Σ_f Γ_f A_f  +  κ_V Σ_m (V_m − V0_m)²  +  Σ_e γ_e L_e
//! ```
//!
//! with `Γ_f` by face class (exterior `Γ`, living–necrotic `Γ_LNI`, other
//! `gamma_bulk`), fan-triangulated face areas about the vertex mean `c_f`, and
//! divergence-theorem cell volumes (see [`crate::geometry`]).
//!
//! # Gradients
//!
//! Face area: with `a = r_k − c`, `b = r_{k+1} − c`, `t = ½ a × b`, `n̂ = t/|t|`,
//! ```text
//! ∂|t|/∂r_k = ½ b × n̂,   ∂|t|/∂r_{k+1} = ½ n̂ × a,   ∂|t|/∂c = ½ n̂ × (b − a),
//! ```
//! and `∂c/∂r_j = I/n` spreads the last term evenly over the face's vertices.
//!
//! Cell volume: the face's share `V_f = ⅓ (c − o)·a_f`, with the vector area
//! `a_f = ½ Σ_k r_k × r_{k+1}` (exact for the fan of a closed loop), gives
//! ```text
//! ∂V_f/∂r_j = ⅓ [ a_f / n  +  ½ (r_{j+1} − r_{j−1}) × (c − o) ].
//! ```
//! The `o` part sums to zero over a closed, consistently oriented cell, so one
//! origin serves every cell; each face's volume gradient is then shared by its
//! two cells with opposite signs, and the pressure coefficient
//! `b_f = Σ_m Σ_mf 2κ(V_m − V0_m)` multiplies it once. The origin is the
//! vertex mean of the tissue (recomputed from the current positions at every
//! evaluation), which keeps the cross products small.
//!
//! Edge: `∂L_e/∂r_head = (r_head − r_tail)/L_e = −∂L_e/∂r_tail`.
//!
//! # Evaluation order and determinism
//!
//! The topology is flattened once per topological change into arrays
//! ([`Mechanics::prepare`]). The faces are ordered by vertex count and dealt
//! into *lane groups* of four faces with the same count, which the kernel
//! handles side by side in the four lanes of a SIMD register (structure of
//! arrays: one register each for x, y and z of four points, so a cross product
//! is six multiplications and three subtractions with no shuffles, and every
//! inner loop runs the same number of times for the four faces). Each
//! evaluation runs five passes, none of which scatters:
//!
//! 1. per lane group: centres, vector areas and each face's volume share
//!    `(c − o)·a_f`;
//! 2. per cell: volume (sum of its faces' shares) and pressure;
//! 3. per row of four edges: length and pull `γ_e (r_head − r_tail)/L_e`;
//! 4. per lane group: areas and, for forces, each corner's gradient of the
//!    area and volume terms, the face's shared part included
//!    (`corner_group`);
//! 5. per vertex: the sum of its corners' gradients and its edges' pulls,
//!    in a fixed order.
//!
//! Passes work on fixed chunks, and each energy term is the sum of its chunks'
//! parts in chunk order, so the result is bitwise the same for any number of
//! threads.
//!
//! The kernel is compiled three times, for plain arrays and for AVX2 and
//! AVX-512 registers, and runs the best copy the CPU has (`v4::simd_fn!`).
//! It uses only `+ − × ÷ √` and comparisons, lane by lane, so all copies give
//! the same bits (tested); [`limit_kernel`] caps the copy used.

pub mod hessian;
pub(crate) mod v4;

pub use v4::{limit_kernel, simd_level, SimdLevel};
use v4::{simd_fn, Lanes, L4, P4, Q4, V4};

use crate::mesh::{FaceId, Vec3};
use crate::tissue::{FaceClass, Tissue};
use rayon::prelude::*;

/// Mechanical parameters of the energy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyParams {
    /// Volume stiffness `κ_V`.
    pub kappa_v: f64,
    /// Tension `Γ` of exterior faces.
    pub gamma_surface: f64,
    /// Tension `Γ_LNI` of faces between a living and a necrotic cell.
    pub gamma_lni: f64,
    /// Tension of every other face.
    pub gamma_bulk: f64,
}

impl Default for EnergyParams {
    fn default() -> Self {
        Self {
            kappa_v: 100.0,
            gamma_surface: 1.0,
            gamma_lni: 9.0,
            gamma_bulk: 1.0,
        }
    }
}

impl EnergyParams {
    /// Tension of a face of the given class.
    pub fn face_tension(&self, class: FaceClass) -> f64 {
        match class {
            FaceClass::Exterior => self.gamma_surface,
            FaceClass::LivingNecrotic => self.gamma_lni,
            FaceClass::Bulk => self.gamma_bulk,
        }
    }
}

/// The three terms of the energy.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnergyTerms {
    /// `Σ Γ_f A_f`.
    pub area: f64,
    /// `κ_V Σ (V − V0)²`.
    pub volume: f64,
    /// `Σ γ_e L_e`.
    pub line: f64,
}

impl EnergyTerms {
    pub fn total(&self) -> f64 {
        self.area + self.volume + self.line
    }
}

/// Faces, cells and vertices are processed in chunks of this many elements;
/// chunks of one pass are independent, so any split gives the same bits.
const CHUNK: usize = 512;
/// Below this many faces the passes run on the calling thread.
const PAR_MIN_FACES: usize = 4096;
const NONE: u32 = u32::MAX;
/// Marks, in a vertex's edge list, an edge whose tail is the vertex.
const TAIL: u32 = 1 << 31;
/// Marks, in a vertex's further corners and edges, an edge.
const EDGE: u32 = 1 << 30;
/// A vertex's corners and edges held in fixed-size slots (more go to a list).
const VERTEX_CORNERS: usize = 6;
const VERTEX_EDGES: usize = 4;

#[derive(Clone, Copy, Debug, Default)]
struct VertexSlots {
    /// Corners as `4 × corner row + lane`.
    corners: [u32; VERTEX_CORNERS],
    /// Edges as dense edge indices, `TAIL` set where the vertex is the tail.
    edges: [u32; VERTEX_EDGES],
}
/// The face passes work on chunks of this many lane groups (≈ `CHUNK` faces).
const GROUP_CHUNK: usize = CHUNK / 4;

/// Four faces with `n` vertices each, side by side in the lanes of the kernel.
#[derive(Clone, Copy, Debug, Default)]
struct Group {
    n: u32,
    /// First dense face; the group's faces are `face..face + used`.
    face: u32,
    /// Lanes in use (1 to 4); the others repeat the last face.
    used: u32,
    /// First row in `lane_ring`.
    ring: u32,
    /// First corner row (in `grad`).
    row: u32,
}

/// What `prepare` reads of a face, by slot.
#[derive(Clone, Copy, Debug, Default)]
struct SlotFace {
    tension: f64,
    cells: [u32; 2],
    signs: [f64; 2],
}

/// Reusable scratch of [`Mechanics::prepare`].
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

/// Flattened topology and reusable buffers for energy and force evaluations.
///
/// [`Mechanics::prepare`] rebuilds the flat arrays when the mesh's topology
/// (or the tension parameters, or the layers) changed; evaluations reuse its
/// buffers (they allocate only the short lists of chunk slices and partial
/// sums).
#[derive(Clone, Debug, Default)]
pub struct Mechanics {
    version: Option<(u64, u64)>,
    params: Option<EnergyParams>,
    // Faces (dense index over live faces, by vertex count, then slot); a face's
    // corners are the slots `face_ptr[i]..face_ptr[i + 1]`.
    face_ptr: Vec<u32>,
    corner_vertex: Vec<u32>,
    // Lane groups: four faces with the same vertex count, handled side by side
    // (the last group of a count repeats its last face in the unused lanes).
    // `groups` ends with a sentinel holding the totals.
    groups: Vec<Group>,
    /// Per group, `n + 1` rows of the lanes' vertices (the loop closed).
    lane_ring: Vec<[u32; 4]>,
    /// Per group, the lanes' dense faces.
    lane_face: Vec<[u32; 4]>,
    /// Per dense face: its place `4 × group + lane`.
    face_lane: Vec<u32>,
    /// Where the chunks of the face passes start and end: group indices, and
    /// the dense faces and corner rows there.
    group_chunks: Vec<usize>,
    chunk_faces: Vec<usize>,
    chunk_rows: Vec<usize>,
    face_tension: Vec<f64>,
    /// The (up to two) cells of each face; a missing one (the exterior) is
    /// `cell_capacity`, the pressure slot after the last cell, which holds 0.
    face_cells: Vec<[u32; 2]>,
    face_signs: Vec<[f64; 2]>,
    // Cells (by slot): their faces as dense face indices with Σ, and whether
    // the slot holds a cell (`NONE` if not, 0 if so).
    cell_ptr: Vec<u32>,
    cell_face: Vec<u32>,
    cell_sign: Vec<f64>,
    cell_ref: Vec<u32>,
    // Edges (dense over live edges): slot, tail, head.
    edge_list: Vec<(u32, u32, u32)>,
    // Slot → dense index of edges and faces at the last `prepare`.
    edge_dense: Vec<u32>,
    face_dense: Vec<u32>,
    // Vertices (by slot): their corners (as `4 × corner row + lane`), and their
    // edges as (dense edge, ±1).
    /// Per vertex slot: its first `VERTEX_CORNERS` corners and `VERTEX_EDGES`
    /// edges, padded with the zero corner row and the zero edge row.
    vert_slots: Vec<VertexSlots>,
    /// Per vertex slot, its further corners and edges (edges flagged `EDGE`).
    vert_more_ptr: Vec<u32>,
    vert_more: Vec<u32>,
    /// Per row of four dense edges (the last row repeats its last edge):
    /// their tails, heads and slots.
    edge_rows: Vec<[[u32; 4]; 3]>,
    live_vertices: Vec<u32>,
    // Per-evaluation results, as padded 3-vectors ([`V4`]).
    /// The vertex positions (by slot), copied at the start of an evaluation.
    pos: Vec<V4>,
    /// The live vertices' mean at the last evaluation (volume origin).
    origin: V4,
    area: Vec<f64>,
    /// Per face: `(c − o)·a_f` (three times its signed volume share).
    face_vol: Vec<f64>,
    /// Per group: its faces' centres and vector areas, lane by lane.
    group_centre: Vec<P4>,
    group_vec_area: Vec<P4>,
    /// Per corner row: the gradient of `W − Σ γ_e L_e` with respect to the
    /// corner's vertex, from the corner's face, lane by lane.
    grad: Vec<P4>,
    volume: Vec<f64>,
    pressure: Vec<f64>,
    /// Per edge: `γ_e (r_head − r_tail) / L_e`.
    /// Per edge row: `γ_e (r_head − r_tail) / L_e`, lane by lane.
    edge_pull: Vec<P4>,
    edge_len: Vec<f64>,
    scratch: PrepareScratch,
    /// Evaluate with the rayon pool of the caller (`true`) or on one thread.
    pub parallel: bool,
}

impl Mechanics {
    pub fn new() -> Self {
        Self::default()
    }

    /// Flatten the topology and face tensions if the mesh, the face classes
    /// (their [`Tissue::layer_version`]) or the parameters changed.
    ///
    /// # Panics
    /// If the tissue's faces were never classified
    /// ([`crate::biology::update_layers`]).
    pub fn prepare(&mut self, t: &Tissue, p: &EnergyParams) {
        assert!(
            t.face_class.len() >= t.mesh.face_capacity(),
            "face classes missing: call biology::update_layers after a topological change"
        );
        let key = (t.mesh.topology_version(), t.layer_version);
        if self.version == Some(key) && self.params == Some(*p) {
            return;
        }
        self.version = Some(key);
        self.params = Some(*p);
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
        let nf = self.face_tension.len();
        let ne = self.edge_list.len();
        self.pos.resize(nv_cap, V4::ZERO);
        self.area.resize(nf, 0.0);
        self.face_vol.resize(nf, 0.0);
        let (ngroup, nrow) = (
            self.groups.len() - 1,
            self.groups.last().map_or(0, |g| g.row),
        );
        self.group_centre.resize(ngroup, P4::ZERO);
        self.group_vec_area.resize(ngroup, P4::ZERO);
        // One more row of zeros each for the padded vertex slots.
        self.grad.resize(nrow as usize + 1, P4::ZERO);
        self.grad[nrow as usize] = P4::ZERO;

        self.volume.resize(m.cell_capacity(), 0.0);
        self.pressure.clear();
        self.pressure.resize(m.cell_capacity() + 1, 0.0);

        self.edge_pull.resize(ne.div_ceil(4) + 1, P4::ZERO);
        self.edge_pull[ne.div_ceil(4)] = P4::ZERO;
        self.edge_len.resize(ne, 0.0);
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

    /// Volumes of the cells (by slot) from the last evaluation.
    pub fn cell_volumes(&self) -> &[f64] {
        &self.volume
    }

    /// The length of edge `e` at the last evaluation, if the slot held the
    /// same edge (same ends) then.
    pub fn last_edge_length(&self, m: &crate::mesh::Mesh, e: crate::mesh::EdgeId) -> Option<f64> {
        let d = *self.edge_dense.get(e.idx())?;
        if d == NONE || !m.edge_alive(e) {
            return None;
        }
        let (slot, a, b) = self.edge_list[d as usize];
        let ed = m.edge(e);
        (slot == e.0 && ed.tail.0 == a && ed.head.0 == b).then(|| self.edge_len[d as usize])
    }

    /// The area of face `f` at the last evaluation, if the slot held a face
    /// with the same vertex loop then.
    pub fn last_face_area(&self, m: &crate::mesh::Mesh, f: crate::mesh::FaceId) -> Option<f64> {
        let d = *self.face_dense.get(f.idx())? as usize;
        if d == NONE as usize || !m.face_alive(f) {
            return None;
        }
        let corners = &self.corner_vertex[self.face_ptr[d] as usize..self.face_ptr[d + 1] as usize];
        let same = corners.len() == m.face_vertices(f).len()
            && corners
                .iter()
                .zip(m.face_vertices(f))
                .all(|(a, b)| *a == b.0);
        same.then(|| self.area[d])
    }

    /// The edges shorter than `below` at the last evaluation, in ascending slot order.
    pub fn edges_shorter_than(&self, below: f64, out: &mut Vec<crate::mesh::EdgeId>) {
        out.clear();
        for (d, &l) in self.edge_len.iter().enumerate() {
            if l < below {
                out.push(crate::mesh::EdgeId(self.edge_list[d].0));
            }
        }
    }

    /// Energy and forces `F = −∇W` (written into `forces`, by vertex slot;
    /// dead slots get zero). Call [`Mechanics::prepare`] first.
    pub fn forces(&mut self, t: &Tissue, p: &EnergyParams, forces: &mut [Vec3]) -> EnergyTerms {
        let terms = self.evaluate(t, p, true);
        self.vertex_pass(forces);
        terms
    }

    /// Energy only (volumes and areas are updated too).
    pub fn energy(&mut self, t: &Tissue, p: &EnergyParams) -> EnergyTerms {
        self.evaluate(t, p, false)
    }

    fn par(&self) -> bool {
        self.parallel && self.face_tension.len() >= PAR_MIN_FACES
    }

    fn evaluate(&mut self, t: &Tissue, p: &EnergyParams, grads: bool) -> EnergyTerms {
        let par = self.par();
        // The positions copied into the padded buffer, and the origin: the
        // live vertices' mean, as the sum of fixed chunks' sums in order.
        let origin = {
            let src = t.mesh.positions();
            let run = |(ch, dst): (usize, &mut [V4])| copy_positions(&src[ch * CHUNK..], dst);
            let sum = |live: &[u32]| live_sum(src, live);
            let mut o = V4::ZERO;
            if par {
                self.pos.par_chunks_mut(CHUNK).enumerate().for_each(run);
                let parts: Vec<V4> = self.live_vertices.par_chunks(CHUNK).map(sum).collect();
                for p in parts {
                    o += p;
                }
            } else {
                self.pos.chunks_mut(CHUNK).enumerate().for_each(run);
                for p in self.live_vertices.chunks(CHUNK).map(sum) {
                    o += p;
                }
            }
            o * (1.0 / self.live_vertices.len().max(1) as f64)
        };
        self.origin = origin;
        let pos = &self.pos[..];
        let faces = FaceCtx {
            groups: &self.groups,
            lane_ring: &self.lane_ring,
            lane_face: &self.lane_face,
            pos,
            origin,
            tension: &self.face_tension,
        };
        let chunks = &self.group_chunks;
        let face_bounds = &self.chunk_faces;
        let row_bounds = &self.chunk_rows;
        // Each pass's chunks return their part of an energy term, summed in
        // chunk order.
        let (area_e, vol_e, line_e);
        // Pass 1: face centres, vector areas and volume shares.
        {
            let jobs = split_chunks(&mut self.face_vol, face_bounds)
                .zip(split_chunks(&mut self.group_centre, chunks))
                .zip(split_chunks(&mut self.group_vec_area, chunks))
                .enumerate()
                .map(|(ch, ((fv, gc), ga))| GeometryOut {
                    g0: chunks[ch],
                    face_vol: fv,
                    group_centre: gc,
                    group_vec_area: ga,
                });
            let run = |out: &mut GeometryOut| geometry_chunk(&faces, out);
            if par {
                jobs.collect::<Vec<_>>().par_iter_mut().for_each(run);
            } else {
                jobs.for_each(|mut out| run(&mut out));
            }
        }
        // Pass 2: cells.
        {
            let ctx = CellCtx {
                cell_ptr: &self.cell_ptr,
                cell_face: &self.cell_face,
                cell_sign: &self.cell_sign,
                cell_ref: &self.cell_ref,
                face_vol: &self.face_vol,
                target: &t.target_volume,
                kappa: p.kappa_v,
            };
            let run = |(ch, (vol, pr)): (usize, (&mut [f64], &mut [f64]))| {
                cell_chunk(&ctx, ch * CHUNK, vol, pr)
            };
            let ncell = self.volume.len();
            let vol = &mut self.volume[..];
            let pr = &mut self.pressure[..ncell];
            vol_e = if par {
                in_order_sum(
                    vol.par_chunks_mut(CHUNK)
                        .zip(pr.par_chunks_mut(CHUNK))
                        .enumerate()
                        .map(run)
                        .collect::<Vec<f64>>(),
                )
            } else {
                in_order_sum(
                    vol.chunks_mut(CHUNK)
                        .zip(pr.chunks_mut(CHUNK))
                        .enumerate()
                        .map(run),
                )
            };
        }
        // Pass 3: edges.
        {
            let rows = &self.edge_rows;
            let tension = &t.edge_tension;
            let run = |(ch, (pull, len)): (usize, (&mut [P4], &mut [f64]))| {
                let r0 = ch * CHUNK / 4;
                edge_chunk(&rows[r0..r0 + pull.len()], tension, pos, pull, len)
            };
            let pull = &mut self.edge_pull[..self.edge_rows.len()];
            let len = &mut self.edge_len[..];
            line_e = if par {
                in_order_sum(
                    pull.par_chunks_mut(CHUNK / 4)
                        .zip(len.par_chunks_mut(CHUNK))
                        .enumerate()
                        .map(run)
                        .collect::<Vec<f64>>(),
                )
            } else {
                in_order_sum(
                    pull.chunks_mut(CHUNK / 4)
                        .zip(len.chunks_mut(CHUNK))
                        .enumerate()
                        .map(run),
                )
            };
        }
        // Pass 4: face areas and (with `grads`) every corner's gradient.
        {
            let ctx = CornerCtx {
                faces: &faces,
                group_centre: &self.group_centre,
                group_vec_area: &self.group_vec_area,
                face_cells: &self.face_cells,
                face_signs: &self.face_signs,
                pressure: &self.pressure,
                grads,
            };
            let jobs = split_chunks(&mut self.grad, row_bounds)
                .zip(split_chunks(&mut self.area, face_bounds))
                .enumerate()
                .map(|(ch, (g, a))| (chunks[ch], g, a));
            let run = |(g0, grad, area): &mut (usize, &mut [P4], &mut [f64])| {
                corner_chunk(&ctx, *g0, grad, area)
            };
            area_e = if par {
                let mut jobs: Vec<_> = jobs.collect();
                in_order_sum(jobs.par_iter_mut().map(run).collect::<Vec<f64>>())
            } else {
                in_order_sum(jobs.map(|mut job| run(&mut job)))
            };
        }
        EnergyTerms {
            area: area_e,
            volume: vol_e,
            line: line_e,
        }
    }

    fn vertex_pass(&mut self, forces: &mut [Vec3]) {
        let ctx = VertexCtx {
            slots: &self.vert_slots,
            more_ptr: &self.vert_more_ptr,
            more: &self.vert_more,
            grad: &self.grad,
            edge_pull: &self.edge_pull,
        };
        let n = forces.len().min(self.vert_slots.len());
        for f in forces[n..].iter_mut() {
            *f = Vec3::zeros();
        }
        let forces = &mut forces[..n];
        let run = |(ch, out): (usize, &mut [Vec3])| vertex_chunk(&ctx, ch * CHUNK, out);
        if self.par() {
            forces.par_chunks_mut(CHUNK).enumerate().for_each(run);
        } else {
            forces.chunks_mut(CHUNK).enumerate().for_each(run);
        }
    }

    /// The centre of dense face `f` at the last evaluation.
    pub(crate) fn face_centre(&self, f: usize) -> V4 {
        let q = self.face_lane[f] as usize;
        self.group_centre[q / 4].lane(q % 4)
    }

    /// The vector area of dense face `f` at the last evaluation.
    pub(crate) fn face_vec_area(&self, f: usize) -> V4 {
        let q = self.face_lane[f] as usize;
        self.group_vec_area[q / 4].lane(q % 4)
    }

    /// The volume gradient `∂V_f/∂r_j` of dense face `f` at each of its
    /// corners, at the positions of the last evaluation (for the Hessian).
    pub(crate) fn face_volume_gradient(&self, f: usize, out: &mut Vec<Vec3>) {
        let corners = &self.corner_vertex[self.face_ptr[f] as usize..self.face_ptr[f + 1] as usize];
        let n = corners.len();
        let co = (self.face_centre(f) - self.origin) * (1.0 / 6.0);
        let shared = self.face_vec_area(f) * (1.0 / (3.0 * n as f64));
        out.clear();
        for k in 0..n {
            let next = self.pos[corners[(k + 1) % n] as usize];
            let prev = self.pos[corners[(k + n - 1) % n] as usize];
            out.push(((next - prev).cross(co) + shared).to3());
        }
    }
}

/// The chunks' parts of an energy term, added in chunk order (a collected
/// `Vec` on the parallel path, the chunks themselves on the serial one: the
/// same additions in the same order).
fn in_order_sum(parts: impl IntoIterator<Item = f64>) -> f64 {
    parts.into_iter().sum()
}

simd_fn! {
    /// Copy the positions into the padded buffer; returns the live vertices' mean.
    /// Copy positions into the padded buffer (`dst.len()` of them from `src`).
    fn copy_positions<S>(_s, src: &[Vec3], dst: &mut [V4]) {
        for (d, s) in dst.iter_mut().zip(src) {
            *d = V4::from3(s);
        }
    }
}

simd_fn! {
    /// The sum of the positions of the vertices `live`.
    fn live_sum<S>(_s, src: &[Vec3], live: &[u32]) -> V4 {
        let mut o = V4::ZERO;
        for &v in live {
            o += V4::from3(&src[v as usize]);
        }
        o
    }
}

simd_fn! {
    /// Pass 1 for one chunk of lane groups.
    fn geometry_chunk<S>(s, ctx: &FaceCtx<'_>, out: &mut GeometryOut<'_>) {
        let f_base = ctx.groups[out.g0].face as usize;
        let origin = Q4::splat(s, ctx.origin);
        for i in 0..out.group_centre.len() {
            let grp = ctx.groups[out.g0 + i];
            let ring = &ctx.lane_ring[grp.ring as usize..grp.ring as usize + grp.n as usize];
            let (c, vec_area) = geometry_group(s, ctx.pos, ring);
            out.group_centre[i] = c.get();
            out.group_vec_area[i] = vec_area.get();
            let vol = (c - origin).dot(vec_area).get();
            let f0 = grp.face as usize - f_base;
            let used = grp.used as usize;
            out.face_vol[f0..f0 + used].copy_from_slice(&vol[..used]);
        }
    }
}

/// One lane group's centres `c` (vertex means) and vector areas
/// `a_f = ½ Σ_k (r_k − r_0) × (r_{k+1} − r_0)` (the loop's own, for any
/// reference point; the first vertex keeps the products small), from the
/// `n` vertices of each lane's loop.
#[inline(always)]
fn geometry_group<S: Lanes>(s: S, pos: &[V4], ring: &[[u32; 4]]) -> (Q4<S>, Q4<S>) {
    let p0 = Q4::gather(s, pos, &ring[0]);
    let mut c = p0;
    let mut prev = Q4::zero(s);
    let mut vec = Q4::zero(s);
    for r in &ring[1..] {
        let p = Q4::gather(s, pos, r);
        c += p;
        let d = p - p0;
        vec += prev.cross(d);
        prev = d;
    }
    let c = c.scale(L4::splat(s, 1.0 / ring.len() as f64));
    (c, vec.scale(L4::splat(s, 0.5)))
}

simd_fn! {
    /// Pass 2 for the cells `c0..c0 + vol.len()`; returns their `κ Σ (V − V0)²`.
    fn cell_chunk<S>(_s, ctx: &CellCtx<'_>, c0: usize, vol: &mut [f64], pr: &mut [f64]) -> f64 {
        ctx.run(c0, vol, pr)
    }
}

simd_fn! {
    /// Pass 3 for the edge rows `rows` (four edges each), whose lengths are
    /// `len` (as many as the rows hold, the last row possibly in part);
    /// returns their `Σ γ_e L_e`.
    fn edge_chunk<S>(
        s,
        rows: &[[[u32; 4]; 3]],
        tension: &[f64],
        pos: &[V4],
        pull: &mut [P4],
        len: &mut [f64],
    ) -> f64 {
        let mut energy = 0.0;
        for ((row, pl), ln) in rows.iter().zip(pull.iter_mut()).zip(len.chunks_mut(4)) {
            let [tail, head, slot] = row;
            let d = Q4::gather(s, pos, head) - Q4::gather(s, pos, tail);
            let l = d.dot(d).sqrt();
            let gamma = L4::new(s, slot.map(|e| tension[e as usize]));
            *pl = d.scale(gamma * l.scaled_inverse(1.0)).get();
            for ((out, &x), &g) in ln.iter_mut().zip(&l.get()).zip(&gamma.get()) {
                *out = x;
                energy += g * x;
            }
        }
        energy
    }
}

simd_fn! {
    /// Pass 4 for the lane groups from `g0` whose corner rows are `grad` and
    /// whose faces' areas are `area`; returns their `Σ Γ_f A_f`.
    fn corner_chunk<S>(s, ctx: &CornerCtx<'_>, g0: usize, grad: &mut [P4], area: &mut [f64]) -> f64 {
        let fc = ctx.faces;
        let (r_base, f_base) = (fc.groups[g0].row as usize, fc.groups[g0].face as usize);
        let mut energy = 0.0;
        let origin = Q4::splat(s, fc.origin);
        let mut g = g0;
        while (fc.groups[g].face as usize) - f_base < area.len() {
            let grp = fc.groups[g];
            let n = grp.n as usize;
            let r0 = grp.row as usize - r_base;
            let lanes = &fc.lane_face[g];
            let gamma = lanes.map(|f| fc.tension[f as usize]);
            // b_f = Σ_m Σ_mf 2κ(V_m − V0_m) over the face's cells.
            let bf = lanes.map(|f| {
                let ([c0, c1], [s0, s1]) = (ctx.face_cells[f as usize], ctx.face_signs[f as usize]);
                s0 * ctx.pressure[c0 as usize] + s1 * ctx.pressure[c1 as usize]
            });
            let c = Q4::load(s, &ctx.group_centre[g]);
            let face = CornerFace {
                c,
                co: c - origin,
                vec_area: Q4::load(s, &ctx.group_vec_area[g]),
                gamma: L4::new(s, gamma),
                bf: L4::new(s, bf),
            };
            let ring = &fc.lane_ring[grp.ring as usize..grp.ring as usize + n + 1];
            let a = if ctx.grads {
                corner_group::<S, true>(s, fc.pos, ring, &face, &mut grad[r0..r0 + n])
            } else {
                corner_group::<S, false>(s, fc.pos, ring, &face, &mut grad[r0..r0 + n])
            }
            .get();
            let f0 = grp.face as usize - f_base;
            for l in 0..grp.used as usize {
                area[f0 + l] = a[l];
                energy += gamma[l] * a[l];
            }
            g += 1;
        }
        energy
    }
}

/// A lane group's faces as pass 4 needs them.
struct CornerFace<S: Lanes> {
    /// Centres `c` and centres relative to the volume origin `o`.
    c: Q4<S>,
    co: Q4<S>,
    vec_area: Q4<S>,
    /// Face tensions `Γ` and pressure coefficients `b_f`.
    gamma: L4<S>,
    bf: L4<S>,
}

/// One lane group's areas `½ Σ_k |t_k|` and (with `GRADS`) corner gradients
/// of `W − Σ γ_e L_e` into `grad`.
///
/// Triangle `k = (c, r_k, r_{k+1})` has `a = r_k − c`, `b = r_{k+1} − c`,
/// `t = a × b` and `n̂ = t/|t|`. With `m = Γ n̂/2 + b_f (c − o)/6` it adds
/// `b × m` to corner `k` and `m × a` to corner `k + 1`: the area gradients
/// `½ b × n̂`, `½ n̂ × a` times `Γ` plus the own volume gradient
/// `⅙ (r_{k+1} − r_{k−1}) × (c − o)` times `b_f`. Every corner then gets the
/// part its face's corners share: `Γ ∂A/∂c / n = −(1/n) Σ_k (b − a) × m`
/// (translation invariance; the `(c − o)` parts sum to zero over the loop)
/// and `b_f a_f / (3n)`. A degenerate triangle (`t = 0`) adds no area gradient.
#[inline(always)]
fn corner_group<S: Lanes, const GRADS: bool>(
    s: S,
    pos: &[V4],
    ring: &[[u32; 4]],
    face: &CornerFace<S>,
    grad: &mut [P4],
) -> L4<S> {
    let n = ring.len() - 1;
    let c = face.c;
    let cob = face.co.scale(face.bf * L4::splat(s, 1.0 / 6.0));
    let mut a = Q4::gather(s, pos, &ring[0]) - c;
    let mut carry = Q4::zero(s);
    let mut first = Q4::zero(s);
    let mut sum = Q4::zero(s);
    let mut area = L4::splat(s, 0.0);
    // The corners' gradients, but the shared part and (for corner 0) the
    // last triangle's share, which are added when they are known.
    for (k, (r, g)) in ring[1..].iter().zip(grad.iter_mut()).enumerate() {
        let b = Q4::gather(s, pos, r) - c;
        let t = a.cross(b);
        let tn = t.dot(t).sqrt();
        area += tn;
        if GRADS {
            let m = t.scale(face.gamma * tn.scaled_inverse(0.5)) + cob;
            let mine = b.cross(m);
            let next = m.cross(a);
            if k == 0 {
                first = mine;
            } else {
                *g = (mine + carry).get();
            }
            sum += mine + next;
            carry = next;
        }
        a = b;
    }
    if GRADS {
        let inv_n = 1.0 / n as f64;
        let shared = sum.scale(L4::splat(s, -inv_n))
            + face.vec_area.scale(face.bf * L4::splat(s, inv_n / 3.0));
        grad[0] = (first + carry).get();
        for g in grad.iter_mut() {
            *g = (Q4::load(s, g) + shared).get();
        }
    }
    area * L4::splat(s, 0.5)
}

simd_fn! {
    /// Pass 5 (forces) for the vertices `v0..v0 + out.len()`.
    fn vertex_chunk<S>(_s, ctx: &VertexCtx<'_>, v0: usize, out: &mut [Vec3]) {
        ctx.run(v0, out)
    }
}

/// The lane groups, the positions, the volume origin and the face tensions.
struct FaceCtx<'a> {
    groups: &'a [Group],
    lane_ring: &'a [[u32; 4]],
    lane_face: &'a [[u32; 4]],
    pos: &'a [V4],
    origin: V4,
    tension: &'a [f64],
}

/// The outputs of pass 1 for the lane groups from `g0` (of one chunk).
struct GeometryOut<'a> {
    g0: usize,
    /// Per face: `(c − o)·a_f`, three times its share of a cell's volume.
    face_vol: &'a mut [f64],
    group_centre: &'a mut [P4],
    group_vec_area: &'a mut [P4],
}

struct CornerCtx<'a> {
    faces: &'a FaceCtx<'a>,
    group_centre: &'a [P4],
    group_vec_area: &'a [P4],
    face_cells: &'a [[u32; 2]],
    face_signs: &'a [[f64; 2]],
    pressure: &'a [f64],
    grads: bool,
}

/// `s` cut at the ascending offsets `bounds` (first 0, last `s.len()`).
/// `s` cut at `bounds` (consecutive chunks), without allocating.
fn split_chunks<'a, T: 'a>(
    s: &'a mut [T],
    bounds: &'a [usize],
) -> impl Iterator<Item = &'a mut [T]> + 'a {
    bounds.windows(2).scan(s, |s, w| {
        let (a, b) = std::mem::take(s).split_at_mut(w[1] - w[0]);
        *s = b;
        Some(a)
    })
}

struct CellCtx<'a> {
    cell_ptr: &'a [u32],
    cell_face: &'a [u32],
    cell_sign: &'a [f64],
    cell_ref: &'a [u32],
    face_vol: &'a [f64],
    target: &'a [f64],
    kappa: f64,
}

impl CellCtx<'_> {
    #[inline(always)]
    fn run(&self, c0: usize, vol: &mut [f64], pr: &mut [f64]) -> f64 {
        let mut energy = 0.0;
        for i in 0..vol.len() {
            let c = c0 + i;
            if self.cell_ref[c] == NONE {
                vol[i] = 0.0;
                pr[i] = 0.0;
                continue;
            }
            let mut v = 0.0;
            for k in self.cell_ptr[c] as usize..self.cell_ptr[c + 1] as usize {
                v += self.cell_sign[k] * self.face_vol[self.cell_face[k] as usize];
            }
            v /= 3.0;
            vol[i] = v;
            let d = v - self.target[c];
            pr[i] = 2.0 * self.kappa * d;
            energy += self.kappa * d * d;
        }
        energy
    }
}

struct VertexCtx<'a> {
    slots: &'a [VertexSlots],
    more_ptr: &'a [u32],
    more: &'a [u32],
    grad: &'a [P4],
    edge_pull: &'a [P4],
}

impl VertexCtx<'_> {
    #[inline(always)]
    fn run(&self, v0: usize, out: &mut [Vec3]) {
        for (i, o) in out.iter_mut().enumerate() {
            let v = v0 + i;
            let mut g = [0.0; 3];
            let slots = &self.slots[v];
            for &q in &slots.corners {
                self.add_corner(&mut g, q);
            }
            for &q in &slots.edges {
                self.add_edge(&mut g, q);
            }
            for &q in &self.more[self.more_ptr[v] as usize..self.more_ptr[v + 1] as usize] {
                if q & EDGE != 0 {
                    self.add_edge(&mut g, q & !EDGE);
                } else {
                    self.add_corner(&mut g, q);
                }
            }
            *o = Vec3::new(-g[0], -g[1], -g[2]);
        }
    }

    #[inline(always)]
    fn add_corner(&self, g: &mut [f64; 3], q: u32) {
        let (row, l) = (&self.grad[q as usize / 4], q as usize % 4);
        g[0] += row.x.0[l];
        g[1] += row.y.0[l];
        g[2] += row.z.0[l];
    }

    #[inline(always)]
    fn add_edge(&self, g: &mut [f64; 3], q: u32) {
        let e = (q & !TAIL) as usize;
        let (row, l) = (&self.edge_pull[e / 4], e % 4);
        // −1 for the tail, +1 for the head (exact, branch-free).
        let sign = f64::from_bits(1.0f64.to_bits() | (((q & TAIL) as u64) << 32));
        g[0] += sign * row.x.0[l];
        g[1] += sign * row.y.0[l];
        g[2] += sign * row.z.0[l];
    }
}

/// Finite-difference checks shared by the tests of every energy term.
#[cfg(test)]
pub mod check {
    use super::*;

    /// Largest deviation between the analytic forces and central differences of
    /// the energy, relative to the largest force component.
    pub fn gradient_error(t: &Tissue, p: &EnergyParams, h: f64) -> f64 {
        let mut mech = Mechanics::new();
        mech.prepare(t, p);
        let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
        mech.forces(t, p, &mut f);
        let mut tt = t.clone();
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for v in t.mesh.vertices() {
            let fv = f[v.idx()];
            for (d, &fa) in fv.iter().enumerate() {
                let x0 = tt.mesh.positions()[v.idx()][d];
                tt.mesh.positions_mut()[v.idx()][d] = x0 + h;
                let ep = mech.energy(&tt, p).total();
                tt.mesh.positions_mut()[v.idx()][d] = x0 - h;
                let em = mech.energy(&tt, p).total();
                tt.mesh.positions_mut()[v.idx()][d] = x0;
                let fd = -(ep - em) / (2.0 * h);
                worst = worst.max((fd - fa).abs());
                scale = scale.max(fa.abs());
            }
        }
        worst / scale.max(1e-300)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry;
    use crate::testkit::{fixture50 as aggregate, perturb};

    #[test]
    fn volumes_and_areas_match_geometry() {
        let t = aggregate();
        let p = EnergyParams::default();
        let mut m = Mechanics::new();
        m.prepare(&t, &p);
        let e = m.energy(&t, &p);
        for c in t.mesh.cells() {
            let v = geometry::cell_volume(&t.mesh, c);
            assert!((m.cell_volumes()[c.idx()] - v).abs() < 1e-13, "{c}");
        }
        let mut area = 0.0;
        for f in t.mesh.faces() {
            let a = geometry::face_area(&t.mesh, f);
            assert!((m.last_face_area(&t.mesh, f).unwrap() - a).abs() < 1e-13);
            let class = crate::biology::face_class(&t.mesh, f, &t.layer, 1);
            area += p.face_tension(class) * a;
        }
        assert!((e.area - area).abs() < 1e-9 * area);
        let line: f64 = t.mesh.edges().map(|x| t.mesh.edge_length(x)).sum();
        assert!((e.line - line).abs() < 1e-9 * line);
    }

    #[test]
    fn forces_match_finite_differences_on_the_aggregate() {
        let t = aggregate();
        let err = check::gradient_error(&t, &EnergyParams::default(), 1e-6);
        assert!(err < 1e-6, "relative error {err:e}");
    }

    #[test]
    fn forces_match_finite_differences_when_perturbed() {
        for seed in 0..3 {
            let mut t = aggregate();
            perturb(&mut t, 0.2, seed);
            let p = EnergyParams {
                kappa_v: 100.0,
                gamma_surface: 0.5 + seed as f64,
                gamma_lni: 9.0,
                gamma_bulk: 1.0,
            };
            let err = check::gradient_error(&t, &p, 1e-6);
            assert!(err < 1e-6, "seed {seed}: relative error {err:e}");
        }
    }

    /// A generated aggregate, perturbed, with layers and face classes set at
    /// `lambda = 2` (so that all three face classes occur).
    fn generated(cells: usize, seed: u64) -> Tissue {
        let mut t = crate::biology::new_tissue(crate::init::generate(cells, seed).unwrap(), 1.0, 2);
        perturb(&mut t, 0.1, seed);
        t
    }

    #[test]
    fn forces_match_finite_differences_on_a_generated_aggregate() {
        let t = generated(150, 4);
        let p = EnergyParams::default();
        let mut classes: Vec<_> = t
            .mesh
            .faces()
            .map(|f| crate::biology::face_class(&t.mesh, f, &t.layer, 2))
            .collect();
        classes.sort_by_key(|c| *c as u8);
        classes.dedup();
        assert_eq!(classes.len(), 3, "face classes present: {classes:?}");
        let err = check::gradient_error(&t, &p, 1e-6);
        assert!(err < 1e-6, "relative error {err:e}");
    }

    /// A block of 3 × 3 × 3 cubes: its inner vertices have twelve faces and six
    /// edges, more than the vertex slots hold (the `vert_more` lists).
    #[test]
    fn forces_match_finite_differences_at_vertices_beyond_their_slots() {
        let mut t = crate::biology::new_tissue(crate::testkit::cube_block(3), 1.0, 1);
        perturb(&mut t, 0.05, 11);
        let p = EnergyParams::default();
        let mut m = Mechanics::new();
        m.prepare(&t, &p);
        assert!(
            m.vert_more.len() >= 8 * (VERTEX_CORNERS + 2),
            "overflow entries: {}",
            m.vert_more.len()
        );
        let err = check::gradient_error(&t, &p, 1e-6);
        assert!(err < 1e-6, "relative error {err:e}");
    }

    /// The SIMD copies of the kernel (AVX2, AVX-512) and the portable one
    /// give the same bits: forces, energy terms, volumes and areas. Each copy
    /// the CPU has is compared with the portable one.
    #[test]
    fn simd_and_portable_kernels_agree_bitwise() {
        println!("best kernel on this CPU: {:?}", simd_level());
        for mut t in [aggregate(), generated(300, 5)] {
            // Every face class (λ = 2).
            crate::biology::update_layers(&mut t, 2);
            let p = EnergyParams::default();
            let run = |limit: SimdLevel| {
                limit_kernel(Some(limit));
                let level = simd_level();
                let mut m = Mechanics::new();
                m.prepare(&t, &p);
                let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
                let e = m.forces(&t, &p, &mut f);
                let areas: Vec<f64> = t
                    .mesh
                    .faces()
                    .map(|x| m.last_face_area(&t.mesh, x).unwrap())
                    .collect();
                limit_kernel(None);
                let bits: Vec<u64> = f
                    .iter()
                    .flat_map(|v| v.iter().map(|x| x.to_bits()))
                    .collect();
                (level, e, bits, m.cell_volumes().to_vec(), areas)
            };
            let portable = run(SimdLevel::Baseline);
            assert_eq!(portable.0, SimdLevel::Baseline);
            for limit in [SimdLevel::Avx2, SimdLevel::Avx512] {
                let simd = run(limit);
                if simd.0 != limit {
                    println!("{limit:?}: not on this CPU");
                    continue;
                }
                assert_eq!(simd.1, portable.1, "{limit:?}");
                assert!(simd.2 == portable.2, "{limit:?}: forces differ");
                assert_eq!(simd.3, portable.3, "{limit:?}");
                assert_eq!(simd.4, portable.4, "{limit:?}");
            }
        }
    }

    #[test]
    fn same_forces_on_one_and_many_threads() {
        // Large enough for the parallel passes (PAR_MIN_FACES).
        let t = generated(1000, 6);
        assert!(t.mesh.n_faces() >= PAR_MIN_FACES);
        let p = EnergyParams::default();
        let mut a = Mechanics::new();
        let mut b = Mechanics::new();
        b.parallel = true;
        a.prepare(&t, &p);
        b.prepare(&t, &p);
        let mut fa = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
        let mut fb = fa.clone();
        let ea = a.forces(&t, &p, &mut fa);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let eb = pool.install(|| b.forces(&t, &p, &mut fb));
        assert_eq!(ea, eb);
        assert_eq!(fa, fb);
    }
}
