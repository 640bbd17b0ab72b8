// dpsm exact coverage: the conservative image bound of a triangle in a paraboloid tile and the
// per-texel ray test, the GPU twin of src/coverage.rs (see its docs for the derivation; the
// tolerances are the same).
#import dpsm::projection

const DPSM_EXACT_FLAT: f32 = 1e-7;
const DPSM_EXACT_ANTIPODE_VERTEX: f32 = 1e-6;
const DPSM_EXACT_ANTIPODE_EDGE: f32 = 1e-5;
const DPSM_EXACT_ARC: f32 = 1e-6;
const DPSM_EXACT_SHORT_ARC: f32 = 1e-7;
const DPSM_EXACT_CORNER: f32 = 1e-6;
const DPSM_F32_MAX: f32 = 3.40282347e38;
// (min.x, min.y, max.x, max.y) with min > max: nothing to draw.
const DPSM_EXACT_EMPTY: vec4<f32> = vec4<f32>(1.0, 1.0, -1.0, -1.0);

fn dpsm_exact_add(b: vec4<f32>, q: vec2<f32>) -> vec4<f32> {
    return vec4<f32>(min(b.xy, q), max(b.zw, q));
}

// d (on the great circle of a and b) lies on their minor arc.
fn dpsm_exact_on_arc(d: vec3<f32>, a: vec3<f32>, b: vec3<f32>) -> bool {
    let ab = dot(a, b) - DPSM_EXACT_ARC;
    return dot(d, a) >= ab && dot(d, b) >= ab;
}

// Adds the axis extremes of the image circle of the great circle through a and b that lie on
// their minor arc (tested on the sphere) and inside the square [-clip, clip]².
fn dpsm_exact_arc_extremes(bx: vec4<f32>, a: vec3<f32>, b: vec3<f32>, clip: f32) -> vec4<f32> {
    let n = cross(a, b);
    let len = length(n);
    var out = bx;
    if !(len > DPSM_EXACT_SHORT_ARC) {
        return out;
    }
    let m = select(n, -n, n.z < 0.0);
    if !(m.z > 1e-30 * len) {
        return out;
    }
    let yz = m.y * m.y + m.z * m.z;
    let xz = m.x * m.x + m.z * m.z;
    let x_hi = select(yz / (m.z * (len - m.x)), (m.x + len) / m.z, m.x >= 0.0);
    let x_lo = select(-yz / (m.z * (m.x + len)), (m.x - len) / m.z, m.x <= 0.0);
    let y_hi = select(xz / (m.z * (len - m.y)), (m.y + len) / m.z, m.y >= 0.0);
    let y_lo = select(-xz / (m.z * (m.y + len)), (m.y - len) / m.z, m.y <= 0.0);
    let c = m.xy / m.z;
    out = dpsm_exact_add_on_arc(out, vec2<f32>(x_hi, c.y), a, b, clip);
    out = dpsm_exact_add_on_arc(out, vec2<f32>(x_lo, c.y), a, b, clip);
    out = dpsm_exact_add_on_arc(out, vec2<f32>(c.x, y_hi), a, b, clip);
    return dpsm_exact_add_on_arc(out, vec2<f32>(c.x, y_lo), a, b, clip);
}

// Whether q lies in the square [-s, s]².
fn dpsm_exact_in_square(q: vec2<f32>, s: f32) -> bool {
    return abs(q.x) <= s && abs(q.y) <= s;
}

// bx with q added where q lies in the square [-clip, clip]² and its direction on the minor arc
// of a and b. (The bound's loops are written out, here and below, so no local array is indexed
// at run time: that would put it in scratch memory on most GPUs and on a SIMD CPU rasterizer.)
fn dpsm_exact_add_on_arc(bx: vec4<f32>, q: vec2<f32>, a: vec3<f32>, b: vec3<f32>, clip: f32) -> vec4<f32> {
    if dpsm_exact_in_square(q, clip) && dpsm_exact_on_arc(dpsm_unproject_finite_front(q), a, b) {
        return dpsm_exact_add(bx, q);
    }
    return bx;
}

