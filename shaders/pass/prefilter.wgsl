// dpsm probe prefiltering: the compute passes that turn a rendered probe (mip 0) into its
// roughness mip chain, for both probe kinds.
//
// - resolve (paraboloid only): level 0 from the capture the passes rendered; the texels of a
//   tile past the rim get the radiance of their own centre direction, read bilinearly from the
//   other hemisphere's rendered texels, and gaps along the rim are closed;
// - downsample: level k is the solid-angle weighted box filter of level k - 1;
// - ggx: level m is the GGX lobe of alpha = roughness^2 (N = V = R) integrated over the
//   texels of level m - 1 (still the box-filtered one: levels are filtered coarsest first),
//   each texel weighted by its solid angle. The sum runs over the lobe's cap only, the
//   directions where D has not fallen below 1e-3 of its peak (the cap is on the CPU side).
// All directions are in the probe's frame.
#import dpsm::projection
#import dpsm::cube_face

const KIND_PARABOLOID: u32 = 0u;

struct DpsmPrefilter {
    kind: u32,
    layers: u32,
    src_size: u32,
    dst_size: u32,
    guard_scale: f32,
    alpha: f32,
    // Cosine of the lobe cap's angular radius.
    cos_max: f32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> params: DpsmPrefilter;
@group(0) @binding(1) var src: texture_2d_array<f32>;
@group(0) @binding(2) var dst: texture_storage_2d_array<rgba16float, write>;

fn texel_uv(xy: vec2<i32>, size: u32) -> vec2<f32> {
    return (vec2<f32>(xy) + vec2<f32>(0.5)) / f32(size);
}

fn texel_q(xy: vec2<i32>, size: u32) -> vec2<f32> {
    return dpsm_tile_uv_to_q(texel_uv(xy, size), params.guard_scale);
}

// The direction through a texel's centre, probe frame.
fn texel_direction(layer: u32, xy: vec2<i32>, size: u32) -> vec3<f32> {
    if params.kind == KIND_PARABOLOID {
        return dpsm_unproject(texel_q(xy, size), layer);
    }
    return dpsm_cube_face_direction(layer, 2.0 * texel_uv(xy, size) - vec2<f32>(1.0));
}

// A texel's solid angle, from the projection's density at its centre.
fn texel_solid_angle(xy: vec2<i32>, size: u32) -> f32 {
    if params.kind == KIND_PARABOLOID {
        let side = 2.0 * params.guard_scale / f32(size);
        return dpsm_solid_angle_density(texel_q(xy, size)) * side * side;
    }
    let side = 2.0 / f32(size);
    return dpsm_cube_solid_angle_density(2.0 * texel_uv(xy, size) - vec2<f32>(1.0)) * side * side;
}

// Whether the texel's direction belongs to its own tile: a paraboloid texel past the rim holds
// a copy of the other hemisphere and must not be counted twice.
fn texel_owned(xy: vec2<i32>, size: u32) -> bool {
    if params.kind == KIND_PARABOLOID {
        let q = texel_q(xy, size);
        return dot(q, q) <= 1.0;
    }
    return true;
}

const EMPTY: vec4<i32> = vec4<i32>(0, 0, -1, -1);
// Taps per output texel at most. Lavapipe (gallivm) ends any loop after 65535 iterations in
// one invocation, counting a nested loop's iterations across its outer loop's, so the sum must
// stay well under that; it also bounds the cost of the widest lobes on every device.
const MAX_TAPS: f32 = 16384.0;

fn texel_box(lo_uv: vec2<f32>, hi_uv: vec2<f32>, size: u32) -> vec4<i32> {
    let n = i32(size);
    let a = clamp(vec2<i32>(floor(lo_uv * f32(size))) - vec2<i32>(1), vec2<i32>(0), vec2<i32>(n - 1));
    let b = clamp(vec2<i32>(floor(hi_uv * f32(size))) + vec2<i32>(1), vec2<i32>(0), vec2<i32>(n - 1));
    return vec4<i32>(a, b);
}

// The texels of hemisphere `layer` that the cap around n (cosine cos_max) can reach, as an
// inclusive box (x0, y0, x1, y1). The stereographic projection maps the cap's boundary circle
// to a circle, symmetric about the meridian through n: its diameter runs between the images
// of the cap's nearest and farthest points along that meridian.
fn paraboloid_window(n: vec3<f32>, layer: u32, size: u32) -> vec4<i32> {
    let r = dpsm_to_hemisphere(n, layer);
    let rho = acos(clamp(r.z, -1.0, 1.0));
    let theta = acos(clamp(params.cos_max, -1.0, 1.0));
    if rho - theta > 1.5708 {
        // The cap lies wholly in the other hemisphere.
        return EMPTY;
    }
    if rho + theta >= 3.1 {
        // The cap holds (or nearly holds) the projection's pole: its image is a disk's
        // outside, or a disk too big for f32 to place.
        return vec4<i32>(0, 0, i32(size) - 1, i32(size) - 1);
    }
    let len_xy = length(r.xy);
    let e = select(vec2<f32>(1.0, 0.0), r.xy / len_xy, len_xy > 1e-7);
    let a = rho - theta;
    let b = rho + theta;
    let qa = dpsm_project_in(vec3<f32>(sin(a) * e, cos(a)), DPSM_FRONT);
    let qb = dpsm_project_in(vec3<f32>(sin(b) * e, cos(b)), DPSM_FRONT);
    let c = 0.5 * (qa + qb);
    let rad = 0.5 * length(qb - qa);
    // Only the disk |q| <= 1 holds this hemisphere's own texels.
    let lo = max(c - vec2<f32>(rad), vec2<f32>(-1.0));
    let hi = min(c + vec2<f32>(rad), vec2<f32>(1.0));
    if any(lo > hi) {
        return EMPTY;
    }
    let s = params.guard_scale;
    return texel_box(dpsm_tile_uv(vec2<f32>(lo.x, hi.y), s), dpsm_tile_uv(vec2<f32>(hi.x, lo.y), s), size);
}

// Face frames: sc = d.S / d.A, tc = d.T / d.A (the table of dpsm_cube_face_direction).
fn face_frame(face: u32) -> mat3x3<f32> {
    switch face {
        case 0u: { return mat3x3<f32>(vec3<f32>(0.0, 0.0, -1.0), vec3<f32>(0.0, -1.0, 0.0), vec3<f32>(1.0, 0.0, 0.0)); }
        case 1u: { return mat3x3<f32>(vec3<f32>(0.0, 0.0, 1.0), vec3<f32>(0.0, -1.0, 0.0), vec3<f32>(-1.0, 0.0, 0.0)); }
        case 2u: { return mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 0.0, 1.0), vec3<f32>(0.0, 1.0, 0.0)); }
        case 3u: { return mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 0.0, -1.0), vec3<f32>(0.0, -1.0, 0.0)); }
        case 4u: { return mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, -1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0)); }
        default: { return mat3x3<f32>(vec3<f32>(-1.0, 0.0, 0.0), vec3<f32>(0.0, -1.0, 0.0), vec3<f32>(0.0, 0.0, -1.0)); }
    }
}

