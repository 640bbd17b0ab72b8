//! What the engine hands the depth passes: its own vertex and index buffers, where the position
//! is, the model matrix and bounds, and the checks that refuse what cannot be drawn
//! ([`CasterProblem`]). Shared by every pass (paraboloid, cube, raster and exact), so all draw
//! exactly the same triangles.

use std::ops::Range;

use glam::{Mat4, Vec3, Vec4};

/// A sphere in a caster's model space, used to skip casters out of a light's reach.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundingSphere {
    /// Centre, model space.
    pub center: Vec3,
    /// Radius, model-space units.
    pub radius: f32,
}

impl BoundingSphere {
    /// A sphere around `points` (centre of their box, radius to the farthest point); `None`
    /// for no points or non-finite ones.
    pub fn from_points(points: impl IntoIterator<Item = Vec3> + Clone) -> Option<Self> {
        let mut min = Vec3::splat(f32::INFINITY);
        let mut max = Vec3::splat(f32::NEG_INFINITY);
        for p in points.clone() {
            if !p.is_finite() {
                return None;
            }
            min = min.min(p);
            max = max.max(p);
        }
        if min.x > max.x {
            return None;
        }
        let center = (min + max) * 0.5;
        let radius = points
            .into_iter()
            .map(|p| p.distance(center))
            .fold(0.0f32, f32::max);
        Some(Self { center, radius })
    }
}

/// Where the position attribute lives in a caster's vertex buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PositionAttribute {
    /// `Float32x3`, `Float32x4` (w ignored) or `Float16x4` (w ignored).
    pub format: wgpu::VertexFormat,
    /// Byte offset of the position inside one vertex.
    pub offset: u64,
    /// Bytes from one vertex to the next.
    pub stride: u64,
}

impl PositionAttribute {
    /// Tightly packed `Float32x3` positions.
    pub const PACKED_F32X3: Self = Self {
        format: wgpu::VertexFormat::Float32x3,
        offset: 0,
        stride: 12,
    };
}

/// The index buffer of an indexed caster.
#[derive(Clone, Copy, Debug)]
pub struct CasterIndices<'a> {
    /// The indices (a slice of the engine's index buffer).
    pub buffer: wgpu::BufferSlice<'a>,
    /// `Uint16` or `Uint32`.
    pub format: wgpu::IndexFormat,
    /// Added to every index.
    pub base_vertex: i32,
}

/// Which of a caster's triangles cast a shadow.
///
/// A closed mesh seen from outside is first hit on a face that faces the light, so its faces
/// that look away from the light never decide a texel: [`Faces::FacingLight`] skips them in
/// every pass (paraboloid exact and raster, both cubes, every update path), which halves the
/// triangles a closed mesh costs and leaves its shadow unchanged. Open or two-sided geometry
/// (a leaf card, a single-sided wall seen from behind) needs [`Faces::Both`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Faces {
    /// Every triangle casts, whichever way it faces (the default).
    #[default]
    Both,
    /// Only triangles whose front side faces the light cast. The front is the side from which
    /// the triangle's vertices wind as the given [`wgpu::FrontFace`] says (glTF and most
    /// engines: [`wgpu::FrontFace::Ccw`]), in model space: a model matrix that mirrors
    /// (negative determinant) is accounted for. For a glTF material with `doubleSided: false`,
    /// or any closed mesh.
    FacingLight(wgpu::FrontFace),
}

impl Faces {
    /// The sign the passes cull on, in world space: `0` keeps every triangle; `1` skips a
    /// triangle whose light-relative corners `a, b, c` (in the order the caster gives them)
    /// have `a · (b × c) > 0`, which is a counter-clockwise triangle facing away from the
    /// light; `−1` skips those with `a · (b × c) < 0`. `model` is the caster's model matrix
    /// (a mirror flips the winding).
    pub(crate) fn cull_sign(self, model: &Mat4) -> i32 {
        match self {
            Faces::Both => 0,
            Faces::FacingLight(front) => {
                let ccw = front == wgpu::FrontFace::Ccw;
                let mirrored = model.determinant() < 0.0;
                if ccw != mirrored {
                    1
                } else {
                    -1
                }
            }
        }
    }

