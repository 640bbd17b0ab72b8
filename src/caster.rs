//! What the engine hands the depth passes: its own vertex and index buffers, where the position
//! is, the model matrix and bounds. Shared by the paraboloid pass ([`crate::shadow`]) and the
//! cubemap baseline ([`crate::cubemap`]), so both draw exactly the same triangles.

use std::ops::Range;

use crate::errors::CasterProblem;
use glam::{Mat4, Vec3, Vec4};

/// A sphere in a caster's model space, used to skip casters out of a light's reach.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundingSphere {
    /// Centre, model space.
    pub center: Vec3,
    /// Radius, model-space units.
    pub radius: f32,
}

impl BoundingSphere {
    /// A sphere around `points` (centre of their box, radius to the farthest point); `None`
    /// for no points or non-finite ones.
    pub fn from_points(points: impl IntoIterator<Item = Vec3> + Clone) -> Option<Self> {
        let mut min = Vec3::splat(f32::INFINITY);
        let mut max = Vec3::splat(f32::NEG_INFINITY);
        for p in points.clone() {
            if !p.is_finite() {
                return None;
            }
            min = min.min(p);
            max = max.max(p);
        }
        if min.x > max.x {
            return None;
        }
        let center = (min + max) * 0.5;
        let radius = points
            .into_iter()
            .map(|p| p.distance(center))
            .fold(0.0f32, f32::max);
        Some(Self { center, radius })
    }
}

/// Where the position attribute lives in a caster's vertex buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PositionAttribute {
    /// `Float32x3`, `Float32x4` (w ignored) or `Float16x4` (w ignored).
    pub format: wgpu::VertexFormat,
    /// Byte offset of the position inside one vertex.
    pub offset: u64,
    /// Bytes from one vertex to the next.
    pub stride: u64,
}

impl PositionAttribute {
    /// Tightly packed `Float32x3` positions.
    pub const PACKED_F32X3: Self = Self {
        format: wgpu::VertexFormat::Float32x3,
        offset: 0,
        stride: 12,
    };
}

/// The index buffer of an indexed caster.
#[derive(Clone, Copy, Debug)]
pub struct CasterIndices<'a> {
    /// The indices (a slice of the engine's index buffer).
    pub buffer: wgpu::BufferSlice<'a>,
    /// `Uint16` or `Uint32`.
    pub format: wgpu::IndexFormat,
    /// Added to every index.
    pub base_vertex: i32,
}

/// One draw of an engine's geometry into the shadow atlas.
#[derive(Clone, Debug)]
pub struct Caster<'a> {
    /// The vertex buffer (a slice of the engine's buffer).
    pub vertices: wgpu::BufferSlice<'a>,
    /// Where the position is in each vertex.
    pub position: PositionAttribute,
    /// The index buffer, or `None` for a non-indexed draw.
    pub indices: Option<CasterIndices<'a>>,
    /// Index range (indexed) or vertex range (non-indexed) to draw, as triangle lists.
    pub range: Range<u32>,
    /// Model-to-world matrix.
    pub model: Mat4,
    /// Bounds in model space; `None` draws the caster for every light and hemisphere.
    pub bounds: Option<BoundingSphere>,
    /// Whether the caster moves or changes between updates. For
    /// [`crate::ShadowMaps::render_cached`]: a light that a dynamic caster reaches (now, or at
    /// its last update) is redrawn every update; one that only static casters reach is redrawn
    /// only when it changes. [`crate::ShadowMaps::render`] and
    /// [`crate::ShadowMaps::render_instanced`] draw everything, but remember which lights a
    /// dynamic caster reached for the next cached update.
    pub dynamic: bool,
}

/// Per caster uniform of the shadow pass; matches `DpsmCasterParams`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuCasterParams {
    /// Model-to-world matrix, column-major.
    pub model: [[f32; 4]; 4],
    /// The caster's first entry in the instanced pass's instance maps (0 elsewhere).
    pub base: u32,
    /// Padding to 80 bytes.
    pub _pad: [u32; 3],
}

