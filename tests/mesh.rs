//! The topology store: validation names the offending element, the journal
//! undoes exactly, compaction and `.vt3d` round trips preserve the tissue.

use spheroid::io::vt3d;
use spheroid::mesh::{
    validate, validate_with, Entity, Mesh, MeshError, Region, Sign, ValidateOptions, Vec3,
};
use std::path::Path;

use spheroid::testkit::fixture50_mesh as aggregate;

fn violation(m: &Mesh) -> (Entity, String) {
    match validate(m) {
        Err(MeshError::Violation { entity, what }) => (entity, what),
        other => panic!("expected a violation, got {other:?}"),
    }
}

#[test]
fn an_open_cell_is_named() {
    let mut m = aggregate();
    let c = m.cells().nth(5).unwrap();
    let mut faces = m.cell_faces(c).to_vec();
    faces.pop();
    m.set_cell_faces(c, faces);
    // The removed face now has a single cell, so its edges see four regions.
    let (e, what) = violation(&m);
    assert!(matches!(e, Entity::Edge(_)), "{e}: {what}");
    assert!(what.contains("regions"), "{what}");
}

#[test]
fn an_inside_out_face_is_caught() {
    let mut m = aggregate();
    let c = m.cells().nth(3).unwrap();
    let mut faces = m.cell_faces(c).to_vec();
    faces[0].1 = faces[0].1.flip();
    let f = faces[0].0;
    m.set_cell_faces(c, faces);
    let (e, what) = violation(&m);
    assert!(e == Entity::Face(f) || e == Entity::Cell(c), "{e}: {what}");
}

#[test]
fn an_inverted_cell_has_negative_volume() {
    let mut m = aggregate();
    // Mirror every vertex: all cells turn inside out.
    for p in m.positions_mut() {
        p.x = -p.x;
    }
    let (e, what) = violation(&m);
    assert!(matches!(e, Entity::Cell(_)), "{e}: {what}");
    assert!(what.contains("volume"), "{what}");
}

#[test]
fn a_broken_face_loop_is_named() {
    let mut m = aggregate();
    let f = m.faces().nth(10).unwrap();
    let mut l = m.face_edges(f).to_vec();
    l.swap(0, 1);
    m.set_face_edges(f, l);
    let (e, what) = violation(&m);
    assert_eq!(e, Entity::Face(f), "{what}");
    assert!(what.contains("loop"), "{what}");
}

#[test]
fn two_exterior_faces_of_one_cell_are_caught() {
    let mut m = aggregate();
    // Detach a bulk face from one of its two cells: that cell gains a second
    // exterior face, or the neighbour pair loses its shared face.
    let f = m
        .faces()
        .find(|&f| {
            m.face_cells(f).len() == 2 && {
                let [(a, _), (b, _)] = m.face_regions(f).unwrap();
                let ca = a.cell().unwrap();
                let cb = b.cell().unwrap();
                m.is_surface_cell(ca) && m.is_surface_cell(cb)
            }
        })
        .unwrap();
    let (c, _) = m.face_cells(f)[0];
    let other = m.face_cells(f)[1].0;
    let faces: Vec<_> = m
        .cell_faces(other)
        .iter()
        .copied()
        .filter(|x| x.0 != f)
        .collect();
    m.set_cell_faces(other, faces);
    let (_, what) = violation(&m);
    assert!(what.contains("regions"), "{what}");
    // Without the degree checks, the rule "one exterior face per cell" fires.
    let opt = ValidateOptions {
        strict_degrees: false,
        positive_volumes: true,
    };
    match validate_with(&m, opt) {
        Err(MeshError::Violation { what, .. }) => {
            assert!(
                what.contains(&format!("{c} has two exterior faces")),
                "{what}"
            )
        }
        r => panic!("{r:?}"),
    }
}

