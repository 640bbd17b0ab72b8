//! The cached update (`Redraw::Changed`): lights nothing changed for keep their
//! tiles, and every light it redraws comes out texel for texel as a fresh full render.

mod common;

use common::gpu;
use dpsm::{
    Caster, Coverage, FullAtlasPolicy, LightId, Redraw, ShadowConfig, ShadowLight, ShadowMaps, ShadowStats,
    TileRect, UpdateOptions, UpdatePath,
};
use dpsm_bench::gpu::{read_depths, GpuContext};
use dpsm_bench::scene::{GpuScene, Scene};
use glam::{Mat4, Vec3};

const LIGHTS: [Vec3; 4] = [
    Vec3::new(-3.0, 3.0, -2.0),
    Vec3::new(3.0, 3.0, -2.0),
    Vec3::new(-3.0, 3.0, 3.0),
    Vec3::new(3.5, 2.5, 3.0),
];

/// Maps of `coverage` with a light of range 6 (each reaches only part of the room) and a 256²
/// tile at each of `positions`.
fn maps_of(ctx: &GpuContext, positions: &[Vec3], coverage: Coverage) -> ShadowMaps {
    maps_tuned(ctx, positions, coverage, dpsm::ExactOptions::default())
}

/// [`maps_of`] with the exact pass tuned by `exact`.
fn maps_tuned(
    ctx: &GpuContext,
    positions: &[Vec3],
    coverage: Coverage,
    exact: dpsm::ExactOptions,
) -> ShadowMaps {
    let mut s = ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        ShadowConfig {
            atlas_size: 1024,
            max_lights: positions.len() as u32,
            coverage,
            exact,
            ..Default::default()
        },
    )
    .unwrap();
    for p in positions {
        s.add_light(ShadowLight::new(*p, 6.0, 256)).unwrap();
    }
    s
}

/// [`maps_of`] in the device's default coverage mode.
fn shadow_maps(ctx: &GpuContext, positions: &[Vec3]) -> ShadowMaps {
    maps_of(ctx, positions, Coverage::Auto)
}

/// One update of `s` on `path`, submitted; the atlas after it and the update's stats.
fn update_on(
    ctx: &GpuContext,
    s: &mut ShadowMaps,
    casters: &[Caster],
    redraw: Redraw,
    path: UpdatePath,
) -> (Vec<f32>, ShadowStats) {
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    let options = UpdateOptions {
        redraw,
        path,
        timestamp_writes: None,
        counters: None,
    };
    let stats = s.update(&mut encoder, casters, options).unwrap();
    ctx.queue.submit([encoder.finish()]);
    (
        read_depths(&ctx.device, &ctx.queue, s.atlas_texture()).unwrap(),
        stats,
    )
}

/// A per-map update: `Redraw::Changed` where `cached`, else `Redraw::All`.
fn update(ctx: &GpuContext, s: &mut ShadowMaps, casters: &[Caster], cached: bool) -> (Vec<f32>, ShadowStats) {
    let redraw = if cached { Redraw::Changed } else { Redraw::All };
    update_on(ctx, s, casters, redraw, UpdatePath::PerMap)
}

/// The atlas a fresh `ShadowMaps` draws with `render` for these lights and casters.
fn fresh(ctx: &GpuContext, positions: &[Vec3], casters: &[Caster]) -> Vec<f32> {
    let mut s = shadow_maps(ctx, positions);
    update(ctx, &mut s, casters, false).0
}

fn differing(a: &[f32], b: &[f32]) -> usize {
    a.iter()
        .zip(b)
        .filter(|(x, y)| x.to_bits() != y.to_bits())
        .count()
}

