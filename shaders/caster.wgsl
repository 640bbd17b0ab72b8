// The per-caster uniform of the depth passes (paraboloid and cube): the model matrix.
struct DpsmCasterParams {
    model: mat4x4<f32>,
}
