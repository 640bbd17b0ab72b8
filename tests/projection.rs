//! The paraboloid projection on the CPU: round trips, the seam, solid angles, degenerate input.

mod common;

use common::Rng;
use dpsm::projection::*;
use glam::{Quat, Vec2, Vec3};

fn angle(a: Vec3, b: Vec3) -> f32 {
    // atan2 of cross and dot is accurate for tiny angles, unlike acos.
    a.cross(b).length().atan2(a.dot(b))
}

#[test]
fn round_trip_over_random_directions_is_within_1e5_rad() {
    let mut rng = Rng(0x1234_5678);
    let mut worst = 0.0f32;
    for _ in 0..200_000 {
        let d = rng.unit();
        let (h, q) = project(d);
        assert!(q.length() <= 1.0 + 1e-6, "{d:?} gave |q| = {}", q.length());
        assert_eq!(
            h,
            if d.z >= 0.0 {
                Hemisphere::Front
            } else {
                Hemisphere::Back
            }
        );
        let back = unproject(q, h);
        worst = worst.max(angle(d, back));
    }
    assert!(worst < 1e-5, "worst round-trip error {worst} rad");
}

#[test]
fn round_trip_through_tile_uv_and_light_frame() {
    let mut rng = Rng(99);
    let frame = LightFrame {
        position: Vec3::new(1.0, 2.0, -3.0),
        orientation: Quat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 2.0),
    };
    for _ in 0..50_000 {
        let p = frame.position + rng.unit() * (0.1 + 10.0 * rng.f32());
        let d = frame.direction(p);
        let (h, q) = project(d);
        let s = guard_scale(0.1);
        let uv = tile_uv(q, s);
        assert!((0.0..=1.0).contains(&uv.x) && (0.0..=1.0).contains(&uv.y));
        let q2 = tile_uv_to_q(uv, s);
        let world = frame.to_world(unproject(q2, h));
        let expect = (p - frame.position).normalize();
        assert!(angle(world, expect) < 2e-5, "{p:?}: {world:?} vs {expect:?}");
    }
}

#[test]
fn default_orientation_looks_down() {
    let f = LightFrame::new(Vec3::new(0.0, 3.0, 0.0));
    let (h, q) = project(f.direction(Vec3::ZERO));
    assert_eq!(h, Hemisphere::Front);
    assert!(q.length() < 1e-6);
    let (h, q) = project(f.direction(Vec3::new(0.0, 10.0, 0.0)));
    assert_eq!(h, Hemisphere::Back);
    assert!(q.length() < 1e-6);
    // Horizontal directions are on the rim.
    let (_, q) = project(f.direction(Vec3::new(5.0, 3.0, 1.0)));
    assert!((q.length() - 1.0).abs() < 1e-6);
    // Light-space +Y is world +Z, so the tile's top (v = 0) faces world +Z.
    let (_, q) = project(f.direction(Vec3::new(0.0, 0.0, 3.0)));
    assert!(tile_uv(q, 1.0).y < 0.5);
    let l = LightFrame::looking(Vec3::ZERO, Vec3::new(2.0, 0.0, 0.0));
    assert!(l.to_world(Vec3::Z).distance(Vec3::X) < 1e-6);
}

#[test]
fn back_hemisphere_is_a_rotation_not_a_mirror() {
    // A counter-clockwise triangle of directions seen from outside stays counter-clockwise in
    // both hemispheres' q planes (a mirror would flip the orientation in one of them).
    let winding = |a: Vec2, b: Vec2, c: Vec2| (b - a).perp_dot(c - a);
    let tri = |z: f32| {
        [
            Vec3::new(0.1, 0.0, z),
            Vec3::new(0.0, 0.1, z),
            Vec3::new(-0.1, -0.1, z),
        ]
        .map(|d| project(d).1)
    };
    let f = tri(1.0);
    let b = tri(-1.0);
    // Seen from the light, the front triangle (z > 0) and the back one (z < 0) wind oppositely
    // in light space; each hemisphere looks along its own axis, so both show the same winding.
    assert!(winding(f[0], f[1], f[2]) > 0.0);
    assert!(winding(b[0], b[1], b[2]) < 0.0);
    // The back map is the front map turned half about Y: same handedness, x flipped, z flipped.
    let d = Vec3::new(0.3, 0.4, -0.5).normalize();
    let q = project_in(d, Hemisphere::Back);
    let rotated = Vec3::new(-d.x, d.y, -d.z);
    assert!(q.distance(project_in(rotated, Hemisphere::Front)) < 1e-7);
}

