//! `dfn generate` (stream motion, optionally directed by a controllable model's style,
//! velocity, turn or a path (`steer`); write canonical BVH, or a rig's GLB with the motion
//! retargeted onto it, and optionally a filmstrip and a top-view PNG) and `dfn mannequin`.

use dfn::retarget::{BoneMapFile, GltfAsset, GltfRig, RigBinding, SkinSelect, Trs};
use dfn::{Character, CharacterOptions, Start};
use dfn_io::canonical::{self, Frame};
use dfn_io::export::{self, Clip};
use dfn_train::plot::{FilmRow, LEFT, MIDDLE, RIGHT, StickSkeleton, View, filmstrip};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Arguments of `dfn generate`.
#[derive(clap::Args)]
pub struct GenerateArgs {
    /// Model file (.dfn). Default: the model built into this binary (a copy of
    /// assets/models/dfn-control.dfn made at compile time), so `dfn` works from any directory.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Seed state name (default: the --style's seed state when the model has one of that name,
    /// else the model's first).
    #[arg(long)]
    seed_state: Option<String>,
    /// Prime from this BVH instead of a seed state: any skeleton family the data pipeline
    /// reads (a bundled joint map: cmu 31-joint, cmu_daz 43-joint, accad 22-joint), retargeted
    /// as the pipeline does, or the canonical skeleton (e.g. an earlier `dfn generate`).
    #[arg(long, conflicts_with = "seed_state")]
    prefix: Option<PathBuf>,
    /// RNG seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Seconds of motion.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Noise temperature (1 = the model's own sampling scales, 0 = its mean path).
    #[arg(long, default_value_t = 1.0)]
    temperature: f32,
    /// Replace the model's sampling scales: FUTURE,CURRENT noise scales of the two latents at
    /// temperature 1 (e.g. `1,1`: the plain prior; default: the model's own, `dfn inspect`).
    #[arg(long, value_parser = crate::parse_sampling)]
    sampling: Option<dfn::model::Sampling>,
    /// Replace the model's sampling of undirected characters (no velocity, turn or path
    /// command; docs/control.md), as FUTURE,CURRENT (default: the model's own, `dfn inspect`).
    /// Controllable models only.
    #[arg(long, value_parser = crate::parse_sampling)]
    free_sampling: Option<dfn::model::Sampling>,
    /// Turn off the foot lock (on by default for a model with foot contacts): the model's raw
    /// output, feet free to slide.
    #[arg(long)]
    no_foot_lock: bool,
    /// Turn off command tracking (on by default, docs/control.md): the velocity and turn
    /// commands reach the model as given instead of being corrected by what the root achieves.
    #[arg(long)]
    no_tracking: bool,
    /// Retarget onto this glTF rig (.glb or .gltf; humanoid, see docs/retarget.md); the output
    /// must then be .glb: the rig with the motion added as its first animation.
    #[arg(long)]
    rig: Option<PathBuf>,
    /// Skin of the rig to drive: index or name (default: the humanoid one, see docs/retarget.md).
    #[arg(long, requires = "rig")]
    skin: Option<String>,
    /// Explicit humanoid bone map (RON, VRM bone name -> joint name), overriding automatic
    /// matching.
    #[arg(long, requires = "rig")]
    bone_map: Option<PathBuf>,
    /// Also draw a filmstrip PNG (stick figures: the rest pose from the front and the side,
    /// then the frames from the side; source skeleton on top, the retargeted rig below when
    /// --rig is given).
    #[arg(long)]
    filmstrip: Option<PathBuf>,
    /// Number of frames in the filmstrip.
    #[arg(long, default_value_t = 8)]
    filmstrip_frames: usize,
    /// Output file: .bvh (canonical skeleton) or .glb (with --rig).
    #[arg(long)]
    out: PathBuf,
    /// Style, velocity, turn, path and top view.
    #[command(flatten)]
    steer: crate::steer::SteerArgs,
}

/// Create the directories above an output file (so `--out out/motion.bvh` works on a fresh
/// clone).
pub(crate) fn ensure_parent(p: &Path) -> Result<(), String> {
    match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => {
            std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))
        }
        _ => Ok(()),
    }
}

