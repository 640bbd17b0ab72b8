//! Bind-group helpers the passes share: a uniform array bound with dynamic offsets, the
//! sampling group of a shadow method, the depth passes' layouts, and polling an error scope.

use std::mem::size_of;

/// A growable uniform buffer of fixed-size records at the device's dynamic-offset alignment,
/// with its bind group (binding 0 of a layout with one dynamic-offset uniform entry of the
/// record's size): write every record of a pass at once, then bind record `i` with
/// [`Self::offset`]. Every dpsm depth pass keeps its per-map and per-caster uniforms in one.
pub struct UniformArray {
    pub(crate) buffer: wgpu::Buffer,
    pub(crate) bind_group: wgpu::BindGroup,
    capacity: u64,
    pub(crate) stride: u64,
    record: u64,
    label: &'static str,
}

impl UniformArray {
    /// An array of `capacity` records of `record` bytes (at least one), bound through
    /// `layout`, labelled `label`.
    pub fn new(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        record: u64,
        capacity: u64,
        label: &'static str,
    ) -> Self {
        let align = device.limits().min_uniform_buffer_offset_alignment as u64;
        let stride = record.div_ceil(align) * align;
        let capacity = capacity.max(1);
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: stride * capacity,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &buffer,
                    offset: 0,
                    size: wgpu::BufferSize::new(record),
                }),
            }],
        });
        Self {
            buffer,
            bind_group,
            capacity,
            stride,
            record,
            label,
        }
    }

    /// The buffer.
    pub fn buffer(&self) -> &wgpu::Buffer {
        &self.buffer
    }

    /// The bind group (binding 0: one record, at a dynamic offset).
    pub fn bind_group(&self) -> &wgpu::BindGroup {
        &self.bind_group
    }

    /// Bytes from one record to the next (the record size rounded up to the device's
    /// `min_uniform_buffer_offset_alignment`).
    pub fn stride(&self) -> u64 {
        self.stride
    }

    /// Makes room for `count` records (contents are rewritten every frame, so none are kept).
    pub fn reserve(&mut self, device: &wgpu::Device, layout: &wgpu::BindGroupLayout, count: u64) {
        if count > self.capacity {
            *self = Self::new(device, layout, self.record, count.next_power_of_two(), self.label);
        }
    }

    /// Writes `records` packed at the array stride (each `T` at most the record size).
    pub fn write<T: bytemuck::Pod>(&self, queue: &wgpu::Queue, records: &[T]) {
        if records.is_empty() {
            return;
        }
        let mut bytes = vec![0u8; self.stride as usize * records.len()];
        for (i, r) in records.iter().enumerate() {
            let at = i * self.stride as usize;
            bytes[at..at + size_of::<T>()].copy_from_slice(bytemuck::bytes_of(r));
        }
        queue.write_buffer(&self.buffer, 0, &bytes);
    }

    /// The dynamic offset of record `i`.
    pub fn offset(&self, i: usize) -> u32 {
        // Callers check that their record count fits max_buffer_size and 4 GiB, so it fits u32.
        (i as u64 * self.stride) as u32
    }
}

/// What a shadow method hands a lighting shader (fragment and compute stages): a depth
/// texture view, a filtering comparison sampler (`LessEqual`, clamped) and a read-only storage
/// buffer of light records, created here and zeroed (a zero record is a free slot). Shared by
/// the paraboloid atlas and the cube baseline so both are bound the same way; the ready bind
/// group has them at bindings 0, 1, 2, and [`sampling_layout_entries`] /
/// [`SamplingGroup::entries`] put them at any three consecutive bindings of an engine's group.
pub(crate) struct SamplingGroup {
    pub(crate) layout: wgpu::BindGroupLayout,
    pub(crate) bind_group: wgpu::BindGroup,
    pub(crate) lights: wgpu::Buffer,
    sampler: wgpu::Sampler,
}

/// The stages the library's own sampling layouts are visible to.
pub(crate) const SAMPLING_STAGES: wgpu::ShaderStages =
    wgpu::ShaderStages::FRAGMENT.union(wgpu::ShaderStages::COMPUTE);

