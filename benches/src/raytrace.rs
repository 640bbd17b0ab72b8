//! The CPU ray-traced ground truth: a BVH over world-space triangles (the `bvh` crate's SAH
//! build), shadow rays from surface points to lights and nearest hits along directions, cast in
//! parallel on every core with rayon. The accuracy metrics compare both shadow methods with it.
//!
//! An alpha-masked triangle ([`TriangleMask`]) is there only where its mask's alpha at the
//! hit, read bilinearly at level 0 ([`MaskImage::alpha`]), reaches the cutoff: the surface as
//! drawn at full resolution, independent of any GPU path and of the levels a shadow map reads.

use bvh::aabb::{Aabb, Bounded};
use bvh::bounding_hierarchy::{BHShape, BoundingHierarchy};
use bvh::bvh::Bvh;
use bvh::ray::Ray;
use glam::{Vec2, Vec3};
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

/// A triangle's alpha mask in the truth: its corners' UVs, its image (an index into the
/// tracer's [`MaskImage`]s) and the cutoff below which it is a hole.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleMask {
    /// The UVs of the triangle's corners, in its corners' order.
    pub uvs: [Vec2; 3],
    /// The image, an index into the masks given to [`RayTracer::with_masks`].
    pub image: usize,
    /// Alpha below this is a hole.
    pub cutoff: f32,
}

/// A mask's alpha at level 0: `width × height` bytes, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct MaskImage {
    /// Width, texels.
    pub width: u32,
    /// Height, texels.
    pub height: u32,
    /// Alpha per texel.
    pub alpha: Vec<u8>,
}

impl MaskImage {
    /// The alpha of an RGBA8 image (`width × height × 4` bytes).
    pub fn from_rgba(width: u32, height: u32, rgba: &[u8]) -> Self {
        Self {
            width,
            height,
            alpha: rgba.chunks_exact(4).map(|p| p[3]).collect(),
        }
    }

    /// The alpha at `uv` (texel `(x, y)`'s centre at `((x + ½) / width, (y + ½) / height)`),
    /// bilinear with repeat addressing, as a linear sampler reads level 0.
    pub fn alpha(&self, uv: Vec2) -> f32 {
        let (w, h) = (self.width as i64, self.height as i64);
        if w == 0 || h == 0 || !uv.is_finite() {
            return 1.0;
        }
        let p = uv * Vec2::new(w as f32, h as f32) - 0.5;
        let (x0, y0) = (p.x.floor(), p.y.floor());
        let (fx, fy) = (p.x - x0, p.y - y0);
        let at = |x: i64, y: i64| self.alpha[(y.rem_euclid(h) * w + x.rem_euclid(w)) as usize] as f32 / 255.0;
        let (x0, y0) = (x0 as i64, y0 as i64);
        let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
        let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

struct Tri {
    v: [Vec3; 3],
    /// Casts only from its counter-clockwise front ([`dpsm::Faces::FacingLight`]).
    one_sided: bool,
    mask: Option<TriangleMask>,
    pad: f32,
    node: usize,
}

impl Tri {
    /// Whether this triangle casts onto a ray that travels along `towards_light` (pointing at
    /// the light): a two-sided one always, a one-sided one when its front faces the light.
    fn casts(&self, towards_light: Vec3) -> bool {
        !self.one_sided
            || (self.v[1] - self.v[0])
                .cross(self.v[2] - self.v[0])
                .dot(towards_light)
                > 0.0
    }
}

impl Bounded<f32, 3> for Tri {
    fn aabb(&self) -> Aabb<f32, 3> {
        // Padded: the slab test rejects rays that meet a flat box exactly on its boundary, as
        // rays along a floor grid's shared edges do.
        let pad = Vec3::splat(self.pad);
        let lo = self.v[0].min(self.v[1]).min(self.v[2]) - pad;
        let hi = self.v[0].max(self.v[1]).max(self.v[2]) + pad;
        Aabb::with_bounds(Point3::new(lo.x, lo.y, lo.z), Point3::new(hi.x, hi.y, hi.z))
    }
}

impl BHShape<f32, 3> for Tri {
    fn set_bh_node_index(&mut self, index: usize) {
        self.node = index;
    }

    fn bh_node_index(&self) -> usize {
        self.node
    }
}

/// Barycentric slack, so a ray through an edge shared by two triangles hits at least one of
/// them (Möller–Trumbore is not watertight), and a ray along the line where two separate
/// meshes meet (a room's corner seen from its centre) hits one of them: 1e-6 missed those.
const EDGE_SLACK: f32 = 1e-5;

/// Möller–Trumbore: the distance along unit `dir` from `origin` to triangle `v`, if hit, and
/// the hit's barycentric weights of `v[1]` and `v[2]`.
fn hit(origin: Vec3, dir: Vec3, v: &[Vec3; 3]) -> Option<(f32, f32, f32)> {
    let (e1, e2) = (v[1] - v[0], v[2] - v[0]);
    let p = dir.cross(e2);
    let det = e1.dot(p);
    if det.abs() <= f32::EPSILON * e1.length() * e2.length() {
        return None;
    }
    let inv = 1.0 / det;
    let s = origin - v[0];
    let u = s.dot(p) * inv;
    if !(-EDGE_SLACK..=1.0 + EDGE_SLACK).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let w = dir.dot(q) * inv;
    if w < -EDGE_SLACK || u + w > 1.0 + EDGE_SLACK {
        return None;
    }
    let t = e2.dot(q) * inv;
    (t > 0.0).then_some((t, u, w))
}

/// What the ray caster says about one surface point and one light.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Truth {
    /// Nothing between the point and the light.
    Lit,
    /// Something between them.
    Shadowed,
    /// Not tested: beyond the light's range, or the surface faces away from the light.
    Untested,
}

/// A BVH over a scene's triangles for shadow and depth rays.
pub struct RayTracer {
    tris: Vec<Tri>,
    masks: Vec<MaskImage>,
    bvh: Option<Bvh<f32, 3>>,
    scale: f32,
}

impl RayTracer {
    /// Builds the BVH over world-space triangles (non-finite ones are left out), every one
    /// casting from both sides.
    pub fn new(triangles: &[[Vec3; 3]]) -> Self {
        Self::with_sides(triangles, &vec![false; triangles.len()])
    }

