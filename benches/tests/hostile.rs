//! Hostile inputs to the public API: each one is a typed error (or a documented clamp), none
//! panics, and afterwards the state is what it was: the same lights in the same tiles, and the
//! next frame's atlas equal, texel for texel, to the one drawn before the bad calls. The table
//! this test prints is the one in `docs/reliability.md`.

mod common;

use common::{gpu, mesh_buffers, mesh_caster};
use dpsm::{
    AtlasError, BoundingSphere, Caster, CasterIndices, FullAtlasPolicy, LightFrame, ShadowConfig,
    ShadowError, ShadowLight, ShadowMaps, ShadowSettings,
};
use dpsm::{CasterProblem, ConfigProblem};
use dpsm_bench::gpu::{read_depths, GpuContext};
use dpsm_bench::scene::Mesh;
use glam::{Mat4, Quat, Vec3};
use wgpu::util::DeviceExt;

/// What an input must return.
type Expect = fn(&ShadowError) -> bool;
/// What a caster input's cause must be.
type CasterExpect = fn(&CasterProblem) -> bool;

fn frame(ctx: &GpuContext, s: &mut ShadowMaps, casters: &[Caster]) -> Vec<f32> {
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    s.update(&mut encoder, casters, dpsm::UpdateOptions::default())
        .unwrap();
    ctx.queue.submit([encoder.finish()]);
    read_depths(&ctx.device, &ctx.queue, s.atlas_texture()).unwrap()
}

/// One row of the table: the input, what came back, and whether it is what the docs promise.
fn row(rows: &mut Vec<String>, input: &str, got: Result<(), ShadowError>, ok: impl Fn(&ShadowError) -> bool) {
    let e = got.expect_err(input);
    assert!(ok(&e), "{input}: unexpected {e:?}");
    rows.push(format!("| {input} | `{}` |", short(&e)));
}

/// The error's variant and cause, without the values.
fn short(e: &ShadowError) -> String {
    let debug = format!("{e:?}");
    let cut = debug.find([' ', '{']).map_or(debug.len(), |i| i);
    let head = &debug[..cut];
    match e {
        ShadowError::InvalidLight(p) => format!("InvalidLight({})", variant(&format!("{p:?}"))),
        ShadowError::InvalidConfig(p) => format!("InvalidConfig({})", variant(&format!("{p:?}"))),
        ShadowError::InvalidCaster { problem, .. } => {
            format!(
                "InvalidCaster {{ problem: {} }}",
                variant(&format!("{problem:?}"))
            )
        }
        ShadowError::Atlas(a) => format!("Atlas({})", variant(&format!("{a:?}"))),
        _ => variant(head),
    }
}

fn variant(debug: &str) -> String {
    debug
        .split(|c: char| !c.is_alphanumeric() && c != '_')
        .next()
        .unwrap_or(debug)
        .to_string()
}