// bx with the points where the image of the minor arc from a to b (unit directions, its great
// circle's unit normal n) crosses the tile side q · axis = x (|x| = s): on the sphere the side
// is the plane d · (axis - x z) = x, which meets the circle's plane on a line through at most
// two points of the sphere, kept where they lie on the arc and on the side.
fn dpsm_exact_side_crossing(bx: vec4<f32>, a: vec3<f32>, b: vec3<f32>, n: vec3<f32>, on_x: bool, x: f32, s: f32) -> vec4<f32> {
    let axis = select(vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(1.0, 0.0, 0.0), on_x);
    let g = axis - x * vec3<f32>(0.0, 0.0, 1.0);
    let line = cross(n, g);
    let len2 = dot(line, line);
    var out = bx;
    if !(len2 > 1e-12) {
        return out;
    }
    // The line's point nearest the origin, on both planes.
    let p0 = x * cross(line, n) / len2;
    let rest = 1.0 - dot(p0, p0);
    if !(rest >= 0.0) {
        return out;
    }
    let t = sqrt(rest / len2);
    for (var k = 0; k < 2; k++) {
        let d = p0 + select(-t, t, k == 0) * line;
        if 1.0 + d.z > DPSM_EXACT_ANTIPODE_VERTEX && dpsm_exact_on_arc(d, a, b) {
            let q = dpsm_project_unit_front(d);
            let along = select(q.x, q.y, on_x);
            if abs(along) <= s {
                // On the side itself (its own coordinate is x up to rounding).
                out = dpsm_exact_add(out, select(vec2<f32>(along, x), vec2<f32>(x, along), on_x));
            }
        }
    }
    return out;
}

// bx with the image of the arc from p to q clipped to the tile [-s, s]²: p's image and the
// arc's axis extremes where inside, and its crossings of the four sides.
fn dpsm_exact_clip_edge(bx: vec4<f32>, p: vec3<f32>, q: vec3<f32>, s: f32) -> vec4<f32> {
    var out = bx;
    let image = dpsm_project_unit_front(p);
    if dpsm_exact_in_square(image, s) {
        out = dpsm_exact_add(out, image);
    }
    out = dpsm_exact_arc_extremes(out, p, q, s);
    let n = cross(p, q);
    if !(length(n) > 0.0) {
        return out;
    }
    let u = normalize(n);
    out = dpsm_exact_side_crossing(out, p, q, u, true, s, s);
    out = dpsm_exact_side_crossing(out, p, q, u, true, -s, s);
    out = dpsm_exact_side_crossing(out, p, q, u, false, s, s);
    return dpsm_exact_side_crossing(out, p, q, u, false, -s, s);
}

// bx with the tile corner `corner` added where its direction lies in the cone of the triangle
// (ua, ub, uc), sg the sign of its determinant.
fn dpsm_exact_add_corner(bx: vec4<f32>, corner: vec2<f32>, ua: vec3<f32>, ub: vec3<f32>, uc: vec3<f32>, sg: f32) -> vec4<f32> {
    let d = dpsm_unproject_finite_front(corner);
    let e0 = dot(d, cross(ub, uc)) * sg;
    let e1 = dot(d, cross(uc, ua)) * sg;
    let e2 = dot(d, cross(ua, ub)) * sg;
    if e0 >= -DPSM_EXACT_CORNER && e1 >= -DPSM_EXACT_CORNER && e2 >= -DPSM_EXACT_CORNER {
        return dpsm_exact_add(bx, corner);
    }
    return bx;
}

// The box of the part of the image of the triangle (ua, ub, uc) (unit directions, sg the sign
// of its determinant) inside the tile [-s, s]², for an image that reaches past the tile or
// surrounds the antipode: its extremes are vertex images, arc extremes and side crossings
// inside the tile (dpsm_exact_clip_edge), or tile corners inside the triangle's cone. Empty
// (min > max) where the image misses the tile.
fn dpsm_exact_clip_to_tile(ua: vec3<f32>, ub: vec3<f32>, uc: vec3<f32>, sg: f32, s: f32) -> vec4<f32> {
    var bx = vec4<f32>(DPSM_F32_MAX, DPSM_F32_MAX, -DPSM_F32_MAX, -DPSM_F32_MAX);
    bx = dpsm_exact_clip_edge(bx, ua, ub, s);
    bx = dpsm_exact_clip_edge(bx, ub, uc, s);
    bx = dpsm_exact_clip_edge(bx, uc, ua, s);
    bx = dpsm_exact_add_corner(bx, vec2<f32>(-s, -s), ua, ub, uc, sg);
    bx = dpsm_exact_add_corner(bx, vec2<f32>(s, -s), ua, ub, uc, sg);
    bx = dpsm_exact_add_corner(bx, vec2<f32>(-s, s), ua, ub, uc, sg);
    return dpsm_exact_add_corner(bx, vec2<f32>(s, s), ua, ub, uc, sg);
}

// Whether the minor arc from p to q passes through (or grazes) the antipode, where its image
// runs off to infinity.
fn dpsm_exact_through_antipode(p: vec3<f32>, q: vec3<f32>) -> bool {
    let n = cross(p, q);
    return abs(n.z) <= DPSM_EXACT_ANTIPODE_EDGE * length(n) && dpsm_exact_on_arc(vec3<f32>(0.0, 0.0, -1.0), p, q);
}

