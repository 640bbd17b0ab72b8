//! The `viewer` program opens a window under a virtual X server (`xvfb-run`), runs a few frames
//! with moving lights, and its screenshot has shadows where a CPU ray cast says they are.
//! Where no X server can be started the tests say why and skip, except under CI (`CI` set),
//! where `.ci/run` installs Xvfb and a missing one is a failure.

mod common;

use std::process::{Command, Output};

use dpsm_bench::lighting::Camera;
use dpsm_bench::scene::Scene;
use glam::Vec3;

/// `xvfb-run`, or why there is none.
fn xvfb_run() -> Result<std::path::PathBuf, String> {
    let found = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|d| d.join("xvfb-run"))
            .find(|p| p.is_file())
    });
    found.ok_or_else(|| "xvfb-run is not installed (Debian: apt-get install xvfb)".into())
}

/// One X server at a time: `xvfb-run -a` picks a free display, but two starting together
/// can pick the same one.
static X_SERVER: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs the viewer under `xvfb-run` with `args`, or `None` (having said why) where there is
/// no X server to run it on outside CI.
fn run(args: &[&str]) -> Option<Output> {
    let _one = X_SERVER.lock().unwrap_or_else(|e| e.into_inner());
    let xvfb = match xvfb_run() {
        Ok(p) => p,
        Err(why) if std::env::var_os("CI").is_none() => {
            eprintln!("skipped: {why}");
            return None;
        }
        Err(why) => panic!("CI must be able to run the viewer: {why}"),
    };
    let o = Command::new(xvfb)
        .args(["-a", "-s", "-screen 0 1280x1024x24"])
        .arg(env!("CARGO_BIN_EXE_viewer"))
        .args(args)
        .env(
            "XDG_RUNTIME_DIR",
            std::env::var("XDG_RUNTIME_DIR").unwrap_or_else(|_| "/tmp".into()),
        )
        .output()
        .expect("run xvfb-run");
    Some(o)
}

/// The numbers after `key` on the log line that starts with `prefix`.
fn numbers(log: &str, prefix: &str, key: &str) -> Vec<f32> {
    let line = log
        .lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("no `{prefix}` line in the log:\n{log}"));
    let rest = &line[line.find(key).unwrap_or_else(|| panic!("no `{key}` in `{line}`")) + key.len()..];
    rest.split_whitespace()
        .next()
        .expect("a value after the key")
        .split(',')
        .map(|v| v.parse().unwrap_or_else(|_| panic!("`{v}` in `{line}`")))
        .collect()
}

