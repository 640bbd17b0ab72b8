//! The `render` example runs headless and writes a picture with shadows where a CPU ray cast
//! says they are.

mod common;

use std::process::Command;

use dpsm_bench::scene::Scene;

fn run(args: &[&str]) -> std::process::Output {
    Command::new(common::example_binary("render"))
        .args(args)
        .env(
            "XDG_RUNTIME_DIR",
            std::env::var("XDG_RUNTIME_DIR").unwrap_or_else(|_| "/tmp".into()),
        )
        .output()
        .expect("run the render example")
}

#[test]
fn render_writes_a_shadowed_picture() {
    let dir = std::env::temp_dir().join(format!("dpsm-render-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("one-light.png");
    let atlas = dir.join("atlas.png");
    let (w, h) = (480u32, 270u32);
    let o = run(&[
        "--lights",
        "1",
        "--size",
        &format!("{w}x{h}"),
        "--atlas",
        "1024",
        "--tile",
        "512",
        "--out",
        out.to_str().unwrap(),
        "--atlas-out",
        atlas.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "render failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("adapter:") && stdout.contains("triangles") && stdout.contains("shadow pass"));

    let img = image::open(&out).expect("the PNG reads back").to_rgb8();
    assert_eq!(img.dimensions(), (w, h));
    common::picture::assert_not_blank(&img);
    let atlas_img = image::open(&atlas).expect("the atlas PNG reads back").to_luma8();
    assert_eq!(atlas_img.dimensions(), (1024, 1024));
    // Floor points the camera sees, classified by a CPU ray cast towards the one light.
    let scene = Scene::builtin(1);
    common::picture::assert_floor_shadows(&img, &scene, scene.lights[0].position, &scene.camera, w);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_flags_give_usage_and_failure() {
    for args in [
        &["--lights", "zero"][..],
        &["--size", "100"],
        &["--atlas", "1000"],
        &["--tile", "4096", "--atlas", "4096"],
        &["--pcf", "0"],
        &["--frobnicate", "1"],
        &["--out"],
        &["--light", "1,2"],
        &["--light", "1,2,3,-4"],
        &["--camera", "1,2,3"],
        &["--scene-index", "x"],
    ] {
        let o = run(args);
        assert_eq!(o.status.code(), Some(2), "{args:?} should exit 2");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("usage:"), "{args:?}: no usage in {err}");
    }
    // A built-in scene by name renders; an unknown name is an error naming the known ones.
    let out = std::env::temp_dir().join(format!("dpsm-builtin-{}.png", std::process::id()));
    let o = run(&[
        "--scene",
        "builtin:sphere",
        "--size",
        "64x36",
        "--atlas",
        "512",
        "--tile",
        "128",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_file(&out);
    let o = run(&["--scene", "builtin:nope"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("seamwall"));
    let o = run(&["--help"]);
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("usage:"));
}

#[test]
fn render_takes_a_gltf_scene_with_lights_and_camera_flags() {
    let Some(p) = dpsm_bench::assets::shared_gltf("Duck/Duck.gltf") else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("dpsm-render-gltf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("duck.png");
    let o = run(&[
        "--scene",
        p.to_str().unwrap(),
        "--light",
        "0,3,1,10",
        "--light",
        "1.5,2,0",
        "--camera",
        "2,2,4,0,0.5,0",
        "--size",
        "200x150",
        "--atlas",
        "1024",
        "--tile",
        "256",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("2 lights"), "{stdout}");
    let img = image::open(&out).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (200, 150));
    // A missing file is an error naming it, not a panic.
    let o = run(&["--scene", "/nonexistent/x.gltf", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/x.gltf"));
    let _ = std::fs::remove_dir_all(&dir);
}
