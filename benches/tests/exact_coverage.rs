//! Exact coverage: the bound holds every texel whose ray meets the triangle (against a brute
//! force ray cast of every texel), the WGSL twins agree with the Rust ones, shared edges leave
//! no gap in a real atlas, and the error cases are typed.

mod common;

use common::{dispatch, gpu, Rng};
use dpsm::low_level::exact::{exact_bound, ray_triangle, BoundTile, EMPTY_BOX};
use dpsm::projection::{texel_center_q, unproject};
use dpsm::{Caster, Coverage, Hemisphere, LightFrame, PositionAttribute, ShadowConfig, ShadowError};
use dpsm::{ShadowLight, ShadowMaps};
use glam::{Vec3, Vec4};
use wgpu::util::DeviceExt;

/// Triangles relative to the light, in a hemisphere's frame, of every kind the bound must
/// handle: anywhere in a box around the light (crossing the seam, wrapping the light,
/// containing the pole or the antipode), small ones in random directions and along the seam
/// and the antipode, big floor-like ones, and ones nearly edge-on to the light.
fn triangles(rng: &mut Rng, n: usize) -> Vec<[Vec3; 3]> {
    let mut out = Vec::new();
    let v = |rng: &mut Rng, scale: f32| (Vec3::new(rng.f32(), rng.f32(), rng.f32()) * 2.0 - 1.0) * scale;
    for i in 0..n {
        let t = match i % 6 {
            0 => [v(rng, 3.0), v(rng, 3.0), v(rng, 3.0)],
            1 => {
                let c = rng.unit() * (0.5 + 4.0 * rng.f32());
                let size = c.length() * (0.01 + 0.4 * rng.f32());
                [c + v(rng, size), c + v(rng, size), c + v(rng, size)]
            }
            2 => {
                // Along the seam: direction z in [-0.15, 0.15].
                let u = rng.unit();
                let c = Vec3::new(u.x, u.y, 0.3 * (rng.f32() - 0.5)).normalize() * 2.0;
                let size = 0.05 + 1.5 * rng.f32();
                [c + v(rng, size), c + v(rng, size), c + v(rng, size)]
            }
            3 => {
                // Near the antipode (0, 0, -1).
                let c = Vec3::new(0.4 * (rng.f32() - 0.5), 0.4 * (rng.f32() - 0.5), -1.0).normalize() * 2.0;
                let size = 0.02 + 0.6 * rng.f32();
                [c + v(rng, size), c + v(rng, size), c + v(rng, size)]
            }
            4 => {
                // A big floor triangle below (or above) the light, at 0.2 to 2 m.
                let h = (0.2 + 1.8 * rng.f32()) * if rng.f32() < 0.7 { 1.0 } else { -1.0 };
                let w = |rng: &mut Rng| Vec3::new(20.0 * (rng.f32() - 0.5), 20.0 * (rng.f32() - 0.5), h);
                [w(rng), w(rng), w(rng)]
            }
            _ => {
                // Nearly edge-on: a plane 1e-3 to 1e-1 m from the light.
                let n = rng.unit();
                let d = 10f32.powf(-3.0 + 2.0 * rng.f32());
                let (e1, e2) = n.any_orthonormal_pair();
                let p = |rng: &mut Rng| n * d + e1 * 4.0 * (rng.f32() - 0.5) + e2 * 4.0 * (rng.f32() - 0.5);
                [p(rng), p(rng), p(rng)]
            }
        };
        out.push(t);
    }
    out
}

