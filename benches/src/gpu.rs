//! Headless GPU context and the small readback and timing helpers the examples and tests share,
//! and a dynamic-offset uniform array for the forward renderer and the G-buffer.
//!
//! An engine brings its own `wgpu::Device`; this module is for programs that do not have one.

use std::time::Duration;

/// Errors while finding a GPU or reading results back.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GpuError {
    /// No adapter matched; the message says what to install.
    #[error(
        "no GPU adapter found{filter}. On headless Linux install a software Vulkan driver \
         (`apt-get install mesa-vulkan-drivers`); WGPU_BACKEND and WGPU_ADAPTER_NAME narrow the \
         choice (adapters seen: {seen})"
    )]
    NoAdapter {
        /// The environment filters in force, as text.
        filter: String,
        /// Names of the adapters that were enumerated, comma-separated, or "none".
        seen: String,
    },
    /// The adapter refused the device, usually because a required feature is missing.
    #[error("the adapter `{adapter}` could not open a device: {source}")]
    RequestDevice {
        /// Adapter name.
        adapter: String,
        /// wgpu's reason.
        source: wgpu::RequestDeviceError,
    },
    /// A shader of the bench did not compose (a bug in its WGSL imports or bindings).
    #[error("composing a bench shader failed: {0}")]
    Compose(#[from] dpsm::wgsl::ComposeError),
    /// Waiting for the GPU failed (device lost or timed out).
    #[error("waiting for the GPU failed: {0}")]
    Poll(#[from] wgpu::PollError),
    /// Mapping a readback buffer failed.
    #[error("mapping a readback buffer failed: {0}")]
    Map(String),
}

/// A device and queue on an adapter chosen from the environment, for headless programs.
pub struct GpuContext {
    /// The instance the adapter came from.
    pub instance: wgpu::Instance,
    /// The chosen adapter.
    pub adapter: wgpu::Adapter,
    /// The device, with every optional feature that dpsm can use and the adapter has.
    pub device: wgpu::Device,
    /// The device's queue.
    pub queue: wgpu::Queue,
}

/// The optional features dpsm asks for when the adapter has them.
pub const OPTIONAL_FEATURES: wgpu::Features = wgpu::Features::TIMESTAMP_QUERY
    .union(wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS)
    .union(wgpu::Features::MULTIVIEW)
    .union(wgpu::Features::INDIRECT_FIRST_INSTANCE)
    .union(wgpu::Features::PIPELINE_STATISTICS_QUERY)
    .union(wgpu::Features::SHADER_EARLY_DEPTH_TEST);

impl GpuContext {
    /// Opens a headless device. `WGPU_BACKEND` (e.g. `vulkan`, `gl`) restricts the backends and
    /// `WGPU_ADAPTER_NAME` picks the first adapter whose name contains it (case-insensitive);
    /// otherwise the highest-performance adapter that has `required` is taken.
    /// Requests `required` plus whatever of [`OPTIONAL_FEATURES`] the adapter has, and the
    /// adapter's own limits. Prints the chosen adapter to stderr, so a run's log says what
    /// rendered it.
    ///
    /// # Errors
    /// [`GpuError::NoAdapter`] when nothing matches (with what to install),
    /// [`GpuError::RequestDevice`] when the device cannot be opened.
    pub fn new_headless(required: wgpu::Features) -> Result<Self, GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        Self::open(instance, required, None)
    }

    /// [`Self::new_headless`] for a program with a window: `instance` was made with the
    /// window's display handle and `surface` from the window, and only adapters that can
    /// present to `surface` are candidates.
    ///
    /// # Errors
    /// As [`Self::new_headless`].
    pub fn new_for_surface(
        instance: wgpu::Instance,
        surface: &wgpu::Surface<'_>,
        required: wgpu::Features,
    ) -> Result<Self, GpuError> {
        Self::open(instance, required, Some(surface))
    }

    fn open(
        instance: wgpu::Instance,
        required: wgpu::Features,
        surface: Option<&wgpu::Surface<'_>>,
    ) -> Result<Self, GpuError> {
        let backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::all());
        let name_filter = std::env::var("WGPU_ADAPTER_NAME").ok().map(|s| s.to_lowercase());
        let adapters = pollster::block_on(instance.enumerate_adapters(backends));
        let seen: Vec<String> = adapters
            .iter()
            .map(|a| format!("{} ({:?})", a.get_info().name, a.get_info().backend))
            .collect();
        let rank = |t: wgpu::DeviceType| match t {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Cpu => 3,
            wgpu::DeviceType::Other => 4,
        };
        let mut candidates: Vec<wgpu::Adapter> = adapters
            .into_iter()
            .filter(|a| a.features().contains(required))
            .filter(|a| surface.is_none_or(|s| a.is_surface_supported(s)))
            .filter(|a| match &name_filter {
                Some(f) => a.get_info().name.to_lowercase().contains(f),
                None => true,
            })
            .collect();
        // Prefer real GPUs, and Vulkan over GL on the same device (GL lacks depth copies).
        candidates.sort_by_key(|a| {
            let info = a.get_info();
            (rank(info.device_type), info.backend == wgpu::Backend::Gl)
        });
        let Some(adapter) = candidates.into_iter().next() else {
            let mut filter = String::new();
            if let Ok(b) = std::env::var("WGPU_BACKEND") {
                filter += &format!(" for WGPU_BACKEND={b}");
            }
            if let Some(n) = &name_filter {
                filter += &format!(" with WGPU_ADAPTER_NAME containing `{n}`");
            }
            if !required.is_empty() {
                filter += &format!(" with features {required:?}");
            }
            if surface.is_some() {
                filter += " that can present to the window";
            }
            return Err(GpuError::NoAdapter {
                filter,
                seen: if seen.is_empty() {
                    "none".into()
                } else {
                    seen.join(", ")
                },
            });
        };
        let info = adapter.get_info();
        eprintln!(
            "dpsm: adapter {} ({:?}, {:?})",
            info.name, info.backend, info.device_type
        );
        let features = required | (adapter.features() & OPTIONAL_FEATURES);
        let desc = wgpu::DeviceDescriptor {
            label: Some("dpsm headless device"),
            required_features: features,
            required_limits: adapter.limits(),
            ..Default::default()
        };
        let (device, queue) =
            pollster::block_on(adapter.request_device(&desc)).map_err(|source| GpuError::RequestDevice {
                adapter: adapter.get_info().name,
                source,
            })?;
        Ok(Self {
            instance,
            adapter,
            device,
            queue,
        })
    }

    /// A second device on the same adapter with `features` left out of this one's, for tests
    /// of the paths a device without them takes.
    ///
    /// # Errors
    /// [`GpuError::RequestDevice`] when the device cannot be opened.
    pub fn without_features(&self, features: wgpu::Features) -> Result<Self, GpuError> {
        let desc = wgpu::DeviceDescriptor {
            label: Some("dpsm headless device (fewer features)"),
            required_features: self.device.features() - features,
            required_limits: self.device.limits(),
            ..Default::default()
        };
        let (device, queue) = pollster::block_on(self.adapter.request_device(&desc)).map_err(|source| {
            GpuError::RequestDevice {
                adapter: self.adapter.get_info().name,
                source,
            }
        })?;
        Ok(Self {
            instance: self.instance.clone(),
            adapter: self.adapter.clone(),
            device,
            queue,
        })
    }

    /// One line naming the adapter, its backend and driver, for programs to print.
    pub fn describe(&self) -> String {
        let i = self.adapter.get_info();
        format!(
            "{} ({:?}, {:?}, driver {} {})",
            i.name, i.backend, i.device_type, i.driver, i.driver_info
        )
    }
}

