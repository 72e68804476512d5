//! The data pipeline: BVH clips of every skeleton family in the data directory that has a map
//! file -> the canonical skeleton -> 30 Hz frame features, quaternion targets, normalisation
//! statistics, classes, split (`docs/training.md`, "Data pipeline").
//!
//! One idea per module: [`family`] (map files, discovery), [`index`] (clip lists),
//! [`skeleton`] (canonical and source skeletons), [`rest`] (rest poses derived from motion),
//! [`retarget`] (motion onto the canonical skeleton), [`frames`] (resampling, trimming,
//! features), [`split`] (held-out clips), [`stats`](mod@stats) (normalisation).

pub mod family;
pub mod frames;
pub mod index;
pub mod rest;
pub mod retarget;
pub mod skeleton;
pub mod split;
pub mod stats;

pub use family::{Discovery, Ground, JointMap, Rest, RootPosition, RootScale, discover, maps_dir};
pub use frames::{
    GROUND_TRACK_HALF, clip_features, ground_track, leading_jumps, lowest_joint_median,
    lowest_joint_p5, lowest_joint_percentile, resample, tpose_lead, world_positions,
};
pub use index::{IndexEntry, read_index};
pub use rest::{MotionRest, RestFit, motion_rest};
pub use retarget::{Retargeted, retarget_bvh, retarget_clip};
pub use skeleton::{
    CANONICAL_OFFSETS, CMU_UNIT, GROUND_HEIGHT, bvh_skeleton, canonical_skeleton, hierarchy_key,
    mean_canonical_offsets, source_map,
};
pub use stats::stats;

use dfn::model::FacingJoints;
use dfn::skeleton::{Skeleton, canonical};
use dfn_io::bvh::Bvh;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The model rate the pipeline resamples to.
pub const RATE_HZ: f64 = 30.0;

/// Where the data lives: `$DFN_DATA_DIR`, default `<workspace>/../shared/data`.
pub fn data_dir() -> PathBuf {
    std::env::var_os("DFN_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("..")
                .join("..")
                .join("shared")
                .join("data")
        })
}

/// The canonical facing joints.
pub fn facing() -> FacingJoints {
    FacingJoints {
        left_hip: canonical::LEFT_HIP,
        right_hip: canonical::RIGHT_HIP,
        left_shoulder: canonical::LEFT_SHOULDER,
        right_shoulder: canonical::RIGHT_SHOULDER,
    }
}

/// One clip on the canonical skeleton at the model rate.
#[derive(Clone, Debug)]
pub struct Clip {
    /// Family.
    pub family: String,
    /// Class label.
    pub class: String,
    /// Clip name.
    pub name: String,
    /// Performer (`subject` column of the index; empty when absent).
    pub subject: String,
    /// Local rotations, `frames * J` (joint 0: hips world rotation).
    pub rotations: Vec<[f32; 4]>,
    /// Hips world positions (metres).
    pub hips: Vec<[f32; 3]>,
    /// Raw (unnormalised) features, `frames * (3J + 4)`.
    pub features: Vec<f32>,
    /// Quaternion decoder targets, `frames * J` (joint 0 relative to the facing frame).
    pub quats: Vec<[f32; 4]>,
    /// World joint positions, `frames * J`.
    pub world: Vec<[f32; 3]>,
    /// Leading frames trimmed as calibration T-pose.
    pub trimmed: usize,
    /// Held out from training.
    pub held_out: bool,
    /// Source rest hip height in file units (times the family's unit: metres).
    pub source_hip_height: f32,
    /// Root translation scale the retarget applied (canonical metres per file unit).
    pub root_scale: f32,
    /// Vertical shift applied to the hips by the ground handling (metres).
    pub ground_shift: f32,
}

impl Clip {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.hips.len()
    }
}

