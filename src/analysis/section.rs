//! The exact cut of the tissue by a plane.
//!
//! Every face is the fan of triangles `(c_f, r_k, r_{k+1})` about its vertex mean
//! `c_f` (the same surface whose areas and volumes [`crate::geometry`] measures),
//! so the cut is exact for that piecewise-flat surface: each fan triangle that the
//! plane crosses contributes one straight segment.
//!
//! **Sides.** A point `x` is on the positive side when `d(x) = (x − p)·n ≥ 0`.
//! Counting points *on* the plane as positive is a symbolic perturbation: it is
//! the limit of the cut by the plane shifted by `−ε n`, `ε → 0⁺`. It needs no
//! tolerance, is deterministic, and never meets a degenerate case: a triangle
//! edge is cut only when its ends are on strictly different sides, and then
//! `d_a − d_b ≠ 0`. A plane through a vertex gives cut points at that vertex
//! (zero-length segments are dropped from the loops); a face lying in the plane
//! counts as above it.
//!
//! **Cut points** are named by the triangle edge they lie on, a mesh edge or a
//! spoke `c_f → r_k` of face `f`, and computed from that edge's ends in a fixed
//! order, so the faces around an edge produce the same point bit for bit and the
//! segments chain into loops combinatorially, never by comparing coordinates.
//!
//! **Orientation.** Walking a triangle `(a, b, c)` whose right-hand normal `N`
//! points out of a region, the segment runs from the cut on the edge that goes
//! from the positive to the negative side to the cut on the edge that goes back.
//! That direction is `n × N` (projected), so each region's section is traversed
//! anticlockwise about `n`: outer loops have positive signed area
//! `½ Σ ((p_i − p) × (p_{i+1} − p))·n`, holes negative. The outline (the cut of
//! the exterior faces, oriented out of the tissue) encloses exactly the union of
//! the cells' polygons, because each interior face's segments are shared by its
//! two cells with opposite directions.

use crate::geometry::face_centre;
use crate::mesh::{CellId, EdgeId, FaceId, Mesh, Region, Sign, Vec3, VertexId};
use std::collections::BTreeMap;

/// A cutting plane with an orthonormal frame `(u, v, normal)`, `u × v = normal`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// A point of the plane: the origin of the in-plane coordinates.
    pub point: Vec3,
    /// The unit normal.
    pub normal: Vec3,
    /// The first in-plane unit axis.
    pub u: Vec3,
    /// The second in-plane unit axis, `normal × u`.
    pub v: Vec3,
}

impl Plane {
    /// The plane through `point` with normal `normal` (normalised); `None` for a
    /// zero or non-finite normal or point. For `normal = z`, `u = x` and `v = y`.
    pub fn new(point: Vec3, normal: Vec3) -> Option<Plane> {
        let len = normal.norm();
        if !len.is_finite() || len <= 0.0 || !point.iter().all(|x| x.is_finite()) {
            return None;
        }
        let n = normal / len;
        let a = if n.x.abs() < 0.9 {
            Vec3::x()
        } else {
            Vec3::y()
        };
        let u = (a - n * a.dot(&n)).normalize();
        let v = n.cross(&u);
        Some(Plane {
            point,
            normal: n,
            u,
            v,
        })
    }
    /// Signed distance `(x − p)·n`.
    #[inline]
    pub fn distance(&self, x: &Vec3) -> f64 {
        (x - self.point).dot(&self.normal)
    }
    /// In-plane coordinates `((x − p)·u, (x − p)·v)`.
    #[inline]
    pub fn coords(&self, x: &Vec3) -> [f64; 2] {
        let d = x - self.point;
        [d.dot(&self.u), d.dot(&self.v)]
    }
}

/// The cut of one face: its two sides and its segments.
#[derive(Clone, Debug, PartialEq)]
pub struct FaceCut {
    /// The cut face.
    pub face: FaceId,
    /// `[the region the face's normal points out of (Σ = +1), the other one]`.
    pub sides: [Region; 2],
    /// Segments directed anticlockwise about the plane normal around `sides[0]`'s section.
    pub segments: Vec<[Vec3; 2]>,
}

/// The section of one cell: closed loops (first point not repeated).
#[derive(Clone, Debug, PartialEq)]
pub struct CellSection {
    /// The cut cell.
    pub cell: CellId,
    /// Anticlockwise about the normal for outer boundaries, clockwise for holes.
    pub loops: Vec<Vec<Vec3>>,
    /// Signed area of the loops (positive for a proper section).
    pub area: f64,
}

/// The cut of a tissue by a plane.
#[derive(Clone, Debug, PartialEq)]
pub struct CrossSection {
    /// The cutting plane.
    pub plane: Plane,
    /// The cut cells, sorted by handle.
    pub cells: Vec<CellSection>,
    /// The spheroid's outline: closed loops, anticlockwise about the normal
    /// around the tissue (holes, if any, clockwise).
    pub outline: Vec<Vec<Vec3>>,
    /// Every cut face, sorted by handle.
    pub faces: Vec<FaceCut>,
}

