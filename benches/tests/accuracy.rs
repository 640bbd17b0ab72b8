//! The accuracy harness: its reference checked against geometry, per-scene bounds on both
//! methods, and the dump formats.

mod common;

use common::gpu;
use dpsm_bench::accuracy::Harness;
use dpsm_bench::raytrace::Truth;
use dpsm_bench::scene::Scene;
use glam::Vec3;

#[test]
fn ray_traced_truth_matches_the_analytic_sphere_shadow() {
    // The sphere scene: radius 0.6 at (0.3, 1.5, 0.45), light at (0, 3, 0), floor y = 0. A
    // floor point is shadowed when its direction from the light is within asin(R / |C − L|)
    // of the direction to the centre.
    let scene = Scene::builtin_named("sphere", 1).unwrap();
    let tracer = scene.ray_tracer();
    let (light, centre, radius) = (Vec3::new(0.0, 3.0, 0.0), Vec3::new(0.3, 1.5, 0.45), 0.6f32);
    assert_eq!(scene.lights[0].position, light);
    let axis = (centre - light).normalize();
    let half = (radius / centre.distance(light)).asin();
    let mut points = Vec::new();
    for j in 0..200 {
        for i in 0..200 {
            let p = Vec3::new(-2.0 + 5.0 * i as f32 / 199.0, 0.0, -2.0 + 5.5 * j as f32 / 199.0);
            points.push((p, Vec3::Y));
        }
    }
    let truth = tracer.visibility(&points, light, 10.0);
    let (mut shadowed, mut worst) = (0, 0.0f32);
    for ((p, _), t) in points.iter().zip(&truth) {
        let dir = (*p - light).normalize();
        let off = dir.cross(axis).length().atan2(dir.dot(axis));
        let analytic = off < half;
        assert_ne!(*t, Truth::Untested);
        shadowed += (*t == Truth::Shadowed) as usize;
        if analytic != (*t == Truth::Shadowed) {
            worst = worst.max((off - half).abs());
        }
    }
    // The UV sphere (96 × 48) is inscribed in the true one: its silhouette is smaller by at most
    // R (1 − cos(π/96)) / |C − L| ≈ 2e-4 rad.
    assert!(shadowed > 5_000, "{shadowed}");
    assert!(worst < 5e-4, "truth off the analytic boundary by {worst} rad");
    // Points behind the surface or out of range are not tested.
    let t = tracer.visibility(
        &[(Vec3::ZERO, Vec3::NEG_Y), (Vec3::new(20.0, 0.0, 0.0), Vec3::Y)],
        light,
        10.0,
    );
    assert_eq!(t, vec![Truth::Untested, Truth::Untested]);
}

