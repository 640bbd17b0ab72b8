//! The reflection scenes: a closed room of coloured walls around a mirror sphere and a row of
//! spheres of rising roughness, and the same spheres added to any scene.

use std::f32::consts::PI;

use glam::{Mat4, Quat, Vec3};

use super::{Aabb, Camera, Mesh, Object, PointLight, Scene, Texture};

/// A scene set up for reflections: where the probe goes, which object encloses it (leave it
/// out of the probe's own passes), and the box to project reflections against.
#[derive(Clone, Debug)]
pub struct ReflectionScene {
    /// The scene, mirror and spheres included.
    pub scene: Scene,
    /// Probe position, world space: the mirror sphere's centre.
    pub probe: Vec3,
    /// Index into [`Scene::objects`] of the mirror sphere.
    pub mirror: usize,
    /// Interior of the room, for box-projected reflections (`None` for an open scene).
    pub room: Option<Aabb>,
}

/// The wall colours of [`ReflectionScene::room`], linear RGB: −X, +X, −Z, +Z, floor, ceiling.
pub const ROOM_COLORS: [Vec3; 6] = [
    Vec3::new(0.80, 0.12, 0.10),
    Vec3::new(0.12, 0.65, 0.18),
    Vec3::new(0.12, 0.25, 0.85),
    Vec3::new(0.85, 0.70, 0.15),
    Vec3::new(0.70, 0.70, 0.70),
    Vec3::new(0.90, 0.90, 0.90),
];

/// Half extents of the room (x, height, z), metres: x and z from −h to h, y from 0 to height.
pub const ROOM_SIZE: Vec3 = Vec3::new(6.0, 5.0, 6.0);

/// The mirror's centre (and the probe's position) in [`ReflectionScene::room`].
pub const ROOM_PROBE: Vec3 = Vec3::new(0.0, 1.6, 0.0);

/// Perceptual roughness of the row of spheres, left to right.
pub const ROW_ROUGHNESS: [f32; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];

impl ReflectionScene {
    /// The built-in reflection room: a closed 12 m × 5 m × 12 m room whose walls each have
    /// their own colour ([`ROOM_COLORS`]) and whose floor is a checkerboard, a box, a column
    /// and a torus for shapes to reflect, two shadowed lights, and
    /// [`Scene::add_reflection_spheres`] at [`ROOM_PROBE`] with a 1 m mirror. The camera
    /// stands inside the room, so the mirror shows the wall behind it too.
    pub fn room() -> ReflectionScene {
        Self::room_at(ROOM_PROBE)
    }

