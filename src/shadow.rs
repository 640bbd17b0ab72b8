//! Dual-paraboloid shadow maps for point lights: the atlas on the GPU, the depth-only paraboloid
//! pass that fills it, and what a lighting shader needs to sample it.
//!
//! [`ShadowMaps`] is the engine-facing object. The engine brings its `wgpu::Device` and
//! `Queue`, its own vertex and index buffers (described by [`Caster`]: where the position
//! attribute is, the model matrix, a bounding sphere) and its lights ([`ShadowLight`]). It gets
//! back the atlas texture, a bind group layout and bind group for sampling, the per-light
//! parameters in a storage buffer, and the WGSL sampling functions, which
//! [`crate::wgsl::Composer::shadows`] composes into its own shader.
//!
//! # The pass
//!
//! One depth-only render pass over the whole atlas per [`ShadowMaps::render`]: for each light
//! and hemisphere, the viewport and scissor are set to the hemisphere's tile and every caster
//! whose bounding sphere reaches into the light's range and that hemisphere is drawn with the
//! paraboloid vertex transform of `projection.wgsl`. The depth is the radial distance over the
//! range, in `Depth32Float` (or `Depth16Unorm`, [`AtlasDepth`]), compared `LessEqual`, cleared to 1
//! (nothing within range).
//!
//! **Coverage.** By default ([`Coverage::Auto`] where the device allows it) the passes use
//! exact coverage ([`crate::coverage`]): a compute setup pulls each triangle from the caster's
//! buffers and bounds it in the tile, a depth pass draws the bound, and each texel keeps it
//! only where its own centre ray meets it, at the hit distance. Curved edges, the seam and plane
//! extrapolation are then exact, and no clip distances are needed. The rest of this section
//! describes the raster mode ([`Coverage::Raster`]), the fallback where the device has no
//! compute shaders or indirect draws (WebGL2).
//!
//! **Clipping at the hemisphere plane (raster).** A triangle that crosses the plane `z = 0` of the
//! hemisphere's frame has vertices whose paraboloid coordinates run off towards infinity, and a
//! triangle that wraps around the opposite pole projects to the *outside* of its drawn
//! triangle. Neither can be fixed by interpolating a sign per fragment, so the vertex shader
//! writes `local.z` as a clip distance and the rasterizer clips the triangle at the plane
//! before projecting; `w = |p| + p.z ≥ 0` keeps the homogeneous position well defined. This
//! needs [`wgpu::Features::CLIP_DISTANCES`] ([`ShadowMaps::REQUIRED_FEATURES`]). The clip
//! point is exact in world space, but its projected position is not: the rasterizer
//! interpolates `w` linearly, which overestimates `|p|`, so the new vertex lands inside the rim
//! and the triangle's edge there is a chord. A long edge across the seam (a big wall quad)
//! therefore leaves a lens between chord and rim unwritten in both tiles, and light leaks
//! through it; subdivide casters that cross a light's seam, or turn the seam away
//! ([`LightFrame::looking`]). A single linear clip cannot reach past the rim without letting
//! wrap-around triangles back in, so nothing is drawn in the guard band; lookups that leave
//! the disk read the other hemisphere instead (see `shaders/shadow_sampling.wgsl`).
//!
//! **Faster updates** that fill the same atlas: [`ShadowMaps::render_cached`] redraws only the
//! lights whose shadows may have changed (cached shadow maps, with [`Caster::dynamic`] and
//! [`ShadowMaps::invalidate`]); [`ShadowMaps::render_instanced`] draws each caster once, with
//! an instance per (light, hemisphere) it reaches, placed in its tile by the vertex shader
//! (`shaders/shadow_instanced.wgsl`), so the draw calls grow with the casters alone.
//!
//! **Exact depth (raster).** The fragment shader writes the exact radial distance to the
//! triangle's plane along the texel's centre direction (a ray–plane intersection; the plane
//! comes from the screen derivatives of the interpolated light-space position), not the depth
//! the rasterizer interpolates linearly between projected vertices, which is wrong inside big
//! triangles. The clip-space depth is a constant ½, so depth clipping never drops a triangle
//! whose vertices all lie past the range. Coverage still follows straight edges between
//! projected vertices: long edges of low-poly casters bend by up to their sagitta, so
//! subdivide large casters (or use exact coverage).

use std::mem::size_of;

use glam::Vec3;

use crate::atlas::{AtlasAllocator, AtlasError, FullAtlasPolicy, LightTiles, TileRect};
use crate::caster::{world_bounds, CasterBinder, DepthPass, DepthStyle, GpuCasterParams};
pub use crate::caster::{BoundingSphere, Caster, CasterIndices, PositionAttribute};
pub use crate::coverage::Coverage;
pub use crate::errors::{CasterProblem, ConfigProblem, LightProblem};
use crate::gpu::{SamplingGroup, UniformArray};
use crate::projection::{self, Hemisphere, LightFrame};
use crate::pull::ExactPass;
use crate::slots::Generations;

/// The paraboloid depth passes of either coverage mode.
// One per ShadowMaps, so the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
enum TilePass {
    /// The per-tile raster pass with its per-hemisphere uniforms (a dynamic offset per map),
    /// and the instanced pass once asked for.
    Raster(DepthPass, UniformArray, Option<(DepthPass, InstancedMaps)>),
    /// The exact pass, which serves every update.
    Exact(ExactPass),
}

impl TilePass {
    /// The pass of `coverage` (Exact or Raster) for `max_lights` lights.
    fn new(
        device: &wgpu::Device,
        coverage: Coverage,
        max_lights: u32,
        format: wgpu::TextureFormat,
    ) -> Result<Self, ShadowError> {
        Ok(match coverage {
            Coverage::Exact => {
                let (setup, depth) = (
                    crate::wgsl::pass("dpsm::pass::exact_setup"),
                    crate::wgsl::pass("dpsm::pass::shadow_exact"),
                );
                TilePass::Exact(ExactPass::new(device, setup, depth, format).map_err(ShadowError::Gpu)?)
            }
            _ => {
                let pass = DepthPass::new(
                    device,
                    "dpsm shadow pass",
                    crate::wgsl::pass("dpsm::pass::shadow"),
                    DepthStyle::frag_depth(format),
                    None,
                );
                let maps = UniformArray::new(
                    device,
                    &pass.uniform_layout,
                    size_of::<GpuHemisphereParams>() as u64,
                    2 * max_lights as u64,
                    "dpsm hemisphere params",
                );
                TilePass::Raster(pass, maps, None)
            }
        })
    }

    fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        casters: &[Caster],
    ) -> Result<(), ShadowError> {
        match self {
            TilePass::Raster(p, _, _) => p.prepare(device, queue, casters),
            TilePass::Exact(p) => p.prepare(device, queue, casters, true),
        }
        .map_err(|(index, problem)| ShadowError::InvalidCaster { index, problem })
    }
}

/// Marks the lights `drawn` (slot, whether a dynamic caster reaches it now) current once
/// their update is recorded.
fn mark_drawn(slots: &mut [Option<Slot>], drawn: &[(usize, bool)]) {
    for &(index, dynamic_now) in drawn {
        if let Some(slot) = slots[index].as_mut() {
            slot.dirty = false;
            slot.dynamic_reach = dynamic_now;
        }
    }
}

/// Whether a caster with world bounds `bounds` (centre and radius, metres; `None` for an
/// unbounded caster) can reach hemisphere `h` of light `l`: it comes within the range and does
/// not lie wholly behind the hemisphere plane. Both the per-hemisphere and the instanced pass
/// cull with it.
fn reaches(l: &ShadowLight, bounds: Option<(Vec3, f32)>, h: Hemisphere) -> bool {
    match bounds {
        None => true,
        Some((c, r)) => {
            let local = projection::to_hemisphere(l.frame.to_light(c), h);
            local.length() - r < l.range && local.z + r >= 0.0
        }
    }
}

