//! The commands behind the subcommands.

use super::{Command, Failure, Progress};
use crate::energy::Mechanics;
use crate::io::config::{Config, InitialMesh};
use crate::io::output::RunFolder;
use crate::io::{vt3d, vtu, InputError};
use crate::mesh::{Mesh, Vec3};
use crate::run::RunState;
use crate::sim::{SimParams, Simulation};
use crate::tissue::Tissue;
use anyhow::{anyhow, Context};
use std::fmt::Write as _;
use std::path::Path;

pub fn dispatch(cmd: Command) -> Result<(), Failure> {
    match cmd {
        Command::Run {
            config,
            out,
            set,
            threads,
            quiet,
        } => run(config.as_deref(), &out, &set, threads, quiet),
        Command::Resume {
            dir,
            threads,
            quiet,
        } => resume(&dir, threads, quiet),
        Command::Init { cells, seed, out } => init(cells, seed, &out),
        Command::Forces {
            mesh,
            config,
            set,
            out,
        } => forces(&mesh, config.as_deref(), &set, &out),
        Command::Convert { input, output } => convert(&input, &output),
        Command::Analyze { dir, quiet } => analyze(&dir, quiet),
        Command::Sweep(args) => super::study::sweep(args),
        Command::Collect(args) => super::study::collect(args),
        Command::Compare(args) => super::compare::run(args),
        Command::Ensemble(args) => super::ensemble::run(args),
        Command::BenchSolver(args) => super::bench::run(args),
    }
}

/// Read a mesh by extension (`.vt3d` or `.vtu`).
pub fn read_mesh(path: &Path) -> Result<Mesh, InputError> {
    match ext(path).as_deref() {
        Some("vt3d") => vt3d::read(path),
        Some("vtu") => vtu::read(path),
        _ => Err(InputError::file(
            path,
            "unknown mesh format: the file name must end in .vt3d or .vtu",
        )),
    }
}

fn write_mesh(m: &Mesh, path: &Path) -> Result<(), Failure> {
    match ext(path).as_deref() {
        Some("vt3d") => vt3d::write(m, path)
            .with_context(|| format!("{}: cannot write", path.display()))
            .map_err(Failure::Other),
        Some("vtu") => vtu::write(m, &[], path)
            .map_err(|e| Failure::Other(anyhow!("{}: cannot write: {e}", path.display()))),
        _ => Err(Failure::input(anyhow!(
            "{}: unknown mesh format: the file name must end in .vt3d or .vtu",
            path.display()
        ))),
    }
}

fn ext(path: &Path) -> Option<String> {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
}

/// The starting tissue of a configuration.
pub fn initial_mesh(cfg: &Config) -> Result<Mesh, Failure> {
    match &cfg.mesh.initial {
        InitialMesh::Generate => crate::init::generate(cfg.mesh.cells, cfg.seed).map_err(|e| {
            Failure::other(anyhow!(
                "generating a {}-cell aggregate: {e}",
                cfg.mesh.cells
            ))
        }),
        InitialMesh::File(p) => Ok(read_mesh(p)?),
    }
}

/// Generate an aggregate; an option out of range is bad input (exit 2).
fn generate(cells: usize, seed: u64) -> Result<Mesh, Failure> {
    crate::init::generate(cells, seed).map_err(|e| {
        let msg = anyhow!("generating a {cells}-cell aggregate: {e}");
        match e {
            crate::init::InitError::Option { .. } => Failure::Input(msg),
            _ => Failure::Other(msg),
        }
    })
}

/// A run folder must be new or empty: nothing a user already has is overwritten.
fn fresh_folder(out: &Path) -> Result<(), Failure> {
    if out.exists() {
        let empty = std::fs::read_dir(out)
            .map(|mut d| d.next().is_none())
            .unwrap_or(false);
        if !out.is_dir() || !empty {
            return Err(Failure::input(anyhow!(
                "{}: already exists and is not an empty folder (choose another --out, or `spheroid resume` it)",
                out.display()
            )));
        }
    }
    std::fs::create_dir_all(out.join("snapshots"))
        .with_context(|| format!("{}: cannot create the folder", out.display()))
        .map_err(Failure::Other)
}

