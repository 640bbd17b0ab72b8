//! One update of the shadow maps: what the engine asks for ([`UpdateOptions`]: which lights to
//! redraw, [`Redraw`]; by which path, [`UpdatePath`]; timestamps), and the planner every path
//! shares. The planner decides which maps to draw, which tiles to clear first and, where the CPU
//! culls, which casters reach which map ([`Plan`]); each path then encodes that plan its own way,
//! and [`commit`] marks what it drew as current. There is one copy of the dirty and dynamic
//! bookkeeping, whatever the path.

use glam::Vec3;

use crate::atlas::{LightTiles, TileRect};
use crate::caster::{world_bounds, Caster};
use crate::hemisphere::{cull_cone, hemisphere_record, reaches, GpuHemisphereParams};
use crate::light::ShadowLight;

/// Which lights an update redraws.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Redraw {
    /// Every light: the atlas is cleared and drawn afresh.
    #[default]
    All,
    /// Only the lights whose shadows may have changed (cached shadow maps): a light is redrawn
    /// when it was added, changed by [`crate::ShadowMaps::update_light`] or
    /// [`crate::ShadowMaps::invalidate`]d since its last update, or when a
    /// [`Caster::dynamic`] caster reaches it now or reached it at its last update. Everything
    /// else is the caller's promise: the static casters (`dynamic: false`) are the same, in the
    /// same place, as at each light's last update; say otherwise with
    /// [`crate::ShadowMaps::invalidate`]. Casters have no identity across calls, so a caster
    /// that was static at a light's last update and is now moved, hidden or flagged dynamic is
    /// a change to the static casters too (invalidate what it reached); one dynamic then and now
    /// needs nothing. The pass loads the atlas and clears each redrawn tile with a full-tile
    /// triangle at depth 1, so a redrawn light's tiles come out texel for texel as
    /// [`Redraw::All`] would draw them on the same path. Every update marks what it drew as
    /// current when it is recorded, so submit every encoder an update records into.
    Changed,
}

/// How an update draws the maps; every path fills the same atlas.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum UpdatePath {
    /// The CPU culls every (caster, map) pair by bounding sphere. With
    /// [`crate::Coverage::Raster`], one draw per caster and map, in the map's viewport; with
    /// [`crate::Coverage::Exact`], per batch of (triangle, map) pairs a setup dispatch per run
    /// of casters on the same buffers, a refine dispatch and indirect draws of the records
    /// (`docs/design.md`, "Coverage").
    #[default]
    PerMap,
    /// As [`Self::PerMap`], with one draw per caster instead of one per caster and map in
    /// [`crate::Coverage::Raster`]: an instance per map the caster reaches, placed in its tile
    /// by the vertex shader (clip distances at the tile's edges and the hemisphere plane), so
    /// the draw calls grow with the casters, not with casters × lights. The atlas matches
    /// [`Self::PerMap`]'s up to rasterization rounding at triangle edges (a different transform
    /// to the same pixels). With [`crate::Coverage::Exact`] it is the same update as
    /// [`Self::PerMap`], texel for texel. Needs storage buffers in vertex shaders in raster
    /// mode.
    Instanced,
    /// The culling on the GPU: a compute pass tests every (caster, map) pair by bounding sphere
    /// and writes each caster's instance list and indirect arguments, and the render pass draws
    /// from those, so the CPU's work grows with the casters only. With
    /// [`crate::Coverage::Raster`] the vertex stage is [`Self::Instanced`]'s, and so is the
    /// atlas, texel for texel; with [`crate::Coverage::Exact`] the exact compute setup takes
    /// every caster against every map and culls each pair itself, one test per workgroup
    /// and map, and the atlas is [`Self::PerMap`]'s, texel for texel. (Where the drawn maps
    /// outgrow the direct tests' texel buffer, one storage binding of texels, or
    /// [`crate::ExactOptions::direct_texels`] is 0, the exact setup runs in the vertex stage
    /// instead: a quad per triangle, an instance per map
    /// reached, the same atlas at several times the cost.) Casters on the same buffers are
    /// one `multi_draw_indexed_indirect` where the device has
    /// [`wgpu::Features::INDIRECT_FIRST_INSTANCE`]. Needs compute shaders and storage buffers
    /// in vertex shaders ([`crate::ShadowMaps::supports`]). Its stats count no culled pairs
    /// or triangles (the GPU decides them).
    GpuDriven,
}

/// What one update does. `UpdateOptions::default()` redraws every light on the per-map path,
/// untimed.
#[derive(Clone, Debug, Default)]
pub struct UpdateOptions<'a> {
    /// Which lights to redraw.
    pub redraw: Redraw,
    /// How to draw them.
    pub path: UpdatePath,
    /// Times the update where the device has timestamp queries: the beginning index is
    /// written as its first pass starts, the end index as its last pass ends.
    pub timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'a>>,
    /// Counts the update's work where the device has pipeline-statistics queries: each of its
    /// passes takes the next query ([`crate::WorkCounters`]).
    pub counters: Option<&'a crate::WorkCounters>,
}

/// A light's slot in the maps: the light, its tiles and whether they hold its shadows.
pub(crate) struct Slot {
    pub(crate) light: ShadowLight,
    pub(crate) tiles: LightTiles,
    /// Its tiles do not hold its current shadows (new, changed or invalidated).
    pub(crate) dirty: bool,
    /// A dynamic caster reached it at its last update, so the next one must redraw it even
    /// if no dynamic caster reaches it then (to erase the old shadow).
    pub(crate) dynamic_reach: bool,
}

