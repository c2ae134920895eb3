//! `spheroid analyze DIR`: the measurements and pictures of every snapshot of
//! a finished or running run, from its folder alone.

use super::measures::{measure, or_nan};
use super::pictures::{section_picture, view_pictures, write_picture};
use super::{werr, Progress, RunError};
use crate::analysis;
use crate::analysis::raster::PNG_SCALE;
use crate::io::config::Config;
use crate::io::vtu;

/// `spheroid analyze DIR`: recompute the measurements of every snapshot of a
/// run (`analysis.csv`), draw each snapshot's cross-section
/// (`analysis/section_NNNNN.svg`) and 3D views (`analysis/view3d_NNNNN.svg`,
/// `analysis/view3d_cut_NNNNN.svg`, with the fixed camera and scale of the
/// run's movie, [`analysis::movie::fix_frame`]), the 3D views of the last
/// snapshot framed on it (`analysis/view3d.svg`, `analysis/view3d_cut.svg`)
/// and the time-series plots (`plots/*.svg`); every picture also as PNG
/// beside its SVG.
pub fn analyze_folder(
    dir: &std::path::Path,
    progress: &mut dyn Progress,
) -> Result<(), AnalyzeError> {
    let cfg_path = dir.join("config.toml");
    let text = std::fs::read_to_string(&cfg_path).map_err(|source| crate::io::InputError::Io {
        file: cfg_path.clone(),
        source,
    })?;
    let config = Config::from_toml_str(&text, &cfg_path.display().to_string())?;
    let lambda = config.proliferation.lambda;
    let pvd = dir.join("snapshots.pvd");
    let snaps = crate::io::output::read_pvd(&pvd)?;
    let normal = config.analysis.unit_section_normal();
    let mut csv = String::from("t,file,cells,living,necrotic,volume,area,v,S,S6_mean,S6_std\n");
    let out_dir = dir.join("analysis");
    // The movie's fixed camera and scale (every snapshot read once more).
    let frame = analysis::movie::fix_frame(dir, &snaps, |_, _, _| {})
        .ok()
        .map(|r| r.frame);
    for (k, (t, file)) in snaps.iter().enumerate() {
        let path = dir.join(file);
        let m = vtu::read(&path)?;
        let layers = crate::biology::layers(&m);
        let living = m
            .cells()
            .filter(|c| crate::biology::proliferation::is_living(layers[c.idx()], lambda))
            .count();
        let sh = measure(&m, normal);
        csv.push_str(&format!(
            "{t},{file},{},{living},{},{},{},{},{},{},{}\n",
            m.n_cells(),
            m.n_cells() - living,
            sh.volume,
            sh.area,
            sh.reduced_volume,
            or_nan(sh.reduced_perimeter),
            or_nan(sh.s_mean),
            or_nan(sh.s_std)
        ));
        let svg = section_picture(&m, &layers, lambda, &config, *t);
        let name = out_dir.join(format!("section_{k:05}.svg"));
        write_picture(&name, &svg, analysis::raster::SNAPSHOT_PNG_SCALE)?;
        for (name, svg) in view_pictures(&m, &layers, lambda, &config, *t, frame.as_ref()) {
            let file = out_dir.join(format!("{name}_{k:05}.svg"));
            write_picture(&file, &svg, analysis::raster::SNAPSHOT_PNG_SCALE)?;
        }
        if k + 1 == snaps.len() {
            for (name, svg) in view_pictures(&m, &layers, lambda, &config, *t, None) {
                write_picture(&out_dir.join(format!("{name}.svg")), &svg, PNG_SCALE)?;
            }
        }
        progress.update(k as u64 + 1, snaps.len() as u64, file);
    }
    let out = dir.join("analysis.csv");
    crate::io::write_durably(&out, csv.as_bytes()).map_err(werr(&out.display().to_string()))?;
    let plots =
        analysis::plots::write_timeseries_plots(&dir.join("timeseries.csv"), &dir.join("plots"))?;
    progress.finish(&format!(
        "{} snapshots analysed; {} plots in {}",
        snaps.len(),
        plots.len(),
        dir.join("plots").display()
    ));
    Ok(())
}

/// Why [`analyze_folder`] stopped: a bad input (the folder's configuration,
/// snapshot collection or a snapshot) or an output it could not write.
#[derive(Debug, thiserror::Error)]
pub enum AnalyzeError {
    /// The folder's `config.toml`, snapshot collection or a snapshot could
    /// not be read.
    #[error(transparent)]
    Input(#[from] crate::io::InputError),
    /// The folder's `config.toml` is not a valid configuration.
    #[error(transparent)]
    Config(#[from] crate::io::config::ConfigError),
    /// An output could not be written.
    #[error(transparent)]
    Write(#[from] RunError),
}

impl AnalyzeError {
    /// Whether the error is the user's input (the command exits with code 2).
    pub fn is_input(&self) -> bool {
        matches!(self, AnalyzeError::Input(_) | AnalyzeError::Config(_))
    }
}
