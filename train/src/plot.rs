//! Tiny PNG plotting for evaluation figures: line charts (axes, ticks, bands, legend by
//! colour), scatter plots and stick-figure filmstrips of the canonical skeleton.
//!
//! Everything is drawn into an RGB [`Canvas`] with integer pixel operations and written with
//! the `png` crate. Text uses a built-in 5x7 bitmap font (digits, upper-case letters and a few
//! symbols; lower-case letters are drawn upper-case), so no font crate is needed.

use std::path::Path;

/// An RGB colour.
pub type Rgb = [u8; 3];

/// White.
pub const WHITE: Rgb = [255, 255, 255];
/// Black.
pub const BLACK: Rgb = [0, 0, 0];
/// Light grey (grid lines).
pub const GRID: Rgb = [225, 225, 225];
/// Mid grey.
pub const GREY: Rgb = [120, 120, 120];

/// A qualitative palette (Tableau 10), used for series in order.
pub const PALETTE: [Rgb; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

/// The `i`-th palette colour (wrapping).
pub fn palette(i: usize) -> Rgb {
    PALETTE[i % PALETTE.len()]
}

/// An RGB raster, row-major, origin top-left.
#[derive(Clone, Debug)]
pub struct Canvas {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Pixels, `width * height`, row-major.
    pub pixels: Vec<Rgb>,
}

impl Canvas {
    /// A canvas filled with `background`.
    pub fn new(width: u32, height: u32, background: Rgb) -> Canvas {
        Canvas {
            width,
            height,
            pixels: vec![background; (width as usize) * (height as usize)],
        }
    }

    /// The pixel at `(x, y)`, `None` outside.
    pub fn get(&self, x: i32, y: i32) -> Option<Rgb> {
        self.index(x, y).map(|i| self.pixels[i])
    }

    fn index(&self, x: i32, y: i32) -> Option<usize> {
        (x >= 0 && y >= 0 && (x as u32) < self.width && (y as u32) < self.height)
            .then(|| y as usize * self.width as usize + x as usize)
    }

    /// Set one pixel (ignored outside the canvas).
    pub fn set(&mut self, x: i32, y: i32, c: Rgb) {
        if let Some(i) = self.index(x, y) {
            self.pixels[i] = c;
        }
    }

    /// Blend `c` over one pixel with opacity `a` in `[0, 1]`.
    pub fn blend(&mut self, x: i32, y: i32, c: Rgb, a: f32) {
        if let Some(i) = self.index(x, y) {
            let p = &mut self.pixels[i];
            for k in 0..3 {
                p[k] = (p[k] as f32 * (1.0 - a) + c[k] as f32 * a).round() as u8;
            }
        }
    }

    /// Fill the rectangle `[x0, x1) x [y0, y1)` (clipped).
    pub fn fill_rect(&mut self, x0: i32, y0: i32, x1: i32, y1: i32, c: Rgb) {
        for y in y0.max(0)..y1.min(self.height as i32) {
            for x in x0.max(0)..x1.min(self.width as i32) {
                self.set(x, y, c);
            }
        }
    }

    /// Blend-fill the rectangle `[x0, x1) x [y0, y1)` with opacity `a`.
    pub fn blend_rect(&mut self, x0: i32, y0: i32, x1: i32, y1: i32, c: Rgb, a: f32) {
        for y in y0.max(0)..y1.min(self.height as i32) {
            for x in x0.max(0)..x1.min(self.width as i32) {
                self.blend(x, y, c, a);
            }
        }
    }

    /// Outline of the rectangle with corners `(x0, y0)` and `(x1, y1)` (inclusive).
    pub fn rect(&mut self, x0: i32, y0: i32, x1: i32, y1: i32, c: Rgb) {
        for x in x0..=x1 {
            self.set(x, y0, c);
            self.set(x, y1, c);
        }
        for y in y0..=y1 {
            self.set(x0, y, c);
            self.set(x1, y, c);
        }
    }

    /// A filled disc of radius `r` pixels centred at `(cx, cy)`.
    pub fn disc(&mut self, cx: f32, cy: f32, r: f32, c: Rgb) {
        let (x0, x1) = ((cx - r).floor() as i32, (cx + r).ceil() as i32);
        let (y0, y1) = ((cy - r).floor() as i32, (cy + r).ceil() as i32);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f32 - cx, y as f32 - cy);
                if dx * dx + dy * dy <= r * r + 0.25 {
                    self.set(x, y, c);
                }
            }
        }
    }

    /// A line from `(x0, y0)` to `(x1, y1)` of width `w` pixels (w <= 1: a one-pixel line).
    /// Non-finite end points draw nothing.
    pub fn line(&mut self, x0: f32, y0: f32, x1: f32, y1: f32, w: f32, c: Rgb) {
        if ![x0, y0, x1, y1].iter().all(|v| v.is_finite()) {
            return;
        }
        let (dx, dy) = (x1 - x0, y1 - y0);
        let len = dx.abs().max(dy.abs());
        // Far off-canvas segments (exploding data) are skipped rather than walked.
        if len > 4.0 * (self.width + self.height) as f32 {
            return;
        }
        let n = len.ceil().max(1.0) as usize;
        for i in 0..=n {
            let t = i as f32 / n as f32;
            let (x, y) = (x0 + dx * t, y0 + dy * t);
            if w <= 1.0 {
                self.set(x.round() as i32, y.round() as i32, c);
            } else {
                self.disc(x, y, w * 0.5, c);
            }
        }
    }

    /// A dashed line (dash and gap of `dash` pixels).
    pub fn dashed_line(&mut self, x0: f32, y0: f32, x1: f32, y1: f32, dash: f32, c: Rgb) {
        let len = ((x1 - x0).powi(2) + (y1 - y0).powi(2)).sqrt();
        if !len.is_finite() || len > 4.0 * (self.width + self.height) as f32 {
            return;
        }
        let n = (len / dash).ceil().max(1.0) as usize;
        for i in (0..n).step_by(2) {
            let (a, b) = (i as f32 / n as f32, ((i + 1) as f32 / n as f32).min(1.0));
            self.line(
                x0 + (x1 - x0) * a,
                y0 + (y1 - y0) * a,
                x0 + (x1 - x0) * b,
                y0 + (y1 - y0) * b,
                1.0,
                c,
            );
        }
    }

    /// Draw `text` with the 5x7 font, top-left at `(x, y)`, each font pixel `scale` pixels.
    pub fn text(&mut self, x: i32, y: i32, text: &str, scale: i32, c: Rgb) {
        let mut cx = x;
        for ch in text.chars() {
            let g = glyph(ch);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        self.fill_rect(
                            cx + col * scale,
                            y + row as i32 * scale,
                            cx + (col + 1) * scale,
                            y + (row as i32 + 1) * scale,
                            c,
                        );
                    }
                }
            }
            cx += 6 * scale;
        }
    }

    /// Draw `text` rotated 90 degrees counter-clockwise (reading bottom to top), with its
    /// bottom-left at `(x, y)`; used for y-axis labels.
    pub fn text_vertical(&mut self, x: i32, y: i32, text: &str, scale: i32, c: Rgb) {
        let mut cy = y;
        for ch in text.chars() {
            let g = glyph(ch);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        // Font (col, row) -> screen (x + row, y - col).
                        let sx = x + row as i32 * scale;
                        let sy = cy - (col + 1) * scale;
                        self.fill_rect(sx, sy, sx + scale, sy + scale, c);
                    }
                }
            }
            cy -= 6 * scale;
        }
    }

    /// Paste `other` with its top-left at `(x, y)`.
    pub fn paste(&mut self, other: &Canvas, x: i32, y: i32) {
        for oy in 0..other.height as i32 {
            for ox in 0..other.width as i32 {
                let c = other.pixels[oy as usize * other.width as usize + ox as usize];
                self.set(x + ox, y + oy, c);
            }
        }
    }

    /// Encode as an 8-bit RGB PNG.
    pub fn to_png(&self) -> Result<Vec<u8>, String> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width, self.height);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header().map_err(|e| e.to_string())?;
            let data: Vec<u8> = self.pixels.iter().flat_map(|p| p.iter().copied()).collect();
            w.write_image_data(&data).map_err(|e| e.to_string())?;
        }
        Ok(out)
    }

    /// Write as a PNG file.
    pub fn save_png(&self, path: &Path) -> Result<(), String> {
        let bytes = self.to_png()?;
        std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))
    }
}

