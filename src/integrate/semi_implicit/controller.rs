//! The step-size controller: a PI controller on the local error estimate
//! (Gustafsson's PI, in Söderlind's notation, "Digital filters in adaptive
//! time-stepping", ACM TOMS 2003): with `ρ_n = err_n / tol` and `k = 2` (the
//! local error of a first-order method is `O(dt²)`),
//! ```text
//! dt_{n+1} = dt_n · clamp(safety · ρ_n^(−0.7/k) · ρ_{n−1}^(0.4/k), 1/5, 2).
//! ```
//! A rejected step (`ρ > 1`) is retried with `dt · max(1/5, safety · ρ^(−1/k))`;
//! a step that failed outright (a non-positive volume, an inverted face, a
//! non-finite value, an unconverged solve) with `dt/4`.

use serde::{Deserialize, Serialize};

const K: f64 = 2.0;
const SAFETY: f64 = 0.9;
const MAX_GROWTH: f64 = 2.0;
const MIN_SHRINK: f64 = 0.2;
/// Smallest `ρ` the controller takes into account (a vanishing error would
/// otherwise ask for an unbounded step).
const RHO_FLOOR: f64 = 1e-4;

/// The controller's state, part of the checkpointed run state (a resumed run
/// continues with the same step and the same warm start, bit for bit).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ControllerState {
    /// The step to try next (0 before the first step: take the configured one).
    pub dt: f64,
    /// `ρ` of the last accepted step (0 before the first).
    pub prev_rho: f64,
    /// The last accepted step's length.
    pub last_dt: f64,
    /// What the steps so far did (absent from older checkpoints: zero).
    #[serde(default)]
    pub counts: StepCounts,
}

/// Counters of the semi-implicit steps of a run, kept in its checkpoint so
/// that a resumed run reports the whole run's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StepCounts {
    /// Accepted steps.
    pub steps: u64,
    /// Trial steps rejected by the error estimate.
    pub rejected_error: u64,
    /// Trial steps that failed outright (a volume, face or edge check, a
    /// non-finite value, an unconverged solve).
    pub rejected_failure: u64,
    /// CG iterations (on `S`, or on the whole step matrix).
    pub cg_iterations: u64,
    /// Numeric Cholesky factorizations of `S`.
    pub factorizations: u64,
    /// Symbolic analyses of `S`.
    pub analyses: u64,
}

/// The next step after an accepted one with error ratio `rho`.
pub fn after_accept(dt: f64, rho: f64, prev_rho: f64) -> f64 {
    let r = rho.max(RHO_FLOOR);
    let factor = if prev_rho > 0.0 {
        SAFETY * r.powf(-0.7 / K) * prev_rho.max(RHO_FLOOR).powf(0.4 / K)
    } else {
        SAFETY * r.powf(-1.0 / K)
    };
    dt * factor.clamp(MIN_SHRINK, MAX_GROWTH)
}

/// The retry after a step rejected by the error estimate.
pub fn after_reject(dt: f64, rho: f64) -> f64 {
    dt * (SAFETY * rho.powf(-1.0 / K)).clamp(MIN_SHRINK, 0.9)
}

/// The retry after a step that failed outright.
pub fn after_failure(dt: f64) -> f64 {
    dt * 0.25
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_step_grows_on_small_errors_and_shrinks_on_large_ones() {
        assert!(after_accept(0.01, 0.1, 0.1) > 0.01);
        assert!(after_accept(0.01, 0.99, 0.99) < 0.01);
        assert!(after_accept(0.01, 0.0, 0.0) <= 0.02);
        assert!(after_reject(0.01, 4.0) < 0.01);
        assert!(after_reject(0.01, 1e9) >= 0.01 * MIN_SHRINK);
        // ρ = (dt/dt*)² → one rejection lands below dt*.
        let dt_star: f64 = 0.004;
        let dt = 0.01;
        let rho = (dt / dt_star).powi(2);
        assert!(after_reject(dt, rho) < dt_star);
    }
}