    /// The hardware cull mode of a depth pass for a caster of cull sign `sign`
    /// ([`Self::cull_sign`]), for the projections of this crate (the paraboloid's and the cube
    /// faces' clip transforms are proper rotations of light space followed by a projection
    /// along +z with x right and y up, a mirror of a camera looking down −z: a triangle whose
    /// corners wind counter-clockwise seen from the light is clockwise in NDC, so sign `1`
    /// culls what `FrontFace::Ccw` calls front faces).
    pub(crate) fn cull_mode(sign: i32) -> Option<wgpu::Face> {
        match sign {
            1 => Some(wgpu::Face::Front),
            -1 => Some(wgpu::Face::Back),
            _ => None,
        }
    }
}

/// Where a masked caster's texture coordinates live in their vertex buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct UvAttribute {
    /// `Float32x2`, `Float16x2` or `Unorm16x2` (glTF's float and normalized 16-bit UVs).
    pub format: wgpu::VertexFormat,
    /// Byte offset of the UV inside one vertex.
    pub offset: u64,
    /// Bytes from one vertex to the next.
    pub stride: u64,
}

impl UvAttribute {
    /// Tightly packed `Float32x2` UVs.
    pub const PACKED_F32X2: Self = Self {
        format: wgpu::VertexFormat::Float32x2,
        offset: 0,
        stride: 8,
    };
}

/// An alpha mask on a caster (glTF's `alphaMode: "MASK"`): where the mask's alpha at a hit is
/// below `cutoff`, the triangle is not there, and the texel holds whatever its ray meets
/// behind it.
///
/// The exact passes interpolate the UV at each texel's hit with the hit's barycentrics and
/// read `texture` through `sampler` with `textureSampleLevel` at the level of the texel's
/// footprint on the triangle ([`crate::low_level::exact::mask_lod`]). The UV set is the one
/// that `uv` points at (an engine points it at the material's `TEXCOORD_n`), and alpha is the
/// texture's fourth channel (`1` where the format has none, so a one-channel mask goes in a
/// format with alpha, such as `Rgba8Unorm`).
///
/// The raster passes ([`crate::Coverage::Raster`] and the cube and spot baselines) read the
/// UV as a vertex attribute and discard a fragment whose alpha is below `cutoff`, sampling at
/// the hardware's level (the UV's derivatives across the depth target), as an engine's
/// alpha-tested shadow pass does. Exact coverage tests a masked triangle's texels in its
/// setup, which needs direct-test texels for every map it draws into: an exact update with
/// [`crate::ExactOptions::direct_texels`] 0, or whose maps outgrow the direct tests' texel
/// buffer (one storage binding), refuses a masked caster ([`CasterProblem::MaskUnsupported`]),
/// as does the GPU-driven update's vertex-stage fallback.
#[derive(Clone, Debug)]
pub struct AlphaMask<'a> {
    /// The vertex buffer that holds the UVs, indexed as the caster's positions are (it may
    /// be the caster's own `vertices`). Exact coverage reads it as storage
    /// ([`wgpu::BufferUsages::STORAGE`]), the raster passes as a vertex buffer
    /// ([`wgpu::BufferUsages::VERTEX`]).
    pub uvs: wgpu::BufferSlice<'a>,
    /// Where the UV is in each vertex of `uvs`.
    pub uv: UvAttribute,
    /// The mask: a 2D texture of a filterable float format, with the mip levels the engine
    /// samples.
    pub texture: &'a wgpu::TextureView,
    /// A filtering (non-comparison) sampler: its address and filter modes are the mask's.
    pub sampler: &'a wgpu::Sampler,
    /// Alpha below this is a hole; in `[0, 1]` (glTF's default is 0.5).
    pub cutoff: f32,
}