#[test]
fn hostile_inputs_are_typed_errors_and_change_nothing() {
    let ctx = gpu();
    let (device, queue) = (&ctx.device, &ctx.queue);
    let mut rows = vec!["| input | result |".to_string(), "|---|---|".to_string()];

    // Configurations.
    let config = |atlas_size, max_lights| ShadowConfig {
        atlas_size,
        max_lights,
        ..Default::default()
    };
    let limit = device.limits().max_texture_dimension_2d;
    let mut bad_configs: Vec<(String, ShadowConfig, Expect)> = vec![
        (
            "atlas_size 1000 (not a power of two)".into(),
            config(1000, 4),
            |e| matches!(e, ShadowError::Atlas(AtlasError::NotPowerOfTwo { .. })),
        ),
        ("atlas_size 0".into(), config(0, 4), |e| {
            matches!(e, ShadowError::Atlas(_))
        }),
        (
            format!("atlas_size {} (past the device's {limit})", 2 * limit),
            config(2 * limit, 4),
            |e| matches!(e, ShadowError::Atlas(AtlasError::TooLargeForDevice { .. })),
        ),
        ("max_lights 0".into(), config(1024, 0), |e| {
            matches!(e, ShadowError::InvalidConfig(ConfigProblem::LightBuffer { .. }))
        }),
        ("max_lights u32::MAX".into(), config(1024, u32::MAX), |e| {
            matches!(e, ShadowError::InvalidConfig(_))
        }),
    ];
    for guard in [f32::NAN, -0.5, f32::INFINITY] {
        bad_configs.push((
            format!("guard {guard}"),
            ShadowConfig {
                guard,
                ..config(1024, 4)
            },
            |e| matches!(e, ShadowError::InvalidConfig(ConfigProblem::Guard(_))),
        ));
    }
    bad_configs.push((
        "FullAtlasPolicy::Downgrade { min_tile: 1 }".into(),
        ShadowConfig {
            full_policy: FullAtlasPolicy::Downgrade { min_tile: 1 },
            ..config(1024, 4)
        },
        |e| {
            matches!(
                e,
                ShadowError::InvalidConfig(ConfigProblem::DowngradeMinTile { .. })
            )
        },
    ));
    for (input, c, ok) in bad_configs {
        row(
            &mut rows,
            &format!("`ShadowMaps::new`: {input}"),
            ShadowMaps::new(device, queue, c).map(|_| ()),
            ok,
        );
    }

    // A working system with two lights and a caster, drawn once as the reference.
    let mut s = ShadowMaps::new(device, queue, config(1024, 2)).unwrap();
    let a = s
        .add_light(ShadowLight::new(Vec3::new(0.0, 2.0, 0.0), 6.0, 256))
        .unwrap();
    let b = s
        .add_light(ShadowLight::new(Vec3::new(1.5, 1.0, 0.5), 4.0, 128))
        .unwrap();
    let mesh = Mesh::cuboid(Vec3::splat(0.8), 0.4);
    let (vb, ib) = mesh_buffers(device, &mesh);
    let good = mesh_caster(&vb, &ib, &mesh);
    let before = frame(&ctx, &mut s, std::slice::from_ref(&good));
    let tiles = (s.tiles(a), s.tiles(b));
    let lights = (*s.light(a).unwrap(), *s.light(b).unwrap());

    // Lights, through add_light and update_light.
    let ok = ShadowLight::new(Vec3::ZERO, 5.0, 128);
    let settings = |f: fn(&mut ShadowSettings)| {
        let mut l = ok;
        f(&mut l.settings);
        l
    };
    let bad_lights: Vec<(&str, ShadowLight)> = vec![
        (
            "position NaN",
            ShadowLight::new(Vec3::new(f32::NAN, 0.0, 0.0), 5.0, 128),
        ),
        (
            "position +inf",
            ShadowLight::new(Vec3::new(0.0, f32::INFINITY, 0.0), 5.0, 128),
        ),
        ("range 0", ShadowLight::new(Vec3::ZERO, 0.0, 128)),
        ("range −1", ShadowLight::new(Vec3::ZERO, -1.0, 128)),
        ("range +inf", ShadowLight::new(Vec3::ZERO, f32::INFINITY, 128)),
        ("range NaN", ShadowLight::new(Vec3::ZERO, f32::NAN, 128)),
        ("tile_size 0", ShadowLight::new(Vec3::ZERO, 5.0, 0)),
        ("tile_size 8 (below 16)", ShadowLight::new(Vec3::ZERO, 5.0, 8)),
        (
            "tile_size 300 (not a power of two)",
            ShadowLight::new(Vec3::ZERO, 5.0, 300),
        ),
        (
            "orientation (0, 0, 0, 0)",
            ShadowLight {
                frame: LightFrame {
                    position: Vec3::ZERO,
                    orientation: Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
                },
                ..ok
            },
        ),
        (
            "orientation NaN",
            ShadowLight {
                frame: LightFrame {
                    position: Vec3::ZERO,
                    orientation: Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0),
                },
                ..ok
            },
        ),
        (
            "depth_bias NaN",
            settings(|s| {
                s.test = dpsm::ShadowTest::Biased {
                    depth_bias: f32::NAN,
                    normal_bias: 1.0,
                }
            }),
        ),
        (
            "normal_bias +inf",
            settings(|s| {
                s.test = dpsm::ShadowTest::Biased {
                    depth_bias: 1.0,
                    normal_bias: f32::INFINITY,
                }
            }),
        ),
        ("pcf_radius NaN", settings(|s| s.pcf_radius = f32::NAN)),
        ("pcf_taps 0", settings(|s| s.pcf_taps = 0)),
        ("pcf_taps 65", settings(|s| s.pcf_taps = 65)),
    ];
    for (input, l) in &bad_lights {
        // The cause follows from the field the input breaks.
        let want = match input.split(' ').next().unwrap_or_default() {
            "position" => "Position",
            "range" => "Range",
            "tile_size" => "TileSize",
            "orientation" => "Orientation",
            "pcf_taps" => "PcfTaps",
            _ => "Settings",
        };
        let is_light_problem =
            |e: &ShadowError| matches!(e, ShadowError::InvalidLight(p) if variant(&format!("{p:?}")) == want);
        row(
            &mut rows,
            &format!("`add_light`: {input}"),
            s.add_light(*l).map(|_| ()),
            is_light_problem,
        );
        row(
            &mut rows,
            &format!("`update_light`: {input}"),
            s.update_light(a, *l),
            is_light_problem,
        );
    }
    // A valid light whose tiles cannot fit, in a full system, and a third light for two slots.
    row(
        &mut rows,
        "`update_light`: tile_size 2048 in a 1024 atlas",
        s.update_light(a, ShadowLight::new(Vec3::ZERO, 5.0, 2048)),
        |e| matches!(e, ShadowError::Atlas(_)),
    );
    row(
        &mut rows,
        "`add_light` with every slot taken",
        s.add_light(ok).map(|_| ()),
        |e| matches!(e, ShadowError::TooManyLights { max: 2 }),
    );
    // Handles: removed, and from a system with more slots.
    let mut other = ShadowMaps::new(device, queue, config(1024, 4)).unwrap();
    let foreign = (0..3).map(|_| other.add_light(ok).unwrap()).last().unwrap();
    let (input, id) = ("a light id past this system's slots", foreign);
    row(
        &mut rows,
        &format!("`update_light`: {input}"),
        s.update_light(id, ok),
        |e| matches!(e, ShadowError::UnknownLight(_)),
    );
    row(
        &mut rows,
        &format!("`remove_light`: {input}"),
        s.remove_light(id),
        |e| matches!(e, ShadowError::UnknownLight(_)),
    );
    row(
        &mut rows,
        &format!("`invalidate`: {input}"),
        s.invalidate(id),
        |e| matches!(e, ShadowError::UnknownLight(_)),
    );

    // Casters.
    let render = |s: &mut ShadowMaps, c: Caster| -> Result<(), ShadowError> {
        let mut encoder = device.create_command_encoder(&Default::default());
        let r = s
            .update(&mut encoder, &[c], dpsm::UpdateOptions::default())
            .map(|_| ());
        // Nothing is recorded on an error; the encoder is dropped unsubmitted either way.
        drop(encoder);
        r
    };
    let with = |f: &dyn Fn(&mut Caster)| {
        let mut c = good.clone();
        f(&mut c);
        c
    };
    let plain = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: &vec![0u8; 1024],
        usage: wgpu::BufferUsages::VERTEX,
    });
    let no_storage = Caster {
        vertices: plain.slice(..),
        indices: None,
        range: 0..3,
        ..good.clone()
    };
    let index_count = mesh.indices.len() as u32;
    let casters: Vec<(&str, Caster, CasterExpect)> = vec![
        (
            "position format Uint32x3",
            with(&|c| c.position.format = wgpu::VertexFormat::Uint32x3),
            |p| matches!(p, CasterProblem::PositionFormat(_)),
        ),
        ("stride 0", with(&|c| c.position.stride = 0), |p| {
            matches!(p, CasterProblem::PositionOutsideStride { .. })
        }),
        (
            "position past its stride (offset 8, stride 12)",
            with(&|c| c.position.offset = 8),
            |p| matches!(p, CasterProblem::PositionOutsideStride { .. }),
        ),
        ("stride 1 MiB", with(&|c| c.position.stride = 1 << 20), |p| {
            matches!(p, CasterProblem::StrideOverLimit { .. })
        }),
        (
            "stride 14 (not a multiple of 4)",
            with(&|c| c.position.stride = 14),
            |p| matches!(p, CasterProblem::Misaligned),
        ),
        (
            "model matrix with NaN",
            with(&|c| c.model = Mat4::from_translation(Vec3::new(f32::NAN, 0.0, 0.0))),
            |p| matches!(p, CasterProblem::Model),
        ),
        (
            "bounding sphere of radius −1",
            with(&|c| {
                c.bounds = Some(BoundingSphere {
                    center: Vec3::ZERO,
                    radius: -1.0,
                })
            }),
            |p| matches!(p, CasterProblem::Bounds(_)),
        ),
        (
            "bounding sphere at infinity",
            with(&|c| {
                c.bounds = Some(BoundingSphere {
                    center: Vec3::splat(f32::INFINITY),
                    radius: 1.0,
                })
            }),
            |p| matches!(p, CasterProblem::Bounds(_)),
        ),
        (
            "draw range 6..3 (reversed)",
            with(&|c| c.range = std::ops::Range { start: 6, end: 3 }),
            |p| matches!(p, CasterProblem::RangeReversed(_)),
        ),
        (
            "index range past the index slice",
            with(&|c| c.range = 0..index_count + 3),
            |p| matches!(p, CasterProblem::IndexRange { .. }),
        ),
        (
            "index slice starting inside an index (offset 2, u32)",
            Caster {
                indices: Some(CasterIndices {
                    buffer: ib.slice(2..),
                    format: wgpu::IndexFormat::Uint32,
                    base_vertex: 0,
                }),
                ..good.clone()
            },
            |p| matches!(p, CasterProblem::IndexOffset(4)),
        ),
        (
            "vertex range past the vertex slice (non-indexed)",
            with(&|c| {
                c.indices = None;
                c.range = 0..1_000_000
            }),
            |p| matches!(p, CasterProblem::VertexRange { .. }),
        ),
    ];
    let exact = s.coverage() == dpsm::Coverage::Exact;
    let mut casters = casters;
    if exact {
        casters.push((
            "vertex buffer without STORAGE (exact coverage)",
            no_storage,
            |p| matches!(p, CasterProblem::NoStorage("vertex")),
        ));
    }
    for (input, c, ok) in casters {
        row(
            &mut rows,
            &format!("`render`: {input}"),
            render(&mut s, c),
            |e| matches!(e, ShadowError::InvalidCaster { index: 0, problem } if ok(problem)),
        );
    }

    // Nothing changed: the same lights, the same tiles, and the next frame as before.
    assert_eq!((s.tiles(a), s.tiles(b)), tiles, "tiles moved");
    assert_eq!(
        (*s.light(a).unwrap(), *s.light(b).unwrap()),
        lights,
        "lights changed"
    );
    assert_eq!(s.light_ids(), vec![a, b]);
    let after = frame(&ctx, &mut s, std::slice::from_ref(&good));
    let differ = before
        .iter()
        .zip(&after)
        .filter(|(x, y)| x.to_bits() != y.to_bits())
        .count();
    assert_eq!(
        differ, 0,
        "the next frame differs from the one before the bad calls"
    );

    // Extreme but valid values are accepted and draw finite depths in [0, 1].
    for (input, l) in [
        (
            "range 1e-30 m",
            ShadowLight::new(Vec3::new(0.0, 2.0, 0.0), 1e-30, 16),
        ),
        (
            "range 1e30 m",
            ShadowLight::new(Vec3::new(0.0, 2.0, 0.0), 1e30, 16),
        ),
        (
            "position 1e30 m away",
            ShadowLight::new(Vec3::splat(1e30), 10.0, 16),
        ),
        ("light inside the caster", ShadowLight::new(Vec3::ZERO, 10.0, 16)),
        (
            "light on a face's plane",
            ShadowLight::new(Vec3::new(0.4, 0.0, 0.0), 10.0, 16),
        ),
        ("light on a vertex", ShadowLight::new(Vec3::splat(0.4), 10.0, 16)),
    ] {
        s.update_light(b, l).unwrap();
        let atlas = frame(&ctx, &mut s, std::slice::from_ref(&good));
        let t = s.tiles(b).unwrap();
        let size = s.atlas_texture().width();
        for r in t.rects() {
            for y in r.y..r.y + r.size {
                for x in r.x..r.x + r.size {
                    let d = atlas[(y * size + x) as usize];
                    assert!(d.is_finite() && (0.0..=1.0).contains(&d), "{input}: depth {d}");
                }
            }
        }
        rows.push(format!(
            "| `update_light`: {input} (valid) | accepted; its tiles hold finite depths in [0, 1] |"
        ));
    }
    println!("{}", rows.join("\n"));
}

