//! The rules adopted from the original Graph Vertex Model code
//! (docs/fidelity.md), each checked in the bulk and at the surface, through
//! the production paths (`Rearranger` fed by `Mechanics`, `Simulation::step`,
//! `divide_random`), each failing on the rule it replaced.

use spheroid::energy::{EnergyParams, Mechanics};
use spheroid::geometry::face_area;
use spheroid::mesh::{validate, FaceId, Mesh, Region, Vec3, VertexId};
use spheroid::rewrite::{i_to_h, i_to_h_allowed, RearrangementParams, Rearranger};
use spheroid::testkit::fixture50 as tissue;
use spheroid::tissue::{Layer, Tissue};

fn on_surface(m: &Mesh, v: VertexId) -> bool {
    m.vertex_regions(v).contains(&Region::Exterior)
}

// ----- H → I needs a shrinking edge ----------------------------------------------

/// The tissue with a triangle made by I → H on the first edge that allows it,
/// with an end on the surface or not (every element old: the rewrite's edges
/// are adopted with the neutral birth of a new slot).
fn with_triangle(surface: bool) -> (Tissue, FaceId) {
    let mut t = tissue();
    let m = &t.mesh;
    let e = m
        .edges()
        .find(|&e| {
            let ed = m.edge(e);
            let s = on_surface(m, ed.tail) || on_surface(m, ed.head);
            s == surface && i_to_h_allowed(m, e).is_ok()
        })
        .expect("an I → H edge of the wanted kind");
    let r = i_to_h(&mut t.mesh, e, 0.001).expect("I → H");
    t.sync_capacity();
    spheroid::biology::update_layers(&mut t, 1);
    validate(&t.mesh).expect("valid after I → H");
    let on = t
        .mesh
        .face_vertices(r.triangle)
        .iter()
        .any(|&v| on_surface(&t.mesh, v));
    assert_eq!(on, surface, "the triangle's place");
    (t, r.triangle)
}

/// The triangle's centre and an orthonormal pair in its plane (`û` along
/// `AB`, `v̂` towards `C`, for its vertices `A, B, C`).
fn frame(t: &Tissue, tri: FaceId) -> [Vec3; 3] {
    let vs = t.mesh.face_vertices(tri);
    let [pa, pb, pc] = [0, 1, 2].map(|i| t.mesh.pos(vs[i]));
    let u = (pb - pa).normalize();
    let n = (pb - pa).cross(&(pc - pa)).normalize();
    [(pa + pb + pc) / 3.0, u, n.cross(&u)]
}

/// Place the triangle's vertices in the `frame`: `A = (−x, 0)`, `B = (x, 0)`,
/// `C = (cx, cy)`.
fn place(t: &mut Tissue, tri: FaceId, [m, u, v]: [Vec3; 3], x: f64, cx: f64, cy: f64) {
    let vs = t.mesh.face_vertices(tri).to_vec();
    t.mesh.set_pos(vs[0], m - x * u);
    t.mesh.set_pos(vs[1], m + x * u);
    t.mesh.set_pos(vs[2], m + cx * u + cy * v);
}

/// A force evaluation at the current positions: the lengths and areas the
/// next sweep compares with (the start of a step).
fn evaluate(t: &Tissue) -> Mechanics {
    let ep = EnergyParams::default();
    let mut mech = Mechanics::new();
    mech.prepare(t, &ep);
    let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
    mech.forces(t, &ep, &mut f);
    mech
}

/// The triangle's edges that are shorter than at the evaluation, and
/// whether its area is smaller.
fn shrinking(t: &Tissue, mech: &Mechanics, tri: FaceId) -> (usize, bool) {
    let m = &t.mesh;
    let edges = m
        .face_edges(tri)
        .iter()
        .filter(|&&(e, _)| m.edge_length(e) < mech.last_edge_length(m, e).unwrap())
        .count();
    (
        edges,
        face_area(m, tri) < mech.last_face_area(m, tri).unwrap(),
    )
}

