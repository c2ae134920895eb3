//! The rearrangement sweep: which short edges and small triangles transform
//! at a step (the triggers of the module docs of [`super::transitions`]), and
//! the run loop's [`Rearranger`].

use super::transitions::*;
use super::{h_to_i, i_to_h};
use crate::energy::Mechanics;
use crate::geometry::face_area;
use crate::mesh::{EdgeId, FaceId, Mesh, Region, VertexId};
use crate::tissue::Tissue;
use serde::{Deserialize, Serialize};

/// Candidates rejected for topological reasons since the mesh's topology
/// last changed: they are skipped without re-deriving their neighbourhood.
/// A pure cache — a skipped candidate would be rejected again — so results
/// do not depend on it (a run resumed with an empty memo takes the same
/// decisions).
#[derive(Clone, Debug, Default)]
pub struct RejectionMemo {
    version: u64,
    /// With the rule that rejected them ([`TransitionError::rule`]).
    edges: Vec<(EdgeId, usize)>,
    faces: Vec<(FaceId, usize)>,
}

impl RejectionMemo {
    fn sync(&mut self, m: &Mesh) {
        if self.version != m.topology_version() {
            self.version = m.topology_version();
            self.edges.clear();
            self.faces.clear();
        }
    }
}

/// Counts of one sweep ([`sweep_candidates`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SweepReport {
    /// I → H transitions made.
    pub i_to_h: usize,
    /// H → I transitions made.
    pub h_to_i: usize,
    /// Candidates that met the trigger but were rejected by a rule (edges of
    /// triangles are not I → H candidates, so these are the other rules).
    pub rejected: usize,
    /// Of `i_to_h`: those at the surface (an end of the edge on an exterior face).
    #[serde(default)]
    pub i_to_h_surface: usize,
    /// Of `h_to_i`: those at the surface (a vertex of the triangle on an exterior face).
    #[serde(default)]
    pub h_to_i_surface: usize,
    /// `rejected` split by rule, indexed as [`REJECTION_RULES`].
    #[serde(default)]
    pub rejected_by: [usize; 8],
}

/// Whether a vertex lies on an exterior face.
fn on_surface(m: &Mesh, v: VertexId) -> bool {
    m.vertex_regions(v).contains(&Region::Exterior)
}

/// Marks for the elements made or changed in one sweep (by slot).
#[derive(Default)]
struct Touched {
    edges: Vec<bool>,
    faces: Vec<bool>,
}

impl Touched {
    fn edge(&self, e: EdgeId) -> bool {
        self.edges.get(e.idx()).copied().unwrap_or(false)
    }
    fn face(&self, f: FaceId) -> bool {
        self.faces.get(f.idx()).copied().unwrap_or(false)
    }
    fn mark_edges(&mut self, es: &[EdgeId]) {
        for &e in es {
            if self.edges.len() <= e.idx() {
                self.edges.resize(e.idx() + 1, false);
            }
            self.edges[e.idx()] = true;
        }
    }
    fn mark_faces(&mut self, fs: &[FaceId]) {
        for &f in fs {
            if self.faces.len() <= f.idx() {
                self.faces.resize(f.idx() + 1, false);
            }
            self.faces[f.idx()] = true;
        }
    }
}

fn edge_ready(t: &Tissue, e: EdgeId, prev: Option<f64>, p: &RearrangementParams) -> bool {
    let len = t.mesh.edge_length(e);
    len < p.l_th
        && t.edge_age(e) > p.min_age
        && prev.is_some_and(|q| len < q)
        && !t
            .mesh
            .edge_faces(e)
            .iter()
            .any(|&f| t.mesh.face_edges(f).len() == 3)
}

/// H → I trigger: three short, old edges, the area shrinking, and at least
/// one edge shrinking (the original code reaches a triangle only through one
/// of its edges that passes the I → H trigger: `tissue.topological_transitions`;
/// docs/fidelity.md).
fn triangle_ready(
    t: &Tissue,
    f: FaceId,
    prev: Option<f64>,
    prev_edge_len: impl Fn(EdgeId) -> Option<f64>,
    p: &RearrangementParams,
) -> bool {
    let m = &t.mesh;
    let loop_ = m.face_edges(f);
    loop_.len() == 3
        && loop_
            .iter()
            .all(|&(e, _)| m.edge_length(e) < p.l_th && t.edge_age(e) > p.min_age)
        && prev.is_some_and(|q| face_area(m, f) < q)
        && loop_
            .iter()
            .any(|&(e, _)| prev_edge_len(e).is_some_and(|q| m.edge_length(e) < q))
}

