//! The CPU twins of `shaders/exact_coverage.wgsl`: the bound of a triangle's image in a tile
//! ([`exact_bound`]) and the per-texel ray test ([`ray_triangle`]). The GPU runs the WGSL; these
//! are the same formulas in Rust, which the tests run against the WGSL in a compute shader and
//! which the bench's oracles use.
//!
//! - **The bound** ([`exact_bound`]). Each edge of a triangle lies in a plane through the
//!   light, so its direction set is an arc of a great circle, and the stereographic projection
//!   maps great circles to circles (or lines through the origin). The image of the triangle is
//!   then a region bounded by three circular arcs; it is bounded unless the triangle contains
//!   the antipode of the hemisphere's pole (which projects to infinity), and then its box is
//!   the box of its boundary: the three vertex images and the axis extremes of each edge's
//!   circle that lie on the edge's arc. Parts of the triangle behind the hemisphere plane
//!   project outside the unit disk, into the tile's corners and guard band, or outside the
//!   tile. Where the image reaches past the tile (or surrounds the antipode), the box is that
//!   of its part inside the tile: the same points where they lie inside, the edges' crossings
//!   of the tile's four sides, and the tile's corners whose direction lies in the triangle's
//!   cone. A big wall near the light's horizontal plane has an image running along the rim far
//!   past the tile; clamping its box to the tile kept most of the tile's corner in it.
//! - **The per-texel test** ([`ray_triangle`]). The texel's centre direction against the three
//!   light-space vertices, with edge functions that two triangles sharing an edge compute from
//!   the same two points in the same order (so they are exact negatives: no crack, no gap),
//!   and the hit distance written as the depth.

// Comparisons are written `!(x > t)` on purpose: a NaN must take the conservative branch.
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "`!(x > t)` sends a NaN down the conservative branch"
)]

use glam::{Vec2, Vec3, Vec4};

use crate::projection::{project_unit_front, unproject_finite_front};

/// Tolerances shared with `shaders/exact_coverage.wgsl`.
mod tol {
    /// The light is in a triangle's plane when `|det(a, b, c)| ≤ FLAT · |n| · max |v|`.
    pub(super) const FLAT: f32 = 1e-7;
    /// A vertex this close (in `1 + z`) to the antipode makes the bound the whole tile.
    pub(super) const ANTIPODE_VERTEX: f32 = 1e-6;
    /// An edge's great circle this close (sine of the angle) to the antipode, with the
    /// antipode between its endpoints, makes the bound the whole tile.
    pub(super) const ANTIPODE_EDGE: f32 = 1e-5;
    /// Slack of the arc membership test (in the cosines it compares).
    pub(super) const ARC: f32 = 1e-6;
    /// Shorter arcs (sine of their angle) are bounded by their endpoints and the margin.
    pub(super) const SHORT_ARC: f32 = 1e-7;
    /// Slack of the test that a tile corner's direction lies in a triangle's cone (in the edge
    /// functions of unit directions).
    pub(super) const CORNER: f32 = 1e-6;
}

fn add(b: Vec4, q: Vec2) -> Vec4 {
    Vec4::new(b.x.min(q.x), b.y.min(q.y), b.z.max(q.x), b.w.max(q.y))
}

/// Whether unit direction `d`, on the great circle of `a` and `b`, lies on their minor arc:
/// it is at least as close to each endpoint as the endpoints are to each other. (For arcs
/// over 120° this also admits a piece of the other arc, which only loosens the bound.)
fn on_arc(d: Vec3, a: Vec3, b: Vec3) -> bool {
    let ab = a.dot(b) - tol::ARC;
    d.dot(a) >= ab && d.dot(b) >= ab
}

