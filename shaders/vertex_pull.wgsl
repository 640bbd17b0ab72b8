// dpsm vertex pulling: a caster's triangle read from its own vertex and index buffers, bound as
// read-only storage (words of 4 bytes). DpsmPullParams is GpuPullParams in src/pull.rs.

struct DpsmPullParams {
    model: mat4x4<f32>,
    // First element of the caster's range: an index (relative to the bound index words) or,
    // non-indexed, a vertex (relative to vertex_word).
    first: u32,
    triangles: u32,
    // 0 non-indexed, 1 Uint16, 2 Uint32.
    index_format: u32,
    base_vertex: i32,
    // The first vertex's position, in words of the bound vertex buffer, and the stride in words.
    vertex_word: u32,
    stride_words: u32,
    // 0 Float32x3, 1 Float32x4, 2 Float16x4 (w ignored).
    position_format: u32,
    // Which triangles cast (dpsm::Faces): 0 all; +1 or -1 skips a triangle whose corners a, b, c
    // relative to the light have cull_sign * dot(a, cross(b, c)) > 0 (dpsm_pull_faces_away).
    cull_sign: i32,
    // The caster's world bounding sphere: centre, radius (< 0 for an unbounded caster), which
    // the GPU-driven setup culls each (caster, map) pair by.
    bounds: vec4<f32>,
    // A masked caster's UVs (dpsm::AlphaMask): the first vertex's UV in words of the bound UV
    // buffer, the stride in words, the format (0 no mask, 1 Float32x2, 2 Float16x2, 3
    // Unorm16x2) and the cutoff.
    uv_word: u32,
    uv_stride_words: u32,
    uv_format: u32,
    cutoff: f32,
}

// Each function takes the caster being pulled as a value (the setup reads it from its array
// of casters, the GPU-driven vertex stage from the update's), so no pass depends on a global
// that another must have set. (On lavapipe this measured the same as the private variable it
// replaced.)
@group(2) @binding(0) var<storage, read> dpsm_vertex_words: array<u32>;
@group(2) @binding(1) var<storage, read> dpsm_index_words: array<u32>;
// A masked caster's UV buffer (the vertex buffer again for an opaque one); read only by
// dpsm_pull_uv, so a pass that pulls no UVs need not bind it.
@group(2) @binding(2) var<storage, read> dpsm_uv_words: array<u32>;

// The vertex of corner `corner` (0..3) of triangle `tri` of the caster's range. Written
// without branches: one word load serves both index formats (a compute or vertex lane of a
// CPU rasterizer runs every branch that any lane takes); a non-indexed caster's load reads a
// word it does not use (the bound index buffer is never empty).
fn dpsm_pull_vertex(p: DpsmPullParams, tri: u32, corner: u32) -> u32 {
    let e = p.first + 3u * tri + corner;
    let short = p.index_format == 1u;
    let word = dpsm_index_words[select(e, e / 2u, short)];
    let index = select(word, select(word & 0xffffu, word >> 16u, (e & 1u) == 1u), short);
    return select(e, u32(i32(index) + p.base_vertex), p.index_format != 0u);
}

// The world position of vertex `v` (model matrix applied). Branch-free as dpsm_pull_vertex: a
// Float16x4 position reads its two words of the three loaded (the third may lie past the
// buffer's end, where the bounds check reads a word that is not used).
fn dpsm_pull_position(p: DpsmPullParams, v: u32) -> vec3<f32> {
    let w = p.vertex_word + v * p.stride_words;
    let w0 = dpsm_vertex_words[w];
    let w1 = dpsm_vertex_words[w + 1u];
    let w2 = dpsm_vertex_words[w + 2u];
    let half = vec3<f32>(unpack2x16float(w0), unpack2x16float(w1).x);
    let full = vec3<f32>(bitcast<f32>(w0), bitcast<f32>(w1), bitcast<f32>(w2));
    let local = select(full, half, p.position_format == 2u);
    return (p.model * vec4<f32>(local, 1.0)).xyz;
}

// Whether a caster of cull sign `cull_sign` (DpsmPullParams) casts only from faces that face
// the light and the triangle with corners
// a, b, c (relative to the light, in any rotated frame) faces away from it. A triangle whose
// plane passes within rounding of the light (|det| under 2^-16 of |a| |b| |c|) is kept: it is
// seen edge-on, and keeping a face is never wrong for a closed mesh's first hit, while dropping
// a light-facing one by rounding would open a hole.
fn dpsm_pull_faces_away(cull_sign: i32, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>) -> bool {
    let det = f32(cull_sign) * dot(a, cross(b, c));
    return det > 1.52587890625e-5 * length(a) * length(b) * length(c);
}

// The UV of vertex `v` of a masked caster (p.uv_format != 0). Branch-free as
// dpsm_pull_position: a 4-byte format reads the second word without using it.
fn dpsm_pull_uv(p: DpsmPullParams, v: u32) -> vec2<f32> {
    let w = p.uv_word + v * p.uv_stride_words;
    let w0 = dpsm_uv_words[w];
    let w1 = dpsm_uv_words[w + 1u];
    let full = vec2<f32>(bitcast<f32>(w0), bitcast<f32>(w1));
    let packed = select(unpack2x16float(w0), unpack2x16unorm(w0), p.uv_format == 3u);
    return select(full, packed, p.uv_format >= 2u);
}
