//! I → H: an edge shorter than `ℓ_th` becomes a triangle (docs/model.md §6).

use super::transitions::*;
use crate::geometry::face_centre;
use crate::mesh::{EdgeId, Entity, FaceId, Mesh, Region, Sign, Vec3, VertexId};

/// The named neighbourhood of an edge (docs/model.md §6, "I→H", indices 0-based:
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

/// Check the I → H preconditions (docs/model.md §6) on a valid tissue (the age,
/// length and shrinking rules are the trigger's, see [`crate::rewrite::sweep_candidates`]).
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
/// ends (docs/model.md §6), the new vertices at distance `l_new` from the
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