#[test]
fn a_destroyed_device_is_an_error_and_a_new_one_works() {
    let ctx = GpuContext::new_headless(ShadowMaps::REQUIRED_FEATURES).expect("a device");
    let config = ShadowConfig {
        atlas_size: 512,
        max_lights: 2,
        ..Default::default()
    };
    let mut s = ShadowMaps::new(&ctx.device, &ctx.queue, config).unwrap();
    let id = s.add_light(ShadowLight::new(Vec3::ZERO, 5.0, 64)).unwrap();
    let mesh = Mesh::cuboid(Vec3::splat(0.5), 0.5);
    let (vb, ib) = mesh_buffers(&ctx.device, &mesh);
    let caster = mesh_caster(&vb, &ib, &mesh);
    ctx.device.destroy();
    // Updates and new maps on the destroyed device are errors, not panics.
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    for result in [
        s.update(
            &mut encoder,
            std::slice::from_ref(&caster),
            dpsm::UpdateOptions::default(),
        ),
        s.update(
            &mut encoder,
            std::slice::from_ref(&caster),
            dpsm::UpdateOptions {
                redraw: dpsm::Redraw::Changed,
                ..Default::default()
            },
        ),
        s.update(
            &mut encoder,
            std::slice::from_ref(&caster),
            dpsm::UpdateOptions {
                path: dpsm::UpdatePath::Instanced,
                ..Default::default()
            },
        ),
    ] {
        assert!(matches!(result, Err(ShadowError::Gpu(_))), "{result:?}");
    }
    drop(encoder);
    assert!(s.light(id).is_some(), "the light is still registered");
    assert!(matches!(
        ShadowMaps::new(&ctx.device, &ctx.queue, config),
        Err(ShadowError::Gpu(_))
    ));
    // A new device serves a new ShadowMaps as before.
    let fresh = gpu();
    let mut s = ShadowMaps::new(&fresh.device, &fresh.queue, config).unwrap();
    s.add_light(ShadowLight::new(Vec3::new(0.0, 1.5, 0.0), 5.0, 64))
        .unwrap();
    let (vb, ib) = mesh_buffers(&fresh.device, &mesh);
    let atlas = frame(&fresh, &mut s, &[mesh_caster(&vb, &ib, &mesh)]);
    assert!(atlas.iter().any(|d| *d < 1.0), "the new maps draw the caster");
}

