//! `spheroid collect DIR`: aggregate a sweep's finished runs.
//!
//! For every point, over its replicas whose `summary.json` says `finished`:
//! the mean and the standard deviation (denominator `n − 1`; 0 for a single
//! replica) of the final `v`, `S`, `cells`, `t`, `divisions`, `i_to_h`,
//! `h_to_i`, `S6_mean` and `S6_std` (a run's mean and standard deviation of `S`
//! over the six central sections of [`crate::analysis::sections`]). A value that is missing or not finite (e.g. `S` of a section
//! that does not close, written as `null`) is left out of that metric only.
//! The surface side-number distribution `f(n)` of each run is its exterior
//! faces' histogram normalised to 1; a point's `f(n)` is the mean over its
//! replicas, with the standard deviation.
//!
//! Plots: x is the `[collect] x` key of the sweep file, else λ if it varies,
//! else the first varied numeric key; one curve per combination of the other
//! varied keys. Written: `v.svg`, `S.svg`, `S6_mean.svg` (mean ± std over
//! replicas against x), `bars_v.svg`, `bars_S.svg`, `bars_S6_mean.svg` (the
//! same as grouped bars, groups = x values)
//! and `sides_*.svg` (one per curve, one line per x value; `sides.svg` when
//! there is one curve).
//!
//! Files: `collected.csv` (one row per point), `runs.csv` (one row per run:
//! its status and final values), `sides.csv` (`point,n,f_mean,f_std`) and
//! `plots/*.svg`. Both tables give every run's or point's parameters
//! ([`PARAMETER_KEYS`], read from each run's own `config.toml`, plus any
//! other key the sweep varies) as columns named by their configuration keys,
//! so they can be read without the sweep file; `runs.csv` has the run's seed
//! among them, and its wall and CPU seconds at the end.

use super::bars::{BarChart, BarSeries};
use super::manifest::{Manifest, MANIFEST};
use crate::analysis::plots::{LinePlot, Series};
use crate::io::config::Config;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The final values aggregated per point, in `collected.csv` column order.
///
/// `S6_mean` and `S6_std` are a run's mean and standard deviation of `S` over
/// the six central sections of [`crate::analysis::sections`].
pub const METRICS: [&str; 9] = [
    "v",
    "S",
    "S6_mean",
    "S6_std",
    "cells",
    "t",
    "divisions",
    "i_to_h",
    "h_to_i",
];

/// The configuration keys written as columns of `runs.csv` and
/// `collected.csv` for every run and point, varied or fixed, so that the
/// tables describe themselves: the model's parameters (docs/model.md), the
/// start, the stopping rule and the integrator. A sweep's varied keys that
/// are not among them follow them.
pub const PARAMETER_KEYS: [&str; 23] = [
    "mechanics.kappa_v",
    "mechanics.gamma_surface",
    "mechanics.gamma_lni",
    "mechanics.gamma_bulk",
    "proliferation.lambda",
    "proliferation.k0",
    "proliferation.growth_rate",
    "proliferation.profile",
    "proliferation.division_volume",
    "activity.sigma",
    "activity.tau_m",
    "activity.gamma0",
    "rearrangement.l_th",
    "rearrangement.l_new",
    "rearrangement.min_age",
    "division.plane",
    "mesh.initial",
    "mesh.cells",
    "run.target_cells",
    "run.t_max",
    "integrator.kind",
    "integrator.dt",
    "seed",
];

const PALETTE: [&str; 10] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
];

