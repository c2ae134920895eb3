//! `sweep.json`: the expanded list of a sweep's runs, written into its output
//! folder by `spheroid sweep` and read by `spheroid collect`.

use super::spec::{short_names, Sweep};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Name of the manifest in a sweep's output folder.
pub const MANIFEST: &str = "sweep.json";

/// One point of the sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManifestPoint {
    /// Folder name of the point.
    pub name: String,
    /// The keys this point sets (dotted) → value.
    pub set: BTreeMap<String, serde_json::Value>,
    /// Every varied key of the sweep → this point's value (from its resolved config).
    pub values: BTreeMap<String, serde_json::Value>,
}

/// One run of the sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManifestRun {
    /// Folder relative to the sweep's output folder.
    pub folder: String,
    /// Index into [`Manifest::points`].
    pub point: usize,
    /// Replica index, from 0.
    pub replica: u32,
    /// The run's derived seed ([`super::derive_seed`]).
    pub seed: u64,
}

/// The expanded sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The sweep file it was expanded from (absolute).
    pub sweep_file: String,
    /// Replicas per point.
    pub replicas: u32,
    /// The `[base]` seed that the runs' seeds derive from.
    pub base_seed: u64,
    /// Every varied key, sorted.
    pub keys: Vec<String>,
    /// Short names of the keys (as in folder names).
    pub short: BTreeMap<String, String>,
    /// The plots' x axis from the sweep file's `[collect] x`, if any.
    pub x: Option<String>,
    /// The points, in expansion order.
    pub points: Vec<ManifestPoint>,
    /// Every run, point by point, replicas in order.
    pub runs: Vec<ManifestRun>,
}

fn json(v: &toml::Value) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

impl Manifest {
    /// The manifest of an expanded sweep.
    pub fn from_sweep(s: &Sweep) -> Manifest {
        let points = (0..s.points.len())
            .map(|i| ManifestPoint {
                name: s.points[i].name.clone(),
                set: s.points[i]
                    .set
                    .iter()
                    .map(|(k, v)| (k.clone(), json(v)))
                    .collect(),
                values: s
                    .point_values(i)
                    .iter()
                    .map(|(k, v)| (k.clone(), json(v)))
                    .collect(),
            })
            .collect();
        let runs = s
            .runs()
            .into_iter()
            .map(|r| ManifestRun {
                folder: r.folder,
                point: r.point,
                replica: r.replica,
                seed: r.seed,
            })
            .collect();
        Manifest {
            sweep_file: std::path::absolute(&s.file)
                .unwrap_or_else(|_| s.file.clone())
                .display()
                .to_string(),
            replicas: s.replicas,
            base_seed: s.base_seed,
            keys: s.keys.clone(),
            short: short_names(&s.keys),
            x: s.x_key.clone(),
            points,
            runs,
        }
    }

    /// The text of `sweep.json`: pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }
}
