// dpsm reflection probe views: the vertex transform and the fragment depth of a pass that
// renders a scene into one target of a probe (a paraboloid probe's hemisphere, or a cube
// probe's face), module dpsm::probe_view. An engine calls these from its own lit shader;
// the view comes from `EnvironmentProbe::view` / `CubeProbe::view` (`GpuProbeView`).
#import dpsm::projection
#import dpsm::paraboloid_raster
#import dpsm::cube_face

const DPSM_PROBE_PARABOLOID: u32 = 0u;
const DPSM_PROBE_CUBE: u32 = 1u;

struct DpsmProbeView {
    position: vec3<f32>,
    // Distance stored as depth 1, metres: nothing farther is drawn.
    range: f32,
    // Unit quaternion (x, y, z, w) of the probe frame (paraboloid probes; identity for cubes).
    orientation: vec4<f32>,
    // DPSM_PROBE_PARABOLOID or DPSM_PROBE_CUBE.
    kind: u32,
    // The hemisphere (0 front, 1 back) or the cube face (0..6) this pass renders.
    target_index: u32,
    // Side of the target in texels, and the paraboloid tile scale s.
    size: f32,
    guard_scale: f32,
}

struct DpsmProbeVertex {
    clip: vec4<f32>,
    // For the pass's single clip distance: the hemisphere plane of a paraboloid target (the
    // rasterizer clips what lies behind it), 1 for a cube face.
    clip_distance: f32,
}

// The offset of a world point from the probe in the target's frame: the hemisphere's frame
// for a paraboloid probe, world axes for a cube probe.
fn dpsm_probe_local(view: DpsmProbeView, world: vec3<f32>) -> vec3<f32> {
    let offset = world - view.position;
    if view.kind == DPSM_PROBE_CUBE {
        return offset;
    }
    return dpsm_to_hemisphere(dpsm_rotate_inverse(view.orientation, offset), view.target_index);
}

// The vertex transform of a world point into the pass's target.
fn dpsm_probe_vertex(view: DpsmProbeView, world: vec3<f32>) -> DpsmProbeVertex {
    let local = dpsm_probe_local(view, world);
    if view.kind == DPSM_PROBE_CUBE {
        return DpsmProbeVertex(dpsm_cube_face_clip(local, view.target_index), 1.0);
    }
    return DpsmProbeVertex(dpsm_paraboloid_clip(local, view.guard_scale), local.z);
}

// The depth a fragment writes (`@builtin(frag_depth)`): radial distance / range, exact for
// both kinds (the paraboloid's through the ray-plane hit, as the shadow pass). `world` is the
// interpolated world position, `frag_xy` the fragment position. Fragment stage only.
fn dpsm_probe_depth(view: DpsmProbeView, world: vec3<f32>, frag_xy: vec2<f32>) -> f32 {
    let local = dpsm_probe_local(view, world);
    // Evaluated for both kinds so that its derivatives stay in uniform control flow.
    let exact = dpsm_paraboloid_fragment_distance(local, frag_xy, vec2<f32>(0.0), view.size, view.guard_scale);
    let dist = select(length(local), exact, view.kind == DPSM_PROBE_PARABOLOID);
    return dpsm_radial_depth(dist, view.range);
}
