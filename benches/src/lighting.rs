//! A forward renderer: shades meshes from a camera with N point lights (colour, intensity,
//! range falloff, Lambert + Blinn-Phong), each optionally shadowed through the dpsm WGSL
//! sampling functions, and optionally reflecting a probe. It is a client of [`ShadowMaps`]'
//! and [`dpsm::reflection`]'s public API, as an engine's own lighting pass would be: its
//! shaders are composed by [`dpsm::wgsl::Composer`] from its own WGSL (`benches/shaders`, which
//! `#import`s dpsm's modules) with the shadow lookups bound at group 2 (where it binds
//! [`ShadowMaps::bind_group`]) and a probe's sampling in its frame group at
//! [`PROBE_FIRST_BINDING`] (where it puts [`ReflectionProbe::sampling_entries`]); and it
//! renders the scene into probes through `dpsm::probe_view` ([`ForwardRenderer::render_probe`]).

use std::mem::size_of;
use std::ops::Range;

use glam::{Mat4, Vec3};

use dpsm::low_level::UniformArray;
use dpsm::reflection::{self, GpuProbeView, ProbeKind, ReflectionError, ReflectionProbe};
use dpsm::wgsl::{Bindings, Composer};
use dpsm::CubeShadowMaps;
use dpsm::{LightId, ShadowMaps};

const LIGHTING_WGSL: &str = include_str!("../shaders/lighting.wgsl");
const CAMERA_WGSL: &str = include_str!("../shaders/lighting_camera.wgsl");
const PROBE_PASS_WGSL: &str = include_str!("../shaders/lighting_probe.wgsl");
const PROBE_EXACT_WGSL: &str = include_str!("../shaders/lighting_probe_exact.wgsl");

/// The bind group index the lighting shader uses for the shadow atlas.
pub const SHADOW_GROUP: u32 = 2;
/// The first binding of a probe's sampling entries in the frame group (group 0).
pub const PROBE_FIRST_BINDING: u32 = 2;
/// Frame uniform slots: 0 the camera's, 1 to 6 a probe update's targets (a cube's six faces).
const FRAME_SLOTS: u64 = 7;

/// The stub of `dpsm_probe_radiance` when a pass reflects no probe.
const NO_ENVIRONMENT_WGSL: &str = "const DPSM_HAS_ENVIRONMENT: bool = false;
fn dpsm_probe_radiance(world_pos: vec3<f32>, dir: vec3<f32>, roughness: f32) -> vec3<f32> {
    return vec3<f32>(0.0);
}
";

/// The cube baseline under the paraboloid's lookup name, so one lighting shader serves both.
const CUBE_SHADOW_WGSL: &str =
    "fn dpsm_shadow(index: u32, world_pos: vec3<f32>, world_normal: vec3<f32>, pixel: vec2<f32>) -> f32 {
    return dpsm_cube_shadow(index, world_pos, world_normal, pixel);
}
";

/// Composes `parts` (the bench's WGSL, which imports what it uses of dpsm) with the shadow
/// lookups at [`SHADOW_GROUP`] (the cube's when `cube`) and, for `Some(kind)`, a probe's
/// sampling in group 0 from [`PROBE_FIRST_BINDING`].
fn compose(parts: &[&str], environment: Option<ProbeKind>, cube: bool) -> String {
    let mut composer = Composer::new();
    let mut user = String::new();
    composer = if cube {
        user.push_str(CUBE_SHADOW_WGSL);
        composer.cube_shadows(Bindings::new(SHADOW_GROUP, 0))
    } else {
        composer.shadows(Bindings::new(SHADOW_GROUP, 0))
    };
    match environment {
        Some(kind) => {
            user.push_str("const DPSM_HAS_ENVIRONMENT: bool = true;\n");
            let at = Bindings::new(0, PROBE_FIRST_BINDING);
            composer = match kind {
                ProbeKind::Paraboloid => composer.paraboloid_probe(at),
                ProbeKind::Cube => composer.cube_probe(at),
            };
        }
        None => user.push_str(NO_ENVIRONMENT_WGSL),
    }
    for p in parts {
        user.push_str(p);
        user.push('\n');
    }
    // The bench's own sources and bindings: a failure here is a bug the layout test shows.
    composer
        .compose(&user)
        .unwrap_or_else(|e| panic!("the bench's lighting WGSL: {e}"))
}

/// Which shadow maps a [`ForwardRenderer`] samples: the library's paraboloid atlas, or the
/// cube baseline (for comparisons: with a cube source, a light's [`LightId`] is the one
/// [`CubeShadowMaps::add_light`] handed out). `&ShadowMaps` and `&CubeShadowMaps` convert
/// into it.
#[derive(Clone, Copy)]
pub enum ShadowSource<'a> {
    /// Dual-paraboloid shadow maps.
    Paraboloid(&'a ShadowMaps),
    /// The cube baseline, sampled with the same PCF taps and bias.
    Cube(&'a CubeShadowMaps),
}

impl<'a> From<&'a ShadowMaps> for ShadowSource<'a> {
    fn from(s: &'a ShadowMaps) -> Self {
        ShadowSource::Paraboloid(s)
    }
}

impl<'a> From<&'a CubeShadowMaps> for ShadowSource<'a> {
    fn from(s: &'a CubeShadowMaps) -> Self {
        ShadowSource::Cube(s)
    }
}

impl ShadowSource<'_> {
    fn is_cube(&self) -> bool {
        matches!(self, ShadowSource::Cube(_))
    }

    fn layout(&self) -> &wgpu::BindGroupLayout {
        match self {
            ShadowSource::Paraboloid(s) => s.bind_group_layout(),
            ShadowSource::Cube(c) => c.bind_group_layout(),
        }
    }

    fn bind_group(&self) -> &wgpu::BindGroup {
        match self {
            ShadowSource::Paraboloid(s) => s.bind_group(),
            ShadowSource::Cube(c) => c.bind_group(),
        }
    }

    fn holds(&self, id: LightId) -> bool {
        match self {
            ShadowSource::Paraboloid(s) => s.light(id).is_some(),
            ShadowSource::Cube(c) => c.light(id).is_some(),
        }
    }
}

/// The camera pass's lighting shader: shadow sampling at [`SHADOW_GROUP`] (the cube's when
/// `cube_shadows`), reflections from a probe of kind `environment` in group 0 (none for
/// `None`), and the forward pass.
pub fn lighting_wgsl(environment: Option<ProbeKind>, cube_shadows: bool) -> String {
    compose(&[LIGHTING_WGSL, CAMERA_WGSL], environment, cube_shadows)
}

