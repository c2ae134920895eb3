//! I → H and H → I (docs/model.md §6) on the published aggregate and
//! on small hand-built configurations for the rarer rejection rules.

use proptest::prelude::*;
use spheroid::geometry::{cell_volume, face_area, face_centre};
use spheroid::io::vt3d;
use spheroid::mesh::{
    validate, CellId, EdgeId, Entity, FaceId, Mesh, Region, Sign, Vec3, VertexId,
};
use spheroid::rewrite::{
    h_to_i, i_to_h, i_to_h_allowed, RearrangementParams, Rearranger, SweepReport, TransitionError,
};
use spheroid::tissue::Tissue;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::OnceLock;

const L_TH: f64 = 0.01;
const L_NEW: f64 = 0.001;
const KAPPA: f64 = 100.0;

fn load() -> Mesh {
    static MESH: OnceLock<Mesh> = OnceLock::new();
    MESH.get_or_init(spheroid::testkit::fixture50_mesh).clone()
}

/// Move the ends of `e` symmetrically towards its midpoint to length `len`.
fn shrink_edge(m: &mut Mesh, e: EdgeId, len: f64) {
    let ed = m.edge(e);
    let (pa, pb) = (m.pos(ed.tail), m.pos(ed.head));
    let mid = 0.5 * (pa + pb);
    let d = (pb - pa).normalize();
    m.set_pos(ed.tail, mid - 0.5 * len * d);
    m.set_pos(ed.head, mid + 0.5 * len * d);
}

