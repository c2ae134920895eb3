//! Random sequential addition (RSA) of hard spheres in a cube, and the uniform
//! grid used to find near points.
//!
//! RSA draws centres uniformly in the cube `[-h, h]³` one after another and
//! keeps a draw only if it lies at least one diameter from every centre kept so
//! far. At the densities used here (volume fraction ≈ 0.065, far below the RSA
//! jamming limit ≈ 0.38) almost every draw is kept; the hard core only stops
//! generators from crowding, which keeps Voronoi cells from being needle-thin.

use super::InitError;
use crate::mesh::Vec3;
use rand::{Rng, RngExt};

/// Points binned into the cubes of a regular grid over `[-h, h]³`, stored as
/// compressed rows (bin → contiguous run of point indices, in index order).
pub(crate) struct Grid {
    lo: f64,
    inv: f64,
    n: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    /// Bin `points` into cubes of side at least `min_cell` covering `[-h, h]³`.
    pub(crate) fn new(points: &[Vec3], h: f64, min_cell: f64) -> Grid {
        let n = ((2.0 * h / min_cell).floor() as usize).clamp(1, 1024);
        let mut g = Grid {
            lo: -h,
            inv: n as f64 / (2.0 * h),
            n,
            start: vec![0; n * n * n + 1],
            items: vec![0; points.len()],
        };
        let bins: Vec<usize> = points.iter().map(|p| g.bin_of(p)).collect();
        for &b in &bins {
            g.start[b + 1] += 1;
        }
        for k in 0..n * n * n {
            g.start[k + 1] += g.start[k];
        }
        let mut fill = g.start.clone();
        for (i, &b) in bins.iter().enumerate() {
            g.items[fill[b] as usize] = i as u32;
            fill[b] += 1;
        }
        g
    }

    fn coord(&self, x: f64) -> usize {
        (((x - self.lo) * self.inv).floor().max(0.0) as usize).min(self.n - 1)
    }

    /// The bin holding `p` (points outside the cube go to the nearest bin).
    pub(crate) fn bin_of(&self, p: &Vec3) -> usize {
        let (i, j, k) = (self.coord(p.x), self.coord(p.y), self.coord(p.z));
        (k * self.n + j) * self.n + i
    }

    /// Call `f` on every point index binned in a cube that meets the box
    /// `[c - r, c + r]³`.
    pub(crate) fn for_each_near(&self, c: &Vec3, r: f64, mut f: impl FnMut(u32)) {
        let lo = [
            self.coord(c.x - r),
            self.coord(c.y - r),
            self.coord(c.z - r),
        ];
        let hi = [
            self.coord(c.x + r),
            self.coord(c.y + r),
            self.coord(c.z + r),
        ];
        for k in lo[2]..=hi[2] {
            for j in lo[1]..=hi[1] {
                let row = (k * self.n + j) * self.n;
                let a = self.start[row + lo[0]] as usize;
                let b = self.start[row + hi[0] + 1] as usize;
                for &p in &self.items[a..b] {
                    f(p);
                }
            }
        }
    }
}

/// `count` hard spheres of diameter `diameter` placed by RSA in `[-h, h]³`,
/// returned sorted by grid bin (so that index order is spatially coherent).
pub(crate) fn rsa(
    count: usize,
    h: f64,
    diameter: f64,
    rng: &mut impl Rng,
) -> Result<Vec<Vec3>, InitError> {
    // Bins of side ≥ diameter: an overlap can only come from the 27 bins around.
    let n = ((2.0 * h / diameter.max(1e-3)).floor() as usize).clamp(1, 256);
    let side = 2.0 * h / n as f64;
    let bin = |x: f64| (((x + h) / side).floor().max(0.0) as usize).min(n - 1);
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); n * n * n];
    let mut pts: Vec<Vec3> = Vec::with_capacity(count);
    let d2 = diameter * diameter;
    let max_draws = 1000 * count as u64 + 1000;
    let mut draws = 0u64;
    while pts.len() < count {
        draws += 1;
        if draws > max_draws {
            return Err(InitError::Packing {
                placed: pts.len(),
                wanted: count,
                draws: max_draws,
            });
        }
        let p = Vec3::new(
            -h + 2.0 * h * rng.random::<f64>(),
            -h + 2.0 * h * rng.random::<f64>(),
            -h + 2.0 * h * rng.random::<f64>(),
        );
        let (bi, bj, bk) = (bin(p.x), bin(p.y), bin(p.z));
        let mut free = true;
        'search: for k in bk.saturating_sub(1)..=(bk + 1).min(n - 1) {
            for j in bj.saturating_sub(1)..=(bj + 1).min(n - 1) {
                for i in bi.saturating_sub(1)..=(bi + 1).min(n - 1) {
                    for &q in &bins[(k * n + j) * n + i] {
                        if (pts[q as usize] - p).norm_squared() < d2 {
                            free = false;
                            break 'search;
                        }
                    }
                }
            }
        }
        if free {
            bins[(bk * n + bj) * n + bi].push(pts.len() as u32);
            pts.push(p);
        }
    }
    // Spatially coherent numbering: by unit bin (z, y, x), then draw order.
    let g = Grid::new(&pts, h, 1.0);
    let mut order: Vec<(usize, usize)> = pts
        .iter()
        .enumerate()
        .map(|(i, p)| (g.bin_of(p), i))
        .collect();
    order.sort_unstable();
    Ok(order.into_iter().map(|(_, i)| pts[i]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn rsa_respects_the_hard_core_and_the_box() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let h = 3.0;
        let pts = rsa(216, h, 0.5, &mut rng).unwrap();
        assert_eq!(pts.len(), 216);
        for (i, p) in pts.iter().enumerate() {
            assert!(p.iter().all(|x| x.abs() <= h), "point {i} outside the box");
            for q in &pts[..i] {
                assert!((p - q).norm() >= 0.5, "overlap at point {i}");
            }
        }
    }

    #[test]
    fn rsa_reports_an_impossible_packing() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        // 1000 spheres of diameter 1 cannot fit in a cube of side 2.
        assert!(matches!(
            rsa(1000, 1.0, 1.0, &mut rng),
            Err(InitError::Packing { .. })
        ));
    }

    #[test]
    fn grid_finds_every_point_in_range() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let h = 4.0;
        let pts = rsa(300, h, 0.3, &mut rng).unwrap();
        let g = Grid::new(&pts, h, 1.0);
        let c = Vec3::new(0.3, -1.2, 2.0);
        let r = 1.7;
        let mut found = Vec::new();
        g.for_each_near(&c, r, |p| found.push(p));
        for (i, p) in pts.iter().enumerate() {
            if (p - c).amax() <= r {
                assert!(found.contains(&(i as u32)), "point {i} missed");
            }
        }
    }
}
