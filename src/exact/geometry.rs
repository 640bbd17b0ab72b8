//! A caster's geometry as the exact passes read it: its vertex and index buffers bound as
//! read-only storage windows ([`Window`], [`GeometryKey`]), the bind groups kept per pair of
//! windows, and the per-caster parameters that say where the positions are
//! ([`GpuPullParams`], `DpsmPullParams` in `shaders/vertex_pull.wgsl`).

use std::collections::HashMap;

use crate::caster::{check_caster, Caster, CasterProblem};

/// Per caster uniform of the exact passes; matches `DpsmPullParams`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuPullParams {
    /// Model-to-world matrix, column-major.
    pub model: [[f32; 4]; 4],
    /// First element of the range: an index relative to the bound index words, or a vertex.
    pub first: u32,
    /// Triangles in the range.
    pub triangles: u32,
    /// 0 non-indexed, 1 `Uint16`, 2 `Uint32`.
    pub index_format: u32,
    /// Added to every index.
    pub base_vertex: i32,
    /// Word of the bound vertex buffer where vertex 0's position starts.
    pub vertex_word: u32,
    /// Vertex stride in words.
    pub stride_words: u32,
    /// 0 `Float32x3`, 1 `Float32x4`, 2 `Float16x4`.
    pub position_format: u32,
    /// Which triangles cast: [`crate::Faces::cull_sign`] (0 all; ±1 skips those whose
    /// light-relative corners have `sign × a · (b × c) > 0`).
    pub cull_sign: i32,
    /// The caster's world bounding sphere (centre, radius; radius −1 for an unbounded caster),
    /// which the GPU-driven setup culls each (caster, map) pair by.
    pub bounds: [f32; 4],
}

/// A storage window on a buffer: the buffer, the byte offset and the size bound.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub(crate) struct Window {
    buffer: wgpu::Buffer,
    offset: u64,
    size: u64,
}

impl Window {
    /// The window that holds `slice`: the whole buffer where it fits the binding limit, else
    /// from the slice's start rounded down to the offset alignment. `Err` says what to do.
    pub(crate) fn of(
        slice: &wgpu::BufferSlice<'_>,
        limits: &wgpu::Limits,
        what: &'static str,
    ) -> Result<Self, CasterProblem> {
        let buffer = slice.buffer();
        if !buffer.usage().contains(wgpu::BufferUsages::STORAGE) {
            return Err(CasterProblem::NoStorage(what));
        }
        let limit = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size) & !3;
        let (offset, size) = if buffer.size() <= limit {
            (0, buffer.size() & !3)
        } else {
            let align = limits.min_storage_buffer_offset_alignment as u64;
            let offset = slice.offset() / align * align;
            (offset, (buffer.size() - offset).min(limit) & !3)
        };
        if slice.offset() + slice.size() > offset + size {
            return Err(CasterProblem::SliceOverBinding {
                buffer: what,
                start: slice.offset(),
                end: slice.offset() + slice.size(),
                limit,
            });
        }
        Ok(Self {
            buffer: buffer.clone(),
            offset,
            size,
        })
    }

    pub(crate) fn binding(&self) -> wgpu::BindingResource<'_> {
        wgpu::BindingResource::Buffer(wgpu::BufferBinding {
            buffer: &self.buffer,
            offset: self.offset,
            size: wgpu::BufferSize::new(self.size),
        })
    }
}

/// The geometry bind group of a caster: its vertex window and its index window (the vertex
/// window again for a non-indexed caster). `wgpu::Buffer` hashes by identity, so the key is
/// stable although clippy sees interior mutability in it.
pub(crate) type GeometryKey = (Window, Window);

