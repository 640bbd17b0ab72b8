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
//! One depth-only render pass over the whole atlas per [`ShadowMaps::update`]: for each light
//! and hemisphere, the viewport and scissor are set to the hemisphere's tile and every caster
//! whose bounding sphere reaches into the light's range and that hemisphere is drawn with the
//! paraboloid vertex transform of `projection.wgsl`. The depth is the radial distance over the
//! range, in `Depth32Float` (or `Depth16Unorm`, [`AtlasDepth`]), compared `LessEqual`, cleared to 1
//! (nothing within range).
//!
//! **Coverage.** By default ([`Coverage::Auto`] where the device allows it) the passes use
//! exact coverage ([`crate::exact`]): a compute setup pulls each triangle from the caster's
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
//! the disk read the other hemisphere instead (see `shaders/shadow.wgsl`).
//!
//! **One update, a grid of ways** ([`UpdateOptions`]), each filling the same atlas:
//! [`crate::Redraw::Changed`] redraws only the lights whose shadows may have changed (cached
//! shadow maps, with [`Caster::dynamic`] and [`ShadowMaps::invalidate`]);
//! [`UpdatePath::Instanced`] draws each caster once, with an instance per (light, hemisphere)
//! it reaches, placed in its tile by the vertex shader (`shaders/pass/shadow_instanced.wgsl`), so
//! the draw calls grow with the casters alone; [`UpdatePath::GpuDriven`] culls on the GPU.
//! Every path takes either redraw, and one planner ([`crate::update`]'s) decides for all of
//! them what is drawn.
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

use crate::atlas::{AtlasAllocator, FullAtlasPolicy, LightTiles, TileRect};
use crate::caster::{Caster, CasterProblem, GpuCasterParams};
use crate::counters::Instrument;
use crate::exact::pulled::Pulled;
use crate::exact::setup::SetupJobs;
use crate::exact::{Coverage, ExactPass};
use crate::gpu::{SamplingGroup, UniformArray};
use crate::gpu_cull::GpuCull;
use crate::hemisphere::GpuHemisphereParams;
use crate::light::{ConfigProblem, ShadowConfig, ShadowError, ShadowLight, ShadowStats, MIN_TILE};
use crate::projection;
use crate::raster::{
    leave_no_clip_distances, CasterBinder, DepthPass, DepthStyle, InstancedMaps, PipelineKey,
};
use crate::slots::{Generations, LightId};
use crate::update::{commit, mark_all_stale, plan, Plan, Slot, UpdateOptions, UpdatePath};

/// The paraboloid depth passes of either coverage mode.
enum TilePass {
    /// The per-tile raster pass with its per-hemisphere uniforms (a dynamic offset per map),
    /// and the instanced pass once asked for.
    Raster(DepthPass, UniformArray, Option<(DepthPass, InstancedMaps)>),
    /// The exact record pass (every path), and the GPU-driven vertex-stage pass once an
    /// update needs it (boxed: most maps never make it).
    Exact(ExactPass, Option<Box<Pulled>>),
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
                    crate::exact::mode::with_early_depth(
                        device,
                        crate::wgsl::pass("dpsm::pass::shadow_exact"),
                    ),
                );
                TilePass::Exact(
                    ExactPass::new(device, setup, depth, format).map_err(ShadowError::Gpu)?,
                    None,
                )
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
}

