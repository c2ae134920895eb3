use crate::energy::{EnergyParams, EnergyTerms, Mechanics};
use crate::mesh::{Vec3, VertexId};
use crate::tissue::Tissue;

/// Why a step could not be taken.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum StepError {
    /// A force was NaN or infinite.
    #[error("non-finite force on {vertex} at t = {time}")]
    NonFiniteForce {
        /// The vertex.
        vertex: VertexId,
        /// The time of the step.
        time: f64,
    },
}

/// Explicit Euler stepper with a reusable force buffer.
#[derive(Clone, Debug, Default)]
pub struct Explicit {
    forces: Vec<Vec3>,
    /// The squared norm of the largest force of the last step.
    largest: f64,
}

impl Explicit {
    /// A stepper with an empty force buffer.
    pub fn new() -> Self {
        Self::default()
    }

    /// The norm of the largest force of the last step.
    pub fn largest_force(&self) -> f64 {
        self.largest.sqrt()
    }

    /// The vertex slot with the largest force of the last step (the first
    /// of equals).
    pub fn largest_force_vertex(&self) -> VertexId {
        let i = self
            .forces
            .iter()
            .position(|f| f.norm_squared() == self.largest);
        VertexId::from_idx(i.unwrap_or(0))
    }

    /// One step of length `dt` (friction `η = 1`). Returns the energy at the
    /// start of the step; the cell volumes in `mech` are those of the start too.
    /// On a non-finite force nothing moves.
    pub fn step(
        &mut self,
        t: &mut Tissue,
        mech: &mut Mechanics,
        p: &EnergyParams,
        dt: f64,
    ) -> Result<EnergyTerms, StepError> {
        mech.prepare(t, p);
        self.forces.resize(t.mesh.vertex_capacity(), Vec3::zeros());
        let terms = mech.forces(t, p, &mut self.forces);
        // A component is finite iff it times 0 is 0 (inf·0 and NaN·0 are
        // NaN): one branch-free test over all forces, with the largest
        // (dead slots have no force), then the update.
        let (probe, largest) = probe_forces(&self.forces);
        self.largest = largest;
        if probe != 0.0 {
            let bad = self
                .forces
                .iter()
                .position(|f| !(f.x.is_finite() && f.y.is_finite() && f.z.is_finite()))
                .unwrap_or(0);
            // Nothing moves: a state with non-finite positions is never kept.
            return Err(StepError::NonFiniteForce {
                vertex: VertexId::from_idx(bad),
                time: t.time,
            });
        }
        move_by(t.mesh.positions_mut(), &self.forces, dt);
        t.time += dt;
        Ok(terms)
    }
}

// The two passes over all forces, compiled for the CPU's best registers too
// (the same bits: no operation changes).
crate::energy::v4::simd_fn! {
    /// The sum of every force component times 0, and the largest squared
    /// norm; four vertices side by side (four independent sums and maxima).
    fn probe_forces<S>(_s, forces: &[Vec3]) -> (f64, f64) {
        let (mut probe, mut largest) = ([0.0; 4], [0.0f64; 4]);
        for four in forces.chunks(4) {
            for (k, f) in four.iter().enumerate() {
                probe[k] += f.x * 0.0 + f.y * 0.0 + f.z * 0.0;
                largest[k] = largest[k].max(f.norm_squared());
            }
        }
        (probe.iter().sum(), largest.iter().fold(0.0, |a, &b| a.max(b)))
    }
}

crate::energy::v4::simd_fn! {
    /// `r ← r + dt F`, vertex by vertex.
    fn move_by<S>(_s, pos: &mut [Vec3], forces: &[Vec3], dt: f64) {
        for (r, f) in pos.iter_mut().zip(forces) {
            *r += dt * f;
        }
    }
}

/// Relax a tissue mechanically (no biology) for `duration` time units.
/// Returns the energy after the last step.
pub fn relax(
    t: &mut Tissue,
    p: &EnergyParams,
    dt: f64,
    duration: f64,
) -> Result<EnergyTerms, StepError> {
    let mut mech = Mechanics::new();
    let mut stepper = Explicit::new();
    let steps = (duration / dt).round() as usize;
    for _ in 0..steps {
        stepper.step(t, &mut mech, p, dt)?;
    }
    mech.prepare(t, p);
    Ok(mech.energy(t, p))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Without rearrangements the dynamics is a gradient flow: W falls at every
    /// step while every edge is longer than `l_new = 1e-3` (well below the
    /// rearrangement threshold
    /// `l_th`, where the run loop's I→H transitions take over; an edge left to collapse
    /// overshoots zero length, where the line tension's gradient is singular).
    #[test]
    fn energy_decreases_at_every_step_without_biology() {
        let mut t = crate::testkit::fixture50();
        let p = EnergyParams::default();
        let mut mech = Mechanics::new();
        let mut st = Explicit::new();
        let mut last = f64::INFINITY;
        let mut steps = 0;
        loop {
            let lmin = t
                .mesh
                .edges()
                .map(|x| t.mesh.edge_length(x))
                .fold(f64::INFINITY, f64::min);
            if lmin < 1e-3 || steps == 5000 {
                break;
            }
            let e = st.step(&mut t, &mut mech, &p, 1e-3).unwrap().total();
            assert!(e < last, "step {steps}: W rose from {last} to {e}");
            last = e;
            steps += 1;
        }
        assert!(
            steps > 10,
            "an edge reached the threshold after only {steps} steps"
        );
        crate::mesh::validate(&t.mesh).unwrap();
    }

    #[test]
    fn a_non_finite_force_moves_nothing() {
        let mut t = crate::testkit::fixture50();
        t.edge_tension[3] = f64::NAN;
        let before = t.mesh.positions().to_vec();
        let p = EnergyParams::default();
        let err = Explicit::new()
            .step(&mut t, &mut Mechanics::new(), &p, 1e-3)
            .unwrap_err();
        assert!(matches!(err, StepError::NonFiniteForce { .. }));
        assert_eq!(t.mesh.positions(), &before[..]);
        assert_eq!(t.time, 0.0);
    }
}
