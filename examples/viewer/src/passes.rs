//! The viewer's own GPU passes, around the library's: the atlas overlay (a window onto the
//! shadow atlas, or the selected light's cube faces, with tiles outlined), the hemisphere heat
//! map over the lit frame, and the blit of the finished frame onto the window's surface.

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec2, Vec3};

/// Side of the overlay texture the panel shows, pixels.
pub const OVERLAY_SIZE: u32 = 512;
/// The overlay texture's format.
pub const OVERLAY_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct OverlayUniform {
    origin: [f32; 2],
    span: f32,
    out_size: f32,
    box_count: u32,
    mode: u32,
    cube_slot: u32,
    _pad: u32,
}

/// One outlined tile of the overlay: its top-left texel, side, and whether it is the selected
/// light's.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct TileBox {
    /// Top-left atlas texel.
    pub origin: [f32; 2],
    /// Side, texels.
    pub size: f32,
    /// 1 for the selected light's tiles, else 0.
    pub selected: u32,
}

/// What the overlay shows.
pub enum OverlaySource<'a> {
    /// The paraboloid atlas with these tiles outlined.
    Atlas(&'a wgpu::Texture, &'a [TileBox]),
    /// The six faces of cube slot `slot` of a cube-array depth texture.
    Cube(&'a wgpu::Texture, u32),
}

/// The selected light, for the heat map.
pub struct HeatLight {
    /// World position, metres.
    pub position: Vec3,
    /// Range, metres.
    pub range: f32,
    /// Orientation quaternion.
    pub orientation: glam::Quat,
    /// Tile side, texels.
    pub tile_size: f32,
    /// Tile scale `s = 1 + guard`.
    pub guard_scale: f32,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct HeatUniform {
    inv_view_proj: [[f32; 4]; 4],
    light_position: [f32; 3],
    range: f32,
    orientation: [f32; 4],
    view_size: [f32; 2],
    tile_size: f32,
    guard_scale: f32,
    band_texels: f32,
    opacity: f32,
    _pad: [f32; 2],
}

/// The seam band's width in rim texels: the accuracy harness's.
pub const BAND_TEXELS: f32 = 4.0;

/// A bind group kept until what it binds changes (`K` names that: a view, a texture).
struct Cached<K> {
    entry: Option<(K, wgpu::BindGroup)>,
}

impl<K: PartialEq> Cached<K> {
    fn new() -> Self {
        Self { entry: None }
    }

    /// The group for `key`, made by `make` when the kept one was made for another key.
    fn get(&mut self, key: K, make: impl FnOnce() -> wgpu::BindGroup) -> &wgpu::BindGroup {
        if self.entry.as_ref().is_none_or(|(k, _)| *k != key) {
            self.entry = Some((key, make()));
        }
        let Some((_, group)) = &self.entry else {
            unreachable!("set above")
        };
        group
    }
}

/// The overlay, heat-map and blit pipelines and their buffers.
pub struct Passes {
    atlas: Layered,
    cube: Option<Layered>,
    heat: Layered,
    blit: wgpu::RenderPipeline,
    nearest: wgpu::Sampler,
    overlay_uniform: wgpu::Buffer,
    boxes: wgpu::Buffer,
    heat_uniform: wgpu::Buffer,
    /// The bind groups, remade only when the texture they read changes (a resize, another
    /// method's maps).
    overlay_group: Cached<(wgpu::Texture, u32)>,
    heat_group: Cached<wgpu::TextureView>,
    blit_group: Cached<wgpu::TextureView>,
    /// The texture the overlay is drawn into (the panel shows its view).
    overlay_view: wgpu::TextureView,
}

const MAX_BOXES: u64 = 256;

/// A pipeline with its explicit bind group layout.
struct Layered {
    pipeline: wgpu::RenderPipeline,
    group: wgpu::BindGroupLayout,
}

/// What a binding of a viewer pass holds.
enum Slot {
    Depth(wgpu::TextureViewDimension),
    Uniform,
    Storage,
    Sampler,
}

fn layered(
    device: &wgpu::Device,
    slots: &[(u32, Slot)],
    source: &str,
    fragment: &str,
    format: wgpu::TextureFormat,
    blend: Option<wgpu::BlendState>,
    label: &str,
) -> Layered {
    let entries: Vec<wgpu::BindGroupLayoutEntry> = slots
        .iter()
        .map(|(binding, slot)| wgpu::BindGroupLayoutEntry {
            binding: *binding,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: match slot {
                Slot::Depth(view_dimension) => wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Depth,
                    view_dimension: *view_dimension,
                    multisampled: false,
                },
                Slot::Uniform => wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                Slot::Storage => wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Storage { read_only: true },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                Slot::Sampler => wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
            },
            count: None,
        })
        .collect();
    let group = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &entries,
    });
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &[Some(&group)],
        immediate_size: 0,
    });
    Layered {
        pipeline: full_screen(device, Some(&layout), source, fragment, format, blend, label),
        group,
    }
}