#[test]
fn bound_holds_every_texel_whose_ray_meets_the_triangle() {
    let mut rng = Rng(0x5eed_c0ffee);
    let tris = triangles(&mut rng, 1200);
    let tile = 48u32;
    let range = 50.0;
    let (mut hits, mut full, mut empty) = (0u64, 0, 0);
    for s in [1.0f32, 1.3] {
        let dirs: Vec<(glam::Vec2, Vec3)> = (0..tile * tile)
            .map(|i| {
                let q = texel_center_q(i % tile, i / tile, tile, s);
                (q, unproject(q, Hemisphere::Front))
            })
            .collect();
        for (k, [a, b, c]) in tris.iter().enumerate() {
            // No margin: the bound itself must hold every hit (up to rounding, 1e-4 in q).
            let bx = exact_bound(
                [*a, *b, *c],
                BoundTile {
                    s,
                    margin: 0.0,
                    range,
                },
            );
            if bx == Vec4::new(-s, -s, s, s) {
                full += 1;
            }
            let mut any = false;
            for (q, d) in &dirs {
                let Some(t) = ray_triangle(*d, *a, *b, *c) else {
                    continue;
                };
                if t >= range {
                    continue;
                }
                any = true;
                hits += 1;
                let e = 1e-4;
                assert!(
                    q.x >= bx.x - e && q.x <= bx.z + e && q.y >= bx.y - e && q.y <= bx.w + e,
                    "triangle {k} {:?}: texel q {q:?} is hit at {t} but outside the bound {bx:?} (s {s})",
                    [a, b, c]
                );
            }
            if bx == EMPTY_BOX {
                empty += 1;
                assert!(!any, "triangle {k}: empty bound but hit");
            }
        }
    }
    println!("{hits} texel hits, {full} whole-tile bounds, {empty} empty bounds");
    // Not vacuous: many hits, and bounds of every kind.
    assert!(hits > 100_000, "{hits}");
    assert!(full > 0 && empty > 0, "{full} {empty}");
}

/// Runs `kernel` (with `dpsm::exact_coverage`) over `cases`, a thread per case reading its
/// vec4 rows from binding 0 and writing `outputs` vec4s to binding 1; returns those, in order.
fn run_exact_kernel<const N: usize>(
    ctx: &dpsm_bench::gpu::GpuContext,
    kernel: &str,
    cases: &[[Vec4; N]],
    outputs: usize,
) -> Vec<Vec4> {
    let input: Vec<f32> = cases
        .iter()
        .flat_map(|c| c.iter().flat_map(|v| v.to_array()))
        .collect();
    let bytes = dispatch(
        ctx,
        &dpsm::wgsl::Composer::new()
            .import("dpsm::exact_coverage")
            .compose(kernel)
            .expect("the kernel composes"),
        "main",
        &[bytemuck::cast_slice(&input)],
        (cases.len() * outputs * 16) as u64,
        cases.len() as u32,
        None,
    );
    bytemuck::pod_collect_to_vec::<u8, f32>(&bytes)
        .chunks_exact(4)
        .map(Vec4::from_slice)
        .collect()
}

const KERNEL: &str = r#"
struct Case {
    a: vec4<f32>,
    b: vec4<f32>,
    c: vec4<f32>,
    // x: s, y: margin, z: range
    params: vec4<f32>,
    dir: vec4<f32>,
}

struct Out {
    bound: vec4<f32>,
    hit: vec4<f32>,
}

@group(0) @binding(0) var<storage, read> cases: array<Case>;
@group(0) @binding(1) var<storage, read_write> results: array<Out>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&cases) {
        return;
    }
    let k = cases[i];
    var o: Out;
    o.bound = dpsm_exact_bound(k.a.xyz, k.b.xyz, k.c.xyz, k.params.x, k.params.y, k.params.z);
    o.hit = vec4<f32>(dpsm_ray_triangle(k.dir.xyz, k.a.xyz, k.b.xyz, k.c.xyz), 0.0, 0.0, 0.0);
    results[i] = o;
}
"#;

