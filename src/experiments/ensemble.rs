//! Ensemble comparison of integrators: "equal accuracy" measured on the
//! statistics of many replicas, not on single (chaotic) trajectories.
//!
//! `spheroid ensemble` (in `cli`) grows `R` replicas from one start tissue
//! under one configuration for every method of a list (`explicit:1e-3`,
//! `explicit:2e-3`, `implicit:auto`, …), each replica a normal run folder,
//! and this module turns the finished folders into the comparison.
//!
//! **Methods.** A method string is `KIND:DT[:KEY=VALUE…]`: it sets
//! `integrator.kind = KIND` and, unless `DT` is `auto`, `integrator.dt = DT`,
//! then the extra `KEY=VALUE` overrides ([`Method::parse`]). The reference
//! is explicit Euler at `dt = 1e-3` ([`REFERENCE`]).
//!
//! **Per run** ([`RunStats::read`], from `summary.json`, `timeseries.csv`
//! and the ensemble's `cpu_seconds.txt`), with `t0` the first time-series
//! row's time, `T = t_end − t0` the run's duration and `C = ∫ cells dt` over
//! `[t0, t_end]` by the trapezoidal rule on the time-series rows (every
//! `run.output_every` and the final state):
//!
//! | statistic | definition |
//! |---|---|
//! | `v`, `S` | final reduced volume and reduced perimeter of the central section |
//! | `t_target` | `T` if the run ended with at least `run.target_cells` cells, else missing |
//! | `i_to_h_rate`, `h_to_i_rate` | I→H (H→I) transitions per cell per τ: the run's count `/ C` |
//! | `division_rate` | divisions per τ: the count `/ T` |
//! | `mean_sides` | mean side number of the exterior faces, `Σ n f(n)` |
//! | `f5`, `f6`, `f7` | fraction of exterior faces with 5, 6, 7 sides |
//!
//! and its CPU seconds (user + system of the worker processes that ran it;
//! a session killed before its end is not counted, the work it redoes after
//! resuming from the checkpoint is).
//!
//! **Per method**: over its finished replicas, the mean and the standard
//! error `se = s / √n` (`s` with denominator `n − 1`; missing when `n < 2`).
//! **Equal** to the reference, statistic by statistic: `|m − m_ref| ≤ 2
//! √(se² + se_ref²)` ([`equal`]). A method passes overall when every statistic
//! is equal, at least two replicas finished and none failed (a failed
//! replica is an unstable method). CPU ratios: the method's mean CPU over the
//! reference's, and over that of the fastest explicit method that passes.

use crate::analysis::plots::{LinePlot, Series};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// The reference method: explicit Euler at dt = 1e-3.
pub const REFERENCE: &str = "explicit:1e-3";

/// The compared statistics, in table order: (name, description).
pub const STATS: [(&str, &str); 10] = [
    ("v", "final v"),
    ("S", "final S"),
    ("t_target", "time to target cells [τ]"),
    ("i_to_h_rate", "I→H per cell per τ"),
    ("h_to_i_rate", "H→I per cell per τ"),
    ("division_rate", "divisions per τ"),
    ("mean_sides", "surface mean side number"),
    ("f5", "surface fraction of 5-gons"),
    ("f6", "surface fraction of 6-gons"),
    ("f7", "surface fraction of 7-gons"),
];

/// The plot's deviations are clipped to ±this many combined standard errors.
pub const Z_CLIP: f64 = 10.0;

/// Name of the per-run file with the CPU seconds of each worker session.
pub const CPU_FILE: &str = "cpu_seconds.txt";

/// One integrator configuration of the comparison.
#[derive(Clone, Debug, PartialEq)]
pub struct Method {
    /// As given, e.g. `explicit:2e-3` (also the table's column name).
    pub label: String,
    /// `integrator.kind`.
    pub kind: String,
    /// `integrator.dt`, or `None` for `auto` (the configuration's own).
    pub dt: Option<f64>,
    /// The run-configuration overrides this method applies (`KEY=VALUE`).
    pub overrides: Vec<String>,
}

