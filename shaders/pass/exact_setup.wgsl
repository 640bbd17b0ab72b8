// dpsm exact coverage, setup: one compute thread per (triangle, hemisphere) pulls the triangle
// from its caster's buffers, moves it into the hemisphere's frame, bounds its image in the tile
// (shaders/exact_coverage.wgsl) and, unless the bound is empty, appends a record: the covering
// quad in atlas clip space and what the texel test needs. The depth pass then
// draws one instance per record (shaders/pass/shadow_exact.wgsl).
#import dpsm::exact_coverage
#import dpsm::vertex_pull
#import dpsm::hemisphere_params

// One record, read back as six Float32x4 instance attributes; DpsmExactRecord in src/pull.rs.
struct DpsmExactRecord {
    // The covering quad's lower and upper corners (atlas clip space, w = 1).
    p01: vec4<f32>,
    // zw: the tile's side in texels and its scale s.
    p2: vec4<f32>,
    // The tile's top-left texel; the light's range (metres).
    tile: vec4<f32>,
    // The triangle relative to the light, in the hemisphere's frame (metres).
    a: vec4<f32>,
    b: vec4<f32>,
    c: vec4<f32>,
}

// Draw-indirect arguments of one batch; the setup counts its records into instance_count.
struct DpsmDrawArgs {
    vertex_count: u32,
    instance_count: atomic<u32>,
    first_vertex: u32,
    first_instance: u32,
}

// One dispatch: caster (groups 1 and 2) against the `count` maps from `first` in `maps`, a
// thread per (triangle, map).
struct DpsmSetupJob {
    first: u32,
    batch: u32,
    count: u32,
    triangles: u32,
    atlas_size: f32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<storage, read> maps: array<DpsmHemisphereParams>;
@group(0) @binding(1) var<storage, read_write> records: array<DpsmExactRecord>;
@group(0) @binding(2) var<storage, read_write> args: array<DpsmDrawArgs>;
@group(3) @binding(0) var<uniform> job: DpsmSetupJob;
// The dispatch's caster (dpsm::vertex_pull pulls through its private copy).
@group(1) @binding(0) var<uniform> caster: DpsmPullParams;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let id = gid.x + gid.y * groups.x * 64u;
    let run = id / job.triangles;
    if run >= job.count {
        return;
    }
    dpsm_pull = caster;
    let tri = id - run * job.triangles;
    let m = maps[job.first + run];
    var local: array<vec3<f32>, 3>;
    for (var k = 0u; k < 3u; k++) {
        let world = dpsm_pull_position(dpsm_pull_vertex(tri, k));
        local[k] = dpsm_to_hemisphere(dpsm_rotate_inverse(m.orientation, world - m.light_position), m.hemisphere);
    }
    let s = m.guard_scale;
    let bx = dpsm_exact_texel_bound(local[0], local[1], local[2], s, m.tile_size, m.range);
    if bx.x > bx.z {
        return;
    }
    // Tile clip space (q / s) to atlas clip space: texel tile_origin + uv * tile_size.
    let k = m.tile_size / job.atlas_size;
    let offset = vec2<f32>(2.0 * m.tile_origin.x / job.atlas_size + k - 1.0, 1.0 - 2.0 * m.tile_origin.y / job.atlas_size - k);
    let lo = bx.xy / s * k + offset;
    let hi = bx.zw / s * k + offset;
    // The batch's records are packed in the order their threads arrive (the atlas does not
    // depend on it: the depth test keeps the nearest).
    let index = atomicAdd(&args[job.batch].instance_count, 1u);
    records[index] = DpsmExactRecord(
        vec4<f32>(lo, hi),
        vec4<f32>(0.0, 0.0, m.tile_size, s),
        vec4<f32>(m.tile_origin, m.range, 0.0),
        vec4<f32>(local[0], 0.0),
        vec4<f32>(local[1], 0.0),
        vec4<f32>(local[2], 0.0),
    );
}
