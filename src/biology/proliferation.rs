//! Start of growth, growth of the preferred volume, and the division trigger
//! (docs/model.md §5).
//!
//! In each step of length `dt`, a living cell that is not growing starts to
//! grow with probability `k0 · f(l) · dt`, with `f(l) = 2^−(l−1)` (exponential
//! profile: nutrient halving per layer) or `f(l) = 1` (uniform), both zero for
//! `l > λ`. One uniform number is drawn per candidate cell per step, in
//! ascending cell order, so a seed fixes the outcome. A growing cell's `V0`
//! rises at `growth_rate`. A cell divides when its actual volume reaches
//! `division_volume` (2: two preferred volumes), growing or not (the original
//! code's rule; in practice it is almost always a growing cell; docs/model.md
//! §5, docs/fidelity.md). A growing cell that becomes necrotic (its layer
//! deepens) keeps growing: it committed to its division.

use crate::mesh::CellId;
use crate::tissue::{Layer, Tissue};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// The nutrient profile `f(l)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// `f(l) = 2^−(l−1)`.
    Exponential,
    /// `f(l) = 1`.
    Uniform,
}

/// Parameters of proliferation and growth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProliferationParams {
    /// Proliferative depth `λ`.
    pub lambda: u32,
    /// Base rate `k0` of starting to grow.
    pub k0: f64,
    /// Rate `g` at which a growing cell's `V0` rises.
    pub growth_rate: f64,
    /// Depth profile `f(l)` of the start-of-growth rate (docs/model.md §5).
    pub profile: Profile,
    /// Actual volume at which a cell divides (growing or not).
    pub division_volume: f64,
}

impl Default for ProliferationParams {
    fn default() -> Self {
        Self {
            lambda: 1,
            k0: 0.01,
            growth_rate: 1.0,
            profile: Profile::Exponential,
            division_volume: 2.0,
        }
    }
}

/// `f(l)`: zero for `l > λ` and for cells with no layer.
pub fn profile_factor(profile: Profile, layer: Layer, lambda: u32) -> f64 {
    let Some(l) = layer.depth().filter(|&l| l <= lambda) else {
        return 0.0;
    };
    match profile {
        Profile::Exponential => 0.5f64.powi(l as i32 - 1),
        Profile::Uniform => 1.0,
    }
}

/// Whether a cell of this layer is living: `1 ≤ l ≤ λ`.
pub fn is_living(layer: Layer, lambda: u32) -> bool {
    layer.depth().is_some_and(|l| l <= lambda)
}

/// Let living, non-growing cells start to grow; returns how many started.
pub fn start_growth<R: Rng + ?Sized>(
    t: &mut Tissue,
    p: &ProliferationParams,
    dt: f64,
    rng: &mut R,
) -> usize {
    let mut started = 0;
    for c in t.mesh.cells() {
        let i = c.idx();
        if t.growing[i] || !is_living(t.layer[i], p.lambda) {
            continue;
        }
        let prob = p.k0 * profile_factor(p.profile, t.layer[i], p.lambda) * dt;
        let u: f64 = rng.random();
        if u < prob {
            t.growing[i] = true;
            started += 1;
        }
    }
    started
}

/// Raise the preferred volume of growing cells.
pub fn grow(t: &mut Tissue, p: &ProliferationParams, dt: f64) {
    for c in t.mesh.cells() {
        if t.growing[c.idx()] {
            t.target_volume[c.idx()] += p.growth_rate * dt;
        }
    }
}

