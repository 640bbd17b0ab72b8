//! Soft shadows from a spherical light against the analytic penumbra of a sphere over a plane.
//!
//! A light sphere of radius R at height H above a floor and an occluding sphere of radius a at
//! height h below it cast, on the floor, an umbra out to the external tangents of the two
//! spheres and a penumbra out to their internal tangents (circles, by symmetry). The lookups'
//! 10 %–90 % transition must lie inside [umbra, penumbra] widened by one filter footprint, for
//! the paraboloid and the cube alike; and it must be soft (a point light's edge is one filter
//! wide).

mod common;

use common::{dispatch, gpu};
use dpsm::wgsl::{Bindings, Composer};
use dpsm::{CubeConfig, CubePasses, CubeShadowMaps};
use dpsm::{ShadowConfig, ShadowLight, ShadowMaps, ShadowSettings};
use dpsm_bench::gpu::GpuContext;
use dpsm_bench::scene::{GpuScene, Scene};
use glam::Vec3;

const H: f32 = 3.0;
const R: f32 = 0.3;
const OCCLUDER_HEIGHT: f32 = 1.0;
const A: f32 = 0.5;
const TILE: u32 = 1024;
const PCF_RADIUS: f32 = 1.0;
const TAPS: u32 = 32;

const KERNEL: &str = r#"
@group(0) @binding(0) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> visibility: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&points) {
        return;
    }
    visibility[i] = LOOKUP(0u, points[i].xyz, vec3<f32>(0.0, 1.0, 0.0), dpsm_ign(vec2<f32>(f32(i % 97u), f32(i / 97u))));
}
"#;

fn scene() -> Scene {
    common::sphere_over_plane(A, Vec3::new(0.0, OCCLUDER_HEIGHT, 0.0))
}

/// Where the floor's umbra and penumbra end: the radii at which the external and the internal
/// common tangents of the light's and the occluder's circles (in a plane through the axis)
/// cross the floor.
fn analytic_radii() -> (f32, f32) {
    let (h, a) = (OCCLUDER_HEIGHT, A);
    // The homothety centres on the axis, and the tangent from each to the occluder.
    let crossing = |centre: f32| {
        let sin = a / (h - centre).abs();
        let tan = sin / (1.0 - sin * sin).sqrt();
        centre.abs() * tan
    };
    let external = (R * h - a * H) / (R - a);
    let internal = (a * H + R * h) / (a + R);
    (crossing(external), crossing(internal))
}

/// The visibility along the floor at radii `radii`, averaged over 16 azimuths, and the
/// texel footprint at the penumbra (metres).
fn profile(ctx: &GpuContext, cube: bool, light_radius: f32, radii: &[f32]) -> Vec<f32> {
    let settings = ShadowSettings {
        test: dpsm::ShadowTest::Biased {
            depth_bias: 1.5,
            normal_bias: 0.0,
        },
        pcf_taps: TAPS,
        pcf_radius: PCF_RADIUS,
        light_radius,
    };
    let light = ShadowLight {
        settings,
        ..ShadowLight::new(Vec3::new(0.0, H, 0.0), 10.0, TILE)
    };
    let scene = scene();
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let casters = gpu_scene.casters(&scene);
    let azimuths = 16;
    let points: Vec<[f32; 4]> = radii
        .iter()
        .flat_map(|r| {
            (0..azimuths).map(move |k| {
                let phi = (k as f32 + 0.25) * std::f32::consts::TAU / azimuths as f32;
                [r * phi.cos(), 0.0, r * phi.sin(), 1.0]
            })
        })
        .collect();
    let run = |source: String, group: (&wgpu::BindGroupLayout, &wgpu::BindGroup)| {
        let bytes = dispatch(
            ctx,
            &source,
            "main",
            &[bytemuck::cast_slice(&points)],
            (points.len() * 4) as u64,
            points.len() as u32,
            Some(group),
        );
        bytemuck::pod_collect_to_vec::<u8, f32>(&bytes)
    };
    let vis = if cube {
        let mut cubes = CubeShadowMaps::new(&ctx.device, &ctx.queue, CubeConfig::new(TILE, 1)).unwrap();
        cubes.add_light(light).unwrap();
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        cubes
            .update(
                &mut encoder,
                &casters,
                dpsm::CubeUpdateOptions {
                    passes: CubePasses::SixPasses,
                    ..Default::default()
                },
            )
            .unwrap();
        ctx.queue.submit([encoder.finish()]);
        let source = Composer::new()
            .cube_shadows(Bindings::new(1, 0))
            .compose(&KERNEL.replace("LOOKUP", "dpsm_cube_shadow_pcf"))
            .unwrap();
        run(source, (cubes.bind_group_layout(), cubes.bind_group()))
    } else {
        let mut shadows = ShadowMaps::new(
            &ctx.device,
            &ctx.queue,
            ShadowConfig {
                atlas_size: 2 * TILE,
                max_lights: 1,
                ..Default::default()
            },
        )
        .unwrap();
        shadows.add_light(light).unwrap();
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        shadows
            .update(&mut encoder, &casters, dpsm::UpdateOptions::default())
            .unwrap();
        ctx.queue.submit([encoder.finish()]);
        let source = Composer::new()
            .shadows(Bindings::new(1, 0))
            .compose(&KERNEL.replace("LOOKUP", "dpsm_shadow_pcf"))
            .unwrap();
        run(source, (shadows.bind_group_layout(), shadows.bind_group()))
    };
    vis.chunks(azimuths)
        .map(|c| c.iter().sum::<f32>() / azimuths as f32)
        .collect()
}

