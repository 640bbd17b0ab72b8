// The viewer's hemisphere heat map, blended over the lit frame: for the selected light, every
// visible surface point is tinted by the hemisphere its direction falls in (front warm, back
// cool) and yellow within `band_texels` rim texels of the seam plane, the accuracy harness's
// seam band. Out of the light's range stays untinted. Uses dpsm's own projection module.
#import dpsm::projection

struct Heat {
    inv_view_proj: mat4x4<f32>,
    light_position: vec3<f32>,
    range: f32,
    // The light's orientation quaternion (x, y, z, w).
    orientation: vec4<f32>,
    // The view's size in pixels.
    view_size: vec2<f32>,
    // The hemisphere tile's side and scale s = 1 + guard.
    tile_size: f32,
    guard_scale: f32,
    band_texels: f32,
    opacity: f32,
    _pad: vec2<f32>,
}

@group(0) @binding(0) var scene_depth: texture_depth_2d;
@group(0) @binding(1) var<uniform> heat: Heat;
// Nearest, comparing with less-equal: the depth is read by bisection on comparisons, because
// wgpu's GL backend can neither load nor plainly sample a depth texture.
@group(0) @binding(2) var nearest: sampler_comparison;

// The camera depth at `uv` to 2^-22 (22 comparisons): a world position to well under a
// millimetre at the viewer's distances.
fn depth_at(uv: vec2<f32>) -> f32 {
    var lo = 0.0;
    var hi = 1.0;
    for (var i = 0; i < 22; i++) {
        let mid = 0.5 * (lo + hi);
        if textureSampleCompareLevel(scene_depth, nearest, uv, mid) > 0.5 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return 0.5 * (lo + hi);
}

@vertex
fn vs_full(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
}

@fragment
fn fs_heat(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let z = depth_at(p.xy / heat.view_size);
    if z >= 1.0 - 1e-6 {
        discard;
    }
    let ndc = vec2<f32>(p.x / heat.view_size.x * 2.0 - 1.0, 1.0 - p.y / heat.view_size.y * 2.0);
    let h = heat.inv_view_proj * vec4<f32>(ndc, z, 1.0);
    let world = h.xyz / h.w;
    let local = dpsm_rotate_inverse(heat.orientation, world - heat.light_position);
    let dist = length(local);
    if dist >= heat.range {
        discard;
    }
    let pr = dpsm_project(local / max(dist, 1e-20));
    // Rim texels between the direction and the hemisphere plane (|q| = 1 there).
    let rim_texels = (1.0 - length(pr.q)) * heat.tile_size / (2.0 * heat.guard_scale);
    var c = select(vec3<f32>(0.2, 0.45, 1.0), vec3<f32>(1.0, 0.35, 0.15), pr.hemisphere == DPSM_FRONT);
    if rim_texels < heat.band_texels {
        c = vec3<f32>(1.0, 0.9, 0.1);
    }
    return vec4<f32>(c, heat.opacity);
}
