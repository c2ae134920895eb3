//! Mechanical relaxation of a starting tissue to rest.
//!
//! A generated aggregate is a Voronoi tessellation of a random packing: its
//! cells' volumes spread from about 0.2 to 4.5 and its largest vertex force
//! is in the hundreds, far from the mechanical rest of a tissue of cells
//! with `V0 = 1` (the published 50-cell aggregate: volumes 0.968–0.988,
//! largest force about 5). Started as it is, the first steps of a run relax
//! this artefact violently (an explicit step at `dt = 1e-3` may move a vertex
//! by half a cell) and the start's memory lingers in the grown spheroid.
//!
//! [`relax`] runs the full model's step with the biology switched off — no
//! growth, no division, no tension fluctuations (`σ = 0`, every `γ_e = γ0`),
//! every `V0 = 1` — with **uniform face tensions** (`Γ = Γ_LNI = Γ_bulk`)
//! and the rearrangements on, so the relaxed tissue is one the run's own
//! rules accept. Uniform tensions because that is the state the published
//! aggregate is at rest in: under them its largest vertex force is 0.77
//! (8.65 under the default `Γ_LNI = 9`), and a generated 50-cell aggregate
//! relaxed so has its cell-volume spread (0.967–0.988 against 0.968–0.988;
//! relaxed under `Γ_LNI = 9` instead the spread is 0.90–1.01).
//!
//! The step is explicit Euler with a displacement limit:
//! `dt = min(dt_max, d_max / F_max)` with `F_max` the largest vertex force at
//! the start of the step, so no vertex moves more than `d_max = 0.01` however
//! far from rest the start is (generated: `F_max` 100–500); near rest the
//! step is explicit Euler's own `dt_max = 1e-3`. It stops when the largest
//! vertex force, evaluated afresh, is at most [`RelaxOptions::max_force`]
//! (default [`DEFAULT_MAX_FORCE`], the `mesh.relax_max_force` key). If that
//! takes longer than [`RelaxOptions::max_time`] (20 τ), the tissue is
//! accepted when its largest force is at most [`RelaxOptions::accept_force`]
//! (5) and refused otherwise.
//!
//! Rearrangements scatter a mesh's numbering: the elements a transition
//! makes or reuses lie anywhere in memory, and after the 20 τ of a large
//! relaxation a force evaluation of the 10⁵-cell aggregate took twice as
//! long as on the same mesh stored along the Z-order curve (196 against
//! 94 ms). So the relaxation renumbers the tissue spatially every
//! [`RELAX_RENUMBER_EVERY`] steps, and the relaxed mesh is stored along the
//! curve too, densely (a run from it starts at the kernel's speed). It
//! forgets the relaxation: its edges count as old, its time is zero.

use crate::energy::Mechanics;
use crate::mesh::{Mesh, Vec3};
use crate::run::{NoProgress, Progress};
use crate::sim::{SimError, SimParams, Simulation};
use crate::tissue::Tissue;

/// The default rest criterion: the largest vertex force of a relaxed
/// aggregate under uniform tensions (the published 50-cell aggregate's is
/// 0.77 under them; a generated one starts between 100 and 500).
pub const DEFAULT_MAX_FORCE: f64 = 0.5;

/// The largest vertex force accepted after [`RelaxOptions::max_time`].
pub const DEFAULT_ACCEPT_FORCE: f64 = 5.0;

/// How to relax a tissue.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelaxOptions {
    /// Stop when no vertex force exceeds this (`Γ0 ℓ`).
    pub max_force: f64,
    /// Largest step (`τ`): explicit Euler's published step.
    pub dt_max: f64,
    /// Largest displacement of a vertex in one step (`ℓ`).
    pub max_displacement: f64,
    /// Stop after this much relaxation time (`τ`) if the criterion is not
    /// met by then ...
    pub max_time: f64,
    /// ... accepting the tissue if its largest force is at most
    /// `accept_force`, failing otherwise. In a large aggregate some vertex
    /// always sits on a fresh rearrangement (measured: a 5000-cell aggregate
    /// still has a largest force of 2.4 after 100 τ, with the rest of the
    /// tissue at rest), and a rule that keeps a short edge from transforming
    /// holds a force there. The default, [`DEFAULT_ACCEPT_FORCE`], is below
    /// the published aggregate's largest force under the default mechanics
    /// (8.65): such a start is no further from rest than the published one.
    pub accept_force: f64,
}

