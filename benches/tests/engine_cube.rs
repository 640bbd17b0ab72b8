//! The perspective cube ([`CubeDepth::Perspective`], the cube engines ship) against geometry
//! with known depths: what its faces store, what its near plane clips, what its per-face culling
//! draws, and the inputs it refuses. Its shadows against the analytic conic are in
//! `analytic_shadow.rs`, beside the radial cube's.

mod common;

use common::{gpu, mesh_buffers, mesh_caster};
use dpsm::low_level::cube::cube_texel_direction;
use dpsm::{BoundingSphere, ShadowError, ShadowLight};
use dpsm::{ConfigProblem, LightProblem};
use dpsm::{CubeConfig, CubeDepth, CubePasses, CubeShadowMaps};
use dpsm_bench::gpu::read_depths;
use dpsm_bench::scene::Mesh;
use glam::{Mat4, Vec3};

const FACE: u32 = 64;

/// Whether this backend can read a cube array back texel by texel. wgpu's GL backend makes a
/// texture of twelve square layers a `TEXTURE_CUBE_MAP_ARRAY`, which a 2D-array view (the
/// comparison readback's) samples as nothing (`docs/design.md`, Backends); there the cubes'
/// lookups are checked against the conic in `analytic_shadow.rs` instead.
fn cube_readback(ctx: &dpsm_bench::gpu::GpuContext) -> bool {
    let ok = ctx.device.adapter_info().backend != wgpu::Backend::Gl;
    if !ok {
        println!("skipped the texel checks: GL cannot read a cube array through a 2D-array view");
    }
    ok
}
const RANGE: f32 = 10.0;

/// A 6 m square at z = `z` facing the light at the origin: wider than the +Z face's pyramid
/// there (|x|, |y| ≤ z), so it covers the whole face.
fn wall(z: f32) -> Mesh {
    Mesh::grid(
        Vec3::new(-3.0, -3.0, z),
        Vec3::new(6.0, 0.0, 0.0),
        Vec3::new(0.0, 6.0, 0.0),
        4,
        4,
    )
}

/// The six faces of one light at the origin after drawing `mesh` into a cube of `depth`
/// (`None` where the backend cannot read them back).
fn faces(depth: CubeDepth, mesh: &Mesh) -> Option<Vec<Vec<f32>>> {
    let ctx = gpu();
    if !cube_readback(&ctx) {
        return None;
    }
    let mut cubes = CubeShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        CubeConfig {
            depth,
            ..CubeConfig::new(FACE, 2)
        },
    )
    .unwrap();
    cubes.add_light(ShadowLight::new(Vec3::ZERO, RANGE, 64)).unwrap();
    let (vb, ib) = mesh_buffers(&ctx.device, mesh);
    let casters = [mesh_caster(&vb, &ib, mesh)];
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
    let texels = read_depths(&ctx.device, &ctx.queue, cubes.texture()).unwrap();
    let per_face = (FACE * FACE) as usize;
    Some(texels.chunks(per_face).take(6).map(<[f32]>::to_vec).collect())
}

#[test]
fn perspective_faces_store_near_over_the_axis_distance() {
    let near = 0.1;
    let (Some(persp), Some(radial)) = (
        faces(CubeDepth::Perspective { near }, &wall(2.0)),
        faces(CubeDepth::Radial, &wall(2.0)),
    ) else {
        return;
    };
    let mut worst = (0.0f32, 0.0f32);
    for y in 0..FACE {
        for x in 0..FACE {
            let i = (y * FACE + x) as usize;
            // Every +Z texel sees the wall at z = 2: the perspective cube stores near / 2
            // whatever the direction, the radial one the distance along the texel's ray.
            let p = persp[4][i];
            worst.0 = worst.0.max((p - near / 2.0).abs() / (near / 2.0));
            let d = cube_texel_direction(4, x, y, FACE);
            let r = 2.0 / d.z / RANGE;
            worst.1 = worst.1.max((radial[4][i] - r).abs() / r);
        }
    }
    assert!(
        worst.0 < 1e-5,
        "perspective depth off by {:e} (relative)",
        worst.0
    );
    assert!(worst.1 < 1e-4, "radial depth off by {:e} (relative)", worst.1);
    // The face behind the light stays cleared: nothing within range.
    assert!(
        persp[5].iter().all(|d| *d == 0.0),
        "−Z of the perspective cube is not clear"
    );
    assert!(
        radial[5].iter().all(|d| *d == 1.0),
        "−Z of the radial cube is not clear"
    );
}

