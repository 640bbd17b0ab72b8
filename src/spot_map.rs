//! The perspective spot baseline: one perspective shadow map per spot light in one
//! `Depth32Float` 2D array, hardware depth with no fragment stage, as engines ship spot
//! shadows. The paraboloid spot ([`crate::LightKind::Spot`] in [`crate::ShadowMaps`]) is
//! measured against it; the lookups (`shaders/spot_shadow.wgsl`) take the same shadow test and
//! filter policy ([`ShadowSettings`]) as the cube baselines.
//!
//! The map looks along the spot's light-space +Z with light-space +X to the right and +Y up,
//! the orientation of the paraboloid tile: a light-space point `l` lands at
//! `u = ½ + ½ l.x / (l.z t)`, `v = ½ − ½ l.y / (l.z t)`, `t = tan(outer_angle / 2)`, so the
//! map's square holds the cone (its corners reach past it). Depth is reversed Z with the far
//! plane at infinity, as [`crate::CubeDepth::Perspective`]: a texel stores `near / l.z`,
//! cleared to 0, compared `GreaterEqual`. The projection is written once in WGSL
//! (`shaders/spot_map.wgsl`, `dpsm::spot_map`), shared by the pass and the lookups.

use std::mem::size_of;

use glam::Vec3;

use crate::caster::{world_bounds, Caster};
use crate::gpu::{SamplingGroup, UniformArray};
use crate::light::{
    ConfigProblem, LightKind, LightProblem, ShadowError, ShadowLight, ShadowSettings, ShadowStats,
};
use crate::raster::{CasterBinder, DepthPass, DepthStyle};
use crate::slots::{LightId, Slots};

/// How a [`SpotShadowMaps`] is built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotMapConfig {
    /// Side of every light's map, texels.
    pub map_size: u32,
    /// Number of light slots (layers of the map array).
    pub max_lights: u32,
    /// The near plane, metres: finite, above 0 and below every light's range. Casters nearer
    /// the light than `near` along its axis are clipped. In `Depth32Float` reversed Z keeps the
    /// relative depth precision about 2⁻²⁴ at any distance, so a small `near` costs little.
    pub near: f32,
}

impl SpotMapConfig {
    /// The near plane [`SpotMapConfig::new`] gives, metres.
    pub const DEFAULT_NEAR: f32 = 0.05;

    /// `max_lights` maps of `map_size`² texels with the near plane at
    /// [`Self::DEFAULT_NEAR`] (5 cm).
    pub fn new(map_size: u32, max_lights: u32) -> Self {
        Self {
            map_size,
            max_lights,
            near: Self::DEFAULT_NEAR,
        }
    }
}

/// What one [`SpotShadowMaps::update`] does beyond drawing: its timestamps and its counters,
/// as [`crate::CubeUpdateOptions`] does for the cube (the spot maps redraw every light, one
/// way).
#[derive(Clone, Debug, Default)]
pub struct SpotUpdateOptions<'a> {
    /// Times the update where the device has timestamp queries: the beginning index as the
    /// first light's pass starts, the end index as the last one's ends.
    pub timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'a>>,
    /// Counts the update's work where the device has pipeline-statistics queries: each light's
    /// pass takes the next query ([`crate::WorkCounters`]).
    pub counters: Option<&'a crate::WorkCounters>,
}

/// One slot of the spot light buffer, and the per-light uniform of the depth pass; matches
/// `DpsmSpotLight` in `shaders/spot_map.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuSpotLight {
    /// World position, metres.
    pub position: [f32; 3],
    /// Range, metres.
    pub range: f32,
    /// Unit quaternion (x, y, z, w) from light space to world space.
    pub orientation: [f32; 4],
    /// `tan(outer_angle / 2)`.
    pub tan_half: f32,
    /// The near plane, metres.
    pub near: f32,
    /// Map side, texels.
    pub map_size: f32,
    /// 1 for a live light, 0 for a free slot.
    pub enabled: u32,
    /// Depth bias, texel footprints.
    pub depth_bias: f32,
    /// Normal offset, texel footprints.
    pub normal_bias: f32,
    /// PCF radius, texels.
    pub pcf_radius: f32,
    /// PCF taps.
    pub pcf_taps: u32,
    /// Radius of the light's sphere, metres (0: no soft shadows).
    pub light_radius: f32,
    /// 1 for [`crate::ShadowTest::TexelRay`], 0 for the biased test.
    pub texel_ray: u32,
    pub _pad: [u32; 2],
}