/// A `width × height` 2D texture of one mip level and one sample: a render target.
pub fn target_texture(
    device: &wgpu::Device,
    label: &str,
    (width, height): (u32, u32),
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats: &[],
    })
}

/// Bytes per row of a readback of `width` texels of `bytes_per_texel`, padded to wgpu's copy
/// alignment.
pub fn padded_bytes_per_row(width: u32, bytes_per_texel: u32) -> u32 {
    let unpadded = width * bytes_per_texel;
    unpadded.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

/// Blocks until `buffer` is mapped for reading, returns its bytes, and unmaps it.
///
/// # Errors
/// [`GpuError::Map`] or [`GpuError::Poll`] when the GPU fails.
pub fn read_buffer(device: &wgpu::Device, buffer: &wgpu::Buffer) -> Result<Vec<u8>, GpuError> {
    let (tx, rx) = std::sync::mpsc::channel();
    buffer.map_async(wgpu::MapMode::Read, .., move |r| {
        // The receiver outlives the poll below, so a failed send cannot happen.
        let _ = tx.send(r);
    });
    device.poll(wgpu::PollType::Wait {
        submission_index: None,
        timeout: Some(Duration::from_secs(120)),
    })?;
    rx.recv()
        .map_err(|e| GpuError::Map(e.to_string()))?
        .map_err(|e| GpuError::Map(e.to_string()))?;
    let bytes = buffer
        .get_mapped_range(..)
        .map_err(|e| GpuError::Map(e.to_string()))?
        .to_vec();
    buffer.unmap();
    Ok(bytes)
}

/// Copies a 2D texture (mip 0, every array layer, `aspect`) into memory, rows tightly packed,
/// layer after layer.
/// `bytes_per_texel` is the format's block size for that aspect (4 for `Rgba8*`, `Depth32Float`).
///
/// # Errors
/// As [`read_buffer`].
pub fn read_texture(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    texture: &wgpu::Texture,
    aspect: wgpu::TextureAspect,
    bytes_per_texel: u32,
) -> Result<Vec<u8>, GpuError> {
    read_texture_level(device, queue, texture, 0, aspect, bytes_per_texel)
}

/// [`read_texture`] of mip level `level` (whose side is the texture's shifted right by
/// `level`, at least 1).
///
/// # Errors
/// As [`read_buffer`].
pub fn read_texture_level(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    texture: &wgpu::Texture,
    level: u32,
    aspect: wgpu::TextureAspect,
    bytes_per_texel: u32,
) -> Result<Vec<u8>, GpuError> {
    let w = (texture.width() >> level).max(1);
    let h = (texture.height() >> level).max(1);
    let layers = texture.depth_or_array_layers();
    let padded = padded_bytes_per_row(w, bytes_per_texel);
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("dpsm texture readback"),
        size: padded as u64 * h as u64 * layers as u64,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    encoder.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: level,
            origin: wgpu::Origin3d::ZERO,
            aspect,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded),
                rows_per_image: Some(h),
            },
        },
        wgpu::Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: layers,
        },
    );
    queue.submit([encoder.finish()]);
    let bytes = read_buffer(device, &buffer)?;
    let row = (w * bytes_per_texel) as usize;
    let mut out = Vec::with_capacity(row * h as usize * layers as usize);
    for y in 0..(h * layers) as usize {
        let start = y * padded as usize;
        out.extend_from_slice(&bytes[start..start + row]);
    }
    Ok(out)
}

