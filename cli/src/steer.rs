//! `dfn generate`'s control flags (`docs/control.md`): the style, facing-frame velocity and
//! turn rate of a controllable model, or a path the character follows with the evaluation's
//! pure-pursuit follower (`dfn_train::eval::paths`), and the top-view PNG of the commanded
//! path or direction against the achieved root trajectory.

use dfn::generator::control::{clamped, has_locomotion};
use dfn::{Character, Control, Model};
use dfn_train::eval::paths::{Follower, PathSpec, WALK_SPEED, walk_style, walking_speed};
use dfn_train::plot::{Track, palette, top_view};
use std::path::PathBuf;

/// The control flags of `dfn generate`.
#[derive(clap::Args, Debug)]
pub struct SteerArgs {
    /// Style to move in, by name (`dfn inspect` lists a model's styles; controllable models
    /// only).
    #[arg(long)]
    style: Option<String>,
    /// Root velocity VX,VZ in m/s in the character's facing frame (+Z forward, +X to its
    /// left), clamped to the style's speed range; e.g. `0,1.2`.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_velocity)]
    velocity: Option<[f32; 2]>,
    /// Turn rate in rad/s (+ = turning left), clamped to the style's turn range.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_turn)]
    turn: Option<f32>,
    /// Follow a path: `circle:R` or `eight:R` (radius R m, starting where the character
    /// starts, along its facing, turning left first) or `waypoints:X1,Z1;X2,Z2;...` (world
    /// metres, in order; quote it for the shell).
    #[arg(long, conflicts_with_all = ["velocity", "turn"], value_parser = PathSpec::parse)]
    path: Option<PathSpec>,
    /// Speed along --path in m/s (default: a walking speed inside the style's range, 1.2 m/s
    /// where the range allows).
    #[arg(long, requires = "path")]
    speed: Option<f32>,
    /// Also draw a top-view PNG: the commanded path or direction (dashed) against the achieved
    /// root trajectory.
    #[arg(long)]
    top_view: Option<PathBuf>,
}

fn parse_velocity(text: &str) -> Result<[f32; 2], String> {
    let err = || format!("{text:?}: expected VX,VZ in m/s, e.g. 0,1.2");
    let (x, z) = text.split_once(',').ok_or_else(err)?;
    let v = [
        x.trim().parse::<f32>().map_err(|_| err())?,
        z.trim().parse::<f32>().map_err(|_| err())?,
    ];
    if v.iter().all(|c| c.is_finite() && c.abs() <= 20.0) {
        Ok(v)
    } else {
        Err(format!(
            "{text:?}: each component must be finite, within -20..=20 m/s"
        ))
    }
}

fn parse_turn(text: &str) -> Result<f32, String> {
    match text.trim().parse::<f32>() {
        Ok(w) if w.is_finite() && w.abs() <= 20.0 => Ok(w),
        _ => Err(format!(
            "{text:?}: expected a turn rate in rad/s within -20..=20"
        )),
    }
}

/// What the character is asked to do, resolved against the model.
pub struct Steer {
    /// The control from the first tick on.
    pub control: Control,
    path: Option<(PathSpec, f32)>,
    follower: Option<Follower>,
    top_view: Option<PathBuf>,
    /// Root `[x, z]` per tick.
    root: Vec<[f64; 2]>,
    /// Root yaw at the start.
    yaw0: f64,
    /// Commands the runtime uses after clamping (velocity, turn), for the commanded track.
    clamped: (Option<[f32; 2]>, Option<f32>),
    desc: String,
}

impl SteerArgs {
    fn wants_control(&self) -> bool {
        self.style.is_some()
            || self.velocity.is_some()
            || self.turn.is_some()
            || self.path.is_some()
    }

    /// Resolve the flags against `m` (called `name` in messages).
    pub fn resolve(&self, m: &Model, name: &str) -> Result<Steer, String> {
        let mut steer = Steer {
            control: Control::NONE,
            path: None,
            follower: None,
            top_view: self.top_view.clone(),
            root: Vec::new(),
            yaw0: 0.0,
            clamped: (None, None),
            desc: "FREE MOTION".into(),
        };
        if !self.wants_control() {
            return Ok(steer);
        }
        let Some(spec) = m.control() else {
            return Err(format!(
                "the model {name} takes no control (it has no styles; `dfn inspect` lists a model's): \
                 --style, --velocity, --turn and --path need a controllable model"
            ));
        };
        let style = match &self.style {
            Some(n) => Some(m.style_index(n).ok_or_else(|| {
                let names: Vec<&str> = spec.styles.iter().map(|s| s.name.as_str()).collect();
                format!("unknown style {n:?}; the model has: {}", names.join(", "))
            })?),
            None => None,
        };
        let style_name = style.map(|i| spec.styles[i].name.to_uppercase());
        if (self.velocity.is_some() || self.path.is_some()) && !has_locomotion(spec, style) {
            eprintln!(
                "note: style {} has no locomotion in the data (top speed below 0.3 m/s): it \
                 ignores velocity commands{}",
                self.style.as_deref().unwrap_or("-"),
                if self.path.is_some() {
                    " (the path only turns it)"
                } else {
                    ""
                }
            );
        }
        steer.control = Control {
            style,
            velocity: self.velocity,
            turn: self.turn,
        };
        steer.clamped = clamped(spec, style, self.velocity, self.turn);
        if let Some(p) = &self.path {
            let speed = match self.speed {
                Some(s) if s.is_finite() && (0.0..=dfn::Steering::MAX_SPEED).contains(&s) => s,
                Some(s) => return Err(format!("--speed {s} must be within 0..=20 m/s")),
                None => style
                    .or_else(|| walk_style(spec))
                    .map_or(WALK_SPEED, |i| walking_speed(&spec.styles[i])),
            };
            steer.desc = format!("PATH {} AT {speed:.2} M/S", p.name().to_uppercase());
            steer.path = Some((p.clone(), speed));
        } else {
            let mut d = Vec::new();
            if let Some(v) = self.velocity {
                d.push(format!("VELOCITY {},{} M/S", v[0], v[1]));
            }
            if let Some(w) = self.turn {
                d.push(format!("TURN {w} RAD/S"));
            }
            steer.desc = if d.is_empty() {
                "FREE MOTION".into()
            } else {
                d.join(" ")
            };
        }
        if let Some(s) = style_name {
            steer.desc = format!("{}, STYLE {s}", steer.desc);
        }
        Ok(steer)
    }
}

