//! Loading glTF 2.0 rigs (`.gltf` with external or `data:` buffers, `.glb`) and reading one skin
//! into a joint hierarchy that the binding can drive.
//!
//! Only the node hierarchy, the skin and its inverse bind matrices are read; meshes, materials
//! and images are left untouched (the raw JSON and buffers are kept so that the exporter can
//! write the file back with an animation added). `extensionsRequired` is not enforced, since
//! none of the extensions change nodes or skins.

use super::BindError;
use super::accessor::read_mat4s;
use super::binding::RigBinding;
use super::humanoid::{BoneMapFile, match_humanoid};
use super::rig::{IDENTITY_MATRIX, Rig, Trs};
use crate::skeleton::Skeleton;
use glam::Mat4;
use gltf::json::Value;
use std::path::{Path, PathBuf};

/// A loaded glTF document with its buffers.
#[derive(Clone, Debug)]
pub struct GltfAsset {
    json: Value,
    doc: gltf::Document,
    buffers: Vec<Vec<u8>>,
    base_dir: Option<PathBuf>,
}

/// Which skin of a document to bind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SkinSelect<'a> {
    /// The document's first skin.
    First,
    /// The skin with this index.
    Index(usize),
    /// The first skin with this name.
    Name(&'a str),
    /// The humanoid skin ([`GltfAsset::humanoid_rig`] without a bone map): in a document with
    /// several skins (a prop, a second mesh with its own joints), the one whose joints match a
    /// humanoid; the document's first skin when none does.
    Humanoid,
}

impl<'a> SkinSelect<'a> {
    /// Parse a command-line choice: a number is an index, anything else a name.
    pub fn parse(s: &'a str) -> SkinSelect<'a> {
        match s.parse::<usize>() {
            Ok(i) => SkinSelect::Index(i),
            Err(_) => SkinSelect::Name(s),
        }
    }
}

fn io_err(what: &'static str, path: &Path, e: impl std::fmt::Display) -> BindError {
    BindError::Io {
        what,
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Decode standard or URL-safe base64 (padding optional, whitespace ignored).
fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(s.len() / 4 * 3);
    let (mut acc, mut bits) = (0u32, 0u32);
    for c in s.bytes() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            b'=' | b' ' | b'\n' | b'\r' | b'\t' => continue,
            _ => return None,
        };
        acc = (acc << 6) | v as u32;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

/// Decode `%XX` escapes of a relative URI.
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        if b[i] == b'%'
            && i + 2 < b.len()
            && let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2]))
        {
            out.push((h * 16 + l) as u8);
            i += 3;
            continue;
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Bytes behind a URI: a `data:` URI or a file relative to `base`.
fn read_uri(uri: &str, base: Option<&Path>) -> Result<Vec<u8>, BindError> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (meta, data) = rest
            .split_once(',')
            .ok_or_else(|| BindError::Gltf("malformed data URI".into()))?;
        if !meta.ends_with(";base64") {
            return Err(BindError::Gltf(
                "data URIs must be base64-encoded".to_string(),
            ));
        }
        return base64_decode(data).ok_or_else(|| BindError::Gltf("bad base64 in data URI".into()));
    }
    if uri.contains("://") {
        return Err(BindError::Gltf(format!(
            "buffer URI {uri:?} is not a relative file or a data URI"
        )));
    }
    let base = base.ok_or_else(|| {
        BindError::Gltf(format!(
            "external resource {uri:?} but the document was not loaded from a file"
        ))
    })?;
    let p = base.join(percent_decode(uri));
    std::fs::read(&p).map_err(|e| io_err("glTF resource", &p, e))
}

impl GltfAsset {
    /// Load a `.gltf` or `.glb` file (external buffers are read relative to it).
    pub fn load(path: &Path) -> Result<GltfAsset, BindError> {
        let bytes = std::fs::read(path).map_err(|e| io_err("glTF file", path, e))?;
        Self::from_slice(&bytes, path.parent()).map_err(|e| e.in_file(&path.display().to_string()))
    }

