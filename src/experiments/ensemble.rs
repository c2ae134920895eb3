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
//! then the extra `KEY=VALUE` overrides ([`Method::parse`]).
//!
//! **The reference and its convergence.** Every method is judged against one
//! reference method (`--reference`, default [`REFERENCE`], explicit Euler at
//! `dt = 5e-4`). A reference is only as good as its own convergence, so the
//! reference is also run at half its step with the same replica count (its
//! *half step*, [`Method::half_step`]): a statistic whose reference differs
//! from its half step by more than 2 combined standard errors is **not
//! converged**, and no method is called equal or not on it (verdict
//! [`Verdict::Unconverged`]).
//!
//! **Per run** ([`RunStats::read`], from `summary.json`, `timeseries.csv`
//! and the ensemble's `cpu_seconds.txt`), with `t0` the first time-series
//! row's time, `T = t_end − t0` the run's duration and `C = ∫ cells dt` over
//! `[t0, t_end]` by the trapezoidal rule on the time-series rows (every
//! `run.output_every` and the final state):
//!
//! | statistic | group | definition |
//! |---|---|---|
//! | `v`, `S` | shape | final reduced volume and reduced perimeter of the central section |
//! | `t_target` | shape | `T` if the run ended with at least `run.target_cells` cells, else missing |
//! | `i_to_h_rate`, `h_to_i_rate` | rates | I→H (H→I) transitions per cell per τ: the run's count `/ C` |
//! | `division_rate` | shape | divisions per τ: the count `/ T` |
//! | `mean_sides` | shape | mean side number of the exterior faces, `Σ n f(n)` |
//! | `f5`, `f6`, `f7` | shape | fraction of exterior faces with 5, 6, 7 sides |
//!
//! its CPU seconds (user + system of the worker processes that ran it;
//! a session killed before its end is not counted, the work it redoes after
//! resuming from the checkpoint is), and the integrator's counters
//! ([`RunCounters`]: steps, mean step, rejected trial steps, CG iterations,
//! factorizations; from `summary.json`'s `integrator`).
//!
//! **Per method**: over its finished replicas, the mean and the standard
//! error `se = s / √n` (`s` with denominator `n − 1`; missing when `n < 2`).
//! Statistic by statistic ([`Verdict`]): *equal* when `|m − m_ref| ≤ 2
//! √(se² + se_ref²)` ([`equal`]) and the reference is converged in it;
//! *differs* when not equal and the reference is converged; *unconverged*
//! when the reference is not; *undefined* when neither the method nor the
//! reference has it (the time to target of runs that stop at `run.t_max`).
//! A method is equal on a group of statistics (all of them, the shape group,
//! the rates group) when every defined statistic of it is equal, at least two
//! replicas finished and none failed (a failed replica is an unstable
//! method). CPU ratios: the method's mean CPU over the reference's, over
//! that of the fastest explicit method equal on every statistic, and over
//! that of the explicit method with the largest stable step (every replica
//! finished).

use crate::analysis::plots::{LinePlot, Series};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// The default reference method: explicit Euler at dt = 5e-4 (the largest
/// step at which the published model's rearrangement rates are converged).
pub const REFERENCE: &str = "explicit:5e-4";

/// The two questions a comparison answers: the tissue's shape and growth,
/// and its rearrangement rates (the statistic the step size moves most).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Group {
    /// `v`, `S`, time to target, division rate and the side-number fractions.
    Shape,
    /// The I → H and H → I rates.
    Rates,
}

impl Group {
    /// Both groups, in table order.
    pub const ALL: [Group; 2] = [Group::Shape, Group::Rates];

    /// The group's name in tables.
    pub fn name(self) -> &'static str {
        match self {
            Group::Shape => "shape",
            Group::Rates => "rates",
        }
    }
}

