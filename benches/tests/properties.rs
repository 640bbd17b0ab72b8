//! Property tests: the public API driven with arbitrary input (NaN, infinities, huge and tiny
//! values, any tile size and tap count, any handle) never panics; a call that fails leaves the
//! lights and their tiles as they were; and whatever was accepted renders, in both coverage
//! modes, into tiles of finite depths in [0, 1].

mod common;

use common::{gpu, mesh_buffers, mesh_caster};
use dpsm::{Coverage, LightFrame, LightId, ShadowConfig, ShadowLight, ShadowMaps, ShadowSettings};
use dpsm_bench::gpu::read_depths;
use dpsm_bench::scene::Mesh;
use glam::{Quat, Vec3};
use proptest::prelude::*;

/// `sane` most of the time, else any f32 with the awkward values well represented, so that
/// most lights are accepted (and rendered) and every field is sometimes hostile.
fn field(sane: std::ops::Range<f32>) -> impl Strategy<Value = f32> {
    prop_oneof![12 => sane, 1 => wild()]
}

/// Any f32, with the awkward values well represented.
fn wild() -> impl Strategy<Value = f32> {
    prop_oneof![
        3 => -10.0f32..10.0,
        1 => any::<f32>(),
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(0.0f32),
        1 => Just(-0.0f32),
        1 => Just(f32::MAX),
        1 => Just(f32::MIN_POSITIVE),
        1 => Just(1e-30f32),
        1 => Just(1e30f32),
    ]
}

fn light() -> impl Strategy<Value = ShadowLight> {
    (
        [field(-3.0..3.0), field(-1.0..4.0), field(-3.0..3.0)],
        field(0.1..30.0),
        prop_oneof![4 => Just(16u32), 4 => Just(64), 4 => Just(256), 1 => Just(1024), 1 => any::<u32>(), 1 => 0u32..2048],
        [field(-1.0..1.0), field(-1.0..1.0), field(-1.0..1.0), field(-1.0..1.0)],
        (field(0.0..4.0), field(0.0..4.0), field(0.0..3.0), prop_oneof![8 => 1u32..65, 1 => any::<u32>()], prop_oneof![2 => Just(0.0f32), 1 => field(0.0..0.5)], any::<bool>()),
        // Point lights and spots of any angle, valid or not.
        prop_oneof![3 => Just(None), 2 => field(0.0..3.2).prop_map(Some)],
    )
        .prop_map(|(p, range, tile_size, q, (depth_bias, normal_bias, pcf_radius, pcf_taps, light_radius, texel_ray), spot)| ShadowLight {
            frame: LightFrame {
                position: Vec3::from(p),
                orientation: Quat::from_xyzw(q[0], q[1], q[2], q[3]),
            },
            range,
            tile_size,
            settings: ShadowSettings {
                test: if texel_ray {
                    dpsm::ShadowTest::TexelRay
                } else {
                    dpsm::ShadowTest::Biased {
                        depth_bias,
                        normal_bias,
                    }
                },
                pcf_radius,
                pcf_taps,
                light_radius,
            },
            kind: spot.map_or(dpsm::LightKind::Point, |outer_angle| dpsm::LightKind::Spot { outer_angle }),
        })
}

#[derive(Clone, Debug)]
enum Call {
    Add(ShadowLight),
    Update(usize, ShadowLight),
    Remove(usize),
    Invalidate(usize),
    /// A handle that names no light here (slot index and generation drawn at random).
    Forged(u32, ShadowLight),
}

fn call() -> impl Strategy<Value = Call> {
    prop_oneof![
        3 => light().prop_map(Call::Add),
        3 => (any::<usize>(), light()).prop_map(|(i, l)| Call::Update(i, l)),
        1 => any::<usize>().prop_map(Call::Remove),
        1 => any::<usize>().prop_map(Call::Invalidate),
        1 => (any::<u32>(), light()).prop_map(|(i, l)| Call::Forged(i, l)),
    ]
}

