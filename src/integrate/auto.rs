//! `integrator.kind = "auto"`: the integrator the measured map picks for a
//! configuration (docs/integrators.md, "The map").
//!
//! What the map shows, from ensembles of 8 replicas at σ = 0 and 0.2 on a
//! relaxed 104-cell start with growth over 2 τ, against a converged explicit
//! reference (`benches/results/integrators/`):
//! - the volume stiffness `κ_V` is what decides: explicit Euler's largest
//!   step that ran in every replica falls as `0.25/κ_V` from `κ_V = 10³` on
//!   (`5e-4` exploded in 3 of 8 replicas at `10³`, `5e-5` in 1 of 8 at `10⁴`
//!   with σ = 0.2), while the semi-implicit step's mean step stays at
//!   3.4–3.8e-3;
//! - below [`SEMI_IMPLICIT_FROM_KAPPA`] explicit Euler within that bound is
//!   as cheap as the semi-implicit step or cheaper, and equal on every
//!   converged statistic; from it on the semi-implicit step is cheaper on the
//!   shape statistics (5.5–7.3× at `10⁴`, 31–65× at `10⁵`), but without active
//!   noise (σ = 0) its rearrangement rates are a third of explicit Euler's
//!   converged ones (it does not enter a cycle of rearrangements at one
//!   junction that explicit Euler enters: docs/integrators.md).
//!
//! So `"auto"` takes explicit Euler below that stiffness, at the configured
//! `integrator.dt` or, where that would be unstable, at the measured stable
//! bound ([`explicit_stable_dt`]); and the semi-implicit step (its
//! `integrator.*` parameters as configured, `dt_min` at most
//! [`DT_MIN_KAPPA`]`/κ_V`) from it on. Its choice and the
//! reason are one line ([`Choice`]'s `Display`) that a run writes to its log
//! and to `summary.json`.

use super::{semi_implicit, Scheme};

/// From this volume stiffness up `"auto"` takes the semi-implicit step.
pub const SEMI_IMPLICIT_FROM_KAPPA: f64 = 1e4;

/// The semi-implicit step's smallest step times `κ_V`, at most: `"auto"`
/// lowers `integrator.dt_min` to `DT_MIN_KAPPA/κ_V` where that is smaller
/// (below `κ_V = 10⁴` it is not). At `κ_V = 10⁶` the default `1e-7`, only
/// 10× below the volumes' relaxation time `1/κ_V`, stopped one run of 8
/// after a division (the relaxation threw an edge through zero length
/// farther than `ℓ_th` at every step down to `1e-7`); with `1e-9` all 8 ran
/// (docs/integrators.md, "The map").
pub const DT_MIN_KAPPA: f64 = 1e-3;

/// Explicit Euler's largest step where the fresh edges bound it (the
/// published `κ_V = 10²`: `4e-3` explodes in one replica of 8 on a 500-cell
/// start; `3e-3` ran in every replica on a 104-cell one but changed the
/// rearrangement rates, as `2e-3` did).
pub const EXPLICIT_FRESH_EDGE_DT: f64 = 2e-3;

/// The volume stiffness times explicit Euler's largest stable step where the
/// volume term bounds it (`κ_V ≥ 10³`: `dt = 0.25/κ_V` ran in every replica,
/// `0.5/κ_V` exploded in some).
pub const EXPLICIT_VOLUME_DT_KAPPA: f64 = 0.25;

/// Explicit Euler's largest stable step at the volume stiffness `kappa_v`, as
/// measured (docs/integrators.md): the smaller of the fresh edges' bound and
/// the volume term's.
pub fn explicit_stable_dt(kappa_v: f64) -> f64 {
    if kappa_v > 0.0 {
        EXPLICIT_FRESH_EDGE_DT.min(EXPLICIT_VOLUME_DT_KAPPA / kappa_v)
    } else {
        EXPLICIT_FRESH_EDGE_DT
    }
}

/// What `"auto"` picked, with its step and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Choice {
    /// The scheme picked.
    pub scheme: Scheme,
    /// The step: explicit Euler's, or the semi-implicit step's first one.
    pub dt: f64,
    /// Why, in one line's words.
    pub reason: String,
}

/// The choice for volume stiffness `kappa_v`, configured step `dt` and the
/// semi-implicit step's parameters `semi`.
pub fn choose(kappa_v: f64, dt: f64, semi: semi_implicit::Params) -> Choice {
    if kappa_v >= SEMI_IMPLICIT_FROM_KAPPA {
        let floor = DT_MIN_KAPPA / kappa_v;
        let lowered = if semi.dt_min > floor {
            format!(
                "; integrator.dt_min = {:e} lowered to {floor:e} ({DT_MIN_KAPPA:e}/κ_V)",
                semi.dt_min
            )
        } else {
            String::new()
        };
        let semi = semi_implicit::Params {
            dt_min: semi.dt_min.min(floor),
            ..semi
        };
        return Choice {
            scheme: Scheme::SemiImplicit(semi),
            dt,
            reason: format!(
                "mechanics.kappa_v = {kappa_v:e} ≥ {SEMI_IMPLICIT_FROM_KAPPA:e}: explicit Euler would need dt ≤ {:.2e}, the semi-implicit step is cheaper at equal shapes (its rearrangement rates are lower than explicit Euler's: docs/integrators.md){lowered}",
                explicit_stable_dt(kappa_v)
            ),
        };
    }
    let bound = explicit_stable_dt(kappa_v);
    let (dt, why) = if dt <= bound {
        (
            dt,
            format!("integrator.dt = {dt:e} (within the stable bound {bound:.2e})"),
        )
    } else {
        (
            bound,
            format!("dt = {bound:.2e}, the measured stable bound (integrator.dt = {dt:e} would be unstable)"),
        )
    };
    Choice {
        scheme: Scheme::Explicit,
        dt,
        reason: format!(
            "mechanics.kappa_v = {kappa_v:e} < {SEMI_IMPLICIT_FROM_KAPPA:e}: explicit Euler is cheaper at equal accuracy; {why}"
        ),
    }
}

/// `integrator.kind = "auto" picked …: reason`.
impl std::fmt::Display for Choice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "integrator.kind = \"auto\" picked {} (dt = {:e}): {}",
            self.scheme, self.dt, self.reason
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stable_bound_follows_the_volume_term_above_the_published_stiffness() {
        assert_eq!(explicit_stable_dt(100.0), 2e-3);
        assert_eq!(explicit_stable_dt(1e3), 2.5e-4);
        assert_eq!(explicit_stable_dt(1e6), 2.5e-7);
        assert_eq!(explicit_stable_dt(0.0), 2e-3);
    }
}
