//! The held-out split: by clip, deterministic.

use super::Clip;
use std::collections::BTreeMap;

/// Mark held-out clips: within each (split group, class), counting the clips in load order,
/// every `every`-th clip (the 5th, 10th, ... for 5) of a (group, class) with at least 3 clips.
/// `group_of(clip)` is the clip's split group ([`JointMap::group`](super::JointMap::group)),
/// so a family never changes the split of another group. `every = 0` holds nothing out.
pub fn hold_out<'a>(clips: &mut [Clip], every: usize, group_of: impl Fn(&Clip) -> &'a str) {
    if every == 0 {
        return;
    }
    let key = |c: &Clip| (group_of(c).to_string(), c.class.clone());
    let mut total: BTreeMap<(String, String), usize> = BTreeMap::new();
    for c in clips.iter() {
        *total.entry(key(c)).or_default() += 1;
    }
    let mut seen: BTreeMap<(String, String), usize> = BTreeMap::new();
    for c in clips.iter_mut() {
        let k = key(c);
        if total[&k] >= 3 {
            let n = seen.entry(k).or_default();
            c.held_out = *n % every == every - 1;
            *n += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clip(family: &str, class: &str) -> Clip {
        Clip {
            family: family.into(),
            class: class.into(),
            name: String::new(),
            subject: String::new(),
            rotations: vec![],
            hips: vec![],
            features: vec![],
            quats: vec![],
            world: vec![],
            trimmed: 0,
            held_out: false,
            source_hip_height: 0.0,
            root_scale: 0.0,
            ground_shift: 0.0,
        }
    }

    #[test]
    fn every_fifth_clip_per_group_and_class() {
        // a and b share a group; c is its own: adding c never moves a's or b's split.
        let mut v: Vec<Clip> = (0..4).map(|_| clip("a", "walk")).collect();
        v.extend((0..3).map(|_| clip("b", "walk")));
        v.extend((0..5).map(|_| clip("c", "walk")));
        v.push(clip("c", "box"));
        v.push(clip("c", "box"));
        hold_out(&mut v, 5, |c| if c.family == "c" { "c" } else { "ab" });
        let held: Vec<usize> = (0..v.len()).filter(|&i| v[i].held_out).collect();
        assert_eq!(held, vec![4, 11]);
    }
}
