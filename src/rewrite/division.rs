//! Cell division as a graph rewrite (docs/model.md §5).
//!
//! # The cut
//!
//! A cell is cut by the plane through a point `c` with unit normal `n`. A vertex
//! `v` of the cell has the signed distance `d_v = (r_v − c)·n`; it is *above*
//! when `d_v > 0`. An edge of the cell is cut when its ends lie on opposite
//! sides. The plane is rejected (the mesh is not touched) when
//!
//! * some vertex of the cell lies within `ε` of it (`|d_v| ≤ ε`): the new vertex
//!   on an edge through it would (nearly) coincide with it, a degenerate edge;
//! * it does not cut the cell (every vertex on one side);
//! * the cut is not one simple loop: every cut face must have exactly two cut
//!   edges, and walking from cut edge to cut face to cut edge across the cell's
//!   surface must visit every cut edge in a single cycle `k_0 f_0 k_1 f_1 …
//!   k_{m−1} f_{m−1}` (`f_i` holds `k_i` and `k_{i+1}`);
//!
//! A surface cell's exterior face need not be cut: a plane that misses it
//! leaves it whole on one side, so one daughter is a surface cell and the
//! other a bulk cell (the original code's rule: its `division_geometry`
//! checks only the loop). On a folded surface the radial axis in the plane
//! often leaves the cell through a side face, so this is common there.
//!
//! On a closed genus-0 cell one simple loop splits the surface into two discs
//! (Jordan), one holding the vertices above and the other those below, so each
//! daughter closed by the cleavage face is again a sphere (`V − E + F = 2`).
//!
//! # The rewrite
//!
//! 1. Each cut edge `k_i = (t, h)` gets a new vertex `w_i` at the exact
//!    intersection `r_t + (r_h − r_t)·((c − r_t)·n)/((r_h − r_t)·n)`. Since
//!    `|d_t|, |d_h| > ε`, `w_i` is farther than `ε` from both ends. The edge
//!    keeps its id for the half `(t, w_i)`; a new edge `(w_i, h)` is the other
//!    half. Every face holding `k_i` (the cell's two faces and the one face
//!    between the two neighbouring regions) gets `w_i` in its loop, with both
//!    halves traversed in `k_i`'s old sense.
//! 2. Each cut face `f_i` is split along a new edge `(w_i, w_{i+1})` into its
//!    upper and lower halves. Both halves keep the face's loop direction, so
//!    both keep the face's `Σ` for each side; the upper half keeps the id `f_i`,
//!    the lower half is a new face that the region on `f_i`'s other side (a
//!    neighbour cell, or the exterior) gains with the same `Σ`.
//! 3. The cleavage face is the loop `w_0 … w_{m−1}` of the new edges, oriented
//!    so that its `Σ` is `+1` for the upper daughter and `−1` for the lower.
//! 4. A flood fill over the parent's faces (after the splits) from the upper
//!    halves, never crossing a new edge `(w_i, w_{i+1})`, collects the upper
//!    side; the rest is the lower side. The parent keeps its id for the
//!    **upper** daughter (the side `n` points to); the lower daughter is a new
//!    cell.
//!
//! Counts: vertices `+m`, edges `+2m`, faces `+m+1`, cells `+1`.
//!
//! # Checks after, and all-or-nothing
//!
//! The mutations are journaled ([`Mesh::begin`]); any failed check is undone
//! with [`Mesh::rollback`], which restores every element exactly (slots of the
//! removed new elements join the free lists; the next additions reuse them in
//! the original order). The checks: the two daughters' volumes are positive
//! and add up, within `1e-12` relative, to the volume enclosed by the parent's
//! split surface; a surface parent whose exterior face was cut gives two
//! daughters with exactly one exterior face each, one whose exterior face
//! was not cut one surface and one bulk daughter, a bulk parent two bulk
//! daughters; and a local
//! validation of every element the rewrite touched (the daughters, the
//! neighbours across the cut faces, their faces, edges and vertices) against
//! the invariants of [`crate::mesh::validate`]. Builds with debug assertions
//! (tests) run the full [`crate::mesh::validate`] as well, so there a division
//! of a mesh that was already invalid elsewhere is refused too.
//!
//! **Volume.** No vertex moves, so the region enclosed by the parent's faces
//! is unchanged when those faces are planar: then the daughters' volumes sum to
//! the parent's to rounding. A non-planar face is measured by its fan about
//! its vertex mean; its halves have their own centres, and a face that gains
//! a vertex on an edge has its centre shifted, so on non-planar faces the
//! enclosed volume of the parent (and of the neighbours) changes by an amount
//! of the order of the faces' non-planarity. [`Division::parent_volume`] and
//! [`Division::daughter_volumes`] report both sides.
//!
//! **Precondition.** The journal of [`Mesh`] is not nested: do not call
//! [`divide`] while a transaction of the caller is open.
//!
//! # The random plane
//!
//! [`division_plane`]: the plane passes through the cell's centre (the vertex
//! mean, [`crate::geometry::cell_centre`]) and contains the axis `a` from the
//! spheroid's centre to the cell's centre. Its rotation about `a` is drawn by
//! a [`PlaneRule`] (config key `division.plane`): [`PlaneRule::Cube`], the
//! original code's normal `n = unit(a × w)` with `w` uniform in the cube
//! `[−1, 1]³` (the run's default; docs/fidelity.md), or [`PlaneRule::Uniform`],
//! the isotropic rotation, `n = cos θ u + sin θ w`,
//! `θ ~ U[0, 2π)`, for an orthonormal pair `(u, w)` perpendicular to `a`. If
//! the two centres coincide, `a` is a uniformly random direction.
//! [`divide_random`] redraws the plane up to a given number of times when it
//! is rejected; then the caller postpones the division. [`divide_listed`]
//! tries the cube rule's planes of vectors `w` given in advance instead.

