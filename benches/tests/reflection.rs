//! Reflection probes: lookups of a known environment, the seam, the prefilter against a CPU
//! convolution, energy, a mirror sphere in a box room of coloured walls, and the API.
//!
//! The environments are written into the probes through their own render path, as an engine's
//! shader would: a sphere of geometry around the probe drawn with `dpsm_probe_vertex` and
//! `dpsm_probe_depth`, whose fragments output a known function of their texel's direction.

mod common;

use common::{dispatch, gpu, Rng};
use dpsm::projection;
use dpsm::reflection::{
    self, ggx_d, level_roughness, lobe_cap_cos, ParallaxBox, ProbeKind, ProbeSettings, ProbeUpdate,
    ReflectionError, ReflectionProbe,
};
use dpsm::{CubeProbe, EnvironmentProbe, LightFrame, ShadowConfig, ShadowMaps};
use dpsm_bench::gpu::GpuContext;
use dpsm_bench::lighting::{Camera, ForwardRenderer, MeshDraw, Shading};
use dpsm_bench::scene::{GpuScene, Mesh, Object, Scene};
use glam::{Mat4, Vec3};
use wgpu::util::DeviceExt;

const PROBE: Vec3 = Vec3::new(0.3, 1.2, -0.4);
/// Paraboloid tile side of the tests; the cube face at equal memory is 74.
const SIZE: u32 = 128;

/// The test environments, in WGSL (`env(d)`, d a unit world direction) and in Rust.
#[derive(Clone, Copy, Debug)]
enum Env {
    /// A smooth function plus a bright 20° disc whose edge crosses the seam.
    SmoothAndDisc,
    /// A dim constant and one small, very bright spot.
    Spot,
    /// 2 below a horizontal edge 3 level-0 texels under the seam (world y = 0 is the seam of
    /// the default frame), 0.5 above: a sharp feature parallel to the seam, right beside it.
    SeamEdge,
}

/// The world y of [`Env::SeamEdge`]'s edge: 3 rim texels (2s/M rad each) below the seam.
fn seam_edge_y() -> f32 {
    -(3.0 * 2.0 * 1.02 / SIZE as f32).sin()
}

const DISC_CENTER: Vec3 = Vec3::new(0.8, 0.12, 0.5);
const DISC_RADIUS: f32 = 0.35;
const SPOT_CENTER: Vec3 = Vec3::new(-0.3, 0.5, 0.8);
const SPOT_RADIUS: f32 = 0.087; // 5°
const SPOT_RADIANCE: f32 = 50.0;
const SPOT_BACKGROUND: f32 = 0.2;

impl Env {
    fn wgsl(self) -> String {
        match self {
            Env::SmoothAndDisc => format!(
                "fn env(d: vec3<f32>) -> vec3<f32> {{
                    let base = vec3<f32>(0.55 + 0.35 * d.x, 0.5 + 0.3 * d.y * d.z + 0.2 * d.z,
                        0.45 + 0.25 * d.x * d.y - 0.2 * d.y);
                    let c = normalize(vec3<f32>({:?}, {:?}, {:?}));
                    return base + vec3<f32>(select(0.0, 1.5, dot(d, c) > cos({:?})));
                }}",
                DISC_CENTER.x, DISC_CENTER.y, DISC_CENTER.z, DISC_RADIUS
            ),
            Env::SeamEdge => format!(
                "fn env(d: vec3<f32>) -> vec3<f32> {{ return vec3<f32>(select(0.5, 2.0, d.y < {:?})); }}",
                seam_edge_y()
            ),
            Env::Spot => format!(
                "fn env(d: vec3<f32>) -> vec3<f32> {{
                    let c = normalize(vec3<f32>({:?}, {:?}, {:?}));
                    return vec3<f32>({:?} + select(0.0, {:?}, dot(d, c) > cos({:?})));
                }}",
                SPOT_CENTER.x, SPOT_CENTER.y, SPOT_CENTER.z, SPOT_BACKGROUND, SPOT_RADIANCE, SPOT_RADIUS
            ),
        }
    }

    fn eval(self, d: Vec3) -> Vec3 {
        match self {
            Env::SmoothAndDisc => {
                let smooth = Vec3::new(
                    0.55 + 0.35 * d.x,
                    0.5 + 0.3 * d.y * d.z + 0.2 * d.z,
                    0.45 + 0.25 * d.x * d.y - 0.2 * d.y,
                );
                let disc = if d.dot(DISC_CENTER.normalize()) > DISC_RADIUS.cos() {
                    1.5
                } else {
                    0.0
                };
                smooth + Vec3::splat(disc)
            }
            Env::SeamEdge => Vec3::splat(if d.y < seam_edge_y() { 2.0 } else { 0.5 }),
            Env::Spot => {
                let spot = d.dot(SPOT_CENTER.normalize()) > SPOT_RADIUS.cos();
                Vec3::splat(SPOT_BACKGROUND + if spot { SPOT_RADIANCE } else { 0.0 })
            }
        }
    }
}

const ENV_PASS: &str = r#"
@group(0) @binding(0) var<uniform> view: DpsmProbeView;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @builtin(clip_distances) clip_distances: array<f32, 1>,
}

@vertex
fn vs(@location(0) position: vec3<f32>) -> VsOut {
    let v = dpsm_probe_vertex(view, position);
    var out: VsOut;
    out.clip = v.clip;
    out.world = position;
    out.clip_distances[0] = v.clip_distance;
    return out;
}

// The world direction through this fragment's texel centre.
fn texel_direction(frag_xy: vec2<f32>) -> vec3<f32> {
    let uv = frag_xy / view.size;
    if view.kind == DPSM_PROBE_CUBE {
        return dpsm_cube_face_direction(view.target_index, 2.0 * uv - vec2<f32>(1.0));
    }
    let h = dpsm_unproject(dpsm_tile_uv_to_q(uv, view.guard_scale), DPSM_FRONT);
    return dpsm_rotate(view.orientation, dpsm_to_hemisphere(h, view.target_index));
}

struct FsOut {
    @location(0) color: vec4<f32>,
    @builtin(frag_depth) depth: f32,
}

@fragment
fn fs(@builtin(position) frag: vec4<f32>, @location(0) world: vec3<f32>) -> FsOut {
    var out: FsOut;
    out.color = vec4<f32>(env(texel_direction(frag.xy)), 1.0);
    out.depth = dpsm_probe_depth(view, world, frag.xy);
    return out;
}
"#;

