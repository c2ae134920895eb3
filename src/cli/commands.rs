//! The commands behind the subcommands.

use super::start::{initial_mesh_with_report, relax_mesh, write_start, RelaxHow};
use super::{Command, Failure, Progress};
use anyhow::{anyhow, Context};
use spheroid::energy::Mechanics;
use spheroid::io::config::Config;
use spheroid::io::lock::{LockError, RunLock, LOCK_FILE};
use spheroid::io::output::RunFolder;
use spheroid::io::{read_mesh, vt3d, vtu, MeshFormat};
use spheroid::mesh::{Mesh, Vec3};
use spheroid::run::{RunState, RunStatus};
use spheroid::sim::{SimParams, Simulation};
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
        Command::Init {
            cells,
            seed,
            out,
            no_relax,
            max_force,
            threads,
            quiet,
        } => init(cells, seed, &out, !no_relax, max_force, threads, quiet),
        Command::Relax {
            mesh,
            config,
            set,
            out,
            max_force,
            threads,
            quiet,
        } => relax(
            &mesh,
            config.as_deref(),
            &set,
            &out,
            max_force,
            threads,
            quiet,
        ),
        Command::Forces {
            mesh,
            config,
            set,
            out,
        } => forces(&mesh, config.as_deref(), &set, &out),
        Command::Convert { input, output } => convert(&input, &output),
        Command::Analyze { dir, quiet } => analyze(&dir, quiet),
        Command::Movie(args) => movie(&args),
        Command::Sweep(args) => super::study::sweep(args),
        Command::Collect(args) => super::study::collect(args),
        Command::Compare(args) => super::compare::run(args),
        Command::Ensemble(args) => super::ensemble::run(args),
        Command::BenchSolver(args) => super::bench::run(args),
    }
}

fn write_mesh(m: &Mesh, path: &Path, format: MeshFormat) -> Result<(), Failure> {
    match format {
        MeshFormat::Vt3d => vt3d::write(m, path)
            .with_context(|| format!("{}: cannot write", path.display()))
            .map_err(Failure::Other),
        MeshFormat::Vtu => vtu::write(m, &[], path)
            .map_err(|e| Failure::Other(anyhow!("{}: cannot write: {e}", path.display()))),
    }
}

fn print_relaxation(r: &spheroid::relax::RelaxReport) {
    eprintln!(
        "relaxed in {} steps ({:.3} τ, {} I→H, {} H→I): largest vertex force {:.1} → {:.2}{}, energy {:.1} → {:.1}",
        r.steps,
        r.time,
        r.i_to_h,
        r.h_to_i,
        r.max_force_before,
        r.max_force,
        if r.reached { "" } else { " (the criterion was not reached in the time allowed; accepted below the bound of 5)" },
        r.energy_before,
        r.energy
    );
}

/// Generate an aggregate; an option out of range is bad input (exit 2).
fn generate(cells: usize, seed: u64) -> Result<Mesh, Failure> {
    spheroid::init::generate(cells, seed).map_err(|e| {
        let msg = anyhow!("generating a {cells}-cell aggregate: {e}");
        match e {
            spheroid::init::InitError::Option { .. } => Failure::Input(msg),
            _ => Failure::Other(msg),
        }
    })
}

/// The error for a run folder `out` that holds something already.
fn not_empty(out: &Path) -> Failure {
    Failure::input(anyhow!(
        "{}: already exists and is not an empty folder (choose another --out, or `spheroid resume` it)",
        out.display()
    ))
}

/// Whether the folder `out` holds nothing but what [`fresh_folder`] makes:
/// its lock file and an empty `snapshots` folder (a run that stopped before
/// its first output, e.g. while relaxing its start, leaves only these).
fn holds_nothing_yet(out: &Path) -> bool {
    let empty_dir = |p: &Path| std::fs::read_dir(p).is_ok_and(|mut d| d.next().is_none());
    std::fs::read_dir(out).is_ok_and(|d| {
        d.flatten().all(|e| {
            e.file_name() == LOCK_FILE || (e.file_name() == "snapshots" && empty_dir(&e.path()))
        })
    })
}

