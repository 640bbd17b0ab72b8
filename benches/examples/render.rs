//! Renders the built-in scene headless with dual-paraboloid point-light shadows and writes a PNG.
//!
//! `cargo run --release --example render -- [--scene PATH] [--scene-index N] [--light X,Y,Z[,RANGE]]...
//! [--camera EX,EY,EZ,TX,TY,TZ] [--out PATH] [--size WxH] [--lights N] [--atlas SIZE] [--tile SIZE]
//! [--pcf TAPS] [--light-radius R] [--atlas-out PATH]`

use std::process::ExitCode;
use std::time::{Duration, Instant};

use dpsm_bench::cli;
use dpsm_bench::gpu::{self, GpuContext, GpuTimer};

use dpsm::{FullAtlasPolicy, ShadowConfig, ShadowLight, ShadowMaps, ShadowSettings};
use dpsm_bench::lighting::{ForwardRenderer, Shading, DEPTH_FORMAT};
use dpsm_bench::scene::{GpuScene, LightSource, LoadOptions, Scene};

const USAGE: &str = "usage: render [--scene PATH] [--scene-index N] [--light X,Y,Z[,RANGE]]... \
[--camera EX,EY,EZ,TX,TY,TZ] [--out PATH] [--size WxH] [--lights N] [--atlas SIZE] [--tile SIZE] [--pcf TAPS] \
[--light-radius R] [--atlas-out PATH]
  --scene PATH      a .gltf or .glb file, or builtin:room|sphere|lowpoly|pillars|dense|seamwall|pole|seampenumbra,
                    the spot scenes builtin:spots|spot30|spot90|spot150|spot179, or the masked
                    builtin:fence and its opaque twin builtin:fencemesh
                    (default: the built-in room)
  --scene-index N   which scene of the file (default: its default scene)
  --light X,Y,Z[,RANGE]  a point light (repeatable); replaces the file's lights
                    (default range: 1.5 x the scene's diagonal)
  --camera EX,EY,EZ,TX,TY,TZ  eye and target (default: the file's camera, else framed on the bounds)
  --no-ground       do not add a ground plane under a loaded scene
  --no-masks        draw alpha-masked materials (glTF MASK, builtin:fence) as opaque, in the
                    view and in the shadows
  --out PATH        PNG to write (default dpsm.png)
  --size WxH        image size in pixels (default 1280x720)
  --lights N        number of automatic lights, 1 to 64, when neither --light nor the file gives
                    any (default 3)
  --atlas SIZE      shadow atlas side in texels, a power of two (default 4096)
  --tile SIZE       tile side per hemisphere (a spot: its one tile) in texels, a power of two (default 1024)
  --pcf TAPS        PCF taps per lookup, 1 to 64 (default 16)
  --light-radius R  radius of every light's sphere in metres: soft shadows that harden towards
                    their casters (default 0, point lights)
  --atlas-out PATH  also write the shadow atlas as a grey-scale PNG (near dark, far light)";

struct Args {
    scene: Option<String>,
    scene_index: Option<usize>,
    lights_at: Vec<(glam::Vec3, Option<f32>)>,
    camera: Option<(glam::Vec3, glam::Vec3)>,
    ground: bool,
    masks: bool,
    out: String,
    width: u32,
    height: u32,
    lights: usize,
    atlas: u32,
    tile: u32,
    pcf: u32,
    light_radius: f32,
    atlas_out: Option<String>,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        scene: None,
        scene_index: None,
        lights_at: Vec::new(),
        camera: None,
        ground: true,
        masks: true,
        out: "dpsm.png".into(),
        width: 1280,
        height: 720,
        lights: 3,
        atlas: 4096,
        tile: 1024,
        pcf: 16,
        light_radius: 0.0,
        atlas_out: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        if flag == "--help" || flag == "-h" {
            return Err(String::new());
        }
        if flag == "--no-ground" {
            a.ground = false;
            continue;
        }
        if flag == "--no-masks" {
            a.masks = false;
            continue;
        }
        let value = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
        let number = |v: &str| {
            v.parse::<u32>()
                .map_err(|_| format!("{flag}: `{v}` is not a whole number"))
        };
        match flag.as_str() {
            "--scene" => a.scene = Some(value),
            "--scene-index" => a.scene_index = Some(number(&value)? as usize),
            "--light" => a.lights_at.push(cli::light(&flag, &value)?),
            "--camera" => a.camera = Some(cli::camera(&flag, &value)?),
            "--out" => a.out = value,
            "--atlas-out" => a.atlas_out = Some(value),
            "--size" => (a.width, a.height) = cli::size(&flag, &value, 8192)?,
            "--lights" => {
                a.lights = number(&value)? as usize;
                if !(1..=64).contains(&a.lights) {
                    return Err(format!("--lights: {value} must be between 1 and 64"));
                }
            }
            "--atlas" => a.atlas = number(&value)?,
            "--tile" => a.tile = number(&value)?,
            "--light-radius" => {
                a.light_radius = cli::metres(&flag, &value, true)?;
            }
            "--pcf" => {
                a.pcf = number(&value)?;
                if !(1..=64).contains(&a.pcf) {
                    return Err(format!("--pcf: {value} must be between 1 and 64"));
                }
            }
            _ => return Err(format!("unknown flag {flag}")),
        }
    }
    for (name, v) in [("--atlas", a.atlas), ("--tile", a.tile)] {
        if !v.is_power_of_two() {
            return Err(format!("{name}: {v} must be a power of two"));
        }
    }
    if a.lights_at.len() > 64 {
        return Err("at most 64 --light flags".into());
    }
    if a.tile > a.atlas / 2 {
        return Err(format!(
            "--tile {} needs an atlas of at least {} (two tiles per light)",
            a.tile,
            a.tile * 2
        ));
    }
    Ok(a)
}

fn ms(d: Duration) -> String {
    format!("{:.2} ms", d.as_secs_f64() * 1e3)
}

fn run(args: Args) -> Result<String, Box<dyn std::error::Error>> {
    let ctx = GpuContext::new_headless(ShadowMaps::REQUIRED_FEATURES)?;
    println!("adapter: {}", ctx.describe());
    let (device, queue) = (&ctx.device, &ctx.queue);

    let mut scene = match &args.scene {
        None => Scene::builtin(args.lights),
        Some(spec) if spec.starts_with("builtin:") => {
            let name = &spec["builtin:".len()..];
            Scene::builtin_named(name, args.lights).ok_or_else(|| {
                format!(
                    "unknown built-in scene `{name}` (known: {})",
                    [
                        &Scene::BUILTIN_NAMES[..],
                        &Scene::SPOT_NAMES[..],
                        &Scene::MASK_NAMES[..]
                    ]
                    .concat()
                    .join(", ")
                )
            })?
        }
        Some(path) => {
            let t = Instant::now();
            let (scene, report) = dpsm_bench::scene::load(
                std::path::Path::new(path),
                &LoadOptions {
                    scene_index: args.scene_index,
                },
            )?;
            for w in &report.warnings {
                eprintln!("warning: {path}: {w}");
            }
            println!(
                "loaded {path} in {}: {} primitives, {} instances, {} nodes, {} file lights",
                ms(t.elapsed()),
                report.primitives,
                report.instances,
                report.nodes,
                report.lights
            );
            scene
        }
    };
    if !args.masks {
        scene.drop_masks();
    }
    let bounds = scene.bounds().ok_or("the scene is empty")?;
    if scene.choose_lights(&args.lights_at, args.lights) == LightSource::Automatic {
        println!(
            "no lights given or in the scene: {} placed by Scene::auto_lights",
            scene.lights.len()
        );
    }
    if args.scene.as_ref().is_some_and(|s| !s.starts_with("builtin:")) && args.ground {
        // A receiver under a loaded asset, so its shadows have somewhere to fall.
        scene.add_ground(bounds);
    }
    if let Some((eye, target)) = args.camera {
        scene.look_from(eye, target);
    }
    println!(
        "scene: {}, {} objects, {} triangles, {} lights",
        scene.name,
        scene.objects.len(),
        scene.triangle_count(),
        scene.lights.len()
    );
    let mut shadows = ShadowMaps::new(
        device,
        queue,
        ShadowConfig {
            atlas_size: args.atlas,
            max_lights: scene.lights.len() as u32,
            full_policy: FullAtlasPolicy::Downgrade { min_tile: 32 },
            ..Default::default()
        },
    )?;
    for light in &mut scene.lights {
        // A point light, or a scene's spot along its cone.
        let id = shadows.add_light(ShadowLight {
            settings: ShadowSettings {
                pcf_taps: args.pcf,
                light_radius: args.light_radius,
                ..Default::default()
            },
            ..light.shadow_light(args.tile)
        })?;
        let got = shadows.tiles(id).map_or(0, |t| t.size());
        if got != args.tile {
            eprintln!(
                "warning: the atlas is full; light {} got {got}² tiles instead of {}²",
                id.index(),
                args.tile
            );
        }
        light.shadow = Some(id);
    }

    let color_format = wgpu::TextureFormat::Rgba8UnormSrgb;
    let mut renderer =
        ForwardRenderer::new(device, queue, color_format, &shadows, scene.lights.len() as u32)?;
    let gpu_scene = GpuScene::upload(device, Some(&renderer), &scene)?;
    let size = wgpu::Extent3d {
        width: args.width,
        height: args.height,
        depth_or_array_layers: 1,
    };
    let target =
        |format, usage, label| gpu::target_texture(device, label, (size.width, size.height), format, usage);
    let color = target(
        color_format,
        wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        "colour",
    );
    let depth = target(DEPTH_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT, "depth");
    let color_view = color.create_view(&Default::default());
    let depth_view = depth.create_view(&Default::default());
    let timer = GpuTimer::new(device, queue, 2);
    let casters = gpu_scene.casters(&scene);
    let draws = gpu_scene.draws(&scene);
    let aspect = args.width as f32 / args.height as f32;

    // Two frames: the first compiles pipelines and warms caches; the second is the one timed.
    let mut report = None;
    for _frame in 0..2 {
        let mut encoder = device.create_command_encoder(&Default::default());
        let t0 = Instant::now();
        let stats = shadows.update(
            &mut encoder,
            &casters,
            dpsm::UpdateOptions {
                timestamp_writes: timer.as_ref().and_then(|t| t.pass_writes(0)),
                ..Default::default()
            },
        )?;
        let t1 = Instant::now();
        renderer.render(
            &mut encoder,
            &color_view,
            &depth_view,
            wgpu::Color {
                r: 0.02,
                g: 0.02,
                b: 0.03,
                a: 1.0,
            },
            &scene.camera,
            aspect,
            &Shading::default(),
            &scene.lights,
            &draws,
            &shadows,
            None,
            timer.as_ref().and_then(|t| t.pass_writes(1)),
        )?;
        let t2 = Instant::now();
        if let Some(t) = &timer {
            t.resolve(&mut encoder);
        }
        queue.submit([encoder.finish()]);
        let gpu_times = match &timer {
            Some(t) => Some(t.read(device)?),
            None => {
                device.poll(wgpu::PollType::Wait {
                    submission_index: None,
                    timeout: None,
                })?;
                None
            }
        };
        let wall = t0.elapsed();
        report = Some((stats, t1 - t0, t2 - t1, gpu_times, wall));
    }
    let (stats, shadow_cpu, light_cpu, gpu_times, wall) = report.expect("two frames ran");
    println!(
        "shadow pass ({} coverage): {} hemispheres, {} draws, {} setup dispatches, {} culled, {} triangles submitted; CPU encode {}{}",
        format!("{:?}", shadows.coverage()).to_lowercase(),
        stats.hemispheres,
        stats.draws,
        stats.dispatches,
        stats.culled,
        stats.triangles,
        ms(shadow_cpu),
        gpu_times
            .as_ref()
            .map_or(String::new(), |g| format!(", GPU {}", ms(g[0])))
    );
    println!(
        "lighting pass: {}x{}, {} lights, {} PCF taps; CPU encode {}{}",
        args.width,
        args.height,
        scene.lights.len(),
        args.pcf,
        ms(light_cpu),
        gpu_times
            .as_ref()
            .map_or(String::new(), |g| format!(", GPU {}", ms(g[1])))
    );
    if gpu_times.is_none() {
        println!("(no GPU timestamps: the adapter lacks TIMESTAMP_QUERY)");
    }
    println!(
        "frame wall time (encode + GPU + readback of timestamps): {}",
        ms(wall)
    );

    let pixels = gpu::read_texture(device, queue, &color, wgpu::TextureAspect::All, 4)?;
    image::save_buffer(
        &args.out,
        &pixels,
        args.width,
        args.height,
        image::ColorType::Rgba8,
    )
    .map_err(|e| format!("writing {}: {e}", args.out))?;
    println!("wrote {}", args.out);

    if let Some(path) = &args.atlas_out {
        let atlas = shadows.atlas_texture();
        let depths = gpu::read_depths(device, queue, atlas)?;
        let grey: Vec<u8> = depths
            .iter()
            .map(|d| (d.clamp(0.0, 1.0).sqrt() * 255.0).round() as u8)
            .collect();
        image::save_buffer(path, &grey, atlas.width(), atlas.height(), image::ColorType::L8)
            .map_err(|e| format!("writing {path}: {e}"))?;
        println!("wrote {path} (atlas {}², grey = sqrt(depth))", atlas.width());
    }
    Ok(String::new())
}

fn main() -> ExitCode {
    cli::main(USAGE, parse_args, run)
}