// The range of u = d.S / d.A over the cap, for a cap wholly in front of the face plane
// (r_a > sin theta): where the plane of constant u is tangent to the cap.
fn face_range(ra: f32, rs: f32, sin_max: f32) -> vec2<f32> {
    let s2 = sin_max * sin_max;
    let den = ra * ra - s2;
    let root = sin_max * sqrt(max(ra * ra + rs * rs - s2, 0.0));
    return vec2<f32>(rs * ra - root, rs * ra + root) / den;
}

fn cube_window(n: vec3<f32>, face: u32, size: u32) -> vec4<i32> {
    let sin_max = sqrt(max(1.0 - params.cos_max * params.cos_max, 0.0));
    let f = face_frame(face);
    let ra = dot(n, f[2]);
    if params.cos_max > 0.0 && ra < -sin_max {
        // The cap lies wholly behind the face's plane.
        return EMPTY;
    }
    var lo = vec2<f32>(-1.0);
    var hi = vec2<f32>(1.0);
    if params.cos_max > 0.0 && ra > sin_max {
        let su = face_range(ra, dot(n, f[0]), sin_max);
        let tv = face_range(ra, dot(n, f[1]), sin_max);
        lo = max(vec2<f32>(su.x, tv.x), lo);
        hi = min(vec2<f32>(su.y, tv.y), hi);
    } else {
        // The cap crosses the face's plane: bound its part on the face by a 9 x 9 grid of
        // face points, grown by a grid step. A sliver of the cap between grid points is
        // missed only where the lobe has fallen to its cutoff anyway.
        lo = vec2<f32>(2.0);
        hi = vec2<f32>(-2.0);
        for (var j = 0; j <= 8; j++) {
            for (var i = 0; i <= 8; i++) {
                let st = vec2<f32>(f32(i), f32(j)) * 0.25 - vec2<f32>(1.0);
                if dot(dpsm_cube_face_direction(face, st), n) >= params.cos_max {
                    lo = min(lo, st);
                    hi = max(hi, st);
                }
            }
        }
        lo = max(lo - vec2<f32>(0.25), vec2<f32>(-1.0));
        hi = min(hi + vec2<f32>(0.25), vec2<f32>(1.0));
    }
    if any(lo > hi) {
        return EMPTY;
    }
    return texel_box(0.5 * (lo + vec2<f32>(1.0)), 0.5 * (hi + vec2<f32>(1.0)), size);
}