/// Reads level `level` of an `Rgba16Float` texture (every layer, rows top to bottom, layer
/// after layer) as linear RGBA floats.
///
/// # Errors
/// As [`read_buffer`].
pub fn read_rgba16f(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    texture: &wgpu::Texture,
    level: u32,
) -> Result<Vec<[f32; 4]>, GpuError> {
    let bytes = read_texture_level(device, queue, texture, level, wgpu::TextureAspect::All, 8)?;
    Ok(bytes
        .chunks_exact(8)
        .map(|t| std::array::from_fn(|i| f16_to_f32(u16::from_le_bytes([t[2 * i], t[2 * i + 1]]))))
        .collect())
}

/// The value of IEEE 754 binary16 bits `h` (subnormals, infinities and NaN included).
pub fn f16_to_f32(h: u16) -> f32 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = ((h >> 10) & 0x1f) as i32;
    let frac = (h & 0x3ff) as f32;
    sign * match exp {
        0 => frac * 2f32.powi(-24),
        31 if frac == 0.0 => f32::INFINITY,
        31 => f32::NAN,
        e => (1.0 + frac / 1024.0) * 2f32.powi(e - 15),
    }
}

/// Reads a depth texture (all layers; `Depth32Float`, or `Depth16Unorm` as units over 65535)
/// back as floats: a texture-to-buffer copy, or where
/// the backend cannot copy depth (wgpu's GL backend lacks `DEPTH_TEXTURE_AND_BUFFER_COPIES`)
/// [`read_depths_by_comparison`].
///
/// # Errors
/// [`GpuError`] when the readback fails.
pub fn read_depths(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    texture: &wgpu::Texture,
) -> Result<Vec<f32>, GpuError> {
    if device.adapter_info().backend == wgpu::Backend::Gl {
        return read_depths_by_comparison(device, queue, texture);
    }
    if texture.format() == wgpu::TextureFormat::Depth16Unorm {
        let bytes = read_texture(device, queue, texture, wgpu::TextureAspect::DepthOnly, 2)?;
        let units: Vec<u16> = bytemuck::pod_collect_to_vec(&bytes);
        return Ok(units.into_iter().map(|u| u as f32 / 65535.0).collect());
    }
    let bytes = read_texture(device, queue, texture, wgpu::TextureAspect::DepthOnly, 4)?;
    Ok(bytemuck::pod_collect_to_vec(&bytes))
}

