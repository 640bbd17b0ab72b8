//! The exact pass's record path, which [`crate::UpdatePath::PerMap`] and
//! [`crate::UpdatePath::Instanced`] take:
//!
//! - **Setup** (compute, `shaders/pass/exact_setup.wgsl`): a dispatch per run of jobs (one caster,
//!   consecutive maps of one batch; [`super::batches`]), one thread per (triangle, hemisphere)
//!   pair. Each thread pulls its triangle from the caster's own vertex and index buffers
//!   ([`super::geometry`]) and bounds its image in the tile. Then, by the texel centres the
//!   bound holds ([`crate::ExactOptions`]):
//!   - a few: the thread tests them itself and keeps its hits in the texel buffer
//!     ([`super::resolve`]);
//!   - many: it cuts the triangle into pieces and treats each piece so, recording the larger
//!     ones in the batch's piece region (reserved all or none; where they do not fit, the whole
//!     triangle is recorded instead);
//!   - otherwise: it appends a record (the covering quad in atlas clip space and the triangle
//!     in the hemisphere's frame) to its batch, counting it into the batch's draw-indirect
//!     arguments.
//!
//!   Each triangle is pulled and bounded once per hemisphere, and triangles that reach no
//!   texel centre cost nothing downstream.
//! - **Depth** (`shaders/pass/shadow_exact.wgsl`): the resolve first, in place of the redrawn
//!   tiles' clear, then two indirect draws per batch (whole triangles, pieces), an instance (a
//!   four-vertex strip) per record, read as instance-rate vertex attributes (so the vertex
//!   stage needs no storage buffers); the fragment keeps a texel where its own ray meets the
//!   triangle.
//!
//! Batches bound the scratch memory: at most [`ExactOptions::record_slots`] record slots (a
//! batch sets up to [`BATCH_PAIRS`] pairs where a pair that finds them full can be tested
//! directly; else a slot per pair, or the largest caster's) plus [`PIECE_RECORDS`] pieces, each batch a compute pass and a render
//! pass. With several batches the tiles are cleared first and the resolve merges the texel
//! buffer into the atlas after the last batch's setup.

use std::collections::HashMap;
use std::mem::size_of;

use super::batches::{every_map, split_jobs, Batches};
use super::geometry::{keep_geometry, GeometryKey, GpuPullParams, MaskFallback};
use super::mode::{ExactOptions, MAP_WINDOW_BYTES};
use super::resolve::{resolve_tiles, texel_bases, NO_TEXELS, RESOLVE_TILE_BYTES};
use crate::atlas::TileRect;
use crate::caster::{check_record_count, Caster, CasterProblem};
use crate::gpu::UniformArray;
use crate::hemisphere::GpuHemisphereParams;

/// (Triangle, hemisphere) pairs one batch may set up when every map has texel-buffer entries:
/// the setup lists only the pairs it cannot test directly, and one that finds the slots full
/// tests its whole bound directly instead, so the slots need not hold a pair each.
pub(crate) const BATCH_PAIRS: u64 = 1 << 21;
/// Records of pieces of cut triangles one batch may hold after its whole triangles' (9 MiB).
pub(crate) const PIECE_RECORDS: u64 = 1 << 17;
/// Bytes of one record (`DpsmExactRecord`).
const RECORD_BYTES: u64 = 96;
/// Bytes of one batch's arguments (`BATCH_WORDS` in the shader): the draw-indirect arguments of
/// the listed triangles' slots, those of the pieces, and `refine`'s workgroup counts.
const BATCH_ARGS_BYTES: u64 = 48;
/// Within a batch's arguments: where the pieces' draw and `refine`'s dispatch start.
const PIECE_ARGS: u64 = 16;
const REFINE_ARGS: u64 = 32;
/// Bytes of the work counters at the front of the arguments buffer (`WORK_WORDS` words).
const WORK_BYTES: u64 = 64;
/// Threads per workgroup of both setup stages (`GROUP`).
const GROUP: u32 = 64;
/// Maps in the uniform window through which `main` reads its pairs' maps (`map_window`):
/// [`MAP_WINDOW_BYTES`] (64 KiB, the least `max_uniform_buffer_binding_size` that wgpu allows a
/// device) of 64-byte records, 1024 (the WGSL's `map_window` array length).
const MAP_WINDOW: u32 = (MAP_WINDOW_BYTES / size_of::<GpuHemisphereParams>() as u64) as u32;
const _: () =
    assert!(MAP_WINDOW == 1024 && MAP_WINDOW_BYTES.is_multiple_of(size_of::<GpuHemisphereParams>() as u64));

/// One run of the setup; matches `DpsmRun`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuRun {
    /// The caster, an index into the update's casters.
    pub(crate) caster: u32,
    /// The run's first map in the maps buffer (each run's maps are written there in order).
    pub(crate) first: u32,
    /// Maps in the run: a triangle's threads (`lanes`) set up each of them.
    pub(crate) count: u32,
    pub(crate) triangles: u32,
    /// Its first thread in its dispatch.
    pub(crate) start: u32,
    /// Threads per triangle (1 but for a masked caster's big triangles, [`mask_lanes`]).
    pub(crate) lanes: u32,
    pub(crate) _pad: [u32; 2],
}