/// Scale a face's vertices about its centre so that its longest edge is `len`.
fn shrink_face(m: &mut Mesh, f: FaceId, len: f64) {
    let c = face_centre(m, f);
    let longest = m
        .face_edges(f)
        .iter()
        .map(|&(e, _)| m.edge_length(e))
        .fold(0.0, f64::max);
    let s = len / longest;
    for v in m.face_vertices(f).to_vec() {
        let p = m.pos(v);
        m.set_pos(v, c + s * (p - c));
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    /// Neither the edge nor its ends touch the exterior.
    Bulk,
    /// The edge lies in the surface (X is one of its three regions).
    InSurface,
    /// The edge goes inward from a surface vertex (X is C4 or C5).
    OneEndOnSurface,
    /// Both ends on the surface, the edge inside (C4 = C5 = X).
    BothEndsOnSurface,
}

fn kind(m: &Mesh, e: EdgeId) -> Kind {
    if m.edge_regions(e).contains(&Region::Exterior) {
        return Kind::InSurface;
    }
    let ed = m.edge(e);
    let n = [ed.tail, ed.head]
        .iter()
        .filter(|&&v| m.vertex_regions(v).contains(&Region::Exterior))
        .count();
    [Kind::Bulk, Kind::OneEndOnSurface, Kind::BothEndsOnSurface][n]
}

// ----- canonical form -------------------------------------------------------------

/// A vertex's canonical label: the sorted four regions that meet at it
/// (cells keep their ids through a rearrangement; the exterior is X).
type Label = Vec<Region>;

/// The incidence structure up to renumbering of vertices, edges and faces:
/// each face as its pair of regions with its cyclic vertex sequence in
/// canonical labels, read in the orientation that points out of the lower
/// region and started at the smallest label; each edge as its pair of labels;
/// each cell as its sorted neighbour regions.
#[derive(Debug, PartialEq, Eq)]
struct Canon {
    counts: [usize; 4],
    faces: BTreeSet<([Region; 2], Vec<Label>)>,
    edges: BTreeSet<(Label, Label)>,
    cells: BTreeMap<CellId, Vec<Region>>,
}

fn canon(m: &Mesh) -> Canon {
    let mut label: BTreeMap<VertexId, Label> = BTreeMap::new();
    for v in m.vertices() {
        label.insert(v, m.vertex_regions(v));
    }
    let distinct: BTreeSet<&Label> = label.values().collect();
    assert_eq!(
        distinct.len(),
        label.len(),
        "vertex labels are not unique: the canonical form needs another labelling"
    );
    let mut faces = BTreeSet::new();
    for f in m.faces() {
        let [(r0, s0), (r1, s1)] = m.face_regions(f).unwrap();
        let (key, s) = if r0 <= r1 {
            ([r0, r1], s0)
        } else {
            ([r1, r0], s1)
        };
        let mut seq: Vec<Label> = m
            .face_vertices(f)
            .iter()
            .map(|v| label[v].clone())
            .collect();
        if s == Sign::Neg {
            seq.reverse();
        }
        let k = (0..seq.len()).min_by(|&i, &j| seq[i].cmp(&seq[j])).unwrap();
        seq.rotate_left(k);
        assert!(faces.insert((key, seq)), "two faces between {key:?}");
    }
    let mut edges = BTreeSet::new();
    for e in m.edges() {
        let ed = m.edge(e);
        let (a, b) = (label[&ed.tail].clone(), label[&ed.head].clone());
        edges.insert(if a <= b { (a, b) } else { (b, a) });
    }
    let mut cells = BTreeMap::new();
    for c in m.cells() {
        let mut nb: Vec<Region> = m.cell_neighbors(c).into_iter().map(|(r, _)| r).collect();
        nb.sort();
        cells.insert(c, nb);
    }
    Canon {
        counts: [m.n_vertices(), m.n_edges(), m.n_faces(), m.n_cells()],
        faces,
        edges,
        cells,
    }
}

// ----- energy ---------------------------------------------------------------------

/// W = Σ Γ A_f + κ Σ (V − V0)² + Σ γ L_e with Γ = 1, V0 = 1, κ = 100, γ = 1.
fn energy(m: &Mesh) -> f64 {
    let a: f64 = m.faces().map(|f| face_area(m, f)).sum();
    let v: f64 = m.cells().map(|c| (cell_volume(m, c) - 1.0).powi(2)).sum();
    let l: f64 = m.edges().map(|e| m.edge_length(e)).sum();
    a + KAPPA * v + l
}

fn perimeter(m: &Mesh, f: FaceId) -> f64 {
    m.face_edges(f).iter().map(|&(e, _)| m.edge_length(e)).sum()
}

/// A bound on |ΔW| for a rewrite at the junction point `o` whose new
/// vertices lie within `delta` of every removed one (an O(ℓ_th) move).
///
/// * Lengths: the removed and added edges, plus `delta` per re-ended edge.
/// * A changed face: moving the fan centre by Δc changes each fan triangle by
///   ½|Δc × side|, so by ½|Δc| P' in all; replacing a vertex by one or two
///   points within δ, about a fixed centre, by at most 2δ(R + δ) (R the
///   largest centre–vertex distance); at most two vertices are replaced.
/// * Removed or added small faces: their areas.
/// * A cell's volume, in divergence form about `o` (closed cells: any
///   reference point): a changed face contributes ⅓|(c'−o)·a' − (c−o)·a| ≤
///   ⅓(|Δc| A' + |c − o| |Δa|), where the vector area a does not depend on
///   the fan centre and moves by |Δa| ≤ 2δ(P + P'); a removed or added face
///   ⅓|c − o| A. The pressure term moves by κ dV (2|V − 1| + dV).
///
/// The face centre is the vertex mean (docs/model.md §1), so a face that gains or
/// loses a vertex has its centre moved by O(size/n) whatever ℓ_th; on
/// non-planar faces that part of ΔW does not shrink with ℓ_th (see
/// `energy_change_scales_with_the_threshold`). The bound therefore takes the
/// measured centre shifts |Δc_f| as input; every other term is O(δ).
struct Local {
    faces: Vec<FaceId>,
    cells: Vec<CellId>,
    gone_edges: Vec<EdgeId>,
    gone_faces: Vec<FaceId>,
    re_ended: usize,
}

fn radius(m: &Mesh, f: FaceId) -> f64 {
    let c = face_centre(m, f);
    m.face_vertices(f)
        .iter()
        .map(|&v| (m.pos(v) - c).norm())
        .fold(0.0, f64::max)
}

#[allow(clippy::too_many_arguments)]
fn bound(
    before: &Mesh,
    after: &Mesh,
    l: &Local,
    new_edges: &[EdgeId],
    new_faces: &[FaceId],
    o: Vec3,
    delta: f64,
) -> f64 {
    let mut b = 0.0;
    b += l
        .gone_edges
        .iter()
        .map(|&e| before.edge_length(e))
        .sum::<f64>();
    b += new_edges.iter().map(|&e| after.edge_length(e)).sum::<f64>();
    b += l.re_ended as f64 * delta;
    let dc = |f: FaceId| (face_centre(after, f) - face_centre(before, f)).norm();
    for &f in &l.faces {
        let r = radius(before, f).max(radius(after, f));
        b += 0.5 * dc(f) * perimeter(after, f) + 2.0 * 2.0 * delta * (r + delta);
    }
    b += l
        .gone_faces
        .iter()
        .map(|&f| face_area(before, f))
        .sum::<f64>();
    b += new_faces.iter().map(|&f| face_area(after, f)).sum::<f64>();
    let borders = |m: &Mesh, f: FaceId, c: CellId| m.face_cells(f).iter().any(|(x, _)| *x == c);
    let arm = |m: &Mesh, f: FaceId| (face_centre(m, f) - o).norm();
    for &c in &l.cells {
        let mut dv = 0.0;
        for &f in &l.faces {
            if borders(before, f, c) {
                let da = 2.0 * delta * (perimeter(before, f) + perimeter(after, f));
                let r = arm(before, f).max(arm(after, f));
                dv += (dc(f) * face_area(after, f) + r * da) / 3.0;
            }
        }
        for &f in &l.gone_faces {
            if borders(before, f, c) {
                dv += arm(before, f) * face_area(before, f) / 3.0;
            }
        }
        for &f in new_faces {
            if borders(after, f, c) {
                dv += arm(after, f) * face_area(after, f) / 3.0;
            }
        }
        b += KAPPA * dv * (2.0 * (cell_volume(before, c) - 1.0).abs() + dv);
    }
    b
}

/// Every cell keeps at most one exterior face, and every cell other than
/// `except` keeps its surface status.
fn assert_exterior_kept(before: &Mesh, after: &Mesh, except: &[Region], what: &str) {
    for c in after.cells() {
        let n = after.exterior_faces_of(c).count();
        assert!(n <= 1, "{what}: {c} has {n} exterior faces");
        if !except.contains(&Region::Cell(c)) {
            assert_eq!(
                before.is_surface_cell(c),
                after.is_surface_cell(c),
                "{what}: {c} changed surface status"
            );
        }
    }
}

fn real(rs: &[Region]) -> Vec<CellId> {
    let mut v: Vec<CellId> = rs.iter().filter_map(|r| r.cell()).collect();
    v.sort();
    v.dedup();
    v
}

/// The fourth region at end `v` of edge `e`, computed independently.
fn fourth(m: &Mesh, e: EdgeId, v: VertexId) -> Region {
    let around = m.edge_regions(e);
    let rest: Vec<Region> = m
        .vertex_regions(v)
        .into_iter()
        .filter(|r| !around.contains(r))
        .collect();
    assert_eq!(rest.len(), 1);
    rest[0]
}

/// Whether the I → H preconditions (docs/model.md §6) hold, decided from scratch.
fn expect_i_to_h_allowed(m: &Mesh, e: EdgeId) -> bool {
    let ed = m.edge(e);
    let (c4, c5) = (fourth(m, e, ed.tail), fourth(m, e, ed.head));
    let share = match (c4, c5) {
        (Region::Exterior, Region::Exterior) => true,
        _ => m.faces().any(|f| {
            let [(a, _), (b, _)] = m.face_regions(f).unwrap();
            (a == c4 && b == c5) || (a == c5 && b == c4)
        }),
    };
    let tri = m.edge_faces(e).iter().any(|&f| m.face_edges(f).len() == 3);
    c4 != c5 && !share && !tri
}

// ----- round trips ----------------------------------------------------------------

/// One I → H on `e` (already shrunk) with all the per-transition checks; then
/// H → I on the new triangle must restore the topology. Returns the mesh after
/// I → H, or None if I → H was (correctly) rejected.
fn check_i_to_h_round_trip(m0: &Mesh, e: EdgeId, stats: &mut Stats) -> Option<(Mesh, FaceId)> {
    let mut m = m0.clone();
    let before = canon(&m);
    let bytes = vt3d::to_string(&m);
    let w0 = energy(&m);
    let ed = m.edge(e);
    let (pa, pb) = (m.pos(ed.tail), m.pos(ed.head));
    let len = m.edge_length(e);
    let faces: Vec<FaceId> = {
        let mut v: Vec<FaceId> = m.vertex_faces(ed.tail);
        v.extend(m.vertex_faces(ed.head));
        v.sort();
        v.dedup();
        v
    };
    let regions = {
        let mut r = m.vertex_regions(ed.tail);
        r.extend(m.vertex_regions(ed.head));
        r
    };
    let (c4, c5) = (fourth(&m, e, ed.tail), fourth(&m, e, ed.head));
    let centres: Vec<(FaceId, Vec3)> = m
        .edge_faces(e)
        .iter()
        .map(|&f| (f, face_centre(&m, f)))
        .collect();
    let expect_ok = expect_i_to_h_allowed(&m, e);
    match i_to_h(&mut m, e, L_NEW) {
        Err(err) => {
            assert!(!expect_ok, "{e}: rejected although allowed: {err}");
            assert_eq!(
                vt3d::to_string(&m),
                bytes,
                "{e}: rejection changed the mesh"
            );
            stats.rejected += 1;
            None
        }
        Ok(r) => {
            assert!(expect_ok, "{e}: accepted although a precondition fails");
            validate(&m).unwrap_or_else(|err| panic!("I→H on {e}: {err}"));
            assert_exterior_kept(m0, &m, &[c4, c5], &format!("I→H on {e}"));
            // T lies between C4 and C5; the counts change by (+1, +2, +1, 0).
            let [(x, _), (y, _)] = m.face_regions(r.triangle).unwrap();
            assert!(
                (x == c4 && y == c5) || (x == c5 && y == c4),
                "{e}: T between {x} and {y}"
            );
            assert_eq!(m.n_vertices(), m0.n_vertices() + 1);
            assert_eq!(m.n_edges(), m0.n_edges() + 2);
            assert_eq!(m.n_faces(), m0.n_faces() + 1);
            // Geometry: u_ij = m + ℓ_new · unit(c(Fij) − m).
            let mid = 0.5 * (pa + pb);
            for &u in &r.new_vertices {
                let p = m.pos(u);
                assert!(((p - mid).norm() - L_NEW).abs() < 1e-12);
                let best = centres
                    .iter()
                    .map(|(_, c)| (p - (mid + L_NEW * (c - mid).normalize())).norm())
                    .fold(f64::INFINITY, f64::min);
                assert!(best < 1e-12, "{e}: {u} is not on a face-centre ray");
            }
            let delta = 0.5 * len + L_NEW;
            let local = Local {
                faces: faces.clone(),
                cells: real(&regions),
                gone_edges: vec![e],
                gone_faces: vec![],
                re_ended: 6,
            };
            let dw = (energy(&m) - w0).abs();
            let b = bound(m0, &m, &local, &r.new_edges, &[r.triangle], mid, delta);
            assert!(dw <= b, "I→H on {e}: |ΔW| = {dw:.3e} > bound {b:.3e}");
            stats.max_ratio = stats.max_ratio.max(dw / b);
            stats.sum_dw += dw;
            *stats.ok.entry(kind(m0, e)).or_default() += 1;

            // H → I on the new triangle restores the topology.
            let after = m.clone();
            let t_len = after
                .face_edges(r.triangle)
                .iter()
                .map(|&(x, _)| after.edge_length(x))
                .fold(0.0, f64::max);
            assert!(t_len < L_TH);
            let back = h_to_i(&mut m, r.triangle, L_NEW)
                .unwrap_or_else(|err| panic!("H→I back after I→H on {e}: {err}"));
            validate(&m).unwrap_or_else(|err| panic!("H→I back after I→H on {e}: {err}"));
            assert_exterior_kept(&after, &m, &[c4, c5], &format!("H→I back on {e}"));
            assert_eq!(
                canon(&m),
                before,
                "I→H then H→I on {e} changed the topology"
            );
            assert!((m.edge_length(back.edge) - 2.0 * L_NEW).abs() < 1e-12);
            Some((after, r.triangle))
        }
    }
}

#[derive(Default)]
struct Stats {
    ok: BTreeMap<Kind, usize>,
    rejected: usize,
    max_ratio: f64,
    sum_dw: f64,
}

/// Every edge of the aggregate, shrunk to ℓ_th/2: I → H is accepted exactly
/// when the preconditions (decided independently here) hold; every accepted
/// one passes validate(), keeps the exterior faces, stays within the O(ℓ_th)
/// energy bound, and H → I on its triangle restores the topology. Bulk edges,
/// edges in the surface and edges with one end on the surface all occur.
#[test]
fn i_to_h_then_h_to_i_restores_topology_for_every_kind_of_edge() {
    let m0 = load();
    let mut stats = Stats::default();
    let mut by_kind: BTreeMap<Kind, usize> = BTreeMap::new();
    for e in m0.edges() {
        *by_kind.entry(kind(&m0, e)).or_default() += 1;
        let mut m = m0.clone();
        shrink_edge(&mut m, e, 0.5 * L_TH);
        validate(&m).unwrap();
        check_i_to_h_round_trip(&m, e, &mut stats);
    }
    println!(
        "edges by kind {by_kind:?}; accepted {:?}; rejected {}; max |ΔW|/bound {:.3}",
        stats.ok, stats.rejected, stats.max_ratio
    );
    for k in [Kind::Bulk, Kind::InSurface, Kind::OneEndOnSurface] {
        assert!(
            stats.ok.get(&k).copied().unwrap_or(0) >= 5,
            "too few accepted {k:?}"
        );
    }
    assert!(stats.rejected > 0);
}

/// How ΔW depends on ℓ_th. Shrinking the edges to a tenth (ℓ_new with them)
/// shrinks the edge-length part of ΔW tenfold (asserted: at least fivefold)
/// and the bound of [`bound`] holds at both scales; the area and volume parts
/// are dominated by the jump of the vertex-mean face centres when a face gains
/// or loses a vertex, which does not depend on ℓ_th (printed, not asserted).
#[test]
fn energy_change_scales_with_the_threshold() {
    let m0 = load();
    let edges: Vec<EdgeId> = m0
        .edges()
        .filter(|&e| i_to_h_allowed(&m0, e).is_ok())
        .take(60)
        .collect();
    let total = |scale: f64| {
        let (mut dl, mut dw, mut ratio) = (0.0, 0.0, 0.0f64);
        for &e in &edges {
            let mut m = m0.clone();
            shrink_edge(&mut m, e, 0.5 * L_TH * scale);
            let before = m.clone();
            let ed = m.edge(e);
            let mut faces = m.vertex_faces(ed.tail);
            faces.extend(m.vertex_faces(ed.head));
            faces.sort();
            faces.dedup();
            let mut regions = m.vertex_regions(ed.tail);
            regions.extend(m.vertex_regions(ed.head));
            let mid = 0.5 * (m.pos(ed.tail) + m.pos(ed.head));
            let l0: f64 = m.edges().map(|x| m.edge_length(x)).sum();
            let w0 = energy(&m);
            let r = i_to_h(&mut m, e, L_NEW * scale).unwrap();
            let l1: f64 = m.edges().map(|x| m.edge_length(x)).sum();
            dl += (l1 - l0).abs();
            let d = (energy(&m) - w0).abs();
            dw += d;
            let local = Local {
                faces,
                cells: real(&regions),
                gone_edges: vec![e],
                gone_faces: vec![],
                re_ended: 6,
            };
            let delta = 0.25 * L_TH * scale + L_NEW * scale;
            let b = bound(&before, &m, &local, &r.new_edges, &[r.triangle], mid, delta);
            assert!(d <= b, "{e} at scale {scale}: |ΔW| {d:.3e} > {b:.3e}");
            ratio = ratio.max(d / b);
        }
        (dl, dw, ratio)
    };
    let (l1, w1, r1) = total(1.0);
    let (l2, w2, r2) = total(0.1);
    println!("Σ|ΔL|: {l1:.4e} at ℓ_th, {l2:.4e} at ℓ_th/10; Σ|ΔW|: {w1:.4e}, {w2:.4e}; max |ΔW|/bound {r1:.3}, {r2:.3}");
    assert!(l1 > 0.0 && l2 < l1 / 5.0, "{l2} vs {l1}");
}

/// Check one H → I (triangle already shrunk) and its inverse I → H.
fn check_h_to_i_round_trip(m0: &Mesh, t: FaceId, stats: &mut Stats) {
    let mut m = m0.clone();
    let before = canon(&m);
    let w0 = energy(&m);
    let [(c4, _), (c5, _)] = m.face_regions(t).unwrap();
    let verts = m.face_vertices(t).to_vec();
    let mut faces: Vec<FaceId> = verts.iter().flat_map(|&v| m.vertex_faces(v)).collect();
    faces.sort();
    faces.dedup();
    faces.retain(|&f| f != t);
    let regions: Vec<Region> = verts.iter().flat_map(|&v| m.vertex_regions(v)).collect();
    let c = face_centre(&m, t);
    let reach = verts
        .iter()
        .map(|&v| (m.pos(v) - c).norm())
        .fold(0.0, f64::max);
    let t_edges: Vec<EdgeId> = m.face_edges(t).iter().map(|&(e, _)| e).collect();
    let r = h_to_i(&mut m, t, L_NEW).unwrap_or_else(|err| panic!("H→I on {t}: {err}"));
    validate(&m).unwrap_or_else(|err| panic!("H→I on {t}: {err}"));
    assert_exterior_kept(m0, &m, &[c4, c5], &format!("H→I on {t}"));
    assert_eq!(m.n_vertices() + 1, m0.n_vertices());
    assert_eq!(m.n_edges() + 2, m0.n_edges());
    // The new edge is 2ℓ_new long, centred on T's centre, along n̂.
    let ed = m.edge(r.edge);
    let (pa, pb) = (m.pos(ed.tail), m.pos(ed.head));
    assert!(((pa + pb) * 0.5 - c).norm() < 1e-12);
    assert!(((pa - pb).norm() - 2.0 * L_NEW).abs() < 1e-12);
    let delta = reach + L_NEW;
    let local = Local {
        faces,
        cells: real(&regions),
        gone_edges: t_edges.clone(),
        gone_faces: vec![t],
        re_ended: 6,
    };
    let dw = (energy(&m) - w0).abs();
    let b = bound(m0, &m, &local, &[r.edge], &[], c, delta);
    assert!(dw <= b, "H→I on {t}: |ΔW| = {dw:.3e} > bound {b:.3e}");
    stats.max_ratio = stats.max_ratio.max(dw / b);
    let after = m.clone();
    let back = i_to_h(&mut m, r.edge, L_NEW).unwrap_or_else(|err| panic!("I→H back on {t}: {err}"));
    validate(&m).unwrap_or_else(|err| panic!("I→H back on {t}: {err}"));
    assert_exterior_kept(&after, &m, &[c4, c5], &format!("I→H back on {t}"));
    assert_eq!(
        canon(&m),
        before,
        "H→I then I→H on {t} changed the topology"
    );
    assert_eq!(m.face_edges(back.triangle).len(), 3);
    let key = match (c4, c5) {
        (Region::Exterior, _) | (_, Region::Exterior) => Kind::OneEndOnSurface,
        _ if t_edges
            .iter()
            .any(|&x| m0.edge_regions(x).contains(&Region::Exterior)) =>
        {
            Kind::InSurface
        }
        _ => Kind::Bulk,
    };
    *stats.ok.entry(key).or_default() += 1;
}

/// H → I then I → H restores the topology: on the aggregate's own triangles
/// (all in the bulk) and on the triangles that I → H makes from every kind of
/// edge (exterior triangles from edges with one end on the surface, triangles
/// with an edge in the surface from edges in the surface).
#[test]
fn h_to_i_then_i_to_h_restores_topology() {
    let m0 = load();
    let mut stats = Stats::default();
    let native: Vec<FaceId> = m0
        .faces()
        .filter(|&f| m0.face_edges(f).len() == 3)
        .collect();
    assert!(!native.is_empty());
    for &t in &native {
        let mut m = m0.clone();
        shrink_face(&mut m, t, 0.5 * L_TH);
        validate(&m).unwrap();
        check_h_to_i_round_trip(&m, t, &mut stats);
    }
    let mut made = Stats::default();
    for e in m0.edges() {
        let mut m = m0.clone();
        shrink_edge(&mut m, e, 0.5 * L_TH);
        if let Some((after, t)) = check_i_to_h_round_trip(&m, e, &mut made) {
            check_h_to_i_round_trip(&after, t, &mut stats);
        }
    }
    println!(
        "H→I round trips by kind of triangle {:?}; max |ΔW|/bound {:.3}",
        stats.ok, stats.max_ratio
    );
    for k in [Kind::Bulk, Kind::InSurface, Kind::OneEndOnSurface] {
        assert!(stats.ok.get(&k).copied().unwrap_or(0) >= 5, "too few {k:?}");
    }
}

// ----- rejections -----------------------------------------------------------------

fn assert_rejected_unchanged<T: std::fmt::Debug>(
    m: &mut Mesh,
    f: impl FnOnce(&mut Mesh) -> Result<T, TransitionError>,
) -> TransitionError {
    let before = vt3d::to_string(m);
    let err = f(m).expect_err("the transition should be rejected");
    assert_eq!(
        vt3d::to_string(m),
        before,
        "rejection ({err}) changed the mesh"
    );
    err
}

#[test]
fn rejects_dead_elements() {
    let mut m = load();
    let err = assert_rejected_unchanged(&mut m, |m| i_to_h(m, EdgeId(100_000), L_NEW));
    assert_eq!(err, TransitionError::NoSuchEdge(EdgeId(100_000)));
    let err = assert_rejected_unchanged(&mut m, |m| h_to_i(m, FaceId(100_000), L_NEW));
    assert_eq!(err, TransitionError::NoSuchFace(FaceId(100_000)));
    // A removed slot is dead too.
    let e = m.edges().find(|&e| i_to_h_allowed(&m, e).is_ok()).unwrap();
    shrink_edge(&mut m, e, 0.5 * L_TH);
    i_to_h(&mut m, e, L_NEW).unwrap();
    let err = assert_rejected_unchanged(&mut m, |m| i_to_h(m, e, L_NEW));
    assert_eq!(err, TransitionError::NoSuchEdge(e));
}

/// If `e` (in no triangle) has end regions C4 ≠ C5 that share a face, check
/// that I → H refuses it for that reason and leaves the mesh unchanged;
/// return whether it was the surface case.
fn check_share_rejection(m0: &Mesh, e: EdgeId) -> Option<bool> {
    let ed = m0.edge(e);
    let (c4, c5) = (fourth(m0, e, ed.tail), fourth(m0, e, ed.head));
    let in_triangle = m0
        .edge_faces(e)
        .iter()
        .any(|&f| m0.face_edges(f).len() == 3);
    if m0.shared_face(c4, c5).is_none() || c4 == c5 || in_triangle {
        return None;
    }
    let mut m = m0.clone();
    let err = assert_rejected_unchanged(&mut m, |m| i_to_h(m, e, L_NEW));
    match err {
        TransitionError::EndRegionsShareFace {
            edge,
            c4: a,
            c5: b,
            face,
        } => {
            assert_eq!(edge, e);
            assert_eq!((a, b), (c4, c5));
            assert_eq!(Some(face), m0.shared_face(c4, c5));
        }
        other => panic!("{e}: expected EndRegionsShareFace, got {other}"),
    }
    Some(c4.is_exterior() || c5.is_exterior())
}

/// C4 and C5 sharing a face: the surface case (C4 = X and C5 already a
/// surface cell) on the aggregate itself; the bulk case (two cells already
/// neighbours) once an I → H has made two cells neighbours through a new
/// triangle (in the aggregate every bulk edge of that kind lies in a
/// triangle, which is refused first).
#[test]
fn rejects_end_regions_that_share_a_face() {
    let m0 = load();
    let mut seen = [0usize; 2];
    for e in m0.edges() {
        if let Some(ext) = check_share_rejection(&m0, e) {
            seen[ext as usize] += 1;
        }
    }
    println!(
        "on the aggregate: {} bulk, {} surface cases",
        seen[0], seen[1]
    );
    assert!(seen[1] > 0);
    for e1 in m0.edges() {
        if seen[0] > 0 {
            break;
        }
        let mut m = m0.clone();
        shrink_edge(&mut m, e1, 0.5 * L_TH);
        if i_to_h(&mut m, e1, L_NEW).is_err() {
            continue;
        }
        for e in m.edges() {
            if check_share_rejection(&m, e) == Some(false) {
                seen[0] += 1;
            }
        }
    }
    assert!(seen[0] > 0, "no bulk case found");
}

/// An edge of a triangle (a fresh triangle's edge, and an edge of one of the
/// aggregate's own triangles) is H → I territory.
#[test]
fn rejects_an_edge_in_a_triangle() {
    let mut m = load();
    let t = m.faces().find(|&f| m.face_edges(f).len() == 3).unwrap();
    let e = m.face_edges(t)[0].0;
    let err = assert_rejected_unchanged(&mut m, |m| i_to_h(m, e, L_NEW));
    assert_eq!(err, TransitionError::EdgeInTriangle { edge: e, face: t });
    let e = m.edges().find(|&e| i_to_h_allowed(&m, e).is_ok()).unwrap();
    shrink_edge(&mut m, e, 0.5 * L_TH);
    let r = i_to_h(&mut m, e, L_NEW).unwrap();
    for &x in &r.new_edges {
        let err = assert_rejected_unchanged(&mut m, |m| i_to_h(m, x, L_NEW));
        assert!(
            matches!(err, TransitionError::EdgeInTriangle { edge, face } if edge == x && face == r.triangle),
            "{err}"
        );
    }
}

#[test]
fn rejects_a_face_that_is_not_a_triangle() {
    let mut m = load();
    let f = m.faces().find(|&f| m.face_edges(f).len() == 5).unwrap();
    let err = assert_rejected_unchanged(&mut m, |m| h_to_i(m, f, L_NEW));
    assert_eq!(err, TransitionError::NotATriangle { face: f, sides: 5 });
}

/// What lies on the axis of the wedge cluster of [`column`].
#[derive(Clone, Copy, PartialEq)]
enum Core {
    /// One edge from bottom to top.
    Edge,
    /// Edge, cell D, triangle T, cell E, edge.
    Stacked,
    /// Cells D and E spanning the whole axis (apexes at the bottom and top
    /// vertices), meeting in T: their side faces are triangles.
    Spindle,
}

/// Three wedge cells `A0, A1, A2` around the z-axis (from z = 0 to z = 4),
/// closed by separate exterior faces (bottom, outer, top), with `core` on the
/// axis. `Core::Edge`: the axis edge has both ends touching only the wedges and
/// the exterior (C4 = C5 = X). `Core::Stacked`: an edge x from z = 0 to 1, a
/// cell D (apex at z = 1) and a cell E (apex at z = 3) meeting in a small
/// triangle T at z = 2, and an edge from z = 3 to 4: the wedges around T
/// already share x. `Core::Spindle`: D and E have their apexes at z = 0 and
/// z = 4, so the wedges share no edge but T's neighbours are triangles. Only
/// the stars of the tested elements matter for the rules, so these clusters
/// need not be complete valid tissues (the rim and apex vertices are not).
fn column(core: Core) -> Mesh {
    let th = |k: usize| 2.0 * std::f64::consts::PI * k as f64 / 3.0;
    let ring = |k: usize, r: f64, z: f64| Vec3::new(r * th(k).cos(), r * th(k).sin(), z);
    let mut p = vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 4.0)];
    for k in 0..3 {
        p.push(ring(k, 2.0, 0.0)); // 2 + k: bottom rim
    }
    for k in 0..3 {
        p.push(ring(k, 2.0, 4.0)); // 5 + k: top rim
    }
    // Apexes of D and E, and the triangle's vertices u_k = 10 + k. With
    // `Core::Edge` they stay without edges; the rules never look at them.
    p.push(Vec3::new(0.0, 0.0, 1.0)); // 8
    p.push(Vec3::new(0.0, 0.0, 3.0)); // 9
    for k in 0..3 {
        p.push(ring(k, 0.3, 2.0)); // 10 + k
    }
    let (da, ea) = match core {
        Core::Spindle => (0, 1),
        _ => (8, 9),
    };
    let n = |k: usize| (k + 1) % 3;
    let mut faces: Vec<(Vec<usize>, usize, Option<usize>)> = Vec::new();
    for k in 0..3 {
        let f = match core {
            Core::Edge => vec![0, 1, 5 + k, 2 + k],
            Core::Stacked => vec![0, 8, 10 + k, 9, 1, 5 + k, 2 + k],
            Core::Spindle => vec![0, 10 + k, 1, 5 + k, 2 + k],
        };
        faces.push((f, k, Some((k + 2) % 3)));
        faces.push((vec![0, 2 + n(k), 2 + k], k, None));
        faces.push((vec![1, 5 + k, 5 + n(k)], k, None));
        faces.push((vec![2 + k, 2 + n(k), 5 + n(k), 5 + k], k, None));
        if core != Core::Edge {
            faces.push((vec![da, 10 + k, 10 + n(k)], 3, Some(k)));
            faces.push((vec![ea, 10 + n(k), 10 + k], 4, Some(k)));
        }
    }
    let n_cells = if core == Core::Edge {
        3
    } else {
        faces.push((vec![10, 11, 12], 3, Some(4)));
        5
    };
    Mesh::from_polygons(p, &faces, n_cells).unwrap()
}

