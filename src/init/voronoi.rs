//! Voronoi tessellation of a point set in a box, cell by cell, by clipping a
//! convex polyhedron with bisector planes.
//!
//! The cell of generator `i` is `{x : |x − x_i| ≤ |x − x_j| ∀ j}` clipped to the
//! box. It starts as a cube about `x_i` (a *local* cube, shrunk to the box where
//! the box is nearer) and is cut by the bisector plane of each neighbour `j`
//! found through a uniform grid, nearest first. Once the farthest vertex is at
//! distance `r_max` from `x_i`, no generator farther than `2 r_max` can cut, so
//! the search stops there; if a vertex still lies on the local cube, the cube
//! was too small and the cell is redone with a larger one.
//!
//! **Exact combinatorics.** Every plane has an id: a generator index, or one
//! of six box walls / six local-cube walls. In a non-degenerate tessellation
//! every vertex of a cell is the intersection of exactly three of its planes,
//! so a Voronoi vertex is named by the sorted quadruple of ids (the cell's own
//! generator and its three planes), and the cells sharing it name it the
//! same way whatever their rounding. Clipping decides in/out by the sign of
//! the distance to the plane; a distance below [`EPS`] means five generators
//! are (nearly) co-spherical or the ids would depend on rounding, and the cell
//! fails with [`Degenerate`]. After all cells are built, every face between
//! two generators is checked to appear in both cells with the reversed vertex
//! cycle; a mismatch is also [`Degenerate`]. The caller then draws a new
//! packing, which is rare (probability of order `EPS` per vertex).

use super::packing::Grid;
use crate::mesh::Vec3;

/// Closest distance of a vertex to a cutting plane treated as non-degenerate.
pub(crate) const EPS: f64 = 1e-9;

/// The tessellation is (nearly) degenerate at a generator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Degenerate {
    pub generator: usize,
}

/// Plane id of box wall `k` (0..6: x−, x+, y−, y+, z−, z+) for `n` generators.
pub(crate) fn box_wall(n: usize, k: usize) -> u32 {
    (n + k) as u32
}
/// Plane id of local-cube wall `k`, which no finished cell may keep.
fn local_wall(n: usize, k: usize) -> u32 {
    (n + 6 + k) as u32
}

#[derive(Default, Clone)]
struct Shape {
    /// Vertex positions relative to the generator.
    pos: Vec<Vec3>,
    /// The three planes through each vertex.
    planes: Vec<[u32; 3]>,
    /// Plane of each face.
    fplane: Vec<u32>,
    /// Face `f` is `fverts[fstart[f]..fstart[f + 1]]`, counter-clockwise seen
    /// from outside (right-hand normal out of the cell).
    fstart: Vec<u32>,
    fverts: Vec<u32>,
}

impl Shape {
    fn clear(&mut self) {
        self.pos.clear();
        self.planes.clear();
        self.fplane.clear();
        self.fstart.clear();
        self.fverts.clear();
    }
    fn n_faces(&self) -> usize {
        self.fplane.len()
    }
    fn face(&self, f: usize) -> &[u32] {
        &self.fverts[self.fstart[f] as usize..self.fstart[f + 1] as usize]
    }
}

/// A convex polyhedron being clipped, with reusable scratch space.
#[derive(Default)]
pub(crate) struct Clipper {
    cur: Shape,
    next: Shape,
    dist: Vec<f64>,
    remap: Vec<u32>,
    cuts: Vec<(u32, u32, u32)>,
    links: Vec<(u32, u32)>,
    rmax: f64,
}

