//! Shared by the viewer's tests: a headless device and the bench tests' picture checks
//! (one copy of those, in benches/tests/common/picture.rs).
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
