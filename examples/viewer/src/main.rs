//! An interactive viewer: fly through a scene lit by point lights with dpsm shadows, move the
//! lights, switch between the paraboloid (exact or raster coverage) and the radial cube, and
//! watch the atlas and the milliseconds change.
//!
//! `cargo run --release -p dpsm-viewer -- [--scene PATH|builtin:NAME] [--lights N]
//! [--method exact|raster|cube] [--size WxH] [--atlas SIZE] [--tile SIZE] [--light-radius R]
//! [--frames N] [--screenshot PATH] [--orbit] [--move-lights] [--heat] [--hide-ui] [--probe]
//! [--update full|cached|gpu|gpu-cached] [--resize-at N WxH]`
//!
//! Controls: WASD to move, Q/E down and up, Shift 4× faster, the mouse with a button held to
//! look, the wheel for speed; click a light's marker to select it, Ctrl-drag to move it;
//! H hides the panel, F1 toggles the heat map, Escape quits. Drop a glTF file on the window
//! to load it.

use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

use dpsm::ShadowMaps;
use dpsm_bench::cli;
use dpsm_bench::gpu::{self, GpuContext, GpuTimer};
use dpsm_bench::lighting::{Shading, DEPTH_FORMAT};
use dpsm_bench::scene::Scene;
use glam::{Vec2, Vec3, Vec4Swizzles};
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, WindowEvent};
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::keyboard::{KeyCode, ModifiersState, PhysicalKey};
use winit::window::{Window, WindowId};

use dpsm_viewer::camera::FlyCamera;
use dpsm_viewer::panel::{Action, FrameCost, Panel};
use dpsm_viewer::passes::{HeatLight, OverlaySource, Passes, TileBox};
use dpsm_viewer::world::{self, Method, ViewerLight, World, COLOR_FORMAT};

const USAGE: &str = "usage: viewer [--scene PATH|builtin:NAME] [--lights N] [--method exact|raster|cube] \
[--size WxH] [--atlas SIZE] [--tile SIZE] [--light-radius R] [--frames N] [--screenshot PATH] [--orbit] \
[--move-lights] [--heat] [--hide-ui] [--probe] [--update full|cached|gpu|gpu-cached]
[--resize-at N WxH]
  --scene PATH      a .gltf or .glb file, or builtin:room|sphere|lowpoly|pillars|dense|seamwall|pole|seampenumbra
                    (default: the built-in room)
  --lights N        lights in the built-in room, 1 to 16 (default 3)
  --method M        exact (default), raster or cube (the radial cube at equal memory)
  --size WxH        window size (default 1280x800)
  --atlas SIZE      paraboloid atlas side, a power of two (default 4096)
  --tile SIZE       every light's tile side, a power of two (default 512)
  --light-radius R  light sphere radius in metres, soft shadows (default 0)
  --frames N        quit after N frames
  --screenshot PATH write the last frame (panel included) to a PNG
  --orbit           the camera circles the scene
  --move-lights     the lights circle their starting points
  --heat            start with the hemisphere heat map on
  --hide-ui         start with the panel hidden (H toggles it)
  --probe           start with a reflection probe and its mirror sphere in the scene
  --update U        the paraboloid's update: full (every light), cached (what changed, the
                    default), gpu (every light, GPU culling) or gpu-cached (what changed, GPU culling)
  --resize-at N WxH ask the window for size WxH after frame N (to script a resize)
controls: WASD move, Q/E down/up, Shift faster, mouse button held + move to look, wheel speed,
  click a light marker to select it, Ctrl + drag to move it, H panel, F1 heat map, Esc quit";