#[test]
fn wgsl_bound_and_ray_test_match_rust() {
    let ctx = gpu();
    let mut rng = Rng(0xface_b00c);
    let tris = triangles(&mut rng, 30_000);
    let mut cases: Vec<[Vec4; 5]> = Vec::new();
    for (i, [a, b, c]) in tris.iter().enumerate() {
        let s = if i % 2 == 0 { 1.0 } else { 1.25 };
        // Half the rays through a point of the triangle, half anywhere.
        let d = if i % 4 < 2 {
            let (u, v) = (rng.f32(), rng.f32());
            let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
            (*a + (*b - *a) * u + (*c - *a) * v).normalize()
        } else {
            rng.unit()
        };
        cases.push([
            Vec4::from((*a, 0.0)),
            Vec4::from((*b, 0.0)),
            Vec4::from((*c, 0.0)),
            Vec4::new(s, s / 512.0, 30.0, 0.0),
            Vec4::from((d, 0.0)),
        ]);
    }
    let out = run_exact_kernel(&ctx, KERNEL, &cases, 2);
    let (mut hits, mut boxes, mut near_edge) = (0, 0, 0);
    for (i, k) in cases.iter().enumerate() {
        let (a, b, c, d) = (k[0].truncate(), k[1].truncate(), k[2].truncate(), k[4].truncate());
        let (gpu_box, gpu_t) = (out[2 * i], out[2 * i + 1].x);
        let cpu_box = exact_bound(
            [a, b, c],
            BoundTile {
                s: k[3].x,
                margin: k[3].y,
                range: k[3].z,
            },
        );
        let empty = |b: Vec4| b.x > b.z || b.y > b.w;
        if empty(cpu_box) || empty(gpu_box) {
            assert!(
                empty(cpu_box) && empty(gpu_box),
                "case {i}: GPU {gpu_box:?} vs CPU {cpu_box:?}"
            );
        } else {
            boxes += 1;
            let err = (gpu_box - cpu_box).abs().max_element();
            assert!(
                err < 1e-3,
                "case {i} {:?}: GPU bound {gpu_box:?} vs CPU {cpu_box:?}",
                [a, b, c]
            );
        }
        match ray_triangle(d, a, b, c) {
            Some(t) if gpu_t >= 0.0 => {
                hits += 1;
                // t = det / (d · n): its rounding grows as the ray grazes the plane (and the
                // GL backend on llvmpipe rounds more than Vulkan: 5e-5 of t measured).
                let cos = d.dot((b - a).cross(c - a).normalize()).abs().max(1e-3);
                assert!(
                    (gpu_t - t).abs() <= 1e-4 * t.max(1.0) / cos,
                    "case {i}: GPU t {gpu_t} vs CPU {t} (cosine {cos})"
                );
            }
            None if gpu_t < 0.0 => {}
            cpu => {
                // Only a ray within float rounding of an edge's plane may differ.
                let grazing = [(a, b), (b, c), (c, a)]
                    .iter()
                    .map(|(p, q)| (d.dot(p.cross(*q)) / p.cross(*q).length()).abs())
                    .fold(f32::INFINITY, f32::min);
                assert!(
                    grazing < 1e-5,
                    "case {i}: GPU t {gpu_t} vs CPU {cpu:?}, {grazing} rad from an edge"
                );
                near_edge += 1;
            }
        }
    }
    println!("{hits} hits, {boxes} non-empty bounds, {near_edge} rays on an edge");
    assert!(hits > 5_000 && boxes > 10_000, "{hits} {boxes}");
    assert!(near_edge < 10, "{near_edge}");
}

const STRIP_KERNEL: &str = r#"
struct Case {
    a: vec4<f32>,
    b: vec4<f32>,
    c: vec4<f32>,
    // x: s, y: tile side (texels), z: range
    params: vec4<f32>,
}

struct Out {
    // The texel range (first.x, first.y, last.x, last.y) and the strip's kind.
    range: vec4<f32>,
    kind: vec4<f32>,
    p01: vec4<f32>,
    p23: vec4<f32>,
}

@group(0) @binding(0) var<storage, read> cases: array<Case>;
@group(0) @binding(1) var<storage, read_write> results: array<Out>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&cases) {
        return;
    }
    let k = cases[i];
    let s = k.params.x;
    let side = k.params.y;
    let r = dpsm_exact_texel_range(k.a.xyz, k.b.xyz, k.c.xyz, s, side, k.params.z);
    var o: Out;
    o.range = r;
    o.kind = vec4<f32>(0.0);
    if r.x <= r.z {
        let small = dpsm_exact_quick_bound(k.a.xyz, k.b.xyz, k.c.xyz, s, dpsm_exact_margin(s, side), k.params.z).state == DPSM_EXACT_DONE;
        let strip = dpsm_exact_strip(k.a.xyz, k.b.xyz, k.c.xyz, s, side, dpsm_exact_range_box(r, s, side), small);
        o.kind = vec4<f32>(f32(strip.kind), 0.0, 0.0, 0.0);
        o.p01 = vec4<f32>(strip.p0, strip.p1);
        o.p23 = vec4<f32>(strip.p2, strip.p3);
    }
    results[i] = o;
}
"#;