/// One draw of an engine's geometry into the shadow atlas.
#[derive(Clone, Debug)]
pub struct Caster<'a> {
    /// The vertex buffer (a slice of the engine's buffer).
    pub vertices: wgpu::BufferSlice<'a>,
    /// Where the position is in each vertex.
    pub position: PositionAttribute,
    /// The index buffer, or `None` for a non-indexed draw.
    pub indices: Option<CasterIndices<'a>>,
    /// Index range (indexed) or vertex range (non-indexed) to draw, as triangle lists.
    pub range: Range<u32>,
    /// Model-to-world matrix.
    pub model: Mat4,
    /// Bounds in model space; `None` draws the caster for every light and hemisphere.
    pub bounds: Option<BoundingSphere>,
    /// Whether the caster moves or changes between updates. For [`crate::Redraw::Changed`]: a
    /// light that a dynamic caster reaches (now, or at its last update) is redrawn every
    /// update; one that only static casters reach is redrawn only when it changes.
    /// [`crate::Redraw::All`] draws everything, but remembers which lights a dynamic caster
    /// reached for the next cached update.
    pub dynamic: bool,
    /// Which of its triangles cast ([`Faces::Both`] unless it is closed or single-sided).
    pub faces: Faces,
    /// The alpha mask of a foliage card, fence or grille, or `None` for an opaque caster.
    pub mask: Option<AlphaMask<'a>>,
}

/// Per caster uniform of the shadow pass; matches `DpsmCasterParams`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuCasterParams {
    /// Model-to-world matrix, column-major.
    pub model: [[f32; 4]; 4],
    /// The caster's first entry in the instanced pass's instance maps (0 elsewhere).
    pub base: u32,
    /// A masked caster's alpha cutoff (0 for an opaque caster, whose passes do not read it).
    pub cutoff: f32,
    /// Padding to 80 bytes.
    pub _pad: [u32; 2],
}

impl GpuCasterParams {
    /// The record of caster `c` with instance-map base `base`.
    pub(crate) fn of(c: &Caster, base: u32) -> Self {
        Self {
            model: c.model.to_cols_array_2d(),
            base,
            cutoff: c.mask.as_ref().map_or(0.0, |m| m.cutoff),
            _pad: [0; 2],
        }
    }
}

/// Checks one caster against the device's `limits`; `Err` says what is wrong and what to do.
pub(crate) fn check_caster(c: &Caster, limits: &wgpu::Limits) -> Result<(), CasterProblem> {
    let size = match c.position.format {
        wgpu::VertexFormat::Float32x3 => 12,
        wgpu::VertexFormat::Float32x4 => 16,
        wgpu::VertexFormat::Float16x4 => 8,
        f => return Err(CasterProblem::PositionFormat(f)),
    };
    let (offset, stride) = (c.position.offset, c.position.stride);
    if stride == 0 || offset.checked_add(size).is_none_or(|end| end > stride) {
        return Err(CasterProblem::PositionOutsideStride { offset, size, stride });
    }
    if stride > limits.max_vertex_buffer_array_stride as u64 {
        return Err(CasterProblem::StrideOverLimit {
            stride,
            limit: limits.max_vertex_buffer_array_stride,
        });
    }
    if !stride.is_multiple_of(4) || !offset.is_multiple_of(4) || !c.vertices.offset().is_multiple_of(4) {
        return Err(CasterProblem::Misaligned);
    }
    if !c.model.is_finite() {
        return Err(CasterProblem::Model);
    }
    if let Some(b) = c.bounds {
        if !(b.center.is_finite() && b.radius.is_finite() && b.radius >= 0.0) {
            return Err(CasterProblem::Bounds(b));
        }
    }
    if c.range.start > c.range.end {
        return Err(CasterProblem::RangeReversed(c.range.clone()));
    }
    match &c.indices {
        Some(ix) => {
            let index_size = match ix.format {
                wgpu::IndexFormat::Uint16 => 2,
                wgpu::IndexFormat::Uint32 => 4,
            };
            if !ix.buffer.offset().is_multiple_of(index_size) {
                return Err(CasterProblem::IndexOffset(index_size));
            }
            if c.range.end as u64 * index_size > ix.buffer.size() {
                return Err(CasterProblem::IndexRange {
                    range: c.range.clone(),
                    indices: ix.buffer.size() / index_size,
                });
            }
        }
        None if c.range.end > c.range.start => {
            // The last vertex's position must lie inside the vertex slice.
            let need = (c.range.end as u64 - 1) * stride + offset + size;
            if need > c.vertices.size() {
                return Err(CasterProblem::VertexRange {
                    range: c.range.clone(),
                    bytes: c.vertices.size(),
                    needed: need,
                });
            }
        }
        None => {}
    }
    if let Some(m) = &c.mask {
        check_mask(c, size, m, limits)?;
    }
    Ok(())
}

