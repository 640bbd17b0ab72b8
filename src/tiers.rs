//! Coverage tiers: each light's tile size set every frame from what the camera sees of it.
//!
//! A light's shadows matter in proportion to how much of the screen its range covers, so, as
//! Godot's shadow atlas does, a [`CoverageTiers`] sizes each light's tiles from the projected
//! diameter of its range sphere, quantized to the [`TierPolicy::tiers`]:
//! - the tile side asked for is `texels_per_pixel` × the projected diameter in pixels of the
//!   sphere round what the light reaches (its range sphere; a spot's cone's bounding sphere), rounded to the nearest tier (the whole screen when the camera is inside the sphere);
//! - **hysteresis**: a light moves to a larger tier only once it asks for more than
//!   `hysteresis` × the boundary between the two tiers, and to a smaller one only below that
//!   boundary / `hysteresis`, so tiles do not flicker between sizes as the camera moves;
//! - **lights out of view keep their tiles** until the budget needs the space; then the least
//!   recently seen go down first, to the smallest tier;
//! - **a total texel budget** (every light's tiles: two for a point light, one for a spot): when the tiers asked for exceed it,
//!   lights out of view shrink first (least recently seen first), then the lights seen smallest
//!   on screen, one tier at a time.
//!
//! [`CoverageTiers::plan`] is the policy alone (no GPU); [`CoverageTiers::update`] applies it
//! to a [`ShadowMaps`] through [`ShadowMaps::update_light`], which reallocates the tiles (a
//! cached update redraws a resized light). The atlas's own [`crate::FullAtlasPolicy`] stays
//! the last resort: a resize the atlas cannot place keeps the old size.

use std::collections::HashMap;

use glam::{Mat4, Vec3, Vec4};

use crate::light::{ShadowError, MIN_TILE};
use crate::shadow::ShadowMaps;
use crate::slots::LightId;

/// How [`CoverageTiers`] sizes tiles.
#[derive(Clone, Debug, PartialEq)]
pub struct TierPolicy {
    /// The tile sides a light may get, powers of two of at least [`MIN_TILE`], largest first
    /// (e.g. `[1024, 512, 256, 128, 64]`).
    pub tiers: Vec<u32>,
    /// Tile texels per pixel of the range sphere's projected diameter.
    pub texels_per_pixel: f32,
    /// Above 1: how far past a boundary between two tiers a light must ask before it moves.
    pub hysteresis: f32,
    /// The most texels all lights' tiles may take together (two tiles a point light, one a
    /// spot).
    pub budget: u64,
}

impl Default for TierPolicy {
    fn default() -> Self {
        Self {
            tiers: vec![1024, 512, 256, 128, 64],
            texels_per_pixel: 1.0,
            hysteresis: 1.25,
            budget: 8 << 20,
        }
    }
}

/// What [`TierPolicy`] cannot be.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TierError {
    /// No tiers, a tier that is not a power of two of at least [`MIN_TILE`], or tiers not in
    /// strictly decreasing order.
    #[error("tiers {0:?} must be powers of two of at least 16, largest first, none twice")]
    Tiers(Vec<u32>),
    /// `texels_per_pixel` not finite and above 0, or `hysteresis` not finite and at least 1.
    #[error("texels_per_pixel {texels_per_pixel} must be above 0 and hysteresis {hysteresis} at least 1, both finite")]
    Factors {
        /// As given.
        texels_per_pixel: f32,
        /// As given.
        hysteresis: f32,
    },
}

/// The camera a frame is seen through.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// World-to-clip matrix (wgpu clip space).
    pub view_proj: Mat4,
    /// Eye position, world space.
    pub eye: Vec3,
    /// Vertical field of view, radians.
    pub fov_y: f32,
    /// Viewport height, pixels.
    pub height: f32,
}

impl View {
    /// Whether the sphere (centre, radius) reaches into the view frustum.
    pub fn sees(&self, centre: Vec3, radius: f32) -> bool {
        // Gribb-Hartmann planes of wgpu's clip space (0 <= z <= w).
        let m = self.view_proj;
        let rows = [m.row(0), m.row(1), m.row(2), m.row(3)];
        let planes = [
            rows[3] + rows[0],
            rows[3] - rows[0],
            rows[3] + rows[1],
            rows[3] - rows[1],
            rows[2],
            rows[3] - rows[2],
        ];
        let p = Vec4::from((centre, 1.0));
        planes.iter().all(|plane| {
            let n = plane.truncate().length();
            n.is_nan() || n <= 0.0 || plane.dot(p) / n >= -radius
        })
    }

