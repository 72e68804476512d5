//! glTF export: retargeted motion written into a rig's GLB as an animation.
//!
//! [`animated_glb`] keeps the source document whole (its JSON is edited as a tree, so unknown
//! fields and extensions survive): all buffers are merged into the GLB binary chunk (the first
//! buffer's bytes first, unchanged), external or `data:` images are embedded, and one animation
//! is inserted first in the list, with a rotation channel per skin joint and a translation
//! channel for the hips, linear interpolation, one key per tick.

use crate::glb::{Bin, ExportError, array_mut, glb, nums, obj};
use dfn::retarget::{GltfAsset, GltfRig, RigBinding, Trs};
use glam::Quat;
use gltf::json::Value;

/// One clip of retargeted motion: `trs` holds `frames * joint_count` local transforms in
/// glTF joint order (as [`RigBinding::apply`] writes them), one frame per tick at `rate_hz`.
#[derive(Clone, Copy, Debug)]
pub struct Clip<'a> {
    /// Animation name.
    pub name: &'a str,
    /// Frames per second.
    pub rate_hz: f32,
    /// Frame-major local transforms.
    pub trs: &'a [Trs],
}

/// Write `asset` as a GLB with `clip` added as its first animation (see the module docs).
/// `rig` is the skin of `asset` that `binding` was made from (its node indices name the
/// animated nodes).
pub fn animated_glb(
    asset: &GltfAsset,
    rig: &GltfRig,
    binding: &RigBinding,
    clip: &Clip<'_>,
) -> Result<Vec<u8>, ExportError> {
    if binding.rig() != rig.rig() {
        return Err(ExportError(
            "the binding was not made from this glTF rig".into(),
        ));
    }
    if rig.nodes().iter().any(|&n| n >= asset.node_count()) {
        return Err(ExportError(
            "the glTF rig's nodes are not nodes of this document".into(),
        ));
    }
    let joints = rig.rig().joints();
    let nj = joints.len();
    if clip.trs.is_empty() || !clip.trs.len().is_multiple_of(nj) {
        return Err(ExportError(format!(
            "{} transforms are not whole frames of {nj} joints",
            clip.trs.len()
        )));
    }
    if !(clip.rate_hz.is_finite() && clip.rate_hz > 0.0) {
        return Err(ExportError("the frame rate must be > 0".into()));
    }
    let frames = clip.trs.len() / nj;
    let mut json = asset.json().clone();
    // Merge every buffer into the binary chunk (buffer 0's bytes first, unchanged).
    let mut bin = Bin {
        data: Vec::new(),
        views: Vec::new(),
        accessors: Vec::new(),
    };
    let mut base = Vec::new();
    for b in asset.buffers() {
        bin.align(16);
        base.push(bin.data.len());
        bin.data.extend_from_slice(b);
    }
    let views = array_mut(&mut json, "bufferViews")?;
    for v in views.iter_mut() {
        let Value::Object(m) = v else { continue };
        let b = m.get("buffer").and_then(Value::as_u64).unwrap_or(0) as usize;
        let off = m.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
        let at = base
            .get(b)
            .copied()
            .ok_or_else(|| ExportError(format!("a buffer view refers to missing buffer {b}")))?;
        m.insert("buffer".into(), Value::from(0));
        m.insert("byteOffset".into(), Value::from(at + off));
    }
    bin.views = std::mem::take(views);
    // Embed images that live in files or data URIs.
    let images = array_mut(&mut json, "images")?.clone();
    let mut new_images = Vec::with_capacity(images.len());
    for mut img in images {
        if let Value::Object(m) = &mut img
            && let Some(uri) = m.get("uri").and_then(Value::as_str).map(str::to_string)
        {
            let bytes = asset.read_uri(&uri)?;
            let lower = uri.to_ascii_lowercase();
            let mime = if lower.starts_with("data:image/jpeg")
                || lower.ends_with(".jpg")
                || lower.ends_with(".jpeg")
            {
                "image/jpeg"
            } else {
                "image/png"
            };
            let v = bin.view(&bytes, None);
            m.remove("uri");
            m.insert("bufferView".into(), Value::from(v));
            m.entry("mimeType".to_string())
                .or_insert_with(|| Value::from(mime));
        }
        new_images.push(img);
    }
    if !new_images.is_empty() {
        *array_mut(&mut json, "images")? = new_images;
    } else if let Value::Object(m) = &mut json {
        m.remove("images");
    }
    bin.accessors = std::mem::take(array_mut(&mut json, "accessors")?);

    // Animated nodes must use TRS, not a matrix.
    let nodes = array_mut(&mut json, "nodes")?;
    for (j, &node) in joints.iter().zip(rig.nodes()) {
        let Some(Value::Object(m)) = nodes.get_mut(node) else {
            return Err(ExportError(format!("joint node {node} is missing")));
        };
        if m.remove("matrix").is_some() {
            m.insert("translation".into(), nums(&j.rest.translation));
            m.insert("rotation".into(), nums(&j.rest.rotation));
            m.insert("scale".into(), nums(&j.rest.scale));
        }
    }

    // The animation.
    let times: Vec<f32> = (0..frames).map(|i| i as f32 / clip.rate_hz).collect();
    let input = bin.f32_accessor(&times, "SCALAR", true, None);
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    let mut add = |bin: &mut Bin, data: Vec<f32>, kind: &str, node: usize, path: &str| {
        let out = bin.f32_accessor(&data, kind, false, None);
        samplers.push(obj([
            ("input", Value::from(input)),
            ("output", Value::from(out)),
            ("interpolation", Value::from("LINEAR")),
        ]));
        channels.push(obj([
            ("sampler", Value::from(samplers.len() - 1)),
            (
                "target",
                obj([("node", Value::from(node)), ("path", Value::from(path))]),
            ),
        ]));
    };
    for (j, &node) in rig.nodes().iter().enumerate() {
        let mut rot = Vec::with_capacity(frames * 4);
        let mut prev = Quat::IDENTITY;
        for f in 0..frames {
            let mut q = Quat::from_array(clip.trs[f * nj + j].rotation).normalize();
            // Keep neighbouring keys on the same hemisphere so LINEAR takes the short way.
            if f > 0 && q.dot(prev) < 0.0 {
                q = -q;
            }
            prev = q;
            rot.extend_from_slice(&q.to_array());
        }
        add(&mut bin, rot, "VEC4", node, "rotation");
    }
    let hips = binding.hips_joint();
    let tr: Vec<f32> = (0..frames)
        .flat_map(|f| clip.trs[f * nj + hips].translation)
        .collect();
    add(&mut bin, tr, "VEC3", rig.nodes()[hips], "translation");
    let anim = obj([
        ("name", Value::from(clip.name)),
        ("samplers", Value::Array(samplers)),
        ("channels", Value::Array(channels)),
    ]);
    array_mut(&mut json, "animations")?.insert(0, anim);

    bin.align(4);
    *array_mut(&mut json, "bufferViews")? = std::mem::take(&mut bin.views);
    *array_mut(&mut json, "accessors")? = std::mem::take(&mut bin.accessors);
    *array_mut(&mut json, "buffers")? = vec![obj([("byteLength", Value::from(bin.data.len()))])];
    glb(&json, &bin.data)
}
