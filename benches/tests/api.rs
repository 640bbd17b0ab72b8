//! The engine-facing API: errors for bad input, the full-atlas policy, culling, and engine
//! vertex layouts.

mod common;

use common::{gpu, mesh_buffers, mesh_caster};
use dpsm::{
    AtlasError, BoundingSphere, Caster, CasterIndices, Coverage, FullAtlasPolicy, LightFrame,
    PositionAttribute, ShadowConfig, ShadowError, ShadowLight, ShadowMaps, UpdatePath,
};
use dpsm_bench::gpu::{read_depths, GpuContext};
use dpsm_bench::scene::Mesh;
use glam::{Mat4, Vec3};
use wgpu::util::DeviceExt;

fn config(atlas_size: u32, max_lights: u32, full_policy: FullAtlasPolicy) -> ShadowConfig {
    ShadowConfig {
        atlas_size,
        max_lights,
        full_policy,
        ..Default::default()
    }
}

#[test]
fn device_without_clip_distances_is_refused() {
    let ctx = GpuContext::new_headless(wgpu::Features::empty()).unwrap();
    if ctx.device.features().contains(wgpu::Features::CLIP_DISTANCES) {
        return; // cannot build the failing case on this adapter
    }
    // Exact coverage needs no clip distances: Auto opens such a device where it can.
    if dpsm::exact_supported(&ctx.device) {
        let shadows = ShadowMaps::new(&ctx.device, &ctx.queue, ShadowConfig::default()).unwrap();
        assert_eq!(shadows.coverage(), dpsm::Coverage::Exact);
    }
    let raster = ShadowConfig {
        coverage: dpsm::Coverage::Raster,
        ..Default::default()
    };
    match ShadowMaps::new(&ctx.device, &ctx.queue, raster) {
        Err(ShadowError::MissingFeature(f)) => {
            assert!(f.contains(wgpu::Features::CLIP_DISTANCES));
            let msg = ShadowError::MissingFeature(f).to_string();
            assert!(msg.contains("REQUIRED_FEATURES"), "{msg}");
        }
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("accepted a device without CLIP_DISTANCES"),
    }
}

#[test]
fn bad_configurations_are_errors() {
    let ctx = gpu();
    let max = ctx.device.limits().max_texture_dimension_2d;
    let too_big = (max + 1).next_power_of_two();
    match ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        config(too_big, 4, FullAtlasPolicy::Error),
    ) {
        Err(ShadowError::Atlas(AtlasError::TooLargeForDevice { size, max: m })) => {
            assert_eq!((size, m), (too_big, max));
            let msg = ShadowError::Atlas(AtlasError::TooLargeForDevice { size, max: m }).to_string();
            assert!(
                msg.contains(&too_big.to_string()) && msg.contains(&max.to_string()),
                "{msg}"
            );
        }
        other => panic!("expected TooLargeForDevice, got {:?}", other.err()),
    }
    assert!(matches!(
        ShadowMaps::new(&ctx.device, &ctx.queue, config(1000, 4, FullAtlasPolicy::Error)),
        Err(ShadowError::Atlas(AtlasError::NotPowerOfTwo { .. }))
    ));
    assert!(matches!(
        ShadowMaps::new(&ctx.device, &ctx.queue, config(1024, 0, FullAtlasPolicy::Error)),
        Err(ShadowError::InvalidConfig(dpsm::ConfigProblem::LightBuffer {
            max_lights: 0,
            ..
        }))
    ));
    let mut c = config(1024, 4, FullAtlasPolicy::Error);
    c.guard = f32::NAN;
    assert!(matches!(
        ShadowMaps::new(&ctx.device, &ctx.queue, c),
        Err(ShadowError::InvalidConfig(dpsm::ConfigProblem::Guard(g))) if g.is_nan()
    ));
}

