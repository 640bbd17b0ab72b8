//! Shadow-update cost, measured in one run with the methods alternating frame by frame:
//! dual paraboloid (simple and instanced) against a cube (six passes, and one multiview pass
//! where the adapter has it) at equal memory and at equal worst-case density, a
//! dual-paraboloid update against plain perspective depth passes of the same triangles into
//! the same number of texels (the limit: what any depth pass costs on this machine), a cached
//! update where 1 of N lights moved, and the lighting pass with paraboloid against cube
//! lookups; plus a PNG chart of update time against light count.
//!
//! `cargo run --release --example bench_report -- --help` lists the flags.
//!
//! Times are medians of the GPU time between timestamps written before and after each update
//! (where the adapter writes timestamps inside encoders; else submit-to-idle wall time) and of
//! CPU encode time. Compare them as ratios within one run, never across machines.

mod chart;
mod variants;

use std::process::ExitCode;
use std::time::{Duration, Instant};

use dpsm::{
    AtlasDepth, Caster, Coverage, ExactOptions, ExactWork, FullAtlasPolicy, LightId, PipelineCounts, Redraw,
    ShadowConfig, ShadowLight, ShadowMaps, UpdateOptions, UpdatePath, WorkCounters,
};
use dpsm::{CubeConfig, CubeDepth, CubePasses, CubeShadowMaps, SpotMapConfig, SpotShadowMaps};
use dpsm_bench::accuracy::{matched_face_size, ENGINE_CUBE};
use dpsm_bench::cli;
use dpsm_bench::gpu::{GpuContext, GpuTimer};
use dpsm_bench::lighting::{MaterialTexture, PointLight, SpotCone};
use dpsm_bench::scene::{GpuScene, Scene};
use glam::{Mat4, Vec3};

const USAGE: &str =
    "usage: bench_report [--triangles N]... [--lights N]... [--tile M] [--frames F] [--cached-lights N] [--json PATH]
  --triangles N      scene size (repeatable; default 10000 and 100000)
  --lights N         light count (repeatable; default 1, 8, 32 and 128)
  --tile M           paraboloid tile side (default 256); cube faces are matched to it
  --frames F         measured frames per method (default 5, after one warm-up)
  --cached-lights N  lights of the cached-update comparison, one of which moves each frame,
                     on the smallest scene (default 64)
  --lighting WxH     size of the lighting-pass comparison, paraboloid lookups against cube
                     lookups with the same PCF taps, for 8 and 32 lights (default 1920x1080;
                     0x0 skips it)
  --rooms N          also measure the many-lights scene: N x N rooms, a light each (16 gives 256
                     lights and about 690 k triangles), every update path
  --direct-texels N, --split-texels N, --record-slots N
                     tune the exact pass (dpsm::ExactOptions; the atlas is the same whatever
                     they say) for every exact row but the records-only one
  --two-sided        draw every caster from both faces: the benchmark's closed spheres and a glTF
                     file's single-sided materials cast from the faces towards the light alone
                     otherwise (dpsm::Faces), as engines draw them; this gives 0.2.0's rows
  --spot-angle DEG   the cone of the spot rows (default 90): the same lights as spots aimed down,
                     the paraboloid spot (dp-spot, one zoomed tile) against a perspective spot map
                     of the same side (persp-spot, hardware depth)
  --gltf PATH        also measure a glTF scene (the shared VC asset, say) with automatic lights
  --chart PATH       the PNG chart of update time against light count (default bench_report.png)
  --json PATH        also write every timed update row as a JSON array of objects with the keys
                     triangles, lights, method, memory, update_ms, wall_ms (submit to idle, median;
                     null for the rooms), encode_ms, draws, and the work
                     one more update of it counted: vs_invocations, fs_invocations, cs_invocations,
                     clipper_primitives (pipeline statistics, null where the adapter has none) and,
                     on exact rows, pairs, records, bound_texels, direct_texels, hit_texels (the
                     setup's own counts; hit_texels are the direct tests' hits, overflowed the
                     pairs that found the record slots full)";

struct Args {
    triangles: Vec<usize>,
    lights: Vec<usize>,
    tile: u32,
    frames: usize,
    cached_lights: usize,
    rooms: usize,
    lighting: (u32, u32),
    gltf: Option<String>,
    chart: String,
    /// The exact pass's tuning for every exact row but the records-only one.
    exact: ExactOptions,
    /// Every caster two-sided (`--two-sided`), the closed meshes' culling off.
    two_sided: bool,
    json: Option<String>,
    /// The cone of the spot rows, full angle in degrees (`--spot-angle`).
    spot_angle: f32,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        triangles: Vec::new(),
        lights: Vec::new(),
        tile: 256,
        frames: 5,
        cached_lights: 64,
        lighting: (1920, 1080),
        rooms: 0,
        exact: ExactOptions::default(),
        two_sided: false,
        gltf: None,
        chart: "bench_report.png".into(),
        json: None,
        spot_angle: 90.0,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        if flag == "-h" || flag == "--help" {
            return Err(String::new());
        }
        if flag == "--two-sided" {
            a.two_sided = true;
            continue;
        }
        let v = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
        if flag == "--gltf" {
            a.gltf = Some(v);
            continue;
        }
        if flag == "--chart" {
            a.chart = v;
            continue;
        }
        if flag == "--json" {
            a.json = Some(v);
            continue;
        }
        if flag == "--spot-angle" {
            a.spot_angle = v
                .parse()
                .ok()
                .filter(|d: &f32| *d > 0.0 && *d < 179.0)
                .ok_or_else(|| format!("--spot-angle: `{v}` is not a number of degrees in (0, 179)"))?;
            continue;
        }
        if flag == "--lighting" {
            let (w, h) = v
                .split_once(['x', 'X'])
                .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
                .filter(|(w, h): &(u32, u32)| (*w == 0) == (*h == 0) && *w <= 8192 && *h <= 8192)
                .ok_or_else(|| format!("--lighting: `{v}` is not WxH (at most 8192x8192, or 0x0)"))?;
            a.lighting = (w, h);
            continue;
        }
        let n = cli::floats(&flag, &v, &[1])?[0];
        if !(n >= 1.0 && n.fract() == 0.0) {
            return Err(format!("{flag}: `{v}` must be a whole number of at least 1"));
        }
        match flag.as_str() {
            "--triangles" => a.triangles.push(n as usize),
            "--lights" => a.lights.push(n as usize),
            "--tile" if (n as u32).is_power_of_two() && n >= 16.0 => a.tile = n as u32,
            "--tile" => return Err(format!("--tile: {v} must be a power of two, at least 16")),
            "--frames" => a.frames = n as usize,
            "--cached-lights" => a.cached_lights = n as usize,
            "--rooms" => a.rooms = n as usize,
            "--direct-texels" => a.exact.direct_texels = n as u32,
            "--split-texels" => a.exact.split_texels = n as u32,
            "--record-slots" if n >= 1.0 => a.exact.record_slots = n as u32,
            _ => return Err(format!("unknown flag {flag}")),
        }
    }
    if a.triangles.is_empty() {
        a.triangles = vec![10_000, 100_000];
    }
    if a.lights.is_empty() {
        a.lights = vec![1, 8, 32, 128];
    }
    Ok(a)
}

type Error = Box<dyn std::error::Error>;

/// One timed update: CPU encode, submit-to-idle wall time, and the GPU time between
/// timestamps written before and after the whole update where the adapter writes timestamps
/// inside encoders.
struct Sample {
    encode: Duration,
    wall: Duration,
    gpu: Option<Duration>,
}

