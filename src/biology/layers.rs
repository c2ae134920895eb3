use crate::mesh::{CellId, FaceId, Mesh, Region};
use crate::tissue::{FaceClass, Layer, Tissue};
use std::collections::VecDeque;

/// Recompute the layers of `t` from its mesh and the face classes from them
/// and `λ`; bumps `t.layer_version` if either changed. Call after every
/// topological change (and once on a fresh tissue).
///
/// After a first call the update is local: from the cells and faces the
/// mesh's change log names since the last call ([`crate::mesh::Mesh::changes_since`]),
/// a breadth-first update of the layers ([`update_layers_from`]) and new
/// classes for the faces touched and the faces of the cells whose layer
/// changed. The result equals the full recomputation (tested); without a
/// log that reaches back (another mesh, another `λ`) it is the full one.
pub fn update_layers(t: &mut Tissue, lambda: u32) {
    t.sync_capacity();
    let key = (t.mesh.lineage(), t.mesh.topology_version(), lambda);
    let changes = t
        .layers_for
        .filter(|&(_, _, l)| l == lambda && t.layer_version > 0)
        .and_then(|(lineage, version, _)| t.mesh.changes_since(lineage, version));
    match changes {
        Some(ch) => {
            let m = &t.mesh;
            // New slots are classified below (a new face is in the log).
            t.face_class.resize(m.face_capacity(), FaceClass::Bulk);
            let mut seeds: Vec<CellId> = ch.cells().collect();
            seeds.sort_unstable();
            seeds.dedup();
            let mut changed = Vec::new();
            update_layers_from(m, &mut t.layer, &seeds, &mut changed);
            let mut faces: Vec<FaceId> = ch.faces().filter(|&f| m.face_alive(f)).collect();
            for &c in &changed {
                if m.cell_alive(c) {
                    faces.extend(m.cell_faces(c).iter().map(|&(f, _)| f));
                }
            }
            faces.sort_unstable();
            faces.dedup();
            let mut any = !changed.is_empty();
            for f in faces {
                let class = face_class(m, f, &t.layer, lambda);
                if t.face_class[f.idx()] != class {
                    t.face_class[f.idx()] = class;
                    any = true;
                }
            }
            if any {
                t.layer_version += 1;
            }
        }
        None => {
            let layer = layers(&t.mesh);
            if layer != t.layer {
                t.layer = layer;
                t.layer_version += 1;
            }
            classify_faces(t, lambda);
        }
    }
    t.layers_for = Some(key);
}

/// The cells on the other sides of `c`'s faces.
/// Append `c` to the bucket of depth `d`, making the buckets up to it.
fn push(buckets: &mut Vec<Vec<CellId>>, c: CellId, d: usize) {
    if buckets.len() <= d {
        buckets.resize_with(d + 1, Vec::new);
    }
    buckets[d].push(c);
}

fn neighbours(m: &Mesh, c: CellId) -> impl Iterator<Item = CellId> + '_ {
    m.cell_faces(c)
        .iter()
        .filter_map(move |&(f, _)| match m.other_region(f, Region::Cell(c)) {
            Some(Region::Cell(n)) => Some(n),
            _ => None,
        })
}

