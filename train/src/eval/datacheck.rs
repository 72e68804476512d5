//! `dfn data check`: a summary of the dataset per class, per skeleton family and per
//! performer (heights, ground, speeds, pose agreement between performers and families, the
//! source unit and rest pose), plus stick-figure filmstrips of the retargeted canonical
//! skeleton so the retarget can be looked at, and the summary as JSON and markdown.

use super::datastats::FrameFeat;
use super::metrics::quantile;
use crate::data::{Clip, Dataset, RATE_HZ, RestFit, facing};
use crate::plot::{FilmRow, StickSkeleton, View, filmstrip};
use glam::{Quat, Vec3, Vec4};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One class of the summary.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ClassRow {
    /// Class label.
    pub class: String,
    /// Families the class's clips come from.
    pub families: Vec<String>,
    /// Clips.
    pub clips: usize,
    /// Minutes (after trimming).
    pub minutes: f64,
    /// Frames (after trimming).
    pub frames: usize,
    /// Training frames.
    pub train_frames: usize,
    /// Held-out frames.
    pub held_out_frames: usize,
    /// Leading T-pose frames trimmed.
    pub trimmed: usize,
    /// Clips held out.
    pub held_out_clips: usize,
    /// Minutes per family (sorted by family).
    pub family_minutes: Vec<(String, f64)>,
}

impl ClassRow {
    /// Minutes of this class from `family` (0 when it has none).
    pub fn minutes_in(&self, family: &str) -> f64 {
        self.family_minutes
            .iter()
            .find(|(g, _)| g == family)
            .map_or(0.0, |x| x.1)
    }
}

/// One (performer, class) of a family: per-clip statistics, as (median, min, max) over clips.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PerformerRow {
    /// Performer (`subject` of the index).
    pub subject: String,
    /// Class.
    pub class: String,
    /// Clips.
    pub clips: usize,
    /// Minutes.
    pub minutes: f64,
    /// Mean hips height of a clip (m).
    pub hips: [f64; 3],
    /// Median height of the lowest foot joint of a clip (m).
    pub foot: [f64; 3],
    /// Fastest 1-second window of horizontal hips speed of a clip (m/s).
    pub best_speed: [f64; 3],
    /// The same in the source's own metres (divided by the clip's root scale over the unit:
    /// the performer's true speed when the root scale is the hip-height ratio).
    pub best_speed_source: [f64; 3],
}

/// Agreement of two mean poses (the mean local rotation of every joint, hips relative to the
/// facing frame, over all frames of the clips of a class).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PoseRow {
    /// Class.
    pub class: String,
    /// First side: `family/subject`, or `family` for all of its clips of the class.
    pub a: String,
    /// Second side.
    pub b: String,
    /// Mean over joints of the angle between the two mean rotations (degrees).
    pub mean_deg: f64,
    /// Largest such angle (degrees).
    pub max_deg: f64,
    /// The joint with the largest angle.
    pub worst: String,
}

/// Body-shape statistics of one family (metres, world frame, over all its frames), chosen to
/// expose retarget errors: on the shared canonical skeleton the families should agree.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FamilyRow {
    /// Family.
    pub family: String,
    /// Whether the family has a map file (families without one are listed, not loaded).
    pub mapped: bool,
    /// The map file's unit (metres per file unit).
    pub unit: f64,
    /// Median over clips of the source rest hip height in metres (file units times `unit`).
    pub source_hip_m: f64,
    /// Median over clips of the applied root scale (canonical metres per file unit).
    pub root_scale: f64,
    /// Median over clips of the ground shift applied (m).
    pub ground_shift: f64,
    /// Rest pose of the map (`Zero`, `Motion`) and, for `Motion`, one line per calibration
    /// group (clips, frames, how each joint was fitted).
    pub rest: Vec<String>,
    /// Per performer and class.
    pub performers: Vec<PerformerRow>,
    /// Pose agreement between this family's performers (same class), and between this family
    /// and each family before it (same class).
    pub poses: Vec<PoseRow>,
    /// Clips.
    pub clips: usize,
    /// Minutes.
    pub minutes: f64,
    /// Median hips height.
    pub hips_median: f64,
    /// Median head-end height above the hips.
    pub head_above_hips: f64,
    /// Median height of the up-leg (hip) joints relative to the hips joint (the canonical rest
    /// offset is about -0.10: the thighs hang below the pelvis).
    pub upleg_rel_hips: f64,
    /// Median tilt (degrees) of the hips' local +Y axis from world up (an upright pelvis is
    /// near 0).
    pub pelvis_tilt_deg: f64,
    /// 5th percentile of the lowest foot joint's height (where the feet rest).
    pub lowest_foot_p5: f64,
    /// Median of the lowest foot joint's height.
    pub lowest_foot_p50: f64,
    /// Median shoulder (upper-arm joint) height above the hips.
    pub shoulders_above_hips: f64,
    /// Fraction of frames upright: head above the hips above both ankles.
    pub upright: f64,
    /// Fraction of frames whose left hip is on the facing frame's left (+X).
    pub left_is_left: f64,
    /// Median over clips of the largest joint speed (m/s) from frame 0 to frame 1.
    pub start_speed_median: f64,
    /// 99th percentile of the per-frame largest joint speed (m/s) over the other frames.
    pub speed_p99: f64,
}

