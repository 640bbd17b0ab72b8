//! The bench's GPU structs and the library's public probe view agree in size and field offsets
//! between Rust and WGSL (parsed with naga). The library's private GPU structs are checked by
//! its own unit test (`src/layout_tests.rs`) with the same helper.

use std::mem::{offset_of, size_of};

use dpsm::reflection::{GpuProbeView, ProbeKind};
use dpsm::wgsl::Composer;
use dpsm_bench::lighting::{lighting_wgsl, probe_lighting_wgsl, GpuFrame, GpuLight, GpuObject};

// The helper the library's own layout unit test uses (src/layout_tests.rs), kept in one copy
// in the library's tests.
#[macro_use]
#[path = "../../tests/common/layout.rs"]
mod layout;
use layout::wgsl_layout;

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
        [
            position,
            range,
            color,
            intensity,
            direction,
            shadow_index,
            cone_scale,
            cone_offset
        ]
    );
}

#[test]
fn probe_view_struct_matches() {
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
}
