//! The depth-accuracy harness: a G-buffer of the camera view, the one-tap hard shadow of every
//! light by both methods per pixel, the ray-traced truth, and the metrics of `docs/accuracy.md`
//! (misclassification split into false shadow and false light, seam band against interior,
//! and per-texel depth error in texel footprints).

use std::mem::size_of;

use glam::Vec3;

use crate::gpu::{read_buffer, read_depths, read_texture, GpuError};
use crate::lighting::{Camera, Vertex};
use crate::raytrace::{RayTracer, Truth};
use crate::scene::{GpuScene, Scene};
use dpsm::low_level::cube::cube_texel_direction;
use dpsm::low_level::UniformArray;
use dpsm::projection;
use dpsm::{CubeDepth, CubeShadowMaps};
use dpsm::{LightId, ShadowError, ShadowLight, ShadowMaps};

const GBUFFER_WGSL: &str = include_str!("../shaders/gbuffer.wgsl");

/// World position and geometric normal of the visible surface per pixel, row-major from the
/// top-left; `w` is 1 where there is a surface and 0 where there is none.
#[derive(Clone, Debug, PartialEq)]
pub struct GBuffer {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// World-space position (xyz) and coverage (w).
    pub position: Vec<[f32; 4]>,
    /// World-space unit geometric normal facing the camera (xyz) and coverage (w).
    pub normal: Vec<[f32; 4]>,
}

impl GBuffer {
    /// Where the rasterized surface of a pixel is a hole of an alpha mask (the G-buffer pass
    /// draws every triangle whole), the surface the camera's ray from `eye` meets behind it in
    /// `tracer` (masks read at level 0, as the truth reads them), or none. Pixels off the masks
    /// keep their rasterized surface; a scene without masks is left as it is.
    pub fn cut_mask_holes(&mut self, tracer: &RayTracer, eye: Vec3) {
        if !tracer.has_masks() {
            return;
        }
        use rayon::prelude::*;
        self.position
            .par_iter_mut()
            .zip(self.normal.par_iter_mut())
            .for_each(|(p, n)| {
                if p[3] <= 0.5 {
                    return;
                }
                let to = Vec3::new(p[0], p[1], p[2]) - eye;
                let (len, dir) = (to.length(), to.normalize_or_zero());
                match tracer.first_surface(eye, dir) {
                    // The rasterized surface itself (to rounding): kept.
                    Some((t, _)) if t <= len * (1.0 + 1e-4) + 1e-5 => {}
                    Some((t, normal)) => {
                        let hit = eye + dir * t;
                        let facing = if normal.dot(-dir) < 0.0 { -normal } else { normal };
                        *p = [hit.x, hit.y, hit.z, 1.0];
                        *n = [facing.x, facing.y, facing.z, 1.0];
                    }
                    None => {
                        *p = [0.0; 4];
                        *n = [0.0; 4];
                    }
                }
            });
    }

    /// The `(position, normal)` of pixel `i`, or `None` where there is no surface.
    pub fn surface(&self, i: usize) -> Option<(Vec3, Vec3)> {
        let p = self.position[i];
        (p[3] > 0.5).then(|| {
            (
                Vec3::new(p[0], p[1], p[2]),
                Vec3::from_slice(&self.normal[i][..3]),
            )
        })
    }
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct GFrame {
    view_proj: [[f32; 4]; 4],
    eye: [f32; 3],
    _pad: f32,
}

/// Renders [`GBuffer`]s of a scene.
pub struct GBufferRenderer {
    pipeline: wgpu::RenderPipeline,
    frame_buffer: wgpu::Buffer,
    frame_bind_group: wgpu::BindGroup,
    object_layout: wgpu::BindGroupLayout,
    objects: UniformArray,
}

/// The G-buffer's targets hold the bits of `vec4<f32>` values in `Rgba32Uint`: exact, and
/// renderable on every backend (GL cannot render `Rgba32Float`), read back as the same bytes.
const GBUFFER_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Uint;

impl GBufferRenderer {
    /// Builds the G-buffer pipeline on `device`.
    pub fn new(device: &wgpu::Device) -> Self {
        let uniform = |binding, dynamic| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: dynamic,
                min_binding_size: None,
            },
            count: None,
        };
        let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dpsm gbuffer frame"),
            entries: &[uniform(0, false)],
        });
        let object_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dpsm gbuffer object"),
            entries: &[uniform(0, true)],
        });
        let frame_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dpsm gbuffer frame"),
            size: size_of::<GFrame>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let frame_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("dpsm gbuffer frame"),
            layout: &frame_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: frame_buffer.as_entire_binding(),
            }],
        });
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("dpsm gbuffer"),
            source: wgpu::ShaderSource::Wgsl(GBUFFER_WGSL.into()),
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("dpsm gbuffer"),
            bind_group_layouts: &[Some(&frame_layout), Some(&object_layout)],
            immediate_size: 0,
        });
        let target = Some(wgpu::ColorTargetState {
            format: GBUFFER_FORMAT,
            blend: None,
            write_mask: wgpu::ColorWrites::ALL,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("dpsm gbuffer"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(Vertex::LAYOUT)],
            },
            primitive: Default::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: wgpu::TextureFormat::Depth32Float,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[target.clone(), target],
            }),
            multiview_mask: None,
            cache: None,
        });
        let objects = UniformArray::new(device, &object_layout, 64, 64, "dpsm gbuffer objects");
        Self {
            pipeline,
            frame_buffer,
            frame_bind_group,
            object_layout,
            objects,
        }
    }

    /// Renders and reads back the G-buffer of `scene` (uploaded as `gpu_scene`) from `camera`.
    ///
    /// # Errors
    /// [`GpuError`] when the readback fails.
    #[expect(
        clippy::too_many_arguments,
        reason = "the device, the scene on both sides and the view are each the caller's"
    )]
    pub fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        scene: &Scene,
        gpu_scene: &GpuScene,
        camera: &Camera,
        width: u32,
        height: u32,
    ) -> Result<GBuffer, GpuError> {
        let frame = GFrame {
            view_proj: camera.view_proj(width as f32 / height as f32).to_cols_array_2d(),
            eye: camera.eye.to_array(),
            _pad: 0.0,
        };
        queue.write_buffer(&self.frame_buffer, 0, bytemuck::bytes_of(&frame));
        self.objects
            .reserve(device, &self.object_layout, scene.objects.len() as u64);
        let models: Vec<[[f32; 4]; 4]> = scene.objects.iter().map(|o| o.model.to_cols_array_2d()).collect();
        self.objects.write(queue, &models);
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let make = |format, usage| {
            crate::gpu::target_texture(
                device,
                "dpsm gbuffer target",
                (size.width, size.height),
                format,
                usage,
            )
        };
        let usage = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC;
        let pos = make(GBUFFER_FORMAT, usage);
        let nrm = make(GBUFFER_FORMAT, usage);
        let depth = make(
            wgpu::TextureFormat::Depth32Float,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let (pv, nv, dv) = (
            pos.create_view(&Default::default()),
            nrm.create_view(&Default::default()),
            depth.create_view(&Default::default()),
        );
        let mut encoder = device.create_command_encoder(&Default::default());
        {
            let attach = |view| {
                Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                        store: wgpu::StoreOp::Store,
                    },
                })
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("dpsm gbuffer"),
                color_attachments: &[attach(&pv), attach(&nv)],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &dv,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.frame_bind_group, &[]);
            pass.set_vertex_buffer(0, gpu_scene.vertex_buffer.slice(..));
            pass.set_index_buffer(gpu_scene.index_buffer.slice(..), wgpu::IndexFormat::Uint32);
            for (i, o) in scene.objects.iter().enumerate() {
                let (range, base) = gpu_scene.mesh_ranges[o.mesh].clone();
                pass.set_bind_group(1, self.objects.bind_group(), &[self.objects.offset(i)]);
                pass.draw_indexed(range, base, 0..1);
            }
        }
        queue.submit([encoder.finish()]);
        let read = |t: &wgpu::Texture| -> Result<Vec<[f32; 4]>, GpuError> {
            let bytes = read_texture(device, queue, t, wgpu::TextureAspect::All, 16)?;
            let f: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes);
            Ok(f.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect())
        };
        Ok(GBuffer {
            width,
            height,
            position: read(&pos)?,
            normal: read(&nrm)?,
        })
    }
}

