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
//! `cargo run --release --example gvm_side -- window STATE STEPS SEED on|off OUT.csv [--set …]`
//! loads `STATE.vt3d` and `STATE.csv`, gives every edge the tension `γ0` and
//! the age 0 (as the original code does at load), and runs `STEPS` steps with
//! growth `on` (the state's `V0` and growing cells, `k0` from the
//! configuration) or `off` (the state's `V0`, no cell growing, `k0 = 0`).
//! `OUT.csv` has one row per step: the energy terms at the start of the step
//! and the step's events (I→H and H→I, of those at the surface, rejections
//! by rule, divisions).
use spheroid::io::config::Config;
use spheroid::rewrite::REJECTION_RULES;
use spheroid::sim::{SimParams, Simulation};
use spheroid::tissue::Tissue;
use std::io::Write;
use std::path::Path;

fn overrides(args: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < args.len() {
        if args[i] == "--set" {
            out.push(args[i + 1].clone());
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

fn window(args: &[String]) {
    let prefix = &args[0];
    let steps: usize = args[1].parse().expect("STEPS");
    let seed: u64 = args[2].parse().expect("SEED");
    let growth = match args[3].as_str() {
        "on" => true,
        "off" => false,
        x => panic!("growth must be on or off, not {x}"),
    };
    let out = &args[4];
    let mut ov = overrides(args);
    if !growth {
        ov.push("proliferation.k0=0".into());
    }
    let cfg = Config::load(None, &ov).expect("config");
    let p = SimParams::from_config(&cfg);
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
    sim.start(&p);
    let mut f = std::fs::File::create(out).expect("create out");
    write!(
        f,
        "step,t,cells,line,area,volume,total,i_to_h,i_to_h_surface,h_to_i,h_to_i_surface,divisions,postponed"
    )
    .unwrap();
    for r in REJECTION_RULES {
        write!(f, ",rej_{r}").unwrap();
    }
    writeln!(f).unwrap();
    for step in 0..steps {
        let before = sim.counters;
        sim.step(&p).expect("step");
        let e = sim.last_energy().expect("energy");
        let r = sim.last_sweep();
        write!(
            f,
            "{step},{:.6},{},{:?},{:?},{:?},{:?},{},{},{},{},{},{}",
            sim.tissue.time,
            sim.tissue.mesh.n_cells(),
            e.line,
            e.area,
            e.volume,
            e.total(),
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
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("grow") => grow(&args[1..]),
        Some("window") => window(&args[1..]),
        _ => {
            eprintln!("usage: gvm_side grow DIR CELLS REPLICAS GAP GAP_K0 [--set K=V]… | window STATE STEPS SEED on|off OUT.csv [--set K=V]…");
            std::process::exit(2);
        }
    }
}
