//! The data pipeline over every skeleton family of the data directory (`docs/training.md`,
//! "Data pipeline" and "Adding a skeleton family"): every family with a map file is loaded, the
//! cmu and cmu_daz output is bit-identical to the pipeline before families became data-driven,
//! and the ACCAD family (two performers, one with a zero pose that is not a human pose) lands
//! on the canonical skeleton with plausible heights, speeds and poses. Tests that need the data
//! skip with a message when it is absent.

use dfn::model::ModelFile;
use dfn_train::data::{
    CANONICAL_OFFSETS, CMU_UNIT, Clip, DataOptions, Dataset, GROUND_HEIGHT, JointMap,
    OffFloorPolicy, Rest, bvh_skeleton, canonical_skeleton, data_dir, discover, hierarchy_key,
    load, lowest_joint_p5, mean_canonical_offsets, motion_rest, read_index, retarget_bvh,
    retarget_clip, retarget_file, source_map, world_positions,
};
use dfn_train::eval::datacheck;
use glam::Quat;
use std::collections::BTreeMap;
use std::sync::OnceLock;

fn have_data(family: &str) -> bool {
    let dir = data_dir();
    let ok = dir.join(family).join("index.tsv").exists();
    if !ok {
        eprintln!(
            "skipping: the {family} family is not in the data directory {} (set DFN_DATA_DIR)",
            dir.display()
        );
    }
    ok
}

/// Every family, loaded once per test binary.
/// Every family, every clip (those off the floor kept: the pipeline these tests pin down).
fn all() -> Option<&'static Dataset> {
    static DS: OnceLock<Option<Dataset>> = OnceLock::new();
    DS.get_or_init(|| have_data("cmu").then(|| load(&data_dir(), &keep()).expect("data loads")))
        .as_ref()
}

/// The default options, keeping the clips off the floor.
fn keep() -> DataOptions {
    DataOptions {
        off_floor: OffFloorPolicy::Keep,
        ..DataOptions::default()
    }
}

#[test]
fn leaving_clips_off_the_floor_out_changes_no_other_clip() {
    let Some(every) = all() else { return };
    let ds = load(&data_dir(), &DataOptions::default()).unwrap();
    let left: Vec<String> = ds
        .off_floor
        .iter()
        .map(|o| format!("{}/{}", o.family, o.name))
        .collect();
    let line = |c: &Clip| format!("{}/{} {} {}", c.family, c.name, c.frames(), c.held_out);
    let kept: Vec<String> = every
        .clips
        .iter()
        .filter(|c| !left.contains(&format!("{}/{}", c.family, c.name)))
        .map(line)
        .collect();
    assert_eq!(ds.clips.iter().map(line).collect::<Vec<_>>(), kept);
    assert_eq!(ds.clips.len() + left.len(), every.clips.len());
    for o in &ds.off_floor {
        assert!(
            o.lowest_median > GROUND_HEIGHT + dfn_train::data::OFF_FLOOR,
            "{o}"
        );
    }
}

fn fnv(h: &mut u64, bits: u32) {
    for b in bits.to_le_bytes() {
        *h ^= b as u64;
        *h = h.wrapping_mul(0x100000001b3);
    }
}

fn hash<'a>(v: impl Iterator<Item = &'a f32>) -> u64 {
    let mut h = 0xcbf29ce484222325u64;
    for x in v {
        fnv(&mut h, x.to_bits());
    }
    h
}

/// A clip's line of `tests/data/cmu_clips.tsv`.
fn clip_line(c: &Clip) -> String {
    format!(
        "{}\t{}\t{}\t{}\t{}\t{}\t{:016x}\t{:016x}\t{:016x}\t{:016x}\t{:016x}",
        c.family,
        c.class,
        c.name,
        c.frames(),
        c.trimmed,
        c.held_out,
        hash(c.rotations.iter().flatten()),
        hash(c.hips.iter().flatten()),
        hash(c.features.iter()),
        hash(c.quats.iter().flatten()),
        hash(c.world.iter().flatten()),
    )
}

const RECORD: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/cmu_clips.tsv");

fn golden() -> Vec<String> {
    include_str!("data/cmu_clips.tsv")
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(str::to_string)
        .collect()
}

fn bundled_model() -> ModelFile {
    ModelFile::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/models/cmu-mixed.dfn"),
    )
    .unwrap()
}

#[test]
fn canonical_skeleton_has_the_fixed_offsets() {
    assert_eq!(canonical_skeleton().offsets, CANONICAL_OFFSETS.to_vec());
    assert_eq!(
        bundled_model().manifest.skeleton.names,
        canonical_skeleton().names
    );
}

