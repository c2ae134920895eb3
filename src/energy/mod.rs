//! The energy of the tissue and its forces (docs/model.md §2).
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
//! As faer splits a factorization into a symbolic and a numeric part,
//! [`Mechanics`] holds two parts: the flattened topology (`topology.rs`:
//! index arrays and face tensions, rebuilt by [`Mechanics::prepare`] only
//! when the topology, the face classes or the parameters changed) and the
//! buffers of one evaluation (positions, areas, volumes, gradients, the
//! chunks' partial sums), sized from the topology and refilled by every
//! evaluation, which therefore allocates nothing. The faces are dealt
//! into *lane groups* of four faces with the same vertex count (by count,
//! then slot, at a full layout; after a rewrite only the faces it changed
//! move, into holes or new groups: `topology.rs`), which the kernel
//! handles side by side in the four lanes of a SIMD register (structure of
//! arrays: one register each for x, y and z of four points, so a cross product
//! is six multiplications and three subtractions with no shuffles, and every
//! inner loop runs the same number of times for the four faces). Each
//! evaluation runs five passes:
//!
//! 1. per lane group: centres, vector areas and each face's volume share
//!    `(c − o)·a_f`;
//! 2. per cell: volume (sum of its faces' shares, in lane order; on one
//!    thread pass 1 adds each share into its cells' sums as it goes) and
//!    pressure;
//! 3. per row of four edges: length and pull `γ_e (r_head − r_tail)/L_e`;
//! 4. per lane group: areas and, for forces, each corner's gradient of the
//!    area and volume terms, the face's shared part included
//!    (`corner_group`);
//! 5. per vertex: its force, the sum of its edges' pulls (by edge slot) and
//!    then of its corners' gradients (by corner row and lane).
//!
//! On one thread passes 3 and 4 add each pull and each corner's gradient
//! into its vertex's sum as soon as it is computed (`Out::Scatter`: the sums,
//! a padded 3-vector per vertex, stay in the cache, and the 2–3 MB of rows a
//! gather would write and read again at 2000 cells are never made), so pass 5
//! only negates them. Threads cannot share those sums: on many threads passes
//! 3 and 4 store the pulls and gradients in rows (`Out::Rows`) and pass 5
//! gathers them vertex by vertex, in the order in which the one-thread passes
//! meet them, so both give the same bits (tested). That order follows the
//! rows, so a moved face layout (`topology.rs`) may change the forces' last
//! bits; a full layout at every checkpoint keeps a resumed run bitwise equal
//! to an uninterrupted one.
//!
//! Passes work on fixed chunks, and each energy term is the sum of its chunks'
//! parts in chunk order, so the result is bitwise the same for any number of
//! threads. On the parallel path rayon hands out the chunks themselves
//! (`chunks.rs` cuts the face passes' unequal chunks), with no list of jobs.
//!
//! The kernel is compiled three times, for plain arrays and for AVX2 and
//! AVX-512 registers, and runs the best copy the CPU has (`v4::simd_fn!`).
//! It uses only `+ − × ÷ √` and comparisons, lane by lane, so all copies give
//! the same bits (tested); [`limit_kernel`] caps the copy used.

mod chunks;
pub mod hessian;
mod topology;
pub(crate) mod v4;

pub use v4::{limit_kernel, simd_level, SimdLevel};
use v4::{simd_fn, Lanes, L4, P4, Q4, V4};

use chunks::{ChunksAt, ParChunksAt};
use topology::{Group, Topology, VertexSlots, CHUNK, EDGE, GROUP_CHUNK, NONE, TAIL};

use crate::mesh::Vec3;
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
    /// The energy `W`, the sum of the three terms (`Γ0 ℓ²`).
    pub fn total(&self) -> f64 {
        self.area + self.volume + self.line
    }
}

/// Below this many faces the passes run on the calling thread.
const PAR_MIN_FACES: usize = 4096;

/// Energy and force evaluations of a tissue: its flattened topology
/// (`Topology`, the symbolic part, rebuilt by [`Mechanics::prepare`] only
/// when the mesh's topology, the face classes or the tension parameters
/// changed) and the buffers of one evaluation (`Buffers`, the numeric part,
/// sized from the topology and refilled by every evaluation). Once prepared,
/// an evaluation allocates nothing, on one thread or on many.
#[derive(Clone, Debug, Default)]
pub struct Mechanics {
    pub(crate) topo: Topology,
    pub(crate) buf: Buffers,
    /// Evaluate with the rayon pool of the caller (`true`) or on one thread.
    pub parallel: bool,
    /// Gather the forces from stored rows (the parallel path's way) even on
    /// one thread: the same bits, for the tests.
    pub(crate) gather_forces: bool,
}

/// What passes 3 and 4 make of each edge's pull and each corner's gradient.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Out {
    /// Nothing (energy only).
    Energy,
    /// Added into its vertex's entry of `Buffers::acc` at once (one thread).
    Scatter,
    /// Stored in its row, for pass 5 to gather by vertex (many threads).
    Rows,
}

/// `Out` as a const parameter of the kernel's inner loops.
const ENERGY: u8 = 0;
const SCATTER: u8 = 1;
const ROWS: u8 = 2;

/// The per-evaluation results and scratch, as padded 3-vectors ([`V4`]),
/// sized for one [`Topology`] by [`Buffers::fit`].
#[derive(Clone, Debug, Default)]
pub(crate) struct Buffers {
    /// The vertex positions (by slot), copied at the start of an evaluation.
    pub(crate) pos: Vec<V4>,
    /// The live vertices' mean at the last evaluation (volume origin).
    pub(crate) origin: V4,
    area: Vec<f64>,
    /// Per face: `(c − o)·a_f` (three times its signed volume share).
    face_vol: Vec<f64>,
    /// Per group: its faces' centres and vector areas, lane by lane.
    group_centre: Vec<P4>,
    group_vec_area: Vec<P4>,
    /// Per corner row: the gradient of `W − Σ γ_e L_e` with respect to the
    /// corner's vertex, from the corner's face, lane by lane (`Out::Rows`
    /// only; empty until then).
    grad: Vec<P4>,
    /// Per vertex slot (and the pad vertex): the gradient of `W`, summed as
    /// passes 3 and 4 go (`Out::Scatter`).
    acc: Vec<V4>,
    /// One lane group's corner rows while pass 4 adds them up
    /// (`Out::Scatter`; as many as the largest face has corners).
    group_rows: Vec<P4>,
    pub(crate) volume: Vec<f64>,
    /// Per cell slot (and the exterior after the last): three times its
    /// volume, summed by pass 1 on one thread.
    cell_sum: Vec<f64>,
    pub(crate) pressure: Vec<f64>,
    /// Per edge row: `γ_e (r_head − r_tail) / L_e`, lane by lane
    /// (`Out::Rows` only).
    edge_pull: Vec<P4>,
    edge_len: Vec<f64>,
    /// The threshold of [`Mechanics::find_short_edges`] (NaN: none), and the
    /// one the edges in `short` (dense, ascending) were found below at the
    /// last evaluation (NaN: none were looked for).
    short_below: f64,
    short_found: f64,
    short: Vec<u32>,
    /// Per chunk of a pass: its part of a sum (the origin, the volume, line
    /// and area terms), added in chunk order afterwards.
    origin_parts: Vec<V4>,
    cell_parts: Vec<f64>,
    edge_parts: Vec<f64>,
    corner_parts: Vec<f64>,
}