/// Whether a caster's bounding sphere (centre `center` in the light's frame, relative to the
/// light, `radius`, metres) may reach the frustum of a perspective spot map: the square
/// pyramid along light-space +Z of half-side `tan_half` at unit distance, between the near
/// plane `near` and the range sphere of radius `range`. The sphere is tested against the four
/// side planes, the near plane and the range sphere; conservative: a sphere that reaches the
/// frustum always passes, and one near an edge of it may pass without reaching it.
/// [`SpotShadowMaps::update`] draws a caster into a light's map only where this holds.
pub(crate) fn sphere_reaches_spot(center: Vec3, radius: f32, tan_half: f32, near: f32, range: f32) -> bool {
    if center.z + radius < near || center.length() - radius >= range {
        return false;
    }
    // The side planes pass through the light; inside is `|x| ≤ t z` (and the same for y), so
    // the outward normal of the +x side is (1, 0, −t) / √(1 + t²).
    let norm = (1.0 + tan_half * tan_half).sqrt();
    let reach = radius * norm;
    center.x.abs() - tan_half * center.z <= reach && center.y.abs() - tan_half * center.z <= reach
}

/// Perspective shadow maps for spot lights: the baseline the paraboloid spots are measured
/// against.
pub struct SpotShadowMaps {
    device: wgpu::Device,
    queue: wgpu::Queue,
    config: SpotMapConfig,
    lights: Slots<ShadowLight>,
    texture: wgpu::Texture,
    /// One single-layer view per slot, the passes' targets.
    layer_views: Vec<wgpu::TextureView>,
    /// All slots' maps, as the lookups sample them.
    array_view: wgpu::TextureView,
    sampling: SamplingGroup,
    pass: DepthPass,
    /// The per-light pass uniforms (the light records).
    views: UniformArray,
}

impl SpotShadowMaps {
    /// The texture format.
    pub const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

    /// The widest cone a perspective map takes, radians across (179°): at π its image plane
    /// runs to infinity, and near it a map spends almost all its texels far off the axis. Use
    /// the paraboloid spot for wider cones.
    pub const MAX_OUTER_ANGLE: f32 = std::f32::consts::PI * (179.0 / 180.0);