// The layer that holds direction n: its hemisphere, or its cube face.
fn layer_of(n: vec3<f32>) -> u32 {
    if params.kind == KIND_PARABOLOID {
        return dpsm_hemisphere_of(n);
    }
    let a = abs(n);
    if a.x >= a.y && a.x >= a.z {
        return select(1u, 0u, n.x >= 0.0);
    }
    if a.y >= a.z {
        return select(3u, 2u, n.y >= 0.0);
    }
    return select(5u, 4u, n.z >= 0.0);
}

fn ggx_d(n_dot_h: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    let k = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;
    return a2 / (3.14159265 * k * k);
}

@compute @workgroup_size(8, 8, 1)
fn ggx(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= params.dst_size || gid.y >= params.dst_size || gid.z >= params.layers {
        return;
    }
    let n = texel_direction(gid.z, vec2<i32>(gid.xy), params.dst_size);
    // The windows of every source layer, and strides that keep the taps under MAX_TAPS: a
    // window too big for the budget is summed over one texel of each stride x stride block,
    // weighted by the block's solid angle. The layer holding n keeps stride 1 while it fits
    // in half the budget (the lobe's peak is there); a lobe that needs more is wide enough to
    // be smooth over a block.
    var windows: array<vec4<i32>, 6>;
    var area = 0.0;
    var own_area = 0.0;
    let own = layer_of(n);
    for (var layer = 0u; layer < params.layers; layer++) {
        var w: vec4<i32>;
        if params.kind == KIND_PARABOLOID {
            w = paraboloid_window(n, layer, params.src_size);
        } else {
            w = cube_window(n, layer, params.src_size);
        }
        windows[layer] = w;
        let a = f32(max(w.z - w.x + 1, 0)) * f32(max(w.w - w.y + 1, 0));
        area += a;
        if layer == own {
            own_area = a;
        }
    }
    var own_stride = max(1, i32(ceil(sqrt(area / MAX_TAPS))));
    var other_stride = own_stride;
    if own_area <= 0.5 * MAX_TAPS {
        own_stride = 1;
        other_stride = max(1, i32(ceil(sqrt((area - own_area) / (MAX_TAPS - own_area)))));
    }
    var sum = vec3<f32>(0.0);
    var weight = 0.0;
    for (var layer = 0u; layer < params.layers; layer++) {
        let w = windows[layer];
        let stride = select(other_stride, own_stride, layer == own);
        let block = f32(stride * stride);
        for (var y = w.y + stride / 2; y <= w.w; y += stride) {
            for (var x = w.x + stride / 2; x <= w.z; x += stride) {
                let xy = vec2<i32>(x, y);
                if !texel_owned(xy, params.src_size) {
                    continue;
                }
                let l = texel_direction(layer, xy, params.src_size);
                let nl = dot(n, l);
                if nl < params.cos_max || nl <= 0.0 {
                    continue;
                }
                let h = normalize(n + l);
                let k = ggx_d(dot(n, h), params.alpha) * nl * texel_solid_angle(xy, params.src_size) * block;
                sum += k * textureLoad(src, xy, layer, 0).rgb;
                weight += k;
            }
        }
    }
    var c = sum / max(weight, 1e-30);
    if !(weight > 0.0) {
        // A lobe narrower than every source texel: the nearest source texel.
        let xy = min(vec2<i32>(gid.xy) * 2, vec2<i32>(i32(params.src_size) - 1));
        c = textureLoad(src, xy, gid.z, 0).rgb;
    }
    textureStore(dst, vec2<i32>(gid.xy), gid.z, vec4<f32>(c, 1.0));
}

