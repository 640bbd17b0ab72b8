// dpsm shadow pass: depth-only rendering of casters into one hemisphere tile of the atlas.
enable clip_distances;
#import dpsm::projection
#import dpsm::paraboloid_raster
#import dpsm::caster
#import dpsm::hemisphere_params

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
    return shadow_vertex(position);
}

// The vertex stage's work, apart from its entry point so that a variant of this pass (the
// bench's, which tries other depth stages) runs the same transform.
fn shadow_vertex(position: vec4<f32>) -> ShadowVsOut {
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

struct ShadowFsIn {
    @builtin(position) clip: vec4<f32>,
    @location(0) local: vec3<f32>,
}

// Exact radial depth (shaders/paraboloid_raster.wgsl), not the interpolated distance.
@fragment
fn fs_main(in: ShadowFsIn) -> @builtin(frag_depth) f32 {
    let dist = dpsm_paraboloid_fragment_distance(
        in.local,
        in.clip.xy,
        pass_params.tile_origin,
        pass_params.tile_size,
        pass_params.guard_scale,
    );
    return dpsm_radial_depth(dist, pass_params.range);
}

// A masked caster (dpsm::caster): the same vertex stage passing its UV and cutoff on, and the
// mask test before the same depth.
struct ShadowMaskedVsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) local: vec3<f32>,
    @location(4) uv: vec2<f32>,
    @location(5) @interpolate(flat) cutoff: f32,
    @builtin(clip_distances) clip_distances: array<f32, 1>,
}

@vertex
fn vs_masked(@location(0) position: vec4<f32>, @location(4) uv: vec2<f32>) -> ShadowMaskedVsOut {
    let o = shadow_vertex(position);
    return ShadowMaskedVsOut(o.clip, o.local, uv, caster.cutoff, o.clip_distances);
}

struct ShadowMaskedFsIn {
    @builtin(position) clip: vec4<f32>,
    @location(0) local: vec3<f32>,
    @location(4) uv: vec2<f32>,
    @location(5) @interpolate(flat) cutoff: f32,
}

// The mask is read at the texel ray's own hit (dpsm_paraboloid_fragment_uv), as the depth is.
@fragment
fn fs_masked(in: ShadowMaskedFsIn) -> @builtin(frag_depth) f32 {
    let p = pass_params;
    let dist = dpsm_paraboloid_fragment_distance(in.local, in.clip.xy, p.tile_origin, p.tile_size, p.guard_scale);
    let dir = dpsm_paraboloid_fragment_ray(in.clip.xy, p.tile_origin, p.tile_size, p.guard_scale);
    let at = dpsm_paraboloid_fragment_uv(in.local, in.uv, dir, dist);
    dpsm_caster_mask_discard(at, in.uv, in.cutoff);
    return dpsm_radial_depth(dist, p.range);
}