    /// Parse a document from bytes (GLB or JSON). `base_dir` resolves external buffers.
    pub fn from_slice(bytes: &[u8], base_dir: Option<&Path>) -> Result<GltfAsset, BindError> {
        let (json_bytes, bin): (Vec<u8>, Option<Vec<u8>>) = if bytes.starts_with(b"glTF") {
            // The gltf crate subtracts the 12-byte header from the declared length unchecked
            // (an overflow panic in a build with overflow checks).
            if let Some(l) = bytes.get(8..12) {
                let declared = u32::from_le_bytes([l[0], l[1], l[2], l[3]]);
                if declared < 12 {
                    return Err(BindError::Gltf(format!(
                        "GLB: the header declares {declared} bytes, less than its own 12"
                    )));
                }
            }
            let glb =
                gltf::Glb::from_slice(bytes).map_err(|e| BindError::Gltf(format!("GLB: {e}")))?;
            (glb.json.into_owned(), glb.bin.map(|b| b.into_owned()))
        } else {
            (bytes.to_vec(), None)
        };
        let json: Value = gltf::json::deserialize::from_slice(&json_bytes)
            .map_err(|e| BindError::Gltf(format!("JSON: {e}")))?;
        let mut root: gltf::json::Root = gltf::json::deserialize::from_slice(&json_bytes)
            .map_err(|e| BindError::Gltf(format!("JSON: {e}")))?;
        // Extensions that are required for rendering do not change nodes or skins.
        root.extensions_required.clear();
        // The gltf crate's validation indexes a primitive's POSITION accessor unchecked.
        for (m, mesh) in root.meshes.iter().enumerate() {
            for (p, prim) in mesh.primitives.iter().enumerate() {
                for (semantic, a) in &prim.attributes {
                    if a.value() >= root.accessors.len() {
                        return Err(BindError::Gltf(format!(
                            "mesh {m} primitive {p}: attribute {semantic:?} refers to accessor {} \
                             of {}",
                            a.value(),
                            root.accessors.len()
                        )));
                    }
                }
            }
        }
        let doc = gltf::Document::from_json(root).map_err(|e| BindError::Gltf(e.to_string()))?;
        let mut buffers = Vec::new();
        let mut bin = bin;
        for b in doc.buffers() {
            let data = match b.source() {
                gltf::buffer::Source::Bin => bin.take().ok_or_else(|| {
                    BindError::Gltf(format!(
                        "buffer {} refers to a missing GLB chunk",
                        b.index()
                    ))
                })?,
                gltf::buffer::Source::Uri(u) => read_uri(u, base_dir)?,
            };
            if data.len() < b.length() {
                return Err(BindError::Gltf(format!(
                    "buffer {} holds {} bytes, byteLength says {}",
                    b.index(),
                    data.len(),
                    b.length()
                )));
            }
            buffers.push(data);
        }
        Ok(GltfAsset {
            json,
            doc,
            buffers,
            base_dir: base_dir.map(Path::to_path_buf),
        })
    }

    /// The raw document JSON (for exporters that write the document back).
    pub fn json(&self) -> &Value {
        &self.json
    }

    /// Buffer contents, by buffer index.
    pub fn buffers(&self) -> &[Vec<u8>] {
        &self.buffers
    }

    /// The bytes behind a URI of this document: a `data:` URI, or a file relative to the
    /// document's directory (for exporters that embed images).
    pub fn read_uri(&self, uri: &str) -> Result<Vec<u8>, BindError> {
        read_uri(uri, self.base_dir.as_deref())
    }

    /// Number of skins in the document.
    pub fn skin_count(&self) -> usize {
        self.doc.skins().len()
    }

    /// Number of nodes in the document.
    pub fn node_count(&self) -> usize {
        self.doc.nodes().len()
    }

    /// Read one skin into a [`GltfRig`].
    pub fn rig(&self, skin: SkinSelect<'_>) -> Result<GltfRig, BindError> {
        match skin {
            SkinSelect::Humanoid => self.humanoid_rig(None),
            s => GltfRig::new(self, s),
        }
    }

    /// The skin to drive: of the skins whose joints match a humanoid ([`match_humanoid`] with
    /// the file's VRM bones and `bone_map`), the one with the most joints (the first of
    /// those); the first skin when none matches, so that binding it says what is missing.
    /// [`GltfRig::skin`] tells which was taken.
    pub fn humanoid_rig(&self, bone_map: Option<&BoneMapFile>) -> Result<GltfRig, BindError> {
        let mut best: Option<GltfRig> = None;
        for i in 0..self.skin_count() {
            let Ok(r) = GltfRig::new(self, SkinSelect::Index(i)) else {
                continue;
            };
            let humanoid =
                match_humanoid(&r.rig.names(), &r.rig.parents(), r.vrm_humanoid(), bone_map)
                    .is_ok();
            if humanoid
                && best
                    .as_ref()
                    .is_none_or(|b| r.joint_count() > b.joint_count())
            {
                best = Some(r);
            }
        }
        match best {
            Some(r) => Ok(r),
            None => GltfRig::new(self, SkinSelect::First),
        }
    }
}