/// Misclassification of both methods on every built-in scene at 640 × 360, tile 512, stays
/// under bounds set from what was measured on lavapipe (measured figure beside each, in %;
/// the paraboloid's for the coverage mode the adapter runs).
/// These are regression guards, not derived numbers: the derived checks are the analytic
/// tests, the face probe and the unit checks of the metrics below.
///
/// The engine cube (hardware perspective depth) reads the same texels with the same bias as the
/// radial cube, so the two may differ only where the depth encodings round differently at the
/// comparison: within 0.02 points plus 5 % of the radial cube's figure. The same holds for the
/// paraboloid with a 16-bit atlas against the 32-bit one (its steps of range / 65 535 are far
/// below the default bias of a texel footprint).
#[test]
fn builtin_scenes_stay_under_measured_misclassification() {
    // (scene, paraboloid exact, paraboloid raster, cube at equal memory, cube at equal
    // density): bounds in %.
    let bounds = [
        ("room", 0.8, 0.9, 1.0, 1.3),           // measured 0.583, 0.586, 0.691, 0.892
        ("sphere", 0.25, 0.25, 0.2, 0.2),       // measured 0.159, 0.159, 0.112, 0.137
        ("lowpoly", 0.35, 0.9, 0.35, 0.4),      // measured 0.218, 0.572, 0.204, 0.240
        ("pillars", 0.6, 0.65, 0.75, 1.1),      // measured 0.422, 0.420, 0.502, 0.775
        ("dense", 4.5, 5.0, 3.9, 4.5),          // measured 3.461, 3.504, 2.621, 3.107
        ("seamwall", 0.35, 60.0, 0.5, 0.5),     // measured 0.219, 51.7, 0.363, 0.363
        ("pole", 0.3, 0.3, 0.25, 0.5),          // measured 0.184, 0.184, 0.158, 0.353
        ("seampenumbra", 0.65, 0.65, 0.9, 1.0), // measured 0.449, 0.452, 0.683, 0.761
    ];
    let ctx = gpu();
    let mut harness = Harness::new(&ctx.device);
    harness.engine_cube = true;
    harness.atlas16 = true;
    let exact = dpsm::exact_supported(&ctx.device);
    for (name, exact_max, raster_max, mem_max, den_max) in bounds {
        let dp_max = if exact { exact_max } else { raster_max };
        let scene = Scene::builtin_named(name, 1).unwrap();
        let (g, m) = harness
            .measure(&ctx.device, &ctx.queue, &scene, 640, 360, 512, &[true, false])
            .unwrap();
        assert_eq!(m.len(), 2);
        let covered = g.position.iter().filter(|p| p[3] > 0.5).count();
        assert!(
            covered > 640 * 360 / 4,
            "{name}: the camera sees little ({covered} px)"
        );
        for (meas, cube_max) in m.iter().zip([mem_max, den_max]) {
            let r = &meas.lights[0];
            assert!(
                r.paraboloid.counts.tested > 10_000,
                "{name}: {:?}",
                r.paraboloid.counts
            );
            let (dp, cube) = (r.paraboloid.counts.misclassified(), r.cube.counts.misclassified());
            println!("{name} {}: dp {dp:.3} %, cube {cube:.3} %", r.cube.label);
            assert!(
                dp < dp_max,
                "{name}: paraboloid misclassifies {dp:.3} % (bound {dp_max})"
            );
            assert!(
                cube < cube_max,
                "{name}: {} misclassifies {cube:.3} % (bound {cube_max})",
                r.cube.label
            );
            let p16 = r
                .paraboloid16
                .as_ref()
                .expect("the harness measures the 16-bit atlas");
            let dp16 = p16.counts.misclassified();
            println!("{name} {}: {dp16:.3} %", p16.label);
            assert!(
                (dp16 - dp).abs() <= 0.02 + 0.05 * dp,
                "{name}: {} misclassifies {dp16:.3} % against the 32-bit atlas's {dp:.3} %",
                p16.label
            );
            let engine = r
                .engine_cube
                .as_ref()
                .expect("the harness measures the engine cube");
            let hw = engine.counts.misclassified();
            println!("{name} {}: {hw:.3} %", engine.label);
            assert!(
                (hw - cube).abs() <= 0.02 + 0.05 * cube,
                "{name}: {} misclassifies {hw:.3} % against the radial cube's {cube:.3} %",
                engine.label
            );
        }
    }
}

