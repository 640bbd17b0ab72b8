//! Scenes: meshes, objects, lights and a camera on the CPU, the built-in scene, and their upload
//! into one vertex and one index buffer. The scene side is a client of the library: it hands
//! [`Caster`]s to [`dpsm::ShadowMaps`] and [`MeshDraw`]s to the forward renderer like any
//! engine would.

use std::f32::consts::{PI, TAU};
use std::ops::Range;

use glam::{Mat4, Quat, Vec3};
use wgpu::util::DeviceExt;

use crate::lighting::{Camera, ForwardRenderer, MaterialTexture, MeshDraw, PointLight, SpotCone, Vertex};
use dpsm::{BoundingSphere, Caster, CasterIndices, PositionAttribute};

mod error;
pub mod gltf;
pub mod reflection_room;

pub use self::error::SceneError;
pub use self::gltf::{load, LoadOptions, LoadReport};
pub use self::reflection_room::ReflectionScene;

/// Indexed triangle-list geometry in model space.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertices.
    pub vertices: Vec<Vertex>,
    /// Triangle list indices into `vertices`.
    pub indices: Vec<u32>,
}

impl Mesh {
    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// Appends `other`'s triangles.
    pub fn append(&mut self, other: &Mesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.indices.extend(other.indices.iter().map(|i| i + base));
    }

    /// A flat rectangle from `origin` spanning `u` and `v` (metres), cut into `nu × nv` quads so
    /// that its edges stay short in a paraboloid map. The normal is `u × v`.
    pub fn grid(origin: Vec3, u: Vec3, v: Vec3, nu: u32, nv: u32) -> Mesh {
        let (nu, nv) = (nu.max(1), nv.max(1));
        let normal = u.cross(v).normalize_or_zero().to_array();
        let mut m = Mesh::default();
        for j in 0..=nv {
            for i in 0..=nu {
                let (a, b) = (i as f32 / nu as f32, j as f32 / nv as f32);
                m.vertices.push(Vertex {
                    position: (origin + u * a + v * b).to_array(),
                    normal,
                    uv: [a, 1.0 - b],
                });
            }
        }
        let row = nu + 1;
        for j in 0..nv {
            for i in 0..nu {
                let a = j * row + i;
                m.indices
                    .extend_from_slice(&[a, a + 1, a + row + 1, a, a + row + 1, a + row]);
            }
        }
        m
    }

    /// An axis-aligned box of `size` (metres) centred on the origin, each face cut into quads
    /// no longer than `cell` metres.
    pub fn cuboid(size: Vec3, cell: f32) -> Mesh {
        let h = size * 0.5;
        let n = |len: f32| (len / cell.max(1e-3)).ceil().max(1.0) as u32;
        let mut m = Mesh::default();
        let faces = [
            (
                Vec3::new(h.x, -h.y, h.z),
                Vec3::new(0.0, 0.0, -size.z),
                Vec3::new(0.0, size.y, 0.0),
            ),
            (
                Vec3::new(-h.x, -h.y, -h.z),
                Vec3::new(0.0, 0.0, size.z),
                Vec3::new(0.0, size.y, 0.0),
            ),
            (
                Vec3::new(-h.x, h.y, h.z),
                Vec3::new(size.x, 0.0, 0.0),
                Vec3::new(0.0, 0.0, -size.z),
            ),
            (
                Vec3::new(-h.x, -h.y, -h.z),
                Vec3::new(size.x, 0.0, 0.0),
                Vec3::new(0.0, 0.0, size.z),
            ),
            (
                Vec3::new(-h.x, -h.y, h.z),
                Vec3::new(size.x, 0.0, 0.0),
                Vec3::new(0.0, size.y, 0.0),
            ),
            (
                Vec3::new(h.x, -h.y, -h.z),
                Vec3::new(-size.x, 0.0, 0.0),
                Vec3::new(0.0, size.y, 0.0),
            ),
        ];
        for (o, u, v) in faces {
            m.append(&Mesh::grid(o, u, v, n(u.length()), n(v.length())));
        }
        m
    }

    /// A UV sphere of `radius` metres centred on the origin.
    pub fn sphere(radius: f32, segments: u32, rings: u32) -> Mesh {
        let (segments, rings) = (segments.max(3), rings.max(2));
        let mut m = Mesh::default();
        for r in 0..=rings {
            let theta = PI * r as f32 / rings as f32;
            for s in 0..=segments {
                let phi = TAU * s as f32 / segments as f32;
                let n = Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
                m.vertices.push(Vertex {
                    position: (n * radius).to_array(),
                    normal: n.to_array(),
                    ..Default::default()
                });
            }
        }
        let row = segments + 1;
        for r in 0..rings {
            for s in 0..segments {
                let a = r * row + s;
                m.indices
                    .extend_from_slice(&[a, a + row, a + 1, a + 1, a + row, a + row + 1]);
            }
        }
        m
    }

    /// A torus around the Y axis: ring radius `major`, tube radius `minor`, metres.
    pub fn torus(major: f32, minor: f32, segments: u32, sides: u32) -> Mesh {
        let (segments, sides) = (segments.max(3), sides.max(3));
        let mut m = Mesh::default();
        for i in 0..=segments {
            let a = TAU * i as f32 / segments as f32;
            let centre = Vec3::new(a.cos(), 0.0, a.sin()) * major;
            for j in 0..=sides {
                let b = TAU * j as f32 / sides as f32;
                let n = Vec3::new(a.cos() * b.cos(), b.sin(), a.sin() * b.cos());
                m.vertices.push(Vertex {
                    position: (centre + n * minor).to_array(),
                    normal: n.to_array(),
                    ..Default::default()
                });
            }
        }
        let row = sides + 1;
        for i in 0..segments {
            for j in 0..sides {
                let a = i * row + j;
                m.indices
                    .extend_from_slice(&[a, a + 1, a + row, a + 1, a + row + 1, a + row]);
            }
        }
        m
    }

    /// A capped cylinder on the Y axis from `y = 0` to `height`, `radius` metres, the side
    /// cut into `stacks` rings so that it stays straight in a paraboloid map.
    pub fn cylinder(radius: f32, height: f32, segments: u32, stacks: u32) -> Mesh {
        let (segments, stacks) = (segments.max(3), stacks.max(1));
        let mut m = Mesh::default();
        for k in 0..=stacks {
            let y = height * k as f32 / stacks as f32;
            for s in 0..=segments {
                let a = TAU * s as f32 / segments as f32;
                let n = Vec3::new(a.cos(), 0.0, a.sin());
                m.vertices.push(Vertex {
                    position: [n.x * radius, y, n.z * radius],
                    normal: n.to_array(),
                    ..Default::default()
                });
            }
        }
        let row = segments + 1;
        for k in 0..stacks {
            for s in 0..segments {
                let a = k * row + s;
                m.indices
                    .extend_from_slice(&[a, a + row, a + 1, a + 1, a + row, a + row + 1]);
            }
        }
        for (y, ny) in [(0.0, -1.0), (height, 1.0)] {
            let centre = m.vertices.len() as u32;
            m.vertices.push(Vertex {
                position: [0.0, y, 0.0],
                normal: [0.0, ny, 0.0],
                ..Default::default()
            });
            for s in 0..=segments {
                let a = TAU * s as f32 / segments as f32;
                m.vertices.push(Vertex {
                    position: [a.cos() * radius, y, a.sin() * radius],
                    normal: [0.0, ny, 0.0],
                    ..Default::default()
                });
            }
            for s in 0..segments {
                m.indices
                    .extend_from_slice(&[centre, centre + 1 + s, centre + 2 + s]);
            }
        }
        m
    }

    /// Σ a · (b × c) / 6 over the triangles: a closed mesh's volume where it winds
    /// counter-clockwise seen from outside, minus its volume where clockwise (an open mesh's
    /// depends on the origin and means nothing).
    pub fn signed_volume(&self) -> f32 {
        let p = |i: u32| Vec3::from(self.vertices[i as usize].position);
        self.indices
            .chunks_exact(3)
            .map(|t| p(t[0]).dot(p(t[1]).cross(p(t[2]))) / 6.0)
            .sum()
    }

    /// The faces a closed, consistently wound mesh casts from: those towards the light, with
    /// the front its [`Self::signed_volume`] shows (the generators here wind clockwise seen
    /// from outside, glTF counter-clockwise).
    pub fn closed_faces(&self) -> dpsm::Faces {
        dpsm::Faces::FacingLight(if self.signed_volume() < 0.0 {
            wgpu::FrontFace::Cw
        } else {
            wgpu::FrontFace::Ccw
        })
    }