/// Adds to `bx` the axis extremes of the image circle of the great circle through unit
/// directions `a` and `b` that lie on their minor arc (tested on the sphere, where it is well
/// conditioned, rather than against the image's chord) and inside the square `[−clip, clip]²`.
fn arc_extremes(mut bx: Vec4, a: Vec3, b: Vec3, clip: f32) -> Vec4 {
    let n = a.cross(b);
    let len = n.length();
    if !(len > tol::SHORT_ARC) {
        return bx;
    }
    // The circle n·d = 0 maps to |q − n.xy/n.z| = |n|/|n.z| (the sign of n does not matter).
    let m = if n.z < 0.0 { -n } else { n };
    if !(m.z > 1e-30 * len) {
        // A great circle through both poles maps to a line through the origin; the arc is
        // not through the antipode (exact_bound checked), so its image is the segment.
        return bx;
    }
    // c ± r on each axis, written without cancellation: (m.x − |m|) = −(m.y² + m.z²)/(m.x + |m|).
    let yz = m.y * m.y + m.z * m.z;
    let xz = m.x * m.x + m.z * m.z;
    let x_hi = if m.x >= 0.0 {
        (m.x + len) / m.z
    } else {
        yz / (m.z * (len - m.x))
    };
    let x_lo = if m.x <= 0.0 {
        (m.x - len) / m.z
    } else {
        -yz / (m.z * (m.x + len))
    };
    let y_hi = if m.y >= 0.0 {
        (m.y + len) / m.z
    } else {
        xz / (m.z * (len - m.y))
    };
    let y_lo = if m.y <= 0.0 {
        (m.y - len) / m.z
    } else {
        -xz / (m.z * (m.y + len))
    };
    let (cx, cy) = (m.x / m.z, m.y / m.z);
    for q in [
        Vec2::new(x_hi, cy),
        Vec2::new(x_lo, cy),
        Vec2::new(cx, y_hi),
        Vec2::new(cx, y_lo),
    ] {
        if in_square(q, clip) && on_arc(unproject_finite_front(q), a, b) {
            bx = add(bx, q);
        }
    }
    bx
}

/// Whether `q` lies in the square `[−s, s]²`.
fn in_square(q: Vec2, s: f32) -> bool {
    q.x.abs() <= s && q.y.abs() <= s
}

/// Adds to `bx` the points where the image of the minor arc from unit direction `a` to `b`
/// crosses the sides of the tile `[−s, s]²`. A side `q·u = x` (`u` an axis) is, on the sphere,
/// the plane `d·(u − x ẑ) = x`; it meets the arc's great circle (`d·n = 0`) on a line, which
/// meets the sphere in at most two points, kept where they lie on the arc and on the side.
fn side_crossings(mut bx: Vec4, a: Vec3, b: Vec3, s: f32) -> Vec4 {
    let n = a.cross(b).normalize_or_zero();
    if n == Vec3::ZERO {
        return bx;
    }
    for (axis, x) in [(Vec3::X, s), (Vec3::X, -s), (Vec3::Y, s), (Vec3::Y, -s)] {
        let g = axis - x * Vec3::Z;
        let line = n.cross(g);
        let len2 = line.length_squared();
        if !(len2 > 1e-12) {
            continue;
        }
        // The line's point nearest the origin, on both planes.
        let p0 = x * line.cross(n) / len2;
        let rest = 1.0 - p0.length_squared();
        if !(rest >= 0.0) {
            continue;
        }
        let t = (rest / len2).sqrt();
        for d in [p0 + t * line, p0 - t * line] {
            if !(1.0 + d.z > tol::ANTIPODE_VERTEX) || !on_arc(d, a, b) {
                continue;
            }
            let q = project_unit_front(d);
            let along = if axis == Vec3::X { q.y } else { q.x };
            if along.abs() <= s {
                // On the side itself (its own coordinate is x up to rounding).
                bx = add(
                    bx,
                    if axis == Vec3::X {
                        Vec2::new(x, along)
                    } else {
                        Vec2::new(along, x)
                    },
                );
            }
        }
    }
    bx
}

