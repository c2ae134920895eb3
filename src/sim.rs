//! The simulation driver: one time step of the full model, in a fixed order.
//!
//! A step of length `dt`:
//!
//! 1. forces at the current positions and an explicit Euler move (the cell
//!    volumes of this evaluation serve the rest of the step);
//! 2. growth of the preferred volumes and start of growth (random);
//! 3. the active edge tensions' Ornstein–Uhlenbeck update (random);
//! 4. division of every growing cell whose volume reached the division volume
//!    (ascending cell order; random cleavage planes);
//! 5. the rearrangement sweep (I→H, H→I);
//! 6. layers and face classes recomputed if the topology changed.
//!
//! All randomness comes from one seeded generator, consumed in this order, so
//! a seed fixes the trajectory whatever the thread count. New edges (from
//! divisions and rearrangements) draw their tension from the stationary law
//! `N(γ0, σ_e²)` of their Ornstein–Uhlenbeck process, `σ_e` judged from the
//! layers after the rewrite (a division's daughters keep the parent's layer
//! until the layers are recomputed after all of the step's divisions).

use crate::biology::proliferation::{self, ProliferationParams};
use crate::biology::{edge_sigma, stationary_draw, update_tensions, ActivityParams};
use crate::energy::{EnergyParams, EnergyTerms, Mechanics};
use crate::integrate::{Explicit, ImplicitError, SemiImplicit, StepError};
use crate::rewrite::{
    divide_random, near_vertex_eps, sweep_candidates, RearrangementParams, RejectionMemo,
};
use crate::tissue::Tissue;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

/// Every parameter of the dynamics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimParams {
    pub energy: EnergyParams,
    pub proliferation: ProliferationParams,
    /// Active edge tensions: amplitude `σ`, persistence `τ_m`, baseline `γ0`.
    pub sigma: f64,
    pub tau_m: f64,
    pub gamma0: f64,
    /// Rearrangements: threshold `ℓ_th`, new length `ℓ_new`, minimum age.
    pub l_th: f64,
    pub l_new: f64,
    pub min_age: f64,
    /// Cleavage-plane draws before a division is postponed.
    pub max_division_tries: usize,
    /// Time step (the largest one, for the semi-implicit integrator).
    pub dt: f64,
    /// Semi-implicit (linearly implicit backward Euler) instead of explicit Euler.
    pub implicit: bool,
}

impl SimParams {
    pub fn from_config(c: &crate::io::config::Config) -> Self {
        let lambda = c.proliferation.lambda;
        Self {
            energy: EnergyParams {
                kappa_v: c.mechanics.kappa_v,
                gamma_surface: c.mechanics.gamma_surface,
                gamma_lni: c.mechanics.gamma_lni,
                gamma_bulk: c.mechanics.gamma_bulk,
                lambda,
            },
            proliferation: ProliferationParams {
                lambda,
                k0: c.proliferation.k0,
                growth_rate: c.proliferation.growth_rate,
                profile: c.proliferation.profile,
                division_volume: c.proliferation.division_volume,
            },
            sigma: c.activity.sigma,
            tau_m: c.activity.tau_m,
            gamma0: c.activity.gamma0,
            l_th: c.rearrangement.l_th,
            l_new: c.rearrangement.l_new,
            min_age: c.rearrangement.min_age,
            max_division_tries: c.division.max_tries,
            dt: c.integrator.dt,
            implicit: c.integrator.kind == crate::io::config::IntegratorKind::Implicit,
        }
    }
}

/// Event counters of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counters {
    pub steps: u64,
    pub divisions: u64,
    /// Divisions put off because no valid cleavage plane was found.
    pub postponed_divisions: u64,
    pub i_to_h: u64,
    pub h_to_i: u64,
    /// Triggered transitions that a topological rule rejected.
    pub rejected_transitions: u64,
}

/// Why the simulation stopped mid-step.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum SimError {
    #[error(transparent)]
    Step(#[from] StepError),
    #[error(transparent)]
    Implicit(#[from] ImplicitError),
}

/// The semi-implicit stepper's reusable matrix and factorization: caches
/// only (a step depends on the current state alone), so a copy starts afresh.
#[derive(Default)]
struct ImplicitSlot(Option<SemiImplicit>);

impl Clone for ImplicitSlot {
    fn clone(&self) -> Self {
        ImplicitSlot(None)
    }
}

impl std::fmt::Debug for ImplicitSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

/// A running simulation: the tissue, its generator and its counters.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Simulation {
    pub tissue: Tissue,
    pub rng: Pcg64,
    pub counters: Counters,
    #[serde(skip)]
    mech: Mechanics,
    #[serde(skip)]
    stepper: Explicit,
    #[serde(skip)]
    implicit: ImplicitSlot,
    #[serde(skip)]
    last_energy: Option<EnergyTerms>,
    #[serde(skip)]
    short_edges: Vec<crate::mesh::EdgeId>,
    #[serde(skip)]
    memo: RejectionMemo,
}

impl Simulation {
    pub fn new(tissue: Tissue, seed: u64) -> Self {
        Self {
            tissue,
            rng: Pcg64::seed_from_u64(seed),
            counters: Counters::default(),
            mech: Mechanics::new(),
            stepper: Explicit::new(),
            implicit: ImplicitSlot::default(),
            last_energy: None,
            short_edges: Vec::new(),
            memo: RejectionMemo::default(),
        }
    }

