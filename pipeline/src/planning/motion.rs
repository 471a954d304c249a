//! From a path to the velocity of the next command interval: a trapezoidal profile.

use super::{distance_mm, path_length_mm};
use crate::Point2Mm;

/// What a robot can do.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MotionLimits {
    /// Top speed, millimetres per second.
    pub max_speed_mm_per_s: f64,
    /// Largest change of velocity per second (any direction), millimetres per second squared.
    pub max_accel_mm_per_s2: f64,
    /// Closer than this to the end counts as arrived, millimetres.
    pub arrive_tolerance_mm: f64,
    /// How far the robot may run past a corner while it turns, millimetres (sets the corner speed).
    pub corner_overshoot_mm: f64,
}

impl Default for MotionLimits {
    fn default() -> Self {
        MotionLimits {
            max_speed_mm_per_s: 2500.0,
            max_accel_mm_per_s2: 3000.0,
            arrive_tolerance_mm: 1.0,
            corner_overshoot_mm: 30.0,
        }
    }
}

/// The field-frame velocity (vx, vy, millimetres per second) to hold for the next `dt_s`
/// seconds so the robot follows `path` (which starts where the robot is) and stops at its end.
///
/// Speed follows a trapezoid: accelerate, cruise at the top speed, decelerate. The speed is the
/// largest from which braking at the full rate still stops at the end even though the command
/// is held for a whole interval (`v·dt + v²/2a ≤ distance left`), so a robot that does as told
/// never overshoots; it also slows into corners, so that braking the velocity across the next leg
/// takes at most `corner_overshoot_mm`. The change from `current_mm_per_s` never exceeds
/// `max_accel · dt`, and the result never exceeds the top speed when the current velocity does
/// not. Bad input (NaN, dt ≤ 0) gives zero or the current velocity, never NaN.
pub fn velocity_towards(
    path: &[Point2Mm],
    current_mm_per_s: (f64, f64),
    limits: &MotionLimits,
    dt_s: f64,
) -> (f64, f64) {
    let current =
        if current_mm_per_s.0.is_finite() && current_mm_per_s.1.is_finite() { current_mm_per_s } else { (0.0, 0.0) };
    let (v_max, accel) = (limits.max_speed_mm_per_s.max(0.0), limits.max_accel_mm_per_s2.max(0.0));
    if !(dt_s > 0.0 && dt_s.is_finite() && v_max.is_finite() && accel.is_finite()) {
        return current;
    }
    let tolerance_mm = limits.arrive_tolerance_mm.max(0.0);
    let path_ok = path.iter().all(|p| p.x_mm.is_finite() && p.y_mm.is_finite());
    let here = path.first().copied().filter(|_| path_ok);
    // The next waypoint that is not already under the robot.
    let next = here.and_then(|h| path.iter().position(|p| distance_mm(h, *p) > tolerance_mm).map(|i| (h, i)));
    let desired = match next {
        Some((here, next_index)) => {
            let target = path[next_index];
            let leg_mm = distance_mm(here, target);
            let left_mm = leg_mm + path_length_mm(&path[next_index..]);
            let mut speed = stopping_speed(left_mm, 0.0, accel, dt_s).min(v_max);
            if let Some(after) = path[next_index + 1..].iter().find(|p| distance_mm(target, **p) > tolerance_mm) {
                let (ax, ay) = ((target.x_mm - here.x_mm) / leg_mm, (target.y_mm - here.y_mm) / leg_mm);
                let out_mm = distance_mm(target, *after);
                let (bx, by) = ((after.x_mm - target.x_mm) / out_mm, (after.y_mm - target.y_mm) / out_mm);
                // The velocity across the new leg must be braked away; keep the overshoot that
                // takes within the corner allowance.
                let cos_turn = (ax * bx + ay * by).clamp(-1.0, 1.0);
                let across = if cos_turn > 0.0 { libm::sqrt(1.0 - cos_turn * cos_turn) } else { 1.0 };
                let brake_speed = libm::sqrt(2.0 * accel * limits.corner_overshoot_mm.max(0.0));
                let corner_speed = if across > 0.0 { (brake_speed / across).min(v_max) } else { v_max };
                speed = speed.min(stopping_speed(leg_mm, corner_speed, accel, dt_s));
            }
            let k = speed / leg_mm;
            ((target.x_mm - here.x_mm) * k, (target.y_mm - here.y_mm) * k)
        }
        None => (0.0, 0.0),
    };
    // Reach the desired velocity as far as the acceleration allows in one interval, spending it
    // first on the velocity across the desired direction: that is what carries the robot off the
    // path (past a corner), while speeding up along it can wait.
    let (dx, dy) = (desired.0 - current.0, desired.1 - current.1);
    let budget = accel * dt_s;
    let change = libm::sqrt(dx * dx + dy * dy);
    if change <= budget {
        return desired;
    }
    let speed = libm::sqrt(desired.0 * desired.0 + desired.1 * desired.1);
    if speed <= 0.0 {
        let k = budget / change;
        return (current.0 + dx * k, current.1 + dy * k);
    }
    let (ux, uy) = (desired.0 / speed, desired.1 / speed);
    let along = dx * ux + dy * uy;
    let (px, py) = (dx - along * ux, dy - along * uy);
    let across = libm::sqrt(px * px + py * py);
    if across >= budget {
        let k = budget / across;
        return (current.0 + px * k, current.1 + py * k);
    }
    let room = libm::sqrt(budget * budget - across * across);
    let along = along.clamp(-room, room);
    (current.0 + px + along * ux, current.1 + py + along * uy)
}

