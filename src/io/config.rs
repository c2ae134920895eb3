//! The run configuration: TOML keys, defaults, loading, overrides and checks.
//!
//! A run is configured by a TOML file. The published default,
//! `configs/default.toml`, is compiled into the program ([`DEFAULT_TOML`]); a
//! user file may set any subset of its keys and the rest keep their default
//! values. `--set KEY=VALUE` arguments (dotted keys) apply on top of the file.
//!
//! # Keys
//!
//! Units: length `ℓ = V0^(1/3)` (the preferred volume of a new cell is 1),
//! tension `Γ0`, time `τ = η/Γ0` (η the vertex friction). So energies are in
//! `Γ0 ℓ²`, line tensions in `Γ0 ℓ`, the volume stiffness in `Γ0 ℓ⁻⁴`.
//!
//! | key | default | meaning | unit / rule |
//! | --- | --- | --- | --- |
//! | `seed` | `1` | seed of the random number generator; the same seed gives the same trajectory | integer ≥ 0 |
//! | `mesh.initial` | `"generate"` | starting tissue: `"generate"` (a new disordered aggregate) or the path of a `.vt3d` / `.vtu` mesh; a relative path in a file is relative to that file | string |
//! | `mesh.cells` | `50` | cell count of a generated aggregate (only with `"generate"`) | integer ≥ 1 |
//! | `mesh.relax` | `true` | relax a generated aggregate to mechanical rest before the run (biology off, rearrangements on; see `crate::relax`); a mesh file is used as given | boolean |
//! | `mesh.relax_max_force` | `0.5` | rest criterion of that relaxation: the largest vertex force | `Γ0 ℓ`, > 0 |
//! | `mesh.renumber_every` | `10000` | steps between spatial renumberings of the tissue: its vertices, edges and faces are stored again along a Z-order curve for memory locality (the same tissue, other handles; cells keep theirs); part of the dynamics' definition, so a seed fixes the run with it; 0 = never | integer ≥ 0 |
//! | `mechanics.kappa_v` | `100.0` | volume stiffness κ_V in `κ_V Σ (V − V0)²` | `Γ0 ℓ⁻⁴`, ≥ 0 |
//! | `mechanics.gamma_surface` | `1.0` | Γ: tension of exterior faces (spheroid surface tension) | `Γ0`, ≥ 0 |
//! | `mechanics.gamma_lni` | `9.0` | Γ_LNI: tension of faces between a living and a necrotic cell | `Γ0`, ≥ 0 |
//! | `mechanics.gamma_bulk` | `1.0` | tension of every other face | `Γ0`, ≥ 0 |
//! | `proliferation.lambda` | `1` | λ: proliferative depth; cells of layer `l ≤ λ` live, deeper ones are necrotic | integer ≥ 1 |
//! | `proliferation.k0` | `0.01` | k0: rate at which a living, non-growing cell starts to grow (times `f(l)`) | `1/τ`, ≥ 0 |
//! | `proliferation.growth_rate` | `1.0` | g: rate of rise of a growing cell's preferred volume | `ℓ³/τ`, ≥ 0 |
//! | `proliferation.profile` | `"exponential"` | `f(l)`: `"exponential"` (`2^−(l−1)`) or `"uniform"` (`1`); both 0 for `l > λ` | — |
//! | `proliferation.division_volume` | `2.0` | actual volume at which a cell divides, growing or not (the original code's rule; docs/fidelity.md) | `ℓ³`, > 1 |
//! | `activity.sigma` | `0.0` | σ: stationary standard deviation of the OU edge tensions on edges of living cells | `Γ0 ℓ`, ≥ 0 |
//! | `activity.tau_m` | `1.0` | τ_m: relaxation time of the OU edge tensions | `τ`, > 0 |
//! | `activity.gamma0` | `1.0` | γ0: baseline (mean) edge tension | `Γ0 ℓ`, ≥ 0 |
//! | `rearrangement.l_th` | `0.01` | ℓ_th: length below which a shrinking edge (or a triangle of such edges) is rearranged | `ℓ`, > 0 |
//! | `rearrangement.l_new` | `0.001` | ℓ_new: distance of new vertices from the old element's centre (new H → I edge: `2 ℓ_new`) | `ℓ`, `0 < ℓ_new < ℓ_th` |
//! | `rearrangement.min_age` | `0.02` | minimum age of a new edge or face before it may transform again | `τ`, ≥ 0 |
//! | `division.max_tries` | `20` | cleavage-plane rotations tried before a division is postponed | integer ≥ 1 |
//! | `division.plane` | `"cube"` | rotation of the cleavage plane about the radial axis: `"cube"` (the original code's normal `a × w`, `w` uniform in `[−1, 1]³`) or `"uniform"` (uniform angle) | — |
//! | `integrator.kind` | `"explicit"` | `"explicit"` (explicit Euler), `"implicit"` (the semi-implicit step: linearly implicit backward Euler on the volume and short-edge terms, error-controlled) or `"auto"` (the one the measured map picks by `mechanics.kappa_v`, with explicit Euler's step lowered to its stable bound where `integrator.dt` would be unstable; the choice is written to the run's log and `summary.json`; docs/integrators.md) | — |
//! | `integrator.dt` | `1e-3` | time step (semi-implicit: the first step, then the error controller's) | `τ`, > 0 |
//! | `integrator.s_solver` | `"auto"` | semi-implicit: how the cell-graph system `S` is solved: `"cg"` (conjugate gradients), `"cholesky"` (faer's sparse Cholesky, its symbolic analysis kept across steps) or `"auto"` (Cholesky from `mechanics.kappa_v` = 1e5 on, CG below) | — |
//! | `integrator.error_tol` | `1e-3` | semi-implicit: tolerance of the local error estimate of a step, in the norm `error_norm` | `ℓ`, > 0 |
//! | `integrator.dt_min` | `1e-7` | semi-implicit: smallest step (a step that needs less stops the run) | `τ`, > 0 |
//! | `integrator.dt_max` | `4e-3` | semi-implicit: largest step; longer steps than 4e-3 do not resolve fresh edges and triangles and change the rearrangement rates (docs/integrators.md) | `τ`, ≥ `dt_min` |
//! | `integrator.error_norm` | `"rms"` | semi-implicit: norm of the error estimate, `"max"` (largest vertex error) or `"rms"` (root mean square over the vertices) | — |
//! | `integrator.allow_needle_flips` | `false` | semi-implicit: `true` lets needles flip as explicit Euler does instead of rejecting the step: faces thinner than 2ℓ_th (width `2|a|/L_max`) whose vector area reverses, and reversed edges that started below ℓ_th or belong to a triangle | boolean |
//! | `run.target_cells` | `2000` | stop when the tissue has this many cells | integer ≥ 1 |
//! | `run.t_max` | `1e9` | stop at this time; values ≥ `1e8` mean no time limit (the default) | `τ`, > 0 |
//! | `run.output_every` | `10.0` | time between snapshots and time-series rows | `τ`, > 0 |
//! | `run.checkpoint_every` | `10.0` | time between checkpoints | `τ`, > 0 |
//! | `run.validate_every` | `0.0` | time between full topology validations; 0 = only at outputs | `τ`, ≥ 0 |
//! | `run.movie` | `false` | make the run's movie at its end, as `spheroid movie DIR` (all three views: `movie_all.gif`, and `movie_all.mp4` when `ffmpeg` is on the `PATH`) | boolean |
//! | `analysis.section_normal` | `[0.0, 0.0, 1.0]` | normal of the cross-section plane through the spheroid's centre (normalised on use) | 3 numbers, nonzero |
//!
//! Every floating-point value must be finite.
//!
//! # Resolution
//!
//! 1. The user's text is parsed as a TOML table (a syntax error names the line).
//! 2. It is merged, key by key, over the compiled-in default at the
//!    [`toml::Value`] level. The default is the schema: a key it lacks is an
//!    unknown key; a value must have the default's type, except that an integer
//!    is accepted where a float is expected (and stored as that float).
//! 3. `--set` overrides are merged the same way, one dotted key at a time. A
//!    value is parsed as a TOML value and taken as a string if it does not
//!    parse, so `--set proliferation.profile=uniform` works unquoted.
//! 4. The merged table is deserialized into [`Config`] and every range rule of
//!    the table above is checked.
//!
//! Each error names its origin (the file, `--set`, or the caller's source name)
//! and the dotted key; [`ConfigError::exit_code`] is 2 (bad input).
//! [`Config::to_toml_string`] writes the resolved configuration, every key
//! included, and reading it back gives the same [`Config`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};
use toml::{Table, Value};

