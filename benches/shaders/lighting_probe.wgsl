// dpsm forward lighting, a probe pass: the scene into one hemisphere or face of a reflection
// probe, through dpsm_probe_vertex (the paraboloid transform of the shadow pass, or a cube
// face), written as linear HDR with the exact radial depth. Composed after lighting.wgsl.
enable clip_distances;

struct ProbeVsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @builtin(clip_distances) clip_distances: array<f32, 1>,
}

@vertex
fn vs_probe(
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
) -> ProbeVsOut {
    var out: ProbeVsOut;
    out.uv = uv;
    let world = (object.model * vec4<f32>(position, 1.0)).xyz;
    out.world = world;
    out.normal = (object.normal_matrix * vec4<f32>(normal, 0.0)).xyz;
    let v = dpsm_probe_vertex(frame.probe_view, world);
    out.clip = v.clip;
    out.clip_distances[0] = v.clip_distance;
    return out;
}

struct ProbeFsOut {
    @location(0) color: vec4<f32>,
    @builtin(frag_depth) depth: f32,
}

@fragment
fn fs_probe(in: LitVsOut) -> ProbeFsOut {
    var out: ProbeFsOut;
    out.color = vec4<f32>(shade(in, frame.probe_view.position), 1.0);
    out.depth = dpsm_probe_depth(frame.probe_view, in.world, in.clip.xy);
    return out;
}
