//! Cell division as a graph rewrite (docs/model.md §5).

use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;
use spheroid::geometry::{cell_centre, cell_volume, tissue_centre};
use spheroid::io::vt3d;
use spheroid::mesh::{validate, CellId, FaceId, Mesh, Sign, Vec3};
use spheroid::rewrite::division::{
    divide, divide_random, division_plane, Division, DivisionError, PlaneRule, DEFAULT_EPS,
};
use std::fmt::Write as _;
use std::sync::OnceLock;
use std::time::Instant;

const EPS: f64 = DEFAULT_EPS;

// Random planes are drawn by the uniform rule, as when these tests were
// written, so they check the same cuts; the run's default rule
// (`division.plane = "cube"`) is checked in tests/fidelity.rs.

fn aggregate() -> Mesh {
    static M: OnceLock<Mesh> = OnceLock::new();
    M.get_or_init(spheroid::testkit::fixture50_mesh).clone()
}

/// Every live element with its handle and forward incidence (positions bitwise):
/// stricter than the compacted `.vt3d` text, since it keeps the handles.
fn id_dump(m: &Mesh) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} {} {} {}",
        m.n_vertices(),
        m.n_edges(),
        m.n_faces(),
        m.n_cells()
    );
    for v in m.vertices() {
        let p = m.pos(v);
        let _ = writeln!(
            s,
            "{v}: {:x} {:x} {:x}",
            p.x.to_bits(),
            p.y.to_bits(),
            p.z.to_bits()
        );
    }
    for e in m.edges() {
        let _ = writeln!(s, "{e}: {:?}", m.edge(e));
    }
    for f in m.faces() {
        let _ = writeln!(s, "{f}: {:?}", m.face_edges(f));
    }
    for c in m.cells() {
        let _ = writeln!(s, "{c}: {:?}", m.cell_faces(c));
    }
    s
}

fn counts(m: &Mesh) -> [usize; 4] {
    [m.n_vertices(), m.n_edges(), m.n_faces(), m.n_cells()]
}

/// The checks every successful division must pass. `vol_rtol`: tolerance on
/// the daughters' volume sum against the parent's volume before (planar faces).
fn check_division(
    m: &Mesh,
    d: &Division,
    before: [usize; 4],
    was_surface: bool,
    vol_rtol: Option<f64>,
) {
    validate(m).unwrap_or_else(|e| panic!("after dividing {}: {e}", d.parent));
    check_division_locally(m, d, before, was_surface, vol_rtol);
}

/// [`check_division`] without the full validation.
fn check_division_locally(
    m: &Mesh,
    d: &Division,
    before: [usize; 4],
    was_surface: bool,
    vol_rtol: Option<f64>,
) {
    let k = d.new_vertices.len();
    assert!(k >= 3, "{}: cut loop of {k} edges", d.parent);
    assert_eq!(
        counts(m),
        [
            before[0] + k,
            before[1] + 2 * k,
            before[2] + k + 1,
            before[3] + 1
        ],
        "{}: counts",
        d.parent
    );
    assert_eq!(d.new_edges.len(), 2 * k);
    assert_eq!(d.new_faces.len(), k + 1);
    assert_eq!(d.new_faces.last(), Some(&d.cleavage_face));
    let (va, vb) = (cell_volume(m, d.parent), cell_volume(m, d.daughter));
    assert_eq!((va, vb), d.daughter_volumes);
    assert!(va > 0.0 && vb > 0.0);
    // The daughters fill exactly what the parent's split surface encloses.
    let split: Vec<_> = m
        .cell_faces(d.parent)
        .iter()
        .chain(m.cell_faces(d.daughter))
        .copied()
        .filter(|(f, _)| *f != d.cleavage_face)
        .collect();
    let enclosed = enclosed_volume(m, &split);
    assert!(
        (va + vb - enclosed).abs() <= 1e-12 * enclosed,
        "{}: {va} + {vb} vs enclosed {enclosed}",
        d.parent
    );
    if let Some(rtol) = vol_rtol {
        let rel = (va + vb - d.parent_volume).abs() / d.parent_volume;
        assert!(
            rel <= rtol,
            "{}: volumes {va} + {vb} vs {} (rel {rel:e})",
            d.parent,
            d.parent_volume
        );
    }
    // The daughters share exactly the cleavage face.
    let shared: Vec<_> = m
        .cell_faces(d.parent)
        .iter()
        .filter(|(f, _)| m.face_cells(*f).iter().any(|(c, _)| *c == d.daughter))
        .collect();
    assert_eq!(shared.len(), 1);
    assert_eq!(shared[0].0, d.cleavage_face);
    // A surface parent: one exterior face per daughter when its exterior face
    // was cut (the upper half keeps its id, a cut face), else one in all.
    let k = [d.parent, d.daughter].map(|c| m.exterior_faces_of(c).count());
    let cut_exterior = d.cut_faces.iter().any(|&f| m.face_cells(f).len() == 1);
    let expect = match (was_surface, cut_exterior) {
        (true, true) => vec![[1, 1]],
        (true, false) => vec![[1, 0], [0, 1]],
        (false, _) => vec![[0, 0]],
    };
    assert!(
        expect.contains(&k),
        "{}: exterior faces {k:?} (parent surface: {was_surface}, its exterior face cut: {cut_exterior})",
        d.parent
    );
    // No new edge is degenerate.
    for &e in d.new_edges.iter().chain(&d.cut_edges) {
        assert!(m.edge_length(e) > 0.0, "{e} has zero length");
    }
}