/// Records an update with `record` into a fresh encoder between two timestamps, submits it
/// and waits for the device to go idle.
fn timed<T>(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    timer: Option<&GpuTimer>,
    record: impl FnOnce(&mut wgpu::CommandEncoder) -> Result<T, Error>,
) -> Result<(T, Sample), Error> {
    let timer = timer.filter(|_| GpuTimer::encoder_timestamps(device));
    let mut encoder = device.create_command_encoder(&Default::default());
    if let Some(t) = timer {
        t.write(device, &mut encoder, 0, false);
    }
    let t0 = Instant::now();
    let out = record(&mut encoder)?;
    let encode = t0.elapsed();
    if let Some(t) = timer {
        t.write(device, &mut encoder, 0, true);
        t.resolve(&mut encoder);
    }
    let t1 = Instant::now();
    queue.submit([encoder.finish()]);
    device.poll(wgpu::PollType::Wait {
        submission_index: None,
        timeout: None,
    })?;
    let wall = t1.elapsed();
    let gpu = match timer {
        Some(t) => Some(t.read(device)?[0]),
        None => None,
    };
    Ok((out, Sample { encode, wall, gpu }))
}

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Plain perspective depth passes: every caster, a 90° frustum looking down from the light,
/// hardware depth, no fragment shader: as cheap as a depth pass gets on this machine.
struct PlainDepth {
    pipeline: wgpu::RenderPipeline,
    /// The views looking down and up.
    frames: [wgpu::BindGroup; 2],
    objects: wgpu::BindGroup,
    stride: u64,
    target: wgpu::TextureView,
}

const PLAIN_WGSL: &str = r#"
@group(0) @binding(0) var<uniform> view_proj: mat4x4<f32>;
@group(1) @binding(0) var<uniform> model: mat4x4<f32>;
@vertex
fn vs_main(@location(0) position: vec4<f32>) -> @builtin(position) vec4<f32> {
    return view_proj * model * vec4<f32>(position.xyz, 1.0);
}
"#;

impl PlainDepth {
    fn new(device: &wgpu::Device, size: u32, casters: &[Caster], light: Vec3) -> Self {
        use wgpu::util::DeviceExt;
        let uniform = |dynamic| wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: dynamic,
                min_binding_size: wgpu::BufferSize::new(64),
            },
            count: None,
        };
        let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: None,
            entries: &[uniform(false)],
        });
        let object_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: None,
            entries: &[uniform(true)],
        });
        // Two views, down and up, as the paraboloid's two hemispheres look.
        let frame_buffers = [(Vec3::NEG_Y, Vec3::Z), (Vec3::Y, Vec3::Z)].map(|(dir, up)| {
            let view_proj = Mat4::perspective_rh(90f32.to_radians(), 1.0, 0.05, 100.0)
                * Mat4::look_at_rh(light, light + dir, up);
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents: bytemuck::cast_slice(&view_proj.to_cols_array()),
                usage: wgpu::BufferUsages::UNIFORM,
            })
        });
        let align = device.limits().min_uniform_buffer_offset_alignment as u64;
        let stride = 64u64.div_ceil(align) * align;
        let mut bytes = vec![0u8; (stride as usize) * casters.len().max(1)];
        for (i, c) in casters.iter().enumerate() {
            let at = i * stride as usize;
            bytes[at..at + 64].copy_from_slice(bytemuck::cast_slice(&c.model.to_cols_array()));
        }
        let object_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: None,
            contents: &bytes,
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let bind = |layout: &wgpu::BindGroupLayout, buffer: &wgpu::Buffer| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer,
                        offset: 0,
                        size: wgpu::BufferSize::new(64),
                    }),
                }],
            })
        };
        let frames = [
            bind(&frame_layout, &frame_buffers[0]),
            bind(&frame_layout, &frame_buffers[1]),
        ];
        let objects = bind(&object_layout, &object_buffer);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("plain depth"),
            source: wgpu::ShaderSource::Wgsl(PLAIN_WGSL.into()),
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &[Some(&frame_layout), Some(&object_layout)],
            immediate_size: 0,
        });
        let attr = casters[0].position;
        let attributes = [wgpu::VertexAttribute {
            format: attr.format,
            offset: attr.offset,
            shader_location: 0,
        }];
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("plain depth"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: attr.stride,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &attributes,
                })],
            },
            primitive: Default::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: wgpu::TextureFormat::Depth32Float,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::LessEqual),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: None,
            multiview_mask: None,
            cache: None,
        });
        let target = device
            .create_texture(&wgpu::TextureDescriptor {
                label: Some("plain depth target"),
                size: wgpu::Extent3d {
                    width: size,
                    height: size,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Depth32Float,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                view_formats: &[],
            })
            .create_view(&Default::default());
        Self {
            pipeline,
            frames,
            objects,
            stride,
            target,
        }
    }

    /// `passes` depth passes of every caster, each counted by `counters` where given.
    fn render(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        passes: usize,
        counters: Option<&WorkCounters>,
    ) -> u32 {
        let mut draws = 0;
        for p in 0..passes {
            let mut pass = depth_pass(encoder, &self.target, "plain depth");
            let counted = counters.is_some_and(|c| c.begin_render(&mut pass));
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.frames[p % 2], &[]);
            for (i, c) in casters.iter().enumerate() {
                pass.set_bind_group(1, &self.objects, &[(i as u64 * self.stride) as u32]);
                draw_caster(&mut pass, c);
                draws += 1;
            }
            if counted {
                pass.end_pipeline_statistics_query();
            }
        }
        draws
    }
}

/// A depth-only render pass into `view`, cleared to 1 (the plain passes and the variants).
fn depth_pass<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    view: &wgpu::TextureView,
    label: &str,
) -> wgpu::RenderPass<'e> {
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some(label),
        color_attachments: &[],
        depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
            view,
            depth_ops: Some(wgpu::Operations {
                load: wgpu::LoadOp::Clear(1.0),
                store: wgpu::StoreOp::Store,
            }),
            stencil_ops: None,
        }),
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    })
}

/// Binds `c`'s buffers and draws all of it once.
fn draw_caster(pass: &mut wgpu::RenderPass<'_>, c: &Caster) {
    pass.set_vertex_buffer(0, c.vertices);
    if let Some(ix) = &c.indices {
        pass.set_index_buffer(ix.buffer, ix.format);
        pass.draw_indexed(c.range.clone(), ix.base_vertex, 0..1);
    } else {
        pass.draw(c.range.clone(), 0..1);
    }
}

enum Method {
    Paraboloid(ShadowMaps),
    /// `UpdatePath::Instanced`: one draw per caster.
    Instanced(ShadowMaps),
    /// `UpdatePath::GpuDriven`: culling on the GPU (the exact test in the vertex stage).
    GpuDriven(ShadowMaps),
    /// `ShadowMaps::update` of casters without bounds (no culling), for the limit.
    Unculled(ShadowMaps),
    /// `ShadowMaps::update` of the same casters, each alpha-masked (a chain-link mask).
    Masked(ShadowMaps),
    Cube(CubeShadowMaps, CubePasses),
    /// Perspective spot maps, hardware depth (the spot lights' baseline).
    Spot(SpotShadowMaps),
    /// Six passes of casters without bounds, for the limit.
    UnculledCube(CubeShadowMaps),
    Plain(PlainDepth, usize),
    /// The raster pass with one stage changed, culling off (`variants.rs`).
    Variant(variants::RasterVariant),
}