/// The triangle between D and E in a [`column`].
fn core_triangle(m: &Mesh) -> FaceId {
    m.faces()
        .find(|&f| {
            m.face_edges(f).len() == 3
                && m.face_cells(f).len() == 2
                && m.face_cells(f).iter().all(|(c, _)| c.idx() >= 3)
        })
        .unwrap()
}

/// A neighbour of the triangle that is itself a triangle would become a
/// 2-gon: H → I refuses the triangle.
#[test]
fn rejects_a_triangle_next_to_a_triangle() {
    let mut m = column(Core::Spindle);
    let t = core_triangle(&m);
    let err = assert_rejected_unchanged(&mut m, |m| h_to_i(m, t, L_NEW));
    match err {
        TransitionError::NeighbourTooSmall {
            triangle,
            face,
            sides,
        } => {
            assert_eq!((triangle, sides), (t, 3));
            assert_eq!(m.face_edges(face).len(), 3);
            let shares = m
                .face_edges(face)
                .iter()
                .any(|(x, _)| m.face_edges(t).iter().any(|(y, _)| x == y));
            assert!(shares, "{face} is not beside {t}");
        }
        other => panic!("expected NeighbourTooSmall, got {other}"),
    }
}

#[test]
fn rejects_an_edge_whose_ends_both_touch_the_exterior() {
    let mut m = column(Core::Edge);
    let axis = m.edge_between(VertexId(0), VertexId(1)).unwrap();
    assert_eq!(kind(&m, axis), Kind::BothEndsOnSurface);
    let err = assert_rejected_unchanged(&mut m, |m| i_to_h(m, axis, L_NEW));
    assert_eq!(
        err,
        TransitionError::SameEndRegions {
            edge: axis,
            region: Region::Exterior
        }
    );
}