/// The volume enclosed by closed signed faces (divergence theorem over the
/// fan triangles, as `geometry::cell_volume`), with the origin as reference.
fn enclosed_volume(m: &Mesh, faces: &[(FaceId, Sign)]) -> f64 {
    let o = spheroid::geometry::face_centre(m, faces[0].0);
    faces
        .iter()
        .map(|&(f, s)| {
            let c = spheroid::geometry::face_centre(m, f) - o;
            s.f() * c.dot(&spheroid::geometry::face_area_vector(m, f).1)
        })
        .sum::<f64>()
        / 3.0
}

/// How far from planar the faces of a mesh are: the largest distance of a
/// vertex from the plane through its face's centre normal to its vector area.
fn max_nonplanarity(m: &Mesh) -> f64 {
    let mut worst: f64 = 0.0;
    for f in m.faces() {
        let c = spheroid::geometry::face_centre(m, f);
        let n = spheroid::geometry::face_area_vector(m, f).1.normalize();
        for &v in m.face_vertices(f) {
            worst = worst.max((m.pos(v) - c).dot(&n).abs());
        }
    }
    worst
}

#[test]
fn every_cell_of_the_aggregate_divides_once() {
    let mut m = aggregate();
    // The aggregate's faces are far from planar (relaxed Voronoi cells), so the
    // fan-triangulated halves enclose a little more or less than their parent
    // face: the sum is checked against the split surface (in check_division).
    let planar = max_nonplanarity(&m);
    assert!(
        planar > 1e-3,
        "the fixture became planar ({planar:e}): tighten this test"
    );
    // Faces up to 0.25 from planar: the sum moves by up to 11 % (a plane
    // that misses a surface cell's exterior face cuts its side faces, the
    // least planar ones), bounded here at 20 %.
    let vol_rtol = Some(0.2);
    let mut rng = Pcg64::seed_from_u64(7);
    let originals: Vec<CellId> = m.cells().collect();
    let mut surface_divisions = 0;
    let mut max_err: f64 = 0.0;
    for c in originals {
        let before = counts(&m);
        let was_surface = m.is_surface_cell(c);
        let centre = tissue_centre(&m);
        let d = divide_random(&mut m, c, centre, PlaneRule::Uniform, &mut rng, 20, EPS)
            .unwrap_or_else(|e| panic!("{e}"));
        check_division(&m, &d, before, was_surface, vol_rtol);
        let (va, vb) = d.daughter_volumes;
        max_err = max_err.max((va + vb - d.parent_volume).abs() / d.parent_volume);
        surface_divisions += usize::from(was_surface);
    }
    eprintln!("non-planarity {planar:e}; largest relative change of the summed volume {max_err:e}");
    // The fixture's 45 surface cells.
    assert_eq!(surface_divisions, 45);
    assert_eq!(m.n_cells(), 100);
}

