//! The `spheroid` half of the side-by-side comparison with the original
//! Graph Vertex Model code (validation/gvm/README.md; not part of the test
//! suite).
//!
//! `cargo run --release --example gvm_side -- grow DIR CELLS REPLICAS GAP GAP_K0 [--set KEY=VALUE]…`
//! grows a generated aggregate to `CELLS` cells (with the configuration's
//! values and the `--set` overrides; a large `proliferation.k0` makes it
//! quick), then writes `REPLICAS` states `DIR/state_K.vt3d` `GAP` τ apart,
//! with `k0 = GAP_K0` between them,
//! each with `DIR/state_K.csv` (one row per cell in file order: `v0,growing`).
//!
//! `cargo run --release --example gvm_side -- window STATE STEPS SEED on|off OUT [--decisions LIST] [--set …]`
//! loads `STATE.vt3d` and `STATE.csv`, gives every edge the tension `γ0` and
//! the age 0 (as the original code does at load), and runs `STEPS` steps with
//! growth `on` (the state's `V0` and growing cells, `k0` from the
//! configuration) or `off` (the state's `V0`, no cell growing, `k0 = 0`);
//! with `--decisions`, the growth starts and cleavage planes of the decision
//! list `LIST` (`spheroid::io::decisions`). `OUT.csv` has one row per step:
//! the energy terms, the tissue's volume, exterior area and reduced volume `v`
//! at the start of the step, and the step's events (I→H and H→I, of those at
//! the surface, rejections by rule, divisions); `OUT_events.csv` the changes
//! of the number of faces between each pair of regions (cells by index, `X`
//! the exterior) per step; `OUT_divisions.csv` (with a list) every division
//! attempt: step, cell, attempt, the try taken (empty: postponed), daughter,
//! and why the tries before it were rejected (the step's first division
//! only: replayed).
//! `--dump-at STEP` writes `OUT_cells_STEP.csv`, every cell's vertex
//! positions at the start of that step.
//!
//! `cargo run --release --example gvm_side -- folded STATE STEPS SEED on|off OUT.csv [--set …]`
//! loads a state as `window` does and counts, after each step, the I→H
//! candidates (the trigger met), those with the exterior as one end's fourth
//! region, those our rules reject because one end's
//! fourth region is the exterior and the other's a cell that already has an
//! exterior face, and of those the ones the original code's preconditions
//! would allow (`original_allows`, its `impossible_ET` ported as a check
//! here; not the library's rule).
//!
//! `cargo run --release --example gvm_side -- planes STATE TRIES SEED OUT.csv [--set …]`
//! tries `TRIES` cleavage planes of the cube rule on every surface cell of a
//! state (each on a copy of the mesh) and counts, per cell, those accepted
//! (and of them those that leave the exterior face whole to one daughter, a
//! surface and a bulk daughter: the planes the rules before they followed
//! the original rejected) and those rejected by each rule.
use rand::SeedableRng;
use spheroid::analysis::{exterior_area, reduced_volume_of, tissue_volume};
use spheroid::biology::proliferation::{DecisionList, ListedDivision};
use spheroid::geometry::{cell_centre, tissue_centre};
use spheroid::io::config::Config;
use spheroid::mesh::{EdgeId, Mesh, Region};
use spheroid::rewrite::{
    divide, division_plane, i_to_h_allowed, near_vertex_eps, DivisionError, PlaneRule,
    TransitionError, REJECTION_RULES,
};
use spheroid::sim::{SimError, SimParams, Simulation};
use spheroid::tissue::Tissue;
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::Path;

fn overrides(args: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < args.len() {
        if args[i] == "--set" {
            out.push(args[i + 1].clone());
            i += 2;
        } else if args[i] == "--decisions" || args[i] == "--dump-at" {
            i += 2;
        } else {
            i += 1;
        }
    }
    out
}

/// Write the tissue densely renumbered, with the per-cell `V0` and growing flags.
fn write_state(t: &Tissue, prefix: &str) {
    let (m, r) = t.mesh.compact();
    spheroid::io::vt3d::write(&m, Path::new(&format!("{prefix}.vt3d"))).expect("write vt3d");
    let mut rows = vec![(0usize, 1.0f64, false); m.n_cells()];
    for c in t.mesh.cells() {
        let n = r.cell[c.idx()].expect("live cell kept").idx();
        rows[n] = (n, t.target_volume[c.idx()], t.growing[c.idx()]);
    }
    let mut s = String::from("v0,growing\n");
    for (_, v0, g) in rows {
        s.push_str(&format!("{v0:?},{}\n", g as u8));
    }
    std::fs::write(format!("{prefix}.csv"), s).expect("write csv");
}

