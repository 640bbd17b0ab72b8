//! Shared test helpers: a device, and a compute dispatch for running WGSL functions.
#![allow(dead_code, reason = "each test uses some of the helpers")]

use dpsm::{Caster, CasterIndices, PositionAttribute, ShadowMaps};
use dpsm_bench::gpu::{self, GpuContext};
use dpsm_bench::scene::Mesh;
use glam::Mat4;
use wgpu::util::DeviceExt;

pub mod picture;

/// A headless device with what dpsm needs; fails the test with the install hint when none.
pub fn gpu() -> GpuContext {
    std::env::set_var(
        "XDG_RUNTIME_DIR",
        std::env::var("XDG_RUNTIME_DIR").unwrap_or_else(|_| "/tmp".into()),
    );
    GpuContext::new_headless(ShadowMaps::REQUIRED_FEATURES).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs `entry` of the compute shader `source` once per element of `count` (workgroup size 64
/// in the shader): group 0 binding 0.. are `inputs` (read-only storage), the next binding the
/// output (`output_len` bytes, read-write storage); `extra` is bound at group 1. Returns the
/// output bytes.
pub fn dispatch(
    ctx: &GpuContext,
    source: &str,
    entry: &str,
    inputs: &[&[u8]],
    output_len: u64,
    count: u32,
    extra: Option<(&wgpu::BindGroupLayout, &wgpu::BindGroup)>,
) -> Vec<u8> {
    let device = &ctx.device;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("test compute"),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let mut entries = Vec::new();
    for i in 0..=inputs.len() {
        entries.push(wgpu::BindGroupLayoutEntry {
            binding: i as u32,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage {
                    read_only: i < inputs.len(),
                },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        });
    }
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: None,
        entries: &entries,
    });
    let buffers: Vec<wgpu::Buffer> = inputs
        .iter()
        .map(|bytes| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents: bytes,
                usage: wgpu::BufferUsages::STORAGE,
            })
        })
        .collect();
    let output = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: output_len,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let readback = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: output_len,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut bg_entries: Vec<wgpu::BindGroupEntry> = buffers
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource: b.as_entire_binding(),
        })
        .collect();
    bg_entries.push(wgpu::BindGroupEntry {
        binding: inputs.len() as u32,
        resource: output.as_entire_binding(),
    });
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &layout,
        entries: &bg_entries,
    });
    let mut layouts = vec![Some(&layout)];
    if let Some((l, _)) = extra {
        layouts.push(Some(l));
    }
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: None,
        bind_group_layouts: &layouts,
        immediate_size: 0,
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: None,
        layout: Some(&pipeline_layout),
        module: &module,
        entry_point: Some(entry),
        compilation_options: Default::default(),
        cache: None,
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind_group, &[]);
        if let Some((_, g)) = extra {
            pass.set_bind_group(1, g, &[]);
        }
        let groups = count.div_ceil(64);
        let max = device.limits().max_compute_workgroups_per_dimension;
        pass.dispatch_workgroups(groups.min(max), groups.div_ceil(max), 1);
    }
    encoder.copy_buffer_to_buffer(&output, 0, &readback, 0, output_len);
    ctx.queue.submit([encoder.finish()]);
    gpu::read_buffer(device, &readback).expect("readback")
}

/// Deterministic xorshift64* generator, so tests need no dependency and repeat exactly.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in [0, 1).
    pub fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// A uniformly distributed unit vector.
    pub fn unit(&mut self) -> glam::Vec3 {
        let z = 2.0 * self.f32() - 1.0;
        let a = std::f32::consts::TAU * self.f32();
        let r = (1.0 - z * z).max(0.0).sqrt();
        glam::Vec3::new(r * a.cos(), r * a.sin(), z)
    }
}

/// The path of the built example `name` of this package: cargo puts every package's examples in
/// `target/<profile>/examples`, beside the folder of the integration tests (`deps`), and
/// `cargo test` builds them first.
pub fn example_binary(name: &str) -> std::path::PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target profile folder");
    let path = dir
        .join("examples")
        .join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(
        path.exists(),
        "{} is missing: run the tests with `cargo test`, which builds the examples",
        path.display()
    );
    path
}

/// A colour target (readable) and a depth target of one size, for render tests.
pub struct Targets {
    pub color: wgpu::Texture,
    pub depth: wgpu::Texture,
}

impl Targets {
    /// `width × height` targets: colour in `format` (4 bytes a texel), depth in the forward
    /// renderer's format.
    pub fn new(device: &wgpu::Device, width: u32, height: u32, format: wgpu::TextureFormat) -> Self {
        let target =
            |format, usage| gpu::target_texture(device, "test target", (width, height), format, usage);
        Self {
            color: target(
                format,
                wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            ),
            depth: target(
                dpsm_bench::lighting::DEPTH_FORMAT,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            ),
        }
    }

    pub fn color_view(&self) -> wgpu::TextureView {
        self.color.create_view(&Default::default())
    }

    pub fn depth_view(&self) -> wgpu::TextureView {
        self.depth.create_view(&Default::default())
    }

    /// The colour target's texels, rows tightly packed.
    pub fn read(&self, device: &wgpu::Device, queue: &wgpu::Queue) -> Vec<u8> {
        gpu::read_texture(device, queue, &self.color, wgpu::TextureAspect::All, 4).expect("readback")
    }
}

