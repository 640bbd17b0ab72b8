//! The `render` example runs headless and writes a picture with shadows where a CPU ray cast
//! says they are.

mod common;

use std::process::Command;

use dpsm_bench::scene::Scene;
use glam::{Vec3, Vec4Swizzles};

/// Möller–Trumbore: distance along `dir` (unit) to the triangle, if it is hit.
fn hit(origin: Vec3, dir: Vec3, t: &[Vec3; 3]) -> Option<f32> {
    let e1 = t[1] - t[0];
    let e2 = t[2] - t[0];
    let p = dir.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-9 {
        return None;
    }
    let inv = 1.0 / det;
    let s = origin - t[0];
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = dir.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let d = e2.dot(q) * inv;
    (d > 0.0).then_some(d)
}

/// Whether the segment from `a` to `b` is free of triangles (ends excluded by `eps`).
fn clear(tris: &[[Vec3; 3]], a: Vec3, b: Vec3, eps: f32) -> bool {
    let len = a.distance(b);
    let dir = (b - a) / len;
    !tris
        .iter()
        .any(|t| hit(a, dir, t).is_some_and(|d| d > eps && d < len - eps))
}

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
    // Luminance in linear light (the PNG holds sRGB-encoded values).
    let lum = |x: u32, y: u32| {
        let p = img.get_pixel(x, y);
        let lin = |c: u8| {
            let c = c as f32 / 255.0;
            if c <= 0.04045 {
                c / 12.92
            } else {
                ((c + 0.055) / 1.055).powf(2.4)
            }
        };
        0.2126 * lin(p[0]) + 0.7152 * lin(p[1]) + 0.0722 * lin(p[2])
    };
    let all: Vec<f32> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| lum(x, y))
        .collect();
    let mean = all.iter().sum::<f32>() / all.len() as f32;
    let var = all.iter().map(|l| (l - mean).powi(2)).sum::<f32>() / all.len() as f32;
    assert!(var > 1e-3, "the picture is nearly blank (variance {var})");
    let atlas_img = image::open(&atlas).expect("the atlas PNG reads back").to_luma8();
    assert_eq!(atlas_img.dimensions(), (1024, 1024));

    // Floor points the camera sees, classified by a CPU ray cast towards the one light.
    let scene = Scene::builtin(1);
    let tris = scene.world_triangles();
    let light = scene.lights[0].position;
    let vp = scene.camera.view_proj(w as f32 / h as f32);
    let pixel = |p: Vec3| {
        let c = vp * p.extend(1.0);
        let ndc = c.xyz() / c.w;
        let x = ((ndc.x * 0.5 + 0.5) * w as f32) as i64;
        let y = ((0.5 - ndc.y * 0.5) * h as f32) as i64;
        (x >= 0 && y >= 0 && x < w as i64 && y < h as i64).then_some((x as u32, y as u32))
    };
    let mut shadowed = Vec::new();
    let mut lit = Vec::new();
    let step = 0.35;
    for i in -18..=18 {
        for j in -18..=18 {
            let p = Vec3::new(i as f32 * step, 0.0, j as f32 * step);
            let Some(px) = pixel(p) else { continue };
            // Deep inside a shadow or a lit area: the point and four neighbours 0.15 m away agree,
            // and the camera sees all five, so the pixel is not on an occluder's silhouette.
            let around = [Vec3::ZERO, Vec3::X, Vec3::NEG_X, Vec3::Z, Vec3::NEG_Z].map(|o| p + o * 0.15);
            if !around.iter().all(|q| clear(&tris, scene.camera.eye, *q, 1e-3)) {
                continue;
            }
            let vis: Vec<bool> = around.iter().map(|q| clear(&tris, *q, light, 1e-3)).collect();
            // Within 5 m of the light its direct light dominates the ambient term.
            if p.distance(light) > 5.0 {
                continue;
            }
            if vis.iter().all(|v| !v) {
                shadowed.push((p, px));
            } else if vis.iter().all(|v| *v) {
                lit.push((p, px));
            }
        }
    }
    assert!(
        shadowed.len() >= 5 && lit.len() >= 5,
        "{} shadowed, {} lit",
        shadowed.len(),
        lit.len()
    );
    // Each shadowed point is darker than every lit point from as far to 1.5 times as far from
    // the light (farther lit points receive less light, so this isolates the shadow).
    let mut compared = 0;
    for (sp, (sx, sy)) in &shadowed {
        for (lp, (lx, ly)) in &lit {
            let (ds, dl) = (sp.distance(light), lp.distance(light));
            if dl >= ds && dl <= 1.5 * ds {
                compared += 1;
                let (ls, ll) = (lum(*sx, *sy), lum(*lx, *ly));
                assert!(
                    ls < 0.6 * ll,
                    "shadowed {sp} (luma {ls}) not darker than lit {lp} (luma {ll})"
                );
            }
        }
    }
    assert!(compared > 10, "only {compared} comparisons");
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
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/assets/gltf/Duck/Duck.gltf");
    if !p.exists() {
        eprintln!(
            "skipped: {} is absent (the shared assets are not beside this checkout)",
            p.display()
        );
        return;
    }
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