/// All clips plus the canonical skeleton and statistics.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// Canonical skeleton ([`canonical_skeleton`], metres).
    pub skeleton: Skeleton,
    /// Clips.
    pub clips: Vec<Clip>,
    /// Feature mean over training frames.
    pub mean: Vec<f32>,
    /// Feature std over training frames (floored).
    pub std: Vec<f32>,
    /// The map of every family loaded, by family.
    pub maps: BTreeMap<String, JointMap>,
    /// Families of the data directory that have an `index.tsv` but no map file, so were not
    /// loaded (only when the families were discovered, [`DataOptions::families`] empty).
    pub unmapped: Vec<String>,
    /// The motion-derived rest poses ([`Rest::Motion`] families), one per calibration group.
    pub rests: Vec<RestGroup>,
    /// Clips whose performer is off the floor ([`OFF_FLOOR`]), left out or flattened
    /// ([`DataOptions::off_floor`]).
    pub off_floor: Vec<OffFloor>,
}

/// How far above the floor ([`GROUND_HEIGHT`]) a clip's lowest joint may be at the median
/// frame (metres). A clip above it is left out of the dataset: its performer walks on
/// something that is not the flat floor (stairs, blocks, uneven terrain, a treadmill) or its
/// floor is mis-calibrated, and the model would learn to float above a game's flat ground.
/// Flight phases of runs and jumps are short, so they leave the median on the floor.
pub const OFF_FLOOR: f32 = 0.10;

/// A clip left out of the dataset because its performer is off the floor.
#[derive(Clone, Debug)]
pub struct OffFloor {
    /// Family.
    pub family: String,
    /// Class label.
    pub class: String,
    /// Clip name.
    pub name: String,
    /// Frames at the model rate.
    pub frames: usize,
    /// Median over frames of the lowest joint's height (metres, after the ground handling).
    pub lowest_median: f32,
    /// With [`OffFloorPolicy::Flatten`]: how its ground was moved.
    pub flattened: Option<Flattened>,
}

/// How the ground of a clip off the floor was brought to the floor
/// ([`OffFloorPolicy::Flatten`]).
#[derive(Clone, Copy, Debug)]
pub struct Flattened {
    /// The smallest and the largest downward move of a frame (metres).
    pub by: (f32, f32),
    /// 5th percentile over frames of the lowest joint's height afterwards (metres).
    pub low_p5: f32,
    /// 95th percentile over frames of the lowest joint's height afterwards (metres).
    pub low_p95: f32,
}

impl std::fmt::Display for OffFloor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let what = match self.flattened {
            None => "left out".to_string(),
            Some(l) => format!(
                "flattened: moved down {:.3}-{:.3} m (its lowest joint then spans {:.3} to \
                 {:.3} m, p5-p95)",
                l.by.0, l.by.1, l.low_p5, l.low_p95
            ),
        };
        write!(
            f,
            "{}/{} ({}, {:.2} min) {what}: off the floor (its lowest joint is {:.3} m above \
             the floor at the median frame, more than {OFF_FLOOR} m)",
            self.family,
            self.name,
            self.class,
            self.frames as f64 / RATE_HZ / 60.0,
            self.lowest_median - GROUND_HEIGHT,
        )
    }
}

impl Dataset {
    /// The clips not held out, in order.
    pub fn training_clips(&self) -> impl Iterator<Item = &Clip> {
        self.clips.iter().filter(|c| !c.held_out)
    }
}

/// One calibration group of a [`Rest::Motion`] family: the clips sharing one hierarchy.
#[derive(Clone, Debug)]
pub struct RestGroup {
    /// Family.
    pub family: String,
    /// The group's first clip (names the group in reports).
    pub first_clip: String,
    /// Clips in the group.
    pub clips: usize,
    /// The derived rest pose.
    pub rest: MotionRest,
}

/// Pipeline options.
#[derive(Clone, Debug)]
pub struct DataOptions {
    /// Families to read, in this order; empty (the default): every family of the data
    /// directory that has a map file ([`discover`]), sorted by name.
    pub families: Vec<String>,
    /// Keep only these classes (all when empty).
    pub classes: Vec<String>,
    /// Hold out every n-th clip of a (split group, class) that has at least 3 clips (0 = none).
    pub hold_out_every: usize,
    /// Read at most this many clips per family (0 = all), for smoke runs.
    pub max_clips: usize,
    /// What to do with the clips whose performer is off the floor ([`OFF_FLOOR`]).
    pub off_floor: OffFloorPolicy,
}

