#![warn(missing_docs, unreachable_pub, clippy::print_stderr, clippy::print_stdout)]
//! # dpsm: dual-paraboloid shadow maps for point lights on wgpu
//!
//! A depth-only paraboloid pass per light hemisphere writes a packed shadow atlas
//! ([`shadow::ShadowMaps`]); a lighting shader samples it through the WGSL functions that
//! [`shadow::ShadowMaps::wgsl`] returns. The paraboloid math lives once in [`projection`]
//! (and its WGSL twin, `shaders/projection.wgsl`).
//!
//! Modules, one idea each:
//! - [`projection`]: light frame, hemispheres, paraboloid coordinates, tile texels, solid angles;
//! - [`atlas`]: placing two square tiles per light in one texture;
//! - [`caster`]: the engine's geometry as the depth passes take it;
//! - [`coverage`]: exact coverage, each texel the first hit of its own ray (the bound and the
//!   ray test, twins of the WGSL), and the raster mode it replaces where the device allows;
//! - [`cubemap`]: the six-face cube baseline that stores the same radial depth;
//! - [`shadow`]: the atlas texture, the paraboloid depth pass, the sampling bind group and WGSL;
//! - [`reflection`]: dual-paraboloid environment probes on the same projection, and a cube
//!   probe baseline, with GGX-prefiltered mip chains;
//!
//! The test bench (the built-in scenes, glTF loading, a forward renderer, the ray-traced ground
//! truth, the accuracy harness, a headless device and readbacks) is the workspace member
//! `dpsm-bench` (`bench/`, not published), a client of this crate's public API.

pub mod atlas;
pub mod caster;
pub mod coverage;
pub mod cubemap;
mod gpu;
pub mod projection;
mod pull;
pub mod reflection;
pub mod shadow;

pub use atlas::{AtlasError, FullAtlasPolicy, LightTiles, TileRect};
pub use coverage::Coverage;
pub use projection::{Hemisphere, LightFrame};
pub use reflection::{CubeProbe, EnvironmentProbe, ProbeSettings, ReflectionProbe};
pub use shadow::{
    BoundingSphere, Caster, CasterIndices, LightId, PositionAttribute, ShadowConfig, ShadowError,
    ShadowLight, ShadowMaps, ShadowSettings, ShadowStats,
};
