//! Paths on the ground and the pure-pursuit follower that walks a character along one with the
//! runtime's [`Steering::Toward`]: the control evaluation's path figures
//! (`docs/evaluation.md`, "Path following") and `dfn generate --path` use the same code.
//!
//! Coordinates are world metres on the ground, `[x, z]`. A circle and a figure-eight are
//! defined in the frame of the character's root where the path starts (the start point, its
//! facing `+z` and its left `+x`, `docs/control.md`), so a character starts on the path facing
//! along it; waypoints are world positions, visited in order from the start point.

use dfn::Steering;
use dfn::model::{ControlSpec, StyleInfo};
use std::f64::consts::TAU;

/// Spacing (m) of the samples a path is stored as.
pub const SPACING: f64 = 0.05;
/// The follower's look-ahead (m of arc length past the nearest path point).
pub const LOOKAHEAD: f64 = 1.0;
/// The follower looks for the nearest path point at most this far (m of arc length) behind
/// its progress...
pub const SEARCH_BACK: f64 = 0.5;
/// ...and at most this far ahead of it, so that it does not jump between the branches where a
/// figure-eight crosses itself.
pub const SEARCH_AHEAD: f64 = 2.0;
/// The walking speed (m/s) a path is walked at by default, clamped into the style's range
/// ([`walking_speed`]).
pub const WALK_SPEED: f32 = 1.2;

/// A path as `--path` takes it: `circle:R`, `eight:R` or `waypoints:x1,z1;x2,z2;...`.
#[derive(Clone, Debug, PartialEq)]
pub enum PathSpec {
    /// A circle of this radius (m) through the start point, turning left.
    Circle(f64),
    /// A figure-eight of two circles of this radius (m) touching at the start point: the left
    /// circle first, then the right one (back at the start point after `4 pi R`).
    Eight(f64),
    /// World positions `[x, z]` (m) visited in order from the start point; the path ends at
    /// the last one.
    Waypoints(Vec<[f64; 2]>),
}

impl PathSpec {
    /// Parse `circle:R`, `eight:R` (radius in metres, within 0.1..=1000) or
    /// `waypoints:x1,z1;x2,z2;...` (world metres, at least one point).
    pub fn parse(text: &str) -> Result<PathSpec, String> {
        let usage = "expected circle:R, eight:R or waypoints:x1,z1;x2,z2;... (metres)";
        let (kind, rest) = text
            .split_once(':')
            .ok_or_else(|| format!("path {text:?}: {usage}"))?;
        let radius = |r: &str| -> Result<f64, String> {
            match r.trim().parse::<f64>() {
                Ok(v) if v.is_finite() && (0.1..=1000.0).contains(&v) => Ok(v),
                _ => Err(format!(
                    "path {text:?}: the radius must be a number of metres within 0.1..=1000"
                )),
            }
        };
        match kind.trim().to_ascii_lowercase().as_str() {
            "circle" => Ok(PathSpec::Circle(radius(rest)?)),
            "eight" => Ok(PathSpec::Eight(radius(rest)?)),
            "waypoints" => {
                let mut pts = Vec::new();
                for p in rest.split(';').filter(|p| !p.trim().is_empty()) {
                    let bad = || format!("path {text:?}: waypoint {p:?} is not x,z (metres)");
                    let (x, z) = p.split_once(',').ok_or_else(bad)?;
                    let (x, z) = (
                        x.trim().parse::<f64>().map_err(|_| bad())?,
                        z.trim().parse::<f64>().map_err(|_| bad())?,
                    );
                    if !(x.is_finite() && z.is_finite() && x.abs() <= 1e5 && z.abs() <= 1e5) {
                        return Err(bad());
                    }
                    pts.push([x, z]);
                }
                if pts.is_empty() {
                    return Err(format!("path {text:?}: no waypoints; {usage}"));
                }
                Ok(PathSpec::Waypoints(pts))
            }
            _ => Err(format!("path {text:?}: unknown kind {kind:?}; {usage}")),
        }
    }

    /// A short name for reports and file names: `circle:3`, `eight:3`, `waypoints:4`.
    pub fn name(&self) -> String {
        match self {
            PathSpec::Circle(r) => format!("circle:{r}"),
            PathSpec::Eight(r) => format!("eight:{r}"),
            PathSpec::Waypoints(p) => format!("waypoints:{}", p.len()),
        }
    }

