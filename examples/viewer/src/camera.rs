//! The viewer's fly camera: WASD to move, Q/E down and up, Shift for 4× speed, the mouse
//! (with the left or right button held over the view) to look, the wheel for speed. `--orbit`
//! circles the scene instead.

use std::collections::HashSet;

use dpsm_bench::lighting::Camera;
use glam::Vec3;
use winit::keyboard::KeyCode;

/// Where the camera is and how it moves.
pub struct FlyCamera {
    /// Eye position, metres.
    pub eye: Vec3,
    /// Heading around +Y, radians (0 looks along −Z).
    pub yaw: f32,
    /// Elevation, radians, within ±89°.
    pub pitch: f32,
    /// Metres per second.
    pub speed: f32,
    /// Vertical field of view, radians.
    pub fov_y: f32,
    /// Near and far planes, metres.
    pub near: f32,
    /// Far plane, metres.
    pub far: f32,
    held: HashSet<KeyCode>,
}

/// Radians of turn per pixel of mouse motion.
const LOOK_PER_PIXEL: f32 = 0.004;
const MAX_PITCH: f32 = 89.0 * std::f32::consts::PI / 180.0;

impl FlyCamera {
    /// A camera where `camera` is, looking where it looks, moving at a speed that crosses a
    /// scene of `extent` metres in about four seconds.
    pub fn from_camera(camera: &Camera, extent: f32) -> Self {
        let mut c = Self {
            eye: camera.eye,
            yaw: 0.0,
            pitch: 0.0,
            speed: (extent / 4.0).max(0.5),
            fov_y: camera.fov_y,
            near: camera.near,
            far: camera.far,
            held: HashSet::new(),
        };
        c.look_at(camera.target);
        c
    }

    /// Turns the camera towards `target`.
    pub fn look_at(&mut self, target: Vec3) {
        let d = (target - self.eye).normalize_or(Vec3::NEG_Z);
        self.pitch = d.y.clamp(-1.0, 1.0).asin().clamp(-MAX_PITCH, MAX_PITCH);
        self.yaw = (-d.x).atan2(-d.z);
    }

    /// The unit view direction.
    pub fn forward(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        Vec3::new(-sy * cp, sp, -cy * cp)
    }

    /// The renderer's camera.
    pub fn camera(&self) -> Camera {
        Camera {
            eye: self.eye,
            target: self.eye + self.forward(),
            fov_y: self.fov_y,
            near: self.near,
            far: self.far,
        }
    }

    /// A key went down (`true`) or up.
    pub fn key(&mut self, code: KeyCode, down: bool) {
        if down {
            self.held.insert(code);
        } else {
            self.held.remove(&code);
        }
    }

    /// Forgets held keys (the window lost focus, so their releases will not arrive).
    pub fn release_all(&mut self) {
        self.held.clear();
    }

    /// Mouse motion of `(dx, dy)` pixels while looking.
    pub fn look(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx * LOOK_PER_PIXEL;
        self.pitch = (self.pitch - dy * LOOK_PER_PIXEL).clamp(-MAX_PITCH, MAX_PITCH);
    }

    /// Wheel steps (positive: faster).
    pub fn wheel(&mut self, steps: f32) {
        self.speed = (self.speed * 1.2f32.powf(steps)).clamp(0.01, 1000.0);
    }

    /// Moves by the held keys over `dt` seconds.
    pub fn advance(&mut self, dt: f32) {
        let f = self.forward();
        let right = f.cross(Vec3::Y).normalize_or(Vec3::X);
        let mut v = Vec3::ZERO;
        for (key, dir) in [
            (KeyCode::KeyW, f),
            (KeyCode::KeyS, -f),
            (KeyCode::KeyD, right),
            (KeyCode::KeyA, -right),
            (KeyCode::KeyE, Vec3::Y),
            (KeyCode::KeyQ, Vec3::NEG_Y),
        ] {
            if self.held.contains(&key) {
                v += dir;
            }
        }
        let boost = if self.held.contains(&KeyCode::ShiftLeft) || self.held.contains(&KeyCode::ShiftRight) {
            4.0
        } else {
            1.0
        };
        self.eye += v.normalize_or_zero() * self.speed * boost * dt;
    }

    /// `--orbit`: on a circle around `center` at the start's horizontal distance and height,
    /// `angle` radians round, looking at `center`.
    pub fn orbit(&mut self, center: Vec3, start: Vec3, angle: f32) {
        let offset = start - center;
        let radius = Vec3::new(offset.x, 0.0, offset.z).length().max(1.0);
        let phase = offset.z.atan2(offset.x) + angle;
        self.eye = center + Vec3::new(radius * phase.cos(), offset.y, radius * phase.sin());
        self.look_at(center);
    }
}