/// The smallest valid tissue: a tetrahedron split from an interior point into
/// four tetrahedral cells. Every face is a triangle, hence planar, and every
/// division keeps every face planar (halves of planar faces, a cleavage face in
/// the plane), so volumes are conserved to rounding through any sequence.
fn four_tetrahedra() -> Mesh {
    let s = 1.2;
    let p = [
        Vec3::new(s, s, s),
        Vec3::new(s, -s, -s),
        Vec3::new(-s, s, -s),
        Vec3::new(-s, -s, s),
        Vec3::new(0.1, -0.05, 0.07),
    ];
    // Cell k holds the exterior face opposite corner k, and O = vertex 4.
    let others = |k: usize| -> Vec<usize> { (0..4).filter(|&j| j != k).collect() };
    let cell_centre = |k: usize| (others(k).iter().map(|&j| p[j]).sum::<Vec3>() + p[4]) / 4.0;
    let orient = |mut l: Vec<usize>, inner: usize| {
        let c = (p[l[0]] + p[l[1]] + p[l[2]]) / 3.0;
        let n = (p[l[1]] - p[l[0]]).cross(&(p[l[2]] - p[l[0]]));
        if n.dot(&(cell_centre(inner) - c)) > 0.0 {
            l.reverse();
        }
        l
    };
    let mut faces = Vec::new();
    for k in 0..4 {
        faces.push((orient(others(k), k), k, None));
        for l in k + 1..4 {
            let ab: Vec<usize> = (0..4).filter(|&j| j != k && j != l).collect();
            faces.push((orient(vec![4, ab[0], ab[1]], k), k, Some(l)));
        }
    }
    Mesh::from_polygons(p.to_vec(), &faces, 4).unwrap()
}

#[test]
fn planar_faces_conserve_volume_to_rounding_through_many_divisions() {
    let mut m = four_tetrahedra();
    validate(&m).unwrap();
    let total: f64 = m.cells().map(|c| cell_volume(&m, c)).sum();
    let mut rng = Pcg64::seed_from_u64(13);
    let mut postponed = 0;
    for _ in 0..300 {
        // The largest cell, to keep shapes reasonable.
        let c = m
            .cells()
            .max_by(|a, b| cell_volume(&m, *a).total_cmp(&cell_volume(&m, *b)))
            .unwrap();
        let before = counts(&m);
        let was_surface = m.is_surface_cell(c);
        let centre = tissue_centre(&m);
        match divide_random(&mut m, c, centre, PlaneRule::Uniform, &mut rng, 20, EPS) {
            Ok(d) => check_division(&m, &d, before, was_surface, Some(1e-12)),
            Err(DivisionError::NoValidPlane { .. }) => {
                postponed += 1;
                assert!(postponed < 10, "too many postponed divisions");
            }
            Err(e) => panic!("{e}"),
        }
    }
    let after: f64 = m.cells().map(|c| cell_volume(&m, c)).sum();
    assert!(
        (after - total).abs() <= 1e-12 * total,
        "{total} became {after}"
    );
    assert!(max_nonplanarity(&m) < 1e-12);
    assert!(m.n_cells() >= 300);
}

/// A unit vector perpendicular to `a`.
fn perp(a: Vec3, rng: &mut Pcg64) -> Vec3 {
    loop {
        let r = Vec3::new(
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
        );
        let p = r - a * r.dot(&a) / a.norm_squared();
        if p.norm() > 1e-3 {
            return p.normalize();
        }
    }
}

#[test]
fn a_plane_within_eps_of_a_vertex_is_rejected_and_nothing_changes() {
    let mut m = aggregate();
    let mut rng = Pcg64::seed_from_u64(3);
    let text = vt3d::to_string(&m);
    let ids = id_dump(&m);
    let mut tried = 0;
    for c in m.cells().collect::<Vec<_>>() {
        let centre = cell_centre(&m, c);
        for v in m.cell_vertices(c).into_iter().take(3) {
            // The plane through the centre and (nearly) through v.
            let n = perp(m.pos(v) - centre, &mut rng);
            for off in [0.0, 0.5 * EPS, -0.99 * EPS] {
                let p = m.pos(v) + off * n;
                match divide(&mut m, c, p, n, EPS) {
                    Err(DivisionError::NearVertex { cell, distance, .. }) => {
                        assert_eq!(cell, c);
                        assert!(distance <= EPS);
                    }
                    other => panic!("{c}, {v}, offset {off}: expected NearVertex, got {other:?}"),
                }
                tried += 1;
            }
        }
    }
    assert_eq!(tried, 50 * 3 * 3);
    assert_eq!(vt3d::to_string(&m), text);
    assert_eq!(id_dump(&m), ids);
}