/// Per-class rows (sorted by class) and per-family rows.
pub fn summarize(ds: &Dataset) -> (Vec<ClassRow>, Vec<FamilyRow>) {
    let mut classes: BTreeMap<String, ClassRow> = BTreeMap::new();
    for c in &ds.clips {
        let r = classes.entry(c.class.clone()).or_insert_with(|| ClassRow {
            class: c.class.clone(),
            ..Default::default()
        });
        if !r.families.contains(&c.family) {
            r.families.push(c.family.clone());
        }
        r.clips += 1;
        r.frames += c.frames();
        if c.held_out {
            r.held_out_frames += c.frames();
            r.held_out_clips += 1;
        } else {
            r.train_frames += c.frames();
        }
        r.trimmed += c.trimmed;
    }
    for r in classes.values_mut() {
        r.minutes = r.frames as f64 / RATE_HZ / 60.0;
        r.families.sort();
        r.family_minutes = r
            .families
            .iter()
            .map(|f| {
                let n: usize = ds
                    .clips
                    .iter()
                    .filter(|c| &c.family == f && c.class == r.class)
                    .map(|c| c.frames())
                    .sum();
                (f.clone(), n as f64 / RATE_HZ / 60.0)
            })
            .collect();
    }
    let fams = families_of(ds);
    let mut families: Vec<FamilyRow> = fams.iter().map(|f| family_row(ds, f)).collect();
    for (i, f) in fams.iter().enumerate() {
        families[i].poses.extend(fams[..i].iter().flat_map(|g| {
            let (ga, fb) = (ds.clips.iter(), ds.clips.iter());
            shared_classes(ga.filter(|c| &c.family == g), fb.filter(|c| &c.family == f))
                .into_iter()
                .map(|cl| pose_row(ds, &cl, (g, None), (f, None)))
        }));
    }
    for u in &ds.unmapped {
        families.push(FamilyRow {
            family: u.clone(),
            ..Default::default()
        });
    }
    (classes.into_values().collect(), families)
}

/// The families with clips, sorted.
fn families_of(ds: &Dataset) -> Vec<String> {
    let mut fams: Vec<String> = ds.clips.iter().map(|c| c.family.clone()).collect();
    fams.sort();
    fams.dedup();
    fams
}

/// Performers of a family, sorted by frames (most first), then name.
fn performers_of(ds: &Dataset, family: &str) -> Vec<String> {
    let mut n: BTreeMap<&str, usize> = BTreeMap::new();
    for c in ds.clips.iter().filter(|c| c.family == family) {
        *n.entry(&c.subject).or_default() += c.frames();
    }
    let mut v: Vec<(&str, usize)> = n.into_iter().collect();
    v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
    v.into_iter().map(|(s, _)| s.to_string()).collect()
}

/// The classes of `clips`, sorted, each once.
fn classes_of<'a>(clips: impl Iterator<Item = &'a Clip>) -> Vec<String> {
    let mut v: Vec<String> = clips.map(|c| c.class.clone()).collect();
    v.sort();
    v.dedup();
    v
}

/// The classes of `clips` that `other` has too (two families, or two performers), sorted.
fn shared_classes<'a>(
    clips: impl Iterator<Item = &'a Clip>,
    other: impl Iterator<Item = &'a Clip>,
) -> Vec<String> {
    let cb = classes_of(other);
    classes_of(clips)
        .into_iter()
        .filter(|c| cb.contains(c))
        .collect()
}

/// Median, min and max.
fn spread3(v: &[f64]) -> [f64; 3] {
    [quantile(v, 0.5), quantile(v, 0.0), quantile(v, 1.0)]
}

/// Fastest 1-second window of horizontal hips speed (m/s); the whole clip when shorter.
pub fn best_speed(c: &Clip) -> f64 {
    let n = c.frames();
    let w = (RATE_HZ.round() as usize).min(n.saturating_sub(1)).max(1);
    let h = |f: usize| Vec3::new(c.hips[f][0], 0.0, c.hips[f][2]);
    (0..n.saturating_sub(w))
        .map(|f| ((h(f + w) - h(f)).length() as f64) * RATE_HZ / w as f64)
        .fold(0.0, f64::max)
}

