//! The cubemap shadow baselines: six 90° faces per point light in one `Depth32Float` cube
//! array, sampled with the same bias and PCF policy as the paraboloid tiles
//! ([`ShadowSettings`]). [`CubeDepth::Radial`] stores the same radial distance / range as the
//! tiles, so the two differ only in parameterization (the accuracy reference);
//! [`CubeDepth::Perspective`] is the cube engines ship, hardware perspective depth with no
//! fragment shader.
//!
//! Faces are in world axes (the cube has no seam to turn away), layer order +X, −X, +Y, −Y,
//! +Z, −Z as cube-map sampling expects. [`CubeShadowMaps::update`] records six render passes
//! per light, one per face layer, or one pass per light through wgpu multiview where the
//! device has it ([`CubePasses`]).

use std::mem::size_of;

use glam::{Vec2, Vec3};

use crate::caster::{world_bounds, Caster};
use crate::gpu::{SamplingGroup, UniformArray};
use crate::light::{ConfigProblem, LightProblem, ShadowError, ShadowLight, ShadowSettings, ShadowStats};
use crate::raster::{CasterBinder, DepthPass, DepthStyle};
use crate::slots::{LightId, Slots};

/// How [`CubeShadowMaps::update`] fills the six faces.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CubePasses {
    /// Six render passes per light, one per face.
    #[default]
    SixPasses,
    /// One render pass per light drawing all six faces through wgpu multiview
    /// ([`wgpu::Features::MULTIVIEW`], six views). On lavapipe (Mesa 22.3.6) primitives that
    /// the clipper splits at a face edge land in view 0: with big casters whole faces come out
    /// empty or doubled. It matches [`CubePasses::SixPasses`] texel for texel only for casters
    /// inside single faces there, so the accuracy harness uses six passes and timings of this
    /// mode on lavapipe measure different work.
    Multiview,
}

/// The six face axes in cube-map layer order: +X, −X, +Y, −Y, +Z, −Z.
pub const FACE_AXES: [Vec3; 6] = [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z];

/// What one [`CubeShadowMaps::update`] does: the face passes and the timestamps, as
/// [`crate::UpdateOptions`] does for the paraboloid maps (the cube redraws every light, one
/// way).
#[derive(Clone, Debug, Default)]
pub struct CubeUpdateOptions<'a> {
    /// Six passes per light, or one multiview pass.
    pub passes: CubePasses,
    /// Times the update where the device has timestamp queries.
    pub timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'a>>,
    /// Counts the update's work where the device has pipeline-statistics queries: each face
    /// pass (or multiview pass) takes the next query ([`crate::WorkCounters`]).
    pub counters: Option<&'a crate::WorkCounters>,
}

/// What the faces of a [`CubeShadowMaps`] store, and so how they are drawn and compared.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum CubeDepth {
    /// The radial distance over the light's range, written by the fragment shader
    /// (`frag_depth`, which turns early depth testing off, as in the paraboloid pass), cleared
    /// to 1 and compared `LessEqual`. The same quantity as the paraboloid tiles, so the two
    /// differ only in parameterization: the accuracy reference.
    #[default]
    Radial,
    /// The cube engines ship: plain hardware perspective depth with no fragment stage, so
    /// early depth testing stays on. Reversed Z with the far plane at infinity: a face stores
    /// `near / z`, `z` the distance along the face's axis, cleared to 0 and compared
    /// `GreaterEqual`. The lookups turn the receiver's biased radial distance into the same
    /// `near / z` along each tap's direction, so bias and PCF work as in the radial cube.
    /// In `Depth32Float` reversed Z keeps the relative depth precision about 2⁻²⁴ at any
    /// distance, so a small `near` costs little; casters nearer the light than `near` along a
    /// face's axis are clipped.
    Perspective {
        /// The near plane, metres: finite, above 0 and below every light's range.
        near: f32,
    },
}

impl CubeDepth {
    /// The near plane written into the GPU records: 0 for the radial cube.
    fn near(self) -> f32 {
        match self {
            CubeDepth::Radial => 0.0,
            CubeDepth::Perspective { near } => near,
        }
    }

    /// The value the faces are cleared to: nothing within range.
    fn clear(self) -> f32 {
        match self {
            CubeDepth::Radial => 1.0,
            CubeDepth::Perspective { .. } => 0.0,
        }
    }
}

