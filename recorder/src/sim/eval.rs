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

/// Vision accuracy in one lighting scenario, one blob finder.
#[derive(Debug, Clone, Serialize)]
pub struct VisionFigures {
    /// Lighting scenario.
    pub scenario: String,
    /// Blob finder: adaptive or lookup_table.
    pub mode: String,
    /// Frames processed.
    pub frames: u32,
    /// Visible robots found (any id) within 100 mm, share.
    pub robot_recall: f64,
    /// Of those, share with the right team and id.
    pub id_correct: f64,
    /// Detections with no robot within 100 mm, per frame.
    pub false_robots_per_frame: f64,
    /// Visible balls found within 50 mm, share.
    pub ball_recall: f64,
    /// Median position error of matched robots, millimetres.
    pub median_position_error_mm: f64,
    /// 95th percentile position error, millimetres.
    pub p95_position_error_mm: f64,
    /// Median heading error of matched robots, degrees.
    pub median_heading_error_deg: f64,
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Renders `frames` moments of a match per camera under `scenario` and runs
/// vision over them with `calibration`, in both blob modes, against the truth.
pub fn vision(
    preset: &Preset,
    scenario: super::LightScenario,
    frames: u32,
    calibration: &pipeline::vision::ColourCalibration,
    seed: u64,
) -> Result<Vec<VisionFigures>, RecorderError> {
    use pipeline::vision::{BlobMode, Vision};
    let mut s = Simulation::new(SimConfig::new(preset.clone(), seed));
    let renderer = super::Renderer::new(preset, s.cameras(), scenario, seed);
    let mut vision = Vision::new(calibration, s.cameras().to_vec(), preset.pattern.clone())
        .map_err(|reason| RecorderError::Config { path: "calibration".into(), reason })?;
    let mut sink = Vec::new();
    // Moments spread over a minute of play, each seen by every camera.
    let mut moments = Vec::new();
    for k in 0..frames.div_ceil(s.cameras().len() as u32).max(1) {
        s.run_until(TimeNs::from_millis(3000 + i64::from(k) * 233), &mut sink);
        sink.clear();
        let truth = s.truth();
        for cam in 0..s.cameras().len() {
            moments.push((cam, renderer.render(cam, k, s.now(), &truth), truth.clone()));
        }
    }
    let mut out = Vec::new();
    for mode in [BlobMode::Adaptive, BlobMode::LookupTable] {
        vision.mode = mode;
        let (mut visible, mut recalled, mut right_id, mut false_robots) = (0u32, 0u32, 0u32, 0u32);
        let (mut balls_visible, mut balls_found) = (0u32, 0u32);
        let (mut pos_err, mut heading_err) = (Vec::new(), Vec::new());
        for (cam, frame, truth) in &moments {
            let camera_id = s.cameras()[*cam].camera_id;
            let det = vision
                .process(frame)
                .map_err(|e| RecorderError::Config { path: "vision".into(), reason: e.to_string() })?;
            for r in truth.robots.iter().filter(|r| r.visible_to_cameras.contains(&camera_id)) {
                visible += 1;
                let near = det
                    .robots
                    .iter()
                    .map(|d| (d, (d.x_mm - r.x_mm).hypot(d.y_mm - r.y_mm)))
                    .filter(|(_, e)| *e < 100.0)
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                if let Some((d, e)) = near {
                    recalled += 1;
                    if d.team == r.team && d.robot_id == r.robot_id {
                        right_id += 1;
                        pos_err.push(e);
                        heading_err.push(wrap_angle(d.heading_rad - r.heading_rad).abs().to_degrees());
                    }
                }
            }
            false_robots += det
                .robots
                .iter()
                .filter(|d| !truth.robots.iter().any(|r| (d.x_mm - r.x_mm).hypot(d.y_mm - r.y_mm) < 100.0))
                .count() as u32;
            if truth.ball.visible_to_cameras.contains(&camera_id) {
                balls_visible += 1;
                if det.balls.first().is_some_and(|b| (b.x_mm - truth.ball.x_mm).hypot(b.y_mm - truth.ball.y_mm) < 50.0)
                {
                    balls_found += 1;
                }
            }
        }
        let share = |a: u32, b: u32| if b == 0 { f64::NAN } else { f64::from(a) / f64::from(b) };
        out.push(VisionFigures {
            scenario: scenario.name().into(),
            mode: match mode {
                BlobMode::Adaptive => "adaptive".into(),
                BlobMode::LookupTable => "lookup_table".into(),
            },
            frames: moments.len() as u32,
            robot_recall: share(recalled, visible),
            id_correct: share(right_id, recalled),
            false_robots_per_frame: f64::from(false_robots) / moments.len().max(1) as f64,
            ball_recall: share(balls_found, balls_visible),
            median_position_error_mm: quantile(&mut pos_err, 0.5),
            p95_position_error_mm: quantile(&mut pos_err, 0.95),
            median_heading_error_deg: quantile(&mut heading_err, 0.5),
        });
    }
    Ok(out)
}

/// Timing of one frame size.
#[derive(Debug, Clone, Serialize)]
pub struct VisionTiming {
    /// Frame size.
    pub size_px: (u32, u32),
    /// Frames timed.
    pub frames: usize,
    /// Adaptive blobs, median milliseconds per frame, one thread.
    pub adaptive_median_ms: f64,
    /// Adaptive blobs, 99th percentile.
    pub adaptive_p99_ms: f64,
    /// Lookup-table blobs, median.
    pub lookup_median_ms: f64,
    /// Lookup-table blobs, 99th percentile.
    pub lookup_p99_ms: f64,
    /// Copying the frame once, median: the floor.
    pub copy_median_ms: f64,
    /// The OpenCV baseline's median on the same frames, if it ran.
    pub opencv_median_ms: Option<f64>,
    /// Why it did not run, if it did not.
    pub opencv_note: Option<String>,
}

fn median_p99(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[(v.len() * 99 / 100).min(v.len() - 1)])
}