const VISIBILITY_KERNEL: &str = r#"
struct VisParams {
    pixels: u32,
    lights: u32,
    row: u32,
    _pad: u32,
}

@group(0) @binding(0) var<storage, read> gpos: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read> gnrm: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> out_dp: array<f32>;
@group(0) @binding(3) var<storage, read_write> out_cube: array<f32>;
@group(0) @binding(4) var<uniform> vis: VisParams;

// What a user gets from an engine today: Bevy's point-light lookup (bevy_pbr's
// fetch_point_shadow) with PointLight's default biases, on the engine cube. The receiver moves
// along its normal by shadow_normal_bias (0.6) scaled as Bevy scales it, by the face's texel
// size at 1 m (2 / N) times sqrt 2 times its distance along the face axis, and 0.08 m
// (shadow_depth_bias) towards the light; one comparison tap then reads the cube along the
// moved point's direction against its reversed-Z depth, near / z.
fn engine_default_shadow(l: u32, p: vec3<f32>, n: vec3<f32>) -> f32 {
    let light = dpsm_cube_lights[l];
    let to_light = light.position - p;
    if light.enabled == 0u || !(length(to_light) < light.range) || light.near <= 0.0 {
        return 1.0;
    }
    let a = abs(to_light);
    let along_axis = max(a.x, max(a.y, a.z));
    let normal_bias = 0.6 * (2.0 / light.face_size) * sqrt(2.0);
    let moved = p + normalize(n) * normal_bias * along_axis + 0.08 * normalize(to_light);
    let frag = moved - light.position;
    let f = abs(frag);
    let z = max(f.x, max(f.y, f.z));
    return textureSampleCompareLevel(dpsm_cube_atlas, dpsm_cube_sampler, frag, l, light.near / max(z, light.near));
}

"#;

const VISIBILITY_MAIN: &str = r#"
@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x + gid.y * vis.row;
    if i >= vis.pixels {
        return;
    }
    let p = gpos[i];
    for (var l = 0u; l < vis.lights; l++) {
        var dp = 1.0;
        var cube = 1.0;
        if p.w > 0.5 {
            if SOFT {
                let rotation = dpsm_ign(vec2<f32>(f32(i % 1024u), f32(i / 1024u)));
                dp = dpsm_shadow_pcf(l, p.xyz, gnrm[i].xyz, rotation);
                cube = OTHER_PCF(l, p.xyz, gnrm[i].xyz, rotation);
            } else if ENGINE_DEFAULT {
                cube = ENGINE_DEFAULT_SHADOW(l, p.xyz, gnrm[i].xyz);
            } else {
                dp = dpsm_shadow_hard(l, p.xyz, gnrm[i].xyz);
                cube = OTHER_HARD(l, p.xyz, gnrm[i].xyz);
            }
        }
        out_dp[l * vis.pixels + i] = dp;
        out_cube[l * vis.pixels + i] = cube;
    }
}
"#;

/// Evaluates the one-tap hard shadow of both methods at every G-buffer pixel for lights
/// `0..lights` (dual-paraboloid slot `i` and cube slot `i` are the same light). Returns
/// `(paraboloid, cube)`, each `lights × pixels` visibilities (1 lit, 0 shadowed), light-major.
///
/// # Errors
/// [`GpuError`] when the readback fails.
pub fn hard_visibility(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    gbuffer: &GBuffer,
    lights: u32,
    shadows: &ShadowMaps,
    cubes: &CubeShadowMaps,
) -> Result<(Vec<f32>, Vec<f32>), GpuError> {
    lookup_visibility(device, queue, gbuffer, lights, shadows, cubes, false)
}

/// [`hard_visibility`] through the filtered lookups (`dpsm_shadow_pcf` and the cube's, with
/// each light's own taps and light radius, turned by interleaved gradient noise) when `soft`.
///
/// # Errors
/// [`GpuError`] when the readback fails.
pub fn lookup_visibility(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    gbuffer: &GBuffer,
    lights: u32,
    shadows: &ShadowMaps,
    cubes: &CubeShadowMaps,
    soft: bool,
) -> Result<(Vec<f32>, Vec<f32>), GpuError> {
    visibility(
        device,
        queue,
        gbuffer,
        lights,
        (shadows, Baseline::Cube(cubes)),
        (soft, false),
    )
}

/// The one-tap hard shadow of an engine cube (`cubes`, [`ENGINE_CUBE`]) as an engine reads it
/// today: Bevy's point-light lookup with its default biases (`engine_default_shadow` in the
/// kernel), `lights × pixels` visibilities, light-major.
///
/// # Errors
/// [`GpuError`] when the readback fails.
pub fn engine_default_visibility(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    gbuffer: &GBuffer,
    lights: u32,
    shadows: &ShadowMaps,
    cubes: &CubeShadowMaps,
) -> Result<Vec<f32>, GpuError> {
    Ok(visibility(
        device,
        queue,
        gbuffer,
        lights,
        (shadows, Baseline::Cube(cubes)),
        (false, true),
    )?
    .1)
}

