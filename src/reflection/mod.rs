//! Reflection probes: the dual-paraboloid environment map on the shadow pass's projection, and
//! a cube-map probe beside it as the baseline.
//!
//! An [`EnvironmentProbe`] sits at a world position with an orientation (a [`crate::LightFrame`], as
//! a light's) and holds two square `Rgba16Float` tiles, the front and the back hemisphere, as
//! layers 0 and 1 of a 2D array texture with a mip chain. A [`CubeProbe`] holds six faces on
//! world axes (the cube-map layer order of [`crate::low_level::cube::FACE_AXES`]). Both follow one
//! life cycle, the [`ReflectionProbe`] trait:
//!
//! 1. **Render** the lit scene into each target (2 hemispheres, or 6 faces): begin the pass
//!    with [`ReflectionProbe::begin_pass`] and draw with a vertex shader that calls
//!    `dpsm_probe_vertex(view, world)` (`#import dpsm::probe_view`), the view being
//!    [`ReflectionProbe::view`]. The paraboloid case is the shadow pass's vertex transform
//!    (`dpsm_paraboloid_clip` in `shaders/projection.wgsl`, clipped at the hemisphere plane by
//!    a clip distance), so the pipeline needs [`wgpu::Features::CLIP_DISTANCES`]. The fragment
//!    writes `dpsm_probe_depth` as its `frag_depth`: the radial distance over
//!    [`ProbeSettings::range`], exact as in the shadow pass.
//!    The test bench's forward renderer (`dpsm_bench::lighting::ForwardRenderer::render_probe`)
//!    does all of this for its own scenes.
//! 2. **Prefilter** with [`ReflectionProbe::finish_update`], which records compute passes:
//!    - paraboloid only: the passes render into a capture texture (2 × size², which
//!      lookups never read) and level 0 is resolved from it. Every texel of a tile past the rim (`|q| > 1`) takes
//!      the radiance of its own centre direction from the other hemisphere (bilinear over that
//!      tile's drawn texels, where all four taps were drawn). Every texel then holds the
//!      radiance of its centre direction, so bilinear lookups and the filters near the rim read
//!      valid data: that is the seam's remedy. Texels within 3 texels of the rim that no
//!      triangle drew (the chords of triangles clipped at the hemisphere plane leave such
//!      gaps), and texels past the rim whose taps touch such a gap, are interpolated across
//!      the seam, along their meridian, between the two hemispheres just inside that band;
//!    - level `m ≥ 1` holds the radiance convolved with a GGX lobe of
//!      `α = roughness²`, `roughness = m / (levels − 1)`, with the usual split-sum assumption
//!      `N = V = R`: the weight of a source direction `L` is `D(N·H) · (N·L)`, times the
//!      source texel's solid angle from the projection's density
//!      ([`crate::projection::solid_angle_density`], [`crate::low_level::cube::cube_solid_angle_density`]).
//!      The source is level `m − 1` box-filtered (solid-angle weighted) from level 0, and the
//!      sum runs over the cap where `D` is within [`LOBE_CUTOFF`] of its peak.
//! 3. **Sample** from any shader with [`ReflectionProbe::sampling_entries`] in a bind group of
//!    the caller's and the WGSL of [`crate::wgsl::Composer::paraboloid_probe`] (or [`crate::wgsl::Composer::cube_probe`]) at the same bindings:
//!    `dpsm_probe_radiance(world_pos, dir, roughness)`.
//!    The mip read is [`roughness_to_lod`], linear in perceptual roughness: level `m` was
//!    filtered for roughness `m / (levels − 1)`. With a [`ParallaxBox`] the lookup is
//!    box-projected ([`box_parallax`]).
//!
//! The probe is one bounce: a probe pass must not sample the probe it renders into.
//!
//! Known limitation, shared with the shadow pass: a big triangle that crosses the hemisphere
//! plane is drawn up to the chord between its clipped vertices. The resolve closes the lens
//! between that chord and the rim where it is at most 3 texels deep; a deeper one stays at the
//! clear colour. Subdivide such geometry (the built-in scenes do). Measurements are in
//! `docs/reflections.md`.

mod core;
mod cube;
mod paraboloid;
mod prefilter;
pub(crate) mod probe;

pub use cube::CubeProbe;
pub use paraboloid::EnvironmentProbe;
pub use probe::{
    box_parallax, ggx_d, level_roughness, lobe_cap_cos, roughness_to_lod, sampling_layout_entries,
    GpuProbeView, ParallaxBox, ProbeKind, ProbeProblem, ProbeSettings, ProbeUpdate, ReflectionError,
    ReflectionProbe, COLOR_FORMAT, DEPTH_FORMAT, LOBE_CUTOFF, MIN_SIZE, REQUIRED_FEATURES,
};