/// Whether a caster's bounding sphere (centre `center` relative to the light, `radius`, in
/// metres) may reach the pyramid of face `face` (0..6, [`FACE_AXES`] order) at or beyond
/// `near` along the face's axis: the sphere against the pyramid's four side planes and the
/// near plane. Conservative: a sphere that reaches the pyramid always passes, and one near an
/// edge of the pyramid may pass without reaching it. [`CubeShadowMaps::update`] draws a caster
/// into a face only where this holds.
pub fn sphere_reaches_face(center: Vec3, radius: f32, face: usize, near: f32) -> bool {
    let axis = FACE_AXES[face % 6];
    let along = center.dot(axis);
    if along + radius < near {
        return false;
    }
    // The side planes pass through the light at 45° between the face's axis and each of the
    // other two axes' two directions; inside is `along ≥ |center · side|`.
    let sides = [0usize, 1, 2]
        .into_iter()
        .filter(|&k| axis[k] == 0.0)
        .flat_map(|k| [Vec3::AXES[k], -Vec3::AXES[k]]);
    for side in sides {
        if (along - center.dot(side)) * std::f32::consts::FRAC_1_SQRT_2 < -radius {
            return false;
        }
    }
    true
}

/// The world direction (unit) through the centre of texel `(x, y)` of face `face` (0..6) of an
/// `n`-texel cube face: the inverse of cube-map face selection (the Vulkan/D3D table), as the
/// pass in `shaders/pass/cube.wgsl` renders it. Texel (0, 0) is the top-left.
pub fn cube_texel_direction(face: usize, x: u32, y: u32, n: u32) -> Vec3 {
    let n = n.max(1) as f32;
    let sc = 2.0 * (x as f32 + 0.5) / n - 1.0;
    let tc = 2.0 * (y as f32 + 0.5) / n - 1.0;
    cube_face_direction(face, Vec2::new(sc, tc))
}

/// Solid angle per unit of face-coordinate area at `st` (face coordinates as
/// [`cube_face_direction`] takes them), steradians: `1 / (1 + s² + t²)^{3/2}`, 1 at a face
/// centre and `1/(3√3)` at a corner.
pub fn cube_solid_angle_density(st: Vec2) -> f32 {
    let r2 = 1.0 + st.dot(st);
    1.0 / (r2 * r2.sqrt())
}

/// The unit world direction at face coordinates `(sc, tc)` (each in [−1, 1], tc down) of
/// face `face`.
pub fn cube_face_direction(face: usize, st: Vec2) -> Vec3 {
    let (sc, tc) = (st.x, st.y);
    let d = match face {
        0 => Vec3::new(1.0, -tc, -sc),
        1 => Vec3::new(-1.0, -tc, sc),
        2 => Vec3::new(sc, 1.0, tc),
        3 => Vec3::new(sc, -1.0, -tc),
        4 => Vec3::new(sc, -tc, 1.0),
        _ => Vec3::new(-sc, -tc, -1.0),
    };
    d.normalize()
}

/// How a [`CubeShadowMaps`] is built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CubeConfig {
    /// Side of every face, texels.
    pub face_size: u32,
    /// Number of light slots (cubes in the array).
    pub max_lights: u32,
    /// What the faces store: the radial reference or the engines' perspective depth.
    pub depth: CubeDepth,
}

impl CubeConfig {
    /// `max_lights` radial cubes ([`CubeDepth::Radial`]) of `face_size`² faces.
    pub fn new(face_size: u32, max_lights: u32) -> Self {
        Self {
            face_size,
            max_lights,
            depth: CubeDepth::Radial,
        }
    }
}

/// One slot of the cube light buffer; matches `DpsmCubeLight` in `shaders/cube_shadow.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuCubeLight {
    /// World position, metres.
    pub position: [f32; 3],
    /// Range, metres.
    pub range: f32,
    /// Depth bias, texel footprints.
    pub depth_bias: f32,
    /// Normal offset, texel footprints.
    pub normal_bias: f32,
    /// PCF radius, texels.
    pub pcf_radius: f32,
    /// PCF taps.
    pub pcf_taps: u32,
    /// Face side, texels.
    pub face_size: f32,
    /// 1 for a live light, 0 for a free slot.
    pub enabled: u32,
    /// Radius of the light's sphere, metres (0: a point light).
    pub light_radius: f32,
    /// The perspective cube's near plane, metres; 0 for the radial cube.
    pub near: f32,
    /// 1 for [`crate::ShadowTest::TexelRay`], 0 for the biased test.
    pub texel_ray: u32,
    pub _pad: [u32; 3],
}

