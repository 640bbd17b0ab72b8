// dpsm exact shadow pass: one instance per record of the setup pass
// (shaders/pass/exact_setup.wgsl), a four-vertex strip each: the covering quad of one
// (triangle, hemisphere) in atlas clip space, the triangle's bound snapped to the texel centres
// it holds (so it stays inside its tile).
// Each texel it covers keeps the triangle only if its own centre ray meets it, at the hit
// distance.
//
// vs_pulled is the GPU-driven update's vertex stage (ShadowMaps::render_gpu_driven): the setup
// moves into it, so nothing is counted on the CPU between the GPU's culling and the draw. An
// indexed indirect draw per caster (one multi-draw per geometry binding where the device has
// indirect first instances), an instance per map that the culling pass listed for it;
// each vertex pulls its triangle, bounds it in the map's tile as the
// setup does and emits its corner of the same quad (four vertices, six indices, per triangle).
// fs_main serves both.
#import dpsm::exact_coverage
#import dpsm::vertex_pull
#import dpsm::hemisphere_params

struct ExactRecordIn {
    @location(0) p01: vec4<f32>,
    @location(1) p2: vec4<f32>,
    @location(2) tile: vec4<f32>,
    @location(3) a: vec4<f32>,
    @location(4) b: vec4<f32>,
    @location(5) c: vec4<f32>,
}

struct ExactVsOut {
    @builtin(position) clip: vec4<f32>,
    // The triangle in the hemisphere's frame, relative to the light (metres).
    @location(0) @interpolate(flat) a: vec3<f32>,
    @location(1) @interpolate(flat) b: vec3<f32>,
    @location(2) @interpolate(flat) c: vec3<f32>,
    // The tile's top-left texel, side (texels) and scale s.
    @location(3) @interpolate(flat) tile: vec4<f32>,
    @location(4) @interpolate(flat) range: f32,
}

@vertex
fn vs_main(@builtin(vertex_index) corner: u32, r: ExactRecordIn) -> ExactVsOut {
    var out: ExactVsOut;
    // A four-vertex strip over the box: (lo.x, lo.y), (hi.x, lo.y), (lo.x, hi.y), (hi.x, hi.y);
    // for a covering strip (c.w = 1, dpsm_exact_strip) its four corners.
    var p = vec2<f32>(select(r.p01.x, r.p01.z, (corner & 1u) == 1u), select(r.p01.y, r.p01.w, corner >= 2u));
    if r.c.w > 0.5 {
        let strip = array<vec2<f32>, 4>(r.p01.xy, r.p01.zw, vec2<f32>(r.a.w, r.b.w), vec2<f32>(r.p2.y, r.tile.w));
        p = strip[min(corner, 3u)];
    }
    out.clip = vec4<f32>(p, r.p2.x, 1.0);
    out.a = r.a.xyz;
    out.b = r.b.xyz;
    out.c = r.c.xyz;
    out.tile = vec4<f32>(r.tile.xy, r.p2.zw);
    out.range = r.tile.z;
    return out;
}

// What vs_pulled reads besides the casters' geometry (group 2, dpsm::vertex_pull): the maps of
// the update, the culling pass's instance lists (`maps` entries per caster, filled from the
// caster's index times `maps`) and every caster's parameters.
struct DpsmPulledInfo {
    maps: u32,
    atlas_size: f32,
    _pad0: u32,
    _pad1: u32,
}

