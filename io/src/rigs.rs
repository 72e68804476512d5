//! Procedural humanoid rigs written as skinned GLB: the bundled mannequin
//! (`assets/mannequin.glb`) and the test rigs in the naming conventions of common tools.

use crate::glb::{
    ARRAY_BUFFER, Bin, ELEMENT_ARRAY_BUFFER, ExportError, UNSIGNED_BYTE, UNSIGNED_SHORT, glb, num,
    nums, obj,
};
use dfn::skeleton::canonical;
use glam::{Mat4, Quat, Vec3};
use gltf::json::Value;

/// Joint naming convention of a procedural rig.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NameStyle {
    /// The canonical skeleton's names (`Hips`, `LeftArm`, ...; CMU BVH style).
    Canonical,
    /// Mixamo (`mixamorig:Hips`, `mixamorig:Spine2`, ...).
    Mixamo,
    /// Unreal mannequin (`pelvis`, `spine_01`, `upperarm_l`, ...).
    Unreal,
    /// Blender Rigify deform bones (`DEF-spine.003`, `DEF-upper_arm.L`, ...).
    Rigify,
    /// Daz Genesis 8 (`hip`, `abdomenLower`, `lShldrBend`, ...).
    Daz,
    /// VRM humanoid names (`hips`, `leftUpperArm`, ...).
    Vrm,
}

/// Name of a canonical joint (or an extra: `"root"`, `"spine_extra<k>"`, `"<side>_twist"`) in
/// a style.
fn style_name(style: NameStyle, role: &str) -> String {
    use NameStyle::*;
    fn side(s: &str) -> Option<(char, &str)> {
        if let Some(r) = s.strip_prefix("Left") {
            Some(('L', r))
        } else {
            s.strip_prefix("Right").map(|r| ('R', r))
        }
    }
    if role == "root" {
        return match style {
            Canonical => "Root".into(),
            Mixamo => "mixamorig:Root".into(),
            _ => "root".into(),
        };
    }
    if let Some(k) = role.strip_prefix("spine_extra") {
        return match style {
            Canonical => format!("SpineX{k}"),
            Mixamo => format!("mixamorig:SpineX{k}"),
            Unreal => format!("spine_extra_0{k}"),
            Rigify => format!("DEF-spine_extra.00{k}"),
            Daz => format!("abdomenExtra{k}"),
            Vrm => format!("spineExtra{k}"),
        };
    }
    if let Some(s) = role.strip_suffix("_twist") {
        let l = s == "Left";
        return match style {
            Canonical => format!("{s}ForeArmTwist"),
            Mixamo => format!("mixamorig:{s}ForeArmTwist"),
            Unreal => format!("lowerarm_twist_01_{}", if l { 'l' } else { 'r' }),
            Rigify => format!("DEF-forearm.{}.001", if l { 'L' } else { 'R' }),
            Daz => format!("{}ForearmTwist", if l { 'l' } else { 'r' }),
            Vrm => format!("{}LowerArmTwist", if l { "left" } else { "right" }),
        };
    }
    let center = |c: [&str; 5]| -> String {
        match style {
            Canonical => role.to_string(),
            Mixamo => c[0].to_string(),
            Unreal => c[1].to_string(),
            Rigify => c[2].to_string(),
            Daz => c[3].to_string(),
            Vrm => c[4].to_string(),
        }
    };
    match role {
        "Hips" => return center(["mixamorig:Hips", "pelvis", "DEF-spine", "hip", "hips"]),
        "LowerBack" => {
            return center([
                "mixamorig:Spine",
                "spine_01",
                "DEF-spine.001",
                "abdomenLower",
                "spine",
            ]);
        }
        "Spine" => {
            return center([
                "mixamorig:Spine1",
                "spine_02",
                "DEF-spine.002",
                "abdomenUpper",
                "chest",
            ]);
        }
        "Spine1" => {
            return center([
                "mixamorig:Spine2",
                "spine_03",
                "DEF-spine.003",
                "chestLower",
                "upperChest",
            ]);
        }
        "Neck" => {
            return center([
                "mixamorig:Neck",
                "neck_01",
                "DEF-spine.004",
                "neckLower",
                "neck",
            ]);
        }
        "Neck1" => {
            return center([
                "mixamorig:Neck1",
                "neck_02",
                "DEF-spine.005",
                "neckUpper",
                "neckUpper",
            ]);
        }
        "Head" => return center(["mixamorig:Head", "head", "DEF-spine.006", "head", "head"]),
        "HeadEnd" => {
            return center([
                "mixamorig:HeadTop_End",
                "head_end",
                "DEF-head_end",
                "head_end",
                "headEnd",
            ]);
        }
        _ => {}
    }
    let Some((s, part)) = side(role) else {
        return role.to_string();
    };
    let (lo, long) = if s == 'L' {
        ('l', "left")
    } else {
        ('r', "right")
    };
    let idx = [
        "Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot", "ToeBase",
    ]
    .iter()
    .position(|p| *p == part)
    .unwrap_or(0);
    let unreal = [
        "clavicle", "upperarm", "lowerarm", "hand", "thigh", "calf", "foot", "ball",
    ];
    let rigify = [
        "shoulder",
        "upper_arm",
        "forearm",
        "hand",
        "thigh",
        "shin",
        "foot",
        "toe",
    ];
    let daz = [
        "Collar",
        "ShldrBend",
        "ForearmBend",
        "Hand",
        "ThighBend",
        "Shin",
        "Foot",
        "Toe",
    ];
    let vrm = [
        "Shoulder", "UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot", "Toes",
    ];
    match style {
        Canonical => role.to_string(),
        Mixamo => format!("mixamorig:{role}"),
        Unreal => format!("{}_{lo}", unreal[idx]),
        Rigify => format!("DEF-{}.{s}", rigify[idx]),
        Daz => format!("{lo}{}", daz[idx]),
        Vrm => format!("{long}{}", vrm[idx]),
    }
}

