//! Choosing the cells of the aggregate from a tessellation and rebuilding its
//! surface into a valid tissue.
//!
//! Let `K` be the kept cells. A Voronoi vertex is shared by four cells; with
//! `k` of them in `K` it becomes: `k = 4` an inner vertex, `k = 3` a surface
//! vertex (three cells and the exterior), `k = 2` a point inside an edge (it
//! is dropped and its two edges become one), `k ≤ 1` nothing. A kept cell's
//! faces towards cells outside `K` merge into its one exterior face, whose
//! loop is the boundary of that patch. The result is a valid tissue exactly
//! when, for every kept surface cell `a`:
//!
//! 1. its exterior patch and the rest of its surface are each connected (on
//!    a simple polyhedron, three faces at each vertex, this makes the patch a
//!    disk), and it keeps at least three inner faces;
//! 2. the exterior loop keeps at least three vertices (`k = 3`);
//! 3. every face `ab` between two kept cells meets the exterior along at most
//!    one run of edges (else `ab` would share two edges with `a`'s exterior
//!    face) and keeps at least three vertices (else it would be a 2-gon or a
//!    double edge).
//!
//! (A double edge always comes with a 2-gon: at a vertex of the rebuilt
//! tissue every two of its four edges share a face. A unit test checks that
//! these tests agree with [`crate::mesh::validate`] on connected,
//! cavity-free selections.) One more test is about
//! quality, not validity: 4. a surface cell keeps at least [`MIN_VOLUME`] of
//! volume once its exterior faces have merged (merging can cut a thin cell
//! down to a sliver).
//!
//! Cells failing a test (1–4) are repaired one at a time, lowest index first,
//! by flipping cells in or out of `K`. For a failing cell the candidates are
//! dropping it or adding one of its dropped neighbours; for a failing face
//! `ab`, dropping `a` or `b` or adding a dropped cell along the face's
//! exterior edges. Each candidate is scored by the change in the number of
//! failing cells among those it can affect (the cells sharing a vertex with
//! it); the lowest wins, ties going to the flip that keeps the count nearest
//! the target, then to the one that least changes the shape (adding the cell
//! most enclosed by `K`, by area, or dropping the most exposed one). When no
//! single flip lowers the count of failing cells, pairs of flips among the
//! failing cell and its neighbours are tried as well: two cells in a notch
//! often have to go in together, and one at a time they would only move the
//! problem back and forth.
//!
//! Limits that make this terminate and keep the ball a ball: only cells whose
//! farthest vertex lies within [`BAND`] of the selection radius may flip (so
//! the repair cannot dig a tunnel inwards or grow a tentacle outwards), cells
//! touching the box are never added, and a cell flipped [`MAX_ADD_FLIPS`]
//! times is not added again. A problem with no admissible move is an error
//! (the caller then tries another ball or packing). Between rounds, `K` is
//! reduced to its largest face-connected component and enclosed cavities
//! are filled, so the tissue is one piece and the exterior one region; a cap
//! of `2 n + 100` flips turns a non-settling repair into an error.

use super::voronoi::Tessellation;
use crate::mesh::{Mesh, Vec3};
use std::cell::Cell;
use std::cmp::Ordering;
use std::collections::{BTreeSet, VecDeque};

/// What fails at a kept cell.
#[derive(Clone, Copy, Debug)]
enum Problem {
    /// Tests 1–2 of the module docs fail at this cell.
    Cell(usize),
    /// Test 3 fails at the face (index into the tessellation) of the first cell.
    Face(usize, usize),
}

/// The kept set over a tessellation, with the repair state.
pub(crate) struct Selection<'a> {
    t: &'a Tessellation,
    pub kept: Vec<bool>,
    wall_free: Vec<bool>,
    /// Times each cell was flipped by the repair.
    flips: Vec<u8>,
    pub added: usize,
    pub dropped: usize,
    max_ops: usize,
    target: usize,
    n_kept: usize,
    /// Farthest-vertex distance of each cell from the centre.
    reach: Vec<f64>,
    /// Only cells with `reach` within `BAND` of `radius` may flip.
    radius: f64,
    /// Whether each kept cell fails a test, if known for the current kept set
    /// (cleared around every flip).
    fail_cache: Vec<Cell<Option<bool>>>,
}

/// Half-width of the shell (about one cell) in which the repair may add or
/// drop cells: it keeps the repair at the surface, where a dropped cell can
/// not open a tunnel into the aggregate.
const BAND: f64 = 1.5;

