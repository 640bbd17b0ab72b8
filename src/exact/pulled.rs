//! The GPU-driven exact pass that [`crate::UpdatePath::GpuDriven`] falls back to where the
//! drawn maps outgrow the direct tests' texel buffer (elsewhere it takes the record path's
//! setup, [`super::setup::SetupJobs::OnGpu`]): no records, the setup in the vertex stage (`vs_pulled` in `shaders/pass/shadow_exact.wgsl`). With the pairs
//! decided on the GPU ([`crate::gpu_cull`]) the CPU cannot size record batches, so each caster
//! is an indexed indirect draw of a quad per triangle and an instance per map its culling
//! kept; each vertex pulls its triangle and bounds it in its map's tile, and the fragment test
//! is the record path's, so the atlas is the same texel for texel.

use std::collections::HashMap;
use std::mem::size_of;

use super::geometry::{keep_geometry, GeometryKey, GpuPullParams, Prepared};
use crate::atlas::TileRect;
use crate::caster::{Caster, CasterProblem};
use crate::gpu::UniformArray;
use crate::hemisphere::GpuHemisphereParams;

/// The GPU-driven exact pass (`vs_pulled` in `shaders/pass/shadow_exact.wgsl`): the setup in the
/// vertex stage, an indexed indirect draw per caster whose instances the culling pass counts,
/// issued as one multi-draw per run of casters on the same geometry binding where the device
/// has [`wgpu::Features::INDIRECT_FIRST_INSTANCE`] (each draw's first instance is where its
/// caster's instance list starts), else one draw each.
pub(crate) struct Pulled {
    pipeline: wgpu::RenderPipeline,
    /// Group 0: the maps, the instance lists, the info uniform, the casters' parameters.
    maps_layout: wgpu::BindGroupLayout,
    /// Group 1: where a draw's instance list starts (a dynamic offset per caster without
    /// first instances).
    draw_layout: wgpu::BindGroupLayout,
    /// Group 2 for the vertex stage (the setup's is compute-only, so that adapters without
    /// storage buffers in vertex shaders keep the record path).
    geometry_layout: wgpu::BindGroupLayout,
    geometry: HashMap<GeometryKey, wgpu::BindGroup>,
    /// The casters of the last prepare.
    prepared: Prepared,
    buffers: PulledBuffers,
    info: wgpu::Buffer,
    draw_bases: UniformArray,
    /// Six indices per triangle over four vertices (two triangles per quad), for the largest
    /// caster so far.
    quads: wgpu::Buffer,
    quads_cap: u64,
    /// One multi-draw per geometry run (the device has indirect first instances).
    multi_draw: bool,
}

/// The per-update buffers of [`Pulled`] with their bind group; capacities in elements.
struct PulledBuffers {
    maps: wgpu::Buffer,
    instances: wgpu::Buffer,
    casters: wgpu::Buffer,
    group: wgpu::BindGroup,
    maps_cap: u64,
    instances_cap: u64,
    casters_cap: u64,
}

/// `DpsmPulledDraw` of `shaders/pass/shadow_exact.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuPulledDraw {
    pub(crate) base: u32,
    pub(crate) _pad: [u32; 3],
}

/// `DpsmPulledInfo` of `shaders/pass/shadow_exact.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuPulledInfo {
    pub(crate) maps: u32,
    pub(crate) atlas_size: f32,
    pub(crate) _pad: [u32; 2],
}