/// Threads per triangle of a masked caster's run against `maps`: a masked triangle's texels
/// are tested by its own threads (a masked pair is never a record), so a caster of big
/// triangles shares each triangle's centres among several, about [`MASK_LANE_TEXELS`] each
/// (1 to [`GROUP`]). The estimate: the caster's bounding sphere `bounds` (world centre,
/// radius; a negative radius for none: a whole hemisphere) seen from each map's light covers
/// `Ω · tile² / (8 s²)` texels (a paraboloid tile's mean density over its hemisphere), its
/// `triangles` share them, and a triangle's bound holds about twice its own.
pub(crate) fn mask_lanes<'a>(
    bounds: [f32; 4],
    triangles: u32,
    maps: impl IntoIterator<Item = &'a GpuHemisphereParams>,
) -> u32 {
    use std::f32::consts::PI;
    let (centre, radius) = (glam::Vec3::from_slice(&bounds[..3]), bounds[3]);
    let most = maps
        .into_iter()
        .map(|m| {
            let d = centre.distance(glam::Vec3::from(m.light_position));
            let omega = if radius < 0.0 || d <= radius {
                2.0 * PI
            } else {
                (PI * (radius / d).powi(2)).min(2.0 * PI)
            };
            omega * m.tile_size * m.tile_size / (8.0 * m.guard_scale * m.guard_scale)
        })
        .fold(0.0f32, f32::max);
    let per_triangle = 2.0 * most / triangles.max(1) as f32;
    ((per_triangle / MASK_LANE_TEXELS).ceil() as u32).clamp(1, GROUP)
}

/// The texel centres a masked triangle's thread aims to test ([`mask_lanes`]).
const MASK_LANE_TEXELS: f32 = 64.0;

/// One setup dispatch; matches `DpsmSetupJob`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuSetupJob {
    /// The dispatch's runs: `runs` entries of the run table from `first_run`.
    pub(crate) first_run: u32,
    pub(crate) batch: u32,
    pub(crate) runs: u32,
    /// Threads of the dispatch (the sum of its runs' triangles).
    pub(crate) threads: u32,
    pub(crate) atlas_size: f32,
    /// Where the pieces' records start, and how many fit there.
    pub(crate) piece_first: u32,
    pub(crate) piece_capacity: u32,
    /// [`ExactOptions::direct_texels`].
    pub(crate) direct_texels: u32,
    /// [`ExactOptions::split_texels`].
    pub(crate) split_texels: u32,
    /// Non-zero: the setup counts its work ([`ExactWork`]).
    pub(crate) count_work: u32,
    /// Record slots of the batch (a thread that finds them full tests its bound directly).
    pub(crate) slot_capacity: u32,
    /// The first map of the dispatch's window (a multiple of [`MAP_WINDOW`]): its runs' maps
    /// lie within [`MAP_WINDOW`] of it.
    pub(crate) window_first: u32,
    /// 1 for [`SetupJobs::OnGpu`]: the setup culls each pair by its caster's bounds.
    pub(crate) cull_on_gpu: u32,
    pub(crate) _pad: [u32; 3],
}

/// Which (caster, map) pairs an update's setup takes.
#[derive(Clone, Copy, Debug)]
pub(crate) enum SetupJobs<'a> {
    /// The pairs the CPU culling let through, sorted by caster.
    Culled(&'a [(usize, usize)]),
    /// The GPU-driven update: every caster against every map, each pair culled in the setup
    /// by its caster's bounding sphere. The CPU's work grows with the casters and the map
    /// windows, not with the pairs.
    OnGpu,
}

/// What the exact record path's setup did in one counted update (an update given
/// [`crate::UpdateOptions::counters`]), read back by [`crate::ShadowMaps::read_exact_work`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ExactWork {
    /// (triangle, hemisphere) pairs whose bound held at least one texel centre.
    pub pairs: u64,
    /// Texel centres inside the bounds that were tested: the direct tests' ranges plus every
    /// record's box (a cut triangle counts its pieces).
    pub bound_texels: u64,
    /// Of those, the centres the setup tested itself.
    pub direct_texels: u64,
    /// Direct tests whose ray met the triangle nearer than depth 1.
    pub direct_hits: u64,
    /// Pairs the first stage left to the second (`refine`): too many texel centres for a
    /// direct test, or too large for the quick bound.
    pub listed: u64,
    /// Pairs that found the batch's record slots full and were tested directly over their whole
    /// bound (or the whole tile) instead: correct, but slow if many.
    pub overflowed: u64,
    /// Records drawn by the depth pass, of whole triangles and of pieces alike.
    pub records: u64,
    /// Of those, the records of pieces of cut triangles.
    pub piece_records: u64,
}

/// What one [`ExactPass::record`] drew.
pub(crate) struct ExactStats {
    /// Indirect draws (one per batch).
    pub(crate) draws: u32,
    /// Compute dispatches: per batch, one setup dispatch per run of casters on the same
    /// geometry binding and one refine dispatch.
    pub(crate) dispatches: u32,
    /// Triangles set up, summed over the hemispheres.
    pub(crate) triangles: u64,
}

