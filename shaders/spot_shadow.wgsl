// dpsm::spot_shadow: the perspective spot baseline's lookups (SpotShadowMaps), the same
// shadow test and PCF policy as dpsm::cube_shadow, through a 2D-array view (one layer per
// light slot) bound where the composer puts the SpotShadows set. A receiver outside its
// light's map (behind the light, outside the map's square or past the range) is lit.
#import dpsm::noise
#import dpsm::pcss
#import dpsm::spot_map

@group(DPSM_SPOT_GROUP) @binding(DPSM_SPOT_BINDING0) var dpsm_spot_maps: texture_depth_2d_array;
@group(DPSM_SPOT_GROUP) @binding(DPSM_SPOT_BINDING1) var dpsm_spot_sampler: sampler_comparison;
@group(DPSM_SPOT_GROUP) @binding(DPSM_SPOT_BINDING2) var<storage, read> dpsm_spot_lights: array<DpsmSpotLight>;

// Everything in the light's frame (light space), lengths in metres.
struct DpsmSpotReceiver {
    // Offset of the (normal-offset) receiver from the light, its distance and unit direction.
    local: vec3<f32>,
    dist: f32,
    dir: vec3<f32>,
    // The biased reference depth: radial distance over range.
    depth_ref: f32,
    // Unit receiver normal turned to the light (0 without one in the biased test).
    normal: vec3<f32>,
    // Depth bias, metres.
    bias: f32,
    // Angular size of one texel at the receiver, radians (dpsm_spot_texel_angle).
    texel_angle: f32,
    // |world position| + |light position|, metres: the scale of the receiver's f32 error.
    world_scale: f32,
    // One texel's footprint at the receiver, metres.
    footprint: f32,
    valid: u32,
}

// Whether light-space point `l` lies in front of the light inside the map's square pyramid.
fn dpsm_spot_in_map(l: vec3<f32>, tan_half: f32) -> bool {
    let side = l.z * tan_half;
    return l.z > 0.0 && abs(l.x) <= side && abs(l.y) <= side;
}

fn dpsm_spot_receiver(light: DpsmSpotLight, world_pos: vec3<f32>, world_normal: vec3<f32>) -> DpsmSpotReceiver {
    var r: DpsmSpotReceiver;
    r.valid = 0u;
    let l0 = dpsm_spot_to_light(light, world_pos);
    let dist0 = length(l0);
    if light.enabled == 0u || !(dist0 < light.range) || !(dist0 > 0.0) || !dpsm_spot_in_map(l0, light.tan_half) {
        return r;
    }
    let dir0 = l0 / dist0;
    let footprint0 = dpsm_spot_texel_angle(dir0, light.map_size, light.tan_half) * dist0;
    let wn = dpsm_rotate_inverse(light.orientation, world_normal);
    let n_len = length(wn);
    var n = vec3<f32>(0.0);
    if n_len > 0.0 {
        n = wn / n_len;
    }
    // Turned to face the light, which lies at -l0 from the receiver.
    if dot(n, l0) > 0.0 {
        n = -n;
    }
    r.local = l0 + n * (light.normal_bias * footprint0);
    // An offset that carries the receiver behind the light leaves it lit.
    if !(r.local.z > 0.0) {
        return r;
    }
    r.dist = length(r.local);
    r.dir = r.local / r.dist;
    // The texel-ray test needs a plane: without a normal, the one facing the light.
    if !(n_len > 0.0) && light.texel_ray == 1u {
        n = -dir0;
    }
    r.normal = n;
    r.world_scale = length(world_pos) + length(light.position);
    r.footprint = footprint0;
    r.texel_angle = dpsm_spot_texel_angle(r.dir, light.map_size, light.tan_half);
    r.bias = light.depth_bias * footprint0;
    r.depth_ref = (r.dist - r.bias) / light.range;
    r.valid = 1u;
    return r;
}

