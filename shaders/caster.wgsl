// The per-caster uniform of the depth passes (paraboloid and cube): the model matrix, and for
// the GPU-driven instanced pass the caster's first entry in its list of instance maps.
struct DpsmCasterParams {
    model: mat4x4<f32>,
    base: u32,
}