/// Exact coverage makes each paraboloid texel the first hit of its own centre ray: on every
/// built-in scene the atlas agrees with the CPU ray cast per texel (missing and spurious texels
/// under 0.1 %, depth error p99 under half a footprint), where the raster mode leaves the
/// seam wall's lens and the low-poly room's chords unwritten (the control).
#[test]
fn exact_atlas_is_the_ray_cast_on_every_builtin_scene() {
    let ctx = gpu();
    let mut harness = Harness::new(&ctx.device);
    if !dpsm::exact_supported(&ctx.device) {
        println!("skipped: this adapter has no storage buffers in vertex shaders (exact coverage)");
        return;
    }
    for name in Scene::BUILTIN_NAMES {
        let scene = Scene::builtin_named(name, 1).unwrap();
        for coverage in [dpsm::Coverage::Exact, dpsm::Coverage::Raster] {
            harness.coverage = coverage;
            let (_, m) = harness
                .measure(&ctx.device, &ctx.queue, &scene, 320, 180, 256, &[true])
                .unwrap();
            let d = m[0].lights[0].paraboloid.depth;
            println!(
                "{name} {coverage:?}: {} texels, missing {:.3} %, spurious {:.3} %, p99 {:.3}",
                d.texels,
                d.missing_pct(),
                d.spurious_pct(),
                d.p99
            );
            assert!(d.texels > 10_000, "{name}: {d:?}");
            if coverage == dpsm::Coverage::Exact {
                assert!(d.missing_pct() + d.spurious_pct() < 0.1, "{name}: {d:?}");
                assert!(d.p99 <= 0.5, "{name}: {d:?}");
            } else if name == "seamwall" || name == "lowpoly" {
                assert!(
                    d.missing_pct() > 1.0,
                    "{name}: the raster control lost its lens: {d:?}"
                );
            }
        }
    }
}

#[test]
fn paraboloid_depth_is_exact_on_smooth_scenes() {
    // The pass writes the ray–plane distance along each texel's centre: away from silhouettes
    // the stored depth equals the ray cast's to float precision.
    let ctx = gpu();
    let mut harness = Harness::new(&ctx.device);
    let scene = Scene::builtin_named("sphere", 1).unwrap();
    let (_, m) = harness
        .measure(&ctx.device, &ctx.queue, &scene, 160, 90, 256, &[true])
        .unwrap();
    let d = m[0].lights[0].paraboloid.depth;
    // The floor is ±6 m square 3 m below the light (inside its 10 m range): its directions
    // fill the front disk out to |q| = tan(atan(6 / 3) / 2) ≈ 0.62 at its edges' midpoints and
    // tan(atan(6√2 / 3) / 2) ≈ 0.71 at its corners: about 21 000 of the 256² texels (one texel
    // is (2/256)² in q), less the sphere's silhouette.
    assert!(d.texels > 15_000, "{d:?}");
    assert!(d.p99 < 0.05, "{d:?}");
    assert!(d.missing + d.spurious < d.texels / 100, "{d:?}");
}