// One comparison at map coordinates `uv` along a unit direction whose light-space z is `dz`,
// against the radial reference `depth_ref` (distance over range), turned into the map's
// near / z: 1 lit, 0 shadowed. Nearer than the near plane the reference is 1, which nothing
// drawn exceeds; references past the range are cut to it (the map holds nothing there that
// a receiver in range could be behind).
fn dpsm_spot_tap_at(light: DpsmSpotLight, index: u32, uv: vec2<f32>, dz: f32, depth_ref: f32) -> f32 {
    let z = clamp(depth_ref, 0.0, 1.0) * light.range * dz;
    let reference = light.near / max(z, light.near);
    return textureSampleCompareLevel(dpsm_spot_maps, dpsm_spot_sampler, uv, index, reference);
}

// One comparison tap along the unit light-space direction `dir` (in front of the light).
fn dpsm_spot_tap(light: DpsmSpotLight, index: u32, dir: vec3<f32>, depth_ref: f32) -> f32 {
    let d = vec3<f32>(dir.xy, max(dir.z, 1e-6));
    return dpsm_spot_tap_at(light, index, dpsm_spot_uv(d, light.tan_half), d.z, depth_ref);
}

// One tap of the texel-ray test along `dir` (unit): each texel of the 2x2 footprint around
// dir is compared along its own centre ray (dpsm_ray_reference) at its centre, so the filter
// weighs it alone, and the answers are blended bilinearly, as dpsm_cube_tap_ray does. The
// footprint is clamped at the map's edges, as the sampler clamps.
fn dpsm_spot_tap_ray(light: DpsmSpotLight, index: u32, r: DpsmSpotReceiver, dir: vec3<f32>) -> f32 {
    let side = light.map_size;
    let d0 = vec3<f32>(dir.xy, max(dir.z, 1e-6));
    let f = dpsm_spot_uv(d0, light.tan_half) * side - 0.5;
    let base = floor(f);
    let w = f - base;
    var lit = vec4<f32>(1.0);
    for (var k = 0u; k < 4u; k++) {
        let texel = clamp(base + vec2<f32>(f32(k & 1u), f32(k >> 1u)), vec2<f32>(0.0), vec2<f32>(side - 1.0));
        let uv = (texel + 0.5) / side;
        let d = dpsm_spot_direction(uv, light.tan_half);
        // The maps are Depth32Float: no format step, only f32's relative error.
        let reference = dpsm_ray_reference(r.local, r.normal, r.world_scale, r.footprint, d, light.range, 0.0);
        lit[k] = dpsm_spot_tap_at(light, index, uv, d.z, reference);
    }
    return mix(mix(lit.x, lit.y, w.x), mix(lit.z, lit.w, w.x), w.y);
}

// One tap of the light's test along `dir`: the texel-ray test, or the biased one against
// `depth_ref`.
fn dpsm_spot_tap_test(light: DpsmSpotLight, index: u32, r: DpsmSpotReceiver, dir: vec3<f32>, depth_ref: f32) -> f32 {
    if light.texel_ray == 1u {
        return dpsm_spot_tap_ray(light, index, r, dir);
    }
    return dpsm_spot_tap(light, index, dir, depth_ref);
}

// Hard shadow, one tap: 1 lit, 0 shadowed.
fn dpsm_spot_shadow_hard(index: u32, world_pos: vec3<f32>, world_normal: vec3<f32>) -> f32 {
    let light = dpsm_spot_lights[index];
    let r = dpsm_spot_receiver(light, world_pos, world_normal);
    if r.valid == 0u {
        return 1.0;
    }
    return dpsm_spot_tap_test(light, index, r, r.dir, r.depth_ref);
}

// The receiver plane's depth along `dir` (normalized, biased), as in the cube's lookups.
fn dpsm_spot_tap_depth(light: DpsmSpotLight, r: DpsmSpotReceiver, dir: vec3<f32>) -> f32 {
    return (dpsm_receiver_plane_distance(r.local, r.normal, r.dist, dir) - r.bias) / light.range;
}