// Where a draw's instance list starts: 0 where the draws' first_instance carries it (one
// multi-draw per geometry binding), else the caster's index times `maps` (a draw per caster).
struct DpsmPulledDraw {
    base: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<storage, read> pulled_maps: array<DpsmHemisphereParams>;
@group(0) @binding(1) var<storage, read> instance_maps: array<u32>;
@group(0) @binding(2) var<uniform> pulled: DpsmPulledInfo;
@group(0) @binding(3) var<storage, read> pulled_casters: array<DpsmPullParams>;
@group(1) @binding(0) var<uniform> pulled_draw: DpsmPulledDraw;

// Corner k of triangle `tri` of the caster being pulled, relative to map m's light in its
// hemisphere's frame (metres).
fn pulled_local(pull: DpsmPullParams, m: DpsmHemisphereParams, tri: u32, k: u32) -> vec3<f32> {
    let world = dpsm_pull_position(pull, dpsm_pull_vertex(pull, tri, k));
    return dpsm_to_hemisphere(dpsm_rotate_inverse(m.orientation, world - m.light_position), m.hemisphere);
}

@vertex
fn vs_pulled(@builtin(vertex_index) v: u32, @builtin(instance_index) instance: u32) -> ExactVsOut {
    var out: ExactVsOut;
    // Four vertices per triangle, corners numbered as vs_main's strip; the pass's index
    // buffer makes each quad two triangles of them (4k, 4k+1, 4k+2; 4k+2, 4k+1, 4k+3), so the
    // vertex cache can shade each corner once.
    let tri = v / 4u;
    let corner = v - 4u * tri;
    let entry = pulled_draw.base + instance;
    let pull = pulled_casters[entry / pulled.maps];
    let m = pulled_maps[instance_maps[entry]];
    let a = pulled_local(pull, m, tri, 0u);
    let b = pulled_local(pull, m, tri, 1u);
    let c = pulled_local(pull, m, tri, 2u);
    let s = m.guard_scale;
    let bx = dpsm_exact_texel_bound(a, b, c, s, m.tile_size, m.range);
    if bx.x > bx.z || dpsm_pull_faces_away(pull.cull_sign, a, b, c) {
        // No texel centre, or a face the caster does not cast from: all four corners land on
        // one point outside the atlas.
        out.clip = vec4<f32>(-2.0, -2.0, 0.5, 1.0);
        return out;
    }
    // As the setup places its records.
    let lo = dpsm_exact_atlas_clip(bx.xy, m.tile_origin, m.tile_size, s, pulled.atlas_size);
    let hi = dpsm_exact_atlas_clip(bx.zw, m.tile_origin, m.tile_size, s, pulled.atlas_size);
    var p = vec2<f32>(select(lo.x, hi.x, (corner & 1u) == 1u), select(lo.y, hi.y, corner >= 2u));
    // A triangle small enough for the quick bound, or in front, draws its covering strip where
    // that is smaller (dpsm_exact_strip; a triangle's corner 3 repeats corner 2, so the quad's
    // second triangle is empty).
    let small = dpsm_exact_quick_bound(a, b, c, s, dpsm_exact_margin(s, m.tile_size), m.range).state == DPSM_EXACT_DONE;
    let strip = dpsm_exact_strip(a, b, c, s, m.tile_size, bx, small);
    if strip.kind != DPSM_STRIP_BOX {
        let corners = array<vec2<f32>, 4>(strip.p0, strip.p1, strip.p2, strip.p3);
        p = dpsm_exact_atlas_clip(corners[min(corner, 3u)], m.tile_origin, m.tile_size, s, pulled.atlas_size);
    }
    out.clip = vec4<f32>(p, dpsm_exact_depth_floor(a, b, c, m.range), 1.0);
    out.a = a;
    out.b = b;
    out.c = c;
    out.tile = vec4<f32>(m.tile_origin, m.tile_size, s);
    out.range = m.range;
    return out;
}

// Where the device has SHADER_EARLY_DEPTH_TEST, the pass declares
// `@early_depth_test(greater_equal)` here (src/exact/mode.rs, early_depth): the fragment's
// depth is never nearer than its quad's, so a fragment whose quad is already behind the atlas
// can be dropped before it runs.
@fragment
fn fs_main(in: ExactVsOut) -> @builtin(frag_depth) f32 {
    // A covering triangle may reach past its tile: those texels are another map's.
    let local = in.clip.xy - in.tile.xy;
    if any(local < vec2<f32>(0.0)) || any(local >= vec2<f32>(in.tile.z)) {
        discard;
    }
    let depth = dpsm_texel_depth(in.clip.xy, in.tile, in.a, in.b, in.c, in.range);
    if depth < 0.0 {
        discard;
    }
    return depth;
}
