//! Pieces for an engine that builds its own passes on dpsm's projection, or checks dpsm
//! against its own code. Nothing here is needed to use [`crate::ShadowMaps`]; the bench uses
//! these instead of copies of its own.
//!
//! - [`compose_pass`]: a dpsm pass's WGSL with an engine's own additions, through the
//!   composer's module resolution;
//! - [`AtlasAllocator`]: the packing of square tiles in a power-of-two atlas that
//!   [`crate::ShadowMaps`] uses, for an engine's own atlases;
//! - [`UniformArray`]: a growable uniform array bound with dynamic offsets, as every dpsm pass
//!   keeps its per-map uniforms;
//! - [`exact`]: the CPU twins of the exact-coverage WGSL (the bound and the ray test);
//! - [`cube`]: the cube baselines' face table, texel directions and culling test.

pub use crate::atlas::AtlasAllocator;
pub use crate::gpu::UniformArray;
pub use crate::wgsl::compose_pass;

/// The CPU twins of `shaders/exact_coverage.wgsl`: the bound of a triangle's image in a tile
/// and the per-texel ray test, the formulas the GPU runs (a test runs the WGSL against them).
pub mod exact {
    pub use crate::exact::cpu::*;
}

/// The cube baselines' geometry: the face table, each face texel's direction, the solid-angle
/// density of a face, and the test that culls a caster's bounding sphere against a face.
pub mod cube {
    pub use crate::cubemap::{
        cube_face_direction, cube_solid_angle_density, cube_texel_direction, sphere_reaches_face, FACE_AXES,
    };
}
