//! Alpha-masked casters (`dpsm::AlphaMask`) with exact coverage: a chain-link fence before a
//! wall casts the shadow of its wires, and the wall's depth shows through its holes. The
//! truth is a CPU ray cast that reads the same mask bytes at the same level rule
//! (`dpsm::low_level::exact::mask_lod`) through its own trilinear filter, never the GPU's
//! output; texels whose alpha lies within one filtering step of the cutoff may go either way
//! and are counted apart. Bad masks are typed errors that leave the atlas as it was.

mod common;

use common::gpu;
use dpsm::low_level::exact::{mask_lod, ray_triangle, ray_weights};
use dpsm::projection::{solid_angle_density, texel_center_q, unproject};
use dpsm::{
    AlphaMask, Caster, CasterIndices, CasterProblem, Coverage, PositionAttribute, ShadowConfig, ShadowError,
    ShadowLight, ShadowMaps, UpdateOptions, UpdatePath, UvAttribute,
};
use dpsm_bench::gpu::GpuContext;
use glam::{Mat4, Vec2, Vec3};
use wgpu::util::DeviceExt;

const TILE: u32 = 256;
const ATLAS: u32 = 1024;
/// The mask: a 32² chain-link pattern (wires 6 texels wide every 16), with its mip chain.
const MASK: u32 = 32;
const LEVELS: u32 = 6;
const CUTOFF: f32 = 0.5;
/// How far from the cutoff the filtered alpha may lie and the texel still go either way: a
/// GPU's filter weights are fixed-point (8 bits of sub-texel position on most), so the
/// filtered alpha can differ from the f32 filter's by a few 1/256 steps.
const EDGE: f32 = 0.03;

/// The mask's levels, RGBA8 (alpha is the mask; RGB white), each the box filter of the one
/// above, rounded to bytes as uploaded.
fn mask_levels() -> Vec<Vec<[u8; 4]>> {
    let wire = |x: u32, y: u32| x % 16 < 6 || y % 16 < 6;
    let mut levels = vec![(0..MASK * MASK)
        .map(|i| {
            let a = if wire(i % MASK, i / MASK) { 255 } else { 0 };
            [255, 255, 255, a]
        })
        .collect::<Vec<_>>()];
    for l in 1..LEVELS {
        let (up, side) = (&levels[l as usize - 1], MASK >> l);
        let level = (0..side * side)
            .map(|i| {
                let (x, y) = (2 * (i % side), 2 * (i / side));
                let sum: u32 = [(x, y), (x + 1, y), (x, y + 1), (x + 1, y + 1)]
                    .iter()
                    .map(|&(x, y)| up[(y * side * 2 + x) as usize][3] as u32)
                    .sum();
                [255, 255, 255, ((sum as f32 / 4.0).round()) as u8]
            })
            .collect();
        levels.push(level);
    }
    levels
}

/// The CPU's trilinear read of alpha at `uv` and level `lod` (repeat addressing, linear
/// filters), as the test's sampler asks of the GPU.
fn sample_alpha(levels: &[Vec<[u8; 4]>], uv: Vec2, lod: f32) -> f32 {
    let bilinear = |l: usize| {
        let side = (MASK >> l) as i64;
        let p = uv * side as f32 - 0.5;
        let (x0, y0) = (p.x.floor(), p.y.floor());
        let (fx, fy) = (p.x - x0, p.y - y0);
        let at = |x: i64, y: i64| {
            levels[l][(y.rem_euclid(side) * side + x.rem_euclid(side)) as usize][3] as f32 / 255.0
        };
        let (x0, y0) = (x0 as i64, y0 as i64);
        let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
        let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    };
    let lod = lod.clamp(0.0, (LEVELS - 1) as f32);
    let l0 = lod.floor() as usize;
    let l1 = (l0 + 1).min(LEVELS as usize - 1);
    let f = lod - l0 as f32;
    bilinear(l0) * (1.0 - f) + bilinear(l1) * f
}

