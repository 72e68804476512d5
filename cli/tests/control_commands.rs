//! `dfn generate`'s control flags and `dfn inspect`'s styles, on a controllable fixture
//! written by `dfn fixture --control` (random weights: the motion is not meaningful, the code
//! paths are), and `--prefix` from a BVH of every skeleton family in the data directory.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dfn() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dfn"))
}

fn run(c: &mut Command) -> Output {
    c.output().unwrap()
}

fn ok(c: &mut Command) -> String {
    let o = run(c);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn fails(c: &mut Command) -> String {
    let o = run(c);
    assert!(
        !o.status.success(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dfn-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn is_png(p: &Path) -> bool {
    std::fs::read(p).is_ok_and(|b| b.len() > 100 && &b[1..4] == b"PNG")
}

fn frames(p: &Path) -> usize {
    let b = dfn_io::bvh::Bvh::load(p).unwrap();
    assert!(b.motion.iter().all(|v| v.is_finite()));
    b.frames
}

#[test]
fn control_flags_on_a_controllable_fixture() {
    let d = tmp("control");
    let model = d.join("control.dfn");
    ok(dfn().args(["fixture", "--control", "--out"]).arg(&model));
    let text = ok(dfn().arg("inspect").arg(&model));
    assert!(text.contains("control      2 styles"), "{text}");
    assert!(
        text.contains("idle         speed 0.00..0.20 m/s (no locomotion)"),
        "{text}"
    );
    assert!(text.contains("walk         speed 0.30..1.80 m/s"), "{text}");
    assert!(
        text.contains("-1.50..+1.50 rad/s") && text.contains("2.0 min"),
        "{text}"
    );
    let out = d.join("m.bvh");
    let generate = |extra: &[&str]| {
        let mut c = dfn();
        c.args(["generate", "--seconds", "2", "--model"])
            .arg(&model)
            .arg("--out")
            .arg(&out)
            .args(extra);
        c
    };
    ok(&mut generate(&["--style", "walk"]));
    assert_eq!(frames(&out), 60);
    // A velocity and a turn (negative values parse), with the top view.
    let tv = d.join("top.png");
    let s = ok(&mut generate(&[
        "--style",
        "walk",
        "--velocity",
        "-0.2,1.0",
        "--turn",
        "-0.4",
        "--top-view",
        tv.to_str().unwrap(),
    ]));
    assert!(
        s.contains("wrote top view") && s.contains("commanded vs achieved"),
        "{s}"
    );
    assert!(is_png(&tv));
    // Paths, with the default walking speed and with --speed.
    for (path, speed) in [
        ("circle:3", None),
        ("eight:2", Some("1.0")),
        ("waypoints:0,2;2,2;2,4", Some("0.8")),
    ] {
        let tv = d.join(format!("{}.png", path.split(':').next().unwrap()));
        let mut c = generate(&["--path", path, "--top-view", tv.to_str().unwrap()]);
        if let Some(s) = speed {
            c.args(["--speed", s]);
        }
        let s = ok(&mut c);
        assert!(s.contains("distance to the path"), "{s}");
        assert!(is_png(&tv), "{path}");
        assert_eq!(frames(&out), 60);
    }
    // Errors: an unknown style lists the model's styles; bad values are refused.
    let e = fails(&mut generate(&["--style", "nope"]));
    assert!(
        e.contains("unknown style \"nope\"") && e.contains("idle, walk"),
        "{e}"
    );
    for bad in [
        &["--path", "square:3"][..],
        &["--path", "circle:-1"],
        &["--velocity", "1"],
        &["--turn", "fast"],
        &["--speed", "1"],
        &["--path", "circle:3", "--speed", "30"],
        &["--path", "circle:3", "--velocity", "0,1"],
    ] {
        fails(&mut generate(bad));
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The earlier shipped model, which takes no control.
const NO_CONTROL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../assets/models/cmu-mixed.dfn"
);

#[test]
fn control_flags_need_a_controllable_model() {
    let d = tmp("nocontrol");
    let text = ok(dfn().args(["inspect", NO_CONTROL]));
    assert!(text.contains("control      none"), "{text}");
    for flags in [
        &["--style", "walk"][..],
        &["--velocity", "0,1"],
        &["--turn", "0.5"],
        &["--path", "circle:3"],
    ] {
        let e = fails(
            dfn()
                .args(["generate", "--model", NO_CONTROL, "--seconds", "1", "--out"])
                .arg(d.join("x.bvh"))
                .args(flags),
        );
        assert!(e.contains("takes no control"), "{flags:?}: {e}");
    }
    // The top view alone works without control (the achieved trajectory).
    let tv = d.join("free.png");
    let s = ok(dfn()
        .args(["generate", "--model", NO_CONTROL, "--seconds", "1", "--out"])
        .arg(d.join("x.bvh"))
        .arg("--top-view")
        .arg(&tv));
    assert!(s.contains("no velocity commanded"), "{s}");
    assert!(is_png(&tv));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn prefix_from_a_bvh_of_every_family() {
    let data = dfn_train::data::data_dir();
    let Ok(found) = dfn_train::data::discover(&data) else {
        eprintln!("skipping: no data directory at {}", data.display());
        return;
    };
    let d = tmp("prefix");
    for fam in &found.families {
        let idx = dfn_train::data::read_index(&data, fam).unwrap();
        let Some(first) = idx.first() else { continue };
        let out = d.join(format!("{fam}.bvh"));
        let s = ok(dfn()
            .args(["generate", "--seconds", "1", "--prefix"])
            .arg(&first.path)
            .arg("--out")
            .arg(&out));
        assert!(s.contains(&format!("({fam} skeleton,")), "{s}");
        assert_eq!(frames(&out), 30);
        // The output is on the canonical skeleton and primes again.
        let again = d.join(format!("{fam}-again.bvh"));
        let s = ok(dfn()
            .args(["generate", "--seconds", "1", "--prefix"])
            .arg(&out)
            .arg("--out")
            .arg(&again));
        assert!(s.contains("(canonical skeleton,"), "{s}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
