//! What a reflection probe is, whatever its projection: the formats and limits, its kinds
//! ([`ProbeKind`]), settings ([`ProbeSettings`], [`ParallaxBox`]) and errors
//! ([`ReflectionError`], [`ProbeProblem`]), the record a lookup reads ([`GpuProbeView`]), the
//! GGX helpers that choose and filter its mip levels, and the trait both probes implement
//! ([`ReflectionProbe`]).

use glam::Vec3;

/// Colour format of every probe texture: linear HDR radiance.
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
/// Depth format of the probe passes' depth buffer (radial distance / range, as the shadows).
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// The features a paraboloid probe pass needs (its hemisphere-plane clip distance).
pub const REQUIRED_FEATURES: wgpu::Features = wgpu::Features::CLIP_DISTANCES;
/// The smallest tile or face side of a probe, texels.
pub const MIN_SIZE: u32 = 8;
/// The prefilter sums each lobe over the directions where the GGX `D` is at least this share
/// of its peak. What lies beyond is a few per cent of the lobe's weight for the lowest
/// roughness and nothing at the highest (whose cap is the whole hemisphere around `N`).
pub const LOBE_CUTOFF: f32 = 1e-3;

/// Which parameterization a probe uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProbeKind {
    /// Two paraboloid hemisphere tiles ([`super::EnvironmentProbe`]).
    Paraboloid,
    /// Six cube faces ([`super::CubeProbe`]).
    Cube,
}

impl ProbeKind {
    pub(super) fn index(self) -> u32 {
        match self {
            ProbeKind::Paraboloid => 0,
            ProbeKind::Cube => 1,
        }
    }

    /// Render targets per update: 2 hemispheres or 6 faces.
    pub fn targets(self) -> u32 {
        match self {
            ProbeKind::Paraboloid => 2,
            ProbeKind::Cube => 6,
        }
    }
}

/// When a probe wants to be re-rendered.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ProbeUpdate {
    /// Only after creation, a move, or [`ReflectionProbe::request_update`]: for static
    /// surroundings.
    #[default]
    OnDemand,
    /// Every frame: for surroundings that change.
    EveryFrame,
}

/// An axis-aligned box, world space, metres, that reflections are projected against
/// (box-projected, or parallax-corrected, reflections): typically the room the probe is in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParallaxBox {
    /// Minimum corner.
    pub min: Vec3,
    /// Maximum corner.
    pub max: Vec3,
}

impl ParallaxBox {
    /// Checks that the box is finite with `min < max` on every axis.
    ///
    /// # Errors
    /// [`ReflectionError::InvalidSettings`] otherwise.
    pub fn validate(&self) -> Result<(), ReflectionError> {
        if self.min.is_finite() && self.max.is_finite() && self.min.cmplt(self.max).all() {
            Ok(())
        } else {
            Err(ReflectionError::InvalidSettings {
                problem: ProbeProblem::Parallax(*self),
            })
        }
    }
}

/// The settings of a probe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProbeSettings {
    /// Side of each tile (paraboloid) or face (cube) at level 0, texels; at least
    /// [`MIN_SIZE`].
    pub size: u32,
    /// Paraboloid guard band past the rim: a tile covers `q ∈ [−s, s]²` with
    /// `s = 1 + guard` ([`crate::projection::guard_scale`]). The prefilter fills it from
    /// the other hemisphere, so it costs texels but no draws. Where it is at least half a
    /// texel wide (level 0 of a 256 tile at the default 2 %, not the coarse levels) it keeps a
    /// bilinear footprint at the rim's four extreme points (the tile's edge midpoints) off the
    /// clamped border. Ignored by cube probes.
    pub guard: f32,
    /// Mip levels, level 0 the mirror; 0 picks the default (down to an 8-texel level).
    pub levels: u32,
    /// Distance that depth 1 stands for, metres: geometry farther than this is not drawn.
    pub range: f32,
    /// When the probe wants an update.
    pub update: ProbeUpdate,
    /// Box that reflections are projected against, or `None` for lookups at infinity.
    pub parallax: Option<ParallaxBox>,
}

