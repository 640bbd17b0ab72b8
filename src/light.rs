//! What an engine says about its lights and its atlas, and what it gets back: a light
//! ([`ShadowLight`], with its lookup [`ShadowSettings`]), the atlas's configuration
//! ([`ShadowConfig`], [`AtlasDepth`]), what one update drew ([`ShadowStats`]), and every way
//! the shadow system refuses an input ([`ShadowError`], with the typed causes a caller can match
//! on: [`LightProblem`], [`ConfigProblem`]; a caster's are [`crate::CasterProblem`], beside the
//! checks that raise them). Shared by the paraboloid maps and the cube baselines.

use glam::{Quat, Vec3};

use crate::atlas::{AtlasError, FullAtlasPolicy};
use crate::caster::CasterProblem;
use crate::exact::mode::{Coverage, ExactOptions};
use crate::projection::LightFrame;
use crate::slots::LightId;

/// Why a [`ShadowLight`] cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LightProblem {
    /// The tile side is not a power of two of at least `min` texels.
    #[error("tile size {tile} must be a power of two of at least {min} texels")]
    TileSize {
        /// The side asked for.
        tile: u32,
        /// The smallest usable side.
        min: u32,
    },
    /// The position has a NaN or infinite component.
    #[error("position {0:?} is not finite")]
    Position(Vec3),
    /// The range is not a finite number above zero.
    #[error("range {0} must be a finite number of metres above zero")]
    Range(f32),
    /// The orientation quaternion is zero, NaN or infinite.
    #[error("orientation {0:?} is not a usable quaternion")]
    Orientation(Quat),
    /// A bias, the PCF radius or the light radius is NaN or infinite, or the light radius is
    /// negative.
    #[error("settings {0:?} must be finite (and light_radius at least 0)")]
    Settings(ShadowSettings),
    /// The PCF tap count is 0 or above 64.
    #[error("pcf_taps {0} must be between 1 and 64")]
    PcfTaps(u32),
    /// A spot light's direction is zero, NaN or infinite.
    #[error("spot direction {0:?} must be finite and not zero")]
    SpotDirection(Vec3),
    /// A spot light's cone angle is not in (0, π] radians (above 0°, at most 180°).
    #[error("spot outer_angle {0} rad must be above 0 and at most π (180°)")]
    SpotAngle(f32),
    /// The range ends at or inside a perspective cube's near plane
    /// ([`crate::CubeDepth::Perspective`]).
    #[error("range {range} must reach past the cube's near plane at {near} m")]
    InsideNearPlane {
        /// The light's range, metres.
        range: f32,
        /// The cube's near plane, metres.
        near: f32,
    },
    /// A perspective spot map ([`crate::SpotShadowMaps`]) was given a light that is not a
    /// [`LightKind::Spot`].
    #[error("a perspective spot map takes spot lights only")]
    NotASpot,
    /// A spot's cone is too wide for a perspective map ([`crate::SpotShadowMaps::MAX_OUTER_ANGLE`]):
    /// its image plane runs to infinity at π.
    #[error("a perspective map cannot hold a cone of {0} rad, π or nearly (at most 179°); use the paraboloid spot")]
    PerspectiveCone(f32),
}

