//! Evaluation routines the behaviours search with: how open a shot is, how
//! clear a pass lane is, where to stand to block, how long a robot needs
//! to get somewhere. Pure geometry over the predicted world.

use crate::geom::{Vec2, segment_distance, wrap_angle};

/// A shot at the goal: where to aim and how much of the mouth is open.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shot {
    /// The point on the goal line to aim at (the middle of the widest open interval).
    pub aim: Vec2,
    /// The widest open interval, radians as seen from the ball.
    pub open_rad: f64,
    /// The whole goal mouth, radians as seen from the ball.
    pub mouth_rad: f64,
}

impl Shot {
    /// Share of the mouth in the widest open interval, in [0, 1].
    pub fn open_share(&self) -> f64 {
        if self.mouth_rad > 0.0 { (self.open_rad / self.mouth_rad).clamp(0.0, 1.0) } else { 0.0 }
    }
}

/// The best shot from `from` at the goal whose mouth runs from `post_a` to
/// `post_b`, with robots at `blockers` (discs of `blocker_radius_mm`, grown
/// by the ball's radius) casting angular shadows.
pub fn best_shot(from: Vec2, post_a: Vec2, post_b: Vec2, blockers: &[Vec2], blocker_radius_mm: f64) -> Shot {
    let a0 = (post_a - from).angle();
    let span = wrap_angle((post_b - from).angle() - a0);
    // Work in angles relative to post_a, increasing towards post_b.
    let (lo, hi) = if span >= 0.0 { (0.0, span) } else { (span, 0.0) };
    let mut shadows: Vec<(f64, f64)> = Vec::with_capacity(blockers.len());
    let mouth_dist = from.dist((post_a + post_b) * 0.5);
    let to_mouth = (post_a + post_b) * 0.5 - from;
    for &b in blockers {
        // Robots behind the goal line, or well behind the shooter, cast no shadow on the mouth
        // (the cheap test first).
        if (b - from).dot(to_mouth) < 0.0 {
            continue;
        }
        let d = b.dist(from);
        if d > mouth_dist + blocker_radius_mm {
            continue;
        }
        let centre = wrap_angle((b - from).angle() - a0);
        let half = if d <= blocker_radius_mm { std::f64::consts::PI } else { libm::asin(blocker_radius_mm / d) };
        shadows.push((centre - half, centre + half));
    }
    shadows.sort_by(|x, y| x.0.total_cmp(&y.0));
    // Sweep the mouth for the widest gap between shadows.
    let (mut best_lo, mut best_hi) = (lo, lo);
    let mut cursor = lo;
    for &(s_lo, s_hi) in &shadows {
        if s_lo > cursor {
            let gap_hi = s_lo.min(hi);
            if gap_hi - cursor > best_hi - best_lo {
                (best_lo, best_hi) = (cursor, gap_hi);
            }
        }
        cursor = cursor.max(s_hi);
        if cursor >= hi {
            break;
        }
    }
    if hi - cursor > best_hi - best_lo {
        (best_lo, best_hi) = (cursor, hi);
    }
    let mid = a0 + (best_lo + best_hi) * 0.5;
    // Where the aiming ray meets the goal line.
    let dir = Vec2::from_angle(mid);
    let line = post_b - post_a;
    let denom = dir.cross(line);
    let aim = if denom.abs() > 1e-9 {
        let t = (post_a - from).cross(line) / denom;
        from + dir * t
    } else {
        (post_a + post_b) * 0.5
    };
    Shot { aim, open_rad: (best_hi - best_lo).max(0.0), mouth_rad: (hi - lo).abs() }
}

/// How clear the lane from `from` to `to` is: 1 when every robot is at least
/// `margin_mm` beyond `radius_mm` from it, falling to 0 as one comes to touch it.
pub fn lane_clearance(from: Vec2, to: Vec2, robots: &[Vec2], radius_mm: f64, margin_mm: f64) -> f64 {
    let mut worst: f64 = 1.0;
    for &r in robots {
        let d = segment_distance(r, from, to) - radius_mm;
        worst = worst.min((d / margin_mm).clamp(0.0, 1.0));
    }
    worst
}

