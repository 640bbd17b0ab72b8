// dpsm::spot_map: the perspective spot baseline's projection, shared by its depth pass
// (dpsm::pass::spot_map) and its lookups (dpsm::spot_shadow). The map looks along the spot's
// light-space +Z with light-space +X to the right and +Y up, as a paraboloid tile does: a
// light-space point l lands at image-plane coordinates p = l.xy / l.z, and with
// t = tan(outer_angle / 2) at u = 0.5 + 0.5 p.x / t, v = 0.5 - 0.5 p.y / t. Depth is reversed
// Z with the far plane at infinity: clip.z = near, clip.w = l.z, so a texel stores near / l.z
// (1 at the near plane, towards 0 far away), cleared to 0, compared GreaterEqual. The Rust
// side is src/spot_map.rs (the culling of the same square pyramid).
#import dpsm::projection

// One spot light, as the lookups read it from the light buffer and the depth pass from its
// per-light uniform (the same record, `GpuSpotLight` in Rust).
struct DpsmSpotLight {
    // World position, metres.
    position: vec3<f32>,
    // Range, metres: nothing past it is drawn or shadowed.
    range: f32,
    // Unit quaternion (x, y, z, w) taking light-space vectors to world space.
    orientation: vec4<f32>,
    // tan(outer_angle / 2): the image plane's half-side at z = 1.
    tan_half: f32,
    // The near plane, metres.
    near: f32,
    // Map side, texels.
    map_size: f32,
    // 1 for a live light, 0 for a free slot.
    enabled: u32,
    // Depth bias and normal offset, texel footprints (0 for the texel-ray test).
    depth_bias: f32,
    normal_bias: f32,
    // PCF disk radius, texels of the map, and taps.
    pcf_radius: f32,
    pcf_taps: u32,
    // Radius of the light's sphere, metres: 0 for a point-like light, else soft shadows.
    light_radius: f32,
    // 1 for the texel-ray test (ShadowTest::TexelRay), 0 for the biased test.
    texel_ray: u32,
    _pad0: u32,
    _pad1: u32,
}

// The light-space offset of the world point `world`: R^-1 (world - position).
fn dpsm_spot_to_light(light: DpsmSpotLight, world: vec3<f32>) -> vec3<f32> {
    return dpsm_rotate_inverse(light.orientation, world - light.position);
}

// The clip position of light-space point `l`: x right, y up, w = l.z, and z = near so the
// rasterizer's depth is near / l.z (reversed Z, far plane at infinity). Nearer than the near
// plane the depth passes 1 and the point is clipped; behind the light w < 0 clips it too.
fn dpsm_spot_clip(l: vec3<f32>, tan_half: f32, near: f32) -> vec4<f32> {
    return vec4<f32>(l.x / tan_half, l.y / tan_half, near, l.z);
}

// The map coordinates (u right, v down, [0, 1] over the map) of a light-space point or
// direction `l` in front of the light (l.z > 0).
fn dpsm_spot_uv(l: vec3<f32>, tan_half: f32) -> vec2<f32> {
    let s = l.xy / (l.z * tan_half);
    return vec2<f32>(0.5 + 0.5 * s.x, 0.5 - 0.5 * s.y);
}

// The unit light-space direction through map coordinates `uv`: the inverse of dpsm_spot_uv.
fn dpsm_spot_direction(uv: vec2<f32>, tan_half: f32) -> vec3<f32> {
    let s = vec2<f32>(2.0 * uv.x - 1.0, 1.0 - 2.0 * uv.y) * tan_half;
    return normalize(vec3<f32>(s, 1.0));
}

// The unit light-space direction through the centre of texel `texel` (integer coordinates,
// (0, 0) the top-left) of a `size`-texel map.
fn dpsm_spot_texel_direction(texel: vec2<f32>, size: f32, tan_half: f32) -> vec3<f32> {
    return dpsm_spot_direction((texel + 0.5) / size, tan_half);
}

// The angular size of one texel seen along the unit light-space direction `d`, radians: a
// texel spans 2t / size of the image plane at z = 1, which lies 1 / d.z from the light, so
// across the direction to the map's centre it spans (2t / size) d.z; along it the plane
// also tilts away and it spans (2t / size) d.z^2. This is the larger of the two, as the
// cube's dpsm_cube_texel_angle is, so the footprints and the biases they scale are never
// short of a texel.
fn dpsm_spot_texel_angle(d: vec3<f32>, size: f32, tan_half: f32) -> f32 {
    return 2.0 * tan_half / size * max(d.z, 0.0);
}
