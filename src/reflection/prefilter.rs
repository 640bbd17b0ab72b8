//! The compute passes that turn a rendered probe into its roughness mip chain
//! (`shaders/pass/prefilter.wgsl`; the algorithm is in the module docs of [`super`]).
//! Every dispatch's views, bind group and parameters are fixed at creation, so an update
//! records them and nothing else.

use std::mem::size_of;

use wgpu::util::DeviceExt;

use super::probe::{level_roughness, lobe_cap_cos, ProbeKind, ProbeSettings, COLOR_FORMAT};

/// `DpsmPrefilter` in `shaders/pass/prefilter.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuPrefilter {
    pub(crate) kind: u32,
    pub(crate) layers: u32,
    pub(crate) src_size: u32,
    pub(crate) dst_size: u32,
    pub(crate) guard_scale: f32,
    pub(crate) alpha: f32,
    pub(crate) cos_max: f32,
    pub(crate) _pad: u32,
}

/// The prefilter shader source.
pub(crate) fn prefilter_wgsl() -> String {
    crate::wgsl::pass("dpsm::pass::prefilter")
}

#[derive(Clone, Copy)]
enum Entry {
    Resolve,
    Downsample,
    Ggx,
}

struct Step {
    entry: Entry,
    bind_group: wgpu::BindGroup,
    groups: [u32; 3],
    // Keeps the parameters alive with the bind group.
    _params: wgpu::Buffer,
}

pub(crate) struct Prefilter {
    resolve: wgpu::ComputePipeline,
    downsample: wgpu::ComputePipeline,
    ggx: wgpu::ComputePipeline,
    steps: Vec<Step>,
    /// Where no dispatch may read and write one texture (wgpu's GL backend): the copies
    /// around the steps (see [`Scratch`]).
    scratch: Option<Scratch>,
}

/// wgpu's GL backend keeps a view's mip range on the texture object itself, so a texture
/// sampled at one level and written as a storage image at another writes nothing there
/// (measured: every prefiltered level came out 0), and six square layers make a GL cube map
/// that storage writes cannot bind. There every box level and every lobe is a texture of its
/// own (one mip, a layer count that is no multiple of six), and copies move level 0 in and the
/// lobes out.
struct Scratch {
    /// Box level `l` in `boxes[l]`.
    boxes: Vec<wgpu::Texture>,
    /// Lobe `l` in `lobes[l]` (`lobes[0]` unused), copied into the probe's level `l`.
    lobes: Vec<wgpu::Texture>,
    /// The probe texture and its level count and layers.
    texture: wgpu::Texture,
    /// Where a cube probe's passes rendered level 0 (GL only; see `ProbeCore::new`): copied
    /// into the probe's level 0 and the box chain. `None`: level 0 is the probe's own.
    cube_capture: Option<wgpu::Texture>,
    levels: u32,
    layers: u32,
}

fn level_view(texture: &wgpu::Texture, level: u32, layers: std::ops::Range<u32>) -> wgpu::TextureView {
    texture.create_view(&wgpu::TextureViewDescriptor {
        label: Some("dpsm probe level"),
        dimension: Some(wgpu::TextureViewDimension::D2Array),
        base_mip_level: level,
        mip_level_count: Some(1),
        base_array_layer: layers.start,
        array_layer_count: Some(layers.end - layers.start),
        ..Default::default()
    })
}