/// Smallest volume a surface cell may keep after its exterior faces merge,
/// in units of the mean Voronoi cell volume: merging can leave a sliver.
const MIN_VOLUME: f64 = 0.1;

/// A cell flipped this often is no longer added back, so the repair ends.
const MAX_ADD_FLIPS: u8 = 3;

impl<'a> Selection<'a> {
    /// The `n_cells` cells nearest the centre by farthest-vertex distance, among
    /// the cells not touching the box. Returns the selection and the radius.
    pub fn ball(t: &'a Tessellation, n_cells: usize) -> Result<(Selection<'a>, f64), String> {
        let n = t.n_gen;
        let wall_free: Vec<bool> = (0..n)
            .map(|i| t.faces_of(i).all(|f| (t.face_nb[f] as usize) < n))
            .collect();
        let reach: Vec<f64> = (0..n)
            .map(|i| {
                t.faces_of(i)
                    .flat_map(|f| t.face(f).iter())
                    .map(|&v| t.vpos[v as usize].norm())
                    .fold(0.0, f64::max)
            })
            .collect();
        let mut by_radius: Vec<(f64, usize)> = (0..n)
            .filter(|&i| wall_free[i])
            .map(|i| (reach[i], i))
            .collect();
        if by_radius.len() < n_cells {
            return Err(format!(
                "only {} whole cells in the box, {n_cells} wanted",
                by_radius.len()
            ));
        }
        by_radius.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut kept = vec![false; n];
        for &(_, i) in &by_radius[..n_cells] {
            kept[i] = true;
        }
        let radius = by_radius[n_cells - 1].0;
        Ok((
            Selection {
                t,
                kept,
                wall_free,
                flips: vec![0; n],
                added: 0,
                dropped: 0,
                max_ops: 2 * n + 100,
                target: n_cells,
                n_kept: n_cells,
                reach,
                radius,
                fail_cache: vec![Cell::new(None); n],
            },
            radius,
        ))
    }

    fn is_kept(&self, x: u32) -> bool {
        (x as usize) < self.t.n_gen && self.kept[x as usize]
    }

    /// Number of kept cells among a vertex's four.
    fn n_kept(&self, v: u32) -> usize {
        self.t.vkey[v as usize]
            .iter()
            .filter(|&&x| self.is_kept(x))
            .count()
    }

    /// Area fraction of cell `i` bordering kept cells.
    fn kept_fraction(&self, i: usize) -> f64 {
        let (mut k, mut all) = (0.0, 0.0);
        for f in self.t.faces_of(i) {
            all += self.t.face_area[f];
            if self.is_kept(self.t.face_nb[f]) {
                k += self.t.face_area[f];
            }
        }
        if all > 0.0 {
            k / all
        } else {
            0.0
        }
    }

    /// The local index (in `a`'s faces) of `a`'s face towards plane `nb`.
    fn local_face(&self, a: usize, nb: u32) -> Option<usize> {
        self.t.faces_of(a).position(|f| self.t.face_nb[f] == nb)
    }

    /// Tests 1–3 of the module docs at kept cell `a`, then test 4 (volume).
    fn check(&self, a: usize) -> Option<Problem> {
        self.check_topology(a).or_else(|| {
            let surface = self.t.faces_of(a).any(|f| !self.is_kept(self.t.face_nb[f]));
            (surface && self.rebuilt_volume(a) < MIN_VOLUME).then_some(Problem::Cell(a))
        })
    }

    /// The vertex loop of kept cell `a`'s merged exterior face (oriented out
    /// of `a`), surviving vertices only; empty for an inner cell.
    fn exterior_loop(&self, a: usize, out: &mut Vec<u32>) -> Result<(), String> {
        let t = self.t;
        out.clear();
        let mut boundary: Vec<(u32, u32)> = Vec::new();
        for f in t.faces_of(a) {
            if self.is_kept(t.face_nb[f]) {
                continue;
            }
            let cyc = t.face(f);
            for (k, &c) in t.face_edge_nbs(f).iter().enumerate() {
                if self.is_kept(c) {
                    boundary.push((cyc[k], cyc[(k + 1) % cyc.len()]));
                }
            }
        }
        let Some(&(start, _)) = boundary.first() else {
            return Ok(());
        };
        // Chain the patch's boundary edges (each start is unique) into its loop.
        boundary.sort_unstable();
        let mut v = start;
        for _ in 0..boundary.len() {
            if self.n_kept(v) >= 3 {
                out.push(v);
            }
            let k = boundary
                .binary_search_by(|e| e.0.cmp(&v))
                .map_err(|_| format!("the exterior patch of generator {a} is open"))?;
            v = boundary[k].1;
        }
        if v != start {
            return Err(format!(
                "the exterior patch of generator {a} is not one disk"
            ));
        }
        Ok(())
    }

