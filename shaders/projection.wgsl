// dpsm projection: the dual-paraboloid math, the GPU twin of src/projection.rs.
// Conventions (see the Rust module docs): light-space d = R^-1 (p - light) / |p - light|;
// front hemisphere d.z >= 0; back encoded through the half turn about Y, (-x, y, -z);
// q = d.xy / (1 + d.z); a tile covers q in [-s, s]^2, u = 0.5 + 0.5 q.x / s, v = 0.5 - 0.5 q.y / s.
// Degenerate input never yields NaN: NaN or (near) zero directions are the front pole,
// infinite components give the direction of their signs. Tests compare every function here
// with its Rust twin.

const DPSM_FRONT: u32 = 0u;
const DPSM_BACK: u32 = 1u;
// f32::MIN_POSITIVE: the smallest normal f32 (GPUs flush subnormals to zero).
const DPSM_MIN_POSITIVE: f32 = 1.17549435e-38;

struct DpsmProjected {
    q: vec2<f32>,
    hemisphere: u32,
}

// NaN and infinity tests on the bits, which no float optimisation may assume away.
fn dpsm_is_nan(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7fffffffu) > 0x7f800000u;
}

fn dpsm_is_inf(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7fffffffu) == 0x7f800000u;
}

// Rotates v by the unit quaternion q = (x, y, z, w).
fn dpsm_rotate(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    let t = 2.0 * cross(q.xyz, v);
    return v + q.w * t + cross(q.xyz, t);
}

fn dpsm_rotate_inverse(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    return dpsm_rotate(vec4<f32>(-q.xyz, q.w), v);
}

fn dpsm_sign1(x: f32) -> f32 {
    return select(1.0, -1.0, (bitcast<u32>(x) & 0x80000000u) != 0u);
}

fn dpsm_sanitize_direction(v: vec3<f32>) -> vec3<f32> {
    if dpsm_is_nan(v.x) || dpsm_is_nan(v.y) || dpsm_is_nan(v.z) {
        return vec3<f32>(0.0, 0.0, 1.0);
    }
    let inf = vec3<f32>(
        select(0.0, dpsm_sign1(v.x), dpsm_is_inf(v.x)),
        select(0.0, dpsm_sign1(v.y), dpsm_is_inf(v.y)),
        select(0.0, dpsm_sign1(v.z), dpsm_is_inf(v.z)),
    );
    let any_inf = dpsm_is_inf(v.x) || dpsm_is_inf(v.y) || dpsm_is_inf(v.z);
    let w = select(v, inf, any_inf);
    let a = abs(w);
    let m = max(a.x, max(a.y, a.z));
    if !(m >= DPSM_MIN_POSITIVE) {
        return vec3<f32>(0.0, 0.0, 1.0);
    }
    let s = w / m;
    return s / length(s);
}

fn dpsm_hemisphere_of(d: vec3<f32>) -> u32 {
    return select(DPSM_BACK, DPSM_FRONT, d.z >= 0.0);
}

fn dpsm_to_hemisphere(d: vec3<f32>, h: u32) -> vec3<f32> {
    return select(d, vec3<f32>(-d.x, d.y, -d.z), h == DPSM_BACK);
}

// The exact antipode of h's pole gives (f32 max, 0): outside every tile, and unprojected back
// to the antipode.
fn dpsm_project_in(d: vec3<f32>, h: u32) -> vec2<f32> {
    let l = dpsm_to_hemisphere(dpsm_sanitize_direction(d), h);
    let den = 1.0 + l.z;
    if den < DPSM_MIN_POSITIVE {
        return vec2<f32>(3.40282347e38, 0.0);
    }
    return vec2<f32>(l.x / den, l.y / den);
}

fn dpsm_project(d: vec3<f32>) -> DpsmProjected {
    let s = dpsm_sanitize_direction(d);
    let h = dpsm_hemisphere_of(s);
    return DpsmProjected(dpsm_project_in(s, h), h);
}

fn dpsm_unproject(q: vec2<f32>, h: u32) -> vec3<f32> {
    if dpsm_is_nan(q.x) || dpsm_is_nan(q.y) {
        return dpsm_to_hemisphere(vec3<f32>(0.0, 0.0, 1.0), h);
    }
    let r2 = dot(q, q);
    var l = vec3<f32>(0.0, 0.0, -1.0);
    if !dpsm_is_inf(r2) {
        l = vec3<f32>(2.0 * q.x, 2.0 * q.y, 1.0 - r2) / (1.0 + r2);
    }
    return dpsm_to_hemisphere(l, h);
}