// The conservative bound of the texels whose centre rays can meet the triangle (a, b, c):
// vertices relative to the light in the hemisphere's frame (metres), tile scale s, widening
// `margin` (q units), the light's range (metres). Clamped to the tile; DPSM_EXACT_EMPTY when
// the light sees the triangle edge-on, its plane lies beyond range, or it misses the tile.
fn dpsm_exact_bound(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, s: f32, margin: f32, range: f32) -> vec4<f32> {
    let quick = dpsm_exact_quick_bound(a, b, c, s, margin, range);
    if quick.state != DPSM_EXACT_GENERAL {
        return quick.bx;
    }
    return dpsm_exact_general_bound(a, b, c, s, margin, true);
}

// What dpsm_exact_quick_bound found.
const DPSM_EXACT_DONE: u32 = 0u;
const DPSM_EXACT_GENERAL: u32 = 1u;

struct DpsmQuickBound {
    // The bound (DPSM_EXACT_EMPTY for none) where state is DPSM_EXACT_DONE.
    bx: vec4<f32>,
    // DPSM_EXACT_GENERAL: the triangle is too large for the small bound; take
    // dpsm_exact_general_bound.
    state: u32,
}

// The cheap part of dpsm_exact_bound: the tests that find no bound (edge-on, beyond range,
// behind the tile) and the small triangle's bound, which is all most triangles need.
fn dpsm_exact_quick_bound(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, s: f32, margin: f32, range: f32) -> DpsmQuickBound {
    var out: DpsmQuickBound;
    out.bx = DPSM_EXACT_EMPTY;
    out.state = DPSM_EXACT_DONE;
    let normal = cross(b - a, c - a);
    let det = dot(a, cross(b, c));
    let nlen = length(normal);
    let scale = max(length(a), max(length(b), length(c)));
    if !(abs(det) > DPSM_EXACT_FLAT * nlen * scale) || abs(det) >= range * nlen {
        return out;
    }
    let ua = normalize(a);
    let ub = normalize(b);
    let uc = normalize(c);
    // All three in the cap around the antipode whose image lies outside the tile; for a
    // spot's zoomed tile (s < 1/sqrt(2)) that cap is more than a hemisphere and no longer
    // holds the triangle between its vertices, so the test stops at the hemisphere.
    let behind = min(-(2.0 * s * s - 1.0) / (2.0 * s * s + 1.0), 0.0);
    if ua.z < behind && ub.z < behind && uc.z < behind {
        return out;
    }
    let small = dpsm_exact_small_bound(ua, ub, uc);
    if small.valid {
        out.bx = dpsm_exact_finish(small.bx, s, margin);
    } else {
        out.state = DPSM_EXACT_GENERAL;
    }
    return out;
}

// The rest of dpsm_exact_bound, for a triangle that dpsm_exact_quick_bound found too large:
// the vertices' images and the edges' arc extremes, clipped to the tile where they reach past
// it or the image surrounds or reaches the antipode (dpsm_exact_clip_to_tile); the tile where
// a vertex lies at the antipode. With `clip` false the box is clamped to the tile instead (and
// is the tile where the image reaches the antipode): looser, and a much smaller function for a
// kernel that rarely needs the general bound (the setup's first stage).
fn dpsm_exact_general_bound(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, s: f32, margin: f32, clip: bool) -> vec4<f32> {
    let det = dot(a, cross(b, c));
    let ua = normalize(a);
    let ub = normalize(b);
    let uc = normalize(c);
    let tile = vec4<f32>(-s, -s, s, s);
    if 1.0 + ua.z <= DPSM_EXACT_ANTIPODE_VERTEX || 1.0 + ub.z <= DPSM_EXACT_ANTIPODE_VERTEX || 1.0 + uc.z <= DPSM_EXACT_ANTIPODE_VERTEX {
        return tile;
    }
    let sg = select(-1.0, 1.0, det > 0.0);
    let e0 = -cross(ub, uc).z * sg;
    let e1 = -cross(uc, ua).z * sg;
    let e2 = -cross(ua, ub).z * sg;
    let around = e0 > 0.0 && e1 > 0.0 && e2 > 0.0;
    if around || dpsm_exact_through_antipode(ua, ub) || dpsm_exact_through_antipode(ub, uc) || dpsm_exact_through_antipode(uc, ua) {
        if !clip {
            return tile;
        }
        return dpsm_exact_finish(dpsm_exact_clip_to_tile(ua, ub, uc, sg, s), s, margin);
    }
    var bx = vec4<f32>(DPSM_F32_MAX, DPSM_F32_MAX, -DPSM_F32_MAX, -DPSM_F32_MAX);
    bx = dpsm_exact_arc_extremes(dpsm_exact_add(bx, dpsm_project_unit_front(ua)), ua, ub, DPSM_F32_MAX);
    bx = dpsm_exact_arc_extremes(dpsm_exact_add(bx, dpsm_project_unit_front(ub)), ub, uc, DPSM_F32_MAX);
    bx = dpsm_exact_arc_extremes(dpsm_exact_add(bx, dpsm_project_unit_front(uc)), uc, ua, DPSM_F32_MAX);
    // An image that reaches past the tile: bound its part inside instead of clamping.
    if clip && !(dpsm_exact_in_square(bx.xy, s) && dpsm_exact_in_square(bx.zw, s)) {
        bx = dpsm_exact_clip_to_tile(ua, ub, uc, sg, s);
    }
    return dpsm_exact_finish(bx, s, margin);
}

