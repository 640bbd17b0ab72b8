// dpsm exact instanced shadow pass: one draw per caster, an instance per (light, hemisphere)
// it reaches; the covering triangle is moved from the instance's tile into the whole-atlas
// viewport (no clip distances: the bound is clamped to the tile, the fragment discards texels
// outside it). Joined after projection.wgsl, exact_coverage.wgsl, vertex_pull.wgsl,
// hemisphere_params.wgsl and shadow_exact_common.wgsl.

struct DpsmAtlasInfo {
    size: f32,
    _pad0: f32,
    _pad1: f32,
    _pad2: f32,
}

@group(0) @binding(0) var<storage, read> maps: array<DpsmHemisphereParams>;
@group(0) @binding(1) var<uniform> atlas: DpsmAtlasInfo;

@vertex
fn vs_main(@builtin(vertex_index) vertex: u32, @builtin(instance_index) instance: u32) -> ExactVsOut {
    let m = maps[instance];
    var out = dpsm_exact_vertex(m, vertex);
    out.map = instance;
    if out.clip.x >= DPSM_EXACT_NOTHING {
        return out;
    }
    // Tile NDC to atlas NDC: texel tile_origin + uv * tile_size (w = 1).
    let k = m.tile_size / atlas.size;
    out.clip = vec4<f32>(
        out.clip.x * k + 2.0 * m.tile_origin.x / atlas.size + k - 1.0,
        out.clip.y * k + 1.0 - 2.0 * m.tile_origin.y / atlas.size - k,
        0.5,
        1.0,
    );
    return out;
}

@fragment
fn fs_main(in: ExactVsOut) -> @builtin(frag_depth) f32 {
    return dpsm_exact_fragment(maps[in.map], in);
}
