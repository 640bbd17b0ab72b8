//! The paraboloid projection: the one home of the dual-paraboloid math on the CPU.
//!
//! `shaders/projection.wgsl` holds the same functions, line for line, for the GPU; a test runs
//! them in a compute shader and compares them with these. Nobody else writes `xy / (1 + z)`.
//!
//! # Conventions
//!
//! - **Light frame.** A light has a world position and an orientation (a unit quaternion `R`).
//!   The light-space direction of a world point `p` is `d = R⁻¹ (p − position) / |p − position|`.
//!   The default orientation ([`LightFrame::DEFAULT_ORIENTATION`]) points light-space +Z at
//!   world −Y, so the floor below a ceiling light falls in one hemisphere.
//! - **Hemispheres.** Front is `d.z ≥ 0`, back is `d.z < 0`. The back hemisphere is encoded
//!   through the half turn about light-space Y, `d' = (−d.x, d.y, −d.z)`: a rotation, so the back
//!   map is not mirrored.
//! - **Paraboloid coordinates.** `q = d.xy / (1 + d.z)` for a direction already in its
//!   hemisphere's frame: the stereographic projection, conformal, `|q| ≤ 1` on the hemisphere
//!   and `|q| = 1` on the rim (`d.z = 0`). Inverse: `d = (2q.x, 2q.y, 1 − |q|²) / (1 + |q|²)`,
//!   valid for any `q` (`|q| > 1` lands past the rim, in the other hemisphere).
//! - **Tiles.** A tile covers `q ∈ [−s, s]²` with `s = 1 + guard` ([`guard_scale`]).
//!   Texel (0, 0) is top-left: `u = 0.5 + 0.5·q.x/s`, `v = 0.5 − 0.5·q.y/s`.
//! - **Depth.** Radial distance over range, linear in `[0, 1]` ([`radial_depth`]).
//!
//! # Example
//!
//! ```
//! use dpsm::projection::{project, tile_uv, unproject, Hemisphere, LightFrame};
//! use glam::Vec3;
//!
//! // A ceiling light: the floor straight below is the centre of the front hemisphere.
//! let light = LightFrame::new(Vec3::new(0.0, 3.0, 0.0));
//! let (h, q) = project(light.direction(Vec3::ZERO));
//! assert_eq!(h, Hemisphere::Front);
//! assert!(q.length() < 1e-6);
//! assert_eq!(tile_uv(q, 1.0), glam::Vec2::splat(0.5));
//!
//! // A point level with the light lies on the rim, |q| = 1; the inverse gives its direction back.
//! let d = light.direction(Vec3::new(4.0, 3.0, 0.0));
//! let (h, q) = project(d);
//! assert!((q.length() - 1.0).abs() < 1e-6);
//! assert!(unproject(q, h).distance(d) < 1e-6);
//! ```
//!
//! # Degenerate input
//!
//! No function here panics. The direction functions ([`sanitize_direction`], [`project`],
//! [`project_in`], [`unproject`], [`LightFrame::direction`]) never return NaN, whatever their
//! input: a direction with a NaN component, or whose largest component magnitude is below
//! `f32::MIN_POSITIVE` (zero and subnormals, which GPUs flush to zero), is taken as the front
//! pole `(0, 0, 1)`; a direction with infinite components points along the signs of its
//! infinite components (`(∞, 1, 0)` is `+X`). Paraboloid coordinates with a NaN component
//! unproject to the pole of their hemisphere, infinite (or overflowing) ones to its antipode,
//! which [`project_in`] maps to `(f32::MAX, 0)`, outside every tile. [`radial_depth`] is 1
//! (nothing in range) for a NaN distance or a range that is not positive. The tile functions
//! expect finite `q` and a scale `s ≥ 1` from [`guard_scale`].

use glam::{Quat, Vec2, Vec3};

/// One of the two hemispheres of a light.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Hemisphere {
    /// Light-space `d.z ≥ 0`.
    Front = 0,
    /// Light-space `d.z < 0`, encoded through the half turn about light-space Y.
    Back = 1,
}

impl Hemisphere {
    /// Both hemispheres, front first (the order of a light's two tiles).
    pub const BOTH: [Hemisphere; 2] = [Hemisphere::Front, Hemisphere::Back];

    /// The other hemisphere.
    pub fn other(self) -> Hemisphere {
        match self {
            Hemisphere::Front => Hemisphere::Back,
            Hemisphere::Back => Hemisphere::Front,
        }
    }

    /// 0 for front, 1 for back: the value the shaders use.
    pub fn index(self) -> u32 {
        self as u32
    }
}

/// Where a light is and how its hemispheres are turned, in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightFrame {
    /// World-space position of the light, metres.
    pub position: Vec3,
    /// Unit quaternion taking light-space vectors to world space.
    pub orientation: Quat,
}

