//! The tracker and world model driven by synthetic detection frames.

use super::*;
use crate::{BallDetection, RobotCommand, RobotDetection, SeededRng, tracking};

const FRAME_NS: i64 = 16_666_667;

fn robot(team: Team, robot_id: u8, x_mm: f64, y_mm: f64, heading_rad: f64) -> RobotDetection {
    RobotDetection { team, robot_id, x_mm, y_mm, heading_rad, confidence: 1.0, image_x_px: 0.0, image_y_px: 0.0 }
}

fn ball(x_mm: f64, y_mm: f64) -> BallDetection {
    BallDetection { x_mm, y_mm, confidence: 1.0, area_px: 0, image_x_px: 0.0, image_y_px: 0.0 }
}

fn frame(camera_id: u8, k: u32, robots: Vec<RobotDetection>, balls: Vec<BallDetection>) -> Detections {
    Detections { camera_id, frame_seq: k, capture_ns: TimeNs(i64::from(k) * FRAME_NS), blobs: vec![], robots, balls }
}

fn world() -> WorldModel {
    WorldModel::new(WorldConfig::new(Team::Blue, FieldGeometry::small_2005()))
}

/// A robot is born after a few frames, and dies after the timeout without detections.
#[test]
fn birth_needs_consistent_frames_and_death_follows_silence() {
    let mut w = world();
    for k in 0..2 {
        w.on_detections(&frame(0, k, vec![robot(Team::Yellow, 2, 0.0, 0.0, 0.0)], vec![]));
    }
    assert!(w.predict(TimeNs(2 * FRAME_NS)).robots.is_empty());
    w.on_detections(&frame(0, 2, vec![robot(Team::Yellow, 2, 0.0, 0.0, 0.0)], vec![]));
    assert_eq!(w.predict(TimeNs(3 * FRAME_NS)).robots.len(), 1);
    // Frames keep coming without the robot: after a second it is gone.
    for k in 3..80 {
        w.on_detections(&frame(0, k, vec![], vec![]));
    }
    assert!(w.predict(TimeNs(80 * FRAME_NS)).robots.is_empty());
    assert_eq!((w.counters().births, w.counters().deaths), (1, 1));
}

/// NaN, infinite and absurd detections are counted and never reach a filter.
#[test]
fn nan_and_absurd_detections_are_refused() {
    let mut w = world();
    for k in 0..10 {
        w.on_detections(&frame(0, k, vec![robot(Team::Blue, 1, 500.0, 0.0, 0.0)], vec![ball(0.0, 0.0)]));
    }
    let bad = vec![
        robot(Team::Blue, 1, f64::NAN, 0.0, 0.0),
        robot(Team::Blue, 2, 0.0, f64::INFINITY, 0.0),
        robot(Team::Blue, 3, 1e9, 0.0, 0.0),
        robot(Team::Blue, 40, 0.0, 0.0, 0.0),
        robot(Team::Yellow, 1, 0.0, 0.0, f64::NAN),
    ];
    w.on_detections(&frame(0, 10, bad, vec![ball(f64::NAN, 0.0), ball(-1e12, 0.0)]));
    let c = w.counters();
    assert_eq!((c.non_finite, c.absurd), (4, 3), "{c:?}");
    let s = w.predict(TimeNs(12 * FRAME_NS));
    let r = &s.robots[0];
    assert!((r.x_mm - 500.0).abs() < 1.0 && r.position_sigma_mm.is_finite(), "{r:?}");
    assert!(s.ball.is_some_and(|b| b.x_mm.abs() < 1.0));
}

/// A frame delivered twice is used once; a frame older than the camera's last is dropped.
#[test]
fn duplicate_and_out_of_order_frames_are_ignored() {
    let mut w = world();
    for k in 0..10 {
        let f = frame(0, k, vec![robot(Team::Blue, 1, 10.0 * f64::from(k), 0.0, 0.0)], vec![]);
        w.on_detections(&f);
        w.on_detections(&f);
    }
    // Frame 4 again but with another number, and far off: older than frame 9, so dropped.
    let mut late = frame(0, 4, vec![robot(Team::Blue, 1, 900.0, 0.0, 0.0)], vec![]);
    late.frame_seq = 1000;
    w.on_detections(&late);
    let c = w.counters().clone();
    assert_eq!((c.duplicate_frames, c.out_of_order_frames, c.outliers), (10, 1, 0), "{c:?}");
    let r = &w.predict(TimeNs(9 * FRAME_NS)).robots[0];
    assert!((r.x_mm - 90.0).abs() < 2.0, "{r:?}");
}