    /// The path for a character whose root is at `start` (`[x, z]`) facing `yaw` (rad, the
    /// runtime's convention: facing `(sin yaw, cos yaw)`).
    pub fn build(&self, start: [f64; 2], yaw: f64) -> GroundPath {
        let (s, c) = yaw.sin_cos();
        // Root frame (+x left, +z forward) -> world.
        let world = |p: [f64; 2]| {
            [
                start[0] + c * p[0] + s * p[1],
                start[1] - s * p[0] + c * p[1],
            ]
        };
        let circle = |r: f64, side: f64| -> Vec<[f64; 2]> {
            let n = ((TAU * r / SPACING).ceil() as usize).max(16);
            (0..n)
                .map(|k| {
                    let a = TAU * k as f64 / n as f64;
                    world([side * (r - r * a.cos()), r * a.sin()])
                })
                .collect()
        };
        match self {
            PathSpec::Circle(r) => GroundPath::new(circle(*r, 1.0), true),
            PathSpec::Eight(r) => {
                let mut p = circle(*r, 1.0);
                p.extend(circle(*r, -1.0));
                GroundPath::new(p, true)
            }
            PathSpec::Waypoints(w) => {
                let mut p = vec![start];
                p.extend(w.iter().copied());
                GroundPath::new(p, false)
            }
        }
    }
}

/// A path on the ground: a polyline sampled every [`SPACING`] metres or closer, open (from
/// the first point to the last) or closed (the last point joins the first).
#[derive(Clone, Debug, PartialEq)]
pub struct GroundPath {
    pts: Vec<[f64; 2]>,
    /// Arc length at each sample.
    cum: Vec<f64>,
    length: f64,
    closed: bool,
}

impl GroundPath {
    /// The polyline through `corners` (at least one), resampled so that no two consecutive
    /// samples are more than [`SPACING`] apart; closed joins the last corner to the first.
    pub fn new(corners: Vec<[f64; 2]>, closed: bool) -> GroundPath {
        let mut pts: Vec<[f64; 2]> = Vec::new();
        let n = corners.len();
        let segs = if closed { n } else { n.saturating_sub(1) };
        for i in 0..segs {
            let (a, b) = (corners[i], corners[(i + 1) % n]);
            let d = dist(a, b);
            let k = ((d / SPACING).ceil() as usize).max(1);
            for t in 0..k {
                let f = t as f64 / k as f64;
                pts.push([a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f]);
            }
        }
        if !closed || pts.is_empty() {
            pts.extend(corners.last().copied());
        }
        let mut cum = Vec::with_capacity(pts.len());
        let mut s = 0.0;
        for (i, p) in pts.iter().enumerate() {
            if i > 0 {
                s += dist(pts[i - 1], *p);
            }
            cum.push(s);
        }
        let length = if closed && pts.len() > 1 {
            s + dist(pts[pts.len() - 1], pts[0])
        } else {
            s
        };
        GroundPath {
            pts,
            cum,
            length,
            closed,
        }
    }

