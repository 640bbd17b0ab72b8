//! The viewer's side panel (egui): lights, method and lookup settings, the atlas overlay,
//! timings and the scene. It edits the [`World`] in place and returns what needs more than an
//! edit (a method switch, a scene load, adding or removing a light) as [`Action`]s.

use std::collections::VecDeque;

use dpsm::ShadowStats;
use glam::{Vec2, Vec3};

use crate::passes::OVERLAY_SIZE;
use crate::world::{Method, Update, ViewerLight, World, MAX_LIGHTS, PROBE_SIZE};

/// Frames kept for the rolling plot.
pub const HISTORY: usize = 240;

/// One frame's cost.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameCost {
    /// GPU time of the shadow update, ms, where the device has timestamps.
    pub shadow_gpu: Option<f32>,
    /// GPU time of the lighting pass, ms.
    pub lighting_gpu: Option<f32>,
    /// GPU time of the probe update, ms, in frames that updated it.
    pub probe_gpu: Option<f32>,
    /// GPU time of the viewer's own passes (heat map, overlay, panel, blit), ms.
    pub viewer_gpu: Option<f32>,
    /// CPU time to record the shadow update, ms.
    pub shadow_encode: f32,
    /// Wall time of the whole frame, ms.
    pub frame: f32,
}

/// One of a frame's measurements, for the plot.
type Measure = fn(&FrameCost) -> Option<f32>;

/// What the panel asks for beyond edits.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Switch the shadow method.
    Method(Method),
    /// Load a glTF file or `builtin:NAME`.
    Load(String),
    /// Add a light near the camera.
    AddLight,
    /// Remove light `i`.
    RemoveLight(usize),
    /// Place (`true`) or take away the reflection probe and its mirror sphere.
    Probe(bool),
    /// Move the probe.
    MoveProbe(Vec3),
}

/// The panel's own state.
pub struct Panel {
    /// The light the panel edits, the overlay highlights and the heat map shows.
    pub selected: usize,
    /// Tint the frame by the selected light's hemispheres and seam band.
    pub heat: bool,
    /// Show the atlas overlay.
    pub atlas: bool,
    /// Overlay zoom (1 shows the whole atlas).
    pub zoom: f32,
    /// Overlay centre, atlas texels (or cube-grid texels).
    pub center: Vec2,
    /// The path field.
    pub path: String,
    /// Messages: load results, errors.
    pub messages: VecDeque<String>,
    /// Recent frames, newest last.
    pub history: VecDeque<FrameCost>,
    /// The last shadow update's counts.
    pub stats: ShadowStats,
    /// The overlay's texture in egui.
    pub overlay: egui::TextureId,
    /// Whether the overlay can show cube faces (not on GL).
    pub cube_overlay: bool,
    /// The panel's left edge in the last frame that showed it, points.
    pub left: f32,
}

impl Panel {
    /// A panel showing the overlay texture `overlay`.
    pub fn new(overlay: egui::TextureId) -> Self {
        Self {
            selected: 0,
            heat: false,
            atlas: true,
            zoom: 1.0,
            center: Vec2::ZERO,
            path: String::new(),
            messages: VecDeque::new(),
            history: VecDeque::new(),
            stats: ShadowStats::default(),
            overlay,
            left: f32::INFINITY,
            cube_overlay: true,
        }
    }

    /// Adds a message (the newest eight are kept) and prints it to the log.
    pub fn say(&mut self, message: impl Into<String>) {
        let m = message.into();
        println!("viewer: {m}");
        self.messages.push_back(m);
        while self.messages.len() > 8 {
            self.messages.pop_front();
        }
    }

    /// Records a frame's cost.
    pub fn push(&mut self, cost: FrameCost) {
        self.history.push_back(cost);
        while self.history.len() > HISTORY {
            self.history.pop_front();
        }
    }

    /// The overlay window for an image of side `extent` texels: its top-left and span.
    pub fn overlay_window(&mut self, extent: f32) -> (Vec2, f32) {
        let span = extent / self.zoom.max(1.0);
        let half = Vec2::splat(span / 2.0);
        if self.zoom <= 1.0 {
            self.center = Vec2::splat(extent / 2.0);
        }
        self.center = self.center.clamp(half, Vec2::splat(extent) - half);
        (self.center - half, span)
    }

