use crate::mesh::{FaceId, Mesh, Region};
use std::collections::VecDeque;

/// The layer of every cell slot (0 for dead slots and for cells not connected
/// to the surface), by breadth-first search from the surface cells.
pub fn layers(m: &Mesh) -> Vec<u32> {
    let mut layer = vec![0u32; m.cell_capacity()];
    let mut queue = VecDeque::new();
    for c in m.cells() {
        if m.is_surface_cell(c) {
            layer[c.idx()] = 1;
            queue.push_back(c);
        }
    }
    while let Some(c) = queue.pop_front() {
        let l = layer[c.idx()];
        for &(f, _) in m.cell_faces(c) {
            if let Some(Region::Cell(n)) = m.other_region(f, Region::Cell(c)) {
                if layer[n.idx()] == 0 {
                    layer[n.idx()] = l + 1;
                    queue.push_back(n);
                }
            }
        }
    }
    layer
}

/// The tension class of a face (MODEL.md §2).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaceClass {
    /// Bounds the exterior: tension `Γ`.
    Exterior,
    /// Between a living and a necrotic cell: tension `Γ_LNI`.
    LivingNecrotic,
    /// Any other face: tension `gamma_bulk` (1).
    Bulk,
}

/// The class of face `f`, given the cells' layers and the proliferative depth `λ`.
pub fn face_class(m: &Mesh, f: FaceId, layer: &[u32], lambda: u32) -> FaceClass {
    let fc = m.face_cells(f);
    if fc.len() == 1 {
        return FaceClass::Exterior;
    }
    let living = |k: usize| {
        let l = layer[fc[k].0.idx()];
        l >= 1 && l <= lambda
    };
    if living(0) != living(1) {
        FaceClass::LivingNecrotic
    } else {
        FaceClass::Bulk
    }
}