    /// The projected diameter of the sphere in pixels: the viewport height when the eye is
    /// inside it.
    pub fn projected_diameter(&self, centre: Vec3, radius: f32) -> f32 {
        let d = (centre - self.eye).length();
        if d.is_nan() || d <= radius {
            return self.height;
        }
        let sin = radius / d;
        let tan = sin / (1.0 - sin * sin).sqrt();
        (self.height * tan / (0.5 * self.fov_y).tan()).min(self.height)
    }
}

/// One light as the policy sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TierLight {
    /// Its handle.
    pub id: LightId,
    /// Centre of a sphere holding what the light reaches, world space: the light's position
    /// for a point light ([`crate::ShadowLight::bounding_sphere`] gives a spot's).
    pub position: Vec3,
    /// Radius of that sphere, metres: the range for a point light.
    pub range: f32,
    /// Its tile side now.
    pub tile: u32,
    /// Its maps (tiles): 2 for a point light, 1 for a spot ([`crate::LightKind::maps`]).
    pub maps: u32,
}

/// What one [`CoverageTiers::update`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TierReport {
    /// Lights resized, and to what.
    pub resized: Vec<(LightId, u32)>,
    /// Resizes the atlas could not place (the light kept its size).
    pub refused: Vec<(LightId, u32)>,
    /// Lights in view this frame.
    pub in_view: usize,
    /// Texels all lights' tiles take after the update.
    pub texels: u64,
}

/// Sets lights' tile sizes from the camera each frame (see the module docs).
#[derive(Clone, Debug)]
pub struct CoverageTiers {
    policy: TierPolicy,
    frame: u64,
    /// Per light: the tier index it holds and the frame it was last seen.
    lights: HashMap<LightId, (usize, u64)>,
}

impl CoverageTiers {
    /// A policy's tiers.
    ///
    /// # Errors
    /// [`TierError`] for tiers or factors that cannot be used.
    pub fn new(policy: TierPolicy) -> Result<Self, TierError> {
        let t = &policy.tiers;
        let ok = !t.is_empty()
            && t.iter().all(|s| s.is_power_of_two() && *s >= MIN_TILE)
            && t.windows(2).all(|w| w[0] > w[1]);
        if !ok {
            return Err(TierError::Tiers(policy.tiers.clone()));
        }
        let factors_ok = policy.texels_per_pixel.is_finite()
            && policy.texels_per_pixel > 0.0
            && policy.hysteresis.is_finite()
            && policy.hysteresis >= 1.0;
        if !factors_ok {
            return Err(TierError::Factors {
                texels_per_pixel: policy.texels_per_pixel,
                hysteresis: policy.hysteresis,
            });
        }
        Ok(Self {
            policy,
            frame: 0,
            lights: HashMap::new(),
        })
    }

    /// The policy.
    pub fn policy(&self) -> &TierPolicy {
        &self.policy
    }

    /// The tier index nearest to a wanted side (in the log), with hysteresis from `current`.
    fn tier_for(&self, wanted: f32, current: Option<usize>) -> usize {
        let tiers = &self.policy.tiers;
        let h = self.policy.hysteresis;
        // Boundaries between neighbouring tiers at their geometric mean.
        let boundary = |i: usize| ((tiers[i] as f32) * (tiers[i + 1] as f32)).sqrt();
        let mut t = current.unwrap_or_else(|| {
            (0..tiers.len() - 1)
                .find(|&i| wanted >= boundary(i))
                .unwrap_or(tiers.len() - 1)
        });
        // Up while past the boundary above by the hysteresis, down while below the one under.
        while t > 0 && wanted > boundary(t - 1) * h {
            t -= 1;
        }
        while t + 1 < tiers.len() && wanted < boundary(t) / h {
            t += 1;
        }
        t
    }

