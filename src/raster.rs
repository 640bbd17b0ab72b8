//! The raster depth passes: depth-only pipelines over the engine's own vertex buffers
//! ([`DepthStyle`], [`depth_only_pipeline`]), binding a caster's buffers ([`CasterBinder`]),
//! the per-caster uniforms and alpha masks of one pass ([`DepthPass`], [`MaskGroups`]) and the
//! instanced pass's per-map storage ([`InstancedMaps`]). The paraboloid raster mode
//! ([`crate::Coverage::Raster`]), both cube baselines and the spot baseline draw through them;
//! the exact pass takes its depth pipeline from here too.

use std::mem::size_of;
use std::ops::Range;

use crate::caster::{check_casters, Caster, CasterProblem, GpuCasterParams, PositionAttribute, UvAttribute};
use crate::hemisphere::GpuHemisphereParams;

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
    /// The faces the rasterizer drops ([`crate::Faces::cull_mode`]); `None` draws both.
    pub(crate) cull: Option<wgpu::Face>,
}

impl DepthStyle {
    /// `fs_main` writes `frag_depth` into `format`.
    pub(crate) fn frag_depth(format: wgpu::TextureFormat) -> Self {
        Self {
            format,
            frag_depth: true,
            cull: None,
        }
    }

    /// This style, dropping the faces that a caster of cull sign `sign` does not cast from
    /// ([`crate::Faces::cull_sign`]).
    pub(crate) fn culling(self, sign: i32) -> Self {
        Self {
            cull: crate::caster::Faces::cull_mode(sign),
            ..self
        }
    }
}

/// A depth-only pipeline for casters of `key` (position at location 0; a masked caster's UV
/// at location 4 from vertex buffer 1): vertex entry point `vertex_entries[0]` (`vs_main` or
/// `vs_multi`), or for a masked caster its twin `vertex_entries[1]` (`vs_masked`,
/// `vs_multi_masked`), depth and culling as `style` and the key's cull sign say, rendering the
/// views of `multiview_mask` when given. A masked caster's fragment stage is `fs_masked` where
/// `style` writes `frag_depth`, else `fs_mask` (the mask test alone, dpsm::caster); `layouts`
/// are the opaque and the masked pipeline layouts.
fn depth_pipeline(
    device: &wgpu::Device,
    (layouts, shader, label): ([&wgpu::PipelineLayout; 2], &wgpu::ShaderModule, &str),
    vertex_entries: [&str; 2],
    key: PipelineKey,
    style: DepthStyle,
    multiview_mask: Option<std::num::NonZeroU32>,
) -> wgpu::RenderPipeline {
    let attr = key.position;
    let position = [wgpu::VertexAttribute {
        format: attr.format,
        offset: attr.offset,
        shader_location: 0,
    }];
    let uv = key.uv.map(|uv| {
        [wgpu::VertexAttribute {
            format: uv.format,
            offset: uv.offset,
            shader_location: 4,
        }]
    });
    let mut buffers = vec![Some(wgpu::VertexBufferLayout {
        array_stride: attr.stride,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &position,
    })];
    let style = style.culling(key.cull_sign);
    let (layout, vertex_entry, fragment_entry) = match (&uv, key.uv) {
        (Some(attributes), Some(u)) => {
            buffers.push(Some(wgpu::VertexBufferLayout {
                array_stride: u.stride,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes,
            }));
            let fragment = if style.frag_depth { "fs_masked" } else { "fs_mask" };
            (layouts[1], vertex_entries[1], Some(fragment))
        }
        _ => (
            layouts[0],
            vertex_entries[0],
            style.frag_depth.then_some("fs_main"),
        ),
    };
    depth_only_pipeline(
        device,
        (layout, shader, label),
        (vertex_entry, fragment_entry),
        &buffers,
        wgpu::PrimitiveTopology::TriangleList,
        style,
        multiview_mask,
    )
}