// bx widened by margin and clamped to the tile; DPSM_EXACT_EMPTY if nothing is left.
fn dpsm_exact_finish(bx: vec4<f32>, s: f32, margin: f32) -> vec4<f32> {
    let out = vec4<f32>(max(bx.xy - margin, vec2<f32>(-s)), min(bx.zw + margin, vec2<f32>(s)));
    if out.x > out.z || out.y > out.w {
        return DPSM_EXACT_EMPTY;
    }
    return out;
}

struct DpsmSmallBound {
    bx: vec4<f32>,
    valid: bool,
}

// The cheap bound of a small triangle: its vertex box widened by its edges' sagitta, cut by the
// image disk of its bounding cap (see small_bound in src/coverage.rs); valid = false when the
// triangle is not small enough for it.
fn dpsm_exact_small_bound(ua: vec3<f32>, ub: vec3<f32>, uc: vec3<f32>) -> DpsmSmallBound {
    var out: DpsmSmallBound;
    out.valid = false;
    let sum = ua + ub + uc;
    let sum_len = length(sum);
    if !(sum_len > 1e-3) {
        return out;
    }
    let centre = sum / sum_len;
    let cos_a = min(min(dot(centre, ua), dot(centre, ub)), min(dot(centre, uc), 1.0));
    let sin_a = sqrt(max(1.0 - cos_a * cos_a, 0.0));
    let ct = centre.z;
    let st = length(centre.xy);
    let cos_far = ct * cos_a - st * sin_a;
    let sin_far = st * cos_a + ct * sin_a;
    if !(cos_a > 0.0 && 1.0 + cos_far > 1e-3) {
        return out;
    }
    let r_far = sin_far / (1.0 + cos_far);
    if !(1.57079633 * sin_a * (1.0 + r_far * r_far) < 1.0) {
        return out;
    }
    let cos_near = ct * cos_a + st * sin_a;
    let sin_near = st * cos_a - ct * sin_a;
    let r_near = sin_near / (1.0 + cos_near);
    let u = select(vec2<f32>(1.0, 0.0), centre.xy / max(st, 1e-30), st > 1e-12);
    let mid = u * (0.5 * (r_near + r_far));
    let rad = 0.5 * (r_far - r_near);
    let qa = dpsm_project_unit_front(ua);
    let qb = dpsm_project_unit_front(ub);
    let qc = dpsm_project_unit_front(uc);
    let sag = max(max(max(0.0, dpsm_exact_sagitta(ua, ub, qa, qb)), dpsm_exact_sagitta(ub, uc, qb, qc)), dpsm_exact_sagitta(uc, ua, qc, qa));
    let lo = min(qa, min(qb, qc)) - sag;
    let hi = max(qa, max(qb, qc)) + sag;
    out.bx = vec4<f32>(max(lo, mid - rad), min(hi, mid + rad));
    out.valid = true;
    return out;
}

// How far the image of the arc from p to q (unit directions; qp, qq their images) bows out of
// its chord, at most: |qp - qq|^2 |n.z| / (4 |n|) with n = p x q; 0 for a degenerate arc.
fn dpsm_exact_sagitta(p: vec3<f32>, q: vec3<f32>, qp: vec2<f32>, qq: vec2<f32>) -> f32 {
    let n = cross(p, q);
    let len = length(n);
    let d = qp - qq;
    if len > 0.0 {
        return dot(d, d) * abs(n.z) / (4.0 * len);
    }
    return 0.0;
}