/// Runs the visibility kernel: the filtered lookups where `soft`, the engine default in the
/// cube's output where `engine_default`, else the one-tap hard lookups.
/// The map the paraboloid is measured against in [`visibility`]: a cube (light `i` in slot `i`)
/// or perspective spot maps.
#[derive(Clone, Copy)]
enum Baseline<'a> {
    Cube(&'a CubeShadowMaps),
    Spot(&'a dpsm::SpotShadowMaps),
}

impl Baseline<'_> {
    fn bind_group_layout(&self) -> &wgpu::BindGroupLayout {
        match self {
            Baseline::Cube(c) => c.bind_group_layout(),
            Baseline::Spot(s) => s.bind_group_layout(),
        }
    }

    fn bind_group(&self) -> &wgpu::BindGroup {
        match self {
            Baseline::Cube(c) => c.bind_group(),
            Baseline::Spot(s) => s.bind_group(),
        }
    }
}

fn visibility(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    gbuffer: &GBuffer,
    lights: u32,
    (shadows, baseline): (&ShadowMaps, Baseline<'_>),
    (soft, engine_default): (bool, bool),
) -> Result<(Vec<f32>, Vec<f32>), GpuError> {
    use wgpu::util::DeviceExt;
    let composer = dpsm::wgsl::Composer::new().shadows(dpsm::wgsl::Bindings::new(1, 0));
    let (composer, kernel) = match baseline {
        Baseline::Cube(_) => (
            composer.cube_shadows(dpsm::wgsl::Bindings::new(2, 0)),
            format!("{VISIBILITY_KERNEL}{VISIBILITY_MAIN}")
                .replace("OTHER_HARD", "dpsm_cube_shadow_hard")
                .replace("OTHER_PCF", "dpsm_cube_shadow_pcf")
                .replace("ENGINE_DEFAULT_SHADOW", "engine_default_shadow"),
        ),
        // The spot maps have no engine-default reading: the cube's Bevy lookup is left out.
        Baseline::Spot(_) => (
            composer.spot_shadows(dpsm::wgsl::Bindings::new(2, 0)),
            format!(
                "{}{VISIBILITY_MAIN}",
                &VISIBILITY_KERNEL[..VISIBILITY_KERNEL
                    .find("// What a user gets")
                    .unwrap_or(VISIBILITY_KERNEL.len())]
            )
            .replace("OTHER_HARD", "dpsm_spot_shadow_hard")
            .replace("OTHER_PCF", "dpsm_spot_shadow_pcf")
            .replace("ENGINE_DEFAULT_SHADOW(l, p.xyz, gnrm[i].xyz)", "1.0"),
        ),
    };
    let src = composer.compose(&format!(
        "const SOFT: bool = {soft};\nconst ENGINE_DEFAULT: bool = {engine_default};\n{kernel}"
    ))?;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("dpsm visibility"),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    });
    let storage = |binding, read_only| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    };
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("dpsm visibility io"),
        entries: &[
            storage(0, true),
            storage(1, true),
            storage(2, false),
            storage(3, false),
            wgpu::BindGroupLayoutEntry {
                binding: 4,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            },
        ],
    });
    let pixels = gbuffer.position.len() as u32;
    let groups = pixels.div_ceil(64).max(1);
    let max = device.limits().max_compute_workgroups_per_dimension;
    let (gx, gy) = (groups.min(max), groups.div_ceil(max));
    let params: [u32; 4] = [pixels, lights, gx * 64, 0];
    let init = |contents: &[u8], usage| {
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: None,
            contents,
            usage,
        })
    };
    let pos = init(
        bytemuck::cast_slice(&gbuffer.position),
        wgpu::BufferUsages::STORAGE,
    );
    let nrm = init(bytemuck::cast_slice(&gbuffer.normal), wgpu::BufferUsages::STORAGE);
    let uniform = init(bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM);
    let out_bytes = (pixels as u64 * lights.max(1) as u64) * 4;
    let out = |label| {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: out_bytes,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        })
    };
    let (dp, cube) = (out("dpsm visibility dp"), out("dpsm visibility cube"));
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: pos.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: nrm.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: dp.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 3,
                resource: cube.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 4,
                resource: uniform.as_entire_binding(),
            },
        ],
    });
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: None,
        bind_group_layouts: &[
            Some(&layout),
            Some(shadows.bind_group_layout()),
            Some(baseline.bind_group_layout()),
        ],
        immediate_size: 0,
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("dpsm visibility"),
        layout: Some(&pipeline_layout),
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    });
    let readback = |label| {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: out_bytes,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        })
    };
    let (rdp, rcube) = (readback("dp readback"), readback("cube readback"));
    let mut encoder = device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind_group, &[]);
        pass.set_bind_group(1, shadows.bind_group(), &[]);
        pass.set_bind_group(2, baseline.bind_group(), &[]);
        pass.dispatch_workgroups(gx, gy, 1);
    }
    encoder.copy_buffer_to_buffer(&dp, 0, &rdp, 0, out_bytes);
    encoder.copy_buffer_to_buffer(&cube, 0, &rcube, 0, out_bytes);
    queue.submit([encoder.finish()]);
    let f = |b: &wgpu::Buffer| -> Result<Vec<f32>, GpuError> {
        Ok(bytemuck::pod_collect_to_vec(&read_buffer(device, b)?))
    };
    Ok((f(&rdp)?, f(&rcube)?))
}

/// Pixel counts of one (light, method) against the truth.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Pixels with a surface that the truth tested (in range, facing the light).
    pub tested: u64,
    /// Tested pixels where the method disagrees with the truth.
    pub wrong: u64,
    /// Wrong pixels the method darkens but the truth lights (acne, leaked darkness).
    pub false_shadow: u64,
    /// Wrong pixels the method lights but the truth shadows (peter-panning, light leaks).
    pub false_light: u64,
    /// Tested pixels in the seam band.
    pub band_tested: u64,
    /// Wrong pixels in the seam band.
    pub band_wrong: u64,
}

impl Counts {
    /// Percentage helper: `100 · part / whole`, 0 for an empty whole.
    pub fn percent(part: u64, whole: u64) -> f64 {
        if whole == 0 {
            0.0
        } else {
            100.0 * part as f64 / whole as f64
        }
    }

