//! PNG versions of the SVG pictures, with the pure-Rust rasterizer `resvg`
//! (`usvg` parses, `tiny-skia` draws, `png` encodes).
//!
//! Fonts: the system's fonts are loaded once per process (a directory scan,
//! about 10 ms) and shared by every picture. The pictures ask for
//! `Helvetica, Arial, sans-serif`; the generic `sans-serif` is mapped to the
//! first installed family of [`SANS_PREFERENCE`], else to any installed
//! family, so text comes out wherever some font exists. On a machine without
//! fonts the text is simply missing from the PNG; the shapes are all there.

use resvg::tiny_skia;
use resvg::usvg;
use std::sync::{Arc, OnceLock};

/// Why a picture could not be rasterized.
#[derive(Debug, thiserror::Error)]
pub enum RasterError {
    /// The SVG text is not valid SVG (the parser's message).
    #[error("the SVG does not parse: {0}")]
    Parse(String),
    /// The scaled picture is not finite, smaller than 1 px or larger than
    /// 16384 px on a side.
    #[error("the picture's size {width} × {height} px cannot be rasterized")]
    Size {
        /// Scaled width, px.
        width: f32,
        /// Scaled height, px.
        height: f32,
    },
    /// The PNG encoder failed (its message).
    #[error("PNG encoding failed: {0}")]
    Encode(String),
}

/// Sans-serif families tried in order for the generic `sans-serif`.
pub const SANS_PREFERENCE: [&str; 5] = [
    "DejaVu Sans",
    "Liberation Sans",
    "Arial",
    "Helvetica",
    "Noto Sans",
];

/// Pixels per SVG unit of the PNGs the program writes: a run's final
/// pictures and the plots (sharp enough for print, ~0.5 MB and ~60 ms each at
/// 2000 cells).
pub const PNG_SCALE: f32 = 2.0;
/// Pixels per SVG unit of the per-snapshot cross-sections of `spheroid
/// analyze` (one per snapshot: a quarter of the pixels, ~0.2 MB each).
pub const SNAPSHOT_PNG_SCALE: f32 = 1.0;

/// The largest picture side rasterized, px (guards against absurd sizes).
const MAX_SIDE: f32 = 16384.0;

fn fonts() -> Arc<usvg::fontdb::Database> {
    static DB: OnceLock<Arc<usvg::fontdb::Database>> = OnceLock::new();
    DB.get_or_init(|| {
        let mut db = usvg::fontdb::Database::new();
        db.load_system_fonts();
        let installed: std::collections::BTreeSet<String> = db
            .faces()
            .flat_map(|f| f.families.iter().map(|(name, _)| name.clone()))
            .collect();
        let sans = SANS_PREFERENCE
            .iter()
            .map(|s| s.to_string())
            .find(|s| installed.contains(s))
            .or_else(|| installed.iter().next().cloned());
        if let Some(family) = sans {
            db.set_sans_serif_family(family.clone());
            // A generic-less fallback of usvg is `serif`: let it find a font too.
            db.set_serif_family(family);
        }
        Arc::new(db)
    })
    .clone()
}

/// Rasterize an SVG document to PNG bytes at `scale` pixels per SVG unit
/// (the picture is `scale ×` its SVG width and height, on its own background:
/// transparent where the SVG draws nothing).
pub fn svg_to_png(svg: &str, scale: f32) -> Result<Vec<u8>, RasterError> {
    rasterize(svg, scale)?
        .encode_png()
        .map_err(|e| RasterError::Encode(e.to_string()))
}

/// Rasterize an SVG document at `scale` pixels per SVG unit to
/// `(width, height, RGB bytes)`, row by row, composited over white.
pub fn svg_to_rgb(svg: &str, scale: f32) -> Result<(u32, u32, Vec<u8>), RasterError> {
    let p = rasterize(svg, scale)?;
    let mut rgb = Vec::with_capacity(3 * p.pixels().len());
    for px in p.pixels() {
        // Premultiplied: over white, c + (1 − α) · 255.
        let under = 255 - px.alpha();
        rgb.extend([px.red() + under, px.green() + under, px.blue() + under]);
    }
    Ok((p.width(), p.height(), rgb))
}

fn rasterize(svg: &str, scale: f32) -> Result<tiny_skia::Pixmap, RasterError> {
    rasterize_with(svg, scale, fonts())
}