/// Another camera's frame that arrives after a newer one is carried forward along the track and used;
/// one too old is dropped and counted.
#[test]
fn slightly_late_frames_from_another_camera_are_used() {
    let mut w = world();
    for k in 0..20u32 {
        let x = 12.0 * f64::from(k);
        w.on_detections(&frame(0, k, vec![robot(Team::Blue, 1, x, 0.0, 0.0)], vec![]));
    }
    // Camera 1 sees it at frame 18's time, delivered after frame 19.
    let mut late = frame(1, 18, vec![robot(Team::Blue, 1, 12.0 * 18.0, 0.0, 0.0)], vec![]);
    w.on_detections(&late);
    late.frame_seq = 2;
    late.capture_ns = TimeNs(2 * FRAME_NS);
    w.on_detections(&late);
    let c = w.counters();
    assert_eq!((c.reordered_detections, c.late_detections, c.outliers), (1, 0, 0), "{c:?}");
    // Camera 1's order is its own: frame 2 is older than its frame 18.
    assert_eq!(c.out_of_order_frames, 1);
    let r = &w.predict(TimeNs(19 * FRAME_NS)).robots[0];
    assert!((r.x_mm - 12.0 * 19.0).abs() < 1.0 && (r.vx_mm_per_s - 720.0).abs() < 30.0, "{r:?}");
}

/// The filtered velocity of a robot at constant velocity converges, and the prediction to now
/// extrapolates it.
#[test]
fn filter_converges_and_predicts_constant_velocity() {
    let mut w = world();
    let mut rng = SeededRng::new(5, 1);
    for k in 0..120u32 {
        let t = f64::from(k) * FRAME_NS as f64 * 1e-9;
        let (x, y) = (-1000.0 + 800.0 * t, 300.0 - 400.0 * t);
        let r = robot(Team::Yellow, 4, x + rng.gaussian(1.3), y + rng.gaussian(1.3), 1.0 + rng.gaussian(0.01));
        w.on_detections(&frame(0, k, vec![r], vec![]));
    }
    let now = TimeNs(119 * FRAME_NS + 40_000_000);
    let t = now.as_secs_f64();
    let r = &w.predict(now).robots[0];
    assert!((r.vx_mm_per_s - 800.0).abs() < 80.0 && (r.vy_mm_per_s + 400.0).abs() < 80.0, "{r:?}");
    assert!((r.x_mm - (-1000.0 + 800.0 * t)).abs() < 5.0 && (r.y_mm - (300.0 - 400.0 * t)).abs() < 5.0, "{r:?}");
    assert!((r.heading_rad - 1.0).abs() < 0.05 && r.age_ns == TimeNs::from_millis(40));
}

/// A heading turning through ±π is tracked continuously.
#[test]
fn heading_wraps_at_pi() {
    let mut w = world();
    for k in 0..90u32 {
        let h = tracking::wrap_angle(2.5 + 3.0 * f64::from(k) * FRAME_NS as f64 * 1e-9);
        w.on_detections(&frame(0, k, vec![robot(Team::Yellow, 0, 0.0, 0.0, h)], vec![]));
    }
    let r = &w.predict(TimeNs(89 * FRAME_NS)).robots[0];
    let truth = tracking::wrap_angle(2.5 + 3.0 * 89.0 * FRAME_NS as f64 * 1e-9);
    assert!(tracking::wrap_angle(r.heading_rad - truth).abs() < 0.02 && (r.omega_rad_per_s - 3.0).abs() < 0.2, "{r:?}");
    assert_eq!(w.counters().outliers, 0);
}

