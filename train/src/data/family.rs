//! Skeleton families and their map files.
//!
//! A *family* is a sub-directory of the data directory holding an `index.tsv` and BVH files of
//! one skeleton convention. The pipeline reads every family that has a map file
//! `assets/joint_maps/<family>.ron` ([`JointMap`]): the joint correspondence onto the canonical
//! skeleton plus the facts about the family's files that the pipeline needs (length unit, root
//! channels, ground, rest pose, split group). `docs/training.md` ("Adding a skeleton family")
//! describes the fields.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How the root's position channels relate to the root's `OFFSET`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum RootPosition {
    /// The channels hold the root's absolute position; the `OFFSET` is ignored (what the BVH
    /// reader's `local_translation` does: a position channel replaces that offset component).
    #[default]
    Absolute,
    /// The channels are relative to the `OFFSET`, which is added to them.
    AddOffset,
}

/// How the root translation is brought to the canonical skeleton.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum RootScale {
    /// Multiplied by canonical hip height / source rest hip height: converts the unit and
    /// scales the performer's stride to the canonical legs (no foot sliding from a leg-length
    /// mismatch).
    #[default]
    HipHeight,
    /// Multiplied by [`JointMap::unit`]: true metres, whatever the performer's size.
    Unit,
}

/// Where a family's floor is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Ground {
    /// As captured: the floor is y = 0 (the reference family, `cmu`).
    Captured,
    /// Each clip is shifted vertically so the 5th percentile of its lowest canonical joint's
    /// height equals [`GROUND_HEIGHT`](super::GROUND_HEIGHT) (the reference family's value).
    #[default]
    Align,
}

/// Where the source rest pose (the pose the retarget corrections are measured from) comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Rest {
    /// The BVH zero pose (all rotation channels zero), whose joint frames are world-aligned
    /// (offsets in a world-aligned T- or A-pose: CMU, Daz, ACCAD Female1). The canonical rest is
    /// aligned to its bone directions, the root is not ([`retarget_bvh`](super::retarget_bvh)).
    #[default]
    Zero,
    /// Derived from the motion ([`motion_rest`](super::motion_rest)), per calibration group
    /// (the clips of a family that share one hierarchy): for files whose zero pose is not an
    /// anatomical pose (offsets in joint-local frames, e.g. MotionBuilder exports such as ACCAD
    /// Male2).
    Motion,
}

/// A map file (`assets/joint_maps/<family>.ron`): canonical joint name -> source joint name,
/// plus the per-family facts the pipeline needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointMap {
    /// Skeleton family (the data sub-directory; must equal the file's stem).
    pub family: String,
    /// Length of one file unit in metres (CMU ASF units 0.056444, centimetres 0.01). Used for
    /// [`RootScale::Unit`] and for the plausibility checks of `dfn data check` (source hip height
    /// in metres).
    pub unit: f32,
    /// Root position channels: absolute (default) or relative to the root `OFFSET`.
    #[serde(default)]
    pub root_position: RootPosition,
    /// Root translation scaling (default: hip-height ratio).
    #[serde(default)]
    pub root_scale: RootScale,
    /// Ground handling (default: aligned per clip).
    #[serde(default)]
    pub ground: Ground,
    /// Source rest pose (default: the zero pose).
    #[serde(default)]
    pub rest: Rest,
    /// Families sharing a split group share the held-out counters (default: the family
    /// itself): clips of one capture database released in two skeletons (`cmu`, `cmu_daz`) are
    /// split as one collection.
    #[serde(default)]
    pub split_group: Option<String>,
    /// Canonical name -> source name (`X_End` = X's End Site).
    pub joints: BTreeMap<String, String>,
}

impl JointMap {
    /// Read a map from RON.
    pub fn load(path: &Path) -> Result<JointMap, String> {
        let t = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let m: JointMap = ron::from_str(&t).map_err(|e| format!("{}: {e}", path.display()))?;
        if !(m.unit.is_finite() && m.unit > 0.0) {
            return Err(format!(
                "{}: unit must be a positive length in metres",
                path.display()
            ));
        }
        Ok(m)
    }

    /// The bundled map of a family (`assets/joint_maps/<family>.ron`).
    pub fn bundled(family: &str) -> Result<JointMap, String> {
        let p = maps_dir().join(format!("{family}.ron"));
        let m = Self::load(&p)?;
        if m.family != family {
            return Err(format!(
                "{}: names family {:?}, expected {family:?}",
                p.display(),
                m.family
            ));
        }
        Ok(m)
    }

    /// The split group (see [`split_group`](Self::split_group)).
    pub fn group(&self) -> &str {
        self.split_group.as_deref().unwrap_or(&self.family)
    }
}

/// The directory of the bundled map files.
pub fn maps_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/joint_maps")
}

/// The families of a data directory.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Discovery {
    /// Sub-directories with an `index.tsv` and a bundled map, sorted by name.
    pub families: Vec<String>,
    /// Sub-directories with an `index.tsv` but no map file (not loaded), sorted by name.
    pub unmapped: Vec<String>,
}

/// Every sub-directory of `dir` with an `index.tsv`, split by whether a map file exists.
pub fn discover(dir: &Path) -> Result<Discovery, String> {
    let rd = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut d = Discovery::default();
    for e in rd {
        let e = e.map_err(|e| format!("{}: {e}", dir.display()))?;
        let Some(name) = e.file_name().to_str().map(str::to_string) else {
            continue;
        };
        if !e.path().join("index.tsv").is_file() {
            continue;
        }
        if maps_dir().join(format!("{name}.ron")).is_file() {
            d.families.push(name);
        } else {
            d.unmapped.push(name);
        }
    }
    d.families.sort();
    d.unmapped.sort();
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discovery_splits_families_by_map_file() {
        let d = std::env::temp_dir().join(format!("dfn-discover-{}", std::process::id()));
        for (f, index) in [
            ("cmu", true),
            ("no_map_family", true),
            ("not_a_family", false),
        ] {
            std::fs::create_dir_all(d.join(f)).unwrap();
            if index {
                std::fs::write(d.join(f).join("index.tsv"), "class\tclip\tframes\n").unwrap();
            }
        }
        let got = discover(&d).unwrap();
        let _ = std::fs::remove_dir_all(&d);
        assert_eq!(got.families, vec!["cmu".to_string()]);
        assert_eq!(got.unmapped, vec!["no_map_family".to_string()]);
    }

    #[test]
    fn defaults_and_groups() {
        let m: JointMap = ron::from_str("(family: \"x\", unit: 0.01, joints: {})").unwrap();
        assert_eq!(
            (m.root_position, m.root_scale, m.ground, m.rest),
            (
                RootPosition::Absolute,
                RootScale::HipHeight,
                Ground::Align,
                Rest::Zero
            )
        );
        assert_eq!(m.group(), "x");
        assert_eq!(JointMap::bundled("cmu_daz").unwrap().group(), "cmu");
    }
}