/// The command line.
struct Args {
    scene: Option<String>,
    lights: usize,
    method: Method,
    width: u32,
    height: u32,
    atlas: u32,
    tile: u32,
    light_radius: f32,
    frames: Option<u64>,
    screenshot: Option<String>,
    orbit: bool,
    move_lights: bool,
    heat: bool,
    hide_ui: bool,
    probe: bool,
    update: world::Update,
    /// `--resize-at N WxH`: ask the window for a new size after frame N.
    resize_at: Option<(u64, u32, u32)>,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        scene: None,
        lights: 3,
        method: Method::Exact,
        width: 1280,
        height: 800,
        atlas: 4096,
        tile: 512,
        light_radius: 0.0,
        frames: None,
        screenshot: None,
        orbit: false,
        move_lights: false,
        heat: false,
        hide_ui: false,
        probe: false,
        update: world::Update::Cached,
        resize_at: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        match flag.as_str() {
            "--help" | "-h" => return Err(String::new()),
            "--orbit" => a.orbit = true,
            "--move-lights" => a.move_lights = true,
            "--heat" => a.heat = true,
            "--hide-ui" => a.hide_ui = true,
            "--probe" => a.probe = true,
            _ => {
                let value = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
                let number = |v: &str| {
                    v.parse::<u64>()
                        .map_err(|_| format!("{flag}: `{v}` is not a whole number"))
                };
                match flag.as_str() {
                    "--scene" => a.scene = Some(value),
                    "--lights" => {
                        a.lights = number(&value)? as usize;
                        if !(1..=world::MAX_LIGHTS as usize).contains(&a.lights) {
                            return Err(format!(
                                "--lights: {value} must be between 1 and {}",
                                world::MAX_LIGHTS
                            ));
                        }
                    }
                    "--method" => {
                        a.method = Method::ALL
                            .into_iter()
                            .find(|m| m.flag() == value)
                            .ok_or_else(|| format!("--method: `{value}` is not exact, raster or cube"))?;
                    }
                    "--size" => (a.width, a.height) = cli::size(&flag, &value, 8192)?,
                    "--atlas" => a.atlas = number(&value)? as u32,
                    "--tile" => a.tile = number(&value)? as u32,
                    "--light-radius" => {
                        a.light_radius = cli::metres(&flag, &value, true)?;
                    }
                    "--frames" => {
                        a.frames = Some(number(&value)?).filter(|n| *n > 0);
                        if a.frames.is_none() {
                            return Err("--frames: needs at least 1".into());
                        }
                    }
                    "--screenshot" => a.screenshot = Some(value),
                    "--resize-at" => {
                        let size = it.next().ok_or("--resize-at needs a frame and a size")?;
                        let (w, h) = cli::size(&flag, &size, 8192)?;
                        a.resize_at = Some((number(&value)?, w, h));
                    }
                    "--update" => {
                        a.update = world::Update::ALL
                            .into_iter()
                            .find(|u| u.flag() == value)
                            .ok_or_else(|| {
                                format!("--update: `{value}` is not full, cached, gpu or gpu-cached")
                            })?;
                    }
                    _ => return Err(format!("unknown flag {flag}")),
                }
            }
        }
    }
    for (name, v) in [("--atlas", a.atlas), ("--tile", a.tile)] {
        if !v.is_power_of_two() || v < 32 {
            return Err(format!("{name}: {v} must be a power of two of at least 32"));
        }
    }
    if a.tile > a.atlas / 2 {
        return Err(format!(
            "--tile {} needs an atlas of at least {}",
            a.tile,
            a.tile * 2
        ));
    }
    Ok(a)
}

/// The window and everything drawn into it.
struct Gfx {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    ctx: GpuContext,
    targets: Targets,
    passes: Passes,
    timer: Option<GpuTimer>,
    egui_state: egui_winit::State,
    egui_renderer: egui_wgpu::Renderer,
}

/// The frame the scene, the heat map and the panel are drawn into (then blitted onto the
/// surface, and read back for `--screenshot`) and its depth buffer, remade on resize.
struct Targets {
    frame: wgpu::Texture,
    frame_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
}

impl Targets {
    fn new(device: &wgpu::Device, width: u32, height: u32) -> Self {
        let frame = gpu::target_texture(
            device,
            "viewer frame",
            (width, height),
            COLOR_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::TEXTURE_BINDING
                | wgpu::TextureUsages::COPY_SRC,
        );
        let depth = gpu::target_texture(
            device,
            "viewer depth",
            (width, height),
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        Self {
            frame_view: frame.create_view(&Default::default()),
            depth_view: depth.create_view(&Default::default()),
            frame,
        }
    }
}

/// The viewer: the world, the camera, the panel and, once the event loop has resumed, the
/// window.
struct App {
    args: Args,
    gfx: Option<Gfx>,
    world: Option<World>,
    camera: Option<FlyCamera>,
    orbit_start: (Vec3, Vec3),
    panel: Option<Panel>,
    show_ui: bool,
    frames: u64,
    started: Instant,
    last: Instant,
    cursor: Option<Vec2>,
    looking: bool,
    dragging_light: bool,
    modifiers: ModifiersState,
    error: Option<String>,
}

impl App {
    fn fail(&mut self, event_loop: &ActiveEventLoop, e: impl std::fmt::Display) {
        self.error = Some(e.to_string());
        event_loop.exit();
    }

