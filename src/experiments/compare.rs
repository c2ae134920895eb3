//! Cross-validation of the semi-implicit integrator against explicit Euler,
//! and time-to-solution of the integrators at a given accuracy.
//!
//! # Cases
//!
//! Both cases start from the same tissue and seed and run the full step of
//! the run loop ([`Simulation::step`]: forces, integrator, biology,
//! divisions, the rearrangement sweep) to a fixed time `t_end`:
//! - [`Case::Relax`]: mechanics-only relaxation. No growth (`k0 = 0`), no
//!   noise (`σ = 0`); rearrangements **on** (the run loop's I→H and H→I).
//! - [`Case::Grow`]: a growing run. `σ = 0` and `k0 = 0`, so no random start
//!   of growth; instead, from the seed, each living cell grows with
//!   probability ½ from a preferred volume drawn in `[1, 2)`, so divisions
//!   happen within `t ≈ 1`. The generator is re-seeded at the start of every
//!   step from (seed, divisions so far), so a division's cleavage plane does
//!   not depend on how many steps led to it. Divisions that fall into one
//!   step in one run and into two in another still draw different planes;
//!   the trajectories then diverge and the row is flagged.
//!
//! # The semi-implicit step at a fixed step
//!
//! Here the semi-implicit step is compared at a given `dt`, so its error
//! control is off and its step bounded by `dt` ([`at_most`]: `dt_max = dt`):
//! every step it takes is `dt` (the last one shortened to end on `t_end`)
//! unless a trial fails (a volume, face or edge check), which is retried
//! with a quarter of the step, the step then growing back to `dt`. Its
//! counters are its own
//! ([`crate::integrate::semi_implicit::StepCounts`]: rejected trials, CG
//! iterations on `S`, factorizations of `S`) and the mean step taken.
//!
//! # Deviation
//!
//! The reference is explicit Euler at `ref_dt`. A run's end state is compared
//! vertex by vertex only if its topology is identical to the reference's
//! (same live ids, edge ends, face loops and cell faces): max and RMS of
//! `|r − r_ref|`. Otherwise (events in a different order, or different
//! events) the deviations are NaN and `topology_match` is false; the energy
//! and reduced volume `v` deviations (relative) are given for every run.
//!
//! # Time to solution
//!
//! [`time_to_solution`] picks, per case and method, the largest `dt` whose
//! run finished with `|v − v_ref| ≤ tol·v_ref`, and its time; the ratio to
//! explicit Euler's is `explicit time / method time` (> 1: the method is
//! faster).

use crate::integrate::Scheme;
use crate::io::config::Config;
use crate::mesh::Mesh;
use crate::sim::{SimParams, Simulation};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;
use std::fmt::Write as _;
use std::time::Instant;

/// Which start and dynamics to compare on (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Case {
    /// Relaxation of the start, growth off.
    Relax,
    /// Growth on: divisions and rearrangements.
    Grow,
}

impl Case {
    /// The case's name in tables and file names.
    pub fn name(self) -> &'static str {
        match self {
            Case::Relax => "relax",
            Case::Grow => "grow",
        }
    }
}

impl std::str::FromStr for Case {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "relax" => Ok(Case::Relax),
            "grow" => Ok(Case::Grow),
            _ => Err(format!("unknown case '{s}' (relax, grow)")),
        }
    }
}

/// What to compare.
#[derive(Clone, Debug, PartialEq)]
pub struct CompareOptions {
    /// The cases to run.
    pub cases: Vec<Case>,
    /// Step sizes of the semi-implicit runs.
    pub dts: Vec<f64>,
    /// Step sizes of the explicit runs (`None`: `dts`).
    pub explicit_dts: Option<Vec<f64>>,
    /// Physical time of every run.
    pub t_end: f64,
    /// Step of the explicit reference.
    pub ref_dt: f64,
    /// The integrators to compare (named by [`Scheme`]'s `Display`).
    pub methods: Vec<Scheme>,
    /// Wall-time budget of one run (seconds): a run over it stops there and
    /// is reported unfinished.
    pub budget_s: Option<f64>,
}

