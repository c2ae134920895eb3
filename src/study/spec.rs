//! The sweep file and its expansion into runs.
//!
//! A sweep file (docs/studies.md) has `replicas`, a `[base]`
//! run configuration, a `[grid]` of dotted keys → lists of values (their
//! Cartesian product) and optional `[[point]]` extra points, each a table of
//! dotted keys. An optional `[collect]` table names the plots' x axis
//! (`x = "activity.sigma"`) when the default choice (λ, else the first numeric
//! varied key) is not the one wanted.
//!
//! **Points.** The grid's keys are sorted; the product is enumerated with the
//! first key varying slowest; the `[[point]]`s follow in file order. Each
//! point's configuration is `[base]` with the point's keys set, resolved and
//! checked like a configuration file (errors name the sweep file and the key).
//!
//! **Folders.** A point's folder name joins `key=value` for the keys it sets,
//! in sorted order, with `_`; a key is written by its last segment
//! (`gamma_lni`) unless two varied keys share it. Values are written in their
//! shortest form (`9`, `0.5`); characters outside `[A-Za-z0-9.+-]` become `-`.
//! A run's folder is `POINT/repNN`.
//!
//! **Seeds.** A run's seed is
//! `mix(mix(mix(base_seed) ^ fnv1a(point name)) ^ replica) & (2^63 − 1)`, with
//! `mix` the SplitMix64 finaliser and `fnv1a` the 64-bit FNV-1a hash of the
//! folder name. It depends only on `base.seed`, the point's own parameters
//! and the replica index: the same sweep file gives the same runs anywhere,
//! and adding values to the grid does not change the seeds of the points
//! already there. (63 bits: a TOML integer is signed.)

use crate::io::config::{Config, ConfigError, InitialMesh};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// A problem with a sweep file; every message names the file and, where
/// there is one, the key.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The sweep file could not be read.
    #[error("{}: cannot read: {source}", file.display())]
    Io {
        /// The sweep file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The text is not valid TOML.
    #[error("{}: TOML syntax error: {msg}", file.display())]
    Syntax {
        /// The sweep file.
        file: PathBuf,
        /// The parser's message.
        msg: String,
    },
    /// A key a sweep file does not have (top level or in `[collect]`).
    #[error("{}: unknown key '{key}' (a sweep file has replicas, [base], [grid], [[point]] and [collect])", file.display())]
    UnknownKey {
        /// The sweep file.
        file: PathBuf,
        /// The key.
        key: String,
    },
    /// A `[grid]`, `[[point]]` or `[collect]` key that is not a run configuration key.
    #[error("{}: '{key}' is not a run configuration key (write dotted keys in quotes, e.g. \"mechanics.gamma_lni\"){}", file.display(), suggestion.as_ref().map(|s| format!("; did you mean '{s}'?")).unwrap_or_default())]
    UnknownRunKey {
        /// The sweep file.
        file: PathBuf,
        /// The key as written.
        key: String,
        /// The nearest configuration key, if one is close.
        suggestion: Option<String>,
    },
    /// A value of the sweep file's own keys that breaks a rule (`replicas`,
    /// an empty grid list, a repeated point, …).
    #[error("{}: key '{key}': {msg}", file.display())]
    Invalid {
        /// The sweep file.
        file: PathBuf,
        /// The key.
        key: String,
        /// The rule it breaks.
        msg: String,
    },
    /// A value rejected by the run configuration's rules (the message names the file and key).
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// One point of the sweep: a full run configuration (seed not yet derived).
#[derive(Clone, Debug)]
pub struct Point {
    /// Folder name, e.g. `gamma_lni=9_lambda=2`.
    pub name: String,
    /// The keys this point sets (dotted) with their resolved values.
    pub set: BTreeMap<String, Value>,
    /// `[base]` with the point's keys applied.
    pub config: Config,
}

/// One run: a point, a replica and its derived seed.
#[derive(Clone, Debug)]
pub struct RunSpec {
    /// Index into [`Sweep::points`].
    pub point: usize,
    /// Replica index, from 0.
    pub replica: u32,
    /// Folder relative to the sweep's output folder: `POINT/repNN`.
    pub folder: String,
    /// The run's seed ([`derive_seed`]).
    pub seed: u64,
    /// The run's resolved configuration (with `seed` set).
    pub config: Config,
}

/// An expanded sweep file.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The sweep file it was read from.
    pub file: PathBuf,
    /// Replicas per point.
    pub replicas: u32,
    /// `[base]`'s seed, from which every run's seed derives.
    pub base_seed: u64,
    /// Every key that some point sets, sorted.
    pub keys: Vec<String>,
    /// The points: the grid's product, then the `[[point]]`s.
    pub points: Vec<Point>,
    /// The plots' x axis from `[collect] x`, if given.
    pub x_key: Option<String>,
}