#[test]
fn bad_lights_are_errors_and_change_nothing() {
    let ctx = gpu();
    let mut s = ShadowMaps::new(&ctx.device, &ctx.queue, config(1024, 2, FullAtlasPolicy::Error)).unwrap();
    let ok = ShadowLight::new(Vec3::ZERO, 10.0, 256);
    for bad in [
        ShadowLight::new(Vec3::new(f32::NAN, 0.0, 0.0), 10.0, 256),
        ShadowLight::new(Vec3::ZERO, 0.0, 256),
        ShadowLight::new(Vec3::ZERO, f32::INFINITY, 256),
        ShadowLight::new(Vec3::ZERO, -1.0, 256),
        ShadowLight {
            frame: LightFrame {
                position: Vec3::ZERO,
                orientation: glam::Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
            },
            ..ok
        },
        ShadowLight {
            settings: dpsm::ShadowSettings {
                pcf_taps: 0,
                ..Default::default()
            },
            ..ok
        },
    ] {
        assert!(
            matches!(s.add_light(bad), Err(ShadowError::InvalidLight(_))),
            "{bad:?}"
        );
    }
    assert!(matches!(
        s.add_light(ShadowLight::new(Vec3::ZERO, 10.0, 300)),
        Err(ShadowError::InvalidLight(dpsm::LightProblem::TileSize {
            tile: 300,
            ..
        }))
    ));
    assert!(s.light_ids().is_empty());
    let a = s.add_light(ok).unwrap();
    let _b = s.add_light(ok).unwrap();
    assert!(matches!(
        s.add_light(ok),
        Err(ShadowError::TooManyLights { max: 2 })
    ));
    s.remove_light(a).unwrap();
    assert!(matches!(s.remove_light(a), Err(ShadowError::UnknownLight(_))));
    assert!(s.light(a).is_none());
    // The freed slot is reused, under a handle of its own.
    let c = s.add_light(ok).unwrap();
    assert_eq!(c.index(), a.index());
    assert_ne!(c, a);
}

#[test]
fn full_atlas_policy_and_reallocation() {
    let ctx = gpu();
    // A 1024 atlas holds two pairs of 512 tiles.
    let mut s = ShadowMaps::new(&ctx.device, &ctx.queue, config(1024, 8, FullAtlasPolicy::Error)).unwrap();
    let l = |tile| ShadowLight::new(Vec3::ZERO, 10.0, tile);
    let a = s.add_light(l(512)).unwrap();
    let b = s.add_light(l(512)).unwrap();
    match s.add_light(l(512)) {
        Err(ShadowError::Atlas(AtlasError::Full { requested: 512, .. })) => {}
        other => panic!("expected Full, got {other:?}"),
    }
    // Growing a light that cannot grow keeps its old tiles and parameters.
    let before = s.tiles(a).unwrap();
    assert!(matches!(s.update_light(a, l(1024)), Err(ShadowError::Atlas(_))));
    assert_eq!(s.tiles(a), Some(before));
    assert_eq!(s.light(a).unwrap().tile_size, 512);
    // Shrinking frees room for a third light.
    s.update_light(b, l(256)).unwrap();
    assert_eq!(s.tiles(b).unwrap().size(), 256);
    let c = s.add_light(l(256)).unwrap();
    let tiles: Vec<_> = [a, b, c]
        .iter()
        .flat_map(|id| {
            let t = s.tiles(*id).unwrap();
            t.rects().collect::<Vec<_>>()
        })
        .collect();
    for (i, t) in tiles.iter().enumerate() {
        for u in &tiles[i + 1..] {
            assert!(!t.overlaps(u), "{t:?} overlaps {u:?}");
        }
    }

    // With the downgrade policy a full atlas hands out smaller tiles.
    let mut d = ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        config(1024, 8, FullAtlasPolicy::Downgrade { min_tile: 128 }),
    )
    .unwrap();
    d.add_light(l(512)).unwrap();
    d.add_light(l(512)).unwrap();
    let small = d.add_light(l(512));
    // Both 512 pairs fill the atlas: nothing of 128 or more is left.
    assert!(matches!(small, Err(ShadowError::Atlas(AtlasError::Full { .. }))));
    let mut e = ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        config(1024, 8, FullAtlasPolicy::Downgrade { min_tile: 128 }),
    )
    .unwrap();
    e.add_light(l(512)).unwrap();
    e.add_light(l(256)).unwrap();
    e.add_light(l(256)).unwrap();
    let got = e.add_light(l(512)).unwrap();
    assert_eq!(e.tiles(got).unwrap().size(), 256);
}

/// A unit cube caster with its positions laid out as `attr` says, inside a larger vertex.
fn cube_buffer(ctx: &GpuContext, attr: PositionAttribute) -> (wgpu::Buffer, wgpu::Buffer, u32) {
    let mesh = Mesh::cuboid(Vec3::splat(1.0), 0.25);
    let mut bytes = vec![0u8; mesh.vertices.len() * attr.stride as usize];
    for (i, v) in mesh.vertices.iter().enumerate() {
        let at = i * attr.stride as usize + attr.offset as usize;
        let p: Vec<f32> = match attr.format {
            wgpu::VertexFormat::Float32x4 => vec![v.position[0], v.position[1], v.position[2], 1.0],
            _ => v.position.to_vec(),
        };
        bytes[at..at + p.len() * 4].copy_from_slice(bytemuck::cast_slice(&p));
    }
    let vb = ctx.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: &bytes,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::STORAGE,
    });
    let ib = ctx.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(&mesh.indices),
        usage: wgpu::BufferUsages::INDEX | wgpu::BufferUsages::STORAGE,
    });
    (vb, ib, mesh.indices.len() as u32)
}