    fn start(&mut self, event_loop: &ActiveEventLoop) -> Result<(), Box<dyn std::error::Error>> {
        let attrs = Window::default_attributes()
            .with_title("dpsm viewer")
            .with_inner_size(winit::dpi::PhysicalSize::new(self.args.width, self.args.height));
        let window = Arc::new(event_loop.create_window(attrs)?);
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_with_display_handle_from_env(
            Box::new(event_loop.owned_display_handle()),
        ));
        let surface = instance.create_surface(window.clone())?;
        let ctx = GpuContext::new_for_surface(instance, &surface, ShadowMaps::REQUIRED_FEATURES)?;
        println!("viewer: adapter {}", ctx.describe());
        let (device, queue) = (&ctx.device, &ctx.queue);
        let caps = surface.get_capabilities(&ctx.adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| f.is_srgb())
            .or_else(|| caps.formats.first().copied())
            .ok_or("the surface offers no format")?;
        let size = window.inner_size();
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            color_space: wgpu::SurfaceColorSpace::Auto,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps
                .alpha_modes
                .first()
                .copied()
                .unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: vec![],
        };
        surface.configure(device, &config);
        let targets = Targets::new(device, config.width, config.height);
        let gl = ctx.adapter.get_info().backend == wgpu::Backend::Gl;
        let passes = Passes::new(device, COLOR_FORMAT, format, !gl)?;

        let scene = match &self.args.scene {
            None => Scene::builtin(self.args.lights),
            Some(spec) => {
                let (scene, notes) = world::load_scene(spec)?;
                for n in notes {
                    println!("viewer: {n}");
                }
                scene
            }
        };
        let settings = dpsm::ShadowSettings {
            light_radius: self.args.light_radius,
            ..Default::default()
        };
        let mut world = World::new(
            device,
            queue,
            scene,
            self.args.method,
            self.args.atlas,
            self.args.tile,
            settings,
        )?;
        println!(
            "viewer: scene {}: {} objects, {} triangles, {} lights; method {}",
            world.scene.name,
            world.scene.objects.len(),
            world.scene.triangle_count(),
            world.lights.len(),
            world.method.name()
        );
        let extent = world.scene.bounds().map_or(10.0, |b| b.diagonal());
        let camera = FlyCamera::from_camera(&world.scene.camera, extent);
        self.orbit_start = (world.scene.camera.eye, world.scene.camera.target);