impl Buffers {
    /// Size the buffers for `topo` (zero rows included: the padded vertex
    /// slots read a zero corner row and a zero edge row; the exterior's
    /// pressure slot, after the last cell, holds 0).
    fn fit(&mut self, topo: &Topology) {
        let nf = topo.n_faces();
        let (ngroup, _) = topo.n_groups_rows();
        let ncell = topo.cell_ref.len();
        // With the pad vertex of the holes (at zero) after the last slot.
        let pad = topo.pad() as usize;
        self.pos.resize(pad + 1, V4::ZERO);
        self.pos[pad] = V4::ZERO;
        self.area.resize(nf, 0.0);
        self.face_vol.resize(nf, 0.0);
        self.group_centre.resize(ngroup, P4::ZERO);
        self.group_vec_area.resize(ngroup, P4::ZERO);
        self.acc.resize(pad + 1, V4::ZERO);
        let widest = topo.groups.iter().map(|g| g.n as usize).max().unwrap_or(0);
        self.group_rows.resize(widest, P4::ZERO);
        if !self.grad.is_empty() {
            self.fit_rows(topo);
        }
        self.volume.resize(ncell, 0.0);
        self.pressure.clear();
        self.pressure.resize(topo.exterior() as usize + 1, 0.0);
        self.cell_sum.resize(topo.exterior() as usize + 1, 0.0);
        let rows = topo.edge_rows.len();
        self.edge_len.resize(4 * rows, 0.0);
        self.origin_parts
            .resize(topo.live_vertices.len().div_ceil(CHUNK), V4::ZERO);
        self.cell_parts.resize(ncell.div_ceil(CHUNK), 0.0);
        self.edge_parts
            .resize(topo.edge_rows.len().div_ceil(CHUNK / 4), 0.0);
        self.corner_parts
            .resize(topo.group_chunks.len().saturating_sub(1), 0.0);
    }

    /// Size the rows of `Out::Rows` for `topo`: the zero corner row first,
    /// the zero edge row after the last (the padded vertex slots read them).
    fn fit_rows(&mut self, topo: &Topology) {
        let (_, nrow) = topo.n_groups_rows();
        self.grad.resize(nrow, P4::ZERO);
        self.grad[0] = P4::ZERO;
        let rows = topo.edge_rows.len();
        self.edge_pull.resize(rows + 1, P4::ZERO);
        self.edge_pull[rows] = P4::ZERO;
    }
}

impl Mechanics {
    /// An evaluator with nothing laid out yet: call [`Mechanics::prepare`]
    /// before evaluating.
    pub fn new() -> Self {
        Self::default()
    }

    /// Flatten the topology and face tensions if the mesh, the face classes
    /// (their [`Tissue::layer_version`]) or the parameters changed, and size
    /// the evaluation buffers for them.
    ///
    /// # Panics
    /// If the tissue's faces were never classified
    /// ([`crate::biology::update_layers`]).
    pub fn prepare(&mut self, t: &Tissue, p: &EnergyParams) {
        assert!(
            t.face_class.len() >= t.mesh.face_capacity(),
            "face classes missing: call biology::update_layers after a topological change"
        );
        if self.topo.is_for(t, p) {
            return;
        }
        self.topo.build(t, p);
        self.buf.fit(&self.topo);
    }

    /// The forces at the current positions into the second buffers `buf`
    /// (sized here), on one thread, with the topology prepared for `t`
    /// ([`Mechanics::prepare`]); the evaluation held here stays as it was.
    /// (The semi-implicit step's evaluation at the end of a trial: the
    /// topology is the step's, so nothing is flattened or copied.)
    pub(crate) fn forces_into(
        &mut self,
        t: &Tissue,
        p: &EnergyParams,
        forces: &mut [Vec3],
        buf: &mut Buffers,
    ) -> EnergyTerms {
        debug_assert!(self.topo.is_for(t, p));
        std::mem::swap(&mut self.buf, buf);
        self.buf.fit(&self.topo);
        let parallel = std::mem::replace(&mut self.parallel, false);
        let gather = std::mem::replace(&mut self.gather_forces, false);
        let terms = self.forces(t, p, forces);
        self.parallel = parallel;
        self.gather_forces = gather;
        std::mem::swap(&mut self.buf, buf);
        terms
    }

    /// Make the next [`Mechanics::prepare`] read the whole mesh and lay the
    /// topology out again, as a fresh `Mechanics` would (the run loop does
    /// it at every checkpoint, so that a resumed run adds its area term in
    /// the same order and its forces add their corners in the same order).
    pub fn forget_layout(&mut self) {
        self.topo.forget();
    }

    /// Volumes of the cells (by slot) from the last evaluation.
    pub fn cell_volumes(&self) -> &[f64] {
        &self.buf.volume
    }

    /// The length of edge `e` at the last evaluation, if the slot held the
    /// same edge (same ends) then.
    pub fn last_edge_length(&self, m: &crate::mesh::Mesh, e: crate::mesh::EdgeId) -> Option<f64> {
        let &(slot, a, b) = self.topo.edge_list.get(e.idx())?;
        if slot != e.0 || !m.edge_alive(e) {
            return None;
        }
        let ed = m.edge(e);
        (ed.tail.0 == a && ed.head.0 == b).then(|| self.buf.edge_len[e.idx()])
    }

