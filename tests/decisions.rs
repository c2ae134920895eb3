//! The decision list of the side-by-side with the original code
//! (`spheroid::biology::proliferation::DecisionList`, read by
//! `spheroid::io::decisions`): a simulation that follows one takes its growth
//! starts and cleavage-plane vectors and nothing else, the same list gives the
//! same trajectory, and a malformed list is refused with its file and line.

use rand::{RngExt, SeedableRng};
use spheroid::biology::proliferation::DecisionList;
use spheroid::geometry::{cell_centre, tissue_centre};
use spheroid::io::config::Config;
use spheroid::io::decisions;
use spheroid::mesh::{validate, CellId, Mesh, Vec3};
use spheroid::rewrite::{
    divide, divide_listed, divide_random, DivisionError, PlaneRule, DEFAULT_EPS,
};
use spheroid::sim::{SimError, SimParams, Simulation};
use spheroid::testkit::fixture50 as tissue;
use spheroid::tissue::Layer;
use std::path::Path;

/// `k0` so large that the generator would start every living cell in the
/// first step, and a fast growth, so that a started cell divides within a
/// few hundred steps.
fn params() -> SimParams {
    let sets = ["proliferation.k0=1e6", "proliferation.growth_rate=10"];
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    SimParams::from_config(&Config::load(None, &sets).expect("config"))
}

fn simulation(p: &SimParams, list: DecisionList) -> Simulation {
    let mut sim = Simulation::new(tissue(), 1);
    sim.start(p);
    sim.follow(list);
    sim
}

fn bits(m: &Mesh) -> Vec<u64> {
    m.vertices()
        .flat_map(|v| {
            let p = m.pos(v);
            [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]
        })
        .collect()
}

/// Two surface cells and a bulk (necrotic at λ = 1) one of the fixture.
fn cells() -> (CellId, CellId, CellId) {
    let t = tissue();
    let mut surface = t
        .mesh
        .cells()
        .filter(|&c| t.layer[c.idx()] == Layer::SURFACE);
    let bulk = t.mesh.cells().find(|&c| t.layer[c.idx()] != Layer::SURFACE);
    (
        surface.next().unwrap(),
        surface.nth(10).unwrap(),
        bulk.expect("a bulk cell"),
    )
}

/// A list in the file format: `a` starts in step 0, `b` in step 30, the
/// necrotic `n` in step 5 (passed over); each of `a` and `b` has three tries
/// for its first division attempt, `a`'s first vector being `wa`.
fn list_text(wa: [f64; 3]) -> String {
    let (a, b, n) = cells();
    let (a, b, n) = (a.idx(), b.idx(), n.idx());
    format!(
        "# a hand-made list\n\
         grow 0 {a}\n\
         grow 30 {b}   # a comment\n\
         grow 5 {n}\n\
         plane {a} 0 {} {} {}\n\
         plane {b} 0 0.3 -0.8 0.1\n\
         plane {a} 0 0.5 0.5 -0.5\n\
         plane {b} 0 -0.2 0.4 0.9\n\
         \n\
         plane {a} 0 0.1 0.9 0.3\n\
         plane {b} 0 0.7 0.1 -0.6\n",
        wa[0], wa[1], wa[2]
    )
}

fn parse(text: &str) -> DecisionList {
    decisions::parse(text, Path::new("list.txt")).expect("a valid list")
}

/// Run `sim` until both listed cells have divided, checking each step that
/// only the listed cells grow, each from its listed step; returns the
/// vertex positions after every step.
fn follow_to_two_divisions(p: &SimParams, sim: &mut Simulation) -> Vec<Vec<u64>> {
    let (a, b, n) = cells();
    let mut trajectory = Vec::new();
    for step in 0..3000u64 {
        sim.step(p).expect("step");
        trajectory.push(bits(&sim.tissue.mesh));
        let divided = |c: CellId| {
            sim.decisions()
                .unwrap()
                .divisions()
                .iter()
                .any(|d| d.cell == c && d.taken.is_some())
        };
        let t = &sim.tissue;
        for c in t.mesh.cells() {
            let listed = (c == a && !divided(a)) || (c == b && step >= 30 && !divided(b));
            assert_eq!(t.growing[c.idx()], listed, "{c} after step {step}");
        }
        assert!(!t.growing[n.idx()], "the necrotic {n} started to grow");
        if divided(a) && divided(b) {
            validate(&t.mesh).expect("valid after the divisions");
            return trajectory;
        }
    }
    panic!("the listed cells did not divide");
}