/// The compared statistics, in table order: (name, description, group).
pub const STATS: [(&str, &str, Group); 10] = [
    ("v", "final v", Group::Shape),
    ("S", "final S", Group::Shape),
    ("t_target", "time to target cells [τ]", Group::Shape),
    ("i_to_h_rate", "I→H per cell per τ", Group::Rates),
    ("h_to_i_rate", "H→I per cell per τ", Group::Rates),
    ("division_rate", "divisions per τ", Group::Shape),
    ("mean_sides", "surface mean side number", Group::Shape),
    ("f5", "surface fraction of 5-gons", Group::Shape),
    ("f6", "surface fraction of 6-gons", Group::Shape),
    ("f7", "surface fraction of 7-gons", Group::Shape),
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
    /// The extra `KEY=VALUE` settings after the step.
    pub extra: Vec<String>,
    /// The run-configuration overrides this method applies (`KEY=VALUE`):
    /// the kind, the step and the extra settings.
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
        let mut extra = Vec::new();
        for e in parts {
            if !e.contains('=') {
                return Err(format!(
                    "method '{s}': '{e}' is not KEY=VALUE (extra settings follow the time step, separated by ':')"
                ));
            }
            extra.push(e.trim().to_string());
        }
        Ok(Method::new(s.to_string(), kind, dt, extra))
    }

    fn new(label: String, kind: &str, dt: Option<f64>, extra: Vec<String>) -> Method {
        let mut overrides = vec![format!("integrator.kind={kind}")];
        if let Some(x) = dt {
            overrides.push(format!("integrator.dt={x:e}"));
        }
        overrides.extend(extra.iter().cloned());
        Method {
            label,
            kind: kind.to_string(),
            dt,
            extra,
            overrides,
        }
    }

    /// The same method at half the step (the reference's convergence
    /// check): `explicit:5e-4` → `explicit:2.5e-4`. An error for a method
    /// without a step of its own (`auto`).
    pub fn half_step(&self) -> Result<Method, String> {
        let Some(dt) = self.dt else {
            return Err(format!(
                "method '{}' has no time step of its own to halve",
                self.label
            ));
        };
        let h = dt / 2.0;
        let mut label = format!("{}:{h:e}", self.kind);
        for e in &self.extra {
            label.push(':');
            label.push_str(e);
        }
        Ok(Method::new(label, &self.kind, Some(h), self.extra.clone()))
    }

    /// The methods of a comma-separated list after the `leading` ones (the
    /// reference and its half step, in that order). A listed method equal to
    /// a leading one (the same overrides) is that one; a method listed twice
    /// is an error.
    pub fn parse_list(s: &str, leading: &[Method]) -> Result<Vec<Method>, String> {
        let mut out: Vec<Method> = leading.to_vec();
        let mut listed: Vec<Method> = Vec::new();
        for item in s.split(',').filter(|x| !x.trim().is_empty()) {
            let m = Method::parse(item)?;
            if listed.iter().any(|o| o.overrides == m.overrides) {
                return Err(format!("method '{}' is given twice", m.label));
            }
            listed.push(m.clone());
            if !out.iter().any(|o| o.overrides == m.overrides) {
                out.push(m);
            }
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
    /// Cells at the end.
    pub cells: usize,
    /// Reduced volume `v` at the end.
    pub v: f64,
    /// Reduced perimeter `S` at the end.
    pub s: f64,
    /// Divisions over the run.
    pub divisions: f64,
    /// I → H transitions over the run.
    pub i_to_h: f64,
    /// H → I transitions over the run.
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
    /// It reached its end.
    Finished,
    /// It failed, for this reason.
    Failed(String),
    /// It has not finished (yet).
    Pending,
}

/// The integrator's counters of one run (NaN where the run's summary does
/// not have them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunCounters {
    /// Accepted steps.
    pub steps: f64,
    /// The run's duration over its steps.
    pub mean_dt: f64,
    /// Trial steps rejected (by the error estimate or for a failure) or
    /// retried.
    pub rejected: f64,
    /// CG iterations (on `S`, for the semi-implicit step).
    pub cg_iterations: f64,
    /// Numeric Cholesky factorizations of `S`.
    pub factorizations: f64,
}

impl RunCounters {
    /// The counters' names, in [`RunCounters::values`] order.
    pub const NAMES: [&'static str; 5] = [
        "steps",
        "mean_dt",
        "rejected",
        "cg_iterations",
        "factorizations",
    ];

    /// The counters of a run that has none (NaN each).
    pub const MISSING: RunCounters = RunCounters {
        steps: f64::NAN,
        mean_dt: f64::NAN,
        rejected: f64::NAN,
        cg_iterations: f64::NAN,
        factorizations: f64::NAN,
    };

    /// The counters in [`RunCounters::NAMES`] order.
    pub fn values(&self) -> [f64; 5] {
        [
            self.steps,
            self.mean_dt,
            self.rejected,
            self.cg_iterations,
            self.factorizations,
        ]
    }

    /// From a run's `summary.json` (its `steps` and `t`, and the
    /// `integrator` object of [`crate::sim::Simulation::integrator_summary`])
    /// and the time of its first time-series row.
    pub fn of_summary(s: &Value, t0: f64) -> RunCounters {
        let steps = num(&s["steps"]);
        let duration = num(&s["t"]) - t0;
        let i = &s["integrator"];
        RunCounters {
            steps,
            mean_dt: if steps > 0.0 {
                duration / steps
            } else {
                f64::NAN
            },
            rejected: num(&i["rejected"]),
            cg_iterations: num(&i["cg_iterations"]),
            factorizations: num(&i["factorizations"]),
        }
    }
}