/// Why a cross-section could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SectionError {
    /// The plane's point or normal is not finite, or the normal is zero.
    #[error("the cutting plane needs a finite point and a non-zero finite normal")]
    BadPlane,
    /// The segments of this region (a cell, or the exterior: the outline)
    /// do not join into closed loops.
    #[error("the cut of {0} does not close into loops (its faces do not form a closed surface)")]
    Open(Region),
}

/// The triangle edge a cut point lies on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum CutKey {
    Edge(EdgeId),
    Spoke(FaceId, VertexId),
}

type Seg = (CutKey, CutKey, Vec3, Vec3);

/// Signed area of a closed loop, about the plane's normal.
pub fn loop_area(plane: &Plane, pts: &[Vec3]) -> f64 {
    let n = pts.len();
    let mut a = 0.0;
    for k in 0..n {
        let p = pts[k] - plane.point;
        let q = pts[(k + 1) % n] - plane.point;
        a += p.cross(&q).dot(&plane.normal);
    }
    0.5 * a
}

/// Length of a closed loop.
pub fn loop_length(pts: &[Vec3]) -> f64 {
    let n = pts.len();
    (0..n).map(|k| (pts[(k + 1) % n] - pts[k]).norm()).sum()
}

/// Chain directed segments into closed loops, starting from the smallest key.
fn chain(segs: &[Seg], region: Region) -> Result<Vec<Vec<Vec3>>, SectionError> {
    let mut next: BTreeMap<CutKey, usize> = BTreeMap::new();
    for (i, s) in segs.iter().enumerate() {
        if next.insert(s.0, i).is_some() {
            return Err(SectionError::Open(region));
        }
    }
    let mut used = vec![false; segs.len()];
    let mut loops = Vec::new();
    for (_, &first) in next.iter() {
        if used[first] {
            continue;
        }
        let mut pts: Vec<Vec3> = Vec::new();
        let mut i = first;
        loop {
            if used[i] {
                return Err(SectionError::Open(region));
            }
            used[i] = true;
            let (_, end, p, _) = segs[i];
            if pts.last() != Some(&p) {
                pts.push(p);
            }
            match next.get(&end) {
                Some(&j) if j == first => break,
                Some(&j) => i = j,
                None => return Err(SectionError::Open(region)),
            }
        }
        while pts.len() > 1 && pts.first() == pts.last() {
            pts.pop();
        }
        if pts.len() >= 3 {
            loops.push(pts);
        }
    }
    Ok(loops)
}