#[test]
fn rejects_a_triangle_whose_ring_already_shares_an_edge() {
    let mut m = column(Core::Stacked);
    let t = core_triangle(&m);
    let x = m.edge_between(VertexId(0), VertexId(8)).unwrap();
    let y = m.edge_between(VertexId(9), VertexId(1)).unwrap();
    let err = assert_rejected_unchanged(&mut m, |m| h_to_i(m, t, L_NEW));
    match err {
        TransitionError::RingSharesEdge { triangle, edge } => {
            assert_eq!(triangle, t);
            assert!(edge == x || edge == y, "{edge}");
        }
        other => panic!("expected RingSharesEdge, got {other}"),
    }
}

/// A neighbourhood that is not that of a valid tissue (a rim vertex of the
/// wedge cluster touches only three regions) is refused, not mangled.
#[test]
fn rejects_a_malformed_neighbourhood() {
    let mut m = column(Core::Edge);
    let e = m.edge_between(VertexId(0), VertexId(2)).unwrap();
    let err = assert_rejected_unchanged(&mut m, |m| i_to_h(m, e, L_NEW));
    assert!(matches!(err, TransitionError::Malformed { .. }), "{err}");
    println!("{err}");
}

/// A face of the edge whose centre is the edge's midpoint gives no direction
/// for its new vertex: refused before anything changes.
#[test]
fn rejects_degenerate_geometry() {
    let mut m = load();
    let (e, q) = m
        .edges()
        .filter(|&e| i_to_h_allowed(&m, e).is_ok())
        .find_map(|e| {
            m.edge_faces(e)
                .iter()
                .copied()
                .find(|&f| m.face_edges(f).len() == 4)
                .map(|q| (e, q))
        })
        .unwrap();
    // Put the quadrilateral (a, b, p, q) symmetric about the origin, which is
    // then both the midpoint of e and (exactly) the face's centre.
    let ed = m.edge(e);
    let others: Vec<VertexId> = m
        .face_vertices(q)
        .iter()
        .copied()
        .filter(|&v| v != ed.tail && v != ed.head)
        .collect();
    m.set_pos(ed.tail, Vec3::new(-0.5, 0.0, 0.0));
    m.set_pos(ed.head, Vec3::new(0.5, 0.0, 0.0));
    m.set_pos(others[0], Vec3::new(0.0, 1.0, 0.0));
    m.set_pos(others[1], Vec3::new(0.0, -1.0, 0.0));
    assert_eq!(face_centre(&m, q), Vec3::zeros());
    let err = assert_rejected_unchanged(&mut m, |m| i_to_h(m, e, L_NEW));
    assert!(
        matches!(err, TransitionError::Degenerate { entity: Entity::Face(f), .. } if f == q),
        "{err}"
    );
}