impl Steer {
    /// Start from the character's first pose: place the path at its root.
    pub fn start(&mut self, c: &Character) {
        let r = c.current_root();
        let p = [r.position[0] as f64, r.position[2] as f64];
        self.yaw0 = r.yaw as f64;
        if let Some((spec, speed)) = &self.path {
            self.follower = Some(Follower::new(spec.build(p, self.yaw0), *speed));
        }
        self.root.push(p);
    }

    /// Before each further tick: steer along the path.
    pub fn before_tick(&mut self, c: &mut Character) -> Result<(), String> {
        if let Some(f) = &mut self.follower {
            let r = c.current_root().position;
            c.set_steering(f.steer([r[0] as f64, r[2] as f64]))
                .map_err(|e| format!("steering: {e}"))?;
        }
        Ok(())
    }

    /// After each further tick: record the root.
    pub fn after_tick(&mut self, c: &Character) {
        let r = c.current_root().position;
        self.root.push([r[0] as f64, r[2] as f64]);
    }

    /// The commanded track: the path, or the clamped velocity and turn integrated from the
    /// start root (none for a command without velocity).
    fn commanded(&self, rate: f64) -> Option<Vec<[f64; 2]>> {
        if let Some(f) = &self.follower {
            return Some(f.path().outline());
        }
        let v = self.clamped.0?;
        let w = self.clamped.1.unwrap_or(0.0) as f64;
        let mut p = *self.root.first()?;
        let mut yaw = self.yaw0;
        let mut out = vec![p];
        for _ in 1..self.root.len() {
            yaw += w / rate;
            let (s, c) = yaw.sin_cos();
            let (vx, vz) = (v[0] as f64, v[1] as f64);
            p = [
                p[0] + (c * vx + s * vz) / rate,
                p[1] + (-s * vx + c * vz) / rate,
            ];
            out.push(p);
        }
        Some(out)
    }

    /// Print what was achieved and write the top view (when asked for).
    pub fn finish(&self, rate: f64) -> Result<(), String> {
        let n = self.root.len();
        let dist =
            |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        if let (Some(f), Some((spec, _))) = (&self.follower, &self.path) {
            // After the first second (of at most half the run).
            let settle = (rate.round() as usize).min(n / 2);
            let d: Vec<f64> = self.root[settle..]
                .iter()
                .map(|&q| f.path().distance(q))
                .collect();
            let mean = d.iter().sum::<f64>() / d.len().max(1) as f64;
            let max = d.iter().copied().fold(0.0, f64::max);
            println!(
                "path {}: {:.1} m of {:.1} m covered; distance to the path after the first \
                 {:.1} s: mean {mean:.3} m, max {max:.3} m",
                spec.name(),
                f.progress(),
                f.path().length(),
                settle as f64 / rate
            );
        } else if n >= 2 {
            let len: f64 = self.root.windows(2).map(|w| dist(w[0], w[1])).sum();
            println!(
                "root travelled {len:.2} m ({:.2} m/s), {:.2} m from the start",
                len * rate / (n - 1) as f64,
                dist(self.root[0], self.root[n - 1])
            );
        }
        let Some(p) = &self.top_view else {
            return Ok(());
        };
        crate::generate::ensure_parent(p)?;
        let commanded: Vec<Track> = self
            .commanded(rate)
            .map(|points| Track {
                label: "COMMANDED".into(),
                color: [90, 90, 90],
                points,
            })
            .into_iter()
            .collect();
        let achieved = Track {
            label: "ACHIEVED ROOT".into(),
            color: palette(0),
            points: self.root.clone(),
        };
        let title = format!("TOP VIEW: {}", self.desc);
        top_view(&title, &commanded, &[achieved], 720, 720).save_png(p)?;
        println!(
            "wrote top view to {} ({}; dashed: commanded, solid: achieved root, dot: start; \
             seen from above, +Z up, +X to the left)",
            p.display(),
            if commanded.is_empty() {
                "no velocity commanded"
            } else {
                "commanded vs achieved"
            }
        );
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn velocity_and_turn_flags_parse_and_reject() {
        assert_eq!(super::parse_velocity("-0.5, 1.2").unwrap(), [-0.5, 1.2]);
        for bad in ["", "1", "1,", "a,1", "1,nan", "30,0"] {
            assert!(super::parse_velocity(bad).is_err(), "{bad:?}");
        }
        assert_eq!(super::parse_turn("-0.5").unwrap(), -0.5);
        assert!(super::parse_turn("inf").is_err());
    }
}
