//! Grouped bar charts with error bars (the study's Γ comparison), drawn with
//! the `plotters` crate as SVG.
//!
//! Groups run along the x axis (labelled at their centres); within a group one
//! bar per series, in the series' colour; a bar's whisker is its half-width
//! error. The y axis starts at 0 when every bar is non-negative and the
//! smallest is below half the largest, otherwise just below the lowest
//! whisker, so differences between values near 1 (such as `S`) stay visible;
//! the axis is labelled either way. The legend stands right of the plot.
//! Values beyond ±1e300 count as missing, like `NaN`; without any value the
//! chart says "no data".

use crate::analysis::plots::{
    fmt_tick, parse_colour, plottable, render_svg, DrawResult, AXIS_LABEL_SIZE, FONT, GRID,
    GRID_LIGHT, LEGEND_SIZE, TICK_SIZE, TITLE_SIZE,
};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One series of bars: a value (and error) per group; `NaN` leaves a gap.
#[derive(Clone, Debug)]
pub struct BarSeries {
    /// The legend's text.
    pub label: String,
    /// `#rrggbb` or `#rgb` (black if neither).
    pub colour: String,
    /// One value per group.
    pub values: Vec<f64>,
    /// One half-width error per group (0, `NaN` or missing: no whisker).
    pub errors: Vec<f64>,
}

/// A grouped bar chart.
#[derive(Clone, Debug)]
pub struct BarChart {
    /// The title above the chart.
    pub title: String,
    /// The horizontal axis' label.
    pub x_label: String,
    /// The vertical axis' label.
    pub y_label: String,
    /// The groups' labels, left to right.
    pub groups: Vec<String>,
    /// The series, one bar each per group, in this order within a group.
    pub series: Vec<BarSeries>,
}

/// Width and height of a chart, and the width of the legend column, SVG px.
const SIZE: (u32, u32) = (760, 460);
const LEGEND_WIDTH: u32 = 200;
/// The whiskers' colour (not black, so that they can be told from the axes).
pub const WHISKER: RGBColor = RGBColor(0x20, 0x20, 0x20);

/// The x axis of `n` groups: `[0, n]`, one unit per group, with its key
/// points (ticks and labels) at the group centres `g + ½`.
struct GroupAxis(usize);

impl Ranged for GroupAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let n = self.0.max(1) as f64;
        limit.0 + (value / n * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            (0..self.0).map(|g| g as f64 + 0.5).collect()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        0.0..self.0.max(1) as f64
    }
}

fn nice_step(span: f64) -> f64 {
    let raw = (span / 5.0).max(1e-12);
    let p = 10f64.powf(raw.log10().floor());
    let m = raw / p;
    p * if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    }
}

impl BarChart {
    /// The bar of series `j` in group `g`: its value and its (non-negative,
    /// possibly zero) error, if the value can be drawn.
    fn bar(&self, j: usize, g: usize) -> Option<(f64, f64)> {
        let s = self.series.get(j)?;
        let v = *s.values.get(g)?;
        if !plottable(v) {
            return None;
        }
        let e = s
            .errors
            .get(g)
            .copied()
            .filter(|&e| plottable(e) && e > 0.0)
            .unwrap_or(0.0);
        Some((v, e))
    }