impl Clipper {
    /// Reset to the axis-aligned box `[lo, hi]` (relative coordinates) whose
    /// faces have plane ids `ids` (x−, x+, y−, y+, z−, z+).
    fn reset_box(&mut self, lo: Vec3, hi: Vec3, ids: [u32; 6]) {
        let s = &mut self.cur;
        s.clear();
        for k in 0..8usize {
            let (bx, by, bz) = (k & 1, (k >> 1) & 1, (k >> 2) & 1);
            s.pos.push(Vec3::new(
                if bx == 1 { hi.x } else { lo.x },
                if by == 1 { hi.y } else { lo.y },
                if bz == 1 { hi.z } else { lo.z },
            ));
            s.planes.push([ids[bx], ids[2 + by], ids[4 + bz]]);
        }
        // Vertex k = x + 2y + 4z; each loop is counter-clockwise about the outward normal.
        const FACES: [[u32; 4]; 6] = [
            [0, 4, 6, 2],
            [1, 3, 7, 5],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 2, 3, 1],
            [4, 5, 7, 6],
        ];
        s.fstart.push(0);
        for (f, l) in FACES.iter().enumerate() {
            s.fplane.push(ids[f]);
            s.fverts.extend_from_slice(l);
            s.fstart.push(s.fverts.len() as u32);
        }
        self.rmax = s.pos.iter().map(|p| p.norm()).fold(0.0, f64::max);
    }

    /// Cut away the half-space `n·x > off` (relative coordinates); `n` is a unit
    /// vector. Returns whether anything was cut.
    fn clip(&mut self, id: u32, n: Vec3, off: f64) -> Result<bool, ()> {
        let Clipper {
            cur,
            next,
            dist,
            remap,
            cuts,
            links,
            rmax,
        } = self;
        dist.clear();
        let mut any_out = false;
        for p in &cur.pos {
            let d = n.dot(p) - off;
            if d.abs() < EPS {
                return Err(());
            }
            any_out |= d > 0.0;
            dist.push(d);
        }
        if !any_out {
            return Ok(false);
        }
        next.clear();
        remap.clear();
        for (k, &d) in dist.iter().enumerate() {
            if d < 0.0 {
                remap.push(next.pos.len() as u32);
                next.pos.push(cur.pos[k]);
                next.planes.push(cur.planes[k]);
            } else {
                remap.push(u32::MAX);
            }
        }
        if next.pos.is_empty() {
            return Err(());
        }
        let base = next.pos.len() as u32;
        cuts.clear();
        links.clear();
        next.fstart.push(0);
        for f in 0..cur.n_faces() {
            let cyc = cur.face(f);
            let m = cyc.len();
            let n_in = cyc.iter().filter(|&&u| dist[u as usize] < 0.0).count();
            if n_in == 0 {
                continue;
            }
            if n_in == m {
                next.fverts.extend(cyc.iter().map(|&u| remap[u as usize]));
            } else {
                let (mut exit, mut entry) = (None, None);
                for k in 0..m {
                    let u = cyc[k] as usize;
                    let w = cyc[(k + 1) % m] as usize;
                    let (uin, win) = (dist[u] < 0.0, dist[w] < 0.0);
                    if uin {
                        next.fverts.push(remap[u]);
                    }
                    if uin != win {
                        let key = (u.min(w) as u32, u.max(w) as u32);
                        let c = match cuts.iter().find(|c| (c.0, c.1) == key) {
                            Some(c) => c.2,
                            None => {
                                // The edge lies on the two planes its ends share.
                                let (pu, pw) = (cur.planes[u], cur.planes[w]);
                                let mut common = pu.iter().filter(|x| pw.contains(x));
                                let (Some(&p0), Some(&p1), None) =
                                    (common.next(), common.next(), common.next())
                                else {
                                    return Err(());
                                };
                                let t = dist[u] / (dist[u] - dist[w]);
                                let c = next.pos.len() as u32;
                                next.pos.push(cur.pos[u] + (cur.pos[w] - cur.pos[u]) * t);
                                next.planes.push([p0, p1, id]);
                                cuts.push((key.0, key.1, c));
                                c
                            }
                        };
                        next.fverts.push(c);
                        let slot = if uin { &mut exit } else { &mut entry };
                        if slot.replace(c).is_some() {
                            return Err(());
                        }
                    }
                }
                // Face f now runs exit → entry along the new plane; the new face
                // runs the other way.
                let (Some(a), Some(b)) = (exit, entry) else {
                    return Err(());
                };
                links.push((b, a));
            }
            next.fplane.push(cur.fplane[f]);
            next.fstart.push(next.fverts.len() as u32);
        }
        // The new face: chain entry → exit links into one cycle.
        let k = next.pos.len() - base as usize;
        if k < 3 || links.len() != k {
            return Err(());
        }
        let mut succ = vec![u32::MAX; k];
        for &(b, a) in links.iter() {
            let s = &mut succ[(b - base) as usize];
            if *s != u32::MAX {
                return Err(());
            }
            *s = a;
        }
        let mut c = base;
        for _ in 0..k {
            next.fverts.push(c);
            c = succ[(c - base) as usize];
            if c == u32::MAX {
                return Err(());
            }
        }
        if c != base {
            return Err(());
        }
        next.fplane.push(id);
        next.fstart.push(next.fverts.len() as u32);
        std::mem::swap(cur, next);
        *rmax = cur.pos.iter().map(|p| p.norm()).fold(0.0, f64::max);
        Ok(true)
    }
}