/// H → I needs one of the triangle's edges to be shrinking, besides its area
/// (the original reaches a triangle through a shrinking edge). An obtuse
/// triangle (`x = 3e-3`, height `1e-3`: every edge below `ℓ_th`) is flattened
/// while its long edge stretches: the area shrinks and no edge does, so it
/// stays (the old rule, area alone, collapsed it). Flattened with its apex
/// moved along the long edge, one edge shrinks and it collapses.
fn h_to_i_needs_a_shrinking_edge(surface: bool) {
    let p = RearrangementParams::default();
    let (x, h) = (3e-3, 1e-3);
    let (mut t0, tri) = with_triangle(surface);
    let f = frame(&t0, tri);
    place(&mut t0, tri, f, x, 0.0, h);
    let mech = evaluate(&t0);

    let mut t = t0.clone();
    place(&mut t, tri, f, x + 1e-4, 0.0, h - 2e-4);
    assert_eq!(shrinking(&t, &mech, tri), (0, true));
    let r = Rearranger::default().sweep(&mut t, &mech, &p, 1, &[], &[], |_, _| 1.0);
    assert_eq!(r.h_to_i, 0, "surface {surface}: no edge shrinks, yet H → I");
    assert_eq!(r.i_to_h, 0);
    assert!(t.mesh.face_alive(tri));

    let mut t = t0.clone();
    place(&mut t, tri, f, x, 1e-4, h - 2e-4);
    assert_eq!(shrinking(&t, &mech, tri), (1, true));
    let r = Rearranger::default().sweep(&mut t, &mech, &p, 1, &[], &[], |_, _| 1.0);
    assert_eq!(
        r.h_to_i, 1,
        "surface {surface}: one shrinking edge, no H → I"
    );
    assert_eq!(r.h_to_i_surface, surface as usize);
    assert_eq!(r.i_to_h, 0);
    validate(&t.mesh).expect("valid after H → I");
}

#[test]
fn h_to_i_needs_a_shrinking_edge_in_the_bulk() {
    h_to_i_needs_a_shrinking_edge(false);
}

#[test]
fn h_to_i_needs_a_shrinking_edge_at_the_surface() {
    h_to_i_needs_a_shrinking_edge(true);
}

// ----- the cleavage plane ------------------------------------------------------

use spheroid::geometry::{cell_centre, tissue_centre};
use spheroid::mesh::CellId;
use spheroid::rewrite::{divide_random, division_plane, PlaneRule};

/// Of the normals drawn for `cell` with the radial axis along `z`, the
/// fraction nearer (in angle about `z`) to a diagonal of the cube than to an
/// axis. Every normal is a unit vector perpendicular to the axis.
fn diagonal_fraction(m: &Mesh, cell: CellId, rule: PlaneRule, n: usize) -> f64 {
    use rand::SeedableRng;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(17);
    let c = cell_centre(m, cell);
    let centre = c - Vec3::new(0.0, 0.0, 1.0);
    let quarter = std::f64::consts::FRAC_PI_2;
    let mut near_diagonal = 0;
    for _ in 0..n {
        let (p, nrm) = division_plane(m, cell, centre, rule, &mut rng).unwrap();
        assert_eq!(p, c);
        assert!((nrm.norm() - 1.0).abs() < 1e-12);
        assert!(nrm.z.abs() < 1e-12, "normal not perpendicular to the axis");
        let phi = nrm.y.atan2(nrm.x).rem_euclid(quarter);
        let from_axis = phi.min(quarter - phi);
        near_diagonal += (from_axis > quarter / 4.0) as usize;
    }
    near_diagonal as f64 / n as f64
}

/// The original's plane normal `a × w` (`w` uniform in the cube) puts
/// `1 − tan(π/8) ≈ 0.586` of the rotations nearer a diagonal than an axis;
/// the uniform rule 1/2. 20000 draws: standard error 0.0035. A bulk and a
/// surface cell.
#[test]
fn the_cube_plane_rule_is_the_originals_and_not_uniform() {
    let t = tissue();
    let m = &t.mesh;
    let surface = m
        .cells()
        .find(|&c| t.layer[c.idx()] == Layer::SURFACE)
        .unwrap();
    let bulk = m
        .cells()
        .find(|&c| t.layer[c.idx()].depth().is_some_and(|l| l > 1))
        .unwrap();
    let cube = 1.0 - (std::f64::consts::PI / 8.0).tan();
    for c in [bulk, surface] {
        let f = diagonal_fraction(m, c, PlaneRule::Cube, 20000);
        assert!((f - cube).abs() < 0.015, "{c}: cube rule {f} (want {cube})");
        let f = diagonal_fraction(m, c, PlaneRule::Uniform, 20000);
        assert!((f - 0.5).abs() < 0.015, "{c}: uniform rule {f}");
    }
}

/// Divisions by the cube rule leave a valid tissue, in the bulk and at the surface.
#[test]
fn cube_plane_divisions_keep_the_tissue_valid() {
    use rand::SeedableRng;
    let t = tissue();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    for layer_one in [false, true] {
        let mut m = t.mesh.clone();
        let c = m
            .cells()
            .find(|&c| (t.layer[c.idx()] == Layer::SURFACE) == layer_one)
            .unwrap();
        let centre = tissue_centre(&m);
        let d = divide_random(&mut m, c, centre, PlaneRule::Cube, &mut rng, 20, 1e-5)
            .unwrap_or_else(|e| panic!("{e}"));
        validate(&m).expect("valid after division");
        assert_eq!(m.is_surface_cell(d.parent), layer_one);
        assert_eq!(m.is_surface_cell(d.daughter), layer_one);
    }
}