/// SplitMix64's output function (Steele, Lea & Flood 2014).
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of replica `replica` of the point named `point` (see the module docs).
pub fn derive_seed(base_seed: u64, point: &str, replica: u32) -> u64 {
    mix(mix(mix(base_seed) ^ crate::sys::fnv1a(point.as_bytes())) ^ replica as u64)
        & (i64::MAX as u64)
}

/// A value in its shortest written form (for folder names and tables).
pub fn value_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Integer(i) => i.to_string(),
        Value::Float(f) => f.to_string(),
        Value::Boolean(b) => b.to_string(),
        Value::Array(a) => a.iter().map(value_text).collect::<Vec<_>>().join(","),
        other => other.to_string(),
    }
}

fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '+' | '-') {
                c
            } else {
                '-'
            }
        })
        .collect()
}

/// The short names of `keys`: the last segment unless two keys share it.
pub fn short_names(keys: &[String]) -> BTreeMap<String, String> {
    let last = |k: &str| k.rsplit('.').next().unwrap_or(k).to_string();
    let mut count: BTreeMap<String, usize> = BTreeMap::new();
    for k in keys {
        *count.entry(last(k)).or_default() += 1;
    }
    keys.iter()
        .map(|k| {
            let l = last(k);
            let s = if count[&l] > 1 { k.clone() } else { l };
            (k.clone(), s)
        })
        .collect()
}