        let egui_ctx = egui::Context::default();
        let egui_state = egui_winit::State::new(
            egui_ctx,
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(device.limits().max_texture_dimension_2d as usize),
        );
        let mut egui_renderer =
            egui_wgpu::Renderer::new(device, COLOR_FORMAT, egui_wgpu::RendererOptions::default());
        let overlay_id =
            egui_renderer.register_native_texture(device, passes.overlay_view(), wgpu::FilterMode::Nearest);
        if self.args.probe {
            world.set_probe(true)?;
        }
        world.update = self.args.update;
        let mut panel = Panel::new(overlay_id);
        for n in std::mem::take(&mut world.notes) {
            panel.say(n);
        }
        panel.heat = self.args.heat;
        panel.cube_overlay = passes.has_cube_overlay();
        // Spans: the shadow update, the lighting pass, the probe update, the viewer's own
        // passes (heat map, overlay, panel, blit).
        let timer = GpuTimer::new(device, queue, 4);
        self.gfx = Some(Gfx {
            window,
            surface,
            config,
            ctx,
            targets,
            passes,
            timer,
            egui_state,
            egui_renderer,
        });
        self.world = Some(world);
        self.camera = Some(camera);
        self.panel = Some(panel);
        self.last = Instant::now();
        self.started = Instant::now();
        Ok(())
    }

    fn resize(&mut self, width: u32, height: u32) {
        let Some(g) = self.gfx.as_mut() else { return };
        // Minimised: keep the old configuration until the window has an area again.
        if width == 0 || height == 0 {
            return;
        }
        g.config.width = width;
        g.config.height = height;
        g.surface.configure(&g.ctx.device, &g.config);
        g.targets = Targets::new(&g.ctx.device, width, height);
    }

    fn apply(&mut self, actions: Vec<Action>) {
        let (Some(world), Some(panel), Some(camera)) =
            (self.world.as_mut(), self.panel.as_mut(), self.camera.as_ref())
        else {
            return;
        };
        // Loads move the camera too, so they go after the other actions.
        let mut loads = Vec::new();
        for a in actions {
            match a {
                Action::Method(m) => match world.set_method(m) {
                    Ok(()) => panel.say(format!("method: {}", m.name())),
                    Err(e) => panel.say(format!("error: {e}")),
                },
                Action::Load(spec) => loads.push(spec),
                Action::AddLight => {
                    let tile = world.default_tile();
                    let range = world.lights.first().map_or(10.0, |l| l.range);
                    let mut l = ViewerLight::new(camera.eye + camera.forward() * 1.5, range, tile);
                    l.intensity = Scene::intensity_for_range(range);
                    world.lights.push(l);
                    panel.selected = world.lights.len() - 1;
                }
                Action::RemoveLight(i) => {
                    world.remove_light(i);
                    panel.selected = panel.selected.min(world.lights.len().saturating_sub(1));
                }
                Action::Probe(on) => {
                    if let Err(e) = world.set_probe(on) {
                        panel.say(format!("error: {e}"));
                    }
                }
                Action::MoveProbe(at) => {
                    if let Err(e) = world.move_probe(at) {
                        panel.say(format!("error: {e}"));
                    }
                }
            }
        }
        for spec in loads {
            self.load(&spec);
        }
    }

    /// Moves the camera and, with `--move-lights`, the lights, for frame `self.frames`.
    fn animate(&mut self, dt: f32) {
        let (Some(world), Some(camera)) = (self.world.as_mut(), self.camera.as_mut()) else {
            return;
        };
        // Paths follow the frame count, not the clock, so that a scripted run is repeatable.
        let t = self.frames as f32;
        if self.args.orbit {
            camera.orbit(self.orbit_start.1, self.orbit_start.0, t * 0.01);
        } else {
            camera.advance(dt);
        }
        if self.args.move_lights {
            let radius = world.scene.bounds().map_or(1.0, |b| b.diagonal() * 0.06);
            for (i, l) in world.lights.iter_mut().enumerate() {
                let a = t * 0.03 + i as f32 * 2.1;
                l.position = l.home + Vec3::new(a.cos(), 0.0, a.sin()) * radius - Vec3::X * radius;
            }
        }
    }

    fn redraw(&mut self, event_loop: &ActiveEventLoop) -> Result<(), Box<dyn std::error::Error>> {
        let now = Instant::now();
        let dt = (now - self.last).as_secs_f32().min(0.1);
        self.last = now;
        self.animate(dt);

        let g = self.gfx.as_mut().expect("started");
        let world = self.world.as_mut().expect("started");
        let panel = self.panel.as_mut().expect("started");
        let camera = self.camera.as_ref().expect("started").camera();
        if let Err(e) = world.sync() {
            panel.say(format!("error: {e}"));
        }
        let (w, h) = (g.config.width, g.config.height);
        let view_proj = camera.view_proj(w as f32 / h as f32);

        // The panel and the light markers.
        let raw = g.egui_state.take_egui_input(&g.window);
        let cube_view = world.method == Method::Cube;
        let overlay_extent = if cube_view {
            3.0 * world.cube.as_ref().map_or(1, |c| c.config().face_size) as f32
        } else {
            world.atlas_size as f32
        };
        let show_ui = self.show_ui;
        let mut actions = Vec::new();
        let mut picked = None;
        let ppp = g.egui_state.egui_ctx().pixels_per_point();
        let output = g.egui_state.egui_ctx().run_ui(raw, |ui| {
            if show_ui {
                actions = panel.show(ui, world, overlay_extent);
            }
            picked = light_markers(
                ui,
                world,
                panel.selected,
                view_proj,
                Vec2::new(w as f32, h as f32) / ppp,
            );
        });
        if let Some(i) = picked {
            panel.selected = i;
        }
        g.egui_state
            .handle_platform_output(&g.window, output.platform_output);
        let primitives = g
            .egui_state
            .egui_ctx()
            .tessellate(output.shapes, output.pixels_per_point);

        // egui's texture uploads go first, so that a frame which is not presented loses none
        // (the next frame's partial updates assume them).
        for (id, deltas) in &output.textures_delta.set {
            for delta in deltas {
                g.egui_renderer
                    .update_texture(&g.ctx.device, &g.ctx.queue, *id, delta);
            }
        }
        let surface_texture = match g.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t) | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => {
                // Try again next frame; the frees and the actions still apply.
                for id in &output.textures_delta.free {
                    g.egui_renderer.free_texture(id);
                }
                self.apply(actions);
                return Ok(());
            }
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                // Reconfigure at the window's present size and draw the next frame.
                for id in &output.textures_delta.free {
                    g.egui_renderer.free_texture(id);
                }
                let size = g.window.inner_size();
                self.resize(size.width, size.height);
                self.apply(actions);
                return Ok(());
            }
            wgpu::CurrentSurfaceTexture::Validation => {
                return Err("the surface reported a validation error".into())
            }
        };

        let device = g.ctx.device.clone();
        let queue = g.ctx.queue.clone();
        let mut encoder = device.create_command_encoder(&Default::default());
        let t0 = Instant::now();
        let shadow_writes = if cube_view {
            None
        } else {
            g.timer.as_ref().and_then(|t| t.pass_writes(0))
        };
        if cube_view {
            if let Some(t) = &g.timer {
                t.write(&device, &mut encoder, 0, false);
            }
        }
        // The shadow span is timed only when its timestamps were written: a failed update
        // writes none, and the cube's span needs timestamps inside encoders.
        let shadow_timed = match world.update_shadows(&mut encoder, shadow_writes) {
            Ok(stats) => {
                panel.stats = stats;
                !cube_view || GpuTimer::encoder_timestamps(&device)
            }
            Err(e) => {
                panel.say(format!("error: shadow update: {e}"));
                // A GPU-driven update the device cannot make would fail every frame: say it
                // once and go back to the CPU-culled cached update.
                if matches!(
                    world.update,
                    world::Update::GpuDriven | world::Update::GpuDrivenCached
                ) {
                    world.update = world::Update::Cached;
                    panel.say("the update is the cached one again");
                }
                false
            }
        };
        if cube_view {
            if let Some(t) = &g.timer {
                t.write(&device, &mut encoder, 0, true);
            }
        }
        let shadow_encode = t0.elapsed();
        let (frame_view, depth_view) = (&g.targets.frame_view, &g.targets.depth_view);
        let clear = wgpu::Color {
            r: 0.02,
            g: 0.02,
            b: 0.03,
            a: 1.0,
        };
        let shading = Shading::default();
        // A pending probe update goes first in the same encoder: the probe passes keep their
        // uniforms apart from the camera pass's.
        let encoder_stamps = GpuTimer::encoder_timestamps(&device);
        if let Some(t) = &g.timer {
            t.write(&device, &mut encoder, 2, false);
        }
        let probe_timed = match world.update_probe(&mut encoder, clear, &shading) {
            Ok(updated) => updated && encoder_stamps,
            Err(e) => {
                panel.say(format!("error: {e}"));
                false
            }
        };
        if let Some(t) = &g.timer {
            t.write(&device, &mut encoder, 2, true);
        }
        world.render_lit(
            &mut encoder,
            (frame_view, depth_view),
            clear,
            &camera,
            w as f32 / h as f32,
            &shading,
            g.timer.as_ref().and_then(|t| t.pass_writes(1)),
        )?;
        if let Some(t) = &g.timer {
            t.write(&device, &mut encoder, 3, false);
        }
        let selected = world.lights.get(panel.selected);
        if panel.heat && !cube_view {
            if let Some(l) = selected {
                let frame = dpsm::LightFrame::looking(l.position, l.axis);
                let tile = l
                    .paraboloid_id()
                    .and_then(|id| world.shadows.tiles(id))
                    .map_or(l.tile, |t| t.size());
                g.passes.draw_heat(
                    &device,
                    &queue,
                    &mut encoder,
                    frame_view,
                    depth_view,
                    view_proj,
                    Vec2::new(w as f32, h as f32),
                    &HeatLight {
                        position: l.position,
                        range: l.range,
                        orientation: frame.orientation,
                        tile_size: tile as f32,
                        guard_scale: world.shadows.guard_scale(),
                    },
                );
            }
        }
        if show_ui && panel.atlas {
            let (origin, span) = panel.overlay_window(overlay_extent);
            match (cube_view, world.cube.as_ref()) {
                (true, Some(cube)) => {
                    let slot = selected.and_then(|l| l.cube_id()).map_or(0, |id| id.index());
                    g.passes.draw_overlay(
                        &device,
                        &queue,
                        &mut encoder,
                        OverlaySource::Cube(cube.texture(), slot),
                        origin,
                        span,
                    );
                }
                _ => {
                    let mut boxes = Vec::new();
                    for (i, l) in world.lights.iter().enumerate() {
                        if let Some(t) = l.paraboloid_id().and_then(|id| world.shadows.tiles(id)) {
                            for r in t.rects() {
                                boxes.push(TileBox {
                                    origin: [r.x as f32, r.y as f32],
                                    size: r.size as f32,
                                    selected: (i == panel.selected) as u32,
                                });
                            }
                        }
                    }
                    g.passes.draw_overlay(
                        &device,
                        &queue,
                        &mut encoder,
                        OverlaySource::Atlas(world.shadows.atlas_texture(), &boxes),
                        origin,
                        span,
                    );
                }
            }
        }
        // The panel over the frame.
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [w, h],
            pixels_per_point: output.pixels_per_point,
        };
        let user_buffers =
            g.egui_renderer
                .update_buffers(&device, &queue, &mut encoder, &primitives, &screen);
        {
            let mut pass = encoder
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("viewer panel"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: frame_view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Load,
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    depth_stencil_attachment: None,
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                })
                .forget_lifetime();
            g.egui_renderer.render(&mut pass, &primitives, &screen);
        }
        let surface_view = surface_texture.texture.create_view(&Default::default());
        g.passes.blit(&device, &mut encoder, frame_view, &surface_view);
        if let Some(t) = &g.timer {
            t.write(&device, &mut encoder, 3, true);
            t.resolve(&mut encoder);
        }
        queue.submit(user_buffers.into_iter().chain([encoder.finish()]));
        g.window.pre_present_notify();
        queue.present(surface_texture);
        for id in &output.textures_delta.free {
            g.egui_renderer.free_texture(id);
        }
        // Reading the timestamps waits for the GPU: the viewer measures each frame alone
        // rather than overlapping frames.
        let gpu_times = match &g.timer {
            Some(t) => Some(t.read(&device)?),
            None => {
                device.poll(wgpu::PollType::Wait {
                    submission_index: None,
                    timeout: None,
                })?;
                None
            }
        };
        let ms = |d: std::time::Duration| d.as_secs_f32() * 1e3;
        panel.push(FrameCost {
            shadow_gpu: gpu_times.as_ref().filter(|_| shadow_timed).map(|g| ms(g[0])),
            lighting_gpu: gpu_times.as_ref().map(|g| ms(g[1])),
            probe_gpu: gpu_times.as_ref().filter(|_| probe_timed).map(|g| ms(g[2])),
            viewer_gpu: gpu_times.as_ref().filter(|_| encoder_stamps).map(|g| ms(g[3])),
            shadow_encode: ms(shadow_encode),
            frame: ms(now.elapsed()),
        });
        self.frames += 1;
        if let Some((at, w, h)) = self.args.resize_at.filter(|r| r.0 == self.frames) {
            // The window answers with a Resized event (or not at all, as a window manager
            // decides); the surface follows that event, not this request.
            let _ = g.window.request_inner_size(winit::dpi::PhysicalSize::new(w, h));
            println!("viewer: asked for {w}x{h} after frame {at}");
        }
        self.apply(actions);
        if self.args.frames.is_some_and(|n| self.frames >= n) {
            self.finish()?;
            event_loop.exit();
        }
        Ok(())
    }

    /// The end of a scripted run: the screenshot, and the state a test needs to check it.
    fn finish(&mut self) -> Result<(), Box<dyn std::error::Error>> {
        let g = self.gfx.as_ref().expect("started");
        let world = self.world.as_ref().expect("started");
        let camera = self.camera.as_ref().expect("started").camera();
        let secs = self.started.elapsed().as_secs_f64();
        println!(
            "viewer: {} frames in {:.1} s ({:.1} frames/s)",
            self.frames,
            secs,
            self.frames as f64 / secs
        );
        println!(
            "viewer: final camera eye {},{},{} target {},{},{} fov {}",
            camera.eye.x,
            camera.eye.y,
            camera.eye.z,
            camera.target.x,
            camera.target.y,
            camera.target.z,
            camera.fov_y
        );
        for (i, l) in world.lights.iter().enumerate() {
            println!(
                "viewer: final light {i} at {},{},{} range {}",
                l.position.x, l.position.y, l.position.z, l.range
            );
        }
        let panel = self.panel.as_ref().expect("started");
        let ppp = g.egui_state.egui_ctx().pixels_per_point();
        let panel_left = if self.show_ui {
            ((panel.left * ppp).floor().max(0.0) as u32).min(g.config.width)
        } else {
            g.config.width
        };
        println!(
            "viewer: view is pixels x < {panel_left} of {}x{}",
            g.config.width, g.config.height
        );
        if let Some(path) = &self.args.screenshot {
            let pixels = gpu::read_texture(
                &g.ctx.device,
                &g.ctx.queue,
                &g.targets.frame,
                wgpu::TextureAspect::All,
                4,
            )?;
            image::save_buffer(
                path,
                &pixels,
                g.config.width,
                g.config.height,
                image::ColorType::Rgba8,
            )
            .map_err(|e| format!("writing {path}: {e}"))?;
            println!("viewer: wrote {path}");
        }
        Ok(())
    }

    /// Ctrl-drag: moves the selected light in the view plane through its position.
    fn drag_light(&mut self, delta: Vec2) {
        let (Some(world), Some(panel), Some(camera), Some(g)) = (
            self.world.as_mut(),
            self.panel.as_ref(),
            self.camera.as_ref(),
            self.gfx.as_ref(),
        ) else {
            return;
        };
        let Some(l) = world.lights.get_mut(panel.selected) else {
            return;
        };
        let f = camera.forward();
        let right = f.cross(Vec3::Y).normalize_or(Vec3::X);
        let up = right.cross(f);
        let depth = (l.position - camera.eye).dot(f).max(0.1);
        let per_pixel = 2.0 * depth * (camera.fov_y / 2.0).tan() / g.config.height as f32;
        l.position += (right * delta.x - up * delta.y) * per_pixel;
        l.home = l.position;
    }
}