/// With ℓ_new far too large the new vertices fold cells inside out: the local
/// check after the rewrite fails and the rewrite is rolled back exactly.
#[test]
fn rolls_back_when_the_local_check_fails() {
    let m0 = load();
    let mut checked = 0;
    for e in m0.edges() {
        if i_to_h_allowed(&m0, e).is_err() {
            continue;
        }
        let mut m = m0.clone();
        shrink_edge(&mut m, e, 0.5 * L_TH);
        let before = vt3d::to_string(&m);
        match i_to_h(&mut m, e, 2.0) {
            Err(TransitionError::Check(err)) => {
                assert_eq!(vt3d::to_string(&m), before, "{e}: not rolled back ({err})");
                validate(&m).unwrap();
                checked += 1;
            }
            Err(other) => panic!("{e}: unexpected {other}"),
            Ok(_) => validate(&m).unwrap(),
        }
    }
    println!("{checked} rollbacks");
    assert!(checked > 0);
}

// ----- property test -------------------------------------------------------------

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 64,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// A random sequence of edges, each forced short by moving its ends
    /// towards its midpoint: each I → H either completes (and the tissue
    /// validates) or leaves the tissue byte-identical.
    #[test]
    fn forced_short_edges(picks in proptest::collection::vec((0usize..10_000, 0.05f64..0.95), 1..6),
                          l_new in 1e-4f64..2e-3) {
        let mut m = load();
        for (pick, frac) in picks {
            let edges: Vec<EdgeId> = m.edges().collect();
            let e = edges[pick % edges.len()];
            shrink_edge(&mut m, e, frac * L_TH);
            validate(&m).unwrap();
            let before = vt3d::to_string(&m);
            match i_to_h(&mut m, e, l_new) {
                Ok(_) => validate(&m).map_err(|err| TestCaseError::fail(format!("{e}: {err}")))?,
                Err(_) => prop_assert_eq!(vt3d::to_string(&m), before),
            }
        }
    }
}

