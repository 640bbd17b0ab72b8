//! The exact coverage pass ([`crate::coverage`]): vertex pulling and the two stages.
//!
//! - **Setup** (compute, `shaders/exact_setup.wgsl`): a dispatch per caster, one thread per
//!   (triangle, hemisphere) pair it reaches (the jobs are sorted by caster and a caster's
//!   hemispheres' parameters written next to each other). Each thread pulls its triangle from the caster's own vertex and
//!   index buffers (bound as read-only storage, with the parameters that say where the
//!   positions are), bounds its image in the tile and appends a record (the covering quad in
//!   atlas clip space and the triangle in the hemisphere's frame) to its batch, counting it
//!   into the batch's draw-indirect arguments. Each triangle is pulled and bounded once per
//!   hemisphere, not once per vertex of what covers it, and triangles that reach no texel
//!   centre cost nothing downstream.
//! - **Depth** (`shaders/shadow_exact.wgsl`): one indirect draw per batch, an instance (a
//!   four-vertex strip) per record, read as instance-rate vertex attributes (so the vertex
//!   stage needs no storage buffers); the fragment keeps a texel where its own ray meets the
//!   triangle.
//!
//! Batches bound the scratch memory: records of at most [`BATCH_RECORDS`] triangles (or the
//! largest caster's), each batch a compute pass and a render pass.

use crate::errors::CasterProblem;
use std::collections::HashMap;
use std::mem::size_of;
use std::ops::Range;

use crate::atlas::TileRect;
use crate::caster::{check_caster, Caster};
use crate::gpu::UniformArray;
use crate::shadow::GpuHemisphereParams;

