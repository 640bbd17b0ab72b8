// All six faces in one pass through multiview: view i renders face i (array layer i).
#import dpsm::pass::cube
@vertex
fn vs_main(@location(0) position: vec4<f32>, @builtin(view_index) view: u32) -> CubeVsOut {
    return dpsm_cube_vertex(position, view);
}

@vertex
fn vs_masked(
    @location(0) position: vec4<f32>,
    @location(4) uv: vec2<f32>,
    @builtin(view_index) view: u32,
) -> CubeMaskedVsOut {
    return dpsm_cube_masked(dpsm_cube_vertex(position, view), uv);
}
