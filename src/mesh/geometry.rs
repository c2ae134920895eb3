//! Areas, volumes and centres of the tissue's elements.
//!
//! Definitions (the standard 3D vertex-model ones, docs/model.md §1):
//!
//! * face centre `c_f = (1/n) Σ_k r_k`, the mean of the face's vertices;
//! * face area `A_f = Σ_k |t_k|`, with the fan triangles
//!   `t_k = ½ (r_k − c_f) × (r_{k+1} − c_f)`;
//! * face vector area `a_f = Σ_k t_k` (the normal by the right-hand rule);
//! * cell volume `V_m = Σ_f Σ_mf ⅓ (c_f − o)·a_f`, the divergence theorem over
//!   the fan triangles. Each fan triangle is planar and contains `c_f`, so its
//!   flux of `x − o` is exactly `(c_f − o)·t_k`; this equals the sum of the
//!   signed tetrahedra `(o, c_f, r_k, r_{k+1})`. The sum does not depend on the
//!   reference point `o` for a closed cell; a point on the cell (the centre of
//!   its first face) keeps rounding small.
//!
//! The hot-loop versions with gradients live in [`crate::energy`].

use super::{CellId, FaceId, Mesh, Vec3};

/// Mean of the face's vertices.
pub fn face_centre(m: &Mesh, f: FaceId) -> Vec3 {
    let vs = m.face_vertices(f);
    let mut c = Vec3::zeros();
    for &v in vs {
        c += m.pos(v);
    }
    c / vs.len() as f64
}

/// Face area and vector area from the fan about the vertex mean.
pub fn face_area_vector(m: &Mesh, f: FaceId) -> (f64, Vec3) {
    let vs = m.face_vertices(f);
    let c = face_centre(m, f);
    let n = vs.len();
    let mut area = 0.0;
    let mut vec = Vec3::zeros();
    for k in 0..n {
        let a = m.pos(vs[k]) - c;
        let b = m.pos(vs[(k + 1) % n]) - c;
        let t = 0.5 * a.cross(&b);
        area += t.norm();
        vec += t;
    }
    (area, vec)
}

/// Face area (fan about the vertex mean).
pub fn face_area(m: &Mesh, f: FaceId) -> f64 {
    face_area_vector(m, f).0
}

/// Signed volume of a cell (positive for a well-oriented cell).
pub fn cell_volume(m: &Mesh, c: CellId) -> f64 {
    let faces = m.cell_faces(c);
    let Some(&(f0, _)) = faces.first() else {
        return 0.0;
    };
    let o = face_centre(m, f0);
    let mut vol = 0.0;
    for &(f, s) in faces {
        let cf = face_centre(m, f);
        let (_, a) = face_area_vector(m, f);
        vol += s.f() * (cf - o).dot(&a);
    }
    vol / 3.0
}

/// The face's centre and vector area, as [`face_centre`] and
/// [`face_area_vector`] compute them (the same operations in the same order).
fn face_centre_vector_area(m: &Mesh, f: FaceId) -> (Vec3, Vec3) {
    let vs = m.face_vertices(f);
    let n = vs.len();
    let mut c = Vec3::zeros();
    for &v in vs {
        c += m.pos(v);
    }
    let c = c / n as f64;
    let mut vec = Vec3::zeros();
    for k in 0..n {
        let a = m.pos(vs[k]) - c;
        let b = m.pos(vs[(k + 1) % n]) - c;
        vec += 0.5 * a.cross(&b);
    }
    (c, vec)
}

/// The signed volumes of all cells, by cell slot (0 for a free slot): each
/// the same bits as [`cell_volume`], from one pass over the faces (each
/// face's centre and vector area computed once, not once per side) and one
/// over the cells.
pub fn cell_volumes(m: &Mesh) -> Vec<f64> {
    let mut face = vec![(Vec3::zeros(), Vec3::zeros()); m.face_capacity()];
    for f in m.faces() {
        face[f.idx()] = face_centre_vector_area(m, f);
    }
    let mut vol = vec![0.0; m.cell_capacity()];
    for c in m.cells() {
        let faces = m.cell_faces(c);
        let Some(&(f0, _)) = faces.first() else {
            continue;
        };
        let o = face[f0.idx()].0;
        let mut v = 0.0;
        for &(f, s) in faces {
            let (cf, a) = &face[f.idx()];
            v += s.f() * (cf - o).dot(a);
        }
        vol[c.idx()] = v / 3.0;
    }
    vol
}

/// Mean of a cell's distinct vertices.
pub fn cell_centre(m: &Mesh, c: CellId) -> Vec3 {
    let vs = m.cell_vertices(c);
    let mut s = Vec3::zeros();
    for &v in &vs {
        s += m.pos(v);
    }
    s / vs.len().max(1) as f64
}

/// Mean of all live vertex positions (the spheroid's centre).
pub fn tissue_centre(m: &Mesh) -> Vec3 {
    let mut s = Vec3::zeros();
    let mut n = 0usize;
    for v in m.vertices() {
        s += m.pos(v);
        n += 1;
    }
    s / n.max(1) as f64
}
