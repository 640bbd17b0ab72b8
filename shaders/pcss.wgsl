// dpsm::pcss: the filter policy, the texel-ray test and the percentage-closer soft shadow math
// (Fernando 2005, in the light's angles) that dpsm::shadow (paraboloid coordinates) and
// dpsm::cube_shadow (directions across the receiver) share. WGSL has no function pointers, so each lookup keeps its own loops
// and taps (how a disk point becomes a texel and is compared) and calls these for the rest: the
// spiral, the disk widths, the halving of the comparison depth, the blocker mean and the
// penumbra. All angles are radians.

const DPSM_MAX_TAPS: u32 = 64u;
// The widest soft-shadow filter, texels (MAX_SOFT_RADIUS in Rust).
const DPSM_MAX_SOFT_RADIUS: f32 = 24.0;
const DPSM_GOLDEN_ANGLE: f32 = 2.39996323;
// The number of halvings that find a blocker's depth in a soft lookup's search (to 1/32 of
// the receiver's distance).
const DPSM_BLOCKER_STEPS: u32 = 5u;

// A light's PCF tap count, clamped to what a lookup takes.
fn dpsm_pcf_taps(pcf_taps: u32) -> u32 {
    return clamp(pcf_taps, 1u, DPSM_MAX_TAPS);
}

// The disk's turn, radians, from `rotation` in [0, 1).
fn dpsm_pcf_turn(rotation: f32) -> f32 {
    return rotation * 6.28318531;
}

// Golden-angle spiral point `i` of `taps` on a disk of `radius`, turned by `turn` radians, in
// polar form: (distance from the centre, in `radius`'s units; angle, radians).
fn dpsm_spiral(i: u32, taps: u32, radius: f32, turn: f32) -> vec2<f32> {
    let rho = sqrt((f32(i) + 0.5) / f32(taps)) * radius;
    return vec2<f32>(rho, f32(i) * DPSM_GOLDEN_ANGLE + turn);
}

// A soft lookup's disks, radians from the light: the narrowest (the light's pcf_radius) and the
// widest (DPSM_MAX_SOFT_RADIUS texels) filter, the blocker search's (half-angle R/d, clamped
// between them) and how many taps search (half the filter's: the blocker depth is a mean, it
// needs fewer).
struct DpsmSoftDisks {
    smallest: f32,
    widest: f32,
    search: f32,
    search_taps: u32,
}

// The disks for a light of radius `light_radius` seen from distance `d`, with `texel_angle`
// radians per texel at the receiver and `taps` filter taps.
fn dpsm_soft_disks(light_radius: f32, pcf_radius: f32, texel_angle: f32, d: f32, taps: u32) -> DpsmSoftDisks {
    var s: DpsmSoftDisks;
    s.smallest = pcf_radius * texel_angle;
    s.widest = max(DPSM_MAX_SOFT_RADIUS * texel_angle, s.smallest);
    s.search_taps = max(taps / 2u, 1u);
    s.search = clamp(light_radius / d, s.smallest, s.widest);
    return s;
}

// A blocked search tap finds its blocker's depth by halving the comparison depth between 0 and
// the tap's reference (the maps are read only through comparisons, as every backend allows):
// start with dpsm_blocker_bracket, compare DPSM_BLOCKER_STEPS times at dpsm_blocker_mid and
// narrow with dpsm_blocker_halve; the final mid is the depth. x = lo, y = hi.
fn dpsm_blocker_bracket(reference: f32) -> vec2<f32> {
    return vec2<f32>(0.0, reference);
}

fn dpsm_blocker_mid(bracket: vec2<f32>) -> f32 {
    return 0.5 * (bracket.x + bracket.y);
}

// Narrows the bracket by the comparison `lit` at its mid: shadowed there, the blocker is nearer.
fn dpsm_blocker_halve(bracket: vec2<f32>, lit: f32) -> vec2<f32> {
    let mid = dpsm_blocker_mid(bracket);
    if lit < 0.5 {
        return vec2<f32>(bracket.x, mid);
    }
    return vec2<f32>(mid, bracket.y);
}

// The search's running sums: blocked weight, and blocker depth (over range) weighted by it.
struct DpsmBlockers {
    blocked: f32,
    depth_sum: f32,
}

// Adds a search tap blocked by `b` (1 minus its comparison) at blocker depth `depth`.
fn dpsm_blockers_add(sums: DpsmBlockers, b: f32, depth: f32) -> DpsmBlockers {
    var s = sums;
    s.blocked += b;
    s.depth_sum += b * depth;
    return s;
}

// The filter disk, radians, once the search found blockers (sums.blocked > 0): the blockers'
// mean distance t, and the penumbra a sphere of radius R seen past an edge at t casts at the
// receiver d away, half-width R (d - t) / t there, R (d - t) / (t d) radians from the light,
// clamped between the narrowest and the widest filter.
fn dpsm_penumbra(sums: DpsmBlockers, disks: DpsmSoftDisks, light_radius: f32, range: f32, d: f32) -> f32 {
    let mean = clamp(sums.depth_sum / sums.blocked * range, 1e-3 * d, d);
    let penumbra = light_radius * (d - mean) / (mean * d);
    return clamp(penumbra, disks.smallest, disks.widest);
}