/// The Voronoi cells of all generators, each face stored once per cell.
pub(crate) struct Tessellation {
    pub n_gen: usize,
    /// Sorted plane-id quadruple of each distinct vertex.
    pub vkey: Vec<[u32; 4]>,
    pub vpos: Vec<Vec3>,
    /// Cell `i` owns faces `cell_start[i]..cell_start[i + 1]`.
    pub cell_start: Vec<u32>,
    /// The plane of each face: the neighbour generator or a box wall.
    pub face_nb: Vec<u32>,
    pub face_area: Vec<f64>,
    /// Face `f` is `face_verts[face_start[f]..face_start[f + 1]]`, counter-clockwise
    /// seen from outside its cell.
    pub face_start: Vec<u32>,
    pub face_verts: Vec<u32>,
    /// For each slot `k` of `face_verts`: the plane of the cell's other face
    /// along the edge from vertex `k` to the next (the edge's third region).
    pub edge_nb: Vec<u32>,
}

impl Tessellation {
    pub fn faces_of(&self, i: usize) -> std::ops::Range<usize> {
        self.cell_start[i] as usize..self.cell_start[i + 1] as usize
    }
    pub fn face(&self, f: usize) -> &[u32] {
        &self.face_verts[self.face_start[f] as usize..self.face_start[f + 1] as usize]
    }
    /// [`Tessellation::edge_nb`] for the edges of face `f`, in loop order.
    pub fn face_edge_nbs(&self, f: usize) -> &[u32] {
        &self.edge_nb[self.face_start[f] as usize..self.face_start[f + 1] as usize]
    }
}

/// Cells computed by one worker, appended to flat arrays; vertex numbers in
/// `fverts` are local to their cell.
#[derive(Default)]
struct Chunk {
    /// Cell `k` of the chunk owns `keys[cell_v[k]..cell_v[k + 1]]` and faces
    /// `cell_f[k]..cell_f[k + 1]`.
    cell_v: Vec<u32>,
    cell_f: Vec<u32>,
    keys: Vec<[u32; 4]>,
    pos: Vec<Vec3>,
    face_plane: Vec<u32>,
    face_area: Vec<f64>,
    /// Face `f` is `fverts[face_end[f - 1]..face_end[f]]` (0 for the first).
    face_end: Vec<u32>,
    fverts: Vec<u32>,
    edge_nb: Vec<u32>,
}

