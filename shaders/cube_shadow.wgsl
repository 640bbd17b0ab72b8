// dpsm::cube_shadow: the cubemap baseline's lookups, the same shadow test and PCF policy as
// dpsm::shadow, through a cube-array view bound where the composer puts the CubeShadows set.
#import dpsm::noise
#import dpsm::pcss
#import dpsm::cube_face

struct DpsmCubeLight {
    position: vec3<f32>,
    range: f32,
    depth_bias: f32,
    normal_bias: f32,
    pcf_radius: f32,
    pcf_taps: u32,
    // Face side in texels.
    face_size: f32,
    enabled: u32,
    // Radius of the light's sphere, metres: 0 for a point light, else soft shadows (PCSS).
    light_radius: f32,
    // The perspective cube's near plane, metres (faces store near / z, z along the face's
    // axis, compared GreaterEqual); 0 for the radial cube (radial distance / range, LessEqual).
    near: f32,
    // 1 for the texel-ray test (ShadowTest::TexelRay; the biases are then 0), 0 for the biased.
    texel_ray: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(DPSM_CUBE_GROUP) @binding(DPSM_CUBE_BINDING0) var dpsm_cube_atlas: texture_depth_cube_array;
@group(DPSM_CUBE_GROUP) @binding(DPSM_CUBE_BINDING1) var dpsm_cube_sampler: sampler_comparison;
@group(DPSM_CUBE_GROUP) @binding(DPSM_CUBE_BINDING2) var<storage, read> dpsm_cube_lights: array<DpsmCubeLight>;

struct DpsmCubeReceiver {
    // Unit direction from the light (world), distance and biased reference depth.
    dir: vec3<f32>,
    dist: f32,
    depth_ref: f32,
    // Receiver plane (offset from the light and unit normal facing the light), bias in metres.
    local: vec3<f32>,
    normal: vec3<f32>,
    bias: f32,
    // Angular size of one texel at the receiver, radians.
    texel_angle: f32,
    // |world position| + |light position|, metres: the scale of the receiver's f32 error.
    world_scale: f32,
    // One texel's footprint at the receiver, metres.
    footprint: f32,
    valid: u32,
}

// The tangential angular size of a cube texel seen along unit direction d: 2/N at a face
// centre times the cosine to the face axis. (Its radial size shrinks by the cosine squared, so
// towards the corners this footprint, and the biases it scales, run up to sqrt(3) generous.)
fn dpsm_cube_texel_angle(d: vec3<f32>, face_size: f32) -> f32 {
    let a = abs(d);
    return 2.0 / face_size * max(a.x, max(a.y, a.z));
}

fn dpsm_cube_receiver(light: DpsmCubeLight, world_pos: vec3<f32>, world_normal: vec3<f32>) -> DpsmCubeReceiver {
    var r: DpsmCubeReceiver;
    r.valid = 0u;
    let to_light = light.position - world_pos;
    let dist0 = length(to_light);
    if light.enabled == 0u || !(dist0 < light.range) || !(dist0 > 0.0) {
        return r;
    }
    let footprint0 = dpsm_cube_texel_angle(-to_light / dist0, light.face_size) * dist0;
    let n_len = length(world_normal);
    var n = vec3<f32>(0.0);
    if n_len > 0.0 {
        n = world_normal / n_len;
    }
    if dot(n, to_light) < 0.0 {
        n = -n;
    }
    r.local = world_pos + n * (light.normal_bias * footprint0) - light.position;
    r.dist = length(r.local);
    r.dir = r.local / r.dist;
    // The texel-ray test needs a plane: without a normal, the one facing the light.
    if !(n_len > 0.0) && light.texel_ray == 1u {
        n = to_light / dist0;
    }
    r.normal = n;
    r.world_scale = length(world_pos) + length(light.position);
    r.footprint = footprint0;
    r.texel_angle = dpsm_cube_texel_angle(r.dir, light.face_size);
    r.bias = light.depth_bias * footprint0;
    r.depth_ref = (r.dist - r.bias) / light.range;
    r.valid = 1u;
    return r;
}

// One comparison tap along `dir` (unit) against the reference `depth_ref`, a radial distance
// over the range: 1 lit, 0 shadowed.
fn dpsm_cube_tap(light: DpsmCubeLight, index: u32, dir: vec3<f32>, depth_ref: f32) -> f32 {
    // References past the range still pass against the cleared 1 (or 0).
    var reference = min(depth_ref, 1.0);
    if light.near > 0.0 {
        // The perspective cube: the same point's distance along the face's axis (the largest
        // component of dir picks the face), as the reversed-Z depth near / z. Nearer than the
        // near plane it is 1, which nothing drawn exceeds.
        let a = abs(dir);
        let z = max(reference, 0.0) * light.range * max(a.x, max(a.y, a.z));
        reference = light.near / max(z, light.near);
    }
    return textureSampleCompareLevel(dpsm_cube_atlas, dpsm_cube_sampler, dir, index, reference);
}

// One tap of the texel-ray test along `dir` (unit): each texel of the face's 2x2 footprint
// around dir is compared along its own centre ray (dpsm_ray_reference), sampled at that
// centre so the filter weighs it alone, and the answers are blended bilinearly, as in
// dpsm_tap_ray. The footprint stays on dir's face (clamped at its edges, where the hardware's
// seamless filter would reach across).
fn dpsm_cube_tap_ray(light: DpsmCubeLight, index: u32, r: DpsmCubeReceiver, dir: vec3<f32>) -> f32 {
    let at = dpsm_cube_face_of(dir);
    let side = light.face_size;
    let f = (at.st * 0.5 + 0.5) * side - 0.5;
    let base = floor(f);
    let w = f - base;
    var lit = vec4<f32>(1.0);
    for (var k = 0u; k < 4u; k++) {
        let texel = clamp(base + vec2<f32>(f32(k & 1u), f32(k >> 1u)), vec2<f32>(0.0), vec2<f32>(side - 1.0));
        let d = dpsm_cube_face_direction(at.face, (texel + 0.5) / side * 2.0 - 1.0);
        // The faces are Depth32Float: no format step, only f32's relative error.
        let reference = dpsm_ray_reference(r.local, r.normal, r.world_scale, r.footprint, d, light.range, 0.0);
        lit[k] = dpsm_cube_tap(light, index, d, reference);
    }
    return mix(mix(lit.x, lit.y, w.x), mix(lit.z, lit.w, w.x), w.y);
}

// One tap of the light's test along `dir`: the texel-ray test, or the biased one against
// `depth_ref`.
fn dpsm_cube_tap_test(light: DpsmCubeLight, index: u32, r: DpsmCubeReceiver, dir: vec3<f32>, depth_ref: f32) -> f32 {
    if light.texel_ray == 1u {
        return dpsm_cube_tap_ray(light, index, r, dir);
    }
    return dpsm_cube_tap(light, index, dir, depth_ref);
}

// Hard shadow, one tap: 1 lit, 0 shadowed.
fn dpsm_cube_shadow_hard(index: u32, world_pos: vec3<f32>, world_normal: vec3<f32>) -> f32 {
    let light = dpsm_cube_lights[index];
    let r = dpsm_cube_receiver(light, world_pos, world_normal);
    if r.valid == 0u {
        return 1.0;
    }
    return dpsm_cube_tap_test(light, index, r, r.dir, r.depth_ref);
}

// The receiver plane's depth along `dir` (normalized, biased), as in the paraboloid path.
fn dpsm_cube_tap_depth(light: DpsmCubeLight, r: DpsmCubeReceiver, dir: vec3<f32>) -> f32 {
    return (dpsm_receiver_plane_distance(r.local, r.normal, r.dist, dir) - r.bias) / light.range;
}

// An orthonormal basis across unit direction `d` (Duff et al. 2017), as columns.
fn dpsm_cube_basis(d: vec3<f32>) -> mat2x3<f32> {
    let s = select(-1.0, 1.0, d.z >= 0.0);
    let a = -1.0 / (s + d.z);
    let b = d.x * d.y * a;
    return mat2x3<f32>(
        vec3<f32>(1.0 + s * d.x * d.x * a, s * b, -s * d.x),
        vec3<f32>(b, s + d.y * d.y * a, -d.y),
    );
}

// Tap `i` of `taps` on a golden-angle disk of `radius` radians across the receiver direction.
fn dpsm_cube_disk_dir(r: DpsmCubeReceiver, basis: mat2x3<f32>, i: u32, taps: u32, radius: f32, turn: f32) -> vec3<f32> {
    let s = dpsm_spiral(i, taps, radius, turn);
    return normalize(r.dir + s.x * (cos(s.y) * basis[0] + sin(s.y) * basis[1]));
}

// PCF over a disk of `radius` radians across the receiver direction.
fn dpsm_cube_pcf_disk(index: u32, light: DpsmCubeLight, r: DpsmCubeReceiver, radius: f32, taps: u32, turn: f32) -> f32 {
    let basis = dpsm_cube_basis(r.dir);
    var sum = 0.0;
    for (var i = 0u; i < taps; i++) {
        let dir = dpsm_cube_disk_dir(r, basis, i, taps, radius, turn);
        sum += dpsm_cube_tap_test(light, index, r, dir, dpsm_cube_tap_depth(light, r, dir));
    }
    return sum / f32(taps);
}

// The cube's twin of dpsm_soft_disk (dpsm::pcss across the receiver direction): the same
// blocker search and penumbra, its disks already in radians.
fn dpsm_cube_soft_disk(index: u32, light: DpsmCubeLight, r: DpsmCubeReceiver, taps: u32, turn: f32) -> f32 {
    let d = max(r.dist, 1e-6);
    let disks = dpsm_soft_disks(light.light_radius, light.pcf_radius, r.texel_angle, d, taps);
    let basis = dpsm_cube_basis(r.dir);
    var found = DpsmBlockers(0.0, 0.0);
    for (var i = 0u; i < disks.search_taps; i++) {
        let dir = dpsm_cube_disk_dir(r, basis, i, disks.search_taps, disks.search, turn);
        let reference = dpsm_cube_tap_depth(light, r, dir);
        let b = 1.0 - dpsm_cube_tap_test(light, index, r, dir, reference);
        if b > 0.0 {
            var bracket = dpsm_blocker_bracket(reference);
            for (var k = 0u; k < DPSM_BLOCKER_STEPS; k++) {
                bracket = dpsm_blocker_halve(bracket, dpsm_cube_tap(light, index, dir, dpsm_blocker_mid(bracket)));
            }
            found = dpsm_blockers_add(found, b, dpsm_blocker_mid(bracket));
        }
    }
    if found.blocked <= 0.0 {
        return 1.0;
    }
    let penumbra = dpsm_penumbra(found, disks, light.light_radius, light.range, d);
    return dpsm_cube_pcf_disk(index, light, r, penumbra, taps, turn);
}

// Filtered shadow: the light's PCF taps on a golden-angle disk of its radius (texels) in the
// plane across the direction, each compared with the receiver plane's depth along it; with a
// light radius, the penumbra's disk (dpsm_cube_soft_disk).
fn dpsm_cube_shadow_pcf(index: u32, world_pos: vec3<f32>, world_normal: vec3<f32>, rotation: f32) -> f32 {
    let light = dpsm_cube_lights[index];
    let r = dpsm_cube_receiver(light, world_pos, world_normal);
    if r.valid == 0u {
        return 1.0;
    }
    let taps = dpsm_pcf_taps(light.pcf_taps);
    if taps == 1u {
        return dpsm_cube_tap_test(light, index, r, r.dir, r.depth_ref);
    }
    let turn = dpsm_pcf_turn(rotation);
    if light.light_radius > 0.0 {
        return dpsm_cube_soft_disk(index, light, r, taps, turn);
    }
    return dpsm_cube_pcf_disk(index, light, r, light.pcf_radius * r.texel_angle, taps, turn);
}

// Filtered shadow with the disk turned by interleaved gradient noise of `pixel` (the
// fragment's @builtin(position).xy), the cube's twin of dpsm_shadow.
fn dpsm_cube_shadow(index: u32, world_pos: vec3<f32>, world_normal: vec3<f32>, pixel: vec2<f32>) -> f32 {
    return dpsm_cube_shadow_pcf(index, world_pos, world_normal, dpsm_ign(pixel));
}