#[test]
fn the_same_list_gives_the_same_trajectory() {
    let p = params();
    let (a, b, _) = cells();
    let text = list_text([0.2, -0.6, 0.7]);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("list.txt");
    std::fs::write(&file, &text).unwrap();
    let mut first = simulation(&p, decisions::read(&file).expect("read"));
    let mut again = simulation(&p, decisions::read(&file).expect("read"));
    let one = follow_to_two_divisions(&p, &mut first);
    let two = follow_to_two_divisions(&p, &mut again);
    assert!(one == two, "the same list gave another trajectory");
    let log = first.decisions().unwrap().divisions().to_vec();
    assert_eq!(log, again.decisions().unwrap().divisions());
    // Each listed cell divided once, by one of its tries, and its daughter
    // took the next handle.
    let n0 = tissue().mesh.n_cells();
    assert_eq!(log.len(), 2, "{log:?}");
    for (k, d) in log.iter().enumerate() {
        assert!([a, b].contains(&d.cell));
        assert_eq!(d.attempt, 0);
        assert!(d.taken.is_some_and(|i| i < 3), "{d:?}");
        assert_eq!(d.daughter, Some(CellId::from_idx(n0 + k)));
    }

    // Another vector for `a`'s first try: the same trajectory up to the
    // step of `a`'s division, another one from then on.
    let mut other = simulation(&p, parse(&list_text([-0.9, 0.1, 0.4])));
    let three = follow_to_two_divisions(&p, &mut other);
    let at = log.iter().find(|d| d.cell == a).unwrap().step as usize;
    assert!(one[..at] == three[..at], "changed before a's division");
    assert!(one[at] != three[at], "a's listed vector was not used");
}

/// A listed vector means what the cube rule's draw means: dividing by the
/// vectors the generator would draw gives the very division
/// `divide_random` makes with that generator, through the same try.
#[test]
fn a_listed_vector_gives_the_cube_rules_plane() {
    let mut checked = 0;
    for seed in 0..12u64 {
        let m0 = tissue().mesh;
        let c = m0.cells().nth(seed as usize * 4).unwrap();
        let centre = tissue_centre(&m0);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut draws = rng.clone();
        let ws: Vec<Vec3> = (0..20)
            .map(|_| {
                Vec3::new(
                    draws.random_range(-1.0..1.0),
                    draws.random_range(-1.0..1.0),
                    draws.random_range(-1.0..1.0),
                )
            })
            .collect();
        let mut random = m0.clone();
        let mut listed = m0.clone();
        let r = divide_random(
            &mut random,
            c,
            centre,
            PlaneRule::Cube,
            &mut rng,
            20,
            DEFAULT_EPS,
        );
        let l = divide_listed(&mut listed, c, centre, &ws, DEFAULT_EPS);
        match (r, l) {
            (Ok(r), Ok((l, k))) => {
                assert_eq!(r, l, "cell {c}");
                assert!(bits(&random) == bits(&listed));
                // The generator drew three numbers per try.
                let mut after = rand_pcg::Pcg64::seed_from_u64(seed);
                for _ in 0..3 * (k + 1) {
                    after.random_range(-1.0..1.0);
                }
                assert_eq!(
                    rng.random::<u64>(),
                    after.random::<u64>(),
                    "cell {c}: try {k}"
                );
                checked += 1;
            }
            (r, l) => panic!("cell {c}: {r:?} against {l:?}"),
        }
    }
    assert_eq!(checked, 12);
}

