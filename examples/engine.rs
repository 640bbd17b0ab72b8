//! How an engine takes dpsm: its own renderer, vertex layout, bind groups and WGSL, with
//! dpsm's shadow lookups composed into its shader and dpsm's resources bound beside its own.
//!
//! `cargo run --release --example engine -- [--out PATH] [--frames N]`
//!
//! The scene (a floor, boxes, a pillar) lives in one vertex and one index buffer in the
//! engine's own interleaved layout (position, normal, RGBA8 colour: 28 bytes); each object is an
//! index range of it and a [`Caster`] for dpsm. Three lights circle the pillar; each frame moves
//! them, lets a `Redraw::Changed` update redraw the tiles of the lights that moved, and draws
//! the scene with the engine's pipeline. The frames are written side by side into one PNG.
//! Nothing here uses the test bench: the device and the readback are the engine's own, as
//! small as a headless program needs (`WGPU_BACKEND` and `WGPU_ADAPTER_NAME` choose the
//! adapter, as for the bench's programs).

#![expect(clippy::print_stderr, reason = "a command-line program reports on stderr")]

use std::process::ExitCode;

use dpsm::wgsl::{Bindings, Composer};
use dpsm::{
    BoundingSphere, Caster, CasterIndices, LightId, PositionAttribute, ShadowConfig, ShadowLight, ShadowMaps,
};
use glam::{Mat4, Vec3};

/// The engine's vertex: not dpsm's business, except where the position is.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct EngineVertex {
    position: [f32; 3],
    normal: [f32; 3],
    color: [u8; 4],
}

/// The engine's light record (its own lighting data; `shadow` names the dpsm light).
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct EngineLight {
    position: [f32; 3],
    range: f32,
    color: [f32; 3],
    shadow: u32,
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct EngineCamera {
    view_proj: [[f32; 4]; 4],
    light_count: u32,
    _pad: [u32; 3],
}

/// The engine's shader. Its group 0 holds its camera and lights at bindings 0 and 1, and dpsm's
/// atlas, sampler and shadow lights at 2, 3, 4 (the composer writes those declarations).
const ENGINE_WGSL: &str = r#"
struct EngineCamera {
    view_proj: mat4x4<f32>,
    light_count: u32,
}
struct EngineLight {
    position: vec3<f32>,
    range: f32,
    color: vec3<f32>,
    shadow: u32,
}
@group(0) @binding(0) var<uniform> camera: EngineCamera;
@group(0) @binding(1) var<storage, read> engine_lights: array<EngineLight>;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec3<f32>,
}

@vertex
fn vs_main(@location(0) position: vec3<f32>, @location(1) normal: vec3<f32>, @location(2) color: vec4<f32>) -> VsOut {
    return VsOut(camera.view_proj * vec4<f32>(position, 1.0), position, normal, color.rgb);
}

@fragment
fn fs_main(v: VsOut) -> @location(0) vec4<f32> {
    let n = normalize(v.normal);
    var c = 0.04 * v.color;
    for (var i = 0u; i < camera.light_count; i++) {
        let l = engine_lights[i];
        let to_light = l.position - v.world;
        let d = length(to_light);
        let falloff = clamp(1.0 - d / l.range, 0.0, 1.0);
        let lambert = max(dot(n, to_light / d), 0.0);
        // dpsm: visibility in [0, 1], PCF on the light's settings, turned per pixel.
        let lit = dpsm_shadow(l.shadow, v.world, n, v.clip.xy);
        c += v.color * l.color * lambert * falloff * falloff * lit;
    }
    return vec4<f32>(c, 1.0);
}
"#;

const WIDTH: u32 = 480;
const HEIGHT: u32 = 320;
const COLOR: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

/// Appends an axis-aligned box (centre, half extents) to the mesh: 24 vertices, 36 indices.
fn push_box(v: &mut Vec<EngineVertex>, i: &mut Vec<u16>, c: Vec3, h: Vec3, color: [u8; 4]) {
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            // Two unit axes across the face.
            let (mut u, mut w) = (Vec3::ZERO, Vec3::ZERO);
            u[(axis + 1) % 3] = 1.0;
            w[(axis + 2) % 3] = 1.0;
            let base = v.len() as u16;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let p = c + h * (n + u * a + w * b);
                v.push(EngineVertex {
                    position: p.to_array(),
                    normal: n.to_array(),
                    color,
                });
            }
            // Counter-clockwise seen from outside.
            let quad = if sign > 0.0 {
                [0, 1, 2, 0, 2, 3]
            } else {
                [0, 2, 1, 0, 3, 2]
            };
            i.extend(quad.map(|k| base + k));
        }
    }
}

