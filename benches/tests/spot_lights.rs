//! Spot lights in the paraboloid atlas: a spot's one tile holds the ray cast texel for texel on
//! every update path (cones of 30° to 180°, beside a point light in the same atlas); its
//! lookups follow the analytic shadow of a square inside the cone and are lit outside it; its
//! casters are culled against the cone; bad spots are typed errors that change nothing. The
//! truth is geometry or the CPU ray cast (`dpsm_bench::raytrace`), never the GPU's output.

mod common;

use common::{dispatch, gpu};
use dpsm::projection::{self, spot_zoom, texel_center_q, unproject};
use dpsm::{LightKind, LightProblem, ShadowConfig, ShadowError, ShadowLight, ShadowMaps, UpdatePath};
use dpsm_bench::lighting::SpotCone;
use dpsm_bench::scene::{GpuScene, Mesh, Scene};
use glam::{Mat4, Vec3};

const TILE: u32 = 256;

/// The built-in `spots` scene's four spots (30°, 90°, 150°, 179°), a 180° spot turned
/// sideways and a point light, in one atlas.
fn spot_scene() -> Scene {
    let mut scene = Scene::builtin_named("spots", 1).expect("the spots scene exists");
    let mut wide = scene.lights[0];
    wide.position = Vec3::new(0.5, 1.8, 2.5);
    wide.cone = Some(SpotCone {
        direction: Vec3::new(-0.3, -0.2, -1.0),
        inner_angle: 2.5,
        outer_angle: std::f32::consts::PI,
    });
    scene.lights.push(wide);
    let mut point = scene.lights[0];
    point.position = Vec3::new(0.0, 2.5, 0.0);
    point.cone = None;
    scene.lights.push(point);
    scene
}

#[test]
fn a_spot_tile_is_the_ray_cast_texel_for_texel_on_every_path() {
    let ctx = gpu();
    let scene = spot_scene();
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let casters = gpu_scene.casters(&scene);
    let tracer = scene.ray_tracer();
    let mode = (dpsm::Coverage::Exact, dpsm::ExactOptions::default());
    let Some((atlas, _)) = common::paraboloid_atlas(&ctx, &scene.lights, &casters, mode, UpdatePath::PerMap)
    else {
        eprintln!("skipped: this device has no exact coverage");
        return;
    };
    // Every path draws the same bits (the direct tests, the records and the GPU-driven
    // vertex stage share one texel test).
    for path in [UpdatePath::Instanced, UpdatePath::GpuDriven] {
        if let Some((other, _)) = common::paraboloid_atlas(&ctx, &scene.lights, &casters, mode, path) {
            let differ = atlas.iter().zip(&other).filter(|(a, b)| a != b).count();
            assert_eq!(
                differ, 0,
                "{path:?} differs from the per-map path in {differ} texels"
            );
        }
    }
    // paraboloid_atlas's layout: lights in order, 256² tiles packed by the buddy allocator
    // in a 1024² atlas; read each spot's tile back where a ShadowMaps of the same lights puts it.
    let mut layout = ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        ShadowConfig {
            atlas_size: 1024,
            max_lights: scene.lights.len() as u32,
            ..Default::default()
        },
    )
    .unwrap();
    let (mut tested, mut hits, mut missing, mut spurious) = (0u64, 0u64, 0u64, 0u64);
    for l in &scene.lights {
        let light = l.shadow_light(TILE);
        let id = layout.add_light(light).unwrap();
        let tiles = layout.tiles(id).unwrap();
        assert_eq!(
            tiles.back.is_none(),
            light.is_spot(),
            "a spot has one tile, a point light two"
        );
        let s = light.tile_scale(layout.guard_scale());
        for (h, tile) in tiles.maps() {
            for y in 0..TILE {
                for x in 0..TILE {
                    let q = texel_center_q(x, y, TILE, s);
                    // A spot's tile holds its casters within the cone of its inscribed disk
                    // (its culling cone is wider); the corners past it are not promised.
                    if light.is_spot() && q.length() > s {
                        continue;
                    }
                    let dir = light.frame.to_world(unproject(q, h));
                    let stored =
                        f32::from_bits(atlas[((tile.y + y) * 1024 + tile.x + x) as usize]) * light.range;
                    let truth = tracer.nearest(light.frame.position, dir, light.range);
                    tested += 1;
                    match truth {
                        Some(t) => {
                            hits += 1;
                            if stored > t * (1.0 + 1e-3) + 1e-4 {
                                missing += 1;
                            } else if stored < t * (1.0 - 1e-3) - 1e-4 {
                                spurious += 1;
                            }
                        }
                        None if stored < light.range * (1.0 - 1e-4) => spurious += 1,
                        None => {}
                    }
                }
            }
        }
    }
    let wrong = (missing + spurious) as f64 / tested as f64;
    println!(
        "{tested} texels, {hits} hits: {missing} missing, {spurious} spurious ({:.4} %)",
        100.0 * wrong
    );
    assert!(
        hits > tested / 2,
        "the casters fill the tiles ({hits} of {tested})"
    );
    assert!(
        wrong < 1e-3,
        "{missing} missing + {spurious} spurious of {tested} texels"
    );
}