    /// The tile side each light should have this frame, for the lights `lights` seen through
    /// `view`. Lights it has not seen before start at the tier nearest their size; lights no
    /// longer given are forgotten.
    pub fn plan(&mut self, lights: &[TierLight], view: &View) -> Vec<(LightId, u32)> {
        self.frame += 1;
        let frame = self.frame;
        self.lights.retain(|id, _| lights.iter().any(|l| l.id == *id));
        let tiers = self.policy.tiers.clone();
        let smallest = tiers.len() - 1;
        // (id, tier, last seen, on-screen size) per light.
        let mut wanted: Vec<(LightId, usize, u64, f32)> = lights
            .iter()
            .map(|l| {
                let current = self
                    .lights
                    .get(&l.id)
                    .map(|(t, _)| *t)
                    .or_else(|| tiers.iter().position(|&s| s == l.tile));
                let seen = view.sees(l.position, l.range);
                let size = if seen {
                    view.projected_diameter(l.position, l.range)
                } else {
                    0.0
                };
                let (tier, last) = if seen {
                    (self.tier_for(size * self.policy.texels_per_pixel, current), frame)
                } else {
                    // Out of view: keep the tiles until the budget needs them.
                    let last = self.lights.get(&l.id).map_or(0, |(_, f)| *f);
                    (current.unwrap_or(smallest), last)
                };
                (l.id, tier, last, size)
            })
            .collect();
        // The budget: shrink the least recently seen, then the smallest on screen, one tier
        // at a time, until everything fits (or nothing can shrink).
        let maps: HashMap<LightId, u64> = lights.iter().map(|l| (l.id, l.maps as u64)).collect();
        let texels = |w: &[(LightId, usize, u64, f32)]| {
            w.iter()
                .map(|x| maps[&x.0] * (tiers[x.1] as u64).pow(2))
                .sum::<u64>()
        };
        while texels(&wanted) > self.policy.budget {
            let victim = wanted
                .iter_mut()
                .filter(|x| x.1 < smallest)
                .min_by(|a, b| a.2.cmp(&b.2).then(a.3.total_cmp(&b.3)));
            match victim {
                Some(v) => v.1 += 1,
                None => break,
            }
        }
        for (id, tier, last, _) in &wanted {
            self.lights.insert(*id, (*tier, *last));
        }
        wanted
            .iter()
            .map(|(id, tier, _, _)| (*id, tiers[*tier]))
            .collect()
    }