    /// The mesh's vertex positions transformed by `model`.
    pub fn world_positions(&self, model: Mat4) -> impl Iterator<Item = Vec3> + Clone + '_ {
        self.vertices
            .iter()
            .map(move |v| model.transform_point3(Vec3::from(v.position)))
    }
}

/// One placed mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    /// Index into [`Scene::meshes`].
    pub mesh: usize,
    /// Model-to-world matrix.
    pub model: Mat4,
    /// Linear RGB albedo.
    pub albedo: Vec3,
    /// Blinn-Phong exponent.
    pub shininess: f32,
    /// Metalness in [0, 1] (reflections only).
    pub metallic: f32,
    /// Perceptual roughness in [0, 1] (reflections only).
    pub roughness: f32,
    /// Index into [`Scene::textures`] of the base-colour texture, if any.
    pub texture: Option<usize>,
    /// Which of its triangles cast shadows (a glTF material's `doubleSided: false` makes
    /// [`dpsm::Faces::FacingLight`]); the ray-traced truth honours it too
    /// ([`Scene::one_sided_triangles`]).
    pub faces: dpsm::Faces,
    /// The alpha cutoff of an alpha-tested material (glTF `alphaMode: "MASK"`): the
    /// base-colour texture's alpha below it is a hole, in the camera's view and in the
    /// shadows ([`dpsm::AlphaMask`]). `None` for an opaque object (glTF `BLEND` too: it casts
    /// as opaque).
    pub mask: Option<f32>,
}

/// Where [`Scene::choose_lights`] took the lights from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LightSource {
    /// The positions the caller gave.
    Given,
    /// The scene's own (a file's `KHR_lights_punctual`, or a built-in scene's).
    Scene,
    /// [`Scene::auto_lights`].
    Automatic,
}

/// An RGBA8 image on the CPU, sRGB-encoded, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// `width × height × 4` bytes.
    pub rgba: Vec<u8>,
}

/// An axis-aligned box, world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Smallest corner.
    pub min: Vec3,
    /// Largest corner.
    pub max: Vec3,
}

impl Aabb {
    /// The box around `points`, or `None` when there are none.
    pub fn from_points(points: impl IntoIterator<Item = Vec3>) -> Option<Aabb> {
        let mut it = points.into_iter();
        let first = it.next()?;
        Some(it.fold(
            Aabb {
                min: first,
                max: first,
            },
            |b, p| Aabb {
                min: b.min.min(p),
                max: b.max.max(p),
            },
        ))
    }

    /// The centre.
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// The diagonal's length.
    pub fn diagonal(&self) -> f32 {
        self.min.distance(self.max)
    }
}

/// A scene on the CPU.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// Geometry, shared by objects.
    pub meshes: Vec<Mesh>,
    /// Placed meshes; all of them cast shadows.
    pub objects: Vec<Object>,
    /// Base-colour textures, shared by objects.
    pub textures: Vec<Texture>,
    /// Point lights (their `shadow` slots are filled in by whoever registers them).
    pub lights: Vec<PointLight>,
    /// The default camera.
    pub camera: Camera,
    /// What the scene is called in messages: its file, or "built-in room".
    pub name: String,
}

/// Colours of the built-in scene's lights, in order.
pub const LIGHT_PALETTE: [Vec3; 8] = [
    Vec3::new(1.0, 0.62, 0.3),
    Vec3::new(0.35, 0.6, 1.0),
    Vec3::new(0.45, 1.0, 0.5),
    Vec3::new(1.0, 0.4, 0.75),
    Vec3::new(1.0, 0.95, 0.55),
    Vec3::new(0.55, 1.0, 1.0),
    Vec3::new(0.8, 0.55, 1.0),
    Vec3::new(1.0, 1.0, 1.0),
];

/// Height of the built-in scene's lights, metres.
pub const BUILTIN_LIGHT_HEIGHT: f32 = 3.0;

impl Scene {
    /// The built-in scene: a 14 m × 14 m room open towards the camera (floor and three walls,
    /// 6 m high), two boxes, a sphere, a standing torus and four 5.5 m columns, lit by
    /// `lights` coloured point lights 3 m above the floor on a 3.5 m circle. The columns rise
    /// through the lights' hemisphere seam (with the default orientation, the horizontal plane
    /// through each light), so their shadows on the walls cross it.
    pub fn builtin(lights: usize) -> Scene {
        let cell = 0.5;
        let mut meshes = Vec::new();
        let mut objects = Vec::new();
        let mut add = |mesh: Mesh, model: Mat4, albedo: Vec3, shininess: f32| {
            meshes.push(mesh);
            objects.push(Object {
                mesh: meshes.len() - 1,
                model,
                albedo,
                shininess,
                metallic: 0.0,
                roughness: 0.5,
                texture: None,
                faces: dpsm::Faces::Both,
                mask: None,
            });
        };
        let (w, h) = (14.0f32, 6.0f32);
        let n = (w / cell) as u32;
        let nh = (h / cell) as u32;
        let half = w * 0.5;
        let wall = Vec3::splat(0.8);
        add(
            Mesh::grid(Vec3::new(-half, 0.0, half), Vec3::X * w, Vec3::NEG_Z * w, n, n),
            Mat4::IDENTITY,
            Vec3::splat(0.75),
            16.0,
        );
        add(
            Mesh::grid(Vec3::new(-half, 0.0, -half), Vec3::X * w, Vec3::Y * h, n, nh),
            Mat4::IDENTITY,
            wall,
            8.0,
        );
        add(
            Mesh::grid(Vec3::new(-half, 0.0, half), Vec3::NEG_Z * w, Vec3::Y * h, n, nh),
            Mat4::IDENTITY,
            wall,
            8.0,
        );
        add(
            Mesh::grid(Vec3::new(half, 0.0, -half), Vec3::Z * w, Vec3::Y * h, n, nh),
            Mat4::IDENTITY,
            wall,
            8.0,
        );
        add(
            Mesh::cuboid(Vec3::splat(1.5), cell),
            Mat4::from_rotation_translation(Quat::from_rotation_y(0.4), Vec3::new(-2.6, 0.75, -1.8)),
            Vec3::new(0.8, 0.3, 0.25),
            32.0,
        );
        add(
            Mesh::cuboid(Vec3::new(1.0, 2.2, 1.0), cell),
            Mat4::from_rotation_translation(Quat::from_rotation_y(-0.3), Vec3::new(2.4, 1.1, 1.4)),
            Vec3::new(0.3, 0.45, 0.8),
            32.0,
        );
        add(
            Mesh::sphere(0.9, 48, 24),
            Mat4::from_translation(Vec3::new(0.4, 1.6, -0.6)),
            Vec3::new(0.85, 0.85, 0.8),
            64.0,
        );
        add(
            Mesh::torus(0.8, 0.25, 48, 16),
            Mat4::from_rotation_translation(Quat::from_rotation_x(PI / 2.0), Vec3::new(-1.0, 1.05, 2.6)),
            Vec3::new(0.9, 0.75, 0.3),
            64.0,
        );
        for (x, z) in [(-4.6, -4.4), (4.6, -4.4), (-4.6, 3.4), (4.6, 3.4)] {
            add(
                Mesh::cylinder(0.35, 5.5, 24, 22),
                Mat4::from_translation(Vec3::new(x, 0.0, z)),
                Vec3::splat(0.7),
                16.0,
            );
        }
        let lights = (0..lights)
            .map(|i| {
                let a = TAU * (i as f32 + 0.5) / lights.max(1) as f32 + 0.3;
                PointLight {
                    position: Vec3::new(3.5 * a.cos(), BUILTIN_LIGHT_HEIGHT, 3.5 * a.sin() - 0.5),
                    color: LIGHT_PALETTE[i % LIGHT_PALETTE.len()],
                    intensity: 14.0,
                    range: 16.0,
                    shadow: None,
                    cone: None,
                }
            })
            .collect();
        Scene {
            meshes,
            objects,
            textures: Vec::new(),
            lights,
            camera: Camera {
                eye: Vec3::new(0.0, 7.0, 13.5),
                target: Vec3::new(0.0, 1.2, -1.0),
                fov_y: 50f32.to_radians(),
                near: 0.1,
                far: 60.0,
            },
            name: "built-in room".into(),
        }
    }