#[test]
fn a_plane_that_misses_the_cell_is_rejected() {
    let mut m = aggregate();
    let ids = id_dump(&m);
    for c in m.cells().collect::<Vec<_>>() {
        let centre = cell_centre(&m, c);
        let n = Vec3::new(0.3, -0.4, 0.5).normalize();
        let err = divide(&mut m, c, centre + 5.0 * n, n, EPS).unwrap_err();
        assert_eq!(err, DivisionError::PlaneMissesCell { cell: c });
        assert!(err.to_string().contains(&c.to_string()));
    }
    assert_eq!(id_dump(&m), ids);
    // A dead cell and a zero normal are errors too, not panics.
    let dead = CellId::from_idx(m.cell_capacity() + 3);
    assert_eq!(
        divide(&mut m, dead, Vec3::zeros(), Vec3::x(), EPS).unwrap_err(),
        DivisionError::NoSuchCell { cell: dead }
    );
    let c0 = CellId::from_idx(0);
    let p0 = cell_centre(&m, c0);
    assert!(matches!(
        divide(&mut m, c0, p0, Vec3::zeros(), EPS),
        Err(DivisionError::BadPlane { .. })
    ));
    assert!(matches!(
        divide(&mut m, c0, p0, Vec3::new(f64::NAN, 0.0, 1.0), EPS),
        Err(DivisionError::BadPlane { .. })
    ));
    assert_eq!(id_dump(&m), ids);
}

/// A failure after the mesh was changed (here: the full validation of debug
/// builds, tripped by a defect far from the dividing cell) is rolled back.
#[cfg(debug_assertions)]
#[test]
fn a_failed_post_check_rolls_everything_back() {
    let mut m = aggregate();
    let far = CellId::from_idx(49);
    let mut faces = m.cell_faces(far).to_vec();
    faces[0].1 = faces[0].1.flip();
    m.set_cell_faces(far, faces);
    assert!(validate(&m).is_err());
    let mut rng = Pcg64::seed_from_u64(9);
    let c = CellId::from_idx(0);
    assert!(!m
        .cell_faces(c)
        .iter()
        .any(|(f, _)| m.face_cells(*f).iter().any(|(x, _)| *x == far)));
    let ids = id_dump(&m);
    let mut undone = 0;
    for _ in 0..10 {
        let (p, n) =
            division_plane(&m, c, tissue_centre(&m), PlaneRule::Uniform, &mut rng).unwrap();
        match divide(&mut m, c, p, n, EPS) {
            Err(DivisionError::CheckFailed { cell, why }) => {
                assert_eq!(cell, c);
                assert!(why.contains("validation"), "{why}");
                undone += 1;
            }
            Err(e) if e.is_plane_specific() => {}
            other => panic!("expected a rolled-back division, got {other:?}"),
        }
        assert_eq!(id_dump(&m), ids);
    }
    assert!(undone > 0);
    // Repaired, the mesh divides exactly as if the undone attempts never happened:
    // the freed slots are reused in their original order.
    let mut faces = m.cell_faces(far).to_vec();
    faces[0].1 = faces[0].1.flip();
    m.set_cell_faces(far, faces);
    let mut fresh = aggregate();
    assert_eq!(id_dump(&m), id_dump(&fresh));
    let mut planes = Pcg64::seed_from_u64(10);
    loop {
        let (p, n) =
            division_plane(&m, c, tissue_centre(&m), PlaneRule::Uniform, &mut planes).unwrap();
        let a = divide(&mut m, c, p, n, EPS);
        let b = divide(&mut fresh, c, p, n, EPS);
        assert_eq!(a, b);
        if a.is_ok() {
            break;
        }
    }
    assert_eq!(id_dump(&m), id_dump(&fresh));
}

