//! A sphere between a point light and a plane: the shadow boundary on the plane is the conic
//! where the cone from the light tangent to the sphere meets the plane. The rendered shadow
//! must follow it within 1.5 texel footprints, wherever the shadow falls in the light's map.

mod common;

use common::{dispatch, gpu};
use dpsm::projection::{project, texel_angle};
use dpsm::{LightFrame, ShadowConfig, ShadowLight, ShadowMaps, ShadowSettings};
use dpsm_bench::scene::{GpuScene, Mesh, Object, Scene};
use glam::{Mat4, Vec3};

/// `kernel` with the paraboloid lookups bound at group 1.
fn shadow_wgsl(kernel: &str) -> String {
    dpsm::wgsl::Composer::new()
        .shadows(dpsm::wgsl::Bindings::new(1, 0))
        .compose(kernel)
        .expect("the kernel composes")
}

const KERNEL: &str = r#"
@group(0) @binding(0) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> visibility: array<vec2<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&points) {
        return;
    }
    let p = points[i].xyz;
    let n = vec3<f32>(0.0, 1.0, 0.0);
    visibility[i] = vec2<f32>(dpsm_shadow_hard(0u, p, n), dpsm_shadow_pcf(0u, p, n, dpsm_ign(vec2<f32>(f32(i % 256u), f32(i / 256u)))));
}
"#;

const LIGHT: Vec3 = Vec3::new(0.0, 3.0, 0.0);
const CENTRE: Vec3 = Vec3::new(0.3, 1.5, 0.45);
const RADIUS: f32 = 0.6;
const TILE: u32 = 512;
const PCF_RADIUS: f32 = 3.0;

struct Outcome {
    points: usize,
    shadowed: usize,
    mismatches: usize,
    worst_texels: f32,
    /// Points farther than the PCF disk (plus 1.5 texels) from the boundary whose filtered
    /// visibility is not the analytic 0 or 1.
    pcf_wrong: usize,
}

fn scene() -> Scene {
    common::sphere_over_plane(RADIUS, CENTRE)
}

fn run(frame: LightFrame, test: dpsm::ShadowTest) -> Outcome {
    let ctx = gpu();
    let mut shadows = ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        ShadowConfig {
            atlas_size: 1024,
            max_lights: 1,
            ..Default::default()
        },
    )
    .unwrap();
    // The texel-ray test (the default) needs nothing; the biased one gets no normal offset,
    // which would move the receiver off the plane and the boundary with it, and a depth bias
    // that keeps the plane from shadowing itself (its slope over the shadow is below tan 42°,
    // under one footprint of depth per texel).
    shadows
        .add_light(ShadowLight {
            frame,
            range: 10.0,
            tile_size: TILE,
            settings: ShadowSettings {
                test,
                pcf_taps: 16,
                pcf_radius: PCF_RADIUS,
                light_radius: 0.0,
            },
            kind: dpsm::LightKind::Point,
        })
        .unwrap();
    let scene = scene();
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    shadows
        .update(
            &mut encoder,
            &gpu_scene.casters(&scene),
            dpsm::UpdateOptions::default(),
        )
        .unwrap();
    ctx.queue.submit([encoder.finish()]);

    let n = 256;
    let mut points = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            let x = -2.0 + 5.0 * (i as f32 + 0.5) / n as f32;
            let z = -2.0 + 5.5 * (j as f32 + 0.5) / n as f32;
            points.push([x, 0.0, z, 1.0f32]);
        }
    }
    let src = shadow_wgsl(KERNEL);
    let bytes = dispatch(
        &ctx,
        &src,
        "main",
        &[bytemuck::cast_slice(&points)],
        (points.len() * 8) as u64,
        points.len() as u32,
        Some((shadows.bind_group_layout(), shadows.bind_group())),
    );
    let vis: Vec<[f32; 2]> = bytemuck::pod_collect_to_vec::<u8, f32>(&bytes)
        .chunks_exact(2)
        .map(|c| [c[0], c[1]])
        .collect();

    // The tangent cone: a floor point is in shadow when its direction from the light is within
    // asin(R / |C − L|) of the direction to the centre.
    let axis = (CENTRE - LIGHT).normalize();
    let half_angle = (RADIUS / CENTRE.distance(LIGHT)).asin();
    let mut out = Outcome {
        points: points.len(),
        shadowed: 0,
        mismatches: 0,
        worst_texels: 0.0,
        pcf_wrong: 0,
    };
    let tile_scale = shadows.guard_scale();
    for (p, v) in points.iter().zip(&vis) {
        let p = Vec3::new(p[0], p[1], p[2]);
        let dir = (p - LIGHT).normalize();
        let off_axis = dir.cross(axis).length().atan2(dir.dot(axis));
        let truth_shadowed = off_axis < half_angle;
        let shadowed = v[0] < 0.5;
        out.shadowed += shadowed as usize;
        let (_, q) = project(frame.direction(p));
        let texels_from_boundary = (off_axis - half_angle).abs() / texel_angle(q, TILE, tile_scale);
        if truth_shadowed != shadowed {
            out.mismatches += 1;
            out.worst_texels = out.worst_texels.max(texels_from_boundary);
        }
        let expected = if truth_shadowed { 0.0 } else { 1.0 };
        if texels_from_boundary > PCF_RADIUS + 1.5 && (v[1] - expected).abs() > 0.02 {
            out.pcf_wrong += 1;
        }
    }
    out
}