// ----- sweeps ---------------------------------------------------------------------

fn params() -> RearrangementParams {
    RearrangementParams {
        l_th: L_TH,
        l_new: L_NEW,
        min_age: 0.02,
    }
}

/// A tissue of the aggregate with its layers and face classes (`λ = 1`).
fn tissue() -> Tissue {
    spheroid::biology::new_tissue(load(), 1.0, 1)
}

/// The run loop's rearrangement path: a force evaluation ([`Mechanics`])
/// records the lengths and areas of "the previous step", then the vertices
/// move, then [`Rearranger::sweep`] takes the edges that were shorter than
/// `2 ℓ_th` at that evaluation (and the triangles on them) as candidates.
struct Production {
    mech: spheroid::energy::Mechanics,
    rearranger: Rearranger,
}

impl Production {
    /// Record the current lengths and areas of `t` (a force evaluation).
    fn new(t: &Tissue) -> Self {
        let mut p = Production {
            mech: spheroid::energy::Mechanics::new(),
            rearranger: Rearranger::default(),
        };
        p.record(t);
        p
    }

    fn record(&mut self, t: &Tissue) {
        let ep = spheroid::energy::EnergyParams::default();
        self.mech.prepare(t, &ep);
        let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
        self.mech.forces(t, &ep, &mut f);
    }

    /// One sweep against the recorded values, then record the new state
    /// (the next step's force evaluation).
    fn sweep(
        &mut self,
        t: &mut Tissue,
        params: &RearrangementParams,
        draw: impl FnMut(&Tissue, EdgeId) -> f64,
    ) -> SweepReport {
        let rep = self
            .rearranger
            .sweep(t, &self.mech, params, 1, &[], &[], draw);
        self.record(t);
        rep
    }

    /// The recorded length of `e`, if the slot held the same edge then.
    fn previous_edge_length(&self, m: &Mesh, e: EdgeId) -> Option<f64> {
        self.mech.last_edge_length(m, e)
    }

    /// The recorded area of the triangle `f`, if the slot held the same face then.
    fn previous_triangle_area(&self, m: &Mesh, f: FaceId) -> Option<f64> {
        self.mech.last_face_area(m, f)
    }
}

fn pick_allowed(m: &Mesh, k: Kind) -> EdgeId {
    m.edges()
        .find(|&e| kind(m, e) == k && i_to_h_allowed(m, e).is_ok())
        .unwrap()
}