// dpsm_project_in of a unit direction already in the front frame, without sanitising (the
// antipode's denominator clamped): for hot loops whose input is known good.
fn dpsm_project_unit_front(u: vec3<f32>) -> vec2<f32> {
    return u.xy / max(1.0 + u.z, DPSM_MIN_POSITIVE);
}

// dpsm_unproject into the front hemisphere for a finite q, without NaN handling: the antipode
// once |q|^2 passes 1e30.
fn dpsm_unproject_finite_front(q: vec2<f32>) -> vec3<f32> {
    let r2 = dot(q, q);
    if r2 > 1e30 {
        return vec3<f32>(0.0, 0.0, -1.0);
    }
    return vec3<f32>(2.0 * q, 1.0 - r2) / (1.0 + r2);
}

fn dpsm_tile_uv(q: vec2<f32>, s: f32) -> vec2<f32> {
    return vec2<f32>(0.5 + 0.5 * q.x / s, 0.5 - 0.5 * q.y / s);
}

fn dpsm_tile_uv_to_q(uv: vec2<f32>, s: f32) -> vec2<f32> {
    return vec2<f32>((2.0 * uv.x - 1.0) * s, (1.0 - 2.0 * uv.y) * s);
}

// Solid angle per unit of q-area: 4 / (1 + |q|^2)^2, the Jacobian of dpsm_unproject.
fn dpsm_solid_angle_density(q: vec2<f32>) -> f32 {
    let d = 1.0 + dot(q, q);
    return 4.0 / (d * d);
}

// The angle between the direction at q and its hemisphere's pole: 2 atan|q|.
fn dpsm_polar_angle(q: vec2<f32>) -> f32 {
    return 2.0 * atan(length(q));
}

fn dpsm_angle_per_q(q: vec2<f32>) -> f32 {
    return 2.0 / (1.0 + dot(q, q));
}

fn dpsm_texel_angle(q: vec2<f32>, tile_size: f32, s: f32) -> f32 {
    return 2.0 * s / max(tile_size, 1.0) * dpsm_angle_per_q(q);
}

// 1 (nothing in range) for a NaN distance or a range that is not positive.
// The paraboloid radius of a spot's cone `outer_angle` radians across: tan(outer_angle / 4),
// with angles outside (0, pi] taken as pi (spot_zoom in Rust).
fn dpsm_spot_zoom(outer_angle: f32) -> f32 {
    let pi = 3.14159265358979;
    let a = select(pi, outer_angle, outer_angle > 0.0 && outer_angle <= pi);
    return min(tan(0.25 * a), 1.0);
}

// Whether the light-space direction d lies in the cone of paraboloid radius `zoom` about the
// front pole (in_cone in Rust).
fn dpsm_in_cone(d: vec3<f32>, zoom: f32) -> bool {
    let u = dpsm_sanitize_direction(d);
    return u.z >= 0.0 && 1.0 - u.z <= zoom * zoom * (1.0 + u.z);
}

fn dpsm_radial_depth(distance: f32, range: f32) -> f32 {
    let d = distance / range;
    if dpsm_is_nan(d) || !(range > 0.0) {
        return 1.0;
    }
    return clamp(d, 0.0, 1.0);
}

// The paraboloid vertex transform in homogeneous form, for a rasterizer: `local` is a point's
// offset from the light in its hemisphere's frame (metres), `s` the tile scale. x/w, y/w are
// q / s with q = local.xy / (|local| + local.z), the projection above scaled by |local|.
// w = |local| + local.z is never negative, so the rasterizer's clipping at the hemisphere plane
// (clip distance local.z) stays well defined. z/w is 1/2 everywhere, so depth clipping never
// drops a triangle whose vertices lie past the range; the fragment writes the radial depth.
fn dpsm_paraboloid_clip(local: vec3<f32>, s: f32) -> vec4<f32> {
    let w = length(local) + local.z;
    return vec4<f32>(local.x / s, local.y / s, 0.5 * w, w);
}
