//! Spatial renumbering (`mesh.renumber_every`): the renumbered tissue is the
//! same tissue under other handles, and a run that renumbers keeps the
//! dynamics (the resume and thread-count tests run with renumberings too).

use spheroid::energy::{EnergyParams, Mechanics};
use spheroid::io::config::Config;
use spheroid::mesh::{validate, Vec3};
use spheroid::sim::{SimParams, Simulation};

/// A 50-cell tissue after some growth, fluctuations and rearrangements, so
/// its slots have holes and its new elements sit at the end.
fn grown() -> (Simulation, SimParams) {
    let mut cfg = Config::default();
    cfg.activity.sigma = 0.2;
    cfg.proliferation.k0 = 0.5;
    cfg.mesh.renumber_every = 0;
    let (mut sim, p) = Simulation::begin(&cfg, spheroid::testkit::fixture50_mesh());
    for _ in 0..3000 {
        sim.step(&p).unwrap();
    }
    (sim, p)
}

#[test]
fn a_renumbered_tissue_is_the_same_tissue() {
    let (sim, _) = grown();
    let t = &sim.tissue;
    assert!(sim.counters.i_to_h + sim.counters.h_to_i > 0 && sim.counters.divisions > 0);
    assert!(
        t.mesh.edge_capacity() > t.mesh.n_edges(),
        "the grown tissue has dead edge slots"
    );
    let mut u = t.clone();
    let r = u.renumber_spatially();
    let (m, n) = (&t.mesh, &u.mesh);
    validate(n).unwrap();
    assert_eq!(n.topology_version(), m.topology_version() + 1);
    assert_ne!(n.lineage(), m.lineage());
    assert_eq!(
        (n.n_vertices(), n.n_edges(), n.n_faces(), n.n_cells()),
        (m.n_vertices(), m.n_edges(), m.n_faces(), m.n_cells())
    );
    // Dense: no dead slot is left.
    assert_eq!(n.vertex_capacity(), n.n_vertices());
    assert_eq!(n.edge_capacity(), n.n_edges());
    assert_eq!(n.face_capacity(), n.n_faces());
    let rv = |v: spheroid::mesh::VertexId| r.vertex[v.idx()].unwrap();
    let re = |e: spheroid::mesh::EdgeId| r.edge[e.idx()].unwrap();
    let rf = |f: spheroid::mesh::FaceId| r.face[f.idx()].unwrap();
    for v in m.vertices() {
        assert_eq!(n.pos(rv(v)), m.pos(v));
    }
    for e in m.edges() {
        let (a, b) = (m.edge(e), n.edge(re(e)));
        assert_eq!((b.tail, b.head), (rv(a.tail), rv(a.head)));
        assert_eq!(u.edge_tension[re(e).idx()], t.edge_tension[e.idx()]);
        assert_eq!(u.edge_birth[re(e).idx()], t.edge_birth[e.idx()]);
    }
    for f in m.faces() {
        let mapped: Vec<_> = m.face_edges(f).iter().map(|&(e, s)| (re(e), s)).collect();
        assert_eq!(n.face_edges(rf(f)), &mapped[..]);
        assert_eq!(u.face_birth[rf(f).idx()], t.face_birth[f.idx()]);
        assert_eq!(u.face_class[rf(f).idx()], t.face_class[f.idx()]);
    }
    // Cells keep their handles, faces (mapped), volumes (to the bit: the same
    // faces in the same order) and properties.
    for c in m.cells() {
        assert_eq!(r.cell[c.idx()], Some(c));
        let mapped: Vec<_> = m.cell_faces(c).iter().map(|&(f, s)| (rf(f), s)).collect();
        assert_eq!(n.cell_faces(c), &mapped[..]);
        assert_eq!(
            spheroid::geometry::cell_volume(n, c),
            spheroid::geometry::cell_volume(m, c)
        );
        assert_eq!(u.target_volume[c.idx()], t.target_volume[c.idx()]);
        assert_eq!(u.growing[c.idx()], t.growing[c.idx()]);
        assert_eq!(u.layer[c.idx()], t.layer[c.idx()]);
    }
    // The same energy and forces (other summation orders: to rounding).
    let p = EnergyParams::default();
    let (mut fa, mut fb) = (
        vec![Vec3::zeros(); m.vertex_capacity()],
        vec![Vec3::zeros(); n.vertex_capacity()],
    );
    let (mut ma, mut mb) = (Mechanics::new(), Mechanics::new());
    ma.prepare(t, &p);
    mb.prepare(&u, &p);
    let (ea, eb) = (ma.forces(t, &p, &mut fa), mb.forces(&u, &p, &mut fb));
    assert!((ea.total() - eb.total()).abs() <= 1e-12 * ea.total().abs());
    for v in m.vertices() {
        let (a, b) = (fa[v.idx()], fb[rv(v).idx()]);
        assert!(
            (a - b).norm() <= 1e-10 * (1.0 + a.norm()),
            "{v}: {a} against {b}"
        );
    }
    // Stored along the curve: neighbours in space are neighbours in memory
    // (the ends of an edge are closer in handle than before).
    let spread = |mm: &spheroid::mesh::Mesh| -> f64 {
        mm.edges()
            .map(|e| {
                let ed = mm.edge(e);
                (ed.tail.idx() as f64 - ed.head.idx() as f64).abs()
            })
            .sum::<f64>()
            / mm.n_edges() as f64
    };
    assert!(spread(n) < spread(m), "{} against {}", spread(n), spread(m));
}