/// Median height of the lowest foot joint (feet and toes) of a clip (m).
pub fn foot_height(ds: &Dataset, c: &Clip) -> f64 {
    foot_median(ds, c)
}

/// Mean local rotation per joint over `clips` (hips relative to the facing frame).
pub fn mean_pose<'a>(j: usize, clips: impl Iterator<Item = &'a Clip>) -> Vec<Quat> {
    let mut acc = vec![Vec4::ZERO; j];
    let mut first: Vec<Option<Quat>> = vec![None; j];
    for c in clips {
        for f in 0..c.frames() {
            for k in 0..j {
                let q = Quat::from_array(c.quats[f * j + k]);
                let r = *first[k].get_or_insert(q);
                acc[k] += Vec4::from(if q.dot(r) < 0.0 { -q } else { q });
            }
        }
    }
    acc.into_iter()
        .map(|a| Quat::from_vec4(a).normalize())
        .collect()
}

/// Compare the mean poses of class `class` of `(family, performer)` a and b (`None`: all
/// performers). The HeadEnd leaf (an End Site: its rotation moves nothing) is left out.
pub fn pose_row(
    ds: &Dataset,
    class: &str,
    a: (&str, Option<&str>),
    b: (&str, Option<&str>),
) -> PoseRow {
    let s = &ds.skeleton;
    let j = s.len();
    let mean = |(f, p): (&str, Option<&str>)| {
        mean_pose(
            j,
            ds.clips
                .iter()
                .filter(|c| c.family == f && c.class == class && p.is_none_or(|p| c.subject == p)),
        )
    };
    let (ma, mb) = (mean(a), mean(b));
    let label = |(f, p): (&str, Option<&str>)| match p {
        Some(p) => format!("{f}/{p}"),
        None => f.to_string(),
    };
    let mut row = PoseRow {
        class: class.to_string(),
        a: label(a),
        b: label(b),
        ..Default::default()
    };
    let mut n = 0;
    for k in (0..j).filter(|&k| s.names[k] != "HeadEnd") {
        let d = ma[k].angle_between(mb[k]).to_degrees() as f64;
        row.mean_deg += d;
        n += 1;
        if d > row.max_deg {
            row.max_deg = d;
            row.worst = s.names[k].clone();
        }
    }
    row.mean_deg /= n.max(1) as f64;
    row
}

fn performer_rows(ds: &Dataset, family: &str) -> Vec<PerformerRow> {
    let mut out = Vec::new();
    for p in performers_of(ds, family) {
        let mut classes: Vec<&str> = ds
            .clips
            .iter()
            .filter(|c| c.family == family && c.subject == p)
            .map(|c| c.class.as_str())
            .collect();
        classes.sort();
        classes.dedup();
        for cl in classes {
            let clips: Vec<&Clip> = ds
                .clips
                .iter()
                .filter(|c| c.family == family && c.subject == p && c.class == cl)
                .collect();
            let hips: Vec<f64> = clips
                .iter()
                .map(|c| c.hips.iter().map(|h| h[1] as f64).sum::<f64>() / c.frames() as f64)
                .collect();
            let foot: Vec<f64> = clips.iter().map(|c| foot_median(ds, c)).collect();
            let speed: Vec<f64> = clips.iter().map(|c| best_speed(c)).collect();
            let unit = ds
                .maps
                .get(family)
                .map(|m| m.unit as f64)
                .unwrap_or(f64::NAN);
            let speed_src: Vec<f64> = clips
                .iter()
                .map(|c| best_speed(c) * unit / c.root_scale as f64)
                .collect();
            out.push(PerformerRow {
                subject: p.clone(),
                class: cl.to_string(),
                clips: clips.len(),
                minutes: clips.iter().map(|c| c.frames()).sum::<usize>() as f64 / RATE_HZ / 60.0,
                hips: spread3(&hips),
                foot: spread3(&foot),
                best_speed: spread3(&speed),
                best_speed_source: spread3(&speed_src),
            });
        }
    }
    out
}

fn rest_lines(ds: &Dataset, family: &str) -> Vec<String> {
    let Some(m) = ds.maps.get(family) else {
        return vec![];
    };
    let mut v = vec![format!("{:?}", m.rest)];
    for g in ds.rests.iter().filter(|g| g.family == family) {
        let (first, clips, mr) = (&g.first_clip, g.clips, &g.rest);
        let fits: Vec<String> = ds
            .skeleton
            .names
            .iter()
            .zip(&mr.fits)
            .filter_map(|(n, fit)| match fit {
                RestFit::Unmapped => None,
                RestFit::Directions(k) => Some(format!("{n}:LSQ{k}")),
                RestFit::Twist(t) => Some(format!("{n}:twist{t:+.0}")),
                RestFit::MeanLocal => Some(format!("{n}:mean")),
            })
            .collect();
        v.push(format!(
            "group of {clips} clips (first {first}), {} frames: {}",
            mr.frames,
            fits.join(" ")
        ));
    }
    v
}