#[test]
fn unchanged_lights_are_skipped_and_redrawn_ones_match_a_fresh_render() {
    let ctx = gpu();
    let mut scene = Scene::builtin(0);
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let mut positions = LIGHTS.to_vec();
    let mut s = shadow_maps(&ctx, &positions);
    let casters = gpu_scene.casters(&scene);

    // The first update draws every light.
    let (first, stats) = update(&ctx, &mut s, &casters, true);
    assert_eq!((stats.hemispheres, stats.skipped), (8, 0));
    assert_eq!(differing(&first, &fresh(&ctx, &positions, &casters)), 0);

    // Nothing changed: nothing drawn, the atlas as it was.
    let (again, stats) = update(&ctx, &mut s, &casters, true);
    assert_eq!((stats.hemispheres, stats.draws, stats.skipped), (0, 0, 4));
    assert_eq!(differing(&again, &first), 0);

    // The same parameters again change nothing either.
    let id = s.light_ids()[1];
    s.update_light(id, *s.light(id).unwrap()).unwrap();
    assert_eq!(update(&ctx, &mut s, &casters, true).1.skipped, 4);

    // One light moves: only it is redrawn, and the atlas is a fresh render's.
    positions[1] = Vec3::new(2.0, 2.0, -1.0);
    s.update_light(id, ShadowLight::new(positions[1], 6.0, 256))
        .unwrap();
    let (moved, stats) = update(&ctx, &mut s, &casters, true);
    assert_eq!((stats.hemispheres, stats.skipped), (2, 3));
    assert!(
        differing(&moved, &first) > 1000,
        "the moved light's shadows changed"
    );
    assert_eq!(differing(&moved, &fresh(&ctx, &positions, &casters)), 0);

    // A column (object 11, at x 4.6, z 3.4, out of light 0's reach) becomes dynamic where it
    // stands: the lights it reaches are redrawn (the same shadows), the others skipped.
    let column = 11;
    let mut casters = gpu_scene.casters(&scene);
    casters[column].dynamic = true;
    let (marked, stats) = update(&ctx, &mut s, &casters, true);
    assert!(stats.skipped >= 1 && stats.skipped < 4, "{stats:?}");
    assert_eq!(differing(&marked, &moved), 0);

    // It moves: the lights it reaches now or reached then are redrawn.
    scene.objects[column].model = Mat4::from_translation(Vec3::new(4.0, 0.0, 1.5));
    let mut casters = gpu_scene.casters(&scene);
    casters[column].dynamic = true;
    let (with_column, _) = update(&ctx, &mut s, &casters, true);
    assert_eq!(differing(&with_column, &fresh(&ctx, &positions, &casters)), 0);

    // It leaves every light's range: the lights it reached last time are redrawn once more,
    // so its old shadow goes too.
    scene.objects[column].model = Mat4::from_translation(Vec3::new(0.0, 50.0, 0.0));
    let mut casters = gpu_scene.casters(&scene);
    casters[column].dynamic = true;
    let (gone, stats) = update(&ctx, &mut s, &casters, true);
    assert!(stats.hemispheres > 0, "{stats:?}");
    assert_eq!(differing(&gone, &fresh(&ctx, &positions, &casters)), 0);
    // And then nothing reaches anything dynamic: all skipped.
    assert_eq!(update(&ctx, &mut s, &casters, true).1.skipped, 4);

    // A static change the library cannot see, announced by the caller.
    scene.objects[column].model = Mat4::from_translation(Vec3::new(2.5, 1.2, 2.5));
    let casters = gpu_scene.casters(&scene);
    s.invalidate_all();
    let (invalidated, stats) = update(&ctx, &mut s, &casters, true);
    assert_eq!((stats.hemispheres, stats.skipped), (8, 0));
    assert_eq!(differing(&invalidated, &fresh(&ctx, &positions, &casters)), 0);
    s.invalidate(s.light_ids()[0]).unwrap();
    let (one, stats) = update(&ctx, &mut s, &casters, true);
    assert_eq!((stats.hemispheres, stats.skipped), (2, 3));
    assert_eq!(differing(&one, &invalidated), 0);
}

#[test]
fn instanced_update_draws_once_per_caster_and_matches_the_simple_path() {
    let ctx = gpu();
    let scene = Scene::builtin(0);
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let casters = gpu_scene.casters(&scene);
    let mut simple = shadow_maps(&ctx, &LIGHTS);
    let (want, simple_stats) = update(&ctx, &mut simple, &casters, false);
    let mut instanced = shadow_maps(&ctx, &LIGHTS);
    let (got, stats) = update_on(&ctx, &mut instanced, &casters, Redraw::All, UpdatePath::Instanced);
    println!("simple: {simple_stats:?}\ninstanced: {stats:?}");
    if simple.coverage() == Coverage::Raster {
        // One draw per caster that reaches anything, against one per caster and hemisphere.
        assert!(stats.draws <= casters.len() as u32, "{stats:?}");
        assert!(
            simple_stats.draws > 2 * stats.draws,
            "{simple_stats:?} against {stats:?}"
        );
    } else {
        // Exact coverage serves both with one setup dispatch per caster (for every hemisphere
        // it reaches) and one indirect draw per batch of records.
        assert_eq!(stats.dispatches, simple_stats.dispatches, "{stats:?}");
        assert_eq!(stats.draws, simple_stats.draws, "{stats:?}");
    }
    assert_eq!(
        stats.triangles, simple_stats.triangles,
        "the same triangles, drawn once each per map"
    );
    assert_eq!(stats.culled, simple_stats.culled);
    let texels = want.len();
    let differ = want
        .iter()
        .zip(&got)
        .filter(|(a, b)| (**a - **b).abs() > 1e-5)
        .count();
    println!("{differ} of {texels} texels differ by more than 1e-5");
    if simple.coverage() == Coverage::Exact {
        // Exact coverage decides every texel by its own ray against the same pulled triangle,
        // whatever the covering triangle's transform: texel for texel the same atlas.
        assert_eq!(differ, 0, "{differ} of {texels} texels differ");
    } else {
        // Raster: a different transform to the same pixels may round a triangle edge the other
        // way, so a few texels along edges may differ (measured: 12 of 1 048 576; a transform
        // error would move whole edges, thousands).
        assert!(differ <= 64, "{differ} of {texels} texels differ");
    }
}

