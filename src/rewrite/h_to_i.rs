//! H → I: a small triangle becomes an edge (docs/model.md §6).

use super::transitions::*;
use crate::geometry::{cell_centre, face_centre};
use crate::mesh::{EdgeId, Entity, FaceId, Mesh, Region, Sign, Vec3, VertexId};

/// The named neighbourhood of a triangle (docs/model.md §6, "H→I", 0-based:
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

/// Check the H → I preconditions (docs/model.md §6) on a valid tissue (the age,
/// length and shrinking rules are the trigger's, see [`crate::rewrite::sweep_candidates`]; distinctness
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

/// Replace the triangle `t` by an edge of length `2 l_new` through its centre
/// (docs/model.md §6). On error the mesh is unchanged.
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