impl Method {
    /// Parse `KIND:DT[:KEY=VALUE…]` (`DT` a positive number or `auto`).
    pub fn parse(s: &str) -> Result<Method, String> {
        let s = s.trim();
        let mut parts = s.split(':');
        let kind = parts.next().unwrap_or("").trim();
        if kind.is_empty() {
            return Err(format!(
                "method '{s}': expected KIND:DT[:KEY=VALUE…], e.g. explicit:1e-3"
            ));
        }
        let dt_text = parts
            .next()
            .ok_or_else(|| format!("method '{s}': no time step (write {kind}:DT or {kind}:auto)"))?
            .trim();
        let dt = if dt_text == "auto" {
            None
        } else {
            match dt_text.parse::<f64>() {
                Ok(x) if x.is_finite() && x > 0.0 => Some(x),
                _ => {
                    return Err(format!(
                        "method '{s}': time step '{dt_text}' is not a positive number or 'auto'"
                    ))
                }
            }
        };
        let mut overrides = vec![format!("integrator.kind={kind}")];
        if let Some(x) = dt {
            overrides.push(format!("integrator.dt={x:e}"));
        }
        for extra in parts {
            if !extra.contains('=') {
                return Err(format!(
                    "method '{s}': '{extra}' is not KEY=VALUE (extra settings follow the time step, separated by ':')"
                ));
            }
            overrides.push(extra.trim().to_string());
        }
        Ok(Method {
            label: s.to_string(),
            kind: kind.to_string(),
            dt,
            overrides,
        })
    }

    /// Parse a comma-separated list; the reference is put first (added if
    /// absent); a method given twice is an error.
    pub fn parse_list(s: &str) -> Result<Vec<Method>, String> {
        let mut out: Vec<Method> = Vec::new();
        for item in s.split(',').filter(|x| !x.trim().is_empty()) {
            let m = Method::parse(item)?;
            if out.iter().any(|o| o.overrides == m.overrides) {
                return Err(format!("method '{}' is given twice", m.label));
            }
            out.push(m);
        }
        let reference = Method::parse(REFERENCE).expect("the reference parses");
        match out.iter().position(|m| m.overrides == reference.overrides) {
            Some(i) => {
                let r = out.remove(i);
                out.insert(0, r);
            }
            None => out.insert(0, reference),
        }
        Ok(out)
    }

    /// The folder name of the method's runs: the label with characters outside
    /// `[A-Za-z0-9.+-]` replaced by `-` (`explicit-1e-3`).
    pub fn folder(&self) -> String {
        self.label
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || matches!(c, '.' | '+' | '-') {
                    c
                } else {
                    '-'
                }
            })
            .collect()
    }
}

/// Mean and standard error of the mean, with the count. `se` is NaN for
/// fewer than two values, the mean for none.
pub fn mean_se(xs: &[f64]) -> (f64, f64, usize) {
    let n = xs.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, 0);
    }
    let m = xs.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (m, f64::NAN, n);
    }
    let var = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    (m, (var / n as f64).sqrt(), n)
}

/// The combined standard error of a difference of two independent means.
pub fn combined_se(se_a: f64, se_b: f64) -> f64 {
    (se_a * se_a + se_b * se_b).sqrt()
}

/// Equal within 2 combined standard errors: `|a − b| ≤ 2 √(se_a² + se_b²)`.
/// Anything missing (NaN) is not equal.
pub fn equal(a: f64, se_a: f64, b: f64, se_b: f64) -> bool {
    let c = combined_se(se_a, se_b);
    let d = (a - b).abs();
    d.is_finite() && c.is_finite() && d <= 2.0 * c
}

/// `∫ y dt` by the trapezoidal rule over the points `(t_i, y_i)` (NaN points
/// skipped).
pub fn trapezoid(t: &[f64], y: &[f64]) -> f64 {
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(&a, &b)| (a, b))
        .collect();
    pts.windows(2)
        .map(|w| 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0))
        .sum()
}

/// The final state's counters and measures a run's statistics come from.
#[derive(Clone, Debug, Default)]
pub struct RunFinal {
    pub cells: usize,
    pub v: f64,
    pub s: f64,
    pub divisions: f64,
    pub i_to_h: f64,
    pub h_to_i: f64,
    /// Exterior faces by side number.
    pub sides: BTreeMap<usize, f64>,
}

