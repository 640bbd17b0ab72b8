// dpsm paraboloid rasterization: the exact radial distance of a fragment of a paraboloid pass
// (shadow tiles and reflection probes). Fragment stage only.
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
    let uv = (frag_xy - tile_origin) / tile_size;
    let dir = dpsm_unproject(dpsm_tile_uv_to_q(uv, s), DPSM_FRONT);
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