/// A robot crossing from camera 0 to camera 1, whose detections sit 12 mm apart, does not jump at the seam
/// once the offset is learned from the overlap.
#[test]
fn seam_crossing_with_camera_offset_has_no_jump() {
    let mut w = world();
    let offset = [8.0, -9.0];
    let seen = |cam: u8, x: f64| if cam == 0 { x < 300.0 } else { x > -300.0 };
    // A robot parked in the overlap teaches the offset while robot 1 drives across at 1 m/s.
    let (mut k, mut worst, mut last_err): (u32, f64, Option<(f64, f64)>) = (0, 0.0, None);
    let mut rng = SeededRng::new(9, 2);
    for step in 0..400u32 {
        let t = f64::from(step) * FRAME_NS as f64 * 1e-9 / 2.0;
        let x1 = -1500.0 + 1000.0 * t;
        for cam in [0u8, 1] {
            if step % 2 != u32::from(cam) {
                continue;
            }
            let shift = if cam == 1 { offset } else { [0.0, 0.0] };
            let mut robots =
                vec![robot(Team::Blue, 0, 50.0 + shift[0] + rng.gaussian(1.3), shift[1] + rng.gaussian(1.3), 0.0)];
            if seen(cam, x1) {
                robots.push(robot(
                    Team::Blue,
                    1,
                    x1 + shift[0] + rng.gaussian(1.3),
                    500.0 + shift[1] + rng.gaussian(1.3),
                    0.0,
                ));
            }
            let mut d = frame(cam, k, robots, vec![]);
            d.capture_ns = TimeNs((t * 1e9) as i64);
            k += 1;
            w.on_detections(&d);
        }
        let est = w.estimate();
        if let Some(r) = est.robots.iter().find(|r| r.robot_id == 1) {
            let tr = w.tracker().robots().find(|r| r.robot_id == 1).map_or(0.0, |r| r.time_ns().as_secs_f64());
            let truth = -1500.0 + 1000.0 * tr;
            let err = (r.x_mm - truth - offset[0] / 2.0, r.y_mm - 500.0 - offset[1] / 2.0);
            if let Some(prev) = last_err
                && t > 0.5
            {
                worst = worst.max(libm::hypot(err.0 - prev.0, err.1 - prev.1));
            }
            last_err = Some(err);
        }
    }
    let learned: Vec<(u8, [f64; 2])> = w.tracker().camera_offsets_mm().collect();
    let diff = [learned[1].1[0] - learned[0].1[0], learned[1].1[1] - learned[0].1[1]];
    assert!((diff[0] - offset[0]).abs() < 1.5 && (diff[1] - offset[1]).abs() < 1.5, "{learned:?}");
    assert!(worst <= 5.0, "largest step of the error {worst:.2} mm");
}

/// Cameras with no offset are learned to have none: a robot that starts, stops and turns back in the
/// overlap of cameras 0 and 1 (its filter lagging each change) while another stands where cameras 2
/// and 3 overlap teaches no offset between the pairs.
#[test]
fn cameras_without_an_offset_learn_none() {
    let mut w = world();
    let mut rng = SeededRng::new(4, 7);
    let (mut x, mut vx, mut k, mut worst) = (0.0f64, 0.0f64, 0u32, 0.0f64);
    for step in 0..1200u32 {
        let dt = FRAME_NS as f64 * 1e-9;
        // Half a second of each: standing, 780 mm/s one way (reached at 8 m/s²), the other way.
        vx = match (step / 30) % 4 {
            0 | 2 => 0.0,
            1 => (vx + 8000.0 * dt).min(780.0),
            _ => (vx - 8000.0 * dt).max(-780.0),
        };
        x += vx * dt;
        for cam in [0u8, 1, 2, 3] {
            let (id, at) = if cam < 2 { (0, x - 1000.0) } else { (1, 1000.0) };
            let robots = vec![robot(Team::Blue, id, at + rng.gaussian(1.3), 200.0 + rng.gaussian(1.3), 0.0)];
            let mut d = frame(cam, k, robots, vec![]);
            d.capture_ns = TimeNs(i64::from(step) * FRAME_NS);
            k += 1;
            w.on_detections(&d);
        }
        // After the first two seconds, when the first samples' average has given way to the slow rate.
        for (_, o) in w.tracker().camera_offsets_mm().filter(|_| step >= 120) {
            worst = worst.max(libm::hypot(o[0], o[1]));
        }
    }
    assert!(
        worst < 0.4,
        "largest offset learned {worst:.2} mm: {:?}",
        w.tracker().camera_offsets_mm().collect::<Vec<_>>()
    );
}