/// A vertex: position and UV, interleaved as an engine's would be.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Vertex {
    position: [f32; 3],
    uv: [f32; 2],
}

/// The scene: the light at the origin, a 2 m fence quad 1.5 m away (UVs 0..6, so the pattern
/// repeats six times and is read near level 1), a 10 m wall 3 m away behind it (its corners off
/// the grid, see below). Triangles as world corners and UVs.
fn triangles() -> Vec<([Vec3; 3], [Vec2; 3])> {
    let quad = |lo: Vec2, hi: Vec2, z: f32, uv: f32| {
        let p = |x: f32, y: f32| Vec3::new(x, y, z);
        let corners = [p(lo.x, lo.y), p(hi.x, lo.y), p(hi.x, hi.y), p(lo.x, hi.y)];
        let uvs = [
            Vec2::new(0.0, 0.0),
            Vec2::new(uv, 0.0),
            Vec2::new(uv, uv),
            Vec2::new(0.0, uv),
        ];
        [
            ([corners[0], corners[1], corners[2]], [uvs[0], uvs[1], uvs[2]]),
            ([corners[0], corners[2], corners[3]], [uvs[0], uvs[2], uvs[3]]),
        ]
    };
    let mut t = quad(Vec2::splat(-1.0), Vec2::splat(1.0), -1.5, 6.0).to_vec();
    // Off-centre, so that no edge's image runs through texel centres (on such an edge the ray
    // cast's frame decides by rounding whether the centre hits).
    t.extend(quad(Vec2::new(-4.93, -5.07), Vec2::new(5.11, 4.87), -3.0, 1.0));
    t
}

/// The scene's buffers: one vertex buffer for both quads (fence first) and its indices.
fn buffers(device: &wgpu::Device) -> (wgpu::Buffer, wgpu::Buffer) {
    let vertices: Vec<Vertex> = triangles()
        .iter()
        .flat_map(|(p, uv)| {
            (0..3).map(|k| Vertex {
                position: p[k].to_array(),
                uv: uv[k].to_array(),
            })
        })
        .collect();
    let indices: Vec<u32> = (0..vertices.len() as u32).collect();
    let buffer = |contents: &[u8], usage| {
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: None,
            contents,
            usage: usage | wgpu::BufferUsages::STORAGE,
        })
    };
    (
        buffer(bytemuck::cast_slice(&vertices), wgpu::BufferUsages::VERTEX),
        buffer(bytemuck::cast_slice(&indices), wgpu::BufferUsages::INDEX),
    )
}

/// The mask texture with its levels, a view and the test's sampler.
fn mask_texture(ctx: &GpuContext) -> (wgpu::TextureView, wgpu::Sampler) {
    let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: Some("chain-link mask"),
        size: wgpu::Extent3d {
            width: MASK,
            height: MASK,
            depth_or_array_layers: 1,
        },
        mip_level_count: LEVELS,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: wgpu::TextureFormat::Rgba8Unorm,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    for (l, level) in mask_levels().iter().enumerate() {
        let side = MASK >> l;
        ctx.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: l as u32,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            bytemuck::cast_slice(level),
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(4 * side),
                rows_per_image: None,
            },
            wgpu::Extent3d {
                width: side,
                height: side,
                depth_or_array_layers: 1,
            },
        );
    }
    let sampler = ctx.device.create_sampler(&wgpu::SamplerDescriptor {
        address_mode_u: wgpu::AddressMode::Repeat,
        address_mode_v: wgpu::AddressMode::Repeat,
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        mipmap_filter: wgpu::MipmapFilterMode::Linear,
        ..Default::default()
    });
    (texture.create_view(&Default::default()), sampler)
}