    /// The area of face `f` at the last evaluation, if the slot held a face
    /// with the same vertex loop then.
    pub fn last_face_area(&self, m: &crate::mesh::Mesh, f: crate::mesh::FaceId) -> Option<f64> {
        let topo = &self.topo;
        let d = *topo.face_dense.get(f.idx())? as usize;
        if d == NONE as usize || !m.face_alive(f) {
            return None;
        }
        let corners = topo.face_corners(d);
        let same = corners.len() == m.face_vertices(f).len()
            && corners
                .iter()
                .zip(m.face_vertices(f))
                .all(|(a, b)| *a == b.0);
        same.then(|| self.buf.area[d])
    }

    /// The number of vertices of face `f` in the flattened topology, if it
    /// was flattened from the mesh `m` as it is (no topological change since).
    pub fn face_len(&self, m: &crate::mesh::Mesh, f: crate::mesh::FaceId) -> Option<usize> {
        let (lineage, version, ..) = self.topo.key?;
        if (lineage, version) != (m.lineage(), m.topology_version()) {
            return None;
        }
        let d = *self.topo.face_dense.get(f.idx())?;
        (d != NONE).then(|| self.topo.groups[d as usize / 4].n as usize)
    }

    /// Have the one-thread evaluations list the edges shorter than `below`
    /// as they measure them, for [`Mechanics::edges_shorter_than`] with
    /// the same threshold (a cache: the same answer either way).
    pub fn find_short_edges(&mut self, below: f64) {
        self.buf.short_below = below;
    }

    /// The edges shorter than `below` at the last evaluation, in ascending slot order.
    pub fn edges_shorter_than(&self, below: f64, out: &mut Vec<crate::mesh::EdgeId>) {
        out.clear();
        let (len, list) = (&self.buf.edge_len, &self.topo.edge_list);
        if below == self.buf.short_found {
            for &e in &self.buf.short {
                match list.get(e as usize) {
                    Some(&(e, ..)) if e != NONE => out.push(crate::mesh::EdgeId(e)),
                    _ => {}
                }
            }
            return;
        }
        let n = len.len().min(list.len());
        // Four at a time, one branch for the four (nearly every edge is long).
        for (i, four) in len[..n].chunks(4).enumerate() {
            if four.iter().fold(false, |a, &l| a | (l < below)) {
                for (&l, &(e, ..)) in four.iter().zip(&list[4 * i..]) {
                    if l < below && e != NONE {
                        out.push(crate::mesh::EdgeId(e));
                    }
                }
            }
        }
    }

    /// Energy and forces `F = −∇W` (written into `forces`, by vertex slot;
    /// dead slots get zero). Call [`Mechanics::prepare`] first.
    pub fn forces(&mut self, t: &Tissue, p: &EnergyParams, forces: &mut [Vec3]) -> EnergyTerms {
        let out = if self.par() || self.gather_forces {
            self.buf.fit_rows(&self.topo);
            Out::Rows
        } else {
            Out::Scatter
        };
        let terms = self.evaluate(t, p, out);
        self.vertex_pass(forces, out);
        terms
    }

    /// Energy only (volumes and areas are updated too).
    pub fn energy(&mut self, t: &Tissue, p: &EnergyParams) -> EnergyTerms {
        self.evaluate(t, p, Out::Energy)
    }

    fn par(&self) -> bool {
        self.parallel && self.topo.n_faces() >= PAR_MIN_FACES
    }