    /// A scalable benchmark scene of about `triangles` triangles: a subdivided floor and a
    /// square grid of spheres (each 960 triangles, 24 × 20 segments, radius 0.3 m, 1 m apart)
    /// around the origin, with `lights` lights on a ring 2.5 m up. Every sphere is its own
    /// object sharing one mesh, so the draw count grows with the scene as an engine's would.
    pub fn benchmark(triangles: usize, lights: usize) -> Scene {
        let sphere = Mesh::sphere(0.3, 24, 20);
        let per = sphere.triangle_count();
        let count = (triangles.saturating_sub(2 * 32 * 32) / per).max(1);
        let side = (count as f32).sqrt().ceil() as usize;
        let extent = side as f32;
        let mut scene = Scene::builtin_named("sphere", 1).expect("the sphere scene exists");
        let closed = sphere.closed_faces();
        scene.meshes = vec![
            Mesh::grid(
                Vec3::new(-extent * 0.5 - 1.0, 0.0, extent * 0.5 + 1.0),
                Vec3::X * (extent + 2.0),
                Vec3::NEG_Z * (extent + 2.0),
                32,
                32,
            ),
            sphere,
        ];
        scene.objects.clear();
        let plain = |mesh: usize, model: Mat4| Object {
            mesh,
            model,
            albedo: Vec3::splat(0.7),
            shininess: 16.0,
            metallic: 0.0,
            roughness: 0.5,
            texture: None,
            faces: dpsm::Faces::Both,
            mask: None,
        };
        scene.objects.push(plain(0, Mat4::IDENTITY));
        for k in 0..count {
            let (i, j) = ((k % side) as f32, (k / side) as f32);
            let at = Vec3::new(
                i - extent * 0.5 + 0.5,
                0.6 + 0.4 * ((i + j) * 0.7).sin(),
                j - extent * 0.5 + 0.5,
            );
            // The spheres are closed: they cast from the faces facing the light, as an engine
            // would draw them (the ground is an open grid, two-sided).
            scene.objects.push(Object {
                faces: closed,
                ..plain(1, Mat4::from_translation(at))
            });
        }
        let range = extent.max(4.0) * 1.5;
        scene.lights = (0..lights)
            .map(|i| {
                let a = TAU * i as f32 / lights.max(1) as f32;
                let r = extent * 0.3;
                PointLight {
                    position: Vec3::new(r * a.cos(), 2.5, r * a.sin()),
                    color: LIGHT_PALETTE[i % LIGHT_PALETTE.len()],
                    intensity: Self::intensity_for_range(range),
                    range,
                    shadow: None,
                    cone: None,
                }
            })
            .collect();
        scene.name = format!("benchmark:{}", scene.triangle_count());
        scene
    }

    /// A grid of `side × side` rooms, 5 m square with 2.5 m walls and a doorway in each wall,
    /// each holding a table, a stool and a lamp post, with one light per room under its ceiling
    /// (range 6 m, so a light reaches its room and the walls around it): a many-lights scene
    /// whose casters (every wall, table, stool and post its own object) are each reached by
    /// few lights. 16 × 16 rooms make 256 lights and about 690 k triangles in 1 793 casters.
    pub fn rooms(side: usize) -> Scene {
        let mut scene = Scene::builtin_named("sphere", 1).expect("the sphere scene exists");
        scene.meshes.clear();
        scene.objects.clear();
        let room = 5.0f32;
        let extent = room * side as f32;
        let half = extent * 0.5;
        let plain = |mesh: usize, model: Mat4| Object {
            mesh,
            model,
            albedo: Vec3::splat(0.7),
            shininess: 16.0,
            metallic: 0.0,
            roughness: 0.5,
            texture: None,
            faces: dpsm::Faces::Both,
            mask: None,
        };
        // Meshes: floor, a wall segment (1.5 m either side of a 2 m doorway), table, stool,
        // post.
        scene.meshes.push(Mesh::grid(
            Vec3::new(-half, 0.0, half),
            Vec3::X * extent,
            Vec3::NEG_Z * extent,
            (8 * side) as u32,
            (8 * side) as u32,
        ));
        scene.meshes.push(Mesh::cuboid(Vec3::new(1.5, 2.5, 0.15), 0.25));
        scene.meshes.push(Mesh::cuboid(Vec3::new(1.4, 0.75, 0.8), 0.2));
        scene.meshes.push(Mesh::sphere(0.25, 24, 16));
        scene.meshes.push(Mesh::cylinder(0.06, 1.8, 16, 8));
        // The walls, the table and the stool are closed and cast from the faces towards their
        // light; the floor is open, and the post's two caps wind the same way (one of them
        // inwards), so both stay two-sided.
        let closed: Vec<dpsm::Faces> = scene.meshes.iter().map(Mesh::closed_faces).collect();
        let plain = |mesh: usize, model: Mat4| match mesh {
            1..=3 => Object {
                faces: closed[mesh],
                ..plain(mesh, model)
            },
            _ => plain(mesh, model),
        };
        scene.objects.push(plain(0, Mat4::IDENTITY));
        let mut lights = Vec::new();
        for j in 0..side {
            for i in 0..side {
                let c = Vec3::new(
                    -half + room * (i as f32 + 0.5),
                    0.0,
                    -half + room * (j as f32 + 0.5),
                );
                // The south and west walls of each room (the others are its neighbours').
                for (dx, dz, turn) in [
                    (-1.75f32, -2.5f32, 0.0f32),
                    (1.75, -2.5, 0.0),
                    (-2.5, -1.75, 1.0),
                    (-2.5, 1.75, 1.0),
                ] {
                    let model = Mat4::from_translation(c + Vec3::new(dx, 1.25, dz))
                        * Mat4::from_rotation_y(turn * std::f32::consts::FRAC_PI_2);
                    scene.objects.push(plain(1, model));
                }
                let k = (i * 7 + j * 3) as f32;
                scene.objects.push(plain(
                    2,
                    Mat4::from_translation(c + Vec3::new(0.6 * k.sin(), 0.375, 0.5 * k.cos())),
                ));
                scene
                    .objects
                    .push(plain(3, Mat4::from_translation(c + Vec3::new(-1.2, 0.25, 1.1))));
                scene
                    .objects
                    .push(plain(4, Mat4::from_translation(c + Vec3::new(1.5, 0.0, -1.4))));
                lights.push(PointLight {
                    position: c + Vec3::new(0.3, 2.2, 0.2),
                    color: LIGHT_PALETTE[(i + j) % LIGHT_PALETTE.len()],
                    intensity: Self::intensity_for_range(6.0),
                    range: 6.0,
                    shadow: None,
                    cone: None,
                });
            }
        }
        scene.lights = lights;
        scene.name = format!("rooms:{side}x{side}");
        scene.camera = Camera {
            eye: Vec3::new(-half + 2.0, 9.0, half + 6.0),
            target: Vec3::ZERO,
            fov_y: 50f32.to_radians(),
            near: 0.05,
            far: 2.0 * extent + 20.0,
        };
        scene
    }

    /// Names accepted by [`Scene::builtin_named`].
    pub const BUILTIN_NAMES: [&'static str; 8] = [
        "room",
        "sphere",
        "lowpoly",
        "pillars",
        "dense",
        "seamwall",
        "pole",
        "seampenumbra",
    ];

