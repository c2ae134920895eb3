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

use crate::biology::{face_class, FaceClass};
use crate::mesh::Vec3;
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

const FACE_CHUNK: usize = 512;
const CELL_CHUNK: usize = 512;
const VERTEX_CHUNK: usize = 1024;
/// Below this many faces the passes run on the calling thread.
const PAR_MIN_FACES: usize = 4096;
const NONE: u32 = u32::MAX;

/// Flattened topology and reusable buffers for energy and force evaluations.
///
/// [`Mechanics::prepare`] rebuilds the flat arrays when the mesh's topology
/// (or the tension parameters) changed; evaluations allocate nothing.
#[derive(Clone, Debug, Default)]
pub struct Mechanics {
    version: Option<(u64, u64)>,
    params: Option<EnergyParams>,
    // Faces (dense index i over live faces).
    face_ptr: Vec<u32>,
    corner_vertex: Vec<u32>,
    face_tension: Vec<f64>,
    face_cells: Vec<[u32; 2]>,
    face_signs: Vec<[f64; 2]>,
    // Cells (by slot): their faces as dense face indices with Σ.
    cell_ptr: Vec<u32>,
    cell_face: Vec<u32>,
    cell_sign: Vec<f64>,
    cell_ref: Vec<u32>,
    // Vertices (by slot): their corners and edges.
    vert_ptr: Vec<u32>,
    vert_corner: Vec<u32>,
    vert_edge_ptr: Vec<u32>,
    vert_edge: Vec<(u32, u32)>,
    live_vertices: Vec<u32>,
    edge_list: Vec<(u32, u32, u32)>,
    corner_face: Vec<u32>,
    // Per-evaluation results.
    centre: Vec<Vec3>,
    vec_area: Vec<Vec3>,
    area: Vec<f64>,
    grad_area: Vec<Vec3>,
    grad_vol: Vec<Vec3>,
    volume: Vec<f64>,
    pressure: Vec<f64>,
    face_pressure: Vec<f64>,
    /// Evaluate with the rayon pool of the caller (`true`) or on one thread.
    pub parallel: bool,
}

impl Mechanics {
    pub fn new() -> Self {
        Self::default()
    }

    /// Flatten the topology and face tensions if the mesh or the parameters changed.
    pub fn prepare(&mut self, t: &Tissue, p: &EnergyParams) {
        let key = (t.mesh.topology_version(), layer_hash(&t.layer));
        if self.version == Some(key) && self.params == Some(*p) {
            return;
        }
        self.version = Some(key);
        self.params = Some(*p);
        let m = &t.mesh;
        let nf_cap = m.face_capacity();
        let mut dense = vec![NONE; nf_cap];
        self.face_ptr.clear();
        self.corner_vertex.clear();
        self.face_tension.clear();
        self.face_cells.clear();
        self.face_signs.clear();
        self.corner_face.clear();
        self.face_ptr.push(0);
        for (i, f) in m.faces().enumerate() {
            dense[f.idx()] = i as u32;
            for &v in m.face_vertices(f) {
                self.corner_vertex.push(v.0);
                self.corner_face.push(i as u32);
            }
            self.face_ptr.push(self.corner_vertex.len() as u32);
            let class = face_class(m, f, &t.layer, p.lambda);
            self.face_tension.push(p.face_tension(class));
            let fc = m.face_cells(f);
            let mut cells = [NONE; 2];
            let mut signs = [0.0; 2];
            for (k, &(c, s)) in fc.iter().take(2).enumerate() {
                cells[k] = c.0;
                signs[k] = s.f();
            }
            self.face_cells.push(cells);
            self.face_signs.push(signs);
        }
        let nc_cap = m.cell_capacity();
        self.cell_ptr.clear();
        self.cell_face.clear();
        self.cell_sign.clear();
        self.cell_ref.clear();
        self.cell_ptr.push(0);
        for slot in 0..nc_cap {
            let c = crate::mesh::CellId::from_idx(slot);
            if m.cell_alive(c) {
                let faces = m.cell_faces(c);
                for &(f, s) in faces {
                    self.cell_face.push(dense[f.idx()]);
                    self.cell_sign.push(s.f());
                }
                self.cell_ref.push(m.face_vertices(faces[0].0)[0].0);
            } else {
                self.cell_ref.push(NONE);
            }
            self.cell_ptr.push(self.cell_face.len() as u32);
        }
        let nv_cap = m.vertex_capacity();
        let mut count = vec![0u32; nv_cap + 1];
        for &v in &self.corner_vertex {
            count[v as usize + 1] += 1;
        }
        for i in 0..nv_cap {
            count[i + 1] += count[i];
        }
        self.vert_ptr.clear();
        self.vert_ptr.extend_from_slice(&count);
        self.vert_corner.clear();
        self.vert_corner.resize(self.corner_vertex.len(), 0);
        let mut fill = count.clone();
        for (slot, &v) in self.corner_vertex.iter().enumerate() {
            let at = &mut fill[v as usize];
            self.vert_corner[*at as usize] = slot as u32;
            *at += 1;
        }
        self.vert_edge_ptr.clear();
        self.vert_edge.clear();
        self.live_vertices.clear();
        self.vert_edge_ptr.push(0);
        for slot in 0..nv_cap {
            let v = crate::mesh::VertexId::from_idx(slot);
            if m.vertex_alive(v) {
                self.live_vertices.push(slot as u32);
                let mut es: Vec<(u32, u32)> = m
                    .vertex_edges(v)
                    .iter()
                    .map(|&e| (m.edge(e).other(v).unwrap().0, e.0))
                    .collect();
                es.sort_unstable_by_key(|x| x.1);
                self.vert_edge.extend(es);
            }
            self.vert_edge_ptr.push(self.vert_edge.len() as u32);
        }
        self.edge_list.clear();
        for e in m.edges() {
            let ed = m.edge(e);
            self.edge_list.push((e.0, ed.tail.0, ed.head.0));
        }
        let nf = self.face_tension.len();
        let ncorner = self.corner_vertex.len();
        self.centre.resize(nf, Vec3::zeros());
        self.vec_area.resize(nf, Vec3::zeros());
        self.area.resize(nf, 0.0);
        self.face_pressure.resize(nf, 0.0);
        self.grad_area.resize(ncorner, Vec3::zeros());
        self.grad_vol.resize(ncorner, Vec3::zeros());
        self.volume.resize(nc_cap, 0.0);
        self.pressure.resize(nc_cap, 0.0);
    }

