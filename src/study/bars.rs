//! Grouped bar charts with error bars as plain SVG (the study's Γ comparison).
//!
//! Groups run along the x axis; within a group one bar per series, in the
//! series' colour; a bar's whisker is its half-width error. The y axis starts
//! at 0 when every bar is non-negative and the smallest is below half the
//! largest, otherwise just below the lowest whisker, so differences between
//! values near 1 (such as `S`) stay visible; the axis is labelled either way.

use std::fmt::Write as _;

/// One series of bars: a value (and error) per group; `NaN` leaves a gap.
#[derive(Clone, Debug)]
pub struct BarSeries {
    pub label: String,
    pub colour: String,
    pub values: Vec<f64>,
    pub errors: Vec<f64>,
}

/// A grouped bar chart.
#[derive(Clone, Debug)]
pub struct BarChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub groups: Vec<String>,
    pub series: Vec<BarSeries>,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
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

fn fmt_num(x: f64) -> String {
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

impl BarChart {
    pub fn to_svg(&self) -> String {
        let (w, h) = (760.0f64, 460.0f64);
        let (l, r, t, b) = (80.0, 200.0, 40.0, 70.0);
        let (pw, ph) = (w - l - r, h - t - b);
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for s in &self.series {
            for (i, &v) in s.values.iter().enumerate() {
                if v.is_finite() {
                    let e = s
                        .errors
                        .get(i)
                        .copied()
                        .filter(|e| e.is_finite())
                        .unwrap_or(0.0);
                    lo = lo.min(v - e);
                    hi = hi.max(v + e);
                }
            }
        }
        if !lo.is_finite() {
            lo = 0.0;
            hi = 1.0;
        }
        let min_bar = self
            .series
            .iter()
            .flat_map(|s| s.values.iter().copied())
            .filter(|v| v.is_finite())
            .fold(f64::INFINITY, f64::min);
        let base = if lo >= 0.0 && min_bar < 0.5 * hi {
            0.0
        } else {
            lo - 0.1 * (hi - lo).max(1e-9)
        };
        let step = nice_step(hi - base);
        let y0 = (base / step).floor() * step;
        let y1 = ((hi / step).ceil() * step).max(y0 + step);
        let sy = |y: f64| t + ph * (1.0 - (y - y0) / (y1 - y0));
        let mut svg = String::new();
        let _ = writeln!(
            svg,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">"
        );
        let _ = writeln!(svg, "<rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>");
        let _ = writeln!(
            svg,
            "<text x=\"{}\" y=\"22\" text-anchor=\"middle\" font-size=\"14\">{}</text>",
            l + pw / 2.0,
            esc(&self.title)
        );
        // y ticks and grid
        let mut k = (y0 / step).round() as i64;
        while (k as f64) * step <= y1 + 1e-9 * step {
            let y = k as f64 * step;
            let py = sy(y);
            let _ = writeln!(
                svg,
                "<line x1=\"{l}\" y1=\"{py:.2}\" x2=\"{:.2}\" y2=\"{py:.2}\" stroke=\"#ddd\"/><text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"end\">{}</text>",
                l + pw,
                l - 6.0,
                py + 4.0,
                fmt_num(y)
            );
            k += 1;
        }
        let ng = self.groups.len().max(1) as f64;
        let ns = self.series.len().max(1) as f64;
        let gw = pw / ng;
        let bw = 0.8 * gw / ns;
        for (g, name) in self.groups.iter().enumerate() {
            let gx = l + g as f64 * gw;
            let _ = writeln!(
                svg,
                "<text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"middle\">{}</text>",
                gx + gw / 2.0,
                t + ph + 18.0,
                esc(name)
            );
            for (j, s) in self.series.iter().enumerate() {
                let Some(&v) = s.values.get(g) else { continue };
                if !v.is_finite() {
                    continue;
                }
                let x = gx + 0.1 * gw + j as f64 * bw;
                let (top, bottom) = (sy(v.max(y0)), sy(y0));
                let _ = writeln!(
                    svg,
                    "<rect x=\"{x:.2}\" y=\"{:.2}\" width=\"{:.2}\" height=\"{:.2}\" fill=\"{}\"/>",
                    top.min(bottom),
                    bw * 0.9,
                    (bottom - top).abs(),
                    s.colour
                );
                let e = s.errors.get(g).copied().unwrap_or(0.0);
                if e.is_finite() && e > 0.0 {
                    let cx = x + 0.45 * bw;
                    let (ya, yb) = (sy((v - e).max(y0)), sy((v + e).min(y1)));
                    let _ = writeln!(
                        svg,
                        "<path d=\"M{cx:.2},{ya:.2}V{yb:.2}M{:.2},{ya:.2}H{:.2}M{:.2},{yb:.2}H{:.2}\" stroke=\"black\" fill=\"none\"/>",
                        cx - 3.0,
                        cx + 3.0,
                        cx - 3.0,
                        cx + 3.0
                    );
                }
            }
        }
        let _ = writeln!(
            svg,
            "<rect x=\"{l}\" y=\"{t}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"black\"/>"
        );
        let _ = writeln!(
            svg,
            "<text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"middle\">{}</text>",
            l + pw / 2.0,
            h - 20.0,
            esc(&self.x_label)
        );
        let _ = writeln!(
            svg,
            "<text transform=\"translate(20,{:.2}) rotate(-90)\" text-anchor=\"middle\">{}</text>",
            t + ph / 2.0,
            esc(&self.y_label)
        );
        for (j, s) in self.series.iter().enumerate() {
            let y = t + 10.0 + 18.0 * j as f64;
            let x = l + pw + 12.0;
            let _ = writeln!(
                svg,
                "<rect x=\"{x:.2}\" y=\"{:.2}\" width=\"12\" height=\"12\" fill=\"{}\"/><text x=\"{:.2}\" y=\"{:.2}\">{}</text>",
                y - 10.0,
                s.colour,
                x + 16.0,
                y,
                esc(&s.label)
            );
        }
        svg.push_str("</svg>\n");
        svg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bars_and_whiskers_are_drawn() {
        let c = BarChart {
            title: "v".into(),
            x_label: "Γ".into(),
            y_label: "v".into(),
            groups: vec!["0.5".into(), "1".into()],
            series: vec![BarSeries {
                label: "a<b".into(),
                colour: "#f00".into(),
                values: vec![0.9, f64::NAN],
                errors: vec![0.01, 0.0],
            }],
        };
        let s = c.to_svg();
        // one bar (plus the legend swatch), one whisker, the label escaped
        assert_eq!(s.matches("fill=\"#f00\"").count(), 2);
        assert_eq!(s.matches("<path").count(), 1);
        assert!(s.contains("a&lt;b"));
    }
}