fn log_of(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn viewer_runs_frames_with_moving_lights_and_its_screenshot_has_the_shadows() {
    let dir = std::env::temp_dir().join(format!("dpsm-viewer-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let shot = dir.join("viewer.png");
    // The GPU-driven update, which the moving light makes redraw every frame.
    let Some(o) = run(&[
        "--update",
        "gpu-cached",
        "--lights",
        "1",
        "--frames",
        "6",
        "--move-lights",
        "--size",
        "960x600",
        "--atlas",
        "2048",
        "--tile",
        "512",
        "--screenshot",
        shot.to_str().unwrap(),
    ]) else {
        return;
    };
    let (out, err) = log_of(&o);
    assert!(o.status.success(), "the viewer failed:\n{out}\n{err}");
    for log in [&out, &err] {
        assert!(
            !log.to_lowercase().contains("error") && !log.contains("panicked"),
            "the log reports an error:\n{out}\n{err}"
        );
    }
    assert!(out.contains("viewer: 6 frames"), "{out}");

    let img = image::open(&shot).expect("the screenshot reads back").to_rgb8();
    assert_eq!(img.dimensions(), (960, 600), "the window's size");
    common::picture::assert_not_blank(&img);

    // The light moved: it is not where the scene put it, and the shadows are the moved light's.
    let scene = Scene::builtin(1);
    let light = Vec3::from_slice(&numbers(&out, "viewer: final light 0", "at "));
    assert!(
        light.distance(scene.lights[0].position) > 0.05,
        "--move-lights left the light at {light}"
    );
    let eye = numbers(&out, "viewer: final camera", "eye ");
    let target = numbers(&out, "viewer: final camera", "target ");
    let fov = numbers(&out, "viewer: final camera", "fov ");
    let camera = Camera {
        eye: Vec3::from_slice(&eye),
        target: Vec3::from_slice(&target),
        fov_y: fov[0],
        ..scene.camera
    };
    // Only the columns left of the panel show the scene.
    let view = numbers(&out, "viewer: view is", "x < ")[0] as u32;
    assert!(view > 400 && view < 960, "the panel leaves {view} columns");
    common::picture::assert_floor_shadows(&img, &scene, light, &camera, view);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn viewer_orbits_every_method_and_rejects_bad_flags() {
    let dir = std::env::temp_dir().join(format!("dpsm-viewer-methods-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // The panel hidden, so that the screenshot is the view alone; the raster run also places
    // a reflection probe with its mirror sphere, the exact one the GPU-driven update.
    for (method, extra) in [("exact", "--update=gpu"), ("raster", "--probe"), ("cube", "")] {
        let shot = dir.join(format!("{method}.png"));
        let mut extra: Vec<&str> = extra.split('=').filter(|a| !a.is_empty()).collect();
        extra.push("--hide-ui");
        let Some(o) = run(&[
            &extra[..],
            &[
                "--method",
                method,
                "--frames",
                "3",
                "--orbit",
                "--heat",
                "--size",
                "480x300",
                "--atlas",
                "1024",
                "--tile",
                "256",
                "--scene",
                "builtin:pillars",
                "--screenshot",
                shot.to_str().unwrap(),
            ],
        ]
        .concat()) else {
            return;
        };
        let (out, err) = log_of(&o);
        assert!(o.status.success(), "--method {method}:\n{out}\n{err}");
        assert!(out.contains("viewer: 3 frames"), "{out}");
        let img = image::open(&shot).expect("the screenshot reads back").to_rgb8();
        common::picture::assert_not_blank(&img);
        // The orbit moved the camera off the scene's own.
        let eye = Vec3::from_slice(&numbers(&out, "viewer: final camera", "eye "));
        let start = Scene::builtin_named("pillars", 1).unwrap().camera.eye;
        assert!(eye.distance(start) > 1e-3, "--orbit left the camera at {eye}");
    }
    for args in [
        &["--method", "paraboloid"][..],
        &["--update", "sometimes"],
        &["--frames", "0"],
        &["--lights", "17"],
        &["--tile", "1000"],
        &["--tile", "4096", "--atlas", "4096"],
        &["--frobnicate"],
    ] {
        let Some(o) = run(args) else { return };
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?} should exit 2: {:?}",
            log_of(&o)
        );
        assert!(log_of(&o).1.contains("usage:"), "{args:?}");
    }
    let Some(o) = run(&["--scene", "builtin:nope", "--frames", "1"]) else {
        return;
    };
    assert_eq!(o.status.code(), Some(1));
    assert!(log_of(&o).1.contains("seamwall"), "{:?}", log_of(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn viewer_loads_a_gltf_scene() {
    let Some(p) = dpsm_bench::assets::shared_gltf("Duck/Duck.gltf") else {
        return;
    };
    let shot = std::env::temp_dir().join(format!("dpsm-viewer-duck-{}.png", std::process::id()));
    let Some(o) = run(&[
        "--scene",
        p.to_str().unwrap(),
        "--frames",
        "2",
        "--hide-ui",
        "--size",
        "320x200",
        "--screenshot",
        shot.to_str().unwrap(),
    ]) else {
        return;
    };
    let (out, err) = log_of(&o);
    assert!(o.status.success(), "{out}\n{err}");
    // The file has no lights: the viewer says it placed some, and the scene has its ground.
    assert!(out.contains("placed automatically"), "{out}");
    let img = image::open(&shot).expect("the screenshot reads back").to_rgb8();
    assert_eq!(img.dimensions(), (320, 200));
    common::picture::assert_not_blank(&img);
    let _ = std::fs::remove_file(&shot);
    // A file that is not there is an error naming it, not a panic.
    let Some(o) = run(&["--scene", "/nonexistent/x.gltf", "--frames", "1"]) else {
        return;
    };
    assert_eq!(o.status.code(), Some(1));
    assert!(log_of(&o).1.contains("/nonexistent/x.gltf"), "{:?}", log_of(&o));
}

#[test]
fn viewer_follows_a_resize() {
    let shot = std::env::temp_dir().join(format!("dpsm-viewer-resize-{}.png", std::process::id()));
    // Xvfb runs no window manager, so the window takes the size it asks for; the surface and
    // the frame follow the Resized event.
    let Some(o) = run(&[
        "--size",
        "640x400",
        "--resize-at",
        "2",
        "400x300",
        "--frames",
        "5",
        "--hide-ui",
        "--screenshot",
        shot.to_str().unwrap(),
    ]) else {
        return;
    };
    let (out, err) = log_of(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(out.contains("asked for 400x300 after frame 2"), "{out}");
    let img = image::open(&shot).expect("the screenshot reads back").to_rgb8();
    assert_eq!(img.dimensions(), (400, 300), "the frame after the resize");
    common::picture::assert_not_blank(&img);
    let _ = std::fs::remove_file(&shot);
    let Some(o) = run(&["--resize-at", "2"]) else {
        return;
    };
    assert_eq!(o.status.code(), Some(2), "{:?}", log_of(&o));
}

/// The flags are parsed before any window opens, so these need no X server: input that could
/// only show nothing exits 2 with a message naming the flag.
#[test]
fn viewer_refuses_what_can_only_show_nothing() {
    for (args, message) in [
        (
            &["--size", "0x800"][..],
            "--size: 0x800 must be between 1x1 and 8192x8192",
        ),
        (
            &["--resize-at", "5", "640x0"],
            "--resize-at: 640x0 must be between 1x1",
        ),
        (&["--lights", "0"], "--lights: 0 must be between 1 and 16"),
        (
            &["--light-radius", "nan"],
            "--light-radius: `nan` is not a number of metres",
        ),
        (&["--light-radius", "inf"], "is not a number of metres"),
        (&["--frames", "0"], "--frames: needs at least 1"),
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_viewer"))
            .args(args)
            .output()
            .expect("run the viewer");
        let (_, err) = log_of(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?} should exit 2:\n{err}");
        assert!(
            err.contains(message) && err.contains("usage:"),
            "{args:?}:\n{err}"
        );
    }
}