impl Default for RelaxOptions {
    fn default() -> Self {
        RelaxOptions {
            max_force: DEFAULT_MAX_FORCE,
            dt_max: 1e-3,
            max_displacement: 0.01,
            max_time: 20.0,
            accept_force: DEFAULT_ACCEPT_FORCE,
        }
    }
}

/// What a relaxation did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct RelaxReport {
    /// Steps taken.
    pub steps: u64,
    /// Relaxation time covered (`τ`).
    pub time: f64,
    /// Largest vertex force before the relaxation (`Γ0 ℓ`).
    pub max_force_before: f64,
    /// Largest vertex force after it (`Γ0 ℓ`).
    pub max_force: f64,
    /// Energy `W` before the relaxation (`Γ0 ℓ²`).
    pub energy_before: f64,
    /// Energy `W` after it (`Γ0 ℓ²`).
    pub energy: f64,
    /// I→H transitions made on the way.
    pub i_to_h: u64,
    /// H→I transitions made on the way.
    pub h_to_i: u64,
    /// Whether `max_force` was reached (else the tissue was accepted at
    /// `max_time` within `accept_force`).
    pub reached: bool,
}

/// Why a tissue could not be relaxed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RelaxError {
    /// A step of the relaxation failed.
    #[error("relaxation failed at t = {time}: {source}")]
    Step {
        /// Relaxation time of the failing step (`τ`).
        time: f64,
        /// The step's error.
        source: SimError,
    },
    /// After [`RelaxOptions::max_time`] the largest force is still above
    /// [`RelaxOptions::accept_force`].
    #[error(
        "not at rest after {time:.3} τ of relaxation ({steps} steps): largest vertex force {max_force:.3} > {threshold}"
    )]
    NotAtRest {
        /// Relaxation time covered (`τ`).
        time: f64,
        /// Steps taken.
        steps: u64,
        /// The largest vertex force at the end (`Γ0 ℓ`).
        max_force: f64,
        /// The force it had to be at most: `accept_force`.
        threshold: f64,
    },
    /// An option of [`RelaxOptions`] out of range.
    #[error("relaxation option `{key}`: {msg}")]
    Option {
        /// The option's field name.
        key: &'static str,
        /// What is wrong with its value.
        msg: String,
    },
}

/// The largest vertex force of a tissue and its energy.
pub fn max_force(t: &Tissue, p: &SimParams) -> (f64, f64) {
    let mut mech = Mechanics::new();
    mech.prepare(t, &p.energy);
    let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
    let e = mech.forces(t, &p.energy, &mut f);
    let fmax = t
        .mesh
        .vertices()
        .map(|v| f[v.idx()].norm())
        .fold(0.0, f64::max);
    (fmax, e.total())
}

/// The mechanics-only parameters a relaxation steps with: `p` with every
/// face tension equal to the bulk one (`Γ = Γ_LNI = Γ_bulk`: the published
/// aggregate is at rest under uniform tensions, see the module docs), growth,
/// division and fluctuations off, explicit Euler.
pub fn relaxation_params(p: &SimParams) -> SimParams {
    let mut q = *p;
    q.energy.gamma_surface = p.energy.gamma_bulk;
    q.energy.gamma_lni = p.energy.gamma_bulk;
    q.proliferation.k0 = 0.0;
    q.proliferation.growth_rate = 0.0;
    // A cell divides by its volume alone, growing or not (docs/fidelity.md):
    // a generated cell of volume up to 4.5 must not.
    q.proliferation.division_volume = f64::INFINITY;
    q.activity.sigma = 0.0;
    q.scheme = crate::integrate::Scheme::Explicit;
    q.renumber_every = RELAX_RENUMBER_EVERY;
    q
}

/// Steps between the spatial renumberings of a relaxation (module docs).
/// A renumbering costs about as much as a few steps; between two, the
/// transitions of a relaxation age the numbering (at 10⁵ cells a force
/// evaluation doubled over 20,000 steps).
pub const RELAX_RENUMBER_EVERY: u64 = 2000;