// Lexicographic p < q.
fn dpsm_exact_less(p: vec3<f32>, q: vec3<f32>) -> bool {
    if p.x != q.x {
        return p.x < q.x;
    }
    if p.y != q.y {
        return p.y < q.y;
    }
    return p.z < q.z;
}

// d · (p × q), from the two points in one canonical order, so a neighbour's edge (q, p) gets
// exactly the negated value: shared edges neither crack nor overlap.
fn dpsm_exact_edge(d: vec3<f32>, p: vec3<f32>, q: vec3<f32>) -> f32 {
    let swap = dpsm_exact_less(q, p);
    let lo = select(p, q, swap);
    let hi = select(q, p, swap);
    let e = dot(d, cross(lo, hi));
    return select(e, -e, swap);
}

// The distance along unit direction d from the light to the triangle (a, b, c) (vertices
// relative to the light, metres), or -1 when the ray misses it.
fn dpsm_ray_triangle(d: vec3<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>) -> f32 {
    let det = dot(a, cross(b, c));
    let e0 = dpsm_exact_edge(d, b, c);
    let e1 = dpsm_exact_edge(d, c, a);
    let e2 = dpsm_exact_edge(d, a, b);
    let sum = e0 + e1 + e2;
    let pos = det > 0.0 && e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0 && sum > 0.0;
    let neg = det < 0.0 && e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0 && sum < 0.0;
    if pos || neg {
        return det / sum;
    }
    return -1.0;
}

// The texel centres that the exact bound of the triangle (a, b, c) holds (see dpsm_exact_bound)
// in a tile of `tile_size` texels and scale s: (first.x, first.y, last.x, last.y), texel
// indices in the tile (x right, y along q.y, as the atlas's rows run: one texel is 2s /
// tile_size in q, centres at -s + (k + 1/2) texel), first > last where it holds none.
fn dpsm_exact_texel_range(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, s: f32, tile_size: f32, range: f32) -> vec4<f32> {
    return dpsm_exact_snap(dpsm_exact_bound(a, b, c, s, dpsm_exact_margin(s, tile_size), range), s, tile_size);
}

// dpsm_exact_texel_range with the general bound clamped to the tile, not clipped (see
// dpsm_exact_general_bound): a superset, for the setup's first stage.
fn dpsm_exact_texel_range_clamped(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, s: f32, tile_size: f32, range: f32) -> vec4<f32> {
    let margin = dpsm_exact_margin(s, tile_size);
    let quick = dpsm_exact_quick_bound(a, b, c, s, margin, range);
    var bx = quick.bx;
    if quick.state == DPSM_EXACT_GENERAL {
        bx = dpsm_exact_general_bound(a, b, c, s, margin, false);
    }
    return dpsm_exact_snap(bx, s, tile_size);
}

// The widening of every texel bound: a thousandth of a texel, in q.
fn dpsm_exact_margin(s: f32, tile_size: f32) -> f32 {
    return 1e-3 * (2.0 * s / tile_size);
}

// The texel centres that the bound `raw` (widened by dpsm_exact_margin) holds, as
// dpsm_exact_texel_range says.
fn dpsm_exact_snap(raw: vec4<f32>, s: f32, tile_size: f32) -> vec4<f32> {
    let texel = 2.0 * s / tile_size;
    let first = ceil((raw.xy + s) / texel - 0.5);
    let last = min(floor((raw.zw + s) / texel - 0.5), vec2<f32>(tile_size - 1.0));
    if raw.x > raw.z || any(first > last) {
        return DPSM_EXACT_EMPTY;
    }
    return vec4<f32>(first, last);
}

// The box in q of the texel range r (dpsm_exact_texel_range, not empty): it reaches a
// sixty-fourth of a texel past the outermost centres, more than the rasterizer's subpixel
// snapping (1/256 of a pixel) can move an edge, and stays inside the tile.
fn dpsm_exact_range_box(r: vec4<f32>, s: f32, tile_size: f32) -> vec4<f32> {
    let texel = 2.0 * s / tile_size;
    let slack = texel / 64.0;
    return vec4<f32>((r.xy + 0.5) * texel - s - slack, (r.zw + 0.5) * texel - s + slack);
}

// The exact bound of the triangle (a, b, c) in a tile of `tile_size` texels and scale s,
// snapped inwards to the texel centres it holds (dpsm_exact_range_box of
// dpsm_exact_texel_range): DPSM_EXACT_EMPTY for a triangle between centres.
fn dpsm_exact_texel_bound(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, s: f32, tile_size: f32, range: f32) -> vec4<f32> {
    let r = dpsm_exact_texel_range(a, b, c, s, tile_size, range);
    if r.x > r.z {
        return DPSM_EXACT_EMPTY;
    }
    return dpsm_exact_range_box(r, s, tile_size);
}

