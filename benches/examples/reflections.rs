//! Renders a mirror sphere and a row of spheres of rising roughness lit by a dual-paraboloid
//! reflection probe (with shadowed point lights) and writes a PNG; `--compare` puts the cube
//! probe's render (at equal memory) and their difference beside it.
//!
//! `cargo run --release --example reflections -- [--scene PATH] [--scene-index N] [--probe X,Y,Z]
//! [--compare] [--out PATH] [--size WxH] [--tile N] [--no-parallax] [--probe-out PATH] [--runs N]`

use std::process::ExitCode;
use std::time::{Duration, Instant};

use glam::Vec3;

use dpsm::reflection::{self, ParallaxBox, ProbeSettings, ReflectionProbe};
use dpsm::{CubeProbe, EnvironmentProbe, LightFrame, ShadowConfig, ShadowLight, ShadowMaps};
use dpsm_bench::cli;
use dpsm_bench::gpu::{self, GpuContext};
use dpsm_bench::lighting::{ForwardRenderer, MeshDraw, Shading, DEPTH_FORMAT};
use dpsm_bench::scene::{GpuScene, LoadOptions, ReflectionScene, Scene};

const USAGE: &str = "usage: reflections [--scene PATH] [--scene-index N] [--probe X,Y,Z] [--compare] \
[--out PATH] [--size WxH] [--tile N] [--no-parallax] [--probe-out PATH] [--runs N]
  --scene PATH      a .gltf or .glb file: the mirror and the row of spheres are added at the
                    probe (default: the built-in reflection room)
  --scene-index N   which scene of the file (default: its default scene)
  --probe X,Y,Z     probe position, where the mirror sphere goes (default: the room's, or on
                    the ground in front of the file's model)
  --compare         write [paraboloid | cube at equal memory | 4 x difference] side by side
  --out PATH        PNG to write (default reflections.png)
  --size WxH        image size of one render in pixels (default 1280x720)
  --tile N          paraboloid tile side in texels, 8 to 2048 (default 256); the cube face is
                    N / sqrt(3)
  --no-parallax     look reflections up at infinity instead of box-projecting them on the room
  --probe-out PATH  also write the paraboloid probe's levels (both hemispheres, tone-mapped)
  --runs N          probe updates timed per method, alternating (default 5)";

struct Args {
    scene: Option<String>,
    scene_index: Option<usize>,
    probe: Option<Vec3>,
    compare: bool,
    out: String,
    width: u32,
    height: u32,
    tile: u32,
    parallax: bool,
    probe_out: Option<String>,
    runs: usize,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        scene: None,
        scene_index: None,
        probe: None,
        compare: false,
        out: "reflections.png".into(),
        width: 1280,
        height: 720,
        tile: 256,
        parallax: true,
        probe_out: None,
        runs: 5,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        match flag.as_str() {
            "--help" | "-h" => return Err(String::new()),
            "--compare" => {
                a.compare = true;
                continue;
            }
            "--no-parallax" => {
                a.parallax = false;
                continue;
            }
            _ => {}
        }
        let value = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
        let number = |v: &str| {
            v.parse::<u32>()
                .map_err(|_| format!("{flag}: `{v}` is not a whole number"))
        };
        match flag.as_str() {
            "--scene" => a.scene = Some(value),
            "--scene-index" => a.scene_index = Some(number(&value)? as usize),
            "--probe" => {
                let f = cli::floats(&flag, &value, &[3])?;
                a.probe = Some(Vec3::new(f[0], f[1], f[2]));
            }
            "--out" => a.out = value,
            "--probe-out" => a.probe_out = Some(value),
            "--size" => (a.width, a.height) = cli::size(&flag, &value, 4096)?,
            "--tile" => {
                a.tile = number(&value)?;
                if !(reflection::MIN_SIZE..=2048).contains(&a.tile) {
                    return Err(format!("--tile: {value} must be between 8 and 2048"));
                }
            }
            "--runs" => {
                a.runs = number(&value)? as usize;
                if !(1..=100).contains(&a.runs) {
                    return Err(format!("--runs: {value} must be between 1 and 100"));
                }
            }
            _ => return Err(format!("unknown flag {flag}")),
        }
    }
    Ok(a)
}

