// dpsm exact shadow pass: one hemisphere tile at a time (viewport and scissor on the tile).
// Each triangle is pulled from the caster's buffers, bounded in the tile and drawn as one
// covering triangle; each texel keeps the triangle only if its own centre ray meets it, at the
// hit distance. Joined after projection.wgsl, exact_coverage.wgsl, vertex_pull.wgsl,
// hemisphere_params.wgsl and shadow_exact_common.wgsl.

@group(0) @binding(0) var<uniform> pass_params: DpsmHemisphereParams;

@vertex
fn vs_main(@builtin(vertex_index) vertex: u32) -> ExactVsOut {
    let out = dpsm_exact_vertex(pass_params, vertex);
    return out;
}

@fragment
fn fs_main(in: ExactVsOut) -> @builtin(frag_depth) f32 {
    return dpsm_exact_fragment(pass_params, in);
}