/// Make one face of a cell zig-zag across its own plane, so that this plane
/// cuts the face in four or more edges: not one simple loop.
#[test]
fn a_cut_that_is_not_one_simple_loop_is_rejected() {
    let m = aggregate();
    let mut done = 0;
    for c in m.cells().collect::<Vec<_>>() {
        let Some(&(f, _)) = m
            .cell_faces(c)
            .iter()
            .find(|(f, _)| m.face_vertices(*f).len() >= 5 && !m.is_exterior_face(*f))
        else {
            continue;
        };
        let mut z = m.clone();
        let centre = spheroid::geometry::face_centre(&z, f);
        let n = spheroid::geometry::face_area_vector(&z, f).1.normalize();
        for (k, &v) in m.face_vertices(f).iter().enumerate() {
            let d = (z.pos(v) - centre).dot(&n);
            let target = if k % 2 == 0 { 0.02 } else { -0.02 };
            z.positions_mut()[v.idx()] += (target - d) * n;
        }
        let ids = id_dump(&z);
        match divide(&mut z, c, centre, n, EPS) {
            Err(DivisionError::NonSimpleCut { cell, why }) => {
                assert_eq!(cell, c);
                assert!(!why.is_empty());
            }
            Err(DivisionError::NearVertex { .. }) => continue,
            other => panic!("{c}, {f}: expected NonSimpleCut, got {other:?}"),
        }
        assert_eq!(id_dump(&z), ids);
        done += 1;
    }
    assert!(done >= 20, "only {done} cells tried");
}

/// Push a vertex through its cell (a deep dent): a plane between the dent and
/// the vertex's old neighbours cuts the cell in two loops.
#[test]
fn a_cut_in_several_loops_is_rejected() {
    let base = aggregate();
    let mut loops = 0;
    for c in base.cells().collect::<Vec<_>>() {
        let centre = cell_centre(&base, c);
        let v = base.cell_vertices(c)[0];
        let d = centre - base.pos(v);
        let u = d.normalize();
        let mut m = base.clone();
        m.positions_mut()[v.idx()] = centre + 0.3 * d;
        let ids = id_dump(&m);
        match divide(&mut m, c, centre + 0.1 * d, u, EPS) {
            Err(DivisionError::NonSimpleCut { cell, why }) => {
                assert_eq!(cell, c);
                loops += usize::from(why.contains("several loops"));
            }
            // The plane may also pass near another vertex, which is rejected
            // for its own reason, as untouched.
            Err(DivisionError::NearVertex { .. }) => {}
            // The moved vertex can take a surface cell's exterior face off
            // the plane: one loop, a valid cut (one daughter in the bulk).
            Ok(d) => {
                assert!(!d.cut_faces.iter().any(|&f| m.face_cells(f).len() == 1));
                validate(&m).unwrap();
                continue;
            }
            other => panic!("{c}: expected NonSimpleCut, got {other:?}"),
        }
        assert_eq!(id_dump(&m), ids);
    }
    eprintln!("{loops} cuts in several loops");
    assert!(loops >= 5, "only {loops} cuts in several loops");
}

#[test]
fn a_plane_just_beyond_eps_of_a_vertex_divides_cleanly() {
    let mut rng = Pcg64::seed_from_u64(11);
    let base = aggregate();
    let mut ok = 0;
    let mut min_len = f64::INFINITY;
    for c in base.cells().collect::<Vec<_>>() {
        let centre = cell_centre(&base, c);
        for v in base.cell_vertices(c).into_iter().take(2) {
            for off in [1.5 * EPS, 5.0 * EPS, 9.9 * EPS] {
                let mut m = base.clone();
                let before = counts(&m);
                let was_surface = m.is_surface_cell(c);
                // Bisecting planes through the centre, shifted to pass `off` from v.
                let n = perp(m.pos(v) - centre, &mut rng);
                let p = m.pos(v) + off * n;
                match divide(&mut m, c, p, n, EPS) {
                    Ok(d) => {
                        check_division(&m, &d, before, was_surface, None);
                        for &e in d.new_edges.iter().chain(&d.cut_edges) {
                            min_len = min_len.min(m.edge_length(e));
                        }
                        ok += 1;
                    }
                    // The rotation may pass near another vertex
                    // (or, the faces not being planar, cross a face four times).
                    Err(DivisionError::NearVertex { .. } | DivisionError::NonSimpleCut { .. }) => {
                        assert_eq!(id_dump(&m), id_dump(&base));
                    }
                    Err(e) => panic!("{c}, {v}, offset {off}: {e}"),
                }
            }
        }
        // A corner cut: the plane `off` below the vertex farthest along a direction.
        let dir = Vec3::new(
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
        )
        .normalize();
        let far = base
            .cell_vertices(c)
            .into_iter()
            .max_by(|a, b| base.pos(*a).dot(&dir).total_cmp(&base.pos(*b).dot(&dir)))
            .unwrap();
        let mut m = base.clone();
        let before = counts(&m);
        match divide(&mut m, c, base.pos(far) - 5.0 * EPS * dir, dir, EPS) {
            Ok(d) => {
                check_division(&m, &d, before, base.is_surface_cell(c), None);
                for &e in d.new_edges.iter().chain(&d.cut_edges) {
                    min_len = min_len.min(m.edge_length(e));
                }
                ok += 1;
            }
            Err(DivisionError::NearVertex { .. } | DivisionError::NonSimpleCut { .. }) => {
                assert_eq!(id_dump(&m), id_dump(&base))
            }
            Err(e) => panic!("{c}, corner cut at {far}: {e}"),
        }
    }
    eprintln!("{ok} near-vertex divisions; shortest new edge {min_len:e}");
    assert!(ok >= 100, "only {ok} succeeded");
    assert!(min_len > EPS, "shortest new edge {min_len:e}");
}

