//! A differential soak of the shadow update: a seeded random sequence of frames adds, removes,
//! moves, turns, resizes and re-ranges lights and turns them between point and spot (spots and
//! point lights share the atlas), shows, hides and moves casters and turns them
//! dynamic or static (invalidating the lights when a static one changes, as the cached update
//! asks of its caller), invalidates lights, and updates through every cell of the update grid
//! (`Redraw::All | Changed` × `UpdatePath::PerMap | Instanced | GpuDriven`), under atlas pressure (more lights than fit) with both
//! full-atlas policies and both coverage modes. A twin `ShadowMaps` gets the same light
//! operations (so the allocator places every light the same way) and always draws with a
//! fresh full `render`; after every checked frame each live light's tiles must equal the
//! twin's texel for texel, both must hold the same lights in the same places, and the
//! allocator's invariants must hold (tiles inside the atlas, square, power-of-two, no two
//! overlapping).
//!
//! On a mismatch the test prints the seed, the frame and the operations, shrinks the sequence
//! to a smaller one that still fails, and prints that. `DPSM_SOAK_FRAMES` (default 150 per
//! configuration) and `DPSM_SOAK_SEED` set the length and the seed of a run; `DPSM_SOAK_DEBUG`
//! prints, on a mismatch, which tiles hold extra, missing or other depths.

mod common;

use std::time::Instant;

use common::{gpu, mesh_buffers, mesh_caster, Rng};
use dpsm::{
    Caster, Coverage, FullAtlasPolicy, LightFrame, LightId, ShadowConfig, ShadowLight, ShadowMaps, TileRect,
};
use dpsm_bench::gpu::{read_depths, GpuContext};
use dpsm_bench::scene::Mesh;
use glam::{Mat4, Vec3};

// Small enough that the lights often do not fit (a pair of 128² tiles takes a quarter).
const ATLAS: u32 = 256;
const MAX_LIGHTS: u32 = 8;
const TILES: [u32; 3] = [32, 64, 128];

#[derive(Clone, Copy, Debug, PartialEq)]
enum Path {
    Full,
    Cached,
    Instanced,
    GpuDriven,
    GpuDrivenCached,
    InstancedCached,
}

impl Path {
    /// The update options of this cell of the grid.
    fn options(self) -> dpsm::UpdateOptions<'static> {
        use dpsm::{Redraw, UpdatePath};
        let (redraw, path) = match self {
            Path::Full => (Redraw::All, UpdatePath::PerMap),
            Path::Cached => (Redraw::Changed, UpdatePath::PerMap),
            Path::Instanced => (Redraw::All, UpdatePath::Instanced),
            Path::GpuDriven => (Redraw::All, UpdatePath::GpuDriven),
            Path::GpuDrivenCached => (Redraw::Changed, UpdatePath::GpuDriven),
            Path::InstancedCached => (Redraw::Changed, UpdatePath::Instanced),
        };
        dpsm::UpdateOptions {
            redraw,
            path,
            timestamp_writes: None,
            counters: None,
        }
    }
}

#[derive(Clone, Debug)]
enum Op {
    /// A point light, or (`spot`: its full cone angle) a spot aimed down.
    AddLight {
        position: Vec3,
        range: f32,
        tile: u32,
        spot: Option<f32>,
    },
    RemoveLight(usize),
    MoveLight(usize, Vec3),
    TurnLight(usize, Vec3),
    ResizeLight(usize, u32),
    RangeLight(usize, f32),
    /// Point light (`None`) or spot of that cone, keeping the light's frame.
    ShapeLight(usize, Option<f32>),
    Invalidate(usize),
    ToggleCaster(usize),
    MoveCaster(usize, Vec3),
    SetDynamic(usize, bool),
    Frame(Path),
}

