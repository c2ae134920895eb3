use spheroid::geometry::cell_volume;
use spheroid::io::vt3d;
use spheroid::mesh::validate;
use std::path::Path;

fn path() -> &'static Path {
    Path::new(spheroid::testkit::AGGREGATE50)
}

#[test]
fn reads_the_published_aggregate() {
    let m = vt3d::read(path()).unwrap();
    assert_eq!(m.n_vertices(), 225);
    assert_eq!(m.n_edges(), 450);
    assert_eq!(m.n_faces(), 276);
    assert_eq!(m.n_cells(), 50);
    let surface: Vec<_> = m.cells().filter(|&c| m.is_surface_cell(c)).collect();
    assert_eq!(surface.len(), 43);
    for &c in &surface {
        assert_eq!(m.exterior_faces_of(c).count(), 1, "{c}");
    }
    validate(&m).unwrap();
    for c in m.cells() {
        let v = cell_volume(&m, c);
        assert!((0.96..=0.99).contains(&v), "{c}: volume {v}");
    }
}
