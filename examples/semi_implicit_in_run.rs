//! The semi-implicit default against explicit Euler inside the run loop
//! (`Simulation::step`: the step with its growth, tensions, rearrangements
//! and divisions, topology changes included), from a run folder's
//! checkpoint: `cargo run --release --example semi_implicit_in_run --
//! RUN_FOLDER STEPS [implicit-needles]`. Each integrator first takes STEPS steps to warm up
//! (the error controller finds its step), then STEPS measured steps, in the
//! thread's CPU time, single-threaded; the measured steps are taken in
//! [`ROUNDS`] rounds with the integrators in turn, so that a shared machine
//! whose speed drifts during the measurement slows them alike. Prints per integrator the CPU per
//! step, the mean dt, the CPU per unit of simulated time, and for the
//! semi-implicit one its per-step parts (the stepper's timers: forces, the
//! rebuilds after a change of topology or clusters, the assembly, `D'⁻¹`
//! and `S`, symbolic analysis and numeric factorization of `S`, the solves,
//! the second evaluation and checks) and counters, with the steps whose
//! topology changed and the transitions made. The
//! semi-implicit step solves `S` as the folder's configuration says
//! (`integrator.s_solver`; `S_SOLVER=cg|cholesky` overrides it).
//! `implicit-needles` adds the semi-implicit step with
//! `integrator.allow_needle_flips = true`.

fn thread_cpu() -> f64 {
    spheroid::sys::thread_cpu_seconds().expect("the thread's CPU time")
}

/// The measured steps are taken in this many rounds, the integrators in turn.
const ROUNDS: usize = 8;

/// One integrator's run from the checkpoint, with its counters at the start
/// of the measurement and its measured CPU.
struct Case {
    kind: &'static str,
    st: spheroid::run::RunState,
    p: spheroid::sim::SimParams,
    s0: spheroid::integrate::semi_implicit::Stats,
    t0: f64,
    n0: u64,
    cpu: f64,
    changes: usize,
}

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let dir = std::path::Path::new(a.first().expect("RUN_FOLDER"));
    let steps: usize = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(500);
    println!("integrator,cells,steps,cpu_ms_per_step,mean_dt,cpu_s_per_tau,forces_ms,topology_ms,assembly_ms,precond_ms,symbolic_ms,numeric_ms,solve_ms,checks_ms,cg_per_solve,rejected_error,rejected_failure,analyses,layouts,topology_changes,transitions");
    let mut kinds = vec!["explicit", "implicit"];
    if a.get(2).map(String::as_str) == Some("implicit-needles") {
        kinds.push("implicit-needles");
    }
    let mut cases: Vec<Case> = kinds
        .into_iter()
        .map(|kind| {
            let mut st = spheroid::run::RunState::load(dir).expect("run folder");
            st.config.integrator.kind = match kind {
                "explicit" => spheroid::io::config::IntegratorKind::Explicit,
                _ => spheroid::io::config::IntegratorKind::Implicit,
            };
            st.config.integrator.allow_needle_flips = kind == "implicit-needles";
            if let Ok(s) = std::env::var("S_SOLVER") {
                st.config.integrator.s_solver = match s.as_str() {
                    "cg" => spheroid::integrate::semi_implicit::SSolver::Cg,
                    "cholesky" => spheroid::integrate::semi_implicit::SSolver::Cholesky,
                    _ => panic!("S_SOLVER: cg or cholesky, got {s}"),
                };
            }
            let p = st.params();
            for _ in 0..steps {
                st.sim.step(&p).expect("step");
            }
            Case {
                kind,
                s0: st.sim.semi_implicit_stats().unwrap_or_default(),
                t0: st.sim.tissue.time,
                n0: st.sim.counters.i_to_h + st.sim.counters.h_to_i,
                cpu: 0.0,
                changes: 0,
                st,
                p,
            }
        })
        .collect();
    for r in 0..ROUNDS {
        let n = steps * (r + 1) / ROUNDS - steps * r / ROUNDS;
        for c in &mut cases {
            let c0 = thread_cpu();
            for _ in 0..n {
                let v = c.st.sim.tissue.mesh.topology_version();
                c.st.sim.step(&c.p).expect("step");
                c.changes += usize::from(c.st.sim.tissue.mesh.topology_version() != v);
            }
            c.cpu += thread_cpu() - c0;
        }
    }
    for c in &cases {
        let (st, s0, cpu) = (&c.st, &c.s0, c.cpu);
        let tau = st.sim.tissue.time - c.t0;
        let s = st.sim.semi_implicit_stats().unwrap_or_default();
        let per = |x: f64, x0: f64| 1e3 * (x - x0) / steps as f64;
        println!(
            "{},{},{steps},{:.3},{:.3e},{:.2},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.1},{},{},{},{},{},{}",
            c.kind,
            st.sim.tissue.mesh.n_cells(),
            1e3 * cpu / steps as f64,
            tau / steps as f64,
            cpu / tau,
            per(s.forces_s, s0.forces_s),
            per(s.topology_s, s0.topology_s),
            per(s.assembly_s, s0.assembly_s),
            per(s.precond_s, s0.precond_s),
            per(s.symbolic_s, s0.symbolic_s),
            per(s.factor_s, s0.factor_s),
            per(s.solve_s, s0.solve_s),
            per(s.checks_s, s0.checks_s),
            (s.cg_iterations - s0.cg_iterations) as f64 / (s.solves - s0.solves).max(1) as f64,
            s.rejected_error - s0.rejected_error,
            s.rejected_failure - s0.rejected_failure,
            s.analyses - s0.analyses,
            s.layouts - s0.layouts,
            c.changes,
            st.sim.counters.i_to_h + st.sim.counters.h_to_i - c.n0,
        );
    }
}
