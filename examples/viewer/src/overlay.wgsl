// The viewer's atlas overlay: a window onto the shadow atlas (grey = sqrt of the stored radial
// depth, dark blue = nothing in range), with every light's tiles outlined and the selected
// light's in orange. Rendered into the overlay texture that the side panel shows.

struct Overlay {
    // Top-left atlas texel of the window, and its side in atlas texels.
    origin: vec2<f32>,
    span: f32,
    // Side of the overlay texture, pixels.
    out_size: f32,
    // Tile boxes in `boxes`.
    box_count: u32,
    // 0: the paraboloid atlas (a 2D depth texture); 1: six cube faces side by side in a 3x2
    // grid (layer = light slot * 6 + face).
    mode: u32,
    // The cube light's slot (mode 1).
    cube_slot: u32,
    _pad: u32,
}

struct TileBox {
    origin: vec2<f32>,
    size: f32,
    // 1 for the selected light's tiles.
    selected: u32,
}

@group(0) @binding(0) var atlas: texture_depth_2d;
@group(0) @binding(1) var<uniform> overlay: Overlay;
@group(0) @binding(2) var<storage, read> boxes: array<TileBox>;
@group(0) @binding(3) var cube_faces: texture_depth_2d_array;
// Nearest, comparing with less-equal: depths are read by bisection on comparisons, because
// wgpu's GL backend can neither load nor plainly sample a depth texture.
@group(0) @binding(4) var nearest: sampler_comparison;

// The stored depth at `uv` to 1/256 (8 comparisons): ample for a grey picture.
fn depth_at(uv: vec2<f32>) -> f32 {
    var lo = 0.0;
    var hi = 1.0;
    for (var i = 0; i < 8; i++) {
        let mid = 0.5 * (lo + hi);
        if textureSampleCompareLevel(atlas, nearest, uv, mid) > 0.5 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // 1 (nothing in range) stays 1.
    return select(0.5 * (lo + hi), 1.0, lo >= 1.0 - 1.0 / 256.0);
}

fn cube_depth_at(uv: vec2<f32>, layer: i32) -> f32 {
    var lo = 0.0;
    var hi = 1.0;
    for (var i = 0; i < 8; i++) {
        let mid = 0.5 * (lo + hi);
        if textureSampleCompareLevel(cube_faces, nearest, uv, layer, mid) > 0.5 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return select(0.5 * (lo + hi), 1.0, lo >= 1.0 - 1.0 / 256.0);
}

@vertex
fn vs_full(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
}

fn depth_colour(d: f32) -> vec3<f32> {
    if d >= 1.0 {
        return vec3<f32>(0.04, 0.06, 0.12);
    }
    return vec3<f32>(sqrt(max(d, 0.0)));
}

@fragment
fn fs_atlas(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let per_pixel = overlay.span / overlay.out_size;
    let a = overlay.origin + p.xy * per_pixel;
    let size = vec2<f32>(textureDimensions(atlas));
    if any(a < vec2<f32>(0.0)) || any(a >= size) {
        return vec4<f32>(0.0, 0.0, 0.0, 1.0);
    }
    var c = depth_colour(depth_at((floor(a) + 0.5) / size));
    // Outlines one and a half overlay pixels wide, whatever the zoom.
    let width = 1.5 * per_pixel;
    for (var i = 0u; i < overlay.box_count; i++) {
        let b = boxes[i];
        let lo = a - b.origin;
        let hi = b.origin + vec2<f32>(b.size) - a;
        if all(lo >= vec2<f32>(0.0)) && all(hi >= vec2<f32>(0.0)) && min(min(lo.x, lo.y), min(hi.x, hi.y)) < width {
            c = select(vec3<f32>(0.2, 0.8, 0.3), vec3<f32>(1.0, 0.55, 0.1), b.selected == 1u);
        }
    }
    return vec4<f32>(c, 1.0);
}

@fragment
fn fs_cube(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    // The window spans a 3 x 2 grid of faces, each `face` texels: +X -X +Y / -Y +Z -Z.
    let face_size = f32(textureDimensions(cube_faces).x);
    let per_pixel = overlay.span / overlay.out_size;
    let a = overlay.origin + p.xy * per_pixel;
    let cell = vec2<i32>(floor(a / face_size));
    if any(a < vec2<f32>(0.0)) || cell.x > 2 || cell.y > 1 {
        return vec4<f32>(0.0, 0.0, 0.0, 1.0);
    }
    let face = u32(cell.y * 3 + cell.x);
    let t = a - vec2<f32>(cell) * face_size;
    let layer = i32(overlay.cube_slot * 6u + face);
    var c = depth_colour(cube_depth_at((floor(t) + 0.5) / face_size, layer));
    let edge = min(min(t.x, t.y), min(face_size - t.x, face_size - t.y));
    if edge < 1.5 * per_pixel {
        c = vec3<f32>(1.0, 0.55, 0.1);
    }
    return vec4<f32>(c, 1.0);
}
