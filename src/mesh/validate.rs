//! Full validation of the invariants of a tissue (docs/model.md §1),
//! with the exterior counted as a cell.

use super::ids::{CellId, EdgeId, FaceId, Region, Sign, VertexId};
use super::store::Mesh;
use super::MeshError;
use std::fmt;

/// The element a validation failure is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Entity {
    /// A vertex.
    Vertex(VertexId),
    /// An edge.
    Edge(EdgeId),
    /// A face.
    Face(FaceId),
    /// A cell.
    Cell(CellId),
}

impl fmt::Display for Entity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Entity::Vertex(v) => write!(f, "{v}"),
            Entity::Edge(e) => write!(f, "{e}"),
            Entity::Face(x) => write!(f, "{x}"),
            Entity::Cell(c) => write!(f, "{c}"),
        }
    }
}

fn bad<T>(entity: Entity, what: impl Into<String>) -> Result<T, MeshError> {
    Err(MeshError::Violation {
        entity,
        what: what.into(),
    })
}

/// Which invariants [`validate_with`] checks.
#[derive(Clone, Copy, Debug)]
pub struct ValidateOptions {
    /// Every vertex joins 4 edges and 4 regions; every edge lies in 3 faces.
    pub strict_degrees: bool,
    /// Every cell has a positive volume.
    pub positive_volumes: bool,
}

impl Default for ValidateOptions {
    fn default() -> Self {
        Self {
            strict_degrees: true,
            positive_volumes: true,
        }
    }
}

/// Which elements [`validate_scope`] checks.
#[derive(Clone, Copy, Debug)]
pub enum Scope<'a> {
    /// Every live element: the whole mesh.
    All,
    /// The given elements (those a rewrite touched). When the mesh was valid
    /// before the rewrite and the lists hold every element whose incidences
    /// it changed, this certifies the whole mesh.
    Elements {
        /// Vertices to check.
        vertices: &'a [VertexId],
        /// Edges to check.
        edges: &'a [EdgeId],
        /// Faces to check.
        faces: &'a [FaceId],
        /// Cells to check.
        cells: &'a [CellId],
    },
}

/// Check every invariant of a valid tissue; the error names the offending element.
pub fn validate(m: &Mesh) -> Result<(), MeshError> {
    validate_with(m, ValidateOptions::default())
}

/// [`validate`] with a choice of the optional checks.
pub fn validate_with(m: &Mesh, opt: ValidateOptions) -> Result<(), MeshError> {
    validate_scope(m, Scope::All, opt)
}

/// The invariants of [`validate`] for the elements of `scope`: the one
/// invariant checker of the crate (the rewrites check what they touched with
/// it). Elements are checked vertices first, then edges, faces and cells, each
/// in the order given (ascending ids for [`Scope::All`]), and the first
/// violation is reported, so the element an error names does not depend on
/// anything but the mesh and the scope. Every check is local to its element
/// and its neighbours; a violation between two elements (two edges joining
/// the same vertices, two faces between the same regions) is reported at the
/// one with the larger id, naming the other.
pub fn validate_scope(m: &Mesh, scope: Scope<'_>, opt: ValidateOptions) -> Result<(), MeshError> {
    let (all_v, all_e, all_f, all_c);
    let (vs, es, fs, cs, all) = match scope {
        Scope::All => {
            all_v = m.vertices().collect::<Vec<_>>();
            all_e = m.edges().collect::<Vec<_>>();
            all_f = m.faces().collect::<Vec<_>>();
            all_c = m.cells().collect::<Vec<_>>();
            (&all_v[..], &all_e[..], &all_f[..], &all_c[..], true)
        }
        Scope::Elements {
            vertices,
            edges,
            faces,
            cells,
        } => (vertices, edges, faces, cells, false),
    };
    let mut sc = Scratch::default();
    for &v in vs {
        if !m.vertex_alive(v) {
            return bad(Entity::Vertex(v), "is dead");
        }
        check_vertex(m, v)?;
    }
    for &e in es {
        if !m.edge_alive(e) {
            return bad(Entity::Edge(e), "is dead");
        }
        check_edge(m, e, opt, all, &mut sc)?;
    }
    for &f in fs {
        if !m.face_alive(f) {
            return bad(Entity::Face(f), "is dead");
        }
        check_face(m, f, all)?;
    }
    for &f in fs {
        check_face_pairs(m, f, &mut sc)?;
    }
    if opt.strict_degrees {
        for &v in vs {
            check_vertex_degrees(m, v, &mut sc)?;
        }
    }
    for &c in cs {
        if !m.cell_alive(c) {
            return bad(Entity::Cell(c), "is dead");
        }
        check_cell(m, c, opt, &mut sc)?;
    }
    Ok(())
}

