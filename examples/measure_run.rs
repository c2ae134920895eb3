//! Measure a finished run from its folder: read its configuration and final
//! tissue, then compute what the run's own tables do not hold — here `S` on
//! each of the six central sections, the living–necrotic census by layer and
//! the surface side-number distribution (docs/model.md §8).
//!
//! `cargo run --release --example measure_run -- RUN_FOLDER`
//! (a folder written by `spheroid run`, with `config.toml` and `final.vt3d`).

use spheroid::analysis::sections::{s_over_sections, section_directions};
use spheroid::analysis::{reduced_volume, side_distribution};
use spheroid::biology::layers;
use spheroid::biology::proliferation::is_living;
use spheroid::io::config::Config;
use std::io::Write;
use std::path::{Path, PathBuf};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: measure_run RUN_FOLDER")?,
    );
    measure_run(&dir, &mut std::io::stdout().lock())
}

/// The example on the run folder `dir`, printing to `out`.
pub fn measure_run(dir: &Path, out: &mut impl Write) -> Result<(), Box<dyn std::error::Error>> {
    let cfg = Config::load(Some(&dir.join("config.toml")), &[])?;
    let mesh = spheroid::io::read_mesh(&dir.join("final.vt3d"))?;
    let lambda = cfg.proliferation.lambda;

    writeln!(
        out,
        "{}: {} cells, v = {:.4}",
        dir.display(),
        mesh.n_cells(),
        reduced_volume(&mesh)
    )?;
    match s_over_sections(&mesh)? {
        Some(stats) => {
            for (n, s) in section_directions().iter().zip(stats.values) {
                writeln!(
                    out,
                    "S normal to ({:+.3}, {:+.3}, {:+.3}) = {s:.4}",
                    n.x, n.y, n.z
                )?;
            }
            writeln!(
                out,
                "S6 = {:.4} ± {:.4} (mean ± std)",
                stats.mean, stats.std
            )?;
        }
        None => writeln!(out, "S6 undefined: a central section is empty")?,
    }

    // Layers from the surface inwards (breadth-first search over shared faces).
    let layer = layers(&mesh);
    let depth = mesh
        .cells()
        .filter_map(|c| layer[c.idx()].depth())
        .max()
        .unwrap_or(0);
    writeln!(out, "layer\tcells\tliving")?;
    for l in 1..=depth {
        let cells: Vec<_> = mesh
            .cells()
            .filter(|c| layer[c.idx()].depth() == Some(l))
            .collect();
        let living = cells
            .iter()
            .filter(|c| is_living(layer[c.idx()], lambda))
            .count();
        writeln!(out, "{l}\t{}\t{living}", cells.len())?;
    }

    writeln!(out, "sides\tfraction of exterior faces")?;
    for (n, f) in side_distribution(&mesh) {
        writeln!(out, "{n}\t{f:.4}")?;
    }
    Ok(())
}
