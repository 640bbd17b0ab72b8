//! The viewer's world (`dpsm_viewer::world`) on a headless
//! device: what the panel's edits do to the shadow systems, with no window. Edits reach the
//! atlas (and only the edited light is redrawn), every update path draws the full update's
//! atlas, switching methods keeps the lights, the probe's spheres come and go without leaving
//! objects behind, and a failed load changes nothing.

mod common;

use dpsm_bench::gpu::read_depths;
use dpsm_bench::scene::Scene;
use dpsm_viewer::world::{Method, Update, ViewerLight, World};
use glam::Vec3;

fn world(method: Method) -> (dpsm_bench::gpu::GpuContext, World) {
    let ctx = common::gpu();
    let w = World::new(
        &ctx.device,
        &ctx.queue,
        Scene::builtin(2),
        method,
        1024,
        256,
        Default::default(),
    )
    .unwrap();
    (ctx, w)
}

/// One frame's shadow update of `w`, submitted.
fn update(ctx: &dpsm_bench::gpu::GpuContext, w: &mut World) -> dpsm::ShadowStats {
    w.sync().unwrap();
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    let stats = w.update_shadows(&mut encoder, None).unwrap();
    ctx.queue.submit([encoder.finish()]);
    stats
}

#[test]
fn edits_reach_the_shadow_systems_of_every_method() {
    let (ctx, mut w) = world(Method::Exact);
    let exact = w.shadows.coverage() == dpsm::Coverage::Exact;
    assert_eq!(w.method, if exact { Method::Exact } else { Method::Raster });
    let first = update(&ctx, &mut w);
    assert_eq!(first.hemispheres, 4, "two lights, two maps each: {first:?}");
    // The cached update (the default) keeps still lights and redraws a moved one.
    let still = update(&ctx, &mut w);
    assert_eq!((still.hemispheres, still.skipped), (0, 2), "{still:?}");
    w.lights[1].position += Vec3::new(0.3, 0.0, 0.0);
    let moved = update(&ctx, &mut w);
    assert_eq!((moved.hemispheres, moved.skipped), (2, 1), "{moved:?}");
    let id = w.lights[1].paraboloid_id().unwrap();
    assert_eq!(w.shadows.light(id).unwrap().frame.position, w.lights[1].position);
    // The scene's lights follow, shadowed by the paraboloid slots.
    assert_eq!(w.scene.lights[1].position, w.lights[1].position);
    assert_eq!(w.scene.lights[1].shadow, Some(id));

    // Every update path draws the same atlas as a full one.
    w.update = Update::Full;
    update(&ctx, &mut w);
    let full = read_depths(&ctx.device, &ctx.queue, w.shadows.atlas_texture()).unwrap();
    for path in [Update::GpuDriven, Update::GpuDrivenCached, Update::Cached] {
        w.update = path;
        w.shadows.invalidate_all();
        update(&ctx, &mut w);
        let got = read_depths(&ctx.device, &ctx.queue, w.shadows.atlas_texture()).unwrap();
        let differ = full.iter().zip(&got).filter(|(a, b)| a != b).count();
        // Raster's instanced pass may round a few edge texels the other way (see
        // benches/tests/cached_shadows.rs); exact is texel for texel.
        let allowed = if exact { 0 } else { 64 };
        assert!(differ <= allowed, "{path:?}: {differ} texels differ");
    }

    // Switching methods keeps the lights and registers them with the new system.
    w.set_method(Method::Cube).unwrap();
    update(&ctx, &mut w);
    for (l, s) in w.lights.iter().zip(&w.scene.lights) {
        let id = l.cube_id().expect("registered with the cube");
        assert_eq!(s.shadow, Some(id));
        assert_eq!(
            w.cube.as_ref().unwrap().light(id).unwrap().frame.position,
            l.position
        );
    }
    w.set_method(Method::Raster).unwrap();
    assert_eq!(w.shadows.coverage(), dpsm::Coverage::Raster);
    let again = update(&ctx, &mut w);
    assert_eq!(
        again.hemispheres, 4,
        "the rebuilt atlas draws every light: {again:?}"
    );

    // Adding and removing lights.
    w.lights
        .push(ViewerLight::new(Vec3::new(0.0, 2.0, 0.0), 8.0, 128));
    update(&ctx, &mut w);
    assert_eq!(w.shadows.light_ids().len(), 3);
    let gone = w.lights[0].paraboloid_id().unwrap();
    w.remove_light(0);
    update(&ctx, &mut w);
    assert_eq!(w.shadows.light_ids().len(), 2);
    assert!(
        w.shadows.light(gone).is_none(),
        "a removed light leaves the atlas"
    );
    assert!(w.occupancy() > 0.0 && w.occupancy() <= 1.0);
}

#[test]
fn the_probe_comes_and_goes_and_a_failed_load_changes_nothing() {
    let (ctx, mut w) = world(Method::Exact);
    let objects = w.scene.objects.len();
    let meshes = w.scene.meshes.len();
    w.set_probe(true).unwrap();
    // The mirror and the row of five spheres.
    assert_eq!(w.scene.objects.len(), objects + 6);
    update(&ctx, &mut w);
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    let shading = dpsm_bench::lighting::Shading::default();
    assert!(w
        .update_probe(&mut encoder, wgpu::Color::BLACK, &shading)
        .unwrap());
    ctx.queue.submit([encoder.finish()]);
    // On demand: nothing pending, nothing drawn.
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    assert!(!w
        .update_probe(&mut encoder, wgpu::Color::BLACK, &shading)
        .unwrap());
    // Moving it moves its spheres and asks for an update.
    let at = w.probe.as_ref().unwrap().position + Vec3::new(0.2, 0.0, 0.0);
    let mirror_before = w.scene.objects[objects].model;
    w.move_probe(at).unwrap();
    let p = w.probe.as_ref().unwrap();
    assert!(p.pending && p.position == at);
    let moved = w.scene.objects[objects].model.w_axis - mirror_before.w_axis;
    assert!(
        (moved.truncate() - Vec3::new(0.2, 0.0, 0.0)).length() < 1e-5,
        "{moved}"
    );
    assert!(
        w.move_probe(Vec3::NAN).is_err(),
        "a non-finite position is refused"
    );
    w.set_probe(false).unwrap();
    assert_eq!((w.scene.objects.len(), w.scene.meshes.len()), (objects, meshes));

    // A file that is not there: an error naming it, and the world as it was.
    let lights = w.lights.len();
    let name = w.scene.name.clone();
    let err = w.load("/nonexistent/x.gltf", 256).unwrap_err();
    assert!(err.contains("/nonexistent/x.gltf"), "{err}");
    assert_eq!((w.lights.len(), w.scene.name.clone()), (lights, name));
    assert!(w.load("builtin:nope", 256).unwrap_err().contains("seamwall"));
    // A built-in scene by name replaces the scene and its lights.
    w.load("builtin:pillars", 256).unwrap();
    assert_eq!(w.scene.name, Scene::builtin_named("pillars", 3).unwrap().name);
    let stats = update(&ctx, &mut w);
    assert_eq!(stats.hemispheres, 2 * w.lights.len() as u32);
}
