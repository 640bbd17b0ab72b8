// One face per pass: the face comes from the pass uniform.
#import dpsm::pass::cube
@vertex
fn vs_main(@location(0) position: vec4<f32>) -> CubeVsOut {
    return dpsm_cube_vertex(position, face_params.face);
}

@vertex
fn vs_masked(@location(0) position: vec4<f32>, @location(4) uv: vec2<f32>) -> CubeMaskedVsOut {
    return dpsm_cube_masked(dpsm_cube_vertex(position, face_params.face), uv);
}