/// The texels of `rect` in an atlas of side `size`, row by row.
fn tile(atlas: &[f32], size: u32, rect: TileRect) -> Vec<f32> {
    (rect.y..rect.y + rect.size)
        .flat_map(|y| (rect.x..rect.x + rect.size).map(move |x| atlas[(y * size + x) as usize]))
        .collect()
}

/// A light's two tiles as drawn in `atlas`.
fn tiles_of(s: &ShadowMaps, atlas: &[f32], id: LightId) -> Vec<f32> {
    let t = s.tiles(id).unwrap();
    let size = s.atlas_texture().width();
    t.rects().flat_map(|r| tile(atlas, size, r)).collect()
}

#[test]
fn a_light_whose_tiles_moved_on_a_failed_resize_is_redrawn() {
    let ctx = gpu();
    let scene = Scene::builtin(0);
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let casters = gpu_scene.casters(&scene);
    let config = ShadowConfig {
        atlas_size: 1024,
        max_lights: 4,
        full_policy: FullAtlasPolicy::Error,
        ..Default::default()
    };
    let mut s = ShadowMaps::new(&ctx.device, &ctx.queue, config).unwrap();
    let ids: Vec<LightId> = LIGHTS[..3]
        .iter()
        .map(|p| s.add_light(ShadowLight::new(*p, 6.0, 256)).unwrap())
        .collect();
    update(&ctx, &mut s, &casters, true);
    // Free the first light's pair, then ask the second for a size that cannot fit: it gets a
    // pair of its old size back, wherever the allocator finds one first.
    s.remove_light(ids[0]).unwrap();
    let before = s.tiles(ids[1]).unwrap();
    let light = *s.light(ids[1]).unwrap();
    assert!(s
        .update_light(
            ids[1],
            ShadowLight {
                tile_size: 1024,
                ..light
            }
        )
        .is_err());
    let after = s.tiles(ids[1]).unwrap();
    assert_eq!(after.size(), before.size());
    assert_ne!(
        after, before,
        "the allocator put the pair back elsewhere (the case under test)"
    );
    let (atlas, stats) = update(&ctx, &mut s, &casters, true);
    assert_eq!(
        stats.skipped, 1,
        "the moved light is redrawn, the other skipped: {stats:?}"
    );
    // A full render of the same maps draws the same tiles: the cached update redrew the light
    // in its new place. (A fresh atlas would place it elsewhere, and the exact depth then
    // rounds differently in the last bit.)
    let (full_atlas, _) = update(&ctx, &mut s, &casters, false);
    assert_eq!(
        differing(&tiles_of(&s, &atlas, ids[1]), &tiles_of(&s, &full_atlas, ids[1])),
        0,
        "the light's tiles hold its own shadows"
    );
}

