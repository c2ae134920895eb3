//! Line plots of a run's time series, drawn with the `plotters` crate as SVG.
//!
//! [`LinePlot::to_svg`] draws into plotters' `SVGBackend::with_string`: a
//! title, axes with plotters' 1–2–5 key points (labels by `fmt_tick`), a
//! light grid, one polyline per series (a non-finite value breaks the line, so
//! each finite run of points is its own polyline), error bars (the point ±
//! its half-width, plotters' `ErrorBar`, whose dot marks the point), dots at
//! the points, and a legend. The axis ranges are chosen here: all finite
//! points with their error bars, padded by 4 %, a degenerate range widened;
//! values beyond ±1e300 count as missing (a pixel axis cannot hold them). The
//! legend goes into the corner of the plot that the fewest curve samples
//! cross. Without any finite point the plot says "no data". The output is
//! deterministic (plotters rounds to whole pixels). Text asks for the generic
//! `sans-serif` family, which the rasterizer ([`super::raster`]) maps to an
//! installed font.
//!
//! [`read_timeseries`] parses `timeseries.csv` (a header row, then numbers);
//! [`timeseries_svgs`] draws the standard set: cells, `v` and `S`, living and
//! necrotic counts, the event counts and the energy against `t`.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// A table of numbers with named columns.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeSeries {
    /// The header's column names, in order.
    pub columns: Vec<String>,
    /// The rows, each as long as `columns` (NaN for an empty or non-numeric field).
    pub rows: Vec<Vec<f64>>,
}

impl TimeSeries {
    /// The values of a named column, if present.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }
}

/// Parse CSV text: a header of column names, then rows of numbers (empty
/// fields, `nan` and non-numeric text such as a status word become NaN).
pub fn parse_timeseries(text: &str, path: &Path) -> Result<TimeSeries, crate::io::InputError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, head)) = lines.next() else {
        return Err(crate::io::InputError::file(
            path,
            "empty file (expected a header row)",
        ));
    };
    let columns: Vec<String> = head.split(',').map(|s| s.trim().to_string()).collect();
    let mut rows = Vec::new();
    for (i, l) in lines {
        let row: Vec<f64> = l
            .split(',')
            .map(|s| s.trim().parse::<f64>().unwrap_or(f64::NAN))
            .collect();
        if row.len() != columns.len() {
            return Err(crate::io::InputError::line(
                path,
                i + 1,
                format!("{} fields, but the header has {}", row.len(), columns.len()),
            ));
        }
        rows.push(row);
    }
    Ok(TimeSeries { columns, rows })
}