/// Reads a `Depth32Float` texture in `[0, 1]` (mip 0, all layers, rows top to bottom, layer
/// after layer) through comparisons only, bit-exact: per texel a bisection over the bits of
/// non-negative floats (whose order is their bits' order), 31 nearest `LessEqual` comparison
/// taps. Comparison is the only way naga's GL output reads a depth texture (it has no
/// `textureLoad` of depth, nor `textureLod` of a shadow sampler). Needs `TEXTURE_BINDING`.
///
/// # Errors
/// [`GpuError`] when the readback fails.
pub fn read_depths_by_comparison(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    texture: &wgpu::Texture,
) -> Result<Vec<f32>, GpuError> {
    let (w, h, layers) = (texture.width(), texture.height(), texture.depth_or_array_layers());
    let count = w as u64 * h as u64 * layers as u64;
    // A one-layer texture is read through a 2D view: GL cannot view a 2D texture as an array.
    let array = layers > 1;
    let (texture_type, layer_arg, dimension) = if array {
        (
            "texture_depth_2d_array",
            ", id.z",
            wgpu::TextureViewDimension::D2Array,
        )
    } else {
        ("texture_depth_2d", "", wgpu::TextureViewDimension::D2)
    };
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("dpsm depth readback"),
        source: wgpu::ShaderSource::Wgsl(
            r#"
@group(0) @binding(0) var depth: TEXTURE_TYPE;
@group(0) @binding(1) var nearest: sampler_comparison;
@group(0) @binding(2) var<storage, read_write> out: array<u32>;

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let size = textureDimensions(depth);
    if id.x >= size.x || id.y >= size.y {
        return;
    }
    let uv = (vec2<f32>(id.xy) + 0.5) / vec2<f32>(size);
    // The largest bit pattern b in [0, 1.0's] with f32(b) <= stored: the stored value's bits.
    var lo = 0u;
    var hi = 0x3f800000u;
    for (var i = 0u; i < 31u; i++) {
        if lo >= hi {
            break;
        }
        let mid = lo + (hi - lo + 1u) / 2u;
        // LessEqual: 1 where the reference is at most the stored depth.
        if textureSampleCompareLevel(depth, nearest, uv LAYER, bitcast<f32>(mid)) > 0.5 {
            lo = mid;
        } else {
            hi = mid - 1u;
        }
    }
    out[(id.z * size.y + id.y) * size.x + id.x] = lo;
}
"#
            .replace("TEXTURE_TYPE", texture_type)
            .replace(" LAYER", layer_arg)
            .into(),
        ),
    });
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("dpsm depth readback"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Depth,
                    view_dimension: dimension,
                    multisampled: false,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 1,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 2,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Storage { read_only: false },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            },
        ],
    });
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("dpsm depth readback"),
        bind_group_layouts: &[Some(&layout)],
        immediate_size: 0,
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("dpsm depth readback"),
        layout: Some(&pipeline_layout),
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    });
    let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("dpsm depth readback"),
        compare: Some(wgpu::CompareFunction::LessEqual),
        ..Default::default()
    });
    let view = texture.create_view(&wgpu::TextureViewDescriptor {
        dimension: Some(dimension),
        aspect: wgpu::TextureAspect::DepthOnly,
        base_mip_level: 0,
        mip_level_count: Some(1),
        ..Default::default()
    });
    let storage = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("dpsm depth readback"),
        size: count * 4,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let readback = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("dpsm depth readback"),
        size: count * 4,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("dpsm depth readback"),
        layout: &layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(&view),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: wgpu::BindingResource::Sampler(&sampler),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: storage.as_entire_binding(),
            },
        ],
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &group, &[]);
        pass.dispatch_workgroups(w.div_ceil(8), h.div_ceil(8), layers);
    }
    encoder.copy_buffer_to_buffer(&storage, 0, &readback, 0, count * 4);
    queue.submit([encoder.finish()]);
    let bytes = read_buffer(device, &readback)?;
    Ok(bytemuck::pod_collect_to_vec(&bytes))
}