    /// Draws the panel into `ui` and returns the actions it asks for.
    pub fn show(&mut self, ui: &mut egui::Ui, world: &mut World, overlay_extent: f32) -> Vec<Action> {
        let mut actions = Vec::new();
        let shown = egui::Panel::right("dpsm viewer panel")
            .default_size(330.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    self.method_section(ui, world, &mut actions);
                    ui.separator();
                    self.cost_section(ui, world);
                    ui.separator();
                    self.light_section(ui, world, &mut actions);
                    ui.separator();
                    self.atlas_section(ui, world, overlay_extent);
                    ui.separator();
                    self.probe_section(ui, world, &mut actions);
                    ui.separator();
                    self.scene_section(ui, world, &mut actions);
                });
            });
        self.left = shown.response.rect.left();
        actions
    }

    fn method_section(&mut self, ui: &mut egui::Ui, world: &mut World, actions: &mut Vec<Action>) {
        ui.heading("Shadows");
        let mut method = world.method;
        egui::ComboBox::from_label("method")
            .selected_text(method.name())
            .show_ui(ui, |ui| {
                for m in Method::ALL {
                    ui.selectable_value(&mut method, m, m.name());
                }
            });
        if method != world.method {
            actions.push(Action::Method(method));
        }
        if world.method != Method::Cube {
            egui::ComboBox::from_label("update")
                .selected_text(world.update.name())
                .show_ui(ui, |ui| {
                    for u in Update::ALL {
                        ui.selectable_value(&mut world.update, u, u.name());
                    }
                });
        }
        let s = &mut world.settings;
        ui.add(egui::Slider::new(&mut s.pcf_taps, 1..=64).text("PCF taps"));
        ui.add(egui::Slider::new(&mut s.pcf_radius, 0.0..=6.0).text("PCF radius (texels)"));
        let mut biased = matches!(s.test, dpsm::ShadowTest::Biased { .. });
        ui.checkbox(&mut biased, "biased test (0.1's) instead of the texel ray");
        match (&mut s.test, biased) {
            (
                dpsm::ShadowTest::Biased {
                    depth_bias,
                    normal_bias,
                },
                true,
            ) => {
                ui.add(egui::Slider::new(depth_bias, 0.0..=4.0).text("depth bias (footprints)"));
                ui.add(egui::Slider::new(normal_bias, 0.0..=4.0).text("normal offset (footprints)"));
            }
            (test, true) => *test = dpsm::ShadowTest::BIASED,
            (test, false) => *test = dpsm::ShadowTest::TexelRay,
        }
        ui.add(egui::Slider::new(&mut s.light_radius, 0.0..=0.5).text("light radius (m, soft)"));
        ui.checkbox(&mut self.heat, "heat map: hemisphere and seam band (paraboloid)")
            .on_hover_text(
                "the selected light's front hemisphere warm, back cool, the 4-texel seam band yellow",
            );
    }

    fn light_section(&mut self, ui: &mut egui::Ui, world: &mut World, actions: &mut Vec<Action>) {
        ui.heading("Lights");
        ui.horizontal(|ui| {
            if ui
                .add_enabled(world.lights.len() < MAX_LIGHTS as usize, egui::Button::new("add"))
                .clicked()
            {
                actions.push(Action::AddLight);
            }
            if ui
                .add_enabled(!world.lights.is_empty(), egui::Button::new("remove"))
                .clicked()
            {
                actions.push(Action::RemoveLight(self.selected));
            }
        });
        if world.lights.is_empty() {
            ui.label("no lights");
            return;
        }
        self.selected = self.selected.min(world.lights.len() - 1);
        ui.horizontal_wrapped(|ui| {
            for i in 0..world.lights.len() {
                ui.selectable_value(&mut self.selected, i, format!("{i}"));
            }
        });
        let extent = world.scene.bounds().map_or(10.0, |b| b.diagonal());
        let tiles = world
            .lights
            .get(self.selected)
            .and_then(|l| world.shadows.tiles(l.paraboloid_id()?))
            .map(|t| t.size());
        let l: &mut ViewerLight = &mut world.lights[self.selected];
        let speed = extent / 400.0;
        ui.horizontal(|ui| {
            ui.label("position");
            ui.add(egui::DragValue::new(&mut l.position.x).speed(speed).prefix("x "));
            ui.add(egui::DragValue::new(&mut l.position.y).speed(speed).prefix("y "));
            ui.add(egui::DragValue::new(&mut l.position.z).speed(speed).prefix("z "));
        });
        ui.add(egui::Slider::new(&mut l.range, 0.1..=extent.max(1.0) * 2.0).text("range (m)"));
        ui.horizontal(|ui| {
            ui.label("colour");
            ui.color_edit_button_rgb(&mut l.color);
            ui.add(
                egui::DragValue::new(&mut l.intensity)
                    .speed(0.1)
                    .range(0.0..=1e6)
                    .prefix("intensity "),
            );
        });
        egui::ComboBox::from_label("tile (texels)")
            .selected_text(format!("{}", l.tile))
            .show_ui(ui, |ui| {
                for t in [32u32, 64, 128, 256, 512, 1024, 2048] {
                    ui.selectable_value(&mut l.tile, t, format!("{t}"));
                }
            });
        if let Some(got) = tiles.filter(|g| *g != l.tile) {
            ui.colored_label(egui::Color32::YELLOW, format!("the atlas gave {got}² tiles"));
        }
        ui.horizontal(|ui| {
            let mut spot = matches!(l.kind, dpsm::LightKind::Spot { .. });
            if ui
                .checkbox(&mut spot, "spot (one tile, along the axis)")
                .changed()
            {
                l.kind = if spot {
                    dpsm::LightKind::Spot {
                        outer_angle: 90f32.to_radians(),
                    }
                } else {
                    dpsm::LightKind::Point
                };
            }
            if let dpsm::LightKind::Spot { outer_angle } = &mut l.kind {
                let mut degrees = outer_angle.to_degrees();
                ui.add(egui::Slider::new(&mut degrees, 5.0..=180.0).text("cone (°)"));
                *outer_angle = degrees.to_radians().min(std::f32::consts::PI);
            }
        });
        ui.horizontal(|ui| {
            ui.label("front axis");
            for (name, axis) in [
                ("down", Vec3::NEG_Y),
                ("+X", Vec3::X),
                ("+Z", Vec3::Z),
                ("up", Vec3::Y),
            ] {
                if ui.selectable_label(l.axis == axis, name).clicked() {
                    l.axis = axis;
                }
            }
        });
        ui.horizontal(|ui| {
            ui.label("axis");
            ui.add(egui::DragValue::new(&mut l.axis.x).speed(0.01).range(-1.0..=1.0));
            ui.add(egui::DragValue::new(&mut l.axis.y).speed(0.01).range(-1.0..=1.0));
            ui.add(egui::DragValue::new(&mut l.axis.z).speed(0.01).range(-1.0..=1.0));
        });
        if l.axis.length_squared() < 1e-6 {
            l.axis = Vec3::NEG_Y;
        }
        ui.small("drag in the view with Ctrl held to move this light");
    }

    fn atlas_section(&mut self, ui: &mut egui::Ui, world: &World, extent: f32) {
        ui.heading(if world.method == Method::Cube {
            "Cube faces (selected light)"
        } else {
            "Atlas"
        });
        ui.horizontal(|ui| {
            ui.checkbox(&mut self.atlas, "show");
            ui.add(
                egui::Slider::new(&mut self.zoom, 1.0..=16.0)
                    .logarithmic(true)
                    .text("zoom"),
            );
        });
        if !self.atlas {
            return;
        }
        if world.method == Method::Cube && !self.cube_overlay {
            ui.label("(wgpu's GL backend cannot view a cube array as layers: no cube overlay)");
            return;
        }
        let side = ui.available_width().min(OVERLAY_SIZE as f32 * 0.6);
        let response = ui.add(
            egui::Image::new(egui::load::SizedTexture::new(
                self.overlay,
                egui::vec2(side, side),
            ))
            .sense(egui::Sense::drag()),
        );
        if response.dragged() && self.zoom > 1.0 {
            let d = response.drag_delta();
            let per_point = extent / self.zoom / side;
            self.center -= Vec2::new(d.x, d.y) * per_point;
        }
        ui.small(format!(
            "{}: {:.0}% of the atlas in tiles; drag to pan",
            if world.method == Method::Cube {
                "cube"
            } else {
                "paraboloid"
            },
            world.occupancy() * 100.0
        ));
    }

    fn cost_section(&mut self, ui: &mut egui::Ui, world: &World) {
        ui.heading("Cost");
        let last = self.history.back().copied().unwrap_or_default();
        let ms = |v: Option<f32>| v.map_or("—".to_owned(), |v| format!("{v:.2} ms"));
        egui::Grid::new("cost").num_columns(2).show(ui, |ui| {
            ui.label("shadow update, GPU");
            ui.label(ms(last.shadow_gpu));
            ui.end_row();
            ui.label("lighting pass, GPU");
            ui.label(ms(last.lighting_gpu));
            ui.end_row();
            ui.label("probe update, GPU");
            // The last frame that updated the probe.
            ui.label(ms(self.history.iter().rev().find_map(|c| c.probe_gpu)));
            ui.end_row();
            ui.label("heat, overlay, panel, blit, GPU");
            ui.label(ms(last.viewer_gpu));
            ui.end_row();
            ui.label("shadow encode, CPU");
            ui.label(ms(Some(last.shadow_encode)));
            ui.end_row();
            ui.label("frame, wall");
            ui.label(ms(Some(last.frame)));
            ui.end_row();
            ui.label("maps drawn, lights kept");
            ui.label(format!(
                "{} maps, {} lights kept",
                self.stats.hemispheres, self.stats.skipped
            ));
            ui.end_row();
            ui.label("draws / dispatches");
            ui.label(format!("{} / {}", self.stats.draws, self.stats.dispatches));
            ui.end_row();
            ui.label("triangles submitted");
            ui.label(format!("{}", self.stats.triangles));
            ui.end_row();
            ui.label("scene triangles");
            ui.label(format!("{}", world.scene.triangle_count()));
            ui.end_row();
        });
        // A rolling plot of the last frames: shadow GPU (orange), lighting GPU (blue), frame
        // wall time (grey).
        let (rect, _) = ui.allocate_exact_size(egui::vec2(ui.available_width(), 70.0), egui::Sense::hover());
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 2.0, egui::Color32::from_gray(20));
        // The scale: twice the median frame, so that the first frames (pipelines compiling)
        // do not flatten the rest; taller values are clipped at the top.
        let mut frames: Vec<f32> = self.history.iter().map(|c| c.frame).collect();
        frames.sort_by(f32::total_cmp);
        let top = frames.get(frames.len() / 2).map_or(1.0, |m| (2.0 * m).max(1.0));
        let series: [(Measure, egui::Color32); 3] = [
            (|c| Some(c.frame), egui::Color32::GRAY),
            (|c| c.lighting_gpu, egui::Color32::LIGHT_BLUE),
            (|c| c.shadow_gpu, egui::Color32::from_rgb(255, 150, 40)),
        ];
        // The newest frame at the right edge, older ones scrolling left.
        let n = self.history.len();
        for (value, colour) in series {
            let points: Vec<egui::Pos2> = self
                .history
                .iter()
                .enumerate()
                .filter_map(|(i, c)| {
                    let v = value(c)?;
                    Some(egui::pos2(
                        rect.right() - rect.width() * (n - 1 - i) as f32 / (HISTORY - 1) as f32,
                        rect.bottom() - rect.height() * (v / top).min(1.0),
                    ))
                })
                .collect();
            painter.add(egui::Shape::line(points, egui::Stroke::new(1.2, colour)));
        }
        painter.text(
            rect.left_top() + egui::vec2(4.0, 2.0),
            egui::Align2::LEFT_TOP,
            format!("{top:.1} ms"),
            egui::FontId::monospace(10.0),
            egui::Color32::LIGHT_GRAY,
        );
    }

    fn probe_section(&mut self, ui: &mut egui::Ui, world: &mut World, actions: &mut Vec<Action>) {
        ui.heading("Reflection probe");
        let mut on = world.probe.is_some();
        if ui
            .checkbox(&mut on, "mirror sphere with a paraboloid probe")
            .changed()
        {
            actions.push(Action::Probe(on));
        }
        let extent = world.scene.bounds().map_or(10.0, |b| b.diagonal());
        let Some(p) = world.probe.as_mut() else { return };
        let mut at = p.position;
        ui.horizontal(|ui| {
            ui.label("position");
            for (v, name) in [(&mut at.x, "x "), (&mut at.y, "y "), (&mut at.z, "z ")] {
                ui.add(egui::DragValue::new(v).speed(extent / 400.0).prefix(name));
            }
        });
        if at != p.position {
            actions.push(Action::MoveProbe(at));
        }
        ui.horizontal(|ui| {
            ui.checkbox(&mut p.every_frame, "update every frame");
            if ui.button("update now").clicked() {
                p.pending = true;
            }
        });
        ui.small(format!(
            "{} updates, {PROBE_SIZE}² per hemisphere; the probe passes use the current method's shadows",
            p.updates
        ));
    }

    fn scene_section(&mut self, ui: &mut egui::Ui, world: &World, actions: &mut Vec<Action>) {
        ui.heading("Scene");
        ui.label(format!(
            "{}: {} objects, {} lights",
            world.scene.name,
            world.scene.objects.len(),
            world.lights.len()
        ));
        ui.horizontal(|ui| {
            ui.add(egui::TextEdit::singleline(&mut self.path).hint_text("path.gltf or builtin:NAME"));
            if ui.button("load").clicked() && !self.path.trim().is_empty() {
                actions.push(Action::Load(self.path.trim().to_owned()));
            }
        });
        ui.small("or drop a .gltf / .glb file on the window");
        for m in &self.messages {
            ui.small(m);
        }
    }
}