impl Default for ProbeSettings {
    fn default() -> Self {
        Self {
            size: 256,
            guard: 0.02,
            levels: 0,
            range: 100.0,
            update: ProbeUpdate::OnDemand,
            parallax: None,
        }
    }
}

impl ProbeSettings {
    /// The cube probe settings whose six faces hold as many texels as these settings' two
    /// paraboloid tiles: `6·N² = 2·M²`, so `N = M/√3` rounded, with the same level count
    /// (so that one roughness reads the same level in both).
    ///
    /// The level count is clamped to the smaller face's full chain. The paraboloid probe also
    /// holds a capture as big as its level 0 for its updates ([`ReflectionProbe::scratch_bytes`]),
    /// which lookups never read.
    pub fn equal_memory_cube(&self) -> ProbeSettings {
        let face = ((self.size as f64) / 3f64.sqrt()).round().max(MIN_SIZE as f64) as u32;
        let full = u32::BITS - face.leading_zeros();
        ProbeSettings {
            size: face,
            levels: self.level_count().min(full),
            ..*self
        }
    }

    /// The mip level count these settings give: `levels`, or by default the chain from
    /// `size` down to an 8-texel level (at least 1), never more than the full chain.
    pub fn level_count(&self) -> u32 {
        let full = u32::BITS - self.size.max(1).leading_zeros();
        let wanted = if self.levels == 0 {
            full.saturating_sub(3).max(1)
        } else {
            self.levels
        };
        wanted.min(full).max(1)
    }

    pub(super) fn validate(&self, device: &wgpu::Device) -> Result<(), ReflectionError> {
        let bad = |problem: ProbeProblem| Err(ReflectionError::InvalidSettings { problem });
        let max = device.limits().max_texture_dimension_2d;
        if self.size < MIN_SIZE || self.size > max {
            return bad(ProbeProblem::Size {
                size: self.size,
                min: MIN_SIZE,
                max,
            });
        }
        if !(self.range.is_finite() && self.range > 0.0) {
            return bad(ProbeProblem::Range(self.range));
        }
        if !(self.guard.is_finite() && (0.0..=1.0).contains(&self.guard)) {
            return bad(ProbeProblem::Guard(self.guard));
        }
        let full = u32::BITS - self.size.leading_zeros();
        if self.levels > full {
            return bad(ProbeProblem::Levels {
                levels: self.levels,
                size: self.size,
                full,
            });
        }
        if let Some(b) = self.parallax {
            b.validate()?;
        }
        Ok(())
    }
}

/// Errors of the reflection probes.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReflectionError {
    /// Settings out of range.
    #[error("invalid probe settings: {problem}")]
    InvalidSettings {
        /// What is wrong (its message says what to do).
        problem: ProbeProblem,
    },
    /// A probe position or orientation that is not finite.
    #[error("probe position {position:?} and orientation must be finite (orientation a unit quaternion)")]
    InvalidFrame {
        /// The position given.
        position: Vec3,
    },
    /// The device lacks a feature the probe pass needs.
    #[error("the device lacks {0:?}; request reflection::REQUIRED_FEATURES when creating it")]
    MissingFeatures(wgpu::Features),
    /// A render target index past the probe's targets.
    #[error("target {index} asked for, the probe has {targets}")]
    NoSuchTarget {
        /// The index given.
        index: u32,
        /// Targets of the probe (2 or 6).
        targets: u32,
    },
    /// wgpu rejected a probe resource or prefilter pipeline (a bug in dpsm or the driver:
    /// please report it with the message).
    #[error("wgpu rejected a dpsm probe resource or pipeline: {0}")]
    Gpu(String),
    /// The device ran out of memory for the probe's textures.
    #[error("the device ran out of memory for the probe; use a smaller probe size")]
    OutOfMemory,
}