fn family_row(ds: &Dataset, family: &str) -> FamilyRow {
    let s = &ds.skeleton;
    let j = s.len();
    let idx = |n: &str| s.joint_index(n).unwrap_or(0);
    let (hips, head) = (0usize, idx("HeadEnd"));
    let feet = [
        idx("LeftFoot"),
        idx("RightFoot"),
        idx("LeftToeBase"),
        idx("RightToeBase"),
    ];
    let (lul, rul) = (idx("LeftUpLeg"), idx("RightUpLeg"));
    let (la, ra) = (idx("LeftArm"), idx("RightArm"));
    let clips: Vec<&Clip> = ds.clips.iter().filter(|c| c.family == family).collect();
    let mut ff = FrameFeat::new(facing(), j);
    let mut v: [Vec<f64>; 7] = Default::default();
    let (mut starts, mut speeds) = (Vec::new(), Vec::new());
    let (mut up, mut left, mut n) = (0usize, 0usize, 0usize);
    let mut frames = 0usize;
    for c in &clips {
        frames += c.frames();
        for f in 0..c.frames() {
            let w = &c.world[f * j..(f + 1) * j];
            let y = |k: usize| w[k][1] as f64;
            v[0].push(y(hips));
            v[1].push(y(head) - y(hips));
            v[2].push(0.5 * (y(lul) + y(rul)) - y(hips));
            let q = Quat::from_array(c.rotations[f * j]);
            v[3].push((q * Vec3::Y).angle_between(Vec3::Y).to_degrees() as f64);
            v[4].push(feet.iter().map(|&k| y(k)).fold(f64::INFINITY, f64::min));
            v[5].push(0.5 * (y(la) + y(ra)) - y(hips));
            let ankles = y(feet[0]).max(y(feet[1]));
            up += (y(head) > y(hips) && y(hips) > ankles) as usize;
            let (_, rel) = ff.rel(w);
            left += (rel[3 * lul] > 0.0) as usize;
            n += 1;
            if f > 0 {
                let p = &c.world[(f - 1) * j..f * j];
                let sp = super::metrics::max_joint_speed(p, w, RATE_HZ);
                if f == 1 {
                    starts.push(sp);
                } else {
                    speeds.push(sp);
                }
            }
        }
    }
    let n = n.max(1) as f64;
    // Through the shortest decimal form: 0.01, not 0.009999999776.
    let unit = ds
        .maps
        .get(family)
        .and_then(|m| m.unit.to_string().parse::<f64>().ok())
        .unwrap_or(f64::NAN);
    let per_clip = |f: &dyn Fn(&Clip) -> f64| -> f64 {
        quantile(&clips.iter().map(|c| f(c)).collect::<Vec<f64>>(), 0.5)
    };
    let perf = performers_of(ds, family);
    let mut poses = Vec::new();
    for (i, a) in perf.iter().enumerate() {
        for b in &perf[i + 1..] {
            let (ca, cb) = (clips.iter().copied(), clips.iter().copied());
            for cl in shared_classes(
                ca.filter(|c| &c.subject == a),
                cb.filter(|c| &c.subject == b),
            ) {
                poses.push(pose_row(ds, &cl, (family, Some(a)), (family, Some(b))));
            }
        }
    }
    FamilyRow {
        family: family.to_string(),
        mapped: true,
        unit,
        source_hip_m: per_clip(&|c| c.source_hip_height as f64 * unit),
        root_scale: per_clip(&|c| c.root_scale as f64),
        ground_shift: per_clip(&|c| c.ground_shift as f64),
        rest: rest_lines(ds, family),
        performers: performer_rows(ds, family),
        poses,
        clips: clips.len(),
        minutes: frames as f64 / RATE_HZ / 60.0,
        hips_median: quantile(&v[0], 0.5),
        head_above_hips: quantile(&v[1], 0.5),
        upleg_rel_hips: quantile(&v[2], 0.5),
        pelvis_tilt_deg: quantile(&v[3], 0.5),
        lowest_foot_p5: quantile(&v[4], 0.05),
        lowest_foot_p50: quantile(&v[4], 0.5),
        shoulders_above_hips: quantile(&v[5], 0.5),
        upright: up as f64 / n,
        left_is_left: left as f64 / n,
        start_speed_median: quantile(&starts, 0.5),
        speed_p99: quantile(&speeds, 0.99),
    }
}