/// The statistics of one run, in [`STATS`] order (NaN when missing).
pub fn run_statistics(
    fin: &RunFinal,
    t: &[f64],
    cells: &[f64],
    target_cells: usize,
) -> [f64; STATS.len()] {
    let t0 = t.first().copied().unwrap_or(f64::NAN);
    let t_end = t.last().copied().unwrap_or(f64::NAN);
    let duration = t_end - t0;
    let cell_time = trapezoid(t, cells);
    let rate = |n: f64| {
        if cell_time > 0.0 {
            n / cell_time
        } else {
            f64::NAN
        }
    };
    let faces: f64 = fin.sides.values().sum();
    let frac = |k: usize| {
        if faces > 0.0 {
            fin.sides.get(&k).copied().unwrap_or(0.0) / faces
        } else {
            f64::NAN
        }
    };
    let mean_sides = if faces > 0.0 {
        fin.sides.iter().map(|(&n, &c)| n as f64 * c).sum::<f64>() / faces
    } else {
        f64::NAN
    };
    [
        fin.v,
        fin.s,
        if fin.cells >= target_cells {
            duration
        } else {
            f64::NAN
        },
        rate(fin.i_to_h),
        rate(fin.h_to_i),
        if duration > 0.0 {
            fin.divisions / duration
        } else {
            f64::NAN
        },
        mean_sides,
        frac(5),
        frac(6),
        frac(7),
    ]
}

/// Where one replica stands.
#[derive(Clone, Debug, PartialEq)]
pub enum ReplicaStatus {
    Finished,
    Failed(String),
    Pending,
}

