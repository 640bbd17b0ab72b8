//! The paraboloid raster pass taken apart, for `bench_report`'s limit section: the library's own
//! pass WGSL (`dpsm::wgsl::compose_pass("dpsm::pass::shadow")`) in pipelines that differ in one
//! stage each, drawing every caster of one light into both tiles of a two-tile target, culling
//! off. What each variant drops is what that stage costs.

use dpsm::{Caster, LightFrame};
use glam::Vec3;

/// Which stage differs from the library's raster pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// The library's pass: `fs_main` writes the exact radial depth, the ray through the texel
    /// centre against the plane spanned by the screen derivatives of the interpolated position.
    Library,
    /// `frag_depth` from the interpolated position's length (no derivatives, no ray).
    Length,
    /// A fragment shader that writes nothing: the depth is the vertex stage's (radial depth
    /// interpolated linearly in screen space, approximate), so early depth testing stays on.
    EmptyFragment,
    /// No fragment stage at all: the lower bound of the raster stages.
    NoFragment,
}

impl Stage {
    /// A few words for the table.
    pub fn describe(self) -> &'static str {
        match self {
            Stage::Library => "the raster pass as shipped (frag_depth, ray against the derivatives' plane)",
            Stage::Length => "frag_depth = interpolated length (no derivatives)",
            Stage::EmptyFragment => "a fragment shader writing nothing (vertex depth, early Z)",
            Stage::NoFragment => "no fragment stage (vertex depth, early Z)",
        }
    }

    /// The `--json` method name.
    pub fn key(self) -> &'static str {
        match self {
            Stage::Library => "dp-raster-variant-shipped",
            Stage::Length => "dp-raster-variant-length",
            Stage::EmptyFragment => "dp-raster-variant-empty-fs",
            Stage::NoFragment => "dp-raster-variant-no-fs",
        }
    }
}

/// Entry points added to the library's pass: the vertex stage with a real depth (for the
/// variants without `frag_depth`) and the two cheaper fragment stages.
const EXTRA_WGSL: &str = r#"
@vertex
fn vs_depth(@location(0) position: vec4<f32>) -> ShadowVsOut {
    var out = shadow_vertex(position);
    out.clip.z = dpsm_radial_depth(length(out.local), pass_params.range) * out.clip.w;
    return out;
}

@fragment
fn fs_length(in: ShadowFsIn) -> @builtin(frag_depth) f32 {
    return dpsm_radial_depth(length(in.local), pass_params.range);
}

@fragment
fn fs_nothing() {}
"#;

/// One variant, ready to draw one light's casters.
pub struct RasterVariant {
    /// A pipeline per caster position layout, as the library keeps them.
    pipelines: std::collections::HashMap<dpsm::PositionAttribute, wgpu::RenderPipeline>,
    hemispheres: wgpu::BindGroup,
    casters: wgpu::BindGroup,
    stride: u64,
    order: Vec<usize>,
    tile: u32,
    target: wgpu::TextureView,
}

