//! glTF 2.0 loading (`.gltf` with external or embedded buffers, and `.glb`) into a [`Scene`]:
//! meshes, the node hierarchy, base colours and textures, cameras and `KHR_lights_punctual`
//! lights. Runs on the CPU alone.
//!
//! # What bad files get
//!
//! Errors ([`SceneError`]) for what cannot be rendered honestly: unreadable or malformed files,
//! schema violations, unsupported required extensions, missing or truncated buffers, accessors
//! that do not fit their buffer views or have the wrong type for their attribute, sparse
//! accessors, vertex indices out of range, an unknown scene index, and files with no triangles
//! left. Fallbacks with a warning in [`LoadReport::warnings`] for what can: a missing or
//! undecodable image (the material's base colour factor is used), non-finite positions and
//! zero-area triangles (those triangles are dropped and counted), points and lines (skipped),
//! missing or unusable normals (computed from the triangles), a spot light's unusable cone
//! angle (π/4 is used) or direction (the light is skipped), directional lights (skipped), a node reached twice (drawn once), non-finite node
//! transforms (the subtree is skipped), a file without scenes (its root nodes are used).
//!
//! # Lights without a range
//!
//! glTF point lights may omit `range` (infinite). A light without one gets the distance where
//! its inverse-square falloff drops to [`RANGE_CUTOFF`]: `range = sqrt(intensity / cutoff)`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::{Mat4, Vec3};
use gltf::mesh::Mode;

use super::{Mesh, Object, Scene, SceneError, Texture};
use crate::lighting::{PointLight, SpotCone, Vertex};

/// Radiance (intensity / distance², in the light's units) at which a light without a `range`
/// is cut off.
pub const RANGE_CUTOFF: f32 = 0.01;

/// Node nesting deeper than this is skipped (with a warning) rather than recursed into.
pub const MAX_DEPTH: usize = 256;

/// Extensions that may appear in `extensionsRequired`.
pub const SUPPORTED_REQUIRED_EXTENSIONS: &[&str] = &["KHR_lights_punctual"];

/// How to load a file.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LoadOptions {
    /// The scene to load; `None` takes the file's default scene (or its first).
    pub scene_index: Option<usize>,
}

/// What the loader found besides the scene.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoadReport {
    /// Scenes in the file.
    pub scenes: usize,
    /// The scene that was loaded.
    pub scene_index: Option<usize>,
    /// Nodes visited in the loaded scene.
    pub nodes: usize,
    /// Distinct glTF primitives turned into meshes.
    pub primitives: usize,
    /// Triangles of those primitives, each counted once (instances not multiplied).
    pub triangles: usize,
    /// Drawn instances (objects).
    pub instances: usize,
    /// Materials in the file.
    pub materials: usize,
    /// Cameras in the file.
    pub cameras: usize,
    /// Lights placed by the loaded scene's nodes.
    pub lights: usize,
    /// Whether the scene's camera came from the file.
    pub file_camera: bool,
    /// Triangles dropped for non-finite positions.
    pub dropped_non_finite: usize,
    /// Triangles dropped for zero area.
    pub dropped_degenerate: usize,
    /// Everything that was worked around, one line each.
    pub warnings: Vec<String>,
}

struct Loader<'a> {
    path: PathBuf,
    base: &'a Path,
    doc: &'a gltf::Document,
    buffers: &'a [gltf::buffer::Data],
    scene: Scene,
    report: LoadReport,
    /// glTF (mesh, primitive) → our mesh, `None` when skipped.
    primitives: HashMap<(usize, usize), Option<usize>>,
    /// glTF image → our texture, `None` when it failed to load.
    images: HashMap<usize, Option<usize>>,
    visited: Vec<bool>,
    camera: Option<crate::lighting::Camera>,
}

/// Loads the glTF or GLB file at `path`.
///
/// Returns the scene (meshes, objects with world matrices, textures, the file's lights and its
/// camera, else a camera framing the bounds) and a report of counts and warnings.
///
/// # Errors
/// A [`SceneError`] naming the file for every failure listed in the module docs; never panics.
pub fn load(path: &Path, options: &LoadOptions) -> Result<(Scene, LoadReport), SceneError> {
    let bytes = std::fs::read(path).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    load_from_bytes(path, &bytes, options)
}

