//! `spheroid compare`: semi-implicit against explicit Euler on the same start
//! (the library side is [`spheroid::experiments::compare`]).

use super::start::initial_mesh;
use super::Failure;
use anyhow::{anyhow, Context};
use spheroid::experiments::compare::{
    compare, compare_csv, compare_svg, log_slope, max_dev_points, time_to_solution,
    time_to_solution_csv, Case, CompareOptions,
};
use spheroid::integrate::Scheme;
use spheroid::io::config::Config;
use std::path::{Path, PathBuf};

/// Options of `spheroid compare`.
#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// A run configuration (mechanics, start tissue, seed, the semi-implicit step's integrator keys); none: the built-in default.
    pub config: Option<PathBuf>,
    /// Output folder (created if needed; compare.csv, compare.svg, time_to_solution.csv, summary.json and config.toml in it are overwritten).
    #[arg(long)]
    pub out: PathBuf,
    /// Override a configuration key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Step sizes of the compared runs (explicit Euler, and the semi-implicit step without error control at most that long).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1e-3,3e-3,1e-2,3e-2,1e-1"
    )]
    pub dt: Vec<f64>,
    /// Step sizes of the explicit runs (default: --dt).
    #[arg(long, value_delimiter = ',')]
    pub explicit_dt: Option<Vec<f64>>,
    /// Instead of the comparison: the stability scan on the relax case. Explicit Euler at each --explicit-dt (ascending) up to the first unstable one, then the semi-implicit step without error control at most 10× and 100× the largest stable explicit dt (stability.csv gives the smallest and largest step taken); writes DIR/stability.csv.
    #[arg(long)]
    pub stability: bool,
    /// Physical time of every run.
    #[arg(long, default_value_t = 1.0)]
    pub t_end: f64,
    /// Step of the explicit Euler reference.
    #[arg(long, default_value_t = 1e-4)]
    pub ref_dt: f64,
    /// Cases: relax (no growth, no noise, rearrangements on) and/or grow (deterministic growth and divisions).
    #[arg(long, value_delimiter = ',', default_value = "relax,grow")]
    pub case: Vec<String>,
    /// Wall-time budget of one run in seconds; a run over it stops and is reported unfinished.
    #[arg(long)]
    pub budget: Option<f64>,
    /// Accuracy of the time-to-solution table: |v - v_ref| <= V_TOL v_ref.
    #[arg(long, default_value_t = 0.01)]
    pub v_tol: f64,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(a: CompareArgs) -> Result<(), Failure> {
    let cfg = Config::load(a.config.as_deref(), &a.set)?;
    let origin = a
        .config
        .as_ref()
        .map_or("configuration".to_string(), |p| p.display().to_string());
    let cases = a
        .case
        .iter()
        .map(|c| c.trim().parse::<Case>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| Failure::input(anyhow!("--case: {e}")))?;
    let semi = cfg.implicit_scheme();
    let bad = |x: f64| !(x.is_finite() && x > 0.0);
    for (what, x) in [
        ("--t-end", a.t_end),
        ("--ref-dt", a.ref_dt),
        ("--v-tol", a.v_tol),
    ] {
        if bad(x) {
            return Err(Failure::input(anyhow!(
                "{what}: must be a finite number > 0, got {x}"
            )));
        }
    }
    if a.dt.is_empty() || a.dt.iter().any(|&d| bad(d)) {
        return Err(Failure::input(anyhow!(
            "--dt: need a list of finite numbers > 0, got {:?}",
            a.dt
        )));
    }
    if a.explicit_dt
        .as_ref()
        .is_some_and(|d| d.is_empty() || d.iter().any(|&x| bad(x)))
    {
        return Err(Failure::input(anyhow!(
            "--explicit-dt: need a list of finite numbers > 0"
        )));
    }
    if a.budget.is_some_and(bad) {
        return Err(Failure::input(anyhow!("--budget: must be > 0")));
    }
    cfg.check_memory(None, None, &origin)?;
    let mesh = initial_mesh(&cfg)?;
    cfg.check_memory(Some(mesh.n_cells()), None, &origin)?;
    super::bench::check_implicit_memory(mesh.n_cells(), &origin)?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create the folder", a.out.display()))
        .map_err(Failure::Other)?;
    if a.stability {
        return stability(&a, &cfg, &mesh, semi);
    }
    let methods = vec![Scheme::Explicit, semi];
    let opts = CompareOptions {
        cases,
        dts: a.dt.clone(),
        explicit_dts: a.explicit_dt.clone(),
        t_end: a.t_end,
        ref_dt: a.ref_dt,
        methods,
        budget_s: a.budget,
    };
    let quiet = a.quiet;
    let partial = a.out.join("compare.csv");
    let mut so_far = Vec::new();
    let rows = compare(&cfg, &mesh, &opts, &mut |r| {
        // Written after every run, so a long comparison leaves its results so far.
        so_far.push(r.clone());
        let _ = spheroid::io::write_durably(&partial, compare_csv(&so_far).as_bytes());
        if !quiet {
            eprintln!(
                "{} {} dt {:e}: max dev {:.3e}, |dv|/v {:.2e}, {} steps, {:.2} s{}",
                r.case,
                r.method,
                r.dt,
                r.max_dev,
                r.v_rel_dev,
                r.steps,
                r.wall_s,
                r.error
                    .as_ref()
                    .map(|e| format!(" (stopped: {e})"))
                    .unwrap_or_else(|| if r.topology_match {
                        String::new()
                    } else {
                        " (topology differs from the reference)".into()
                    })
            );
        }
    })
    .map_err(Failure::other)?;
    let tts = time_to_solution(&rows, a.v_tol);
    let mut slopes = serde_json::Map::new();
    for r in &rows {
        let key = format!("{} {}", r.case, r.method);
        if r.method != "reference" && !slopes.contains_key(&key) {
            let k = log_slope(&max_dev_points(&rows, &r.case, &r.method));
            slopes.insert(key, serde_json::json!(k));
        }
    }
    let summary = serde_json::json!({
        "cells": mesh.n_cells(),
        "seed": cfg.seed,
        "t_end": a.t_end,
        "ref_dt": a.ref_dt,
        "dts": a.dt,
        "v_tol": a.v_tol,
        "max_dev_slopes": slopes,
        "time_to_solution": tts,
        "load_average": spheroid::sys::load_average(),
    });
    let write = |name: &str, text: &str| -> Result<(), Failure> {
        let p = a.out.join(name);
        spheroid::io::write_durably(&p, text.as_bytes())
            .with_context(|| format!("{}: cannot write", p.display()))
            .map_err(Failure::Other)
    };
    write("config.toml", &cfg.to_toml_string())?;
    write("compare.csv", &compare_csv(&rows))?;
    write("compare.svg", &compare_svg(&rows))?;
    write("time_to_solution.csv", &time_to_solution_csv(&tts, a.v_tol))?;
    write(
        "summary.json",
        &serde_json::to_string_pretty(&summary).unwrap_or_default(),
    )?;
    if !quiet {
        for t in &tts {
            eprintln!(
                "{} {}: largest accurate dt {}, {:.2} s CPU, speedup vs explicit {:.3}",
                t.case,
                t.method,
                t.dt.map_or("none".into(), |d| format!("{d:e}")),
                t.cpu_s,
                t.speedup_vs_explicit
            );
        }
        eprintln!(
            "{}: compare.csv, compare.svg, time_to_solution.csv",
            out_name(&a.out)
        );
    }
    Ok(())
}

