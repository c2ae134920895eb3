//! The built-in default with growth and fluctuations off is a mechanical
//! relaxation, run here through the full run loop (rearrangement sweep on).
//!
//! What holds for explicit Euler at `dt = 1e-3`, and is checked:
//! - `W` falls at every step in which no transition happens and every edge
//!   is at least `ℓ_th` long (the smooth regime; `src/integrate/explicit.rs`
//!   checks the same without the sweep until an edge reaches `ℓ_new`).
//! - Below `ℓ_th` the line energy is near its kink at zero length (the
//!   transverse stiffness of an edge is `γ/L`, 1000 for a new edge of length
//!   `ℓ_new`, so `dt·γ/L ≈ 1`): an edge the sweep may not transform yet
//!   (younger than `min_age`, growing again, or forbidden by a topological
//!   rule) can overshoot, and `W` can rise by a little. Such rises stay below
//!   `5 ℓ_th`, and `W` falls over every window of 100 steps.
//! - A transition moves no vertex far, but it changes the vertex count of
//!   the faces around it, hence their centres (vertex means) and fan
//!   triangles: cell volumes can jump by ~0.01 and `κ_V (V − V0)²` with them.
//!   A transition that leaves the layers alone raises `W` by less than 0.1 %.
//!   One that changes them (it removes or makes a surface cell's exterior
//!   face) re-classes faces (`Γ_LNI` against 1): a jump of the model itself,
//!   counted but not bounded.
use spheroid::io::config::Config;
use spheroid::sim::{SimParams, Simulation};
use spheroid::tissue::Tissue;

fn shortest_edge(sim: &Simulation) -> f64 {
    let m = &sim.tissue.mesh;
    m.edges()
        .map(|e| m.edge_length(e))
        .fold(f64::INFINITY, f64::min)
}

fn relax_and_check(mesh: spheroid::mesh::Mesh, what: &str) {
    let cfg = Config::default()
        .with_overrides(&["proliferation.k0=0".into(), "activity.sigma=0".into()])
        .unwrap();
    let p = SimParams::from_config(&cfg);
    assert_eq!(p.dt, 1e-3);
    let mut sim = Simulation::new(Tissue::new(mesh, cfg.activity.gamma0), cfg.seed);
    sim.start(&p);
    let w0 = sim.energy(&p).total();
    let mut w = w0;
    let mut window_start = w0;
    let mut relayer_jumps = 0.0;
    let (mut smooth, mut short, mut events, mut relayered) = (0, 0, 0, 0);
    let (mut short_rises, mut largest_short_rise, mut largest_event_rise) = (0, 0.0f64, 0.0f64);
    for step in 0..3000 {
        let before = sim.counters.i_to_h + sim.counters.h_to_i;
        let lmin = shortest_edge(&sim);
        let layers = sim.tissue.layer.clone();
        sim.step(&p).unwrap();
        let after = sim.energy(&p).total();
        let rise = after - w;
        if sim.counters.i_to_h + sim.counters.h_to_i != before {
            if sim.tissue.layer == layers {
                assert!(
                    rise < 1e-3 * w,
                    "{what}, step {step}: a transition raised W from {w} by {rise}"
                );
                largest_event_rise = largest_event_rise.max(rise);
                events += 1;
            } else {
                // The window check below leaves this jump out.
                relayer_jumps += rise;
                relayered += 1;
            }
        } else if lmin >= p.rearrangement.l_th {
            assert!(
                rise < 0.0,
                "{what}, step {step} (no transition, shortest edge {lmin:.2e} ≥ ℓ_th): \
                 W rose from {w} to {after}"
            );
            smooth += 1;
        } else {
            assert!(
                rise < 5.0 * p.rearrangement.l_th,
                "{what}, step {step} (shortest edge {lmin:.2e}): W rose by {rise}"
            );
            short_rises += usize::from(rise >= 0.0);
            largest_short_rise = largest_short_rise.max(rise);
            short += 1;
        }
        w = after;
        if step % 100 == 99 {
            let w_net = w - relayer_jumps;
            assert!(
                w_net < window_start,
                "{what}: W (less re-layering jumps) rose over steps {}..={step}: \
                 {window_start} -> {w_net}",
                step - 99
            );
            window_start = w_net;
        }
    }
    spheroid::mesh::validate(&sim.tissue.mesh).unwrap();
    assert_eq!(sim.counters.divisions, 0);
    eprintln!(
        "{what}: W {w0:.4} -> {w:.4} in 3000 steps: {smooth} smooth (W fell at each); \
         {short} with an edge < ℓ_th ({short_rises} rises, largest {largest_short_rise:.2e}); \
         {events} with transitions (largest rise {largest_event_rise:.2e}); {relayered} \
         with transitions that changed the layers (net jump {relayer_jumps:.3}); I→H {}, H→I {}, rejected {}",
        sim.counters.i_to_h, sim.counters.h_to_i, sim.counters.rejected_transitions
    );
    assert!(
        events + relayered > 0,
        "{what}: no rearrangement in 3 τ; the test would not see the sweep"
    );
    assert!(w < w0);
}

#[test]
fn energy_falls_with_rearrangements_on_the_fixture_aggregate() {
    relax_and_check(spheroid::testkit::fixture50_mesh(), "fixture50");
}

#[test]
fn energy_falls_with_rearrangements_on_the_default_start() {
    let cfg = Config::default();
    let mesh = spheroid::init::generate(cfg.mesh.cells, cfg.seed).unwrap();
    relax_and_check(mesh, "generated default start");
}

