// dpsm shadow pass: depth-only rendering of casters into one hemisphere tile of the atlas.
// Joined after `enable clip_distances;`, projection.wgsl and caster.wgsl.

struct DpsmHemisphereParams {
    light_position: vec3<f32>,
    range: f32,
    orientation: vec4<f32>,
    // Top-left texel of the tile in the atlas, and its side, in texels.
    tile_origin: vec2<f32>,
    tile_size: f32,
    guard_scale: f32,
    hemisphere: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> pass_params: DpsmHemisphereParams;
@group(1) @binding(0) var<uniform> caster: DpsmCasterParams;

struct ShadowVsOut {
    @builtin(position) clip: vec4<f32>,
    // Light-space position in the hemisphere's frame; its length is the radial distance.
    @location(0) local: vec3<f32>,
    // The hemisphere plane: geometry behind it is clipped by the rasterizer, exactly.
    @builtin(clip_distances) clip_distances: array<f32, 1>,
}

@vertex
fn vs_main(@location(0) position: vec4<f32>) -> ShadowVsOut {
    let world = (caster.model * vec4<f32>(position.xyz, 1.0)).xyz;
    let local = dpsm_to_hemisphere(
        dpsm_rotate_inverse(pass_params.orientation, world - pass_params.light_position),
        pass_params.hemisphere,
    );
    var out: ShadowVsOut;
    out.clip = dpsm_paraboloid_clip(local, pass_params.guard_scale);
    out.local = local;
    out.clip_distances[0] = local.z;
    return out;
}

// Exact radial depth: the ray along this texel's centre direction meets the triangle's plane.
// The interpolated `local` is always a point of that plane, so its screen derivatives span it;
// its own distance is only a fallback (for a degenerate quad or a ray grazing the plane).
struct ShadowFsIn {
    @builtin(position) clip: vec4<f32>,
    @location(0) local: vec3<f32>,
}

@fragment
fn fs_main(in: ShadowFsIn) -> @builtin(frag_depth) f32 {
    let n = cross(dpdx(in.local), dpdy(in.local));
    let uv = (in.clip.xy - pass_params.tile_origin) / pass_params.tile_size;
    let dir = dpsm_unproject(dpsm_tile_uv_to_q(uv, pass_params.guard_scale), DPSM_FRONT);
    let approx = length(in.local);
    var dist = approx;
    let den = dot(dir, n);
    if abs(den) > 1e-4 * length(n) {
        let t = dot(in.local, n) / den;
        // Any hit in front of the light: on a big triangle the interpolated point can lie
        // many times farther (or nearer) than the texel's own ray hit.
        if t > 0.0 {
            dist = t;
        }
    }
    return dpsm_radial_depth(dist, pass_params.range);
}