/// One replica's status, statistics, CPU seconds and counters.
#[derive(Clone, Debug)]
pub struct RunStats {
    /// Finished, failed or pending.
    pub status: ReplicaStatus,
    /// The statistics, in [`STATS`] order (NaN where undefined).
    pub stats: [f64; STATS.len()],
    /// Sum of the recorded worker sessions (NaN if none was recorded).
    pub cpu_seconds: f64,
    /// The integrator's counters.
    pub counters: RunCounters,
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
        let unread = |status| RunStats {
            status,
            stats: nan,
            cpu_seconds,
            counters: RunCounters::MISSING,
        };
        let (ReplicaStatus::Finished, Some(s)) = (&status, r.summary) else {
            return unread(status);
        };
        let ts = match crate::analysis::plots::read_timeseries(&folder.join("timeseries.csv")) {
            Ok(ts) => ts,
            Err(e) => return unread(ReplicaStatus::Failed(format!("finished, but {e}"))),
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
            counters: RunCounters::of_summary(&s, t.first().copied().unwrap_or(0.0)),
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
/// `methods[i]`): its status, CPU seconds, counters and statistics.
pub fn runs_csv(methods: &[Method], runs: &[Vec<RunStats>]) -> String {
    let mut s = String::from("method,replica,status,cpu_seconds");
    for name in RunCounters::NAMES {
        let _ = write!(s, ",{name}");
    }
    for (name, _, _) in STATS {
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
            for v in x.counters.values().into_iter().chain(x.stats) {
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
    /// The mean.
    pub mean: f64,
    /// Its standard error.
    pub se: f64,
    /// The number of finite values.
    pub n: usize,
}

impl Estimate {
    /// The estimate from the finite values of `xs`.
    pub fn of(xs: &[f64]) -> Estimate {
        let finite: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
        let (mean, se, n) = mean_se(&finite);
        Estimate { mean, se, n }
    }
}

/// A method's verdict on one statistic, or on a group of them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Within 2 combined standard errors of a converged reference.
    Equal,
    /// Farther than that from a converged reference (on a group: some
    /// statistic differs, or a replica failed).
    Differs,
    /// The reference is not converged in this statistic (it differs from its
    /// half step): neither equal nor not.
    Unconverged,
    /// Neither the method nor the reference has the statistic (e.g. the time
    /// to target of runs that end at `run.t_max`); on a group: fewer than two
    /// replicas finished.
    Undefined,
}

impl Verdict {
    /// The verdict's name in tables.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Equal => "equal",
            Verdict::Differs => "differs",
            Verdict::Unconverged => "unconverged",
            Verdict::Undefined => "undefined",
        }
    }

    /// The tables' mark: ✓, ✗, `?` (reference not converged), `n/a`.
    pub fn mark(self) -> &'static str {
        match self {
            Verdict::Equal => "✓",
            Verdict::Differs => "✗",
            Verdict::Unconverged => "?",
            Verdict::Undefined => "n/a",
        }
    }

    /// The verdict on one statistic: the method's estimate `a` against the
    /// reference's `b`, with the reference's convergence (`None`: not
    /// checked, taken as converged).
    pub fn of(a: Estimate, b: Estimate, converged: Option<bool>) -> Verdict {
        if a.n == 0 && b.n == 0 {
            return Verdict::Undefined;
        }
        if converged == Some(false) {
            return Verdict::Unconverged;
        }
        if equal(a.mean, a.se, b.mean, b.se) {
            Verdict::Equal
        } else {
            Verdict::Differs
        }
    }

    /// The verdict on a group from its statistics' verdicts and the
    /// replicas: differs if a replica failed or a statistic differs; else
    /// unconverged if a statistic is; else equal with at least two finished
    /// replicas and a defined statistic.
    pub fn of_group(
        verdicts: impl Iterator<Item = Verdict>,
        finished: usize,
        failed: usize,
    ) -> Verdict {
        let vs: Vec<Verdict> = verdicts.collect();
        if failed > 0 || vs.contains(&Verdict::Differs) {
            Verdict::Differs
        } else if vs.contains(&Verdict::Unconverged) {
            Verdict::Unconverged
        } else if finished >= 2 && vs.contains(&Verdict::Equal) {
            Verdict::Equal
        } else {
            Verdict::Undefined
        }
    }
}

/// One method's aggregate and its comparison with the reference.
#[derive(Clone, Debug)]
pub struct MethodResult {
    /// The method.
    pub method: Method,
    /// Its replicas.
    pub replicas: usize,
    /// Replicas finished.
    pub finished: usize,
    /// Replicas failed.
    pub failed: usize,
    /// Replicas not finished yet.
    pub pending: usize,
    /// CPU seconds per replica.
    pub cpu: Estimate,
    /// The counters' means over the finished replicas ([`RunCounters`] order).
    pub counters: [f64; 5],
    /// Per statistic, in [`STATS`] order.
    pub stats: Vec<Estimate>,
    /// Per statistic: `(m − m_ref) / √(se² + se_ref²)` (NaN if undefined).
    pub z: Vec<f64>,
    /// Per statistic: the verdict against the reference.
    pub verdict: Vec<Verdict>,
    /// Per group ([`Group::ALL`] order): the verdict on its statistics.
    pub group_verdict: [Verdict; 2],
    /// The verdict on every statistic.
    pub overall: Verdict,
    /// Mean CPU over the reference's.
    pub cpu_ratio_ref: f64,
    /// Mean CPU over that of the fastest explicit method equal on every
    /// statistic.
    pub cpu_ratio_fastest: f64,
    /// Mean CPU over that of the explicit method with the largest stable step.
    pub cpu_ratio_stable: f64,
}