/// Circles at the lights' screen positions (the selected one orange); returns the light whose
/// marker was clicked.
fn light_markers(
    ui: &mut egui::Ui,
    world: &World,
    selected: usize,
    view_proj: glam::Mat4,
    size: Vec2,
) -> Option<usize> {
    // What the panel leaves of the window is the view: markers are drawn and picked there only.
    let view = ui.available_rect_before_wrap();
    let painter = ui
        .ctx()
        .layer_painter(egui::LayerId::background())
        .with_clip_rect(view);
    let click = ui.ctx().input(|i| {
        (i.pointer.primary_clicked() && !i.modifiers.ctrl)
            .then(|| i.pointer.interact_pos())
            .flatten()
    });
    let mut picked = None;
    for (i, l) in world.lights.iter().enumerate() {
        let c = view_proj * l.position.extend(1.0);
        if c.w <= 0.0 {
            continue;
        }
        let ndc = c.xyz() / c.w;
        let p = egui::pos2((ndc.x * 0.5 + 0.5) * size.x, (0.5 - ndc.y * 0.5) * size.y);
        let colour = if i == selected {
            egui::Color32::from_rgb(255, 150, 40)
        } else {
            egui::Color32::from_rgb(255, 240, 180)
        };
        painter.circle_stroke(p, 7.0, egui::Stroke::new(2.0, colour));
        painter.text(
            p + egui::vec2(9.0, -9.0),
            egui::Align2::LEFT_BOTTOM,
            format!("{i}"),
            egui::FontId::proportional(13.0),
            colour,
        );
        if let Some(at) = click.filter(|at| view.contains(*at)) {
            if at.distance(p) < 12.0 {
                picked = Some(i);
            }
        }
    }
    picked
}