#[test]
fn continuous_across_the_seam() {
    // Walk a great circle through the seam: the front coordinates keep going past the rim
    // without a jump, and the point just behind the seam, read in the back hemisphere and
    // turned back to front, lands next to the point just in front of it.
    let steps = 2001;
    let mut prev: Option<(Vec3, Vec2)> = None;
    for i in 0..steps {
        let t = -0.1 + 0.2 * i as f32 / (steps - 1) as f32;
        let d = Vec3::new(t.cos(), 0.3, t.sin()).normalize();
        let q = project_in(d, Hemisphere::Front);
        if let Some((pd, pq)) = prev {
            // |dq| / |dd| is the inverse of angle_per_q: 1/2 · (1 + |q|²) ≈ 1 near the rim.
            let ratio = pq.distance(q) / angle(pd, d);
            assert!(ratio < 1.2, "jump of {ratio} at t = {t}");
        }
        prev = Some((d, q));
    }
    for eps in [1e-6f32, 1e-4, 1e-2] {
        let front = Vec3::new(0.6, 0.8, eps).normalize();
        let back = Vec3::new(0.6, 0.8, -eps).normalize();
        let (hf, qf) = project(front);
        let (hb, qb) = project(back);
        assert_eq!((hf, hb), (Hemisphere::Front, Hemisphere::Back));
        let qb_in_front = project_in(unproject(qb, hb), Hemisphere::Front);
        let expected = 2.0 * eps; // the two directions are 2·eps apart, |dq| ≈ angle on the rim
        assert!((qf.distance(qb_in_front) - expected).abs() < 1e-3 * expected.max(1e-3));
        assert!((qf.length() - 1.0).abs() < 2.0 * eps + 1e-6);
        assert!((qb.length() - 1.0).abs() < 2.0 * eps + 1e-6);
    }
}

#[test]
fn poles_and_rim() {
    assert_eq!(project(Vec3::Z), (Hemisphere::Front, Vec2::ZERO));
    assert_eq!(project(Vec3::NEG_Z), (Hemisphere::Back, Vec2::ZERO));
    assert_eq!(project(Vec3::new(0.0, 0.0, 7.0)), (Hemisphere::Front, Vec2::ZERO));
    assert_eq!(unproject(Vec2::ZERO, Hemisphere::Front), Vec3::Z);
    assert_eq!(unproject(Vec2::ZERO, Hemisphere::Back), Vec3::NEG_Z);
    // The rim, z = 0 (and −0), belongs to the front and has |q| = 1 exactly.
    for d in [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::new(1.0, 1.0, -0.0)] {
        let (h, q) = project(d);
        assert_eq!(h, Hemisphere::Front);
        assert!((q.length() - 1.0).abs() < 1e-6, "{d:?} -> {q:?}");
        // The same direction in the back map is on its rim too, x mirrored by the half turn.
        let qb = project_in(d, Hemisphere::Back);
        assert!((qb - Vec2::new(-q.x, q.y)).length() < 1e-6);
    }
    // Past the rim, the inverse continues into the other hemisphere.
    let d = unproject(Vec2::new(2.0, 0.0), Hemisphere::Front);
    assert!(d.z < 0.0 && (d.length() - 1.0).abs() < 1e-6);
    // The antipode of a hemisphere's pole goes to a finite point outside every tile, and back.
    let far = project_in(Vec3::NEG_Z, Hemisphere::Front);
    assert!(far.is_finite() && far.length() > 1e30, "{far:?}");
    assert_eq!(unproject(far, Hemisphere::Front), Vec3::NEG_Z);
    assert_eq!(radial_depth(f32::NAN, 10.0), 1.0);
    assert_eq!(radial_depth(1.0, 0.0), 1.0);
    assert_eq!(radial_depth(5.0, 10.0), 0.5);
    // A degenerate axis keeps the default orientation; an overflowing one still counts.
    assert_eq!(
        LightFrame::looking(Vec3::ZERO, Vec3::ZERO).orientation,
        LightFrame::DEFAULT_ORIENTATION
    );
    let big = LightFrame::looking(Vec3::ZERO, Vec3::new(3e38, 3e38, 0.0));
    assert!(
        big.to_world(Vec3::Z)
            .distance(Vec3::new(1.0, 1.0, 0.0).normalize())
            < 1e-5
    );
}