use crate::geometry::{cell_centre, cell_volume, face_area_vector, face_centre};
use crate::mesh::{CellId, EdgeId, FaceId, Mesh, Region, Sign, Vec3, VertexId};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, UnitSphere};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The default near-vertex tolerance `ε = 1e-3 · ℓ_th = 1e-5` (at
/// [`super::transitions::DEFAULT_L_TH`]): small against every length the
/// model resolves, large against rounding.
pub const DEFAULT_EPS: f64 = 1e-3 * super::transitions::DEFAULT_L_TH;

/// The near-vertex tolerance for a given rearrangement threshold: `1e-3 · ℓ_th`.
pub fn near_vertex_eps(l_th: f64) -> f64 {
    1e-3 * l_th
}

/// Relative tolerance of the volume check.
const VOLUME_RTOL: f64 = 1e-12;

/// What a division created and changed. Handles of new elements may be slots
/// of elements removed earlier: give them fresh properties
/// ([`crate::tissue::Tissue::adopt_edges`] etc.).
#[derive(Clone, Debug, PartialEq)]
pub struct Division {
    /// The dividing cell's id, kept by the upper daughter (the side the plane's
    /// normal points to).
    pub parent: CellId,
    /// The new lower daughter.
    pub daughter: CellId,
    /// The new vertices `w_0 … w_{m−1}`, one on each cut edge, in loop order.
    pub new_vertices: Vec<VertexId>,
    /// The `2m` new edges: the new halves `(w_i, head)` of the cut edges
    /// (first `m`, in loop order), then the cleavage face's edges
    /// `(w_i, w_{i+1})`.
    pub new_edges: Vec<EdgeId>,
    /// The `m + 1` new faces: the lower halves of the cut faces (in loop
    /// order), then the cleavage face.
    pub new_faces: Vec<FaceId>,
    /// The face between the two daughters (`Σ = +1` for [`Division::parent`]).
    pub cleavage_face: FaceId,
    /// The cut edges `k_i` in loop order; each keeps its id for its half
    /// `(tail, w_i)`, so its length changed.
    pub cut_edges: Vec<EdgeId>,
    /// The cut faces `f_i` in loop order; each keeps its id for its upper half.
    pub cut_faces: Vec<FaceId>,
    /// The parent's volume before the division.
    pub parent_volume: f64,
    /// The volumes of ([`Division::parent`], [`Division::daughter`]) after it.
    pub daughter_volumes: (f64, f64),
}

/// Why a cell was not divided. In every case the mesh is as before.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DivisionError {
    /// The handle names no live cell.
    #[error("{cell} cannot divide: it is not a live cell")]
    NoSuchCell {
        /// The cell asked for.
        cell: CellId,
    },
    /// A non-finite point, normal or centre, a zero normal, or a bad `eps`.
    #[error("{cell} cannot divide: bad cleavage plane ({why})")]
    BadPlane {
        /// The cell.
        cell: CellId,
        /// What is wrong with the plane.
        why: String,
    },
    /// A vertex of the cell lies within `eps` of the plane.
    #[error(
        "{cell} cannot divide: {vertex} lies {distance:.3e} from the cleavage plane (within eps = {eps:.3e})"
    )]
    NearVertex {
        /// The cell.
        cell: CellId,
        /// Its vertex nearest the plane.
        vertex: VertexId,
        /// That vertex's distance from the plane (`ℓ`).
        distance: f64,
        /// The tolerance ([`near_vertex_eps`]).
        eps: f64,
    },
    /// Every vertex of the cell lies on one side of the plane.
    #[error("{cell} cannot divide: the plane does not cut it (all its vertices lie on one side)")]
    PlaneMissesCell {
        /// The cell.
        cell: CellId,
    },
    /// The cut of the cell's surface is not one loop of at least three edges
    /// (a face cut in other than two edges, several loops, …).
    #[error("{cell} cannot divide: the cut is not one simple loop ({why})")]
    NonSimpleCut {
        /// The cell.
        cell: CellId,
        /// How the cut fails to be one simple loop.
        why: String,
    },
    /// The divided neighbourhood failed the local validity check, and the
    /// division was undone.
    #[error("{cell} division undone: {why}")]
    CheckFailed {
        /// The cell.
        cell: CellId,
        /// The failed check.
        why: String,
    },
    /// [`divide_random`]: every plane drawn was rejected; the caller
    /// postpones the division.
    #[error("{cell} cannot divide: no valid plane in {tries} tries{}", last_reason(.last))]
    NoValidPlane {
        /// The cell.
        cell: CellId,
        /// Planes drawn (`division.max_tries`).
        tries: usize,
        /// The last plane's rejection (`None` if no plane was tried).
        last: Option<Box<DivisionError>>,
    },
}