/// With the fluctuations and growth off, the dynamics are deterministic: a
/// run that renumbers every 50 steps follows the one that never does, cell
/// by cell (cells keep their handles), to rounding: the sums run in other
/// orders, ≈ 1e-16 at a renumbering and ≈ 1e-11 in volume after 150 steps (later, an
/// edge's "shrinking" decided at rounding level amplifies any such
/// difference, renumbering or not).
#[test]
fn renumbering_keeps_the_dynamics() {
    let mut cfg = Config::default();
    cfg.mesh.renumber_every = 0;
    let p0 = SimParams::from_config(&cfg);
    let p1 = SimParams {
        renumber_every: 50,
        ..p0
    };
    let (mut a, _) = Simulation::begin(&cfg, spheroid::testkit::fixture50_mesh());
    let mut b = a.clone();
    let start: Vec<f64> = a
        .tissue
        .mesh
        .cells()
        .map(|c| spheroid::geometry::cell_volume(&a.tissue.mesh, c))
        .collect();
    for _ in 0..150 {
        a.step(&p0).unwrap();
        b.step(&p1).unwrap();
    }
    assert_eq!(
        (a.counters.i_to_h, a.counters.h_to_i),
        (b.counters.i_to_h, b.counters.h_to_i)
    );
    let lineage = b.tissue.mesh.lineage();
    assert_ne!(lineage, a.tissue.mesh.lineage());
    let (ma, mb) = (&a.tissue.mesh, &b.tissue.mesh);
    assert_eq!(ma.n_cells(), mb.n_cells());
    let (mut moved, mut worst) = (0.0f64, 0.0f64);
    for (k, c) in ma.cells().enumerate() {
        let (va, vb) = (
            spheroid::geometry::cell_volume(ma, c),
            spheroid::geometry::cell_volume(mb, c),
        );
        let (ca, cb) = (
            spheroid::geometry::cell_centre(ma, c),
            spheroid::geometry::cell_centre(mb, c),
        );
        moved = moved.max((va - start[k]).abs());
        worst = worst.max((va - vb).abs()).max((ca - cb).norm());
        assert!((va - vb).abs() < 1e-9, "{c}: volume {va} against {vb}");
        assert!((ca - cb).norm() < 1e-9, "{c}: centre {ca} against {cb}");
    }
    eprintln!("largest difference {worst:.2e}, largest volume change {moved:.2e}");
    assert!(moved > 1e-3, "the tissue hardly moved ({moved:.2e})");
    // The handles did change.
    assert_ne!(ma.positions(), mb.positions());
}
