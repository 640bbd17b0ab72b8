//! Why the shadow system refused an input: the typed causes inside
//! [`crate::shadow::ShadowError`], each with the message that says what to do. A caller can
//! match on them (to clamp and retry, say) instead of parsing text.

use std::ops::Range;

use glam::{Quat, Vec3};

use crate::caster::BoundingSphere;
use crate::reflection::ParallaxBox;
use crate::shadow::ShadowSettings;

/// Why a [`crate::shadow::ShadowLight`] cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LightProblem {
    /// The tile side is not a power of two of at least `min` texels.
    #[error("tile size {tile} must be a power of two of at least {min} texels")]
    TileSize {
        /// The side asked for.
        tile: u32,
        /// The smallest usable side.
        min: u32,
    },
    /// The position has a NaN or infinite component.
    #[error("position {0:?} is not finite")]
    Position(Vec3),
    /// The range is not a finite number above zero.
    #[error("range {0} must be a finite number of metres above zero")]
    Range(f32),
    /// The orientation quaternion is zero, NaN or infinite.
    #[error("orientation {0:?} is not a usable quaternion")]
    Orientation(Quat),
    /// A bias, the PCF radius or the light radius is NaN or infinite, or the light radius is
    /// negative.
    #[error("settings {0:?} must be finite (and light_radius at least 0)")]
    Settings(ShadowSettings),
    /// The PCF tap count is 0 or above 64.
    #[error("pcf_taps {0} must be between 1 and 64")]
    PcfTaps(u32),
    /// The range ends at or inside a perspective cube's near plane
    /// ([`crate::cubemap::CubeDepth::Perspective`]).
    #[error("range {range} must reach past the cube's near plane at {near} m")]
    InsideNearPlane {
        /// The light's range, metres.
        range: f32,
        /// The cube's near plane, metres.
        near: f32,
    },
}

/// Why a [`crate::shadow::ShadowConfig`] or [`crate::cubemap::CubeConfig`] cannot be used on
/// this device.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigProblem {
    /// The guard band is negative, NaN or infinite.
    #[error("guard {0} must be a finite number ≥ 0")]
    Guard(f32),
    /// The downgrade policy would go below the smallest usable tile.
    #[error("FullAtlasPolicy::Downgrade min_tile {min_tile} is below the smallest usable tile, {min}")]
    DowngradeMinTile {
        /// The policy's smallest tile.
        min_tile: u32,
        /// The smallest usable tile.
        min: u32,
    },
    /// The per-hemisphere pass uniforms of `max_lights` lights do not fit one buffer.
    #[error(
        "max_lights {max_lights} needs {bytes} bytes of pass uniforms, over the device's max_buffer_size"
    )]
    PassUniforms {
        /// The configured light count.
        max_lights: u32,
        /// The bytes they would need.
        bytes: u64,
    },
    /// No lights, or more light records than one storage binding holds.
    #[error("max_lights {max_lights} must be at least 1 and fit the device's storage binding limit ({limit} bytes)")]
    LightBuffer {
        /// The configured light count.
        max_lights: u32,
        /// The device's `max_storage_buffer_binding_size`.
        limit: u64,
    },
    /// Cube faces of this size, or this many cubes, exceed the device.
    #[error(
        "cube faces of {face_size} texels for {max_lights} lights: faces must be 1..={max_side} texels, \
         6 x lights at most {max_layers} layers, and the light records must fit one storage binding"
    )]
    CubeFaces {
        /// The configured face side.
        face_size: u32,
        /// The configured light count.
        max_lights: u32,
        /// The device's `max_texture_dimension_2d`.
        max_side: u32,
        /// The device's `max_texture_array_layers`.
        max_layers: u32,
    },
    /// A perspective cube's near plane is not a finite number of metres above 0.
    #[error("cube near plane {0} must be a finite number of metres above 0")]
    CubeNear(f32),
}

