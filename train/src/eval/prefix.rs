//! Priming prefixes from arbitrary BVH files: a file of either CMU skeleton family (31-joint
//! `cmu` or 43-joint `cmu_daz`, detected by which bundled joint map's source joints it has) is
//! retargeted onto the model's canonical skeleton exactly like the data pipeline does
//! (`JointMap::bundled`, `bvh_skeleton`, `Retarget` with rest alignment, hip-height root
//! scale), resampled to the model rate and stripped of a leading calibration T-pose. A file
//! already on the canonical skeleton (e.g. written by `dfn generate`) is read by name.

use crate::data::{JointMap, bvh_skeleton, tpose_lead, world_positions};
use dfn::io::bvh::Bvh;
use dfn::io::canonical::prefix_from_bvh;
use dfn::retarget::Retarget;
use dfn::skeleton::Skeleton;
use glam::{Quat, Vec3};
use std::path::Path;

/// A loaded prefix on the model's skeleton, at the model rate.
#[derive(Clone, Debug)]
pub struct LoadedPrefix {
    /// `frames * J` local rotations (joint 0: hips world rotation).
    pub rotations: Vec<[f32; 4]>,
    /// `frames` hips world positions (metres).
    pub hips: Vec<[f32; 3]>,
    /// Detected family: `cmu`, `cmu_daz` or `canonical`.
    pub family: String,
    /// Frames in the file.
    pub source_frames: usize,
    /// Leading T-pose frames removed (at the model rate).
    pub trimmed: usize,
}

impl LoadedPrefix {
    /// Frames at the model rate.
    pub fn frames(&self) -> usize {
        self.hips.len()
    }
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

/// Which family `src` (a BVH skeleton with `X_End` leaves) belongs to, with its map onto
/// `target`'s joints.
fn detect(src: &Skeleton, target: &Skeleton) -> Result<(String, Vec<Option<usize>>), String> {
    let mut tried = Vec::new();
    for fam in ["cmu", "cmu_daz"] {
        let map = JointMap::bundled(fam)?;
        let m: Option<Vec<Option<usize>>> = target
            .names
            .iter()
            .map(|n| match map.joints.get(n) {
                None => Some(None),
                Some(s) => src.joint_index(s).map(Some),
            })
            .collect();
        match m {
            Some(m) => return Ok((fam.to_string(), m)),
            None => tried.push(fam),
        }
    }
    Err(format!(
        "the BVH matches neither the canonical skeleton nor a bundled joint map ({})",
        tried.join(", ")
    ))
}

/// Load `path` as a priming prefix for a model with skeleton `target` at `rate_hz`.
pub fn load_prefix(path: &Path, target: &Skeleton, rate_hz: f64) -> Result<LoadedPrefix, String> {
    let b = Bvh::load(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if b.frames == 0 {
        return Err(format!("{}: the BVH has no frames", path.display()));
    }
    let j = target.len();
    let canonical = target.names.iter().all(|n| b.joint_index(n).is_some());
    let (family, rot, hips) = if canonical {
        let (r, h) = prefix_from_bvh(target, &b).map_err(|e| format!("{}: {e}", path.display()))?;
        ("canonical".to_string(), r, h)
    } else {
        let s = bvh_skeleton(&b);
        let (fam, map) = detect(&s, target).map_err(|e| format!("{}: {e}", path.display()))?;
        let rt = Retarget::new(&s, target, &map, true, None)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        let mut sc = rt.scratch();
        let mut src = vec![[0.0, 0.0, 0.0, 1.0]; s.len()];
        let mut out = vec![[0.0; 4]; j];
        let mut rot = Vec::with_capacity(b.frames * j);
        let mut hips = Vec::with_capacity(b.frames);
        for f in 0..b.frames {
            for (k, q) in src.iter_mut().enumerate().take(b.joints.len()) {
                *q = b.local_rotation(f, k);
            }
            let root = rt
                .apply(&src, b.local_translation(f, 0), &mut sc, &mut out)
                .ok_or("retarget buffers")?;
            rot.extend_from_slice(&out);
            hips.push(root);
        }
        (fam, rot, hips)
    };
    let (rot, hips) = resample(&rot, &hips, j, b.fps(), rate_hz);
    let world = world_positions(target, &rot, &hips);
    let lead = tpose_lead(&world, j).min(hips.len().saturating_sub(1));
    Ok(LoadedPrefix {
        rotations: rot[lead * j..].to_vec(),
        hips: hips[lead..].to_vec(),
        family,
        source_frames: b.frames,
        trimmed: lead,
    })
}