    fn evaluate(&mut self, t: &Tissue, p: &EnergyParams, out: Out) -> EnergyTerms {
        let par = self.par();
        debug_assert!(!(par && out == Out::Scatter));
        self.buf.short_found = f64::NAN;
        let topo = &self.topo;
        let buf = &mut self.buf;
        // The positions copied into the padded buffer, and the origin: the
        // live vertices' mean, as the sum of fixed chunks' sums in order.
        let origin = {
            let src = t.mesh.positions();
            // (The buffer runs on past the last slot, to the pad vertex.)
            let copy = |(ch, dst): (usize, &mut [V4])| {
                copy_positions(&src[(ch * CHUNK).min(src.len())..], dst)
            };
            if out == Out::Scatter {
                buf.acc.fill(V4::ZERO);
            }
            let sum = |(live, part): (&[u32], &mut V4)| *part = live_sum(src, live);
            let live = &topo.live_vertices;
            if par {
                buf.pos.par_chunks_mut(CHUNK).enumerate().for_each(copy);
                live.par_chunks(CHUNK)
                    .zip(buf.origin_parts.par_iter_mut())
                    .for_each(sum);
            } else {
                buf.pos.chunks_mut(CHUNK).enumerate().for_each(copy);
                live.chunks(CHUNK)
                    .zip(buf.origin_parts.iter_mut())
                    .for_each(sum);
            }
            let mut o = V4::ZERO;
            for &part in &buf.origin_parts {
                o += part;
            }
            o * (1.0 / live.len().max(1) as f64)
        };
        buf.origin = origin;
        let pos = &buf.pos[..];
        let faces = FaceCtx {
            groups: &topo.groups,
            lane_ring: &topo.lane_ring,
            pos,
            origin,
            tension: &topo.face_tension,
        };
        let chunks = &topo.group_chunks;
        let face_bounds = &topo.chunk_faces;
        let row_bounds = &topo.chunk_rows;
        // Pass 1: face centres, vector areas and volume shares (on one
        // thread added into the cells' sums at once, in lane order; on many
        // stored, for pass 2 to gather in the same order).
        let sum_cells = !par && !self.gather_forces;
        {
            let (fv, gc, ga) = (
                &mut buf.face_vol[..],
                &mut buf.group_centre[..],
                &mut buf.group_vec_area[..],
            );
            if par {
                let run = |(ch, ((fv, gc), ga)): GeometryJob<'_>| {
                    let mut out = GeometryOut {
                        g0: chunks[ch],
                        face_vol: fv,
                        group_centre: gc,
                        group_vec_area: ga,
                        cells: None,
                    };
                    geometry_chunk(&faces, &mut out)
                };
                ParChunksAt::new(fv, face_bounds)
                    .zip(gc.par_chunks_mut(GROUP_CHUNK))
                    .zip(ga.par_chunks_mut(GROUP_CHUNK))
                    .enumerate()
                    .for_each(run);
            } else {
                let mut sum = sum_cells.then(|| {
                    buf.cell_sum.fill(0.0);
                    &mut buf.cell_sum[..]
                });
                let chunks_at = ChunksAt::new(fv, face_bounds)
                    .zip(gc.chunks_mut(GROUP_CHUNK))
                    .zip(ga.chunks_mut(GROUP_CHUNK))
                    .enumerate();
                for (ch, ((fv, gc), ga)) in chunks_at {
                    let mut out = GeometryOut {
                        g0: chunks[ch],
                        face_vol: fv,
                        group_centre: gc,
                        group_vec_area: ga,
                        cells: sum.as_deref_mut().map(|sum| CellSums {
                            face_cells: &topo.face_cells,
                            face_signs: &topo.face_signs,
                            sum,
                        }),
                    };
                    geometry_chunk(&faces, &mut out)
                }
            }
        }
        // Each pass below writes its chunks' parts of an energy term, summed
        // in chunk order.
        // Pass 2: cells.
        let vol_e = {
            let ctx = CellCtx {
                cell_span: &topo.cell_span,
                cell_face: &topo.cell_face,
                cell_sign: &topo.cell_sign,
                cell_ref: &topo.cell_ref,
                face_vol: &buf.face_vol,
                summed: sum_cells.then_some(&buf.cell_sum[..]),
                target: &t.target_volume,
                kappa: p.kappa_v,
            };
            let ncell = buf.volume.len();
            chunked_sum(
                par,
                (&mut buf.volume[..], CHUNK),
                (&mut buf.pressure[..ncell], CHUNK),
                &mut buf.cell_parts,
                |ch, vol, pr| cell_chunk(&ctx, ch * CHUNK, vol, pr),
            )
        };
        // Pass 3: edges.
        let line_e = {
            let rows = &topo.edge_rows;
            let tension = &t.edge_tension;
            let chunk_rows =
                |ch: usize| &rows[ch * CHUNK / 4..((ch + 1) * CHUNK / 4).min(rows.len())];
            match out {
                Out::Rows => chunked_sum(
                    par,
                    (&mut buf.edge_pull[..rows.len()], CHUNK / 4),
                    (&mut buf.edge_len[..], CHUNK),
                    &mut buf.edge_parts,
                    |ch, pull, len| {
                        let r = chunk_rows(ch);
                        edge_chunk(r, tension, pos, len, EdgeOut::Rows(pull))
                    },
                ),
                // One thread adds each pull into its ends at once.
                Out::Scatter => {
                    let acc = &mut buf.acc[..];
                    let chunks = buf.edge_len.chunks_mut(CHUNK);
                    buf.short.clear();
                    buf.short_found = buf.short_below;
                    for (ch, (len, part)) in chunks.zip(&mut buf.edge_parts).enumerate() {
                        let r = chunk_rows(ch);
                        let short = ShortEdges {
                            below: buf.short_below,
                            first: (ch * CHUNK) as u32,
                            list: &mut buf.short,
                        };
                        *part =
                            edge_chunk(r, tension, pos, len, EdgeOut::Scatter(&mut *acc, short));
                    }
                    in_order_sum(&buf.edge_parts)
                }
                Out::Energy => {
                    let run = |((ch, len), part): ((usize, &mut [f64]), &mut f64)| {
                        *part = edge_chunk(chunk_rows(ch), tension, pos, len, EdgeOut::Energy)
                    };
                    let (len, parts) = (&mut buf.edge_len[..], &mut buf.edge_parts[..]);
                    if par {
                        len.par_chunks_mut(CHUNK)
                            .enumerate()
                            .zip(parts.par_iter_mut())
                            .for_each(run);
                    } else {
                        len.chunks_mut(CHUNK).enumerate().zip(parts).for_each(run);
                    }
                    in_order_sum(&buf.edge_parts)
                }
            }
        };
        // Pass 4: face areas and (with `grads`) every corner's gradient.
        let area_e = {
            let ctx = CornerCtx {
                faces: &faces,
                group_centre: &buf.group_centre,
                group_vec_area: &buf.group_vec_area,
                face_cells: &topo.face_cells,
                face_signs: &topo.face_signs,
                pressure: &buf.pressure,
            };
            let (area, parts) = (&mut buf.area[..], &mut buf.corner_parts[..]);
            match out {
                Out::Rows => {
                    let run = |((ch, (grad, area)), part): SumJob<'_, P4, f64>| {
                        *part = corner_chunk(&ctx, chunks[ch], area, CornerOut::Rows(grad))
                    };
                    // (Without the zero row, the first.)
                    let grad = &mut buf.grad[1..];
                    if par {
                        ParChunksAt::new(grad, row_bounds)
                            .zip(ParChunksAt::new(area, face_bounds))
                            .enumerate()
                            .zip(parts.par_iter_mut())
                            .for_each(run);
                    } else {
                        ChunksAt::new(grad, row_bounds)
                            .zip(ChunksAt::new(area, face_bounds))
                            .enumerate()
                            .zip(parts.iter_mut())
                            .for_each(run);
                    }
                }
                // One thread adds each corner's gradient into its vertex at once.
                Out::Scatter => {
                    let (acc, rows) = (&mut buf.acc[..], &mut buf.group_rows[..]);
                    let chunks_at = ChunksAt::new(area, face_bounds).enumerate().zip(parts);
                    for ((ch, area), part) in chunks_at {
                        let out = CornerOut::Scatter {
                            acc: &mut *acc,
                            rows: &mut *rows,
                        };
                        *part = corner_chunk(&ctx, chunks[ch], area, out);
                    }
                }
                Out::Energy => {
                    let run = |((ch, area), part): ((usize, &mut [f64]), &mut f64)| {
                        *part = corner_chunk(&ctx, chunks[ch], area, CornerOut::Energy)
                    };
                    if par {
                        ParChunksAt::new(area, face_bounds)
                            .enumerate()
                            .zip(parts.par_iter_mut())
                            .for_each(run);
                    } else {
                        ChunksAt::new(area, face_bounds)
                            .enumerate()
                            .zip(parts.iter_mut())
                            .for_each(run);
                    }
                }
            }
            in_order_sum(&buf.corner_parts)
        };
        EnergyTerms {
            area: area_e,
            volume: vol_e,
            line: line_e,
        }
    }

    /// Pass 5: the forces, from the sums of passes 3 and 4 (`Out::Scatter`)
    /// or gathered from their rows (`Out::Rows`).
    fn vertex_pass(&mut self, forces: &mut [Vec3], out: Out) {
        if out == Out::Scatter {
            let acc = &self.buf.acc;
            let n = forces.len().min(self.topo.vert_slots.len());
            for (f, a) in forces[..n].iter_mut().zip(acc) {
                *f = Vec3::new(-a.0[0], -a.0[1], -a.0[2]);
            }
            for f in forces[n..].iter_mut() {
                *f = Vec3::zeros();
            }
            return;
        }
        let rows = std::mem::size_of_val(&self.buf.grad[..])
            + std::mem::size_of_val(&self.buf.edge_pull[..]);
        self.vertex_pass_with(forces, rows >= PREFETCH_MIN_BYTES);
    }

    /// Pass 5 with or without prefetching ([`PREFETCH_MIN_BYTES`]).
    fn vertex_pass_with(&mut self, forces: &mut [Vec3], prefetch: bool) {
        let (topo, buf) = (&self.topo, &self.buf);
        let ctx = VertexCtx {
            slots: &topo.vert_slots,
            more_span: &topo.vert_more_span,
            more: &topo.vert_more,
            grad: &buf.grad,
            edge_pull: &buf.edge_pull,
            prefetch,
        };
        let n = forces.len().min(topo.vert_slots.len());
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
        self.buf.group_centre[f / 4].lane(f % 4)
    }

    /// The vector area of face `f` (a live face of the prepared topology)
    /// at the last evaluation into `buf` ([`Mechanics::forces_into`]), or at
    /// the last one held here (`None`).
    pub(crate) fn face_vec_area_of(&self, f: crate::mesh::FaceId, buf: Option<&Buffers>) -> Vec3 {
        let dense = self.topo.face_dense[f.idx()] as usize;
        self.vec_area_in(buf.unwrap_or(&self.buf), dense).to3()
    }

    /// The vector area of dense face `f` at the last evaluation.
    pub(crate) fn face_vec_area(&self, f: usize) -> V4 {
        self.vec_area_in(&self.buf, f)
    }

    /// The vector area of dense face `f` in the buffers `buf`.
    fn vec_area_in(&self, buf: &Buffers, f: usize) -> V4 {
        buf.group_vec_area[f / 4].lane(f % 4)
    }

    /// The volume gradient `∂V_f/∂r_j` of dense face `f` at each of its
    /// corners, at the positions of the last evaluation (for the Hessian).
    pub(crate) fn face_volume_gradient(&self, f: usize, out: &mut Vec<Vec3>) {
        let corners = self.topo.face_corners(f);
        let n = corners.len();
        let co = (self.face_centre(f) - self.buf.origin) * (1.0 / 6.0);
        let shared = self.face_vec_area(f) * (1.0 / (3.0 * n as f64));
        out.clear();
        let pos = &self.buf.pos;
        for k in 0..n {
            let next = pos[corners[(k + 1) % n] as usize];
            let prev = pos[corners[(k + n - 1) % n] as usize];
            out.push(((next - prev).cross(co) + shared).to3());
        }
    }
}