pub use crate::biology::proliferation::Profile;
use crate::biology::proliferation::ProliferationParams;
use crate::energy::EnergyParams;
use crate::mesh::Vec3;
pub use crate::rewrite::PlaneRule;

/// The published default configuration (`configs/default.toml`), compiled in.
pub const DEFAULT_TOML: &str = include_str!("../../configs/default.toml");

/// The origin named for values that nobody set.
const DEFAULT_ORIGIN: &str = "built-in default";
/// The origin named for command-line overrides.
pub const SET_ORIGIN: &str = "--set";

/// A problem with a configuration. Its message is one line naming the origin
/// (file, `--set`, …) and, where there is one, the dotted key.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{}: cannot read: {source}", file.display())]
    Io {
        file: PathBuf,
        source: std::io::Error,
    },
    /// The text is not valid TOML.
    #[error("{origin}: {}TOML syntax error: {msg}", line.map(|l| format!("line {l}: ")).unwrap_or_default())]
    Syntax {
        origin: String,
        line: Option<usize>,
        msg: String,
    },
    /// A key that the schema does not have.
    #[error("{origin}: unknown key '{key}'{}", suggestion.as_ref().map(|s| format!(" (did you mean '{s}'?)")).unwrap_or_default())]
    UnknownKey {
        origin: String,
        key: String,
        suggestion: Option<String>,
    },
    /// A value of the wrong TOML type.
    #[error("{origin}: key '{key}': expected {expected}, got {found}")]
    WrongType {
        origin: String,
        key: String,
        expected: String,
        found: String,
    },
    /// A value of the right type that breaks a rule (range, enum variant, …).
    #[error("{origin}: key '{key}': {msg}")]
    Invalid {
        origin: String,
        key: String,
        msg: String,
    },
    /// A `--set` argument that is not `KEY=VALUE`.
    #[error("--set: '{arg}': {msg}")]
    BadOverride { arg: String, msg: String },
}

impl ConfigError {
    /// The process exit code for this error: 2, bad input.
    pub fn exit_code(&self) -> i32 {
        2
    }

    /// The dotted key the error is about, if any.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::UnknownKey { key, .. }
            | ConfigError::WrongType { key, .. }
            | ConfigError::Invalid { key, .. } => Some(key),
            _ => None,
        }
    }
}

