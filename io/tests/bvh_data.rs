//! Parses every BVH clip of the CMU data sets listed in `$DFN_DATA_DIR/{cmu,cmu_daz}/index.tsv`
//! (default `../shared/data` beside the repository) and checks joint counts, frame counts, frame
//! rates and an exact write -> parse round trip. Skips (passes) when the data is absent.

use std::path::{Path, PathBuf};
use std::time::Instant;

use dfn_io::bvh::{Bvh, Channel};

fn data_dir() -> PathBuf {
    match std::env::var_os("DFN_DATA_DIR") {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"),
    }
}

/// One row of an `index.tsv`.
struct Clip {
    path: PathBuf,
    frames: usize,
    fps: Option<f64>,
    joints: Option<usize>,
}

/// Reads `<dir>/index.tsv`, locating the columns by the header names.
fn read_index(dir: &Path) -> Vec<Clip> {
    let index = dir.join("index.tsv");
    let text = std::fs::read_to_string(&index)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", index.display()));
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<&str> = lines.next().expect("empty index.tsv").split('\t').collect();
    let col = |name: &str| header.iter().position(|h| h.trim() == name);
    let class = col("class").expect("index.tsv has no `class` column");
    let clip = col("clip").expect("index.tsv has no `clip` column");
    let frames = col("frames").expect("index.tsv has no `frames` column");
    let (fps, joints) = (col("fps"), col("joints"));
    lines
        .map(|line| {
            let f: Vec<&str> = line.split('\t').map(str::trim).collect();
            let get = |i: usize| *f.get(i).unwrap_or_else(|| panic!("short row: {line}"));
            Clip {
                path: dir.join(get(class)).join(format!("{}.bvh", get(clip))),
                frames: get(frames).parse().expect("bad frames column"),
                fps: fps.map(|i| get(i).parse().expect("bad fps column")),
                joints: joints.map(|i| get(i).parse().expect("bad joints column")),
            }
        })
        .collect()
}

/// Bit-exact comparison (`PartialEq` alone treats `-0.0 == 0.0`).
fn assert_bit_identical(a: &Bvh, b: &Bvh, what: &Path) {
    assert_eq!(a, b, "round trip changed {}", what.display());
    assert_eq!(a.frame_time.to_bits(), b.frame_time.to_bits());
    for (x, y) in a.motion.iter().zip(&b.motion) {
        assert_eq!(x.to_bits(), y.to_bits(), "{}", what.display());
    }
    for (x, y) in a.joints.iter().zip(&b.joints) {
        let bits = |v: [f32; 3]| v.map(f32::to_bits);
        assert_eq!(bits(x.offset), bits(y.offset));
        assert_eq!(x.end_site.map(bits), y.end_site.map(bits));
    }
}

/// Checks one data family; returns (files, frames, bytes) parsed.
fn check_family(root: &Path, family: &str, joints: usize) -> (usize, usize, u64) {
    let dir = root.join(family);
    if !dir.join("index.tsv").is_file() {
        eprintln!(
            "skipping {family}: {} not found (set DFN_DATA_DIR)",
            dir.join("index.tsv").display()
        );
        return (0, 0, 0);
    }
    let clips = read_index(&dir);
    assert!(!clips.is_empty(), "{family}: index.tsv lists no clips");
    let (mut frames, mut bytes) = (0, 0);
    let mut checked_round_trip = false;
    for clip in &clips {
        let bvh = Bvh::load(&clip.path).unwrap_or_else(|e| panic!("{}: {e}", clip.path.display()));
        bytes += std::fs::metadata(&clip.path).map_or(0, |m| m.len());
        let p = clip.path.display();
        assert_eq!(bvh.joints.len(), joints, "{p}: joint count");
        if let Some(j) = clip.joints {
            assert_eq!(bvh.joints.len(), j, "{p}: joints column");
        }
        assert_eq!(bvh.frames, clip.frames, "{p}: frame count vs index.tsv");
        assert_eq!(bvh.motion.len(), bvh.frames * bvh.channel_count(), "{p}");
        if let Some(fps) = clip.fps {
            assert!(
                (bvh.fps() - fps).abs() < 1e-2,
                "{p}: fps {} vs {fps}",
                bvh.fps()
            );
        }
        let root = &bvh.joints[0];
        assert_eq!(root.parent, None, "{p}");
        assert_eq!(
            root.channels,
            [
                Channel::Xposition,
                Channel::Yposition,
                Channel::Zposition,
                Channel::Zrotation,
                Channel::Yrotation,
                Channel::Xrotation
            ],
            "{p}: root channels"
        );
        for (i, j) in bvh.joints.iter().enumerate().skip(1) {
            assert!(j.parent.is_some_and(|q| q < i), "{p}: parent order");
            assert_eq!(bvh.joint_index(&j.name), Some(i), "{p}: unique names");
            assert!(
                j.channels.iter().all(|c| c.is_rotation()),
                "{p}: {}",
                j.name
            );
        }
        // Spot-check the pose accessors on the last frame.
        let last = bvh.frames.saturating_sub(1);
        for j in 0..bvh.joints.len() {
            let q = bvh.local_rotation(last, j);
            let n = q.iter().map(|x| x * x).sum::<f32>();
            assert!((n - 1.0).abs() < 1e-5, "{p}: non-unit rotation");
        }
        let off = bvh.channel_offset(0);
        assert_eq!(
            bvh.local_translation(0, 0),
            [bvh.motion[off], bvh.motion[off + 1], bvh.motion[off + 2]]
        );
        if !checked_round_trip {
            let again = Bvh::parse(&bvh.to_string())
                .unwrap_or_else(|e| panic!("{p}: written file does not parse: {e}"));
            assert_bit_identical(&bvh, &again, &clip.path);
            checked_round_trip = true;
        }
        frames += bvh.frames;
    }
    (clips.len(), frames, bytes)
}

#[test]
fn parses_all_cmu_bvh_files() {
    let root = data_dir();
    if !root.is_dir() {
        eprintln!(
            "skipping: DFN data not found at {} (set DFN_DATA_DIR)",
            root.display()
        );
        return;
    }
    let start = Instant::now();
    for (family, joints) in [("cmu", 31), ("cmu_daz", 43)] {
        let t = Instant::now();
        let (files, frames, bytes) = check_family(&root, family, joints);
        eprintln!(
            "{family}: {files} files, {frames} frames, {:.1} MB in {:.2?}",
            bytes as f64 / 1e6,
            t.elapsed()
        );
    }
    eprintln!("total {:.2?}", start.elapsed());
}
