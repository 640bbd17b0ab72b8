// dpsm probe sampling, common to both probe kinds: the probe uniform, box parallax and the
// roughness-to-mip mapping. The twins in Rust are in `dpsm::reflection`.

struct DpsmProbe {
    position: vec3<f32>,
    // Mip of roughness 1: the prefiltered levels minus one.
    max_lod: f32,
    orientation: vec4<f32>,
    box_min: vec3<f32>,
    guard_scale: f32,
    box_max: vec3<f32>,
    // 1: reflections are box-projected against [box_min, box_max].
    parallax: u32,
}

// Box-projected lookup direction: the reflected ray from `world_pos` along `dir` leaves the
// box at some point; the probe is looked up in the direction of that point from the probe.
// A point on the box's faces counts as inside (a floor or wall that is the box itself), within
// 1e-4 of the box's largest side, and is clamped into it. `dir` unchanged when parallax is off,
// the point is outside the box, or dir is zero.
fn dpsm_box_parallax(probe: DpsmProbe, world_pos: vec3<f32>, dir: vec3<f32>) -> vec3<f32> {
    let size = probe.box_max - probe.box_min;
    let eps = vec3<f32>(1e-4 * max(size.x, max(size.y, size.z)));
    let inside = all(world_pos >= probe.box_min - eps) && all(world_pos <= probe.box_max + eps);
    if probe.parallax == 0u || !inside || dot(dir, dir) == 0.0 {
        return dir;
    }
    let p = clamp(world_pos, probe.box_min, probe.box_max);
    // Exit distance along each axis (a huge one for an axis the ray does not move along).
    let big = vec3<f32>(3.0e38);
    let safe = select(dir, vec3<f32>(1.0), dir == vec3<f32>(0.0));
    let t_max = (probe.box_max - p) / safe;
    let t_min = (probe.box_min - p) / safe;
    let t = select(max(t_max, t_min), big, dir == vec3<f32>(0.0));
    let exit = min(t.x, min(t.y, t.z));
    return p + dir * exit - probe.position;
}

// Perceptual roughness in [0, 1] to the mip holding its prefiltered radiance: linear,
// level m was filtered for roughness m / max_lod (GGX alpha = roughness^2).
fn dpsm_probe_lod(probe: DpsmProbe, roughness: f32) -> f32 {
    return clamp(roughness, 0.0, 1.0) * probe.max_lod;
}
