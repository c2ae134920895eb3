//! `spheroid ensemble`: R replicas × a list of integrator methods from one
//! start tissue, compared on ensemble statistics (the library side is
//! [`spheroid::experiments::ensemble`]).
//!
//! The runs are a sweep's runs: one folder per replica (`DIR/METHOD/repNN`,
//! `config.toml` = the base configuration with the method's overrides and the
//! replica's seed, derived like the sweep's from the base seed, the method's
//! folder name and the replica index), `DIR/sweep.json`, the same worker
//! processes (`--jobs` at a time), resumable, finished runs skipped. The
//! worker also appends its CPU seconds to `FOLDER/cpu_seconds.txt`. A
//! generated start (`mesh.initial = "generate"`) is generated once, with the
//! base seed, into `DIR/start.vt3d`, so every replica starts from the same
//! tissue. Methods may be added to the list later: the runs already there
//! keep their folders and seeds.

use super::{study, Failure};
use anyhow::{anyhow, Context};
use spheroid::experiments::ensemble::{compare, runs_csv, Method, RunStats, CPU_FILE, REFERENCE};
use spheroid::io::config::{Config, InitialMesh};
use spheroid::study::{derive_seed, Manifest, Sweep, MANIFEST};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Options of `spheroid ensemble`.
#[derive(clap::Args, Debug)]
pub struct EnsembleArgs {
    /// A TOML run configuration (the base of every method; missing keys take the defaults).
    pub config: Option<PathBuf>,
    /// The output folder: one folder per method and replica (METHOD/repNN), sweep.json, ensemble.csv, ensemble.md, ensemble.svg, summary.json. The same command again resumes.
    #[arg(long, required_unless_present = "run_one")]
    pub out: Option<PathBuf>,
    /// Override a base configuration key (repeatable), e.g. --set run.target_cells=1000 --set mesh.initial=start.vt3d.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Comma-separated methods KIND:DT[:KEY=VALUE…] (DT a number or auto), compared with the reference (which need not be listed).
    #[arg(long, default_value = "explicit:1e-3,explicit:2e-3,explicit:3e-3")]
    pub methods: String,
    /// The reference method KIND:DT[:KEY=VALUE…]; it is run first, and also at half its step (its convergence check).
    #[arg(long, value_name = "KIND:DT", default_value = REFERENCE)]
    pub reference: String,
    /// Do not run the reference at half its step: no statistic is checked for the reference's convergence.
    #[arg(long)]
    pub no_reference_check: bool,
    /// Replicas per method.
    #[arg(long, default_value_t = 8)]
    pub replicas: u32,
    /// Simulations run at once, each in its own process (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Write the tables from the runs finished so far; run nothing.
    #[arg(long)]
    pub report_only: bool,
    /// Run again the runs that failed before (by default they are skipped and count as failed).
    #[arg(long)]
    pub retry_failed: bool,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
    /// Internal: run the one simulation in this folder and record its CPU time.
    #[arg(long, hide = true, value_name = "FOLDER")]
    pub run_one: Option<PathBuf>,
}

pub fn run(a: EnsembleArgs) -> Result<(), Failure> {
    if let Some(folder) = &a.run_one {
        return run_one(folder);
    }
    let out = a.out.clone().expect("clap requires --out");
    if a.replicas == 0 || a.replicas > 10_000 {
        return Err(Failure::input(anyhow!(
            "--replicas: expected 1 to 10000, got {}",
            a.replicas
        )));
    }
    let reference =
        Method::parse(&a.reference).map_err(|e| Failure::input(anyhow!("--reference: {e}")))?;
    let mut leading = vec![reference.clone()];
    if !a.no_reference_check {
        leading.push(reference.half_step().map_err(|e| {
            Failure::input(anyhow!(
                "--reference: {e} (give a number, or --no-reference-check)"
            ))
        })?);
    }
    let check = (leading.len() == 2).then_some(1);
    let methods = Method::parse_list(&a.methods, &leading)
        .map_err(|e| Failure::input(anyhow!("--methods: {e}")))?;
    let base = Config::load(a.config.as_deref(), &a.set)?;
    std::fs::create_dir_all(&out)
        .with_context(|| format!("{}: cannot create the folder", out.display()))
        .map_err(Failure::Other)?;
    let mut start_set = Vec::new();
    if base.mesh.initial == InitialMesh::Generate {
        let start = std::path::absolute(out.join("start.vt3d")).map_err(Failure::other)?;
        if !start.exists() {
            let mesh = super::start::initial_mesh(&base)?;
            spheroid::io::vt3d::write(&mesh, &start)
                .with_context(|| format!("{}: cannot write", start.display()))
                .map_err(Failure::Other)?;
        }
        start_set.push(format!("mesh.initial={}", start.display()));
    }
    let sweep = expand(&a, &base, &methods, &start_set, &out)?;
    let runs = sweep.runs();
    // Replica by replica (every method's replica 0, then 1, …): a stopped
    // ensemble has about as many replicas of every method.
    let mut order: Vec<&spheroid::study::RunSpec> = runs.iter().collect();
    order.sort_by_key(|r| (r.replica, r.point));
    let folders: Vec<String> = order.iter().map(|r| r.folder.clone()).collect();
    let mut result = Ok(());
    if !a.report_only {
        prepare(&sweep, &out)?;
        let jobs = match a.jobs {
            Some(0) => return Err(Failure::input(anyhow!("--jobs: must be at least 1"))),
            Some(j) => j,
            None => std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1),
        };
        // Failed runs (an unstable dt) are results too: report, then exit 1.
        result = study::run_local(&out, &folders, jobs, a.retry_failed, a.quiet, "ensemble");
    }
    let target = base.run.target_cells;
    let per_method: Vec<Vec<RunStats>> = (0..methods.len())
        .map(|i| {
            runs.iter()
                .filter(|r| r.point == i)
                .map(|r| RunStats::read(&out.join(&r.folder), target))
                .collect()
        })
        .collect();
    let c = compare(&methods, &per_method, target, check);
    let title = format!(
        "{} replicas, start {}, to {} cells{}, σ = {}, κ_V = {}",
        a.replicas,
        match &base.mesh.initial {
            InitialMesh::Generate => format!("generated ({} cells)", base.mesh.cells),
            InitialMesh::File(p) => p
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default(),
        },
        target,
        base.run
            .t_max
            .map(|t| format!(" or t = {t}"))
            .unwrap_or_default(),
        base.activity.sigma,
        base.mechanics.kappa_v
    );
    let files = [
        ("ensemble.csv", c.to_csv()),
        ("runs.csv", runs_csv(&methods, &per_method)),
        ("ensemble.md", c.to_markdown(&title)),
        (
            "summary.json",
            serde_json::to_string_pretty(&c.to_json()).unwrap_or_default() + "\n",
        ),
    ];
    for (name, text) in files {
        study::write(&out.join(name), text.as_bytes())?;
    }
    let svg = out.join("ensemble.svg");
    spheroid::analysis::raster::write_svg_and_png(&svg, &c.to_svg(&title), 2.0)
        .map_err(|e| Failure::other(anyhow!("{e}")))?;
    if !a.quiet {
        eprint!("{}", c.to_markdown(&title));
        eprintln!(
            "wrote {}/ensemble.{{csv,md,svg}} and summary.json",
            out.display()
        );
    }
    result
}