/// The whole run configuration. See the module docs for every key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Seed of the random number generator.
    pub seed: u64,
    pub mesh: MeshConfig,
    pub mechanics: MechanicsConfig,
    pub proliferation: ProliferationConfig,
    pub activity: ActivityConfig,
    pub rearrangement: RearrangementConfig,
    pub division: DivisionConfig,
    pub integrator: IntegratorConfig,
    pub run: RunConfig,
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
    /// Semi-implicit: smallest and largest step.
    #[serde(default = "default_dt_min")]
    pub dt_min: f64,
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
    crate::integrate::semi_implicit::SSolver::Auto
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

impl IntegratorConfig {
    /// The semi-implicit step's parameters (whatever `kind` says), with the
    /// rearrangement threshold `l_th` and `S`'s solver resolved for the
    /// volume stiffness `kappa_v`.
    pub fn semi_implicit_params(
        &self,
        l_th: f64,
        kappa_v: f64,
    ) -> crate::integrate::semi_implicit::Params {
        crate::integrate::semi_implicit::Params {
            error_tol: self.error_tol,
            dt_min: self.dt_min,
            dt_max: self.dt_max,
            l_th,
            s_solver: self.s_solver.resolve(kappa_v),
            norm: self.error_norm,
            allow_needle_flips: self.allow_needle_flips,
            ..Default::default()
        }
    }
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

impl Default for Config {
    /// The compiled-in default, [`DEFAULT_TOML`].
    fn default() -> Self {
        default_config().clone()
    }
}

fn default_table() -> &'static Table {
    static T: OnceLock<Table> = OnceLock::new();
    T.get_or_init(|| {
        DEFAULT_TOML
            .parse::<Table>()
            .expect("configs/default.toml is valid TOML (checked by tests)")
    })
}

fn default_config() -> &'static Config {
    static C: OnceLock<Config> = OnceLock::new();
    C.get_or_init(|| {
        let c: Config = Value::Table(default_table().clone())
            .try_into()
            .expect("configs/default.toml matches Config (checked by tests)");
        c.validate()
            .expect("configs/default.toml passes validation (checked by tests)");
        c
    })
}

impl Config {
    /// Resolve a configuration: the default, then the file at `path` (if any),
    /// then the `KEY=VALUE` `overrides` in order. A relative `mesh.initial` path
    /// is taken relative to the file's folder (from `--set`: to the current
    /// folder) and made absolute, so the resolved config works from anywhere.
    pub fn load(path: Option<&Path>, overrides: &[String]) -> Result<Config, ConfigError> {
        let mut r = Resolver::new();
        if let Some(p) = path {
            let text = std::fs::read_to_string(p).map_err(|source| ConfigError::Io {
                file: p.to_path_buf(),
                source,
            })?;
            let origin = p.display().to_string();
            r.merge_text(&text, &origin)?;
            let base = p.parent().unwrap_or(Path::new(""));
            r.absolutize_initial(base, &origin)?;
        }
        for arg in overrides {
            let (key, value) = parse_override(arg)?;
            r.set(&key, value, SET_ORIGIN)?;
        }
        r.absolutize_initial(Path::new(""), SET_ORIGIN)?;
        r.finish()
    }