    /// [`Self::new`], where triangle `i` casts only from its counter-clockwise front when
    /// `one_sided[i]` (a light behind it sees through it).
    pub fn with_sides(triangles: &[[Vec3; 3]], one_sided: &[bool]) -> Self {
        Self::with_masks(triangles, one_sided, &vec![None; triangles.len()], Vec::new())
    }

    /// [`Self::with_sides`], where triangle `i` is alpha-masked by `masks[i]` (its image one
    /// of `images`).
    ///
    /// # Panics
    /// Where the slices' lengths differ or a mask names an image that is not there.
    pub fn with_masks(
        triangles: &[[Vec3; 3]],
        one_sided: &[bool],
        masks: &[Option<TriangleMask>],
        images: Vec<MaskImage>,
    ) -> Self {
        assert_eq!(triangles.len(), one_sided.len(), "one side flag per triangle");
        assert_eq!(triangles.len(), masks.len(), "one mask (or none) per triangle");
        assert!(
            masks.iter().flatten().all(|m| m.image < images.len()),
            "a mask names an image that is not there"
        );
        let finite: Vec<([Vec3; 3], bool, Option<TriangleMask>)> = triangles
            .iter()
            .zip(one_sided)
            .zip(masks)
            .filter(|((t, _), _)| t.iter().all(|v| v.is_finite()))
            .map(|((t, s), m)| (*t, *s, *m))
            .collect();
        let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        for (t, ..) in &finite {
            for v in t {
                lo = lo.min(*v);
                hi = hi.max(*v);
            }
        }
        let scale = if finite.is_empty() {
            1.0
        } else {
            (hi - lo).length().max(1e-6)
        };
        let mut tris: Vec<Tri> = finite
            .into_iter()
            .map(|(v, one_sided, mask)| Tri {
                v,
                one_sided,
                mask,
                pad: 1e-5 * scale,
                node: 0,
            })
            .collect();
        let bvh = (!tris.is_empty()).then(|| Bvh::build_par(&mut tris));
        Self {
            tris,
            masks: images,
            bvh,
            scale,
        }
    }