/// Pixel width of `text` at `scale`.
pub fn text_width(text: &str, scale: i32) -> i32 {
    (text.chars().count() as i32 * 6 - 1).max(0) * scale
}

/// The 5x7 bitmap of a character: 7 rows, top first, bit 4 = leftmost column.
fn glyph(c: char) -> [u8; 7] {
    match c.to_ascii_uppercase() {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        'A' => [0x0E, 0x11, 0x11, 0x11, 0x1F, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        ' ' => [0; 7],
        '.' => [0, 0, 0, 0, 0, 0x0C, 0x0C],
        ',' => [0, 0, 0, 0, 0x0C, 0x04, 0x08],
        '-' => [0, 0, 0, 0x1F, 0, 0, 0],
        '+' => [0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0],
        ':' => [0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0],
        '/' => [0, 0x01, 0x02, 0x04, 0x08, 0x10, 0],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        '[' => [0x0E, 0x08, 0x08, 0x08, 0x08, 0x08, 0x0E],
        ']' => [0x0E, 0x02, 0x02, 0x02, 0x02, 0x02, 0x0E],
        '_' => [0, 0, 0, 0, 0, 0, 0x1F],
        '=' => [0, 0, 0x1F, 0, 0x1F, 0, 0],
        '%' => [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03],
        '<' => [0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02],
        '>' => [0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08],
        '#' => [0x0A, 0x0A, 0x1F, 0x0A, 0x1F, 0x0A, 0x0A],
        '\'' => [0x04, 0x04, 0x08, 0, 0, 0, 0],
        '!' => [0x04, 0x04, 0x04, 0x04, 0x04, 0, 0x04],
        '?' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0, 0x04],
        '*' => [0, 0x04, 0x15, 0x0E, 0x15, 0x04, 0],
        _ => [0x1F, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1F],
    }
}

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
        let px = |x: f64| left as f32 + ((x - x0) / (x1 - x0) * pw as f64) as f32;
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