/// The lists the checks of one [`validate_scope`] fill and clear again
/// (a validation of a whole mesh then allocates a few times, not a few
/// times per element).
#[derive(Default)]
struct Scratch {
    /// A cell's edge uses: the edge and whether the use runs against it.
    uses: Vec<(EdgeId, bool)>,
    verts: Vec<VertexId>,
    across: Vec<Region>,
    others: Vec<FaceId>,
    /// The distinct regions around an edge or a vertex.
    regions: Vec<Region>,
}

/// The number of distinct regions around the faces `fs` (each face counts
/// its two sides; a face with no cell counts none): the length of
/// [`Mesh::edge_regions`] or [`Mesh::vertex_regions`], counted in `seen`
/// instead of a new list.
fn distinct_regions(m: &Mesh, fs: impl Iterator<Item = FaceId>, seen: &mut Vec<Region>) -> usize {
    seen.clear();
    for f in fs {
        for (r, _) in m.face_regions(f).into_iter().flatten() {
            if !seen.contains(&r) {
                seen.push(r);
            }
        }
    }
    seen.len()
}

/// A vertex: finite position; its edge list names live edges that end at it.
fn check_vertex(m: &Mesh, v: VertexId) -> Result<(), MeshError> {
    let p = m.pos(v);
    if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
        return bad(Entity::Vertex(v), "has a non-finite position");
    }
    for &e in m.vertex_edges(v) {
        if !m.edge_alive(e) {
            return bad(Entity::Vertex(v), format!("lists dead {e}"));
        }
        if m.edge(e).other(v).is_none() {
            return bad(
                Entity::Vertex(v),
                format!("lists {e}, which does not end at it"),
            );
        }
    }
    Ok(())
}

/// Strict degrees of a vertex: 4 edges and 4 regions.
fn check_vertex_degrees(m: &Mesh, v: VertexId, sc: &mut Scratch) -> Result<(), MeshError> {
    let ne = m.vertex_edges(v).len();
    if ne != 4 {
        return bad(Entity::Vertex(v), format!("joins {ne} edges (4 expected)"));
    }
    let nr = distinct_regions(
        m,
        m.vertex_edges(v)
            .iter()
            .flat_map(|&e| m.edge_faces(e).iter().copied()),
        &mut sc.regions,
    );
    if nr != 4 {
        return bad(
            Entity::Vertex(v),
            format!("touches {nr} regions (4 expected)"),
        );
    }
    Ok(())
}

/// An edge: live distinct ends that list it, no other edge between the same
/// ends, its faces contain it; with strict degrees 3 faces and 3 regions.
/// With `ordered` (every edge checked in ascending order) a parallel edge is
/// reported when the larger of the two is reached.
fn check_edge(
    m: &Mesh,
    e: EdgeId,
    opt: ValidateOptions,
    ordered: bool,
    sc: &mut Scratch,
) -> Result<(), MeshError> {
    let ed = m.edge(e);
    for v in [ed.tail, ed.head] {
        if !m.vertex_alive(v) {
            return bad(Entity::Edge(e), format!("ends at dead {v}"));
        }
        if !m.vertex_edges(v).contains(&e) {
            return bad(
                Entity::Edge(e),
                format!("is missing from the edge list of {v}"),
            );
        }
    }
    if ed.tail == ed.head {
        return bad(Entity::Edge(e), "is degenerate (both ends are one vertex)");
    }
    let parallel = m
        .vertex_edges(ed.tail)
        .iter()
        .copied()
        .filter(|&o| o != e && m.edge_alive(o) && m.edge(o).other(ed.tail) == Some(ed.head))
        .filter(|&o| !ordered || o < e)
        .min();
    if let Some(o) = parallel {
        let (lo, hi) = (e.min(o), e.max(o));
        return bad(Entity::Edge(hi), format!("joins the same vertices as {lo}"));
    }
    for &f in m.edge_faces(e) {
        if !m.face_alive(f) || m.edge_position_in_face(f, e).is_none() {
            return bad(
                Entity::Edge(e),
                format!("lists {f}, which does not contain it"),
            );
        }
    }
    if opt.strict_degrees {
        let nf = m.edge_faces(e).len();
        if nf != 3 {
            return bad(Entity::Edge(e), format!("lies in {nf} faces (3 expected)"));
        }
        let nr = distinct_regions(m, m.edge_faces(e).iter().copied(), &mut sc.regions);
        if nr != 3 {
            return bad(
                Entity::Edge(e),
                format!("lies between {nr} regions (3 expected)"),
            );
        }
    }
    Ok(())
}

