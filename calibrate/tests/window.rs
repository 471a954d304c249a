//! The calibration window driven through egui's test harness (no GPU): what
//! the session tests cannot show is that clicks, drags, keys and buttons
//! reach the right operations. Draw a region, sample a pixel, scroll slices,
//! undo and redo, save, and check the file and vision's preview.

mod common;

use calibrate::{CalibrateApp, Tool};
use egui::{Key, Modifiers, Pos2};
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;

fn window() -> (Harness<'static, CalibrateApp>, common::Spots, usize) {
    let (session, preset, truth) = common::empty_session();
    let spots = common::spots(&preset, &truth);
    let robots = common::robots_in_view(&preset, &truth).len();
    let mut harness = Harness::builder()
        .with_size([1500.0, 960.0])
        .build_ui_state(|ui, app: &mut CalibrateApp| app.show(ui), CalibrateApp::new(session));
    harness.run();
    (harness, spots, robots)
}

/// Presses the primary button at `from`, moves to `to` and lets go there.
fn drag(harness: &mut Harness<'_, CalibrateApp>, from: Pos2, to: Pos2) {
    harness.hover_at(from);
    harness.run();
    harness.drag_at(from);
    harness.run();
    let mid = from + (to - from) * 0.5;
    harness.hover_at(mid);
    harness.run();
    harness.hover_at(to);
    harness.run();
    harness.drop_at(to);
    harness.run();
}

fn click_at(harness: &mut Harness<'_, CalibrateApp>, at: Pos2) {
    harness.hover_at(at);
    harness.run();
    harness.drag_at(at);
    harness.run();
    harness.drop_at(at);
    harness.run();
}

fn click(harness: &mut Harness<'_, CalibrateApp>, label: &str) {
    harness.get_by_label(label).click();
    harness.run();
}

#[test]
fn a_box_dragged_on_the_plane_becomes_a_region_of_the_chosen_label_and_undo_takes_it_back() {
    let (mut h, _, _) = window();
    click(&mut h, "pink");
    assert_eq!(h.state().session.active_label(), 3);
    let slice = h.state().session.slice();
    let (from, to) = (h.state().layout.plane_point(55, 40), h.state().layout.plane_point(60, 62));
    drag(&mut h, from, to);
    let regions = &h.state().session.calibration().regions;
    assert_eq!(regions.len(), 1, "{regions:?}");
    assert_eq!((regions[0].label.as_str(), regions[0].hue, regions[0].value), ("pink", [55, 60], [40, 62]));
    assert_eq!(regions[0].sat, [slice, slice]);
    assert_eq!(h.state().session.label_at(57, 50), 4, "the cells are pink now");

    // Nudge it with a button and an arrow key, then take both back.
    click(&mut h, "Move hue +");
    h.key_press(Key::ArrowUp);
    h.run();
    assert_eq!(h.state().session.calibration().regions[0].hue, [56, 61]);
    assert_eq!(h.state().session.calibration().regions[0].value, [41, 63]);
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    h.run();
    click(&mut h, "Undo");
    assert_eq!(h.state().session.calibration().regions[0].hue, [55, 60]);
    click(&mut h, "Undo");
    assert!(h.state().session.calibration().regions.is_empty());
    assert_eq!(h.state().session.label_at(57, 50), 0);
    click(&mut h, "Redo");
    assert_eq!(h.state().session.calibration().regions.len(), 1);
}

#[test]
fn the_brush_paints_and_the_eraser_clears_in_one_undo_step_each() {
    let (mut h, _, _) = window();
    click(&mut h, "green");
    click(&mut h, "Brush");
    assert_eq!(h.state().tool, Tool::Brush);
    let (from, to) = (h.state().layout.plane_point(20, 30), h.state().layout.plane_point(26, 30));
    drag(&mut h, from, to);
    assert_eq!(h.state().session.label_at(20, 30), 5);
    assert_eq!(h.state().session.label_at(26, 30), 5);
    click(&mut h, "Eraser");
    let p = h.state().layout.plane_point(26, 30);
    click_at(&mut h, p);
    assert_eq!(h.state().session.label_at(26, 30), 0);
    assert_eq!(h.state().session.label_at(20, 30), 5);
    click(&mut h, "Undo");
    assert_eq!(h.state().session.label_at(26, 30), 5, "the eraser's click undone");
    click(&mut h, "Undo");
    assert_eq!(h.state().session.label_at(20, 30), 0, "the whole brush stroke undone at once");
    assert!(!h.state().session.can_undo());
}

#[test]
fn a_click_on_the_image_samples_the_pixel_and_shows_its_slice() {
    let (mut h, spots, _) = window();
    let (x, y) = spots.pink[0];
    let at = h.state().image_point(x, y);
    click_at(&mut h, at);
    let s = &h.state().session;
    assert!(!s.samples().is_empty());
    let first = s.samples()[0];
    assert!((f64::from(first.x_px) - x).abs() <= 2.0 && (f64::from(first.y_px) - y).abs() <= 2.0, "{first:?}");
    assert_eq!(s.cell_of_pixel(first.x_px, first.y_px), Some(first.cell));
    // Pink: hue near 330°, bins 55–61.
    assert!((54..=61).contains(&first.cell.hue), "{first:?}");
    assert!(s.samples().iter().any(|p| p.cell.sat == s.slice()), "the plane shows a slice the samples are in");
    click(&mut h, "Clear samples");
    assert!(h.state().session.samples().is_empty());
}