    /// A built-in scene by name (see [`Scene::BUILTIN_NAMES`]), or `None` for an unknown name:
    /// - `room`: [`Scene::builtin`] with `lights` lights;
    /// - `sphere`: a sphere between a light and a plane (the analytic case);
    /// - `lowpoly`: a room of big unsubdivided quads with a few one-quad-per-face boxes, the
    ///   known worst case of paraboloids (long straight edges);
    /// - `pillars`: eight 6 m pillars around a light 2.5 m up, inside four walls: the pillars
    ///   rise through the light's seam and their shadows cross it on the walls;
    /// - `dense`: 200 small cubes and spheres floating over a floor;
    /// - `seamwall`: one two-triangle wall crossing the seam plane of a light in front of it,
    ///   with a subdivided wall and floor behind it: the chord-and-rim leak of seam-crossing
    ///   long edges (see [`dpsm::shadow`]) shows as light on the back wall.
    /// - `pole`: a thin 2.4 m pole standing on a floor, lit from the side and above, so its
    ///   shadow runs long across the floor from its foot: a soft shadow hardens towards the
    ///   contact;
    /// - `seampenumbra`: vertical posts between a light 1.5 m up and a wall, their shadows on
    ///   the wall crossing the light's seam plane (level with the light): a penumbra across the
    ///   seam.
    ///
    /// Every scene but `room` has one white light. [`Scene::SPOT_NAMES`] are spot-light scenes;
    /// [`Scene::MASK_NAMES`] (`fence`) has alpha-masked casters, [`Scene::MASK_TWIN_NAMES`]
    /// (`fencemesh`) the same shapes as triangles.
    pub fn builtin_named(name: &str, lights: usize) -> Option<Scene> {
        let white = |position: Vec3, range: f32| PointLight {
            position,
            color: Vec3::ONE,
            intensity: Self::intensity_for_range(range),
            range,
            shadow: None,
            cone: None,
        };
        let plain = |mesh: usize, model: Mat4, albedo: f32| Object {
            mesh,
            model,
            albedo: Vec3::splat(albedo),
            shininess: 16.0,
            metallic: 0.0,
            roughness: 0.5,
            texture: None,
            faces: dpsm::Faces::Both,
            mask: None,
        };
        let camera = |eye: Vec3, target: Vec3| Camera {
            eye,
            target,
            fov_y: 50f32.to_radians(),
            near: 0.05,
            far: 60.0,
        };
        let mut scene = Scene {
            meshes: Vec::new(),
            objects: Vec::new(),
            textures: Vec::new(),
            lights: Vec::new(),
            camera: camera(Vec3::new(0.0, 7.0, 11.0), Vec3::new(0.0, 0.5, 0.0)),
            name: format!("builtin:{name}"),
        };
        let add = |scene: &mut Scene, mesh: Mesh, model: Mat4, albedo: f32| {
            scene.meshes.push(mesh);
            let i = scene.meshes.len() - 1;
            scene.objects.push(plain(i, model, albedo));
        };
        // The fence's and the spot scenes' stage: a 12 × 8 m floor and a 12 × 4 m back wall.
        let stage = |scene: &mut Scene| {
            let floor = Mesh::grid(
                Vec3::new(-6.0, 0.0, 4.0),
                Vec3::X * 12.0,
                Vec3::NEG_Z * 8.0,
                48,
                32,
            );
            add(scene, floor, Mat4::IDENTITY, 0.75);
            let wall = Mesh::grid(Vec3::new(-6.0, 0.0, -4.0), Vec3::X * 12.0, Vec3::Y * 4.0, 48, 16);
            add(scene, wall, Mat4::IDENTITY, 0.8);
        };
        match name {
            "room" => return Some(Scene::builtin(lights)),
            "sphere" => {
                add(
                    &mut scene,
                    Mesh::sphere(0.6, 96, 48),
                    Mat4::from_translation(Vec3::new(0.3, 1.5, 0.45)),
                    0.8,
                );
                let floor = Mesh::grid(
                    Vec3::new(-6.0, 0.0, 6.0),
                    Vec3::X * 12.0,
                    Vec3::NEG_Z * 12.0,
                    48,
                    48,
                );
                add(&mut scene, floor, Mat4::IDENTITY, 0.75);
                scene.lights.push(white(Vec3::new(0.0, 3.0, 0.0), 10.0));
                scene.camera = camera(Vec3::new(0.0, 5.5, 5.0), Vec3::new(0.4, 0.0, 0.6));
            }
            "lowpoly" => {
                let (w, h) = (12.0f32, 5.0f32);
                let half = w * 0.5;
                add(
                    &mut scene,
                    Mesh::grid(Vec3::new(-half, 0.0, half), Vec3::X * w, Vec3::NEG_Z * w, 1, 1),
                    Mat4::IDENTITY,
                    0.75,
                );
                add(
                    &mut scene,
                    Mesh::grid(Vec3::new(-half, 0.0, -half), Vec3::X * w, Vec3::Y * h, 1, 1),
                    Mat4::IDENTITY,
                    0.8,
                );
                add(
                    &mut scene,
                    Mesh::grid(Vec3::new(-half, 0.0, half), Vec3::NEG_Z * w, Vec3::Y * h, 1, 1),
                    Mat4::IDENTITY,
                    0.8,
                );
                add(
                    &mut scene,
                    Mesh::grid(Vec3::new(half, 0.0, -half), Vec3::Z * w, Vec3::Y * h, 1, 1),
                    Mat4::IDENTITY,
                    0.8,
                );
                for (size, at, turn) in [
                    (Vec3::new(1.6, 1.6, 1.6), Vec3::new(-2.0, 0.8, -1.5), 0.5f32),
                    (Vec3::new(1.0, 2.6, 1.0), Vec3::new(2.2, 1.3, 0.8), -0.3),
                    (Vec3::new(3.0, 0.6, 0.8), Vec3::new(0.0, 0.3, 2.0), 0.1),
                ] {
                    add(
                        &mut scene,
                        Mesh::cuboid(size, 100.0),
                        Mat4::from_rotation_translation(Quat::from_rotation_y(turn), at),
                        0.6,
                    );
                }
                scene.lights.push(white(Vec3::new(0.5, 3.5, -0.5), 16.0));
            }
            "pillars" => {
                let w = 12.0f32;
                let half = w * 0.5;
                add(
                    &mut scene,
                    Mesh::grid(Vec3::new(-half, 0.0, half), Vec3::X * w, Vec3::NEG_Z * w, 24, 24),
                    Mat4::IDENTITY,
                    0.75,
                );
                for (o, u) in [
                    (Vec3::new(-half, 0.0, -half), Vec3::X),
                    (Vec3::new(-half, 0.0, half), Vec3::NEG_Z),
                    (Vec3::new(half, 0.0, -half), Vec3::Z),
                ] {
                    add(
                        &mut scene,
                        Mesh::grid(o, u * w, Vec3::Y * 6.0, 24, 12),
                        Mat4::IDENTITY,
                        0.8,
                    );
                }
                for k in 0..8 {
                    let a = TAU * k as f32 / 8.0 + 0.2;
                    let at = Vec3::new(2.5 * a.cos(), 0.0, 2.5 * a.sin());
                    add(
                        &mut scene,
                        Mesh::cylinder(0.3, 6.0, 24, 24),
                        Mat4::from_translation(at),
                        0.6,
                    );
                }
                scene.lights.push(white(Vec3::new(0.0, 2.5, 0.0), 16.0));
            }
            "dense" => {
                let floor = Mesh::grid(
                    Vec3::new(-6.0, 0.0, 6.0),
                    Vec3::X * 12.0,
                    Vec3::NEG_Z * 12.0,
                    24,
                    24,
                );
                add(&mut scene, floor, Mat4::IDENTITY, 0.75);
                let cube = Mesh::cuboid(Vec3::splat(0.22), 1.0);
                let ball = Mesh::sphere(0.13, 16, 8);
                scene.meshes.push(cube);
                scene.meshes.push(ball);
                let (ci, bi) = (scene.meshes.len() - 2, scene.meshes.len() - 1);
                for k in 0..200u32 {
                    // A fixed scatter: golden-ratio sequences in x, z and height.
                    let fx = (k as f32 * 0.618_034).fract();
                    let fz = (k as f32 * 0.754_878 + 0.3).fract();
                    let fy = (k as f32 * 0.569_840 + 0.1).fract();
                    let at = Vec3::new(-3.0 + 6.0 * fx, 0.4 + 2.2 * fy, -3.0 + 6.0 * fz);
                    let model = Mat4::from_rotation_translation(Quat::from_rotation_y(k as f32), at);
                    scene
                        .objects
                        .push(plain(if k % 2 == 0 { ci } else { bi }, model, 0.6));
                }
                scene.lights.push(white(Vec3::new(0.3, 4.0, -0.2), 12.0));
            }
            "seamwall" => {
                // Light 2 m up; the front wall spans y 0..3 so the light's horizontal seam
                // plane cuts it; the camera looks over it at the back wall and floor.
                let front = Mesh::grid(Vec3::new(-4.0, 0.0, -2.0), Vec3::X * 8.0, Vec3::Y * 3.0, 1, 1);
                add(&mut scene, front, Mat4::IDENTITY, 0.6);
                let back = Mesh::grid(Vec3::new(-6.0, 0.0, -6.0), Vec3::X * 12.0, Vec3::Y * 5.0, 48, 20);
                add(&mut scene, back, Mat4::IDENTITY, 0.8);
                let floor = Mesh::grid(
                    Vec3::new(-6.0, 0.0, 3.0),
                    Vec3::X * 12.0,
                    Vec3::NEG_Z * 9.0,
                    48,
                    36,
                );
                add(&mut scene, floor, Mat4::IDENTITY, 0.75);
                scene.lights.push(white(Vec3::new(0.0, 2.0, 0.0), 14.0));
                scene.camera = camera(Vec3::new(0.0, 7.0, 4.0), Vec3::new(0.0, 2.0, -6.0));
            }
            "pole" => {
                let floor = Mesh::grid(
                    Vec3::new(-5.0, 0.0, 5.0),
                    Vec3::X * 10.0,
                    Vec3::NEG_Z * 10.0,
                    40,
                    40,
                );
                add(&mut scene, floor, Mat4::IDENTITY, 0.75);
                add(&mut scene, Mesh::cylinder(0.05, 2.4, 16, 12), Mat4::IDENTITY, 0.6);
                // A lying bar touching the floor along its length: its shadow is a contact
                // shadow all the way.
                add(
                    &mut scene,
                    Mesh::cuboid(Vec3::new(1.6, 0.1, 0.1), 0.2),
                    Mat4::from_translation(Vec3::new(-1.2, 0.05, 1.0)),
                    0.6,
                );
                scene.lights.push(white(Vec3::new(1.6, 3.0, -0.8), 12.0));
                scene.camera = camera(Vec3::new(-1.5, 4.0, 5.0), Vec3::new(-1.0, 0.0, 0.5));
            }
            "seampenumbra" => {
                let wall = Mesh::grid(Vec3::new(-6.0, 0.0, -4.0), Vec3::X * 12.0, Vec3::Y * 4.0, 48, 16);
                add(&mut scene, wall, Mat4::IDENTITY, 0.8);
                let floor = Mesh::grid(
                    Vec3::new(-6.0, 0.0, 3.0),
                    Vec3::X * 12.0,
                    Vec3::NEG_Z * 7.0,
                    48,
                    28,
                );
                add(&mut scene, floor, Mat4::IDENTITY, 0.75);
                for x in [-1.2f32, -0.4, 0.4, 1.2] {
                    add(
                        &mut scene,
                        Mesh::cuboid(Vec3::new(0.12, 3.0, 0.12), 0.25),
                        Mat4::from_translation(Vec3::new(x, 1.5, -1.5)),
                        0.6,
                    );
                }
                scene.lights.push(white(Vec3::new(0.0, 1.5, 0.5), 12.0));
                scene.camera = camera(Vec3::new(0.0, 2.2, 4.0), Vec3::new(0.0, 1.5, -4.0));
            }
            "fence" | "fencemesh" => {
                // fencemesh: the same scene with the masks' shapes as opaque triangles (the
                // wires as strips, each leaf as its lens), the masked scene's geometric twin.
                let geometry = name == "fencemesh";
                stage(&mut scene);
                // A 5 x 2 m chain-link fence (the diamond repeats every 25 cm) ...
                let mut fence = Mesh::grid(Vec3::new(-3.5, 0.0, -1.5), Vec3::X * 5.0, Vec3::Y * 2.0, 20, 8);
                for v in &mut fence.vertices {
                    v.uv = [v.uv[0] * 20.0, v.uv[1] * 8.0];
                }
                if geometry {
                    fence = chain_link_mesh(&fence);
                }
                scene.textures.push(chain_link_texture(64));
                let masked = |mesh: usize, model: Mat4, texture: usize, albedo: f32| Object {
                    texture: Some(texture),
                    mask: (!geometry).then_some(0.5),
                    ..plain(mesh, model, albedo)
                };
                scene.meshes.push(fence);
                scene
                    .objects
                    .push(masked(scene.meshes.len() - 1, Mat4::IDENTITY, 0, 0.7));
                // ... and a row of leaf cards, turned this way and that, beside it.
                scene.textures.push(leaf_texture(64));
                let card = Mesh::grid(Vec3::new(-0.3, -0.3, 0.0), Vec3::X * 0.6, Vec3::Y * 0.6, 1, 1);
                scene
                    .meshes
                    .push(if geometry { leaf_mesh(&card, 24) } else { card });
                let card_mesh = scene.meshes.len() - 1;
                for k in 0..10 {
                    let t = k as f32;
                    let model = Mat4::from_translation(Vec3::new(
                        2.0 + 0.35 * t,
                        0.5 + 0.13 * (t * 1.7).sin() + 0.08 * t,
                        -1.0 + 0.1 * (t * 2.3).cos(),
                    )) * Mat4::from_rotation_y(0.6 * (t * 1.3).sin())
                        * Mat4::from_rotation_z(0.9 * t);
                    scene.objects.push(masked(card_mesh, model, 1, 0.6));
                }
                scene.lights.push(white(Vec3::new(0.3, 2.4, 1.2), 12.0));
                scene.camera = camera(Vec3::new(0.2, 2.6, 5.0), Vec3::new(0.0, 1.0, -2.0));
            }
            _ if Self::SPOT_NAMES.contains(&name) => {
                stage(&mut scene);
                add(
                    &mut scene,
                    Mesh::sphere(0.35, 48, 24),
                    Mat4::from_translation(Vec3::new(0.25, 1.3, -0.3)),
                    0.8,
                );
                add(
                    &mut scene,
                    Mesh::cuboid(Vec3::new(0.15, 1.6, 0.15), 0.2),
                    Mat4::from_translation(Vec3::new(-0.5, 0.8, 0.1)),
                    0.6,
                );
                add(
                    &mut scene,
                    Mesh::cuboid(Vec3::new(0.8, 0.5, 0.8), 0.2),
                    Mat4::from_rotation_translation(Quat::from_rotation_y(0.6), Vec3::new(1.0, 0.25, 0.7)),
                    0.6,
                );
                add(
                    &mut scene,
                    Mesh::cylinder(0.2, 1.2, 24, 12),
                    Mat4::from_translation(Vec3::new(-1.4, 0.0, -1.2)),
                    0.6,
                );
                let spot = |position: Vec3, degrees: f32| {
                    let mut l = white(position, 12.0);
                    let outer = degrees.to_radians();
                    l.cone = Some(SpotCone {
                        direction: Vec3::new(0.0, 0.0, -0.6) - position,
                        inner_angle: 0.85 * outer,
                        outer_angle: outer,
                    });
                    l
                };
                match name.strip_prefix("spot").and_then(|d| d.parse::<f32>().ok()) {
                    Some(degrees) => {
                        scene.lights.push(spot(Vec3::new(0.0, 3.2, 1.2), degrees));
                        scene.camera = if degrees < 60.0 {
                            camera(Vec3::new(0.0, 3.4, 3.6), Vec3::new(0.0, 0.0, -0.4))
                        } else {
                            camera(Vec3::new(0.0, 4.5, 6.5), Vec3::new(0.0, 0.6, -1.0))
                        };
                    }
                    None => {
                        for (x, degrees) in [(-3.6, 30.0), (-1.2, 90.0), (1.2, 150.0), (3.6, 179.0)] {
                            scene.lights.push(spot(Vec3::new(x, 3.2, 1.2), degrees));
                        }
                        scene.camera = camera(Vec3::new(0.0, 5.0, 7.5), Vec3::new(0.0, 0.6, -1.0));
                    }
                }
            }
            _ => return None,
        }
        Some(scene)
    }

