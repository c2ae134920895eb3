//! The paper's study as a report a reader can check: reads the collected
//! tables of the five sets of `validation/paper/` (each set's `runs.csv`,
//! `collected.csv` and `sides.csv`, as `spheroid collect` writes them; they
//! describe their own parameters, so the sweep files are not read), draws the
//! plots in the paper's layout and writes `docs/validation.md` with every
//! published statement checked, pass or fail, with its numbers.
//!
//! `cargo run --release --example paper_report -- RESULTS DOC`
//! (RESULTS = `validation/results/paper`, DOC = `docs/validation.md`; see
//! `validation/paper/collect.sh`, which collects the sweeps first).

use spheroid::analysis::plots::{LinePlot, Series};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The sets of the study, in the order of the report.
const SETS: [&str; 5] = ["gamma1", "gamma_half", "gamma2", "uniform", "sigma"];
/// Replicas the study asks for at every point.
const REPLICAS: usize = 8;
/// The cells every run grows to.
const TARGET_CELLS: f64 = 2000.0;
/// Two means are "equal" when they differ by at most this many combined
/// standard errors, and one is "larger" when it exceeds the other by more.
const Z_EQUAL: f64 = 2.0;
/// How close a mean must come to a value the paper reads off its figures
/// ("v ≈ 0.89"): the paper gives two digits, so half a unit of the second
/// digit plus the spread of a plot read by eye.
const READ_OFF_TOLERANCE: f64 = 0.015;

const PALETTE: [&str; 6] = [
    "#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b",
];

type Error = Box<dyn std::error::Error>;

/// A plot's curve: its label and `(x, the statistic at x)` where a point has runs.
type Curve = (String, Vec<(f64, Option<Stat>)>);

/// One CSV table: its header and rows.
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn read(path: &Path) -> Result<Table, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut lines = text.lines().map(split_csv);
        let header = lines
            .next()
            .ok_or_else(|| format!("{}: empty", path.display()))?;
        Ok(Table {
            header,
            rows: lines.collect(),
        })
    }
    fn col(&self, name: &str) -> Result<usize, Error> {
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| format!("no column '{name}'").into())
    }
}