fn render_atlas(ctx: &GpuContext, s: &mut ShadowMaps, casters: &[Caster]) -> (Vec<f32>, dpsm::ShadowStats) {
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    let stats = s
        .update(&mut encoder, casters, dpsm::UpdateOptions::default())
        .unwrap();
    ctx.queue.submit([encoder.finish()]);
    (
        read_depths(&ctx.device, &ctx.queue, s.atlas_texture()).unwrap(),
        stats,
    )
}

#[test]
fn engine_vertex_layouts_give_the_same_atlas() {
    let ctx = gpu();
    let mut s = ShadowMaps::new(&ctx.device, &ctx.queue, config(512, 1, FullAtlasPolicy::Error)).unwrap();
    s.add_light(ShadowLight::new(Vec3::new(0.3, 2.0, 0.1), 8.0, 256))
        .unwrap();
    let model = Mat4::from_translation(Vec3::new(0.0, 0.5, 0.0));
    let mut atlases = Vec::new();
    for attr in [
        PositionAttribute::PACKED_F32X3,
        PositionAttribute {
            format: wgpu::VertexFormat::Float32x3,
            offset: 20,
            stride: 36,
        },
        PositionAttribute {
            format: wgpu::VertexFormat::Float32x4,
            offset: 16,
            stride: 48,
        },
    ] {
        let (vb, ib, n) = cube_buffer(&ctx, attr);
        let caster = Caster {
            vertices: vb.slice(..),
            position: attr,
            indices: Some(CasterIndices {
                buffer: ib.slice(..),
                format: wgpu::IndexFormat::Uint32,
                base_vertex: 0,
            }),
            range: 0..n,
            model,
            bounds: None,
            dynamic: false,
            faces: dpsm::Faces::Both,
            mask: None,
        };
        let (atlas, stats) = render_atlas(&ctx, &mut s, &[caster]);
        assert_eq!(caster_draws(&s, &stats, n), 2);
        atlases.push(atlas);
    }
    let covered = atlases[0].iter().filter(|d| **d < 1.0).count();
    assert!(covered > 1000, "the cube covers only {covered} texels");
    assert_eq!(atlases[0], atlases[1]);
    assert_eq!(atlases[0], atlases[2]);
}