fn ext(p: &Path) -> String {
    p.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

/// Run `dfn generate`.
pub fn generate(a: GenerateArgs) -> Result<(), String> {
    if !(a.seconds.is_finite() && a.seconds > 0.0 && a.seconds <= 86_400.0) {
        return Err("--seconds must be within (0, 86400]".into());
    }
    let out_ext = ext(&a.out);
    match (out_ext.as_str(), &a.rig) {
        ("bvh", None) | ("glb", Some(_)) => {}
        ("glb", None) => {
            return Err(
                "a .glb output needs --rig RIG.glb (e.g. --rig assets/mannequin.glb)".into(),
            );
        }
        ("bvh", Some(_)) => {
            return Err("--rig writes the rig with its animation: use a .glb output".into());
        }
        _ => {
            return Err(format!(
                "--out must end in .bvh or .glb: {}",
                a.out.display()
            ));
        }
    }
    if a.filmstrip.is_some() && !(1..=64).contains(&a.filmstrip_frames) {
        return Err("--filmstrip-frames must be within 1..=64".into());
    }
    let (mut m, model_name) = crate::bundled::load(a.model.as_deref())?;
    if let Some(s) = a.sampling {
        m = m.with_sampling(s).map_err(|e| e.to_string())?;
    }
    if let Some(s) = a.free_sampling {
        m = m.with_free_sampling(Some(s)).map_err(|e| e.to_string())?;
    }
    let m = Arc::new(m);
    let mut steer = a.steer.resolve(&m, &model_name)?;
    let prefix = match &a.prefix {
        Some(p) => {
            let mut pre =
                dfn_train::eval::prefix::load_prefix(p, m.skeleton(), m.rate_hz() as f64)?;
            let dropped = pre.keep_last(dfn::MAX_PREFIX_FRAMES);
            println!(
                "priming from {} ({} skeleton, {} frames at {} Hz{}{})",
                p.display(),
                pre.family,
                pre.frames(),
                m.rate_hz(),
                if pre.trimmed > 0 {
                    format!(", {} leading calibration frames dropped", pre.trimmed)
                } else {
                    String::new()
                },
                if dropped > 0 {
                    format!(", the first {dropped} frames dropped (at most MAX_PREFIX_FRAMES)")
                } else {
                    String::new()
                }
            );
            Some(pre)
        }
        None => None,
    };
    let start = match (&a.seed_state, &prefix) {
        (_, Some(p)) => Start::Prefix {
            rotations: &p.rotations,
            hips: &p.hips,
        },
        (Some(name), None) => Start::SeedStateName(name),
        (None, None) => match steer
            .control
            .style
            .map(|i| m.style_name(i).unwrap_or_default())
        {
            // A style with a seed state of its name starts there: `--style walk` walks from
            // the first tick instead of turning into a walk from the model's first seed state.
            Some(name) if m.seed_state_index(name).is_some() => {
                println!(
                    "starting from the seed state {name:?} (the style's; --seed-state picks another)"
                );
                Start::SeedStateName(name)
            }
            _ => Start::SeedState(0),
        },
    };
    let options = CharacterOptions {
        start,
        rng_seed: a.seed,
        temperature: a.temperature,
        foot_lock: !a.no_foot_lock,
        control: steer.control,
        command_tracking: !a.no_tracking,
        ..Default::default()
    };
    let mut c = Character::new(m.clone(), &options).map_err(|e| match (e, start) {
        (dfn::Error::UnknownSeedState, Start::SeedStateName(name)) => {
            let names: Vec<&str> = m.seed_state_names().collect();
            format!(
                "unknown seed state {name:?}; the model has: {}",
                names.join(", ")
            )
        }
        (e, _) => e.to_string(),
    })?;
    steer.start(&c);

    // The rig, bound before streaming so a refused rig fails fast.
    let rig = match &a.rig {
        Some(p) => {
            let asset = GltfAsset::load(p).map_err(|e| e.to_string())?;
            let map = match &a.bone_map {
                Some(bm) => Some(BoneMapFile::load(bm).map_err(|e| e.to_string())?),
                None => None,
            };
            // The named skin, else the humanoid one (docs/retarget.md, "Conventions").
            let r = match a.skin.as_deref() {
                Some(s) => asset.rig(SkinSelect::parse(s)),
                None => asset.humanoid_rig(map.as_ref()),
            }
            .map_err(|e| format!("{}: {e}", p.display()))?;
            // Feet on the rig's ground (docs/retarget.md, "Feet") when the model has contacts.
            let b = r
                .bind(m.skeleton(), map.as_ref())
                .and_then(|b| b.with_model_contacts(&m))
                .map_err(|e| format!("{}: {e}", p.display()))?;
            print_binding(p, &asset, &r, &b);
            Some((asset, r, b))
        }
        None => None,
    };

    let ticks = (a.seconds * m.rate_hz() as f64).round().max(1.0) as usize;
    let strip_at: Vec<usize> = match a.filmstrip {
        Some(_) => {
            let k = a.filmstrip_frames.min(ticks);
            (0..k)
                .map(|i| if k == 1 { 0 } else { i * (ticks - 1) / (k - 1) })
                .collect()
        }
        None => Vec::new(),
    };
    let src_skel = StickSkeleton::from_names(&m.skeleton().names, &m.skeleton().parents);
    let mut src_frames: Vec<Vec<[f32; 3]>> = Vec::new();
    let rig_skel = rig.as_ref().map(|(_, _, b)| rig_stick_skeleton(b));
    let mut rig_frames: Vec<Vec<[f32; 3]>> = Vec::new();
    let mut frames = Vec::with_capacity(ticks);
    let mut trs: Vec<Trs> = Vec::new();
    let mut scratch = rig.as_ref().map(|(_, _, b)| b.scratch());
    let mut buf = rig
        .as_ref()
        .map(|(_, _, b)| vec![Trs::IDENTITY; b.joint_count()])
        .unwrap_or_default();
    if a.filmstrip.is_some() {
        // Two leading columns: the source's rest pose (feet on the ground) and the rig driven
        // by it, from the front and from the side.
        let skel = m.skeleton();
        let rest = skel.rest_positions();
        let lift = -rest.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
        let src: Vec<[f32; 3]> = rest.iter().map(|p| [p[0], p[1] + lift, p[2]]).collect();
        let mut pose: Vec<dfn::Transform> = skel
            .offsets
            .iter()
            .zip(&skel.rest_rotations)
            .map(|(o, r)| dfn::Transform {
                rotation: *r,
                translation: *o,
            })
            .collect();
        pose[0].translation = [0.0, lift, 0.0];
        for _ in 0..2 {
            src_frames.push(src.clone());
        }
        if let (Some((_, _, b)), Some(sc)) = (&rig, &mut scratch) {
            b.apply(&dfn::Transform::IDENTITY, &pose, sc, &mut buf, None)
                .map_err(|e| format!("retarget of the rest pose: {e}"))?;
            let p: Vec<[f32; 3]> = (0..b.joint_count())
                .map(|j| sc.world_position(j).unwrap_or([0.0; 3]))
                .collect();
            rig_frames.push(p.clone());
            rig_frames.push(p);
        }
    }
    for i in 0..ticks {
        if i > 0 {
            steer.before_tick(&mut c)?;
            c.tick();
            steer.after_tick(&c);
        }
        let root = c.root_transform();
        frames.push(Frame {
            root,
            joints: c.pose().to_vec(),
        });
        if let (Some((_, _, b)), Some(sc)) = (&rig, &mut scratch) {
            let planted = [0, 1, 2, 3].map(|f| c.is_foot_pinned(f));
            b.apply_planted(&root, c.pose(), &planted, sc, &mut buf, None)
                .map_err(|e| format!("retarget at tick {i}: {e}"))?;
            trs.extend_from_slice(&buf);
            if strip_at.contains(&i) {
                rig_frames.push(
                    (0..b.joint_count())
                        .map(|j| sc.world_position(j).unwrap_or([0.0; 3]))
                        .collect(),
                );
            }
        }
        if strip_at.contains(&i) {
            src_frames.push(c.world_positions().to_vec());
        }
    }
    ensure_parent(&a.out)?;
    if let Some(p) = &a.filmstrip {
        ensure_parent(p)?;
    }
    let faults = if c.fault_ticks() > 0 {
        format!(" ({} fault ticks)", c.fault_ticks())
    } else {
        String::new()
    };
    match &rig {
        None => {
            let bvh = canonical::to_bvh(m.skeleton(), m.rate_hz(), &frames);
            bvh.save(&a.out)
                .map_err(|e| format!("{}: {e}", a.out.display()))?;
        }
        Some((asset, r, b)) => {
            let clip = Clip {
                name: "dfn",
                rate_hz: m.rate_hz(),
                trs: &trs,
            };
            let bytes = export::animated_glb(asset, r, b, &clip).map_err(|e| e.to_string())?;
            std::fs::write(&a.out, bytes).map_err(|e| format!("{}: {e}", a.out.display()))?;
        }
    }
    println!(
        "wrote {} frames ({:.2} s at {} Hz) to {}{}",
        ticks,
        ticks as f64 / m.rate_hz() as f64,
        m.rate_hz(),
        a.out.display(),
        faults
    );
    steer.finish(m.rate_hz() as f64)?;
    if let Some(p) = &a.filmstrip {
        let mut rows = vec![FilmRow {
            label: "SOURCE".into(),
            skeleton: &src_skel,
            views: vec![View::Front, View::Side],
            frames: centred(src_frames, None),
        }];
        if let (Some(skel), Some((_, _, b))) = (&rig_skel, &rig) {
            // At the source's size: the rig's units divided by its leg-length ratio.
            let k = 1.0 / b.root_scale();
            let frames = centred(rig_frames, Some(b.driven_joints()))
                .into_iter()
                .map(|f| f.iter().map(|p| p.map(|v| v * k)).collect())
                .collect();
            rows.push(FilmRow {
                label: format!("RIG X{:.3}", b.root_scale()),
                skeleton: skel,
                views: vec![View::Front, View::Side],
                frames,
            });
        }
        let mut labels = vec!["REST FRONT".to_string(), "REST SIDE".to_string()];
        labels.extend(
            strip_at
                .iter()
                .map(|&i| format!("T={:.1}S", i as f64 / m.rate_hz() as f64)),
        );
        // One scale for every cell: the tallest pose fits with a margin.
        let top = rows
            .iter()
            .flat_map(|r| r.frames.iter().flatten())
            .map(|p| p[1])
            .filter(|v| v.is_finite())
            .fold(0.5f32, f32::max);
        let canvas = filmstrip(
            &rows,
            &labels,
            "REST POSE, THEN SIDE VIEW FROM -X (FORWARD TO THE RIGHT), BLUE LEFT, RED RIGHT",
            FILM_CELL,
            (top + 0.2) / 0.8,
        );
        canvas.save_png(p)?;
        println!(
            "wrote filmstrip of the rest pose (front, side) and {} frames to {} (side view from \
             -X, forward +Z to the right; top: source skeleton{}; blue = left, red = right)",
            strip_at.len(),
            p.display(),
            if rows.len() > 1 {
                ", bottom: retargeted rig"
            } else {
                ""
            }
        );
    }
    Ok(())
}

/// The rig's stick figure: the driven joints only (the others, above the hips or beside them
/// like pole targets, keep their rest pose while the hips travel); blue and red from the humanoid sides (a joint takes the side of its
/// nearest mapped bone), so a rig facing -Z is coloured like any other.
fn rig_stick_skeleton(b: &RigBinding) -> StickSkeleton {
    let r = b.rig();
    let mut parents: Vec<i32> = r
        .parents()
        .iter()
        .map(|p| p.map_or(-1, |p| p as i32))
        .collect();
    parents[b.hips_joint()] = -1;
    let mut driven = vec![false; r.joint_count()];
    for &j in b.driven_joints() {
        driven[j] = true;
    }
    for (j, p) in parents.iter_mut().enumerate() {
        if let Some(k) = b.hangs_from(j) {
            *p = k as i32;
        }
        if !driven[j] {
            *p = -1;
        }
    }
    let map = b.humanoid_map();
    let colors = (0..r.joint_count())
        .map(|j| {
            let mut k = Some(j);
            for _ in 0..r.joint_count() {
                let Some(x) = k else { break };
                if let Some(bone) = map.bone_of(x) {
                    let n = bone.vrm_name();
                    return if n.starts_with("left") {
                        LEFT
                    } else if n.starts_with("right") {
                        RIGHT
                    } else {
                        MIDDLE
                    };
                }
                k = b.hangs_from(x).or(r.joints()[x].parent);
            }
            MIDDLE
        })
        .collect();
    StickSkeleton { parents, colors }
}

/// Filmstrip cell size (pixels).
const FILM_CELL: u32 = 170;

/// World positions with each frame's horizontal centroid (of the joints `of`, else all) moved
/// to the origin, so every cell shows its figure in the middle wherever the character has
/// walked to.
fn centred(frames: Vec<Vec<[f32; 3]>>, of: Option<&[usize]>) -> Vec<Vec<[f32; 3]>> {
    frames
        .into_iter()
        .map(|f| {
            let all: Vec<usize> = (0..f.len()).collect();
            let of = of.unwrap_or(&all);
            let n = of.len().max(1) as f32;
            let (sx, sz) = of
                .iter()
                .filter_map(|&j| f.get(j))
                .fold((0.0f32, 0.0f32), |(x, z), p| (x + p[0], z + p[2]));
            let (cx, cz) = (sx / n, sz / n);
            f.iter().map(|p| [p[0] - cx, p[1], p[2] - cz]).collect()
        })
        .collect()
}

fn print_binding(p: &Path, asset: &GltfAsset, g: &GltfRig, b: &RigBinding) {
    let r = b.rig();
    println!(
        "rig {}: skin {} {:?} of {}, {} joints ({} driven), root scale {:.3}",
        p.display(),
        g.skin,
        g.skin_name.as_deref().unwrap_or(""),
        asset.skin_count(),
        r.joint_count(),
        b.driven_joints().len(),
        b.root_scale()
    );
    for (bone, j, kind) in b.humanoid_map().iter() {
        let hangs = match b.hangs_from(j) {
            Some(k) => format!(", model space: hangs from {}", r.joints()[k].name),
            None => String::new(),
        };
        println!(
            "  {:<14} <- {:<28} ({kind}{hangs})",
            bone.vrm_name(),
            r.joints()[j].name
        );
    }
}

/// Arguments of `dfn mannequin`: the defaults write the bundled mannequin; the options make
/// variants for testing (other naming conventions, A-pose, extra bones, a Z-up centimetre
/// armature).
#[derive(clap::Args)]
pub struct MannequinArgs {
    /// Output file (.glb).
    #[arg(long)]
    out: PathBuf,
    /// Joint names: canonical, mixamo, unreal, rigify, daz or vrm.
    #[arg(long, default_value = "canonical")]
    names: String,
    /// Lower the arms by this many degrees (45 = an A-pose).
    #[arg(long, default_value_t = 0.0)]
    arm_down: f32,
    /// Extra (non-humanoid) joints in the lower spine.
    #[arg(long, default_value_t = 0)]
    extra_spine: usize,
    /// Add a twist joint to each forearm.
    #[arg(long)]
    twist: bool,
    /// Put the joints under a Z-up, centimetre "Armature" node.
    #[arg(long)]
    z_up_cm: bool,
    /// Add a root joint on the ground above the hips.
    #[arg(long)]
    root_joint: bool,
    /// Size relative to the default proportions.
    #[arg(long, default_value_t = 1.0)]
    scale: f32,
    /// Face -Z, the left side at -X (as VRM 0.x models are stored).
    #[arg(long)]
    facing_back: bool,
    /// Parent the feet to a ground root joint (IK targets) instead of the lower legs.
    #[arg(long)]
    ik_feet: bool,
    /// Add a two-joint prop (a staff) with its own skin, listed before the humanoid one.
    #[arg(long)]
    prop_skin: bool,
}

/// Run `dfn mannequin`.
pub fn mannequin(a: MannequinArgs) -> Result<(), String> {
    use dfn_io::rigs::{NameStyle, RigSpec};
    let names = match a.names.to_ascii_lowercase().as_str() {
        "canonical" => NameStyle::Canonical,
        "mixamo" => NameStyle::Mixamo,
        "unreal" => NameStyle::Unreal,
        "rigify" => NameStyle::Rigify,
        "daz" => NameStyle::Daz,
        "vrm" => NameStyle::Vrm,
        n => {
            return Err(format!(
                "unknown --names {n:?} (canonical, mixamo, unreal, rigify, daz, vrm)"
            ));
        }
    };
    if !(a.arm_down.is_finite() && (-90.0..=90.0).contains(&a.arm_down)) {
        return Err("--arm-down must be within -90..=90 degrees".into());
    }
    if a.extra_spine > 8 {
        return Err("--extra-spine must be at most 8".into());
    }
    let spec = RigSpec {
        names,
        height_scale: a.scale,
        arm_down_deg: a.arm_down,
        extra_spine: a.extra_spine,
        forearm_twist: a.twist,
        z_up_armature: a.z_up_cm,
        root_joint: a.root_joint,
        facing_back: a.facing_back,
        ik_feet: a.ik_feet,
        prop_skin: a.prop_skin,
        ..RigSpec::default()
    };
    let bytes = dfn_io::rigs::humanoid_rig_glb(&spec).map_err(|e| e.to_string())?;
    ensure_parent(&a.out)?;
    std::fs::write(&a.out, &bytes).map_err(|e| format!("{}: {e}", a.out.display()))?;
    println!(
        "wrote a procedural humanoid ({} bytes, box per bone) to {}",
        bytes.len(),
        a.out.display()
    );
    Ok(())
}