/// Warnings about likely retarget or trimming problems in the family rows.
pub fn warnings(families: &[FamilyRow]) -> Vec<String> {
    let mut w = Vec::new();
    for f in families.iter().filter(|f| !f.mapped) {
        w.push(format!(
            "{}: the data directory has this family but assets/joint_maps has no {}.ron: not \
             loaded (add a map file, docs/training.md)",
            f.family, f.family
        ));
    }
    let families: Vec<&FamilyRow> = families.iter().filter(|f| f.mapped).collect();
    for f in &families {
        if !(0.6..=1.3).contains(&f.source_hip_m) {
            w.push(format!(
                "{}: the source rest hip height is {:.2} m at the map's unit {} m (expected \
                 0.6-1.3 m for an adult): is the unit right?",
                f.family, f.source_hip_m, f.unit
            ));
        }
        if f.upleg_rel_hips > -0.03 {
            w.push(format!(
                "{}: the up-leg (hip) joints sit {:+.3} m relative to the hips joint (expected about \
                 -0.10: thighs below the pelvis); the pelvis is tilted {:.0} deg from upright, so the \
                 legs are displaced upwards",
                f.family, f.upleg_rel_hips, f.pelvis_tilt_deg
            ));
        } else if f.pelvis_tilt_deg > 45.0 {
            w.push(format!(
                "{}: the pelvis (hips joint) is tilted {:.0} deg from upright",
                f.family, f.pelvis_tilt_deg
            ));
        }
        if f.lowest_foot_p5 > 0.08 || f.lowest_foot_p50 > 0.12 {
            w.push(format!(
                "{}: the feet float: the lowest foot joint's height has median {:.3} m and 5th \
                 percentile {:.3} m (expected a few cm)",
                f.family, f.lowest_foot_p50, f.lowest_foot_p5
            ));
        }
        if f.upright < 0.95 {
            w.push(format!(
                "{}: only {:.1}% of frames are upright (head > hips > ankles)",
                f.family,
                100.0 * f.upright
            ));
        }
        if f.left_is_left < 0.95 {
            w.push(format!(
                "{}: the left hip is on the facing frame's left in only {:.1}% of frames",
                f.family,
                100.0 * f.left_is_left
            ));
        }
        if f.start_speed_median > 1.5 * f.speed_p99 {
            w.push(format!(
                "{}: clips start with a pop: median largest joint speed from frame 0 to 1 is {:.1} \
                 m/s, vs a 99th percentile of {:.1} m/s elsewhere (an untrimmed calibration frame?)",
                f.family, f.start_speed_median, f.speed_p99
            ));
        }
    }
    let reference = families.iter().position(|f| f.family == "cmu").unwrap_or(0);
    for (i, b) in families.iter().enumerate() {
        if i == reference {
            continue;
        }
        let a = families[reference];
        for (name, x, y) in [
            ("head above hips", a.head_above_hips, b.head_above_hips),
            (
                "shoulders above hips",
                a.shoulders_above_hips,
                b.shoulders_above_hips,
            ),
        ] {
            if (x - y).abs() > 0.05 {
                w.push(format!(
                    "families differ in {name}: {} {x:.3} m vs {} {y:.3} m",
                    a.family, b.family
                ));
            }
        }
    }
    w
}

