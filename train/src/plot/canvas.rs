//! The RGB raster every figure is drawn into: pixels, blending, rectangles, discs, lines,
//! text in the built-in font, PNG encoding; and the colours the figures share.

use super::font;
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
            for (col, row) in font::pixels(ch) {
                self.fill_rect(
                    cx + col * scale,
                    y + row * scale,
                    cx + (col + 1) * scale,
                    y + (row + 1) * scale,
                    c,
                );
            }
            cx += 6 * scale;
        }
    }

    /// Draw `text` rotated 90 degrees counter-clockwise (reading bottom to top), with its
    /// bottom-left at `(x, y)`; used for y-axis labels.
    pub fn text_vertical(&mut self, x: i32, y: i32, text: &str, scale: i32, c: Rgb) {
        let mut cy = y;
        for ch in text.chars() {
            for (col, row) in font::pixels(ch) {
                // Font (col, row) -> screen (x + row, y - col).
                let sx = x + row * scale;
                let sy = cy - (col + 1) * scale;
                self.fill_rect(sx, sy, sx + scale, sy + scale, c);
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