/// The exact passes draw a record as its covering strip (`dpsm_exact_strip`: the chord
/// triangle pushed out by the largest edge sagitta, or the band along its longest edge) where
/// that is smaller than its box, for triangles small enough for the quick bound and for any
/// triangle in the front hemisphere. Every texel centre whose ray meets the triangle (the Rust
/// ray test, a brute force over the box) must lie inside the strip by more than the
/// rasterizer's snapping (1/256 texel), or a texel would be lost.
#[test]
fn the_covering_strip_holds_every_texel_whose_ray_meets_the_triangle() {
    let ctx = gpu();
    let mut rng = Rng(0x57_1a_b0_0d);
    let mut tris = triangles(&mut rng, 6_000);
    // Slivers and big triangles in front: the band's and the in-front rule's cases.
    for _ in 0..2_000 {
        let c = Vec3::new(rng.f32() - 0.5, rng.f32() - 0.5, 0.05 + rng.f32()).normalize()
            * (1.0 + 20.0 * rng.f32());
        let along = rng.unit() * c.length() * (0.2 + 2.0 * rng.f32());
        let across = rng.unit() * c.length() * 0.02 * rng.f32();
        let t = [c - along, c + along, c + across];
        if t.iter().all(|v| v.z >= 0.0) {
            tris.push(t);
        }
    }
    let side = 256.0f32;
    let range = 60.0f32;
    let cases: Vec<[Vec4; 4]> = tris
        .iter()
        .enumerate()
        .map(|(i, [a, b, c])| {
            let s = if i % 2 == 0 { 1.0 } else { 1.25 };
            [
                Vec4::from((*a, 0.0)),
                Vec4::from((*b, 0.0)),
                Vec4::from((*c, 0.0)),
                Vec4::new(s, side, range, 0.0),
            ]
        })
        .collect();
    let out = run_exact_kernel(&ctx, STRIP_KERNEL, &cases, 4);
    let cross = |u: glam::Vec2, v: glam::Vec2| u.x * v.y - u.y * v.x;
    // How far q lies inside the triangle (p, q1, q2), either winding: the least distance to
    // its edges' lines, negative outside.
    let inside = |q: glam::Vec2, t: [glam::Vec2; 3]| {
        let sign = cross(t[1] - t[0], t[2] - t[0]).signum();
        (0..3)
            .map(|k| {
                let (p0, p1) = (t[k], t[(k + 1) % 3]);
                sign * cross(p1 - p0, q - p0) / (p1 - p0).length()
            })
            .fold(f32::INFINITY, f32::min)
    };
    let (mut kinds, mut checked) = ([0u32; 3], 0u64);
    for (i, k) in cases.iter().enumerate() {
        let (r, kind) = (out[4 * i], out[4 * i + 1].x as u32);
        if r.x > r.z || kind == 0 {
            continue;
        }
        kinds[kind as usize] += 1;
        let (p01, p23) = (out[4 * i + 2], out[4 * i + 3]);
        let p = [
            p01.truncate().truncate(),
            glam::Vec2::new(p01.z, p01.w),
            p23.truncate().truncate(),
            glam::Vec2::new(p23.z, p23.w),
        ];
        let s = k[3].x;
        let texel = 2.0 * s / side;
        let (a, b, c) = (k[0].truncate(), k[1].truncate(), k[2].truncate());
        for y in r.y as u32..=r.w as u32 {
            for x in r.x as u32..=r.z as u32 {
                // The range's indices run along +q on both axes (dpsm_exact_snap).
                let q = glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5) * texel - s;
                match ray_triangle(unproject(q, Hemisphere::Front), a, b, c) {
                    Some(t) if t < range => {}
                    _ => continue,
                }
                checked += 1;
                // The covering triangle p0, p1, p2, or the band's rectangle p0, p1, p3, p2 (its
                // two triangles share the diagonal p1 p2, which the rasterizer covers once).
                let depth = if kind == 2 {
                    [(p[0], p[1]), (p[1], p[3]), (p[3], p[2]), (p[2], p[0])]
                        .iter()
                        .map(|&(p0, p1)| {
                            let sign = cross(p[1] - p[0], p[2] - p[0]).signum();
                            sign * cross(p1 - p0, q - p0) / (p1 - p0).length()
                        })
                        .fold(f32::INFINITY, f32::min)
                } else {
                    inside(q, [p[0], p[1], p[2]])
                };
                assert!(
                    depth > texel / 256.0,
                    "case {i} {:?}: texel ({x}, {y}) is hit but {} texels inside the strip (kind {kind}) {p:?}",
                    [a, b, c],
                    depth / texel
                );
            }
        }
    }
    println!(
        "{checked} hit texels checked in {} covering triangles and {} bands",
        kinds[1], kinds[2]
    );
    assert!(
        kinds[1] > 500 && kinds[2] > 500 && checked > 100_000,
        "{kinds:?} {checked}"
    );
}

