// dpsm: the per (light, hemisphere) record of the shadow passes, GpuHemisphereParams in Rust,
// and the culling test of a caster's bounding sphere against a map.
#import dpsm::projection

struct DpsmHemisphereParams {
    light_position: vec3<f32>,
    range: f32,
    orientation: vec4<f32>,
    // Top-left texel of the tile in the atlas, and its side, in texels.
    tile_origin: vec2<f32>,
    tile_size: f32,
    guard_scale: f32,
    hemisphere: u32,
    // Where the map's entries start in the exact setup's texel buffer, or 0xffffffff where it
    // has none (the exact record path only; src/exact/resolve.rs).
    texel_base: u32,
    // Cosine and sine of the half-angle of the cone the map's casters are culled against:
    // (0, 1), the hemisphere, for a point light (cull_cone in src/hemisphere.rs).
    cone_cos: f32,
    cone_sin: f32,
}

// Whether a bounding sphere (world centre, radius; radius < 0 for an unbounded caster) can
// reach map m: within the range and not wholly outside its culling cone (for a point light's
// hemisphere, not wholly behind its plane). The twin of `reaches` in src/hemisphere.rs; the
// GPU culling pass and the GPU-driven exact setup share it.
fn dpsm_map_reaches(center: vec3<f32>, radius: f32, m: DpsmHemisphereParams) -> bool {
    if radius < 0.0 {
        return true;
    }
    let local = dpsm_to_hemisphere(dpsm_rotate_inverse(m.orientation, center - m.light_position), m.hemisphere);
    let lateral = length(local.xy);
    return length(local) - radius < m.range && lateral * m.cone_cos - local.z * m.cone_sin <= radius;
}
