//! An automatic first colour calibration from the simulator's ground truth,
//! so a simulated match needs no person at the calibration tool: frames are
//! rendered under the lighting scenarios, the truth says where every team
//! dot, marker and ball is, and the HSV cells of their pixels are voted for
//! their colour — against the votes of the carpet and lines around them, so
//! a cell that the background fills as often is left undrawn.

use super::{LightScenario, Preset, Renderer, SimConfig, Simulation};
use pipeline::vision::{ColourCalibration, HsvCell, rgb_to_hsv};
use pipeline::{CameraFrame, CameraModel, Team, TimeNs};
use std::collections::BTreeMap;

const LABELS: [&str; 5] = ["orange", "blue", "yellow", "pink", "green"];

/// Votes per HSV cell: one count per label, and one for background.
#[derive(Default)]
struct Votes {
    cells: BTreeMap<HsvCell, [u32; 6]>,
}

impl Votes {
    fn vote(&mut self, frame: &CameraFrame, (u, v): (f64, f64), radius_px: f64, slot: usize) {
        let r = radius_px.max(0.5);
        let (w, h) = (frame.width_px as i64, frame.height_px as i64);
        for y in (v - r).floor() as i64..=(v + r).ceil() as i64 {
            for x in (u - r).floor() as i64..=(u + r).ceil() as i64 {
                if x < 0 || y < 0 || x >= w || y >= h {
                    continue;
                }
                if (x as f64 + 0.5 - u).hypot(y as f64 + 0.5 - v) > r {
                    continue;
                }
                let i = ((y * w + x) * 3) as usize;
                let (hd, s, val) = rgb_to_hsv(frame.data[i], frame.data[i + 1], frame.data[i + 2]);
                self.cells.entry(HsvCell::of(hd, s, val)).or_default()[slot] += 1;
            }
        }
    }
}