    /// Misclassified share of tested pixels, %.
    pub fn misclassified(&self) -> f64 {
        Self::percent(self.wrong, self.tested)
    }

    /// Misclassified share in the seam band, %.
    pub fn band(&self) -> f64 {
        Self::percent(self.band_wrong, self.band_tested)
    }

    /// Misclassified share outside the seam band, %.
    pub fn interior(&self) -> f64 {
        Self::percent(self.wrong - self.band_wrong, self.tested - self.band_tested)
    }
}

/// Compares a method's visibilities (1 lit, 0 shadowed; below 0.5 counts as shadowed) with the
/// truth; `band[i]` marks seam-band pixels.
pub fn classify(truth: &[Truth], method: &[f32], band: &[bool]) -> Counts {
    let mut c = Counts::default();
    for ((t, m), b) in truth.iter().zip(method).zip(band) {
        let shadowed = *m < 0.5;
        let wrong = match t {
            Truth::Untested => continue,
            Truth::Lit => shadowed,
            Truth::Shadowed => !shadowed,
        };
        c.tested += 1;
        c.band_tested += *b as u64;
        if wrong {
            c.wrong += 1;
            c.band_wrong += *b as u64;
            if shadowed {
                c.false_shadow += 1;
            } else {
                c.false_light += 1;
            }
        }
    }
    c
}

/// Whether each pixel's direction from the light lies within `texels` rim texel angles of the
/// hemisphere plane of `light` (tile side `tile`, scale `s`): the seam band.
pub fn seam_band(gbuffer: &GBuffer, light: &ShadowLight, tile: u32, s: f32, texels: f32) -> Vec<bool> {
    // At the rim one q unit is one radian, so a texel spans 2s / tile radians there.
    let width = (texels * 2.0 * s / tile as f32).sin();
    (0..gbuffer.position.len())
        .map(|i| match gbuffer.surface(i) {
            Some((p, _)) => light.frame.direction(p).z.abs() < width,
            None => false,
        })
        .collect()
}

/// Stored-versus-traced depth over a shadow map's texels, in texel footprints.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DepthError {
    /// Texels where both the map and the ray cast found a surface in range.
    pub texels: u64,
    /// Median error, footprints.
    pub p50: f32,
    /// 99th percentile, footprints.
    pub p99: f32,
    /// Largest error, footprints.
    pub max: f32,
    /// Texels where the ray finds a surface in range but the map holds nothing.
    pub missing: u64,
    /// Texels where the map holds a depth but the ray finds nothing in range.
    pub spurious: u64,
    /// Texels examined: `texels + missing + spurious` plus those empty for both.
    pub examined: u64,
}

impl DepthError {
    /// Missing texels, % of those where the ray finds a surface.
    pub fn missing_pct(&self) -> f64 {
        Counts::percent(self.missing, self.texels + self.missing)
    }

    /// Spurious texels, % of those where the map holds a depth.
    pub fn spurious_pct(&self) -> f64 {
        Counts::percent(self.spurious, self.texels + self.spurious)
    }
}

fn summarize(mut errors: Vec<f32>, missing: u64, spurious: u64, examined: u64) -> DepthError {
    errors.sort_by(f32::total_cmp);
    let at = |f: f64| {
        if errors.is_empty() {
            0.0
        } else {
            errors[((errors.len() - 1) as f64 * f).round() as usize]
        }
    };
    DepthError {
        texels: errors.len() as u64,
        p50: at(0.5),
        p99: at(0.99),
        max: errors.last().copied().unwrap_or(0.0),
        missing,
        spurious,
        examined,
    }
}

/// Depth error of a light's two paraboloid tiles: each texel whose centre lies inside the disk
/// (1.5 texels in from the rim, the area lookups read) against a ray cast along its centre
/// direction. `atlas` holds the whole atlas's depths, row-major.
pub fn paraboloid_depth_error(
    tracer: &RayTracer,
    atlas: &[f32],
    atlas_size: u32,
    shadows: &ShadowMaps,
    id: LightId,
) -> DepthError {
    let (Some(light), Some(tiles)) = (shadows.light(id), shadows.tiles(id)) else {
        return DepthError::default();
    };
    let s = light.tile_scale(shadows.guard_scale());
    let n = tiles.size();
    // A point light's lookups read the disk; a spot's the cone's disk (zoom · guard = s).
    let limit = s.min(1.0) - 1.5 * 2.0 * s / n as f32;
    let mut jobs = Vec::new();
    for (h, tile) in tiles.maps() {
        for y in 0..n {
            for x in 0..n {
                let q = projection::texel_center_q(x, y, n, s);
                if q.length() <= limit {
                    let stored = atlas[((tile.y + y) * atlas_size + tile.x + x) as usize];
                    let dir = light.frame.to_world(projection::unproject(q, h));
                    jobs.push((dir, stored, projection::texel_angle(q, n, s)));
                }
            }
        }
    }
    depth_error(tracer, light.frame.position, light.range, &jobs)
}

/// Depth error of cube `slot`'s six faces (`layers` holds the cube array's depths, layer after
/// layer, each `face_size²`), of either kind of cube: a perspective cube's `near / z` is turned
/// back into the radial distance along the texel's ray.
pub fn cube_depth_error(
    tracer: &RayTracer,
    layers: &[f32],
    cubes: &CubeShadowMaps,
    slot: u32,
    light: &ShadowLight,
) -> DepthError {
    let n = cubes.config().face_size;
    let mut jobs = Vec::new();
    for face in 0..6usize {
        let base = (6 * slot as usize + face) * (n * n) as usize;
        for y in 0..n {
            for x in 0..n {
                let dir = cube_texel_direction(face, x, y, n);
                let axis = dir.abs().max_element();
                let angle = 2.0 / n as f32 * axis;
                let stored = layers[base + (y * n + x) as usize];
                // As radial distance over the range, 1 for nothing.
                let radial = match cubes.config().depth {
                    CubeDepth::Radial => stored,
                    CubeDepth::Perspective { .. } if stored <= 0.0 => 1.0,
                    CubeDepth::Perspective { near } => (near / stored / axis / light.range).min(1.0),
                };
                jobs.push((dir, radial, angle));
            }
        }
    }
    depth_error(tracer, light.frame.position, light.range, &jobs)
}