/// Clip the cell of generator `i` in the box `[-h, h]³` (left in `clip.cur`).
fn clip_cell(
    i: usize,
    pts: &[Vec3],
    h: f64,
    grid: &Grid,
    clip: &mut Clipper,
    cand: &mut Vec<(f64, u32)>,
) -> Result<(), Degenerate> {
    let n = pts.len();
    let x = pts[i];
    let bad = Degenerate { generator: i };
    let mut half = 2.0;
    loop {
        // Local cube, shrunk to the box where the box is nearer.
        let mut lo = Vec3::zeros();
        let mut hi = Vec3::zeros();
        let mut ids = [0u32; 6];
        for a in 0..3 {
            let (l, u) = (-h - x[a], h - x[a]);
            (lo[a], ids[2 * a]) = if -half > l {
                (-half, local_wall(n, 2 * a))
            } else {
                (l, box_wall(n, 2 * a))
            };
            (hi[a], ids[2 * a + 1]) = if half < u {
                (half, local_wall(n, 2 * a + 1))
            } else {
                (u, box_wall(n, 2 * a + 1))
            };
        }
        clip.reset_box(lo, hi, ids);
        // Neighbours nearest first, gathered in widening shells.
        let mut searched = 0.0f64;
        let mut reach = 2.5f64;
        loop {
            cand.clear();
            grid.for_each_near(&x, reach, |j| {
                let d2 = (pts[j as usize] - x).norm_squared();
                if j as usize != i && d2 <= reach * reach && d2 > searched * searched {
                    cand.push((d2, j));
                }
            });
            cand.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for &(d2, j) in cand.iter() {
                let d = d2.sqrt();
                if 0.5 * d - EPS > clip.rmax {
                    break;
                }
                let nrm = (pts[j as usize] - x) / d;
                clip.clip(j, nrm, 0.5 * d).map_err(|_| bad)?;
            }
            if 2.0 * clip.rmax + 2.0 * EPS < reach {
                break;
            }
            searched = reach;
            reach = 2.0 * clip.rmax + 0.1;
        }
        if !clip
            .cur
            .planes
            .iter()
            .flatten()
            .any(|&p| p >= local_wall(n, 0))
        {
            return Ok(());
        }
        // The local cube was too small: redo with a larger one.
        half *= 2.0;
        if half > 4.0 * h {
            return Err(bad);
        }
    }
}

/// Compute the cell of generator `i` and append it to `out`.
fn cell(
    i: usize,
    pts: &[Vec3],
    h: f64,
    grid: &Grid,
    clip: &mut Clipper,
    cand: &mut Vec<(f64, u32)>,
    out: &mut Chunk,
) -> Result<(), Degenerate> {
    clip_cell(i, pts, h, grid, clip, cand)?;
    let bad = Degenerate { generator: i };
    let s = &clip.cur;
    let x = pts[i];
    if out.cell_v.is_empty() {
        out.cell_v.push(0);
        out.cell_f.push(0);
    }
    for (k, pl) in s.planes.iter().enumerate() {
        let mut key = [i as u32, pl[0], pl[1], pl[2]];
        key.sort_unstable();
        if key.windows(2).any(|w| w[0] == w[1]) {
            return Err(bad);
        }
        out.keys.push(key);
        out.pos.push(s.pos[k] + x);
    }
    for f in 0..s.n_faces() {
        let cyc = s.face(f);
        let m = cyc.len();
        let c: Vec3 = cyc.iter().map(|&u| s.pos[u as usize]).sum::<Vec3>() / m as f64;
        let mut area = Vec3::zeros();
        for k in 0..m {
            let (u, w) = (cyc[k] as usize, cyc[(k + 1) % m] as usize);
            area += (s.pos[u] - c).cross(&(s.pos[w] - c));
            // The edge u–w lies on this face's plane and one other: its third region.
            let (pu, pw) = (s.planes[u], s.planes[w]);
            let mut other = pu.iter().filter(|&&p| p != s.fplane[f] && pw.contains(&p));
            match (other.next(), other.next()) {
                (Some(&q), None) => out.edge_nb.push(q),
                _ => return Err(bad),
            }
        }
        out.face_area.push(0.5 * area.norm());
        out.face_plane.push(s.fplane[f]);
        out.fverts.extend_from_slice(cyc);
        out.face_end.push(out.fverts.len() as u32);
    }
    out.cell_v.push(out.keys.len() as u32);
    out.cell_f.push(out.face_plane.len() as u32);
    Ok(())
}