/// Update `layer`, the layers ([`layers`]) of a mesh before some topological
/// changes, to the layers of `m` after them, given `seeds`: every cell whose
/// neighbours or whose exterior faces changed (the cells of the mesh's change
/// log). The cells whose layer changed are appended to `changed`.
///
/// Unit-weight dynamic breadth-first search: (1) in increasing old depth,
/// each seed, and each cell one deeper than a cell found unsupported, keeps
/// its depth if it is a surface cell or has a supported neighbour one layer
/// up, else it is *unsupported* (its depth may have grown); (2) the
/// unsupported cells are cleared and a breadth-first relaxation from the
/// seeds and the supported neighbours of the unsupported cells sets every
/// depth that can fall. The supported depths are upper bounds of the true
/// ones (a chain of supported cells leads to the surface), and after (2)
/// every face satisfies `d(b) ≤ d(a) + 1`, so the depths are the exact ones.
pub fn update_layers_from(
    m: &Mesh,
    layer: &mut [Layer],
    seeds: &[CellId],
    changed: &mut Vec<CellId>,
) {
    // 0: not looked at, 1: queued, 2: supported, 3: unsupported.
    let mut state = vec![0u8; layer.len()];
    let mut buckets: Vec<Vec<CellId>> = Vec::new();
    let mut unsupported = Vec::new();
    let depth_of = |l: Layer| l.depth().map_or(0, |d| d as usize);
    for &c in seeds {
        if !m.cell_alive(c) {
            if !layer[c.idx()].is_none() {
                layer[c.idx()] = Layer::NONE;
                changed.push(c);
            }
            continue;
        }
        match layer[c.idx()].depth() {
            None => {
                state[c.idx()] = 3;
                unsupported.push(c);
            }
            Some(d) => {
                state[c.idx()] = 1;
                push(&mut buckets, c, d as usize);
            }
        }
    }
    let mut d = 1;
    while d < buckets.len() {
        let mut k = 0;
        while k < buckets[d].len() {
            let c = buckets[d][k];
            k += 1;
            let supported = m.is_surface_cell(c)
                || (d > 1
                    && neighbours(m, c)
                        .any(|n| depth_of(layer[n.idx()]) == d - 1 && state[n.idx()] != 3));
            if supported {
                state[c.idx()] = 2;
                continue;
            }
            state[c.idx()] = 3;
            unsupported.push(c);
            for n in neighbours(m, c) {
                if depth_of(layer[n.idx()]) == d + 1 && state[n.idx()] == 0 {
                    state[n.idx()] = 1;
                    push(&mut buckets, n, d + 1);
                }
            }
        }
        d += 1;
    }
    // (2) Relaxation in increasing depth.
    let mut queue: Vec<Vec<CellId>> = Vec::new();
    let old: Vec<Layer> = unsupported.iter().map(|c| layer[c.idx()]).collect();
    for &c in &unsupported {
        layer[c.idx()] = Layer::NONE;
    }
    for &c in &unsupported {
        if m.is_surface_cell(c) {
            layer[c.idx()] = Layer::SURFACE;
            push(&mut queue, c, 1);
        }
        for n in neighbours(m, c) {
            if let Some(dn) = layer[n.idx()].depth() {
                push(&mut queue, n, dn as usize);
            }
        }
    }
    for &c in seeds {
        if m.cell_alive(c) && state[c.idx()] == 2 {
            if m.is_surface_cell(c) && layer[c.idx()] != Layer::SURFACE {
                layer[c.idx()] = Layer::SURFACE;
                changed.push(c);
            }
            push(&mut queue, c, depth_of(layer[c.idx()]));
        }
    }
    let mut d = 1;
    while d < queue.len() {
        let mut k = 0;
        while k < queue[d].len() {
            let c = queue[d][k];
            k += 1;
            if depth_of(layer[c.idx()]) != d {
                continue;
            }
            for n in neighbours(m, c).collect::<Vec<_>>() {
                let dn = layer[n.idx()];
                if dn.is_none() || depth_of(dn) > d + 1 {
                    if state[n.idx()] != 3 {
                        changed.push(n);
                    }
                    layer[n.idx()] = Layer::new(d as u32 + 1);
                    push(&mut queue, n, d + 1);
                }
            }
        }
        d += 1;
    }
    changed.extend(
        unsupported
            .iter()
            .zip(&old)
            .filter(|(c, l)| layer[c.idx()] != **l)
            .map(|(c, _)| *c),
    );
    changed.sort_unstable();
    changed.dedup();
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

    /// Layers by breadth-first search from the surface cells and `extra`.
    fn layers_with_sources(m: &Mesh, extra: &[CellId]) -> Vec<Layer> {
        let mut layer = vec![Layer::NONE; m.cell_capacity()];
        let mut queue = VecDeque::new();
        for c in m.cells() {
            if m.is_surface_cell(c) || extra.contains(&c) {
                layer[c.idx()] = Layer::SURFACE;
                queue.push_back(c);
            }
        }
        while let Some(c) = queue.pop_front() {
            for n in neighbours(m, c) {
                if layer[n.idx()].is_none() {
                    layer[n.idx()] = layer[c.idx()].deeper();
                    queue.push_back(n);
                }
            }
        }
        layer
    }

    /// The dynamic update when depths rise (the case the random rewrites of
    /// `energy::topology::tests` rarely reach below the surface layer): the
    /// layers of a 7 × 7 × 7 block as if its centre cell had had an exterior
    /// face, updated with the centre as the one seed, are the block's true
    /// layers (the centre and its neighbours go deeper).
    #[test]
    fn dynamic_update_follows_rising_depths() {
        let n = 7;
        let m = cube_block(n);
        let truth = layers(&m);
        let centre = CellId::from_idx(3 + n * (3 + n * 3));
        let with = layers_with_sources(&m, &[centre]);
        let mut layer = with.clone();
        let mut changed = Vec::new();
        update_layers_from(&m, &mut layer, &[centre], &mut changed);
        assert_eq!(layer, truth);
        let differ: Vec<CellId> = m
            .cells()
            .filter(|c| with[c.idx()] != truth[c.idx()])
            .collect();
        // The centre (depth 4, was 1) and its six neighbours (3, were 2).
        assert_eq!(differ.len(), 7);
        assert_eq!(changed, differ);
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