fn depth_error(tracer: &RayTracer, origin: Vec3, range: f32, jobs: &[(Vec3, f32, f32)]) -> DepthError {
    use rayon::prelude::*;
    let results: Vec<(Option<f32>, u8)> = jobs
        .par_iter()
        .map(|&(dir, stored, angle)| {
            let truth = tracer.nearest(origin, dir, range);
            let has = stored < 1.0;
            match (truth, has) {
                (Some(t), true) => (Some((stored * range - t).abs() / (angle * t).max(1e-12)), 0),
                (Some(_), false) => (None, 1),
                (None, true) => (None, 2),
                (None, false) => (None, 0),
            }
        })
        .collect();
    let missing = results.iter().filter(|r| r.1 == 1).count() as u64;
    let spurious = results.iter().filter(|r| r.1 == 2).count() as u64;
    let examined = results.len() as u64;
    summarize(
        results.into_iter().filter_map(|r| r.0).collect(),
        missing,
        spurious,
        examined,
    )
}

/// The engine cube the benchmarks and the accuracy harness measure beside the radial one:
/// hardware perspective depth with a 2 cm near plane (no caster of the built-in scenes comes
/// nearer a light; reversed Z makes a small near plane cheap in precision).
pub const ENGINE_CUBE: CubeDepth = CubeDepth::Perspective { near: 0.02 };

/// The cube face side that matches paraboloid tiles of side `tile` and scale `s` (1 + guard):
/// at equal memory (`6·N² = 2·M²`, so `N = M/√3`, rounded) or at equal worst-case density.
/// A cube face's coarsest texel (its centre) spans `2/N` rad, a paraboloid's (the pole)
/// `4s/M`, so equal density is `N = M/(2s)` (`M/2` without a guard band).
pub fn matched_face_size(tile: u32, s: f32, equal_memory: bool) -> u32 {
    if equal_memory {
        ((tile as f64) / 3f64.sqrt()).round().max(1.0) as u32
    } else {
        ((tile as f64) / (2.0 * s.max(1.0) as f64)).round().max(1.0) as u32
    }
}

/// Errors of a measurement.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AccuracyError {
    /// The GPU failed.
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// A shadow map could not be built or rendered.
    #[error(transparent)]
    Shadow(#[from] ShadowError),
    /// The scene could not be uploaded.
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    /// The scene has nothing to measure.
    #[error("{0}: no lights or no triangles to measure")]
    Empty(String),
}

/// One method's result for one light.
#[derive(Clone, Debug)]
pub struct MethodResult {
    /// What it was: "dual paraboloid M=512 (exact)", "cube N=296 (memory)".
    pub label: String,
    /// Texels the method spends on the light.
    pub texels: u64,
    /// Pixel counts against the truth.
    pub counts: Counts,
    /// Per-texel depth error.
    pub depth: DepthError,
    /// One-tap hard visibility per G-buffer pixel (1 lit, 0 shadowed).
    pub visibility: Vec<f32>,
}

/// Soft-shadow errors of one method against the soft truth, over the tested pixels.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SoftMetrics {
    /// Mean absolute visibility error.
    pub mean: f64,
    /// 95th percentile of the absolute error.
    pub p95: f64,
    /// Mean absolute error where the truth is in the penumbra (0.02 < visibility < 0.98).
    pub penumbra: f64,
    /// The penumbra error in the seam band and outside it (`None` without such pixels).
    pub seam_band: Option<f64>,
    /// See `seam_band`.
    pub interior: Option<f64>,
    /// Tested pixels, and those in the penumbra.
    pub tested: usize,
    /// See `tested`.
    pub penumbra_pixels: usize,
    /// Mean signed error (lookup − truth) where the truth is in the umbra (visibility ≤ 0.02):
    /// the light that leaks into umbrae (`None` without such pixels).
    pub umbra_signed: Option<f64>,
    /// Mean signed error where the truth is lit (visibility ≥ 0.98): negative is darkness on
    /// lit surfaces, acne through the filter (`None` without such pixels).
    pub lit_signed: Option<f64>,
}

/// Soft shadows of both methods for one light (see [`Harness::light_radius`]).
#[derive(Clone, Debug)]
pub struct SoftResult {
    /// The light's radius, metres.
    pub light_radius: f32,
    /// The paraboloid's errors.
    pub paraboloid: SoftMetrics,
    /// The cube's errors.
    pub cube: SoftMetrics,
}