/// The box of the part of the image of the triangle with unit vertex directions `verts`
/// (`sg` the sign of its determinant) that lies inside the tile `[−s, s]²`, for an image that
/// reaches past the tile or surrounds the antipode: its extremes are vertex images, edge
/// circles' axis extremes, crossings of the edges with the tile's sides (all inside the tile)
/// or the tile's corners, which count where their direction lies in the triangle's cone. Empty
/// when the image misses the tile.
fn clip_to_tile(verts: [Vec3; 3], sg: f32, s: f32) -> Vec4 {
    let mut bx = Vec4::new(f32::MAX, f32::MAX, -f32::MAX, -f32::MAX);
    for k in 0..3 {
        let (p, q) = (verts[k], verts[(k + 1) % 3]);
        let image = project_unit_front(p);
        if in_square(image, s) {
            bx = add(bx, image);
        }
        bx = arc_extremes(bx, p, q, s);
        bx = side_crossings(bx, p, q, s);
    }
    for corner in [
        Vec2::new(-s, -s),
        Vec2::new(s, -s),
        Vec2::new(-s, s),
        Vec2::new(s, s),
    ] {
        let d = unproject_finite_front(corner);
        let inside = (0..3).all(|k| d.dot(verts[(k + 1) % 3].cross(verts[(k + 2) % 3])) * sg >= -tol::CORNER);
        if inside {
            bx = add(bx, corner);
        }
    }
    bx
}

/// A box in paraboloid coordinates, `(min.x, min.y, max.x, max.y)`; empty when
/// `min.x > max.x`.
pub type QBox = Vec4;

/// The empty [`QBox`].
pub const EMPTY_BOX: QBox = Vec4::new(1.0, 1.0, -1.0, -1.0);

/// The tile and light a bound is taken for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundTile {
    /// The tile scale: the tile covers `q ∈ [−s, s]²` (1 + the guard band).
    pub s: f32,
    /// A widening of the bound in q units (the passes use half a texel, `s / tile_size`).
    pub margin: f32,
    /// The light's range, metres.
    pub range: f32,
}

/// A conservative bound of the texels of a paraboloid tile whose centre rays can meet the
/// triangle `(a, b, c)`.
///
/// `[a, b, c]` are the triangle's vertices relative to the light in the hemisphere's frame
/// (metres, [`crate::projection::to_hemisphere`] of the light-space offsets); `tile` says
/// what the bound is taken for (see [`BoundTile`]).
///
/// Returns a [`QBox`] inside the tile (the box of the image's part inside it), or an empty
/// one when no texel ray can meet the triangle within range: the light lies in the triangle's
/// plane (it sees the triangle edge-on), the plane lies beyond `range`, or the image misses
/// the tile. The box is the whole tile when a vertex lies (nearly) at the antipode of the
/// pole, whose image is at infinity.
pub fn exact_bound([a, b, c]: [Vec3; 3], tile: BoundTile) -> QBox {
    let BoundTile { s, margin, range } = tile;
    let normal = (b - a).cross(c - a);
    let det = a.dot(b.cross(c));
    let nlen = normal.length();
    let scale = a.length().max(b.length()).max(c.length());
    if !(det.abs() > tol::FLAT * nlen * scale) || det.abs() >= range * nlen {
        return EMPTY_BOX;
    }
    let (ua, ub, uc) = (a.normalize(), b.normalize(), c.normalize());
    // All three vertices within the cap around the antipode whose image lies outside the tile
    // (|q| ≥ s√2, the tile's corners, is z ≤ −(2s² − 1)/(2s² + 1)): the cap is convex, so
    // the whole triangle is in it and misses the tile.
    // For a spot's zoomed tile (s < 1/√2) the cap is more than a hemisphere, which no longer
    // holds the spherical triangle between its vertices: stop at the hemisphere.
    let behind = (-(2.0 * s * s - 1.0) / (2.0 * s * s + 1.0)).min(0.0);
    if ua.z < behind && ub.z < behind && uc.z < behind {
        return EMPTY_BOX;
    }
    if let Some(bx) = small_bound(ua, ub, uc) {
        return finish(bx, s, margin);
    }
    let tile = Vec4::new(-s, -s, s, s);
    let sg = det.signum();
    let verts = [ua, ub, uc];
    if verts.iter().any(|u| 1.0 + u.z <= tol::ANTIPODE_VERTEX) {
        return tile;
    }
    // The antipode (0, 0, −1) inside the triangle's cone (every edge function has det's sign),
    // or an arc through (or grazing) it: the image runs off to infinity, and only its part in
    // the tile is bounded.
    let e = [ub.cross(uc).z, uc.cross(ua).z, ua.cross(ub).z].map(|z| -z * sg);
    let unbounded = e.iter().all(|&x| x > 0.0)
        || (0..3).any(|k| {
            let (p, q) = (verts[k], verts[(k + 1) % 3]);
            let n = p.cross(q);
            n.z.abs() <= tol::ANTIPODE_EDGE * n.length() && on_arc(Vec3::NEG_Z, p, q)
        });
    if unbounded {
        return finish(clip_to_tile(verts, sg, s), s, margin);
    }
    let mut bx = Vec4::new(f32::MAX, f32::MAX, -f32::MAX, -f32::MAX);
    for k in 0..3 {
        let (p, q) = (verts[k], verts[(k + 1) % 3]);
        bx = add(bx, project_unit_front(p));
        bx = arc_extremes(bx, p, q, f32::MAX);
    }
    // An image that reaches past the tile: bound its part inside instead of clamping.
    if !(in_square(bx.truncate().truncate(), s) && in_square(Vec2::new(bx.z, bx.w), s)) {
        bx = clip_to_tile(verts, sg, s);
    }
    finish(bx, s, margin)
}