impl Slot {
    /// Whether one of the dynamic casters (`dynamic`, indices into `world_bounds`) reaches this
    /// light now: a test per dynamic caster, not per caster.
    fn reached_by(&self, dynamic: &[usize], world_bounds: &[Option<(Vec3, f32)>], guard_scale: f32) -> bool {
        let cone = cull_cone(&self.light, self.tiles.size(), guard_scale);
        dynamic.iter().any(|&i| {
            self.light
                .hemispheres()
                .iter()
                .any(|&h| reaches(&self.light, world_bounds[i], h, cone))
        })
    }

    /// Whether a cached update may leave this light's tiles as they are, given whether a
    /// dynamic caster reaches it now.
    fn unchanged(&self, dynamic_now: bool) -> bool {
        !self.dirty && !dynamic_now && !self.dynamic_reach
    }
}

/// What one update draws, whatever the path.
pub(crate) struct Plan {
    /// The maps to draw, two per light drawn (front, back), in slot order.
    pub(crate) maps: Vec<GpuHemisphereParams>,
    /// Each map's tile.
    pub(crate) tiles: Vec<TileRect>,
    /// Per map, the casters that reach it, in order (empty lists where the GPU culls).
    pub(crate) reach: Vec<Vec<usize>>,
    /// Every caster's world bounding sphere (`None`: unbounded).
    pub(crate) world_bounds: Vec<Option<(Vec3, f32)>>,
    /// The pass loads the atlas and clears [`Self::tiles`] first; else it clears the atlas.
    pub(crate) load: bool,
    /// The lights drawn: (slot, whether a dynamic caster reaches it now).
    drawn: Vec<(usize, bool)>,
    /// Lights left as they were.
    pub(crate) skipped: u32,
    /// (caster, map) pairs the CPU culled.
    pub(crate) culled: u32,
}

impl Plan {
    /// The tiles to clear before drawing: the drawn tiles when the atlas is loaded.
    pub(crate) fn clears(&self) -> &[TileRect] {
        if self.load {
            &self.tiles
        } else {
            &[]
        }
    }

    /// The (caster, map) jobs, caster by caster and map by map within a caster.
    pub(crate) fn jobs(&self) -> Vec<(usize, usize)> {
        let mut jobs: Vec<(usize, usize)> = self
            .reach
            .iter()
            .enumerate()
            .flat_map(|(m, casters)| casters.iter().map(move |&i| (i, m)))
            .collect();
        jobs.sort_by_key(|&(caster, _)| caster);
        jobs
    }

    /// Per caster, the maps it reaches, in map order.
    pub(crate) fn by_caster(&self, casters: usize) -> Vec<Vec<usize>> {
        let mut lists = vec![Vec::new(); casters];
        for (m, reach) in self.reach.iter().enumerate() {
            for &i in reach {
                lists[i].push(m);
            }
        }
        lists
    }
}

/// Plans an update of the lights in `slots` with `casters`. `cull` says whether the CPU tests
/// each (caster, map) pair ([`UpdatePath::GpuDriven`] culls on the GPU); `atlas_cleared`
/// whether an earlier update has cleared the whole atlas (before that even a
/// [`Redraw::Changed`] update clears it, so no texel outside every tile keeps the texture's
/// initial zero).
pub(crate) fn plan(
    slots: &[Option<Slot>],
    casters: &[Caster],
    redraw: Redraw,
    cull: bool,
    atlas_cleared: bool,
    guard_scale: f32,
) -> Plan {
    let world_bounds = world_bounds(casters);
    let dynamic: Vec<usize> = (0..casters.len()).filter(|&i| casters[i].dynamic).collect();
    let cached = redraw == Redraw::Changed;
    let mut plan = Plan {
        maps: Vec::new(),
        tiles: Vec::new(),
        reach: Vec::new(),
        world_bounds: Vec::new(),
        load: cached && atlas_cleared,
        drawn: Vec::new(),
        skipped: 0,
        culled: 0,
    };
    for (index, slot) in slots.iter().enumerate() {
        let Some(slot) = slot else { continue };
        // Only the dynamic casters decide whether a clean light is redrawn.
        let dynamic_now = slot.reached_by(&dynamic, &world_bounds, guard_scale);
        if cached && slot.unchanged(dynamic_now) {
            plan.skipped += 1;
            continue;
        }
        plan.drawn.push((index, dynamic_now));
        let cone = cull_cone(&slot.light, slot.tiles.size(), guard_scale);
        for (h, tile) in slot.tiles.maps() {
            plan.maps
                .push(hemisphere_record(&slot.light, tile, h, guard_scale));
            plan.tiles.push(tile);
            let reach: Vec<usize> = if cull {
                (0..casters.len())
                    .filter(|&i| reaches(&slot.light, world_bounds[i], h, cone))
                    .collect()
            } else {
                Vec::new()
            };
            if cull {
                plan.culled += (casters.len() - reach.len()) as u32;
            }
            plan.reach.push(reach);
        }
    }
    plan.world_bounds = world_bounds;
    plan
}

/// Marks the lights `plan` drew as current, once their update is recorded.
pub(crate) fn commit(slots: &mut [Option<Slot>], plan: &Plan) {
    for &(index, dynamic_now) in &plan.drawn {
        if let Some(slot) = slots[index].as_mut() {
            slot.dirty = false;
            slot.dynamic_reach = dynamic_now;
        }
    }
}

/// Marks every light stale, so that the next update draws them all (an update failed after
/// it may have recorded part of its work).
pub(crate) fn mark_all_stale(slots: &mut [Option<Slot>]) {
    for slot in slots.iter_mut().flatten() {
        slot.dirty = true;
    }
}