fn last_reason(last: &Option<Box<DivisionError>>) -> String {
    last.as_ref()
        .map(|e| format!(" (last: {e})"))
        .unwrap_or_default()
}

impl DivisionError {
    /// Whether another plane might succeed (the rest concern the cell or the
    /// arguments themselves).
    pub fn is_plane_specific(&self) -> bool {
        matches!(
            self,
            DivisionError::NearVertex { .. }
                | DivisionError::PlaneMissesCell { .. }
                | DivisionError::NonSimpleCut { .. }
                | DivisionError::CheckFailed { .. }
        )
    }
}

/// A planned cut: everything computed before the mesh is touched.
struct Cut {
    point: Vec3,
    normal: Vec3,
    /// The cell's vertices (sorted) with their signed distances.
    side: Vec<(VertexId, f64)>,
    edges: Vec<EdgeId>,
    faces: Vec<FaceId>,
    parent_volume: f64,
    /// Whether the parent owns an exterior face.
    surface: bool,
    /// Whether its exterior face is among the cut faces (then each daughter
    /// gets a half; else the daughter on its side gets it whole).
    exterior_cut: bool,
}

impl Cut {
    fn distance(&self, v: VertexId) -> Option<f64> {
        self.side
            .binary_search_by_key(&v, |(u, _)| *u)
            .ok()
            .map(|i| self.side[i].1)
    }
    fn above(&self, v: VertexId) -> Option<bool> {
        self.distance(v).map(|d| d > 0.0)
    }
}