fn random_ops(seed: u64, frames: usize) -> Vec<Op> {
    let mut rng = Rng(seed.max(1));
    let mut ops = Vec::new();
    let point = |rng: &mut Rng| {
        Vec3::new(
            4.0 * rng.f32() - 2.0,
            0.3 + 2.5 * rng.f32(),
            4.0 * rng.f32() - 2.0,
        )
    };
    let pick = |rng: &mut Rng| (rng.next_u64() % 64) as usize;
    // Spots and point lights in one atlas: 40 % spots, of cones from 20° to a hemisphere.
    let cone = |rng: &mut Rng| (rng.f32() < 0.4).then(|| (20.0 + 160.0 * rng.f32()).to_radians());
    let mut emitted = 0;
    while emitted < frames {
        let op = match rng.next_u64() % 16 {
            0..=2 => Op::AddLight {
                position: point(&mut rng),
                range: 2.0 + 6.0 * rng.f32(),
                tile: TILES[(rng.next_u64() % 3) as usize],
                spot: cone(&mut rng),
            },
            3 => Op::RemoveLight(pick(&mut rng)),
            4 => Op::MoveLight(pick(&mut rng), point(&mut rng)),
            5 if rng.f32() < 0.5 => Op::TurnLight(pick(&mut rng), rng.unit()),
            5 => Op::ShapeLight(pick(&mut rng), cone(&mut rng)),
            6 => Op::ResizeLight(pick(&mut rng), TILES[(rng.next_u64() % 3) as usize]),
            7 => Op::RangeLight(pick(&mut rng), 1.0 + 8.0 * rng.f32()),
            8 => Op::Invalidate(pick(&mut rng)),
            9 => Op::ToggleCaster(pick(&mut rng)),
            10 => Op::MoveCaster(pick(&mut rng), 0.6 * (rng.unit() * Vec3::new(1.0, 0.3, 1.0))),
            11 => Op::SetDynamic(pick(&mut rng), rng.next_u64().is_multiple_of(2)),
            _ => {
                emitted += 1;
                Op::Frame(match rng.next_u64() % 6 {
                    0 => Path::Full,
                    1 => Path::Cached,
                    2 => Path::Instanced,
                    3 => Path::GpuDriven,
                    4 => Path::GpuDrivenCached,
                    _ => Path::InstancedCached,
                })
            }
        };
        ops.push(op);
    }
    ops
}

/// The scene's casters: a floor, and boxes and a pillar that come and go.
struct Geometry {
    /// Each mesh with its vertex and index buffers.
    buffers: Vec<(Mesh, wgpu::Buffer, wgpu::Buffer)>,
}

impl Geometry {
    fn new(device: &wgpu::Device) -> Self {
        let meshes = [
            Mesh::grid(
                Vec3::new(-4.0, 0.0, -4.0),
                Vec3::new(8.0, 0.0, 0.0),
                Vec3::new(0.0, 0.0, 8.0),
                4,
                4,
            ),
            Mesh::cuboid(Vec3::new(0.6, 0.6, 0.6), 0.6),
            Mesh::cuboid(Vec3::new(0.3, 1.6, 0.3), 0.4),
            Mesh::cuboid(Vec3::new(1.2, 0.2, 0.5), 0.6),
            Mesh::sphere(0.4, 12, 6),
        ];
        let buffers = meshes
            .into_iter()
            .map(|m| {
                let (vb, ib) = mesh_buffers(device, &m);
                (m, vb, ib)
            })
            .collect();
        Self { buffers }
    }
}

#[derive(Clone, Copy, PartialEq)]
struct CasterState {
    shown: bool,
    at: Vec3,
    dynamic: bool,
}

struct Run {
    s: ShadowMaps,
    twin: ShadowMaps,
    /// Live lights, in the order they were added (the same ids in both).
    lights: Vec<LightId>,
    casters: Vec<CasterState>,
}

fn casters<'a>(geometry: &'a Geometry, state: &[CasterState]) -> Vec<Caster<'a>> {
    geometry
        .buffers
        .iter()
        .zip(state)
        .filter(|(_, c)| c.shown)
        .map(|((mesh, vb, ib), c)| Caster {
            model: Mat4::from_translation(c.at),
            dynamic: c.dynamic,
            ..mesh_caster(vb, ib, mesh)
        })
        .collect()
}

fn overlap(a: TileRect, b: TileRect) -> bool {
    a.x < b.x + b.size && b.x < a.x + a.size && a.y < b.y + b.size && b.y < a.y + a.size
}

