// The per-caster uniform of the depth passes (paraboloid and cube): the model matrix, for the
// GPU-driven instanced pass the caster's first entry in its list of instance maps, and for a
// masked caster its alpha cutoff.
struct DpsmCasterParams {
    model: mat4x4<f32>,
    base: u32,
    cutoff: f32,
}

// A masked caster's alpha mask (group 2 of a raster depth pass; only the masked entry points,
// `vs_masked` and `fs_masked` or `fs_mask`, read it). Its vertex stage passes the caster's UV
// at location 4 and its cutoff at location 5, past every pass's own outputs.
@group(2) @binding(0) var dpsm_caster_mask: texture_2d<f32>;
@group(2) @binding(1) var dpsm_caster_mask_sampler: sampler;

// Discards the fragment where the mask's alpha at `at` is below `cutoff`. The level is the
// hardware's for the screen derivatives of the interpolated `uv` (the footprint of one depth
// texel, as engines' alpha-tested shadow passes read it); `at` is `uv` itself but where a pass
// moves the UV to its texel ray's hit (dpsm_paraboloid_fragment_uv), whose derivatives are
// not a footprint: across a 2 x 2 quad that straddles two triangles' shared edge they jump
// (lavapipe's instanced pass read the coarsest level there).
fn dpsm_caster_mask_discard(at: vec2<f32>, uv: vec2<f32>, cutoff: f32) {
    let alpha = textureSampleGrad(dpsm_caster_mask, dpsm_caster_mask_sampler, at, dpdx(uv), dpdy(uv)).a;
    if alpha < cutoff {
        discard;
    }
}

// The fragment stage of a masked caster in a pass that keeps the rasterizer's depth (the
// perspective cube and spot maps): the mask test and nothing else.
@fragment
fn fs_mask(@location(4) uv: vec2<f32>, @location(5) @interpolate(flat) cutoff: f32) {
    dpsm_caster_mask_discard(uv, uv, cutoff);
}