    /// Resolve TOML text over the default; errors name `source_name` as the
    /// origin. Paths are kept as written.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Config, ConfigError> {
        let mut r = Resolver::new();
        r.merge_text(text, source_name)?;
        r.finish()
    }

    /// Resolve a parsed TOML table over the default (e.g. a sweep's `[base]`).
    pub fn from_table(table: Table, source_name: &str) -> Result<Config, ConfigError> {
        let mut r = Resolver::new();
        r.merge_table(table, "", source_name)?;
        r.finish()
    }

    /// This configuration with the dotted `key` set to `value`, checked like an
    /// override (errors name `source_name`). For sweeps' grid points.
    pub fn with_value(
        &self,
        key: &str,
        value: Value,
        source_name: &str,
    ) -> Result<Config, ConfigError> {
        let mut r = Resolver::from_config(self)?;
        r.set(key, value, source_name)?;
        r.finish()
    }

    /// This configuration with `KEY=VALUE` overrides applied (origin `--set`).
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Config, ConfigError> {
        let mut r = Resolver::from_config(self)?;
        for arg in overrides {
            let (key, value) = parse_override(arg)?;
            r.set(&key, value, SET_ORIGIN)?;
        }
        r.finish()
    }

    /// The resolved configuration as TOML: every key, defaults filled in.
    /// [`Config::from_toml_str`] on it gives back an equal `Config`.
    pub fn to_toml_string(&self) -> String {
        let body = toml::to_string(self)
            .expect("Config has only scalars, fixed arrays and tables: always serializable");
        format!(
            "# Resolved spheroid configuration: every key, defaults filled in.\n\
             # Key meanings: configs/default.toml in the spheroid sources.\n\n{body}"
        )
    }

    /// The energy's parameters (`[mechanics]`, and λ for the face classes).
    pub fn energy_params(&self) -> EnergyParams {
        let m = &self.mechanics;
        EnergyParams {
            kappa_v: m.kappa_v,
            gamma_surface: m.gamma_surface,
            gamma_lni: m.gamma_lni,
            gamma_bulk: m.gamma_bulk,
        }
    }

    /// The active-tension parameters (`[activity]`).
    pub fn activity_params(&self) -> crate::biology::ActivityParams {
        let a = &self.activity;
        crate::biology::ActivityParams {
            sigma: a.sigma,
            tau_m: a.tau_m,
            gamma0: a.gamma0,
        }
    }

    /// The time-stepping scheme (`integrator.kind` and the semi-implicit
    /// step's keys; for `"auto"` the one it picks).
    pub fn scheme(&self) -> crate::integrate::Scheme {
        match self.integrator.kind {
            IntegratorKind::Explicit => crate::integrate::Scheme::Explicit,
            IntegratorKind::Implicit => self.implicit_scheme(),
            IntegratorKind::Auto => self.auto_choice().scheme,
        }
    }

    /// The time step of the run: `integrator.dt`, or the one `"auto"` picks.
    pub fn dt(&self) -> f64 {
        match self.integrator.kind {
            IntegratorKind::Auto => self.auto_choice().dt,
            _ => self.integrator.dt,
        }
    }

    /// The semi-implicit scheme the integrator keys select, whatever
    /// `integrator.kind` says.
    pub fn implicit_scheme(&self) -> crate::integrate::Scheme {
        crate::integrate::Scheme::SemiImplicit(
            self.integrator
                .semi_implicit_params(self.rearrangement.l_th, self.mechanics.kappa_v),
        )
    }

    /// What `integrator.kind = "auto"` picked, and why (`None` for the other
    /// kinds): the line a run writes to its log and `summary.json`.
    pub fn integrator_choice(&self) -> Option<crate::integrate::auto::Choice> {
        (self.integrator.kind == IntegratorKind::Auto).then(|| self.auto_choice())
    }

    /// What `integrator.kind = "auto"` picks for this configuration, and why
    /// (whatever `kind` says).
    pub fn auto_choice(&self) -> crate::integrate::auto::Choice {
        crate::integrate::auto::choose(
            self.mechanics.kappa_v,
            self.integrator.dt,
            self.integrator
                .semi_implicit_params(self.rearrangement.l_th, self.mechanics.kappa_v),
        )
    }

    /// The rearrangement thresholds (`[rearrangement]`).
    pub fn rearrangement_params(&self) -> crate::rewrite::RearrangementParams {
        let r = &self.rearrangement;
        crate::rewrite::RearrangementParams {
            l_th: r.l_th,
            l_new: r.l_new,
            min_age: r.min_age,
        }
    }

    /// The proliferation parameters (`[proliferation]`).
    pub fn proliferation_params(&self) -> ProliferationParams {
        let p = &self.proliferation;
        ProliferationParams {
            lambda: p.lambda,
            k0: p.k0,
            growth_rate: p.growth_rate,
            profile: p.profile,
            division_volume: p.division_volume,
        }
    }

    /// The value at a dotted key (e.g. `"mechanics.gamma_lni"`), if the key exists.
    pub fn value(&self, key: &str) -> Option<Value> {
        let v = Value::try_from(self).ok()?;
        let mut cur = &v;
        for seg in key.split('.') {
            cur = cur.as_table()?.get(seg.trim())?;
        }
        Some(cur.clone())
    }

    /// Every dotted leaf key of the schema, in file order of sections.
    pub fn keys() -> Vec<String> {
        let mut out = Vec::new();
        collect_keys(default_table(), "", &mut out);
        out
    }

    /// Check every range rule (see the module docs). Errors name the origin
    /// `"config"`; [`Config::load`] names the file or `--set` instead.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_with(&|_| None, "config")
    }

    /// `set_by(key)` is the origin that set `key`, if any; `fallback` is named
    /// for keys nobody set.
    fn validate_with(
        &self,
        set_by: &dyn Fn(&str) -> Option<String>,
        fallback: &str,
    ) -> Result<(), ConfigError> {
        let origin = |key: &str| set_by(key).unwrap_or_else(|| fallback.to_string());
        let invalid = |key: &str, msg: String| ConfigError::Invalid {
            origin: origin(key),
            key: key.to_string(),
            msg,
        };
        let float = |key: &str, v: f64, rule: Bound| -> Result<(), ConfigError> {
            if !v.is_finite() {
                return Err(invalid(key, format!("must be a finite number, got {v}")));
            }
            let ok = match rule {
                Bound::Any => true,
                Bound::Gt(b) => v > b,
                Bound::Ge(b) => v >= b,
            };
            if ok {
                Ok(())
            } else {
                Err(invalid(key, format!("must be {rule}, got {v}")))
            }
        };
        let int_ge = |key: &str, v: u64, min: u64| -> Result<(), ConfigError> {
            if v >= min {
                Ok(())
            } else {
                Err(invalid(key, format!("must be >= {min}, got {v}")))
            }
        };
        use Bound::{Ge, Gt};

        if let InitialMesh::File(p) = &self.mesh.initial {
            if p.as_os_str().is_empty() {
                return Err(invalid(
                    "mesh.initial",
                    "must be \"generate\" or a mesh path, got an empty string".into(),
                ));
            }
        }
        int_ge("mesh.cells", self.mesh.cells as u64, 1)?;
        float("mesh.relax_max_force", self.mesh.relax_max_force, Gt(0.0))?;

        let m = &self.mechanics;
        float("mechanics.kappa_v", m.kappa_v, Ge(0.0))?;
        float("mechanics.gamma_surface", m.gamma_surface, Ge(0.0))?;
        float("mechanics.gamma_lni", m.gamma_lni, Ge(0.0))?;
        float("mechanics.gamma_bulk", m.gamma_bulk, Ge(0.0))?;

        let p = &self.proliferation;
        int_ge("proliferation.lambda", u64::from(p.lambda), 1)?;
        float("proliferation.k0", p.k0, Ge(0.0))?;
        float("proliferation.growth_rate", p.growth_rate, Ge(0.0))?;
        float("proliferation.division_volume", p.division_volume, Gt(1.0))?;

        let a = &self.activity;
        float("activity.sigma", a.sigma, Ge(0.0))?;
        float("activity.tau_m", a.tau_m, Gt(0.0))?;
        float("activity.gamma0", a.gamma0, Ge(0.0))?;

        let re = &self.rearrangement;
        float("rearrangement.l_th", re.l_th, Gt(0.0))?;
        float("rearrangement.l_new", re.l_new, Gt(0.0))?;
        if re.l_new >= re.l_th {
            // Blame whichever of the two the user set (l_new if both).
            return Err(ConfigError::Invalid {
                origin: set_by("rearrangement.l_new")
                    .or_else(|| set_by("rearrangement.l_th"))
                    .unwrap_or_else(|| fallback.to_string()),
                key: "rearrangement.l_new".to_string(),
                msg: format!(
                    "must be < rearrangement.l_th (= {}), got {}",
                    re.l_th, re.l_new
                ),
            });
        }
        float("rearrangement.min_age", re.min_age, Ge(0.0))?;

        int_ge("division.max_tries", self.division.max_tries as u64, 1)?;

        float("integrator.dt", self.integrator.dt, Gt(0.0))?;
        float("integrator.error_tol", self.integrator.error_tol, Gt(0.0))?;
        float("integrator.dt_min", self.integrator.dt_min, Gt(0.0))?;
        float("integrator.dt_max", self.integrator.dt_max, Gt(0.0))?;
        if self.integrator.dt_max < self.integrator.dt_min {
            return Err(invalid(
                "integrator.dt_max",
                format!(
                    "must be ≥ integrator.dt_min (= {}), got {}",
                    self.integrator.dt_min, self.integrator.dt_max
                ),
            ));
        }
        let run = &self.run;
        int_ge("run.target_cells", run.target_cells as u64, 1)?;
        if let Some(t_max) = run.t_max {
            float("run.t_max", t_max, Gt(0.0))?;
        }
        float("run.output_every", run.output_every, Gt(0.0))?;
        float("run.checkpoint_every", run.checkpoint_every, Gt(0.0))?;
        float("run.validate_every", run.validate_every, Ge(0.0))?;

        let n = self.analysis.section_normal;
        for x in n {
            float("analysis.section_normal", x, Bound::Any)?;
        }
        // Squared norm underflows to 0 only for vectors no plane can be built from.
        if n.iter().map(|x| x * x).sum::<f64>() == 0.0 {
            return Err(invalid(
                "analysis.section_normal",
                format!("must be a nonzero vector, got {n:?}"),
            ));
        }
        Ok(())
    }
}