impl Pulled {
    /// Makes the GPU-driven pass (`depth_wgsl`: the exact depth pass, entry `vs_pulled`, into
    /// `format`).
    ///
    /// # Errors
    /// The message of a validation error (an adapter without storage buffers in vertex
    /// shaders, say).
    pub(crate) fn new(
        device: &wgpu::Device,
        depth_wgsl: String,
        format: wgpu::TextureFormat,
    ) -> Result<Self, String> {
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let label = "dpsm gpu-driven exact pass";
        let vertex = wgpu::ShaderStages::VERTEX;
        let uniform = |binding, size: u64, dynamic| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: vertex,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: dynamic,
                min_binding_size: wgpu::BufferSize::new(size),
            },
            count: None,
        };
        let maps_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &[
                crate::gpu::storage_entry(0, true, vertex),
                crate::gpu::storage_entry(1, true, vertex),
                uniform(2, size_of::<GpuPulledInfo>() as u64, false),
                crate::gpu::storage_entry(3, true, vertex),
            ],
        });
        let draw_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &[uniform(0, size_of::<GpuPulledDraw>() as u64, true)],
        });
        let geometry_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &[
                crate::gpu::storage_entry(0, true, vertex),
                crate::gpu::storage_entry(1, true, vertex),
            ],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[Some(&maps_layout), Some(&draw_layout), Some(&geometry_layout)],
            immediate_size: 0,
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(depth_wgsl.into()),
        });
        let pipeline = crate::raster::depth_only_pipeline(
            device,
            (&layout, &module, label),
            ("vs_pulled", Some("fs_main")),
            &[],
            wgpu::PrimitiveTopology::TriangleList,
            crate::raster::DepthStyle::frag_depth(format),
            None,
        );
        let info = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size_of::<GpuPulledInfo>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let buffers = PulledBuffers::new(device, &maps_layout, &info, (64, 64, 64));
        let draw_bases =
            UniformArray::new(device, &draw_layout, size_of::<GpuPulledDraw>() as u64, 64, label);
        let quads = quad_indices(device, 1024);
        if let Some(Some(e)) = crate::gpu::poll_ready(scope.pop()) {
            return Err(e.to_string());
        }
        Ok(Pulled {
            pipeline,
            maps_layout,
            draw_layout,
            geometry_layout,
            geometry: HashMap::new(),
            prepared: Prepared::default(),
            buffers,
            info,
            draw_bases,
            quads,
            quads_cap: 1024,
            multi_draw: device
                .features()
                .contains(wgpu::Features::INDIRECT_FIRST_INSTANCE),
        })
    }

    /// Checks `casters` ([`super::geometry::prepare`]) for [`Self::record`]; nothing is kept
    /// when one cannot be drawn.
    pub(crate) fn prepare(
        &mut self,
        device: &wgpu::Device,
        casters: &[Caster],
    ) -> Result<(), (usize, CasterProblem)> {
        crate::caster::refuse_masks(
            casters,
            "the GPU-driven exact update in the vertex stage (maps past one texel-buffer binding, or ExactOptions::direct_texels 0)",
        )?;
        self.prepared = super::geometry::prepare(casters, &device.limits(), |_| Ok(()))?;
        Ok(())
    }

    /// Drops the geometry bind groups (and so their hold on the casters' buffers), when
    /// another path takes the update.
    pub(crate) fn drop_geometry(&mut self) {
        self.geometry.clear();
    }

    /// Records the GPU-driven exact update (after [`Self::prepare`]): the culling pass `cull` lists, for every caster, the maps of
    /// `maps` it reaches (by `world_bounds`) and counts them into its indirect arguments; then
    /// one render pass over `atlas` drawing every caster with an indexed indirect draw, a quad
    /// (four vertices, six indices) per triangle and an instance per listed map. The pass
    /// clears the atlas (`load` false) or loads it and draws depth 1 over `clears`. Returns
    /// the draw calls recorded (multi-draws count once).
    #[expect(
        clippy::too_many_arguments,
        reason = "an internal pass entry takes each resource one update records with; bundling them would only rename the arguments"
    )]
    pub(crate) fn record(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        (atlas, atlas_size): (&wgpu::TextureView, u32),
        maps: &[GpuHemisphereParams],
        casters: &[Caster],
        world_bounds: &[Option<(glam::Vec3, f32)>],
        cull: &mut crate::gpu_cull::GpuCull,
        (load, clears, tile_clear): (bool, &[TileRect], &wgpu::RenderPipeline),
        (timestamps, counters): crate::counters::Instrument<'_>,
    ) -> Result<u32, (usize, CasterProblem)> {
        let p = self;
        let n = maps.len() as u64;
        let count = casters.len() as u64;
        // What the update's buffers must hold, checked before any grows (a refused update
        // leaves them as they were).
        let limits = device.limits();
        let binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        let most = p.prepared.draws.iter().map(|d| d.1 as u64).max().unwrap_or(0);
        let last = casters.len().saturating_sub(1);
        for (elements, bytes, limit, what) in [
            (
                count * n,
                count * n * 4,
                binding,
                "(caster, light, hemisphere) pairs of the GPU-driven update",
            ),
            (
                count,
                count * size_of::<GpuPullParams>() as u64,
                binding,
                "casters of the GPU-driven update",
            ),
            (
                most,
                most * 24,
                limits.max_buffer_size,
                "triangles of one caster in the GPU-driven update",
            ),
            // Without first instances each caster's list start is a dynamic offset.
            (
                count,
                if p.multi_draw {
                    0
                } else {
                    count * p.draw_bases.stride
                },
                limits.max_buffer_size.min(u32::MAX as u64),
                "casters of a GPU-driven update drawn one by one",
            ),
        ] {
            if bytes.next_power_of_two() > limit || elements * 6 > u32::MAX as u64 {
                return Err((
                    last,
                    CasterProblem::TooMany {
                        count: elements,
                        what,
                        bytes,
                    },
                ));
            }
        }
        let need = (n, count * n, count);
        let b = &p.buffers;
        if need.0 > b.maps_cap || need.1 > b.instances_cap || need.2 > b.casters_cap {
            let grow = |need: u64, cap: u64| need.max(cap).next_power_of_two();
            let caps = (
                grow(need.0, b.maps_cap),
                grow(need.1, b.instances_cap),
                grow(need.2, b.casters_cap),
            );
            p.buffers = PulledBuffers::new(device, &p.maps_layout, &p.info, caps);
        }
        let b = &p.buffers;
        if !maps.is_empty() {
            queue.write_buffer(&b.maps, 0, bytemuck::cast_slice(maps));
        }
        if !p.prepared.params.is_empty() {
            queue.write_buffer(&b.casters, 0, bytemuck::cast_slice(&p.prepared.params));
        }
        queue.write_buffer(
            &p.info,
            0,
            bytemuck::bytes_of(&GpuPulledInfo {
                maps: n as u32,
                atlas_size: atlas_size as f32,
                _pad: [0; 2],
            }),
        );
        // A multi-draw starts each caster's instances at its list; a draw per caster passes
        // the list's start in a uniform instead.
        let multi = p.multi_draw;
        if multi {
            p.draw_bases.write(queue, &[GpuPulledDraw::default()]);
        } else {
            p.draw_bases.reserve(device, &p.draw_layout, count.max(1));
            let bases: Vec<GpuPulledDraw> = (0..count)
                .map(|i| GpuPulledDraw {
                    base: (i * n) as u32,
                    _pad: [0; 3],
                })
                .collect();
            p.draw_bases.write(queue, &bases);
        }
        if most > p.quads_cap {
            p.quads_cap = most.next_power_of_two();
            p.quads = quad_indices(device, p.quads_cap);
        }
        // Six indices per triangle; the culling pass adds the instances.
        let triangles: Vec<u32> = p.prepared.draws.iter().map(|d| d.1).collect();
        cull.record(
            device,
            queue,
            encoder,
            casters,
            world_bounds,
            (n as u32, counters),
            &b.maps,
            &b.instances,
            |i, _| {
                let first_instance = if multi { i as u32 * n as u32 } else { 0 };
                [triangles[i] * 6, 0, 0, 0, first_instance]
            },
        )?;
        // The vertex stage's geometry groups for this update's keys.
        keep_geometry(
            device,
            &mut p.geometry,
            (&p.geometry_layout, None),
            &p.prepared.draws,
            "dpsm gpu-driven exact geometry",
        )?;
        let mut pass = crate::gpu::atlas_pass(
            encoder,
            atlas,
            "dpsm gpu-driven exact pass",
            load,
            (timestamps, counters),
        );
        if load {
            crate::gpu::clear_tiles(&mut pass, tile_clear, clears, atlas_size);
        }
        let mut calls = 0;
        if n == 0 {
            return Ok(0);
        }
        pass.set_pipeline(&p.pipeline);
        pass.set_bind_group(0, &b.group, &[]);
        pass.set_index_buffer(p.quads.slice(..), wgpu::IndexFormat::Uint32);
        let stride = crate::gpu_cull::ARGS_WORDS * 4;
        if multi {
            pass.set_bind_group(1, &p.draw_bases.bind_group, &[0]);
            // Runs of casters on one geometry binding (empty ones draw nothing).
            let mut start = 0;
            while start < p.prepared.draws.len() {
                let key = &p.prepared.draws[start].0;
                let end = start
                    + p.prepared.draws[start..]
                        .iter()
                        .take_while(|(k, _)| k == key)
                        .count();
                pass.set_bind_group(2, &p.geometry[key], &[]);
                pass.multi_draw_indexed_indirect(&cull.args, start as u64 * stride, (end - start) as u32);
                calls += 1;
                start = end;
            }
        } else {
            let mut bound: Option<&GeometryKey> = None;
            for (i, (key, triangles)) in p.prepared.draws.iter().enumerate() {
                if *triangles == 0 {
                    continue;
                }
                if bound != Some(key) {
                    pass.set_bind_group(2, &p.geometry[key], &[]);
                    bound = Some(key);
                }
                pass.set_bind_group(1, &p.draw_bases.bind_group, &[p.draw_bases.offset(i)]);
                pass.draw_indexed_indirect(&cull.args, i as u64 * stride);
                calls += 1;
            }
        }
        Ok(calls)
    }
}