/// Per (light, face) uniform of the cube pass; matches `DpsmCubeFace`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuCubeFace {
    /// World position of the light.
    pub light_position: [f32; 3],
    /// Range, metres.
    pub range: f32,
    /// Face 0..6.
    pub face: u32,
    /// The perspective cube's near plane, metres; 0 for the radial cube.
    pub near: f32,
    /// Padding to 32 bytes.
    pub _pad: [u32; 2],
}

/// Cubemap shadow maps for point lights: the baseline the paraboloids are measured against.
pub struct CubeShadowMaps {
    device: wgpu::Device,
    queue: wgpu::Queue,
    config: CubeConfig,
    lights: Slots<ShadowLight>,
    texture: wgpu::Texture,
    layer_views: Vec<wgpu::TextureView>,
    cube_views: Vec<wgpu::TextureView>,
    /// All lights' cubes, as the lookups sample them.
    cube_array_view: wgpu::TextureView,
    sampling: SamplingGroup,
    six: CubePass,
    multiview: Option<CubePass>,
}

/// One way of filling the faces: its depth pass and its per-face (or per-light) uniforms.
struct CubePass {
    pass: DepthPass,
    faces: UniformArray,
}

impl CubePass {
    fn new(device: &wgpu::Device, multiview: bool, records: u64, depth: CubeDepth) -> Self {
        let (label, mask) = if multiview {
            ("dpsm cube multiview pass", std::num::NonZeroU32::new(0b11_1111))
        } else {
            ("dpsm cube pass", None)
        };
        let pass = DepthPass::new(
            device,
            label,
            crate::wgsl::pass(if multiview {
                "dpsm::pass::cube_multiview"
            } else {
                "dpsm::pass::cube_face"
            }),
            DepthStyle {
                format: CubeShadowMaps::FORMAT,
                frag_depth: depth == CubeDepth::Radial,
                cull: None,
            },
            mask,
        );
        let faces = UniformArray::new(
            device,
            &pass.uniform_layout,
            size_of::<GpuCubeFace>() as u64,
            records,
            "dpsm cube face params",
        );
        Self { pass, faces }
    }
}

impl CubeShadowMaps {
    /// The texture format.
    pub const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

