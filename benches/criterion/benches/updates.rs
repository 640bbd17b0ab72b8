//! Criterion benchmarks of the updates this library makes, one run of `cargo bench`:
//!
//! - `shadow_update`: the shadow update of all lights of the ~10 k-triangle benchmark scene for
//!   1, 8 and 32 lights, dual paraboloid (256² tiles) against cubes at equal memory (148²
//!   faces): the engine cube (hardware perspective depth, six passes) and the radial cube, six
//!   passes and, where the adapter has it, one multiview pass; the paraboloid also through
//!   `UpdatePath::Instanced` (one draw per caster);
//! - `cached_update`: a frame where 1 of 64 lights moved, `Redraw::All` against
//!   `Redraw::Changed`;
//! - `probe_update`: a reflection probe update of the built-in reflection room (render passes
//!   and prefilter), a 128² paraboloid against a 74² cube;
//! - `many_lights`: the rooms scene (`Scene::rooms(8)`: 64 lights, 64 rooms) through every
//!   light per map, instanced and GPU-driven, and `Redraw::Changed` with one light moved,
//!   in both coverage modes
//!   (`bench_report --rooms 16` measures the 256-light version).
//!
//! Each iteration records, submits and waits for the GPU (or lavapipe) to finish: submit to
//! idle. `cargo run --release --example bench_report` measures the full matrix (about 8 minutes
//! with the flags in `docs/benchmarks.md`) and prints ratios; compare within one run, never
//! across machines.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use dpsm::reflection::{self, ProbeSettings, ReflectionProbe};
use dpsm::{CubeConfig, CubeDepth, CubePasses, CubeShadowMaps};
use dpsm::{CubeProbe, EnvironmentProbe, FullAtlasPolicy, LightFrame, ShadowConfig, ShadowLight, ShadowMaps};
use dpsm::{Redraw, UpdateOptions, UpdatePath};
use dpsm_bench::accuracy::{matched_face_size, ENGINE_CUBE};
use dpsm_bench::gpu::GpuContext;
use dpsm_bench::lighting::{ForwardRenderer, MeshDraw, Shading};
use dpsm_bench::scene::{GpuScene, ReflectionScene, Scene};
use glam::Vec3;

const TILE: u32 = 256;

fn context() -> GpuContext {
    std::env::set_var(
        "XDG_RUNTIME_DIR",
        std::env::var("XDG_RUNTIME_DIR").unwrap_or_else(|_| "/tmp".into()),
    );
    GpuContext::new_headless(ShadowMaps::REQUIRED_FEATURES | reflection::REQUIRED_FEATURES)
        .unwrap_or_else(|e| panic!("{e}"))
}

fn wait(ctx: &GpuContext) {
    ctx.device
        .poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        })
        .expect("device poll");
}

fn paraboloid_maps(ctx: &GpuContext, scene: &Scene) -> ShadowMaps {
    let lights = scene.lights.len();
    let per_side = ((2.0 * lights as f64).sqrt().ceil() as u32)
        .next_power_of_two()
        .max(2);
    let mut s = ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        ShadowConfig {
            atlas_size: TILE * per_side,
            max_lights: lights as u32,
            full_policy: FullAtlasPolicy::Error,
            ..Default::default()
        },
    )
    .unwrap();
    for l in &scene.lights {
        s.add_light(ShadowLight::new(l.position, l.range, TILE)).unwrap();
    }
    s
}