fn pool(threads: usize) -> Result<rayon::ThreadPool, Failure> {
    if threads == 0 {
        return Err(Failure::input(anyhow!("--threads: must be at least 1")));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(Failure::other)
}

fn run(
    config: Option<&Path>,
    out: &Path,
    set: &[String],
    threads: usize,
    quiet: bool,
) -> Result<(), Failure> {
    let cfg = Config::load(config, set)?;
    let origin = config.map_or("configuration".to_string(), |p| p.display().to_string());
    cfg.check_memory(None, None, &origin)?;
    let pool = pool(threads)?;
    let mesh = initial_mesh(&cfg)?;
    cfg.check_memory(Some(mesh.n_cells()), None, &origin)?;
    if cfg.integrator.kind == crate::io::config::IntegratorKind::Implicit {
        let (peak, _) = cfg.peak_cells(Some(mesh.n_cells()));
        let solver = cfg.integrator.linear_solver();
        super::bench::check_implicit_memory(&cfg, &mesh, solver, peak, &origin)?;
    }
    fresh_folder(out)?;
    let folder = RunFolder::new(out);
    folder
        .write("config.toml", cfg.to_toml_string().as_bytes())
        .with_context(|| format!("{}: cannot write config.toml", out.display()))
        .map_err(Failure::Other)?;
    let params = SimParams::from_config(&cfg);
    let tissue = Tissue::new(mesh, cfg.activity.gamma0);
    let mut sim = Simulation::new(tissue, cfg.seed);
    sim.start(&params);
    let mut state = RunState::new(cfg, sim);
    drive(&mut state, &folder, threads, quiet, &pool)
}

fn resume(dir: &Path, threads: usize, quiet: bool) -> Result<(), Failure> {
    if !dir.is_dir() {
        return Err(Failure::input(anyhow!(
            "{}: not a run folder (no such folder, so no checkpoint to resume)",
            dir.display()
        )));
    }
    let mut state = RunState::load(dir).map_err(|e| match e {
        crate::io::checkpoint::CheckpointError::Io { file, source }
            if source.kind() == std::io::ErrorKind::NotFound =>
        {
            Failure::input(anyhow!(
                "{}: no checkpoint: not a run folder, or the run wrote none yet",
                file.display()
            ))
        }
        e => Failure::input(e),
    })?;
    if state.status.as_deref() == Some("finished") {
        if !quiet {
            eprintln!("{}: the run has already finished", dir.display());
        }
        return Ok(());
    }
    state.status = None;
    let pool = pool(threads)?;
    let folder = RunFolder::new(dir);
    state.restore_folder(&folder).map_err(Failure::other)?;
    drive(&mut state, &folder, threads, quiet, &pool)
}

fn drive(
    state: &mut RunState,
    folder: &RunFolder,
    threads: usize,
    quiet: bool,
    pool: &rayon::ThreadPool,
) -> Result<(), Failure> {
    state.sim.set_parallel(threads > 1);
    inject_fault_from_env(state)?;
    let target = state.config.run.target_cells as u64;
    let t_max = state.config.run.t_max;
    let mut bar = Progress::new(target, "cells", quiet);
    let mut tick = 0u32;
    let res = pool.install(|| {
        state.execute(folder, |s| {
            tick = tick.wrapping_add(1);
            if tick % 256 == 0 {
                let t = &s.sim.tissue;
                let msg = format!("t = {:.2}, {} divisions", t.time, s.sim.counters.divisions);
                // Progress by cells, or by time when the time limit is the nearer stop.
                if t_max < 1e8 {
                    bar.update((1000.0 * t.time / t_max) as u64, 1000, &msg);
                } else {
                    bar.update(t.mesh.n_cells() as u64, target, &msg);
                }
            }
        })
    });
    match res {
        Ok(()) => {
            bar.finish(&format!(
                "finished: {} cells at t = {:.3} in {:.1} s",
                state.sim.tissue.mesh.n_cells(),
                state.sim.tissue.time,
                state.wall_seconds
            ));
            Ok(())
        }
        Err(e) => {
            bar.finish("stopped");
            Err(Failure::other(e))
        }
    }
}

/// Test hook: `SPHEROID_INJECT_FAULT=KIND@STEP` (KIND: nonfinite, inverted,
/// vanishing, exploding) damages the state at that step.
fn inject_fault_from_env(state: &mut RunState) -> Result<(), Failure> {
    let Ok(spec) = std::env::var("SPHEROID_INJECT_FAULT") else {
        return Ok(());
    };
    let bad = |msg: String| Failure::input(anyhow!("SPHEROID_INJECT_FAULT: '{spec}': {msg}"));
    let (kind, step) = spec
        .split_once('@')
        .ok_or_else(|| bad("expected KIND@STEP".into()))?;
    let kind: crate::sim::Fault = kind.parse().map_err(bad)?;
    let step: u64 = step.parse().map_err(|e| bad(format!("{e}")))?;
    state.sim.inject_fault(kind, step);
    Ok(())
}

fn init(cells: usize, seed: u64, out: &Path) -> Result<(), Failure> {
    if cells == 0 {
        return Err(Failure::input(anyhow!("--cells: must be at least 1")));
    }
    let need = crate::io::config::MEMORY_BASE_BYTES
        .saturating_add((cells as u64).saturating_mul(crate::io::config::MEMORY_BYTES_PER_CELL));
    if let Some(avail) = crate::io::config::machine_memory().filter(|&a| need > a) {
        return Err(Failure::input(anyhow!(
            "--cells: {cells} cells need about {:.1} GB, more than the {:.1} GB this machine has available",
            need as f64 / 1e9,
            avail as f64 / 1e9
        )));
    }
    let m = generate(cells, seed)?;
    write_mesh(&m, out)?;
    eprintln!(
        "{}: {} cells, {} vertices, {} edges, {} faces",
        out.display(),
        m.n_cells(),
        m.n_vertices(),
        m.n_edges(),
        m.n_faces()
    );
    Ok(())
}

fn forces(mesh: &Path, config: Option<&Path>, set: &[String], out: &Path) -> Result<(), Failure> {
    let cfg = Config::load(config, set)?;
    let m = read_mesh(mesh)?;
    let params = SimParams::from_config(&cfg);
    let t = Tissue::new(m, cfg.activity.gamma0);
    let mut mech = Mechanics::new();
    mech.prepare(&t, &params.energy);
    let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
    let e = mech.forces(&t, &params.energy, &mut f);
    let mut s = String::from("vertex,fx,fy,fz\n");
    for (i, v) in t.mesh.vertices().enumerate() {
        let x = f[v.idx()];
        let _ = writeln!(s, "{i},{:e},{:e},{:e}", x.x, x.y, x.z);
    }
    crate::io::write_atomic(out, s.as_bytes())
        .with_context(|| format!("{}: cannot write", out.display()))
        .map_err(Failure::Other)?;
    println!(
        "{}",
        serde_json::json!({"area": e.area, "volume": e.volume, "line": e.line, "total": e.total()})
    );
    Ok(())
}

fn convert(input: &Path, output: &Path) -> Result<(), Failure> {
    let m = read_mesh(input)?;
    write_mesh(&m, output)
}

fn analyze(dir: &Path, quiet: bool) -> Result<(), Failure> {
    crate::run::analyze_folder(dir, quiet)
}