    /// Creates `config.max_lights` cubes of `config.face_size`² faces.
    ///
    /// # Errors
    /// [`ShadowError::InvalidConfig`] for a zero face size or light count, a face larger than
    /// `max_texture_dimension_2d`, more layers than `max_texture_array_layers`, a light
    /// buffer over the storage binding limit, or a perspective near plane that is not a finite
    /// number above 0.
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue, config: CubeConfig) -> Result<Self, ShadowError> {
        let limits = device.limits();
        // At least two cubes' worth of layers: wgpu's GL backend picks a texture's GL target
        // from its layer count, and six square layers become a plain cube map, which the
        // cube-array view the lookups bind cannot sample (they read as all shadowed).
        let layers = 6u64 * config.max_lights.max(2) as u64;
        let light_bytes = config.max_lights as u64 * size_of::<GpuCubeLight>() as u64;
        let near = config.depth.near();
        if !(near.is_finite() && (near > 0.0 || config.depth == CubeDepth::Radial)) {
            return Err(ConfigProblem::CubeNear(near).into());
        }
        if config.face_size == 0
            || config.face_size > limits.max_texture_dimension_2d
            || config.max_lights == 0
            || layers > limits.max_texture_array_layers as u64
            || light_bytes > limits.max_storage_buffer_binding_size
        {
            return Err(ConfigProblem::CubeFaces {
                face_size: config.face_size,
                max_lights: config.max_lights,
                max_side: limits.max_texture_dimension_2d,
                max_layers: limits.max_texture_array_layers,
            }
            .into());
        }
        crate::gpu::scoped(device, || {
            let texture = device.create_texture(&wgpu::TextureDescriptor {
                label: Some("dpsm cube shadow maps"),
                size: wgpu::Extent3d {
                    width: config.face_size,
                    height: config.face_size,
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
            let layer_views = (0..layers as u32)
                .map(|layer| {
                    texture.create_view(&wgpu::TextureViewDescriptor {
                        label: Some("dpsm cube face"),
                        dimension: Some(wgpu::TextureViewDimension::D2),
                        base_array_layer: layer,
                        array_layer_count: Some(1),
                        ..Default::default()
                    })
                })
                .collect();
            // One six-layer view per light, the multiview pass's target.
            let cube_views = (0..config.max_lights)
                .map(|slot| {
                    texture.create_view(&wgpu::TextureViewDescriptor {
                        label: Some("dpsm cube faces"),
                        dimension: Some(wgpu::TextureViewDimension::D2Array),
                        base_array_layer: 6 * slot,
                        array_layer_count: Some(6),
                        ..Default::default()
                    })
                })
                .collect();
            let cube_array_view = texture.create_view(&wgpu::TextureViewDescriptor {
                label: Some("dpsm cube array"),
                dimension: Some(wgpu::TextureViewDimension::CubeArray),
                ..Default::default()
            });
            // Every slot starts free: a zeroed record is `enabled = 0`.
            let sampling = SamplingGroup::new(
                device,
                queue,
                "dpsm cube sampling",
                wgpu::TextureViewDimension::CubeArray,
                &cube_array_view,
                config.max_lights,
                size_of::<GpuCubeLight>() as u64,
                match config.depth {
                    CubeDepth::Radial => wgpu::CompareFunction::LessEqual,
                    CubeDepth::Perspective { .. } => wgpu::CompareFunction::GreaterEqual,
                },
            );
            let six = CubePass::new(device, false, layers, config.depth);
            let multiview = Self::multiview_supported(device)
                .then(|| CubePass::new(device, true, config.max_lights as u64, config.depth));
            Ok(Self {
                device: device.clone(),
                queue: queue.clone(),
                config,
                lights: Slots::new(config.max_lights),
                texture,
                layer_views,
                cube_views,
                cube_array_view,
                sampling,
                six,
                multiview,
            })
        })
        .map_err(ShadowError::from_wgpu)?
    }

    /// Whether `device` can fill a cube in one multiview pass (the `MULTIVIEW` feature and at
    /// least six views).
    pub fn multiview_supported(device: &wgpu::Device) -> bool {
        device.features().contains(wgpu::Features::MULTIVIEW) && device.limits().max_multiview_view_count >= 6
    }

    /// The configuration.
    pub fn config(&self) -> &CubeConfig {
        &self.config
    }

    /// Registers `light` in the first free cube slot (its `tile_size` is ignored: every face
    /// is [`CubeConfig::face_size`]); the handle's [`LightId::index`] is the slot the WGSL
    /// lookups take. A fresh `CubeShadowMaps` hands out slots 0, 1, 2, ... in order, as
    /// [`crate::ShadowMaps`] does, so lights added to both in the same order share
    /// their indices.
    ///
    /// # Errors
    /// [`ShadowError::InvalidLight`] for an unusable light (or, in a perspective cube, one
    /// whose range does not reach past the near plane), [`ShadowError::TooManyLights`] when
    /// every slot is taken.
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
    /// [`ShadowError::InvalidLight`] for an unusable light (the old one stays).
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

    fn validated(&self, light: ShadowLight) -> Result<ShadowLight, ShadowError> {
        let light = light.validated()?;
        let near = self.config.depth.near();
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
            Some(l) => Self::gpu_light(l, &l.settings, self.config.face_size, self.config.depth),
            None => GpuCubeLight::default(),
        };
        self.queue.write_buffer(
            &self.sampling.lights,
            index as u64 * size_of::<GpuCubeLight>() as u64,
            bytemuck::bytes_of(&record),
        );
    }

    fn gpu_light(l: &ShadowLight, s: &ShadowSettings, face_size: u32, depth: CubeDepth) -> GpuCubeLight {
        GpuCubeLight {
            position: l.frame.position.to_array(),
            range: l.range,
            depth_bias: s.test.biases().0,
            normal_bias: s.test.biases().1,
            pcf_radius: s.pcf_radius,
            pcf_taps: s.pcf_taps,
            face_size: face_size as f32,
            enabled: 1,
            light_radius: s.light_radius,
            near: depth.near(),
            texel_ray: s.test.texel_ray(),
            _pad: [0; 3],
        }
    }

    /// The cube array texture: layer `6 · slot + face`.
    pub fn texture(&self) -> &wgpu::Texture {
        &self.texture
    }

    /// Layout of [`Self::bind_group`]: 0 the cube array (`texture_depth_cube_array`), 1 the
    /// comparison sampler, 2 the light buffer; fragment and compute stages.
    pub fn bind_group_layout(&self) -> &wgpu::BindGroupLayout {
        &self.sampling.layout
    }

    /// The bind group of the sampling resources at bindings 0, 1, 2, for the WGSL of
    /// [`crate::wgsl::Composer::cube_shadows`] with `first_binding` 0.
    pub fn bind_group(&self) -> &wgpu::BindGroup {
        &self.sampling.bind_group
    }

    /// The light registered under `id`, if it is still there.
    pub fn light(&self, id: LightId) -> Option<&ShadowLight> {
        self.lights.get(id)
    }

    /// The layout entries of [`Self::bind_group`]'s resources at bindings `first_binding`,
    /// `+ 1`, `+ 2` (the cube array, the comparison sampler, the light buffer), for an engine's
    /// own bind group; pair them with [`Self::bind_group_entries`] and
    /// [`crate::wgsl::Composer::cube_shadows`] at the same bindings.
    pub fn layout_entries(
        first_binding: u32,
        visibility: wgpu::ShaderStages,
    ) -> [wgpu::BindGroupLayoutEntry; 3] {
        crate::gpu::sampling_layout_entries(
            wgpu::TextureViewDimension::CubeArray,
            size_of::<GpuCubeLight>() as u64,
            first_binding,
            visibility,
        )
    }

    /// The bind group entries at bindings `first_binding`, `+ 1`, `+ 2` (see
    /// [`Self::layout_entries`]), valid for the life of this object.
    pub fn bind_group_entries(&self, first_binding: u32) -> [wgpu::BindGroupEntry<'_>; 3] {
        self.sampling.entries(&self.cube_array_view, first_binding)
    }

    /// Records the faces of every light: six passes per light (one per face layer) or one
    /// multiview pass per light (`options.passes`), each clearing to nothing within range and
    /// drawing every caster whose bounds reach into the light's range (and, one face at a time,
    /// the face's pyramid: [`sphere_reaches_face`]). `options.timestamp_writes` times the
    /// update where the device has timestamp queries: the beginning index as the first pass
    /// starts, the end index as the last pass ends (nothing is written without a light).
    ///
    /// # Errors
    /// [`ShadowError::InvalidCaster`] as [`crate::ShadowMaps::update`];
    /// [`ShadowError::MissingFeature`] for [`CubePasses::Multiview`] on a device without it.
    pub fn update(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        casters: &[Caster],
        options: CubeUpdateOptions<'_>,
    ) -> Result<ShadowStats, ShadowError> {
        let CubeUpdateOptions {
            passes,
            timestamp_writes,
            counters,
        } = options;
        let multiview = passes == CubePasses::Multiview;
        let prepared = match (multiview, self.multiview.as_mut()) {
            (true, None) => return Err(ShadowError::MissingFeature(wgpu::Features::MULTIVIEW)),
            (true, Some(m)) => m,
            (false, _) => &mut self.six,
        };
        prepared
            .pass
            .prepare(&self.device, &self.queue, casters)
            .map_err(|(index, problem)| ShadowError::InvalidCaster { index, problem })?;
        let bounds = world_bounds(casters);
        let near = self.config.depth.near();
        let mut params = Vec::new();
        // (target view, caster indices)
        let mut work: Vec<(&wgpu::TextureView, Vec<usize>)> = Vec::new();
        let mut stats = ShadowStats::default();
        for (slot, light) in self.lights.iter().enumerate() {
            let Some(l) = light else { continue };
            let faces: &[usize] = if multiview { &[0] } else { &[0, 1, 2, 3, 4, 5] };
            for &f in faces {
                let draws: Vec<usize> = (0..casters.len())
                    .filter(|&i| match bounds[i] {
                        None => true,
                        Some((c, r)) => {
                            let local = c - l.frame.position;
                            // In range, and (one face at a time) reaching the face's pyramid.
                            let reach = local.length() - r < l.range
                                && (multiview || sphere_reaches_face(local, r, f, near));
                            if !reach {
                                stats.culled += 1;
                            }
                            reach
                        }
                    })
                    .collect();
                let view = if multiview {
                    &self.cube_views[slot]
                } else {
                    &self.layer_views[6 * slot + f]
                };
                work.push((view, draws));
                params.push(GpuCubeFace {
                    light_position: l.frame.position.to_array(),
                    range: l.range,
                    face: f as u32,
                    near,
                    _pad: [0; 2],
                });
            }
        }
        // Checked above: the multiview pass exists when it is asked for.
        let cube_pass = if multiview {
            self.multiview.as_ref().unwrap_or(&self.six)
        } else {
            &self.six
        };
        cube_pass.faces.write(&self.queue, &params);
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
                label: Some("dpsm cube pass"),
                color_attachments: &[],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(self.config.depth.clear()),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes,
                occlusion_query_set: None,
                multiview_mask: if multiview {
                    std::num::NonZeroU32::new(0b11_1111)
                } else {
                    None
                },
            });
            let mut pass = crate::counters::render(pass, counters);
            stats.hemispheres += if multiview { 6 } else { 1 };
            pass.set_bind_group(0, &cube_pass.faces.bind_group, &[cube_pass.faces.offset(record)]);
            let mut binder = CasterBinder::default();
            for &i in draws {
                stats.triangles += cube_pass.pass.draw(&mut pass, &mut binder, i, &casters[i]);
                stats.draws += 1;
            }
        }
        Ok(stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether `p` (relative to the light) lies in face `face`'s pyramid at or past `near`.
    fn in_pyramid(p: Vec3, face: usize, near: f32) -> bool {
        let axis = FACE_AXES[face];
        let along = p.dot(axis);
        along >= near && (p - along * axis).abs().max_element() <= along
    }

    #[test]
    fn a_sphere_that_reaches_a_face_is_never_culled() {
        // Deterministic spheres all around the light, each probed by points on a lattice through
        // it: wherever a probe lies inside a face's pyramid, the test must keep the sphere.
        let mut seed = 0x2545_f491_u32;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed as f32 / u32::MAX as f32
        };
        let (mut kept, mut culled) = (0, 0);
        for _ in 0..2000 {
            let c = Vec3::new(next(), next(), next()) * 8.0 - 4.0;
            let r = 0.05 + 1.5 * next();
            let near = if next() < 0.5 { 0.0 } else { 0.2 };
            for face in 0..6 {
                let reaches = sphere_reaches_face(c, r, face, near);
                let steps = 6;
                let touched = (0..=steps).any(|i| {
                    (0..=steps).any(|j| {
                        (0..=steps).any(|k| {
                            let o = Vec3::new(i as f32, j as f32, k as f32) / steps as f32 * 2.0 - 1.0;
                            o.length() <= 1.0 && in_pyramid(c + o * r, face, near)
                        })
                    })
                });
                assert!(
                    reaches || !touched,
                    "sphere {c} r {r} reaches face {face} but was culled"
                );
                if reaches {
                    kept += 1;
                } else {
                    culled += 1;
                }
            }
        }
        // It culls: about half the (sphere, face) pairs lie wholly outside.
        assert!(culled > 4000, "kept {kept}, culled {culled}");
    }

    #[test]
    fn a_sphere_behind_a_face_or_past_its_sides_is_culled() {
        // On −X, 3 m out, 0.5 m across: only face 1 (−X).
        let c = Vec3::new(-3.0, 0.2, -0.1);
        let reached: Vec<usize> = (0..6).filter(|&f| sphere_reaches_face(c, 0.5, f, 0.0)).collect();
        assert_eq!(reached, vec![1]);
        // Past the near plane's side of the light only.
        assert!(!sphere_reaches_face(Vec3::new(0.0, 0.0, 0.1), 0.05, 4, 0.2));
        assert!(sphere_reaches_face(Vec3::new(0.0, 0.0, 0.1), 0.15, 4, 0.2));
        // A sphere around the light reaches every face.
        assert!((0..6).all(|f| sphere_reaches_face(Vec3::ZERO, 0.5, f, 0.1)));
    }
}
