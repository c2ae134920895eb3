//! 3D cell rearrangements: I → H (an edge becomes a triangle) and H → I (a
//! triangle becomes an edge), docs/model.md §6.
//!
//! **Uniform picture.** The exterior `X` counts as a cell ([`Region::Exterior`]),
//! so one code path serves the bulk and the surface. Names follow docs/model.md §6.
//!
//! *I → H* on `e = (a, b)`: the three regions around `e` are `C1, C2, C3`
//! (sorted), `Fij` the face of `e` between `Ci` and `Cj`; `C4` is the fourth
//! region at `a`, `C5` at `b`; `aij` (`bij`) the edge at `a` (`b`) between
//! `C4` (`C5`), `Ci`, `Cj`; `Gi` (`Hi`) the face at `a` (`b`) between `C4`
//! (`C5`) and `Ci`. The rewrite makes vertices `uij` at
//! `m + ℓ_new · unit(c(Fij) − m)` (`m` the midpoint of `e`, `c` the face
//! centre before the rewrite), re-ends `aij` and `bij` at `uij`, drops `e`
//! from each `Fij`, replaces `a` in `Gi` (and `b` in `Hi`) by the new edge
//! `ti = (u_ki, u_ij)` and closes the new triangle `T = (t1, t2, t3)` between
//! `C4` and `C5`. `a`, `b` and `e` are removed (their slots are freed and may
//! be reused by later additions).
//!
//! *H → I* on a triangle `T` between `C4` and `C5` (the two regions of
//! [`Mesh::face_regions`], in that order) is the exact inverse: new vertices
//! `a = c + ℓ_new n̂` and `b = c − ℓ_new n̂` (`c` the centre of `T`, `n̂` the
//! unit vector from `c` towards the centre of `C4`, or away from the centre of
//! `C5` when `C4 = X`), joined by the new edge `e = (a, b)`; `T`, its three
//! edges and its three vertices are removed.
//!
//! **Orientation.** New edges take the directions above; `T`'s loop is
//! `t1, t2, t3` and its `Σ` for `C4` is the one that makes `C4`'s surface use
//! each `ti` once in each direction (read off `Gi`), the opposite for `C5`.
//! Faces that gain or lose an edge keep their traversal direction, so no
//! existing `Σ` changes.
//!
//! **All or nothing.** Preconditions are checked first (each failure is its
//! own [`TransitionError`] variant, naming the element); the mutation then
//! runs inside a mesh transaction and is followed by a local validity check of
//! every element it touched (degrees, closed loops, at most one face per
//! region pair and one edge per face pair, closed consistently oriented genus-0
//! cells with positive volume). If that check fails the transaction is rolled
//! back, so the mesh is exactly as before.
//!
//! **Triggers** ([`crate::rewrite::Rearranger`], [`crate::rewrite::sweep_candidates`]). I → H for an edge
//! shorter than `ℓ_th`, older than `min_age` and shorter than at the previous
//! step; H → I for a triangle whose three edges are shorter than `ℓ_th` and
//! older than `min_age`, whose area is smaller than at the previous step, and
//! one of whose edges is shorter than at the previous step (docs/fidelity.md).
//! An edge of a triangle is never an I → H candidate (H → I territory: with
//! active tensions such edges are short and shrinking at many steps, and
//! counting each as a rejection would drown the real ones).
//! Candidates are taken in ascending id order, first every I → H, then every
//! H → I; an element made or changed by a transition of the same sweep is not
//! considered again in that sweep (so two adjacent triangles never collapse in
//! one sweep, and a stale previous length of a reused slot is never read).

use crate::mesh::{
    validate_scope, CellId, EdgeId, Entity, FaceId, Mesh, MeshError, Region, Scope, Sign,
    ValidateOptions, Vec3, VertexId,
};
use serde::{Deserialize, Serialize};

/// The rearrangement threshold `ℓ_th` of the published runs (docs/model.md §6;
/// `rearrangement.l_th` in `configs/default.toml`): the one owner of the
/// default wherever one is needed without a configuration.
pub const DEFAULT_L_TH: f64 = 0.01;

/// Thresholds of the rearrangement rules (docs/model.md §6; config section
/// `[rearrangement]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RearrangementParams {
    /// Length below which an edge (or every edge of a triangle) may transform.
    pub l_th: f64,
    /// Distance of the new vertices from the old element's centre.
    pub l_new: f64,
    /// Minimum age of an edge before it may take part in a transition.
    pub min_age: f64,
}

impl Default for RearrangementParams {
    /// The reference values `ℓ_th = 0.01`, `ℓ_new = 0.001`, minimum age `0.02`.
    fn default() -> Self {
        Self {
            l_th: DEFAULT_L_TH,
            l_new: 0.001,
            min_age: 0.02,
        }
    }
}

