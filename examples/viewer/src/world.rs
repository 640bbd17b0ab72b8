//! What the viewer shows: the scene on the GPU, its lights, the shadow method and the
//! lookup settings, and the shadow systems they feed (a dpsm [`ShadowMaps`], and the radial
//! cube baseline when it is picked). The panel edits this; every frame [`World::sync`] hands
//! what changed to the shadow systems, which is all an engine does with dpsm.

use std::path::Path;

use dpsm::reflection::{ProbeSettings, ReflectionProbe};
use dpsm::EnvironmentProbe;
use dpsm::{
    Coverage, FullAtlasPolicy, LightFrame, LightId, LightKind, ShadowConfig, ShadowLight, ShadowMaps,
    ShadowSettings, ShadowStats,
};
use dpsm::{CubeConfig, CubePasses, CubeShadowMaps};
use dpsm_bench::lighting::{Camera, ForwardRenderer, MeshDraw, PointLight, Shading, ShadowSource, SpotCone};
use dpsm_bench::scene::{GpuScene, LightSource, LoadOptions, Scene};
use glam::{Mat4, Vec3};

/// Light slots in both shadow systems (and the most lights the panel adds).
pub const MAX_LIGHTS: u32 = 16;
/// The atlas colour format the frame is rendered in.
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

/// Which shadow maps light the frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Dual paraboloids, every texel the first hit of its own ray ([`Coverage::Exact`]).
    Exact,
    /// Dual paraboloids, rasterized ([`Coverage::Raster`]).
    Raster,
    /// The radial cube baseline at equal memory to the paraboloid tiles.
    Cube,
}

impl Method {
    /// Every method, in the panel's order.
    pub const ALL: [Method; 3] = [Method::Exact, Method::Raster, Method::Cube];

    /// The panel's and the log's name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Exact => "paraboloid, exact",
            Method::Raster => "paraboloid, raster",
            Method::Cube => "radial cube",
        }
    }

    /// The `--method` value.
    pub fn flag(self) -> &'static str {
        match self {
            Method::Exact => "exact",
            Method::Raster => "raster",
            Method::Cube => "cube",
        }
    }
}

/// Which [`ShadowMaps::update`] records the paraboloid atlas each frame (the panel's four
/// choices of the grid of [`dpsm::Redraw`] × [`dpsm::UpdatePath`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Update {
    /// Every light, culled on the CPU.
    Full,
    /// Only the lights that changed ([`dpsm::Redraw::Changed`]).
    Cached,
    /// Every light, culled on the GPU ([`dpsm::UpdatePath::GpuDriven`]).
    GpuDriven,
    /// The lights that changed, culled on the GPU.
    GpuDrivenCached,
}

impl Update {
    /// Every update, in the panel's order.
    pub const ALL: [Update; 4] = [
        Update::Full,
        Update::Cached,
        Update::GpuDriven,
        Update::GpuDrivenCached,
    ];

    /// The `--update` value.
    pub fn flag(self) -> &'static str {
        match self {
            Update::Full => "full",
            Update::Cached => "cached",
            Update::GpuDriven => "gpu",
            Update::GpuDrivenCached => "gpu-cached",
        }
    }

    /// The panel's name.
    pub fn name(self) -> &'static str {
        match self {
            Update::Full => "every light",
            Update::Cached => "what changed",
            Update::GpuDriven => "every light, GPU culling",
            Update::GpuDrivenCached => "what changed, GPU culling",
        }
    }

    /// The update's options.
    pub fn options(self) -> (dpsm::Redraw, dpsm::UpdatePath) {
        use dpsm::{Redraw, UpdatePath};
        match self {
            Update::Full => (Redraw::All, UpdatePath::PerMap),
            Update::Cached => (Redraw::Changed, UpdatePath::PerMap),
            Update::GpuDriven => (Redraw::All, UpdatePath::GpuDriven),
            Update::GpuDrivenCached => (Redraw::Changed, UpdatePath::GpuDriven),
        }
    }
}

