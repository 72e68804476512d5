//! The data pipeline: CMU BVH clips of two skeleton families -> the canonical skeleton ->
//! 30 Hz frame features, quaternion targets, normalisation statistics, classes, split.

use dfn::generator::features::{facing_relative, facing_yaw, frame_features};
use dfn::model::FacingJoints;
use dfn::retarget::Retarget;
use dfn::skeleton::{Skeleton, canonical, forward_kinematics};
use dfn_io::bvh::Bvh;
use glam::{Quat, Vec3};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The model rate the pipeline resamples to.
pub const RATE_HZ: f64 = 30.0;
/// CMU ASF length unit in metres.
pub const CMU_UNIT: f32 = 0.056_444;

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

/// A joint map file (`assets/joint_maps/*.ron`): canonical joint name -> source joint name.
#[derive(Clone, Debug, Deserialize)]
pub struct JointMap {
    /// Skeleton family (the data sub-directory).
    pub family: String,
    /// Canonical name -> source name (`X_End` = X's End Site).
    pub joints: BTreeMap<String, String>,
}

impl JointMap {
    /// Read a map from RON.
    pub fn load(path: &Path) -> Result<JointMap, String> {
        let t = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        ron::from_str(&t).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// The bundled map of a family.
    pub fn bundled(family: &str) -> Result<JointMap, String> {
        Self::load(
            &Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../assets/joint_maps")
                .join(format!("{family}.ron")),
        )
    }
}

/// A BVH hierarchy as a [`Skeleton`], End Sites appended as leaf joints `X_End`.
pub fn bvh_skeleton(b: &Bvh) -> Skeleton {
    let mut s = Skeleton {
        names: b.joints.iter().map(|j| j.name.clone()).collect(),
        parents: b
            .joints
            .iter()
            .map(|j| j.parent.map(|p| p as i32).unwrap_or(-1))
            .collect(),
        offsets: b.joints.iter().map(|j| j.offset).collect(),
        rest_rotations: vec![[0.0, 0.0, 0.0, 1.0]; b.joints.len()],
    };
    for (i, j) in b.joints.iter().enumerate() {
        if let Some(e) = j.end_site {
            s.names.push(format!("{}_End", j.name));
            s.parents.push(i as i32);
            s.offsets.push(e);
            s.rest_rotations.push([0.0, 0.0, 0.0, 1.0]);
        }
    }
    s
}

/// One row of `index.tsv`.
#[derive(Clone, Debug)]
pub struct IndexEntry {
    /// Family (data sub-directory).
    pub family: String,
    /// Class label.
    pub class: String,
    /// Clip name.
    pub clip: String,
    /// Frames per the index.
    pub frames: usize,
    /// File path.
    pub path: PathBuf,
}

/// Read `<dir>/<family>/index.tsv`.
pub fn read_index(dir: &Path, family: &str) -> Result<Vec<IndexEntry>, String> {
    let p = dir.join(family).join("index.tsv");
    let t = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
    let mut lines = t.lines();
    let head: Vec<&str> = lines.next().unwrap_or("").split('\t').collect();
    let col = |n: &str| {
        head.iter()
            .position(|h| *h == n)
            .ok_or_else(|| format!("{}: no column {n}", p.display()))
    };
    let (ci, cc, cf) = (col("class")?, col("clip")?, col("frames")?);
    let mut out = Vec::new();
    for l in lines.filter(|l| !l.trim().is_empty()) {
        let f: Vec<&str> = l.split('\t').collect();
        let get = |i: usize| f.get(i).copied().unwrap_or("");
        out.push(IndexEntry {
            family: family.to_string(),
            class: get(ci).to_string(),
            clip: get(cc).to_string(),
            frames: get(cf).parse().unwrap_or(0),
            path: dir
                .join(family)
                .join(get(ci))
                .join(format!("{}.bvh", get(cc))),
        });
    }
    Ok(out)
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
    /// Canonical skeleton with the mean CMU bone offsets (metres).
    pub skeleton: Skeleton,
    /// Clips.
    pub clips: Vec<Clip>,
    /// Feature mean over training frames.
    pub mean: Vec<f32>,
    /// Feature std over training frames (floored).
    pub std: Vec<f32>,
}

/// Pipeline options.
#[derive(Clone, Debug)]
pub struct DataOptions {
    /// Families to read (`cmu`, `cmu_daz`).
    pub families: Vec<String>,
    /// Keep only these classes (all when empty).
    pub classes: Vec<String>,
    /// Hold out every n-th clip of a class that has at least 3 clips (0 = none).
    pub hold_out_every: usize,
    /// Read at most this many clips per family (0 = all), for smoke runs.
    pub max_clips: usize,
}

impl Default for DataOptions {
    fn default() -> Self {
        DataOptions {
            families: vec!["cmu".into(), "cmu_daz".into()],
            classes: vec![],
            hold_out_every: 5,
            max_clips: 0,
        }
    }
}

fn rest_world(s: &Skeleton) -> Vec<Vec3> {
    s.rest_positions()
        .into_iter()
        .map(Vec3::from_array)
        .collect()
}

/// Map canonical joints to source indices.
fn source_map(map: &JointMap, src: &Skeleton) -> Result<Vec<Option<usize>>, String> {
    canonical::NAMES
        .iter()
        .map(|n| match map.joints.get(*n) {
            None => Ok(None),
            Some(s) => src
                .joint_index(s)
                .map(Some)
                .ok_or_else(|| format!("source skeleton has no joint {s:?} (for {n})")),
        })
        .collect()
}

/// The canonical skeleton: canonical topology with the mean bone offsets of the CMU family.
pub fn canonical_skeleton(cmu: &[(Skeleton, Vec<Option<usize>>)]) -> Skeleton {
    let mut s = canonical::skeleton();
    if cmu.is_empty() {
        return s;
    }
    for j in 1..s.len() {
        let p = s.parents[j] as usize;
        let mut acc = Vec3::ZERO;
        let mut n = 0;
        for (src, map) in cmu {
            if let (Some(a), Some(b)) = (map[j], map[p]) {
                let w = rest_world(src);
                acc += (w[a] - w[b]) * CMU_UNIT;
                n += 1;
            }
        }
        if n > 0 {
            s.offsets[j] = (acc / n as f32).to_array();
        }
    }
    s
}

/// Resample (rotations, hips) frames of `j` joints from `fps` to `rate` (slerp / lerp).
pub fn resample(
    rot: &[[f32; 4]],
    hips: &[[f32; 3]],
    j: usize,
    fps: f64,
    rate: f64,
) -> (Vec<[f32; 4]>, Vec<[f32; 3]>) {
    let n = hips.len();
    if (fps - rate).abs() < 1e-6 || n < 2 || fps.is_nan() || fps <= 0.0 {
        return (rot.to_vec(), hips.to_vec());
    }
    // The small epsilon keeps the last frame when `fps` is a rounded rate (30.00003).
    let m = ((n - 1) as f64 / fps * rate + 1e-3).floor() as usize + 1;
    let mut r = Vec::with_capacity(m * j);
    let mut h = Vec::with_capacity(m);
    for k in 0..m {
        let t = k as f64 / rate * fps;
        let i = (t.floor() as usize).min(n - 2);
        let a = ((t - i as f64) as f32).clamp(0.0, 1.0);
        for q in 0..j {
            let qa = Quat::from_array(rot[i * j + q]);
            let qb = Quat::from_array(rot[(i + 1) * j + q]);
            r.push(qa.slerp(qb, a).to_array());
        }
        h.push(
            Vec3::from_array(hips[i])
                .lerp(Vec3::from_array(hips[i + 1]), a)
                .to_array(),
        );
    }
    (r, h)
}

/// World positions of canonical frames.
pub fn world_positions(skel: &Skeleton, rot: &[[f32; 4]], hips: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let j = skel.len();
    let mut out = Vec::with_capacity(hips.len() * j);
    let mut local = vec![Quat::IDENTITY; j];
    let mut p = vec![Vec3::ZERO; j];
    let mut r = vec![Quat::IDENTITY; j];
    for (f, h) in hips.iter().enumerate() {
        for (l, q) in local.iter_mut().zip(&rot[f * j..(f + 1) * j]) {
            *l = Quat::from_array(*q);
        }
        forward_kinematics(skel, &local, Vec3::from_array(*h), &mut p, &mut r);
        out.extend(p.iter().map(|v| v.to_array()));
    }
    out
}

/// Leading frames in the calibration T-pose: both arms (shoulder to hand) within 20 degrees of
/// horizontal and straight (elbow angle under 20 degrees).
pub fn tpose_lead(world: &[[f32; 3]], j: usize) -> usize {
    let frames = world.len() / j;
    let arm_t = |f: usize, a: usize, b: usize, c: usize| {
        let p = |k: usize| Vec3::from_array(world[f * j + k]);
        let (u, l) = (p(b) - p(a), p(c) - p(b));
        let elev = (u + l).normalize_or_zero().y.abs().asin().to_degrees();
        elev < 20.0 && u.angle_between(l).to_degrees() < 20.0
    };
    (0..frames)
        .take_while(|&f| arm_t(f, 9, 10, 11) && arm_t(f, 13, 14, 15))
        .count()
}

/// 5th percentile over frames of the lowest joint's height.
pub fn lowest_joint_p5(world: &[[f32; 3]], j: usize) -> f32 {
    let mut low: Vec<f32> = world
        .chunks_exact(j)
        .map(|f| f.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min))
        .collect();
    if low.is_empty() {
        return 0.0;
    }
    low.sort_by(f32::total_cmp);
    low[low.len() / 20]
}

