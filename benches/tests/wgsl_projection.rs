//! The WGSL projection, run in a compute shader, agrees with the Rust one.

mod common;

use common::{dispatch, gpu, Rng};
use dpsm::projection::*;
use glam::{Quat, Vec2, Vec3, Vec4};

const KERNEL: &str = r#"
struct Case {
    dir: vec4<f32>,
    quat: vec4<f32>,
    // x: tile scale s, y: tile size, z: range, w: a spot's cone angle
    params: vec4<f32>,
}

struct Result {
    sanitized: vec4<f32>,
    // xy: q, z: hemisphere, w: texel angle
    projected: vec4<f32>,
    unprojected: vec4<f32>,
    // xy: tile uv, zw: q back from the uv
    uv: vec4<f32>,
    rotated: vec4<f32>,
    clip: vec4<f32>,
    // xy: q of the direction in the other hemisphere, z: solid angle density at q, w: polar angle
    other: vec4<f32>,
    // xy: dpsm_project_unit_front of the sanitized direction in the front frame
    unit_front: vec4<f32>,
    // xyz: dpsm_unproject_finite_front of its q (front frame)
    finite_front: vec4<f32>,
    // x: dpsm_spot_zoom of the cone angle, y: 1 where dpsm_in_cone holds the direction
    spot: vec4<f32>,
}

@group(0) @binding(0) var<storage, read> cases: array<Case>;
@group(0) @binding(1) var<storage, read_write> results: array<Result>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&cases) {
        return;
    }
    let c = cases[i];
    let s = c.params.x;
    let p = dpsm_project(c.dir.xyz);
    var r: Result;
    r.sanitized = vec4<f32>(dpsm_sanitize_direction(c.dir.xyz), 0.0);
    r.projected = vec4<f32>(p.q, f32(p.hemisphere), dpsm_texel_angle(p.q, c.params.y, s));
    r.unprojected = vec4<f32>(dpsm_unproject(p.q, p.hemisphere), 0.0);
    let uv = dpsm_tile_uv(p.q, s);
    r.uv = vec4<f32>(uv, dpsm_tile_uv_to_q(uv, s));
    r.rotated = vec4<f32>(dpsm_rotate_inverse(c.quat, c.dir.xyz), 0.0);
    r.clip = dpsm_paraboloid_clip(dpsm_to_hemisphere(c.dir.xyz, p.hemisphere), s);
    r.other = vec4<f32>(dpsm_project_in(c.dir.xyz, 1u - p.hemisphere), dpsm_solid_angle_density(p.q), dpsm_polar_angle(p.q));
    r.unit_front = vec4<f32>(dpsm_project_unit_front(dpsm_sanitize_direction(c.dir.xyz)), 0.0, 0.0);
    r.finite_front = vec4<f32>(dpsm_unproject_finite_front(p.q), 0.0);
    let zoom = dpsm_spot_zoom(c.params.w);
    r.spot = vec4<f32>(zoom, select(0.0, 1.0, dpsm_in_cone(c.dir.xyz, zoom)), 0.0, 0.0);
    results[i] = r;
}
"#;

fn cases() -> Vec<[Vec4; 3]> {
    let nan = f32::NAN;
    let inf = f32::INFINITY;
    let mut dirs = vec![
        Vec3::ZERO,
        Vec3::new(-0.0, -0.0, -0.0),
        Vec3::Z,
        Vec3::NEG_Z,
        Vec3::X,
        Vec3::NEG_Y,
        Vec3::new(0.6, 0.8, 0.0),
        Vec3::new(0.6, 0.8, -0.0),
        Vec3::new(0.6, 0.8, 1e-7),
        Vec3::new(0.6, 0.8, -1e-7),
        Vec3::new(1e-7, 0.0, -1.0),
        Vec3::new(nan, 0.0, 1.0),
        Vec3::new(0.0, nan, nan),
        Vec3::new(inf, 0.0, 0.0),
        Vec3::new(-inf, inf, 0.5),
        Vec3::new(0.0, 0.0, -inf),
        Vec3::new(1e30, -1e30, 1e29),
        Vec3::new(3e38, 3e38, 3e38),
        Vec3::new(1e-37, 2e-37, -1e-37),
        Vec3::new(1e-40, 0.0, 0.0),
    ];
    let mut rng = Rng(0xdead_beef);
    while dirs.len() < 120_000 {
        // Random directions at magnitudes from 1e-3 to 1e3, and many right at the seam.
        let u = rng.unit();
        let scale = 10f32.powf(6.0 * rng.f32() - 3.0);
        let mut d = u * scale;
        if dirs.len() % 10 == 0 {
            d.z = (rng.f32() - 0.5) * 1e-6 * scale;
        }
        dirs.push(d);
    }
    let mut rng = Rng(42);
    dirs.iter()
        .enumerate()
        .map(|(i, d)| {
            let q = Quat::from_axis_angle(rng.unit(), rng.f32() * 6.3);
            let s = if i % 2 == 0 { 1.0 } else { 1.0 + 0.2 * rng.f32() };
            // Cone angles over (0, π], a few outside it (taken as π).
            let cone = match i % 50 {
                0 => -1.0,
                1 => 4.0,
                2 => std::f32::consts::PI,
                _ => 3.2 * rng.f32(),
            };
            [
                Vec4::from((*d, 0.0)),
                Vec4::from(q),
                Vec4::new(s, 512.0, 25.0, cone),
            ]
        })
        .collect()
}