/// The allocator's invariants over the live lights, and that the twin placed them the same.
fn check_placement(run: &Run) -> Result<(), String> {
    let mut rects = Vec::new();
    for &id in &run.lights {
        let t = run.s.tiles(id).ok_or(format!("live light {id:?} has no tiles"))?;
        if run.twin.tiles(id) != Some(t) {
            return Err(format!(
                "{id:?}: tiles {t:?}, the twin's {:?}",
                run.twin.tiles(id)
            ));
        }
        for r in t.rects() {
            if !r.size.is_power_of_two() || r.x + r.size > ATLAS || r.y + r.size > ATLAS {
                return Err(format!(
                    "{id:?}: tile {r:?} is not a power-of-two square inside the atlas"
                ));
            }
            if let Some(o) = rects.iter().find(|o| overlap(**o, r)) {
                return Err(format!("{id:?}: tile {r:?} overlaps {o:?}"));
            }
            rects.push(r);
        }
    }
    let mut ids = run.s.light_ids();
    let mut want = run.lights.clone();
    ids.sort_by_key(|i| i.index());
    want.sort_by_key(|i| i.index());
    if ids != want || run.twin.light_ids() != ids {
        return Err(format!("live lights {ids:?}, expected {want:?}"));
    }
    Ok(())
}

fn tile_texels(atlas: &[f32], r: TileRect) -> impl Iterator<Item = f32> + '_ {
    (r.y..r.y + r.size).flat_map(move |y| (r.x..r.x + r.size).map(move |x| atlas[(y * ATLAS + x) as usize]))
}

/// `f` on both maps; an error of one but not the other (or different errors) is a mismatch.
fn both(
    run: &mut Run,
    frame: usize,
    op: &Op,
    f: impl Fn(&mut ShadowMaps) -> Result<(), dpsm::ShadowError>,
) -> Result<(), (usize, String)> {
    let (a, b) = (
        f(&mut run.s).map_err(|e| e.to_string()),
        f(&mut run.twin).map_err(|e| e.to_string()),
    );
    if a != b {
        return Err((frame, format!("{op:?}: {a:?}, the twin {b:?}")));
    }
    Ok(())
}

