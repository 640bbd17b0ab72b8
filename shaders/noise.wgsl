// dpsm noise: interleaved gradient noise (Jimenez 2014) of a pixel position, a per-pixel
// rotation of a PCF disk in [0, 1). Shared by the paraboloid and cube shadow lookups.
fn dpsm_ign(pixel: vec2<f32>) -> f32 {
    return fract(52.9829189 * fract(dot(pixel, vec2<f32>(0.06711056, 0.00583715))));
}