/// What a successful I → H made. The edge `e` and its end vertices are gone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IToH {
    /// The new triangle `T` between `C4` and `C5`.
    pub triangle: FaceId,
    /// `u12, u23, u31`.
    pub new_vertices: [VertexId; 3],
    /// `t1, t2, t3` (`ti` between `C4`, `C5` and `Ci`).
    pub new_edges: [EdgeId; 3],
    /// Faces whose loops changed: `F12, F23, F31, G1, G2, G3, H1, H2, H3`.
    pub changed_faces: [FaceId; 9],
    /// Edges re-ended at the new vertices: `a12, a23, a31, b12, b23, b31`.
    pub changed_edges: [EdgeId; 6],
}

/// What a successful H → I made. The triangle, its edges and its vertices are gone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HToI {
    /// The new edge `e = (a, b)`.
    pub edge: EdgeId,
    /// `a` (on the `C4` side) and `b` (on the `C5` side).
    pub new_vertices: [VertexId; 2],
    /// Faces whose loops changed: `F12, F23, F31, G1, G2, G3, H1, H2, H3`.
    pub changed_faces: [FaceId; 9],
    /// Edges re-ended at `a` or `b`: `a12, a23, a31, b12, b23, b31`.
    pub changed_edges: [EdgeId; 6],
}

/// Why a transition was not made; the mesh is unchanged in every case.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum TransitionError {
    /// I → H: the handle names no live edge.
    #[error("{0} is not a live edge")]
    NoSuchEdge(EdgeId),
    /// H → I: the handle names no live face.
    #[error("{0} is not a live face")]
    NoSuchFace(FaceId),
    /// The neighbourhood is not that of a valid tissue (wrong degrees, missing
    /// faces); a valid mesh never gives this.
    #[error("{entity}: {what}")]
    Malformed {
        /// The element whose neighbourhood is wrong.
        entity: Entity,
        /// What is wrong.
        what: String,
    },
    /// I → H: both ends of the edge touch the same fourth region (`C4 = C5`;
    /// e.g. an interior edge with both ends on the surface).
    #[error("{edge}: both of its ends touch {region} as fourth region (C4 = C5)")]
    SameEndRegions {
        /// The edge.
        edge: EdgeId,
        /// The region both ends touch.
        region: Region,
    },
    /// I → H: `C4` and `C5` already share a face (for `C4 = X`: `C5` already
    /// has an exterior face); they would share two.
    #[error("{edge}: the regions at its ends, {c4} and {c5}, already share {face}")]
    EndRegionsShareFace {
        /// The edge.
        edge: EdgeId,
        /// The fourth region at its tail.
        c4: Region,
        /// The fourth region at its head.
        c5: Region,
        /// The face they already share.
        face: FaceId,
    },
    /// I → H: a face of the edge is a triangle (it would become a 2-gon; this
    /// is H → I territory). "Every `Fij` has ≥ 4 sides" and "`e` lies in no
    /// triangle face" are one rule: the `Fij` are the only faces of `e`.
    #[error("{edge} lies in the triangle {face}")]
    EdgeInTriangle {
        /// The edge.
        edge: EdgeId,
        /// The triangle it lies in.
        face: FaceId,
    },
    /// H → I: the face is not a triangle.
    #[error("{face} has {sides} sides (a triangle is needed)")]
    NotATriangle {
        /// The face.
        face: FaceId,
        /// Its number of sides.
        sides: usize,
    },
    /// H → I: the three cells around the triangle already share an edge, so
    /// two of the faces `Fij` would share two edges.
    #[error("{triangle}: the regions around it already share {edge}")]
    RingSharesEdge {
        /// The triangle.
        triangle: FaceId,
        /// The edge the three regions already share.
        edge: EdgeId,
    },
    /// H → I: a face `Gi` or `Hi` beside the triangle has fewer than 4 sides
    /// (it would become a 2-gon).
    #[error("{triangle}: the neighbouring {face} has only {sides} sides")]
    NeighbourTooSmall {
        /// The triangle.
        triangle: FaceId,
        /// The face beside it.
        face: FaceId,
        /// That face's number of sides.
        sides: usize,
    },
    /// The new vertices cannot be placed (a zero direction).
    #[error("{entity}: degenerate geometry: {what}")]
    Degenerate {
        /// The face whose centre gives no direction (a face `Fij`, or the triangle).
        entity: Entity,
        /// Why.
        what: String,
    },
    /// The rewritten neighbourhood failed the local validity check (e.g. a
    /// cell with non-positive volume); the rewrite was rolled back.
    #[error("rewrite rolled back: {0}")]
    Check(MeshError),
}

/// Names of the rejection rules counted in
/// [`crate::rewrite::SweepReport::rejected_by`], in index order
/// ([`TransitionError::rule`]).
pub const REJECTION_RULES: [&str; 8] = [
    "edge_in_triangle",
    "same_end_regions",
    "end_regions_share_face",
    "ring_shares_edge",
    "neighbour_too_small",
    "degenerate",
    "rolled_back",
    "other",
];