fn grow(args: &[String]) {
    let dir = &args[0];
    let cells: usize = args[1].parse().expect("CELLS");
    let replicas: usize = args[2].parse().expect("REPLICAS");
    let gap: f64 = args[3].parse().expect("GAP");
    let gap_k0: f64 = args[4].parse().expect("GAP_K0");
    let cfg = Config::load(None, &overrides(args)).expect("config");
    std::fs::create_dir_all(dir).expect("mkdir");
    // Not relaxed (`mesh.relax` is not applied): the states of
    // validation/gvm/results were grown from the generated aggregate.
    let mesh = spheroid::init::generate(cfg.mesh.cells, cfg.seed).expect("generate");
    let (mut sim, mut p) = Simulation::begin(&cfg, mesh);
    while sim.tissue.mesh.n_cells() < cells {
        sim.step(&p).expect("step");
    }
    let per_gap = (gap / p.dt).round() as usize;
    p.proliferation.k0 = gap_k0;
    for k in 0..replicas {
        write_state(&sim.tissue, &format!("{dir}/state_{k}"));
        eprintln!(
            "state_{k}: {} cells at t = {:.3}",
            sim.tissue.mesh.n_cells(),
            sim.tissue.time
        );
        for _ in 0..per_gap {
            sim.step(&p).expect("step");
        }
    }
}

/// The value of option `--NAME VALUE` among `args`.
fn option<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    args.iter()
        .position(|a| a == name)
        .map(|i| args[i + 1].as_str())
}

/// The exterior's place in a region pair (after every cell).
const EXTERIOR: usize = usize::MAX;

/// Faces per pair of regions, by cell index ([`EXTERIOR`] for the exterior).
fn pair_counts(m: &Mesh) -> BTreeMap<(usize, usize), i64> {
    let mut out = BTreeMap::new();
    for f in m.faces() {
        let Some([(a, _), (b, _)]) = m.face_regions(f) else {
            continue;
        };
        let name = |r: Region| r.cell().map_or(EXTERIOR, |c| c.idx());
        let (a, b) = (name(a), name(b));
        *out.entry((a.min(b), a.max(b))).or_insert(0) += 1;
    }
    out
}

/// `a|b:+1 c|X:-1`: the changes of the face counts per region pair.
fn changes(
    before: &BTreeMap<(usize, usize), i64>,
    after: &BTreeMap<(usize, usize), i64>,
) -> String {
    let keys: BTreeSet<_> = before.keys().chain(after.keys()).collect();
    let mut out = Vec::new();
    for k in keys {
        let d = after.get(k).unwrap_or(&0) - before.get(k).unwrap_or(&0);
        if d != 0 {
            let q = match k.1 {
                EXTERIOR => "X".to_string(),
                q => q.to_string(),
            };
            out.push(format!("{}|{q}:{d:+}", k.0));
        }
    }
    out.join(" ")
}

/// A simulation of the state `PREFIX.vt3d` with `PREFIX.csv`'s `V0` and
/// growing flags (none growing without `growth`), every edge of age 0 and
/// tension `γ0`.
fn load_state(prefix: &str, growth: bool, seed: u64, p: &SimParams) -> Simulation {
    let mesh = spheroid::io::vt3d::read(Path::new(&format!("{prefix}.vt3d"))).expect("read vt3d");
    let mut t = Tissue::new(mesh, p.activity.gamma0);
    let csv = std::fs::read_to_string(format!("{prefix}.csv")).expect("read csv");
    for (c, line) in t
        .mesh
        .cells()
        .collect::<Vec<_>>()
        .into_iter()
        .zip(csv.lines().skip(1))
    {
        let (v0, g) = line.split_once(',').expect("v0,growing");
        t.target_volume[c.idx()] = v0.parse().expect("v0");
        t.growing[c.idx()] = growth && g == "1";
    }
    for b in t.edge_birth.iter_mut() {
        *b = 0.0;
    }
    let mut sim = Simulation::new(t, seed);
    sim.start(p);
    sim
}