/// Seconds a robot at `from` needs to reach `to` from rest, accelerating at
/// `accel` up to `speed` and stopping there.
pub fn travel_time_s(from: Vec2, to: Vec2, speed_mm_per_s: f64, accel_mm_per_s2: f64) -> f64 {
    let d = from.dist(to);
    let (v, a) = (speed_mm_per_s.max(1.0), accel_mm_per_s2.max(1.0));
    if d >= v * v / a { d / v + v / a } else { 2.0 * libm::sqrt(d / a) }
}

/// Where the ball will be in `t_s` seconds, rolling at `vel` with `decel` until it stops.
pub fn ball_after(pos: Vec2, vel: Vec2, decel_mm_per_s2: f64, t_s: f64) -> Vec2 {
    let speed = vel.norm();
    if speed < 1e-6 {
        return pos;
    }
    let stop_s = speed / decel_mm_per_s2.max(1.0);
    let t = t_s.min(stop_s);
    pos + vel.unit() * (speed * t - 0.5 * decel_mm_per_s2 * t * t)
}

/// Logistic squashing, for turning a time advantage into a probability.
pub fn logistic(x: f64) -> f64 {
    1.0 / (1.0 + libm::exp(-x))
}

#[cfg(test)]
mod tests {
    use super::*;

    const POST_A: Vec2 = Vec2::new(4500.0, -500.0);
    const POST_B: Vec2 = Vec2::new(4500.0, 500.0);

    /// An empty goal is open across the mouth, aimed at its middle.
    #[test]
    fn empty_goal_is_fully_open() {
        let shot = best_shot(Vec2::new(2500.0, 0.0), POST_A, POST_B, &[], 100.0);
        assert!((shot.open_share() - 1.0).abs() < 1e-9);
        assert!(shot.aim.dist(Vec2::new(4500.0, 0.0)) < 1e-6, "{:?}", shot.aim);
    }

    /// A goalie on one half leaves the other half as the aim.
    #[test]
    fn shot_goes_past_the_goalie() {
        let goalie = Vec2::new(4400.0, 250.0);
        let shot = best_shot(Vec2::new(2500.0, 0.0), POST_A, POST_B, &[goalie], 110.0);
        assert!(shot.aim.y < -100.0, "{:?}", shot.aim);
        assert!(shot.open_share() > 0.3 && shot.open_share() < 0.8, "{}", shot.open_share());
        // A robot behind the shooter does not block.
        let behind = best_shot(Vec2::new(2500.0, 0.0), POST_A, POST_B, &[Vec2::new(2000.0, 0.0)], 110.0);
        assert!((behind.open_share() - 1.0).abs() < 1e-9);
    }

    /// A robot on the lane closes it; one far away leaves it open.
    #[test]
    fn lane_clearance_cases() {
        let (a, b) = (Vec2::ZERO, Vec2::new(2000.0, 0.0));
        assert_eq!(lane_clearance(a, b, &[Vec2::new(1000.0, 0.0)], 110.0, 200.0), 0.0);
        assert_eq!(lane_clearance(a, b, &[Vec2::new(1000.0, 900.0)], 110.0, 200.0), 1.0);
    }

    /// Short trips never reach top speed; long ones do; the ball stops where its speed runs out.
    #[test]
    fn travel_and_roll() {
        let t = travel_time_s(Vec2::ZERO, Vec2::new(1000.0, 0.0), 3000.0, 4000.0);
        assert!((t - 2.0 * (1000.0f64 / 4000.0).sqrt()).abs() < 1e-9);
        let end = ball_after(Vec2::ZERO, Vec2::new(1000.0, 0.0), 500.0, 10.0);
        assert!((end.x - 1000.0).abs() < 1e-9, "{end:?}");
    }
}