/// A mesh of the given triangles (positions only matter to the shadow pass).
fn triangles(tris: &[[Vec3; 3]]) -> Mesh {
    let mut m = Mesh::default();
    for t in tris {
        for p in t {
            m.indices.push(m.vertices.len() as u32);
            m.vertices.push(dpsm_bench::lighting::Vertex {
                position: p.to_array(),
                normal: [0.0, 1.0, 0.0],
                uv: [0.0; 2],
            });
        }
    }
    m
}

#[test]
fn shader_edge_cases_keep_depths_finite_and_a_light_in_a_box_sees_the_box() {
    let ctx = gpu();
    let gl = ctx.adapter.get_info().backend == wgpu::Backend::Gl;
    let mut modes = vec![dpsm::Coverage::Auto];
    if ctx.device.features().contains(ShadowMaps::REQUIRED_FEATURES) {
        modes.push(dpsm::Coverage::Raster);
    }
    // A box of half-size 0.5 around the light, degenerate triangles, a vertex at infinity and
    // one NaN, and a quad exactly at the range.
    let inf = f32::INFINITY;
    let odd = triangles(&[
        [Vec3::splat(0.2); 3],
        [
            Vec3::new(0.0, -0.3, 0.0),
            Vec3::new(0.1, -0.3, 0.0),
            Vec3::new(0.2, -0.3, 0.0),
        ],
        [
            Vec3::new(inf, -0.3, 0.0),
            Vec3::new(0.0, -0.3, 0.1),
            Vec3::new(0.1, -0.3, 0.1),
        ],
        [
            Vec3::new(f32::NAN, 0.3, 0.0),
            Vec3::new(0.0, 0.3, 0.1),
            Vec3::new(0.1, 0.3, 0.1),
        ],
    ]);
    let boxed = Mesh::cuboid(Vec3::splat(1.0), 0.5);
    // The largest tile the checks read back: 4096 texels, but 1024 on GL, whose depth readback
    // bisects every texel with 31 comparison taps.
    let big = if gl { 1024 } else { 4096 };
    if gl {
        println!("GL: the large-tile case uses 1024-texel tiles (the depth readback is by comparison there)");
    }
    for coverage in modes {
        for (range, tile) in [(1.0f32, 16u32), (10_000.0, 16), (1.0, big), (10_000.0, big)] {
            let config = ShadowConfig {
                atlas_size: 2 * tile,
                max_lights: 1,
                coverage,
                ..Default::default()
            };
            let mut s = ShadowMaps::new(&ctx.device, &ctx.queue, config).unwrap();
            let light = s.add_light(ShadowLight::new(Vec3::ZERO, range, tile)).unwrap();
            let (bv, bi) = mesh_buffers(&ctx.device, &boxed);
            let (ov, oi) = mesh_buffers(&ctx.device, &odd);
            let edge = range / 2f32.sqrt();
            let at_range = triangles(&[[
                Vec3::new(edge, 0.0, edge),
                Vec3::new(edge, 1.0, edge),
                Vec3::new(edge + 0.1, 0.0, edge - 0.1),
            ]]);
            let (rv, ri) = mesh_buffers(&ctx.device, &at_range);
            let casters = [
                mesh_caster(&bv, &bi, &boxed),
                mesh_caster(&ov, &oi, &odd),
                mesh_caster(&rv, &ri, &at_range),
            ];
            let atlas = frame(&ctx, &mut s, &casters);
            let what = format!(
                "{coverage:?} ({:?}), range {range} m, {tile}² tiles",
                s.coverage()
            );
            let t = s.tiles(light).unwrap();
            let side = s.atlas_texture().width();
            let sq = s.guard_scale();
            for r in t.rects() {
                for y in 0..r.size {
                    for x in 0..r.size {
                        let d = atlas[((r.y + y) * side + r.x + x) as usize];
                        assert!(d.is_finite() && (0.0..=1.0).contains(&d), "{what}: depth {d}");
                        // The box lies at 0.5 to 0.5·√3 m along every ray: with exact coverage
                        // every texel of the square holds that, over the range; with raster
                        // coverage the texels inside |q| < 0.9 do (nearer the rim the chords of
                        // the clipped faces leave their lens, the raster mode's known limit).
                        let q = dpsm::projection::texel_center_q(x, y, r.size, sq);
                        let written = s.coverage() == dpsm::Coverage::Exact || q.length() < 0.9;
                        if written {
                            let (lo, hi) = (0.5 / range, 0.5 * 3f32.sqrt() / range);
                            assert!(
                                d >= lo * (1.0 - 1e-3) && d <= hi * (1.0 + 1e-3),
                                "{what}: texel ({x}, {y}) holds {d}, the box is at {lo}..{hi}"
                            );
                        }
                    }
                }
            }
            println!("{what}: finite depths in [0, 1]; the box seen all round");
        }
    }
}