fn shadow_update(c: &mut Criterion) {
    let ctx = context();
    let mut group = c.benchmark_group("shadow_update");
    group.sample_size(10);
    for lights in [1usize, 8, 32] {
        let scene = Scene::benchmark(10_000, lights);
        let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
        let casters = gpu_scene.casters(&scene);
        let mut paraboloid = paraboloid_maps(&ctx, &scene);
        group.bench_with_input(BenchmarkId::new("dual paraboloid", lights), &lights, |b, _| {
            b.iter(|| {
                let mut encoder = ctx.device.create_command_encoder(&Default::default());
                paraboloid
                    .update(&mut encoder, &casters, dpsm::UpdateOptions::default())
                    .unwrap();
                ctx.queue.submit([encoder.finish()]);
                wait(&ctx);
            })
        });
        let mut instanced = paraboloid_maps(&ctx, &scene);
        group.bench_with_input(
            BenchmarkId::new("dual paraboloid instanced", lights),
            &lights,
            |b, _| {
                b.iter(|| {
                    let mut encoder = ctx.device.create_command_encoder(&Default::default());
                    instanced
                        .update(
                            &mut encoder,
                            &casters,
                            dpsm::UpdateOptions {
                                path: dpsm::UpdatePath::Instanced,
                                ..Default::default()
                            },
                        )
                        .unwrap();
                    ctx.queue.submit([encoder.finish()]);
                    wait(&ctx);
                })
            },
        );
        let mut modes = vec![
            (ENGINE_CUBE, CubePasses::SixPasses, "engine cube"),
            (CubeDepth::Radial, CubePasses::SixPasses, "cube six passes"),
        ];
        if CubeShadowMaps::multiview_supported(&ctx.device) {
            modes.push((CubeDepth::Radial, CubePasses::Multiview, "cube multiview"));
        }
        for (depth, mode, name) in modes {
            let mut cubes = CubeShadowMaps::new(
                &ctx.device,
                &ctx.queue,
                CubeConfig {
                    depth,
                    ..CubeConfig::new(matched_face_size(TILE, 1.0, true), lights as u32)
                },
            )
            .unwrap();
            for l in scene.lights.iter() {
                cubes
                    .add_light(ShadowLight::new(l.position, l.range, TILE))
                    .unwrap();
            }
            group.bench_with_input(BenchmarkId::new(name, lights), &lights, |b, _| {
                b.iter(|| {
                    let mut encoder = ctx.device.create_command_encoder(&Default::default());
                    cubes
                        .update(
                            &mut encoder,
                            &casters,
                            dpsm::CubeUpdateOptions {
                                passes: mode,
                                ..Default::default()
                            },
                        )
                        .unwrap();
                    ctx.queue.submit([encoder.finish()]);
                    wait(&ctx);
                })
            });
        }
    }
    group.finish();
}

fn cached_update(c: &mut Criterion) {
    let ctx = context();
    let scene = Scene::benchmark(10_000, 64);
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let casters = gpu_scene.casters(&scene);
    let mut shadows = paraboloid_maps(&ctx, &scene);
    let ids = shadows.light_ids();
    let mut group = c.benchmark_group("cached_update");
    group.sample_size(10);
    for (name, redraw) in [
        ("every light, 1 of 64 moved", Redraw::All),
        ("changed, 1 of 64 moved", Redraw::Changed),
    ] {
        let mut frame = 0usize;
        group.bench_function(name, |b| {
            b.iter(|| {
                let id = ids[frame % ids.len()];
                frame += 1;
                let mut light = *shadows.light(id).unwrap();
                light.frame.position += Vec3::new(0.01, 0.0, 0.0);
                shadows.update_light(id, light).unwrap();
                let mut encoder = ctx.device.create_command_encoder(&Default::default());
                let options = UpdateOptions {
                    redraw,
                    ..Default::default()
                };
                shadows.update(&mut encoder, &casters, options).unwrap();
                ctx.queue.submit([encoder.finish()]);
                wait(&ctx);
            })
        });
    }
    group.finish();
}