#[test]
fn bundled_models_skeleton_is_the_mean_of_its_cmu_clips() {
    // The bundled model was trained before the cmu family's last 5 clips were added: its
    // skeleton is the mean over the 40 cmu clips of its data list, not CANONICAL_OFFSETS (the
    // 45-clip mean, the pipeline's since then), within 4 mm per offset component.
    if !have_data("cmu") {
        return;
    }
    let m = bundled_model();
    let listed: Vec<String> = m
        .manifest
        .provenance
        .data
        .iter()
        .filter_map(|l| l.strip_prefix("cmu/"))
        .map(|l| {
            l.split(" (")
                .next()
                .unwrap()
                .rsplit('/')
                .next()
                .unwrap()
                .to_string()
        })
        .collect();
    let map = JointMap::bundled("cmu").unwrap();
    let sources: Vec<_> = read_index(&data_dir(), "cmu")
        .unwrap()
        .iter()
        .filter(|e| listed.contains(&e.clip))
        .map(|e| {
            let s = bvh_skeleton(&dfn_io::bvh::Bvh::load(&e.path).unwrap());
            let m = source_map(&map, &s).unwrap();
            (s, m)
        })
        .collect();
    assert_eq!(sources.len(), listed.len());
    assert_eq!(
        mean_canonical_offsets(&sources, map.unit),
        m.manifest.skeleton.offsets
    );
    for (a, b) in m.manifest.skeleton.offsets.iter().zip(&CANONICAL_OFFSETS) {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 4e-3, "{a:?} vs {b:?}");
        }
    }
}

#[test]
fn map_files_parse_and_state_their_facts() {
    for fam in ["cmu", "cmu_daz", "accad"] {
        let m = JointMap::bundled(fam).unwrap();
        assert_eq!(m.family, fam);
        assert!(m.unit > 0.0);
    }
    assert_eq!(JointMap::bundled("cmu").unwrap().unit, CMU_UNIT);
    assert_eq!(JointMap::bundled("accad").unwrap().unit, 0.01);
}

#[test]
fn canonical_offsets_and_ground_are_the_cmu_means() {
    if !have_data("cmu") {
        return;
    }
    let dir = data_dir();
    let map = JointMap::bundled("cmu").unwrap();
    let sources: Vec<_> = read_index(&dir, "cmu")
        .unwrap()
        .iter()
        .map(|e| {
            let b = dfn_io::bvh::Bvh::load(&e.path).unwrap();
            let s = bvh_skeleton(&b);
            let m = source_map(&map, &s).unwrap();
            (s, m)
        })
        .collect();
    assert_eq!(
        mean_canonical_offsets(&sources, map.unit),
        CANONICAL_OFFSETS.to_vec()
    );
    let ds = load(
        &dir,
        &DataOptions {
            families: vec!["cmu".into()],
            ..keep()
        },
    )
    .unwrap();
    let j = ds.skeleton.len();
    let g: Vec<f32> = ds
        .clips
        .iter()
        .map(|c| lowest_joint_p5(&world_positions(&ds.skeleton, &c.rotations, &c.hips), j))
        .collect();
    assert_eq!(g.iter().sum::<f32>() / g.len() as f32, GROUND_HEIGHT);
}

#[test]
fn cmu_and_cmu_daz_are_bit_identical_to_the_record() {
    if !(have_data("cmu") && have_data("cmu_daz")) {
        return;
    }
    // The two families alone, as the configs list them.
    let ds = load(
        &data_dir(),
        &DataOptions {
            families: vec!["cmu".into(), "cmu_daz".into()],
            ..keep()
        },
    )
    .unwrap();
    let got: Vec<String> = ds.clips.iter().map(clip_line).collect();
    if std::env::var_os("DFN_BLESS").is_some() {
        let head: String = include_str!("data/cmu_clips.tsv")
            .lines()
            .take_while(|l| l.starts_with('#'))
            .map(|l| format!("{l}\n"))
            .collect();
        std::fs::write(RECORD, head + &got.join("\n") + "\n").unwrap();
        return;
    }
    let want = golden();
    assert_eq!(got, want);
    // Within the load of every family: the same clips, frames, split and values.
    let ds = all().unwrap();
    let got: Vec<String> = ds
        .clips
        .iter()
        .filter(|c| c.family == "cmu" || c.family == "cmu_daz")
        .map(clip_line)
        .collect();
    assert_eq!(got, want);
}