/// A light 1 m above the centre of a regular 64-gon floor fan of radius 4 m: every texel of
/// the front tile whose ray meets the polygon must be written, at the plane's distance, and
/// none outside it. The fan's edges run through the pole, where every spoke meets.
#[test]
fn a_triangle_fan_leaves_no_gap_and_no_overhang() {
    let ctx = gpu();
    let (device, queue) = (&ctx.device, &ctx.queue);
    let n = 64;
    let mut pos = vec![Vec3::new(0.0, 0.0, 0.0)];
    for k in 0..n {
        let a = std::f32::consts::TAU * k as f32 / n as f32;
        pos.push(Vec3::new(4.0 * a.cos(), 0.0, 4.0 * a.sin()));
    }
    let mut idx: Vec<u32> = Vec::new();
    for k in 0..n {
        idx.extend([0, 1 + k, 1 + (k + 1) % n]);
    }
    let usage = wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::INDEX | wgpu::BufferUsages::STORAGE;
    let vb = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(&pos),
        usage,
    });
    let ib = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(&idx),
        usage,
    });
    let tile = 256u32;
    let mut shadows = ShadowMaps::new(
        device,
        queue,
        ShadowConfig {
            atlas_size: 512,
            max_lights: 1,
            coverage: Coverage::Exact,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(shadows.coverage(), Coverage::Exact);
    let light_pos = Vec3::new(0.0, 1.0, 0.0);
    let id = shadows
        .add_light(ShadowLight::new(light_pos, 10.0, tile))
        .unwrap();
    let caster = Caster {
        vertices: vb.slice(..),
        position: PositionAttribute::PACKED_F32X3,
        indices: Some(dpsm::CasterIndices {
            buffer: ib.slice(..),
            format: wgpu::IndexFormat::Uint32,
            base_vertex: 0,
        }),
        range: 0..idx.len() as u32,
        model: glam::Mat4::IDENTITY,
        bounds: None,
        dynamic: false,
        faces: dpsm::Faces::Both,
        mask: None,
    };
    let mut encoder = device.create_command_encoder(&Default::default());
    shadows
        .update(&mut encoder, &[caster], dpsm::UpdateOptions::default())
        .unwrap();
    queue.submit([encoder.finish()]);
    let atlas = dpsm_bench::gpu::read_depths(device, queue, shadows.atlas_texture()).unwrap();
    let front = shadows.tiles(id).unwrap().front;
    let frame = LightFrame::new(light_pos);
    let (mut inside, mut bad) = (0, Vec::new());
    for y in 0..tile {
        for x in 0..tile {
            let q = texel_center_q(x, y, tile, shadows.guard_scale());
            let d = frame.to_world(unproject(q, Hemisphere::Front));
            let stored = atlas[((front.y + y) * 512 + front.x + x) as usize];
            // The ray meets the floor plane y = 0 at t = 1 / -d.y; inside the 64-gon when its
            // distance from the centre, over the apothem's direction, stays within it.
            let expect = (d.y < 0.0)
                .then(|| {
                    let t = 1.0 / -d.y;
                    let p = light_pos + d * t;
                    let ang = p.z.atan2(p.x).rem_euclid(std::f32::consts::TAU / n as f32);
                    let half = std::f32::consts::PI / n as f32;
                    let apothem = 4.0 * half.cos();
                    ((p.x * p.x + p.z * p.z).sqrt() * (ang - half).cos() <= apothem).then_some(t)
                })
                .flatten();
            match expect {
                Some(t) => {
                    inside += 1;
                    if (stored * 10.0 - t).abs() > 1e-3 * t {
                        bad.push((x, y, stored * 10.0, Some(t)));
                    }
                }
                None if stored < 1.0 => bad.push((x, y, stored * 10.0, None)),
                None => {}
            }
        }
    }
    assert!(inside > 30_000, "{inside}");
    // Texels whose centre lies within rounding of the rim may go either way.
    assert!(
        bad.len() <= 4,
        "{} wrong texels of {inside}: {:?}",
        bad.len(),
        &bad[..bad.len().min(10)]
    );
}

#[test]
fn exact_coverage_says_what_a_caster_lacks() {
    let ctx = gpu();
    let (device, queue) = (&ctx.device, &ctx.queue);
    let vb = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(&[Vec3::ZERO, Vec3::X, Vec3::Y]),
        usage: wgpu::BufferUsages::VERTEX,
    });
    let caster = Caster {
        vertices: vb.slice(..),
        position: PositionAttribute::PACKED_F32X3,
        indices: None,
        range: 0..3,
        model: glam::Mat4::from_translation(Vec3::new(0.0, -1.0, 0.0)),
        bounds: None,
        faces: dpsm::Faces::Both,
        mask: None,
        dynamic: false,
    };
    let config = |coverage| ShadowConfig {
        atlas_size: 256,
        max_lights: 1,
        coverage,
        ..Default::default()
    };
    let mut exact = ShadowMaps::new(device, queue, config(Coverage::Exact)).unwrap();
    exact.add_light(ShadowLight::new(Vec3::ZERO, 5.0, 64)).unwrap();
    let mut encoder = device.create_command_encoder(&Default::default());
    match exact.update(
        &mut encoder,
        std::slice::from_ref(&caster),
        dpsm::UpdateOptions::default(),
    ) {
        Err(ShadowError::InvalidCaster { index: 0, problem }) => {
            assert_eq!(problem, dpsm::CasterProblem::NoStorage("vertex"));
            let message = problem.to_string();
            assert!(
                message.contains("STORAGE") && message.contains("Coverage::Raster"),
                "{message}"
            )
        }
        other => panic!("expected a missing-STORAGE error, got {other:?}"),
    }
    // The raster mode draws the same caster.
    let mut raster = ShadowMaps::new(device, queue, config(Coverage::Raster)).unwrap();
    assert_eq!(raster.coverage(), Coverage::Raster);
    raster.add_light(ShadowLight::new(Vec3::ZERO, 5.0, 64)).unwrap();
    let stats = raster
        .update(&mut encoder, &[caster], dpsm::UpdateOptions::default())
        .unwrap();
    assert_eq!(stats.triangles, 2);
    queue.submit([encoder.finish()]);
}

