//! Spatial orders of a mesh's elements, for memory locality.
//!
//! A growing tissue appends the elements that divisions and rearrangements
//! make wherever a slot is free, so after a while the force passes, which
//! read every face's corners and every edge's ends by handle, gather from all
//! over memory. Stored along a Z-order (Morton) curve, elements that are
//! close in space are close in memory: the same mesh renumbered this way
//! evaluated its forces 1.6–1.7× faster at 8,536 cells
//! (docs/performance.md). [`morton_order`] gives the orders, [`Mesh::renumbered`] applies
//! them and [`crate::tissue::Tissue::renumber_spatially`] carries the
//! tissue's properties along.

use super::{EdgeId, FaceId, Mesh, Vec3, VertexId};

/// Bits per axis of a Morton key (3 × 21 = 63 bits).
const BITS: u32 = 21;

/// The live vertices, edges and faces of `m` in Z-order of their positions:
/// a vertex by its position, an edge by its midpoint, a face by the mean of
/// its vertices, each quantized to 2²¹ steps per axis of the vertices'
/// bounding box. Ties keep the handles' order, so the orders are a function
/// of the mesh alone.
pub fn morton_order(m: &Mesh) -> (Vec<VertexId>, Vec<EdgeId>, Vec<FaceId>) {
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    for v in m.vertices() {
        let p = m.pos(v);
        lo = lo.inf(&p);
        hi = hi.sup(&p);
    }
    let scale = ((1u64 << BITS) - 1) as f64;
    let key = |p: Vec3| -> u64 {
        let mut k = 0;
        for a in 0..3 {
            let ext = hi[a] - lo[a];
            let q = if ext > 0.0 {
                (scale * ((p[a] - lo[a]) / ext).clamp(0.0, 1.0)) as u64
            } else {
                0
            };
            k |= spread(q) << a;
        }
        k
    };
    let mut vs: Vec<(u64, VertexId)> = m.vertices().map(|v| (key(m.pos(v)), v)).collect();
    let mut es: Vec<(u64, EdgeId)> = m
        .edges()
        .map(|e| {
            let ed = m.edge(e);
            (key(0.5 * (m.pos(ed.tail) + m.pos(ed.head))), e)
        })
        .collect();
    let mut fs: Vec<(u64, FaceId)> = m
        .faces()
        .map(|f| (key(super::geometry::face_centre(m, f)), f))
        .collect();
    vs.sort_unstable();
    es.sort_unstable();
    fs.sort_unstable();
    (
        vs.into_iter().map(|(_, v)| v).collect(),
        es.into_iter().map(|(_, e)| e).collect(),
        fs.into_iter().map(|(_, f)| f).collect(),
    )
}

/// The low [`BITS`] bits of `x` spread to every third bit.
fn spread(x: u64) -> u64 {
    let mut r = 0;
    for b in 0..BITS {
        r |= ((x >> b) & 1) << (3 * b);
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_interleaves_bits() {
        assert_eq!(spread(0b1), 0b1);
        assert_eq!(spread(0b11), 0b1001);
        assert_eq!(spread(0b101), 0b1000001);
        assert_eq!(spread((1 << BITS) - 1).count_ones(), BITS);
    }

    /// Each order lists every live element once, and the vertices follow
    /// their keys (points in one octant of the box come before the next).
    #[test]
    fn orders_are_permutations_along_the_curve() {
        let m = crate::testkit::cube_block(4);
        let (vs, es, fs) = morton_order(&m);
        let mut sv = vs.clone();
        sv.sort_unstable();
        assert_eq!(sv, m.vertices().collect::<Vec<_>>());
        let mut se = es.clone();
        se.sort_unstable();
        assert_eq!(se, m.edges().collect::<Vec<_>>());
        let mut sf = fs.clone();
        sf.sort_unstable();
        assert_eq!(sf, m.faces().collect::<Vec<_>>());
        // The first octant (x, y, z all below the box's middle) comes first.
        let mid = {
            let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
            for v in m.vertices() {
                lo = lo.inf(&m.pos(v));
                hi = hi.sup(&m.pos(v));
            }
            0.5 * (lo + hi)
        };
        let low = |v: VertexId| (0..3).all(|a| m.pos(v)[a] < mid[a]);
        let n_low = m.vertices().filter(|&v| low(v)).count();
        assert!(n_low > 0);
        assert!(vs[..n_low].iter().all(|&v| low(v)));
    }
}