impl Sweep {
    /// Read and expand a sweep file. Relative mesh paths are relative to the file's folder.
    pub fn load(path: &Path) -> Result<Sweep, SweepError> {
        let text = std::fs::read_to_string(path).map_err(|source| SweepError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Expand sweep-file text; `path` names the file in errors and anchors relative mesh paths.
    pub fn parse(text: &str, path: &Path) -> Result<Sweep, SweepError> {
        let file = path.to_path_buf();
        let origin = path.display().to_string();
        let invalid = |key: &str, msg: String| SweepError::Invalid {
            file: file.clone(),
            key: key.to_string(),
            msg,
        };
        let table: Table = text
            .parse()
            .map_err(|e: toml::de::Error| SweepError::Syntax {
                file: file.clone(),
                msg: e.message().to_string(),
            })?;
        for k in table.keys() {
            if !matches!(
                k.as_str(),
                "replicas" | "base" | "grid" | "point" | "collect"
            ) {
                return Err(SweepError::UnknownKey {
                    file: file.clone(),
                    key: k.clone(),
                });
            }
        }
        let replicas = match table.get("replicas") {
            None => 1,
            Some(Value::Integer(n)) if *n >= 1 && *n <= 100_000 => *n as u32,
            Some(v) => {
                return Err(invalid(
                    "replicas",
                    format!("expected an integer from 1 to 100000, got {v}"),
                ))
            }
        };
        let base_table = match table.get("base") {
            None => Table::new(),
            Some(Value::Table(t)) => t.clone(),
            Some(_) => return Err(invalid("base", "expected a table ([base])".into())),
        };
        let base = Config::from_table(base_table, &format!("{origin} [base]"))?;
        let leaf_keys: BTreeSet<String> = Config::keys().into_iter().collect();
        let check_key = |section: &str, key: &str| -> Result<String, SweepError> {
            let k = key.split('.').map(str::trim).collect::<Vec<_>>().join(".");
            if k == "seed" {
                return Err(invalid(
                    &format!("{section}.{key}"),
                    "the seed cannot be varied: each replica's seed derives from base.seed".into(),
                ));
            }
            if !leaf_keys.contains(&k) {
                // The nearest schema key by edit distance, if it is close.
                let suggestion = leaf_keys
                    .iter()
                    .map(|c| (crate::io::config::edit_distance(c, &k), c))
                    .min()
                    .filter(|(d, _)| *d <= 3)
                    .map(|(_, c)| c.clone());
                return Err(SweepError::UnknownRunKey {
                    file: file.clone(),
                    key: format!("{section}.{key}"),
                    suggestion,
                });
            }
            Ok(k)
        };

        // The grid: sorted keys, each a non-empty list.
        let mut grid: Vec<(String, Vec<Value>)> = Vec::new();
        match table.get("grid") {
            None => {}
            Some(Value::Table(t)) => {
                for (key, v) in t {
                    let k = check_key("grid", key)?;
                    match v {
                        Value::Array(a) if !a.is_empty() => grid.push((k, a.clone())),
                        _ => {
                            return Err(invalid(
                                &format!("grid.\"{key}\""),
                                "expected a non-empty list of values".into(),
                            ))
                        }
                    }
                }
            }
            Some(_) => return Err(invalid("grid", "expected a table ([grid])".into())),
        }
        grid.sort_by(|a, b| a.0.cmp(&b.0));
        if grid.windows(2).any(|w| w[0].0 == w[1].0) {
            return Err(invalid("grid", "a key is given twice".into()));
        }

        // Every point as a list of (key, value) settings.
        let mut settings: Vec<(String, Vec<(String, Value)>)> = Vec::new();
        if !grid.is_empty() {
            let total: usize = grid.iter().map(|(_, v)| v.len()).product();
            if total > 1_000_000 {
                return Err(invalid("grid", format!("{total} points: too many")));
            }
            for idx in 0..total {
                let mut rest = idx;
                let mut set = vec![(String::new(), Value::Boolean(false)); grid.len()];
                for (j, (k, vals)) in grid.iter().enumerate().rev() {
                    set[j] = (k.clone(), vals[rest % vals.len()].clone());
                    rest /= vals.len();
                }
                settings.push(("[grid]".into(), set));
            }
        }
        match table.get("point") {
            None => {}
            Some(Value::Array(a)) => {
                for (i, p) in a.iter().enumerate() {
                    let Value::Table(t) = p else {
                        return Err(invalid("point", "expected tables ([[point]])".into()));
                    };
                    let mut set = Vec::new();
                    for (key, v) in t {
                        let k = check_key(&format!("point[{}]", i + 1), key)?;
                        set.push((k, v.clone()));
                    }
                    set.sort_by(|a, b| a.0.cmp(&b.0));
                    settings.push((format!("[[point]] number {}", i + 1), set));
                }
            }
            Some(_) => {
                return Err(invalid(
                    "point",
                    "expected an array of tables ([[point]])".into(),
                ))
            }
        }
        if settings.is_empty() {
            settings.push(("[base]".into(), Vec::new()));
        }

        let x_key = match table.get("collect") {
            None => None,
            Some(Value::Table(t)) => {
                let mut x = None;
                for (k, v) in t {
                    match (k.as_str(), v) {
                        ("x", Value::String(s)) => x = Some(check_key("collect", s)?),
                        ("x", _) => {
                            return Err(invalid(
                                "collect.x",
                                "expected a dotted key (a string)".into(),
                            ))
                        }
                        _ => {
                            return Err(SweepError::UnknownKey {
                                file: file.clone(),
                                key: format!("collect.{k}"),
                            })
                        }
                    }
                }
                x
            }
            Some(_) => return Err(invalid("collect", "expected a table ([collect])".into())),
        };

        let keys: Vec<String> = settings
            .iter()
            .flat_map(|(_, s)| s.iter().map(|(k, _)| k.clone()))
            .collect::<BTreeSet<_>>()
            .into_iter()
            .collect();
        let short = short_names(&keys);
        let base_dir = path.parent().unwrap_or(Path::new(""));
        let mut points = Vec::with_capacity(settings.len());
        let mut names: BTreeMap<String, String> = BTreeMap::new();
        for (where_, set) in settings {
            let point_origin = format!("{origin} {where_}");
            let mut cfg = base.clone();
            for (k, v) in &set {
                cfg = cfg.with_value(k, v.clone(), &point_origin)?;
            }
            if let InitialMesh::File(p) = &cfg.mesh.initial {
                if p.is_relative() {
                    let joined = base_dir.join(p);
                    let abs = std::path::absolute(&joined).unwrap_or(joined);
                    cfg.mesh.initial = InitialMesh::File(abs);
                }
            }
            let resolved: BTreeMap<String, Value> = set
                .iter()
                .map(|(k, v)| (k.clone(), cfg.value(k).unwrap_or_else(|| v.clone())))
                .collect();
            let name = if resolved.is_empty() {
                "base".to_string()
            } else {
                resolved
                    .iter()
                    .map(|(k, v)| format!("{}={}", short[k], sanitize(&value_text(v))))
                    .collect::<Vec<_>>()
                    .join("_")
            };
            if let Some(prev) = names.insert(name.clone(), where_.clone()) {
                return Err(invalid(
                    "point",
                    format!("{where_} repeats the point '{name}' of {prev}"),
                ));
            }
            points.push(Point {
                name,
                set: resolved,
                config: cfg,
            });
        }
        Ok(Sweep {
            file,
            replicas,
            base_seed: base.seed,
            keys,
            points,
            x_key,
        })
    }

    /// Every run, point by point, replicas consecutive.
    pub fn runs(&self) -> Vec<RunSpec> {
        let width = (self.replicas.saturating_sub(1)).to_string().len().max(2);
        let mut out = Vec::with_capacity(self.points.len() * self.replicas as usize);
        for (i, p) in self.points.iter().enumerate() {
            for r in 0..self.replicas {
                let seed = derive_seed(self.base_seed, &p.name, r);
                let mut config = p.config.clone();
                config.seed = seed;
                out.push(RunSpec {
                    point: i,
                    replica: r,
                    folder: format!("{}/rep{r:0width$}", p.name),
                    seed,
                    config,
                });
            }
        }
        out
    }

    /// The value of every varied key at point `i` (from its resolved configuration).
    pub fn point_values(&self, i: usize) -> BTreeMap<String, Value> {
        let p = &self.points[i];
        self.keys
            .iter()
            .filter_map(|k| p.config.value(k).map(|v| (k.clone(), v)))
            .collect()
    }
}

/// `I/N` with `0 ≤ I < N`.
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (a, b) = s
        .split_once('/')
        .ok_or_else(|| format!("--shard '{s}': expected I/N, e.g. 0/4"))?;
    let i: usize = a
        .trim()
        .parse()
        .map_err(|_| format!("--shard '{s}': I is not a non-negative integer"))?;
    let n: usize = b
        .trim()
        .parse()
        .map_err(|_| format!("--shard '{s}': N is not a positive integer"))?;
    if n == 0 || i >= n {
        return Err(format!("--shard '{s}': need 0 ≤ I < N"));
    }
    Ok((i, n))
}

/// The indices of the runs of shard `i` of `n`: round-robin over the expanded list,
/// so the shards are disjoint, cover every run and differ in size by at most one.
pub fn shard_indices(n_runs: usize, i: usize, n: usize) -> Vec<usize> {
    (i..n_runs).step_by(n.max(1)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Sweep, SweepError> {
        Sweep::parse(text, Path::new("s.toml"))
    }

    #[test]
    fn grid_product_points_and_names() {
        let s = parse(
            "replicas = 3\n[base]\nseed = 7\n[grid]\n\"proliferation.lambda\" = [1, 2]\n\
             \"mechanics.gamma_lni\" = [1, 9]\n[[point]]\n\"mechanics.gamma_surface\" = 2\n",
        )
        .unwrap();
        let names: Vec<_> = s.points.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "gamma_lni=1_lambda=1",
                "gamma_lni=1_lambda=2",
                "gamma_lni=9_lambda=1",
                "gamma_lni=9_lambda=2",
                "gamma_surface=2"
            ]
        );
        let runs = s.runs();
        assert_eq!(runs.len(), 15);
        assert_eq!(runs[4].folder, "gamma_lni=1_lambda=2/rep01");
        assert_eq!(runs[4].config.proliferation.lambda, 2);
        assert_eq!(runs[4].config.mechanics.gamma_lni, 1.0);
        assert_eq!(runs[14].config.mechanics.gamma_surface, 2.0);
        let seeds: BTreeSet<u64> = runs.iter().map(|r| r.seed).collect();
        assert_eq!(seeds.len(), 15);
        assert_eq!(runs[4].seed, derive_seed(7, "gamma_lni=1_lambda=2", 1));
        assert_eq!(runs[4].config.seed, runs[4].seed);
    }

