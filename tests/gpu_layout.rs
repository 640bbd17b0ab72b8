//! The GPU structs' sizes and field offsets agree between Rust and WGSL (parsed with naga).

use std::mem::{offset_of, size_of};

use dpsm::reflection::{GpuProbe, GpuProbeView, ProbeKind};
use dpsm::shadow::{GpuCasterParams, GpuHemisphereParams, GpuPullParams, GpuShadowLight};
use dpsm::wgsl::{compose_pass, Bindings, Composer};
use dpsm_bench::lighting::{lighting_wgsl, probe_lighting_wgsl, GpuFrame, GpuLight, GpuObject};

/// (size, [(member name, offset)]) of the WGSL struct `name` in `source`.
fn wgsl_layout(source: &str, name: &str) -> (u32, Vec<(String, u32)>) {
    let module =
        naga::front::wgsl::parse_str(source).unwrap_or_else(|e| panic!("{}", e.emit_to_string(source)));
    // Validation also proves the shader is well formed for the GPU.
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
    for (_, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                let m = members
                    .iter()
                    .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                    .collect();
                return (*span, m);
            }
        }
    }
    panic!("struct {name} not found in WGSL");
}

macro_rules! check {
    ($source:expr, $wgsl:literal, $rust:ty, [$($field:ident),* $(,)?]) => {{
        let (size, members) = wgsl_layout(&$source, $wgsl);
        assert_eq!(size as usize, size_of::<$rust>(), "size of {}", $wgsl);
        let rust: Vec<(&str, usize)> = vec![$((stringify!($field), offset_of!($rust, $field))),*];
        for (name, offset) in rust {
            let wgsl = members
                .iter()
                .find(|(n, _)| n == name)
                .unwrap_or_else(|| panic!("{}.{name} missing in WGSL", $wgsl));
            assert_eq!(wgsl.1 as usize, offset, "offset of {}.{name}", $wgsl);
        }
    }};
}

#[test]
fn shadow_pass_structs_match() {
    let src = compose_pass("dpsm::pass::shadow").unwrap();
    check!(
        src,
        "DpsmHemisphereParams",
        GpuHemisphereParams,
        [
            light_position,
            range,
            orientation,
            tile_origin,
            tile_size,
            guard_scale,
            hemisphere
        ]
    );
    check!(src, "DpsmCasterParams", GpuCasterParams, [model]);
}

#[test]
fn exact_pass_structs_match() {
    let setup = compose_pass("dpsm::pass::exact_setup").unwrap();
    let depth = compose_pass("dpsm::pass::shadow_exact").unwrap();
    check!(
        setup,
        "DpsmHemisphereParams",
        GpuHemisphereParams,
        [
            light_position,
            range,
            orientation,
            tile_origin,
            tile_size,
            guard_scale,
            hemisphere
        ]
    );
    check!(
        setup,
        "DpsmPullParams",
        GpuPullParams,
        [
            model,
            first,
            triangles,
            index_format,
            base_vertex,
            vertex_word,
            stride_words,
            position_format
        ]
    );
    // The setup's record is read back as six Float32x4 instance attributes (96 bytes).
    let (size, members) = wgsl_layout(&setup, "DpsmExactRecord");
    assert_eq!(size, 96);
    assert_eq!(
        members.iter().map(|m| m.1).collect::<Vec<_>>(),
        [0, 16, 32, 48, 64, 80]
    );
    let (size, _) = wgsl_layout(&setup, "DpsmSetupJob");
    assert_eq!(size, 32);
    wgsl_layout(&depth, "ExactVsOut");
}

#[test]
fn shadow_sampling_struct_matches() {
    let src = Composer::new().shadows(Bindings::new(3, 0)).compose("").unwrap();
    check!(
        src,
        "DpsmShadowLight",
        GpuShadowLight,
        [
            position,
            range,
            orientation,
            tile_front,
            tile_back,
            guard_scale,
            depth_bias,
            normal_bias,
            pcf_radius,
            pcf_taps,
            enabled,
            exact
        ]
    );
    assert!(src.contains("@group(3) @binding(0) var dpsm_atlas"));
}

#[test]
fn lighting_structs_match() {
    // Every variant must validate: no probe, either probe kind, and the probe pass.
    for src in [
        lighting_wgsl(None, false),
        lighting_wgsl(Some(ProbeKind::Paraboloid), false),
        lighting_wgsl(Some(ProbeKind::Cube), true),
        probe_lighting_wgsl(false),
        probe_lighting_wgsl(true),
        dpsm_bench::lighting::probe_exact_lighting_wgsl(false),
        dpsm_bench::lighting::probe_exact_lighting_wgsl(true),
    ] {
        check!(
            src,
            "Frame",
            GpuFrame,
            [view_proj, eye, light_count, ambient, exposure, probe_view]
        );
        check!(
            src,
            "Object",
            GpuObject,
            [model, normal_matrix, albedo, shininess, metallic, roughness]
        );
    }
    let src = lighting_wgsl(None, false);
    check!(
        src,
        "Light",
        GpuLight,
        [position, range, color, intensity, shadow_index]
    );
}

#[test]
fn reflection_structs_match() {
    check!(
        Composer::new().import("dpsm::probe_view").compose("").unwrap(),
        "DpsmProbeView",
        GpuProbeView,
        [
            position,
            range,
            orientation,
            kind,
            target_index,
            size,
            guard_scale
        ]
    );
    for kind in [ProbeKind::Paraboloid, ProbeKind::Cube] {
        let src = Composer::new()
            .probe(kind, Bindings::new(1, 3))
            .compose("")
            .unwrap();
        check!(
            src,
            "DpsmProbe",
            GpuProbe,
            [
                position,
                max_lod,
                orientation,
                box_min,
                guard_scale,
                box_max,
                parallax
            ]
        );
        assert!(src.contains("@group(1) @binding(4) var dpsm_probe_texture"));
    }
}

#[test]
fn cube_structs_match() {
    use dpsm::cubemap::{GpuCubeFace, GpuCubeLight};
    let pass = compose_pass("dpsm::pass::cube_face").unwrap();
    check!(pass, "DpsmCubeFace", GpuCubeFace, [light_position, range, face]);
    check!(pass, "DpsmCasterParams", GpuCasterParams, [model]);
    let sampling = Composer::new()
        .cube_shadows(Bindings::new(2, 0))
        .compose("")
        .unwrap();
    check!(
        sampling,
        "DpsmCubeLight",
        GpuCubeLight,
        [
            position,
            range,
            depth_bias,
            normal_bias,
            pcf_radius,
            pcf_taps,
            face_size,
            enabled
        ]
    );
}