/// The bytes of one UV of `format`, or `None` for a format the passes do not read.
fn uv_size(format: wgpu::VertexFormat) -> Option<u64> {
    match format {
        wgpu::VertexFormat::Float32x2 => Some(8),
        wgpu::VertexFormat::Float16x2 | wgpu::VertexFormat::Unorm16x2 => Some(4),
        _ => None,
    }
}

/// Checks caster `c`'s mask `m` (`position_size`: the bytes of its position) against the
/// device's `limits`: its UV attribute as positions are checked (the raster passes read it as
/// a vertex buffer; its slice holds a UV for every vertex of the caster's vertex slice), its
/// cutoff, and that the texture is one a filtering sampler reads as float.
fn check_mask(
    c: &Caster,
    position_size: u64,
    m: &AlphaMask,
    limits: &wgpu::Limits,
) -> Result<(), CasterProblem> {
    let size = uv_size(m.uv.format).ok_or(CasterProblem::MaskUvFormat(m.uv.format))?;
    let (offset, stride) = (m.uv.offset, m.uv.stride);
    if stride == 0 || offset.checked_add(size).is_none_or(|end| end > stride) {
        return Err(CasterProblem::MaskUvOutsideStride { offset, size, stride });
    }
    if stride > limits.max_vertex_buffer_array_stride as u64 {
        return Err(CasterProblem::StrideOverLimit {
            stride,
            limit: limits.max_vertex_buffer_array_stride,
        });
    }
    if !stride.is_multiple_of(4) || !offset.is_multiple_of(4) || !m.uvs.offset().is_multiple_of(4) {
        return Err(CasterProblem::Misaligned);
    }
    // As many UVs as the vertex slice has positions (an indexed caster may use any of them).
    let positions = c
        .vertices
        .size()
        .checked_sub(c.position.offset + position_size)
        .map_or(0, |rest| rest / c.position.stride + 1);
    let needed = positions
        .checked_sub(1)
        .map_or(0, |last| last * stride + offset + size);
    if needed > m.uvs.size() {
        return Err(CasterProblem::MaskUvRange {
            vertices: positions,
            bytes: m.uvs.size(),
            needed,
        });
    }
    if !(m.cutoff.is_finite() && (0.0..=1.0).contains(&m.cutoff)) {
        return Err(CasterProblem::MaskCutoff(m.cutoff));
    }
    let texture = m.texture.texture();
    let format = texture.format();
    let why = if texture.dimension() != wgpu::TextureDimension::D2 {
        Some("it is not a 2D texture")
    } else if !texture.usage().contains(wgpu::TextureUsages::TEXTURE_BINDING) {
        Some("it lacks TextureUsages::TEXTURE_BINDING")
    } else if format.sample_type(None, None) != Some(wgpu::TextureSampleType::Float { filterable: true }) {
        Some("a filtering sampler cannot read it as float (a depth, integer or unfilterable format)")
    } else {
        None
    };
    match why {
        Some(why) => Err(CasterProblem::MaskTexture { format, why }),
        None => Ok(()),
    }
}

/// Refuses the first masked caster of `casters` for a pass (`what`) that draws no masks.
pub(crate) fn refuse_masks(casters: &[Caster], what: &'static str) -> Result<(), (usize, CasterProblem)> {
    match casters.iter().position(|c| c.mask.is_some()) {
        Some(i) => Err((i, CasterProblem::MaskUnsupported(what))),
        None => Ok(()),
    }
}

