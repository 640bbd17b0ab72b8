//! The exact pass's record path, which [`crate::UpdatePath::PerMap`] and
//! [`crate::UpdatePath::Instanced`] take:
//!
//! - **Setup** (compute, `shaders/pass/exact_setup.wgsl`): a dispatch per run of jobs (one caster,
//!   consecutive maps of one batch; [`super::batches`]), one thread per (triangle, hemisphere)
//!   pair. Each thread pulls its triangle from the caster's own vertex and index buffers
//!   ([`super::geometry`]), bounds its image in the tile and appends a record (the covering
//!   quad in atlas clip space and the triangle in the hemisphere's frame) to its batch,
//!   counting it into the batch's draw-indirect arguments. Each triangle is pulled and bounded
//!   once per hemisphere, and triangles that reach no texel centre cost nothing downstream.
//! - **Depth** (`shaders/pass/shadow_exact.wgsl`): one indirect draw per batch, an instance (a
//!   four-vertex strip) per record, read as instance-rate vertex attributes (so the vertex
//!   stage needs no storage buffers); the fragment keeps a texel where its own ray meets the
//!   triangle.
//!
//! Batches bound the scratch memory: records of at most [`BATCH_RECORDS`] triangles (or the
//! largest caster's), each batch a compute pass and a render pass.

use std::collections::HashMap;
use std::mem::size_of;

use super::batches::{split_jobs, Batches};
use super::geometry::{keep_geometry, GeometryKey, GpuPullParams};
use crate::atlas::TileRect;
use crate::caster::{check_record_count, Caster, CasterProblem};
use crate::gpu::UniformArray;
use crate::hemisphere::GpuHemisphereParams;

/// Records one batch may hold (96 bytes each): 32 MiB of scratch.
pub(crate) const BATCH_RECORDS: u64 = 1 << 18;
/// Bytes of one record (`DpsmExactRecord`).
const RECORD_BYTES: u64 = 96;

/// One setup dispatch; matches `DpsmSetupJob`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct GpuSetupJob {
    /// The run's first map in the maps buffer (each run's maps are written there in order).
    first: u32,
    batch: u32,
    /// Maps in the run: the dispatch has `triangles × count` threads.
    count: u32,
    triangles: u32,
    atlas_size: f32,
    _pad: [u32; 3],
}

/// What one [`ExactPass::record`] drew.
pub(crate) struct ExactStats {
    /// Indirect draws (one per batch).
    pub(crate) draws: u32,
    /// Setup dispatches (one per caster and map with triangles).
    pub(crate) dispatches: u32,
    /// Triangles set up, summed over the hemispheres.
    pub(crate) triangles: u64,
}

/// The exact coverage pass: setup and depth pipelines, the per-caster parameters and
/// geometry bind groups, the maps, the record scratch and the indirect arguments.
pub(crate) struct ExactPass {
    params_layout: wgpu::BindGroupLayout,
    geometry_layout: wgpu::BindGroupLayout,
    scratch_layout: wgpu::BindGroupLayout,
    job_layout: wgpu::BindGroupLayout,
    setup: wgpu::ComputePipeline,
    depth: wgpu::RenderPipeline,
    params: UniformArray,
    jobs: UniformArray,
    geometry: HashMap<GeometryKey, wgpu::BindGroup>,
    /// Per caster of the last prepare: its geometry key and its triangles.
    draws: Vec<(GeometryKey, u32)>,
    /// Maps (hemisphere records), records and indirect arguments, with their bind group;
    /// capacities in elements.
    scratch: Option<Scratch>,
}

struct Scratch {
    maps: wgpu::Buffer,
    records: wgpu::Buffer,
    args: wgpu::Buffer,
    group: wgpu::BindGroup,
    maps_cap: u64,
    records_cap: u64,
    args_cap: u64,
}

fn dynamic_uniform_layout(device: &wgpu::Device, label: &str, size: u64) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: true,
                min_binding_size: wgpu::BufferSize::new(size),
            },
            count: None,
        }],
    })
}

