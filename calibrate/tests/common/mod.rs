//! A simulator frame under `lights-off` and where its coloured spots are,
//! as a person would see them on the screen.

#![allow(dead_code)]

use calibrate::{FrameSource, Session};
use pipeline::{CameraFrame, SimTruth, Team, TimeNs};
use recorder::sim::{LightScenario, Preset, Renderer, SimConfig, Simulation};

/// Camera 0 of the small field at 4 s of seed 1, in the middle of the light's
/// outage: the right of the picture lies in the dark.
pub fn lights_off_frame() -> (CameraFrame, Preset, SimTruth) {
    let preset = Preset::load("small-2005").unwrap();
    let mut sim = Simulation::new(SimConfig::new(preset.clone(), 1));
    let mut sink = Vec::new();
    sim.run_until(TimeNs::from_millis(4000), &mut sink);
    let renderer = Renderer::new(&preset, sim.cameras(), LightScenario::LightsOff, 1);
    let truth = sim.truth();
    let frame = renderer.render(0, 0, sim.now(), &truth);
    (frame, preset, truth)
}

/// A session over that frame with nothing drawn.
pub fn empty_session() -> (Session, Preset, SimTruth) {
    let (frame, preset, truth) = lights_off_frame();
    let source = FrameSource { description: "lights-off test frame".into(), preset: preset.clone() };
    let session = Session::new(frame, source, Session::empty_calibration(), None).unwrap();
    (session, preset, truth)
}

/// Image points of the colours a person clicks on: team dots by team,
/// pink and green markers, and the ball, of everything camera 0 sees.
pub struct Spots {
    /// Blue team dots.
    pub blue: Vec<(f64, f64)>,
    /// Yellow team dots.
    pub yellow: Vec<(f64, f64)>,
    /// Pink markers.
    pub pink: Vec<(f64, f64)>,
    /// Green markers.
    pub green: Vec<(f64, f64)>,
    /// The ball.
    pub orange: Vec<(f64, f64)>,
    /// Plain carpet, lit and in the dark, next to the robots.
    pub carpet: Vec<(f64, f64)>,
}

/// Where the spots are (from the simulator's truth, as a person sees them).
pub fn spots(preset: &Preset, truth: &SimTruth) -> Spots {
    let cam = preset.cameras[0].model();
    let z = preset.robot.height_mm;
    let layout = &preset.pattern;
    let inside = |p: (f64, f64)| p.0 >= 2.0 && p.1 >= 2.0 && p.0 < 638.0 && p.1 < 478.0;
    let mut s = Spots { blue: vec![], yellow: vec![], pink: vec![], green: vec![], orange: vec![], carpet: vec![] };
    for r in truth.robots.iter().filter(|r| r.visible_to_cameras.contains(&0)) {
        let Some(c) = cam.project([r.x_mm, r.y_mm, z]).filter(|p| inside(*p)) else { continue };
        if r.team == Team::Blue {
            s.blue.push(c)
        } else {
            s.yellow.push(c)
        }
        let pink = layout.pink[usize::from(r.robot_id)];
        for (m, is_pink) in layout.markers.iter().zip(pink) {
            let a = r.heading_rad + m.angle_rad;
            let at = [r.x_mm + m.distance_mm * a.cos(), r.y_mm + m.distance_mm * a.sin(), z];
            if let Some(p) = cam.project(at).filter(|p| inside(*p)) {
                if is_pink { s.pink.push(p) } else { s.green.push(p) }
            }
        }
        for side in [-1.0, 1.0] {
            let out = [r.x_mm + side * (preset.robot.radius_mm + 80.0), r.y_mm, 0.0];
            if let Some(p) = cam.project(out).filter(|p| inside(*p)) {
                s.carpet.push(p);
            }
        }
    }
    let b = &truth.ball;
    if let Some(p) = cam.project([b.x_mm, b.y_mm, b.z_mm.max(preset.ball.radius_mm)]).filter(|p| inside(*p)) {
        s.orange.push(p);
    }
    s
}

/// Robots of the truth that camera 0 sees whole, as (team, id, x, y).
pub fn robots_in_view(preset: &Preset, truth: &SimTruth) -> Vec<(Team, u8, f64, f64)> {
    let cam = preset.cameras[0].model();
    let margin = 25.0;
    truth
        .robots
        .iter()
        .filter(|r| {
            cam.project([r.x_mm, r.y_mm, preset.robot.height_mm])
                .is_some_and(|p| p.0 > margin && p.1 > margin && p.0 < 640.0 - margin && p.1 < 480.0 - margin)
        })
        .map(|r| (r.team, r.robot_id, r.x_mm, r.y_mm))
        .collect()
}