/// The exact coverage pass: setup and depth pipelines, the per-caster parameters and
/// geometry bind groups, the maps, the record scratch and the indirect arguments.
pub(crate) struct ExactPass {
    /// Group 1 of the setup: every caster's parameters and the run table.
    casters_layout: wgpu::BindGroupLayout,
    geometry_layout: wgpu::BindGroupLayout,
    scratch_layout: wgpu::BindGroupLayout,
    job_layout: wgpu::BindGroupLayout,
    /// The first stage for opaque casters (`main`) and for masked ones (`main_masked`).
    setup: wgpu::ComputePipeline,
    setup_masked: wgpu::ComputePipeline,
    /// The second stage (`refine`): the triangles the first listed.
    refine: wgpu::ComputePipeline,
    depth: wgpu::RenderPipeline,
    resolve_layout: wgpu::BindGroupLayout,
    /// The resolve in place of the clear (compare `Always`), and after other draws (`LessEqual`).
    resolve_replace: wgpu::RenderPipeline,
    resolve_merge: wgpu::RenderPipeline,
    /// The casters' parameters and the run table, with their bind group; capacities in
    /// elements.
    casters: Option<CasterTables>,
    jobs: UniformArray,
    geometry: HashMap<GeometryKey, wgpu::BindGroup>,
    /// What an opaque caster binds in a mask's place.
    mask_fallback: MaskFallback,
    /// Per caster of the last prepare: its geometry key and its triangles.
    draws: Vec<(GeometryKey, u32)>,
    /// Per caster of the prepared update: a masked caster's world bounding sphere (centre,
    /// radius; a negative radius for none), from which [`mask_lanes`] sizes its runs.
    masked_bounds: Vec<Option<[f32; 4]>>,
    /// Maps (hemisphere records), records and indirect arguments, with their bind group;
    /// capacities in elements.
    scratch: Option<Scratch>,
    /// The batches of the last update, if it was counted (its counters and arguments are in
    /// `work_readback`).
    work: Option<u64>,
    /// The buffer that read-back goes to, kept for the next counted update while it fits.
    work_readback: Option<wgpu::Buffer>,
}

struct CasterTables {
    params: wgpu::Buffer,
    runs: wgpu::Buffer,
    group: wgpu::BindGroup,
    params_cap: u64,
    runs_cap: u64,
}

struct Scratch {
    maps: wgpu::Buffer,
    records: wgpu::Buffer,
    args: wgpu::Buffer,
    /// `refine`'s dispatch arguments, copied out of `args` before each refine pass.
    refine_args: wgpu::Buffer,
    /// The direct tests' texel buffer ([`super::resolve`]), and the resolve's quads.
    texels: wgpu::Buffer,
    tiles: wgpu::Buffer,
    group: wgpu::BindGroup,
    resolve_group: wgpu::BindGroup,
    maps_cap: u64,
    records_cap: u64,
    args_cap: u64,
    texels_cap: u64,
    tiles_cap: u64,
}

