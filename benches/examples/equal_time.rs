//! Accuracy at equal update time: the paraboloid with coverage tiers against the cube, both
//! given the same time per update, over one camera's pixels.
//!
//! `cargo run --release --example equal_time -- [--rooms N] [--runs R]`
//!
//! The scene is [`Scene::rooms`] (N × N rooms, a light each; default 6, 36 lights) seen by its
//! camera. The cube's update (six passes, faces matched in memory to 256² paraboloid tiles) is
//! timed first; then the exact paraboloid update with [`CoverageTiers`] setting each light's
//! tiles from the camera, for several texels-per-pixel factors. The largest factor whose
//! update is no slower than the cube's is the paraboloid's equal-time configuration, and both
//! are measured against the ray-traced truth (hard one-tap tests, the accuracy harness's
//! default bias), pooled over the lights. Times are submit-to-idle medians of `R` runs on this
//! machine: compare within one run.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use dpsm::tiers::{CoverageTiers, TierPolicy, View};
use dpsm::{CubeConfig, CubePasses, CubeShadowMaps};
use dpsm::{FullAtlasPolicy, ShadowConfig, ShadowLight, ShadowMaps};
use dpsm_bench::accuracy::{matched_face_size, Harness};
use dpsm_bench::cli;
use dpsm_bench::gpu::GpuContext;
use dpsm_bench::scene::{GpuScene, Scene};

type Error = Box<dyn std::error::Error>;

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

/// Submit-to-idle time of `record`, median of `runs`.
fn time(
    ctx: &GpuContext,
    runs: usize,
    mut record: impl FnMut(&mut wgpu::CommandEncoder) -> Result<(), Error>,
) -> Result<Duration, Error> {
    let mut samples = Vec::new();
    for _ in 0..runs.max(1) + 1 {
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        let t = Instant::now();
        record(&mut encoder)?;
        ctx.queue.submit([encoder.finish()]);
        ctx.device.poll(wgpu::PollType::wait_indefinitely())?;
        samples.push(t.elapsed());
    }
    // The first run warms up.
    samples.remove(0);
    Ok(median(samples))
}

