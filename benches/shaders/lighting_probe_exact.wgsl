// dpsm forward lighting, an exact probe pass: the scene into one hemisphere of a paraboloid
// probe, each texel shading the point its own centre ray meets. The vertex shader pulls each
// triangle (three Vertex records of the draw's buffers) and places its covering triangle with
// dpsm_probe_exact_cover; the fragment shaders take dpsm_probe_exact_hit's weights to
// interpolate world position, normal and uv at the hit (not the rasterizer's screen-linear
// weights, which are wrong under the paraboloid). Two passes over the same covers:
// fs_probe_exact_winner writes, for each texel, the id of the triangle whose hit is nearest
// (depth-tested on the hit's depth, the mask applied); fs_probe_exact then shades only the
// fragment of that triangle and discards every other before its lights, so each texel is shaded
// once however many covers overlap it. Composed after lighting.wgsl.
#import dpsm::probe_exact

// Where the draw's triangles are in the bound buffers (words of 4 bytes).
struct ProbePull {
    // First index of the draw's range in `index_words`.
    first: u32,
    triangles: u32,
    base_vertex: i32,
    // First word of the draw's vertex slice in `vertex_words`.
    vertex_word: u32,
    // The id of the draw's first triangle in the winner pass (1 up; 0 is "no triangle").
    first_id: u32,
}

@group(4) @binding(0) var<uniform> pull: ProbePull;
@group(4) @binding(1) var<storage, read> vertex_words: array<f32>;
@group(4) @binding(2) var<storage, read> index_words: array<u32>;
// The winner pass's ids (fs_probe_exact only; the winner pass renders into it).
@group(4) @binding(3) var probe_winners: texture_2d<u32>;

// Words per Vertex record: position (3), normal (3), uv (2).
const PROBE_VERTEX_WORDS: u32 = 8u;

struct ExactProbeOut {
    @builtin(position) clip: vec4<f32>,
    // The triangle's world positions, world normals and uvs.
    @location(0) @interpolate(flat) wa: vec3<f32>,
    @location(1) @interpolate(flat) wb: vec3<f32>,
    @location(2) @interpolate(flat) wc: vec3<f32>,
    @location(3) @interpolate(flat) na: vec3<f32>,
    @location(4) @interpolate(flat) nb: vec3<f32>,
    @location(5) @interpolate(flat) nc: vec3<f32>,
    @location(6) @interpolate(flat) uv_ab: vec4<f32>,
    @location(7) @interpolate(flat) uv_c: vec2<f32>,
    // The triangle's id (ProbePull::first_id plus its index in the draw).
    @location(8) @interpolate(flat) id: u32,
}

@vertex
fn vs_probe_exact(@builtin(vertex_index) vertex: u32) -> ExactProbeOut {
    let tri = vertex / 3u;
    var world: array<vec3<f32>, 3>;
    var normal: array<vec3<f32>, 3>;
    var uv: array<vec2<f32>, 3>;
    for (var k = 0u; k < 3u; k++) {
        let v = u32(i32(index_words[pull.first + 3u * tri + k]) + pull.base_vertex);
        let w = pull.vertex_word + v * PROBE_VERTEX_WORDS;
        let p = vec3<f32>(vertex_words[w], vertex_words[w + 1u], vertex_words[w + 2u]);
        let n = vec3<f32>(vertex_words[w + 3u], vertex_words[w + 4u], vertex_words[w + 5u]);
        uv[k] = vec2<f32>(vertex_words[w + 6u], vertex_words[w + 7u]);
        world[k] = (object.model * vec4<f32>(p, 1.0)).xyz;
        normal[k] = (object.normal_matrix * vec4<f32>(n, 0.0)).xyz;
    }
    var out: ExactProbeOut;
    out.clip = dpsm_probe_exact_cover(frame.probe_view, world[0], world[1], world[2], vertex % 3u);
    out.wa = world[0];
    out.wb = world[1];
    out.wc = world[2];
    out.na = normal[0];
    out.nb = normal[1];
    out.nc = normal[2];
    out.uv_ab = vec4<f32>(uv[0], uv[1]);
    out.uv_c = uv[2];
    out.id = pull.first_id + tri;
    return out;
}

// The shading inputs at the point where this fragment's texel ray meets the triangle's plane.
fn exact_probe_surface(in: ExactProbeOut, w: vec3<f32>) -> LitVsOut {
    var lit: LitVsOut;
    lit.clip = in.clip;
    lit.world = w.x * in.wa + w.y * in.wb + w.z * in.wc;
    lit.normal = w.x * in.na + w.y * in.nb + w.z * in.nc;
    lit.uv = w.x * in.uv_ab.xy + w.y * in.uv_ab.zw + w.z * in.uv_c;
    return lit;
}

struct ExactProbeWinnerOut {
    @location(0) id: u32,
    @builtin(frag_depth) depth: f32,
}

// The winner pass: the triangle's id where its ray hit is the texel's nearest (the depth test
// on the hit's depth keeps the nearest; of equal depths the first drawn) and its material's
// mask keeps the hit.
@fragment
fn fs_probe_exact_winner(in: ExactProbeOut) -> ExactProbeWinnerOut {
    let hit = dpsm_probe_exact_hit(frame.probe_view, in.clip.xy, in.wa, in.wb, in.wc);
    let lit = exact_probe_surface(in, hit.weights);
    // Sampled before the discard, so that its derivatives stay in uniform control flow.
    let base = textureSample(base_color_texture, base_color_sampler, lit.uv);
    if !hit.hit || base.a < object.alpha_cutoff {
        discard;
    }
    var out: ExactProbeWinnerOut;
    out.id = in.id;
    out.depth = hit.depth;
    return out;
}

struct ExactProbeFsOut {
    @location(0) color: vec4<f32>,
    @builtin(frag_depth) depth: f32,
}

// The shading pass: the winner's fragment of each texel shades (its lights and shadows); every
// other discards first. The texture sample comes before the discard so that its derivatives
// stay in uniform control flow; the geometric normal is the triangle's own.
@fragment
fn fs_probe_exact(in: ExactProbeOut) -> ExactProbeFsOut {
    let view = frame.probe_view;
    let hit = dpsm_probe_exact_hit(view, in.clip.xy, in.wa, in.wb, in.wc);
    let lit = exact_probe_surface(in, hit.weights);
    let base = textureSample(base_color_texture, base_color_sampler, lit.uv);
    if textureLoad(probe_winners, vec2<u32>(in.clip.xy), 0).x != in.id {
        discard;
    }
    var out: ExactProbeFsOut;
    out.color = vec4<f32>(shade_surface(lit, view.position, base.rgb, cross(in.wb - in.wa, in.wc - in.wa)), 1.0);
    out.depth = hit.depth;
    return out;
}