// A lower bound of the radial depth of any point of the triangle (a, b, c) (relative to the
// light, metres) for a light of `range`: its plane's distance from the light over the range,
// less a little for rounding. The exact passes give their quads this depth, so that the
// fragments' own depth (dpsm_texel_depth) is never nearer than the rasterized one, as
// `@early_depth_test(greater_equal)` promises.
fn dpsm_exact_depth_floor(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, range: f32) -> f32 {
    let n = cross(b - a, c - a);
    let len = length(n);
    if !(len > 0.0) || !(range > 0.0) {
        return 0.0;
    }
    return clamp(abs(dot(a, n)) / len / range * (1.0 - 1e-4), 0.0, 1.0);
}

// 2D cross product.
fn dpsm_exact_cross2(u: vec2<f32>, v: vec2<f32>) -> f32 {
    return u.x * v.y - u.y * v.x;
}

// Where the lines n_a · x = c_a and n_b · x = c_b meet (a non-finite point where they are
// parallel).
fn dpsm_exact_meet(na: vec2<f32>, ca: f32, nb: vec2<f32>, cb: f32) -> vec2<f32> {
    let det = dpsm_exact_cross2(na, nb);
    return vec2<f32>(ca * nb.y - cb * na.y, na.x * cb - nb.x * ca) / det;
}

// Point q of a tile (top-left texel `origin`, `tile_size` texels, scale s) in the clip space
// of an atlas of `atlas_size` texels: tile clip space (q / s) to texel origin + uv · tile_size.
// Every exact pass places its quads and covering triangles with it.
fn dpsm_exact_atlas_clip(q: vec2<f32>, origin: vec2<f32>, tile_size: f32, s: f32, atlas_size: f32) -> vec2<f32> {
    let k = tile_size / atlas_size;
    let offset = vec2<f32>(2.0 * origin.x / atlas_size + k - 1.0, 1.0 - 2.0 * origin.y / atlas_size - k);
    return q / s * k + offset;
}

struct DpsmCover {
    // The corners, q units.
    p0: vec2<f32>,
    p1: vec2<f32>,
    p2: vec2<f32>,
    // Smaller than the box it was asked against.
    valid: bool,
}

// The chord triangle of a triangle's image in a tile of `tile_size` texels and scale s (its
// projected vertices, q units) and how far every edge must be pushed out for it to hold the
// image: the largest edge's sagitta, a sixty-fourth of a texel and the margin. Each edge's image
// is an arc within its sagitta of its chord where the triangle is small enough for the quick
// bound (as the small bound says) or lies in the front hemisphere (dpsm_exact_in_front); a
// point of the image outside the chord triangle lies between some edge's arc and its chord, so
// the image lies within the largest sagitta of the chord triangle.
struct DpsmChord {
    qa: vec2<f32>,
    qb: vec2<f32>,
    qc: vec2<f32>,
    push: f32,
}

fn dpsm_exact_chord(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, s: f32, tile_size: f32) -> DpsmChord {
    let ua = normalize(a);
    let ub = normalize(b);
    let uc = normalize(c);
    var out: DpsmChord;
    out.qa = dpsm_project_unit_front(ua);
    out.qb = dpsm_project_unit_front(ub);
    out.qc = dpsm_project_unit_front(uc);
    let texel = 2.0 * s / tile_size;
    out.push = max(max(dpsm_exact_sagitta(ua, ub, out.qa, out.qb), dpsm_exact_sagitta(ub, uc, out.qb, out.qc)), dpsm_exact_sagitta(uc, ua, out.qc, out.qa)) + texel / 64.0 + dpsm_exact_margin(s, tile_size);
    return out;
}

// Whether the triangle (a, b, c) (relative to the light, hemisphere frame) lies in the front
// hemisphere, z ≥ 0 at every vertex: then, however large it is, each edge's image is a piece of
// the minor arc of its image circle inside the unit disk (the circle meets the rim at two
// opposite points, and its arc inside the disk is the one away from its centre), so
// dpsm_exact_sagitta bounds its bow and dpsm_exact_chord holds.
fn dpsm_exact_in_front(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>) -> bool {
    return a.z >= 0.0 && b.z >= 0.0 && c.z >= 0.0;
}

// The covering triangle of the image of a triangle for which dpsm_exact_chord holds (small
// enough for the quick bound, dpsm_exact_quick_bound found it DPSM_EXACT_DONE, or in front):
// the triangle of its projected vertices with every edge pushed out by dpsm_exact_chord's
// push. valid where its area is under 0.9 of the box `bx`'s (q units). It may reach past the
// tile: the fragment discards what lies outside.
fn dpsm_exact_cover(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, s: f32, tile_size: f32, bx: vec4<f32>) -> DpsmCover {
    return dpsm_exact_chord_cover(dpsm_exact_chord(a, b, c, s, tile_size), bx);
}