    /// Creates `config.max_lights` maps of `config.map_size`² texels.
    ///
    /// # Errors
    /// [`ShadowError::InvalidConfig`] with [`ConfigProblem::SpotMaps`] for a zero map size or
    /// light count, a map larger than `max_texture_dimension_2d`, more layers than
    /// `max_texture_array_layers`, a light buffer over the storage binding limit, or a near
    /// plane that is not a finite number above 0; [`ShadowError::Gpu`] or
    /// [`ShadowError::OutOfMemory`] where wgpu refuses the resources.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        config: SpotMapConfig,
    ) -> Result<Self, ShadowError> {
        let limits = device.limits();
        // At least two layers: wgpu's GL backend picks a texture's GL target from its layer
        // count, and a one-layer texture becomes a plain 2D texture, which the 2D-array view
        // the lookups bind cannot sample.
        let layers = config.max_lights.max(2) as u64;
        let light_bytes = config.max_lights as u64 * size_of::<GpuSpotLight>() as u64;
        if !(config.near.is_finite() && config.near > 0.0)
            || config.map_size == 0
            || config.map_size > limits.max_texture_dimension_2d
            || config.max_lights == 0
            || layers > limits.max_texture_array_layers as u64
            || light_bytes > limits.max_storage_buffer_binding_size
        {
            return Err(ConfigProblem::SpotMaps {
                map_size: config.map_size,
                max_lights: config.max_lights,
                near: config.near,
                max_side: limits.max_texture_dimension_2d,
                max_layers: limits.max_texture_array_layers,
            }
            .into());
        }
        crate::gpu::scoped(device, || {
            let texture = device.create_texture(&wgpu::TextureDescriptor {
                label: Some("dpsm spot shadow maps"),
                size: wgpu::Extent3d {
                    width: config.map_size,
                    height: config.map_size,
                    depth_or_array_layers: layers as u32,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: Self::FORMAT,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                    | wgpu::TextureUsages::TEXTURE_BINDING
                    | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            });
            let layer_views = (0..config.max_lights)
                .map(|layer| {
                    texture.create_view(&wgpu::TextureViewDescriptor {
                        label: Some("dpsm spot map"),
                        dimension: Some(wgpu::TextureViewDimension::D2),
                        base_array_layer: layer,
                        array_layer_count: Some(1),
                        ..Default::default()
                    })
                })
                .collect();
            let array_view = texture.create_view(&wgpu::TextureViewDescriptor {
                label: Some("dpsm spot map array"),
                dimension: Some(wgpu::TextureViewDimension::D2Array),
                ..Default::default()
            });
            // Every slot starts free: a zeroed record is `enabled = 0`.
            let sampling = SamplingGroup::new(
                device,
                queue,
                "dpsm spot sampling",
                wgpu::TextureViewDimension::D2Array,
                &array_view,
                config.max_lights,
                size_of::<GpuSpotLight>() as u64,
                wgpu::CompareFunction::GreaterEqual,
            );
            let pass = DepthPass::new(
                device,
                "dpsm spot pass",
                crate::wgsl::pass("dpsm::pass::spot_map"),
                DepthStyle {
                    format: Self::FORMAT,
                    frag_depth: false,
                    cull: None,
                },
                None,
            );
            let views = UniformArray::new(
                device,
                &pass.uniform_layout,
                size_of::<GpuSpotLight>() as u64,
                config.max_lights as u64,
                "dpsm spot map params",
            );
            Self {
                device: device.clone(),
                queue: queue.clone(),
                config,
                lights: Slots::new(config.max_lights),
                texture,
                layer_views,
                array_view,
                sampling,
                pass,
                views,
            }
        })
        .map_err(ShadowError::from_wgpu)
    }

    /// The configuration.
    pub fn config(&self) -> &SpotMapConfig {
        &self.config
    }

    /// Registers the spot `light` in the first free slot (its `tile_size` is ignored: every
    /// map is [`SpotMapConfig::map_size`]); the handle's [`LightId::index`] is the slot (the
    /// map's layer) the WGSL lookups take. A fresh `SpotShadowMaps` hands out slots 0, 1, 2,
    /// ... in order, as [`crate::ShadowMaps`] does.
    ///
    /// # Errors
    /// [`ShadowError::InvalidLight`] for an unusable light ([`ShadowLight`]'s own checks),
    /// one that is not a spot ([`LightProblem::NotASpot`]), a cone wider than
    /// [`Self::MAX_OUTER_ANGLE`] ([`LightProblem::PerspectiveCone`]) or a range that does not
    /// reach past the near plane ([`LightProblem::InsideNearPlane`]);
    /// [`ShadowError::TooManyLights`] when every slot is taken. Nothing changes on an error.
    pub fn add_light(&mut self, light: ShadowLight) -> Result<LightId, ShadowError> {
        let light = self.validated(light)?;
        let (id, index) = self.lights.insert(light).ok_or(ShadowError::TooManyLights {
            max: self.config.max_lights,
        })?;
        self.write_slot(index);
        Ok(id)
    }

    /// Replaces the parameters of the light `id`.
    ///
    /// # Errors
    /// [`ShadowError::UnknownLight`] for a removed or foreign handle,
    /// [`ShadowError::InvalidLight`] as [`Self::add_light`] (the old light stays).
    pub fn update_light(&mut self, id: LightId, light: ShadowLight) -> Result<(), ShadowError> {
        let index = self.slot(id)?;
        let light = self.validated(light)?;
        self.lights.set(index, light);
        self.write_slot(index);
        Ok(())
    }

    /// Removes the light `id`; the handle names no light afterwards.
    ///
    /// # Errors
    /// [`ShadowError::UnknownLight`] for a removed or foreign handle.
    pub fn remove_light(&mut self, id: LightId) -> Result<(), ShadowError> {
        let index = self.lights.remove(id).ok_or(ShadowError::UnknownLight(id))?;
        self.write_slot(index);
        Ok(())
    }

    /// The light registered under `id`, if it is still there.
    pub fn light(&self, id: LightId) -> Option<&ShadowLight> {
        self.lights.get(id)
    }

    fn validated(&self, light: ShadowLight) -> Result<ShadowLight, ShadowError> {
        let light = light.validated()?;
        let LightKind::Spot { outer_angle } = light.kind else {
            return Err(LightProblem::NotASpot.into());
        };
        if outer_angle > Self::MAX_OUTER_ANGLE {
            return Err(LightProblem::PerspectiveCone(outer_angle).into());
        }
        let near = self.config.near;
        if light.range <= near {
            return Err(LightProblem::InsideNearPlane {
                range: light.range,
                near,
            }
            .into());
        }
        Ok(light)
    }

    fn slot(&self, id: LightId) -> Result<usize, ShadowError> {
        self.lights.index(id).ok_or(ShadowError::UnknownLight(id))
    }

    fn write_slot(&self, index: usize) {
        let record = match self.lights.at(index) {
            Some(l) => self.gpu_light(l, &l.settings),
            None => GpuSpotLight::default(),
        };
        self.queue.write_buffer(
            &self.sampling.lights,
            index as u64 * size_of::<GpuSpotLight>() as u64,
            bytemuck::bytes_of(&record),
        );
    }

    /// `tan(outer_angle / 2)` of a validated spot.
    fn tan_half(l: &ShadowLight) -> f32 {
        l.kind.half_angle().tan()
    }

    fn gpu_light(&self, l: &ShadowLight, s: &ShadowSettings) -> GpuSpotLight {
        GpuSpotLight {
            position: l.frame.position.to_array(),
            range: l.range,
            orientation: l.frame.orientation.to_array(),
            tan_half: Self::tan_half(l),
            near: self.config.near,
            map_size: self.config.map_size as f32,
            enabled: 1,
            depth_bias: s.test.biases().0,
            normal_bias: s.test.biases().1,
            pcf_radius: s.pcf_radius,
            pcf_taps: s.pcf_taps,
            light_radius: s.light_radius,
            texel_ray: s.test.texel_ray(),
            _pad: [0; 2],
        }
    }

    /// The map array texture: layer `slot` is the map of the light in that slot (at least two
    /// layers, however few slots).
    pub fn texture(&self) -> &wgpu::Texture {
        &self.texture
    }

    /// Layout of [`Self::bind_group`]: 0 the map array (`texture_depth_2d_array`), 1 the
    /// comparison sampler (`GreaterEqual`), 2 the light buffer; fragment and compute stages.
    pub fn bind_group_layout(&self) -> &wgpu::BindGroupLayout {
        &self.sampling.layout
    }

    /// The bind group of the sampling resources at bindings 0, 1, 2, for the WGSL of
    /// [`crate::wgsl::Composer::spot_shadows`] with `first_binding` 0.
    pub fn bind_group(&self) -> &wgpu::BindGroup {
        &self.sampling.bind_group
    }

    /// The layout entries of [`Self::bind_group`]'s resources at bindings `first_binding`,
    /// `+ 1`, `+ 2` (the map array, the comparison sampler, the light buffer), for an engine's
    /// own bind group; pair them with [`Self::bind_group_entries`] and
    /// [`crate::wgsl::Composer::spot_shadows`] at the same bindings.
    pub fn layout_entries(
        first_binding: u32,
        visibility: wgpu::ShaderStages,
    ) -> [wgpu::BindGroupLayoutEntry; 3] {
        crate::gpu::sampling_layout_entries(
            wgpu::TextureViewDimension::D2Array,
            size_of::<GpuSpotLight>() as u64,
            first_binding,
            visibility,
        )
    }

    /// The bind group entries at bindings `first_binding`, `+ 1`, `+ 2` (see
    /// [`Self::layout_entries`]), valid for the life of this object.
    pub fn bind_group_entries(&self, first_binding: u32) -> [wgpu::BindGroupEntry<'_>; 3] {
        self.sampling.entries(&self.array_view, first_binding)
    }

    /// Records every light's map: one render pass per light, clearing it to nothing within
    /// range (0) and drawing every caster whose bounds may reach the light's frustum
    /// (its bounding sphere against the frustum's four side planes, its near plane and the
    /// range's sphere; a caster without bounds is always drawn).
    /// `options.timestamp_writes` times the update where the device has timestamp queries
    /// (nothing is written without a light); `options.counters` counts each pass.
    ///
    /// # Errors
    /// [`ShadowError::InvalidCaster`] as [`crate::ShadowMaps::update`]; nothing is recorded
    /// then.
    pub fn update(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        options: SpotUpdateOptions<'_>,
    ) -> Result<ShadowStats, ShadowError> {
        let SpotUpdateOptions {
            timestamp_writes,
            counters,
        } = options;
        self.pass
            .prepare(&self.device, &self.queue, casters)
            .map_err(|(index, problem)| ShadowError::InvalidCaster { index, problem })?;
        let bounds = world_bounds(casters);
        let near = self.config.near;
        let mut params = Vec::new();
        // (target view, caster indices)
        let mut work: Vec<(&wgpu::TextureView, Vec<usize>)> = Vec::new();
        let mut stats = ShadowStats::default();
        for (slot, light) in self.lights.iter().enumerate() {
            let Some(l) = light else { continue };
            let tan_half = Self::tan_half(l);
            let draws: Vec<usize> = (0..casters.len())
                .filter(|&i| match bounds[i] {
                    None => true,
                    Some((c, r)) => {
                        let reach = sphere_reaches_spot(l.frame.to_light(c), r, tan_half, near, l.range);
                        if !reach {
                            stats.culled += 1;
                        }
                        reach
                    }
                })
                .collect();
            work.push((&self.layer_views[slot], draws));
            params.push(self.gpu_light(l, &l.settings));
        }
        self.views.write(&self.queue, &params);
        let last = work.len().saturating_sub(1);
        for (record, (view, draws)) in work.iter().enumerate() {
            let timestamp_writes = timestamp_writes.as_ref().and_then(|t| {
                let begin = t.beginning_of_pass_write_index.filter(|_| record == 0);
                let end = t.end_of_pass_write_index.filter(|_| record == last);
                (begin.is_some() || end.is_some()).then_some(wgpu::RenderPassTimestampWrites {
                    query_set: t.query_set,
                    beginning_of_pass_write_index: begin,
                    end_of_pass_write_index: end,
                })
            });
            let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("dpsm spot pass"),
                color_attachments: &[],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(0.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            let mut pass = crate::counters::render(pass, counters);
            stats.hemispheres += 1;
            pass.set_bind_group(0, &self.views.bind_group, &[self.views.offset(record)]);
            let mut binder = CasterBinder::default();
            for &i in draws {
                stats.triangles += self.pass.draw(&mut pass, &mut binder, i, &casters[i]);
                stats.draws += 1;
            }
        }
        Ok(stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether light-space `p` lies in the frustum: in front, inside the square pyramid of
    /// half-side `t`, past `near` and within `range`.
    fn in_frustum(p: Vec3, t: f32, near: f32, range: f32) -> bool {
        p.z >= near && p.x.abs() <= t * p.z && p.y.abs() <= t * p.z && p.length() <= range
    }

    #[test]
    fn a_sphere_that_reaches_the_frustum_is_never_culled() {
        // Deterministic spheres all around the light, each probed by points on a lattice
        // through it: wherever a probe lies in the frustum, the test must keep the sphere.
        let mut seed = 0x2545_f491_u32;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed as f32 / u32::MAX as f32
        };
        let (mut kept, mut culled) = (0, 0);
        for _ in 0..3000 {
            let c = Vec3::new(next(), next(), next()) * 10.0 - 5.0;
            let r = 0.05 + 1.5 * next();
            let t = [0.27, 1.0, 3.7][(next() * 2.999) as usize];
            let near = if next() < 0.5 { 0.05 } else { 0.4 };
            let range = 2.0 + 4.0 * next();
            let reaches = sphere_reaches_spot(c, r, t, near, range);
            let steps = 6;
            let touched = (0..=steps).any(|i| {
                (0..=steps).any(|j| {
                    (0..=steps).any(|k| {
                        let o = Vec3::new(i as f32, j as f32, k as f32) / steps as f32 * 2.0 - 1.0;
                        o.length() <= 1.0 && in_frustum(c + o * r, t, near, range)
                    })
                })
            });
            assert!(
                reaches || !touched,
                "sphere {c} r {r} reaches the frustum (t {t}, near {near}, range {range}) but was culled"
            );
            if reaches {
                kept += 1;
            } else {
                culled += 1;
            }
        }
        assert!(culled > 1000 && kept > 300, "kept {kept}, culled {culled}");
    }

    #[test]
    fn spheres_behind_beside_or_past_the_frustum_are_culled() {
        let t = 1.0; // a 90° cone
                     // Behind the light, beyond the near plane's reach.
        assert!(!sphere_reaches_spot(
            Vec3::new(0.0, 0.0, -1.0),
            0.5,
            t,
            0.05,
            10.0
        ));
        // Straddling the light: reaches past the near plane.
        assert!(sphere_reaches_spot(Vec3::new(0.0, 0.0, -0.2), 0.5, t, 0.05, 10.0));
        // Beside the pyramid: 3 m out along +z, centre 4.5 m off axis, radius 1 (the side
        // plane lies (4.5 − 3) / √2 ≈ 1.06 m away).
        assert!(!sphere_reaches_spot(Vec3::new(4.5, 0.0, 3.0), 1.0, t, 0.05, 10.0));
        assert!(sphere_reaches_spot(Vec3::new(4.5, 0.0, 3.0), 1.1, t, 0.05, 10.0));
        // Past the range.
        assert!(!sphere_reaches_spot(
            Vec3::new(0.0, 0.0, 12.0),
            1.5,
            t,
            0.05,
            10.0
        ));
        assert!(sphere_reaches_spot(Vec3::new(0.0, 0.0, 11.0), 1.5, t, 0.05, 10.0));
    }
}