/// A chunk of pass 1: its index and its slices of the face volume shares,
/// group centres and vector areas.
type GeometryJob<'a> = (usize, ((&'a mut [f64], &'a mut [P4]), &'a mut [P4]));

/// A chunk of passes 2–4: its index, its slices of two outputs and its part
/// of the pass's energy term.
type SumJob<'a, A, B> = ((usize, (&'a mut [A], &'a mut [B])), &'a mut f64);

/// A pass over `a` and `b` cut into chunks of `ca` and `cb` elements (as
/// many chunks of each), on rayon's pool if `par`: `f` gets a chunk's index
/// and slices and returns its part of an energy term, kept in `parts` (one
/// per chunk); returns their sum in chunk order.
fn chunked_sum<A: Send, B: Send>(
    par: bool,
    (a, ca): (&mut [A], usize),
    (b, cb): (&mut [B], usize),
    parts: &mut [f64],
    f: impl Fn(usize, &mut [A], &mut [B]) -> f64 + Sync,
) -> f64 {
    let run = |((ch, (a, b)), part): SumJob<'_, A, B>| *part = f(ch, a, b);
    if par {
        a.par_chunks_mut(ca)
            .zip(b.par_chunks_mut(cb))
            .enumerate()
            .zip(parts.par_iter_mut())
            .for_each(run);
    } else {
        a.chunks_mut(ca)
            .zip(b.chunks_mut(cb))
            .enumerate()
            .zip(parts.iter_mut())
            .for_each(run);
    }
    in_order_sum(parts)
}

/// The chunks' parts of an energy term, added in chunk order (the same
/// additions in the same order whichever thread computed each part).
fn in_order_sum(parts: &[f64]) -> f64 {
    parts.iter().sum()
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
        let origin = Q4::splat(s, ctx.origin);
        for i in 0..out.group_centre.len() {
            let grp = ctx.groups[out.g0 + i];
            let ring = &ctx.lane_ring[grp.ring as usize..grp.ring as usize + grp.n as usize];
            let (c, vec_area) = geometry_group(s, ctx.pos, ring);
            out.group_centre[i] = c.get();
            out.group_vec_area[i] = vec_area.get();
            let vol = (c - origin).dot(vec_area).get();
            match &mut out.cells {
                Some(cs) => {
                    for (l, &v) in vol.iter().enumerate() {
                        let f = 4 * (out.g0 + i) + l;
                        let ([c0, c1], [s0, s1]) = (cs.face_cells[f], cs.face_signs[f]);
                        cs.sum[c0 as usize] += s0 * v;
                        cs.sum[c1 as usize] += s1 * v;
                    }
                }
                None => out.face_vol[4 * i..4 * i + 4].copy_from_slice(&vol),
            }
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
        len: &mut [f64],
        out: EdgeOut<'_>,
    ) -> f64 {
        let mut none = Vec::new();
        let mut no = ShortEdges { below: f64::NAN, first: 0, list: &mut none };
        match out {
            EdgeOut::Energy => {
                edge_rows::<S, ENERGY>(s, rows, tension, pos, len, &mut [], &mut [], &mut no)
            }
            EdgeOut::Scatter(acc, mut short) => {
                edge_rows::<S, SCATTER>(s, rows, tension, pos, len, &mut [], acc, &mut short)
            }
            EdgeOut::Rows(pull) => {
                edge_rows::<S, ROWS>(s, rows, tension, pos, len, pull, &mut [], &mut no)
            }
        }
    }
}