#[test]
fn a_degenerate_edge_is_named() {
    let mut m = aggregate();
    let e = m.edges().next().unwrap();
    let ed = m.edge(e);
    m.set_edge_ends(e, ed.tail, ed.tail);
    let (ent, what) = violation(&m);
    assert!(
        matches!(ent, Entity::Edge(_) | Entity::Vertex(_) | Entity::Face(_)),
        "{what}"
    );
}

#[test]
fn journal_rollback_restores_exactly() {
    let mut m = aggregate();
    let before = vt3d::to_string(&m);
    let before_json = serde_json::to_string(&m).unwrap();
    m.begin();
    let v = m.add_vertex(Vec3::new(1.0, 2.0, 3.0));
    let w = m.add_vertex(Vec3::new(1.0, 2.0, 4.0));
    let e = m.add_edge(v, w);
    let e0 = m.edges().next().unwrap();
    let ed = m.edge(e0);
    m.set_edge_ends(e0, ed.head, ed.tail);
    let c = m.cells().next().unwrap();
    let faces = m.cell_faces(c).to_vec();
    m.remove_cell(c);
    let f = faces[0].0;
    let other: Vec<_> = m.face_cells(f).to_vec();
    for (oc, _) in other {
        let fs: Vec<_> = m
            .cell_faces(oc)
            .iter()
            .copied()
            .filter(|x| x.0 != f)
            .collect();
        m.set_cell_faces(oc, fs);
    }
    m.remove_face(f);
    let _ = e;
    m.rollback();
    assert_eq!(vt3d::to_string(&m), before);
    validate(&m).unwrap();
    // Forward incidence is identical; reverse lists hold the same sets.
    let after: Mesh = serde_json::from_str(&before_json).unwrap();
    for c in m.cells() {
        assert_eq!(m.cell_faces(c), after.cell_faces(c));
    }
}

#[test]
fn compaction_and_vt3d_round_trip_preserve_the_tissue() {
    let m = aggregate();
    let text = vt3d::to_string(&m);
    let back = vt3d::parse(&text, Path::new("roundtrip.vt3d")).unwrap();
    assert_eq!(vt3d::to_string(&back), text);
    assert_eq!(back.positions(), m.positions());
    for c in m.cells() {
        assert_eq!(back.cell_faces(c), m.cell_faces(c));
        let a = spheroid::geometry::cell_volume(&m, c);
        let b = spheroid::geometry::cell_volume(&back, c);
        assert_eq!(a, b);
    }
    let (cm, map) = m.compact();
    assert_eq!(cm.n_cells(), 50);
    assert!(map.vertex.iter().all(|x| x.is_some()));
}

#[test]
fn region_queries_count_the_exterior_as_a_cell() {
    let m = aggregate();
    for v in m.vertices() {
        assert_eq!(m.vertex_regions(v).len(), 4);
        assert_eq!(m.vertex_edges(v).len(), 4);
    }
    let mut surface_vertices = 0;
    for v in m.vertices() {
        if m.vertex_regions(v).contains(&Region::Exterior) {
            surface_vertices += 1;
        }
    }
    assert!(surface_vertices > 0);
    for e in m.edges() {
        let fs = m.faces_around_edge_cyclic(e);
        assert_eq!(fs.len(), 3);
        // Consecutive faces share a region.
        for k in 0..3 {
            let a = m.face_regions(fs[k]).unwrap();
            let b = m.face_regions(fs[(k + 1) % 3]).unwrap();
            assert!(a.iter().any(|x| b.iter().any(|y| x.0 == y.0)));
        }
    }
    for c in m.cells() {
        for (r, f) in m.cell_neighbors(c) {
            assert_eq!(m.shared_face(Region::Cell(c), r), Some(f));
            assert_eq!(
                m.face_sign_in(f, Region::Cell(c)).map(Sign::flip),
                m.face_sign_in(f, r)
            );
        }
    }
}