/// One pass of the rearrangement rules over candidate edges and triangles
/// (module docs; each list in ascending id order): I → H for every ready
/// edge, then H → I for every ready triangle, each in ascending id order,
/// skipping elements made or changed earlier in the same sweep. The previous
/// lengths and areas are given by lookups (`None` = unknown, never
/// shrinking). [`Rearranger::sweep`] feeds it the short elements of the last
/// force evaluation, so a step does not scan the mesh, and a
/// [`RejectionMemo`] kept across steps, so a short edge that a rule rejects
/// is not re-examined at every step while the topology stands still.
///
/// After each accepted transition the layers and face classes are recomputed
/// at proliferative depth `lambda` (a transition at the surface can make a
/// cell a surface cell or take its exterior face away), then the new edges
/// get birth time `tissue.time` and a tension from `draw_tension(tissue, e)`,
/// called once per new edge in creation order (so a caller can draw from
/// `N(γ0, σ_e²)` with `σ_e` from the current layers); a new triangle gets
/// birth time `tissue.time`.
#[allow(clippy::too_many_arguments)]
pub fn sweep_candidates(
    tissue: &mut Tissue,
    edges: &[EdgeId],
    triangles: &[FaceId],
    prev_edge_len: impl Fn(&Mesh, EdgeId) -> Option<f64>,
    prev_face_area: impl Fn(&Mesh, FaceId) -> Option<f64>,
    params: &RearrangementParams,
    lambda: u32,
    memo: &mut RejectionMemo,
    mut draw_tension: impl FnMut(&Tissue, EdgeId) -> f64,
) -> SweepReport {
    tissue.sync_capacity();
    memo.sync(&tissue.mesh);
    let mut report = SweepReport::default();
    let mut touched = Touched::default();
    let ready_edges: Vec<EdgeId> = edges
        .iter()
        .copied()
        .filter(|&e| {
            tissue.mesh.edge_alive(e)
                && edge_ready(tissue, e, prev_edge_len(&tissue.mesh, e), params)
        })
        .collect();
    for e in ready_edges {
        if !tissue.mesh.edge_alive(e) || touched.edge(e) {
            continue;
        }
        memo.sync(&tissue.mesh);
        if let Some(&(_, rule)) = memo.edges.iter().find(|(x, _)| *x == e) {
            report.rejected += 1;
            report.rejected_by[rule] += 1;
            continue;
        }
        let ed = tissue.mesh.edge(e);
        let surface = on_surface(&tissue.mesh, ed.tail) || on_surface(&tissue.mesh, ed.head);
        match i_to_h(&mut tissue.mesh, e, params.l_new) {
            Ok(r) => {
                report.i_to_h += 1;
                report.i_to_h_surface += surface as usize;
                adopt(tissue, lambda, &r.new_edges, &mut draw_tension);
                tissue.adopt_faces(&[r.triangle]);
                touched.mark_edges(&r.new_edges);
                touched.mark_edges(&r.changed_edges);
                touched.mark_faces(&r.changed_faces);
                touched.mark_faces(&[r.triangle]);
            }
            Err(err) => {
                report.rejected += 1;
                report.rejected_by[err.rule()] += 1;
                if err.is_topological() {
                    memo.edges.push((e, err.rule()));
                }
            }
        }
    }
    let ready_faces: Vec<FaceId> = triangles
        .iter()
        .copied()
        .filter(|&f| {
            tissue.mesh.face_alive(f)
                && !touched.face(f)
                && triangle_ready(
                    tissue,
                    f,
                    prev_face_area(&tissue.mesh, f),
                    |e| prev_edge_len(&tissue.mesh, e),
                    params,
                )
        })
        .collect();
    for f in ready_faces {
        if !tissue.mesh.face_alive(f)
            || touched.face(f)
            || tissue
                .mesh
                .face_edges(f)
                .iter()
                .any(|&(e, _)| touched.edge(e))
        {
            continue;
        }
        memo.sync(&tissue.mesh);
        if let Some(&(_, rule)) = memo.faces.iter().find(|(x, _)| *x == f) {
            report.rejected += 1;
            report.rejected_by[rule] += 1;
            continue;
        }
        let surface = tissue
            .mesh
            .face_vertices(f)
            .iter()
            .any(|&v| on_surface(&tissue.mesh, v));
        match h_to_i(&mut tissue.mesh, f, params.l_new) {
            Ok(r) => {
                report.h_to_i += 1;
                report.h_to_i_surface += surface as usize;
                adopt(tissue, lambda, &[r.edge], &mut draw_tension);
                touched.mark_edges(&[r.edge]);
                touched.mark_edges(&r.changed_edges);
                touched.mark_faces(&r.changed_faces);
            }
            Err(err) => {
                report.rejected += 1;
                report.rejected_by[err.rule()] += 1;
                if err.is_topological() {
                    memo.faces.push((f, err.rule()));
                }
            }
        }
    }
    report
}

