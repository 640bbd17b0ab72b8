//! Vertex pulling for the exact coverage passes ([`crate::coverage`]): a caster's vertex and
//! index buffers bound as read-only storage, the per-caster parameters that say where its
//! triangles are, and the draw of `3 × triangles` vertices without vertex buffers.

use std::collections::HashMap;
use std::mem::size_of;
use std::ops::Range;

use crate::caster::{check_caster, Caster};
use crate::gpu::UniformArray;

/// WGSL of [`GpuPullParams`] and the pulling functions (`shaders/vertex_pull.wgsl`).
pub(crate) const PULL_WGSL: &str = include_str!("../shaders/vertex_pull.wgsl");

/// Per caster uniform of the exact passes; matches `DpsmPullParams`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuPullParams {
    /// Model-to-world matrix, column-major.
    pub model: [[f32; 4]; 4],
    /// First element of the range: an index relative to the bound index words, or a vertex.
    pub first: u32,
    /// Triangles in the range.
    pub triangles: u32,
    /// 0 non-indexed, 1 `Uint16`, 2 `Uint32`.
    pub index_format: u32,
    /// Added to every index.
    pub base_vertex: i32,
    /// Word of the bound vertex buffer where vertex 0's position starts.
    pub vertex_word: u32,
    /// Vertex stride in words.
    pub stride_words: u32,
    /// 0 `Float32x3`, 1 `Float32x4`, 2 `Float16x4`.
    pub position_format: u32,
    /// Padding to 96 bytes.
    pub _pad: u32,
}

/// A storage window on a buffer: the buffer, the byte offset and the size bound.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
struct Window {
    buffer: wgpu::Buffer,
    offset: u64,
    size: u64,
}

impl Window {
    /// The window that holds `slice`: the whole buffer where it fits the binding limit, else
    /// from the slice's start rounded down to the offset alignment. `Err` says what to do.
    fn of(slice: &wgpu::BufferSlice<'_>, limits: &wgpu::Limits, what: &str) -> Result<Self, String> {
        let buffer = slice.buffer();
        if !buffer.usage().contains(wgpu::BufferUsages::STORAGE) {
            return Err(format!(
                "its {what} buffer lacks BufferUsages::STORAGE, which exact coverage reads it \
                 through; create the buffer with STORAGE, or use Coverage::Raster"
            ));
        }
        let limit = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size) & !3;
        let (offset, size) = if buffer.size() <= limit {
            (0, buffer.size() & !3)
        } else {
            let align = limits.min_storage_buffer_offset_alignment as u64;
            let offset = slice.offset() / align * align;
            (offset, (buffer.size() - offset).min(limit) & !3)
        };
        if slice.offset() + slice.size() > offset + size {
            return Err(format!(
                "its {what} slice (bytes {}..{}) does not fit one storage binding of {limit} \
                 bytes (the device's max_storage_buffer_binding_size), or the buffer's size is \
                 not a multiple of 4; split the caster, or use Coverage::Raster",
                slice.offset(),
                slice.offset() + slice.size()
            ));
        }
        Ok(Self {
            buffer: buffer.clone(),
            offset,
            size,
        })
    }

    fn binding(&self) -> wgpu::BindingResource<'_> {
        wgpu::BindingResource::Buffer(wgpu::BufferBinding {
            buffer: &self.buffer,
            offset: self.offset,
            size: wgpu::BufferSize::new(self.size),
        })
    }
}

/// The geometry bind group of a caster: its vertex window and its index window (the vertex
/// window again for a non-indexed caster).
type GeometryKey = (Window, Window);

/// The parameters of caster `c` whose buffers are bound as `vertices` and `indices`.
fn pull_params(c: &Caster, vertices: &Window, indices: &Window) -> GpuPullParams {
    let (first, index_format, base_vertex) = match &c.indices {
        Some(ix) => {
            let size = match ix.format {
                wgpu::IndexFormat::Uint16 => 2,
                wgpu::IndexFormat::Uint32 => 4,
            };
            let first = (ix.buffer.offset() - indices.offset) / size + c.range.start as u64;
            let format = if size == 2 { 1 } else { 2 };
            (first as u32, format, ix.base_vertex)
        }
        None => (c.range.start, 0, 0),
    };
    let position_format = match c.position.format {
        wgpu::VertexFormat::Float32x4 => 1,
        wgpu::VertexFormat::Float16x4 => 2,
        _ => 0,
    };
    GpuPullParams {
        model: c.model.to_cols_array_2d(),
        first,
        triangles: c.range.len() as u32 / 3,
        index_format,
        base_vertex,
        vertex_word: ((c.vertices.offset() - vertices.offset + c.position.offset) / 4) as u32,
        stride_words: (c.position.stride / 4) as u32,
        position_format,
        _pad: 0,
    }
}

