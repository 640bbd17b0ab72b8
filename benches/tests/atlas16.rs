//! The 16-bit atlas ([`AtlasDepth::Unorm16`]): the same passes into `Depth16Unorm`, so every
//! texel is the 32-bit atlas's depth rounded to the nearest of 65 535 steps, in both coverage
//! modes; what it costs in misclassification is in `accuracy.rs`.

mod common;

use common::{gpu, sphere_over_plane};
use dpsm::{AtlasDepth, Coverage, FullAtlasPolicy, ShadowConfig, ShadowLight, ShadowMaps};
use dpsm_bench::gpu::read_depths;
use dpsm_bench::scene::GpuScene;
use glam::Vec3;

#[test]
fn a_16_bit_atlas_is_the_32_bit_one_rounded() {
    let ctx = gpu();
    let scene = sphere_over_plane(0.6, Vec3::new(0.3, 1.5, 0.45));
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let casters = gpu_scene.casters(&scene);
    let mut modes = vec![Coverage::Raster];
    if dpsm::exact_supported(&ctx.device) {
        modes.push(Coverage::Exact);
    }
    for coverage in modes {
        let atlases: Vec<Vec<f32>> = [AtlasDepth::Float32, AtlasDepth::Unorm16]
            .into_iter()
            .map(|depth| {
                let mut s = ShadowMaps::new(
                    &ctx.device,
                    &ctx.queue,
                    ShadowConfig {
                        atlas_size: 512,
                        max_lights: 2,
                        full_policy: FullAtlasPolicy::Error,
                        coverage,
                        depth,
                        ..Default::default()
                    },
                )
                .unwrap();
                assert_eq!(s.atlas_format(), depth.format());
                s.add_light(ShadowLight::new(Vec3::new(0.0, 3.0, 0.0), 10.0, 256))
                    .unwrap();
                let mut encoder = ctx.device.create_command_encoder(&Default::default());
                s.update(&mut encoder, &casters, dpsm::UpdateOptions::default())
                    .unwrap();
                ctx.queue.submit([encoder.finish()]);
                read_depths(&ctx.device, &ctx.queue, s.atlas_texture()).unwrap()
            })
            .collect();
        let step = 1.0 / 65535.0;
        let (mut covered, mut off, mut worst) = (0usize, 0usize, 0.0f32);
        for (d32, d16) in atlases[0].iter().zip(&atlases[1]) {
            covered += (*d32 < 1.0) as usize;
            let e = (d32 - d16).abs();
            worst = worst.max(e);
            // Round to nearest is half a step; a step allows for a comparison readback.
            off += (e > step * 1.0001) as usize;
        }
        println!(
            "{coverage:?}: {covered} covered texels, worst {:.3} steps",
            worst / step
        );
        // The 12 m floor 3 m under the light spans 63° from the pole: a disc of q radius
        // tan(31.7°) = 0.62, some 0.3 of a 256² tile (about 20 000 texels).
        assert!(covered > 15_000, "{coverage:?}: {covered} texels covered");
        assert_eq!(
            off, 0,
            "{coverage:?}: {off} texels off by more than a step (worst {worst:e})"
        );
    }
}
