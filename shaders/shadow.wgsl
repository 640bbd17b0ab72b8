// dpsm::shadow: the shadow lookups an engine's lighting shader calls. The atlas, its sampler
// and the lights are bound where the composer puts the Shadows set (dpsm::wgsl::Composer).
#import dpsm::projection
#import dpsm::noise
#import dpsm::pcss

struct DpsmShadowLight {
    position: vec3<f32>,
    range: f32,
    orientation: vec4<f32>,
    // Per hemisphere tile: xy = atlas uv of its top-left corner, z = its side in atlas uv,
    // w = its side in texels.
    tile_front: vec4<f32>,
    tile_back: vec4<f32>,
    guard_scale: f32,
    // Biases in texel footprints at the receiver (see ShadowSettings in the Rust docs).
    depth_bias: f32,
    normal_bias: f32,
    // PCF disk radius in texels.
    pcf_radius: f32,
    pcf_taps: u32,
    // 0 for a free slot: every lookup then returns 1 (lit).
    enabled: u32,
    // 1 when exact coverage drew the tiles: every texel of the square holds its own ray's hit.
    exact: u32,
    // Radius of the light's sphere, metres: 0 for a point light, else soft shadows (PCSS).
    light_radius: f32,
    // 1 for the texel-ray test (ShadowTest::TexelRay; the biases are then 0), 0 for the biased.
    texel_ray: u32,
    // The atlas format's depth step over the range (1/65535 for 16 bits, 0 for f32).
    depth_step: f32,
    // A spot light's cone as a paraboloid radius (dpsm_spot_zoom; its one tile is the front
    // one and guard_scale is its zoomed scale); 0 for a point light.
    spot_zoom: f32,
    _pad0: u32,
}

@group(DPSM_SHADOW_GROUP) @binding(DPSM_SHADOW_BINDING0) var dpsm_atlas: texture_depth_2d;
@group(DPSM_SHADOW_GROUP) @binding(DPSM_SHADOW_BINDING1) var dpsm_atlas_sampler: sampler_comparison;
@group(DPSM_SHADOW_GROUP) @binding(DPSM_SHADOW_BINDING2) var<storage, read> dpsm_lights: array<DpsmShadowLight>;

// Where a tap at paraboloid coordinates q of hemisphere h reads: a tap that left the disk
// reads the other hemisphere along the same direction (a point light's; a spot's taps stay in
// its one tile, which its culling cone fills a filter's reach past the cone). The 2x2 footprint of the filtering
// comparison sampler must stay on written texels of the tile: with raster coverage the pass
// clips at the rim, so texels past it hold no depth and taps are kept 1.5 texels inside the
// rim; with exact coverage every texel of the tile's square holds its own ray's hit, so taps
// are only kept 1.5 texels inside the square (which a guard band puts outside the disk).
struct DpsmTapPlace {
    hemisphere: u32,
    q: vec2<f32>,
    tile: vec4<f32>,
}

fn dpsm_tap_place(light: DpsmShadowLight, h_in: u32, q_in: vec2<f32>) -> DpsmTapPlace {
    var h = h_in;
    var q = q_in;
    // A spot's tile is the whole map: its taps stay in the front tile's square.
    let spot = light.spot_zoom > 0.0;
    if !spot && dot(q, q) > 1.0 {
        h = 1u - h;
        q = dpsm_project_in(dpsm_unproject(q_in, h_in), h);
    }
    let tile = select(light.tile_front, light.tile_back, h == DPSM_BACK);
    let inset = 3.0 * light.guard_scale / tile.w;
    if light.exact == 1u || spot {
        q = clamp(q, vec2<f32>(inset - light.guard_scale), vec2<f32>(light.guard_scale - inset));
    } else {
        let limit = max(1.0 - inset, 0.0);
        let r = length(q);
        if r > limit {
            q = q * (limit / r);
        }
    }
    return DpsmTapPlace(h, q, tile);
}