/// The lighting shader of a probe pass (entry points `vs_probe`, `fs_probe`): the same
/// shading, without reflections (a probe is one bounce), through `dpsm_probe_vertex`.
pub fn probe_lighting_wgsl(cube_shadows: bool) -> String {
    compose(&[LIGHTING_WGSL, PROBE_PASS_WGSL], None, cube_shadows)
}

/// The lighting shader of an exact probe pass into a paraboloid probe (entry points
/// `vs_probe_exact`, `fs_probe_exact`): the probe pass's shading at each texel's own ray hit,
/// the triangles pulled from the draws' buffers (group 4) and covered through dpsm's
/// `dpsm_probe_exact_cover` / `dpsm_probe_exact_hit`. No clip distances.
pub fn probe_exact_lighting_wgsl(cube_shadows: bool) -> String {
    compose(&[LIGHTING_WGSL, PROBE_EXACT_WGSL], None, cube_shadows)
}

/// The vertex format the forward renderer draws: position and normal, model space.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    /// Position, model space.
    pub position: [f32; 3],
    /// Normal, model space (need not be unit length).
    pub normal: [f32; 3],
    /// Base-colour texture coordinates (glTF's TEXCOORD_0: origin top-left, v down).
    pub uv: [f32; 2],
}

impl Vertex {
    /// The vertex buffer layout: position at location 0, normal at 1, uv at 2.
    pub const LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
        array_stride: size_of::<Vertex>() as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x2],
    };
}

/// A point light for shading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointLight {
    /// World position, metres.
    pub position: Vec3,
    /// Linear RGB colour.
    pub color: Vec3,
    /// Intensity: radiance at 1 m before the range window, in the renderer's units.
    pub intensity: f32,
    /// Range, metres: the light falls to zero there (glTF's windowed inverse square).
    pub range: f32,
    /// The light's slot in [`ShadowMaps`], or `None` for an unshadowed light.
    pub shadow: Option<LightId>,
    /// A spot light's cone, `None` for a point light.
    pub cone: Option<SpotCone>,
}

impl PointLight {
    /// The shadow light of this light with tiles of side `tile`: a point light, or a spot
    /// along its cone (an unusable cone gives the point light).
    pub fn shadow_light(&self, tile: u32) -> dpsm::ShadowLight {
        self.cone
            .and_then(|c| {
                dpsm::ShadowLight::spot(self.position, c.direction, c.outer_angle, self.range, tile).ok()
            })
            .unwrap_or_else(|| dpsm::ShadowLight::new(self.position, self.range, tile))
    }
}

/// A spot light's cone as the lighting shades it (glTF's `KHR_lights_punctual` falloff).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotCone {
    /// World direction of the axis (any length).
    pub direction: Vec3,
    /// Full angle across the cone where the falloff starts, radians (twice glTF's
    /// `innerConeAngle`).
    pub inner_angle: f32,
    /// Full angle across the cone where the light ends, radians (twice glTF's
    /// `outerConeAngle`): what [`dpsm::ShadowLight::spot`] takes.
    pub outer_angle: f32,
}

impl SpotCone {
    /// glTF's falloff as (scale, offset) on the cosine of the angle to the axis.
    pub fn falloff(&self) -> (f32, f32) {
        let cos_outer = (0.5 * self.outer_angle).cos();
        let cos_inner = (0.5 * self.inner_angle.min(self.outer_angle)).cos();
        let scale = 1.0 / (cos_inner - cos_outer).max(1e-3);
        (scale, -cos_outer * scale)
    }
}

/// A perspective camera, right-handed, +Y up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position, world space.
    pub eye: Vec3,
    /// The point looked at.
    pub target: Vec3,
    /// Vertical field of view, radians.
    pub fov_y: f32,
    /// Near plane distance, metres.
    pub near: f32,
    /// Far plane distance, metres.
    pub far: f32,
}

impl Camera {
    /// World-to-clip matrix for a target of `aspect` = width / height (wgpu clip space,
    /// depth 0 near to 1 far).
    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        let up = if (self.target - self.eye).normalize_or_zero().abs().y > 0.999 {
            Vec3::Z
        } else {
            Vec3::Y
        };
        Mat4::perspective_rh(self.fov_y, aspect, self.near, self.far)
            * Mat4::look_at_rh(self.eye, self.target, up)
    }
}

/// A base-colour texture with its mip chain, ready to bind; made by
/// [`ForwardRenderer::create_texture`].
#[derive(Debug)]
pub struct MaterialTexture {
    bind_group: wgpu::BindGroup,
    view: wgpu::TextureView,
    sampler: wgpu::Sampler,
}

impl MaterialTexture {
    /// The texture with its mip chain (`Rgba8UnormSrgb`: alpha is linear), for an alpha mask.
    pub fn view(&self) -> &wgpu::TextureView {
        &self.view
    }

    /// The sampler the renderer reads it through (trilinear, repeating).
    pub fn sampler(&self) -> &wgpu::Sampler {
        &self.sampler
    }
}

/// One draw of indexed [`Vertex`] geometry.
#[derive(Clone, Debug)]
pub struct MeshDraw<'a> {
    /// Vertex buffer slice of [`Vertex`] records.
    pub vertices: wgpu::BufferSlice<'a>,
    /// `Uint32` index buffer slice.
    pub indices: wgpu::BufferSlice<'a>,
    /// Index range to draw.
    pub range: Range<u32>,
    /// Added to every index.
    pub base_vertex: i32,
    /// Model-to-world matrix.
    pub model: Mat4,
    /// Linear RGB albedo.
    pub albedo: Vec3,
    /// Blinn-Phong exponent.
    pub shininess: f32,
    /// Metalness in [0, 1], for reflections (ignored when the pass has no probe).
    pub metallic: f32,
    /// Perceptual roughness in [0, 1], for reflections: it picks the probe's mip
    /// ([`reflection::roughness_to_lod`]).
    pub roughness: f32,
    /// Base-colour texture (multiplies `albedo`), or `None` for plain `albedo`.
    pub texture: Option<&'a MaterialTexture>,
    /// Fragments whose base-colour alpha is below this are discarded (an alpha-masked
    /// material); 0 draws every fragment.
    pub alpha_cutoff: f32,
}

/// Scene-wide shading parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shading {
    /// Ambient light, linear RGB.
    pub ambient: Vec3,
    /// Exposure of the tone map `1 − exp(−exposure · hdr)`.
    pub exposure: f32,
}

impl Default for Shading {
    fn default() -> Self {
        Self {
            ambient: Vec3::splat(0.03),
            exposure: 1.0,
        }
    }
}