/// One light slot of the light buffer that the sampling functions read; matches
/// `DpsmShadowLight` in `shaders/shadow.wgsl`.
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
    /// Tile scale of the light's maps: `s = 1 + guard`, times the zoom for a spot
    /// ([`ShadowLight::tile_scale`]).
    pub guard_scale: f32,
    /// Depth bias, texel footprints (0 for the texel-ray test).
    pub depth_bias: f32,
    /// Normal offset, texel footprints (0 for the texel-ray test).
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
    /// 1 for [`crate::ShadowTest::TexelRay`], 0 for the biased test.
    pub texel_ray: u32,
    /// The atlas format's depth step over the range: `1 / 65535` for the 16-bit atlas, 0 for
    /// `f32` (whose error the texel-ray test takes as relative).
    pub depth_step: f32,
    /// A spot's cone as a paraboloid radius ([`crate::projection::spot_zoom`]); 0 for a point
    /// light.
    pub spot_zoom: f32,
    pub _pad: u32,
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
    /// Writes depth 1 over a tile (the viewport), for [`crate::Redraw::Changed`].
    tile_clear: wgpu::RenderPipeline,
    /// The GPU-driven update's culling pass, made on first use.
    gpu_cull: Option<GpuCull>,
    /// Whether a pass has cleared the whole atlas yet (a cached update loads it after that).
    atlas_cleared: bool,
}

impl ShadowMaps {
    /// Features the raster coverage mode needs, and so what to request on a device where
    /// exact coverage may be unavailable: [`wgpu::Features::CLIP_DISTANCES`]. Exact coverage
    /// (the default where the device has compute shaders and indirect draws) needs none.
    pub const REQUIRED_FEATURES: wgpu::Features = wgpu::Features::CLIP_DISTANCES;

    /// The atlas texture's format by default ([`crate::AtlasDepth::Float32`]);
    /// [`Self::atlas_format`] is the one a `ShadowMaps` has.
    pub const ATLAS_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

    /// Creates the atlas and the pass on `device`.
    ///
    /// [`ShadowConfig::coverage`] `Auto` takes [`Coverage::Exact`] where
    /// [`crate::exact::exact_supported`] says the device can, else [`Coverage::Raster`].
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
            Coverage::Exact if !crate::exact::exact_supported(device) => {
                return Err(ShadowError::ExactUnsupported)
            }
            Coverage::Exact => Coverage::Exact,
            Coverage::Auto if crate::exact::exact_supported(device) => Coverage::Exact,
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
            let tile_clear = crate::gpu::tile_clear_pipeline(device, config.depth.format());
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

    /// What the exact record path's setup did in the last update, where that update was given
    /// [`UpdateOptions::counters`] and took the record path ([`Coverage::Exact`] with
    /// [`UpdatePath::PerMap`] or [`UpdatePath::Instanced`]); `Ok(None)` otherwise. Call it
    /// after submitting the update's encoder: it waits for the device.
    ///
    /// # Errors
    /// [`crate::CountersError::Readback`] when the counters cannot be read back.
    pub fn read_exact_work(&self) -> Result<Option<crate::ExactWork>, crate::CountersError> {
        match &self.pass {
            TilePass::Exact(exact, _) => exact
                .read_work(&self.device)
                .map_err(crate::CountersError::Readback),
            TilePass::Raster(..) => Ok(None),
        }
    }

    /// The tile scale `s = 1 + guard` of every point light's tiles; a spot's tile has its own,
    /// this times its zoom ([`ShadowLight::tile_scale`]).
    pub fn guard_scale(&self) -> f32 {
        self.guard_scale
    }

    /// Registers a light and allocates its tiles: two for a point light, one for a spot.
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
            .allocate(light.tile_size, light.kind.maps(), self.config.full_policy)?;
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

