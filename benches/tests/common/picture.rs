//! Checks of a rendered picture against a CPU ray cast: it is not blank, and floor points that
//! the ray cast finds in shadow are darker than lit ones. The render and viewer example tests
//! share them.

use dpsm_bench::lighting::Camera;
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

/// Luminance in linear light of pixel `(x, y)` (the PNG holds sRGB-encoded values).
pub fn luminance(img: &image::RgbImage, x: u32, y: u32) -> f32 {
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
}

/// Fails unless the luminance varies over the picture (it is not blank).
pub fn assert_not_blank(img: &image::RgbImage) {
    let (w, h) = img.dimensions();
    let all: Vec<f32> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| luminance(img, x, y))
        .collect();
    let mean = all.iter().sum::<f32>() / all.len() as f32;
    let var = all.iter().map(|l| (l - mean).powi(2)).sum::<f32>() / all.len() as f32;
    assert!(var > 1e-3, "the picture is nearly blank (variance {var})");
}

/// Fails unless floor points (y = 0) of `scene` that `camera` sees in columns `x < max_x`
/// and that a CPU ray cast towards `light` finds deep in shadow are darker than lit ones at
/// a similar distance from the light, with at least five of each.
pub fn assert_floor_shadows(img: &image::RgbImage, scene: &Scene, light: Vec3, camera: &Camera, max_x: u32) {
    let (w, h) = img.dimensions();
    let tris = scene.world_triangles();
    let vp = camera.view_proj(w as f32 / h as f32);
    let pixel = |p: Vec3| {
        let c = vp * p.extend(1.0);
        let ndc = c.xyz() / c.w;
        let x = ((ndc.x * 0.5 + 0.5) * w as f32) as i64;
        let y = ((0.5 - ndc.y * 0.5) * h as f32) as i64;
        (c.w > 0.0 && x >= 0 && y >= 0 && x < max_x.min(w) as i64 && y < h as i64)
            .then_some((x as u32, y as u32))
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
            if !around.iter().all(|q| clear(&tris, camera.eye, *q, 1e-3)) {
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
                let (ls, ll) = (luminance(img, *sx, *sy), luminance(img, *lx, *ly));
                assert!(
                    ls < 0.6 * ll,
                    "shadowed {sp} (luma {ls}) not darker than lit {lp} (luma {ll})"
                );
            }
        }
    }
    assert!(compared > 10, "only {compared} comparisons");
}