/// Per-frame uniform of the lighting shader; matches `Frame` in `shaders/lighting.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuFrame {
    /// World-to-clip matrix, column-major.
    pub view_proj: [[f32; 4]; 4],
    /// Camera position, world space.
    pub eye: [f32; 3],
    /// Lights in the light buffer.
    pub light_count: u32,
    /// Ambient light, linear RGB.
    pub ambient: [f32; 3],
    /// Tone-map exposure.
    pub exposure: f32,
    /// The view of a probe pass (zero for the camera pass).
    pub probe_view: GpuProbeView,
}

/// One light of the lighting shader; matches `Light` in `shaders/lighting.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuLight {
    /// World position, metres.
    pub position: [f32; 3],
    /// Range, metres.
    pub range: f32,
    /// Linear RGB colour.
    pub color: [f32; 3],
    /// Intensity.
    pub intensity: f32,
    /// A spot's world axis (unit); unused for a point light.
    pub direction: [f32; 3],
    /// Slot in the shadow light buffer, `u32::MAX` for none.
    pub shadow_index: u32,
    /// glTF's spot falloff `clamp(cos · scale + offset, 0, 1)²`: (0, 1) for a point light.
    pub cone_scale: f32,
    /// See `cone_scale`.
    pub cone_offset: f32,
    /// Padding to 64 bytes.
    pub _pad: [u32; 2],
}

/// Per-draw uniform of the lighting shader; matches `Object` in `shaders/lighting.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuObject {
    /// Model-to-world matrix, column-major.
    pub model: [[f32; 4]; 4],
    /// Inverse transpose of `model`.
    pub normal_matrix: [[f32; 4]; 4],
    /// Linear RGB albedo.
    pub albedo: [f32; 3],
    /// Blinn-Phong exponent.
    pub shininess: f32,
    /// Metalness.
    pub metallic: f32,
    /// Perceptual roughness.
    pub roughness: f32,
    /// Base-colour alpha below this is discarded (0: none is).
    pub alpha_cutoff: f32,
    /// Padding to 160 bytes.
    pub _pad: u32,
}

/// Errors of the forward renderer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LightingError {
    /// More lights than the renderer was built for.
    #[error("{given} lights given but the renderer holds {max}; build it with a larger max_lights")]
    TooManyLights {
        /// Lights passed to render.
        given: usize,
        /// Capacity.
        max: u32,
    },
    /// A texture's size or data cannot be uploaded.
    #[error("texture {width}x{height}: {reason}")]
    InvalidTexture {
        /// Width in texels.
        width: u32,
        /// Height in texels.
        height: u32,
        /// What is wrong.
        reason: String,
    },
    /// A draw whose ranges or offsets do not fit its buffers.
    #[error("draw {index}: {reason}")]
    InvalidDraw {
        /// Index in the slice.
        index: usize,
        /// What is wrong.
        reason: String,
    },
    /// A light with a non-finite or non-positive range or a non-finite position.
    #[error("light {index}: {reason}")]
    InvalidLight {
        /// Index in the slice.
        index: usize,
        /// What is wrong.
        reason: String,
    },
    /// A probe that cannot be rendered into.
    #[error(transparent)]
    Probe(#[from] ReflectionError),
    /// Shadow maps of the other kind than the renderer was built for.
    #[error("this renderer samples {built_for} shadow maps; build another for the other kind")]
    WrongShadowSource {
        /// The kind the renderer was built for.
        built_for: &'static str,
    },
}

/// The forward renderer. Build once per colour format; call [`Self::render`] per frame, and
/// [`Self::render_probe`] when a probe wants an update.
pub struct ForwardRenderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    /// Camera pipelines without reflections, with a paraboloid probe, with a cube probe.
    pipelines: [wgpu::RenderPipeline; 3],
    probe_pipeline: wgpu::RenderPipeline,
    /// The exact probe pass for paraboloid probes, where the device has storage buffers in
    /// vertex shaders and five bind groups.
    probe_exact: Option<ProbeExact>,
    /// Whether paraboloid probe passes use `probe_exact` (`Auto`, `Exact`: where it runs).
    probe_coverage: dpsm::Coverage,
    frame_layouts: [wgpu::BindGroupLayout; 3],
    frame_buffer: wgpu::Buffer,
    frame_stride: u64,
    /// The camera pass's uniforms, and the probe passes': kept apart so that a probe update
    /// and the frame that reflects it can be recorded in one encoder.
    camera: PassUniforms,
    probes: PassUniforms,
    object_layout: wgpu::BindGroupLayout,
    material_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    white: MaterialTexture,
    max_lights: u32,
    /// Built for the cube baseline's shadow maps rather than the paraboloid atlas.
    cube_shadows: bool,
}

/// The lights, objects and frame group of one kind of pass.
struct PassUniforms {
    lights: wgpu::Buffer,
    objects: UniformArray,
    /// The frame group without a probe.
    frame_group: wgpu::BindGroup,
}

/// Depth format of the camera's depth buffer.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

fn environment_index(kind: Option<ProbeKind>) -> usize {
    match kind {
        None => 0,
        Some(ProbeKind::Paraboloid) => 1,
        Some(ProbeKind::Cube) => 2,
    }
}

fn frame_layout(device: &wgpu::Device, environment: Option<ProbeKind>) -> wgpu::BindGroupLayout {
    let mut entries = vec![
        wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: true,
                min_binding_size: wgpu::BufferSize::new(size_of::<GpuFrame>() as u64),
            },
            count: None,
        },
        wgpu::BindGroupLayoutEntry {
            binding: 1,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: true },
                has_dynamic_offset: false,
                min_binding_size: wgpu::BufferSize::new(size_of::<GpuLight>() as u64),
            },
            count: None,
        },
    ];
    if let Some(kind) = environment {
        entries.extend(reflection::sampling_layout_entries(
            kind,
            PROBE_FIRST_BINDING,
            wgpu::ShaderStages::FRAGMENT,
        ));
    }
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("dpsm forward frame"),
        entries: &entries,
    })
}

/// The frame group for a pass reflecting `probe` (or none).
fn frame_group(
    device: &wgpu::Device,
    layouts: &[wgpu::BindGroupLayout; 3],
    frames: &wgpu::Buffer,
    lights: &wgpu::Buffer,
    probe: Option<&dyn ReflectionProbe>,
) -> wgpu::BindGroup {
    let mut entries = vec![
        wgpu::BindGroupEntry {
            binding: 0,
            resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                buffer: frames,
                offset: 0,
                size: wgpu::BufferSize::new(size_of::<GpuFrame>() as u64),
            }),
        },
        wgpu::BindGroupEntry {
            binding: 1,
            resource: lights.as_entire_binding(),
        },
    ];
    if let Some(p) = probe {
        entries.extend(p.sampling_entries(PROBE_FIRST_BINDING));
    }
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("dpsm forward frame"),
        layout: &layouts[environment_index(probe.map(|p| p.kind()))],
        entries: &entries,
    })
}

