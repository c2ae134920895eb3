//! 3D cell rearrangements: I → H (an edge becomes a triangle) and H → I (a
//! triangle becomes an edge), MODEL.md §7 and REWRITES.md.
//!
//! **Uniform picture.** The exterior `X` counts as a cell ([`Region::Exterior`]),
//! so one code path serves the bulk and the surface. Names follow REWRITES.md.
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
//! **Triggers** ([`Rearranger`], [`sweep_candidates`]). I → H for an edge
//! shorter than `ℓ_th`, older than `min_age` and shorter than at the previous
//! step; H → I for a triangle whose three edges are shorter than `ℓ_th` and
//! older than `min_age` and whose area is smaller than at the previous step.
//! An edge of a triangle is never an I → H candidate (H → I territory: with
//! active tensions such edges are short and shrinking at many steps, and
//! counting each as a rejection would drown the real ones).
//! Candidates are taken in ascending id order, first every I → H, then every
//! H → I; an element made or changed by a transition of the same sweep is not
//! considered again in that sweep (so two adjacent triangles never collapse in
//! one sweep, and a stale previous length of a reused slot is never read).

use crate::energy::Mechanics;
use crate::geometry::{cell_centre, face_area, face_centre};
use crate::mesh::{
    validate_scope, CellId, EdgeId, Entity, FaceId, Mesh, MeshError, Region, Scope, Sign,
    ValidateOptions, Vec3, VertexId,
};
use crate::tissue::Tissue;
use serde::{Deserialize, Serialize};

/// Thresholds of the rearrangement rules (MODEL.md §7; config section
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
            l_th: 0.01,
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
    #[error("{0} is not a live edge")]
    NoSuchEdge(EdgeId),
    #[error("{0} is not a live face")]
    NoSuchFace(FaceId),
    /// The neighbourhood is not that of a valid tissue (wrong degrees, missing
    /// faces); a valid mesh never gives this.
    #[error("{entity}: {what}")]
    Malformed { entity: Entity, what: String },
    /// I → H: both ends of the edge touch the same fourth region (`C4 = C5`;
    /// e.g. an interior edge with both ends on the surface).
    #[error("{edge}: both of its ends touch {region} as fourth region (C4 = C5)")]
    SameEndRegions { edge: EdgeId, region: Region },
    /// I → H: `C4` and `C5` already share a face (for `C4 = X`: `C5` already
    /// has an exterior face); they would share two.
    #[error("{edge}: the regions at its ends, {c4} and {c5}, already share {face}")]
    EndRegionsShareFace {
        edge: EdgeId,
        c4: Region,
        c5: Region,
        face: FaceId,
    },
    /// I → H: a face of the edge is a triangle (it would become a 2-gon; this
    /// is H → I territory). REWRITES.md lists "every `Fij` has ≥ 4 sides" and
    /// "`e` lies in no triangle face": the `Fij` are the only faces of `e`, so
    /// the two rules are one.
    #[error("{edge} lies in the triangle {face}")]
    EdgeInTriangle { edge: EdgeId, face: FaceId },
    /// H → I: the face is not a triangle.
    #[error("{face} has {sides} sides (a triangle is needed)")]
    NotATriangle { face: FaceId, sides: usize },
    /// H → I: the three cells around the triangle already share an edge, so
    /// two of the faces `Fij` would share two edges.
    #[error("{triangle}: the regions around it already share {edge}")]
    RingSharesEdge { triangle: FaceId, edge: EdgeId },
    /// H → I: a face `Gi` or `Hi` beside the triangle has fewer than 4 sides
    /// (it would become a 2-gon).
    #[error("{triangle}: the neighbouring {face} has only {sides} sides")]
    NeighbourTooSmall {
        triangle: FaceId,
        face: FaceId,
        sides: usize,
    },
    /// The new vertices cannot be placed (a zero direction).
    #[error("{entity}: degenerate geometry: {what}")]
    Degenerate { entity: Entity, what: String },
    /// The rewritten neighbourhood failed the local validity check (e.g. a
    /// cell with non-positive volume); the rewrite was rolled back.
    #[error("rewrite rolled back: {0}")]
    Check(MeshError),
}