// The texel-ray test's error terms (docs/design.md, "The texel-ray test"): the stored and the
// recomputed distances' relative f32 error; the receiver normal's error (radians: a geometric
// normal from screen derivatives of an interpolated position); the receiver position's
// relative error (a rasterizer's interpolation, not f32 rounding alone); and the tolerance
// along the texel's ray, in footprints at the receiver, within which a hit is taken for the
// receiver's own surface or the geometry beside it (a crease) rather than an occluder, plus
// DPSM_RAY_SLOPE of the ray's lateral offset on the plane: a receiver's surface leaves its
// tangent plane by about half its turn times the offset, so a filter tap far across a curved
// or bumpy receiver allows for a turn of up to half a radian there (a hard lookup's rays land
// within a texel's footprint over the light-space cosine c of the receiver, so this adds a
// fifth of a footprint square to the light and grows as 1/c at grazing angles, like the
// normal term; PCSS narrows its filter as a blocker nears the receiver, so the slack does not
// reach a contact).
const DPSM_RAY_DEPTH_ERROR: f32 = 1.9073486e-6; // 2^-19
const DPSM_RAY_NORMAL_ERROR: f32 = 0.015625; // 2^-6
const DPSM_RAY_POSITION_ERROR: f32 = 6.1035156e-5; // 2^-14
const DPSM_RAY_TOLERANCE: f32 = 1.0;
const DPSM_RAY_SLOPE: f32 = 0.25;

// The texel-ray test (ShadowTest::TexelRay) of one texel whose centre ray from the light is
// `dir` (unit), against the receiver's tangent plane: its offset `local` from the light and
// unit normal `normal` turned to the light, in dir's frame; `world_scale` (metres) the size of
// the world coordinates it came from and `footprint` one texel's footprint at the receiver.
// The answer is a reference depth over `range` for a comparison that passes (lit) where
// reference <= the stored depth. With c = -n.dir the ray's cosine to the normal and
// h = -n.local the light's height above the plane, the ray meets the plane at t = h / c, and a
// hit at distance u lies h - c u in front of it. The texel shadows the receiver where that
// height passes the epsilon (a height, metres: the depth's error along the ray, relative f32
// rounding plus the format's step `depth_step` of the range; the normal's error over the
// offset between the receiver and the ray's point on the plane; the receiver position's
// error) and the hit lies more than the tolerance in front of the plane along the ray. A ray
// that never meets the plane ahead (c <= 0), or meets it outside half to twice the
// receiver's distance (a wide filter's tap over a curved receiver, whose plane runs away or
// turns towards the light), is compared with the receiver's own distance less the tolerance
// instead, as 0.1's PCF taps were: with the plane's answer there, such taps let light into
// umbrae (a plane met nearer the light than the blocker reads lit; Duck's soft error was 2.2x
// 0.1's with neither bound, 1.5x with the far one alone). However grazing the receiver, a
// hit less than half the way from the light to the receiver (or to the plane, where that is
// farther) always shadows: the reference's floor max(t, d) / 2, which a flat receiver's own
// plane (met past d / 2 here) never falls below. At grazing angles the normal term's height
// over c grew past the light's own height h above the plane, so that no hit at all, not even
// one at the light, shadowed the receiver (Duck's false light along its terminator: 0.381 % of
// its pixels, 0.254 % with the floor).
fn dpsm_ray_reference(local: vec3<f32>, normal: vec3<f32>, world_scale: f32, footprint: f32, dir: vec3<f32>, range: f32, depth_step: f32) -> f32 {
    let c = -dot(dir, normal);
    let h = -dot(local, normal);
    let t = h / c;
    let d = length(local);
    if !(c > 0.0) || !(h > 0.0) || !(t < 2.0 * d) || !(t > 0.5 * d) {
        return (d - DPSM_RAY_TOLERANCE * footprint) / range;
    }
    let lateral = length(dir * t - local);
    let epsilon = c * (DPSM_RAY_DEPTH_ERROR * t + depth_step * range) + DPSM_RAY_NORMAL_ERROR * lateral + DPSM_RAY_POSITION_ERROR * world_scale;
    return max(min((h - epsilon) / c, t - DPSM_RAY_TOLERANCE * footprint - DPSM_RAY_SLOPE * lateral), 0.5 * max(t, d)) / range;
}

// Where the unit light-space direction `dir` meets the receiver's tangent plane (through
// `local`, the receiver's offset from the light, at distance `dist`, with unit normal `normal`
// turned to the light), as a distance from the light: the receiver-plane depth of a PCF tap,
// so a flat receiver does not shadow itself however wide the disk. Grazing taps, whose
// intersection runs away, keep the receiver's own distance. Every map's lookups share it.
fn dpsm_receiver_plane_distance(local: vec3<f32>, normal: vec3<f32>, dist: f32, dir: vec3<f32>) -> f32 {
    let den = dot(dir, normal);
    if den < -1e-4 {
        let hit = dot(local, normal) / den;
        if hit > 0.5 * dist && hit < 2.0 * dist {
            return hit;
        }
    }
    return dist;
}