fn stability(
    a: &CompareArgs,
    cfg: &Config,
    mesh: &spheroid::mesh::Mesh,
    scheme: Scheme,
) -> Result<(), Failure> {
    let mut dts = a.explicit_dt.clone().unwrap_or_else(|| a.dt.clone());
    dts.sort_by(f64::total_cmp);
    let quiet = a.quiet;
    let (rows, limit) = spheroid::experiments::compare::stability_scan(
        cfg,
        mesh,
        &dts,
        scheme,
        &[10.0, 100.0],
        a.t_end,
        &mut |r| {
            if !quiet {
                eprintln!(
                    "{} dt {:e}: stable {}, {} steps (taken {:.2e} to {:.2e}), {} energy rises, W {:.4} -> {:.4}, min volume {:.3e}, {:.1} s CPU{}",
                    r.method, r.dt, r.stable(), r.steps, r.min_dt, r.max_dt, r.energy_rises, r.energy_start,
                    r.energy_end, r.min_volume, r.cpu_s,
                    r.error.as_ref().map(|e| format!(" (stopped: {e})")).unwrap_or_default()
                );
            }
        },
    );
    let p = a.out.join("stability.csv");
    spheroid::io::write_durably(
        &p,
        spheroid::experiments::compare::stability_csv(&rows, limit).as_bytes(),
    )
    .with_context(|| format!("{}: cannot write", p.display()))
    .map_err(Failure::Other)?;
    if !quiet {
        eprintln!(
            "largest stable explicit dt: {}; {}",
            limit.map_or("none".into(), |d| format!("{d:e}")),
            p.display()
        );
    }
    Ok(())
}

fn out_name(p: &Path) -> String {
    p.display().to_string()
}