/// The fence (triangles 0..2, masked by `mask`) and the wall (2..4, opaque) on `vb` / `ib`.
fn casters<'a>(vb: &'a wgpu::Buffer, ib: &'a wgpu::Buffer, mask: Option<AlphaMask<'a>>) -> [Caster<'a>; 2] {
    let caster = |range: std::ops::Range<u32>, mask| Caster {
        vertices: vb.slice(..),
        position: PositionAttribute {
            format: wgpu::VertexFormat::Float32x3,
            offset: 0,
            stride: 20,
        },
        indices: Some(CasterIndices {
            buffer: ib.slice(..),
            format: wgpu::IndexFormat::Uint32,
            base_vertex: 0,
        }),
        range,
        model: Mat4::IDENTITY,
        bounds: None,
        dynamic: false,
        faces: dpsm::Faces::Both,
        mask,
    };
    [caster(0..6, mask), caster(6..12, None)]
}

/// The fence's mask as the scene's buffers hold it.
fn fence_mask<'a>(
    vb: &'a wgpu::Buffer,
    view: &'a wgpu::TextureView,
    sampler: &'a wgpu::Sampler,
) -> AlphaMask<'a> {
    AlphaMask {
        uvs: vb.slice(..),
        uv: UvAttribute {
            format: wgpu::VertexFormat::Float32x2,
            offset: 12,
            stride: 20,
        },
        texture: view,
        sampler,
        cutoff: CUTOFF,
    }
}

/// A one-light atlas of `casters` (tile 256², atlas 1024²) drawn on `path`, as depths, with the
/// maps' layout; `None` where the device has no exact coverage or no such path.
fn atlas(
    ctx: &GpuContext,
    casters: &[Caster],
    path: UpdatePath,
) -> Option<(Vec<f32>, ShadowMaps, dpsm::LightId)> {
    let mut shadows = ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        ShadowConfig {
            atlas_size: ATLAS,
            max_lights: 1,
            coverage: Coverage::Exact,
            ..Default::default()
        },
    )
    .ok()?;
    if !shadows.supports(path) {
        return None;
    }
    let id = shadows
        .add_light(ShadowLight::new(Vec3::ZERO, 10.0, TILE))
        .unwrap();
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    let options = UpdateOptions {
        path,
        ..Default::default()
    };
    shadows.update(&mut encoder, casters, options).unwrap();
    ctx.queue.submit([encoder.finish()]);
    let depths = dpsm_bench::gpu::read_depths(&ctx.device, &ctx.queue, shadows.atlas_texture()).unwrap();
    Some((depths, shadows, id))
}