    /// Volumes of the cells (by slot) from the last evaluation.
    pub fn cell_volumes(&self) -> &[f64] {
        &self.volume
    }

    /// Face areas (dense over live faces, in `mesh.faces()` order) from the last evaluation.
    pub fn face_areas(&self) -> &[f64] {
        &self.area
    }

    /// Energy and forces `F = −∇W` (written into `forces`, by vertex slot).
    /// Call [`Mechanics::prepare`] first.
    pub fn forces(&mut self, t: &Tissue, p: &EnergyParams, forces: &mut [Vec3]) -> EnergyTerms {
        let terms = self.geometry_pass(t, p, true);
        self.vertex_pass(t, forces);
        terms
    }

    /// Energy only (volumes and areas are updated too).
    pub fn energy(&mut self, t: &Tissue, p: &EnergyParams) -> EnergyTerms {
        self.geometry_pass(t, p, false)
    }

    fn geometry_pass(&mut self, t: &Tissue, p: &EnergyParams, grads: bool) -> EnergyTerms {
        let pos = t.mesh.positions();
        let origin = {
            let mut s = Vec3::zeros();
            for &v in &self.live_vertices {
                s += pos[v as usize];
            }
            s / self.live_vertices.len().max(1) as f64
        };
        let par = self.parallel && self.face_tension.len() >= PAR_MIN_FACES;
        // Pass 1: faces.
        {
            let nf = self.face_tension.len();
            let mut jobs = Vec::with_capacity(nf / FACE_CHUNK + 1);
            let (mut c_rest, mut a_rest, mut ar_rest) =
                (&mut self.centre[..], &mut self.vec_area[..], &mut self.area[..]);
            let (mut ga_rest, mut gv_rest) = (&mut self.grad_area[..], &mut self.grad_vol[..]);
            let mut f0 = 0;
            while f0 < nf {
                let f1 = (f0 + FACE_CHUNK).min(nf);
                let (c, cr) = c_rest.split_at_mut(f1 - f0);
                let (a, arr) = a_rest.split_at_mut(f1 - f0);
                let (ar, arr2) = ar_rest.split_at_mut(f1 - f0);
                let ns = (self.face_ptr[f1] - self.face_ptr[f0]) as usize;
                let (ga, gar) = ga_rest.split_at_mut(ns);
                let (gv, gvr) = gv_rest.split_at_mut(ns);
                jobs.push(FaceJob {
                    f0,
                    centre: c,
                    vec_area: a,
                    area: ar,
                    grad_area: ga,
                    grad_vol: gv,
                });
                c_rest = cr;
                a_rest = arr;
                ar_rest = arr2;
                ga_rest = gar;
                gv_rest = gvr;
                f0 = f1;
            }
            let ctx = FaceCtx {
                face_ptr: &self.face_ptr,
                corner_vertex: &self.corner_vertex,
                pos,
                origin,
                grads,
            };
            if par {
                jobs.par_iter_mut().for_each(|j| j.run(&ctx));
            } else {
                jobs.iter_mut().for_each(|j| j.run(&ctx));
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
                ctx.run(ch * CELL_CHUNK, vol, pr)
            };
            let vol = &mut self.volume[..];
            let pr = &mut self.pressure[..];
            if par {
                vol.par_chunks_mut(CELL_CHUNK)
                    .zip(pr.par_chunks_mut(CELL_CHUNK))
                    .enumerate()
                    .for_each(run);
            } else {
                vol.chunks_mut(CELL_CHUNK)
                    .zip(pr.chunks_mut(CELL_CHUNK))
                    .enumerate()
                    .for_each(run);
            }
        }
        // Face pressure coefficients b_f and the energy terms (fixed-order sums).
        let mut area_e = 0.0;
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
            area_e += self.face_tension[i] * self.area[i];
        }
        let mut vol_e = 0.0;
        for slot in 0..self.cell_ref.len() {
            if self.cell_ref[slot] != NONE {
                let d = self.volume[slot] - t.target_volume[slot];
                vol_e += p.kappa_v * d * d;
            }
        }
        let mut line_e = 0.0;
        for &(e, a, b) in &self.edge_list {
            line_e += t.edge_tension[e as usize] * (pos[b as usize] - pos[a as usize]).norm();
        }
        EnergyTerms {
            area: area_e,
            volume: vol_e,
            line: line_e,
        }
    }

    fn vertex_pass(&mut self, t: &Tissue, forces: &mut [Vec3]) {
        let pos = t.mesh.positions();
        let ctx = VertexCtx {
            vert_ptr: &self.vert_ptr,
            vert_corner: &self.vert_corner,
            corner_face: &self.corner_face,
            vert_edge_ptr: &self.vert_edge_ptr,
            vert_edge: &self.vert_edge,
            grad_area: &self.grad_area,
            grad_vol: &self.grad_vol,
            face_tension: &self.face_tension,
            face_pressure: &self.face_pressure,
            edge_tension: &t.edge_tension,
            pos,
        };
        let n = forces.len().min(self.vert_ptr.len() - 1);
        let forces = &mut forces[..n];
        let par = self.parallel && self.face_tension.len() >= PAR_MIN_FACES;
        let run = |(ch, out): (usize, &mut [Vec3])| ctx.run(ch * VERTEX_CHUNK, out);
        if par {
            forces.par_chunks_mut(VERTEX_CHUNK).enumerate().for_each(run);
        } else {
            forces.chunks_mut(VERTEX_CHUNK).enumerate().for_each(run);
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

struct FaceCtx<'a> {
    face_ptr: &'a [u32],
    corner_vertex: &'a [u32],
    pos: &'a [Vec3],
    origin: Vec3,
    grads: bool,
}

struct FaceJob<'a> {
    f0: usize,
    centre: &'a mut [Vec3],
    vec_area: &'a mut [Vec3],
    area: &'a mut [f64],
    grad_area: &'a mut [Vec3],
    grad_vol: &'a mut [Vec3],
}