/// A short, old, shrinking edge goes I → H; its triangle, once old enough and
/// shrinking, goes back H → I, which restores the topology.
#[test]
fn sweep_runs_i_to_h_then_h_to_i() {
    let mut t = tissue();
    t.time = 1.0;
    let e = pick_allowed(&t.mesh, Kind::InSurface);
    // A candidate: shorter than 2 ℓ_th at the previous evaluation.
    shrink_edge(&mut t.mesh, e, 1.5 * L_TH);
    let mut tracker = Production::new(&t);
    shrink_edge(&mut t.mesh, e, 0.5 * L_TH);
    let before = canon(&t.mesh);
    let rep = tracker.sweep(&mut t, &params(), |_, _| 1.25);
    assert_eq!((rep.i_to_h, rep.h_to_i, rep.rejected), (1, 0, 0));
    validate(&t.mesh).unwrap();
    let born: Vec<FaceId> = t
        .mesh
        .faces()
        .filter(|&f| t.face_birth[f.idx()] == t.time)
        .collect();
    assert_eq!(born.len(), 1);
    let tri = born[0];
    assert_eq!(t.mesh.face_edges(tri).len(), 3);
    for &(x, _) in t.mesh.face_edges(tri) {
        assert_eq!(t.edge_birth[x.idx()], t.time);
        assert_eq!(t.edge_tension[x.idx()], 1.25);
    }
    assert_eq!(t.layer, spheroid::biology::layers(&t.mesh));
    for f in t.mesh.faces() {
        let class = spheroid::biology::face_class(&t.mesh, f, &t.layer, 1);
        assert_eq!(t.face_class[f.idx()], class, "{f}");
    }

    // Too young: shrinking, short, but age 0.001 < min_age.
    t.time += 0.001;
    shrink_face(&mut t.mesh, tri, 0.8 * L_NEW);
    let rep = tracker.sweep(&mut t, &params(), |_, _| 1.0);
    assert_eq!((rep.i_to_h, rep.h_to_i, rep.rejected), (0, 0, 0));
    // Old enough but not shrinking: nothing.
    t.time += 0.05;
    let rep = tracker.sweep(&mut t, &params(), |_, _| 1.0);
    assert_eq!((rep.i_to_h, rep.h_to_i, rep.rejected), (0, 0, 0));
    // Old enough and shrinking: H → I.
    shrink_face(&mut t.mesh, tri, 0.5 * L_NEW);
    let rep = tracker.sweep(&mut t, &params(), |_, _| 0.75);
    // T's own edges are short, old and shrinking too, but edges of a
    // triangle are left to H → I, which takes the triangle.
    assert_eq!((rep.i_to_h, rep.h_to_i, rep.rejected), (0, 1, 0));
    validate(&t.mesh).unwrap();
    assert_eq!(canon(&t.mesh), before);
    let fresh: Vec<EdgeId> = t
        .mesh
        .edges()
        .filter(|&x| t.edge_birth[x.idx()] == t.time)
        .collect();
    assert_eq!(fresh.len(), 1);
    assert_eq!(t.edge_tension[fresh[0].idx()], 0.75);
    // The new edge is short and old edges around it are not: no immediate I → H.
    t.time += 0.001;
    shrink_edge(&mut t.mesh, fresh[0], L_NEW);
    let rep = tracker.sweep(&mut t, &params(), |_, _| 1.0);
    assert_eq!(rep.i_to_h, 0);
}

/// The tension callback sees the tissue after the rewrite with fresh
/// layers: an I → H at an edge with one end on the surface makes C5 a surface
/// cell, and its new edges (all next to living cells) draw with σ_e = σ.
#[test]
fn sweep_draws_tensions_with_current_layers() {
    use rand::SeedableRng;
    use spheroid::biology::{edge_sigma, layers, stationary_draw};
    let mut t = tissue();
    let e = pick_allowed(&t.mesh, Kind::OneEndOnSurface);
    let ed = t.mesh.edge(e);
    let (c4, c5) = (fourth(&t.mesh, e, ed.tail), fourth(&t.mesh, e, ed.head));
    let inner = if c4.is_exterior() { c5 } else { c4 }.cell().unwrap();
    assert!(t.layer[inner.idx()].depth().is_some_and(|l| l >= 2));
    shrink_edge(&mut t.mesh, e, 1.5 * L_TH);
    let mut tracker = Production::new(&t);
    shrink_edge(&mut t.mesh, e, 0.5 * L_TH);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(2);
    let mut calls = Vec::new();
    let rep = tracker.sweep(&mut t, &params(), |t, x| {
        assert_eq!(t.layer, layers(&t.mesh));
        let s = edge_sigma(&t.mesh, &t.layer, 1, 0.3, x);
        calls.push((x, s));
        stationary_draw(1.0, s, &mut rng)
    });
    assert_eq!(rep.i_to_h, 1);
    assert_eq!(t.layer[inner.idx()], spheroid::tissue::Layer::SURFACE);
    assert_eq!(calls.len(), 3);
    for (x, s) in calls {
        assert_eq!(s, 0.3, "{x}");
        assert!(t.edge_tension[x.idx()] >= 0.0);
    }
}

/// Short but growing, or shrinking but too young: no transition.
#[test]
fn sweep_needs_shrinking_and_age() {
    let mut t = tissue();
    t.time = 5.0;
    let e = pick_allowed(&t.mesh, Kind::Bulk);
    shrink_edge(&mut t.mesh, e, 0.5 * L_TH);
    let mut tracker = Production::new(&t);
    shrink_edge(&mut t.mesh, e, 0.8 * L_TH); // grows, still below ℓ_th
    assert_eq!(tracker.sweep(&mut t, &params(), |_, _| 1.0).i_to_h, 0);
    t.edge_birth[e.idx()] = t.time - 0.01; // younger than min_age
    shrink_edge(&mut t.mesh, e, 0.6 * L_TH);
    assert_eq!(tracker.sweep(&mut t, &params(), |_, _| 1.0).i_to_h, 0);
    t.edge_birth[e.idx()] = t.time - 0.03;
    shrink_edge(&mut t.mesh, e, 0.4 * L_TH);
    let rep = tracker.sweep(&mut t, &params(), |_, _| 1.0);
    assert_eq!((rep.i_to_h, rep.rejected), (1, 0));
    validate(&t.mesh).unwrap();
}

/// A candidate refused by a rule is counted and leaves the tissue unchanged.
#[test]
fn sweep_counts_rejections() {
    let mut t = tissue();
    let e = t
        .mesh
        .edges()
        .find(|&e| {
            matches!(
                i_to_h_allowed(&t.mesh, e),
                Err(TransitionError::EndRegionsShareFace { .. })
            )
        })
        .unwrap();
    shrink_edge(&mut t.mesh, e, 1.5 * L_TH);
    let mut tracker = Production::new(&t);
    shrink_edge(&mut t.mesh, e, 0.5 * L_TH);
    let before = vt3d::to_string(&t.mesh);
    let rep = tracker.sweep(&mut t, &params(), |_, _| 1.0);
    assert_eq!((rep.i_to_h, rep.h_to_i, rep.rejected), (0, 0, 1));
    assert_eq!(vt3d::to_string(&t.mesh), before);
    // An edge of a triangle is H → I territory: not an I → H candidate at all.
    let tri = t
        .mesh
        .faces()
        .find(|&f| t.mesh.face_edges(f).len() == 3)
        .unwrap();
    let x = t.mesh.face_edges(tri)[0].0;
    // Short at the previous evaluation (a candidate), then short and shrinking.
    shrink_edge(&mut t.mesh, x, 1.5 * L_TH);
    tracker.record(&t);
    shrink_edge(&mut t.mesh, x, 0.5 * L_TH);
    let before = vt3d::to_string(&t.mesh);
    let rep = tracker.sweep(&mut t, &params(), |_, _| 1.0);
    assert_eq!((rep.i_to_h, rep.h_to_i, rep.rejected), (0, 0, 0));
    assert_eq!(vt3d::to_string(&t.mesh), before);
}