#[test]
fn a_masked_fence_casts_its_wires_and_shows_the_wall_through_its_holes() {
    let ctx = gpu();
    let (vb, ib) = buffers(&ctx.device);
    let (view, sampler) = mask_texture(&ctx);
    let masked = casters(&vb, &ib, Some(fence_mask(&vb, &view, &sampler)));
    let Some((got, shadows, id)) = atlas(&ctx, &masked, UpdatePath::PerMap) else {
        eprintln!("skipped: this device has no exact coverage");
        return;
    };
    // Every path that draws masks draws the same bits.
    for path in [UpdatePath::Instanced, UpdatePath::GpuDriven] {
        if let Some((other, ..)) = atlas(&ctx, &masked, path) {
            let differ = got
                .iter()
                .zip(&other)
                .filter(|(a, b)| a.to_bits() != b.to_bits())
                .count();
            assert_eq!(
                differ, 0,
                "{path:?} differs from the per-map path in {differ} texels"
            );
        }
    }
    let light = ShadowLight::new(Vec3::ZERO, 10.0, TILE);
    let s = light.tile_scale(shadows.guard_scale());
    let levels = mask_levels();
    let tris = triangles();
    let (mut tested, mut through, mut wires, mut edge, mut missing, mut spurious) = (0, 0, 0, 0, 0, 0);
    let tiles = shadows.tiles(id).unwrap();
    for (h, tile) in tiles.maps() {
        for y in 0..TILE {
            for x in 0..TILE {
                let q = texel_center_q(x, y, TILE, s);
                let d = light.frame.to_world(unproject(q, h));
                let omega = solid_angle_density(q) * (2.0 * s / TILE as f32).powi(2);
                // The nearest hit the mask keeps, and whether the texel's alpha was near the
                // cutoff on the way.
                let (mut best, mut near_cutoff, mut dropped) = (f32::INFINITY, false, false);
                for (i, (p, uv)) in tris.iter().enumerate() {
                    let Some(t) = ray_triangle(d, p[0], p[1], p[2]) else {
                        continue;
                    };
                    if i < 2 {
                        let w = ray_weights(d, p[0], p[1], p[2]);
                        let at = uv[0] * w.x + uv[1] * w.y + uv[2] * w.z;
                        let lod = mask_lod(omega, t, d, *p, *uv, Vec2::splat(MASK as f32));
                        let alpha = sample_alpha(&levels, at, lod);
                        near_cutoff |= (alpha - CUTOFF).abs() < EDGE;
                        if alpha < CUTOFF {
                            dropped = true;
                            continue;
                        }
                    }
                    best = best.min(t);
                }
                tested += 1;
                let stored = got[((tile.y + y) * ATLAS + tile.x + x) as usize] * light.range;
                let wrong = if best.is_finite() {
                    if stored > best * (1.0 + 1e-3) + 1e-4 {
                        Some(&mut missing)
                    } else if stored < best * (1.0 - 1e-3) - 1e-4 {
                        Some(&mut spurious)
                    } else {
                        None
                    }
                } else {
                    (stored < light.range * (1.0 - 1e-4)).then_some(&mut spurious)
                };
                match wrong {
                    Some(_) if near_cutoff => edge += 1,
                    Some(count) => *count += 1,
                    None if dropped && best > 2.9 => through += 1,
                    None if best < 1.6 => wires += 1,
                    None => {}
                }
            }
        }
    }
    let share = (missing + spurious + edge) as f64 / tested as f64;
    println!(
        "{tested} texels: {wires} on the wires, {through} on the wall through the holes; wrong: \
         {missing} missing, {spurious} spurious, {edge} within {EDGE} of the cutoff ({:.4} %)",
        100.0 * share
    );
    // The fence covers about a tenth of the front tile; a third of that is wire.
    assert!(
        wires > 1000 && through > 1000,
        "{wires} wire texels, {through} through the holes"
    );
    assert!(
        share < 5e-3,
        "{missing} missing + {spurious} spurious + {edge} at the cutoff of {tested}"
    );
    // Away from the cutoff the level rule decides: reading level 0 instead gives 13 here.
    assert!(
        missing + spurious <= 2,
        "away from the cutoff: {missing} missing, {spurious} spurious"
    );
    // Without the mask the holes hold the fence's depth: the same texels must differ.
    let opaque = casters(&vb, &ib, None);
    let (plain, ..) = atlas(&ctx, &opaque, UpdatePath::PerMap).unwrap();
    let differ = got.iter().zip(&plain).filter(|(a, b)| a != b).count();
    assert!(
        differ + 100 >= through,
        "the mask changed only {differ} texels, {through} see through it"
    );
}

