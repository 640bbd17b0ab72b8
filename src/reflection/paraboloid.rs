//! The dual-paraboloid environment probe.

use glam::{Quat, Vec3};

use super::core::ProbeCore;
use super::probe::{GpuProbeView, ParallaxBox, ProbeKind, ProbeSettings, ReflectionError, ReflectionProbe};
use crate::projection::LightFrame;

/// A dual-paraboloid reflection probe: two hemisphere tiles in the probe's frame (layer 0
/// front, `d.z ≥ 0` in the frame; layer 1 back, through the half turn about the frame's Y, as
/// the shadow tiles), each `size × size` texels over `q ∈ [−s, s]²`, with a prefiltered mip
/// chain. See the [module docs](super) for the life cycle.
pub struct EnvironmentProbe {
    frame: LightFrame,
    core: ProbeCore,
}

impl EnvironmentProbe {
    /// A probe at `frame` (world position and orientation, as a light's: with
    /// [`LightFrame::new`] the front hemisphere looks down). It wants an update before first
    /// use.
    ///
    /// # Errors
    /// [`ReflectionError::MissingFeatures`] without [`super::REQUIRED_FEATURES`];
    /// [`ReflectionError::InvalidSettings`] for settings out of range (see
    /// [`ProbeSettings`]); [`ReflectionError::InvalidFrame`] for a non-finite frame.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        frame: LightFrame,
        settings: ProbeSettings,
    ) -> Result<Self, ReflectionError> {
        check_frame(&frame)?;
        let core = ProbeCore::new(device, ProbeKind::Paraboloid, settings)?;
        let probe = Self { frame, core };
        probe.core.write_uniform(queue, frame.position, frame.orientation);
        Ok(probe)
    }

    /// The probe frame.
    pub fn frame(&self) -> &LightFrame {
        &self.frame
    }

    /// Moves or turns the probe; it then wants an update.
    ///
    /// # Errors
    /// [`ReflectionError::InvalidFrame`] for a non-finite frame (the probe is unchanged).
    pub fn set_frame(&mut self, queue: &wgpu::Queue, frame: LightFrame) -> Result<(), ReflectionError> {
        check_frame(&frame)?;
        self.frame = frame;
        self.core.dirty = true;
        self.core.write_uniform(queue, frame.position, frame.orientation);
        Ok(())
    }

    /// Sets the box reflections are projected against (`None`: lookups at infinity). Needs no
    /// update.
    ///
    /// # Errors
    /// [`ReflectionError::InvalidSettings`] for a box that is not finite with min < max.
    pub fn set_parallax(
        &mut self,
        queue: &wgpu::Queue,
        parallax: Option<ParallaxBox>,
    ) -> Result<(), ReflectionError> {
        set_parallax(
            &mut self.core,
            queue,
            parallax,
            self.frame.position,
            self.frame.orientation,
        )
    }
}

pub(super) fn check_frame(frame: &LightFrame) -> Result<(), ReflectionError> {
    let q = frame.orientation;
    if !(frame.position.is_finite() && q.is_finite() && (q.length() - 1.0).abs() < 1e-3) {
        return Err(ReflectionError::InvalidFrame {
            position: frame.position,
        });
    }
    Ok(())
}

pub(super) fn set_parallax(
    core: &mut ProbeCore,
    queue: &wgpu::Queue,
    parallax: Option<ParallaxBox>,
    position: Vec3,
    orientation: Quat,
) -> Result<(), ReflectionError> {
    let settings = ProbeSettings {
        parallax,
        ..core.settings
    };
    if let Some(b) = parallax {
        b.validate()?;
    }
    core.settings = settings;
    core.write_uniform(queue, position, orientation);
    Ok(())
}

/// The methods of [`ReflectionProbe`] that only forward to the core, for both probe kinds.
macro_rules! forward_to_core {
    () => {
        fn settings(&self) -> &ProbeSettings {
            &self.core.settings
        }
        fn levels(&self) -> u32 {
            self.core.levels
        }
        fn memory_bytes(&self) -> u64 {
            self.core.memory_bytes()
        }
        fn scratch_bytes(&self) -> u64 {
            self.core.scratch_bytes()
        }
        fn begin_pass<'e>(
            &self,
            encoder: &'e mut wgpu::CommandEncoder,
            index: u32,
            clear: wgpu::Color,
            timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>,
        ) -> Result<wgpu::RenderPass<'e>, ReflectionError> {
            self.core
                .begin_pass(encoder, index, clear, timestamp_writes)
        }
        fn finish_update(
            &mut self,
            encoder: &mut wgpu::CommandEncoder,
            timestamp_writes: Option<wgpu::ComputePassTimestampWrites<'_>>,
        ) {
            self.core.finish_update(encoder, timestamp_writes)
        }
        fn needs_update(&self) -> bool {
            self.core.needs_update()
        }
        fn request_update(&mut self) {
            self.core.dirty = true;
        }
        fn sampling_entries(&self, first_binding: u32) -> [wgpu::BindGroupEntry<'_>; 3] {
            self.core.sampling_entries(first_binding)
        }
        fn texture(&self) -> &wgpu::Texture {
            &self.core.texture
        }
    };
}
pub(super) use forward_to_core;

impl ReflectionProbe for EnvironmentProbe {
    fn kind(&self) -> ProbeKind {
        ProbeKind::Paraboloid
    }
    fn position(&self) -> Vec3 {
        self.frame.position
    }
    fn view(&self, index: u32) -> Result<GpuProbeView, ReflectionError> {
        self.core.view(index, self.frame.position, self.frame.orientation)
    }
    forward_to_core!();
}