/// Leading frames (at most 10) whose step to the next frame moves some joint faster than
/// 9 m/s (above the data's 99th percentile of about 7 m/s): calibration poses that jump into
/// the motion (the first frame of every Daz clip).
pub fn leading_jumps(world: &[[f32; 3]], j: usize) -> usize {
    let frames = world.len() / j;
    let speed = |f: usize| {
        (0..j)
            .map(|k| {
                (Vec3::from_array(world[(f + 1) * j + k]) - Vec3::from_array(world[f * j + k]))
                    .length()
            })
            .fold(0.0, f32::max)
            * RATE_HZ as f32
    };
    (0..frames.saturating_sub(1).min(10))
        .take_while(|&f| speed(f) > 9.0)
        .count()
}

/// Features, quaternion targets and world positions of a canonical clip.
pub fn clip_features(
    skel: &Skeleton,
    rot: &[[f32; 4]],
    hips: &[[f32; 3]],
) -> (Vec<f32>, Vec<[f32; 4]>, Vec<[f32; 3]>) {
    let j = skel.len();
    let n = hips.len();
    let fd = 3 * j + 4;
    let world = world_positions(skel, rot, hips);
    let fj = facing();
    let yaw: Vec<f32> = (0..n)
        .map(|f| facing_yaw(&world[f * j..(f + 1) * j], &fj))
        .collect();
    let mut feats = vec![0.0; n * fd];
    let mut quats = rot.to_vec();
    for f in 0..n {
        let (a, b) = if f + 1 < n {
            (f, f + 1)
        } else {
            (f.saturating_sub(1), f)
        };
        let w = |k: usize| &world[k * j..(k + 1) * j];
        frame_features(
            w(f),
            yaw[f],
            (w(a), yaw[a]),
            (w(b), yaw[b]),
            &mut feats[f * fd..(f + 1) * fd],
        );
        quats[f * j] = facing_relative(rot[f * j], yaw[f]);
    }
    (feats, quats, world)
}

