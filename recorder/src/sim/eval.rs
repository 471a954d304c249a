//! Figures of the simulator itself: what the firmware's stability control
//! buys (`wingers eval drift`) and how fast the simulator runs (`wingers
//! bench sim`).

use super::{DriveCommand, Preset, SimConfig, Simulation, TeamControl, V2, wrap_angle};
use crate::RecorderError;
use pipeline::{Team, TimeNs};
use serde::Serialize;
use std::time::Instant;

/// Seconds of straight driving before drift is measured.
pub const WARM_UP_S: f64 = 1.0;

/// Drift of robots told to drive straight.
#[derive(Debug, Clone, Serialize)]
pub struct DriftFigures {
    /// Robots × seeds measured.
    pub runs: u32,
    /// Commanded speed, mm/s.
    pub speed_mm_per_s: f64,
    /// Time driven, s.
    pub seconds: f64,
    /// Mean absolute heading change, degrees.
    pub heading_drift_deg: f64,
    /// Mean sideways distance from the straight line, millimetres.
    pub path_drift_mm: f64,
}

/// Every robot of `preset` drives straight ahead at `speed_mm_per_s` for
/// `seconds` on parallel lanes (at most 500 mm apart), over `seeds` seeds
/// (each seed gives the wheels a different imbalance), with the stability
/// control on or off. A run that does not fit on the field is refused.
pub fn drift(
    preset: &Preset,
    stability: bool,
    seeds: u64,
    speed_mm_per_s: f64,
    seconds: f64,
) -> Result<DriftFigures, RecorderError> {
    let f = &preset.field;
    let radius = preset.robot.radius_mm;
    let lanes = 2.0 * f64::from(preset.robots_per_team);
    // Lanes across the whole field inside the walls, at most 500 mm apart, wide enough that drift cannot make them touch.
    let usable_mm = 2.0 * (f.half_width_mm() + f.boundary_mm - radius - 50.0);
    let lane_mm = (usable_mm / (lanes - 1.0).max(1.0)).min(500.0);
    let start_x = -f.half_length_mm() + 300.0;
    let run_mm = speed_mm_per_s * (seconds + WARM_UP_S)
        + 0.5 * speed_mm_per_s * speed_mm_per_s / preset.robot.max_accel_mm_per_s2;
    if lane_mm < 3.0 * radius || start_x + run_mm > f.half_length_mm() + f.boundary_mm - radius - 100.0 {
        return Err(RecorderError::Config {
            path: preset.name.clone(),
            reason: format!(
                "{:.0} mm/s for {seconds} s needs {run_mm:.0} mm of straight run on {lanes} lanes; the field is too small: lower the speed or the time",
                speed_mm_per_s
            ),
        });
    }
    let (mut heading, mut path, mut n) = (0.0, 0.0, 0u32);
    for seed in 0..seeds {
        let mut config = SimConfig::new(preset.clone(), seed);
        config.blue = TeamControl::External;
        config.yellow = TeamControl::External;
        config.stability = stability;
        config.radio_loss = 0.0;
        config.vision = None;
        let mut s = Simulation::new(config);
        for (i, r) in s.physics.robots.iter_mut().enumerate() {
            r.pos = V2::new(start_x, (i as f64 - (lanes - 1.0) / 2.0) * lane_mm);
            r.heading_rad = 0.0;
        }
        let robots: Vec<(Team, u8)> = s.physics.robots.iter().map(|r| (r.team, r.robot_id)).collect();
        let mut out = Vec::new();
        let mut drive = |s: &mut Simulation, for_s: f64| {
            let ticks = (for_s / super::COMMAND_INTERVAL.as_secs_f64()).round() as u32;
            for _ in 0..ticks {
                for &(team, id) in &robots {
                    s.send(team, id, DriveCommand { forward_mm_per_s: speed_mm_per_s, ..Default::default() });
                }
                let until = s.now() + super::COMMAND_INTERVAL;
                s.run_until(until, &mut out);
            }
        };
        // The firmware learns its wheels' slip on straight runs, as it would
        // have done in the minutes before; measure once it has had a second of it.
        drive(&mut s, WARM_UP_S);
        let start: Vec<(V2, f64)> = s.physics.robots.iter().map(|r| (r.pos, r.heading_rad)).collect();
        drive(&mut s, seconds);
        for (r, (p0, h0)) in s.physics.robots.iter().zip(&start) {
            heading += wrap_angle(r.heading_rad - h0).abs();
            // Sideways from the line the robot was on, along the way it was facing.
            path += (r.pos - *p0).cross(V2::from_angle(*h0)).abs();
            n += 1;
        }
    }
    Ok(DriftFigures {
        runs: n,
        speed_mm_per_s,
        seconds,
        heading_drift_deg: heading / f64::from(n.max(1)) * 180.0 / std::f64::consts::PI,
        path_drift_mm: path / f64::from(n.max(1)),
    })
}