struct PipelineSpec<'a> {
    source: String,
    vertex: &'a str,
    fragment: &'a str,
    format: wgpu::TextureFormat,
    depth: wgpu::TextureFormat,
    /// The vertex shader pulls its vertices itself: no vertex buffer.
    pulled: bool,
}

fn lit_pipeline(
    device: &wgpu::Device,
    layouts: &[&wgpu::BindGroupLayout],
    spec: PipelineSpec,
) -> wgpu::RenderPipeline {
    let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("dpsm forward lighting"),
        source: wgpu::ShaderSource::Wgsl(spec.source.into()),
    });
    let layouts: Vec<Option<&wgpu::BindGroupLayout>> = layouts.iter().copied().map(Some).collect();
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("dpsm forward lighting"),
        bind_group_layouts: &layouts,
        immediate_size: 0,
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("dpsm forward lighting"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &shader,
            entry_point: Some(spec.vertex),
            compilation_options: Default::default(),
            buffers: if spec.pulled { &[] } else { &[Some(Vertex::LAYOUT)] },
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: spec.depth,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &shader,
            entry_point: Some(spec.fragment),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: spec.format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// Per draw of an exact probe pass; matches `ProbePull` in `shaders/lighting_probe_exact.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuProbePull {
    /// First index of the draw's range, in words of the bound index buffer.
    pub first: u32,
    /// Triangles in the range.
    pub triangles: u32,
    /// Added to every index.
    pub base_vertex: i32,
    /// First word of the draw's vertex slice in the bound vertex buffer.
    pub vertex_word: u32,
    /// Id of the draw's first triangle in the winner pass (ids count from 1 over the pass's
    /// draws; 0 is "no triangle").
    pub first_id: u32,
    /// Padding to 32 bytes.
    pub pad: [u32; 3],
}

/// The exact probe pass: two pipelines over the same covers (the winner pass writes each
/// texel's nearest triangle's id, the shading pass shades only that triangle's fragment), the
/// layouts of their group 4 (the pull parameters with a dynamic offset and the two storage
/// buffers; the shading pass's also the winners' texture), the per-draw parameters and the
/// winner pass's targets.
struct ProbeExact {
    winner_pipeline: wgpu::RenderPipeline,
    pipeline: wgpu::RenderPipeline,
    winner_layout: wgpu::BindGroupLayout,
    layout: wgpu::BindGroupLayout,
    params_layout: wgpu::BindGroupLayout,
    params: UniformArray,
    winners: Option<ProbeWinners>,
}

/// The winner pass's targets for probes of `size`² texels: the ids and the hits' depth.
struct ProbeWinners {
    size: u32,
    ids: wgpu::TextureView,
    depth: wgpu::TextureView,
}

/// The format of the winner pass's ids.
const WINNER_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;

/// Group 4 of one draw in each pass of an exact probe update.
struct ProbeExactGroups {
    winner: wgpu::BindGroup,
    shading: wgpu::BindGroup,
}