impl RasterVariant {
    /// The variant `stage` for the light at `light` (range `range`, default orientation) over
    /// `casters`, into a `2 tile × tile` target; `front_to_back` draws the casters nearest
    /// first (by bounding-sphere centre), else in the scene's order.
    pub fn new(
        device: &wgpu::Device,
        stage: Stage,
        front_to_back: bool,
        casters: &[Caster],
        (light, range): (Vec3, f32),
        tile: u32,
    ) -> Result<Self, Box<dyn std::error::Error>> {
        use wgpu::util::DeviceExt;
        let wgsl = dpsm::wgsl::compose_pass("dpsm::pass::shadow")? + EXTRA_WGSL;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("bench raster variant"),
            source: wgpu::ShaderSource::Wgsl(wgsl.into()),
        });
        let align = device.limits().min_uniform_buffer_offset_alignment as u64;
        let uniform = |size: u64| wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: true,
                min_binding_size: wgpu::BufferSize::new(size),
            },
            count: None,
        };
        // DpsmHemisphereParams (64 bytes) and DpsmCasterParams (a matrix and a u32: 80).
        let (hemi_size, caster_size) = (64u64, 80u64);
        let layouts = [hemi_size, caster_size].map(|size| {
            device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: None,
                entries: &[uniform(size)],
            })
        });
        let stride = 80u64.div_ceil(align) * align;
        let frame = LightFrame::new(light);
        let q = frame.orientation;
        let mut hemi_bytes = vec![0u8; 2 * stride as usize];
        for h in 0..2u32 {
            let mut record = [0u32; 16];
            let floats = [
                light.x,
                light.y,
                light.z,
                range,
                q.x,
                q.y,
                q.z,
                q.w,
                (h * tile) as f32,
                0.0,
                tile as f32,
                1.0,
            ];
            for (slot, f) in record.iter_mut().zip(floats) {
                *slot = f.to_bits();
            }
            record[12] = h;
            let at = (h as u64 * stride) as usize;
            hemi_bytes[at..at + 64].copy_from_slice(bytemuck::cast_slice(&record));
        }
        let mut caster_bytes = vec![0u8; stride as usize * casters.len().max(1)];
        for (i, c) in casters.iter().enumerate() {
            let at = i * stride as usize;
            caster_bytes[at..at + 64].copy_from_slice(bytemuck::cast_slice(&c.model.to_cols_array()));
        }
        let buffer = |bytes: &[u8]| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents: bytes,
                usage: wgpu::BufferUsages::UNIFORM,
            })
        };
        let (hemi_buffer, caster_buffer) = (buffer(&hemi_bytes), buffer(&caster_bytes));
        let bind = |layout: &wgpu::BindGroupLayout, buffer: &wgpu::Buffer, size: u64| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer,
                        offset: 0,
                        size: wgpu::BufferSize::new(size),
                    }),
                }],
            })
        };
        let hemispheres = bind(&layouts[0], &hemi_buffer, hemi_size);
        let caster_group = bind(&layouts[1], &caster_buffer, caster_size);
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &[Some(&layouts[0]), Some(&layouts[1])],
            immediate_size: 0,
        });
        let (vertex_entry, fragment_entry) = match stage {
            Stage::Library => ("vs_main", Some("fs_main")),
            Stage::Length => ("vs_main", Some("fs_length")),
            Stage::EmptyFragment => ("vs_depth", Some("fs_nothing")),
            Stage::NoFragment => ("vs_depth", None),
        };
        let pipeline = |attr: dpsm::PositionAttribute| {
            let attributes = [wgpu::VertexAttribute {
                format: attr.format,
                offset: attr.offset,
                shader_location: 0,
            }];
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("bench raster variant"),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some(vertex_entry),
                    compilation_options: Default::default(),
                    buffers: &[Some(wgpu::VertexBufferLayout {
                        array_stride: attr.stride,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &attributes,
                    })],
                },
                primitive: wgpu::PrimitiveState {
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: dpsm::ShadowMaps::ATLAS_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::LessEqual),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: fragment_entry.map(|entry| wgpu::FragmentState {
                    module: &module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    targets: &[],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let mut pipelines = std::collections::HashMap::new();
        for c in casters {
            pipelines
                .entry(c.position)
                .or_insert_with(|| pipeline(c.position));
        }
        let target = dpsm_bench::gpu::target_texture(
            device,
            "bench raster variant target",
            (2 * tile, tile),
            dpsm::ShadowMaps::ATLAS_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        )
        .create_view(&Default::default());
        let mut order: Vec<usize> = (0..casters.len()).collect();
        if front_to_back {
            let distance = |c: &Caster| {
                let centre = c.bounds.map_or(Vec3::ZERO, |b| b.center);
                c.model.transform_point3(centre).distance(light)
            };
            order.sort_by(|&a, &b| distance(&casters[a]).total_cmp(&distance(&casters[b])));
        }
        Ok(Self {
            pipelines,
            hemispheres,
            casters: caster_group,
            stride,
            order,
            tile,
            target,
        })
    }

    /// Both tiles, every caster, counted by `counters` where given; returns the draws.
    pub fn render(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        counters: Option<&dpsm::WorkCounters>,
    ) -> u32 {
        let mut pass = crate::depth_pass(encoder, &self.target, "bench raster variant");
        let counted = counters.is_some_and(|c| c.begin_render(&mut pass));
        let mut draws = 0;
        let mut bound = None;
        for h in 0..2u32 {
            let t = self.tile as f32;
            pass.set_viewport(h as f32 * t, 0.0, t, t, 0.0, 1.0);
            pass.set_bind_group(0, &self.hemispheres, &[(h as u64 * self.stride) as u32]);
            for &i in &self.order {
                let c = &casters[i];
                if bound != Some(c.position) {
                    pass.set_pipeline(&self.pipelines[&c.position]);
                    bound = Some(c.position);
                }
                pass.set_bind_group(1, &self.casters, &[(i as u64 * self.stride) as u32]);
                crate::draw_caster(&mut pass, c);
                draws += 1;
            }
        }
        if counted {
            pass.end_pipeline_statistics_query();
        }
        draws
    }
}