/// One run's result. Deviations are from the case's reference.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CompareRow {
    /// The case's name ([`Case::name`]).
    pub case: String,
    /// `reference`, `explicit` or `implicit/SOLVER`.
    pub method: String,
    /// The requested step (the semi-implicit step's first one).
    pub dt: f64,
    /// Time reached (= `t_end` if the run finished).
    pub t_reached: f64,
    /// Whether the run reached `t_end`.
    pub completed: bool,
    /// Why the run stopped early.
    pub error: Option<String>,
    /// Whether its final topology equals the reference's (same cells, faces, edges).
    pub topology_match: bool,
    /// Largest vertex distance from the reference at the end.
    pub max_dev: f64,
    /// Root-mean-square vertex distance from the reference at the end.
    pub rms_dev: f64,
    /// Energy `W` at the end.
    pub energy: f64,
    /// `|W − W_ref| / |W_ref|`.
    pub energy_rel_dev: f64,
    /// Reduced volume `v` at the end.
    pub v: f64,
    /// `|v − v_ref| / v_ref`.
    pub v_rel_dev: f64,
    /// Wall-clock seconds of the run.
    pub wall_s: f64,
    /// CPU time of the calling thread.
    pub cpu_s: f64,
    /// `cpu_s · t_end / t_reached`: the CPU time a run stopped by the budget
    /// would have needed at its pace so far (= `cpu_s` for a finished run,
    /// NaN for a failed one).
    pub cpu_s_extrapolated: f64,
    /// Steps taken.
    pub steps: u64,
    /// `t_reached / steps`: the mean step taken.
    pub mean_dt: f64,
    /// The semi-implicit step's counters (0 for explicit Euler): trial steps
    /// that failed (a volume, face or edge check, a non-finite value, a
    /// solve of `S`) or that the error estimate rejected, CG iterations on
    /// `S`, and numeric factorizations and symbolic analyses of `S`.
    pub rejected_failure: u64,
    /// Trial steps the error estimate rejected.
    pub rejected_error: u64,
    /// CG iterations on `S`, all solves.
    pub cg_iterations: u64,
    /// Numeric factorizations of `S`.
    pub factorizations: u64,
    /// Symbolic analyses of `S`.
    pub analyses: u64,
    /// Divisions over the run.
    pub divisions: u64,
    /// I → H transitions over the run.
    pub i_to_h: u64,
    /// H → I transitions over the run.
    pub h_to_i: u64,
}

/// Errors of a comparison.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// The explicit reference run failed.
    #[error("the explicit reference ({case}, dt = {dt}) failed at t = {time}: {msg}")]
    Reference {
        /// The case.
        case: &'static str,
        /// Its step.
        dt: f64,
        /// When it failed.
        time: f64,
        /// Why.
        msg: String,
    },
    /// An option out of range.
    #[error("bad comparison option: {0}")]
    Option(String),
}

/// The starting simulation and parameters of a case (module docs).
pub fn case_start(cfg: &Config, mesh: &Mesh, case: Case) -> (Simulation, SimParams) {
    let mut cfg = cfg.clone();
    cfg.activity.sigma = 0.0;
    cfg.proliferation.k0 = 0.0;
    // The runs are compared vertex by vertex, by handle: none renumbers.
    cfg.mesh.renumber_every = 0;
    let (mut sim, p) = Simulation::begin(&cfg, mesh.clone());
    if case == Case::Grow {
        let mut rng = Pcg64::seed_from_u64(cfg.seed ^ 0x5851_f42d_4c95_7f2d);
        let t = &mut sim.tissue;
        for c in t.mesh.cells().collect::<Vec<_>>() {
            let i = c.idx();
            let (grows, v0) = (rng.random::<f64>() < 0.5, 1.0 + rng.random::<f64>());
            if grows && crate::biology::proliferation::is_living(t.layer[i], p.proliferation.lambda)
            {
                t.growing[i] = true;
                t.target_volume[i] = v0;
            }
        }
    }
    (sim, p)
}

fn with_method(p: &SimParams, m: Scheme) -> SimParams {
    SimParams { scheme: m, ..*p }
}

/// `p` with its step `h`; the semi-implicit step bounded by `h` (`dt_max =
/// h`) with its error control off: every trial is accepted unless it fails,
/// and a failed one is retried shorter (module docs).
pub fn at_most(p: &SimParams, h: f64) -> SimParams {
    let scheme = match p.scheme {
        Scheme::SemiImplicit(semi) => {
            Scheme::SemiImplicit(crate::integrate::semi_implicit::Params {
                dt_min: semi.dt_min.min(h),
                dt_max: h,
                error_tol: f64::INFINITY,
                ..semi
            })
        }
        Scheme::Explicit => Scheme::Explicit,
    };
    SimParams {
        dt: h,
        scheme,
        ..*p
    }
}