impl ProbeExact {
    /// The pass on `device` with groups 0–3 of `layouts`, or `None` where the device has no
    /// storage buffers in vertex shaders or fewer than five bind groups (the raster probe
    /// pass serves there). Made inside an error scope.
    fn new(device: &wgpu::Device, layouts: &[&wgpu::BindGroupLayout; 4], cube_shadows: bool) -> Option<Self> {
        if device.limits().max_bind_groups < 5 || device.limits().max_storage_buffers_per_shader_stage < 2 {
            return None;
        }
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let storage = |binding| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::VERTEX,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: true },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let pull_entry = wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: true,
                min_binding_size: wgpu::BufferSize::new(size_of::<GpuProbePull>() as u64),
            },
            count: None,
        };
        let winners_entry = wgpu::BindGroupLayoutEntry {
            binding: 3,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Uint,
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        };
        let winner_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dpsm exact probe geometry"),
            entries: &[pull_entry, storage(1), storage(2)],
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dpsm exact probe geometry and winners"),
            entries: &[pull_entry, storage(1), storage(2), winners_entry],
        });
        let pass = |group4: &wgpu::BindGroupLayout, fragment, format| {
            lit_pipeline(
                device,
                &[layouts[0], layouts[1], layouts[2], layouts[3], group4],
                PipelineSpec {
                    source: probe_exact_lighting_wgsl(cube_shadows),
                    vertex: "vs_probe_exact",
                    fragment,
                    format,
                    depth: reflection::DEPTH_FORMAT,
                    pulled: true,
                },
            )
        };
        let winner_pipeline = pass(&winner_layout, "fs_probe_exact_winner", WINNER_FORMAT);
        let pipeline = pass(&layout, "fs_probe_exact", reflection::COLOR_FORMAT);
        // The parameters' own one-binding layout, for UniformArray's bind group; the pass binds
        // the buffer in its geometry groups.
        let params_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dpsm exact probe pulls"),
            entries: &[pull_entry],
        });
        let params = UniformArray::new(
            device,
            &params_layout,
            size_of::<GpuProbePull>() as u64,
            64,
            "dpsm exact probe pulls",
        );
        match pollster::block_on(scope.pop()) {
            None => Some(Self {
                winner_pipeline,
                pipeline,
                winner_layout,
                layout,
                params_layout,
                params,
                winners: None,
            }),
            Some(_) => None,
        }
    }

    /// The winner pass's targets for probes of `size`² texels, made on first use of a size.
    fn winners(&mut self, device: &wgpu::Device, size: u32) -> &ProbeWinners {
        if self.winners.as_ref().is_none_or(|w| w.size != size) {
            let target = |label, format| {
                device
                    .create_texture(&wgpu::TextureDescriptor {
                        label: Some(label),
                        size: wgpu::Extent3d {
                            width: size,
                            height: size,
                            depth_or_array_layers: 1,
                        },
                        mip_level_count: 1,
                        sample_count: 1,
                        dimension: wgpu::TextureDimension::D2,
                        format,
                        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
                        view_formats: &[],
                    })
                    .create_view(&Default::default())
            };
            self.winners = Some(ProbeWinners {
                size,
                ids: target("dpsm exact probe winners", WINNER_FORMAT),
                depth: target("dpsm exact probe winners' depth", reflection::DEPTH_FORMAT),
            });
        }
        self.winners.as_ref().expect("made above")
    }

    /// Uploads the pull parameters of `draws`, makes the winner pass's targets for probes of
    /// `size`² texels and each draw's groups (shared by draws of one pair of buffers); `None`
    /// when a draw's buffers cannot be bound as storage (no `STORAGE` usage, over the binding
    /// limit), or its triangles outnumber the ids, and the raster probe pass must draw.
    fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        draws: &[MeshDraw],
        size: u32,
    ) -> Option<Vec<ProbeExactGroups>> {
        let limit = device.limits().max_storage_buffer_binding_size;
        let bindable = |b: &wgpu::Buffer| {
            b.usage().contains(wgpu::BufferUsages::STORAGE) && b.size() <= limit && b.size().is_multiple_of(4)
        };
        if !draws
            .iter()
            .all(|d| bindable(d.vertices.buffer()) && bindable(d.indices.buffer()))
        {
            return None;
        }
        let mut next_id = 1u64;
        let mut records = Vec::with_capacity(draws.len());
        for d in draws {
            let triangles = d.range.len() as u64 / 3;
            records.push(GpuProbePull {
                first: (d.indices.offset() / 4) as u32 + d.range.start,
                triangles: triangles as u32,
                base_vertex: d.base_vertex,
                vertex_word: (d.vertices.offset() / 4) as u32,
                first_id: u32::try_from(next_id).ok()?,
                pad: [0; 3],
            });
            next_id += triangles;
        }
        if next_id > u64::from(u32::MAX) {
            return None;
        }
        self.params
            .reserve(device, &self.params_layout, records.len() as u64);
        self.params.write(queue, &records);
        let params = self.params.buffer().clone();
        let winners = self.winners(device, size).ids.clone();
        let mut groups: Vec<ProbeExactGroups> = Vec::with_capacity(draws.len());
        let mut last: Option<(&wgpu::Buffer, &wgpu::Buffer, usize)> = None;
        for d in draws {
            let key = (d.vertices.buffer(), d.indices.buffer());
            if let Some((v, i, g)) = last {
                if (v, i) == key {
                    groups.push(ProbeExactGroups {
                        winner: groups[g].winner.clone(),
                        shading: groups[g].shading.clone(),
                    });
                    continue;
                }
            }
            let geometry = [
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: &params,
                        offset: 0,
                        size: wgpu::BufferSize::new(size_of::<GpuProbePull>() as u64),
                    }),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: key.0.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: key.1.as_entire_binding(),
                },
            ];
            let winner = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("dpsm exact probe geometry"),
                layout: &self.winner_layout,
                entries: &geometry,
            });
            let mut entries = geometry.to_vec();
            entries.push(wgpu::BindGroupEntry {
                binding: 3,
                resource: wgpu::BindingResource::TextureView(&winners),
            });
            let shading = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("dpsm exact probe geometry and winners"),
                layout: &self.layout,
                entries: &entries,
            });
            last = Some((key.0, key.1, groups.len()));
            groups.push(ProbeExactGroups { winner, shading });
        }
        Some(groups)
    }

    /// Records the winner pass of one probe target: its ids and depth cleared, then `draws`
    /// covered with `groups` (from [`Self::prepare`]). Group 0 is the probe pass's frame at
    /// `frame_offset`; objects and materials as the shading pass binds them. `timestamp_writes`
    /// is this pass's share of the target's.
    fn record_winners(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        bind: impl Fn(&mut wgpu::RenderPass<'_>, usize),
        draws: &[MeshDraw],
        groups: &[ProbeExactGroups],
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) {
        let winners = self.winners.as_ref().expect("prepare made the targets");
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("dpsm exact probe winners"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &winners.ids,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &winners.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.winner_pipeline);
        for (i, d) in draws.iter().enumerate() {
            bind(&mut pass, i);
            pass.set_bind_group(4, &groups[i].winner, &[self.params.offset(i)]);
            pass.draw(0..3 * (d.range.len() as u32 / 3), 0..1);
        }
    }
}

impl ForwardRenderer {
    /// A renderer drawing into `color_format` targets with a [`DEPTH_FORMAT`] depth buffer,
    /// for up to `max_lights` lights, shadowed through `shadows`; it also renders into
    /// reflection probes ([`reflection::COLOR_FORMAT`]).
    ///
    /// # Errors
    /// [`LightingError::TooManyLights`] when `max_lights` lights would not fit the device's
    /// storage binding limit.
    pub fn new<'s>(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        color_format: wgpu::TextureFormat,
        shadows: impl Into<ShadowSource<'s>>,
        max_lights: u32,
    ) -> Result<Self, LightingError> {
        let shadows = shadows.into();
        let cube_shadows = shadows.is_cube();
        let max_lights = max_lights.max(1);
        let limit = device.limits().max_storage_buffer_binding_size / size_of::<GpuLight>() as u64;
        if max_lights as u64 > limit {
            return Err(LightingError::TooManyLights {
                given: max_lights as usize,
                max: limit.min(u32::MAX as u64) as u32,
            });
        }
        let kinds = [None, Some(ProbeKind::Paraboloid), Some(ProbeKind::Cube)];
        let frame_layouts = kinds.map(|k| frame_layout(device, k));
        let object_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dpsm forward object"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(size_of::<GpuObject>() as u64),
                },
                count: None,
            }],
        });
        let align = device.limits().min_uniform_buffer_offset_alignment as u64;
        let frame_stride = (size_of::<GpuFrame>() as u64).div_ceil(align) * align;
        let frame_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dpsm forward frames"),
            size: frame_stride * FRAME_SLOTS,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let (material_layout, sampler) = MaterialTexture::binding(device);
        let layouts = |i: usize| {
            [
                &frame_layouts[i],
                &object_layout,
                shadows.layout(),
                &material_layout,
            ]
        };
        let pipelines = [0, 1, 2].map(|i| {
            lit_pipeline(
                device,
                &layouts(i),
                PipelineSpec {
                    source: lighting_wgsl(kinds[i], cube_shadows),
                    vertex: "vs_main",
                    fragment: "fs_main",
                    format: color_format,
                    depth: DEPTH_FORMAT,
                    pulled: false,
                },
            )
        });
        let probe_pipeline = lit_pipeline(
            device,
            &layouts(0),
            PipelineSpec {
                source: probe_lighting_wgsl(cube_shadows),
                vertex: "vs_probe",
                fragment: "fs_probe",
                format: reflection::COLOR_FORMAT,
                depth: reflection::DEPTH_FORMAT,
                pulled: false,
            },
        );
        let probe_exact = ProbeExact::new(device, &layouts(0), cube_shadows);
        let uniforms = |label| {
            let lights = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: max_lights as u64 * size_of::<GpuLight>() as u64,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let objects = UniformArray::new(device, &object_layout, size_of::<GpuObject>() as u64, 64, label);
            let frame_group = frame_group(device, &frame_layouts, &frame_buffer, &lights, None);
            PassUniforms {
                lights,
                objects,
                frame_group,
            }
        };
        let (camera, probes) = (uniforms("dpsm forward camera"), uniforms("dpsm forward probes"));
        let white = MaterialTexture::texture_from_mips(
            device,
            queue,
            &material_layout,
            &sampler,
            &[(1, 1, vec![255; 4])],
        );
        Ok(Self {
            device: device.clone(),
            queue: queue.clone(),
            pipelines,
            probe_pipeline,
            probe_exact,
            probe_coverage: dpsm::Coverage::Auto,
            camera,
            probes,
            frame_layouts,
            frame_buffer,
            frame_stride,
            object_layout,
            material_layout,
            sampler,
            white,
            max_lights,
            cube_shadows,
        })
    }

    /// Uploads an sRGB base-colour texture (`rgba`: `width × height` RGBA8 texels, rows top
    /// to bottom) with a mip chain built on the CPU.
    ///
    /// # Errors
    /// [`LightingError::InvalidTexture`] for a zero size, a side over the device's
    /// `max_texture_dimension_2d`, or `rgba` not holding exactly `width × height × 4` bytes.
    pub fn create_texture(
        &self,
        width: u32,
        height: u32,
        rgba: &[u8],
    ) -> Result<MaterialTexture, LightingError> {
        MaterialTexture::upload(
            (&self.device, &self.queue),
            (&self.material_layout, &self.sampler),
            (width, height),
            rgba,
        )
    }
}