impl PulledBuffers {
    fn new(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        info: &wgpu::Buffer,
        (maps_cap, instances_cap, casters_cap): (u64, u64, u64),
    ) -> Self {
        let buffer = |label, size| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let maps = buffer(
            "dpsm gpu-driven exact maps",
            maps_cap * size_of::<GpuHemisphereParams>() as u64,
        );
        let instances = buffer("dpsm gpu-driven exact instance lists", instances_cap * 4);
        let casters = buffer(
            "dpsm gpu-driven exact casters",
            casters_cap * size_of::<GpuPullParams>() as u64,
        );
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("dpsm gpu-driven exact pass"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: maps.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: instances.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: info.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: casters.as_entire_binding(),
                },
            ],
        });
        Self {
            maps,
            instances,
            casters,
            group,
            maps_cap,
            instances_cap,
            casters_cap,
        }
    }
}

/// The index buffer of `quads` quads: (4k, 4k+1, 4k+2), (4k+2, 4k+1, 4k+3) for quad k.
fn quad_indices(device: &wgpu::Device, quads: u64) -> wgpu::Buffer {
    use wgpu::util::DeviceExt;
    let indices: Vec<u32> = (0..quads as u32)
        .flat_map(|k| [0, 1, 2, 2, 1, 3].map(|c| 4 * k + c))
        .collect();
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("dpsm gpu-driven exact quads"),
        contents: bytemuck::cast_slice(&indices),
        usage: wgpu::BufferUsages::INDEX,
    })
}