/// Orthographic view of a stick figure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// Seen from the front: screen right = the figure's +X (its left), up = +Y.
    Front,
    /// Seen from the figure's right side: screen right = +Z (its forward), up = +Y.
    Side,
}

impl View {
    /// Short name for labels.
    pub fn name(self) -> &'static str {
        match self {
            View::Front => "FRONT",
            View::Side => "SIDE",
        }
    }
}

/// A stick-figure skeleton for drawing: parent per joint and a colour per joint (the bone to
/// a joint's parent takes the joint's colour).
#[derive(Clone, Debug)]
pub struct StickSkeleton {
    /// Parent index per joint, `-1` for the root.
    pub parents: Vec<i32>,
    /// Colour per joint.
    pub colors: Vec<Rgb>,
}

impl StickSkeleton {
    /// From joint names: `Left*` blue, `Right*` red, the rest dark grey.
    pub fn from_names(names: &[String], parents: &[i32]) -> StickSkeleton {
        StickSkeleton {
            parents: parents.to_vec(),
            colors: names
                .iter()
                .map(|n| {
                    if n.starts_with("Left") {
                        [30, 90, 220]
                    } else if n.starts_with("Right") {
                        [220, 40, 40]
                    } else {
                        [60, 60, 60]
                    }
                })
                .collect(),
        }
    }
}

/// One row of a [`filmstrip`]: frames of *root-relative facing-frame* joint positions (the
/// first `3 J` values of the frame features: ground point under the hips at the origin, the
/// figure facing +Z, left = +X), drawn in one view.
#[derive(Clone, Debug)]
pub struct FilmRow {
    /// Row label (drawn at the left).
    pub label: String,
    /// View.
    pub view: View,
    /// Frames, each `J` positions.
    pub frames: Vec<Vec<[f32; 3]>>,
}