fn full_screen(
    device: &wgpu::Device,
    layout: Option<&wgpu::PipelineLayout>,
    source: &str,
    fragment: &str,
    format: wgpu::TextureFormat,
    blend: Option<wgpu::BlendState>,
    label: &str,
) -> wgpu::RenderPipeline {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout,
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_full"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: Default::default(),
        depth_stencil: None,
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some(fragment),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format,
                blend,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

fn pass<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    view: &wgpu::TextureView,
    load: wgpu::LoadOp<wgpu::Color>,
    label: &str,
) -> wgpu::RenderPass<'e> {
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some(label),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load,
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: None,
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    })
}

impl Passes {
    /// The pipelines for a frame of `frame_format` presented on a `surface_format` surface.
    /// `cube_overlay` is false where a cube array cannot be viewed as a 2D array (GL).
    pub fn new(
        device: &wgpu::Device,
        frame_format: wgpu::TextureFormat,
        surface_format: wgpu::TextureFormat,
        cube_overlay: bool,
    ) -> Result<Self, String> {
        let overlay_src = include_str!("overlay.wgsl");
        let heat_src = dpsm::wgsl::Composer::new()
            .compose(include_str!("heat.wgsl"))
            .map_err(|e| format!("the heat-map shader: {e}"))?;
        use wgpu::TextureViewDimension::{D2Array, D2};
        let atlas = layered(
            device,
            &[
                (0, Slot::Depth(D2)),
                (1, Slot::Uniform),
                (2, Slot::Storage),
                (4, Slot::Sampler),
            ],
            overlay_src,
            "fs_atlas",
            OVERLAY_FORMAT,
            None,
            "viewer atlas overlay",
        );
        let cube = cube_overlay.then(|| {
            layered(
                device,
                &[(1, Slot::Uniform), (3, Slot::Depth(D2Array)), (4, Slot::Sampler)],
                overlay_src,
                "fs_cube",
                OVERLAY_FORMAT,
                None,
                "viewer cube overlay",
            )
        });
        let heat = layered(
            device,
            &[(0, Slot::Depth(D2)), (1, Slot::Uniform), (2, Slot::Sampler)],
            &heat_src,
            "fs_heat",
            frame_format,
            Some(wgpu::BlendState::ALPHA_BLENDING),
            "viewer heat map",
        );
        // Depths are read by comparisons against this (see depth_at in the shaders).
        let nearest = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("viewer depth comparisons"),
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..Default::default()
        });
        let fragment = if surface_format.is_srgb() {
            "fs_blit"
        } else {
            "fs_blit_encode"
        };
        let blit = full_screen(
            device,
            None,
            include_str!("blit.wgsl"),
            fragment,
            surface_format,
            None,
            "viewer blit",
        );
        let uniform = |size: u64, label| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let overlay = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("viewer overlay"),
            size: wgpu::Extent3d {
                width: OVERLAY_SIZE,
                height: OVERLAY_SIZE,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: OVERLAY_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        Ok(Self {
            atlas,
            cube,
            heat,
            blit,
            nearest,
            overlay_uniform: uniform(size_of::<OverlayUniform>() as u64, "viewer overlay uniform"),
            boxes: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("viewer overlay tiles"),
                size: MAX_BOXES * size_of::<TileBox>() as u64,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            heat_uniform: uniform(size_of::<HeatUniform>() as u64, "viewer heat uniform"),
            overlay_view: overlay.create_view(&Default::default()),
            overlay_group: Cached::new(),
            heat_group: Cached::new(),
            blit_group: Cached::new(),
        })
    }

    /// The overlay texture's view, for the panel to register.
    pub fn overlay_view(&self) -> &wgpu::TextureView {
        &self.overlay_view
    }

    /// Whether the cube faces can be shown.
    pub fn has_cube_overlay(&self) -> bool {
        self.cube.is_some()
    }

    /// Draws the overlay: the square window of `span` texels from `origin` of `source`.
    pub fn draw_overlay(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        source: OverlaySource,
        origin: Vec2,
        span: f32,
    ) {
        let (pipeline, view, dimension, boxes, mode, slot) = match source {
            OverlaySource::Atlas(t, b) => (&self.atlas, t, wgpu::TextureViewDimension::D2, b, 0, 0),
            OverlaySource::Cube(t, slot) => match &self.cube {
                Some(p) => (p, t, wgpu::TextureViewDimension::D2Array, &[][..], 1, slot),
                None => return,
            },
        };
        let boxes = &boxes[..boxes.len().min(MAX_BOXES as usize)];
        queue.write_buffer(&self.boxes, 0, bytemuck::cast_slice(boxes));
        queue.write_buffer(
            &self.overlay_uniform,
            0,
            bytemuck::bytes_of(&OverlayUniform {
                origin: origin.to_array(),
                span,
                out_size: OVERLAY_SIZE as f32,
                box_count: boxes.len() as u32,
                mode,
                cube_slot: slot,
                _pad: 0,
            }),
        );
        let (uniform, boxes_buffer, nearest) = (&self.overlay_uniform, &self.boxes, &self.nearest);
        let group = self.overlay_group.get((view.clone(), mode), || {
            let texture_view = view.create_view(&wgpu::TextureViewDescriptor {
                dimension: Some(dimension),
                aspect: wgpu::TextureAspect::DepthOnly,
                ..Default::default()
            });
            let mut entries = vec![
                wgpu::BindGroupEntry {
                    binding: if mode == 0 { 0 } else { 3 },
                    resource: wgpu::BindingResource::TextureView(&texture_view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: uniform.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::Sampler(nearest),
                },
            ];
            if mode == 0 {
                entries.push(wgpu::BindGroupEntry {
                    binding: 2,
                    resource: boxes_buffer.as_entire_binding(),
                });
            }
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("viewer overlay"),
                layout: &pipeline.group,
                entries: &entries,
            })
        });
        let mut p = pass(
            encoder,
            &self.overlay_view,
            wgpu::LoadOp::Clear(wgpu::Color::BLACK),
            "viewer overlay",
        );
        p.set_pipeline(&pipeline.pipeline);
        p.set_bind_group(0, group, &[]);
        p.draw(0..3, 0..1);
    }

    /// Blends the heat map of `light` over `frame`, from the camera's depth.
    #[expect(
        clippy::too_many_arguments,
        reason = "the device, the frame's targets, the view and the light are each the caller's"
    )]
    pub fn draw_heat(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        frame: &wgpu::TextureView,
        depth: &wgpu::TextureView,
        view_proj: Mat4,
        view_size: Vec2,
        light: &HeatLight,
    ) {
        queue.write_buffer(
            &self.heat_uniform,
            0,
            bytemuck::bytes_of(&HeatUniform {
                inv_view_proj: view_proj.inverse().to_cols_array_2d(),
                light_position: light.position.to_array(),
                range: light.range,
                orientation: light.orientation.to_array(),
                view_size: view_size.to_array(),
                tile_size: light.tile_size,
                guard_scale: light.guard_scale,
                band_texels: BAND_TEXELS,
                opacity: 0.45,
                _pad: [0.0; 2],
            }),
        );
        let (layout, uniform, nearest) = (&self.heat.group, &self.heat_uniform, &self.nearest);
        let group = self.heat_group.get(depth.clone(), || {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("viewer heat map"),
                layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::TextureView(depth),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: uniform.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: wgpu::BindingResource::Sampler(nearest),
                    },
                ],
            })
        });
        let mut p = pass(encoder, frame, wgpu::LoadOp::Load, "viewer heat map");
        p.set_pipeline(&self.heat.pipeline);
        p.set_bind_group(0, group, &[]);
        p.draw(0..3, 0..1);
    }

    /// Copies `frame` onto the surface texture's view.
    pub fn blit(
        &mut self,
        device: &wgpu::Device,
        encoder: &mut wgpu::CommandEncoder,
        frame: &wgpu::TextureView,
        surface: &wgpu::TextureView,
    ) {
        let pipeline = &self.blit;
        let group = self.blit_group.get(frame.clone(), || {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("viewer blit"),
                layout: &pipeline.get_bind_group_layout(0),
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(frame),
                }],
            })
        });
        let mut p = pass(
            encoder,
            surface,
            wgpu::LoadOp::Clear(wgpu::Color::BLACK),
            "viewer blit",
        );
        p.set_pipeline(pipeline);
        p.set_bind_group(0, group, &[]);
        p.draw(0..3, 0..1);
    }
}
