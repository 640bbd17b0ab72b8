// dpsm accuracy G-buffer: world position (w = 1 where there is a surface) and the world-space
// unit geometric normal turned towards the camera, both Rgba32Float.

struct GFrame {
    view_proj: mat4x4<f32>,
    eye: vec3<f32>,
    _pad: f32,
}

struct GObject {
    model: mat4x4<f32>,
}

@group(0) @binding(0) var<uniform> gframe: GFrame;
@group(1) @binding(0) var<uniform> gobject: GObject;

struct GVsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
}

@vertex
fn vs_main(@location(0) position: vec3<f32>) -> GVsOut {
    var out: GVsOut;
    let world = gobject.model * vec4<f32>(position, 1.0);
    out.world = world.xyz;
    out.clip = gframe.view_proj * world;
    return out;
}

// Float bits in Rgba32Uint targets (see GBUFFER_FORMAT in src/accuracy.rs).
struct GOut {
    @location(0) position: vec4<u32>,
    @location(1) normal: vec4<u32>,
}

@fragment
fn fs_main(in: GVsOut) -> GOut {
    var n = normalize(cross(dpdx(in.world), dpdy(in.world)));
    if dot(n, gframe.eye - in.world) < 0.0 {
        n = -n;
    }
    var out: GOut;
    out.position = bitcast<vec4<u32>>(vec4<f32>(in.world, 1.0));
    out.normal = bitcast<vec4<u32>>(vec4<f32>(n, 1.0));
    return out;
}