/// Where pass 3 puts the edges' pulls (`Out`).
enum EdgeOut<'a> {
    Energy,
    /// With the short edges found on the way.
    Scatter(&'a mut [V4], ShortEdges<'a>),
    Rows(&'a mut [P4]),
}

/// Pass 3 for the rows `rows`, with `M` of `ENERGY`, `SCATTER` (each
/// edge's pull into `acc`, added at its head and subtracted at its tail,
/// edge by edge) or `ROWS` (into `pull`, row by row).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn edge_rows<S: Lanes, const M: u8>(
    s: S,
    rows: &[[[u32; 4]; 3]],
    tension: &[f64],
    pos: &[V4],
    len: &mut [f64],
    pull: &mut [P4],
    acc: &mut [V4],
    short: &mut ShortEdges<'_>,
) -> f64 {
    let mut energy = 0.0;
    for (r, (row, ln)) in rows.iter().zip(len.chunks_mut(4)).enumerate() {
        let [tail, head, slot] = row;
        let d = Q4::gather(s, pos, head) - Q4::gather(s, pos, tail);
        let dd = d.dot(d);
        let l = dd.sqrt();
        let at = |l: usize| tension[slot[l] as usize];
        let gamma = L4::new(s, [at(0), at(1), at(2), at(3)]);
        if M != ENERGY {
            // γ/L as L·(γ/L²): the root and the division side by side.
            let p = d.scale(l * dd.scaled_inverse(gamma));
            if M == SCATTER {
                p.scatter_ends(acc, head, tail);
            } else {
                pull[r] = p.get();
            }
        }
        for (k, ((out, &x), &g)) in ln.iter_mut().zip(&l.get()).zip(&gamma.get()).enumerate() {
            *out = x;
            energy += g * x;
            // (Never with a NaN threshold.)
            if x < short.below {
                short.list.push(short.first + (4 * r + k) as u32);
            }
        }
    }
    energy
}

/// The edges (dense indices from `first`) shorter than `below` that pass 3
/// meets, in order ([`Mechanics::edges_shorter_than`]).
struct ShortEdges<'a> {
    below: f64,
    first: u32,
    list: &'a mut Vec<u32>,
}

simd_fn! {
    /// Pass 4 for the lane groups from `g0` whose faces' areas are `area`,
    /// their corners' gradients going where `out` says; returns their
    /// `Σ Γ_f A_f`.
    fn corner_chunk<S>(s, ctx: &CornerCtx<'_>, g0: usize, area: &mut [f64], out: CornerOut<'_>) -> f64 {
        match out {
            CornerOut::Energy => corner_groups::<S, ENERGY>(s, ctx, g0, area, &mut [], &mut []),
            CornerOut::Scatter { acc, rows } => {
                corner_groups::<S, SCATTER>(s, ctx, g0, area, rows, acc)
            }
            CornerOut::Rows(grad) => corner_groups::<S, ROWS>(s, ctx, g0, area, grad, &mut []),
        }
    }
}

/// Where pass 4 puts the corners' gradients (`Out`): with `Scatter`, each
/// lane group's rows in `rows` until the face's shared part is known, then
/// into `acc`.
enum CornerOut<'a> {
    Energy,
    Scatter {
        acc: &'a mut [V4],
        rows: &'a mut [P4],
    },
    Rows(&'a mut [P4]),
}

