//! The cross-section picture (docs/model.md §8): cut cells filled by class, thin cell
//! outlines, the spheroid outline and the living–necrotic interface (LNI) thick,
//! a scale bar and a legend with the run's parameters. Plain SVG text, no
//! dependencies; coordinates are the plane's `(u, v)` frame with `v` up.

use super::section::CrossSection;
use crate::tissue::Layer;
use std::fmt::Write as _;

/// What a cut cell is, for its colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellClass {
    /// A living cell of the given layer (1 = surface).
    Living {
        /// The layer `l`, `1 ≤ l ≤ λ`.
        layer: u32,
    },
    /// A necrotic cell (layer beyond `λ`; docs/model.md §4).
    Necrotic,
}

/// Classes of every cell slot from the layers ([`Layer::NONE`], a dead slot
/// or a cell not reached: `None`) and the proliferative depth `λ`: living
/// when `1 ≤ l ≤ λ`.
pub fn classes_from_layers(layers: &[Layer], lambda: u32) -> Vec<Option<CellClass>> {
    layers
        .iter()
        .map(|&l| match l.depth() {
            None => None,
            Some(l) if l <= lambda => Some(CellClass::Living { layer: l }),
            Some(_) => Some(CellClass::Necrotic),
        })
        .collect()
}

/// Fill colours: necrotic grey; living layers 1–4 red, magenta, blue, cyan;
/// deeper living layers green; unknown white.
pub fn class_colour(c: Option<CellClass>) -> &'static str {
    match c {
        Some(CellClass::Necrotic) => "#9a9a9a",
        Some(CellClass::Living { layer: 1 }) => "#e8141c",
        Some(CellClass::Living { layer: 2 }) => "#e020d0",
        Some(CellClass::Living { layer: 3 }) => "#2a4cff",
        Some(CellClass::Living { layer: 4 }) => "#18d0e8",
        Some(CellClass::Living { .. }) => "#30b040",
        None => "#ffffff",
    }
}

pub(crate) fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The largest `{1, 2, 5} × 10^k` not above `x` (for scale bars and ticks).
pub(crate) fn nice_floor(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(x.log10().floor());
    let m = x / p;
    let k = if m >= 5.0 {
        5.0
    } else if m >= 2.0 {
        2.0
    } else {
        1.0
    };
    k * p
}

/// The classes of the legends, in order, with their labels.
pub(crate) const CLASS_LEGEND: [(Option<CellClass>, &str); 7] = [
    (Some(CellClass::Living { layer: 1 }), "living, layer 1"),
    (Some(CellClass::Living { layer: 2 }), "living, layer 2"),
    (Some(CellClass::Living { layer: 3 }), "living, layer 3"),
    (Some(CellClass::Living { layer: 4 }), "living, layer 4"),
    (Some(CellClass::Living { layer: 5 }), "living, layer ≥ 5"),
    (Some(CellClass::Necrotic), "necrotic"),
    (None, "unknown"),
];

/// Open a picture: the `<svg>` element and a white background.
pub(crate) fn open_svg(s: &mut String, width: f64, height: f64) {
    let _ = writeln!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" \
         viewBox=\"0 0 {width} {height}\" font-family=\"Helvetica, Arial, sans-serif\">"
    );
    let _ = writeln!(
        s,
        "<rect width=\"{width}\" height=\"{height}\" fill=\"white\"/>"
    );
}

/// One legend entry: a swatch of `c`'s colour and its label, with the text's
/// baseline at `ly`; returns the next baseline.
pub(crate) fn legend_swatch(
    s: &mut String,
    lx: f64,
    ly: f64,
    c: Option<CellClass>,
    label: &str,
) -> f64 {
    let _ = writeln!(
        s,
        "<rect x=\"{lx}\" y=\"{:.1}\" width=\"16\" height=\"16\" fill=\"{}\" stroke=\"#303030\" stroke-width=\"0.6\"/>\
         <text x=\"{:.1}\" y=\"{ly:.1}\">{label}</text>",
        ly - 13.0,
        class_colour(c),
        lx + 24.0
    );
    ly + 22.0
}

/// The `key = value` lines of a legend from baseline `ly` on.
pub(crate) fn legend_lines(s: &mut String, lx: f64, mut ly: f64, lines: &[(String, String)]) {
    for (k, v) in lines {
        let _ = writeln!(
            s,
            "<text x=\"{lx}\" y=\"{ly:.1}\">{} = {}</text>",
            escape(k),
            escape(v)
        );
        ly += 20.0;
    }
}

const PLOT: f64 = 600.0; // square drawing area, px
const MARGIN: f64 = 30.0;
const LEGEND_W: f64 = 300.0;