struct Entry {
    label: String,
    texels_per_light: u64,
    method: Method,
    /// The `--json` row's `method` and `memory`.
    key: (String, &'static str),
    cpu: Vec<Duration>,
    wall: Vec<Duration>,
    /// GPU time from timestamps written before and after the whole update (empty without
    /// encoder timestamps).
    gpu: Vec<Duration>,
    draws: u32,
    /// The pipeline statistics of one update, where the adapter has them.
    counts: Option<PipelineCounts>,
    /// What the exact setup did in that update (exact record-path rows).
    exact: Option<ExactWork>,
}

/// One update of `method` into `encoder` (the culled casters, the same without bounds for the
/// unculled rows and with masks for the masked row), counted by `counters` where given;
/// returns its draws.
fn update(
    method: &mut Method,
    encoder: &mut wgpu::CommandEncoder,
    (casters, unculled, masked): (&[Caster], &[Caster], &[Caster]),
    counters: Option<&WorkCounters>,
) -> Result<u32, Error> {
    let paraboloid = |path| dpsm::UpdateOptions {
        path,
        counters,
        ..Default::default()
    };
    let cube = |passes| dpsm::CubeUpdateOptions {
        passes,
        counters,
        ..Default::default()
    };
    Ok(match method {
        Method::Paraboloid(s) => s.update(encoder, casters, paraboloid(UpdatePath::PerMap))?.draws,
        Method::Instanced(s) => {
            s.update(encoder, casters, paraboloid(UpdatePath::Instanced))?
                .draws
        }
        Method::GpuDriven(s) => {
            s.update(encoder, casters, paraboloid(UpdatePath::GpuDriven))?
                .draws
        }
        Method::Unculled(s) => s.update(encoder, unculled, paraboloid(UpdatePath::PerMap))?.draws,
        Method::Masked(s) => s.update(encoder, masked, paraboloid(UpdatePath::PerMap))?.draws,
        Method::Cube(c, mode) => c.update(encoder, casters, cube(*mode))?.draws,
        Method::Spot(s) => {
            s.update(
                encoder,
                casters,
                dpsm::SpotUpdateOptions {
                    counters,
                    ..Default::default()
                },
            )?
            .draws
        }
        Method::Plain(p, passes) => p.render(encoder, unculled, *passes, counters),
        Method::UnculledCube(c) => c.update(encoder, unculled, cube(CubePasses::SixPasses))?.draws,
        Method::Variant(v) => v.render(encoder, casters, counters),
    })
}

/// The pipeline statistics of the work `record` puts in one encoder, where the device has them.
fn count_work(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    counters: &WorkCounters,
    record: impl FnOnce(&mut wgpu::CommandEncoder) -> Result<u32, Error>,
) -> Result<Option<PipelineCounts>, Error> {
    counters.reset();
    let mut encoder = device.create_command_encoder(&Default::default());
    record(&mut encoder)?;
    counters.resolve(&mut encoder);
    queue.submit([encoder.finish()]);
    Ok(counters.read(device)?)
}

impl Entry {
    /// The figure the ratios use: the GPU timestamp span where the adapter has encoder
    /// timestamps, else the submit-to-idle wall time.
    fn time(&self) -> Duration {
        if self.gpu.is_empty() {
            median(self.wall.clone())
        } else {
            median(self.gpu.clone())
        }
    }
}

fn run(args: &Args) -> Result<String, Box<dyn std::error::Error>> {
    let _ = EXACT.set(args.exact);
    let _ = TWO_SIDED.set(args.two_sided);
    let ctx = GpuContext::new_headless(ShadowMaps::REQUIRED_FEATURES)?;
    let (device, queue) = (&ctx.device, &ctx.queue);
    // A CPU adapter's timestamps do not cover its compute dispatches: lavapipe ran the exact
    // setup outside them (0.2.0 measured 22 ms between timestamps against 260 ms submit to
    // idle for one update, while a raster update read the same either way). There every
    // figure is the submit-to-idle wall time.
    let cpu_adapter = ctx.adapter.get_info().device_type == wgpu::DeviceType::Cpu;
    let timer = GpuTimer::new(device, queue, 1).filter(|_| !cpu_adapter);
    // Enough queries for the update with the most passes (six per light for a cube).
    let counters = WorkCounters::new(device, 4096);
    let clock = if timer.is_some() && GpuTimer::encoder_timestamps(device) {
        "GPU time between timestamps around the update"
    } else if cpu_adapter {
        "submit-to-idle wall time (a CPU adapter's timestamps miss its compute dispatches)"
    } else {
        "submit-to-idle wall time (the adapter writes no timestamps inside encoders)"
    };
    let mut out = format!(
        "adapter: {}\nupdate times: {clock}, medians\n\n| triangles | lights | method | texels per light | draws | update (median) | ratio to paraboloid | CPU encode (median) | encode per light |\n|---:|---:|---|---:|---:|---:|---:|---:|---:|\n",
        ctx.describe()
    );
    let m = args.tile;
    let file = match &args.gltf {
        Some(path) => {
            // Every method draws the same masks (glTF MASK materials).
            Some(dpsm_bench::scene::load(std::path::Path::new(path), &Default::default())?.0)
        }
        None => None,
    };
    // Scene sizes, then the file (usize::MAX stands for it).
    let sizes: Vec<usize> = args
        .triangles
        .iter()
        .copied()
        .chain(file.as_ref().map(|_| usize::MAX))
        .collect();
    let mut json: Vec<JsonRow> = Vec::new();
    // (scene, method, lights, milliseconds) for the chart.
    let mut chart_points: Vec<(String, String, usize, f64)> = Vec::new();
    for &triangles in &sizes {
        for &lights in &args.lights {
            let scene = match &file {
                Some(f) if triangles == usize::MAX => {
                    let mut scene = f.clone();
                    // Lights on a ring inside the model, ranges a third of its diagonal, so that
                    // each reaches part of it as in the built-in benchmark.
                    let mut placed = scene.auto_lights(lights).ok_or("the glTF scene is empty")?;
                    let range = scene.bounds().map_or(10.0, |b| b.diagonal() / 3.0);
                    for l in &mut placed {
                        l.range = range;
                    }
                    scene.lights = placed;
                    scene
                }
                _ => Scene::benchmark(triangles, lights),
            };
            let gpu_scene = GpuScene::upload_shadows(device, queue, &scene)?;
            let casters = casters_of(&gpu_scene, &scene);
            let chain_link = chain_link_mask(device, queue)?;
            let (shadows, _) = paraboloid_maps(device, queue, &scene.lights, m, Coverage::Auto)?;
            let (instanced, _) = paraboloid_maps(device, queue, &scene.lights, m, Coverage::Auto)?;
            let coverage = shadows.coverage();
            let mut entries = Vec::new();
            let mode = format!("{coverage:?}").to_lowercase();
            entries.push((
                format!("dual paraboloid ({mode})"),
                2 * (m as u64).pow(2),
                Method::Paraboloid(shadows),
                (format!("dp-{mode}"), "equal"),
            ));
            entries.push((
                format!("dual paraboloid, instanced ({mode})"),
                2 * (m as u64).pow(2),
                Method::Instanced(instanced),
                (format!("dp-{mode}-instanced"), "equal"),
            ));
            // The raster coverage mode beside the exact one, where the default is exact.
            if coverage == Coverage::Exact {
                let (raster, _) = paraboloid_maps(device, queue, &scene.lights, m, Coverage::Raster)?;
                let (raster_instanced, _) =
                    paraboloid_maps(device, queue, &scene.lights, m, Coverage::Raster)?;
                entries.push((
                    "dual paraboloid (raster)".to_string(),
                    2 * (m as u64).pow(2),
                    Method::Paraboloid(raster),
                    ("dp-raster".into(), "equal"),
                ));
                entries.push((
                    "dual paraboloid, instanced (raster)".to_string(),
                    2 * (m as u64).pow(2),
                    Method::Instanced(raster_instanced),
                    ("dp-raster-instanced".into(), "equal"),
                ));
                // The exact pass as it was before the setup's direct test and the split: every
                // triangle that holds a texel centre is a record (the same atlas).
                let records_only = ExactOptions {
                    direct_texels: 0,
                    split_texels: u32::MAX,
                    ..Default::default()
                };
                let (records, _) = paraboloid_maps_depth(
                    device,
                    queue,
                    &scene.lights,
                    m,
                    Coverage::Exact,
                    (AtlasDepth::Float32, records_only),
                )?;
                entries.push((
                    "dual paraboloid (exact, records only)".to_string(),
                    2 * (m as u64).pow(2),
                    Method::Paraboloid(records),
                    ("dp-exact-records".into(), "equal"),
                ));
                // The same casters alpha-masked: what the setup's mask test costs.
                let (masked_maps, _) = paraboloid_maps(device, queue, &scene.lights, m, Coverage::Exact)?;
                entries.push((
                    "dual paraboloid (exact, every caster masked)".to_string(),
                    2 * (m as u64).pow(2),
                    Method::Masked(masked_maps),
                    ("dp-exact-masked".into(), "equal"),
                ));
                // The GPU-driven update: the exact test in the vertex stage instead of a
                // compute setup (the same atlas).
                let (mut driven, _) = paraboloid_maps(device, queue, &scene.lights, m, Coverage::Exact)?;
                if driven.supports(UpdatePath::GpuDriven) {
                    entries.push((
                        "dual paraboloid, GPU-driven (exact)".to_string(),
                        2 * (m as u64).pow(2),
                        Method::GpuDriven(driven),
                        ("dp-exact-gpu-driven".into(), "equal"),
                    ));
                }
            }
            // The 16-bit atlas in each coverage mode the device has.
            let mut modes16 = vec![Coverage::Raster];
            if coverage == Coverage::Exact {
                modes16.insert(0, Coverage::Exact);
            }
            for c in modes16 {
                let (s16, _) = paraboloid_maps_depth(
                    device,
                    queue,
                    &scene.lights,
                    m,
                    c,
                    (AtlasDepth::Unorm16, exact_options()),
                )?;
                let mode = format!("{c:?}").to_lowercase();
                entries.push((
                    format!("dual paraboloid ({mode}, 16-bit atlas)"),
                    2 * (m as u64).pow(2),
                    Method::Paraboloid(s16),
                    (format!("dp-{mode}-16"), "equal"),
                ));
            }
            // The same lights as spots aimed straight down: the paraboloid spot's one zoomed
            // tile against a perspective spot map of the same side (equal memory).
            let spots: Vec<PointLight> = scene
                .lights
                .iter()
                .map(|l| PointLight {
                    cone: Some(SpotCone {
                        direction: Vec3::NEG_Y,
                        inner_angle: 0.8 * args.spot_angle.to_radians(),
                        outer_angle: args.spot_angle.to_radians(),
                    }),
                    ..*l
                })
                .collect();
            let (dp_spots, _) = paraboloid_maps(device, queue, &spots, m, Coverage::Auto)?;
            entries.push((
                format!("paraboloid spot {:.0}° ({mode})", args.spot_angle),
                (m as u64).pow(2),
                Method::Paraboloid(dp_spots),
                ("dp-spot".into(), "equal"),
            ));
            if coverage == Coverage::Exact {
                let (raster_spots, _) = paraboloid_maps(device, queue, &spots, m, Coverage::Raster)?;
                entries.push((
                    format!("paraboloid spot {:.0}° (raster)", args.spot_angle),
                    (m as u64).pow(2),
                    Method::Paraboloid(raster_spots),
                    ("dp-spot-raster".into(), "equal"),
                ));
            }
            let mut persp = SpotShadowMaps::new(device, queue, SpotMapConfig::new(m, lights as u32))?;
            for l in &spots {
                persp.add_light(l.shadow_light(m))?;
            }
            entries.push((
                format!("perspective spot {:.0}° N={m} (hardware depth)", args.spot_angle),
                (m as u64).pow(2),
                Method::Spot(persp),
                ("persp-spot".into(), "equal"),
            ));
            for (equal_memory, name) in [(true, "memory"), (false, "density")] {
                let n = matched_face_size(m, 1.0, equal_memory);
                // (what the faces store, how they are filled, label, --json method)
                let mut modes = vec![
                    (
                        ENGINE_CUBE,
                        CubePasses::SixPasses,
                        "engine: hardware depth",
                        "cube-hw",
                    ),
                    (
                        CubeDepth::Radial,
                        CubePasses::SixPasses,
                        "radial, six passes",
                        "cube-radial",
                    ),
                ];
                if equal_memory && CubeShadowMaps::multiview_supported(device) {
                    modes.push((
                        CubeDepth::Radial,
                        CubePasses::Multiview,
                        "radial, multiview",
                        "cube-multiview",
                    ));
                }
                for (depth, mode, how, method) in modes {
                    let mut cubes = CubeShadowMaps::new(
                        device,
                        queue,
                        CubeConfig {
                            depth,
                            ..CubeConfig::new(n, lights as u32)
                        },
                    )?;
                    for l in scene.lights.iter() {
                        cubes.add_light(ShadowLight::new(l.position, l.range, m))?;
                    }
                    entries.push((
                        format!("cube N={n} ({name}, {how})"),
                        6 * (n as u64).pow(2),
                        Method::Cube(cubes, mode),
                        (method.into(), if equal_memory { "equal" } else { "density" }),
                    ));
                }
            }
            if lights == 1 {
                // The limit: two plain depth passes (one per hemisphere's worth of texels) of
                // every caster, against the paraboloid update of one light with culling off.
                let plain = PlainDepth::new(device, m, &casters, scene.lights[0].position);
                let (unculled, _) = paraboloid_maps(device, queue, &scene.lights[..1], m, Coverage::Auto)?;
                let unculled_key = format!(
                    "dp-{}-unculled",
                    format!("{:?}", unculled.coverage()).to_lowercase()
                );
                entries.push((
                    "dual paraboloid, culling off".into(),
                    2 * (m as u64).pow(2),
                    Method::Unculled(unculled),
                    (unculled_key, "equal"),
                ));
                entries.push((
                    "plain perspective depth x2, down and up, culling off (the limit)".into(),
                    2 * (m as u64).pow(2),
                    Method::Plain(plain, 2),
                    ("plain".into(), "equal"),
                ));
                if coverage == Coverage::Exact {
                    let (raster_unculled, _) =
                        paraboloid_maps(device, queue, &scene.lights[..1], m, Coverage::Raster)?;
                    entries.push((
                        "dual paraboloid (raster), culling off".into(),
                        2 * (m as u64).pow(2),
                        Method::Unculled(raster_unculled),
                        ("dp-raster-unculled".into(), "equal"),
                    ));
                }
                // The plain passes see a third of the sphere (two 90° frusta); six of them at
                // equal memory see all of it, as the paraboloid does: the engine cube, unculled.
                let n = matched_face_size(m, 1.0, true);
                let mut hw = CubeShadowMaps::new(
                    device,
                    queue,
                    CubeConfig {
                        depth: ENGINE_CUBE,
                        ..CubeConfig::new(n, 1)
                    },
                )?;
                let l0 = &scene.lights[0];
                hw.add_light(ShadowLight::new(l0.position, l0.range, m))?;
                entries.push((
                    format!("plain perspective depth x6: engine cube N={n}, culling off (the whole sphere)"),
                    6 * (n as u64).pow(2),
                    Method::UnculledCube(hw),
                    ("cube-hw-unculled".into(), "equal"),
                ));
                for (stage, sorted) in [
                    (variants::Stage::Library, false),
                    (variants::Stage::Library, true),
                    (variants::Stage::Length, false),
                    (variants::Stage::EmptyFragment, false),
                    (variants::Stage::NoFragment, false),
                    (variants::Stage::NoFragment, true),
                ] {
                    let v = variants::RasterVariant::new(
                        device,
                        stage,
                        sorted,
                        &casters,
                        (l0.position, l0.range),
                        m,
                    )?;
                    let order = if sorted { ", front to back" } else { "" };
                    entries.push((
                        format!("variant: {}{order}", stage.describe()),
                        2 * (m as u64).pow(2),
                        Method::Variant(v),
                        (
                            format!("{}{}", stage.key(), if sorted { "-sorted" } else { "" }),
                            "equal",
                        ),
                    ));
                }
            }
            let mut entries: Vec<Entry> = entries
                .into_iter()
                .map(|(label, texels_per_light, method, key)| Entry {
                    label,
                    texels_per_light,
                    method,
                    key,
                    cpu: Vec::new(),
                    wall: Vec::new(),
                    gpu: Vec::new(),
                    draws: 0,
                    counts: None,
                    exact: None,
                })
                .collect();
            // The limit compares like with like: no bounds, so the paraboloid draws every caster
            // into both hemispheres too.
            let unculled: Vec<Caster> = casters
                .iter()
                .cloned()
                .map(|c| Caster { bounds: None, ..c })
                .collect();
            // The masked row's casters: every caster with the chain-link mask over its own UVs
            // (a caster that is masked already keeps its mask).
            let masked: Vec<Caster> = casters
                .iter()
                .cloned()
                .map(|c| Caster {
                    mask: c
                        .mask
                        .clone()
                        .or_else(|| Some(gpu_scene.mask_with(&chain_link, 0.5))),
                    ..c
                })
                .collect();
            for frame in 0..=args.frames {
                for e in &mut entries {
                    let (draws, sample) = timed(device, queue, timer.as_ref(), |encoder| {
                        update(&mut e.method, encoder, (&casters, &unculled, &masked), None)
                    })?;
                    e.draws = draws;
                    if frame > 0 {
                        e.cpu.push(sample.encode);
                        e.wall.push(sample.wall);
                        e.gpu.extend(sample.gpu);
                    }
                }
            }
            // One more update of each, untimed, to count its work.
            for e in &mut entries {
                e.counts = count_work(device, queue, &counters, |encoder| {
                    update(
                        &mut e.method,
                        encoder,
                        (&casters, &unculled, &masked),
                        Some(&counters),
                    )
                })?;
                if let Method::Paraboloid(s) | Method::Masked(s) = &e.method {
                    e.exact = s.read_exact_work()?;
                }
            }
            let base = entries[0].time();
            let label = match &args.gltf {
                Some(path) if triangles == usize::MAX => format!(
                    "{} ({})",
                    std::path::Path::new(path)
                        .file_stem()
                        .map_or("glTF".into(), |s| s.to_string_lossy()),
                    scene.triangle_count()
                ),
                _ => scene.triangle_count().to_string(),
            };
            for e in &entries {
                let wall = e.time();
                if !e.label.starts_with("plain")
                    && !e.label.starts_with("variant")
                    && !e.label.contains("culling off")
                    && !e.label.contains("16-bit")
                {
                    chart_points.push((label.clone(), e.label.clone(), lights, ms(wall)));
                }
                let _ = writeln_row(
                    &mut out,
                    &label,
                    lights,
                    e,
                    wall,
                    wall.as_secs_f64() / base.as_secs_f64(),
                );
                json.push(JsonRow {
                    triangles: scene.triangle_count(),
                    lights,
                    method: e.key.0.clone(),
                    memory: e.key.1,
                    update_ms: ms(wall),
                    wall_ms: Some(ms(median(e.wall.clone()))),
                    encode_ms: ms(median(e.cpu.clone())),
                    draws: e.draws,
                    counts: e.counts,
                    exact: e.exact,
                });
            }
            if lights == 1 {
                // The limit: the paraboloid with culling off against the plain passes, both
                // measured in the alternating loop above.
                let find = |prefix: &str| {
                    entries
                        .iter()
                        .find(|e| e.label.starts_with(prefix))
                        .map(Entry::time)
                };
                let (plain, sphere) = (
                    find("plain perspective depth x2"),
                    find("plain perspective depth x6"),
                );
                for (name, prefix) in [
                    ("paraboloid", "dual paraboloid, culling off"),
                    ("raster paraboloid", "dual paraboloid (raster), culling off"),
                    (
                        "variant, no fragment stage",
                        "variant: no fragment stage (vertex depth, early Z)",
                    ),
                ] {
                    let Some(dp) = find(prefix) else { continue };
                    for (over, base) in [("the plain passes x2", plain), ("the engine cube's six", sphere)] {
                        if let Some(base) = base {
                            out += &format!(
                                "| {label} | 1 | limit: {name}, culling off, over {over} | | | | {:.2} | | |\n",
                                dp.as_secs_f64() / base.as_secs_f64()
                            );
                        }
                    }
                }
            }
        }
    }
    write_chart(&chart_points, &args.chart)?;
    out += &format!("\nchart: {}\n", args.chart);
    out += &cached_update(device, queue, timer.as_ref(), args)?;
    if args.lighting.0 > 0 {
        out += &lighting_pass(device, queue, timer.as_ref(), args)?;
    }
    if args.rooms > 0 {
        out += &many_lights(device, queue, timer.as_ref(), args, &mut json)?;
    }
    out += &cost_fit(&json);
    if let Some(path) = &args.json {
        std::fs::write(path, json_array(&json)).map_err(|e| format!("writing {path}: {e}"))?;
        out += &format!("\n{} rows in {path}\n", json.len());
    }
    if ctx.adapter.get_info().name.contains("llvmpipe") {
        out += "\nOn lavapipe the multiview rows render different content from six passes (primitives split at \
                a face edge land in view 0; see `CubePasses::Multiview`), so their times are not comparable.\n";
    }
    Ok(out)
}

/// Paraboloid shadow maps for `lights` with `tile`² tiles, in the smallest square atlas that
/// holds them all at that size, and the lights' ids in order.
fn paraboloid_maps(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    lights: &[PointLight],
    tile: u32,
    coverage: Coverage,
) -> Result<(ShadowMaps, Vec<LightId>), Error> {
    paraboloid_maps_depth(
        device,
        queue,
        lights,
        tile,
        coverage,
        (AtlasDepth::Float32, exact_options()),
    )
}

/// The `--direct-texels`, `--split-texels` and `--record-slots` the run was given.
static EXACT: std::sync::OnceLock<ExactOptions> = std::sync::OnceLock::new();

/// `--two-sided`: every caster draws from both faces.
static TWO_SIDED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();

/// The casters of `scene`, each with the faces the scene gives it unless the run is
/// `--two-sided` ([`TWO_SIDED`]).
fn casters_of<'a>(gpu_scene: &'a GpuScene, scene: &Scene) -> Vec<Caster<'a>> {
    let mut casters = gpu_scene.casters(scene);
    if TWO_SIDED.get().copied().unwrap_or(false) {
        for c in &mut casters {
            c.faces = dpsm::Faces::Both;
        }
    }
    casters
}

