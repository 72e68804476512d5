//! Rollout health while the dynamics stage trains (`docs/training.md`): at every checkpoint the
//! current networks are put into a model, one start per class (the runtime primed on the
//! first frames of the class's longest training clip, as the exported seed states are) is
//! rolled out with the runtime at the config's sampling, and `dfn train` warns when the
//! rollouts freeze (2-s windows whose mean joint speed is below a quarter of the class's data
//! speed, the evaluation's frozen test) or explode (a non-finite pose, a fault tick, or a joint
//! faster than twice the data's fastest).

use super::Prepared;
use crate::eval::metrics::{max_joint_speed, mean_joint_speed};
use crate::eval::{FROZEN_FRACTION, FROZEN_WINDOW_S};
use dfn::{Character, CharacterOptions, Model, Start};
use std::sync::Arc;

/// Seconds of each rollout.
pub const ROLLOUT_S: f64 = 30.0;
/// A run is warned about when more than this share of a class's windows is frozen.
pub const FROZEN_WARN: f64 = 0.25;

/// What the rollouts of one class did.
#[derive(Clone, Debug, PartialEq)]
pub struct Health {
    /// Class.
    pub class: String,
    /// Frozen 2-s windows.
    pub frozen: usize,
    /// 2-s windows.
    pub windows: usize,
    /// Ticks with a non-finite pose, a fault, or a joint faster than the limit.
    pub exploded: usize,
}

impl Health {
    /// The warning this class's rollouts call for, if any.
    pub fn warning(&self) -> Option<String> {
        let frozen = self.frozen as f64 > FROZEN_WARN * self.windows as f64;
        match (frozen, self.exploded > 0) {
            (false, false) => None,
            (f, e) => Some(format!(
                "rollouts from {} {}{}{}",
                self.class,
                if f {
                    format!("freeze ({} of {} 2-s windows)", self.frozen, self.windows)
                } else {
                    String::new()
                },
                if f && e { " and " } else { "" },
                if e {
                    format!("explode ({} ticks)", self.exploded)
                } else {
                    String::new()
                },
            )),
        }
    }
}

/// Per class: the data's mean joint speed (root-relative, m/s) and its largest world joint
/// speed.
fn data_speeds(p: &Prepared, class: &str, rate: f64) -> (f64, f64) {
    let j = p.data.skeleton.len();
    let fd = 3 * j + 4;
    let (mut sum, mut n, mut max) = (0.0f64, 0usize, 0.0f64);
    for c in p.data.training_clips().filter(|c| c.class == class) {
        let rel: Vec<&[f32]> = c.features.chunks_exact(fd).map(|x| &x[..3 * j]).collect();
        for w in rel.windows(2) {
            sum += mean_joint_speed(w[0], w[1], rate);
            n += 1;
        }
        let world: Vec<&[[f32; 3]]> = c.world.chunks_exact(j).collect();
        for w in world.windows(2) {
            max = max.max(max_joint_speed(w[0], w[1], rate));
        }
    }
    (sum / n.max(1) as f64, max)
}

/// Roll out `model` (the networks being trained) from one start per class of `p` and report.
pub fn check(model: Arc<Model>, p: &Prepared, prefix_frames: usize) -> Vec<Health> {
    let rate = model.rate_hz() as f64;
    let j = model.joint_count();
    let ticks = (ROLLOUT_S * rate) as usize;
    let win = (FROZEN_WINDOW_S * rate) as usize;
    let mut out = Vec::new();
    for (class, clip) in p.seed_clips() {
        let n = prefix_frames.min(clip.frames());
        let options = CharacterOptions {
            start: Start::Prefix {
                rotations: &clip.rotations[..n * j],
                hips: &clip.hips[..n],
            },
            ..Default::default()
        };
        let (speed, max_speed) = data_speeds(p, class, rate);
        let mut h = Health {
            class: class.to_string(),
            frozen: 0,
            windows: 0,
            exploded: 0,
        };
        let Ok(mut ch) = Character::new(model.clone(), &options) else {
            h.exploded = ticks;
            out.push(h);
            continue;
        };
        let rel = |ch: &Character| -> Vec<f32> {
            let r = ch.current_root().position;
            ch.world_positions()
                .iter()
                .flat_map(|w| [w[0] - r[0], w[1], w[2] - r[2]])
                .collect()
        };
        let (mut prev_rel, mut prev_world) = (rel(&ch), ch.world_positions().to_vec());
        let mut window_speed = 0.0;
        for t in 1..=ticks {
            let faults = ch.fault_ticks();
            ch.tick();
            let (r, w) = (rel(&ch), ch.world_positions());
            let bad = ch.fault_ticks() > faults
                || r.iter().any(|v| !v.is_finite())
                || max_joint_speed(&prev_world, w, rate) > 2.0 * max_speed;
            h.exploded += bad as usize;
            window_speed += mean_joint_speed(&prev_rel, &r, rate);
            if t % win == 0 {
                h.windows += 1;
                h.frozen += (window_speed / (win as f64) < FROZEN_FRACTION * speed) as usize;
                window_speed = 0.0;
            }
            prev_world.copy_from_slice(w);
            prev_rel = r;
        }
        out.push(h);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warnings_name_freezing_and_exploding_classes() {
        let h = |frozen, exploded| Health {
            class: "run".into(),
            frozen,
            windows: 15,
            exploded,
        };
        assert_eq!(h(3, 0).warning(), None);
        assert_eq!(
            h(4, 0).warning().unwrap(),
            "rollouts from run freeze (4 of 15 2-s windows)"
        );
        assert_eq!(
            h(0, 2).warning().unwrap(),
            "rollouts from run explode (2 ticks)"
        );
        assert!(h(9, 1).warning().unwrap().contains("windows) and explode"));
    }
}