#[test]
fn casters_out_of_reach_are_culled_and_bad_casters_refused() {
    let ctx = gpu();
    let mut s = ShadowMaps::new(&ctx.device, &ctx.queue, config(512, 1, FullAtlasPolicy::Error)).unwrap();
    // Default orientation: front looks down.
    s.add_light(ShadowLight::new(Vec3::new(0.0, 2.0, 0.0), 5.0, 256))
        .unwrap();
    let attr = PositionAttribute::PACKED_F32X3;
    let (vb, ib, n) = cube_buffer(&ctx, attr);
    let bounds = BoundingSphere::from_points(Mesh::cuboid(Vec3::ONE, 1.0).world_positions(Mat4::IDENTITY));
    let caster = |model: Mat4| Caster {
        vertices: vb.slice(..),
        position: attr,
        indices: Some(CasterIndices {
            buffer: ib.slice(..),
            format: wgpu::IndexFormat::Uint32,
            base_vertex: 0,
        }),
        range: 0..n,
        model,
        bounds,
        faces: dpsm::Faces::Both,
        mask: None,
        dynamic: false,
    };
    let below = caster(Mat4::from_translation(Vec3::new(0.0, 0.0, 0.0)));
    let above = caster(Mat4::from_translation(Vec3::new(0.0, 4.0, 0.0)));
    let far = caster(Mat4::from_translation(Vec3::new(20.0, 0.0, 0.0)));
    let straddling = caster(Mat4::from_translation(Vec3::new(2.0, 2.0, 0.0)));
    let (atlas, stats) = render_atlas(&ctx, &mut s, &[below, above, far, straddling]);
    // below: front only; above: back only; far: neither; straddling: both.
    assert_eq!(caster_draws(&s, &stats, n), 4, "{stats:?}");
    if s.coverage() == dpsm::Coverage::Exact {
        // The casters share their buffers, so one batch takes one setup dispatch for all of
        // them, and one for the refine stage.
        assert_eq!(stats.dispatches, 2, "{stats:?}");
    }
    assert_eq!(stats.culled, 4, "{stats:?}");
    assert!(atlas.iter().any(|d| *d < 1.0));

    let mut bad = caster(Mat4::IDENTITY);
    bad.position.stride = 8;
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    match s.update(
        &mut enc,
        &[caster(Mat4::IDENTITY), bad.clone()],
        dpsm::UpdateOptions::default(),
    ) {
        Err(ShadowError::InvalidCaster { index: 1, problem }) => {
            assert_eq!(
                problem,
                dpsm::CasterProblem::PositionOutsideStride {
                    offset: 0,
                    size: 12,
                    stride: 8
                }
            );
            assert!(problem.to_string().contains("stride"), "{problem}")
        }
        other => panic!("expected InvalidCaster, got {other:?}"),
    }
    bad.position = PositionAttribute {
        format: wgpu::VertexFormat::Uint32x3,
        offset: 0,
        stride: 12,
    };
    assert!(matches!(
        s.update(&mut enc, &[bad.clone()], dpsm::UpdateOptions::default()),
        Err(ShadowError::InvalidCaster { index: 0, .. })
    ));
    let nan = caster(Mat4::from_translation(Vec3::new(f32::NAN, 0.0, 0.0)));
    assert!(matches!(
        s.update(&mut enc, &[nan], dpsm::UpdateOptions::default()),
        Err(ShadowError::InvalidCaster { index: 0, .. })
    ));
}

#[test]
fn a_big_quad_whose_corners_lie_past_the_range_still_casts() {
    // An 80 m floor quad (two triangles) 3 m below a light of range 10: every vertex is out
    // of range, the middle is not. Depth clipping must not drop it.
    let ctx = gpu();
    let mut s = ShadowMaps::new(&ctx.device, &ctx.queue, config(512, 1, FullAtlasPolicy::Error)).unwrap();
    let id = s
        .add_light(ShadowLight::new(Vec3::new(0.0, 3.0, 0.0), 10.0, 256))
        .unwrap();
    let quad = Mesh::grid(
        Vec3::new(-40.0, 0.0, 40.0),
        Vec3::X * 80.0,
        Vec3::NEG_Z * 80.0,
        1,
        1,
    );
    let (vb, ib) = mesh_buffers(&ctx.device, &quad);
    let caster = mesh_caster(&vb, &ib, &quad);
    let (atlas, _) = render_atlas(&ctx, &mut s, &[caster]);
    let t = s.tiles(id).unwrap().front;
    // The front tile's centre looks straight down: 3 m of a 10 m range.
    let centre = atlas[((t.y + t.size / 2) * 512 + t.x + t.size / 2) as usize];
    assert!((centre - 0.3).abs() < 1e-3, "centre texel stores {centre}");
}

#[test]
fn draws_past_their_buffers_are_refused() {
    let ctx = gpu();
    let mut s = ShadowMaps::new(&ctx.device, &ctx.queue, config(512, 1, FullAtlasPolicy::Error)).unwrap();
    s.add_light(ShadowLight::new(Vec3::new(0.0, 2.0, 0.0), 5.0, 256))
        .unwrap();
    let attr = PositionAttribute::PACKED_F32X3;
    let (vb, ib, n) = cube_buffer(&ctx, attr);
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    let indexed = Caster {
        vertices: vb.slice(..),
        position: attr,
        indices: Some(CasterIndices {
            buffer: ib.slice(..),
            format: wgpu::IndexFormat::Uint32,
            base_vertex: 0,
        }),
        range: 0..n + 3,
        model: Mat4::IDENTITY,
        faces: dpsm::Faces::Both,
        mask: None,
        bounds: None,
        dynamic: false,
    };
    match s.update(
        &mut enc,
        std::slice::from_ref(&indexed),
        dpsm::UpdateOptions::default(),
    ) {
        Err(ShadowError::InvalidCaster { index: 0, problem }) => {
            assert!(
                matches!(problem, dpsm::CasterProblem::IndexRange { .. }),
                "{problem:?}"
            );
            assert!(problem.to_string().contains("index range"), "{problem}")
        }
        other => panic!("expected InvalidCaster, got {other:?}"),
    }
    let vertices = vb.size() as u32 / 12;
    let plain = Caster {
        indices: None,
        range: 0..vertices + 1,
        ..indexed.clone()
    };
    assert!(matches!(
        s.update(&mut enc, &[plain], dpsm::UpdateOptions::default()),
        Err(ShadowError::InvalidCaster { .. })
    ));
    let wide = Caster {
        position: PositionAttribute {
            format: wgpu::VertexFormat::Float32x3,
            offset: 0,
            stride: 1 << 20,
        },
        ..indexed.clone()
    };
    assert!(matches!(
        s.update(&mut enc, &[wide], dpsm::UpdateOptions::default()),
        Err(ShadowError::InvalidCaster { .. })
    ));
    let overflow = Caster {
        position: PositionAttribute {
            format: wgpu::VertexFormat::Float32x3,
            offset: u64::MAX - 7,
            stride: 16,
        },
        ..indexed
    };
    assert!(matches!(
        s.update(&mut enc, &[overflow], dpsm::UpdateOptions::default()),
        Err(ShadowError::InvalidCaster { .. })
    ));
    // Tiles too small for the rim inset are refused.
    assert!(matches!(
        s.add_light(ShadowLight::new(Vec3::ZERO, 5.0, 4)),
        Err(ShadowError::InvalidLight(_))
    ));
}