impl MethodResult {
    /// Equal on every statistic.
    pub fn pass_all(&self) -> bool {
        self.overall == Verdict::Equal
    }

    /// The verdict on `g`.
    pub fn on(&self, g: Group) -> Verdict {
        self.group_verdict[Group::ALL.iter().position(|&x| x == g).unwrap_or(0)]
    }
}

/// The cheapest methods equal to the reference on one group of statistics.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cheapest {
    /// Index of the cheapest method of any kind, explicit, and semi-implicit.
    pub any: Option<usize>,
    /// Index of the cheapest explicit method.
    pub explicit: Option<usize>,
    /// Index of the cheapest semi-implicit method.
    pub implicit: Option<usize>,
}

/// The whole comparison; `methods[0]` is the reference.
#[derive(Clone, Debug)]
pub struct Comparison {
    /// The tissue size a run stops at.
    pub target_cells: usize,
    /// Every method's result; the reference first.
    pub methods: Vec<MethodResult>,
    /// Index of the reference's half step, if it was run.
    pub check: Option<usize>,
    /// Per statistic: whether the reference is equal to its half step
    /// (`None` without a half step).
    pub converged: Vec<Option<bool>>,
    /// Index of the fastest explicit method equal on every statistic.
    pub fastest_explicit: Option<usize>,
    /// Index of the explicit method with the largest step whose replicas all
    /// finished (none failed or pending).
    pub stable_explicit: Option<usize>,
    /// Per group ([`Group::ALL`] order).
    pub cheapest: [Cheapest; 2],
}