    /// Spot-light scenes, also accepted by [`Scene::builtin_named`] (not in
    /// [`Scene::BUILTIN_NAMES`], which the point-light comparisons run): a floor, a back wall,
    /// a sphere, a post, a box and a cylinder under spots aimed at them, 3.2 m up:
    /// - `spots`: four spots of 30°, 90°, 150° and 179° side by side, in one atlas;
    /// - `spot30`, `spot90`, `spot150`, `spot179`: one spot of that cone (full angle), over
    ///   the same casters; what `accuracy --spots` measures.
    pub const SPOT_NAMES: [&'static str; 5] = ["spots", "spot30", "spot90", "spot150", "spot179"];

    /// The built-in scenes with alpha-masked casters, also accepted by
    /// [`Scene::builtin_named`]: `fence`, a chain-link fence (a 64² diamond mask repeating
    /// every 25 cm) and a row of leaf cards before a wall under a point light.
    pub const MASK_NAMES: [&'static str; 1] = ["fence"];

    /// The opaque twins of [`Self::MASK_NAMES`], also accepted by [`Scene::builtin_named`]:
    /// `fencemesh`, the fence scene with its wires and leaves as triangles of the masks'
    /// shapes (no masks), for comparing a masked scene with one of the same outline.
    pub const MASK_TWIN_NAMES: [&'static str; 1] = ["fencemesh"];

    /// Draws every alpha-masked object as opaque (its `mask` cleared): the scene's opaque twin,
    /// of the same geometry (`render --no-masks`, `accuracy --no-masks`); how many were masked.
    pub fn drop_masks(&mut self) -> usize {
        let masked = self.objects.iter().filter(|o| o.mask.is_some()).count();
        for o in &mut self.objects {
            o.mask = None;
        }
        masked
    }

    /// Triangles drawn per view: each object's mesh counted once per object.
    pub fn triangle_count(&self) -> usize {
        self.objects
            .iter()
            .map(|o| self.meshes[o.mesh].triangle_count())
            .sum()
    }

    /// The world-space box around every object's vertices, or `None` for an empty scene.
    pub fn bounds(&self) -> Option<Aabb> {
        Aabb::from_points(
            self.objects
                .iter()
                .flat_map(|o| self.meshes[o.mesh].world_positions(o.model)),
        )
    }

    /// A camera that frames `bounds`: from the front-right and above, looking at the centre,
    /// with near and far planes from the box's size.
    pub fn framing_camera(bounds: Aabb) -> Camera {
        let radius = (bounds.diagonal() * 0.5).max(1e-3);
        let fov_y = 45f32.to_radians();
        let distance = radius / (fov_y * 0.5).sin() * 1.05;
        let eye = bounds.center() + Vec3::new(0.45, 0.55, 1.0).normalize() * distance;
        Camera {
            eye,
            target: bounds.center(),
            fov_y,
            near: (distance - radius).max(distance * 1e-3),
            far: distance + radius * 2.0,
        }
    }

    /// `count` lights placed inside the scene's bounds: on a horizontal ring of radius 0.3 × the
    /// box's smaller horizontal half-extent around the centre, at 70 % of the box's height, with
    /// the built-in palette, range 1.5 × the diagonal and [`Scene::intensity_for_range`]. A
    /// position that falls inside a closed mesh (the nearest surface along all six axis
    /// directions is seen from behind, as from inside a duck) moves to 25 % of the box's
    /// height above the box, so a single object is lit from outside. `None` for an empty scene.
    pub fn auto_lights(&self, count: usize) -> Option<Vec<PointLight>> {
        let bounds = self.bounds()?;
        let triangles = self.world_triangles();
        let size = bounds.max - bounds.min;
        let c = bounds.center();
        let ring = 0.3 * size.x.min(size.z) * 0.5;
        let y = bounds.min.y + 0.7 * size.y;
        let diag = bounds.diagonal().max(1e-3);
        Some(
            (0..count)
                .map(|i| {
                    let a = TAU * i as f32 / count.max(1) as f32 + 0.4;
                    let mut position = Vec3::new(c.x + ring * a.cos(), y, c.z + ring * a.sin());
                    if inside_closed_mesh(&triangles, position) {
                        position.y = bounds.max.y + 0.25 * size.y.max(diag * 0.1);
                    }
                    PointLight {
                        position,
                        color: LIGHT_PALETTE[i % LIGHT_PALETTE.len()],
                        intensity: Self::intensity_for_range(1.5 * diag),
                        range: 1.5 * diag,
                        shadow: None,
                        cone: None,
                    }
                })
                .collect(),
        )
    }

    /// Adds a grey ground plane just below `bounds` (1 % of the box's height under it), three
    /// times the box's larger horizontal side, cut into 32 × 32 quads.
    pub fn add_ground(&mut self, bounds: Aabb) {
        let size = bounds.max - bounds.min;
        let side = 3.0 * size.x.max(size.z).max(1e-3);
        let c = bounds.center();
        let y = bounds.min.y - 0.01 * size.y.max(1e-3);
        let origin = Vec3::new(c.x - side * 0.5, y, c.z + side * 0.5);
        self.meshes
            .push(Mesh::grid(origin, Vec3::X * side, Vec3::NEG_Z * side, 32, 32));
        self.objects.push(Object {
            mesh: self.meshes.len() - 1,
            model: Mat4::IDENTITY,
            albedo: Vec3::splat(0.7),
            shininess: 8.0,
            metallic: 0.0,
            roughness: 0.5,
            texture: None,
            faces: dpsm::Faces::Both,
            mask: None,
        });
    }

    /// Chooses the scene's lights: `given` positions (with an optional range each, else 1.5 ×
    /// the diagonal) replace the scene's own; with none given, the scene keeps its own; with
    /// neither, [`Scene::auto_lights`] places `auto_count`. Placed lights take the palette and
    /// [`Scene::intensity_for_range`]. Returns where the lights came from. An empty scene keeps
    /// no lights.
    pub fn choose_lights(&mut self, given: &[(Vec3, Option<f32>)], auto_count: usize) -> LightSource {
        let Some(bounds) = self.bounds() else {
            self.lights.clear();
            return LightSource::Automatic;
        };
        if !given.is_empty() {
            let mut lights = self.auto_lights(given.len()).unwrap_or_default();
            for (l, (at, range)) in lights.iter_mut().zip(given) {
                l.position = *at;
                l.range = range.unwrap_or(1.5 * bounds.diagonal());
                l.intensity = Self::intensity_for_range(l.range);
            }
            self.lights = lights;
            LightSource::Given
        } else if !self.lights.is_empty() {
            LightSource::Scene
        } else {
            self.lights = self.auto_lights(auto_count).unwrap_or_default();
            LightSource::Automatic
        }
    }

    /// Points the camera from `eye` at `target` (world space), keeping its field of view, with
    /// near and far planes that take in the whole scene.
    pub fn look_from(&mut self, eye: Vec3, target: Vec3) {
        let (near, far) = match self.bounds() {
            Some(b) => (
                (b.diagonal() * 1e-3).max(1e-3),
                eye.distance(b.center()) + b.diagonal() * 2.0,
            ),
            None => (self.camera.near, self.camera.far),
        };
        self.camera = Camera {
            eye,
            target,
            near,
            far,
            ..self.camera
        };
    }

    /// The intensity given to placed lights of `range`: `0.06 · range²`, so that the falloff
    /// lights a scene of that size about as the built-in room is lit (range 16, intensity 14).
    pub fn intensity_for_range(range: f32) -> f32 {
        0.06 * range * range
    }

    /// Bytes the vertex and index buffers of this scene take on the GPU.
    pub fn buffer_bytes(&self) -> (u64, u64) {
        let v: u64 = self.meshes.iter().map(|m| m.vertices.len() as u64).sum();
        let i: u64 = self.meshes.iter().map(|m| m.indices.len() as u64).sum();
        (v * std::mem::size_of::<Vertex>() as u64, i * 4)
    }

    /// Checks the scene's vertex and index data against the device's `max_buffer_size`
    /// before anything is uploaded.
    ///
    /// # Errors
    /// [`SceneError::TooLarge`] naming the buffer that would not fit.
    pub fn check_buffer_limits(&self, limits: &wgpu::Limits) -> Result<(), SceneError> {
        let (v, i) = self.buffer_bytes();
        for (what, bytes) in [("vertex", v), ("index", i)] {
            if bytes > limits.max_buffer_size {
                return Err(SceneError::TooLarge {
                    name: self.name.clone(),
                    what,
                    bytes,
                    limit: limits.max_buffer_size,
                });
            }
        }
        Ok(())
    }

    /// Every object's triangles in world space, for CPU ray casts. A one-sided object's
    /// triangles ([`dpsm::Faces::FacingLight`]) wind counter-clockwise seen from their front
    /// in world space (reordered where the front face is `Cw` or the model matrix mirrors).
    pub fn world_triangles(&self) -> Vec<[Vec3; 3]> {
        let mut out = Vec::with_capacity(self.triangle_count());
        for o in &self.objects {
            let mesh = &self.meshes[o.mesh];
            let p: Vec<Vec3> = mesh.world_positions(o.model).collect();
            let flip = winds_clockwise(o);
            for t in mesh.indices.chunks_exact(3) {
                let (a, b, c) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
                out.push(if flip { [a, c, b] } else { [a, b, c] });
            }
        }
        out
    }

    /// For each of [`Self::world_triangles`], whether it casts only from its front
    /// (counter-clockwise) side.
    pub fn one_sided_triangles(&self) -> Vec<bool> {
        let mut out = Vec::with_capacity(self.triangle_count());
        for o in &self.objects {
            let one_sided = matches!(o.faces, dpsm::Faces::FacingLight(_));
            out.extend(std::iter::repeat_n(
                one_sided,
                self.meshes[o.mesh].triangle_count(),
            ));
        }
        out
    }

    /// For each of [`Self::world_triangles`], its alpha mask where its object has one (a
    /// mask and a texture): its corners' UVs in the same order, its image the object's texture
    /// (an index into [`Self::textures`]).
    pub fn triangle_masks(&self) -> Vec<Option<crate::raytrace::TriangleMask>> {
        let mut out = Vec::with_capacity(self.triangle_count());
        for o in &self.objects {
            let mesh = &self.meshes[o.mesh];
            let (Some(cutoff), Some(image)) = (o.mask, o.texture.filter(|&t| t < self.textures.len())) else {
                out.extend(std::iter::repeat_n(None, mesh.triangle_count()));
                continue;
            };
            // The same corner order as world_triangles.
            let flip = winds_clockwise(o);
            for t in mesh.indices.chunks_exact(3) {
                let uv = |k: usize| glam::Vec2::from(mesh.vertices[t[k] as usize].uv);
                let uvs = if flip {
                    [uv(0), uv(2), uv(1)]
                } else {
                    [uv(0), uv(1), uv(2)]
                };
                out.push(Some(crate::raytrace::TriangleMask { uvs, image, cutoff }));
            }
        }
        out
    }

    /// The ray-traced truth of this scene: its triangles, each one-sided where its object is
    /// and alpha-masked where its object is (the masks read at level 0).
    pub fn ray_tracer(&self) -> crate::raytrace::RayTracer {
        let images = self
            .textures
            .iter()
            .map(|t| crate::raytrace::MaskImage::from_rgba(t.width, t.height, &t.rgba))
            .collect();
        crate::raytrace::RayTracer::with_masks(
            &self.world_triangles(),
            &self.one_sided_triangles(),
            &self.triangle_masks(),
            images,
        )
    }
}

/// Whether one-sided object `o`'s triangles wind clockwise seen from their front in world
/// space (its front face is `Cw`, or its model matrix mirrors), so that
/// [`Scene::world_triangles`] reorders them.
fn winds_clockwise(o: &Object) -> bool {
    match o.faces {
        dpsm::Faces::FacingLight(front) => (front == wgpu::FrontFace::Cw) != (o.model.determinant() < 0.0),
        _ => false,
    }
}

/// Whether `p` is enclosed by back faces: along each of the six axis directions the nearest
/// triangle is hit from behind (its counter-clockwise front faces away from `p`).
fn inside_closed_mesh(triangles: &[[Vec3; 3]], p: Vec3) -> bool {
    [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z]
        .iter()
        .all(|&dir| match nearest_hit(triangles, p, dir) {
            Some(normal) => normal.dot(dir) > 0.0,
            None => false,
        })
}

/// The geometric normal of the nearest triangle along the ray, if any (Möller–Trumbore).
fn nearest_hit(triangles: &[[Vec3; 3]], origin: Vec3, dir: Vec3) -> Option<Vec3> {
    let mut best: Option<(f32, Vec3)> = None;
    for t in triangles {
        let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
        let p = dir.cross(e2);
        let det = e1.dot(p);
        if det.abs() < 1e-12 {
            continue;
        }
        let s = origin - t[0];
        let u = s.dot(p) / det;
        let q = s.cross(e1);
        let v = dir.dot(q) / det;
        let d = e2.dot(q) / det;
        if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && d > 0.0 && best.is_none_or(|(b, _)| d < b) {
            best = Some((d, e1.cross(e2)));
        }
    }
    best.map(|(_, n)| n)
}

/// Who uploads a [`GpuScene`]'s textures: a renderer that draws them, or (for the alpha masks
/// of a scene whose shadows alone are drawn) the queue.
#[derive(Clone, Copy)]
enum Textures<'a> {
    Renderer(&'a ForwardRenderer),
    Masks(&'a wgpu::Queue),
}

/// A scene's meshes uploaded into one vertex buffer and one index buffer.
pub struct GpuScene {
    /// All meshes' vertices, [`Vertex`] records.
    pub vertex_buffer: wgpu::Buffer,
    /// All meshes' indices, `u32`, relative to each mesh's first vertex.
    pub index_buffer: wgpu::Buffer,
    /// Per mesh: its index range in `index_buffer` and its first vertex.
    pub mesh_ranges: Vec<(Range<u32>, i32)>,
    /// Per mesh: its model-space bounding sphere.
    pub mesh_bounds: Vec<Option<BoundingSphere>>,
    /// The scene's textures, in [`Scene::textures`] order.
    pub textures: Vec<MaterialTexture>,
}

impl GpuScene {
    /// Uploads `scene`'s meshes, and its textures through `renderer` when given (without one,
    /// for the shadow pass alone, textures are skipped).
    ///
    /// # Errors
    /// [`SceneError::TooLarge`] before anything is uploaded when the vertex or index data
    /// exceed the device's `max_buffer_size`; [`SceneError::Texture`] for a texture the device
    /// cannot hold.
    pub fn upload(
        device: &wgpu::Device,
        renderer: Option<&ForwardRenderer>,
        scene: &Scene,
    ) -> Result<GpuScene, SceneError> {
        Self::upload_textures(device, renderer.map(Textures::Renderer), scene)
    }

    /// Uploads `scene` for its shadows alone: its meshes and, where an object is alpha-masked,
    /// its textures (no renderer binds them).
    ///
    /// # Errors
    /// As [`Self::upload`].
    pub fn upload_shadows(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        scene: &Scene,
    ) -> Result<GpuScene, SceneError> {
        let masked = scene
            .objects
            .iter()
            .any(|o| o.mask.is_some() && o.texture.is_some());
        Self::upload_textures(device, masked.then_some(Textures::Masks(queue)), scene)
    }

    fn upload_textures(
        device: &wgpu::Device,
        textures: Option<Textures>,
        scene: &Scene,
    ) -> Result<GpuScene, SceneError> {
        scene.check_buffer_limits(&device.limits())?;
        if textures.is_none() {
            if let Some(object) = scene
                .objects
                .iter()
                .position(|o| o.mask.is_some() && o.texture.is_some())
            {
                return Err(SceneError::MaskWithoutRenderer { object });
            }
        }
        let mut vertices: Vec<Vertex> = Vec::new();
        let mut indices: Vec<u32> = Vec::new();
        let mut mesh_ranges = Vec::new();
        let mut mesh_bounds = Vec::new();
        for m in &scene.meshes {
            let start = indices.len() as u32;
            let base = vertices.len() as i32;
            vertices.extend_from_slice(&m.vertices);
            indices.extend_from_slice(&m.indices);
            mesh_ranges.push((start..indices.len() as u32, base));
            mesh_bounds.push(BoundingSphere::from_points(
                m.vertices.iter().map(|v| Vec3::from(v.position)),
            ));
        }
        // wgpu rejects empty buffers in bindings; keep at least one element.
        if vertices.is_empty() {
            vertices.push(Vertex::default());
        }
        if indices.is_empty() {
            indices.push(0);
        }
        let vertex_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("dpsm scene vertices"),
            contents: bytemuck::cast_slice(&vertices),
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::STORAGE,
        });
        let index_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("dpsm scene indices"),
            contents: bytemuck::cast_slice(&indices),
            usage: wgpu::BufferUsages::INDEX | wgpu::BufferUsages::STORAGE,
        });
        let textures = match textures {
            Some(how) => scene
                .textures
                .iter()
                .enumerate()
                .map(|(index, t)| {
                    match how {
                        Textures::Renderer(r) => r.create_texture(t.width, t.height, &t.rgba),
                        Textures::Masks(queue) => {
                            MaterialTexture::new(device, queue, (t.width, t.height), &t.rgba)
                        }
                    }
                    .map_err(|e| SceneError::Texture {
                        index,
                        reason: e.to_string(),
                    })
                })
                .collect::<Result<_, _>>()?,
            None => Vec::new(),
        };
        Ok(GpuScene {
            vertex_buffer,
            index_buffer,
            mesh_ranges,
            mesh_bounds,
            textures,
        })
    }