    /// [`Self::room`] with the mirror (and the probe, and the row of spheres below and in front
    /// of it) at `probe` instead; the camera still looks at the mirror.
    pub fn room_at(probe: Vec3) -> ReflectionScene {
        let mut scene = Scene {
            meshes: Vec::new(),
            objects: Vec::new(),
            textures: vec![checkerboard(256, 16)],
            lights: Vec::new(),
            camera: Camera {
                eye: Vec3::new(0.0, 2.3, 5.4),
                target: Vec3::new(0.0, 1.3, 0.0),
                fov_y: 55f32.to_radians(),
                near: 0.05,
                far: 40.0,
            },
            name: "built-in reflection room".into(),
        };
        let (hx, h, hz) = (ROOM_SIZE.x, ROOM_SIZE.y, ROOM_SIZE.z);
        let cells = |len: f32| (len / 0.5) as u32;
        // Every surface faces into the room (grid normal u × v).
        let walls = [
            (Vec3::new(-hx, 0.0, hz), Vec3::NEG_Z * 2.0 * hz, Vec3::Y * h),
            (Vec3::new(hx, 0.0, -hz), Vec3::Z * 2.0 * hz, Vec3::Y * h),
            (Vec3::new(-hx, 0.0, -hz), Vec3::X * 2.0 * hx, Vec3::Y * h),
            (Vec3::new(hx, 0.0, hz), Vec3::NEG_X * 2.0 * hx, Vec3::Y * h),
            (
                Vec3::new(-hx, 0.0, hz),
                Vec3::X * 2.0 * hx,
                Vec3::NEG_Z * 2.0 * hz,
            ),
            (Vec3::new(-hx, h, -hz), Vec3::X * 2.0 * hx, Vec3::Z * 2.0 * hz),
        ];
        for (i, (origin, u, v)) in walls.into_iter().enumerate() {
            let mesh = Mesh::grid(origin, u, v, cells(u.length()), cells(v.length()));
            scene.add(mesh, Mat4::IDENTITY, ROOM_COLORS[i], 8.0, 0.0, 0.8);
            if i == 4 {
                let floor = scene.objects.len() - 1;
                scene.objects[floor].texture = Some(0);
                scene.objects[floor].albedo = Vec3::ONE;
            }
        }
        scene.add(
            Mesh::cuboid(Vec3::new(1.6, 1.6, 1.6), 0.4),
            Mat4::from_rotation_translation(Quat::from_rotation_y(0.5), Vec3::new(-3.2, 0.8, -3.0)),
            Vec3::new(0.9, 0.45, 0.2),
            32.0,
            0.0,
            0.5,
        );
        scene.add(
            Mesh::cylinder(0.4, h, 24, 20),
            Mat4::from_translation(Vec3::new(3.6, 0.0, -2.8)),
            Vec3::splat(0.85),
            16.0,
            0.0,
            0.6,
        );
        scene.add(
            Mesh::torus(0.7, 0.22, 48, 16),
            Mat4::from_rotation_translation(Quat::from_rotation_x(PI / 2.0), Vec3::new(2.2, 0.95, -3.6)),
            Vec3::new(0.6, 0.2, 0.75),
            64.0,
            0.0,
            0.3,
        );
        for (position, color) in [
            (Vec3::new(-2.5, 4.2, 1.8), Vec3::new(1.0, 0.9, 0.75)),
            (Vec3::new(2.4, 4.0, -1.6), Vec3::new(0.75, 0.85, 1.0)),
        ] {
            scene.lights.push(PointLight {
                position,
                color,
                intensity: Scene::intensity_for_range(14.0),
                range: 14.0,
                shadow: None,
                cone: None,
            });
        }
        scene.look_from(
            probe + Vec3::new(0.0, 1.3, 5.6),
            probe + Vec3::new(0.0, -0.5, 0.6),
        );
        let mirror = scene.add_reflection_spheres(probe, 1.0, Vec3::new(0.0, -1.05, 2.0));
        ReflectionScene {
            scene,
            probe,
            mirror,
            room: Some(Aabb {
                min: Vec3::new(-hx, 0.0, -hz),
                max: Vec3::new(hx, h, hz),
            }),
        }
    }
}

impl Scene {
    fn add(&mut self, mesh: Mesh, model: Mat4, albedo: Vec3, shininess: f32, metallic: f32, roughness: f32) {
        self.meshes.push(mesh);
        self.objects.push(Object {
            mesh: self.meshes.len() - 1,
            model,
            albedo,
            shininess,
            metallic,
            roughness,
            texture: None,
            faces: dpsm::Faces::Both,
            mask: None,
        });
    }

    /// Adds a mirror sphere of radius `radius` (metres) centred on `center` (metallic, roughness
    /// 0, white) and, at `center + row_offset`, a row along world X of five gold spheres of
    /// radius `radius / 2`, spaced `1.5 · radius`, of roughness [`ROW_ROUGHNESS`] from −X to +X.
    /// Returns the mirror's index in [`Scene::objects`].
    pub fn add_reflection_spheres(&mut self, center: Vec3, radius: f32, row_offset: Vec3) -> usize {
        self.add(
            Mesh::sphere(radius, 96, 48),
            Mat4::from_translation(center),
            Vec3::splat(1.0),
            256.0,
            1.0,
            0.0,
        );
        let mirror = self.objects.len() - 1;
        let small = Mesh::sphere(radius * 0.5, 64, 32);
        self.meshes.push(small);
        let mesh = self.meshes.len() - 1;
        for (i, roughness) in ROW_ROUGHNESS.into_iter().enumerate() {
            let x = (i as f32 - 2.0) * 1.5 * radius;
            self.objects.push(Object {
                mesh,
                model: Mat4::from_translation(center + row_offset + Vec3::X * x),
                albedo: Vec3::new(1.0, 0.78, 0.34),
                shininess: 64.0,
                metallic: 1.0,
                roughness,
                texture: None,
                faces: dpsm::Faces::Both,
                mask: None,
            });
        }
        mirror
    }
}

/// A `size²` sRGB checkerboard of `checks²` squares, light and dark grey.
fn checkerboard(size: u32, checks: u32) -> Texture {
    let cell = (size / checks.max(1)).max(1);
    let rgba = (0..size * size)
        .flat_map(|i| {
            let (x, y) = (i % size, i / size);
            let v = if (x / cell + y / cell).is_multiple_of(2) {
                215
            } else {
                70
            };
            [v, v, v, 255]
        })
        .collect();
    Texture {
        width: size,
        height: size,
        rgba,
    }
}
