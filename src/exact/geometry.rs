//! A caster's geometry as the exact passes read it: its vertex and index buffers (and a
//! masked caster's UV buffer) bound as read-only storage windows ([`Window`], [`GeometryKey`])
//! with the mask's texture and sampler, the bind groups kept per key, and the per-caster
//! parameters that say where the positions and UVs are ([`GpuPullParams`], `DpsmPullParams`
//! in `shaders/vertex_pull.wgsl`).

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
    /// Word of the bound UV buffer where vertex 0's UV starts (masked casters).
    pub uv_word: u32,
    /// UV stride in words.
    pub uv_stride_words: u32,
    /// 0 no mask, 1 `Float32x2`, 2 `Float16x2`, 3 `Unorm16x2`.
    pub uv_format: u32,
    /// The mask's cutoff (alpha below it is a hole).
    pub cutoff: f32,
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

/// What a masked caster's geometry bind group adds: the window of its UV buffer, and its
/// texture and sampler.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub(crate) struct MaskKey {
    uvs: Window,
    texture: wgpu::TextureView,
    sampler: wgpu::Sampler,
}

/// The geometry bind group of a caster: its vertex window, its index window (the vertex
/// window again for a non-indexed caster) and its mask, if any. `wgpu::Buffer` and the
/// texture and sampler hash by identity, so the key is stable although clippy sees interior
/// mutability in it.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub(crate) struct GeometryKey {
    pub(crate) vertices: Window,
    pub(crate) indices: Window,
    pub(crate) mask: Option<MaskKey>,
}

/// The parameters of caster `c` whose buffers are bound as `key` says.
pub(crate) fn pull_params(c: &Caster, key: &GeometryKey) -> GpuPullParams {
    let (vertices, indices) = (&key.vertices, &key.indices);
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
        ..mask_params(c, key)
    }
}

/// The mask's fields of [`GpuPullParams`] (the rest default): zero for an opaque caster.
fn mask_params(c: &Caster, key: &GeometryKey) -> GpuPullParams {
    let (Some(m), Some(k)) = (&c.mask, &key.mask) else {
        return GpuPullParams::default();
    };
    GpuPullParams {
        uv_word: ((m.uvs.offset() - k.uvs.offset + m.uv.offset) / 4) as u32,
        uv_stride_words: (m.uv.stride / 4) as u32,
        uv_format: match m.uv.format {
            wgpu::VertexFormat::Float16x2 => 2,
            wgpu::VertexFormat::Unorm16x2 => 3,
            _ => 1,
        },
        cutoff: m.cutoff,
        ..Default::default()
    }
}

/// The bind group layout of a caster's geometry in the exact pass's setup: binding 0 its
/// vertex words, binding 1 its index words, binding 2 its UV words (read-only storage),
/// bindings 3 and 4 its mask's texture and sampler (compute stage). An opaque caster binds
/// its vertex words and [`MaskFallback`] there.
pub(crate) fn geometry_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let words = |binding| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: true },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    };
    let [texture, sampler] = mask_entries();
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("dpsm exact coverage geometry"),
        entries: &[words(0), words(1), words(2), texture, sampler],
    })
}

/// The entries of a mask's texture (binding 3) and sampler (binding 4) in group 2.
fn mask_entries() -> [wgpu::BindGroupLayoutEntry; 2] {
    let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty,
        count: None,
    };
    [
        entry(
            3,
            wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: true },
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
        ),
        entry(4, wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering)),
    ]
}

/// What an opaque caster's geometry bind group holds in the mask's place: a 1 × 1 opaque
/// texture and a sampler, which its pass never reads. Also group 2 of the setup's `refine`
/// stage (`layout`, `group`): it shares the direct test's code with `main`, so its layout
/// names the mask, but its triangles are never masked.
pub(crate) struct MaskFallback {
    view: wgpu::TextureView,
    sampler: wgpu::Sampler,
    pub(crate) layout: wgpu::BindGroupLayout,
    pub(crate) group: wgpu::BindGroup,
}