#[test]
fn multiview_cube_equals_six_passes() {
    use dpsm::{CubeConfig, CubePasses, CubeShadowMaps};
    let ctx = gpu();
    if !CubeShadowMaps::multiview_supported(&ctx.device) {
        eprintln!("skipped: the adapter has no six-view multiview");
        return;
    }
    let attr = PositionAttribute::PACKED_F32X3;
    let (vb, ib, n) = cube_buffer(&ctx, attr);
    let mut atlases = Vec::new();
    for passes in [CubePasses::SixPasses, CubePasses::Multiview] {
        let mut cubes = CubeShadowMaps::new(&ctx.device, &ctx.queue, CubeConfig::new(64, 2)).unwrap();
        // The light goes to slot 1 (layers 6..12): slot 0 is taken and given back first.
        let first = cubes.add_light(ShadowLight::new(Vec3::ZERO, 6.0, 64)).unwrap();
        let id = cubes
            .add_light(ShadowLight::new(Vec3::new(0.7, 0.4, -0.3), 6.0, 64))
            .unwrap();
        cubes.remove_light(first).unwrap();
        assert_eq!(id.index(), 1);
        // Two boxes, each wholly inside one face's pyramid (−Y and +Z). Lavapipe (Mesa 22.3.6)
        // writes primitives that its clipper splits at a face edge into view 0 under multiview,
        // so boxes straddling faces would compare a driver bug, not this code.
        let casters: Vec<Caster> = [Vec3::new(0.0, -1.5, 0.0), Vec3::new(1.0, 0.5, 2.5)]
            .iter()
            .map(|at| Caster {
                vertices: vb.slice(..),
                position: attr,
                indices: Some(CasterIndices {
                    buffer: ib.slice(..),
                    format: wgpu::IndexFormat::Uint32,
                    base_vertex: 0,
                }),
                range: 0..n,
                faces: dpsm::Faces::Both,
                mask: None,
                model: Mat4::from_translation(*at),
                bounds: None,
                dynamic: false,
            })
            .collect();
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let stats = cubes
            .update(
                &mut enc,
                &casters,
                dpsm::CubeUpdateOptions {
                    passes,
                    ..Default::default()
                },
            )
            .unwrap();
        assert_eq!(stats.hemispheres, 6);
        ctx.queue.submit([enc.finish()]);
        atlases.push(read_depths(&ctx.device, &ctx.queue, cubes.texture()).unwrap());
    }
    let faces_covered = atlases[0][6 * 64 * 64..]
        .chunks(64 * 64)
        .filter(|f| f.iter().any(|d| *d < 1.0))
        .count();
    assert!(faces_covered >= 2, "{faces_covered} faces covered");
    // Slot 1's six layers (slot 0 is never rendered).
    let per_layer: Vec<usize> = (6..12)
        .map(|l| {
            let r = l * 64 * 64..(l + 1) * 64 * 64;
            atlases[0][r.clone()]
                .iter()
                .zip(&atlases[1][r])
                .filter(|(a, b)| a != b)
                .count()
        })
        .collect();
    assert!(
        per_layer.iter().all(|d| *d == 0),
        "texels differing per face: {per_layer:?}"
    );
}