/// Per point (position, normal as two `vec4`s) the hard lookup of light 0.
const KERNEL: &str = r#"
@group(0) @binding(0) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> visibility: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if 2u * i >= arrayLength(&points) {
        return;
    }
    visibility[i] = dpsm_shadow_hard(0u, points[2u * i].xyz, points[2u * i + 1u].xyz);
}
"#;

/// A spot 3 m over a floor, aimed straight down, with a 1 m square occluder at 1.5 m; floor
/// points on a grid. Inside the cone a point is shadowed exactly when its segment to the light
/// crosses the square (its shadow is the square scaled ×2 about the spot's foot); outside the
/// cone every point reads lit, the ones under the square's shadow too (the square's shadow,
/// 2 m wide, is wider than the 30° cone's 1.6 m disk, which it darkens whole).
#[test]
fn spot_lookups_follow_the_analytic_shadow_inside_the_cone_and_are_lit_outside() {
    let ctx = gpu();
    let (device, queue) = (&ctx.device, &ctx.queue);
    let mut scene = common::sphere_over_plane(1.0, Vec3::ZERO);
    scene.meshes = vec![
        Mesh::grid(
            Vec3::new(-8.0, 0.0, 8.0),
            Vec3::X * 16.0,
            Vec3::NEG_Z * 16.0,
            32,
            32,
        ),
        Mesh::grid(Vec3::new(-0.5, 1.5, 0.5), Vec3::X, Vec3::NEG_Z, 4, 4),
    ];
    scene.objects = vec![
        common::plain_object(0, Mat4::IDENTITY),
        common::plain_object(1, Mat4::IDENTITY),
    ];
    let gpu_scene = GpuScene::upload(device, None, &scene).unwrap();
    let casters = gpu_scene.casters(&scene);
    let apex = Vec3::new(0.0, 3.0, 0.0);
    for degrees in [30.0f32, 90.0, 150.0, 180.0] {
        let outer = degrees.to_radians();
        let light = ShadowLight::spot(apex, Vec3::NEG_Y, outer, 20.0, 512).unwrap();
        let mut shadows = ShadowMaps::new(
            device,
            queue,
            ShadowConfig {
                atlas_size: 1024,
                max_lights: 1,
                ..Default::default()
            },
        )
        .unwrap();
        shadows.add_light(light).unwrap();
        let mut encoder = device.create_command_encoder(&Default::default());
        shadows
            .update(&mut encoder, &casters, dpsm::UpdateOptions::default())
            .unwrap();
        queue.submit([encoder.finish()]);
        let mut points = Vec::new();
        for j in 0..120 {
            for i in 0..120 {
                points.push(Vec3::new(
                    -3.0 + 0.05 * i as f32 + 0.013,
                    0.0,
                    -3.0 + 0.05 * j as f32 + 0.007,
                ));
            }
        }
        let words: Vec<[f32; 4]> = points
            .iter()
            .flat_map(|p| [p.extend(1.0).to_array(), [0.0, 1.0, 0.0, 0.0]])
            .collect();
        let src = dpsm::wgsl::Composer::new()
            .shadows(dpsm::wgsl::Bindings::new(1, 0))
            .compose(KERNEL)
            .unwrap();
        let bytes = dispatch(
            &ctx,
            &src,
            "main",
            &[bytemuck::cast_slice(&words)],
            (points.len() * 4) as u64,
            points.len() as u32,
            Some((shadows.bind_group_layout(), shadows.bind_group())),
        );
        let vis: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes);
        let zoom = spot_zoom(outer);
        let (mut inside, mut outside, mut wrong) = (0, 0, Vec::new());
        for (p, v) in points.iter().zip(&vis) {
            let d = light.frame.direction(*p);
            // The shadow's edge: |x|, |z| = 1 (the square ×2). Points within two texel
            // footprints of it (or of the cone's edge) may go either way.
            let (_, q) = projection::project(d);
            let footprint = projection::texel_angle(q, 512, zoom) * (*p - apex).length();
            let edge = (p.x.abs().max(p.z.abs()) - 1.0).abs();
            // The cone's edge: the angle off the axis against the half-angle, in metres.
            let cone_edge = (d.z.clamp(-1.0, 1.0).acos() - 0.5 * outer).abs() * (*p - apex).length();
            if edge < 2.0 * footprint || cone_edge < 4.0 * footprint {
                continue;
            }
            let in_cone = projection::in_cone(d, zoom);
            let shadowed = in_cone && p.x.abs() < 1.0 && p.z.abs() < 1.0;
            if in_cone {
                inside += 1;
            } else {
                outside += 1;
            }
            if (*v < 0.5) != shadowed {
                wrong.push((*p, *v, shadowed));
            }
        }
        println!(
            "{degrees}°: {inside} points in the cone, {outside} outside, {} wrong",
            wrong.len()
        );
        assert!(inside > 500, "{degrees}°: {inside}");
        if degrees < 60.0 {
            assert!(outside > 1000, "{degrees}°: {outside}");
        }
        assert!(wrong.is_empty(), "{degrees}°: {:?}", &wrong[..wrong.len().min(8)]);
    }
}

