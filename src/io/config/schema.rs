//! The configuration's schema: one struct per TOML section, with the
//! defaults of keys that older checkpoints may lack. The keys' meanings, defaults
//! and rules are in docs/configuration.md; the values are `configs/default.toml`'s.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{PlaneRule, Profile};
use crate::mesh::Vec3;

/// The whole run configuration. Every key is in docs/configuration.md.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Seed of the random number generator.
    pub seed: u64,
    /// `[mesh]`: the starting tissue (docs/model.md §9).
    pub mesh: MeshConfig,
    /// `[mechanics]`: face tensions and volume stiffness (docs/model.md §2).
    pub mechanics: MechanicsConfig,
    /// `[proliferation]`: λ, growth and division (docs/model.md §4, §5).
    pub proliferation: ProliferationConfig,
    /// `[activity]`: the edge tensions (docs/model.md §7).
    pub activity: ActivityConfig,
    /// `[rearrangement]`: I→H and H→I (docs/model.md §6).
    pub rearrangement: RearrangementConfig,
    /// `[division]`: the cleavage plane (docs/model.md §5).
    pub division: DivisionConfig,
    /// `[integrator]`: the time step (docs/model.md §3).
    pub integrator: IntegratorConfig,
    /// `[run]`: stopping rules and outputs.
    pub run: RunConfig,
    /// `[analysis]`: the measures (docs/model.md §8).
    pub analysis: AnalysisConfig,
}

/// `[mesh]`: the starting tissue.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshConfig {
    /// `"generate"` or a mesh file.
    pub initial: InitialMesh,
    /// Cell count of a generated aggregate.
    pub cells: usize,
    /// Relax a generated aggregate to rest before the run (`crate::relax`).
    pub relax: bool,
    /// The rest criterion: the largest vertex force after relaxation.
    pub relax_max_force: f64,
    /// Steps between spatial renumberings of the tissue (0: never).
    /// (Defaulted when absent, so checkpoints written before the key existed
    /// still load.)
    #[serde(default = "default_renumber_every")]
    pub renumber_every: u64,
}

/// `mesh.renumber_every`'s default.
pub const DEFAULT_RENUMBER_EVERY: u64 = 10_000;

fn default_renumber_every() -> u64 {
    DEFAULT_RENUMBER_EVERY
}

/// Where the starting tissue comes from. In TOML: the string `"generate"` or a
/// path (write `"./generate"` for a file that is really called `generate`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(from = "String", into = "String")]
pub enum InitialMesh {
    /// Generate a disordered aggregate of `mesh.cells` cells.
    Generate,
    /// Read a `.vt3d` or `.vtu` mesh.
    File(PathBuf),
}

impl From<String> for InitialMesh {
    fn from(s: String) -> Self {
        if s == "generate" {
            InitialMesh::Generate
        } else {
            InitialMesh::File(PathBuf::from(s))
        }
    }
}

impl From<InitialMesh> for String {
    fn from(m: InitialMesh) -> Self {
        match m {
            InitialMesh::Generate => "generate".to_string(),
            InitialMesh::File(p) => p.to_string_lossy().into_owned(),
        }
    }
}

/// `[mechanics]`: the energy's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MechanicsConfig {
    /// Volume stiffness κ_V.
    pub kappa_v: f64,
    /// Γ, exterior faces.
    pub gamma_surface: f64,
    /// Γ_LNI, living–necrotic faces.
    pub gamma_lni: f64,
    /// Every other face.
    pub gamma_bulk: f64,
}

/// `[proliferation]`: layers, start of growth, growth, division volume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProliferationConfig {
    /// λ, the proliferative depth (cells of layer ≤ λ live).
    pub lambda: u32,
    /// k0, the rate of starting to grow.
    pub k0: f64,
    /// g, the rate of rise of the preferred volume.
    pub growth_rate: f64,
    /// f(l), the depth profile of k0.
    pub profile: Profile,
    /// Actual volume at which a cell divides (growing or not).
    pub division_volume: f64,
}

/// `[activity]`: the Ornstein–Uhlenbeck edge tensions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActivityConfig {
    /// σ, stationary standard deviation on edges of living cells.
    pub sigma: f64,
    /// τ_m, relaxation time.
    pub tau_m: f64,
    /// γ0, baseline tension.
    pub gamma0: f64,
}

/// `[rearrangement]`: I → H and H → I.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RearrangementConfig {
    /// ℓ_th, the length threshold.
    pub l_th: f64,
    /// ℓ_new, the size of the new element.
    pub l_new: f64,
    /// Minimum age of a new element before it may transform.
    pub min_age: f64,
}