/// The exact atlas of `scene` drawn on `path` with the exact pass tuned by `exact`
/// ([`common::paraboloid_atlas`]), and what the setup counted.
fn exact_atlas(
    ctx: &dpsm_bench::gpu::GpuContext,
    scene: &dpsm_bench::scene::Scene,
    exact: dpsm::ExactOptions,
    path: dpsm::UpdatePath,
) -> (Vec<u32>, dpsm::ExactWork) {
    let gpu_scene = dpsm_bench::scene::GpuScene::upload(&ctx.device, None, scene).unwrap();
    let casters = gpu_scene.casters(scene);
    common::paraboloid_atlas(ctx, &scene.lights, &casters, (Coverage::Exact, exact), path).unwrap()
}

/// However the exact pass shares its work (the setup's direct tests, the cut of big triangles
/// into pieces, records), each texel comes from the same ray test of the same triangles, so
/// the atlas must be the record-only path's bit for bit. The record-only path (every triangle
/// a record, none cut) is the oracle: it is the pass as it was before the other two existed.
/// The scenes hold both kinds: the built-in room's walls and floor are big and cross the seam
/// (cut into pieces), the benchmark's spheres are small (tested directly).
#[test]
fn every_share_of_the_exact_work_draws_the_record_only_atlas() {
    let ctx = gpu();
    let shares = [
        ("defaults", dpsm::ExactOptions::default()),
        (
            "everything direct that can be",
            dpsm::ExactOptions {
                direct_texels: 1 << 20,
                split_texels: u32::MAX,
                ..Default::default()
            },
        ),
        (
            "every record cut",
            dpsm::ExactOptions {
                direct_texels: 0,
                split_texels: 0,
                ..Default::default()
            },
        ),
        (
            "small direct, the rest cut",
            dpsm::ExactOptions {
                direct_texels: 4,
                split_texels: 0,
                ..Default::default()
            },
        ),
        (
            "slots overflowing (a handful per batch)",
            dpsm::ExactOptions {
                record_slots: 64,
                ..Default::default()
            },
        ),
        (
            "a slot per pair, few of them",
            dpsm::ExactOptions {
                direct_texels: 0,
                record_slots: 512,
                ..Default::default()
            },
        ),
    ];
    let oracle = dpsm::ExactOptions {
        direct_texels: 0,
        split_texels: u32::MAX,
        ..Default::default()
    };
    for (name, scene) in [
        ("built-in room", dpsm_bench::scene::Scene::builtin(3)),
        (
            "benchmark spheres",
            dpsm_bench::scene::Scene::benchmark(20_000, 2),
        ),
    ] {
        let (want, oracle_work) = exact_atlas(&ctx, &scene, oracle, dpsm::UpdatePath::PerMap);
        assert_eq!(
            oracle_work.direct_texels, 0,
            "{name}: the oracle tests nothing directly"
        );
        assert_eq!(oracle_work.piece_records, 0, "{name}: the oracle cuts nothing");
        assert!(oracle_work.records > 1000, "{name}: {oracle_work:?}");
        let written = want.iter().filter(|&&d| d != 1.0f32.to_bits()).count();
        assert!(written > 20_000, "{name}: only {written} texels hold a caster");
        for (share, options) in shares {
            for path in [dpsm::UpdatePath::PerMap, dpsm::UpdatePath::Instanced] {
                let (got, work) = exact_atlas(&ctx, &scene, options, path);
                // Each share did take the part of the work it names.
                if options.direct_texels > 0 {
                    assert!(work.direct_hits > 0, "{name}, {share}: {work:?}");
                }
                // (With the direct test on, a cut sphere's pieces are all small enough for it.)
                if options.split_texels == 0 && options.direct_texels == 0 {
                    assert!(work.piece_records > 0, "{name}, {share}: {work:?}");
                }
                if options.record_slots == 64 {
                    assert!(work.overflowed > 0, "{name}, {share}: {work:?}");
                }
                assert_eq!(work.pairs, oracle_work.pairs, "{name}, {share}: the same pairs");
                let differ: Vec<usize> = (0..want.len()).filter(|&i| got[i] != want[i]).collect();
                assert!(
                    differ.is_empty(),
                    "{name}, {share}, {path:?}: {} of {} texels differ from the record-only atlas, first at {:?}",
                    differ.len(),
                    want.len(),
                    differ.iter().take(5).map(|&i| (i % 1024, i / 1024, f32::from_bits(want[i]), f32::from_bits(got[i]))).collect::<Vec<_>>()
                );
            }
        }
    }
}