/// vec4 fields of the kernel's `Result`.
const RESULTS: usize = 10;

#[test]
fn wgsl_projection_matches_rust_over_120k_directions() {
    let ctx = gpu();
    let cases = cases();
    let input: Vec<f32> = cases
        .iter()
        .flat_map(|c| c.iter().flat_map(|v| v.to_array()))
        .collect();
    let out_len = (cases.len() * RESULTS * 16) as u64;
    let src = dpsm::wgsl::Composer::new()
        .import("dpsm::projection")
        .compose(KERNEL)
        .expect("the kernel composes");
    let bytes = dispatch(
        &ctx,
        &src,
        "main",
        &[bytemuck::cast_slice(&input)],
        out_len,
        cases.len() as u32,
        None,
    );
    let out: Vec<Vec4> = bytemuck::pod_collect_to_vec::<u8, f32>(&bytes)
        .chunks_exact(4)
        .map(Vec4::from_slice)
        .collect();
    let mut worst = 0.0f32;
    let mut check = |what: &str, i: usize, gpu: Vec4, cpu: Vec4, tol: f32| {
        assert!(
            gpu.is_finite(),
            "case {i} {what}: GPU gave {gpu:?} for {:?}",
            cases[i][0]
        );
        let err = (gpu - cpu).abs().max_element();
        worst = worst.max(err / tol);
        assert!(
            err <= tol,
            "case {i} {what}: GPU {gpu:?} vs CPU {cpu:?} for input {:?}",
            cases[i][0]
        );
    };
    for (i, c) in cases.iter().enumerate() {
        let r = &out[i * RESULTS..(i + 1) * RESULTS];
        let d = c[0].truncate();
        let quat = Quat::from_vec4(c[1]);
        let s = c[2].x;
        let (h, q) = project(d);
        check(
            "sanitize",
            i,
            r[0],
            Vec4::from((sanitize_direction(d), 0.0)),
            1e-6,
        );
        assert_eq!(r[1].z as u32, h.index(), "case {i}: hemisphere of {d:?}");
        check(
            "q",
            i,
            Vec4::new(r[1].x, r[1].y, 0.0, 0.0),
            Vec4::from((q, 0.0, 0.0)),
            1e-6,
        );
        let ta = texel_angle(q, 512, s);
        check(
            "texel angle",
            i,
            Vec4::new(r[1].w, 0.0, 0.0, 0.0),
            Vec4::new(ta, 0.0, 0.0, 0.0),
            1e-6,
        );
        check("unproject", i, r[2], Vec4::from((unproject(q, h), 0.0)), 1e-6);
        let uv = tile_uv(q, s);
        let back = tile_uv_to_q(uv, s);
        check("uv", i, r[3], Vec4::new(uv.x, uv.y, back.x, back.y), 1e-6);
        // Rotation of a vector of any length: relative tolerance.
        let rot = rotate_inverse(quat, d);
        if rot.is_finite() && d.abs().max_element() < 1e30 && d.abs().max_element() > 1e-30 {
            let tol = 1e-6 * d.length().max(1.0);
            check("rotate", i, r[4], Vec4::from((rot, 0.0)), tol);
        }
        if d.is_finite() && d.abs().max_element() < 1e18 && d.abs().max_element() > 1e-18 {
            let clip = paraboloid_clip(to_hemisphere(d, h), s);
            // Compare the projected (divided) coordinates, which are what the rasterizer uses.
            let ndc = |c: Vec4| Vec2::new(c.x / c.w, c.y / c.w);
            if clip.w > 1e-30 * d.length() {
                let e = ndc(r[5]).distance(ndc(clip));
                assert!(e < 1e-5, "case {i} clip: {:?} vs {clip:?}", r[5]);
            }
        }
        let other = project_in(d, h.other());
        // Beyond the rim the other hemisphere's q = xy / (1 + z) is ill-conditioned: 1 + z =
        // 2 / (1 + |q|²) carries its rounding relatively (1 + |q|²) / 2 times larger (the GL
        // backend on llvmpipe rounds it less kindly than Vulkan does).
        let tol = 1e-6 * other.length().max(1.0) * ((1.0 + other.length_squared()) / 2.0).max(1.0);
        check(
            "other hemisphere",
            i,
            Vec4::new(r[6].x, r[6].y, 0.0, 0.0),
            Vec4::from((other, 0.0, 0.0)),
            tol,
        );
        check(
            "solid angle density",
            i,
            Vec4::new(r[6].z, 0.0, 0.0, 0.0),
            Vec4::new(solid_angle_density(q), 0.0, 0.0, 0.0),
            4e-6,
        );
        check(
            "polar angle",
            i,
            Vec4::new(r[6].w, 0.0, 0.0, 0.0),
            Vec4::new(polar_angle(q), 0.0, 0.0, 0.0),
            // Vulkan lets atan be 4096 ulp off (5e-4 rad here); lavapipe is within 7e-6.
            5e-4,
        );
        // The unchecked forms: the front image of the (sanitized) direction, conditioned as the
        // other hemisphere's above, and the front direction of the projected q.
        let unit = project_unit_front(sanitize_direction(d));
        let tol = 1e-6 * unit.length().max(1.0) * ((1.0 + unit.length_squared()) / 2.0).max(1.0);
        check(
            "unit front",
            i,
            Vec4::new(r[7].x, r[7].y, 0.0, 0.0),
            Vec4::from((unit, 0.0, 0.0)),
            tol,
        );
        check(
            "finite front",
            i,
            r[8],
            Vec4::from((unproject_finite_front(q), 0.0)),
            1e-6,
        );
        let zoom = spot_zoom(c[2].w);
        // Vulkan lets tan be off by its own few ulp; well within a texel of any tile.
        check(
            "spot zoom",
            i,
            Vec4::new(r[9].x, 0.0, 0.0, 0.0),
            Vec4::new(zoom, 0.0, 0.0, 0.0),
            1e-5,
        );
        // In or out of the cone: the same answer but within rounding of its edge.
        let u = sanitize_direction(d);
        let margin = (1.0 - u.z) - zoom * zoom * (1.0 + u.z);
        if margin.abs() > 1e-5 {
            assert_eq!(
                r[9].y == 1.0,
                in_cone(d, zoom),
                "case {i}: in_cone of {d:?} for zoom {zoom}"
            );
        }
    }
    println!("worst error / tolerance: {worst}");
}