/// `bx` widened by `margin` and clamped to the tile `[−s, s]²`; empty if nothing is left.
fn finish(bx: Vec4, s: f32, margin: f32) -> QBox {
    let bx = Vec4::new(
        (bx.x - margin).max(-s),
        (bx.y - margin).max(-s),
        (bx.z + margin).min(s),
        (bx.w + margin).min(s),
    );
    if bx.x > bx.z || bx.y > bx.w {
        EMPTY_BOX
    } else {
        bx
    }
}

/// The cheap bound of a small triangle (unit vertex directions `ua`, `ub`, `uc`), or `None`
/// when the triangle is not small enough for it.
///
/// The triangle lies in its bounding cap (centre the normalized sum of its vertices, radius
/// `α` the widest vertex angle; a cap under a hemisphere is convex on the sphere). When the cap
/// excludes the antipode, its image is the disk whose diameter joins the images of the cap's
/// nearest and farthest points from the pole, `tan((θ ∓ α)/2)` along the cap's azimuth. Where
/// also `α (1 + r²) < 1` (`r` the far point's image radius), every edge's image is shorter
/// than π, so it is the minor arc of its image circle (whose radius, `|n|/|n.z|`, is at
/// least one) and strays from its chord by at most `chord² |n.z| / (4 |n|)`. The bound is the
/// vertex box widened by that sagitta, cut by the disk's box: tight for slivers and small triangles
/// alike, at a fraction of the cost of the circles' extremes.
fn small_bound(ua: Vec3, ub: Vec3, uc: Vec3) -> Option<Vec4> {
    let sum = ua + ub + uc;
    let sum_len = sum.length();
    if !(sum_len > 1e-3) {
        return None;
    }
    let centre = sum / sum_len;
    let cos_a = centre.dot(ua).min(centre.dot(ub)).min(centre.dot(uc)).min(1.0);
    let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
    let (ct, st) = (centre.z, Vec2::new(centre.x, centre.y).length());
    let (cos_far, sin_far) = (ct * cos_a - st * sin_a, st * cos_a + ct * sin_a);
    if !(cos_a > 0.0 && 1.0 + cos_far > 1e-3) {
        return None;
    }
    let r_far = sin_far / (1.0 + cos_far);
    // α ≤ (π/2) sin α on [0, π/2].
    if !(std::f32::consts::FRAC_PI_2 * sin_a * (1.0 + r_far * r_far) < 1.0) {
        return None;
    }
    let (cos_near, sin_near) = (ct * cos_a + st * sin_a, st * cos_a - ct * sin_a);
    let r_near = sin_near / (1.0 + cos_near);
    let u = if st > 1e-12 {
        Vec2::new(centre.x, centre.y) / st
    } else {
        Vec2::X
    };
    let mid = u * (0.5 * (r_near + r_far));
    let rad = 0.5 * (r_far - r_near);
    let (qa, qb, qc) = (
        project_unit_front(ua),
        project_unit_front(ub),
        project_unit_front(uc),
    );
    let mut sag = 0.0f32;
    for (p, q, ip, iq) in [(ua, ub, qa, qb), (ub, uc, qb, qc), (uc, ua, qc, qa)] {
        let n = p.cross(q);
        let len = n.length();
        if len > 0.0 {
            sag = sag.max(ip.distance_squared(iq) * n.z.abs() / (4.0 * len));
        }
    }
    let lo = qa.min(qb).min(qc) - sag;
    let hi = qa.max(qb).max(qc) + sag;
    Some(Vec4::new(
        lo.x.max(mid.x - rad),
        lo.y.max(mid.y - rad),
        hi.x.min(mid.x + rad),
        hi.y.min(mid.y + rad),
    ))
}