/// Why [`collect`] stopped.
#[derive(Debug, thiserror::Error)]
pub enum CollectError {
    /// The sweep's manifest could not be read.
    #[error("{}: cannot read: {source} (is this a sweep's output folder?)", file.display())]
    Read {
        /// The manifest, `DIR/sweep.json`.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The manifest does not parse, or names a point it does not have.
    #[error("{}: not a valid sweep manifest: {msg}", file.display())]
    Manifest {
        /// The manifest.
        file: PathBuf,
        /// What is wrong with it.
        msg: String,
    },
    /// A table or plot could not be written.
    #[error("{}: cannot write: {source}", file.display())]
    Write {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// Where a run stands (for a sweep's run: the reason of a failure from
/// `summary.json` or `failed.txt`).
pub use crate::run::RunStatus;

/// A run's status and final summary (if any).
#[derive(Clone, Debug)]
pub struct RunResult {
    /// Finished, failed (with the reason) or pending.
    pub status: RunStatus,
    /// The run's `summary.json`, if it exists and parses.
    pub summary: Option<Value>,
}

/// File a sweep writes into a run's folder when the run fails without a summary.
pub const FAILED: &str = "failed.txt";

/// The status of the run in `folder`.
pub fn run_result(folder: &Path) -> RunResult {
    let summary: Option<Value> = std::fs::read(folder.join("summary.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    let failed = std::fs::read_to_string(folder.join(FAILED)).ok();
    let status = match (&summary, failed) {
        (Some(s), _) if s["status"] == "finished" => RunStatus::Finished,
        (_, Some(reason)) => RunStatus::Failed(reason.trim().to_string()),
        (Some(s), None) => RunStatus::Failed(s["status"].as_str().unwrap_or("unknown").to_string()),
        (None, None) => RunStatus::Pending,
    };
    RunResult { status, summary }
}

/// Mean and standard deviation (`n − 1`; 0 when `n = 1`; NaN when `n = 0`).
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let m = xs.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return (m, 0.0);
    }
    let var = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    (m, var.sqrt())
}

/// The aggregate of one point.
#[derive(Clone, Debug)]
pub struct PointStats {
    /// The point's folder name.
    pub name: String,
    /// Its runs in the manifest.
    pub runs: usize,
    /// Of those, finished.
    pub finished: usize,
    /// Of those, failed.
    pub failed: usize,
    /// Metric → (mean, std), for [`METRICS`].
    pub stats: BTreeMap<String, (f64, f64)>,
    /// Side count → (mean, std) of the fraction of exterior faces.
    pub sides: BTreeMap<usize, (f64, f64)>,
}

/// What `collect` produced.
#[derive(Clone, Debug)]
pub struct Collected {
    /// One aggregate per point, in manifest order.
    pub points: Vec<PointStats>,
    /// Runs finished, over the whole sweep.
    pub finished: usize,
    /// Runs failed.
    pub failed: usize,
    /// Runs not (yet) finished nor failed.
    pub pending: usize,
    /// The files written, in order.
    pub files: Vec<PathBuf>,
}

fn csv_value(v: &Value) -> String {
    let s = match v {
        Value::String(s) => s.clone(),
        Value::Null => String::new(),
        other => other.to_string(),
    };
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s
    }
}

fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        "nan".into()
    }
}

fn write(file: PathBuf, text: &str, files: &mut Vec<PathBuf>) -> Result<(), CollectError> {
    crate::io::write_durably(&file, text.as_bytes()).map_err(|source| CollectError::Write {
        file: file.clone(),
        source,
    })?;
    files.push(file);
    Ok(())
}

/// Read `DIR/sweep.json`.
pub fn read_manifest(dir: &Path) -> Result<Manifest, CollectError> {
    let file = dir.join(MANIFEST);
    let bytes = std::fs::read(&file).map_err(|source| CollectError::Read {
        file: file.clone(),
        source,
    })?;
    serde_json::from_slice(&bytes).map_err(|e| CollectError::Manifest {
        file,
        msg: e.to_string(),
    })
}

/// The resolved configuration of the run in `folder` (its `config.toml`),
/// if it can be read.
fn run_config(folder: &Path) -> Option<Config> {
    Config::load(Some(&folder.join("config.toml")), &[]).ok()
}

/// The values of `keys` in `cfg` as CSV fields (empty where there is no
/// configuration or no such key).
fn parameter_fields(cfg: Option<&Config>, keys: &[String]) -> String {
    keys.iter()
        .map(|k| {
            let v = cfg.and_then(|c| c.value(k));
            csv_value(&v.map_or(Value::Null, |v| toml_json(&v)))
        })
        .collect::<Vec<_>>()
        .join(",")
}

fn toml_json(v: &toml::Value) -> Value {
    serde_json::to_value(v).unwrap_or(Value::Null)
}

