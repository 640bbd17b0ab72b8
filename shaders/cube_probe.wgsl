// dpsm::cube_probe: cube probe sampling, the baseline of dpsm::paraboloid_probe with the same
// signature, bound where the composer puts the Probe set.
#import dpsm::probe_common
// The faces are on world axes; the hardware's seamless cube filtering joins them.

@group(DPSM_PROBE_GROUP) @binding(DPSM_PROBE_BINDING0) var<uniform> dpsm_probe: DpsmProbe;
@group(DPSM_PROBE_GROUP) @binding(DPSM_PROBE_BINDING1) var dpsm_probe_texture: texture_cube<f32>;
@group(DPSM_PROBE_GROUP) @binding(DPSM_PROBE_BINDING2) var dpsm_probe_sampler: sampler;

fn dpsm_probe_radiance(world_pos: vec3<f32>, dir: vec3<f32>, roughness: f32) -> vec3<f32> {
    let lookup = dpsm_box_parallax(dpsm_probe, world_pos, dir);
    let d = select(lookup, vec3<f32>(0.0, 0.0, 1.0), dot(lookup, lookup) == 0.0);
    let lod = dpsm_probe_lod(dpsm_probe, roughness);
    return textureSampleLevel(dpsm_probe_texture, dpsm_probe_sampler, d, lod).rgb;
}
