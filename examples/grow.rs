//! Grow a small spheroid in your own loop, the way a study script would use
//! the library: a configuration, a generated and relaxed start, steps, and
//! the measures of docs/model.md §8 as it grows.
//!
//! `cargo run --release --example grow -- [TARGET_CELLS] [SEED] [KEY=VALUE]…`
//! (default: 80 cells, seed 1, the published default configuration; each
//! `KEY=VALUE` is a `--set` of `spheroid run`, e.g. `proliferation.lambda=2`).
//!
//! Prints a line every 5 τ: time, cells, living and necrotic cells, the
//! reduced volume `v`, the reduced perimeter `S` of the central section and
//! the layer census (cells per layer, from the surface inwards).

use spheroid::analysis::{central_section, reduced_volume};
use spheroid::biology::proliferation::is_living;
use spheroid::io::config::Config;
use spheroid::mesh::Vec3;
use spheroid::run::NoProgress;
use spheroid::sim::Simulation;
use spheroid::tissue::Tissue;
use std::io::Write;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    grow(&args, &mut std::io::stdout().lock())
}

/// The example with its command-line arguments, printing to `out`.
pub fn grow(args: &[String], out: &mut impl Write) -> Result<(), Box<dyn std::error::Error>> {
    let target: usize = args.first().map_or(Ok(80), |s| s.parse())?;
    let seed: u64 = args.get(1).map_or(Ok(1), |s| s.parse())?;
    let overrides: Vec<String> = args.iter().skip(2).cloned().collect();

    // The built-in default with the overrides, validated as `spheroid run` does.
    let mut cfg = Config::load(None, &overrides)?;
    cfg.seed = seed;
    let lambda = cfg.proliferation.lambda;

    // The start: a generated 50-cell aggregate relaxed to rest.
    let (mesh, _relaxation) = spheroid::start::initial_mesh(&cfg, false, &mut NoProgress)?;
    let (mut sim, params) = Simulation::begin(&cfg, mesh);

    writeln!(out, "t\tcells\tliving\tnecrotic\tv\tS\tlayers")?;
    let report_every = 5.0;
    let mut next = 0.0;
    while sim.tissue.mesh.n_cells() < target {
        if sim.tissue.time >= next - 0.5 * params.dt {
            report(&sim.tissue, lambda, out)?;
            next += report_every;
        }
        sim.step(&params)?;
    }
    report(&sim.tissue, lambda, out)?;
    let c = &sim.counters;
    writeln!(
        out,
        "# {} steps: {} divisions, {} I→H, {} H→I",
        c.steps, c.divisions, c.i_to_h, c.h_to_i
    )?;
    Ok(())
}

/// One line of measures of the tissue `t`.
fn report(t: &Tissue, lambda: u32, out: &mut impl Write) -> std::io::Result<()> {
    let m = &t.mesh;
    let mut census: Vec<usize> = Vec::new();
    let mut living = 0;
    for c in m.cells() {
        let layer = t.layer[c.idx()];
        if let Some(l) = layer.depth() {
            let l = l as usize;
            if census.len() < l {
                census.resize(l, 0);
            }
            census[l - 1] += 1;
        }
        living += usize::from(is_living(layer, lambda));
    }
    // S of the section through the centre normal to z (None if it is empty).
    let s = central_section(m, Vec3::z())
        .ok()
        .and_then(|sec| sec.reduced_perimeter());
    writeln!(
        out,
        "{:.2}\t{}\t{}\t{}\t{:.4}\t{}\t{:?}",
        t.time,
        m.n_cells(),
        living,
        m.n_cells() - living,
        reduced_volume(m),
        s.map_or("nan".into(), |s| format!("{s:.4}")),
        census
    )
}