/// Refresh the layers and face classes, then give new edges their birth time
/// and tension.
fn adopt(
    tissue: &mut Tissue,
    lambda: u32,
    edges: &[EdgeId],
    draw: &mut impl FnMut(&Tissue, EdgeId) -> f64,
) {
    crate::biology::update_layers(tissue, lambda);
    tissue.adopt_edges(edges, |t, e| draw(t, e));
}

/// The rearrangement step of the run loop: the candidates are the edges
/// shorter than `2 ℓ_th` at the last force evaluation (a margin that catches
/// edges crossing the threshold during the step) and the triangles on them;
/// their previous lengths and areas come from that evaluation
/// ([`Mechanics::last_edge_length`], [`Mechanics::last_face_area`]). Holds
/// the [`RejectionMemo`] and the candidate buffers across steps (caches
/// only: a fresh one takes the same decisions).
#[derive(Clone, Debug, Default)]
pub struct Rearranger {
    memo: RejectionMemo,
    short: Vec<EdgeId>,
    triangles: Vec<FaceId>,
}

impl Rearranger {
    /// One sweep ([`sweep_candidates`]) after a step, with the lengths and
    /// areas of `mech`'s last evaluation (of the positions before the step).
    /// `extra` are further candidate edges (after a large semi-implicit step:
    /// those that ended below `ℓ_th` from any length), `reversed` (ascending)
    /// the edges whose direction reversed over the step: they count as
    /// shrinking, their signed length having fallen through zero.
    #[allow(clippy::too_many_arguments)]
    pub fn sweep(
        &mut self,
        tissue: &mut Tissue,
        mech: &Mechanics,
        params: &RearrangementParams,
        lambda: u32,
        extra: &[EdgeId],
        reversed: &[EdgeId],
        draw_tension: impl FnMut(&Tissue, EdgeId) -> f64,
    ) -> SweepReport {
        // (The threshold of `Simulation::step`'s `Mechanics::find_short_edges`.)
        mech.edges_shorter_than(2.0 * params.l_th, &mut self.short);
        if !extra.is_empty() {
            self.short.extend_from_slice(extra);
            self.short.sort_unstable();
            self.short.dedup();
        }
        self.triangles.clear();
        let m = &tissue.mesh;
        // (The face sizes of the flattened topology, which is the mesh's:
        // flat arrays rather than each face's list.)
        let len = |f| mech.face_len(m, f).unwrap_or_else(|| m.face_edges(f).len());
        for &e in &self.short {
            if m.edge_alive(e) {
                self.triangles
                    .extend(m.edge_faces(e).iter().filter(|&&f| len(f) == 3));
            }
        }
        self.triangles.sort_unstable();
        self.triangles.dedup();
        sweep_candidates(
            tissue,
            &self.short,
            &self.triangles,
            |m, e| {
                if reversed.binary_search(&e).is_ok() {
                    Some(f64::INFINITY)
                } else {
                    mech.last_edge_length(m, e)
                }
            },
            |m, f| mech.last_face_area(m, f),
            params,
            lambda,
            &mut self.memo,
            draw_tension,
        )
    }
}
