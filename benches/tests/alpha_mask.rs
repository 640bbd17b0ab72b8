//! Alpha-masked casters (`dpsm::AlphaMask`) with exact coverage: a chain-link fence before a
//! wall casts the shadow of its wires, and the wall's depth shows through its holes. The
//! truth is a CPU ray cast that reads the same mask bytes at the same level rule
//! (`dpsm::low_level::exact::mask_lod`) through its own trilinear filter, never the GPU's
//! output; texels whose alpha lies within one filtering step of the cutoff may go either way
//! and are counted apart. The raster passes (the paraboloid's raster mode, both cubes and the
//! perspective spot map) discard the same holes against the same ray cast, at the hardware's
//! level. Bad masks are typed errors that leave the atlas as it was.

mod common;

use common::gpu;
use dpsm::low_level::cube::cube_texel_direction;
use dpsm::low_level::exact::{mask_lod, ray_triangle, ray_weights};
use dpsm::projection::{solid_angle_density, texel_center_q, unproject};
use dpsm::{
    AlphaMask, Caster, CasterIndices, CasterProblem, Coverage, CubeConfig, CubeDepth, CubeShadowMaps,
    PositionAttribute, ShadowConfig, ShadowError, ShadowLight, ShadowMaps, SpotMapConfig, SpotShadowMaps,
    UpdateOptions, UpdatePath, UvAttribute,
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

/// One texel's centre ray cast on the CPU through the scene and the mask.
struct Cast {
    /// The nearest hit the mask keeps (infinite where there is none).
    kept: f32,
    /// Where the ray meets the fence: its distance, the filtered alpha there at the level rule
    /// and the hit's position in the fence's plane.
    fence: Option<(f32, f32, Vec2)>,
    /// Where it meets the wall.
    wall: Option<f32>,
}

/// Casts the unit ray `d` of a texel of solid angle `omega` through `tris` (the fence first,
/// masked by `levels`; see [`triangles`]).
fn cast(levels: &[Vec<[u8; 4]>], tris: &[([Vec3; 3], [Vec2; 3])], d: Vec3, omega: f32) -> Cast {
    let mut out = Cast {
        kept: f32::INFINITY,
        fence: None,
        wall: None,
    };
    for (i, (p, uv)) in tris.iter().enumerate() {
        let Some(t) = ray_triangle(d, p[0], p[1], p[2]) else {
            continue;
        };
        if i < 2 {
            let w = ray_weights(d, p[0], p[1], p[2]);
            let at = uv[0] * w.x + uv[1] * w.y + uv[2] * w.z;
            let lod = mask_lod(omega, t, d, *p, *uv, Vec2::splat(MASK as f32));
            let alpha = sample_alpha(levels, at, lod);
            out.fence = Some((t, alpha, (d * t).truncate()));
            if alpha < CUTOFF {
                continue;
            }
        } else {
            out.wall = Some(t);
        }
        out.kept = out.kept.min(t);
    }
    out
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

/// A one-light atlas (1024², no light yet) of `coverage`.
fn one_light_maps(ctx: &GpuContext, coverage: Coverage) -> ShadowMaps {
    ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        ShadowConfig {
            atlas_size: ATLAS,
            max_lights: 1,
            coverage,
            ..Default::default()
        },
    )
    .unwrap()
}

/// A one-light atlas of `casters` (tile 256², atlas 1024²) drawn on `path`, as depths, with the
/// maps' layout; `None` where the device has no exact coverage or no such path.
fn atlas(
    ctx: &GpuContext,
    casters: &[Caster],
    path: UpdatePath,
) -> Option<(Vec<f32>, ShadowMaps, dpsm::LightId)> {
    // Only a device without exact coverage skips: a pass that fails to build is a failure.
    if !dpsm::exact_supported(&ctx.device) {
        return None;
    }
    let mut shadows = one_light_maps(ctx, Coverage::Exact);
    if !shadows.supports(path) {
        return None;
    }
    let (id, depths) = draw_light(
        ctx,
        &mut shadows,
        ShadowLight::new(Vec3::ZERO, 10.0, TILE),
        casters,
        path,
    );
    Some((depths, shadows, id))
}

/// Adds `light` to `shadows`, draws `casters` into its tiles on `path` and reads the atlas back
/// as depths.
fn draw_light(
    ctx: &GpuContext,
    shadows: &mut ShadowMaps,
    light: ShadowLight,
    casters: &[Caster],
    path: UpdatePath,
) -> (dpsm::LightId, Vec<f32>) {
    let id = shadows.add_light(light).unwrap();
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    let options = UpdateOptions {
        path,
        ..Default::default()
    };
    shadows.update(&mut encoder, casters, options).unwrap();
    ctx.queue.submit([encoder.finish()]);
    let depths = dpsm_bench::gpu::read_depths(&ctx.device, &ctx.queue, shadows.atlas_texture()).unwrap();
    (id, depths)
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
                let hit = cast(&levels, &tris, d, omega);
                let best = hit.kept;
                let near_cutoff = hit.fence.is_some_and(|(_, a, _)| (a - CUTOFF).abs() < EDGE);
                let dropped = hit.fence.is_some_and(|(_, a, _)| a < CUTOFF);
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

/// How far from the cutoff a raster pass's alpha may lie and the texel still go either way:
/// the hardware picks the level from the UV's screen derivatives (the longer axis of the
/// footprint, where [`mask_lod`] takes the area's square root) and filters in fixed point.
const RASTER_EDGE: f32 = 0.1;

/// The raster maps' texels as rays: per texel its unit direction, its solid angle and the
/// distance along the ray that the map stores.
type Rays = Vec<(Vec3, f32, f32)>;

/// The fence's texels of a raster map (`rays`), classified against the ray cast: whether the
/// stored distance is nearer the fence's hit or the wall's, against whether the mask keeps the
/// fence there. Texels within 10 cm of the fence's outline are left out (the paraboloid raster
/// covers the chords of its 2 m edges' curved images, some texels inside them). Returns (fence texels, those that see
/// the wall through a hole, wrong, wrong within [`RASTER_EDGE`] of the cutoff).
fn classify(rays: &Rays) -> (u32, u32, u32, u32) {
    let (levels, tris) = (mask_levels(), triangles());
    let (mut fence, mut through, mut wrong, mut edge) = (0, 0, 0, 0);
    for &(d, omega, stored) in rays {
        let hit = cast(&levels, &tris, d, omega);
        let (Some((tf, alpha, at)), Some(tw)) = (hit.fence, hit.wall) else {
            continue;
        };
        if at.abs().max_element() > 0.9 {
            continue;
        }
        fence += 1;
        let sees_wall = (stored - tw).abs() < (stored - tf).abs();
        through += sees_wall as u32;
        if sees_wall != (alpha < CUTOFF) {
            if (alpha - CUTOFF).abs() < RASTER_EDGE {
                edge += 1;
            } else {
                wrong += 1;
            }
        }
    }
    (fence, through, wrong, edge)
}

/// The scene in a raster paraboloid atlas (`Coverage::Raster`) on `path`, as rays. The light's
/// front pole looks at the fence: with the default frame the fence straddles the rim, where the
/// raster mode's chords of two big quads lose whole texel rows (docs/design.md), which is not
/// what this test is about.
fn raster_atlas(ctx: &GpuContext, casters: &[Caster], path: UpdatePath) -> Option<Rays> {
    let mut shadows = one_light_maps(ctx, Coverage::Raster);
    if !shadows.supports(path) {
        return None;
    }
    let light = ShadowLight {
        frame: dpsm::LightFrame::looking(Vec3::ZERO, -Vec3::Z),
        ..ShadowLight::new(Vec3::ZERO, 10.0, TILE)
    };
    let (id, depths) = draw_light(ctx, &mut shadows, light, casters, path);
    let s = light.tile_scale(shadows.guard_scale());
    let mut rays = Rays::new();
    for (h, tile) in shadows.tiles(id).unwrap().maps() {
        for y in 0..TILE {
            for x in 0..TILE {
                let q = texel_center_q(x, y, TILE, s);
                let d = light.frame.to_world(unproject(q, h));
                let omega = solid_angle_density(q) * (2.0 * s / TILE as f32).powi(2);
                let stored = depths[((tile.y + y) * ATLAS + tile.x + x) as usize] * light.range;
                rays.push((d, omega, stored));
            }
        }
    }
    Some(rays)
}

/// The scene in a cube of `depth` (face 256², six passes), as rays; `None` where the backend
/// cannot read a cube array back (GL, see `engine_cube.rs`).
fn cube(ctx: &GpuContext, casters: &[Caster], depth: CubeDepth) -> Option<Rays> {
    const FACE: u32 = 256;
    if ctx.device.adapter_info().backend == wgpu::Backend::Gl {
        return None;
    }
    let config = CubeConfig {
        depth,
        ..CubeConfig::new(FACE, 1)
    };
    let mut cubes = CubeShadowMaps::new(&ctx.device, &ctx.queue, config).unwrap();
    cubes.add_light(ShadowLight::new(Vec3::ZERO, 10.0, FACE)).unwrap();
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    cubes.update(&mut encoder, casters, Default::default()).unwrap();
    ctx.queue.submit([encoder.finish()]);
    let texels = dpsm_bench::gpu::read_depths(&ctx.device, &ctx.queue, cubes.texture()).unwrap();
    let mut rays = Rays::new();
    for face in 0..6 {
        for y in 0..FACE {
            for x in 0..FACE {
                let d = cube_texel_direction(face, x, y, FACE);
                // The face's texel: (2 / FACE)² of face coordinates at density cos³ of the
                // angle off the axis, the axis component of the unit direction.
                let axis = d.abs().max_element();
                let omega = (2.0 / FACE as f32).powi(2) * axis.powi(3);
                let v = texels[(face as u32 * FACE * FACE + y * FACE + x) as usize];
                let stored = match depth {
                    CubeDepth::Radial => v * 10.0,
                    // near / z, z along the face's axis.
                    CubeDepth::Perspective { near } => near / v / axis,
                };
                rays.push((d, omega, stored));
            }
        }
    }
    Some(rays)
}

/// The scene in a perspective spot map (120°, 256², looking down -Z at the fence), as rays.
fn spot(ctx: &GpuContext, casters: &[Caster]) -> Rays {
    const MAP: u32 = 256;
    let config = SpotMapConfig::new(MAP, 1);
    let mut maps = SpotShadowMaps::new(&ctx.device, &ctx.queue, config).unwrap();
    let light = ShadowLight::spot(Vec3::ZERO, -Vec3::Z, 120f32.to_radians(), 10.0, MAP).unwrap();
    maps.add_light(light).unwrap();
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    maps.update(&mut encoder, casters, Default::default()).unwrap();
    ctx.queue.submit([encoder.finish()]);
    let texels = dpsm_bench::gpu::read_depths(&ctx.device, &ctx.queue, maps.texture()).unwrap();
    let t = 60f32.to_radians().tan();
    let mut rays = Rays::new();
    for j in 0..MAP {
        for i in 0..MAP {
            // The image plane at z = 1 (u right, v down), a texel (2t / MAP)² of it at density
            // cos³ of the angle off the axis.
            let x = (2.0 * (i as f32 + 0.5) / MAP as f32 - 1.0) * t;
            let y = (1.0 - 2.0 * (j as f32 + 0.5) / MAP as f32) * t;
            let plane = Vec3::new(x, y, 1.0);
            let d = light.frame.to_world(plane).normalize();
            let omega = (2.0 * t / MAP as f32).powi(2) / plane.length().powi(3);
            // near / l.z, l.z along the axis.
            let z = config.near / texels[(j * MAP + i) as usize];
            rays.push((d, omega, z * plane.length()));
        }
    }
    rays
}

#[test]
fn raster_passes_discard_where_the_mask_has_holes() {
    let ctx = gpu();
    let (vb, ib) = buffers(&ctx.device);
    let (view, sampler) = mask_texture(&ctx);
    let masked = casters(&vb, &ib, Some(fence_mask(&vb, &view, &sampler)));
    let opaque = casters(&vb, &ib, None);
    let mut maps: Vec<(String, Rays)> = Vec::new();
    for path in [UpdatePath::PerMap, UpdatePath::Instanced, UpdatePath::GpuDriven] {
        if let Some(rays) = raster_atlas(&ctx, &masked, path) {
            // Every raster path keeps the per-map path's texels (to rounding: the instanced
            // passes place the tile in the atlas's clip space).
            if let Some((_, first)) = maps.first() {
                let differ = first
                    .iter()
                    .zip(&rays)
                    .filter(|(a, b)| (a.2 - b.2).abs() > 1e-4 * a.2)
                    .count();
                assert_eq!(
                    differ, 0,
                    "raster {path:?} differs from the per-map path in {differ} texels"
                );
            }
            maps.push((format!("paraboloid raster, {path:?}"), rays));
        }
    }
    for depth in [CubeDepth::Radial, CubeDepth::Perspective { near: 0.05 }] {
        match cube(&ctx, &masked, depth) {
            Some(rays) => maps.push((format!("cube, {depth:?}"), rays)),
            None => println!("skipped the cubes: GL cannot read a cube array back texel by texel"),
        }
    }
    maps.push(("perspective spot".into(), spot(&ctx, &masked)));
    let mut failed = Vec::new();
    for (what, rays) in &maps {
        let (fence, through, wrong, edge) = classify(rays);
        let open = through as f64 / fence as f64;
        println!(
            "{what}: {fence} fence texels, {through} see the wall ({open:.3}); wrong: {wrong}, \
             and {edge} within {RASTER_EDGE} of the cutoff"
        );
        // The holes are (10/16)² = 39 % of the fence's area; a texel's share depends on where
        // its rays fall, so only roughly.
        if fence < 3000 || !(0.3..0.5).contains(&open) || wrong as f64 > 2e-3 * fence as f64 {
            failed.push(what.clone());
        }
    }
    assert!(failed.is_empty(), "wrong against the ray cast: {failed:?}");
    // The opaque fence covers its holes: the same classification fails.
    let (fence, through, ..) = classify(&spot(&ctx, &opaque));
    assert!(through * 100 < fence, "opaque: {through} of {fence} see the wall");
}

#[test]
fn bad_masks_are_typed_errors_and_change_nothing() {
    let ctx = gpu();
    let (vb, ib) = buffers(&ctx.device);
    let (view, sampler) = mask_texture(&ctx);
    if !dpsm::exact_supported(&ctx.device) {
        eprintln!("skipped: this device has no exact coverage");
        return;
    }
    let mut shadows = one_light_maps(&ctx, Coverage::Exact);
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
    for (what, mask, expected) in cases.clone() {
        match update(&mut shadows, &casters(&vb, &ib, Some(mask))) {
            Err(ShadowError::InvalidCaster { index: 0, problem }) if expected(&problem) => {
                println!("{what}: {problem}");
            }
            other => panic!("{what}: {other:?}"),
        }
        assert!(read(&shadows) == before, "{what} changed the atlas");
    }
    // Raster coverage refuses the same masks, and its atlas stays as it was too.
    let mut raster = one_light_maps(&ctx, Coverage::Raster);
    raster
        .add_light(ShadowLight::new(Vec3::ZERO, 10.0, TILE))
        .unwrap();
    update(&mut raster, &casters(&vb, &ib, Some(good.clone()))).unwrap();
    let before = read(&raster);
    for (what, mask, expected) in cases {
        match update(&mut raster, &casters(&vb, &ib, Some(mask))) {
            Err(ShadowError::InvalidCaster { index: 0, problem }) if expected(&problem) => {}
            other => panic!("raster, {what}: {other:?}"),
        }
        assert!(read(&raster) == before, "raster, {what} changed the atlas");
    }
}