/// Shape of a procedural humanoid rig (see [`humanoid_rig_glb`]).
#[derive(Clone, Debug, PartialEq)]
pub struct RigSpec {
    /// Name of the mesh node.
    pub name: String,
    /// Joint naming convention.
    pub names: NameStyle,
    /// Size relative to the canonical default proportions (1 = about 1.75 m tall).
    pub height_scale: f32,
    /// Arms lowered from horizontal at the shoulder by this angle (0 = T-pose, 45 = A-pose).
    pub arm_down_deg: f32,
    /// Extra joints inserted into the lower spine bone (they are not humanoid bones).
    pub extra_spine: usize,
    /// A twist joint halfway along each forearm (not a humanoid bone).
    pub forearm_twist: bool,
    /// Joint frames with +Y along the bone and a per-joint roll (as Blender exports them)
    /// instead of frames aligned with the scene axes.
    pub bone_frames: bool,
    /// Put the joints under a Z-up, centimetre `Armature` node (as FBX or COLLADA conversions
    /// do), so that the scene sees a Y-up, metre figure.
    pub z_up_armature: bool,
    /// An extra root joint on the ground above the hips (as the Unreal mannequin has).
    pub root_joint: bool,
    /// Move the hips joint up by this much (metres at scale 1; negative: down) while every
    /// other joint stays where it is: `-0.06` puts the thighs level with the pelvis joint,
    /// `-0.12` above it (as on the Unreal mannequin), `0.16` puts the pelvis joint above the
    /// first spine joint (its bone to the spine points down).
    pub hips_raise: f32,
    /// Canonical joints moved onto their parent joint, making zero-length bones (their
    /// children stay), e.g. `"LowerBack"` as in the CMU skeleton, or `"LeftShoulder"` for a
    /// clavicle at the chest joint.
    pub coincident: Vec<String>,
    /// Length of the legs (knees, ankles and toes about the upper leg joints) relative to the
    /// canonical proportions; the figure is moved so that it still stands with its lowest joint
    /// 3 cm (at scale 1) above the ground.
    pub leg_scale: f32,
    /// The figure faces -Z, its left side at -X (as VRM 0.x models are stored), instead of
    /// +Z: every joint turned 180 degrees about the vertical.
    pub facing_back: bool,
    /// The feet are IK targets: parented to a ground-level root joint (added when
    /// `root_joint` is off) instead of the lower legs, as Blender IK-control rigs and KayKit
    /// export them. The toes stay below the feet.
    pub ik_feet: bool,
    /// A second skin listed *before* the humanoid one: a two-joint prop (a staff held beside
    /// the figure) with its own mesh, as characters with weapons or accessories ship.
    pub prop_skin: bool,
}