/// A glTF skin read as a [`Rig`] (joints in glTF joint order, the order of the skin's
/// `joints`), plus what only glTF has: the skin, the node of every joint and the file's VRM
/// humanoid bones.
///
/// The rig is built by [`Rig::with_parent_offsets`], the constructor an engine-filled rig
/// goes through too: joint names are the nodes' names made unique and non-empty (`joint<i>`
/// when unnamed, `name#<i>` for a repeated name); a joint's parent is its nearest ancestor
/// node that is a joint of this skin; the fixed transforms of non-joint nodes between a joint
/// and that parent (or above a root joint, like a Z-up `Armature` node) are the joint's parent
/// offset; inverse bind matrices are the skin's (identity when the skin has none, as glTF
/// specifies).
#[derive(Clone, Debug, PartialEq)]
pub struct GltfRig {
    /// Index of the skin in the document.
    pub skin: usize,
    /// The skin's name.
    pub skin_name: Option<String>,
    rig: Rig,
    nodes: Vec<usize>,
    vrm: Option<Vec<(String, usize)>>,
}

fn mat(m: [[f32; 4]; 4]) -> Mat4 {
    Mat4::from_cols_array_2d(&m)
}

impl GltfRig {
    fn new(asset: &GltfAsset, select: SkinSelect<'_>) -> Result<GltfRig, BindError> {
        let doc = &asset.doc;
        let skins: Vec<gltf::Skin> = doc.skins().collect();
        if skins.is_empty() {
            return Err(BindError::Skin("the document has no skin".into()));
        }
        let skin = match select {
            SkinSelect::First | SkinSelect::Humanoid => skins[0].clone(),
            SkinSelect::Index(i) => skins.get(i).cloned().ok_or_else(|| {
                BindError::Skin(format!(
                    "skin index {i} out of range (the document has {})",
                    skins.len()
                ))
            })?,
            SkinSelect::Name(n) => skins
                .iter()
                .find(|s| s.name() == Some(n))
                .cloned()
                .ok_or_else(|| {
                    let names: Vec<String> = skins
                        .iter()
                        .map(|s| format!("{:?}", s.name().unwrap_or("")))
                        .collect();
                    BindError::Skin(format!(
                        "no skin named {n:?}; the skins are: {}",
                        names.join(", ")
                    ))
                })?,
        };
        let nodes: Vec<gltf::Node> = doc.nodes().collect();
        let nn = nodes.len();
        let mut node_parent = vec![None; nn];
        for n in &nodes {
            for c in n.children() {
                node_parent[c.index()] = Some(n.index());
            }
        }
        let local: Vec<Mat4> = nodes.iter().map(|n| mat(n.transform().matrix())).collect();

        let joint_nodes: Vec<usize> = skin.joints().map(|n| n.index()).collect();
        let nj = joint_nodes.len();
        if nj == 0 {
            return Err(BindError::Skin("the skin has no joints".into()));
        }
        let mut joint_of_node = vec![None; nn];
        for (j, &n) in joint_nodes.iter().enumerate() {
            if joint_of_node[n].is_some() {
                return Err(BindError::Skin(format!(
                    "node {n} is listed twice as a joint"
                )));
            }
            joint_of_node[n] = Some(j);
        }
        let ibm: Vec<[f32; 16]> = match skin.inverse_bind_matrices() {
            Some(a) => read_mat4s(&a, nj, &asset.buffers)?,
            // glTF: "When undefined, each matrix is a 4x4 identity matrix."
            None => vec![IDENTITY_MATRIX; nj],
        };
        let mut used = std::collections::HashSet::new();
        let mut names = Vec::with_capacity(nj);
        let mut parents = Vec::with_capacity(nj);
        let mut rest = Vec::with_capacity(nj);
        let mut offsets = Vec::with_capacity(nj);
        for (j, &n) in joint_nodes.iter().enumerate() {
            let node = &nodes[n];
            // Nearest joint ancestor, and the fixed product of the non-joint nodes in between
            // (a chain longer than the node count is a cycle).
            let mut pre = Mat4::IDENTITY;
            let mut parent = None;
            let mut p = node_parent[n];
            let mut steps = 0;
            while let Some(q) = p {
                if let Some(pj) = joint_of_node[q] {
                    parent = Some(pj);
                    break;
                }
                steps += 1;
                if steps > nn {
                    return Err(BindError::Gltf("the node hierarchy has a cycle".into()));
                }
                pre = local[q] * pre;
                p = node_parent[q];
            }
            let (t, r, s) = node.transform().decomposed();
            let base = match node.name() {
                Some(x) if !x.is_empty() => x.to_string(),
                _ => format!("joint{j}"),
            };
            let name = if used.contains(&base) {
                format!("{base}#{j}")
            } else {
                base
            };
            used.insert(name.clone());
            names.push(name);
            parents.push(parent);
            rest.push(Trs {
                translation: t,
                rotation: r,
                scale: s,
            });
            offsets.push(pre.to_cols_array());
        }
        let rig = Rig::with_parent_offsets(&names, &parents, &rest, Some(&ibm), Some(&offsets))
            .map_err(|e| match e {
                BindError::Rig(m) => BindError::Skin(m),
                e => e,
            })?;
        let vrm = vrm_humanoid(&asset.json, &joint_of_node);
        Ok(GltfRig {
            skin: skin.index(),
            skin_name: skin.name().map(str::to_string),
            rig,
            nodes: joint_nodes,
            vrm,
        })
    }