/// One replica's status, statistics and CPU seconds.
#[derive(Clone, Debug)]
pub struct RunStats {
    pub status: ReplicaStatus,
    pub stats: [f64; STATS.len()],
    /// Sum of the recorded worker sessions (NaN if none was recorded).
    pub cpu_seconds: f64,
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

impl RunStats {
    /// Read a run folder (`summary.json`, `timeseries.csv`, [`CPU_FILE`]).
    /// `failed.txt` or a summary whose status is not `finished` makes a
    /// failed replica; no summary a pending one.
    pub fn read(folder: &Path, target_cells: usize) -> RunStats {
        let nan = [f64::NAN; STATS.len()];
        let cpu_seconds = read_cpu(folder);
        let r = crate::study::collect::run_result(folder);
        let status = match r.status {
            crate::study::RunStatus::Finished => ReplicaStatus::Finished,
            crate::study::RunStatus::Failed(s) => ReplicaStatus::Failed(s),
            crate::study::RunStatus::Pending => ReplicaStatus::Pending,
        };
        let (ReplicaStatus::Finished, Some(s)) = (&status, r.summary) else {
            return RunStats {
                status,
                stats: nan,
                cpu_seconds,
            };
        };
        let ts = match crate::analysis::plots::read_timeseries(&folder.join("timeseries.csv")) {
            Ok(ts) => ts,
            Err(e) => {
                return RunStats {
                    status: ReplicaStatus::Failed(format!("finished, but {e}")),
                    stats: nan,
                    cpu_seconds,
                }
            }
        };
        let (t, cells) = (
            ts.column("t").unwrap_or_default(),
            ts.column("cells").unwrap_or_default(),
        );
        let sides = s["side_histogram"]
            .as_object()
            .map(|o| {
                o.iter()
                    .filter_map(|(k, v)| Some((k.parse::<usize>().ok()?, v.as_f64()?)))
                    .collect()
            })
            .unwrap_or_default();
        let fin = RunFinal {
            cells: s["cells"].as_u64().unwrap_or(0) as usize,
            v: num(&s["v"]),
            s: num(&s["S"]),
            divisions: num(&s["divisions"]),
            i_to_h: num(&s["i_to_h"]),
            h_to_i: num(&s["h_to_i"]),
            sides,
        };
        RunStats {
            status,
            stats: run_statistics(&fin, &t, &cells, target_cells),
            cpu_seconds,
        }
    }
}

/// The CPU seconds recorded in a run folder: the sum of the numbers in
/// [`CPU_FILE`], one per worker session (NaN if none).
pub fn read_cpu(folder: &Path) -> f64 {
    let Ok(text) = std::fs::read_to_string(folder.join(CPU_FILE)) else {
        return f64::NAN;
    };
    let xs: Vec<f64> = text
        .lines()
        .filter_map(|l| l.trim().parse::<f64>().ok())
        .collect();
    if xs.is_empty() {
        f64::NAN
    } else {
        xs.iter().sum()
    }
}

/// `runs.csv`: one row per replica (`runs[i][r]` = replica `r` of
/// `methods[i]`): its status, CPU seconds and statistics.
pub fn runs_csv(methods: &[Method], runs: &[Vec<RunStats>]) -> String {
    let mut s = String::from("method,replica,status,cpu_seconds");
    for (name, _) in STATS {
        let _ = write!(s, ",{name}");
    }
    s.push('\n');
    for (m, rs) in methods.iter().zip(runs) {
        for (r, x) in rs.iter().enumerate() {
            let status = match &x.status {
                ReplicaStatus::Finished => "finished".to_string(),
                ReplicaStatus::Failed(why) => format!("failed: {}", why.replace([',', '\n'], ";")),
                ReplicaStatus::Pending => "pending".to_string(),
            };
            let _ = write!(
                s,
                "{},{r},{status},{}",
                m.label.replace(',', ";"),
                csv_num(x.cpu_seconds)
            );
            for v in x.stats {
                let _ = write!(s, ",{}", csv_num(v));
            }
            s.push('\n');
        }
    }
    s
}

/// Mean, standard error and count of one statistic of one method.
#[derive(Clone, Copy, Debug)]
pub struct Estimate {
    pub mean: f64,
    pub se: f64,
    pub n: usize,
}

impl Estimate {
    pub fn of(xs: &[f64]) -> Estimate {
        let finite: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
        let (mean, se, n) = mean_se(&finite);
        Estimate { mean, se, n }
    }
}

/// One method's aggregate and its comparison with the reference.
#[derive(Clone, Debug)]
pub struct MethodResult {
    pub method: Method,
    pub replicas: usize,
    pub finished: usize,
    pub failed: usize,
    pub pending: usize,
    pub cpu: Estimate,
    pub stats: Vec<Estimate>,
    /// Per statistic: `(m − m_ref) / √(se² + se_ref²)` (NaN if undefined).
    pub z: Vec<f64>,
    /// Per statistic: [`equal`] to the reference.
    pub pass: Vec<bool>,
    /// Every statistic equal, ≥ 2 replicas finished, none failed.
    pub pass_all: bool,
    /// Mean CPU over the reference's.
    pub cpu_ratio_ref: f64,
    /// Mean CPU over that of the fastest explicit method that passes.
    pub cpu_ratio_fastest: f64,
}

/// The whole comparison; `methods[0]` is the reference.
#[derive(Clone, Debug)]
pub struct Comparison {
    pub target_cells: usize,
    pub methods: Vec<MethodResult>,
    /// Index of the fastest explicit method that passes (the reference at least, if it finished).
    pub fastest_explicit: Option<usize>,
}

/// Compare the methods (`runs[i]` = the replicas of `methods[i]`; the first
/// method is the reference).
pub fn compare(methods: &[Method], runs: &[Vec<RunStats>], target_cells: usize) -> Comparison {
    let aggregate = |m: &Method, rs: &[RunStats]| {
        let fin: Vec<&RunStats> = rs
            .iter()
            .filter(|r| r.status == ReplicaStatus::Finished)
            .collect();
        let stats: Vec<Estimate> = (0..STATS.len())
            .map(|k| Estimate::of(&fin.iter().map(|r| r.stats[k]).collect::<Vec<_>>()))
            .collect();
        MethodResult {
            method: m.clone(),
            replicas: rs.len(),
            finished: fin.len(),
            failed: rs
                .iter()
                .filter(|r| matches!(r.status, ReplicaStatus::Failed(_)))
                .count(),
            pending: rs
                .iter()
                .filter(|r| r.status == ReplicaStatus::Pending)
                .count(),
            cpu: Estimate::of(&fin.iter().map(|r| r.cpu_seconds).collect::<Vec<_>>()),
            stats,
            z: Vec::new(),
            pass: Vec::new(),
            pass_all: false,
            cpu_ratio_ref: f64::NAN,
            cpu_ratio_fastest: f64::NAN,
        }
    };
    let mut out: Vec<MethodResult> = methods
        .iter()
        .zip(runs)
        .map(|(m, rs)| aggregate(m, rs))
        .collect();
    let Some(reference) = out.first().cloned() else {
        return Comparison {
            target_cells,
            methods: out,
            fastest_explicit: None,
        };
    };
    for r in &mut out {
        r.z = (0..STATS.len())
            .map(|k| {
                let (a, b) = (r.stats[k], reference.stats[k]);
                (a.mean - b.mean) / combined_se(a.se, b.se)
            })
            .collect();
        r.pass = (0..STATS.len())
            .map(|k| {
                let (a, b) = (r.stats[k], reference.stats[k]);
                equal(a.mean, a.se, b.mean, b.se)
            })
            .collect();
        r.pass_all = r.pass.iter().all(|&p| p) && r.finished >= 2 && r.failed == 0;
        r.cpu_ratio_ref = r.cpu.mean / reference.cpu.mean;
    }
    let fastest_explicit = out
        .iter()
        .enumerate()
        .filter(|(_, r)| r.method.kind == "explicit" && r.pass_all && r.cpu.mean.is_finite())
        .min_by(|a, b| a.1.cpu.mean.total_cmp(&b.1.cpu.mean))
        .map(|(i, _)| i);
    if let Some(f) = fastest_explicit {
        let c = out[f].cpu.mean;
        for r in &mut out {
            r.cpu_ratio_fastest = r.cpu.mean / c;
        }
    }
    Comparison {
        target_cells,
        methods: out,
        fastest_explicit,
    }
}

/// A number with 4 significant digits (`nan` for missing).
pub fn sig(x: f64) -> String {
    if !x.is_finite() {
        return "nan".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    if !(-3..5).contains(&mag) {
        format!("{x:.3e}")
    } else {
        let decimals = (3 - mag).max(0) as usize;
        format!("{x:.decimals$}")
    }
}

fn csv_num(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        "nan".into()
    }
}

impl Comparison {
    /// `ensemble.csv`: one row per method.
    pub fn to_csv(&self) -> String {
        let mut s = String::from(
            "method,kind,dt,replicas,finished,failed,pending,cpu_mean,cpu_se,cpu_ratio_ref,cpu_ratio_fastest_explicit,pass",
        );
        for (name, _) in STATS {
            let _ = write!(s, ",{name}_mean,{name}_se,{name}_n,{name}_z,{name}_pass");
        }
        s.push('\n');
        for r in &self.methods {
            let m = &r.method;
            let _ = write!(
                s,
                "{},{},{},{},{},{},{},{},{},{},{},{}",
                m.label.replace(',', ";"),
                m.kind,
                m.dt.map(|x| x.to_string()).unwrap_or_else(|| "auto".into()),
                r.replicas,
                r.finished,
                r.failed,
                r.pending,
                csv_num(r.cpu.mean),
                csv_num(r.cpu.se),
                csv_num(r.cpu_ratio_ref),
                csv_num(r.cpu_ratio_fastest),
                r.pass_all
            );
            for k in 0..STATS.len() {
                let e = r.stats[k];
                let _ = write!(
                    s,
                    ",{},{},{},{},{}",
                    csv_num(e.mean),
                    csv_num(e.se),
                    e.n,
                    csv_num(r.z[k]),
                    r.pass[k]
                );
            }
            s.push('\n');
        }
        s
    }