// One comparison tap of the biased test at paraboloid coordinates q of hemisphere h
// against `depth_ref` (the receiver's biased distance over the range).
fn dpsm_tap(light: DpsmShadowLight, h_in: u32, q_in: vec2<f32>, depth_ref: f32) -> f32 {
    let place = dpsm_tap_place(light, h_in, q_in);
    let uv = place.tile.xy + dpsm_tile_uv(place.q, light.guard_scale) * place.tile.z;
    // A reference past the range (a normal offset or a PCF tap's plane reaching beyond it)
    // must still pass against the cleared 1.
    return textureSampleCompareLevel(dpsm_atlas, dpsm_atlas_sampler, uv, min(depth_ref, 1.0));
}

// The receiver set up for lookups: hemisphere, paraboloid coordinates, biased reference depth,
// the size of one texel in q units, and the receiver's plane in light space for PCF taps.
struct DpsmReceiver {
    q: vec2<f32>,
    hemisphere: u32,
    depth_ref: f32,
    texel_q: f32,
    // Light-space offset of the (normal-offset) receiver from the light, metres.
    local: vec3<f32>,
    // Light-space unit normal of the receiver, facing the light.
    normal: vec3<f32>,
    // Depth bias, metres.
    bias: f32,
    // |world position| + |light position|, metres: the scale of the receiver's f32 error.
    world_scale: f32,
    // One texel's footprint at the receiver, metres.
    footprint: f32,
    // 0 when the point is outside the light's range or a spot's cone (or the slot is free):
    // always lit.
    valid: u32,
}

fn dpsm_receiver(light: DpsmShadowLight, world_pos: vec3<f32>, world_normal: vec3<f32>) -> DpsmReceiver {
    var r: DpsmReceiver;
    r.valid = 0u;
    let to_light = light.position - world_pos;
    let dist0 = length(to_light);
    if light.enabled == 0u || !(dist0 < light.range) {
        return r;
    }
    let tile_texels = light.tile_front.w;
    let p0 = dpsm_project(dpsm_rotate_inverse(light.orientation, -to_light));
    // Outside a spot's cone (or behind it) the shadow term is lit: the cone's own falloff is
    // the engine's lighting.
    if light.spot_zoom > 0.0 && (p0.hemisphere != DPSM_FRONT || dot(p0.q, p0.q) > light.spot_zoom * light.spot_zoom) {
        return r;
    }
    // The texel's footprint at the receiver, metres: the biases scale with it (it halves from
    // the centre of a hemisphere to its rim).
    let footprint = dpsm_texel_angle(p0.q, tile_texels, light.guard_scale) * dist0;
    // Normal offset towards the light's side of the surface (surfaces may be two-sided); a
    // zero normal gets no offset.
    let n_len = length(world_normal);
    var n = vec3<f32>(0.0);
    if n_len > 0.0 {
        n = world_normal / n_len;
    }
    if dot(n, to_light) < 0.0 {
        n = -n;
    }
    let pos = world_pos + n * (light.normal_bias * footprint);
    let offset = pos - light.position;
    let dist = length(offset);
    let p = dpsm_project(dpsm_rotate_inverse(light.orientation, offset));
    r.q = p.q;
    r.hemisphere = p.hemisphere;
    r.bias = light.depth_bias * footprint;
    r.depth_ref = (dist - r.bias) / light.range;
    r.local = dpsm_rotate_inverse(light.orientation, offset);
    // The texel-ray test needs a plane: without a normal, the one facing the light.
    if !(n_len > 0.0) && light.texel_ray == 1u {
        n = to_light / dist0;
    }
    r.normal = dpsm_rotate_inverse(light.orientation, n);
    r.texel_q = 2.0 * light.guard_scale / tile_texels;
    r.world_scale = length(world_pos) + length(light.position);
    r.footprint = footprint;
    r.valid = 1u;
    return r;
}

