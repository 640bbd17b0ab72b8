//! The perspective spot baseline ([`SpotShadowMaps`], the spot map engines ship) against
//! geometry with known answers: a spot straight above a floor with a square occluder between
//! them, whose shadow on the floor is the occluder's central projection, a square; what the
//! map's texels store; receivers outside the map; and the inputs it refuses.

mod common;

use common::{dispatch, gpu, mesh_buffers, mesh_caster};
use dpsm::wgsl::{Bindings, Composer};
use dpsm::{
    BoundingSphere, ConfigProblem, LightKind, LightProblem, ShadowError, ShadowLight, ShadowSettings,
    ShadowTest, SpotMapConfig, SpotShadowMaps, SpotUpdateOptions,
};
use dpsm_bench::gpu::read_depths;
use dpsm_bench::scene::Mesh;
use glam::{Mat4, Vec2, Vec3};

const MAP: u32 = 512;
/// The light's height above the floor (y = 0), metres; it looks straight down.
const HEIGHT: f32 = 3.0;
/// The occluder's height: halfway, so its shadow is twice its size.
const OCCLUDER_Y: f32 = 1.5;
const NEAR: f32 = 0.05;

/// Every lookup at each point: the hard and PCF lookups of light 0 (texel-ray test), the PCF
/// lookup of light 1 (the same with a light radius: soft) and the hard lookup of light 2 (the
/// biased test).
const KERNEL: &str = r#"
@group(0) @binding(0) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> visibility: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&points) {
        return;
    }
    let p = points[i].xyz;
    let n = vec3<f32>(0.0, 1.0, 0.0);
    let turn = dpsm_ign(vec2<f32>(f32(i % 256u), f32(i / 256u)));
    visibility[i] = vec4<f32>(
        dpsm_spot_shadow_hard(0u, p, n),
        dpsm_spot_shadow_pcf(0u, p, n, turn),
        dpsm_spot_shadow_pcf(1u, p, n, turn),
        dpsm_spot_shadow_hard(2u, p, n),
    );
}
"#;

/// The scene of one cone: the light's `tan(outer_angle / 2)` sets the floor's square in the
/// map, `t · HEIGHT` metres across from the light's foot to each edge, and everything else is
/// placed in units of it, so every cone sees the same picture.
struct Setup {
    /// The floor square's half-side, metres: `t · HEIGHT`.
    half: f32,
    /// The shadow's centre on the floor (x, z), metres.
    centre: Vec2,
    /// The shadow's half-side on the floor, metres.
    shadow_half: f32,
    /// The occluder's turn about the vertical, radians.
    turn: f32,
    /// One map texel on the floor, metres: the floor is parallel to the map's image plane, so
    /// a texel, `2t / MAP` of the image plane at unit distance, spans `2t · HEIGHT / MAP`
    /// everywhere on it.
    texel: f32,
}

impl Setup {
    fn new(outer_angle: f32) -> Self {
        let t = (0.5 * outer_angle).tan();
        let half = t * HEIGHT;
        Self {
            half,
            centre: Vec2::new(0.2, -0.1) * half,
            shadow_half: 0.25 * half,
            turn: 30f32.to_radians(),
            texel: 2.0 * t * HEIGHT / MAP as f32,
        }
    }

    /// The occluder's scale from the floor: a floor point's ray from the light crosses the
    /// occluder's plane at this fraction of its offset from the light's foot.
    fn scale() -> f32 {
        (HEIGHT - OCCLUDER_Y) / HEIGHT
    }

    /// The occluder: a flat square at `OCCLUDER_Y`, turned by `turn` about the vertical, whose
    /// central projection from the light onto the floor is the shadow square.
    fn occluder(&self) -> (Mesh, Mat4) {
        let a = self.shadow_half * Self::scale();
        let mesh = Mesh::grid(Vec3::new(-a, 0.0, -a), Vec3::X * 2.0 * a, Vec3::Z * 2.0 * a, 4, 4);
        let c = self.centre * Self::scale();
        let model =
            Mat4::from_translation(Vec3::new(c.x, OCCLUDER_Y, c.y)) * Mat4::from_rotation_y(self.turn);
        (mesh, model)
    }

