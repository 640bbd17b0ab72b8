//! The texel-ray test (`ShadowTest::TexelRay`, the default) needs no bias: a plane lit at any
//! elevation from 60° down to 2° shadows no point of itself, and a box resting on a floor
//! casts a shadow that starts at its contact, within one footprint, for the paraboloid and
//! both cubes. The truth is geometry: an empty plane is lit everywhere, and a floor point is
//! in the box's shadow when its segment to the light crosses the box.

mod common;

use common::{dispatch, gpu};
use dpsm::projection::{project, texel_angle};
use dpsm::{CubeConfig, CubeDepth, CubeShadowMaps, LightFrame, ShadowConfig, ShadowLight, ShadowMaps};
use dpsm::{ShadowSettings, ShadowTest};
use dpsm_bench::gpu::GpuContext;
use dpsm_bench::scene::{GpuScene, Mesh, Object, Scene};
use glam::{Mat4, Vec3};

/// Per point (position, normal as two `vec4`s): the hard and the 16-tap PCF visibility.
const KERNEL: &str = r#"
@group(0) @binding(0) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> visibility: array<vec2<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if 2u * i >= arrayLength(&points) {
        return;
    }
    let p = points[2u * i].xyz;
    let n = points[2u * i + 1u].xyz;
    let pixel = vec2<f32>(f32(i % 256u), f32(i / 256u));
    visibility[i] = vec2<f32>(HARD(0u, p, n), PCF(0u, p, n, dpsm_ign(pixel)));
}
"#;

const TILE: u32 = 512;

/// Which map a lookup reads.
#[derive(Clone, Copy, Debug)]
enum Method {
    Paraboloid,
    Cube(CubeDepth),
}

const METHODS: [Method; 3] = [
    Method::Paraboloid,
    Method::Cube(CubeDepth::Radial),
    Method::Cube(CubeDepth::Perspective { near: 0.05 }),
];

fn scene(meshes: Vec<Mesh>, objects: Vec<Object>) -> Scene {
    let mut s = common::sphere_over_plane(1.0, Vec3::ZERO);
    s.meshes = meshes;
    s.objects = objects;
    s
}

/// The hard and PCF visibility of `points` (position, normal) under one light at `light`
/// (range `range`, `settings`) over `scene`, through `method`'s map (512² paraboloid tiles, or
/// 512² cube faces).
fn visibility(
    ctx: &GpuContext,
    method: Method,
    scene: &Scene,
    light: Vec3,
    range: f32,
    settings: ShadowSettings,
    points: &[(Vec3, Vec3)],
) -> Vec<[f32; 2]> {
    let (device, queue) = (&ctx.device, &ctx.queue);
    let gpu_scene = GpuScene::upload(device, None, scene).unwrap();
    let casters = gpu_scene.casters(scene);
    let light = ShadowLight {
        settings,
        ..ShadowLight::new(light, range, TILE)
    };
    let words: Vec<[f32; 4]> = points
        .iter()
        .flat_map(|(p, n)| [p.extend(1.0).to_array(), n.extend(0.0).to_array()])
        .collect();
    let mut encoder = device.create_command_encoder(&Default::default());
    // The map, drawn; the kernel's lookups and where the map's resources bind.
    let (mut paraboloid, mut cube) = (None, None);
    let (composer, lookups) = match method {
        Method::Paraboloid => {
            let shadows = paraboloid.insert(
                ShadowMaps::new(
                    device,
                    queue,
                    ShadowConfig {
                        atlas_size: 1024,
                        max_lights: 1,
                        ..Default::default()
                    },
                )
                .unwrap(),
            );
            shadows.add_light(light).unwrap();
            shadows
                .update(&mut encoder, &casters, dpsm::UpdateOptions::default())
                .unwrap();
            let composer = dpsm::wgsl::Composer::new().shadows(dpsm::wgsl::Bindings::new(1, 0));
            (composer, ("dpsm_shadow_hard", "dpsm_shadow_pcf"))
        }
        Method::Cube(depth) => {
            let cubes = cube.insert(
                CubeShadowMaps::new(
                    device,
                    queue,
                    CubeConfig {
                        depth,
                        ..CubeConfig::new(TILE, 1)
                    },
                )
                .unwrap(),
            );
            cubes.add_light(light).unwrap();
            cubes
                .update(&mut encoder, &casters, dpsm::CubeUpdateOptions::default())
                .unwrap();
            let composer = dpsm::wgsl::Composer::new().cube_shadows(dpsm::wgsl::Bindings::new(1, 0));
            (composer, ("dpsm_cube_shadow_hard", "dpsm_cube_shadow_pcf"))
        }
    };
    queue.submit([encoder.finish()]);
    let resources = match (&paraboloid, &cube) {
        (Some(s), _) => (s.bind_group_layout(), s.bind_group()),
        (_, Some(c)) => (c.bind_group_layout(), c.bind_group()),
        _ => unreachable!("one map was made above"),
    };
    let src = composer
        .compose(&KERNEL.replace("HARD", lookups.0).replace("PCF", lookups.1))
        .unwrap();
    let bytes = dispatch(
        ctx,
        &src,
        "main",
        &[bytemuck::cast_slice(&words)],
        (points.len() * 8) as u64,
        points.len() as u32,
        Some(resources),
    );
    bytemuck::pod_collect_to_vec::<u8, f32>(&bytes)
        .chunks_exact(2)
        .map(|c| [c[0], c[1]])
        .collect()
}

