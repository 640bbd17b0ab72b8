// dpsm cubemap baseline pass: depth-only rendering of casters into a light's cube faces. Its
// vertex stage is dpsm::pass::cube_face or dpsm::pass::cube_multiview. The radial cube's
// fs_main stores the same radial distance / range as the paraboloid tiles; the perspective
// cube (near > 0) has no fragment stage and keeps the rasterizer's reversed-Z depth, near / z.
#import dpsm::cube_face
#import dpsm::caster

struct DpsmCubeFace {
    light_position: vec3<f32>,
    range: f32,
    // 0..6: +X, -X, +Y, -Y, +Z, -Z (the cube-map layer order).
    face: u32,
    // The perspective cube's near plane, metres; 0 for the radial cube.
    near: f32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> face_params: DpsmCubeFace;
@group(1) @binding(0) var<uniform> caster: DpsmCasterParams;

struct CubeVsOut {
    @builtin(position) clip: vec4<f32>,
    // World offset from the light: interpolated perspective-correctly it is the point of the
    // triangle seen through the texel, so its length is the exact radial distance.
    @location(0) local: vec3<f32>,
}

// The vertex transform into face `face`; the entry point (one face per pass, or all six
// through multiview) is the module that imports this one.
fn dpsm_cube_vertex(position: vec4<f32>, face: u32) -> CubeVsOut {
    let world = (caster.model * vec4<f32>(position.xyz, 1.0)).xyz;
    let local = world - face_params.light_position;
    var out: CubeVsOut;
    out.clip = dpsm_cube_face_clip(local, face);
    if face_params.near > 0.0 {
        // Reversed Z, far plane at infinity: depth near / w, w the distance along the face's
        // axis; nearer than the near plane it is past 1 and clipped.
        out.clip.z = face_params.near;
    }
    out.local = local;
    return out;
}

@fragment
fn fs_main(@location(0) local: vec3<f32>) -> @builtin(frag_depth) f32 {
    return clamp(length(local) / face_params.range, 0.0, 1.0);
}

// A masked caster (dpsm::caster): the vertex entry points' masked twins pass its UV and cutoff
// on; the radial cube tests the mask before the same depth, the perspective cube runs fs_mask.
struct CubeMaskedVsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) local: vec3<f32>,
    @location(4) uv: vec2<f32>,
    @location(5) @interpolate(flat) cutoff: f32,
}

fn dpsm_cube_masked(o: CubeVsOut, uv: vec2<f32>) -> CubeMaskedVsOut {
    return CubeMaskedVsOut(o.clip, o.local, uv, caster.cutoff);
}

@fragment
fn fs_masked(
    @location(0) local: vec3<f32>,
    @location(4) uv: vec2<f32>,
    @location(5) @interpolate(flat) cutoff: f32,
) -> @builtin(frag_depth) f32 {
    dpsm_caster_mask_discard(uv, uv, cutoff);
    return clamp(length(local) / face_params.range, 0.0, 1.0);
}
