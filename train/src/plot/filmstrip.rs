//! Stick-figure filmstrips: rows of figures, one cell per frame, all at one scale, seen in
//! an orthographic front or side view with the ground line and a 1 m scale bar. The evaluation,
//! `dfn data check` and `dfn generate --filmstrip` draw with it.

use super::canvas::{BLACK, Canvas, GREY, GRID, Rgb, WHITE};
use super::font::text_width;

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

/// The colour of a joint on the figure's left.
pub const LEFT: Rgb = [30, 90, 220];
/// The colour of a joint on the figure's right.
pub const RIGHT: Rgb = [220, 40, 40];
/// The colour of a joint on the mid-plane.
pub const MIDDLE: Rgb = [60, 60, 60];

impl StickSkeleton {
    /// From joint names: `Left*` blue, `Right*` red, the rest dark grey.
    pub fn from_names(names: &[String], parents: &[i32]) -> StickSkeleton {
        StickSkeleton {
            parents: parents.to_vec(),
            colors: names
                .iter()
                .map(|n| {
                    if n.starts_with("Left") {
                        LEFT
                    } else if n.starts_with("Right") {
                        RIGHT
                    } else {
                        MIDDLE
                    }
                })
                .collect(),
        }
    }

    /// From the rest-pose x coordinate of every joint (for rigs whose joint names follow no
    /// convention): more than 2 cm on +X (the figure's left) blue, on -X red, the rest dark
    /// grey.
    pub fn from_rest_x(parents: &[i32], rest_x: &[f32]) -> StickSkeleton {
        StickSkeleton {
            parents: parents.to_vec(),
            colors: rest_x
                .iter()
                .map(|&x| {
                    if x > 0.02 {
                        LEFT
                    } else if x < -0.02 {
                        RIGHT
                    } else {
                        MIDDLE
                    }
                })
                .collect(),
        }
    }
}

/// One row of a [`filmstrip`]: one figure's joint positions per frame (metres, +Y up, the
/// ground at y = 0, centred horizontally on the origin), each frame in its column's view. The evaluation
/// draws *root-relative facing-frame* positions (the first `3 J` values of the frame features:
/// ground point under the hips at the origin, the figure facing +Z, left = +X); `dfn generate`
/// world positions with each frame's horizontal centroid moved to the origin.
#[derive(Clone, Debug)]
pub struct FilmRow<'a> {
    /// Row label (drawn at the left).
    pub label: String,
    /// The figure's bones and colours.
    pub skeleton: &'a StickSkeleton,
    /// The view of each column; the last one also for every column after it. A row of one
    /// view has the view's name drawn under its label.
    pub views: Vec<View>,
    /// Frames, each `J` positions.
    pub frames: Vec<Vec<[f32; 3]>>,
}

impl FilmRow<'_> {
    /// The view of column `i` (the front view for a row that names none).
    fn view(&self, i: usize) -> View {
        let last = self.views.len().saturating_sub(1);
        self.views.get(i.min(last)).copied().unwrap_or(View::Front)
    }

    /// The name drawn under the label: the row's view when it has only one.
    fn view_name(&self) -> &'static str {
        match self.views.as_slice() {
            [v] => v.name(),
            _ => "",
        }
    }
}

/// Draw a filmstrip: one row per [`FilmRow`], one cell of `cell` pixels square per frame, all
/// at the same scale (`metres` across a cell), ground (y = 0) drawn as a line 8% above the
/// cell bottom, with a 1 m scale bar in the first cell. `column_labels` go above the columns.
pub fn filmstrip(
    rows: &[FilmRow],
    column_labels: &[String],
    title: &str,
    cell: u32,
    metres: f32,
) -> Canvas {
    let label_w = rows
        .iter()
        .map(|r| text_width(&r.label, 1).max(text_width(r.view_name(), 1)))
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
        let skel = row.skeleton;
        let y0 = top + head + ri as i32 * cell as i32;
        c.text(4, y0 + cell as i32 / 2 - 8, &row.label, 1, BLACK);
        c.text(4, y0 + cell as i32 / 2 + 4, row.view_name(), 1, GREY);
        let ground = y0 as f32 + cell as f32 * 0.92;
        for (fi, f) in row.frames.iter().enumerate() {
            let x0 = label_w + fi as i32 * cell as i32;
            c.rect(x0, y0, x0 + cell as i32 - 1, y0 + cell as i32 - 1, GRID);
            let cx = x0 as f32 + cell as f32 * 0.5;
            let view = row.view(fi);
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
                let h = match view {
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
            if view == View::Side {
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
    fn filmstrip_draws_every_row_with_its_skeleton() {
        let a = StickSkeleton::from_rest_x(&[-1, 0], &[0.0, 0.3]);
        let b = StickSkeleton::from_rest_x(&[-1, 0], &[0.0, -0.3]);
        let frame = vec![[0.0, 1.0, 0.0], [0.3, 0.0, 0.0]];
        let rows = [
            FilmRow {
                label: "A".into(),
                skeleton: &a,
                views: vec![View::Front],
                frames: vec![frame.clone(), frame.clone()],
            },
            FilmRow {
                label: "B".into(),
                skeleton: &b,
                views: vec![View::Front, View::Side],
                frames: vec![frame, vec![[f32::NAN; 3]; 2]],
            },
        ];
        let c = filmstrip(&rows, &["0".into(), "1".into()], "T", 100, 2.0);
        // Label column: "FRONT" (29 px) + 12; title and column labels: 26 + 14 px.
        assert_eq!((c.width, c.height), (41 + 2 * 100 + 4, 40 + 2 * 100 + 4));
        // Row A draws its left bone blue, row B its right bone red.
        let row_has = |r: u32, col: Rgb| {
            (40 + r * 100..40 + (r + 1) * 100)
                .any(|y| (0..c.width).any(|x| c.get(x as i32, y as i32) == Some(col)))
        };
        assert!(row_has(0, LEFT) && !row_has(0, RIGHT));
        assert!(row_has(1, RIGHT) && !row_has(1, LEFT));
    }
}