/// The runs as a sweep: one point per method (named by its folder), the
/// replicas' seeds derived from the base seed.
fn expand(
    a: &EnsembleArgs,
    base: &Config,
    methods: &[Method],
    start_set: &[String],
    out: &Path,
) -> Result<Sweep, Failure> {
    let mut points = Vec::new();
    let mut keys = std::collections::BTreeSet::new();
    for m in methods {
        let mut set = a.set.clone();
        set.extend(start_set.iter().cloned());
        set.extend(m.overrides.iter().cloned());
        let cfg = Config::load(a.config.as_deref(), &set)
            .map_err(|e| Failure::input(anyhow!("method '{}': {e}", m.label)))?;
        let resolved: BTreeMap<String, toml::Value> = m
            .overrides
            .iter()
            .filter_map(|o| {
                let k = o.split('=').next()?.trim().to_string();
                Some((k.clone(), cfg.value(&k)?))
            })
            .collect();
        keys.extend(resolved.keys().cloned());
        points.push(spheroid::study::spec::Point {
            name: m.folder(),
            set: resolved,
            config: cfg,
        });
    }
    Ok(Sweep {
        file: out.join("sweep.json"),
        replicas: a.replicas,
        base_seed: base.seed,
        keys: keys.into_iter().collect(),
        points,
        x_key: None,
    })
}

/// Write `DIR/sweep.json` and every run's `config.toml`; refuse a run folder
/// whose configuration differs (a changed base configuration). A file written
/// by another version of the program that reads back as the same
/// configuration is kept, so that methods can be added after an upgrade.
fn prepare(sweep: &Sweep, out: &Path) -> Result<(), Failure> {
    study::write(
        &out.join(MANIFEST),
        Manifest::from_sweep(sweep).to_json().as_bytes(),
    )?;
    for r in sweep.runs() {
        debug_assert_eq!(
            r.seed,
            derive_seed(sweep.base_seed, &sweep.points[r.point].name, r.replica)
        );
        let path = out.join(&r.folder).join("config.toml");
        // Kept when written by another version of the program and the same
        // configuration (new keys at their defaults).
        study::write_run_config(
            &path,
            &r.config,
            true,
            "differs from this ensemble's configuration (was the configuration changed?)",
        )?;
    }
    Ok(())
}

/// The worker: the sweep's worker, then this process's CPU seconds appended
/// to `FOLDER/cpu_seconds.txt` (if it ran anything).
fn run_one(folder: &Path) -> Result<(), Failure> {
    let was_finished =
        spheroid::study::collect::run_result(folder).status == spheroid::study::RunStatus::Finished;
    let res = study::run_one(folder);
    if !was_finished {
        if let Some(cpu) = spheroid::sys::process_cpu_seconds() {
            use std::io::Write as _;
            let p = folder.join(CPU_FILE);
            let mut f = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&p)
                .with_context(|| format!("{}: cannot open", p.display()))
                .map_err(Failure::Other)?;
            writeln!(f, "{cpu:.3}")
                .with_context(|| format!("{}: cannot write", p.display()))
                .map_err(Failure::Other)?;
        }
    }
    res
}