impl LightFrame {
    /// The default orientation: a quarter turn about world X, so light-space +Z is world −Y
    /// (the front hemisphere looks down) and light-space +Y is world +Z.
    pub const DEFAULT_ORIENTATION: Quat = Quat::from_xyzw(
        std::f32::consts::FRAC_1_SQRT_2,
        0.0,
        0.0,
        std::f32::consts::FRAC_1_SQRT_2,
    );

    /// A light at `position` (world space, metres) with the default orientation.
    pub fn new(position: Vec3) -> Self {
        Self {
            position,
            orientation: Self::DEFAULT_ORIENTATION,
        }
    }

    /// A light at `position` whose front hemisphere is centred on the world direction `axis`.
    ///
    /// `axis` need not be unit length; a zero or NaN axis gives the default orientation, an
    /// infinite one points along the signs of its infinite components.
    /// The turn about the axis is the shortest arc from light-space +Z, so it is not specified
    /// beyond that; use [`LightFrame::orientation`] directly to control it.
    pub fn looking(position: Vec3, axis: Vec3) -> Self {
        let degenerate = axis.is_nan() || axis.abs().max_element() < f32::MIN_POSITIVE;
        let orientation = if degenerate {
            Self::DEFAULT_ORIENTATION
        } else {
            // Sanitized, so axes whose length overflows f32 still count.
            Quat::from_rotation_arc(Vec3::Z, sanitize_direction(axis))
        };
        Self {
            position,
            orientation,
        }
    }

    /// The light-space offset of the world point `p`: `R⁻¹ (p − position)`, metres, not
    /// normalized (its length is the radial distance).
    pub fn to_light(&self, p: Vec3) -> Vec3 {
        rotate_inverse(self.orientation, p - self.position)
    }

    /// The world-space vector of the light-space vector `v` (rotation only, no translation).
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        rotate(self.orientation, v)
    }

    /// The unit light-space direction of the world point `p` (see [`sanitize_direction`] for
    /// `p` at the light itself).
    pub fn direction(&self, p: Vec3) -> Vec3 {
        sanitize_direction(self.to_light(p))
    }
}

impl Default for LightFrame {
    fn default() -> Self {
        Self::new(Vec3::ZERO)
    }
}

/// Rotates `v` by the unit quaternion `q`; the same formula as `dpsm_rotate` in WGSL.
pub fn rotate(q: Quat, v: Vec3) -> Vec3 {
    let u = Vec3::new(q.x, q.y, q.z);
    let t = 2.0 * u.cross(v);
    v + q.w * t + u.cross(t)
}

/// Rotates `v` by the inverse of the unit quaternion `q`; the same as `dpsm_rotate_inverse`.
pub fn rotate_inverse(q: Quat, v: Vec3) -> Vec3 {
    rotate(Quat::from_xyzw(-q.x, -q.y, -q.z, q.w), v)
}

/// Returns `v` scaled to unit length, with the documented fallbacks for degenerate input
/// (module docs): NaN or (near) zero gives `(0, 0, 1)`, infinite components give the direction
/// of their signs. Scales by the largest component first, so no finite input overflows.
pub fn sanitize_direction(v: Vec3) -> Vec3 {
    if v.is_nan() {
        return Vec3::Z;
    }
    let a = v.abs();
    let inf = Vec3::new(
        if a.x.is_infinite() { v.x.signum() } else { 0.0 },
        if a.y.is_infinite() { v.y.signum() } else { 0.0 },
        if a.z.is_infinite() { v.z.signum() } else { 0.0 },
    );
    let w = if inf != Vec3::ZERO { inf } else { v };
    let m = w.abs().max_element();
    if m < f32::MIN_POSITIVE {
        return Vec3::Z;
    }
    let s = w / m;
    s / s.length()
}

/// The hemisphere a light-space direction falls in: front when `d.z ≥ 0` (so `−0.0` is front).
pub fn hemisphere_of(d: Vec3) -> Hemisphere {
    if d.z >= 0.0 {
        Hemisphere::Front
    } else {
        Hemisphere::Back
    }
}

/// Expresses the light-space vector `d` in the frame of hemisphere `h`: unchanged for front,
/// the half turn about Y `(−x, y, −z)` for back. It is its own inverse.
pub fn to_hemisphere(d: Vec3, h: Hemisphere) -> Vec3 {
    match h {
        Hemisphere::Front => d,
        Hemisphere::Back => Vec3::new(-d.x, d.y, -d.z),
    }
}