/// The soft-shadow errors of `got` against `truth`, with the seam band `band`.
pub fn soft_metrics(truth: &[Option<f32>], got: &[f32], band: &[bool]) -> SoftMetrics {
    let mut errors = Vec::new();
    let (mut pen, mut pen_band, mut pen_inner) = (Vec::new(), Vec::new(), Vec::new());
    let (mut umbra, mut lit) = (Vec::new(), Vec::new());
    for ((t, g), b) in truth.iter().zip(got).zip(band) {
        let Some(t) = *t else { continue };
        let e = (t - g).abs() as f64;
        errors.push(e);
        if t <= 0.02 {
            umbra.push((g - t) as f64);
        } else if t >= 0.98 {
            lit.push((g - t) as f64);
        } else {
            pen.push(e);
            if *b {
                pen_band.push(e)
            } else {
                pen_inner.push(e)
            }
        }
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let tested = errors.len();
    errors.sort_by(f64::total_cmp);
    let p95 = errors
        .get((tested as f64 * 0.95) as usize)
        .copied()
        .unwrap_or(0.0);
    SoftMetrics {
        mean: mean(&errors).unwrap_or(0.0),
        p95,
        penumbra: mean(&pen).unwrap_or(0.0),
        seam_band: mean(&pen_band),
        interior: mean(&pen_inner),
        tested,
        penumbra_pixels: pen.len(),
        umbra_signed: mean(&umbra),
        lit_signed: mean(&lit),
    }
}

/// Both methods and the truth for one light.
#[derive(Clone, Debug)]
pub struct LightResult {
    /// The light as measured.
    pub light: ShadowLight,
    /// The ray-traced truth per pixel.
    pub truth: Vec<Truth>,
    /// The dual-paraboloid result.
    pub paraboloid: MethodResult,
    /// The cube result (the radial cube, the accuracy reference).
    pub cube: MethodResult,
    /// The engine cube's result ([`ENGINE_CUBE`], same face size), when the harness measures
    /// it ([`Harness::engine_cube`]).
    pub engine_cube: Option<MethodResult>,
    /// The same engine cube read as an engine reads it today, Bevy's point-light lookup with
    /// its default biases ([`engine_default_visibility`]), when the harness measures the
    /// engine cube.
    pub engine_default: Option<MethodResult>,
    /// The paraboloid with a 16-bit atlas ([`dpsm::AtlasDepth::Unorm16`]), the same tiles,
    /// when the harness measures it ([`Harness::atlas16`]).
    pub paraboloid16: Option<MethodResult>,
    /// Soft shadows, when the harness measures them ([`Harness::light_radius`] above 0).
    pub soft: Option<SoftResult>,
}

/// A scene measured at one resolution match.
#[derive(Clone, Debug)]
pub struct Measurement {
    /// Paraboloid tile side.
    pub tile: u32,
    /// Cube face side.
    pub face: u32,
    /// True for equal memory, false for equal worst-case density.
    pub equal_memory: bool,
    /// Per light.
    pub lights: Vec<LightResult>,
}

/// The harness: G-buffer, both shadow methods with one-tap lookups and the default bias, the
/// truth, and the metrics, for a scene and its lights.
pub struct Harness {
    gbuffers: GBufferRenderer,
    /// The paraboloid passes' coverage mode ([`dpsm::Coverage::Auto`] unless set).
    pub coverage: dpsm::Coverage,
    /// The paraboloid tiles' guard band ([`dpsm::ShadowConfig::guard`], 0 unless set).
    pub guard: f32,
    /// The world direction every paraboloid light's front hemisphere is centred on
    /// ([`dpsm::projection::LightFrame::looking`]); `None` keeps the default orientation.
    pub axis: Option<Vec3>,
    /// Above 0: every light is also measured as a sphere of this radius (metres), its soft
    /// shadows through `dpsm_shadow_pcf` with [`SOFT_TAPS`] taps against a ray-traced truth of
    /// [`SOFT_RAYS`]² rays per pixel.
    pub light_radius: f32,
    /// Per light, its paraboloid tile side instead of the `tile` given to [`Harness::measure`]
    /// (which still sets the cube's matched face): for comparisons where lights differ, such as
    /// coverage tiers. `None` gives every light `tile`.
    pub light_tiles: Option<Vec<u32>>,
    /// Also measure the engine cube ([`ENGINE_CUBE`]) at the radial cube's face size, hard
    /// shadows only (false unless set).
    pub engine_cube: bool,
    /// Also measure the paraboloid with a 16-bit atlas, hard shadows only (false unless set).
    pub atlas16: bool,
    /// The shadow test of every lookup, paraboloid and cube ([`dpsm::ShadowTest::TexelRay`],
    /// the library's default, unless set).
    pub test: dpsm::ShadowTest,
}

/// Taps of the soft lookups the harness measures.
pub const SOFT_TAPS: u32 = 32;
/// Rays per side of the soft truth's stratified grid (their square per pixel).
pub const SOFT_RAYS: u32 = 8;

/// The seam band's half-width, in rim texels.
pub const SEAM_BAND_TEXELS: f32 = 4.0;

/// What [`Harness`] sees of a scene: its G-buffer, the ray tracer of its triangles, and each
/// pixel's surface (position, normal; NaN where there is none).
type SceneView = (GBuffer, RayTracer, Vec<(Vec3, Vec3)>);

impl Harness {
    /// The G-buffer of `scene` from its camera, the ray tracer of its triangles, and each
    /// pixel's surface (position, normal; NaN where there is none).
    fn view(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        scene: &Scene,
        gpu_scene: &GpuScene,
        (width, height): (u32, u32),
    ) -> Result<SceneView, AccuracyError> {
        let mut g = self
            .gbuffers
            .render(device, queue, scene, gpu_scene, &scene.camera, width, height)?;
        let tracer = scene.ray_tracer();
        g.cut_mask_holes(&tracer, scene.camera.eye);
        let points = (0..g.position.len())
            .map(|i| g.surface(i).unwrap_or((Vec3::splat(f32::NAN), Vec3::ZERO)))
            .collect();
        Ok((g, tracer, points))
    }

    /// A harness on `device`.
    pub fn new(device: &wgpu::Device) -> Self {
        Self {
            gbuffers: GBufferRenderer::new(device),
            coverage: dpsm::Coverage::Auto,
            guard: 0.0,
            axis: None,
            test: dpsm::ShadowTest::TexelRay,
            light_radius: 0.0,
            light_tiles: None,
            engine_cube: false,
            atlas16: false,
        }
    }

    /// Measures `scene` (its lights, its camera) at `width × height` with paraboloid tiles of
    /// `tile` texels, once per entry of `equal_memory` (true: cube faces at equal memory,
    /// false: at equal worst-case density). Returns the G-buffer and the measurements.
    ///
    /// # Errors
    /// [`AccuracyError`] when the scene is empty or a GPU step fails.
    #[expect(
        clippy::too_many_arguments,
        reason = "the device, the scene, the view and the matches measured are each the caller's"
    )]
    pub fn measure(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        scene: &Scene,
        width: u32,
        height: u32,
        tile: u32,
        equal_memory: &[bool],
    ) -> Result<(GBuffer, Vec<Measurement>), AccuracyError> {
        if scene.lights.is_empty() || scene.objects.is_empty() {
            return Err(AccuracyError::Empty(scene.name.clone()));
        }
        let gpu_scene = GpuScene::upload_shadows(device, queue, scene)?;
        let casters = gpu_scene.casters(scene);
        let (g, tracer, points) = self.view(device, queue, scene, &gpu_scene, (width, height))?;
        let truths: Vec<Vec<Truth>> = scene
            .lights
            .iter()
            .map(|l| tracer.visibility(&points, l.position, l.range))
            .collect();
        let soft_truths: Vec<Vec<Option<f32>>> = if self.light_radius > 0.0 {
            scene
                .lights
                .iter()
                .map(|l| tracer.soft_visibility(&points, l.position, self.light_radius, l.range, SOFT_RAYS))
                .collect()
        } else {
            Vec::new()
        };
        let lights = scene.lights.len() as u32;
        let pixels = g.position.len();
        let mut out = Vec::new();
        for &mem in equal_memory {
            let face = matched_face_size(tile, dpsm::projection::guard_scale(self.guard), mem);
            let tile_of = |i: usize| {
                self.light_tiles
                    .as_ref()
                    .and_then(|t| t.get(i).copied())
                    .unwrap_or(tile)
            };
            let largest = (0..lights as usize).map(tile_of).max().unwrap_or(tile);
            let per_side = ((2.0 * lights as f64).sqrt().ceil() as u32)
                .next_power_of_two()
                .max(2);
            let config = dpsm::ShadowConfig {
                atlas_size: largest * per_side,
                max_lights: lights,
                full_policy: dpsm::FullAtlasPolicy::Error,
                coverage: self.coverage,
                guard: self.guard,
                depth: dpsm::AtlasDepth::Float32,
                exact: dpsm::ExactOptions::default(),
            };
            let mut shadows = ShadowMaps::new(device, queue, config)?;
            let mut shadows16 = if self.atlas16 {
                Some(ShadowMaps::new(
                    device,
                    queue,
                    dpsm::ShadowConfig {
                        depth: dpsm::AtlasDepth::Unorm16,
                        ..config
                    },
                )?)
            } else {
                None
            };
            let mut cubes = CubeShadowMaps::new(device, queue, dpsm::CubeConfig::new(face, lights))?;
            let mut engine = if self.engine_cube {
                Some(CubeShadowMaps::new(
                    device,
                    queue,
                    dpsm::CubeConfig {
                        depth: ENGINE_CUBE,
                        ..dpsm::CubeConfig::new(face, lights)
                    },
                )?)
            } else {
                None
            };
            let settings = dpsm::ShadowSettings {
                test: self.test,
                pcf_taps: 1,
                ..Default::default()
            };
            let mut ids = Vec::new();
            let mut cube_ids = Vec::new();
            for (i, l) in scene.lights.iter().enumerate() {
                let mut light = ShadowLight {
                    settings,
                    ..ShadowLight::new(l.position, l.range, tile_of(i))
                };
                if let Some(axis) = self.axis {
                    light.frame = dpsm::projection::LightFrame::looking(l.position, axis);
                }
                let id = shadows.add_light(light)?;
                // The visibility kernel takes light i as paraboloid slot i and cube slot i; a
                // fresh ShadowMaps hands out slots in order.
                debug_assert_eq!(id.index(), i as u32);
                ids.push(id);
                cube_ids.push(cubes.add_light(light)?);
                if let Some(e) = &mut engine {
                    e.add_light(light)?;
                }
                if let Some(s16) = &mut shadows16 {
                    s16.add_light(light)?;
                }
            }
            let mut encoder = device.create_command_encoder(&Default::default());
            shadows.update(&mut encoder, &casters, dpsm::UpdateOptions::default())?;
            cubes.update(
                &mut encoder,
                &casters,
                dpsm::CubeUpdateOptions {
                    passes: dpsm::CubePasses::SixPasses,
                    ..Default::default()
                },
            )?;
            if let Some(e) = &mut engine {
                e.update(
                    &mut encoder,
                    &casters,
                    dpsm::CubeUpdateOptions {
                        passes: dpsm::CubePasses::SixPasses,
                        ..Default::default()
                    },
                )?;
            }
            if let Some(s16) = &mut shadows16 {
                s16.update(&mut encoder, &casters, dpsm::UpdateOptions::default())?;
            }
            queue.submit([encoder.finish()]);
            let (dp, cube) = hard_visibility(device, queue, &g, lights, &shadows, &cubes)?;
            let engine_vis = match &engine {
                Some(e) => Some(hard_visibility(device, queue, &g, lights, &shadows, e)?.1),
                None => None,
            };
            let engine_default_vis = match &engine {
                Some(e) => Some(engine_default_visibility(device, queue, &g, lights, &shadows, e)?),
                None => None,
            };
            let engine_layers = match &engine {
                Some(e) => Some(read_depths(device, queue, e.texture())?),
                None => None,
            };
            let atlas16 = match &shadows16 {
                Some(s16) => Some((
                    hard_visibility(device, queue, &g, lights, s16, &cubes)?.0,
                    read_depths(device, queue, s16.atlas_texture())?,
                    s16,
                )),
                None => None,
            };
            let soft = if self.light_radius > 0.0 {
                let settings = dpsm::ShadowSettings {
                    test: self.test,
                    pcf_taps: SOFT_TAPS,
                    light_radius: self.light_radius,
                    ..Default::default()
                };
                for (i, id) in ids.iter().enumerate() {
                    let light = ShadowLight {
                        settings,
                        ..*shadows.light(*id).ok_or(ShadowError::UnknownLight(*id))?
                    };
                    shadows.update_light(*id, light)?;
                    cubes.update_light(cube_ids[i], light)?;
                }
                Some(lookup_visibility(
                    device, queue, &g, lights, &shadows, &cubes, true,
                )?)
            } else {
                None
            };
            let atlas = read_depths(device, queue, shadows.atlas_texture())?;
            let layers = read_depths(device, queue, cubes.texture())?;
            let mode = if mem { "memory" } else { "density" };
            let mut results = Vec::new();
            for (li, id) in ids.iter().enumerate() {
                let light = *shadows
                    .light(*id)
                    .ok_or(AccuracyError::Empty(scene.name.clone()))?;
                let truth = truths[li].clone();
                let m = shadows.tiles(*id).map_or(tile, |t| t.size());
                let band = seam_band(&g, &light, m, shadows.guard_scale(), SEAM_BAND_TEXELS);
                let dpv = dp[li * pixels..(li + 1) * pixels].to_vec();
                let cubev = cube[li * pixels..(li + 1) * pixels].to_vec();
                // The engine cube's two readings (dpsm's lookup and the engine default) share its
                // faces, so their depth error is one.
                let engine_depth = match (&engine, &engine_layers) {
                    (Some(e), Some(layers)) => Some(cube_depth_error(&tracer, layers, e, li as u32, &light)),
                    _ => None,
                };
                let engine_result = |label: String, vis: &Option<Vec<f32>>| {
                    let v = vis.as_ref()?[li * pixels..(li + 1) * pixels].to_vec();
                    Some(MethodResult {
                        label,
                        texels: 6 * (face as u64).pow(2),
                        counts: classify(&truth, &v, &band),
                        depth: engine_depth?,
                        visibility: v,
                    })
                };
                results.push(LightResult {
                    light,
                    paraboloid: MethodResult {
                        label: format!(
                            "dual paraboloid M={m} ({})",
                            format!("{:?}", shadows.coverage()).to_lowercase()
                        ),
                        texels: 2 * (m as u64).pow(2),
                        counts: classify(&truth, &dpv, &band),
                        depth: paraboloid_depth_error(
                            &tracer,
                            &atlas,
                            shadows.config().atlas_size,
                            &shadows,
                            *id,
                        ),
                        visibility: dpv,
                    },
                    cube: MethodResult {
                        label: format!("cube N={face} ({mode})"),
                        texels: 6 * (face as u64).pow(2),
                        counts: classify(&truth, &cubev, &band),
                        depth: cube_depth_error(&tracer, &layers, &cubes, li as u32, &light),
                        visibility: cubev,
                    },
                    engine_cube: engine_result(format!("engine cube N={face} ({mode})"), &engine_vis),
                    engine_default: engine_result(
                        format!("engine default N={face} ({mode}, Bevy's biases)"),
                        &engine_default_vis,
                    ),
                    paraboloid16: atlas16.as_ref().map(|(vis, atlas, s16)| {
                        let v = vis[li * pixels..(li + 1) * pixels].to_vec();
                        MethodResult {
                            label: format!(
                                "dual paraboloid M={m} ({}, 16-bit)",
                                format!("{:?}", s16.coverage()).to_lowercase()
                            ),
                            texels: 2 * (m as u64).pow(2),
                            counts: classify(&truth, &v, &band),
                            depth: paraboloid_depth_error(&tracer, atlas, s16.config().atlas_size, s16, *id),
                            visibility: v,
                        }
                    }),
                    soft: soft.as_ref().map(|(sdp, scube)| {
                        let range = li * pixels..(li + 1) * pixels;
                        SoftResult {
                            light_radius: self.light_radius,
                            paraboloid: soft_metrics(&soft_truths[li], &sdp[range.clone()], &band),
                            cube: soft_metrics(&soft_truths[li], &scube[range], &band),
                        }
                    }),
                    truth,
                });
            }
            out.push(Measurement {
                tile,
                face,
                equal_memory: mem,
                lights: results,
            });
        }
        Ok((g, out))
    }
}

