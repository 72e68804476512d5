//! `dfn_io::bvh::Bvh::parse` on arbitrary UTF-8 text. A file that parses is read back
//! (frames, channels, per-joint rotations and translations), written out again (the writer's
//! output must parse to the same joints and frames), and, when it holds the canonical
//! skeleton's joints, turned into a priming prefix for a character of the bundled model.
#![no_main]

mod common;

use dfn::{Character, CharacterOptions, Start};
use dfn_io::bvh::Bvh;
use libfuzzer_sys::fuzz_target;

/// Most frames primed from a BVH (priming runs the encoders once per frame).
const MAX_PRIME_FRAMES: usize = 8;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(bvh) = Bvh::parse(text) else {
        return;
    };
    touch(&bvh);
    let written = bvh.to_string();
    let again = Bvh::parse(&written)
        .unwrap_or_else(|e| panic!("the writer's output does not parse: {e}\n{written}"));
    assert_eq!(
        again.joints.len(),
        bvh.joints.len(),
        "joint count changed on a round trip"
    );
    assert_eq!(
        again.frames, bvh.frames,
        "frame count changed on a round trip"
    );
    assert_eq!(
        again.channel_count(),
        bvh.channel_count(),
        "channels changed on a round trip"
    );
    prime(&bvh);
});

fn touch(bvh: &Bvh) {
    let channels = bvh.channel_count();
    assert_eq!(
        bvh.motion.len(),
        bvh.frames * channels,
        "motion is not frames x channels"
    );
    let _ = (bvh.fps(), bvh.duration());
    for f in 0..bvh.frames.min(3) {
        assert_eq!(bvh.frame(f).map(<[f32]>::len), Some(channels));
        for j in 0..bvh.joints.len() {
            let _ = bvh.local_rotation(f, j);
            let _ = bvh.local_translation(f, j);
            assert!(bvh.channel_offset(j) <= channels);
        }
    }
    assert!(bvh.frame(bvh.frames).is_none());
}

fn prime(bvh: &Bvh) {
    if bvh.frames > MAX_PRIME_FRAMES {
        return;
    }
    let model = common::bundled_model();
    let Ok((rotations, hips)) = dfn_io::canonical::prefix_from_bvh(model.skeleton(), bvh) else {
        return;
    };
    let options = CharacterOptions {
        start: Start::Prefix {
            rotations: &rotations,
            hips: &hips,
        },
        ..Default::default()
    };
    // Non-finite or degenerate frames are refused; anything accepted must stream finitely.
    if let Ok(mut c) = Character::new(model.clone(), &options) {
        common::check_character(&c, "primed from BVH");
        common::tick_checked(&mut c, 2, "primed from BVH");
    }
}