impl MaterialTexture {
    /// The material group's layout (texture, filtering sampler) and the renderer's sampler
    /// (trilinear, repeating).
    fn binding(device: &wgpu::Device) -> (wgpu::BindGroupLayout, wgpu::Sampler) {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dpsm forward material"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("dpsm base colour"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        (layout, sampler)
    }

    /// [`ForwardRenderer::create_texture`] without a renderer (a layout and sampler of its
    /// own, the same as a renderer's): the alpha masks of a scene whose shadows are drawn but
    /// not lit.
    ///
    /// # Errors
    /// As [`ForwardRenderer::create_texture`].
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        (width, height): (u32, u32),
        rgba: &[u8],
    ) -> Result<Self, LightingError> {
        let (layout, sampler) = Self::binding(device);
        Self::upload((device, queue), (&layout, &sampler), (width, height), rgba)
    }

    /// Checks and uploads `rgba` (`width × height` RGBA8, rows top to bottom) with a mip chain
    /// built on the CPU, bound in `layout` with `sampler`.
    fn upload(
        (device, queue): (&wgpu::Device, &wgpu::Queue),
        (layout, sampler): (&wgpu::BindGroupLayout, &wgpu::Sampler),
        (width, height): (u32, u32),
        rgba: &[u8],
    ) -> Result<Self, LightingError> {
        let max = device.limits().max_texture_dimension_2d;
        let bad = |reason: String| {
            Err(LightingError::InvalidTexture {
                width,
                height,
                reason,
            })
        };
        if width == 0 || height == 0 || width > max || height > max {
            return bad(format!("each side must be between 1 and the device limit {max}"));
        }
        if rgba.len() as u64 != width as u64 * height as u64 * 4 {
            return bad(format!(
                "{} bytes given, RGBA8 needs {}",
                rgba.len(),
                width as u64 * height as u64 * 4
            ));
        }
        let mut mips = vec![(width, height, rgba.to_vec())];
        let Some(mut level) = image::RgbaImage::from_raw(width, height, rgba.to_vec()) else {
            return bad("data does not form an image".into());
        };
        while level.width() > 1 || level.height() > 1 {
            let (w, h) = ((level.width() / 2).max(1), (level.height() / 2).max(1));
            level = image::imageops::resize(&level, w, h, image::imageops::FilterType::Triangle);
            mips.push((w, h, level.as_raw().clone()));
        }
        Ok(Self::texture_from_mips(device, queue, layout, sampler, &mips))
    }

    fn texture_from_mips(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        layout: &wgpu::BindGroupLayout,
        sampler: &wgpu::Sampler,
        mips: &[(u32, u32, Vec<u8>)],
    ) -> MaterialTexture {
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("dpsm base colour"),
            size: wgpu::Extent3d {
                width: mips[0].0,
                height: mips[0].1,
                depth_or_array_layers: 1,
            },
            mip_level_count: mips.len() as u32,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8UnormSrgb,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        for (level, (w, h, data)) in mips.iter().enumerate() {
            queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &texture,
                    mip_level: level as u32,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                data,
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(w * 4),
                    rows_per_image: Some(*h),
                },
                wgpu::Extent3d {
                    width: *w,
                    height: *h,
                    depth_or_array_layers: 1,
                },
            );
        }
        let view = texture.create_view(&Default::default());
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("dpsm base colour"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(sampler),
                },
            ],
        });
        MaterialTexture {
            bind_group,
            view,
            sampler: sampler.clone(),
        }
    }
}