fn finite(v: &Vec3) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Cut `cell` by the plane through `point` with normal `normal` (normalised
/// here; it must be non-zero); `eps` is the near-vertex tolerance (see the
/// module docs, [`DEFAULT_EPS`]). On success the parent's id is kept by the
/// upper daughter (the side `normal` points to). On error the mesh is as
/// before.
pub fn divide(
    mesh: &mut Mesh,
    cell: CellId,
    point: Vec3,
    normal: Vec3,
    eps: f64,
) -> Result<Division, DivisionError> {
    let cut = plan(mesh, cell, point, normal, eps)?;
    mesh.begin();
    let result = apply(mesh, cell, &cut).and_then(|d| {
        post_check(mesh, &cut, &d).map_err(|why| DivisionError::CheckFailed { cell, why })?;
        Ok(d)
    });
    match result {
        Ok(d) => {
            mesh.commit();
            Ok(d)
        }
        Err(e) => {
            mesh.rollback();
            Err(e)
        }
    }
}

/// Compute the cut loop, or say why the plane is rejected. Reads only.
fn plan(
    mesh: &Mesh,
    cell: CellId,
    point: Vec3,
    normal: Vec3,
    eps: f64,
) -> Result<Cut, DivisionError> {
    if !mesh.cell_alive(cell) {
        return Err(DivisionError::NoSuchCell { cell });
    }
    let bad = |why: String| DivisionError::BadPlane { cell, why };
    if !finite(&point) || !finite(&normal) {
        return Err(bad(format!(
            "non-finite point {:?} or normal {:?}",
            point.as_slice(),
            normal.as_slice()
        )));
    }
    let len = normal.norm();
    if !(len > 0.0 && len.is_finite()) {
        return Err(bad("zero normal".into()));
    }
    if !(eps >= 0.0 && eps.is_finite()) {
        return Err(bad(format!(
            "eps = {eps} is not a finite non-negative length"
        )));
    }
    let n = normal / len;
    let side: Vec<(VertexId, f64)> = mesh
        .cell_vertices(cell)
        .into_iter()
        .map(|v| (v, (mesh.pos(v) - point).dot(&n)))
        .collect();
    if let Some(&(vertex, d)) = side.iter().min_by(|a, b| a.1.abs().total_cmp(&b.1.abs())) {
        if !d.is_finite() {
            return Err(bad(format!("{vertex} has a non-finite position")));
        }
        if d.abs() <= eps {
            return Err(DivisionError::NearVertex {
                cell,
                vertex,
                distance: d.abs(),
                eps,
            });
        }
    }
    if side.iter().all(|s| s.1 > 0.0) || side.iter().all(|s| s.1 < 0.0) {
        return Err(DivisionError::PlaneMissesCell { cell });
    }
    let mut cut = Cut {
        point,
        normal: n,
        side,
        edges: Vec::new(),
        faces: Vec::new(),
        parent_volume: cell_volume(mesh, cell),
        surface: mesh.is_surface_cell(cell),
        exterior_cut: false,
    };
    let non_simple = |why: String| DivisionError::NonSimpleCut { cell, why };
    let is_cut = |e: EdgeId| -> Result<bool, DivisionError> {
        let ed = mesh.edge(e);
        match (cut.above(ed.tail), cut.above(ed.head)) {
            (Some(a), Some(b)) => Ok(a != b),
            _ => Err(non_simple(format!("{e} has an end outside the cell"))),
        }
    };
    // Cut faces with their two cut edges; cut edge → indices of its cut faces.
    let mut cut_faces: Vec<(FaceId, [EdgeId; 2])> = Vec::new();
    let mut faces_of_edge: BTreeMap<EdgeId, Vec<usize>> = BTreeMap::new();
    for &(f, _) in mesh.cell_faces(cell) {
        let mut ks = Vec::new();
        for &(e, _) in mesh.face_edges(f) {
            if is_cut(e)? {
                ks.push(e);
            }
        }
        match ks.len() {
            0 => {}
            2 => {
                for &k in &ks {
                    faces_of_edge.entry(k).or_default().push(cut_faces.len());
                }
                cut_faces.push((f, [ks[0], ks[1]]));
            }
            k => return Err(non_simple(format!("{f} has {k} cut edges (2 expected)"))),
        }
    }
    for (e, fs) in &faces_of_edge {
        if fs.len() != 2 {
            return Err(non_simple(format!(
                "{e} lies in {} cut faces of the cell",
                fs.len()
            )));
        }
    }
    // Walk the cycle from the lowest cut edge (deterministic).
    let Some((&k0, fs0)) = faces_of_edge.iter().next() else {
        return Err(DivisionError::PlaneMissesCell { cell });
    };
    let (mut k, mut fi) = (k0, fs0[0]);
    loop {
        cut.edges.push(k);
        cut.faces.push(cut_faces[fi].0);
        let [a, b] = cut_faces[fi].1;
        k = if a == k { b } else { a };
        if k == k0 {
            break;
        }
        let fs = &faces_of_edge[&k];
        fi = if fs[0] == fi { fs[1] } else { fs[0] };
        if cut.edges.len() > faces_of_edge.len() {
            return Err(non_simple("the walk does not close".into()));
        }
    }
    if cut.edges.len() != faces_of_edge.len() {
        return Err(non_simple(format!(
            "{} cut edges form several loops (the first has {})",
            faces_of_edge.len(),
            cut.edges.len()
        )));
    }
    if cut.edges.len() < 3 {
        return Err(non_simple(format!(
            "the loop has only {} edges",
            cut.edges.len()
        )));
    }
    cut.exterior_cut = mesh.exterior_faces_of(cell).any(|f| cut.faces.contains(&f));
    Ok(cut)
}

/// Carry out the planned cut (journaled by the caller).
fn apply(mesh: &mut Mesh, cell: CellId, cut: &Cut) -> Result<Division, DivisionError> {
    let internal = |why: String| DivisionError::CheckFailed { cell, why };
    let m = cut.edges.len();
    let (c, n) = (cut.point, cut.normal);
    let mut w = Vec::with_capacity(m);
    let mut new_edges = Vec::with_capacity(2 * m);

    // 1. Split every cut edge at its intersection with the plane.
    for &k in &cut.edges {
        let ed = mesh.edge(k);
        let (r1, r2) = (mesh.pos(ed.tail), mesh.pos(ed.head));
        let p = r1 + (r2 - r1) * ((c - r1).dot(&n) / (r2 - r1).dot(&n));
        let wk = mesh.add_vertex(p);
        let faces = mesh.edge_faces(k).to_vec();
        mesh.set_edge_ends(k, ed.tail, wk);
        let k2 = mesh.add_edge(wk, ed.head);
        for f in faces {
            let mut l = mesh.face_edges(f).to_vec();
            let Some(i) = l.iter().position(|(e, _)| *e == k) else {
                return Err(internal(format!(
                    "{f} is listed by {k} but does not hold it"
                )));
            };
            let halves = match l[i].1 {
                Sign::Pos => [(k, Sign::Pos), (k2, Sign::Pos)],
                Sign::Neg => [(k2, Sign::Neg), (k, Sign::Neg)],
            };
            l.splice(i..=i, halves);
            mesh.set_face_edges(f, l);
        }
        w.push(wk);
        new_edges.push(k2);
    }

    // 2. Split every cut face along (w_i, w_{i+1}).
    let sigma_parent = |mesh: &Mesh, f: FaceId| mesh.face_sign_in(f, Region::Cell(cell));
    let mut new_faces = Vec::with_capacity(m + 1);
    let mut lower_halves = Vec::with_capacity(m);
    let mut upper_dir = None; // the direction in which the upper daughter uses (w_0, w_1)
    let mut chords = Vec::with_capacity(m);
    for i in 0..m {
        let f = cut.faces[i];
        let (wa, wb) = (w[i], w[(i + 1) % m]);
        let verts = mesh.face_vertices(f).to_vec();
        let l = mesh.face_edges(f).to_vec();
        let len = l.len();
        let (Some(a), Some(b)) = (
            verts.iter().position(|&v| v == wa),
            verts.iter().position(|&v| v == wb),
        ) else {
            return Err(internal(format!("{f} lacks a new vertex of its cut edges")));
        };
        let chain = |from: usize, to: usize| {
            let mut out = Vec::new();
            let mut j = from;
            while j != to {
                out.push(l[j]);
                j = (j + 1) % len;
            }
            out
        };
        let chord = mesh.add_edge(wa, wb);
        let mut half_ab = chain(a, b); // w_i → … → w_{i+1}
        half_ab.push((chord, Sign::Neg));
        let mut half_ba = chain(b, a); // w_{i+1} → … → w_i
        half_ba.push((chord, Sign::Pos));
        // The vertex after w_i is an old vertex: the far end of a half of k_i.
        let Some(ab_above) = cut.above(verts[(a + 1) % len]) else {
            return Err(internal(format!(
                "{f}: the vertex after the new one is not the cell's"
            )));
        };
        let (upper, lower, chord_sign) = if ab_above {
            (half_ab, half_ba, Sign::Neg)
        } else {
            (half_ba, half_ab, Sign::Pos)
        };
        let Some(sf) = sigma_parent(mesh, f) else {
            return Err(internal(format!("{f} does not bound the dividing cell")));
        };
        if i == 0 {
            upper_dir = Some(chord_sign.times(sf));
        }
        let others: Vec<(CellId, Sign)> = mesh
            .face_cells(f)
            .iter()
            .copied()
            .filter(|(x, _)| *x != cell)
            .collect();
        mesh.set_face_edges(f, upper);
        let g = mesh.add_face(lower);
        for (nb, s) in others {
            let mut fs = mesh.cell_faces(nb).to_vec();
            let at = fs
                .iter()
                .position(|(x, _)| *x == f)
                .map_or(fs.len(), |p| p + 1);
            fs.insert(at, (g, s));
            mesh.set_cell_faces(nb, fs);
        }
        lower_halves.push((g, sf));
        new_faces.push(g);
        chords.push(chord);
    }

    // 3. The cleavage face, Σ = +1 for the upper daughter: the upper daughter
    // uses the chord (w_0, w_1) in direction `upper_dir`, so the cleavage face
    // must use it against that.
    let forward: Vec<(EdgeId, Sign)> = chords.iter().map(|&e| (e, Sign::Pos)).collect();
    let cleave_loop = if upper_dir == Some(Sign::Neg) {
        forward
    } else {
        chords.iter().rev().map(|&e| (e, Sign::Neg)).collect()
    };
    let cleavage_face = mesh.add_face(cleave_loop);
    new_faces.push(cleavage_face);
    new_edges.extend_from_slice(&chords);

    // 4. Flood fill from the upper halves over the parent's split surface,
    // never crossing a chord.
    let mut surface: Vec<(FaceId, Sign)> = mesh.cell_faces(cell).to_vec();
    surface.extend_from_slice(&lower_halves);
    let mut upper_side = vec![false; surface.len()];
    let mut stack: Vec<usize> = Vec::new();
    for (j, (f, _)) in surface.iter().enumerate() {
        if cut.faces.contains(f) {
            upper_side[j] = true;
            stack.push(j);
        }
    }
    while let Some(j) = stack.pop() {
        for &(e, _) in mesh.face_edges(surface[j].0) {
            if chords.contains(&e) {
                continue;
            }
            for &g in mesh.edge_faces(e) {
                if let Some(q) = surface.iter().position(|(x, _)| *x == g) {
                    if !upper_side[q] {
                        upper_side[q] = true;
                        stack.push(q);
                    }
                }
            }
        }
    }
    let mut upper_faces = Vec::new();
    let mut lower_faces = Vec::new();
    for (j, &(f, s)) in surface.iter().enumerate() {
        // Each old vertex must lie on its face's side of the plane.
        for &v in mesh.face_vertices(f) {
            if let Some(above) = cut.above(v) {
                if above != upper_side[j] {
                    return Err(internal(format!(
                        "the flood fill put {f} on the wrong side of {v}"
                    )));
                }
            }
        }
        if upper_side[j] {
            upper_faces.push((f, s));
        } else {
            lower_faces.push((f, s));
        }
    }
    upper_faces.push((cleavage_face, Sign::Pos));
    lower_faces.push((cleavage_face, Sign::Neg));
    mesh.set_cell_faces(cell, upper_faces);
    let daughter = mesh.add_cell(lower_faces);

    Ok(Division {
        parent: cell,
        daughter,
        new_vertices: w,
        new_edges,
        new_faces,
        cleavage_face,
        cut_edges: cut.edges.clone(),
        cut_faces: cut.faces.clone(),
        parent_volume: cut.parent_volume,
        daughter_volumes: (cell_volume(mesh, cell), cell_volume(mesh, daughter)),
    })
}

/// The volume enclosed by a closed set of signed faces (as [`cell_volume`]).
fn enclosed_volume(mesh: &Mesh, faces: &[(FaceId, Sign)]) -> f64 {
    let Some(&(f0, _)) = faces.first() else {
        return 0.0;
    };
    let o = face_centre(mesh, f0);
    faces
        .iter()
        .map(|&(f, s)| s.f() * (face_centre(mesh, f) - o).dot(&face_area_vector(mesh, f).1))
        .sum::<f64>()
        / 3.0
}

fn post_check(mesh: &Mesh, cut: &Cut, d: &Division) -> Result<(), String> {
    let (va, vb) = d.daughter_volumes;
    for (c, v) in [(d.parent, va), (d.daughter, vb)] {
        if v.is_nan() || v <= 0.0 {
            return Err(format!("daughter {c} has non-positive volume {v:.6e}"));
        }
    }
    // The parent's split surface = both daughters without the cleavage face.
    let surface: Vec<(FaceId, Sign)> = mesh
        .cell_faces(d.parent)
        .iter()
        .chain(mesh.cell_faces(d.daughter))
        .copied()
        .filter(|(f, _)| *f != d.cleavage_face)
        .collect();
    let vs = enclosed_volume(mesh, &surface);
    if (va + vb - vs).abs() > VOLUME_RTOL * vs.abs() {
        return Err(format!(
            "daughter volumes {va:.15e} + {vb:.15e} differ from the enclosed {vs:.15e}"
        ));
    }
    // Exterior faces of (parent, daughter): one each when the exterior face
    // was cut, one in all when it went whole to one side, none in the bulk.
    let k = [d.parent, d.daughter].map(|c| mesh.exterior_faces_of(c).count());
    let ok = match (cut.surface, cut.exterior_cut) {
        (true, true) => k == [1, 1],
        (true, false) => k == [1, 0] || k == [0, 1],
        (false, _) => k == [0, 0],
    };
    if !ok {
        return Err(format!(
            "daughters {} and {} have {} and {} exterior faces (parent surface: {}, its exterior face cut: {})",
            d.parent, d.daughter, k[0], k[1], cut.surface, cut.exterior_cut
        ));
    }
    check_local(mesh, d)?;
    if cfg!(debug_assertions) {
        crate::mesh::validate(mesh).map_err(|e| format!("validation: {e}"))?;
    }
    Ok(())
}

fn push_unique<T: PartialEq>(v: &mut Vec<T>, x: T) {
    if !v.contains(&x) {
        v.push(x);
    }
}

/// The invariants of [`crate::mesh::validate`] for the elements a division
/// touched ([`crate::mesh::validate_scope`]): the faces of both daughters and
/// of the new and cut edges, their cells, edges and vertices.
fn check_local(mesh: &Mesh, d: &Division) -> Result<(), String> {
    let mut faces: Vec<FaceId> = Vec::new();
    for c in [d.parent, d.daughter] {
        for &(f, _) in mesh.cell_faces(c) {
            push_unique(&mut faces, f);
        }
    }
    for &e in d.new_edges.iter().chain(&d.cut_edges) {
        for &f in mesh.edge_faces(e) {
            push_unique(&mut faces, f);
        }
    }
    let mut cells: Vec<CellId> = vec![d.parent, d.daughter];
    let mut edges: Vec<EdgeId> = Vec::new();
    let mut verts: Vec<VertexId> = Vec::new();
    for &f in &faces {
        if !mesh.face_alive(f) {
            return Err(format!("{f} is dead"));
        }
        for &(c, _) in mesh.face_cells(f) {
            push_unique(&mut cells, c);
        }
        for &(e, _) in mesh.face_edges(f) {
            push_unique(&mut edges, e);
        }
    }
    for &e in &edges {
        if !mesh.edge_alive(e) {
            return Err(format!("an affected face uses dead {e}"));
        }
        let ed = mesh.edge(e);
        push_unique(&mut verts, ed.tail);
        push_unique(&mut verts, ed.head);
    }

    let scope = crate::mesh::Scope::Elements {
        vertices: &verts,
        edges: &edges,
        faces: &faces,
        cells: &cells,
    };
    crate::mesh::validate_scope(mesh, scope, crate::mesh::ValidateOptions::default())
        .map_err(|e| e.to_string())
}

/// An orthonormal pair perpendicular to the unit vector `a`.
fn perpendicular_pair(a: &Vec3) -> (Vec3, Vec3) {
    // Cross with the coordinate axis least aligned with `a` (well conditioned).
    let i = a.iamin();
    let mut e = Vec3::zeros();
    e[i] = 1.0;
    let u = a.cross(&e).normalize();
    let w = a.cross(&u);
    (u, w)
}

/// How the cleavage plane's rotation about the radial axis `a` is drawn
/// (config key `division.plane`; docs/fidelity.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlaneRule {
    /// The original code's (`cell.division_geometry`): normal `a × w` with
    /// `w` uniform in the cube `[−1, 1]³` (redrawn in the null event
    /// `a × w = 0`). The rotation is not uniform: it favours the directions
    /// of the cube's diagonals as seen along `a`.
    #[default]
    Cube,
    /// The rotation uniform about `a`: `n = cos θ u + sin θ w`, `θ ~ U[0, 2π)`.
    Uniform,
}