/// The summary as a text table, followed by warnings.
pub fn table(classes: &[ClassRow], families: &[FamilyRow]) -> String {
    let mut s = format!(
        "{:<8} {:<16} {:>5} {:>8} {:>8} {:>8} {:>11} {:>8}\n",
        "class", "families", "clips", "minutes", "frames", "train", "held-out", "trimmed"
    );
    let mut tot = ClassRow::default();
    for r in classes {
        s.push_str(&format!(
            "{:<8} {:<16} {:>5} {:>8.2} {:>8} {:>8} {:>11} {:>8}\n",
            r.class,
            r.families.join("+"),
            r.clips,
            r.minutes,
            r.frames,
            r.train_frames,
            format!("{} ({})", r.held_out_frames, r.held_out_clips),
            r.trimmed
        ));
        tot.clips += r.clips;
        tot.minutes += r.minutes;
        tot.frames += r.frames;
        tot.train_frames += r.train_frames;
        tot.held_out_frames += r.held_out_frames;
        tot.held_out_clips += r.held_out_clips;
        tot.trimmed += r.trimmed;
    }
    s.push_str(&format!(
        "{:<8} {:<16} {:>5} {:>8.2} {:>8} {:>8} {:>11} {:>8}\n",
        "total",
        "",
        tot.clips,
        tot.minutes,
        tot.frames,
        tot.train_frames,
        format!("{} ({})", tot.held_out_frames, tot.held_out_clips),
        tot.trimmed
    ));
    s.push_str(
        "held-out: frames (clips); trimmed: leading calibration T-pose frames removed (30 Hz)\n\n",
    );
    s.push_str(&minutes_table(classes));
    s.push('\n');
    s.push_str(&format!(
        "{:<8} {:>5} {:>7} {:>6} {:>9} {:>10} {:>7} {:>10} {:>10} {:>8} {:>8} {:>8} {:>11}\n",
        "family",
        "clips",
        "minutes",
        "hips",
        "head-hips",
        "upleg-hips",
        "pelvis",
        "foot p5/50",
        "shldr-hips",
        "upright",
        "left=+X",
        "start v",
        "v p99"
    ));
    for f in families.iter().filter(|f| f.mapped) {
        s.push_str(&format!(
            "{:<8} {:>5} {:>7.2} {:>6.3} {:>9.3} {:>10.3} {:>6.0}d {:>10} {:>10.3} {:>7.1}% {:>7.1}% {:>8.1} {:>11.1}\n",
            f.family,
            f.clips,
            f.minutes,
            f.hips_median,
            f.head_above_hips,
            f.upleg_rel_hips,
            f.pelvis_tilt_deg,
            format!("{:.3}/{:.3}", f.lowest_foot_p5, f.lowest_foot_p50),
            f.shoulders_above_hips,
            100.0 * f.upright,
            100.0 * f.left_is_left,
            f.start_speed_median,
            f.speed_p99
        ));
    }
    s.push_str(
        "metres, world frame, medians unless noted: hips = hips height; head-hips, upleg-hips, \
         shldr-hips = height of the head end, the\nup-leg joints, the upper-arm joints above the \
         hips; pelvis = tilt of the hips' local +Y from up; foot p5/50 = lowest foot\njoint \
         height; upright = head > hips > ankles; left=+X = left hip on the facing frame's left; \
         start v = largest joint\nspeed frame 0 -> 1 (m/s); v p99 = 99th pct of the per-frame \
         largest joint speed elsewhere\n",
    );
    s.push('\n');
    s.push_str(&source_table(families));
    s.push('\n');
    s.push_str(&performer_table(families));
    s.push('\n');
    s.push_str(&pose_table(families));
    let w = warnings(families);
    if !w.is_empty() {
        s.push('\n');
        for l in w {
            s.push_str(&format!("WARNING {l}\n"));
        }
    }
    s
}

/// Minutes per class (rows) and family (columns), with totals.
pub fn minutes_table(classes: &[ClassRow]) -> String {
    let mut fams: Vec<&str> = classes
        .iter()
        .flat_map(|c| c.family_minutes.iter().map(|(f, _)| f.as_str()))
        .collect();
    fams.sort();
    fams.dedup();
    let mut s = format!("{:<8}", "minutes");
    for f in &fams {
        s.push_str(&format!(" {f:>8}"));
    }
    s.push_str(&format!(" {:>8}\n", "total"));
    let mut tot = vec![0.0; fams.len() + 1];
    for c in classes {
        s.push_str(&format!("{:<8}", c.class));
        for (i, f) in fams.iter().enumerate() {
            let m = c.minutes_in(f);
            tot[i] += m;
            s.push_str(&format!(" {m:>8.2}"));
        }
        tot[fams.len()] += c.minutes;
        s.push_str(&format!(" {:>8.2}\n", c.minutes));
    }
    s.push_str(&format!("{:<8}", "total"));
    for t in tot {
        s.push_str(&format!(" {t:>8.2}"));
    }
    s.push('\n');
    s
}

/// Per family: the map's unit, the source hip height it implies, the root scale and ground
/// shift applied, the rest pose.
pub fn source_table(families: &[FamilyRow]) -> String {
    let mut s = format!(
        "{:<8} {:>9} {:>11} {:>10} {:>12}  rest\n",
        "family", "unit (m)", "src hips m", "root scale", "ground shift"
    );
    for f in families.iter().filter(|f| f.mapped) {
        s.push_str(&format!(
            "{:<8} {:>9} {:>11.3} {:>10.5} {:>12.3}  {}\n",
            f.family,
            f.unit,
            f.source_hip_m,
            f.root_scale,
            f.ground_shift,
            f.rest.first().map(String::as_str).unwrap_or("")
        ));
        for l in f.rest.iter().skip(1) {
            s.push_str(&format!("         {l}\n"));
        }
    }
    s.push_str(
        "src hips m = source rest hip height x unit; root scale = canonical metres per file unit \
         (hip-height ratio); ground shift = vertical shift of the hips (medians over clips)\n",
    );
    s
}