#[derive(Clone, Copy)]
enum Bound {
    Any,
    Gt(f64),
    Ge(f64),
}

impl std::fmt::Display for Bound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Bound::Any => write!(f, "finite"),
            Bound::Gt(b) => write!(f, "> {b}"),
            Bound::Ge(b) => write!(f, ">= {b}"),
        }
    }
}

/// Split `KEY=VALUE`; VALUE is a TOML value, or else a plain string.
fn parse_override(arg: &str) -> Result<(String, Value), ConfigError> {
    let bad = |msg: &str| ConfigError::BadOverride {
        arg: arg.to_string(),
        msg: msg.to_string(),
    };
    let (key, raw) = arg
        .split_once('=')
        .ok_or_else(|| bad("expected KEY=VALUE"))?;
    let key = key.trim();
    if key.is_empty() {
        return Err(bad("empty key, expected KEY=VALUE"));
    }
    let raw = raw.trim();
    // Parse as the right-hand side of a one-key document; anything else (extra
    // keys smuggled in with newlines, bare words) is taken as a string.
    let parsed = format!("value = {raw}")
        .parse::<Table>()
        .ok()
        .filter(|t| t.len() == 1)
        .and_then(|mut t| t.remove("value"));
    Ok((
        key.to_string(),
        parsed.unwrap_or_else(|| Value::String(raw.to_string())),
    ))
}

/// The merged table being built, with the origin of every value someone set.
struct Resolver {
    merged: Table,
    origins: BTreeMap<String, String>,
    /// Named for values nobody set in this resolution.
    fallback: &'static str,
}

impl Resolver {
    fn new() -> Self {
        Resolver {
            merged: default_table().clone(),
            origins: BTreeMap::new(),
            fallback: DEFAULT_ORIGIN,
        }
    }

    fn from_config(c: &Config) -> Result<Self, ConfigError> {
        match Value::try_from(c) {
            Ok(Value::Table(merged)) => Ok(Resolver {
                merged,
                origins: BTreeMap::new(),
                fallback: "config",
            }),
            // Unreachable for a derived struct of scalars and tables.
            _ => Err(ConfigError::Invalid {
                origin: "config".into(),
                key: String::new(),
                msg: "cannot be represented as TOML".into(),
            }),
        }
    }

    fn merge_text(&mut self, text: &str, origin: &str) -> Result<(), ConfigError> {
        let table = text.parse::<Table>().map_err(|e| ConfigError::Syntax {
            origin: origin.to_string(),
            line: e.span().map(|s| line_of(text, s.start)),
            msg: e.message().replace('\n', " "),
        })?;
        self.merge_table(table, "", origin)
    }

    /// Merge `user` into the sub-table at `prefix` (dotted, "" = root).
    fn merge_table(&mut self, user: Table, prefix: &str, origin: &str) -> Result<(), ConfigError> {
        for (k, v) in user {
            let key = join(prefix, &k);
            self.set_path(&key, v, origin)?;
        }
        Ok(())
    }