/// Compare the methods (`runs[i]` = the replicas of `methods[i]`; the first
/// method is the reference; `check` the index of its half step, if any).
pub fn compare(
    methods: &[Method],
    runs: &[Vec<RunStats>],
    target_cells: usize,
    check: Option<usize>,
) -> Comparison {
    let aggregate = |m: &Method, rs: &[RunStats]| {
        let fin: Vec<&RunStats> = rs
            .iter()
            .filter(|r| r.status == ReplicaStatus::Finished)
            .collect();
        let stats: Vec<Estimate> = (0..STATS.len())
            .map(|k| Estimate::of(&fin.iter().map(|r| r.stats[k]).collect::<Vec<_>>()))
            .collect();
        let counters: [f64; 5] = std::array::from_fn(|k| {
            Estimate::of(
                &fin.iter()
                    .map(|r| r.counters.values()[k])
                    .collect::<Vec<_>>(),
            )
            .mean
        });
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
            counters,
            stats,
            z: Vec::new(),
            verdict: Vec::new(),
            group_verdict: [Verdict::Undefined; 2],
            overall: Verdict::Undefined,
            cpu_ratio_ref: f64::NAN,
            cpu_ratio_fastest: f64::NAN,
            cpu_ratio_stable: f64::NAN,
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
            check: None,
            converged: vec![None; STATS.len()],
            fastest_explicit: None,
            stable_explicit: None,
            cheapest: Default::default(),
        };
    };
    let check = check.filter(|&i| i > 0 && i < out.len());
    let converged: Vec<Option<bool>> = (0..STATS.len())
        .map(|k| {
            check.map(|i| {
                let (a, b) = (out[i].stats[k], reference.stats[k]);
                (a.n == 0 && b.n == 0) || equal(a.mean, a.se, b.mean, b.se)
            })
        })
        .collect();
    for r in &mut out {
        r.z = (0..STATS.len())
            .map(|k| {
                let (a, b) = (r.stats[k], reference.stats[k]);
                (a.mean - b.mean) / combined_se(a.se, b.se)
            })
            .collect();
        r.verdict = (0..STATS.len())
            .map(|k| Verdict::of(r.stats[k], reference.stats[k], converged[k]))
            .collect();
        let (fin, failed) = (r.finished, r.failed);
        let verdicts = &r.verdict;
        r.group_verdict = Group::ALL.map(|g| {
            Verdict::of_group(
                STATS
                    .iter()
                    .zip(verdicts)
                    .filter(|((_, _, sg), _)| *sg == g)
                    .map(|(_, &v)| v),
                fin,
                failed,
            )
        });
        r.overall = Verdict::of_group(r.verdict.iter().copied(), fin, failed);
        r.cpu_ratio_ref = r.cpu.mean / reference.cpu.mean;
    }
    let explicit = |r: &MethodResult| r.method.kind == "explicit" && r.cpu.mean.is_finite();
    let cheapest_where = |keep: &dyn Fn(&MethodResult) -> bool| {
        out.iter()
            .enumerate()
            .filter(|(_, r)| keep(r) && r.cpu.mean.is_finite())
            .min_by(|a, b| a.1.cpu.mean.total_cmp(&b.1.cpu.mean))
            .map(|(i, _)| i)
    };
    let fastest_explicit = cheapest_where(&|r| explicit(r) && r.pass_all());
    let stable_explicit = out
        .iter()
        .enumerate()
        .filter(|(_, r)| {
            explicit(r)
                && r.method.dt.is_some()
                && r.failed == 0
                && r.pending == 0
                && r.finished > 0
        })
        .max_by(|a, b| {
            a.1.method
                .dt
                .unwrap_or(0.0)
                .total_cmp(&b.1.method.dt.unwrap_or(0.0))
        })
        .map(|(i, _)| i);
    let cheapest = Group::ALL.map(|g| Cheapest {
        any: cheapest_where(&|r| r.on(g) == Verdict::Equal),
        explicit: cheapest_where(&|r| explicit(r) && r.on(g) == Verdict::Equal),
        implicit: cheapest_where(&|r| r.method.kind != "explicit" && r.on(g) == Verdict::Equal),
    });
    let ratio_to =
        |b: Option<usize>, r: &MethodResult| b.map_or(f64::NAN, |b| r.cpu.mean / out[b].cpu.mean);
    let ratios: Vec<(f64, f64)> = out
        .iter()
        .map(|r| (ratio_to(fastest_explicit, r), ratio_to(stable_explicit, r)))
        .collect();
    for (r, (fastest, stable)) in out.iter_mut().zip(ratios) {
        r.cpu_ratio_fastest = fastest;
        r.cpu_ratio_stable = stable;
    }
    Comparison {
        target_cells,
        methods: out,
        check,
        converged,
        fastest_explicit,
        stable_explicit,
        cheapest,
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
    /// The label of method `i` (empty for none).
    fn label(&self, i: Option<usize>) -> String {
        i.map(|i| self.methods[i].method.label.clone())
            .unwrap_or_default()
    }

    /// `ensemble.csv`: one row per method.
    pub fn to_csv(&self) -> String {
        let mut s = String::from(
            "method,kind,dt,replicas,finished,failed,pending,cpu_mean,cpu_se,cpu_ratio_ref,cpu_ratio_fastest_explicit,cpu_ratio_stable_explicit",
        );
        for name in RunCounters::NAMES {
            let _ = write!(s, ",{name}_mean");
        }
        s.push_str(",verdict,shape_verdict,rates_verdict");
        for (name, _, _) in STATS {
            let _ = write!(s, ",{name}_mean,{name}_se,{name}_n,{name}_z,{name}_verdict");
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
                csv_num(r.cpu_ratio_stable),
            );
            for c in r.counters {
                let _ = write!(s, ",{}", csv_num(c));
            }
            let _ = write!(
                s,
                ",{},{},{}",
                r.overall.name(),
                r.group_verdict[0].name(),
                r.group_verdict[1].name()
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
                    r.verdict[k].name()
                );
            }
            s.push('\n');
        }
        s
    }

    /// `ensemble.md`: statistics as rows, methods as columns; ✓ equal to
    /// the reference within 2 combined standard errors, ✗ not, `?` the
    /// reference not converged in the statistic, `n/a` undefined.
    pub fn to_markdown(&self, title: &str) -> String {
        let mut s = format!("### {title}\n\n");
        let reference = self.label(Some(0).filter(|_| !self.methods.is_empty()));
        let _ = writeln!(
            s,
            "Mean ± standard error over the finished replicas; ✓ = within 2 combined standard errors \
             of the reference ({}), ✗ = not, ? = the reference is not converged in this statistic \
             (it differs from its half step{}), n/a = defined for no run. Target: {} cells.\n",
            if reference.is_empty() { "none" } else { &reference },
            match self.check {
                Some(i) => format!(", {}, by more than 2 combined standard errors", self.label(Some(i))),
                None => ": not checked".into(),
            },
            self.target_cells
        );
        s.push_str("| statistic | reference converged |");
        for r in &self.methods {
            let _ = write!(s, " {} |", r.method.label);
        }
        s.push_str("\n|---|---|");
        for _ in &self.methods {
            s.push_str("---|");
        }
        s.push('\n');
        let row = |s: &mut String, name: &str, conv: &str, f: &dyn Fn(&MethodResult) -> String| {
            let _ = write!(s, "| {name} | {conv} |");
            for r in &self.methods {
                let _ = write!(s, " {} |", f(r));
            }
            s.push('\n');
        };
        row(&mut s, "replicas finished / failed / pending", "", &|r| {
            format!("{} / {} / {}", r.finished, r.failed, r.pending)
        });
        for (k, (_, desc, _)) in STATS.iter().enumerate() {
            let conv = match self.converged[k] {
                None => "not checked",
                Some(true) => "yes",
                Some(false) => "**no**",
            };
            row(&mut s, desc, conv, &|r| {
                let e = r.stats[k];
                format!("{} ± {} {}", sig(e.mean), sig(e.se), r.verdict[k].mark())
            });
        }
        row(&mut s, "mean step", "", &|r| sig(r.counters[1]));
        row(&mut s, "steps; rejected trials", "", &|r| {
            format!("{}; {}", sig(r.counters[0]), sig(r.counters[2]))
        });
        row(&mut s, "CG iterations; factorizations", "", &|r| {
            format!("{}; {}", sig(r.counters[3]), sig(r.counters[4]))
        });
        row(&mut s, "CPU seconds per replica", "", &|r| {
            format!("{} ± {}", sig(r.cpu.mean), sig(r.cpu.se))
        });
        row(&mut s, "CPU / reference", "", &|r| sig(r.cpu_ratio_ref));
        row(&mut s, "CPU / fastest equal explicit", "", &|r| {
            sig(r.cpu_ratio_fastest)
        });
        row(&mut s, "CPU / largest stable explicit", "", &|r| {
            sig(r.cpu_ratio_stable)
        });
        for (gi, g) in Group::ALL.iter().enumerate() {
            row(
                &mut s,
                &format!("verdict on the {} statistics", g.name()),
                "",
                &|r| r.group_verdict[gi].name().to_string(),
            );
        }
        row(&mut s, "**verdict on every statistic**", "", &|r| {
            format!("**{}**", r.overall.name())
        });
        s.push('\n');
        let name = |i: Option<usize>| match i {
            Some(i) => self.methods[i].method.label.clone(),
            None => "none".into(),
        };
        let _ = writeln!(
            s,
            "Largest stable explicit step: {}. Fastest explicit method equal on every statistic: {}.",
            name(self.stable_explicit),
            name(self.fastest_explicit)
        );
        for (gi, g) in Group::ALL.iter().enumerate() {
            let c = &self.cheapest[gi];
            let _ = writeln!(
                s,
                "Cheapest equal on the {} statistics: {} (explicit: {}; semi-implicit: {}).",
                g.name(),
                name(c.any),
                name(c.explicit),
                name(c.implicit)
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
                    .map(|(k, (name, _, g))| {
                        let e = r.stats[k];
                        (
                            name.to_string(),
                            json!({"mean": jnum(e.mean), "se": jnum(e.se), "n": e.n,
                                   "z": jnum(r.z[k]), "verdict": r.verdict[k].name(),
                                   "group": g.name()}),
                        )
                    })
                    .collect();
                let counters: serde_json::Map<String, Value> = RunCounters::NAMES
                    .iter()
                    .zip(r.counters)
                    .map(|(n, x)| (n.to_string(), jnum(x)))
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
                    "cpu_ratio_stable_explicit": jnum(r.cpu_ratio_stable),
                    "counters": counters,
                    "verdict": r.overall.name(),
                    "shape_verdict": r.group_verdict[0].name(),
                    "rates_verdict": r.group_verdict[1].name(),
                    "stats": stats,
                })
            })
            .collect();
        let converged: serde_json::Map<String, Value> = STATS
            .iter()
            .zip(&self.converged)
            .map(|((name, _, _), c)| (name.to_string(), json!(c)))
            .collect();
        let opt = |i: Option<usize>| i.map(|i| self.methods[i].method.label.clone());
        let cheapest: serde_json::Map<String, Value> = Group::ALL
            .iter()
            .zip(&self.cheapest)
            .map(|(g, c)| {
                (
                    g.name().to_string(),
                    json!({"any": opt(c.any), "explicit": opt(c.explicit), "implicit": opt(c.implicit)}),
                )
            })
            .collect();
        json!({
            "reference": self.methods.first().map(|r| r.method.label.clone()),
            "reference_half_step": opt(self.check),
            "reference_converged": converged,
            "target_cells": self.target_cells,
            "rule": "equal: |mean - mean_ref| <= 2 sqrt(se^2 + se_ref^2) with the reference converged (equal to its half step); a method is equal on a group of statistics when every defined one is equal, >= 2 replicas finished and none failed",
            "fastest_equal_explicit": opt(self.fastest_explicit),
            "largest_stable_explicit": opt(self.stable_explicit),
            "cheapest_equal": cheapest,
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
                    &format!("{} ({})", r.method.label, r.overall.name()),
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
    fn methods_parse_after_the_reference_and_its_half_step() {
        let reference = Method::parse(REFERENCE).unwrap();
        let half = reference.half_step().unwrap();
        assert_eq!(half.label, "explicit:2.5e-4");
        assert_eq!(half.dt, Some(2.5e-4));
        assert_eq!(
            half.overrides,
            ["integrator.kind=explicit", "integrator.dt=2.5e-4"]
        );
        let leading = [reference.clone(), half.clone()];
        let ms = Method::parse_list(
            "explicit:2e-3,implicit:auto:integrator.error_tol=1e-4,explicit:0.00025",
            &leading,
        )
        .unwrap();
        let labels: Vec<&str> = ms.iter().map(|m| m.label.as_str()).collect();
        assert_eq!(
            labels,
            [
                "explicit:5e-4",
                "explicit:2.5e-4",
                "explicit:2e-3",
                "implicit:auto:integrator.error_tol=1e-4"
            ]
        );
        assert_eq!(
            ms[3].overrides,
            ["integrator.kind=implicit", "integrator.error_tol=1e-4"]
        );
        assert_eq!(ms[3].folder(), "implicit-auto-integrator.error-tol-1e-4");
        assert!(ms[3].half_step().is_err());
        // Extra settings are kept by the half step.
        let m = Method::parse("implicit:1e-3:integrator.dt_max=2e-3").unwrap();
        let h = m.half_step().unwrap();
        assert_eq!(h.label, "implicit:5e-4:integrator.dt_max=2e-3");
        assert_eq!(h.overrides[2], "integrator.dt_max=2e-3");
        assert!(Method::parse_list("explicit:1e-3,explicit:0.001", &leading).is_err());
        assert!(Method::parse("explicit").is_err());
        assert!(Method::parse("explicit:-1").is_err());
        assert!(Method::parse("explicit:1e-3:nokey").is_err());
    }

    fn run(stats: [f64; STATS.len()], cpu: f64) -> RunStats {
        RunStats {
            status: ReplicaStatus::Finished,
            stats,
            cpu_seconds: cpu,
            counters: RunCounters {
                steps: 100.0,
                mean_dt: 1e-3,
                rejected: 0.0,
                cg_iterations: 0.0,
                factorizations: 0.0,
            },
        }
    }

    fn shifted(k: usize, d: f64) -> [f64; STATS.len()] {
        let mut s = [1.0; STATS.len()];
        s[k] += d;
        s
    }

    #[test]
    fn comparison_gives_verdicts_and_cpu_ratios() {
        let ms = Method::parse_list(
            "explicit:2e-3,explicit:3e-3",
            &[Method::parse("explicit:1e-3").unwrap()],
        )
        .unwrap();
        // Reference: statistic 0 at 0.9, 1.1 (mean 1, se 0.1); others constant.
        let reference = vec![run(shifted(0, -0.1), 10.0), run(shifted(0, 0.1), 12.0)];
        // explicit:2e-3: statistic 0 at 1.1, 1.3 (mean 1.2, se 0.1): |0.2| ≤ 2·√0.02 ≈ 0.283.
        let m2 = vec![run(shifted(0, 0.1), 5.0), run(shifted(0, 0.3), 7.0)];
        // explicit:3e-3: statistic 3 (a rate) off by 0.5 with zero spread on both sides.
        let m3 = vec![run(shifted(3, 0.5), 3.0), run(shifted(3, 0.5), 5.0)];
        let c = compare(&ms, &[reference, m2, m3], 100, None);
        assert!(c.converged.iter().all(Option::is_none));
        assert!(c.methods[0].pass_all());
        assert!(c.methods[1].pass_all(), "{:?}", c.methods[1].verdict);
        assert!(!c.methods[2].pass_all());
        assert_eq!(c.methods[2].verdict[3], Verdict::Differs);
        assert_eq!(c.methods[2].verdict[0], Verdict::Equal);
        // The rate is off, the shape statistics are equal.
        assert_eq!(c.methods[2].on(Group::Shape), Verdict::Equal);
        assert_eq!(c.methods[2].on(Group::Rates), Verdict::Differs);
        assert_eq!(c.cheapest[0].any, Some(2));
        assert_eq!(c.cheapest[1].any, Some(1));
        assert_eq!(c.cheapest[1].implicit, None);
        assert_eq!(c.fastest_explicit, Some(1));
        assert_eq!(c.stable_explicit, Some(2));
        assert!((c.methods[1].cpu_ratio_ref - 6.0 / 11.0).abs() < 1e-12);
        assert!((c.methods[2].cpu_ratio_fastest - 4.0 / 6.0).abs() < 1e-12);
        assert!((c.methods[1].cpu_ratio_stable - 6.0 / 4.0).abs() < 1e-12);
        assert!((c.methods[1].z[0] - 0.2 / 0.02f64.sqrt()).abs() < 1e-9);
        // A failed replica makes the method differ, its statistics come
        // from the rest; it is not stable.
        let m2f = vec![
            run(shifted(0, 0.1), 5.0),
            run(shifted(0, 0.3), 7.0),
            RunStats {
                status: ReplicaStatus::Failed("exploding step".into()),
                stats: [f64::NAN; STATS.len()],
                cpu_seconds: 1.0,
                counters: RunCounters::MISSING,
            },
        ];
        let reference = vec![run(shifted(0, -0.1), 10.0), run(shifted(0, 0.1), 12.0)];
        let c = compare(&ms[..2], &[reference, m2f], 100, None);
        assert!(c.methods[1].verdict.iter().all(|&v| v == Verdict::Equal));
        assert_eq!(c.methods[1].overall, Verdict::Differs);
        assert_eq!((c.methods[1].finished, c.methods[1].failed), (2, 1));
        assert_eq!(c.stable_explicit, Some(0));
        // The outputs name every method and statistic.
        let md = c.to_markdown("t");
        assert!(md.contains("explicit:2e-3") && md.contains("I→H per cell per τ"));
        let rc = runs_csv(&ms[..2], &[vec![run([1.0; STATS.len()], 1.5)], vec![]]);
        assert_eq!(
            rc.lines().nth(1).unwrap(),
            "explicit:1e-3,0,finished,1.5,100,0.001,0,0,0,1,1,1,1,1,1,1,1,1,1"
        );
        let csv = c.to_csv();
        assert_eq!(csv.lines().count(), 3);
        assert!(csv.lines().next().unwrap().contains("f7_verdict"));
        assert!(c.to_svg("t").starts_with("<svg"));
        assert_eq!(c.to_json()["methods"][1]["failed"], 1);
    }

    /// A statistic in which the reference differs from its half step is
    /// marked unconverged for every method, whether it equals the reference
    /// or not; a statistic no run has is undefined and leaves the verdict to
    /// the others.
    #[test]
    fn an_unconverged_reference_decides_nothing_on_that_statistic() {
        let reference = Method::parse("explicit:4e-3").unwrap();
        let half = reference.half_step().unwrap();
        let ms = Method::parse_list("implicit:auto", &[reference, half]).unwrap();
        let with_nan_target = |mut s: [f64; STATS.len()]| {
            s[2] = f64::NAN;
            s
        };
        // Reference: rate (statistic 3) 1.0 ± 0.01; half step 1.5 ± 0.01 (z ≈ 35).
        let spread = |k: usize, m: f64| {
            vec![
                run(with_nan_target(shifted(k, m - 1.01)), 1.0),
                run(with_nan_target(shifted(k, m - 0.99)), 1.0),
            ]
        };
        let runs = [spread(3, 1.0), spread(3, 1.5), spread(3, 1.5)];
        let c = compare(&ms, &runs, 100, Some(1));
        assert_eq!(c.check, Some(1));
        assert_eq!(c.converged[3], Some(false));
        assert_eq!(c.converged[0], Some(true));
        // The time to target is defined for no run.
        assert_eq!(c.converged[2], Some(true));
        for r in &c.methods {
            assert_eq!(r.verdict[3], Verdict::Unconverged, "{}", r.method.label);
            assert_eq!(r.verdict[2], Verdict::Undefined);
            assert_eq!(r.on(Group::Rates), Verdict::Unconverged);
            assert_eq!(r.on(Group::Shape), Verdict::Equal);
            assert_eq!(r.overall, Verdict::Unconverged);
            assert!(!r.pass_all());
        }
        assert_eq!(c.cheapest[1], Cheapest::default());
        assert_eq!(c.cheapest[0].implicit, Some(2));
        let md = c.to_markdown("t");
        assert!(md.contains("| I→H per cell per τ | **no** |"), "{md}");
        assert!(md.contains("1.500 ± 0.01000 ?"), "{md}");
        assert!(md.contains("n/a"));
        let j = c.to_json();
        assert_eq!(j["reference_half_step"], "explicit:2e-3");
        assert_eq!(j["reference_converged"]["i_to_h_rate"], false);
        assert_eq!(
            j["methods"][2]["stats"]["i_to_h_rate"]["verdict"],
            "unconverged"
        );
    }

    #[test]
    fn counters_come_from_the_summary() {
        let s = json!({"steps": 200, "t": 3.0, "step_retries": 0,
            "integrator": {"rejected": 7, "cg_iterations": 1234, "factorizations": 0}});
        let c = RunCounters::of_summary(&s, 1.0);
        assert_eq!(c.values(), [200.0, 0.01, 7.0, 1234.0, 0.0]);
        let c = RunCounters::of_summary(&json!({"steps": 0, "t": 0.0}), 0.0);
        assert!(c.mean_dt.is_nan() && c.rejected.is_nan());
    }
}