/// A rolling ball is predicted to slow down at the rolling deceleration, not glide on.
#[test]
fn rolling_ball_prediction_decelerates() {
    let mut w = world();
    let decel = 350.0;
    let at = |t: f64| (-1500.0 + 2000.0 * t - 0.5 * decel * t * t, 0.0);
    for k in 0..60u32 {
        let (x, y) = at(f64::from(k) * FRAME_NS as f64 * 1e-9);
        w.on_detections(&frame(0, k, vec![], vec![ball(x, y)]));
    }
    let now = TimeNs(59 * FRAME_NS + 500_000_000);
    let b = w.predict(now).ball.unwrap();
    let (x, _) = at(now.as_secs_f64());
    let speed = 2000.0 - decel * now.as_secs_f64();
    assert!((b.vx_mm_per_s - speed).abs() < 25.0, "{b:?} vs {speed}");
    assert!((b.x_mm - x).abs() < 15.0, "{} vs {x}", b.x_mm);
}

/// A kicked ball slides until it has lost 2/7 of its speed, then rolls: the tracker tells when it
/// turns to rolling within a few frames, though its speed trails the kick, and the prediction of the
/// rolling ball to a live latency ahead stays within a few millimetres.
#[test]
fn a_kicked_ball_is_seen_to_turn_to_rolling() {
    let mut w = world();
    let (slide, roll) = (3400.0, 350.0);
    let (kick_speed, kick_s) = (4000.0, 0.25);
    let roll_from_s = kick_s + kick_speed * 2.0 / 7.0 / slide;
    // Along x from -2000 mm: at rest, then kicked, sliding, rolling.
    let at = |t: f64| -> f64 {
        let slid_s = (t - kick_s).clamp(0.0, roll_from_s - kick_s);
        let rolled_s = (t - roll_from_s).max(0.0);
        let roll_speed = kick_speed - slide * slid_s;
        -2000.0 + kick_speed * slid_s - 0.5 * slide * slid_s * slid_s + roll_speed * rolled_s
            - 0.5 * roll * rolled_s * rolled_s
    };
    let mut rolling_seen_s = None;
    let mut worst_mm: f64 = 0.0;
    for k in 0..60u32 {
        let t = f64::from(k) * FRAME_NS as f64 * 1e-9;
        w.on_detections(&frame(0, k, vec![], vec![ball(at(t), 0.0)]));
        let Some(b) = w.tracker().ball() else { continue };
        if t > roll_from_s && b.sliding_above_mm_per_s.is_none() && rolling_seen_s.is_none() {
            rolling_seen_s = Some(t);
        }
        // Rolling for a few frames: predicted 45 ms ahead.
        if t > roll_from_s + 0.1 {
            let now = TimeNs(i64::from(k) * FRAME_NS + 45_000_000);
            let predicted = w.predict(now).ball.unwrap();
            worst_mm = worst_mm.max((predicted.x_mm - at(now.as_secs_f64())).abs());
        }
    }
    let seen = rolling_seen_s.expect("the ball is never counted rolling");
    assert!(seen - roll_from_s < 0.05, "rolling from {roll_from_s:.3} s, counted so from {seen:.3} s");
    assert!(worst_mm < 3.0, "rolling ball predicted {worst_mm:.2} mm off");
}

/// A ball rolling into a wall is predicted back off it, slower.
#[test]
fn ball_bounces_off_the_wall() {
    let mut w = world();
    let f = FieldGeometry::small_2005();
    let wall = f.half_width_mm() + f.boundary_mm - 21.5;
    for k in 0..30u32 {
        let y = wall - 400.0 + 1500.0 * f64::from(k) * FRAME_NS as f64 * 1e-9;
        w.on_detections(&frame(0, k, vec![], vec![ball(0.0, y)]));
    }
    let b = w.predict(TimeNs(29 * FRAME_NS + 300_000_000)).ball.unwrap();
    assert!(b.vy_mm_per_s < -500.0 && b.vy_mm_per_s > -1000.0 && b.y_mm < wall, "{b:?}");
}

/// A ball rolling into a standing robot bounces back.
#[test]
fn ball_bounces_off_a_robot() {
    let mut w = world();
    for k in 0..30u32 {
        let x = -800.0 + 1500.0 * f64::from(k) * FRAME_NS as f64 * 1e-9;
        w.on_detections(&frame(0, k, vec![robot(Team::Yellow, 0, 0.0, 0.0, 0.0)], vec![ball(x, 0.0)]));
    }
    let b = w.predict(TimeNs(29 * FRAME_NS + 400_000_000)).ball.unwrap();
    assert!(b.vx_mm_per_s < 0.0 && b.x_mm < -100.0, "{b:?}");
}