impl TransitionError {
    /// Whether the rejection depends on the topology alone (so it holds
    /// until the topology changes), not on positions.
    pub fn is_topological(&self) -> bool {
        !matches!(
            self,
            TransitionError::Degenerate { .. } | TransitionError::Check(_)
        )
    }
}

/// Candidates rejected for topological reasons since the mesh's topology
/// last changed: they are skipped without re-deriving their neighbourhood.
/// A pure cache — a skipped candidate would be rejected again — so results
/// do not depend on it (a run resumed with an empty memo takes the same
/// decisions).
#[derive(Clone, Debug, Default)]
pub struct RejectionMemo {
    version: u64,
    edges: Vec<EdgeId>,
    faces: Vec<FaceId>,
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

fn malformed(entity: Entity, what: impl Into<String>) -> TransitionError {
    TransitionError::Malformed {
        entity,
        what: what.into(),
    }
}

/// The distinct regions on the two sides of a face, sorted.
fn face_pair(m: &Mesh, f: FaceId) -> Option<[Region; 2]> {
    let [(a, _), (b, _)] = m.face_regions(f)?;
    Some(if a <= b { [a, b] } else { [b, a] })
}

fn pair(a: Region, b: Region) -> [Region; 2] {
    if a <= b {
        [a, b]
    } else {
        [b, a]
    }
}

fn triple(a: Region, b: Region, c: Region) -> Vec<Region> {
    let mut v = vec![a, b, c];
    v.sort();
    v
}

/// The face among `faces` that separates `r1` and `r2`.
fn face_between(m: &Mesh, faces: &[FaceId], r1: Region, r2: Region) -> Option<FaceId> {
    let want = pair(r1, r2);
    faces
        .iter()
        .copied()
        .find(|&f| face_pair(m, f) == Some(want))
}

/// The edge among `edges` that lies between exactly the regions `r`.
fn edge_among(m: &Mesh, edges: &[EdgeId], r: &[Region]) -> Option<EdgeId> {
    edges.iter().copied().find(|&x| m.edge_regions(x) == r)
}

/// Re-attach the end `from` of `x` to `to`.
fn re_end(m: &mut Mesh, x: EdgeId, from: VertexId, to: VertexId) {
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
fn relink(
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

fn unit(v: Vec3) -> Option<Vec3> {
    let n = v.norm();
    (n > 0.0 && n.is_finite()).then(|| v / n)
}

// ----- I → H ---------------------------------------------------------------------

/// The named neighbourhood of an edge (REWRITES.md "I → H", indices 0-based:
/// `c[k]` = `C(k+1)`, `f[k]` between `c[k]` and `c[k+1]`, `ea[k]`/`eb[k]`
/// between `C4`/`C5`, `c[k]`, `c[k+1]`, `g[k]`/`h[k]` between `C4`/`C5` and `c[k]`).
struct EdgeStar {
    a: VertexId,
    b: VertexId,
    c: [Region; 3],
    c4: Region,
    c5: Region,
    f: [FaceId; 3],
    ea: [EdgeId; 3],
    eb: [EdgeId; 3],
    g: [FaceId; 3],
    h: [FaceId; 3],
}

fn edge_star(m: &Mesh, e: EdgeId) -> Result<EdgeStar, TransitionError> {
    if !m.edge_alive(e) {
        return Err(TransitionError::NoSuchEdge(e));
    }
    let ed = m.edge(e);
    let (a, b) = (ed.tail, ed.head);
    let faces = m.edge_faces(e).to_vec();
    if faces.len() != 3 {
        return Err(malformed(
            Entity::Edge(e),
            format!("lies in {} faces", faces.len()),
        ));
    }
    let regs = m.edge_regions(e);
    let c: [Region; 3] = regs.as_slice().try_into().map_err(|_| {
        malformed(
            Entity::Edge(e),
            format!("lies between {} regions", regs.len()),
        )
    })?;
    let mut f = [FaceId(0); 3];
    for k in 0..3 {
        f[k] = face_between(m, &faces, c[k], c[(k + 1) % 3]).ok_or_else(|| {
            malformed(
                Entity::Edge(e),
                format!("has no face between {} and {}", c[k], c[(k + 1) % 3]),
            )
        })?;
    }
    let fourth = |v: VertexId| -> Result<Region, TransitionError> {
        let vr = m.vertex_regions(v);
        let ne = m.vertex_edges(v).len();
        if vr.len() != 4 || ne != 4 {
            return Err(malformed(
                Entity::Vertex(v),
                format!("joins {ne} edges and {} regions", vr.len()),
            ));
        }
        vr.into_iter()
            .find(|r| !c.contains(r))
            .ok_or_else(|| malformed(Entity::Vertex(v), "has no fourth region"))
    };
    let c4 = fourth(a)?;
    let c5 = fourth(b)?;
    let side = |v: VertexId, cx: Region| -> Result<([EdgeId; 3], [FaceId; 3]), TransitionError> {
        let edges: Vec<EdgeId> = m
            .vertex_edges(v)
            .iter()
            .copied()
            .filter(|&x| x != e)
            .collect();
        let vfaces = m.vertex_faces(v);
        let mut es = [EdgeId(0); 3];
        let mut gs = [FaceId(0); 3];
        for k in 0..3 {
            es[k] = edge_among(m, &edges, &triple(cx, c[k], c[(k + 1) % 3])).ok_or_else(|| {
                malformed(
                    Entity::Vertex(v),
                    format!("has no edge between {cx}, {} and {}", c[k], c[(k + 1) % 3]),
                )
            })?;
            gs[k] = face_between(m, &vfaces, cx, c[k]).ok_or_else(|| {
                malformed(
                    Entity::Vertex(v),
                    format!("has no face between {cx} and {}", c[k]),
                )
            })?;
        }
        Ok((es, gs))
    };
    let (ea, g) = side(a, c4)?;
    let (eb, h) = side(b, c5)?;
    Ok(EdgeStar {
        a,
        b,
        c,
        c4,
        c5,
        f,
        ea,
        eb,
        g,
        h,
    })
}

/// Check the I → H preconditions of REWRITES.md on a valid tissue (the age,
/// length and shrinking rules are the trigger's, see [`sweep`]).
///
/// The triangle rule comes first: at the ends of an edge of a triangle the
/// fourth regions always share a face (the triangle's ring cells meet
/// pairwise), and "this is H → I territory" is the informative reason.
fn i_to_h_preconditions(m: &Mesh, e: EdgeId, s: &EdgeStar) -> Result<(), TransitionError> {
    for &f in &s.f {
        if m.face_edges(f).len() < 4 {
            return Err(TransitionError::EdgeInTriangle { edge: e, face: f });
        }
    }

    if s.c4 == s.c5 {
        return Err(TransitionError::SameEndRegions {
            edge: e,
            region: s.c4,
        });
    }
    if let Some(face) = m.shared_face(s.c4, s.c5) {
        return Err(TransitionError::EndRegionsShareFace {
            edge: e,
            c4: s.c4,
            c5: s.c5,
            face,
        });
    }
    Ok(())
}

/// Check whether [`i_to_h`] would accept edge `e` without changing anything
/// (topological preconditions only; the local check after the rewrite can
/// still reject it).
pub fn i_to_h_allowed(mesh: &Mesh, e: EdgeId) -> Result<(), TransitionError> {
    let s = edge_star(mesh, e)?;
    i_to_h_preconditions(mesh, e, &s)
}

/// Replace the edge `e = (a, b)` by a triangle between the two regions at its
/// ends (REWRITES.md "I → H"), the new vertices at distance `l_new` from the
/// midpoint of `e`. On error the mesh is unchanged.
///
/// Invalidates `e`, `a` and `b`.
pub fn i_to_h(mesh: &mut Mesh, e: EdgeId, l_new: f64) -> Result<IToH, TransitionError> {
    let s = edge_star(mesh, e)?;
    i_to_h_preconditions(mesh, e, &s)?;

    let mid = 0.5 * (mesh.pos(s.a) + mesh.pos(s.b));
    let mut pos = [Vec3::zeros(); 3];
    for (p, &f) in pos.iter_mut().zip(&s.f) {
        let d = unit(face_centre(mesh, f) - mid).ok_or_else(|| TransitionError::Degenerate {
            entity: Entity::Face(f),
            what: format!("its centre is the midpoint of {e}"),
        })?;
        *p = mid + l_new * d;
    }

    mesh.begin();
    let u = pos.map(|p| mesh.add_vertex(p));
    // t_k lies between C4, C5 and c[k]: it joins the two u that involve c[k].
    let t = [0, 1, 2].map(|k| mesh.add_edge(u[(k + 2) % 3], u[k]));
    for (k, &uk) in u.iter().enumerate() {
        re_end(mesh, s.ea[k], s.a, uk);
        re_end(mesh, s.eb[k], s.b, uk);
    }
    let mut ok = true;
    for (k, &tk) in t.iter().enumerate() {
        let fl = relink(mesh, mesh.face_edges(s.f[k]), &[e], &[]);
        let gl = relink(mesh, mesh.face_edges(s.g[k]), &[], &[tk]);
        let hl = relink(mesh, mesh.face_edges(s.h[k]), &[], &[tk]);
        match (fl, gl, hl) {
            (Some(fl), Some(gl), Some(hl)) => {
                mesh.set_face_edges(s.f[k], fl);
                mesh.set_face_edges(s.g[k], gl);
                mesh.set_face_edges(s.h[k], hl);
            }
            _ => ok = false,
        }
    }
    if !ok {
        mesh.rollback();
        return Err(malformed(
            Entity::Edge(e),
            "a face loop around it could not be relinked",
        ));
    }
    let tri = mesh.add_face(t.iter().map(|&x| (x, Sign::Pos)).collect());
    // Σ of T for C4: C4's surface must use t1 once each way; G1 already uses it.
    let sigma_g = mesh
        .face_edges(s.g[0])
        .iter()
        .find(|(x, _)| *x == t[0])
        .map(|(_, sg)| *sg);
    let big_sigma_g = mesh.face_sign_in(s.g[0], s.c4);
    let (Some(sg), Some(bg)) = (sigma_g, big_sigma_g) else {
        mesh.rollback();
        return Err(malformed(
            Entity::Face(s.g[0]),
            "lost its edge to the new triangle",
        ));
    };
    let sig4 = sg.times(bg).flip();
    for (r, sig) in [(s.c4, sig4), (s.c5, sig4.flip())] {
        if let Region::Cell(c) = r {
            let mut fs = mesh.cell_faces(c).to_vec();
            fs.push((tri, sig));
            mesh.set_cell_faces(c, fs);
        }
    }
    mesh.remove_edge(e);
    mesh.remove_vertex(s.a);
    mesh.remove_vertex(s.b);

    let mut edges: Vec<EdgeId> = t.to_vec();
    edges.extend(s.ea);
    edges.extend(s.eb);
    let mut faces: Vec<FaceId> = vec![tri];
    faces.extend(s.f);
    faces.extend(s.g);
    faces.extend(s.h);
    let cells = real_cells(&[s.c[0], s.c[1], s.c[2], s.c4, s.c5]);
    if let Err(err) = check_local(mesh, &u, &edges, &faces, &cells) {
        mesh.rollback();
        return Err(TransitionError::Check(err));
    }
    mesh.commit();
    Ok(IToH {
        triangle: tri,
        new_vertices: u,
        new_edges: t,
        changed_faces: [
            s.f[0], s.f[1], s.f[2], s.g[0], s.g[1], s.g[2], s.h[0], s.h[1], s.h[2],
        ],
        changed_edges: [s.ea[0], s.ea[1], s.ea[2], s.eb[0], s.eb[1], s.eb[2]],
    })
}

fn real_cells(rs: &[Region]) -> Vec<CellId> {
    let mut v: Vec<CellId> = rs.iter().filter_map(|r| r.cell()).collect();
    v.sort();
    v.dedup();
    v
}

// ----- H → I ---------------------------------------------------------------------

/// The named neighbourhood of a triangle (REWRITES.md "H → I", 0-based:
/// `t[k]` between `C4`, `C5`, `c[k]`; `w[k]` the vertex where `c[k]` and
/// `c[k+1]` meet `T`; `ea[k]`/`eb[k]` the edges at `w[k]` on the `C4`/`C5`
/// side; `f[k]` the face at `w[k]` between `c[k]` and `c[k+1]`; `g[k]`/`h[k]`
/// the faces along `t[k]` between `C4`/`C5` and `c[k]`).
struct TriangleStar {
    c4: Region,
    c5: Region,
    c: [Region; 3],
    t: [EdgeId; 3],
    w: [VertexId; 3],
    ea: [EdgeId; 3],
    eb: [EdgeId; 3],
    f: [FaceId; 3],
    g: [FaceId; 3],
    h: [FaceId; 3],
}

fn triangle_star(m: &Mesh, tri: FaceId) -> Result<TriangleStar, TransitionError> {
    if !m.face_alive(tri) {
        return Err(TransitionError::NoSuchFace(tri));
    }
    let loop_ = m.face_edges(tri);
    if loop_.len() != 3 {
        return Err(TransitionError::NotATriangle {
            face: tri,
            sides: loop_.len(),
        });
    }
    let [(c4, _), (c5, _)] = m
        .face_regions(tri)
        .ok_or_else(|| malformed(Entity::Face(tri), "does not separate two regions"))?;
    let t = [loop_[0].0, loop_[1].0, loop_[2].0];
    let mut c = [Region::Exterior; 3];
    for k in 0..3 {
        let regs = m.edge_regions(t[k]);
        let others: Vec<Region> = regs
            .iter()
            .copied()
            .filter(|r| *r != c4 && *r != c5)
            .collect();
        if regs.len() != 3 || others.len() != 1 {
            return Err(malformed(
                Entity::Edge(t[k]),
                format!("does not lie between {c4}, {c5} and one more region"),
            ));
        }
        c[k] = others[0];
    }
    if c[0] == c[1] || c[1] == c[2] || c[2] == c[0] {
        return Err(malformed(
            Entity::Face(tri),
            "the regions around it are not three distinct regions",
        ));
    }
    // w[k] = end of t[k] = start of t[k+1] (the loop is closed in a valid mesh).
    let verts = m.face_vertices(tri);
    let w = [verts[1], verts[2], verts[0]];
    let mut ea = [EdgeId(0); 3];
    let mut eb = [EdgeId(0); 3];
    let mut f = [FaceId(0); 3];
    for k in 0..3 {
        let v = w[k];
        let ne = m.vertex_edges(v).len();
        if ne != 4 {
            return Err(malformed(Entity::Vertex(v), format!("joins {ne} edges")));
        }
        let rest: Vec<EdgeId> = m
            .vertex_edges(v)
            .iter()
            .copied()
            .filter(|x| !t.contains(x))
            .collect();
        let (ci, cj) = (c[k], c[(k + 1) % 3]);
        ea[k] = edge_among(m, &rest, &triple(c4, ci, cj)).ok_or_else(|| {
            malformed(
                Entity::Vertex(v),
                format!("has no edge between {c4}, {ci} and {cj}"),
            )
        })?;
        eb[k] = edge_among(m, &rest, &triple(c5, ci, cj)).ok_or_else(|| {
            malformed(
                Entity::Vertex(v),
                format!("has no edge between {c5}, {ci} and {cj}"),
            )
        })?;
        f[k] = face_between(m, &m.vertex_faces(v), ci, cj).ok_or_else(|| {
            malformed(
                Entity::Vertex(v),
                format!("has no face between {ci} and {cj}"),
            )
        })?;
    }
    let mut g = [FaceId(0); 3];
    let mut h = [FaceId(0); 3];
    for k in 0..3 {
        let fs = m.edge_faces(t[k]);
        g[k] = face_between(m, fs, c4, c[k]).ok_or_else(|| {
            malformed(
                Entity::Edge(t[k]),
                format!("has no face between {c4} and {}", c[k]),
            )
        })?;
        h[k] = face_between(m, fs, c5, c[k]).ok_or_else(|| {
            malformed(
                Entity::Edge(t[k]),
                format!("has no face between {c5} and {}", c[k]),
            )
        })?;
    }
    Ok(TriangleStar {
        c4,
        c5,
        c,
        t,
        w,
        ea,
        eb,
        f,
        g,
        h,
    })
}

/// Check the H → I preconditions of REWRITES.md on a valid tissue (the age,
/// length and shrinking rules are the trigger's, see [`sweep`]; distinctness
/// of `C1, C2, C3` holds in every valid tissue and is checked with the shape).
fn h_to_i_preconditions(m: &Mesh, tri: FaceId, s: &TriangleStar) -> Result<(), TransitionError> {
    // Two of the Fij already sharing an edge means C1, C2, C3 share it.
    for k in 0..3 {
        let (p, q) = (s.f[k], s.f[(k + 1) % 3]);
        for &(x, _) in m.face_edges(p) {
            if m.face_edges(q).iter().any(|(y, _)| *y == x) {
                return Err(TransitionError::RingSharesEdge {
                    triangle: tri,
                    edge: x,
                });
            }
        }
    }
    for &face in s.g.iter().chain(s.h.iter()) {
        let sides = m.face_edges(face).len();
        if sides < 4 {
            return Err(TransitionError::NeighbourTooSmall {
                triangle: tri,
                face,
                sides,
            });
        }
    }
    Ok(())
}

/// Check whether [`h_to_i`] would accept the triangle `t` without changing
/// anything (topological preconditions only).
pub fn h_to_i_allowed(mesh: &Mesh, t: FaceId) -> Result<(), TransitionError> {
    let s = triangle_star(mesh, t)?;
    h_to_i_preconditions(mesh, t, &s)
}

/// Replace the triangle `t` by an edge of length `2 l_new` through its centre
/// (REWRITES.md "H → I"). On error the mesh is unchanged.
///
/// Invalidates `t`, its three edges and its three vertices.
pub fn h_to_i(mesh: &mut Mesh, t: FaceId, l_new: f64) -> Result<HToI, TransitionError> {
    let s = triangle_star(mesh, t)?;
    h_to_i_preconditions(mesh, t, &s)?;

    let c = face_centre(mesh, t);
    let dir = match (s.c4, s.c5) {
        (Region::Cell(c4), _) => cell_centre(mesh, c4) - c,
        (Region::Exterior, Region::Cell(c5)) => c - cell_centre(mesh, c5),
        _ => Vec3::zeros(),
    };
    let n = unit(dir).ok_or_else(|| TransitionError::Degenerate {
        entity: Entity::Face(t),
        what: "its centre coincides with the centre of the cell beside it".into(),
    })?;

    mesh.begin();
    let a = mesh.add_vertex(c + l_new * n);
    let b = mesh.add_vertex(c - l_new * n);
    let e = mesh.add_edge(a, b);
    for k in 0..3 {
        re_end(mesh, s.ea[k], s.w[k], a);
        re_end(mesh, s.eb[k], s.w[k], b);
    }
    let mut ok = true;
    for k in 0..3 {
        let fl = relink(mesh, mesh.face_edges(s.f[k]), &[], &[e]);
        let gl = relink(mesh, mesh.face_edges(s.g[k]), &[s.t[k]], &[]);
        let hl = relink(mesh, mesh.face_edges(s.h[k]), &[s.t[k]], &[]);
        match (fl, gl, hl) {
            (Some(fl), Some(gl), Some(hl)) => {
                mesh.set_face_edges(s.f[k], fl);
                mesh.set_face_edges(s.g[k], gl);
                mesh.set_face_edges(s.h[k], hl);
            }
            _ => ok = false,
        }
    }
    if !ok {
        mesh.rollback();
        return Err(malformed(
            Entity::Face(t),
            "a face loop around it could not be relinked",
        ));
    }
    for r in [s.c4, s.c5] {
        if let Region::Cell(cc) = r {
            let fs: Vec<(FaceId, Sign)> = mesh
                .cell_faces(cc)
                .iter()
                .copied()
                .filter(|(f, _)| *f != t)
                .collect();
            mesh.set_cell_faces(cc, fs);
        }
    }
    mesh.remove_face(t);
    for x in s.t {
        mesh.remove_edge(x);
    }
    for v in s.w {
        mesh.remove_vertex(v);
    }

    let mut edges = vec![e];
    edges.extend(s.ea);
    edges.extend(s.eb);
    let mut faces: Vec<FaceId> = Vec::with_capacity(9);
    faces.extend(s.f);
    faces.extend(s.g);
    faces.extend(s.h);
    let cells = real_cells(&[s.c[0], s.c[1], s.c[2], s.c4, s.c5]);
    if let Err(err) = check_local(mesh, &[a, b], &edges, &faces, &cells) {
        mesh.rollback();
        return Err(TransitionError::Check(err));
    }
    mesh.commit();
    Ok(HToI {
        edge: e,
        new_vertices: [a, b],
        changed_faces: [
            s.f[0], s.f[1], s.f[2], s.g[0], s.g[1], s.g[2], s.h[0], s.h[1], s.h[2],
        ],
        changed_edges: [s.ea[0], s.ea[1], s.ea[2], s.eb[0], s.eb[1], s.eb[2]],
    })
}

// ----- local validity --------------------------------------------------------------

/// The invariants of [`crate::mesh::validate`] for the elements a rewrite
/// touched ([`crate::mesh::validate_scope`]): enough to certify the rewrite
/// when the mesh was valid before it.
fn check_local(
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

// ----- triggers --------------------------------------------------------------------

/// Counts of one [`sweep`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SweepReport {
    pub i_to_h: usize,
    pub h_to_i: usize,
    /// Candidates that met the trigger but were rejected by a rule (edges of
    /// triangles are not I → H candidates, so these are the other rules).
    pub rejected: usize,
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

fn triangle_ready(t: &Tissue, f: FaceId, prev: Option<f64>, p: &RearrangementParams) -> bool {
    let m = &t.mesh;
    let loop_ = m.face_edges(f);
    loop_.len() == 3
        && loop_
            .iter()
            .all(|&(e, _)| m.edge_length(e) < p.l_th && t.edge_age(e) > p.min_age)
        && prev.is_some_and(|q| face_area(m, f) < q)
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
        if memo.edges.contains(&e) {
            report.rejected += 1;
            continue;
        }
        match i_to_h(&mut tissue.mesh, e, params.l_new) {
            Ok(r) => {
                report.i_to_h += 1;
                adopt(tissue, lambda, &r.new_edges, &mut draw_tension);
                tissue.adopt_faces(&[r.triangle]);
                touched.mark_edges(&r.new_edges);
                touched.mark_edges(&r.changed_edges);
                touched.mark_faces(&r.changed_faces);
                touched.mark_faces(&[r.triangle]);
            }
            Err(err) => {
                report.rejected += 1;
                if err.is_topological() {
                    memo.edges.push(e);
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
                && triangle_ready(tissue, f, prev_face_area(&tissue.mesh, f), params)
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
        if memo.faces.contains(&f) {
            report.rejected += 1;
            continue;
        }
        match h_to_i(&mut tissue.mesh, f, params.l_new) {
            Ok(r) => {
                report.h_to_i += 1;
                adopt(tissue, lambda, &[r.edge], &mut draw_tension);
                touched.mark_edges(&[r.edge]);
                touched.mark_edges(&r.changed_edges);
                touched.mark_faces(&r.changed_faces);
            }
            Err(err) => {
                report.rejected += 1;
                if err.is_topological() {
                    memo.faces.push(f);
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
    pub fn sweep(
        &mut self,
        tissue: &mut Tissue,
        mech: &Mechanics,
        params: &RearrangementParams,
        lambda: u32,
        draw_tension: impl FnMut(&Tissue, EdgeId) -> f64,
    ) -> SweepReport {
        mech.edges_shorter_than(2.0 * params.l_th, &mut self.short);
        self.triangles.clear();
        for &e in &self.short {
            if tissue.mesh.edge_alive(e) {
                for &f in tissue.mesh.edge_faces(e) {
                    if tissue.mesh.face_edges(f).len() == 3 {
                        self.triangles.push(f);
                    }
                }
            }
        }
        self.triangles.sort_unstable();
        self.triangles.dedup();
        sweep_candidates(
            tissue,
            &self.short,
            &self.triangles,
            |m, e| mech.last_edge_length(m, e),
            |m, f| mech.last_face_area(m, f),
            params,
            lambda,
            &mut self.memo,
            draw_tension,
        )
    }
}