/// One light as the panel edits it.
#[derive(Clone, Debug)]
pub struct ViewerLight {
    /// World position, metres.
    pub position: Vec3,
    /// Range, metres.
    pub range: f32,
    /// Linear RGB colour.
    pub color: [f32; 3],
    /// Intensity (see [`PointLight::intensity`]).
    pub intensity: f32,
    /// Requested paraboloid tile side, texels.
    pub tile: u32,
    /// World direction of the front hemisphere's pole: the seam is the plane through the
    /// light across it.
    pub axis: Vec3,
    /// Where `--move-lights` moves it from.
    pub home: Vec3,
    /// Point or spot (a spot shines along `axis`).
    pub kind: LightKind,
    paraboloid: Option<LightId>,
    cube: Option<LightId>,
}

impl ViewerLight {
    /// A light at `position` with a default tile and the default orientation (front down).
    pub fn new(position: Vec3, range: f32, tile: u32) -> Self {
        Self {
            position,
            range,
            color: [1.0, 0.95, 0.85],
            intensity: Scene::intensity_for_range(range),
            tile,
            axis: Vec3::NEG_Y,
            home: position,
            kind: LightKind::Point,
            paraboloid: None,
            cube: None,
        }
    }

    /// The light's paraboloid handle, once [`World::sync`] registered it.
    pub fn paraboloid_id(&self) -> Option<LightId> {
        self.paraboloid
    }

    /// The light's cube handle, once [`World::sync`] registered it there.
    pub fn cube_id(&self) -> Option<LightId> {
        self.cube
    }
}

/// Texels per side of each of the probe's two hemisphere maps.
pub const PROBE_SIZE: u32 = 256;

/// A dual-paraboloid reflection probe with its mirror sphere (and the library's row of gold
/// spheres of rising roughness beside it), added to the scene.
pub struct Probe {
    /// The probe.
    pub probe: EnvironmentProbe,
    /// Where it is: the mirror's centre.
    pub position: Vec3,
    /// Update it every frame rather than on demand.
    pub every_frame: bool,
    /// An update is asked for (it moved, or the panel asked).
    pub pending: bool,
    /// Updates so far.
    pub updates: u64,
    /// The scene's objects and meshes from these indices on are the probe's spheres, the
    /// first of them the mirror.
    first_object: usize,
    first_mesh: usize,
    /// The spheres' model matrices relative to the probe's position.
    offsets: Vec<Mat4>,
}

/// A scene with its lights and the shadow systems that shadow it.
pub struct World {
    /// The scene (its `lights` are rebuilt from [`Self::lights`] every frame).
    pub scene: Scene,
    /// Its buffers and textures.
    pub gpu_scene: GpuScene,
    /// The lights, as the panel edits them.
    pub lights: Vec<ViewerLight>,
    /// The method that lights the frame.
    pub method: Method,
    /// Lookup settings of every light.
    pub settings: ShadowSettings,
    /// How the paraboloid atlas is updated.
    pub update: Update,
    /// The paraboloid atlas (rebuilt when the coverage mode changes).
    pub shadows: ShadowMaps,
    /// The cube baseline, made when first picked.
    pub cube: Option<CubeShadowMaps>,
    /// The forward renderer sampling [`Self::shadows`].
    pub renderer: ForwardRenderer,
    /// The forward renderer sampling [`Self::cube`].
    pub cube_renderer: Option<ForwardRenderer>,
    /// Side of the paraboloid atlas, texels.
    pub atlas_size: u32,
    /// What construction had to say (a fallback), for the panel.
    pub notes: Vec<String>,
    /// The reflection probe, when the panel placed one.
    pub probe: Option<Probe>,
    device: wgpu::Device,
    queue: wgpu::Queue,
}

/// The renderer and the shadow maps that light a frame of `method`: the cube's when the
/// method is the cube (and it exists), else the paraboloid's.
fn lighting<'a>(
    method: Method,
    renderer: &'a mut ForwardRenderer,
    shadows: &'a ShadowMaps,
    cube: Option<(&'a mut ForwardRenderer, &'a CubeShadowMaps)>,
) -> (&'a mut ForwardRenderer, ShadowSource<'a>) {
    match (method, cube) {
        (Method::Cube, Some((r, c))) => (r, c.into()),
        _ => (renderer, shadows.into()),
    }
}