    /// Plans this frame's tiers for every light of `shadows` seen through `view` and resizes
    /// the lights whose tier changed.
    ///
    /// # Errors
    /// [`ShadowError`] from [`ShadowMaps::update_light`] other than a full atlas (a resize the
    /// atlas cannot place is reported in [`TierReport::refused`] and the light keeps its size).
    pub fn update(&mut self, shadows: &mut ShadowMaps, view: &View) -> Result<TierReport, ShadowError> {
        let lights: Vec<TierLight> = shadows
            .light_ids()
            .into_iter()
            .filter_map(|id| {
                let l = shadows.light(id)?;
                let (position, range) = l.bounding_sphere();
                Some(TierLight {
                    id,
                    position,
                    range,
                    tile: shadows.tiles(id)?.size(),
                    maps: l.kind.maps(),
                })
            })
            .collect();
        let plan = self.plan(&lights, view);
        let mut report = TierReport {
            in_view: lights.iter().filter(|l| view.sees(l.position, l.range)).count(),
            ..Default::default()
        };
        // Shrink first, so that growing lights find the space.
        let mut order: Vec<(LightId, u32, u32)> = plan
            .iter()
            .zip(&lights)
            .filter(|((_, want), l)| *want != l.tile)
            .map(|((id, want), l)| (*id, *want, l.tile))
            .collect();
        order.sort_by_key(|(_, want, now)| *want > *now);
        for (id, want, _) in order {
            let Some(light) = shadows.light(id).copied() else {
                continue;
            };
            match shadows.update_light(
                id,
                crate::ShadowLight {
                    tile_size: want,
                    ..light
                },
            ) {
                Ok(()) => report.resized.push((id, want)),
                Err(ShadowError::Atlas(_)) => {
                    report.refused.push((id, want));
                    // Remember the size it really has.
                    if let (Some(t), Some(entry)) = (shadows.tiles(id), self.lights.get_mut(&id)) {
                        if let Some(i) = self.policy.tiers.iter().position(|&s| s == t.size()) {
                            entry.0 = i;
                        }
                    }
                }
                Err(e) => return Err(e),
            }
        }
        report.texels = shadows
            .light_ids()
            .iter()
            .filter_map(|id| shadows.tiles(*id))
            .map(|t| t.texels())
            .sum();
        Ok(report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(eye: Vec3, target: Vec3) -> View {
        let fov_y = 1.0;
        View {
            view_proj: Mat4::perspective_rh(fov_y, 16.0 / 9.0, 0.1, 500.0)
                * Mat4::look_at_rh(eye, target, Vec3::Y),
            eye,
            fov_y,
            height: 1080.0,
        }
    }

    fn light(i: u32, position: Vec3, range: f32, tile: u32) -> TierLight {
        TierLight {
            id: LightId::new(i, 0),
            position,
            range,
            tile,
            maps: 2,
        }
    }

    #[test]
    fn projected_size_is_the_sphere_tangent_cone() {
        let v = view(Vec3::ZERO, Vec3::NEG_Z);
        // A sphere of radius 1 at 10 m: tan(asin(0.1)) / tan(0.5) of the height.
        let got = v.projected_diameter(Vec3::new(0.0, 0.0, -10.0), 1.0);
        let want = 1080.0 * (0.1f32.asin().tan()) / 0.5f32.tan();
        assert!((got - want).abs() < 1e-3 * want, "{got} against {want}");
        assert_eq!(v.projected_diameter(Vec3::new(0.0, 0.0, -0.5), 1.0), 1080.0);
        assert!(v.sees(Vec3::new(0.0, 0.0, -10.0), 1.0));
        assert!(!v.sees(Vec3::new(0.0, 0.0, 10.0), 1.0), "behind the camera");
        assert!(v.sees(Vec3::new(0.0, 0.0, 0.5), 1.0), "around the camera");
    }

    #[test]
    fn tiers_follow_size_with_hysteresis() {
        let mut tiers = CoverageTiers::new(TierPolicy {
            budget: u64::MAX,
            ..Default::default()
        })
        .unwrap();
        let v = view(Vec3::ZERO, Vec3::NEG_Z);
        // A light whose projected size sits just around the 512/256 boundary (362 px) as the
        // camera jitters: it settles on one tier and stays.
        let mut sizes = Vec::new();
        for k in 0..40 {
            let d = 10.0 + 0.3 * (k as f32 * 1.7).sin();
            let wanted = v.projected_diameter(Vec3::new(0.0, 0.0, -d), 1.8);
            let plan = tiers.plan(&[light(0, Vec3::new(0.0, 0.0, -d), 1.8, 256)], &v);
            sizes.push((wanted, plan[0].1));
        }
        let changes = sizes.windows(2).filter(|w| w[0].1 != w[1].1).count();
        assert!(sizes.iter().any(|s| (s.0 - 362.0).abs() < 40.0), "{sizes:?}");
        assert!(changes <= 1, "flickered {changes} times: {sizes:?}");
        // Far past the boundary it moves.
        let near = tiers.plan(&[light(0, Vec3::new(0.0, 0.0, -2.0), 1.8, 256)], &v);
        assert_eq!(near[0].1, 1024);
        let far = tiers.plan(&[light(0, Vec3::new(0.0, 0.0, -200.0), 1.8, 1024)], &v);
        assert_eq!(far[0].1, 64);
    }

    #[test]
    fn the_budget_shrinks_the_unseen_first_then_the_smallest() {
        let v = view(Vec3::ZERO, Vec3::NEG_Z);
        let policy = TierPolicy {
            // Room for one 1024 pair and one 512 pair.
            budget: 2 * 1024 * 1024 + 2 * 512 * 512,
            ..Default::default()
        };
        let mut tiers = CoverageTiers::new(policy).unwrap();
        let big = light(0, Vec3::new(0.0, 0.0, -3.0), 2.0, 1024);
        let mid = light(1, Vec3::new(3.0, 0.0, -12.0), 2.0, 1024);
        let behind = light(2, Vec3::new(0.0, 0.0, 30.0), 2.0, 1024);
        // The light behind was seen earlier (frame 1), the others now.
        let seen_before = view(Vec3::ZERO, Vec3::Z);
        tiers.plan(&[big, mid, behind], &seen_before);
        let plan = tiers.plan(&[big, mid, behind], &v);
        let side = |i: usize| plan[i].1;
        let texels: u64 = plan.iter().map(|(_, s)| 2 * (*s as u64).pow(2)).sum();
        assert!(texels <= tiers.policy().budget, "{plan:?}");
        assert_eq!(
            side(2),
            64,
            "the unseen light shrinks to the smallest tier first: {plan:?}"
        );
        assert_eq!(side(0), 1024, "the biggest on screen keeps its tier: {plan:?}");
        assert!(side(1) <= 512, "{plan:?}");
        // Without pressure an unseen light keeps its tiles.
        let mut roomy = CoverageTiers::new(TierPolicy {
            budget: u64::MAX,
            ..Default::default()
        })
        .unwrap();
        roomy.plan(&[behind], &seen_before);
        assert_eq!(
            roomy.plan(&[behind], &v)[0].1,
            roomy.plan(&[behind], &seen_before)[0].1
        );
    }

    #[test]
    fn bad_policies_are_errors() {
        for tiers in [vec![], vec![1000], vec![256, 512], vec![8], vec![256, 256]] {
            assert!(matches!(
                CoverageTiers::new(TierPolicy {
                    tiers,
                    ..Default::default()
                }),
                Err(TierError::Tiers(_))
            ));
        }
        for (t, h) in [(0.0, 1.2), (f32::NAN, 1.2), (1.0, 0.5), (1.0, f32::INFINITY)] {
            assert!(matches!(
                CoverageTiers::new(TierPolicy {
                    texels_per_pixel: t,
                    hysteresis: h,
                    ..Default::default()
                }),
                Err(TierError::Factors { .. })
            ));
        }
    }
}