fn check(name: &str, o: Outcome) {
    println!(
        "{name}: {} points, {} shadowed, {} off the analytic boundary, worst {:.2} texels, \
         {} wrong PCF values away from the boundary",
        o.points, o.shadowed, o.mismatches, o.worst_texels, o.pcf_wrong
    );
    // The cone covers thousands of grid points; a blank or all-dark map would fail here.
    assert!(o.shadowed > 5_000, "{name}: only {} shadowed points", o.shadowed);
    assert!(
        o.worst_texels <= 1.5,
        "{name}: boundary off by {:.2} texel footprints",
        o.worst_texels
    );
    // PCF (whose taps near the seam read the other hemisphere) neither leaks light into the
    // umbra nor darkness into the lit plane.
    assert_eq!(
        o.pcf_wrong, 0,
        "{name}: filtered shadow wrong away from the boundary"
    );
}

#[test]
fn shadow_in_the_front_hemisphere() {
    // Default orientation: the front hemisphere looks down at the plane.
    check("front", run(LightFrame::new(LIGHT), dpsm::ShadowTest::TexelRay));
}

#[test]
fn shadow_in_the_back_hemisphere() {
    check(
        "back",
        run(LightFrame::looking(LIGHT, Vec3::Y), dpsm::ShadowTest::TexelRay),
    );
}

#[test]
fn shadow_across_the_seam() {
    // Front hemisphere towards +X: the seam plane x = 0 cuts the sphere off-centre, so the
    // shadow's boundary crosses the seam obliquely on the plane.
    check(
        "seam",
        run(LightFrame::looking(LIGHT, Vec3::X), dpsm::ShadowTest::TexelRay),
    );
}

/// 0.1's biased test (no normal offset, a depth bias of 1.5 footprints) follows the conic too.
#[test]
fn biased_shadow_follows_the_conic() {
    let biased = dpsm::ShadowTest::Biased {
        depth_bias: 1.5,
        normal_bias: 0.0,
    };
    check("biased, front", run(LightFrame::new(LIGHT), biased));
    check("biased, seam", run(LightFrame::looking(LIGHT, Vec3::X), biased));
}

const TAP_KERNEL: &str = r#"
@group(0) @binding(0) var<storage, read> taps: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> result: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&taps) {
        return;
    }
    let t = taps[i];
    result[i] = dpsm_tap(dpsm_lights[0], u32(t.x), t.yz, t.w);
}
"#;

#[test]
fn taps_past_the_rim_read_the_other_hemisphere() {
    // A small box only in the direction that front coordinates q = (1.3, 0) name: past the
    // front rim, it lies in the back hemisphere, at |q| = 1 / 1.3 there.
    let ctx = gpu();
    let mut shadows = ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        ShadowConfig {
            atlas_size: 512,
            max_lights: 1,
            ..Default::default()
        },
    )
    .unwrap();
    let frame = LightFrame::new(LIGHT);
    shadows.add_light(ShadowLight::new(LIGHT, 10.0, 256)).unwrap();
    let q_out = glam::Vec2::new(1.3, 0.0);
    let dir_light = dpsm::projection::unproject(q_out, dpsm::Hemisphere::Front);
    assert!(dir_light.z < 0.0);
    let box_centre = LIGHT + frame.to_world(dir_light) * 1.0;
    let scene = Scene {
        meshes: vec![Mesh::cuboid(Vec3::splat(0.2), 0.05)],
        objects: vec![Object {
            mesh: 0,
            model: Mat4::from_translation(box_centre),
            albedo: Vec3::ONE,
            shininess: 1.0,
            metallic: 0.0,
            roughness: 0.5,
            texture: None,
            faces: dpsm::Faces::Both,
            mask: None,
        }],
        ..scene()
    };
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    shadows
        .update(
            &mut encoder,
            &gpu_scene.casters(&scene),
            dpsm::UpdateOptions::default(),
        )
        .unwrap();
    ctx.queue.submit([encoder.finish()]);
    let q_back = dpsm::projection::project_in(dir_light, dpsm::Hemisphere::Back);
    // (hemisphere, q.x, q.y, reference depth): a receiver 5 m out along each direction.
    let taps: Vec<[f32; 4]> = vec![
        [0.0, q_out.x, q_out.y, 0.5],
        [1.0, q_back.x, q_back.y, 0.5],
        [0.0, -q_out.x, q_out.y, 0.5],
        // Just inside the front rim, on the box's side: no box there.
        [0.0, 0.99, 0.0, 0.5],
    ];
    let src = shadow_wgsl(TAP_KERNEL);
    let bytes = dispatch(
        &ctx,
        &src,
        "main",
        &[bytemuck::cast_slice(&taps)],
        16,
        4,
        Some((shadows.bind_group_layout(), shadows.bind_group())),
    );
    let v: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes);
    assert_eq!(v[1], 0.0, "the box is in the back tile: {v:?}");
    assert_eq!(
        v[0], 0.0,
        "a front tap past the rim must read the back tile: {v:?}"
    );
    assert_eq!(v[2], 1.0, "the opposite direction is empty: {v:?}");
    assert_eq!(v[3], 1.0, "inside the front rim nothing is drawn: {v:?}");
}

