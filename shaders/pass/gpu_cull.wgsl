// dpsm GPU-driven culling (the instanced raster pass and the GPU-driven exact pass): one thread
// per (caster, map) tests the caster's world bounding sphere against the map's light range and
// hemisphere or spot cone (the twin of `reaches` in src/hemisphere.rs) and, where it reaches, lists the map for
// the caster and counts it into the caster's indirect draw arguments. The CPU then issues the
// draws, whatever the lights.
#import dpsm::projection
#import dpsm::hemisphere_params

// A caster's world bounds; radius < 0 for an unbounded caster (it reaches every map).
struct DpsmCullBounds {
    center: vec3<f32>,
    radius: f32,
}

struct DpsmCullInfo {
    maps: u32,
    casters: u32,
    // Words per caster in `args` (5: the indexed layout; a non-indexed draw reads the first 4).
    stride: u32,
    _pad: u32,
}

@group(0) @binding(0) var<storage, read> maps: array<DpsmHemisphereParams>;
@group(0) @binding(1) var<storage, read> bounds: array<DpsmCullBounds>;
@group(0) @binding(2) var<storage, read_write> instance_maps: array<u32>;
// Draw-indirect arguments, `stride` words per caster; word 1 is the instance count in both
// the indexed and the non-indexed layout.
@group(0) @binding(3) var<storage, read_write> args: array<atomic<u32>>;
@group(0) @binding(4) var<uniform> info: DpsmCullInfo;

// Whether bounds b can reach map m: within the range and not wholly outside its culling cone
// (for a point light's hemisphere, not wholly behind its plane).
fn dpsm_cull_reaches(b: DpsmCullBounds, m: DpsmHemisphereParams) -> bool {
    return dpsm_map_reaches(b.center, b.radius, m);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let id = gid.x + gid.y * groups.x * 64u;
    if info.maps == 0u || id >= info.maps * info.casters {
        return;
    }
    let caster = id / info.maps;
    let map = id - caster * info.maps;
    if dpsm_cull_reaches(bounds[caster], maps[map]) {
        let slot = atomicAdd(&args[caster * info.stride + 1u], 1u);
        instance_maps[caster * info.maps + slot] = map;
    }
}