/// `[division]`: the division rewrite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DivisionConfig {
    /// Plane rotations tried before a division is postponed.
    pub max_tries: usize,
    /// How the plane's rotation about the radial axis is drawn (absent in
    /// older checkpoints, which drew uniform rotations: `"uniform"`).
    #[serde(default = "uniform_plane")]
    pub plane: PlaneRule,
}

fn uniform_plane() -> PlaneRule {
    PlaneRule::Uniform
}

/// `[integrator]`: time stepping.
///
/// Unknown fields are not refused here (the TOML schema refuses unknown
/// keys itself): a checkpoint of an older version may hold keys that were
/// removed since, and still loads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IntegratorConfig {
    /// Explicit, semi-implicit, or the map's choice.
    pub kind: IntegratorKind,
    /// Time step.
    pub dt: f64,
    /// Semi-implicit: how `S` is solved.
    #[serde(default = "default_s_solver")]
    pub s_solver: crate::integrate::semi_implicit::SSolver,
    /// Semi-implicit: tolerance of the local error estimate (in the norm `error_norm`).
    #[serde(default = "default_error_tol")]
    pub error_tol: f64,
    /// Semi-implicit: smallest step.
    #[serde(default = "default_dt_min")]
    pub dt_min: f64,
    /// Semi-implicit: largest step.
    #[serde(default = "default_dt_max")]
    pub dt_max: f64,
    /// Semi-implicit: the norm of the error estimate over the vertices.
    #[serde(default = "default_error_norm")]
    pub error_norm: crate::integrate::semi_implicit::ErrorNorm,
    /// Semi-implicit: needles flip as in the explicit loop instead of
    /// rejecting the step (absent in older checkpoints: `false`).
    #[serde(default)]
    pub allow_needle_flips: bool,
}

fn default_s_solver() -> crate::integrate::semi_implicit::SSolver {
    crate::integrate::semi_implicit::SSolver::Cg
}

fn default_error_norm() -> crate::integrate::semi_implicit::ErrorNorm {
    crate::integrate::semi_implicit::Params::default().norm
}

fn default_error_tol() -> f64 {
    crate::integrate::semi_implicit::DEFAULT_ERROR_TOL
}
fn default_dt_min() -> f64 {
    crate::integrate::semi_implicit::DEFAULT_DT_MIN
}
fn default_dt_max() -> f64 {
    crate::integrate::semi_implicit::DEFAULT_DT_MAX
}

/// The time integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IntegratorKind {
    /// Explicit Euler, `r ← r + dt F`.
    Explicit,
    /// Linearly implicit backward Euler, `(I/dt + M) Δr = F`.
    Implicit,
    /// The one [`crate::integrate::auto`] picks.
    Auto,
}

/// `run.t_max` values from this one up mean "no time limit" (no run gets
/// there); such a limit is written back as [`NO_TIME_LIMIT`].
pub const NO_TIME_LIMIT_FROM: f64 = 1e8;
/// How a configuration file says "no time limit" (the default's value).
pub const NO_TIME_LIMIT: f64 = 1e9;

/// `run.t_max` in files: a number; `None` is [`NO_TIME_LIMIT`].
mod time_limit {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(t: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(t.unwrap_or(super::NO_TIME_LIMIT))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        let t = f64::deserialize(d)?;
        // NaN stays a limit (and fails validation).
        let unlimited = t >= super::NO_TIME_LIMIT_FROM;
        Ok((!unlimited).then_some(t))
    }
}

/// `[run]`: stopping and output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Stop at this cell count.
    pub target_cells: usize,
    /// Stop at this time; `None`: no time limit (the key's values
    /// `≥` [`NO_TIME_LIMIT_FROM`], e.g. the default `1e9`).
    #[serde(with = "time_limit")]
    pub t_max: Option<f64>,
    /// Time between outputs.
    pub output_every: f64,
    /// Time between checkpoints.
    pub checkpoint_every: f64,
    /// Time between full validations; 0 = only at outputs.
    pub validate_every: f64,
    /// Make the movie at the end of the run (absent in older checkpoints: off).
    #[serde(default)]
    pub movie: bool,
}

/// `[analysis]`: measurements.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisConfig {
    /// Normal of the cross-section plane (not necessarily unit).
    pub section_normal: [f64; 3],
}

impl AnalysisConfig {
    /// The cross-section normal scaled to unit length (validation guarantees it
    /// is nonzero and finite).
    pub fn unit_section_normal(&self) -> Vec3 {
        let [x, y, z] = self.section_normal;
        Vec3::new(x, y, z).normalize()
    }
}