/// A calibration voted from `moments` frames per camera under each of `scenarios`.
pub fn auto_calibration(preset: &Preset, scenarios: &[LightScenario], moments: u32, seed: u64) -> ColourCalibration {
    let mut votes = Votes::default();
    let mut sim = Simulation::new(SimConfig::new(preset.clone(), seed));
    let cameras: Vec<CameraModel> = sim.cameras().to_vec();
    let renderers: Vec<Renderer> = scenarios.iter().map(|&s| Renderer::new(preset, &cameras, s, seed)).collect();
    let mut sink = Vec::new();
    let layout = &preset.pattern;
    for k in 0..moments {
        sim.run_until(TimeNs::from_millis(2000 + i64::from(k) * 1700), &mut sink);
        sink.clear();
        let truth = sim.truth();
        for renderer in &renderers {
            for (ci, cam) in cameras.iter().enumerate() {
                let frame = renderer.render(ci, k, sim.now(), &truth);
                let px_per_mm = cam.focal_px / (cam.position_mm[2] - preset.robot.height_mm);
                let z = preset.robot.height_mm;
                // The background is voted only away from the robots and the ball, so that their
                // colours are never counted as the field's.
                let mut occupied: Vec<((f64, f64), f64)> = Vec::new();
                for r in &truth.robots {
                    if let Some(p) = cam.project([r.x_mm, r.y_mm, z]) {
                        occupied.push((p, (preset.robot.radius_mm + 30.0) * px_per_mm));
                    }
                }
                if let Some(p) = cam.project([truth.ball.x_mm, truth.ball.y_mm, truth.ball.z_mm]) {
                    occupied.push((p, (preset.ball.radius_mm + 30.0) * px_per_mm));
                }
                let free = |at: (f64, f64)| occupied.iter().all(|(p, r)| (p.0 - at.0).hypot(p.1 - at.1) > *r);
                for r in truth.robots.iter().filter(|r| r.visible_to_cameras.contains(&cam.camera_id)) {
                    let Some(centre) = cam.project([r.x_mm, r.y_mm, z]) else { continue };
                    let team_slot = if r.team == Team::Blue { 1 } else { 2 };
                    // Inner parts only, away from the anti-aliased rims.
                    votes.vote(&frame, centre, layout.team_dot_radius_mm * px_per_mm * 0.6, team_slot);
                    let pink = layout.pink.get(usize::from(r.robot_id)).copied().unwrap_or([false; 4]);
                    for (m, is_pink) in layout.markers.iter().zip(pink) {
                        let a = r.heading_rad + m.angle_rad;
                        let at = [r.x_mm + m.distance_mm * libm::cos(a), r.y_mm + m.distance_mm * libm::sin(a), z];
                        if let Some(p) = cam.project(at) {
                            votes.vote(
                                &frame,
                                p,
                                layout.marker_radius_mm * px_per_mm * 0.6,
                                if is_pink { 3 } else { 4 },
                            );
                        }
                    }
                    // The carpet just outside the robot speaks for the background.
                    for side in [-1.0, 1.0] {
                        let out = [r.x_mm + side * (preset.robot.radius_mm + 60.0), r.y_mm, 0.0];
                        if let Some(p) = cam.project(out).filter(|p| free(*p)) {
                            votes.vote(&frame, p, 6.0, 5);
                        }
                    }
                }
                if truth.ball.visible_to_cameras.contains(&cam.camera_id)
                    && let Some(p) = cam.project([truth.ball.x_mm, truth.ball.y_mm, truth.ball.z_mm])
                {
                    votes.vote(&frame, p, preset.ball.radius_mm * px_per_mm * 0.5, 0);
                }
                // A coarse grid of the empty field: carpet and lines.
                for gy in (3..frame.height_px).step_by(6) {
                    for gx in (3..frame.width_px).step_by(6) {
                        let at = (f64::from(gx), f64::from(gy));
                        if free(at) {
                            votes.vote(&frame, at, 0.5, 5);
                        }
                    }
                }
            }
        }
    }
    let mut cal = ColourCalibration::ssl_default();
    cal.regions.clear();
    let mut drawn: BTreeMap<HsvCell, usize> = BTreeMap::new();
    for (cell, counts) in &votes.cells {
        let (best, &n) =
            counts[..5].iter().enumerate().max_by_key(|(i, n)| (**n, std::cmp::Reverse(*i))).unwrap_or((0, &0));
        // A colour's cell, unless the background fills it about as often.
        if n >= 3 && n > 4 * counts[5] {
            drawn.insert(*cell, best);
        }
    }
    // Fill the gaps between drawn cells of one colour (one bin in hue and value),
    // where the background never showed, so a blob's average colour lands on its label.
    let background = |c: &HsvCell| votes.cells.get(c).is_some_and(|v| v[5] > 0);
    let mut grown = drawn.clone();
    for (cell, &label) in &drawn {
        for (dh, dv) in [(-1i16, 0i16), (1, 0), (0, -1), (0, 1)] {
            let hue = (i16::from(cell.hue) + dh).rem_euclid(64) as u8;
            let value = i16::from(cell.value) + dv;
            if !(0..64).contains(&value) {
                continue;
            }
            let next = HsvCell { hue, sat: cell.sat, value: value as u8 };
            if !drawn.contains_key(&next) && !background(&next) {
                grown.entry(next).or_insert(label);
            }
        }
    }
    // A colour in shadow or brighter light keeps its hue and saturation and changes value, as a
    // person drawing a region would stretch it: each drawn cell claims the cells below it down to
    // 45 % of its value and above it up to 130 %, until the background or another colour shows.
    let mut shaded = grown.clone();
    for (cell, &label) in &drawn {
        let floor = (u16::from(cell.value) * 45 / 100) as u8;
        let ceiling = (u16::from(cell.value) * 130 / 100).min(63) as u8;
        let mut stretch = |values: &mut dyn Iterator<Item = u8>| {
            for value in values {
                let next = HsvCell { value, ..*cell };
                if background(&next) || grown.get(&next).is_some_and(|&l| l != label) {
                    break;
                }
                shaded.entry(next).or_insert(label);
            }
        };
        stretch(&mut (floor..cell.value).rev());
        stretch(&mut (cell.value + 1..=ceiling));
    }
    let grown = shaded;
    cal.cells = grown.into_iter().map(|(cell, label)| (cell, LABELS[label].to_owned())).collect();
    // Cells the background fills, and no colour claims, are the field's own:
    // greyish ones the lines (white) or the robot tops (black), the rest carpet.
    for (cell, counts) in &votes.cells {
        if counts[5] >= 3 && !drawn.contains_key(cell) && counts[5] > 2 * counts[..5].iter().max().copied().unwrap_or(0)
        {
            let name = match (cell.sat, cell.value) {
                (0..=3, 40..) => "white",
                (0..=3, _) => "black",
                _ => "field_green",
            };
            cal.cells.push((*cell, name.to_owned()));
        }
    }
    cal
}
