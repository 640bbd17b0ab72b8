//! Coverage tiers on a real `ShadowMaps`: lights near the camera get large tiles, far and
//! unseen ones small, the budget holds, and a cached update redraws exactly the resized lights.

mod common;

use common::{gpu, mesh_buffers, mesh_caster};
use dpsm::tiers::{CoverageTiers, TierPolicy, View};
use dpsm::{FullAtlasPolicy, ShadowConfig, ShadowLight, ShadowMaps};
use dpsm_bench::scene::Mesh;
use glam::{Mat4, Vec3};

fn view(eye: Vec3, target: Vec3) -> View {
    View {
        view_proj: Mat4::perspective_rh(1.0, 16.0 / 9.0, 0.1, 200.0) * Mat4::look_at_rh(eye, target, Vec3::Y),
        eye,
        fov_y: 1.0,
        height: 720.0,
    }
}

#[test]
fn tiles_follow_the_camera_within_the_budget() {
    let ctx = gpu();
    let mut s = ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        ShadowConfig {
            atlas_size: 4096,
            max_lights: 16,
            full_policy: FullAtlasPolicy::Error,
            ..Default::default()
        },
    )
    .unwrap();
    // Sixteen lights in a row down the -z axis, 3 m apart, each of range 2 m.
    let ids: Vec<_> = (0..16)
        .map(|i| {
            s.add_light(ShadowLight::new(
                Vec3::new(0.0, 1.0, -3.0 * i as f32 - 3.0),
                2.0,
                64,
            ))
            .unwrap()
        })
        .collect();
    let policy = TierPolicy {
        tiers: vec![1024, 512, 256, 128, 64],
        budget: 4 << 20,
        ..Default::default()
    };
    let budget = policy.budget;
    let mut tiers = CoverageTiers::new(policy).unwrap();
    let mesh = Mesh::cuboid(Vec3::splat(0.5), 0.5);
    let (vb, ib) = mesh_buffers(&ctx.device, &mesh);
    let casters = [mesh_caster(&vb, &ib, &mesh)];
    let update = |s: &mut ShadowMaps| {
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        let stats = s
            .update(
                &mut encoder,
                &casters,
                dpsm::UpdateOptions {
                    redraw: dpsm::Redraw::Changed,
                    ..Default::default()
                },
            )
            .unwrap();
        ctx.queue.submit([encoder.finish()]);
        stats
    };
    update(&mut s);

    // Looking down the row from its start: sizes fall with distance.
    let v = view(Vec3::new(0.0, 1.5, 0.0), Vec3::new(0.0, 1.0, -20.0));
    let report = tiers.update(&mut s, &v).unwrap();
    let sizes: Vec<u32> = ids.iter().map(|id| s.tiles(*id).unwrap().size()).collect();
    println!(
        "looking down the row: {sizes:?} ({} texels, {} resized)",
        report.texels,
        report.resized.len()
    );
    assert!(report.texels <= budget);
    assert!(
        sizes.windows(2).all(|w| w[0] >= w[1]),
        "sizes fall with distance: {sizes:?}"
    );
    assert!(sizes[0] >= 512 && *sizes.last().unwrap() <= 128, "{sizes:?}");
    // The cached update redraws exactly the resized lights.
    let stats = update(&mut s);
    assert_eq!(
        stats.hemispheres as usize,
        2 * report.resized.len(),
        "{stats:?} after {report:?}"
    );

    // The same frame again: nothing moves.
    let again = tiers.update(&mut s, &v).unwrap();
    assert!(again.resized.is_empty(), "{again:?}");

    // Turned away from the row: nothing is seen, and without pressure nothing shrinks.
    let away = view(Vec3::new(0.0, 1.5, 0.0), Vec3::new(0.0, 1.0, 20.0));
    let report = tiers.update(&mut s, &away).unwrap();
    assert_eq!(report.in_view, 0);
    assert!(report.resized.is_empty(), "{report:?}");
    assert_eq!(
        ids.iter()
            .map(|id| s.tiles(*id).unwrap().size())
            .collect::<Vec<_>>(),
        sizes
    );
}

#[test]
fn tiers_never_exceed_the_atlas() {
    let ctx = gpu();
    // A 1024 atlas holds two pairs of 512 tiles at most; eight lights close to the camera all
    // ask for the top tier with an unlimited budget.
    let mut s = ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        ShadowConfig {
            atlas_size: 1024,
            max_lights: 8,
            full_policy: FullAtlasPolicy::Error,
            ..Default::default()
        },
    )
    .unwrap();
    let ids: Vec<_> = (0..8)
        .map(|i| {
            s.add_light(ShadowLight::new(Vec3::new(i as f32 - 3.5, 1.0, -4.0), 3.0, 64))
                .unwrap()
        })
        .collect();
    let mut tiers = CoverageTiers::new(TierPolicy {
        tiers: vec![512, 256, 128, 64],
        budget: u64::MAX,
        ..Default::default()
    })
    .unwrap();
    let v = view(Vec3::new(0.0, 1.0, 2.0), Vec3::new(0.0, 1.0, -4.0));
    let report = tiers.update(&mut s, &v).unwrap();
    println!("{report:?}");
    assert!(
        !report.refused.is_empty(),
        "the atlas cannot hold what was asked: {report:?}"
    );
    // Every light still has tiles, all inside the atlas and none overlapping.
    let rects: Vec<_> = ids
        .iter()
        .flat_map(|id| {
            let t = s.tiles(*id).expect("every light keeps tiles");
            t.rects().collect::<Vec<_>>()
        })
        .collect();
    let texels: u64 = rects.iter().map(|r| (r.size as u64).pow(2)).sum();
    assert!(texels <= 1024 * 1024);
    assert_eq!(texels, report.texels);
    for (i, a) in rects.iter().enumerate() {
        assert!(a.x + a.size <= 1024 && a.y + a.size <= 1024);
        for b in &rects[i + 1..] {
            let apart =
                a.x + a.size <= b.x || b.x + b.size <= a.x || a.y + a.size <= b.y || b.y + b.size <= a.y;
            assert!(apart, "{a:?} overlaps {b:?}");
        }
    }
}