/// Per family, performer and class: clip statistics as median [min, max] over clips.
pub fn performer_table(families: &[FamilyRow]) -> String {
    let mut s = format!(
        "{:<8} {:<10} {:<8} {:>5} {:>7}  {:<19}  {:<19}  {:<19}  {:<19}\n",
        "family",
        "performer",
        "class",
        "clips",
        "minutes",
        "hips m",
        "lowest foot m",
        "best 1 s m/s",
        "best 1 s source m/s"
    );
    let r3 = |v: [f64; 3]| format!("{:.2} [{:.2}-{:.2}]", v[0], v[1], v[2]);
    let r3f = |v: [f64; 3]| format!("{:.3} [{:.3}-{:.3}]", v[0], v[1], v[2]);
    for f in families.iter().filter(|f| f.mapped) {
        for p in &f.performers {
            s.push_str(&format!(
                "{:<8} {:<10} {:<8} {:>5} {:>7.2}  {:<19}  {:<19}  {:<19}  {:<19}\n",
                f.family,
                p.subject,
                p.class,
                p.clips,
                p.minutes,
                r3(p.hips),
                r3f(p.foot),
                r3(p.best_speed),
                r3(p.best_speed_source)
            ));
        }
    }
    s.push_str(
        "hips = mean hips height of a clip; lowest foot = median height of the lowest foot joint; \
         best 1 s = fastest 1-second window of horizontal hips speed\n(source: in the performer's \
         own metres, before the hip-height root scale); median [min-max] over clips\n",
    );
    s
}

/// Pose agreement rows of every family.
pub fn pose_table(families: &[FamilyRow]) -> String {
    let mut s = format!(
        "{:<8} {:<20} {:<20} {:>9} {:>8}  worst joint\n",
        "class", "mean pose a", "mean pose b", "mean deg", "max deg"
    );
    for f in families {
        for p in &f.poses {
            s.push_str(&format!(
                "{:<8} {:<20} {:<20} {:>9.1} {:>8.1}  {}\n",
                p.class, p.a, p.b, p.mean_deg, p.max_deg, p.worst
            ));
        }
    }
    s.push_str(
        "angle between the mean local rotations (hips: facing-relative) of two sets of clips of a \
         class, mean and max over joints\n",
    );
    s
}

/// Root-relative facing-frame positions of frame `f` of `clip`.
fn rel_frame(clip: &Clip, f: usize, j: usize) -> Vec<[f32; 3]> {
    let fd = 3 * j + 4;
    clip.features[f * fd..f * fd + 3 * j]
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect()
}

/// `n` frame indices one second apart from the start of `clip` (clamped to its length).
fn second_frames(clip: &Clip, n: usize) -> Vec<usize> {
    (0..n)
        .map(|k| ((k as f64 * RATE_HZ).round() as usize).min(clip.frames() - 1))
        .collect()
}

/// Median height of the lowest foot joint of a clip.
fn foot_median(ds: &Dataset, c: &Clip) -> f64 {
    let j = ds.skeleton.len();
    let feet: Vec<usize> = ["LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase"]
        .iter()
        .filter_map(|n| ds.skeleton.joint_index(n))
        .collect();
    let v: Vec<f64> = (0..c.frames())
        .map(|f| {
            feet.iter()
                .map(|&k| c.world[f * j + k][1] as f64)
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    quantile(&v, 0.5)
}

/// The clip shown for a family (and performer): among its walk clips of at least 3 s the one
/// whose feet are lowest (flat ground rather than uneven terrain), else its longest clip.
fn pick_clip<'a>(ds: &'a Dataset, family: &str, performer: Option<&str>) -> Option<&'a Clip> {
    let three = (3.0 * RATE_HZ) as usize;
    let mine = |c: &&Clip| c.family == family && performer.is_none_or(|p| c.subject == p);
    ds.clips
        .iter()
        .filter(mine)
        .filter(|c| c.class == "walk" && c.frames() >= three)
        .min_by(|a, b| foot_median(ds, a).total_cmp(&foot_median(ds, b)))
        .or_else(|| ds.clips.iter().filter(mine).max_by_key(|c| c.frames()))
}

/// `n` frames evenly spaced, at most 1 s apart, from the start of `clip`; and the spacing (s).
fn spaced_frames(clip: &Clip, n: usize) -> (Vec<usize>, f64) {
    let last = clip.frames() - 1;
    let step = (RATE_HZ.round() as usize).min(last / (n - 1).max(1)).max(1);
    (
        (0..n).map(|k| (k * step).min(last)).collect(),
        step as f64 / RATE_HZ,
    )
}

/// The performers shown per family: the two with the most frames.
fn shown_performers(ds: &Dataset, family: &str) -> Vec<String> {
    performers_of(ds, family).into_iter().take(2).collect()
}

