//! Humanoid bone mapping: VRM 1.0 humanoid bone names as the vocabulary, automatic matching of
//! a rig's joint names by alias tables, bundled maps for known rigs, a VRM file's own humanoid
//! extension, and explicit RON maps that override everything.
//!
//! Resolution order, bone by bone (a later source never replaces an earlier one):
//! 1. an explicit [`BoneMapFile`] (with `auto: false` nothing else is consulted);
//! 2. the rig's own `VRMC_vrm` (VRM 1.0) or `VRM` (0.x) humanoid extension;
//! 3. a bundled map (`assets/bone_maps/*.ron`) whose joint names all exist in the rig;
//! 4. alias tables (Mixamo, Unreal mannequin, Blender/Rigify, CMU/BVH, Daz, VRoid,
//!    3ds Max biped, Character Creator, plain VRM names) on normalised names;
//! 5. topology: hips as the common ancestor of the upper legs; spine, chest and upper chest from
//!    the chain of joints between the hips and the neck (or head).
//!
//! A rig that still lacks one of the 15 required bones is refused with
//! [`BindError::MissingBones`], which lists them.

use super::BindError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A VRM 1.0 humanoid bone (the subset this runtime drives; fingers, eyes and jaw are not
/// driven and keep their rest pose).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum HumanBone {
    /// `hips` (required).
    Hips,
    /// `spine` (required).
    Spine,
    /// `chest`.
    Chest,
    /// `upperChest`.
    UpperChest,
    /// `neck`.
    Neck,
    /// `head` (required).
    Head,
    /// `leftShoulder` (clavicle).
    LeftShoulder,
    /// `leftUpperArm` (required).
    LeftUpperArm,
    /// `leftLowerArm` (required).
    LeftLowerArm,
    /// `leftHand` (required).
    LeftHand,
    /// `rightShoulder` (clavicle).
    RightShoulder,
    /// `rightUpperArm` (required).
    RightUpperArm,
    /// `rightLowerArm` (required).
    RightLowerArm,
    /// `rightHand` (required).
    RightHand,
    /// `leftUpperLeg` (required).
    LeftUpperLeg,
    /// `leftLowerLeg` (required).
    LeftLowerLeg,
    /// `leftFoot` (required).
    LeftFoot,
    /// `leftToes`.
    LeftToes,
    /// `rightUpperLeg` (required).
    RightUpperLeg,
    /// `rightLowerLeg` (required).
    RightLowerLeg,
    /// `rightFoot` (required).
    RightFoot,
    /// `rightToes`.
    RightToes,
}

use HumanBone as B;

/// Per bone: VRM name, required, canonical-skeleton joint.
const TABLE: [(HumanBone, &str, bool, &str); 22] = [
    (B::Hips, "hips", true, "Hips"),
    (B::Spine, "spine", true, "LowerBack"),
    (B::Chest, "chest", false, "Spine"),
    (B::UpperChest, "upperChest", false, "Spine1"),
    (B::Neck, "neck", false, "Neck"),
    (B::Head, "head", true, "Head"),
    (B::LeftShoulder, "leftShoulder", false, "LeftShoulder"),
    (B::LeftUpperArm, "leftUpperArm", true, "LeftArm"),
    (B::LeftLowerArm, "leftLowerArm", true, "LeftForeArm"),
    (B::LeftHand, "leftHand", true, "LeftHand"),
    (B::RightShoulder, "rightShoulder", false, "RightShoulder"),
    (B::RightUpperArm, "rightUpperArm", true, "RightArm"),
    (B::RightLowerArm, "rightLowerArm", true, "RightForeArm"),
    (B::RightHand, "rightHand", true, "RightHand"),
    (B::LeftUpperLeg, "leftUpperLeg", true, "LeftUpLeg"),
    (B::LeftLowerLeg, "leftLowerLeg", true, "LeftLeg"),
    (B::LeftFoot, "leftFoot", true, "LeftFoot"),
    (B::LeftToes, "leftToes", false, "LeftToeBase"),
    (B::RightUpperLeg, "rightUpperLeg", true, "RightUpLeg"),
    (B::RightLowerLeg, "rightLowerLeg", true, "RightLeg"),
    (B::RightFoot, "rightFoot", true, "RightFoot"),
    (B::RightToes, "rightToes", false, "RightToeBase"),
];

impl HumanBone {
    /// Every bone, in a parents-before-children order.
    pub const ALL: [HumanBone; 22] = {
        let mut a = [B::Hips; 22];
        let mut i = 0;
        while i < 22 {
            a[i] = TABLE[i].0;
            i += 1;
        }
        a
    };

    /// Number of bones in [`HumanBone::ALL`].
    pub const COUNT: usize = 22;

