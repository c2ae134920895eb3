//! Active edge tensions: an Ornstein–Uhlenbeck process per edge (docs/model.md §7).
//!
//! `dγ_e = −(γ_e − γ0)/τ_m dt + sqrt(2 σ_e²/τ_m) dW_e`, integrated exactly over
//! a step `dt`:
//!
//! `γ ← γ0 + (γ − γ0) e^{−dt/τ_m} + σ_e sqrt(1 − e^{−2 dt/τ_m}) ξ`, `ξ ~ N(0, 1)`,
//!
//! then clamped at 0 (a tension is never negative). The stationary law is
//! `N(γ0, σ_e²)` with autocorrelation `e^{−|Δt|/τ_m}`; new edges draw from it
//! ([`stationary_draw`]). `σ_e = σ` on an edge that belongs to at least one
//! living cell (layer `1 ≤ l ≤ λ`) and 0 otherwise, so necrotic edges relax
//! deterministically to `γ0`.
//!
//! **Random stream.** [`update_tensions`] visits the live edges in ascending
//! id order and draws exactly one normal for each, whatever its `σ_e`. The
//! draws an edge receives therefore depend only on the set of live edges, not
//! on the layer pattern: changing `λ` (or a cell turning necrotic) never shifts
//! the noise of the other edges. With `σ = 0` nothing fluctuates and no
//! normal is drawn at all.