/// The pass record of hemisphere `h` of light `l`, drawn into `tile`.
fn hemisphere_record(
    l: &ShadowLight,
    tile: TileRect,
    h: Hemisphere,
    guard_scale: f32,
) -> GpuHemisphereParams {
    GpuHemisphereParams {
        light_position: l.frame.position.to_array(),
        range: l.range,
        orientation: l.frame.orientation.to_array(),
        tile_origin: [tile.x as f32, tile.y as f32],
        tile_size: tile.size as f32,
        guard_scale,
        hemisphere: h.index(),
        _pad: [0; 3],
    }
}

/// The instanced pass's per-map storage buffer, its instance-map list and their bind group,
/// grown on demand.
struct InstancedMaps {
    layout: wgpu::BindGroupLayout,
    /// `DpsmAtlasInfo`: the atlas side and, for the GPU-driven multi-draw, the maps per caster.
    atlas_info: wgpu::Buffer,
    atlas_size: u32,
    buffer: wgpu::Buffer,
    /// `u32` map indices: instance i of a caster reads `instances[base + i]`.
    instances: wgpu::Buffer,
    /// Every caster's `GpuCasterParams`, for the GPU-driven multi-draw (`vs_multi`).
    casters: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    capacity: u64,
    instances_capacity: u64,
    casters_capacity: u64,
}

impl InstancedMaps {
    fn new(device: &wgpu::Device, atlas_size: u32) -> Self {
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

    fn storage(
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
    fn reserve(&mut self, device: &wgpu::Device, maps: u64, instances: u64) {
        self.reserve_all(device, maps, instances, 0);
    }

    /// [`Self::reserve`], and room for `casters` casters' parameters.
    fn reserve_all(&mut self, device: &wgpu::Device, maps: u64, instances: u64, casters: u64) {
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
    fn write_multi(&self, queue: &wgpu::Queue, casters: &[GpuCasterParams], maps: u32) {
        if !casters.is_empty() {
            queue.write_buffer(&self.casters, 0, bytemuck::cast_slice(casters));
        }
        let info: [u32; 4] = [(self.atlas_size as f32).to_bits(), maps, 0, 0];
        queue.write_buffer(&self.atlas_info, 0, bytemuck::cast_slice(&info));
    }

    /// The CPU-culled pass: `records` in caster order, instance i reading record i.
    fn write(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, records: &[GpuHemisphereParams]) {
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
fn leave_no_clip_distances(pass: &mut wgpu::RenderPass<'_>, no_clip_distances: &wgpu::RenderPipeline) {
    pass.set_pipeline(no_clip_distances);
}

/// A depth-only pipeline that writes depth 1 over the viewport (`shaders/tile_clear.wgsl`).
fn tile_clear_pipeline(device: &wgpu::Device, format: wgpu::TextureFormat) -> wgpu::RenderPipeline {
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

/// Errors of the shadow system.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ShadowError {
    /// The atlas could not hold or place something.
    #[error(transparent)]
    Atlas(#[from] AtlasError),
    /// The device lacks a feature the shadow pass needs.
    #[error(
        "the device lacks {0:?}, which the dual-paraboloid pass needs to clip at the hemisphere \
         plane; request ShadowMaps::REQUIRED_FEATURES when creating the device"
    )]
    MissingFeature(wgpu::Features),
    /// A light's parameters cannot be used.
    #[error("invalid shadow light: {0}")]
    InvalidLight(#[from] LightProblem),
    /// All light slots are taken.
    #[error("all {max} shadow light slots are in use; remove a light or raise ShadowConfig::max_lights")]
    TooManyLights {
        /// The configured slot count.
        max: u32,
    },
    /// The light id is not (or no longer) registered.
    #[error("unknown shadow light {0:?} (removed, or from another ShadowMaps)")]
    UnknownLight(LightId),
    /// A caster's description cannot be drawn.
    #[error("caster {index}: {problem}")]
    InvalidCaster {
        /// Index in the slice given to render.
        index: usize,
        /// What is wrong (its message says what to do).
        problem: CasterProblem,
    },
    /// The configuration cannot be used.
    #[error("invalid shadow configuration: {0}")]
    InvalidConfig(#[from] ConfigProblem),
    /// [`Coverage::Exact`] was asked for on a device that cannot run it
    /// ([`crate::coverage::exact_supported`]).
    #[error(
        "exact coverage needs compute shaders and indirect draws, which this device lacks \
         (WebGL2 has neither); use Coverage::Auto or Coverage::Raster"
    )]
    ExactUnsupported,
    /// wgpu refused what dpsm made or recorded: the device was lost or destroyed, or (a bug in
    /// dpsm or the driver: please report it with the message) it rejected a shader, pipeline
    /// or resource. wgpu's message.
    #[error("wgpu refused a dpsm shadow resource, pipeline or update: {0}")]
    Gpu(String),
    /// The device ran out of memory making the atlas or the passes' buffers.
    #[error("the device ran out of memory for the shadow maps; use a smaller atlas or fewer lights")]
    OutOfMemory,
}

impl ShadowError {
    /// What an error scope caught while dpsm made its resources and pipelines.
    pub(crate) fn from_wgpu(e: wgpu::Error) -> Self {
        match e {
            wgpu::Error::OutOfMemory { .. } => ShadowError::OutOfMemory,
            e => ShadowError::Gpu(e.to_string()),
        }
    }
}

/// Filtering and bias of one light's shadow lookups.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadowSettings {
    /// Depth bias, in texel footprints at the receiver (a texel's angular size times the
    /// receiver's distance): subtracted from the receiver's distance before comparing.
    pub depth_bias: f32,
    /// Normal offset, in texel footprints at the receiver: the receiver moves this far along
    /// its normal (turned to face the light) before it is projected.
    pub normal_bias: f32,
    /// PCF taps per lookup in `dpsm_shadow` (1 to 64; 1 is a hard shadow).
    pub pcf_taps: u32,
    /// PCF disk radius in texels (of the tile the receiver falls in); with a
    /// [`Self::light_radius`], the smallest filter radius.
    pub pcf_radius: f32,
    /// Radius of the light's sphere, metres (≥ 0). 0 is a point light: `dpsm_shadow` filters
    /// with [`Self::pcf_radius`] everywhere. Above 0 it gives soft shadows whose penumbra
    /// follows the geometry (PCSS): a blocker search estimates the mean distance of what
    /// occludes the receiver, and the filter disk is the penumbra a sphere of this radius
    /// casts from that distance (at least `pcf_radius` texels, at most
    /// [`MAX_SOFT_RADIUS`] texels), so contact shadows stay hard.
    pub light_radius: f32,
}

/// The widest soft-shadow filter, in texels of the receiver's tile: wider penumbrae are cut
/// to it (they cost taps and stay smooth anyway).
pub const MAX_SOFT_RADIUS: f32 = 24.0;

impl Default for ShadowSettings {
    fn default() -> Self {
        Self {
            depth_bias: 1.0,
            normal_bias: 1.0,
            pcf_taps: 16,
            pcf_radius: 1.5,
            light_radius: 0.0,
        }
    }
}

/// The smallest tile side a light may ask for (or be downgraded to): below it the rim inset of
/// the lookups leaves no disk.
pub const MIN_TILE: u32 = 16;

/// How a [`ShadowMaps`] is built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadowConfig {
    /// Side of the square atlas texture, texels, a power of two no larger than the device's
    /// `max_texture_dimension_2d`.
    pub atlas_size: u32,
    /// Guard band: a tile covers `q ∈ [−s, s]²` with `s = 1 + guard`. Zero by default, since
    /// the pass clips at the rim and lookups past it read the other hemisphere.
    pub guard: f32,
    /// Number of light slots (the length of the light buffer).
    pub max_lights: u32,
    /// What happens when a light's tiles do not fit.
    pub full_policy: FullAtlasPolicy,
    /// How the passes decide which texels a triangle covers ([`ShadowMaps::coverage`] says
    /// what `Auto` resolved to).
    pub coverage: Coverage,
    /// The atlas's depth format: 32-bit float by default, or 16-bit for half the memory and
    /// bandwidth.
    pub depth: AtlasDepth,
}

/// The depth format of the atlas. Either way a texel holds the radial distance over the
/// light's range, written from the fragment shader and compared `LessEqual`; the passes, the
/// lookups and the WGSL are the same.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum AtlasDepth {
    /// `Depth32Float`: about 2⁻²⁴ of the range near its end, finer nearer the light.
    #[default]
    Float32,
    /// `Depth16Unorm` (Godot's default for its shadow atlas): half the memory and bandwidth,
    /// with depth in steps of `range / 65535` (0.24 mm for a 16 m light), far below the default
    /// bias of one texel footprint except very near the light with a long range.
    Unorm16,
}

impl AtlasDepth {
    /// The texture format.
    pub fn format(self) -> wgpu::TextureFormat {
        match self {
            AtlasDepth::Float32 => wgpu::TextureFormat::Depth32Float,
            AtlasDepth::Unorm16 => wgpu::TextureFormat::Depth16Unorm,
        }
    }