/// How a run to `t_end` ended.
struct Outcome {
    error: Option<String>,
    /// Stopped by the wall-time budget (not by a failure).
    over_budget: bool,
    wall_s: f64,
    cpu_s: f64,
}

/// Step `sim` to `t_end` with steps of at most `dt` (the last one shortened
/// to end on `t_end`), re-seeding the generator every step.
fn run_to(
    sim: &mut Simulation,
    p: &SimParams,
    seed: u64,
    dt: f64,
    t_end: f64,
    budget_s: Option<f64>,
) -> Outcome {
    let t0 = Instant::now();
    let c0 = crate::sys::thread_cpu_seconds();
    let mut error = None;
    let mut over_budget = false;
    while t_end - sim.tissue.time > 1e-9 * dt {
        if let Some(b) = budget_s {
            if t0.elapsed().as_secs_f64() > b {
                error = Some(format!("wall-time budget of {b} s exceeded"));
                over_budget = true;
                break;
            }
        }
        let ph = at_most(p, dt.min(t_end - sim.tissue.time));
        let k = sim.counters.divisions;
        sim.rng = Pcg64::seed_from_u64(seed.wrapping_add(k.wrapping_mul(0x9e37_79b9_7f4a_7c15)));
        if let Err(e) = sim.step(&ph) {
            error = Some(e.to_string());
            break;
        }
    }
    Outcome {
        error,
        over_budget,
        wall_s: t0.elapsed().as_secs_f64(),
        cpu_s: match (c0, crate::sys::thread_cpu_seconds()) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        },
    }
}

/// Whether two meshes have the same live elements with the same incidences.
pub fn same_topology(a: &Mesh, b: &Mesh) -> bool {
    let counts = |m: &Mesh| (m.n_vertices(), m.n_edges(), m.n_faces(), m.n_cells());
    counts(a) == counts(b)
        && a.vertices().all(|v| b.vertex_alive(v))
        && a.edges().all(|e| {
            b.edge_alive(e) && {
                let (x, y) = (a.edge(e), b.edge(e));
                (x.tail, x.head) == (y.tail, y.head)
            }
        })
        && a.faces()
            .all(|f| b.face_alive(f) && a.face_edges(f) == b.face_edges(f))
        && a.cells()
            .all(|c| b.cell_alive(c) && a.cell_faces(c) == b.cell_faces(c))
}

/// Max and RMS of the vertex deviation (meshes of the same topology).
fn deviations(a: &Mesh, b: &Mesh) -> (f64, f64) {
    let (mut max, mut sum, mut n) = (0.0f64, 0.0, 0usize);
    for v in a.vertices() {
        let d = (a.pos(v) - b.pos(v)).norm();
        max = max.max(d);
        sum += d * d;
        n += 1;
    }
    (max, (sum / n.max(1) as f64).sqrt())
}

struct EndState {
    sim: Simulation,
    energy: f64,
    v: f64,
}

fn end_state(mut sim: Simulation, p: &SimParams) -> EndState {
    let energy = sim.energy(p).total();
    let v = crate::analysis::reduced_volume(&sim.tissue.mesh);
    EndState { sim, energy, v }
}

fn row(
    case: Case,
    method: &str,
    dt: f64,
    t_end: f64,
    end: &EndState,
    out: &Outcome,
    reference: Option<&EndState>,
) -> CompareRow {
    let sim = &end.sim;
    let completed = out.error.is_none();
    let (topology_match, (max_dev, rms_dev), e_dev, v_dev) = match reference {
        None => (true, (0.0, 0.0), 0.0, 0.0),
        Some(r) => {
            let same = completed && same_topology(&sim.tissue.mesh, &r.sim.tissue.mesh);
            let dev = if same {
                deviations(&sim.tissue.mesh, &r.sim.tissue.mesh)
            } else {
                (f64::NAN, f64::NAN)
            };
            (
                same,
                dev,
                (end.energy - r.energy).abs() / r.energy.abs(),
                (end.v - r.v).abs() / r.v,
            )
        }
    };
    let st = sim.semi_implicit_counts().unwrap_or_default();
    let c = sim.counters;
    let t_reached = if completed { t_end } else { sim.tissue.time };
    CompareRow {
        case: case.name().into(),
        method: method.into(),
        dt,
        t_reached,
        completed,
        error: out.error.clone(),
        topology_match,
        max_dev,
        rms_dev,
        energy: end.energy,
        energy_rel_dev: e_dev,
        v: end.v,
        v_rel_dev: v_dev,
        wall_s: out.wall_s,
        cpu_s: out.cpu_s,
        cpu_s_extrapolated: if completed {
            out.cpu_s
        } else if out.over_budget && sim.tissue.time > 0.0 {
            out.cpu_s * t_end / sim.tissue.time
        } else {
            f64::NAN
        },
        steps: c.steps,
        mean_dt: if c.steps > 0 {
            t_reached / c.steps as f64
        } else {
            f64::NAN
        },
        rejected_failure: st.rejected_failure,
        rejected_error: st.rejected_error,
        cg_iterations: st.cg_iterations,
        factorizations: st.factorizations,
        analyses: st.analyses,
        divisions: c.divisions,
        i_to_h: c.i_to_h,
        h_to_i: c.h_to_i,
    }
}

