//! The programs refuse, where their flags are parsed, input that could only render nothing (an
//! eye on its target, numbers that are not finite, an empty size, no lights, a light of no
//! range, an axis of no direction): exit status 2, a message naming the flag, the usage, and
//! nothing written.

mod common;

use std::process::Command;

/// Runs the built example `name` with `args`; asserts exit status 2, `message` on stderr with
/// the usage, and no file at `out`.
fn refused(name: &str, args: &[&str], message: &str, out: &std::path::Path) {
    let o = Command::new(common::example_binary(name))
        .args(args)
        .env(
            "XDG_RUNTIME_DIR",
            std::env::var("XDG_RUNTIME_DIR").unwrap_or_else(|_| "/tmp".into()),
        )
        .output()
        .expect("run the example");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{name} {args:?} should exit 2; stderr:\n{err}"
    );
    assert!(
        err.contains(message) && err.contains("usage:"),
        "{name} {args:?}: stderr lacks `{message}` or the usage:\n{err}"
    );
    assert!(!out.exists(), "{name} {args:?} wrote {}", out.display());
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("dpsm-refusals-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn render_refuses_what_can_only_render_nothing() {
    let dir = temp_dir("render");
    let out = dir.join("out.png");
    let o = out.to_str().unwrap();
    for (args, message) in [
        (
            &["--camera", "0,0,0,0,0,0"][..],
            "--camera: the eye in `0,0,0,0,0,0` is on its target",
        ),
        (&["--camera", "1,2,3,1,2,3"], "is on its target"),
        (&["--camera", "-3e38,0,0,3e38,0,0"], "is on its target"),
        (
            &["--camera", "0,1,5,0,1,nan"],
            "--camera: `0,1,5,0,1,nan` is not a list of numbers",
        ),
        (&["--camera", "0,1,5,0,1,1e39"], "is not a list of numbers"),
        (
            &["--size", "0x720"],
            "--size: 0x720 must be between 1x1 and 8192x8192",
        ),
        (&["--size", "1280x0"], "must be between 1x1"),
        (&["--lights", "0"], "--lights: 0 must be between 1 and 64"),
        (
            &["--light", "1,2,inf"],
            "--light: `1,2,inf` is not a list of numbers",
        ),
        (
            &["--light", "1,2,3,0"],
            "--light: range in `1,2,3,0` must be above zero",
        ),
        (
            &["--light-radius", "nan"],
            "--light-radius: `nan` is not a number of metres",
        ),
    ] {
        refused("render", &[args, &["--out", o]].concat(), message, &out);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn accuracy_refuses_what_can_only_render_nothing() {
    let dir = temp_dir("accuracy");
    let out = dir.join("heat");
    let o = out.to_str().unwrap();
    for (args, message) in [
        (
            &["--camera", "0,1,0,0,1,0"][..],
            "--camera: the eye in `0,1,0,0,1,0` is on its target",
        ),
        (&["--camera", "0,1,0,inf,1,0"], "is not a list of numbers"),
        (
            &["--size", "640x0"],
            "--size: 640x0 must be between 1x1 and 4096x4096",
        ),
        (&["--axis", "0,0,0"], "--axis: `0,0,0` is not a direction"),
        (&["--axis", "3e38,3e38,3e38"], "is not a direction"),
        (
            &["--light", "0,1,0,-2"],
            "--light: range in `0,1,0,-2` must be above zero",
        ),
        (
            &["--light-radius", "0"],
            "--light-radius: `0` is not a number of metres above 0",
        ),
    ] {
        refused("accuracy", &[args, &["--out-dir", o]].concat(), message, &out);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn reflections_refuses_what_can_only_render_nothing() {
    let dir = temp_dir("reflections");
    let out = dir.join("out.png");
    let o = out.to_str().unwrap();
    for (args, message) in [
        (
            &["--size", "0x0"][..],
            "--size: 0x0 must be between 1x1 and 4096x4096",
        ),
        (
            &["--probe", "0,inf,0"],
            "--probe: `0,inf,0` is not a list of numbers",
        ),
        (&["--runs", "0"], "--runs: 0 must be between 1 and 100"),
    ] {
        refused("reflections", &[args, &["--out", o]].concat(), message, &out);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn equal_time_and_bench_report_refuse_no_lights_and_no_runs() {
    let dir = temp_dir("bench");
    let chart = dir.join("chart.png");
    for (args, message) in [
        (
            &["--rooms", "0"][..],
            "--rooms: `0` is not a whole number from 1 to 32",
        ),
        (&["--runs", "0"], "--runs: `0` is not a whole number from 1 to 50"),
        (&["--rooms"], "--rooms needs a value"),
    ] {
        refused("equal_time", args, message, &chart);
    }
    let c = chart.to_str().unwrap();
    for (args, message) in [
        (
            &["--lights", "0"][..],
            "--lights: `0` must be a whole number of at least 1",
        ),
        (
            &["--triangles", "nan"],
            "--triangles: `nan` is not a list of numbers",
        ),
        (
            &["--frames", "0"],
            "--frames: `0` must be a whole number of at least 1",
        ),
        (&["--lighting", "0x100"], "--lighting: `0x100` is not WxH"),
    ] {
        refused("bench_report", &[args, &["--chart", c]].concat(), message, &chart);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