    /// Bytes per texel.
    pub fn bytes_per_texel(self) -> u32 {
        match self {
            AtlasDepth::Float32 => 4,
            AtlasDepth::Unorm16 => 2,
        }
    }
}

impl Default for ShadowConfig {
    fn default() -> Self {
        Self {
            atlas_size: 4096,
            guard: 0.0,
            max_lights: 64,
            full_policy: FullAtlasPolicy::Downgrade { min_tile: 64 },
            coverage: Coverage::Auto,
            depth: AtlasDepth::Float32,
        }
    }
}

/// A shadow-casting point light as the shadow system sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadowLight {
    /// Position and orientation (which way the front hemisphere looks).
    pub frame: LightFrame,
    /// Range in metres: depth 1 in the atlas, and nothing beyond it is shadowed or drawn.
    pub range: f32,
    /// Requested side of each of the two tiles, texels, a power of two. The atlas's
    /// [`FullAtlasPolicy`] may give a smaller one ([`ShadowMaps::tiles`] says which).
    pub tile_size: u32,
    /// Lookup filtering and bias.
    pub settings: ShadowSettings,
}

impl ShadowLight {
    /// A light at `position` (metres) with the default orientation and settings.
    pub fn new(position: Vec3, range: f32, tile_size: u32) -> Self {
        Self {
            frame: LightFrame::new(position),
            range,
            tile_size,
            settings: ShadowSettings::default(),
        }
    }

    pub(crate) fn validated(mut self) -> Result<Self, ShadowError> {
        if self.tile_size < MIN_TILE || !self.tile_size.is_power_of_two() {
            return Err(LightProblem::TileSize {
                tile: self.tile_size,
                min: MIN_TILE,
            }
            .into());
        }
        if !self.frame.position.is_finite() {
            return Err(LightProblem::Position(self.frame.position).into());
        }
        if !(self.range.is_finite() && self.range > 0.0) {
            return Err(LightProblem::Range(self.range).into());
        }
        let q = self.frame.orientation;
        let len = q.length();
        if !(len.is_finite() && len > 1e-6) {
            return Err(LightProblem::Orientation(q).into());
        }
        self.frame.orientation = q / len;
        let s = &self.settings;
        if !(s.depth_bias.is_finite()
            && s.normal_bias.is_finite()
            && s.pcf_radius.is_finite()
            && s.light_radius.is_finite()
            && s.light_radius >= 0.0)
        {
            return Err(LightProblem::Settings(*s).into());
        }
        if s.pcf_taps == 0 || s.pcf_taps > 64 {
            return Err(LightProblem::PcfTaps(s.pcf_taps).into());
        }
        Ok(self)
    }
}

/// The handle of a registered light. Its `index()` is the light's slot in the light buffer,
/// the `light_index` argument of the WGSL sampling functions; it also carries the slot's
/// generation, so a handle kept after its light was removed is an error
/// ([`ShadowError::UnknownLight`]) rather than a name for the next light in that slot. Both
/// [`ShadowMaps`] and [`crate::cubemap::CubeShadowMaps`] hand them out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct LightId {
    index: u32,
    generation: u32,
}

impl LightId {
    pub(crate) fn new(index: u32, generation: u32) -> Self {
        Self { index, generation }
    }

    /// The slot index, as the WGSL functions take it.
    pub fn index(self) -> u32 {
        self.index
    }

    /// How many lights held the slot before this one.
    pub fn generation(self) -> u32 {
        self.generation
    }
}

/// What one [`ShadowMaps::render`] drew.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ShadowStats {
    /// Maps rendered: hemisphere tiles (two per light), or cube faces (six per light).
    pub hemispheres: u32,
    /// Draw calls issued: one per caster and hemisphere drawn with [`Coverage::Raster`]
    /// (one per caster for its instanced update), one per batch of setup records with
    /// [`Coverage::Exact`]; for [`ShadowMaps::render_gpu_driven`], one multi-draw per run of
    /// casters on the same buffers, or one per caster without
    /// [`wgpu::Features::INDIRECT_FIRST_INSTANCE`].
    pub draws: u32,
    /// Compute dispatches of the exact setup: one per caster drawn, for all the hemispheres
    /// it reaches (one per batch it spans; 0 with [`Coverage::Raster`] and for
    /// [`ShadowMaps::render_gpu_driven`], whose setup runs in the vertex stage).
    pub dispatches: u32,
    /// Caster draws skipped because the caster's bounds were out of range or behind the
    /// hemisphere plane (0 for [`ShadowMaps::render_gpu_driven`], which culls on the GPU).
    pub culled: u32,
    /// Triangles submitted (before clipping; 0 for [`ShadowMaps::render_gpu_driven`], whose
    /// instance counts the GPU decides).
    pub triangles: u64,
    /// Lights left as they were by [`ShadowMaps::render_cached`] (nothing they depend on
    /// changed); always 0 for [`ShadowMaps::render`].
    pub skipped: u32,
}

/// Per (light, hemisphere) uniform of the shadow pass; matches `DpsmHemisphereParams`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuHemisphereParams {
    /// World position of the light, metres.
    pub light_position: [f32; 3],
    /// Range, metres.
    pub range: f32,
    /// Light orientation quaternion (x, y, z, w).
    pub orientation: [f32; 4],
    /// Top-left texel of the tile in the atlas.
    pub tile_origin: [f32; 2],
    /// Tile side, texels.
    pub tile_size: f32,
    /// Tile scale `s = 1 + guard`.
    pub guard_scale: f32,
    /// 0 front, 1 back.
    pub hemisphere: u32,
    /// Padding to 64 bytes.
    pub _pad: [u32; 3],
}

/// One light slot of the light buffer that the sampling functions read; matches
/// `DpsmShadowLight` in `shaders/shadow_sampling.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuShadowLight {
    /// World position, metres.
    pub position: [f32; 3],
    /// Range, metres.
    pub range: f32,
    /// Orientation quaternion (x, y, z, w).
    pub orientation: [f32; 4],
    /// Front tile: atlas uv of its top-left corner (xy), side in atlas uv (z), side in texels (w).
    pub tile_front: [f32; 4],
    /// Back tile, as `tile_front`.
    pub tile_back: [f32; 4],
    /// Tile scale `s = 1 + guard`.
    pub guard_scale: f32,
    /// Depth bias, texel footprints.
    pub depth_bias: f32,
    /// Normal offset, texel footprints.
    pub normal_bias: f32,
    /// PCF radius, texels.
    pub pcf_radius: f32,
    /// PCF taps.
    pub pcf_taps: u32,
    /// 1 for a live light, 0 for a free slot.
    pub enabled: u32,
    /// 1 when the tiles were drawn with [`Coverage::Exact`]: every texel of the tile's square
    /// holds its own ray's hit, so lookups need only stay inside the square.
    pub exact: u32,
    /// Radius of the light's sphere, metres (0: a point light).
    pub light_radius: f32,
}