/// Aggregate the finished runs under `dir` and write the tables and plots.
pub fn collect(dir: &Path) -> Result<Collected, CollectError> {
    let man = read_manifest(dir)?;
    let np = man.points.len();
    let mut columns: Vec<String> = PARAMETER_KEYS.iter().map(|k| k.to_string()).collect();
    for k in &man.keys {
        if !columns.contains(k) {
            columns.push(k.clone());
        }
    }
    // Each point's parameters: those of its first run with a readable configuration.
    let mut point_config: Vec<Option<Config>> = vec![None; np];
    let mut per_point: Vec<Vec<Value>> = vec![Vec::new(); np];
    let mut counts = vec![(0usize, 0usize, 0usize); np]; // runs, finished, failed
    let (mut finished, mut failed, mut pending) = (0, 0, 0);
    let mut runs_csv = String::from("folder,point,replica,status");
    for k in &columns {
        let _ = write!(runs_csv, ",{}", csv_value(&Value::String(k.clone())));
    }
    for m in METRICS {
        let _ = write!(runs_csv, ",{m}");
    }
    runs_csv.push_str(",wall_seconds,cpu_seconds\n");
    for run in &man.runs {
        let Some(c) = counts.get_mut(run.point) else {
            return Err(CollectError::Manifest {
                file: dir.join(MANIFEST),
                msg: format!("run {} names point {} of {np}", run.folder, run.point),
            });
        };
        c.0 += 1;
        let res = run_result(&dir.join(&run.folder));
        let cfg = run_config(&dir.join(&run.folder));
        if point_config[run.point].is_none() {
            point_config[run.point] = cfg.clone();
        }
        let status = match &res.status {
            RunStatus::Finished => {
                c.1 += 1;
                finished += 1;
                if let Some(s) = &res.summary {
                    per_point[run.point].push(s.clone());
                }
                "finished".to_string()
            }
            RunStatus::Failed(r) => {
                c.2 += 1;
                failed += 1;
                format!("failed: {r}")
            }
            RunStatus::Pending => {
                pending += 1;
                "pending".to_string()
            }
        };
        let _ = write!(
            runs_csv,
            "{},{},{},{},{}",
            csv_value(&Value::String(run.folder.clone())),
            csv_value(&Value::String(man.points[run.point].name.clone())),
            run.replica,
            csv_value(&Value::String(status.replace('\n', " "))),
            parameter_fields(cfg.as_ref(), &columns)
        );
        for m in METRICS.iter().chain(["wall_seconds", "cpu_seconds"].iter()) {
            let v = res.summary.as_ref().and_then(|s| s[*m].as_f64());
            let _ = write!(runs_csv, ",{}", v.map(num).unwrap_or_default());
        }
        runs_csv.push('\n');
    }

    let points: Vec<PointStats> = (0..np)
        .map(|i| {
            let sums = &per_point[i];
            let stats = METRICS
                .iter()
                .map(|m| {
                    let xs: Vec<f64> = sums
                        .iter()
                        .filter_map(|s| s[*m].as_f64())
                        .filter(|x| x.is_finite())
                        .collect();
                    (m.to_string(), mean_std(&xs))
                })
                .collect();
            // Side histograms, normalised per run.
            let hists: Vec<BTreeMap<usize, f64>> = sums
                .iter()
                .filter_map(|s| s["side_histogram"].as_object())
                .map(|h| {
                    let counts: BTreeMap<usize, f64> = h
                        .iter()
                        .filter_map(|(k, v)| Some((k.parse::<usize>().ok()?, v.as_f64()?)))
                        .collect();
                    let total: f64 = counts.values().sum();
                    counts
                        .into_iter()
                        .map(|(k, c)| (k, if total > 0.0 { c / total } else { 0.0 }))
                        .collect()
                })
                .collect();
            let all_n: BTreeSet<usize> = hists.iter().flat_map(|h| h.keys().copied()).collect();
            let sides = all_n
                .into_iter()
                .map(|n| {
                    let xs: Vec<f64> = hists
                        .iter()
                        .map(|h| h.get(&n).copied().unwrap_or(0.0))
                        .collect();
                    (n, mean_std(&xs))
                })
                .collect();
            PointStats {
                name: man.points[i].name.clone(),
                runs: counts[i].0,
                finished: counts[i].1,
                failed: counts[i].2,
                stats,
                sides,
            }
        })
        .collect();

    let mut files = Vec::new();
    // collected.csv
    let mut csv = String::new();
    for k in columns.iter().filter(|k| *k != "seed") {
        let _ = write!(csv, "{},", csv_value(&Value::String(k.clone())));
    }
    csv.push_str("point,runs,replicas,failed");
    for m in METRICS {
        let _ = write!(csv, ",{m}_mean,{m}_std");
    }
    csv.push('\n');
    let point_columns: Vec<String> = columns.iter().filter(|k| *k != "seed").cloned().collect();
    for (i, p) in points.iter().enumerate() {
        let _ = write!(
            csv,
            "{},",
            parameter_fields(point_config[i].as_ref(), &point_columns)
        );
        let _ = write!(
            csv,
            "{},{},{},{}",
            csv_value(&Value::String(p.name.clone())),
            p.runs,
            p.finished,
            p.failed
        );
        for m in METRICS {
            let (a, b) = p.stats[m];
            let _ = write!(csv, ",{},{}", num(a), num(b));
        }
        csv.push('\n');
    }
    write(dir.join("collected.csv"), &csv, &mut files)?;
    write(dir.join("runs.csv"), &runs_csv, &mut files)?;
    let mut sides = String::from("point,n,f_mean,f_std\n");
    for p in &points {
        for (n, (a, b)) in &p.sides {
            let _ = writeln!(
                sides,
                "{},{n},{},{}",
                csv_value(&Value::String(p.name.clone())),
                num(*a),
                num(*b)
            );
        }
    }
    write(dir.join("sides.csv"), &sides, &mut files)?;
    for (name, svg) in plots(&man, &points) {
        write(dir.join("plots").join(name), &svg, &mut files)?;
    }
    Ok(Collected {
        points,
        finished,
        failed,
        pending,
        files,
    })
}