/// Loads glTF or GLB `bytes`; `path` names the file in messages and its folder resolves
/// relative URIs.
///
/// # Errors
/// As [`load`].
pub fn load_from_bytes(
    path: &Path,
    bytes: &[u8],
    options: &LoadOptions,
) -> Result<(Scene, LoadReport), SceneError> {
    let p = || path.to_path_buf();
    check_glb_header(bytes).map_err(|message| SceneError::Parse { path: p(), message })?;
    let gltf = gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| SceneError::Parse {
        path: p(),
        message: e.to_string(),
    })?;
    let unsupported: Vec<String> = gltf
        .extensions_required()
        .filter(|e| !SUPPORTED_REQUIRED_EXTENSIONS.contains(e))
        .map(str::to_owned)
        .collect();
    if !unsupported.is_empty() {
        return Err(SceneError::UnsupportedExtensions {
            path: p(),
            names: unsupported,
        });
    }
    // gltf-json's validator indexes a primitive's POSITION accessor before checking that it
    // exists, so dangling attribute indices are caught here first.
    check_attribute_indices(gltf.document.as_json())
        .map_err(|message| SceneError::Invalid { path: p(), message })?;
    let blob = gltf.blob;
    let doc = gltf::Document::from_json(gltf.document.into_json()).map_err(|e| SceneError::Invalid {
        path: p(),
        message: e.to_string(),
    })?;
    let base = path.parent().unwrap_or(Path::new("."));
    let buffers = load_buffers(path, base, &doc, blob)?;

    let mut loader = Loader {
        path: p(),
        base,
        doc: &doc,
        buffers: &buffers,
        scene: Scene {
            meshes: Vec::new(),
            objects: Vec::new(),
            textures: Vec::new(),
            lights: Vec::new(),
            camera: crate::lighting::Camera {
                eye: Vec3::ONE,
                target: Vec3::ZERO,
                fov_y: 1.0,
                near: 0.1,
                far: 100.0,
            },
            name: path.display().to_string(),
        },
        report: LoadReport {
            scenes: doc.scenes().count(),
            materials: doc.materials().count(),
            cameras: doc.cameras().count(),
            ..Default::default()
        },
        primitives: HashMap::new(),
        images: HashMap::new(),
        visited: vec![false; doc.nodes().count()],
        camera: None,
    };
    let roots: Vec<gltf::Node> = match options.scene_index {
        Some(index) => {
            let scene = doc.scenes().nth(index).ok_or(SceneError::SceneIndex {
                path: p(),
                index,
                count: loader.report.scenes,
            })?;
            loader.report.scene_index = Some(index);
            scene.nodes().collect()
        }
        None => match doc.default_scene().or_else(|| doc.scenes().next()) {
            Some(scene) => {
                loader.report.scene_index = Some(scene.index());
                if loader.report.scenes > 1 {
                    loader.warn(format!(
                        "the file has {} scenes; loading scene {} (choose another with the scene index)",
                        loader.report.scenes,
                        scene.index()
                    ));
                }
                scene.nodes().collect()
            }
            None => {
                loader.warn("the file has no scenes; drawing its root nodes".into());
                let mut child = vec![false; doc.nodes().count()];
                for n in doc.nodes() {
                    for c in n.children() {
                        child[c.index()] = true;
                    }
                }
                doc.nodes().filter(|n| !child[n.index()]).collect()
            }
        },
    };
    for node in roots {
        loader.visit(node, Mat4::IDENTITY, 0)?;
    }
    loader.finish()
}

