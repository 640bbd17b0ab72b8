//! The direct path of the exact setup: where a small triangle's hits go, and how they reach the
//! atlas.
//!
//! Most triangles of a dense mesh hold no more than a few texel centres in a tile. Drawing
//! each as a record costs a quad and, on a tiled or software rasterizer, a block of fragments
//! per quad, most of them discarded. For a triangle whose bound holds at most
//! [`crate::ExactOptions::direct_texels`] centres the setup thread tests each centre's ray
//! itself (`direct` in `shaders/pass/exact_setup.wgsl`) and keeps the nearest hit in a **texel
//! buffer**: one `u32` per texel of every redrawn tile, tile after tile in rows, holding 0 or
//! the inverted bits of a depth. Non-negative floats order as their bits, so `atomicMax` of the
//! inverted bits keeps the nearest depth and a buffer cleared to zero means "no hit".
//!
//! The **resolve** (`shaders/pass/exact_resolve.wgsl`) draws one quad per tile: with depth
//! compare `Always` it replaces the tile's clear (a texel nobody hit gets depth 1); after a
//! later batch's setup it merges with `LessEqual` instead. The record path's fragments are
//! depth tested against what it wrote, so the atlas keeps the nearest of both.
//!
//! A map whose texels do not fit one storage binding gets [`NO_TEXELS`]: its triangles are
//! all recorded, as with `direct_texels: 0`.

use crate::atlas::TileRect;

/// The `texel_base` of a map that has no entries in the texel buffer.
pub(crate) const NO_TEXELS: u32 = u32::MAX;

/// One resolve quad, an instance of `shaders/pass/exact_resolve.wgsl`'s strip.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuResolveTile {
    /// The tile's corners in atlas clip space: left, bottom, right, top.
    pub(crate) clip: [f32; 4],
    /// The tile's top-left texel, its side and its first entry in the texel buffer.
    pub(crate) tile: [u32; 4],
}

/// Bytes of one [`GpuResolveTile`].
pub(crate) const RESOLVE_TILE_BYTES: u64 = std::mem::size_of::<GpuResolveTile>() as u64;

/// Where each tile's texels start in the buffer, and how many entries the buffer needs: tiles
/// in order, each `size²` entries after the last that fitted; a tile that would take the
/// buffer past `limit` entries (or `direct` false) gets [`NO_TEXELS`].
pub(crate) fn texel_bases(tiles: &[TileRect], limit: u64, direct: bool) -> (Vec<u32>, u64) {
    let mut total = 0u64;
    let bases = tiles
        .iter()
        .map(|t| {
            let texels = t.size as u64 * t.size as u64;
            if !direct || total + texels > limit.min(NO_TEXELS as u64) {
                return NO_TEXELS;
            }
            let base = total as u32;
            total += texels;
            base
        })
        .collect();
    (bases, total)
}

/// The resolve quads of the tiles that have texel entries (`bases` from [`texel_bases`]) in an
/// atlas of `atlas_size` texels.
pub(crate) fn resolve_tiles(tiles: &[TileRect], bases: &[u32], atlas_size: u32) -> Vec<GpuResolveTile> {
    let a = atlas_size as f32;
    tiles
        .iter()
        .zip(bases)
        .filter(|(_, &b)| b != NO_TEXELS)
        .map(|(t, &b)| {
            let (x0, y0) = (t.x as f32, t.y as f32);
            let (x1, y1) = (x0 + t.size as f32, y0 + t.size as f32);
            GpuResolveTile {
                clip: [
                    2.0 * x0 / a - 1.0,
                    1.0 - 2.0 * y1 / a,
                    2.0 * x1 / a - 1.0,
                    1.0 - 2.0 * y0 / a,
                ],
                tile: [t.x, t.y, t.size, b],
            }
        })
        .collect()
}

/// The resolve's two pipelines (`fs_replace` with compare `Always`, `fs_merge` with
/// `LessEqual`) into `format` depth targets, and the layout of their one bind group (the texel
/// buffer, read-only storage in the fragment stage).
pub(crate) fn resolve_pipelines(
    device: &wgpu::Device,
    format: wgpu::TextureFormat,
) -> (wgpu::BindGroupLayout, wgpu::RenderPipeline, wgpu::RenderPipeline) {
    let label = "dpsm exact resolve";
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &[crate::gpu::storage_entry(0, true, wgpu::ShaderStages::FRAGMENT)],
    });
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &[Some(&layout)],
        immediate_size: 0,
    });
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(crate::wgsl::pass("dpsm::pass::exact_resolve").into()),
    });
    let attributes = wgpu::vertex_attr_array![0 => Float32x4, 1 => Uint32x4];
    let pipeline = |entry: &str, compare| {
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(label),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: RESOLVE_TILE_BYTES,
                    step_mode: wgpu::VertexStepMode::Instance,
                    attributes: &attributes,
                })],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleStrip,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format,
                depth_write_enabled: Some(true),
                depth_compare: Some(compare),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                targets: &[],
            }),
            multiview_mask: None,
            cache: None,
        })
    };
    let replace = pipeline("fs_replace", wgpu::CompareFunction::Always);
    let merge = pipeline("fs_merge", wgpu::CompareFunction::LessEqual);
    (layout, replace, merge)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tile(x: u32, y: u32, size: u32) -> TileRect {
        TileRect { x, y, size }
    }

    #[test]
    fn bases_pack_tiles_in_order_and_skip_what_does_not_fit() {
        let tiles = [tile(0, 0, 4), tile(4, 0, 2), tile(0, 4, 8), tile(6, 0, 2)];
        // 16 + 4 fit in 24; the 64 of the third do not; the fourth's 4 still do.
        let (bases, total) = texel_bases(&tiles, 24, true);
        assert_eq!(bases, vec![0, 16, NO_TEXELS, 20]);
        assert_eq!(total, 24);
        let (bases, total) = texel_bases(&tiles, 1 << 20, false);
        assert_eq!(bases, vec![NO_TEXELS; 4]);
        assert_eq!(total, 0);
    }

    #[test]
    fn a_resolve_quad_covers_its_tile_and_nothing_else() {
        // Tile (64, 32) of side 32 in a 128 atlas: x in [64, 96], y in [32, 64] texels.
        let quads = resolve_tiles(&[tile(64, 32, 32), tile(0, 0, 32)], &[7, NO_TEXELS], 128);
        assert_eq!(quads.len(), 1);
        assert_eq!(quads[0].clip, [0.0, 0.0, 0.5, 0.5]);
        assert_eq!(quads[0].tile, [64, 32, 32, 7]);
    }
}