/// Run the comparison: per case the reference, then every method at every
/// `dt`. `progress` gets a line per finished run.
pub fn compare(
    cfg: &Config,
    mesh: &Mesh,
    opts: &CompareOptions,
    progress: &mut dyn FnMut(&CompareRow),
) -> Result<Vec<CompareRow>, CompareError> {
    let positive = |x: f64| x.is_finite() && x > 0.0;
    if !positive(opts.t_end) || !positive(opts.ref_dt) || !opts.dts.iter().all(|&d| positive(d)) {
        return Err(CompareError::Option(
            "t_end, ref_dt and every dt must be finite and > 0".into(),
        ));
    }
    if opts.dts.is_empty() || opts.methods.is_empty() || opts.cases.is_empty() {
        return Err(CompareError::Option(
            "at least one case, method and dt are needed".into(),
        ));
    }
    let mut rows = Vec::new();
    for &case in &opts.cases {
        let (start, p) = case_start(cfg, mesh, case);
        let mut sim = start.clone();
        let pr = with_method(&p, Scheme::Explicit);
        let out = run_to(&mut sim, &pr, cfg.seed, opts.ref_dt, opts.t_end, None);
        if let Some(msg) = out.error.clone() {
            return Err(CompareError::Reference {
                case: case.name(),
                dt: opts.ref_dt,
                time: sim.tissue.time,
                msg,
            });
        }
        let reference = end_state(sim, &pr);
        let r = row(
            case,
            "reference",
            opts.ref_dt,
            opts.t_end,
            &reference,
            &out,
            None,
        );
        progress(&r);
        rows.push(r);
        for &m in &opts.methods {
            let dts = match (m, &opts.explicit_dts) {
                (Scheme::Explicit, Some(d)) => d,
                _ => &opts.dts,
            };
            for &dt in dts {
                let mut sim = start.clone();
                let pm = with_method(&p, m);
                let out = run_to(&mut sim, &pm, cfg.seed, dt, opts.t_end, opts.budget_s);
                let end = end_state(sim, &pm);
                let r = row(
                    case,
                    &m.to_string(),
                    dt,
                    opts.t_end,
                    &end,
                    &out,
                    Some(&reference),
                );
                progress(&r);
                rows.push(r);
            }
        }
    }
    Ok(rows)
}

/// The fastest accurate run of one method on one case.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TimeToSolution {
    /// The case's name.
    pub case: String,
    /// The method's name.
    pub method: String,
    /// Largest `dt` that met the accuracy (`None`: none did).
    pub dt: Option<f64>,
    /// Wall-clock seconds of that run.
    pub wall_s: f64,
    /// CPU seconds of that run.
    pub cpu_s: f64,
    /// Its steps.
    pub steps: u64,
    /// Its `|v − v_ref| / v_ref`.
    pub v_rel_dev: f64,
    /// Explicit Euler's CPU time over this method's (> 1: faster than explicit).
    pub speedup_vs_explicit: f64,
    /// With no accurate finished run: the least extrapolated CPU time of the
    /// method's stopped runs (at the pace of their first part, which for a
    /// relaxation is the hardest, so an estimate, not a bound), and the
    /// speedup it gives.
    pub cpu_s_extrapolated: Option<f64>,
    /// Explicit Euler's CPU over `cpu_s_extrapolated`.
    pub speedup_extrapolated: Option<f64>,
}