/// Renders `env` into every target of `probe` through `dpsm_probe_vertex`, then prefilters.
fn write_env(ctx: &GpuContext, probe: &mut dyn ReflectionProbe, env: Env) {
    let device = &ctx.device;
    let source = dpsm::wgsl::Composer::new()
        .import("dpsm::probe_view")
        .compose(&format!("enable clip_distances;\n{}\n{ENV_PASS}", env.wgsl()))
        .expect("the pass composes");
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("test environment"),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: None,
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    });
    let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("test environment"),
        layout: Some(&device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        })),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: 12,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &wgpu::vertex_attr_array![0 => Float32x3],
            })],
        },
        primitive: Default::default(),
        depth_stencil: Some(wgpu::DepthStencilState {
            format: reflection::DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs"),
            compilation_options: Default::default(),
            targets: &[Some(reflection::COLOR_FORMAT.into())],
        }),
        multiview_mask: None,
        cache: None,
    });
    // A sphere of 5 m around the probe, 3.75° per segment.
    let mesh = Mesh::sphere(5.0, 96, 48);
    let positions: Vec<[f32; 3]> = mesh
        .vertices
        .iter()
        .map(|v| (Vec3::from(v.position) + probe.position()).to_array())
        .collect();
    let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(&positions),
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::STORAGE,
    });
    let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(&mesh.indices),
        usage: wgpu::BufferUsages::INDEX | wgpu::BufferUsages::STORAGE,
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    let groups: Vec<wgpu::BindGroup> = (0..probe.targets())
        .map(|t| {
            let buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents: bytemuck::bytes_of(&probe.view(t).unwrap()),
                usage: wgpu::BufferUsages::UNIFORM,
            });
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout: &layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: buffer.as_entire_binding(),
                }],
            })
        })
        .collect();
    for (t, group) in groups.iter().enumerate() {
        let mut pass = probe
            .begin_pass(&mut encoder, t as u32, wgpu::Color::BLACK, None)
            .unwrap();
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, group, &[]);
        pass.set_vertex_buffer(0, vertices.slice(..));
        pass.set_index_buffer(indices.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..mesh.indices.len() as u32, 0, 0..1);
    }
    probe.finish_update(&mut encoder, None);
    ctx.queue.submit([encoder.finish()]);
}

const LOOKUP: &str = r#"
@group(0) @binding(0) var<storage, read> queries: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> results: array<vec4<f32>>;

// queries: xyz a world direction, w a roughness; looked up from the probe's own position.
@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x + gid.y * 65535u * 64u;
    if i >= arrayLength(&queries) {
        return;
    }
    let q = queries[i];
    results[i] = vec4<f32>(dpsm_probe_radiance(dpsm_probe.position, q.xyz, q.w), 1.0);
}
"#;

/// The probe's `dpsm_probe_radiance` for each (direction, roughness), from the probe's centre.
fn lookup(ctx: &GpuContext, probe: &dyn ReflectionProbe, queries: &[(Vec3, f32)]) -> Vec<Vec3> {
    let kind = probe.kind();
    let layout = ctx
        .device
        .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: None,
            entries: &reflection::sampling_layout_entries(kind, 0, wgpu::ShaderStages::COMPUTE),
        });
    let group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &layout,
        entries: &probe.sampling_entries(0),
    });
    let at = dpsm::wgsl::Bindings::new(1, 0);
    let composer = match kind {
        ProbeKind::Paraboloid => dpsm::wgsl::Composer::new().paraboloid_probe(at),
        ProbeKind::Cube => dpsm::wgsl::Composer::new().cube_probe(at),
    };
    let source = composer.compose(LOOKUP).expect("the lookup composes");
    let input: Vec<[f32; 4]> = queries.iter().map(|(d, r)| [d.x, d.y, d.z, *r]).collect();
    let bytes = dispatch(
        ctx,
        &source,
        "main",
        &[bytemuck::cast_slice(&input)],
        (queries.len() * 16) as u64,
        queries.len() as u32,
        Some((&layout, &group)),
    );
    bytemuck::pod_collect_to_vec::<u8, [f32; 4]>(&bytes)
        .into_iter()
        .map(|v| Vec3::new(v[0], v[1], v[2]))
        .collect()
}

fn probes(ctx: &GpuContext) -> (EnvironmentProbe, CubeProbe) {
    let settings = ProbeSettings {
        size: SIZE,
        ..Default::default()
    };
    let cube_settings = settings.equal_memory_cube();
    assert_eq!(cube_settings.size, 74, "N = M / sqrt(3)");
    assert_eq!(cube_settings.level_count(), settings.level_count());
    let paraboloid =
        EnvironmentProbe::new(&ctx.device, &ctx.queue, LightFrame::new(PROBE), settings).unwrap();
    let cube = CubeProbe::new(&ctx.device, &ctx.queue, PROBE, cube_settings).unwrap();
    (paraboloid, cube)
}

/// `n` directions spread evenly over the sphere (a Fibonacci lattice).
fn fibonacci(n: usize) -> Vec<Vec3> {
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let a = golden * i as f32;
            Vec3::new(r * a.cos(), r * a.sin(), z)
        })
        .collect()
}

