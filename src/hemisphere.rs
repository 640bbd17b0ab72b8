//! A light's hemisphere as the depth passes take it: the record every paraboloid pass reads
//! (`DpsmHemisphereParams`: the light, its frame and range, the tile, which hemisphere), and
//! the bounding-sphere test that decides whether a caster can reach a map at all (its
//! hemisphere, or a spot's cone; the CPU twin of `shaders/pass/gpu_cull.wgsl`'s).

use glam::Vec3;

use crate::atlas::TileRect;
use crate::light::ShadowLight;
use crate::projection::{self, Hemisphere};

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
    /// Where the map's entries start in the exact setup's texel buffer,
    /// [`crate::exact::NO_TEXELS`] where it has none (the exact record path sets it; every
    /// other pass ignores it).
    pub texel_base: u32,
    /// Cosine and sine of the half-angle of the cone the map's casters are culled against:
    /// (0, 1), the hemisphere, for a point light; a spot's cone widened by its filter's reach
    /// ([`cull_half_angle`]).
    pub cone_cos: f32,
    /// See `cone_cos`.
    pub cone_sin: f32,
}

/// The cone a map's casters are culled against, as (cos, sin) of its half-angle: the
/// hemisphere for a point light; for a spot, the cone of the disk inscribed in its tile
/// (`|q| ≤ s`) widened by the reach of its filter (its PCF radius, or the widest soft disk,
/// plus two texels), so that taps near the cone's edge find the casters there.
pub(crate) fn cull_cone(l: &ShadowLight, tile_size: u32, guard_scale: f32) -> (f32, f32) {
    if !l.is_spot() {
        return (0.0, 1.0);
    }
    let s = l.tile_scale(guard_scale);
    let reach = if l.settings.light_radius > 0.0 {
        crate::light::MAX_SOFT_RADIUS
    } else {
        l.settings.pcf_radius.max(0.0)
    };
    let q = s * (1.0 + 2.0 * (reach + 2.0) / tile_size.max(1) as f32);
    if q >= 1.0 {
        return (0.0, 1.0);
    }
    // Polar angle 2·atan(q): cos = (1 − q²)/(1 + q²), sin = 2q/(1 + q²).
    let d = 1.0 + q * q;
    ((1.0 - q * q) / d, 2.0 * q / d)
}

/// Whether a caster with world bounds `bounds` (centre and radius, metres; `None` for an
/// unbounded caster) can reach hemisphere `h` of light `l`, whose casters are culled against
/// the cone `(cone_cos, cone_sin)` ([`cull_cone`]): it comes within the range and does not lie
/// wholly outside the cone (for a hemisphere, wholly behind its plane). The sphere is tested
/// against the cone's side in the meridian plane through its centre, a lower bound of its
/// distance to the cone, so the test is conservative. Both the per-hemisphere and the
/// instanced pass cull with it; `dpsm_cull_reaches` in `shaders/pass/gpu_cull.wgsl` is its
/// twin.
pub(crate) fn reaches(
    l: &ShadowLight,
    bounds: Option<(Vec3, f32)>,
    h: Hemisphere,
    (cone_cos, cone_sin): (f32, f32),
) -> bool {
    match bounds {
        None => true,
        Some((c, r)) => {
            let local = projection::to_hemisphere(l.frame.to_light(c), h);
            let lateral = glam::Vec2::new(local.x, local.y).length();
            local.length() - r < l.range && lateral * cone_cos - local.z * cone_sin <= r
        }
    }
}

/// The pass record of hemisphere `h` of light `l`, drawn into `tile`, for an atlas of tile
/// scale `guard_scale` (the record holds the light's own scale, [`ShadowLight::tile_scale`]).
pub(crate) fn hemisphere_record(
    l: &ShadowLight,
    tile: TileRect,
    h: Hemisphere,
    guard_scale: f32,
) -> GpuHemisphereParams {
    let (cone_cos, cone_sin) = cull_cone(l, tile.size, guard_scale);
    GpuHemisphereParams {
        light_position: l.frame.position.to_array(),
        range: l.range,
        orientation: l.frame.orientation.to_array(),
        tile_origin: [tile.x as f32, tile.y as f32],
        tile_size: tile.size as f32,
        guard_scale: l.tile_scale(guard_scale),
        hemisphere: h.index(),
        texel_base: crate::exact::NO_TEXELS,
        cone_cos,
        cone_sin,
    }
}