#[test]
fn a_stale_light_handle_names_no_light_in_either_kind() {
    use dpsm::{CubeConfig, CubeShadowMaps};
    let ctx = gpu();
    let mut s = ShadowMaps::new(&ctx.device, &ctx.queue, config(512, 1, FullAtlasPolicy::Error)).unwrap();
    let old = s.add_light(ShadowLight::new(Vec3::ZERO, 5.0, 128)).unwrap();
    s.remove_light(old).unwrap();
    let new = s.add_light(ShadowLight::new(Vec3::ONE, 7.0, 128)).unwrap();
    // Same slot, so the same WGSL index, but the old handle is not the new light's.
    assert_eq!(old.index(), new.index());
    assert_ne!(old, new);
    assert!(s.light(old).is_none());
    assert_eq!(s.light(new).map(|l| l.range), Some(7.0));
    let moved = ShadowLight::new(Vec3::X, 5.0, 128);
    assert!(matches!(
        s.update_light(old, moved),
        Err(ShadowError::UnknownLight(_))
    ));
    assert!(matches!(s.remove_light(old), Err(ShadowError::UnknownLight(_))));
    assert_eq!(
        s.light(new).map(|l| l.frame.position),
        Some(Vec3::ONE),
        "the new light is untouched"
    );
    assert_eq!(s.light_ids(), vec![new]);

    let mut c = CubeShadowMaps::new(&ctx.device, &ctx.queue, CubeConfig::new(16, 1)).unwrap();
    let old = c.add_light(ShadowLight::new(Vec3::ZERO, 5.0, 16)).unwrap();
    assert!(matches!(
        c.add_light(ShadowLight::new(Vec3::ZERO, 5.0, 16)),
        Err(ShadowError::TooManyLights { max: 1 })
    ));
    c.remove_light(old).unwrap();
    let new = c.add_light(ShadowLight::new(Vec3::ONE, 7.0, 16)).unwrap();
    assert_eq!(old.index(), new.index());
    assert!(c.light(old).is_none());
    assert!(matches!(
        c.update_light(old, moved),
        Err(ShadowError::UnknownLight(_))
    ));
    assert!(matches!(c.remove_light(old), Err(ShadowError::UnknownLight(_))));
    c.update_light(new, moved).unwrap();
    assert_eq!(c.light(new).map(|l| l.frame.position), Some(Vec3::X));
}