/// Checks one caster against the device's `limits`; `Err` says what is wrong and what to do.
pub(crate) fn check_caster(c: &Caster, limits: &wgpu::Limits) -> Result<(), CasterProblem> {
    let size = match c.position.format {
        wgpu::VertexFormat::Float32x3 => 12,
        wgpu::VertexFormat::Float32x4 => 16,
        wgpu::VertexFormat::Float16x4 => 8,
        f => return Err(CasterProblem::PositionFormat(f)),
    };
    let (offset, stride) = (c.position.offset, c.position.stride);
    if stride == 0 || offset.checked_add(size).is_none_or(|end| end > stride) {
        return Err(CasterProblem::PositionOutsideStride { offset, size, stride });
    }
    if stride > limits.max_vertex_buffer_array_stride as u64 {
        return Err(CasterProblem::StrideOverLimit {
            stride,
            limit: limits.max_vertex_buffer_array_stride,
        });
    }
    if !stride.is_multiple_of(4) || !offset.is_multiple_of(4) || !c.vertices.offset().is_multiple_of(4) {
        return Err(CasterProblem::Misaligned);
    }
    if !c.model.is_finite() {
        return Err(CasterProblem::Model);
    }
    if let Some(b) = c.bounds {
        if !(b.center.is_finite() && b.radius.is_finite() && b.radius >= 0.0) {
            return Err(CasterProblem::Bounds(b));
        }
    }
    if c.range.start > c.range.end {
        return Err(CasterProblem::RangeReversed(c.range.clone()));
    }
    match &c.indices {
        Some(ix) => {
            let index_size = match ix.format {
                wgpu::IndexFormat::Uint16 => 2,
                wgpu::IndexFormat::Uint32 => 4,
            };
            if !ix.buffer.offset().is_multiple_of(index_size) {
                return Err(CasterProblem::IndexOffset(index_size));
            }
            if c.range.end as u64 * index_size > ix.buffer.size() {
                return Err(CasterProblem::IndexRange {
                    range: c.range.clone(),
                    indices: ix.buffer.size() / index_size,
                });
            }
        }
        None if c.range.end > c.range.start => {
            // The last vertex's position must lie inside the vertex slice.
            let need = (c.range.end as u64 - 1) * stride + offset + size;
            if need > c.vertices.size() {
                return Err(CasterProblem::VertexRange {
                    range: c.range.clone(),
                    bytes: c.vertices.size(),
                    needed: need,
                });
            }
        }
        None => {}
    }
    Ok(())
}

/// Checks every caster against the device's `limits`, and that one render's per-caster
/// uniforms (`record_stride` bytes each) fit a buffer; `Err((index, reason))` for the first
/// that cannot be drawn.
fn check_casters(
    casters: &[Caster],
    limits: &wgpu::Limits,
    record_stride: u64,
) -> Result<(), (usize, CasterProblem)> {
    check_record_count(casters.len(), limits, record_stride)?;
    for (i, c) in casters.iter().enumerate() {
        check_caster(c, limits).map_err(|r| (i, r))?;
    }
    Ok(())
}

/// Checks that `count` per-caster uniform records of `record_stride` bytes fit one buffer
/// that dynamic offsets (u32) can address.
pub(crate) fn check_record_count(
    count: usize,
    limits: &wgpu::Limits,
    record_stride: u64,
) -> Result<(), (usize, CasterProblem)> {
    let bytes = (count as u64).next_power_of_two().saturating_mul(record_stride);
    if bytes > limits.max_buffer_size.min(u32::MAX as u64) {
        return Err((
            count.saturating_sub(1),
            CasterProblem::TooMany {
                count: count as u64,
                what: "casters' uniforms",
                bytes,
            },
        ));
    }
    Ok(())
}

/// Each caster's world-space bounding sphere (centre, radius), `None` where it has no bounds.
pub(crate) fn world_bounds(casters: &[Caster]) -> Vec<Option<(Vec3, f32)>> {
    casters
        .iter()
        .map(|c| {
            c.bounds.map(|b| {
                let center = (c.model * Vec4::from((b.center, 1.0))).truncate();
                let m = c.model;
                let scale = m
                    .x_axis
                    .truncate()
                    .length()
                    .max(m.y_axis.truncate().length())
                    .max(m.z_axis.truncate().length());
                (center, b.radius * scale)
            })
        })
        .collect()
}

/// How a depth-only pipeline writes and tests depth: into which format, and whether a
/// fragment shader writes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct DepthStyle {
    /// The depth target's format.
    pub(crate) format: wgpu::TextureFormat,
    /// `fs_main` writes `frag_depth`, compared `LessEqual` against a clear of 1 (every
    /// paraboloid pass and the radial cube); else no fragment stage, the rasterizer's own
    /// reversed-Z depth compared `GreaterEqual` against a clear of 0 (the perspective cube).
    pub(crate) frag_depth: bool,
}