/// An axis-aligned box the robot's centre must stay out of, field frame, millimetres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeepOutBox {
    /// Smallest x.
    pub min_x_mm: f64,
    /// Smallest y.
    pub min_y_mm: f64,
    /// Largest x.
    pub max_x_mm: f64,
    /// Largest y.
    pub max_y_mm: f64,
}

/// `velocity_mm_per_s` (field frame) less as much of its speed towards `keep_out` as braking at
/// `accel_mm_per_s2` could not take off before the box, the command being held for `dt_s` first
/// (the rule of the stop at a path's end). Speed along or away from the box is kept. From inside
/// it, the robot leaves by the nearest edge at `escape_mm_per_s` at least, whatever else it does:
/// a robot pushed in must not stay to meet the ball there. A path may run close by the box while
/// the robot's momentum would carry it in: this is the last word before the command leaves.
///
/// A robot going in faster than that now (`now_mm_per_s`, its velocity) brakes first: a robot's
/// acceleration goes towards its new command as a whole, so a command that also turns it along the
/// box would take most of the change one interval allows (`accel_mm_per_s2` × `dt_s`) away from the
/// braking. The speed along the box then changes by only what the braking leaves. Bad input (NaN)
/// gives the velocity unchanged.
pub fn brake_short_of(
    keep_out: &KeepOutBox,
    pos: Point2Mm,
    velocity_mm_per_s: (f64, f64),
    now_mm_per_s: (f64, f64),
    accel_mm_per_s2: f64,
    dt_s: f64,
    escape_mm_per_s: f64,
) -> (f64, f64) {
    let (vx, vy) = velocity_mm_per_s;
    if !(pos.x_mm.is_finite() && pos.y_mm.is_finite() && vx.is_finite() && vy.is_finite()) {
        return velocity_mm_per_s;
    }
    let b = keep_out;
    let nearest = Point2Mm {
        x_mm: pos.x_mm.clamp(b.min_x_mm, b.max_x_mm.max(b.min_x_mm)),
        y_mm: pos.y_mm.clamp(b.min_y_mm, b.max_y_mm.max(b.min_y_mm)),
    };
    let gap_mm = distance_mm(pos, nearest);
    // The outward direction: from the box's nearest point, or from inside to the nearest edge.
    let ((nx, ny), allowed_mm_per_s) = if gap_mm > 0.0 {
        let out = ((pos.x_mm - nearest.x_mm) / gap_mm, (pos.y_mm - nearest.y_mm) / gap_mm);
        (out, stopping_speed(gap_mm, 0.0, accel_mm_per_s2.max(0.0), dt_s.max(0.0)))
    } else {
        let edges = [
            (pos.x_mm - b.min_x_mm, (-1.0, 0.0)),
            (b.max_x_mm - pos.x_mm, (1.0, 0.0)),
            (pos.y_mm - b.min_y_mm, (0.0, -1.0)),
            (b.max_y_mm - pos.y_mm, (0.0, 1.0)),
        ];
        let out = edges.iter().min_by(|a, b| a.0.total_cmp(&b.0)).map_or((0.0, 0.0), |e| e.1);
        (out, -escape_mm_per_s.max(0.0))
    };
    let inward_mm_per_s = -(vx * nx + vy * ny);
    let (mx, my) = now_mm_per_s;
    let inward_now_mm_per_s = -(mx * nx + my * ny);
    if !(inward_now_mm_per_s > allowed_mm_per_s && mx.is_finite() && my.is_finite()) {
        if inward_mm_per_s <= allowed_mm_per_s {
            return velocity_mm_per_s;
        }
        let cut = inward_mm_per_s - allowed_mm_per_s;
        return (vx + nx * cut, vy + ny * cut);
    }
    // Along the box: a quarter turn from the outward direction.
    let (tx, ty) = (-ny, nx);
    let inward_mm_per_s = inward_mm_per_s.min(allowed_mm_per_s);
    let change_mm_per_s = accel_mm_per_s2.max(0.0) * dt_s.max(0.0);
    let braking_mm_per_s = (inward_now_mm_per_s - inward_mm_per_s).max(0.0);
    let left_mm_per_s = libm::sqrt((change_mm_per_s * change_mm_per_s - braking_mm_per_s * braking_mm_per_s).max(0.0));
    let along_now_mm_per_s = mx * tx + my * ty;
    let along_mm_per_s =
        along_now_mm_per_s + (vx * tx + vy * ty - along_now_mm_per_s).clamp(-left_mm_per_s, left_mm_per_s);
    (-inward_mm_per_s * nx + along_mm_per_s * tx, -inward_mm_per_s * ny + along_mm_per_s * ty)
}