    /// `ensemble.md`: statistics as rows, methods as columns; `✓` equal to
    /// the reference within 2 combined standard errors, `✗` not.
    pub fn to_markdown(&self, title: &str) -> String {
        let mut s = format!("### {title}\n\n");
        let _ = writeln!(
            s,
            "Mean ± standard error over the finished replicas; ✓ = within 2 combined standard errors \
             of the reference ({}), ✗ = not. Target: {} cells.\n",
            self.methods
                .first()
                .map(|r| r.method.label.as_str())
                .unwrap_or("none"),
            self.target_cells
        );
        s.push_str("| statistic |");
        for r in &self.methods {
            let _ = write!(s, " {} |", r.method.label);
        }
        s.push_str("\n|---|");
        for _ in &self.methods {
            s.push_str("---|");
        }
        s.push('\n');
        let row = |s: &mut String, name: &str, f: &dyn Fn(&MethodResult) -> String| {
            let _ = write!(s, "| {name} |");
            for r in &self.methods {
                let _ = write!(s, " {} |", f(r));
            }
            s.push('\n');
        };
        row(&mut s, "replicas finished / failed / pending", &|r| {
            format!("{} / {} / {}", r.finished, r.failed, r.pending)
        });
        for (k, (_, desc)) in STATS.iter().enumerate() {
            row(&mut s, desc, &|r| {
                let e = r.stats[k];
                format!(
                    "{} ± {} {}",
                    sig(e.mean),
                    sig(e.se),
                    if r.pass[k] { "✓" } else { "✗" }
                )
            });
        }
        row(&mut s, "CPU seconds per replica", &|r| {
            format!("{} ± {}", sig(r.cpu.mean), sig(r.cpu.se))
        });
        row(&mut s, "CPU / reference", &|r| sig(r.cpu_ratio_ref));
        row(&mut s, "CPU / fastest equal explicit", &|r| {
            sig(r.cpu_ratio_fastest)
        });
        row(&mut s, "**equal (all statistics)**", &|r| {
            if r.pass_all { "**yes**" } else { "no" }.to_string()
        });
        if let Some(f) = self.fastest_explicit {
            let _ = writeln!(
                s,
                "\nFastest equal-accurate explicit method: {}.",
                self.methods[f].method.label
            );
        }
        s
    }