/// Runs `ops`; `Err((frame, what))` at the first checked frame that differs from the twin.
fn run_ops(
    ctx: &GpuContext,
    geometry: &Geometry,
    coverage: Coverage,
    policy: FullAtlasPolicy,
    ops: &[Op],
) -> Result<Tally, (usize, String)> {
    let config = ShadowConfig {
        atlas_size: ATLAS,
        max_lights: MAX_LIGHTS,
        full_policy: policy,
        coverage,
        guard: 0.0,
        depth: dpsm::AtlasDepth::Float32,
        exact: dpsm::ExactOptions::default(),
    };
    let mut run = Run {
        s: ShadowMaps::new(&ctx.device, &ctx.queue, config).unwrap(),
        twin: ShadowMaps::new(&ctx.device, &ctx.queue, config).unwrap(),
        lights: Vec::new(),
        casters: vec![
            CasterState {
                shown: true,
                at: Vec3::ZERO,
                dynamic: false,
            };
            geometry.buffers.len()
        ],
    };
    for (i, c) in run.casters.iter_mut().enumerate().skip(1) {
        c.at = Vec3::new(i as f32 - 2.5, 0.0, 0.7 * (i as f32 - 2.0));
    }
    let mut frame = 0;
    let frames_total = ops.iter().filter(|o| matches!(o, Op::Frame(_))).count();
    let mut drawn = run.casters.clone();
    let mut raster_instanced = false;
    let mut tally = Tally::default();
    for op in ops {
        // The light operations go to both; their results must agree (an atlas-full error on
        // one and not the other would be a divergence in itself).
        let light = |lights: &Vec<LightId>, k: usize| (!lights.is_empty()).then(|| lights[k % lights.len()]);
        let n = run.casters.len();
        match *op {
            Op::AddLight {
                position,
                range,
                tile,
                spot,
            } => {
                let l = match spot {
                    Some(angle) => ShadowLight::spot(position, Vec3::NEG_Y, angle, range, tile)
                        .unwrap_or_else(|e| unreachable!("the soak's spots are valid: {e}")),
                    None => ShadowLight::new(position, range, tile),
                };
                match (run.s.add_light(l), run.twin.add_light(l)) {
                    (Ok(x), Ok(y)) if x == y => run.lights.push(x),
                    (Err(_), Err(_)) => tally.refused += 1,
                    (a, b) => return Err((frame, format!("{op:?}: {a:?}, the twin {b:?}"))),
                }
            }
            Op::RemoveLight(k) => {
                if let Some(id) = light(&run.lights, k) {
                    both(&mut run, frame, op, |s| s.remove_light(id))?;
                    run.lights.retain(|&l| l != id);
                }
            }
            Op::MoveLight(k, _)
            | Op::TurnLight(k, _)
            | Op::ResizeLight(k, _)
            | Op::RangeLight(k, _)
            | Op::ShapeLight(k, _) => {
                if let Some(id) = light(&run.lights, k) {
                    let mut l = *run.s.light(id).unwrap_or_else(|| unreachable!("live"));
                    match *op {
                        Op::MoveLight(_, p) => l.frame.position = p,
                        Op::TurnLight(_, axis) => l.frame = LightFrame::looking(l.frame.position, axis),
                        Op::ResizeLight(_, t) => l.tile_size = t,
                        Op::RangeLight(_, r) => l.range = r,
                        Op::ShapeLight(_, cone) => {
                            l.kind = cone.map_or(dpsm::LightKind::Point, |outer_angle| {
                                dpsm::LightKind::Spot { outer_angle }
                            })
                        }
                        _ => unreachable!(),
                    }
                    both(&mut run, frame, op, |s| s.update_light(id, l))?;
                }
            }
            Op::Invalidate(k) => {
                if let Some(id) = light(&run.lights, k) {
                    both(&mut run, frame, op, |s| s.invalidate(id))?;
                }
            }
            // The floor (caster 0) stays.
            Op::ToggleCaster(k) | Op::MoveCaster(k, _) | Op::SetDynamic(k, _) if k % n != 0 => {
                let c = &mut run.casters[k % n];
                match *op {
                    Op::ToggleCaster(_) => c.shown ^= true,
                    Op::MoveCaster(_, d) => c.at += d,
                    Op::SetDynamic(_, d) => c.dynamic = d,
                    _ => unreachable!(),
                }
            }
            Op::Frame(path) => {
                // The cached update's promise is that the static casters are as they were at
                // each light's last update. A caster that changed since the last frame and was
                // static then, or is static now, breaks it, so the engine says so with
                // invalidate_all, as the docs ask (a caster turned dynamic and then moved or
                // hidden included: dpsm cannot know it was static before). A caster dynamic
                // both then and now needs nothing: that the cached path handles it is what is
                // under test.
                let static_changed = run.casters.iter().zip(&drawn).any(|(now, then)| {
                    now != then && ((then.shown && !then.dynamic) || (now.shown && !now.dynamic))
                });
                if static_changed {
                    run.s.invalidate_all();
                }
                drawn = run.casters.clone();
                let list = casters(geometry, &run.casters);
                let mut encoder = ctx.device.create_command_encoder(&Default::default());
                let drawn = run.s.update(&mut encoder, &list, path.options());
                let stats = drawn.map_err(|e| (frame, format!("{path:?}: {e}")))?;
                tally.frames[path as usize] += 1;
                tally.skipped += stats.skipped as u64;
                tally.lights_max = tally.lights_max.max(run.lights.len());
                let spots = run
                    .lights
                    .iter()
                    .filter(|&&id| run.s.light(id).is_some_and(ShadowLight::is_spot))
                    .count();
                tally.mixed_frames += (spots > 0 && spots < run.lights.len()) as usize;
                run.twin
                    .update(&mut encoder, &list, dpsm::UpdateOptions::default())
                    .map_err(|e| (frame, format!("twin: {e}")))?;
                ctx.queue.submit([encoder.finish()]);
                check_placement(&run).map_err(|e| (frame, e))?;
                let got = read_depths(&ctx.device, &ctx.queue, run.s.atlas_texture()).unwrap();
                let want = read_depths(&ctx.device, &ctx.queue, run.twin.atlas_texture()).unwrap();
                // Exact coverage decides each texel by its own ray, so every path gives the
                // same bits. The raster instanced pass reaches the same pixels through another
                // transform and may round a few edge texels the other way (see
                // tests/cached_shadows.rs), so there a handful per light may differ.
                // (The cached path keeps such tiles until they are redrawn, so the allowance
                // lasts until a full render.)
                match path {
                    Path::Instanced | Path::GpuDriven => raster_instanced = coverage == Coverage::Raster,
                    Path::Full => raster_instanced = false,
                    // A cached frame keeps what is there; the GPU-driven one redraws with the
                    // instanced pass.
                    Path::Cached => {}
                    Path::GpuDrivenCached | Path::InstancedCached => {
                        raster_instanced |= coverage == Coverage::Raster
                    }
                }
                let tolerance = if raster_instanced {
                    32 * run.lights.len()
                } else {
                    0
                };
                let mut differ = 0;
                for &id in &run.lights {
                    let t = run.s.tiles(id).unwrap_or_else(|| unreachable!());
                    for r in t.rects() {
                        tally.compared += (r.size * r.size) as u64;
                        tally.covered += tile_texels(&want, r).filter(|d| *d < 1.0).count() as u64;
                        differ += tile_texels(&got, r)
                            .zip(tile_texels(&want, r))
                            .filter(|(a, b)| a.to_bits() != b.to_bits() && (a - b).abs() > 1e-5)
                            .count();
                    }
                }
                if differ > tolerance && std::env::var("DPSM_SOAK_DEBUG").is_ok() {
                    for &id in &run.lights {
                        let t = run.s.tiles(id).unwrap_or_else(|| unreachable!());
                        for r in t.rects() {
                            let (mut extra, mut missing, mut other) = (0, 0, 0);
                            for (a, b) in tile_texels(&got, r).zip(tile_texels(&want, r)) {
                                if a.to_bits() == b.to_bits() {
                                    continue;
                                }
                                if a < 1.0 && b == 1.0 {
                                    extra += 1
                                } else if a == 1.0 && b < 1.0 {
                                    missing += 1
                                } else {
                                    other += 1
                                }
                            }
                            eprintln!("{id:?} {r:?}: extra {extra} missing {missing} other {other}");
                        }
                    }
                }
                if differ > tolerance {
                    return Err((
                        frame,
                        format!("{path:?}: {differ} texels differ from a fresh render"),
                    ));
                }
                frame += 1;
                if frame > frames_total / 10 {
                    let (objects, rss) = resources(&ctx.device);
                    let half = if frame <= frames_total / 2 {
                        &mut tally.first_half
                    } else {
                        &mut tally.second_half
                    };
                    for (m, o) in half.0.iter_mut().zip(objects) {
                        *m = (*m).max(o);
                    }
                    half.1 = half.1.max(rss);
                }
            }
            _ => {}
        }
    }
    Ok(tally)
}

