//! `spheroid movie`: an animated movie of a run, drawn from its snapshots.
//!
//! **Frames.** One frame per snapshot listed in the run's `snapshots.pvd`, in
//! order. Each frame is an SVG picture rasterized by [`super::raster`] and holds
//! a header (the time, the cell count and the parameters that shape a spheroid),
//! one panel per view and the colour legend below them:
//!
//! * `outside`: the whole tissue ([`super::view3d`], [`View::default`]: the
//!   camera, perspective and light of the still pictures);
//! * `cut`: the cells whose centre lies below the tissue centre's `z`;
//! * `section`: the central section normal to `analysis.section_normal`, as
//!   the still cross-section ([`super::svg`]), with its `S` and a scale bar;
//! * `all`: the three side by side, in that order.
//!
//! The colours are the stills' ([`super::svg::class_colour`], Lambert shading
//! in 3D).
//!
//! **Fixed camera and scale.** Before drawing, every snapshot is read once to
//! fix a frame over the whole movie: the centre `c*` is the last readable
//! snapshot's tissue centre, the radius `R* = max_i (|c_i − c*| + r_i)` with
//! `c_i` and `r_i` snapshot `i`'s centre and largest vertex distance from it, so
//! every snapshot fits. The 3D views look at `c*` from `6 R*`
//! ([`super::view3d::render_framed`]) and the section is drawn at the same scale
//! (pixels per length unit in the plane through the centre), centred on `c*`:
//! the spheroid grows in a still frame.
//!
//! **GIF.** Every frame is mapped to one fixed 256-colour palette: a grey ramp
//! (background, text, outlines, necrotic cells), each living class colour at 36
//! shading levels from 10% to 100% (the Lambert shades and their blends with the
//! dark outlines) and three tints toward white (anti-aliased silhouettes). Each
//! pixel takes the nearest palette colour (Euclidean RGB, the lowest index on a
//! tie); there is no dithering, so the file depends only on the pixels and the
//! same run gives the same bytes. Frames are shown `100 / fps` hundredths of a
//! second each, the last one at least 1.5 s, and the movie loops.
//!
//! **MP4.** When an `ffmpeg` executable is on the `PATH` the same RGB frames
//! are piped to it and encoded as H.264 (`libx264`, `yuv420p`, CRF 20) beside
//! the GIF; otherwise, or if `ffmpeg` fails, the report says why and only the
//! GIF is written.
//!
//! **Damaged runs.** A snapshot that is missing, does not parse, fails
//! validation or cannot be drawn is skipped with a warning naming the file;
//! no frame is ever drawn from a damaged state. A run with no snapshot listed,
//! or none readable, is an error (bad input); a run with one snapshot gives a
//! one-frame movie.

use super::raster::{self, RasterError};
use super::svg::{class_colour, escape, nice_floor, CellClass};
use super::view3d::{self, Frame, Part, View, ViewError};
use crate::io::config::Config;
use crate::mesh::{Mesh, Vec3};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Which views a movie shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MovieView {
    /// The whole tissue from outside.
    Outside,
    /// The cells below the centre.
    Cut,
    /// The central section.
    Section,
    /// The three side by side.
    #[default]
    All,
}

impl MovieView {
    /// The name used on the command line and in the default file name.
    pub fn name(self) -> &'static str {
        match self {
            MovieView::Outside => "outside",
            MovieView::Cut => "cut",
            MovieView::Section => "section",
            MovieView::All => "all",
        }
    }

    fn panels(self) -> &'static [Panel] {
        match self {
            MovieView::Outside => &[Panel::Outside],
            MovieView::Cut => &[Panel::Cut],
            MovieView::Section => &[Panel::Section],
            MovieView::All => &[Panel::Outside, Panel::Cut, Panel::Section],
        }
    }
}