/// Pass 4 for the lane groups from `g0` whose faces' areas are `area`, with
/// `M` of `ENERGY`, `SCATTER` (`grad`: one group's rows, then `acc`) or
/// `ROWS` (`grad`: the groups' corner rows); returns their `Σ Γ_f A_f`.
#[inline(always)]
fn corner_groups<S: Lanes, const M: u8>(
    s: S,
    ctx: &CornerCtx<'_>,
    g0: usize,
    area: &mut [f64],
    grad: &mut [P4],
    acc: &mut [V4],
) -> f64 {
    let fc = ctx.faces;
    let r_base = fc.groups[g0].row as usize;
    let mut energy = 0.0;
    let origin = Q4::splat(s, fc.origin);
    let mut g = g0;
    // The chunk's groups: four lanes each, lane `4 × group + l`.
    while 4 * (g - g0) < area.len() {
        let grp = fc.groups[g];
        let n = grp.n as usize;
        let r0 = grp.row as usize - r_base;
        // Lane by lane, written out: `array::map` here stayed an
        // out-of-line call per group (4 % of a run step).
        let tension = |l: usize| fc.tension[4 * g + l];
        let gamma = [tension(0), tension(1), tension(2), tension(3)];
        // b_f = Σ_m Σ_mf 2κ(V_m − V0_m) over the face's cells.
        let pressure = |l: usize| {
            let f = 4 * g + l;
            let ([c0, c1], [s0, s1]) = (ctx.face_cells[f], ctx.face_signs[f]);
            s0 * ctx.pressure[c0 as usize] + s1 * ctx.pressure[c1 as usize]
        };
        let bf = [pressure(0), pressure(1), pressure(2), pressure(3)];
        let c = Q4::load(s, &ctx.group_centre[g]);
        let face = CornerFace {
            c,
            co: c - origin,
            vec_area: Q4::load(s, &ctx.group_vec_area[g]),
            gamma: L4::new(s, gamma),
            bf: L4::new(s, bf),
        };
        let ring = &fc.lane_ring[grp.ring as usize..grp.ring as usize + n + 1];
        let rows = match M {
            ENERGY => &mut [][..],
            SCATTER => &mut grad[..n],
            _ => &mut grad[r0..r0 + n],
        };
        let a = corner_group::<S, M>(s, fc.pos, ring, &face, rows, acc).get();
        let f0 = 4 * (g - g0);
        for l in 0..4 {
            area[f0 + l] = a[l];
            energy += gamma[l] * a[l];
        }
        g += 1;
    }
    energy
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

/// One lane group's areas `½ Σ_k |t_k|` and (unless `M` is `ENERGY`) corner
/// gradients of `W − Σ γ_e L_e` into `grad`, and with `SCATTER` from there
/// into their vertices' entries of `acc`, corner by corner, lane by lane.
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
fn corner_group<S: Lanes, const M: u8>(
    s: S,
    pos: &[V4],
    ring: &[[u32; 4]],
    face: &CornerFace<S>,
    grad: &mut [P4],
    acc: &mut [V4],
) -> L4<S> {
    let n = ring.len() - 1;
    let c = face.c;
    let cob = face.co.scale(face.bf * L4::splat(s, 1.0 / 6.0));
    let half_gamma = face.gamma * L4::splat(s, 0.5);
    let mut a = Q4::gather(s, pos, &ring[0]) - c;
    let mut carry = Q4::zero(s);
    let mut first = Q4::zero(s);
    let mut sum = Q4::zero(s);
    let mut area = L4::splat(s, 0.0);
    // The corners' gradients, but the shared part and (for corner 0) the
    // last triangle's share, which are added when they are known.
    for (k, r) in ring[1..].iter().enumerate() {
        let b = Q4::gather(s, pos, r) - c;
        let t = a.cross(b);
        let tt = t.dot(t);
        let tn = tt.sqrt();
        area += tn;
        if M != ENERGY {
            // Γ/(2|t|) as |t|·(Γ/2)/|t|²: the root and the division side by side.
            let m = t.scale(tn * tt.scaled_inverse(half_gamma)) + cob;
            let mine = b.cross(m);
            let next = m.cross(a);
            if k == 0 {
                first = mine;
            } else {
                grad[k] = (mine + carry).get();
            }
            sum += mine + next;
            carry = next;
        }
        a = b;
    }
    if M != ENERGY {
        let inv_n = 1.0 / n as f64;
        let shared = sum.scale(L4::splat(s, -inv_n))
            + face.vec_area.scale(face.bf * L4::splat(s, inv_n / 3.0));
        grad[0] = (first + carry).get();
        if M == SCATTER {
            for (g, r) in grad.iter().zip(ring) {
                (Q4::load(s, g) + shared).scatter_add(acc, r);
            }
        } else {
            for g in grad.iter_mut() {
                *g = (Q4::load(s, g) + shared).get();
            }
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
    pos: &'a [V4],
    origin: V4,
    tension: &'a [f64],
}

/// The outputs of pass 1 for the lane groups from `g0` (of one chunk).
struct GeometryOut<'a> {
    g0: usize,
    /// Per face: `(c − o)·a_f`, three times its share of a cell's volume
    /// (unless `cells`).
    face_vol: &'a mut [f64],
    group_centre: &'a mut [P4],
    group_vec_area: &'a mut [P4],
    /// On one thread: each face's `(c − o)·a_f` added, with its sign, into
    /// its two cells' sums (by cell slot, the exterior's after the last).
    cells: Option<CellSums<'a>>,
}

struct CellSums<'a> {
    face_cells: &'a [[u32; 2]],
    face_signs: &'a [[f64; 2]],
    sum: &'a mut [f64],
}

struct CornerCtx<'a> {
    faces: &'a FaceCtx<'a>,
    group_centre: &'a [P4],
    group_vec_area: &'a [P4],
    face_cells: &'a [[u32; 2]],
    face_signs: &'a [[f64; 2]],
    pressure: &'a [f64],
}

struct CellCtx<'a> {
    cell_span: &'a [(u32, u32)],
    cell_face: &'a [u32],
    cell_sign: &'a [f64],
    cell_ref: &'a [u32],
    face_vol: &'a [f64],
    /// The sums of pass 1 on one thread (`None`: summed here from `face_vol`).
    summed: Option<&'a [f64]>,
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
            // The faces in lane order, as pass 1 adds them on one thread.
            let mut v = match self.summed {
                Some(sum) => sum[c],
                None => {
                    let mut v = 0.0;
                    let (at, n) = self.cell_span[c];
                    for k in at as usize..(at + n) as usize {
                        v += self.cell_sign[k] * self.face_vol[self.cell_face[k] as usize];
                    }
                    v
                }
            };
            v /= 3.0;
            vol[i] = v;
            let d = v - self.target[c];
            pr[i] = 2.0 * self.kappa * d;
            energy += self.kappa * d * d;
        }
        energy
    }
}

/// The rows a vertex reads lie anywhere in the corner and edge arrays, and
/// once these outgrow the caches (about 5000 cells and more on the 2-core
/// machine of docs/performance.md) each read waits for memory: from this many bytes
/// of them on, the vertex pass asks for the rows of the vertex
/// `PREFETCH_AHEAD` further on while adding up this one's. (Below, the
/// prefetches cost more than they save.) A hint only: the same forces.
const PREFETCH_MIN_BYTES: usize = 4 << 20;
const PREFETCH_AHEAD: usize = 8;

struct VertexCtx<'a> {
    slots: &'a [VertexSlots],
    more_span: &'a [(u32, u32)],
    more: &'a [u32],
    grad: &'a [P4],
    edge_pull: &'a [P4],
    /// Prefetch the rows of vertices ahead ([`PREFETCH_MIN_BYTES`]).
    prefetch: bool,
}