impl Default for RigSpec {
    /// The bundled mannequin: canonical names, T-pose, Blender-style bone frames.
    fn default() -> Self {
        RigSpec {
            name: "dfn_mannequin".into(),
            names: NameStyle::Canonical,
            height_scale: 1.0,
            arm_down_deg: 0.0,
            extra_spine: 0,
            forearm_twist: false,
            bone_frames: true,
            z_up_armature: false,
            root_joint: false,
            hips_raise: 0.0,
            coincident: Vec::new(),
            leg_scale: 1.0,
            facing_back: false,
            ik_feet: false,
            prop_skin: false,
        }
    }
}

struct PJoint {
    role: String,
    name: String,
    parent: Option<usize>,
    pos: Vec3,
    /// Half-width of the box of the bone from the parent to this joint.
    width: f32,
    /// The joint its bone starts at, when not its parent (an IK foot: the lower leg).
    bone_from: Option<usize>,
}

/// Box width (full) for the bone ending at canonical joint `role`, metres at scale 1.
fn bone_width(role: &str) -> f32 {
    match role {
        "LowerBack" | "Spine" | "Spine1" => 0.26,
        "Neck" => 0.10,
        "Neck1" | "Head" => 0.08,
        "HeadEnd" => 0.18,
        r if r.ends_with("ForeArm") || r.ends_with("Hand") || r.ends_with("_twist") => 0.065,
        r if r.ends_with("Shoulder") || r.ends_with("Arm") => 0.08,
        r if r.ends_with("UpLeg") => 0.12,
        r if r.ends_with("Leg") => 0.12,
        r if r.ends_with("Foot") => 0.09,
        r if r.ends_with("ToeBase") => 0.08,
        _ => 0.08,
    }
}