/// Why a [`ShadowConfig`] or [`crate::CubeConfig`] cannot be used on
/// this device.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigProblem {
    /// The guard band is negative, NaN or infinite.
    #[error("guard {0} must be a finite number ≥ 0")]
    Guard(f32),
    /// The downgrade policy would go below the smallest usable tile.
    #[error("FullAtlasPolicy::Downgrade min_tile {min_tile} is below the smallest usable tile, {min}")]
    DowngradeMinTile {
        /// The policy's smallest tile.
        min_tile: u32,
        /// The smallest usable tile.
        min: u32,
    },
    /// The per-hemisphere pass uniforms of `max_lights` lights do not fit one buffer.
    #[error(
        "max_lights {max_lights} needs {bytes} bytes of pass uniforms, over the device's max_buffer_size"
    )]
    PassUniforms {
        /// The configured light count.
        max_lights: u32,
        /// The bytes they would need.
        bytes: u64,
    },
    /// No lights, or more light records than one storage binding holds.
    #[error("max_lights {max_lights} must be at least 1 and fit the device's storage binding limit ({limit} bytes)")]
    LightBuffer {
        /// The configured light count.
        max_lights: u32,
        /// The device's `max_storage_buffer_binding_size`.
        limit: u64,
    },
    /// Cube faces of this size, or this many cubes, exceed the device.
    #[error(
        "cube faces of {face_size} texels for {max_lights} lights: faces must be 1..={max_side} texels, \
         6 x lights at most {max_layers} layers, and the light records must fit one storage binding"
    )]
    CubeFaces {
        /// The configured face side.
        face_size: u32,
        /// The configured light count.
        max_lights: u32,
        /// The device's `max_texture_dimension_2d`.
        max_side: u32,
        /// The device's `max_texture_array_layers`.
        max_layers: u32,
    },
    /// A perspective cube's near plane is not a finite number of metres above 0.
    #[error("cube near plane {0} must be a finite number of metres above 0")]
    CubeNear(f32),
    /// Spot maps ([`crate::SpotMapConfig`]) of this size or count exceed the device, or their
    /// near plane is not a finite number of metres above 0.
    #[error(
        "spot maps of {map_size} texels for {max_lights} lights with near plane {near} m: maps must be \
         1..={max_side} texels, lights 1..={max_layers} layers, the light records must fit one storage \
         binding and the near plane must be a finite number of metres above 0"
    )]
    SpotMaps {
        /// The configured map side.
        map_size: u32,
        /// The configured light count.
        max_lights: u32,
        /// The configured near plane, metres.
        near: f32,
        /// The device's `max_texture_dimension_2d`.
        max_side: u32,
        /// The device's `max_texture_array_layers`.
        max_layers: u32,
    },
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
    /// ([`crate::exact_supported`]).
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
    /// The device cannot take this update path ([`crate::ShadowMaps::supports`]): its
    /// pipelines could not be made (most often no storage buffers in vertex shaders, as on
    /// WebGL2). wgpu's message.
    #[error("this device cannot take the {path:?} update path: {reason}")]
    PathUnsupported {
        /// The path asked for.
        path: crate::UpdatePath,
        /// wgpu's message.
        reason: String,
    },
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

/// How a lookup decides that a receiver lies behind what a texel of the map stores.
///
/// Every texel of an exact atlas holds the distance to the first hit along its own centre ray
/// (and a cube face's texel the depth along its centre ray). [`ShadowTest::TexelRay`] uses
/// that: it needs no tuning. [`ShadowTest::Biased`] is 0.1's test, whose two constants hid the
/// raster pass's errors; engines that want them can keep them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ShadowTest {
    /// Each texel a tap reads is tested along its own centre ray, against the receiver's
    /// tangent plane (its position and the normal the lookup is given): the receiver is
    /// shadowed at that texel when the stored hit lies more than a small epsilon in front of
    /// the plane, towards the light, and more than a tolerance before the plane along the ray
    /// (one texel footprint, plus a quarter of the ray's offset on the plane from the receiver,
    /// which a wide soft filter's far taps over a curved receiver need), and always when it
    /// lies less than half the way to the receiver (at grazing angles). The epsilon is
    /// derived from the depth format's precision, the receiver position's error and the
    /// normal's error over the offset between the receiver and where the texel's ray meets
    /// its plane; the footprint is what the map cannot resolve (geometry beside the receiver
    /// at a crease). See `docs/design.md`, "The texel-ray test". A planar
    /// receiver never shadows itself and a caster is never moved off its contact; an occluder
    /// less than a footprint in front of the receiver casts nothing. Give the lookups the
    /// receiver's **geometric** normal (the triangle's, e.g. `cross(dpdx(p), dpdy(p))`): an
    /// interpolated shading normal tilts the plane.
    TexelRay,
    /// 0.1's test: the receiver moves `normal_bias` texel footprints along its normal (turned
    /// to face the light) and is compared at `depth_bias` footprints nearer than its distance
    /// (a footprint is a texel's angular size times the receiver's distance).
    Biased {
        /// Depth bias, in texel footprints at the receiver.
        depth_bias: f32,
        /// Normal offset, in texel footprints at the receiver.
        normal_bias: f32,
    },
}

impl ShadowTest {
    /// 0.1's default biases: one footprint of normal offset and one of depth bias.
    pub const BIASED: ShadowTest = ShadowTest::Biased {
        depth_bias: 1.0,
        normal_bias: 1.0,
    };

    /// The (depth, normal) biases the lookups apply: zero for the texel-ray test.
    pub(crate) fn biases(self) -> (f32, f32) {
        match self {
            ShadowTest::TexelRay => (0.0, 0.0),
            ShadowTest::Biased {
                depth_bias,
                normal_bias,
            } => (depth_bias, normal_bias),
        }
    }

    /// 1 for the texel-ray test, as the light records say it.
    pub(crate) fn texel_ray(self) -> u32 {
        matches!(self, ShadowTest::TexelRay) as u32
    }
}

/// Filtering and the shadow test of one light's lookups.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadowSettings {
    /// How each tap decides lit or shadowed: [`ShadowTest::TexelRay`] by default.
    pub test: ShadowTest,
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
            test: ShadowTest::TexelRay,
            pcf_taps: 16,
            pcf_radius: 1.5,
            light_radius: 0.0,
        }
    }
}

