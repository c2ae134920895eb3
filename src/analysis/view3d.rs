//! A 3D picture of the tissue: its faces projected onto the screen, flat-shaded
//! and drawn back to front (the painter's algorithm), as SVG.
//!
//! **What is drawn.** The *shown* cells are all cells ([`Part::Whole`]) or those
//! whose centre (vertex mean) lies strictly on the negative side of a plane
//! ([`Part::CutAway`], by default `z < z_c` through the tissue centre), so the
//! interior's layers show. A face of a shown cell `c` is a candidate when the
//! region on its other side is not shown (the exterior or a hidden cell). Its
//! outward normal is `N = Σ_c a_f`, with `a_f` the fan vector area of
//! [`crate::geometry::face_area_vector`] and `Σ_c` the face's sign in `c`.
//!
//! **Back-face culling.** With `e` the unit vector from the scene toward the
//! viewer (orthographic) or `e = (C − x_f)/|C − x_f|` from the face centre `x_f`
//! to the camera `C` (perspective), a candidate is kept only when
//! `N̂ · e > 10⁻⁹`: faces seen edge-on or from behind are dropped. The shown
//! cells form a union of closed surfaces, so every kept face is a front face of
//! that union; where the union is not convex a front face may still be hidden
//! by a nearer one, which the drawing order resolves.
//!
//! **Drawing order.** Faces are sorted by the depth of their centre along the
//! view direction (the distance to the camera in perspective), farthest first,
//! ties by face handle, and painted in that order. Face polygons are small
//! compared with the tissue, so this centroid order is right almost everywhere;
//! where two faces' depth ranges interleave the order can err by a sliver.
//!
//! **Shading.** Lambert: the class colour ([`super::svg::class_colour`]) times
//! `k_a + (1 − k_a) max(0, N̂ · ℓ)` for a fixed light direction `ℓ`; thin dark
//! outlines show the faces.
//!
//! **Projection.** The screen frame is `r = normalize(up × e)`, `s = e × r`.
//! Orthographic: `(x·r, x·s)`. Perspective with the camera at
//! `C = c + D e` (`c` the tissue centre, `D` a multiple of the tissue's radius
//! `R` about `c`): `(D/δ) ((x − c)·r, (x − c)·s)` with `δ = (C − x)·e` the depth,
//! so the plane through `c` has the orthographic scale. The picture is framed
//! on all of the tissue's vertices, so the whole and cut-away views of a state
//! share one scale.

use super::svg::{
    class_colour, escape, legend_lines, legend_swatch, open_svg, CellClass, CLASS_LEGEND,
};
use crate::geometry::{cell_centre, face_area_vector, face_centre, tissue_centre};
use crate::mesh::{CellId, FaceId, Mesh, Region, Vec3};
use std::fmt::Write as _;

/// How the tissue is looked at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// From the tissue toward the viewer (normalised on use).
    pub eye: Vec3,
    /// Roughly the screen's up direction (replaced by another axis when
    /// parallel to `eye`).
    pub up: Vec3,
    /// `None`: orthographic. `Some(k)`: perspective from the distance `k R`
    /// (`k > 1`, `R` the tissue's radius about its centre).
    pub perspective: Option<f64>,
    /// Toward the light (normalised on use).
    pub light: Vec3,
    /// Side of the square drawing area, px.
    pub size: f64,
}

impl Default for View {
    /// From above the `xz` diagonal, 50° above the `xy` plane, with `z` up, a
    /// mild perspective, lit from the viewer's upper left.
    fn default() -> Self {
        let (az, el) = (-60f64.to_radians(), 50f64.to_radians());
        let eye = Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
        let up = Vec3::z();
        let right = up.cross(&eye).normalize();
        View {
            eye,
            up,
            perspective: Some(6.0),
            light: eye + 0.6 * eye.cross(&right) - 0.5 * right,
            size: 700.0,
        }
    }
}

/// Which cells are shown.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Part {
    /// Every cell: the tissue's outside.
    Whole,
    /// The cells whose centre has `(x − point)·normal < 0`.
    CutAway {
        /// A point of the cutting plane.
        point: Vec3,
        /// Its normal, pointing away from the shown half (not necessarily unit).
        normal: Vec3,
    },
}

impl Part {
    /// The cut-away keeping the half `z < z_c` of the cells, `z_c` the tissue centre's.
    pub fn lower_half(mesh: &Mesh) -> Part {
        Part::CutAway {
            point: tissue_centre(mesh),
            normal: Vec3::z(),
        }
    }
}

