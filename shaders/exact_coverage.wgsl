// dpsm exact coverage: the conservative image bound of a triangle in a paraboloid tile and the
// per-texel ray test, the GPU twin of src/coverage.rs (see its docs for the derivation; the
// tolerances are the same).
#import dpsm::projection

const DPSM_EXACT_FLAT: f32 = 1e-7;
const DPSM_EXACT_ANTIPODE_VERTEX: f32 = 1e-6;
const DPSM_EXACT_ANTIPODE_EDGE: f32 = 1e-5;
const DPSM_EXACT_ARC: f32 = 1e-6;
const DPSM_EXACT_SHORT_ARC: f32 = 1e-7;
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
// their minor arc (tested on the sphere).
fn dpsm_exact_arc_extremes(bx: vec4<f32>, a: vec3<f32>, b: vec3<f32>) -> vec4<f32> {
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
    let candidates = array<vec2<f32>, 4>(
        vec2<f32>(x_hi, c.y),
        vec2<f32>(x_lo, c.y),
        vec2<f32>(c.x, y_hi),
        vec2<f32>(c.x, y_lo),
    );
    for (var i = 0u; i < 4u; i++) {
        let q = candidates[i];
        if dpsm_exact_on_arc(dpsm_unproject_finite_front(q), a, b) {
            out = dpsm_exact_add(out, q);
        }
    }
    return out;
}

// The conservative bound of the texels whose centre rays can meet the triangle (a, b, c):
// vertices relative to the light in the hemisphere's frame (metres), tile scale s, widening
// `margin` (q units), the light's range (metres). Clamped to the tile; DPSM_EXACT_EMPTY when
// the light sees the triangle edge-on, its plane lies beyond range, or it misses the tile.
fn dpsm_exact_bound(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, s: f32, margin: f32, range: f32) -> vec4<f32> {
    let normal = cross(b - a, c - a);
    let det = dot(a, cross(b, c));
    let nlen = length(normal);
    let scale = max(length(a), max(length(b), length(c)));
    if !(abs(det) > DPSM_EXACT_FLAT * nlen * scale) || abs(det) >= range * nlen {
        return DPSM_EXACT_EMPTY;
    }
    let u = array<vec3<f32>, 3>(normalize(a), normalize(b), normalize(c));
    // All three in the cap around the antipode whose image lies outside the tile.
    let behind = -(2.0 * s * s - 1.0) / (2.0 * s * s + 1.0);
    if u[0].z < behind && u[1].z < behind && u[2].z < behind {
        return DPSM_EXACT_EMPTY;
    }
    let small = dpsm_exact_small_bound(u[0], u[1], u[2]);
    if small.valid {
        return dpsm_exact_finish(small.bx, s, margin);
    }
    let tile = vec4<f32>(-s, -s, s, s);
    let sg = select(-1.0, 1.0, det > 0.0);
    let e0 = -cross(u[1], u[2]).z * sg;
    let e1 = -cross(u[2], u[0]).z * sg;
    let e2 = -cross(u[0], u[1]).z * sg;
    if e0 > 0.0 && e1 > 0.0 && e2 > 0.0 {
        return tile;
    }
    var bx = vec4<f32>(DPSM_F32_MAX, DPSM_F32_MAX, -DPSM_F32_MAX, -DPSM_F32_MAX);
    for (var k = 0u; k < 3u; k++) {
        let p = u[k];
        let q = u[(k + 1u) % 3u];
        if 1.0 + p.z <= DPSM_EXACT_ANTIPODE_VERTEX {
            return tile;
        }
        let n = cross(p, q);
        if abs(n.z) <= DPSM_EXACT_ANTIPODE_EDGE * length(n) && dpsm_exact_on_arc(vec3<f32>(0.0, 0.0, -1.0), p, q) {
            return tile;
        }
        bx = dpsm_exact_add(bx, dpsm_project_unit_front(p));
        bx = dpsm_exact_arc_extremes(bx, p, q);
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
    let q = array<vec2<f32>, 3>(dpsm_project_unit_front(ua), dpsm_project_unit_front(ub), dpsm_project_unit_front(uc));
    let v = array<vec3<f32>, 3>(ua, ub, uc);
    var sag = 0.0;
    for (var k = 0u; k < 3u; k++) {
        let j = (k + 1u) % 3u;
        let n = cross(v[k], v[j]);
        let len = length(n);
        let d = q[k] - q[j];
        if len > 0.0 {
            sag = max(sag, dot(d, d) * abs(n.z) / (4.0 * len));
        }
    }
    let lo = min(q[0], min(q[1], q[2])) - sag;
    let hi = max(q[0], max(q[1], q[2])) + sag;
    out.bx = vec4<f32>(max(lo, mid - rad), min(hi, mid + rad));
    out.valid = true;
    return out;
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

// The exact bound of the triangle (a, b, c) in a tile of `tile_size` texels and scale s (see
// dpsm_exact_bound), snapped inwards to the texel centres it holds (one texel is 2s / tile_size
// in q, centres at -s + (k + 1/2) texel): a triangle between centres gets DPSM_EXACT_EMPTY, and
// the box reaches a sixty-fourth of a texel past the outermost centres, more than the
// rasterizer's subpixel snapping (1/256 of a pixel) can move an edge, and stays inside the tile.
fn dpsm_exact_texel_bound(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, s: f32, tile_size: f32, range: f32) -> vec4<f32> {
    let texel = 2.0 * s / tile_size;
    let raw = dpsm_exact_bound(a, b, c, s, 1e-3 * texel, range);
    let first = ceil((raw.xy + s) / texel - 0.5);
    let last = min(floor((raw.zw + s) / texel - 0.5), vec2<f32>(tile_size - 1.0));
    if raw.x > raw.z || any(first > last) {
        return DPSM_EXACT_EMPTY;
    }
    let slack = texel / 64.0;
    return vec4<f32>((first + 0.5) * texel - s - slack, (last + 0.5) * texel - s + slack);
}