fn percentile(mut v: Vec<f32>, p: f64) -> f32 {
    v.sort_by(f32::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

#[test]
fn mirror_lookups_match_the_environment_and_show_no_seam() {
    let ctx = gpu();
    let (mut paraboloid, mut cube) = probes(&ctx);
    write_env(&ctx, &mut paraboloid, Env::SmoothAndDisc);
    write_env(&ctx, &mut cube, Env::SmoothAndDisc);
    let env = Env::SmoothAndDisc;
    let dirs = fibonacci(100_000);
    let disc = DISC_CENTER.normalize();
    // Away from the disc's edge by 3 level-0 texels of the coarsest parameterization
    // (a paraboloid pole texel spans 4s/M rad, a cube face centre texel 2/N).
    let edge_margin = 3.0 * (4.0 * 1.02 / SIZE as f32).max(2.0 / 74.0);
    let queries: Vec<(Vec3, f32)> = dirs.iter().map(|d| (*d, 0.0)).collect();
    for (name, probe) in [
        ("paraboloid", &paraboloid as &dyn ReflectionProbe),
        ("cube", &cube),
    ] {
        let got = lookup(&ctx, probe, &queries);
        let mut smooth_err = Vec::new();
        let mut all_err = Vec::new();
        for (d, g) in dirs.iter().zip(&got) {
            let e = (*g - env.eval(*d)).abs().max_element();
            all_err.push(e);
            if (d.dot(disc).clamp(-1.0, 1.0).acos() - DISC_RADIUS).abs() > edge_margin {
                smooth_err.push(e);
            }
        }
        let mean = smooth_err.iter().sum::<f32>() / smooth_err.len() as f32;
        let p99 = percentile(smooth_err.clone(), 0.99);
        let max = percentile(smooth_err.clone(), 1.0);
        let all_mean = all_err.iter().sum::<f32>() / all_err.len() as f32;
        println!(
            "{name}: away from the disc edge mean {mean:.5} p99 {p99:.5} max {max:.5}; with the edge mean {all_mean:.5}"
        );
        // Bilinear interpolation of this smooth function over a texel of at most 0.032 rad is
        // exact to ~1e-3; half-float storage adds ~5e-4.
        assert!(p99 < 0.005, "{name}: lookup p99 error {p99}");
        assert!(max < 0.02, "{name}: lookup max error {max}");
    }

    // The seam (the probe frame's z = 0 plane): pairs of directions 2e-4 rad apart across it
    // differ no more than pairs the same distance apart in the interior.
    let frame = *paraboloid.frame();
    let mut rng = Rng(7);
    let mut pairs = Vec::new();
    let mut interior = Vec::new();
    for _ in 0..20_000 {
        let a = rng.f32() * std::f32::consts::TAU;
        let (x, y) = (a.cos(), a.sin());
        let across = [Vec3::new(x, y, 1e-4), Vec3::new(x, y, -1e-4)];
        let z = 0.2 + 0.6 * rng.f32();
        let inside = [Vec3::new(x, y, z), Vec3::new(x, y, z + 2e-4)];
        for v in across {
            pairs.push((frame.to_world(v.normalize()), 0.0));
        }
        for v in inside {
            interior.push((frame.to_world(v.normalize()), 0.0));
        }
    }
    let jump = |q: &[(Vec3, f32)]| -> Vec<f32> {
        lookup(&ctx, &paraboloid, q)
            .chunks_exact(2)
            .zip(q.chunks_exact(2))
            .filter(|(_, d)| (d[0].0.dot(disc).acos() - DISC_RADIUS).abs() > edge_margin)
            .map(|(v, _)| (v[0] - v[1]).abs().max_element())
            .collect()
    };
    let seam = jump(&pairs);
    let inner = jump(&interior);
    let (seam_max, inner_max) = (percentile(seam, 1.0), percentile(inner, 1.0));
    println!("paraboloid step across the seam: max {seam_max:.5}, interior: max {inner_max:.5}");
    // A visible seam would be a step of the size of the function's change over a texel or
    // more (~0.005 here). The steps across it may exceed those within a hemisphere only by
    // half-float rounding: 2^-9 for values under 4.
    assert!(
        seam_max <= inner_max + 0.00196,
        "step across the seam {seam_max}, interior {inner_max}"
    );
}

#[test]
fn an_edge_along_the_seam_stays_sharp() {
    let ctx = gpu();
    let (mut paraboloid, mut cube) = probes(&ctx);
    write_env(&ctx, &mut paraboloid, Env::SeamEdge);
    write_env(&ctx, &mut cube, Env::SeamEdge);
    // Directions between 1.5 texels above the edge and 6 texels past the seam: the thin strip
    // of 0.5 in front of the seam, and the back hemisphere beside it.
    let texel = 2.0 * 1.02 / SIZE as f32;
    let (lo, hi) = (seam_edge_y() + (1.5 * texel).sin(), (6.0 * texel).sin());
    let dirs: Vec<Vec3> = fibonacci(400_000)
        .into_iter()
        .filter(|d| d.y > lo && d.y < hi)
        .collect();
    assert!(dirs.len() > 1000, "{} directions", dirs.len());
    let queries: Vec<(Vec3, f32)> = dirs.iter().map(|d| (*d, 0.0)).collect();
    for (name, probe) in [
        ("paraboloid", &paraboloid as &dyn ReflectionProbe),
        ("cube", &cube),
    ] {
        let worst = lookup(&ctx, probe, &queries)
            .iter()
            .map(|v| (v.x - 0.5).abs())
            .fold(0.0f32, f32::max);
        println!("{name}: beside the seam edge, worst error {worst:.4} (the step is 1.5)");
        // The texels there are drawn (or, past the rim, the other hemisphere's drawn ones):
        // nothing of the 2 beyond the edge may bleed in.
        assert!(
            worst < 0.01,
            "{name}: {worst} of the edge bled across the seam band"
        );
    }
}

/// The GGX convolution of `env` at `n` for lobe `alpha`, over the same cap as the prefilter,
/// by quadrature over `points` (uniform over the sphere, so equal solid angle each).
fn reference_convolution(env: Env, points: &[Vec3], n: Vec3, alpha: f32) -> Vec3 {
    let cos_max = lobe_cap_cos(alpha);
    let mut sum = Vec3::ZERO;
    let mut weight = 0.0;
    for l in points {
        let nl = n.dot(*l);
        if nl < cos_max || nl <= 0.0 {
            continue;
        }
        let h = (n + *l).normalize();
        let k = ggx_d(n.dot(h), alpha) * nl;
        sum += env.eval(*l) * k;
        weight += k;
    }
    sum / weight
}

#[test]
fn prefiltered_levels_match_a_cpu_convolution() {
    let ctx = gpu();
    let (mut paraboloid, mut cube) = probes(&ctx);
    write_env(&ctx, &mut paraboloid, Env::SmoothAndDisc);
    write_env(&ctx, &mut cube, Env::SmoothAndDisc);
    let levels = paraboloid.levels();
    assert_eq!(levels, 5, "128 down to 8");
    let points = fibonacci(300_000);
    let mut rng = Rng(11);
    let dirs: Vec<Vec3> = (0..300).map(|_| rng.unit()).collect();
    for level in 1..levels {
        let roughness = level_roughness(level, levels);
        assert_eq!(
            reflection::roughness_to_lod(roughness, levels),
            level as f32,
            "a level's roughness reads that level"
        );
        let alpha = roughness * roughness;
        let want: Vec<Vec3> = dirs
            .iter()
            .map(|d| reference_convolution(Env::SmoothAndDisc, &points, *d, alpha))
            .collect();
        let queries: Vec<(Vec3, f32)> = dirs.iter().map(|d| (*d, roughness)).collect();
        for (name, probe) in [
            ("paraboloid", &paraboloid as &dyn ReflectionProbe),
            ("cube", &cube),
        ] {
            let got = lookup(&ctx, probe, &queries);
            let err: Vec<f32> = got
                .iter()
                .zip(&want)
                .map(|(g, w)| (*g - *w).abs().max_element())
                .collect();
            let mean = err.iter().sum::<f32>() / err.len() as f32;
            let max = percentile(err, 1.0);
            println!("level {level} (roughness {roughness:.2}) {name}: mean {mean:.4} max {max:.4}");
            // The worst errors sit on the disc's blurred edge (a 1.5 step) and in the top
            // levels' coarse texels (0.51 rad at the paraboloid pole of the 8² level).
            // Measured: mean up to 0.0076, max up to 0.023 (both kinds).
            assert!(mean < 0.015, "level {level} {name}: mean error {mean}");
            assert!(max < 0.05, "level {level} {name}: max error {max}");
        }
    }
}

/// Solid-angle weighted mean radiance of level `level`: paraboloid texels weighted by
/// [`projection::texel_solid_angle`] (those of each tile's own, centre inside the disk),
/// cube texels by the face's solid-angle density.
/// The solid-angle weighted mean luminance of level `level`. The paraboloid's texels are read
/// back; the cube's are sampled at their centre directions with the roughness of that level
/// (a texel centre reads its own texel exactly), because wgpu's GL backend cannot copy out of
/// a GL cube map (six square layers), and one path serves every backend.
fn mean_radiance(ctx: &GpuContext, probe: &dyn ReflectionProbe, level: u32) -> f64 {
    let side = (probe.settings().size >> level).max(1);
    let s = projection::guard_scale(probe.settings().guard);
    let texels: Vec<[f32; 4]> = match probe.kind() {
        ProbeKind::Paraboloid => {
            dpsm_bench::gpu::read_rgba16f(&ctx.device, &ctx.queue, probe.texture(), level).unwrap()
        }
        ProbeKind::Cube => {
            let roughness = level as f32 / (probe.levels() - 1).max(1) as f32;
            let queries: Vec<(Vec3, f32)> = (0..6 * side * side)
                .map(|i| {
                    let (face, x, y) = (
                        i / (side * side),
                        (i % (side * side)) % side,
                        (i % (side * side)) / side,
                    );
                    (cube_st_direction(face as usize, x, y, side), roughness)
                })
                .collect();
            lookup(ctx, probe, &queries)
                .iter()
                .map(|v| [v.x, v.y, v.z, 1.0])
                .collect()
        }
    };
    let (mut sum, mut weight) = (0.0f64, 0.0f64);
    for (i, t) in texels.iter().enumerate() {
        let (x, y) = (
            (i as u32 % (side * side)) % side,
            (i as u32 % (side * side)) / side,
        );
        let w = match probe.kind() {
            ProbeKind::Paraboloid => {
                if projection::texel_center_q(x, y, side, s).length() > 1.0 {
                    continue;
                }
                projection::texel_solid_angle(x, y, side, s) as f64
            }
            ProbeKind::Cube => {
                let st = cube_st(x, y, side);
                (dpsm::low_level::cube::cube_solid_angle_density(st) * (2.0 / side as f32).powi(2)) as f64
            }
        };
        let luminance = (t[0] + t[1] + t[2]) as f64 / 3.0;
        sum += luminance * w;
        weight += w;
    }
    sum / weight
}

/// Face coordinates of texel (x, y)'s centre on a face of `side` texels.
fn cube_st(x: u32, y: u32, side: u32) -> glam::Vec2 {
    glam::Vec2::new(
        2.0 * (x as f32 + 0.5) / side as f32 - 1.0,
        2.0 * (y as f32 + 0.5) / side as f32 - 1.0,
    )
}

/// The direction through the centre of texel (x, y) of cube face `face`.
fn cube_st_direction(face: usize, x: u32, y: u32, side: u32) -> Vec3 {
    dpsm::low_level::cube::cube_face_direction(face, cube_st(x, y, side))
}

#[test]
fn highest_roughness_is_nearly_constant_and_keeps_the_energy() {
    let ctx = gpu();
    let (mut paraboloid, mut cube) = probes(&ctx);
    write_env(&ctx, &mut paraboloid, Env::Spot);
    write_env(&ctx, &mut cube, Env::Spot);
    let levels = paraboloid.levels();
    let spot = SPOT_CENTER.normalize();
    // Roughness 1 is alpha 1: D = 1/pi, the lobe is (N.L)/pi over the hemisphere, whose
    // integral is 1. The spot (solid angle 2 pi (1 - cos r)) adds S * omega * max(N.s, 0) / pi.
    let omega = std::f32::consts::TAU * (1.0 - SPOT_RADIUS.cos());
    let expect =
        |n: Vec3| SPOT_BACKGROUND + SPOT_RADIANCE * omega * n.dot(spot).max(0.0) / std::f32::consts::PI;
    // The mean over the sphere of the input.
    let input_mean = SPOT_BACKGROUND as f64 + (SPOT_RADIANCE * omega) as f64 / (4.0 * std::f64::consts::PI);
    let dirs = fibonacci(20_000);
    let queries: Vec<(Vec3, f32)> = dirs.iter().map(|d| (*d, 1.0)).collect();
    for (name, probe) in [
        ("paraboloid", &paraboloid as &dyn ReflectionProbe),
        ("cube", &cube),
    ] {
        let got = lookup(&ctx, probe, &queries);
        let (lo, hi) = got
            .iter()
            .fold((f32::MAX, 0.0f32), |(lo, hi), v| (lo.min(v.x), hi.max(v.x)));
        let worst = got
            .iter()
            .zip(&dirs)
            .map(|(g, d)| (g.x - expect(*d)).abs())
            .fold(0.0f32, f32::max);
        println!(
            "{name}: roughness 1 ranges {lo:.3}..{hi:.3} (input 0.2..50.2), worst error against the analytic lobe {worst:.4}"
        );
        // The input spans 0.2..50.2; the top level only the cosine lobe's 0.2..0.58: the spot
        // is spread over the hemisphere around it, not kept.
        let peak = expect(spot);
        assert!(
            (hi - peak).abs() < 0.02 && (lo - SPOT_BACKGROUND).abs() < 0.01,
            "{name}: top level spans {lo}..{hi}, the lobe {SPOT_BACKGROUND}..{peak}"
        );
        // Bilinear lookups of a level whose coarsest texel spans 4s/8 = 0.51 rad (paraboloid
        // pole; a cube face centre 2/9 rad) across the lobe's kink at N.s = 0 err by up to
        // slope x texel / 4 = 0.38 x 0.51 / 4 = 0.049.
        assert!(
            worst < 0.05,
            "{name}: top level off the analytic convolution by {worst}"
        );
        let means: Vec<f64> = (0..levels).map(|l| mean_radiance(&ctx, probe, l)).collect();
        println!("{name}: mean radiance per level {means:.4?} (input {input_mean:.4})");
        for l in 1..levels as usize {
            let ratio = means[l] / means[l - 1];
            assert!(
                (ratio - 1.0).abs() < 0.02,
                "{name}: level {l} keeps {ratio} of level {}'s energy",
                l - 1
            );
        }
        assert!(
            (means[0] / input_mean - 1.0).abs() < 0.02,
            "{name}: level 0 holds {} of the input's energy",
            means[0] / input_mean
        );
    }
}

/// The wall a ray from `p` along `r` leaves the box through (0 −X, 1 +X, 2 −Y, 3 +Y, 4 −Z,
/// 5 +Z) and whether the exit point is at least `margin` from the wall's edges.
fn exit_wall(p: Vec3, r: Vec3, min: Vec3, max: Vec3, margin: f32) -> (usize, bool) {
    let mut best = (f32::MAX, 0);
    for axis in 0..3 {
        if r[axis] == 0.0 {
            continue;
        }
        let (bound, wall) = if r[axis] > 0.0 {
            (max[axis], 2 * axis + 1)
        } else {
            (min[axis], 2 * axis)
        };
        let t = (bound - p[axis]) / r[axis];
        if t < best.0 {
            best = (t, wall);
        }
    }
    let hit = p + r * best.0;
    let axis = best.1 / 2;
    let clear = (0..3)
        .filter(|a| *a != axis)
        .all(|a| hit[a] - min[a] > margin && max[a] - hit[a] > margin);
    (best.1, clear)
}

#[test]
fn mirror_sphere_reflects_the_walls_it_faces() {
    let ctx = gpu();
    let (device, queue) = (&ctx.device, &ctx.queue);
    let (min, max) = (Vec3::new(-3.0, 0.0, -3.0), Vec3::new(3.0, 4.0, 3.0));
    let center = Vec3::new(0.4, 1.8, -0.3);
    let radius = 0.9;
    let colors = [
        Vec3::new(0.9, 0.1, 0.1),
        Vec3::new(0.1, 0.8, 0.1),
        Vec3::new(0.1, 0.1, 0.9),
        Vec3::new(0.9, 0.9, 0.1),
        Vec3::new(0.1, 0.9, 0.9),
        Vec3::new(0.9, 0.1, 0.9),
    ];
    let size = max - min;
    // The six walls, each facing into the room, in exit_wall's order.
    let walls = [
        (
            Vec3::new(min.x, min.y, max.z),
            Vec3::NEG_Z * size.z,
            Vec3::Y * size.y,
        ),
        (Vec3::new(max.x, min.y, min.z), Vec3::Z * size.z, Vec3::Y * size.y),
        (
            Vec3::new(min.x, min.y, max.z),
            Vec3::X * size.x,
            Vec3::NEG_Z * size.z,
        ),
        (Vec3::new(min.x, max.y, min.z), Vec3::X * size.x, Vec3::Z * size.z),
        (Vec3::new(min.x, min.y, min.z), Vec3::X * size.x, Vec3::Y * size.y),
        (
            Vec3::new(max.x, min.y, max.z),
            Vec3::NEG_X * size.x,
            Vec3::Y * size.y,
        ),
    ];
    let mut scene = Scene {
        meshes: Vec::new(),
        objects: Vec::new(),
        textures: Vec::new(),
        lights: Vec::new(),
        camera: Camera {
            eye: Vec3::new(0.0, 2.2, 2.7),
            target: center,
            fov_y: 0.5,
            near: 0.05,
            far: 20.0,
        },
        name: "mirror box".into(),
    };
    for (i, (origin, u, v)) in walls.into_iter().enumerate() {
        scene.meshes.push(Mesh::grid(origin, u, v, 12, 12));
        scene.objects.push(Object {
            mesh: i,
            model: Mat4::IDENTITY,
            albedo: colors[i],
            shininess: 8.0,
            metallic: 0.0,
            roughness: 1.0,
            texture: None,
            faces: dpsm::Faces::Both,
            mask: None,
        });
    }
    scene.meshes.push(Mesh::sphere(radius, 128, 64));
    scene.objects.push(Object {
        mesh: 6,
        model: Mat4::from_translation(center),
        albedo: Vec3::ONE,
        shininess: 256.0,
        metallic: 1.0,
        roughness: 0.0,
        texture: None,
        faces: dpsm::Faces::Both,
        mask: None,
    });
    let (shadows, mut renderer) = unlit_renderer(&ctx);
    let format = wgpu::TextureFormat::Rgba8Unorm;
    let gpu_scene = GpuScene::upload(device, Some(&renderer), &scene).unwrap();
    let draws = gpu_scene.draws(&scene);
    let walls_only: Vec<MeshDraw> = draws[..6].to_vec();
    // Unlit: every surface shows its albedo times the ambient 1.
    let shading = Shading {
        ambient: Vec3::ONE,
        exposure: 1.0,
    };
    let settings = ProbeSettings {
        size: SIZE,
        parallax: Some(ParallaxBox { min, max }),
        ..Default::default()
    };
    let mut paraboloid = EnvironmentProbe::new(device, queue, LightFrame::new(center), settings).unwrap();
    let mut cube = CubeProbe::new(device, queue, center, settings.equal_memory_cube()).unwrap();
    let (w, h) = (256u32, 256u32);
    let targets = common::Targets::new(device, w, h, format);
    let tone = |c: Vec3| Vec3::ONE - (-c).exp();
    let view_proj = scene.camera.view_proj(1.0);
    let inverse = view_proj.inverse();
    for probe in [&mut paraboloid as &mut dyn ReflectionProbe, &mut cube] {
        let mut encoder = device.create_command_encoder(&Default::default());
        let recorded = renderer
            .render_probe(
                &mut encoder,
                probe,
                wgpu::Color::BLACK,
                &shading,
                &[],
                &walls_only,
                &shadows,
            )
            .unwrap();
        // An exact paraboloid capture draws each target twice: its winner pass, then shading.
        let passes = if probe.kind() == ProbeKind::Paraboloid && renderer.exact_probes() {
            2
        } else {
            1
        };
        assert_eq!(
            recorded,
            probe.targets() * 6 * passes,
            "every wall drawn once per target and pass"
        );
        queue.submit([encoder.finish()]);
        assert!(
            !probe.needs_update(),
            "an on-demand probe is up to date after its update"
        );
        let mut encoder = device.create_command_encoder(&Default::default());
        renderer
            .render(
                &mut encoder,
                &targets.color_view(),
                &targets.depth_view(),
                wgpu::Color::BLACK,
                &scene.camera,
                1.0,
                &shading,
                &[],
                &draws,
                &shadows,
                Some(&*probe),
                None,
            )
            .unwrap();
        queue.submit([encoder.finish()]);
        let pixels = targets.read(device, queue);
        let (mut tested, mut right) = (0, 0);
        for y in 0..h {
            for x in 0..w {
                // The camera ray through the pixel centre, and the sphere it meets.
                let ndc = glam::Vec2::new(
                    (x as f32 + 0.5) / w as f32 * 2.0 - 1.0,
                    1.0 - (y as f32 + 0.5) / h as f32 * 2.0,
                );
                let far = inverse.project_point3(Vec3::new(ndc.x, ndc.y, 1.0));
                let dir = (far - scene.camera.eye).normalize();
                let oc = scene.camera.eye - center;
                let b = oc.dot(dir);
                let disc = b * b - (oc.length_squared() - radius * radius);
                // Leave out the outline, where the tessellated silhouette differs.
                if disc < 0.05 * radius * radius {
                    continue;
                }
                let t = -b - disc.sqrt();
                let p = scene.camera.eye + dir * t;
                let n = (p - center) / radius;
                let r = dir - 2.0 * dir.dot(n) * n;
                let (wall, clear) = exit_wall(p, r, min, max, 0.3);
                if !clear {
                    continue;
                }
                let i = ((y * w + x) * 4) as usize;
                let c = Vec3::new(pixels[i] as f32, pixels[i + 1] as f32, pixels[i + 2] as f32) / 255.0;
                let nearest = (0..6)
                    .min_by(|a, b| {
                        let da = (tone(colors[*a]) - c).length_squared();
                        let db = (tone(colors[*b]) - c).length_squared();
                        da.total_cmp(&db)
                    })
                    .unwrap();
                tested += 1;
                right += (nearest == wall) as u32;
            }
        }
        let share = right as f64 / tested as f64;
        println!(
            "{:?}: {right} of {tested} mirror pixels show the wall their reflected ray meets",
            probe.kind()
        );
        assert!(
            tested > 10_000,
            "the mirror covers the view ({tested} pixels tested)"
        );
        assert!(
            share > 0.99,
            "{:?}: only {share} of mirror pixels show the right wall",
            probe.kind()
        );
    }
}

#[test]
fn update_policy_and_bad_settings() {
    let ctx = gpu();
    let (device, queue) = (&ctx.device, &ctx.queue);
    let small = ProbeSettings {
        size: 16,
        ..Default::default()
    };
    let mut p = EnvironmentProbe::new(device, queue, LightFrame::new(Vec3::ZERO), small).unwrap();
    assert!(p.needs_update(), "a new probe wants its first update");
    let mut encoder = device.create_command_encoder(&Default::default());
    p.finish_update(&mut encoder, None);
    queue.submit([encoder.finish()]);
    assert!(!p.needs_update());
    p.request_update();
    assert!(p.needs_update());
    let mut encoder = device.create_command_encoder(&Default::default());
    p.finish_update(&mut encoder, None);
    assert!(!p.needs_update());
    p.set_frame(queue, LightFrame::new(Vec3::X)).unwrap();
    assert!(p.needs_update(), "a moved probe wants an update");
    assert!(matches!(
        p.set_frame(queue, LightFrame::new(Vec3::new(f32::NAN, 0.0, 0.0))),
        Err(ReflectionError::InvalidFrame { .. })
    ));
    assert_eq!(
        p.frame().position,
        Vec3::X,
        "a refused move leaves the probe where it was"
    );
    assert!(matches!(
        p.view(2),
        Err(ReflectionError::NoSuchTarget { index: 2, targets: 2 })
    ));
    let mut encoder = device.create_command_encoder(&Default::default());
    assert!(matches!(
        p.begin_pass(&mut encoder, 2, wgpu::Color::BLACK, None),
        Err(ReflectionError::NoSuchTarget { .. })
    ));
    drop(encoder);

    let every = ProbeSettings {
        update: ProbeUpdate::EveryFrame,
        ..small
    };
    let mut c = CubeProbe::new(device, queue, Vec3::ZERO, every).unwrap();
    let mut encoder = device.create_command_encoder(&Default::default());
    c.finish_update(&mut encoder, None);
    assert!(c.needs_update(), "an every-frame probe always wants an update");
    assert_eq!(c.targets(), 6);
    assert_eq!(c.view(5).unwrap().target_index, 5);
    assert!(c.view(6).is_err());
    // Memory: six faces of 16², 8², at 8 bytes a texel (16 → 8 is the default chain).
    assert_eq!(c.levels(), 2);
    assert_eq!(c.memory_bytes(), 6 * (256 + 64) * 8);

    let bad = [
        ProbeSettings { size: 4, ..small },
        ProbeSettings { range: 0.0, ..small },
        ProbeSettings {
            range: f32::INFINITY,
            ..small
        },
        ProbeSettings { guard: -0.1, ..small },
        ProbeSettings {
            guard: f32::NAN,
            ..small
        },
        ProbeSettings { levels: 6, ..small },
        ProbeSettings {
            parallax: Some(ParallaxBox {
                min: Vec3::ONE,
                max: Vec3::ZERO,
            }),
            ..small
        },
    ];
    for s in bad {
        let e = EnvironmentProbe::new(device, queue, LightFrame::new(Vec3::ZERO), s);
        assert!(matches!(e, Err(ReflectionError::InvalidSettings { .. })), "{s:?}");
        let e = CubeProbe::new(device, queue, Vec3::ZERO, s);
        assert!(matches!(e, Err(ReflectionError::InvalidSettings { .. })), "{s:?}");
    }
    let e = CubeProbe::new(device, queue, Vec3::splat(f32::INFINITY), small);
    assert!(matches!(e, Err(ReflectionError::InvalidFrame { .. })));
    assert!(p
        .set_parallax(
            queue,
            Some(ParallaxBox {
                min: Vec3::ZERO,
                max: Vec3::new(1.0, 0.0, 1.0)
            })
        )
        .is_err());
}

const PARALLAX: &str = r#"
@group(0) @binding(0) var<storage, read> cases: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> results: array<vec4<f32>>;

// cases: pairs of (world position, 0) and (direction, 0); the probe box from the constants.
@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if 2u * i + 1u >= arrayLength(&cases) {
        return;
    }
    var probe: DpsmProbe;
    probe.position = vec3<f32>(0.5, 1.0, -0.5);
    probe.box_min = vec3<f32>(-2.0, 0.0, -3.0);
    probe.box_max = vec3<f32>(2.0, 3.0, 1.0);
    probe.parallax = 1u;
    results[i] = vec4<f32>(dpsm_box_parallax(probe, cases[2u * i].xyz, cases[2u * i + 1u].xyz), 0.0);
}
"#;

#[test]
fn box_parallax_matches_its_rust_twin_and_the_geometry() {
    let ctx = gpu();
    let probe = Vec3::new(0.5, 1.0, -0.5);
    let bounds = ParallaxBox {
        min: Vec3::new(-2.0, 0.0, -3.0),
        max: Vec3::new(2.0, 3.0, 1.0),
    };
    let mut rng = Rng(3);
    let mut cases = Vec::new();
    for i in 0..4000 {
        // Mostly inside the box, some outside; some directions along an axis.
        let p = Vec3::new(
            -2.5 + 5.0 * rng.f32(),
            -0.5 + 4.0 * rng.f32(),
            -3.5 + 5.0 * rng.f32(),
        );
        let mut d = rng.unit() * (0.1 + 3.0 * rng.f32());
        if i % 7 == 0 {
            d = Vec3::new(d.x, 0.0, 0.0);
        }
        cases.push((p, d));
    }
    let input: Vec<[f32; 4]> = cases
        .iter()
        .flat_map(|(p, d)| [[p.x, p.y, p.z, 0.0], [d.x, d.y, d.z, 0.0]])
        .collect();
    let src = dpsm::wgsl::Composer::new()
        .paraboloid_probe(dpsm::wgsl::Bindings::new(1, 0))
        .compose(PARALLAX)
        .expect("the kernel composes");
    // The sampling snippet declares bindings in group 1 that this kernel never touches.
    let bytes = dispatch(
        &ctx,
        &src,
        "main",
        &[bytemuck::cast_slice(&input)],
        (cases.len() * 16) as u64,
        cases.len() as u32,
        None,
    );
    let out: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec(&bytes);
    for ((p, d), g) in cases.iter().zip(&out) {
        let want = reflection::box_parallax(Some(bounds), probe, *p, *d);
        let got = Vec3::new(g[0], g[1], g[2]);
        assert!(
            (got - want).length() < 1e-4 * want.length().max(1.0),
            "{p:?} {d:?}: {got:?} vs {want:?}"
        );
        let eps = 1e-4 * 4.0;
        let inside = p.cmpge(bounds.min - eps).all() && p.cmple(bounds.max + eps).all();
        if inside {
            // The looked-up point lies on the box, on the ray from p.
            let hit = probe + want;
            let on_face = (0..3)
                .any(|a| (hit[a] - bounds.min[a]).abs() < 1e-4 || (hit[a] - bounds.max[a]).abs() < 1e-4);
            assert!(on_face, "{hit:?} is not on the box");
            // On the ray from the (clamped) point, unless the ray leaves at once (a point on a
            // face with the ray pointing out of it).
            let from = p.clamp(bounds.min, bounds.max);
            if (hit - from).length() > 1e-3 {
                assert!((hit - from).normalize().dot(d.normalize()) > 0.9999);
            }
        } else {
            assert_eq!(want, *d, "outside the box the direction is unchanged");
        }
    }
}

/// The shadow maps (one light, 256² atlas, none drawn) and an `Rgba8Unorm` forward renderer
/// that the probe tests render with.
fn unlit_renderer(ctx: &GpuContext) -> (ShadowMaps, ForwardRenderer) {
    let (device, queue) = (&ctx.device, &ctx.queue);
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
    let renderer = ForwardRenderer::new(device, queue, wgpu::TextureFormat::Rgba8Unorm, &shadows, 1).unwrap();
    (shadows, renderer)
}

/// A paraboloid probe at `frame` captured from `draws` with no lights and ambient 1 (so each
/// texel shows its surface's albedo times its texture), read back: level 0's texels (front
/// layer, then back) and the tile scale.
fn unlit_capture(
    ctx: &GpuContext,
    renderer: &mut ForwardRenderer,
    shadows: &ShadowMaps,
    draws: &[MeshDraw],
    frame: LightFrame,
    settings: ProbeSettings,
) -> (Vec<[f32; 4]>, f32) {
    let (device, queue) = (&ctx.device, &ctx.queue);
    let shading = Shading {
        ambient: Vec3::ONE,
        exposure: 1.0,
    };
    let mut probe = EnvironmentProbe::new(device, queue, frame, settings).unwrap();
    let mut encoder = device.create_command_encoder(&Default::default());
    renderer
        .render_probe(
            &mut encoder,
            &mut probe,
            wgpu::Color::BLACK,
            &shading,
            &[],
            draws,
            shadows,
        )
        .unwrap();
    queue.submit([encoder.finish()]);
    let texels = dpsm_bench::gpu::read_rgba16f(device, queue, probe.texture(), 0).unwrap();
    (texels, probe.view(0).unwrap().guard_scale)
}

/// A probe over a floor of two big triangles with a checkerboard texture, unlit (ambient 1):
/// each front texel must show the cell its own ray meets. The ray hits y = 0 where the texel's
/// direction says, and the floor's uv is linear in the hit point, so the expected cell is
/// geometry; the raster pass interpolates uv linearly across the paraboloid image instead, which
/// misplaces the checker inside big triangles (the control).
#[test]
fn exact_probe_captures_show_the_texel_their_ray_meets() {
    let ctx = gpu();
    let device = &ctx.device;
    let (size, checks) = (256u32, 8u32);
    let cell = size / checks;
    let rgba: Vec<u8> = (0..size * size)
        .flat_map(|i| {
            let v = if ((i % size) / cell + (i / size) / cell).is_multiple_of(2) {
                255
            } else {
                0
            };
            [v, v, v, 255]
        })
        .collect();
    let (origin, u, v) = (Vec3::new(-4.0, 0.0, 4.0), Vec3::X * 8.0, Vec3::NEG_Z * 8.0);
    let scene = Scene {
        meshes: vec![Mesh::grid(origin, u, v, 1, 1)],
        objects: vec![Object {
            mesh: 0,
            model: Mat4::IDENTITY,
            albedo: Vec3::ONE,
            shininess: 8.0,
            metallic: 0.0,
            roughness: 1.0,
            texture: Some(0),
            faces: dpsm::Faces::Both,
            mask: None,
        }],
        textures: vec![dpsm_bench::scene::Texture {
            width: size,
            height: size,
            rgba,
        }],
        lights: Vec::new(),
        camera: Camera {
            eye: Vec3::new(0.0, 2.0, 3.0),
            target: Vec3::ZERO,
            fov_y: 0.8,
            near: 0.05,
            far: 20.0,
        },
        name: "checker floor".into(),
    };
    let (shadows, mut renderer) = unlit_renderer(&ctx);
    let gpu_scene = GpuScene::upload(device, Some(&renderer), &scene).unwrap();
    let draws = gpu_scene.draws(&scene);
    let centre = Vec3::new(0.3, 1.0, -0.2);
    let frame = LightFrame::new(centre);
    let settings = ProbeSettings {
        size: 128,
        ..Default::default()
    };
    let n = settings.size;
    let mut wrong = Vec::new();
    for coverage in [dpsm::Coverage::Auto, dpsm::Coverage::Raster] {
        renderer.set_probe_coverage(coverage);
        if coverage == dpsm::Coverage::Auto && !renderer.exact_probes() {
            println!("skipped the exact capture: this device has no storage buffers in vertex shaders");
            continue;
        }
        let (texels, s) = unlit_capture(&ctx, &mut renderer, &shadows, &draws, frame, settings);
        // The cell (parity) that the floor shows along front texel (x, y)'s centre ray, if the
        // ray meets the floor.
        let parity = |x: f32, y: f32| {
            let q = dpsm::projection::tile_uv_to_q(glam::Vec2::new(x / n as f32, y / n as f32), s);
            let d = frame.to_world(dpsm::projection::unproject(q, dpsm::Hemisphere::Front));
            if d.y >= -0.05 {
                return None;
            }
            let p = centre + d * (centre.y / -d.y);
            let (a, b) = (
                (p - origin).dot(u) / u.length_squared(),
                (p - origin).dot(v) / v.length_squared(),
            );
            if !(0.0..1.0).contains(&a) || !(0.0..1.0).contains(&b) {
                return None;
            }
            let (tx, ty) = (a * size as f32, (1.0 - b) * size as f32);
            Some(((tx / cell as f32) as u32 + (ty / cell as f32) as u32) % 2)
        };
        let (mut checked, mut bad) = (0, 0);
        for y in 0..n {
            for x in 0..n {
                // Only texels whose whole footprint (±1 texel) shows one cell: the lookup
                // filters, and which cell an edge texel shows is not geometry.
                let (cx, cy) = (x as f32 + 0.5, y as f32 + 0.5);
                let centre_cell = parity(cx, cy);
                let same = [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)]
                    .iter()
                    .all(|(dx, dy)| parity(cx + dx, cy + dy) == centre_cell);
                let Some(expect) = centre_cell.filter(|_| same) else {
                    continue;
                };
                checked += 1;
                let bright = texels[(y * n + x) as usize][1] > 0.5;
                // Parity 0 is the texture's white cell.
                if bright != (expect == 0) {
                    bad += 1;
                }
            }
        }
        println!("{coverage:?}: {bad} of {checked} texels show the wrong cell");
        assert!(checked > 4000, "{checked}");
        wrong.push((coverage, bad, checked));
    }
    for (coverage, bad, checked) in &wrong {
        match coverage {
            // Exact: the right cell but for a few texels at grazing angles, where the sampler's
            // trilinear filtering blurs the cells towards grey (measured 9 of 4966).
            dpsm::Coverage::Auto => assert!(*bad * 100 < *checked, "exact: {bad} of {checked}"),
            // Raster: whole cells shift inside the two big triangles (measured 2476 of 4966).
            _ => assert!(*bad * 20 > *checked, "raster control: only {bad} of {checked}"),
        }
    }
}

