//! The cube-map probe: the baseline the paraboloid probe is measured against.

use glam::{Quat, Vec3};

use super::core::ProbeCore;
use super::paraboloid::{check_frame, forward_to_core, set_parallax};
use super::probe::{GpuProbeView, ParallaxBox, ProbeKind, ProbeSettings, ReflectionError, ReflectionProbe};
use crate::projection::LightFrame;

/// A cube-map reflection probe: six `size × size` faces on world axes in cube-map layer order
/// (+X, −X, +Y, −Y, +Z, −Z; the face table of [`crate::low_level::cube::cube_face_direction`]),
/// rendered, prefiltered and sampled as [`super::EnvironmentProbe`] is. For a comparison at
/// equal memory build it with [`ProbeSettings::equal_memory_cube`].
pub struct CubeProbe {
    position: Vec3,
    core: ProbeCore,
}

impl CubeProbe {
    /// A probe at world position `position`, metres. It wants an update before first use.
    ///
    /// # Errors
    /// As [`super::EnvironmentProbe::new`].
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        position: Vec3,
        settings: ProbeSettings,
    ) -> Result<Self, ReflectionError> {
        check_frame(&LightFrame::new(position))?;
        let core = ProbeCore::new(device, ProbeKind::Cube, settings)?;
        core.write_uniform(queue, position, Quat::IDENTITY);
        Ok(Self { position, core })
    }

    /// Moves the probe; it then wants an update.
    ///
    /// # Errors
    /// [`ReflectionError::InvalidFrame`] for a non-finite position (the probe is unchanged).
    pub fn set_position(&mut self, queue: &wgpu::Queue, position: Vec3) -> Result<(), ReflectionError> {
        check_frame(&LightFrame::new(position))?;
        self.position = position;
        self.core.dirty = true;
        self.core.write_uniform(queue, position, Quat::IDENTITY);
        Ok(())
    }

    /// As [`super::EnvironmentProbe::set_parallax`].
    ///
    /// # Errors
    /// [`ReflectionError::InvalidSettings`] for a box that is not finite with min < max.
    pub fn set_parallax(
        &mut self,
        queue: &wgpu::Queue,
        parallax: Option<ParallaxBox>,
    ) -> Result<(), ReflectionError> {
        set_parallax(&mut self.core, queue, parallax, self.position, Quat::IDENTITY)
    }
}

impl ReflectionProbe for CubeProbe {
    fn kind(&self) -> ProbeKind {
        ProbeKind::Cube
    }
    fn position(&self) -> Vec3 {
        self.position
    }
    fn view(&self, index: u32) -> Result<GpuProbeView, ReflectionError> {
        self.core.view(index, self.position, Quat::IDENTITY)
    }
    forward_to_core!();
}