#[test]
fn the_near_plane_clips_what_is_nearer() {
    // A wall 5 cm from the light: inside a 10 cm near plane it is clipped, outside a 2 cm one
    // it is drawn (near / z = 0.4 everywhere on +Z).
    let Some(clipped) = faces(CubeDepth::Perspective { near: 0.1 }, &wall(0.05)) else {
        return;
    };
    assert!(
        clipped[4].iter().all(|d| *d == 0.0),
        "a wall inside the near plane was drawn"
    );
    let drawn = faces(CubeDepth::Perspective { near: 0.02 }, &wall(0.05)).expect("read back above");
    assert!(
        drawn[4].iter().all(|d| (d - 0.4).abs() < 1e-5),
        "a wall past the near plane is missing or at the wrong depth"
    );
}

#[test]
fn a_caster_is_drawn_only_into_the_faces_it_reaches() {
    // A 0.5 m box 3 m down −X, its bounding sphere (radius √3/4) well inside −X's pyramid.
    let ctx = gpu();
    let mesh = Mesh::cuboid(Vec3::splat(0.5), 0.25);
    let (vb, ib) = mesh_buffers(&ctx.device, &mesh);
    let caster = dpsm::Caster {
        model: Mat4::from_translation(Vec3::new(-3.0, 0.2, -0.1)),
        bounds: Some(BoundingSphere {
            center: Vec3::ZERO,
            radius: 0.75f32.sqrt() * 0.5,
        }),
        ..mesh_caster(&vb, &ib, &mesh)
    };
    for depth in [CubeDepth::Radial, CubeDepth::Perspective { near: 0.05 }] {
        let mut cubes = CubeShadowMaps::new(
            &ctx.device,
            &ctx.queue,
            CubeConfig {
                depth,
                ..CubeConfig::new(FACE, 2)
            },
        )
        .unwrap();
        cubes.add_light(ShadowLight::new(Vec3::ZERO, RANGE, 64)).unwrap();
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        let stats = cubes
            .update(
                &mut encoder,
                std::slice::from_ref(&caster),
                dpsm::CubeUpdateOptions {
                    passes: CubePasses::SixPasses,
                    ..Default::default()
                },
            )
            .unwrap();
        assert_eq!((stats.draws, stats.culled), (1, 5), "{depth:?}: {stats:?}");
        ctx.queue.submit([encoder.finish()]);
        if !cube_readback(&ctx) {
            continue;
        }
        let texels = read_depths(&ctx.device, &ctx.queue, cubes.texture()).unwrap();
        let clear = if depth == CubeDepth::Radial { 1.0 } else { 0.0 };
        let covered = texels[(FACE * FACE) as usize..2 * (FACE * FACE) as usize]
            .iter()
            .filter(|d| **d != clear)
            .count();
        // It spans about 0.5 / 3 rad against a texel's 2 / 64 at the face centre: some 5 × 5.
        assert!(covered >= 20, "{depth:?}: the box covers {covered} texels of −X");
    }
}

#[test]
fn bad_near_planes_are_refused() {
    let ctx = gpu();
    for near in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        let made = CubeShadowMaps::new(
            &ctx.device,
            &ctx.queue,
            CubeConfig {
                depth: CubeDepth::Perspective { near },
                ..CubeConfig::new(FACE, 2)
            },
        );
        assert!(
            matches!(made, Err(ShadowError::InvalidConfig(ConfigProblem::CubeNear(_)))),
            "near {near} was not refused"
        );
    }
    let mut cubes = CubeShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        CubeConfig {
            depth: CubeDepth::Perspective { near: 0.5 },
            ..CubeConfig::new(FACE, 2)
        },
    )
    .unwrap();
    assert!(matches!(
        cubes.add_light(ShadowLight::new(Vec3::ZERO, 0.5, 64)),
        Err(ShadowError::InvalidLight(LightProblem::InsideNearPlane { .. }))
    ));
    let id = cubes.add_light(ShadowLight::new(Vec3::ZERO, 5.0, 64)).unwrap();
    assert!(matches!(
        cubes.update_light(id, ShadowLight::new(Vec3::ZERO, 0.25, 64)),
        Err(ShadowError::InvalidLight(LightProblem::InsideNearPlane { .. }))
    ));
    assert_eq!(cubes.light(id).map(|l| l.range), Some(5.0), "the old light stays");
}
