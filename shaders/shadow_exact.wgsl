// dpsm exact shadow pass: one instance per record of the setup pass (exact_setup.wgsl), a
// four-vertex strip each: the covering quad of one (triangle, hemisphere) in atlas clip space,
// the triangle's bound snapped to the texel centres it holds (so it stays inside its tile).
// Each texel it covers keeps the triangle only if its own centre ray meets it, at the hit
// distance.
#import dpsm::exact_coverage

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
    // A four-vertex strip over the box: (lo.x, lo.y), (hi.x, lo.y), (lo.x, hi.y), (hi.x, hi.y).
    let p = vec2<f32>(select(r.p01.x, r.p01.z, (corner & 1u) == 1u), select(r.p01.y, r.p01.w, corner >= 2u));
    out.clip = vec4<f32>(p, 0.5, 1.0);
    out.a = r.a.xyz;
    out.b = r.b.xyz;
    out.c = r.c.xyz;
    out.tile = vec4<f32>(r.tile.xy, r.p2.zw);
    out.range = r.tile.z;
    return out;
}

@fragment
fn fs_main(in: ExactVsOut) -> @builtin(frag_depth) f32 {
    let uv = (in.clip.xy - in.tile.xy) / in.tile.z;
    let dir = dpsm_unproject(dpsm_tile_uv_to_q(uv, in.tile.w), DPSM_FRONT);
    let t = dpsm_ray_triangle(dir, in.a, in.b, in.c);
    if t < 0.0 {
        discard;
    }
    return dpsm_radial_depth(t, in.range);
}