    /// The alpha mask of object `o`: its base-colour texture's alpha against its cutoff, the
    /// UVs in the scene's own vertices.
    fn mask_of(&self, o: &Object) -> Option<dpsm::AlphaMask<'_>> {
        let (cutoff, texture) = (o.mask?, self.textures.get(o.texture?)?);
        Some(self.mask_with(texture, cutoff))
    }

    /// An alpha mask over the UVs of the scene's own vertices: `texture`'s alpha against
    /// `cutoff` (bench_report masks every caster with one to time the mask test).
    pub fn mask_with<'a>(&'a self, texture: &'a MaterialTexture, cutoff: f32) -> dpsm::AlphaMask<'a> {
        dpsm::AlphaMask {
            uvs: self.vertex_buffer.slice(..),
            uv: dpsm::UvAttribute {
                format: wgpu::VertexFormat::Float32x2,
                offset: std::mem::offset_of!(Vertex, uv) as u64,
                stride: std::mem::size_of::<Vertex>() as u64,
            },
            texture: texture.view(),
            sampler: texture.sampler(),
            cutoff,
        }
    }

    /// The shadow casters of `scene`'s objects, as [`dpsm::ShadowMaps::update`] takes them
    /// (alpha-masked objects with their masks).
    pub fn casters<'a>(&'a self, scene: &Scene) -> Vec<Caster<'a>> {
        scene
            .objects
            .iter()
            .map(|o| {
                let (range, base_vertex) = self.mesh_ranges[o.mesh].clone();
                Caster {
                    vertices: self.vertex_buffer.slice(..),
                    position: PositionAttribute {
                        format: wgpu::VertexFormat::Float32x3,
                        offset: 0,
                        stride: std::mem::size_of::<Vertex>() as u64,
                    },
                    indices: Some(CasterIndices {
                        buffer: self.index_buffer.slice(..),
                        format: wgpu::IndexFormat::Uint32,
                        base_vertex,
                    }),
                    range,
                    model: o.model,
                    bounds: self.mesh_bounds[o.mesh],
                    dynamic: false,
                    faces: o.faces,
                    mask: self.mask_of(o),
                }
            })
            .collect()
    }

    /// The forward renderer's draws of `scene`'s objects.
    pub fn draws<'a>(&'a self, scene: &Scene) -> Vec<MeshDraw<'a>> {
        scene
            .objects
            .iter()
            .map(|o| {
                let (range, base_vertex) = self.mesh_ranges[o.mesh].clone();
                MeshDraw {
                    vertices: self.vertex_buffer.slice(..),
                    indices: self.index_buffer.slice(..),
                    range,
                    base_vertex,
                    model: o.model,
                    albedo: o.albedo,
                    shininess: o.shininess,
                    metallic: o.metallic,
                    roughness: o.roughness,
                    texture: o.texture.and_then(|t| self.textures.get(t)),
                    alpha_cutoff: o.mask.filter(|_| o.texture.is_some()).unwrap_or(0.0),
                }
            })
            .collect()
    }
}