/// Draw a cross-section. `classes` is indexed by cell slot ([`crate::mesh::CellId::idx`]);
/// missing entries count as unknown. `legend` lines (`key`, `value`) are listed
/// under the colour key, followed by the section's `S`.
pub fn cross_section_svg(
    section: &CrossSection,
    classes: &[Option<CellClass>],
    legend: &[(String, String)],
) -> String {
    let plane = &section.plane;
    // Bounds of everything drawn, in plane coordinates.
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    let all = section
        .outline
        .iter()
        .flatten()
        .chain(section.cells.iter().flat_map(|c| c.loops.iter().flatten()));
    for p in all {
        let q = plane.coords(p);
        for k in 0..2 {
            lo[k] = lo[k].min(q[k]);
            hi[k] = hi[k].max(q[k]);
        }
    }
    let empty = !(lo[0].is_finite() && hi[0].is_finite());
    if empty {
        lo = [-1.0, -1.0];
        hi = [1.0, 1.0];
    }
    let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-12);
    let scale = (PLOT - 2.0 * MARGIN) / extent;
    let cx = 0.5 * (lo[0] + hi[0]);
    let cy = 0.5 * (lo[1] + hi[1]);
    let to_px = |p: &crate::mesh::Vec3| -> (f64, f64) {
        let q = plane.coords(p);
        (
            PLOT / 2.0 + (q[0] - cx) * scale,
            PLOT / 2.0 - (q[1] - cy) * scale,
        )
    };
    let width = PLOT + LEGEND_W;
    let n_lines = 7 + legend.len() + 3;
    let height = PLOT.max(40.0 + 22.0 * n_lines as f64);
    let mut s = String::new();
    open_svg(&mut s, width, height);
    s.push_str(&section_body(section, classes, &to_px));
    if empty {
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"18\">the plane misses the tissue</text>",
            PLOT / 2.0,
            PLOT / 2.0
        );
    }
    // Scale bar, about a quarter of the picture.
    let bar = nice_floor(extent / 4.0);
    let (bx, by) = (MARGIN, PLOT - 12.0);
    let _ = writeln!(
        s,
        "<g id=\"scale\"><line x1=\"{bx}\" y1=\"{by}\" x2=\"{:.2}\" y2=\"{by}\" stroke=\"black\" stroke-width=\"3\"/>\
         <text x=\"{bx}\" y=\"{:.1}\" font-size=\"13\">{}</text></g>",
        bx + bar * scale,
        by - 7.0,
        escape(&format!("{bar} (length unit)"))
    );
    // Legend.
    let lx = PLOT + 10.0;
    let mut ly = 30.0;
    s.push_str("<g id=\"legend\" font-size=\"14\">\n");
    // Every class the program colours except "unknown" (a cut is always classed).
    for (c, label) in &CLASS_LEGEND[..6] {
        ly = legend_swatch(&mut s, lx, ly, *c, label);
    }
    let _ = writeln!(
        s,
        "<line x1=\"{lx}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"black\" stroke-width=\"3\"/>\
         <text x=\"{:.1}\" y=\"{ly:.1}\">outline and LNI</text>",
        ly - 5.0,
        lx + 16.0,
        ly - 5.0,
        lx + 24.0
    );
    ly += 30.0;
    let mut lines: Vec<(String, String)> = legend.to_vec();
    lines.push(("cells cut".into(), section.cells.len().to_string()));
    if let Some(sv) = section.reduced_perimeter() {
        lines.push(("S (this section)".into(), format!("{sv:.4}")));
    }
    legend_lines(&mut s, lx, ly, &lines);
    s.push_str("</g>\n</svg>\n");
    s
}

/// The picture of the central section normal to `z` (through the tissue
/// centre), cells classed by `layers` (indexed by cell slot, as
/// [`crate::biology::layers`] returns them) and the proliferative depth `λ`.
pub fn central_section_svg(
    mesh: &crate::mesh::Mesh,
    layers: &[crate::tissue::Layer],
    lambda: u32,
    legend: &[(String, String)],
) -> Result<String, super::SectionError> {
    let section = super::central_section(mesh, crate::mesh::Vec3::z())?;
    Ok(cross_section_svg(
        &section,
        &classes_from_layers(layers, lambda),
        legend,
    ))
}

/// The cut cells filled by class, their outlines, the LNI and the spheroid's
/// outline as SVG elements, with `to_px` mapping a point of the plane to the
/// picture.
pub(crate) fn section_body(
    section: &CrossSection,
    classes: &[Option<CellClass>],
    to_px: &dyn Fn(&crate::mesh::Vec3) -> (f64, f64),
) -> String {
    let class_of = |c: crate::mesh::CellId| classes.get(c.idx()).copied().flatten();
    let path_of = |loops: &[Vec<crate::mesh::Vec3>]| -> String {
        let mut d = String::new();
        for l in loops {
            for (k, p) in l.iter().enumerate() {
                let (x, y) = to_px(p);
                let _ = write!(d, "{}{x:.2} {y:.2} ", if k == 0 { "M" } else { "L" });
            }
            d.push_str("Z ");
        }
        d
    };

    let mut s = String::new();
    s.push_str(
        "<g id=\"cells\" stroke=\"#303030\" stroke-width=\"0.6\" stroke-linejoin=\"round\">\n",
    );
    for c in &section.cells {
        let _ = writeln!(
            s,
            "<path d=\"{}\" fill=\"{}\" fill-rule=\"evenodd\"><title>{}</title></path>",
            path_of(&c.loops),
            class_colour(class_of(c.cell)),
            c.cell
        );
    }
    s.push_str("</g>\n");
    // The LNI: segments of faces between a living and a necrotic cell.
    let necrotic = |c| matches!(class_of(c), Some(CellClass::Necrotic));
    let known = |c| class_of(c).is_some();
    let mut d = String::new();
    for fc in &section.faces {
        if let [crate::mesh::Region::Cell(a), crate::mesh::Region::Cell(b)] = fc.sides {
            if known(a) && known(b) && necrotic(a) != necrotic(b) {
                for [p, q] in &fc.segments {
                    let (x0, y0) = to_px(p);
                    let (x1, y1) = to_px(q);
                    let _ = write!(d, "M{x0:.2} {y0:.2} L{x1:.2} {y1:.2} ");
                }
            }
        }
    }
    if !d.is_empty() {
        let _ = writeln!(
            s,
            "<path id=\"lni\" d=\"{d}\" fill=\"none\" stroke=\"black\" stroke-width=\"2.4\" stroke-linecap=\"round\"/>"
        );
    }
    if !section.outline.is_empty() {
        let _ = writeln!(
            s,
            "<path id=\"outline\" d=\"{}\" fill=\"none\" stroke=\"black\" stroke-width=\"3.2\" stroke-linejoin=\"round\"/>",
            path_of(&section.outline)
        );
    }
    s
}