fn rasterize_with(
    svg: &str,
    scale: f32,
    fontdb: Arc<usvg::fontdb::Database>,
) -> Result<tiny_skia::Pixmap, RasterError> {
    let opt = usvg::Options {
        fontdb,
        font_family: "DejaVu Sans".into(),
        ..usvg::Options::default()
    };
    let tree = usvg::Tree::from_str(svg, &opt).map_err(|e| RasterError::Parse(e.to_string()))?;
    let size = tree.size();
    let (w, h) = (size.width() * scale, size.height() * scale);
    let bad = || RasterError::Size {
        width: w,
        height: h,
    };
    if !(w.is_finite() && h.is_finite() && w >= 1.0 && h >= 1.0 && w <= MAX_SIDE && h <= MAX_SIDE) {
        return Err(bad());
    }
    let mut pixmap = tiny_skia::Pixmap::new(w.ceil() as u32, h.ceil() as u32).ok_or_else(bad)?;
    resvg::render(
        &tree,
        tiny_skia::Transform::from_scale(scale, scale),
        &mut pixmap.as_mut(),
    );
    Ok(pixmap)
}

/// The width and height in the header of PNG bytes (`None` if not a PNG).
pub fn png_size(bytes: &[u8]) -> Option<(u32, u32)> {
    const SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
    if bytes.len() < 24 || bytes[..8] != SIGNATURE || &bytes[12..16] != b"IHDR" {
        return None;
    }
    let be = |k: usize| u32::from_be_bytes([bytes[k], bytes[k + 1], bytes[k + 2], bytes[k + 3]]);
    Some((be(16), be(20)))
}

/// Write `svg` to `path` and its PNG (at `scale`) beside it, same name with
/// `.png`, both atomically. A picture that cannot be rasterized still has its
/// SVG; the error is returned for the caller to report.
pub fn write_svg_and_png(
    path: &std::path::Path,
    svg: &str,
    scale: f32,
) -> Result<(), PictureError> {
    crate::io::write_durably(path, svg.as_bytes()).map_err(|source| PictureError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    let png_path = path.with_extension("png");
    let png = svg_to_png(svg, scale).map_err(|source| PictureError::Raster {
        file: png_path.clone(),
        source,
    })?;
    crate::io::write_durably(&png_path, &png).map_err(|source| PictureError::Io {
        file: png_path,
        source,
    })
}

/// Why a picture could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    /// The SVG or PNG file could not be written.
    #[error("{}: {source}", file.display())]
    Io {
        /// The file.
        file: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The SVG could not be rasterized to the PNG.
    #[error("{}: {source}", file.display())]
    Raster {
        /// The PNG that was not written.
        file: std::path::PathBuf,
        /// The rasterizer's error.
        source: RasterError,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rectangle_rasterizes_to_a_png_of_the_scaled_size() {
        let svg = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"30\" height=\"20\">\
                   <rect width=\"30\" height=\"20\" fill=\"red\"/></svg>";
        let png = svg_to_png(svg, 2.0).unwrap();
        assert_eq!(png_size(&png), Some((60, 40)));
    }

    #[test]
    fn text_is_drawn_when_a_font_is_installed() {
        let svg = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"80\" height=\"30\" \
                   font-family=\"Helvetica, Arial, sans-serif\">\
                   <text x=\"2\" y=\"20\" font-size=\"16\">Γ_LNI</text></svg>";
        let inked = rasterize(svg, 1.0)
            .unwrap()
            .pixels()
            .iter()
            .filter(|p| p.alpha() > 0)
            .count();
        if fonts().is_empty() {
            assert_eq!(inked, 0);
        } else {
            assert!(inked > 20, "{inked} inked pixels");
        }
        // Without any font the text is left out and the rest drawn.
        let boxed = svg.replace("<text", "<rect width=\"5\" height=\"5\"/><text");
        let none = Arc::new(usvg::fontdb::Database::new());
        let p = rasterize_with(&boxed, 1.0, none).unwrap();
        let inked = p.pixels().iter().filter(|p| p.alpha() > 0).count();
        assert_eq!(inked, 25);
    }

    #[test]
    fn bad_svg_and_sizes_are_errors_not_panics() {
        assert!(matches!(
            svg_to_png("<svg", 1.0),
            Err(RasterError::Parse(_))
        ));
        let tiny = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"10\" height=\"10\"/>";
        assert!(matches!(
            svg_to_png(tiny, 0.01),
            Err(RasterError::Size { .. })
        ));
        assert!(matches!(
            svg_to_png(tiny, 1e6),
            Err(RasterError::Size { .. })
        ));
        assert_eq!(png_size(b"not a png at all, no"), None);
    }
}