/// Times vision on `frames` rendered frames at 640×480 and 1920×1080 of
/// `preset`, single thread, and the OpenCV baseline script through `python`.
pub fn vision_bench(
    preset: &Preset,
    frames: usize,
    python: &str,
    dir: &std::path::Path,
) -> Result<Vec<VisionTiming>, RecorderError> {
    use pipeline::vision::{BlobMode, Vision};
    let mut out = Vec::new();
    for scale in [1.0, 3.0] {
        let mut p = preset.clone();
        for c in &mut p.cameras {
            c.width_px = (f64::from(c.width_px) * scale) as u32;
            c.height_px = if scale > 1.0 { 1080 } else { c.height_px };
            c.focal_px *= scale;
        }
        let mut s = Simulation::new(SimConfig::new(p.clone(), 1));
        let renderer = super::Renderer::new(&p, s.cameras(), super::LightScenario::Shadows, 1);
        let calibration =
            super::auto_calibration(preset, &[super::LightScenario::Uniform, super::LightScenario::Shadows], 3, 7);
        let mut vision = Vision::new(&calibration, s.cameras().to_vec(), p.pattern.clone())
            .map_err(|reason| RecorderError::Config { path: "calibration".into(), reason })?;
        let n = if scale > 1.0 { frames.div_ceil(4) } else { frames };
        let mut rendered = Vec::with_capacity(n);
        let mut sink = Vec::new();
        for k in 0..n {
            s.run_until(TimeNs::from_millis(3000 + k as i64 * 97), &mut sink);
            sink.clear();
            rendered.push(renderer.render(k % s.cameras().len(), k as u32, s.now(), &s.truth()));
        }
        let mut time_mode = |mode| -> Result<(f64, f64), RecorderError> {
            vision.mode = mode;
            let mut t = Vec::with_capacity(n);
            for f in &rendered {
                let t0 = Instant::now();
                let d = vision
                    .process(f)
                    .map_err(|e| RecorderError::Config { path: "vision".into(), reason: e.to_string() })?;
                t.push(t0.elapsed().as_secs_f64() * 1e3);
                std::hint::black_box(d);
            }
            Ok(median_p99(t))
        };
        let (adaptive_median_ms, adaptive_p99_ms) = time_mode(BlobMode::Adaptive)?;
        let (lookup_median_ms, lookup_p99_ms) = time_mode(BlobMode::LookupTable)?;
        let copies: Vec<f64> = rendered
            .iter()
            .map(|f| {
                let t0 = Instant::now();
                std::hint::black_box(f.data.clone());
                t0.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        let (copy_median_ms, _) = median_p99(copies);
        let (w, h) = (rendered[0].width_px, rendered[0].height_px);
        // The baseline reads the same frames from a raw file.
        let raw = dir.join(format!("wingers-vision-bench-{w}x{h}.rgb"));
        let bytes: Vec<u8> = rendered.iter().flat_map(|f| f.data.iter().copied()).collect();
        std::fs::write(&raw, &bytes).map_err(|e| RecorderError::io(&raw.display().to_string(), "write", e))?;
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/bench/opencv_baseline.py");
        let run =
            std::process::Command::new(python).arg(script).arg(&raw).arg(w.to_string()).arg(h.to_string()).output();
        std::fs::remove_file(&raw).ok();
        let (opencv_median_ms, opencv_note) = match run {
            Ok(o) if o.status.success() => {
                let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_default();
                (v["median_ms"].as_f64(), None)
            }
            Ok(o) => (
                None,
                Some(format!(
                    "{python} {script} failed: {}",
                    String::from_utf8_lossy(&o.stderr).lines().last().unwrap_or("")
                )),
            ),
            Err(e) => (None, Some(format!("cannot run {python}: {e}"))),
        };
        out.push(VisionTiming {
            size_px: (w, h),
            frames: n,
            adaptive_median_ms,
            adaptive_p99_ms,
            lookup_median_ms,
            lookup_p99_ms,
            copy_median_ms,
            opencv_median_ms,
            opencv_note,
        });
    }
    Ok(out)
}

/// How well one camera calibrates from a rendered frame of dots.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationFigures {
    /// Camera id.
    pub camera_id: u8,
    /// Dots in view.
    pub dots_placed: usize,
    /// Dots found in the frame.
    pub dots_found: usize,
    /// Dots matched to their field position and used.
    pub dots_used: usize,
    /// Root-mean-square reprojection error, pixels.
    pub rms_reprojection_px: f64,
    /// Largest reprojection error, pixels.
    pub max_reprojection_px: f64,
    /// Median distance on the carpet between where the true and the
    /// calibrated camera put a pixel, millimetres.
    pub median_field_error_mm: f64,
    /// The largest such distance over the image, millimetres.
    pub max_field_error_mm: f64,
    /// The same at robot-top height, largest, millimetres.
    pub max_field_error_at_robot_height_mm: f64,
}

/// Calibrates every camera of `preset` from a rendered frame of dots on the
/// carpet and on boxes. The true
/// camera is the preset's mount knocked off by a seeded few centimetres, a
/// degree or two and a few per cent of focal length and distortion; the
/// nominal mount only serves to tell which found dot is which.
pub fn calibration(preset: &Preset, seed: u64) -> Result<Vec<CalibrationFigures>, RecorderError> {
    use nalgebra::Rotation3;
    use pipeline::vision::{find_calibration_dots, tsai_two_heights};
    let mut rng = pipeline::SeededRng::new(seed, 0xCA1B);
    let f = &preset.field;
    let mut out = Vec::new();
    for mount in &preset.cameras {
        let nominal = mount.model();
        let mut truth = nominal.clone();
        truth.position_mm = [
            mount.position_mm[0] + rng.gaussian(40.0),
            mount.position_mm[1] + rng.gaussian(40.0),
            mount.position_mm[2] + rng.gaussian(60.0),
        ];
        let knock = Rotation3::from_euler_angles(rng.gaussian(0.015), rng.gaussian(0.015), rng.gaussian(0.025));
        truth.set_rotation(&(nominal.rotation() * knock.matrix()));
        truth.focal_px *= 1.0 + rng.gaussian(0.02);
        truth.kappa1 += rng.gaussian(0.01);
        // Dots on a 350 mm grid over everything the camera sees, clear of the
        // image edge, and every fourth on a box 150 mm high (a camera looking
        // straight down needs points at two heights to tell focal length from height).
        let mut dots = Vec::new();
        let (xr, yr) = (f.half_length_mm() + f.boundary_mm, f.half_width_mm() + f.boundary_mm);
        let mut x = -xr;
        while x <= xr {
            let mut y = -yr;
            while y <= yr {
                let cell = ((x + xr) / 350.0).round() as i64 + ((y + yr) / 350.0).round() as i64 * 2;
                let z = if cell.rem_euclid(4) == 0 { 150.0 } else { 0.0 };
                if truth.project([x, y, z]).is_some_and(|(u, v)| {
                    u > 25.0
                        && v > 25.0
                        && u < f64::from(truth.width_px) - 25.0
                        && v < f64::from(truth.height_px) - 25.0
                }) {
                    dots.push([x, y, z]);
                }
                y += 350.0;
            }
            x += 350.0;
        }
        let frame = super::render_calibration(preset, &truth, &dots, seed);
        // A dot's expected image area below the camera, and generous bounds around it.
        let dot_px = truth.focal_px * super::CALIBRATION_DOT_RADIUS_MM / truth.position_mm[2];
        let dot_area = std::f64::consts::PI * dot_px * dot_px;
        let found = find_calibration_dots(
            &frame.data,
            frame.width_px as usize,
            (dot_area * 0.3) as usize,
            (dot_area * 3.0) as usize,
        );
        // Which dot is which: the nominal mount's guess, corrected by an affine
        // fit to the dots matched so far, matched again within a tighter radius
        // each round; each found dot is used once.
        let guesses: Vec<Option<(f64, f64)>> = dots.iter().map(|d| nominal.project(*d)).collect();
        let mut affine = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let (mut field_pts, mut image_pts) = (Vec::new(), Vec::new());
        for radius_px in [40.0, 15.0, 6.0] {
            let mut used = vec![false; found.len()];
            let mut pairs = Vec::new();
            field_pts.clear();
            image_pts.clear();
            for (d, g) in dots.iter().zip(&guesses) {
                let Some(g) = g else { continue };
                let at = (affine[0] * g.0 + affine[1] * g.1 + affine[2], affine[3] * g.0 + affine[4] * g.1 + affine[5]);
                let best = found
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| !used[*i])
                    .map(|(i, p)| (i, (p.0 - at.0).hypot(p.1 - at.1)))
                    .filter(|(_, e)| *e < radius_px)
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                if let Some((i, _)) = best {
                    used[i] = true;
                    field_pts.push(*d);
                    image_pts.push(found[i]);
                    pairs.push((*g, found[i]));
                }
            }
            if pairs.len() >= 6 {
                // Least squares for found ≈ A · guess + b, one row of A at a time.
                let m = nalgebra::DMatrix::from_fn(pairs.len(), 3, |i, c| [pairs[i].0.0, pairs[i].0.1, 1.0][c]);
                let svd = m.svd(true, true);
                for (row, pick) in [(0usize, 0usize), (1, 1)] {
                    let rhs = nalgebra::DVector::from_iterator(
                        pairs.len(),
                        pairs.iter().map(|p| if pick == 0 { p.1.0 } else { p.1.1 }),
                    );
                    if let Ok(sol) = svd.solve(&rhs, 1e-12) {
                        affine[row * 3] = sol[0];
                        affine[row * 3 + 1] = sol[1];
                        affine[row * 3 + 2] = sol[2];
                    }
                }
            }
        }
        let cal = tsai_two_heights(truth.camera_id, (truth.width_px, truth.height_px), &field_pts, &image_pts)
            .map_err(|reason| RecorderError::Config { path: format!("camera {}", truth.camera_id), reason })?;
        let mut errors = Vec::new();
        let mut worst_top: f64 = 0.0;
        for gy in 0..=12 {
            for gx in 0..=16 {
                let px = (
                    f64::from(truth.width_px) * f64::from(gx) / 16.0,
                    f64::from(truth.height_px) * f64::from(gy) / 12.0,
                );
                if let (Some(a), Some(b)) = (truth.unproject(px, 0.0), cal.model.unproject(px, 0.0)) {
                    errors.push((a[0] - b[0]).hypot(a[1] - b[1]));
                }
                if let (Some(a), Some(b)) = (truth.unproject(px, 150.0), cal.model.unproject(px, 150.0)) {
                    worst_top = worst_top.max((a[0] - b[0]).hypot(a[1] - b[1]));
                }
            }
        }
        let max_field = errors.iter().copied().fold(0.0, f64::max);
        out.push(CalibrationFigures {
            camera_id: truth.camera_id,
            dots_placed: dots.len(),
            dots_found: found.len(),
            dots_used: field_pts.len(),
            rms_reprojection_px: cal.rms_px,
            max_reprojection_px: cal.max_px,
            median_field_error_mm: quantile(&mut errors, 0.5),
            max_field_error_mm: max_field,
            max_field_error_at_robot_height_mm: worst_top,
        });
    }
    Ok(out)
}