/// Retarget every frame of `b` (whose hierarchy is `src`, see [`bvh_skeleton`]) onto the
/// canonical skeleton `skel` with the joint map `map` (canonical joint -> source joint): local
/// rotations (`frames * J`, joint 0 = hips world rotation) and hips positions in metres, at the
/// file's rate.
pub fn retarget_bvh(
    b: &Bvh,
    src: &Skeleton,
    map: &[Option<usize>],
    skel: &Skeleton,
) -> Result<dfn_io::canonical::Prefix, String> {
    // Rest directions aligned per bone, but not at the root: every BVH rest frame is
    // world-aligned already, and the Daz hip sits below its thighs (aligning it flips it).
    let rt = Retarget::with_root_alignment(src, skel, map, true, false, None)
        .map_err(|e| e.to_string())?;
    let j = skel.len();
    let mut sc = rt.scratch();
    let mut q = vec![[0.0, 0.0, 0.0, 1.0]; src.len()];
    let mut out = vec![[0.0; 4]; j];
    let mut rot = Vec::with_capacity(b.frames * j);
    let mut hips = Vec::with_capacity(b.frames);
    for f in 0..b.frames {
        for (k, r) in q.iter_mut().enumerate().take(b.joints.len()) {
            *r = b.local_rotation(f, k);
        }
        let root = rt
            .apply(&q, b.local_translation(f, 0), &mut sc, &mut out)
            .ok_or("retarget buffers")?;
        rot.extend_from_slice(&out);
        hips.push(root);
    }
    Ok((rot, hips))
}