    /// The distance along unit `dir` from `origin` to `t` where the ray meets it and its mask,
    /// if any, keeps the hit.
    fn kept_hit(&self, origin: Vec3, dir: Vec3, t: &Tri) -> Option<f32> {
        let (d, u, w) = hit(origin, dir, &t.v)?;
        match &t.mask {
            Some(m) => {
                let uv = m.uvs[0] * (1.0 - u - w) + m.uvs[1] * u + m.uvs[2] * w;
                (self.masks[m.image].alpha(uv) >= m.cutoff).then_some(d)
            }
            None => Some(d),
        }
    }

    /// The nearest surface along unit `dir` from `origin` (a camera's ray: both sides of every
    /// triangle, masks kept): its distance and the hit triangle's unit geometric normal.
    pub fn first_surface(&self, origin: Vec3, dir: Vec3) -> Option<(f32, Vec3)> {
        self.candidates(origin, dir)
            .into_iter()
            .filter_map(|t| Some((self.kept_hit(origin, dir, t)?, t)))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(d, t)| (d, (t.v[1] - t.v[0]).cross(t.v[2] - t.v[0]).normalize_or_zero()))
    }

    /// Whether any triangle has an alpha mask.
    pub fn has_masks(&self) -> bool {
        self.tris.iter().any(|t| t.mask.is_some())
    }