/// The three layout entries of a shadow method's sampling resources at `first .. first + 3`
/// (bindings past `u32::MAX` saturate there; wgpu rejects such a layout): the depth texture of `dimension`, the comparison
/// sampler, the light records of `record` bytes each.
pub(crate) fn sampling_layout_entries(
    dimension: wgpu::TextureViewDimension,
    record: u64,
    first: u32,
    visibility: wgpu::ShaderStages,
) -> [wgpu::BindGroupLayoutEntry; 3] {
    [
        wgpu::BindGroupLayoutEntry {
            binding: first,
            visibility,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Depth,
                view_dimension: dimension,
                multisampled: false,
            },
            count: None,
        },
        wgpu::BindGroupLayoutEntry {
            binding: first.saturating_add(1),
            visibility,
            ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
            count: None,
        },
        wgpu::BindGroupLayoutEntry {
            binding: first.saturating_add(2),
            visibility,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: true },
                has_dynamic_offset: false,
                min_binding_size: wgpu::BufferSize::new(record),
            },
            count: None,
        },
    ]
}

impl SamplingGroup {
    /// The light records (`slots` of `record` bytes, zeroed), a linear comparison sampler of
    /// `compare` (reference against texel) and the bind group of them and `view`.
    #[expect(
        clippy::too_many_arguments,
        reason = "an internal pass entry takes each resource one update records with; bundling them would only rename the arguments"
    )]
    pub(crate) fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        label: &str,
        dimension: wgpu::TextureViewDimension,
        view: &wgpu::TextureView,
        slots: u32,
        record: u64,
        compare: wgpu::CompareFunction,
    ) -> Self {
        let bytes = slots as u64 * record;
        let lights = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: bytes,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        queue.write_buffer(&lights, 0, &vec![0u8; bytes as usize]);
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some(label),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            address_mode_w: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(compare),
            ..Default::default()
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &sampling_layout_entries(dimension, record, 0, SAMPLING_STAGES),
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout: &layout,
            entries: &sampling_entries(view, &sampler, &lights, 0),
        });
        Self {
            layout,
            bind_group,
            lights,
            sampler,
        }
    }

    /// The bind group entries at `first .. first + 3` for the texture `view`.
    pub(crate) fn entries<'a>(
        &'a self,
        view: &'a wgpu::TextureView,
        first: u32,
    ) -> [wgpu::BindGroupEntry<'a>; 3] {
        sampling_entries(view, &self.sampler, &self.lights, first)
    }
}

fn sampling_entries<'a>(
    view: &'a wgpu::TextureView,
    sampler: &'a wgpu::Sampler,
    lights: &'a wgpu::Buffer,
    first: u32,
) -> [wgpu::BindGroupEntry<'a>; 3] {
    [
        wgpu::BindGroupEntry {
            binding: first,
            resource: wgpu::BindingResource::TextureView(view),
        },
        wgpu::BindGroupEntry {
            binding: first.saturating_add(1),
            resource: wgpu::BindingResource::Sampler(sampler),
        },
        wgpu::BindGroupEntry {
            binding: first.saturating_add(2),
            resource: lights.as_entire_binding(),
        },
    ]
}

/// The layout and pipeline layout of a depth pass whose groups 0 (per map) and 1 (per caster)
/// are each one uniform buffer bound with a dynamic offset.
pub(crate) fn depth_pass_layouts(
    device: &wgpu::Device,
    label: &str,
) -> (wgpu::BindGroupLayout, wgpu::PipelineLayout) {
    let uniforms = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: true,
                min_binding_size: None,
            },
            count: None,
        }],
    });
    let pipeline = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &[Some(&uniforms), Some(&uniforms)],
        immediate_size: 0,
    });
    (uniforms, pipeline)
}

