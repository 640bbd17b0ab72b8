#![warn(missing_docs, unreachable_pub, clippy::print_stderr, clippy::print_stdout)]
//! # dpsm: dual-paraboloid shadow maps for point lights on wgpu
//!
//! A depth-only paraboloid pass per light hemisphere writes a packed shadow atlas
//! ([`shadow::ShadowMaps`]); a lighting shader samples it through dpsm's WGSL functions,
//! composed into the engine's own shader by [`wgsl::Composer`]. The paraboloid math lives once in [`projection`]
//! (and its WGSL twin, `shaders/projection.wgsl`).
//!
//! # Using it in a renderer
//!
//! The engine keeps its device, buffers and encoder (this is the README's snippet, compiled):
//!
//! ```no_run
//! use dpsm::{BoundingSphere, Caster, CasterIndices, PositionAttribute, ShadowConfig, ShadowLight, ShadowMaps};
//!
//! # fn frame(
//! #     device: &wgpu::Device,
//! #     queue: &wgpu::Queue,
//! #     encoder: &mut wgpu::CommandEncoder,
//! #     my_vertex_buffer: &wgpu::Buffer,
//! #     my_index_buffer: &wgpu::Buffer,
//! #     index_count: u32,
//! #     model_matrix: glam::Mat4,
//! #     bounding_sphere: BoundingSphere,
//! # ) -> Result<(), Box<dyn std::error::Error>> {
//! let mut shadows = ShadowMaps::new(device, queue, ShadowConfig { atlas_size: 4096, ..Default::default() })?;
//! // One light: position, range (metres), tile side per hemisphere (texels).
//! let light = shadows.add_light(ShadowLight::new(glam::vec3(0.0, 3.0, 0.0), 15.0, 1024))?;
//!
//! // Each frame: describe your geometry (your buffers, created with STORAGE as well as
//! // VERTEX / INDEX usage; where the position is; the model matrix).
//! let casters = [Caster {
//!     vertices: my_vertex_buffer.slice(..),
//!     position: PositionAttribute { format: wgpu::VertexFormat::Float32x3, offset: 0, stride: 32 },
//!     indices: Some(CasterIndices { buffer: my_index_buffer.slice(..), format: wgpu::IndexFormat::Uint32, base_vertex: 0 }),
//!     range: 0..index_count,
//!     model: model_matrix,
//!     bounds: Some(bounding_sphere), // model space; lets dpsm skip casters out of reach
//!     dynamic: false,                // true for casters that move (see render_cached)
//! }];
//! shadows.render(encoder, &casters, None)?; // the update of every light's two tiles
//! // Sample in your shader: compose it with the shadow functions bound where you want them
//! // (group 1, bindings 0..3 here), bind shadows.bind_group() there (or put
//! // shadows.bind_group_entries(first) into a group of your own), and call
//! // dpsm_shadow(light.index(), world_pos, world_normal, frag_coord.xy).
//! let my_wgsl = "@fragment fn fs_main() -> @location(0) vec4<f32> { return vec4<f32>(1.0); }";
//! let source = dpsm::wgsl::Composer::new()
//!     .shadows(dpsm::wgsl::Bindings::new(1, 0))
//!     .compose(my_wgsl)?;
//! # let _ = light;
//! # Ok(())
//! # }
//! ```
//!
//! Modules, one idea each:
//! - [`projection`]: light frame, hemispheres, paraboloid coordinates, tile texels, solid angles;
//! - [`atlas`]: placing two square tiles per light in one texture;
//! - [`caster`]: the engine's geometry as the depth passes take it;
//! - [`coverage`]: exact coverage, each texel the first hit of its own ray (the bound and the
//!   ray test, twins of the WGSL), and the raster mode it replaces where the device allows;
//! - [`cubemap`]: the six-face cube baselines: the radial one that stores the same depth as
//!   the tiles, and the perspective one engines ship;
//! - [`shadow`]: the atlas texture, the paraboloid depth pass, the sampling bind group and WGSL;
//! - [`reflection`]: dual-paraboloid environment probes on the same projection, and a cube
//!   probe baseline, with GGX-prefiltered mip chains;
//! - [`tiers`]: coverage tiers, each light's tile size from what the camera sees of it;
//! - [`wgsl`]: the WGSL modules and the composer that joins them into an engine's shader.
//!
//! The test bench (the built-in scenes, glTF loading, a forward renderer, the ray-traced ground
//! truth, the accuracy harness, a headless device and readbacks) is the workspace member
//! `dpsm-bench` (`bench/`, not published), a client of this crate's public API.

pub mod atlas;
pub mod caster;
pub mod coverage;
pub mod cubemap;
mod errors;
mod gpu;
mod gpu_cull;
pub mod projection;
mod pull;
pub mod reflection;
pub mod shadow;
mod slots;
pub mod tiers;
pub mod wgsl;

#[cfg(test)]
mod layout_tests;

pub use atlas::{AtlasError, FullAtlasPolicy, LightTiles, TileRect};
pub use coverage::Coverage;
pub use projection::{Hemisphere, LightFrame};
pub use reflection::{CubeProbe, EnvironmentProbe, ProbeSettings, ReflectionProbe};
pub use shadow::{
    AtlasDepth, BoundingSphere, Caster, CasterIndices, LightId, PositionAttribute, ShadowConfig, ShadowError,
    ShadowLight, ShadowMaps, ShadowSettings, ShadowStats,
};
