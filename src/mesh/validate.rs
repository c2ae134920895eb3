//! Full validation of the invariants of a tissue (MODEL.md §1, REWRITES.md),
//! with the exterior counted as a cell.

use super::ids::{CellId, EdgeId, FaceId, Region, Sign, VertexId};
use super::store::Mesh;
use super::MeshError;
use std::collections::{HashMap, HashSet};
use std::fmt;

/// The element a validation failure is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Entity {
    Vertex(VertexId),
    Edge(EdgeId),
    Face(FaceId),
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

/// Check every invariant of a valid tissue; the error names the offending element.
pub fn validate(m: &Mesh) -> Result<(), MeshError> {
    validate_with(m, ValidateOptions::default())
}

/// [`validate`] with a choice of the optional checks.
pub fn validate_with(m: &Mesh, opt: ValidateOptions) -> Result<(), MeshError> {
    // Vertices: finite positions; reverse incidence matches edges.
    for v in m.vertices() {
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
    }
    // Edges.
    let mut pairs: HashMap<(VertexId, VertexId), EdgeId> = HashMap::new();
    for e in m.edges() {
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
        let key = (ed.tail.min(ed.head), ed.tail.max(ed.head));
        if let Some(o) = pairs.insert(key, e) {
            return bad(Entity::Edge(e), format!("joins the same vertices as {o}"));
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
            let nr = m.edge_regions(e).len();
            if nr != 3 {
                return bad(
                    Entity::Edge(e),
                    format!("lies between {nr} regions (3 expected)"),
                );
            }
        }
    }
    // Faces.
    let mut region_pairs: HashMap<(Region, Region), FaceId> = HashMap::new();
    for f in m.faces() {
        let edges = m.face_edges(f);
        let n = edges.len();
        if n < 3 {
            return bad(
                Entity::Face(f),
                format!("has {n} sides (at least 3 needed)"),
            );
        }
        let mut seen_e = HashSet::new();
        let mut seen_v = HashSet::new();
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
            if !seen_e.insert(e) {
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
            if m.face_vertices(f)[k] != v {
                return bad(Entity::Face(f), "vertex cache out of step with its loop");
            }
            if !seen_v.insert(v) {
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
        let [(ra, _), (rb, _)] = m.face_regions(f).unwrap();
        let key = (ra.min(rb), ra.max(rb));
        if let Some(o) = region_pairs.insert(key, f) {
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
    }
    // Two faces share at most one edge.
    for f in m.faces() {
        let mut count: HashMap<FaceId, usize> = HashMap::new();
        for &(e, _) in m.face_edges(f) {
            for &g in m.edge_faces(e) {
                if g != f {
                    let c = count.entry(g).or_insert(0);
                    *c += 1;
                    if *c > 1 {
                        return bad(Entity::Face(f), format!("shares two edges with {g}"));
                    }
                }
            }
        }
    }
    // Vertex degrees.
    if opt.strict_degrees {
        for v in m.vertices() {
            let ne = m.vertex_edges(v).len();
            if ne != 4 {
                return bad(Entity::Vertex(v), format!("joins {ne} edges (4 expected)"));
            }
            let nr = m.vertex_regions(v).len();
            if nr != 4 {
                return bad(
                    Entity::Vertex(v),
                    format!("touches {nr} regions (4 expected)"),
                );
            }
        }
    }
    // Cells: closed, consistently oriented, genus 0, positive volume.
    for c in m.cells() {
        let faces = m.cell_faces(c);
        if faces.len() < 4 {
            return bad(
                Entity::Cell(c),
                format!("has {} faces (at least 4 needed)", faces.len()),
            );
        }
        let mut seen_f = HashSet::new();
        let mut dir_use: HashMap<EdgeId, [u32; 2]> = HashMap::new();
        let mut verts = HashSet::new();
        for &(f, s) in faces {
            if !m.face_alive(f) {
                return bad(Entity::Cell(c), format!("uses dead {f}"));
            }
            if !seen_f.insert(f) {
                return bad(Entity::Cell(c), format!("uses {f} twice"));
            }
            if !m.face_cells(f).contains(&(c, s)) {
                return bad(
                    Entity::Cell(c),
                    format!("is missing from the cell list of {f}"),
                );
            }
            for &(e, se) in m.face_edges(f) {
                let d = se.times(s);
                let slot = dir_use.entry(e).or_insert([0, 0]);
                slot[(d == Sign::Neg) as usize] += 1;
                let ed = m.edge(e);
                verts.insert(ed.tail);
                verts.insert(ed.head);
            }
        }
        for (e, [p, n]) in &dir_use {
            if *p != 1 || *n != 1 {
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
        let chi = verts.len() as i64 - dir_use.len() as i64 + faces.len() as i64;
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
    }
    Ok(())
}