/// Runs `make` inside a validation and an out-of-memory error scope, so that what wgpu rejects
/// while making resources and pipelines comes back as an error instead of reaching the
/// device's error handler (which panics by default).
pub(crate) fn scoped<T>(device: &wgpu::Device, make: impl FnOnce() -> T) -> Result<T, wgpu::Error> {
    let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let value = make();
    let rejected = poll_ready(validation.pop()).flatten();
    let out_of_memory = poll_ready(oom.pop()).flatten();
    match rejected.or(out_of_memory) {
        Some(e) => Err(e),
        None => Ok(value),
    }
}

/// Polls `future` once with a no-op waker: `Some` of its output if it is ready. wgpu's
/// native backends resolve `pop_error_scope` at once, so the library can read an error scope
/// without an executor; `None` means the backend (WebGPU) would need one.
pub(crate) fn poll_ready<T>(future: impl std::future::Future<Output = T>) -> Option<T> {
    let mut future = std::pin::pin!(future);
    let mut cx = std::task::Context::from_waker(std::task::Waker::noop());
    match future.as_mut().poll(&mut cx) {
        std::task::Poll::Ready(v) => Some(v),
        std::task::Poll::Pending => None,
    }
}

/// A depth-only render pass over the shadow atlas `view`: it loads the atlas when `load`,
/// else clears it to depth 1, timed by `timestamp_writes` and counted by `counters` where given.
/// Every paraboloid update draws through one.
pub(crate) fn atlas_pass<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    view: &wgpu::TextureView,
    label: &str,
    load: bool,
    (timestamp_writes, counters): crate::counters::Instrument<'_>,
) -> crate::counters::CountedRender<'e> {
    let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some(label),
        color_attachments: &[],
        depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
            view,
            depth_ops: Some(wgpu::Operations {
                load: if load {
                    wgpu::LoadOp::Load
                } else {
                    wgpu::LoadOp::Clear(1.0)
                },
                store: wgpu::StoreOp::Store,
            }),
            stencil_ops: None,
        }),
        timestamp_writes,
        occlusion_query_set: None,
        multiview_mask: None,
    });
    crate::counters::render(pass, counters)
}

/// Writes depth 1 over each of `tiles` with `tile_clear` (a full-viewport triangle at depth 1,
/// compare Always), then makes the whole `atlas_size`² atlas the viewport again: what a cached
/// update does before it redraws those tiles in a pass that loads the atlas.
pub(crate) fn clear_tiles(
    pass: &mut wgpu::RenderPass<'_>,
    tile_clear: &wgpu::RenderPipeline,
    tiles: &[crate::atlas::TileRect],
    atlas_size: u32,
) {
    if tiles.is_empty() {
        return;
    }
    pass.set_pipeline(tile_clear);
    for t in tiles {
        pass.set_viewport(t.x as f32, t.y as f32, t.size as f32, t.size as f32, 0.0, 1.0);
        pass.set_scissor_rect(t.x, t.y, t.size, t.size);
        pass.draw(0..3, 0..1);
    }
    pass.set_viewport(0.0, 0.0, atlas_size as f32, atlas_size as f32, 0.0, 1.0);
    pass.set_scissor_rect(0, 0, atlas_size, atlas_size);
}

/// A storage-buffer layout entry at `binding`, visible to `visibility`.
pub(crate) fn storage_entry(
    binding: u32,
    read_only: bool,
    visibility: wgpu::ShaderStages,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}
/// A depth-only pipeline that writes depth 1 over the viewport (`shaders/pass/tile_clear.wgsl`).
pub(crate) fn tile_clear_pipeline(
    device: &wgpu::Device,
    format: wgpu::TextureFormat,
) -> wgpu::RenderPipeline {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("dpsm tile clear"),
        source: wgpu::ShaderSource::Wgsl(crate::wgsl::pass("dpsm::pass::tile_clear").into()),
    });
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("dpsm tile clear"),
        bind_group_layouts: &[],
        immediate_size: 0,
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("dpsm tile clear"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: Default::default(),
        depth_stencil: Some(wgpu::DepthStencilState {
            format,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Always),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: None,
        multiview_mask: None,
        cache: None,
    })
}