    /// The volume kept cell `a` will have in the rebuilt tissue (the fan
    /// formula of [`crate::geometry::cell_volume`]); 0 if it cannot be built.
    fn rebuilt_volume(&self, a: usize) -> f64 {
        let t = self.t;
        let mut ext = Vec::new();
        if self.exterior_loop(a, &mut ext).is_err() {
            return 0.0;
        }
        let mut faces: Vec<Vec<Vec3>> = Vec::new();
        for f in t.faces_of(a) {
            if self.is_kept(t.face_nb[f]) {
                faces.push(
                    t.face(f)
                        .iter()
                        .filter(|&&v| self.n_kept(v) >= 3)
                        .map(|&v| t.vpos[v as usize])
                        .collect(),
                );
            }
        }
        faces.push(ext.iter().map(|&v| t.vpos[v as usize]).collect());
        let centre = |f: &[Vec3]| f.iter().sum::<Vec3>() / f.len().max(1) as f64;
        let o = centre(&faces[0]);
        let mut vol = 0.0;
        for f in &faces {
            let c = centre(f);
            let mut area = Vec3::zeros();
            for k in 0..f.len() {
                area += 0.5 * (f[k] - c).cross(&(f[(k + 1) % f.len()] - c));
            }
            vol += (c - o).dot(&area);
        }
        vol / 3.0
    }