/// The chain-link mask (`builtin:fence`'s, one diamond per UV unit) that the masked row puts
/// on every caster.
fn chain_link_mask(device: &wgpu::Device, queue: &wgpu::Queue) -> Result<MaterialTexture, Error> {
    let t = dpsm_bench::scene::chain_link_texture(64);
    Ok(MaterialTexture::new(device, queue, (t.width, t.height), &t.rgba)?)
}

/// The exact tuning of this run's exact rows ([`EXACT`], else the defaults).
fn exact_options() -> ExactOptions {
    EXACT.get().copied().unwrap_or_default()
}

/// [`paraboloid_maps`] with an atlas of `depth` and the exact pass tuned by `exact`.
fn paraboloid_maps_depth(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    lights: &[PointLight],
    tile: u32,
    coverage: Coverage,
    (depth, exact): (AtlasDepth, ExactOptions),
) -> Result<(ShadowMaps, Vec<LightId>), Error> {
    let per_side = ((2.0 * lights.len() as f64).sqrt().ceil() as u32)
        .next_power_of_two()
        .max(2);
    let mut shadows = ShadowMaps::new(
        device,
        queue,
        ShadowConfig {
            atlas_size: tile * per_side,
            max_lights: lights.len() as u32,
            full_policy: FullAtlasPolicy::Error,
            coverage,
            depth,
            exact,
            ..Default::default()
        },
    )?;
    let ids = lights
        .iter()
        .map(|l| shadows.add_light(l.shadow_light(tile)))
        .collect::<Result<_, _>>()?;
    Ok((shadows, ids))
}

