//! `dfn data check`: a summary of the dataset per class and per skeleton family, plus stick-
//! figure filmstrips of the retargeted canonical skeleton so the retarget can be looked at.

use super::datastats::FrameFeat;
use super::metrics::quantile;
use crate::data::{Clip, Dataset, RATE_HZ, facing};
use crate::plot::{FilmRow, StickSkeleton, View, filmstrip};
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

/// Body-shape statistics of one family (metres, over all its frames).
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
    /// 95th percentile of the head-end height (standing stature).
    pub head_p95: f64,
    /// 5th percentile of the toe heights (where the feet rest).
    pub toe_p5: f64,
    /// Median height of the hands relative to the hips (negative: hands below the hips).
    pub hands_rel_hips_median: f64,
    /// Fraction of frames upright: head above the hips above both ankles.
    pub upright: f64,
    /// Fraction of frames whose left hip is on the facing frame's left (+X).
    pub left_is_left: f64,
    /// Median forward (facing +Z) offset of the toes from the ankles (positive: toes point
    /// forward).
    pub toe_forward_median: f64,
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
    let families = fams
        .iter()
        .map(|f| family_row(ds, f))
        .collect();
    (classes.into_values().collect(), families)
}

fn family_row(ds: &Dataset, family: &str) -> FamilyRow {
    let s = &ds.skeleton;
    let j = s.len();
    let idx = |n: &str| s.joint_index(n).unwrap_or(0);
    let (hips, head) = (0usize, idx("HeadEnd"));
    let (lf, rf) = (idx("LeftFoot"), idx("RightFoot"));
    let (lt, rt) = (idx("LeftToeBase"), idx("RightToeBase"));
    let (lh, rh) = (idx("LeftHand"), idx("RightHand"));
    let lhip = idx("LeftUpLeg");
    let clips: Vec<&Clip> = ds.clips.iter().filter(|c| c.family == family).collect();
    let mut ff = FrameFeat::new(facing(), j);
    let (mut hv, mut headv, mut toev, mut handv, mut toef) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut up, mut left, mut n) = (0usize, 0usize, 0usize);
    let mut frames = 0usize;
    for c in &clips {
        frames += c.frames();
        for f in 0..c.frames() {
            let w = &c.world[f * j..(f + 1) * j];
            let y = |k: usize| w[k][1] as f64;
            hv.push(y(hips));
            headv.push(y(head));
            toev.push(y(lt));
            toev.push(y(rt));
            handv.push(y(lh) - y(hips));
            handv.push(y(rh) - y(hips));
            up += (y(head) > y(hips) && y(hips) > y(lf).max(y(rf))) as usize;
            let (_, rel) = ff.rel(w);
            left += (rel[3 * lhip] > 0.0) as usize;
            toef.push((rel[3 * lt + 2] - rel[3 * lf + 2]) as f64);
            toef.push((rel[3 * rt + 2] - rel[3 * rf + 2]) as f64);
            n += 1;
        }
    }
    let n = n.max(1) as f64;
    FamilyRow {
        family: family.to_string(),
        clips: clips.len(),
        minutes: frames as f64 / RATE_HZ / 60.0,
        hips_median: quantile(&hv, 0.5),
        head_p95: quantile(&headv, 0.95),
        toe_p5: quantile(&toev, 0.05),
        hands_rel_hips_median: quantile(&handv, 0.5),
        upright: up as f64 / n,
        left_is_left: left as f64 / n,
        toe_forward_median: quantile(&toef, 0.5),
    }
}

/// The summary as a text table.
pub fn table(classes: &[ClassRow], families: &[FamilyRow]) -> String {
    let mut s = format!(
        "{:<8} {:<16} {:>5} {:>8} {:>8} {:>8} {:>9} {:>8}\n",
        "class", "families", "clips", "minutes", "frames", "train", "held-out", "trimmed"
    );
    let mut tot = ClassRow::default();
    for r in classes {
        s.push_str(&format!(
            "{:<8} {:<16} {:>5} {:>8.2} {:>8} {:>8} {:>9} {:>8}\n",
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
        "{:<8} {:<16} {:>5} {:>8.2} {:>8} {:>8} {:>9} {:>8}\n",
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
        "\nheld-out: frames (clips). trimmed: leading calibration T-pose frames removed (30 Hz).\n\n",
    );
    s.push_str(&format!(
        "{:<8} {:>5} {:>7} {:>6} {:>6} {:>7} {:>9} {:>8} {:>9} {:>8}\n",
        "family", "clips", "minutes", "hips", "head", "toe p5", "hands-hip", "upright", "left=+X", "toe fwd"
    ));
    for f in families {
        s.push_str(&format!(
            "{:<8} {:>5} {:>7.2} {:>6.3} {:>6.3} {:>7.3} {:>9.3} {:>7.1}% {:>8.1}% {:>8.3}\n",
            f.family,
            f.clips,
            f.minutes,
            f.hips_median,
            f.head_p95,
            f.toe_p5,
            f.hands_rel_hips_median,
            100.0 * f.upright,
            100.0 * f.left_is_left,
            f.toe_forward_median
        ));
    }
    s.push_str(
        "\nmetres, world frame: hips = median hips height; head = 95th pct head-end height; toe p5 = \
         5th pct toe height;\nhands-hip = median hand height minus hips height; upright = head > hips > \
         both ankles; left=+X = left hip on the\nfacing frame's left; toe fwd = median forward offset of \
         the toe from the ankle in the facing frame.\n",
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

/// The clip shown for a family: its first walk clip of at least 6 s, else its longest clip.
fn pick_clip<'a>(ds: &'a Dataset, family: &str) -> Option<&'a Clip> {
    let six = (6.0 * RATE_HZ) as usize;
    ds.clips
        .iter()
        .find(|c| c.family == family && c.class == "walk" && c.frames() >= six)
        .or_else(|| {
            ds.clips
                .iter()
                .filter(|c| c.family == family)
                .max_by_key(|c| c.frames())
        })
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
        let frames: Vec<Vec<[f32; 3]>> = second_frames(c, 6)
            .into_iter()
            .map(|f| rel_frame(c, f, j))
            .collect();
        for view in [View::Front, View::Side] {
            rows.push(FilmRow {
                label: format!("{} {} {}", fam, c.class, c.name),
                view,
                frames: frames.clone(),
            });
        }
    }
    let labels: Vec<String> = (0..6).map(|k| format!("T={k}S")).collect();
    let mut written = Vec::new();
    let c = filmstrip(
        &sk,
        &rows,
        &labels,
        "CANONICAL SKELETON PER FAMILY (BLUE LEFT, RED RIGHT)",
        170,
        2.2,
    );
    let p = out_dir.join("data-check.png");
    c.save_png(&p)?;
    written.push(p);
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
                view: View::Front,
                frames: second_frames(c, 6)
                    .into_iter()
                    .map(|f| rel_frame(c, f, j))
                    .collect(),
            });
        }
    }
    let c = filmstrip(
        &sk,
        &rows,
        &labels,
        "FIRST CLIP OF EVERY FAMILY AND CLASS, FRONT",
        120,
        2.4,
    );
    let p = out_dir.join("data-check-classes.png");
    c.save_png(&p)?;
    written.push(p);
    Ok(written)
}