/// A face: a closed loop of at least 3 distinct live edges that list it,
/// through distinct vertices, with the vertex cache in step; one or two
/// cells (opposite orientations) that hold it; no other face between the
/// same two regions (with `ordered`, reported when the larger of the two is
/// reached).
fn check_face(m: &Mesh, f: FaceId, ordered: bool) -> Result<(), MeshError> {
    let edges = m.face_edges(f);
    let n = edges.len();
    if n < 3 {
        return bad(
            Entity::Face(f),
            format!("has {n} sides (at least 3 needed)"),
        );
    }
    let verts = m.face_vertices(f);
    if verts.len() != n {
        return bad(Entity::Face(f), "vertex cache out of step with its loop");
    }
    for k in 0..n {
        let (e, s) = edges[k];
        if !m.edge_alive(e) {
            return bad(Entity::Face(f), format!("uses dead {e}"));
        }
        if !m.edge_faces(e).contains(&f) {
            return bad(
                Entity::Face(f),
                format!("is missing from the face list of {e}"),
            );
        }
        if edges[..k].iter().any(|&(x, _)| x == e) {
            return bad(Entity::Face(f), format!("uses {e} twice"));
        }
        let (en, sn) = edges[(k + 1) % n];
        if m.edge(e).end(s) != m.edge(en).start(sn) {
            return bad(
                Entity::Face(f),
                format!("loop is broken between {e} and {en}"),
            );
        }
        let v = m.edge(e).start(s);
        if verts[k] != v {
            return bad(Entity::Face(f), "vertex cache out of step with its loop");
        }
        if verts[..k].contains(&v) {
            return bad(Entity::Face(f), format!("passes through {v} twice"));
        }
    }
    let fc = m.face_cells(f);
    match fc {
        [(a, sa)] => {
            if !m.cell_alive(*a) || !m.cell_faces(*a).contains(&(f, *sa)) {
                return bad(Entity::Face(f), format!("lists {a} which does not hold it"));
            }
        }
        [(a, sa), (b, sb)] => {
            if a == b {
                return bad(Entity::Face(f), format!("has {a} on both sides"));
            }
            if sa == sb {
                return bad(
                    Entity::Face(f),
                    format!("is seen with the same orientation by {a} and {b}"),
                );
            }
            for (c, s) in [(a, sa), (b, sb)] {
                if !m.cell_alive(*c) || !m.cell_faces(*c).contains(&(f, *s)) {
                    return bad(Entity::Face(f), format!("lists {c} which does not hold it"));
                }
            }
        }
        _ => {
            return bad(
                Entity::Face(f),
                format!("bounds {} cells (1 or 2 expected)", fc.len()),
            )
        }
    }
    // No other face between the same two regions: look among the faces of
    // the (first) cell on its sides.
    let [(ra, _), (rb, _)] = m.face_regions(f).unwrap();
    let key = (ra.min(rb), ra.max(rb));
    let Region::Cell(c) = (match key.0 {
        Region::Exterior => key.1,
        _ => key.0,
    }) else {
        unreachable!("a face bounds at least one cell")
    };
    let twin = m
        .cell_faces(c)
        .iter()
        .map(|&(g, _)| g)
        .filter(|&g| g != f && m.face_alive(g) && (!ordered || g < f))
        .filter(|&g| {
            m.face_regions(g)
                .is_some_and(|[(x, _), (y, _)]| (x.min(y), x.max(y)) == key)
        })
        .min();
    if let Some(g) = twin {
        let (o, f) = (f.min(g), f.max(g));
        let who = match key.0 {
            Region::Exterior => key.1,
            _ => key.0,
        };
        let what = if key.0.is_exterior() || key.1.is_exterior() {
            format!("{who} has two exterior faces ({o} and {f})")
        } else {
            format!("{} and {} share two faces ({o} and {f})", key.0, key.1)
        };
        return bad(Entity::Face(f), what);
    }
    Ok(())
}