/// One panel per scene, one line per method: update time against light count, log-log.
fn write_chart(
    points: &[(String, String, usize, f64)],
    path: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    let mut panels: Vec<chart::Panel> = Vec::new();
    for (scene, method, lights, t) in points {
        let title = format!("{scene} triangles");
        let panel = match panels.iter().position(|p| p.title == title) {
            Some(i) => &mut panels[i],
            None => {
                panels.push(chart::Panel {
                    title,
                    series: Vec::new(),
                });
                panels.last_mut().expect("just pushed")
            }
        };
        let series = match panel.series.iter().position(|s| s.label == *method) {
            Some(i) => &mut panel.series[i],
            None => {
                panel.series.push(chart::Series {
                    label: method.clone(),
                    points: Vec::new(),
                });
                panel.series.last_mut().expect("just pushed")
            }
        };
        series.points.push((*lights as f64, *t));
    }
    for p in &mut panels {
        for s in &mut p.series {
            s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
    }
    chart::render(
        &panels,
        "lights",
        "update time, ms (median, log scale) against lights (log scale)",
        440,
        360,
    )
    .save(path)
    .map_err(|e| format!("writing {path}: {e}"))?;
    Ok(())
}

/// A frame where one of `cached_lights` lights moved: `Redraw::All` (every light)
/// against `Redraw::Changed` (the moved light only), alternating.
fn cached_update(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    timer: Option<&GpuTimer>,
    args: &Args,
) -> Result<String, Box<dyn std::error::Error>> {
    let lights = args.cached_lights;
    let triangles = *args.triangles.iter().min().unwrap_or(&10_000);
    let scene = Scene::benchmark(triangles, lights);
    let gpu_scene = GpuScene::upload_shadows(device, queue, &scene)?;
    let casters = casters_of(&gpu_scene, &scene);
    let m = args.tile;
    let (mut shadows, ids) = paraboloid_maps(device, queue, &scene.lights, m, Coverage::Auto)?;
    let mut times: [Vec<(Duration, Duration)>; 2] = [Vec::new(), Vec::new()];
    let mut draws = [0u32; 2];
    for frame in 0..=args.frames {
        for (k, cached) in [false, true].into_iter().enumerate() {
            // One light moves a little each frame.
            let id = ids[frame % ids.len()];
            let mut light = *shadows.light(id).expect("registered");
            light.frame.position += Vec3::new(0.01, 0.0, 0.0);
            shadows.update_light(id, light)?;
            let (stats, sample) = timed(device, queue, timer, |encoder| {
                Ok(if cached {
                    shadows.update(
                        encoder,
                        &casters,
                        dpsm::UpdateOptions {
                            redraw: dpsm::Redraw::Changed,
                            ..Default::default()
                        },
                    )?
                } else {
                    shadows.update(encoder, &casters, dpsm::UpdateOptions::default())?
                })
            })?;
            draws[k] = stats.draws;
            if frame > 0 {
                times[k].push((sample.gpu.unwrap_or(sample.wall), sample.encode));
            }
        }
    }
    let row = |k: usize| {
        let wall = median(times[k].iter().map(|t| t.0).collect());
        let cpu = median(times[k].iter().map(|t| t.1).collect());
        (wall, cpu)
    };
    let (full, full_cpu) = row(0);
    let (cached, cached_cpu) = row(1);
    Ok(format!(
        "\nA frame where 1 of {lights} lights moved ({} triangles, {m}² tiles):\n\n\
         | update | draws | update (median) | CPU encode (median) |\n|---|---:|---:|---:|\n\
         | `Redraw::All` (every light) | {} | {:.2} ms | {:.3} ms |\n\
         | `Redraw::Changed` (the moved light) | {} | {:.2} ms | {:.3} ms |\n\n\
         cached / full: {:.3} in time, {:.3} in CPU encode\n",
        scene.triangle_count(),
        draws[0],
        ms(full),
        ms(full_cpu),
        draws[1],
        ms(cached),
        ms(cached_cpu),
        cached.as_secs_f64() / full.as_secs_f64(),
        cached_cpu.as_secs_f64() / full_cpu.as_secs_f64(),
    ))
}

/// The light radius of the lighting pass's soft-shadow rows, metres.
const SOFT_RADIUS: f32 = 0.1;

/// The lighting pass at `args.lighting` with 8 and 32 shadowed lights: the forward renderer
/// sampling the paraboloid atlas against the same renderer sampling cubes at equal memory,
/// the same PCF taps (16) and shadow test (the texel-ray test), the paraboloid with soft
/// shadows (the same 16 taps for the blocker search and the filter, [`SOFT_RADIUS`]) and the
/// paraboloid with 0.1's biased test, alternating frames.
fn lighting_pass(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    timer: Option<&GpuTimer>,
    args: &Args,
) -> Result<String, Box<dyn std::error::Error>> {
    use dpsm_bench::lighting::{ForwardRenderer, Shading, DEPTH_FORMAT};
    let (w, h) = args.lighting;
    let m = args.tile;
    let triangles = *args.triangles.iter().min().unwrap_or(&10_000);
    let mut out = format!(
        "\nLighting pass, {w}×{h}, 16 PCF taps per light, {m}² paraboloid tiles against cube faces at equal memory \
         (radial, and the engine cube's hardware depth):\n\n\
         | lights | paraboloid (median) | cube (median) | cube / paraboloid | engine cube (median) | engine cube / paraboloid | paraboloid soft, light radius {SOFT_RADIUS} m (median) | soft / PCF | paraboloid, 0.1's biased test (median) | texel ray / biased |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    );
    let size = wgpu::Extent3d {
        width: w,
        height: h,
        depth_or_array_layers: 1,
    };
    let target = |format, usage| {
        dpsm_bench::gpu::target_texture(
            device,
            "bench lighting target",
            (size.width, size.height),
            format,
            usage,
        )
    };
    let format = wgpu::TextureFormat::Rgba8UnormSrgb;
    let color = target(format, wgpu::TextureUsages::RENDER_ATTACHMENT).create_view(&Default::default());
    let depth = target(DEPTH_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT).create_view(&Default::default());
    for lights in [8usize, 32] {
        let mut scene = Scene::benchmark(triangles, lights);
        let gpu_scene = GpuScene::upload_shadows(device, queue, &scene)?;
        let casters = casters_of(&gpu_scene, &scene);
        let (mut shadows, ids) = paraboloid_maps(device, queue, &scene.lights, m, Coverage::Auto)?;
        let mut cubes = CubeShadowMaps::new(
            device,
            queue,
            CubeConfig::new(matched_face_size(m, 1.0, true), lights as u32),
        )?;
        let mut engine = CubeShadowMaps::new(
            device,
            queue,
            CubeConfig {
                depth: ENGINE_CUBE,
                ..CubeConfig::new(matched_face_size(m, 1.0, true), lights as u32)
            },
        )?;
        for (i, l) in scene.lights.iter_mut().enumerate() {
            l.shadow = Some(ids[i]);
            cubes.add_light(ShadowLight::new(l.position, l.range, m))?;
            engine.add_light(ShadowLight::new(l.position, l.range, m))?;
        }
        let mut encoder = device.create_command_encoder(&Default::default());
        shadows.update(&mut encoder, &casters, dpsm::UpdateOptions::default())?;
        cubes.update(
            &mut encoder,
            &casters,
            dpsm::CubeUpdateOptions {
                passes: CubePasses::SixPasses,
                ..Default::default()
            },
        )?;
        engine.update(
            &mut encoder,
            &casters,
            dpsm::CubeUpdateOptions {
                passes: CubePasses::SixPasses,
                ..Default::default()
            },
        )?;
        queue.submit([encoder.finish()]);
        // Paraboloid, radial cube, engine cube; the soft row (k = 2) is the paraboloid's.
        let mut renderers = [
            ForwardRenderer::new(device, queue, format, &shadows, lights as u32)?,
            ForwardRenderer::new(device, queue, format, &cubes, lights as u32)?,
            ForwardRenderer::new(device, queue, format, &engine, lights as u32)?,
        ];
        let gpu_scene = GpuScene::upload(device, Some(&renderers[0]), &scene)?;
        let draws = gpu_scene.draws(&scene);
        let mut times: [Vec<Duration>; 5] = Default::default();
        // Row 0 the default (the texel-ray test), 2 soft, 4 the biased test, on one atlas.
        let row_settings = |k: usize| dpsm::ShadowSettings {
            light_radius: if k == 2 { SOFT_RADIUS } else { 0.0 },
            test: if k == 4 {
                dpsm::ShadowTest::BIASED
            } else {
                dpsm::ShadowTest::TexelRay
            },
            ..Default::default()
        };
        for frame in 0..=args.frames {
            for (k, row) in times.iter_mut().enumerate() {
                // The soft and biased rows: the same renderer and atlas, the lights' settings
                // switched.
                if k % 2 == 0 {
                    for id in &ids {
                        let light = dpsm::ShadowLight {
                            settings: row_settings(k),
                            ..*shadows.light(*id).ok_or("light")?
                        };
                        shadows.update_light(*id, light)?;
                    }
                }
                let (renderer, source): (_, dpsm_bench::lighting::ShadowSource) = match k {
                    1 => (&mut renderers[1], (&cubes).into()),
                    3 => (&mut renderers[2], (&engine).into()),
                    _ => (&mut renderers[0], (&shadows).into()),
                };
                let ((), sample) = timed(device, queue, timer, |encoder| {
                    renderer.render(
                        encoder,
                        &color,
                        &depth,
                        wgpu::Color::BLACK,
                        &scene.camera,
                        w as f32 / h as f32,
                        &Shading::default(),
                        &scene.lights,
                        &draws,
                        source,
                        None,
                        None,
                    )?;
                    Ok(())
                })?;
                if frame > 0 {
                    row.push(sample.gpu.unwrap_or(sample.wall));
                }
            }
        }
        let [dp, cube, soft, hw, biased] = times.map(median);
        out += &format!(
            "| {lights} | {:.1} ms | {:.1} ms | {:.2} | {:.1} ms | {:.2} | {:.1} ms | {:.2} | {:.1} ms | {:.2} |\n",
            ms(dp),
            ms(cube),
            cube.as_secs_f64() / dp.as_secs_f64(),
            ms(hw),
            hw.as_secs_f64() / dp.as_secs_f64(),
            ms(soft),
            soft.as_secs_f64() / dp.as_secs_f64(),
            ms(biased),
            dp.as_secs_f64() / biased.as_secs_f64()
        );
    }
    Ok(out)
}

/// One timed update for `--json`.
struct JsonRow {
    triangles: usize,
    lights: usize,
    method: String,
    /// `equal` (memory) or `density`.
    memory: &'static str,
    update_ms: f64,
    /// Submit-to-idle wall time (median), where it was measured: on lavapipe the timestamps
    /// around an update can miss work the driver defers, the wall clock cannot.
    wall_ms: Option<f64>,
    encode_ms: f64,
    draws: u32,
    counts: Option<PipelineCounts>,
    exact: Option<ExactWork>,
}

/// What each counted unit of work costs on this device: the least-squares fit of the rows'
/// update times to `a·vs + b·fs + c·cs + d·clipper + e·draws`, each row weighted by its own
/// time (so that relative errors count alike), with each row's residual for the main methods.
/// Empty where the adapter counts no pipeline statistics.
fn cost_fit(rows: &[JsonRow]) -> String {
    let counted: Vec<(&JsonRow, [f64; 5])> = rows
        .iter()
        .filter_map(|r| {
            let c = r.counts?;
            Some((
                r,
                [
                    c.vertex_invocations as f64,
                    c.fragment_invocations as f64,
                    c.compute_invocations as f64,
                    c.clipper_primitives as f64,
                    r.draws as f64,
                ],
            ))
        })
        .collect();
    if counted.len() < 6 {
        return String::new();
    }
    // Normal equations of the weighted fit, solved by Gaussian elimination with pivoting.
    let mut m = [[0.0f64; 6]; 5];
    for (r, x) in &counted {
        let w = 1.0 / r.update_ms.max(1e-3).powi(2);
        for i in 0..5 {
            m[i][5] += w * x[i] * r.update_ms;
            for j in 0..5 {
                m[i][j] += w * x[i] * x[j];
            }
        }
    }
    for c in 0..5 {
        let p = (c..5)
            .max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs()))
            .unwrap_or(c);
        m.swap(c, p);
        if m[c][c].abs() < 1e-300 {
            return "\ncost fit: the counters do not separate on these rows\n".into();
        }
        let pivot = m[c];
        for (r, row) in m.iter_mut().enumerate() {
            if r != c {
                let f = row[c] / pivot[c];
                for (v, p) in row.iter_mut().zip(pivot).skip(c) {
                    *v -= f * p;
                }
            }
        }
    }
    let coef: Vec<f64> = (0..5).map(|i| m[i][5] / m[i][i]).collect();
    let mut out = format!(
        "\ncost fit over {} counted rows (update ms against counts): {:.1} ns per vertex invocation, {:.1} ns per fragment invocation, {:.1} ns per compute invocation, {:.1} ns per clipper primitive, {:.2} us per draw\n\n| triangles | lights | method | update | fit | counters' share (vs, fs, cs, clipper, draws) |\n|---:|---:|---|---:|---:|---|\n",
        counted.len(),
        coef[0] * 1e6,
        coef[1] * 1e6,
        coef[2] * 1e6,
        coef[3] * 1e6,
        coef[4] * 1e3
    );
    for (r, x) in &counted {
        if r.memory != "equal"
            || !["dp-exact", "dp-raster", "dp-exact-records", "cube-hw"].contains(&r.method.as_str())
        {
            continue;
        }
        let parts: Vec<f64> = (0..5).map(|i| coef[i] * x[i]).collect();
        let fit: f64 = parts.iter().sum();
        let shares: Vec<String> = parts
            .iter()
            .map(|p| format!("{:.0} %", 100.0 * p / fit.max(1e-9)))
            .collect();
        out += &format!(
            "| {} | {} | {} | {:.1} ms | {:.1} ms | {} |\n",
            r.triangles,
            r.lights,
            r.method,
            r.update_ms,
            fit,
            shares.join(", ")
        );
    }
    out
}