/// A chain-link mask of `size`² texels (one diamond of the fence's wire), grey where the wire
/// is (alpha 1) and a hole elsewhere (alpha 0).
pub fn chain_link_texture(size: u32) -> Texture {
    // Each texel's centre in UV (as a sampler reads it), so that the mask's wires lie where
    // chain_link_mesh puts the twin's strips.
    let wire = |x: u32, y: u32| {
        let (u, v) = ((x as f32 + 0.5) / size as f32, (y as f32 + 0.5) / size as f32);
        let near = |d: f32| (d - d.round()).abs() < 0.06;
        near(u + v) || near(u - v)
    };
    Texture {
        width: size,
        height: size,
        rgba: (0..size * size)
            .flat_map(|i| {
                let a = if wire(i % size, i / size) { 255 } else { 0 };
                [200, 200, 205, a]
            })
            .collect(),
    }
}

/// The keep side of a convex polygon `poly` clipped by the half-plane `n · p ≤ c`
/// (Sutherland–Hodgman).
fn clip_convex(poly: &[glam::Vec2], n: glam::Vec2, c: f32) -> Vec<glam::Vec2> {
    let mut out = Vec::new();
    for (i, &a) in poly.iter().enumerate() {
        let b = poly[(i + 1) % poly.len()];
        let (da, db) = (n.dot(a) - c, n.dot(b) - c);
        if da <= 0.0 {
            out.push(a);
        }
        if (da < 0.0) != (db < 0.0) && da != db {
            out.push(a + (b - a) * (da / (da - db)));
        }
    }
    out
}

