// dpsm forward lighting, the camera pass: composed after lighting.wgsl.

@vertex
fn vs_main(
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
) -> LitVsOut {
    var out: LitVsOut;
    out.uv = uv;
    let world = object.model * vec4<f32>(position, 1.0);
    out.world = world.xyz;
    out.normal = (object.normal_matrix * vec4<f32>(normal, 0.0)).xyz;
    out.clip = frame.view_proj * world;
    return out;
}

@fragment
fn fs_main(in: LitVsOut) -> @location(0) vec4<f32> {
    let hdr = shade(in, frame.eye);
    // Exponential tone map into the sRGB target.
    let mapped = vec3<f32>(1.0) - exp(-hdr * frame.exposure);
    return vec4<f32>(mapped, 1.0);
}