/// The smallest tile side a light may ask for (or be downgraded to): below it the rim inset of
/// the lookups leaves no disk.
pub const MIN_TILE: u32 = 16;

/// How a [`crate::ShadowMaps`] is built.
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
    /// How the passes decide which texels a triangle covers ([`crate::ShadowMaps::coverage`] says
    /// what `Auto` resolved to).
    pub coverage: Coverage,
    /// The atlas's depth format: 32-bit float by default, or 16-bit for half the memory and
    /// bandwidth.
    pub depth: AtlasDepth,
    /// How the exact pass shares its work between its setup and its depth pass (ignored with
    /// [`Coverage::Raster`]); the atlas is the same whatever it says.
    pub exact: ExactOptions,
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

    /// The format's depth step over the range, for the texel-ray test's epsilon: one unorm
    /// step, or 0 for `f32` (whose rounding the test takes as relative).
    pub(crate) fn depth_step(self) -> f32 {
        match self {
            AtlasDepth::Float32 => 0.0,
            AtlasDepth::Unorm16 => 1.0 / 65535.0,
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
            exact: ExactOptions::default(),
        }
    }
}

/// Whether a light shines all round or into a cone.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum LightKind {
    /// A point light: two tiles, one per hemisphere, the whole sphere round the light.
    #[default]
    Point,
    /// A spot light shining along its frame's light-space +Z (the front pole,
    /// [`LightFrame::looking`]): one tile, zoomed onto the cone, which holds any cone up to a
    /// full hemisphere. Receivers outside the cone or behind the light are lit by the shadow
    /// term; the cone's falloff is the engine's lighting.
    Spot {
        /// The full angle across the cone, radians, in (0, π]: twice the angle between the
        /// axis and the cone's edge (glTF's `outerConeAngle` and Bevy's `outer_angle` are that
        /// half-angle). π is a whole hemisphere.
        outer_angle: f32,
    },
}

impl LightKind {
    /// The number of paraboloid maps (tiles) a light of this kind takes: 2 or 1.
    pub fn maps(self) -> u32 {
        match self {
            LightKind::Point => 2,
            LightKind::Spot { .. } => 1,
        }
    }

    /// The cone's half-angle, radians: π/2 for each hemisphere of a point light.
    pub fn half_angle(self) -> f32 {
        match self {
            LightKind::Point => std::f32::consts::FRAC_PI_2,
            LightKind::Spot { outer_angle } => 0.5 * outer_angle,
        }
    }
}

/// A shadow-casting point or spot light as the shadow system sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadowLight {
    /// Position and orientation (which way the front hemisphere looks).
    pub frame: LightFrame,
    /// Range in metres: depth 1 in the atlas, and nothing beyond it is shadowed or drawn.
    pub range: f32,
    /// Requested side of each of the two tiles, texels, a power of two. The atlas's
    /// [`FullAtlasPolicy`] may give a smaller one ([`crate::ShadowMaps::tiles`] says which).
    pub tile_size: u32,
    /// Lookup filtering and bias.
    pub settings: ShadowSettings,
    /// Point or spot ([`LightKind::Point`] by default).
    pub kind: LightKind,
}

impl ShadowLight {
    /// A light at `position` (metres) with the default orientation and settings.
    pub fn new(position: Vec3, range: f32, tile_size: u32) -> Self {
        Self {
            frame: LightFrame::new(position),
            range,
            tile_size,
            settings: ShadowSettings::default(),
            kind: LightKind::Point,
        }
    }

    /// A spot light at `position` (metres) shining along the world direction `direction`
    /// (any length), its cone `outer_angle` radians across (in (0, π], see
    /// [`LightKind::Spot`]), with the default settings. Its one tile of side `tile_size` is
    /// zoomed onto the cone ([`crate::projection::spot_zoom`]). The turn about the axis is
    /// [`LightFrame::looking`]'s.
    ///
    /// # Errors
    /// [`LightProblem::SpotDirection`] for a zero, NaN or infinite direction and
    /// [`LightProblem::SpotAngle`] for an angle outside (0, π]; the rest is checked where the
    /// light is added, as for every light.
    pub fn spot(
        position: Vec3,
        direction: Vec3,
        outer_angle: f32,
        range: f32,
        tile_size: u32,
    ) -> Result<Self, ShadowError> {
        if !direction.is_finite() || direction.abs().max_element() < f32::MIN_POSITIVE {
            return Err(LightProblem::SpotDirection(direction).into());
        }
        let kind = LightKind::Spot { outer_angle };
        kind_valid(kind)?;
        Ok(Self {
            frame: LightFrame::looking(position, direction),
            range,
            tile_size,
            settings: ShadowSettings::default(),
            kind,
        })
    }