/// A depth-only pipeline of `shader`'s `vertex_entry` (fed by `buffers`) and its
/// `fragment_entry`, if any (which writes `frag_depth` where `style` says so, or only discards):
/// primitives of `topology`, depth compared and faces culled as `style` says (two-sided unless a
/// caster casts only from the faces facing the light; the exact pass's covering quads face
/// either way), rendering the views of `multiview_mask` when given. Shared by every depth pass.
pub(crate) fn depth_only_pipeline(
    device: &wgpu::Device,
    (layout, shader, label): (&wgpu::PipelineLayout, &wgpu::ShaderModule, &str),
    (vertex_entry, fragment_entry): (&str, Option<&str>),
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
            cull_mode: style.cull,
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
        fragment: fragment_entry.map(|entry| wgpu::FragmentState {
            module: shader,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            targets: &[],
        }),
        multiview_mask,
        cache: None,
    })
}

/// What a depth pass's pipeline depends on per caster: the position layout, the cull sign
/// ([`crate::Faces::cull_sign`]) and a masked caster's UV layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) struct PipelineKey {
    position: PositionAttribute,
    cull_sign: i32,
    uv: Option<UvAttribute>,
}

impl PipelineKey {
    /// The key of caster `c`.
    pub(crate) fn of(c: &Caster) -> Self {
        Self {
            position: c.position,
            cull_sign: c.faces.cull_sign(&c.model),
            uv: c.mask.as_ref().map(|m| m.uv),
        }
    }
}

/// What a masked caster's group 2 binds: its mask's view and sampler (both hash by identity).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
struct MaskBinding {
    texture: wgpu::TextureView,
    sampler: wgpu::Sampler,
}

impl MaskBinding {
    fn of(c: &Caster) -> Option<Self> {
        c.mask.as_ref().map(|m| Self {
            texture: m.texture.clone(),
            sampler: m.sampler.clone(),
        })
    }
}

/// Whether casters `a` and `b` bind the same mask (UV slice, view and sampler), or none: what
/// one multi-draw of both needs besides their [`PipelineKey`] and buffers.
pub(crate) fn same_mask(a: &Caster, b: &Caster) -> bool {
    a.mask.as_ref().map(|m| m.uvs) == b.mask.as_ref().map(|m| m.uvs)
        && MaskBinding::of(a) == MaskBinding::of(b)
}

/// The mask bind groups (group 2) of a raster depth pass, one per view and sampler, kept while
/// an update's casters use them.
pub(crate) struct MaskGroups {
    layout: wgpu::BindGroupLayout,
    groups: std::collections::HashMap<MaskBinding, wgpu::BindGroup>,
}

impl MaskGroups {
    fn new(device: &wgpu::Device, label: &str) -> Self {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        Self {
            layout,
            groups: Default::default(),
        }
    }

    /// Makes the groups `casters`' masks need and drops those no caster uses any more. A mask
    /// whose view or sampler the layout refuses (a comparison sampler, an array view) is
    /// [`CasterProblem::MaskTexture`].
    #[expect(
        clippy::mutable_key_type,
        reason = "MaskBinding hashes the view and sampler by identity, which their interior mutability does not change"
    )]
    fn prepare(&mut self, device: &wgpu::Device, casters: &[Caster]) -> Result<(), (usize, CasterProblem)> {
        let mut used = std::collections::HashMap::new();
        for (i, c) in casters.iter().enumerate() {
            let Some(key) = MaskBinding::of(c) else { continue };
            if used.contains_key(&key) {
                continue;
            }
            let group = match self.groups.remove(&key) {
                Some(group) => group,
                None => crate::gpu::scoped(device, || {
                    device.create_bind_group(&wgpu::BindGroupDescriptor {
                        label: Some("dpsm caster mask"),
                        layout: &self.layout,
                        entries: &[
                            wgpu::BindGroupEntry {
                                binding: 0,
                                resource: wgpu::BindingResource::TextureView(&key.texture),
                            },
                            wgpu::BindGroupEntry {
                                binding: 1,
                                resource: wgpu::BindingResource::Sampler(&key.sampler),
                            },
                        ],
                    })
                })
                .map_err(|_| {
                    (
                        i,
                        CasterProblem::MaskTexture {
                            format: key.texture.texture().format(),
                            why: "its view or sampler does not bind as a 2D float texture and a filtering sampler",
                        },
                    )
                })?,
            };
            used.insert(key, group);
        }
        self.groups = used;
        Ok(())
    }

    /// The group of a mask binding that [`Self::prepare`] made.
    fn of(&self, key: &MaskBinding) -> &wgpu::BindGroup {
        &self.groups[key]
    }
}