    /// Position of this bone in [`HumanBone::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The VRM 1.0 name (`"leftUpperArm"`).
    pub fn vrm_name(self) -> &'static str {
        TABLE[self.index()].1
    }

    /// Look a bone up by its VRM name (case-insensitive).
    pub fn from_vrm_name(name: &str) -> Option<HumanBone> {
        TABLE
            .iter()
            .find(|t| t.1.eq_ignore_ascii_case(name))
            .map(|t| t.0)
    }

    /// One of the 15 bones VRM requires (and this runtime needs).
    pub fn is_required(self) -> bool {
        TABLE[self.index()].2
    }

    /// The canonical-skeleton joint (see [`crate::skeleton::canonical`]) that drives this bone.
    /// `Neck1` and `HeadEnd` drive nothing.
    pub fn canonical_joint(self) -> &'static str {
        TABLE[self.index()].3
    }

    /// The bone a canonical-skeleton joint drives, if any.
    pub fn from_canonical_joint(name: &str) -> Option<HumanBone> {
        TABLE.iter().find(|t| t.3 == name).map(|t| t.0)
    }

    /// The bone this one must sit below (used to check a map's consistency; an unmapped one
    /// is skipped to its own): `None` for the hips. The torso's branches are only required to
    /// be below the spine, since rigs attach arms and neck to different torso joints.
    fn chain_parent(self) -> Option<HumanBone> {
        Some(match self {
            B::Hips => return None,
            B::Spine | B::LeftUpperLeg | B::RightUpperLeg => B::Hips,
            B::Chest => B::Spine,
            B::UpperChest => B::Chest,
            B::Neck | B::LeftShoulder | B::RightShoulder => B::Spine,
            B::Head => B::Neck,
            B::LeftUpperArm => B::LeftShoulder,
            B::RightUpperArm => B::RightShoulder,
            B::LeftLowerArm => B::LeftUpperArm,
            B::RightLowerArm => B::RightUpperArm,
            B::LeftHand => B::LeftLowerArm,
            B::RightHand => B::RightLowerArm,
            B::LeftLowerLeg => B::LeftUpperLeg,
            B::RightLowerLeg => B::RightUpperLeg,
            B::LeftFoot => B::LeftLowerLeg,
            B::RightFoot => B::RightLowerLeg,
            B::LeftToes => B::LeftFoot,
            B::RightToes => B::RightFoot,
        })
    }
}

/// An explicit bone map, as stored in a RON file:
///
/// ```ron
/// (
///     name: "my rig",
///     bones: { "hips": "pelvis_jnt", "leftUpperArm": "arm_L", "chest": "" },
///     auto: true,
/// )
/// ```
///
/// Keys are VRM humanoid bone names, values joint names of the skin. An empty value leaves the
/// bone unmapped (and stops automatic matching from filling it). With `auto: true` (the
/// default) bones the file does not list are matched automatically; with `auto: false` the
/// file is the whole map.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BoneMapFile {
    /// A label for messages.
    #[serde(default)]
    pub name: String,
    /// VRM bone name to joint name.
    pub bones: BTreeMap<String, String>,
    /// Also match the bones this file does not list automatically.
    #[serde(default = "yes")]
    pub auto: bool,
}

fn yes() -> bool {
    true
}

impl BoneMapFile {
    /// Parse a RON bone map; unknown VRM bone names are an error.
    pub fn from_ron(text: &str) -> Result<BoneMapFile, BindError> {
        let f: BoneMapFile = ron::from_str(text)
            .map_err(|e| BindError::BoneMap(format!("bad RON bone map: {e}")))?;
        if let Some(k) = f
            .bones
            .keys()
            .find(|k| HumanBone::from_vrm_name(k).is_none())
        {
            let names: Vec<&str> = HumanBone::ALL.iter().map(|b| b.vrm_name()).collect();
            return Err(BindError::BoneMap(format!(
                "bone map {:?}: {k:?} is not a humanoid bone name (expected one of: {})",
                f.name,
                names.join(", ")
            )));
        }
        Ok(f)
    }

    /// Read and parse a RON bone map file.
    pub fn load(path: &std::path::Path) -> Result<BoneMapFile, BindError> {
        let text = std::fs::read_to_string(path).map_err(|e| BindError::Io {
            what: "bone map",
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_ron(&text).map_err(|e| match e {
            BindError::BoneMap(m) => BindError::BoneMap(format!("{}: {m}", path.display())),
            e => e,
        })
    }

    /// Serialise to pretty RON, with "\n" line ends on every platform.
    pub fn to_ron(&self) -> String {
        let pretty = ron::ser::PrettyConfig::default().new_line("\n");
        ron::ser::to_string_pretty(self, pretty).unwrap_or_default()
    }
}

/// Maps bundled with the runtime for known rigs with non-standard joint names (from
/// `assets/bone_maps/`). One is used when every joint name it lists exists in the skin.
pub const BUNDLED_MAPS: &[(&str, &str)] = &[(
    "cesium_man",
    include_str!("../../assets/bone_maps/cesium_man.ron"),
)];

/// Where a bone's joint came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MatchKind {
    /// An explicit bone map.
    Explicit,
    /// The rig's VRM humanoid extension.
    Vrm,
    /// A bundled map (its file stem).
    Bundled(&'static str),
    /// The alias tables.
    Alias,
    /// The hierarchy (hips from the legs; spine, chest, upper chest from the torso chain).
    Topology,
}

impl std::fmt::Display for MatchKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MatchKind::Explicit => f.write_str("explicit map"),
            MatchKind::Vrm => f.write_str("VRM extension"),
            MatchKind::Bundled(n) => write!(f, "bundled map {n}"),
            MatchKind::Alias => f.write_str("alias"),
            MatchKind::Topology => f.write_str("topology"),
        }
    }
}