/// The original code's I → H preconditions for an edge whose fourth
/// regions are the exterior (`x`) at one end and a cell `c5` at the other
/// (its `count_shared_polygons_c4c5` counts faces between two cells only, so
/// it passes; then `impossible_ET`): allowed when, for every cell `c_i`
/// around the edge, its face with the exterior and its face with `c5` share
/// no edge.
fn original_allows(m: &Mesh, e: EdgeId, c5: Region) -> bool {
    m.edge_regions(e).into_iter().all(|ci| {
        match (m.shared_face(ci, Region::Exterior), m.shared_face(ci, c5)) {
            (Some(g), Some(h)) => {
                let ge: BTreeSet<EdgeId> = m.face_edges(g).iter().map(|&(x, _)| x).collect();
                !m.face_edges(h).iter().any(|(x, _)| ge.contains(x))
            }
            _ => true,
        }
    })
}

/// `PREFIX STEPS SEED on|off OUT [overrides]`: the steps, OUT, the parameters
/// (growth off: `k0 = 0`) and the simulation loaded from it.
fn window_setup(args: &[String]) -> (usize, &String, SimParams, Simulation) {
    let prefix = &args[0];
    let steps: usize = args[1].parse().expect("STEPS");
    let seed: u64 = args[2].parse().expect("SEED");
    let growth = match args[3].as_str() {
        "on" => true,
        "off" => false,
        x => panic!("growth must be on or off, not {x}"),
    };
    let mut ov = overrides(args);
    if !growth {
        ov.push("proliferation.k0=0".into());
    }
    let cfg = Config::load(None, &ov).expect("config");
    let p = SimParams::from_config(&cfg);
    let sim = load_state(prefix, growth, seed, &p);
    (steps, &args[4], p, sim)
}

fn folded(args: &[String]) {
    let (steps, out, p, mut sim) = window_setup(args);
    let r = p.rearrangement;
    let mut f = std::fs::File::create(out).expect("create out");
    writeln!(
        f,
        "step,cells,surface_cells,candidates,exterior_end,rejected_exterior_end,original_allows,i_to_h,i_to_h_surface"
    )
    .unwrap();
    for step in 0..steps {
        let m = &sim.tissue.mesh;
        let mut before = vec![f64::NAN; m.edge_capacity()];
        for e in m.edges() {
            before[e.idx()] = m.edge_length(e);
        }
        sim.step(&p).expect("step");
        let t = &sim.tissue;
        let m = &t.mesh;
        let (mut candidates, mut exterior_end, mut rejected, mut allows) = (0, 0, 0, 0);
        for e in m.edges() {
            let len = m.edge_length(e);
            let shrinking = before.get(e.idx()).is_some_and(|&q| len < q);
            let in_triangle = m.edge_faces(e).iter().any(|&x| m.face_edges(x).len() == 3);
            if len >= r.l_th || !shrinking || t.edge_age(e) <= r.min_age || in_triangle {
                continue;
            }
            candidates += 1;
            let ring = m.edge_regions(e);
            let ed = m.edge(e);
            let fourth = |v| m.vertex_regions(v).into_iter().find(|r| !ring.contains(r));
            let ends = [fourth(ed.tail), fourth(ed.head)];
            if ends
                .iter()
                .filter(|&&r| r == Some(Region::Exterior))
                .count()
                == 1
            {
                exterior_end += 1;
            }
            if let Err(TransitionError::EndRegionsShareFace { c4, c5, .. }) = i_to_h_allowed(m, e) {
                let cell = match (c4, c5) {
                    (Region::Exterior, c) | (c, Region::Exterior) => c,
                    _ => continue,
                };
                rejected += 1;
                allows += original_allows(m, e, cell) as usize;
            }
        }
        let surface = m
            .cells()
            .filter(|&c| t.layer[c.idx()] == spheroid::tissue::Layer::SURFACE)
            .count();
        let rep = sim.last_sweep();
        writeln!(
            f,
            "{step},{},{surface},{candidates},{exterior_end},{rejected},{allows},{},{}",
            m.n_cells(),
            rep.i_to_h,
            rep.i_to_h_surface
        )
        .unwrap();
    }
}

