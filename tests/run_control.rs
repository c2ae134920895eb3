//! A run driven from the library: stopped by its caller after any step and
//! executed again, or checkpointed to bytes and restored, it gives the same
//! bits as the same run left alone.

use spheroid::io::config::Config;
use spheroid::io::output::RunFolder;
use spheroid::run::{NoProgress, RunState};
use spheroid::sim::Simulation;
use std::ops::ControlFlow;
use std::path::Path;

/// Growth, divisions, fluctuations and several checkpoints (each lays the
/// topology out afresh) in a short run.
fn config() -> Config {
    Config::default()
        .with_overrides(
            &[
                "mesh.cells=20",
                "activity.sigma=0.2",
                "proliferation.k0=0.5",
                "run.target_cells=28",
                "run.t_max=1.5",
                "run.output_every=0.25",
                "run.checkpoint_every=0.2",
            ]
            .map(String::from),
        )
        .unwrap()
}

fn fresh() -> RunState {
    let cfg = config();
    let (mesh, _) = spheroid::start::initial_mesh(&cfg, false, &mut NoProgress).unwrap();
    let (sim, _) = Simulation::begin(&cfg, mesh);
    RunState::new(cfg, sim)
}

fn folder(dir: &Path) -> RunFolder {
    std::fs::create_dir_all(dir.join("snapshots")).unwrap();
    RunFolder::new(dir)
}

/// `summary.json` without its clocks.
fn summary(s: &RunState) -> serde_json::Value {
    let mut v = s.summary();
    let o = v.as_object_mut().unwrap();
    o.remove("wall_seconds");
    o.remove("cpu_seconds");
    v
}

#[test]
fn a_run_stopped_by_its_caller_and_executed_again_is_the_run_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    let mut whole = fresh();
    assert!(whole
        .execute_until(&folder(&dir.path().join("whole")), |_| {
            ControlFlow::Continue(())
        })
        .unwrap());
    let steps = whole.sim.counters.steps;
    assert!(steps > 300, "{steps} steps");

    let parts = folder(&dir.path().join("parts"));
    let mut state = fresh();
    let mut stops = 0;
    // Stop after step 137, then 137 steps further, and so on.
    let mut until = 137;
    loop {
        let done = state
            .execute_until(&parts, |s| {
                if s.sim.counters.steps >= until {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            })
            .unwrap();
        if done {
            break;
        }
        assert_eq!(state.sim.counters.steps, until, "stopped at a step's end");
        spheroid::mesh::validate(&state.sim.tissue.mesh).unwrap();
        stops += 1;
        until += 137;
    }
    assert!(stops >= 2, "{stops} stops");
    assert_eq!(summary(&state), summary(&whole));
    assert_eq!(
        state.sim.tissue.mesh.positions(),
        whole.sim.tissue.mesh.positions()
    );
    for f in ["timeseries.csv", "sides.csv", "summary.json"] {
        let a = std::fs::read_to_string(dir.path().join("whole").join(f)).unwrap();
        let b = std::fs::read_to_string(dir.path().join("parts").join(f)).unwrap();
        if f == "summary.json" {
            let strip = |t: &str| {
                let mut v: serde_json::Value = serde_json::from_str(t).unwrap();
                v.as_object_mut().unwrap().remove("wall_seconds");
                v.as_object_mut().unwrap().remove("cpu_seconds");
                v
            };
            assert_eq!(strip(&a), strip(&b));
        } else {
            assert_eq!(a, b, "{f}");
        }
    }
}

#[test]
fn checkpoint_bytes_restore_the_state_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let mut a = fresh();
    // Into the run, past divisions and rearrangements.
    a.execute_until(&folder(dir.path()), |s| {
        if s.sim.counters.steps >= 400 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
    .unwrap();
    let bytes = a.checkpoint_bytes().unwrap();
    let mut b = RunState::from_checkpoint_bytes(&bytes, Path::new("bytes")).unwrap();
    assert_eq!(b.checkpoint_bytes().unwrap(), bytes);
    let p = a.params();
    for _ in 0..300 {
        a.sim.step(&p).unwrap();
        b.sim.step(&p).unwrap();
    }
    assert_eq!(a.sim.tissue.mesh.positions(), b.sim.tissue.mesh.positions());
    assert_eq!(a.sim.counters, b.sim.counters);
    assert_eq!(a.checkpoint_bytes().unwrap(), b.checkpoint_bytes().unwrap());

    let mut damaged = bytes.clone();
    let last = damaged.len() - 1;
    damaged[last] ^= 1;
    let e = RunState::from_checkpoint_bytes(&damaged, Path::new("held bytes")).unwrap_err();
    assert!(e.to_string().contains("held bytes"), "{e}");
    assert!(e.to_string().contains("checksum"), "{e}");
}