/// A run folder must be new or empty: nothing a user already has is
/// overwritten. Returns the folder's lock, held for the whole run (taken
/// before the emptiness check, so of two runs started on one folder at once
/// exactly one goes ahead).
fn fresh_folder(out: &Path) -> Result<RunLock, Failure> {
    if out.exists() && !out.is_dir() {
        return Err(not_empty(out));
    }
    std::fs::create_dir_all(out)
        .with_context(|| format!("{}: cannot create the folder", out.display()))
        .map_err(Failure::Other)?;
    let lock = lock_folder(out)?;
    if !holds_nothing_yet(out) {
        return Err(not_empty(out));
    }
    std::fs::create_dir_all(out.join("snapshots"))
        .with_context(|| format!("{}: cannot create the folder", out.display()))
        .map_err(Failure::Other)?;
    Ok(lock)
}

/// Remove a run folder that [`fresh_folder`] made and nothing was written
/// to (its lock file and empty `snapshots` folder), releasing its lock; a
/// folder that holds anything else is left as it is.
fn remove_unused_folder(out: &Path, lock: RunLock) {
    if holds_nothing_yet(out) {
        let _ = std::fs::remove_dir(out.join("snapshots"));
        let _ = std::fs::remove_file(out.join(LOCK_FILE));
    }
    drop(lock);
    let _ = std::fs::remove_dir(out);
}

/// Hold a run folder for this process; a folder another process holds is
/// bad input (exit 2) naming the folder and the holder's pid.
pub fn lock_folder(dir: &Path) -> Result<RunLock, Failure> {
    RunLock::acquire(dir).map_err(|e| match e {
        LockError::Held { .. } => Failure::input(e),
        LockError::Io { .. } => Failure::other(e),
    })
}