/// The rows as a JSON array, one object per line. The method names are ASCII identifiers of
/// ours (letters, digits and dashes), so they need no escaping.
fn json_array(rows: &[JsonRow]) -> String {
    let objects: Vec<String> = rows
        .iter()
        .map(|r| {
            debug_assert!(r.method.chars().all(|c| c.is_ascii_alphanumeric() || c == '-'));
            let or_null = |v: Option<u64>| v.map_or("null".to_string(), |v| v.to_string());
            let c = r.counts;
            let x = r.exact;
            format!(
                "  {{\"triangles\": {}, \"lights\": {}, \"method\": \"{}\", \"memory\": \"{}\", \"update_ms\": {:.4}, \"wall_ms\": {}, \"encode_ms\": {:.4}, \"draws\": {}, \"vs_invocations\": {}, \"fs_invocations\": {}, \"cs_invocations\": {}, \"clipper_primitives\": {}, \"pairs\": {}, \"records\": {}, \"bound_texels\": {}, \"direct_texels\": {}, \"hit_texels\": {}, \"overflowed\": {}}}",
                r.triangles,
                r.lights,
                r.method,
                r.memory,
                r.update_ms,
                r.wall_ms.map_or("null".to_string(), |w| format!("{w:.4}")),
                r.encode_ms,
                r.draws,
                or_null(c.map(|c| c.vertex_invocations)),
                or_null(c.map(|c| c.fragment_invocations)),
                or_null(c.map(|c| c.compute_invocations)),
                or_null(c.map(|c| c.clipper_primitives)),
                or_null(x.map(|x| x.pairs)),
                or_null(x.map(|x| x.records)),
                or_null(x.map(|x| x.bound_texels)),
                or_null(x.map(|x| x.direct_texels)),
                or_null(x.map(|x| x.direct_hits)),
                or_null(x.map(|x| x.overflowed)),
            )
        })
        .collect();
    format!("[\n{}\n]\n", objects.join(",\n"))
}