/// The edge function of the edge from `p` to `q` for direction `d`: `d · (p × q)`, computed
/// from the two points in one canonical order, so that the edge `(q, p)` of a neighbour gets
/// exactly the negated value (a shared edge neither cracks nor leaves a gap).
fn edge(d: Vec3, p: Vec3, q: Vec3) -> f32 {
    let swap = (q.x, q.y, q.z) < (p.x, p.y, p.z);
    let (lo, hi) = if swap { (q, p) } else { (p, q) };
    let e = d.dot(lo.cross(hi));
    if swap {
        -e
    } else {
        e
    }
}

/// The distance along unit direction `d` from the light (the origin) to the triangle
/// `(a, b, c)` (vertices relative to the light, any frame, metres), or `None` when the ray
/// misses it. A ray through an edge or a vertex hits (both triangles that share it, then).
pub fn ray_triangle(d: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Option<f32> {
    let det = a.dot(b.cross(c));
    let (e0, e1, e2) = (edge(d, b, c), edge(d, c, a), edge(d, a, b));
    let sum = e0 + e1 + e2;
    // d = αa + βb + γc has e0 = α det, e1 = β det, e2 = γ det: a hit in front of the light
    // when all three share det's sign.
    let hit = if det > 0.0 {
        e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0 && sum > 0.0
    } else if det < 0.0 {
        e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0 && sum < 0.0
    } else {
        false
    };
    hit.then(|| det / sum)
}

/// The weights of `a`, `b`, `c` where the ray along `d` meets the plane of the triangle
/// (the edge functions of [`ray_triangle`] over their sum); zero for a ray in the plane. The
/// twin of `dpsm_ray_weights`.
pub fn ray_weights(d: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let e = Vec3::new(edge(d, b, c), edge(d, c, a), edge(d, a, b));
    let sum = e.x + e.y + e.z;
    if sum == 0.0 {
        Vec3::ZERO
    } else {
        e / sum
    }
}

/// The mip level an alpha mask ([`crate::AlphaMask`]) is read at where a texel's centre ray
/// meets a triangle: half the log2 of the texel's footprint on the triangle, in mask texels.
/// The footprint is the texel's solid angle `omega` (steradians) at the hit's distance `t`
/// along the unit ray `d`, over the cosine of incidence (at least 1/64), and the triangle
/// `[a, b, c]` maps world area to mask texels as its UVs `uvs` times the mask's `size` (in
/// texels) do. Unclamped: a sampler clamps it to the mask's levels. The twin of
/// `dpsm_mask_lod`; with the texel's solid angle from [`crate::projection::solid_angle_density`]
/// at its centre times its area in q, `(2s / tile_size)²`.
pub fn mask_lod(
    omega: f32,
    t: f32,
    d: Vec3,
    [a, b, c]: [Vec3; 3],
    uvs: [glam::Vec2; 3],
    size: glam::Vec2,
) -> f32 {
    let n = (b - a).cross(c - a);
    let world2 = n.length();
    let cosine = (d.dot(n).abs() / world2.max(1e-30)).max(1.0 / 64.0);
    let duv0 = (uvs[1] - uvs[0]) * size;
    let duv1 = (uvs[2] - uvs[0]) * size;
    let texels2 = (duv0.x * duv1.y - duv0.y * duv1.x).abs();
    let footprint = t * t * omega / cosine * texels2 / world2.max(1e-30);
    0.5 * footprint.max(1e-30).log2()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_hits_inside_and_misses_outside() {
        let (a, b, c) = (
            Vec3::new(-1.0, -1.0, 2.0),
            Vec3::new(1.0, -1.0, 2.0),
            Vec3::new(0.0, 1.0, 2.0),
        );
        assert_eq!(ray_triangle(Vec3::Z, a, b, c), Some(2.0));
        assert_eq!(ray_triangle(Vec3::Z, a, c, b), Some(2.0));
        assert_eq!(ray_triangle(Vec3::NEG_Z, a, b, c), None);
        assert_eq!(ray_triangle(Vec3::new(0.8, 0.0, 0.6), a, b, c), None);
        // Through the plane at 45°: distance 2√2.
        let d = Vec3::new(0.0, -0.5, 2.0).normalize();
        let t = ray_triangle(d, a, b, c).unwrap();
        assert!((t - Vec3::new(0.0, -0.5, 2.0).length()).abs() < 1e-6);
    }

    #[test]
    fn shared_edges_are_exact_negatives() {
        let (p, q) = (Vec3::new(0.3, -1.7, 2.2), Vec3::new(-0.9, 0.4, 1.1));
        for d in [
            Vec3::X,
            Vec3::new(0.1, 0.2, 0.9).normalize(),
            Vec3::new(-0.7, 0.1, 0.2),
        ] {
            assert_eq!(edge(d, p, q), -edge(d, q, p));
        }
    }

    #[test]
    fn bound_of_a_triangle_at_the_pole_is_its_vertex_box() {
        // Three directions around the pole: the arcs bulge outwards by at most their sagitta,
        // which the margin of 0 does not hide.
        let (a, b, c) = (
            Vec3::new(-0.1, -0.1, 1.0),
            Vec3::new(0.1, -0.1, 1.0),
            Vec3::new(0.0, 0.1, 1.0),
        );
        let bx = exact_bound(
            [a, b, c],
            BoundTile {
                s: 1.0,
                margin: 0.0,
                range: 10.0,
            },
        );
        let qa = project_unit_front(a.normalize());
        assert!(bx.x <= qa.x && bx.y <= qa.y && bx.z >= -qa.x, "{bx:?}");
        assert!(bx.z - bx.x < 0.2, "{bx:?}");
    }

    #[test]
    fn degenerate_and_far_triangles_are_empty() {
        let (a, b, c) = (
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(-1.0, -1.0, 0.0),
        );
        // The light in the plane z = 0 of the triangle.
        assert_eq!(
            exact_bound(
                [a, b, c],
                BoundTile {
                    s: 1.0,
                    margin: 0.0,
                    range: 10.0
                }
            ),
            EMPTY_BOX
        );
        let z = Vec3::new(0.0, 0.0, 20.0);
        assert_eq!(
            exact_bound(
                [a + z, b + z, c + z],
                BoundTile {
                    s: 1.0,
                    margin: 0.0,
                    range: 10.0
                }
            ),
            EMPTY_BOX
        );
        assert_ne!(
            exact_bound(
                [a + z, b + z, c + z],
                BoundTile {
                    s: 1.0,
                    margin: 0.0,
                    range: 30.0
                }
            ),
            EMPTY_BOX
        );
    }

    #[test]
    fn a_triangle_around_the_antipode_takes_the_whole_tile() {
        // A big one reaching up to 10° below the rim: its image is everything outside a small
        // region, so all of the tile.
        let (a, b, c) = (
            Vec3::new(-4.0, -4.0, -1.0),
            Vec3::new(4.0, -4.0, -1.0),
            Vec3::new(0.0, 4.0, -1.0),
        );
        assert_eq!(
            exact_bound(
                [a, b, c],
                BoundTile {
                    s: 1.2,
                    margin: 0.0,
                    range: 10.0
                }
            ),
            Vec4::new(-1.2, -1.2, 1.2, 1.2)
        );
        // A small one within 30° of the antipode: its image lies past the tile's corners
        // (|q| ≥ cot 15° = 3.7 > 1.2·√2), so nothing.
        let (a, b, c) = (
            Vec3::new(-1.0, -1.0, -4.0),
            Vec3::new(1.0, -1.0, -4.0),
            Vec3::new(0.0, 1.0, -4.0),
        );
        assert_eq!(
            exact_bound(
                [a, b, c],
                BoundTile {
                    s: 1.2,
                    margin: 0.0,
                    range: 10.0
                }
            ),
            EMPTY_BOX
        );
    }
}