/// What the pipeline does with a clip whose performer is off the floor ([`OFF_FLOOR`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum OffFloorPolicy {
    /// Leave it out of the dataset.
    #[default]
    Leave,
    /// Keep it as it is (what models trained before the filter used).
    Keep,
    /// Keep it, with its ground brought to the floor frame by frame ([`flatten_off_floor`]).
    Flatten,
}

impl Default for DataOptions {
    fn default() -> Self {
        DataOptions {
            families: vec![],
            classes: vec![],
            hold_out_every: 5,
            max_clips: 0,
            off_floor: OffFloorPolicy::Leave,
        }
    }
}

/// Whether a clip's lowest joint at its median frame (`low`) is off the floor ([`OFF_FLOOR`];
/// a NaN height counts as off the floor).
fn is_off_floor(low: f32) -> bool {
    low.is_nan() || low > GROUND_HEIGHT + OFF_FLOOR
}

/// The record of a clip off the floor whose lowest joint's median height is `low`.
fn off_floor_record(c: &Clip, low: f32, flattened: Option<Flattened>) -> OffFloor {
    OffFloor {
        family: c.family.clone(),
        class: c.class.clone(),
        name: c.name.clone(),
        frames: c.frames(),
        lowest_median: low,
        flattened,
    }
}

/// Remove the clips whose performer is off the floor ([`OFF_FLOOR`]; `j` joints per frame of
/// `Clip::world`) and say which.
fn leave_out_off_floor(clips: &mut Vec<Clip>, j: usize) -> Vec<OffFloor> {
    let mut out = Vec::new();
    clips.retain(|c| {
        let low = lowest_joint_median(&c.world, j);
        if is_off_floor(low) {
            out.push(off_floor_record(c, low, None));
        }
        !is_off_floor(low)
    });
    out
}

/// Bring the ground of every clip whose performer is off the floor ([`OFF_FLOOR`]) to the
/// floor, frame by frame: each frame's hips move down by the clip's [`ground_track`] there,
/// less the median of the ground tracks of its class's clips on the floor (of every clip on the
/// floor when its class has none; [`GROUND_HEIGHT`] when no clip is). A walk over blocks or
/// uneven terrain then walks on the flat floor a game has (its hips' vertical motion changes by
/// the terrain's smoothed slope); the record's percentiles say how flat it came out. `skel` is
/// the canonical skeleton.
fn flatten_off_floor(clips: &mut [Clip], skel: &Skeleton) -> Vec<OffFloor> {
    let j = skel.len();
    let lows: Vec<f32> = clips
        .iter()
        .map(|c| lowest_joint_median(&c.world, j))
        .collect();
    let floors: Vec<f32> = clips
        .iter()
        .zip(&lows)
        .map(|(c, &l)| {
            if is_off_floor(l) {
                return f32::NAN;
            }
            let mut t = ground_track(&c.world, j);
            t.sort_by(f32::total_cmp);
            t.get(t.len() / 2).copied().unwrap_or(GROUND_HEIGHT)
        })
        .collect();
    let median_on = |class: Option<&str>| {
        let mut v: Vec<f32> = clips
            .iter()
            .zip(&floors)
            .filter(|(c, g)| !g.is_nan() && class.is_none_or(|k| c.class == k))
            .map(|(_, g)| *g)
            .collect();
        v.sort_by(f32::total_cmp);
        v.get(v.len() / 2).copied()
    };
    // Every target first, from the clips as they were.
    let targets: Vec<Option<f32>> = clips
        .iter()
        .zip(&lows)
        .map(|(c, &l)| {
            is_off_floor(l).then(|| {
                median_on(Some(&c.class))
                    .or_else(|| median_on(None))
                    .unwrap_or(GROUND_HEIGHT)
            })
        })
        .collect();
    let mut out = Vec::new();
    for ((c, &low), target) in clips.iter_mut().zip(&lows).zip(targets) {
        let Some(target) = target else { continue };
        let track = ground_track(&c.world, j);
        let mut by = (f32::INFINITY, f32::NEG_INFINITY);
        for (h, g) in c.hips.iter_mut().zip(&track) {
            let d = g - target;
            h[1] -= d;
            by = (by.0.min(d), by.1.max(d));
        }
        let mut d: Vec<f32> = track.iter().map(|g| g - target).collect();
        d.sort_by(f32::total_cmp);
        c.ground_shift -= d.get(d.len() / 2).copied().unwrap_or(0.0);
        let (features, quats, world) = clip_features(skel, &c.rotations, &c.hips);
        (c.features, c.quats, c.world) = (features, quats, world);
        let flattened = Flattened {
            by,
            low_p5: lowest_joint_percentile(&c.world, j, 5),
            low_p95: lowest_joint_percentile(&c.world, j, 95),
        };
        out.push(off_floor_record(c, low, Some(flattened)));
    }
    out
}