/// A scene named as `--scene` takes it: `builtin:NAME` or a glTF path.
///
/// # Errors
/// An unknown built-in name, or what the glTF loader reports.
pub fn load_scene(spec: &str) -> Result<(Scene, Vec<String>), String> {
    if let Some(name) = spec.strip_prefix("builtin:") {
        return Scene::builtin_named(name, 3)
            .map(|s| (s, Vec::new()))
            .ok_or_else(|| {
                format!(
                    "unknown built-in scene `{name}` (known: {})",
                    [
                        &Scene::BUILTIN_NAMES[..],
                        &Scene::SPOT_NAMES[..],
                        &Scene::MASK_NAMES[..]
                    ]
                    .concat()
                    .join(", ")
                )
            });
    }
    let (mut scene, report) = dpsm_bench::scene::load(Path::new(spec), &LoadOptions::default())
        .map_err(|e| format!("{spec}: {e}"))?;
    let bounds = scene
        .bounds()
        .ok_or_else(|| format!("{spec}: the scene is empty"))?;
    let mut notes: Vec<String> = report.warnings.iter().map(|w| format!("{spec}: {w}")).collect();
    if scene.choose_lights(&[], 3) == LightSource::Automatic {
        notes.push(format!(
            "{spec}: no lights in the file; {} placed automatically",
            scene.lights.len()
        ));
    }
    // A receiver under a loaded asset, so its shadows have somewhere to fall.
    scene.add_ground(bounds);
    Ok((scene, notes))
}

fn shadow_config(atlas_size: u32, coverage: Coverage) -> ShadowConfig {
    ShadowConfig {
        atlas_size,
        max_lights: MAX_LIGHTS,
        full_policy: FullAtlasPolicy::Downgrade { min_tile: 32 },
        coverage,
        ..Default::default()
    }
}