    /// The floor point `p` (x, z) in the shadow square's own frame: centred and turned back.
    fn in_shadow_frame(&self, p: Vec2) -> Vec2 {
        let o = p - self.centre;
        // The model turns the occluder by +turn about y, which takes x towards −z: undo it.
        let (s, c) = self.turn.sin_cos();
        Vec2::new(c * o.x - s * o.y, s * o.x + c * o.y)
    }

    /// Whether floor point `p` lies in the analytic shadow, and its distance from the shadow's
    /// boundary, metres.
    fn analytic(&self, p: Vec2) -> (bool, f32) {
        let q = self.in_shadow_frame(p).abs() - Vec2::splat(self.shadow_half);
        let inside = q.x < 0.0 && q.y < 0.0;
        let distance = if inside {
            -q.max_element()
        } else {
            q.max(Vec2::ZERO).length()
        };
        (inside, distance)
    }
}

fn spot(outer_angle: f32, settings: ShadowSettings) -> ShadowLight {
    ShadowLight {
        settings,
        ..ShadowLight::spot(Vec3::new(0.0, HEIGHT, 0.0), Vec3::NEG_Y, outer_angle, 25.0, MAP).unwrap()
    }
}

const PCF_RADIUS: f32 = 1.5;

fn texel_ray(light_radius: f32) -> ShadowSettings {
    ShadowSettings {
        test: ShadowTest::TexelRay,
        pcf_taps: 16,
        pcf_radius: PCF_RADIUS,
        light_radius,
    }
}