/// One texel's angular size at `p` seen from `light` through `method`'s map (radians).
fn texel(method: Method, light: Vec3, p: Vec3) -> f32 {
    let d = (p - light).normalize();
    match method {
        Method::Paraboloid => {
            let (_, q) = project(LightFrame::new(light).direction(p));
            texel_angle(q, TILE, 1.0)
        }
        // A cube texel spans 2/N · cos(angle to the face axis) radians.
        Method::Cube(_) => 2.0 / TILE as f32 * d.abs().max_element(),
    }
}

fn settings(test: ShadowTest) -> ShadowSettings {
    ShadowSettings {
        test,
        ..Default::default()
    }
}

/// A light 1 m over an empty 120 m floor: floor points at elevations from 60° down to 2° in
/// eight directions. Nothing casts onto the floor but the floor, so each must be lit (above
/// 0.99: a comparison at a texel's centre may give its neighbours a weight of 1/256 of the
/// filter's subtexel precision), by the hard lookup and by PCF. (0.1's biased test, printed
/// beside, shadows some.)
#[test]
fn a_plane_lit_from_60_down_to_2_degrees_shadows_none_of_itself() {
    let ctx = gpu();
    let light = Vec3::new(0.0, 1.0, 0.0);
    let floor = Mesh::grid(
        Vec3::new(-60.0, 0.0, 60.0),
        Vec3::X * 120.0,
        Vec3::NEG_Z * 120.0,
        96,
        96,
    );
    let scene = scene(vec![floor], vec![common::plain_object(0, Mat4::IDENTITY)]);
    let mut points = Vec::new();
    for k in 0..8 {
        let azimuth = k as f32 * std::f32::consts::TAU / 8.0 + 0.1;
        let mut elevation: f32 = 60.0;
        while elevation >= 2.0 {
            let r = 1.0 / elevation.to_radians().tan();
            points.push((Vec3::new(r * azimuth.cos(), 0.0, r * azimuth.sin()), Vec3::Y));
            elevation -= 0.25;
        }
    }
    for method in METHODS {
        let count = |test| {
            let vis = visibility(&ctx, method, &scene, light, 40.0, settings(test), &points);
            let hard = vis.iter().filter(|v| v[0] < 0.99).count();
            let pcf = vis.iter().filter(|v| v[1] < 0.99).count();
            (hard, pcf)
        };
        let (hard, pcf) = count(ShadowTest::TexelRay);
        let (biased_hard, biased_pcf) = count(ShadowTest::BIASED);
        println!(
            "{method:?}: of {} lit floor points, the texel-ray test shadows {hard} (hard) and {pcf} (PCF); \
             0.1's biased test {biased_hard} and {biased_pcf}",
            points.len()
        );
        assert_eq!(hard, 0, "{method:?}: the hard lookup shadows the lit plane");
        assert_eq!(pcf, 0, "{method:?}: PCF shadows the lit plane");
    }
}

/// Whether the segment from `p` to `light` crosses the box `[lo, hi]` (slab test), past `p`.
fn blocked(p: Vec3, light: Vec3, lo: Vec3, hi: Vec3) -> bool {
    let d = light - p;
    let (mut t0, mut t1) = (1e-5f32, 1.0f32);
    for a in 0..3 {
        if d[a].abs() < 1e-12 {
            if p[a] < lo[a] || p[a] > hi[a] {
                return false;
            }
            continue;
        }
        let (u, v) = ((lo[a] - p[a]) / d[a], (hi[a] - p[a]) / d[a]);
        t0 = t0.max(u.min(v));
        t1 = t1.min(u.max(v));
    }
    t0 < t1
}