/// A GLB's 12-byte header and chunk headers are sound: the gltf crate subtracts these lengths
/// without checking them (an overflow panic in debug builds).
fn check_glb_header(bytes: &[u8]) -> Result<(), String> {
    if !bytes.starts_with(b"glTF") {
        return Ok(());
    }
    let word = |at: usize| {
        bytes
            .get(at..at + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    let length = word(8).ok_or("the GLB header is cut short")?;
    if length < 12 || length > bytes.len() {
        return Err(format!(
            "the GLB header declares {length} bytes but the file holds {}",
            bytes.len()
        ));
    }
    let mut at = 12;
    while at < length {
        let chunk = word(at).ok_or("a GLB chunk header is cut short")?;
        word(at + 4).ok_or("a GLB chunk header is cut short")?;
        let end = (at + 8).checked_add(chunk).filter(|e| *e <= length);
        at = end.ok_or_else(|| format!("a GLB chunk of {chunk} bytes runs past the {length}-byte file"))?;
    }
    Ok(())
}

/// Every mesh attribute, morph target and index accessor index names an existing accessor.
fn check_attribute_indices(root: &gltf::json::Root) -> Result<(), String> {
    let n = root.accessors.len();
    for (mi, mesh) in root.meshes.iter().enumerate() {
        for (pi, prim) in mesh.primitives.iter().enumerate() {
            let targets = prim
                .targets
                .iter()
                .flatten()
                .flat_map(|t| [t.positions, t.normals, t.tangents].into_iter().flatten());
            let bad = prim
                .attributes
                .values()
                .copied()
                .chain(prim.indices)
                .chain(targets)
                .find(|a| a.value() >= n);
            if let Some(a) = bad {
                return Err(format!(
                    "mesh {mi} primitive {pi} refers to accessor {} but the file has {n}",
                    a.value()
                ));
            }
        }
    }
    Ok(())
}

fn load_buffers(
    path: &Path,
    base: &Path,
    doc: &gltf::Document,
    mut blob: Option<Vec<u8>>,
) -> Result<Vec<gltf::buffer::Data>, SceneError> {
    let mut out = Vec::new();
    for buffer in doc.buffers() {
        let data = gltf::buffer::Data::from_source_and_blob(buffer.source(), Some(base), &mut blob).map_err(
            |e| SceneError::Buffer {
                path: path.to_path_buf(),
                buffer: buffer.index(),
                message: match buffer.source() {
                    gltf::buffer::Source::Uri(uri) if !uri.starts_with("data:") => {
                        format!("{} ({e})", base.join(uri).display())
                    }
                    _ => e.to_string(),
                },
            },
        )?;
        if data.len() < buffer.length() {
            return Err(SceneError::ShortBuffer {
                path: path.to_path_buf(),
                buffer: buffer.index(),
                expected: buffer.length(),
                actual: data.len(),
            });
        }
        out.push(data);
    }
    Ok(out)
}

impl Loader<'_> {
    fn warn(&mut self, w: String) {
        self.report.warnings.push(w);
    }

    fn visit(&mut self, node: gltf::Node, parent: Mat4, depth: usize) -> Result<(), SceneError> {
        if depth > MAX_DEPTH {
            self.warn(format!(
                "node {} is nested deeper than {MAX_DEPTH} levels; its subtree is skipped",
                node.index()
            ));
            return Ok(());
        }
        if self.visited[node.index()] {
            self.warn(format!(
                "node {} is reached twice (a cycle or a shared child); drawn once",
                node.index()
            ));
            return Ok(());
        }
        self.visited[node.index()] = true;
        self.report.nodes += 1;
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if !world.is_finite() {
            self.warn(format!(
                "node {} has a non-finite transform; its subtree is skipped",
                node.index()
            ));
            return Ok(());
        }
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                let key = (mesh.index(), prim.index());
                let ours = match self.primitives.get(&key) {
                    Some(m) => *m,
                    None => {
                        let m = self.primitive(&mesh, &prim)?;
                        self.primitives.insert(key, m);
                        m
                    }
                };
                if let Some(mesh_index) = ours {
                    let material = prim.material();
                    let (albedo, shininess, metallic, roughness, texture) = self.material(&material);
                    // A single-sided material casts from its front (counter-clockwise in
                    // glTF) alone, as the engines that load it draw it.
                    let faces = if material.double_sided() {
                        dpsm::Faces::Both
                    } else {
                        dpsm::Faces::FacingLight(wgpu::FrontFace::Ccw)
                    };
                    let mask = self.mask(&material, texture);
                    self.scene.objects.push(Object {
                        mesh: mesh_index,
                        model: world,
                        albedo,
                        shininess,
                        metallic,
                        roughness,
                        texture,
                        faces,
                        mask,
                    });
                }
            }
        }
        if let Some(cam) = node.camera() {
            if self.camera.is_none() {
                self.camera = Some(camera(&cam, world));
            }
        }
        if let Some(light) = node.light() {
            self.light(&light, world);
        }
        for child in node.children() {
            self.visit(child, world, depth + 1)?;
        }
        Ok(())
    }

    fn light(&mut self, light: &gltf::khr_lights_punctual::Light, world: Mat4) {
        use gltf::khr_lights_punctual::Kind;
        let name = light.name().unwrap_or("unnamed").to_owned();
        match light.kind() {
            Kind::Directional => {
                self.warn(format!(
                    "light {} ({name}) is directional: skipped (dpsm shadows point lights)",
                    light.index()
                ));
                return;
            }
            Kind::Spot { .. } | Kind::Point => {}
        }
        // glTF's cone angles are half-angles from the axis, outer in (0, π/2], inner in
        // [0, outer); the spot shines along the node's −Z.
        let cone = match light.kind() {
            Kind::Spot {
                inner_cone_angle,
                outer_cone_angle,
            } => {
                let outer = if outer_cone_angle.is_finite() && outer_cone_angle > 0.0 {
                    outer_cone_angle.min(std::f32::consts::FRAC_PI_2)
                } else {
                    self.warn(format!(
                        "light {} ({name}) has outerConeAngle {outer_cone_angle}: π/4 is used",
                        light.index()
                    ));
                    std::f32::consts::FRAC_PI_4
                };
                let inner = if inner_cone_angle.is_finite() && inner_cone_angle >= 0.0 {
                    inner_cone_angle.min(outer)
                } else {
                    0.0
                };
                let direction = world.transform_vector3(Vec3::NEG_Z);
                if !(direction.is_finite() && direction.length() > 0.0) {
                    self.warn(format!(
                        "light {} ({name}) has no usable direction (its node's transform): skipped",
                        light.index()
                    ));
                    return;
                }
                Some(SpotCone {
                    direction: direction.normalize(),
                    inner_angle: 2.0 * inner,
                    outer_angle: 2.0 * outer,
                })
            }
            _ => None,
        };
        let intensity = light.intensity();
        if !(intensity.is_finite() && intensity >= 0.0) {
            self.warn(format!(
                "light {} ({name}) has intensity {intensity}: skipped",
                light.index()
            ));
            return;
        }
        let range = match light.range() {
            Some(r) if r.is_finite() && r > 0.0 => r,
            Some(r) => {
                self.warn(format!(
                    "light {} ({name}) has range {r}: computed from its intensity",
                    light.index()
                ));
                range_from_intensity(intensity)
            }
            None => range_from_intensity(intensity),
        };
        let mut color = Vec3::from(light.color());
        if !(color.is_finite() && color.min_element() >= 0.0) {
            self.warn(format!(
                "light {} ({name}) has colour {color}: white is used",
                light.index()
            ));
            color = Vec3::ONE;
        }
        let position = world.transform_point3(Vec3::ZERO);
        if !position.is_finite() {
            self.warn(format!(
                "light {} ({name}) lands at {position}: skipped",
                light.index()
            ));
            return;
        }
        self.scene.lights.push(PointLight {
            position,
            color,
            intensity,
            range,
            shadow: None,
            cone,
        });
        self.report.lights += 1;
    }

    /// The alpha cutoff of `material` where it is `alphaMode: "MASK"` with a base-colour
    /// texture (whose alpha is the mask): glTF multiplies the texture's alpha by the base
    /// colour factor's, so the cutoff on the texture alone is `alphaCutoff / factor` (at most
    /// 1). `BLEND` casts as opaque, as engines' shadow passes draw it; a mask without a
    /// texture is opaque or invisible as a whole and is kept opaque, with a warning.
    fn mask(&mut self, material: &gltf::Material, texture: Option<usize>) -> Option<f32> {
        if material.alpha_mode() != gltf::material::AlphaMode::Mask {
            return None;
        }
        let cutoff = material.alpha_cutoff().unwrap_or(0.5);
        let factor = material.pbr_metallic_roughness().base_color_factor()[3];
        if texture.is_none() || factor.is_nan() || factor <= 0.0 {
            self.warn(format!(
                "material {:?} is alphaMode MASK without a base-colour texture (or with factor alpha 0); it casts as opaque",
                material.name().unwrap_or("unnamed")
            ));
            return None;
        }
        Some((cutoff / factor).clamp(0.0, 1.0))
    }

    /// (linear albedo, Blinn-Phong exponent, texture) of a material.
    /// Albedo, Blinn-Phong exponent, metalness, roughness and base-colour texture of `m`.
    fn material(&mut self, m: &gltf::Material) -> (Vec3, f32, f32, f32, Option<usize>) {
        let pbr = m.pbr_metallic_roughness();
        let f = pbr.base_color_factor();
        let albedo = Vec3::new(f[0], f[1], f[2]);
        let albedo = if albedo.is_finite() {
            albedo.clamp(Vec3::ZERO, Vec3::ONE)
        } else {
            Vec3::ONE
        };
        // A rough equivalence: α = roughness², exponent 2/α² − 2.
        let roughness = pbr.roughness_factor();
        let roughness = if roughness.is_nan() {
            1.0
        } else {
            roughness.clamp(0.0, 1.0)
        };
        let r = roughness.max(0.05);
        let shininess = (2.0 / (r * r * r * r) - 2.0).clamp(2.0, 256.0);
        // The metallic-roughness texture is not read: where one modulates the factor (most
        // assets set the factor to 1 and paint the metals), the surface counts as dielectric.
        let metallic = if pbr.metallic_roughness_texture().is_some() || pbr.metallic_factor().is_nan() {
            0.0
        } else {
            pbr.metallic_factor().clamp(0.0, 1.0)
        };
        let texture = pbr.base_color_texture().and_then(|info| {
            if info.tex_coord() != 0 {
                let set = info.tex_coord();
                self.warn(format!(
                    "material {:?} samples its base colour with TEXCOORD_{set}; only TEXCOORD_0 is read, so the factor is used",
                    m.index()
                ));
                return None;
            }
            self.image(info.texture().source())
        });
        (albedo, shininess, metallic, roughness, texture)
    }

    fn image(&mut self, image: gltf::Image) -> Option<usize> {
        if let Some(t) = self.images.get(&image.index()) {
            return *t;
        }
        let loaded = self.decode_image(&image);
        let ours = match loaded {
            Ok(t) => {
                self.scene.textures.push(t);
                Some(self.scene.textures.len() - 1)
            }
            Err(why) => {
                self.warn(format!(
                    "image {} {why}; materials using it fall back to their base colour factor",
                    image.index()
                ));
                None
            }
        };
        self.images.insert(image.index(), ours);
        ours
    }

    fn decode_image(&self, image: &gltf::Image) -> Result<Texture, String> {
        let bytes: Vec<u8> = match image.source() {
            gltf::image::Source::View { view, .. } => {
                let data = &self.buffers[view.buffer().index()];
                data.get(view.offset()..view.offset().saturating_add(view.length()))
                    .ok_or_else(|| "lies outside its buffer".to_string())?
                    .to_vec()
            }
            gltf::image::Source::Uri { uri, .. } => {
                if let Some(rest) = uri.strip_prefix("data:") {
                    let (_, b64) = rest
                        .split_once(";base64,")
                        .ok_or("has a data URI that is not base64")?;
                    decode_base64(b64).ok_or("has a malformed base64 data URI")?
                } else {
                    let file = self.base.join(percent_decode(uri));
                    std::fs::read(&file).map_err(|e| format!("({}) cannot be read: {e}", file.display()))?
                }
            }
        };
        let img = image::load_from_memory(&bytes).map_err(|e| format!("cannot be decoded: {e}"))?;
        let rgba = img.to_rgba8();
        Ok(Texture {
            width: rgba.width(),
            height: rgba.height(),
            rgba: rgba.into_raw(),
        })
    }

    fn accessor_error(&self, mesh: usize, primitive: usize, accessor: usize, reason: String) -> SceneError {
        SceneError::Accessor {
            path: self.path.clone(),
            mesh,
            primitive,
            accessor,
            reason,
        }
    }

    /// Checks that `a` holds `count` elements of `dims` components of one of `types`, wholly
    /// inside its buffer view and buffer, and is not sparse.
    fn check_accessor(
        &self,
        mesh: usize,
        prim: usize,
        a: &gltf::Accessor,
        what: &str,
        dims: gltf::accessor::Dimensions,
        types: &[gltf::accessor::DataType],
    ) -> Result<(), SceneError> {
        let err = |reason: String| self.accessor_error(mesh, prim, a.index(), reason);
        if a.sparse().is_some() {
            return Err(err(format!(
                "{what} uses a sparse accessor, which dpsm does not read"
            )));
        }
        if a.dimensions() != dims || !types.contains(&a.data_type()) {
            return Err(err(format!(
                "{what} must be {dims:?} of {types:?}, found {:?} of {:?}",
                a.dimensions(),
                a.data_type()
            )));
        }
        let Some(view) = a.view() else {
            return Err(err(format!("{what} has no buffer view")));
        };
        let elem = a.size();
        let stride = view.stride().unwrap_or(elem);
        if stride < elem {
            return Err(err(format!(
                "{what}: byte stride {stride} is below the element size {elem}"
            )));
        }
        let count = a.count();
        if count == 0 {
            return Err(err(format!("{what} has no elements")));
        }
        let need = (count - 1)
            .checked_mul(stride)
            .and_then(|n| n.checked_add(elem))
            .and_then(|n| n.checked_add(a.offset()));
        let view_end = view.offset().checked_add(view.length());
        let buffer_len = self.buffers[view.buffer().index()].len();
        match (need, view_end) {
            (Some(need), Some(end)) if need <= view.length() && end <= buffer_len => Ok(()),
            _ => Err(err(format!(
                "{what}: {count} elements at offset {} with stride {stride} do not fit buffer view {} \
                 ({} bytes at {} in a {buffer_len}-byte buffer)",
                a.offset(),
                view.index(),
                view.length(),
                view.offset()
            ))),
        }
    }

    /// Converts one primitive to a [`Mesh`]; `None` (with a warning) when it has nothing to draw.
    fn primitive(&mut self, mesh: &gltf::Mesh, prim: &gltf::Primitive) -> Result<Option<usize>, SceneError> {
        use gltf::accessor::{DataType as T, Dimensions as D};
        let (mi, pi) = (mesh.index(), prim.index());
        let mode = prim.mode();
        if matches!(
            mode,
            Mode::Points | Mode::Lines | Mode::LineLoop | Mode::LineStrip
        ) {
            self.warn(format!(
                "mesh {mi} primitive {pi}: {mode:?} skipped (only triangles cast shadows)"
            ));
            return Ok(None);
        }
        let Some(pos_acc) = prim.get(&gltf::Semantic::Positions) else {
            self.warn(format!(
                "mesh {mi} primitive {pi}: no POSITION attribute; skipped"
            ));
            return Ok(None);
        };
        self.check_accessor(mi, pi, &pos_acc, "POSITION", D::Vec3, &[T::F32])?;
        let buffers = self.buffers;
        let reader = prim.reader(move |b| buffers.get(b.index()).map(|d| &d[..]));
        let path = self.path.clone();
        // Only reached if the gltf reader refuses an accessor that check_accessor accepted.
        let read_err = |what: &str, accessor: usize| SceneError::Accessor {
            path: path.clone(),
            mesh: mi,
            primitive: pi,
            accessor,
            reason: format!("{what} could not be read"),
        };
        let positions: Vec<Vec3> = reader
            .read_positions()
            .ok_or_else(|| read_err("POSITION", pos_acc.index()))?
            .map(Vec3::from)
            .collect();
        let n = positions.len();
        let normals: Option<Vec<Vec3>> = match prim.get(&gltf::Semantic::Normals) {
            Some(a) if a.count() == n => {
                self.check_accessor(mi, pi, &a, "NORMAL", D::Vec3, &[T::F32])?;
                Some(
                    reader
                        .read_normals()
                        .ok_or_else(|| read_err("NORMAL", a.index()))?
                        .map(Vec3::from)
                        .collect(),
                )
            }
            Some(a) => {
                self.warn(format!(
                    "mesh {mi} primitive {pi}: NORMAL has {} elements for {n} positions; normals computed instead",
                    a.count()
                ));
                None
            }
            None => None,
        };
        let uvs: Option<Vec<[f32; 2]>> = match prim.get(&gltf::Semantic::TexCoords(0)) {
            Some(a) if a.count() == n => {
                self.check_accessor(mi, pi, &a, "TEXCOORD_0", D::Vec2, &[T::F32, T::U8, T::U16])?;
                Some(
                    reader
                        .read_tex_coords(0)
                        .ok_or_else(|| read_err("TEXCOORD_0", a.index()))?
                        .into_f32()
                        .collect(),
                )
            }
            Some(_) => {
                self.warn(format!(
                    "mesh {mi} primitive {pi}: TEXCOORD_0 count differs from POSITION; ignored"
                ));
                None
            }
            None => None,
        };
        let indices: Vec<u32> = match prim.indices() {
            Some(a) => {
                self.check_accessor(mi, pi, &a, "indices", D::Scalar, &[T::U8, T::U16, T::U32])?;
                let idx: Vec<u32> = reader
                    .read_indices()
                    .ok_or_else(|| read_err("indices", a.index()))?
                    .into_u32()
                    .collect();
                if let Some(&bad) = idx.iter().find(|&&i| i as usize >= n) {
                    return Err(SceneError::IndexOutOfRange {
                        path: self.path.clone(),
                        mesh: mi,
                        primitive: pi,
                        index: bad,
                        vertices: n,
                    });
                }
                idx
            }
            None => (0..n as u32).collect(),
        };
        let triangles = triangle_list(mode, &indices);

        // Drop triangles with non-finite corners and zero area; keep only used vertices.
        let mut remap = vec![u32::MAX; n];
        let mut out = Mesh::default();
        let mut face_normals = Vec::new();
        let (mut non_finite, mut degenerate) = (0usize, 0usize);
        for t in triangles.chunks_exact(3) {
            let p = [
                positions[t[0] as usize],
                positions[t[1] as usize],
                positions[t[2] as usize],
            ];
            if !p.iter().all(|v| v.is_finite()) {
                non_finite += 1;
                continue;
            }
            let cross = (p[1] - p[0]).cross(p[2] - p[0]);
            let area2 = cross.length();
            if !(area2 > 0.0 && area2.is_finite()) {
                degenerate += 1;
                continue;
            }
            for &i in t {
                if remap[i as usize] == u32::MAX {
                    remap[i as usize] = out.vertices.len() as u32;
                    out.vertices.push(Vertex {
                        position: positions[i as usize].to_array(),
                        normal: [0.0; 3],
                        uv: uvs.as_ref().map_or([0.0; 2], |u| u[i as usize]),
                    });
                    face_normals.push(Vec3::ZERO);
                }
                let v = remap[i as usize];
                out.indices.push(v);
                // Area-weighted accumulation for computed normals.
                face_normals[v as usize] += cross;
            }
        }
        if non_finite > 0 {
            self.warn(format!(
                "mesh {mi} primitive {pi}: {non_finite} triangles with non-finite positions dropped"
            ));
        }
        if degenerate > 0 {
            self.warn(format!(
                "mesh {mi} primitive {pi}: {degenerate} zero-area triangles dropped"
            ));
        }
        self.report.dropped_non_finite += non_finite;
        self.report.dropped_degenerate += degenerate;
        if out.indices.is_empty() {
            self.warn(format!("mesh {mi} primitive {pi}: no triangles left; skipped"));
            return Ok(None);
        }
        let mut computed = 0usize;
        for (i, &orig) in remap.iter().enumerate() {
            if orig == u32::MAX {
                continue;
            }
            let given = normals
                .as_ref()
                .map(|ns| ns[i])
                .filter(|v| v.is_finite() && v.length_squared() > 0.0);
            let nrm = match given {
                Some(v) => v.normalize(),
                None => {
                    computed += 1;
                    face_normals[orig as usize].normalize_or(Vec3::Y)
                }
            };
            out.vertices[orig as usize].normal = nrm.to_array();
        }
        if normals.is_some() && computed > 0 {
            self.warn(format!(
                "mesh {mi} primitive {pi}: {computed} unusable normals recomputed"
            ));
        }
        self.report.primitives += 1;
        self.report.triangles += out.triangle_count();
        self.scene.meshes.push(out);
        Ok(Some(self.scene.meshes.len() - 1))
    }

    fn finish(mut self) -> Result<(Scene, LoadReport), SceneError> {
        self.report.instances = self.scene.objects.len();
        let bounds = self.scene.bounds();
        if bounds.is_some_and(|b| !(b.min.is_finite() && b.max.is_finite() && b.diagonal().is_finite())) {
            return Err(SceneError::Invalid {
                path: self.path,
                message: "the scene's extent overflows 32-bit floats (check the node scales)".into(),
            });
        }
        let Some(bounds) = bounds else {
            let reason = if self.doc.meshes().count() == 0 {
                "the file has no meshes".to_string()
            } else {
                format!(
                    "none of its {} meshes has drawable triangles in the loaded scene",
                    self.doc.meshes().count()
                )
            };
            return Err(SceneError::NoMeshes {
                path: self.path,
                reason,
            });
        };
        self.report.file_camera = self.camera.is_some();
        let camera = match self.camera {
            Some(mut c) if c.eye.is_finite() && c.target.is_finite() => {
                let reach = c.eye.distance(bounds.center()) + bounds.diagonal() * 2.0;
                if !(c.near.is_finite() && c.near > 0.0 && c.near < reach) {
                    self.report.warnings.push(format!(
                        "the file's camera has near plane {}: 0.1 % of its reach is used",
                        c.near
                    ));
                    c.near = reach * 1e-3;
                }
                // Cameras without a usable far plane get one that reaches past the bounds.
                if !(c.far.is_finite() && c.far > c.near) {
                    c.far = reach.max(c.near * 2.0);
                }
                c
            }
            Some(_) => {
                self.report
                    .warnings
                    .push("the file's camera lands at a non-finite place: framing the bounds instead".into());
                self.report.file_camera = false;
                Scene::framing_camera(bounds)
            }
            None => Scene::framing_camera(bounds),
        };
        self.scene.camera = camera;
        Ok((self.scene, self.report))
    }
}