fn run(rooms: usize, runs: usize) -> Result<String, Error> {
    let ctx = GpuContext::new_headless(ShadowMaps::REQUIRED_FEATURES)?;
    eprintln!("adapter: {}", ctx.describe());
    let (device, queue) = (&ctx.device, &ctx.queue);
    let scene = Scene::rooms(rooms);
    let gpu_scene = GpuScene::upload_shadows(device, queue, &scene)?;
    let casters = gpu_scene.casters(&scene);
    let lights = scene.lights.len();
    let (width, height) = (640u32, 360u32);
    let view = View {
        view_proj: scene.camera.view_proj(width as f32 / height as f32),
        eye: scene.camera.eye,
        fov_y: scene.camera.fov_y,
        height: height as f32,
    };

    // The cube at equal memory to 256² tiles.
    let face = matched_face_size(256, 1.0, true);
    let mut cubes = CubeShadowMaps::new(device, queue, CubeConfig::new(face, lights as u32))?;
    for l in &scene.lights {
        // The cube ignores the tile size (its faces are `face`), but it must be a valid one.
        cubes.add_light(ShadowLight::new(l.position, l.range, 256))?;
    }
    let cube_time = time(&ctx, runs, |e| {
        cubes.update(
            e,
            &casters,
            dpsm::CubeUpdateOptions {
                passes: CubePasses::SixPasses,
                ..Default::default()
            },
        )?;
        Ok(())
    })?;

    // The paraboloid with coverage tiers, for growing texels per pixel.
    let mut out = format!(
        "Equal update time: {} ({lights} lights, {} triangles), {width}×{height} camera, medians of {runs} runs\n\n\
         | method | texels per pixel | update | texels | tile sides (largest, smallest) |\n|---|---:|---:|---:|---|\n\
         | cube N={face} (equal memory to 256²) | — | {:.1} ms | {} | — |\n",
        scene.name,
        scene.triangle_count(),
        cube_time.as_secs_f64() * 1e3,
        6 * (face as u64).pow(2) * lights as u64
    );
    let pooled = |results: &[dpsm_bench::accuracy::LightResult], cube: bool| {
        let (wrong, tested) = results.iter().fold((0u64, 0u64), |(w, n), r| {
            let c = if cube { r.cube.counts } else { r.paraboloid.counts };
            (w + c.wrong, n + c.tested)
        });
        100.0 * wrong as f64 / tested.max(1) as f64
    };
    let mut equal_time = String::new();
    for coverage in [dpsm::Coverage::Exact, dpsm::Coverage::Raster] {
        let mode = format!("{coverage:?}").to_lowercase();
        let mut chosen: Option<(f32, Vec<u32>, Duration)> = None;
        for k in [0.25f32, 0.5, 1.0, 2.0, 4.0] {
            let mut shadows = ShadowMaps::new(
                device,
                queue,
                ShadowConfig {
                    atlas_size: 8192,
                    max_lights: lights as u32,
                    full_policy: FullAtlasPolicy::Downgrade { min_tile: 32 },
                    coverage,
                    ..Default::default()
                },
            )?;
            let ids: Vec<_> = scene
                .lights
                .iter()
                .map(|l| shadows.add_light(ShadowLight::new(l.position, l.range, 32)))
                .collect::<Result<_, _>>()?;
            let mut tiers = CoverageTiers::new(TierPolicy {
                tiers: vec![1024, 512, 256, 128, 64, 32],
                texels_per_pixel: k,
                budget: u64::MAX,
                ..Default::default()
            })?;
            tiers.update(&mut shadows, &view)?;
            let sizes: Vec<u32> = ids
                .iter()
                .map(|id| shadows.tiles(*id).map_or(0, |t| t.size()))
                .collect();
            let t = time(&ctx, runs, |e| {
                shadows.update(e, &casters, dpsm::UpdateOptions::default())?;
                Ok(())
            })?;
            let texels: u64 = sizes.iter().map(|s| 2 * (*s as u64).pow(2)).sum();
            out += &format!(
                "| dual paraboloid ({mode}), coverage tiers | {k} | {:.1} ms | {texels} | {}, {} |\n",
                t.as_secs_f64() * 1e3,
                sizes.iter().max().unwrap_or(&0),
                sizes.iter().min().unwrap_or(&0)
            );
            if t <= cube_time || chosen.is_none() {
                chosen = Some((k, sizes, t));
            }
        }
        let Some((k, sizes, t)) = chosen else { continue };
        // Against the truth over the camera's pixels, pooled over the lights.
        let mut harness = Harness::new(device);
        harness.coverage = coverage;
        harness.light_tiles = Some(sizes);
        let (_, tiered) = harness.measure(device, queue, &scene, width, height, 256, &[true])?;
        let mut uniform = Harness::new(device);
        uniform.coverage = coverage;
        let (_, flat) = uniform.measure(device, queue, &scene, width, height, 256, &[true])?;
        let note = if t <= cube_time {
            ""
        } else {
            " (slower than the cube even so)"
        };
        equal_time += &format!(
            "| {mode} | {k} | {:.1} ms{note} | {:.3} | {:.3} | {:.3} |\n",
            t.as_secs_f64() * 1e3,
            pooled(&tiered[0].lights, false),
            pooled(&tiered[0].lights, true),
            pooled(&flat[0].lights, false),
        );
    }
    out += &format!(
        "\nAt equal time (the largest factor no slower than the cube's {:.1} ms, else the smallest), misclassified % over the camera's pixels, pooled over the lights:\n\n\
         | paraboloid coverage | texels per pixel | its update | paraboloid with tiers | cube N={face} | paraboloid, 256² for every light |\n\
         |---|---:|---:|---:|---:|---:|\n{equal_time}",
        cube_time.as_secs_f64() * 1e3
    );
    Ok(out)
}

const USAGE: &str = "usage: equal_time [--rooms N] [--runs R]
  --rooms N  N x N rooms, a light each, 1 to 32 (default 6)
  --runs R   timed runs per update, 1 to 50 (default 3)";

/// `(rooms, runs)` from the command line.
fn parse() -> Result<(usize, usize), String> {
    let (mut rooms, mut runs) = (6, 3);
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        if flag == "-h" || flag == "--help" {
            return Err(String::new());
        }
        let v = args.next().ok_or_else(|| format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--rooms" => rooms = cli::whole(&flag, &v, 1..=32)? as usize,
            "--runs" => runs = cli::whole(&flag, &v, 1..=50)? as usize,
            _ => return Err(format!("unknown flag {flag}")),
        }
    }
    Ok((rooms, runs))
}

fn main() -> ExitCode {
    cli::main(USAGE, parse, |(rooms, runs)| Ok(run(rooms, runs)? + "\n"))
}