/// Our robot's prediction follows the commands it was sent after its last detection; an opponent's does not.
#[test]
fn commands_drive_our_robots_prediction() {
    let mut w = world();
    for k in 0..30u32 {
        let robots =
            vec![robot(Team::Blue, 1, 0.0, 0.0, std::f64::consts::FRAC_PI_2), robot(Team::Yellow, 1, 500.0, 0.0, 0.0)];
        w.on_detections(&frame(0, k, robots, vec![]));
    }
    let last = TimeNs(29 * FRAME_NS);
    let command = |robot_id| RobotCommand {
        robot_id,
        forward_mm_per_s: 1500.0,
        left_mm_per_s: 0.0,
        omega_rad_per_s: 0.0,
        kick_mm_per_s: 0.0,
        dribble: false,
        path: vec![],
    };
    w.on_commands(&RobotCommands { now_ns: last, commands: vec![command(1)] });
    let s = w.predict(last + TimeNs::from_millis(100));
    let (ours, theirs) = (&s.robots[0], &s.robots[1]);
    // Facing +y, forward is +y; 3 m/s² for 0.1 s gives 300 mm/s and 15 mm.
    assert!((ours.vy_mm_per_s - 300.0).abs() < 5.0 && (ours.y_mm - 15.0).abs() < 1.0, "{ours:?}");
    assert!(ours.x_mm.abs() < 0.5);
    assert!(theirs.vx_mm_per_s.abs() < 5.0 && (theirs.x_mm - 500.0).abs() < 1.0, "{theirs:?}");
    // After the link timeout the robot is told nothing and brakes.
    let later = w.predict(last + TimeNs::from_millis(600));
    assert!(later.robots[0].vy_mm_per_s.abs() < 1.0, "{:?}", later.robots[0]);
}

/// Our robot's filters take the commands it was sent as the control input of their prediction:
/// through a start, a cruise and a stop, the filtered track keeps closer to the truth than the same
/// tracker told nothing, and still follows a robot that does not do as told (held against a wall).
#[test]
fn commands_are_the_control_input_of_our_robots_filters() {
    let (mut told, mut blind) = (world(), world());
    let mut rng = SeededRng::new(7, 0x7E57);
    let command = |forward_mm_per_s| RobotCommands {
        now_ns: TimeNs::ZERO,
        commands: vec![RobotCommand {
            robot_id: 2,
            forward_mm_per_s,
            left_mm_per_s: 0.0,
            omega_rad_per_s: 0.0,
            kick_mm_per_s: 0.0,
            dribble: false,
            path: vec![],
        }],
    };
    // Facing +y. Still for a second, then told 1.5 m/s (reached under 3 m/s²) for a second, then told to stop;
    // from 3.5 s on it is told to go again but held where it is.
    let (mut y_mm, mut v_mm_per_s) = (0.0f64, 0.0f64);
    let (mut sq_told, mut sq_blind, mut n) = (0.0, 0.0, 0u32);
    let mut held_err_mm: f64 = 0.0;
    for ms in 0..4500i64 {
        let t = TimeNs::from_millis(ms);
        if ms % 33 == 0 {
            let forward = if (1000..2000).contains(&ms) || ms >= 3500 { 1500.0 } else { 0.0 };
            let c = RobotCommands { now_ns: t, ..command(forward) };
            told.on_commands(&c);
        }
        let target: f64 = if (1000..2000).contains(&ms) { 1500.0 } else { 0.0 };
        v_mm_per_s += (target - v_mm_per_s).clamp(-3.0, 3.0);
        y_mm += v_mm_per_s * 1e-3;
        if ms % 16 != 0 {
            continue;
        }
        let k = (ms / 16) as u32;
        let d = robot(Team::Blue, 2, rng.gaussian(1.3), y_mm + rng.gaussian(1.3), std::f64::consts::FRAC_PI_2);
        let f = Detections { camera_id: 0, frame_seq: k, capture_ns: t, blobs: vec![], robots: vec![d], balls: vec![] };
        told.on_detections(&f);
        blind.on_detections(&f);
        let at = |w: &WorldModel| w.tracker().robots().next().map(|r| (r.x.position(), r.y.position()));
        let (Some(a), Some(b)) = (at(&told), at(&blind)) else { continue };
        if (500..3500).contains(&ms) {
            sq_told += a.0.powi(2) + (a.1 - y_mm).powi(2);
            sq_blind += b.0.powi(2) + (b.1 - y_mm).powi(2);
            n += 1;
        } else if ms >= 4000 {
            held_err_mm = held_err_mm.max((a.1 - y_mm).abs());
        }
    }
    let (rms_told, rms_blind) = ((sq_told / f64::from(n)).sqrt(), (sq_blind / f64::from(n)).sqrt());
    assert!(rms_told < 0.8 * rms_blind, "told {rms_told:.3} mm, blind {rms_blind:.3} mm");
    assert!(held_err_mm < 5.0, "a robot that does not obey is still followed: {held_err_mm:.2} mm off");
}