/// GPU timestamps around render passes, where the device has [`wgpu::Features::TIMESTAMP_QUERY`].
pub struct GpuTimer {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    readback: wgpu::Buffer,
    capacity: u32,
    period_ns: f32,
}

impl GpuTimer {
    /// A timer for up to `passes` timed passes, or `None` when the device has no timestamps.
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue, passes: u32) -> Option<Self> {
        if !device.features().contains(wgpu::Features::TIMESTAMP_QUERY) || passes == 0 {
            return None;
        }
        let count = passes * 2;
        let set = device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("dpsm timestamps"),
            ty: wgpu::QueryType::Timestamp,
            count,
        });
        let size = count as u64 * 8;
        let resolve = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dpsm timestamp resolve"),
            size,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dpsm timestamp readback"),
            size,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        Some(Self {
            set,
            resolve,
            readback,
            capacity: passes,
            period_ns: queue.get_timestamp_period(),
        })
    }

    /// The timestamp writes for timed pass number `pass` (`0..passes`); `None` past capacity.
    pub fn pass_writes(&self, pass: u32) -> Option<wgpu::RenderPassTimestampWrites<'_>> {
        (pass < self.capacity).then(|| wgpu::RenderPassTimestampWrites {
            query_set: &self.set,
            beginning_of_pass_write_index: Some(pass * 2),
            end_of_pass_write_index: Some(pass * 2 + 1),
        })
    }

    /// Whether [`Self::write`] works on `device`: it needs
    /// [`wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS`].
    pub fn encoder_timestamps(device: &wgpu::Device) -> bool {
        device
            .features()
            .contains(wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS)
    }

    /// Writes the start (`end` false) or end timestamp of timed span `span` into `encoder`
    /// between passes, so that one span can bracket many passes (a cube's six faces per
    /// light). Does nothing past capacity or without [`Self::encoder_timestamps`].
    pub fn write(&self, device: &wgpu::Device, encoder: &mut wgpu::CommandEncoder, span: u32, end: bool) {
        if span < self.capacity && Self::encoder_timestamps(device) {
            encoder.write_timestamp(&self.set, span * 2 + end as u32);
        }
    }

    /// Records the copy of all timestamps into the readback buffer; call once per frame after
    /// the timed passes, in the same encoder.
    pub fn resolve(&self, encoder: &mut wgpu::CommandEncoder) {
        encoder.resolve_query_set(&self.set, 0..self.capacity * 2, &self.resolve, 0);
        encoder.copy_buffer_to_buffer(&self.resolve, 0, &self.readback, 0, self.capacity as u64 * 16);
    }

    /// Reads the durations of the timed passes back (after the encoder was submitted).
    ///
    /// # Errors
    /// As [`read_buffer`].
    pub fn read(&self, device: &wgpu::Device) -> Result<Vec<Duration>, GpuError> {
        let bytes = read_buffer(device, &self.readback)?;
        let stamps: Vec<u64> = bytemuck::pod_collect_to_vec(&bytes);
        Ok(stamps
            .chunks_exact(2)
            .map(|p| {
                let ticks = p[1].saturating_sub(p[0]) as f64;
                Duration::from_nanos((ticks * self.period_ns as f64) as u64)
            })
            .collect())
    }
}
