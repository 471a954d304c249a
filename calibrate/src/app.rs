//! The window: the camera image, vision's live preview, the H × V plane of
//! the shown saturation slice and the controls, every action mapped onto a
//! [`Session`] operation.

use crate::session::{HUE_BINS, RegionEdge, SAT_SLICES, Session, VALUE_BINS};
use egui::{Align2, Color32, FontId, Key, Modifiers, PointerButton, Pos2, Rect, Sense, Stroke, StrokeKind, Vec2};
use pipeline::vision::HsvCell;
use std::path::PathBuf;

/// What a left drag on the H × V plane does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tool {
    /// Drag a box for the active label in the shown slice.
    Box,
    /// Paint cells with the active label.
    Brush,
    /// Clear cells.
    Eraser,
    /// Click a region to select it; drag it to move it.
    Move,
}

/// The calibration window's state: the session and how it is shown.
pub struct CalibrateApp {
    /// The calibration being edited.
    pub session: Session,
    /// What the plane's left button does.
    pub tool: Tool,
    /// Brush and eraser radius, bins.
    pub brush_radius: u8,
    /// Radius of the pixel disc a click on the image samples.
    pub sample_radius_px: f64,
    /// The part of the image shown, in [0, 1] image coordinates (zoom and pan).
    pub view: Rect,
    /// The file that Save writes and Load reads.
    pub file_text: String,
    /// Where the image, the preview and the plane were drawn last frame
    /// (screen points), so tests and tools can aim at them.
    pub layout: Layout,
    image_texture: Option<egui::TextureHandle>,
    preview_texture: Option<egui::TextureHandle>,
    preview_edit: Option<u64>,
    box_start: Option<(u8, u8)>,
    move_from: Option<(u8, u8)>,
    error: Option<String>,
    scroll_accum: f32,
}

/// Screen rectangles of the last frame.
#[derive(Debug, Clone, Copy)]
pub struct Layout {
    /// The camera image.
    pub image: Rect,
    /// The segmented preview.
    pub preview: Rect,
    /// The H × V plane.
    pub plane: Rect,
}

impl Default for Layout {
    fn default() -> Self {
        Layout { image: Rect::NOTHING, preview: Rect::NOTHING, plane: Rect::NOTHING }
    }
}

impl Layout {
    /// The screen point at the centre of plane cell (`hue`, `value`).
    pub fn plane_point(&self, hue: u8, value: u8) -> Pos2 {
        let cw = self.plane.width() / f32::from(HUE_BINS);
        let ch = self.plane.height() / f32::from(VALUE_BINS);
        Pos2::new(self.plane.min.x + (f32::from(hue) + 0.5) * cw, self.plane.max.y - (f32::from(value) + 0.5) * ch)
    }
}