// Receiver-plane depth of a PCF tap: where the tap's direction meets the receiver's tangent
// plane, so a flat receiver does not shadow itself however wide the disk. Grazing taps, whose
// intersection runs away, keep the receiver's own depth.
fn dpsm_tap_depth(light: DpsmShadowLight, r: DpsmReceiver, q: vec2<f32>) -> f32 {
    let dir = dpsm_unproject(q, r.hemisphere);
    let t = dpsm_receiver_plane_distance(r.local, r.normal, length(r.local), dir);
    return (t - r.bias) / light.range;
}

// One tap of the texel-ray test at paraboloid coordinates q of hemisphere h: each texel of the
// 2x2 footprint around q is compared along its own centre ray (dpsm_ray_reference, in
// dpsm::pcss) by a comparison at its centre, where the filter weighs that texel alone, and the
// four answers are blended with the footprint's bilinear weights, as the comparison sampler
// blends its own.
fn dpsm_tap_ray(light: DpsmShadowLight, r: DpsmReceiver, h_in: u32, q_in: vec2<f32>) -> f32 {
    let place = dpsm_tap_place(light, h_in, q_in);
    let side = place.tile.w;
    let f = dpsm_tile_uv(place.q, light.guard_scale) * side - 0.5;
    let base = floor(f);
    let w = f - base;
    var lit = vec4<f32>(1.0);
    for (var k = 0u; k < 4u; k++) {
        let texel = clamp(base + vec2<f32>(f32(k & 1u), f32(k >> 1u)), vec2<f32>(0.0), vec2<f32>(side - 1.0));
        let uv = (texel + 0.5) / side;
        let dir = dpsm_unproject(dpsm_tile_uv_to_q(uv, light.guard_scale), place.hemisphere);
        let reference = dpsm_ray_reference(r.local, r.normal, r.world_scale, r.footprint, dir, light.range, light.depth_step);
        lit[k] = textureSampleCompareLevel(dpsm_atlas, dpsm_atlas_sampler, place.tile.xy + uv * place.tile.z, min(reference, 1.0));
    }
    return mix(mix(lit.x, lit.y, w.x), mix(lit.z, lit.w, w.x), w.y);
}

// One tap of the light's test at q of hemisphere h: the texel-ray test, or the biased one
// against `depth_ref`.
fn dpsm_tap_test(light: DpsmShadowLight, r: DpsmReceiver, h: u32, q: vec2<f32>, depth_ref: f32) -> f32 {
    if light.texel_ray == 1u {
        return dpsm_tap_ray(light, r, h, q);
    }
    return dpsm_tap(light, h, q, depth_ref);
}

// Hard shadow, one tap: 1 lit, 0 shadowed (fractional along edges through the sampler's 2x2
// comparison filter). `world_pos` and `world_normal` are world space; the normal need not be
// unit length or face the light.
fn dpsm_shadow_hard(light_index: u32, world_pos: vec3<f32>, world_normal: vec3<f32>) -> f32 {
    let light = dpsm_lights[light_index];
    let r = dpsm_receiver(light, world_pos, world_normal);
    if r.valid == 0u {
        return 1.0;
    }
    return dpsm_tap_test(light, r, r.hemisphere, r.q, r.depth_ref);
}

// The golden-angle spiral point `i` of `taps` on a disk of `radius` (q units) around q0,
// turned by `turn` radians.
fn dpsm_disk_point(q0: vec2<f32>, i: u32, taps: u32, radius: f32, turn: f32) -> vec2<f32> {
    let s = dpsm_spiral(i, taps, radius, turn);
    return q0 + s.x * vec2<f32>(cos(s.y), sin(s.y));
}

