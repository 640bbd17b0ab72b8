// The viewer's last pass: the finished frame (an sRGB texture, read as linear values) copied
// onto the window's surface. fs_blit for an sRGB surface, which encodes on store; fs_blit_encode
// for a linear one, encoding here.

@group(0) @binding(0) var frame: texture_2d<f32>;

@vertex
fn vs_full(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
}

@fragment
fn fs_blit(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    return textureLoad(frame, vec2<i32>(floor(p.xy)), 0);
}

fn encode(c: f32) -> f32 {
    return select(1.055 * pow(c, 1.0 / 2.4) - 0.055, c * 12.92, c <= 0.0031308);
}

@fragment
fn fs_blit_encode(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let c = textureLoad(frame, vec2<i32>(floor(p.xy)), 0);
    return vec4<f32>(encode(c.r), encode(c.g), encode(c.b), c.a);
}