/// Per case and method, the largest finished `dt` with `v_rel_dev ≤ tol`
/// (module docs). Methods in the order of `rows`.
pub fn time_to_solution(rows: &[CompareRow], tol: f64) -> Vec<TimeToSolution> {
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in rows.iter().filter(|r| r.method != "reference") {
        let k = (r.case.clone(), r.method.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let best = |case: &str, method: &str| {
        rows.iter()
            .filter(|r| r.case == case && r.method == method)
            .filter(|r| r.completed && r.v_rel_dev <= tol)
            .max_by(|a, b| a.dt.total_cmp(&b.dt))
    };
    keys.iter()
        .map(|(case, method)| {
            let b = best(case, method);
            let explicit_cpu = best(case, "explicit").map_or(f64::NAN, |r| r.cpu_s);
            let bound = if b.is_some() {
                None
            } else {
                rows.iter()
                    .filter(|r| &r.case == case && &r.method == method && !r.completed)
                    .map(|r| r.cpu_s_extrapolated)
                    .filter(|x| x.is_finite())
                    .min_by(f64::total_cmp)
            };
            TimeToSolution {
                case: case.clone(),
                method: method.clone(),
                dt: b.map(|r| r.dt),
                wall_s: b.map_or(f64::NAN, |r| r.wall_s),
                cpu_s: b.map_or(f64::NAN, |r| r.cpu_s),
                steps: b.map_or(0, |r| r.steps),
                v_rel_dev: b.map_or(f64::NAN, |r| r.v_rel_dev),
                speedup_vs_explicit: b.map_or(f64::NAN, |r| explicit_cpu / r.cpu_s),
                cpu_s_extrapolated: bound,
                speedup_extrapolated: bound.map(|c| explicit_cpu / c),
            }
        })
        .collect()
}

/// Least-squares slope of `ln y` against `ln x` over the points with finite,
/// positive values (`None` with fewer than two).
pub fn log_slope(points: &[(f64, f64)]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite() && *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// The `(dt, max_dev)` points of one case and method.
pub fn max_dev_points(rows: &[CompareRow], case: &str, method: &str) -> Vec<(f64, f64)> {
    rows.iter()
        .filter(|r| r.case == case && r.method == method)
        .map(|r| (r.dt, r.max_dev))
        .collect()
}

fn csv_f(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else {
        format!("{x:.6e}")
    }
}

/// The rows as CSV (header first; an error message has its commas replaced).
pub fn compare_csv(rows: &[CompareRow]) -> String {
    let mut s = String::from(
        "case,method,dt,t_reached,completed,topology_match,max_dev,rms_dev,energy,energy_rel_dev,v,v_rel_dev,wall_s,cpu_s,cpu_s_extrapolated,steps,mean_dt,rejected_failure,rejected_error,cg_iterations,factorizations,analyses,divisions,i_to_h,h_to_i,error\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{:e},{},{},{},{},{},{},{},{},{},{:.4},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.case,
            r.method,
            r.dt,
            csv_f(r.t_reached),
            r.completed,
            r.topology_match,
            csv_f(r.max_dev),
            csv_f(r.rms_dev),
            csv_f(r.energy),
            csv_f(r.energy_rel_dev),
            csv_f(r.v),
            csv_f(r.v_rel_dev),
            r.wall_s,
            csv_f(r.cpu_s),
            csv_f(r.cpu_s_extrapolated),
            r.steps,
            csv_f(r.mean_dt),
            r.rejected_failure,
            r.rejected_error,
            r.cg_iterations,
            r.factorizations,
            r.analyses,
            r.divisions,
            r.i_to_h,
            r.h_to_i,
            r.error.as_deref().unwrap_or("").replace([',', '\n'], ";"),
        );
    }
    s
}

/// The time-to-solution table as CSV.
pub fn time_to_solution_csv(rows: &[TimeToSolution], tol: f64) -> String {
    let mut s = format!(
        "# largest dt with |v - v_ref| <= {tol} v_ref per case and method; speedup = explicit CPU time / method CPU time\n\
         case,method,dt,wall_s,cpu_s,steps,v_rel_dev,speedup_vs_explicit,cpu_s_extrapolated,speedup_extrapolated\n"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{}",
            r.case,
            r.method,
            r.dt.map_or("none".into(), |d| format!("{d:e}")),
            csv_f(r.wall_s),
            csv_f(r.cpu_s),
            r.steps,
            csv_f(r.v_rel_dev),
            csv_f(r.speedup_vs_explicit),
            r.cpu_s_extrapolated.map_or(String::new(), csv_f),
            r.speedup_extrapolated.map_or(String::new(), csv_f),
        );
    }
    s
}

const COLOURS: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf", "#7f7f7f",
];