/// `velocity_mm_per_s` (field frame) with no more speed towards another robot at `other` (moving at
/// `other_mm_per_s`) than would let braking at `accel_mm_per_s2`, after the command is held for
/// `dt_s`, stop it touching (centres `contact_mm` apart) with nothing of its own speed into the
/// other left over: the rules call moving an opponent by driving into it pushing. Speed across the
/// line between them, or away, is kept. Bad input (NaN) gives the velocity unchanged.
pub fn keep_off_robot(
    pos: Point2Mm,
    velocity_mm_per_s: (f64, f64),
    other: Point2Mm,
    other_mm_per_s: (f64, f64),
    contact_mm: f64,
    accel_mm_per_s2: f64,
    dt_s: f64,
) -> (f64, f64) {
    let (vx, vy) = velocity_mm_per_s;
    let dist_mm = distance_mm(pos, other);
    if !(dist_mm > 0.0
        && vx.is_finite()
        && vy.is_finite()
        && other_mm_per_s.0.is_finite()
        && other_mm_per_s.1.is_finite())
    {
        return velocity_mm_per_s;
    }
    let (nx, ny) = ((other.x_mm - pos.x_mm) / dist_mm, (other.y_mm - pos.y_mm) / dist_mm);
    // The other's own speed away is room too (not towards: a robot coming at us is not ours to stop).
    let away_mm_per_s = (other_mm_per_s.0 * nx + other_mm_per_s.1 * ny).max(0.0);
    let allowed_mm_per_s =
        away_mm_per_s + stopping_speed(dist_mm - contact_mm, 0.0, accel_mm_per_s2.max(0.0), dt_s.max(0.0));
    let towards_mm_per_s = vx * nx + vy * ny;
    if towards_mm_per_s <= allowed_mm_per_s {
        return velocity_mm_per_s;
    }
    let cut = towards_mm_per_s - allowed_mm_per_s;
    (vx - nx * cut, vy - ny * cut)
}