fn pool(threads: usize) -> Result<rayon::ThreadPool, Failure> {
    if threads == 0 {
        return Err(Failure::input(anyhow!("--threads: must be at least 1")));
    }
    spheroid::sys::thread_pool(threads).map_err(Failure::other)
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
    // The folder is checked and held before the start is generated and
    // relaxed (which may take minutes), not after; if the start fails, a
    // folder made here is removed again.
    let made = !out.exists();
    let lock = fresh_folder(out)?;
    let how = RelaxHow {
        pool: Some(&pool),
        quiet,
    };
    let start = initial_mesh_with_report(&cfg, &how).and_then(|(mesh, relaxation)| {
        cfg.check_memory(Some(mesh.n_cells()), None, &origin)?;
        if cfg.scheme().is_implicit() {
            let (peak, _) = cfg.peak_cells(Some(mesh.n_cells()));
            super::bench::check_implicit_memory(peak.max(mesh.n_cells()), &origin)?;
        }
        Ok((mesh, relaxation))
    });
    let (mesh, relaxation) = match start {
        Ok(start) => start,
        Err(e) => {
            if made {
                remove_unused_folder(out, lock);
            }
            return Err(e);
        }
    };
    let _lock = lock;
    if let Some(choice) = cfg.integrator_choice() {
        eprintln!("{choice}");
    }
    let folder = RunFolder::new(out);
    folder
        .write("config.toml", cfg.to_toml_string().as_bytes())
        .with_context(|| format!("{}: cannot write config.toml", out.display()))
        .map_err(Failure::Other)?;
    write_start(&cfg, &mesh, relaxation, &folder)?;
    let (sim, _) = Simulation::begin(&cfg, mesh);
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
    let _lock = lock_folder(dir)?;
    let mut state = RunState::load(dir).map_err(|e| match e {
        spheroid::io::checkpoint::CheckpointError::Io { file, source }
            if source.kind() == std::io::ErrorKind::NotFound =>
        {
            Failure::input(anyhow!(
                "{}: no checkpoint: not a run folder, or the run wrote none yet",
                file.display()
            ))
        }
        e => Failure::input(e),
    })?;
    if state.status == RunStatus::Finished {
        if !quiet {
            eprintln!("{}: the run has already finished", dir.display());
        }
        return Ok(());
    }
    state.status = RunStatus::Pending;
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
            if tick.is_multiple_of(256) {
                let t = &s.sim.tissue;
                let msg = format!("t = {:.2}, {} divisions", t.time, s.sim.counters.divisions);
                // Progress by cells, or by time when the time limit is the nearer stop.
                if let Some(t_max) = t_max {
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

/// The test hook [`spheroid::hooks::INJECT_FAULT`].
fn inject_fault_from_env(state: &mut RunState) -> Result<(), Failure> {
    if let Some((kind, step)) =
        spheroid::hooks::injected_fault().map_err(|m| Failure::input(anyhow!(m)))?
    {
        state.sim.inject_fault(kind, step);
    }
    Ok(())
}

fn init(
    cells: usize,
    seed: u64,
    out: &Path,
    relax: bool,
    max_force: Option<f64>,
    threads: usize,
    quiet: bool,
) -> Result<(), Failure> {
    let format = MeshFormat::of(out)?;
    let pool = pool(threads)?;
    if cells == 0 {
        return Err(Failure::input(anyhow!("--cells: must be at least 1")));
    }
    let need = spheroid::io::config::memory_for_cells(cells);
    if let Some(avail) = spheroid::sys::available_memory().filter(|&a| need > a) {
        return Err(Failure::input(anyhow!(
            "--cells: {cells} cells need about {:.1} GB, more than the {:.1} GB this machine has available",
            need as f64 / 1e9,
            avail as f64 / 1e9
        )));
    }
    let mut m = generate(cells, seed)?;
    if relax {
        let cfg = Config::load(None, &[])?;
        let how = RelaxHow {
            pool: Some(&pool),
            quiet,
        };
        let max_force = max_force.unwrap_or(cfg.mesh.relax_max_force);
        let (r, report) = relax_mesh(m, &cfg, max_force, &how)?;
        print_relaxation(&report);
        m = r;
    }
    write_mesh(&m, out, format)?;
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
    let t = spheroid::biology::new_tissue(m, cfg.activity.gamma0, cfg.proliferation.lambda);
    let mut mech = Mechanics::new();
    mech.prepare(&t, &params.energy);
    let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
    let e = mech.forces(&t, &params.energy, &mut f);
    let mut s = String::from("vertex,fx,fy,fz\n");
    for (i, v) in t.mesh.vertices().enumerate() {
        let x = f[v.idx()];
        let _ = writeln!(s, "{i},{:e},{:e},{:e}", x.x, x.y, x.z);
    }
    spheroid::io::write_durably(out, s.as_bytes())
        .with_context(|| format!("{}: cannot write", out.display()))
        .map_err(Failure::Other)?;
    println!(
        "{}",
        serde_json::json!({"area": e.area, "volume": e.volume, "line": e.line, "total": e.total()})
    );
    Ok(())
}

fn relax(
    mesh: &Path,
    config: Option<&Path>,
    set: &[String],
    out: &Path,
    max_force: Option<f64>,
    threads: usize,
    quiet: bool,
) -> Result<(), Failure> {
    let format = MeshFormat::of(out)?;
    let pool = pool(threads)?;
    let cfg = Config::load(config, set)?;
    let m = read_mesh(mesh)?;
    let how = RelaxHow {
        pool: Some(&pool),
        quiet,
    };
    let max_force = max_force.unwrap_or(cfg.mesh.relax_max_force);
    let (m, report) = relax_mesh(m, &cfg, max_force, &how)?;
    print_relaxation(&report);
    write_mesh(&m, out, format)
}

fn convert(input: &Path, output: &Path) -> Result<(), Failure> {
    let format = MeshFormat::of(output)?;
    let m = read_mesh(input)?;
    write_mesh(&m, output, format)
}

fn analyze(dir: &Path, quiet: bool) -> Result<(), Failure> {
    let mut bar = Progress::new(0, "snapshots", quiet);
    spheroid::run::analyze_folder(dir, &mut bar).map_err(Failure::of)
}

fn movie(args: &super::MovieArgs) -> Result<(), Failure> {
    use spheroid::analysis::movie::{make_movie, MovieOptions};
    let opts = MovieOptions {
        view: args.view,
        fps: args.fps,
        size: args.size,
        out: args.out.clone(),
        mp4: true,
    };
    let mut bar = Progress::new(1, "steps", args.quiet);
    let report = make_movie(&args.dir, &opts, |k, n, file| {
        bar.update(k as u64, n as u64, file)
    })
    .map_err(Failure::of)?;
    bar.finish("done");
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    if !args.quiet {
        eprintln!(
            "{}: {} frames of {} × {} px, {:.1} MB, in {:.1} s",
            report.gif.display(),
            report.frames,
            report.width,
            report.height,
            report.gif_bytes as f64 / 1e6,
            report.seconds
        );
        match (&report.mp4, &report.mp4_note) {
            (Some(p), _) => eprintln!("{}: the same as H.264", p.display()),
            (None, Some(why)) => eprintln!("no MP4: {why}"),
            (None, None) => {}
        }
    }
    Ok(())
}
