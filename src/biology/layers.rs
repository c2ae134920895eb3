use crate::mesh::{FaceId, Mesh, Region};
use crate::tissue::{FaceClass, Layer, Tissue};
use std::collections::VecDeque;

/// Recompute the layers of `t` from its mesh and the face classes from them
/// and `λ`; bumps `t.layer_version` if either changed. Call after every
/// topological change (and once on a fresh tissue).
pub fn update_layers(t: &mut Tissue, lambda: u32) {
    t.sync_capacity();
    let layer = layers(&t.mesh);
    if layer != t.layer {
        t.layer = layer;
        t.layer_version += 1;
    }
    classify_faces(t, lambda);
}

/// Recompute the face classes of `t` from its current layers and `λ` (a
/// loaded tissue, whose layers are stored but not its classes); bumps
/// `t.layer_version` if they changed.
pub fn classify_faces(t: &mut Tissue, lambda: u32) {
    t.sync_capacity();
    let m = &t.mesh;
    let mut class = vec![FaceClass::Bulk; m.face_capacity()];
    for f in m.faces() {
        class[f.idx()] = face_class(m, f, &t.layer, lambda);
    }
    if class != t.face_class || t.layer_version == 0 {
        t.face_class = class;
        t.layer_version += 1;
    }
}

/// A tissue at rest ([`Tissue::new`]) with its layers and face classes.
pub fn new_tissue(mesh: Mesh, gamma0: f64, lambda: u32) -> Tissue {
    let mut t = Tissue::new(mesh, gamma0);
    update_layers(&mut t, lambda);
    t
}

/// The layer of every cell slot ([`Layer::NONE`] for dead slots and for
/// cells not connected to the surface), by breadth-first search from the
/// surface cells.
pub fn layers(m: &Mesh) -> Vec<Layer> {
    let mut layer = vec![Layer::NONE; m.cell_capacity()];
    let mut queue = VecDeque::new();
    for c in m.cells() {
        if m.is_surface_cell(c) {
            layer[c.idx()] = Layer::SURFACE;
            queue.push_back(c);
        }
    }
    while let Some(c) = queue.pop_front() {
        let l = layer[c.idx()];
        for &(f, _) in m.cell_faces(c) {
            if let Some(Region::Cell(n)) = m.other_region(f, Region::Cell(c)) {
                if layer[n.idx()].is_none() {
                    layer[n.idx()] = l.deeper();
                    queue.push_back(n);
                }
            }
        }
    }
    layer
}

/// The class of face `f`, given the cells' layers and the proliferative depth `λ`.
pub fn face_class(m: &Mesh, f: FaceId, layer: &[Layer], lambda: u32) -> FaceClass {
    let fc = m.face_cells(f);
    if fc.len() == 1 {
        return FaceClass::Exterior;
    }
    let living = |k: usize| super::proliferation::is_living(layer[fc[k].0.idx()], lambda);
    if living(0) != living(1) {
        FaceClass::LivingNecrotic
    } else {
        FaceClass::Bulk
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::cube_block;

    #[test]
    fn layers_of_a_cube_block_count_from_the_surface() {
        let n = 5;
        let m = cube_block(n);
        for c in m.cells() {
            assert!((crate::geometry::cell_volume(&m, c) - 1.0).abs() < 1e-12);
        }
        let l = layers(&m);
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let d = [i, j, k, n - 1 - i, n - 1 - j, n - 1 - k]
                        .into_iter()
                        .min()
                        .unwrap();
                    assert_eq!(
                        l[i + n * (j + n * k)],
                        Layer::new(d as u32 + 1),
                        "cell ({i},{j},{k})"
                    );
                }
            }
        }
        // λ = 1: the LNI is the boundary between the outer shell and the 3×3×3 core.
        let lni = m
            .faces()
            .filter(|&f| face_class(&m, f, &l, 1) == FaceClass::LivingNecrotic)
            .count();
        assert_eq!(lni, 6 * 9);
        let ext = m
            .faces()
            .filter(|&f| face_class(&m, f, &l, 1) == FaceClass::Exterior)
            .count();
        assert_eq!(ext, 6 * 25);
        // λ = 3: everything living, no LNI.
        assert!(m
            .faces()
            .all(|f| face_class(&m, f, &l, 3) != FaceClass::LivingNecrotic));
    }

    #[test]
    fn layers_of_the_fixture_aggregate() {
        let m = crate::testkit::fixture50_mesh();
        let l = layers(&m);
        let ones = m.cells().filter(|c| l[c.idx()] == Layer::SURFACE).count();
        assert_eq!(ones, 45);
        // Every deeper cell touches a cell one layer up and none two up.
        for c in m.cells() {
            let lc = l[c.idx()].depth().unwrap_or(0);
            assert!(lc >= 1);
            let ns: Vec<u32> = m
                .cell_neighbors(c)
                .iter()
                .filter_map(|(r, _)| r.cell().map(|n| l[n.idx()].depth().unwrap_or(0)))
                .collect();
            if lc > 1 {
                assert!(ns.contains(&(lc - 1)));
            }
            assert!(ns.iter().all(|&x| x + 1 >= lc));
        }
    }
}
