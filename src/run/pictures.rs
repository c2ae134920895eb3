//! The pictures of a run: the central cross-section and the 3D views
//! (outside and cut-away) with their legend, as SVG and PNG.

use super::RunError;
use crate::analysis;
use crate::io::config::Config;

/// The legend of a cross-section picture: the parameters that shape a spheroid.
fn legend(config: &Config, m: &crate::mesh::Mesh, time: f64) -> Vec<(String, String)> {
    vec![
        ("cells".into(), m.n_cells().to_string()),
        ("t".into(), format!("{time:.2}")),
        ("Γ".into(), config.mechanics.gamma_surface.to_string()),
        ("Γ_LNI".into(), format!("{:.4}", config.mechanics.gamma_lni)),
        ("λ".into(), config.proliferation.lambda.to_string()),
        (
            "profile".into(),
            format!("{:?}", config.proliferation.profile).to_lowercase(),
        ),
        ("σ".into(), config.activity.sigma.to_string()),
        ("seed".into(), config.seed.to_string()),
    ]
}

/// The cross-section picture of a tissue (an SVG; a note in it if the section is empty).
pub fn section_picture(
    m: &crate::mesh::Mesh,
    layers: &[crate::tissue::Layer],
    lambda: u32,
    config: &Config,
    time: f64,
) -> String {
    let normal = config.analysis.unit_section_normal();
    match analysis::central_section(m, normal) {
        Ok(sec) => analysis::svg::cross_section_svg(
            &sec,
            &analysis::svg::classes_from_layers(layers, lambda),
            &legend(config, m, time),
        ),
        Err(e) => format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"600\" height=\"60\"><text x=\"10\" y=\"30\">no cross-section: {e}</text></svg>\n"
        ),
    }
}

pub(super) fn cross_section_picture(
    t: &crate::tissue::Tissue,
    lambda: u32,
    config: &Config,
) -> String {
    section_picture(&t.mesh, &t.layer, lambda, config, t.time)
}

/// The 3D views `view3d` (the outside) and `view3d_cut` (the cells below the
/// centre's `z`) as SVG (a note in their place if they cannot be drawn),
/// framed on the tissue or with the camera and scale of `frame`.
pub fn view_pictures(
    m: &crate::mesh::Mesh,
    layers: &[crate::tissue::Layer],
    lambda: u32,
    config: &Config,
    time: f64,
    frame: Option<&analysis::view3d::Frame>,
) -> [(&'static str, String); 2] {
    analysis::view3d::standard_views_framed(m, layers, lambda, &legend(config, m, time), frame)
        .unwrap_or_else(
        |e| {
            let note = format!(
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"600\" height=\"60\"><text x=\"10\" y=\"30\">no 3D view: {}</text></svg>\n",
                analysis::svg::escape(&e.to_string())
            );
            [("view3d", note.clone()), ("view3d_cut", note)]
        },
    )
}

/// Write a picture as SVG and, beside it, as PNG at `scale` px per SVG unit
/// (both atomically).
pub(super) fn write_picture(path: &std::path::Path, svg: &str, scale: f32) -> Result<(), RunError> {
    analysis::raster::write_svg_and_png(path, svg, scale).map_err(|e| {
        let (file, source) = match e {
            analysis::raster::PictureError::Io { file, source } => (file, source),
            analysis::raster::PictureError::Raster { file, source } => {
                (file, std::io::Error::other(source.to_string()))
            }
        };
        RunError::Write {
            file: file.display().to_string(),
            source,
        }
    })
}