struct Slot {
    light: ShadowLight,
    tiles: LightTiles,
    /// Its tiles do not hold its current shadows (new, changed or invalidated).
    dirty: bool,
    /// A dynamic caster reached it at its last update, so the next one must redraw it even
    /// if no dynamic caster reaches it then (to erase the old shadow).
    dynamic_reach: bool,
}

impl Slot {
    /// Whether one of the dynamic casters (`dynamic`, indices into `world_bounds`) reaches this
    /// light now: a test per dynamic caster, not per caster.
    fn reached_by(&self, dynamic: &[usize], world_bounds: &[Option<(Vec3, f32)>]) -> bool {
        dynamic.iter().any(|&i| {
            reaches(&self.light, world_bounds[i], Hemisphere::Front)
                || reaches(&self.light, world_bounds[i], Hemisphere::Back)
        })
    }

    /// Whether a cached update may leave this light's tiles as they are, given whether a
    /// dynamic caster reaches it now.
    fn unchanged(&self, dynamic_now: bool) -> bool {
        !self.dirty && !dynamic_now && !self.dynamic_reach
    }
}

/// The indices of the dynamic casters.
fn dynamic_casters(casters: &[Caster]) -> Vec<usize> {
    (0..casters.len()).filter(|&i| casters[i].dynamic).collect()
}

/// Dual-paraboloid shadow maps for many point lights in one atlas. See the module docs.
pub struct ShadowMaps {
    device: wgpu::Device,
    queue: wgpu::Queue,
    config: ShadowConfig,
    guard_scale: f32,
    allocator: AtlasAllocator,
    slots: Vec<Option<Slot>>,
    generations: Generations,
    atlas: wgpu::Texture,
    atlas_view: wgpu::TextureView,
    sampling: SamplingGroup,
    /// Exact or Raster, never Auto.
    coverage: Coverage,
    pass: TilePass,
    /// Writes depth 1 over a tile (the viewport), for [`ShadowMaps::render_cached`].
    tile_clear: wgpu::RenderPipeline,
    /// The GPU-driven update's culling pass, made on first use.
    gpu_cull: Option<crate::gpu_cull::GpuCull>,
    /// Whether a pass has cleared the whole atlas yet (a cached update loads it after that).
    atlas_cleared: bool,
}

impl ShadowMaps {
    /// Features the raster coverage mode needs, and so what to request on a device where
    /// exact coverage may be unavailable: [`wgpu::Features::CLIP_DISTANCES`]. Exact coverage
    /// (the default where the device has compute shaders and indirect draws) needs none.
    pub const REQUIRED_FEATURES: wgpu::Features = wgpu::Features::CLIP_DISTANCES;

    /// The atlas texture's format by default ([`AtlasDepth::Float32`]);
    /// [`Self::atlas_format`] is the one a `ShadowMaps` has.
    pub const ATLAS_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