/// A rejected try is passed over for the next one, and an attempt whose
/// tries are all rejected fails with them counted: a vector `w` along a
/// vertex's offset from the cell's centre gives a plane through that vertex
/// (within `ε`: rejected).
#[test]
fn a_rejected_try_is_passed_over() {
    for k in 0..12 {
        let m0 = tissue().mesh;
        let c = m0.cells().nth(k * 4).unwrap();
        let centre = tissue_centre(&m0);
        let point = cell_centre(&m0, c);
        let vs = m0.cell_vertices(c);
        let through = |v| m0.pos(v) - point;
        let w = Vec3::new(0.3, -0.7, 0.2 + 0.1 * k as f64);
        let mut listed = m0.clone();
        let (d, taken) = divide_listed(&mut listed, c, centre, &[through(vs[0]), w], DEFAULT_EPS)
            .expect("the second try");
        assert_eq!(taken, 1, "cell {c}");
        let n = (point - centre).normalize().cross(&w).normalize();
        let mut direct = m0.clone();
        assert_eq!(d, divide(&mut direct, c, point, n, DEFAULT_EPS).unwrap());
        assert!(bits(&listed) == bits(&direct));
        let mut none = m0.clone();
        match divide_listed(
            &mut none,
            c,
            centre,
            &[through(vs[0]), through(vs[1])],
            DEFAULT_EPS,
        ) {
            Err(DivisionError::NoValidPlane { tries: 2, last, .. }) => assert!(
                matches!(last.as_deref(), Some(DivisionError::NearVertex { .. })),
                "{last:?}"
            ),
            r => panic!("cell {c}: {r:?}"),
        }
        assert!(
            bits(&none) == bits(&m0),
            "a refused division changed the mesh"
        );
    }
}

/// A division attempt the list has no vector for stops the run with an
/// error naming the list and the cell.
#[test]
fn a_missing_plane_stops_the_run() {
    let p = params();
    let (a, _, _) = cells();
    let mut sim = simulation(&p, parse(&format!("grow 0 {}\n", a.idx())));
    for _ in 0..3000 {
        match sim.step(&p) {
            Ok(()) => continue,
            Err(e @ SimError::Decisions { .. }) => {
                let msg = e.to_string();
                assert!(
                    msg.contains("list.txt") && msg.contains(&a.to_string()),
                    "{msg}"
                );
                assert_eq!(e.cause(), "decision list");
                return;
            }
            Err(e) => panic!("{e}"),
        }
    }
    panic!("the cell never tried to divide");
}

#[test]
fn a_malformed_list_is_refused_with_its_file_and_line() {
    let cases = [
        ("grow 1 2\nsplit 3 4\n", 2, "expected 'grow STEP CELL'"),
        ("grow 1\n", 1, "wrong number of fields"),
        ("plane 1 0 0.1 0.2\n", 1, "wrong number of fields"),
        ("grow -1 2\n", 1, "step '-1' is not a non-negative integer"),
        ("grow 1 c2\n", 1, "cell 'c2' is not a non-negative integer"),
        ("plane 1 x 0.1 0.2 0.3\n", 1, "attempt 'x'"),
        ("plane 1 0 0.1 nan 0.3\n", 1, "'nan' is not a finite number"),
        (
            "plane 1 0 0.1 0.2 zero\n",
            1,
            "'zero' is not a finite number",
        ),
        (
            "# ok\ngrow 3 4\n\ngrow 3 4\n",
            4,
            "repeats the growth start of line 2",
        ),
    ];
    for (text, line, what) in cases {
        let e = decisions::parse(text, Path::new("lists/w.txt"))
            .expect_err(text)
            .to_string();
        assert!(
            e.starts_with(&format!("lists/w.txt: line {line}: ")) && e.contains(what),
            "{text:?}: {e}"
        );
    }
    let e = decisions::read(Path::new("no/such/list.txt")).unwrap_err();
    assert!(e.to_string().contains("no/such/list.txt"), "{e}");
}