    fn bars(&self) -> impl Iterator<Item = (usize, usize, f64, f64)> + '_ {
        (0..self.series.len()).flat_map(move |j| {
            (0..self.groups.len()).filter_map(move |g| self.bar(j, g).map(|(v, e)| (j, g, v, e)))
        })
    }

    /// The y axis `[y0, y1]` (see the module doc), or `None` without bars.
    fn y_range(&self) -> Option<(f64, f64)> {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        let mut min_bar = f64::INFINITY;
        for (_, _, v, e) in self.bars() {
            lo = lo.min(v - e);
            hi = hi.max(v + e);
            min_bar = min_bar.min(v);
        }
        if !lo.is_finite() {
            return None;
        }
        let base = if lo >= 0.0 && min_bar < 0.5 * hi {
            0.0
        } else {
            lo - 0.1 * (hi - lo).max(1e-9 * lo.abs().max(1.0))
        };
        let step = nice_step(hi - base);
        let y0 = (base / step).floor() * step;
        let y1 = ((hi / step).ceil() * step).max(y0 + step);
        Some((y0, y1))
    }

    /// The chart as an SVG document.
    pub fn to_svg(&self) -> String {
        render_svg(SIZE, |root| self.draw(root))
    }

    fn draw(&self, root: &DrawingArea<SVGBackend<'_>, Shift>) -> DrawResult {
        root.fill(&WHITE)?;
        let (plot, legend) = root.split_horizontally(SIZE.0 - LEGEND_WIDTH);
        let range = self.y_range();
        let (y0, y1) = range.unwrap_or((0.0, 1.0));
        let ng = self.groups.len().max(1) as f64;
        // The title above the chart, apart from the top tick label.
        let plot = plot
            .margin(10, 0, 0, 0)
            .titled(&self.title, (FONT, TITLE_SIZE))?;
        let mut chart = ChartBuilder::on(&plot)
            .margin(14)
            .margin_top(16)
            .x_label_area_size(52)
            .y_label_area_size(78)
            .build_cartesian_2d(GroupAxis(self.groups.len()), y0..y1)?;
        let group_label = |x: &f64| {
            let g = (x - 0.5).round();
            if g >= 0.0 {
                self.groups.get(g as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .y_labels(10)
            .max_light_lines(4)
            .x_label_formatter(&group_label)
            .y_label_formatter(&|y| fmt_tick(*y))
            .label_style((FONT, TICK_SIZE))
            .axis_desc_style((FONT, AXIS_LABEL_SIZE))
            .bold_line_style(GRID)
            .light_line_style(GRID_LIGHT)
            .draw()?;
        if range.is_none() {
            chart.plotting_area().draw(&Text::new(
                "no data",
                (0.5 * ng, 0.5 * (y0 + y1)),
                TextStyle::from((FONT, AXIS_LABEL_SIZE))
                    .color(&RGBColor(0x80, 0x80, 0x80))
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            ))?;
        }
        // Bar j of a group fills 90 % of its slot; the slots fill the middle 80 %.
        let slot = 0.8 / self.series.len().max(1) as f64;
        let left = |j: usize, g: usize| g as f64 + 0.1 + j as f64 * slot;
        for (j, s) in self.series.iter().enumerate() {
            let colour = parse_colour(&s.colour);
            chart.draw_series(self.bars().filter(|b| b.0 == j).map(|(_, g, v, _)| {
                let x = left(j, g);
                Rectangle::new(
                    [(x, y0), (x + 0.9 * slot, v.clamp(y0, y1))],
                    colour.filled(),
                )
            }))?;
        }
        // Whiskers: one polyline each, the lower cap, the stem, the upper cap.
        chart.draw_series(self.bars().filter(|b| b.3 > 0.0).map(|(j, g, v, e)| {
            let cx = left(j, g) + 0.45 * slot;
            let cap = 0.2 * slot;
            let (a, b) = ((v - e).clamp(y0, y1), (v + e).clamp(y0, y1));
            PathElement::new(
                vec![
                    (cx - cap, a),
                    (cx + cap, a),
                    (cx, a),
                    (cx, b),
                    (cx - cap, b),
                    (cx + cap, b),
                ],
                WHISKER.stroke_width(1),
            )
        }))?;
        chart
            .plotting_area()
            .draw(&Rectangle::new([(0.0, y0), (ng, y1)], BLACK))?;
        // The legend: a swatch and the label per series, from the plot's top.
        for (j, s) in self.series.iter().enumerate() {
            let y = 56 + 24 * j as i32;
            legend.draw(&Rectangle::new(
                [(8, y - 7), (22, y + 7)],
                parse_colour(&s.colour).filled(),
            ))?;
            legend.draw(&Text::new(
                s.label.clone(),
                (30, y),
                TextStyle::from((FONT, LEGEND_SIZE)).pos(Pos::new(HPos::Left, VPos::Center)),
            ))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chart(series: Vec<BarSeries>) -> BarChart {
        BarChart {
            title: "v".into(),
            x_label: "Γ".into(),
            y_label: "v".into(),
            groups: vec!["0.5".into(), "1".into()],
            series,
        }
    }

    fn whiskers(svg: &str) -> usize {
        svg.matches("<polyline fill=\"none\" opacity=\"1\" stroke=\"#202020\"")
            .count()
    }

    #[test]
    fn bars_and_whiskers_are_drawn() {
        let c = chart(vec![BarSeries {
            label: "a<b".into(),
            colour: "#f00".into(),
            values: vec![0.9, f64::NAN],
            errors: vec![0.01, 0.0],
        }]);
        let s = c.to_svg();
        assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
        // one bar (plus the legend swatch), one whisker, the label escaped
        assert_eq!(s.matches("fill=\"#FF0000\"").count(), 2);
        assert_eq!(whiskers(&s), 1);
        assert!(s.contains("\na&lt;b\n</text>"));
        // the groups label the x axis
        assert!(s.contains("\n0.5\n</text>") && s.contains("\n1\n</text>"));
        assert_eq!(s, c.to_svg(), "deterministic");
        assert!(crate::analysis::raster::svg_to_png(&s, 1.0).is_ok());
    }

    #[test]
    fn two_series_side_by_side_in_each_group() {
        let series = |label: &str, colour: &str, v: [f64; 2]| BarSeries {
            label: label.into(),
            colour: colour.into(),
            values: v.to_vec(),
            errors: vec![0.02, 0.03],
        };
        let c = chart(vec![
            series("x", "#1f77b4", [1.02, 1.05]),
            series("y", "#d62728", [1.04, 1.01]),
        ]);
        let s = c.to_svg();
        assert_eq!(s.matches("fill=\"#1F77B4\"").count(), 3);
        assert_eq!(s.matches("fill=\"#D62728\"").count(), 3);
        assert_eq!(whiskers(&s), 4);
        // Values near 1: the axis does not start at 0 but below the lowest whisker.
        let (y0, y1) = c.y_range().unwrap();
        assert!(
            y0 > 0.5 && y0 < 1.01 - 0.03 && y1 >= 1.05 + 0.03,
            "{y0} {y1}"
        );
        // Small against large values: from 0.
        let c = chart(vec![series("x", "#1f77b4", [0.2, 3.0])]);
        assert_eq!(c.y_range().unwrap().0, 0.0);
    }

    #[test]
    fn no_bars_is_a_chart_that_says_so() {
        for values in [vec![], vec![f64::NAN, f64::INFINITY], vec![1e301, -1e301]] {
            let c = chart(vec![BarSeries {
                label: "s".into(),
                colour: "#000".into(),
                values,
                errors: vec![],
            }]);
            assert!(c.y_range().is_none());
            let s = c.to_svg();
            assert!(s.contains("\nno data\n") && whiskers(&s) == 0, "{s}");
        }
        let mut c = chart(vec![]);
        c.groups.clear();
        assert!(c.to_svg().contains("\nno data\n"));
        // Huge but drawable values and errors do not break the axis.
        let c = chart(vec![BarSeries {
            label: "s".into(),
            colour: "#000".into(),
            values: vec![1e300, -1e300],
            errors: vec![1e300, f64::MAX],
        }]);
        assert!(!c.to_svg().contains("cannot draw"));
    }
}