/// The scratch one update needs, in elements.
#[derive(Clone, Copy)]
struct Need {
    maps: u64,
    records: u64,
    batches: u64,
    texels: u64,
    tiles: u64,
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
        let casters_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &[
                crate::gpu::storage_entry(0, true, wgpu::ShaderStages::COMPUTE),
                crate::gpu::storage_entry(1, true, wgpu::ShaderStages::COMPUTE),
            ],
        });
        let job_layout = dynamic_uniform_layout(device, label, size_of::<GpuSetupJob>() as u64);
        let geometry_layout = super::geometry::geometry_layout(device);
        let compute = wgpu::ShaderStages::COMPUTE;
        let scratch_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &[
                crate::gpu::storage_entry(0, true, compute),
                crate::gpu::storage_entry(1, false, compute),
                crate::gpu::storage_entry(2, false, compute),
                crate::gpu::storage_entry(3, false, compute),
                // The maps again, as `main`'s uniform window (a dynamic offset per dispatch).
                wgpu::BindGroupLayoutEntry {
                    binding: 4,
                    visibility: compute,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: true,
                        min_binding_size: wgpu::BufferSize::new(MAP_WINDOW_BYTES),
                    },
                    count: None,
                },
            ],
        });
        let setup_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[
                Some(&scratch_layout),
                Some(&casters_layout),
                Some(&geometry_layout),
                Some(&job_layout),
            ],
            immediate_size: 0,
        });
        let setup_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("dpsm exact coverage setup"),
            source: wgpu::ShaderSource::Wgsl(setup_wgsl.into()),
        });
        // Opaque casters' dispatches and masked ones' (the shader's `main` says why).
        let [setup, setup_masked] = ["main", "main_masked"].map(|entry| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("dpsm exact coverage setup"),
                layout: Some(&setup_layout),
                module: &setup_module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        });
        // `refine` reads no caster: only the scratch and the job (and names the mask, which
        // its opaque triangles never read).
        let mask_fallback = MaskFallback::new(device);
        let refine_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[
                Some(&scratch_layout),
                None,
                Some(&mask_fallback.layout),
                Some(&job_layout),
            ],
            immediate_size: 0,
        });
        let refine = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("dpsm exact coverage refine"),
            layout: Some(&refine_layout),
            module: &setup_module,
            entry_point: Some("refine"),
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
            ("vs_main", Some("fs_main")),
            &buffers,
            wgpu::PrimitiveTopology::TriangleStrip,
            crate::raster::DepthStyle::frag_depth(format),
            None,
        );

        let jobs = UniformArray::new(device, &job_layout, size_of::<GpuSetupJob>() as u64, 256, label);
        let (resolve_layout, resolve_replace, resolve_merge) =
            super::resolve::resolve_pipelines(device, format);
        if let Some(Some(e)) = crate::gpu::poll_ready(scope.pop()) {
            return Err(e.to_string());
        }
        Ok(Self {
            casters_layout,
            geometry_layout,
            mask_fallback,
            scratch_layout,
            job_layout,
            setup,
            setup_masked,
            refine,
            depth,
            resolve_layout,
            resolve_replace,
            resolve_merge,
            casters: None,
            jobs,
            geometry: HashMap::new(),
            draws: Vec::new(),
            masked_bounds: Vec::new(),
            scratch: None,
            work: None,
            work_readback: None,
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
        check_record_count(casters.len(), &limits, size_of::<GpuPullParams>() as u64)?;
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
        keep_geometry(
            device,
            &mut self.geometry,
            (&self.geometry_layout, Some(&self.mask_fallback)),
            &prepared.draws,
            "dpsm exact coverage geometry",
        )?;
        self.reserve_tables(device, casters.len() as u64, 1);
        if let Some(t) = &self.casters {
            queue.write_buffer(&t.params, 0, bytemuck::cast_slice(&prepared.params));
        }
        self.masked_bounds = prepared
            .params
            .iter()
            .map(|p| (p.uv_format != 0).then_some(p.bounds))
            .collect();
        self.draws = prepared.draws;
        Ok(())
    }

    /// Grows the caster parameters and the run table to hold `params` and `runs` entries (to
    /// powers of two), remaking their bind group; keeps what the parameters hold.
    fn reserve_tables(&mut self, device: &wgpu::Device, params: u64, runs: u64) {
        let fits = self
            .casters
            .as_ref()
            .is_some_and(|t| t.params_cap >= params && t.runs_cap >= runs);
        if fits {
            return;
        }
        let old = self.casters.take();
        let params_cap = params
            .max(old.as_ref().map_or(1, |t| t.params_cap))
            .next_power_of_two();
        let runs_cap = runs
            .max(old.as_ref().map_or(1, |t| t.runs_cap))
            .next_power_of_two();
        use wgpu::BufferUsages as U;
        let buffer = |label, size| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: U::STORAGE | U::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let runs_buffer = buffer("dpsm exact runs", runs_cap * size_of::<GpuRun>() as u64);
        let (params_buffer, params_cap) = match old {
            // Only the run table grows (prepare() wrote the parameters already): keep them.
            Some(t) if t.params_cap >= params => (t.params, t.params_cap),
            _ => (
                buffer(
                    "dpsm exact caster parameters",
                    params_cap * size_of::<GpuPullParams>() as u64,
                ),
                params_cap,
            ),
        };
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("dpsm exact casters"),
            layout: &self.casters_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: params_buffer.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: runs_buffer.as_entire_binding(),
                },
            ],
        });
        self.casters = Some(CasterTables {
            params: params_buffer,
            runs: runs_buffer,
            group,
            params_cap,
            runs_cap,
        });
    }

    /// Drops the geometry bind groups (and so their hold on the casters' buffers), when
    /// another path takes the update.
    pub(crate) fn drop_geometry(&mut self) {
        self.geometry.clear();
    }

    /// Grows the scratch buffers to hold what `need` says (to powers of two), remaking their
    /// bind groups.
    fn reserve(&mut self, device: &wgpu::Device, need: Need) {
        let fits = self.scratch.as_ref().is_some_and(|s| {
            s.maps_cap >= need.maps
                && s.records_cap >= need.records
                && s.args_cap >= need.batches
                && s.texels_cap >= need.texels
                && s.tiles_cap >= need.tiles
        });
        if fits {
            return;
        }
        let old = self.scratch.as_ref();
        let grow = |need: u64, cap: Option<u64>| need.max(cap.unwrap_or(1)).next_power_of_two();
        // Whole windows, so that every window's binding lies inside the buffer.
        let maps_cap = grow(need.maps, old.map(|s| s.maps_cap)).next_multiple_of(MAP_WINDOW as u64);
        // Powers of two, but never past one storage binding (prepare() checked that a batch's
        // whole triangles fit; the piece region takes what is left, see record()).
        let limits = device.limits();
        let binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        let records_cap =
            grow(need.records, old.map(|s| s.records_cap)).min((binding / RECORD_BYTES).max(need.records));
        let args_cap = grow(need.batches, old.map(|s| s.args_cap));
        // texel_bases() kept the texels within one binding.
        let texels_cap = grow(need.texels, old.map(|s| s.texels_cap)).min((binding / 4).max(need.texels));
        let tiles_cap = grow(need.tiles, old.map(|s| s.tiles_cap));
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
            U::STORAGE | U::UNIFORM | U::COPY_DST,
        );
        let records = buffer(
            "dpsm exact records",
            records_cap * RECORD_BYTES,
            U::STORAGE | U::VERTEX,
        );
        let args = buffer(
            "dpsm exact draw arguments",
            WORK_BYTES + args_cap * BATCH_ARGS_BYTES,
            U::STORAGE | U::INDIRECT | U::COPY_DST | U::COPY_SRC,
        );
        let texels = buffer("dpsm exact texels", texels_cap * 4, U::STORAGE | U::COPY_DST);
        let refine_args = buffer("dpsm exact refine arguments", 16, U::INDIRECT | U::COPY_DST);
        let tiles = buffer(
            "dpsm exact resolve tiles",
            tiles_cap * RESOLVE_TILE_BYTES,
            U::VERTEX | U::COPY_DST,
        );
        fn entry(binding: u32, buffer: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
            wgpu::BindGroupEntry {
                binding,
                resource: buffer.as_entire_binding(),
            }
        }
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("dpsm exact scratch"),
            layout: &self.scratch_layout,
            entries: &[
                entry(0, &maps),
                entry(1, &records),
                entry(2, &args),
                entry(3, &texels),
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: &maps,
                        offset: 0,
                        size: wgpu::BufferSize::new(MAP_WINDOW_BYTES),
                    }),
                },
            ],
        });
        let resolve_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("dpsm exact resolve"),
            layout: &self.resolve_layout,
            entries: &[entry(0, &texels)],
        });
        self.scratch = Some(Scratch {
            maps,
            records,
            args,
            refine_args,
            texels,
            tiles,
            group,
            resolve_group,
            maps_cap,
            records_cap,
            args_cap,
            texels_cap,
            tiles_cap,
        });
    }

    /// Whether the GPU-driven update of the maps drawn into `tiles` can take this record path
    /// with [`SetupJobs::OnGpu`]: every map has entries in the texel buffer (the direct test on,
    /// the buffer within one binding), so a pair that finds the record slots full takes the
    /// direct test and no batch needs a slot per pair.
    pub(crate) fn culls_on_gpu(device: &wgpu::Device, tiles: &[TileRect], options: ExactOptions) -> bool {
        let limits = device.limits();
        let binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        let (bases, _) = texel_bases(tiles, binding / 4, options.direct_texels > 0);
        bases.iter().all(|&b| b != NO_TEXELS)
    }

    /// Records the exact update into `encoder`: for the pairs of `jobs` (casters of
    /// the last [`Self::prepare`] against indices into `maps`, whose tiles are `tiles`), the
    /// setup dispatches, then per batch one render pass over `atlas` (of side `atlas_size`) with its
    /// indirect draws. The first render pass clears the atlas (`load` false) or loads it and
    /// draws depth 1 over each of `clears` with `tile_clear`, except where the resolve takes the
    /// clear's place. `timestamps` (query set, begin, end) frames the whole update where given;
    /// `counters` count each pass.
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
        (maps, tiles): (&[GpuHemisphereParams], &[TileRect]),
        jobs: SetupJobs<'_>,
        (load, clears, tile_clear): (bool, &[TileRect], &wgpu::RenderPipeline),
        options: ExactOptions,
        (timestamps, counters): crate::counters::Instrument<'_>,
    ) -> Result<ExactStats, CasterProblem> {
        // Every dispatch's uniform must fit one buffer that dynamic offsets (u32) reach: at
        // most one per job, or per caster and map window on the GPU.
        let limits = device.limits();
        let on_gpu = matches!(jobs, SetupJobs::OnGpu);
        let most_dispatches = match jobs {
            SetupJobs::Culled(j) => j.len() as u64,
            SetupJobs::OnGpu => self.draws.len() as u64 * (maps.len() as u64).div_ceil(MAP_WINDOW as u64),
        };
        let job_bytes = most_dispatches
            .next_power_of_two()
            .saturating_mul(self.jobs.stride);
        if job_bytes > limits.max_buffer_size.min(u32::MAX as u64) {
            return Err(CasterProblem::TooMany {
                count: most_dispatches,
                what: "(caster, hemisphere) setup jobs",
                bytes: job_bytes,
            });
        }
        // The texel buffer: the drawn maps' tiles, as many as one binding holds.
        let binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        let (bases, texel_count) = texel_bases(tiles, binding / 4, options.direct_texels > 0);
        // Batches of at most BATCH_PAIRS pairs where a setup thread that finds the slots full
        // can fall back on the direct test (every map has texels), else of `record_slots`, a
        // slot per pair; runs of one caster's maps (see super::batches). prepare() checked that a
        // caster larger than a batch fits a binding.
        let overflow_direct = bases.iter().all(|&b| b != NO_TEXELS);
        if !overflow_direct && self.draws.iter().any(|(key, _)| key.mask.is_some()) {
            // A masked triangle is always tested directly (see the setup's setup_pair).
            return Err(CasterProblem::MaskUnsupported(
                "an exact update whose maps outgrow the direct tests' texel buffer, or with ExactOptions::direct_texels 0,",
            ));
        }
        if on_gpu && !overflow_direct {
            // The caller asks culls_on_gpu() first: without texel entries every pair would
            // need a slot of its own, and the GPU decides how many pairs there are.
            return Err(CasterProblem::TooMany {
                count: maps.len() as u64,
                what: "maps of a GPU-driven exact setup without texel entries",
                bytes: texel_count.saturating_mul(4),
            });
        }
        let slots = (options.record_slots as u64).max(1);
        let limit = if overflow_direct {
            BATCH_PAIRS.max(slots)
        } else {
            slots
        };
        let triangles = |caster: usize| self.draws[caster].1 as u64;
        let Batches {
            batches,
            runs,
            maps: run_maps,
            peak,
        } = match jobs {
            SetupJobs::Culled(jobs) => split_jobs(jobs, triangles, limit),
            // One batch (culls_on_gpu() promised the overflow to the direct test).
            SetupJobs::OnGpu => every_map(self.draws.len(), maps.len(), MAP_WINDOW as usize, triangles),
        };
        let resolve = resolve_tiles(tiles, &bases, atlas_size);
        // Whole triangles' records first (one per thread at most), then the pieces' region.
        let records_limit = binding / RECORD_BYTES;
        let whole = if overflow_direct { peak.min(slots) } else { peak }.max(1);
        let pieces = PIECE_RECORDS.min(records_limit.saturating_sub(whole));
        self.reserve(
            device,
            Need {
                maps: run_maps.len().max(1) as u64,
                records: whole + pieces,
                batches: batches.len() as u64,
                texels: texel_count.max(1),
                tiles: resolve.len().max(1) as u64,
            },
        );
        // One dispatch per batch and stretch of runs whose casters share a geometry binding;
        // the run table lists each dispatch's runs with their first thread.
        let template = GpuSetupJob {
            first_run: 0,
            batch: 0,
            runs: 0,
            threads: 0,
            atlas_size: atlas_size as f32,
            piece_first: whole as u32,
            piece_capacity: pieces as u32,
            direct_texels: options.direct_texels,
            split_texels: options.split_texels,
            count_work: counters.is_some() as u32,
            slot_capacity: whole as u32,
            window_first: 0,
            cull_on_gpu: on_gpu as u32,
            _pad: [0; 3],
        };
        let mut table: Vec<GpuRun> = Vec::with_capacity(runs.len());
        let mut gpu_jobs: Vec<GpuSetupJob> = Vec::new();
        // Per batch, its dispatches: (a caster whose geometry binding it takes, its job).
        let mut dispatches: Vec<Vec<(usize, usize)>> = Vec::with_capacity(batches.len());
        // Per job, its (triangle, map) pairs (a thread per triangle sets up each of its maps).
        let mut pairs: Vec<u64> = Vec::new();
        for (b, range) in batches.iter().enumerate() {
            let mut list: Vec<(usize, usize)> = Vec::new();
            for r in &runs[range.clone()] {
                let (key, triangles) = &self.draws[r.caster];
                if *triangles == 0 {
                    continue;
                }
                // `main` reads a dispatch's maps through one window: a run that crosses a
                // window's edge is cut there, and a dispatch takes the runs of one window.
                let (mut first, end) = (r.first, r.first + r.count);
                while first < end {
                    let window_first = first / MAP_WINDOW * MAP_WINDOW;
                    let count = end.min(window_first + MAP_WINDOW) - first;
                    if !list.last().is_some_and(|&(c, j)| {
                        self.draws[c].0 == *key && gpu_jobs[j].window_first == window_first
                    }) {
                        gpu_jobs.push(GpuSetupJob {
                            first_run: table.len() as u32,
                            batch: b as u32,
                            window_first,
                            ..template
                        });
                        list.push((r.caster, gpu_jobs.len() - 1));
                        pairs.push(0);
                    }
                    let Some(job) = gpu_jobs.last_mut() else {
                        unreachable!("pushed above")
                    };
                    // Each run starts at a workgroup (the shader's `main` says why).
                    let start = job.threads.next_multiple_of(GROUP);
                    let lanes = match self.masked_bounds.get(r.caster).copied().flatten() {
                        Some(bounds) => {
                            let run_of = &run_maps[first as usize..(first + count) as usize];
                            mask_lanes(bounds, r.triangles, run_of.iter().map(|&m| &maps[m]))
                        }
                        None => 1,
                    };
                    table.push(GpuRun {
                        caster: r.caster as u32,
                        first,
                        count,
                        triangles: r.triangles,
                        start,
                        lanes,
                        _pad: [0; 2],
                    });
                    job.runs += 1;
                    job.threads = start + r.triangles * lanes;
                    pairs[gpu_jobs.len() - 1] += r.triangles as u64 * count as u64;
                    first += count;
                }
            }
            dispatches.push(list);
        }
        self.reserve_tables(device, self.draws.len() as u64, table.len().max(1) as u64);
        let run_maps: Vec<GpuHemisphereParams> = run_maps
            .iter()
            .map(|&m| GpuHemisphereParams {
                texel_base: bases[m],
                ..maps[m]
            })
            .collect();
        self.jobs.reserve(device, &self.job_layout, gpu_jobs.len() as u64);
        self.jobs.write(queue, &gpu_jobs);
        // prepare() set up the geometry; reserve() the scratch, reserve_tables() the tables.
        let (Some(scratch), Some(tables)) = (self.scratch.as_ref(), self.casters.as_ref()) else {
            unreachable!("reserved above")
        };
        if !table.is_empty() {
            queue.write_buffer(&tables.runs, 0, bytemuck::cast_slice(&table));
        }
        if !run_maps.is_empty() {
            queue.write_buffer(&scratch.maps, 0, bytemuck::cast_slice(&run_maps));
        }
        if !resolve.is_empty() {
            queue.write_buffer(&scratch.tiles, 0, bytemuck::cast_slice(&resolve));
            encoder.clear_buffer(&scratch.texels, 0, Some(texel_count * 4));
        }
        // Per batch: two four-vertex draws of no instances yet, and a dispatch of no workgroups
        // yet (y = z = 1).
        let batch_args = [4, 0, 0, 0, 4, 0, 0, 0, 0, 1, 1, 0];
        let args: Vec<u32> = std::iter::repeat_n(0, (WORK_BYTES / 4) as usize)
            .chain(batches.iter().flat_map(|_| batch_args))
            .collect();
        queue.write_buffer(&scratch.args, 0, bytemuck::cast_slice(&args));
        // With one batch the resolve is the resolved tiles' clear; with more, every tile is
        // cleared first and the resolve merges after the last setup.
        let single = batches.len() == 1;
        let unresolved: Vec<TileRect> = if single {
            clears
                .iter()
                .zip(&bases)
                .filter(|(_, &b)| b == NO_TEXELS)
                .map(|(t, _)| *t)
                .collect()
        } else {
            clears.to_vec()
        };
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
        let draw_resolve = |pass: &mut wgpu::RenderPass<'_>, pipeline: &wgpu::RenderPipeline| {
            if resolve.is_empty() {
                return;
            }
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &scratch.resolve_group, &[]);
            pass.set_vertex_buffer(
                0,
                scratch.tiles.slice(..resolve.len() as u64 * RESOLVE_TILE_BYTES),
            );
            pass.draw(0..4, 0..resolve.len() as u32);
        };
        for (b, range) in batches.iter().enumerate() {
            // Setup: the batch's records all go to the front of the scratch buffer, so each
            // batch's render pass must be recorded before the next batch's setup.
            {
                let pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("dpsm exact coverage setup"),
                    timestamp_writes: query_set.filter(|_| b == 0).map(|q| {
                        wgpu::ComputePassTimestampWrites {
                            query_set: q,
                            beginning_of_pass_write_index: begin,
                            end_of_pass_write_index: None,
                        }
                    }),
                });
                let mut pass = crate::counters::compute(pass, counters);
                let mut bound: Option<&GeometryKey> = None;
                let mut pipeline: Option<bool> = None;
                for &(caster, j) in &dispatches[b] {
                    let key = &self.draws[caster].0;
                    // A dispatch's casters share one geometry key, mask included.
                    let masked = key.mask.is_some();
                    if pipeline != Some(masked) {
                        pass.set_pipeline(if masked { &self.setup_masked } else { &self.setup });
                        pass.set_bind_group(1, &tables.group, &[]);
                        pipeline = Some(masked);
                        bound = None;
                    }
                    if bound != Some(key) {
                        // prepare() made a group for every key it recorded.
                        pass.set_bind_group(2, &self.geometry[key], &[]);
                        bound = Some(key);
                    }
                    let window = gpu_jobs[j].window_first as u64 * size_of::<GpuHemisphereParams>() as u64;
                    pass.set_bind_group(0, &scratch.group, &[window as u32]);
                    pass.set_bind_group(3, &self.jobs.bind_group, &[self.jobs.offset(j)]);
                    let groups = gpu_jobs[j].threads.div_ceil(GROUP);
                    let max = limits.max_compute_workgroups_per_dimension;
                    pass.dispatch_workgroups(groups.min(max), groups.div_ceil(max), 1);
                    // The GPU decides the pairs of the GPU-driven update.
                    if !on_gpu {
                        stats.triangles += pairs[j];
                    }
                    stats.dispatches += 1;
                }
            }
            // Refine: the triangles the setup listed, in a pass of its own so that the
            // setup's writes (the list and the dispatch's size) are visible to it.
            if let Some(&(_, first)) = dispatches[b].first() {
                // The dispatch's size, copied out: the arguments buffer is bound read-write.
                encoder.copy_buffer_to_buffer(
                    &scratch.args,
                    WORK_BYTES + b as u64 * BATCH_ARGS_BYTES + REFINE_ARGS,
                    &scratch.refine_args,
                    0,
                    16,
                );
                let pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("dpsm exact coverage refine"),
                    timestamp_writes: None,
                });
                let mut pass = crate::counters::compute(pass, counters);
                pass.set_pipeline(&self.refine);
                pass.set_bind_group(0, &scratch.group, &[0]);
                pass.set_bind_group(2, &self.mask_fallback.group, &[]);
                pass.set_bind_group(3, &self.jobs.bind_group, &[self.jobs.offset(first)]);
                pass.dispatch_workgroups_indirect(&scratch.refine_args, 0);
                stats.dispatches += 1;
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
                (timestamps, counters),
            );
            if b == 0 {
                crate::gpu::clear_tiles(&mut pass, tile_clear, &unresolved, atlas_size);
                if single {
                    draw_resolve(&mut pass, &self.resolve_replace);
                }
            }
            // No job: the pass only clears.
            if !range.is_empty() {
                pass.set_pipeline(&self.depth);
                pass.set_vertex_buffer(0, scratch.records.slice(..whole * RECORD_BYTES));
                pass.draw_indirect(&scratch.args, WORK_BYTES + b as u64 * BATCH_ARGS_BYTES);
                if pieces > 0 {
                    pass.set_vertex_buffer(
                        0,
                        scratch
                            .records
                            .slice(whole * RECORD_BYTES..(whole + pieces) * RECORD_BYTES),
                    );
                    pass.draw_indirect(
                        &scratch.args,
                        WORK_BYTES + b as u64 * BATCH_ARGS_BYTES + PIECE_ARGS,
                    );
                }
                stats.draws += 1;
            }
            if !single && b == last {
                draw_resolve(&mut pass, &self.resolve_merge);
            }
        }
        self.work = None;
        if counters.is_some() {
            let bytes = WORK_BYTES + batches.len() as u64 * BATCH_ARGS_BYTES;
            if self.work_readback.as_ref().is_none_or(|b| b.size() < bytes) {
                self.work_readback = Some(device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("dpsm exact work read-back"),
                    size: bytes.next_power_of_two(),
                    usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                    mapped_at_creation: false,
                }));
            }
            if let Some(readback) = &self.work_readback {
                encoder.copy_buffer_to_buffer(&scratch.args, 0, readback, 0, bytes);
            }
            self.work = Some(batches.len() as u64);
        }
        Ok(stats)
    }

    /// Forgets the last update's work counters (another path takes this update).
    pub(crate) fn forget_work(&mut self) {
        self.work = None;
    }

    /// The work counters of the last update, if it was counted, once its encoder has been
    /// submitted (this waits for the device).
    pub(crate) fn read_work(&self, device: &wgpu::Device) -> Result<Option<ExactWork>, String> {
        let (Some(batches), Some(buffer)) = (&self.work, &self.work_readback) else {
            return Ok(None);
        };
        let slice = buffer.slice(..WORK_BYTES + batches * BATCH_ARGS_BYTES);
        crate::counters::map_for_reading(device, &slice)?;
        let work = slice.get_mapped_range().map(|data| {
            let words: &[u32] = bytemuck::cast_slice(&data);
            // Word indices as `WORK_*` and `BATCH_WORDS` in the shader say.
            let wide = |w: usize| words[w] as u64 | ((words[w + 1] as u64) << 32);
            let batch = |b: usize, w: u64| {
                words[((WORK_BYTES + b as u64 * BATCH_ARGS_BYTES + w) / 4) as usize] as u64
            };
            ExactWork {
                pairs: words[0] as u64,
                bound_texels: wide(1),
                direct_texels: wide(3),
                direct_hits: wide(5),
                records: words[7] as u64,
                listed: words[8] as u64,
                overflowed: words[9] as u64,
                piece_records: (0..*batches as usize).map(|b| batch(b, PIECE_ARGS + 4)).sum(),
            }
        });
        buffer.unmap();
        work.map(Some).map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A map of a light at the origin with a `side`² tile and scale 1.
    fn map(side: f32) -> GpuHemisphereParams {
        GpuHemisphereParams {
            tile_size: side,
            guard_scale: 1.0,
            ..Default::default()
        }
    }

    #[test]
    fn masked_lanes_follow_the_texels_a_triangle_covers() {
        // A sphere of radius 1 seen from 10 m covers π / 100 sr, 512² / 8 texels per sr: 1 029
        // texels, a triangle of 4 about 515 of them (twice its share, for its bound), so
        // ⌈515 / 64⌉ = 9 threads.
        assert_eq!(mask_lanes([10.0, 0.0, 0.0, 1.0], 4, &[map(512.0)]), 9);
        // The nearest map decides.
        assert_eq!(mask_lanes([10.0, 0.0, 0.0, 1.0], 4, &[map(64.0), map(512.0)]), 9);
        // A dense caster's triangles share one thread each.
        assert_eq!(mask_lanes([10.0, 0.0, 0.0, 1.0], 10_000, &[map(512.0)]), 1);
        // No bounds, or a light inside them: a whole hemisphere (2π sr), capped at a workgroup.
        assert_eq!(mask_lanes([0.0, 0.0, 0.0, -1.0], 2, &[map(256.0)]), GROUP);
        assert_eq!(mask_lanes([0.5, 0.0, 0.0, 1.0], 2, &[map(256.0)]), GROUP);
        // No maps: one thread, never zero; no triangles counts as one (2 × 1 029 / 64 → 33).
        assert_eq!(mask_lanes([10.0, 0.0, 0.0, 1.0], 4, &[]), 1);
        assert_eq!(mask_lanes([10.0, 0.0, 0.0, 1.0], 0, &[map(512.0)]), 33);
    }
}