/// Render into `out_dir`: `data-check.png` (per family, one clip of each of its two largest
/// performers, 6 frames 1 s apart, front and side view), `data-check-classes-<family>.png`
/// (per family, the first clip of every class and shown performer, front view), and the
/// summary as `data-check.json` ([`summarize`]'s rows) and `data-check.md`. Returns the files
/// written.
pub fn render(ds: &Dataset, out_dir: &Path) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    let s = &ds.skeleton;
    let j = s.len();
    let sk = StickSkeleton::from_names(&s.names, &s.parents);
    let fams = families_of(ds);
    let mut rows = Vec::new();
    for fam in &fams {
        for p in shown_performers(ds, fam) {
            let Some(c) = pick_clip(ds, fam, Some(&p)) else {
                continue;
            };
            let (at, step) = spaced_frames(c, 6);
            let frames: Vec<Vec<[f32; 3]>> = at.into_iter().map(|f| rel_frame(c, f, j)).collect();
            for view in [View::Front, View::Side] {
                rows.push(FilmRow {
                    label: format!("{} {} {} DT={:.1}S", fam, c.class, c.name, step),
                    skeleton: &sk,
                    views: vec![view],
                    frames: frames.clone(),
                });
            }
        }
    }
    let labels: Vec<String> = (0..6).map(|k| format!("FRAME {k}")).collect();
    let mut written = Vec::new();
    let c = filmstrip(
        &rows,
        &labels,
        "CANONICAL SKELETON PER FAMILY AND PERFORMER (BLUE LEFT, RED RIGHT)",
        170,
        2.2,
    );
    let p = out_dir.join("data-check.png");
    c.save_png(&p)?;
    written.push(p);
    // Every family x class x shown performer.
    let labels: Vec<String> = (0..6).map(|k| format!("T={k}S")).collect();
    for fam in &fams {
        let mut classes: Vec<&str> = ds
            .clips
            .iter()
            .filter(|c| &c.family == fam)
            .map(|c| c.class.as_str())
            .collect();
        classes.sort();
        classes.dedup();
        let mut rows = Vec::new();
        for cl in classes {
            for p in shown_performers(ds, fam) {
                let Some(c) = ds
                    .clips
                    .iter()
                    .find(|c| &c.family == fam && c.class == cl && c.subject == p)
                else {
                    continue;
                };
                rows.push(FilmRow {
                    label: format!("{fam} {cl} {}", c.name),
                    skeleton: &sk,
                    views: vec![View::Front],
                    frames: second_frames(c, 6)
                        .into_iter()
                        .map(|f| rel_frame(c, f, j))
                        .collect(),
                });
            }
        }
        let c = filmstrip(
            &rows,
            &labels,
            &format!(
                "{}: FIRST CLIP OF EVERY CLASS AND PERFORMER, FRONT",
                fam.to_uppercase()
            ),
            120,
            2.4,
        );
        let p = out_dir.join(format!("data-check-classes-{fam}.png"));
        c.save_png(&p)?;
        written.push(p);
    }
    // The summary as JSON and markdown.
    let (classes, families) = summarize(ds);
    let json = serde_json::json!({ "classes": classes, "families": families, "warnings": warnings(&families) });
    let p = out_dir.join("data-check.json");
    let text = serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?;
    std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))?;
    written.push(p);
    let p = out_dir.join("data-check.md");
    std::fs::write(&p, markdown(&classes, &families))
        .map_err(|e| format!("{}: {e}", p.display()))?;
    written.push(p);
    Ok(written)
}

/// The summary as markdown: minutes per class and family as a table, then the text report.
pub fn markdown(classes: &[ClassRow], families: &[FamilyRow]) -> String {
    let mut fams: Vec<&str> = classes
        .iter()
        .flat_map(|c| c.family_minutes.iter().map(|(f, _)| f.as_str()))
        .collect();
    fams.sort();
    fams.dedup();
    let mut s = String::from("# Data check\n\n## Minutes per class and family\n\n| class |");
    for f in &fams {
        s.push_str(&format!(" {f} |"));
    }
    s.push_str(" total | clips | held-out clips |\n|---|");
    s.push_str(&"---:|".repeat(fams.len() + 3));
    s.push('\n');
    let mut tot = vec![0.0; fams.len() + 1];
    let (mut clips, mut held) = (0, 0);
    for c in classes {
        s.push_str(&format!("| {} |", c.class));
        for (i, f) in fams.iter().enumerate() {
            let m = c.minutes_in(f);
            tot[i] += m;
            s.push_str(&format!(" {m:.2} |"));
        }
        tot[fams.len()] += c.minutes;
        clips += c.clips;
        held += c.held_out_clips;
        s.push_str(&format!(
            " {:.2} | {} | {} |\n",
            c.minutes, c.clips, c.held_out_clips
        ));
    }
    s.push_str("| **total** |");
    for t in tot {
        s.push_str(&format!(" **{t:.2}** |"));
    }
    s.push_str(&format!(
        " **{clips}** | **{held}** |\n\n## Report\n\n```text\n"
    ));
    s.push_str(&table(classes, families));
    s.push_str("```\n");
    s
}
