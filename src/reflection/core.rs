//! What the paraboloid and cube probes share: their textures, the probe pass's targets and
//! uniforms, the prefilter that fills the mip chain, and the update bookkeeping
//! ([`ProbeCore`]).

use std::mem::size_of;

use glam::{Quat, Vec3};

use super::prefilter::Prefilter;
use super::probe::{
    GpuProbe, GpuProbeView, ProbeKind, ProbeSettings, ProbeUpdate, ReflectionError, COLOR_FORMAT,
    DEPTH_FORMAT, REQUIRED_FEATURES,
};

/// The tile scale `s` of a probe: `1 + guard` for paraboloids, 1 (unused) for cubes.
fn guard_scale(kind: ProbeKind, settings: &ProbeSettings) -> f32 {
    match kind {
        ProbeKind::Paraboloid => crate::projection::guard_scale(settings.guard),
        ProbeKind::Cube => 1.0,
    }
}

/// The texture, targets, sampling resources and prefilter that both probe kinds hold.
pub(crate) struct ProbeCore {
    pub(super) kind: ProbeKind,
    pub(super) settings: ProbeSettings,
    pub(super) levels: u32,
    pub(super) texture: wgpu::Texture,
    /// Where a paraboloid probe's passes render (level 0 is resolved from it); none for cubes.
    pub(super) _capture: Option<wgpu::Texture>,
    pub(super) targets: Vec<wgpu::TextureView>,
    pub(super) depth_view: wgpu::TextureView,
    pub(super) sample_view: wgpu::TextureView,
    pub(super) sampler: wgpu::Sampler,
    pub(super) uniform: wgpu::Buffer,
    pub(super) prefilter: Prefilter,
    pub(super) dirty: bool,
}

