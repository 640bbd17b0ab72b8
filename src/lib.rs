//! # dpsm: dual-paraboloid shadow maps for point lights on wgpu
//!
//! A depth-only paraboloid pass per light hemisphere writes a packed shadow atlas
//! ([`ShadowMaps`]); a lighting shader samples it through dpsm's WGSL functions,
//! composed into the engine's own shader by [`wgsl::Composer`]. The paraboloid math lives once in [`projection`]
//! (and its WGSL twin, `shaders/projection.wgsl`).
//!
//! # Using it in a renderer
//!
//! The engine keeps its device, buffers and encoder (this is the README's snippet, compiled):
//!
//! ```no_run
//! use dpsm::{
//!         BoundingSphere, Caster, CasterIndices, Faces, PositionAttribute, ShadowConfig, ShadowLight, ShadowMaps, UpdateOptions,
//! };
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
//!     dynamic: false,                // true for casters that move (see Redraw::Changed)
//!     faces: Faces::Both,            // Faces::FacingLight(wgpu::FrontFace::Ccw) for closed meshes
//!     mask: None,                    // Some(AlphaMask { .. }) for foliage, fences, grilles
//! }];
//! shadows.update(encoder, &casters, UpdateOptions::default())?; // every light's two tiles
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
//! # 0.2.0
//!
//! One update call, [`ShadowMaps::update`] with [`UpdateOptions`], replaces 0.1's five
//! `render*` methods (`render` is `UpdateOptions::default()`, `render_cached` is
//! `Redraw::Changed`, `render_instanced` is `UpdatePath::Instanced`, `render_gpu_driven` is
//! `UpdatePath::GpuDriven`); [`CubeShadowMaps::update`] likewise. The implementation modules
//! are private and their types are at the root; `CHANGELOG.md` lists every change.
//!
//! # Layers
//!
//! Public: the flat root (everything an engine names), [`projection`] (the paraboloid math),
//! [`wgsl`] (the shader modules and the composer), [`reflection`] (environment probes),
//! [`tiers`] (tile sizes from what the camera sees) and [`low_level`] (pieces for an engine's
//! own passes). The implementation modules are private; from the bottom up, each uses only
//! those below it (`docs/design.md` draws the picture):
//! - `projection`, `atlas`, `wgsl`, `slots` (light handles and their generations): no other
//!   module;
//! - `gpu` (bind-group helpers), `caster` (the engine's geometry and its checks), `light` (lights,
//!   settings, configuration, stats, errors), `hemisphere` (the per-map record and the reach
//!   test), `exact::cpu` (the exact bound and ray test, twins of the WGSL);
//! - `raster` (the raster depth passes), `gpu_cull` (culling on the GPU), `exact` (the exact
//!   pass: geometry, batches, the record path, the GPU-driven path), `update` (the options and
//!   the planner every path shares);
//! - `shadow` ([`ShadowMaps`]), `cubemap` (the cube baselines), `reflection`, `tiers`.
//!
//! The test bench (the built-in scenes, glTF loading, a forward renderer, the ray-traced ground
//! truth, the accuracy harness, a headless device and readbacks) is the workspace member
//! `dpsm-bench` (`benches/`, not published), a client of this crate's public API.

mod atlas;
mod caster;
mod counters;
mod cubemap;
mod exact;
mod gpu;
mod gpu_cull;
mod hemisphere;
mod light;
pub mod low_level;
pub mod projection;
mod raster;
pub mod reflection;
mod shadow;
mod slots;
mod spot_map;
pub mod tiers;
mod update;
pub mod wgsl;

#[cfg(test)]
mod layout_tests;

pub use atlas::{AtlasError, FullAtlasPolicy, LightTiles, TileRect};
pub use caster::{
    AlphaMask, BoundingSphere, Caster, CasterIndices, CasterProblem, Faces, PositionAttribute, UvAttribute,
};
pub use counters::{CountersError, PipelineCounts, WorkCounters};
pub use cubemap::{CubeConfig, CubeDepth, CubePasses, CubeShadowMaps, CubeUpdateOptions};
pub use exact::{exact_supported, Coverage, ExactOptions, ExactWork};
pub use light::{
    AtlasDepth, ConfigProblem, LightKind, LightProblem, ShadowConfig, ShadowError, ShadowLight,
    ShadowSettings, ShadowStats, ShadowTest, MAX_SOFT_RADIUS, MIN_TILE,
};
pub use projection::{Hemisphere, LightFrame};
pub use reflection::{CubeProbe, EnvironmentProbe, ProbeSettings, ReflectionProbe};
pub use shadow::ShadowMaps;
pub use slots::LightId;
pub use spot_map::{SpotMapConfig, SpotShadowMaps, SpotUpdateOptions};
pub use update::{Redraw, UpdateOptions, UpdatePath};