#[test]
fn an_instanced_update_remembers_dynamic_casters_for_the_next_cached_one() {
    let ctx = gpu();
    let mut scene = Scene::builtin(0);
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let mut s = shadow_maps(&ctx, &LIGHTS);
    let column = 11;
    let place = |scene: &mut Scene, at: Vec3| {
        scene.objects[column].model = Mat4::from_translation(at);
    };
    let dynamic = |scene: &Scene| {
        let mut c = gpu_scene.casters(scene);
        c[column].dynamic = true;
        c
    };
    // Out of every light's reach, then drawn into reach by an instanced update, then gone.
    place(&mut scene, Vec3::new(0.0, 50.0, 0.0));
    update(&ctx, &mut s, &dynamic(&scene), true);
    place(&mut scene, Vec3::new(-2.0, 0.0, -1.0));
    update_on(&ctx, &mut s, &dynamic(&scene), Redraw::All, UpdatePath::Instanced);
    place(&mut scene, Vec3::new(0.0, 50.0, 0.0));
    let casters = dynamic(&scene);
    let (atlas, stats) = update(&ctx, &mut s, &casters, true);
    assert!(
        stats.hemispheres > 0,
        "the lights the column reached are redrawn: {stats:?}"
    );
    assert_eq!(
        differing(&atlas, &fresh(&ctx, &LIGHTS, &casters)),
        0,
        "its shadow is gone"
    );
}

/// Which pass the GPU-driven update takes.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Driven {
    /// Raster coverage: the instanced vertex stage after the culling pass.
    Raster,
    /// Exact coverage with texel entries for every map: the compute setup, culling each pair.
    ExactSetup,
    /// Exact coverage without the direct test (`direct_texels: 0`): the vertex stage tests
    /// each pair after the culling pass.
    ExactVertex,
}

/// The GPU-driven update of maps of `driven`'s kind against the CPU-culled one (the instanced
/// update for raster, the plain one for exact, whose instanced update it is), texel for
/// texel, and its cached form against its full form.
fn gpu_driven_matches_the_cpu_culled_update(ctx: &GpuContext, driven: Driven) {
    let scene = Scene::builtin(0);
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let casters = gpu_scene.casters(&scene);
    let (coverage, exact) = match driven {
        Driven::Raster => (Coverage::Raster, dpsm::ExactOptions::default()),
        Driven::ExactSetup => (Coverage::Exact, dpsm::ExactOptions::default()),
        Driven::ExactVertex => (
            Coverage::Exact,
            dpsm::ExactOptions {
                direct_texels: 0,
                ..Default::default()
            },
        ),
    };
    let maps = || maps_tuned(ctx, &LIGHTS, coverage, exact);
    let atlas_of = |s: &mut ShadowMaps, path: UpdatePath| update_on(ctx, s, &casters, Redraw::All, path);
    let (want, cpu) = atlas_of(&mut maps(), UpdatePath::Instanced);
    let (got, gpu_stats) = atlas_of(&mut maps(), UpdatePath::GpuDriven);
    println!("{coverage:?} instanced: {cpu:?}\ngpu-driven: {gpu_stats:?}");
    // Raster: the same vertex shader, the same (caster, map) pairs, only the instance order
    // differs, and the depth test keeps the nearest whatever the order. Exact: the same
    // bound and the same texel test, in the setup (each pair culled there) or the vertex
    // stage.
    assert_eq!(differing(&want, &got), 0, "{driven:?}");
    assert!(got.iter().any(|d| *d < 1.0));
    if driven == Driven::ExactSetup {
        // The setup's dispatches and one batch's draw; the GPU decides the pairs, so the
        // CPU counts none.
        assert_eq!((gpu_stats.draws, gpu_stats.triangles), (1, 0), "{gpu_stats:?}");
        assert!(gpu_stats.dispatches >= 2, "{gpu_stats:?}");
    } else {
        // One indirect draw per caster, whatever the lights; the pairs are culled on the
        // GPU. Both passes issue them as one multi-draw per run of casters on the same
        // buffers (the scene's casters share one vertex and one index buffer, and one
        // layout) where the device has indirect first instances.
        let drawable = casters.iter().filter(|c| !c.range.is_empty()).count() as u32;
        let multi = ctx
            .device
            .features()
            .contains(wgpu::Features::INDIRECT_FIRST_INSTANCE);
        assert_eq!(gpu_stats.draws, if multi { 1 } else { drawable }, "{driven:?}");
    }
    assert_eq!(gpu_stats.hemispheres, cpu.hemispheres);
    assert!(
        cpu.culled > 0,
        "the scene culls some pairs on the CPU path: {cpu:?}"
    );
    // The cached GPU-driven update: nothing changed, nothing drawn; one light invalidated,
    // its two tiles redrawn, and the atlas as the full update's.
    let mut cached = maps();
    let (full, _) = atlas_of(&mut cached, UpdatePath::GpuDriven);
    let (_, quiet) = update_on(ctx, &mut cached, &casters, Redraw::Changed, UpdatePath::GpuDriven);
    assert_eq!(
        (quiet.hemispheres, quiet.skipped),
        (0, LIGHTS.len() as u32),
        "{quiet:?}"
    );
    cached.invalidate(cached.light_ids()[1]).unwrap();
    let (again, one) = update_on(ctx, &mut cached, &casters, Redraw::Changed, UpdatePath::GpuDriven);
    assert_eq!(
        (one.hemispheres, one.skipped),
        (2, LIGHTS.len() as u32 - 1),
        "{one:?}"
    );
    assert_eq!(differing(&full, &again), 0);
}