/// `division.plane` is a configuration key: "cube" by default, "uniform" on
/// request, anything else an error naming the key.
#[test]
fn the_plane_rule_is_a_config_key() {
    assert_eq!(
        Config::load(None, &[]).unwrap().division.plane,
        PlaneRule::Cube
    );
    let c = Config::load(None, &["division.plane=uniform".to_string()]).unwrap();
    assert_eq!(c.division.plane, PlaneRule::Uniform);
    assert_eq!(SimParams::from_config(&c).plane, PlaneRule::Uniform);
    let e = Config::load(None, &["division.plane=sphere".to_string()]).unwrap_err();
    assert!(e.to_string().contains("division.plane"), "{e}");
}

// ----- order of operations -----------------------------------------------------

use spheroid::io::config::Config;
use spheroid::sim::{SimParams, Simulation};

fn params(sets: &[&str]) -> SimParams {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    SimParams::from_config(&Config::load(None, &sets).expect("config"))
}

/// The fixture (relaxed by `spheroid init`) as a fresh simulation of `p`.
fn simulation(p: &SimParams) -> Simulation {
    let mut sim = Simulation::new(tissue(), 1);
    sim.start(p);
    sim
}

/// A cell grows in the step it starts to grow (start of growth comes before
/// growth, as in the original): with `k0 f(l) dt ≥ 1` every living cell starts
/// in the first step, and its `V0` is `1 + g dt` after it (the old order
/// left it at 1). Layers 1 (surface) and 2 (bulk) with λ = 2.
#[test]
fn a_cell_grows_in_the_step_it_starts() {
    let p = params(&["proliferation.k0=2000", "proliferation.lambda=2"]);
    let mut sim = simulation(&p);
    sim.step(&p).expect("step");
    assert_eq!(sim.counters.divisions, 0);
    let t = &sim.tissue;
    let mut seen = [0usize; 3];
    for c in t.mesh.cells() {
        let l = t.layer[c.idx()].depth().map_or(0, |l| l as usize);
        if l == 1 || l == 2 {
            assert!(t.growing[c.idx()], "{c} (layer {l}) did not start");
            let want = 1.0 + p.proliferation.growth_rate * p.dt;
            assert!(
                (t.target_volume[c.idx()] - want).abs() < 1e-12,
                "{c} (layer {l}): V0 = {}",
                t.target_volume[c.idx()]
            );
            seen[l] += 1;
        }
    }
    assert!(seen[1] > 0 && seen[2] > 0, "{seen:?}");
}

/// A cell that is not growing divides in the step in which its volume, after
/// the move, reaches the division volume (the original measures it after the
/// move and the rearrangements), not one step later (the volume at the start
/// of the step) and not never (the old rule divided growing cells only). A
/// bulk and a surface cell swelling towards `V0 = 2.2`, with no cell growing.
fn divides_when_the_moved_volume_reaches_two(surface: bool) {
    let p = params(&["proliferation.k0=0"]);
    let mut sim = simulation(&p);
    let t = &mut sim.tissue;
    let c = t
        .mesh
        .cells()
        .find(|&c| {
            (t.layer[c.idx()] == Layer::SURFACE) == surface
                && spheroid::geometry::cell_volume(&t.mesh, c) < 1.5
        })
        .unwrap();
    t.target_volume[c.idx()] = 2.2;
    for _ in 0..20000 {
        let before = spheroid::geometry::cell_volume(&sim.tissue.mesh, c);
        sim.step(&p).expect("step");
        // The first attempt (a division may be postponed for want of a plane).
        if sim.counters.divisions + sim.counters.postponed_divisions > 0 {
            assert!(!sim.tissue.growing.iter().any(|&g| g));
            let after = spheroid::geometry::cell_volume(&sim.tissue.mesh, c);
            assert!(after < 1.5, "another cell divided (this one: {after})");
            assert!(
                before < p.proliferation.division_volume,
                "divided one step late: the volume was {before} at the start of the step"
            );
            validate(&sim.tissue.mesh).expect("valid after the step");
            return;
        }
    }
    panic!("no division");
}

#[test]
fn a_bulk_cell_divides_when_its_moved_volume_reaches_two() {
    divides_when_the_moved_volume_reaches_two(false);
}

#[test]
fn a_surface_cell_divides_when_its_moved_volume_reaches_two() {
    divides_when_the_moved_volume_reaches_two(true);
}