    /// Triangles in the BVH.
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// Whether there are no triangles.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    fn candidates(&self, origin: Vec3, dir: Vec3) -> Vec<&Tri> {
        let Some(bvh) = &self.bvh else { return Vec::new() };
        let ray = Ray::new(
            Point3::new(origin.x, origin.y, origin.z),
            Vector3::new(dir.x, dir.y, dir.z),
        );
        bvh.traverse(&ray, &self.tris)
    }

    /// Whether a triangle lies strictly between `from` and `to`. The ends are excluded by
    /// 1e-5 of the scene's size, so the surface a point lies on does not shadow it.
    pub fn occluded(&self, from: Vec3, to: Vec3) -> bool {
        let len = from.distance(to);
        // Also false for NaN: a point that is not a point shadows nothing.
        if len.is_nan() || len <= 0.0 {
            return false;
        }
        let dir = (to - from) / len;
        let eps = 1e-5 * self.scale;
        self.candidates(from, dir).into_iter().any(|t| {
            t.casts(dir)
                && self
                    .kept_hit(from, dir, t)
                    .is_some_and(|d| d > eps && d < len - eps)
        })
    }

    /// The distance along unit `dir` from a light at `origin` to the nearest triangle that
    /// casts towards it, if any within `max_distance`.
    pub fn nearest(&self, origin: Vec3, dir: Vec3, max_distance: f32) -> Option<f32> {
        self.candidates(origin, dir)
            .into_iter()
            .filter(|t| t.casts(-dir))
            .filter_map(|t| self.kept_hit(origin, dir, t))
            .filter(|d| *d <= max_distance)
            .min_by(f32::total_cmp)
    }

    /// The truth for each `(position, geometric unit normal)` against a light at `light` with
    /// `range`, in parallel. A point is tested when it is within range and the side of its
    /// surface that the normal names faces the light. The shadow ray starts 1e-4 of the scene's
    /// size off the surface along the normal, so a point read back from a G-buffer (a hair
    /// below its surface) is not shadowed by that surface at grazing angles.
    pub fn visibility(&self, points: &[(Vec3, Vec3)], light: Vec3, range: f32) -> Vec<Truth> {
        let lift = 1e-4 * self.scale;
        points
            .par_iter()
            .map(|&(p, n)| {
                let to = light - p;
                let d = to.length();
                if d.is_nan() || d >= range || n.dot(to) <= 0.0 {
                    Truth::Untested
                } else if self.occluded(p + n * lift, light) {
                    Truth::Shadowed
                } else {
                    Truth::Lit
                }
            })
            .collect()
    }

    /// The soft-shadow truth of a spherical light of radius `radius` at `light`: for each
    /// point (position, unit normal), the fraction of the light's sphere it sees, from
    /// `n × n` shadow rays stratified uniformly in solid angle over the cone the sphere fills
    /// (each ray ends where it meets the sphere). `None` where the centre is out of range or
    /// the surface faces away from it, as [`Truth::Untested`]; a point inside the sphere sees
    /// all of it.
    pub fn soft_visibility(
        &self,
        points: &[(Vec3, Vec3)],
        light: Vec3,
        radius: f32,
        range: f32,
        n: u32,
    ) -> Vec<Option<f32>> {
        let lift = 1e-4 * self.scale;
        let n = n.max(1);
        points
            .par_iter()
            .map(|&(p, normal)| {
                let to = light - p;
                let d = to.length();
                if d.is_nan() || d >= range || normal.dot(to) <= 0.0 {
                    return None;
                }
                if d <= radius {
                    return Some(1.0);
                }
                let axis = to / d;
                let cos_max = (1.0 - (radius / d).powi(2)).max(0.0).sqrt();
                let (t1, t2) = axis.any_orthonormal_pair();
                let from = p + normal * lift;
                let mut seen = 0u32;
                for i in 0..n {
                    for j in 0..n {
                        // The cell's centre, shifted per point so neighbours do not alias.
                        let jitter = ((p.x * 12.9898 + p.y * 78.233 + p.z * 37.719).sin() * 43758.547)
                            .fract()
                            .abs();
                        let u = (i as f32 + 0.5) / n as f32;
                        let v = (j as f32 + jitter) / n as f32;
                        let cos = 1.0 - u * (1.0 - cos_max);
                        let sin = (1.0 - cos * cos).max(0.0).sqrt();
                        let phi = std::f32::consts::TAU * v;
                        let dir = axis * cos + (t1 * phi.cos() + t2 * phi.sin()) * sin;
                        // Where the ray meets the sphere first.
                        let b = dir.dot(to);
                        let t = b - (b * b - d * d + radius * radius).max(0.0).sqrt();
                        if !self.occluded(from, from + dir * t) {
                            seen += 1;
                        }
                    }
                }
                Some(seen as f32 / (n * n) as f32)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit square at z = 1 (two triangles, UV = xy) masked by a 2 × 1 image: opaque on its
    /// left half's texel, a hole on the right's.
    fn masked_square(cutoff: f32) -> RayTracer {
        let p = |x: f32, y: f32| Vec3::new(x, y, 1.0);
        let tris = [
            [p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)],
            [p(0.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)],
        ];
        let uvs = |t: &[Vec3; 3]| [t[0].truncate(), t[1].truncate(), t[2].truncate()];
        let masks: Vec<_> = tris
            .iter()
            .map(|t| {
                Some(TriangleMask {
                    uvs: uvs(t),
                    image: 0,
                    cutoff,
                })
            })
            .collect();
        let image = MaskImage::from_rgba(2, 1, &[0, 0, 0, 255, 0, 0, 0, 0]);
        RayTracer::with_masks(&tris, &[false; 2], &masks, vec![image])
    }

    #[test]
    fn a_mask_keeps_its_opaque_texels_and_opens_its_holes() {
        let tracer = masked_square(0.5);
        let through = |x: f32| tracer.occluded(Vec3::new(x, 0.5, 0.0), Vec3::new(x, 0.5, 2.0));
        // Texel centres at u = 1/4 (alpha 1) and 3/4 (alpha 0); between them the bilinear
        // alpha falls linearly, 1/2 at u = 1/2 (kept: alpha reaches the cutoff).
        assert!(through(0.25) && through(0.1) && through(0.5));
        assert!(!through(0.75) && !through(0.9) && !through(0.55));
        // Repeat addressing: past u = 3/4 the alpha climbs back towards texel 0's.
        assert!(
            (MaskImage::from_rgba(2, 1, &[0, 0, 0, 255, 0, 0, 0, 0]).alpha(glam::Vec2::new(1.0, 0.5)) - 0.5)
                .abs()
                < 1e-6
        );
        // The camera's first surface skips the hole, and names the square's plane elsewhere.
        assert_eq!(tracer.first_surface(Vec3::new(0.75, 0.5, 0.0), Vec3::Z), None);
        let (t, n) = tracer.first_surface(Vec3::new(0.25, 0.5, 0.0), Vec3::Z).unwrap();
        assert!((t - 1.0).abs() < 1e-6 && n.abs() == Vec3::Z, "{t} {n}");
        // A cutoff of 0 keeps everything.
        assert!(masked_square(0.0).occluded(Vec3::new(0.75, 0.5, 0.0), Vec3::new(0.75, 0.5, 2.0)));
    }
}