    /// The samples, in order.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.pts
    }

    /// The samples of a drawing: closed paths repeat the first point at the end.
    pub fn outline(&self) -> Vec<[f64; 2]> {
        let mut v = self.pts.clone();
        if self.closed {
            v.extend(self.pts.first().copied());
        }
        v
    }

    /// Total arc length (m; one lap of a closed path).
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Whether the path is closed.
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// The point at arc length `s` (wrapped for a closed path, clamped for an open one).
    pub fn point_at(&self, s: f64) -> [f64; 2] {
        if self.pts.len() < 2 || self.length <= 0.0 {
            return self.pts.first().copied().unwrap_or([0.0; 2]);
        }
        let s = if self.closed {
            s.rem_euclid(self.length)
        } else {
            s.clamp(0.0, self.length)
        };
        let i = self.cum.partition_point(|&c| c <= s).saturating_sub(1);
        let a = self.pts[i];
        let (b, end) = if i + 1 < self.pts.len() {
            (self.pts[i + 1], self.cum[i + 1])
        } else {
            (self.pts[0], self.length)
        };
        let seg = end - self.cum[i];
        let f = if seg > 0.0 {
            ((s - self.cum[i]) / seg).clamp(0.0, 1.0)
        } else {
            0.0
        };
        [a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f]
    }

    /// Distance (m) from `p` to the nearest point of the path (its segments, not only the
    /// samples).
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        let n = self.pts.len();
        if n == 1 {
            return dist(p, self.pts[0]);
        }
        let segs = if self.closed { n } else { n - 1 };
        (0..segs)
            .map(|i| segment_distance(p, self.pts[i], self.pts[(i + 1) % n]))
            .fold(f64::INFINITY, f64::min)
    }

    /// The arc length of the sample nearest to `p` among those whose arc length lies within
    /// `[s - back, s + ahead]` (unwrapped: on a closed path the result continues past one lap).
    fn nearest_near(&self, p: [f64; 2], s: f64, back: f64, ahead: f64) -> f64 {
        let mut best = (f64::INFINITY, s);
        for (q, &c) in self.pts.iter().zip(&self.cum) {
            let mut d = c - s;
            if self.closed && self.length > 0.0 {
                // The copy of this sample nearest to the progress.
                d = (d + 0.5 * self.length).rem_euclid(self.length) - 0.5 * self.length;
            }
            if d < -back || d > ahead {
                continue;
            }
            let e = dist(p, *q);
            if e < best.0 {
                best = (e, s + d);
            }
        }
        best.1
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (ab, ap) = ([b[0] - a[0], b[1] - a[1]], [p[0] - a[0], p[1] - a[1]]);
    let l2 = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if l2 > 0.0 {
        ((ap[0] * ab[0] + ap[1] * ab[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    dist(p, [a[0] + ab[0] * t, a[1] + ab[1] * t])
}

/// Pure pursuit along a [`GroundPath`]: every tick, the nearest path point to the character's
/// root (searched around the progress so far, [`SEARCH_BACK`] / [`SEARCH_AHEAD`]) becomes the
/// new progress, and the character steers toward the point [`LOOKAHEAD`] metres further
/// along the path ([`Steering::Toward`] at the follower's speed). An open path ends at its
/// last point, where `Toward` slows the character down and stops it.
#[derive(Clone, Debug)]
pub struct Follower {
    path: GroundPath,
    progress: f64,
    speed: f32,
}

impl Follower {
    /// Follow `path` from its start at `speed` m/s.
    pub fn new(path: GroundPath, speed: f32) -> Follower {
        Follower {
            path,
            progress: 0.0,
            speed,
        }
    }

    /// The path.
    pub fn path(&self) -> &GroundPath {
        &self.path
    }

    /// Arc length (m) covered so far (past one lap on a closed path).
    pub fn progress(&self) -> f64 {
        self.progress
    }

    /// Whether an open path's end is reached (within [`Steering::ARRIVE_RADIUS`] of it).
    pub fn arrived(&self, root: [f64; 2]) -> bool {
        !self.path.closed
            && self.path.length - self.progress < SPACING
            && dist(root, self.path.point_at(self.path.length)) < Steering::ARRIVE_RADIUS as f64
    }

    /// Update the progress from the root position `root` (`[x, z]`) and return the steering
    /// for the next tick.
    pub fn steer(&mut self, root: [f64; 2]) -> Steering {
        self.progress = self
            .path
            .nearest_near(root, self.progress, SEARCH_BACK, SEARCH_AHEAD);
        // Never before the start (a character that steps back at first has covered nothing).
        self.progress = self.progress.max(0.0);
        if !self.path.closed {
            self.progress = self.progress.min(self.path.length);
        }
        let t = self.path.point_at(self.progress + LOOKAHEAD);
        Steering::Toward {
            target: [t[0] as f32, t[1] as f32],
            speed: self.speed,
        }
    }
}

/// The style a path is walked in by default: the one named `walk` when it has locomotion
/// (speed `hi` at least `dfn::generator::control::MIN_LOCOMOTION_SPEED`), else the locomotion
/// style with the lowest top speed; `None` when no style has locomotion.
pub fn walk_style(spec: &ControlSpec) -> Option<usize> {
    let min = dfn::generator::control::MIN_LOCOMOTION_SPEED;
    let moving = |s: &StyleInfo| s.speed[1] >= min;
    spec.styles
        .iter()
        .position(|s| s.name == "walk" && moving(s))
        .or_else(|| {
            spec.styles
                .iter()
                .enumerate()
                .filter(|(_, s)| moving(s))
                .min_by(|a, b| a.1.speed[1].total_cmp(&b.1.speed[1]))
                .map(|(i, _)| i)
        })
}

/// A walking speed inside a style's data range: [`WALK_SPEED`] clamped to the middle 60 % of
/// `[lo, hi]` (the ends of the range are where the data is thin).
pub fn walking_speed(style: &StyleInfo) -> f32 {
    let [lo, hi] = style.speed;
    let w = (hi - lo).max(0.0);
    WALK_SPEED.clamp(lo + 0.2 * w, (hi - 0.2 * w).max(lo + 0.2 * w))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_and_reject() {
        assert_eq!(PathSpec::parse("circle:3").unwrap(), PathSpec::Circle(3.0));
        assert_eq!(PathSpec::parse("Eight: 2.5").unwrap(), PathSpec::Eight(2.5));
        assert_eq!(
            PathSpec::parse("waypoints:1,2; -3,4.5;").unwrap(),
            PathSpec::Waypoints(vec![[1.0, 2.0], [-3.0, 4.5]])
        );
        for bad in [
            "",
            "circle",
            "circle:",
            "circle:0",
            "circle:-1",
            "circle:nan",
            "square:3",
            "waypoints:",
            "waypoints:1",
            "waypoints:1,x",
            "waypoints:1,inf",
        ] {
            assert!(PathSpec::parse(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn circle_starts_at_the_root_along_its_facing_and_turns_left() {
        // Facing +x (yaw pi/2): the character's left is -z.
        let p = PathSpec::Circle(3.0).build([1.0, 2.0], std::f64::consts::FRAC_PI_2);
        assert!(p.is_closed());
        assert!((p.length() - TAU * 3.0).abs() < 0.01, "{}", p.length());
        let a = p.point_at(0.0);
        assert!(dist(a, [1.0, 2.0]) < 1e-9);
        let b = p.point_at(0.5);
        assert!(b[0] > 1.4 && b[1] < 2.0, "{b:?}");
        // The centre is 3 m to the left: every sample is 3 m from it.
        for q in p.points() {
            assert!((dist(*q, [1.0, -1.0]) - 3.0).abs() < 1e-9);
        }
        assert!(p.distance([1.0, -1.0]) > 2.99);
        assert!(p.distance([1.0, 2.0]) < 1e-9);
    }

    #[test]
    fn eight_returns_through_the_start_on_both_sides() {
        let p = PathSpec::Eight(2.0).build([0.0, 0.0], 0.0);
        assert!((p.length() - 2.0 * TAU * 2.0).abs() < 0.02);
        let quarter = p.point_at(0.5 * std::f64::consts::PI * 2.0);
        assert!(quarter[0] > 1.9, "left circle first: {quarter:?}");
        let later = p.point_at(p.length() * 0.75);
        assert!(later[0] < -1.9, "then the right circle: {later:?}");
        assert!(dist(p.point_at(p.length()), [0.0, 0.0]) < 1e-9);
    }

    #[test]
    fn follower_tracks_progress_through_the_crossing() {
        let path = PathSpec::Eight(3.0).build([0.0, 0.0], 0.0);
        let len = path.length();
        let mut f = Follower::new(path.clone(), 1.0);
        // A root that moves exactly along the path: the progress follows it past the crossing
        // and past one lap, and the target stays ahead on the same branch.
        let mut s = 0.0;
        while s < 1.5 * len {
            let st = f.steer(path.point_at(s));
            assert!((f.progress() - s).abs() < 0.06, "{} vs {s}", f.progress());
            let Steering::Toward { target, speed } = st else {
                panic!("{st:?}")
            };
            assert_eq!(speed, 1.0);
            let t = [target[0] as f64, target[1] as f64];
            assert!(dist(t, path.point_at(s + LOOKAHEAD)) < 0.06);
            s += 0.04;
        }
    }

    #[test]
    fn open_path_ends_at_its_last_waypoint() {
        let path = PathSpec::Waypoints(vec![[0.0, 2.0], [2.0, 2.0]]).build([0.0, 0.0], 0.0);
        assert!(!path.is_closed());
        assert!((path.length() - 4.0).abs() < 1e-9);
        let mut f = Follower::new(path, 1.0);
        assert!(!f.arrived([0.0, 0.0]));
        let mut p = [0.0, 0.0];
        for _ in 0..2000 {
            let Steering::Toward { target, .. } = f.steer(p) else {
                unreachable!()
            };
            // Step 2 cm toward the target.
            let d = [target[0] as f64 - p[0], target[1] as f64 - p[1]];
            let n = (d[0] * d[0] + d[1] * d[1]).sqrt();
            if n > 0.02 {
                p = [p[0] + 0.02 * d[0] / n, p[1] + 0.02 * d[1] / n];
            }
        }
        assert!(dist(p, [2.0, 2.0]) < 0.05, "{p:?}");
        assert!(f.arrived(p));
    }

    #[test]
    fn walking_speed_stays_inside_the_range() {
        let spec = dfn::fixture::control_spec();
        assert_eq!(walk_style(&spec), Some(1));
        assert_eq!(walking_speed(&spec.styles[1]), 1.2);
        let slow = StyleInfo {
            speed: [0.3, 0.8],
            ..spec.styles[1].clone()
        };
        assert!((walking_speed(&slow) - 0.7).abs() < 1e-6);
        let mut idle_only = spec.clone();
        idle_only.styles.truncate(1);
        assert_eq!(walk_style(&idle_only), None);
    }
}