impl ForwardRenderer {
    /// Checks `lights` and `draws` and writes the light and object uniforms of the camera pass
    /// or (`probe_pass`) of the probe passes.
    fn prepare(
        &mut self,
        probe_pass: bool,
        lights: &[PointLight],
        draws: &[MeshDraw],
        shadows: ShadowSource,
    ) -> Result<(), LightingError> {
        if shadows.is_cube() != self.cube_shadows {
            return Err(LightingError::WrongShadowSource {
                built_for: if self.cube_shadows { "cube" } else { "paraboloid" },
            });
        }
        if lights.len() > self.max_lights as usize {
            return Err(LightingError::TooManyLights {
                given: lights.len(),
                max: self.max_lights,
            });
        }
        for (index, l) in lights.iter().enumerate() {
            if !(l.position.is_finite() && l.range.is_finite() && l.range > 0.0) {
                return Err(LightingError::InvalidLight {
                    index,
                    reason: format!(
                        "position {:?} and range {} must be finite, range > 0",
                        l.position, l.range
                    ),
                });
            }
            if let Some(id) = l.shadow {
                if !shadows.holds(id) {
                    return Err(LightingError::InvalidLight {
                        index,
                        reason: format!("shadow slot {} holds no light in these shadow maps", id.index()),
                    });
                }
            }
        }
        let uniform_bytes = (draws.len() as u64)
            .next_power_of_two()
            .saturating_mul(self.camera.objects.stride());
        if uniform_bytes > self.device.limits().max_buffer_size.min(u32::MAX as u64) {
            return Err(LightingError::InvalidDraw {
                index: draws.len().saturating_sub(1),
                reason: format!(
                    "{} draws need {uniform_bytes} bytes of uniforms; draw them in batches",
                    draws.len()
                ),
            });
        }
        for (index, d) in draws.iter().enumerate() {
            let bad = |reason: String| Err(LightingError::InvalidDraw { index, reason });
            if d.range.start > d.range.end || d.range.end as u64 * 4 > d.indices.size() {
                return bad(format!(
                    "index range {:?} does not fit {} indices",
                    d.range,
                    d.indices.size() / 4
                ));
            }
            if !d.indices.offset().is_multiple_of(4) || !d.vertices.offset().is_multiple_of(4) {
                return bad("vertex and index slice offsets must be multiples of 4 bytes".into());
            }
            if !d.model.is_finite() || d.model.determinant() == 0.0 {
                return bad("model matrix must be finite and invertible".into());
            }
            if !((0.0..=1.0).contains(&d.metallic) && (0.0..=1.0).contains(&d.roughness)) {
                return bad(format!(
                    "metallic {} and roughness {} must be in [0, 1]",
                    d.metallic, d.roughness
                ));
            }
        }
        let gpu_lights: Vec<GpuLight> = lights
            .iter()
            .map(|l| GpuLight {
                position: l.position.to_array(),
                range: l.range,
                color: l.color.to_array(),
                intensity: l.intensity,
                direction: l
                    .cone
                    .map_or(Vec3::NEG_Y, |c| c.direction.normalize_or(Vec3::NEG_Y))
                    .to_array(),
                shadow_index: l.shadow.map_or(u32::MAX, LightId::index),
                cone_scale: l.cone.map_or(0.0, |c| c.falloff().0),
                cone_offset: l.cone.map_or(1.0, |c| c.falloff().1),
                _pad: [0; 2],
            })
            .collect();
        let set = if probe_pass {
            &mut self.probes
        } else {
            &mut self.camera
        };
        if !gpu_lights.is_empty() {
            self.queue
                .write_buffer(&set.lights, 0, bytemuck::cast_slice(&gpu_lights));
        }
        set.objects
            .reserve(&self.device, &self.object_layout, draws.len() as u64);
        let objects: Vec<GpuObject> = draws
            .iter()
            .map(|d| GpuObject {
                model: d.model.to_cols_array_2d(),
                normal_matrix: d.model.inverse().transpose().to_cols_array_2d(),
                albedo: d.albedo.to_array(),
                shininess: d.shininess,
                metallic: d.metallic,
                roughness: d.roughness,
                alpha_cutoff: d.alpha_cutoff,
                _pad: 0,
            })
            .collect();
        set.objects.write(&self.queue, &objects);
        Ok(())
    }

    fn write_frame(&self, slot: u64, frame: &GpuFrame) {
        self.queue.write_buffer(
            &self.frame_buffer,
            slot * self.frame_stride,
            bytemuck::bytes_of(frame),
        );
    }
    fn draw(
        &self,
        pass: &mut wgpu::RenderPass,
        objects: &UniformArray,
        draws: &[MeshDraw],
        shadows: ShadowSource,
    ) {
        pass.set_bind_group(SHADOW_GROUP, shadows.bind_group(), &[]);
        // Draws usually share one batched vertex and index buffer: bind them once.
        let mut bound: Option<(wgpu::BufferSlice, wgpu::BufferSlice)> = None;
        for (i, d) in draws.iter().enumerate() {
            pass.set_bind_group(1, objects.bind_group(), &[objects.offset(i)]);
            pass.set_bind_group(3, &d.texture.unwrap_or(&self.white).bind_group, &[]);
            if bound != Some((d.vertices, d.indices)) {
                pass.set_vertex_buffer(0, d.vertices);
                pass.set_index_buffer(d.indices, wgpu::IndexFormat::Uint32);
                bound = Some((d.vertices, d.indices));
            }
            pass.draw_indexed(d.range.clone(), d.base_vertex, 0..1);
        }
    }