/// A camera from a glTF camera node: the node looks down its local −Z with +Y up.
fn camera(cam: &gltf::Camera, world: Mat4) -> crate::lighting::Camera {
    let eye = world.transform_point3(Vec3::ZERO);
    let forward = world.transform_vector3(Vec3::NEG_Z).normalize_or(Vec3::NEG_Z);
    match cam.projection() {
        gltf::camera::Projection::Perspective(p) => crate::lighting::Camera {
            eye,
            target: eye + forward,
            fov_y: if p.yfov().is_finite() && p.yfov() > 0.0 && p.yfov() < 3.1 {
                p.yfov()
            } else {
                0.8
            },
            // Checked against the scene's bounds in finish().
            near: p.znear(),
            far: p.zfar().unwrap_or(f32::INFINITY),
        },
        // Orthographic cameras are shown in perspective with a 45° field of view.
        gltf::camera::Projection::Orthographic(o) => crate::lighting::Camera {
            eye,
            target: eye + forward,
            fov_y: 45f32.to_radians(),
            near: o.znear(),
            far: o.zfar(),
        },
    }
}

/// The range of a light without one: where intensity / d² falls to [`RANGE_CUTOFF`].
pub fn range_from_intensity(intensity: f32) -> f32 {
    (intensity / RANGE_CUTOFF).sqrt().max(1e-3)
}