/// Why a view cannot be drawn.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ViewError {
    /// [`View::eye`], [`View::up`] or [`View::light`] is zero or not finite.
    #[error("the view direction, up direction and light must be finite and non-zero")]
    BadDirection,
    /// [`View::perspective`]'s `k`, not finite or at most 1.
    #[error("the perspective distance must be finite and more than 1 tissue radius, not {0}")]
    BadPerspective(f64),
    /// [`View::size`], not finite or below 16 px.
    #[error("the picture size must be finite and at least 16 px, not {0}")]
    BadSize(f64),
    /// A vertex position is not finite.
    #[error("the tissue has a vertex at a non-finite position")]
    NonFinite,
    /// [`Part::CutAway`]'s point or normal is not finite, or the normal is zero.
    #[error("the cut-away plane needs a finite point and a non-zero finite normal")]
    BadPlane,
    /// A [`Frame`] with a non-finite centre or a radius not positive and finite.
    #[error("a fixed frame needs a finite centre and a positive finite radius")]
    BadFrame,
}

/// One visible face on the screen.
#[derive(Clone, Debug, PartialEq)]
pub struct Polygon {
    /// The face drawn.
    pub face: FaceId,
    /// The shown cell the face belongs to.
    pub cell: CellId,
    /// That cell's class, which picks the colour (`None`: no layer).
    pub class: Option<CellClass>,
    /// The outward unit normal (out of `cell`).
    pub normal: Vec3,
    /// Screen points, px, `y` down.
    pub points: Vec<[f64; 2]>,
    /// Depth of the face centre: larger is farther.
    pub depth: f64,
    /// The shaded fill colour.
    pub fill: [u8; 3],
}

/// A rendered view: the visible faces in drawing order (back to front).
#[derive(Clone, Debug, PartialEq)]
pub struct Render {
    /// The visible faces, farthest first.
    pub polygons: Vec<Polygon>,
    /// Side of the square drawing area, px.
    pub size: f64,
    /// Length of one tissue unit on the screen at the tissue centre, px.
    pub scale: f64,
}

const AMBIENT: f64 = 0.35;
const MARGIN: f64 = 24.0;

fn unit(v: Vec3) -> Option<Vec3> {
    let n = v.norm();
    (n.is_finite() && n > 0.0).then(|| v / n)
}

/// `#rrggbb` to bytes (the palette of [`class_colour`]).
fn hex_rgb(s: &str) -> [u8; 3] {
    let h = |k: usize| {
        s.get(1 + 2 * k..3 + 2 * k)
            .and_then(|x| u8::from_str_radix(x, 16).ok())
            .unwrap_or(0)
    };
    [h(0), h(1), h(2)]
}

/// A camera and scale fixed from outside, e.g. over the frames of a movie:
/// the camera looks at `centre` (from `k · radius` in perspective) and the
/// picture holds the ball of `radius` about `centre`, whatever the tissue's
/// own extent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// The point looked at (`ℓ`).
    pub centre: Vec3,
    /// The radius of the ball the picture holds (`ℓ`).
    pub radius: f64,
}

/// Render the visible faces of `mesh` (classes indexed by cell slot), framed
/// on the tissue's own vertices.
pub fn render(
    mesh: &Mesh,
    classes: &[Option<CellClass>],
    part: Part,
    view: &View,
) -> Result<Render, ViewError> {
    render_in(mesh, classes, part, view, None)
}

/// [`render`] with the camera and scale of `frame` (a ball of radius
/// `frame.radius` about `frame.centre` fills the picture; in perspective its
/// silhouette, `R D / √(D² − R²)` at the distance `D = k R`).
pub fn render_framed(
    mesh: &Mesh,
    classes: &[Option<CellClass>],
    part: Part,
    view: &View,
    frame: &Frame,
) -> Result<Render, ViewError> {
    if !(frame.centre.iter().all(|x| x.is_finite())
        && frame.radius.is_finite()
        && frame.radius > 0.0)
    {
        return Err(ViewError::BadFrame);
    }
    render_in(mesh, classes, part, view, Some(frame))
}