    /// Set one dotted key, given by the user as written.
    fn set(&mut self, key: &str, value: Value, origin: &str) -> Result<(), ConfigError> {
        let segs: Vec<&str> = key.split('.').map(str::trim).collect();
        if segs.iter().any(|s| s.is_empty()) {
            return Err(self.unknown(key, origin));
        }
        self.set_path(&segs.join("."), value, origin)
    }

    fn set_path(&mut self, key: &str, value: Value, origin: &str) -> Result<(), ConfigError> {
        let Some(slot) = lookup_mut(&mut self.merged, key) else {
            return Err(self.unknown(key, origin));
        };
        if slot.is_table() {
            match value {
                Value::Table(t) => return self.merge_table(t, key, origin),
                other => {
                    return Err(ConfigError::WrongType {
                        origin: origin.to_string(),
                        key: key.to_string(),
                        expected: format!("a table ([{key}])"),
                        found: describe(&other),
                    })
                }
            }
        }
        *slot = conform(slot, value).map_err(|e| match e {
            Conform::Type(expected, found) => ConfigError::WrongType {
                origin: origin.to_string(),
                key: key.to_string(),
                expected,
                found,
            },
            Conform::Negative(i) => ConfigError::Invalid {
                origin: origin.to_string(),
                key: key.to_string(),
                msg: format!("must be a non-negative integer, got {i}"),
            },
        })?;
        self.origins.insert(key.to_string(), origin.to_string());
        Ok(())
    }

    fn unknown(&self, key: &str, origin: &str) -> ConfigError {
        ConfigError::UnknownKey {
            origin: origin.to_string(),
            key: key.to_string(),
            suggestion: suggest(key),
        }
    }

    /// If `origin` set `mesh.initial` to a relative path, anchor it at `base`
    /// and make it absolute.
    fn absolutize_initial(&mut self, base: &Path, origin: &str) -> Result<(), ConfigError> {
        const KEY: &str = "mesh.initial";
        if self.origins.get(KEY).map(String::as_str) != Some(origin) {
            return Ok(());
        }
        let Some(Value::String(s)) = lookup_mut(&mut self.merged, KEY) else {
            return Ok(());
        };
        if s.as_str() == "generate" || s.is_empty() || Path::new(s.as_str()).is_absolute() {
            return Ok(());
        }
        let abs = std::path::absolute(base.join(s.as_str())).map_err(|e| ConfigError::Invalid {
            origin: origin.to_string(),
            key: KEY.to_string(),
            msg: format!("cannot make the path '{s}' absolute: {e}"),
        })?;
        *s = abs.to_string_lossy().into_owned();
        Ok(())
    }

    fn finish(self) -> Result<Config, ConfigError> {
        let config: Config = match Value::Table(self.merged.clone()).try_into() {
            Ok(c) => c,
            Err(e) => return Err(self.locate(e)),
        };
        config.validate_with(&|k| self.origins.get(k).cloned(), self.fallback)?;
        Ok(config)
    }

    /// Find the key behind a deserialization error (an unknown enum variant,
    /// say): put each user-set value alone into the default and see which one
    /// fails.
    fn locate(&self, whole: toml::de::Error) -> ConfigError {
        for (key, origin) in &self.origins {
            let mut probe = default_table().clone();
            let (Some(dst), Some(src)) = (lookup_mut(&mut probe, key), lookup(&self.merged, key))
            else {
                continue;
            };
            *dst = src.clone();
            if let Err(e) = Value::Table(probe).try_into::<Config>() {
                return ConfigError::Invalid {
                    origin: origin.clone(),
                    key: key.clone(),
                    msg: e.message().replace('\n', " "),
                };
            }
        }
        let origin = self
            .origins
            .values()
            .next()
            .cloned()
            .unwrap_or_else(|| self.fallback.to_string());
        ConfigError::Invalid {
            origin,
            key: String::new(),
            msg: whole.message().replace('\n', " "),
        }
    }
}

enum Conform {
    /// (expected, found)
    Type(String, String),
    Negative(i64),
}

/// Check `v` against the default value `d` (same TOML type; an integer may
/// stand for a float) and return it in the default's type.
fn conform(d: &Value, v: Value) -> Result<Value, Conform> {
    let mismatch = |expected: &str, v: &Value| Conform::Type(expected.to_string(), describe(v));
    match (d, v) {
        (Value::Float(_), Value::Float(x)) => Ok(Value::Float(x)),
        (Value::Float(_), Value::Integer(i)) => Ok(Value::Float(i as f64)),
        (Value::Float(_), v) => Err(mismatch("a number", &v)),
        // Every integer key of the schema is a count or a seed.
        (Value::Integer(_), Value::Integer(i)) if i < 0 => Err(Conform::Negative(i)),
        (Value::Integer(_), Value::Integer(i)) => Ok(Value::Integer(i)),
        (Value::Integer(_), v) => Err(mismatch("an integer", &v)),
        (Value::String(_), Value::String(s)) => Ok(Value::String(s)),
        (Value::String(_), v) => Err(mismatch("a string", &v)),
        (Value::Boolean(_), Value::Boolean(b)) => Ok(Value::Boolean(b)),
        (Value::Boolean(_), v) => Err(mismatch("a boolean", &v)),
        (Value::Array(da), Value::Array(a)) => {
            let expected = match da.first() {
                Some(first) => format!("an array of {} {}s", da.len(), kind_name(first)),
                None => "an array".to_string(),
            };
            if !da.is_empty() && a.len() != da.len() {
                return Err(Conform::Type(expected, describe(&Value::Array(a))));
            }
            let mut out = Vec::with_capacity(a.len());
            for (i, x) in a.iter().enumerate() {
                let model = da.get(i).or(da.first());
                match model {
                    Some(m) => match conform(m, x.clone()) {
                        Ok(y) => out.push(y),
                        Err(_) => return Err(Conform::Type(expected, describe(&Value::Array(a)))),
                    },
                    None => out.push(x.clone()),
                }
            }
            Ok(Value::Array(out))
        }
        (Value::Array(_), v) => Err(mismatch("an array", &v)),
        (d, v) if d.same_type(&v) => Ok(v),
        (d, v) => Err(mismatch(&format!("a {}", d.type_str()), &v)),
    }
}