impl Prefilter {
    /// The steps for `texture`; `capture` is where a paraboloid probe's passes render (level
    /// 0 is resolved from it), `None` for a cube probe (whose passes render level 0 itself).
    pub(crate) fn new(
        device: &wgpu::Device,
        texture: &wgpu::Texture,
        capture: Option<&wgpu::Texture>,
        kind: ProbeKind,
        settings: &ProbeSettings,
        guard_scale: f32,
        levels: u32,
    ) -> Prefilter {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dpsm prefilter"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: wgpu::BufferSize::new(size_of::<GpuPrefilter>() as u64),
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: false },
                        view_dimension: wgpu::TextureViewDimension::D2Array,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::StorageTexture {
                        access: wgpu::StorageTextureAccess::WriteOnly,
                        format: COLOR_FORMAT,
                        view_dimension: wgpu::TextureViewDimension::D2Array,
                    },
                    count: None,
                },
            ],
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("dpsm prefilter"),
            source: wgpu::ShaderSource::Wgsl(prefilter_wgsl().into()),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("dpsm prefilter"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("dpsm prefilter"),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let layers = kind.targets();
        let size = settings.size;
        let side = |level: u32| (size >> level).max(1);
        let mut steps = Vec::new();
        let mut step =
            |entry: Entry, params: GpuPrefilter, src: wgpu::TextureView, dst: wgpu::TextureView| {
                let buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("dpsm prefilter params"),
                    contents: bytemuck::bytes_of(&params),
                    usage: wgpu::BufferUsages::UNIFORM,
                });
                let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("dpsm prefilter"),
                    layout: &layout,
                    entries: &[
                        wgpu::BindGroupEntry {
                            binding: 0,
                            resource: buffer.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 1,
                            resource: wgpu::BindingResource::TextureView(&src),
                        },
                        wgpu::BindGroupEntry {
                            binding: 2,
                            resource: wgpu::BindingResource::TextureView(&dst),
                        },
                    ],
                });
                let groups = [params.dst_size.div_ceil(8), params.dst_size.div_ceil(8), layers];
                steps.push(Step {
                    entry,
                    bind_group,
                    groups,
                    _params: buffer,
                });
            };
        let base = GpuPrefilter {
            kind: kind.index(),
            layers,
            guard_scale,
            ..Default::default()
        };
        // A layer count that is no multiple of six keeps GL from making a cube map.
        let gl = device.adapter_info().backend == wgpu::Backend::Gl;
        let scratch = gl.then(|| {
            let make = |label, level: u32| {
                device.create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: wgpu::Extent3d {
                        width: side(level),
                        height: side(level),
                        depth_or_array_layers: if layers.is_multiple_of(6) {
                            layers + 1
                        } else {
                            layers
                        },
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format: COLOR_FORMAT,
                    usage: wgpu::TextureUsages::TEXTURE_BINDING
                        | wgpu::TextureUsages::STORAGE_BINDING
                        | wgpu::TextureUsages::COPY_SRC
                        | wgpu::TextureUsages::COPY_DST,
                    view_formats: &[],
                })
            };
            Scratch {
                boxes: (0..levels).map(|l| make("dpsm prefilter box", l)).collect(),
                lobes: (0..levels).map(|l| make("dpsm prefilter lobe", l)).collect(),
                texture: texture.clone(),
                cube_capture: capture.filter(|_| kind == ProbeKind::Cube).cloned(),
                levels,
                layers,
            }
        });
        if let Some(capture) = capture.filter(|_| kind == ProbeKind::Paraboloid) {
            step(
                Entry::Resolve,
                GpuPrefilter {
                    src_size: size,
                    dst_size: size,
                    ..base
                },
                level_view(capture, 0, 0..layers),
                level_view(texture, 0, 0..layers),
            );
        }
        // The box chain, finest first; then the lobes, coarsest first, each reading the box
        // level just above it before that level is overwritten by its own lobe.
        // Where the box chain's level `l` is read and written, and where lobe `l` goes: a view
        // of that level.
        let box_level = |l: u32| match &scratch {
            Some(sc) => level_view(&sc.boxes[l as usize], 0, 0..layers),
            None => level_view(texture, l, 0..layers),
        };
        let lobe_level = |l: u32| match &scratch {
            Some(sc) => level_view(&sc.lobes[l as usize], 0, 0..layers),
            None => level_view(texture, l, 0..layers),
        };
        for level in 1..levels {
            step(
                Entry::Downsample,
                GpuPrefilter {
                    src_size: side(level - 1),
                    dst_size: side(level),
                    ..base
                },
                box_level(level - 1),
                box_level(level),
            );
        }
        for level in (1..levels).rev() {
            let roughness = level_roughness(level, levels);
            let alpha = roughness * roughness;
            step(
                Entry::Ggx,
                GpuPrefilter {
                    src_size: side(level - 1),
                    dst_size: side(level),
                    alpha,
                    cos_max: lobe_cap_cos(alpha),
                    ..base
                },
                box_level(level - 1),
                lobe_level(level),
            );
        }
        Prefilter {
            resolve: pipeline("resolve"),
            downsample: pipeline("downsample"),
            ggx: pipeline("ggx"),
            steps,
            scratch,
        }
    }

    /// Records every step into one compute pass (with [`Scratch`]: the resolve, the copy of
    /// level 0 into the box chain, the other steps, and the copies of the lobes out).
    pub(crate) fn record(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        timestamp_writes: Option<wgpu::ComputePassTimestampWrites<'_>>,
    ) {
        let resolves = self
            .steps
            .iter()
            .take_while(|s| matches!(s.entry, Entry::Resolve))
            .count();
        let split = if self.scratch.is_some() { resolves } else { 0 };
        // With scratch textures the copies into the box chain come before the first step that
        // is not a resolve, so the pass is split there (a cube probe has no resolve).
        let (first, rest) = self.steps.split_at(split);
        let mut timestamp_writes = timestamp_writes;
        for (part, steps) in [first, rest].into_iter().enumerate() {
            if steps.is_empty() {
                continue;
            }
            if part == 1 {
                if let Some(sc) = &self.scratch {
                    let level0 = sc.cube_capture.as_ref().unwrap_or(&sc.texture);
                    copy_level(encoder, (level0, 0), (&sc.boxes[0], 0), sc.layers);
                    if let Some(capture) = &sc.cube_capture {
                        copy_level(encoder, (capture, 0), (&sc.texture, 0), sc.layers);
                    }
                }
            }
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("dpsm probe prefilter"),
                timestamp_writes: timestamp_writes.take(),
            });
            for s in steps {
                pass.set_pipeline(match s.entry {
                    Entry::Resolve => &self.resolve,
                    Entry::Downsample => &self.downsample,
                    Entry::Ggx => &self.ggx,
                });
                pass.set_bind_group(0, &s.bind_group, &[]);
                pass.dispatch_workgroups(s.groups[0], s.groups[1], s.groups[2]);
            }
        }
        if let Some(sc) = &self.scratch {
            for level in 1..sc.levels {
                copy_level(
                    encoder,
                    (&sc.lobes[level as usize], 0),
                    (&sc.texture, level),
                    sc.layers,
                );
            }
        }
    }
}