#[test]
fn bad_masks_are_typed_errors_and_change_nothing() {
    let ctx = gpu();
    let (vb, ib) = buffers(&ctx.device);
    let (view, sampler) = mask_texture(&ctx);
    let mut shadows = match ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        ShadowConfig {
            atlas_size: ATLAS,
            max_lights: 1,
            coverage: Coverage::Exact,
            ..Default::default()
        },
    ) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("skipped: {e}");
            return;
        }
    };
    shadows
        .add_light(ShadowLight::new(Vec3::ZERO, 10.0, TILE))
        .unwrap();
    let read =
        |s: &ShadowMaps| dpsm_bench::gpu::read_depths(&ctx.device, &ctx.queue, s.atlas_texture()).unwrap();
    let update = |s: &mut ShadowMaps, casters: &[Caster]| {
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        let out = s.update(&mut encoder, casters, UpdateOptions::default());
        ctx.queue.submit([encoder.finish()]);
        out
    };
    let good = fence_mask(&vb, &view, &sampler);
    update(&mut shadows, &casters(&vb, &ib, Some(good.clone()))).unwrap();
    let before = read(&shadows);
    let texture = |format, usage| {
        ctx.device
            .create_texture(&wgpu::TextureDescriptor {
                label: None,
                size: wgpu::Extent3d {
                    width: 4,
                    height: 4,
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
    let depth = texture(
        wgpu::TextureFormat::Depth32Float,
        wgpu::TextureUsages::TEXTURE_BINDING,
    );
    let integer = texture(wgpu::TextureFormat::R32Uint, wgpu::TextureUsages::TEXTURE_BINDING);
    let unbound = texture(wgpu::TextureFormat::Rgba8Unorm, wgpu::TextureUsages::COPY_DST);
    let comparison = ctx.device.create_sampler(&wgpu::SamplerDescriptor {
        compare: Some(wgpu::CompareFunction::Less),
        ..Default::default()
    });
    let short = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: 16,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    let uv = |format, offset, stride| UvAttribute {
        format,
        offset,
        stride,
    };
    let f32x2 = wgpu::VertexFormat::Float32x2;
    // What is wrong, the mask, and the problem it must be refused with.
    type Case<'a> = (&'a str, AlphaMask<'a>, fn(&CasterProblem) -> bool);
    let cases: Vec<Case> = vec![
        (
            "an integer UV format",
            AlphaMask {
                uv: uv(wgpu::VertexFormat::Uint32x2, 12, 20),
                ..good.clone()
            },
            |p| matches!(p, CasterProblem::MaskUvFormat(_)),
        ),
        (
            "a UV past its stride",
            AlphaMask {
                uv: uv(f32x2, 16, 20),
                ..good.clone()
            },
            |p| matches!(p, CasterProblem::MaskUvOutsideStride { .. }),
        ),
        (
            "a caster without UVs (a UV slice of two vertices)",
            AlphaMask {
                uvs: short.slice(..),
                uv: UvAttribute::PACKED_F32X2,
                ..good.clone()
            },
            |p| matches!(p, CasterProblem::MaskUvRange { .. }),
        ),
        (
            "a NaN cutoff",
            AlphaMask {
                cutoff: f32::NAN,
                ..good.clone()
            },
            |p| matches!(p, CasterProblem::MaskCutoff(_)),
        ),
        (
            "a depth texture",
            AlphaMask {
                texture: &depth,
                ..good.clone()
            },
            |p| matches!(p, CasterProblem::MaskTexture { .. }),
        ),
        (
            "an integer texture",
            AlphaMask {
                texture: &integer,
                ..good.clone()
            },
            |p| matches!(p, CasterProblem::MaskTexture { .. }),
        ),
        (
            "a texture without TEXTURE_BINDING",
            AlphaMask {
                texture: &unbound,
                ..good.clone()
            },
            |p| matches!(p, CasterProblem::MaskTexture { .. }),
        ),
        (
            "a comparison sampler",
            AlphaMask {
                sampler: &comparison,
                ..good.clone()
            },
            |p| matches!(p, CasterProblem::MaskTexture { .. }),
        ),
    ];
    for (what, mask, expected) in cases {
        match update(&mut shadows, &casters(&vb, &ib, Some(mask))) {
            Err(ShadowError::InvalidCaster { index: 0, problem }) if expected(&problem) => {
                println!("{what}: {problem}");
            }
            other => panic!("{what}: {other:?}"),
        }
        assert!(read(&shadows) == before, "{what} changed the atlas");
    }
    // Raster coverage draws no masks: refused, not drawn opaque.
    let mut raster = ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        ShadowConfig {
            atlas_size: ATLAS,
            max_lights: 1,
            coverage: Coverage::Raster,
            ..Default::default()
        },
    )
    .unwrap();
    raster
        .add_light(ShadowLight::new(Vec3::ZERO, 10.0, TILE))
        .unwrap();
    match update(&mut raster, &casters(&vb, &ib, Some(good))) {
        Err(ShadowError::InvalidCaster {
            index: 0,
            problem: CasterProblem::MaskUnsupported(_),
        }) => {}
        other => panic!("raster coverage with a mask: {other:?}"),
    }
}
