//! Top views of ground trajectories: commanded paths (dashed) against achieved root
//! trajectories (solid), seen from above with +Z up and +X to the left, equal scales
//! (`dfn generate --top-view`, the evaluation's path figures).

use super::canvas::{Canvas, GREY, Rgb};
use super::chart::{Chart, Mark, Series};

/// One trajectory of a [`top_view`]: ground points `[x, z]` (metres).
#[derive(Clone, Debug)]
pub struct Track {
    /// Legend label (empty: not in the legend).
    pub label: String,
    /// Colour.
    pub color: Rgb,
    /// Points `[x, z]`, in order.
    pub points: Vec<[f64; 2]>,
}

/// A `width x height` top view titled `title`: every `commanded` track dashed, every
/// `achieved` track as a line with a dot at its first point (where it starts).
pub fn top_view(
    title: &str,
    commanded: &[Track],
    achieved: &[Track],
    width: u32,
    height: u32,
) -> Canvas {
    let xy = |t: &Track| t.points.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>();
    let mut series: Vec<Series> = commanded
        .iter()
        .map(|t| Series {
            label: t.label.clone(),
            color: t.color,
            points: xy(t),
            mark: Mark::Dashed,
        })
        .collect();
    for t in achieved {
        series.push(Series {
            label: t.label.clone(),
            color: t.color,
            points: xy(t),
            mark: Mark::Line,
        });
        if let Some(p) = t.points.first() {
            series.push(Series {
                label: String::new(),
                color: GREY,
                points: vec![(p[0], p[1])],
                mark: Mark::Dots,
            });
        }
    }
    Chart {
        title: title.to_string(),
        x_label: "X (M), SEEN FROM ABOVE: +X TO THE LEFT".into(),
        y_label: "Z (M)".into(),
        series,
        equal_aspect: true,
        x_reversed: true,
        ..Default::default()
    }
    .render(width, height)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::palette;

    #[test]
    fn draws_left_of_centre_for_positive_x() {
        let cmd = Track {
            label: "COMMANDED".into(),
            color: palette(0),
            points: vec![[0.0, 0.0], [0.0, 4.0]],
        };
        // A trajectory drifting to +x (the character's left when facing +z).
        let got = Track {
            label: "ACHIEVED".into(),
            color: [200, 0, 0],
            points: (0..40).map(|k| [k as f64 * 0.05, k as f64 * 0.1]).collect(),
        };
        let c = top_view("T", &[cmd], &[got], 400, 400);
        // The red line's upper half lies left of the plot area's centre (x = 70 + 314 / 2).
        let red = |x: i32, y: i32| c.get(x, y) == Some([200, 0, 0]);
        let (mut left, mut right) = (0, 0);
        for y in 0..200 {
            for x in 0..400 {
                if red(x, y) {
                    if x < 227 { left += 1 } else { right += 1 }
                }
            }
        }
        assert!(left > 10 && right < left, "left {left} right {right}");
        assert!(c.to_png().unwrap().len() > 100);
    }
}