/// A camera that stops sending is marked stale; the other camera's robots go on; it recovers.
#[test]
fn stalled_camera_is_marked_and_recovers() {
    let mut w = world();
    for k in 0..200u32 {
        let stalled = (60..120).contains(&k);
        for cam in [0u8, 1] {
            if cam == 1 && stalled {
                continue;
            }
            let x = if cam == 0 { -1000.0 } else { 1000.0 };
            w.on_detections(&frame(cam, k, vec![robot(Team::Blue, cam, x, 0.0, 0.0)], vec![]));
        }
        let s = w.predict(TimeNs(i64::from(k) * FRAME_NS));
        let silent_ns = (i64::from(k) - 59) * FRAME_NS;
        let expect: Vec<u8> = if (60..120).contains(&k) && silent_ns > 200_000_000 { vec![1] } else { vec![] };
        assert_eq!(s.stale_camera_ids, expect, "frame {k}");
        assert!(k < 3 || s.robots.iter().any(|r| r.robot_id == 0));
    }
}

/// A robot with the ball at its front has it; with an opponent also at the ball, it is contested.
#[test]
fn possession_at_the_dribbler() {
    let mut w = world();
    for k in 0..10u32 {
        w.on_detections(&frame(0, k, vec![robot(Team::Blue, 2, 0.0, 0.0, 0.0)], vec![ball(100.0, 0.0)]));
    }
    let s = w.predict(TimeNs(9 * FRAME_NS));
    assert_eq!(s.possession, Possession::Robot { team: Team::Blue, robot_id: 2 });
    for k in 10..20u32 {
        let robots =
            vec![robot(Team::Blue, 2, 0.0, 0.0, 0.0), robot(Team::Yellow, 5, 200.0, 0.0, std::f64::consts::PI)];
        w.on_detections(&frame(0, k, robots, vec![ball(100.0, 0.0)]));
    }
    assert_eq!(w.predict(TimeNs(19 * FRAME_NS)).possession, Possession::Contested);
}

/// A detection of one id on top of another robot of the same team (a misread pattern) updates neither;
/// a robot put down elsewhere is followed there after a few frames.
#[test]
fn id_confusion_and_relocation() {
    let mut w = world();
    for k in 0..20u32 {
        let robots = vec![robot(Team::Blue, 1, 0.0, 0.0, 0.0), robot(Team::Blue, 2, 1000.0, 0.0, 0.0)];
        w.on_detections(&frame(0, k, robots, vec![]));
    }
    // Robot 2 read as robot 1 while robot 1 is missed.
    w.on_detections(&frame(0, 20, vec![robot(Team::Blue, 1, 1000.0, 0.0, 0.0)], vec![]));
    assert_eq!(w.counters().id_confusions, 1);
    let s = w.predict(TimeNs(20 * FRAME_NS));
    assert!(s.robots[0].x_mm.abs() < 1.0 && (s.robots[1].x_mm - 1000.0).abs() < 1.0, "{s:?}");
    for k in 21..25u32 {
        let robots = vec![robot(Team::Blue, 1, -1500.0, 800.0, 0.0), robot(Team::Blue, 2, 1000.0, 0.0, 0.0)];
        w.on_detections(&frame(0, k, robots, vec![]));
    }
    let s = w.predict(TimeNs(24 * FRAME_NS));
    assert!((s.robots[0].x_mm + 1500.0).abs() < 2.0, "{s:?}");
    assert_eq!(w.counters().relocations, 1);
}

