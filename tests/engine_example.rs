//! The `engine` example (an engine's own device, pipeline and readback around dpsm) runs
//! headless and writes its frames side by side; bad flags exit 2.

use std::process::Command;

/// The built `engine` example: cargo puts examples in `target/<profile>/examples`, beside the
/// integration tests' `deps`, and `cargo test` builds them first.
fn engine() -> Command {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target profile folder");
    let path = dir
        .join("examples")
        .join(format!("engine{}", std::env::consts::EXE_SUFFIX));
    assert!(
        path.exists(),
        "{} is missing: run the tests with `cargo test`",
        path.display()
    );
    let mut c = Command::new(path);
    c.env(
        "XDG_RUNTIME_DIR",
        std::env::var("XDG_RUNTIME_DIR").unwrap_or_else(|_| "/tmp".into()),
    );
    c
}

#[test]
fn engine_writes_its_frames_with_light_and_shade() {
    let dir = std::env::temp_dir().join(format!("dpsm-engine-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("engine.png");
    let o = engine()
        .args(["--frames", "2", "--out", out.to_str().unwrap()])
        .output()
        .expect("run the engine example");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "engine failed:\n{err}");
    assert!(err.contains("adapter:") && err.contains("frame 1:"), "{err}");
    let img = image::open(&out).expect("the PNG reads back").to_rgba8();
    assert_eq!(img.dimensions(), (2 * 480, 320));
    // Lit floor and shadowed floor: the picture spans a wide range of brightness.
    let luma: Vec<u32> = img
        .pixels()
        .map(|p| p[0] as u32 + p[1] as u32 + p[2] as u32)
        .collect();
    let (lo, hi) = (luma.iter().min().unwrap(), luma.iter().max().unwrap());
    assert!(hi - lo > 200, "a flat picture: brightness from {lo} to {hi}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn engine_refuses_bad_flags() {
    for args in [&["--frames", "0"][..], &["--frames", "9"], &["--frobnicate"]] {
        let o = engine().args(args).output().expect("run the engine example");
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}