/// The fields of one CSV line (quoted fields may hold commas).
fn split_csv(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            (c, _) => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// The parameters that tell the study's points apart.
#[derive(Clone, Debug, PartialEq, PartialOrd)]
struct Params {
    gamma: f64,
    lni: f64,
    lambda: f64,
    profile: String,
    sigma: f64,
}

impl Params {
    fn key(&self) -> String {
        format!(
            "Γ = {}, Γ_LNI = {}, λ = {}, {}, σ = {}",
            frac(self.gamma),
            frac(self.lni),
            self.lambda,
            self.profile,
            self.sigma
        )
    }
    fn is(&self, gamma: f64, lni: f64, lambda: f64, profile: &str, sigma: f64) -> bool {
        close(self.gamma, gamma)
            && close(self.lni, lni)
            && close(self.lambda, lambda)
            && self.profile == profile
            && close(self.sigma, sigma)
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9 * (1.0 + b.abs())
}

/// 1/9 and 1/2 as fractions, other values as they are.
fn frac(x: f64) -> String {
    if close(x, 1.0 / 9.0) {
        "1/9".into()
    } else if close(x, 0.5) {
        "1/2".into()
    } else {
        format!("{x}")
    }
}

/// Mean, standard deviation and standard error of the mean.
#[derive(Clone, Copy, Debug)]
struct Stat {
    n: usize,
    mean: f64,
    sd: f64,
    se: f64,
}

fn stat(xs: &[f64]) -> Stat {
    let n = xs.len();
    let mean = xs.iter().sum::<f64>() / n.max(1) as f64;
    let sd = if n > 1 {
        (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        f64::NAN
    };
    Stat {
        n,
        mean: if n == 0 { f64::NAN } else { mean },
        sd,
        se: sd / (n as f64).sqrt(),
    }
}

/// `(a − b)` in combined standard errors.
fn z(a: Stat, b: Stat) -> f64 {
    (a.mean - b.mean) / (a.se * a.se + b.se * b.se).sqrt()
}

/// The finished runs of one point.
#[derive(Clone, Debug)]
struct Point {
    set: &'static str,
    params: Params,
    /// Final measures of each finished replica, by column name.
    runs: Vec<BTreeMap<String, f64>>,
    /// Runs of the point that exist in the sweep (finished or not).
    planned: usize,
    /// `f(n)` of the surface, point mean (from `sides.csv`).
    sides: BTreeMap<usize, (f64, f64)>,
}

impl Point {
    /// Whether all `REPLICAS` replicas of the point have finished.
    fn complete(&self) -> bool {
        self.runs.len() >= REPLICAS
    }

    fn stat(&self, m: &str) -> Stat {
        let xs: Vec<f64> = self
            .runs
            .iter()
            .filter_map(|r| r.get(m).copied())
            .filter(|x| x.is_finite())
            .collect();
        stat(&xs)
    }
}

fn num(s: &str) -> f64 {
    s.parse().unwrap_or(f64::NAN)
}

/// Every point of every set under `results`.
fn read_points(results: &Path) -> Result<Vec<Point>, Error> {
    let mut points: Vec<Point> = Vec::new();
    for set in SETS {
        let dir = results.join(set);
        if !dir.join("runs.csv").exists() {
            continue;
        }
        let runs = Table::read(&dir.join("runs.csv"))?;
        let c = |n: &str| runs.col(n);
        let (cg, cl, cla, cp, cs) = (
            c("mechanics.gamma_surface")?,
            c("mechanics.gamma_lni")?,
            c("proliferation.lambda")?,
            c("proliferation.profile")?,
            c("activity.sigma")?,
        );
        let (cstatus, cpoint) = (c("status")?, c("point")?);
        let measures = [
            "v",
            "S",
            "S6_mean",
            "cells",
            "t",
            "divisions",
            "i_to_h",
            "h_to_i",
            "cpu_seconds",
        ];
        let mcols: Vec<(&str, usize)> = measures
            .iter()
            .map(|m| Ok((*m, c(m)?)))
            .collect::<Result<_, Error>>()?;
        let mut by_name: BTreeMap<String, usize> = BTreeMap::new();
        for row in &runs.rows {
            let name = row[cpoint].clone();
            let params = Params {
                gamma: num(&row[cg]),
                lni: num(&row[cl]),
                lambda: num(&row[cla]),
                profile: row[cp].clone(),
                sigma: num(&row[cs]),
            };
            let i = *by_name.entry(name).or_insert_with(|| {
                points.push(Point {
                    set,
                    params: params.clone(),
                    runs: Vec::new(),
                    planned: 0,
                    sides: BTreeMap::new(),
                });
                points.len() - 1
            });
            points[i].planned += 1;
            if row[cstatus] == "finished" {
                let vals = mcols
                    .iter()
                    .map(|(m, k)| (m.to_string(), num(&row[*k])))
                    .collect();
                points[i].runs.push(vals);
            }
        }
        // f(n) of each point from sides.csv, joined by the point's folder name.
        if let Ok(sides) = Table::read(&dir.join("sides.csv")) {
            let (sp, sn, sm, ss) = (
                sides.col("point")?,
                sides.col("n")?,
                sides.col("f_mean")?,
                sides.col("f_std")?,
            );
            for row in &sides.rows {
                if let Some(&i) = by_name.get(&row[sp]) {
                    let n: usize = row[sn].parse()?;
                    points[i].sides.insert(n, (num(&row[sm]), num(&row[ss])));
                }
            }
        }
    }
    Ok(points)
}

struct Report {
    points: Vec<Point>,
    md: String,
    plots: PathBuf,
    /// The plots' folder as the document links it.
    plots_link: String,
    /// Each statement and whether it holds (`None`: not checked yet).
    verdicts: Vec<(String, Option<bool>)>,
}

impl Report {
    fn find(&self, gamma: f64, lni: f64, lambda: f64, profile: &str, sigma: f64) -> Option<&Point> {
        self.points
            .iter()
            .find(|p| p.params.is(gamma, lni, lambda, profile, sigma) && !p.runs.is_empty())
    }

    fn fmt(s: Stat) -> String {
        match s.n {
            0 => "—".into(),
            1 => format!("{:.3} (one run)", s.mean),
            _ => format!("{:.3} ± {:.3} ({:.3})", s.mean, s.se, s.sd),
        }
    }

    /// Mean ± standard error with no decimals (`—` without runs).
    fn fmt0(s: Stat) -> String {
        match s.n {
            0 => "—".into(),
            1 => format!("{:.0}", s.mean),
            _ => format!("{:.0} ± {:.0}", s.mean, s.se),
        }
    }

    /// A line plot of measure `m` against `x`, one curve per entry of `curves`.
    fn plot(
        &mut self,
        file: &str,
        title: &str,
        x_label: &str,
        m: &str,
        curves: Vec<Curve>,
    ) -> Result<(), Error> {
        let series = curves
            .into_iter()
            .enumerate()
            .map(|(k, (label, pts))| {
                let pts: Vec<(f64, Stat)> = pts
                    .into_iter()
                    .filter_map(|(x, s)| s.map(|s| (x, s)))
                    .filter(|(_, s)| s.n > 0)
                    .collect();
                Series {
                    label,
                    colour: PALETTE[k % PALETTE.len()].into(),
                    points: pts.iter().map(|&(x, s)| (x, s.mean)).collect(),
                    errors: Some(
                        pts.iter()
                            .map(|&(_, s)| if s.se.is_finite() { s.se } else { 0.0 })
                            .collect(),
                    ),
                    markers: true,
                }
            })
            .collect();
        let plot = LinePlot {
            title: title.into(),
            x_label: x_label.into(),
            y_label: m.into(),
            series,
        };
        std::fs::write(self.plots.join(file), plot.to_svg())?;
        let _ = writeln!(self.md, "![{title}]({}/{file})\n", self.plots_link);
        Ok(())
    }

    fn verdict(&mut self, statement: &str, pass: Option<bool>, detail: &str) {
        let word = match pass {
            Some(true) => "**pass**",
            Some(false) => "**fail**",
            None => "**not checked** (a point it needs has fewer than two finished runs)",
        };
        let _ = writeln!(self.md, "- {statement}: {word}. {detail}\n");
        self.verdicts.push((statement.to_string(), pass));
    }

    fn table(&mut self, pts: &[&Point]) {
        self.md.push_str("| point | R | v | S | S6 | t at 2000 cells | CPU s per run |\n| --- | --- | --- | --- | --- | --- | --- |\n");
        for p in pts {
            let _ = writeln!(
                self.md,
                "| {} | {}/{} | {} | {} | {} | {} | {} |",
                p.params.key(),
                p.runs.len(),
                p.planned,
                Self::fmt(p.stat("v")),
                Self::fmt(p.stat("S")),
                Self::fmt(p.stat("S6_mean")),
                Self::fmt0(p.stat("t")),
                Self::fmt0(p.stat("cpu_seconds")),
            );
        }
        self.md.push('\n');
    }
}

const EXP: &str = "exponential";
const UNI: &str = "uniform";
const NINTH: f64 = 1.0 / 9.0;

fn main() -> Result<(), Error> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (results, doc) = match args.as_slice() {
        [r, d] => (PathBuf::from(r), PathBuf::from(d)),
        _ => return Err("usage: paper_report RESULTS_DIR DOC.md".into()),
    };
    let points = read_points(&results)?;
    if points.is_empty() {
        return Err(format!("{}: no set's runs.csv found", results.display()).into());
    }
    let plots = results.join("report");
    std::fs::create_dir_all(&plots)?;
    let doc_dir = doc.parent().unwrap_or(Path::new("."));
    let plots_link = relative(&plots, doc_dir);
    let mut r = Report {
        points,
        md: String::new(),
        plots,
        plots_link: plots_link.clone(),
        verdicts: Vec::new(),
    };
    intro(&mut r, &results);
    lambda_curves(&mut r)?;
    gamma_bars(&mut r)?;
    profiles(&mut r)?;
    fluctuations(&mut r)?;
    statements(&mut r);
    pictures(&mut r, &results, doc_dir);
    cost(&mut r);
    // The verdicts' summary goes right after the introduction.
    let count = |want: Option<bool>| r.verdicts.iter().filter(|v| v.1 == want).count();
    let passed = count(Some(true));
    let short = !r.points.iter().all(Point::complete);
    let mut summary = format!(
        "**The published statements: {passed} pass, {} fail, {} not checked yet** (details below, in [the published statements, checked](#the-published-statements-checked)).{}",
        count(Some(false)),
        count(None),
        if short {
            format!(" A verdict on points with fewer than {REPLICAS} finished replicas is provisional.")
        } else {
            String::new()
        },
    );
    for (s, p) in &r.verdicts {
        let word = match p {
            Some(true) => "pass",
            Some(false) => "fail",
            None => "not checked",
        };
        let _ = write!(summary, "\n- {word}: {s}");
    }
    let md = r.md.replace("{{SUMMARY}}", &summary);
    std::fs::write(&doc, md)?;
    eprintln!(
        "{}: {passed} of {} statements pass",
        doc.display(),
        r.verdicts.len()
    );
    Ok(())
}

/// `path` relative to `from` (both under the repository), with `/`.
fn relative(path: &Path, from: &Path) -> String {
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let (p, f) = (abs(path), abs(from));
    let common = p
        .components()
        .zip(f.components())
        .take_while(|(a, b)| a == b)
        .count();
    let ups = f.components().count() - common;
    let mut out: Vec<String> = vec!["..".into(); ups];
    out.extend(
        p.components()
            .skip(common)
            .map(|c| c.as_os_str().to_string_lossy().into_owned()),
    );
    out.join("/")
}

fn intro(r: &mut Report, results: &Path) {
    let finished: usize = r.points.iter().map(|p| p.runs.len()).sum();
    let planned: usize = r.points.iter().map(|p| p.planned).sum();
    let complete = r.points.iter().filter(|p| p.complete()).count();
    let below: Vec<f64> = r
        .points
        .iter()
        .flat_map(|p| p.runs.iter().filter_map(|x| x.get("cells").copied()))
        .filter(|&c| c < TARGET_CELLS)
        .collect();
    let _ = write!(
        r.md,
        "# Validation: the paper's study reproduced\n\n\
         *This file is written by `validation/paper/collect.sh` (the report program\n\
         `validation/paper/report.rs`) from the collected tables in\n\
         `{}/`; do not edit it by hand.*\n\n\
         The study of the paper this model comes from (U. Železnik, M. Krajnc and T. Sarkar,\n\
         *Tissue-Intrinsic Shape Mechanics in Growing Pre-Migratory Tumor Spheroids*,\n\
         arXiv:2408.07551), run with this simulator: every run grows from a generated, relaxed\n\
         50-cell aggregate ([model.md §9](model.md#9-the-relaxed-start)) to 2000 cells, with the\n\
         published parameters ([configuration.md](configuration.md): κ_V = 100, k0 = 0.01,\n\
         explicit Euler at dt = 10⁻³, the original code's cleavage-plane rule), {REPLICAS}\n\
         replicas per point (the paper averaged 50). The five sets are the sweep files of\n\
         `validation/paper/` ([studies.md](studies.md) explains sweeps):\n\n\
         | set | points |\n| --- | --- |\n\
         | `gamma1` | Γ = 1, Γ_LNI ∈ {{1/9, 9}} × λ ∈ {{1, 2, 3, 4, 6}}, exponential profile |\n\
         | `gamma_half` | Γ = 1/2, Γ_LNI ∈ {{1/9, 9}} × λ ∈ {{1, 2, 4, 6}} |\n\
         | `gamma2` | Γ = 2 at (Γ_LNI, λ) = (1/9, 2) and (9, 1) |\n\
         | `uniform` | Γ = 1, uniform profile, Γ_LNI ∈ {{1/9, 9}} × λ ∈ {{2, 4, 6}} |\n\
         | `sigma` | Γ = 1, σ ∈ {{0.1, 0.2, 0.5}} at (Γ_LNI, λ) = (1/9, 2) and (9, 1) |\n\n\
         **Status of the data: {finished} of {planned} runs finished; {complete} of {} points have\n\
         all {REPLICAS} replicas.** {}Every table gives R (finished of planned replicas) and\n\
         each measure as mean ± standard error (standard deviation). v is the reduced volume,\n\
         S the reduced perimeter of the central section normal to z, S6 its mean over six\n\
         central sections ([model.md §8](model.md#8-measures)).\n\n{{{{SUMMARY}}}}\n\n",
        results.display(),
        r.points.len(),
        if below.is_empty() {
            "Every finished run reached 2000 cells. ".to_string()
        } else {
            format!("{} finished runs stopped below 2000 cells. ", below.len())
        }
    );
}

fn lambda_curves(r: &mut Report) -> Result<(), Error> {
    for (gamma, name, lambdas) in [
        (1.0, "gamma1", vec![1.0, 2.0, 3.0, 4.0, 6.0]),
        (0.5, "gamma_half", vec![1.0, 2.0, 4.0, 6.0]),
    ] {
        let _ = writeln!(
            r.md,
            "## v and S against λ at Γ = {}\n\nOne curve per Γ_LNI; error bars are standard errors.\n",
            frac(gamma)
        );
        for m in ["v", "S"] {
            let curves: Vec<_> = [NINTH, 9.0]
                .iter()
                .map(|&lni| {
                    let pts = lambdas
                        .iter()
                        .map(|&l| (l, r.find(gamma, lni, l, EXP, 0.0).map(|p| p.stat(m))))
                        .collect();
                    (format!("Γ_LNI = {}", frac(lni)), pts)
                })
                .collect();
            r.plot(
                &format!("{m}_lambda_{name}.svg"),
                &format!("{m} against λ, Γ = {}", frac(gamma)),
                "λ",
                m,
                curves,
            )?;
        }
        let pts: Vec<Point> = r.points.iter().filter(|p| p.set == name).cloned().collect();
        let refs: Vec<&Point> = pts.iter().collect();
        r.table(&refs);
    }
    Ok(())
}

fn gamma_bars(r: &mut Report) -> Result<(), Error> {
    r.md.push_str("## v and S against Γ at the two (Γ_LNI, λ) pairs\n\n");
    let pairs = [(NINTH, 2.0), (9.0, 1.0)];
    for m in ["v", "S"] {
        let curves: Vec<_> = pairs
            .iter()
            .map(|&(lni, l)| {
                let pts = [0.5, 1.0, 2.0]
                    .iter()
                    .map(|&g| (g, r.find(g, lni, l, EXP, 0.0).map(|p| p.stat(m))))
                    .collect();
                (format!("Γ_LNI = {}, λ = {l}", frac(lni)), pts)
            })
            .collect();
        r.plot(
            &format!("{m}_gamma.svg"),
            &format!("{m} against Γ"),
            "Γ",
            m,
            curves,
        )?;
    }
    let pts: Vec<Point> = pairs
        .iter()
        .flat_map(|&(lni, l)| [0.5, 1.0, 2.0].map(|g| r.find(g, lni, l, EXP, 0.0).cloned()))
        .flatten()
        .collect();
    r.table(&pts.iter().collect::<Vec<_>>());
    Ok(())
}

fn profiles(r: &mut Report) -> Result<(), Error> {
    r.md.push_str("## Uniform against exponential proliferation profile (Γ = 1)\n\nAt λ = 1 the two profiles are the same (only layer 1 lives), so the uniform curves start from the exponential λ = 1 points.\n\n");
    for m in ["v", "S"] {
        let mut curves = Vec::new();
        for lni in [NINTH, 9.0] {
            for profile in [EXP, UNI] {
                let pts = [1.0, 2.0, 3.0, 4.0, 6.0]
                    .iter()
                    .map(|&l| {
                        let prof = if l == 1.0 { EXP } else { profile };
                        (l, r.find(1.0, lni, l, prof, 0.0).map(|p| p.stat(m)))
                    })
                    .collect();
                curves.push((format!("Γ_LNI = {}, {profile}", frac(lni)), pts));
            }
        }
        r.plot(
            &format!("{m}_profile.svg"),
            &format!("{m} against λ, by profile"),
            "λ",
            m,
            curves,
        )?;
    }
    let pts: Vec<Point> = r
        .points
        .iter()
        .filter(|p| p.set == "uniform")
        .cloned()
        .collect();
    r.table(&pts.iter().collect::<Vec<_>>());
    Ok(())
}

fn fluctuations(r: &mut Report) -> Result<(), Error> {
    r.md.push_str("## Active fluctuations: v, S and the surface's side numbers against σ (Γ = 1)\n\nσ = 0 is the `gamma1` set's point.\n\n");
    let pairs = [(NINTH, 2.0), (9.0, 1.0)];
    let sigmas = [0.0, 0.1, 0.2, 0.5];
    for m in ["v", "S"] {
        let curves: Vec<_> = pairs
            .iter()
            .map(|&(lni, l)| {
                let pts = sigmas
                    .iter()
                    .map(|&s| (s, r.find(1.0, lni, l, EXP, s).map(|p| p.stat(m))))
                    .collect();
                (format!("Γ_LNI = {}, λ = {l}", frac(lni)), pts)
            })
            .collect();
        r.plot(
            &format!("{m}_sigma.svg"),
            &format!("{m} against σ"),
            "σ",
            m,
            curves,
        )?;
    }
    for &(lni, l) in &pairs {
        let series: Vec<Series> = sigmas
            .iter()
            .enumerate()
            .filter_map(|(k, &s)| {
                let p = r.find(1.0, lni, l, EXP, s)?;
                Some(Series {
                    label: format!("σ = {s}"),
                    colour: PALETTE[k].into(),
                    points: p.sides.iter().map(|(&n, &(f, _))| (n as f64, f)).collect(),
                    errors: Some(
                        p.sides
                            .values()
                            .map(|&(_, sd)| sd / (p.runs.len().max(1) as f64).sqrt())
                            .collect(),
                    ),
                    markers: true,
                })
            })
            .collect();
        let file = format!(
            "sides_sigma_lni{}_lambda{l}.svg",
            if lni < 1.0 { "1-9" } else { "9" }
        );
        let title = format!("surface side numbers, Γ_LNI = {}, λ = {l}", frac(lni));
        let plot = LinePlot {
            title: title.clone(),
            x_label: "sides n".into(),
            y_label: "f(n)".into(),
            series,
        };
        std::fs::write(r.plots.join(&file), plot.to_svg())?;
        let _ = writeln!(r.md, "![{title}]({}/{file})\n", r.plots_link);
    }
    let pts: Vec<Point> = pairs
        .iter()
        .flat_map(|&(lni, l)| sigmas.map(|s| r.find(1.0, lni, l, EXP, s).cloned()))
        .flatten()
        .collect();
    r.table(&pts.iter().collect::<Vec<_>>());
    Ok(())
}

fn statements(r: &mut Report) {
    r.md.push_str(&format!(
        "## The published statements, checked\n\nCriteria: two means are equal when they differ by at most {Z_EQUAL} combined standard errors (|z| ≤ {Z_EQUAL}); a mean is larger or smaller when z > {Z_EQUAL} or z < −{Z_EQUAL}; a value the paper reads off its figures (\"v ≈ 0.89\") is met within ±{READ_OFF_TOLERANCE}. The largest λ studied here is 6.\n\n"
    ));
    // A statement is judged on standard errors: each point it needs must
    // have at least two finished runs.
    let f = |r: &Report, g: f64, lni: f64, l: f64, prof: &str| {
        r.find(g, lni, l, prof, 0.0)
            .filter(|p| p.runs.len() >= 2)
            .map(|p| (p.stat("v"), p.stat("S")))
    };
    // 1. Convergence at large λ, Γ = 1.
    match (f(r, 1.0, NINTH, 6.0, EXP), f(r, 1.0, 9.0, 6.0, EXP)) {
        (Some((va, sa)), Some((vb, sb))) => {
            let (zv, zs) = (z(va, vb), z(sa, sb));
            let near = |s: Stat, x: f64| (s.mean - x).abs() <= READ_OFF_TOLERANCE;
            let pass = zv.abs() <= Z_EQUAL
                && zs.abs() <= Z_EQUAL
                && near(va, 0.89)
                && near(vb, 0.89)
                && near(sa, 1.04)
                && near(sb, 1.04);
            let d = format!("At λ = 6: Γ_LNI = 1/9 gives v = {:.3} ± {:.3}, S = {:.3} ± {:.3}; Γ_LNI = 9 gives v = {:.3} ± {:.3}, S = {:.3} ± {:.3}; the curves differ by z = {zv:.1} (v) and {zs:.1} (S); the paper: v ≈ 0.89, S ≈ 1.04.", va.mean, va.se, sa.mean, sa.se, vb.mean, vb.se, sb.mean, sb.se);
            r.verdict(
                "Γ = 1: at large λ every Γ_LNI curve converges to v ≈ 0.89, S ≈ 1.04",
                Some(pass),
                &d,
            );
        }
        _ => r.verdict(
            "Γ = 1: at large λ every Γ_LNI curve converges to v ≈ 0.89, S ≈ 1.04",
            None,
            "",
        ),
    }
    // 2. Monotonic at Γ_LNI = 9.
    let ls = [1.0, 2.0, 3.0, 4.0, 6.0];
    let curve: Vec<(f64, Stat, Stat)> = ls
        .iter()
        .filter_map(|&l| f(r, 1.0, 9.0, l, EXP).map(|(v, s)| (l, v, s)))
        .collect();
    let st = "Γ = 1, Γ_LNI = 9: v falls and S rises monotonically with λ";
    if curve.len() == ls.len() {
        let steps: Vec<(f64, f64)> = curve
            .windows(2)
            .map(|w| (z(w[1].1, w[0].1), z(w[1].2, w[0].2)))
            .collect();
        let no_reversal = steps
            .iter()
            .all(|&(zv, zs)| zv <= Z_EQUAL && zs >= -Z_EQUAL);
        let (first, last) = (curve[0], curve[curve.len() - 1]);
        let overall = (z(last.1, first.1), z(last.2, first.2));
        let pass = no_reversal && overall.0 < -Z_EQUAL && overall.1 > Z_EQUAL;
        let d = format!(
            "v: {}; S: {}. From λ = 1 to 6 v changes by z = {:.1} and S by z = {:.1}; between neighbouring λ the changes are z = {} (v) and {} (S) (a reversal would be z > {Z_EQUAL} for v or < −{Z_EQUAL} for S).",
            curve.iter().map(|c| format!("{:.3}", c.1.mean)).collect::<Vec<_>>().join(", "),
            curve.iter().map(|c| format!("{:.3}", c.2.mean)).collect::<Vec<_>>().join(", "),
            overall.0,
            overall.1,
            steps.iter().map(|s| format!("{:.1}", s.0)).collect::<Vec<_>>().join(", "),
            steps.iter().map(|s| format!("{:.1}", s.1)).collect::<Vec<_>>().join(", "),
        );
        r.verdict(st, Some(pass), &d);
    } else {
        r.verdict(st, None, "");
    }
    // 3. Non-monotonic at Γ_LNI = 1/9, most lobulated at λ = 2.
    let st = "Γ = 1, Γ_LNI = 1/9: non-monotonic in λ, most lobulated at λ = 2";
    let curve: Vec<(f64, Stat, Stat)> = ls
        .iter()
        .filter_map(|&l| f(r, 1.0, NINTH, l, EXP).map(|(v, s)| (l, v, s)))
        .collect();
    if curve.len() == ls.len() {
        let argmin_v = curve
            .iter()
            .min_by(|a, b| a.1.mean.total_cmp(&b.1.mean))
            .unwrap()
            .0;
        let argmax_s = curve
            .iter()
            .max_by(|a, b| a.2.mean.total_cmp(&b.2.mean))
            .unwrap()
            .0;
        let two = curve[1];
        let (z1, z3) = (z(two.1, curve[0].1), z(two.1, curve[2].1));
        let pass = argmin_v == 2.0 && argmax_s == 2.0 && z1 < -Z_EQUAL && z3 < -Z_EQUAL;
        let d = format!(
            "v: {}; S: {}. The smallest v is at λ = {argmin_v}, the largest S at λ = {argmax_s}; v at λ = 2 against λ = 1: z = {z1:.1}, against λ = 3: z = {z3:.1}.",
            curve.iter().map(|c| format!("{:.3}", c.1.mean)).collect::<Vec<_>>().join(", "),
            curve.iter().map(|c| format!("{:.3}", c.2.mean)).collect::<Vec<_>>().join(", "),
        );
        r.verdict(st, Some(pass), &d);
    } else {
        r.verdict(st, None, "");
    }
    // 4. Uniform profile.
    let st = "uniform profile: the curves converge to v ≈ 0.925 at large λ";
    match (f(r, 1.0, NINTH, 6.0, UNI), f(r, 1.0, 9.0, 6.0, UNI)) {
        (Some((va, _)), Some((vb, _))) => {
            let zv = z(va, vb);
            let pass = zv.abs() <= Z_EQUAL
                && (va.mean - 0.925).abs() <= READ_OFF_TOLERANCE
                && (vb.mean - 0.925).abs() <= READ_OFF_TOLERANCE;
            let d = format!("At λ = 6: v = {:.3} ± {:.3} (Γ_LNI = 1/9) and {:.3} ± {:.3} (Γ_LNI = 9), z = {zv:.1}; the paper: v ≈ 0.925.", va.mean, va.se, vb.mean, vb.se);
            r.verdict(st, Some(pass), &d);
        }
        _ => r.verdict(st, None, ""),
    }
    let st = "uniform profile: v is larger than with the exponential profile for λ > 1";
    let mut zs = Vec::new();
    for lni in [NINTH, 9.0] {
        for l in [2.0, 4.0, 6.0] {
            if let (Some((vu, _)), Some((ve, _))) = (f(r, 1.0, lni, l, UNI), f(r, 1.0, lni, l, EXP))
            {
                zs.push((lni, l, vu.mean, ve.mean, z(vu, ve)));
            }
        }
    }
    if zs.len() == 6 {
        let pass = zs.iter().all(|x| x.4 > Z_EQUAL);
        let d = zs
            .iter()
            .map(|x| {
                format!(
                    "Γ_LNI = {}, λ = {}: {:.3} against {:.3} (z = {:.1})",
                    frac(x.0),
                    x.1,
                    x.2,
                    x.3,
                    x.4
                )
            })
            .collect::<Vec<_>>()
            .join("; ");
        r.verdict(
            st,
            Some(pass),
            &format!("Uniform against exponential: {d}."),
        );
    } else {
        r.verdict(st, None, "");
    }
    let st = "uniform profile: the dip at low Γ_LNI is gone";
    match (
        f(r, 1.0, NINTH, 1.0, EXP),
        f(r, 1.0, NINTH, 2.0, UNI),
        f(r, 1.0, NINTH, 4.0, UNI),
    ) {
        (Some((v1, _)), Some((v2, _)), Some((v4, _))) => {
            let (za, zb) = (z(v2, v1), z(v4, v2));
            let pass = za >= -Z_EQUAL && zb >= -Z_EQUAL;
            let d = format!("Γ_LNI = 1/9: v = {:.3} (λ = 1), {:.3} (λ = 2, uniform), {:.3} (λ = 4, uniform); λ = 2 against 1: z = {za:.1}, λ = 4 against 2: z = {zb:.1} (a dip would be z < −{Z_EQUAL}).", v1.mean, v2.mean, v4.mean);
            r.verdict(st, Some(pass), &d);
        }
        _ => r.verdict(st, None, ""),
    }
}

/// One replica's cut-away per regime: the run folders' `view3d_cut.svg`,
/// copied into `RESULTS/pictures/` by `collect.sh`.
fn pictures(r: &mut Report, results: &Path, doc_dir: &Path) {
    let dir = results.join("pictures");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return;
    };
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "svg"))
        .collect();
    files.sort();
    if files.is_empty() {
        return;
    }
    r.md.push_str("## One replica per regime, cut open\n\nThe cells above the tissue centre removed: living layers 1, 2, 3, 4 red, magenta, blue, cyan, necrotic cells grey. Each picture is replica 0 of its point.\n\n");
    for f in files {
        let name = f
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .replace('_', " ");
        let _ = writeln!(r.md, "![{name}]({})\n", relative(&f, doc_dir));
    }
}

fn cost(r: &mut Report) {
    r.md.push_str("## What the study cost\n\nCPU seconds of the finished runs (each run's own `cpu_seconds`, generation and relaxation of its start not counted), on the project's 2-core machine.\n\n| set | finished runs | CPU hours | CPU s per run |\n| --- | --- | --- | --- |\n");
    for set in SETS {
        let cpu: Vec<f64> = r
            .points
            .iter()
            .filter(|p| p.set == set)
            .flat_map(|p| p.runs.iter().filter_map(|x| x.get("cpu_seconds").copied()))
            .collect();
        if cpu.is_empty() {
            continue;
        }
        let total: f64 = cpu.iter().sum();
        let _ = writeln!(
            r.md,
            "| `{set}` | {} | {:.2} | {:.0} |",
            cpu.len(),
            total / 3600.0,
            total / cpu.len() as f64
        );
    }
    r.md.push('\n');
}