// Tap `i` of `taps` on a golden-angle disk of `radius` texels of the map round the receiver's
// image, turned by `turn`: the unit light-space direction through it. The disk lies in the
// image plane, so it is round in the map's texels, as the paraboloid's disk is in its tile's.
fn dpsm_spot_disk_dir(light: DpsmSpotLight, r: DpsmSpotReceiver, i: u32, taps: u32, radius: f32, turn: f32) -> vec3<f32> {
    let texel = 2.0 * light.tan_half / light.map_size;
    let s = dpsm_spiral(i, taps, radius * texel, turn);
    let p = r.dir.xy / r.dir.z + s.x * vec2<f32>(cos(s.y), sin(s.y));
    return normalize(vec3<f32>(p, 1.0));
}

// PCF over a disk of `radius` texels round the receiver's image.
fn dpsm_spot_pcf_disk(index: u32, light: DpsmSpotLight, r: DpsmSpotReceiver, radius: f32, taps: u32, turn: f32) -> f32 {
    var sum = 0.0;
    for (var i = 0u; i < taps; i++) {
        let dir = dpsm_spot_disk_dir(light, r, i, taps, radius, turn);
        sum += dpsm_spot_tap_test(light, index, r, dir, dpsm_spot_tap_depth(light, r, dir));
    }
    return sum / f32(taps);
}

// The spot's twin of dpsm_cube_soft_disk: the same blocker search and penumbra (dpsm::pcss,
// in radians from the light), each disk turned into texels of the map at the receiver
// (radians over the receiver's texel angle).
fn dpsm_spot_soft_disk(index: u32, light: DpsmSpotLight, r: DpsmSpotReceiver, taps: u32, turn: f32) -> f32 {
    let d = max(r.dist, 1e-6);
    let per_texel = max(r.texel_angle, 1e-12);
    let disks = dpsm_soft_disks(light.light_radius, light.pcf_radius, per_texel, d, taps);
    var found = DpsmBlockers(0.0, 0.0);
    for (var i = 0u; i < disks.search_taps; i++) {
        let dir = dpsm_spot_disk_dir(light, r, i, disks.search_taps, disks.search / per_texel, turn);
        let reference = dpsm_spot_tap_depth(light, r, dir);
        let b = 1.0 - dpsm_spot_tap_test(light, index, r, dir, reference);
        if b > 0.0 {
            var bracket = dpsm_blocker_bracket(reference);
            for (var k = 0u; k < DPSM_BLOCKER_STEPS; k++) {
                bracket = dpsm_blocker_halve(bracket, dpsm_spot_tap(light, index, dir, dpsm_blocker_mid(bracket)));
            }
            found = dpsm_blockers_add(found, b, dpsm_blocker_mid(bracket));
        }
    }
    if found.blocked <= 0.0 {
        return 1.0;
    }
    let penumbra = dpsm_penumbra(found, disks, light.light_radius, light.range, d);
    return dpsm_spot_pcf_disk(index, light, r, penumbra / per_texel, taps, turn);
}

// Filtered shadow: the light's PCF taps on a golden-angle disk of its radius (texels of the
// map) round the receiver's image, each compared with the receiver plane's depth along it;
// with a light radius, the penumbra's disk (dpsm_spot_soft_disk).
fn dpsm_spot_shadow_pcf(index: u32, world_pos: vec3<f32>, world_normal: vec3<f32>, rotation: f32) -> f32 {
    let light = dpsm_spot_lights[index];
    let r = dpsm_spot_receiver(light, world_pos, world_normal);
    if r.valid == 0u {
        return 1.0;
    }
    let taps = dpsm_pcf_taps(light.pcf_taps);
    if taps == 1u {
        return dpsm_spot_tap_test(light, index, r, r.dir, r.depth_ref);
    }
    let turn = dpsm_pcf_turn(rotation);
    if light.light_radius > 0.0 {
        return dpsm_spot_soft_disk(index, light, r, taps, turn);
    }
    return dpsm_spot_pcf_disk(index, light, r, light.pcf_radius, taps, turn);
}

// Filtered shadow with the disk turned by interleaved gradient noise of `pixel` (the
// fragment's @builtin(position).xy), the spot's twin of dpsm_cube_shadow.
fn dpsm_spot_shadow(index: u32, world_pos: vec3<f32>, world_normal: vec3<f32>, pixel: vec2<f32>) -> f32 {
    return dpsm_spot_shadow_pcf(index, world_pos, world_normal, dpsm_ign(pixel));
}