/// Draw a filmstrip: one row per [`FilmRow`], one cell of `cell` pixels square per frame, all
/// at the same scale (`metres` across a cell), ground (y = 0) drawn as a line 8% above the
/// cell bottom, with a 1 m scale bar in the first cell. `column_labels` go above the columns.
pub fn filmstrip(
    skel: &StickSkeleton,
    rows: &[FilmRow],
    column_labels: &[String],
    title: &str,
    cell: u32,
    metres: f32,
) -> Canvas {
    let label_w = rows
        .iter()
        .map(|r| text_width(&r.label, 1).max(text_width(r.view.name(), 1)))
        .max()
        .unwrap_or(0)
        + 12;
    let cols = rows
        .iter()
        .map(|r| r.frames.len())
        .max()
        .unwrap_or(0)
        .max(1) as u32;
    let (top, head) = (26i32, 14i32);
    let width = label_w as u32 + cols * cell + 4;
    let height = (top + head) as u32 + rows.len() as u32 * cell + 4;
    let mut c = Canvas::new(width, height, WHITE);
    c.text(6, 6, title, 2, BLACK);
    for (i, l) in column_labels.iter().enumerate() {
        let x = label_w + i as i32 * cell as i32 + (cell as i32 - text_width(l, 1)) / 2;
        c.text(x, top, l, 1, BLACK);
    }
    let s = cell as f32 / metres;
    for (ri, row) in rows.iter().enumerate() {
        let y0 = top + head + ri as i32 * cell as i32;
        c.text(4, y0 + cell as i32 / 2 - 8, &row.label, 1, BLACK);
        c.text(4, y0 + cell as i32 / 2 + 4, row.view.name(), 1, GREY);
        let ground = y0 as f32 + cell as f32 * 0.92;
        for (fi, f) in row.frames.iter().enumerate() {
            let x0 = label_w + fi as i32 * cell as i32;
            c.rect(x0, y0, x0 + cell as i32 - 1, y0 + cell as i32 - 1, GRID);
            let cx = x0 as f32 + cell as f32 * 0.5;
            c.line(
                x0 as f32 + 2.0,
                ground,
                (x0 + cell as i32 - 3) as f32,
                ground,
                1.0,
                GREY,
            );
            if ri == 0 && fi == 0 {
                // 1 m scale bar.
                let (bx, by) = (x0 as f32 + 4.0, y0 as f32 + 6.0);
                c.line(bx, by, bx + s, by, 1.0, BLACK);
                c.line(bx, by - 2.0, bx, by + 2.0, 1.0, BLACK);
                c.line(bx + s, by - 2.0, bx + s, by + 2.0, 1.0, BLACK);
                c.text(bx as i32 + 2, by as i32 + 4, "1 M", 1, BLACK);
            }
            let proj = |p: [f32; 3]| -> (f32, f32) {
                let h = match row.view {
                    View::Front => p[0],
                    View::Side => p[2],
                };
                (cx + h * s, ground - p[1] * s)
            };
            // Draw the figure into a cell-sized canvas so nothing spills into neighbours.
            let mut cellc = Canvas::new(cell, cell, WHITE);
            cellc.pixels.iter_mut().for_each(|p| *p = [1, 2, 3]);
            let off = |(x, y): (f32, f32)| (x - x0 as f32, y - y0 as f32);
            // Far side first (side view: the left limbs are farther from a right-side viewer).
            let mut order: Vec<usize> = (0..f.len()).collect();
            if row.view == View::Side {
                order.sort_by(|&a, &b| f[b][0].total_cmp(&f[a][0]));
            }
            for &j in &order {
                let Some(&p) = skel.parents.get(j) else {
                    continue;
                };
                if p < 0 || p as usize >= f.len() {
                    continue;
                }
                let (a, b) = (off(proj(f[p as usize])), off(proj(f[j])));
                cellc.line(a.0, a.1, b.0, b.1, 2.0, skel.colors[j]);
            }
            for &j in &order {
                let (x, y) = off(proj(f[j]));
                if x.is_finite() && y.is_finite() {
                    cellc.disc(x, y, 1.5, skel.colors[j]);
                }
            }
            for yy in 1..cell as i32 - 1 {
                for xx in 1..cell as i32 - 1 {
                    if let Some(px) = cellc.get(xx, yy)
                        && px != [1, 2, 3]
                    {
                        c.set(x0 + xx, y0 + yy, px);
                    }
                }
            }
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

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