/// How fast the simulator runs, on this thread.
#[derive(Debug, Clone, Serialize)]
pub struct SimBench {
    /// Robots on the field.
    pub robots: usize,
    /// Physics and firmware only, simulated seconds per wall second.
    pub physics_x_real_time: f64,
    /// A whole detection-level match (two halves), wall seconds.
    pub match_wall_s: f64,
    /// Its simulated length, seconds.
    pub match_sim_s: f64,
    /// Messages it produced.
    pub match_messages: usize,
    /// Final score, blue : yellow.
    pub score: (u32, u32),
    /// Rendering one frame of the preset's first camera, median milliseconds.
    pub render_ms_median: f64,
    /// Its 99th percentile, milliseconds.
    pub render_ms_p99: f64,
    /// Frame size rendered.
    pub render_size_px: (u32, u32),
}

/// Measures physics speed over `physics_s` simulated seconds and one full
/// detection-level match on `preset`.
pub fn bench(preset: &Preset, physics_s: f64, seed: u64) -> Result<SimBench, RecorderError> {
    let mut config = SimConfig::new(preset.clone(), seed);
    config.vision = None;
    let mut s = Simulation::new(config);
    let mut out = Vec::new();
    let start = Instant::now();
    s.run_until(TimeNs((physics_s * 1e9) as i64), &mut out);
    let physics_x_real_time = s.now().as_secs_f64() / start.elapsed().as_secs_f64();
    let robots = s.physics.robots.len();

    let mut s = Simulation::new(SimConfig::new(preset.clone(), seed));
    let mut out = Vec::new();
    let start = Instant::now();
    s.run_until(TimeNs::from_secs(100_000), &mut out);
    let match_wall_s = start.elapsed().as_secs_f64();

    // Rendering: the moving-shadow scenario (the dearest light), frames of a match in play.
    let mut play = Simulation::new(SimConfig::new(preset.clone(), seed));
    let renderer = super::Renderer::new(preset, play.cameras(), super::LightScenario::Shadows, seed);
    let mut times_ms = Vec::new();
    let mut sink = Vec::new();
    for k in 0..300u32 {
        play.run_until(TimeNs::from_millis(5000 + i64::from(k) * 17), &mut sink);
        sink.clear();
        let truth = play.truth();
        let t0 = Instant::now();
        let frame = renderer.render(0, k, play.now(), &truth);
        times_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(frame);
    }
    times_ms.sort_by(f64::total_cmp);
    let cam = &play.cameras()[0];
    Ok(SimBench {
        render_ms_median: times_ms[times_ms.len() / 2],
        render_ms_p99: times_ms[times_ms.len() * 99 / 100],
        render_size_px: (cam.width_px, cam.height_px),
        robots,
        physics_x_real_time,
        match_wall_s,
        match_sim_s: s.now().as_secs_f64(),
        match_messages: out.len(),
        score: (s.referee.score_blue, s.referee.score_yellow),
    })
}