    /// `summary.json`.
    pub fn to_json(&self) -> Value {
        let methods: Vec<Value> = self
            .methods
            .iter()
            .map(|r| {
                let stats: serde_json::Map<String, Value> = STATS
                    .iter()
                    .enumerate()
                    .map(|(k, (name, _))| {
                        let e = r.stats[k];
                        (
                            name.to_string(),
                            json!({"mean": jnum(e.mean), "se": jnum(e.se), "n": e.n,
                                   "z": jnum(r.z[k]), "pass": r.pass[k]}),
                        )
                    })
                    .collect();
                json!({
                    "method": r.method.label,
                    "kind": r.method.kind,
                    "dt": r.method.dt,
                    "overrides": r.method.overrides,
                    "replicas": r.replicas,
                    "finished": r.finished,
                    "failed": r.failed,
                    "pending": r.pending,
                    "cpu_seconds": {"mean": jnum(r.cpu.mean), "se": jnum(r.cpu.se), "n": r.cpu.n},
                    "cpu_ratio_ref": jnum(r.cpu_ratio_ref),
                    "cpu_ratio_fastest_explicit": jnum(r.cpu_ratio_fastest),
                    "pass": r.pass_all,
                    "stats": stats,
                })
            })
            .collect();
        json!({
            "reference": self.methods.first().map(|r| r.method.label.clone()),
            "target_cells": self.target_cells,
            "rule": "equal: |mean - mean_ref| <= 2 sqrt(se^2 + se_ref^2) for every statistic, >= 2 finished replicas, none failed",
            "fastest_equal_explicit": self.fastest_explicit.map(|i| self.methods[i].method.label.clone()),
            "methods": methods,
        })
    }

