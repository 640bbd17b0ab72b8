// dpsm::paraboloid_probe: paraboloid probe sampling, bound where the composer puts the Probe set.
// Layer 0 is the front hemisphere, layer 1 the back; every texel of a tile holds the radiance
// of its centre direction (past the rim, the other hemisphere's), so a bilinear footprint
// straddling the rim reads valid data and no seam shows.
#import dpsm::projection
#import dpsm::probe_common

@group(DPSM_PROBE_GROUP) @binding(DPSM_PROBE_BINDING0) var<uniform> dpsm_probe: DpsmProbe;
@group(DPSM_PROBE_GROUP) @binding(DPSM_PROBE_BINDING1) var dpsm_probe_texture: texture_2d_array<f32>;
@group(DPSM_PROBE_GROUP) @binding(DPSM_PROBE_BINDING2) var dpsm_probe_sampler: sampler;

// Prefiltered radiance arriving at `world_pos` from world direction `dir` (need not be unit)
// on a surface of perceptual roughness `roughness`, linear RGB.
fn dpsm_probe_radiance(world_pos: vec3<f32>, dir: vec3<f32>, roughness: f32) -> vec3<f32> {
    let lookup = dpsm_box_parallax(dpsm_probe, world_pos, dir);
    let p = dpsm_project(dpsm_rotate_inverse(dpsm_probe.orientation, lookup));
    let uv = dpsm_tile_uv(p.q, dpsm_probe.guard_scale);
    let lod = dpsm_probe_lod(dpsm_probe, roughness);
    return textureSampleLevel(dpsm_probe_texture, dpsm_probe_sampler, uv, p.hemisphere, lod).rgb;
}
