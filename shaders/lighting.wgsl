// dpsm forward lighting: N point lights, Lambert + Blinn-Phong, shadows through the dpsm
// sampling functions (joined after ShadowMaps::wgsl(2), so group 2 is the shadow atlas).

struct Frame {
    view_proj: mat4x4<f32>,
    eye: vec3<f32>,
    light_count: u32,
    ambient: vec3<f32>,
    exposure: f32,
}

struct Light {
    position: vec3<f32>,
    range: f32,
    color: vec3<f32>,
    intensity: f32,
    // Index into the dpsm light buffer, or 0xffffffff for an unshadowed light.
    shadow_index: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

struct Object {
    model: mat4x4<f32>,
    // Inverse transpose of the model matrix (its upper 3x3 is used).
    normal_matrix: mat4x4<f32>,
    albedo: vec3<f32>,
    shininess: f32,
}

@group(0) @binding(0) var<uniform> frame: Frame;
@group(0) @binding(1) var<storage, read> lights: array<Light>;
@group(1) @binding(0) var<uniform> object: Object;
// The draw's base-colour texture (sRGB, so sampled in linear), white when it has none.
@group(3) @binding(0) var base_color_texture: texture_2d<f32>;
@group(3) @binding(1) var base_color_sampler: sampler;

struct LitVsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
}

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

// glTF's punctual light falloff: inverse square, windowed to zero at the range.
fn attenuation(dist: f32, range: f32) -> f32 {
    let x = dist / range;
    let window = clamp(1.0 - x * x * x * x, 0.0, 1.0);
    return window * window / max(dist * dist, 1e-4);
}

@fragment
fn fs_main(in: LitVsOut) -> @location(0) vec4<f32> {
    let albedo = object.albedo * textureSample(base_color_texture, base_color_sampler, in.uv).rgb;
    // The geometric normal (from screen derivatives) drives the shadow bias; the interpolated
    // one the shading. Both face the camera, as surfaces are two-sided.
    var geo = normalize(cross(dpdx(in.world), dpdy(in.world)));
    let view = normalize(frame.eye - in.world);
    if dot(geo, view) < 0.0 {
        geo = -geo;
    }
    var n = normalize(in.normal);
    if dot(n, geo) < 0.0 {
        n = -n;
    }
    var diffuse = frame.ambient;
    var specular = vec3<f32>(0.0);
    for (var i = 0u; i < frame.light_count; i++) {
        let light = lights[i];
        let to_light = light.position - in.world;
        let dist = length(to_light);
        if dist >= light.range {
            continue;
        }
        let l = to_light / dist;
        let ndotl = dot(n, l);
        if ndotl <= 0.0 || dot(geo, l) <= 0.0 {
            continue;
        }
        var visibility = 1.0;
        if light.shadow_index != 0xffffffffu {
            visibility = dpsm_shadow(light.shadow_index, in.world, geo, in.clip.xy);
        }
        let radiance = light.color * light.intensity * attenuation(dist, light.range) * visibility;
        diffuse += radiance * ndotl;
        let h = normalize(l + view);
        specular += radiance * pow(max(dot(n, h), 0.0), object.shininess) * 0.25;
    }
    let hdr = albedo * diffuse + specular;
    // Exponential tone map into the sRGB target.
    let mapped = vec3<f32>(1.0) - exp(-hdr * frame.exposure);
    return vec4<f32>(mapped, 1.0);
}