fn ms(d: Duration) -> String {
    format!("{:.1} ms", d.as_secs_f64() * 1e3)
}

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

/// The reflection scene: the built-in room, or a file with the spheres added at the probe.
fn build_scene(args: &Args) -> Result<ReflectionScene, Box<dyn std::error::Error>> {
    let Some(path) = &args.scene else {
        return Ok(match args.probe {
            Some(p) => ReflectionScene::room_at(p),
            None => ReflectionScene::room(),
        });
    };
    let (mut scene, report) = dpsm_bench::scene::load(
        std::path::Path::new(path),
        &LoadOptions {
            scene_index: args.scene_index,
        },
    )?;
    for w in &report.warnings {
        eprintln!("warning: {path}: {w}");
    }
    let bounds = scene.bounds().ok_or("the scene is empty")?;
    // By default the mirror stands on the ground in front of the model (+Z), facing it.
    let size = bounds.max - bounds.min;
    let radius = 0.2 * size.max_element().max(1e-3);
    let probe = args.probe.unwrap_or(Vec3::new(
        bounds.center().x,
        bounds.min.y + 1.1 * radius,
        bounds.max.z + 1.5 * radius,
    ));
    let mirror = scene.add_reflection_spheres(probe, radius, Vec3::new(0.0, -0.5 * radius, 2.4 * radius));
    scene.choose_lights(&[], 2);
    let all = scene.bounds().ok_or("the scene is empty")?;
    scene.add_ground(all);
    scene.look_from(
        probe + Vec3::new(0.0, 1.5 * radius, 7.0 * radius),
        probe + Vec3::new(0.0, 0.2 * radius, 0.0),
    );
    Ok(ReflectionScene {
        scene,
        probe,
        mirror,
        room: None,
    })
}