fn render_in(
    mesh: &Mesh,
    classes: &[Option<CellClass>],
    part: Part,
    view: &View,
    frame: Option<&Frame>,
) -> Result<Render, ViewError> {
    let eye = unit(view.eye).ok_or(ViewError::BadDirection)?;
    let light = unit(view.light).ok_or(ViewError::BadDirection)?;
    let up0 = unit(view.up).ok_or(ViewError::BadDirection)?;
    if !(view.size.is_finite() && view.size >= 16.0) {
        return Err(ViewError::BadSize(view.size));
    }
    let up = if up0.cross(&eye).norm() > 1e-6 {
        up0
    } else if eye.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let right = up.cross(&eye).normalize();
    let screen_up = eye.cross(&right);

    if !mesh
        .vertices()
        .all(|v| mesh.pos(v).iter().all(|x| x.is_finite()))
    {
        return Err(ViewError::NonFinite);
    }
    let (centre, radius) = match frame {
        Some(f) => (f.centre, f.radius),
        None => {
            let centre = tissue_centre(mesh);
            let radius = mesh
                .vertices()
                .map(|v| (mesh.pos(v) - centre).norm())
                .fold(0.0, f64::max);
            (centre, radius)
        }
    };
    let camera = match view.perspective {
        None => None,
        Some(k) if k.is_finite() && k > 1.0 => Some(centre + eye * (k * radius.max(1e-12))),
        Some(k) => return Err(ViewError::BadPerspective(k)),
    };
    // Screen coordinates in tissue units (before fitting) and depth.
    let project = |x: &Vec3| -> ([f64; 2], f64) {
        let d = x - centre;
        match camera {
            None => ([d.dot(&right), d.dot(&screen_up)], -d.dot(&eye)),
            Some(cam) => {
                let dist = (cam - x).dot(&eye);
                let k = (cam - centre).dot(&eye) / dist.max(1e-12);
                ([k * d.dot(&right), k * d.dot(&screen_up)], (cam - x).norm())
            }
        }
    };

    let shown: Vec<bool> = match part {
        Part::Whole => {
            let mut s = vec![false; mesh.cell_capacity()];
            for c in mesh.cells() {
                s[c.idx()] = true;
            }
            s
        }
        Part::CutAway { point, normal } => {
            let n = unit(normal).ok_or(ViewError::BadPlane)?;
            if !point.iter().all(|x| x.is_finite()) {
                return Err(ViewError::BadPlane);
            }
            let mut s = vec![false; mesh.cell_capacity()];
            for c in mesh.cells() {
                s[c.idx()] = (cell_centre(mesh, c) - point).dot(&n) < 0.0;
            }
            s
        }
    };
    let is_shown = |r: Region| matches!(r, Region::Cell(c) if shown.get(c.idx()) == Some(&true));

    let mut polygons = Vec::new();
    for c in mesh.cells().filter(|&c| shown[c.idx()]) {
        let class = classes.get(c.idx()).copied().flatten();
        let base = hex_rgb(class_colour(class));
        for &(f, sign) in mesh.cell_faces(c) {
            if mesh.other_region(f, Region::Cell(c)).is_none_or(is_shown) {
                continue;
            }
            let Some(normal) = unit(face_area_vector(mesh, f).1 * sign.f()) else {
                continue;
            };
            let xf = face_centre(mesh, f);
            let toward_viewer = match camera {
                None => eye,
                Some(cam) => unit(cam - xf).unwrap_or(eye),
            };
            if normal.dot(&toward_viewer) <= 1e-9 {
                continue;
            }
            let shade = AMBIENT + (1.0 - AMBIENT) * normal.dot(&light).max(0.0);
            let fill = base.map(|b| (b as f64 * shade).round().clamp(0.0, 255.0) as u8);
            let points = mesh
                .face_vertices(f)
                .iter()
                .map(|&v| project(&mesh.pos(v)).0)
                .collect();
            polygons.push(Polygon {
                face: f,
                cell: c,
                class,
                normal,
                points,
                depth: project(&xf).1,
                fill,
            });
        }
    }
    polygons.sort_by(|a, b| b.depth.total_cmp(&a.depth).then(a.face.cmp(&b.face)));

    // Fit every vertex of the tissue into the square (or the frame's ball,
    // centred on the screen: its centre projects to the origin).
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    if let Some(f) = frame {
        let r = match view.perspective {
            Some(k) => f.radius * k / (k * k - 1.0).sqrt(),
            None => f.radius,
        };
        lo = [-r; 2];
        hi = [r; 2];
    }
    for v in mesh.vertices().filter(|_| frame.is_none()) {
        let (q, _) = project(&mesh.pos(v));
        for k in 0..2 {
            lo[k] = lo[k].min(q[k]);
            hi[k] = hi[k].max(q[k]);
        }
    }
    if !(lo[0].is_finite() && hi[0].is_finite()) {
        lo = [-1.0; 2];
        hi = [1.0; 2];
    }
    let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-12);
    let scale = (view.size - 2.0 * MARGIN) / extent;
    let (mx, my) = (0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]));
    for p in &mut polygons {
        for q in &mut p.points {
            *q = [
                view.size / 2.0 + (q[0] - mx) * scale,
                view.size / 2.0 - (q[1] - my) * scale,
            ];
        }
    }
    Ok(Render {
        polygons,
        size: view.size,
        scale,
    })
}