// dpsm_exact_cover of a chord triangle already taken.
fn dpsm_exact_chord_cover(chord: DpsmChord, bx: vec4<f32>) -> DpsmCover {
    var out: DpsmCover;
    out.valid = false;
    let qa = chord.qa;
    let qb = chord.qb;
    let qc = chord.qc;
    let turn = dpsm_exact_cross2(qb - qa, qc - qa);
    if !(abs(turn) > 0.0) {
        return out;
    }
    // Counter-clockwise: v0, v1, v2.
    let swap = turn < 0.0;
    let v0 = qa;
    let v1 = select(qb, qc, swap);
    let v2 = select(qc, qb, swap);
    let push = chord.push;
    // Outward unit normals of the edges v0 → v1, v1 → v2, v2 → v0, and their pushed lines.
    let n0 = normalize(vec2<f32>(v1.y - v0.y, v0.x - v1.x));
    let n1 = normalize(vec2<f32>(v2.y - v1.y, v1.x - v2.x));
    let n2 = normalize(vec2<f32>(v0.y - v2.y, v2.x - v0.x));
    let c0 = dot(n0, v0) + push;
    let c1 = dot(n1, v1) + push;
    let c2 = dot(n2, v2) + push;
    out.p0 = dpsm_exact_meet(n2, c2, n0, c0);
    out.p1 = dpsm_exact_meet(n0, c0, n1, c1);
    out.p2 = dpsm_exact_meet(n1, c1, n2, c2);
    let area = 0.5 * abs(dpsm_exact_cross2(out.p1 - out.p0, out.p2 - out.p0));
    out.valid = area < 0.9 * (bx.z - bx.x) * (bx.w - bx.y);
    return out;
}

// A strip of up to four corners (q units) that covers a triangle's image: p0, p1, p2 and p2,
// p1, p3, as the exact passes draw a record. `kind`: DPSM_STRIP_BOX (the caller's box is the
// smallest), DPSM_STRIP_TRIANGLE (p3 repeats p2) or DPSM_STRIP_BAND (a rectangle).
struct DpsmStrip {
    p0: vec2<f32>,
    p1: vec2<f32>,
    p2: vec2<f32>,
    p3: vec2<f32>,
    kind: u32,
}

const DPSM_STRIP_BOX: u32 = 0u;
const DPSM_STRIP_TRIANGLE: u32 = 1u;
const DPSM_STRIP_BAND: u32 = 2u;

// The smallest of three shapes holding the image of the triangle (a, b, c) whose box is `bx`
// (q units, dpsm_exact_range_box): the box itself, the covering triangle (dpsm_exact_cover)
// and the band, the rectangle along the chord triangle's longest edge over its height, pushed
// out on every side by dpsm_exact_chord's push. The band is the tight one for slivers, whose
// pushed triangle's sharp corners reach far past the sliver and whose box is mostly empty.
// `small`: the triangle is small enough for the quick bound; a triangle neither small nor in
// front (dpsm_exact_in_front) keeps its box.
fn dpsm_exact_strip(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, s: f32, tile_size: f32, bx: vec4<f32>, small: bool) -> DpsmStrip {
    var out: DpsmStrip;
    out.kind = DPSM_STRIP_BOX;
    if !small && !dpsm_exact_in_front(a, b, c) {
        return out;
    }
    var best = 0.9 * (bx.z - bx.x) * (bx.w - bx.y);
    let chord = dpsm_exact_chord(a, b, c, s, tile_size);
    let cover = dpsm_exact_chord_cover(chord, bx);
    if cover.valid {
        out.p0 = cover.p0;
        out.p1 = cover.p1;
        out.p2 = cover.p2;
        out.p3 = cover.p2;
        out.kind = DPSM_STRIP_TRIANGLE;
        best = 0.5 * abs(dpsm_exact_cross2(cover.p1 - cover.p0, cover.p2 - cover.p0));
    }
    // The longest edge from o to o + e, and the third vertex w.
    var o = chord.qa;
    var e = chord.qb - chord.qa;
    var w = chord.qc;
    let ebc = chord.qc - chord.qb;
    let eca = chord.qa - chord.qc;
    if dot(ebc, ebc) > dot(e, e) && dot(ebc, ebc) >= dot(eca, eca) {
        o = chord.qb;
        e = ebc;
        w = chord.qa;
    } else if dot(eca, eca) > dot(e, e) {
        o = chord.qc;
        e = eca;
        w = chord.qb;
    }
    let len = length(e);
    if !(len > 0.0) {
        return out;
    }
    let u = e / len;
    let v = vec2<f32>(-u.y, u.x);
    // The third vertex's foot lies between o and o + e (the edge is the longest); the band
    // takes whichever side the vertex lies on, and min / max keep it if rounding moves it.
    let along = dot(w - o, u);
    let height = dot(w - o, v);
    let push = chord.push;
    let lo_u = min(along, 0.0) - push;
    let hi_u = max(along, len) + push;
    let lo_v = min(height, 0.0) - push;
    let hi_v = max(height, 0.0) + push;
    let area = (hi_u - lo_u) * (hi_v - lo_v);
    if area < best {
        out.p0 = o + u * lo_u + v * lo_v;
        out.p1 = o + u * hi_u + v * lo_v;
        out.p2 = o + u * lo_u + v * hi_v;
        out.p3 = o + u * hi_u + v * hi_v;
        out.kind = DPSM_STRIP_BAND;
    }
    return out;
}

