// dpsm exact shadow passes, the part the per-tile and the instanced pass share. Joined after
// projection.wgsl, exact_coverage.wgsl, vertex_pull.wgsl and hemisphere_params.wgsl.

const DPSM_EXACT_NOTHING: f32 = 8.0;

struct ExactVsOut {
    // In the tile's own clip space (x, y = q / s); the instanced pass moves it into the atlas.
    @builtin(position) clip: vec4<f32>,
    // The triangle in the hemisphere's frame, relative to the light (metres).
    @location(0) @interpolate(flat) a: vec3<f32>,
    @location(1) @interpolate(flat) b: vec3<f32>,
    @location(2) @interpolate(flat) c: vec3<f32>,
    @location(3) @interpolate(flat) map: u32,
}

// Vertex `vertex` of the non-indexed exact draw: triangle vertex / 3, corner vertex % 3 of the
// triangle that covers its bound in map m's tile.
fn dpsm_exact_vertex(m: DpsmHemisphereParams, vertex: u32) -> ExactVsOut {
    let tri = vertex / 3u;
    let corner = vertex % 3u;
    var local: array<vec3<f32>, 3>;
    for (var k = 0u; k < 3u; k++) {
        let world = dpsm_pull_position(dpsm_pull_vertex(tri, k));
        local[k] = dpsm_to_hemisphere(dpsm_rotate_inverse(m.orientation, world - m.light_position), m.hemisphere);
    }
    let s = m.guard_scale;
    // The bound, snapped inwards to the texel centres it holds (one texel is 2s / tile_size
    // in q; centres at -s + (k + 1/2) texel): a triangle between centres draws nothing, and the
    // covering triangle reaches a sixty-fourth of a texel past the outermost centres, more than
    // the rasterizer's subpixel snapping (1/256 of a pixel) can move an edge.
    let texel = 2.0 * s / m.tile_size;
    let raw = dpsm_exact_bound(local[0], local[1], local[2], s, 1e-3 * texel, m.range);
    let first = ceil((raw.xy + s) / texel - 0.5);
    let last = min(floor((raw.zw + s) / texel - 0.5), vec2<f32>(m.tile_size - 1.0));
    let slack = texel / 64.0;
    var bx = vec4<f32>((first + 0.5) * texel - s - slack, (last + 0.5) * texel - s + slack);
    if raw.x > raw.z || any(first > last) {
        bx = DPSM_EXACT_EMPTY;
    }
    var out: ExactVsOut;
    out.a = local[0];
    out.b = local[1];
    out.c = local[2];
    out.map = 0u;
    if bx.x > bx.z {
        // Nothing to draw: a point outside the clip volume (covering corners have x, y in
        // [-1, 3], so the instanced pass can tell it apart).
        out.clip = vec4<f32>(DPSM_EXACT_NOTHING, DPSM_EXACT_NOTHING, 0.5, 1.0);
    } else {
        out.clip = vec4<f32>(dpsm_exact_cover_corner(bx, corner) / s, 0.5, 1.0);
    }
    return out;
}

// The depth of this fragment's texel: the hit of its centre ray, or discard.
fn dpsm_exact_fragment(m: DpsmHemisphereParams, in: ExactVsOut) -> f32 {
    let uv = (in.clip.xy - m.tile_origin) / m.tile_size;
    // The covering triangle reaches past the bound; the instanced pass has no scissor.
    if any(uv < vec2<f32>(0.0)) || any(uv > vec2<f32>(1.0)) {
        discard;
    }
    let dir = dpsm_unproject(dpsm_tile_uv_to_q(uv, m.guard_scale), DPSM_FRONT);
    let t = dpsm_ray_triangle(dir, in.a, in.b, in.c);
    if t < 0.0 {
        discard;
    }
    return dpsm_radial_depth(t, m.range);
}