const CUBE_KERNEL: &str = r#"
@group(0) @binding(0) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> visibility: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&points) {
        return;
    }
    visibility[i] = dpsm_cube_shadow_hard(0u, points[i].xyz, vec3<f32>(0.0, 1.0, 0.0));
}
"#;

#[test]
fn cube_baseline_follows_the_same_conic() {
    cube_follows_the_conic(dpsm::CubeDepth::Radial);
}

#[test]
fn perspective_cube_follows_the_same_conic() {
    // The near plane well inside the nearest caster (the sphere, 2 m away): nothing clipped.
    cube_follows_the_conic(dpsm::CubeDepth::Perspective { near: 0.05 });
}

/// The cube of `depth` shadows the floor under the sphere within 1.5 texels of the conic.
fn cube_follows_the_conic(depth: dpsm::CubeDepth) {
    use dpsm::{CubeConfig, CubeShadowMaps};
    let ctx = gpu();
    let face = 512;
    let mut cubes = CubeShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        CubeConfig {
            depth,
            ..CubeConfig::new(face, 2)
        },
    )
    .unwrap();
    let light = ShadowLight {
        settings: ShadowSettings {
            test: dpsm::ShadowTest::TexelRay,
            pcf_taps: 1,
            pcf_radius: 0.0,
            light_radius: 0.0,
        },
        ..ShadowLight::new(LIGHT, 10.0, face)
    };
    cubes.add_light(light).unwrap();
    let scene = scene();
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    let stats = cubes
        .update(
            &mut encoder,
            &gpu_scene.casters(&scene),
            dpsm::CubeUpdateOptions {
                passes: dpsm::CubePasses::SixPasses,
                ..Default::default()
            },
        )
        .unwrap();
    ctx.queue.submit([encoder.finish()]);
    assert_eq!(stats.hemispheres, 6, "six faces for one light");

    let n = 256;
    let points: Vec<[f32; 4]> = (0..n * n)
        .map(|k| {
            let (i, j) = (k % n, k / n);
            [
                -2.0 + 5.0 * (i as f32 + 0.5) / n as f32,
                0.0,
                -2.0 + 5.5 * (j as f32 + 0.5) / n as f32,
                1.0,
            ]
        })
        .collect();
    let src = dpsm::wgsl::Composer::new()
        .cube_shadows(dpsm::wgsl::Bindings::new(1, 0))
        .compose(CUBE_KERNEL)
        .expect("the kernel composes");
    let bytes = dispatch(
        &ctx,
        &src,
        "main",
        &[bytemuck::cast_slice(&points)],
        (points.len() * 4) as u64,
        points.len() as u32,
        Some((cubes.bind_group_layout(), cubes.bind_group())),
    );
    let vis: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes);
    let axis = (CENTRE - LIGHT).normalize();
    let half_angle = (RADIUS / CENTRE.distance(LIGHT)).asin();
    let (mut shadowed, mut worst) = (0, 0.0f32);
    for (p, v) in points.iter().zip(&vis) {
        let dir = (Vec3::new(p[0], p[1], p[2]) - LIGHT).normalize();
        let off_axis = dir.cross(axis).length().atan2(dir.dot(axis));
        shadowed += (*v < 0.5) as usize;
        if (off_axis < half_angle) != (*v < 0.5) {
            // A cube texel spans 2/N · cos(angle to the face axis) radians.
            let texel = 2.0 / face as f32 * dir.abs().max_element();
            worst = worst.max((off_axis - half_angle).abs() / texel);
        }
    }
    println!("cube {depth:?}: {shadowed} shadowed, worst {worst:.2} texels off the conic");
    assert!(shadowed > 5_000);
    assert!(worst <= 1.5, "cube boundary off by {worst:.2} texels");
}