/// A slab 1 × 0.2 × 1 m resting on a floor, lit from 1 m up and 3 m aside: along three lines
/// across the floor through it, its shadow starts at its back edge within one texel footprint
/// (the footprint laid on the floor), the lit floor in front of it stays lit up to one
/// footprint from its front edge, and the shadow's far end follows its top edge within 1.5
/// footprints, for the hard lookup of every method. (0.1's normal offset lifts the receiver
/// over such a low caster: its figures are printed beside.)
#[test]
fn a_box_on_a_floor_casts_from_its_contact() {
    let ctx = gpu();
    let light = Vec3::new(-3.0, 1.0, 0.0);
    let (lo, hi) = (Vec3::new(-0.5, 0.0, -0.5), Vec3::new(0.5, 0.2, 0.5));
    let floor = Mesh::grid(
        Vec3::new(-6.0, 0.0, 6.0),
        Vec3::X * 12.0,
        Vec3::NEG_Z * 12.0,
        24,
        24,
    );
    let scene = scene(
        vec![floor, Mesh::cuboid(hi - lo, 0.25)],
        vec![
            common::plain_object(0, Mat4::IDENTITY),
            common::plain_object(1, Mat4::from_translation((lo + hi) * 0.5)),
        ],
    );
    let mut points = Vec::new();
    for z in [-0.3f32, 0.0, 0.3] {
        for i in 0..1200 {
            let x = -2.5 + 6.0 * (i as f32 + 0.5) / 1200.0;
            if x.abs() > 0.5 {
                points.push((Vec3::new(x, 0.0, z), Vec3::Y));
            }
        }
    }
    // Per lookup result: the points it shadows, and its worst mismatch (footprints) at the
    // contact (the back edge), the front edge and the shadow's far end behind the box's top
    // edge (where the segment to the light grazes it), each mismatch put at the nearest.
    let x_end = light.x + (hi.x - light.x) * light.y / (light.y - hi.y);
    let judge = |method: Method, vis: &[[f32; 2]]| {
        let (mut shadowed, mut worst) = (0, [0.0f32; 3]);
        for (k, &(p, _)) in points.iter().enumerate() {
            let got = vis[k][0] < 0.5;
            shadowed += got as usize;
            if blocked(p, light, lo, hi) == got {
                continue;
            }
            // The footprint laid on the floor: a texel's angle times the distance, over the
            // sine of the light's elevation there.
            let to_light = light - p;
            let footprint = texel(method, light, p) * to_light.length() / (to_light.y / to_light.length());
            let at = [(p.x - hi.x).abs(), (p.x - lo.x).abs(), (p.x - x_end).abs()];
            let nearest = (0..3).min_by(|&a, &b| at[a].total_cmp(&at[b])).unwrap_or(0);
            worst[nearest] = worst[nearest].max(at[nearest] / footprint);
        }
        (shadowed, worst)
    };
    for method in METHODS {
        let vis = visibility(
            &ctx,
            method,
            &scene,
            light,
            20.0,
            settings(ShadowTest::TexelRay),
            &points,
        );
        let biased = visibility(
            &ctx,
            method,
            &scene,
            light,
            20.0,
            settings(ShadowTest::BIASED),
            &points,
        );
        let (shadowed, [contact, front, end]) = judge(method, &vis);
        let (_, [biased_contact, biased_front, _]) = judge(method, &biased);
        println!(
            "{method:?}: {shadowed} of {} floor points shadowed; mismatches up to {contact:.2} \
             footprints from the contact, {front:.2} from the front edge, {end:.2} from the far \
             end (0.1's biased test: {biased_contact:.2} from the contact, {biased_front:.2} from \
             the front edge)",
            points.len()
        );
        assert!(shadowed > 500, "{method:?}: only {shadowed} points shadowed");
        assert!(
            contact <= 1.0,
            "{method:?}: the shadow starts {contact:.2} footprints from the contact"
        );
        assert!(
            front <= 1.0,
            "{method:?}: false shadow {front:.2} footprints in front of the box"
        );
        assert!(
            end <= 1.5,
            "{method:?}: the shadow's far end off by {end:.2} footprints"
        );
    }
}

