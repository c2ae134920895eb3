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
//! ([`Mechanics::prepare`]). Each evaluation then runs three passes, none of
//! which scatters: (1) per face, its centre, vector area, area and the area and
//! volume gradients of each face corner, written to that corner's slot;
//! (2) per cell, its volume and pressure; (3) per vertex, the sum of its
//! corners' contributions and its edges' tensions, in a fixed order. Passes
//! work on fixed-size chunks, so the result is bitwise the same for any
//! number of threads.

pub mod hessian;
mod v4;

pub use v4::has_avx2;
use v4::{simd_fn, V4};

use crate::biology::{face_class, FaceClass};
use crate::mesh::{FaceId, Vec3};
use crate::tissue::Tissue;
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
    /// Proliferative depth `λ`: cells with layer `≤ λ` are living.
    pub lambda: u32,
}

impl Default for EnergyParams {
    fn default() -> Self {
        Self {
            kappa_v: 100.0,
            gamma_surface: 1.0,
            gamma_lni: 9.0,
            gamma_bulk: 1.0,
            lambda: 1,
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

/// Flattened topology and reusable buffers for energy and force evaluations.
///
/// [`Mechanics::prepare`] rebuilds the flat arrays when the mesh's topology
/// (or the tension parameters, or the layers) changed; evaluations allocate
/// nothing.
#[derive(Clone, Debug, Default)]
pub struct Mechanics {
    version: Option<(u64, u64)>,
    params: Option<EnergyParams>,
    // Faces (dense index over live faces, by vertex count, then slot); a face's
    // corners are the slots `face_ptr[i]..face_ptr[i + 1]`.
    face_ptr: Vec<u32>,
    corner_vertex: Vec<u32>,
    /// Each face's vertex loop closed by its first vertex again: face `f`'s
    /// `n + 1` entries start at `face_ptr[f] + f`.
    ring: Vec<u32>,
    face_tension: Vec<f64>,
    face_cells: Vec<[u32; 2]>,
    face_signs: Vec<[f64; 2]>,
    // Cells (by slot): their faces as dense face indices with Σ, and a
    // reference vertex for the volume sum.
    cell_ptr: Vec<u32>,
    cell_face: Vec<u32>,
    cell_sign: Vec<f64>,
    cell_ref: Vec<u32>,
    // Edges (dense over live edges): slot, tail, head.
    edge_list: Vec<(u32, u32, u32)>,
    // Slot → dense index of edges and faces at the last `prepare`.
    edge_dense: Vec<u32>,
    face_dense: Vec<u32>,
    // Vertices (by slot): their corners, and their edges as (dense edge, ±1).
    vert_ptr: Vec<u32>,
    vert_corner: Vec<u32>,
    vert_edge_ptr: Vec<u32>,
    vert_edge: Vec<(u32, f64)>,
    live_vertices: Vec<u32>,
    // Per-evaluation results, as padded 3-vectors ([`V4`]).
    /// The vertex positions (by slot), copied at the start of an evaluation.
    pos: Vec<V4>,
    /// The live vertices' mean at the last evaluation (volume origin).
    origin: V4,
    centre: Vec<V4>,
    vec_area: Vec<V4>,
    area: Vec<f64>,
    /// Per corner: the gradient of `W − Σ γ_e L_e` with respect to the
    /// corner's vertex, from the corner's face.
    grad: Vec<V4>,
    volume: Vec<f64>,
    pressure: Vec<f64>,
    face_pressure: Vec<f64>,
    /// Per edge: `γ_e (r_head − r_tail) / L_e`.
    edge_pull: Vec<V4>,
    edge_len: Vec<f64>,
    /// Evaluate with the rayon pool of the caller (`true`) or on one thread.
    pub parallel: bool,
}

impl Mechanics {
    pub fn new() -> Self {
        Self::default()
    }

    /// Flatten the topology and face tensions if the mesh, the layers or the
    /// parameters changed.
    pub fn prepare(&mut self, t: &Tissue, p: &EnergyParams) {
        let key = (t.mesh.topology_version(), layer_hash(&t.layer));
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
        self.ring.clear();
        self.face_tension.clear();
        self.face_cells.clear();
        self.face_signs.clear();
        self.face_ptr.push(0);
        // Dense face order: by vertex count, then by slot. Runs of faces with
        // the same count keep the kernel's inner loops branch-predictable.
        let mut by_size: Vec<Vec<FaceId>> = Vec::new();
        for f in m.faces() {
            let n = m.face_vertices(f).len();
            if by_size.len() <= n {
                by_size.resize_with(n + 1, Vec::new);
            }
            by_size[n].push(f);
        }
        for (i, &f) in by_size.iter().flatten().enumerate() {
            dense_face[f.idx()] = i as u32;
            let fv = m.face_vertices(f);
            for &v in fv {
                self.corner_vertex.push(v.0);
                self.ring.push(v.0);
            }
            self.ring.push(fv[0].0);
            self.face_ptr.push(self.corner_vertex.len() as u32);
            let class = face_class(m, f, &t.layer, p.lambda);
            self.face_tension.push(p.face_tension(class));
            let mut cells = [NONE; 2];
            let mut signs = [0.0; 2];
            for (k, &(c, s)) in m.face_cells(f).iter().take(2).enumerate() {
                cells[k] = c.0;
                signs[k] = s.f();
            }
            self.face_cells.push(cells);
            self.face_signs.push(signs);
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
                self.cell_ref.push(m.face_vertices(faces[0].0)[0].0);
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
        let nv_cap = m.vertex_capacity();
        let mut count = vec![0u32; nv_cap + 1];
        for &v in &self.corner_vertex {
            count[v as usize + 1] += 1;
        }
        for i in 0..nv_cap {
            count[i + 1] += count[i];
        }
        self.vert_corner.clear();
        self.vert_corner.resize(self.corner_vertex.len(), 0);
        let mut fill = count.clone();
        for (slot, &v) in self.corner_vertex.iter().enumerate() {
            let at = &mut fill[v as usize];
            self.vert_corner[*at as usize] = slot as u32;
            *at += 1;
        }
        self.vert_ptr.clear();
        self.vert_ptr.extend_from_slice(&count);
        // Each vertex's edges in ascending dense order: a counting sort over
        // the edges (which are already in that order).
        self.vert_edge_ptr.clear();
        self.vert_edge_ptr.resize(nv_cap + 1, 0);
        for &(_, a, b) in &self.edge_list {
            self.vert_edge_ptr[a as usize + 1] += 1;
            self.vert_edge_ptr[b as usize + 1] += 1;
        }
        for i in 0..nv_cap {
            self.vert_edge_ptr[i + 1] += self.vert_edge_ptr[i];
        }
        self.vert_edge.clear();
        self.vert_edge.resize(2 * self.edge_list.len(), (0, 0.0));
        fill.clear();
        fill.extend_from_slice(&self.vert_edge_ptr);
        for (d, &(_, a, b)) in self.edge_list.iter().enumerate() {
            self.vert_edge[fill[a as usize] as usize] = (d as u32, -1.0);
            fill[a as usize] += 1;
            self.vert_edge[fill[b as usize] as usize] = (d as u32, 1.0);
            fill[b as usize] += 1;
        }
        self.live_vertices.clear();
        self.live_vertices.extend(m.vertices().map(|v| v.0));
        self.edge_dense = dense_edge;
        self.face_dense = dense_face;
        let nf = self.face_tension.len();
        let ncorner = self.corner_vertex.len();
        let ne = self.edge_list.len();
        self.pos.resize(nv_cap, V4::ZERO);
        self.centre.resize(nf, V4::ZERO);
        self.vec_area.resize(nf, V4::ZERO);
        self.area.resize(nf, 0.0);
        self.face_pressure.resize(nf, 0.0);
        self.grad.resize(ncorner, V4::ZERO);
        self.volume.resize(m.cell_capacity(), 0.0);
        self.pressure.resize(m.cell_capacity(), 0.0);
        self.edge_pull.resize(ne, V4::ZERO);
        self.edge_len.resize(ne, 0.0);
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
        let origin = copy_positions(t.mesh.positions(), &mut self.pos, &self.live_vertices);
        self.origin = origin;
        let pos = &self.pos[..];
        let par = self.par();
        let faces = FaceCtx {
            face_ptr: &self.face_ptr,
            ring: &self.ring,
            pos,
        };
        // Pass 1: face centres and vector areas.
        {
            let run = |(ch, (c, a)): (usize, (&mut [V4], &mut [V4]))| {
                face_geometry_chunk(&faces, ch * CHUNK, c, a)
            };
            let centre = &mut self.centre[..];
            let vec_area = &mut self.vec_area[..];
            if par {
                centre
                    .par_chunks_mut(CHUNK)
                    .zip(vec_area.par_chunks_mut(CHUNK))
                    .enumerate()
                    .for_each(run);
            } else {
                centre
                    .chunks_mut(CHUNK)
                    .zip(vec_area.chunks_mut(CHUNK))
                    .enumerate()
                    .for_each(run);
            }
        }
        // Pass 2: cells.
        {
            let ctx = CellCtx {
                cell_ptr: &self.cell_ptr,
                cell_face: &self.cell_face,
                cell_sign: &self.cell_sign,
                cell_ref: &self.cell_ref,
                centre: &self.centre,
                vec_area: &self.vec_area,
                pos,
                target: &t.target_volume,
                kappa: p.kappa_v,
            };
            let run = |(ch, (vol, pr)): (usize, (&mut [f64], &mut [f64]))| {
                cell_chunk(&ctx, ch * CHUNK, vol, pr)
            };
            let vol = &mut self.volume[..];
            let pr = &mut self.pressure[..];
            if par {
                vol.par_chunks_mut(CHUNK)
                    .zip(pr.par_chunks_mut(CHUNK))
                    .enumerate()
                    .for_each(run);
            } else {
                vol.chunks_mut(CHUNK)
                    .zip(pr.chunks_mut(CHUNK))
                    .enumerate()
                    .for_each(run);
            }
        }
        // Pass 3: edges.
        {
            let edge_list = &self.edge_list;
            let tension = &t.edge_tension;
            let run = |(ch, (pull, len)): (usize, (&mut [V4], &mut [f64]))| {
                edge_chunk(ch * CHUNK, edge_list, tension, pos, pull, len)
            };
            let pull = &mut self.edge_pull[..];
            let len = &mut self.edge_len[..];
            if par {
                pull.par_chunks_mut(CHUNK)
                    .zip(len.par_chunks_mut(CHUNK))
                    .enumerate()
                    .for_each(run);
            } else {
                pull.chunks_mut(CHUNK)
                    .zip(len.chunks_mut(CHUNK))
                    .enumerate()
                    .for_each(run);
            }
        }
        // Face pressure coefficients b_f = Σ_m Σ_mf 2κ(V_m − V0_m).
        for (i, fp) in self.face_pressure.iter_mut().enumerate() {
            let [c0, c1] = self.face_cells[i];
            let [s0, s1] = self.face_signs[i];
            let mut b = 0.0;
            if c0 != NONE {
                b += s0 * self.pressure[c0 as usize];
            }
            if c1 != NONE {
                b += s1 * self.pressure[c1 as usize];
            }
            *fp = b;
        }
        // Pass 4: face areas and (with `grads`) every corner's gradient.
        {
            let ctx = CornerCtx {
                faces: &faces,
                centre: &self.centre,
                vec_area: &self.vec_area,
                tension: &self.face_tension,
                pressure: &self.face_pressure,
                origin,
                grads,
            };
            let out = CornerOut {
                f0: 0,
                area: &mut self.area,
                grad: &mut self.grad,
            };
            if par {
                out.run_par(&ctx);
            } else {
                out.run(&ctx);
            }
        }
        // The energy terms (fixed-order sums).
        let mut area_e = 0.0;
        for (&g, &a) in self.face_tension.iter().zip(&self.area) {
            area_e += g * a;
        }
        let mut vol_e = 0.0;
        for (slot, &r) in self.cell_ref.iter().enumerate() {
            if r != NONE {
                let d = self.volume[slot] - t.target_volume[slot];
                vol_e += p.kappa_v * d * d;
            }
        }
        let mut line_e = 0.0;
        for (i, &(e, _, _)) in self.edge_list.iter().enumerate() {
            line_e += t.edge_tension[e as usize] * self.edge_len[i];
        }
        EnergyTerms {
            area: area_e,
            volume: vol_e,
            line: line_e,
        }
    }

    fn vertex_pass(&mut self, forces: &mut [Vec3]) {
        let ctx = VertexCtx {
            vert_ptr: &self.vert_ptr,
            vert_corner: &self.vert_corner,
            vert_edge_ptr: &self.vert_edge_ptr,
            vert_edge: &self.vert_edge,
            grad: &self.grad,
            edge_pull: &self.edge_pull,
        };
        let n = forces.len().min(self.vert_ptr.len() - 1);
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

    /// The volume gradient `∂V_f/∂r_j` of dense face `f` at each of its
    /// corners, at the positions of the last evaluation (for the Hessian).
    pub(crate) fn face_volume_gradient(&self, f: usize, out: &mut Vec<Vec3>) {
        let corners = &self.corner_vertex[self.face_ptr[f] as usize..self.face_ptr[f + 1] as usize];
        let n = corners.len();
        let co = (self.centre[f] - self.origin) * (1.0 / 6.0);
        let shared = self.vec_area[f] * (1.0 / (3.0 * n as f64));
        out.clear();
        for k in 0..n {
            let next = self.pos[corners[(k + 1) % n] as usize];
            let prev = self.pos[corners[(k + n - 1) % n] as usize];
            out.push(((next - prev).cross(co) + shared).to3());
        }
    }
}

fn layer_hash(layer: &[u32]) -> u64 {
    // FNV-1a over the layers: face classes depend on them.
    let mut h: u64 = 0xcbf29ce484222325;
    for &l in layer {
        h ^= l as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

simd_fn! {
    /// Copy the positions into the padded buffer; returns the live vertices' mean.
    fn copy_positions(src: &[Vec3], pos: &mut [V4], live: &[u32]) -> V4 {
        for (d, s) in pos.iter_mut().zip(src) {
            *d = V4::from3(s);
        }
        let mut o = V4::ZERO;
        for &v in live {
            o += pos[v as usize];
        }
        o * (1.0 / live.len().max(1) as f64)
    }
}

simd_fn! {
    /// Pass 1 for the faces `f0..f0 + centre.len()`: centres (vertex means)
    /// and vector areas `a_f = ½ Σ_k (r_k − c) × (r_{k+1} − c)`.
    fn face_geometry_chunk(ctx: &FaceCtx<'_>, f0: usize, centre: &mut [V4], vec_area: &mut [V4]) {
        for (i, (cf, af)) in centre.iter_mut().zip(vec_area.iter_mut()).enumerate() {
            let ring = ctx.ring(f0 + i);
            let n = ring.len() - 1;
            let mut c = V4::ZERO;
            for &v in &ring[..n] {
                c += ctx.pos[v as usize];
            }
            c = c * (1.0 / n as f64);
            let mut a = ctx.pos[ring[0] as usize] - c;
            let mut vec = V4::ZERO;
            for &v in &ring[1..] {
                let b = ctx.pos[v as usize] - c;
                vec += a.cross(b);
                a = b;
            }
            *cf = c;
            *af = vec * 0.5;
        }
    }
}

simd_fn! {
    /// Pass 2 for the cells `c0..c0 + vol.len()`.
    fn cell_chunk(ctx: &CellCtx<'_>, c0: usize, vol: &mut [f64], pr: &mut [f64]) {
        ctx.run(c0, vol, pr)
    }
}

simd_fn! {
    /// Pass 3 for the edges `e0..e0 + pull.len()`.
    fn edge_chunk(
        e0: usize,
        edge_list: &[(u32, u32, u32)],
        tension: &[f64],
        pos: &[V4],
        pull: &mut [V4],
        len: &mut [f64],
    ) {
        for (i, (pl, ln)) in pull.iter_mut().zip(len.iter_mut()).enumerate() {
            let (e, a, b) = edge_list[e0 + i];
            let d = pos[b as usize] - pos[a as usize];
            let l = d.dot(d).sqrt();
            *ln = l;
            *pl = if l > 0.0 {
                d * (tension[e as usize] / l)
            } else {
                V4::ZERO
            };
        }
    }
}

simd_fn! {
    /// Pass 4 for one chunk of faces.
    fn corner_chunk(out: CornerOut<'_>, ctx: &CornerCtx<'_>) {
        out.faces(ctx)
    }
}

simd_fn! {
    /// Pass 5 (forces) for the vertices `v0..v0 + out.len()`.
    fn vertex_chunk(ctx: &VertexCtx<'_>, v0: usize, out: &mut [Vec3]) {
        ctx.run(v0, out)
    }
}

/// The faces' vertex loops and the positions.
struct FaceCtx<'a> {
    face_ptr: &'a [u32],
    ring: &'a [u32],
    pos: &'a [V4],
}

impl FaceCtx<'_> {
    /// Face `f`'s vertices, the first one repeated at the end.
    #[inline(always)]
    fn ring(&self, f: usize) -> &[u32] {
        &self.ring[self.face_ptr[f] as usize + f..self.face_ptr[f + 1] as usize + f + 1]
    }
}

struct CornerCtx<'a> {
    faces: &'a FaceCtx<'a>,
    centre: &'a [V4],
    vec_area: &'a [V4],
    tension: &'a [f64],
    pressure: &'a [f64],
    origin: V4,
    grads: bool,
}

/// The outputs of pass 4 for faces `f0..f0 + area.len()`: their areas and
/// their corners' gradients.
struct CornerOut<'a> {
    f0: usize,
    area: &'a mut [f64],
    grad: &'a mut [V4],
}

/// Pass 4 handles runs of faces with at most this many corners at a time: the
/// triangles' square roots and divisions are done for all of them in one
/// vector loop between two loops over the faces.
const BATCH: usize = 256;

impl<'a> CornerOut<'a> {
    /// Split at face `k` (relative), keeping each half's corner slice.
    fn split(self, k: usize, ctx: &FaceCtx) -> (CornerOut<'a>, CornerOut<'a>) {
        let s_mid = (ctx.face_ptr[self.f0 + k] - ctx.face_ptr[self.f0]) as usize;
        let (r0, r1) = self.area.split_at_mut(k);
        let (g0, g1) = self.grad.split_at_mut(s_mid);
        (
            CornerOut {
                f0: self.f0,
                area: r0,
                grad: g0,
            },
            CornerOut {
                f0: self.f0 + k,
                area: r1,
                grad: g1,
            },
        )
    }

    fn run_par(self, ctx: &CornerCtx) {
        let n = self.area.len();
        if n <= CHUNK {
            return self.run(ctx);
        }
        let k = (n / 2).div_ceil(CHUNK) * CHUNK;
        let (a, b) = self.split(k, ctx.faces);
        rayon::join(|| a.run_par(ctx), || b.run_par(ctx));
    }

    fn run(self, ctx: &CornerCtx) {
        let n = self.area.len();
        let mut f = 0;
        let mut rest = self;
        while f < n {
            let step = CHUNK.min(n - f);
            let (a, b) = rest.split(step, ctx.faces);
            corner_chunk(a, ctx);
            rest = b;
            f += step;
        }
    }

    #[inline(always)]
    fn faces(self, ctx: &CornerCtx) {
        let fc = ctx.faces;
        let mut t = [V4::ZERO; BATCH];
        let mut tn = [0.0; BATCH];
        let mut inv = [0.0; BATCH];
        let nf = self.area.len();
        let s_base = fc.face_ptr[self.f0] as usize;
        let mut i = 0;
        while i < nf {
            // Faces i..j: as many as fit in a batch (at least one).
            let s_i = fc.face_ptr[self.f0 + i] as usize;
            let mut j = i + 1;
            while j < nf && fc.face_ptr[self.f0 + j + 1] as usize - s_i <= BATCH {
                j += 1;
            }
            let len = fc.face_ptr[self.f0 + j] as usize - s_i;
            let grad = &mut self.grad[s_i - s_base..s_i - s_base + len];
            let area = &mut self.area[i..j];
            if len <= BATCH {
                batch(ctx, self.f0 + i, area, grad, &mut t[..len], &mut tn[..len], &mut inv[..len]);
            } else {
                // A single face with more than BATCH corners.
                let (mut t, mut tn, mut inv) = (vec![V4::ZERO; len], vec![0.0; len], vec![0.0; len]);
                batch(ctx, self.f0 + i, area, grad, &mut t, &mut tn, &mut inv);
            }
            i = j;
        }
    }
}

/// Pass 4 for the faces `f0..f0 + area.len()`, whose corners are the slots of
/// `grad`; `t`, `tn` and `inv` are scratch of the same length.
///
/// Triangle `k = (c, r_k, r_{k+1})` with `a = r_k − c`, `b = r_{k+1} − c` has
/// `t = a × b`, area `|t|/2` and `n̂ = t/|t|`. With `m = Γ n̂/2 + b_f (c − o)/6`
/// it adds `b × m` to corner `k` and `m × a` to corner `k + 1`: the area
/// gradients `½ b × n̂`, `½ n̂ × a` times `Γ` plus the own volume gradient
/// `⅙ (r_{k+1} − r_{k−1}) × (c − o)` times `b_f`. Every corner then gets the
/// part its face's corners share: `Γ ∂A/∂c / n = −(1/n) Σ_k (b − a) × m`
/// (translation invariance; the `(c − o)` parts sum to zero over the loop)
/// and `b_f a_f / (3n)`.
#[inline(always)]
fn batch(
    ctx: &CornerCtx,
    f0: usize,
    area: &mut [f64],
    grad: &mut [V4],
    t: &mut [V4],
    tn: &mut [f64],
    inv: &mut [f64],
) {
    let fc = ctx.faces;
    let pos = fc.pos;
    let s0 = fc.face_ptr[f0] as usize;
    // Triangle vectors and squared norms.
    for i in 0..area.len() {
        let f = f0 + i;
        let ring = fc.ring(f);
        let at = fc.face_ptr[f] as usize - s0;
        let n = ring.len() - 1;
        let c = ctx.centre[f];
        let mut a = pos[ring[0] as usize] - c;
        for ((&v, tk), qk) in ring[1..].iter().zip(&mut t[at..at + n]).zip(&mut tn[at..at + n]) {
            let b = pos[v as usize] - c;
            *tk = a.cross(b);
            *qk = tk.dot(*tk);
            a = b;
        }
    }
    // Norms and half inverse norms, four at a time.
    for (n, q) in tn.iter_mut().zip(inv.iter_mut()) {
        let r = n.sqrt();
        *n = r;
        *q = if r > 0.0 { 0.5 / r } else { 0.0 };
    }
    for i in 0..area.len() {
        let f = f0 + i;
        let ring = fc.ring(f);
        let n = ring.len() - 1;
        let at = fc.face_ptr[f] as usize - s0;
        let mut sum_area = 0.0;
        for &r in &tn[at..at + n] {
            sum_area += r;
        }
        area[i] = 0.5 * sum_area;
        if !ctx.grads {
            continue;
        }
        let c = ctx.centre[f];
        let gam = ctx.tension[f];
        let bf = ctx.pressure[f];
        let cob = (c - ctx.origin) * (bf / 6.0);
        let g = &mut grad[at..at + n];
        let mut a = pos[ring[0] as usize] - c;
        let mut carry = V4::ZERO;
        let mut sum = V4::ZERO;
        let tri = ring[1..].iter().zip(&t[at..at + n]).zip(&inv[at..at + n]);
        for (((&v, &tk), &qk), gk) in tri.zip(g.iter_mut()) {
            let b = pos[v as usize] - c;
            let m = tk * (gam * qk) + cob;
            let mine = b.cross(m);
            let next = m.cross(a);
            *gk = mine + carry;
            sum += mine + next;
            carry = next;
            a = b;
        }
        g[0] += carry;
        let shared = sum * (-1.0 / n as f64) + ctx.vec_area[f] * (bf / (3.0 * n as f64));
        for gk in g.iter_mut() {
            *gk += shared;
        }
    }
}

struct CellCtx<'a> {
    cell_ptr: &'a [u32],
    cell_face: &'a [u32],
    cell_sign: &'a [f64],
    cell_ref: &'a [u32],
    centre: &'a [V4],
    vec_area: &'a [V4],
    pos: &'a [V4],
    target: &'a [f64],
    kappa: f64,
}

impl CellCtx<'_> {
    #[inline(always)]
    fn run(&self, c0: usize, vol: &mut [f64], pr: &mut [f64]) {
        for i in 0..vol.len() {
            let c = c0 + i;
            if self.cell_ref[c] == NONE {
                vol[i] = 0.0;
                pr[i] = 0.0;
                continue;
            }
            let o = self.pos[self.cell_ref[c] as usize];
            let mut v = 0.0;
            for k in self.cell_ptr[c] as usize..self.cell_ptr[c + 1] as usize {
                let f = self.cell_face[k] as usize;
                v += self.cell_sign[k] * (self.centre[f] - o).dot(self.vec_area[f]);
            }
            v /= 3.0;
            vol[i] = v;
            pr[i] = 2.0 * self.kappa * (v - self.target[c]);
        }
    }
}

struct VertexCtx<'a> {
    vert_ptr: &'a [u32],
    vert_corner: &'a [u32],
    vert_edge_ptr: &'a [u32],
    vert_edge: &'a [(u32, f64)],
    grad: &'a [V4],
    edge_pull: &'a [V4],
}

impl VertexCtx<'_> {
    #[inline(always)]
    fn run(&self, v0: usize, out: &mut [Vec3]) {
        for (i, o) in out.iter_mut().enumerate() {
            let v = v0 + i;
            let mut g = V4::ZERO;
            for &s in &self.vert_corner[self.vert_ptr[v] as usize..self.vert_ptr[v + 1] as usize] {
                g += self.grad[s as usize];
            }
            let edges = &self.vert_edge[self.vert_edge_ptr[v] as usize..self.vert_edge_ptr[v + 1] as usize];
            for &(e, sign) in edges {
                g += self.edge_pull[e as usize] * sign;
            }
            *o = (-g).to3();
        }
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
    use crate::testkit::{aggregate50 as aggregate, perturb};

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
            let class = face_class(&t.mesh, f, &t.layer, p.lambda);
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
                lambda: 1,
            };
            let err = check::gradient_error(&t, &p, 1e-6);
            assert!(err < 1e-6, "seed {seed}: relative error {err:e}");
        }
    }

    #[test]
    fn same_forces_on_one_and_many_threads() {
        let mut t = aggregate();
        perturb(&mut t, 0.1, 7);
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