/// The first radius at which the profile reaches `level`.
fn crossing(radii: &[f32], vis: &[f32], level: f32) -> f32 {
    radii
        .iter()
        .zip(vis)
        .find(|(_, v)| **v >= level)
        .map_or(f32::INFINITY, |(r, _)| *r)
}

#[test]
fn the_penumbra_lies_between_the_analytic_umbra_and_penumbra() {
    let ctx = gpu();
    let (umbra, penumbra) = analytic_radii();
    // The point light's shadow edge: the tangent from the light's centre.
    let sin = A / (H - OCCLUDER_HEIGHT);
    let point_edge = H * sin / (1.0 - sin * sin).sqrt();
    assert!(umbra < point_edge && point_edge < penumbra);
    let radii: Vec<f32> = (0..400).map(|i| 0.2 + 1.2 * i as f32 / 400.0).collect();
    for cube in [false, true] {
        let name = if cube { "cube" } else { "paraboloid" };
        // One filter footprint at the penumbra: the smallest filter disk plus a texel, in
        // metres on the floor (a texel spans at most 4/M rad at the pole, the floor lies ~3 m
        // from the light and is nearly square to it there).
        let footprint = (PCF_RADIUS + 1.0) * 4.0 / TILE as f32 * (H * H + penumbra * penumbra).sqrt();
        let soft = profile(&ctx, cube, R, &radii);
        let (r10, r90) = (crossing(&radii, &soft, 0.1), crossing(&radii, &soft, 0.9));
        let hard = profile(&ctx, cube, 0.0, &radii);
        let (h10, h90) = (crossing(&radii, &hard, 0.1), crossing(&radii, &hard, 0.9));
        println!(
            "{name}: soft 10-90 % at {r10:.3}..{r90:.3} m, point light {h10:.3}..{h90:.3} m; analytic umbra {umbra:.3}, \
             point edge {point_edge:.3}, penumbra {penumbra:.3} m; footprint {footprint:.3} m"
        );
        assert!(
            r10 >= umbra - footprint && r90 <= penumbra + footprint,
            "{name}: 10-90 % transition {r10}..{r90} leaves [{umbra}, {penumbra}] ± {footprint}"
        );
        // Soft: several times the point light's transition, and around the point edge.
        assert!(
            r90 - r10 > 3.0 * (h90 - h10).max(footprint),
            "{name}: not soft: {r10}..{r90} against {h10}..{h90}"
        );
        assert!(
            r10 < point_edge && point_edge < r90,
            "{name}: the penumbra {r10}..{r90} misses the point edge {point_edge}"
        );
        // The point light's edge stays where the hard shadow's is.
        assert!((h10 - point_edge).abs() < 3.0 * footprint && (h90 - point_edge).abs() < 3.0 * footprint);
    }
}