    /// Whether this is a spot light.
    pub fn is_spot(&self) -> bool {
        matches!(self.kind, LightKind::Spot { .. })
    }

    /// The hemispheres this light draws, front first: both for a point light, the front
    /// (the cone's) for a spot.
    pub fn hemispheres(&self) -> &'static [crate::projection::Hemisphere] {
        match self.kind {
            LightKind::Point => &crate::projection::Hemisphere::BOTH,
            LightKind::Spot { .. } => &crate::projection::Hemisphere::BOTH[..1],
        }
    }

    /// The tile scale of this light's maps for the atlas's `guard_scale` (`1 + guard`):
    /// `guard_scale` for a point light, `spot_zoom(outer_angle) · guard_scale` for a spot.
    pub fn tile_scale(&self, guard_scale: f32) -> f32 {
        match self.kind {
            LightKind::Point => guard_scale,
            LightKind::Spot { outer_angle } => crate::projection::spot_zoom(outer_angle) * guard_scale,
        }
    }

    /// A sphere (centre, radius; metres) holding everything the light reaches: the range's
    /// sphere for a point light, the smallest sphere round the cone's sector for a spot.
    pub fn bounding_sphere(&self) -> (Vec3, f32) {
        let p = self.frame.position;
        let axis = self.frame.to_world(Vec3::Z);
        let a = self.kind.half_angle();
        let r = self.range;
        if a >= std::f32::consts::FRAC_PI_2 {
            (p, r)
        } else if a >= std::f32::consts::FRAC_PI_4 {
            // The cap's rim is farthest: a sphere round the rim's disk holds the apex and the
            // cap's tip too.
            (p + axis * (r * a.cos()), r * a.sin())
        } else {
            // Through the apex and the rim: radius r / (2 cos a), beyond the cap's tip.
            let h = r / (2.0 * a.cos());
            (p + axis * h, h)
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
        let (depth_bias, normal_bias) = s.test.biases();
        if !(depth_bias.is_finite()
            && normal_bias.is_finite()
            && s.pcf_radius.is_finite()
            && s.light_radius.is_finite()
            && s.light_radius >= 0.0)
        {
            return Err(LightProblem::Settings(*s).into());
        }
        if s.pcf_taps == 0 || s.pcf_taps > 64 {
            return Err(LightProblem::PcfTaps(s.pcf_taps).into());
        }
        kind_valid(self.kind)?;
        Ok(self)
    }
}

/// A spot's angle must lie in (0, π].
fn kind_valid(kind: LightKind) -> Result<(), ShadowError> {
    match kind {
        LightKind::Point => Ok(()),
        LightKind::Spot { outer_angle } => {
            if outer_angle > 0.0 && outer_angle <= std::f32::consts::PI {
                Ok(())
            } else {
                Err(LightProblem::SpotAngle(outer_angle).into())
            }
        }
    }
}

/// What one update drew ([`crate::ShadowMaps::update`], [`crate::CubeShadowMaps::update`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ShadowStats {
    /// Maps rendered: hemisphere tiles (two per light), or cube faces (six per light).
    pub hemispheres: u32,
    /// Draw calls issued: one per caster and map drawn with [`crate::UpdatePath::PerMap`] in
    /// [`Coverage::Raster`] (one per caster for [`crate::UpdatePath::Instanced`]), one per batch
    /// with [`Coverage::Exact`] (the resolve and the records' draws counted as one); for [`crate::UpdatePath::GpuDriven`], one
    /// multi-draw per run of casters on the same buffers, or one per caster without
    /// [`wgpu::Features::INDIRECT_FIRST_INSTANCE`].
    pub draws: u32,
    /// Compute dispatches of the exact setup: per batch, one per run of casters on the same
    /// buffers and map window, and one for the refine stage (0 with [`Coverage::Raster`] and
    /// where [`crate::UpdatePath::GpuDriven`] runs the setup in the vertex stage).
    pub dispatches: u32,
    /// Caster draws skipped because the caster's bounds were out of range or behind the
    /// hemisphere plane (0 for [`crate::UpdatePath::GpuDriven`], which culls on the GPU).
    pub culled: u32,
    /// Triangles submitted (before clipping; 0 for [`crate::UpdatePath::GpuDriven`], whose
    /// instance counts the GPU decides).
    pub triangles: u64,
    /// Lights left as they were by [`crate::Redraw::Changed`] (nothing they depend on
    /// changed); always 0 for [`crate::Redraw::All`].
    pub skipped: u32,
}