// The centre ray of one texel, in the hemisphere's frame: `pixel` is the texel's centre in
// the atlas (its top-left corner plus one half, as a fragment's position reads), `tile` the
// tile's top-left texel, side (texels) and scale s. The one place a texel's ray is made: the
// fragment test and the setup's direct test both call it, so the two agree bit for bit.
fn dpsm_texel_ray(pixel: vec2<f32>, tile: vec4<f32>) -> vec3<f32> {
    let uv = (pixel - tile.xy) / tile.z;
    return dpsm_unproject(dpsm_tile_uv_to_q(uv, tile.w), DPSM_FRONT);
}

// The depth that the texel at `pixel` (see dpsm_texel_ray) keeps from the triangle (a, b, c)
// (vertices relative to the light in the hemisphere's frame, metres) with the light's range:
// the radial depth of its centre ray's hit, or -1 where the ray misses the triangle.
fn dpsm_texel_depth(pixel: vec2<f32>, tile: vec4<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, range: f32) -> f32 {
    let t = dpsm_ray_triangle(dpsm_texel_ray(pixel, tile), a, b, c);
    if t < 0.0 {
        return -1.0;
    }
    return dpsm_radial_depth(t, range);
}

// The weights of a, b, c at the point where the ray along d meets the plane of the triangle
// (a, b, c) (dpsm_ray_triangle's edge functions over their sum); zero for a ray in the plane.
fn dpsm_ray_weights(d: vec3<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>) -> vec3<f32> {
    let e = vec3<f32>(dpsm_exact_edge(d, b, c), dpsm_exact_edge(d, c, a), dpsm_exact_edge(d, a, b));
    let sum = e.x + e.y + e.z;
    return select(e / sum, vec3<f32>(0.0), sum == 0.0);
}

// The mip level an alpha mask is read at where a texel's ray meets a triangle: half the log2
// of the texel's footprint on the triangle in mask texels. The footprint is the texel's solid
// angle (`omega`, steradians) at the hit's distance `t` along the unit ray `d`, over the cosine
// of incidence (at least 1/64, so a grazing hit reads a blurred level, not an infinite one),
// and the triangle (a, b, c) maps world area to mask texels as its UVs (ua, ub, uc) times the
// mask's size do. The Rust twin is dpsm::low_level::exact::mask_lod.
fn dpsm_mask_lod(omega: f32, t: f32, d: vec3<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, ua: vec2<f32>, ub: vec2<f32>, uc: vec2<f32>, size: vec2<f32>) -> f32 {
    let n = cross(b - a, c - a);
    let world2 = length(n);
    let cosine = max(abs(dot(d, n)) / max(world2, 1e-30), 1.0 / 64.0);
    let duv0 = (ub - ua) * size;
    let duv1 = (uc - ua) * size;
    let texels2 = abs(duv0.x * duv1.y - duv0.y * duv1.x);
    let footprint = t * t * omega / cosine * texels2 / max(world2, 1e-30);
    return 0.5 * log2(max(footprint, 1e-30));
}

// The solid angle of the texel at `pixel` of `tile` (see dpsm_texel_ray): the projection's
// density at its centre times its area in q.
fn dpsm_texel_solid_angle(pixel: vec2<f32>, tile: vec4<f32>) -> f32 {
    let side = 2.0 * tile.w / tile.z;
    return dpsm_solid_angle_density(dpsm_tile_uv_to_q((pixel - tile.xy) / tile.z, tile.w)) * side * side;
}