/// Why the tries of a listed division before the one taken were rejected:
/// the step is made again from `prev` with an empty list, which stops at its
/// first division attempt, where each rejected try's plane is tried on the
/// mesh as it then is (only for the step's first division, `first`).
fn rejected_tries(
    prev: &Simulation,
    p: &SimParams,
    list: &DecisionList,
    d: &ListedDivision,
    first: bool,
) -> String {
    if !first {
        return "not the step's first division: not examined".into();
    }
    let mut probe = prev.clone();
    probe.follow(DecisionList::new("probe"));
    match probe.step(p) {
        Err(SimError::Decisions { .. }) => {}
        other => return format!("replay failed: {other:?}"),
    }
    let mut tries = list.clone();
    let ws = (0..=d.attempt)
        .map(|_| {
            tries
                .next_attempt(d.cell)
                .map(|(_, ws)| ws)
                .unwrap_or_default()
        })
        .last()
        .unwrap_or_default();
    let m = &probe.tissue.mesh;
    let centre = cell_centre(m, d.cell);
    let axis = (centre - tissue_centre(m)).normalize();
    let eps = near_vertex_eps(p.rearrangement.l_th);
    let n = d.taken.unwrap_or(ws.len());
    ws[..n]
        .iter()
        .enumerate()
        .map(|(j, w)| {
            let mut mc = m.clone();
            match divide(&mut mc, d.cell, centre, axis.cross(w).normalize(), eps) {
                Err(e) => format!("try {j}: {e}"),
                Ok(_) => format!("try {j}: accepted on replay"),
            }
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// For every surface cell of a state, `TRIES` planes of the cube rule
/// (drawn as a division draws them), each tried on a copy of the mesh:
/// how many our rules reject and why (one row per cell: `OUT.csv`).
fn planes(args: &[String]) {
    let prefix = &args[0];
    let tries: usize = args[1].parse().expect("TRIES");
    let seed: u64 = args[2].parse().expect("SEED");
    let out = &args[3];
    let cfg = Config::load(None, &overrides(args)).expect("config");
    let p = SimParams::from_config(&cfg);
    let sim = load_state(prefix, false, seed, &p);
    let m = &sim.tissue.mesh;
    let centre = tissue_centre(m);
    let eps = near_vertex_eps(p.rearrangement.l_th);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut f = std::fs::File::create(out).expect("create out");
    writeln!(
        f,
        "cell,tries,accepted,accepted_exterior_face_not_cut,near_vertex,non_simple_cut,other"
    )
    .unwrap();
    for c in m.cells().filter(|&c| m.is_surface_cell(c)) {
        let mut n = [0usize; 5];
        for _ in 0..tries {
            let (point, normal) =
                division_plane(m, c, centre, PlaneRule::Cube, &mut rng).expect("plane");
            let mut mc = m.clone();
            let k = match divide(&mut mc, c, point, normal, eps) {
                // The exterior face went whole to one daughter.
                Ok(d) if !(mc.is_surface_cell(d.parent) && mc.is_surface_cell(d.daughter)) => 1,
                Ok(_) => 0,
                Err(DivisionError::NearVertex { .. }) => 2,
                Err(DivisionError::NonSimpleCut { .. }) => 3,
                Err(_) => 4,
            };
            n[k] += 1;
        }
        writeln!(
            f,
            "{},{tries},{},{},{},{},{}",
            c.idx(),
            n[0] + n[1],
            n[1],
            n[2],
            n[3],
            n[4]
        )
        .unwrap();
    }
}

/// Every cell's vertices (`cell,x,y,z`, by cell index, each cell's in
/// lexicographic order): the geometry to compare with the original's.
fn dump_cells(m: &Mesh, path: &str) {
    let mut s = String::from("cell,x,y,z\n");
    for c in m.cells() {
        let mut ps: Vec<[f64; 3]> = m
            .cell_vertices(c)
            .into_iter()
            .map(|v| m.pos(v).into())
            .collect();
        ps.sort_by(|a, b| a.partial_cmp(b).unwrap());
        for [x, y, z] in ps {
            s.push_str(&format!("{},{x:?},{y:?},{z:?}\n", c.idx()));
        }
    }
    std::fs::write(path, s).expect("write cells");
}

fn window(args: &[String]) {
    let (steps, out, p, mut sim) = window_setup(args);
    // The list as read (each attempt's tries), to explain rejected tries.
    let listed = option(args, "--decisions").map(|file| {
        let list = spheroid::io::decisions::read(Path::new(file)).unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(2)
        });
        sim.follow(list.clone());
        list
    });
    let mut rejections = Vec::new();
    let mut f = std::fs::File::create(format!("{out}.csv")).expect("create out");
    let mut ev = std::fs::File::create(format!("{out}_events.csv")).expect("create out");
    writeln!(ev, "step,changes").unwrap();
    write!(
        f,
        "step,t,cells,line,area,volume,total,tissue_volume,exterior_area,v,i_to_h,i_to_h_surface,h_to_i,h_to_i_surface,divisions,postponed"
    )
    .unwrap();
    for r in REJECTION_RULES {
        write!(f, ",rej_{r}").unwrap();
    }
    writeln!(f).unwrap();
    let dump_at: Option<usize> =
        option(args, "--dump-at").map(|s| s.parse().expect("--dump-at STEP"));
    let mut pairs = pair_counts(&sim.tissue.mesh);
    for step in 0..steps {
        if dump_at == Some(step) {
            dump_cells(&sim.tissue.mesh, &format!("{out}_cells_{step}.csv"));
        }
        let before = sim.counters;
        let m = &sim.tissue.mesh;
        let (vol, area) = (tissue_volume(m), exterior_area(m));
        let prev = listed.as_ref().map(|_| sim.clone());
        let done = sim.decisions().map_or(0, |l| l.divisions().len());
        if let Err(e) = sim.step(&p) {
            eprintln!("{out}: stopped at step {step}: {e}");
            break;
        }
        if let (Some(prev), Some(list)) = (prev, &listed) {
            let new = &sim.decisions().unwrap().divisions()[done..];
            for (k, d) in new.iter().enumerate() {
                if d.taken != Some(0) {
                    rejections.push((*d, rejected_tries(&prev, &p, list, d, k == 0)));
                }
            }
        }
        let e = sim.last_energy().expect("energy");
        let r = sim.last_sweep();
        write!(
            f,
            "{step},{:.6},{},{:?},{:?},{:?},{:?},{vol:?},{area:?},{:?},{},{},{},{},{},{}",
            sim.tissue.time,
            sim.tissue.mesh.n_cells(),
            e.line,
            e.area,
            e.volume,
            e.total(),
            reduced_volume_of(vol, area),
            r.i_to_h,
            r.i_to_h_surface,
            r.h_to_i,
            r.h_to_i_surface,
            sim.counters.divisions - before.divisions,
            sim.counters.postponed_divisions - before.postponed_divisions,
        )
        .unwrap();
        for n in r.rejected_by {
            write!(f, ",{n}").unwrap();
        }
        writeln!(f).unwrap();
        let now = pair_counts(&sim.tissue.mesh);
        let ch = changes(&pairs, &now);
        if !ch.is_empty() {
            writeln!(ev, "{step},{ch}").unwrap();
        }
        pairs = now;
    }
    if let Some(list) = sim.decisions() {
        let mut d = String::from("step,cell,attempt,try,daughter,rejected\n");
        for x in list.divisions() {
            let opt = |o: Option<usize>| o.map_or(String::new(), |k| k.to_string());
            let why = rejections
                .iter()
                .find(|(r, _)| r == x)
                .map_or("", |(_, w)| w.as_str());
            d.push_str(&format!(
                "{},{},{},{},{},\"{}\"\n",
                x.step,
                x.cell.idx(),
                x.attempt,
                opt(x.taken),
                opt(x.daughter.map(|c| c.idx())),
                why.replace('"', "'")
            ));
        }
        std::fs::write(format!("{out}_divisions.csv"), d).expect("write divisions");
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("grow") => grow(&args[1..]),
        Some("window") => window(&args[1..]),
        Some("folded") => folded(&args[1..]),
        Some("planes") => planes(&args[1..]),
        _ => {
            eprintln!("usage: gvm_side grow DIR CELLS REPLICAS GAP GAP_K0 [--set K=V]… | window STATE STEPS SEED on|off OUT [--decisions LIST] [--dump-at STEP] [--set K=V]… | folded STATE STEPS SEED on|off OUT.csv [--set K=V]… | planes STATE TRIES SEED OUT.csv [--set K=V]…");
            std::process::exit(2);
        }
    }
}