#[test]
fn a_caster_whose_buffer_was_destroyed_is_an_error_with_exact_coverage() {
    let ctx = gpu();
    let mut s = ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        ShadowConfig {
            atlas_size: 512,
            max_lights: 1,
            ..Default::default()
        },
    )
    .unwrap();
    if s.coverage() != dpsm::Coverage::Exact {
        println!("skipped: exact coverage is not available here");
        return;
    }
    s.add_light(ShadowLight::new(Vec3::new(0.0, 2.0, 0.0), 6.0, 64))
        .unwrap();
    let mesh = Mesh::cuboid(Vec3::splat(0.5), 0.5);
    let (vb, ib) = mesh_buffers(&ctx.device, &mesh);
    vb.destroy();
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    let r = s.update(
        &mut encoder,
        &[mesh_caster(&vb, &ib, &mesh)],
        dpsm::UpdateOptions::default(),
    );
    println!("render with a destroyed vertex buffer: {r:?}");
    assert!(matches!(r, Err(ShadowError::Gpu(_))), "{r:?}");
    drop(encoder);
    // The next frame with live buffers draws.
    let (vb, ib) = mesh_buffers(&ctx.device, &mesh);
    let atlas = frame(&ctx, &mut s, &[mesh_caster(&vb, &ib, &mesh)]);
    assert!(atlas.iter().any(|d| *d < 1.0));
}
