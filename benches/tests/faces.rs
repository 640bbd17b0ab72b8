//! Casting from the faces that face the light ([`dpsm::Faces`]): a triangle whose front looks
//! away from the light casts nothing in every pass and update path, whichever way its winding,
//! front-face convention and model matrix combine; and a closed mesh casts the same shadow
//! from its light-facing faces alone, at less than half the work.

mod common;

use common::{gpu, mesh_buffers, mesh_caster, paraboloid_atlas};
use dpsm::{Caster, Coverage, CubeConfig, CubeDepth, CubePasses, CubeShadowMaps};
use dpsm::{ExactOptions, Faces, ShadowLight, UpdatePath};
use dpsm_bench::lighting::{PointLight, Vertex};
use dpsm_bench::scene::{GpuScene, Mesh, Scene};
use glam::{Mat4, Vec3};

const PATHS: [UpdatePath; 3] = [UpdatePath::PerMap, UpdatePath::Instanced, UpdatePath::GpuDriven];

/// A light at the origin (range 5 m), as the scene side describes one.
fn light_at_origin() -> PointLight {
    PointLight {
        position: Vec3::ZERO,
        color: Vec3::ONE,
        intensity: 1.0,
        range: 5.0,
        shadow: None,
        cone: None,
    }
}

/// One triangle 1 m in front of the light (z = 1), wound counter-clockwise seen from +z: its
/// counter-clockwise front looks away from the light at the origin.
const AWAY: [[f32; 3]; 3] = [[-0.5, -0.5, 1.0], [0.5, -0.5, 1.0], [0.0, 0.5, 1.0]];

/// The cases: the corners' order, the caster's `Faces`, its model matrix, and whether the
/// front (as that combination defines it) faces the light, worked out by hand: reversing the
/// corners, calling clockwise the front, or mirroring the model (x → −x keeps the triangle at
/// z = 1 but flips its winding) each turn the front towards the light once.
fn cases() -> Vec<(&'static str, bool, Faces, Mat4, bool)> {
    let ccw = Faces::FacingLight(wgpu::FrontFace::Ccw);
    let cw = Faces::FacingLight(wgpu::FrontFace::Cw);
    let mirror = Mat4::from_scale(Vec3::new(-1.0, 1.0, 1.0));
    vec![
        ("ccw front facing away", false, ccw, Mat4::IDENTITY, false),
        ("reversed corners", true, ccw, Mat4::IDENTITY, true),
        ("clockwise front", false, cw, Mat4::IDENTITY, true),
        ("mirrored model", false, ccw, mirror, false),
        ("mirrored, reversed", true, ccw, mirror, true),
        ("mirrored, clockwise front", false, cw, mirror, true),
    ]
}

/// [`AWAY`] as a one-triangle mesh, its corners in reverse order where `reversed`.
fn triangle(reversed: bool) -> Mesh {
    let mut corners = AWAY;
    if reversed {
        corners.swap(1, 2);
    }
    Mesh {
        vertices: corners
            .iter()
            .map(|&position| Vertex {
                position,
                ..Default::default()
            })
            .collect(),
        indices: vec![0, 1, 2],
    }
}

/// The cube faces of a light at the origin over `casters` (`None` where the backend cannot
/// read cube faces back or lacks the passes).
fn cube_faces(
    ctx: &dpsm_bench::gpu::GpuContext,
    depth: CubeDepth,
    passes: CubePasses,
    casters: &[Caster],
) -> Option<Vec<u32>> {
    // GL cannot read a cube array back through a 2D-array view (tests/engine_cube.rs).
    let readable = ctx.device.adapter_info().backend != wgpu::Backend::Gl;
    if !readable || passes == CubePasses::Multiview && !CubeShadowMaps::multiview_supported(&ctx.device) {
        return None;
    }
    // Multiview was checked above: any error here is a bug, not a missing capability.
    let mut cubes = CubeShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        CubeConfig {
            depth,
            ..CubeConfig::new(64, 1)
        },
    )
    .expect("the cube maps could not be made");
    cubes.add_light(ShadowLight::new(Vec3::ZERO, 5.0, 64)).unwrap();
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    let options = dpsm::CubeUpdateOptions {
        passes,
        ..Default::default()
    };
    cubes.update(&mut encoder, casters, options).unwrap();
    ctx.queue.submit([encoder.finish()]);
    let texels = dpsm_bench::gpu::read_depths(&ctx.device, &ctx.queue, cubes.texture())
        .expect("reading the cube faces back");
    Some(texels.iter().map(|d| d.to_bits()).collect())
}