/// Generators per parallel work item.
const CHUNK: usize = 256;

/// The Voronoi tessellation of `pts` (all inside `[-h, h]³`) clipped to that
/// box. Cells are computed in parallel when `parallel` is set; the result is
/// the same either way.
pub(crate) fn tessellate(pts: &[Vec3], h: f64, parallel: bool) -> Result<Tessellation, Degenerate> {
    use rayon::prelude::*;
    let n = pts.len();
    let grid = Grid::new(pts, h, 1.0);
    let run = |c: usize, clip: &mut Clipper, cand: &mut Vec<(f64, u32)>| {
        let mut out = Chunk::default();
        for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
            cell(i, pts, h, &grid, clip, cand, &mut out)?;
        }
        Ok(out)
    };
    let n_chunks = n.div_ceil(CHUNK);
    let chunks: Vec<Result<Chunk, Degenerate>> = if parallel {
        (0..n_chunks)
            .into_par_iter()
            .map_init(
                || (Clipper::default(), Vec::new()),
                |(clip, cand), c| run(c, clip, cand),
            )
            .collect()
    } else {
        let (mut clip, mut cand) = (Clipper::default(), Vec::new());
        (0..n_chunks)
            .map(|c| run(c, &mut clip, &mut cand))
            .collect()
    };
    let mut t = Tessellation {
        n_gen: n,
        vkey: Vec::new(),
        vpos: Vec::new(),
        cell_start: vec![0],
        face_nb: Vec::new(),
        face_area: Vec::new(),
        face_start: vec![0],
        face_verts: Vec::new(),
        edge_nb: Vec::new(),
    };
    // A vertex is created by its owner, the lowest generator in its key (cells
    // run in index order, so owners come first); later cells find it by binary
    // search in the owner's sorted list. No hashing, and ids follow cell order.
    let mut owned: Vec<([u32; 4], u32)> = Vec::new();
    let mut owned_start: Vec<u32> = vec![0];
    let mut local_ids: Vec<u32> = Vec::new();
    let mut i = 0usize;
    for chunk in chunks {
        let ch = chunk?;
        for k in 0..ch.cell_v.len().saturating_sub(1) {
            let bad = Degenerate { generator: i };
            let (v0, v1) = (ch.cell_v[k] as usize, ch.cell_v[k + 1] as usize);
            local_ids.clear();
            let first_owned = owned.len();
            for v in v0..v1 {
                let key = ch.keys[v];
                let o = key[0] as usize;
                let id = if o == i {
                    let id = t.vkey.len() as u32;
                    t.vkey.push(key);
                    t.vpos.push(ch.pos[v]);
                    owned.push((key, id));
                    id
                } else {
                    let list = &owned[owned_start[o] as usize..owned_start[o + 1] as usize];
                    let at = list.binary_search_by(|e| e.0.cmp(&key)).map_err(|_| bad)?;
                    list[at].1
                };
                local_ids.push(id);
            }
            owned[first_owned..].sort_unstable();
            owned_start.push(owned.len() as u32);
            for f in ch.cell_f[k] as usize..ch.cell_f[k + 1] as usize {
                let a = if f == 0 {
                    0
                } else {
                    ch.face_end[f - 1] as usize
                };
                let b = ch.face_end[f] as usize;
                t.face_nb.push(ch.face_plane[f]);
                t.face_area.push(ch.face_area[f]);
                t.face_verts
                    .extend(ch.fverts[a..b].iter().map(|&u| local_ids[u as usize]));
                t.edge_nb.extend_from_slice(&ch.edge_nb[a..b]);
                t.face_start.push(t.face_verts.len() as u32);
            }
            t.cell_start.push(t.face_nb.len() as u32);
            i += 1;
        }
    }
    if i != n {
        return Err(Degenerate { generator: i });
    }
    check_faces_match(&t)?;
    Ok(t)
}