const FACE_KERNEL: &str = r#"
@group(0) @binding(0) var<storage, read> dirs: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> faces: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&dirs) {
        return;
    }
    let at = dpsm_cube_face_of(dirs[i].xyz);
    faces[i] = vec4<f32>(f32(at.face), at.st, 0.0);
}
"#;

/// `dpsm_cube_face_of` inverts the face table: for face coordinates st inside each face (off
/// its edges, where two faces tie), the Rust `cube_face_direction` of (face, st) scaled by a
/// random length comes back as that face and st.
#[test]
fn wgsl_cube_face_of_inverts_the_face_directions() {
    let ctx = gpu();
    let mut rng = Rng(11);
    let mut cases = Vec::new();
    for face in 0..6 {
        for _ in 0..2000 {
            let st = Vec2::new(rng.f32(), rng.f32()) * 1.98 - 0.99;
            let d = dpsm::low_level::cube::cube_face_direction(face, st) * (0.01 + 100.0 * rng.f32());
            cases.push((face, st, d));
        }
    }
    let input: Vec<[f32; 4]> = cases.iter().map(|c| c.2.extend(0.0).to_array()).collect();
    let src = dpsm::wgsl::Composer::new()
        .import("dpsm::cube_face")
        .compose(FACE_KERNEL)
        .expect("the kernel composes");
    let bytes = dispatch(
        &ctx,
        &src,
        "main",
        &[bytemuck::cast_slice(&input)],
        (cases.len() * 16) as u64,
        cases.len() as u32,
        None,
    );
    let got: Vec<Vec4> = bytemuck::pod_collect_to_vec::<u8, [f32; 4]>(&bytes)
        .into_iter()
        .map(Vec4::from)
        .collect();
    for ((face, st, d), g) in cases.iter().zip(&got) {
        assert_eq!(g.x, *face as f32, "{d:?}: face {} instead of {face}", g.x);
        assert!(
            (Vec2::new(g.y, g.z) - *st).length() < 1e-5,
            "{d:?} on face {face}: st {:?} instead of {st:?}",
            (g.y, g.z)
        );
    }
}