/// Read a CSV time series from a file.
pub fn read_timeseries(path: &Path) -> Result<TimeSeries, crate::io::InputError> {
    let text = std::fs::read_to_string(path).map_err(|source| crate::io::InputError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    parse_timeseries(&text, path)
}

/// One line of a plot.
#[derive(Clone, Debug)]
pub struct Series {
    /// The legend's text.
    pub label: String,
    /// `#rrggbb` or `#rgb` (black if neither).
    pub colour: String,
    /// `(x, y)` in drawing order.
    pub points: Vec<(f64, f64)>,
    /// Optional half-widths of error bars, one per point.
    pub errors: Option<Vec<f64>>,
    /// Draw a dot at each point.
    pub markers: bool,
}

impl Series {
    /// A plain line through `points`: no error bars, no markers.
    pub fn line(label: &str, colour: &str, points: Vec<(f64, f64)>) -> Self {
        Series {
            label: label.into(),
            colour: colour.into(),
            points,
            errors: None,
            markers: false,
        }
    }
}

/// A line plot.
#[derive(Clone, Debug)]
pub struct LinePlot {
    /// The title above the plot.
    pub title: String,
    /// The horizontal axis' label.
    pub x_label: String,
    /// The vertical axis' label.
    pub y_label: String,
    /// The lines, drawn in order.
    pub series: Vec<Series>,
}

/// The font family of every plot's text (the rasterizer maps it to an
/// installed font) and the sizes plotters is given (it writes `size / 1.24`
/// as the SVG `font-size`).
pub(crate) const FONT: &str = "sans-serif";
pub(crate) const TITLE_SIZE: f64 = 21.0;
pub(crate) const AXIS_LABEL_SIZE: f64 = 18.0;
pub(crate) const TICK_SIZE: f64 = 16.0;
pub(crate) const LEGEND_SIZE: f64 = 16.0;
/// Grid lines at the labelled ticks, and the light ones between them.
pub(crate) const GRID: RGBColor = RGBColor(0xd8, 0xd8, 0xd8);
pub(crate) const GRID_LIGHT: RGBColor = RGBColor(0xf0, 0xf0, 0xf0);
const NOTE: RGBColor = RGBColor(0x80, 0x80, 0x80);

/// Width and height of a line plot, SVG px.
const LINE_PLOT_SIZE: (u32, u32) = (720, 440);

/// What drawing on plotters' SVG backend can fail with.
pub(crate) type DrawResult = Result<(), DrawingAreaErrorKind<std::io::Error>>;

/// The largest magnitude drawn: beyond it a value counts as missing.
const MAX_ABS: f64 = 1e300;

/// A value that can be placed on an axis.
pub(crate) fn plottable(x: f64) -> bool {
    x.is_finite() && x.abs() <= MAX_ABS
}

/// `#rrggbb` or `#rgb` as a colour; black if the text is neither.
pub(crate) fn parse_colour(s: &str) -> RGBColor {
    let h = s.trim().trim_start_matches('#');
    let digits: Option<Vec<u8>> = if !h.is_ascii() {
        None
    } else if h.len() == 6 {
        (0..3)
            .map(|i| u8::from_str_radix(&h[2 * i..2 * i + 2], 16).ok())
            .collect()
    } else if h.len() == 3 {
        h.chars()
            .map(|c| c.to_digit(16).map(|d| (d * 17) as u8))
            .collect()
    } else {
        None
    };
    match digits {
        Some(d) => RGBColor(d[0], d[1], d[2]),
        None => BLACK,
    }
}

/// A tick label: up to 4 decimals without trailing zeros, or `1.5e7` style
/// outside `[1e-3, 1e5)`.
pub(crate) fn fmt_tick(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if !(1e-3..1e5).contains(&a) {
        format!("{x:.1e}")
    } else {
        let s = format!("{x:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".into()
        } else {
            s.to_string()
        }
    }
}

/// Draw with `draw` on a fresh SVG of `size` px and return the document. If
/// plotters reports an error (it cannot on a string backend with the ranges
/// used here), the result is a picture that names the error.
pub(crate) fn render_svg(
    size: (u32, u32),
    draw: impl for<'a> Fn(&DrawingArea<SVGBackend<'a>, Shift>) -> DrawResult,
) -> String {
    let mut svg = String::new();
    let result = {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw(&root).and_then(|()| root.present())
    };
    match result {
        Ok(()) => svg,
        Err(e) => {
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
                let _ = root.fill(&WHITE);
                let _ = root.draw(&Text::new(
                    format!("cannot draw this plot: {e}"),
                    (10, 20),
                    (FONT, TICK_SIZE),
                ));
                let _ = root.present();
            }
            svg
        }
    }
}

/// Widen `[lo, hi]` by 4 % each side, or around a single value.
fn pad(lo: f64, hi: f64) -> (f64, f64) {
    if hi - lo <= 1e-12 * lo.abs().max(hi.abs()) {
        let d = if lo.abs() < 1e-200 {
            1.0
        } else {
            0.05 * lo.abs()
        };
        (lo - d, hi + d)
    } else {
        let p = 0.04 * (hi - lo);
        (lo - p, hi + p)
    }
}

