//! The ball carried to the tick time: sliding then rolling, off the walls and
//! robots ("solidness"), or riding on a dribbler.

use super::{BALL_PREDICT_STEP_S, WorldConfig};
use crate::geom::Vec2;
use crate::tracking::{BallTrack, Tracker, seconds_between};
use crate::{BallState, RobotState, TimeNs};

/// Within this of a robot's dribbler, moving with it, the ball is held, millimetres.
const HELD_DISTANCE_MM: f64 = 30.0;
/// Relative speed below which a ball at the dribbler moves with the robot, millimetres per second.
const HELD_SPEED_MM_PER_S: f64 = 400.0;

/// The ball predicted to `now_ns`, among `robots` (already predicted to `now_ns`).
pub(super) fn predict(
    b: &BallTrack,
    now_ns: TimeNs,
    config: &WorldConfig,
    robots: &[RobotState],
    tracker: &Tracker,
) -> BallState {
    let tc = &config.tracking;
    let dt = seconds_between(b.time_ns(), now_ns);
    let (_, _, var_x) = b.x.predicted(now_ns, tc.ball_accel_sigma_mm_per_s2);
    let (_, _, var_y) = b.y.predicted(now_ns, tc.ball_accel_sigma_mm_per_s2);
    let state = |x: f64, y: f64, vx: f64, vy: f64| BallState {
        x_mm: x,
        y_mm: y,
        vx_mm_per_s: vx,
        vy_mm_per_s: vy,
        position_sigma_mm: libm::sqrt((var_x + var_y).max(0.0) / 2.0),
        age_ns: TimeNs((now_ns.0 - b.time_ns().0).max(0)),
        seen_by_cameras: b.seen_by(tc.seen_window_ns),
    };
    let (mut x, mut y, mut vx, mut vy) = (b.x.position(), b.y.position(), b.x.velocity(), b.y.velocity());
    if dt <= 0.0 {
        return state(x + vx * dt, y + vy * dt, vx, vy);
    }
    if let Some(r) = holder(b, config, robots, tracker) {
        // It rides on the dribbler: where the robot's front will be.
        let reach = config.robot.front_mm + config.ball.radius_mm;
        let (s, c) = libm::sincos(r.heading_rad);
        return state(r.x_mm + c * reach, r.y_mm + s * reach, r.vx_mm_per_s, r.vy_mm_per_s);
    }
    let f = &config.field;
    let br = config.ball.radius_mm;
    let (lim_x, lim_y) = (f.half_length_mm() + f.boundary_mm - br, f.half_width_mm() + f.boundary_mm - br);
    let mut left = dt;
    while left > 0.0 {
        let h = left.min(BALL_PREDICT_STEP_S);
        left -= h;
        let speed = Vec2::new(vx, vy).norm();
        if speed > 0.0 {
            let decel = b.decel_mm_per_s2(speed, tc);
            let k = (speed - decel * h).max(0.0) / speed;
            vx *= k;
            vy *= k;
        }
        x += vx * h;
        y += vy * h;
        // Robots where they are at this moment of the step (back from their predicted now).
        let back = left;
        for r in robots {
            bounce_off_robot(config, r, back, (&mut x, &mut y, &mut vx, &mut vy));
        }
        let e = config.ball.wall_restitution;
        if x.abs() > lim_x {
            x = lim_x.copysign(x);
            vx = -vx * e;
        }
        if y.abs() > lim_y {
            y = lim_y.copysign(y);
            vy = -vy * e;
        }
    }
    state(x, y, vx, vy)
}

/// The robot whose dribbler the ball sits at, moving with it, if any (predicted to now).
fn holder<'a>(
    b: &BallTrack,
    config: &WorldConfig,
    robots: &'a [RobotState],
    tracker: &Tracker,
) -> Option<&'a RobotState> {
    let reach = config.robot.front_mm + config.ball.radius_mm;
    let t_ball = b.time_ns();
    tracker.robots().find_map(|track| {
        let dt = seconds_between(track.time_ns(), t_ball);
        let heading = track.heading.position() + track.heading.velocity() * dt;
        let (s, c) = libm::sincos(heading);
        let fx = track.x.position() + track.x.velocity() * dt + c * reach;
        let fy = track.y.position() + track.y.velocity() * dt + s * reach;
        let near = Vec2::new(b.x.position() - fx, b.y.position() - fy).norm() < HELD_DISTANCE_MM;
        let along = Vec2::new(b.x.velocity() - track.x.velocity(), b.y.velocity() - track.y.velocity()).norm()
            < HELD_SPEED_MM_PER_S;
        if near && along { robots.iter().find(|r| r.team == track.team && r.robot_id == track.robot_id) } else { None }
    })
}

/// Reflects the ball off a robot's round side or flat front if it is inside and closing.
fn bounce_off_robot(config: &WorldConfig, r: &RobotState, back_s: f64, ball: (&mut f64, &mut f64, &mut f64, &mut f64)) {
    let (x, y, vx, vy) = ball;
    let lim = &config.robot;
    let br = config.ball.radius_mm;
    let (rx, ry) = (r.x_mm - r.vx_mm_per_s * back_s, r.y_mm - r.vy_mm_per_s * back_s);
    let (dx, dy) = (*x - rx, *y - ry);
    // Clearly out of reach by the squared distance (its rounding is far below the margin): the
    // exact test below would say so too.
    let reach = lim.radius_mm + br;
    if (1e-100..=1e100).contains(&reach) && dx * dx + dy * dy >= reach * reach * (1.0 + 1e-9) {
        return;
    }
    let dist = Vec2::new(dx, dy).norm();
    if dist >= lim.radius_mm + br || dist < 1e-9 {
        return;
    }
    let (s, c) = libm::sincos(r.heading_rad);
    let fwd = c * dx + s * dy;
    let half_w = (lim.radius_mm * lim.radius_mm - lim.front_mm * lim.front_mm).max(0.0).sqrt();
    let side = -s * dx + c * dy;
    let (nx, ny) = if fwd >= lim.front_mm - 1.0 && side.abs() <= half_w {
        if fwd > lim.front_mm + br {
            return;
        }
        (c, s)
    } else if fwd < lim.front_mm {
        (dx / dist, dy / dist)
    } else {
        return;
    };
    let (rvx, rvy) = (*vx - r.vx_mm_per_s, *vy - r.vy_mm_per_s);
    let vn = rvx * nx + rvy * ny;
    if vn < 0.0 {
        let e = config.ball.robot_restitution;
        *vx -= (1.0 + e) * vn * nx;
        *vy -= (1.0 + e) * vn * ny;
    }
}