/// A resolved humanoid map: per [`HumanBone`], the index of the joint (in the order of the
/// joint list it was matched against, e.g. the rig's joints) and how it was found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HumanoidMap {
    bones: [Option<(usize, MatchKind)>; HumanBone::COUNT],
}

impl HumanoidMap {
    /// The joint driving `bone`.
    pub fn get(&self, bone: HumanBone) -> Option<usize> {
        self.bones[bone.index()].map(|b| b.0)
    }

    /// How `bone` was matched.
    pub fn kind(&self, bone: HumanBone) -> Option<MatchKind> {
        self.bones[bone.index()].map(|b| b.1)
    }

    /// The bone a joint drives, if any.
    pub fn bone_of(&self, joint: usize) -> Option<HumanBone> {
        HumanBone::ALL
            .iter()
            .copied()
            .find(|b| self.get(*b) == Some(joint))
    }

    /// The mapped bones with their joints, in [`HumanBone::ALL`] order.
    pub fn iter(&self) -> impl Iterator<Item = (HumanBone, usize, MatchKind)> + '_ {
        HumanBone::ALL
            .iter()
            .filter_map(|&b| self.bones[b.index()].map(|(j, k)| (b, j, k)))
    }

    /// Required bones without a joint.
    pub fn missing_required(&self) -> Vec<HumanBone> {
        HumanBone::ALL
            .iter()
            .copied()
            .filter(|b| b.is_required() && self.get(*b).is_none())
            .collect()
    }
}

/// Name normalisation for alias matching: the part after the last `:` (Mixamo's
/// `mixamorig:`), lower case, known rig prefixes removed (`mixamorig`, `def-`, `j_bip_c_`,
/// `j_bip_`, `bip01`, `cc_base_`), then only ASCII letters and digits kept:
/// `"DEF-upper_arm.L"` becomes `"upperarml"`, `"mixamorig:LeftUpLeg"` `"leftupleg"`.
pub fn normalise_name(name: &str) -> String {
    let tail = name.rsplit(':').next().unwrap_or(name);
    let mut s = tail.to_ascii_lowercase();
    for p in ["def-", "def_", "def.", "j_bip_c_", "j_bip_", "cc_base_"] {
        if let Some(r) = s.strip_prefix(p) {
            s = r.to_string();
        }
    }
    for p in ["mixamorig", "bip0", "bip"] {
        if let Some(r) = s.strip_prefix(p) {
            let r = r.trim_start_matches(|c: char| c.is_ascii_digit());
            if p == "mixamorig" || r.starts_with([' ', '_']) {
                s = r.to_string();
            }
        }
    }
    s.chars().filter(|c| c.is_ascii_alphanumeric()).collect()
}

/// Alias cores of the bones without a side (normalised form).
const CENTER_ALIASES: [(HumanBone, &[&str]); 3] = [
    (B::Hips, &["hips", "hip", "pelvis"]),
    (
        B::Neck,
        &["neck", "neck01", "neck1", "necklower", "neckbase"],
    ),
    (B::Head, &["head"]),
];

/// Alias cores of the sided bones (left, right), combined with the side patterns `left*`,
/// `*left`, `l*`, `*l` (and the same with right/r).
const SIDED_ALIASES: [(HumanBone, HumanBone, &[&str]); 8] = [
    (
        B::LeftShoulder,
        B::RightShoulder,
        &["shoulder", "clavicle", "collar"],
    ),
    (
        B::LeftUpperArm,
        B::RightUpperArm,
        &["upperarm", "arm", "uparm", "shldr", "shldrbend"],
    ),
    (
        B::LeftLowerArm,
        B::RightLowerArm,
        &["lowerarm", "forearm", "loarm", "elbow", "forearmbend"],
    ),
    (B::LeftHand, B::RightHand, &["hand", "wrist", "palm"]),
    (
        B::LeftUpperLeg,
        B::RightUpperLeg,
        &["upperleg", "upleg", "thigh", "thighbend", "hip"],
    ),
    (
        B::LeftLowerLeg,
        B::RightLowerLeg,
        &["lowerleg", "leg", "loleg", "calf", "shin", "knee"],
    ),
    (B::LeftFoot, B::RightFoot, &["foot", "ankle"]),
    (
        B::LeftToes,
        B::RightToes,
        &["toes", "toe", "toebase", "ball"],
    ),
];

/// Every normalised alias with its bone.
fn alias_table() -> Vec<(String, HumanBone)> {
    let mut t = Vec::new();
    for (b, cores) in CENTER_ALIASES {
        for c in cores {
            t.push((c.to_string(), b));
        }
    }
    for (l, r, cores) in SIDED_ALIASES {
        for c in cores {
            for (bone, long, short) in [(l, "left", "l"), (r, "right", "r")] {
                for n in [
                    format!("{long}{c}"),
                    format!("{c}{long}"),
                    format!("{short}{c}"),
                    format!("{c}{short}"),
                ] {
                    t.push((n, bone));
                }
            }
        }
    }
    t
}

