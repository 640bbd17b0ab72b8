// dpsm perspective spot baseline pass: depth-only rendering of casters into one light's
// perspective map, the spot map engines ship. No fragment stage: the rasterizer's reversed-Z
// depth near / l.z is what the map stores (dpsm::spot_map), so early depth testing stays on
// (but for a masked caster, whose fs_mask discards).
#import dpsm::spot_map
#import dpsm::caster

@group(0) @binding(0) var<uniform> spot: DpsmSpotLight;
@group(1) @binding(0) var<uniform> caster: DpsmCasterParams;

@vertex
fn vs_main(@location(0) position: vec4<f32>) -> @builtin(position) vec4<f32> {
    let world = (caster.model * vec4<f32>(position.xyz, 1.0)).xyz;
    return dpsm_spot_clip(dpsm_spot_to_light(spot, world), spot.tan_half, spot.near);
}

// A masked caster (dpsm::caster): the same position, its UV and cutoff for fs_mask.
struct SpotMaskedVsOut {
    @builtin(position) clip: vec4<f32>,
    @location(4) uv: vec2<f32>,
    @location(5) @interpolate(flat) cutoff: f32,
}

@vertex
fn vs_masked(@location(0) position: vec4<f32>, @location(4) uv: vec2<f32>) -> SpotMaskedVsOut {
    let world = (caster.model * vec4<f32>(position.xyz, 1.0)).xyz;
    let clip = dpsm_spot_clip(dpsm_spot_to_light(spot, world), spot.tan_half, spot.near);
    return SpotMaskedVsOut(clip, uv, caster.cutoff);
}