/// One object of the scene: its index range and its bounds.
struct Object {
    range: std::ops::Range<u32>,
    bounds: BoundingSphere,
}

fn scene() -> (Vec<EngineVertex>, Vec<u16>, Vec<Object>) {
    let (mut v, mut i) = (Vec::new(), Vec::new());
    let mut objects = Vec::new();
    let mut add = |v: &mut Vec<EngineVertex>, i: &mut Vec<u16>, c: Vec3, h: Vec3, color: [u8; 4]| {
        let start = i.len() as u32;
        push_box(v, i, c, h, color);
        objects.push(Object {
            range: start..i.len() as u32,
            bounds: BoundingSphere {
                center: c,
                radius: h.length(),
            },
        });
    };
    add(
        &mut v,
        &mut i,
        Vec3::new(0.0, -0.05, 0.0),
        Vec3::new(5.0, 0.05, 5.0),
        [200, 200, 190, 255],
    );
    add(
        &mut v,
        &mut i,
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.2, 1.0, 0.2),
        [230, 120, 90, 255],
    );
    for k in 0..6 {
        let a = k as f32 * std::f32::consts::TAU / 6.0;
        let c = Vec3::new(2.2 * a.cos(), 0.3, 2.2 * a.sin());
        add(&mut v, &mut i, c, Vec3::splat(0.3), [110, 160, 220, 255]);
    }
    (v, i, objects)
}

/// The lights at time `t` (in turns): three lights circling the pillar at two heights.
fn light_positions(t: f32) -> [Vec3; 3] {
    std::array::from_fn(|k| {
        let a = (t + k as f32 / 3.0) * std::f32::consts::TAU;
        Vec3::new(1.3 * a.cos(), 1.2 + 0.5 * k as f32, 1.3 * a.sin())
    })
}

/// wgpu's native backends answer an error scope at once; a pending one (WebGPU) is not an error.
fn scope_error(future: impl std::future::Future<Output = Option<wgpu::Error>>) -> Option<wgpu::Error> {
    let mut future = std::pin::pin!(future);
    let mut cx = std::task::Context::from_waker(std::task::Waker::noop());
    match future.as_mut().poll(&mut cx) {
        std::task::Poll::Ready(e) => e,
        std::task::Poll::Pending => None,
    }
}

type Error = Box<dyn std::error::Error>;

/// A headless device with what dpsm needs. `WGPU_BACKEND` (`vulkan`, `gl`, ...) restricts the
/// backends and `WGPU_ADAPTER_NAME` picks the first adapter whose name contains it
/// (case-insensitive); otherwise real GPUs come before software ones, and Vulkan before GL.
fn headless_device(required: wgpu::Features) -> Result<(wgpu::Adapter, wgpu::Device, wgpu::Queue), Error> {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::all());
    let name = std::env::var("WGPU_ADAPTER_NAME").ok().map(|s| s.to_lowercase());
    let mut adapters: Vec<wgpu::Adapter> = pollster::block_on(instance.enumerate_adapters(backends))
        .into_iter()
        .filter(|a| a.features().contains(required))
        .filter(|a| {
            name.as_ref()
                .is_none_or(|n| a.get_info().name.to_lowercase().contains(n))
        })
        .collect();
    adapters.sort_by_key(|a| {
        let info = a.get_info();
        let rank = match info.device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Cpu => 3,
            wgpu::DeviceType::Other => 4,
        };
        (rank, info.backend == wgpu::Backend::Gl)
    });
    let adapter = adapters.into_iter().next().ok_or(
        "no GPU adapter with dpsm's features matches WGPU_BACKEND / WGPU_ADAPTER_NAME; on headless \
         Linux install a software Vulkan driver (apt-get install mesa-vulkan-drivers)",
    )?;
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("engine device"),
        required_features: required,
        required_limits: adapter.limits(),
        ..Default::default()
    }))?;
    Ok((adapter, device, queue))
}

