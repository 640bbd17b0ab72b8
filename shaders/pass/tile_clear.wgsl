// dpsm tile clear: one triangle over the whole viewport at depth 1 (z = w), drawn with depth
// compare Always before a cached update redraws a tile.
@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4<f32>(uv * 2.0 - vec2<f32>(1.0), 1.0, 1.0);
}