fn probe_update(c: &mut Criterion) {
    let ctx = context();
    let (device, queue) = (&ctx.device, &ctx.queue);
    let room = ReflectionScene::room();
    let scene = &room.scene;
    let shadows = ShadowMaps::new(
        device,
        queue,
        ShadowConfig {
            atlas_size: 256,
            max_lights: 1,
            ..Default::default()
        },
    )
    .unwrap();
    let mut renderer =
        ForwardRenderer::new(device, queue, wgpu::TextureFormat::Rgba8UnormSrgb, &shadows, 2).unwrap();
    let gpu_scene = GpuScene::upload(device, Some(&renderer), scene).unwrap();
    let draws: Vec<MeshDraw> = gpu_scene
        .draws(scene)
        .into_iter()
        .enumerate()
        .filter(|(i, _)| *i != room.mirror)
        .map(|(_, d)| d)
        .collect();
    let settings = ProbeSettings {
        size: 128,
        ..Default::default()
    };
    let mut paraboloid = EnvironmentProbe::new(device, queue, LightFrame::new(room.probe), settings).unwrap();
    let mut cube = CubeProbe::new(device, queue, room.probe, settings.equal_memory_cube()).unwrap();
    let mut group = c.benchmark_group("probe_update");
    group.sample_size(10);
    for (name, probe) in [
        (
            "dual paraboloid 2 x 128²",
            &mut paraboloid as &mut dyn ReflectionProbe,
        ),
        ("cube 6 x 74²", &mut cube),
    ] {
        group.bench_function(name, |b| {
            b.iter(|| {
                let mut encoder = device.create_command_encoder(&Default::default());
                renderer
                    .render_probe(
                        &mut encoder,
                        probe,
                        wgpu::Color::BLACK,
                        &Shading::default(),
                        &scene.lights,
                        &draws,
                        &shadows,
                    )
                    .unwrap();
                queue.submit([encoder.finish()]);
                wait(&ctx);
            })
        });
    }
    group.finish();
}

fn many_lights(c: &mut Criterion) {
    let ctx = context();
    let scene = Scene::rooms(8);
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let casters = gpu_scene.casters(&scene);
    let mut group = c.benchmark_group("many_lights");
    group.sample_size(10);
    for coverage in [dpsm::Coverage::Exact, dpsm::Coverage::Raster] {
        if coverage == dpsm::Coverage::Exact && !dpsm::exact_supported(&ctx.device) {
            continue;
        }
        let lights = scene.lights.len();
        let per_side = ((2.0 * lights as f64).sqrt().ceil() as u32)
            .next_power_of_two()
            .max(2);
        let mut shadows = ShadowMaps::new(
            &ctx.device,
            &ctx.queue,
            ShadowConfig {
                atlas_size: TILE * per_side,
                max_lights: lights as u32,
                full_policy: FullAtlasPolicy::Error,
                coverage,
                ..Default::default()
            },
        )
        .unwrap();
        for l in &scene.lights {
            shadows
                .add_light(ShadowLight::new(l.position, l.range, TILE))
                .unwrap();
        }
        let ids = shadows.light_ids();
        for (name, redraw, path) in [
            ("every light", Redraw::All, UpdatePath::PerMap),
            ("instanced", Redraw::All, UpdatePath::Instanced),
            ("GPU-driven", Redraw::All, UpdatePath::GpuDriven),
            ("changed, 1 moved", Redraw::Changed, UpdatePath::PerMap),
        ] {
            let mut frame = 0usize;
            group.bench_function(format!("{coverage:?} {name}, {lights} lights"), |b| {
                b.iter(|| {
                    let mut encoder = ctx.device.create_command_encoder(&Default::default());
                    if redraw == Redraw::Changed {
                        let id = ids[frame % ids.len()];
                        frame += 1;
                        let mut light = *shadows.light(id).unwrap();
                        light.frame.position.y += if frame.is_multiple_of(2) { 0.01 } else { -0.01 };
                        shadows.update_light(id, light).unwrap();
                    }
                    let options = UpdateOptions {
                        redraw,
                        path,
                        timestamp_writes: None,
                        counters: None,
                    };
                    shadows.update(&mut encoder, &casters, options).unwrap();
                    ctx.queue.submit([encoder.finish()]);
                    wait(&ctx);
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, shadow_update, cached_update, probe_update, many_lights);
criterion_main!(benches);