fn snapshot(s: &ShadowMaps) -> Vec<(LightId, ShadowLight, dpsm::LightTiles)> {
    s.light_ids()
        .into_iter()
        .map(|id| (id, *s.light(id).unwrap(), s.tiles(id).unwrap()))
        .collect()
}

/// Lights the cases rendered (to show that accepted input is exercised, not only errors).
static RENDERED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_calls_never_panic_and_failures_change_nothing(
        calls in prop::collection::vec(call(), 1..24),
        raster in any::<bool>(),
        guard in prop_oneof![Just(0.0f32), 0.0f32..0.2],
    ) {
        let ctx = gpu();
        let coverage = if raster { Coverage::Raster } else { Coverage::Auto };
        let config = ShadowConfig { atlas_size: 1024, max_lights: 4, coverage, guard, ..Default::default() };
        let mut s = ShadowMaps::new(&ctx.device, &ctx.queue, config).unwrap();
        let mut live: Vec<LightId> = Vec::new();
        for c in &calls {
            let before = snapshot(&s);
            let pick = |i: usize| (!live.is_empty()).then(|| live[i % live.len()]);
            let result = match c {
                Call::Add(l) => s.add_light(*l).map(|id| live.push(id)),
                Call::Update(i, l) => match pick(*i) {
                    Some(id) => s.update_light(id, *l),
                    None => Ok(()),
                },
                Call::Remove(i) => match pick(*i) {
                    Some(id) => s.remove_light(id).map(|()| live.retain(|&x| x != id)),
                    None => Ok(()),
                },
                Call::Invalidate(i) => match pick(*i) {
                    Some(id) => s.invalidate(id),
                    None => Ok(()),
                },
                Call::Forged(i, l) => {
                    // A handle from another system with more slots names nothing here.
                    let mut other = ShadowMaps::new(&ctx.device, &ctx.queue, ShadowConfig {
                        max_lights: 8, ..config
                    }).unwrap();
                    let ok = ShadowLight::new(Vec3::ZERO, 1.0, 16);
                    let mut id = other.add_light(ok).unwrap();
                    for _ in 0..(*i % 8) {
                        id = other.add_light(ok).unwrap();
                    }
                    if id.index() >= 4 {
                        prop_assert!(s.update_light(id, *l).is_err());
                        prop_assert!(s.remove_light(id).is_err());
                    }
                    Ok(())
                }
            };
            if let Err(e) = &result {
                // Typed, with a message, and nothing changed.
                prop_assert!(!e.to_string().is_empty());
                prop_assert_eq!(snapshot(&s), before, "{:?} failed with {} and changed the state", c, e);
            }
        }
        // Whatever was accepted renders into finite depths in [0, 1].
        let mesh = Mesh::cuboid(Vec3::splat(1.0), 0.5);
        let (vb, ib) = mesh_buffers(&ctx.device, &mesh);
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        s.update(&mut encoder, &[mesh_caster(&vb, &ib, &mesh)], dpsm::UpdateOptions::default()).unwrap();
        ctx.queue.submit([encoder.finish()]);
        let atlas = read_depths(&ctx.device, &ctx.queue, s.atlas_texture()).unwrap();
        RENDERED.fetch_add(s.light_ids().len(), std::sync::atomic::Ordering::Relaxed);
        let size = s.atlas_texture().width();
        println!("case: {} calls, {} lights rendered ({} so far)", calls.len(), s.light_ids().len(),
            RENDERED.load(std::sync::atomic::Ordering::Relaxed));
        for id in s.light_ids() {
            let t = s.tiles(id).unwrap();
            for r in t.rects() {
                for y in r.y..r.y + r.size {
                    for x in r.x..r.x + r.size {
                        let d = atlas[(y * size + x) as usize];
                        prop_assert!(d.is_finite() && (0.0..=1.0).contains(&d),
                            "light {:?} ({:?}): depth {}", id, s.light(id), d);
                    }
                }
            }
        }
    }
}