/// Records caster draws into a pass, binding pipeline, vertex and index buffers and a masked
/// caster's UVs and mask group only when they change (consecutive casters usually share one
/// batched buffer).
#[derive(Default)]
pub(crate) struct CasterBinder<'a> {
    /// The bound pipeline: the layout and cull sign it was made for, and whether it is the
    /// `vs_multi` one.
    pipeline: Option<(PipelineKey, bool)>,
    vertices: Option<wgpu::BufferSlice<'a>>,
    indices: Option<(wgpu::BufferSlice<'a>, wgpu::IndexFormat)>,
    /// The UV slice in vertex buffer 1 and the mask group 2 holds (rebound after a pipeline
    /// change).
    mask: Option<(wgpu::BufferSlice<'a>, MaskBinding)>,
}

impl<'a> CasterBinder<'a> {
    /// Binds `pipeline` (the one made for `c`'s [`PipelineKey`]), `c`'s buffers and, for a
    /// masked caster, its UVs and its group of `masks`, where they differ from what is bound.
    fn bind(
        &mut self,
        pass: &mut wgpu::RenderPass<'_>,
        (pipeline, masks): (&wgpu::RenderPipeline, &MaskGroups),
        c: &Caster<'a>,
        multi: bool,
    ) {
        let key = PipelineKey::of(c);
        if self.pipeline != Some((key, multi)) {
            pass.set_pipeline(pipeline);
            self.pipeline = Some((key, multi));
            self.mask = None;
        }
        if self.vertices != Some(c.vertices) {
            pass.set_vertex_buffer(0, c.vertices);
            self.vertices = Some(c.vertices);
        }
        if let (Some(m), Some(binding)) = (&c.mask, MaskBinding::of(c)) {
            if self
                .mask
                .as_ref()
                .is_none_or(|(uvs, b)| *uvs != m.uvs || *b != binding)
            {
                pass.set_vertex_buffer(1, m.uvs);
                pass.set_bind_group(2, masks.of(&binding), &[]);
                self.mask = Some((m.uvs, binding));
            }
        }
        if let Some(ix) = &c.indices {
            if self.indices != Some((ix.buffer, ix.format)) {
                pass.set_index_buffer(ix.buffer, ix.format);
                self.indices = Some((ix.buffer, ix.format));
            }
        }
    }

    /// Draws `c` with `pipeline` (the one made for its [`PipelineKey`]) and its group of
    /// `masks`; returns its triangles.
    pub(crate) fn draw(
        &mut self,
        pass: &mut wgpu::RenderPass<'_>,
        pipeline: (&wgpu::RenderPipeline, &MaskGroups),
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
        pipeline: (&wgpu::RenderPipeline, &MaskGroups),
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
/// each one dynamic-offset uniform: per map, per caster; a masked caster's pipelines add its
/// mask in group 2), its shader, a pipeline per [`PipelineKey`], the per-caster uniforms and
/// the mask groups. Shared by the paraboloid pass and the cube and spot passes.
pub(crate) struct DepthPass {
    /// The layout of both uniform groups; the per-map uniforms are bound with it too.
    pub(crate) uniform_layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    /// The pipeline layout of masked casters: groups 0 and 1 as above, the mask in group 2.
    masked_layout: wgpu::PipelineLayout,
    masks: MaskGroups,
    shader: wgpu::ShaderModule,
    style: DepthStyle,
    multiview_mask: Option<std::num::NonZeroU32>,
    label: &'static str,
    pipelines: std::collections::HashMap<PipelineKey, wgpu::RenderPipeline>,
    /// The `vs_multi` pipelines (the instanced pass's GPU-driven multi-draw), made on demand.
    multi_pipelines: std::collections::HashMap<PipelineKey, wgpu::RenderPipeline>,
    casters: crate::gpu::UniformArray,
}

impl DepthPass {
    /// A pass of shader `wgsl` (entry points `vs_main`, and `fs_main` where `style` writes
    /// `frag_depth`; `vs_masked`, and `fs_masked` or dpsm::caster's `fs_mask`, for masked
    /// casters), rendering the views of `multiview_mask` when given.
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
        let map = map_layout.unwrap_or(&uniform_layout);
        if map_layout.is_some() {
            pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(label),
                bind_group_layouts: &[Some(map), Some(&uniform_layout)],
                immediate_size: 0,
            });
        }
        let masks = MaskGroups::new(device, label);
        let masked_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[Some(map), Some(&uniform_layout), Some(&masks.layout)],
            immediate_size: 0,
        });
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
            masked_layout,
            masks,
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
        self.masks.prepare(device, casters)?;
        for c in casters {
            let (module, style, views) = (
                (
                    [&self.pipeline_layout, &self.masked_layout],
                    &self.shader,
                    self.label,
                ),
                self.style,
                self.multiview_mask,
            );
            let key = PipelineKey::of(c);
            self.pipelines.entry(key).or_insert_with(|| {
                depth_pipeline(device, module, ["vs_main", "vs_masked"], key, style, views)
            });
        }
        self.casters
            .reserve(device, &self.uniform_layout, casters.len() as u64);
        let records: Vec<GpuCasterParams> = casters
            .iter()
            .enumerate()
            .map(|(i, c)| GpuCasterParams::of(c, (i as u32).saturating_mul(per_caster)))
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
        binder.draw(
            pass,
            (&self.pipelines[&PipelineKey::of(caster)], &self.masks),
            caster,
            0..1,
        )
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
        binder.draw(
            pass,
            (&self.pipelines[&PipelineKey::of(caster)], &self.masks),
            caster,
            instances,
        )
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
            (&self.pipelines[&PipelineKey::of(caster)], &self.masks),
            caster,
            args,
            offset,
            false,
        );
    }

    /// Makes the `vs_multi` pipelines for `casters`' layouts (the shader must have that entry).
    pub(crate) fn prepare_multi(&mut self, device: &wgpu::Device, casters: &[Caster]) {
        for c in casters {
            let (module, style, views) = (
                (
                    [&self.pipeline_layout, &self.masked_layout],
                    &self.shader,
                    self.label,
                ),
                self.style,
                self.multiview_mask,
            );
            let key = PipelineKey::of(c);
            self.multi_pipelines.entry(key).or_insert_with(|| {
                depth_pipeline(device, module, ["vs_multi", "vs_multi_masked"], key, style, views)
            });
        }
    }

    /// Draws `count` indexed casters from `first` (which share a [`PipelineKey`], vertex
    /// slice, index buffer and mask, [`same_mask`]; `caster` is the first) with one multi-draw of their arguments
    /// in `args` from byte `offset`, through `vs_multi` (each draw's first instance is its
    /// caster's instance list; group 1 is bound only because the layout has it).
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
        binder.bind(
            pass,
            (&self.multi_pipelines[&PipelineKey::of(caster)], &self.masks),
            caster,
            true,
        );
        pass.multi_draw_indexed_indirect(args, offset, count);
    }
}