/// A generated aggregate relaxed as a run relaxes it, then the default run's
/// first τ: every seed passes (before relaxed starts, about one generated
/// 50-cell aggregate in twenty exploded at t = 0), and the largest force
/// after relaxation is within the accepted bound.
fn first_tau_from_generated(cells: usize, seed: u64) {
    use spheroid::relax::{relax, RelaxOptions};
    let cfg = Config::default()
        .with_overrides(&[format!("seed={seed}"), format!("mesh.cells={cells}")])
        .unwrap();
    let p = SimParams::from_config(&cfg);
    let m = spheroid::init::generate(cells, seed).unwrap();
    let opts = RelaxOptions {
        max_force: cfg.mesh.relax_max_force,
        ..RelaxOptions::default()
    };
    let (m, report) = relax(m, &p, &opts).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
    assert!(
        report.max_force <= opts.accept_force,
        "seed {seed}: {report:?}"
    );
    assert!(report.max_force_before > report.max_force, "seed {seed}");
    spheroid::mesh::validate(&m).unwrap();
    let mut sim = Simulation::new(Tissue::new(m, cfg.activity.gamma0), seed);
    sim.start(&p);
    while sim.tissue.time < 1.0 {
        sim.step(&p)
            .unwrap_or_else(|e| panic!("seed {seed}, {cells} cells: {e}"));
    }
    spheroid::mesh::validate(&sim.tissue.mesh).unwrap();
}

#[test]
fn twenty_generated_starts_pass_their_first_tau() {
    for seed in 1..=20 {
        first_tau_from_generated(50, seed);
    }
}

/// The long check of the relaxed starts: 200 seeds at 50 cells and 200 at 500 cells
/// (`cargo test --release --test relaxation -- --ignored`).
#[test]
#[ignore]
fn two_hundred_generated_starts_pass_their_first_tau() {
    for seed in 1..=200 {
        first_tau_from_generated(50, seed);
    }
    for seed in 1..=200 {
        first_tau_from_generated(500, seed);
    }
}

/// Records what a relaxation reports.
#[derive(Default)]
struct Recorder {
    updates: Vec<(u64, u64, String)>,
    finished: Vec<String>,
}

impl spheroid::run::Progress for Recorder {
    fn update(&mut self, pos: u64, total: u64, msg: &str) {
        self.updates.push((pos, total, msg.to_string()));
    }
    fn finish(&mut self, msg: &str) {
        self.finished.push(msg.to_string());
    }
}

/// `relax_with` on a pool of two threads, large enough for the parallel
/// force passes (4096 faces and more), gives the serial relaxation's mesh to
/// the bit and reports its progress: the relaxation time in 10⁻³ τ, rising,
/// out of `max_time`, every 100 steps, then the time covered out of itself
/// and one `finish`.
#[test]
fn relaxing_on_two_threads_gives_the_serial_mesh_and_reports_progress() {
    let m = spheroid::init::generate(900, 3).unwrap();
    assert!(m.n_faces() >= 4096, "{} faces", m.n_faces());
    let p = SimParams::from_config(&Config::default());
    let opts = spheroid::relax::RelaxOptions {
        max_time: 0.25,
        accept_force: f64::MAX,
        ..Default::default()
    };
    let (serial, rs) = spheroid::relax::relax(m.clone(), &p, &opts).unwrap();
    let pool = spheroid::sys::thread_pool(2).unwrap();
    let mut rec = Recorder::default();
    let (par, rp) =
        pool.install(|| spheroid::relax::relax_with(m, &p, &opts, true, &mut rec).unwrap());
    assert_eq!(rs, rp);
    assert!(rs.steps >= 200, "{} steps", rs.steps);
    assert_eq!(serial.n_vertices(), par.n_vertices());
    for (a, b) in serial.positions().iter().zip(par.positions()) {
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
    // Every 100 steps, and at the end the time covered out of itself.
    assert_eq!(rec.updates.len() as u64, rs.steps / 100 + 1);
    let (end, periodic) = rec.updates.split_last().unwrap();
    let covered = (rs.time * 1e3).round() as u64;
    assert_eq!((end.0, end.1), (covered, covered));
    let mut last = 0;
    for (pos, total, msg) in periodic {
        assert_eq!(*total, 250);
        assert!(last <= *pos && *pos <= 250, "{pos} after {last}");
        assert!(msg.starts_with("largest force "), "{msg}");
        last = *pos;
    }
    assert!(last > 0);
    assert_eq!(rec.finished.len(), 1, "{:?}", rec.finished);
}

/// A relaxation long enough to renumber its tissue on the way
/// (`RELAX_RENUMBER_EVERY` steps) gives a valid mesh stored along the
/// Z-order curve: the curve's order of the result is its own numbering (the
/// order is a function of the positions, so it comes out as the identity).
#[test]
fn a_relaxed_mesh_is_stored_along_the_z_order_curve() {
    let m = spheroid::init::generate(120, 5).unwrap();
    let p = SimParams::from_config(&Config::default());
    let opts = spheroid::relax::RelaxOptions {
        max_force: 1e-9,
        max_time: 2.5,
        accept_force: f64::MAX,
        ..Default::default()
    };
    let (m, rep) = spheroid::relax::relax(m, &p, &opts).unwrap();
    assert!(
        rep.steps > spheroid::relax::RELAX_RENUMBER_EVERY,
        "{} steps",
        rep.steps
    );
    spheroid::mesh::validate(&m).unwrap();
    let (vs, es, fs) = spheroid::mesh::morton_order(&m);
    assert!(vs.iter().enumerate().all(|(i, v)| v.idx() == i));
    assert!(es.iter().enumerate().all(|(i, e)| e.idx() == i));
    assert!(fs.iter().enumerate().all(|(i, f)| f.idx() == i));
}