/// Build a skinned procedural humanoid as GLB bytes: the canonical skeleton's proportions, a
/// box per bone skinned rigidly to the bone's parent joint (and a small box on the hands and
/// toes), one material, inverse bind matrices, no animation.
pub fn humanoid_rig_glb(spec: &RigSpec) -> Result<Vec<u8>, ExportError> {
    let sc = if spec.height_scale.is_finite() && spec.height_scale > 0.0 {
        spec.height_scale
    } else {
        return Err(ExportError("height scale must be > 0".into()));
    };
    let skel = canonical::skeleton();
    let rest = skel.rest_positions();
    let lowest = rest.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
    // Lowest joint (the toes) 3 cm above the ground (inside the foot box).
    let lift = Vec3::new(0.0, 0.03 - lowest, 0.0);
    let mut js: Vec<PJoint> = (0..skel.len())
        .map(|j| PJoint {
            role: skel.names[j].clone(),
            name: style_name(spec.names, &skel.names[j]),
            parent: skel.parent(j),
            pos: (Vec3::from_array(rest[j]) + lift) * sc,
            width: bone_width(&skel.names[j]) * sc,
            bone_from: None,
        })
        .collect();
    let idx = |js: &[PJoint], r: &str| js.iter().position(|j| j.role == r);
    if !spec.hips_raise.is_finite() {
        return Err(ExportError("hips raise must be finite".into()));
    }
    if !(spec.leg_scale.is_finite() && spec.leg_scale > 0.0) {
        return Err(ExportError("leg scale must be > 0".into()));
    }
    if spec.leg_scale != 1.0 {
        for side in ["Left", "Right"] {
            let Some(up) = idx(&js, &format!("{side}UpLeg")) else {
                continue;
            };
            let pivot = js[up].pos;
            for part in ["Leg", "Foot", "ToeBase"] {
                if let Some(k) = idx(&js, &format!("{side}{part}")) {
                    js[k].pos = pivot + (js[k].pos - pivot) * spec.leg_scale;
                }
            }
        }
        let low = js.iter().map(|j| j.pos.y).fold(f32::INFINITY, f32::min);
        let dy = 0.03 * sc - low;
        for j in &mut js {
            j.pos.y += dy;
        }
    }
    js[0].pos.y += spec.hips_raise * sc;
    for role in &spec.coincident {
        let k =
            idx(&js, role).ok_or_else(|| ExportError(format!("no canonical joint {role:?}")))?;
        if let Some(p) = js[k].parent {
            js[k].pos = js[p].pos;
        }
    }
    // Lower the arms about the upper arm joint.
    let a = spec.arm_down_deg.to_radians();
    for (side, sign) in [("Left", -1.0f32), ("Right", 1.0)] {
        let Some(sh) = idx(&js, &format!("{side}Arm")) else {
            continue;
        };
        let pivot = js[sh].pos;
        let rot = Quat::from_rotation_z(sign * a);
        for part in ["ForeArm", "Hand"] {
            if let Some(k) = idx(&js, &format!("{side}{part}")) {
                js[k].pos = pivot + rot * (js[k].pos - pivot);
            }
        }
    }
    // Extras are appended, so the skin's joint order is not parents-first.
    if spec.extra_spine > 0
        && let (Some(lb), Some(sp)) = (idx(&js, "LowerBack"), idx(&js, "Spine"))
    {
        let (p0, p1) = (js[lb].pos, js[sp].pos);
        let mut parent = lb;
        let n = spec.extra_spine;
        for k in 1..=n {
            let role = format!("spine_extra{k}");
            js.push(PJoint {
                name: style_name(spec.names, &role),
                role,
                parent: Some(parent),
                pos: p0.lerp(p1, k as f32 / (n + 1) as f32),
                width: 0.26 * sc,
                bone_from: None,
            });
            parent = js.len() - 1;
        }
        js[sp].parent = Some(parent);
    }
    if spec.forearm_twist {
        for side in ["Left", "Right"] {
            if let (Some(fa), Some(h)) = (
                idx(&js, &format!("{side}ForeArm")),
                idx(&js, &format!("{side}Hand")),
            ) {
                let role = format!("{side}_twist");
                js.push(PJoint {
                    name: style_name(spec.names, &role),
                    role,
                    parent: Some(fa),
                    pos: js[fa].pos.lerp(js[h].pos, 0.5),
                    width: 0.065 * sc,
                    bone_from: None,
                });
                js[h].parent = Some(js.len() - 1);
            }
        }
    }
    if spec.root_joint || spec.ik_feet {
        js.push(PJoint {
            role: "root".into(),
            name: style_name(spec.names, "root"),
            parent: None,
            pos: Vec3::ZERO,
            width: 0.0,
            bone_from: None,
        });
        let r = js.len() - 1;
        js[0].parent = Some(r);
        if spec.ik_feet {
            for side in ["Left", "Right"] {
                if let Some(f) = idx(&js, &format!("{side}Foot")) {
                    js[f].bone_from = js[f].parent;
                    js[f].parent = Some(r);
                }
            }
        }
    }
    if spec.facing_back {
        for j in &mut js {
            j.pos = Quat::from_rotation_y(std::f32::consts::PI) * j.pos;
        }
    }
    let n = js.len();
    let children: Vec<Vec<usize>> = (0..n)
        .map(|j| (0..n).filter(|&k| js[k].parent == Some(j)).collect())
        .collect();
    // Scene-space joint rotations.
    let mut world_rot = vec![Quat::IDENTITY; n];
    if spec.bone_frames {
        for j in 0..n {
            let dir = match children[j].first() {
                Some(&c) => js[c].pos - js[j].pos,
                None => js[j].parent.map_or(Vec3::Y, |p| js[j].pos - js[p].pos),
            };
            let dir = dir.try_normalize().unwrap_or(Vec3::Y);
            let roll = (j as f32 * 0.7).sin() * 1.2;
            world_rot[j] = Quat::from_rotation_arc(Vec3::Y, dir) * Quat::from_rotation_y(roll);
        }
    }
    // The armature node (scene from armature space) and joints' armature-space transforms.
    let arm = if spec.z_up_armature {
        Mat4::from_scale_rotation_translation(
            Vec3::splat(0.01),
            Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2),
            Vec3::ZERO,
        )
    } else {
        Mat4::IDENTITY
    };
    let arm_inv = arm.inverse();
    let (_, arm_rot, _) = arm.to_scale_rotation_translation();
    let a_pos: Vec<Vec3> = js.iter().map(|j| arm_inv.transform_point3(j.pos)).collect();
    let a_rot: Vec<Quat> = world_rot.iter().map(|q| arm_rot.inverse() * *q).collect();
    let mut local: Vec<(Vec3, Quat)> = Vec::with_capacity(n);
    for j in 0..n {
        local.push(match js[j].parent {
            Some(p) => (
                a_rot[p].inverse() * (a_pos[j] - a_pos[p]),
                (a_rot[p].inverse() * a_rot[j]).normalize(),
            ),
            None => (a_pos[j], a_rot[j]),
        });
    }
    // World matrices by composing the node transforms (exactly what a viewer computes).
    let mut world = vec![Mat4::IDENTITY; n];
    let mut done = vec![false; n];
    for _ in 0..n {
        for j in 0..n {
            if done[j] {
                continue;
            }
            let pw = match js[j].parent {
                Some(p) if done[p] => world[p],
                Some(_) => continue,
                None => arm,
            };
            world[j] = pw * Mat4::from_rotation_translation(local[j].1, local[j].0);
            done[j] = true;
        }
    }
    let ibm: Vec<f32> = world
        .iter()
        .flat_map(|m| {
            // Affine: the last row must be exactly (0, 0, 0, 1) (the validator checks it).
            let mut i = m.inverse();
            i.x_axis.w = 0.0;
            i.y_axis.w = 0.0;
            i.z_axis.w = 0.0;
            i.w_axis.w = 1.0;
            i.to_cols_array()
        })
        .collect();

    // Mesh: a box per bone, skinned to the bone's parent joint, plus hand and toe boxes.
    let mut mesh = MeshBuf::default();
    for j in 0..n {
        if let Some(p) = js[j].bone_from.or(js[j].parent)
            && js[j].width > 0.0
            && js[p].role != "root"
        {
            mesh.add_box(js[p].pos, js[j].pos, js[j].width, p);
        }
        let r = &js[j].role;
        if children[j].is_empty() && (r.ends_with("Hand") || r.ends_with("ToeBase")) {
            let p = js[j].parent.unwrap_or(j);
            let dir = (js[j].pos - js[p].pos).normalize_or(Vec3::Z);
            let len = if r.ends_with("Hand") { 0.16 } else { 0.06 } * sc;
            mesh.add_box(js[j].pos, js[j].pos + dir * len, js[j].width, j);
        }
    }
    if n > 255 {
        return Err(ExportError("too many joints for the mannequin".into()));
    }
    let mut bin = Bin {
        data: Vec::new(),
        views: Vec::new(),
        accessors: Vec::new(),
    };
    let primitive = mesh.primitive(&mut bin);
    let a_ibm = bin.f32_accessor(&ibm, "MAT4", false, None);

    let mut nodes: Vec<Value> = (0..n)
        .map(|j| {
            let mut o = obj([
                ("name", Value::from(js[j].name.as_str())),
                ("translation", nums(&local[j].0.to_array())),
                ("rotation", nums(&local[j].1.to_array())),
            ]);
            if !children[j].is_empty()
                && let Value::Object(m) = &mut o
            {
                m.insert(
                    "children".into(),
                    Value::Array(children[j].iter().map(|&c| Value::from(c)).collect()),
                );
            }
            o
        })
        .collect();
    let top: Vec<Value> = (0..n)
        .filter(|&j| js[j].parent.is_none())
        .map(Value::from)
        .collect();
    let mut scene_nodes = Vec::new();
    if spec.z_up_armature {
        nodes.push(obj([
            ("name", Value::from("Armature")),
            ("rotation", nums(&arm_rot.to_array())),
            ("scale", nums(&[0.01, 0.01, 0.01])),
            ("children", Value::Array(top)),
        ]));
        scene_nodes.push(Value::from(nodes.len() - 1));
    } else {
        scene_nodes.extend(top);
    }
    let mut meshes = vec![obj([
        ("name", Value::from(spec.name.as_str())),
        ("primitives", Value::Array(vec![primitive])),
    ])];
    let mut skins = vec![obj([
        ("name", Value::from("Armature")),
        ("inverseBindMatrices", Value::from(a_ibm)),
        ("joints", Value::Array((0..n).map(Value::from).collect())),
    ])];
    if spec.prop_skin {
        // A staff standing beside the figure: two joints, one box, its own skin (first).
        let (base, tip) = (
            Vec3::new(-0.5, 0.0, 0.2) * sc,
            Vec3::new(-0.5, 1.6, 0.2) * sc,
        );
        let mut prop = MeshBuf::default();
        prop.add_box(base, tip, 0.04 * sc, 0);
        let primitive = prop.primitive(&mut bin);
        let ibm: Vec<f32> = [base, tip]
            .iter()
            .flat_map(|p| Mat4::from_translation(-*p).to_cols_array())
            .collect();
        let a_ibm = bin.f32_accessor(&ibm, "MAT4", false, None);
        let k = nodes.len();
        nodes.push(obj([
            ("name", Value::from("Staff")),
            ("translation", nums(&base.to_array())),
            ("children", Value::Array(vec![Value::from(k + 1)])),
        ]));
        nodes.push(obj([
            ("name", Value::from("Staff_tip")),
            ("translation", nums(&(tip - base).to_array())),
        ]));
        scene_nodes.push(Value::from(k));
        meshes.push(obj([
            ("name", Value::from("staff")),
            ("primitives", Value::Array(vec![primitive])),
        ]));
        skins.insert(
            0,
            obj([
                ("name", Value::from("Staff")),
                ("inverseBindMatrices", Value::from(a_ibm)),
                (
                    "joints",
                    Value::Array(vec![Value::from(k), Value::from(k + 1)]),
                ),
            ]),
        );
        nodes.push(obj([
            ("name", Value::from("staff")),
            ("mesh", Value::from(1)),
            ("skin", Value::from(0)),
        ]));
        scene_nodes.push(Value::from(nodes.len() - 1));
    }
    bin.align(4);
    let humanoid_skin = usize::from(spec.prop_skin);
    nodes.push(obj([
        ("name", Value::from(spec.name.as_str())),
        ("mesh", Value::from(0)),
        ("skin", Value::from(humanoid_skin)),
    ]));
    scene_nodes.push(Value::from(nodes.len() - 1));
    let json = obj([
        (
            "asset",
            obj([
                ("version", Value::from("2.0")),
                (
                    "generator",
                    Value::from(format!(
                        "dfn {} procedural humanoid",
                        env!("CARGO_PKG_VERSION")
                    )),
                ),
            ]),
        ),
        ("scene", Value::from(0)),
        (
            "scenes",
            Value::Array(vec![obj([
                ("name", Value::from(spec.name.as_str())),
                ("nodes", Value::Array(scene_nodes)),
            ])]),
        ),
        ("nodes", Value::Array(nodes)),
        ("meshes", Value::Array(meshes)),
        (
            "materials",
            Value::Array(vec![obj([
                ("name", Value::from("mannequin")),
                (
                    "pbrMetallicRoughness",
                    obj([
                        ("baseColorFactor", nums(&[0.72, 0.74, 0.78, 1.0])),
                        ("metallicFactor", num(0.0)),
                        ("roughnessFactor", num(0.8)),
                    ]),
                ),
            ])]),
        ),
        ("skins", Value::Array(skins)),
        ("accessors", Value::Array(bin.accessors)),
        ("bufferViews", Value::Array(bin.views)),
        (
            "buffers",
            Value::Array(vec![obj([("byteLength", Value::from(bin.data.len()))])]),
        ),
    ]);
    glb(&json, &bin.data)
}