/// The exact cut of the mesh by the plane through `point` with normal `normal`.
pub fn cross_section(mesh: &Mesh, point: Vec3, normal: Vec3) -> Result<CrossSection, SectionError> {
    let plane = Plane::new(point, normal).ok_or(SectionError::BadPlane)?;
    let mut dist = vec![0.0; mesh.vertex_capacity()];
    for v in mesh.vertices() {
        dist[v.idx()] = plane.distance(&mesh.pos(v));
    }
    let mut faces = Vec::new();
    // Directed segments of each region (cells and, for the outline, the exterior
    // seen from inside: oriented out of the tissue).
    let mut by_cell: BTreeMap<CellId, Vec<Seg>> = BTreeMap::new();
    let mut outline_segs: Vec<Seg> = Vec::new();
    for f in mesh.faces() {
        let fc = mesh.face_cells(f);
        if fc.is_empty() {
            continue;
        }
        let vs = mesh.face_vertices(f);
        let es = mesh.face_edges(f);
        let up = |d: f64| d >= 0.0;
        let any_up = vs.iter().any(|v| up(dist[v.idx()]));
        let any_down = vs.iter().any(|v| !up(dist[v.idx()]));
        let c = face_centre(mesh, f);
        let dc = plane.distance(&c);
        let (some_up, some_down) = (any_up || up(dc), any_down || !up(dc));
        if !(some_up && some_down) {
            continue;
        }
        let edge_point = |e: EdgeId| -> Vec3 {
            let ed = mesh.edge(e);
            let (a, b) = (mesh.pos(ed.tail), mesh.pos(ed.head));
            let (da, db) = (dist[ed.tail.idx()], dist[ed.head.idx()]);
            a + (b - a) * (da / (da - db))
        };
        let spoke_point = |v: VertexId| -> Vec3 {
            let r = mesh.pos(v);
            let dr = dist[v.idx()];
            c + (r - c) * (dc / (dc - dr))
        };
        let n = vs.len();
        let mut segs: Vec<Seg> = Vec::new();
        for k in 0..n {
            let (vk, vk1) = (vs[k], vs[(k + 1) % n]);
            // Triangle (c, r_k, r_{k+1}); its edges in order with their keys.
            let ds = [dc, dist[vk.idx()], dist[vk1.idx()]];
            let keys = [
                CutKey::Spoke(f, vk),
                CutKey::Edge(es[k].0),
                CutKey::Spoke(f, vk1),
            ];
            let mut start = None;
            let mut end = None;
            for j in 0..3 {
                let (da, db) = (ds[j], ds[(j + 1) % 3]);
                if up(da) == up(db) {
                    continue;
                }
                let key = keys[j];
                let p = match key {
                    CutKey::Edge(e) => edge_point(e),
                    CutKey::Spoke(_, v) => spoke_point(v),
                };
                if up(da) {
                    start = Some((key, p));
                } else {
                    end = Some((key, p));
                }
            }
            if let (Some((ka, pa)), Some((kb, pb))) = (start, end) {
                segs.push((ka, kb, pa, pb));
            }
        }
        if segs.is_empty() {
            continue;
        }
        let mut sides = [Region::Exterior; 2];
        for &(cell, s) in fc {
            let list = by_cell.entry(cell).or_default();
            match s {
                Sign::Pos => {
                    sides[0] = Region::Cell(cell);
                    list.extend(segs.iter().copied());
                }
                Sign::Neg => {
                    sides[1] = Region::Cell(cell);
                    list.extend(segs.iter().map(|&(a, b, p, q)| (b, a, q, p)));
                }
            }
            if fc.len() == 1 {
                match s {
                    Sign::Pos => outline_segs.extend(segs.iter().copied()),
                    Sign::Neg => outline_segs.extend(segs.iter().map(|&(a, b, p, q)| (b, a, q, p))),
                }
            }
        }
        faces.push(FaceCut {
            face: f,
            sides,
            segments: segs.iter().map(|s| [s.2, s.3]).collect(),
        });
    }
    let mut cells = Vec::with_capacity(by_cell.len());
    for (cell, segs) in &by_cell {
        let loops = chain(segs, Region::Cell(*cell))?;
        if loops.is_empty() {
            continue;
        }
        let area = loops.iter().map(|l| loop_area(&plane, l)).sum();
        cells.push(CellSection {
            cell: *cell,
            loops,
            area,
        });
    }
    let outline = chain(&outline_segs, Region::Exterior)?;
    Ok(CrossSection {
        plane,
        cells,
        outline,
        faces,
    })
}

/// The cut through the tissue's centre (the mean of its vertices) with the given normal.
pub fn central_section(mesh: &Mesh, normal: Vec3) -> Result<CrossSection, SectionError> {
    cross_section(mesh, crate::geometry::tissue_centre(mesh), normal)
}

impl CrossSection {
    /// The section of cell `c`, if the plane cuts it.
    pub fn cell(&self, c: CellId) -> Option<&CellSection> {
        self.cells
            .binary_search_by_key(&c, |s| s.cell)
            .ok()
            .map(|i| &self.cells[i])
    }
    /// Length of the outline, `P`.
    pub fn perimeter(&self) -> f64 {
        self.outline.iter().map(|l| loop_length(l)).sum()
    }
    /// Area enclosed by the outline, `A_cs` (holes subtracted).
    pub fn area(&self) -> f64 {
        self.outline.iter().map(|l| loop_area(&self.plane, l)).sum()
    }
    /// Sum of the cut cells' areas (equal to [`CrossSection::area`] up to rounding).
    pub fn cells_area(&self) -> f64 {
        self.cells.iter().map(|c| c.area).sum()
    }
    /// `S = P / √(4π A_cs)`: 1 for a circle, larger for a rough outline;
    /// `None` when the plane misses the tissue.
    pub fn reduced_perimeter(&self) -> Option<f64> {
        let a = self.area();
        (a > 0.0).then(|| self.perimeter() / (4.0 * std::f64::consts::PI * a).sqrt())
    }
    /// The segments of the faces between two real cells of different classes,
    /// e.g. the living–necrotic interface with `class = |c| necrotic[c.idx()]`.
    pub fn interface_segments(&self, class: impl Fn(CellId) -> bool) -> Vec<[Vec3; 2]> {
        let mut out = Vec::new();
        for fc in &self.faces {
            if let [Region::Cell(a), Region::Cell(b)] = fc.sides {
                if class(a) != class(b) {
                    out.extend(fc.segments.iter().copied());
                }
            }
        }
        out
    }
    /// Total length of [`CrossSection::interface_segments`].
    pub fn interface_length(&self, class: impl Fn(CellId) -> bool) -> f64 {
        self.interface_segments(class)
            .iter()
            .map(|[a, b]| (b - a).norm())
            .sum()
    }
}

/// `S` of a section (see [`CrossSection::reduced_perimeter`]).
pub fn reduced_perimeter(section: &CrossSection) -> Option<f64> {
    section.reduced_perimeter()
}