/// The view of one probe pass, the uniform data of `DpsmProbeView` in
/// `shaders/probe_view.wgsl`: embed it in a uniform of the engine's own.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuProbeView {
    /// Probe position, world space, metres.
    pub position: [f32; 3],
    /// Distance stored as depth 1, metres.
    pub range: f32,
    /// Probe frame orientation (x, y, z, w); identity for a cube probe.
    pub orientation: [f32; 4],
    /// 0 paraboloid, 1 cube.
    pub kind: u32,
    /// The hemisphere (0 front, 1 back) or the face (0..6) of this pass.
    pub target_index: u32,
    /// Side of the target, texels.
    pub size: f32,
    /// Paraboloid tile scale `s`.
    pub guard_scale: f32,
}

/// The sampling uniform, `DpsmProbe` in `shaders/probe_common.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuProbe {
    /// Probe position, world space.
    pub position: [f32; 3],
    /// Level of roughness 1 (levels − 1).
    pub max_lod: f32,
    /// Probe frame orientation (x, y, z, w).
    pub orientation: [f32; 4],
    /// Parallax box minimum corner.
    pub box_min: [f32; 3],
    /// Paraboloid tile scale `s`.
    pub guard_scale: f32,
    /// Parallax box maximum corner.
    pub box_max: [f32; 3],
    /// 1 when lookups are box-projected.
    pub parallax: u32,
}

/// The bind group layout entries of a probe's sampling (the WGSL of
/// [`crate::wgsl::Composer::paraboloid_probe`] (or [`crate::wgsl::Composer::cube_probe`])), at bindings
/// `first_binding ..= first_binding + 2`, visible to `visibility`.
pub fn sampling_layout_entries(
    kind: ProbeKind,
    first_binding: u32,
    visibility: wgpu::ShaderStages,
) -> [wgpu::BindGroupLayoutEntry; 3] {
    let view_dimension = match kind {
        ProbeKind::Paraboloid => wgpu::TextureViewDimension::D2Array,
        ProbeKind::Cube => wgpu::TextureViewDimension::Cube,
    };
    [
        wgpu::BindGroupLayoutEntry {
            binding: first_binding,
            visibility,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: wgpu::BufferSize::new(size_of::<GpuProbe>() as u64),
            },
            count: None,
        },
        wgpu::BindGroupLayoutEntry {
            binding: first_binding + 1,
            visibility,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: true },
                view_dimension,
                multisampled: false,
            },
            count: None,
        },
        wgpu::BindGroupLayoutEntry {
            binding: first_binding + 2,
            visibility,
            ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
            count: None,
        },
    ]
}

/// Perceptual roughness (clamped to [0, 1]) to the mip level holding its prefiltered
/// radiance in a chain of `levels` levels: `roughness · (levels − 1)`. The twin of
/// `dpsm_probe_lod`.
pub fn roughness_to_lod(roughness: f32, levels: u32) -> f32 {
    let r = if roughness.is_nan() {
        0.0
    } else {
        roughness.clamp(0.0, 1.0)
    };
    r * levels.saturating_sub(1) as f32
}

/// The perceptual roughness level `level` of a `levels`-level chain was filtered for:
/// `level / (levels − 1)` (0 for a one-level chain). Its GGX `α` is the square.
pub fn level_roughness(level: u32, levels: u32) -> f32 {
    if levels <= 1 {
        0.0
    } else {
        level.min(levels - 1) as f32 / (levels - 1) as f32
    }
}

/// The GGX normal distribution `D(n·h) = α² / (π ((n·h)² (α² − 1) + 1)²)`, per steradian of
/// half-vector, for `α` in (0, 1] (NaN at 0, where the lobe is a delta). The twin of `ggx_d`
/// in `shaders/pass/prefilter.wgsl`.
pub fn ggx_d(n_dot_h: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    let k = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;
    a2 / (std::f32::consts::PI * k * k)
}

/// The cosine of the angular radius (between `N` and `L`) of the cap the prefilter sums a
/// lobe of GGX `α` (in (0, 1]) over: where `D` falls to [`LOBE_CUTOFF`] of its peak, at most
/// the hemisphere around `N` (the `N·L` factor ends the lobe there).
pub fn lobe_cap_cos(alpha: f32) -> f32 {
    if alpha >= 1.0 {
        return 0.0;
    }
    // D(θ)/D(0) = 1 / (cos²θ + sin²θ/α²)², so the cutoff is at
    // sin²θ = (1/√ε − 1) / (1/α² − 1), in half-vector angle; L turns twice as far.
    let sin2 = (1.0 / LOBE_CUTOFF.sqrt() - 1.0) / (1.0 / (alpha * alpha) - 1.0);
    if sin2 >= 1.0 {
        return 0.0;
    }
    let half = sin2.sqrt().asin();
    (2.0 * half).min(std::f32::consts::FRAC_PI_2).cos()
}