/// A face shares at most one edge with any other face.
fn check_face_pairs(m: &Mesh, f: FaceId, sc: &mut Scratch) -> Result<(), MeshError> {
    let edges = m.face_edges(f);
    let others = &mut sc.others;
    others.clear();
    others.extend(
        edges
            .iter()
            .flat_map(|&(e, _)| m.edge_faces(e).iter().copied())
            .filter(|&g| g != f),
    );
    others.sort_unstable();
    if let Some(w) = others.windows(2).find(|w| w[0] == w[1]) {
        return bad(Entity::Face(f), format!("shares two edges with {}", w[0]));
    }
    Ok(())
}

/// A cell: at least 4 distinct live faces that list it, each separating it
/// from a different region; closed and consistently oriented (every edge
/// used once in each direction); genus 0 (Euler characteristic 2); with
/// `positive_volumes` a positive volume.
fn check_cell(
    m: &Mesh,
    c: CellId,
    opt: ValidateOptions,
    sc: &mut Scratch,
) -> Result<(), MeshError> {
    let faces = m.cell_faces(c);
    if faces.len() < 4 {
        return bad(
            Entity::Cell(c),
            format!("has {} faces (at least 4 needed)", faces.len()),
        );
    }
    let Scratch {
        uses,
        verts,
        across,
        ..
    } = sc;
    uses.clear();
    verts.clear();
    across.clear();
    for (k, &(f, s)) in faces.iter().enumerate() {
        if !m.face_alive(f) {
            return bad(Entity::Cell(c), format!("uses dead {f}"));
        }
        if faces[..k].iter().any(|&(g, _)| g == f) {
            return bad(Entity::Cell(c), format!("uses {f} twice"));
        }
        if !m.face_cells(f).contains(&(c, s)) {
            return bad(
                Entity::Cell(c),
                format!("is missing from the cell list of {f}"),
            );
        }
        match m.other_region(f, Region::Cell(c)) {
            Some(r) if across.contains(&r) => {
                let what = if r.is_exterior() {
                    "has two exterior faces".to_string()
                } else {
                    format!("shares two faces with {r}")
                };
                return bad(Entity::Cell(c), what);
            }
            Some(r) => across.push(r),
            None => {
                return bad(
                    Entity::Cell(c),
                    format!("has {f}, which does not separate it from another region"),
                )
            }
        }
        for &(e, se) in m.face_edges(f) {
            uses.push((e, se.times(s) == Sign::Neg));
            let ed = m.edge(e);
            verts.push(ed.tail);
            verts.push(ed.head);
        }
    }
    // Each edge's uses, in ascending edge order: once along it, once against.
    uses.sort_unstable();
    let mut n_edges = 0i64;
    for run in uses.chunk_by(|a, b| a.0 == b.0) {
        n_edges += 1;
        let e = run[0].0;
        let n = run.iter().filter(|u| u.1).count();
        let p = run.len() - n;
        if p != 1 || n != 1 {
            let what = if p + n == 1 {
                format!("is not closed: {e} borders only one of its faces")
            } else if p + n == 2 {
                format!("is inconsistently oriented along {e}")
            } else {
                format!("uses {e} in {} of its faces", p + n)
            };
            return bad(Entity::Cell(c), what);
        }
    }
    verts.sort_unstable();
    verts.dedup();
    let chi = verts.len() as i64 - n_edges + faces.len() as i64;
    if chi != 2 {
        return bad(
            Entity::Cell(c),
            format!("has Euler characteristic {chi} (2 expected)"),
        );
    }
    if opt.positive_volumes {
        let vol = super::geometry::cell_volume(m, c);
        if vol.is_nan() || vol <= 0.0 {
            return bad(
                Entity::Cell(c),
                format!("has non-positive volume {vol:.6e}"),
            );
        }
    }
    Ok(())
}