/// The many-lights scene ([`Scene::rooms`]): every update path of both coverage modes, the
/// full update, the cached update when one light moves, and the coverage tiers' first frame.
fn many_lights(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    timer: Option<&GpuTimer>,
    args: &Args,
    json: &mut Vec<JsonRow>,
) -> Result<String, Error> {
    let scene = Scene::rooms(args.rooms);
    let gpu_scene = GpuScene::upload_shadows(device, queue, &scene)?;
    let casters = casters_of(&gpu_scene, &scene);
    let lights = scene.lights.len();
    let m = args.tile;
    let mut out = format!(
        "\nMany lights: {} ({lights} lights, {} triangles in {} casters), {m}² tiles, median of {} frames:\n\n\
         | coverage | update | time (GPU or wall) | CPU encode | draws | dispatches | tiles drawn | culled |\n\
         |---|---|---:|---:|---:|---:|---:|---:|\n",
        scene.name,
        scene.triangle_count(),
        casters.len(),
        args.frames
    );
    for coverage in [Coverage::Exact, Coverage::Raster] {
        if coverage == Coverage::Exact && !dpsm::exact_supported(device) {
            continue;
        }
        let (mut shadows, ids) = paraboloid_maps(device, queue, &scene.lights, m, coverage)?;
        let mode = format!("{coverage:?}").to_lowercase();
        // Each row a cell of the update grid; the cached row moves one light a frame.
        let paths: [(&str, Redraw, UpdatePath, String); 4] = [
            (
                "full update",
                Redraw::All,
                UpdatePath::PerMap,
                format!("dp-{mode}"),
            ),
            (
                "`UpdatePath::Instanced`",
                Redraw::All,
                UpdatePath::Instanced,
                format!("dp-{mode}-instanced"),
            ),
            (
                "`UpdatePath::GpuDriven` (GPU culling)",
                Redraw::All,
                UpdatePath::GpuDriven,
                // The issue's name for the default (exact) mode's; the raster one is named so.
                if coverage == Coverage::Exact {
                    "dp-gpu-driven".into()
                } else {
                    "dp-raster-gpu-driven".into()
                },
            ),
            (
                "`Redraw::Changed`, one light moved",
                Redraw::Changed,
                UpdatePath::PerMap,
                format!("dp-{mode}-cached-one-moved"),
            ),
        ];
        for (name, redraw, path, key) in paths {
            let move_one = redraw == Redraw::Changed;
            let options = || UpdateOptions {
                redraw,
                path,
                ..Default::default()
            };
            let mut times = Vec::new();
            let mut encodes = Vec::new();
            let mut stats = dpsm::ShadowStats::default();
            for frame in 0..=args.frames {
                if move_one {
                    let id = ids[frame % ids.len()];
                    let mut l = *shadows.light(id).ok_or("light")?;
                    l.frame.position.y += if frame.is_multiple_of(2) { 0.05 } else { -0.05 };
                    shadows.update_light(id, l)?;
                }
                let (st, sample) = timed(device, queue, timer, |encoder| {
                    Ok(shadows.update(encoder, &casters, options())?)
                })?;
                if frame > 0 {
                    times.push(sample.gpu.unwrap_or(sample.wall));
                    encodes.push(sample.encode);
                    stats = st;
                }
            }
            // One more update, untimed, to count its work (not for the cached rows, whose
            // work depends on which light moved).
            let counters = WorkCounters::new(device, 4096);
            let (counts, exact) = if move_one {
                (None, None)
            } else {
                let counts = count_work(device, queue, &counters, |encoder| {
                    let counted = UpdateOptions {
                        counters: Some(&counters),
                        ..options()
                    };
                    Ok(shadows.update(encoder, &casters, counted)?.draws)
                })?;
                (counts, shadows.read_exact_work()?)
            };
            let (time, encode) = (median(times), median(encodes));
            out += &format!(
                "| {mode} | {name} | {:.1} ms | {:.2} ms | {} | {} | {} | {} |\n",
                ms(time),
                ms(encode),
                stats.draws,
                stats.dispatches,
                stats.hemispheres,
                stats.culled
            );
            json.push(JsonRow {
                triangles: scene.triangle_count(),
                lights,
                method: key,
                memory: "equal",
                update_ms: ms(time),
                wall_ms: None,
                encode_ms: ms(encode),
                draws: stats.draws,
                counts,
                exact,
            });
        }
        // The culling pass's own GPU time: the GPU-driven update of the same casters with
        // their ranges emptied (bounds kept), so that the pass tests and lists every pair as
        // before and the draws draw nothing; what it measures is the culling pass plus the
        // atlas clear (and empty draws).
        {
            let empty: Vec<Caster> = casters
                .iter()
                .map(|c| Caster {
                    range: c.range.start..c.range.start,
                    ..c.clone()
                })
                .collect();
            let mut times = Vec::new();
            for frame in 0..=args.frames {
                let (_, sample) = timed(device, queue, timer, |encoder| {
                    Ok(shadows.update(
                        encoder,
                        &empty,
                        dpsm::UpdateOptions {
                            path: dpsm::UpdatePath::GpuDriven,
                            ..Default::default()
                        },
                    )?)
                })?;
                if frame > 0 {
                    times.push(sample.gpu.unwrap_or(sample.wall));
                }
            }
            out += &format!(
                "| {mode} | `UpdatePath::GpuDriven`, culling only ({} pairs; with the atlas clear) | {:.1} ms | | | | | |\n",
                casters.len() * 2 * lights,
                ms(median(times))
            );
        }
        // The GPU-driven update's CPU encode with 8 of the lights against all of them: it
        // should not grow with the lights. Recorded ENCODE_RUNS times each, alternating,
        // without submitting: the GPU's work is not what this row measures, and sub-millisecond
        // medians need more samples than the frames above.
        {
            const ENCODE_RUNS: usize = 21;
            let few: Vec<PointLight> = scene.lights.iter().take(8).cloned().collect();
            let (mut eight, _) = paraboloid_maps(device, queue, &few, m, coverage)?;
            let mut encodes = [Vec::new(), Vec::new()];
            for run in 0..=ENCODE_RUNS {
                for (k, maps) in [&mut eight, &mut shadows].into_iter().enumerate() {
                    let mut encoder = device.create_command_encoder(&Default::default());
                    let t = Instant::now();
                    maps.update(
                        &mut encoder,
                        &casters,
                        dpsm::UpdateOptions {
                            path: dpsm::UpdatePath::GpuDriven,
                            ..Default::default()
                        },
                    )?;
                    let encode = t.elapsed();
                    // Dropped unsubmitted; the first run of each warms its buffers up.
                    drop(encoder);
                    if run > 0 {
                        encodes[k].push(encode);
                    }
                }
            }
            // A submitted update last, so that the atlas holds what the lights' state says
            // (the dropped encoders marked them drawn).
            let mut encoder = device.create_command_encoder(&Default::default());
            shadows.update(
                &mut encoder,
                &casters,
                dpsm::UpdateOptions {
                    path: dpsm::UpdatePath::GpuDriven,
                    ..Default::default()
                },
            )?;
            queue.submit([encoder.finish()]);
            let (e8, e_all) = (median(encodes[0].clone()), median(encodes[1].clone()));
            out += &format!(
                "| {} | `UpdatePath::GpuDriven` CPU encode, 8 lights against {lights} | {:.2} ms against {:.2} ms ({:.2}×) | | | | | |\n",
                format!("{coverage:?}").to_lowercase(),
                ms(e8),
                ms(e_all),
                e_all.as_secs_f64() / e8.as_secs_f64()
            );
        }
        // Coverage tiers from the scene's camera: sizes follow the screen, within the atlas.
        let mut tiers = dpsm::tiers::CoverageTiers::new(dpsm::tiers::TierPolicy {
            tiers: vec![m, m / 2, m / 4],
            budget: (2 * m as u64 * m as u64) * lights as u64,
            ..Default::default()
        })?;
        let aspect = 16.0 / 9.0;
        let view = dpsm::tiers::View {
            view_proj: scene.camera.view_proj(aspect),
            eye: scene.camera.eye,
            fov_y: scene.camera.fov_y,
            height: 1080.0,
        };
        let report = tiers.update(&mut shadows, &view)?;
        let (st, sample) = timed(device, queue, timer, |encoder| {
            Ok(shadows.update(
                encoder,
                &casters,
                dpsm::UpdateOptions {
                    redraw: dpsm::Redraw::Changed,
                    ..Default::default()
                },
            )?)
        })?;
        out += &format!(
            "| {} | coverage tiers' first frame ({} in view, {} resized, {:.1} M texels) | {:.1} ms | {:.2} ms | {} | {} | {} | {} |\n",
            format!("{coverage:?}").to_lowercase(),
            report.in_view,
            report.resized.len(),
            report.texels as f64 / 1e6,
            ms(sample.gpu.unwrap_or(sample.wall)),
            ms(sample.encode),
            st.draws,
            st.dispatches,
            st.hemispheres,
            st.culled
        );
    }
    Ok(out)
}

fn writeln_row(
    out: &mut String,
    triangles: &str,
    lights: usize,
    e: &Entry,
    wall: Duration,
    ratio: f64,
) -> std::fmt::Result {
    use std::fmt::Write;
    writeln!(
        out,
        "| {triangles} | {lights} | {} | {} | {} | {:.2} ms | {ratio:.2} | {:.3} ms | {:.4} ms |",
        e.label,
        e.texels_per_light,
        e.draws,
        ms(wall),
        ms(median(e.cpu.clone())),
        ms(median(e.cpu.clone())) / lights as f64
    )
}

fn main() -> ExitCode {
    cli::main(USAGE, parse, |a| run(&a))
}
