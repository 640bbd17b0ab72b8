//! Shared by the viewer's tests: a headless device, the shared assets, and the bench tests'
//! picture checks (one copy of those, in benches/tests/common/picture.rs).
#![allow(dead_code, reason = "each test uses some of the helpers")]

use dpsm::ShadowMaps;
use dpsm_bench::gpu::GpuContext;

#[path = "../../../../benches/tests/common/picture.rs"]
pub mod picture;

/// A headless device with what dpsm needs; fails the test with the install hint when none.
pub fn gpu() -> GpuContext {
    std::env::set_var(
        "XDG_RUNTIME_DIR",
        std::env::var("XDG_RUNTIME_DIR").unwrap_or_else(|_| "/tmp".into()),
    );
    GpuContext::new_headless(ShadowMaps::REQUIRED_FEATURES).unwrap_or_else(|e| panic!("{e}"))
}

/// `shared/assets/gltf/REL` beside the checkout (three levels above this package), or `None`
/// (having said the test skips) where the shared assets are absent.
pub fn shared_gltf(rel: &str) -> Option<std::path::PathBuf> {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/assets/gltf")
        .join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "skipped: {} is absent (the shared assets are not beside this checkout)",
            p.display()
        );
        None
    }
}