#[test]
fn the_random_plane_contains_the_radial_axis() {
    let m = aggregate();
    let mut rng = Pcg64::seed_from_u64(5);
    let o = tissue_centre(&m);
    for rule in [PlaneRule::Cube, PlaneRule::Uniform] {
        for c in m.cells() {
            let (p, n) = division_plane(&m, c, o, rule, &mut rng).unwrap();
            assert_eq!(p, cell_centre(&m, c));
            assert!((n.norm() - 1.0).abs() < 1e-12);
            let axis = (p - o).normalize();
            assert!(
                n.dot(&axis).abs() < 1e-12,
                "{rule:?} {c}: normal not perpendicular to the axis"
            );
        }
        // A cell at the spheroid's centre: a random axis, still a unit normal.
        let c = CellId::from_idx(0);
        let (p, n) = division_plane(&m, c, cell_centre(&m, c), rule, &mut rng).unwrap();
        assert_eq!(p, cell_centre(&m, c));
        assert!((n.norm() - 1.0).abs() < 1e-12);
    }
}

// ----- many divisions with mechanical relaxation -------------------------------

/// Divide the largest cell `n` times, relaxing the tissue between divisions
/// with the explicit integrator and the rearrangement sweep (daughters get
/// `V0 = 1`, so the tissue grows); `validate` after every division.
fn divide_many(n: usize, seed: u64) {
    use spheroid::energy::EnergyParams;
    use spheroid::integrate::Explicit;
    use spheroid::rewrite::{RearrangementParams, Rearranger};
    // Every cell living (λ = ∞): no living–necrotic faces.
    let lambda = u32::MAX;
    let mut t = spheroid::biology::new_tissue(aggregate(), 1.0, lambda);
    let p = EnergyParams {
        gamma_lni: 1.0,
        ..EnergyParams::default()
    };
    let mut mech = spheroid::energy::Mechanics::new();
    let mut stepper = Explicit::new();
    let mut rearranger = Rearranger::default();
    let rearrangement = RearrangementParams::default();
    let (mut i_to_h, mut h_to_i) = (0, 0);
    let mut rng = Pcg64::seed_from_u64(seed);
    let t0 = Instant::now();
    let mut postponed = std::collections::BTreeMap::new();
    let mut divided = 0;
    // Wall time in the rewrite, in the checks and in the relaxation.
    let (mut t_div, mut t_check, mut t_relax) = (0.0, 0.0, 0.0);
    while divided < n {
        let mut cells: Vec<(f64, CellId)> = t
            .mesh
            .cells()
            .map(|c| (cell_volume(&t.mesh, c), c))
            .collect();
        cells.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let centre = tissue_centre(&t.mesh);
        let mut done = false;
        for &(_, c) in &cells {
            let before = counts(&t.mesh);
            let was_surface = t.mesh.is_surface_cell(c);
            let clock = Instant::now();
            let r = divide_random(
                &mut t.mesh,
                c,
                centre,
                PlaneRule::Uniform,
                &mut rng,
                10,
                EPS,
            );
            t_div += clock.elapsed().as_secs_f64();
            match r {
                Ok(d) => {
                    let clock = Instant::now();
                    // `validate` runs after the relaxation below.
                    check_division_locally(&t.mesh, &d, before, was_surface, None);
                    t_check += clock.elapsed().as_secs_f64();
                    t.adopt_edges(&d.new_edges, |_, _| 1.0);
                    t.adopt_faces(&d.new_faces);
                    t.adopt_cell(d.daughter, 1.0);
                    t.adopt_cell(d.parent, 1.0);
                    spheroid::biology::update_layers(&mut t, lambda);
                    done = true;
                    break;
                }
                Err(DivisionError::NoValidPlane {
                    last: Some(last), ..
                }) => {
                    // Without rearrangements buried surface cells keep tiny
                    // exterior faces that few radial planes hit.
                    assert!(last.is_plane_specific(), "{c}: {last}");
                    let why = format!("{last:?}");
                    let key = why.split([' ', '{']).next().unwrap_or("").to_string();
                    *postponed.entry(key).or_insert(0usize) += 1;
                }
                Err(e) => panic!("division {divided}: {e}"),
            }
        }
        assert!(done, "division {divided}: every cell postponed");
        divided += 1;
        let clock = Instant::now();
        for _ in 0..20 {
            stepper.step(&mut t, &mut mech, &p, 1e-3).unwrap();
            let rep = rearranger.sweep(&mut t, &mech, &rearrangement, lambda, &[], &[], |_, _| 1.0);
            i_to_h += rep.i_to_h;
            h_to_i += rep.h_to_i;
        }
        t_relax += clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        validate(&t.mesh).unwrap_or_else(|e| panic!("after relaxing division {divided}: {e}"));
        t_check += clock.elapsed().as_secs_f64();
    }
    let lmin = t
        .mesh
        .edges()
        .map(|e| t.mesh.edge_length(e))
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "{n} divisions in {:.1} s (divide_random {t_div:.1} s, test checks {t_check:.1} s, \
         relaxation {t_relax:.1} s): {} cells, postponed {postponed:?}, shortest edge {lmin:e}, \
         {i_to_h} I→H, {h_to_i} H→I",
        t0.elapsed().as_secs_f64(),
        t.mesh.n_cells()
    );
    assert_eq!(t.mesh.n_cells(), 50 + n);
    // With rearrangements no buried cell keeps a sliver of exterior face, so
    // the published plane rarely fails.
    let total: usize = postponed.values().sum();
    assert!(total <= n / 20, "{total} postponements in {n} divisions");
}