/// Live wgpu objects (buffers, texture views, bind groups, render pipelines) and the
/// process's resident memory in bytes. (wgpu-hal's texture count is not read: on Vulkan it
/// goes below zero here.)
fn resources(device: &wgpu::Device) -> ([usize; 4], u64) {
    let c = device.get_internal_counters().hal;
    let rss = std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1).and_then(|p| p.parse::<u64>().ok()))
        .map_or(0, |pages| pages * 4096);
    (
        [
            c.buffers.read() as usize,
            c.texture_views.read() as usize,
            c.bind_groups.read() as usize,
            c.render_pipelines.read() as usize,
        ],
        rss,
    )
}

/// What a run exercised.
#[derive(Debug, Default)]
struct Tally {
    /// The most live objects (`resources`) and resident bytes over the first and the second
    /// half of the frames, after a warm-up of a tenth.
    first_half: ([usize; 4], u64),
    second_half: ([usize; 4], u64),
    /// Frames per path: full, cached, instanced, GPU-driven, GPU-driven cached, instanced cached.
    frames: [usize; 6],
    /// Lights a cached update left as they were.
    skipped: u64,
    /// Lights refused (atlas full or every slot taken).
    refused: usize,
    /// Most lights live at once.
    lights_max: usize,
    /// Frames drawn with spots and point lights live together.
    mixed_frames: usize,
    /// Tile texels compared, and of those the ones holding a caster's depth.
    compared: u64,
    covered: u64,
}