/// Triangle-list indices of a triangle list, strip or fan.
fn triangle_list(mode: Mode, idx: &[u32]) -> Vec<u32> {
    match mode {
        Mode::TriangleStrip => (2..idx.len())
            .flat_map(|i| {
                // Every other triangle flips to keep the winding.
                if i % 2 == 0 {
                    [idx[i - 2], idx[i - 1], idx[i]]
                } else {
                    [idx[i - 1], idx[i - 2], idx[i]]
                }
            })
            .collect(),
        Mode::TriangleFan => (2..idx.len())
            .flat_map(|i| [idx[0], idx[i - 1], idx[i]])
            .collect(),
        _ => idx[..idx.len() / 3 * 3].to_vec(),
    }
}

/// Decodes `%XX` escapes in a relative URI (glTF URIs are RFC 3986).
fn percent_decode(uri: &str) -> String {
    let hex = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            if let (Some(h), Some(l)) = (hex(bytes[i + 1]), hex(bytes[i + 2])) {
                out.push(h << 4 | l);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Decodes standard or URL-safe base64 (padding optional); `None` on a bad character.
fn decode_base64(s: &str) -> Option<Vec<u8>> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => Some(c - b'A'),
        b'a'..=b'z' => Some(c - b'a' + 26),
        b'0'..=b'9' => Some(c - b'0' + 52),
        b'+' | b'-' => Some(62),
        b'/' | b'_' => Some(63),
        _ => None,
    };
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    let mut acc = 0u32;
    let mut bits = 0;
    for &c in s.as_bytes().iter().filter(|c| !c.is_ascii_whitespace()) {
        if c == b'=' {
            break;
        }
        acc = (acc << 6) | val(c)? as u32;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
        }
    }
    Some(out)
}
