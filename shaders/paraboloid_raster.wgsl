// dpsm paraboloid rasterization: the exact radial distance of a fragment of a paraboloid pass
// (shadow tiles and reflection probes), and a masked caster's UV at the same hit. Fragment stage
// only.
#import dpsm::projection

// The ray along this fragment's texel-centre direction meets the triangle's plane. `local` is
// the interpolated position in the hemisphere's frame (metres), always a point of that plane,
// so its screen derivatives span it; its own length is only a fallback (a degenerate quad or a
// ray grazing the plane). `frag_xy` is the fragment position, `tile_origin` and `tile_size`
// the tile's top-left texel and side in the render target, `s` the tile scale.
fn dpsm_paraboloid_fragment_distance(
    local: vec3<f32>,
    frag_xy: vec2<f32>,
    tile_origin: vec2<f32>,
    tile_size: f32,
    s: f32,
) -> f32 {
    let n = cross(dpdx(local), dpdy(local));
    let dir = dpsm_paraboloid_fragment_ray(frag_xy, tile_origin, tile_size, s);
    var dist = length(local);
    let den = dot(dir, n);
    if abs(den) > 1e-4 * length(n) {
        let t = dot(local, n) / den;
        // Any hit in front of the light: on a big triangle the interpolated point can lie
        // many times farther (or nearer) than the texel's own ray hit.
        if t > 0.0 {
            dist = t;
        }
    }
    return dist;
}

// A masked caster's UV where this fragment's texel-centre ray meets its triangle, `dist` along
// it (dpsm_paraboloid_fragment_distance). The rasterizer interpolates `uv` and `local` with the
// same weights over the chord of the triangle's curved image, so the interpolated pair is a
// point of the triangle and its UV, but not the texel's own hit: on a big triangle the two lie
// centimetres apart, and the mask's holes would move with the chord. The UV is affine over
// the triangle's plane, so the screen derivatives of `local` and `uv` carry the UV from the
// interpolated point to the hit. `dir` is the ray (dpsm_paraboloid_fragment_ray). Where the
// ray has no hit in front of the light (dpsm_paraboloid_fragment_distance fell back on the
// interpolated length) the UV stays as interpolated.
fn dpsm_paraboloid_fragment_uv(local: vec3<f32>, uv: vec2<f32>, dir: vec3<f32>, dist: f32) -> vec2<f32> {
    let a = dpdx(local);
    let b = dpdy(local);
    let du = dpdx(uv);
    let dv = dpdy(uv);
    let n = cross(a, b);
    let den = dot(dir, n);
    let hit = abs(den) > 1e-4 * length(n) && dot(local, n) / den > 0.0;
    // The hit's offset from the interpolated point as x a + y b (least squares in the plane).
    let e = dir * dist - local;
    let aa = dot(a, a);
    let ab = dot(a, b);
    let bb = dot(b, b);
    let det = aa * bb - ab * ab;
    let x = (bb * dot(a, e) - ab * dot(b, e)) / det;
    let y = (aa * dot(b, e) - ab * dot(a, e)) / det;
    return select(uv, uv + x * du + y * dv, hit && det > 1e-6 * aa * bb);
}

// The unit direction of this fragment's texel-centre ray in the hemisphere's frame, as
// dpsm_paraboloid_fragment_distance takes it.
fn dpsm_paraboloid_fragment_ray(frag_xy: vec2<f32>, tile_origin: vec2<f32>, tile_size: f32, s: f32) -> vec3<f32> {
    return dpsm_unproject(dpsm_tile_uv_to_q((frag_xy - tile_origin) / tile_size, s), DPSM_FRONT);
}