/// Drops chunks of `ops` while the run still fails, halving the chunk down to single ops.
fn shrink(
    ctx: &GpuContext,
    geometry: &Geometry,
    coverage: Coverage,
    policy: FullAtlasPolicy,
    mut ops: Vec<Op>,
) -> Vec<Op> {
    let mut chunk = ops.len() / 2;
    let mut tries = 0;
    while chunk >= 1 && tries < 300 {
        let mut start = 0;
        while start < ops.len() && tries < 300 {
            let mut smaller = ops.clone();
            smaller.drain(start..(start + chunk).min(ops.len()));
            tries += 1;
            if run_ops(ctx, geometry, coverage, policy, &smaller).is_err() {
                ops = smaller;
            } else {
                start += chunk;
            }
        }
        chunk /= 2;
    }
    ops
}

#[test]
fn every_update_path_matches_a_fresh_render_over_a_random_run() {
    let ctx = gpu();
    let geometry = Geometry::new(&ctx.device);
    let frames: usize = std::env::var("DPSM_SOAK_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(150);
    let seed: u64 = std::env::var("DPSM_SOAK_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x5EED_2026);
    let mut coverages = vec![Coverage::Auto];
    if ctx.device.features().contains(ShadowMaps::REQUIRED_FEATURES) {
        coverages.push(Coverage::Raster);
    }
    for (c, coverage) in coverages.into_iter().enumerate() {
        for (p, policy) in [
            FullAtlasPolicy::Error,
            FullAtlasPolicy::Downgrade { min_tile: 32 },
        ]
        .into_iter()
        .enumerate()
        {
            let seed = seed.wrapping_add(4 * c as u64 + p as u64);
            let ops = random_ops(seed, frames);
            let start = Instant::now();
            match run_ops(&ctx, &geometry, coverage, policy, &ops) {
                Ok(t) => {
                    println!(
                        "{coverage:?}, {policy:?}, seed {seed}: {} frames (full / cached / instanced / GPU-driven / GPU-driven cached / instanced cached {:?}), {} operations, \
                         every frame equal to a fresh render ({} texels compared, {} of them covered); {} cached skips, {} lights refused, up to {} live, {} frames with spots and point lights together ({:.1} s)",
                        t.frames.iter().sum::<usize>(),
                        t.frames,
                        ops.len(),
                        t.compared,
                        t.covered,
                        t.skipped,
                        t.refused,
                        t.lights_max,
                        t.mixed_frames,
                        start.elapsed().as_secs_f32()
                    );
                    assert!(t.frames.iter().all(|&f| f > 0), "every path ran: {t:?}");
                    assert!(
                        t.mixed_frames > 0,
                        "spots and point lights shared the atlas: {t:?}"
                    );
                    assert!(t.covered > t.compared / 20, "the casters cover the tiles: {t:?}");
                    // Flat after warm-up: no more live objects in the second half than in the
                    // first, and resident memory within a quarter of it.
                    let ((first, rss1), (second, rss2)) = (t.first_half, t.second_half);
                    println!("  live buffers, texture views, bind groups, render pipelines: first half at most {first:?}, second {second:?}; resident {} / {} MiB", rss1 >> 20, rss2 >> 20);
                    if frames >= 40 {
                        assert!(first[0] > 0, "wgpu counts its objects (the `counters` feature)");
                        // The exact pass keeps a geometry bind group per caster shown, so
                        // that count may rise by up to one per caster and map when the second
                        // half happens to show more casters at once than the first did.
                        let slack = [0, 0, 2 * geometry.buffers.len(), 0];
                        assert!(
                            second
                                .iter()
                                .zip(&first)
                                .zip(slack)
                                .all(|((b, a), s)| *b <= a + s),
                            "objects grew: {first:?} then {second:?}"
                        );
                        assert!(
                            rss2 <= rss1 + rss1 / 4,
                            "resident memory grew: {rss1} then {rss2}"
                        );
                    }
                }
                Err((frame, what)) => {
                    let small = shrink(&ctx, &geometry, coverage, policy, ops.clone());
                    panic!(
                        "{coverage:?}, {policy:?}, seed {seed} (DPSM_SOAK_SEED={}): frame {frame}: {what}\n\
                         shrunk to {} operations: {small:#?}",
                        seed.wrapping_sub(4 * c as u64 + p as u64),
                        small.len()
                    );
                }
            }
        }
    }
}