/// Triangles of boxes, each skinned rigidly to one joint.
#[derive(Default)]
struct MeshBuf {
    pos: Vec<f32>,
    nrm: Vec<f32>,
    jnt: Vec<u8>,
    idx: Vec<u16>,
}

impl MeshBuf {
    /// A box of width `w` from `a` to `b`, skinned to `joint`.
    fn add_box(&mut self, a: Vec3, b: Vec3, w: f32, joint: usize) {
        let axis = b - a;
        let Some(d) = axis.try_normalize() else {
            return;
        };
        let (u, v) = d.any_orthonormal_pair();
        let h = w * 0.5;
        let corner = |i: usize| {
            let e = if i & 4 != 0 { b } else { a };
            let su = if i & 1 != 0 { h } else { -h };
            let sv = if i & 2 != 0 { h } else { -h };
            e + u * su + v * sv
        };
        // Faces as (corner indices, outward normal).
        let faces: [([usize; 4], Vec3); 6] = [
            ([0, 2, 3, 1], -d),
            ([4, 5, 7, 6], d),
            ([0, 1, 5, 4], -v),
            ([2, 6, 7, 3], v),
            ([0, 4, 6, 2], -u),
            ([1, 3, 7, 5], u),
        ];
        for (c, nn) in faces {
            let base = (self.pos.len() / 3) as u16;
            let p: Vec<Vec3> = c.iter().map(|&i| corner(i)).collect();
            // Wind counter-clockwise seen from outside.
            let ccw = (p[1] - p[0]).cross(p[2] - p[0]).dot(nn) > 0.0;
            for q in &p {
                self.pos.extend_from_slice(&q.to_array());
                self.nrm.extend_from_slice(&nn.to_array());
                self.jnt.extend_from_slice(&[joint as u8, 0, 0, 0]);
            }
            let tri: [u16; 6] = if ccw {
                [0, 1, 2, 0, 2, 3]
            } else {
                [0, 2, 1, 0, 3, 2]
            };
            self.idx.extend(tri.iter().map(|t| base + t));
        }
    }