/// An exact probe capture decides which surface each texel shows in a winner pass (each
/// texel's nearest ray hit, depth-tested) and then shades only that surface's fragment. Two
/// quads below the probe, a small red one over a large blue one, and a green one above, unlit
/// (ambient 1, so each texel shows its albedo): in both draw orders, every texel inside the
/// hemisphere's disc must show the nearest quad its own centre ray meets (a CPU ray cast),
/// in the front and in the back hemisphere (whose winners the pass writes afresh).
#[test]
fn exact_probe_captures_show_the_nearest_surface_in_any_draw_order() {
    let ctx = gpu();
    let device = &ctx.device;
    // (height, half side, albedo) of each quad, centred on the y axis.
    let quads = [
        (1.5, 0.4, Vec3::new(1.0, 0.0, 0.0)),
        (0.0, 3.0, Vec3::new(0.0, 0.0, 1.0)),
        (3.0, 2.0, Vec3::new(0.0, 1.0, 0.0)),
    ];
    let centre = Vec3::new(0.1, 2.0, -0.05);
    let frame = LightFrame::new(centre);
    let settings = ProbeSettings {
        size: 64,
        ..Default::default()
    };
    let (shadows, mut renderer) = unlit_renderer(&ctx);
    if !renderer.exact_probes() {
        println!("skipped: this device has no storage buffers in vertex shaders");
        return;
    }
    // The albedo of the nearest quad along `d` from the probe, if any.
    let nearest = |d: Vec3| {
        quads
            .iter()
            .filter_map(|&(y, half, albedo)| {
                let t = (y - centre.y) / d.y;
                let p = centre + d * t;
                (t > 0.0 && p.x.abs() < half && p.z.abs() < half).then_some((t, albedo))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, albedo)| albedo)
    };
    let n = settings.size;
    for order in [[0usize, 1, 2], [1, 0, 2]] {
        let scene = Scene {
            meshes: order
                .iter()
                .map(|&i| {
                    let (y, half, _) = quads[i];
                    let origin = Vec3::new(-half, y, half);
                    Mesh::grid(origin, Vec3::X * 2.0 * half, Vec3::NEG_Z * 2.0 * half, 1, 1)
                })
                .collect(),
            objects: order
                .iter()
                .enumerate()
                .map(|(mesh, &i)| Object {
                    mesh,
                    model: Mat4::IDENTITY,
                    albedo: quads[i].2,
                    shininess: 8.0,
                    metallic: 0.0,
                    roughness: 1.0,
                    texture: None,
                    faces: dpsm::Faces::Both,
                    mask: None,
                })
                .collect(),
            textures: Vec::new(),
            lights: Vec::new(),
            camera: Camera {
                eye: Vec3::new(0.0, 2.0, 3.0),
                target: Vec3::ZERO,
                fov_y: 0.8,
                near: 0.05,
                far: 20.0,
            },
            name: "three quads".into(),
        };
        let gpu_scene = GpuScene::upload(device, Some(&renderer), &scene).unwrap();
        let draws = gpu_scene.draws(&scene);
        let (texels, s) = unlit_capture(&ctx, &mut renderer, &shadows, &draws, frame, settings);
        let (mut checked, mut wrong) = ([0u32; 2], Vec::new());
        for (h, hemisphere) in [projection::Hemisphere::Front, projection::Hemisphere::Back]
            .into_iter()
            .enumerate()
        {
            let ray = |x: f32, y: f32| {
                let q = projection::tile_uv_to_q(glam::Vec2::new(x / n as f32, y / n as f32), s);
                (q.length() < 0.95).then(|| frame.to_world(projection::unproject(q, hemisphere)))
            };
            for y in 0..n {
                for x in 0..n {
                    let (cx, cy) = (x as f32 + 0.5, y as f32 + 0.5);
                    let Some(d) = ray(cx, cy) else { continue };
                    // Only texels whose neighbourhood (±0.5 texel) sees one surface: which
                    // quad an edge texel shows is rounding, not occlusion.
                    let want = nearest(d);
                    let same = [(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)]
                        .iter()
                        .all(|(dx, dy)| ray(cx + dx, cy + dy).map(nearest) == Some(want));
                    let Some(want) = want.filter(|_| same) else {
                        continue;
                    };
                    checked[h] += 1;
                    let t = texels[(h as u32 * n * n + y * n + x) as usize];
                    let got = Vec3::new(t[0], t[1], t[2]);
                    if (got - want).abs().max_element() > 0.02 {
                        wrong.push((h, x, y, got, want));
                    }
                }
            }
        }
        println!(
            "order {order:?}: {checked:?} texels checked, {} wrong",
            wrong.len()
        );
        assert!(checked[0] > 500 && checked[1] > 500, "{checked:?}");
        assert!(
            wrong.is_empty(),
            "order {order:?}: {:?}",
            &wrong[..wrong.len().min(8)]
        );
    }
}