#[test]
fn the_forward_renderer_refuses_foreign_shadow_slots() {
    use dpsm_bench::lighting::{Camera, ForwardRenderer, PointLight, Shading};
    let ctx = gpu();
    let mut s = ShadowMaps::new(&ctx.device, &ctx.queue, config(512, 2, FullAtlasPolicy::Error)).unwrap();
    let id = s
        .add_light(ShadowLight::new(Vec3::new(0.0, 2.0, 0.0), 5.0, 256))
        .unwrap();
    let mut r = ForwardRenderer::new(
        &ctx.device,
        &ctx.queue,
        wgpu::TextureFormat::Rgba8UnormSrgb,
        &s,
        2,
    )
    .unwrap();
    s.remove_light(id).unwrap();
    let tex = |format, usage| {
        ctx.device
            .create_texture(&wgpu::TextureDescriptor {
                label: None,
                size: wgpu::Extent3d {
                    width: 8,
                    height: 8,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
            .create_view(&Default::default())
    };
    let color = tex(
        wgpu::TextureFormat::Rgba8UnormSrgb,
        wgpu::TextureUsages::RENDER_ATTACHMENT,
    );
    let depth = tex(
        dpsm_bench::lighting::DEPTH_FORMAT,
        wgpu::TextureUsages::RENDER_ATTACHMENT,
    );
    let light = PointLight {
        position: Vec3::Y,
        color: Vec3::ONE,
        intensity: 1.0,
        range: 5.0,
        shadow: Some(id),
        cone: None,
    };
    let camera = Camera {
        eye: Vec3::new(0.0, 1.0, 3.0),
        target: Vec3::ZERO,
        fov_y: 1.0,
        near: 0.1,
        far: 10.0,
    };
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    let result = r.render(
        &mut enc,
        &color,
        &depth,
        wgpu::Color::BLACK,
        &camera,
        1.0,
        &Shading::default(),
        &[light],
        &[],
        &s,
        None,
        None,
    );
    assert!(
        matches!(
            result,
            Err(dpsm_bench::lighting::LightingError::InvalidLight { index: 0, .. })
        ),
        "{result:?}"
    );
}

#[test]
fn forward_renderer_shades_with_cube_shadows_as_with_paraboloid_ones() {
    use dpsm::{CubeConfig, CubePasses, CubeShadowMaps};
    use dpsm_bench::lighting::{ForwardRenderer, LightingError, Shading};
    use dpsm_bench::scene::{GpuScene, Scene};
    let ctx = gpu();
    let (device, queue) = (&ctx.device, &ctx.queue);
    let mut scene = Scene::builtin(2);
    let mut shadows = ShadowMaps::new(device, queue, config(2048, 2, FullAtlasPolicy::Error)).unwrap();
    let mut cubes = CubeShadowMaps::new(device, queue, CubeConfig::new(512, 2)).unwrap();
    for l in scene.lights.iter_mut() {
        let light = ShadowLight::new(l.position, l.range, 1024);
        l.shadow = Some(shadows.add_light(light).unwrap());
        cubes.add_light(light).unwrap();
    }
    let format = wgpu::TextureFormat::Rgba8Unorm;
    let mut paraboloid = ForwardRenderer::new(device, queue, format, &shadows, 2).unwrap();
    let mut cube = ForwardRenderer::new(device, queue, format, &cubes, 2).unwrap();
    let gpu_scene = GpuScene::upload(device, Some(&paraboloid), &scene).unwrap();
    let (casters, draws) = (gpu_scene.casters(&scene), gpu_scene.draws(&scene));
    let mut encoder = device.create_command_encoder(&Default::default());
    shadows
        .update(&mut encoder, &casters, dpsm::UpdateOptions::default())
        .unwrap();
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
    queue.submit([encoder.finish()]);
    let (w, h) = (320, 180);
    let targets = common::Targets::new(device, w, h, format);
    // One picture of the scene lit by `lights`, shadowed through `source`.
    let picture = |renderer: &mut ForwardRenderer,
                   lights: &[dpsm_bench::lighting::PointLight],
                   source: dpsm_bench::lighting::ShadowSource| {
        let mut encoder = device.create_command_encoder(&Default::default());
        renderer
            .render(
                &mut encoder,
                &targets.color_view(),
                &targets.depth_view(),
                wgpu::Color::BLACK,
                &scene.camera,
                w as f32 / h as f32,
                &Shading::default(),
                lights,
                &draws,
                source,
                None,
                None,
            )
            .unwrap();
        queue.submit([encoder.finish()]);
        targets.read(device, queue)
    };
    let images = [
        picture(&mut paraboloid, &scene.lights, (&shadows).into()),
        picture(&mut cube, &scene.lights, (&cubes).into()),
    ];
    // A control without shadows: both shadowed pictures must be darker there over a good
    // share of the frame, or a lookup that always says "lit" would pass the comparison below.
    let unshadowed: Vec<dpsm_bench::lighting::PointLight> = scene
        .lights
        .iter()
        .map(|l| dpsm_bench::lighting::PointLight { shadow: None, ..*l })
        .collect();
    let lit = picture(&mut paraboloid, &unshadowed, (&shadows).into());
    for (name, image) in [("paraboloid", &images[0]), ("cube", &images[1])] {
        let darker = image
            .chunks_exact(4)
            .zip(lit.chunks_exact(4))
            .filter(|(a, b)| (0..3).any(|c| b[c] as i32 - a[c] as i32 > 24))
            .count();
        let share = darker as f64 / (w * h) as f64;
        // Measured 9.1 %: well over the 2 % the two may differ by below.
        assert!(
            share > 0.05,
            "{name}: only {:.1} % of pixels are in shadow",
            share * 100.0
        );
    }
    // Both shadow the same scene from the same lights with the same PCF: they differ only along
    // penumbrae (noise and parameterization).
    let far = images[0]
        .chunks_exact(4)
        .zip(images[1].chunks_exact(4))
        .filter(|(a, b)| (0..3).any(|c| a[c].abs_diff(b[c]) > 24))
        .count();
    let share = far as f64 / (w * h) as f64;
    assert!(
        share < 0.02,
        "{:.2} % of pixels differ by more than 24/255",
        share * 100.0
    );
    assert!(
        images[0] != images[1],
        "two different shadow maps gave the same picture"
    );

    // A renderer built for one kind refuses the other.
    let mut encoder = device.create_command_encoder(&Default::default());
    let wrong = paraboloid.render(
        &mut encoder,
        &targets.color_view(),
        &targets.depth_view(),
        wgpu::Color::BLACK,
        &scene.camera,
        1.0,
        &Shading::default(),
        &scene.lights,
        &draws,
        &cubes,
        None,
        None,
    );
    assert!(
        matches!(wrong, Err(LightingError::WrongShadowSource { .. })),
        "{:?}",
        wrong.err()
    );
}

/// The (caster, hemisphere) draws an update recorded: raster draw calls, or exact setup
/// dispatches.
/// (caster, hemisphere) pairs drawn, for casters of `indices` indices each: raster draws one
/// per pair; exact sets up `indices / 3` triangles per pair (a caster's pairs share a dispatch).
fn caster_draws(s: &ShadowMaps, stats: &dpsm::ShadowStats, indices: u32) -> u32 {
    match s.coverage() {
        dpsm::Coverage::Exact => (stats.triangles / (indices as u64 / 3)) as u32,
        _ => stats.draws,
    }
}

/// The comparison-only depth readback (the GL backend's) returns the copy's values bit for bit.
#[test]
fn depth_readback_by_comparison_matches_the_copy() {
    let ctx = gpu();
    let (device, queue) = (&ctx.device, &ctx.queue);
    let mut s = ShadowMaps::new(
        device,
        queue,
        ShadowConfig {
            atlas_size: 256,
            max_lights: 1,
            ..Default::default()
        },
    )
    .unwrap();
    s.add_light(ShadowLight::new(Vec3::new(0.0, 1.5, 0.0), 5.0, 128))
        .unwrap();
    let quad = Mesh::grid(Vec3::new(-2.0, 0.0, 2.0), Vec3::X * 4.0, Vec3::NEG_Z * 4.0, 3, 3);
    let (vb, ib) = mesh_buffers(device, &quad);
    let caster = mesh_caster(&vb, &ib, &quad);
    let mut encoder = device.create_command_encoder(&Default::default());
    s.update(&mut encoder, &[caster], dpsm::UpdateOptions::default())
        .unwrap();
    queue.submit([encoder.finish()]);
    let compared = dpsm_bench::gpu::read_depths_by_comparison(device, queue, s.atlas_texture()).unwrap();
    if device.adapter_info().backend == wgpu::Backend::Gl {
        println!("skipped the comparison with the copy: GL cannot copy depth textures");
        return;
    }
    let copied = read_depths(device, queue, s.atlas_texture()).unwrap();
    assert_eq!(compared.len(), copied.len());
    // The 4 m floor 1.5 m below the light spans |q| up to tan(atan(2 / 1.5) / 2) = 0.5 along
    // the axes: about 64² of the front tile's 128² texels.
    let drawn = copied.iter().filter(|d| **d < 1.0).count();
    assert!(drawn > 3000, "{drawn}");
    let differ = compared
        .iter()
        .zip(&copied)
        .filter(|(a, b)| a.to_bits() != b.to_bits())
        .count();
    assert_eq!(differ, 0, "{differ} texels differ");
}

/// `ShadowMaps::supports` answers by making a path's pipelines, so a shader that wgpu rejects
/// reads as an unsupported path, and every test that skips unsupported paths would pass with
/// that path broken. On a device with what the paths need (storage buffers in vertex shaders,
/// compute shaders; lavapipe, llvmpipe's GL and any desktop GPU), every path must be supported
/// in every coverage mode the device runs.
#[test]
fn a_device_with_vertex_storage_and_compute_supports_every_path() {
    let ctx = gpu();
    let flags = ctx.adapter.get_downlevel_capabilities().flags;
    let needed = wgpu::DownlevelFlags::VERTEX_STORAGE | wgpu::DownlevelFlags::COMPUTE_SHADERS;
    if !flags.contains(needed) || ctx.device.limits().max_storage_buffers_per_shader_stage < 8 {
        println!("skipped: this adapter lacks vertex-stage storage buffers or compute shaders");
        return;
    }
    let mut modes = vec![Coverage::Raster];
    if dpsm::exact_supported(&ctx.device) {
        modes.push(Coverage::Exact);
    }
    for coverage in modes {
        let mut s = ShadowMaps::new(
            &ctx.device,
            &ctx.queue,
            ShadowConfig {
                coverage,
                ..config(1024, 4, FullAtlasPolicy::Error)
            },
        )
        .unwrap();
        for path in [UpdatePath::PerMap, UpdatePath::Instanced, UpdatePath::GpuDriven] {
            assert!(
                s.supports(path),
                "{coverage:?} {path:?}: its pipelines could not be made"
            );
        }
    }
}
