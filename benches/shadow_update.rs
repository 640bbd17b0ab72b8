//! Shadow update cost on the built-in scene: CPU encode time and GPU time (timestamp queries)
//! of `ShadowMaps::render` for 1, 4, 16 and 64 lights, medians over repeated frames.
//!
//! `cargo bench --bench shadow_update` prints a Markdown table. On a CPU rasterizer (lavapipe)
//! compare rows with each other, never with other machines. The cube and plain-depth baselines
//! of the performance protocol come with the benchmark issue.

use std::time::{Duration, Instant};

use dpsm::gpu::{GpuContext, GpuTimer};
use dpsm::scene::{GpuScene, Scene};
use dpsm::{FullAtlasPolicy, ShadowConfig, ShadowLight, ShadowMaps};

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn main() {
    std::env::set_var(
        "XDG_RUNTIME_DIR",
        std::env::var("XDG_RUNTIME_DIR").unwrap_or_else(|_| "/tmp".into()),
    );
    let ctx = GpuContext::new_headless(ShadowMaps::REQUIRED_FEATURES).unwrap_or_else(|e| panic!("{e}"));
    println!("adapter: {}\n", ctx.describe());
    let frames = 9;
    let tile = 256;
    println!("| lights | tile | draws | triangles | CPU encode (median) | GPU (median) | GPU per light |");
    println!("|---:|---:|---:|---:|---:|---:|---:|");
    for lights in [1usize, 4, 16, 64] {
        let scene = Scene::builtin(lights);
        let mut shadows = ShadowMaps::new(
            &ctx.device,
            &ctx.queue,
            ShadowConfig {
                atlas_size: 4096,
                max_lights: lights as u32,
                full_policy: FullAtlasPolicy::Error,
                ..Default::default()
            },
        )
        .expect("shadow maps");
        for l in &scene.lights {
            shadows
                .add_light(ShadowLight::new(l.position, l.range, tile))
                .expect("room in the atlas");
        }
        let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
        let casters = gpu_scene.casters(&scene);
        let timer = GpuTimer::new(&ctx.device, &ctx.queue, 1);
        let mut cpu = Vec::new();
        let mut gpu = Vec::new();
        let mut stats = Default::default();
        for frame in 0..frames + 1 {
            let mut encoder = ctx.device.create_command_encoder(&Default::default());
            let t0 = Instant::now();
            stats = shadows
                .render(
                    &mut encoder,
                    &casters,
                    timer.as_ref().and_then(|t| t.pass_writes(0)),
                )
                .expect("render");
            let encode = t0.elapsed();
            if let Some(t) = &timer {
                t.resolve(&mut encoder);
            }
            ctx.queue.submit([encoder.finish()]);
            let g = match &timer {
                Some(t) => t.read(&ctx.device).expect("timestamps")[0],
                None => {
                    ctx.device
                        .poll(wgpu::PollType::Wait {
                            submission_index: None,
                            timeout: None,
                        })
                        .expect("poll");
                    Duration::ZERO
                }
            };
            // Frame 0 compiles pipelines and warms caches.
            if frame > 0 {
                cpu.push(encode);
                gpu.push(g);
            }
        }
        let (c, g) = (median(cpu), median(gpu));
        println!(
            "| {lights} | {tile} | {} | {} | {:.3} ms | {:.2} ms | {:.2} ms |",
            stats.draws,
            stats.triangles,
            c.as_secs_f64() * 1e3,
            g.as_secs_f64() * 1e3,
            g.as_secs_f64() * 1e3 / lights as f64
        );
    }
}