impl DepthStyle {
    /// `fs_main` writes `frag_depth` into `format`.
    pub(crate) fn frag_depth(format: wgpu::TextureFormat) -> Self {
        Self {
            format,
            frag_depth: true,
        }
    }
}

/// A depth-only pipeline for casters with position layout `attr`: entry point `vs_main` or
/// `vertex_entry` (position at location 0), depth as `style` says, two-sided, rendering the
/// views of `multiview_mask` when given.
#[allow(clippy::too_many_arguments)]
fn depth_pipeline(
    device: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    shader: &wgpu::ShaderModule,
    vertex_entry: &str,
    attr: PositionAttribute,
    style: DepthStyle,
    multiview_mask: Option<std::num::NonZeroU32>,
    label: &str,
) -> wgpu::RenderPipeline {
    let attributes = [wgpu::VertexAttribute {
        format: attr.format,
        offset: attr.offset,
        shader_location: 0,
    }];
    let buffers = [Some(wgpu::VertexBufferLayout {
        array_stride: attr.stride,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &attributes,
    })];
    depth_only_pipeline(
        device,
        (layout, shader, label),
        vertex_entry,
        &buffers,
        wgpu::PrimitiveTopology::TriangleList,
        style,
        multiview_mask,
    )
}

/// A depth-only pipeline of `shader`'s `vertex_entry` (fed by `buffers`) and, where `style`
/// writes `frag_depth`, its `fs_main`: primitives of `topology`, two-sided (the light may see
/// either face of a caster, and the exact pass's covering quads face either way), depth
/// compared as `style` says, rendering the views of `multiview_mask` when given. Shared by
/// every depth pass.
pub(crate) fn depth_only_pipeline(
    device: &wgpu::Device,
    (layout, shader, label): (&wgpu::PipelineLayout, &wgpu::ShaderModule, &str),
    vertex_entry: &str,
    buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
    topology: wgpu::PrimitiveTopology,
    style: DepthStyle,
    multiview_mask: Option<std::num::NonZeroU32>,
) -> wgpu::RenderPipeline {
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: shader,
            entry_point: Some(vertex_entry),
            compilation_options: Default::default(),
            buffers,
        },
        primitive: wgpu::PrimitiveState {
            topology,
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: style.format,
            depth_write_enabled: Some(true),
            depth_compare: Some(if style.frag_depth {
                wgpu::CompareFunction::LessEqual
            } else {
                wgpu::CompareFunction::GreaterEqual
            }),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: style.frag_depth.then_some(wgpu::FragmentState {
            module: shader,
            entry_point: Some("fs_main"),
            compilation_options: Default::default(),
            targets: &[],
        }),
        multiview_mask,
        cache: None,
    })
}

/// Records caster draws into a pass, binding pipeline, vertex and index buffers only when they
/// change (consecutive casters usually share one batched buffer).
#[derive(Default)]
pub(crate) struct CasterBinder<'a> {
    /// The bound pipeline: the layout it was made for, and whether it is the `vs_multi` one.
    pipeline: Option<(PositionAttribute, bool)>,
    vertices: Option<wgpu::BufferSlice<'a>>,
    indices: Option<(wgpu::BufferSlice<'a>, wgpu::IndexFormat)>,
}

impl<'a> CasterBinder<'a> {
    /// Forgets the bound pipeline, after the pass bound another one.
    pub(crate) fn pipeline_changed(&mut self) {
        self.pipeline = None;
    }

    /// Binds `pipeline` (the one made for `c.position`) and `c`'s buffers where they differ
    /// from what is bound.
    fn bind(
        &mut self,
        pass: &mut wgpu::RenderPass<'_>,
        pipeline: &wgpu::RenderPipeline,
        c: &Caster<'a>,
        multi: bool,
    ) {
        if self.pipeline != Some((c.position, multi)) {
            pass.set_pipeline(pipeline);
            self.pipeline = Some((c.position, multi));
        }
        if self.vertices != Some(c.vertices) {
            pass.set_vertex_buffer(0, c.vertices);
            self.vertices = Some(c.vertices);
        }
        if let Some(ix) = &c.indices {
            if self.indices != Some((ix.buffer, ix.format)) {
                pass.set_index_buffer(ix.buffer, ix.format);
                self.indices = Some((ix.buffer, ix.format));
            }
        }
    }