/// Depth of each joint (number of ancestors).
fn depths(parents: &[Option<usize>]) -> Vec<usize> {
    (0..parents.len())
        .map(|j| {
            let mut d = 0;
            let mut p = parents[j];
            while let Some(q) = p {
                d += 1;
                if d > parents.len() {
                    break;
                }
                p = parents[q];
            }
            d
        })
        .collect()
}

fn is_ancestor(parents: &[Option<usize>], a: usize, mut d: usize) -> bool {
    let mut steps = 0;
    while let Some(p) = parents[d] {
        if p == a {
            return true;
        }
        d = p;
        steps += 1;
        if steps > parents.len() {
            return false;
        }
    }
    false
}

/// Match a joint hierarchy (`names[j]`, `parents[j]`: index of `j`'s nearest joint ancestor)
/// to the humanoid bones. `vrm` holds the rig's own humanoid extension as (VRM bone name,
/// joint index) pairs; `explicit` an explicit map. Fails with [`BindError::MissingBones`] when
/// a required bone stays unmatched and with [`BindError::BoneMap`] when a map names an unknown
/// joint or the bones are not nested like a humanoid's (a lower arm that is not below its upper
/// arm, a bone that is not below the hips).
pub fn match_humanoid(
    names: &[String],
    parents: &[Option<usize>],
    vrm: Option<&[(String, usize)]>,
    explicit: Option<&BoneMapFile>,
) -> Result<HumanoidMap, BindError> {
    let n = names.len();
    let mut m = HumanoidMap {
        bones: [None; HumanBone::COUNT],
    };
    // Bones a higher-priority source decided (including "explicitly unmapped").
    let mut decided = [false; HumanBone::COUNT];
    let index_of = |name: &str| names.iter().position(|x| x == name);
    let set = |m: &mut HumanoidMap, decided: &mut [bool], b: HumanBone, j: usize, k| {
        if decided[b.index()] {
            return;
        }
        if m.bones.iter().flatten().any(|(x, _)| *x == j) {
            return;
        }
        m.bones[b.index()] = Some((j, k));
        decided[b.index()] = true;
    };
    let mut auto = true;
    if let Some(f) = explicit {
        auto = f.auto;
        for (k, v) in &f.bones {
            let b = HumanBone::from_vrm_name(k)
                .ok_or_else(|| BindError::BoneMap(format!("{k:?} is not a humanoid bone name")))?;
            if v.is_empty() {
                decided[b.index()] = true;
                continue;
            }
            let j = index_of(v).ok_or_else(|| {
                BindError::BoneMap(format!(
                    "bone map {:?}: {k} -> {v:?}, but the skin has no joint {v:?}",
                    f.name
                ))
            })?;
            if let Some(other) = m.bone_of(j) {
                return Err(BindError::BoneMap(format!(
                    "bone map {:?}: joint {v:?} is given to both {} and {k}",
                    f.name,
                    other.vrm_name()
                )));
            }
            set(&mut m, &mut decided, b, j, MatchKind::Explicit);
        }
    }
    if auto {
        if let Some(v) = vrm {
            for (k, j) in v {
                if let (Some(b), true) = (HumanBone::from_vrm_name(k), *j < n) {
                    set(&mut m, &mut decided, b, *j, MatchKind::Vrm);
                }
            }
        }
        for (stem, text) in BUNDLED_MAPS {
            let Ok(f) = BoneMapFile::from_ron(text) else {
                continue;
            };
            if f.bones
                .values()
                .all(|v| v.is_empty() || index_of(v).is_some())
            {
                for (k, v) in &f.bones {
                    if let (Some(b), Some(j)) = (HumanBone::from_vrm_name(k), index_of(v)) {
                        set(&mut m, &mut decided, b, j, MatchKind::Bundled(stem));
                    }
                }
                break;
            }
        }
        let depth = depths(parents);
        let norm: Vec<String> = names.iter().map(|s| normalise_name(s)).collect();
        // Rigify's DEF- torso is spine, spine.001, ... spine.006 (hips, 3 spine, 2 neck, head).
        let find = |s: &str| norm.iter().position(|x| x == s);
        if let (Some(h), Some(nk), Some(hd)) = (find("spine"), find("spine004"), find("spine006")) {
            set(&mut m, &mut decided, B::Hips, h, MatchKind::Alias);
            set(&mut m, &mut decided, B::Neck, nk, MatchKind::Alias);
            set(&mut m, &mut decided, B::Head, hd, MatchKind::Alias);
        }
        let table = alias_table();
        for b in HumanBone::ALL {
            // The shallowest matching joint wins (Neck before Neck1), then the first.
            let best = (0..n)
                .filter(|&j| table.iter().any(|(a, tb)| *tb == b && *a == norm[j]))
                .min_by_key(|&j| (depth[j], j));
            if let Some(j) = best {
                set(&mut m, &mut decided, b, j, MatchKind::Alias);
            }
        }
        // A hips joint found by name that does not carry both upper legs is a pelvis bone
        // below the real pelvis (KayKit's `Hips` under `Body`, the thighs' parent): the
        // hierarchy decides instead, and the named joint becomes part of the spine.
        if let (Some((h, MatchKind::Alias)), Some(l), Some(r)) = (
            m.bones[B::Hips.index()],
            m.get(B::LeftUpperLeg),
            m.get(B::RightUpperLeg),
        ) && !(is_ancestor(parents, h, l) && is_ancestor(parents, h, r))
        {
            m.bones[B::Hips.index()] = None;
            decided[B::Hips.index()] = false;
        }
        // Hips: the common ancestor of the upper legs.
        if let (None, Some(l), Some(r)) = (
            m.get(B::Hips),
            m.get(B::LeftUpperLeg),
            m.get(B::RightUpperLeg),
        ) {
            let mut a = parents[l];
            while let Some(x) = a {
                if is_ancestor(parents, x, r) {
                    break;
                }
                a = parents[x];
            }
            if let Some(h) = a {
                set(&mut m, &mut decided, B::Hips, h, MatchKind::Topology);
            }
        }
        // Spine, chest, upper chest (those not decided yet): the joints between the hips (or
        // the deepest torso bone already mapped) and the neck (or head), the last of them for
        // the last bone when there are more joints than bones.
        let torso = [B::Spine, B::Chest, B::UpperChest];
        let open: Vec<HumanBone> = torso
            .iter()
            .copied()
            .filter(|b| !decided[b.index()])
            .collect();
        let start = torso
            .iter()
            .rev()
            .find_map(|&b| m.get(b))
            .or(m.get(B::Hips));
        if let (Some(h), Some(top), false) =
            (start, m.get(B::Neck).or(m.get(B::Head)), open.is_empty())
        {
            let mut chain = Vec::new();
            let mut p = parents[top];
            while let Some(x) = p {
                if x == h {
                    break;
                }
                chain.push(x);
                p = parents[x];
                if chain.len() > n {
                    break;
                }
            }
            if p == Some(h) {
                chain.reverse();
                let (r, c) = (open.len(), chain.len());
                for (i, &b) in open.iter().enumerate().take(c) {
                    let at = if c > r && i == r - 1 { c - 1 } else { i };
                    set(&mut m, &mut decided, b, chain[at], MatchKind::Topology);
                }
            }
        }
    }
    let missing = m.missing_required();
    if !missing.is_empty() {
        return Err(BindError::MissingBones {
            missing: missing.iter().map(|b| b.vrm_name()).collect(),
            joints: names.to_vec(),
        });
    }
    check_nesting(&m, names, parents)?;
    Ok(m)
}

