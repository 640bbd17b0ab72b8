//! GPU-driven culling for [`crate::UpdatePath::GpuDriven`] (the instanced raster pass,
//! and the exact pass whose setup runs in the vertex stage):
//! a compute pass tests every (caster, light hemisphere) pair by bounding sphere on the GPU
//! (`shaders/pass/gpu_cull.wgsl`, the twin of the CPU's `reaches`), lists the maps each caster
//! reaches and counts them into the caster's indirect draw arguments, so that the CPU records
//! one indirect draw per caster whatever the lights: its work no longer grows with
//! casters × lights.

use std::mem::size_of;

use glam::Vec3;

use crate::caster::Caster;
use crate::caster::CasterProblem;

/// Words of one caster's indirect arguments (the indexed layout; a non-indexed draw reads the
/// first four, whose word 1 is the instance count too).
pub(crate) const ARGS_WORDS: u64 = 5;

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct GpuCullBounds {
    center: [f32; 3],
    radius: f32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct GpuCullInfo {
    maps: u32,
    casters: u32,
    stride: u32,
    _pad: u32,
}

/// The culling pipeline and its per-update buffers (grown on demand).
pub(crate) struct GpuCull {
    layout: wgpu::BindGroupLayout,
    pipeline: wgpu::ComputePipeline,
    bounds: wgpu::Buffer,
    /// The indirect arguments, [`ARGS_WORDS`] words per caster.
    pub(crate) args: wgpu::Buffer,
    info: wgpu::Buffer,
    capacity: u64,
    /// The bind group of the last update, with the maps and instance buffers it was made for:
    /// remade only when a buffer changes.
    group: Option<(wgpu::Buffer, wgpu::Buffer, wgpu::BindGroup)>,
}

impl GpuCull {
    pub(crate) fn new(device: &wgpu::Device) -> Self {
        let storage =
            |binding, read_only| crate::gpu::storage_entry(binding, read_only, wgpu::ShaderStages::COMPUTE);
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dpsm gpu cull"),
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
                        min_binding_size: wgpu::BufferSize::new(size_of::<GpuCullInfo>() as u64),
                    },
                    count: None,
                },
            ],
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("dpsm gpu cull"),
            source: wgpu::ShaderSource::Wgsl(crate::wgsl::pass("dpsm::pass::gpu_cull").into()),
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("dpsm gpu cull"),
            layout: Some(&device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("dpsm gpu cull"),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            })),
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        let info = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dpsm gpu cull info"),
            size: size_of::<GpuCullInfo>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let (bounds, args) = Self::buffers(device, 64);
        Self {
            layout,
            pipeline,
            bounds,
            args,
            info,
            capacity: 64,
            group: None,
        }
    }

    fn buffers(device: &wgpu::Device, casters: u64) -> (wgpu::Buffer, wgpu::Buffer) {
        let bounds = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dpsm gpu cull bounds"),
            size: casters * size_of::<GpuCullBounds>() as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let args = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dpsm gpu cull draw arguments"),
            size: casters * ARGS_WORDS * 4,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::INDIRECT | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        (bounds, args)
    }

    /// Drops the cached bind group when it was made for buffers other than `maps_buffer` and
    /// `instances` (they were reallocated by an update that does not cull on the GPU): the
    /// group would otherwise keep the old buffers alive until the next GPU-driven update.
    pub(crate) fn release_stale(&mut self, maps_buffer: &wgpu::Buffer, instances: &wgpu::Buffer) {
        if self
            .group
            .as_ref()
            .is_some_and(|(m, i, _)| m != maps_buffer || i != instances)
        {
            self.group = None;
        }
    }

    /// Uploads the casters' bounds and their draw arguments (`args_of` each caster's index and
    /// the caster; the pass counts word 1, the instance count, up from 0) and records the
    /// culling pass, which fills `instances` (`maps` entries per caster) over the maps in
    /// `maps_buffer`, counted by `counters` where given.
    #[expect(
        clippy::too_many_arguments,
        reason = "an internal pass entry takes each resource one update records with; bundling them would only rename the arguments"
    )]
    pub(crate) fn record(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        world_bounds: &[Option<(Vec3, f32)>],
        (maps, counters): (u32, Option<&crate::counters::WorkCounters>),
        maps_buffer: &wgpu::Buffer,
        instances: &wgpu::Buffer,
        args_of: impl Fn(usize, &Caster) -> [u32; ARGS_WORDS as usize],
    ) -> Result<(), (usize, CasterProblem)> {
        let n = casters.len() as u64;
        let limits = device.limits();
        let pairs = n * maps as u64;
        if pairs * 4 > limits.max_storage_buffer_binding_size.min(limits.max_buffer_size)
            || pairs > u32::MAX as u64
        {
            return Err((
                casters.len().saturating_sub(1),
                CasterProblem::TooMany {
                    count: pairs,
                    what: "(caster, light, hemisphere) pairs of the GPU-driven update",
                    bytes: pairs * 4,
                },
            ));
        }
        if n > self.capacity {
            self.capacity = n.next_power_of_two();
            (self.bounds, self.args) = Self::buffers(device, self.capacity);
            self.group = None;
        }
        if n == 0 {
            return Ok(());
        }
        let bounds: Vec<GpuCullBounds> = world_bounds
            .iter()
            .map(|b| match b {
                Some((c, r)) => GpuCullBounds {
                    center: c.to_array(),
                    radius: *r,
                },
                None => GpuCullBounds {
                    center: [0.0; 3],
                    radius: -1.0,
                },
            })
            .collect();
        let args: Vec<[u32; ARGS_WORDS as usize]> = casters
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let mut a = args_of(i, c);
                a[1] = 0;
                a
            })
            .collect();
        queue.write_buffer(&self.bounds, 0, bytemuck::cast_slice(&bounds));
        queue.write_buffer(&self.args, 0, bytemuck::cast_slice(&args));
        queue.write_buffer(
            &self.info,
            0,
            bytemuck::bytes_of(&GpuCullInfo {
                maps,
                casters: n as u32,
                stride: ARGS_WORDS as u32,
                _pad: 0,
            }),
        );
        let fresh = self
            .group
            .as_ref()
            .is_some_and(|(m, i, _)| m == maps_buffer && i == instances);
        if !fresh {
            let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("dpsm gpu cull"),
                layout: &self.layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: maps_buffer.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: self.bounds.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: instances.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: self.args.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 4,
                        resource: self.info.as_entire_binding(),
                    },
                ],
            });
            self.group = Some((maps_buffer.clone(), instances.clone(), group));
        }
        let Some((_, _, group)) = &self.group else {
            unreachable!("made above")
        };
        let pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("dpsm gpu cull"),
            timestamp_writes: None,
        });
        let mut pass = crate::counters::compute(pass, counters);
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, group, &[]);
        let groups = (pairs as u32).div_ceil(64);
        let max = limits.max_compute_workgroups_per_dimension;
        pass.dispatch_workgroups(groups.min(max), groups.div_ceil(max), 1);
        Ok(())
    }
}