/// Checks every caster against the device's `limits`, and that one render's per-caster
/// uniforms (`record_stride` bytes each) fit a buffer; `Err((index, reason))` for the first
/// that cannot be drawn.
pub(crate) fn check_casters(
    casters: &[Caster],
    limits: &wgpu::Limits,
    record_stride: u64,
) -> Result<(), (usize, CasterProblem)> {
    check_record_count(casters.len(), limits, record_stride)?;
    for (i, c) in casters.iter().enumerate() {
        check_caster(c, limits).map_err(|r| (i, r))?;
    }
    Ok(())
}

/// Checks that `count` per-caster uniform records of `record_stride` bytes fit one buffer
/// that dynamic offsets (u32) can address.
pub(crate) fn check_record_count(
    count: usize,
    limits: &wgpu::Limits,
    record_stride: u64,
) -> Result<(), (usize, CasterProblem)> {
    let bytes = (count as u64).next_power_of_two().saturating_mul(record_stride);
    if bytes > limits.max_buffer_size.min(u32::MAX as u64) {
        return Err((
            count.saturating_sub(1),
            CasterProblem::TooMany {
                count: count as u64,
                what: "casters' uniforms",
                bytes,
            },
        ));
    }
    Ok(())
}

/// Each caster's world-space bounding sphere (centre, radius), `None` where it has no bounds.
pub(crate) fn world_bounds(casters: &[Caster]) -> Vec<Option<(Vec3, f32)>> {
    casters.iter().map(world_bound).collect()
}

/// The world bounding sphere of one caster (centre, radius), `None` for an unbounded one.
pub(crate) fn world_bound(c: &Caster) -> Option<(Vec3, f32)> {
    c.bounds.map(|b| {
        let center = (c.model * Vec4::from((b.center, 1.0))).truncate();
        let m = c.model;
        let scale = m
            .x_axis
            .truncate()
            .length()
            .max(m.y_axis.truncate().length())
            .max(m.z_axis.truncate().length());
        (center, b.radius * scale)
    })
}

/// Why a [`Caster`] (or a whole list of them) cannot be drawn.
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
    /// The mask's UV format is not one the passes read.
    #[error("mask UV format {0:?} is not supported; use Float32x2, Float16x2 or Unorm16x2")]
    MaskUvFormat(wgpu::VertexFormat),
    /// The mask's UV does not lie inside one vertex.
    #[error("mask UV at offset {offset} ({size} bytes) does not fit a stride of {stride}")]
    MaskUvOutsideStride {
        /// Byte offset of the UV in the vertex.
        offset: u64,
        /// Bytes of the UV format.
        size: u64,
        /// The UV stride.
        stride: u64,
    },
    /// The mask's UV slice is shorter than the caster's vertex slice.
    #[error("the mask's UV slice ({bytes} bytes) holds fewer than the {vertices} vertices of the vertex slice ({needed} bytes needed)")]
    MaskUvRange {
        /// Vertices in the caster's vertex slice.
        vertices: u64,
        /// The UV slice's size.
        bytes: u64,
        /// The bytes a UV for each vertex needs.
        needed: u64,
    },
    /// The mask's cutoff is NaN or outside `[0, 1]`.
    #[error("mask cutoff {0} is not in [0, 1]")]
    MaskCutoff(f32),
    /// The mask's texture cannot be sampled as a mask.
    #[error("the mask's texture ({format:?}) cannot be a mask: {why}")]
    MaskTexture {
        /// The texture's format.
        format: wgpu::TextureFormat,
        /// What is wrong with it.
        why: &'static str,
    },
    /// This exact update cannot test alpha masks: its maps have no direct-test texels.
    #[error(
        "{0} draws no alpha masks: keep ExactOptions::direct_texels above 0 and the maps within one texel buffer (fewer or smaller tiles), or draw masked casters with Coverage::Raster"
    )]
    MaskUnsupported(&'static str),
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