#[test]
fn three_hundred_divisions_with_relaxation_stay_valid() {
    divide_many(300, 1);
}

#[test]
#[ignore = "several minutes (2000 full validations of a growing mesh); run with --ignored"]
fn two_thousand_divisions_with_relaxation_stay_valid() {
    divide_many(2000, 2);
}

// ----- property test -------------------------------------------------------------

fn unit(v: [f64; 3]) -> Option<Vec3> {
    let v = Vec3::new(v[0], v[1], v[2]);
    (v.norm() > 1e-3).then(|| v.normalize())
}

/// One random plane through a random cell after `pre` random divisions: the
/// rewrite succeeds with a valid mesh, or fails leaving it unchanged. Returns
/// the outcome (`Ok(true)` = divided, a surface cell into a surface and a
/// bulk daughter; `Ok(false)` = divided otherwise; `Err` = the rejection).
fn random_plane_trial(
    seed: u64,
    pre: usize,
    pick: (usize, usize),
    n: Vec3,
    offset: f64,
) -> Result<bool, DivisionError> {
    let mut m = aggregate();
    let mut rng = Pcg64::seed_from_u64(seed);
    for _ in 0..pre {
        let cells: Vec<CellId> = m.cells().collect();
        let c = cells[rng.random_range(0..cells.len())];
        let centre = tissue_centre(&m);
        let _ = divide_random(&mut m, c, centre, PlaneRule::Uniform, &mut rng, 20, EPS);
    }
    validate(&m).unwrap();
    let cells: Vec<CellId> = m.cells().collect();
    let c = cells[pick.0 % cells.len()];
    let verts = m.cell_vertices(c);
    let centre = cell_centre(&m, c);
    // A point between the centre and a vertex: inside the cell (or on it).
    let p = centre + offset * (m.pos(verts[pick.1 % verts.len()]) - centre);
    let text = vt3d::to_string(&m);
    let ids = id_dump(&m);
    let before = counts(&m);
    let was_surface = m.is_surface_cell(c);
    match divide(&mut m, c, p, n, EPS) {
        Ok(d) => {
            check_division(&m, &d, before, was_surface, None);
            Ok(was_surface && !(m.is_surface_cell(d.parent) && m.is_surface_cell(d.daughter)))
        }
        Err(e) => {
            assert!(e.is_plane_specific(), "{e}");
            assert!(e.to_string().contains(&c.to_string()), "{e}");
            assert_eq!(vt3d::to_string(&m), text, "{e}");
            assert_eq!(id_dump(&m), ids, "{e}");
            Err(e)
        }
    }
}

