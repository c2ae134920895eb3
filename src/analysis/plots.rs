//! Line plots of a run's time series as plain SVG.
//!
//! Hand-written rather than with `plotters`: a few hundred lines give axes with
//! 1–2–5 ticks, a legend, optional error bars and gaps at non-finite values,
//! with byte-for-byte deterministic output, no font handling and no extra
//! compile time.
//!
//! [`read_timeseries`] parses `timeseries.csv` (a header row, then numbers);
//! [`timeseries_svgs`] draws the standard set: cells, `v` and `S`, living and
//! necrotic counts, the event counts and the energy against `t`.

use super::svg::{escape, nice_floor};
use std::fmt::Write as _;
use std::path::Path;

/// A table of numbers with named columns.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeSeries {
    pub columns: Vec<String>,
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
    pub label: String,
    pub colour: String,
    pub points: Vec<(f64, f64)>,
    /// Optional half-widths of error bars, one per point.
    pub errors: Option<Vec<f64>>,
    /// Draw a dot at each point.
    pub markers: bool,
}

impl Series {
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
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

/// Ticks at multiples of a 1–2–5 step covering `[lo, hi]` (about 5 of them).
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let step = nice_floor((hi - lo) / 4.0);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

fn fmt_tick(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if !(1e-3..1e5).contains(&a) {
        format!("{x:.1e}")
    } else {
        let s = format!("{x:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

impl LinePlot {
    /// The plot as an SVG document.
    pub fn to_svg(&self) -> String {
        let (w, h) = (720.0f64, 440.0f64);
        let (l, r, t, b) = (80.0, 20.0, 40.0, 60.0);
        let (pw, ph) = (w - l - r, h - t - b);
        let mut x_lo = f64::INFINITY;
        let mut x_hi = f64::NEG_INFINITY;
        let mut y_lo = f64::INFINITY;
        let mut y_hi = f64::NEG_INFINITY;
        for s in &self.series {
            for (i, &(x, y)) in s.points.iter().enumerate() {
                if !(x.is_finite() && y.is_finite()) {
                    continue;
                }
                let e = s
                    .errors
                    .as_ref()
                    .and_then(|e| e.get(i).copied())
                    .filter(|e| e.is_finite())
                    .unwrap_or(0.0);
                x_lo = x_lo.min(x);
                x_hi = x_hi.max(x);
                y_lo = y_lo.min(y - e);
                y_hi = y_hi.max(y + e);
            }
        }
        let has_data = x_lo.is_finite();
        if !has_data {
            (x_lo, x_hi, y_lo, y_hi) = (0.0, 1.0, 0.0, 1.0);
        }
        let widen = |lo: &mut f64, hi: &mut f64| {
            if *hi - *lo <= 1e-12 * (lo.abs() + hi.abs()).max(1e-300) {
                let d = if *lo == 0.0 { 1.0 } else { 0.05 * lo.abs() };
                *lo -= d;
                *hi += d;
            } else {
                let pad = 0.04 * (*hi - *lo);
                *lo -= pad;
                *hi += pad;
            }
        };
        widen(&mut x_lo, &mut x_hi);
        widen(&mut y_lo, &mut y_hi);
        let px = |x: f64| l + (x - x_lo) / (x_hi - x_lo) * pw;
        let py = |y: f64| t + ph - (y - y_lo) / (y_hi - y_lo) * ph;

        let mut s = String::new();
        let _ = writeln!(
            s,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" \
             font-family=\"Helvetica, Arial, sans-serif\" font-size=\"13\">"
        );
        let _ = writeln!(s, "<rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>");
        let _ = writeln!(
            s,
            "<text x=\"{:.1}\" y=\"24\" text-anchor=\"middle\" font-size=\"16\">{}</text>",
            l + pw / 2.0,
            escape(&self.title)
        );
        // Grid and ticks.
        s.push_str("<g stroke=\"#e0e0e0\" stroke-width=\"1\">\n");
        let xt = ticks(x_lo, x_hi);
        let yt = ticks(y_lo, y_hi);
        for &x in &xt {
            let _ = writeln!(
                s,
                "<line x1=\"{0:.2}\" y1=\"{t}\" x2=\"{0:.2}\" y2=\"{1:.2}\"/>",
                px(x),
                t + ph
            );
        }
        for &y in &yt {
            let _ = writeln!(
                s,
                "<line x1=\"{l}\" y1=\"{0:.2}\" x2=\"{1:.2}\" y2=\"{0:.2}\"/>",
                py(y),
                l + pw
            );
        }
        s.push_str("</g>\n");
        let _ = writeln!(
            s,
            "<rect x=\"{l}\" y=\"{t}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"black\"/>"
        );
        for &x in &xt {
            let _ = writeln!(
                s,
                "<text x=\"{:.2}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
                px(x),
                t + ph + 18.0,
                fmt_tick(x)
            );
        }
        for &y in &yt {
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{:.2}\" text-anchor=\"end\">{}</text>",
                l - 6.0,
                py(y) + 4.0,
                fmt_tick(y)
            );
        }
        let _ = writeln!(
            s,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
            l + pw / 2.0,
            h - 16.0,
            escape(&self.x_label)
        );
        let _ = writeln!(
            s,
            "<text transform=\"translate(18 {:.1}) rotate(-90)\" text-anchor=\"middle\">{}</text>",
            t + ph / 2.0,
            escape(&self.y_label)
        );
        if !has_data {
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"#808080\">no data</text>",
                l + pw / 2.0,
                t + ph / 2.0
            );
        }
        // Series.
        for ser in &self.series {
            let mut d = String::new();
            let mut pen_down = false;
            for &(x, y) in &ser.points {
                if x.is_finite() && y.is_finite() {
                    let _ = write!(
                        d,
                        "{}{:.2} {:.2} ",
                        if pen_down { "L" } else { "M" },
                        px(x),
                        py(y)
                    );
                    pen_down = true;
                } else {
                    pen_down = false;
                }
            }
            let col = escape(&ser.colour);
            if !d.is_empty() {
                let _ = writeln!(
                    s,
                    "<path d=\"{d}\" fill=\"none\" stroke=\"{col}\" stroke-width=\"1.8\" stroke-linejoin=\"round\"/>"
                );
            }
            if let Some(errs) = &ser.errors {
                for (&(x, y), &e) in ser.points.iter().zip(errs) {
                    if x.is_finite() && y.is_finite() && e.is_finite() && e > 0.0 {
                        let _ = writeln!(
                            s,
                            "<line x1=\"{0:.2}\" y1=\"{1:.2}\" x2=\"{0:.2}\" y2=\"{2:.2}\" stroke=\"{col}\"/>",
                            px(x),
                            py(y - e),
                            py(y + e)
                        );
                    }
                }
            }
            if ser.markers {
                for &(x, y) in &ser.points {
                    if x.is_finite() && y.is_finite() {
                        let _ = writeln!(
                            s,
                            "<circle cx=\"{:.2}\" cy=\"{:.2}\" r=\"3\" fill=\"{col}\"/>",
                            px(x),
                            py(y)
                        );
                    }
                }
            }
        }
        // Legend, top left inside the frame.
        if self.series.len() > 1 || self.series.iter().any(|s| !s.label.is_empty()) {
            let chars = self
                .series
                .iter()
                .map(|s| s.label.chars().count())
                .max()
                .unwrap_or(0);
            let _ = writeln!(
                s,
                "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"white\" \
                 fill-opacity=\"0.85\" stroke=\"#c0c0c0\"/>",
                l + 4.0,
                t + 4.0,
                44.0 + 7.5 * chars as f64,
                8.0 + 18.0 * self.series.len() as f64
            );
            let mut ly = t + 18.0;
            for ser in &self.series {
                let _ = writeln!(
                    s,
                    "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{}\" stroke-width=\"2.5\"/>\
                     <text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
                    l + 10.0,
                    ly - 4.0,
                    l + 34.0,
                    ly - 4.0,
                    escape(&ser.colour),
                    l + 40.0,
                    ly,
                    escape(&ser.label)
                );
                ly += 18.0;
            }
        }
        s.push_str("</svg>\n");
        s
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