/// The cell checks on their own (a scope of one cell, so no face or edge
/// check runs first): a cell with a face taken out is not closed along the
/// smallest edge of that face; one whose face is flipped (in its list and
/// the face's) is inconsistently oriented along that face's smallest edge;
/// one that also lists a face twice uses it twice; the fixture's cells are all closed, oriented and of genus 0.
#[test]
fn the_cell_checks_name_the_first_bad_edge() {
    use spheroid::mesh::{validate_scope, Scope};
    let only = |m: &Mesh, c| {
        validate_scope(
            m,
            Scope::Elements {
                vertices: &[],
                edges: &[],
                faces: &[],
                cells: &[c],
            },
            ValidateOptions::default(),
        )
    };
    let m0 = aggregate();
    for c in m0.cells() {
        only(&m0, c).unwrap();
    }
    let c = m0.cells().nth(7).unwrap();
    let mut m = m0.clone();
    let mut faces = m.cell_faces(c).to_vec();
    let (f, _) = faces.remove(2);
    m.set_cell_faces(c, faces);
    let smallest = m.face_edges(f).iter().map(|&(e, _)| e).min().unwrap();
    match only(&m, c) {
        Err(MeshError::Violation { entity, what }) => {
            assert_eq!(entity, Entity::Cell(c));
            assert_eq!(
                what,
                format!("is not closed: {smallest} borders only one of its faces")
            );
        }
        other => panic!("expected a violation, got {other:?}"),
    }
    let mut m = m0.clone();
    let mut faces = m.cell_faces(c).to_vec();
    faces[1].1 = faces[1].1.flip();
    let f = faces[1].0;
    m.set_cell_faces(c, faces);
    let smallest = m.face_edges(f).iter().map(|&(e, _)| e).min().unwrap();
    match only(&m, c) {
        Err(MeshError::Violation { entity, what }) => {
            assert_eq!(entity, Entity::Cell(c));
            assert_eq!(what, format!("is inconsistently oriented along {smallest}"));
        }
        other => panic!("expected a violation, got {other:?}"),
    }
    let mut m = m0.clone();
    let mut faces = m.cell_faces(c).to_vec();
    faces.push(faces[0]);
    m.set_cell_faces(c, faces.clone());
    match only(&m, c) {
        Err(MeshError::Violation { what, .. }) => {
            assert_eq!(what, format!("uses {} twice", faces[0].0));
        }
        other => panic!("expected a violation, got {other:?}"),
    }
}

/// `geometry::cell_volumes` (all cells in one pass) gives each cell the bits
/// of `geometry::cell_volume` at every step of a growing tissue, free face
/// slots among the live ones (left by rearrangements until the next
/// renumbering) included.
#[test]
fn all_cell_volumes_at_once_are_each_cells_volume_to_the_bit() {
    let mut cfg = spheroid::io::config::Config::default();
    cfg.activity.sigma = 0.2;
    // Cells that start growing at once and double within 0.3 τ.
    cfg.proliferation.k0 = 5.0;
    cfg.proliferation.growth_rate = 4.0;
    let (mut sim, p) = spheroid::sim::Simulation::begin(&cfg, aggregate());
    let mut with_holes = 0;
    for _ in 0..600 {
        sim.step(&p).unwrap();
        let m = &sim.tissue.mesh;
        with_holes += usize::from(m.face_capacity() > m.n_faces());
        let all = spheroid::geometry::cell_volumes(m);
        assert_eq!(all.len(), m.cell_capacity());
        let mut live = vec![false; m.cell_capacity()];
        for c in m.cells() {
            let one = spheroid::geometry::cell_volume(m, c);
            assert!(one > 0.0);
            assert_eq!(all[c.idx()].to_bits(), one.to_bits(), "{c}");
            live[c.idx()] = true;
        }
        for (i, v) in all.iter().enumerate() {
            assert!(live[i] || *v == 0.0, "free cell slot {i}: {v}");
        }
    }
    let c = &sim.counters;
    assert!(c.divisions > 0 && c.i_to_h + c.h_to_i > 0, "{c:?}");
    assert!(with_holes > 0, "never a free face slot");
}