use super::proliferation::is_living;
use crate::mesh::{EdgeId, Mesh};
use crate::tissue::{Layer, Tissue};
use rand::{Rng, RngExt};
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Parameters of the active tensions (config section `[activity]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActivityParams {
    /// Stationary standard deviation `σ` on living edges.
    pub sigma: f64,
    /// Persistence time `τ_m`.
    pub tau_m: f64,
    /// Mean tension `γ0`.
    pub gamma0: f64,
}

impl Default for ActivityParams {
    /// `σ = 0`, `τ_m = 1`, `γ0 = 1` (docs/model.md §7).
    fn default() -> Self {
        Self {
            sigma: 0.0,
            tau_m: 1.0,
            gamma0: 1.0,
        }
    }
}

/// The noise amplitude `σ_e` of edge `e`: `sigma` if one of the cells around
/// it is living (`1 ≤ layer ≤ lambda`), else 0. `layer` is indexed by cell slot
/// (as [`Tissue::layer`]); a cell beyond its end counts as not living.
pub fn edge_sigma(mesh: &Mesh, layer: &[Layer], lambda: u32, sigma: f64, e: EdgeId) -> f64 {
    let alive = mesh.edge_faces(e).iter().any(|&f| {
        mesh.face_cells(f)
            .iter()
            .any(|(c, _)| layer.get(c.idx()).is_some_and(|&l| is_living(l, lambda)))
    });
    if alive {
        sigma
    } else {
        0.0
    }
}

/// A tension drawn from the stationary law `N(γ0, σ_e²)`, clamped at 0.
pub fn stationary_draw<R: Rng + ?Sized>(gamma0: f64, sigma_e: f64, rng: &mut R) -> f64 {
    let xi: f64 = rng.sample(StandardNormal);
    (gamma0 + sigma_e * xi).max(0.0)
}

/// Advance every live edge's tension by one exact OU step of length `dt`
/// (module docs), with `σ_e` from the tissue's current layers and depth
/// `lambda`. Draws one normal per live edge, in ascending id order.
pub fn update_tensions<R: Rng + ?Sized>(
    tissue: &mut Tissue,
    params: &ActivityParams,
    lambda: u32,
    dt: f64,
    rng: &mut R,
) {
    tissue.sync_capacity();
    let x = dt / params.tau_m;
    let decay = (-x).exp();
    // 1 − e^{−2x} without cancellation for small steps.
    let spread = (-(-2.0 * x).exp_m1()).sqrt();
    let g0 = params.gamma0;
    let Tissue {
        mesh,
        layer,
        edge_tension,
        ..
    } = tissue;
    if params.sigma == 0.0 {
        // No fluctuations anywhere: every tension relaxes deterministically
        // and no random number is drawn (the stream then serves the other
        // random events alone, whatever the topology).
        // Every slot, dead ones too (a slot's tension is set anew when an
        // edge takes it): one branch-free loop.
        for g in edge_tension.iter_mut() {
            *g = (g0 + (*g - g0) * decay).max(0.0);
        }
        return;
    }
    for e in mesh.edges() {
        let xi: f64 = rng.sample(StandardNormal);
        let s = edge_sigma(mesh, layer, lambda, params.sigma, e);
        let g = &mut edge_tension[e.idx()];
        *g = (g0 + (*g - g0) * decay + s * spread * xi).max(0.0);
    }
}

/// Which edges belong to a living cell (`σ_e = σ`, [`edge_sigma`]), by edge
/// slot, kept up to date from the mesh's change log
/// ([`crate::mesh::Mesh::changes_since`]) and the cells whose living status
/// changed, so a step does not look up the cells around every edge again.
/// A cache: [`LivingEdges::update_tensions`] draws and sets exactly what
/// [`update_tensions`] does.
#[derive(Clone, Debug, Default)]
pub struct LivingEdges {
    /// The mesh's lineage and topology version and `λ` at the last update.
    key: Option<(u64, u64, u32)>,
    cell_living: Vec<bool>,
    edge_living: Vec<bool>,
    dirty: Vec<EdgeId>,
}

impl LivingEdges {
    /// Bring the flags up to date with `t` at depth `lambda`.
    pub fn update(&mut self, t: &Tissue, lambda: u32) {
        let m = &t.mesh;
        let changes = self
            .key
            .filter(|&(_, _, l)| l == lambda)
            .and_then(|(lineage, version, _)| m.changes_since(lineage, version));
        let living_edge = |e: EdgeId| edge_sigma(m, &t.layer, lambda, 1.0, e) > 0.0;
        self.edge_living.resize(m.edge_capacity(), false);
        let full = changes.is_none();
        if full {
            self.cell_living.clear();
        }
        self.cell_living.resize(m.cell_capacity(), false);
        self.dirty.clear();
        if let Some(ch) = changes {
            self.dirty.extend(ch.edges());
            for f in ch.faces().filter(|&f| m.face_alive(f)) {
                self.dirty.extend(m.face_edges(f).iter().map(|&(e, _)| e));
            }
        }
        for c in m.cells() {
            let now = t.layer.get(c.idx()).is_some_and(|&l| is_living(l, lambda));
            if now != self.cell_living[c.idx()] {
                self.cell_living[c.idx()] = now;
                if !full {
                    for &(f, _) in m.cell_faces(c) {
                        self.dirty.extend(m.face_edges(f).iter().map(|&(e, _)| e));
                    }
                }
            }
        }
        if full {
            for e in m.edges() {
                self.edge_living[e.idx()] = living_edge(e);
            }
        } else {
            for &e in &self.dirty {
                if m.edge_alive(e) {
                    self.edge_living[e.idx()] = living_edge(e);
                }
            }
        }
        self.key = Some((m.lineage(), m.topology_version(), lambda));
    }

    /// Whether live edge `e` belongs to a living cell, as of the last
    /// [`LivingEdges::update`] (false for an edge it has not seen).
    pub fn is_living(&self, e: EdgeId) -> bool {
        self.edge_living.get(e.idx()).copied().unwrap_or(false)
    }

    /// [`update_tensions`] with `σ_e` from these flags (updated first): the
    /// same draws and the same tensions.
    pub fn update_tensions<R: Rng + ?Sized>(
        &mut self,
        tissue: &mut Tissue,
        params: &ActivityParams,
        lambda: u32,
        dt: f64,
        rng: &mut R,
    ) {
        if params.sigma == 0.0 {
            return update_tensions(tissue, params, lambda, dt, rng);
        }
        tissue.sync_capacity();
        self.update(tissue, lambda);
        let x = dt / params.tau_m;
        let decay = (-x).exp();
        let spread = (-(-2.0 * x).exp_m1()).sqrt();
        let g0 = params.gamma0;
        let Tissue {
            mesh, edge_tension, ..
        } = tissue;
        for e in mesh.edges() {
            let xi: f64 = rng.sample(StandardNormal);
            let s = if self.edge_living[e.idx()] {
                params.sigma
            } else {
                0.0
            };
            let g = &mut edge_tension[e.idx()];
            *g = (g0 + (*g - g0) * decay + s * spread * xi).max(0.0);
        }
    }
}