/// Draws the floor and the occluder (and a bounded box behind the light, which the culling
/// must skip) into three lights of one cone and checks the lookups at floor points over the
/// whole map against the analytic square, and the stored texels against the geometry.
fn follows_the_square(outer_angle_degrees: f32) {
    let outer_angle = outer_angle_degrees.to_radians();
    let s = Setup::new(outer_angle);
    let ctx = gpu();
    let mut maps = SpotShadowMaps::new(&ctx.device, &ctx.queue, SpotMapConfig::new(MAP, 3)).unwrap();
    // A light radius whose penumbra on the floor is 4 texels wide each side of the boundary:
    // at the occluder halfway, a sphere of radius R casts a penumbra R either side across the
    // ray, at most R / cos θ along the floor.
    let light_radius = 4.0 * s.texel;
    let biased = ShadowSettings {
        test: ShadowTest::Biased {
            depth_bias: 1.0,
            normal_bias: 0.0,
        },
        pcf_taps: 1,
        ..ShadowSettings::default()
    };
    for settings in [texel_ray(0.0), texel_ray(light_radius), biased] {
        maps.add_light(spot(outer_angle, settings)).unwrap();
    }
    let floor = Mesh::grid(
        Vec3::new(-1.1 * s.half, 0.0, -1.1 * s.half),
        Vec3::X * 2.2 * s.half,
        Vec3::Z * 2.2 * s.half,
        32,
        32,
    );
    let (occluder, occluder_model) = s.occluder();
    let behind = Mesh::cuboid(Vec3::splat(0.5), 0.25);
    let meshes = [&floor, &occluder, &behind];
    let buffers: Vec<_> = meshes.iter().map(|m| mesh_buffers(&ctx.device, m)).collect();
    let a = s.shadow_half * Setup::scale();
    let casters = [
        mesh_caster(&buffers[0].0, &buffers[0].1, &floor),
        dpsm::Caster {
            model: occluder_model,
            bounds: Some(BoundingSphere {
                center: Vec3::ZERO,
                radius: a * 2f32.sqrt(),
            }),
            ..mesh_caster(&buffers[1].0, &buffers[1].1, &occluder)
        },
        // A box 1 m above the light: behind it, never drawn.
        dpsm::Caster {
            model: Mat4::from_translation(Vec3::new(0.0, HEIGHT + 1.0, 0.0)),
            bounds: Some(BoundingSphere {
                center: Vec3::ZERO,
                radius: 0.75f32.sqrt() * 0.5,
            }),
            ..mesh_caster(&buffers[2].0, &buffers[2].1, &behind)
        },
    ];
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    let stats = maps
        .update(&mut encoder, &casters, SpotUpdateOptions::default())
        .unwrap();
    ctx.queue.submit([encoder.finish()]);
    assert_eq!(stats.hemispheres, 3, "a map per light: {stats:?}");
    assert_eq!(
        (stats.draws, stats.culled),
        (6, 3),
        "the box behind the lights is culled: {stats:?}"
    );

    // What the map stores: along each texel's centre ray (u right along light-space x, v down
    // along light-space y, t = tan(outer_angle / 2)) the occluder's plane at near / 1.5 where
    // the ray meets the occluder more than a texel inside its edge, the floor at near / 3
    // where it meets the floor more than a texel outside the occluder's shadow.
    let texels = read_depths(&ctx.device, &ctx.queue, maps.texture()).unwrap();
    let frame = spot(outer_angle, texel_ray(0.0)).frame;
    let t = (0.5 * outer_angle).tan();
    let (mut on_occluder, mut on_floor, mut worst) = (0, 0, 0.0f32);
    for j in 0..MAP {
        for i in 0..MAP {
            let x = (2.0 * (i as f32 + 0.5) / MAP as f32 - 1.0) * t;
            let y = (1.0 - 2.0 * (j as f32 + 0.5) / MAP as f32) * t;
            let d = frame.to_world(Vec3::new(x, y, 1.0));
            // d.y < 0 for every texel: the map looks straight down.
            let floor_hit = Vec3::new(0.0, HEIGHT, 0.0) + d * (HEIGHT / -d.y);
            let (shadowed, distance) = s.analytic(Vec2::new(floor_hit.x, floor_hit.z));
            let stored = texels[(j * MAP + i) as usize];
            let expected = if shadowed && distance > s.texel {
                on_occluder += 1;
                NEAR / (HEIGHT - OCCLUDER_Y)
            } else if !shadowed && distance > s.texel {
                on_floor += 1;
                NEAR / HEIGHT
            } else {
                continue;
            };
            worst = worst.max((stored - expected).abs() / expected);
        }
    }
    assert!(
        on_occluder > 10_000 && on_floor > 100_000,
        "{on_occluder} / {on_floor}"
    );
    assert!(
        worst < 1e-5,
        "{outer_angle_degrees}°: a texel stores {worst:e} (relative) off near / z"
    );

    // The lookups at floor points over the map's square.
    let n = 200;
    let points: Vec<[f32; 4]> = (0..n * n)
        .map(|k| {
            let (i, j) = (k % n, k / n);
            let x = (2.0 * (i as f32 + 0.5) / n as f32 - 1.0) * 0.98 * s.half;
            let z = (2.0 * (j as f32 + 0.5) / n as f32 - 1.0) * 0.98 * s.half;
            [x, 0.0, z, 1.0]
        })
        .collect();
    let src = Composer::new()
        .spot_shadows(Bindings::new(1, 0))
        .compose(KERNEL)
        .expect("the kernel composes");
    let bytes = dispatch(
        &ctx,
        &src,
        "main",
        &[bytemuck::cast_slice(&points)],
        (points.len() * 16) as u64,
        points.len() as u32,
        Some((maps.bind_group_layout(), maps.bind_group())),
    );
    let vis: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec(&bytes);
    let (mut shadowed, mut checked, mut biased_checked) = (0, 0, 0);
    let mut wrong = [0usize; 4];
    // The farthest from the boundary a hard lookup errs, texels.
    let mut worst = 0.0f32;
    for (p, v) in points.iter().zip(&vis) {
        let (inside, distance) = s.analytic(Vec2::new(p[0], p[2]));
        let texels = distance / s.texel;
        let expect = if inside { 0.0 } else { 1.0 };
        shadowed += inside as usize;
        if v[0] != expect {
            worst = worst.max(texels);
        }
        // Hard, texel-ray: right farther than 2 texels from the boundary.
        if texels > 2.0 {
            checked += 1;
            wrong[0] += (v[0] != expect) as usize;
        }
        // PCF: farther than its disk and 2 texels, every tap agrees.
        if texels > PCF_RADIUS + 2.0 {
            wrong[1] += (v[1] != expect) as usize;
        }
        // Soft: farther than the penumbra along the floor (the ray meets the floor at
        // cos θ = HEIGHT / distance) plus the PCF disk and 2 texels.
        let cos = HEIGHT / Vec3::new(p[0], HEIGHT, p[2]).length();
        if distance > light_radius / cos + (PCF_RADIUS + 2.0) * s.texel {
            wrong[2] += (v[2] != expect) as usize;
        }
        // Biased, one footprint of depth bias: right where the floor's slope across a texel
        // stays under a footprint (incidence under 45°, within HEIGHT of the light's foot).
        if texels > 2.0 && Vec2::new(p[0], p[2]).length() < HEIGHT {
            biased_checked += 1;
            wrong[3] += (v[3] != expect) as usize;
        }
    }
    println!(
        "{outer_angle_degrees}°: {shadowed} of {} points in the shadow, {checked} checked \
         ({biased_checked} biased); wrong: hard {}, pcf {}, soft {}, biased {}; hard errs up to \
         {worst:.2} texels from the boundary",
        points.len(),
        wrong[0],
        wrong[1],
        wrong[2],
        wrong[3]
    );
    // The shadow is a quarter of the square's side each way: a sixteenth of the points.
    assert!(shadowed > 2_000, "{shadowed}");
    assert!(biased_checked > 1_000, "{biased_checked}");
    assert_eq!(wrong, [0; 4], "{outer_angle_degrees}°: misclassified points");
}