fn kind_name(v: &Value) -> &'static str {
    match v {
        Value::Float(_) => "number",
        other => other.type_str(),
    }
}

/// A value for an error message: its type and, for short values, itself.
fn describe(v: &Value) -> String {
    match v {
        Value::Table(_) => "a table".to_string(),
        other => {
            let text = other.to_string();
            if text.chars().count() > 60 {
                other.type_str().to_string()
            } else {
                format!("{} {text}", other.type_str())
            }
        }
    }
}

fn join(prefix: &str, k: &str) -> String {
    if prefix.is_empty() {
        k.to_string()
    } else {
        format!("{prefix}.{k}")
    }
}

fn lookup<'a>(t: &'a Table, key: &str) -> Option<&'a Value> {
    let mut segs = key.split('.');
    let mut cur = t.get(segs.next()?)?;
    for s in segs {
        cur = cur.as_table()?.get(s)?;
    }
    Some(cur)
}

fn lookup_mut<'a>(t: &'a mut Table, key: &str) -> Option<&'a mut Value> {
    let mut segs = key.split('.');
    let mut cur = t.get_mut(segs.next()?)?;
    for s in segs {
        cur = cur.as_table_mut()?.get_mut(s)?;
    }
    Some(cur)
}

fn collect_keys(t: &Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in t {
        let key = join(prefix, k);
        match v {
            Value::Table(sub) => collect_keys(sub, &key, out),
            _ => out.push(key),
        }
    }
}