/// The nearest mapped humanoid ancestor bone of `b` (chest -> spine when there is no chest...)
/// and its joint.
fn mapped_chain_parent(m: &HumanoidMap, b: HumanBone) -> Option<(HumanBone, usize)> {
    let mut pb = b.chain_parent();
    while let Some(p) = pb {
        if let Some(j) = m.get(p) {
            return Some((p, j));
        }
        pb = p.chain_parent();
    }
    None
}

/// Whether `b` ends a limb (a hand or a foot): the bones an IK-control rig may parent
/// elsewhere (`docs/retarget.md`, "Conventions").
fn is_limb_end(b: HumanBone) -> bool {
    matches!(b, B::LeftHand | B::RightHand | B::LeftFoot | B::RightFoot)
}

/// Whether hand or foot `b` at joint `j` is an IK target: not below its humanoid parent
/// bone's joint, and hanging from the torso or from no humanoid bone at all (the root), not
/// from another limb (a map that swapped the hands), and carrying none of the bones above it.
fn is_ik_target(m: &HumanoidMap, parents: &[Option<usize>], b: HumanBone, j: usize) -> bool {
    if !is_limb_end(b) {
        return false;
    }
    let Some((_, pj)) = mapped_chain_parent(m, b) else {
        return false;
    };
    if is_ancestor(parents, pj, j) {
        return false;
    }
    let mut a = parents[j];
    let mut steps = 0;
    while let Some(x) = a {
        if let Some(bx) = m.bone_of(x) {
            if !matches!(
                bx,
                B::Hips | B::Spine | B::Chest | B::UpperChest | B::Neck | B::Head
            ) {
                return false;
            }
            break;
        }
        a = parents[x];
        steps += 1;
        if steps > parents.len() {
            return false;
        }
    }
    // Bones below it other than its own (a foot's toes) would move with the target.
    !m.iter()
        .any(|(bk, k, _)| is_ancestor(parents, j, k) && bk.chain_parent() != Some(b))
}

/// The hands and feet of `m` that are IK targets (not below the joint of their humanoid
/// parent bone but under the root or the torso): `(joint, the parent bone's joint)`. The
/// binding drives them in model space, as if they hung from the parent bone.
pub(super) fn detached_ends(m: &HumanoidMap, parents: &[Option<usize>]) -> Vec<(usize, usize)> {
    m.iter()
        .filter(|&(b, j, _)| is_ik_target(m, parents, b, j))
        .filter_map(|(b, j, _)| Some((j, mapped_chain_parent(m, b)?.1)))
        .collect()
}