    /// Records the forward pass into `encoder`: clears `color` (to `clear`) and `depth`, draws
    /// `draws` seen from `camera`, lit by `lights`, shadowed through `shadows` (shadow maps of
    /// the kind the renderer was built for, with the same light capacity) and reflecting
    /// `environment` when given (an
    /// up-to-date probe: see [`Self::render_probe`]). Uniforms go through the queue, so submit
    /// before the next call. `aspect` is the target's width / height.
    ///
    /// # Errors
    /// [`LightingError::TooManyLights`] past the capacity; [`LightingError::InvalidLight`] for a
    /// non-finite position, a range that is not a positive number, or a shadow slot that
    /// `shadows` does not hold; [`LightingError::InvalidDraw`] for an index range past its
    /// index slice, misaligned slices, or metallic or roughness outside [0, 1].
    #[expect(
        clippy::too_many_arguments,
        reason = "the pass's targets, view, lights, draws and shadows are each the caller's; a struct of them would only be unpacked here"
    )]
    pub fn render<'s>(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        color: &wgpu::TextureView,
        depth: &wgpu::TextureView,
        clear: wgpu::Color,
        camera: &Camera,
        aspect: f32,
        shading: &Shading,
        lights: &[PointLight],
        draws: &[MeshDraw],
        shadows: impl Into<ShadowSource<'s>>,
        environment: Option<&dyn ReflectionProbe>,
        timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<(), LightingError> {
        let shadows = shadows.into();
        self.prepare(false, lights, draws, shadows)?;
        self.write_frame(
            0,
            &GpuFrame {
                view_proj: camera.view_proj(aspect).to_cols_array_2d(),
                eye: camera.eye.to_array(),
                light_count: lights.len() as u32,
                ambient: shading.ambient.to_array(),
                exposure: shading.exposure,
                probe_view: GpuProbeView::default(),
            },
        );
        let reflecting;
        let frame_group = match environment {
            None => &self.camera.frame_group,
            Some(p) => {
                reflecting = frame_group(
                    &self.device,
                    &self.frame_layouts,
                    &self.frame_buffer,
                    &self.camera.lights,
                    Some(p),
                );
                &reflecting
            }
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("dpsm forward lighting"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: color,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(clear),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.pipelines[environment_index(environment.map(|p| p.kind()))]);
        pass.set_bind_group(0, frame_group, &[0]);
        self.draw(&mut pass, &self.camera.objects, draws, shadows);
        Ok(())
    }

    /// How paraboloid probe passes cover their texels: `Auto` and `Exact` take the exact pass
    /// (each texel shades its own ray's hit, attributes interpolated there) where the device
    /// has storage buffers in vertex shaders and five bind groups and the draws' buffers have
    /// `STORAGE` usage, else the raster pass; `Raster` always the raster pass.
    pub fn set_probe_coverage(&mut self, coverage: dpsm::Coverage) {
        self.probe_coverage = coverage;
    }

    /// Whether the next paraboloid probe pass of `draws` takes the exact pass.
    pub fn exact_probes(&self) -> bool {
        self.probe_exact.is_some() && self.probe_coverage != dpsm::Coverage::Raster
    }

    /// Records a full update of `probe` into `encoder`: [`Self::render_probe_targets`], then
    /// the probe's prefilter ([`ReflectionProbe::finish_update`]). Returns the number of draw
    /// calls recorded.
    ///
    /// # Errors
    /// As [`Self::render`].
    #[expect(
        clippy::too_many_arguments,
        reason = "as render: the probe, lights, draws and shadows are each the caller's"
    )]
    pub fn render_probe<'s>(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        probe: &mut dyn ReflectionProbe,
        clear: wgpu::Color,
        shading: &Shading,
        lights: &[PointLight],
        draws: &[MeshDraw],
        shadows: impl Into<ShadowSource<'s>>,
    ) -> Result<u32, LightingError> {
        let recorded =
            self.render_probe_targets(encoder, &*probe, clear, shading, lights, draws, shadows, None)?;
        probe.finish_update(encoder, None);
        Ok(recorded)
    }

    /// Records the render passes of `probe`'s targets (2 hemispheres or 6 faces) into
    /// `encoder`, without the prefilter: every target cleared to `clear` and drawn with
    /// `draws`, lit and shadowed as [`Self::render`] does but seen from the probe, written as
    /// linear HDR. Leave out of `draws` whatever encloses the probe (a mirror sphere at its
    /// centre). Probe passes shade without reflections (one bounce), and metals as diffuse
    /// so that they do not go black in reflections. `timestamp_writes`, when given, brackets
    /// the first target's passes (with exact coverage, its winner and shading passes). Returns
    /// the number of draw calls recorded (per target, one per draw and pass).
    ///
    /// The probe passes keep uniforms apart from the camera pass's, so a probe update and the
    /// frame that reflects it may go in one encoder; two probe updates need a submit between.
    ///
    /// # Errors
    /// As [`Self::render`].
    #[expect(
        clippy::too_many_arguments,
        reason = "as render: the probe, lights, draws, shadows and timestamps are each the caller's"
    )]
    pub fn render_probe_targets<'s>(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        probe: &dyn ReflectionProbe,
        clear: wgpu::Color,
        shading: &Shading,
        lights: &[PointLight],
        draws: &[MeshDraw],
        shadows: impl Into<ShadowSource<'s>>,
        mut timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<u32, LightingError> {
        let shadows = shadows.into();
        self.prepare(true, lights, draws, shadows)?;
        let targets = probe.targets();
        for t in 0..targets {
            let view = probe.view(t)?;
            self.write_frame(
                1 + t as u64,
                &GpuFrame {
                    view_proj: glam::Mat4::IDENTITY.to_cols_array_2d(),
                    eye: view.position,
                    light_count: lights.len() as u32,
                    ambient: shading.ambient.to_array(),
                    exposure: shading.exposure,
                    probe_view: view,
                },
            );
        }
        // Paraboloid targets take the exact pass where it runs: each texel shades its own
        // ray's hit, with attributes interpolated at that point.
        // GpuProbeView::kind: 0 paraboloid, 1 cube.
        let paraboloid = probe.view(0)?.kind == 0;
        let (device, queue) = (self.device.clone(), self.queue.clone());
        let exact = match (
            &mut self.probe_exact,
            paraboloid && self.probe_coverage != dpsm::Coverage::Raster,
        ) {
            (Some(e), true) => e.prepare(&device, &queue, draws, probe.settings().size),
            _ => None,
        };
        for t in 0..targets {
            let frame_offset = [((1 + t as u64) * self.frame_stride) as u32];
            // Group 0 (the probe pass's frame), the shadows, and draw i's object and material.
            let bind = |pass: &mut wgpu::RenderPass<'_>, i: usize| {
                if i == 0 {
                    pass.set_bind_group(0, &self.probes.frame_group, &frame_offset);
                    pass.set_bind_group(SHADOW_GROUP, shadows.bind_group(), &[]);
                }
                pass.set_bind_group(
                    1,
                    self.probes.objects.bind_group(),
                    &[self.probes.objects.offset(i)],
                );
                pass.set_bind_group(3, &draws[i].texture.unwrap_or(&self.white).bind_group, &[]);
            };
            let mut timestamps = timestamp_writes.take();
            if let (Some(e), Some(groups)) = (&self.probe_exact, &exact) {
                // The target's timestamps bracket both passes: the beginning on this one, the
                // end on the shading pass.
                let begin = timestamps.as_ref().map(|w| wgpu::RenderPassTimestampWrites {
                    query_set: w.query_set,
                    beginning_of_pass_write_index: w.beginning_of_pass_write_index,
                    end_of_pass_write_index: None,
                });
                if let Some(w) = &mut timestamps {
                    w.beginning_of_pass_write_index = None;
                }
                e.record_winners(encoder, bind, draws, groups, begin);
            }
            let mut pass = probe.begin_pass(encoder, t, clear, timestamps)?;
            match (&self.probe_exact, &exact) {
                (Some(e), Some(groups)) => {
                    pass.set_pipeline(&e.pipeline);
                    for (i, d) in draws.iter().enumerate() {
                        bind(&mut pass, i);
                        pass.set_bind_group(4, &groups[i].shading, &[e.params.offset(i)]);
                        pass.draw(0..3 * (d.range.len() as u32 / 3), 0..1);
                    }
                }
                _ => {
                    pass.set_pipeline(&self.probe_pipeline);
                    pass.set_bind_group(0, &self.probes.frame_group, &frame_offset);
                    self.draw(&mut pass, &self.probes.objects, draws, shadows);
                }
            }
        }
        let passes = if exact.is_some() { 2 } else { 1 };
        Ok(passes * targets * draws.len() as u32)
    }
}