/// The 1-based line of byte offset `pos` in `text`.
fn line_of(text: &str, pos: usize) -> usize {
    let pos = pos.min(text.len());
    text.as_bytes()[..pos]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The closest schema key to a misspelt one, if it is close (edit distance ≤ 3
/// and less than half the key's length).
fn suggest(key: &str) -> Option<String> {
    let mut all = Config::keys();
    // Section names are keys too (`[mechanics]`).
    all.extend(
        default_table()
            .iter()
            .filter(|(_, v)| v.is_table())
            .map(|(k, _)| k.clone()),
    );
    all.into_iter()
        .map(|k| (edit_distance(key, &k), k))
        .filter(|(d, k)| *d > 0 && *d <= 3 && 2 * *d < k.chars().count())
        .min()
        .map(|(_, k)| k)
}

/// Levenshtein distance (for "did you mean").
pub(crate) fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// Peak resident memory of a run per cell of its largest tissue (explicit
/// integrator, outputs and checkpoints included). Measured with
/// `/usr/bin/time -v` (maximum resident set size): 232 MB at 10,021 cells and
/// 688 MB at 30,056 cells (generation, 10–20 steps, one output and checkpoint),
/// i.e. 23 KB per cell; rounded up to 24 KiB.
pub const MEMORY_BYTES_PER_CELL: u64 = 24 * 1024;
/// Memory of a run apart from its tissue (program, buffers).
pub const MEMORY_BASE_BYTES: u64 = 16 << 20;

/// Estimated peak memory (bytes) of an explicit run whose largest tissue has
/// `cells` cells: the one estimate (runs, `init`, `bench-solver`, and the
/// base of the semi-implicit estimate).
pub fn memory_for_cells(cells: usize) -> u64 {
    MEMORY_BASE_BYTES.saturating_add((cells as u64).saturating_mul(MEMORY_BYTES_PER_CELL))
}

/// Estimated peak memory (bytes) of a run with the semi-implicit direct step
/// (`integrator.kind = "implicit"`) whose largest tissue has `cells` cells:
/// the explicit run's and
/// [`crate::integrate::semi_implicit::direct::BYTES_PER_CELL`] per cell.
pub fn memory_for_direct_step(cells: usize) -> u64 {
    memory_for_cells(cells).saturating_add(
        (cells as u64).saturating_mul(crate::integrate::semi_implicit::direct::BYTES_PER_CELL),
    )
}

impl Config {
    /// The largest tissue a run of this configuration is expected to hold, and
    /// the key that sets it: the starting tissue (`start_cells`, or
    /// `mesh.cells` for a generated one), or `run.target_cells` if the run is
    /// meant to grow to it (no time limit, `run.t_max`).
    pub fn peak_cells(&self, start_cells: Option<usize>) -> (usize, &'static str) {
        let start = match (&self.mesh.initial, start_cells) {
            (_, Some(n)) => (n, "mesh.initial"),
            (InitialMesh::Generate, None) => (self.mesh.cells, "mesh.cells"),
            (InitialMesh::File(_), None) => (0, "mesh.initial"),
        };
        if self.run.t_max.is_none() && self.run.target_cells > start.0 {
            (self.run.target_cells, "run.target_cells")
        } else {
            start
        }
    }

    /// Estimated peak memory (bytes) of a run of this configuration.
    pub fn estimated_memory(&self, start_cells: Option<usize>) -> u64 {
        memory_for_cells(self.peak_cells(start_cells).0)
    }

    /// Refuse a run whose estimated memory exceeds `available` bytes (the
    /// machine's, [`crate::sys::available_memory`], when `None`); `origin` names the
    /// configuration's source in the error.
    pub fn check_memory(
        &self,
        start_cells: Option<usize>,
        available: Option<u64>,
        origin: &str,
    ) -> Result<(), ConfigError> {
        let Some(avail) = available.or_else(crate::sys::available_memory) else {
            return Ok(());
        };
        let need = self.estimated_memory(start_cells);
        if need <= avail {
            return Ok(());
        }
        let (n, key) = self.peak_cells(start_cells);
        let gb = |b: u64| b as f64 / 1e9;
        Err(ConfigError::Invalid {
            origin: origin.to_string(),
            key: key.to_string(),
            msg: format!(
                "a tissue of {n} cells needs about {:.1} GB ({} KiB per cell), more than the {:.1} GB this machine has available",
                gb(need),
                MEMORY_BYTES_PER_CELL / 1024,
                gb(avail)
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each default has one owner, `configs/default.toml`: the `Default`
    /// values of the parameter structs (used where no configuration is at
    /// hand) are the ones it gives.
    #[test]
    fn rust_defaults_equal_the_default_configuration() {
        let c = Config::default();
        assert_eq!(EnergyParams::default(), c.energy_params());
        assert_eq!(ProliferationParams::default(), c.proliferation_params());
        assert_eq!(
            crate::biology::ActivityParams::default(),
            c.activity_params()
        );
        assert_eq!(
            crate::rewrite::RearrangementParams::default(),
            c.rearrangement_params()
        );
        // ℓ_th: one owner, `rewrite::transitions::DEFAULT_L_TH`, used by
        // every default that needs it.
        let l_th = c.rearrangement.l_th;
        assert_eq!(crate::rewrite::transitions::DEFAULT_L_TH, l_th);
        assert_eq!(
            crate::integrate::semi_implicit::Params::default().l_th,
            l_th
        );
        assert_eq!(
            crate::rewrite::DEFAULT_EPS,
            crate::rewrite::near_vertex_eps(l_th)
        );
        assert_eq!(c.run.t_max, None);
    }

    #[test]
    fn override_values_parse_as_toml_or_fall_back_to_strings() {
        let (k, v) = parse_override("mechanics.gamma_lni=9").unwrap();
        assert_eq!(k, "mechanics.gamma_lni");
        assert_eq!(v, Value::Integer(9));
        let (_, v) = parse_override("proliferation.profile=uniform").unwrap();
        assert_eq!(v, Value::String("uniform".into()));
        let (_, v) = parse_override("analysis.section_normal=[1, 0.5, 0]").unwrap();
        assert_eq!(
            v,
            Value::Array(vec![
                Value::Integer(1),
                Value::Float(0.5),
                Value::Integer(0)
            ])
        );
        // A newline cannot smuggle in a second key.
        let (_, v) = parse_override("seed=1\nx = 2").unwrap();
        assert!(v.is_str());
        assert!(parse_override("seed").is_err());
        assert!(parse_override("=3").is_err());
    }

    #[test]
    fn conform_promotes_integers_to_floats_only() {
        assert_eq!(
            conform(&Value::Float(1.0), Value::Integer(3)).ok(),
            Some(Value::Float(3.0))
        );
        assert!(conform(&Value::Integer(1), Value::Float(3.0)).is_err());
        assert!(matches!(
            conform(&Value::Integer(1), Value::Integer(-2)),
            Err(Conform::Negative(-2))
        ));
    }

    #[test]
    fn suggestions_find_near_misses_only() {
        assert_eq!(
            suggest("mechanics.gama_lni").as_deref(),
            Some("mechanics.gamma_lni")
        );
        assert_eq!(suggest("mechanic").as_deref(), Some("mechanics"));
        assert_eq!(suggest("zzzzzzzzzzzz"), None);
    }

    #[test]
    fn memory_estimate_refuses_what_does_not_fit() {
        let mut c = Config::load(None, &[]).unwrap();
        c.mesh.cells = 10_000_000;
        let e = c.check_memory(None, Some(16 << 30), "x.toml").unwrap_err();
        assert_eq!(e.key(), Some("mesh.cells"));
        assert!(e
            .to_string()
            .starts_with("x.toml: key 'mesh.cells': a tissue of 10000000 cells"));
        c.mesh.cells = 10_000;
        assert!(c.check_memory(None, Some(16 << 30), "x.toml").is_ok());
        // Growing to the target is what counts when there is no time limit.
        c.run.target_cells = 5_000_000;
        let e = c.check_memory(None, Some(16 << 30), "x.toml").unwrap_err();
        assert_eq!(e.key(), Some("run.target_cells"));
        c.run.t_max = Some(10.0);
        assert!(c.check_memory(None, Some(16 << 30), "x.toml").is_ok());
    }

    /// A configuration read back from a checkpoint written before the key
    /// `division.plane` existed keeps the rule it ran with (uniform); a
    /// configuration file without it gets the default (cube).
    #[test]
    fn a_missing_plane_rule_is_uniform_in_old_checkpoints_only() {
        let old: DivisionConfig = toml::from_str("max_tries = 20").unwrap();
        assert_eq!(old.plane, PlaneRule::Uniform);
        let c = Config::from_toml_str("[division]\nmax_tries = 20", "x.toml").unwrap();
        assert_eq!(c.division.plane, PlaneRule::Cube);
    }

    #[test]
    fn line_numbers_are_one_based() {
        assert_eq!(line_of("a\nb\nc", 0), 1);
        assert_eq!(line_of("a\nb\nc", 2), 2);
        assert_eq!(line_of("a\nb\nc", 99), 3);
    }
}
