// dpsm forward lighting: N point lights, Lambert + Blinn-Phong, shadows through the dpsm
// sampling functions, reflections through a probe's. Composed (benches/src/lighting.rs) with
// dpsm_shadow at group 2, either the probe sampling (group 0, bindings 2..4) with
// DPSM_HAS_ENVIRONMENT true or a stub dpsm_probe_radiance with it false, and then
// lighting_camera.wgsl (the camera pass) or lighting_probe*.wgsl (a probe pass).
#import dpsm::probe_view

struct Frame {
    view_proj: mat4x4<f32>,
    eye: vec3<f32>,
    light_count: u32,
    ambient: vec3<f32>,
    exposure: f32,
    // The view of a probe pass (unused by the camera pass).
    probe_view: DpsmProbeView,
}

struct Light {
    position: vec3<f32>,
    range: f32,
    color: vec3<f32>,
    intensity: f32,
    // A spot's world axis (unit); unused for a point light.
    direction: vec3<f32>,
    // Index into the dpsm light buffer, or 0xffffffff for an unshadowed light.
    shadow_index: u32,
    // glTF's spot falloff: clamp(cos(angle to the axis) * scale + offset, 0, 1)^2; (0, 1) for a
    // point light.
    cone_scale: f32,
    cone_offset: f32,
    _pad0: u32,
    _pad1: u32,
}

struct Object {
    model: mat4x4<f32>,
    // Inverse transpose of the model matrix (its upper 3x3 is used).
    normal_matrix: mat4x4<f32>,
    albedo: vec3<f32>,
    shininess: f32,
    // Metalness and perceptual roughness, for the reflections (ignored without a probe).
    metallic: f32,
    roughness: f32,
    // Base-colour alpha below this is a hole (an alpha-masked material); 0 for none.
    alpha_cutoff: f32,
    _pad1: u32,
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

// glTF's punctual light falloff: inverse square, windowed to zero at the range.
fn attenuation(dist: f32, range: f32) -> f32 {
    let x = dist / range;
    let window = clamp(1.0 - x * x * x * x, 0.0, 1.0);
    return window * window / max(dist * dist, 1e-4);
}

// Linear HDR radiance leaving the surface towards `eye`: the base colour (discarding where the
// material's mask cuts the surface away) and the geometric normal from screen derivatives, then
// shade_surface.
fn shade(in: LitVsOut, eye: vec3<f32>) -> vec3<f32> {
    let base = textureSample(base_color_texture, base_color_sampler, in.uv);
    if base.a < object.alpha_cutoff {
        discard;
    }
    return shade_surface(in, eye, base.rgb, cross(dpdx(in.world), dpdy(in.world)));
}

// Linear HDR radiance leaving the surface towards `eye`, given its base-colour texel `base` and
// its geometric normal `geo_normal` (any length, either side). No derivatives, so a pass may
// call it after a discard that depends on the fragment.
fn shade_surface(in: LitVsOut, eye: vec3<f32>, base: vec3<f32>, geo_normal: vec3<f32>) -> vec3<f32> {
    let albedo = object.albedo * base;
    // The geometric normal drives the shadow bias; the interpolated one the shading. Both
    // face the camera, as surfaces are two-sided.
    var geo = normalize(geo_normal);
    let view = normalize(eye - in.world);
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
        let cone = clamp(dot(-l, light.direction) * light.cone_scale + light.cone_offset, 0.0, 1.0);
        if cone <= 0.0 {
            continue;
        }
        var visibility = cone * cone;
        if light.shadow_index != 0xffffffffu {
            visibility *= dpsm_shadow(light.shadow_index, in.world, geo, in.clip.xy);
        }
        let radiance = light.color * light.intensity * attenuation(dist, light.range) * visibility;
        diffuse += radiance * ndotl;
        let h = normalize(l + view);
        specular += radiance * pow(max(dot(n, h), 0.0), object.shininess) * 0.25;
    }
    if !DPSM_HAS_ENVIRONMENT {
        // Without a probe (a probe pass is one bounce) metals shade as diffuse, so that they
        // do not go black in reflections.
        return albedo * diffuse + specular;
    }
    // The probe's prefiltered radiance along the reflected view, weighted by Schlick's
    // Fresnel with the roughness-aware grazing term; metals have no diffuse.
    let r = reflect(-view, n);
    let nv = clamp(dot(n, view), 0.0, 1.0);
    let f0 = mix(vec3<f32>(0.04), albedo, object.metallic);
    let grazing = max(vec3<f32>(1.0 - object.roughness), f0);
    let fresnel = f0 + (grazing - f0) * pow(1.0 - nv, 5.0);
    let env = dpsm_probe_radiance(in.world, r, object.roughness);
    return albedo * diffuse * (1.0 - object.metallic) + specular + fresnel * env;
}