fn run(args: Args) -> Result<String, Box<dyn std::error::Error>> {
    let ctx = GpuContext::new_headless(ShadowMaps::REQUIRED_FEATURES | reflection::REQUIRED_FEATURES)?;
    println!("adapter: {}", ctx.describe());
    let (device, queue) = (&ctx.device, &ctx.queue);
    let mut rs = build_scene(&args)?;
    let scene: &mut Scene = &mut rs.scene;
    println!(
        "scene: {}, {} objects, {} triangles, {} lights, probe at {:?}",
        scene.name,
        scene.objects.len(),
        scene.triangle_count(),
        scene.lights.len(),
        rs.probe
    );
    let mut shadows = ShadowMaps::new(
        device,
        queue,
        ShadowConfig {
            atlas_size: 2048,
            max_lights: scene.lights.len() as u32,
            ..Default::default()
        },
    )?;
    for light in &mut scene.lights {
        light.shadow = Some(shadows.add_light(ShadowLight::new(light.position, light.range, 512))?);
    }
    let color_format = wgpu::TextureFormat::Rgba8UnormSrgb;
    let mut renderer =
        ForwardRenderer::new(device, queue, color_format, &shadows, scene.lights.len() as u32)?;
    let gpu_scene = GpuScene::upload(device, Some(&renderer), scene)?;
    let draws = gpu_scene.draws(scene);
    // The probe sits inside the mirror: its own passes leave the mirror out.
    let probe_draws: Vec<MeshDraw> = draws
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != rs.mirror)
        .map(|(_, d)| d.clone())
        .collect();
    let parallax = rs.room.filter(|_| args.parallax).map(|b| ParallaxBox {
        min: b.min,
        max: b.max,
    });
    let settings = ProbeSettings {
        size: args.tile,
        range: 4.0 * scene.bounds().map_or(100.0, |b| b.diagonal()),
        parallax,
        ..Default::default()
    };
    let mut paraboloid = EnvironmentProbe::new(device, queue, LightFrame::new(rs.probe), settings)?;
    let mut cube = CubeProbe::new(device, queue, rs.probe, settings.equal_memory_cube())?;
    let clear = if rs.room.is_some() {
        wgpu::Color::BLACK
    } else {
        wgpu::Color {
            r: 0.35,
            g: 0.45,
            b: 0.6,
            a: 1.0,
        }
    };
    let shading = Shading::default();

    let mut encoder = device.create_command_encoder(&Default::default());
    shadows.update(
        &mut encoder,
        &gpu_scene.casters(scene),
        dpsm::UpdateOptions::default(),
    )?;
    queue.submit([encoder.finish()]);

    // Probe updates, the methods alternating; the first of each is a warm-up. The render
    // passes and the prefilter are submitted and timed apart (submit to idle).
    let wait = || {
        device.poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        })
    };
    let mut render_times: [Vec<Duration>; 2] = [Vec::new(), Vec::new()];
    let mut prefilter_times: [Vec<Duration>; 2] = [Vec::new(), Vec::new()];
    let mut draw_calls = [0u32; 2];
    for run in 0..=args.runs {
        for (m, probe) in [&mut paraboloid as &mut dyn ReflectionProbe, &mut cube]
            .into_iter()
            .enumerate()
        {
            let t = Instant::now();
            let mut encoder = device.create_command_encoder(&Default::default());
            draw_calls[m] = renderer.render_probe_targets(
                &mut encoder,
                &*probe,
                clear,
                &shading,
                &scene.lights,
                &probe_draws,
                &shadows,
                None,
            )?;
            queue.submit([encoder.finish()]);
            wait()?;
            let render = t.elapsed();
            let t = Instant::now();
            let mut encoder = device.create_command_encoder(&Default::default());
            probe.finish_update(&mut encoder, None);
            queue.submit([encoder.finish()]);
            wait()?;
            if run > 0 {
                render_times[m].push(render);
                prefilter_times[m].push(t.elapsed());
            }
        }
    }
    let mut report = String::new();
    report += "| probe | texels per level 0 | memory (sampled + scratch) | passes | draws | render passes | prefilter | update |\n";
    report += "|---|---:|---:|---:|---:|---:|---:|---:|\n";
    let mut updates = [Duration::ZERO; 2];
    for (m, probe) in [&paraboloid as &dyn ReflectionProbe, &cube]
        .into_iter()
        .enumerate()
    {
        let side = probe.settings().size;
        let (render, prefilter) = (
            median(render_times[m].clone()),
            median(prefilter_times[m].clone()),
        );
        updates[m] = render + prefilter;
        let mib = |b: u64| b as f64 / (1 << 20) as f64;
        // An exact paraboloid capture draws two passes per target: its winners, then shading.
        let exact = m == 0 && renderer.exact_probes();
        report += &format!(
            "| {} | {} × {side}² | {:.2} + {:.2} MiB | {} | {} | {} | {} | {} |\n",
            match (m, exact) {
                (0, true) => "dual paraboloid (exact)",
                (0, false) => "dual paraboloid (raster)",
                _ => "cube",
            },
            probe.targets(),
            mib(probe.memory_bytes()),
            mib(probe.scratch_bytes()),
            probe.targets() * if exact { 2 } else { 1 },
            draw_calls[m],
            ms(render),
            ms(prefilter),
            ms(updates[m]),
        );
    }
    let ratio =
        |v: &[Vec<Duration>; 2]| median(v[1].clone()).as_secs_f64() / median(v[0].clone()).as_secs_f64();
    report += &format!(
        "\ncube / paraboloid: render passes {:.2}, prefilter {:.2}, update {:.2} (medians of {} alternating runs, submit to idle)\n",
        ratio(&render_times),
        ratio(&prefilter_times),
        updates[1].as_secs_f64() / updates[0].as_secs_f64(),
        args.runs
    );

    let size = wgpu::Extent3d {
        width: args.width,
        height: args.height,
        depth_or_array_layers: 1,
    };
    let target = |format, usage| {
        device.create_texture(&wgpu::TextureDescriptor {
            label: Some("reflections target"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    let color = target(
        color_format,
        wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
    );
    let depth = target(DEPTH_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT);
    let aspect = args.width as f32 / args.height as f32;
    let mut render = |probe: &dyn ReflectionProbe| -> Result<Vec<u8>, Box<dyn std::error::Error>> {
        let mut encoder = device.create_command_encoder(&Default::default());
        renderer.render(
            &mut encoder,
            &color.create_view(&Default::default()),
            &depth.create_view(&Default::default()),
            clear,
            &scene.camera,
            aspect,
            &shading,
            &scene.lights,
            &draws,
            &shadows,
            Some(probe),
            None,
        )?;
        queue.submit([encoder.finish()]);
        Ok(gpu::read_texture(
            device,
            queue,
            &color,
            wgpu::TextureAspect::All,
            4,
        )?)
    };
    let dp_image = render(&paraboloid)?;
    let (w, h) = (args.width as usize, args.height as usize);
    let picture = if args.compare {
        let cube_image = render(&cube)?;
        let mut out = vec![0u8; w * 3 * h * 4];
        let mut sum = 0.0f64;
        for y in 0..h {
            for x in 0..w {
                let i = (y * w + x) * 4;
                for c in 0..4 {
                    let (a, b) = (dp_image[i + c], cube_image[i + c]);
                    let diff = if c == 3 {
                        255
                    } else {
                        (a.abs_diff(b) as u32 * 4).min(255) as u8
                    };
                    if c < 3 {
                        sum += a.abs_diff(b) as f64;
                    }
                    out[(y * 3 * w + x) * 4 + c] = a;
                    out[(y * 3 * w + w + x) * 4 + c] = b;
                    out[(y * 3 * w + 2 * w + x) * 4 + c] = diff;
                }
            }
        }
        report += &format!(
            "mean |paraboloid − cube| over the picture: {:.2} / 255 per channel\n",
            sum / (w * h * 3) as f64
        );
        image::save_buffer(
            &args.out,
            &out,
            3 * args.width,
            args.height,
            image::ColorType::Rgba8,
        )
        .map_err(|e| format!("writing {}: {e}", args.out))?;
        "paraboloid | cube | 4 × difference"
    } else {
        image::save_buffer(
            &args.out,
            &dp_image,
            args.width,
            args.height,
            image::ColorType::Rgba8,
        )
        .map_err(|e| format!("writing {}: {e}", args.out))?;
        "paraboloid"
    };
    report += &format!("wrote {} ({picture})\n", args.out);
    if let Some(path) = &args.probe_out {
        write_levels(device, queue, &paraboloid, path)?;
        report += &format!("wrote {path} (probe levels, front | back, rows by level)\n");
    }
    Ok(report)
}

/// Every level of the paraboloid probe, both hemispheres side by side, level after level
/// down the picture (each scaled up to the level-0 side), tone-mapped as the renderer does.
fn write_levels(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    probe: &EnvironmentProbe,
    path: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    let n = probe.settings().size as usize;
    let levels = probe.levels() as usize;
    let mut out = vec![0u8; 2 * n * n * levels * 4];
    for level in 0..levels {
        let texels = gpu::read_rgba16f(device, queue, probe.texture(), level as u32)?;
        let side = (n >> level).max(1);
        for layer in 0..2 {
            for y in 0..n {
                for x in 0..n {
                    let t = texels[layer * side * side + (y * side / n) * side + x * side / n];
                    let o = ((level * n + y) * 2 * n + layer * n + x) * 4;
                    for c in 0..3 {
                        let mapped = 1.0 - (-t[c]).exp();
                        out[o + c] = (mapped.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0).round() as u8;
                    }
                    out[o + 3] = 255;
                }
            }
        }
    }
    image::save_buffer(
        path,
        &out,
        2 * n as u32,
        (n * levels) as u32,
        image::ColorType::Rgba8,
    )
    .map_err(|e| format!("writing {path}: {e}"))?;
    Ok(())
}

fn main() -> ExitCode {
    cli::main(USAGE, parse_args, run)
}