impl ExactPass {
    /// The pass's pipelines (`setup_wgsl`: entry `main`; `depth_wgsl`: `vs_main`, `fs_main`)
    /// into `format` depth targets.
    ///
    /// # Errors
    /// The message of a validation error from wgpu (a shader or a pipeline), caught in an
    /// error scope.
    pub(crate) fn new(
        device: &wgpu::Device,
        setup_wgsl: String,
        depth_wgsl: String,
        format: wgpu::TextureFormat,
    ) -> Result<Self, String> {
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let label = "dpsm exact coverage";
        let params_layout = dynamic_uniform_layout(device, label, size_of::<GpuPullParams>() as u64);
        let job_layout = dynamic_uniform_layout(device, label, size_of::<GpuSetupJob>() as u64);
        let geometry_layout = super::geometry::geometry_layout(device);
        let compute = wgpu::ShaderStages::COMPUTE;
        let scratch_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &[
                crate::gpu::storage_entry(0, true, compute),
                crate::gpu::storage_entry(1, false, compute),
                crate::gpu::storage_entry(2, false, compute),
            ],
        });
        let setup_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[
                Some(&scratch_layout),
                Some(&params_layout),
                Some(&geometry_layout),
                Some(&job_layout),
            ],
            immediate_size: 0,
        });
        let setup_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("dpsm exact coverage setup"),
            source: wgpu::ShaderSource::Wgsl(setup_wgsl.into()),
        });
        let setup = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("dpsm exact coverage setup"),
            layout: Some(&setup_layout),
            module: &setup_module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        let depth_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[],
            immediate_size: 0,
        });
        let depth_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("dpsm exact shadow pass"),
            source: wgpu::ShaderSource::Wgsl(depth_wgsl.into()),
        });
        let attributes = wgpu::vertex_attr_array![
            0 => Float32x4, 1 => Float32x4, 2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4
        ];
        let buffers = [Some(wgpu::VertexBufferLayout {
            array_stride: RECORD_BYTES,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &attributes,
        })];
        // One four-vertex strip (the covering quad) per instance.
        let depth = crate::raster::depth_only_pipeline(
            device,
            (&depth_layout, &depth_module, "dpsm exact shadow pass"),
            "vs_main",
            &buffers,
            wgpu::PrimitiveTopology::TriangleStrip,
            crate::raster::DepthStyle::frag_depth(format),
            None,
        );
        let params = UniformArray::new(
            device,
            &params_layout,
            size_of::<GpuPullParams>() as u64,
            64,
            label,
        );
        let jobs = UniformArray::new(device, &job_layout, size_of::<GpuSetupJob>() as u64, 256, label);
        if let Some(Some(e)) = crate::gpu::poll_ready(scope.pop()) {
            return Err(e.to_string());
        }
        Ok(Self {
            params_layout,
            geometry_layout,
            scratch_layout,
            job_layout,
            setup,
            depth,
            params,
            jobs,
            geometry: HashMap::new(),
            draws: Vec::new(),
            scratch: None,
        })
    }

    /// Checks `casters` ([`super::geometry::prepare`], and that each caster fits a batch),
    /// uploads their parameters and makes the geometry bind groups they need; call once per
    /// update before [`Self::record`]. `Err((index, reason))` for the first caster that cannot
    /// be drawn; nothing is uploaded then.
    pub(crate) fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        casters: &[Caster],
    ) -> Result<(), (usize, CasterProblem)> {
        let limits = device.limits();
        check_record_count(casters.len(), &limits, self.params.stride)?;
        let batch_limit = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size) / RECORD_BYTES;
        // A caster's records must fit one batch's binding.
        let prepared = super::geometry::prepare(casters, &limits, |c| {
            let triangles = c.range.len() as u64 / 3;
            if triangles > batch_limit {
                return Err(CasterProblem::Triangles {
                    triangles,
                    bytes: triangles * RECORD_BYTES,
                });
            }
            Ok(())
        })?;
        self.params
            .reserve(device, &self.params_layout, casters.len() as u64);
        self.params.write(queue, &prepared.params);
        keep_geometry(
            device,
            &mut self.geometry,
            &self.geometry_layout,
            &prepared.draws,
            "dpsm exact coverage geometry",
        );
        self.draws = prepared.draws;
        Ok(())
    }

    /// Drops the geometry bind groups (and so their hold on the casters' buffers), when
    /// another path takes the update.
    pub(crate) fn drop_geometry(&mut self) {
        self.geometry.clear();
    }

    /// Grows the scratch buffers to hold `maps` maps, `records` records and `batches`
    /// argument sets (to powers of two), remaking their bind group.
    fn reserve(&mut self, device: &wgpu::Device, maps: u64, records: u64, batches: u64) {
        let fits = self
            .scratch
            .as_ref()
            .is_some_and(|s| s.maps_cap >= maps && s.records_cap >= records && s.args_cap >= batches);
        if fits {
            return;
        }
        let old = self.scratch.as_ref();
        let grow = |need: u64, cap: Option<u64>| need.max(cap.unwrap_or(1)).next_power_of_two();
        let maps_cap = grow(maps, old.map(|s| s.maps_cap));
        // Powers of two, but never past one storage binding (prepare() checked `records` fits).
        let limits = device.limits();
        let records_limit = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size) / RECORD_BYTES;
        let records_cap = grow(records, old.map(|s| s.records_cap)).min(records_limit.max(records));
        let args_cap = grow(batches, old.map(|s| s.args_cap));
        let buffer = |label, size, usage| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage,
                mapped_at_creation: false,
            })
        };
        use wgpu::BufferUsages as U;
        let maps = buffer(
            "dpsm exact maps",
            maps_cap * size_of::<GpuHemisphereParams>() as u64,
            U::STORAGE | U::COPY_DST,
        );
        let records = buffer(
            "dpsm exact records",
            records_cap * RECORD_BYTES,
            U::STORAGE | U::VERTEX,
        );
        let args = buffer(
            "dpsm exact draw arguments",
            args_cap * 16,
            U::STORAGE | U::INDIRECT | U::COPY_DST,
        );
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("dpsm exact scratch"),
            layout: &self.scratch_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: maps.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: records.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: args.as_entire_binding(),
                },
            ],
        });
        self.scratch = Some(Scratch {
            maps,
            records,
            args,
            group,
            maps_cap,
            records_cap,
            args_cap,
        });
    }

    /// Records the exact update into `encoder`: for each job `(caster, map)` (caster `i` of
    /// the last [`Self::prepare`], index into `maps`), the setup dispatch, then per batch one
    /// render pass over `atlas` with one indirect draw. The first render pass clears the
    /// atlas (`load` false) or loads it and draws depth 1 over each of `clears` with
    /// `tile_clear`. `timestamps` (query set, begin, end) frames the whole update where given.
    #[expect(
        clippy::too_many_arguments,
        reason = "an internal pass entry takes each resource one update records with; bundling them would only rename the arguments"
    )]
    pub(crate) fn record(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        atlas: &wgpu::TextureView,
        atlas_size: u32,
        maps: &[GpuHemisphereParams],
        jobs: &[(usize, usize)],
        load: bool,
        clears: &[TileRect],
        tile_clear: &wgpu::RenderPipeline,
        timestamps: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<ExactStats, CasterProblem> {
        // Every job's uniform must fit one buffer that dynamic offsets (u32) reach.
        let limits = device.limits();
        if (jobs.len() as u64)
            .next_power_of_two()
            .saturating_mul(self.jobs.stride)
            > limits.max_buffer_size.min(u32::MAX as u64)
        {
            return Err(CasterProblem::TooMany {
                count: jobs.len() as u64,
                what: "(caster, hemisphere) setup jobs",
                bytes: (jobs.len() as u64)
                    .next_power_of_two()
                    .saturating_mul(self.jobs.stride),
            });
        }
        // Batches of at most BATCH_RECORDS records, runs of one caster's maps (see
        // super::batches); prepare() checked that a caster larger than a batch fits a binding.
        let Batches {
            batches,
            runs,
            maps: run_maps,
            peak,
        } = split_jobs(jobs, |caster| self.draws[caster].1 as u64, BATCH_RECORDS);
        let gpu_jobs: Vec<GpuSetupJob> = runs
            .iter()
            .map(|r| GpuSetupJob {
                first: r.first,
                batch: r.batch,
                count: r.count,
                triangles: r.triangles,
                atlas_size: atlas_size as f32,
                _pad: [0; 3],
            })
            .collect();
        let run_maps: Vec<GpuHemisphereParams> = run_maps.iter().map(|&m| maps[m]).collect();
        self.reserve(
            device,
            run_maps.len().max(1) as u64,
            peak.max(1),
            batches.len() as u64,
        );
        self.jobs.reserve(device, &self.job_layout, gpu_jobs.len() as u64);
        self.jobs.write(queue, &gpu_jobs);
        // prepare() set up the geometry; reserve() the scratch.
        let Some(scratch) = self.scratch.as_ref() else {
            unreachable!("reserved above")
        };
        if !run_maps.is_empty() {
            queue.write_buffer(&scratch.maps, 0, bytemuck::cast_slice(&run_maps));
        }
        let args: Vec<[u32; 4]> = batches.iter().map(|_| [4, 0, 0, 0]).collect();
        queue.write_buffer(&scratch.args, 0, bytemuck::cast_slice(&args));
        let (query_set, begin, end) = match timestamps {
            Some(t) => (
                Some(t.query_set),
                t.beginning_of_pass_write_index,
                t.end_of_pass_write_index,
            ),
            None => (None, None, None),
        };
        let mut stats = ExactStats {
            draws: 0,
            dispatches: 0,
            triangles: 0,
        };
        let last = batches.len() - 1;
        for (b, range) in batches.iter().enumerate() {
            // Setup: the batch's records all go to the front of the scratch buffer, so each
            // batch's render pass must be recorded before the next batch's setup.
            {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("dpsm exact coverage setup"),
                    timestamp_writes: query_set.filter(|_| b == 0).map(|q| {
                        wgpu::ComputePassTimestampWrites {
                            query_set: q,
                            beginning_of_pass_write_index: begin,
                            end_of_pass_write_index: None,
                        }
                    }),
                });
                pass.set_pipeline(&self.setup);
                pass.set_bind_group(0, &scratch.group, &[]);
                let mut bound: Option<&GeometryKey> = None;
                for j in range.clone() {
                    let caster = runs[j].caster;
                    let (key, triangles) = &self.draws[caster];
                    if *triangles == 0 {
                        continue;
                    }
                    if bound != Some(key) {
                        // prepare() made a group for every key it recorded.
                        pass.set_bind_group(2, &self.geometry[key], &[]);
                        bound = Some(key);
                    }
                    pass.set_bind_group(1, &self.params.bind_group, &[self.params.offset(caster)]);
                    pass.set_bind_group(3, &self.jobs.bind_group, &[self.jobs.offset(j)]);
                    let count = gpu_jobs[j].count;
                    let groups = (triangles * count).div_ceil(64);
                    let max = limits.max_compute_workgroups_per_dimension;
                    pass.dispatch_workgroups(groups.min(max), groups.div_ceil(max), 1);
                    stats.triangles += *triangles as u64 * count as u64;
                    stats.dispatches += 1;
                }
            }
            let timestamps = query_set
                .filter(|_| b == last)
                .map(|q| wgpu::RenderPassTimestampWrites {
                    query_set: q,
                    beginning_of_pass_write_index: None,
                    end_of_pass_write_index: end,
                });
            let mut pass = crate::gpu::atlas_pass(
                encoder,
                atlas,
                "dpsm exact shadow pass",
                b > 0 || load,
                timestamps,
            );
            if b == 0 {
                crate::gpu::clear_tiles(&mut pass, tile_clear, clears, atlas_size);
            }
            // No job: the pass only clears.
            if !range.is_empty() {
                pass.set_pipeline(&self.depth);
                pass.set_vertex_buffer(0, scratch.records.slice(..));
                pass.draw_indirect(&scratch.args, b as u64 * 16);
                stats.draws += 1;
            }
        }
        Ok(stats)
    }
}
