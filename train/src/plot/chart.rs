//! Line and scatter charts: series and shaded bands over axes with "nice" ticks, a title,
//! axis labels and a legend by colour.

use super::canvas::{BLACK, Canvas, GREY, GRID, Rgb, WHITE};
use super::font::text_width;

/// How a [`Series`] is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mark {
    /// Connected line, 2 px wide.
    Line,
    /// Thin 1 px line (many overlapping series).
    ThinLine,
    /// Dashed 1 px line.
    Dashed,
    /// Dots of radius 2 px (scatter).
    Dots,
}

/// One data series of a [`Chart`].
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label (empty: not in the legend).
    pub label: String,
    /// Colour.
    pub color: Rgb,
    /// Points `(x, y)`; non-finite points break a line and are not drawn.
    pub points: Vec<(f64, f64)>,
    /// Drawing style.
    pub mark: Mark,
}

/// A shaded band between `lo` and `hi` over `x` (e.g. a data percentile range).
#[derive(Clone, Debug)]
pub struct Band {
    /// Legend label (empty: not in the legend).
    pub label: String,
    /// Colour (drawn at 25% opacity).
    pub color: Rgb,
    /// `(x, lo, hi)` triples in increasing x.
    pub points: Vec<(f64, f64, f64)>,
}

/// A 2-D chart: line and scatter series, bands, axes with ticks, legend by colour.
#[derive(Clone, Debug, Default)]
pub struct Chart {
    /// Title (top).
    pub title: String,
    /// X-axis label.
    pub x_label: String,
    /// Y-axis label.
    pub y_label: String,
    /// Series, drawn in order after the bands.
    pub series: Vec<Series>,
    /// Shaded bands, drawn first.
    pub bands: Vec<Band>,
    /// Fixed x range (default: the data's).
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range (default: the data's, padded 5%).
    pub y_range: Option<(f64, f64)>,
    /// Include y = 0 in the automatic y range.
    pub y_from_zero: bool,
    /// Draw with equal scales on both axes (scatter of a 2-D embedding).
    pub equal_aspect: bool,
    /// X grows to the left (e.g. a top view of the ground seen from above, where +X is to
    /// the left of +Z up).
    pub x_reversed: bool,
}

/// A "nice" tick step (1, 2 or 5 times a power of ten) for about `target` ticks over `span`.
pub fn nice_step(span: f64, target: usize) -> f64 {
    if !(span.is_finite() && span > 0.0) {
        return 1.0;
    }
    let raw = span / target.max(1) as f64;
    let p = 10f64.powf(raw.log10().floor());
    let m = raw / p;
    let k = if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    };
    k * p
}

/// A tick label: `v` with just enough decimals for `step`; large or tiny magnitudes use
/// exponent notation (`1.5E4`).
pub fn tick_label(v: f64, step: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        let e = a.log10().floor() as i32;
        let m = v / 10f64.powi(e);
        return format!("{m:.1}E{e}");
    }
    let dec = (-(step.log10().floor()) as i32).clamp(0, 6) as usize;
    format!("{v:.dec$}")
}

fn finite_range(it: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let mut r: Option<(f64, f64)> = None;
    for v in it.filter(|v| v.is_finite()) {
        r = Some(match r {
            None => (v, v),
            Some((a, b)) => (a.min(v), b.max(v)),
        });
    }
    r
}