/// Retarget one BVH file of a family on its own (e.g. a priming prefix that is not in the
/// dataset): as [`load`] does, except that a [`Rest::Motion`] rest pose is derived from this
/// file's motion alone rather than from its whole calibration group. Hips positions before
/// any ground shift, at the file's rate.
pub fn retarget_file(b: &Bvh, map: &JointMap, skel: &Skeleton) -> Result<Retargeted, String> {
    let mut src = bvh_skeleton(b);
    let m = source_map(map, &src)?;
    if map.rest == Rest::Motion {
        src.rest_rotations = motion_rest(&src, &m, skel, &[b])?.skeleton.rest_rotations;
    }
    retarget_clip(b, &src, &m, skel, map)
}

/// A clip read from disk, not yet retargeted.
struct RawClip {
    entry: IndexEntry,
    bvh: Bvh,
    src: Skeleton,
    map: Vec<Option<usize>>,
}

/// Run the whole pipeline.
pub fn load(dir: &Path, opt: &DataOptions) -> Result<Dataset, String> {
    let (families, unmapped) = if opt.families.is_empty() {
        let d = discover(dir)?;
        (d.families, d.unmapped)
    } else {
        (opt.families.clone(), vec![])
    };
    let skel = canonical_skeleton();
    let j = skel.len();
    let mut maps = BTreeMap::new();
    let mut raw: Vec<RawClip> = Vec::new();
    for fam in &families {
        let map = JointMap::bundled(fam)?;
        let mut idx = read_index(dir, fam)?;
        if !opt.classes.is_empty() {
            idx.retain(|e| opt.classes.contains(&e.class));
        }
        if opt.max_clips > 0 {
            idx.truncate(opt.max_clips);
        }
        for e in idx {
            let b = Bvh::load(&e.path).map_err(|er| format!("{}: {er}", e.path.display()))?;
            let s = bvh_skeleton(&b);
            let m = source_map(&map, &s).map_err(|er| format!("{}: {er}", e.path.display()))?;
            raw.push(RawClip {
                entry: e,
                bvh: b,
                src: s,
                map: m,
            });
        }
        maps.insert(fam.clone(), map);
    }
    // Motion-derived rest poses, one per (family, hierarchy).
    let mut rests = Vec::new();
    let mut groups: BTreeMap<(String, String), Vec<usize>> = BTreeMap::new();
    for (i, r) in raw.iter().enumerate() {
        if maps[&r.entry.family].rest == Rest::Motion {
            groups
                .entry((r.entry.family.clone(), hierarchy_key(&r.src)))
                .or_default()
                .push(i);
        }
    }
    for ((fam, _), members) in groups {
        let first = &raw[members[0]];
        let bvhs: Vec<&Bvh> = members.iter().map(|&i| &raw[i].bvh).collect();
        let mr = motion_rest(&first.src, &first.map, &skel, &bvhs)
            .map_err(|e| format!("{}: rest pose: {e}", first.entry.path.display()))?;
        let name = first.entry.clip.clone();
        for &i in &members {
            raw[i].src.rest_rotations = mr.skeleton.rest_rotations.clone();
        }
        rests.push(RestGroup {
            family: fam,
            first_clip: name,
            clips: members.len(),
            rest: mr,
        });
    }
    let mut clips = Vec::new();
    for r in raw {
        let (e, b) = (r.entry, r.bvh);
        let fm = &maps[&e.family];
        let rt = retarget_clip(&b, &r.src, &r.map, &skel, fm)
            .map_err(|er| format!("{}: {er}", e.path.display()))?;
        let (rot, hips) = resample(&rt.rotations, &rt.hips, j, b.fps(), RATE_HZ);
        let world = world_positions(&skel, &rot, &hips);
        let lead = tpose_lead(&world, j);
        let lead = lead + leading_jumps(&world[lead * j..], j);
        let (rot, hips) = (rot[lead * j..].to_vec(), hips[lead..].to_vec());
        if hips.len() < 8 {
            continue;
        }
        clips.push(Clip {
            family: e.family,
            class: e.class,
            name: e.clip,
            subject: e.subject,
            rotations: rot,
            hips,
            features: vec![],
            quats: vec![],
            world: vec![],
            trimmed: lead,
            held_out: false,
            source_hip_height: rt.source_hip_height,
            root_scale: rt.root_scale,
            ground_shift: 0.0,
        });
    }
    // Ground: families captured on y = 0 stay; the others are shifted per clip so the 5th
    // percentile of their lowest joint matches the reference floor (the Daz files' feet float
    // 6-12 cm above y = 0, ACCAD Female1's about 5 cm).
    for c in clips.iter_mut() {
        if maps[&c.family].ground == Ground::Align {
            let g = lowest_joint_p5(&world_positions(&skel, &c.rotations, &c.hips), j);
            c.ground_shift = GROUND_HEIGHT - g;
            for h in c.hips.iter_mut() {
                h[1] += GROUND_HEIGHT - g;
            }
        }
        let (features, quats, world) = clip_features(&skel, &c.rotations, &c.hips);
        c.features = features;
        c.quats = quats;
        c.world = world;
    }
    // Split first, so leaving clips out never moves another clip's split.
    split::hold_out(&mut clips, opt.hold_out_every, |c| maps[&c.family].group());
    let off_floor = match opt.off_floor {
        OffFloorPolicy::Leave => leave_out_off_floor(&mut clips, j),
        OffFloorPolicy::Keep => vec![],
        OffFloorPolicy::Flatten => flatten_off_floor(&mut clips, &skel),
    };
    let (mean, std) = stats(&clips, 3 * j + 4);
    Ok(Dataset {
        skeleton: skel,
        clips,
        mean,
        std,
        maps,
        unmapped,
        rests,
        off_floor,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    #[test]
    fn tpose_detection() {
        let s = canonical::skeleton();
        let j = s.len();
        let mut rot = vec![[0.0, 0.0, 0.0, 1.0]; 10 * j];
        // Frames 4.. lower the arms.
        for f in 4..10 {
            rot[f * j + 9] = Quat::from_rotation_z(-1.2).to_array();
            rot[f * j + 13] = Quat::from_rotation_z(1.2).to_array();
        }
        let hips = vec![[0.0, 0.95, 0.0]; 10];
        let w = world_positions(&s, &rot, &hips);
        assert_eq!(tpose_lead(&w, j), 4);
    }

    /// A clip standing at `lift` m above the floor for `up` of its 20 frames.
    fn standing(name: &str, up: usize, lift: f32) -> Clip {
        let s = canonical_skeleton();
        let j = s.len();
        let rot = vec![[0.0, 0.0, 0.0, 1.0]; 20 * j];
        let floor = world_positions(&s, &rot[..j], &[[0.0, 0.0, 0.0]]);
        let low = floor.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
        let hips: Vec<[f32; 3]> = (0..20)
            .map(|f| {
                [
                    0.0,
                    GROUND_HEIGHT - low + if f < up { lift } else { 0.0 },
                    0.0,
                ]
            })
            .collect();
        Clip {
            family: "f".into(),
            class: "walk".into(),
            name: name.into(),
            subject: String::new(),
            world: world_positions(&s, &rot, &hips),
            rotations: rot,
            hips,
            features: vec![],
            quats: vec![],
            trimmed: 0,
            held_out: false,
            source_hip_height: 0.95,
            root_scale: 1.0,
            ground_shift: 0.0,
        }
    }

    #[test]
    fn clips_off_the_floor_are_left_out() {
        let j = canonical_skeleton().len();
        let mut clips = vec![
            standing("flat", 0, 0.0),
            // Jumps: a third of the frames in the air.
            standing("jumps", 6, 0.4),
            // On a block most of the time.
            standing("block", 12, 0.25),
            // Just under the limit all the time.
            standing("low", 20, OFF_FLOOR - 0.01),
        ];
        let out = leave_out_off_floor(&mut clips, j);
        let kept: Vec<&str> = clips.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(kept, ["flat", "jumps", "low"]);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].name, "block");
        assert!((out[0].lowest_median - GROUND_HEIGHT - 0.25).abs() < 1e-4);
        assert!(out[0].to_string().contains("f/block (walk"), "{}", out[0]);
    }

    /// A clip of `n` frames standing `lift` m above the floor from frame `from` on.
    fn stepping_up(name: &str, n: usize, from: usize, lift: f32) -> Clip {
        let skel = canonical_skeleton();
        let j = skel.len();
        let mut c = standing(name, 0, 0.0);
        c.rotations = vec![[0.0, 0.0, 0.0, 1.0]; n * j];
        c.hips = (0..n)
            .map(|f| {
                let mut h = c.hips[0];
                h[1] += if f >= from { lift } else { 0.0 };
                h
            })
            .collect();
        (c.features, c.quats, c.world) = clip_features(&skel, &c.rotations, &c.hips);
        c
    }

    #[test]
    fn clips_off_the_floor_are_flattened_onto_their_class_floor() {
        let skel = canonical_skeleton();
        let j = skel.len();
        let low = |c: &Clip, f: usize| {
            c.world[f * j..(f + 1) * j]
                .iter()
                .map(|p| p[1])
                .fold(f32::INFINITY, f32::min)
        };
        // On the floor for a second, then on a 0.25 m block for three.
        let block = stepping_up("block", 120, 30, 0.25);
        let before = block.features.clone();
        let mut clips = vec![
            stepping_up("flat", 60, 60, 0.0),
            stepping_up("low", 60, 0, 0.04),
            stepping_up("lower", 60, 0, 0.02),
            block,
        ];
        clips[2].class = "run".into();
        let out = flatten_off_floor(&mut clips, &skel);
        assert_eq!(clips.len(), 4, "nothing is left out");
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].name, "block");
        let l = out[0].flattened.expect("the record says how");
        // The walks on the floor stand at GROUND_HEIGHT and GROUND_HEIGHT + 0.04: the median
        // of those two (the upper) is the target; the run is another class.
        let target = GROUND_HEIGHT + 0.04;
        for f in [0, 10, 60, 100, 119] {
            assert!((low(&clips[3], f) - target).abs() < 1e-4, "frame {f}");
        }
        // The step itself is spread over a second.
        assert!(low(&clips[3], 30) > target + 0.05, "{}", low(&clips[3], 30));
        assert!(
            (l.by.0 + 0.04).abs() < 1e-4 && (l.by.1 - 0.21).abs() < 1e-4,
            "{:?}",
            l.by
        );
        assert!((clips[3].ground_shift + 0.21).abs() < 1e-4, "median move");
        assert!((l.low_p5 - target).abs() < 1e-4, "{}", l.low_p5);
        assert_ne!(clips[3].features, before, "features follow the hips");
        assert!(
            out[0]
                .to_string()
                .contains("flattened: moved down -0.040-0.210 m"),
            "{}",
            out[0]
        );
        // The clips on the floor are untouched.
        assert_eq!(clips[0].ground_shift, 0.0);
        assert!((low(&clips[1], 0) - (GROUND_HEIGHT + 0.04)).abs() < 1e-6);
        // A class with no clip on the floor goes to the median over every clip on it.
        let mut clips = vec![
            stepping_up("flat", 60, 60, 0.0),
            stepping_up("box", 60, 0, 0.3),
        ];
        clips[1].class = "boxing".into();
        flatten_off_floor(&mut clips, &skel);
        assert!((low(&clips[1], 30) - GROUND_HEIGHT).abs() < 1e-4);
    }
}