impl World {
    /// The viewer's world for `scene`, lit by `method`, with `tile`-texel tiles in an atlas of
    /// `atlas_size`.
    ///
    /// # Errors
    /// What the shadow systems, the renderer or the upload report.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        scene: Scene,
        method: Method,
        atlas_size: u32,
        tile: u32,
        settings: ShadowSettings,
    ) -> Result<Self, Box<dyn std::error::Error>> {
        // Exact coverage where asked and the adapter has it; where it has not, the raster mode,
        // said out loud (the method then reads "raster").
        let mut notes = Vec::new();
        let raster = || ShadowMaps::new(device, queue, shadow_config(atlas_size, Coverage::Raster));
        let shadows = if method == Method::Exact {
            match ShadowMaps::new(device, queue, shadow_config(atlas_size, Coverage::Exact)) {
                Ok(s) => s,
                Err(e) => {
                    notes.push(format!(
                        "exact coverage is unavailable here ({e}): the raster mode instead"
                    ));
                    raster()?
                }
            }
        } else {
            raster()?
        };
        let method = match (method, shadows.coverage()) {
            (Method::Exact, Coverage::Raster) => Method::Raster,
            (m, _) => m,
        };
        let renderer = ForwardRenderer::new(device, queue, COLOR_FORMAT, &shadows, MAX_LIGHTS)?;
        let gpu_scene = GpuScene::upload(device, Some(&renderer), &scene)?;
        let mut world = Self {
            lights: Vec::new(),
            scene,
            gpu_scene,
            method: Method::Exact,
            settings,
            update: Update::Cached,
            shadows,
            cube: None,
            renderer,
            cube_renderer: None,
            atlas_size,
            notes: Vec::new(),
            probe: None,
            device: device.clone(),
            queue: queue.clone(),
        };
        world.lights = world.scene_lights(tile);
        world.set_method(method)?;
        world.notes = notes;
        Ok(world)
    }

    fn scene_lights(&self, tile: u32) -> Vec<ViewerLight> {
        self.scene
            .lights
            .iter()
            .take(MAX_LIGHTS as usize)
            .map(|l| {
                let mut v = ViewerLight::new(l.position, l.range, tile);
                v.color = l.color.to_array();
                v.intensity = l.intensity;
                if let Some(cone) = l.cone {
                    v.axis = cone.direction;
                    v.kind = LightKind::Spot {
                        outer_angle: cone.outer_angle,
                    };
                }
                v
            })
            .collect()
    }

    /// Replaces the scene (a dropped or typed glTF path, or a built-in name), keeping the
    /// method and the settings; its lights replace the current ones.
    ///
    /// # Errors
    /// What [`load_scene`] or the upload report; the world is unchanged then.
    pub fn load(&mut self, spec: &str, tile: u32) -> Result<Vec<String>, String> {
        let (scene, notes) = load_scene(spec)?;
        let gpu_scene =
            GpuScene::upload(&self.device, Some(&self.renderer), &scene).map_err(|e| e.to_string())?;
        // The old scene goes with its probe (its spheres were the old scene's objects).
        self.probe = None;
        for l in std::mem::take(&mut self.lights) {
            self.forget(&l);
        }
        self.scene = scene;
        self.gpu_scene = gpu_scene;
        self.lights = self.scene_lights(tile);
        Ok(notes)
    }

    fn forget(&mut self, light: &ViewerLight) {
        if let Some(id) = light.paraboloid {
            // Removing a light the atlas holds cannot fail; a stale one is already gone.
            let _ = self.shadows.remove_light(id);
        }
        if let (Some(id), Some(cube)) = (light.cube, self.cube.as_mut()) {
            let _ = cube.remove_light(id);
        }
    }

    /// Removes light `index`.
    pub fn remove_light(&mut self, index: usize) {
        if index < self.lights.len() {
            let l = self.lights.remove(index);
            self.forget(&l);
        }
    }

    /// Switches the method: the paraboloid atlas is rebuilt when the coverage mode changes
    /// (every light is registered again), the cube is made when first needed.
    ///
    /// # Errors
    /// What [`ShadowMaps::new`] or [`CubeShadowMaps::new`] report (no exact coverage on this
    /// adapter, say); the method is unchanged then.
    pub fn set_method(&mut self, method: Method) -> Result<(), String> {
        match method {
            Method::Exact | Method::Raster => {
                let want = if method == Method::Exact {
                    Coverage::Exact
                } else {
                    Coverage::Raster
                };
                if self.shadows.coverage() != want {
                    let shadows =
                        ShadowMaps::new(&self.device, &self.queue, shadow_config(self.atlas_size, want))
                            .map_err(|e| format!("{}: {e}", method.name()))?;
                    self.shadows = shadows;
                    for l in &mut self.lights {
                        l.paraboloid = None;
                    }
                }
            }
            Method::Cube => {
                if self.cube.is_none() {
                    // Equal memory to the default tile: 6 N² = 2 M².
                    let face_size = ((self.default_tile() as f32) / 3f32.sqrt()).round() as u32;
                    let cube = CubeShadowMaps::new(
                        &self.device,
                        &self.queue,
                        CubeConfig::new(face_size, MAX_LIGHTS),
                    )
                    .map_err(|e| format!("radial cube: {e}"))?;
                    let renderer =
                        ForwardRenderer::new(&self.device, &self.queue, COLOR_FORMAT, &cube, MAX_LIGHTS)
                            .map_err(|e| format!("radial cube: {e}"))?;
                    self.cube = Some(cube);
                    self.cube_renderer = Some(renderer);
                }
            }
        }
        self.method = method;
        Ok(())
    }

    /// The tile that lights get by default: the first light's, else 512.
    pub fn default_tile(&self) -> u32 {
        self.lights.first().map_or(512, |l| l.tile)
    }

    fn shadow_light(&self, l: &ViewerLight) -> ShadowLight {
        ShadowLight {
            frame: LightFrame::looking(l.position, l.axis),
            range: l.range,
            tile_size: l.tile,
            settings: self.settings,
            kind: l.kind,
        }
    }

    /// Hands every light's edits to the shadow system of the current method (a light that did
    /// not change costs nothing there), and the lights to the scene for shading.
    ///
    /// # Errors
    /// What the shadow system reports for a light (a bad range, say).
    pub fn sync(&mut self) -> Result<(), String> {
        let wanted: Vec<ShadowLight> = self.lights.iter().map(|l| self.shadow_light(l)).collect();
        for (l, want) in self.lights.iter_mut().zip(&wanted) {
            match self.method {
                Method::Exact | Method::Raster => match l.paraboloid {
                    Some(id) if self.shadows.light(id) == Some(want) => {}
                    Some(id) => self.shadows.update_light(id, *want).map_err(|e| e.to_string())?,
                    None => l.paraboloid = Some(self.shadows.add_light(*want).map_err(|e| e.to_string())?),
                },
                Method::Cube => {
                    let cube = self.cube.as_mut().expect("set_method made the cube");
                    match l.cube {
                        Some(id) if cube.light(id) == Some(want) => {}
                        Some(id) => cube.update_light(id, *want).map_err(|e| e.to_string())?,
                        None => l.cube = Some(cube.add_light(*want).map_err(|e| e.to_string())?),
                    }
                }
            }
        }
        let cube = self.method == Method::Cube;
        self.scene.lights = self
            .lights
            .iter()
            .map(|l| PointLight {
                position: l.position,
                color: Vec3::from(l.color),
                intensity: l.intensity,
                range: l.range,
                shadow: if cube { l.cube } else { l.paraboloid },
                cone: match l.kind {
                    LightKind::Point => None,
                    LightKind::Spot { outer_angle } => Some(SpotCone {
                        direction: l.axis,
                        inner_angle: 0.8 * outer_angle,
                        outer_angle,
                    }),
                },
            })
            .collect();
        Ok(())
    }

    /// Records the shadow update of the current method; `timestamps` time the paraboloid's
    /// passes.
    ///
    /// # Errors
    /// What the shadow system reports.
    pub fn update_shadows(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        timestamps: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<ShadowStats, String> {
        // Every method draws the alpha masks (the exact setup tests them, the raster passes
        // discard).
        let casters = self.gpu_scene.casters(&self.scene);
        let stats = match self.method {
            Method::Cube => self.cube.as_mut().expect("set_method made the cube").update(
                encoder,
                &casters,
                dpsm::CubeUpdateOptions {
                    passes: CubePasses::SixPasses,
                    timestamp_writes: timestamps,
                    counters: None,
                },
            ),
            _ => {
                let (redraw, path) = self.update.options();
                let options = dpsm::UpdateOptions {
                    redraw,
                    path,
                    timestamp_writes: timestamps,
                    counters: None,
                };
                self.shadows.update(encoder, &casters, options)
            }
        };
        stats.map_err(|e| e.to_string())
    }

    /// Places a reflection probe with its mirror sphere (`true`) or takes it away. The spheres
    /// are shadow casters, so every light's shadows are redrawn.
    ///
    /// # Errors
    /// What the probe or the upload report; nothing changes then.
    pub fn set_probe(&mut self, on: bool) -> Result<(), String> {
        if on == self.probe.is_some() {
            return Ok(());
        }
        let (objects, meshes) = (self.scene.objects.len(), self.scene.meshes.len());
        let mut probe = None;
        if on {
            let bounds = self.scene.bounds().ok_or("the scene is empty")?;
            let size = bounds.max - bounds.min;
            let radius = (0.06 * bounds.diagonal()).clamp(0.2, 1.0);
            // In front of the scene camera's target, a little to the left (scenes tend to put
            // their own objects in the middle), resting on the lowest surface.
            let (eye, target) = (self.scene.camera.eye, self.scene.camera.target);
            let toward = Vec3::new(eye.x - target.x, 0.0, eye.z - target.z);
            let left = toward.cross(Vec3::Y).normalize_or(Vec3::NEG_X);
            let near = target + toward * 0.3 + left * 0.2 * size.x.max(size.z);
            // Inside the bounds where they are wide enough for the sphere.
            let (lo, hi) = (bounds.min + radius, bounds.max - radius);
            let position = Vec3::new(near.x, bounds.min.y + radius * 1.05, near.z).clamp(lo, hi.max(lo));
            self.scene
                .add_reflection_spheres(position, radius, Vec3::new(0.0, -0.5 * radius, 2.4 * radius));
            let settings = ProbeSettings {
                size: PROBE_SIZE,
                range: 4.0 * bounds.diagonal(),
                ..Default::default()
            };
            let made = EnvironmentProbe::new(&self.device, &self.queue, LightFrame::new(position), settings)
                .map_err(|e| e.to_string());
            let made = match made {
                Ok(p) => p,
                Err(e) => {
                    self.scene.objects.truncate(objects);
                    self.scene.meshes.truncate(meshes);
                    return Err(format!("reflection probe: {e}"));
                }
            };
            let offsets = self.scene.objects[objects..]
                .iter()
                .map(|o| Mat4::from_translation(-position) * o.model)
                .collect();
            probe = Some(Probe {
                probe: made,
                position,
                every_frame: false,
                pending: true,
                updates: 0,
                first_object: objects,
                first_mesh: meshes,
                offsets,
            });
        } else if let Some(p) = &self.probe {
            self.scene.objects.truncate(p.first_object);
            self.scene.meshes.truncate(p.first_mesh);
        }
        let uploaded = GpuScene::upload(&self.device, Some(&self.renderer), &self.scene);
        let result = match uploaded {
            Ok(g) => {
                self.gpu_scene = g;
                Ok(())
            }
            Err(e) if on => {
                self.scene.objects.truncate(objects);
                self.scene.meshes.truncate(meshes);
                return Err(e.to_string());
            }
            // Taking the spheres away: the old buffers still hold every mesh that the objects
            // left use, so the probe goes all the same.
            Err(e) => Err(e.to_string()),
        };
        self.probe = probe;
        self.shadows.invalidate_all();
        result
    }

    /// Moves the probe and its spheres to `position`; it then wants an update, and every
    /// light's shadows are redrawn (the spheres cast them).
    ///
    /// # Errors
    /// A non-finite position.
    pub fn move_probe(&mut self, position: Vec3) -> Result<(), String> {
        let Some(p) = self.probe.as_mut() else {
            return Ok(());
        };
        if position == p.position {
            return Ok(());
        }
        p.probe
            .set_frame(&self.queue, LightFrame::new(position))
            .map_err(|e| e.to_string())?;
        p.position = position;
        p.pending = true;
        for (o, offset) in self.scene.objects[p.first_object..].iter_mut().zip(&p.offsets) {
            o.model = Mat4::from_translation(position) * *offset;
        }
        self.shadows.invalidate_all();
        Ok(())
    }

    /// Records the probe's update (its two hemispheres drawn, lit and shadowed by the current
    /// method, then prefiltered) when one is pending or it updates every frame. Returns
    /// whether it recorded one.
    ///
    /// # Errors
    /// What the renderer reports.
    pub fn update_probe(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        clear: wgpu::Color,
        shading: &Shading,
    ) -> Result<bool, String> {
        let Some(p) = self.probe.as_mut() else {
            return Ok(false);
        };
        if !(p.pending || p.every_frame) {
            return Ok(false);
        }
        // The probe sits inside its mirror: the probe's own passes leave the mirror out.
        let mirror = p.first_object;
        let draws: Vec<MeshDraw> = self
            .gpu_scene
            .draws(&self.scene)
            .into_iter()
            .enumerate()
            .filter(|(i, _)| *i != mirror)
            .map(|(_, d)| d)
            .collect();
        let (renderer, shadows) = lighting(
            self.method,
            &mut self.renderer,
            &self.shadows,
            self.cube_renderer.as_mut().zip(self.cube.as_ref()),
        );
        renderer
            .render_probe(
                encoder,
                &mut p.probe,
                clear,
                shading,
                &self.scene.lights,
                &draws,
                shadows,
            )
            .map_err(|e| format!("probe update: {e}"))?;
        p.pending = false;
        p.updates += 1;
        Ok(true)
    }

    /// Records the lit frame: the scene seen by `camera` into `color` and `depth` (cleared to
    /// `clear`), shadowed by the current method and reflecting the probe when there is one.
    ///
    /// # Errors
    /// What the renderer reports.
    #[expect(
        clippy::too_many_arguments,
        reason = "the frame's targets, view, shading and timestamps are each the caller's"
    )]
    pub fn render_lit(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        (color, depth): (&wgpu::TextureView, &wgpu::TextureView),
        clear: wgpu::Color,
        camera: &Camera,
        aspect: f32,
        shading: &Shading,
        timestamps: Option<wgpu::RenderPassTimestampWrites<'_>>,
    ) -> Result<(), String> {
        let draws = self.gpu_scene.draws(&self.scene);
        let environment = self.probe.as_ref().map(|p| &p.probe as &dyn ReflectionProbe);
        let (renderer, shadows) = lighting(
            self.method,
            &mut self.renderer,
            &self.shadows,
            self.cube_renderer.as_mut().zip(self.cube.as_ref()),
        );
        renderer
            .render(
                encoder,
                color,
                depth,
                clear,
                camera,
                aspect,
                shading,
                &self.scene.lights,
                &draws,
                shadows,
                environment,
                timestamps,
            )
            .map_err(|e| e.to_string())
    }

    /// The fraction of the paraboloid atlas that lights' tiles hold.
    pub fn occupancy(&self) -> f64 {
        let used: u64 = self
            .lights
            .iter()
            .filter_map(|l| self.shadows.tiles(l.paraboloid?))
            .map(|t| 2 * t.size() as u64 * t.size() as u64)
            .sum();
        used as f64 / (self.atlas_size as f64 * self.atlas_size as f64)
    }
}