/// The runs of consecutive plottable points.
fn finite_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut pen_down = false;
    for &(x, y) in points {
        if plottable(x) && plottable(y) {
            if !pen_down {
                runs.push(Vec::new());
            }
            if let Some(r) = runs.last_mut() {
                r.push((x, y));
            }
            pen_down = true;
        } else {
            pen_down = false;
        }
    }
    runs
}

impl LinePlot {
    /// The plottable points and their error bars' extent, `((x_lo, x_hi), (y_lo, y_hi))`.
    fn data_range(&self) -> Option<((f64, f64), (f64, f64))> {
        let mut r: Option<((f64, f64), (f64, f64))> = None;
        for s in &self.series {
            for (i, &(x, y)) in s.points.iter().enumerate() {
                if !(plottable(x) && plottable(y)) {
                    continue;
                }
                let e = s
                    .errors
                    .as_ref()
                    .and_then(|e| e.get(i).copied())
                    .filter(|&e| plottable(e))
                    .unwrap_or(0.0)
                    .abs();
                let (lo, hi) = ((y - e).max(-MAX_ABS), (y + e).min(MAX_ABS));
                r = Some(match r {
                    None => ((x, x), (lo, hi)),
                    Some(((a, b), (c, d))) => ((a.min(x), b.max(x)), (c.min(lo), d.max(hi))),
                });
            }
        }
        r
    }

    /// The legend corner that the fewest samples of the curves fall into
    /// (ties: upper left, upper right, lower left, lower right). The legend
    /// is taken to cover `fx × fy` of the plot.
    fn legend_corner(&self, x: (f64, f64), y: (f64, f64)) -> SeriesLabelPosition {
        let chars = self
            .series
            .iter()
            .map(|s| s.label.chars().count())
            .max()
            .unwrap_or(0) as f64;
        let fx = ((50.0 + 7.0 * chars) / 600.0).min(0.9);
        let fy = ((12.0 + 20.0 * self.series.len() as f64) / 330.0).min(0.9);
        // Each corner as (left?, top?).
        let corners = [
            (true, true, SeriesLabelPosition::UpperLeft),
            (false, true, SeriesLabelPosition::UpperRight),
            (true, false, SeriesLabelPosition::LowerLeft),
            (false, false, SeriesLabelPosition::LowerRight),
        ];
        let mut counts = [0usize; 4];
        for s in &self.series {
            for run in finite_runs(&s.points) {
                // The points and 8 samples along each segment.
                let samples = run.windows(2).flat_map(|w| {
                    (0..8).map(move |k| {
                        let t = k as f64 / 8.0;
                        (
                            w[0].0 + t * (w[1].0 - w[0].0),
                            w[0].1 + t * (w[1].1 - w[0].1),
                        )
                    })
                });
                for (px, py) in samples.chain(run.last().copied()) {
                    let u = (px - x.0) / (x.1 - x.0);
                    let v = (py - y.0) / (y.1 - y.0);
                    for (k, (left, top, _)) in corners.iter().enumerate() {
                        let in_x = if *left { u <= fx } else { u >= 1.0 - fx };
                        let in_y = if *top { v >= 1.0 - fy } else { v <= fy };
                        if in_x && in_y {
                            counts[k] += 1;
                        }
                    }
                }
            }
        }
        let best = (0..4).min_by_key(|&k| counts[k]).unwrap_or(0);
        corners[best].2.clone()
    }

    /// The plot as an SVG document.
    pub fn to_svg(&self) -> String {
        render_svg(LINE_PLOT_SIZE, |root| self.draw(root))
    }