#[test]
fn a_triangle_casts_only_where_its_front_faces_the_light() {
    let ctx = gpu();
    let lights = [light_at_origin()];
    let mut checked = 0;
    for (name, reversed, faces, model, casts) in cases() {
        let mesh = triangle(reversed);
        let (vb, ib) = mesh_buffers(&ctx.device, &mesh);
        let caster = |faces| Caster {
            faces,
            model,
            ..mesh_caster(&vb, &ib, &mesh)
        };
        let culled = [caster(faces)];
        let both = [caster(Faces::Both)];
        for coverage in [Coverage::Exact, Coverage::Raster] {
            for path in PATHS {
                let mode = (coverage, ExactOptions::default());
                let Some((empty, _)) = paraboloid_atlas(&ctx, &lights, &[], mode, path) else {
                    eprintln!("{coverage:?} on {path:?} is not supported here: skipped");
                    continue;
                };
                let (two_sided, _) = paraboloid_atlas(&ctx, &lights, &both, mode, path).unwrap();
                let (got, _) = paraboloid_atlas(&ctx, &lights, &culled, mode, path).unwrap();
                let drawn = two_sided.iter().zip(&empty).filter(|(a, b)| a != b).count();
                // The triangle covers about 0.3 sr of the front tile's 256².
                assert!(
                    drawn > 1000,
                    "{name}, {coverage:?}, {path:?}: only {drawn} texels"
                );
                let want = if casts { &two_sided } else { &empty };
                let differ = got.iter().zip(want).filter(|(a, b)| a != b).count();
                assert_eq!(
                    differ,
                    0,
                    "{name}, {coverage:?}, {path:?}: {differ} texels differ from the {} atlas",
                    if casts { "two-sided" } else { "empty" }
                );
                checked += 1;
            }
        }
        for depth in [CubeDepth::Radial, CubeDepth::Perspective { near: 0.05 }] {
            for passes in [CubePasses::SixPasses, CubePasses::Multiview] {
                let Some(empty) = cube_faces(&ctx, depth, passes, &[]) else {
                    eprintln!("{depth:?} cube, {passes:?}: not readable here, skipped");
                    continue;
                };
                let two_sided = cube_faces(&ctx, depth, passes, &both).unwrap();
                let got = cube_faces(&ctx, depth, passes, &culled).unwrap();
                let drawn = two_sided.iter().zip(&empty).filter(|(a, b)| a != b).count();
                assert!(drawn > 100, "{name}, {depth:?} cube: only {drawn} texels drawn");
                let want = if casts { &two_sided } else { &empty };
                let differ = got.iter().zip(want).filter(|(a, b)| a != b).count();
                assert_eq!(
                    differ, 0,
                    "{name}, {depth:?} cube, {passes:?}: wrong faces culled"
                );
                checked += 1;
            }
        }
    }
    // At least exact and raster coverage on the per-map path for each case.
    assert!(checked >= 6 * 2, "only {checked} combinations ran");
}

/// The benchmark's spheres (closed, wound clockwise seen from outside) without the ground.
fn spheres() -> Scene {
    let mut scene = Scene::benchmark(20_000, 2);
    scene.objects.retain(|o| matches!(o.faces, Faces::FacingLight(_)));
    assert_eq!(scene.objects.len(), 18);
    scene
}