impl MaskFallback {
    pub(crate) fn new(device: &wgpu::Device) -> Self {
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("dpsm opaque mask"),
            size: wgpu::Extent3d {
                width: 1,
                height: 1,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8Unorm,
            usage: wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        let sampler = device.create_sampler(&Default::default());
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dpsm opaque mask"),
            entries: &mask_entries(),
        });
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("dpsm opaque mask"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::Sampler(&sampler),
                },
            ],
        });
        Self {
            view,
            sampler,
            layout,
            group,
        }
    }
}

/// Keeps in `groups` the geometry bind groups (of `layout`, with the masks where `fallback`
/// is given) that `draws` use, making the missing ones and dropping the others (and so their
/// hold on the casters' buffers). `Err((index, reason))` for the first draw whose group
/// cannot be made.
// GeometryKey hashes buffers by identity (see its docs).
#[expect(
    clippy::mutable_key_type,
    reason = "GeometryKey hashes wgpu buffers by identity, which their interior mutability does not change"
)]
pub(crate) fn keep_geometry(
    device: &wgpu::Device,
    groups: &mut HashMap<GeometryKey, wgpu::BindGroup>,
    (layout, fallback): (&wgpu::BindGroupLayout, Option<&MaskFallback>),
    draws: &[(GeometryKey, u32)],
    label: &str,
) -> Result<(), (usize, CasterProblem)> {
    let mut kept = HashMap::with_capacity(draws.len().min(64));
    for (i, (key, _)) in draws.iter().enumerate() {
        if kept.contains_key(key) {
            continue;
        }
        let group = match groups.remove(key) {
            Some(group) => group,
            None => make_geometry(device, key, (layout, fallback), label).map_err(|r| (i, r))?,
        };
        kept.insert(key.clone(), group);
    }
    *groups = kept;
    Ok(())
}

/// The geometry bind group of `key` in `layout`: with its mask (or `fallback` in the mask's
/// place) where the layout has one (`fallback` given). A mask the layout refuses (a
/// comparison sampler, a view of another dimension) is [`CasterProblem::MaskTexture`]; any
/// other refusal (a destroyed buffer) is left to the update's error scope, as before masks.
fn make_geometry(
    device: &wgpu::Device,
    key: &GeometryKey,
    (layout, fallback): (&wgpu::BindGroupLayout, Option<&MaskFallback>),
    label: &str,
) -> Result<wgpu::BindGroup, CasterProblem> {
    let make = |mask: Option<&MaskKey>| {
        let mut entries = vec![
            wgpu::BindGroupEntry {
                binding: 0,
                resource: key.vertices.binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: key.indices.binding(),
            },
        ];
        if let Some(fallback) = fallback {
            let (uvs, view, sampler) = match mask {
                Some(m) => (&m.uvs, &m.texture, &m.sampler),
                None => (&key.vertices, &fallback.view, &fallback.sampler),
            };
            entries.extend([
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: uvs.binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::TextureView(view),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::Sampler(sampler),
                },
            ]);
        }
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout,
            entries: &entries,
        })
    };
    let Some(mask) = key.mask.as_ref().filter(|_| fallback.is_some()) else {
        return Ok(make(None));
    };
    if let Ok(group) = crate::gpu::scoped(device, || make(Some(mask))) {
        return Ok(group);
    }
    // Refused: the mask's fault where the same group binds with the opaque fallback instead.
    if crate::gpu::scoped(device, || make(None)).is_ok() {
        return Err(CasterProblem::MaskTexture {
            format: mask.texture.texture().format(),
            why: "its view or sampler does not bind as a 2D float texture and a filtering sampler",
        });
    }
    Ok(make(Some(mask)))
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
        let mask = match &c.mask {
            Some(m) => Some(MaskKey {
                uvs: Window::of(&m.uvs, limits, "mask UV").map_err(|r| (i, r))?,
                texture: m.texture.clone(),
                sampler: m.sampler.clone(),
            }),
            None => None,
        };
        let key = GeometryKey {
            vertices,
            indices,
            mask,
        };
        prepared.params.push(pull_params(c, &key));
        let triangles = c.range.len() as u32 / 3;
        prepared.draws.push((key, triangles));
    }
    Ok(prepared)
}