fn label_of(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Number(n) => n
            .as_f64()
            .map(|x| {
                let s = format!("{x:.4}");
                s.trim_end_matches('0').trim_end_matches('.').to_string()
            })
            .unwrap_or_else(|| n.to_string()),
        other => other.to_string(),
    }
}

/// Whether `key` takes more than one value over the sweep's points.
fn varies(man: &Manifest, key: &str) -> bool {
    let vals: BTreeSet<String> = man
        .points
        .iter()
        .map(|p| p.values.get(key).map(label_of).unwrap_or_default())
        .collect();
    vals.len() > 1
}

/// The x key of the plots (see the module docs) among the keys that vary.
pub fn x_key(man: &Manifest) -> Option<String> {
    let varying: Vec<&String> = man.keys.iter().filter(|k| varies(man, k)).collect();
    let numeric = |k: &str| {
        man.points
            .iter()
            .all(|p| p.values.get(k).is_some_and(Value::is_number))
    };
    if let Some(x) = &man.x {
        return Some(x.clone());
    }
    if varying.iter().any(|k| *k == "proliferation.lambda") {
        return Some("proliferation.lambda".into());
    }
    varying.into_iter().find(|k| numeric(k)).cloned()
}

fn pretty(key: &str) -> String {
    match key {
        "proliferation.lambda" => "λ".into(),
        "mechanics.gamma_lni" => "Γ_LNI".into(),
        "mechanics.gamma_surface" => "Γ".into(),
        "activity.sigma" => "σ".into(),
        "proliferation.profile" => "profile".into(),
        other => other.rsplit('.').next().unwrap_or(other).to_string(),
    }
}