/// Box projection, the twin of `dpsm_box_parallax`: the direction from `probe` to the point
/// where the ray from `world_pos` along `dir` leaves `bounds`. A point on the box's faces
/// counts as inside (within 1e-4 of the box's largest side) and is clamped into it. `dir`
/// unchanged without a box, for a point outside it, or for a zero `dir`.
pub fn box_parallax(bounds: Option<ParallaxBox>, probe: Vec3, world_pos: Vec3, dir: Vec3) -> Vec3 {
    let Some(b) = bounds else { return dir };
    let eps = Vec3::splat(1e-4 * (b.max - b.min).max_element());
    let inside = world_pos.cmpge(b.min - eps).all() && world_pos.cmple(b.max + eps).all();
    if !inside || dir == Vec3::ZERO {
        return dir;
    }
    let p = world_pos.clamp(b.min, b.max);
    let exit = |p: f32, d: f32, lo: f32, hi: f32| {
        if d == 0.0 {
            f32::MAX
        } else {
            ((hi - p) / d).max((lo - p) / d)
        }
    };
    let t = exit(p.x, dir.x, b.min.x, b.max.x)
        .min(exit(p.y, dir.y, b.min.y, b.max.y))
        .min(exit(p.z, dir.z, b.min.z, b.max.z));
    p + dir * t - probe
}