/// The smoother follows the forward filter's tracks with smaller errors.
#[test]
fn smoothed_log_is_closer_than_the_filter() {
    let mut rng = SeededRng::new(11, 3);
    let truth = |t: f64| (600.0 * libm::sin(2.0 * t), 400.0 * libm::cos(1.5 * t));
    let frames: Vec<Detections> = (0..300u32)
        .map(|k| {
            let (x, y) = truth(f64::from(k) * FRAME_NS as f64 * 1e-9);
            frame(0, k, vec![robot(Team::Blue, 0, x + rng.gaussian(2.0), y + rng.gaussian(2.0), 0.0)], vec![])
        })
        .collect();
    let mut w = world();
    let mut filtered_sq = 0.0;
    for f in &frames {
        w.on_detections(f);
        if let Some(r) = w.estimate().robots.first() {
            let (x, y) = truth(f.capture_ns.as_secs_f64());
            filtered_sq += (r.x_mm - x).powi(2) + (r.y_mm - y).powi(2);
        }
    }
    let log = tracking::smooth_detections(&TrackingConfig::default(), &FieldGeometry::small_2005(), &frames);
    assert_eq!(log.tracks.len(), 1);
    let smoothed_sq: f64 = log.tracks[0]
        .samples
        .iter()
        .map(|s| {
            let (x, y) = truth(s.t_ns.as_secs_f64());
            (s.x_mm - x).powi(2) + (s.y_mm - y).powi(2)
        })
        .sum();
    assert!(smoothed_sq < 0.8 * filtered_sq, "smoothed {smoothed_sq:.0} vs filtered {filtered_sq:.0}");
}

/// Regression (the eval's four "id swaps"): a robot driving at the end wall leaves both cameras' view
/// behind the goal line; its track, extrapolated at its last velocity for half a second, went through
/// the wall and half a metre past the robot. Opponents and our robots under command stop at the wall.
#[test]
fn robot_hidden_behind_the_goal_line_is_not_predicted_through_the_wall() {
    let mut w = world();
    let f = FieldGeometry::small_2005();
    let wall_x_mm = f.half_length_mm() + f.boundary_mm - w.config().robot.radius_mm;
    for k in 0..30u32 {
        let x = wall_x_mm - 600.0 + 1900.0 * f64::from(k) * FRAME_NS as f64 * 1e-9;
        let robots =
            vec![robot(Team::Blue, 1, x, 1500.0, 0.0), robot(Team::Yellow, 1, -x, -1500.0, std::f64::consts::PI)];
        w.on_detections(&frame(0, k, robots, vec![]));
    }
    let last = TimeNs(29 * FRAME_NS);
    let forward = RobotCommand {
        robot_id: 1,
        forward_mm_per_s: 1900.0,
        left_mm_per_s: 0.0,
        omega_rad_per_s: 0.0,
        kick_mm_per_s: 0.0,
        dribble: false,
        path: vec![],
    };
    w.on_commands(&RobotCommands { now_ns: last, commands: vec![forward] });
    let s = w.predict(last + TimeNs::from_millis(500));
    for r in &s.robots {
        assert!(r.x_mm.abs() <= wall_x_mm + 1e-9, "{r:?} beyond the wall at {wall_x_mm}");
        assert!(r.x_mm.abs() > wall_x_mm - 1.0, "{r:?} should have reached the wall");
        assert!(r.vx_mm_per_s.abs() < 1e-9, "{r:?} still driving into the wall");
    }
}

/// Regression (robots starved of updates for up to a second in the eval): a robot knocked to a stop by a
/// collision lands outside its gate, and a teammate's track that had not been updated for half a second
/// (its gate grown wide) claimed every such detection as a misread id, so the robot's own track was never
/// updated nor moved. A stale track claims nothing, and a knock within reach is followed.
#[test]
fn collision_next_to_a_stale_teammate_is_not_a_misread_id() {
    let mut w = world();
    let speed_mm_per_s = 1700.0;
    let x_at = |k: u32| -800.0 + speed_mm_per_s * f64::from(k.min(40)) * FRAME_NS as f64 * 1e-9;
    for k in 0..50u32 {
        let mut robots = vec![robot(Team::Blue, 1, x_at(k), 0.0, 0.0)];
        // The teammate beside the collision point is missed from frame 10 on.
        if k < 10 {
            robots.push(robot(Team::Blue, 2, x_at(40) + 150.0, 60.0, 0.0));
        }
        w.on_detections(&frame(0, k, robots, vec![]));
    }
    let c = w.counters().clone();
    assert_eq!((c.id_confusions, c.relocations), (0, 0), "{c:?}");
    assert!(c.robot_bumps >= 1, "{c:?}");
    let s = w.estimate();
    let me = s.robots.iter().find(|r| r.robot_id == 1).expect("robot 1 tracked");
    assert!((me.x_mm - x_at(40)).abs() < 5.0 && me.vx_mm_per_s.abs() < 300.0, "{me:?}");
    assert_eq!(w.tracker().robots().find(|t| t.robot_id == 1).map(|t| t.time_ns()), Some(TimeNs(49 * FRAME_NS)));
}