/// Two short edges at one vertex: the lower id transforms; the other is
/// re-ended by it and so is left alone in this sweep, and its previous length
/// reads as unknown for the next one.
#[test]
fn sweep_skips_elements_changed_in_the_same_sweep() {
    let mut t = tissue();
    let m = &t.mesh;
    let (e1, e2, a) = m
        .edges()
        .filter(|&e| kind(m, e) == Kind::Bulk && i_to_h_allowed(m, e).is_ok())
        .find_map(|e1| {
            let a = m.edge(e1).tail;
            m.vertex_edges(a)
                .iter()
                .copied()
                .find(|&x| x > e1 && i_to_h_allowed(m, x).is_ok())
                .map(|e2| (e1, e2, a))
        })
        .unwrap();
    let move_to = |t: &mut Tissue, len: f64| {
        for x in [e1, e2] {
            let other = t.mesh.edge(x).other(a).unwrap();
            let (pa, po) = (t.mesh.pos(a), t.mesh.pos(other));
            t.mesh.set_pos(other, pa + len * (po - pa).normalize());
        }
    };
    move_to(&mut t, 1.5 * L_TH);
    let mut tracker = Production::new(&t);
    move_to(&mut t, 0.5 * L_TH);
    assert!(t.mesh.edge_length(e1) < L_TH && t.mesh.edge_length(e2) < L_TH);
    let rep = tracker.sweep(&mut t, &params(), |_, _| 1.0);
    assert_eq!((rep.i_to_h, rep.rejected), (1, 0));
    assert!(!t.mesh.edge_alive(e1));
    assert!(t.mesh.edge_alive(e2));
    validate(&t.mesh).unwrap();
    // e2 now ends at a new vertex: a fresh record, and nothing happens while
    // it does not shrink.
    let l2 = t.mesh.edge_length(e2);
    let rec = tracker.previous_edge_length(&t.mesh, e2).unwrap();
    assert!((rec - l2).abs() <= 1e-14 * l2, "{rec} against {l2}");
    let rep = tracker.sweep(&mut t, &params(), |_, _| 1.0);
    assert_eq!(rep.i_to_h + rep.rejected, 0);
}

/// The previous lengths and areas (of the last force evaluation) are only
/// trusted for the element they were taken from.
#[test]
fn previous_values_forget_changed_slots() {
    let mut m = load();
    let e = pick_allowed(&m, Kind::Bulk);
    let ed = m.edge(e);
    let a_edges: Vec<EdgeId> = m
        .vertex_edges(ed.tail)
        .iter()
        .copied()
        .filter(|&x| x != e)
        .collect();
    let quad = m
        .edge_faces(e)
        .iter()
        .copied()
        .find(|&f| m.face_edges(f).len() == 4);
    let unrelated = m
        .edges()
        .find(|&x| {
            let xe = m.edge(x);
            ![ed.tail, ed.head].contains(&xe.tail) && ![ed.tail, ed.head].contains(&xe.head)
        })
        .unwrap();
    let tracker = Production::new(&spheroid::biology::new_tissue(m.clone(), 1.0, 1));
    let close = |a: Option<f64>, b: f64| a.is_some_and(|a| (a - b).abs() <= 1e-14 * b);
    assert!(close(tracker.previous_edge_length(&m, e), m.edge_length(e)));
    i_to_h(&mut m, e, L_NEW).unwrap();
    for x in a_edges {
        assert_eq!(
            tracker.previous_edge_length(&m, x),
            None,
            "{x} was re-ended"
        );
    }
    assert!(close(
        tracker.previous_edge_length(&m, unrelated),
        m.edge_length(unrelated)
    ));
    if let Some(q) = quad {
        // The quadrilateral lost e and is now a triangle it never was.
        assert_eq!(m.face_edges(q).len(), 3);
        assert_eq!(tracker.previous_triangle_area(&m, q), None);
    }
}

/// The same sweeps on the same tissue give the same bytes.
#[test]
fn sweeps_are_deterministic() {
    let run = || {
        let mut t = tissue();
        let mut tracker = Production::new(&t);
        let edges: Vec<EdgeId> = t.mesh.edges().step_by(37).collect();
        let mut reps = Vec::new();
        for (i, &e) in edges.iter().enumerate() {
            t.time += 0.03;
            if t.mesh.edge_alive(e) {
                // A candidate at the previous evaluation, then short and shrinking.
                shrink_edge(&mut t.mesh, e, 1.5 * L_TH);
                tracker.record(&t);
                shrink_edge(&mut t.mesh, e, (0.3 + 0.05 * i as f64) * L_TH);
            }
            let mut n = 0.0;
            reps.push(tracker.sweep(&mut t, &params(), |_, _| {
                n += 0.1;
                1.0 + n
            }));
            validate(&t.mesh).unwrap();
        }
        (vt3d::to_string(&t.mesh), reps, t.edge_tension.clone())
    };
    let (a, ra, ta) = run();
    let (b, rb, tb) = run();
    assert_eq!(a, b);
    assert_eq!(ra, rb);
    assert_eq!(ta, tb);
    assert!(ra.iter().map(|r| r.i_to_h).sum::<usize>() > 0);
}

/// A short run of the mechanics (explicit Euler, default energy) with active
/// OU tensions (σ = 0.5) and a sweep after every step: rearrangements happen
/// in both directions and the tissue validates after every step with one.
#[test]
fn rearrangements_during_a_short_active_run() {
    use rand::SeedableRng;
    use spheroid::biology::{edge_sigma, stationary_draw, update_tensions, ActivityParams};
    use spheroid::energy::{EnergyParams, Mechanics};
    use spheroid::integrate::Explicit;
    let mut t = tissue();
    let ep = EnergyParams::default();
    let ap = ActivityParams {
        sigma: 0.5,
        tau_m: 1.0,
        gamma0: 1.0,
    };
    let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
    let mut mech = Mechanics::new();
    let mut stepper = Explicit::new();
    let mut rearranger = Rearranger::default();
    let (mut ih, mut hi, mut rej) = (0, 0, 0);
    let dt = 1e-3;
    for step in 0..3000 {
        update_tensions(&mut t, &ap, 1, dt, &mut rng);
        // The evaluation of this step gives the sweep its previous values.
        stepper.step(&mut t, &mut mech, &ep, dt).unwrap();
        let rep = rearranger.sweep(&mut t, &mech, &params(), 1, &[], &[], |t, e| {
            let s = edge_sigma(&t.mesh, &t.layer, 1, ap.sigma, e);
            stationary_draw(ap.gamma0, s, &mut rng)
        });
        ih += rep.i_to_h;
        hi += rep.h_to_i;
        rej += rep.rejected;
        if rep.i_to_h + rep.h_to_i > 0 || step % 500 == 0 {
            validate(&t.mesh).unwrap_or_else(|err| panic!("step {step}: {err}"));
            for c in t.mesh.cells() {
                assert!(t.mesh.exterior_faces_of(c).count() <= 1);
            }
        }
    }
    println!("I→H {ih}, H→I {hi}, rejected {rej}");
    assert!(ih > 0 && hi > 0, "I→H {ih}, H→I {hi}");
}