/// Paraboloid coordinates of the light-space direction `d` in hemisphere `h`, whether or not
/// `d` lies in it: `|q| ≤ 1` inside, `> 1` past the rim. `d` is sanitized first. The exact
/// antipode of `h`'s pole, where the projection is unbounded, gives `(f32::MAX, 0)`: finite,
/// outside every tile, and [`unproject`] takes it back to the antipode. Use [`project`] to
/// pick the hemisphere.
pub fn project_in(d: Vec3, h: Hemisphere) -> Vec2 {
    let l = to_hemisphere(sanitize_direction(d), h);
    let den = 1.0 + l.z;
    if den < f32::MIN_POSITIVE {
        return Vec2::new(f32::MAX, 0.0);
    }
    Vec2::new(l.x / den, l.y / den)
}

/// The hemisphere of the light-space direction `d` and its paraboloid coordinates there
/// (`|q| ≤ 1`). `d` need not be unit length; degenerate input follows the module docs.
pub fn project(d: Vec3) -> (Hemisphere, Vec2) {
    let s = sanitize_direction(d);
    let h = hemisphere_of(s);
    (h, project_in(s, h))
}

/// [`project_in`] of a unit direction `u` already in the front hemisphere's frame, without its
/// sanitising: `u.xy / (1 + u.z)`, finite for every unit direction but the antipode (where the
/// denominator is clamped to the smallest normal float). For hot loops whose input is known
/// good (the exact coverage bound).
pub fn project_unit_front(u: Vec3) -> Vec2 {
    Vec2::new(u.x, u.y) / (1.0 + u.z).max(f32::MIN_POSITIVE)
}

/// [`unproject`] into the front hemisphere for a finite `q`, without its NaN handling: the
/// antipode once `|q|²` passes 1e30 (where the formula loses every digit anyway).
pub fn unproject_finite_front(q: Vec2) -> Vec3 {
    let r2 = q.length_squared();
    if r2 > 1e30 {
        return Vec3::NEG_Z;
    }
    Vec3::new(2.0 * q.x, 2.0 * q.y, 1.0 - r2) / (1.0 + r2)
}

/// The unit light-space direction at paraboloid coordinates `q` of hemisphere `h`: the inverse
/// of [`project_in`]. Any finite `q` is valid; `|q| > 1` gives a direction past the rim. A `q`
/// with a NaN component gives the pole of `h`; one whose `|q|²` overflows gives the antipode.
pub fn unproject(q: Vec2, h: Hemisphere) -> Vec3 {
    if q.is_nan() {
        return to_hemisphere(Vec3::Z, h);
    }
    let r2 = q.dot(q);
    let l = if r2.is_finite() {
        Vec3::new(2.0 * q.x, 2.0 * q.y, 1.0 - r2) / (1.0 + r2)
    } else {
        Vec3::NEG_Z
    };
    to_hemisphere(l, h)
}

/// The tile scale `s = 1 + guard`: a tile covers `q ∈ [−s, s]²`. A negative or non-finite
/// guard counts as zero.
pub fn guard_scale(guard: f32) -> f32 {
    if guard.is_finite() && guard > 0.0 {
        1.0 + guard
    } else {
        1.0
    }
}

/// Tile texture coordinates (`[0, 1]²` over the tile, top-left origin, v down) of paraboloid
/// coordinates `q` in a tile of scale `s` ([`guard_scale`]).
pub fn tile_uv(q: Vec2, s: f32) -> Vec2 {
    Vec2::new(0.5 + 0.5 * q.x / s, 0.5 - 0.5 * q.y / s)
}

/// The inverse of [`tile_uv`]: paraboloid coordinates of tile coordinates `uv`.
pub fn tile_uv_to_q(uv: Vec2, s: f32) -> Vec2 {
    Vec2::new((2.0 * uv.x - 1.0) * s, (1.0 - 2.0 * uv.y) * s)
}

/// Paraboloid coordinates of the centre of texel `(x, y)` of a `tile_size`-texel tile of scale
/// `s`; texel (0, 0) is the top-left one.
pub fn texel_center_q(x: u32, y: u32, tile_size: u32, s: f32) -> Vec2 {
    let n = tile_size.max(1) as f32;
    tile_uv_to_q(Vec2::new((x as f32 + 0.5) / n, (y as f32 + 0.5) / n), s)
}

/// Solid angle per unit of q-area at `q`, steradians: `4 / (1 + |q|²)²` (4 at the pole, 1 on
/// the rim). This is the Jacobian of [`unproject`].
pub fn solid_angle_density(q: Vec2) -> f32 {
    let d = 1.0 + q.dot(q);
    4.0 / (d * d)
}

/// The angle between the direction at paraboloid coordinates `q` and its hemisphere's pole,
/// radians: `2·atan|q|` (0 at the pole, π/2 on the rim, up to π past it). The twin of
/// `dpsm_polar_angle`.
pub fn polar_angle(q: Vec2) -> f32 {
    2.0 * q.length().atan()
}

