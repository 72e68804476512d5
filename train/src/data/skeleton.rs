//! Skeletons: the canonical skeleton the pipeline retargets onto, and source skeletons built
//! from BVH hierarchies.

use super::family::JointMap;
use dfn::skeleton::{Skeleton, canonical};
use dfn_io::bvh::Bvh;
use glam::Vec3;

/// CMU ASF length unit in metres (also the `unit` of `assets/joint_maps/cmu.ron`).
pub const CMU_UNIT: f32 = 0.056_444;

/// The canonical skeleton's bone offsets (metres, T-pose, facing +Z, left = +X): the mean
/// rest offsets of the 45 clips of the `cmu` family in CMU units times [`CMU_UNIT`]
/// ([`mean_canonical_offsets`]), fixed so that adding data never moves the skeleton. They are
/// the skeleton of the bundled model `assets/models/cmu-mixed.dfn` (tested bit for bit).
pub const CANONICAL_OFFSETS: [[f32; 3]; 24] = [
    [0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0],
    [0.0010906865, 0.11495053, -0.010478075],
    [0.0015352017, 0.11550808, 0.00027527104],
    [0.0009512072, 0.10695621, 0.005102913],
    [0.00042631515, 0.09542301, 0.010327054],
    [0.0005694071, 0.095710404, -0.012207678],
    [-2.8096968e-6, 0.097479165, -0.005314166],
    [0.0009512072, 0.10695621, 0.005102913],
    [0.18688367, 0.06049902, -0.017199872],
    [0.28396946, 0.0, 0.0],
    [0.19828059, 0.0, 0.0],
    [0.0009512072, 0.10695621, 0.005102913],
    [-0.1911714, 0.051042892, -0.031366784],
    [-0.29843694, -1.5904732e-5, -2.960172e-5],
    [-0.19810656, 0.0, 0.0],
    [0.096166745, -0.10359693, 0.031697296],
    [0.14164205, -0.38915884, 0.0],
    [0.14966244, -0.41119465, 0.0],
    [0.009725168, -0.026717987, 0.12210113],
    [-0.08756856, -0.10359688, 0.031697296],
    [-0.14393951, -0.3954706, 0.0],
    [-0.15071991, -0.41409972, 0.0],
    [-0.013110544, -0.03602141, 0.12143881],
];

/// The floor height of the canonical data (metres): the 5th percentile of the lowest canonical
/// joint's height, averaged over the clips of the `cmu` family (which stand on y = 0 as
/// captured). Families with [`Ground::Align`](super::Ground::Align) are shifted to it.
pub const GROUND_HEIGHT: f32 = 0.035556532;

/// The canonical skeleton: canonical topology with [`CANONICAL_OFFSETS`].
pub fn canonical_skeleton() -> Skeleton {
    let mut s = canonical::skeleton();
    s.offsets = CANONICAL_OFFSETS.to_vec();
    s
}

fn rest_world(s: &Skeleton) -> Vec<Vec3> {
    s.rest_positions()
        .into_iter()
        .map(Vec3::from_array)
        .collect()
}

/// The mean canonical bone offsets over `sources` (source skeleton, canonical -> source map),
/// in metres: for every canonical bone whose two ends are mapped, the mean of the source rest
/// vectors between the two mapped joints times `unit`; other bones keep
/// [`canonical::default_offsets`]. [`CANONICAL_OFFSETS`] is this over the `cmu` family.
pub fn mean_canonical_offsets(
    sources: &[(Skeleton, Vec<Option<usize>>)],
    unit: f32,
) -> Vec<[f32; 3]> {
    let mut s = canonical::skeleton();
    for j in 1..s.len() {
        let p = s.parents[j] as usize;
        let mut acc = Vec3::ZERO;
        let mut n = 0;
        for (src, map) in sources {
            if let (Some(a), Some(b)) = (map[j], map[p]) {
                let w = rest_world(src);
                acc += (w[a] - w[b]) * unit;
                n += 1;
            }
        }
        if n > 0 {
            s.offsets[j] = (acc / n as f32).to_array();
        }
    }
    s.offsets
}

/// A BVH hierarchy as a [`Skeleton`], End Sites appended as leaf joints `X_End`, rest
/// rotations identity (the zero pose).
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

/// A key equal for two source skeletons with the same names, parents and offsets except the
/// root's (which holds a take's start position in some families): the clips of one
/// calibration group.
pub fn hierarchy_key(s: &Skeleton) -> String {
    let mut k = String::new();
    for (i, n) in s.names.iter().enumerate() {
        let o = if i == 0 { [0.0; 3] } else { s.offsets[i] };
        k.push_str(&format!(
            "{n}:{}:{:08x}{:08x}{:08x};",
            s.parents[i],
            o[0].to_bits(),
            o[1].to_bits(),
            o[2].to_bits()
        ));
    }
    k
}

/// Map canonical joints to source indices (`None`: the canonical joint is not mapped).
pub fn source_map(map: &JointMap, src: &Skeleton) -> Result<Vec<Option<usize>>, String> {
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