/// Where the device has `SHADER_EARLY_DEPTH_TEST`, the exact pass declares conservative early
/// depth (each quad at a lower bound of its triangle's depth). That may only drop fragments
/// that lose the depth test anyway: the atlas must be the one a device without the feature
/// draws, bit for bit.
#[test]
fn early_depth_leaves_the_exact_atlas_unchanged() {
    let ctx = gpu();
    if !ctx
        .device
        .features()
        .contains(wgpu::Features::SHADER_EARLY_DEPTH_TEST)
    {
        eprintln!("skipped: the adapter has no SHADER_EARLY_DEPTH_TEST");
        return;
    }
    let without = ctx
        .without_features(wgpu::Features::SHADER_EARLY_DEPTH_TEST)
        .unwrap();
    let scene = dpsm_bench::scene::Scene::builtin(3);
    for path in [dpsm::UpdatePath::PerMap, dpsm::UpdatePath::GpuDriven] {
        let (with_early, _) = exact_atlas(&ctx, &scene, dpsm::ExactOptions::default(), path);
        let (plain, _) = exact_atlas(&without, &scene, dpsm::ExactOptions::default(), path);
        let differ = (0..plain.len()).filter(|&i| with_early[i] != plain[i]).count();
        assert_eq!(differ, 0, "{path:?}: {differ} texels differ with early depth");
    }
}