/// Cells whose actual volume (`volume(c)`) has reached the division volume,
/// in ascending order, whether they are growing or not (as the original code:
/// `tissue.topological_transitions` divides every cell whose volume is at
/// least 2; docs/fidelity.md).
pub fn ready_to_divide(
    t: &Tissue,
    volume: impl Fn(CellId) -> f64,
    p: &ProliferationParams,
) -> Vec<CellId> {
    t.mesh
        .cells()
        .filter(|&c| volume(c) >= p.division_volume)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    use crate::testkit::fixture50 as tissue;

    /// Over many independent trials, the fraction of cells of layer `l` that
    /// start to grow in one step matches `k0 f(l) dt` within 3 standard errors
    /// (binomial: `sqrt(p(1−p)/n)`).
    #[test]
    fn start_rate_per_layer_matches_the_profile() {
        let base = tissue();
        let lambda = 3;
        for profile in [Profile::Exponential, Profile::Uniform] {
            let p = ProliferationParams {
                lambda,
                k0: 0.5,
                profile,
                ..Default::default()
            };
            let dt = 0.1;
            let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
            let trials = 20000;
            let mut hits = [0usize; 8];
            let mut tries = [0usize; 8];
            let mut t = base.clone();
            for _ in 0..trials {
                for g in t.growing.iter_mut() {
                    *g = false;
                }
                start_growth(&mut t, &p, dt, &mut rng);
                for c in t.mesh.cells() {
                    let l = t.layer[c.idx()].depth().unwrap_or(0) as usize;
                    tries[l] += 1;
                    hits[l] += t.growing[c.idx()] as usize;
                }
            }
            let mut checked = 0;
            for l in 1..8 {
                if tries[l] == 0 {
                    continue;
                }
                let expect = p.k0 * profile_factor(profile, Layer::new(l as u32), lambda) * dt;
                let n = tries[l] as f64;
                let got = hits[l] as f64 / n;
                if expect == 0.0 {
                    assert_eq!(hits[l], 0, "layer {l} beyond lambda started growing");
                    continue;
                }
                let se = (expect * (1.0 - expect) / n).sqrt();
                assert!(
                    (got - expect).abs() < 3.0 * se,
                    "{profile:?} layer {l}: rate {got} vs {expect} (se {se})"
                );
                checked += 1;
            }
            assert!(checked >= 2, "too few layers checked");
        }
    }

    #[test]
    fn growth_raises_the_preferred_volume_linearly() {
        let mut t = tissue();
        let c = t.mesh.cells().next().unwrap();
        t.growing[c.idx()] = true;
        let p = ProliferationParams::default();
        for _ in 0..500 {
            grow(&mut t, &p, 1e-3);
        }
        assert!((t.target_volume[c.idx()] - 1.5).abs() < 1e-12);
        let other = t.mesh.cells().nth(1).unwrap();
        assert_eq!(t.target_volume[other.idx()], 1.0);
    }

    /// The division trigger is the volume alone: a cell that is not growing
    /// but has reached the division volume divides (the original code's
    /// rule), in the bulk and at the surface; below it, a growing cell does not.
    #[test]
    fn a_cell_at_the_division_volume_divides_whether_growing_or_not() {
        let mut t = tissue();
        let p = ProliferationParams::default();
        let bulk = t
            .mesh
            .cells()
            .find(|&c| t.layer[c.idx()].depth().is_some_and(|l| l > 1))
            .unwrap();
        let surface = t
            .mesh
            .cells()
            .find(|&c| t.layer[c.idx()] == Layer::SURFACE)
            .unwrap();
        let grower = t.mesh.cells().find(|&c| c != bulk && c != surface).unwrap();
        let mut volumes = vec![1.0; t.mesh.cell_capacity()];
        volumes[bulk.idx()] = 2.0;
        volumes[surface.idx()] = 2.5;
        volumes[grower.idx()] = 1.99;
        t.growing[grower.idx()] = true;
        assert!(!t.growing[bulk.idx()] && !t.growing[surface.idx()]);
        let mut want = vec![bulk, surface];
        want.sort();
        assert_eq!(ready_to_divide(&t, |c| volumes[c.idx()], &p), want);
    }

    #[test]
    fn profiles_vanish_beyond_lambda() {
        let l = Layer::new;
        assert_eq!(profile_factor(Profile::Exponential, l(1), 2), 1.0);
        assert_eq!(profile_factor(Profile::Exponential, l(2), 2), 0.5);
        assert_eq!(profile_factor(Profile::Exponential, l(3), 2), 0.0);
        assert_eq!(profile_factor(Profile::Uniform, l(2), 2), 1.0);
        assert_eq!(profile_factor(Profile::Uniform, l(3), 2), 0.0);
        // No layer: no growth.
        assert_eq!(profile_factor(Profile::Uniform, Layer::NONE, 2), 0.0);
        assert!(!is_living(Layer::NONE, 2));
    }
}