#[test]
fn every_family_with_a_map_is_loaded() {
    let Some(ds) = all() else { return };
    let d = discover(&data_dir()).unwrap();
    assert!(d.families.contains(&"cmu".to_string()));
    for f in &d.families {
        assert!(
            ds.clips.iter().any(|c| &c.family == f),
            "family {f} found but not loaded"
        );
        assert!(ds.maps.contains_key(f));
    }
    assert_eq!(ds.unmapped, d.unmapped);
    let (_, families) = datacheck::summarize(ds);
    for u in &d.unmapped {
        assert!(families.iter().any(|r| &r.family == u && !r.mapped));
    }
    // Split: deterministic, by clip, every 5th clip of each (split group, class) of 3+ clips.
    let again = load(&data_dir(), &keep()).unwrap();
    let flags = |d: &Dataset| -> Vec<(String, bool)> {
        d.clips
            .iter()
            .map(|c| (format!("{}/{}", c.family, c.name), c.held_out))
            .collect()
    };
    assert_eq!(flags(ds), flags(&again));
    let mut per: BTreeMap<(String, String), (usize, usize)> = BTreeMap::new();
    for c in &ds.clips {
        let k = (ds.maps[&c.family].group().to_string(), c.class.clone());
        let e = per.entry(k).or_default();
        e.0 += 1;
        e.1 += c.held_out as usize;
    }
    for (k, (n, held)) in per {
        assert_eq!(held, if n >= 3 { n / 5 } else { 0 }, "{k:?}");
    }
}