    /// Prepare a fresh tissue: layers, and edge tensions drawn from the
    /// stationary law of their Ornstein–Uhlenbeck process.
    pub fn start(&mut self, p: &SimParams) {
        self.tissue.update_layers();
        if p.sigma > 0.0 {
            let t = &mut self.tissue;
            let lambda = p.proliferation.lambda;
            for e in t.mesh.edges().collect::<Vec<_>>() {
                let s = edge_sigma(&t.mesh, &t.layer, lambda, p.sigma, e);
                t.edge_tension[e.idx()] = stationary_draw(p.gamma0, s, &mut self.rng);
            }
        }
    }

    /// Evaluate forces on the rayon pool of the caller (bitwise the same result).
    pub fn set_parallel(&mut self, on: bool) {
        self.mech.parallel = on;
    }

    /// The energy at the start of the last step.
    pub fn last_energy(&self) -> Option<EnergyTerms> {
        self.last_energy
    }

    /// The current energy (evaluated now).
    pub fn energy(&mut self, p: &SimParams) -> EnergyTerms {
        self.mech.prepare(&self.tissue, &p.energy);
        self.mech.energy(&self.tissue, &p.energy)
    }

    /// One step of the full model.
    pub fn step(&mut self, p: &SimParams) -> Result<(), SimError> {
        let (terms, h) = if p.implicit {
            let st = self.implicit.0.get_or_insert_with(|| {
                let mut st = SemiImplicit::default();
                if let Some(l) = st.limits.as_mut() {
                    l.l_th = p.l_th;
                    l.v_div = p.proliferation.division_volume;
                    // An edge that a topological rule keeps from transforming
                    // may shrink towards zero length, where the line tension's
                    // gradient has a kink: requiring W to fall there would
                    // halve the step without end. The event limits stay.
                    l.monotone = false;
                }
                st
            });
            let terms = st.step(&mut self.tissue, &mut self.mech, &p.energy, p.dt)?;
            (terms, st.last_dt())
        } else {
            let terms = self
                .stepper
                .step(&mut self.tissue, &mut self.mech, &p.energy, p.dt)?;
            (terms, p.dt)
        };
        self.last_energy = Some(terms);
        // The biology advances by the step actually taken.
        let p = &SimParams { dt: h, ..*p };
        let t = &mut self.tissue;
        let lambda = p.proliferation.lambda;
        proliferation::grow(t, &p.proliferation, p.dt);
        proliferation::start_growth(t, &p.proliferation, p.dt, &mut self.rng);
        let activity = ActivityParams {
            sigma: p.sigma,
            tau_m: p.tau_m,
            gamma0: p.gamma0,
        };
        update_tensions(t, &activity, lambda, p.dt, &mut self.rng);
        let rng = &mut self.rng;
        let ready = proliferation::ready_to_divide(t, self.mech.cell_volumes(), &p.proliferation);
        if !ready.is_empty() {
            let centre = crate::geometry::tissue_centre(&t.mesh);
            let eps = near_vertex_eps(p.l_th);
            for c in ready {
                let tries = p.max_division_tries;
                match divide_random(&mut t.mesh, c, centre, rng, tries, eps) {
                    Ok(d) => {
                        t.adopt_edges(&d.new_edges, |t, e| new_tension(t, e, p, rng));
                        t.adopt_faces(&d.new_faces);
                        t.adopt_cell(d.parent, 1.0);
                        t.adopt_cell(d.daughter, 1.0);
                        self.counters.divisions += 1;
                    }
                    Err(_) => self.counters.postponed_divisions += 1,
                }
            }
            t.update_layers();
        }
        let rp = RearrangementParams {
            l_th: p.l_th,
            l_new: p.l_new,
            min_age: p.min_age,
        };
        // Candidates: edges that were short at the start of the step (a
        // margin of 2 ℓ_th catches edges that crossed the threshold during
        // it); their previous lengths and areas come from that evaluation.
        let mut short = std::mem::take(&mut self.short_edges);
        self.mech.edges_shorter_than(2.0 * p.l_th, &mut short);
        let mut triangles: Vec<crate::mesh::FaceId> = Vec::new();
        for &e in &short {
            if t.mesh.edge_alive(e) {
                for &f in t.mesh.edge_faces(e) {
                    if t.mesh.face_edges(f).len() == 3 {
                        triangles.push(f);
                    }
                }
            }
        }
        triangles.sort_unstable();
        triangles.dedup();
        let mech = &self.mech;
        let rep = sweep_candidates(
            t,
            &short,
            &triangles,
            |m, e| mech.last_edge_length(m, e),
            |m, f| mech.last_face_area(m, f),
            &rp,
            &mut self.memo,
            |t, e| new_tension(t, e, p, rng),
        );
        self.short_edges = short;
        self.counters.i_to_h += rep.i_to_h as u64;
        self.counters.h_to_i += rep.h_to_i as u64;
        self.counters.rejected_transitions += rep.rejected as u64;
        self.counters.steps += 1;
        Ok(())
    }
}

/// The tension of a new edge: a draw from its stationary law.
fn new_tension(t: &Tissue, e: crate::mesh::EdgeId, p: &SimParams, rng: &mut Pcg64) -> f64 {
    let s = edge_sigma(&t.mesh, &t.layer, p.proliferation.lambda, p.sigma, e);
    stationary_draw(p.gamma0, s, rng)
}