/// The instanced pass's per-map storage buffer, its instance-map list and their bind group,
/// grown on demand.
pub(crate) struct InstancedMaps {
    pub(crate) layout: wgpu::BindGroupLayout,
    /// `DpsmAtlasInfo`: the atlas side and, for the GPU-driven multi-draw, the maps per caster.
    atlas_info: wgpu::Buffer,
    atlas_size: u32,
    pub(crate) buffer: wgpu::Buffer,
    /// `u32` map indices: instance i of a caster reads `instances[base + i]`.
    pub(crate) instances: wgpu::Buffer,
    /// Every caster's `GpuCasterParams`, for the GPU-driven multi-draw (`vs_multi`).
    pub(crate) casters: wgpu::Buffer,
    pub(crate) bind_group: wgpu::BindGroup,
    capacity: u64,
    instances_capacity: u64,
    casters_capacity: u64,
}

impl InstancedMaps {
    pub(crate) fn new(device: &wgpu::Device, atlas_size: u32) -> Self {
        let storage = |binding| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: true },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dpsm instanced maps"),
            entries: &[
                storage(0),
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::VERTEX,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: wgpu::BufferSize::new(16),
                    },
                    count: None,
                },
                storage(2),
                storage(3),
            ],
        });
        use wgpu::util::DeviceExt;
        let atlas_info = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("dpsm instanced atlas"),
            contents: bytemuck::cast_slice(&[atlas_size as f32, 0.0, 0.0, 0.0]),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let (buffer, instances, casters, bind_group) =
            Self::storage(device, &layout, &atlas_info, (64, 64, 64));
        Self {
            layout,
            atlas_info,
            atlas_size,
            buffer,
            instances,
            casters,
            bind_group,
            capacity: 64,
            instances_capacity: 64,
            casters_capacity: 64,
        }
    }

    pub(crate) fn storage(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        atlas_info: &wgpu::Buffer,
        (capacity, instances_capacity, casters_capacity): (u64, u64, u64),
    ) -> (wgpu::Buffer, wgpu::Buffer, wgpu::Buffer, wgpu::BindGroup) {
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dpsm instanced maps"),
            size: capacity * size_of::<GpuHemisphereParams>() as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let instances = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dpsm instanced instance maps"),
            size: instances_capacity * 4,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let casters = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dpsm instanced casters"),
            size: casters_capacity * size_of::<GpuCasterParams>() as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("dpsm instanced maps"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: buffer.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: atlas_info.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: instances.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: casters.as_entire_binding(),
                },
            ],
        });
        (buffer, instances, casters, bind_group)
    }

    /// Makes room for `maps` records and `instances` instance-map entries.
    pub(crate) fn reserve(&mut self, device: &wgpu::Device, maps: u64, instances: u64) {
        self.reserve_all(device, maps, instances, 0);
    }

    /// [`Self::reserve`], and room for `casters` casters' parameters.
    pub(crate) fn reserve_all(&mut self, device: &wgpu::Device, maps: u64, instances: u64, casters: u64) {
        if maps > self.capacity || instances > self.instances_capacity || casters > self.casters_capacity {
            self.capacity = self.capacity.max(maps.next_power_of_two());
            self.instances_capacity = self.instances_capacity.max(instances.next_power_of_two());
            self.casters_capacity = self.casters_capacity.max(casters.next_power_of_two());
            (self.buffer, self.instances, self.casters, self.bind_group) = Self::storage(
                device,
                &self.layout,
                &self.atlas_info,
                (self.capacity, self.instances_capacity, self.casters_capacity),
            );
        }
    }

    /// The GPU-driven multi-draw's inputs: every caster's parameters and the maps per caster.
    pub(crate) fn write_multi(&self, queue: &wgpu::Queue, casters: &[GpuCasterParams], maps: u32) {
        if !casters.is_empty() {
            queue.write_buffer(&self.casters, 0, bytemuck::cast_slice(casters));
        }
        let info: [u32; 4] = [(self.atlas_size as f32).to_bits(), maps, 0, 0];
        queue.write_buffer(&self.atlas_info, 0, bytemuck::cast_slice(&info));
    }

    /// The CPU-culled pass: `records` in caster order, instance i reading record i.
    pub(crate) fn write(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        records: &[GpuHemisphereParams],
    ) {
        self.reserve(device, records.len() as u64, records.len() as u64);
        if !records.is_empty() {
            queue.write_buffer(&self.buffer, 0, bytemuck::cast_slice(records));
            let identity: Vec<u32> = (0..records.len() as u32).collect();
            queue.write_buffer(&self.instances, 0, bytemuck::cast_slice(&identity));
        }
    }
}

/// Ends a raster pass on a pipeline without clip distances. wgpu's GL backend enables
/// `GL_CLIP_DISTANCEi` per pipeline but tracks what it enabled per command encoding, while the
/// GL context keeps it: after a pass whose pipeline wrote five clip distances, a later pass
/// whose pipeline writes fewer (dpsm's per-tile pass, or an engine's own) ran with the rest
/// still enabled and lost geometry to them (the soak test, `tests/soak.rs`, found it: 3 700
/// texels of one tile). Setting a pipeline with none, within the same encoding, disables them.
/// Nothing is drawn.
pub(crate) fn leave_no_clip_distances(
    pass: &mut wgpu::RenderPass<'_>,
    no_clip_distances: &wgpu::RenderPipeline,
) {
    pass.set_pipeline(no_clip_distances);
}