    fn draw(&self, root: &DrawingArea<SVGBackend<'_>, Shift>) -> DrawResult {
        root.fill(&WHITE)?;
        let range = self.data_range();
        let ((x_lo, x_hi), (y_lo, y_hi)) = match range {
            Some((x, y)) => (pad(x.0, x.1), pad(y.0, y.1)),
            None => ((0.0, 1.0), (0.0, 1.0)),
        };
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, TITLE_SIZE))
            .margin(14)
            .x_label_area_size(48)
            .y_label_area_size(78)
            .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .x_labels(10)
            .y_labels(10)
            .max_light_lines(4)
            .x_label_formatter(&|x| fmt_tick(*x))
            .y_label_formatter(&|y| fmt_tick(*y))
            .label_style((FONT, TICK_SIZE))
            .axis_desc_style((FONT, AXIS_LABEL_SIZE))
            .bold_line_style(GRID)
            .light_line_style(GRID_LIGHT)
            .draw()?;
        let frame = chart.plotting_area();
        frame.draw(&Rectangle::new([(x_lo, y_lo), (x_hi, y_hi)], BLACK))?;
        if range.is_none() {
            frame.draw(&Text::new(
                "no data",
                (0.5 * (x_lo + x_hi), 0.5 * (y_lo + y_hi)),
                TextStyle::from((FONT, AXIS_LABEL_SIZE))
                    .color(&NOTE)
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            ))?;
        }
        for ser in &self.series {
            let colour = parse_colour(&ser.colour);
            let line = colour.stroke_width(2);
            let curve = chart.draw_series(
                finite_runs(&ser.points)
                    .into_iter()
                    .map(|run| PathElement::new(run, line)),
            )?;
            if !ser.label.is_empty() {
                curve.label(ser.label.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3))
                });
            }
            let error = |i: usize| {
                ser.errors
                    .as_ref()
                    .and_then(|e| e.get(i).copied())
                    .filter(|&e| plottable(e) && e > 0.0)
            };
            let points = || {
                ser.points
                    .iter()
                    .enumerate()
                    .filter(|(_, &(x, y))| plottable(x) && plottable(y))
            };
            let bar_style = if ser.markers {
                colour.filled().stroke_width(1)
            } else {
                colour.stroke_width(1)
            };
            chart.draw_series(points().filter_map(|(i, &(x, y))| {
                let e = error(i)?;
                Some(ErrorBar::new_vertical(
                    x,
                    (y - e).max(-MAX_ABS),
                    y,
                    (y + e).min(MAX_ABS),
                    bar_style,
                    6,
                ))
            }))?;
            if ser.markers {
                chart.draw_series(
                    points()
                        .filter(|(i, _)| error(*i).is_none())
                        .map(|(_, &p)| Circle::new(p, 3, colour.filled())),
                )?;
            }
        }
        if self.series.iter().any(|s| !s.label.is_empty()) {
            chart
                .configure_series_labels()
                .position(self.legend_corner((x_lo, x_hi), (y_lo, y_hi)))
                .margin(10)
                .label_font((FONT, LEGEND_SIZE))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(0xc0, 0xc0, 0xc0))
                .draw()?;
        }
        Ok(())
    }
}