/// Every face between two generators appears in both cells, reversed.
fn check_faces_match(t: &Tessellation) -> Result<(), Degenerate> {
    for i in 0..t.n_gen {
        for f in t.faces_of(i) {
            let j = t.face_nb[f] as usize;
            if j >= t.n_gen || j < i {
                continue;
            }
            let bad = Degenerate { generator: i };
            let g = t
                .faces_of(j)
                .find(|&g| t.face_nb[g] as usize == i)
                .ok_or(bad)?;
            let (a, b) = (t.face(f), t.face(g));
            let m = a.len();
            if b.len() != m {
                return Err(bad);
            }
            let p = b.iter().position(|&v| v == a[0]).ok_or(bad)?;
            if (0..m).any(|k| b[(p + m - k) % m] != a[k]) {
                return Err(bad);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::init::packing::rsa;
    use rand::SeedableRng;

    fn volume(t: &Tessellation, i: usize) -> f64 {
        let mut v = 0.0;
        for f in t.faces_of(i) {
            let cyc = t.face(f);
            let p0 = t.vpos[cyc[0] as usize];
            for k in 1..cyc.len() - 1 {
                let a = t.vpos[cyc[k] as usize];
                let b = t.vpos[cyc[k + 1] as usize];
                v += p0.dot(&a.cross(&b)) / 6.0;
            }
        }
        v
    }

    #[test]
    fn cells_fill_the_box_and_are_closed() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let h = 3.0;
        let pts = rsa(216, h, 0.5, &mut rng).unwrap();
        let t = tessellate(&pts, h, false).unwrap();
        let mut total = 0.0;
        for i in 0..pts.len() {
            let v = volume(&t, i);
            assert!(v > 0.0, "cell {i} has volume {v}");
            total += v;
            // Closed and consistently oriented: each directed edge once, with its twin.
            let mut dir = Vec::new();
            for f in t.faces_of(i) {
                let c = t.face(f);
                for k in 0..c.len() {
                    dir.push((c[k], c[(k + 1) % c.len()]));
                }
            }
            dir.sort_unstable();
            for w in dir.windows(2) {
                assert_ne!(w[0], w[1], "cell {i} repeats a directed edge");
            }
            for &(a, b) in &dir {
                assert!(dir.binary_search(&(b, a)).is_ok(), "cell {i} is open");
            }
            // Every vertex is equidistant from the generators named by its key.
            for f in t.faces_of(i) {
                for &v in t.face(f) {
                    let p = t.vpos[v as usize];
                    let d0 = (p - pts[i]).norm();
                    for &g in &t.vkey[v as usize] {
                        if (g as usize) < pts.len() {
                            assert!(((p - pts[g as usize]).norm() - d0).abs() < 1e-9);
                        }
                    }
                }
            }
        }
        assert!((total - 216.0).abs() < 1e-9, "volumes sum to {total}");
    }

    #[test]
    fn a_point_on_a_bisector_is_degenerate() {
        // Five co-spherical generators: a cube's corners about the origin.
        let mut pts = Vec::new();
        for k in 0..8 {
            pts.push(Vec3::new(
                if k & 1 == 1 { 1.0 } else { -1.0 },
                if k & 2 == 2 { 1.0 } else { -1.0 },
                if k & 4 == 4 { 1.0 } else { -1.0 },
            ));
        }
        assert!(tessellate(&pts, 3.0, false).is_err());
        assert!(tessellate(&pts, 3.0, true).is_err());
    }
}