/// The setup reads its maps through a uniform window of 1024 maps (512 lights) and cuts the
/// runs that cross a window's edge. A light's tiles must not depend on which window its maps
/// fall in: 600 lights drawn in one order and in the reverse order (so that the lights whose
/// maps lie past the first window in one atlas lie inside it in the other) must give every
/// light the same tiles, bit for bit, and the lights past the first window must hold casters.
/// The GPU-driven update, whose setup lays its runs out window by window and culls them in
/// each workgroup, must draw the same tiles too.
#[test]
fn lights_past_the_first_map_window_draw_what_they_draw_inside_it() {
    let ctx = gpu();
    let (device, queue) = (&ctx.device, &ctx.queue);
    let scene = dpsm_bench::scene::Scene::benchmark(20_000, 1);
    let gpu_scene = dpsm_bench::scene::GpuScene::upload(device, None, &scene).unwrap();
    let casters = gpu_scene.casters(&scene);
    let mut rng = Rng(7);
    // Every light reaches every caster (a range past the scene), so each caster's run holds
    // all 1200 maps and crosses the window's edge.
    let lights: Vec<ShadowLight> = (0..600)
        .map(|_| {
            let p = (Vec3::new(rng.f32(), rng.f32(), rng.f32()) * 2.0 - 1.0) * Vec3::new(3.0, 1.0, 3.0)
                + Vec3::Y * 2.0;
            ShadowLight::new(p, 100.0, 16)
        })
        .collect();
    let draw = |order: &mut dyn Iterator<Item = usize>, path: dpsm::UpdatePath| {
        let mut shadows = ShadowMaps::new(
            device,
            queue,
            ShadowConfig {
                atlas_size: 1024,
                max_lights: lights.len() as u32,
                coverage: Coverage::Exact,
                ..Default::default()
            },
        )
        .unwrap();
        let mut ids = vec![None; lights.len()];
        for i in order {
            ids[i] = Some(shadows.add_light(lights[i]).unwrap());
        }
        if !shadows.supports(path) {
            return None;
        }
        let mut encoder = device.create_command_encoder(&Default::default());
        let options = dpsm::UpdateOptions {
            path,
            ..Default::default()
        };
        shadows.update(&mut encoder, &casters, options).unwrap();
        queue.submit([encoder.finish()]);
        let atlas = dpsm_bench::gpu::read_depths(device, queue, shadows.atlas_texture()).unwrap();
        // Each light's two tiles, row by row, as bits.
        let tiles = ids
            .iter()
            .map(|id| {
                let tiles = shadows.tiles(id.unwrap()).unwrap();
                let mut bits = Vec::new();
                for t in tiles.rects() {
                    for y in t.y..t.y + t.size {
                        for x in t.x..t.x + t.size {
                            bits.push(atlas[(y * 1024 + x) as usize].to_bits());
                        }
                    }
                }
                bits
            })
            .collect::<Vec<_>>();
        Some(tiles)
    };
    let per_map = dpsm::UpdatePath::PerMap;
    let forward = draw(&mut (0..lights.len()), per_map).unwrap();
    let reverse = draw(&mut (0..lights.len()).rev(), per_map).unwrap();
    let cleared = 1.0f32.to_bits();
    for (i, (f, r)) in forward.iter().zip(&reverse).enumerate() {
        let differ = f.iter().zip(r).filter(|(a, b)| a != b).count();
        assert_eq!(
            differ,
            0,
            "light {i}: {differ} of {} texels differ between the two orders",
            f.len()
        );
    }
    // Lights 512.. have their maps past the first window in the forward atlas.
    let past = forward[512..].iter().flatten().filter(|&&d| d != cleared).count();
    assert!(
        past > 1000,
        "the lights past the first window hold only {past} caster texels"
    );
    match draw(&mut (0..lights.len()), dpsm::UpdatePath::GpuDriven) {
        Some(driven) => {
            let differ = (forward.iter().flatten().zip(driven.iter().flatten()))
                .filter(|(a, b)| a != b)
                .count();
            assert_eq!(differ, 0, "{differ} texels of the GPU-driven update differ");
        }
        None => println!("the device has no GPU-driven update: its comparison is skipped"),
    }
}
