//! A light's hemisphere as the depth passes take it: the record every paraboloid pass reads
//! (`DpsmHemisphereParams`: the light, its frame and range, the tile, which hemisphere), and
//! the bounding-sphere test that decides whether a caster can reach a hemisphere at all (the
//! CPU twin of `shaders/pass/gpu_cull.wgsl`'s).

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
    /// Padding to 64 bytes.
    pub _pad: [u32; 2],
}

/// Whether a caster with world bounds `bounds` (centre and radius, metres; `None` for an
/// unbounded caster) can reach hemisphere `h` of light `l`: it comes within the range and does
/// not lie wholly behind the hemisphere plane. Both the per-hemisphere and the instanced pass
/// cull with it.
pub(crate) fn reaches(l: &ShadowLight, bounds: Option<(Vec3, f32)>, h: Hemisphere) -> bool {
    match bounds {
        None => true,
        Some((c, r)) => {
            let local = projection::to_hemisphere(l.frame.to_light(c), h);
            local.length() - r < l.range && local.z + r >= 0.0
        }
    }
}

/// The pass record of hemisphere `h` of light `l`, drawn into `tile`.
pub(crate) fn hemisphere_record(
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
        texel_base: crate::exact::NO_TEXELS,
        _pad: [0; 2],
    }
}