/// A plane mesh made of the convex UV-space polygons `polys` of the flat mesh `flat` (a
/// [`Mesh::grid`] whose UVs map it affinely): each polygon fanned into triangles at the
/// positions its UVs have on `flat`, keeping `flat`'s normal and the polygons' UVs.
fn polygons_on(flat: &Mesh, polys: &[Vec<glam::Vec2>]) -> Mesh {
    // The affine map UV -> position from three of the grid's corners.
    let (v0, v1) = (&flat.vertices[0], &flat.vertices[1]);
    let v2 = flat
        .vertices
        .iter()
        .find(|v| (v.uv[1] - v0.uv[1]).abs() > 0.0 && (v.uv[0] - v0.uv[0]).abs() == 0.0)
        .expect("a grid has a second row");
    let (p0, uv0) = (Vec3::from(v0.position), glam::Vec2::from(v0.uv));
    let du = (Vec3::from(v1.position) - p0) / (v1.uv[0] - v0.uv[0]);
    let dv = (Vec3::from(v2.position) - p0) / (v2.uv[1] - v0.uv[1]);
    let mut m = Mesh::default();
    for poly in polys.iter().filter(|p| p.len() >= 3) {
        let base = m.vertices.len() as u32;
        for &uv in poly {
            let d = uv - uv0;
            m.vertices.push(Vertex {
                position: (p0 + du * d.x + dv * d.y).to_array(),
                normal: v0.normal,
                uv: uv.to_array(),
            });
        }
        for k in 1..poly.len() as u32 - 1 {
            m.indices.extend([base, base + k, base + k + 1]);
        }
    }
    m
}

/// The wires of [`chain_link_texture`] on the fence `flat` (a grid with UVs over `[0, U] ×
/// [0, V]`, a diamond per unit) as opaque strips: every band `|u ± v − k| < 0.06` clipped to
/// the fence's rectangle.
fn chain_link_mesh(flat: &Mesh) -> Mesh {
    let top = flat
        .vertices
        .iter()
        .fold(glam::Vec2::ZERO, |m, v| m.max(glam::Vec2::from(v.uv)));
    let rect = vec![
        glam::Vec2::ZERO,
        glam::Vec2::new(top.x, 0.0),
        top,
        glam::Vec2::new(0.0, top.y),
    ];
    let mut bands = Vec::new();
    for (n, lo, hi) in [
        (glam::Vec2::new(1.0, 1.0), 0.0, top.x + top.y),
        (glam::Vec2::new(1.0, -1.0), -top.y, top.x),
    ] {
        let mut k = lo.floor();
        while k <= hi.ceil() {
            let band = clip_convex(&clip_convex(&rect, n, k + 0.06), -n, -(k - 0.06));
            bands.push(band);
            k += 1.0;
        }
    }
    polygons_on(flat, &bands)
}

/// The lens of [`leaf_texture`] on the card `flat` (a grid with UVs over `[0, 1]²`) as an
/// opaque polygon of `2 × steps` sides.
fn leaf_mesh(flat: &Mesh, steps: u32) -> Mesh {
    // The texture's (u, v) in [-1, 1] (v down) at the card's UV (a, 1 - b).
    let at = |u: f32, v: f32| glam::Vec2::new((u + 1.0) / 2.0, (v + 1.0) / 2.0);
    let tip = 0.9f32.sqrt();
    let half = |v: f32| (1.0 - v * v / 0.9).max(0.0).sqrt() * 0.55 * (1.0 - 0.3 * v.abs());
    let vs: Vec<f32> = (0..=steps)
        .map(|i| -tip + 2.0 * tip * i as f32 / steps as f32)
        .collect();
    let mut lens: Vec<glam::Vec2> = vs.iter().map(|&v| at(half(v), v)).collect();
    lens.extend(
        vs.iter()
            .rev()
            .skip(1)
            .take(steps as usize - 1)
            .map(|&v| at(-half(v), v)),
    );
    polygons_on(flat, &[lens])
}

/// A leaf's mask of `size`² texels: a green pointed ellipse (alpha 1) with a hole of a notch
/// at its stem, on nothing (alpha 0).
pub fn leaf_texture(size: u32) -> Texture {
    // At each texel's centre, as for the chain link (leaf_mesh draws the same lens).
    let inside = |x: u32, y: u32| {
        let (u, v) = (
            (x as f32 + 0.5) / size as f32 * 2.0 - 1.0,
            (y as f32 + 0.5) / size as f32 * 2.0 - 1.0,
        );
        // A lens: two circular arcs meeting at the tips (0, ±0.95).
        let half = (1.0 - v * v / 0.9).max(0.0).sqrt() * 0.55;
        u.abs() < half * (1.0 - 0.3 * v.abs())
    };
    Texture {
        width: size,
        height: size,
        rgba: (0..size * size)
            .flat_map(|i| {
                let a = if inside(i % size, i / size) { 255 } else { 0 };
                [70, 150, 60, a]
            })
            .collect(),
    }
}
