//! Resolution of a configuration: the user's TOML merged key by key over
//! the compiled-in default, `--set` overrides on top, each value checked
//! against the default's type and its origin kept for error messages.

use std::collections::BTreeMap;
use std::path::Path;

use toml::{Table, Value};

use super::{default_table, Config, ConfigError, DEFAULT_ORIGIN, SET_ORIGIN};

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

#[cfg(test)]
mod tests {
    use super::*;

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
    fn line_numbers_are_one_based() {
        assert_eq!(line_of("a\nb\nc", 0), 1);
        assert_eq!(line_of("a\nb\nc", 2), 2);
        assert_eq!(line_of("a\nb\nc", 99), 3);
    }
}
