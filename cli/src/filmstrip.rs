//! Filmstrip PNGs: stick figures of joint world positions, several frames side by side, in
//! orthographic views (side: seen from -X, forward +Z to the right; front: seen from +Z; +Y
//! up), so motion can be checked without a 3-D viewer. One row per figure (e.g. the source skeleton and the
//! retargeted rig), the same metres-to-pixels scale everywhere, a ground line at y = 0.

/// Which side of the body a joint is on (colours the bone ending at it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// +X (the character's left at yaw 0).
    Left,
    /// On the mid-plane.
    Center,
    /// -X.
    Right,
}

/// The side of a rest-pose x coordinate.
pub fn side_of(x: f32) -> Side {
    if x > 0.02 {
        Side::Left
    } else if x < -0.02 {
        Side::Right
    } else {
        Side::Center
    }
}

/// How a column is seen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// From -X: forward (+Z) to the right.
    Side,
    /// From +Z (the front at yaw 0): the character's left (+X) to the right.
    Front,
}

/// One row: a hierarchy and its world joint positions per shown frame.
pub struct Figure {
    /// Parent of each joint.
    pub parents: Vec<Option<usize>>,
    /// Side of each joint.
    pub sides: Vec<Side>,
    /// Joint world positions per frame.
    pub frames: Vec<Vec<[f32; 3]>>,
}

impl Figure {
    /// A figure with no frames yet.
    pub fn new(parents: Vec<Option<usize>>, sides: Vec<Side>) -> Figure {
        Figure {
            parents,
            sides,
            frames: Vec::new(),
        }
    }
}

const PW: usize = 180;
const PH: usize = 280;

struct Canvas {
    w: usize,
    h: usize,
    px: Vec<u8>,
}

impl Canvas {
    fn fill(&mut self, x0: usize, y0: usize, x1: usize, y1: usize, c: [u8; 3]) {
        for y in y0..y1.min(self.h) {
            for x in x0..x1.min(self.w) {
                let i = 3 * (y * self.w + x);
                self.px[i..i + 3].copy_from_slice(&c);
            }
        }
    }

    /// A segment of radius `r` pixels, clipped to the panel `clip = (x0, y0, x1, y1)`.
    fn line(&mut self, a: (f32, f32), b: (f32, f32), r: f32, c: [u8; 3], clip: [usize; 4]) {
        let (minx, maxx) = (a.0.min(b.0) - r, a.0.max(b.0) + r);
        let (miny, maxy) = (a.1.min(b.1) - r, a.1.max(b.1) + r);
        let x0 = (minx.floor().max(clip[0] as f32)) as usize;
        let x1 = (maxx.ceil().min(clip[2] as f32 - 1.0)).max(0.0) as usize;
        let y0 = (miny.floor().max(clip[1] as f32)) as usize;
        let y1 = (maxy.ceil().min(clip[3] as f32 - 1.0)).max(0.0) as usize;
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let l2 = dx * dx + dy * dy;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                let t = if l2 > 0.0 {
                    (((px - a.0) * dx + (py - a.1) * dy) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (qx, qy) = (a.0 + t * dx - px, a.1 + t * dy - py);
                if qx * qx + qy * qy <= r * r && x < self.w && y < self.h {
                    let i = 3 * (y * self.w + x);
                    self.px[i..i + 3].copy_from_slice(&c);
                }
            }
        }
    }
}

fn color(s: Side) -> [u8; 3] {
    match s {
        Side::Left => [40, 90, 220],
        Side::Center => [40, 40, 40],
        Side::Right => [220, 50, 40],
    }
}

/// Draw the figures (one row each, one column per frame, column `k` seen as `views[k]`, side
/// view past the end of `views`) and encode a PNG.
pub fn render(figs: &[Figure], views: &[View]) -> Result<Vec<u8>, String> {
    let cols = figs
        .iter()
        .map(|f| f.frames.len())
        .max()
        .unwrap_or(0)
        .max(1);
    let rows = figs.len().max(1);
    let (w, h) = (cols * PW, rows * PH);
    let mut cv = Canvas {
        w,
        h,
        px: vec![255; w * h * 3],
    };
    // One scale for every panel: the tallest pose fits with a margin.
    let top = figs
        .iter()
        .flat_map(|f| f.frames.iter().flatten())
        .map(|p| p[1])
        .filter(|v| v.is_finite())
        .fold(0.5f32, f32::max);
    let ppm = (PH as f32 * 0.8) / (top + 0.2);
    for (r, fig) in figs.iter().enumerate() {
        let bg = if r % 2 == 0 {
            [236, 241, 248]
        } else {
            [252, 252, 250]
        };
        for (k, pos) in fig.frames.iter().enumerate() {
            let (x0, y0) = (k * PW, r * PH);
            cv.fill(x0, y0, x0 + PW, y0 + PH, bg);
            let clip = [x0 + 1, y0 + 1, x0 + PW - 1, y0 + PH - 1];
            let ground_y = (y0 + PH) as f32 - 0.1 * PH as f32;
            let view = views.get(k).copied().unwrap_or(View::Side);
            let (h_axis, d_axis, d_sign) = match view {
                View::Side => (2, 0, 1.0),
                View::Front => (0, 2, -1.0),
            };
            // Centre each panel on the figure's mean horizontal coordinate.
            let hc = pos.iter().map(|p| p[h_axis]).sum::<f32>() / pos.len().max(1) as f32;
            let to_px = |p: &[f32; 3]| {
                (
                    x0 as f32 + PW as f32 * 0.5 + (p[h_axis] - hc) * ppm,
                    ground_y - p[1] * ppm,
                )
            };
            cv.line(
                (x0 as f32 + 8.0, ground_y),
                ((x0 + PW) as f32 - 8.0, ground_y),
                0.8,
                [150, 150, 150],
                clip,
            );
            // Far side first (+X seen from -X, -Z seen from +Z).
            let mut bones: Vec<(f32, usize, usize)> = (0..pos.len())
                .filter_map(|j| fig.parents.get(j).copied().flatten().map(|p| (j, p)))
                .map(|(j, p)| (d_sign * (pos[j][d_axis] + pos[p][d_axis]), j, p))
                .collect();
            bones.sort_by(|a, b| b.0.total_cmp(&a.0));
            for (_, j, p) in bones {
                let c = color(fig.sides.get(j).copied().unwrap_or(Side::Center));
                cv.line(to_px(&pos[p]), to_px(&pos[j]), 2.2, c, clip);
            }
            for (j, p) in pos.iter().enumerate() {
                let c = color(fig.sides.get(j).copied().unwrap_or(Side::Center));
                let q = to_px(p);
                cv.line(q, q, 3.0, c, clip);
            }
            // Panel frame.
            cv.fill(x0, y0, x0 + PW, y0 + 1, [200, 200, 200]);
            cv.fill(x0, y0, x0 + 1, y0 + PH, [200, 200, 200]);
        }
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(|e| e.to_string())?;
        wr.write_image_data(&cv.px).map_err(|e| e.to_string())?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_a_png_of_the_right_size() {
        let mut f = Figure::new(vec![None, Some(0)], vec![Side::Center, Side::Left]);
        f.frames.push(vec![[0.0, 1.0, 0.0], [0.1, 0.0, 0.2]]);
        f.frames.push(vec![[0.0, 1.0, 0.5], [f32::NAN, 0.0, 0.0]]);
        let png = render(&[f], &[View::Front]).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let d = png::Decoder::new(std::io::Cursor::new(png));
        let r = d.read_info().unwrap();
        assert_eq!(
            (r.info().width, r.info().height),
            (2 * PW as u32, PH as u32)
        );
    }
}