impl ProbeCore {
    pub(super) fn new(
        device: &wgpu::Device,
        kind: ProbeKind,
        settings: ProbeSettings,
    ) -> Result<ProbeCore, ReflectionError> {
        let missing = REQUIRED_FEATURES - device.features();
        if !missing.is_empty() {
            return Err(ReflectionError::MissingFeatures(missing));
        }
        settings.validate(device)?;
        let levels = settings.level_count();
        let layers = kind.targets();
        let size = settings.size;
        let label = match kind {
            ProbeKind::Paraboloid => "dpsm paraboloid probe",
            ProbeKind::Cube => "dpsm cube probe",
        };
        crate::gpu::scoped(device, || -> Result<ProbeCore, ReflectionError> {
            let texture = device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: size,
                    height: size,
                    depth_or_array_layers: layers,
                },
                mip_level_count: levels,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: COLOR_FORMAT,
                // A cube probe's passes render level 0 itself; a paraboloid's render the capture.
                usage: match kind {
                    ProbeKind::Cube => wgpu::TextureUsages::RENDER_ATTACHMENT,
                    ProbeKind::Paraboloid => wgpu::TextureUsages::empty(),
                } | wgpu::TextureUsages::TEXTURE_BINDING
                    | wgpu::TextureUsages::STORAGE_BINDING
                    | wgpu::TextureUsages::COPY_SRC
                    // The prefilter's scratch copies its lobes in where no dispatch may read and
                    // write one texture (wgpu's GL backend).
                    | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            });
            // On wgpu's GL backend six square layers are a GL cube map, whose faces wgpu can copy
            // into but not out of (its framebuffer attachment takes the cube target, not a
            // face's): a cube probe's passes render a capture of seven layers there, which the
            // prefilter copies into level 0 and its box chain.
            let gl_cube = kind == ProbeKind::Cube && device.adapter_info().backend == wgpu::Backend::Gl;
            let capture = (kind == ProbeKind::Paraboloid || gl_cube).then(|| {
                device.create_texture(&wgpu::TextureDescriptor {
                    label: Some("dpsm probe capture"),
                    size: wgpu::Extent3d {
                        width: size,
                        height: size,
                        depth_or_array_layers: if gl_cube { layers + 1 } else { layers },
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format: COLOR_FORMAT,
                    usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                        | wgpu::TextureUsages::TEXTURE_BINDING
                        | wgpu::TextureUsages::COPY_SRC,
                    view_formats: &[],
                })
            });
            let targets = (0..layers)
                .map(|layer| {
                    capture
                        .as_ref()
                        .unwrap_or(&texture)
                        .create_view(&wgpu::TextureViewDescriptor {
                            label: Some(label),
                            dimension: Some(wgpu::TextureViewDimension::D2),
                            base_mip_level: 0,
                            mip_level_count: Some(1),
                            base_array_layer: layer,
                            array_layer_count: Some(1),
                            ..Default::default()
                        })
                })
                .collect();
            let depth = device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: size,
                    height: size,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: DEPTH_FORMAT,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                view_formats: &[],
            });
            let sample_view = texture.create_view(&wgpu::TextureViewDescriptor {
                label: Some(label),
                dimension: Some(match kind {
                    ProbeKind::Paraboloid => wgpu::TextureViewDimension::D2Array,
                    ProbeKind::Cube => wgpu::TextureViewDimension::Cube,
                }),
                ..Default::default()
            });
            let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
                label: Some(label),
                address_mode_u: wgpu::AddressMode::ClampToEdge,
                address_mode_v: wgpu::AddressMode::ClampToEdge,
                address_mode_w: wgpu::AddressMode::ClampToEdge,
                mag_filter: wgpu::FilterMode::Linear,
                min_filter: wgpu::FilterMode::Linear,
                mipmap_filter: wgpu::MipmapFilterMode::Linear,
                ..Default::default()
            });
            let uniform = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size_of::<GpuProbe>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let prefilter = Prefilter::new(
                device,
                &texture,
                capture.as_ref(),
                kind,
                &settings,
                guard_scale(kind, &settings),
                levels,
            );
            Ok(ProbeCore {
                kind,
                settings,
                levels,
                texture,
                _capture: capture,
                targets,
                depth_view: depth.create_view(&Default::default()),
                sample_view,
                sampler,
                uniform,
                prefilter,
                dirty: true,
            })
        })
        .map_err(|e| match e {
            wgpu::Error::OutOfMemory { .. } => ReflectionError::OutOfMemory,
            e => ReflectionError::Gpu(e.to_string()),
        })?
    }

    pub(super) fn guard_scale(&self) -> f32 {
        guard_scale(self.kind, &self.settings)
    }

    pub(super) fn write_uniform(&self, queue: &wgpu::Queue, position: Vec3, orientation: Quat) {
        let (parallax, min, max) = match self.settings.parallax {
            Some(b) => (1, b.min, b.max),
            None => (0, Vec3::ZERO, Vec3::ZERO),
        };
        let probe = GpuProbe {
            position: position.to_array(),
            max_lod: (self.levels - 1) as f32,
            orientation: orientation.to_array(),
            box_min: min.to_array(),
            guard_scale: self.guard_scale(),
            box_max: max.to_array(),
            parallax,
        };
        queue.write_buffer(&self.uniform, 0, bytemuck::bytes_of(&probe));
    }

    pub(super) fn check_target(&self, index: u32) -> Result<(), ReflectionError> {
        let targets = self.kind.targets();
        if index >= targets {
            return Err(ReflectionError::NoSuchTarget { index, targets });
        }
        Ok(())
    }

    pub(super) fn view(
        &self,
        index: u32,
        position: Vec3,
        orientation: Quat,
    ) -> Result<GpuProbeView, ReflectionError> {
        self.check_target(index)?;
        Ok(GpuProbeView {
            position: position.to_array(),
            range: self.settings.range,
            orientation: orientation.to_array(),
            kind: self.kind.index(),
            target_index: index,
            size: self.settings.size as f32,
            guard_scale: self.guard_scale(),
        })
    }

    pub(super) fn scratch_bytes(&self) -> u64 {
        let side = self.settings.size as u64;
        let capture = match self.kind {
            ProbeKind::Paraboloid => 2 * side * side * 8,
            ProbeKind::Cube => 0,
        };
        capture + side * side * 4
    }

    pub(super) fn memory_bytes(&self) -> u64 {
        let bytes_per_texel = 8;
        (0..self.levels)
            .map(|l| {
                let side = (self.settings.size >> l).max(1) as u64;
                side * side * self.kind.targets() as u64 * bytes_per_texel
            })
            .sum()
    }

    pub(super) fn begin_pass<'e>(
        &self,
        encoder: &'e mut wgpu::CommandEncoder,
        index: u32,
        clear: wgpu::Color,
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<wgpu::RenderPass<'e>, ReflectionError> {
        self.check_target(index)?;
        // Alpha 0 marks the capture texels no triangle covered (the resolve closes those
        // along the rim); the lit pass writes alpha 1.
        let clear = wgpu::Color { a: 0.0, ..clear };
        Ok(encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("dpsm probe pass"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &self.targets[index as usize],
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(clear),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes,
            occlusion_query_set: None,
            multiview_mask: None,
        }))
    }

    pub(super) fn finish_update(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        timestamp_writes: Option<wgpu::ComputePassTimestampWrites<'_>>,
    ) {
        self.prefilter.record(encoder, timestamp_writes);
        self.dirty = false;
    }

    pub(super) fn needs_update(&self) -> bool {
        self.dirty || self.settings.update == ProbeUpdate::EveryFrame
    }

    pub(super) fn sampling_entries(&self, first_binding: u32) -> [wgpu::BindGroupEntry<'_>; 3] {
        [
            wgpu::BindGroupEntry {
                binding: first_binding,
                resource: self.uniform.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: first_binding + 1,
                resource: wgpu::BindingResource::TextureView(&self.sample_view),
            },
            wgpu::BindGroupEntry {
                binding: first_binding + 2,
                resource: wgpu::BindingResource::Sampler(&self.sampler),
            },
        ]
    }
}