/// The trials of the property test, drawn here with a fixed seed, exercise
/// both outcomes and every plane-specific rejection that random planes meet.
#[test]
fn random_planes_meet_both_outcomes() {
    let mut rng = Pcg64::seed_from_u64(21);
    let mut outcomes = std::collections::BTreeMap::new();
    for _ in 0..300 {
        let n = loop {
            let v = [0, 1, 2].map(|_| rng.random::<f64>() * 2.0 - 1.0);
            if let Some(n) = unit(v) {
                break n;
            }
        };
        let pick = (rng.random::<u32>() as usize, rng.random::<u32>() as usize);
        let r = random_plane_trial(rng.random(), rng.random_range(0..4), pick, n, rng.random());
        let key = match r {
            Ok(false) => "divided".to_string(),
            Ok(true) => "divided into a surface and a bulk cell".to_string(),
            Err(e) => format!("{e:?}")
                .split([' ', '{'])
                .next()
                .unwrap_or("")
                .to_string(),
        };
        *outcomes.entry(key).or_insert(0usize) += 1;
    }
    eprintln!("random planes: {outcomes:?}");
    assert!(
        outcomes.get("divided").copied().unwrap_or(0) >= 50,
        "{outcomes:?}"
    );
    assert!(
        outcomes
            .get("divided into a surface and a bulk cell")
            .copied()
            .unwrap_or(0)
            >= 10,
        "{outcomes:?}"
    );
}

/// The original code's rule: a plane that misses a surface cell's exterior
/// face is a valid cut. Planes parallel to the exterior face, between it and
/// the cell's centre, leave it whole to the upper daughter (the parent's
/// id): a surface cell and a bulk cell, in a valid mesh.
#[test]
fn a_plane_missing_the_exterior_face_gives_a_surface_and_a_bulk_daughter() {
    let base = aggregate();
    let mut split = 0;
    for c in base.cells().filter(|&c| base.is_surface_cell(c)) {
        let x = base.exterior_faces_of(c).next().unwrap();
        let fv = base.face_vertices(x);
        let centre = cell_centre(&base, c);
        let fc = fv.iter().map(|&v| base.pos(v)).sum::<Vec3>() / fv.len() as f64;
        let n = (fc - centre).normalize();
        // Halfway between the centre and the exterior face's nearest vertex.
        let near = fv
            .iter()
            .map(|&v| (base.pos(v) - centre).dot(&n))
            .fold(f64::INFINITY, f64::min);
        if near <= 4.0 * EPS {
            continue;
        }
        let mut m = base.clone();
        let before = counts(&m);
        match divide(&mut m, c, centre + 0.5 * near * n, n, EPS) {
            Ok(d) => {
                assert!(!d.cut_faces.contains(&x), "{c}: the exterior face was cut");
                check_division(&m, &d, before, true, None);
                assert!(
                    m.is_surface_cell(d.parent),
                    "{c}: the upper daughter lost the exterior"
                );
                assert!(
                    !m.is_surface_cell(d.daughter),
                    "{c}: the lower daughter is on the surface"
                );
                assert_eq!(m.exterior_faces_of(d.parent).next(), Some(x));
                split += 1;
            }
            // A non-planar cell may still be cut in several loops, or near a vertex.
            Err(DivisionError::NonSimpleCut { .. } | DivisionError::NearVertex { .. }) => {
                assert_eq!(id_dump(&m), id_dump(&base));
            }
            Err(e) => panic!("{c}: {e}"),
        }
    }
    eprintln!("{split} surface cells split into a surface and a bulk cell");
    assert!(
        split >= 20,
        "only {split} of the fixture's 45 surface cells"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Random planes through random cells, after a few random divisions: the
    /// rewrite succeeds and the mesh is valid, or it fails and nothing changed.
    #[test]
    fn random_planes_divide_validly_or_change_nothing(
        seed in any::<u64>(),
        pre in 0usize..4,
        pick in (any::<usize>(), any::<usize>()),
        normal in prop::array::uniform3(-1.0f64..1.0),
        offset in 0.0f64..1.0,
    ) {
        let Some(n) = unit(normal) else { return Ok(()); };
        let _ = random_plane_trial(seed, pre, pick, n, offset);
    }
}