/// A random cleavage plane of `cell` (see the module docs): through its
/// centre, containing the axis from `spheroid_centre`, rotated about that
/// axis as `rule` draws it. Returns `(point, unit normal)`.
pub fn division_plane<R: Rng + ?Sized>(
    mesh: &Mesh,
    cell: CellId,
    spheroid_centre: Vec3,
    rule: PlaneRule,
    rng: &mut R,
) -> Result<(Vec3, Vec3), DivisionError> {
    let (c, axis) = centre_and_axis(mesh, cell, spheroid_centre)?;
    let axis = axis.unwrap_or_else(|| {
        let [x, y, z]: [f64; 3] = UnitSphere.sample(rng);
        Vec3::new(x, y, z)
    });
    match rule {
        PlaneRule::Uniform => {
            let (u, w) = perpendicular_pair(&axis);
            let theta = rng.random::<f64>() * std::f64::consts::TAU;
            Ok((c, u * theta.cos() + w * theta.sin()))
        }
        PlaneRule::Cube => loop {
            let w = Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            if let Some(n) = cube_normal(&axis, &w) {
                break Ok((c, n));
            }
        },
    }
}

/// The cell's centre and the unit axis from the spheroid's centre to it
/// (`None` when the two centres coincide to rounding).
fn centre_and_axis(
    mesh: &Mesh,
    cell: CellId,
    spheroid_centre: Vec3,
) -> Result<(Vec3, Option<Vec3>), DivisionError> {
    if !mesh.cell_alive(cell) {
        return Err(DivisionError::NoSuchCell { cell });
    }
    let c = cell_centre(mesh, cell);
    if !finite(&c) || !finite(&spheroid_centre) {
        return Err(DivisionError::BadPlane {
            cell,
            why: "non-finite cell or spheroid centre".into(),
        });
    }
    let d = c - spheroid_centre;
    let len = d.norm();
    Ok((c, (len > 1e-12 * (1.0 + c.norm())).then(|| d / len)))
}