    /// Creates the atlas and the pass on `device`.
    ///
    /// [`ShadowConfig::coverage`] `Auto` takes [`Coverage::Exact`] where
    /// [`crate::coverage::exact_supported`] says the device can, else [`Coverage::Raster`].
    ///
    /// # Errors
    /// [`ShadowError::ExactUnsupported`] for `Coverage::Exact` on a device that cannot run it;
    /// [`ShadowError::MissingFeature`] when the raster mode is taken (asked for, or `Auto` on
    /// a device without exact coverage) without [`Self::REQUIRED_FEATURES`];
    /// [`ShadowError::Gpu`] if wgpu rejects a pass (a bug: please report it);
    /// [`ShadowError::Atlas`] for an atlas size that is not a power of two or exceeds the
    /// device's `max_texture_dimension_2d`; [`ShadowError::InvalidConfig`] for zero light
    /// slots, a light buffer over the device's storage binding limit, or a non-finite guard.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        config: ShadowConfig,
    ) -> Result<Self, ShadowError> {
        let missing = Self::REQUIRED_FEATURES - device.features();
        let coverage = match config.coverage {
            Coverage::Exact if !crate::coverage::exact_supported(device) => {
                return Err(ShadowError::ExactUnsupported)
            }
            Coverage::Exact => Coverage::Exact,
            Coverage::Auto if crate::coverage::exact_supported(device) => Coverage::Exact,
            _ if !missing.is_empty() => return Err(ShadowError::MissingFeature(missing)),
            _ => Coverage::Raster,
        };
        if !(config.guard.is_finite() && config.guard >= 0.0) {
            return Err(ConfigProblem::Guard(config.guard).into());
        }
        let limits = device.limits();
        let allocator = AtlasAllocator::with_limit(config.atlas_size, limits.max_texture_dimension_2d)?;
        if let FullAtlasPolicy::Downgrade { min_tile } = config.full_policy {
            if min_tile < MIN_TILE {
                return Err(ConfigProblem::DowngradeMinTile {
                    min_tile,
                    min: MIN_TILE,
                }
                .into());
            }
        }
        let align = limits.min_uniform_buffer_offset_alignment as u64;
        let hemisphere_bytes =
            2 * config.max_lights as u64 * (size_of::<GpuHemisphereParams>() as u64).div_ceil(align) * align;
        if hemisphere_bytes > limits.max_buffer_size.min(u32::MAX as u64) {
            return Err(ConfigProblem::PassUniforms {
                max_lights: config.max_lights,
                bytes: hemisphere_bytes,
            }
            .into());
        }
        let light_bytes = config.max_lights as u64 * size_of::<GpuShadowLight>() as u64;
        if config.max_lights == 0 || light_bytes > limits.max_storage_buffer_binding_size {
            return Err(ConfigProblem::LightBuffer {
                max_lights: config.max_lights,
                limit: limits.max_storage_buffer_binding_size,
            }
            .into());
        }

        crate::gpu::scoped(device, || {
            let atlas = device.create_texture(&wgpu::TextureDescriptor {
                label: Some("dpsm shadow atlas"),
                size: wgpu::Extent3d {
                    width: config.atlas_size,
                    height: config.atlas_size,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: config.depth.format(),
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                    | wgpu::TextureUsages::TEXTURE_BINDING
                    | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            });
            let atlas_view = atlas.create_view(&Default::default());
            // Every slot starts free: a zeroed record is `enabled = 0`.
            let sampling = SamplingGroup::new(
                device,
                queue,
                "dpsm shadow sampling",
                wgpu::TextureViewDimension::D2,
                &atlas_view,
                config.max_lights,
                size_of::<GpuShadowLight>() as u64,
                wgpu::CompareFunction::LessEqual,
            );
            let pass = TilePass::new(device, coverage, config.max_lights, config.depth.format())?;
            let tile_clear = tile_clear_pipeline(device, config.depth.format());
            Ok(Self {
                device: device.clone(),
                queue: queue.clone(),
                guard_scale: projection::guard_scale(config.guard),
                config,
                allocator,
                slots: (0..config.max_lights).map(|_| None).collect(),
                generations: Generations::new(config.max_lights),
                atlas,
                atlas_view,
                sampling,
                coverage,
                pass,
                tile_clear,
                gpu_cull: None,
                atlas_cleared: false,
            })
        })
        .map_err(ShadowError::from_wgpu)?
    }

    /// The configuration this was built with.
    pub fn config(&self) -> &ShadowConfig {
        &self.config
    }

    /// The coverage mode the passes use: [`Coverage::Exact`] or [`Coverage::Raster`] (what
    /// [`ShadowConfig::coverage`] `Auto` resolved to on this device).
    pub fn coverage(&self) -> Coverage {
        self.coverage
    }

    /// The tile scale `s = 1 + guard` of every tile.
    pub fn guard_scale(&self) -> f32 {
        self.guard_scale
    }

    /// Registers a light and allocates its two tiles.
    ///
    /// # Errors
    /// [`ShadowError::InvalidLight`] (non-finite position, range ≤ 0, bad orientation or
    /// settings), [`ShadowError::TooManyLights`], and [`ShadowError::Atlas`] when the tiles do
    /// not fit under the configured policy (nothing is registered then).
    pub fn add_light(&mut self, light: ShadowLight) -> Result<LightId, ShadowError> {
        let light = light.validated()?;
        let Some(index) = self.slots.iter().position(Option::is_none) else {
            return Err(ShadowError::TooManyLights {
                max: self.config.max_lights,
            });
        };
        let tiles = self
            .allocator
            .allocate_pair(light.tile_size, self.config.full_policy)?;
        self.slots[index] = Some(Slot {
            light,
            tiles,
            dirty: true,
            dynamic_reach: false,
        });
        let id = self.generations.id(index);
        self.write_slot(index);
        Ok(id)
    }

    /// Replaces a light's parameters; a changed tile size reallocates its tiles.
    ///
    /// # Errors
    /// [`ShadowError::UnknownLight`], [`ShadowError::InvalidLight`], and
    /// [`ShadowError::Atlas`] when new tiles do not fit (the light then keeps its old
    /// parameters and tiles of its old size, possibly elsewhere in the atlas: a cached update
    /// then redraws it).
    pub fn update_light(&mut self, id: LightId, light: ShadowLight) -> Result<(), ShadowError> {
        let light = light.validated()?;
        let policy = self.config.full_policy;
        let slot = self.slot_mut(id)?;
        let old_tiles = slot.tiles;
        let old_request = slot.light.tile_size;
        if light.tile_size != old_request {
            // Free first so the light may grow into its own space; on failure take the old
            // tiles back (they were just freed, so the same request fits again).
            self.allocator.free_pair(old_tiles)?;
            match self.allocator.allocate_pair(light.tile_size, policy) {
                Ok(t) => self.slot_mut(id)?.tiles = t,
                Err(e) => {
                    let restored = self
                        .allocator
                        .allocate_pair(old_tiles.size(), FullAtlasPolicy::Error)?;
                    let slot = self.slot_mut(id)?;
                    slot.tiles = restored;
                    // The first free pair of that size need not be where the light was.
                    slot.dirty |= restored != old_tiles;
                    self.write_slot(id.index() as usize);
                    return Err(e.into());
                }
            }
        }
        let slot = self.slot_mut(id)?;
        if slot.light != light || slot.tiles != old_tiles {
            slot.dirty = true;
        }
        slot.light = light;
        self.write_slot(id.index() as usize);
        Ok(())
    }

    /// Marks a light's tiles stale, so that the next [`Self::render_cached`] redraws them: call
    /// it when a static caster it reaches moved, appeared or went away.
    ///
    /// # Errors
    /// [`ShadowError::UnknownLight`].
    pub fn invalidate(&mut self, id: LightId) -> Result<(), ShadowError> {
        self.slot_mut(id)?.dirty = true;
        Ok(())
    }

    /// [`Self::invalidate`] for every light: after a change to the static casters whose reach
    /// is not worth working out.
    pub fn invalidate_all(&mut self) {
        for slot in self.slots.iter_mut().flatten() {
            slot.dirty = true;
        }
    }

    /// Unregisters a light and frees its tiles; its slot reads as lit from now on.
    ///
    /// # Errors
    /// [`ShadowError::UnknownLight`].
    pub fn remove_light(&mut self, id: LightId) -> Result<(), ShadowError> {
        let tiles = self.slot_mut(id)?.tiles;
        self.allocator.free_pair(tiles)?;
        let index = id.index() as usize;
        self.slots[index] = None;
        self.generations.retire(index);
        self.write_slot(index);
        Ok(())
    }

    /// The light registered under `id`.
    pub fn light(&self, id: LightId) -> Option<&ShadowLight> {
        self.slots[self.generations.slot(id)?].as_ref().map(|s| &s.light)
    }

    /// The tiles of the light registered under `id`.
    pub fn tiles(&self, id: LightId) -> Option<LightTiles> {
        self.slots[self.generations.slot(id)?].as_ref().map(|s| s.tiles)
    }

    /// The ids of all registered lights, in slot order.
    pub fn light_ids(&self) -> Vec<LightId> {
        (0..self.slots.len())
            .filter(|&i| self.slots[i].is_some())
            .map(|i| self.generations.id(i))
            .collect()
    }

    /// The atlas texture's format ([`ShadowConfig::depth`]).
    pub fn atlas_format(&self) -> wgpu::TextureFormat {
        self.config.depth.format()
    }

    /// The atlas texture ([`Self::atlas_format`], square, [`ShadowConfig::atlas_size`]).
    pub fn atlas_texture(&self) -> &wgpu::Texture {
        &self.atlas
    }

    /// A view of the whole atlas.
    pub fn atlas_view(&self) -> &wgpu::TextureView {
        &self.atlas_view
    }

    /// The light buffer: one record per slot ([`ShadowConfig::max_lights`]), the WGSL
    /// `DpsmShadowLight` of `dpsm::shadow` (its layout is the library's, not an interface).
    pub fn light_buffer(&self) -> &wgpu::Buffer {
        &self.sampling.lights
    }

    /// The layout of [`Self::bind_group`]: binding 0 the atlas (`texture_depth_2d`), 1 the
    /// comparison sampler, 2 the light buffer (read-only storage); visible to fragment and
    /// compute stages.
    pub fn bind_group_layout(&self) -> &wgpu::BindGroupLayout {
        &self.sampling.layout
    }

    /// The bind group of the sampling resources at bindings 0, 1, 2, for the WGSL of
    /// [`crate::wgsl::Composer::shadows`] with `first_binding` 0. It stays valid for the life
    /// of this object.
    pub fn bind_group(&self) -> &wgpu::BindGroup {
        &self.sampling.bind_group
    }

    /// The layout entries of [`Self::bind_group`]'s resources at bindings `first_binding`,
    /// `+ 1`, `+ 2` (the atlas, the comparison sampler, the light buffer), for an engine that
    /// puts them into a bind group of its own beside its other resources. Pair them with
    /// [`Self::bind_group_entries`] and the WGSL of
    /// [`crate::wgsl::Composer::shadows`] at the same group and first binding.
    pub fn layout_entries(
        first_binding: u32,
        visibility: wgpu::ShaderStages,
    ) -> [wgpu::BindGroupLayoutEntry; 3] {
        crate::gpu::sampling_layout_entries(
            wgpu::TextureViewDimension::D2,
            size_of::<GpuShadowLight>() as u64,
            first_binding,
            visibility,
        )
    }

    /// The bind group entries of the atlas, its sampler and the light buffer at bindings
    /// `first_binding`, `+ 1`, `+ 2` (see [`Self::layout_entries`]). They stay valid for the
    /// life of this object.
    pub fn bind_group_entries(&self, first_binding: u32) -> [wgpu::BindGroupEntry<'_>; 3] {
        self.sampling.entries(&self.atlas_view, first_binding)
    }

    fn slot_mut(&mut self, id: LightId) -> Result<&mut Slot, ShadowError> {
        let index = self.generations.slot(id).ok_or(ShadowError::UnknownLight(id))?;
        self.slots[index].as_mut().ok_or(ShadowError::UnknownLight(id))
    }

    /// Uploads one slot of the light buffer (zeroes for a free slot).
    fn write_slot(&self, index: usize) {
        let record = match &self.slots[index] {
            Some(slot) => self.gpu_light(slot),
            None => GpuShadowLight::default(),
        };
        self.queue.write_buffer(
            &self.sampling.lights,
            index as u64 * size_of::<GpuShadowLight>() as u64,
            bytemuck::bytes_of(&record),
        );
    }

    fn gpu_light(&self, slot: &Slot) -> GpuShadowLight {
        let atlas = self.config.atlas_size as f32;
        let tile = |t: TileRect| {
            [
                t.x as f32 / atlas,
                t.y as f32 / atlas,
                t.size as f32 / atlas,
                t.size as f32,
            ]
        };
        let l = &slot.light;
        GpuShadowLight {
            position: l.frame.position.to_array(),
            range: l.range,
            orientation: l.frame.orientation.to_array(),
            tile_front: tile(slot.tiles.front),
            tile_back: tile(slot.tiles.back),
            guard_scale: self.guard_scale,
            depth_bias: l.settings.depth_bias,
            normal_bias: l.settings.normal_bias,
            pcf_radius: l.settings.pcf_radius,
            pcf_taps: l.settings.pcf_taps,
            enabled: 1,
            exact: (self.coverage == Coverage::Exact) as u32,
            light_radius: l.settings.light_radius,
        }
    }

    /// Records the shadow pass of every registered light into `encoder`: clears the atlas and
    /// draws each caster into each hemisphere tile it can reach. Per-frame uniforms are written
    /// through the queue, so submit `encoder` before the next `render`. `timestamp_writes`
    /// times the pass where the device has timestamp queries.
    ///
    /// # Errors
    /// [`ShadowError::InvalidCaster`] for a caster whose position attribute does not fit its
    /// stride or has an unsupported format, or whose model matrix or bounds are not finite;
    /// nothing is recorded then.
    pub fn render(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<ShadowStats, ShadowError> {
        self.guarded(|s| s.record(encoder, casters, false, timestamp_writes))
    }

    /// [`Self::render`] that redraws only the lights whose shadows may have changed, leaving
    /// the others' tiles as they are (cached shadow maps). A light is redrawn when it was
    /// added, changed by [`Self::update_light`] or [`Self::invalidate`]d since its last
    /// update, or when a [`Caster::dynamic`] caster reaches it now or reached it at its last
    /// update. Everything else is the caller's promise: the static casters (`dynamic: false`)
    /// are the same, in the same place, as at each light's last update; say otherwise with
    /// [`Self::invalidate`]. Casters have no identity across calls, so a caster that was static
    /// at a light's last update and is now moved, hidden or flagged dynamic is a change to the
    /// static casters too (invalidate what it reached); one dynamic then and now needs
    /// nothing. A redrawn light's tiles come out texel for texel as [`Self::render`] would
    /// draw them. The pass loads the atlas and clears each redrawn tile with a full-tile
    /// triangle at depth 1. Every update marks what it drew as current when it is recorded,
    /// so submit every encoder these calls record into.
    ///
    /// # Errors
    /// As [`Self::render`].
    pub fn render_cached(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<ShadowStats, ShadowError> {
        self.guarded(|s| s.record(encoder, casters, true, timestamp_writes))
    }

    /// [`Self::render`] with one draw call per caster instead of one per caster and
    /// hemisphere, for [`Coverage::Raster`]: each draw has an instance per (light, hemisphere)
    /// that the caster reaches, and its vertex shader places the paraboloid image in that
    /// instance's tile (clip distances at the tile's four edges and the hemisphere plane). The
    /// draw calls, and so the CPU encode time, grow with the casters, not with casters ×
    /// lights; the culling tests still run per caster and light. The atlas matches
    /// [`Self::render`]'s up to rasterization rounding at triangle edges (a different
    /// transform to the same pixels). With [`Coverage::Exact`] this is the same update as
    /// [`Self::render`] (one setup dispatch per caster for every hemisphere it reaches, one
    /// indirect draw per batch of records), texel for texel.
    ///
    /// # Errors
    /// As [`Self::render`].
    pub fn render_instanced(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<ShadowStats, ShadowError> {
        self.guarded(|s| s.record_instanced(encoder, casters, timestamp_writes))
    }

    /// Runs an update inside wgpu error scopes: what wgpu rejects while it records (a lost or
    /// destroyed device, say, or running out of memory growing the passes' buffers) comes back
    /// as an error rather than reaching the device's error handler, and every light is marked
    /// stale, so a later update draws them all.
    fn guarded(
        &mut self,
        update: impl FnOnce(&mut Self) -> Result<ShadowStats, ShadowError>,
    ) -> Result<ShadowStats, ShadowError> {
        let device = self.device.clone();
        crate::gpu::scoped(&device, || update(self)).unwrap_or_else(|e| {
            for slot in self.slots.iter_mut().flatten() {
                slot.dirty = true;
            }
            Err(ShadowError::from_wgpu(e))
        })
    }

    /// The update with the culling on the GPU: a compute pass tests every (caster, light
    /// hemisphere) pair by bounding sphere and writes each caster's instance list and
    /// indirect draw arguments, and the render pass draws the casters from those, so the
    /// CPU's work grows with the casters only (their uploads, and a draw call each where they
    /// cannot share a multi-draw), not with casters × lights.
    /// - With [`Coverage::Raster`] the vertex stage is [`Self::render_instanced`]'s, and so is
    ///   the atlas, texel for texel.
    /// - With [`Coverage::Exact`] the exact setup runs in the vertex stage (a quad of four
    ///   vertices per triangle and an instance per map reached: each vertex pulls its triangle
    ///   and bounds it in the map's tile, where [`Self::render`] counts records on the GPU
    ///   between a setup dispatch and the draw); the fragment test is [`Self::render`]'s, and
    ///   so is the atlas, texel for texel. It needs storage buffers in vertex shaders
    ///   ([`wgpu::DownlevelFlags::VERTEX_STORAGE`]).
    ///
    /// In both modes, casters on the same buffers (and, in raster mode, indexed with the same
    /// position layout) are one `multi_draw_indexed_indirect` where the device has
    /// [`wgpu::Features::INDIRECT_FIRST_INSTANCE`]; elsewhere each caster is a draw of its own.
    ///
    /// The returned stats count no culled pairs, no triangles and no setup dispatches (the
    /// GPU decides them).
    ///
    /// # Errors
    /// As [`Self::render`]; [`ShadowError::Gpu`] where the pass cannot be made (no storage
    /// buffers in vertex shaders).
    pub fn render_gpu_driven(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<ShadowStats, ShadowError> {
        self.guarded(|s| s.record_gpu_driven(encoder, casters, false, timestamp_writes))
    }

    /// [`Self::render_gpu_driven`] that redraws only the lights [`Self::render_cached`] would
    /// (added, changed, invalidated, or reached by a dynamic caster now or at their last
    /// update; the same caller's promise about static casters): the others' tiles stay, and
    /// neither processor spends anything on them but the CPU's test of the dynamic casters.
    ///
    /// # Errors
    /// As [`Self::render_gpu_driven`].
    pub fn render_gpu_driven_cached(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<ShadowStats, ShadowError> {
        self.guarded(|s| s.record_gpu_driven(encoder, casters, true, timestamp_writes))
    }

    /// Makes the instanced raster pass on first use.
    fn ensure_instanced(&mut self) -> Result<(), ShadowError> {
        if let TilePass::Raster(_, _, instanced @ None) = &mut self.pass {
            let device = &self.device;
            let atlas_size = self.config.atlas_size;
            let format = self.config.depth.format();
            let made = crate::gpu::scoped(device, || {
                let maps = InstancedMaps::new(device, atlas_size);
                let pass = DepthPass::with_map_layout(
                    device,
                    "dpsm instanced shadow pass",
                    crate::wgsl::pass("dpsm::pass::shadow_instanced"),
                    DepthStyle::frag_depth(format),
                    None,
                    Some(&maps.layout),
                );
                (pass, maps)
            })
            .map_err(ShadowError::from_wgpu)?;
            *instanced = Some(made);
        }
        Ok(())
    }

    fn record_gpu_driven(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        cached: bool,
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<ShadowStats, ShadowError> {
        if let TilePass::Exact(exact) = &mut self.pass {
            exact
                .ensure_pulled(
                    &self.device,
                    crate::wgsl::pass("dpsm::pass::shadow_exact"),
                    self.config.depth.format(),
                )
                .map_err(ShadowError::Gpu)?;
        } else {
            self.ensure_instanced()?;
        }
        if self.gpu_cull.is_none() {
            let device = &self.device;
            self.gpu_cull = Some(
                crate::gpu::scoped(device, || crate::gpu_cull::GpuCull::new(device))
                    .map_err(ShadowError::from_wgpu)?,
            );
        }
        // The lights to draw (all, or those a cached update must redraw) and their two maps
        // each, in slot order; they are current once this is recorded.
        let world_bounds = world_bounds(casters);
        let dynamic = dynamic_casters(casters);
        let mut records: Vec<GpuHemisphereParams> = Vec::new();
        let mut clears: Vec<TileRect> = Vec::new();
        let mut skipped = 0;
        // (slot, whether a dynamic caster reaches it now), for the lights drawn: marked current
        // once everything below has been recorded.
        let mut drawn: Vec<(usize, bool)> = Vec::new();
        for (index, slot) in self.slots.iter().enumerate() {
            let Some(slot) = slot else { continue };
            let l = &slot.light;
            let dynamic_now = slot.reached_by(&dynamic, &world_bounds);
            if cached && slot.unchanged(dynamic_now) {
                skipped += 1;
                continue;
            }
            drawn.push((index, dynamic_now));
            records.push(hemisphere_record(
                l,
                slot.tiles.front,
                Hemisphere::Front,
                self.guard_scale,
            ));
            records.push(hemisphere_record(
                l,
                slot.tiles.back,
                Hemisphere::Back,
                self.guard_scale,
            ));
            clears.extend([slot.tiles.front, slot.tiles.back]);
        }
        let map_count = records.len() as u32;
        let load = cached && self.atlas_cleared;
        if let (TilePass::Exact(exact), Some(cull)) = (&mut self.pass, &mut self.gpu_cull) {
            exact
                .prepare(&self.device, &self.queue, casters, false)
                .map_err(|(index, problem)| ShadowError::InvalidCaster { index, problem })?;
            let draws = exact
                .record_pulled(
                    &self.device,
                    &self.queue,
                    encoder,
                    (&self.atlas_view, self.config.atlas_size),
                    &records,
                    casters,
                    &world_bounds,
                    cull,
                    (load, &clears, &self.tile_clear),
                    timestamp_writes,
                )
                .map_err(|(index, problem)| ShadowError::InvalidCaster { index, problem })?;
            mark_drawn(&mut self.slots, &drawn);
            self.atlas_cleared = true;
            return Ok(ShadowStats {
                hemispheres: map_count,
                skipped,
                draws,
                ..Default::default()
            });
        }
        let (TilePass::Raster(_, _, Some((pass_state, maps))), Some(cull)) =
            (&mut self.pass, &mut self.gpu_cull)
        else {
            unreachable!("made above")
        };
        pass_state
            .prepare_with_bases(&self.device, &self.queue, casters, map_count)
            .map_err(|(index, problem)| ShadowError::InvalidCaster { index, problem })?;
        // One multi-draw per run of indexed casters on the same buffers and layout, where the
        // device has indirect first instances (each draw's first instance is its list's
        // start) and the casters' parameters fit one storage binding; else a draw per caster.
        let limits = self.device.limits();
        let multi = self
            .device
            .features()
            .contains(wgpu::Features::INDIRECT_FIRST_INSTANCE)
            && map_count > 0
            && casters.len() as u64 * size_of::<GpuCasterParams>() as u64
                <= limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        maps.reserve_all(
            &self.device,
            records.len() as u64,
            casters.len() as u64 * map_count as u64,
            if multi { casters.len() as u64 } else { 0 },
        );
        if !records.is_empty() {
            self.queue
                .write_buffer(&maps.buffer, 0, bytemuck::cast_slice(&records));
        }
        if multi {
            pass_state.prepare_multi(&self.device, casters);
            let params: Vec<GpuCasterParams> = casters
                .iter()
                .enumerate()
                .map(|(i, c)| GpuCasterParams {
                    model: c.model.to_cols_array_2d(),
                    base: (i as u32).saturating_mul(map_count),
                    _pad: [0; 3],
                })
                .collect();
            maps.write_multi(&self.queue, &params, map_count);
        }
        cull.record(
            &self.device,
            &self.queue,
            encoder,
            casters,
            &world_bounds,
            map_count,
            &maps.buffer,
            &maps.instances,
            |i, c| match &c.indices {
                Some(ix) => {
                    let first_instance = if multi { i as u32 * map_count } else { 0 };
                    [
                        c.range.len() as u32,
                        0,
                        c.range.start,
                        ix.base_vertex as u32,
                        first_instance,
                    ]
                }
                None => [c.range.len() as u32, 0, c.range.start, 0, 0],
            },
        )
        .map_err(|(index, problem)| ShadowError::InvalidCaster { index, problem })?;
        mark_drawn(&mut self.slots, &drawn);
        self.atlas_cleared = true;
        let mut stats = ShadowStats {
            hemispheres: map_count,
            skipped,
            ..Default::default()
        };
        {
            let mut pass = crate::gpu::atlas_pass(
                encoder,
                &self.atlas_view,
                "dpsm gpu-driven shadow pass",
                load,
                timestamp_writes,
            );
            if load {
                // The redrawn tiles start at depth 1.
                crate::gpu::clear_tiles(&mut pass, &self.tile_clear, &clears, self.config.atlas_size);
            }
            pass.set_bind_group(0, &maps.bind_group, &[]);
            let mut binder = CasterBinder::default();
            let stride = crate::gpu_cull::ARGS_WORDS * 4;
            let mut i = 0;
            while map_count > 0 && i < casters.len() {
                let c = &casters[i];
                if c.range.is_empty() {
                    i += 1;
                    continue;
                }
                let Some(ix) = c.indices.as_ref().filter(|_| multi) else {
                    pass_state.draw_instances_indirect(
                        &mut pass,
                        &mut binder,
                        i,
                        c,
                        &cull.args,
                        i as u64 * stride,
                    );
                    stats.draws += 1;
                    i += 1;
                    continue;
                };
                // The run of casters from i that one multi-draw can take.
                let run = casters[i..]
                    .iter()
                    .take_while(|d| {
                        !d.range.is_empty()
                            && d.position == c.position
                            && d.vertices == c.vertices
                            && d.indices
                                .as_ref()
                                .is_some_and(|dx| dx.buffer == ix.buffer && dx.format == ix.format)
                    })
                    .count();
                pass_state.draw_multi_indirect(
                    &mut pass,
                    &mut binder,
                    c,
                    &cull.args,
                    i as u64 * stride,
                    run as u32,
                );
                stats.draws += 1;
                i += run;
            }
            leave_no_clip_distances(&mut pass, &self.tile_clear);
        }
        Ok(stats)
    }

    fn record_instanced(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<ShadowStats, ShadowError> {
        self.ensure_instanced()?;
        match &mut self.pass {
            TilePass::Raster(_, _, Some((p, _))) => p.prepare(&self.device, &self.queue, casters),
            TilePass::Raster(p, _, None) => p.prepare(&self.device, &self.queue, casters),
            TilePass::Exact(p) => p.prepare(&self.device, &self.queue, casters, true),
        }
        .map_err(|(index, problem)| ShadowError::InvalidCaster { index, problem })?;
        let world_bounds = world_bounds(casters);
        let mut stats = ShadowStats::default();
        let mut records: Vec<GpuHemisphereParams> = Vec::new();
        let mut ranges: Vec<std::ops::Range<u32>> = Vec::with_capacity(casters.len());
        let live: Vec<&Slot> = self.slots.iter().flatten().collect();
        stats.hemispheres = 2 * live.len() as u32;
        for wb in &world_bounds {
            let first = records.len() as u32;
            for slot in &live {
                let l = &slot.light;
                for (h, tile) in [
                    (Hemisphere::Front, slot.tiles.front),
                    (Hemisphere::Back, slot.tiles.back),
                ] {
                    if !reaches(l, *wb, h) {
                        stats.culled += 1;
                        continue;
                    }
                    records.push(hemisphere_record(l, tile, h, self.guard_scale));
                }
            }
            ranges.push(first..records.len() as u32);
        }
        let limits = self.device.limits();
        let bytes = (records.len() as u64)
            .next_power_of_two()
            .saturating_mul(size_of::<GpuHemisphereParams>() as u64);
        if bytes > limits.max_storage_buffer_binding_size.min(limits.max_buffer_size) {
            return Err(ShadowError::InvalidCaster {
                index: casters.len().saturating_sub(1),
                problem: CasterProblem::TooMany {
                    count: records.len() as u64,
                    what: "(caster, light, hemisphere) instances",
                    bytes,
                },
            });
        }
        // Every light is drawn afresh: mark each current, and remember whether a dynamic
        // caster reaches it (so that a later cached update erases that caster's shadow).
        let dynamic = dynamic_casters(casters);
        for slot in self.slots.iter_mut().flatten() {
            slot.dirty = false;
            slot.dynamic_reach = slot.reached_by(&dynamic, &world_bounds);
        }
        self.atlas_cleared = true;
        if matches!(self.pass, TilePass::Exact(_)) {
            let jobs: Vec<(usize, usize)> = ranges
                .iter()
                .enumerate()
                .flat_map(|(i, r)| r.clone().map(move |m| (i, m as usize)))
                .collect();
            let e = self.record_exact(
                encoder,
                casters.len(),
                &records,
                &jobs,
                false,
                &[],
                timestamp_writes,
            )?;
            stats.draws = e.draws;
            stats.dispatches = e.dispatches;
            stats.triangles = e.triangles;
            return Ok(stats);
        }
        let (pass_state, maps) = match &mut self.pass {
            TilePass::Raster(_, _, Some((p, maps))) => (&*p, maps),
            // Exact returned above; the instanced raster pass was made above.
            TilePass::Exact(_) | TilePass::Raster(_, _, None) => unreachable!("handled above"),
        };
        maps.write(&self.device, &self.queue, &records);
        if let Some(cull) = self.gpu_cull.as_mut() {
            cull.release_stale(&maps.buffer, &maps.instances);
        }
        let mut pass = crate::gpu::atlas_pass(
            encoder,
            &self.atlas_view,
            "dpsm instanced shadow pass",
            false,
            timestamp_writes,
        );
        pass.set_bind_group(0, &maps.bind_group, &[]);
        let mut binder = CasterBinder::default();
        for (i, range) in ranges.into_iter().enumerate() {
            if range.is_empty() {
                continue;
            }
            stats.triangles += pass_state.draw_instances(&mut pass, &mut binder, i, &casters[i], range);
            stats.draws += 1;
        }
        leave_no_clip_distances(&mut pass, &self.tile_clear);
        Ok(stats)
    }

    /// Records the exact update of `jobs` (caster, index into `maps`); see
    /// [`ExactPass::record`]. When it cannot, nothing is recorded and every light is marked
    /// stale, so the next update draws them all. Call only with [`Coverage::Exact`].
    #[allow(clippy::too_many_arguments)]
    fn record_exact(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: usize,
        maps: &[GpuHemisphereParams],
        jobs: &[(usize, usize)],
        load: bool,
        clears: &[TileRect],
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<crate::pull::ExactStats, ShadowError> {
        let TilePass::Exact(exact) = &mut self.pass else {
            unreachable!("called with exact coverage only")
        };
        // Caster by caster, so that one dispatch sets up a caster against all the maps it
        // reaches (the order of the records does not change the atlas: the depth test keeps
        // the nearest).
        let mut jobs = jobs.to_vec();
        jobs.sort_by_key(|&(caster, _)| caster);
        exact
            .record(
                &self.device,
                &self.queue,
                encoder,
                &self.atlas_view,
                self.config.atlas_size,
                maps,
                &jobs,
                load,
                clears,
                &self.tile_clear,
                timestamp_writes,
            )
            .map_err(|problem| {
                for slot in self.slots.iter_mut().flatten() {
                    slot.dirty = true;
                }
                ShadowError::InvalidCaster {
                    index: casters.saturating_sub(1),
                    problem,
                }
            })
    }

    fn record(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        cached: bool,
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<ShadowStats, ShadowError> {
        self.pass.prepare(&self.device, &self.queue, casters)?;
        let world_bounds = world_bounds(casters);
        let mut records = Vec::new();
        let mut work: Vec<(TileRect, usize, Vec<usize>)> = Vec::new();
        let mut stats = ShadowStats::default();
        let guard_scale = self.guard_scale;
        let dynamic = dynamic_casters(casters);
        for slot in self.slots.iter_mut().flatten() {
            let l = &slot.light;
            let hemispheres = [
                (Hemisphere::Front, slot.tiles.front),
                (Hemisphere::Back, slot.tiles.back),
            ];
            let reaches = |i: usize, h: Hemisphere| reaches(l, world_bounds[i], h);
            // Only the dynamic casters decide whether a clean light is redrawn.
            let dynamic_now = slot.reached_by(&dynamic, &world_bounds);
            if cached && slot.unchanged(dynamic_now) {
                stats.skipped += 1;
                continue;
            }
            let mut culled = 0;
            let reach: Vec<Vec<usize>> = hemispheres
                .iter()
                .map(|(h, _)| {
                    let draws: Vec<usize> = (0..casters.len()).filter(|&i| reaches(i, *h)).collect();
                    culled += casters.len() - draws.len();
                    draws
                })
                .collect();
            slot.dirty = false;
            slot.dynamic_reach = dynamic_now;
            stats.culled += culled as u32;
            for ((h, tile), draws) in hemispheres.into_iter().zip(reach) {
                work.push((tile, records.len(), draws));
                records.push(hemisphere_record(l, tile, h, guard_scale));
            }
        }
        // The first pass clears the whole atlas, so that a cached update never leaves texels
        // outside every tile at the texture's initial zero.
        let load = cached && self.atlas_cleared;
        self.atlas_cleared = true;
        if matches!(self.pass, TilePass::Exact(_)) {
            let jobs: Vec<(usize, usize)> = work
                .iter()
                .flat_map(|(_, record, draws)| draws.iter().map(move |&i| (i, *record)))
                .collect();
            let clears: Vec<TileRect> = if load {
                work.iter().map(|w| w.0).collect()
            } else {
                Vec::new()
            };
            let e = self.record_exact(
                encoder,
                casters.len(),
                &records,
                &jobs,
                load,
                &clears,
                timestamp_writes,
            )?;
            stats.hemispheres = work.len() as u32;
            stats.draws = e.draws;
            stats.dispatches = e.dispatches;
            stats.triangles = e.triangles;
            return Ok(stats);
        }
        let (raster, hemisphere_params) = match &mut self.pass {
            TilePass::Raster(p, maps, _) => (&*p, &*maps),
            TilePass::Exact(_) => unreachable!("returned above"),
        };
        hemisphere_params.write(&self.queue, &records);
        let mut pass = crate::gpu::atlas_pass(
            encoder,
            &self.atlas_view,
            "dpsm shadow pass",
            load,
            timestamp_writes,
        );
        let mut binder = CasterBinder::default();
        for (tile, record, draws) in &work {
            stats.hemispheres += 1;
            let (x, y, s) = (tile.x as f32, tile.y as f32, tile.size as f32);
            pass.set_viewport(x, y, s, s, 0.0, 1.0);
            pass.set_scissor_rect(tile.x, tile.y, tile.size, tile.size);
            if load {
                pass.set_pipeline(&self.tile_clear);
                pass.draw(0..3, 0..1);
                binder.pipeline_changed();
            }
            pass.set_bind_group(
                0,
                &hemisphere_params.bind_group,
                &[hemisphere_params.offset(*record)],
            );
            for &i in draws {
                stats.triangles += raster.draw(&mut pass, &mut binder, i, &casters[i]);
                stats.draws += 1;
            }
        }
        leave_no_clip_distances(&mut pass, &self.tile_clear);
        Ok(stats)
    }
}