impl std::str::FromStr for MovieView {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "outside" => Ok(MovieView::Outside),
            "cut" => Ok(MovieView::Cut),
            "section" => Ok(MovieView::Section),
            "all" => Ok(MovieView::All),
            _ => Err(format!("'{s}': expected one of outside, cut, section, all")),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Panel {
    Outside,
    Cut,
    Section,
}

/// How a movie is made.
#[derive(Clone, Debug, PartialEq)]
pub struct MovieOptions {
    /// The view or views drawn side by side in each frame.
    pub view: MovieView,
    /// Frames per second, 1 to 100.
    pub fps: u32,
    /// Side of one view's square panel, px (64 to 2000).
    pub size: u32,
    /// The GIF's path; `None`: `RUN/movie_<view>.gif`. The MP4 goes beside
    /// it, with the extension `.mp4`.
    pub out: Option<PathBuf>,
    /// Also write an MP4 when `ffmpeg` is on the `PATH`.
    pub mp4: bool,
}

impl Default for MovieOptions {
    fn default() -> Self {
        MovieOptions {
            view: MovieView::All,
            fps: 10,
            size: 360,
            out: None,
            mp4: true,
        }
    }
}

/// What a movie came out as.
#[derive(Clone, Debug, PartialEq)]
pub struct MovieReport {
    /// The GIF written.
    pub gif: PathBuf,
    /// Its size, bytes.
    pub gif_bytes: u64,
    /// The MP4, when one was written.
    pub mp4: Option<PathBuf>,
    /// Why there is no MP4 (no `ffmpeg` on the `PATH`, or its error).
    pub mp4_note: Option<String>,
    /// Frames written: one per snapshot that could be drawn.
    pub frames: usize,
    /// Frame width, px.
    pub width: u32,
    /// Frame height, px.
    pub height: u32,
    /// One line per skipped snapshot, naming its file.
    pub warnings: Vec<String>,
    /// Wall time, s.
    pub seconds: f64,
}

/// Why no movie was made.
#[derive(Debug, thiserror::Error)]
pub enum MovieError {
    /// Bad input: the folder, its configuration or its snapshot list.
    #[error("{}: {msg}", file.display())]
    Input {
        /// The file at fault.
        file: PathBuf,
        /// What is wrong with it.
        msg: String,
    },
    /// An option out of range.
    #[error("{0}")]
    Option(String),
    /// A frame could not be drawn (not the snapshot's fault).
    #[error("{0}")]
    Draw(String),
    /// An output could not be written.
    #[error("{}: cannot write: {source}", file.display())]
    Write {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

impl MovieError {
    /// Whether the error is the input's (exit code 2) rather than the machine's.
    pub fn is_input(&self) -> bool {
        matches!(self, MovieError::Input { .. } | MovieError::Option(_))
    }
}

/// The part of a frame above the panels: two or three lines of text.
const LINE_H: f64 = 20.0;
const LEGEND_ROW: f64 = 22.0;
/// Margin of the 3D views inside their panel (as [`view3d::render`]'s).
const VIEW_MARGIN: f64 = 24.0;

/// The layout of every frame of a movie (the same for all of them).
#[derive(Clone, Debug, PartialEq)]
struct Layout {
    panels: Vec<Panel>,
    size: f64,
    header: f64,
    /// The legend's entries with their positions `(x, baseline y)`.
    legend: Vec<(LegendEntry, f64, f64)>,
    width: u32,
    height: u32,
}

#[derive(Clone, Debug, PartialEq)]
enum LegendEntry {
    Class(Option<CellClass>, &'static str),
    Lines,
}

impl Layout {
    fn new(view: MovieView, size: u32, lambda: u32) -> Layout {
        let panels = view.panels().to_vec();
        let size = size as f64;
        let width = panels.len() as f64 * size;
        let header = 12.0 + LINE_H * if panels.len() == 1 { 3.0 } else { 2.0 };
        let mut entries: Vec<LegendEntry> = super::svg::CLASS_LEGEND[..5]
            .iter()
            .filter(|(c, _)| match c {
                Some(CellClass::Living { layer }) => *layer <= lambda,
                _ => false,
            })
            .map(|&(c, l)| LegendEntry::Class(c, l))
            .collect();
        entries.push(LegendEntry::Class(Some(CellClass::Necrotic), "necrotic"));
        if panels.contains(&Panel::Section) {
            entries.push(LegendEntry::Lines);
        }
        // Flow the entries into rows (text width estimated at 7 px a character).
        let mut legend = Vec::new();
        let (mut x, mut y) = (10.0, 18.0);
        for e in entries {
            let label = match &e {
                LegendEntry::Class(_, l) => *l,
                LegendEntry::Lines => "outline and LNI",
            };
            let w = 24.0 + 7.0 * label.chars().count() as f64 + 18.0;
            if x > 10.0 && x + w > width {
                x = 10.0;
                y += LEGEND_ROW;
            }
            legend.push((e, x, y));
            x += w;
        }
        let height = header + size + y + 10.0;
        let even = |v: f64| {
            let n = v.ceil() as u32;
            n + n % 2
        };
        Layout {
            panels,
            size,
            header,
            legend,
            width: even(width),
            height: even(height),
        }
    }
}

/// The fixed frame of a movie and the snapshots it can draw.
#[derive(Clone, Debug, PartialEq)]
pub struct RunFrame {
    /// The camera and scale that hold the tissue of every snapshot.
    pub frame: Frame,
    /// `(time, file)` of the readable snapshots, in order.
    pub snapshots: Vec<(f64, String)>,
    /// One line per unreadable snapshot.
    pub warnings: Vec<String>,
}

/// The run's configuration (`DIR/config.toml`).
pub fn run_config(dir: &Path) -> Result<Config, MovieError> {
    let file = dir.join("config.toml");
    let text = std::fs::read_to_string(&file).map_err(|e| MovieError::Input {
        file: file.clone(),
        msg: format!("cannot read: {e} (is this a run's folder?)"),
    })?;
    Config::from_toml_str(&text, &file.display().to_string()).map_err(|e| MovieError::Input {
        file,
        msg: e.to_string(),
    })
}

/// The run's snapshot list (`DIR/snapshots.pvd`); an empty list is an error.
pub fn run_snapshots(dir: &Path) -> Result<Vec<(f64, String)>, MovieError> {
    let file = dir.join("snapshots.pvd");
    let snaps = crate::io::output::read_pvd(&file).map_err(|e| MovieError::Input {
        file: file.clone(),
        msg: match e {
            crate::io::InputError::Io { source, .. } => {
                format!("cannot read: {source} (is this a run's folder?)")
            }
            e => e.to_string(),
        },
    })?;
    if snaps.is_empty() {
        return Err(MovieError::Input {
            file,
            msg: "lists no snapshot: nothing to draw".into(),
        });
    }
    Ok(snaps)
}

/// Read every snapshot once and fix the camera and scale (see the module
/// docs); `progress(k, n, file)` after each.
pub fn fix_frame(
    dir: &Path,
    snaps: &[(f64, String)],
    mut progress: impl FnMut(usize, usize, &str),
) -> Result<RunFrame, MovieError> {
    let mut good = Vec::new();
    let mut warnings = Vec::new();
    let mut balls: Vec<(Vec3, f64)> = Vec::new();
    for (k, (t, file)) in snaps.iter().enumerate() {
        match crate::io::vtu::read(&dir.join(file)) {
            Ok(m) if m.n_cells() > 0 => {
                let c = crate::geometry::tissue_centre(&m);
                let r = m
                    .vertices()
                    .map(|v| (m.pos(v) - c).norm())
                    .fold(0.0, f64::max);
                if c.iter().all(|x| x.is_finite()) && r.is_finite() && r > 0.0 {
                    balls.push((c, r));
                    good.push((*t, file.clone()));
                } else {
                    warnings.push(format!("{file}: skipped: the tissue has no finite extent"));
                }
            }
            Ok(_) => warnings.push(format!("{file}: skipped: the snapshot has no cells")),
            Err(e) => warnings.push(format!("{file}: skipped: {e}")),
        }
        progress(k + 1, snaps.len(), file);
    }
    let Some(&(centre, _)) = balls.last() else {
        return Err(MovieError::Input {
            file: dir.join("snapshots"),
            msg: format!(
                "none of the {} snapshots can be read ({})",
                snaps.len(),
                warnings.first().map_or("", |w| w.as_str())
            ),
        });
    };
    let radius = balls
        .iter()
        .map(|(c, r)| (c - centre).norm() + r)
        .fold(0.0, f64::max);
    Ok(RunFrame {
        frame: Frame { centre, radius },
        snapshots: good,
        warnings,
    })
}

fn header_lines(config: &Config, m: &Mesh, time: f64, panels: usize) -> Vec<String> {
    let first = format!("t = {time:.1} τ · {} cells", m.n_cells());
    let mech = format!(
        "Γ = {} · Γ_LNI = {} · λ = {}",
        config.mechanics.gamma_surface,
        short(config.mechanics.gamma_lni),
        config.proliferation.lambda
    );
    let rest = format!(
        "{} profile · σ = {} · seed {}",
        format!("{:?}", config.proliferation.profile).to_lowercase(),
        config.activity.sigma,
        config.seed
    );
    if panels == 1 {
        vec![first, mech, rest]
    } else {
        vec![first, format!("{mech} · {rest}")]
    }
}

/// A number with at most four decimals, trailing zeros dropped (`1/9` →
/// `0.1111`, `9` → `9`).
fn short(x: f64) -> String {
    let s = format!("{x:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The pixels per length unit of every panel: the 3D views' (their ball of
/// radius `R*` fills the panel less its margin, in perspective from `6 R*`).
fn panel_scale(size: f64, frame: &Frame) -> f64 {
    let view = View::default();
    let r = match view.perspective {
        Some(k) => frame.radius * k / (k * k - 1.0).sqrt(),
        None => frame.radius,
    };
    (size - 2.0 * VIEW_MARGIN) / (2.0 * r)
}

/// Why one snapshot cannot be drawn.
#[derive(Debug, thiserror::Error)]
enum FrameError {
    #[error("{0}")]
    View(#[from] ViewError),
    #[error("{0}")]
    Section(#[from] super::SectionError),
}

/// The SVG of one frame.
fn frame_svg(
    m: &Mesh,
    config: &Config,
    time: f64,
    layout: &Layout,
    frame: &Frame,
) -> Result<String, FrameError> {
    let lambda = config.proliferation.lambda;
    let layers = crate::biology::layers(m);
    let classes = super::svg::classes_from_layers(&layers, lambda);
    let p = layout.size;
    let (w, h) = (layout.width as f64, layout.height as f64);
    let mut s = String::with_capacity(1 << 20);
    super::svg::open_svg(&mut s, w, h);
    s.push_str("<g id=\"header\">\n");
    for (k, line) in header_lines(config, m, time, layout.panels.len())
        .iter()
        .enumerate()
    {
        let (size, weight) = if k == 0 { (17, "bold") } else { (13, "normal") };
        let _ = writeln!(
            s,
            "<text x=\"10\" y=\"{:.1}\" font-size=\"{size}\" font-weight=\"{weight}\">{}</text>",
            6.0 + LINE_H * (k + 1) as f64,
            escape(line)
        );
    }
    s.push_str("</g>\n");
    let scale = panel_scale(p, frame);
    for (k, panel) in layout.panels.iter().enumerate() {
        let x0 = k as f64 * p;
        let _ = writeln!(
            s,
            "<g id=\"panel_{}\" transform=\"translate({x0} {})\">",
            match panel {
                Panel::Outside => "outside",
                Panel::Cut => "cut",
                Panel::Section => "section",
            },
            layout.header
        );
        let caption = match panel {
            Panel::Outside | Panel::Cut => {
                let view = View {
                    size: p,
                    ..View::default()
                };
                let part = match panel {
                    Panel::Outside => Part::Whole,
                    _ => Part::lower_half(m),
                };
                let r = view3d::render_framed(m, &classes, part, &view, frame)?;
                s.push_str(&r.faces_group());
                match panel {
                    Panel::Outside => "outside".to_string(),
                    _ => "cut away: the cells below the centre".to_string(),
                }
            }
            Panel::Section => {
                let normal = config.analysis.unit_section_normal();
                let sec = super::central_section(m, normal)?;
                let c = sec.plane.coords(&frame.centre);
                let to_px = |x: &Vec3| {
                    let q = sec.plane.coords(x);
                    (
                        p / 2.0 + (q[0] - c[0]) * scale,
                        p / 2.0 - (q[1] - c[1]) * scale,
                    )
                };
                s.push_str(&super::svg::section_body(&sec, &classes, &to_px));
                // Scale bar, about a fifth of the panel.
                let bar = nice_floor(0.2 * p / scale);
                let (bx, by) = (14.0, p - 12.0);
                let _ = writeln!(
                    s,
                    "<line x1=\"{bx}\" y1=\"{by}\" x2=\"{:.2}\" y2=\"{by}\" stroke=\"black\" stroke-width=\"3\"/>\
                     <text x=\"{bx}\" y=\"{:.1}\" font-size=\"12\">{}</text>",
                    bx + bar * scale,
                    by - 7.0,
                    escape(&format!("{bar} (length unit)"))
                );
                let [nx, ny, nz] = config.analysis.section_normal;
                let sv = sec
                    .reduced_perimeter()
                    .map_or("empty".to_string(), |v| format!("S = {v:.3}"));
                format!("central section ⊥ ({nx}, {ny}, {nz}), {sv}")
            }
        };
        let _ = writeln!(
            s,
            "<text x=\"10\" y=\"18\" font-size=\"13\">{}</text>\n</g>",
            escape(&caption)
        );
    }
    let ly0 = layout.header + p;
    s.push_str("<g id=\"legend\" font-size=\"12\">\n");
    for (e, x, y) in &layout.legend {
        let y = ly0 + y;
        match e {
            LegendEntry::Class(c, label) => {
                let _ = writeln!(
                    s,
                    "<rect x=\"{x}\" y=\"{:.1}\" width=\"16\" height=\"16\" fill=\"{}\" stroke=\"#303030\" stroke-width=\"0.6\"/>\
                     <text x=\"{:.1}\" y=\"{y:.1}\">{label}</text>",
                    y - 13.0,
                    class_colour(*c),
                    x + 22.0
                );
            }
            LegendEntry::Lines => {
                let _ = writeln!(
                    s,
                    "<line x1=\"{x}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"black\" stroke-width=\"3\"/>\
                     <text x=\"{:.1}\" y=\"{y:.1}\">outline and LNI</text>",
                    y - 5.0,
                    x + 16.0,
                    y - 5.0,
                    x + 22.0
                );
            }
        }
    }
    s.push_str("</g>\n</svg>\n");
    Ok(s)
}

/// The fixed palette of the GIFs (see the module docs), 256 colours.
pub fn palette() -> Vec<[u8; 3]> {
    let mut p: Vec<[u8; 3]> = Vec::with_capacity(256);
    for k in 0..48u32 {
        let g = ((255 * k + 23) / 47) as u8;
        p.push([g; 3]);
    }
    for hex in ["#202020", "#303030", "#9a9a9a"] {
        p.push(hex_rgb(hex));
    }
    for layer in 1..=5 {
        let base = hex_rgb(class_colour(Some(CellClass::Living { layer })));
        for k in 0..36 {
            let s = 0.10 + 0.90 * k as f64 / 35.0;
            p.push(base.map(|b| (b as f64 * s).round() as u8));
        }
        for t in [0.25, 0.5, 0.75] {
            p.push(base.map(|b| (b as f64 + (255.0 - b as f64) * t).round() as u8));
        }
    }
    while p.len() < 256 {
        p.push([255; 3]);
    }
    p
}

fn hex_rgb(s: &str) -> [u8; 3] {
    let h = |k: usize| u8::from_str_radix(&s[1 + 2 * k..3 + 2 * k], 16).unwrap_or(0);
    [h(0), h(1), h(2)]
}

/// Nearest-colour mapping to a fixed palette, remembered per colour.
struct Quantizer {
    palette: Vec<[u8; 3]>,
    cache: HashMap<[u8; 3], u8>,
}

impl Quantizer {
    fn new(palette: Vec<[u8; 3]>) -> Self {
        Quantizer {
            palette,
            cache: HashMap::new(),
        }
    }
    fn index(&mut self, c: [u8; 3]) -> u8 {
        if let Some(&i) = self.cache.get(&c) {
            return i;
        }
        let d = |p: &[u8; 3]| -> i32 {
            (0..3)
                .map(|k| (p[k] as i32 - c[k] as i32).pow(2))
                .sum::<i32>()
        };
        let mut best = (i32::MAX, 0usize);
        for (i, p) in self.palette.iter().enumerate() {
            let e = d(p);
            if e < best.0 {
                best = (e, i);
            }
        }
        let i = best.1 as u8;
        self.cache.insert(c, i);
        i
    }
    fn map(&mut self, rgb: &[u8]) -> Vec<u8> {
        rgb.chunks_exact(3)
            .map(|c| self.index([c[0], c[1], c[2]]))
            .collect()
    }
}

/// The first `ffmpeg` executable on the `PATH`.
pub fn find_ffmpeg() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join("ffmpeg"))
        .find(|p| p.is_file())
}

/// An `ffmpeg` process encoding piped RGB frames to H.264.
struct Mp4 {
    child: std::process::Child,
    tmp: PathBuf,
    out: PathBuf,
}

impl Mp4 {
    fn start(ffmpeg: &Path, out: &Path, w: u32, h: u32, fps: u32) -> std::io::Result<Mp4> {
        let name = out
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let tmp = out.with_file_name(format!(".{name}.tmp.mp4"));
        let child = std::process::Command::new(ffmpeg)
            .args(["-hide_banner", "-loglevel", "error", "-y"])
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24"])
            .args(["-video_size", &format!("{w}x{h}")])
            .args(["-framerate", &fps.to_string(), "-i", "-"])
            .args(["-c:v", "libx264", "-pix_fmt", "yuv420p", "-crf", "20"])
            .args(["-movflags", "+faststart"])
            .arg(&tmp)
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()?;
        Ok(Mp4 {
            child,
            tmp,
            out: out.to_path_buf(),
        })
    }
    fn frame(&mut self, rgb: &[u8]) -> std::io::Result<()> {
        use std::io::Write;
        match self.child.stdin.as_mut() {
            Some(s) => s.write_all(rgb),
            None => Err(std::io::Error::other("ffmpeg's input is closed")),
        }
    }
    /// Finish: the MP4's path, or why there is none.
    fn finish(mut self) -> Result<PathBuf, String> {
        drop(self.child.stdin.take());
        let out = self.child.wait_with_output().map_err(|e| e.to_string())?;
        if !out.status.success() {
            let _ = std::fs::remove_file(&self.tmp);
            let msg = String::from_utf8_lossy(&out.stderr);
            return Err(format!(
                "ffmpeg failed ({}): {}",
                out.status,
                msg.trim().lines().last().unwrap_or("")
            ));
        }
        std::fs::rename(&self.tmp, &self.out).map_err(|e| e.to_string())?;
        Ok(self.out)
    }
    fn abort(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_file(&self.tmp);
    }
}

/// Make the movie of the run in `dir` (see the module docs).
/// `progress(done, total, what)` is called after each snapshot read and each
/// frame drawn (`total` is twice the snapshot count).
pub fn make_movie(
    dir: &Path,
    opts: &MovieOptions,
    mut progress: impl FnMut(usize, usize, &str),
) -> Result<MovieReport, MovieError> {
    let start = Instant::now();
    if !(1..=100).contains(&opts.fps) {
        return Err(MovieError::Option(format!(
            "--fps: {} is out of range (1 to 100 frames per second)",
            opts.fps
        )));
    }
    if !(64..=2000).contains(&opts.size) {
        return Err(MovieError::Option(format!(
            "--size: {} is out of range (64 to 2000 px per view)",
            opts.size
        )));
    }
    if !dir.is_dir() {
        return Err(MovieError::Input {
            file: dir.to_path_buf(),
            msg: "not a run's folder (no such folder)".into(),
        });
    }
    let config = run_config(dir)?;
    let snaps = run_snapshots(dir)?;
    let n = snaps.len();
    let RunFrame {
        frame,
        snapshots,
        mut warnings,
    } = fix_frame(dir, &snaps, |k, _, f| progress(k, 2 * n, f))?;
    let layout = Layout::new(opts.view, opts.size, config.proliferation.lambda);
    let (w, h) = (layout.width, layout.height);
    if w > u16::MAX as u32 || h > u16::MAX as u32 {
        return Err(MovieError::Option(format!(
            "the frame, {w} × {h} px, is too large for a GIF"
        )));
    }
    let gif_path = opts
        .out
        .clone()
        .unwrap_or_else(|| dir.join(format!("movie_{}.gif", opts.view.name())));
    let mp4_path = gif_path.with_extension("mp4");
    let (mut mp4, mut mp4_note) = match (opts.mp4, find_ffmpeg()) {
        (false, _) => (None, Some("not asked for".to_string())),
        (true, None) => (
            None,
            Some("no ffmpeg on the PATH: the GIF only".to_string()),
        ),
        (true, Some(ff)) => match Mp4::start(&ff, &mp4_path, w, h, opts.fps) {
            Ok(m) => (Some(m), None),
            Err(e) => (None, Some(format!("{}: cannot start: {e}", ff.display()))),
        },
    };

    let pal = palette();
    let flat: Vec<u8> = pal.iter().flatten().copied().collect();
    let mut q = Quantizer::new(pal);
    let mut bytes = Vec::new();
    let gif_err = |e: gif::EncodingError| MovieError::Write {
        file: gif_path.clone(),
        source: std::io::Error::other(e.to_string()),
    };
    let mut frames = 0;
    {
        let mut enc = gif::Encoder::new(&mut bytes, w as u16, h as u16, &flat).map_err(gif_err)?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
        let delay = (100 / opts.fps).max(1) as u16;
        // Encoded one behind, so the last frame can be held longer.
        let mut pending: Option<Vec<u8>> = None;
        for (k, (t, file)) in snapshots.iter().enumerate() {
            let drawn = crate::io::vtu::read(&dir.join(file))
                .map_err(|e| e.to_string())
                .and_then(|m| {
                    frame_svg(&m, &config, *t, &layout, &frame).map_err(|e| e.to_string())
                });
            match drawn {
                Err(e) => warnings.push(format!("{file}: skipped: {e}")),
                Ok(svg) => {
                    let (fw, fh, rgb) = raster::svg_to_rgb(&svg, 1.0)
                        .map_err(|e: RasterError| MovieError::Draw(format!("{file}: {e}")))?;
                    if (fw, fh) != (w, h) {
                        return Err(MovieError::Draw(format!(
                            "{file}: the frame came out {fw} × {fh} px, not {w} × {h}"
                        )));
                    }
                    if let Some(m) = mp4.as_mut() {
                        if let Err(e) = m.frame(&rgb) {
                            mp4_note = Some(format!("ffmpeg stopped: {e}"));
                            if let Some(m) = mp4.take() {
                                m.abort();
                            }
                        }
                    }
                    if let Some(prev) = pending.replace(q.map(&rgb)) {
                        write_frame(&mut enc, prev, w, h, delay).map_err(gif_err)?;
                    }
                    frames += 1;
                }
            }
            progress(n + k + 1 + (n - snapshots.len()), 2 * n, file);
        }
        match pending {
            Some(last) => write_frame(&mut enc, last, w, h, delay.max(150)).map_err(gif_err)?,
            None => {
                if let Some(m) = mp4.take() {
                    m.abort();
                }
                return Err(MovieError::Input {
                    file: dir.join("snapshots"),
                    msg: format!("none of the {n} snapshots can be drawn"),
                });
            }
        }
    }
    crate::io::write_durably(&gif_path, &bytes).map_err(|source| MovieError::Write {
        file: gif_path.clone(),
        source,
    })?;
    let mp4 = match mp4.map(Mp4::finish) {
        Some(Ok(p)) => Some(p),
        Some(Err(e)) => {
            mp4_note = Some(e);
            None
        }
        None => None,
    };
    Ok(MovieReport {
        gif: gif_path,
        gif_bytes: bytes.len() as u64,
        mp4,
        mp4_note,
        frames,
        width: w,
        height: h,
        warnings,
        seconds: start.elapsed().as_secs_f64(),
    })
}

fn write_frame<W: std::io::Write>(
    enc: &mut gif::Encoder<W>,
    indices: Vec<u8>,
    w: u32,
    h: u32,
    delay: u16,
) -> Result<(), gif::EncodingError> {
    let frame = gif::Frame {
        width: w as u16,
        height: h as u16,
        buffer: std::borrow::Cow::Owned(indices),
        delay,
        ..gif::Frame::default()
    };
    enc.write_frame(&frame)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_palette_has_256_colours_and_the_flat_class_colours_exactly() {
        let p = palette();
        assert_eq!(p.len(), 256);
        for (c, _) in super::super::svg::CLASS_LEGEND {
            let rgb = hex_rgb(class_colour(c));
            assert!(p.contains(&rgb), "{rgb:?}");
        }
        let mut q = Quantizer::new(p.clone());
        assert_eq!(p[q.index([255, 255, 255]) as usize], [255; 3]);
        assert_eq!(p[q.index([0, 0, 0]) as usize], [0; 3]);
        // A shaded layer-1 red maps to a red within a few levels.
        let shaded = [(0xe8 as f64 * 0.6) as u8, (0x14 as f64 * 0.6) as u8, 7];
        let got = p[q.index(shaded) as usize];
        assert!((got[0] as i32 - shaded[0] as i32).abs() <= 4, "{got:?}");
    }

    #[test]
    fn layouts_fit_their_legend_and_have_even_sides() {
        for view in [
            MovieView::Outside,
            MovieView::Cut,
            MovieView::Section,
            MovieView::All,
        ] {
            for lambda in [1, 3, 8] {
                let l = Layout::new(view, 200, lambda);
                assert_eq!(l.width % 2, 0);
                assert_eq!(l.height % 2, 0);
                assert_eq!(l.width, 200 * view.panels().len() as u32);
                let classes = l
                    .legend
                    .iter()
                    .filter(|(e, _, _)| matches!(e, LegendEntry::Class(..)))
                    .count();
                assert_eq!(classes, lambda.min(5) as usize + 1);
            }
        }
        assert_eq!("cut".parse::<MovieView>(), Ok(MovieView::Cut));
        assert!("inside".parse::<MovieView>().is_err());
    }
}