/// The highest speed held for `dt_s` after which braking at `accel` arrives `distance_mm` ahead
/// at no more than `end_speed`: the root of `v² + 2·a·dt·v = end² + 2·a·d`.
fn stopping_speed(distance_mm: f64, end_speed: f64, accel: f64, dt_s: f64) -> f64 {
    let a_dt = accel * dt_s;
    (-a_dt + libm::sqrt(a_dt * a_dt + end_speed * end_speed + 2.0 * accel * distance_mm.max(0.0))).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::point;
    use proptest::prelude::*;

    /// Drives a point robot along `path` with commands every `dt_s`, re-giving the path from where it is.
    fn drive(path: &[Point2Mm], limits: &MotionLimits, dt_s: f64, steps: usize) -> Vec<(Point2Mm, (f64, f64))> {
        let mut at = path[0];
        let mut v = (0.0, 0.0);
        let mut next = 1;
        let mut trace = Vec::new();
        for _ in 0..steps {
            while next + 1 < path.len() && distance_mm(at, path[next]) <= 5.0 {
                next += 1;
            }
            let mut rest = vec![at];
            rest.extend_from_slice(&path[next..]);
            let cmd = velocity_towards(&rest, v, limits, dt_s);
            let change = libm::hypot(cmd.0 - v.0, cmd.1 - v.1);
            assert!(change <= limits.max_accel_mm_per_s2 * dt_s * (1.0 + 1e-9), "change {change}");
            assert!(libm::hypot(cmd.0, cmd.1) <= limits.max_speed_mm_per_s * (1.0 + 1e-9));
            v = cmd;
            at = point(at.x_mm + v.0 * dt_s, at.y_mm + v.1 * dt_s);
            trace.push((at, v));
        }
        trace
    }

    /// Along a straight 3 m path: reaches top speed, never passes the end, stops on it.
    #[test]
    fn straight_path_stops_at_the_end_without_overshoot() {
        let limits = MotionLimits::default();
        let path = [point(0.0, 0.0), point(3000.0, 0.0)];
        let trace = drive(&path, &limits, 1.0 / 60.0, 240);
        assert!(trace.iter().all(|(p, _)| p.x_mm <= 3000.0 + 1e-9));
        let top = trace.iter().map(|(_, v)| v.0).fold(0.0, f64::max);
        assert!(top > 0.99 * limits.max_speed_mm_per_s, "top {top}");
        let (end, v) = *trace.last().unwrap();
        assert!((end.x_mm - 3000.0).abs() < 1.5 && libm::hypot(v.0, v.1) < 1e-6, "{end:?} {v:?}");
    }

    /// Around a right-angle corner the robot slows, turns and still stops at the end.
    #[test]
    fn corner_path_stops_at_the_end() {
        let limits = MotionLimits::default();
        let path = [point(0.0, 0.0), point(2000.0, 0.0), point(2000.0, 1500.0)];
        let trace = drive(&path, &limits, 1.0 / 60.0, 360);
        let (end, v) = *trace.last().unwrap();
        assert!(distance_mm(end, path[2]) < 2.0 && libm::hypot(v.0, v.1) < 1e-6, "{end:?} {v:?}");
        let max_x = trace.iter().map(|(p, _)| p.x_mm).fold(f64::MIN, f64::max);
        let max_y = trace.iter().map(|(p, _)| p.y_mm).fold(f64::MIN, f64::max);
        assert!(max_x <= 2000.0 + 40.0 && max_y <= 1500.0 + 1e-9, "{max_x} {max_y}");
    }

    proptest! {
        /// Whatever the path and the current velocity (within the top speed), the command changes
        /// velocity by at most max_accel·dt and stays within the top speed; nothing is NaN.
        #[test]
        fn commands_keep_the_limits(
            xs in proptest::collection::vec((-5000.0f64..5000.0, -3000.0f64..3000.0), 0..6),
            speed in 0.0f64..2500.0, heading in 0.0f64..6.3, dt_s in 0.001f64..0.1,
        ) {
            let limits = MotionLimits::default();
            let path: Vec<Point2Mm> = xs.iter().map(|&(x, y)| point(x, y)).collect();
            let v = (speed * libm::cos(heading), speed * libm::sin(heading));
            let cmd = velocity_towards(&path, v, &limits, dt_s);
            prop_assert!(cmd.0.is_finite() && cmd.1.is_finite());
            prop_assert!(libm::hypot(cmd.0 - v.0, cmd.1 - v.1) <= limits.max_accel_mm_per_s2 * dt_s * (1.0 + 1e-9));
            prop_assert!(libm::hypot(cmd.0, cmd.1) <= limits.max_speed_mm_per_s * (1.0 + 1e-9));
        }
    }

    proptest! {
        /// Outside the box, what is left of the speed towards it can still be braked away before
        /// it; the speed across that direction is untouched, and nothing speeds up.
        #[test]
        fn braking_short_of_a_box_leaves_a_stoppable_speed(
            x in -3000.0f64..3000.0, y in -3000.0f64..3000.0,
            speed in 0.0f64..3000.0, heading in 0.0f64..6.3, dt_s in 0.001f64..0.1,
        ) {
            let b = KeepOutBox { min_x_mm: -500.0, min_y_mm: -800.0, max_x_mm: 700.0, max_y_mm: 400.0 };
            let (accel, pos) = (3000.0, point(x, y));
            let v = (speed * libm::cos(heading), speed * libm::sin(heading));
            let cmd = brake_short_of(&b, pos, v, v, accel, dt_s, 500.0);
            prop_assert!(cmd.0.is_finite() && cmd.1.is_finite());
            let nearest = point(x.clamp(b.min_x_mm, b.max_x_mm), y.clamp(b.min_y_mm, b.max_y_mm));
            let gap = distance_mm(pos, nearest);
            if gap > 1e-6 {
                prop_assert!(libm::hypot(cmd.0, cmd.1) <= speed * (1.0 + 1e-9) + 1e-9);
                let n = ((x - nearest.x_mm) / gap, (y - nearest.y_mm) / gap);
                let inward = (-(cmd.0 * n.0 + cmd.1 * n.1)).max(0.0);
                prop_assert!(inward * dt_s + inward * inward / (2.0 * accel) <= gap * (1.0 + 1e-9) + 1e-9);
                let across = |v: (f64, f64)| v.0 * n.1 - v.1 * n.0;
                prop_assert!((across(cmd) - across(v)).abs() < 1e-6);
            }
        }
    }

    proptest! {
        /// A robot that now goes towards the box faster than it could stop: the command towards the
        /// box is no faster than a stoppable speed, and along the box it differs from the robot's
        /// velocity by no more than what braking leaves of one interval's change.
        #[test]
        fn a_robot_going_in_too_fast_brakes_first(
            x in -3000.0f64..3000.0, y in -3000.0f64..3000.0,
            now_speed in 0.0f64..3000.0, now_heading in 0.0f64..6.3,
            speed in 0.0f64..3000.0, heading in 0.0f64..6.3, dt_s in 0.001f64..0.1,
        ) {
            let b = KeepOutBox { min_x_mm: -500.0, min_y_mm: -800.0, max_x_mm: 700.0, max_y_mm: 400.0 };
            let (accel, pos) = (3000.0, point(x, y));
            let now = (now_speed * libm::cos(now_heading), now_speed * libm::sin(now_heading));
            let v = (speed * libm::cos(heading), speed * libm::sin(heading));
            let cmd = brake_short_of(&b, pos, v, now, accel, dt_s, 500.0);
            prop_assert!(cmd.0.is_finite() && cmd.1.is_finite());
            let nearest = point(x.clamp(b.min_x_mm, b.max_x_mm), y.clamp(b.min_y_mm, b.max_y_mm));
            let gap = distance_mm(pos, nearest);
            prop_assume!(gap > 1e-6);
            let n = ((x - nearest.x_mm) / gap, (y - nearest.y_mm) / gap);
            let inward = |v: (f64, f64)| -(v.0 * n.0 + v.1 * n.1);
            let allowed = stopping_speed(gap, 0.0, accel, dt_s);
            prop_assert!(inward(cmd) <= allowed + 1e-6);
            if inward(now) > allowed {
                let braking = inward(now) - inward(cmd);
                let left = libm::sqrt(((accel * dt_s).powi(2) - braking.powi(2)).max(0.0));
                let across = |v: (f64, f64)| v.0 * n.1 - v.1 * n.0;
                prop_assert!((across(cmd) - across(now)).abs() <= left + 1e-6);
            }
        }
    }

    proptest! {
        /// Towards another robot, what is left is no more than its speed away and a speed that can
        /// still be braked away before touching; across, nothing changes; a command already within
        /// that is returned as it was.
        #[test]
        fn keeping_off_a_robot_leaves_a_stoppable_speed_towards_it(
            x in -3000.0..3000.0f64, y in -3000.0..3000.0f64,
            vx in -3000.0..3000.0f64, vy in -3000.0..3000.0f64,
            ovx in -2000.0..2000.0f64, ovy in -2000.0..2000.0f64,
        ) {
            let (pos, other) = (point(x, y), point(0.0, 0.0));
            let (accel, dt_s, contact_mm) = (3000.0, 1.0 / 30.0, 200.0);
            let out = keep_off_robot(pos, (vx, vy), other, (ovx, ovy), contact_mm, accel, dt_s);
            let d = distance_mm(pos, other);
            prop_assume!(d > 1e-6);
            let (nx, ny) = (-x / d, -y / d);
            let allowed = (ovx * nx + ovy * ny).max(0.0) + stopping_speed(d - contact_mm, 0.0, accel, dt_s);
            let towards = |v: (f64, f64)| v.0 * nx + v.1 * ny;
            let across = |v: (f64, f64)| -v.0 * ny + v.1 * nx;
            prop_assert!((across(out) - across((vx, vy))).abs() < 1e-6);
            if towards((vx, vy)) <= allowed {
                prop_assert_eq!(out, (vx, vy));
            } else {
                prop_assert!((towards(out) - allowed).abs() < 1e-6);
            }
        }
    }

    /// Touching a robot that stands, a robot of ours keeps none of its speed into it and all of its
    /// speed along it; touching one that drives away, it may follow no faster; driving away is left be;
    /// and NaN changes nothing.
    #[test]
    fn a_robot_touching_another_does_not_drive_into_it() {
        let (here, there) = (point(0.0, 0.0), point(180.0, 0.0));
        let (accel, dt_s) = (3000.0, 1.0 / 30.0);
        assert_eq!(keep_off_robot(here, (1000.0, 300.0), there, (0.0, 0.0), 200.0, accel, dt_s), (0.0, 300.0));
        assert_eq!(keep_off_robot(here, (1000.0, 0.0), there, (400.0, 900.0), 200.0, accel, dt_s), (400.0, 0.0));
        assert_eq!(keep_off_robot(here, (-1000.0, 50.0), there, (0.0, 0.0), 200.0, accel, dt_s), (-1000.0, 50.0));
        assert_eq!(keep_off_robot(here, (f64::NAN, 0.0), there, (0.0, 0.0), 200.0, accel, dt_s).1, 0.0);
        // A metre off, at a speed it can still stop from, it goes on as told.
        let far = point(1200.0, 0.0);
        assert_eq!(keep_off_robot(here, (1500.0, 0.0), far, (0.0, 0.0), 200.0, accel, dt_s), (1500.0, 0.0));
    }

    /// A robot sent at top speed to a point inside a box stops short of the box, and one that
    /// starts inside leaves it within a second and does not come back.
    #[test]
    fn a_robot_driving_at_a_box_stops_before_it() {
        let limits = MotionLimits { max_accel_mm_per_s2: 3000.0, ..MotionLimits::default() };
        let b = KeepOutBox { min_x_mm: 2500.0, min_y_mm: -500.0, max_x_mm: 3500.0, max_y_mm: 500.0 };
        let dt_s = 1.0 / 30.0;
        for start in [point(0.0, 0.0), point(0.0, -1500.0), point(2600.0, 450.0), point(2900.0, 0.0)] {
            let (mut at, mut v) = (start, (0.0, 0.0));
            for step in 0..150 {
                let path = [at, point(3000.0, 0.0)];
                v = brake_short_of(&b, at, velocity_towards(&path, v, &limits, dt_s), v, 3000.0, dt_s, 500.0);
                at = point(at.x_mm + v.0 * dt_s, at.y_mm + v.1 * dt_s);
                let inside = at.x_mm > b.min_x_mm && at.y_mm.abs() < b.max_y_mm;
                if start.x_mm < b.min_x_mm || step >= 30 {
                    assert!(!inside, "from {start:?} in the box at {at:?} after {step} steps");
                }
            }
        }
    }

    /// A robot running at a box and told to go sideways along it at speed (a ball's velocity on top
    /// of its path, say). Its wheels take it towards the whole command in force (from two intervals
    /// back) at once, so a brake that only trims the command's inward part is shared out with the turn
    /// and comes too late. Braking first, from the velocity it has now, it stops at the edge.
    #[test]
    fn a_robot_turned_along_a_box_brakes_before_it_turns() {
        let b = KeepOutBox { min_x_mm: 1835.0, min_y_mm: -615.0, max_x_mm: 3000.0, max_y_mm: 615.0 };
        let dt_s = 1.0 / 30.0;
        let (mut at, mut v) = (point(1340.0, -340.0), (1400.0, 0.0));
        let mut sent = std::collections::VecDeque::from([v, v]);
        let mut deepest_mm = f64::NEG_INFINITY;
        for _ in 0..45 {
            // From where it will be when this command acts, as the team brakes.
            let ahead = point(at.x_mm + v.0 * 0.07, at.y_mm + v.1 * 0.07);
            sent.push_back(brake_short_of(&b, ahead, (800.0, 1800.0), v, 2550.0, dt_s, 600.0));
            let cmd = sent.pop_front().unwrap_or(v);
            // Towards the command as a whole at 3 m/s² at most, in 1 ms steps.
            for _ in 0..33 {
                let (dx, dy) = (cmd.0 - v.0, cmd.1 - v.1);
                let k = (3.0 / libm::hypot(dx, dy).max(1e-9)).min(1.0);
                v = (v.0 + dx * k, v.1 + dy * k);
                at = point(at.x_mm + v.0 * 1e-3, at.y_mm + v.1 * 1e-3);
            }
            if at.y_mm > b.min_y_mm && at.y_mm < b.max_y_mm {
                deepest_mm = deepest_mm.max(at.x_mm - b.min_x_mm);
            }
        }
        // Trimming only the command's inward part, it ran 202 mm in.
        assert!(deepest_mm < 5.0, "{deepest_mm:.1} mm into the box");
    }

    /// NaN velocities, NaN paths and a zero interval give finite commands.
    #[test]
    fn bad_input_gives_no_nan() {
        let limits = MotionLimits::default();
        let nan = point(f64::NAN, 0.0);
        for (path, v, dt) in [
            (vec![point(0.0, 0.0), nan], (0.0, 0.0), 0.01),
            (vec![point(0.0, 0.0), point(1.0, 0.0)], (f64::NAN, 1.0), 0.01),
            (vec![point(0.0, 0.0), point(1000.0, 0.0)], (0.0, 0.0), 0.0),
            (vec![], (100.0, 0.0), 0.01),
        ] {
            let cmd = velocity_towards(&path, v, &limits, dt);
            assert!(cmd.0.is_finite() && cmd.1.is_finite(), "{cmd:?}");
        }
    }
}