    /// Write the buffers into `bin`; the mesh primitive that uses them (material 0).
    fn primitive(&self, bin: &mut Bin) -> Value {
        let vcount = self.pos.len() / 3;
        let weights: Vec<f32> = (0..vcount).flat_map(|_| [1.0, 0.0, 0.0, 0.0]).collect();
        let a_pos = bin.f32_accessor(&self.pos, "VEC3", true, Some(ARRAY_BUFFER));
        let a_nrm = bin.f32_accessor(&self.nrm, "VEC3", false, Some(ARRAY_BUFFER));
        let v_j = bin.view(&self.jnt, Some(ARRAY_BUFFER));
        let a_j = bin.accessor(v_j, UNSIGNED_BYTE, vcount, "VEC4", None);
        let a_w = bin.f32_accessor(&weights, "VEC4", false, Some(ARRAY_BUFFER));
        let v_i = bin.view(bytemuck::cast_slice(&self.idx), Some(ELEMENT_ARRAY_BUFFER));
        let a_i = bin.accessor(v_i, UNSIGNED_SHORT, self.idx.len(), "SCALAR", None);
        obj([
            (
                "attributes",
                obj([
                    ("POSITION", Value::from(a_pos)),
                    ("NORMAL", Value::from(a_nrm)),
                    ("JOINTS_0", Value::from(a_j)),
                    ("WEIGHTS_0", Value::from(a_w)),
                ]),
            ),
            ("indices", Value::from(a_i)),
            ("material", Value::from(0)),
        ])
    }
}