/// Run the whole pipeline.
pub fn load(dir: &Path, opt: &DataOptions) -> Result<Dataset, String> {
    // Read every clip's BVH first (the canonical offsets need all CMU skeletons).
    let mut raw = Vec::new();
    for fam in &opt.families {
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
            raw.push((e, b, s, m));
        }
    }
    let cmu: Vec<(Skeleton, Vec<Option<usize>>)> = raw
        .iter()
        .filter(|r| r.0.family == "cmu")
        .map(|r| (r.2.clone(), r.3.clone()))
        .collect();
    let skel = canonical_skeleton(&cmu);
    let j = skel.len();
    let mut clips = Vec::new();
    let mut per_class: BTreeMap<String, usize> = BTreeMap::new();
    for (e, b, s, m) in raw {
        let (rot, hips) =
            retarget_bvh(&b, &s, &m, &skel).map_err(|er| format!("{}: {er}", e.path.display()))?;
        let (rot, hips) = resample(&rot, &hips, j, b.fps(), RATE_HZ);
        let world = world_positions(&skel, &rot, &hips);
        let lead = tpose_lead(&world, j);
        let lead = lead + leading_jumps(&world[lead * j..], j);
        let (rot, hips) = (rot[lead * j..].to_vec(), hips[lead..].to_vec());
        if hips.len() < 8 {
            continue;
        }
        let k = per_class.entry(e.class.clone()).or_default();
        *k += 1;
        clips.push(Clip {
            family: e.family,
            class: e.class,
            name: e.clip,
            rotations: rot,
            hips,
            features: vec![],
            quats: vec![],
            world: vec![],
            trimmed: lead,
            held_out: false,
        });
    }
    // Ground: the CMU family stands on y = 0 as captured; other families are shifted per clip
    // so the 5th percentile of their lowest joint matches the CMU clips' mean (the Daz files'
    // feet float 6-12 cm above y = 0).
    let ground: Vec<f32> = clips
        .iter()
        .map(|c| lowest_joint_p5(&world_positions(&skel, &c.rotations, &c.hips), j))
        .collect();
    let cmu_ground: Vec<f32> = clips
        .iter()
        .zip(&ground)
        .filter(|(c, _)| c.family == "cmu")
        .map(|(_, g)| *g)
        .collect();
    let target = if cmu_ground.is_empty() {
        0.05
    } else {
        cmu_ground.iter().sum::<f32>() / cmu_ground.len() as f32
    };
    for (c, g) in clips.iter_mut().zip(&ground) {
        if c.family != "cmu" {
            for h in c.hips.iter_mut() {
                h[1] += target - g;
            }
        }
        let (features, quats, world) = clip_features(&skel, &c.rotations, &c.hips);
        c.features = features;
        c.quats = quats;
        c.world = world;
    }
    // Held-out split by clip: every n-th clip of classes with at least 3 clips.
    if opt.hold_out_every > 0 {
        let mut seen: BTreeMap<String, usize> = BTreeMap::new();
        for c in clips.iter_mut() {
            if per_class[&c.class] >= 3 {
                let k = seen.entry(c.class.clone()).or_default();
                c.held_out = *k % opt.hold_out_every == opt.hold_out_every - 1;
                *k += 1;
            }
        }
    }
    let (mean, std) = stats(&clips, 3 * j + 4);
    Ok(Dataset {
        skeleton: skel,
        clips,
        mean,
        std,
    })
}

/// Per-channel mean and std over training frames; std floored at 1e-3 (and at 1e-2 of the
/// largest position std for position channels, so near-constant channels do not dominate).
pub fn stats(clips: &[Clip], fd: usize) -> (Vec<f32>, Vec<f32>) {
    let mut sum = vec![0f64; fd];
    let mut sq = vec![0f64; fd];
    let mut n = 0f64;
    for c in clips.iter().filter(|c| !c.held_out) {
        for row in c.features.chunks_exact(fd) {
            for (i, &v) in row.iter().enumerate() {
                sum[i] += v as f64;
                sq[i] += (v as f64) * (v as f64);
            }
            n += 1.0;
        }
    }
    let n = n.max(1.0);
    let mean: Vec<f32> = sum.iter().map(|s| (s / n) as f32).collect();
    let mut std: Vec<f32> = sq
        .iter()
        .zip(&sum)
        .map(|(q, s)| ((q / n - (s / n).powi(2)).max(0.0)).sqrt() as f32)
        .collect();
    let pos = fd - 4;
    let max_pos = std[..pos].iter().cloned().fold(0.0, f32::max);
    for (i, s) in std.iter_mut().enumerate() {
        let floor = if i < pos {
            (max_pos * 0.01).max(1e-3)
        } else {
            1e-3
        };
        *s = s.max(floor);
    }
    (mean, std)
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