impl VertexCtx<'_> {
    #[inline(always)]
    fn run(&self, v0: usize, out: &mut [Vec3]) {
        if self.prefetch {
            self.run_with::<true>(v0, out)
        } else {
            self.run_with::<false>(v0, out)
        }
    }

    #[inline(always)]
    fn run_with<const PREFETCH: bool>(&self, v0: usize, out: &mut [Vec3]) {
        for (i, o) in out.iter_mut().enumerate() {
            let v = v0 + i;
            if PREFETCH {
                if let Some(ahead) = self.slots.get(v + PREFETCH_AHEAD) {
                    self.prefetch_rows(ahead);
                }
            }
            // The order of `Out::Scatter`: the edges by slot (passes 3),
            // then the corners by row and lane (pass 4).
            let mut g = [0.0; 3];
            let slots = &self.slots[v];
            let (at, n) = self.more_span[v];
            let more = &self.more[at as usize..(at + n) as usize];
            for &q in &slots.edges {
                self.add_edge(&mut g, q);
            }
            for &q in more.iter().filter(|&&q| q & EDGE != 0) {
                self.add_edge(&mut g, q & !EDGE);
            }
            for &q in &slots.corners {
                self.add_corner(&mut g, q);
            }
            for &q in more.iter().filter(|&&q| q & EDGE == 0) {
                self.add_corner(&mut g, q);
            }
            *o = Vec3::new(-g[0], -g[1], -g[2]);
        }
    }

    /// Ask for the cache lines of a vertex's fixed corner and edge slots:
    /// a lane's x and z (its y lies in one of their lines).
    #[inline(always)]
    fn prefetch_rows(&self, slots: &VertexSlots) {
        for &q in &slots.corners {
            let (row, l) = (&self.grad[q as usize / 4], q as usize % 4);
            v4::prefetch(&row.x.0[l]);
            v4::prefetch(&row.z.0[l]);
        }
        for &q in &slots.edges {
            let e = (q & !TAIL) as usize;
            let (row, l) = (&self.edge_pull[e / 4], e % 4);
            v4::prefetch(&row.x.0[l]);
            v4::prefetch(&row.z.0[l]);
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
            m.topo.vert_more.len() >= 8 * (topology::VERTEX_CORNERS + 2),
            "overflow entries: {}",
            m.topo.vert_more.len()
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

    /// Faces sorted by vertex count within blocks of slots (the order of
    /// large tissues) give the same forces, volumes and energies to rounding
    /// as one sort over all of them.
    #[test]
    fn blocked_face_order_gives_the_same_forces_to_rounding() {
        let t = generated(300, 5);
        let p = EnergyParams::default();
        let (mut a, mut b) = (Mechanics::new(), Mechanics::new());
        b.topo.face_block = Some(64);
        a.prepare(&t, &p);
        b.prepare(&t, &p);
        assert!(a.topo.face_dense != b.topo.face_dense, "the orders differ");
        let n = t.mesh.vertex_capacity();
        let (mut fa, mut fb) = (vec![Vec3::zeros(); n], vec![Vec3::zeros(); n]);
        let (ea, eb) = (a.forces(&t, &p, &mut fa), b.forces(&t, &p, &mut fb));
        let scale = fa.iter().map(|f| f.norm()).fold(0.0, f64::max);
        let diff = fa
            .iter()
            .zip(&fb)
            .map(|(x, y)| (x - y).norm())
            .fold(0.0, f64::max);
        assert!(
            scale > 0.0 && diff <= 1e-12 * scale,
            "forces differ by {diff} of {scale}"
        );
        approx::assert_relative_eq!(ea.total(), eb.total(), max_relative = 1e-12);
        for (va, vb) in a.cell_volumes().iter().zip(b.cell_volumes()) {
            approx::assert_relative_eq!(*va, *vb, max_relative = 1e-12);
        }
    }

    /// The vertex pass's prefetching (on for large tissues) is a hint: the
    /// same forces, bit for bit, with and without it.
    #[test]
    fn prefetching_vertex_pass_gives_the_same_forces() {
        let t = generated(300, 4);
        let p = EnergyParams::default();
        let mut m = Mechanics::new();
        m.prepare(&t, &p);
        let n = t.mesh.vertex_capacity();
        let (mut a, mut b) = (vec![Vec3::zeros(); n], vec![Vec3::zeros(); n]);
        m.buf.fit_rows(&m.topo);
        m.evaluate(&t, &p, Out::Rows);
        m.vertex_pass_with(&mut a, false);
        m.vertex_pass_with(&mut b, true);
        assert!(a.iter().any(|f| f.norm() > 0.0));
        assert!(a == b);
    }

    #[test]
    fn same_forces_on_one_and_many_threads() {
        // Large enough for the parallel passes (PAR_MIN_FACES).
        let t = generated(1000, 6);
        assert!(t.mesh.n_faces() >= PAR_MIN_FACES);
        let p = EnergyParams::default();
        let (_, ea, fa) = forces_of(&t, &p, |m, f| m.forces(&t, &p, f));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let (_, eb, fb) = forces_of(&t, &p, |m, f| {
            m.parallel = true;
            pool.install(|| m.forces(&t, &p, f))
        });
        assert_eq!(ea, eb);
        assert_eq!(fa, fb);
    }

    /// A fresh `Mechanics` prepared for `t`, and the energy and forces that
    /// `eval` has it compute.
    fn forces_of(
        t: &Tissue,
        p: &EnergyParams,
        eval: impl FnOnce(&mut Mechanics, &mut [Vec3]) -> EnergyTerms,
    ) -> (Mechanics, EnergyTerms, Vec<Vec3>) {
        let mut m = Mechanics::new();
        m.prepare(t, p);
        let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
        let e = eval(&mut m, &mut f);
        (m, e, f)
    }

    /// One thread adds every pull and corner gradient into its vertex as
    /// passes 3 and 4 compute them; many threads store them in rows that
    /// pass 5 gathers vertex by vertex in the same order. The two give the
    /// same bits (here on one thread), and the energy alone the same terms.
    #[test]
    fn scattered_and_gathered_forces_are_the_same_bits() {
        let mut t = generated(300, 5);
        crate::testkit::perturb(&mut t, 0.05, 2);
        let p = EnergyParams::default();
        let below = 0.3;
        let (mut a, ea, fa) = forces_of(&t, &p, |m, f| {
            m.find_short_edges(below);
            m.forces(&t, &p, f)
        });
        let (b, eb, fb) = forces_of(&t, &p, |m, f| {
            m.gather_forces = true;
            m.forces(&t, &p, f)
        });
        assert!(b.buf.grad.len() > 1 && a.buf.grad.is_empty());
        assert_eq!(ea, eb);
        let bits = |f: &[Vec3]| {
            f.iter()
                .flat_map(|v| v.iter().map(|x| x.to_bits()))
                .collect::<Vec<_>>()
        };
        assert!(bits(&fa) == bits(&fb));
        assert!(fa.iter().any(|f| f.norm() > 0.0));
        assert!(a.cell_volumes() == b.cell_volumes());
        // The short edges listed on the way (`a`) and found by a scan (`b`).
        let (mut sa, mut sb) = (Vec::new(), Vec::new());
        a.edges_shorter_than(below, &mut sa);
        b.edges_shorter_than(below, &mut sb);
        assert!(a.buf.short_found == below && b.buf.short_found.is_nan());
        assert!(!sa.is_empty() && sa.len() < t.mesh.n_edges() && sa == sb);
        assert_eq!(a.energy(&t, &p), ea);
    }
}