    /// `ensemble.svg`: every statistic's deviation from the reference in
    /// combined standard errors (clipped at ±[`Z_CLIP`]), one line per
    /// method, with the ±2 band.
    pub fn to_svg(&self, title: &str) -> String {
        const PALETTE: [&str; 8] = [
            "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
        ];
        let n = STATS.len() as f64;
        let mut series: Vec<Series> = self
            .methods
            .iter()
            .enumerate()
            .skip(1)
            .map(|(i, r)| {
                let pts =
                    r.z.iter()
                        .enumerate()
                        .map(|(k, &z)| ((k + 1) as f64, z.clamp(-Z_CLIP, Z_CLIP)))
                        .collect();
                let mut s = Series::line(
                    &format!(
                        "{}{}",
                        r.method.label,
                        if r.pass_all { " (equal)" } else { "" }
                    ),
                    PALETTE[(i - 1) % PALETTE.len()],
                    pts,
                );
                s.markers = true;
                s
            })
            .collect();
        for (label, y) in [("+2 combined SE", 2.0), ("−2 combined SE", -2.0)] {
            series.push(Series::line(label, "#7f7f7f", vec![(1.0, y), (n, y)]));
        }
        LinePlot {
            title: title.to_string(),
            x_label: "1 v  2 S  3 t_N  4 I→H  5 H→I  6 div  7 ⟨n⟩  8 f5  9 f6  10 f7".into(),
            y_label: format!("(mean − ref) / combined SE, clipped at ±{Z_CLIP}"),
            series,
        }
        .to_svg()
    }
}

fn jnum(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_standard_error() {
        let (m, se, n) = mean_se(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(n, 4);
        assert!((m - 2.5).abs() < 1e-15);
        // s² = (2.25 + 0.25 + 0.25 + 2.25) / 3 = 5/3; se = sqrt(5/3 / 4).
        assert!((se - (5.0f64 / 12.0).sqrt()).abs() < 1e-15);
        let (m1, se1, n1) = mean_se(&[7.0]);
        assert_eq!((m1, n1), (7.0, 1));
        assert!(se1.is_nan());
        assert!(mean_se(&[]).0.is_nan());
        // Missing values are left out of an estimate.
        let e = Estimate::of(&[1.0, f64::NAN, 3.0]);
        assert_eq!((e.mean, e.n), (2.0, 2));
        assert!((e.se - 1.0).abs() < 1e-15);
    }

    #[test]
    fn combined_error_and_the_pass_rule() {
        assert!((combined_se(3.0, 4.0) - 5.0).abs() < 1e-15);
        // |a − b| = 10 against 2 × 5: equal at the boundary, not beyond.
        assert!(equal(10.0, 3.0, 0.0, 4.0));
        assert!(!equal(10.001, 3.0, 0.0, 4.0));
        assert!(equal(-9.0, 4.0, 0.0, 3.0));
        assert!(!equal(1.0, 0.0, 0.0, 0.0));
        assert!(equal(1.0, 0.0, 1.0, 0.0));
        assert!(!equal(f64::NAN, 1.0, 0.0, 1.0));
        assert!(!equal(1.0, f64::NAN, 1.0, 1.0));
    }

    #[test]
    fn rates_from_a_known_timeseries() {
        // cells 10 → 20 linearly over t ∈ [5, 15]: ∫ cells dt = 150 exactly.
        let t: Vec<f64> = (0..=10).map(|i| 5.0 + i as f64).collect();
        let cells: Vec<f64> = (0..=10).map(|i| 10.0 + i as f64).collect();
        assert!((trapezoid(&t, &cells) - 150.0).abs() < 1e-12);
        let mut sides = BTreeMap::new();
        sides.insert(4, 2.0);
        sides.insert(5, 3.0);
        sides.insert(6, 4.0);
        sides.insert(7, 1.0);
        let fin = RunFinal {
            cells: 20,
            v: 0.9,
            s: 1.1,
            divisions: 10.0,
            i_to_h: 300.0,
            h_to_i: 75.0,
            sides,
        };
        let st = run_statistics(&fin, &t, &cells, 20);
        assert_eq!(st[0], 0.9);
        assert_eq!(st[1], 1.1);
        assert_eq!(st[2], 10.0);
        assert!((st[3] - 2.0).abs() < 1e-12);
        assert!((st[4] - 0.5).abs() < 1e-12);
        assert!((st[5] - 1.0).abs() < 1e-12);
        assert!((st[6] - (8.0 + 15.0 + 24.0 + 7.0) / 10.0).abs() < 1e-12);
        assert!((st[7] - 0.3).abs() < 1e-12);
        assert!((st[8] - 0.4).abs() < 1e-12);
        assert!((st[9] - 0.1).abs() < 1e-12);
        // Below the target: no time to target.
        assert!(run_statistics(&fin, &t, &cells, 21)[2].is_nan());
        // A nonlinear series: the trapezoid of y = t² on [0, 2] with h = 1 is 3.
        assert!((trapezoid(&[0.0, 1.0, 2.0], &[0.0, 1.0, 4.0]) - 3.0).abs() < 1e-15);
    }

    #[test]
    fn methods_parse_and_the_reference_comes_first() {
        let ms = Method::parse_list("explicit:2e-3,implicit:auto:integrator.cg_tol=1e-3").unwrap();
        let labels: Vec<&str> = ms.iter().map(|m| m.label.as_str()).collect();
        assert_eq!(
            labels,
            [
                "explicit:1e-3",
                "explicit:2e-3",
                "implicit:auto:integrator.cg_tol=1e-3"
            ]
        );
        assert_eq!(ms[1].dt, Some(2e-3));
        assert_eq!(
            ms[2].overrides,
            ["integrator.kind=implicit", "integrator.cg_tol=1e-3"]
        );
        assert_eq!(ms[2].folder(), "implicit-auto-integrator.cg-tol-1e-3");
        let ms = Method::parse_list("explicit:3e-3,explicit:0.001").unwrap();
        assert_eq!(ms[0].label, "explicit:0.001");
        assert_eq!(ms.len(), 2);
        assert!(Method::parse_list("explicit:1e-3,explicit:0.001").is_err());
        assert!(Method::parse("explicit").is_err());
        assert!(Method::parse("explicit:-1").is_err());
        assert!(Method::parse("explicit:1e-3:nokey").is_err());
    }

    fn run(stats: [f64; STATS.len()], cpu: f64) -> RunStats {
        RunStats {
            status: ReplicaStatus::Finished,
            stats,
            cpu_seconds: cpu,
        }
    }

    #[test]
    fn comparison_marks_passes_and_cpu_ratios() {
        let ms = Method::parse_list("explicit:2e-3,explicit:3e-3").unwrap();
        let base = [1.0; STATS.len()];
        let shifted = |k: usize, d: f64| {
            let mut s = base;
            s[k] += d;
            s
        };
        // Reference: statistic 0 at 0.9, 1.1 (mean 1, se 0.1); others constant.
        let reference = vec![run(shifted(0, -0.1), 10.0), run(shifted(0, 0.1), 12.0)];
        // explicit:2e-3: statistic 0 at 1.1, 1.3 (mean 1.2, se 0.1): |0.2| ≤ 2·√0.02 ≈ 0.283.
        let m2 = vec![run(shifted(0, 0.1), 5.0), run(shifted(0, 0.3), 7.0)];
        // explicit:3e-3: statistic 3 off by 0.5 with zero spread on both sides.
        let m3 = vec![run(shifted(3, 0.5), 3.0), run(shifted(3, 0.5), 5.0)];
        let c = compare(&ms, &[reference, m2, m3], 100);
        assert!(c.methods[0].pass_all);
        assert!(c.methods[1].pass_all, "{:?}", c.methods[1].pass);
        assert!(!c.methods[2].pass_all);
        assert!(!c.methods[2].pass[3] && c.methods[2].pass[0]);
        assert_eq!(c.fastest_explicit, Some(1));
        assert!((c.methods[1].cpu_ratio_ref - 6.0 / 11.0).abs() < 1e-12);
        assert!((c.methods[2].cpu_ratio_fastest - 4.0 / 6.0).abs() < 1e-12);
        assert!((c.methods[1].z[0] - 0.2 / 0.02f64.sqrt()).abs() < 1e-9);
        // A failed replica makes the method fail overall, its statistics come from the rest.
        let m2f = vec![
            run(shifted(0, 0.1), 5.0),
            run(shifted(0, 0.3), 7.0),
            RunStats {
                status: ReplicaStatus::Failed("exploding step".into()),
                stats: [f64::NAN; STATS.len()],
                cpu_seconds: 1.0,
            },
        ];
        let reference = vec![run(shifted(0, -0.1), 10.0), run(shifted(0, 0.1), 12.0)];
        let c = compare(&ms[..2], &[reference, m2f], 100);
        assert!(c.methods[1].pass.iter().all(|&p| p));
        assert!(!c.methods[1].pass_all);
        assert_eq!((c.methods[1].finished, c.methods[1].failed), (2, 1));
        // The outputs name every method and statistic.
        let md = c.to_markdown("t");
        assert!(md.contains("explicit:2e-3") && md.contains("I→H per cell per τ"));
        let rc = runs_csv(&ms[..2], &[vec![run(base, 1.5)], vec![]]);
        assert_eq!(
            rc.lines().nth(1).unwrap(),
            "explicit:1e-3,0,finished,1.5,1,1,1,1,1,1,1,1,1,1"
        );
        let csv = c.to_csv();
        assert_eq!(csv.lines().count(), 3);
        assert!(csv.lines().next().unwrap().contains("f7_pass"));
        assert!(c.to_svg("t").starts_with("<svg"));
        assert_eq!(c.to_json()["methods"][1]["failed"], 1);
    }
}