/// The cube rule's normal `unit(a × w)` (`None` in the null event `a × w = 0`).
fn cube_normal(axis: &Vec3, w: &Vec3) -> Option<Vec3> {
    let n = axis.cross(w);
    let len = n.norm();
    (len > 1e-12).then(|| n / len)
}

/// Divide `cell` by a random plane drawn by `rule` ([`division_plane`]),
/// redrawing it up to `max_tries` times while the plane is rejected. Then
/// [`DivisionError::NoValidPlane`] (with the last rejection): the caller
/// postpones the division. The mesh is unchanged on every error.
pub fn divide_random<R: Rng + ?Sized>(
    mesh: &mut Mesh,
    cell: CellId,
    spheroid_centre: Vec3,
    rule: PlaneRule,
    rng: &mut R,
    max_tries: usize,
    eps: f64,
) -> Result<Division, DivisionError> {
    divide_trying(mesh, cell, max_tries, eps, |mesh, _| {
        division_plane(mesh, cell, spheroid_centre, rule, rng)
    })
    .map(|(d, _)| d)
}

/// Divide `cell` by the planes of the vectors `ws`, tried in order: each the
/// plane of [`PlaneRule::Cube`] (through the cell's centre, normal
/// `unit(a × w)`) with `w` given instead of drawn (a
/// [`crate::biology::proliferation::DecisionList`]'s tries). Returns the
/// division and the index of the vector taken, or, when every one is
/// rejected, [`DivisionError::NoValidPlane`]; [`DivisionError::BadPlane`]
/// when the cell has no radial axis (its centre is the spheroid's) or a `w`
/// is parallel to it. The mesh is unchanged on every error.
pub fn divide_listed(
    mesh: &mut Mesh,
    cell: CellId,
    spheroid_centre: Vec3,
    ws: &[Vec3],
    eps: f64,
) -> Result<(Division, usize), DivisionError> {
    divide_trying(mesh, cell, ws.len(), eps, |mesh, k| {
        let bad = |why: &str| DivisionError::BadPlane {
            cell,
            why: why.into(),
        };
        let (c, axis) = centre_and_axis(mesh, cell, spheroid_centre)?;
        let axis = axis.ok_or_else(|| bad("its centre is the spheroid's: no radial axis"))?;
        let n =
            cube_normal(&axis, &ws[k]).ok_or_else(|| bad("w is parallel to the radial axis"))?;
        Ok((c, n))
    })
}

