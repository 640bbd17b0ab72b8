//! The coverage modes of the paraboloid passes, and whether a device can run the exact one.

/// How the paraboloid passes decide which atlas texels a triangle writes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Coverage {
    /// [`Coverage::Exact`] where the device allows it ([`exact_supported`]),
    /// [`Coverage::Raster`] otherwise. [`crate::ShadowMaps::coverage`] says which was taken.
    #[default]
    Auto,
    /// Each texel holds the first hit of its own centre ray (see the module docs). Needs
    /// compute shaders and indirect draws ([`exact_supported`]; not on WebGL2) and caster
    /// buffers created with [`wgpu::BufferUsages::STORAGE`].
    Exact,
    /// The rasterizer's coverage: straight edges between projected vertices, clipped at the
    /// hemisphere plane. Needs [`wgpu::Features::CLIP_DISTANCES`]. Low-poly casters cast
    /// shadows bent by the edges' sagitta, and long edges across the seam leave gaps.
    Raster,
}

/// Whether `device` can run [`Coverage::Exact`]: compute shaders with five storage buffers
/// and four bind groups, and indirect draws (wgpu's `DownlevelFlags::COMPUTE_SHADERS` and
/// `INDIRECT_EXECUTION`, absent on WebGL2). Probed by making a compute pipeline and an
/// indirect buffer inside an error scope, so no error reaches the device's handler.
pub fn exact_supported(device: &wgpu::Device) -> bool {
    let limits = device.limits();
    if limits.max_storage_buffers_per_shader_stage < 5 || limits.max_bind_groups < 4 {
        return false;
    }
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("dpsm exact coverage probe"),
        source: wgpu::ShaderSource::Wgsl("@compute @workgroup_size(1) fn main() {}".into()),
    });
    let _pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("dpsm exact coverage probe"),
        layout: None,
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    });
    let _buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("dpsm exact coverage probe"),
        size: 16,
        usage: wgpu::BufferUsages::INDIRECT | wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    let error = crate::gpu::poll_ready(scope.pop());
    !matches!(error, Some(Some(_)))
}