impl App {
    /// Loads `spec` (a dropped or typed path, or `builtin:NAME`) into the world, and puts the
    /// camera (and the orbit) where the new scene's camera is; a failure is a panel message.
    fn load(&mut self, spec: &str) {
        let (Some(world), Some(panel), Some(camera)) =
            (self.world.as_mut(), self.panel.as_mut(), self.camera.as_mut())
        else {
            return;
        };
        let tile = world.default_tile();
        match world.load(spec, tile) {
            Ok(notes) => {
                for n in notes {
                    panel.say(n);
                }
                panel.selected = 0;
                panel.say(format!(
                    "loaded {spec}: {} objects, {} triangles",
                    world.scene.objects.len(),
                    world.scene.triangle_count()
                ));
                let extent = world.scene.bounds().map_or(10.0, |b| b.diagonal());
                *camera = FlyCamera::from_camera(&world.scene.camera, extent);
                self.orbit_start = (world.scene.camera.eye, world.scene.camera.target);
            }
            Err(e) => panel.say(format!("error: {e}")),
        }
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.gfx.is_none() {
            if let Err(e) = self.start(event_loop) {
                self.fail(event_loop, e);
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(g) = self.gfx.as_mut() else { return };
        let consumed = g.egui_state.on_window_event(&g.window, &event).consumed;
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => self.resize(size.width, size.height),
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.redraw(event_loop) {
                    self.fail(event_loop, e);
                }
            }
            WindowEvent::Focused(false) => {
                if let Some(c) = self.camera.as_mut() {
                    c.release_all();
                }
                self.looking = false;
                self.dragging_light = false;
            }
            WindowEvent::ModifiersChanged(m) => self.modifiers = m.state(),
            WindowEvent::DroppedFile(path) => {
                self.load(&path.to_string_lossy());
            }
            WindowEvent::KeyboardInput { event, .. } if !consumed => {
                let PhysicalKey::Code(code) = event.physical_key else {
                    return;
                };
                let down = event.state == ElementState::Pressed;
                match code {
                    KeyCode::Escape if down => event_loop.exit(),
                    KeyCode::KeyH if down && !event.repeat => self.show_ui = !self.show_ui,
                    KeyCode::F1 if down && !event.repeat => {
                        if let Some(p) = self.panel.as_mut() {
                            p.heat = !p.heat;
                        }
                    }
                    _ => {
                        if let Some(c) = self.camera.as_mut() {
                            c.key(code, down);
                        }
                    }
                }
            }
            WindowEvent::MouseInput { state, button, .. } => {
                let down = state == ElementState::Pressed;
                if !down {
                    self.looking = false;
                    self.dragging_light = false;
                } else if !consumed && matches!(button, MouseButton::Left | MouseButton::Right) {
                    if self.modifiers.control_key() && button == MouseButton::Left {
                        self.dragging_light = true;
                    } else {
                        self.looking = true;
                    }
                }
            }
            WindowEvent::CursorMoved { position, .. } => {
                let p = Vec2::new(position.x as f32, position.y as f32);
                if let Some(last) = self.cursor.replace(p) {
                    let d = p - last;
                    if self.dragging_light {
                        self.drag_light(d);
                    } else if self.looking {
                        if let Some(c) = self.camera.as_mut() {
                            c.look(d.x, d.y);
                        }
                    }
                }
            }
            WindowEvent::MouseWheel { delta, .. } if !consumed => {
                let steps = match delta {
                    winit::event::MouseScrollDelta::LineDelta(_, y) => y,
                    winit::event::MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                if let Some(c) = self.camera.as_mut() {
                    c.wheel(steps);
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, _event_loop: &ActiveEventLoop) {
        if let Some(g) = &self.gfx {
            g.window.request_redraw();
        }
    }
}

fn run(args: Args) -> Result<String, Box<dyn std::error::Error>> {
    let event_loop = EventLoop::new().map_err(|e| {
        format!("cannot open a window ({e}); on a machine without a display, run it under xvfb-run")
    })?;
    let show_ui = !args.hide_ui;
    let mut app = App {
        args,
        gfx: None,
        world: None,
        camera: None,
        orbit_start: (Vec3::ZERO, Vec3::ZERO),
        panel: None,
        show_ui,
        frames: 0,
        started: Instant::now(),
        last: Instant::now(),
        cursor: None,
        looking: false,
        dragging_light: false,
        modifiers: ModifiersState::empty(),
        error: None,
    };
    event_loop.run_app(&mut app)?;
    match app.error {
        Some(e) => Err(e.into()),
        None => Ok(String::new()),
    }
}

fn main() -> ExitCode {
    cli::main(USAGE, parse_args, run)
}