/// A caster beside the cone (inside the range, in the front hemisphere) is culled; one that
/// the cone reaches is drawn.
#[test]
fn casters_outside_the_cone_are_culled() {
    let ctx = gpu();
    let (device, queue) = (&ctx.device, &ctx.queue);
    let mut scene = common::sphere_over_plane(1.0, Vec3::ZERO);
    scene.meshes = vec![Mesh::sphere(0.3, 16, 8), Mesh::sphere(0.3, 16, 8)];
    scene.objects = vec![
        // 1 m below the light: on the axis.
        common::plain_object(0, Mat4::from_translation(Vec3::new(0.0, 2.0, 0.0))),
        // 45° off the axis, 1.4 m away: outside a 30° cone, inside a 120° one.
        common::plain_object(1, Mat4::from_translation(Vec3::new(1.0, 2.0, 0.0))),
    ];
    let gpu_scene = GpuScene::upload(device, None, &scene).unwrap();
    let casters = gpu_scene.casters(&scene);
    for (degrees, culled) in [(30.0f32, 1), (120.0, 0)] {
        let mut shadows = ShadowMaps::new(
            device,
            queue,
            ShadowConfig {
                atlas_size: 512,
                max_lights: 1,
                ..Default::default()
            },
        )
        .unwrap();
        let light = ShadowLight::spot(
            Vec3::new(0.0, 3.0, 0.0),
            Vec3::NEG_Y,
            degrees.to_radians(),
            10.0,
            256,
        )
        .unwrap();
        shadows.add_light(light).unwrap();
        let mut encoder = device.create_command_encoder(&Default::default());
        let stats = shadows
            .update(&mut encoder, &casters, dpsm::UpdateOptions::default())
            .unwrap();
        queue.submit([encoder.finish()]);
        assert_eq!(stats.hemispheres, 1, "a spot draws one map");
        assert_eq!(stats.culled, culled, "{degrees}°");
    }
}