#[test]
fn a_30_degree_spot_follows_the_analytic_square() {
    follows_the_square(30.0);
}

#[test]
fn a_90_degree_spot_follows_the_analytic_square() {
    follows_the_square(90.0);
}

#[test]
fn a_150_degree_spot_follows_the_analytic_square() {
    follows_the_square(150.0);
}

/// One hard and one PCF lookup of light 0 at each of `points`.
const LIT_KERNEL: &str = r#"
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
    visibility[i] = vec2<f32>(dpsm_spot_shadow_hard(0u, p, n), dpsm_spot_shadow_pcf(0u, p, n, 0.3));
}
"#;

#[test]
fn receivers_outside_the_map_are_lit() {
    // A 90° spot 3 m over the floor, range 10 m, under a plane at y = 2 that covers its whole
    // map: everything in the map below the plane is shadowed, and every receiver the map
    // does not hold must read lit, whatever the clamped edge texels say.
    let ctx = gpu();
    let mut maps = SpotShadowMaps::new(&ctx.device, &ctx.queue, SpotMapConfig::new(128, 1)).unwrap();
    let light = ShadowLight {
        settings: texel_ray(0.0),
        ..ShadowLight::spot(
            Vec3::new(0.0, HEIGHT, 0.0),
            Vec3::NEG_Y,
            90f32.to_radians(),
            10.0,
            128,
        )
        .unwrap()
    };
    maps.add_light(light).unwrap();
    // At y = 2 the map's square reaches 1 m from the axis; the plane reaches 5 m.
    let cover = Mesh::grid(Vec3::new(-5.0, 2.0, -5.0), Vec3::X * 10.0, Vec3::Z * 10.0, 8, 8);
    let (vb, ib) = mesh_buffers(&ctx.device, &cover);
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    maps.update(
        &mut encoder,
        &[mesh_caster(&vb, &ib, &cover)],
        SpotUpdateOptions::default(),
    )
    .unwrap();
    ctx.queue.submit([encoder.finish()]);
    let points: Vec<[f32; 4]> = [
        // In the map, under the plane: shadowed (the check that the plane is there).
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(2.5, 0.0, -2.5),
        // Outside the map's square: 3.5 m out at 3 m below the light (the square ends at 3 m),
        // and far out along the diagonal.
        Vec3::new(3.5, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -3.5),
        Vec3::new(4.0, 0.5, 4.0),
        // Behind the light, and level with it (l.z = 0).
        Vec3::new(0.0, 4.0, 0.0),
        Vec3::new(0.5, 3.5, -0.2),
        Vec3::new(1.0, HEIGHT, 0.0),
        // Straight down past the range (11 m away).
        Vec3::new(0.0, HEIGHT - 11.0, 0.0),
    ]
    .iter()
    .map(|p| [p.x, p.y, p.z, 1.0])
    .collect();
    let src = Composer::new()
        .spot_shadows(Bindings::new(1, 0))
        .compose(LIT_KERNEL)
        .expect("the kernel composes");
    let bytes = dispatch(
        &ctx,
        &src,
        "main",
        &[bytemuck::cast_slice(&points)],
        (points.len() * 8) as u64,
        points.len() as u32,
        Some((maps.bind_group_layout(), maps.bind_group())),
    );
    let vis: Vec<[f32; 2]> = bytemuck::pod_collect_to_vec(&bytes);
    assert_eq!(&vis[..2], &[[0.0, 0.0]; 2], "under the plane, in the map");
    for (p, v) in points.iter().zip(&vis).skip(2) {
        assert_eq!(*v, [1.0, 1.0], "{p:?} lies outside the map and must be lit");
    }
}