    /// Draws `c` with `pipeline` (the one made for `c.position`); returns its triangles.
    pub(crate) fn draw(
        &mut self,
        pass: &mut wgpu::RenderPass<'_>,
        pipeline: &wgpu::RenderPipeline,
        c: &Caster<'a>,
        instances: Range<u32>,
    ) -> u64 {
        self.bind(pass, pipeline, c, false);
        match &c.indices {
            Some(ix) => pass.draw_indexed(c.range.clone(), ix.base_vertex, instances.clone()),
            None => pass.draw(c.range.clone(), instances.clone()),
        }
        (c.range.len() / 3) as u64 * instances.len() as u64
    }

    /// Draws `c` as [`Self::draw`] does, with its instance count (and the rest of its draw)
    /// read from `args` at byte `offset`: the indexed layout for an indexed caster, the
    /// non-indexed one otherwise.
    pub(crate) fn draw_indirect(
        &mut self,
        pass: &mut wgpu::RenderPass<'_>,
        pipeline: &wgpu::RenderPipeline,
        c: &Caster<'a>,
        args: &wgpu::Buffer,
        offset: u64,
        multi: bool,
    ) {
        self.bind(pass, pipeline, c, multi);
        match &c.indices {
            Some(_) => pass.draw_indexed_indirect(args, offset),
            None => pass.draw_indirect(args, offset),
        }
    }
}

/// What a depth pass over casters keeps between frames: its uniform layout (groups 0 and 1 are
/// each one dynamic-offset uniform: per map, per caster), its shader, a pipeline per position
/// layout, and the per-caster model uniforms. Shared by the paraboloid pass and the cube
/// passes.
pub(crate) struct DepthPass {
    /// The layout of both uniform groups; the per-map uniforms are bound with it too.
    pub(crate) uniform_layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    shader: wgpu::ShaderModule,
    style: DepthStyle,
    multiview_mask: Option<std::num::NonZeroU32>,
    label: &'static str,
    pipelines: std::collections::HashMap<PositionAttribute, wgpu::RenderPipeline>,
    /// The `vs_multi` pipelines (the instanced pass's GPU-driven multi-draw), made on demand.
    multi_pipelines: std::collections::HashMap<PositionAttribute, wgpu::RenderPipeline>,
    casters: crate::gpu::UniformArray,
}

impl DepthPass {
    /// A pass of shader `wgsl` (entry points `vs_main`, and `fs_main` where `style` writes
    /// `frag_depth`), rendering the views of `multiview_mask` when given.
    pub(crate) fn new(
        device: &wgpu::Device,
        label: &'static str,
        wgsl: String,
        style: DepthStyle,
        multiview_mask: Option<std::num::NonZeroU32>,
    ) -> Self {
        Self::with_map_layout(device, label, wgsl, style, multiview_mask, None)
    }