/// A sphere deep in the umbra of a wide plate between it and a spherical light: a soft lookup
/// (PCSS, 32 taps) must keep it dark where its surface turns away, near its silhouette seen
/// from the light. There the receiver's tangent plane is steep, and a wide filter's taps on
/// one side meet it nearer the light than the plate; compared with that plane they read lit.
/// The plate (3 m wide, 0.6 m under the light) puts its umbra's edge 2.2 m out from the axis
/// at the sphere's height (similar triangles through the light's and the plate's edges), so
/// every tested point, within 0.5 m of the axis, sees none of the light. Taking such taps'
/// answer from the plane gave the paraboloid a mean of 0.176 and up to 0.53 here; compared
/// with the receiver's own distance (as 0.1's PCF taps were) a few grazing taps near 76° still
/// read lit (up to 0.07) until the floor at half the receiver's distance; now none do.
#[test]
fn a_curved_receiver_in_an_umbra_stays_dark_under_a_wide_soft_filter() {
    let ctx = gpu();
    let (light, radius) = (Vec3::new(0.0, 3.0, 0.0), 0.3);
    let (centre, a) = (Vec3::new(0.0, 0.8, 0.0), 0.5);
    let plate = Mesh::grid(Vec3::new(-1.5, 2.4, 1.5), Vec3::X * 3.0, Vec3::NEG_Z * 3.0, 4, 4);
    let scene = scene(
        vec![Mesh::sphere(a, 128, 64), plate],
        vec![
            common::plain_object(0, Mat4::from_translation(centre)),
            common::plain_object(1, Mat4::IDENTITY),
        ],
    );
    // Points where the normal makes 70°–89° with the direction to the light, all around.
    let mut points = Vec::new();
    let axis = (light - centre).normalize();
    for i in 0..20 {
        let theta = (70.0 + i as f32).to_radians();
        for k in 0..16 {
            let phi = k as f32 * std::f32::consts::TAU / 16.0;
            let side = Vec3::new(phi.cos(), 0.0, phi.sin());
            // The normal turned theta from the direction to the light's centre as seen from
            // the sphere's: close enough to the light's own angle at these distances.
            let n = (axis * theta.cos() + side * theta.sin()).normalize();
            points.push((centre + n * a, n));
        }
    }
    let soft = ShadowSettings {
        test: ShadowTest::TexelRay,
        pcf_taps: 32,
        pcf_radius: 1.0,
        light_radius: radius,
    };
    for method in METHODS {
        let vis = visibility(&ctx, method, &scene, light, 20.0, soft, &points);
        let worst = vis.iter().map(|v| v[1]).fold(0.0f32, f32::max);
        let mean = vis.iter().map(|v| v[1]).sum::<f32>() / vis.len() as f32;
        println!("{method:?}: soft visibility in the umbra: mean {mean:.4}, worst {worst:.4}");
        assert!(
            mean <= 0.005 && worst <= 0.02,
            "{method:?}: light leaks into the umbra: mean visibility {mean:.4}, up to {worst:.3}"
        );
    }
}

/// A wall whose plane passes 5 mm from the light, so every point of it is lit at a grazing
/// angle (N·L under 0.005), behind a plate across the gap at z = 0.5 m: the segment from the
/// light to a wall point at z crosses the plate's plane at x = 0.005 · 0.5 / z, inside the
/// plate, so every point past the plate is shadowed. The tested points lie past z = 2.2 m,
/// where the plate is less than a quarter of the way from the light: under the floor (half
/// the receiver's distance) of every tap whose ray meets the plane past half the receiver's
/// distance, and the nearer taps compare with the receiver's own distance. Without the floor
/// the normal term's height over the rays' tiny cosine outgrew the light's 5 mm height above
/// the plane, no hit shadowed the wall (Duck's terminator), and 162 of these 200 points read
/// lit on the paraboloid's hard lookup.
#[test]
fn a_grazing_wall_behind_a_plate_is_shadowed() {
    let ctx = gpu();
    let light = Vec3::new(0.0, 1.0, 0.0);
    let wall = Mesh::grid(Vec3::new(0.005, 0.0, -1.0), Vec3::Y * 2.0, Vec3::Z * 5.0, 4, 10);
    let plate = Mesh::grid(Vec3::new(-0.5, 0.0, 0.5), Vec3::X * 0.6, Vec3::Y * 2.0, 2, 4);
    let scene = scene(
        vec![wall, plate],
        vec![
            common::plain_object(0, Mat4::IDENTITY),
            common::plain_object(1, Mat4::IDENTITY),
        ],
    );
    let mut points = Vec::new();
    for i in 0..40 {
        for j in 0..5 {
            let z = 2.2 + 1.8 * i as f32 / 39.0;
            let y = 0.6 + 0.8 * j as f32 / 4.0;
            points.push((Vec3::new(0.005, y, z), Vec3::NEG_X));
        }
    }
    for method in METHODS {
        let vis = visibility(
            &ctx,
            method,
            &scene,
            light,
            20.0,
            settings(ShadowTest::TexelRay),
            &points,
        );
        let hard = vis.iter().filter(|v| v[0] >= 0.5).count();
        let pcf = vis.iter().filter(|v| v[1] >= 0.5).count();
        println!(
            "{method:?}: of {} grazing wall points behind the plate, {hard} read lit (hard), {pcf} (PCF)",
            points.len()
        );
        assert!(
            hard == 0 && pcf == 0,
            "{method:?}: {hard} (hard) and {pcf} (PCF) points lit behind the plate"
        );
    }
}