impl CalibrateApp {
    /// A window over a session.
    pub fn new(session: Session) -> CalibrateApp {
        let file_text = session.path().map(|p| p.display().to_string()).unwrap_or_else(|| "calibration.toml".into());
        CalibrateApp {
            session,
            tool: Tool::Box,
            brush_radius: 1,
            sample_radius_px: 1.5,
            view: Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0)),
            file_text,
            layout: Layout::default(),
            image_texture: None,
            preview_texture: None,
            preview_edit: None,
            box_start: None,
            move_from: None,
            error: None,
            scroll_accum: 0.0,
        }
    }

    /// The screen point over image pixel (`x_px`, `y_px`) as last drawn.
    pub fn image_point(&self, x_px: f64, y_px: f64) -> Pos2 {
        let f = self.session.frame();
        let uv = Pos2::new((x_px / f64::from(f.width_px)) as f32, (y_px / f64::from(f.height_px)) as f32);
        let r = self.layout.image;
        Pos2::new(
            r.min.x + (uv.x - self.view.min.x) / self.view.width() * r.width(),
            r.min.y + (uv.y - self.view.min.y) / self.view.height() * r.height(),
        )
    }

    fn to_image_px(&self, rect: Rect, pos: Pos2) -> (f64, f64) {
        let f = self.session.frame();
        let u = self.view.min.x + (pos.x - rect.min.x) / rect.width() * self.view.width();
        let v = self.view.min.y + (pos.y - rect.min.y) / rect.height() * self.view.height();
        (f64::from(u) * f64::from(f.width_px), f64::from(v) * f64::from(f.height_px))
    }

    /// Zooms the image by `factor` about the image point `at` (in [0, 1]).
    pub fn zoom(&mut self, factor: f32, at: Pos2) {
        let size = (self.view.size() / factor).clamp(Vec2::splat(1.0 / 32.0), Vec2::splat(1.0));
        let rel = (at - self.view.min) / self.view.size();
        let min = at - rel * size;
        self.view = clamp_view(Rect::from_min_size(min, size));
    }

    fn report<T>(&mut self, r: Result<T, crate::CalibrateError>) -> Option<T> {
        match r {
            Ok(v) => {
                self.error = None;
                Some(v)
            }
            Err(e) => {
                self.error = Some(e.to_string());
                None
            }
        }
    }

    /// Draws the whole window into `ui` and handles its input.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        self.shortcuts(ui);
        egui::Panel::top("toolbar").show(ui, |ui| self.toolbar(ui));
        egui::Panel::bottom("status").show(ui, |ui| self.status_bar(ui));
        egui::Panel::left("controls").resizable(true).default_size(300.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| self.controls(ui));
        });
        egui::CentralPanel::default().show(ui, |ui| self.central(ui));
    }

    fn shortcuts(&mut self, ui: &mut egui::Ui) {
        // While the file name is being typed, its keys are the text field's.
        if ui.ctx().memory(|m| m.focused().is_some()) {
            return;
        }
        let (undo, redo, redo2, save, up, down, left, right, slice_up, slice_down, delete) = ui.input_mut(|i| {
            (
                i.consume_key(Modifiers::COMMAND, Key::Z),
                i.consume_key(Modifiers::COMMAND | Modifiers::SHIFT, Key::Z),
                i.consume_key(Modifiers::COMMAND, Key::Y),
                i.consume_key(Modifiers::COMMAND, Key::S),
                i.consume_key(Modifiers::NONE, Key::ArrowUp),
                i.consume_key(Modifiers::NONE, Key::ArrowDown),
                i.consume_key(Modifiers::NONE, Key::ArrowLeft),
                i.consume_key(Modifiers::NONE, Key::ArrowRight),
                i.consume_key(Modifiers::NONE, Key::PageUp),
                i.consume_key(Modifiers::NONE, Key::PageDown),
                i.consume_key(Modifiers::NONE, Key::Delete),
            )
        });
        if undo {
            self.session.undo();
        }
        if redo || redo2 {
            self.session.redo();
        }
        if save {
            self.save();
        }
        if slice_up {
            self.session.scroll_slice(1);
        }
        if slice_down {
            self.session.scroll_slice(-1);
        }
        if let Some(i) = self.session.selected_region() {
            let (dh, dv) = (i32::from(right) - i32::from(left), i32::from(up) - i32::from(down));
            if dh != 0 || dv != 0 {
                let r = self.session.move_region(i, dh, dv, 0);
                self.report(r);
            }
            if delete {
                let r = self.session.delete_region(i);
                self.report(r);
            }
        }
    }

    fn save(&mut self) {
        let path = PathBuf::from(self.file_text.trim());
        let r = self.session.save(Some(&path));
        self.report(r);
    }

    fn toolbar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let label = ui.label("Calibration file:");
            ui.add(egui::TextEdit::singleline(&mut self.file_text).desired_width(260.0)).labelled_by(label.id);
            if ui.button("Save").on_hover_text("Ctrl+S; rebuilds the lookup tables").clicked() {
                self.save();
            }
            if ui.button("Load").clicked() {
                let path = PathBuf::from(self.file_text.trim());
                let r = self.session.load(&path);
                self.report(r);
            }
            ui.separator();
            if ui.add_enabled(self.session.can_undo(), egui::Button::new("Undo")).on_hover_text("Ctrl+Z").clicked() {
                self.session.undo();
            }
            if ui.add_enabled(self.session.can_redo(), egui::Button::new("Redo")).on_hover_text("Ctrl+Y").clicked() {
                self.session.redo();
            }
            ui.separator();
            ui.label("Zoom:");
            let centre = self.view.center();
            if ui.button("Zoom in").clicked() {
                self.zoom(1.5, centre);
            }
            if ui.button("Zoom out").clicked() {
                self.zoom(1.0 / 1.5, centre);
            }
            if ui.button("Fit").clicked() {
                self.view = Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0));
            }
            ui.label(format!("{:.1}×", 1.0 / self.view.width()));
            if self.session.unsaved() {
                ui.separator();
                ui.colored_label(Color32::from_rgb(230, 180, 60), "unsaved changes");
            }
        });
    }

    fn status_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            if let Some(e) = &self.error {
                ui.colored_label(Color32::from_rgb(255, 110, 110), e);
            } else {
                ui.label(self.session.status());
            }
        });
    }

    fn controls(&mut self, ui: &mut egui::Ui) {
        ui.heading("Labels");
        let labels = self.session.calibration().labels.clone();
        for (i, label) in labels.iter().enumerate() {
            ui.horizontal(|ui| {
                let (rect, _) = ui.allocate_exact_size(Vec2::new(22.0, 16.0), Sense::hover());
                let [r, g, b] = label.display_rgb;
                ui.painter().rect_filled(rect, 3.0, Color32::from_rgb(r, g, b));
                let text = if label.background { format!("{} (background)", label.name) } else { label.name.clone() };
                if ui.selectable_label(self.session.active_label() == i, text).clicked() {
                    let r = self.session.set_active_label(i);
                    self.report(r);
                }
            });
        }
        ui.separator();
        ui.heading("Tool on the plane");
        ui.horizontal_wrapped(|ui| {
            ui.selectable_value(&mut self.tool, Tool::Box, "Box").on_hover_text("drag a box for the active label");
            ui.selectable_value(&mut self.tool, Tool::Brush, "Brush");
            ui.selectable_value(&mut self.tool, Tool::Eraser, "Eraser");
            ui.selectable_value(&mut self.tool, Tool::Move, "Move")
                .on_hover_text("click a region, drag it; arrow keys nudge");
        });
        ui.add(egui::Slider::new(&mut self.brush_radius, 0..=6).text("brush radius (bins)"));
        ui.add(egui::Slider::new(&mut self.sample_radius_px, 0.0..=6.0).text("sample radius (px)"));
        ui.separator();
        ui.heading("Saturation slice");
        ui.horizontal(|ui| {
            if ui.button("Slice down").on_hover_text("Page Down, or the wheel over the plane").clicked() {
                self.session.scroll_slice(-1);
            }
            let mut s = self.session.slice();
            if ui.add(egui::Slider::new(&mut s, 0..=SAT_SLICES - 1).text("slice")).changed() {
                self.session.set_slice(s);
            }
            if ui.button("Slice up").on_hover_text("Page Up").clicked() {
                self.session.scroll_slice(1);
            }
        });
        let s = self.session.slice();
        ui.label(format!(
            "saturation {:.2}-{:.2}",
            f32::from(s) / f32::from(SAT_SLICES),
            f32::from(s + 1) / f32::from(SAT_SLICES)
        ));
        ui.separator();
        ui.heading("Samples");
        ui.label(format!("{} pixels sampled (left click or drag on the image)", self.session.samples().len()));
        ui.horizontal_wrapped(|ui| {
            if ui
                .button("Region from samples")
                .on_hover_text("a box for the active label around every sample")
                .clicked()
            {
                let r = self.session.region_from_samples(1);
                self.report(r);
            }
            if ui.button("Clear samples").clicked() {
                self.session.clear_samples();
            }
            if ui.button("Label colour from samples").clicked() {
                let r = self.session.label_colour_from_samples();
                self.report(r);
            }
        });
        ui.separator();
        self.region_controls(ui);
    }

    fn region_controls(&mut self, ui: &mut egui::Ui) {
        ui.heading("Regions");
        let regions = self.session.calibration().regions.clone();
        if let Some(i) = self.session.selected_region().filter(|&i| i < regions.len()) {
            let r = &regions[i];
            ui.label(format!("selected: {i} {} hue {:?} sat {:?} value {:?}", r.label, r.hue, r.sat, r.value));
            let mut act: Option<Result<(), crate::CalibrateError>> = None;
            egui::Grid::new("nudge").num_columns(2).show(ui, |ui| {
                let moves = [
                    ("Move hue -", -1, 0, 0),
                    ("Move hue +", 1, 0, 0),
                    ("Move value -", 0, -1, 0),
                    ("Move value +", 0, 1, 0),
                    ("Move slices -", 0, 0, -1),
                    ("Move slices +", 0, 0, 1),
                ];
                for (k, (text, dh, dv, ds)) in moves.into_iter().enumerate() {
                    if ui.button(text).clicked() {
                        act = Some(self.session.move_region(i, dh, dv, ds));
                    }
                    if k % 2 == 1 {
                        ui.end_row();
                    }
                }
                let edges = [
                    ("Hue low -", RegionEdge::HueLow, -1),
                    ("Hue low +", RegionEdge::HueLow, 1),
                    ("Hue high -", RegionEdge::HueHigh, -1),
                    ("Hue high +", RegionEdge::HueHigh, 1),
                    ("Value low -", RegionEdge::ValueLow, -1),
                    ("Value low +", RegionEdge::ValueLow, 1),
                    ("Value high -", RegionEdge::ValueHigh, -1),
                    ("Value high +", RegionEdge::ValueHigh, 1),
                    ("Sat low -", RegionEdge::SatLow, -1),
                    ("Sat low +", RegionEdge::SatLow, 1),
                    ("Sat high -", RegionEdge::SatHigh, -1),
                    ("Sat high +", RegionEdge::SatHigh, 1),
                ];
                for (k, (text, edge, d)) in edges.into_iter().enumerate() {
                    if ui.button(text).clicked() {
                        act = Some(self.session.resize_region(i, edge, d));
                    }
                    if k % 2 == 1 {
                        ui.end_row();
                    }
                }
            });
            ui.horizontal(|ui| {
                if ui.button("Relabel as active").clicked() {
                    act = Some(self.session.relabel_region(i));
                }
                if ui.button("Delete region").clicked() {
                    act = Some(self.session.delete_region(i));
                }
            });
            if let Some(r) = act {
                self.report(r);
            }
        } else {
            ui.label("none selected: draw one, or pick one below or with Move on the plane");
        }
        for (i, r) in regions.iter().enumerate() {
            let text = format!(
                "{i}: {} h{}-{} s{}-{} v{}-{}",
                r.label, r.hue[0], r.hue[1], r.sat[0], r.sat[1], r.value[0], r.value[1]
            );
            if ui.selectable_label(self.session.selected_region() == Some(i), text).clicked() {
                self.session.select_region(Some(i));
            }
        }
    }

    fn central(&mut self, ui: &mut egui::Ui) {
        self.refresh_textures(ui.ctx());
        let avail = ui.available_size();
        let f = self.session.frame();
        let aspect = f.width_px as f32 / f.height_px as f32;
        // Image and preview side by side on top, the plane and the slice strip below.
        let image_w = ((avail.x - 12.0) / 2.0).max(100.0);
        let image_h = (image_w / aspect).min(avail.y * 0.5).max(60.0);
        let image_w = image_h * aspect;
        ui.horizontal(|ui| {
            self.image_view(ui, Vec2::new(image_w, image_h));
            self.preview_view(ui, Vec2::new(image_w, image_h));
        });
        ui.separator();
        let below = ui.available_size();
        let side = (below.y - 30.0).min(below.x - 200.0).max(128.0);
        ui.horizontal_top(|ui| {
            ui.vertical(|ui| {
                ui.label(format!(
                    "hue 0-360° left to right × value bottom to top, saturation slice {} of {} (wheel: slices)",
                    self.session.slice(),
                    SAT_SLICES - 1
                ));
                self.plane_view(ui, side);
            });
            ui.vertical(|ui| self.slice_strip(ui, side));
        });
    }

    fn refresh_textures(&mut self, ctx: &egui::Context) {
        let f = self.session.frame();
        let size = [f.width_px as usize, f.height_px as usize];
        if self.image_texture.is_none() {
            let image = egui::ColorImage::from_rgb(size, &f.data);
            self.image_texture = Some(ctx.load_texture("camera image", image, egui::TextureOptions::NEAREST));
        }
        // Vision waits for the end of a stroke; the segmented image follows every cell.
        let edit = self.session.edit_count();
        if self.preview_edit != Some(edit) || self.preview_texture.is_none() {
            let rgb = if self.session.in_stroke() {
                self.session.segmented_now().0
            } else {
                self.session.preview().segmented_rgb.clone()
            };
            let image = egui::ColorImage::from_rgb(size, &rgb);
            match &mut self.preview_texture {
                Some(t) => t.set(image, egui::TextureOptions::NEAREST),
                None => {
                    self.preview_texture = Some(ctx.load_texture("segmented", image, egui::TextureOptions::NEAREST))
                }
            }
            self.preview_edit = Some(edit);
        }
        if !self.session.in_stroke() {
            self.session.preview();
        }
    }

    fn view_input(&mut self, ui: &egui::Ui, response: &egui::Response, rect: Rect) {
        // Wheel zooms about the pointer; right or middle drag pans.
        if let Some(pos) = response.hover_pos() {
            let (scroll, zoom) = ui.input(|i| (i.smooth_scroll_delta.y, i.zoom_delta()));
            let factor = zoom * (scroll / 200.0).exp();
            if (factor - 1.0).abs() > 1e-4 {
                let (x, y) = self.to_image_px(rect, pos);
                let f = self.session.frame();
                self.zoom(factor, Pos2::new((x / f64::from(f.width_px)) as f32, (y / f64::from(f.height_px)) as f32));
            }
        }
        if response.dragged_by(PointerButton::Secondary) || response.dragged_by(PointerButton::Middle) {
            let d = response.drag_delta() / rect.size() * self.view.size();
            self.view = clamp_view(self.view.translate(-d));
        }
    }

    fn image_view(&mut self, ui: &mut egui::Ui, size: Vec2) {
        let (response, painter) = ui.allocate_painter(size, Sense::click_and_drag());
        let rect = response.rect;
        self.layout.image = rect;
        if let Some(t) = &self.image_texture {
            painter.image(t.id(), rect, self.view, Color32::WHITE);
        }
        self.view_input(ui, &response, rect);
        let sampling = response.clicked_by(PointerButton::Primary) || response.dragged_by(PointerButton::Primary);
        if sampling && let Some(pos) = response.interact_pointer_pos() {
            let (x, y) = self.to_image_px(rect, pos);
            self.session.sample(x, y, self.sample_radius_px);
        }
        // Samples as small crosses where they were taken.
        let clip = painter.with_clip_rect(rect);
        let scale = rect.width() / self.view.width() / self.session.frame().width_px as f32;
        for s in self.session.samples().iter().step_by(1 + self.session.samples().len() / 400) {
            let p = self.image_point(f64::from(s.x_px) + 0.5, f64::from(s.y_px) + 0.5);
            let r = (scale * 0.5).max(1.5);
            clip.rect_stroke(
                Rect::from_center_size(p, Vec2::splat(2.0 * r)),
                0.0,
                Stroke::new(1.0, Color32::WHITE),
                StrokeKind::Middle,
            );
        }
        caption(&painter, rect, "camera (click: sample, wheel: zoom, right drag: pan)".into());
        if let Some(pos) = response.hover_pos() {
            let (x, y) = self.to_image_px(rect, pos);
            if let Some(cell) = self.session.cell_of_pixel(x as u32, y as u32) {
                let f = self.session.frame();
                let i = 3 * (y as usize * f.width_px as usize + x as usize);
                let rgb = &f.data[i..i + 3];
                response.on_hover_text(format!(
                    "pixel ({}, {}) rgb {:?}: hue bin {}, slice {}, value bin {}",
                    x as u32, y as u32, rgb, cell.hue, cell.sat, cell.value
                ));
            }
        }
    }

    fn preview_view(&mut self, ui: &mut egui::Ui, size: Vec2) {
        let (response, painter) = ui.allocate_painter(size, Sense::click_and_drag());
        let rect = response.rect;
        self.layout.preview = rect;
        if let Some(t) = &self.preview_texture {
            painter.image(t.id(), rect, self.view, Color32::WHITE);
        }
        self.view_input(ui, &response, rect);
        let clip = painter.with_clip_rect(rect);
        let labels = self.session.calibration().labels.clone();
        let (view, width_px, height_px) = (self.view, self.session.frame().width_px, self.session.frame().height_px);
        let to_screen = move |x: f64, y: f64| {
            let uv = Pos2::new((x / f64::from(width_px)) as f32, (y / f64::from(height_px)) as f32);
            Pos2::new(
                rect.min.x + (uv.x - view.min.x) / view.width() * rect.width(),
                rect.min.y + (uv.y - view.min.y) / view.height() * rect.height(),
            )
        };
        let summary = if self.session.in_stroke() {
            "vision waits for the end of the stroke".to_owned()
        } else {
            let preview = self.session.preview().clone();
            if let Some(d) = &preview.detections {
                for b in &d.blobs {
                    let colour = labels.iter().find(|l| l.name == b.label).map_or(Color32::WHITE, |l| {
                        let [r, g, bl] = l.display_rgb;
                        Color32::from_rgb(r, g, bl)
                    });
                    let a = to_screen(f64::from(b.bbox_px[0]), f64::from(b.bbox_px[1]));
                    let z = to_screen(f64::from(b.bbox_px[2] + 1), f64::from(b.bbox_px[3] + 1));
                    clip.rect_stroke(Rect::from_two_pos(a, z), 0.0, Stroke::new(1.0, colour), StrokeKind::Outside);
                }
            }
            for (team, id, x, y) in &preview.robots_px {
                let p = to_screen(*x, *y);
                let colour =
                    if *team == 'B' { Color32::from_rgb(90, 150, 255) } else { Color32::from_rgb(255, 230, 40) };
                let r = rect.width() / view.width() / width_px as f32 * 9.0;
                clip.circle_stroke(p, r.max(6.0), Stroke::new(2.0, colour));
                // The name on a dark band: the robot's own blobs are the team's colour too.
                let galley = clip.layout_no_wrap(format!("{team}{id}"), FontId::proportional(13.0), colour);
                let at = Align2::LEFT_CENTER.anchor_size(p + Vec2::new(r.max(6.0) + 3.0, 0.0), galley.size());
                clip.rect_filled(at.expand(1.5), 2.0, Color32::from_black_alpha(190));
                clip.galley(at.min, galley, colour);
            }
            for (x, y) in &preview.balls_px {
                clip.circle_stroke(to_screen(*x, *y), 7.0, Stroke::new(2.0, Color32::from_rgb(255, 140, 0)));
            }
            match (&preview.detections, &preview.vision_error) {
                (Some(d), _) => format!(
                    "vision: {} blobs, {} robots, {} balls ({:.0} ms)",
                    d.blobs.len(),
                    d.robots.len(),
                    d.balls.len(),
                    preview.vision_ms
                ),
                (None, Some(e)) => format!("vision did not run: {e}"),
                (None, None) => String::new(),
            }
        };
        caption(&painter, rect, format!("segmented; {summary}"));
    }

    fn plane_cell(rect: Rect, pos: Pos2) -> (u8, u8) {
        let h = ((pos.x - rect.min.x) / rect.width() * f32::from(HUE_BINS)).floor();
        let v = ((rect.max.y - pos.y) / rect.height() * f32::from(VALUE_BINS)).floor();
        (h.clamp(0.0, f32::from(HUE_BINS - 1)) as u8, v.clamp(0.0, f32::from(VALUE_BINS - 1)) as u8)
    }

    fn plane_view(&mut self, ui: &mut egui::Ui, side: f32) {
        let (response, painter) = ui.allocate_painter(Vec2::splat(side), Sense::click_and_drag());
        let rect = response.rect;
        self.layout.plane = rect;
        self.plane_input(ui, &response, rect);
        let slice = self.session.slice();
        let cw = rect.width() / f32::from(HUE_BINS);
        let ch = rect.height() / f32::from(VALUE_BINS);
        let cell_rect = |h: u8, v: u8| {
            Rect::from_min_size(
                Pos2::new(rect.min.x + f32::from(h) * cw, rect.max.y - f32::from(v + 1) * ch),
                Vec2::new(cw, ch),
            )
        };
        let labels = &self.session.calibration().labels;
        let sat = (f32::from(slice) + 0.5) / f32::from(SAT_SLICES);
        for v in 0..VALUE_BINS {
            for h in 0..HUE_BINS {
                let id = self.session.label_at(h, v);
                let colour = match usize::from(id).checked_sub(1).and_then(|i| labels.get(i)) {
                    Some(l) => {
                        let [r, g, b] = l.display_rgb;
                        Color32::from_rgb(r, g, b)
                    }
                    None => {
                        // The colour this cell stands for, dimmed, so drawn cells stand out.
                        let hsv = egui::ecolor::Hsva::new(
                            (f32::from(h) + 0.5) / f32::from(HUE_BINS),
                            sat,
                            (f32::from(v) + 0.5) / f32::from(VALUE_BINS) * 0.45,
                            1.0,
                        );
                        Color32::from(hsv)
                    }
                };
                painter.rect_filled(cell_rect(h, v), 0.0, colour);
            }
        }
        // Region outlines in this slice; the selected one bold.
        for (i, r) in self.session.calibration().regions.iter().enumerate() {
            if !(r.sat[0]..=r.sat[1]).contains(&slice) {
                continue;
            }
            let selected = self.session.selected_region() == Some(i);
            let stroke =
                if selected { Stroke::new(2.5, Color32::YELLOW) } else { Stroke::new(1.0, Color32::from_gray(230)) };
            let spans: Vec<(u8, u8)> = if r.hue[0] <= r.hue[1] {
                vec![(r.hue[0], r.hue[1])]
            } else {
                vec![(r.hue[0], HUE_BINS - 1), (0, r.hue[1])]
            };
            for (h0, h1) in spans {
                let a = cell_rect(h0, r.value[1]).min;
                let z = cell_rect(h1, r.value[0]).max;
                painter.rect_stroke(Rect::from_min_max(a, z), 0.0, stroke, StrokeKind::Inside);
            }
        }
        // Samples: this slice bright, the neighbouring slices faint.
        for s in self.session.samples() {
            let d = (i32::from(s.cell.sat) - i32::from(slice)).abs();
            if d > 1 {
                continue;
            }
            let c = cell_rect(s.cell.hue, s.cell.value).center();
            if d == 0 {
                painter.circle_filled(c, (cw * 0.3).max(2.0), Color32::WHITE);
                painter.circle_stroke(c, (cw * 0.3).max(2.0), Stroke::new(1.0, Color32::BLACK));
            } else {
                painter.circle_filled(c, (cw * 0.18).max(1.5), Color32::from_gray(150));
            }
        }
        if let (Some(start), Some(pos)) = (self.box_start, response.interact_pointer_pos()) {
            let end = Self::plane_cell(rect, pos);
            let a = cell_rect(start.0.min(end.0), start.1.max(end.1)).min;
            let z = cell_rect(start.0.max(end.0), start.1.min(end.1)).max;
            painter.rect_stroke(Rect::from_min_max(a, z), 0.0, Stroke::new(2.0, Color32::WHITE), StrokeKind::Inside);
        }
        // Hue ticks every 60°.
        for k in 0..=6 {
            let x = rect.min.x + rect.width() * k as f32 / 6.0;
            painter.line_segment(
                [Pos2::new(x, rect.max.y), Pos2::new(x, rect.max.y + 4.0)],
                Stroke::new(1.0, Color32::GRAY),
            );
        }
        if let Some(pos) = response.hover_pos() {
            let (h, v) = Self::plane_cell(rect, pos);
            let name = self.session.table().label_name(self.session.label_at(h, v)).unwrap_or("nothing").to_owned();
            response.on_hover_text(format!(
                "hue bin {h} ({:.0}°), value bin {v}, slice {slice}: {name}",
                (f32::from(h) + 0.5) * 360.0 / f32::from(HUE_BINS)
            ));
        }
    }

    fn plane_input(&mut self, ui: &egui::Ui, response: &egui::Response, rect: Rect) {
        if response.hovered() {
            // One slice per notch of the wheel, however smoothly it arrives.
            self.scroll_accum += ui.input(|i| i.smooth_scroll_delta.y);
            while self.scroll_accum >= 40.0 {
                self.session.scroll_slice(1);
                self.scroll_accum -= 40.0;
            }
            while self.scroll_accum <= -40.0 {
                self.session.scroll_slice(-1);
                self.scroll_accum += 40.0;
            }
        }
        let pos = response.interact_pointer_pos();
        let cell = pos.map(|p| Self::plane_cell(rect, p));
        // A drag is known only once the pointer has moved a little: it starts where the button went down.
        let origin = ui.input(|i| i.pointer.press_origin()).map(|p| Self::plane_cell(rect, p));
        match self.tool {
            Tool::Box => {
                if response.drag_started_by(PointerButton::Primary) {
                    self.box_start = origin.or(cell);
                }
                if response.drag_stopped_by(PointerButton::Primary) || response.clicked_by(PointerButton::Primary) {
                    let start = self.box_start.take().or(cell);
                    if let (Some(a), Some(b)) = (start, cell) {
                        let r = self.session.draw_region(a, b);
                        self.report(r);
                    }
                }
            }
            Tool::Brush | Tool::Eraser => {
                let erase = self.tool == Tool::Eraser;
                if response.drag_started_by(PointerButton::Primary) {
                    self.session.begin_stroke();
                    if let Some((h, v)) = origin {
                        let r = self.session.brush(h, v, self.brush_radius, erase);
                        self.report(r);
                    }
                }
                if (response.dragged_by(PointerButton::Primary) || response.clicked_by(PointerButton::Primary))
                    && let Some((h, v)) = cell
                {
                    let r = self.session.brush(h, v, self.brush_radius, erase);
                    self.report(r);
                }
                if response.drag_stopped_by(PointerButton::Primary) {
                    self.session.end_stroke();
                }
            }
            Tool::Move => {
                let started = response.drag_started_by(PointerButton::Primary);
                let at = if started { origin.or(cell) } else { cell };
                if (response.clicked_by(PointerButton::Primary) || started)
                    && let Some((h, v)) = at
                {
                    self.session.select_region(self.session.region_at(h, v));
                    if started && self.session.selected_region().is_some() {
                        self.session.begin_stroke();
                        self.move_from = Some((h, v));
                    }
                }
                if response.dragged_by(PointerButton::Primary)
                    && let (Some(from), Some(to), Some(i)) = (self.move_from, cell, self.session.selected_region())
                    && from != to
                {
                    let r = self.session.move_region(
                        i,
                        i32::from(to.0) - i32::from(from.0),
                        i32::from(to.1) - i32::from(from.1),
                        0,
                    );
                    self.report(r);
                    self.move_from = Some(to);
                }
                if response.drag_stopped_by(PointerButton::Primary) {
                    self.move_from = None;
                    self.session.end_stroke();
                }
            }
        }
    }

    fn slice_strip(&mut self, ui: &mut egui::Ui, height: f32) {
        ui.label("slices (click one)");
        // Small maps of every slice, most saturated on top, with their sample counts.
        let thumb = (height / f32::from(SAT_SLICES) - ui.spacing().item_spacing.y).clamp(10.0, 40.0);
        let mut per_slice = [0usize; SAT_SLICES as usize];
        for s in self.session.samples() {
            per_slice[usize::from(s.cell.sat)] += 1;
        }
        let labels = self.session.calibration().labels.clone();
        for slice in (0..SAT_SLICES).rev() {
            ui.horizontal(|ui| {
                let (response, painter) = ui.allocate_painter(Vec2::new(thumb * 2.0, thumb), Sense::click());
                let rect = response.rect;
                painter.rect_filled(rect, 0.0, Color32::from_gray(25));
                let step = 4u8;
                let cw = rect.width() / f32::from(HUE_BINS / step);
                let ch = rect.height() / f32::from(VALUE_BINS / step);
                for v in (0..VALUE_BINS).step_by(usize::from(step)) {
                    for h in (0..HUE_BINS).step_by(usize::from(step)) {
                        let id = self.session.table().get(HsvCell { hue: h, sat: slice, value: v });
                        if let Some(l) = usize::from(id).checked_sub(1).and_then(|i| labels.get(i)) {
                            let [r, g, b] = l.display_rgb;
                            let min = Pos2::new(
                                rect.min.x + f32::from(h / step) * cw,
                                rect.max.y - f32::from(v / step + 1) * ch,
                            );
                            painter.rect_filled(
                                Rect::from_min_size(min, Vec2::new(cw, ch)),
                                0.0,
                                Color32::from_rgb(r, g, b),
                            );
                        }
                    }
                }
                if slice == self.session.slice() {
                    painter.rect_stroke(rect, 0.0, Stroke::new(2.0, Color32::YELLOW), StrokeKind::Inside);
                }
                if response.clicked() {
                    self.session.set_slice(slice);
                }
                let n = per_slice[usize::from(slice)];
                ui.label(if n > 0 { format!("{slice}: {n}") } else { format!("{slice}") });
            });
        }
    }
}

impl eframe::App for CalibrateApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
    }
}

/// A line of text at the top left of a view, on a dark band so it reads over any image.
fn caption(painter: &egui::Painter, rect: Rect, text: String) {
    let galley = painter.layout_no_wrap(text, FontId::proportional(12.0), Color32::WHITE);
    let at = rect.left_top() + Vec2::new(4.0, 2.0);
    painter.rect_filled(Rect::from_min_size(at, galley.size()).expand(2.0), 2.0, Color32::from_black_alpha(170));
    painter.galley(at, galley, Color32::WHITE);
}

fn clamp_view(view: Rect) -> Rect {
    let size = view.size().min(Vec2::splat(1.0));
    let min = view.min.clamp(Pos2::ZERO, Pos2::new(1.0 - size.x, 1.0 - size.y));
    Rect::from_min_size(min, size)
}