    /// [`Self::new`] whose group 0 (the per-map data) has layout `map_layout` instead of the
    /// dynamic-offset uniform (the instanced pass binds a storage buffer of maps there).
    pub(crate) fn with_map_layout(
        device: &wgpu::Device,
        label: &'static str,
        wgsl: String,
        style: DepthStyle,
        multiview_mask: Option<std::num::NonZeroU32>,
        map_layout: Option<&wgpu::BindGroupLayout>,
    ) -> Self {
        let (uniform_layout, mut pipeline_layout) = crate::gpu::depth_pass_layouts(device, label);
        if let Some(map) = map_layout {
            pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(label),
                bind_group_layouts: &[Some(map), Some(&uniform_layout)],
                immediate_size: 0,
            });
        }
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(wgsl.into()),
        });
        let casters = crate::gpu::UniformArray::new(
            device,
            &uniform_layout,
            std::mem::size_of::<GpuCasterParams>() as u64,
            64,
            label,
        );
        Self {
            uniform_layout,
            pipeline_layout,
            shader,
            style,
            multiview_mask,
            label,
            pipelines: Default::default(),
            multi_pipelines: Default::default(),
            casters,
        }
    }

    /// Checks `casters`, makes the pipelines they need and uploads their model matrices; call
    /// once per frame before [`Self::draw`].
    pub(crate) fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        casters: &[Caster],
    ) -> Result<(), (usize, CasterProblem)> {
        self.prepare_with_bases(device, queue, casters, 0)
    }

    /// [`Self::prepare`] giving caster `i` the instance-map base `i × per_caster` (the
    /// GPU-driven instanced pass; 0 for every other pass).
    pub(crate) fn prepare_with_bases(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        casters: &[Caster],
        per_caster: u32,
    ) -> Result<(), (usize, CasterProblem)> {
        check_casters(casters, &device.limits(), self.casters.stride)?;
        for c in casters {
            let (layout, shader, style, mask, label) = (
                &self.pipeline_layout,
                &self.shader,
                self.style,
                self.multiview_mask,
                self.label,
            );
            self.pipelines.entry(c.position).or_insert_with(|| {
                depth_pipeline(device, layout, shader, "vs_main", c.position, style, mask, label)
            });
        }
        self.casters
            .reserve(device, &self.uniform_layout, casters.len() as u64);
        let records: Vec<GpuCasterParams> = casters
            .iter()
            .enumerate()
            .map(|(i, c)| GpuCasterParams {
                model: c.model.to_cols_array_2d(),
                base: (i as u32).saturating_mul(per_caster),
                _pad: [0; 3],
            })
            .collect();
        self.casters.write(queue, &records);
        Ok(())
    }

    /// Draws caster `i` of the slice given to [`Self::prepare`]; returns its triangles.
    pub(crate) fn draw<'a>(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        binder: &mut CasterBinder<'a>,
        i: usize,
        caster: &Caster<'a>,
    ) -> u64 {
        pass.set_bind_group(1, &self.casters.bind_group, &[self.casters.offset(i)]);
        // prepare() made a pipeline for every caster's layout.
        binder.draw(pass, &self.pipelines[&caster.position], caster, 0..1)
    }

    /// Draws caster `i` as [`Self::draw`] does, once per instance of `instances` (the pass's
    /// shader reads the instance index); returns the triangles submitted.
    pub(crate) fn draw_instances<'a>(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        binder: &mut CasterBinder<'a>,
        i: usize,
        caster: &Caster<'a>,
        instances: Range<u32>,
    ) -> u64 {
        pass.set_bind_group(1, &self.casters.bind_group, &[self.casters.offset(i)]);
        binder.draw(pass, &self.pipelines[&caster.position], caster, instances)
    }

    /// Draws caster `i` with its draw arguments from `args` at byte `offset` (the GPU-driven
    /// instanced pass: the instance count comes from the culling shader).
    pub(crate) fn draw_instances_indirect<'a>(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        binder: &mut CasterBinder<'a>,
        i: usize,
        caster: &Caster<'a>,
        args: &wgpu::Buffer,
        offset: u64,
    ) {
        pass.set_bind_group(1, &self.casters.bind_group, &[self.casters.offset(i)]);
        binder.draw_indirect(
            pass,
            &self.pipelines[&caster.position],
            caster,
            args,
            offset,
            false,
        );
    }

    /// Makes the `vs_multi` pipelines for `casters`' layouts (the shader must have that entry).
    pub(crate) fn prepare_multi(&mut self, device: &wgpu::Device, casters: &[Caster]) {
        for c in casters {
            let (layout, shader, style, mask, label) = (
                &self.pipeline_layout,
                &self.shader,
                self.style,
                self.multiview_mask,
                self.label,
            );
            self.multi_pipelines.entry(c.position).or_insert_with(|| {
                depth_pipeline(device, layout, shader, "vs_multi", c.position, style, mask, label)
            });
        }
    }

    /// Draws `count` indexed casters from `first` (which share a position layout, vertex
    /// slice and index buffer; `caster` is the first) with one multi-draw of their arguments
    /// in `args` from byte `offset`, through `vs_multi` (each draw's first instance is its
    /// caster's instance list; group 1 is bound only because the layout has it).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn draw_multi_indirect<'a>(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        binder: &mut CasterBinder<'a>,
        caster: &Caster<'a>,
        args: &wgpu::Buffer,
        offset: u64,
        count: u32,
    ) {
        pass.set_bind_group(1, &self.casters.bind_group, &[0]);
        // prepare_multi() made a pipeline for every caster's layout.
        binder.bind(pass, &self.multi_pipelines[&caster.position], caster, true);
        pass.multi_draw_indexed_indirect(args, offset, count);
    }
}
