//! Exact coverage: every paraboloid texel holds the surface that its own centre ray meets.
//!
//! The raster path ([`Coverage::Raster`]) lets the rasterizer join projected vertices with
//! straight edges. Under the paraboloid (stereographic) projection a straight edge maps to a
//! circular arc, so the rasterizer covers texels whose rays miss the triangle (they get the
//! depth of its plane extended past the edge: false shadow) and misses texels whose rays hit
//! it (false light, and the lens a clipped triangle leaves at the rim). The exact path
//! ([`Coverage::Exact`]), this folder, bounds each triangle's image in each tile it reaches and
//! lets each bounded texel decide with a ray–triangle test along its own centre direction.
//!
//! - [`mode`]: the coverage modes ([`Coverage`]) and whether a device can run this one;
//! - [`cpu`]: the bound and the ray test, the Rust twins of `shaders/exact_coverage.wgsl`;
//! - [`geometry`]: the caster's own buffers bound as storage, and where its positions are;
//! - [`batches`]: how one update's (caster, map) jobs split into batches and dispatches;
//! - [`setup`]: the record path (a compute setup, then an indirect draw of records), which the
//!   per-map and instanced updates take with the pairs the CPU kept, and the GPU-driven update
//!   with every pair, culled in the setup;
//! - [`resolve`]: the setup's direct path for small triangles (a texel buffer written with
//!   atomics) and the pass that resolves it into the atlas;
//! - [`pulled`]: the GPU-driven fallback where the maps outgrow the texel buffer, whose setup
//!   runs in the vertex stage.
//!
//! Everything past the rim is exact too, so a guard band ([`crate::ShadowConfig::guard`])
//! holds real data in this mode.

pub(crate) mod batches;
pub(crate) mod cpu;
pub(crate) mod geometry;
pub(crate) mod mode;
pub(crate) mod pulled;
pub(crate) mod resolve;
pub(crate) mod setup;

pub use mode::{exact_supported, Coverage, ExactOptions};
pub(crate) use resolve::NO_TEXELS;
pub(crate) use setup::ExactPass;
pub use setup::ExactWork;