    /// The skin as a format-neutral rig (glTF joint order).
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    /// The rig, without the glTF data.
    pub fn into_rig(self) -> Rig {
        self.rig
    }

    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        self.rig.joint_count()
    }

    /// The node index of every joint, glTF joint order.
    pub fn nodes(&self) -> &[usize] {
        &self.nodes
    }

    /// The document's VRM humanoid bones (from `VRMC_vrm` 1.0 or `VRM` 0.x) as (VRM bone name,
    /// joint index), for the bones whose node is a joint of this skin.
    pub fn vrm_humanoid(&self) -> Option<&[(String, usize)]> {
        self.vrm.as_deref()
    }

    /// Bind the skin to `source`: [`RigBinding::with_hints`] with the file's VRM humanoid
    /// bones as hints (an explicit `bone_map` still wins).
    pub fn bind(
        &self,
        source: &Skeleton,
        bone_map: Option<&BoneMapFile>,
    ) -> Result<RigBinding, BindError> {
        RigBinding::with_hints(&self.rig, source, bone_map, self.vrm_humanoid())
    }
}

/// Humanoid bones from a VRM extension: VRM 1.0 `VRMC_vrm.humanoid.humanBones` is an object
/// `{ "hips": { "node": 3 }, ... }`, VRM 0.x `VRM.humanoid.humanBones` an array
/// `[{ "bone": "hips", "node": 3 }, ...]`.
fn vrm_humanoid(json: &Value, joint_of_node: &[Option<usize>]) -> Option<Vec<(String, usize)>> {
    let ext = json.get("extensions")?;
    let joint = |v: &Value| {
        v.as_u64()
            .and_then(|n| joint_of_node.get(n as usize).copied().flatten())
    };
    let mut out = Vec::new();
    if let Some(bones) = ext
        .get("VRMC_vrm")
        .and_then(|v| v.get("humanoid"))
        .and_then(|v| v.get("humanBones"))
        .and_then(Value::as_object)
    {
        for (k, v) in bones {
            if let Some(j) = v.get("node").and_then(joint) {
                out.push((k.clone(), j));
            }
        }
    } else if let Some(bones) = ext
        .get("VRM")
        .and_then(|v| v.get("humanoid"))
        .and_then(|v| v.get("humanBones"))
        .and_then(Value::as_array)
    {
        for b in bones {
            if let (Some(k), Some(j)) = (
                b.get("bone").and_then(Value::as_str),
                b.get("node").and_then(joint),
            ) {
                out.push((k.to_string(), j));
            }
        }
    } else {
        return None;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_and_percent_decoding() {
        assert_eq!(base64_decode("aGVsbG8=").unwrap(), b"hello");
        assert_eq!(base64_decode("aGVsbG8").unwrap(), b"hello");
        assert_eq!(base64_decode("AAEC/w==").unwrap(), [0, 1, 2, 255]);
        assert!(base64_decode("a*b").is_none());
        assert_eq!(percent_decode("a%20b.bin"), "a b.bin");
        assert_eq!(percent_decode("100%"), "100%");
    }

    #[test]
    fn refuses_documents_without_skins() {
        let json =
            br#"{"asset":{"version":"2.0"},"nodes":[{"name":"a"}],"scenes":[{"nodes":[0]}]}"#;
        let a = GltfAsset::from_slice(json, None).unwrap();
        assert_eq!(a.skin_count(), 0);
        assert!(matches!(a.rig(SkinSelect::First), Err(BindError::Skin(_))));
        assert!(GltfAsset::from_slice(b"{not json", None).is_err());
        assert!(GltfAsset::from_slice(b"glTF\x02\0\0\0", None).is_err());
    }
}
