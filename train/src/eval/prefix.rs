//! Priming prefixes from arbitrary BVH files: a file of any skeleton family with a bundled
//! joint map (`assets/joint_maps/*.ron`: `cmu` 31-joint, `cmu_daz` 43-joint, `accad` 22-joint,
//! ...; detected by which map's source joints it has) is retargeted onto the model's canonical
//! skeleton exactly like the data pipeline reads a clip of that family
//! ([`retarget_file`](crate::data::retarget_file): the map's rest pose, root channels and
//! scale), resampled to the model rate, stripped of a leading calibration T-pose and of
//! leading jumps, and put on the reference floor when the family's ground is aligned
//! (`docs/training.md`, "Data pipeline"). A file already on the canonical skeleton (e.g.
//! written by `dfn generate`) is read by name.

use crate::data::{
    GROUND_HEIGHT, Ground, JointMap, bvh_skeleton, leading_jumps, lowest_joint_p5, maps_dir,
    retarget_file, source_map, tpose_lead, world_positions,
};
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
    /// Detected family (a joint map's name, e.g. `cmu`, `cmu_daz`, `accad`) or `canonical`.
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

    /// Keep at most the last `max` frames (the stream continues from the prefix's end);
    /// returns how many were dropped.
    pub fn keep_last(&mut self, max: usize) -> usize {
        let n = self.frames();
        if n <= max {
            return 0;
        }
        let drop = n - max;
        let j = self.rotations.len() / n.max(1);
        self.rotations.drain(..drop * j);
        self.hips.drain(..drop);
        drop
    }
}

/// The bundled joint maps, by family name (every `*.ron` of [`maps_dir`]).
fn bundled_maps() -> Result<Vec<JointMap>, String> {
    let dir = maps_dir();
    let rd = std::fs::read_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut names: Vec<String> = rd
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let n = e.file_name().to_str()?.to_string();
            n.strip_suffix(".ron").map(str::to_string)
        })
        .collect();
    names.sort();
    names.iter().map(|n| JointMap::bundled(n)).collect()
}

/// The family of `src` (a BVH skeleton with `X_End` leaves): the bundled map all of whose
/// source joints `src` has (with several, the one mapping the most canonical joints, then the
/// first by name).
fn detect(src: &Skeleton) -> Result<JointMap, String> {
    let maps = bundled_maps()?;
    let names: Vec<&str> = maps.iter().map(|m| m.family.as_str()).collect();
    maps.iter()
        .filter(|m| source_map(m, src).is_ok())
        .max_by(|a, b| {
            a.joints
                .len()
                .cmp(&b.joints.len())
                .then_with(|| b.family.cmp(&a.family))
        })
        .cloned()
        .ok_or_else(|| {
            format!(
                "the BVH matches neither the canonical skeleton nor a bundled joint map ({})",
                names.join(", ")
            )
        })
}

/// Load `path` as a priming prefix for a model with skeleton `target` at `rate_hz`.
pub fn load_prefix(path: &Path, target: &Skeleton, rate_hz: f64) -> Result<LoadedPrefix, String> {
    let b = Bvh::load(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if b.frames == 0 {
        return Err(format!("{}: the BVH has no frames", path.display()));
    }
    let j = target.len();
    let canonical = target.names.iter().all(|n| b.joint_index(n).is_some());
    let (family, rot, hips, ground) = if canonical {
        let (r, h) = prefix_from_bvh(target, &b).map_err(|e| format!("{}: {e}", path.display()))?;
        ("canonical".to_string(), r, h, Ground::Captured)
    } else {
        let map = detect(&bvh_skeleton(&b)).map_err(|e| format!("{}: {e}", path.display()))?;
        let rt = retarget_file(&b, &map, target).map_err(|e| format!("{}: {e}", path.display()))?;
        (map.family.clone(), rt.rotations, rt.hips, map.ground)
    };
    let (rot, mut hips) = crate::data::resample(&rot, &hips, j, b.fps(), rate_hz);
    let world = world_positions(target, &rot, &hips);
    let lead = tpose_lead(&world, j);
    let lead = (lead + leading_jumps(&world[lead * j..], j)).min(hips.len().saturating_sub(1));
    if ground == Ground::Align {
        // As the pipeline does: the 5th percentile of the lowest joint on the reference floor.
        let g = lowest_joint_p5(&world[lead * j..], j);
        for h in hips.iter_mut() {
            h[1] += GROUND_HEIGHT - g;
        }
    }
    Ok(LoadedPrefix {
        rotations: rot[lead * j..].to_vec(),
        hips: hips[lead..].to_vec(),
        family,
        source_frames: b.frames,
        trimmed: lead,
    })
}
