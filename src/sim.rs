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
//! a seed fixes the trajectory whatever the thread count.

use crate::biology::proliferation::{self, ProliferationParams};
use crate::energy::{EnergyParams, EnergyTerms, Mechanics};
use crate::integrate::{Explicit, StepError};
use crate::tissue::Tissue;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

/// Every parameter of the dynamics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimParams {
    pub energy: EnergyParams,
    pub proliferation: ProliferationParams,
    /// Time step.
    pub dt: f64,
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
}

/// Why the simulation stopped mid-step.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum SimError {
    #[error(transparent)]
    Step(#[from] StepError),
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
    last_energy: Option<EnergyTerms>,
}

impl Simulation {
    pub fn new(tissue: Tissue, seed: u64) -> Self {
        Self {
            tissue,
            rng: Pcg64::seed_from_u64(seed),
            counters: Counters::default(),
            mech: Mechanics::new(),
            stepper: Explicit::new(),
            last_energy: None,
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
        let terms = self.stepper.step(&mut self.tissue, &mut self.mech, &p.energy, p.dt)?;
        self.last_energy = Some(terms);
        let t = &mut self.tissue;
        proliferation::grow(t, &p.proliferation, p.dt);
        proliferation::start_growth(t, &p.proliferation, p.dt, &mut self.rng);
        self.counters.steps += 1;
        Ok(())
    }
}