impl Chart {
    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let xs = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .chain(self.bands.iter().flat_map(|b| b.points.iter().map(|p| p.0)));
        let mut xr = self
            .x_range
            .or_else(|| finite_range(xs))
            .unwrap_or((0.0, 1.0));
        let ys = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .chain(
                self.bands
                    .iter()
                    .flat_map(|b| b.points.iter().flat_map(|p| [p.1, p.2])),
            )
            .chain(self.y_from_zero.then_some(0.0));
        let mut yr = match self.y_range {
            Some(r) => r,
            None => {
                let (a, b) = finite_range(ys).unwrap_or((0.0, 1.0));
                let pad = ((b - a) * 0.05).max(1e-9);
                let lo = if self.y_from_zero && a >= 0.0 {
                    a
                } else {
                    a - pad
                };
                (lo, b + pad)
            }
        };
        if self.x_range.is_none() && self.series.iter().any(|s| s.mark == Mark::Dots) {
            let pad = (xr.1 - xr.0) * 0.05;
            xr = (xr.0 - pad, xr.1 + pad);
        }
        for r in [&mut xr, &mut yr] {
            if r.1 - r.0 < 1e-12 || !(r.1 - r.0).is_finite() {
                let c = if r.0.is_finite() { r.0 } else { 0.0 };
                *r = (c - 0.5, c + 0.5);
            }
        }
        (xr, yr)
    }

    /// Render at `width x height` pixels.
    pub fn render(&self, width: u32, height: u32) -> Canvas {
        let mut c = Canvas::new(width, height, WHITE);
        let (left, right, top, bottom) = (70i32, 16i32, 30i32, 44i32);
        let (pw, ph) = (
            (width as i32 - left - right).max(10),
            (height as i32 - top - bottom).max(10),
        );
        let ((mut x0, mut x1), (mut y0, mut y1)) = self.ranges();
        if self.equal_aspect {
            // Expand the narrower range so one unit has the same pixel length on both axes.
            let sx = (x1 - x0) / pw as f64;
            let sy = (y1 - y0) / ph as f64;
            if sx > sy {
                let m = (y0 + y1) * 0.5;
                let h = sx * ph as f64 * 0.5;
                (y0, y1) = (m - h, m + h);
            } else {
                let m = (x0 + x1) * 0.5;
                let h = sy * pw as f64 * 0.5;
                (x0, x1) = (m - h, m + h);
            }
        }
        let px = |x: f64| {
            let f = (x - x0) / (x1 - x0);
            left as f32 + ((if self.x_reversed { 1.0 - f } else { f }) * pw as f64) as f32
        };
        let py = |y: f64| (top + ph) as f32 - ((y - y0) / (y1 - y0) * ph as f64) as f32;
        // Grid and ticks.
        let xs = nice_step(x1 - x0, 6);
        let ys = nice_step(y1 - y0, 5);
        let mut t = (x0 / xs).ceil() * xs;
        while t <= x1 + xs * 1e-9 {
            let x = px(t);
            c.line(x, top as f32, x, (top + ph) as f32, 1.0, GRID);
            c.line(x, (top + ph) as f32, x, (top + ph + 4) as f32, 1.0, BLACK);
            let l = tick_label(t, xs);
            c.text(x as i32 - text_width(&l, 1) / 2, top + ph + 7, &l, 1, BLACK);
            t += xs;
        }
        let mut t = (y0 / ys).ceil() * ys;
        while t <= y1 + ys * 1e-9 {
            let y = py(t);
            c.line(left as f32, y, (left + pw) as f32, y, 1.0, GRID);
            c.line((left - 4) as f32, y, left as f32, y, 1.0, BLACK);
            let l = tick_label(t, ys);
            c.text(left - 7 - text_width(&l, 1), y as i32 - 3, &l, 1, BLACK);
            t += ys;
        }
        // Bands, then series, clipped to the plot area by drawing into a sub-canvas.
        let mut plot = Canvas::new(width, height, WHITE);
        plot.pixels.clone_from(&c.pixels);
        for b in &self.bands {
            for w in b.points.windows(2) {
                // Left to right on the screen (reversed x draws the pair the other way).
                let w = if px(w[0].0) <= px(w[1].0) {
                    [w[0], w[1]]
                } else {
                    [w[1], w[0]]
                };
                let (xa, xb) = (px(w[0].0), px(w[1].0));
                for xi in xa.round() as i32..=xb.round() as i32 {
                    let f = if xb > xa {
                        ((xi as f32 - xa) / (xb - xa)).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let lo = w[0].1 + (w[1].1 - w[0].1) * f as f64;
                    let hi = w[0].2 + (w[1].2 - w[0].2) * f as f64;
                    if lo.is_finite() && hi.is_finite() {
                        let (ya, yb) = (py(hi) as i32, py(lo) as i32);
                        for yi in ya..=yb {
                            plot.blend(xi, yi, b.color, 0.25);
                        }
                    }
                }
            }
            if b.points.len() == 1 {
                let p = b.points[0];
                plot.blend_rect(
                    left,
                    py(p.2) as i32,
                    left + pw,
                    py(p.1) as i32 + 1,
                    b.color,
                    0.25,
                );
            }
        }
        for s in &self.series {
            match s.mark {
                Mark::Dots => {
                    for &(x, y) in &s.points {
                        if x.is_finite() && y.is_finite() {
                            plot.disc(px(x), py(y), 2.0, s.color);
                        }
                    }
                }
                _ => {
                    for w in s.points.windows(2) {
                        let (a, b) = (w[0], w[1]);
                        if !(a.0.is_finite()
                            && a.1.is_finite()
                            && b.0.is_finite()
                            && b.1.is_finite())
                        {
                            continue;
                        }
                        let (xa, ya, xb, yb) = (px(a.0), py(a.1), px(b.0), py(b.1));
                        match s.mark {
                            Mark::Line => plot.line(xa, ya, xb, yb, 2.0, s.color),
                            Mark::Dashed => plot.dashed_line(xa, ya, xb, yb, 5.0, s.color),
                            _ => plot.line(xa, ya, xb, yb, 1.0, s.color),
                        }
                    }
                    if s.points.len() == 1 {
                        let (x, y) = s.points[0];
                        plot.disc(px(x), py(y), 2.0, s.color);
                    }
                }
            }
        }
        for y in top..top + ph {
            for x in left..left + pw {
                if let Some(p) = plot.get(x, y) {
                    c.set(x, y, p);
                }
            }
        }
        c.rect(left, top, left + pw, top + ph, BLACK);
        // Labels and title.
        c.text(
            left + (pw - text_width(&self.title, 2)) / 2,
            8,
            &self.title,
            2,
            BLACK,
        );
        c.text(
            left + (pw - text_width(&self.x_label, 1)) / 2,
            height as i32 - 14,
            &self.x_label,
            1,
            BLACK,
        );
        c.text_vertical(
            6,
            top + (ph + text_width(&self.y_label, 1)) / 2,
            &self.y_label,
            1,
            BLACK,
        );
        // Legend: colour swatch + label, top-right inside the plot.
        let entries: Vec<(&str, Rgb, bool)> = self
            .bands
            .iter()
            .map(|b| (b.label.as_str(), b.color, true))
            .chain(
                self.series
                    .iter()
                    .map(|s| (s.label.as_str(), s.color, false)),
            )
            .filter(|e| !e.0.is_empty())
            .collect();
        if !entries.is_empty() {
            let lw = entries
                .iter()
                .map(|e| text_width(e.0, 1))
                .max()
                .unwrap_or(0)
                + 26;
            let lh = entries.len() as i32 * 12 + 6;
            let (lx, ly) = (left + pw - lw - 6, top + 6);
            c.fill_rect(lx, ly, lx + lw, ly + lh, WHITE);
            c.rect(lx, ly, lx + lw, ly + lh, GREY);
            for (i, (label, col, band)) in entries.iter().enumerate() {
                let y = ly + 5 + i as i32 * 12;
                if *band {
                    c.blend_rect(lx + 4, y, lx + 18, y + 7, *col, 0.35);
                } else {
                    c.fill_rect(lx + 4, y + 2, lx + 18, y + 5, *col);
                }
                c.text(lx + 22, y, label, 1, BLACK);
            }
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::palette;

    #[test]
    fn nice_steps_and_labels() {
        assert_eq!(nice_step(10.0, 5), 2.0);
        assert_eq!(nice_step(1.0, 5), 0.2);
        assert_eq!(nice_step(0.07, 6), 0.01);
        assert_eq!(tick_label(0.25, 0.05), "0.25");
        assert_eq!(tick_label(20.0, 10.0), "20");
        assert_eq!(tick_label(150000.0, 50000.0), "1.5E5");
    }

    #[test]
    fn chart_renders_png() {
        let ch = Chart {
            title: "Test".into(),
            x_label: "t (s)".into(),
            y_label: "m".into(),
            series: vec![Series {
                label: "a".into(),
                color: palette(0),
                points: (0..50)
                    .map(|i| (i as f64, (i as f64 * 0.2).sin()))
                    .collect(),
                mark: Mark::Line,
            }],
            bands: vec![Band {
                label: "band".into(),
                color: palette(1),
                points: vec![(0.0, -0.5, 0.5), (49.0, -0.5, 0.5)],
            }],
            ..Default::default()
        };
        let c = ch.render(400, 300);
        let png = c.to_png().unwrap();
        assert_eq!(&png[1..4], b"PNG");
        // The series colour appears somewhere.
        assert!(c.pixels.contains(&palette(0)));
    }
}
