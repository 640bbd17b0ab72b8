// dpsm reflection probe views, exact coverage for paraboloid targets: what an engine's probe
// pass needs to shade every texel at the point its own centre ray meets (the shadow pass's exact
// coverage, shaders/exact_coverage.wgsl, applied to one probe hemisphere). The engine's vertex
// shader pulls each triangle's three world positions itself (a non-indexed draw of 3 ×
// triangles vertices) and places corner `vertex % 3` with dpsm_probe_exact_cover; its fragment
// shader takes the flat positions to dpsm_probe_exact_hit, interpolates its attributes with the
// weights, shades, writes the depth and discards where the ray misses. Covers overlap, so a pass
// that shades every covered fragment shades each texel several times: the bench's renderer
// draws the covers twice, first writing each texel's nearest hit's triangle id, then shading
// only that triangle's fragment (benches/shaders/lighting_probe_exact.wgsl).
#import dpsm::probe_view
#import dpsm::exact_coverage

// Clip position of corner `corner` (0..3) of a triangle that covers every texel of `view`'s
// paraboloid target whose ray can meet the triangle (a, b, c) (world positions, metres); a
// point outside the clip volume when none can.
fn dpsm_probe_exact_cover(view: DpsmProbeView, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, corner: u32) -> vec4<f32> {
    let s = view.guard_scale;
    let la = dpsm_probe_local(view, a);
    let lb = dpsm_probe_local(view, b);
    let lc = dpsm_probe_local(view, c);
    let bx = dpsm_exact_texel_bound(la, lb, lc, s, view.size, view.range);
    if bx.x > bx.z {
        return vec4<f32>(8.0, 8.0, 0.5, 1.0);
    }
    // A triangle small enough for the quick bound, or in front, takes the shadow pass's
    // covering triangle (its chord triangle pushed out by the edges' sagitta) where that is
    // smaller than the box's.
    if dpsm_exact_in_front(la, lb, lc) || dpsm_exact_quick_bound(la, lb, lc, s, dpsm_exact_margin(s, view.size), view.range).state == DPSM_EXACT_DONE {
        let cover = dpsm_exact_cover(la, lb, lc, s, view.size, bx);
        if cover.valid {
            let q = select(select(cover.p0, cover.p1, corner == 1u), cover.p2, corner >= 2u);
            return vec4<f32>(q / s, 0.5, 1.0);
        }
    }
    let lo = bx.xy;
    let hi = bx.zw;
    // Else the right triangle through the box's corner and its images through the far corner
    // along each axis (twice the box's area).
    var p = lo;
    if corner == 1u {
        p = vec2<f32>(2.0 * hi.x - lo.x, lo.y);
    } else if corner == 2u {
        p = vec2<f32>(lo.x, 2.0 * hi.y - lo.y);
    }
    return vec4<f32>(p / s, 0.5, 1.0);
}

struct DpsmProbeHit {
    // Weights of a, b, c at the point where the texel's ray meets the triangle's plane (also
    // outside the triangle, so attributes interpolated with them stay smooth for derivatives).
    weights: vec3<f32>,
    // Whether the ray meets the triangle itself: discard the fragment where it does not.
    hit: bool,
    // The hit's radial depth (`frag_depth`).
    depth: f32,
}

// The ray through this fragment's texel centre (`frag_xy`, the fragment position in the
// target) against the triangle (a, b, c) (world positions, metres).
fn dpsm_probe_exact_hit(view: DpsmProbeView, frag_xy: vec2<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>) -> DpsmProbeHit {
    let q = dpsm_tile_uv_to_q(frag_xy / view.size, view.guard_scale);
    // The texel's ray in world space: undo the hemisphere's half turn (its own inverse) and
    // the probe's rotation.
    let dir = dpsm_rotate(view.orientation, dpsm_to_hemisphere(dpsm_unproject(q, DPSM_FRONT), view.target_index));
    let pa = a - view.position;
    let pb = b - view.position;
    let pc = c - view.position;
    let t = dpsm_ray_triangle(dir, pa, pb, pc);
    let e = vec3<f32>(dot(dir, cross(pb, pc)), dot(dir, cross(pc, pa)), dot(dir, cross(pa, pb)));
    let sum = e.x + e.y + e.z;
    var out: DpsmProbeHit;
    out.weights = e / select(sum, 1e-20, abs(sum) < 1e-20);
    out.hit = t >= 0.0;
    out.depth = dpsm_radial_depth(max(t, 0.0), view.range);
    return out;
}