/// Relax `mesh` to rest under the mechanics of `p` (see the module docs).
/// Returns the relaxed mesh, stored densely along the Z-order curve, and
/// what was done. On one thread, reporting nothing: [`relax_with`] for the
/// threads and a progress report.
pub fn relax(
    mesh: Mesh,
    p: &SimParams,
    opts: &RelaxOptions,
) -> Result<(Mesh, RelaxReport), RelaxError> {
    relax_with(mesh, p, opts, false, &mut NoProgress)
}

/// How often [`relax_with`] reports its progress (in steps).
const PROGRESS_EVERY: u64 = 100;

/// [`relax`], with the force evaluation on the rayon pool of the caller
/// when `parallel` (the same result to the bit as on one thread) and the
/// progress reported to `progress` every `PROGRESS_EVERY` (100) steps: the
/// relaxation time covered in units of 10⁻³ τ, out of
/// [`RelaxOptions::max_time`], and the largest vertex force against the
/// criterion; at the end once more, the time covered out of itself. At
/// 10⁴ cells and more a relaxation runs for many minutes (benches/results/relax/), most of it the full `max_time`.
pub fn relax_with(
    mesh: Mesh,
    p: &SimParams,
    opts: &RelaxOptions,
    parallel: bool,
    progress: &mut dyn Progress,
) -> Result<(Mesh, RelaxReport), RelaxError> {
    let positive = |key, x: f64| {
        if x > 0.0 && x.is_finite() {
            Ok(())
        } else {
            Err(RelaxError::Option {
                key,
                msg: format!("must be positive and finite, got {x}"),
            })
        }
    };
    positive("max_force", opts.max_force)?;
    positive("dt_max", opts.dt_max)?;
    positive("max_displacement", opts.max_displacement)?;
    positive("max_time", opts.max_time)?;
    positive("accept_force", opts.accept_force)?;
    let q = relaxation_params(p);
    let mut sim = Simulation::new(Tissue::new(mesh, q.activity.gamma0), 0);
    sim.set_parallel(parallel);
    sim.start(&q);
    let milli = |t: f64| (t * 1e3).round() as u64;
    let total = milli(opts.max_time);
    let (f0, e0) = max_force(&sim.tissue, &q);
    let mut report = RelaxReport {
        max_force_before: f0,
        energy_before: e0,
        max_force: f0,
        energy: e0,
        ..RelaxReport::default()
    };
    // The loop ends only on a fresh evaluation (or the start's): `fmax` and
    // `energy` then describe the final state.
    let (mut fmax, mut energy) = (f0, e0);
    while fmax > opts.max_force {
        if sim.tissue.time >= opts.max_time {
            (fmax, energy) = max_force(&sim.tissue, &q);
            if fmax <= opts.accept_force {
                break;
            }
            progress.finish("not at rest");
            return Err(RelaxError::NotAtRest {
                time: sim.tissue.time,
                steps: report.steps,
                max_force: fmax,
                threshold: opts.accept_force,
            });
        }
        let dt = opts.dt_max.min(opts.max_displacement / fmax);
        let step = SimParams { dt, ..q };
        if let Err(source) = sim.step(&step) {
            progress.finish("failed");
            return Err(RelaxError::Step {
                time: sim.tissue.time,
                source,
            });
        }
        report.steps += 1;
        if report.steps.is_multiple_of(PROGRESS_EVERY) {
            progress.update(
                milli(sim.tissue.time),
                total,
                &format!(
                    "largest force {:.3} (rest: {})",
                    sim.last_max_force(),
                    opts.max_force
                ),
            );
        }
        // The step's own forces (at its start) choose the next step; the
        // rest criterion is checked on a fresh evaluation.
        fmax = sim.last_max_force();
        if fmax <= opts.max_force {
            (fmax, energy) = max_force(&sim.tissue, &q);
        }
    }
    report.reached = fmax <= opts.max_force;
    report.time = sim.tissue.time;
    report.max_force = fmax;
    report.energy = energy;
    report.i_to_h = sim.counters.i_to_h;
    report.h_to_i = sim.counters.h_to_i;
    // The work done is the time covered (short of `max_time` when the
    // criterion was met early).
    let done = milli(report.time);
    progress.update(done, done, "done");
    progress.finish(&format!(
        "relaxed: {:.3} τ, largest force {:.3}",
        report.time, report.max_force
    ));
    let (vs, es, fs) = crate::mesh::morton_order(&sim.tissue.mesh);
    let (m, _) = sim.tissue.mesh.compact_in_order(&vs, &es, &fs);
    Ok((m, report))
}
