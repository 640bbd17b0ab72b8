//! The library's GPU structs agree in size and field offsets between Rust and WGSL (parsed and
//! validated with naga): a unit test, since the structs are private.

use std::mem::{offset_of, size_of};

use crate::caster::GpuCasterParams;
use crate::exact::geometry::GpuPullParams;
use crate::exact::pulled::{GpuPulledDraw, GpuPulledInfo};
use crate::hemisphere::GpuHemisphereParams;
use crate::reflection::probe::GpuProbe;
use crate::reflection::{GpuProbeView, ProbeKind};
use crate::shadow::GpuShadowLight;
use crate::wgsl::{compose_pass, Bindings, Composer};

#[macro_use]
#[path = "../tests/common/layout.rs"]
mod layout;
use layout::wgsl_layout;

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
            hemisphere,
            texel_base,
            cone_cos,
            cone_sin
        ]
    );
    check!(src, "DpsmCasterParams", GpuCasterParams, [model, base]);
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
            hemisphere,
            texel_base,
            cone_cos,
            cone_sin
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
            position_format,
            cull_sign,
            bounds,
            uv_word,
            uv_stride_words,
            uv_format,
            cutoff
        ]
    );
    // The setup's record is read back as six Float32x4 instance attributes (96 bytes).
    let (size, members) = wgsl_layout(&setup, "DpsmExactRecord");
    assert_eq!(size, 96);
    assert_eq!(
        members.iter().map(|m| m.1).collect::<Vec<_>>(),
        [0, 16, 32, 48, 64, 80]
    );
    check!(
        setup,
        "DpsmSetupJob",
        crate::exact::setup::GpuSetupJob,
        [
            first_run,
            batch,
            runs,
            threads,
            atlas_size,
            piece_first,
            piece_capacity,
            direct_texels,
            split_texels,
            count_work,
            slot_capacity,
            window_first,
            cull_on_gpu
        ]
    );
    check!(
        setup,
        "DpsmRun",
        crate::exact::setup::GpuRun,
        [caster, first, count, triangles, start]
    );
    wgsl_layout(&depth, "ExactVsOut");
    // The GPU-driven vertex stage reads the casters' parameters as an array.
    check!(
        depth,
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
            position_format,
            cull_sign,
            bounds,
            uv_word,
            uv_stride_words,
            uv_format,
            cutoff
        ]
    );
    check!(depth, "DpsmPulledInfo", GpuPulledInfo, [maps, atlas_size]);
    check!(depth, "DpsmPulledDraw", GpuPulledDraw, [base]);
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
            exact,
            light_radius,
            texel_ray,
            depth_step,
            spot_zoom
        ]
    );
    assert!(src.contains("@group(3) @binding(0) var dpsm_atlas"));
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
        let src = match kind {
            ProbeKind::Paraboloid => Composer::new().paraboloid_probe(Bindings::new(1, 3)),
            ProbeKind::Cube => Composer::new().cube_probe(Bindings::new(1, 3)),
        }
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
    use crate::cubemap::{GpuCubeFace, GpuCubeLight};
    let pass = compose_pass("dpsm::pass::cube_face").unwrap();
    check!(pass, "DpsmCubeFace", GpuCubeFace, [light_position, range, face]);
    check!(pass, "DpsmCasterParams", GpuCasterParams, [model, base]);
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
            enabled,
            light_radius,
            near,
            texel_ray
        ]
    );
}

#[test]
fn spot_map_structs_match() {
    use crate::spot_map::GpuSpotLight;
    let fields = |src: &str| {
        check!(
            src,
            "DpsmSpotLight",
            GpuSpotLight,
            [
                position,
                range,
                orientation,
                tan_half,
                near,
                map_size,
                enabled,
                depth_bias,
                normal_bias,
                pcf_radius,
                pcf_taps,
                light_radius,
                texel_ray
            ]
        );
    };
    // The depth pass binds the record as its per-light uniform, the lookups as the lights.
    let pass = compose_pass("dpsm::pass::spot_map").unwrap();
    fields(&pass);
    check!(pass, "DpsmCasterParams", GpuCasterParams, [model, base]);
    let sampling = Composer::new()
        .spot_shadows(Bindings::new(2, 3))
        .compose("")
        .unwrap();
    fields(&sampling);
    assert!(sampling.contains("@group(2) @binding(3) var dpsm_spot_maps"));
    assert!(sampling.contains("@group(2) @binding(5) var<storage, read> dpsm_spot_lights"));
}
