// dpsm: the per (light, hemisphere) record of the shadow passes, GpuHemisphereParams in Rust.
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