/// Our robot out of every camera's view stays in the world past the track timeout, marked unseen,
/// carried on by the commands it is sent (here back towards the field) and never holding the
/// ball; seen again it is a tracked robot once more; out of view for longer than the memory, it
/// is dropped. An opponent out of view is dropped at the timeout as before.
#[test]
fn our_robot_out_of_view_is_carried_on_by_its_commands() {
    let mut w = world();
    let tick_ns = 33_333_333;
    let at = |k: u32| TimeNs(i64::from(k) * FRAME_NS);
    for k in 0..30u32 {
        let robots = vec![robot(Team::Blue, 1, 2000.0, 0.0, 0.0), robot(Team::Yellow, 2, -1000.0, 0.0, 0.0)];
        w.on_detections(&frame(0, k, robots, vec![ball(2100.0, 0.0)]));
    }
    let back = |now_ns: TimeNs| RobotCommands {
        now_ns,
        commands: vec![RobotCommand {
            robot_id: 1,
            forward_mm_per_s: -500.0,
            left_mm_per_s: 0.0,
            omega_rad_per_s: 0.0,
            kick_mm_per_s: 0.0,
            dribble: false,
            path: vec![],
        }],
    };
    // Frames go on without either robot; every tick the world is predicted, remembered and our
    // robot told to back away (towards -x) at 0.5 m/s.
    let mut now = at(29);
    let mut k = 30u32;
    let mut states = Vec::new();
    while now < at(29) + TimeNs::from_millis(3000) {
        while at(k) <= now {
            w.on_detections(&frame(0, k, vec![], vec![ball(2100.0, 0.0)]));
            k += 1;
        }
        let s = w.predict(now);
        w.remember(&s);
        w.on_commands(&back(now));
        states.push(s);
        now = now + TimeNs(tick_ns);
    }
    let last = states.last().expect("ticks");
    assert_eq!(last.robots.len(), 1, "{:?}", last.robots);
    let me = &last.robots[0];
    assert!(me.unseen && me.seen_by_cameras.is_empty() && me.age_ns > TimeNs::from_millis(2900), "{me:?}");
    // About 2.9 s at 0.5 m/s (less the ramp up), from x = 2000.
    assert!((me.x_mm - (2000.0 - 1450.0)).abs() < 60.0 && me.y_mm.abs() < 1.0, "{me:?}");
    assert!((me.vx_mm_per_s + 500.0).abs() < 1.0, "{me:?}");
    assert!(me.position_sigma_mm > 400.0, "{me:?}");
    // Tracked robots are never marked, and the unseen one holds nothing.
    assert!(states.iter().flat_map(|s| &s.robots).filter(|r| !r.unseen).all(|r| r.age_ns <= TimeNs::from_millis(1000)));
    assert!(states.iter().all(|s| s.possession == Possession::Free || s.robots.iter().all(|r| !r.unseen)));
    // The unseen marking stays out of the message for every tracked robot.
    let first = serde_json::to_string(&states[0].robots[0]).expect("encodes");
    assert!(!first.contains("unseen"), "{first}");
    assert!(serde_json::to_string(me).expect("encodes").contains("\"unseen\":true"));

    // Seen again, it is tracked (once born again).
    let seen_at = k;
    for j in 0..5 {
        w.on_detections(&frame(0, seen_at + j, vec![robot(Team::Blue, 1, 560.0, 0.0, 0.0)], vec![]));
    }
    let s = w.predict(at(seen_at + 4));
    w.remember(&s);
    let me = s.robots.iter().find(|r| r.robot_id == 1).expect("robot 1");
    assert!(!me.unseen && (me.x_mm - 560.0).abs() < 20.0, "{me:?}");

    // Out of view for longer than the memory: gone.
    let mut now = at(seen_at + 4);
    let gone_from = now;
    while now < gone_from + TimeNs(UNSEEN_MEMORY_NS) + TimeNs::from_millis(500) {
        let s = w.predict(now);
        w.remember(&s);
        now = now + TimeNs(tick_ns);
    }
    assert!(w.predict(now).robots.is_empty());
}