#[test]
fn degenerate_input_gives_documented_results_without_nan() {
    let nan = f32::NAN;
    let inf = f32::INFINITY;
    let cases = [
        (Vec3::ZERO, Vec3::Z),
        (Vec3::new(-0.0, 0.0, -0.0), Vec3::Z),
        (Vec3::new(nan, 0.0, 0.0), Vec3::Z),
        (Vec3::new(1.0, nan, -1.0), Vec3::Z),
        (Vec3::new(1e-40, 0.0, 0.0), Vec3::Z),
        (Vec3::new(inf, 0.0, 0.0), Vec3::X),
        (Vec3::new(inf, 5.0, -inf), Vec3::new(1.0, 0.0, -1.0).normalize()),
        (Vec3::new(0.0, -inf, 1e30), Vec3::NEG_Y),
        (Vec3::new(1e38, 1e38, 0.0), Vec3::new(1.0, 1.0, 0.0).normalize()),
        (Vec3::new(0.0, 0.0, -1e-30), Vec3::NEG_Z),
    ];
    for (input, expected) in cases {
        let s = sanitize_direction(input);
        assert!(
            s.distance(expected) < 1e-6,
            "{input:?} -> {s:?}, expected {expected:?}"
        );
        let (h, q) = project(input);
        assert!(q.is_finite(), "{input:?} -> {q:?}");
        assert!(unproject(q, h).is_finite());
        let uv = tile_uv(q, 1.0);
        assert!(uv.is_finite() && (0.0..=1.0).contains(&uv.x) && (0.0..=1.0).contains(&uv.y));
    }
    assert_eq!(unproject(Vec2::new(nan, 0.0), Hemisphere::Back), Vec3::NEG_Z);
    assert_eq!(unproject(Vec2::new(inf, 0.0), Hemisphere::Front), Vec3::NEG_Z);
    assert_eq!(unproject(Vec2::new(1e30, 1e30), Hemisphere::Back), Vec3::Z);
    assert_eq!(guard_scale(f32::NAN), 1.0);
    assert_eq!(guard_scale(-1.0), 1.0);
}

#[test]
fn centre_texel_covers_four_times_the_solid_angle_of_a_rim_texel() {
    // Exact texel solid angles (spherical quadrilaterals from the corner directions), summed
    // over a block of texels at the centre and a block straddling the rim on the x axis.
    let n = 1024u32;
    let s = 1.0;
    let block = |x0: u32, y0: u32, k: u32| -> f64 {
        let mut sum = 0.0;
        for y in y0..y0 + k {
            for x in x0..x0 + k {
                sum += texel_solid_angle(x, y, n, s) as f64;
            }
        }
        sum
    };
    let c = n / 2;
    let centre = block(c - 2, c - 2, 4);
    // Texels n-4 .. n-1 span q.x ∈ [1 − 8/n, 1]: centred 4/n inside the rim.
    let rim = block(n - 4, c - 2, 4);
    let ratio = centre / rim;
    // At q.x = 1 − 4/n the density ratio is (1 + (1 − 4/n)²)² / 4, within 1 % of 4.
    assert!((ratio - 4.0).abs() < 0.04, "centre/rim solid angle ratio {ratio}");
    // And the whole disk covers the hemisphere: 2π steradians.
    let mut total = 0.0f64;
    let m = 256;
    for y in 0..m {
        for x in 0..m {
            let q = texel_center_q(x, y, m, s);
            if q.length() <= 1.0 {
                total += texel_solid_angle(x, y, m, s) as f64;
            }
        }
    }
    let two_pi = std::f64::consts::TAU;
    assert!((total - two_pi).abs() / two_pi < 0.01, "disk covers {total} sr");
}

