// dpsm instanced shadow pass: one draw per caster writes every hemisphere tile it reaches, an
// instance per (light, hemisphere). The vertex shader places the paraboloid image in the
// instance's tile of the whole-atlas viewport, and clips it to the tile's edges (four clip
// distances, linear in clip space, so exact) and at the hemisphere plane (the fifth).
enable clip_distances;
#import dpsm::projection
#import dpsm::paraboloid_raster
#import dpsm::caster
#import dpsm::hemisphere_params

struct DpsmAtlasInfo {
    // Atlas side, texels.
    size: f32,
    // Maps per caster in instance_maps, for vs_multi (the GPU-driven multi-draw).
    maps: u32,
    _pad1: f32,
    _pad2: f32,
}

@group(0) @binding(0) var<storage, read> maps: array<DpsmHemisphereParams>;
@group(0) @binding(1) var<uniform> atlas: DpsmAtlasInfo;
// Instance i of a caster draws map instance_maps[caster.base + i]: the CPU-culled pass lists
// its records in order (base 0, instances from the caster's first record); the GPU-driven
// pass's culling shader lists the maps each caster reaches (base = caster × maps).
@group(0) @binding(2) var<storage, read> instance_maps: array<u32>;
@group(1) @binding(0) var<uniform> caster: DpsmCasterParams;
// Every caster's parameters, for vs_multi: one multi-draw covers many casters, each draw's
// first instance is its list's start (caster × maps), so the caster is instance / maps.
@group(0) @binding(3) var<storage, read> multi_casters: array<DpsmCasterParams>;

struct InstancedVsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) local: vec3<f32>,
    @location(1) @interpolate(flat) map: u32,
    @builtin(clip_distances) clip_distances: array<f32, 5>,
}

@vertex
fn vs_main(@location(0) position: vec4<f32>, @builtin(instance_index) instance: u32) -> InstancedVsOut {
    return dpsm_instanced_vertex(position, caster.model, instance_maps[caster.base + instance]);
}

@vertex
fn vs_multi(@location(0) position: vec4<f32>, @builtin(instance_index) instance: u32) -> InstancedVsOut {
    return dpsm_instanced_vertex(position, multi_casters[instance / atlas.maps].model, instance_maps[instance]);
}

// The vertex `position` of a caster with `model` in map number `map`'s tile.
fn dpsm_instanced_vertex(position: vec4<f32>, model: mat4x4<f32>, map: u32) -> InstancedVsOut {
    let m = maps[map];
    let world = (model * vec4<f32>(position.xyz, 1.0)).xyz;
    let local = dpsm_to_hemisphere(dpsm_rotate_inverse(m.orientation, world - m.light_position), m.hemisphere);
    let c = dpsm_paraboloid_clip(local, m.guard_scale);
    // The tile's NDC square in the atlas's: texel tile_origin + uv * tile_size, uv from the
    // tile's own clip coordinates (u = 0.5 + 0.5 x/w, v = 0.5 - 0.5 y/w), all times w.
    let k = m.tile_size / atlas.size;
    var out: InstancedVsOut;
    out.clip = vec4<f32>(
        c.x * k + c.w * (2.0 * m.tile_origin.x / atlas.size + k - 1.0),
        c.y * k + c.w * (1.0 - 2.0 * m.tile_origin.y / atlas.size - k),
        c.z,
        c.w,
    );
    out.local = local;
    out.map = map;
    out.clip_distances[0] = local.z;
    out.clip_distances[1] = c.w - c.x;
    out.clip_distances[2] = c.w + c.x;
    out.clip_distances[3] = c.w - c.y;
    out.clip_distances[4] = c.w + c.y;
    return out;
}

struct InstancedFsIn {
    @builtin(position) clip: vec4<f32>,
    @location(0) local: vec3<f32>,
    @location(1) @interpolate(flat) map: u32,
}

@fragment
fn fs_main(in: InstancedFsIn) -> @builtin(frag_depth) f32 {
    let m = maps[in.map];
    let dist = dpsm_paraboloid_fragment_distance(in.local, in.clip.xy, m.tile_origin, m.tile_size, m.guard_scale);
    return dpsm_radial_depth(dist, m.range);
}

// A masked caster (dpsm::caster): the same vertex stages passing its UV and cutoff on, and the
// mask test before the same depth.
struct InstancedMaskedVsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) local: vec3<f32>,
    @location(1) @interpolate(flat) map: u32,
    @location(4) uv: vec2<f32>,
    @location(5) @interpolate(flat) cutoff: f32,
    @builtin(clip_distances) clip_distances: array<f32, 5>,
}

fn dpsm_instanced_masked(o: InstancedVsOut, uv: vec2<f32>, cutoff: f32) -> InstancedMaskedVsOut {
    return InstancedMaskedVsOut(o.clip, o.local, o.map, uv, cutoff, o.clip_distances);
}

@vertex
fn vs_masked(@location(0) position: vec4<f32>, @location(4) uv: vec2<f32>, @builtin(instance_index) instance: u32) -> InstancedMaskedVsOut {
    return dpsm_instanced_masked(
        dpsm_instanced_vertex(position, caster.model, instance_maps[caster.base + instance]),
        uv,
        caster.cutoff,
    );
}

@vertex
fn vs_multi_masked(@location(0) position: vec4<f32>, @location(4) uv: vec2<f32>, @builtin(instance_index) instance: u32) -> InstancedMaskedVsOut {
    let c = multi_casters[instance / atlas.maps];
    return dpsm_instanced_masked(dpsm_instanced_vertex(position, c.model, instance_maps[instance]), uv, c.cutoff);
}

struct InstancedMaskedFsIn {
    @builtin(position) clip: vec4<f32>,
    @location(0) local: vec3<f32>,
    @location(1) @interpolate(flat) map: u32,
    @location(4) uv: vec2<f32>,
    @location(5) @interpolate(flat) cutoff: f32,
}

// The mask is read at the texel ray's own hit (dpsm_paraboloid_fragment_uv), as the depth is.
@fragment
fn fs_masked(in: InstancedMaskedFsIn) -> @builtin(frag_depth) f32 {
    let m = maps[in.map];
    let dist = dpsm_paraboloid_fragment_distance(in.local, in.clip.xy, m.tile_origin, m.tile_size, m.guard_scale);
    let dir = dpsm_paraboloid_fragment_ray(in.clip.xy, m.tile_origin, m.tile_size, m.guard_scale);
    let at = dpsm_paraboloid_fragment_uv(in.local, in.uv, dir, dist);
    dpsm_caster_mask_discard(at, in.uv, in.cutoff);
    return dpsm_radial_depth(dist, m.range);
}
