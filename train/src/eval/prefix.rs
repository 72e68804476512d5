//! Priming prefixes from arbitrary BVH files: a file of either CMU skeleton family (31-joint
//! `cmu` or 43-joint `cmu_daz`, detected by which bundled joint map's source joints it has) is
//! retargeted onto the model's canonical skeleton exactly like the data pipeline does
//! (`JointMap::bundled`, `bvh_skeleton`, `Retarget` with rest alignment, hip-height root
//! scale), resampled to the model rate and stripped of a leading calibration T-pose. A file
//! already on the canonical skeleton (e.g. written by `dfn generate`) is read by name.

use crate::data::{JointMap, bvh_skeleton, leading_jumps, tpose_lead, world_positions};
use dfn::skeleton::Skeleton;
use dfn_io::bvh::Bvh;
use dfn_io::canonical::prefix_from_bvh;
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
        let (rot, hips) = crate::data::retarget_bvh(&b, &s, &map, target)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        (fam, rot, hips)
    };
    let (rot, hips) = crate::data::resample(&rot, &hips, j, b.fps(), rate_hz);
    let world = world_positions(target, &rot, &hips);
    let lead = tpose_lead(&world, j);
    let lead = (lead + leading_jumps(&world[lead * j..], j)).min(hips.len().saturating_sub(1));
    Ok(LoadedPrefix {
        rotations: rot[lead * j..].to_vec(),
        hips: hips[lead..].to_vec(),
        family,
        source_frames: b.frames,
        trimmed: lead,
    })
}