/// Divide `cell` by the planes `plane(mesh, k)`, `k = 0, 1, …`, until one is
/// accepted (returned with its `k`) or `tries` were rejected.
fn divide_trying(
    mesh: &mut Mesh,
    cell: CellId,
    tries: usize,
    eps: f64,
    mut plane: impl FnMut(&Mesh, usize) -> Result<(Vec3, Vec3), DivisionError>,
) -> Result<(Division, usize), DivisionError> {
    let mut last = None;
    for k in 0..tries {
        let (p, n) = plane(mesh, k)?;
        match divide(mesh, cell, p, n, eps) {
            Ok(d) => return Ok((d, k)),
            Err(e) if e.is_plane_specific() => last = Some(Box::new(e)),
            Err(e) => return Err(e),
        }
    }
    Err(DivisionError::NoValidPlane { cell, tries, last })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    use crate::testkit::fixture50_mesh as aggregate;

    /// A successful division of the first cell by a random plane.
    fn divided() -> (Mesh, Division, Vec3, Vec3) {
        let mut m = aggregate();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
        let c = CellId::from_idx(0);
        let o = crate::geometry::tissue_centre(&m);
        for _ in 0..20 {
            let (p, n) = division_plane(&m, c, o, PlaneRule::Uniform, &mut rng).unwrap();
            if let Ok(d) = divide(&mut m, c, p, n, DEFAULT_EPS) {
                return (m, d, p, n);
            }
        }
        panic!("no plane divided cell 0");
    }

    #[test]
    fn perpendicular_pairs_are_orthonormal() {
        for a in [Vec3::x(), Vec3::new(0.3, -0.2, 0.9).normalize(), -Vec3::z()] {
            let (u, w) = perpendicular_pair(&a);
            for (x, y) in [(u, a), (w, a), (u, w)] {
                assert!(x.dot(&y).abs() < 1e-15);
            }
            assert!((u.norm() - 1.0).abs() < 1e-15 && (w.norm() - 1.0).abs() < 1e-15);
        }
    }

    #[test]
    fn the_parent_keeps_the_upper_side_and_the_new_vertices_lie_on_the_plane() {
        let (m, d, p, n) = divided();
        for &w in &d.new_vertices {
            assert!((m.pos(w) - p).dot(&n).abs() < 1e-12);
        }
        for (c, sign) in [(d.parent, 1.0), (d.daughter, -1.0)] {
            for v in m.cell_vertices(c) {
                if !d.new_vertices.contains(&v) {
                    assert!(sign * (m.pos(v) - p).dot(&n) > DEFAULT_EPS, "{c}: {v}");
                }
            }
        }
        assert_eq!(
            m.face_sign_in(d.cleavage_face, Region::Cell(d.parent)),
            Some(Sign::Pos)
        );
        assert_eq!(
            m.face_sign_in(d.cleavage_face, Region::Cell(d.daughter)),
            Some(Sign::Neg)
        );
        // The cleavage face's normal points out of the upper daughter: along −n.
        assert!(face_area_vector(&m, d.cleavage_face).1.dot(&n) < 0.0);
        check_local(&m, &d).unwrap();
    }

    #[test]
    fn the_local_check_catches_a_wrong_sign_and_an_open_cell() {
        let (mut m, d, _, _) = divided();
        let good = m.cell_faces(d.daughter).to_vec();
        let mut flipped = good.clone();
        let last = flipped.len() - 1;
        flipped[last].1 = flipped[last].1.flip();
        m.set_cell_faces(d.daughter, flipped);
        assert!(check_local(&m, &d).is_err());
        m.set_cell_faces(d.daughter, good[1..].to_vec());
        assert!(check_local(&m, &d).is_err());
        m.set_cell_faces(d.daughter, good);
        check_local(&m, &d).unwrap();
    }

    #[test]
    fn errors_name_the_cell() {
        let c = CellId::from_idx(7);
        let e = DivisionError::NoValidPlane {
            cell: c,
            tries: 3,
            last: Some(Box::new(DivisionError::PlaneMissesCell { cell: c })),
        };
        let s = e.to_string();
        assert!(
            s.starts_with("cell 7 cannot divide: no valid plane in 3 tries (last: cell 7"),
            "{s}"
        );
        assert!(!e.is_plane_specific());
        assert_eq!(
            near_vertex_eps(crate::rewrite::transitions::DEFAULT_L_TH),
            DEFAULT_EPS
        );
    }
}