    /// Replaces a light's parameters; a changed tile size, or a change between point and spot
    /// (two tiles or one), reallocates its tiles.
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
        let old_maps = slot.light.kind.maps();
        if light.tile_size != old_request || light.kind.maps() != old_maps {
            // Free first so the light may grow into its own space; on failure take the old
            // tiles back (they were just freed, so the same request fits again).
            self.allocator.free_pair(old_tiles)?;
            match self
                .allocator
                .allocate(light.tile_size, light.kind.maps(), policy)
            {
                Ok(t) => self.slot_mut(id)?.tiles = t,
                Err(e) => {
                    let restored =
                        self.allocator
                            .allocate(old_tiles.size(), old_maps, FullAtlasPolicy::Error)?;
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

    /// Marks a light's tiles stale, so that the next [`crate::Redraw::Changed`] update redraws them: call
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
            // A spot has no back tile: its lookups never read one.
            tile_back: tile(slot.tiles.back.unwrap_or(slot.tiles.front)),
            guard_scale: l.tile_scale(self.guard_scale),
            depth_bias: l.settings.test.biases().0,
            normal_bias: l.settings.test.biases().1,
            pcf_radius: l.settings.pcf_radius,
            pcf_taps: l.settings.pcf_taps,
            enabled: 1,
            exact: (self.coverage == Coverage::Exact) as u32,
            light_radius: l.settings.light_radius,
            texel_ray: l.settings.test.texel_ray(),
            depth_step: self.config.depth.depth_step(),
            spot_zoom: match l.kind {
                crate::LightKind::Point => 0.0,
                crate::LightKind::Spot { outer_angle } => crate::projection::spot_zoom(outer_angle),
            },
            _pad: 0,
        }
    }

    /// Whether this device can take `path` in this coverage mode. [`UpdatePath::PerMap`]
    /// always can; [`UpdatePath::Instanced`] in raster mode and [`UpdatePath::GpuDriven`] need
    /// storage buffers in vertex shaders (and the GPU-driven path compute shaders), which
    /// WebGL2 lacks. It answers by making the path's pipelines (once; the update would make
    /// them on first use anyway) inside an error scope, so nothing reaches the device's error
    /// handler.
    pub fn supports(&mut self, path: UpdatePath) -> bool {
        self.ensure_path(path).is_ok()
    }

    /// Records one update of the shadow maps into `encoder`: the lights `options.redraw` names,
    /// drawn by `options.path`, each caster into each map it can reach (by bounding sphere:
    /// within the light's range and not wholly behind the hemisphere plane). Per-frame data is
    /// written through the queue, so submit `encoder` before the next update; and submit every
    /// encoder an update records into, since the update marks what it drew as current.
    ///
    /// # Errors
    /// - [`ShadowError::InvalidCaster`] for a caster whose position attribute does not fit its
    ///   stride or has an unsupported format, whose model matrix or bounds are not finite, or
    ///   (exact coverage) whose buffers lack [`wgpu::BufferUsages::STORAGE`]; nothing is
    ///   recorded then.
    /// - [`ShadowError::PathUnsupported`] for a path this device cannot take
    ///   ([`Self::supports`]).
    /// - [`ShadowError::Gpu`] / [`ShadowError::OutOfMemory`] for what wgpu refused while the
    ///   update recorded (a lost device, say); every light is then marked stale, so the next
    ///   update draws them all.
    pub fn update(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        options: UpdateOptions<'_>,
    ) -> Result<ShadowStats, ShadowError> {
        let device = self.device.clone();
        crate::gpu::scoped(&device, || self.record(encoder, casters, options)).unwrap_or_else(|e| {
            mark_all_stale(&mut self.slots);
            Err(ShadowError::from_wgpu(e))
        })
    }

    /// The update inside [`Self::update`]'s error scope: make the path, check the casters,
    /// plan, encode, commit.
    fn record(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        options: UpdateOptions<'_>,
    ) -> Result<ShadowStats, ShadowError> {
        let UpdateOptions {
            redraw,
            path,
            timestamp_writes,
            counters,
        } = options;
        self.ensure_path(path)?;
        let plan = plan(
            &self.slots,
            casters,
            redraw,
            path != UpdatePath::GpuDriven,
            self.atlas_cleared,
            self.guard_scale,
        );
        // The GPU-driven exact update takes the compute setup, culling its pairs on the GPU,
        // wherever every map has texel entries; else the vertex stage tests each pair.
        let setup_culls = path == UpdatePath::GpuDriven
            && matches!(self.pass, TilePass::Exact(..))
            && ExactPass::culls_on_gpu(&self.device, &plan.tiles, self.config.exact);
        self.prepare(casters, path, setup_culls, plan.maps.len() as u32)?;
        if let TilePass::Exact(exact, _) = &mut self.pass {
            exact.forget_work();
        }
        let encoded = match (&self.pass, path) {
            (TilePass::Exact(..), UpdatePath::PerMap | UpdatePath::Instanced) => self.encode_exact(
                encoder,
                casters,
                &plan,
                SetupJobs::Culled(&plan.jobs()),
                (timestamp_writes, counters),
            ),
            (TilePass::Exact(..), UpdatePath::GpuDriven) if setup_culls => self.encode_exact(
                encoder,
                casters,
                &plan,
                SetupJobs::OnGpu,
                (timestamp_writes, counters),
            ),
            (TilePass::Exact(..), UpdatePath::GpuDriven) => {
                self.encode_exact_gpu_driven(encoder, casters, &plan, (timestamp_writes, counters))
            }
            (TilePass::Raster(..), UpdatePath::PerMap) => {
                Ok(self.encode_per_map(encoder, casters, &plan, (timestamp_writes, counters)))
            }
            (TilePass::Raster(..), UpdatePath::Instanced) => {
                self.encode_instanced(encoder, casters, &plan, (timestamp_writes, counters))
            }
            (TilePass::Raster(..), UpdatePath::GpuDriven) => {
                self.encode_raster_gpu_driven(encoder, casters, &plan, (timestamp_writes, counters))
            }
        };
        let mut stats = encoded.inspect_err(|_| mark_all_stale(&mut self.slots))?;
        commit(&mut self.slots, &plan);
        self.atlas_cleared = true;
        stats.hemispheres = plan.maps.len() as u32;
        stats.skipped = plan.skipped;
        stats.culled = plan.culled;
        Ok(stats)
    }

    /// Makes the passes `path` needs on first use.
    fn ensure_path(&mut self, path: UpdatePath) -> Result<(), ShadowError> {
        let unsupported = |reason: String| ShadowError::PathUnsupported { path, reason };
        let device = &self.device;
        let format = self.config.depth.format();
        let atlas_size = self.config.atlas_size;
        match (&mut self.pass, path) {
            (_, UpdatePath::PerMap) | (TilePass::Exact(..), UpdatePath::Instanced) => {}
            (TilePass::Raster(_, _, instanced @ None), _) => {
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
                .map_err(|e| unsupported(e.to_string()))?;
                *instanced = Some(made);
            }
            (TilePass::Raster(..), _) => {}
            (TilePass::Exact(_, pulled @ None), UpdatePath::GpuDriven) => {
                let made = Pulled::new(
                    device,
                    crate::exact::mode::with_early_depth(
                        device,
                        crate::wgsl::pass("dpsm::pass::shadow_exact"),
                    ),
                    format,
                )
                .map_err(unsupported)?;
                *pulled = Some(Box::new(made));
            }
            (TilePass::Exact(_, Some(_)), UpdatePath::GpuDriven) => {}
        }
        if path == UpdatePath::GpuDriven && self.gpu_cull.is_none() {
            let device = &self.device;
            self.gpu_cull = Some(
                crate::gpu::scoped(device, || GpuCull::new(device))
                    .map_err(|e| unsupported(e.to_string()))?,
            );
        }
        Ok(())
    }

    /// Checks `casters` and uploads what the path's passes read of them (`maps`: the maps the
    /// update draws).
    fn prepare(
        &mut self,
        casters: &[Caster],
        path: UpdatePath,
        setup_culls: bool,
        maps: u32,
    ) -> Result<(), ShadowError> {
        let (device, queue) = (&self.device, &self.queue);
        match (&mut self.pass, path) {
            // Each path's geometry bind groups hold the casters' buffers: the path not taken
            // drops its own, so that buffers the caller has let go are not kept alive by them.
            (TilePass::Exact(records, Some(pulled)), UpdatePath::GpuDriven) if !setup_culls => {
                records.drop_geometry();
                pulled.prepare(device, casters)
            }
            (TilePass::Exact(_, None), UpdatePath::GpuDriven) if !setup_culls => {
                unreachable!("ensure_path made the GPU-driven pass")
            }
            (TilePass::Exact(records, pulled), _) => {
                if let Some(p) = pulled.as_mut() {
                    p.drop_geometry();
                }
                records.prepare(device, queue, casters)
            }
            (TilePass::Raster(p, _, _), UpdatePath::PerMap) => p.prepare(device, queue, casters),
            (TilePass::Raster(_, _, Some((p, _))), UpdatePath::Instanced) => {
                p.prepare(device, queue, casters)
            }
            // The instanced lists of the GPU-driven pass start at each caster's `maps` slots.
            (TilePass::Raster(_, _, Some((p, _))), UpdatePath::GpuDriven) => {
                p.prepare_with_bases(device, queue, casters, maps)
            }
            (TilePass::Raster(_, _, None), _) => unreachable!("ensure_path made the instanced pass"),
        }
        .map_err(|(index, problem)| ShadowError::InvalidCaster { index, problem })
    }

    /// The raster per-map pass: the redrawn tiles cleared when the atlas is loaded, then for
    /// each map the viewport and scissor of its tile and a draw of each caster that reaches it.
    fn encode_per_map(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        plan: &Plan,
        instrument: Instrument<'_>,
    ) -> ShadowStats {
        let TilePass::Raster(raster, params, _) = &self.pass else {
            unreachable!("raster coverage")
        };
        params.write(&self.queue, &plan.maps);
        let mut stats = ShadowStats::default();
        let mut pass = crate::gpu::atlas_pass(
            encoder,
            &self.atlas_view,
            "dpsm shadow pass",
            plan.load,
            instrument,
        );
        // The redrawn tiles start at depth 1, as on every path.
        crate::gpu::clear_tiles(&mut pass, &self.tile_clear, plan.clears(), self.config.atlas_size);
        let mut binder = CasterBinder::default();
        for (m, (tile, reach)) in plan.tiles.iter().zip(&plan.reach).enumerate() {
            let (x, y, s) = (tile.x as f32, tile.y as f32, tile.size as f32);
            pass.set_viewport(x, y, s, s, 0.0, 1.0);
            pass.set_scissor_rect(tile.x, tile.y, tile.size, tile.size);
            pass.set_bind_group(0, &params.bind_group, &[params.offset(m)]);
            for &i in reach {
                stats.triangles += raster.draw(&mut pass, &mut binder, i, &casters[i]);
                stats.draws += 1;
            }
        }
        leave_no_clip_distances(&mut pass, &self.tile_clear);
        stats
    }

    /// The raster instanced pass: one draw per caster, an instance per map it reaches.
    fn encode_instanced(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        plan: &Plan,
        instrument: Instrument<'_>,
    ) -> Result<ShadowStats, ShadowError> {
        // One record per (caster, map) instance, caster by caster.
        let mut records: Vec<GpuHemisphereParams> = Vec::new();
        let mut ranges: Vec<std::ops::Range<u32>> = Vec::with_capacity(casters.len());
        for maps in plan.by_caster(casters.len()) {
            let first = records.len() as u32;
            records.extend(maps.iter().map(|&m| plan.maps[m]));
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
        let TilePass::Raster(_, _, Some((pass_state, maps))) = &mut self.pass else {
            unreachable!("ensure_path made the instanced raster pass")
        };
        maps.write(&self.device, &self.queue, &records);
        if let Some(cull) = self.gpu_cull.as_mut() {
            cull.release_stale(&maps.buffer, &maps.instances);
        }
        let mut stats = ShadowStats::default();
        let mut pass = crate::gpu::atlas_pass(
            encoder,
            &self.atlas_view,
            "dpsm instanced shadow pass",
            plan.load,
            instrument,
        );
        crate::gpu::clear_tiles(&mut pass, &self.tile_clear, plan.clears(), self.config.atlas_size);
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

    /// The exact record path: the plan's culled jobs (per map and instanced alike) or, for
    /// the GPU-driven update, every caster against every map culled in the setup, through the
    /// setup and the record draws ([`crate::exact::setup`]).
    fn encode_exact(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        plan: &Plan,
        jobs: SetupJobs<'_>,
        instrument: Instrument<'_>,
    ) -> Result<ShadowStats, ShadowError> {
        let TilePass::Exact(exact, _) = &mut self.pass else {
            unreachable!("exact coverage")
        };
        let e = exact
            .record(
                &self.device,
                &self.queue,
                encoder,
                (&self.atlas_view, self.config.atlas_size),
                (&plan.maps, &plan.tiles),
                jobs,
                (plan.load, plan.clears(), &self.tile_clear),
                self.config.exact,
                instrument,
            )
            .map_err(|problem| ShadowError::InvalidCaster {
                index: casters.len().saturating_sub(1),
                problem,
            })?;
        Ok(ShadowStats {
            draws: e.draws,
            dispatches: e.dispatches,
            triangles: e.triangles,
            ..Default::default()
        })
    }

    /// The GPU-driven exact pass in the vertex stage ([`crate::exact::pulled`]), for maps
    /// that outgrow the texel buffer.
    fn encode_exact_gpu_driven(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        plan: &Plan,
        instrument: Instrument<'_>,
    ) -> Result<ShadowStats, ShadowError> {
        let (TilePass::Exact(_, Some(pulled)), Some(cull)) = (&mut self.pass, &mut self.gpu_cull) else {
            unreachable!("ensure_path made the GPU-driven pass and the culling pass")
        };
        let draws = pulled
            .record(
                &self.device,
                &self.queue,
                encoder,
                (&self.atlas_view, self.config.atlas_size),
                &plan.maps,
                casters,
                &plan.world_bounds,
                cull,
                (plan.load, plan.clears(), &self.tile_clear),
                instrument,
            )
            .map_err(|(index, problem)| ShadowError::InvalidCaster { index, problem })?;
        Ok(ShadowStats {
            draws,
            ..Default::default()
        })
    }

    /// The GPU-driven raster pass: the culling pass writes each caster's instance list and
    /// arguments, then the instanced vertex stage draws them, one multi-draw per run of casters
    /// on the same buffers where the device allows.
    fn encode_raster_gpu_driven(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        plan: &Plan,
        instrument: Instrument<'_>,
    ) -> Result<ShadowStats, ShadowError> {
        let (TilePass::Raster(_, _, Some((pass_state, maps))), Some(cull)) =
            (&mut self.pass, &mut self.gpu_cull)
        else {
            unreachable!("ensure_path made the instanced pass and the culling pass")
        };
        let map_count = plan.maps.len() as u32;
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
            plan.maps.len() as u64,
            casters.len() as u64 * map_count as u64,
            if multi { casters.len() as u64 } else { 0 },
        );
        if !plan.maps.is_empty() {
            self.queue
                .write_buffer(&maps.buffer, 0, bytemuck::cast_slice(&plan.maps));
        }
        if multi {
            pass_state.prepare_multi(&self.device, casters);
            let params: Vec<GpuCasterParams> = casters
                .iter()
                .enumerate()
                .map(|(i, c)| GpuCasterParams::of(c, (i as u32).saturating_mul(map_count)))
                .collect();
            maps.write_multi(&self.queue, &params, map_count);
        }
        cull.record(
            &self.device,
            &self.queue,
            encoder,
            casters,
            &plan.world_bounds,
            (map_count, instrument.1),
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
        let mut stats = ShadowStats::default();
        let mut pass = crate::gpu::atlas_pass(
            encoder,
            &self.atlas_view,
            "dpsm gpu-driven shadow pass",
            plan.load,
            instrument,
        );
        // The redrawn tiles start at depth 1.
        crate::gpu::clear_tiles(&mut pass, &self.tile_clear, plan.clears(), self.config.atlas_size);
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
                        && PipelineKey::of(d) == PipelineKey::of(c)
                        && d.vertices == c.vertices
                        && crate::raster::same_mask(d, c)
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
        Ok(stats)
    }
}