/// Copies the first `layers` layers of (texture, level) `src` to `dst`, levels of one size,
/// a layer per copy (wgpu's GL backend copies one layer per command).
fn copy_level(
    encoder: &mut wgpu::CommandEncoder,
    src: (&wgpu::Texture, u32),
    dst: (&wgpu::Texture, u32),
    layers: u32,
) {
    fn at((texture, mip_level): (&wgpu::Texture, u32), layer: u32) -> wgpu::TexelCopyTextureInfo<'_> {
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level,
            origin: wgpu::Origin3d { x: 0, y: 0, z: layer },
            aspect: wgpu::TextureAspect::All,
        }
    }
    let side = (src.0.width() >> src.1).max(1);
    for layer in 0..layers {
        encoder.copy_texture_to_texture(
            at(src, layer),
            at(dst, layer),
            wgpu::Extent3d {
                width: side,
                height: side,
                depth_or_array_layers: 1,
            },
        );
    }
}

#[cfg(test)]
mod tests {
    use std::mem::{offset_of, size_of};

    use super::{prefilter_wgsl, GpuPrefilter};

    #[test]
    fn prefilter_params_match_the_wgsl_struct() {
        let source = prefilter_wgsl();
        let module =
            naga::front::wgsl::parse_str(&source).unwrap_or_else(|e| panic!("{}", e.emit_to_string(&source)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}", e.emit_to_string(&source)));
        let (members, span) = module
            .types
            .iter()
            .find_map(|(_, ty)| match (&ty.name, &ty.inner) {
                (Some(n), naga::TypeInner::Struct { members, span }) if n == "DpsmPrefilter" => {
                    Some((members.clone(), *span))
                }
                _ => None,
            })
            .expect("DpsmPrefilter in the WGSL");
        assert_eq!(span as usize, size_of::<GpuPrefilter>());
        let offset = |name: &str| {
            members
                .iter()
                .find(|m| m.name.as_deref() == Some(name))
                .unwrap()
                .offset as usize
        };
        assert_eq!(offset("kind"), offset_of!(GpuPrefilter, kind));
        assert_eq!(offset("src_size"), offset_of!(GpuPrefilter, src_size));
        assert_eq!(offset("dst_size"), offset_of!(GpuPrefilter, dst_size));
        assert_eq!(offset("guard_scale"), offset_of!(GpuPrefilter, guard_scale));
        assert_eq!(offset("alpha"), offset_of!(GpuPrefilter, alpha));
        assert_eq!(offset("cos_max"), offset_of!(GpuPrefilter, cos_max));
    }
}
