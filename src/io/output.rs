//! A run's folder (docs/outputs.md).
//!
//! | file | content |
//! | --- | --- |
//! | `config.toml` | the resolved configuration |
//! | `timeseries.csv` | one row per output time (`S6_mean`, `S6_std`: `S` over six central sections, [`crate::analysis::sections`]) |
//! | `sides.csv` | exterior faces by side count, one row per output time |
//! | `summary.json` | the final state and the reason the run stopped |
//! | `snapshots/snap_NNNNN.vtu`, `snapshots.pvd` | polyhedral VTK snapshots |
//! | `final.vt3d` | the final tissue |
//! | `cross_section.svg`, `.png` | the final cross-section picture |
//! | `view3d.svg`, `.png`, `view3d_cut.svg`, `.png` | 3D views of the final tissue: whole, and cut away to show the layers |
//! | `checkpoint.cbor` | the complete state, for `spheroid resume` |
//!
//! Every file is written atomically (temporary file, then rename). The table
//! files are rewritten whole from rows kept in the checkpointed state, so a
//! resumed run's tables have neither duplicated nor missing rows.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The measurements of one output time.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Simulated time (`τ`).
    pub t: f64,
    /// Steps taken.
    pub steps: u64,
    /// Number of cells.
    pub cells: usize,
    /// Living cells, layer `1 ≤ l ≤ λ` (docs/model.md §4).
    pub living: usize,
    /// Necrotic cells: all others.
    pub necrotic: usize,
    /// Tissue volume `V = Σ V_m` (`V0`).
    pub volume: f64,
    /// Total area `A` of the exterior faces (`ℓ²`).
    pub area: f64,
    /// Reduced volume `v = 6√π V / A^(3/2)` (docs/model.md §8).
    pub v: f64,
    /// `S` of the central section; NaN when undefined (the tables' and the
    /// checkpoint's encoding of [`crate::analysis::ShapeMeasures::s`]'s `None`).
    #[serde(rename = "S")]
    pub s: f64,
    /// Energy `W` (`Γ0 ℓ²`, docs/model.md §2).
    pub energy: f64,
    /// Divisions since the start.
    pub divisions: u64,
    /// I→H transitions since the start.
    pub i_to_h: u64,
    /// H→I transitions since the start.
    pub h_to_i: u64,
    /// Cells by layer (index 0: layer 1).
    pub layer_census: Vec<usize>,
    /// Exterior faces by side count.
    pub side_histogram: BTreeMap<usize, usize>,
    /// The mean of `S` over the six central sections of
    /// [`crate::analysis::sections`] (NaN if one is empty: the encoding of
    /// [`crate::analysis::sections::s_mean_std`]'s `None`).
    #[serde(rename = "S6_mean", default = "nan")]
    pub s_mean: f64,
    /// Their standard deviation (denominator `n − 1`).
    #[serde(rename = "S6_std", default = "nan")]
    pub s_std: f64,
}

fn nan() -> f64 {
    f64::NAN
}

/// The header row of `timeseries.csv`: its columns in order (docs/outputs.md).
pub const TIMESERIES_HEADER: &str =
    "t,cells,living,necrotic,volume,area,v,S,energy,divisions,i_to_h,h_to_i,steps,layers,S6_mean,S6_std";

/// Render the time series table.
pub fn timeseries_csv(rows: &[Observation]) -> String {
    let mut s = String::new();
    s.push_str(TIMESERIES_HEADER);
    s.push('\n');
    for r in rows {
        let layers: Vec<String> = r.layer_census.iter().map(|x| x.to_string()).collect();
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.t,
            r.cells,
            r.living,
            r.necrotic,
            r.volume,
            r.area,
            r.v,
            r.s,
            r.energy,
            r.divisions,
            r.i_to_h,
            r.h_to_i,
            r.steps,
            layers.join(";"),
            r.s_mean,
            r.s_std
        );
    }
    s
}

/// Render the side-number table: one column per side count seen in any row.
pub fn sides_csv(rows: &[Observation]) -> String {
    let mut ns: Vec<usize> = rows
        .iter()
        .flat_map(|r| r.side_histogram.keys().copied())
        .collect();
    ns.sort_unstable();
    ns.dedup();
    let mut s = String::from("t");
    for n in &ns {
        let _ = write!(s, ",n{n}");
    }
    s.push('\n');
    for r in rows {
        let _ = write!(s, "{}", r.t);
        for n in &ns {
            let _ = write!(s, ",{}", r.side_histogram.get(n).copied().unwrap_or(0));
        }
        s.push('\n');
    }
    s
}

/// Paths inside a run folder.
#[derive(Clone, Debug)]
pub struct RunFolder {
    /// The folder.
    pub dir: PathBuf,
}

impl RunFolder {
    /// The run folder `dir` (nothing is created).
    pub fn new(dir: &Path) -> Self {
        Self {
            dir: dir.to_path_buf(),
        }
    }
    /// The path of `name` (relative, e.g. `snapshots/snap_00000.vtu`) in the folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }
    /// The relative path of snapshot number `index` in a run folder.
    pub fn snapshot_name(index: usize) -> String {
        format!("snapshots/snap_{index:05}.vtu")
    }
    /// Write `name` in the folder durably and atomically ([`super::write_durably`]).
    pub fn write(&self, name: &str, bytes: &[u8]) -> std::io::Result<()> {
        super::write_durably(&self.path(name), bytes)
    }
}

/// The `(time, file)` entries of a `.pvd` collection that `spheroid` wrote.
pub fn read_pvd(path: &std::path::Path) -> Result<Vec<(f64, String)>, crate::io::InputError> {
    use crate::io::InputError;
    let text = std::fs::read_to_string(path).map_err(|source| InputError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    let attr = |line: &str, key: &str| -> Option<String> {
        let at = line.find(&format!("{key}=\""))? + key.len() + 2;
        let end = line[at..].find('"')? + at;
        Some(line[at..end].to_string())
    };
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if !line.contains("<DataSet") {
            continue;
        }
        let t = attr(line, "timestep").and_then(|x| x.parse::<f64>().ok());
        let f = attr(line, "file");
        match (t, f) {
            (Some(t), Some(f)) if !f.contains("..") && !f.starts_with('/') => out.push((t, f)),
            _ => {
                return Err(InputError::line(
                    path,
                    i + 1,
                    "a DataSet entry needs a numeric timestep and a file inside the run folder",
                ))
            }
        }
    }
    Ok(out)
}