/// The texels of an RGBA8 2D texture (mip 0), rows tightly packed.
fn read_rgba8(device: &wgpu::Device, queue: &wgpu::Queue, texture: &wgpu::Texture) -> Result<Vec<u8>, Error> {
    let (width, height) = (texture.width(), texture.height());
    let row = 4 * width;
    let padded = row.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("engine readback"),
        size: padded as u64 * height as u64,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    encoder.copy_texture_to_buffer(
        texture.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded),
                rows_per_image: Some(height),
            },
        },
        texture.size(),
    );
    queue.submit([encoder.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    buffer.map_async(wgpu::MapMode::Read, .., move |r| {
        // The receiver waits below, so the send cannot fail.
        let _ = tx.send(r);
    });
    device.poll(wgpu::PollType::wait_indefinitely())?;
    rx.recv()??;
    let bytes = buffer.get_mapped_range(..)?.to_vec();
    Ok(bytes
        .chunks_exact(padded as usize)
        .flat_map(|r| &r[..row as usize])
        .copied()
        .collect())
}

fn run(out: &str, frames: u32) -> Result<(), Error> {
    use wgpu::util::DeviceExt;
    let (adapter, device, queue) = headless_device(ShadowMaps::REQUIRED_FEATURES)?;
    let (device, queue) = (&device, &queue);
    let info = adapter.get_info();
    eprintln!(
        "adapter: {} ({:?}, {:?})",
        info.name, info.backend, info.device_type
    );
    let gl = info.backend == wgpu::Backend::Gl;

    // The engine's geometry, usable by dpsm's exact pass too (STORAGE).
    let (vertices, indices, objects) = scene();
    let vertex_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("engine vertices"),
        contents: bytemuck::cast_slice(&vertices),
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::STORAGE,
    });
    // u16 indices, padded to a whole number of 4-byte words for the storage binding.
    let mut index_bytes: Vec<u8> = bytemuck::cast_slice(&indices).to_vec();
    index_bytes.resize(index_bytes.len().div_ceil(4) * 4, 0);
    let index_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("engine indices"),
        contents: &index_bytes,
        usage: wgpu::BufferUsages::INDEX | wgpu::BufferUsages::STORAGE,
    });
    let casters: Vec<Caster> = objects
        .iter()
        .map(|o| Caster {
            vertices: vertex_buffer.slice(..),
            position: PositionAttribute {
                format: wgpu::VertexFormat::Float32x3,
                offset: 0,
                stride: size_of::<EngineVertex>() as u64,
            },
            indices: Some(CasterIndices {
                buffer: index_buffer.slice(..),
                format: wgpu::IndexFormat::Uint16,
                base_vertex: 0,
            }),
            range: o.range.clone(),
            model: Mat4::IDENTITY,
            bounds: Some(o.bounds),
            dynamic: false,
            faces: dpsm::Faces::Both,
            mask: None,
        })
        .collect();

    // dpsm: the atlas and one shadow light per engine light.
    let mut shadows = ShadowMaps::new(
        device,
        queue,
        ShadowConfig {
            atlas_size: 2048,
            max_lights: 3,
            ..Default::default()
        },
    )?;
    let colors = [[1.0, 0.55, 0.3], [0.35, 0.7, 1.0], [0.6, 1.0, 0.45]];
    let range = 9.0;
    let ids: Vec<LightId> = light_positions(0.0)
        .iter()
        .map(|&p| shadows.add_light(ShadowLight::new(p, range, 512)))
        .collect::<Result<_, _>>()?;

    // The engine's group 0: its camera and lights, then dpsm's three resources at 2, 3, 4.
    let fragment = wgpu::ShaderStages::FRAGMENT;
    let mut layout_entries = vec![
        wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX | fragment,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        },
        wgpu::BindGroupLayoutEntry {
            binding: 1,
            visibility: fragment,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: true },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        },
    ];
    const DPSM_FIRST_BINDING: u32 = 2;
    layout_entries.extend(ShadowMaps::layout_entries(DPSM_FIRST_BINDING, fragment));
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let group_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("engine frame"),
        entries: &layout_entries,
    });
    let source = Composer::new()
        .shadows(Bindings::new(0, DPSM_FIRST_BINDING))
        .compose(ENGINE_WGSL)?;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("engine lit"),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("engine lit"),
        layout: Some(&device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("engine lit"),
            bind_group_layouts: &[Some(&group_layout)],
            immediate_size: 0,
        })),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: size_of::<EngineVertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Unorm8x4],
            })],
        },
        primitive: wgpu::PrimitiveState {
            cull_mode: Some(wgpu::Face::Back),
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: wgpu::TextureFormat::Depth32Float,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs_main"),
            compilation_options: Default::default(),
            targets: &[Some(COLOR.into())],
        }),
        multiview_mask: None,
        cache: None,
    });
    if let Some(e) = scope_error(scope.pop()) {
        return Err(format!("the engine's pipeline: {e}").into());
    }

    let camera_buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("engine camera"),
        size: size_of::<EngineCamera>() as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let light_buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("engine lights"),
        size: (size_of::<EngineLight>() * ids.len()) as u64,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut entries = vec![
        wgpu::BindGroupEntry {
            binding: 0,
            resource: camera_buffer.as_entire_binding(),
        },
        wgpu::BindGroupEntry {
            binding: 1,
            resource: light_buffer.as_entire_binding(),
        },
    ];
    entries.extend(shadows.bind_group_entries(DPSM_FIRST_BINDING));
    let frame_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("engine frame"),
        layout: &group_layout,
        entries: &entries,
    });

    let aspect = WIDTH as f32 / HEIGHT as f32;
    let view_proj = Mat4::perspective_rh(0.9, aspect, 0.1, 50.0)
        * Mat4::look_at_rh(Vec3::new(5.5, 4.5, 6.5), Vec3::new(0.0, 0.5, 0.0), Vec3::Y);
    queue.write_buffer(
        &camera_buffer,
        0,
        bytemuck::bytes_of(&EngineCamera {
            view_proj: view_proj.to_cols_array_2d(),
            light_count: ids.len() as u32,
            _pad: [0; 3],
        }),
    );
    let target = |format, usage, label| {
        device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d {
                width: WIDTH * frames,
                height: HEIGHT,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    let color = target(
        COLOR,
        wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        "engine colour",
    );
    let depth = target(
        wgpu::TextureFormat::Depth32Float,
        wgpu::TextureUsages::RENDER_ATTACHMENT,
        "engine depth",
    );
    let (color_view, depth_view) = (
        color.create_view(&Default::default()),
        depth.create_view(&Default::default()),
    );

    for frame in 0..frames {
        // Move the lights: dpsm redraws the tiles of lights that changed.
        let positions = light_positions(frame as f32 / (3 * frames) as f32);
        let mut records = Vec::new();
        for ((id, p), color) in ids.iter().zip(positions).zip(colors) {
            shadows.update_light(*id, ShadowLight::new(p, range, 512))?;
            records.push(EngineLight {
                position: p.to_array(),
                range,
                color,
                shadow: id.index(),
            });
        }
        queue.write_buffer(&light_buffer, 0, bytemuck::cast_slice(&records));
        let mut encoder = device.create_command_encoder(&Default::default());
        let stats = shadows.update(
            &mut encoder,
            &casters,
            dpsm::UpdateOptions {
                redraw: dpsm::Redraw::Changed,
                ..Default::default()
            },
        )?;
        eprintln!(
            "frame {frame}: {} tiles redrawn, {} lights unchanged, {} draws",
            stats.hemispheres, stats.skipped, stats.draws
        );
        {
            let load = |first| {
                if first {
                    wgpu::LoadOp::Clear(wgpu::Color {
                        r: 0.01,
                        g: 0.01,
                        b: 0.015,
                        a: 1.0,
                    })
                } else {
                    wgpu::LoadOp::Load
                }
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("engine lit"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &color_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: load(frame == 0),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                ..Default::default()
            });
            // Each frame into its own column of the strip.
            pass.set_viewport((frame * WIDTH) as f32, 0.0, WIDTH as f32, HEIGHT as f32, 0.0, 1.0);
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &frame_group, &[]);
            pass.set_vertex_buffer(0, vertex_buffer.slice(..));
            pass.set_index_buffer(index_buffer.slice(..), wgpu::IndexFormat::Uint16);
            pass.draw_indexed(0..indices.len() as u32, 0, 0..1);
        }
        queue.submit([encoder.finish()]);
        // On wgpu's GL backend (llvmpipe here) the next frame's buffer writes were seen by
        // this frame's draws when nothing waited in between (see docs/design.md, Backends):
        // wait there, as a presenting GL renderer does at its swap.
        if gl {
            device.poll(wgpu::PollType::wait_indefinitely())?;
        }
    }

    let bytes = read_rgba8(device, queue, &color)?;
    image::save_buffer(out, &bytes, WIDTH * frames, HEIGHT, image::ColorType::Rgba8)?;
    eprintln!("wrote {out} ({frames} frames, {}x{HEIGHT} each)", WIDTH);
    Ok(())
}

fn main() -> ExitCode {
    let mut out = String::from("engine.png");
    let mut frames = 3u32;
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let value = args.next();
        match (flag.as_str(), value) {
            ("--out", Some(v)) => out = v,
            ("--frames", Some(v)) => match v.parse::<u32>() {
                Ok(n) if (1..=8).contains(&n) => frames = n,
                _ => {
                    eprintln!("--frames: `{v}` is not a whole number from 1 to 8");
                    return ExitCode::from(2);
                }
            },
            _ => {
                eprintln!("usage: engine [--out PATH] [--frames N]");
                return ExitCode::from(2);
            }
        }
    }
    match run(&out, frames) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