/// Angle subtended per unit of q-length at `q`, radians: `2 / (1 + |q|²)`; the square root of
/// [`solid_angle_density`], since the projection is conformal.
pub fn angle_per_q(q: Vec2) -> f32 {
    2.0 / (1.0 + q.dot(q))
}

/// The angular size of one texel at `q` in a `tile_size`-texel tile of scale `s`, radians:
/// `(2s / tile_size) · 2 / (1 + |q|²)`. Times the radial distance it is the texel's footprint
/// in metres, which scales the shadow biases.
pub fn texel_angle(q: Vec2, tile_size: u32, s: f32) -> f32 {
    2.0 * s / tile_size.max(1) as f32 * angle_per_q(q)
}

/// The exact solid angle of texel `(x, y)` of a `tile_size`-texel tile of scale `s`,
/// steradians, from the spherical quadrilateral between its four corner directions (not from
/// [`solid_angle_density`]). Texels wholly or partly past the rim count the part of the sphere
/// that they map to.
pub fn texel_solid_angle(x: u32, y: u32, tile_size: u32, s: f32) -> f32 {
    let n = tile_size.max(1) as f64;
    let corner = |cx: f64, cy: f64| {
        let q = tile_uv_to_q(Vec2::new((cx / n) as f32, (cy / n) as f32), s);
        unproject(q, Hemisphere::Front).as_dvec3()
    };
    let (x, y) = (x as f64, y as f64);
    let a = corner(x, y);
    let b = corner(x + 1.0, y);
    let c = corner(x + 1.0, y + 1.0);
    let d = corner(x, y + 1.0);
    (spherical_triangle(a, b, c) + spherical_triangle(a, c, d)) as f32
}

/// Solid angle of the spherical triangle between unit vectors (Van Oosterom & Strackee).
fn spherical_triangle(a: glam::DVec3, b: glam::DVec3, c: glam::DVec3) -> f64 {
    let num = a.dot(b.cross(c)).abs();
    let den = 1.0 + a.dot(b) + b.dot(c) + c.dot(a);
    2.0 * num.atan2(den)
}

/// The paraboloid radius of a spot light's cone: a cone `outer_angle` radians across about the
/// front pole covers the disk `|q| ≤ tan(outer_angle / 4)` (its edge lies at the polar angle
/// `outer_angle / 2`, and `|q| = tan(polar angle / 2)`); 1 for a hemisphere (`π`). A spot's
/// tile covers `q ∈ [−s, s]²` with `s = spot_zoom · (1 + guard)`, so the cone's disk touches
/// the tile's edges and the corners hold real data. Angles outside `(0, π]` (and NaN) are
/// taken as `π`. The twin of `dpsm_spot_zoom`.
pub fn spot_zoom(outer_angle: f32) -> f32 {
    let a = if outer_angle > 0.0 && outer_angle <= std::f32::consts::PI {
        outer_angle
    } else {
        std::f32::consts::PI
    };
    (0.25 * a).tan().min(1.0)
}

/// Whether the light-space direction `d` lies in the cone of paraboloid radius `zoom`
/// ([`spot_zoom`]) about the front pole: `d` in the front hemisphere and `|q| ≤ zoom`. `d` is
/// sanitized first. The twin of `dpsm_in_cone`.
pub fn in_cone(d: Vec3, zoom: f32) -> bool {
    let u = sanitize_direction(d);
    // |q|² = (1 − z) / (1 + z) ≤ zoom², without the division: (1 − z) ≤ zoom² (1 + z).
    u.z >= 0.0 && 1.0 - u.z <= zoom * zoom * (1.0 + u.z)
}

/// The stored depth of a point at radial distance `distance` (metres) from a light of range
/// `range` (metres): `distance / range`, 1 at the range and beyond it (as the cleared atlas),
/// and 1 for a NaN distance or a range that is not a positive number.
pub fn radial_depth(distance: f32, range: f32) -> f32 {
    let d = distance / range;
    if d.is_nan() || range.is_nan() || range <= 0.0 {
        return 1.0;
    }
    d.clamp(0.0, 1.0)
}

/// The paraboloid vertex transform in homogeneous form, the twin of `dpsm_paraboloid_clip`:
/// `local` is a point's offset from the light in its hemisphere's frame (metres, see
/// [`to_hemisphere`]), `s` the tile scale, `range` the light range (metres). Returns clip
/// coordinates whose `x/w, y/w` are `q / s` (`q` as [`project_in`] gives for the point's
/// direction); `w = |local| + local.z ≥ 0`. `z/w` is ½ for every point, so the rasterizer's
/// depth clipping never drops a triangle (not even one whose vertices all lie past the range
/// while its middle is in it): the fragment shader writes the radial depth itself.
pub fn paraboloid_clip(local: Vec3, s: f32) -> glam::Vec4 {
    let w = local.length() + local.z;
    glam::Vec4::new(local.x / s, local.y / s, 0.5 * w, w)
}