impl FaceJob<'_> {
    fn run(&mut self, ctx: &FaceCtx) {
        let s_base = ctx.face_ptr[self.f0] as usize;
        for i in 0..self.centre.len() {
            let f = self.f0 + i;
            let s0 = ctx.face_ptr[f] as usize;
            let s1 = ctx.face_ptr[f + 1] as usize;
            let corners = &ctx.corner_vertex[s0..s1];
            let n = corners.len();
            let mut c = Vec3::zeros();
            for &v in corners {
                c += ctx.pos[v as usize];
            }
            let inv_n = 1.0 / n as f64;
            c *= inv_n;
            let mut area = 0.0;
            let mut vec = Vec3::zeros();
            let mut gc = Vec3::zeros();
            let ga = &mut self.grad_area[s0 - s_base..s1 - s_base];
            if ctx.grads {
                for g in ga.iter_mut() {
                    *g = Vec3::zeros();
                }
            }
            let mut a = ctx.pos[corners[0] as usize] - c;
            for k in 0..n {
                let kn = if k + 1 == n { 0 } else { k + 1 };
                let b = ctx.pos[corners[kn] as usize] - c;
                let t = 0.5 * a.cross(&b);
                let tn = t.norm();
                area += tn;
                vec += t;
                if ctx.grads && tn > 0.0 {
                    let nh = t / tn;
                    ga[k] += 0.5 * b.cross(&nh);
                    ga[kn] += 0.5 * nh.cross(&a);
                    gc += 0.5 * nh.cross(&(b - a));
                }
                a = b;
            }
            self.centre[i] = c;
            self.vec_area[i] = vec;
            self.area[i] = area;
            if ctx.grads {
                let gc = gc * inv_n;
                for g in ga.iter_mut() {
                    *g += gc;
                }
                let gv = &mut self.grad_vol[s0 - s_base..s1 - s_base];
                let co = c - ctx.origin;
                let base = vec * (inv_n / 3.0);
                for j in 0..n {
                    let jp = if j + 1 == n { 0 } else { j + 1 };
                    let jm = if j == 0 { n - 1 } else { j - 1 };
                    let d = ctx.pos[corners[jp] as usize] - ctx.pos[corners[jm] as usize];
                    gv[j] = base + d.cross(&co) * (1.0 / 6.0);
                }
            }
        }
    }
}

