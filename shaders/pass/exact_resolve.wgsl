// dpsm exact coverage, resolve: writes what the setup's direct tests kept in the texel buffer
// (shaders/pass/exact_setup.wgsl) into the atlas, one quad per redrawn tile. fs_replace (depth
// compare Always) stands in for the tile's clear: a texel no direct test hit gets depth 1.
// fs_merge (depth compare Less) adds the hits of a later batch's setup to what the atlas
// already holds, and leaves the rest.

struct ResolveTileIn {
    // The tile's corners in atlas clip space: (left, bottom, right, top).
    @location(0) clip: vec4<f32>,
    // The tile's top-left texel, its side (texels) and where its texels start in the buffer.
    @location(1) tile: vec4<u32>,
}

struct ResolveOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) @interpolate(flat) tile: vec4<u32>,
}

// Per texel of the update's tiles, tile by tile in rows: 0 or the inverted bits of a depth.
@group(0) @binding(0) var<storage, read> texels: array<u32>;

@vertex
fn vs_main(@builtin(vertex_index) corner: u32, t: ResolveTileIn) -> ResolveOut {
    var out: ResolveOut;
    // A four-vertex strip over the tile.
    let p = vec2<f32>(select(t.clip.x, t.clip.z, (corner & 1u) == 1u), select(t.clip.y, t.clip.w, corner >= 2u));
    out.clip = vec4<f32>(p, 0.5, 1.0);
    out.tile = t.tile;
    return out;
}

// The buffer entry of the fragment's texel.
fn entry(in: ResolveOut) -> u32 {
    let local = vec2<u32>(in.clip.xy) - in.tile.xy;
    return texels[in.tile.w + local.y * in.tile.z + local.x];
}

@fragment
fn fs_replace(in: ResolveOut) -> @builtin(frag_depth) f32 {
    let v = entry(in);
    if v == 0u {
        return 1.0;
    }
    return bitcast<f32>(~v);
}

@fragment
fn fs_merge(in: ResolveOut) -> @builtin(frag_depth) f32 {
    let v = entry(in);
    if v == 0u {
        discard;
    }
    return bitcast<f32>(~v);
}