    /// Tests 1–3 of the module docs at kept cell `a`.
    fn check_topology(&self, a: usize) -> Option<Problem> {
        let t = self.t;
        let faces = t.faces_of(a);
        let m = faces.len();
        let ext: Vec<bool> = faces.clone().map(|f| !self.is_kept(t.face_nb[f])).collect();
        if !ext.iter().any(|&e| e) {
            return None;
        }
        if ext.iter().filter(|&&e| !e).count() < 3 {
            return Some(Problem::Cell(a));
        }
        // Components of the exterior patch and of the rest, by shared edges.
        let mut parent: Vec<usize> = (0..m).collect();
        fn root(p: &mut [usize], mut x: usize) -> usize {
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        let mut boundary_kept = 0;
        for (lf, f) in faces.clone().enumerate() {
            for (k, &nb) in t.face_edge_nbs(f).iter().enumerate() {
                let Some(lg) = self.local_face(a, nb) else {
                    return Some(Problem::Cell(a));
                };
                if ext[lf] == ext[lg] {
                    let (x, y) = (root(&mut parent, lf), root(&mut parent, lg));
                    parent[x] = y;
                } else if ext[lf] && self.n_kept(t.face(f)[k]) >= 3 {
                    // A boundary edge starts here, and its start survives.
                    boundary_kept += 1;
                }
            }
        }
        let mut roots = [BTreeSet::new(), BTreeSet::new()];
        for lf in 0..m {
            let r = root(&mut parent, lf);
            roots[ext[lf] as usize].insert(r);
        }
        if roots[0].len() != 1 || roots[1].len() != 1 || boundary_kept < 3 {
            return Some(Problem::Cell(a));
        }
        // Faces to kept neighbours: one exterior run at most, three vertices at least.
        for (lf, f) in faces.enumerate() {
            if ext[lf] {
                continue;
            }
            let nbs = t.face_edge_nbs(f);
            let n = nbs.len();
            let out: Vec<bool> = nbs.iter().map(|&c| !self.is_kept(c)).collect();
            let runs = (0..n).filter(|&k| out[k] && !out[(k + n - 1) % n]).count();
            let all_out = out.iter().all(|&o| o);
            let left = t.face(f).iter().filter(|&&v| self.n_kept(v) >= 3).count();
            if runs > 1 || all_out || left < 3 {
                return Some(Problem::Face(a, f));
            }
        }
        None
    }

    /// The cells whose tests can change when `x` flips: `x` and every cell
    /// sharing a vertex with it.
    /// Append to `out` the cells whose tests can change when `x` flips: `x`
    /// and every cell sharing a vertex with it.
    fn affected(&self, x: usize, out: &mut Vec<usize>) {
        out.push(x);
        for f in self.t.faces_of(x) {
            for &v in self.t.face(f) {
                for &c in &self.t.vkey[v as usize] {
                    if (c as usize) < self.t.n_gen {
                        out.push(c as usize);
                    }
                }
            }
        }
    }

    fn n_problems(&self, cells: &[usize]) -> usize {
        cells
            .iter()
            .filter(|&&c| self.kept[c] && self.check(c).is_some())
            .count()
    }

    /// Whether kept cell `c` fails a test, from the cache when it is fresh.
    fn fails(&self, c: usize) -> bool {
        match self.fail_cache[c].get() {
            Some(f) => f,
            None => {
                let f = self.check(c).is_some();
                self.fail_cache[c].set(Some(f));
                f
            }
        }
    }

    /// [`Selection::n_problems`] for the current kept set, through the cache.
    fn n_problems_now(&self, cells: &[usize]) -> usize {
        cells
            .iter()
            .filter(|&&c| self.kept[c] && self.fails(c))
            .count()
    }

    /// Whether the repair may flip `c`: a dropped cell not touching the box,
    /// within the shell and not flipped too often, or a kept cell in the shell.
    fn may_flip(&self, c: usize) -> bool {
        if self.kept[c] {
            self.reach[c] >= self.radius - BAND
        } else {
            self.wall_free[c]
                && self.flips[c] < MAX_ADD_FLIPS
                && self.reach[c] <= self.radius + BAND
        }
    }

    /// The change in the number of failing cells if all of `flips` flip, and
    /// a shape cost (adding enclosed or dropping exposed cells is cheap).
    fn score(&mut self, flips: &[usize], aff: &mut Vec<usize>) -> (i64, bool, f64) {
        aff.clear();
        for &x in flips {
            self.affected(x, aff);
        }
        aff.sort_unstable();
        aff.dedup();
        let before = self.n_problems_now(aff) as i64;
        let mut shape = 0.0;
        let mut count = self.n_kept as i64;
        for &x in flips {
            let kf = self.kept_fraction(x);
            shape += if self.kept[x] { kf } else { 1.0 - kf };
            count += if self.kept[x] { -1 } else { 1 };
        }
        for &x in flips {
            self.kept[x] = !self.kept[x];
        }
        let after = self.n_problems(aff) as i64;
        for &x in flips {
            self.kept[x] = !self.kept[x];
        }
        // Does the move take the count away from the target?
        let target = self.target as i64;
        let away = (count - target).abs() > (self.n_kept as i64 - target).abs();
        (after - before, away, shape)
    }

    /// The repair for a problem: the cells to flip (add or drop). Candidates
    /// are the culprit cells (dropped) and the dropped cells next to the
    /// problem (added); the flip leaving the fewest failing cells nearby wins,
    /// ties going to the one that keeps the count nearest the target, then to
    /// the one that least changes the shape (adding the most enclosed cell,
    /// dropping the most exposed one), then to the lower index. When no single
    /// flip lowers the number of failing cells, pairs of flips among the
    /// problem cell's neighbours are tried too (two cells in a notch often
    /// have to go in together).
    fn decide(&mut self, p: Problem) -> Option<Vec<usize>> {
        let t = self.t;
        let (a, culprits, mut cands): (usize, Vec<usize>, Vec<usize>) = match p {
            Problem::Cell(a) => (
                a,
                vec![a],
                t.faces_of(a).map(|f| t.face_nb[f] as usize).collect(),
            ),
            Problem::Face(a, f) => (
                a,
                vec![a, t.face_nb[f] as usize],
                t.face_edge_nbs(f).iter().map(|&c| c as usize).collect(),
            ),
        };
        // Single flips: the culprits, or dropped cells at the problem.
        cands.retain(|&c| c < t.n_gen && !self.kept[c]);
        cands.extend_from_slice(&culprits);
        cands.retain(|&c| self.may_flip(c));
        cands.sort_unstable();
        cands.dedup();
        let better = |k: &(i64, bool, f64), b: &(i64, bool, f64)| {
            (k.0, k.1).cmp(&(b.0, b.1)).then(k.2.total_cmp(&b.2)) == Ordering::Less
        };
        let mut aff = Vec::new();
        let mut best: Option<((i64, bool, f64), Vec<usize>)> = None;
        for &x in &cands {
            let key = self.score(&[x], &mut aff);
            if best.as_ref().is_none_or(|b| better(&key, &b.0)) {
                best = Some((key, vec![x]));
            }
        }
        if best.as_ref().is_some_and(|b| b.0 .0 < 0) {
            return best.map(|b| b.1);
        }
        // Pairs among the problem cell and its flippable neighbours.
        let mut near: Vec<usize> = std::iter::once(a)
            .chain(t.faces_of(a).map(|f| t.face_nb[f] as usize))
            .filter(|&c| c < t.n_gen && self.may_flip(c))
            .collect();
        near.sort_unstable();
        near.dedup();
        for (i, &x) in near.iter().enumerate() {
            for &y in &near[i + 1..] {
                let key = self.score(&[x, y], &mut aff);
                if key.0 < 0 && best.as_ref().is_none_or(|b| better(&key, &b.0)) {
                    best = Some((key, vec![x, y]));
                }
            }
        }
        best.map(|b| b.1)
    }

    /// Flip cell `x` in or out of the kept set and queue the cells it affects.
    fn toggle(&mut self, x: usize, work: &mut BTreeSet<usize>) {
        self.flips[x] = self.flips[x].saturating_add(1);
        if self.kept[x] {
            self.kept[x] = false;
            self.dropped += 1;
            self.n_kept -= 1;
        } else {
            self.kept[x] = true;
            self.added += 1;
            self.n_kept += 1;
            work.insert(x);
        }
        for f in self.t.faces_of(x) {
            for &v in self.t.face(f) {
                for &c in &self.t.vkey[v as usize] {
                    if (c as usize) < self.t.n_gen {
                        self.fail_cache[c as usize].set(None);
                    }
                    if self.is_kept(c) {
                        work.insert(c as usize);
                    }
                }
            }
        }
        self.fail_cache[x].set(None);
    }

    /// Keep the largest connected part of `K` and fill enclosed cavities.
    fn global_fix(&mut self, work: &mut BTreeSet<usize>) -> bool {
        let t = self.t;
        let n = t.n_gen;
        let mut comp = vec![usize::MAX; n];
        let mut sizes = Vec::new();
        let mut queue = VecDeque::new();
        for s in 0..n {
            if !self.kept[s] || comp[s] != usize::MAX {
                continue;
            }
            let id = sizes.len();
            comp[s] = id;
            queue.push_back(s);
            let mut size = 0;
            while let Some(c) = queue.pop_front() {
                size += 1;
                for f in t.faces_of(c) {
                    let d = t.face_nb[f] as usize;
                    if d < n && self.kept[d] && comp[d] == usize::MAX {
                        comp[d] = id;
                        queue.push_back(d);
                    }
                }
            }
            sizes.push(size);
        }
        let mut changed = false;
        if sizes.len() > 1 {
            let big = (0..sizes.len())
                .max_by(|&a, &b| sizes[a].cmp(&sizes[b]).then(b.cmp(&a)))
                .unwrap_or(0);
            for (c, &k) in comp.iter().enumerate() {
                if self.kept[c] && k != big {
                    self.toggle(c, work);
                    changed = true;
                }
            }
        }
        // The exterior: dropped cells reachable from the cells touching the box.
        let mut outside: Vec<bool> = (0..n)
            .map(|c| !self.kept[c] && !self.wall_free[c])
            .collect();
        queue.extend((0..n).filter(|&c| outside[c]));
        while let Some(c) = queue.pop_front() {
            for f in t.faces_of(c) {
                let d = t.face_nb[f] as usize;
                if d < n && !self.kept[d] && !outside[d] {
                    outside[d] = true;
                    queue.push_back(d);
                }
            }
        }
        for (c, &out) in outside.iter().enumerate() {
            if !self.kept[c] && !out {
                self.toggle(c, work);
                changed = true;
            }
        }
        changed
    }

    /// Repair the kept set until every test passes.
    pub fn repair(&mut self) -> Result<(), String> {
        let mut work: BTreeSet<usize> = (0..self.t.n_gen).filter(|&c| self.kept[c]).collect();
        loop {
            while let Some(a) = work.pop_first() {
                if !self.kept[a] {
                    continue;
                }
                if let Some(p) = self.check(a) {
                    let Some(xs) = self.decide(p) else {
                        return Err(format!(
                            "no cell near the surface can repair generator {a} ({p:?})"
                        ));
                    };
                    for x in xs {
                        self.toggle(x, &mut work);
                    }
                    if self.added + self.dropped > self.max_ops {
                        return Err(format!(
                            "surface repair did not settle after {} changes",
                            self.max_ops
                        ));
                    }
                }
            }
            if !self.global_fix(&mut work) {
                break;
            }
        }
        if self.kept.iter().filter(|&&k| k).count() < 2 {
            return Err("surface repair removed every cell".into());
        }
        Ok(())
    }

    /// The tissue of the kept cells: shared inner faces, one merged exterior face
    /// per surface cell, vertices with two kept cells removed.
    pub fn build(&self) -> Result<Mesh, String> {
        let t = self.t;
        let n = t.n_gen;
        let mut cell_id = vec![usize::MAX; n];
        let mut n_cells = 0;
        for (id, &k) in cell_id.iter_mut().zip(&self.kept) {
            if k {
                *id = n_cells;
                n_cells += 1;
            }
        }
        let mut vid = vec![usize::MAX; t.vkey.len()];
        let mut positions: Vec<Vec3> = Vec::new();
        let mut polys: Vec<(Vec<usize>, usize, Option<usize>)> = Vec::new();
        let mut take = |v: u32, positions: &mut Vec<Vec3>| -> usize {
            let s = &mut vid[v as usize];
            if *s == usize::MAX {
                *s = positions.len();
                positions.push(t.vpos[v as usize]);
            }
            *s
        };
        let mut ext: Vec<u32> = Vec::new();
        for a in 0..n {
            if !self.kept[a] {
                continue;
            }
            for f in t.faces_of(a) {
                let nb = t.face_nb[f];
                if self.is_kept(nb) && (nb as usize) > a {
                    let l: Vec<usize> = t
                        .face(f)
                        .iter()
                        .filter(|&&v| self.n_kept(v) >= 3)
                        .map(|&v| take(v, &mut positions))
                        .collect();
                    polys.push((l, cell_id[a], Some(cell_id[nb as usize])));
                }
            }
            self.exterior_loop(a, &mut ext)?;
            if !ext.is_empty() {
                let l = ext.iter().map(|&v| take(v, &mut positions)).collect();
                polys.push((l, cell_id[a], None));
            }
        }
        Mesh::from_polygons(positions, &polys, n_cells).map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::init::{packing::rsa, voronoi::tessellate};
    use crate::mesh::validate;
    use rand::SeedableRng;

    /// The local tests are exact: a connected, cavity-free selection builds a
    /// valid tissue if and only if no kept cell fails them. Raw balls mostly
    /// fail; repaired ones pass.
    #[test]
    fn local_tests_agree_with_full_validation() {
        let (mut clean, mut failing) = (0, 0);
        for seed in 0..20 {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
            let h = 4.0;
            let pts = rsa(512, h, 0.5, &mut rng).unwrap();
            let t = tessellate(&pts, h, false).unwrap();
            for n in [20, 40, 60] {
                let (mut sel, _) = Selection::ball(&t, n).unwrap();
                let mut work = BTreeSet::new();
                while sel.global_fix(&mut work) {}
                for repaired in [false, true] {
                    if repaired {
                        sel.repair().unwrap();
                    }
                    let bad: Vec<usize> = (0..t.n_gen)
                        .filter(|&c| sel.kept[c] && sel.check_topology(c).is_some())
                        .collect();
                    let built = sel.build();
                    let valid = built.as_ref().is_ok_and(|m| validate(m).is_ok());
                    assert_eq!(
                        valid,
                        bad.is_empty(),
                        "seed {seed}, n {n}: failing cells {bad:?}, build {:?}",
                        built.map(|m| validate(&m))
                    );
                    if valid {
                        clean += 1;
                    } else {
                        failing += 1;
                    }
                }
            }
        }
        assert!(
            failing > 20 && clean >= 60,
            "{clean} clean, {failing} failing"
        );
    }

    #[test]
    fn repair_removes_every_problem() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let h = 5.0;
        let pts = rsa(1000, h, 0.5, &mut rng).unwrap();
        let t = tessellate(&pts, h, false).unwrap();
        let (mut sel, _) = Selection::ball(&t, 120).unwrap();
        let before = (0..t.n_gen)
            .filter(|&c| sel.kept[c] && sel.check(c).is_some())
            .count();
        assert!(before > 0, "the raw ball has no problem to repair");
        sel.repair().unwrap();
        assert!((0..t.n_gen).all(|c| !sel.kept[c] || sel.check(c).is_none()));
        validate(&sel.build().unwrap()).unwrap();
    }
}
