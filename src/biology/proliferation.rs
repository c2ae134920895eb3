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
//!
//! The two random decisions, who starts to grow and the cleavage plane's
//! vector `w`, come from the run's generator, or from a [`DecisionList`]
//! given in advance (the side-by-side with the original code).

use crate::mesh::{CellId, Vec3};
use crate::tissue::{Layer, Tissue};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};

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
/// `starts(cell, probability)` decides for each candidate, in ascending cell
/// order: the generator's draw `u < probability` ([`draw`]), or a
/// [`DecisionList`]'s entry.
pub fn start_growth(
    t: &mut Tissue,
    p: &ProliferationParams,
    dt: f64,
    mut starts: impl FnMut(CellId, f64) -> bool,
) -> usize {
    let mut started = 0;
    for c in t.mesh.cells() {
        let i = c.idx();
        if t.growing[i] || !is_living(t.layer[i], p.lambda) {
            continue;
        }
        let prob = p.k0 * profile_factor(p.profile, t.layer[i], p.lambda) * dt;
        if starts(c, prob) {
            t.growing[i] = true;
            started += 1;
        }
    }
    started
}

/// The generator's decision for [`start_growth`]: one uniform number `u` per
/// candidate, a start when `u < probability`.
pub fn draw<R: rand::Rng + ?Sized>(rng: &mut R) -> impl FnMut(CellId, f64) -> bool + '_ {
    use rand::RngExt;
    move |_, prob| rng.random::<f64>() < prob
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

/// Growth starts and cleavage-plane vectors given in advance: the
/// alternative to the generator for proliferation's two random decisions
/// ([`crate::sim::Simulation::follow`]), so that two codes can take the same
/// ones (the side-by-side with the original code, validation/gvm/; the file
/// format is [`crate::io::decisions`]'s).
///
/// * **Growth starts**: in step `s`, a living, non-growing cell starts to
///   grow if `(s, cell)` is listed (instead of with probability
///   `k0 f(l) dt`); a listed cell that is then necrotic or already growing
///   is passed over, as the generator's draw would pass it over.
/// * **Planes**: a cell's `K`-th division attempt in the run (counted from
///   0, postponed attempts included) tries the listed vectors `w` of
///   `(cell, K)` in order, each giving the plane of the cube rule
///   ([`crate::rewrite::PlaneRule::Cube`]: normal `a × w`) with `w` given
///   instead of drawn; the first its rules accept is taken. When all are
///   rejected the division is postponed (the attempt is spent). An attempt
///   with no vector listed stops the run.
///
/// The list names cells by their handles: a loaded tissue's cells are its
/// file's cells in order, and a division's new cell takes the next free
/// handle (the number of cells before it, in a simulation, where no cell
/// dies); the dividing cell keeps its handle for the daughter on the side
/// the normal points to. Steps are the simulation's step count when the step
/// begins ([`crate::sim::Counters::steps`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DecisionList {
    /// Where the list came from (named in errors).
    pub source: String,
    starts: BTreeSet<(u64, CellId)>,
    planes: BTreeMap<(CellId, u32), Vec<Vec3>>,
    attempts: BTreeMap<CellId, u32>,
    divisions: Vec<ListedDivision>,
}

/// A division attempt made with a [`DecisionList`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ListedDivision {
    /// The simulation's step count when the step began ([`crate::sim::Counters::steps`]).
    pub step: u64,
    /// The dividing cell.
    pub cell: CellId,
    /// The cell's attempt number `K`.
    pub attempt: u32,
    /// The index of the vector taken among the attempt's tries, or `None`
    /// when all were rejected (postponed).
    pub taken: Option<usize>,
    /// The new daughter (`None` when postponed).
    pub daughter: Option<CellId>,
}

impl DecisionList {
    /// An empty list (nothing starts to grow; every division attempt stops
    /// the run).
    pub fn new(source: impl Into<String>) -> Self {
        Self {
            source: source.into(),
            ..Default::default()
        }
    }

    /// List a growth start of `cell` in step `step`.
    pub fn add_start(&mut self, step: u64, cell: CellId) {
        self.starts.insert((step, cell));
    }

    /// List a further try `w` for `cell`'s division attempt `attempt`.
    pub fn add_plane(&mut self, cell: CellId, attempt: u32, w: Vec3) {
        self.planes.entry((cell, attempt)).or_default().push(w);
    }

    /// Whether `cell` is listed to start growing in step `step`.
    pub fn starts(&self, step: u64, cell: CellId) -> bool {
        self.starts.contains(&(step, cell))
    }

    /// Spend `cell`'s next division attempt: its number and its tries
    /// (`Err` naming the list when none is listed).
    pub fn next_attempt(&mut self, cell: CellId) -> Result<(u32, Vec<Vec3>), String> {
        let k = self.attempts.entry(cell).or_insert(0);
        let attempt = *k;
        *k += 1;
        match self.planes.get(&(cell, attempt)) {
            Some(ws) => Ok((attempt, ws.clone())),
            _ => Err(format!(
                "the decision list {} has no plane for the division of {cell} (its attempt {attempt})",
                self.source
            )),
        }
    }

    /// Record the outcome of a division attempt.
    pub fn record(&mut self, d: ListedDivision) {
        self.divisions.push(d);
    }

    /// The division attempts made with this list so far, in order.
    pub fn divisions(&self) -> &[ListedDivision] {
        &self.divisions
    }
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
                start_growth(&mut t, &p, dt, draw(&mut rng));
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

    /// Each call spends one attempt of the cell: its tries in the order
    /// listed, then the next attempt's, then an error naming the list.
    #[test]
    fn a_decision_list_spends_one_attempt_per_call() {
        let (a, b) = (CellId::from_idx(3), CellId::from_idx(8));
        let w = |x: f64| Vec3::new(x, 0.5, -0.5);
        let mut list = DecisionList::new("my.list");
        list.add_plane(a, 1, w(0.3));
        list.add_plane(a, 0, w(0.1));
        list.add_plane(b, 0, w(0.9));
        list.add_plane(a, 0, w(0.2));
        list.add_start(4, b);
        assert!(list.starts(4, b) && !list.starts(4, a) && !list.starts(5, b));
        assert_eq!(list.next_attempt(a).unwrap(), (0, vec![w(0.1), w(0.2)]));
        assert_eq!(list.next_attempt(a).unwrap(), (1, vec![w(0.3)]));
        let e = list.next_attempt(a).unwrap_err();
        assert!(
            e.contains("my.list") && e.contains(&a.to_string()) && e.contains("attempt 2"),
            "{e}"
        );
        assert_eq!(list.next_attempt(b).unwrap(), (0, vec![w(0.9)]));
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