/// Every mapped bone must sit below the joint of its humanoid parent bone, except a hand or
/// foot that is an IK target ([`detached_ends`]).
fn check_nesting(
    m: &HumanoidMap,
    names: &[String],
    parents: &[Option<usize>],
) -> Result<(), BindError> {
    for (b, j, _) in m.iter() {
        let Some((p, pj)) = mapped_chain_parent(m, b) else {
            continue;
        };
        if is_ancestor(parents, pj, j) || is_ik_target(m, parents, b, j) {
            continue;
        }
        let hint = if is_limb_end(b) {
            " and is no IK target (those hang from the root or the torso and carry no other \
             humanoid bone)"
        } else {
            ""
        };
        return Err(BindError::BoneMap(format!(
            "{} ({}) is not below {} ({}) in the rig's hierarchy{hint}; if the names were \
             matched wrongly, give an explicit bone map (docs/retarget.md, \"Humanoid bone \
             mapping\")",
            b.vrm_name(),
            names[j],
            p.vrm_name(),
            names[pj],
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The canonical 24-joint hierarchy with names from `f(canonical name)`.
    fn rig(f: impl Fn(&str) -> String) -> (Vec<String>, Vec<Option<usize>>) {
        let c = crate::skeleton::canonical::NAMES;
        let p = crate::skeleton::canonical::PARENTS;
        (
            c.iter().map(|n| f(n)).collect(),
            p.iter().map(|&x| usize::try_from(x).ok()).collect(),
        )
    }

    fn check_all(names: &[String], parents: &[Option<usize>], expect_optional: bool) {
        let m = match_humanoid(names, parents, None, None).unwrap();
        let canon = crate::skeleton::canonical::NAMES;
        for b in HumanBone::ALL {
            if !b.is_required() && !expect_optional {
                continue;
            }
            let want = canon.iter().position(|n| *n == b.canonical_joint());
            assert_eq!(m.get(b), want, "{b:?} in {names:?}");
        }
    }

    fn style<'a>(table: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> String + 'a {
        move |n: &str| {
            table
                .iter()
                .find(|t| t.0 == n)
                .map(|t| t.1.to_string())
                .unwrap_or_else(|| format!("extra_{n}"))
        }
    }

    #[test]
    fn canonical_and_mixamo_names() {
        let (n, p) = rig(|s| s.to_string());
        check_all(&n, &p, true);
        let (n, p) = rig(|s| {
            let s = match s {
                "LowerBack" => "Spine",
                "Spine" => "Spine1",
                "Spine1" => "Spine2",
                "HeadEnd" => "HeadTop_End",
                s => s,
            };
            format!("mixamorig:{s}")
        });
        check_all(&n, &p, true);
    }

    #[test]
    fn unreal_names() {
        let t = [
            ("Hips", "pelvis"),
            ("LowerBack", "spine_01"),
            ("Spine", "spine_02"),
            ("Spine1", "spine_03"),
            ("Neck", "neck_01"),
            ("Neck1", "neck_02"),
            ("Head", "head"),
            ("LeftShoulder", "clavicle_l"),
            ("LeftArm", "upperarm_l"),
            ("LeftForeArm", "lowerarm_l"),
            ("LeftHand", "hand_l"),
            ("RightShoulder", "clavicle_r"),
            ("RightArm", "upperarm_r"),
            ("RightForeArm", "lowerarm_r"),
            ("RightHand", "hand_r"),
            ("LeftUpLeg", "thigh_l"),
            ("LeftLeg", "calf_l"),
            ("LeftFoot", "foot_l"),
            ("LeftToeBase", "ball_l"),
            ("RightUpLeg", "thigh_r"),
            ("RightLeg", "calf_r"),
            ("RightFoot", "foot_r"),
            ("RightToeBase", "ball_r"),
        ];
        let (n, p) = rig(style(&t));
        check_all(&n, &p, true);
    }

    #[test]
    fn rigify_names() {
        let t = [
            ("Hips", "DEF-spine"),
            ("LowerBack", "DEF-spine.001"),
            ("Spine", "DEF-spine.002"),
            ("Spine1", "DEF-spine.003"),
            ("Neck", "DEF-spine.004"),
            ("Neck1", "DEF-spine.005"),
            ("Head", "DEF-spine.006"),
            ("LeftShoulder", "DEF-shoulder.L"),
            ("LeftArm", "DEF-upper_arm.L"),
            ("LeftForeArm", "DEF-forearm.L"),
            ("LeftHand", "DEF-hand.L"),
            ("RightShoulder", "DEF-shoulder.R"),
            ("RightArm", "DEF-upper_arm.R"),
            ("RightForeArm", "DEF-forearm.R"),
            ("RightHand", "DEF-hand.R"),
            ("LeftUpLeg", "DEF-thigh.L"),
            ("LeftLeg", "DEF-shin.L"),
            ("LeftFoot", "DEF-foot.L"),
            ("LeftToeBase", "DEF-toe.L"),
            ("RightUpLeg", "DEF-thigh.R"),
            ("RightLeg", "DEF-shin.R"),
            ("RightFoot", "DEF-foot.R"),
            ("RightToeBase", "DEF-toe.R"),
        ];
        let (n, p) = rig(style(&t));
        check_all(&n, &p, true);
    }

    #[test]
    fn daz_vroid_and_vrm_names() {
        let t = [
            ("Hips", "hip"),
            ("LowerBack", "abdomenLower"),
            ("Spine", "abdomenUpper"),
            ("Spine1", "chestLower"),
            ("Neck", "neckLower"),
            ("Neck1", "neckUpper"),
            ("Head", "head"),
            ("LeftShoulder", "lCollar"),
            ("LeftArm", "lShldrBend"),
            ("LeftForeArm", "lForearmBend"),
            ("LeftHand", "lHand"),
            ("RightShoulder", "rCollar"),
            ("RightArm", "rShldr"),
            ("RightForeArm", "rForeArm"),
            ("RightHand", "rHand"),
            ("LeftUpLeg", "lThighBend"),
            ("LeftLeg", "lShin"),
            ("LeftFoot", "lFoot"),
            ("LeftToeBase", "lToe"),
            ("RightUpLeg", "rThigh"),
            ("RightLeg", "rShin"),
            ("RightFoot", "rFoot"),
            ("RightToeBase", "rToe"),
        ];
        let (n, p) = rig(style(&t));
        check_all(&n, &p, true);
        let (n, p) = rig(|s| match HumanBone::from_canonical_joint(s) {
            Some(b) => b.vrm_name().to_string(),
            None => format!("x_{s}"),
        });
        check_all(&n, &p, true);
        let (n, p) = rig(|s| match HumanBone::from_canonical_joint(s) {
            Some(b) => {
                let v = b.vrm_name();
                let (side, rest) = if let Some(r) = v.strip_prefix("left") {
                    ("L", r)
                } else if let Some(r) = v.strip_prefix("right") {
                    ("R", r)
                } else {
                    ("C", v)
                };
                let mut r = rest.to_string();
                r[..1].make_ascii_uppercase();
                format!("J_Bip_{side}_{r}")
            }
            None => format!("J_Sec_{s}"),
        });
        check_all(&n, &p, false);
    }

    #[test]
    fn lower_case_underscore_variants() {
        let (n, p) = rig(|s| {
            let mut o = String::new();
            for (i, c) in s.chars().enumerate() {
                if c.is_ascii_uppercase() && i > 0 {
                    o.push('_');
                }
                o.push(c.to_ascii_lowercase());
            }
            o
        });
        // left_up_leg, left_fore_arm, lower_back ... (spine chain by topology).
        check_all(&n, &p, true);
    }

    #[test]
    fn quadruped_is_refused_with_the_missing_bones() {
        let names: Vec<String> = [
            "_rootJoint",
            "b_Root_00",
            "b_Hip_01",
            "b_Spine01_02",
            "b_Spine02_03",
            "b_Neck_04",
            "b_Head_05",
            "b_RightUpperArm_06",
            "b_RightForeArm_07",
            "b_RightHand_08",
            "b_LeftUpperArm_09",
            "b_LeftForeArm_010",
            "b_LeftHand_011",
            "b_Tail01_012",
            "b_LeftLeg01_015",
            "b_LeftLeg02_016",
            "b_LeftFoot01_017",
        ]
        .map(String::from)
        .to_vec();
        let parents = vec![
            None,
            Some(0),
            Some(1),
            Some(2),
            Some(3),
            Some(4),
            Some(5),
            Some(4),
            Some(7),
            Some(8),
            Some(4),
            Some(10),
            Some(11),
            Some(2),
            Some(2),
            Some(14),
            Some(15),
        ];
        let e = match_humanoid(&names, &parents, None, None).unwrap_err();
        let BindError::MissingBones { missing, .. } = &e else {
            panic!("{e}")
        };
        assert!(missing.contains(&"leftUpperLeg") && missing.contains(&"hips"));
        assert!(e.to_string().contains("leftUpperLeg"), "{e}");
    }

    #[test]
    fn explicit_map_overrides_and_validates() {
        let (n, p) = rig(|s| s.to_string());
        // Swap the hands explicitly: nesting check refuses (the left hand is not below the
        // left lower arm).
        let f = BoneMapFile::from_ron(
            r#"(name: "swap", bones: { "leftHand": "RightHand", "rightHand": "LeftHand" })"#,
        )
        .unwrap();
        assert!(f.auto);
        let e = match_humanoid(&n, &p, None, Some(&f)).unwrap_err();
        assert!(e.to_string().contains("leftHand"), "{e}");
        // A joint given to two bones.
        let f =
            BoneMapFile::from_ron(r#"(bones: { "chest": "Spine", "spine": "Spine" })"#).unwrap();
        assert!(match_humanoid(&n, &p, None, Some(&f)).is_err());
        // Unmapping an optional bone explicitly.
        let f = BoneMapFile::from_ron(r#"(bones: { "chest": "" })"#).unwrap();
        let m = match_humanoid(&n, &p, None, Some(&f)).unwrap();
        assert_eq!(m.get(B::Chest), None);
        assert_eq!(m.kind(B::Hips), Some(MatchKind::Alias));
        // auto: false -> only the file.
        let f = BoneMapFile::from_ron(r#"(bones: { "hips": "Hips" }, auto: false)"#).unwrap();
        let e = match_humanoid(&n, &p, None, Some(&f)).unwrap_err();
        assert!(matches!(e, BindError::MissingBones { .. }));
        assert!(BoneMapFile::from_ron(r#"(bones: { "tail": "x" })"#).is_err());
        let f = BoneMapFile::from_ron(r#"(bones: { "hips": "nope" })"#).unwrap();
        assert!(match_humanoid(&n, &p, None, Some(&f)).is_err());
    }

    #[test]
    fn vrm_extension_wins_over_aliases() {
        let (n, p) = rig(|s| s.to_string());
        // The VRM says the neck is Neck1.
        let vrm = vec![("neck".to_string(), 5)];
        let m = match_humanoid(&n, &p, Some(&vrm), None).unwrap();
        assert_eq!(m.get(B::Neck), Some(5));
        assert_eq!(m.kind(B::Neck), Some(MatchKind::Vrm));
    }

    /// A KayKit/Quaternius-style hierarchy: `Body` carries `Hips` (with the spine) and the
    /// thighs; the feet are IK targets under the root `Bone`; the hands are `Palm`s.
    fn kaykit() -> (Vec<String>, Vec<Option<usize>>) {
        let j = [
            ("Bone", None),
            ("Foot.L", Some(0)),
            ("Foot.R", Some(0)),
            ("Body", Some(0)),
            ("Hips", Some(3)),
            ("Abdomen", Some(4)),
            ("Torso", Some(5)),
            ("Neck", Some(6)),
            ("Head", Some(7)),
            ("Shoulder.L", Some(6)),
            ("UpperArm.L", Some(9)),
            ("LowerArm.L", Some(10)),
            ("Palm.L", Some(11)),
            ("Shoulder.R", Some(6)),
            ("UpperArm.R", Some(13)),
            ("LowerArm.R", Some(14)),
            ("Palm.R", Some(15)),
            ("UpperLeg.L", Some(3)),
            ("LowerLeg.L", Some(17)),
            ("UpperLeg.R", Some(3)),
            ("LowerLeg.R", Some(19)),
            ("PoleTarget.L", Some(0)),
        ];
        (
            j.iter().map(|x| x.0.to_string()).collect(),
            j.iter().map(|x| x.1).collect(),
        )
    }

    #[test]
    fn kaykit_pelvis_palms_and_ik_feet() {
        let (n, p) = kaykit();
        let m = match_humanoid(&n, &p, None, None).unwrap();
        let name = |b| n[m.get(b).unwrap()].as_str();
        // The thighs' parent is the pelvis; the named `Hips` joins the spine.
        assert_eq!(name(B::Hips), "Body");
        assert_eq!(m.kind(B::Hips), Some(MatchKind::Topology));
        assert_eq!(
            [name(B::Spine), name(B::Chest), name(B::UpperChest)],
            ["Hips", "Abdomen", "Torso"]
        );
        assert_eq!(
            [name(B::LeftHand), name(B::RightHand)],
            ["Palm.L", "Palm.R"]
        );
        assert_eq!(
            [name(B::LeftFoot), name(B::RightFoot)],
            ["Foot.L", "Foot.R"]
        );
        let mut d = detached_ends(&m, &p);
        d.sort();
        assert_eq!(d, vec![(1, 18), (2, 20)]);
        // A foot target that carries the hips is not an IK target: refused, with a hint.
        let mut p2 = p.clone();
        p2[3] = Some(1);
        let e = match_humanoid(&n, &p2, None, None).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("is no IK target"), "{msg}");
        assert!(msg.contains("explicit bone map"), "{msg}");
        // An explicit hips map is kept as given (and then checked).
        let f = BoneMapFile::from_ron(r#"(bones: { "hips": "Hips" })"#).unwrap();
        assert!(match_humanoid(&n, &p, None, Some(&f)).is_err());
    }

    #[test]
    fn bundled_maps_parse() {
        for (stem, text) in BUNDLED_MAPS {
            let f = BoneMapFile::from_ron(text).unwrap_or_else(|e| panic!("{stem}: {e}"));
            assert!(f.bones.len() >= 15, "{stem}");
        }
        assert_eq!(normalise_name("mixamorig:LeftUpLeg"), "leftupleg");
        assert_eq!(normalise_name("DEF-upper_arm.L"), "upperarml");
        assert_eq!(normalise_name("Bip01 L Thigh"), "lthigh");
        assert_eq!(normalise_name("J_Bip_C_Hips"), "hips");
        assert_eq!(normalise_name("Biped"), "biped");
    }
}
