// dpsm cube faces: the face projection and its inverse, as the cube-map face selection reads
// them back (Vulkan/D3D table). Shared by the cube shadow baseline and the cube probe; the
// twins in Rust are `cubemap::cube_face_direction` and `cubemap::cube_solid_angle_density`.

// The face's projection, as the cube-map face selection reads it back (Vulkan/D3D table):
// x = sc, y = -tc (texture rows grow downwards, NDC y upwards), w = |ma|. z = w / 2 keeps
// every point in front of the light inside the depth range; the fragment writes the depth.
fn dpsm_cube_face_clip(p: vec3<f32>, face: u32) -> vec4<f32> {
    switch face {
        case 0u: { return vec4<f32>(-p.z, p.y, 0.5 * p.x, p.x); }
        case 1u: { return vec4<f32>(p.z, p.y, -0.5 * p.x, -p.x); }
        case 2u: { return vec4<f32>(p.x, -p.z, 0.5 * p.y, p.y); }
        case 3u: { return vec4<f32>(p.x, p.z, -0.5 * p.y, -p.y); }
        case 4u: { return vec4<f32>(p.x, p.y, 0.5 * p.z, p.z); }
        default: { return vec4<f32>(-p.x, p.y, -0.5 * p.z, -p.z); }
    }
}

// The unit direction at face coordinates st (each in [-1, 1], t down) of face `face`.
fn dpsm_cube_face_direction(face: u32, st: vec2<f32>) -> vec3<f32> {
    let sc = st.x;
    let tc = st.y;
    var d: vec3<f32>;
    switch face {
        case 0u: { d = vec3<f32>(1.0, -tc, -sc); }
        case 1u: { d = vec3<f32>(-1.0, -tc, sc); }
        case 2u: { d = vec3<f32>(sc, 1.0, tc); }
        case 3u: { d = vec3<f32>(sc, -1.0, -tc); }
        case 4u: { d = vec3<f32>(sc, -tc, 1.0); }
        default: { d = vec3<f32>(-sc, -tc, -1.0); }
    }
    return normalize(d);
}

// The face a direction falls on (its largest component; ties go to x, then y) and its face
// coordinates st there (each in [-1, 1], t down): the inverse of dpsm_cube_face_direction,
// read off dpsm_cube_face_clip (st = (x, -y) / w).
struct DpsmCubeFaceAt {
    face: u32,
    st: vec2<f32>,
}

fn dpsm_cube_face_of(d: vec3<f32>) -> DpsmCubeFaceAt {
    let a = abs(d);
    var face = select(5u, 4u, d.z > 0.0);
    if a.x >= a.y && a.x >= a.z {
        face = select(1u, 0u, d.x > 0.0);
    } else if a.y >= a.z {
        face = select(3u, 2u, d.y > 0.0);
    }
    let clip = dpsm_cube_face_clip(d, face);
    return DpsmCubeFaceAt(face, vec2<f32>(clip.x, -clip.y) / clip.w);
}

// Solid angle per unit of face-coordinate area at st, steradians: 1 / (1 + s^2 + t^2)^(3/2)
// (1 at a face centre, 1/(3 sqrt 3) at a corner).
fn dpsm_cube_solid_angle_density(st: vec2<f32>) -> f32 {
    let r2 = 1.0 + dot(st, st);
    return 1.0 / (r2 * sqrt(r2));
}
