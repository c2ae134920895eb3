//! The run configuration: TOML keys, defaults, loading, overrides and checks.
//!
//! A run is configured by a TOML file. The published default,
//! `configs/default.toml`, is compiled into the program ([`DEFAULT_TOML`]); a
//! user file may set any subset of its keys and the rest keep their default
//! values. `--set KEY=VALUE` arguments (dotted keys) apply on top of the file.
//! Every key, with its meaning, default, unit and allowed values, is in
//! docs/configuration.md (a test keeps the two in step). Units: length
//! `ℓ = V0^(1/3)`, tension `Γ0`, time `τ = η/Γ0` (docs/model.md §2).
//!
//! Its parts, one file each: the schema (one struct per section), the
//! resolution (TOML merged over the default), the validation (every key's
//! range rule), the library's parameters and the time-stepping scheme a
//! configuration stands for, and the memory a run will need.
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
//! 4. The merged table is deserialized into [`Config`] and every range rule is
//!    checked.
//!
//! Each error names its origin (the file, `--set`, or the caller's source name)
//! and the dotted key (the command line exits with code 2 on any of them).
//! [`Config::to_toml_string`] writes the resolved configuration, every key
//! included, and reading it back gives the same [`Config`].

mod memory;
mod params;
mod resolve;
mod schema;
mod validate;

use std::path::PathBuf;
use std::sync::OnceLock;

use toml::{Table, Value};

pub use crate::biology::proliferation::Profile;
pub use crate::rewrite::PlaneRule;
pub use memory::*;
pub(crate) use resolve::edit_distance;
pub use schema::*;

/// The published default configuration (`configs/default.toml`), compiled in.
pub const DEFAULT_TOML: &str = include_str!("../../../configs/default.toml");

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
        /// The configuration file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The text is not valid TOML.
    #[error("{origin}: {}TOML syntax error: {msg}", line.map(|l| format!("line {l}: ")).unwrap_or_default())]
    Syntax {
        /// Where the text came from: a file, `--set`, or the caller's source name.
        origin: String,
        /// The line of the error, from 1, when the parser gives one.
        line: Option<usize>,
        /// The parser's message.
        msg: String,
    },
    /// A key that the schema does not have.
    #[error("{origin}: unknown key '{key}'{}", suggestion.as_ref().map(|s| format!(" (did you mean '{s}'?)")).unwrap_or_default())]
    UnknownKey {
        /// Where the key was set.
        origin: String,
        /// The dotted key.
        key: String,
        /// The nearest key of the schema, if one is close.
        suggestion: Option<String>,
    },
    /// A value of the wrong TOML type.
    #[error("{origin}: key '{key}': expected {expected}, got {found}")]
    WrongType {
        /// Where the value was set.
        origin: String,
        /// The dotted key.
        key: String,
        /// What the schema wants (`a number`, `a string`, …).
        expected: String,
        /// What was given: its type, and its value when short.
        found: String,
    },
    /// A value of the right type that breaks a rule (range, enum variant, …).
    #[error("{origin}: key '{key}': {msg}")]
    Invalid {
        /// Where the value was set.
        origin: String,
        /// The dotted key.
        key: String,
        /// The rule it breaks.
        msg: String,
    },
    /// A `--set` argument that is not `KEY=VALUE`.
    #[error("--set: '{arg}': {msg}")]
    BadOverride {
        /// The argument as given.
        arg: String,
        /// What is wrong with it.
        msg: String,
    },
}

impl ConfigError {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::biology::proliferation::ProliferationParams;
    use crate::energy::EnergyParams;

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
}
