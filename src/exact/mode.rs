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

/// How the exact pass ([`Coverage::Exact`]) shares its work between its compute setup and its
/// depth pass. None of it changes the atlas: every texel holds the first hit of its own centre
/// ray whichever stage finds it (the setup's direct test and the depth pass's fragment test
/// make the ray with one WGSL function, so they agree bit for bit). It moves cost, and where
/// the crossover lies depends on the device; the defaults come from the fits in
/// `docs/benchmarks.md`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ExactOptions {
    /// A triangle whose bound holds at most this many texel centres (in one hemisphere) is
    /// resolved by its setup thread: it tests each centre's ray itself and keeps the nearest
    /// hit with an atomic in a texel buffer, which a resolve pass writes into the atlas
    /// (replacing the tile's clear). Larger triangles become records, drawn as quads. 0 draws
    /// every triangle as a record (the record-only path, kept as the tests' oracle).
    pub direct_texels: u32,
    /// A triangle whose bound holds more than this many texel centres is cut into pieces in its
    /// own plane of about as many centres each (up to 8 × 8 pieces), each piece bounded on its
    /// own and then resolved directly or
    /// recorded with the whole triangle as its test, so that the boxes follow the triangle's
    /// curved image instead of one box holding all of it. `u32::MAX` never cuts.
    pub split_texels: u32,
    /// Record slots of one batch (96 bytes each; 2¹⁸, 24 MiB, by default): the triangles the
    /// setup cannot test directly wait in them for the second stage. A batch sets up as many as
    /// 2²¹ (triangle, hemisphere) pairs, since most are tested directly; a pair that finds the
    /// slots full is tested directly over its whole bound instead (correct, and slow if many:
    /// [`crate::ExactWork::overflowed`] counts them). Where the direct test is off
    /// (`direct_texels: 0`), a batch holds a slot per pair.
    pub record_slots: u32,
}

impl Default for ExactOptions {
    fn default() -> Self {
        Self {
            direct_texels: 16,
            split_texels: 4096,
            record_slots: 1 << 18,
        }
    }
}

/// The exact depth pass's WGSL (`shaders/pass/shadow_exact.wgsl`, composed) with
/// `@early_depth_test(greater_equal)` on its fragment entry where `device` has
/// [`wgpu::Features::SHADER_EARLY_DEPTH_TEST`]: each quad's depth is a lower bound of its
/// triangle's (`dpsm_exact_depth_floor`), so the fragment's own depth never comes out nearer and
/// a fragment behind the atlas can be dropped before it runs. The atlas is the same either way.
pub(crate) fn with_early_depth(device: &wgpu::Device, wgsl: String) -> String {
    if device
        .features()
        .contains(wgpu::Features::SHADER_EARLY_DEPTH_TEST)
    {
        early_depth_source(wgsl)
    } else {
        wgsl
    }
}

/// `wgsl` with `@early_depth_test(greater_equal)` on the entry `fs_main`.
fn early_depth_source(wgsl: String) -> String {
    wgsl.replace(
        "@fragment\nfn fs_main(",
        "@fragment\n@early_depth_test(greater_equal)\nfn fs_main(",
    )
}

/// The bytes of the uniform window through which the exact setup reads its maps
/// (`crate::exact::setup`): 64 KiB, the least `max_uniform_buffer_binding_size` wgpu allows.
pub(crate) const MAP_WINDOW_BYTES: u64 = 64 * 1024;

/// Whether `device` can run [`Coverage::Exact`]: compute shaders with eight storage buffers,
/// four bind groups and 64 KiB uniform bindings, and indirect draws (wgpu's `DownlevelFlags::COMPUTE_SHADERS` and
/// `INDIRECT_EXECUTION`, absent on WebGL2). Probed by making a compute pipeline and an
/// indirect buffer inside an error scope, so no error reaches the device's handler.
pub fn exact_supported(device: &wgpu::Device) -> bool {
    let limits = device.limits();
    // The setup reads its maps through a 64 KiB uniform window.
    if limits.max_storage_buffers_per_shader_stage < 8
        || limits.max_bind_groups < 4
        || limits.max_uniform_buffer_binding_size < MAP_WINDOW_BYTES
    {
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

#[cfg(test)]
mod tests {
    /// The exact depth pass, as composed, takes the attribute on its fragment entry and
    /// validates with the capability it needs.
    #[test]
    fn the_exact_depth_pass_declares_conservative_early_depth() {
        let source = super::early_depth_source(crate::wgsl::pass("dpsm::pass::shadow_exact"));
        let module = naga::front::wgsl::parse_str(&source).expect("the pass parses");
        let entry = module
            .entry_points
            .iter()
            .find(|e| e.name == "fs_main")
            .expect("fs_main");
        assert_eq!(
            entry.early_depth_test,
            Some(naga::EarlyDepthTest::Allow {
                conservative: naga::ConservativeDepth::GreaterEqual
            })
        );
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .expect("the pass validates");
    }
}