/// A pass that pulls casters' triangles: one pipeline (no vertex buffers, so none per position
/// layout), the per-caster parameters (group 1, dynamic offset) and a geometry bind group per
/// distinct buffer pair (group 2), kept while consecutive frames use it.
pub(crate) struct PullPass {
    params_layout: wgpu::BindGroupLayout,
    geometry_layout: wgpu::BindGroupLayout,
    pipeline: wgpu::RenderPipeline,
    params: UniformArray,
    geometry: HashMap<GeometryKey, wgpu::BindGroup>,
    /// Per caster of the last prepare: its geometry key and its triangles.
    draws: Vec<(GeometryKey, u32)>,
}

impl PullPass {
    /// A pass of shader `wgsl` (entry points `vs_main`, `fs_main`, groups: 0 `map_layout`,
    /// 1 the pull parameters, 2 the geometry) into `format` depth targets.
    ///
    /// # Errors
    /// The message of a validation error from wgpu (the shader or the pipeline), caught in an
    /// error scope.
    pub(crate) fn new(
        device: &wgpu::Device,
        label: &'static str,
        wgsl: String,
        format: wgpu::TextureFormat,
        map_layout: &wgpu::BindGroupLayout,
    ) -> Result<Self, String> {
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let params_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(size_of::<GpuPullParams>() as u64),
                },
                count: None,
            }],
        });
        let geometry_layout = crate::coverage::geometry_layout(device);
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[Some(map_layout), Some(&params_layout), Some(&geometry_layout)],
            immediate_size: 0,
        });
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(wgsl.into()),
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(label),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            // The covering triangles face either way.
            primitive: wgpu::PrimitiveState {
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::LessEqual),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[],
            }),
            multiview_mask: None,
            cache: None,
        });
        let params = UniformArray::new(
            device,
            &params_layout,
            size_of::<GpuPullParams>() as u64,
            64,
            label,
        );
        if let Some(Some(e)) = crate::gpu::poll_ready(scope.pop()) {
            return Err(e.to_string());
        }
        Ok(Self {
            params_layout,
            geometry_layout,
            pipeline,
            params,
            geometry: HashMap::new(),
            draws: Vec::new(),
        })
    }

    /// Checks `casters` (as the raster pass does, plus what storage binding needs), uploads
    /// their parameters and makes the geometry bind groups they need; call once per frame
    /// before [`Self::draw`]. `Err((index, reason))` for the first caster that cannot be
    /// drawn; nothing is uploaded then.
    pub(crate) fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        casters: &[Caster],
    ) -> Result<(), (usize, String)> {
        let limits = device.limits();
        crate::caster::check_record_count(casters.len(), &limits, self.params.stride)?;
        let mut records = Vec::with_capacity(casters.len());
        let mut draws = Vec::with_capacity(casters.len());
        for (i, c) in casters.iter().enumerate() {
            check_caster(c, &limits).map_err(|r| (i, r))?;
            let vertices = Window::of(&c.vertices, &limits, "vertex").map_err(|r| (i, r))?;
            let indices = match &c.indices {
                Some(ix) => Window::of(&ix.buffer, &limits, "index").map_err(|r| (i, r))?,
                None => vertices.clone(),
            };
            records.push(pull_params(c, &vertices, &indices));
            draws.push(((vertices, indices), c.range.len() as u32 / 3));
        }
        self.params
            .reserve(device, &self.params_layout, casters.len() as u64);
        self.params.write(queue, &records);
        // Keep the bind groups this frame uses; drop the others (and their buffers).
        let mut geometry = HashMap::with_capacity(draws.len().min(64));
        for (key, _) in &draws {
            if geometry.contains_key(key) {
                continue;
            }
            let group = self.geometry.remove(key).unwrap_or_else(|| {
                device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("dpsm exact coverage geometry"),
                    layout: &self.geometry_layout,
                    entries: &[
                        wgpu::BindGroupEntry {
                            binding: 0,
                            resource: key.0.binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 1,
                            resource: key.1.binding(),
                        },
                    ],
                })
            });
            geometry.insert(key.clone(), group);
        }
        self.geometry = geometry;
        self.draws = draws;
        Ok(())
    }

    /// Draws caster `i` of the last [`Self::prepare`] once per instance of `instances`;
    /// returns the triangles submitted. `bound` remembers which geometry group is bound.
    pub(crate) fn draw(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        bound: &mut Option<usize>,
        i: usize,
        instances: Range<u32>,
    ) -> u64 {
        let (key, triangles) = &self.draws[i];
        if *triangles == 0 || instances.is_empty() {
            return 0;
        }
        if bound.is_none() {
            pass.set_pipeline(&self.pipeline);
        }
        let same = bound.is_some_and(|b| self.draws[b].0 == *key);
        if !same {
            // prepare() made a group for every key it recorded.
            pass.set_bind_group(2, &self.geometry[key], &[]);
        }
        *bound = Some(i);
        pass.set_bind_group(1, &self.params.bind_group, &[self.params.offset(i)]);
        pass.draw(0..3 * triangles, instances.clone());
        *triangles as u64 * instances.len() as u64
    }
}