#[test]
fn slices_scroll_with_buttons_keys_and_the_wheel() {
    let (mut h, _, _) = window();
    assert_eq!(h.state().session.slice(), 15);
    click(&mut h, "Slice down");
    click(&mut h, "Slice down");
    assert_eq!(h.state().session.slice(), 13);
    click(&mut h, "Slice up");
    assert_eq!(h.state().session.slice(), 14);
    h.key_press(Key::PageDown);
    h.run();
    assert_eq!(h.state().session.slice(), 13);
    let p = h.state().layout.plane_point(32, 32);
    h.hover_at(p);
    h.run();
    h.event(egui::Event::MouseWheel {
        unit: egui::MouseWheelUnit::Line,
        delta: egui::vec2(0.0, -1.0),
        phase: egui::TouchPhase::Move,
        modifiers: Modifiers::NONE,
        source: egui::MouseWheelSource::Wheel,
    });
    // The wheel's scroll arrives smoothed over a few frames.
    h.run_steps(30);
    assert_eq!(h.state().session.slice(), 12, "one notch down");
}

#[test]
fn zoom_keeps_clicks_on_the_pixel_under_the_pointer() {
    let (mut h, spots, _) = window();
    click(&mut h, "Zoom in");
    click(&mut h, "Zoom in");
    assert!(h.state().view.width() < 0.5);
    let (x, y) = spots.blue[0];
    let at = h.state().image_point(x, y);
    if h.state().layout.image.contains(at) {
        click_at(&mut h, at);
        let first = h.state().session.samples()[0];
        assert!((f64::from(first.x_px) - x).abs() <= 2.0 && (f64::from(first.y_px) - y).abs() <= 2.0);
    }
    click(&mut h, "Fit");
    assert_eq!(h.state().view.width(), 1.0);
}

#[test]
fn calibrated_by_clicks_and_saved_the_file_holds_it_and_vision_finds_every_robot() {
    let (mut h, spots, robots) = window();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lights-off.toml");
    h.state_mut().file_text = path.display().to_string();
    for (label, points) in
        [("blue", &spots.blue), ("pink", &spots.pink), ("green", &spots.green), ("orange", &spots.orange)]
    {
        click(&mut h, label);
        click(&mut h, "Clear samples");
        for &(x, y) in points {
            let at = h.state().image_point(x, y);
            click_at(&mut h, at);
        }
        click(&mut h, "Region from samples");
    }
    assert_eq!(h.state().session.calibration().regions.len(), 4);
    assert!(h.state().session.unsaved());
    click(&mut h, "Save");
    let s = &mut h.state_mut().session;
    assert!(!s.unsaved());
    assert!(s.status().contains("tables rebuilt in"), "{}", s.status());
    let timing = s.last_save_timing().unwrap();
    assert!(timing.rgb_lut_ms > 0.0 && timing.nearest_ms > 0.0);
    let file = recorder::calibration::load(&path).unwrap();
    assert_eq!(&file, s.calibration());
    let preview = s.preview();
    let d = preview.detections.as_ref().unwrap();
    assert_eq!(d.robots.len(), robots, "every robot in view: {:?}", d.robots);
    assert_eq!(d.balls.len(), 1);
    assert!(preview.pixels_per_label[4] > 20, "pink pixels in the segmented image: {:?}", preview.pixels_per_label);
    assert_eq!(preview.segmented_rgb.len(), 640 * 480 * 3);
    assert_eq!(preview.robots_px.len(), robots);

    // Loading the saved file into a fresh window gives the same calibration.
    let (mut h2, _, _) = window();
    h2.state_mut().file_text = path.display().to_string();
    click(&mut h2, "Load");
    assert_eq!(h2.state().session.calibration(), &file);
}

#[test]
fn a_region_dragged_with_move_follows_the_pointer_in_one_undo_step() {
    let (mut h, _, _) = window();
    click(&mut h, "blue");
    let (from, to) = (h.state().layout.plane_point(36, 20), h.state().layout.plane_point(42, 50));
    drag(&mut h, from, to);
    click(&mut h, "Move");
    let (from, to) = (h.state().layout.plane_point(38, 30), h.state().layout.plane_point(41, 32));
    drag(&mut h, from, to);
    let r = &h.state().session.calibration().regions[0];
    assert_eq!((r.hue, r.value), ([39, 45], [22, 52]), "{r:?}");
    click(&mut h, "Undo");
    let r = &h.state().session.calibration().regions[0];
    assert_eq!((r.hue, r.value), ([36, 42], [20, 50]), "the drag is one step");
}