/// The project's mannequin (`assets/mannequin.glb`): [`humanoid_rig_glb`] with the default
/// [`RigSpec`].
pub fn mannequin_glb() -> Result<Vec<u8>, ExportError> {
    humanoid_rig_glb(&RigSpec::default())
}

#[cfg(test)]
mod tests {
    use super::*;
    use dfn::retarget::{GltfAsset, SkinSelect};

    #[test]
    fn procedural_rigs_load_back_with_their_joints() {
        for names in [
            NameStyle::Canonical,
            NameStyle::Mixamo,
            NameStyle::Unreal,
            NameStyle::Rigify,
            NameStyle::Daz,
            NameStyle::Vrm,
        ] {
            let spec = RigSpec {
                names,
                extra_spine: 2,
                forearm_twist: true,
                root_joint: true,
                z_up_armature: true,
                ..RigSpec::default()
            };
            let bytes = humanoid_rig_glb(&spec).unwrap();
            let a = GltfAsset::from_slice(&bytes, None).unwrap();
            let rig = a.rig(SkinSelect::First).unwrap().into_rig();
            assert_eq!(rig.joint_count(), 24 + 2 + 2 + 1);
            // The scene sees metres, Y up: hips about 1 m high, toes near the ground.
            let hips = rig.rest_position(0).unwrap();
            assert!((hips[1] - 0.98).abs() < 0.02, "{names:?} {hips:?}");
            // Inverse bind matrices invert the rest world transforms.
            for j in rig.joints() {
                let m =
                    Mat4::from_cols_array(&j.rest_world) * Mat4::from_cols_array(&j.inverse_bind);
                assert!(m.abs_diff_eq(Mat4::IDENTITY, 1e-4), "{}", j.name);
            }
            let names = rig.names();
            let parents = rig.parents();
            dfn::retarget::match_humanoid(&names, &parents, None, None)
                .unwrap_or_else(|e| panic!("{spec:?}: {e}"));
        }
    }