fn file_safe(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '=') {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The plots as `(file name, SVG)`.
pub fn plots(man: &Manifest, points: &[PointStats]) -> Vec<(String, String)> {
    let x = x_key(man);
    // Curve keys: the varying keys other than x.
    let curve_keys: Vec<String> = man
        .keys
        .iter()
        .filter(|k| Some(*k) != x.as_ref())
        .filter(|k| varies(man, k))
        .cloned()
        .collect();
    // A curve's label: its keys' values, each key named by `name`.
    let curve_label = |i: usize, name: &dyn Fn(&String) -> String, sep: &str| -> String {
        curve_keys
            .iter()
            .map(|k| {
                let v = man.points[i]
                    .values
                    .get(k)
                    .map(label_of)
                    .unwrap_or_default();
                format!("{}={v}", name(k))
            })
            .collect::<Vec<_>>()
            .join(sep)
    };
    let curve_of = |i: usize| curve_label(i, &|k| pretty(k), ", ");
    // File-name form of a curve: short key names (ASCII), e.g. `gamma_lni=9_lambda=1`.
    let curve_file = |i: usize| {
        curve_label(
            i,
            &|k| man.short.get(k).cloned().unwrap_or_else(|| k.clone()),
            "_",
        )
    };
    let x_of = |i: usize| -> Option<f64> {
        x.as_ref()
            .and_then(|k| man.points[i].values.get(k))
            .and_then(Value::as_f64)
    };
    let x_label = |i: usize| -> String {
        match &x {
            Some(k) => man.points[i]
                .values
                .get(k)
                .map(label_of)
                .unwrap_or_default(),
            None => man.points[i].name.clone(),
        }
    };
    // Curves in order of first appearance; groups (x values) sorted numerically when they can be.
    let mut curves: Vec<String> = Vec::new();
    let mut curve_members: BTreeMap<String, usize> = BTreeMap::new();
    for i in 0..points.len() {
        let c = curve_of(i);
        if !curves.contains(&c) {
            curves.push(c.clone());
            curve_members.insert(c, i);
        }
    }
    let mut groups: Vec<(Option<f64>, String)> = Vec::new();
    for i in 0..points.len() {
        let g = (x_of(i), x_label(i));
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    groups.sort_by(|a, b| match (a.0, b.0) {
        (Some(p), Some(q)) => p.total_cmp(&q),
        _ => std::cmp::Ordering::Equal,
    });
    let x_name = x.as_deref().map(pretty).unwrap_or_else(|| "point".into());
    let colour = |j: usize| PALETTE[j % PALETTE.len()].to_string();
    let mut out = Vec::new();
    for (m, title) in [
        ("v", "reduced volume v"),
        ("S", "reduced perimeter S"),
        ("S6_mean", "mean S of six central sections"),
    ] {
        let stat = |i: usize| {
            points[i]
                .stats
                .get(m)
                .copied()
                .unwrap_or((f64::NAN, f64::NAN))
        };
        if x.is_some() && groups.iter().all(|g| g.0.is_some()) {
            let series = curves
                .iter()
                .enumerate()
                .map(|(j, c)| {
                    let mut pts: Vec<(f64, f64, f64)> = (0..points.len())
                        .filter(|&i| curve_of(i) == *c)
                        .filter_map(|i| x_of(i).map(|xv| (xv, stat(i).0, stat(i).1)))
                        .collect();
                    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                    let mut s = Series::line(
                        if c.is_empty() { m } else { c },
                        &colour(j),
                        pts.iter().map(|p| (p.0, p.1)).collect(),
                    );
                    s.errors = Some(
                        pts.iter()
                            .map(|p| if p.2.is_finite() { p.2 } else { 0.0 })
                            .collect(),
                    );
                    s.markers = true;
                    s
                })
                .collect();
            let plot = LinePlot {
                title: format!("{title} against {x_name} (mean ± std over replicas)"),
                x_label: x_name.clone(),
                y_label: m.into(),
                series,
            };
            out.push((format!("{m}.svg"), plot.to_svg()));
        }
        let series = curves
            .iter()
            .enumerate()
            .map(|(j, c)| {
                let mut values = vec![f64::NAN; groups.len()];
                let mut errors = vec![0.0; groups.len()];
                for i in (0..points.len()).filter(|&i| curve_of(i) == *c) {
                    if let Some(g) = groups.iter().position(|g| *g == (x_of(i), x_label(i))) {
                        values[g] = stat(i).0;
                        errors[g] = stat(i).1;
                    }
                }
                BarSeries {
                    label: if c.is_empty() { m.into() } else { c.clone() },
                    colour: colour(j),
                    values,
                    errors,
                }
            })
            .collect();
        let chart = BarChart {
            title: format!("{title} (mean ± std over replicas)"),
            x_label: x_name.clone(),
            y_label: m.into(),
            groups: groups.iter().map(|g| g.1.clone()).collect(),
            series,
        };
        out.push((format!("bars_{m}.svg"), chart.to_svg()));
    }
    // Side-number distributions: one plot per curve, one line per x value.
    for c in &curves {
        let series: Vec<Series> = (0..points.len())
            .filter(|&i| curve_of(i) == *c && !points[i].sides.is_empty())
            .enumerate()
            .map(|(j, i)| {
                let pts: Vec<(f64, f64)> = points[i]
                    .sides
                    .iter()
                    .map(|(n, (a, _))| (*n as f64, *a))
                    .collect();
                let mut s = Series::line(&format!("{x_name}={}", x_label(i)), &colour(j), pts);
                s.errors = Some(points[i].sides.values().map(|(_, b)| *b).collect());
                s.markers = true;
                s
            })
            .collect();
        if series.is_empty() {
            continue;
        }
        let plot = LinePlot {
            title: format!(
                "surface side-number distribution{}",
                if c.is_empty() {
                    String::new()
                } else {
                    format!(", {c}")
                }
            ),
            x_label: "sides n".into(),
            y_label: "f(n)".into(),
            series,
        };
        let name = if curves.len() == 1 {
            "sides.svg".to_string()
        } else {
            format!("sides_{}.svg", file_safe(&curve_file(curve_members[c])))
        };
        out.push((name, plot.to_svg()));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_std() {
        let (m, s) = mean_std(&[1.0, 2.0, 3.0]);
        assert!((m - 2.0).abs() < 1e-15 && (s - 1.0).abs() < 1e-15);
        assert_eq!(mean_std(&[4.0]), (4.0, 0.0));
        assert!(mean_std(&[]).0.is_nan());
    }
}