/// The life cycle both probe kinds share: render each target, prefilter, sample. See the
/// module docs.
pub trait ReflectionProbe {
    /// Paraboloid or cube.
    fn kind(&self) -> ProbeKind;
    /// The probe's settings.
    fn settings(&self) -> &ProbeSettings;
    /// World position, metres.
    fn position(&self) -> Vec3;
    /// Render targets per update (2 or 6): one pass, one draw set, each.
    fn targets(&self) -> u32 {
        self.kind().targets()
    }
    /// The mip levels of the probe texture.
    fn levels(&self) -> u32;
    /// Bytes of the probe texture that lookups read, every level and layer: what an
    /// equal-memory comparison compares.
    fn memory_bytes(&self) -> u64;
    /// Bytes of the scratch the updates need besides: the depth buffer (one target's size)
    /// and, for a paraboloid probe, the capture the passes render into (as big as level 0).
    /// Probes of one size could share it; each holds its own here.
    fn scratch_bytes(&self) -> u64;
    /// The view uniform of target `index` (hemisphere or face).
    ///
    /// # Errors
    /// [`ReflectionError::NoSuchTarget`] past [`Self::targets`].
    fn view(&self, index: u32) -> Result<GpuProbeView, ReflectionError>;
    /// Begins the render pass of target `index` (a paraboloid probe's capture layer, or a
    /// cube probe's face of level 0) as the colour attachment, cleared to `clear` with alpha
    /// 0, and the probe's depth buffer cleared to 1. The pipeline must target
    /// [`COLOR_FORMAT`] and [`DEPTH_FORMAT`] (compare `Less`), write `dpsm_probe_depth` as
    /// `frag_depth`, and write alpha 1 (alpha 0 marks texels no triangle covered).
    ///
    /// # Errors
    /// [`ReflectionError::NoSuchTarget`] past [`Self::targets`].
    fn begin_pass<'e>(
        &self,
        encoder: &'e mut wgpu::CommandEncoder,
        index: u32,
        clear: wgpu::Color,
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<wgpu::RenderPass<'e>, ReflectionError>;
    /// Records the prefilter (after every target has been rendered in `encoder`) and marks
    /// the probe up to date. `timestamp_writes` brackets the whole prefilter when given.
    fn finish_update(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        timestamp_writes: Option<wgpu::ComputePassTimestampWrites<'_>>,
    );
    /// Whether the probe wants an update this frame: always for
    /// [`ProbeUpdate::EveryFrame`], else after creation, a move or [`Self::request_update`].
    fn needs_update(&self) -> bool;
    /// Asks for an update (for [`ProbeUpdate::OnDemand`] probes whose surroundings changed).
    fn request_update(&mut self);
    /// The bind group entries [`sampling_layout_entries`] describes, at `first_binding`.
    fn sampling_entries(&self, first_binding: u32) -> [wgpu::BindGroupEntry<'_>; 3];
    /// The probe texture that lookups read: level 0 the mirror (a cube probe's passes render
    /// it; a paraboloid probe's is resolved from its capture), levels ≥ 1 prefiltered.
    fn texture(&self) -> &wgpu::Texture;
}

/// Why [`ProbeSettings`] (or a parallax box) cannot be used on this device.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProbeProblem {
    /// The probe side is below the smallest or above the device's texture limit.
    #[error("size {size} must be between {min} and the device limit {max}")]
    Size {
        /// The side asked for.
        size: u32,
        /// The smallest side.
        min: u32,
        /// The device's `max_texture_dimension_2d`.
        max: u32,
    },
    /// The range is not a finite number above zero.
    #[error("range {0} must be a positive number of metres")]
    Range(f32),
    /// The guard band is outside [0, 1].
    #[error("guard {0} must be between 0 and 1")]
    Guard(f32),
    /// More mip levels than the side has.
    #[error("{levels} levels asked for, a {size}-texel side has {full}")]
    Levels {
        /// The levels asked for.
        levels: u32,
        /// The probe side.
        size: u32,
        /// The levels that side has.
        full: u32,
    },
    /// The parallax box is not finite with min < max on every axis.
    #[error("parallax box {:?}..{:?} must be finite with min < max on every axis", .0.min, .0.max)]
    Parallax(ParallaxBox),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lobe_cap_is_where_d_falls_to_the_cutoff() {
        for alpha in [0.01f32, 0.04, 0.0625, 0.16, 0.25] {
            let cos_l = lobe_cap_cos(alpha);
            if cos_l <= 0.0 {
                // The cap is the whole hemisphere: D has not fallen to the cutoff by 45° of
                // half-vector.
                let at_edge = ggx_d(std::f32::consts::FRAC_PI_4.cos(), alpha) / ggx_d(1.0, alpha);
                assert!(at_edge >= LOBE_CUTOFF * 0.999, "alpha {alpha}: {at_edge}");
                continue;
            }
            // The half-vector turns half as far as L.
            let half = (cos_l.acos() / 2.0).cos();
            let ratio = ggx_d(half, alpha) / ggx_d(1.0, alpha);
            assert!(
                (ratio / LOBE_CUTOFF - 1.0).abs() < 1e-3,
                "alpha {alpha}: D falls to {ratio}"
            );
        }
        assert_eq!(lobe_cap_cos(1.0), 0.0);
    }

    #[test]
    fn roughness_maps_linearly_onto_the_levels() {
        assert_eq!(roughness_to_lod(0.0, 6), 0.0);
        assert_eq!(roughness_to_lod(1.0, 6), 5.0);
        assert_eq!(roughness_to_lod(0.4, 6), 0.4 * 5.0);
        assert_eq!(roughness_to_lod(f32::NAN, 6), 0.0);
        assert_eq!(roughness_to_lod(7.0, 6), 5.0);
        for l in 0..6 {
            assert_eq!(roughness_to_lod(level_roughness(l, 6), 6), l as f32);
        }
    }

    #[test]
    fn equal_memory_cubes_hold_as_many_texels_and_a_valid_chain() {
        let p = ProbeSettings::default();
        let c = p.equal_memory_cube();
        assert_eq!(c.size, 148);
        let ratio = 6.0 * (c.size as f64).powi(2) / (2.0 * (p.size as f64).powi(2));
        assert!((ratio - 1.0).abs() < 0.01, "{ratio}");
        let full = ProbeSettings { levels: 9, ..p }.equal_memory_cube();
        assert_eq!(full.levels, 8, "a 148 face has 8 levels");
    }
}
