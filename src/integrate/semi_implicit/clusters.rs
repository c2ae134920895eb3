//! The clusters of the step's block diagonal `D`: the unknown triples
//! (vertices) joined by short edges, found by union–find, numbered, and the
//! products by the dense inverse of a cluster's block.

fn find(p: &mut [u32], mut x: u32) -> u32 {
    while p[x as usize] != x {
        p[x as usize] = p[p[x as usize] as usize];
        x = p[x as usize];
    }
    x
}

/// The clusters of `n` unknown triples joined by the edges `k` with
/// `short(k)` (union–find): the root of each triple, the smallest triple of
/// its cluster, written into `root` (the partition [`super::Direct::assemble`] and
/// [`super::StepMatrix::fill_within`] take).
pub fn cluster_roots(
    n: usize,
    edge_ends: &[[u32; 2]],
    short: impl Fn(usize) -> bool,
    root: &mut Vec<u32>,
) {
    root.clear();
    root.extend(0..n as u32);
    for (k, &[a, b]) in edge_ends.iter().enumerate() {
        if short(k) {
            let (ra, rb) = (find(root, a), find(root, b));
            if ra != rb {
                let (lo, hi) = (ra.min(rb), ra.max(rb));
                root[hi as usize] = lo;
            }
        }
    }
    for i in 0..n as u32 {
        let r = find(root, i);
        root[i as usize] = r;
    }
}

/// The clusters of a partition of the unknown triples ([`cluster_roots`]),
/// numbered by their smallest triple; each cluster's triples ascending.
#[derive(Clone, Debug, Default)]
pub(crate) struct Clusters {
    /// Per triple: its cluster and its place in it.
    pub(crate) of: Vec<u32>,
    pub(crate) loc: Vec<u32>,
    /// Cluster `c` holds the triples `dof[ptr[c]..ptr[c + 1]]`.
    pub(crate) ptr: Vec<u32>,
    pub(crate) dof: Vec<u32>,
}

impl Clusters {
    /// Number the clusters of `root` (the root of each triple, the smallest
    /// of its cluster) for the triples `keep` selects only (whole clusters: a
    /// cluster's triples are all kept or none); the others get cluster
    /// `u32::MAX`.
    pub(crate) fn number_where(&mut self, root: &[u32], keep: impl Fn(usize) -> bool) {
        let n = root.len();
        self.of.clear();
        self.of.resize(n, u32::MAX);
        self.loc.clear();
        self.loc.resize(n, 0);
        let mut sizes: Vec<u32> = Vec::new();
        for i in (0..n).filter(|&i| keep(i)) {
            let r = root[i] as usize;
            if self.of[r] == u32::MAX {
                self.of[r] = sizes.len() as u32;
                sizes.push(0);
            }
            let c = self.of[r];
            self.of[i] = c;
            self.loc[i] = sizes[c as usize];
            sizes[c as usize] += 1;
        }
        self.ptr.clear();
        self.ptr.push(0);
        for (c, &k) in sizes.iter().enumerate() {
            self.ptr.push(self.ptr[c] + k);
        }
        self.dof.clear();
        self.dof.resize(self.ptr[sizes.len()] as usize, 0);
        for i in 0..n {
            let c = self.of[i];
            if c != u32::MAX {
                self.dof[(self.ptr[c as usize] + self.loc[i]) as usize] = i as u32;
            }
        }
    }

    /// The number of clusters.
    pub(crate) fn len(&self) -> usize {
        self.ptr.len().saturating_sub(1)
    }

    /// The triples in cluster `c`.
    pub(crate) fn size(&self, c: usize) -> usize {
        (self.ptr[c + 1] - self.ptr[c]) as usize
    }

    /// The largest cluster (triples).
    pub(crate) fn largest(&self) -> usize {
        (0..self.len()).map(|c| self.size(c)).max().unwrap_or(0)
    }
}

/// `out ← inv x` on the triple `i` alone (`inv` its 3×3 inverse,
/// column-major).
#[inline]
pub(crate) fn apply_lone_block(i: usize, inv: &[f64], x: &[f64], out: &mut [f64]) {
    let (a, b, c) = (x[3 * i], x[3 * i + 1], x[3 * i + 2]);
    for r in 0..3 {
        out[3 * i + r] = inv[r] * a + inv[3 + r] * b + inv[6 + r] * c;
    }
}

/// `out ← inv x` on the triples `dofs` of one cluster (`inv` its `3k × 3k`
/// inverse, column-major).
pub(crate) fn apply_dense_block(dofs: &[u32], inv: &[f64], x: &[f64], out: &mut [f64]) {
    let m = 3 * dofs.len();
    for (p, &dp) in dofs.iter().enumerate() {
        for r in 0..3 {
            let row = 3 * p + r;
            let mut s = 0.0;
            for (q, &dq) in dofs.iter().enumerate() {
                for cc in 0..3 {
                    s += inv[(3 * q + cc) * m + row] * x[3 * dq as usize + cc];
                }
            }
            out[3 * dp as usize + r] = s;
        }
    }
}