/// Why a [`crate::caster::Caster`] (or a whole list of them) cannot be drawn.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CasterProblem {
    /// The position format is not one the passes read.
    #[error("position format {0:?} is not supported; use Float32x3, Float32x4 or Float16x4")]
    PositionFormat(wgpu::VertexFormat),
    /// The position does not lie inside one vertex.
    #[error("position at offset {offset} ({size} bytes) does not fit a vertex stride of {stride}")]
    PositionOutsideStride {
        /// Byte offset of the position in the vertex.
        offset: u64,
        /// Bytes of the position format.
        size: u64,
        /// The vertex stride.
        stride: u64,
    },
    /// The stride is over the device's vertex stride limit.
    #[error("vertex stride {stride} is over the device's limit of {limit}")]
    StrideOverLimit {
        /// The vertex stride.
        stride: u64,
        /// The device's `max_vertex_buffer_array_stride`.
        limit: u32,
    },
    /// Stride, position offset or vertex slice offset is not a multiple of 4 bytes.
    #[error("vertex stride, position offset and vertex slice offset must be multiples of 4 bytes")]
    Misaligned,
    /// The model matrix has a NaN or infinite element.
    #[error("model matrix is not finite")]
    Model,
    /// The bounding sphere is NaN, infinite or of negative radius.
    #[error("bounding sphere {0:?} is not finite")]
    Bounds(BoundingSphere),
    /// The draw range ends before it starts.
    #[error("draw range {0:?} is reversed")]
    RangeReversed(Range<u32>),
    /// The index slice starts inside an index.
    #[error("index slice offset must be a multiple of {0} bytes")]
    IndexOffset(u64),
    /// The draw range runs past the index slice.
    #[error("index range {range:?} runs past the {indices} indices of the index slice")]
    IndexRange {
        /// The draw range.
        range: Range<u32>,
        /// The indices the slice holds.
        indices: u64,
    },
    /// The draw range runs past the vertex slice (non-indexed casters).
    #[error("vertex range {range:?} runs past the vertex slice ({bytes} bytes, {needed} needed)")]
    VertexRange {
        /// The draw range.
        range: Range<u32>,
        /// The slice's size.
        bytes: u64,
        /// The bytes the range needs.
        needed: u64,
    },
    /// Exact coverage reads the caster's buffers as storage, and this one lacks the usage.
    #[error(
        "its {0} buffer lacks BufferUsages::STORAGE, which exact coverage reads it through; create \
         the buffer with STORAGE, or use Coverage::Raster"
    )]
    NoStorage(&'static str),
    /// The slice does not fit one storage binding.
    #[error(
        "its {buffer} slice (bytes {start}..{end}) does not fit one storage binding of {limit} bytes \
         (the device's max_storage_buffer_binding_size), or the buffer's size is not a multiple \
         of 4; split the caster, or use Coverage::Raster"
    )]
    SliceOverBinding {
        /// `"vertex"` or `"index"`.
        buffer: &'static str,
        /// First byte of the slice.
        start: u64,
        /// One past its last byte.
        end: u64,
        /// The binding limit.
        limit: u64,
    },
    /// One caster has more triangles than one batch of exact-coverage records holds.
    #[error("{triangles} triangles need {bytes} bytes of exact-coverage records, over the device's storage binding limit; split the caster")]
    Triangles {
        /// The caster's triangles.
        triangles: u64,
        /// The record bytes they need.
        bytes: u64,
    },
    /// One update's per-draw uniforms or instances do not fit a buffer: too many casters
    /// (times lights) at once.
    #[error(
        "{count} {what} need {bytes} bytes, over the device's buffer limits; render the casters in batches"
    )]
    TooMany {
        /// How many.
        count: u64,
        /// Of what: casters, (caster, hemisphere) setup jobs, (caster, light, hemisphere) instances.
        what: &'static str,
        /// The bytes they need (0 where the limit is on the count).
        bytes: u64,
    },
}

/// Why [`crate::reflection::ProbeSettings`] (or a parallax box) cannot be used on this device.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProbeProblem {
    /// The probe side is below the smallest or above the device's texture limit.
    #[error("size {size} must be between {min} and the device limit {max}")]
    Size {
        /// The side asked for.
        size: u32,
        /// The smallest side.
        min: u32,
        /// The device's `max_texture_dimension_2d`.
        max: u32,
    },
    /// The range is not a finite number above zero.
    #[error("range {0} must be a positive number of metres")]
    Range(f32),
    /// The guard band is outside [0, 1].
    #[error("guard {0} must be between 0 and 1")]
    Guard(f32),
    /// More mip levels than the side has.
    #[error("{levels} levels asked for, a {size}-texel side has {full}")]
    Levels {
        /// The levels asked for.
        levels: u32,
        /// The probe side.
        size: u32,
        /// The levels that side has.
        full: u32,
    },
    /// The parallax box is not finite with min < max on every axis.
    #[error("parallax box {:?}..{:?} must be finite with min < max on every axis", .0.min, .0.max)]
    Parallax(ParallaxBox),
}
