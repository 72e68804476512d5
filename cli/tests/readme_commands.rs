//! The README's main commands, run against the built `dfn` binary with the bundled model.

use std::process::Command;

fn dfn() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dfn"))
}

/// Run `c` and assert that it succeeded (showing its stderr when not).
fn succeeds(c: &mut Command) {
    let st = c.output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
}

#[test]
fn generate_with_the_bundled_model_writes_bvh_into_a_new_directory() {
    let dir = std::env::temp_dir().join(format!("dfn-readme-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("out").join("motion.bvh");
    // From a directory outside the repository: the default model is built into the binary.
    std::fs::create_dir_all(&dir).unwrap();
    succeeds(
        dfn()
            .args(["generate", "--seconds", "2", "--out"])
            .arg(&out)
            .current_dir(&dir),
    );
    let b = dfn_io::bvh::Bvh::load(&out).unwrap();
    assert_eq!(b.frames, 60);
    assert_eq!(b.joints.len(), 24);
    assert!(b.motion.iter().all(|v| v.is_finite()));
    let glb = dir.join("motion.glb");
    let png = dir.join("strip.png");
    succeeds(
        dfn()
            .args(["generate", "--seconds", "1", "--rig"])
            .arg(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../assets/mannequin.glb"
            ))
            .arg("--filmstrip")
            .arg(&png)
            .arg("--out")
            .arg(&glb),
    );
    assert!(std::fs::metadata(&glb).unwrap().len() > 1000);
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_built_in_model_walks_when_asked() {
    // `dfn generate --style walk` from outside the repository: the embedded controllable
    // model starts from its walk seed state and moves.
    let dir = std::env::temp_dir().join(format!("dfn-walk-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let st = dfn()
        .current_dir(&dir)
        .args([
            "generate",
            "--style",
            "walk",
            "--seconds",
            "5",
            "--out",
            "walk.bvh",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&st.stdout);
    assert!(
        st.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&st.stderr)
    );
    assert!(text.contains("seed state \"walk\""), "{text}");
    // "root travelled D m (S m/s), R m from the start"
    let from_start: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("root travelled "))
        .and_then(|l| l.split(", ").nth(1))
        .and_then(|l| l.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no travel line in {text}"));
    assert!(
        from_start > 1.0,
        "walked {from_start} m from the start in 5 s"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn inspect_and_bad_arguments() {
    let st = dfn()
        .args([
            "inspect",
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../assets/models/dfn-control.dfn"
            ),
        ])
        .output()
        .unwrap();
    assert!(st.status.success());
    let text = String::from_utf8_lossy(&st.stdout);
    assert!(
        text.contains("flops/tick") && text.contains("walk"),
        "{text}"
    );
    // The bundled model takes control: its styles with the ranges its data supports.
    assert!(
        text.contains("control      7 styles") && text.contains("speed 0.09..1.73 m/s"),
        "{text}"
    );
    // The bundled model carries foot contacts, so its foot lock is available.
    assert!(
        text.contains("foot lock    2 feet") && text.contains("LeftFoot"),
        "{text}"
    );
    let st = dfn()
        .args(["generate", "--seed-state", "nope", "--out", "/tmp/x.bvh"])
        .output()
        .unwrap();
    assert!(!st.status.success());
    assert!(String::from_utf8_lossy(&st.stderr).contains("unknown seed state"));
    let st = dfn()
        .args(["inspect", "/nonexistent.dfn"])
        .output()
        .unwrap();
    assert!(!st.status.success());
    assert!(String::from_utf8_lossy(&st.stderr).contains("cannot read model file"));
}

#[test]
fn inspect_into_a_closed_pipe_exits_cleanly() {
    // `dfn inspect m.dfn | head -1`: the reader closes the pipe before dfn is done writing.
    // Rust ignores SIGPIPE, so the write fails with BrokenPipe; dfn must not panic on it.
    let mut child = dfn()
        .args([
            "inspect",
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../assets/models/dfn-control.dfn"
            ),
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // close the read end before anything is read
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "status {:?}: {err}", out.status);
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn convert_writes_bf16_and_int8_models_that_load_and_generate() {
    let dir = std::env::temp_dir().join(format!("dfn-convert-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let bf16 = dir.join("bf16.dfn");
    succeeds(
        dfn()
            .args(["convert", "--precision", "bf16", "--out"])
            .arg(&bf16),
    );
    let info = dfn().arg("inspect").arg(&bf16).output().unwrap();
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(text.contains("weights      bf16"), "{text}");
    assert!(text.contains("weights converted to bf16"), "{text}");
    succeeds(
        dfn()
            .args(["generate", "--seconds", "1", "--model"])
            .arg(&bf16)
            .arg("--out")
            .arg(dir.join("m.bvh")),
    );
    // Back to f32, and the input as the output is refused.
    let f32 = dir.join("f32.dfn");
    succeeds(
        dfn()
            .arg("convert")
            .arg(&bf16)
            .args(["--precision", "f32", "--out"])
            .arg(&f32),
    );
    let same = dfn()
        .arg("convert")
        .arg(&f32)
        .args(["--precision", "bf16", "--out"])
        .arg(&f32)
        .output()
        .unwrap();
    assert!(!same.status.success());
    assert!(String::from_utf8_lossy(&same.stderr).contains("is the input file"));
    // int8, from the bf16 file: it loads, says so and generates.
    let int8 = dir.join("int8.dfn");
    succeeds(
        dfn()
            .arg("convert")
            .arg(&bf16)
            .args(["--precision", "int8", "--out"])
            .arg(&int8),
    );
    let info = dfn().arg("inspect").arg(&int8).output().unwrap();
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(text.contains("weights      int8"), "{text}");
    succeeds(
        dfn()
            .args(["generate", "--seconds", "1", "--model"])
            .arg(&int8)
            .arg("--out")
            .arg(dir.join("m8.bvh")),
    );
    let _ = std::fs::remove_dir_all(&dir);
}