    #[test]
    fn ambiguous_short_names_use_the_full_key() {
        let keys = vec![
            "activity.gamma0".to_string(),
            "x.gamma0".to_string(),
            "a.b".to_string(),
        ];
        let s = short_names(&keys);
        assert_eq!(s["a.b"], "b");
        assert_eq!(s["activity.gamma0"], "activity.gamma0");
    }

    #[test]
    fn errors_name_file_and_key() {
        let e = parse("replicas = 2\nfoo = 1\n").unwrap_err().to_string();
        assert!(e.contains("s.toml") && e.contains("'foo'"), "{e}");
        let e = parse("[grid]\n\"mechanics.gama_lni\" = [1]\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.toml") && e.contains("gama_lni"), "{e}");
        assert!(e.contains("did you mean 'mechanics.gamma_lni'"), "{e}");
        let e = parse("[grid]\n\"mechanics.gamma_lni\" = [1, -2]\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.toml") && e.contains("mechanics.gamma_lni"),
            "{e}"
        );
        let e = parse("replicas = 0\n").unwrap_err().to_string();
        assert!(e.contains("'replicas'"), "{e}");
        let e = parse("[grid]\nseed = [1, 2]\n").unwrap_err().to_string();
        assert!(e.contains("seed"), "{e}");
    }
}