#[test]
fn bad_spots_are_typed_errors_and_change_nothing() {
    let ctx = gpu();
    let p = Vec3::new(0.0, 2.0, 0.0);
    for dir in [
        Vec3::ZERO,
        Vec3::new(f32::NAN, -1.0, 0.0),
        Vec3::new(0.0, f32::INFINITY, 0.0),
    ] {
        assert!(matches!(
            ShadowLight::spot(p, dir, 1.0, 10.0, 256),
            Err(ShadowError::InvalidLight(LightProblem::SpotDirection(_)))
        ));
    }
    for angle in [0.0, -1.0, 3.2, f32::NAN, f32::INFINITY] {
        assert!(matches!(
            ShadowLight::spot(p, Vec3::NEG_Y, angle, 10.0, 256),
            Err(ShadowError::InvalidLight(LightProblem::SpotAngle(_)))
        ));
    }
    // π itself is a hemisphere, and allowed.
    assert!(ShadowLight::spot(p, Vec3::NEG_Y, std::f32::consts::PI, 10.0, 256).is_ok());
    let mut shadows = ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        ShadowConfig {
            atlas_size: 512,
            max_lights: 2,
            ..Default::default()
        },
    )
    .unwrap();
    let point = shadows.add_light(ShadowLight::new(p, 10.0, 256)).unwrap();
    let before = (shadows.light(point).copied(), shadows.tiles(point));
    // A spot built past the constructor's checks is refused by the shadow maps too.
    let bad = ShadowLight {
        kind: LightKind::Spot { outer_angle: 4.0 },
        ..ShadowLight::new(p, 10.0, 256)
    };
    assert!(matches!(
        shadows.add_light(bad),
        Err(ShadowError::InvalidLight(LightProblem::SpotAngle(_)))
    ));
    assert!(matches!(
        shadows.update_light(point, bad),
        Err(ShadowError::InvalidLight(LightProblem::SpotAngle(_)))
    ));
    assert_eq!((shadows.light(point).copied(), shadows.tiles(point)), before);
    assert_eq!(shadows.light_ids().len(), 1);
    // Point to spot frees the back tile, which another spot then takes.
    let spot = ShadowLight::spot(p, Vec3::NEG_Y, 1.0, 10.0, 256).unwrap();
    shadows.update_light(point, spot).unwrap();
    let t = shadows.tiles(point).unwrap();
    assert_eq!((t.back, t.texels()), (None, 256 * 256));
    let second = shadows.add_light(spot).unwrap();
    assert_eq!(shadows.tiles(second).unwrap().texels(), 256 * 256);
    shadows.remove_light(second).unwrap();
    // And back: two tiles again.
    shadows
        .update_light(point, ShadowLight::new(p, 10.0, 256))
        .unwrap();
    assert!(shadows.tiles(point).unwrap().back.is_some());
}

/// The cone's bounding sphere (what the tiers size a spot's tile on) holds the cone: the apex,
/// the rim of the cap and points throughout the sector, for narrow and wide cones.
#[test]
fn a_spot_bounding_sphere_holds_its_cone() {
    let mut rng = common::Rng(7);
    for degrees in [10.0f32, 30.0, 60.0, 89.0, 90.0, 91.0, 120.0, 179.0, 180.0] {
        let light = ShadowLight::spot(
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(0.3, -1.0, 0.2),
            degrees.to_radians(),
            5.0,
            64,
        )
        .unwrap();
        let (c, r) = light.bounding_sphere();
        let half = 0.5 * degrees.to_radians();
        assert!(r <= light.range * 1.0001, "{degrees}°: {r}");
        for _ in 0..2000 {
            // A random point of the sector: a direction within the half-angle, a distance.
            let u = rng.unit();
            let polar = half * rng.f32();
            let local = Vec3::new(u.x, u.y, 0.0).normalize_or(Vec3::X) * polar.sin() + Vec3::Z * polar.cos();
            let p = light.frame.position + light.frame.to_world(local) * light.range * rng.f32().sqrt();
            assert!(
                p.distance(c) <= r * 1.0001 + 1e-5,
                "{degrees}°: {p} outside ({c}, {r})"
            );
        }
        let rim =
            light.frame.position + light.frame.to_world(Vec3::new(half.sin(), 0.0, half.cos())) * light.range;
        assert!(rim.distance(c) <= r * 1.0001 + 1e-5, "{degrees}°: rim");
        // Tight enough to matter for narrow cones.
        if degrees <= 60.0 {
            assert!(r < 0.6 * light.range, "{degrees}°: {r}");
        }
    }
}