const LEGEND_W: f64 = 280.0;

impl Render {
    /// The picture as SVG: the faces, the `title` (one or more lines), a key
    /// to the classes drawn and the `legend` lines (`key = value`).
    pub fn to_svg(&self, title: &str, legend: &[(String, String)]) -> String {
        let width = self.size + LEGEND_W;
        let height = self
            .size
            .max(60.0 + 22.0 * (8 + legend.len() + title.lines().count()) as f64);
        let mut s = String::new();
        open_svg(&mut s, width, height);
        s.push_str(&self.faces_group());
        let lx = self.size + 10.0;
        let mut ly = 30.0;
        s.push_str("<g id=\"legend\" font-size=\"14\">\n");
        for line in title.lines() {
            let _ = writeln!(
                s,
                "<text x=\"{lx}\" y=\"{ly}\" font-size=\"16\">{}</text>",
                escape(line)
            );
            ly += 20.0;
        }
        ly += 10.0;
        for (c, label) in CLASS_LEGEND {
            let present = self
                .polygons
                .iter()
                .any(|p| class_colour(p.class) == class_colour(c));
            if present {
                ly = legend_swatch(&mut s, lx, ly, c, label);
            }
        }
        ly += 10.0;
        let mut lines = legend.to_vec();
        lines.push(("faces drawn".into(), self.polygons.len().to_string()));
        legend_lines(&mut s, lx, ly, &lines);
        s.push_str("</g>\n</svg>\n");
        s
    }

    /// The faces as an SVG group (`<g id="faces">`), in picture coordinates.
    pub fn faces_group(&self) -> String {
        let mut s = String::with_capacity(64 * self.polygons.len() + 128);
        s.push_str(
            "<g id=\"faces\" stroke=\"#202020\" stroke-width=\"0.5\" stroke-linejoin=\"round\">\n",
        );
        for p in &self.polygons {
            let mut d = String::with_capacity(16 * p.points.len());
            for (k, q) in p.points.iter().enumerate() {
                let _ = write!(
                    d,
                    "{}{:.2} {:.2} ",
                    if k == 0 { "M" } else { "L" },
                    q[0],
                    q[1]
                );
            }
            let [r, g, b] = p.fill;
            let _ = writeln!(s, "<path d=\"{d}Z\" fill=\"#{r:02x}{g:02x}{b:02x}\"/>");
        }
        s.push_str("</g>\n");
        s
    }
}

/// The two standard views of a tissue as SVG, `[("view3d", whole),
/// ("view3d_cut", lower half z < z_c)]`, from the default [`View`], cells
/// classed by `layers` (by slot) and `λ`.
pub fn standard_views(
    mesh: &Mesh,
    layers: &[crate::tissue::Layer],
    lambda: u32,
    legend: &[(String, String)],
) -> Result<[(&'static str, String); 2], ViewError> {
    standard_views_framed(mesh, layers, lambda, legend, None)
}

/// [`standard_views`] with the camera and scale of `frame` when given (the
/// frames of a movie, and `analyze`'s per-snapshot views, share one).
pub fn standard_views_framed(
    mesh: &Mesh,
    layers: &[crate::tissue::Layer],
    lambda: u32,
    legend: &[(String, String)],
    frame: Option<&Frame>,
) -> Result<[(&'static str, String); 2], ViewError> {
    let classes = super::svg::classes_from_layers(layers, lambda);
    let view = View::default();
    let draw = |part| match frame {
        Some(f) => render_framed(mesh, &classes, part, &view, f),
        None => render(mesh, &classes, part, &view),
    };
    let whole = draw(Part::Whole)?;
    let cut = draw(Part::lower_half(mesh))?;
    Ok([
        ("view3d", whole.to_svg("the spheroid", legend)),
        (
            "view3d_cut",
            cut.to_svg(
                "cut away: the cells whose\ncentre is below the tissue's",
                legend,
            ),
        ),
    ])
}