#[test]
fn the_gpu_driven_update_draws_the_instanced_atlas() {
    if !gpu().device.features().contains(ShadowMaps::REQUIRED_FEATURES) {
        println!("skipped: the raster mode needs clip distances, which this adapter lacks");
        return;
    }
    let ctx = gpu();
    gpu_driven_matches_the_cpu_culled_update(&ctx, Driven::Raster);
    // And with a draw per caster, on a device without indirect first instances.
    let first_instance = wgpu::Features::INDIRECT_FIRST_INSTANCE;
    if ctx.device.features().contains(first_instance) {
        let loop_ctx = ctx.without_features(first_instance).unwrap();
        gpu_driven_matches_the_cpu_culled_update(&loop_ctx, Driven::Raster);
    }
}

#[test]
fn the_gpu_driven_exact_update_draws_the_exact_atlas() {
    if shadow_maps(&gpu(), &LIGHTS).coverage() != Coverage::Exact {
        println!("skipped: this adapter has no exact coverage");
        return;
    }
    let ctx = gpu();
    // The compute setup culling each pair, and the vertex stage where the maps have no texel
    // entries (the direct test off).
    gpu_driven_matches_the_cpu_culled_update(&ctx, Driven::ExactSetup);
    gpu_driven_matches_the_cpu_culled_update(&ctx, Driven::ExactVertex);
    // And the vertex stage with a draw per caster: a device of the same adapter without
    // indirect first instances.
    let first_instance = wgpu::Features::INDIRECT_FIRST_INSTANCE;
    if ctx.device.features().contains(first_instance) {
        let loop_ctx = ctx.without_features(first_instance).unwrap();
        gpu_driven_matches_the_cpu_culled_update(&loop_ctx, Driven::ExactVertex);
    }
}

/// Every cell of the update grid (`Redraw` × `UpdatePath`, in both coverage modes): a
/// `Redraw::Changed` update after one light moved redraws that light alone, and the atlas is
/// texel for texel what a fresh `ShadowMaps` draws with `Redraw::All` on the same path.
#[test]
fn every_cell_of_the_update_grid_redraws_what_changed_as_a_fresh_update_would() {
    let ctx = gpu();
    let scene = Scene::builtin(0);
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let casters = gpu_scene.casters(&scene);
    let mut cells = 0;
    for coverage in [Coverage::Exact, Coverage::Raster] {
        if coverage == Coverage::Exact && !dpsm::exact_supported(&ctx.device) {
            continue;
        }
        for path in [UpdatePath::PerMap, UpdatePath::Instanced, UpdatePath::GpuDriven] {
            let mut positions = LIGHTS.to_vec();
            let mut s = maps_of(&ctx, &positions, coverage);
            if !s.supports(path) {
                eprintln!("skipped: {coverage:?} {path:?} is not supported here");
                continue;
            }
            let (first, stats) = update_on(&ctx, &mut s, &casters, Redraw::Changed, path);
            assert_eq!(
                (stats.hemispheres, stats.skipped),
                (8, 0),
                "{coverage:?} {path:?}"
            );
            let id = s.light_ids()[1];
            positions[1] = Vec3::new(2.0, 2.0, -1.0);
            s.update_light(id, ShadowLight::new(positions[1], 6.0, 256))
                .unwrap();
            let (moved, stats) = update_on(&ctx, &mut s, &casters, Redraw::Changed, path);
            assert_eq!(
                (stats.hemispheres, stats.skipped),
                (2, 3),
                "{coverage:?} {path:?}"
            );
            assert!(
                differing(&moved, &first) > 1000,
                "{coverage:?} {path:?}: the moved light's shadows changed"
            );
            let (want, _) = update_on(
                &ctx,
                &mut maps_of(&ctx, &positions, coverage),
                &casters,
                Redraw::All,
                path,
            );
            assert_eq!(differing(&moved, &want), 0, "{coverage:?} {path:?}");
            cells += 1;
        }
    }
    assert!(
        cells >= 3,
        "at least one coverage mode ran every path ({cells} cells)"
    );
}