#[test]
fn dump_files_have_the_documented_formats() {
    let dir = std::env::temp_dir().join(format!("dpsm-accuracy-dump-{}", std::process::id()));
    let out = std::process::Command::new(common::example_binary("accuracy"))
        .args([
            "--scene",
            "builtin:sphere",
            "--match",
            "memory",
            "--size",
            "160x90",
            "--tile",
            "256",
        ])
        .arg("--dump")
        .arg(&dir)
        .arg("--out-dir")
        .arg(dir.join("heat"))
        .env(
            "XDG_RUNTIME_DIR",
            std::env::var("XDG_RUNTIME_DIR").unwrap_or_else(|_| "/tmp".into()),
        )
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("| builtin:sphere | 0 | dual paraboloid M=256 ("),
        "{stdout}"
    );
    let d = dir.join("sphere_memory");

    let pos = image::open(d.join("position.exr")).unwrap().to_rgba32f();
    let nrm = image::open(d.join("normal.exr")).unwrap().to_rgba32f();
    assert_eq!(pos.dimensions(), (160, 90));
    let mut floor = 0;
    for (p, n) in pos.pixels().zip(nrm.pixels()) {
        assert!(p[3] == 0.0 || p[3] == 1.0, "alpha {}", p[3]);
        assert_eq!(p[3], n[3]);
        if p[3] == 1.0 {
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((len - 1.0).abs() < 1e-3, "normal length {len}");
            if p[1].abs() < 1e-4 {
                floor += 1;
                assert!(n[1] > 0.999, "floor normal {n:?}");
            }
        }
    }
    assert!(floor > 5000, "{floor} floor pixels");

    let lights = std::fs::read_to_string(d.join("lights.json")).unwrap();
    let compact: String = lights.chars().filter(|c| !c.is_whitespace()).collect();
    assert!(compact.starts_with("[{") && compact.ends_with("}]"), "{lights}");
    assert!(
        compact.contains(r#""position":[0,3,0]"#) && compact.contains(r#""range":10"#),
        "{lights}"
    );
    assert!(
        compact.contains(r#""orientation":[0.7071068,0,0,0.7071068]"#),
        "{lights}"
    );

    let mut kinds = std::collections::BTreeSet::new();
    for m in ["dp", "cube", "truth"] {
        let v = image::open(d.join(format!("visibility_{m}_0.png"))).unwrap();
        assert_eq!(v.color(), image::ColorType::L8, "{m}");
        let v = v.to_luma8();
        assert_eq!(v.dimensions(), (160, 90));
        for p in v.pixels() {
            assert!([0, 128, 255].contains(&p[0]), "{m}: value {}", p[0]);
            kinds.insert(p[0]);
        }
    }
    assert_eq!(kinds.len(), 3, "lit, shadowed and untested pixels all appear");

    let summary = std::fs::read_to_string(d.join("summary.json")).unwrap();
    for key in [
        "\"misclassified_pct\"",
        "\"false_shadow_pct\"",
        "\"seam_band_pct\"",
        "\"depth_error_p99\"",
        "\"texels\"",
    ] {
        // The paraboloid, the radial cube, the engine cube, the engine default (the engine
        // cube through Bevy's lookup) and the 16-bit paraboloid.
        assert_eq!(summary.matches(key).count(), 5, "{key} in {summary}");
    }
    assert!(
        summary.contains("engine cube N=")
            && summary.contains("engine default N=")
            && summary.contains("16-bit"),
        "{summary}"
    );
    assert!(dir.join("heat/sphere_light0_dp_memory.png").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_cube_face_and_both_hemispheres_shadow_the_right_direction() {
    // One small box off-centre on each of the six face axes around a light; a receiver right
    // behind each box (along the same direction, farther out) is shadowed, receivers in three
    // other directions on the same face are lit. A mirrored or swapped face fails this.
    use dpsm::low_level::cube::FACE_AXES;
    use dpsm::{CubeConfig, CubePasses, CubeShadowMaps};
    use dpsm::{ShadowConfig, ShadowLight, ShadowMaps};
    use dpsm_bench::accuracy::{hard_visibility, GBuffer};
    use dpsm_bench::scene::{GpuScene, Mesh, Object};
    use glam::Mat4;
    let ctx = gpu();
    let light = Vec3::new(0.1, 0.2, -0.3);
    let mut scene = Scene::builtin_named("sphere", 1).unwrap();
    scene.meshes = vec![Mesh::cuboid(Vec3::splat(0.3), 1.0)];
    scene.objects.clear();
    let mut receivers = Vec::new();
    for a in FACE_AXES {
        let u = if a.x.abs() > 0.5 { Vec3::Y } else { Vec3::X };
        let v = a.cross(u);
        let c = a * 2.0 + u * 0.7 + v * 0.4;
        scene.objects.push(Object {
            mesh: 0,
            model: Mat4::from_translation(light + c),
            albedo: Vec3::ONE,
            shininess: 1.0,
            metallic: 0.0,
            roughness: 0.5,
            texture: None,
            faces: dpsm::Faces::Both,
            mask: None,
        });
        for (off, lit) in [
            (c, 0.0f32),
            (a * 2.0 - u * 0.7 + v * 0.4, 1.0),
            (a * 2.0 + u * 0.7 - v * 0.4, 1.0),
            (a * 2.0 + v * 0.7 + u * 0.4, 1.0),
        ] {
            receivers.push((light + off * 2.5, -off.normalize(), lit));
        }
    }
    let gpu_scene = GpuScene::upload(&ctx.device, None, &scene).unwrap();
    let casters = gpu_scene.casters(&scene);
    let l = ShadowLight::new(light, 20.0, 256);
    let mut shadows = ShadowMaps::new(
        &ctx.device,
        &ctx.queue,
        ShadowConfig {
            atlas_size: 512,
            max_lights: 1,
            ..Default::default()
        },
    )
    .unwrap();
    shadows.add_light(l).unwrap();
    let mut cubes = CubeShadowMaps::new(&ctx.device, &ctx.queue, CubeConfig::new(128, 1)).unwrap();
    cubes.add_light(l).unwrap();
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    shadows
        .update(&mut enc, &casters, dpsm::UpdateOptions::default())
        .unwrap();
    cubes
        .update(
            &mut enc,
            &casters,
            dpsm::CubeUpdateOptions {
                passes: CubePasses::SixPasses,
                ..Default::default()
            },
        )
        .unwrap();
    ctx.queue.submit([enc.finish()]);
    let g = GBuffer {
        width: receivers.len() as u32,
        height: 1,
        position: receivers.iter().map(|(p, _, _)| [p.x, p.y, p.z, 1.0]).collect(),
        normal: receivers.iter().map(|(_, n, _)| [n.x, n.y, n.z, 1.0]).collect(),
    };
    let (dp, cube) = hard_visibility(&ctx.device, &ctx.queue, &g, 1, &shadows, &cubes).unwrap();
    for (i, (_, _, lit)) in receivers.iter().enumerate() {
        assert_eq!(cube[i], *lit, "cube face {} receiver {}", i / 4, i % 4);
        assert_eq!(dp[i], *lit, "paraboloid, face axis {} receiver {}", i / 4, i % 4);
    }
}

#[test]
fn cube_texel_directions_follow_the_cube_map_table() {
    // Vulkan's face selection: the major axis picks the face, then (sc, tc) per the spec table,
    // u = (sc/|ma| + 1)/2, v = (tc/|ma| + 1)/2. Map texel centres to directions and back.
    use dpsm::low_level::cube::cube_texel_direction;
    let select = |d: Vec3| -> (usize, f32, f32) {
        let a = d.abs();
        let (face, sc, tc, ma) = if a.x >= a.y && a.x >= a.z {
            if d.x > 0.0 {
                (0, -d.z, -d.y, a.x)
            } else {
                (1, d.z, -d.y, a.x)
            }
        } else if a.y >= a.z {
            if d.y > 0.0 {
                (2, d.x, d.z, a.y)
            } else {
                (3, d.x, -d.z, a.y)
            }
        } else if d.z > 0.0 {
            (4, d.x, -d.y, a.z)
        } else {
            (5, -d.x, -d.y, a.z)
        };
        (face, (sc / ma + 1.0) * 0.5, (tc / ma + 1.0) * 0.5)
    };
    let n = 16;
    for face in 0..6 {
        for (x, y) in [(0, 0), (3, 11), (15, 15), (8, 2)] {
            let d = cube_texel_direction(face, x, y, n);
            assert!((d.length() - 1.0).abs() < 1e-6);
            let (f, u, v) = select(d);
            assert_eq!(f, face, "texel ({x}, {y}) of face {face}");
            assert!(
                (u * n as f32 - (x as f32 + 0.5)).abs() < 1e-3,
                "face {face} u {u}"
            );
            assert!(
                (v * n as f32 - (y as f32 + 0.5)).abs() < 1e-3,
                "face {face} v {v}"
            );
        }
    }
}

#[test]
fn metrics_on_hand_built_inputs() {
    use dpsm_bench::accuracy::{classify, matched_face_size};
    // Truth / method / band: one of each outcome.
    let truth = [
        Truth::Lit,
        Truth::Lit,
        Truth::Shadowed,
        Truth::Shadowed,
        Truth::Untested,
        Truth::Lit,
    ];
    let method = [1.0, 0.2, 0.0, 0.9, 0.0, 0.6];
    let band = [false, true, false, true, true, false];
    let c = classify(&truth, &method, &band);
    assert_eq!((c.tested, c.wrong, c.false_shadow, c.false_light), (5, 2, 1, 1));
    assert_eq!((c.band_tested, c.band_wrong), (2, 2));
    assert!((c.misclassified() - 40.0).abs() < 1e-9);
    assert!((c.band() - 100.0).abs() < 1e-9 && c.interior().abs() < 1e-9);
    // 6 N² = 2 M² at M = 512 gives N = 512 / √3 = 295.6; equal centre density gives M / 2.
    assert_eq!(matched_face_size(512, 1.0, true), 296);
    assert_eq!(matched_face_size(512, 1.0, false), 256);
    assert_eq!(matched_face_size(512, 1.25, false), 205);
}

/// A glTF file of the test's own: a floor and a wall (opaque) and, between them and the
/// light, a 2 × 2 m screen whose `MASK` material (cutoff 0.5) punches round holes into it, four
/// by four (a 32² texture, alpha 0 inside a circle of radius 10 texels, repeated four times).
/// Returns the `.gltf` path.
fn write_masked_gltf(dir: &std::path::Path) -> std::path::PathBuf {
    let hole = |x: u32, y: u32| ((x as f32 - 15.5).powi(2) + (y as f32 - 15.5).powi(2)).sqrt() < 10.0;
    image::RgbaImage::from_fn(32, 32, |x, y| {
        image::Rgba([180, 180, 190, if hole(x, y) { 0 } else { 255 }])
    })
    .save(dir.join("holes.png"))
    .unwrap();
    // Quads as (corner, edge a, edge b, UV repeats, material).
    let quads = [
        (
            Vec3::new(-2.0, 0.0, 2.0),
            Vec3::X * 4.0,
            Vec3::NEG_Z * 4.0,
            1.0,
            0,
        ),
        (Vec3::new(-2.0, 0.0, -2.0), Vec3::X * 4.0, Vec3::Y * 4.0, 1.0, 0),
        (Vec3::new(-1.0, 0.5, -1.0), Vec3::X * 2.0, Vec3::Y * 2.0, 4.0, 1),
    ];
    let (mut bin, mut views, mut accessors, mut meshes, mut nodes) =
        (Vec::new(), vec![], vec![], vec![], vec![]);
    for (i, &(o, a, b, repeat, material)) in quads.iter().enumerate() {
        let corners = [o, o + a, o + a + b, o + b];
        let uvs = [[0.0, repeat], [repeat, repeat], [repeat, 0.0], [0.0f32, 0.0f32]];
        let (lo, hi) = corners
            .iter()
            .fold((Vec3::MAX, Vec3::MIN), |(l, h), c| (l.min(*c), h.max(*c)));
        let mut push = |bytes: &[u8]| {
            views.push(format!(
                r#"{{"buffer": 0, "byteOffset": {}, "byteLength": {}}}"#,
                bin.len(),
                bytes.len()
            ));
            bin.extend_from_slice(bytes);
        };
        push(bytemuck::cast_slice(&corners.map(|c| c.to_array())));
        push(bytemuck::cast_slice(&uvs));
        push(bytemuck::cast_slice(&[0u32, 1, 2, 0, 2, 3]));
        let v = 3 * i;
        accessors.push(format!(
            r#"{{"bufferView": {v}, "componentType": 5126, "count": 4, "type": "VEC3", "min": [{}, {}, {}], "max": [{}, {}, {}]}}"#,
            lo.x, lo.y, lo.z, hi.x, hi.y, hi.z
        ));
        accessors.push(format!(
            r#"{{"bufferView": {}, "componentType": 5126, "count": 4, "type": "VEC2"}}"#,
            v + 1
        ));
        accessors.push(format!(
            r#"{{"bufferView": {}, "componentType": 5125, "count": 6, "type": "SCALAR"}}"#,
            v + 2
        ));
        meshes.push(format!(
            r#"{{"primitives": [{{"attributes": {{"POSITION": {v}, "TEXCOORD_0": {}}}, "indices": {}, "material": {material}}}]}}"#,
            v + 1,
            v + 2
        ));
        nodes.push(format!(r#"{{"mesh": {i}}}"#));
    }
    std::fs::write(dir.join("masked.bin"), &bin).unwrap();
    let json = format!(
        r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0, 1, 2]}}], "nodes": [{}], "meshes": [{}],
"materials": [{{"pbrMetallicRoughness": {{"baseColorFactor": [0.8, 0.8, 0.8, 1.0]}}, "doubleSided": true}},
 {{"pbrMetallicRoughness": {{"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "baseColorTexture": {{"index": 0}}}}, "alphaMode": "MASK", "alphaCutoff": 0.5, "doubleSided": true}}],
"textures": [{{"source": 0}}], "images": [{{"uri": "holes.png"}}],
"buffers": [{{"uri": "masked.bin", "byteLength": {}}}], "bufferViews": [{}], "accessors": [{}]}}"#,
        nodes.join(", "),
        meshes.join(", "),
        bin.len(),
        views.join(", "),
        accessors.join(", ")
    );
    let path = dir.join("masked.gltf");
    std::fs::write(&path, json).unwrap();
    path
}

/// Alpha-masked casters at equal memory (640 × 360, tile 512): the paraboloid misclassifies at
/// most 1.2× the cube on the built-in fence and on a glTF file with a MASK material that this
/// test writes, and the fence at most 2× its opaque twin of the same outline (`fencemesh`, the
/// wires and leaves as triangles). Every method, the truth and the receivers read the masks;
/// without them (the control) the glTF's screen casts a solid shadow and the figures change.
#[test]
fn masked_scenes_against_the_cube_and_the_opaque_twin() {
    let ctx = gpu();
    let mut harness = Harness::new(&ctx.device);
    let mut measure = |scene: &Scene| {
        let (_, m) = harness
            .measure(&ctx.device, &ctx.queue, scene, 640, 360, 512, &[true])
            .unwrap();
        let r = &m[0].lights[0];
        assert!(
            r.paraboloid.counts.tested > 10_000,
            "{}: {:?}",
            scene.name,
            r.paraboloid.counts
        );
        (r.paraboloid.counts.misclassified(), r.cube.counts.misclassified())
    };
    let fence = measure(&Scene::builtin_named("fence", 1).unwrap());
    let twin = measure(&Scene::builtin_named("fencemesh", 1).unwrap());
    let dir = std::env::temp_dir().join(format!("dpsm-accuracy-mask-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (mut gltf, report) = dpsm_bench::scene::load(&write_masked_gltf(&dir), &Default::default()).unwrap();
    assert_eq!(
        gltf.objects.iter().filter(|o| o.mask.is_some()).count(),
        1,
        "{:?}",
        report.warnings
    );
    gltf.choose_lights(&[(Vec3::new(0.2, 1.6, 1.2), Some(8.0))], 1);
    gltf.look_from(Vec3::new(0.8, 1.9, 3.5), Vec3::new(0.0, 1.2, -1.5));
    let masked = measure(&gltf);
    gltf.drop_masks();
    let solid = measure(&gltf);
    for (what, (dp, cube)) in [
        ("fence", fence),
        ("fencemesh", twin),
        ("glTF MASK", masked),
        ("glTF opaque", solid),
    ] {
        println!(
            "{what}: paraboloid {dp:.3} %, cube {cube:.3} % ({:.2}x)",
            dp / cube
        );
    }
    for (what, (dp, cube)) in [("fence", fence), ("glTF MASK", masked)] {
        assert!(
            dp <= 1.2 * cube,
            "{what}: paraboloid {dp:.3} % against the cube's {cube:.3} %"
        );
    }
    assert!(
        fence.0 <= 2.0 * twin.0,
        "fence {:.3} % against its twin's {:.3} %",
        fence.0,
        twin.0
    );
    assert!(masked != solid, "the mask changed nothing: {masked:?}");
}
