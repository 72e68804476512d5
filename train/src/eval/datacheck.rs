//! `dfn data check`: a summary of the dataset per class and per skeleton family, plus stick-
//! figure filmstrips of the retargeted canonical skeleton so the retarget can be looked at.

use super::datastats::FrameFeat;
use super::metrics::quantile;
use crate::data::{Clip, Dataset, RATE_HZ, facing};
use crate::plot::{Canvas, FilmRow, StickSkeleton, View, filmstrip};
use glam::{Quat, Vec3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One class of the summary.
#[derive(Clone, Debug, Default, PartialEq)]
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
}

/// Body-shape statistics of one family (metres, world frame, over all its frames), chosen to
/// expose retarget errors: on the shared canonical skeleton both families should agree.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FamilyRow {
    /// Family.
    pub family: String,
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
    }
    let mut fams: Vec<String> = ds.clips.iter().map(|c| c.family.clone()).collect();
    fams.sort();
    fams.dedup();
    let families = fams.iter().map(|f| family_row(ds, f)).collect();
    (classes.into_values().collect(), families)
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
    FamilyRow {
        family: family.to_string(),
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
    for f in families {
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
    if let [a, b] = families {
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
    for f in families {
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
    let w = warnings(families);
    if !w.is_empty() {
        s.push('\n');
        for l in w {
            s.push_str(&format!("WARNING {l}\n"));
        }
    }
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

/// The clip shown for a family: among its walk clips of at least 3 s the one whose feet are
/// lowest (flat ground rather than uneven terrain), else its longest clip.
fn pick_clip<'a>(ds: &'a Dataset, family: &str) -> Option<&'a Clip> {
    let three = (3.0 * RATE_HZ) as usize;
    ds.clips
        .iter()
        .filter(|c| c.family == family && c.class == "walk" && c.frames() >= three)
        .min_by(|a, b| foot_median(ds, a).total_cmp(&foot_median(ds, b)))
        .or_else(|| {
            ds.clips
                .iter()
                .filter(|c| c.family == family)
                .max_by_key(|c| c.frames())
        })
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

/// Render `data-check.png` (one clip per family, 6 frames 1 s apart, front and side view) and
/// `data-check-classes.png` (the first clip of every family and class, front view) into
/// `out_dir`. Returns the files written.
pub fn render(ds: &Dataset, out_dir: &Path) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    let s = &ds.skeleton;
    let j = s.len();
    let sk = StickSkeleton::from_names(&s.names, &s.parents);
    let mut fams: Vec<String> = ds.clips.iter().map(|c| c.family.clone()).collect();
    fams.sort();
    fams.dedup();
    let mut rows = Vec::new();
    for fam in &fams {
        let Some(c) = pick_clip(ds, fam) else {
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
    let save = |c: Canvas, name: &str| -> Result<PathBuf, String> {
        let p = out_dir.join(name);
        c.save_png(&p)?;
        Ok(p)
    };
    let labels: Vec<String> = (0..6).map(|k| format!("FRAME {k}")).collect();
    let title = "CANONICAL SKELETON PER FAMILY (BLUE LEFT, RED RIGHT)";
    let mut written = vec![save(
        filmstrip(&rows, &labels, title, 170, 2.2),
        "data-check.png",
    )?];
    // Every family x class.
    let mut rows = Vec::new();
    for fam in &fams {
        let mut classes: Vec<&str> = ds
            .clips
            .iter()
            .filter(|c| &c.family == fam)
            .map(|c| c.class.as_str())
            .collect();
        classes.sort();
        classes.dedup();
        for cl in classes {
            let Some(c) = ds.clips.iter().find(|c| &c.family == fam && c.class == cl) else {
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
    let labels: Vec<String> = (0..6).map(|k| format!("T={k}S")).collect();
    let title = "FIRST CLIP OF EVERY FAMILY AND CLASS, FRONT";
    written.push(save(
        filmstrip(&rows, &labels, title, 120, 2.4),
        "data-check-classes.png",
    )?);
    Ok(written)
}