// PCF over `taps` points of a disk of `radius` (q units) around the receiver, each compared
// with the receiver plane's depth along its direction.
fn dpsm_pcf_disk(light: DpsmShadowLight, r: DpsmReceiver, radius: f32, taps: u32, turn: f32) -> f32 {
    var sum = 0.0;
    for (var i = 0u; i < taps; i++) {
        let q = dpsm_disk_point(r.q, i, taps, radius, turn);
        sum += dpsm_tap_test(light, r, r.hemisphere, q, dpsm_tap_depth(light, r, q));
    }
    return sum / f32(taps);
}

// Soft shadow from a sphere of radius light.light_radius (dpsm::pcss in paraboloid
// coordinates): the blocker search over a disk of half-angle R/d around the receiver, each
// blocked tap's depth found by halving, then PCF over the penumbra's disk. The disks are
// worked in radians and turned into q units by the texel's size in both.
fn dpsm_soft_disk(light: DpsmShadowLight, r: DpsmReceiver, taps: u32, turn: f32) -> f32 {
    let d = max(length(r.local), 1e-6);
    let texel_angle = max(dpsm_texel_angle(r.q, light.tile_front.w, light.guard_scale), 1e-12);
    let q_per_radian = r.texel_q / texel_angle;
    let disks = dpsm_soft_disks(light.light_radius, light.pcf_radius, texel_angle, d, taps);
    let search = disks.search * q_per_radian;
    var found = DpsmBlockers(0.0, 0.0);
    for (var i = 0u; i < disks.search_taps; i++) {
        let q = dpsm_disk_point(r.q, i, disks.search_taps, search, turn);
        let reference = dpsm_tap_depth(light, r, q);
        let b = 1.0 - dpsm_tap_test(light, r, r.hemisphere, q, reference);
        if b > 0.0 {
            var bracket = dpsm_blocker_bracket(reference);
            for (var k = 0u; k < DPSM_BLOCKER_STEPS; k++) {
                bracket = dpsm_blocker_halve(bracket, dpsm_tap(light, r.hemisphere, q, dpsm_blocker_mid(bracket)));
            }
            found = dpsm_blockers_add(found, b, dpsm_blocker_mid(bracket));
        }
    }
    if found.blocked <= 0.0 {
        return 1.0;
    }
    let penumbra = dpsm_penumbra(found, disks, light.light_radius, light.range, d);
    return dpsm_pcf_disk(light, r, penumbra * q_per_radian, taps, turn);
}

// Filtered shadow: the light's PCF taps on a golden-angle spiral disk of the light's radius (in
// texels), turned by `rotation` in [0, 1) (e.g. dpsm_ign of the pixel); with a light radius
// (ShadowSettings::light_radius) the disk is the penumbra's (dpsm_soft_disk). Taps past the rim
// read the other hemisphere, so no seam shows.
fn dpsm_shadow_pcf(light_index: u32, world_pos: vec3<f32>, world_normal: vec3<f32>, rotation: f32) -> f32 {
    let light = dpsm_lights[light_index];
    let r = dpsm_receiver(light, world_pos, world_normal);
    if r.valid == 0u {
        return 1.0;
    }
    let taps = dpsm_pcf_taps(light.pcf_taps);
    if taps == 1u {
        return dpsm_tap_test(light, r, r.hemisphere, r.q, r.depth_ref);
    }
    let turn = dpsm_pcf_turn(rotation);
    if light.light_radius > 0.0 {
        return dpsm_soft_disk(light, r, taps, turn);
    }
    return dpsm_pcf_disk(light, r, light.pcf_radius * r.texel_q, taps, turn);
}

// Filtered shadow with the disk turned by interleaved gradient noise of `pixel` (the
// fragment's @builtin(position).xy): what a forward or deferred lighting pass calls per light.
fn dpsm_shadow(light_index: u32, world_pos: vec3<f32>, world_normal: vec3<f32>, pixel: vec2<f32>) -> f32 {
    return dpsm_shadow_pcf(light_index, world_pos, world_normal, dpsm_ign(pixel));
}