/// Log-log plot of the max vertex deviation against `dt`, a line per case
/// and method (points without a deviation left out), with a `∝ dt` guide.
pub fn compare_svg(rows: &[CompareRow]) -> String {
    use crate::analysis::plots::{LinePlot, Series};
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in rows.iter().filter(|r| r.method != "reference") {
        let k = (r.case.clone(), r.method.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let mut series = Vec::new();
    let mut all = Vec::new();
    for (i, (case, method)) in keys.iter().enumerate() {
        let pts: Vec<(f64, f64)> = max_dev_points(rows, case, method)
            .into_iter()
            .filter(|(x, y)| *x > 0.0 && *y > 0.0 && y.is_finite())
            .map(|(x, y)| (x.log10(), y.log10()))
            .collect();
        if pts.is_empty() {
            continue;
        }
        all.extend_from_slice(&pts);
        let slope = log_slope(
            &max_dev_points(rows, case, method)
                .into_iter()
                .filter(|p| p.1.is_finite())
                .collect::<Vec<_>>(),
        );
        let label = match slope {
            Some(k) => format!("{case}, {method} (slope {k:.2})"),
            None => format!("{case}, {method}"),
        };
        let mut s = Series::line(&label, COLOURS[i % COLOURS.len()], pts);
        s.markers = true;
        series.push(s);
    }
    if let Some(&(x0, y0)) = all.iter().min_by(|a, b| a.0.total_cmp(&b.0)) {
        let x1 = all.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
        series.push(Series::line(
            "slope 1",
            "#bbbbbb",
            vec![(x0, y0), (x1, y0 + (x1 - x0))],
        ));
    }
    LinePlot {
        title: "semi-implicit against the explicit reference (log-log)".into(),
        x_label: "log10 dt".into(),
        y_label: "log10 max |r - r_ref|".into(),
        series,
    }
    .to_svg()
}

/// One run of a stability scan (relaxation case, to `t_end`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StabilityRow {
    /// The method's name.
    pub method: String,
    /// The step asked for.
    pub dt: f64,
    /// Whether the run reached `t_end`.
    pub completed: bool,
    /// Why the run stopped early.
    pub error: Option<String>,
    /// Steps taken.
    pub steps: u64,
    /// `t_reached / steps`: the mean step taken, and the smallest and
    /// largest (the last step, shortened to end on `t_end`, aside).
    pub mean_dt: f64,
    /// Smallest step taken.
    pub min_dt: f64,
    /// Largest step taken.
    pub max_dt: f64,
    /// Steps whose start energy was above the previous step's (relative
    /// tolerance 1e-9), and the largest such rise (relative); steps after a
    /// rearrangement or division (which change `W` by themselves) are not
    /// counted.
    pub energy_rises: u64,
    /// Largest relative energy rise of one step.
    pub max_rise: f64,
    /// Energy at the start.
    pub energy_start: f64,
    /// Energy at the end.
    pub energy_end: f64,
    /// Smallest cell volume over the run's steps.
    pub min_volume: f64,
    /// I → H transitions over the run.
    pub i_to_h: u64,
    /// H → I transitions over the run.
    pub h_to_i: u64,
    /// CPU seconds of the run.
    pub cpu_s: f64,
}

impl StabilityRow {
    /// Stable: finished, with the energy falling at every step and no
    /// inverted cell (an inverted cell stops the run).
    pub fn stable(&self) -> bool {
        self.completed && self.energy_rises == 0 && self.energy_end < self.energy_start
    }
}

/// Run the relaxation case ([`Case::Relax`]: rearrangements on) with
/// `method` at `dt` to `t_end` (the semi-implicit step at most `dt`,
/// [`at_most`]),
/// tracking the energy and the step taken at every step.
pub fn stability_run(
    cfg: &Config,
    mesh: &Mesh,
    method: Scheme,
    dt: f64,
    t_end: f64,
) -> StabilityRow {
    let (mut sim, p) = case_start(cfg, mesh, Case::Relax);
    let p = with_method(&p, method);
    let c0 = crate::sys::thread_cpu_seconds();
    let energy_start = sim.energy(&p).total();
    let (mut last, mut rises, mut max_rise, mut min_volume) =
        (energy_start, 0u64, 0.0f64, f64::INFINITY);
    let mut error = None;
    let events = |s: &Simulation| s.counters.i_to_h + s.counters.h_to_i + s.counters.divisions;
    // Whether the previous step ended with a topological change (which
    // changes W by itself; its rise is not the integrator's).
    let mut rewrote = false;
    let (mut min_dt, mut max_dt) = (f64::INFINITY, 0.0f64);
    while t_end - sim.tissue.time > 1e-9 * dt {
        let last_step = t_end - sim.tissue.time <= dt;
        let ph = at_most(&p, dt.min(t_end - sim.tissue.time));
        let before = events(&sim);
        let t0 = sim.tissue.time;
        if let Err(e) = sim.step(&ph) {
            error = Some(e.to_string());
            break;
        }
        if !last_step {
            let h = sim.tissue.time - t0;
            min_dt = min_dt.min(h);
            max_dt = max_dt.max(h);
        }
        if let Some(e) = sim.last_energy() {
            let w = e.total();
            if sim.counters.steps > 1 && !rewrote && w > last + 1e-9 * last.abs() {
                rises += 1;
                max_rise = max_rise.max((w - last) / last.abs());
            }
            last = w;
        }
        rewrote = events(&sim) != before;
        let m = &sim.tissue.mesh;
        for c in m.cells() {
            min_volume = min_volume.min(crate::geometry::cell_volume(m, c));
        }
    }
    let energy_end = sim.energy(&p).total();
    let steps = sim.counters.steps;
    StabilityRow {
        method: method.to_string(),
        dt,
        completed: error.is_none(),
        error,
        steps,
        mean_dt: sim.tissue.time / steps.max(1) as f64,
        min_dt,
        max_dt,
        energy_rises: rises,
        max_rise,
        energy_start,
        energy_end,
        min_volume,
        i_to_h: sim.counters.i_to_h,
        h_to_i: sim.counters.h_to_i,
        cpu_s: match (c0, crate::sys::thread_cpu_seconds()) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        },
    }
}

