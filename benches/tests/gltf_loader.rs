//! glTF loading: files the tests write themselves (good ones, each kind of bad one, thousands of
//! mutated ones) and the shared sample assets when they are present.

mod common;

use std::path::{Path, PathBuf};

use dpsm_bench::scene::gltf::{load_from_bytes, range_from_intensity};
use dpsm_bench::scene::{load, LoadOptions, SceneError};
use glam::{Mat4, Vec3};

/// What a generated test file holds.
#[derive(Clone)]
struct Spec {
    positions: Vec<[f32; 3]>,
    indices: Option<Vec<u32>>,
    mode: u32,
    /// Extra top-level JSON members, each `"key": value`.
    extra: Vec<String>,
    /// Replaces the default `"scenes"` and `"scene"` members.
    scenes: Option<String>,
    /// Replaces the default nodes array.
    nodes: Option<String>,
    /// Replaces the mesh's material member (e.g. with a texture).
    material: Option<String>,
    required: Vec<&'static str>,
    /// Bytes cut off the end of the .bin file.
    truncate_bin: usize,
    write_bin: bool,
    /// Overrides the POSITION accessor's count.
    position_count: Option<usize>,
}

impl Default for Spec {
    fn default() -> Self {
        Spec {
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]],
            indices: Some(vec![0, 1, 2, 2, 1, 3]),
            mode: 4,
            extra: vec![],
            scenes: None,
            nodes: None,
            material: None,
            required: vec![],
            truncate_bin: 0,
            write_bin: true,
            position_count: None,
        }
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dpsm-gltf-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The JSON and binary buffer of `spec` (the buffer referenced as `bin_uri`, or as the GLB
/// chunk when `bin_uri` is `None`).
fn build(spec: &Spec, bin_uri: Option<&str>) -> (String, Vec<u8>) {
    let mut bin: Vec<u8> = bytemuck::cast_slice(&spec.positions).to_vec();
    let pos_len = bin.len();
    let idx = spec.indices.clone().unwrap_or_default();
    bin.extend_from_slice(bytemuck::cast_slice(&idx));
    let finite: Vec<&[f32; 3]> = spec
        .positions
        .iter()
        .filter(|p| p.iter().all(|c| c.is_finite()))
        .collect();
    let bound = |f: fn(f32, f32) -> f32, init: f32| {
        let mut b = [init; 3];
        for p in &finite {
            for k in 0..3 {
                b[k] = f(b[k], p[k]);
            }
        }
        if finite.is_empty() {
            b = [0.0; 3];
        }
        format!("[{}, {}, {}]", b[0], b[1], b[2])
    };
    let buffer = match bin_uri {
        Some(uri) => format!(r#"{{"uri": "{uri}", "byteLength": {}}}"#, bin.len()),
        None => format!(r#"{{"byteLength": {}}}"#, bin.len()),
    };
    let indices_member = if spec.indices.is_some() {
        r#", "indices": 1"#
    } else {
        ""
    };
    let material = spec
        .material
        .clone()
        .unwrap_or_else(|| r#", "material": 0"#.into());
    let required = if spec.required.is_empty() {
        String::new()
    } else {
        let names: Vec<String> = spec.required.iter().map(|n| format!("\"{n}\"")).collect();
        format!(
            r#""extensionsUsed": [{0}], "extensionsRequired": [{0}],"#,
            names.join(", ")
        )
    };
    let mut members = vec![
        r#""asset": {"version": "2.0"}"#.to_string(),
        spec.scenes
            .clone()
            .unwrap_or_else(|| r#""scene": 0, "scenes": [{"nodes": [0]}]"#.into()),
        format!(
            r#""nodes": {}"#,
            spec.nodes.clone().unwrap_or_else(|| r#"[{"mesh": 0}]"#.into())
        ),
        format!(
            r#""meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}{indices_member}, "mode": {}{material}}}]}}]"#,
            spec.mode
        ),
        r#""materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.25, 1.0, 1.0]}}]"#.into(),
        format!(r#""buffers": [{buffer}]"#),
        format!(
            r#""bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": {pos_len}}}, {{"buffer": 0, "byteOffset": {pos_len}, "byteLength": {}}}]"#,
            (idx.len() * 4).max(4)
        ),
        format!(
            r#""accessors": [{{"bufferView": 0, "componentType": 5126, "count": {}, "type": "VEC3", "min": {}, "max": {}}}, {{"bufferView": 1, "componentType": 5125, "count": {}, "type": "SCALAR"}}]"#,
            spec.position_count.unwrap_or(spec.positions.len()),
            bound(f32::min, f32::INFINITY),
            bound(f32::max, f32::NEG_INFINITY),
            idx.len().max(1)
        ),
    ];
    members.extend(spec.extra.iter().cloned());
    let json = format!("{{{required}{}}}", members.join(",\n"));
    (json, bin)
}

/// Writes `spec` as `name.gltf` + `name.bin` in `dir`; returns the .gltf path.
fn write(dir: &Path, name: &str, spec: &Spec) -> PathBuf {
    let bin_name = format!("{name}.bin");
    let (json, mut bin) = build(spec, Some(&bin_name));
    bin.truncate(bin.len().saturating_sub(spec.truncate_bin));
    if spec.write_bin {
        std::fs::write(dir.join(&bin_name), &bin).unwrap();
    }
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, json).unwrap();
    path
}

/// `spec` as a GLB container.
fn glb(spec: &Spec) -> Vec<u8> {
    let (json, bin) = build(spec, None);
    let mut j = json.into_bytes();
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    let mut b = bin;
    while b.len() % 4 != 0 {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

fn opts() -> LoadOptions {
    LoadOptions::default()
}

#[test]
fn a_point_light_round_trips() {
    let dir = temp_dir("light");
    let spec = Spec {
        nodes: Some(
            r#"[{"mesh": 0}, {"translation": [1, 2, 3], "extensions": {"KHR_lights_punctual": {"light": 0}}},
                {"translation": [-1, 0, 0], "children": [3]},
                {"translation": [0, 5, 0], "extensions": {"KHR_lights_punctual": {"light": 1}}},
                {"extensions": {"KHR_lights_punctual": {"light": 2}}}]"#
                .into(),
        ),
        scenes: Some(r#""scene": 0, "scenes": [{"nodes": [0, 1, 2, 4]}]"#.into()),
        extra: vec![
            r#""extensionsUsed": ["KHR_lights_punctual"]"#.into(),
            r#""extensions": {"KHR_lights_punctual": {"lights": [
                {"type": "point", "color": [0.5, 0.25, 1.0], "intensity": 42.0, "range": 7.0},
                {"type": "point", "intensity": 9.0},
                {"type": "spot", "intensity": 4.0, "range": 3.0, "spot": {"innerConeAngle": 0.1, "outerConeAngle": 0.5}}]}}"#
                .into(),
        ],
        ..Default::default()
    };
    let path = write(&dir, "light", &spec);
    let (scene, report) = load(&path, &opts()).unwrap();
    assert_eq!(scene.lights.len(), 3);
    let l = &scene.lights[0];
    assert!(l.position.distance(Vec3::new(1.0, 2.0, 3.0)) < 1e-6);
    assert_eq!(l.color, Vec3::new(0.5, 0.25, 1.0));
    assert_eq!((l.intensity, l.range), (42.0, 7.0));
    // The child light sits under a translated parent.
    let l = &scene.lights[1];
    assert!(l.position.distance(Vec3::new(-1.0, 5.0, 0.0)) < 1e-6);
    assert_eq!(l.color, Vec3::ONE);
    // No range: where 9 / d² falls to the cutoff.
    assert!((l.range - range_from_intensity(9.0)).abs() < 1e-5);
    assert!((9.0 / (l.range * l.range) - dpsm_bench::scene::gltf::RANGE_CUTOFF).abs() < 1e-6);
    assert_eq!(scene.lights[2].range, 3.0);
    // The spot loads as a spot: glTF's half-angles doubled into full cone angles, along the
    // node's −Z, with nothing to warn about.
    assert_eq!(scene.lights[0].cone, None);
    let cone = scene.lights[2].cone.expect("the spot keeps its cone");
    assert_eq!((cone.inner_angle, cone.outer_angle), (0.2, 1.0));
    assert!(cone.direction.distance(Vec3::NEG_Z) < 1e-6);
    assert!(
        !report.warnings.iter().any(|w| w.contains("spot")),
        "{:?}",
        report.warnings
    );
    // The material's factor came through, and normals were computed (+Z for this CCW quad).
    assert_eq!(scene.objects[0].albedo, Vec3::new(0.5, 0.25, 1.0));
    for v in &scene.meshes[0].vertices {
        assert!(Vec3::from(v.normal).distance(Vec3::Z) < 1e-6);
    }
}

#[test]
fn malformed_json_is_a_parse_error() {
    let dir = temp_dir("json");
    let path = dir.join("broken.gltf");
    std::fs::write(&path, b"{\"asset\": {\"version\": \"2.0\"}, \"nodes\": [").unwrap();
    match load(&path, &opts()) {
        Err(e @ SceneError::Parse { .. }) => assert!(e.to_string().contains("broken.gltf"), "{e}"),
        other => panic!("expected Parse, got {other:?}"),
    }
    match load(&dir.join("absent.gltf"), &opts()) {
        Err(SceneError::Io { .. }) => {}
        other => panic!("expected Io, got {other:?}"),
    }
}

#[test]
fn missing_and_short_buffers_are_errors() {
    let dir = temp_dir("bin");
    let path = write(
        &dir,
        "nobin",
        &Spec {
            write_bin: false,
            ..Default::default()
        },
    );
    match load(&path, &opts()) {
        Err(e @ SceneError::Buffer { .. }) => assert!(e.to_string().contains("nobin.bin"), "{e}"),
        other => panic!("expected Buffer, got {other:?}"),
    }
    let path = write(
        &dir,
        "short",
        &Spec {
            truncate_bin: 5,
            ..Default::default()
        },
    );
    match load(&path, &opts()) {
        // The .bin lost 5 of its 72 bytes (the reader pads what is left to a multiple of 4).
        Err(SceneError::ShortBuffer {
            expected: 72, actual, ..
        }) => assert!((67..72).contains(&actual)),
        other => panic!("expected ShortBuffer, got {other:?}"),
    }
}

#[test]
fn a_missing_image_falls_back_to_the_factor() {
    let dir = temp_dir("image");
    let spec = Spec {
        material: Some(r#", "material": 0"#.into()),
        extra: vec![r#""textures": [{"source": 0}], "images": [{"uri": "not-here.png"}]"#.into()],
        ..Default::default()
    };
    let (json, bin) = build(&spec, Some("image.bin"));
    let json = json.replace(
        r#""baseColorFactor": [0.5, 0.25, 1.0, 1.0]"#,
        r#""baseColorFactor": [0.5, 0.25, 1.0, 1.0], "baseColorTexture": {"index": 0}"#,
    );
    std::fs::write(dir.join("image.bin"), bin).unwrap();
    let path = dir.join("image.gltf");
    std::fs::write(&path, json).unwrap();
    let (scene, report) = load(&path, &opts()).unwrap();
    assert!(
        report.warnings.iter().any(|w| w.contains("not-here.png")),
        "{:?}",
        report.warnings
    );
    assert_eq!(scene.objects[0].texture, None);
    assert_eq!(scene.objects[0].albedo, Vec3::new(0.5, 0.25, 1.0));
    assert!(scene.textures.is_empty());
}

#[test]
fn indices_out_of_range_are_an_error() {
    let dir = temp_dir("index");
    let path = write(
        &dir,
        "idx",
        &Spec {
            indices: Some(vec![0, 1, 9]),
            ..Default::default()
        },
    );
    match load(&path, &opts()) {
        Err(SceneError::IndexOutOfRange {
            index: 9,
            vertices: 4,
            ..
        }) => {}
        other => panic!("expected IndexOutOfRange, got {other:?}"),
    }
}

#[test]
fn accessors_past_their_views_are_an_error() {
    let dir = temp_dir("accessor");
    let path = write(
        &dir,
        "acc",
        &Spec {
            position_count: Some(1000),
            ..Default::default()
        },
    );
    match load(&path, &opts()) {
        Err(e @ SceneError::Accessor { .. }) => assert!(e.to_string().contains("POSITION"), "{e}"),
        other => panic!("expected Accessor, got {other:?}"),
    }
}

#[test]
fn non_finite_and_zero_area_triangles_are_dropped_and_counted() {
    let dir = temp_dir("drop");
    let spec = Spec {
        positions: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [f32::NAN, 0.0, 0.0],
            [f32::INFINITY, 1.0, 0.0],
            [2.0, 2.0, 2.0],
        ],
        // One good triangle, two touching non-finite vertices, two of zero area.
        indices: Some(vec![0, 1, 2, 0, 3, 1, 4, 1, 2, 0, 0, 1, 0, 1, 1]),
        ..Default::default()
    };
    let path = write(&dir, "drop", &spec);
    let (scene, report) = load(&path, &opts()).unwrap();
    assert_eq!(report.dropped_non_finite, 2);
    assert_eq!(report.dropped_degenerate, 2);
    assert_eq!(report.triangles, 1);
    assert_eq!(
        scene.meshes[0].vertices.len(),
        3,
        "unused and non-finite vertices are not kept"
    );
    let b = scene.bounds().unwrap();
    assert!(b.min.is_finite() && b.max.is_finite());
    assert!(report.warnings.iter().any(|w| w.contains("non-finite")));
    // All triangles bad: nothing to render is an error, not an empty picture.
    let path = write(
        &dir,
        "alldrop",
        &Spec {
            indices: Some(vec![0, 0, 1]),
            ..Default::default()
        },
    );
    assert!(matches!(load(&path, &opts()), Err(SceneError::NoMeshes { .. })));
}

#[test]
fn a_file_without_meshes_is_an_error() {
    let path = temp_dir("nomesh").join("empty.gltf");
    std::fs::write(
        &path,
        r#"{"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{}]}"#,
    )
    .unwrap();
    match load(&path, &opts()) {
        Err(e @ SceneError::NoMeshes { .. }) => assert!(e.to_string().contains("no meshes"), "{e}"),
        other => panic!("expected NoMeshes, got {other:?}"),
    }
}

#[test]
fn several_scenes_take_the_default_or_the_index() {
    let dir = temp_dir("scenes");
    let spec = Spec {
        nodes: Some(r#"[{"mesh": 0}, {"mesh": 0, "translation": [10, 0, 0]}, {"mesh": 0, "translation": [20, 0, 0]}]"#.into()),
        scenes: Some(r#""scene": 1, "scenes": [{"nodes": [0]}, {"nodes": [1, 2]}]"#.into()),
        ..Default::default()
    };
    let path = write(&dir, "scenes", &spec);
    let (scene, report) = load(&path, &opts()).unwrap();
    assert_eq!((report.scenes, report.scene_index), (2, Some(1)));
    // One mesh, uploaded once, drawn by two nodes.
    assert_eq!((scene.meshes.len(), scene.objects.len()), (1, 2));
    assert!(scene.bounds().unwrap().min.x >= 10.0 - 1e-6);
    let (scene, _) = load(&path, &LoadOptions { scene_index: Some(0) }).unwrap();
    assert_eq!(scene.objects.len(), 1);
    assert!(matches!(
        load(&path, &LoadOptions { scene_index: Some(5) }),
        Err(SceneError::SceneIndex {
            index: 5,
            count: 2,
            ..
        })
    ));
}

#[test]
fn unsupported_required_extensions_are_named() {
    let dir = temp_dir("ext");
    let path = write(
        &dir,
        "ext",
        &Spec {
            required: vec!["KHR_draco_mesh_compression", "EXT_meshopt_compression"],
            ..Default::default()
        },
    );
    match load(&path, &opts()) {
        Err(e @ SceneError::UnsupportedExtensions { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.contains("KHR_draco_mesh_compression") && msg.contains("EXT_meshopt_compression"),
                "{msg}"
            );
        }
        other => panic!("expected UnsupportedExtensions, got {other:?}"),
    }
    // The one extension dpsm implements may be required.
    let path = write(
        &dir,
        "ok",
        &Spec {
            required: vec!["KHR_lights_punctual"],
            ..Default::default()
        },
    );
    assert!(load(&path, &opts()).is_ok());
}

#[test]
fn scenes_over_the_device_buffer_limit_are_refused_before_upload() {
    let dir = temp_dir("limit");
    let (scene, _) = load(&write(&dir, "big", &Spec::default()), &opts()).unwrap();
    let (vertex_bytes, _) = scene.buffer_bytes();
    let limits = wgpu::Limits {
        max_buffer_size: vertex_bytes - 1,
        ..wgpu::Limits::default()
    };
    match scene.check_buffer_limits(&limits) {
        Err(e @ SceneError::TooLarge { what: "vertex", .. }) => {
            assert!(e.to_string().contains("big.gltf"), "{e}")
        }
        other => panic!("expected TooLarge, got {other:?}"),
    }
    assert!(scene.check_buffer_limits(&wgpu::Limits::default()).is_ok());
}

#[test]
fn strips_and_fans_convert_and_lines_are_skipped() {
    let dir = temp_dir("modes");
    // A zig-zag strip and a fan around its first vertex, both counter-clockwise seen from +Z.
    let strip = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.5, 2.0, 0.0],
    ];
    let fan = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.5, 1.5, 0.0],
        [0.0, 1.0, 0.0],
    ];
    for (mode, positions) in [(5u32, strip), (6, fan)] {
        let triangles = 3;
        let spec = Spec {
            positions,
            indices: None,
            mode,
            ..Default::default()
        };
        let (scene, report) = load(&write(&dir, &format!("mode{mode}"), &spec), &opts()).unwrap();
        assert_eq!(report.triangles, triangles, "mode {mode}");
        // Every converted triangle faces +Z: the strip's alternate triangles were re-wound.
        let m = &scene.meshes[0];
        for t in m.indices.chunks(3) {
            let p: Vec<Vec3> = t
                .iter()
                .map(|&i| Vec3::from(m.vertices[i as usize].position))
                .collect();
            assert!((p[1] - p[0]).cross(p[2] - p[0]).z > 0.0, "mode {mode}: {t:?}");
        }
    }
    let spec = Spec {
        mode: 1,
        ..Default::default()
    };
    match load(&write(&dir, "lines", &spec), &opts()) {
        Err(SceneError::NoMeshes { .. }) => {}
        other => panic!("a lines-only file has nothing to draw: {other:?}"),
    }
}

#[test]
fn node_transforms_are_applied() {
    let dir = temp_dir("nodes");
    let spec = Spec {
        nodes: Some(
            r#"[{"translation": [0, 10, 0], "children": [1]}, {"scale": [2, 3, 4], "mesh": 0}]"#.into(),
        ),
        ..Default::default()
    };
    let (scene, report) = load(&write(&dir, "nodes", &spec), &opts()).unwrap();
    assert_eq!(report.nodes, 2);
    let b = scene.bounds().unwrap();
    assert!(b.min.distance(Vec3::new(0.0, 10.0, 0.0)) < 1e-6, "{b:?}");
    assert!(b.max.distance(Vec3::new(2.0, 13.0, 0.0)) < 1e-6, "{b:?}");
    // The camera frames the bounds when the file has none.
    assert!(!report.file_camera);
    let to_centre = (b.center() - scene.camera.eye).normalize();
    let view = (scene.camera.target - scene.camera.eye).normalize();
    assert!(to_centre.dot(view) > 0.999);
}

#[test]
fn a_glb_loads_like_the_gltf() {
    let spec = Spec::default();
    let (scene, report) = load_from_bytes(Path::new("mem.glb"), &glb(&spec), &opts()).unwrap();
    assert_eq!(report.triangles, 2);
    assert_eq!(scene.meshes[0].vertices.len(), 4);
}

/// Mutated files never panic the loader: every outcome is a scene or a typed error.
#[test]
fn mutated_files_never_panic() {
    let spec = Spec::default();
    let (json, bin) = build(&spec, None);
    let base_glb = glb(&spec);
    let dir = temp_dir("fuzz");
    std::fs::write(dir.join("f.bin"), &bin).unwrap();
    let (json_ext, _) = build(&spec, Some("f.bin"));
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut rand = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    // DPSM_FUZZ_ROUNDS scales the random rounds (default 10 000 each) for a longer hunt.
    let rounds: usize = std::env::var("DPSM_FUZZ_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let mut cases = 0usize;
    let (mut ok, mut err) = (0usize, 0usize);
    let mut try_bytes = |name: &str, bytes: &[u8]| {
        let path = dir.join(name);
        let r = std::panic::catch_unwind(|| load_from_bytes(&path, bytes, &LoadOptions::default()));
        match r {
            Ok(Ok(_)) => ok += 1,
            Ok(Err(_)) => err += 1,
            Err(_) => panic!(
                "the loader panicked on {name} ({} bytes): {:?}",
                bytes.len(),
                String::from_utf8_lossy(bytes)
            ),
        }
        cases += 1;
    };
    // Truncations of the GLB at every length.
    for n in 0..base_glb.len() {
        try_bytes("t.glb", &base_glb[..n]);
    }
    // Flipped bytes anywhere in the GLB (header, JSON and binary chunk).
    for _ in 0..rounds {
        let mut b = base_glb.clone();
        for _ in 0..1 + rand() % 4 {
            let i = (rand() as usize) % b.len();
            b[i] ^= 1 << (rand() % 8);
        }
        try_bytes("f.glb", &b);
    }
    // Numbers in the JSON replaced by random counts, offsets and indices (external .bin).
    let values = [
        "0",
        "1",
        "3",
        "7",
        "-1",
        "65535",
        "4294967295",
        "18446744073709551615",
        "1e9",
        "2.5",
    ];
    for _ in 0..rounds {
        // One to three numbers at once, so counts, offsets and indices disagree in many ways.
        let mut mutated = json_ext.clone();
        for _ in 0..1 + rand() % 3 {
            let digits: Vec<usize> = mutated
                .char_indices()
                .filter(|(_, c)| c.is_ascii_digit())
                .map(|(i, _)| i)
                .collect();
            let at = digits[(rand() as usize) % digits.len()];
            let end = mutated[at..]
                .find(|c: char| !c.is_ascii_digit())
                .map_or(mutated.len(), |e| at + e);
            let v = values[(rand() as usize) % values.len()];
            mutated = format!("{}{v}{}", &mutated[..at], &mutated[end..]);
        }
        try_bytes("m.gltf", mutated.as_bytes());
    }
    // Truncated JSON text.
    for n in (0..json.len()).step_by(7) {
        try_bytes("j.gltf", &json.as_bytes()[..n]);
    }
    println!("mutated files: {cases} cases, {ok} loaded, {err} typed errors");
    assert!(
        cases > 2 * rounds && err > rounds / 4 && ok > 10,
        "{cases} cases, {ok} ok, {err} errors"
    );
}

// ---- the shared sample assets ----

use dpsm_bench::assets::shared_gltf as asset;

/// Triangles and nodes as the file declares them, and the world box from each POSITION
/// accessor's min/max through the node matrices: derived from the JSON, not from the loader.
fn declared(path: &Path) -> (usize, usize, usize, glam::Vec3, glam::Vec3) {
    let doc = gltf::Gltf::open(path).unwrap().document;
    let scene = doc.default_scene().or_else(|| doc.scenes().next()).unwrap();
    let (mut tris, mut prims, mut nodes) = (0, 0, 0);
    let mut seen = std::collections::HashSet::new();
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    fn walk(n: gltf::Node, parent: Mat4, nodes: &mut usize, f: &mut dyn FnMut(&gltf::Node, Mat4)) {
        *nodes += 1;
        let m = parent * Mat4::from_cols_array_2d(&n.transform().matrix());
        f(&n, m);
        for c in n.children() {
            walk(c, m, nodes, f);
        }
    }
    for root in scene.nodes() {
        walk(root, Mat4::IDENTITY, &mut nodes, &mut |n, m| {
            let Some(mesh) = n.mesh() else { return };
            for p in mesh.primitives() {
                let pos = p.get(&gltf::Semantic::Positions).unwrap();
                if seen.insert((mesh.index(), p.index())) {
                    prims += 1;
                    tris += p.indices().map_or(pos.count(), |a| a.count()) / 3;
                }
                let min = Vec3::from_slice(
                    &pos.min()
                        .unwrap()
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|v| v.as_f64().unwrap() as f32)
                        .collect::<Vec<_>>(),
                );
                let max = Vec3::from_slice(
                    &pos.max()
                        .unwrap()
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|v| v.as_f64().unwrap() as f32)
                        .collect::<Vec<_>>(),
                );
                for i in 0..8 {
                    let c = Vec3::new(
                        if i & 1 == 0 { min.x } else { max.x },
                        if i & 2 == 0 { min.y } else { max.y },
                        if i & 4 == 0 { min.z } else { max.z },
                    );
                    let w = m.transform_point3(c);
                    lo = lo.min(w);
                    hi = hi.max(w);
                }
            }
        });
    }
    (tris, prims, nodes, lo, hi)
}

#[test]
fn shared_assets_load_with_the_declared_counts_and_bounds() {
    for rel in [
        "VC/VC.gltf",
        "Duck/Duck.gltf",
        "Box/Box.gltf",
        "BoxTextured/BoxTextured.gltf",
        "DamagedHelmet/DamagedHelmet.gltf",
        "Lantern/Lantern.gltf",
    ] {
        let Some(path) = asset(rel) else { continue };
        let (scene, report) = load(&path, &opts()).unwrap_or_else(|e| panic!("{e}"));
        let (tris, prims, nodes, lo, hi) = declared(&path);
        assert_eq!(report.triangles, tris, "{rel} triangles");
        assert_eq!(report.primitives, prims, "{rel} primitives");
        assert_eq!(report.nodes, nodes, "{rel} nodes");
        assert_eq!(report.dropped_non_finite + report.dropped_degenerate, 0, "{rel}");
        // The vertices' box lies inside the box of the transformed accessor bounds, and fills
        // it on every axis to within a rotated corner's slack.
        let b = scene.bounds().unwrap();
        let eps = 1e-3 * (hi - lo).length();
        assert!(
            b.min.cmpge(lo - eps).all() && b.max.cmple(hi + eps).all(),
            "{rel}: {b:?} outside {lo} {hi}"
        );
        assert!(
            ((b.max - b.min) / (hi - lo).max(Vec3::splat(1e-6))).min_element() > 0.5,
            "{rel}: {b:?} vs {lo} {hi}"
        );
        if rel.starts_with("VC") {
            assert_eq!((report.triangles, report.primitives), (8383, 167));
            assert_eq!(report.nodes, 234);
        }
        if rel.starts_with("Lantern") {
            assert!(
                report
                    .warnings
                    .iter()
                    .any(|w| w.contains("Lantern_baseColor.png")),
                "{:?}",
                report.warnings
            );
        }
        if rel.starts_with("BoxTextured") {
            assert_eq!(scene.textures.len(), 1);
            assert!(scene.objects[0].texture.is_some());
        }
    }
}

#[test]
fn glb_headers_that_lie_about_lengths_are_parse_errors() {
    let good = glb(&Spec::default());
    let mut short = good.clone();
    short[8..12].copy_from_slice(&4u32.to_le_bytes());
    let mut long = good.clone();
    long[8..12].copy_from_slice(&(good.len() as u32 + 100).to_le_bytes());
    let mut chunk = good.clone();
    chunk[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
    for (name, bytes) in [
        ("short", &short[..]),
        ("long", &long[..]),
        ("chunk", &chunk[..]),
        ("cut", &good[..10]),
    ] {
        match load_from_bytes(Path::new("x.glb"), bytes, &opts()) {
            Err(SceneError::Parse { message, .. }) => assert!(message.contains("GLB"), "{name}: {message}"),
            other => panic!("{name}: expected Parse, got {other:?}"),
        }
    }
}

/// glTF `alphaMode: "MASK"` with a base-colour texture becomes a masked object whose cutoff
/// applies to the texture's alpha alone (glTF multiplies it by the factor's: 0.3 / 0.6 = 0.5);
/// `BLEND` casts as opaque; `MASK` without a texture is opaque, with a warning.
#[test]
fn mask_materials_become_masked_objects() {
    let dir = temp_dir("mask");
    image::RgbaImage::from_pixel(4, 4, image::Rgba([255, 255, 255, 128]))
        .save(dir.join("mask.png"))
        .unwrap();
    let spec = Spec {
        extra: vec![r#""textures": [{"source": 0}], "images": [{"uri": "mask.png"}]"#.into()],
        ..Default::default()
    };
    let (json, bin) = build(&spec, Some("mask.bin"));
    std::fs::write(dir.join("mask.bin"), bin).unwrap();
    // The material with factor alpha 0.6, `pbr` inside pbrMetallicRoughness and `material`
    // after it: the loaded object's mask and texture, and the warnings.
    let load_material = |pbr: &str, material: &str| {
        let path = dir.join("mask.gltf");
        let json = json.replace(
            r#""baseColorFactor": [0.5, 0.25, 1.0, 1.0]}"#,
            &format!(r#""baseColorFactor": [0.5, 0.25, 1.0, 0.6]{pbr}}}{material}"#),
        );
        std::fs::write(&path, json).unwrap();
        let (scene, report) = load(&path, &opts()).unwrap();
        (scene.objects[0].mask, scene.objects[0].texture, report.warnings)
    };
    let texture = r#", "baseColorTexture": {"index": 0}"#;
    let (mask, with_texture, _) = load_material(texture, r#", "alphaMode": "MASK", "alphaCutoff": 0.3"#);
    assert!(with_texture.is_some());
    let cutoff = mask.expect("a MASK material with a texture is masked");
    assert!((cutoff - 0.5).abs() < 1e-6, "cutoff {cutoff}");
    let (blend, _, _) = load_material(texture, r#", "alphaMode": "BLEND""#);
    assert_eq!(blend, None, "BLEND casts as opaque");
    let (untextured, no_texture, warnings) = load_material("", r#", "alphaMode": "MASK""#);
    assert_eq!((untextured, no_texture), (None, None));
    assert!(warnings.iter().any(|w| w.contains("MASK")), "{warnings:?}");
}