#[test]
fn unusable_configurations_and_lights_are_refused() {
    let ctx = gpu();
    let (device, queue) = (&ctx.device, &ctx.queue);
    let max_side = device.limits().max_texture_dimension_2d;
    for config in [
        SpotMapConfig::new(0, 2),
        SpotMapConfig::new(64, 0),
        SpotMapConfig::new(max_side + 1, 2),
        SpotMapConfig {
            near: 0.0,
            ..SpotMapConfig::new(64, 2)
        },
        SpotMapConfig {
            near: -1.0,
            ..SpotMapConfig::new(64, 2)
        },
        SpotMapConfig {
            near: f32::NAN,
            ..SpotMapConfig::new(64, 2)
        },
        SpotMapConfig {
            near: f32::INFINITY,
            ..SpotMapConfig::new(64, 2)
        },
    ] {
        let made = SpotShadowMaps::new(device, queue, config);
        assert!(
            matches!(
                made,
                Err(ShadowError::InvalidConfig(ConfigProblem::SpotMaps { .. }))
            ),
            "{config:?} was not refused"
        );
    }

    let mut maps = SpotShadowMaps::new(
        device,
        queue,
        SpotMapConfig {
            near: 0.5,
            ..SpotMapConfig::new(64, 2)
        },
    )
    .unwrap();
    let at = Vec3::new(0.0, 3.0, 0.0);
    let cone = |outer_angle: f32, range: f32| ShadowLight {
        kind: LightKind::Spot { outer_angle },
        ..ShadowLight::spot(at, Vec3::NEG_Y, 1.0, range, 64).unwrap()
    };
    let refusal = |maps: &mut SpotShadowMaps, light: ShadowLight| match maps.add_light(light) {
        Err(ShadowError::InvalidLight(problem)) => problem,
        other => panic!("{light:?} was not refused as a light: {other:?}"),
    };
    // A point light.
    assert_eq!(
        refusal(&mut maps, ShadowLight::new(at, 5.0, 64)),
        LightProblem::NotASpot
    );
    // Cones of π (a whole hemisphere) and just under it: a perspective map cannot hold them.
    let pi = std::f32::consts::PI;
    for angle in [pi, pi - 1e-3, 179.5f32.to_radians()] {
        assert_eq!(
            refusal(&mut maps, cone(angle, 5.0)),
            LightProblem::PerspectiveCone(angle)
        );
    }
    // A cone the light itself refuses, past π or not above 0.
    for angle in [pi + 0.1, 0.0, f32::NAN] {
        assert!(matches!(
            refusal(&mut maps, cone(angle, 5.0)),
            LightProblem::SpotAngle(_)
        ));
    }
    // A range that ends at or inside the 0.5 m near plane.
    for range in [0.5, 0.25] {
        assert_eq!(
            refusal(&mut maps, cone(1.0, range)),
            LightProblem::InsideNearPlane { range, near: 0.5 }
        );
    }
    // Nothing was taken: the first usable light gets slot 0, the second slot 1, a third none.
    let widest = SpotShadowMaps::MAX_OUTER_ANGLE;
    let id = maps.add_light(cone(widest, 5.0)).unwrap();
    assert_eq!(id.index(), 0);
    let second = maps.add_light(cone(1.0, 5.0)).unwrap();
    assert_eq!(second.index(), 1);
    assert!(matches!(
        maps.add_light(cone(1.0, 5.0)),
        Err(ShadowError::TooManyLights { max: 2 })
    ));
    // A refused update leaves the old light.
    for bad in [ShadowLight::new(at, 5.0, 64), cone(pi, 5.0), cone(1.0, 0.5)] {
        assert!(matches!(
            maps.update_light(id, bad),
            Err(ShadowError::InvalidLight(_))
        ));
    }
    assert_eq!(
        maps.light(id).map(|l| (l.kind, l.range)),
        Some((LightKind::Spot { outer_angle: widest }, 5.0))
    );
    // A removed light's handle names nothing.
    maps.remove_light(second).unwrap();
    assert!(maps.light(second).is_none());
    assert!(matches!(
        maps.remove_light(second),
        Err(ShadowError::UnknownLight(_))
    ));
    assert!(matches!(
        maps.update_light(second, cone(1.0, 5.0)),
        Err(ShadowError::UnknownLight(_))
    ));
}