    #[test]
    fn hips_raise_and_coincident_joints_move_only_those_joints() {
        let y = |spec: &RigSpec, name: &str| {
            let bytes = humanoid_rig_glb(spec).unwrap();
            let a = GltfAsset::from_slice(&bytes, None).unwrap();
            let rig = a.rig(SkinSelect::First).unwrap().into_rig();
            let j = rig.names().iter().position(|n| n == name).unwrap();
            Vec3::from_array(rig.rest_position(j).unwrap())
        };
        let base = RigSpec::default();
        let spec = RigSpec {
            hips_raise: -0.12,
            coincident: vec!["LowerBack".into(), "LeftShoulder".into()],
            ..RigSpec::default()
        };
        // The pelvis joint 12 cm lower, now below its thighs; the spine joint on it.
        assert!((y(&spec, "Hips") - y(&base, "Hips") - Vec3::new(0.0, -0.12, 0.0)).length() < 1e-5);
        assert!(y(&spec, "LeftUpLeg").y > y(&spec, "Hips").y + 0.05);
        assert!((y(&spec, "LowerBack") - y(&spec, "Hips")).length() < 1e-5);
        assert!((y(&spec, "LeftShoulder") - y(&spec, "Spine1")).length() < 1e-5);
        for other in ["LeftUpLeg", "Spine", "Spine1", "LeftArm", "Head"] {
            assert!(
                (y(&spec, other) - y(&base, other)).length() < 1e-5,
                "{other}"
            );
        }
        let bad = RigSpec {
            coincident: vec!["Tail".into()],
            ..RigSpec::default()
        };
        assert!(humanoid_rig_glb(&bad).is_err());
    }
}