/// One spot light measured against the perspective spot map at equal memory
/// ([`Harness::measure_spots`]).
#[derive(Clone, Debug)]
pub struct SpotResult {
    /// The spot as measured (the paraboloid's).
    pub light: ShadowLight,
    /// The ray-traced truth per pixel, untested outside the cone.
    pub truth: Vec<Truth>,
    /// The paraboloid spot: one `tile`² tile zoomed onto the cone.
    pub paraboloid: MethodResult,
    /// The perspective spot map ([`dpsm::SpotShadowMaps`], hardware depth) of the same side.
    pub perspective: MethodResult,
}

impl Harness {
    /// Measures every spot light of `scene` (lights without a cone are skipped) at
    /// `width × height`: its paraboloid tile of side `tile` and a perspective spot map of the
    /// same side (equal memory), hard one-tap lookups with the harness's shadow test, against
    /// the ray-traced truth on the pixels inside the cone (outside it the shadow term is lit
    /// by definition and the cone's falloff is the lighting's). A cone the perspective map
    /// cannot hold ([`dpsm::SpotShadowMaps::MAX_OUTER_ANGLE`]) is narrowed to that angle for
    /// the perspective map only, and its pixels past it count as wrong where the truth
    /// shadows them: what an engine limited to perspective maps would show.
    ///
    /// # Errors
    /// [`AccuracyError`] when the scene has no spot light or objects, or a GPU step fails.
    pub fn measure_spots(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        scene: &Scene,
        (width, height): (u32, u32),
        tile: u32,
    ) -> Result<(GBuffer, Vec<SpotResult>), AccuracyError> {
        let spots: Vec<_> = scene
            .lights
            .iter()
            .filter(|l| l.cone.is_some())
            .copied()
            .collect();
        if spots.is_empty() || scene.objects.is_empty() {
            return Err(AccuracyError::Empty(scene.name.clone()));
        }
        let gpu_scene = GpuScene::upload_shadows(device, queue, scene)?;
        let casters = gpu_scene.casters(scene);
        let (g, tracer, points) = self.view(device, queue, scene, &gpu_scene, (width, height))?;
        let n = spots.len() as u32;
        let per_side = (n as f64).sqrt().ceil() as u32;
        let mut shadows = ShadowMaps::new(
            device,
            queue,
            dpsm::ShadowConfig {
                atlas_size: tile * per_side.next_power_of_two().max(1),
                max_lights: n,
                full_policy: dpsm::FullAtlasPolicy::Error,
                coverage: self.coverage,
                guard: self.guard,
                ..Default::default()
            },
        )?;
        let mut maps = dpsm::SpotShadowMaps::new(device, queue, dpsm::SpotMapConfig::new(tile, n))?;
        let settings = dpsm::ShadowSettings {
            test: self.test,
            pcf_taps: 1,
            ..Default::default()
        };
        let mut lights = Vec::new();
        for l in &spots {
            let light = ShadowLight {
                settings,
                ..l.shadow_light(tile)
            };
            shadows.add_light(light)?;
            let narrowed = match light.kind {
                dpsm::LightKind::Spot { outer_angle } => dpsm::LightKind::Spot {
                    outer_angle: outer_angle.min(dpsm::SpotShadowMaps::MAX_OUTER_ANGLE),
                },
                kind => kind,
            };
            maps.add_light(ShadowLight {
                kind: narrowed,
                ..light
            })?;
            lights.push(light);
        }
        let mut encoder = device.create_command_encoder(&Default::default());
        shadows.update(&mut encoder, &casters, dpsm::UpdateOptions::default())?;
        maps.update(&mut encoder, &casters, dpsm::SpotUpdateOptions::default())?;
        queue.submit([encoder.finish()]);
        let (dp, persp) = visibility(
            device,
            queue,
            &g,
            n,
            (&shadows, Baseline::Spot(&maps)),
            (false, false),
        )?;
        let pixels = g.position.len();
        let no_band = vec![false; pixels];
        let mut out = Vec::new();
        for (i, light) in lights.iter().enumerate() {
            let zoom = light.tile_scale(1.0);
            let truth: Vec<Truth> = tracer
                .visibility(&points, light.frame.position, light.range)
                .into_iter()
                .zip(&points)
                .map(|(t, (p, _))| {
                    if projection::in_cone(light.frame.to_light(*p), zoom) {
                        t
                    } else {
                        Truth::Untested
                    }
                })
                .collect();
            let result = |label: String, v: Vec<f32>| MethodResult {
                label,
                texels: (tile as u64).pow(2),
                counts: classify(&truth, &v, &no_band),
                depth: DepthError::default(),
                visibility: v,
            };
            let range = i * pixels..(i + 1) * pixels;
            out.push(SpotResult {
                light: *light,
                paraboloid: result(format!("paraboloid spot M={tile}"), dp[range.clone()].to_vec()),
                perspective: result(format!("perspective spot N={tile}"), persp[range].to_vec()),
                truth,
            });
        }
        Ok((g, out))
    }
}