/// The stability scan: explicit Euler at each of `explicit_dts` (ascending);
/// the largest `dt` below the first unstable one is the explicit limit; then
/// `scheme` at each multiple of that limit in `factors`. Returns the rows and
/// the limit (`None` if explicit Euler was unstable at the first `dt`).
pub fn stability_scan(
    cfg: &Config,
    mesh: &Mesh,
    explicit_dts: &[f64],
    scheme: Scheme,
    factors: &[f64],
    t_end: f64,
    progress: &mut dyn FnMut(&StabilityRow),
) -> (Vec<StabilityRow>, Option<f64>) {
    let mut rows = Vec::new();
    let mut limit = None;
    for &dt in explicit_dts {
        let r = stability_run(cfg, mesh, Scheme::Explicit, dt, t_end);
        progress(&r);
        let ok = r.stable();
        rows.push(r);
        if !ok {
            break;
        }
        limit = Some(dt);
    }
    if let Some(dt0) = limit {
        for &k in factors {
            let r = stability_run(cfg, mesh, scheme, k * dt0, t_end);
            progress(&r);
            rows.push(r);
        }
    }
    (rows, limit)
}

/// Stability rows as CSV.
pub fn stability_csv(rows: &[StabilityRow], limit: Option<f64>) -> String {
    let mut s = format!(
        "# largest stable explicit dt: {}\nmethod,dt,stable,completed,steps,mean_dt,min_dt,max_dt,energy_rises,max_rise,energy_start,energy_end,min_volume,i_to_h,h_to_i,cpu_s,error\n",
        limit.map_or("none".into(), |d| format!("{d:e}"))
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{:e},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.method,
            r.dt,
            r.stable(),
            r.completed,
            r.steps,
            csv_f(r.mean_dt),
            csv_f(r.min_dt),
            csv_f(r.max_dt),
            r.energy_rises,
            csv_f(r.max_rise),
            csv_f(r.energy_start),
            csv_f(r.energy_end),
            csv_f(r.min_volume),
            r.i_to_h,
            r.h_to_i,
            csv_f(r.cpu_s),
            r.error.as_deref().unwrap_or("").replace([',', '\n'], ";"),
        );
    }
    s
}