@compute @workgroup_size(8, 8, 1)
fn downsample(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= params.dst_size || gid.y >= params.dst_size || gid.z >= params.layers {
        return;
    }
    // The destination texel's footprint in source texels, [lo, hi) on each axis: exactly 2 x 2
    // for an even source side; an odd one (a cube face of 37) covers parts of 3 x 3.
    let scale = f32(params.src_size) / f32(params.dst_size);
    let lo = vec2<f32>(gid.xy) * scale;
    let hi = lo + vec2<f32>(scale);
    let first = vec2<i32>(floor(lo));
    let last = min(vec2<i32>(ceil(hi)) - vec2<i32>(1), vec2<i32>(i32(params.src_size) - 1));
    var sum = vec3<f32>(0.0);
    var weight = 0.0;
    for (var y = first.y; y <= last.y; y++) {
        for (var x = first.x; x <= last.x; x++) {
            let xy = vec2<i32>(x, y);
            let cell = vec2<f32>(xy);
            let overlap = max(min(hi, cell + vec2<f32>(1.0)) - max(lo, cell), vec2<f32>(0.0));
            let w = overlap.x * overlap.y * texel_solid_angle(xy, params.src_size);
            sum += w * textureLoad(src, xy, gid.z, 0).rgb;
            weight += w;
        }
    }
    textureStore(dst, vec2<i32>(gid.xy), gid.z, vec4<f32>(sum / weight, 1.0));
}

// Whether texel xy of the capture's layer holds usable radiance: one of the layer's own
// (|q| <= 1), and drawn unless it lies in the band along the rim where the chords of clipped
// triangles leave gaps (alpha 0: cleared, not drawn).
fn capture_usable(xy: vec2<i32>, layer: u32, size: u32) -> bool {
    let q = texel_q(xy, size);
    let r2 = dot(q, q);
    if r2 > 1.0 {
        return false;
    }
    let band = rim_band_inner(size);
    return r2 < band * band || textureLoad(src, xy, layer, 0).a > 0.0;
}

const RIM_BAND_TEXELS: f32 = 3.0;

// The inner radius (in q) of the band along the rim where undrawn texels count as gaps: 3
// texels wide, but never more than a tenth of the disk's radius (small tiles, coarse levels).
fn rim_band_inner(size: u32) -> f32 {
    let texel = 2.0 * params.guard_scale / f32(size);
    return 1.0 - min(RIM_BAND_TEXELS * texel, 0.1);
}

// The capture of `layer` at tile point q, bilinear over its usable texels only; w is the sum
// of the usable taps' bilinear weights (1 when all four are usable, 0 when none is).
fn capture_bilinear(layer: u32, q: vec2<f32>, size: u32) -> vec4<f32> {
    let f = dpsm_tile_uv(q, params.guard_scale) * f32(size) - vec2<f32>(0.5);
    let base = vec2<i32>(floor(f));
    let t = f - floor(f);
    var sum = vec3<f32>(0.0);
    var weight = 0.0;
    let n = i32(size);
    for (var j = 0; j < 2; j++) {
        for (var i = 0; i < 2; i++) {
            let p = base + vec2<i32>(i, j);
            if any(p < vec2<i32>(0)) || any(p >= vec2<i32>(n)) || !capture_usable(p, layer, size) {
                continue;
            }
            // A small floor keeps a lone usable texel counted.
            let w = select(1.0 - t.x, t.x, i == 1) * select(1.0 - t.y, t.y, j == 1) + 1e-4;
            sum += w * textureLoad(src, p, layer, 0).rgb;
            weight += w;
        }
    }
    return vec4<f32>(sum / max(weight, 1e-30), weight / (1.0 + 4e-4));
}