/// Per caster uniform of the exact passes; matches `DpsmPullParams`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuPullParams {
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
    fn of(
        slice: &wgpu::BufferSlice<'_>,
        limits: &wgpu::Limits,
        what: &'static str,
    ) -> Result<Self, CasterProblem> {
        let buffer = slice.buffer();
        if !buffer.usage().contains(wgpu::BufferUsages::STORAGE) {
            return Err(CasterProblem::NoStorage(what));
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
            return Err(CasterProblem::SliceOverBinding {
                buffer: what,
                start: slice.offset(),
                end: slice.offset() + slice.size(),
                limit,
            });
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
/// window again for a non-indexed caster). `wgpu::Buffer` hashes by identity, so the key is
/// stable although clippy sees interior mutability in it.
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
    /// Per caster of the last prepare: its parameters (the GPU-driven pass uploads them as
    /// an array).
    pull_records: Vec<GpuPullParams>,
    /// Maps (hemisphere records), records and indirect arguments, with their bind group;
    /// capacities in elements.
    scratch: Option<Scratch>,
    /// The GPU-driven pass, made on first use (boxed: most updates never make it).
    pulled: Option<Box<Pulled>>,
}

/// The GPU-driven exact pass (`vs_pulled` in `shaders/shadow_exact.wgsl`): the setup in the
/// vertex stage, an indexed indirect draw per caster whose instances the culling pass counts,
/// issued as one multi-draw per run of casters on the same geometry binding where the device
/// has [`wgpu::Features::INDIRECT_FIRST_INSTANCE`] (each draw's first instance is where its
/// caster's instance list starts), else one draw each.
struct Pulled {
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

/// `DpsmPulledDraw` of `shaders/shadow_exact.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuPulledDraw {
    pub(crate) base: u32,
    pub(crate) _pad: [u32; 3],
}

/// `DpsmPulledInfo` of `shaders/shadow_exact.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuPulledInfo {
    pub(crate) maps: u32,
    pub(crate) atlas_size: f32,
    pub(crate) _pad: [u32; 2],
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
        let geometry_layout = crate::coverage::geometry_layout(device);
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
        let depth = crate::caster::depth_only_pipeline(
            device,
            (&depth_layout, &depth_module, "dpsm exact shadow pass"),
            "vs_main",
            &buffers,
            wgpu::PrimitiveTopology::TriangleStrip,
            crate::caster::DepthStyle::frag_depth(format),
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
            pull_records: Vec::new(),
            scratch: None,
            pulled: None,
        })
    }

    /// Checks `casters` (as the raster pass does, plus what storage binding needs), uploads
    /// their parameters and makes the geometry bind groups they need; call once per update
    /// before [`Self::record`]. `Err((index, reason))` for the first caster that cannot be
    /// drawn; nothing is uploaded then.
    // GeometryKey hashes buffers by identity (see its docs).
    #[allow(clippy::mutable_key_type)]
    ///
    /// `for_records` is false for the GPU-driven pass ([`Self::record_pulled`]), which has no
    /// records, setup dispatches or per-caster uniforms: their limits and uploads are skipped.
    pub(crate) fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        casters: &[Caster],
        for_records: bool,
    ) -> Result<(), (usize, CasterProblem)> {
        let limits = device.limits();
        if for_records {
            crate::caster::check_record_count(casters.len(), &limits, self.params.stride)?;
        }
        let mut records = Vec::with_capacity(casters.len());
        let mut draws = Vec::with_capacity(casters.len());
        let batch_limit = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size) / RECORD_BYTES;
        for (i, c) in casters.iter().enumerate() {
            check_caster(c, &limits).map_err(|r| (i, r))?;
            let triangles = c.range.len() as u64 / 3;
            if for_records && triangles > batch_limit {
                return Err((
                    i,
                    CasterProblem::Triangles {
                        triangles,
                        bytes: triangles * RECORD_BYTES,
                    },
                ));
            }
            let vertices = Window::of(&c.vertices, &limits, "vertex").map_err(|r| (i, r))?;
            let indices = match &c.indices {
                Some(ix) => Window::of(&ix.buffer, &limits, "index").map_err(|r| (i, r))?,
                None => vertices.clone(),
            };
            records.push(pull_params(c, &vertices, &indices));
            draws.push(((vertices, indices), triangles as u32));
        }
        // Each path's geometry bind groups hold the casters' buffers: the path not taken
        // drops its own, so that buffers the caller has let go are not kept alive by them.
        if !for_records {
            self.geometry.clear();
            self.draws = draws;
            self.pull_records = records;
            return Ok(());
        }
        if let Some(p) = self.pulled.as_mut() {
            p.geometry.clear();
        }
        self.params
            .reserve(device, &self.params_layout, casters.len() as u64);
        self.params.write(queue, &records);
        self.pull_records = records;
        keep_geometry(
            device,
            &mut self.geometry,
            &self.geometry_layout,
            &draws,
            "dpsm exact coverage geometry",
        );
        self.draws = draws;
        Ok(())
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
    #[allow(clippy::too_many_arguments)]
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
        // Split the jobs into batches of at most BATCH_RECORDS records (a caster larger than
        // that gets a batch of its own; prepare() checked it fits a binding).
        // Consecutive jobs of one caster in one batch form a run, set up by one dispatch of
        // `triangles × maps` threads; the runs' maps are written to the maps buffer in run
        // order, so a thread finds its map at `first + thread / triangles`.
        let mut batches: Vec<Range<usize>> = Vec::new();
        let mut gpu_jobs: Vec<GpuSetupJob> = Vec::with_capacity(jobs.len());
        let mut run_maps: Vec<GpuHemisphereParams> = Vec::with_capacity(jobs.len());
        // (caster, first run of the batch) per run, for the dispatch loop.
        let mut runs: Vec<usize> = Vec::with_capacity(jobs.len());
        let (mut start, mut used, mut peak) = (0usize, 0u64, 0u64);
        for (j, &(caster, map)) in jobs.iter().enumerate() {
            let triangles = self.draws[caster].1 as u64;
            if used > 0 && used + triangles > BATCH_RECORDS {
                batches.push(start..gpu_jobs.len());
                start = gpu_jobs.len();
                used = 0;
            }
            let batch = batches.len() as u32;
            let extends = j > 0
                && jobs[j - 1].0 == caster
                && gpu_jobs.last().is_some_and(|r| r.batch == batch)
                && gpu_jobs.len() > start;
            if extends {
                if let Some(run) = gpu_jobs.last_mut() {
                    run.count += 1;
                }
            } else {
                gpu_jobs.push(GpuSetupJob {
                    first: run_maps.len() as u32,
                    batch,
                    count: 1,
                    triangles: triangles as u32,
                    atlas_size: atlas_size as f32,
                    _pad: [0; 3],
                });
                runs.push(caster);
            }
            run_maps.push(maps[map]);
            used += triangles;
            peak = peak.max(used);
        }
        if start < gpu_jobs.len() || batches.is_empty() {
            batches.push(start..gpu_jobs.len());
        }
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
                    let caster = runs[j];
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

    /// Makes the GPU-driven pass on first use (`depth_wgsl` as for [`Self::new`]).
    ///
    /// # Errors
    /// The message of a validation error (an adapter without storage buffers in vertex
    /// shaders, say).
    pub(crate) fn ensure_pulled(
        &mut self,
        device: &wgpu::Device,
        depth_wgsl: String,
        format: wgpu::TextureFormat,
    ) -> Result<(), String> {
        if self.pulled.is_some() {
            return Ok(());
        }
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
        let pipeline = crate::caster::depth_only_pipeline(
            device,
            (&layout, &module, label),
            "vs_pulled",
            &[],
            wgpu::PrimitiveTopology::TriangleList,
            crate::caster::DepthStyle::frag_depth(format),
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
        self.pulled = Some(Box::new(Pulled {
            pipeline,
            maps_layout,
            draw_layout,
            geometry_layout,
            geometry: HashMap::new(),
            buffers,
            info,
            draw_bases,
            quads,
            quads_cap: 1024,
            multi_draw: device
                .features()
                .contains(wgpu::Features::INDIRECT_FIRST_INSTANCE),
        }));
        Ok(())
    }

    /// Records the GPU-driven exact update (after [`Self::prepare`] and
    /// [`Self::ensure_pulled`]): the culling pass `cull` lists, for every caster, the maps of
    /// `maps` it reaches (by `world_bounds`) and counts them into its indirect arguments; then
    /// one render pass over `atlas` drawing every caster with an indexed indirect draw, a quad
    /// (four vertices, six indices) per triangle and an instance per listed map. The pass
    /// clears the atlas (`load` false) or loads it and draws depth 1 over `clears`. Returns
    /// the draw calls recorded (multi-draws count once).
    // GeometryKey hashes buffers by identity (see its docs).
    #[allow(clippy::too_many_arguments, clippy::mutable_key_type)]
    pub(crate) fn record_pulled(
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
        timestamps: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<u32, (usize, CasterProblem)> {
        let Some(p) = self.pulled.as_mut() else {
            unreachable!("ensure_pulled() first")
        };
        let n = maps.len() as u64;
        let count = casters.len() as u64;
        // What the update's buffers must hold, checked before any grows (a refused update
        // leaves them as they were).
        let limits = device.limits();
        let binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        let most = self.draws.iter().map(|d| d.1 as u64).max().unwrap_or(0);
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
        if !self.pull_records.is_empty() {
            queue.write_buffer(&b.casters, 0, bytemuck::cast_slice(&self.pull_records));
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
        let triangles: Vec<u32> = self.draws.iter().map(|d| d.1).collect();
        cull.record(
            device,
            queue,
            encoder,
            casters,
            world_bounds,
            n as u32,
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
            &p.geometry_layout,
            &self.draws,
            "dpsm gpu-driven exact geometry",
        );
        let mut pass = crate::gpu::atlas_pass(encoder, atlas, "dpsm gpu-driven exact pass", load, timestamps);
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
            while start < self.draws.len() {
                let key = &self.draws[start].0;
                let end = start + self.draws[start..].iter().take_while(|(k, _)| k == key).count();
                pass.set_bind_group(2, &p.geometry[key], &[]);
                pass.multi_draw_indexed_indirect(&cull.args, start as u64 * stride, (end - start) as u32);
                calls += 1;
                start = end;
            }
        } else {
            let mut bound: Option<&GeometryKey> = None;
            for (i, (key, triangles)) in self.draws.iter().enumerate() {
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

/// Keeps in `groups` the geometry bind groups (of `layout`) that `draws` use, making the
/// missing ones and dropping the others (and so their hold on the casters' buffers).
// GeometryKey hashes buffers by identity (see its docs).
#[allow(clippy::mutable_key_type)]
fn keep_geometry(
    device: &wgpu::Device,
    groups: &mut HashMap<GeometryKey, wgpu::BindGroup>,
    layout: &wgpu::BindGroupLayout,
    draws: &[(GeometryKey, u32)],
    label: &str,
) {
    let mut kept = HashMap::with_capacity(draws.len().min(64));
    for (key, _) in draws {
        if kept.contains_key(key) {
            continue;
        }
        let group = groups.remove(key).unwrap_or_else(|| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout,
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
        kept.insert(key.clone(), group);
    }
    *groups = kept;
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