#[test]
fn solid_angle_density_matches_exact_texels() {
    // The closed-form density times the texel area agrees with the exact spherical measure.
    let n = 512;
    let s = 1.1;
    let area = (2.0 * s / n as f32).powi(2);
    for (x, y) in [(256, 256), (10, 256), (400, 100), (256, 3)] {
        let q = texel_center_q(x, y, n, s);
        let exact = texel_solid_angle(x, y, n, s);
        let approx = solid_angle_density(q) * area;
        assert!(
            (exact / approx - 1.0).abs() < 1e-3,
            "texel ({x}, {y}): {exact} vs {approx}"
        );
        // texel_angle is the square root of it (conformal map).
        let t = texel_angle(q, n, s);
        assert!((t * t / exact - 1.0).abs() < 1e-3);
    }
}

#[test]
fn paraboloid_clip_is_the_projection_in_homogeneous_form() {
    let mut rng = Rng(7);
    for _ in 0..10_000 {
        let d = rng.unit();
        let dist = 0.1 + 5.0 * rng.f32();
        let (h, q) = project(d);
        let local = to_hemisphere(d * dist, h);
        let s = 1.05;
        let c = paraboloid_clip(local, s);
        assert!(c.w >= 0.0);
        let ndc = glam::Vec2::new(c.x, c.y) / c.w;
        assert!(ndc.distance(q / s) < 1e-5, "{d:?}");
        // Inside the depth range for any distance: depth clipping never drops a caster.
        assert!((c.z / c.w - 0.5).abs() < 1e-6);
    }
}

/// A spot's zoom is the paraboloid radius of its cone's edge: a direction just inside the
/// half-angle lies in the cone and projects inside the zoomed tile's disk, one just outside
/// does not, for cones from 5° to a hemisphere; a hemisphere's zoom is 1.
#[test]
fn spot_zoom_is_the_radius_of_the_cone_edge() {
    use dpsm::projection::{in_cone, polar_angle, project, spot_zoom};
    assert!((spot_zoom(std::f32::consts::PI) - 1.0).abs() < 1e-6);
    assert!((spot_zoom(std::f32::consts::FRAC_PI_2) - (std::f32::consts::PI / 8.0).tan()).abs() < 1e-6);
    // Outside (0, π] the zoom is the hemisphere's.
    for bad in [0.0, -1.0, 4.0, f32::NAN] {
        assert_eq!(spot_zoom(bad), 1.0);
    }
    for degrees in [5.0f32, 30.0, 90.0, 150.0, 179.0, 180.0] {
        let outer = degrees.to_radians();
        let zoom = spot_zoom(outer);
        for azimuth in [0.0f32, 1.0, 2.5, 4.0] {
            let at = |polar: f32| {
                Vec3::new(
                    polar.sin() * azimuth.cos(),
                    polar.sin() * azimuth.sin(),
                    polar.cos(),
                )
            };
            let inside = at(0.5 * outer - 1e-3);
            let outside = at(0.5 * outer + 1e-3);
            assert!(in_cone(inside, zoom), "{degrees}°: inside");
            if degrees < 180.0 {
                assert!(!in_cone(outside, zoom), "{degrees}°: outside");
            }
            // The edge's image lies on |q| = zoom, at the polar angle 2·atan|q|.
            let (_, q) = project(at(0.5 * outer));
            assert!(
                (q.length() - zoom).abs() < 1e-5,
                "{degrees}°: |q| {} vs {zoom}",
                q.length()
            );
            assert!((polar_angle(q) - 0.5 * outer).abs() < 1e-5);
        }
        // Behind the light is never in a cone.
        assert!(!in_cone(Vec3::new(0.3, 0.0, -0.5), zoom));
    }
}