/// (performer, class) -> clips of the ACCAD family.
fn accad(ds: &Dataset) -> BTreeMap<(String, String), Vec<&Clip>> {
    let mut m: BTreeMap<(String, String), Vec<&Clip>> = BTreeMap::new();
    for c in ds.clips.iter().filter(|c| c.family == "accad") {
        m.entry((c.subject.clone(), c.class.clone()))
            .or_default()
            .push(c);
    }
    m
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn accad_speeds_and_heights_are_plausible() {
    if !have_data("accad") {
        return;
    }
    let ds = all().unwrap();
    let groups = accad(ds);
    assert!(groups.keys().any(|k| k.0 == "Female1"));
    assert!(groups.keys().any(|k| k.0 == "Male2"));
    let unit = ds.maps["accad"].unit as f64;
    for ((p, class), clips) in &groups {
        // The fastest 1-second window in the performer's own metres (the data README's
        // figures): forward walking 1.1-1.8 m/s, running 2.5-4.7 m/s.
        let src = |c: &Clip| datacheck::best_speed(c) * unit / c.root_scale as f64;
        let speed = median(clips.iter().map(|c| src(c)).collect());
        let hips = median(
            clips
                .iter()
                .map(|c| c.hips.iter().map(|h| h[1] as f64).sum::<f64>() / c.frames() as f64)
                .collect(),
        );
        let foot = median(
            clips
                .iter()
                .map(|c| datacheck::foot_height(ds, c))
                .collect(),
        );
        eprintln!(
            "{p} {class}: best 1 s {speed:.2} m/s, hips {hips:.3} m, lowest foot {foot:.3} m"
        );
        match class.as_str() {
            "walk" => assert!((1.1..=1.8).contains(&speed), "{p} walk {speed}"),
            "run" => {
                assert!((2.5..=4.7).contains(&speed), "{p} run {speed}");
                for c in clips {
                    assert!((2.4..=4.8).contains(&src(c)), "{} {}", c.name, src(c));
                }
            }
            "idle" => assert!(speed < 0.3, "{p} idle {speed}"),
            _ => {}
        }
        // On the canonical skeleton (legs 0.96 m from hips to ankle): hips at standing height
        // or a little below, feet on the ground.
        let (lo, hi) = if class == "idle" {
            (0.98, 1.08)
        } else {
            (0.90, 1.08)
        };
        assert!((lo..=hi).contains(&hips), "{p} {class} hips {hips}");
        assert!((0.02..=0.08).contains(&foot), "{p} {class} foot {foot}");
    }
    let (_, families) = datacheck::summarize(ds);
    let f = families.iter().find(|f| f.family == "accad").unwrap();
    let cmu = families.iter().find(|f| f.family == "cmu").unwrap();
    assert!(f.left_is_left > 0.99 && f.upright > 0.99, "{f:?}");
    for (a, b) in [
        (f.head_above_hips, cmu.head_above_hips),
        (f.shoulders_above_hips, cmu.shoulders_above_hips),
        (f.upleg_rel_hips, cmu.upleg_rel_hips),
    ] {
        assert!((a - b).abs() < 0.05, "accad {a} vs cmu {b}");
    }
}

#[test]
fn accad_performers_stand_alike() {
    if !have_data("accad") {
        return;
    }
    let ds = all().unwrap();
    // Female1's zero pose is a world-aligned T-pose, Male2's is not a human pose at all; after
    // the motion-derived rest both stand with the same joint rotations, within the spread
    // between CMU subjects walking (about 10-12 degrees mean, 25-28 max).
    let r = datacheck::pose_row(
        ds,
        "idle",
        ("accad", Some("Female1")),
        ("accad", Some("Male2")),
    );
    eprintln!("{r:?}");
    assert!(r.mean_deg < 12.0 && r.max_deg < 30.0, "{r:?}");
    for class in ["walk", "run", "mixed"] {
        let r = datacheck::pose_row(
            ds,
            class,
            ("accad", Some("Female1")),
            ("accad", Some("Male2")),
        );
        assert!(r.mean_deg < 16.0 && r.max_deg < 45.0, "{r:?}");
    }
    // And the family walks like the cmu family.
    let r = datacheck::pose_row(ds, "walk", ("accad", None), ("cmu", None));
    assert!(r.mean_deg < 16.0 && r.max_deg < 45.0, "{r:?}");
}

#[test]
fn motion_rest_reproduces_the_cmu_retarget() {
    // The motion-derived rest (for files whose zero pose is not a human pose) applied to the
    // reference family, whose zero pose is right: per joint, the mean angle between its local
    // rotations and those of the family's own (zero-pose) retarget.
    if !have_data("cmu") {
        return;
    }
    let skel = canonical_skeleton();
    let j = skel.len();
    let mut map = JointMap::bundled("cmu").unwrap();
    let mut groups: BTreeMap<String, Vec<_>> = BTreeMap::new();
    for e in read_index(&data_dir(), "cmu").unwrap() {
        let b = dfn_io::bvh::Bvh::load(&e.path).unwrap();
        let s = bvh_skeleton(&b);
        let m = source_map(&map, &s).unwrap();
        groups.entry(hierarchy_key(&s)).or_default().push((b, s, m));
    }
    map.rest = Rest::Motion;
    let (mut sum, mut n) = (vec![0.0f64; j], 0usize);
    for g in groups.values() {
        let bvhs: Vec<_> = g.iter().map(|x| &x.0).collect();
        let mr = motion_rest(&g[0].1, &g[0].2, &skel, &bvhs).unwrap();
        for (b, s, m) in g {
            let (zero, _) = retarget_bvh(b, s, m, &skel).unwrap();
            let mut s = s.clone();
            s.rest_rotations = mr.skeleton.rest_rotations.clone();
            let motion = retarget_clip(b, &s, m, &skel, &map).unwrap().rotations;
            for (k, (a, b)) in zero.iter().zip(&motion).enumerate() {
                let d = Quat::from_array(*a).angle_between(Quat::from_array(*b));
                sum[k % j] += d.to_degrees() as f64;
            }
            n += b.frames;
        }
    }
    for (k, name) in skel.names.iter().enumerate() {
        let mean = sum[k] / n as f64;
        // Limbs and the trunk are fixed by bone directions and hinge axes; the neck and head
        // by the zero-mean twist prior; the hands by it too, whose mean twist (pronation)
        // differs between CMU subjects by +-20 degrees.
        let limit = match name.as_str() {
            "LeftHand" | "RightHand" => 20.0,
            "Neck" | "Neck1" | "Head" => 12.0,
            _ => 5.0,
        };
        eprintln!("{name:<14} {mean:5.1} deg");
        assert!(mean < limit, "{name}: {mean:.1} deg");
    }
}

#[test]
fn accad_clips_calibrate_on_their_own() {
    // A file of a known family that is not in the data (a priming prefix) is calibrated from
    // its own motion: per clip, the mean over joints and frames of the angle between its local
    // rotations and those of the pooled (per performer) calibration.
    if !have_data("accad") {
        return;
    }
    let ds = all().unwrap();
    let skel = &ds.skeleton;
    let j = skel.len();
    let map = &ds.maps["accad"];
    let mut worst = (0.0f64, String::new());
    for e in read_index(&data_dir(), "accad").unwrap() {
        if !["walk", "idle", "box"].contains(&e.class.as_str()) {
            continue;
        }
        let b = dfn_io::bvh::Bvh::load(&e.path).unwrap();
        let own = retarget_file(&b, map, skel).unwrap();
        let c = ds.clips.iter().find(|c| c.name == e.clip).unwrap();
        let n = c.frames().min(own.hips.len() - c.trimmed);
        let mut sum = 0.0f64;
        for f in 0..n {
            for k in (0..j).filter(|&k| skel.names[k] != "HeadEnd") {
                let a = Quat::from_array(c.rotations[f * j + k]);
                let b = Quat::from_array(own.rotations[(f + c.trimmed) * j + k]);
                sum += a.angle_between(b).to_degrees() as f64;
            }
        }
        let mean = sum / (n * (j - 1)) as f64;
        if mean > worst.0 {
            worst = (mean, e.clip.clone());
        }
    }
    eprintln!("largest mean difference {:.1} deg ({})", worst.0, worst.1);
    assert!(worst.0 < 10.0, "{worst:?}");
}