// The first usable texel of `layer` met walking inwards along the meridian e (unit, in q)
// from radius `start`, a texel at a time: its radiance, and its centre's radius in w (-1 when
// none within the band and two texels more).
fn nearest_usable(layer: u32, e: vec2<f32>, start: f32, size: u32) -> vec4<f32> {
    let texel = 2.0 * params.guard_scale / f32(size);
    let n = i32(size);
    for (var k = 0; k < i32(RIM_BAND_TEXELS) + 3; k++) {
        let radius = start - f32(k) * texel;
        if radius < 0.0 {
            break;
        }
        let f = dpsm_tile_uv(e * radius, params.guard_scale) * f32(size);
        let p = clamp(vec2<i32>(floor(f)), vec2<i32>(0), vec2<i32>(n - 1));
        if capture_usable(p, layer, size) {
            return vec4<f32>(textureLoad(src, p, layer, 0).rgb, length(texel_q(p, size)));
        }
    }
    return vec4<f32>(0.0, 0.0, 0.0, -1.0);
}

// Level 0 of a paraboloid probe from the capture (src, both hemispheres as rendered), every
// texel the radiance of its centre direction:
// - a tile's own texel (|q| <= 1) that was drawn keeps its rendered radiance;
// - a texel past the rim reads the other hemisphere, bilinear, when all four of the taps
//   there are usable;
// - a direction near the seam that no drawn texels give (a rim gap left by the chords of
//   clipped triangles, or a texel past the rim whose taps in the other tile touch such a gap)
//   is interpolated across the seam, along its meridian, between the two hemispheres'
//   radiance just inside their bands: first order, so no step at the seam.
@compute @workgroup_size(8, 8, 1)
fn resolve(@builtin(global_invocation_id) gid: vec3<u32>) {
    let size = params.dst_size;
    if gid.x >= size || gid.y >= size || gid.z >= 2u {
        return;
    }
    let layer = gid.z;
    let other = 1u - layer;
    let xy = vec2<i32>(gid.xy);
    let q = texel_q(xy, size);
    let r = length(q);
    if r <= 1.0 && capture_usable(xy, layer, size) {
        textureStore(dst, xy, layer, textureLoad(src, xy, layer, 0));
        return;
    }
    let texel = 2.0 * params.guard_scale / f32(size);
    var there = vec4<f32>(0.0);
    if r > 1.0 {
        there = capture_bilinear(other, dpsm_project_in(dpsm_unproject(q, layer), other), size);
    }
    var c = there.rgb;
    if r <= 1.0 || (there.a < 0.999 && r < 1.0 / rim_band_inner(size)) {
        // Interpolated by polar angle (from this hemisphere's pole) between the nearest
        // usable texels on the two sides of the seam along this texel's meridian.
        let e = q / max(r, 1e-30);
        let mirror = dpsm_project_in(dpsm_unproject(e * 1.001, layer), other);
        let e_other = mirror / max(length(mirror), 1e-30);
        let mine = nearest_usable(layer, e, min(r - texel, 1.0 - 0.5 * texel), size);
        let theirs = nearest_usable(other, e_other, min(1.0 / r, 1.0 - 0.5 * texel), size);
        let theta = dpsm_polar_angle(q);
        let theta_mine = dpsm_polar_angle(vec2<f32>(mine.w, 0.0));
        let theta_theirs = 3.14159265 - dpsm_polar_angle(vec2<f32>(theirs.w, 0.0));
        let t = clamp((theta - theta_mine) / max(theta_theirs - theta_mine, 1e-6), 0.0, 1.0);
        c = mix(mine.rgb, theirs.rgb, t);
        if mine.w < 0.0 {
            c = theirs.rgb;
        }
        if theirs.w < 0.0 {
            c = mine.rgb;
        }
    } else if there.a == 0.0 {
        let f = dpsm_tile_uv(dpsm_project_in(dpsm_unproject(q, layer), other), params.guard_scale) * f32(size);
        c = textureLoad(src, clamp(vec2<i32>(f), vec2<i32>(0), vec2<i32>(i32(size) - 1)), other, 0).rgb;
    }
    textureStore(dst, xy, layer, vec4<f32>(c, 1.0));
}