#[test]
fn the_closed_generated_meshes_enclose_their_volume() {
    // The signed volume of a closed, consistently wound mesh is ± its volume (the sign is
    // the winding `Mesh::closed_faces` reads): a box's exactly, a UV sphere's just under the
    // ball's 4/3 π r³ (inscribed, 24 × 20 cells). A mesh with a hole or a face wound against
    // the rest would be off by that face's share.
    let cuboid = Mesh::cuboid(Vec3::new(1.5, 2.5, 0.15), 0.25);
    let box_volume = 1.5 * 2.5 * 0.15;
    assert!((cuboid.signed_volume().abs() - box_volume).abs() < 1e-4 * box_volume);
    let sphere = Mesh::sphere(0.3, 24, 20);
    let ball = 4.0 / 3.0 * std::f32::consts::PI * 0.3f32.powi(3);
    let v = sphere.signed_volume().abs();
    assert!(v > 0.95 * ball && v < ball, "sphere volume {v}, ball {ball}");
}

#[test]
fn closed_meshes_cast_the_same_atlas_from_their_light_facing_faces_alone() {
    let ctx = gpu();
    let scene = spheres();
    same_atlas_from_light_facing_faces(&ctx, &scene, true);
    // One room: its walls, table and stool one-sided (closed), its floor and post two-sided.
    let mut room = Scene::rooms(1);
    room.lights.truncate(1);
    same_atlas_from_light_facing_faces(&ctx, &room, false);
}

/// The paraboloid atlases of `scene` with its casters' faces and all two-sided agree: exact
/// bit for bit, raster but for silhouette texels; where `all_closed`, culling halves the pairs.
fn same_atlas_from_light_facing_faces(ctx: &dpsm_bench::gpu::GpuContext, scene: &Scene, all_closed: bool) {
    let gpu_scene = GpuScene::upload(&ctx.device, None, scene).unwrap();
    let culled = gpu_scene.casters(scene);
    let name = &scene.name;
    let both: Vec<Caster> = culled
        .iter()
        .map(|c| Caster {
            faces: Faces::Both,
            ..c.clone()
        })
        .collect();
    for coverage in [Coverage::Exact, Coverage::Raster] {
        for path in PATHS {
            let mode = (coverage, ExactOptions::default());
            let Some((want, all_work)) = paraboloid_atlas(ctx, &scene.lights, &both, mode, path) else {
                eprintln!("{coverage:?} on {path:?} is not supported here: skipped");
                continue;
            };
            let (got, work) = paraboloid_atlas(ctx, &scene.lights, &culled, mode, path).unwrap();
            // Each of the 18 spheres (r = 0.3 m, within 5 m of each of the two lights) subtends
            // over π (0.3 / 5)² ≈ 0.011 sr, and a 256² tile's texels are at most about 4 × 2π /
            // 256² ≈ 4e-4 sr: over 27 texels a sphere and light, 972 in all. (The room's light
            // sees its walls and floor in nearly every texel.)
            let written = want.iter().filter(|&&d| d != 1.0f32.to_bits()).count();
            assert!(
                written > 972,
                "{name}, {coverage:?}, {path:?}: only {written} texels written"
            );
            // Exact coverage keeps the first hit of each texel's ray, which on a closed mesh
            // is always on a face towards the light: bit for bit the same atlas. Raster
            // coverage draws each triangle's chord in the paraboloid's image, and along a
            // silhouette a back face's chord can reach a texel centre that the front faces'
            // chords leave to the face behind: there it may differ, in under 0.1 % of the
            // texels (the bar the exact atlas meets against the ray cast).
            let differ: Vec<usize> = (0..want.len()).filter(|&i| got[i] != want[i]).collect();
            let allowed = if coverage == Coverage::Exact {
                0
            } else {
                written / 1000
            };
            assert!(
                differ.len() <= allowed,
                "{name}, {coverage:?}, {path:?}: {} of {written} texels differ, first {:?}",
                differ.len(),
                differ
                    .iter()
                    .take(5)
                    .map(|&i| (
                        i % 1024,
                        i / 1024,
                        f32::from_bits(want[i]),
                        f32::from_bits(got[i])
                    ))
                    .collect::<Vec<_>>()
            );
            // Seen from a light at distance d, a ball of radius r turns a cap of (1 − r/d) / 2
            // of its surface towards it: under half the triangles are left to bound.
            if all_closed && all_work.pairs > 0 {
                assert!(
                    work.pairs * 2 < all_work.pairs,
                    "{coverage:?}, {path:?}: {} pairs culled against {} two-sided",
                    work.pairs,
                    all_work.pairs
                );
            }
        }
    }
}