struct CellCtx<'a> {
    cell_ptr: &'a [u32],
    cell_face: &'a [u32],
    cell_sign: &'a [f64],
    cell_ref: &'a [u32],
    centre: &'a [Vec3],
    vec_area: &'a [Vec3],
    pos: &'a [Vec3],
    target: &'a [f64],
    kappa: f64,
}

impl CellCtx<'_> {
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
                v += self.cell_sign[k] * (self.centre[f] - o).dot(&self.vec_area[f]);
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
    corner_face: &'a [u32],
    vert_edge_ptr: &'a [u32],
    vert_edge: &'a [(u32, u32)],
    grad_area: &'a [Vec3],
    grad_vol: &'a [Vec3],
    face_tension: &'a [f64],
    face_pressure: &'a [f64],
    edge_tension: &'a [f64],
    pos: &'a [Vec3],
}

impl VertexCtx<'_> {
    fn run(&self, v0: usize, out: &mut [Vec3]) {
        for (i, o) in out.iter_mut().enumerate() {
            let v = v0 + i;
            let mut g = Vec3::zeros();
            for k in self.vert_ptr[v] as usize..self.vert_ptr[v + 1] as usize {
                let s = self.vert_corner[k] as usize;
                let f = self.corner_face[s] as usize;
                g += self.face_tension[f] * self.grad_area[s] + self.face_pressure[f] * self.grad_vol[s];
            }
            let r = self.pos[v];
            for k in self.vert_edge_ptr[v] as usize..self.vert_edge_ptr[v + 1] as usize {
                let (w, e) = self.vert_edge[k];
                let d = r - self.pos[w as usize];
                let l = d.norm();
                if l > 0.0 {
                    g += d * (self.edge_tension[e as usize] / l);
                }
            }
            *o = -g;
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
            for d in 0..3 {
                let x0 = tt.mesh.positions()[v.idx()][d];
                tt.mesh.positions_mut()[v.idx()][d] = x0 + h;
                let ep = mech.energy(&tt, p).total();
                tt.mesh.positions_mut()[v.idx()][d] = x0 - h;
                let em = mech.energy(&tt, p).total();
                tt.mesh.positions_mut()[v.idx()][d] = x0;
                let fd = -(ep - em) / (2.0 * h);
                worst = worst.max((fd - f[v.idx()][d]).abs());
                scale = scale.max(f[v.idx()][d].abs());
            }
        }
        worst / scale.max(1e-300)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry;
    use rand::{RngExt, SeedableRng};

    fn aggregate() -> Tissue {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/aggregate50.vt3d");
        Tissue::new(crate::io::vt3d::read(std::path::Path::new(path)).unwrap(), 1.0)
    }

    fn perturb(t: &mut Tissue, amp: f64, seed: u64) {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        for v in t.mesh.vertices().collect::<Vec<_>>() {
            let d = Vec3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
            t.mesh.positions_mut()[v.idx()] += amp * d;
        }
        for x in t.target_volume.iter_mut() {
            *x = 1.0 + rng.random::<f64>();
        }
        for x in t.edge_tension.iter_mut() {
            *x = 0.5 + rng.random::<f64>();
        }
    }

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
        for (i, f) in t.mesh.faces().enumerate() {
            let a = geometry::face_area(&t.mesh, f);
            assert!((m.face_areas()[i] - a).abs() < 1e-13);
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
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let eb = pool.install(|| b.forces(&t, &p, &mut fb));
        assert_eq!(ea, eb);
        assert_eq!(fa, fb);
    }
}
