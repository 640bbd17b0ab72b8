// dpsm forward lighting, an exact probe pass: the scene into one hemisphere of a paraboloid
// probe, each texel shading the point its own centre ray meets. The vertex shader pulls each
// triangle (three Vertex records of the draw's buffers), bounds its image in the target with
// dpsm_exact_bound and covers the bound; the fragment shader meets the triangle with its
// texel's ray (dpsm_ray_triangle), interpolates world position, normal and uv at the hit with
// the ray's barycentric weights (not the rasterizer's screen-linear ones, which are wrong
// under the paraboloid), shades and writes the hit's radial depth. Joined after lighting.wgsl
// and exact_coverage.wgsl.

// Where the draw's triangles are in the bound buffers (words of 4 bytes).
struct ProbePull {
    // First index of the draw's range in `index_words`.
    first: u32,
    triangles: u32,
    base_vertex: i32,
    // First word of the draw's vertex slice in `vertex_words`.
    vertex_word: u32,
}

@group(4) @binding(0) var<uniform> pull: ProbePull;
@group(4) @binding(1) var<storage, read> vertex_words: array<f32>;
@group(4) @binding(2) var<storage, read> index_words: array<u32>;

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
}

@vertex
fn vs_probe_exact(@builtin(vertex_index) vertex: u32) -> ExactProbeOut {
    let tri = vertex / 3u;
    let corner = vertex % 3u;
    let view = frame.probe_view;
    var world: array<vec3<f32>, 3>;
    var normal: array<vec3<f32>, 3>;
    var uv: array<vec2<f32>, 3>;
    var local: array<vec3<f32>, 3>;
    for (var k = 0u; k < 3u; k++) {
        let v = u32(i32(index_words[pull.first + 3u * tri + k]) + pull.base_vertex);
        let w = pull.vertex_word + v * PROBE_VERTEX_WORDS;
        let p = vec3<f32>(vertex_words[w], vertex_words[w + 1u], vertex_words[w + 2u]);
        let n = vec3<f32>(vertex_words[w + 3u], vertex_words[w + 4u], vertex_words[w + 5u]);
        uv[k] = vec2<f32>(vertex_words[w + 6u], vertex_words[w + 7u]);
        world[k] = (object.model * vec4<f32>(p, 1.0)).xyz;
        normal[k] = (object.normal_matrix * vec4<f32>(n, 0.0)).xyz;
        local[k] = dpsm_probe_local(view, world[k]);
    }
    let s = view.guard_scale;
    let texel = 2.0 * s / view.size;
    let raw = dpsm_exact_bound(local[0], local[1], local[2], s, 1e-3 * texel, view.range);
    // Snapped inwards to the texel centres the bound holds, as the shadow pass's setup does.
    let first = ceil((raw.xy + s) / texel - 0.5);
    let last = min(floor((raw.zw + s) / texel - 0.5), vec2<f32>(view.size - 1.0));
    var out: ExactProbeOut;
    out.wa = world[0];
    out.wb = world[1];
    out.wc = world[2];
    out.na = normal[0];
    out.nb = normal[1];
    out.nc = normal[2];
    out.uv_ab = vec4<f32>(uv[0], uv[1]);
    out.uv_c = uv[2];
    if raw.x > raw.z || any(first > last) {
        // Nothing to draw: a point outside the clip volume.
        out.clip = vec4<f32>(8.0, 8.0, 0.5, 1.0);
        return out;
    }
    let slack = texel / 64.0;
    let lo = (first + 0.5) * texel - s - slack;
    let hi = (last + 0.5) * texel - s + slack;
    // A triangle holding the box: its corner and twice its width and height along the axes.
    var c = lo;
    if corner == 1u {
        c = vec2<f32>(2.0 * hi.x - lo.x, lo.y);
    } else if corner == 2u {
        c = vec2<f32>(lo.x, 2.0 * hi.y - lo.y);
    }
    out.clip = vec4<f32>(c / s, 0.5, 1.0);
    return out;
}

struct ExactProbeFsOut {
    @location(0) color: vec4<f32>,
    @builtin(frag_depth) depth: f32,
}

@fragment
fn fs_probe_exact(in: ExactProbeOut) -> ExactProbeFsOut {
    let view = frame.probe_view;
    let q = dpsm_tile_uv_to_q(in.clip.xy / view.size, view.guard_scale);
    // The texel's ray in world space: undo the hemisphere's half turn (its own inverse) and
    // the probe's rotation.
    let dir = dpsm_rotate(view.orientation, dpsm_to_hemisphere(dpsm_unproject(q, DPSM_FRONT), view.target_index));
    let a = in.wa - view.position;
    let b = in.wb - view.position;
    let c = in.wc - view.position;
    let t = dpsm_ray_triangle(dir, a, b, c);
    // The ray meets the triangle's plane at the barycentric weights (e0, e1, e2) / sum, also
    // outside the triangle, so shading's derivatives stay smooth across its edges.
    let e = vec3<f32>(dot(dir, cross(b, c)), dot(dir, cross(c, a)), dot(dir, cross(a, b)));
    let sum = e.x + e.y + e.z;
    let w = e / select(sum, 1e-20, abs(sum) < 1e-20);
    var lit: LitVsOut;
    lit.clip = in.clip;
    lit.world = w.x * in.wa + w.y * in.wb + w.z * in.wc;
    lit.normal = w.x * in.na + w.y * in.nb + w.z * in.nc;
    lit.uv = w.x * in.uv_ab.xy + w.y * in.uv_ab.zw + w.z * in.uv_c;
    var out: ExactProbeFsOut;
    out.color = vec4<f32>(shade(lit, view.position), 1.0);
    if t < 0.0 {
        discard;
    }
    out.depth = dpsm_radial_depth(t, view.range);
    return out;
}