/// `mesh`'s packed positions and `u32` indices in buffers a caster can take (VERTEX / INDEX and
/// STORAGE, for either coverage mode).
pub fn mesh_buffers(device: &wgpu::Device, mesh: &Mesh) -> (wgpu::Buffer, wgpu::Buffer) {
    let positions: Vec<[f32; 3]> = mesh.vertices.iter().map(|v| v.position).collect();
    let buffer = |contents: &[u8], usage| {
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: None,
            contents,
            usage: usage | wgpu::BufferUsages::STORAGE,
        })
    };
    (
        buffer(bytemuck::cast_slice(&positions), wgpu::BufferUsages::VERTEX),
        buffer(bytemuck::cast_slice(&mesh.indices), wgpu::BufferUsages::INDEX),
    )
}

/// A static, unbounded caster of all of `mesh` in [`mesh_buffers`]' `vb` and `ib`.
pub fn mesh_caster<'a>(vb: &'a wgpu::Buffer, ib: &'a wgpu::Buffer, mesh: &Mesh) -> Caster<'a> {
    Caster {
        vertices: vb.slice(..),
        position: PositionAttribute::PACKED_F32X3,
        indices: Some(CasterIndices {
            buffer: ib.slice(..),
            format: wgpu::IndexFormat::Uint32,
            base_vertex: 0,
        }),
        range: 0..mesh.indices.len() as u32,
        model: Mat4::IDENTITY,
        bounds: None,
        dynamic: false,
        faces: dpsm::Faces::Both,
        mask: None,
    }
}

/// A white, two-sided object of mesh `mesh` placed by `model`, for the shadow tests' scenes.
pub fn plain_object(mesh: usize, model: Mat4) -> dpsm_bench::scene::Object {
    dpsm_bench::scene::Object {
        mesh,
        model,
        albedo: glam::Vec3::ONE,
        shininess: 1.0,
        metallic: 0.0,
        roughness: 0.5,
        texture: None,
        faces: dpsm::Faces::Both,
        mask: None,
    }
}

/// A sphere of `radius` centred at `centre` over a 12 m floor at y = 0 (48 × 48 cells), no
/// lights: the analytic scene of the shadow tests.
pub fn sphere_over_plane(radius: f32, centre: glam::Vec3) -> dpsm_bench::scene::Scene {
    use dpsm_bench::scene::Scene;
    use glam::Vec3;
    let object = plain_object;
    Scene {
        meshes: vec![
            Mesh::sphere(radius, 128, 64),
            Mesh::grid(
                Vec3::new(-6.0, 0.0, 6.0),
                Vec3::X * 12.0,
                Vec3::NEG_Z * 12.0,
                48,
                48,
            ),
        ],
        objects: vec![
            object(0, Mat4::from_translation(centre)),
            object(1, Mat4::IDENTITY),
        ],
        textures: vec![],
        lights: vec![],
        name: "sphere over a plane".into(),
        camera: dpsm_bench::lighting::Camera {
            eye: Vec3::ONE,
            target: Vec3::ZERO,
            fov_y: 1.0,
            near: 0.1,
            far: 10.0,
        },
    }
}

/// The paraboloid atlas of `lights` (one 256² tile per hemisphere, a 1024² atlas, at most 8
/// lights) over `casters`, drawn on `path` in the coverage mode and exact tuning given, as
/// depth bits, with what the exact setup counted (zero for raster or the GPU-driven path).
/// `None` where the device cannot run that coverage mode.
pub fn paraboloid_atlas(
    ctx: &GpuContext,
    lights: &[dpsm_bench::lighting::PointLight],
    casters: &[Caster],
    (coverage, exact): (dpsm::Coverage, dpsm::ExactOptions),
    path: dpsm::UpdatePath,
) -> Option<(Vec<u32>, dpsm::ExactWork)> {
    let (device, queue) = (&ctx.device, &ctx.queue);
    let made = ShadowMaps::new(
        device,
        queue,
        dpsm::ShadowConfig {
            atlas_size: 1024,
            max_lights: lights.len() as u32,
            coverage,
            exact,
            ..Default::default()
        },
    );
    // Only what the device lacks skips: a shader or pipeline that wgpu rejects is a bug, and
    // a test that skipped on it would pass.
    let mut shadows = match made {
        Ok(shadows) => shadows,
        Err(dpsm::ShadowError::ExactUnsupported | dpsm::ShadowError::MissingFeature(_)) => return None,
        Err(e) => panic!("the shadow maps could not be made: {e}"),
    };
    if !shadows.supports(path) {
        return None;
    }
    for l in lights {
        shadows.add_light(l.shadow_light(256)).unwrap();
    }
    let counters = dpsm::WorkCounters::new(device, 64);
    let mut encoder = device.create_command_encoder(&Default::default());
    let options = dpsm::UpdateOptions {
        path,
        counters: Some(&counters),
        ..Default::default()
    };
    shadows.update(&mut encoder, casters, options).unwrap();
    queue.submit([encoder.finish()]);
    let work = shadows.read_exact_work().unwrap().unwrap_or_default();
    let atlas = gpu::read_depths(device, queue, shadows.atlas_texture()).unwrap();
    Some((atlas.iter().map(|d| d.to_bits()).collect(), work))
}