/// The standard plots of a run's time series as `(file name, SVG)` pairs:
/// `cells.svg`, `shape.svg` (`v` and `S`), `living_necrotic.svg`,
/// `events.svg` (divisions, I→H, H→I) and `energy.svg`. A plot whose columns
/// are all missing is left out; `t` is required.
pub fn timeseries_svgs(ts: &TimeSeries) -> Result<Vec<(String, String)>, String> {
    let t = ts
        .column("t")
        .ok_or_else(|| "the time series has no 't' column".to_string())?;
    let series = |name: &str, label: &str, colour: &str| -> Option<Series> {
        let y = ts.column(name)?;
        Some(Series::line(
            label,
            colour,
            t.iter().copied().zip(y).collect(),
        ))
    };
    // (file, title, y label, [(column, label, colour)]).
    type Spec<'a> = (&'a str, &'a str, &'a str, Vec<(&'a str, &'a str, &'a str)>);
    let specs: [Spec; 5] = [
        (
            "cells.svg",
            "Cell count",
            "cells",
            vec![("cells", "cells", "#1f4fb4")],
        ),
        (
            "shape.svg",
            "Reduced volume v and reduced perimeter S",
            "v, S",
            vec![
                ("v", "v (reduced volume)", "#1f4fb4"),
                ("S", "S (reduced perimeter)", "#d0402a"),
                ("S6_mean", "S, mean of 6 sections", "#2ca02c"),
            ],
        ),
        (
            "living_necrotic.svg",
            "Living and necrotic cells",
            "cells",
            vec![
                ("living", "living", "#e8141c"),
                ("necrotic", "necrotic", "#707070"),
            ],
        ),
        (
            "events.svg",
            "Events (cumulative)",
            "count",
            vec![
                ("divisions", "divisions", "#1f4fb4"),
                ("i_to_h", "I→H", "#2ca02c"),
                ("h_to_i", "H→I", "#d0402a"),
            ],
        ),
        (
            "energy.svg",
            "Energy",
            "W",
            vec![("energy", "energy", "#1f4fb4")],
        ),
    ];
    let mut out = Vec::new();
    for (file, title, y_label, cols) in specs {
        let series: Vec<Series> = cols
            .iter()
            .filter_map(|(c, label, colour)| series(c, label, colour))
            .collect();
        if series.is_empty() {
            continue;
        }
        let plot = LinePlot {
            title: title.into(),
            x_label: "t".into(),
            y_label: y_label.into(),
            series,
        };
        out.push((file.to_string(), plot.to_svg()));
    }
    Ok(out)
}

/// Read `csv` and write the standard plots ([`timeseries_svgs`]) into `out_dir`
/// (atomically), each as SVG with its PNG beside it; returns the SVG files.
pub fn write_timeseries_plots(
    csv: &Path,
    out_dir: &Path,
) -> Result<Vec<std::path::PathBuf>, crate::io::InputError> {
    use super::raster::{write_svg_and_png, PictureError, PNG_SCALE};
    let ts = read_timeseries(csv)?;
    let plots = timeseries_svgs(&ts).map_err(|m| crate::io::InputError::file(csv, m))?;
    let mut out = Vec::with_capacity(plots.len());
    for (name, svg) in plots {
        let p = out_dir.join(name);
        write_svg_and_png(&p, &svg, PNG_SCALE).map_err(|e| match e {
            PictureError::Io { file, source } => crate::io::InputError::Io { file, source },
            PictureError::Raster { file, source } => {
                crate::io::InputError::file(&file, source.to_string())
            }
        })?;
        out.push(p);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Polylines (curves, legend swatches) and lines (error-bar parts) in a colour.
    fn polylines(svg: &str, colour: &str) -> usize {
        svg.matches(&format!(
            "<polyline fill=\"none\" opacity=\"1\" stroke=\"{colour}\""
        ))
        .count()
    }
    fn lines(svg: &str, colour: &str) -> usize {
        svg.matches(&format!("<line opacity=\"1\" stroke=\"{colour}\""))
            .count()
    }

    fn plot(series: Vec<Series>) -> LinePlot {
        LinePlot {
            title: "T <1>".into(),
            x_label: "time t".into(),
            y_label: "value y".into(),
            series,
        }
    }

    #[test]
    fn one_polyline_per_finite_run_and_a_legend_entry_per_series() {
        let a = Series::line("alpha", "#1f4fb4", vec![(0.0, 1.0), (1.0, 2.0), (2.0, 1.5)]);
        let b = Series::line(
            "beta & co",
            "#d0402a",
            vec![(0.0, 3.0), (1.0, f64::NAN), (2.0, 2.0), (3.0, 2.5)],
        );
        let svg = plot(vec![a, b]).to_svg();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        // curve + legend line; the NaN splits beta into two polylines
        assert_eq!(polylines(&svg, "#1F4FB4"), 2);
        assert_eq!(polylines(&svg, "#D0402A"), 3);
        for text in ["T &lt;1&gt;", "time t", "value y", "alpha", "beta &amp; co"] {
            assert_eq!(
                svg.matches(&format!("\n{text}\n</text>")).count(),
                1,
                "{text}"
            );
        }
        assert!(svg.contains("font-family=\"sans-serif\""));
        assert!(!svg.contains("no data") && !svg.contains("NaN"));
        assert_eq!(svg, plot(plot_series_again()).to_svg(), "deterministic");
        assert!(crate::analysis::raster::svg_to_png(&svg, 1.0).is_ok());
    }

    fn plot_series_again() -> Vec<Series> {
        vec![
            Series::line("alpha", "#1f4fb4", vec![(0.0, 1.0), (1.0, 2.0), (2.0, 1.5)]),
            Series::line(
                "beta & co",
                "#d0402a",
                vec![(0.0, 3.0), (1.0, f64::NAN), (2.0, 2.0), (3.0, 2.5)],
            ),
        ]
    }

    #[test]
    fn error_bars_where_the_error_is_positive_and_dots_at_the_other_points() {
        let mut s = Series::line(
            "m",
            "#2ca02c",
            vec![(1.0, 1.0), (2.0, 2.0), (3.0, 1.0), (4.0, 3.0)],
        );
        s.errors = Some(vec![0.5, 0.0, f64::NAN, 0.25]);
        s.markers = true;
        let svg = plot(vec![s.clone()]).to_svg();
        // An error bar is three lines (stem and two caps) and a dot.
        assert_eq!(lines(&svg, "#2CA02C"), 3 * 2);
        assert_eq!(svg.matches("<circle").count(), 4);
        assert_eq!(polylines(&svg, "#2CA02C"), 2);
        s.errors = None;
        s.markers = false;
        let plain = plot(vec![s]).to_svg();
        assert_eq!(lines(&plain, "#2CA02C"), 0);
        assert_eq!(plain.matches("<circle").count(), 0);
    }

    #[test]
    fn empty_and_hostile_data_do_not_panic() {
        let nan = Series::line("nan", "#000", vec![(f64::NAN, 1.0), (1.0, f64::INFINITY)]);
        for series in [vec![], vec![nan.clone()]] {
            let svg = plot(series).to_svg();
            assert!(svg.contains("\nno data\n"), "{svg}");
            assert!(crate::analysis::raster::svg_to_png(&svg, 1.0).is_ok());
        }
        // A legend entry even for a series without points.
        assert!(plot(vec![nan]).to_svg().contains("\nnan\n"));
        let extremes: [&[(f64, f64)]; 6] = [
            &[(0.0, 1e300), (1.0, -1e300)],
            &[(0.0, f64::MAX), (1.0, -f64::MAX), (2.0, 1.0)],
            &[(0.0, 1e-320), (1.0, 1e-320)],
            &[(1e-310, 0.0), (2e-310, 1.0)],
            &[(5.0, 5.0)],
            &[(1e15, 1.0), (1e15 + 1.0, 2.0)],
        ];
        for pts in extremes {
            let mut s = Series::line("x", "nonsense", pts.to_vec());
            s.errors = Some(vec![f64::MAX; pts.len()]);
            s.markers = true;
            let svg = plot(vec![s]).to_svg();
            assert!(svg.trim_end().ends_with("</svg>"), "{pts:?}");
            assert!(!svg.contains("cannot draw"), "{pts:?}");
        }
    }

    #[test]
    fn colours_and_tick_labels() {
        assert_eq!(parse_colour("#1f4fb4"), RGBColor(0x1f, 0x4f, 0xb4));
        assert_eq!(parse_colour("#f08"), RGBColor(0xff, 0x00, 0x88));
        assert_eq!(parse_colour("aé€"), BLACK);
        assert_eq!(parse_colour("#12345g"), BLACK);
        assert_eq!(fmt_tick(0.0), "0");
        assert_eq!(fmt_tick(0.30000000000000004), "0.3");
        assert_eq!(fmt_tick(-2.5), "-2.5");
        assert_eq!(fmt_tick(-0.00001), "-1.0e-5");
        assert_eq!(fmt_tick(250000.0), "2.5e5");
    }
}
