//! Priming prefixes from a BVH of every skeleton family in the data directory (skipped when
//! absent): `eval::prefix::load_prefix` detects the family and yields exactly the frames the
//! data pipeline makes of the same file.

use dfn_train::data::{DataOptions, canonical_skeleton, data_dir, discover, load, read_index};
use dfn_train::eval::prefix::load_prefix;

#[test]
fn a_file_of_every_family_primes_like_the_pipeline_reads_it() {
    let dir = data_dir();
    let Ok(found) = discover(&dir) else {
        eprintln!("skipping: no data directory at {}", dir.display());
        return;
    };
    if found.families.is_empty() {
        eprintln!("skipping: no mapped family in {}", dir.display());
        return;
    }
    let skel = canonical_skeleton();
    let j = skel.len();
    for fam in &found.families {
        let idx = read_index(&dir, fam).unwrap();
        let Some(first) = idx.first() else { continue };
        let p = load_prefix(&first.path, &skel, 30.0).unwrap_or_else(|e| panic!("{fam}: {e}"));
        assert_eq!(&p.family, fam, "{}", first.path.display());
        assert!(p.frames() > 8, "{fam}: {} frames", p.frames());
        assert_eq!(p.rotations.len(), p.frames() * j);
        // The pipeline on that one file (its own calibration group).
        let ds = load(
            &dir,
            &DataOptions {
                families: vec![fam.clone()],
                max_clips: 1,
                hold_out_every: 0,
                ..DataOptions::default()
            },
        )
        .unwrap();
        let c = &ds.clips[0];
        assert_eq!(c.name, first.clip);
        assert_eq!(c.frames(), p.frames(), "{fam}");
        let worst_h = c
            .hips
            .iter()
            .zip(&p.hips)
            .flat_map(|(a, b)| (0..3).map(move |i| (a[i] - b[i]).abs()))
            .fold(0.0f32, f32::max);
        let worst_q = c
            .rotations
            .iter()
            .zip(&p.rotations)
            .map(|(a, b)| {
                let d: f32 = (0..4).map(|i| a[i] * b[i]).sum();
                1.0 - d.abs()
            })
            .fold(0.0f32, f32::max);
        assert!(
            worst_h < 1e-4 && worst_q < 1e-5,
            "{fam}: hips {worst_h}, rot {worst_q}"
        );
        eprintln!(
            "{fam}: {} -> {} frames (trimmed {}), hips y {:.3} m",
            first.clip,
            p.frames(),
            p.trimmed,
            p.hips[0][1]
        );
    }
}