/// The parameters of caster `c` whose buffers are bound as `vertices` and `indices`.
pub(crate) fn pull_params(c: &Caster, vertices: &Window, indices: &Window) -> GpuPullParams {
    let (first, index_format, base_vertex) = match &c.indices {
        Some(ix) => {
            let size = match ix.format {
                wgpu::IndexFormat::Uint16 => 2,
                wgpu::IndexFormat::Uint32 => 4,
            };
            let first = (ix.buffer.offset() - indices.offset) / size + c.range.start as u64;
            let format = if size == 2 { 1 } else { 2 };
            (first as u32, format, ix.base_vertex)
        }
        None => (c.range.start, 0, 0),
    };
    let position_format = match c.position.format {
        wgpu::VertexFormat::Float32x4 => 1,
        wgpu::VertexFormat::Float16x4 => 2,
        _ => 0,
    };
    GpuPullParams {
        model: c.model.to_cols_array_2d(),
        first,
        triangles: c.range.len() as u32 / 3,
        index_format,
        base_vertex,
        vertex_word: ((c.vertices.offset() - vertices.offset + c.position.offset) / 4) as u32,
        stride_words: (c.position.stride / 4) as u32,
        position_format,
        cull_sign: c.faces.cull_sign(&c.model),
        bounds: crate::caster::world_bound(c).map_or([0.0, 0.0, 0.0, -1.0], |(p, r)| [p.x, p.y, p.z, r]),
    }
}

/// The bind group layout of a caster's geometry in the exact pass's setup: binding 0 its
/// vertex words, binding 1 its index words (read-only storage, compute stage).
pub(crate) fn geometry_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let entry = |binding| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: true },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    };
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("dpsm exact coverage geometry"),
        entries: &[entry(0), entry(1)],
    })
}

/// Keeps in `groups` the geometry bind groups (of `layout`) that `draws` use, making the
/// missing ones and dropping the others (and so their hold on the casters' buffers).
// GeometryKey hashes buffers by identity (see its docs).
#[expect(
    clippy::mutable_key_type,
    reason = "GeometryKey hashes wgpu buffers by identity, which their interior mutability does not change"
)]
pub(crate) fn keep_geometry(
    device: &wgpu::Device,
    groups: &mut HashMap<GeometryKey, wgpu::BindGroup>,
    layout: &wgpu::BindGroupLayout,
    draws: &[(GeometryKey, u32)],
    label: &str,
) {
    let mut kept = HashMap::with_capacity(draws.len().min(64));
    for (key, _) in draws {
        if kept.contains_key(key) {
            continue;
        }
        let group = groups.remove(key).unwrap_or_else(|| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: key.0.binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: key.1.binding(),
                    },
                ],
            })
        });
        kept.insert(key.clone(), group);
    }
    *groups = kept;
}

/// One update's casters as either exact pass reads them: per caster its geometry key and
/// triangles, and its parameters.
#[derive(Default)]
pub(crate) struct Prepared {
    /// Per caster: the windows its geometry bind group holds, and its triangles.
    pub(crate) draws: Vec<(GeometryKey, u32)>,
    /// Per caster: where its positions are (`DpsmPullParams`).
    pub(crate) params: Vec<GpuPullParams>,
}

/// Checks `casters` (as the raster pass does, plus what storage binding needs: the
/// [`Window`]s, and what `also` says of a caster: the record path's batch limit) and lays out
/// their parameters. `Err((index, reason))` for the first caster that cannot be drawn.
pub(crate) fn prepare(
    casters: &[Caster],
    limits: &wgpu::Limits,
    also: impl Fn(&Caster) -> Result<(), CasterProblem>,
) -> Result<Prepared, (usize, CasterProblem)> {
    let mut prepared = Prepared {
        draws: Vec::with_capacity(casters.len()),
        params: Vec::with_capacity(casters.len()),
    };
    for (i, c) in casters.iter().enumerate() {
        check_caster(c, limits)
            .and_then(|()| also(c))
            .map_err(|r| (i, r))?;
        let vertices = Window::of(&c.vertices, limits, "vertex").map_err(|r| (i, r))?;
        let indices = match &c.indices {
            Some(ix) => Window::of(&ix.buffer, limits, "index").map_err(|r| (i, r))?,
            None => vertices.clone(),
        };
        prepared.params.push(pull_params(c, &vertices, &indices));
        let triangles = c.range.len() as u32 / 3;
        prepared.draws.push(((vertices, indices), triangles));
    }
    Ok(prepared)
}