impl TransitionError {
    /// The index of the rule that gave this rejection in [`REJECTION_RULES`].
    pub fn rule(&self) -> usize {
        match self {
            TransitionError::EdgeInTriangle { .. } => 0,
            TransitionError::SameEndRegions { .. } => 1,
            TransitionError::EndRegionsShareFace { .. } => 2,
            TransitionError::RingSharesEdge { .. } => 3,
            TransitionError::NeighbourTooSmall { .. } => 4,
            TransitionError::Degenerate { .. } => 5,
            TransitionError::Check(_) => 6,
            _ => 7,
        }
    }

    /// Whether the rejection depends on the topology alone (so it holds
    /// until the topology changes), not on positions.
    pub fn is_topological(&self) -> bool {
        !matches!(
            self,
            TransitionError::Degenerate { .. } | TransitionError::Check(_)
        )
    }
}

pub(super) fn malformed(entity: Entity, what: impl Into<String>) -> TransitionError {
    TransitionError::Malformed {
        entity,
        what: what.into(),
    }
}

/// The distinct regions on the two sides of a face, sorted.
pub(super) fn face_pair(m: &Mesh, f: FaceId) -> Option<[Region; 2]> {
    let [(a, _), (b, _)] = m.face_regions(f)?;
    Some(if a <= b { [a, b] } else { [b, a] })
}

pub(super) fn pair(a: Region, b: Region) -> [Region; 2] {
    if a <= b {
        [a, b]
    } else {
        [b, a]
    }
}

pub(super) fn triple(a: Region, b: Region, c: Region) -> Vec<Region> {
    let mut v = vec![a, b, c];
    v.sort();
    v
}

/// The face among `faces` that separates `r1` and `r2`.
pub(super) fn face_between(m: &Mesh, faces: &[FaceId], r1: Region, r2: Region) -> Option<FaceId> {
    let want = pair(r1, r2);
    faces
        .iter()
        .copied()
        .find(|&f| face_pair(m, f) == Some(want))
}

/// The edge among `edges` that lies between exactly the regions `r`.
pub(super) fn edge_among(m: &Mesh, edges: &[EdgeId], r: &[Region]) -> Option<EdgeId> {
    edges.iter().copied().find(|&x| m.edge_regions(x) == r)
}

/// Re-attach the end `from` of `x` to `to`.
pub(super) fn re_end(m: &mut Mesh, x: EdgeId, from: VertexId, to: VertexId) {
    let ed = m.edge(x);
    if ed.tail == from {
        m.set_edge_ends(x, to, ed.head);
    } else {
        m.set_edge_ends(x, ed.tail, to);
    }
}

/// A face loop with the edges `drop` removed and every gap between the end of
/// one edge and the start of the next bridged by one of `bridges` (traversed
/// in the direction that closes the gap). `None` if a gap has no bridge.
pub(super) fn relink(
    m: &Mesh,
    old: &[(EdgeId, Sign)],
    drop: &[EdgeId],
    bridges: &[EdgeId],
) -> Option<Vec<(EdgeId, Sign)>> {
    let kept: Vec<(EdgeId, Sign)> = old
        .iter()
        .copied()
        .filter(|(x, _)| !drop.contains(x))
        .collect();
    let n = kept.len();
    let mut out = Vec::with_capacity(n + 1);
    for k in 0..n {
        let (x, s) = kept[k];
        out.push((x, s));
        let end = m.edge(x).end(s);
        let (y, sy) = kept[(k + 1) % n];
        let start = m.edge(y).start(sy);
        if end != start {
            let z = bridges.iter().copied().find(|&z| {
                let ez = m.edge(z);
                (ez.tail == end && ez.head == start) || (ez.tail == start && ez.head == end)
            })?;
            out.push((z, Sign::from_bool(m.edge(z).tail == end)));
        }
    }
    Some(out)
}

pub(super) fn unit(v: Vec3) -> Option<Vec3> {
    let n = v.norm();
    (n > 0.0 && n.is_finite()).then(|| v / n)
}

pub(super) fn real_cells(rs: &[Region]) -> Vec<CellId> {
    let mut v: Vec<CellId> = rs.iter().filter_map(|r| r.cell()).collect();
    v.sort();
    v.dedup();
    v
}

// ----- local validity --------------------------------------------------------------

/// The invariants of [`crate::mesh::validate`] for the elements a rewrite
/// touched ([`crate::mesh::validate_scope`]): enough to certify the rewrite
/// when the mesh was valid before it.
pub(super) fn check_local(
    m: &Mesh,
    vertices: &[VertexId],
    edges: &[EdgeId],
    faces: &[FaceId],
    cells: &[CellId],
) -> Result<(), MeshError> {
    let scope = Scope::Elements {
        vertices,
        edges,
        faces,
        cells,
    };
    validate_scope(m, scope, ValidateOptions::default())
}
