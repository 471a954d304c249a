//! The built-in team the simulator plays against: simple but competent.
//! A goalie on the line, one robot that chases the ball, dribbles it and
//! shoots, one that blocks the line to its own goal, and the rest in support
//! spots that follow the ball. It sees the simulator's truth (it is the
//! opponent, not our team) and obeys the referee: still on halt, away from
//! the ball on stop and the other side's restarts, its half on kick-offs,
//! and changes ends in the half-time break.

use super::firmware::DriveCommand;
use super::geom::{V2, wrap_angle};
use super::physics::{Physics, RobotBody};
use super::referee::{PlayState, defended_side};
use pipeline::{GameState, Team};

/// How the built-in team plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OpponentStyle {
    /// Goalie, one attacker, one blocker, the rest supporting.
    Balanced,
    /// Goalie and everyone else forward: two chase, shots from further out.
    Aggressive,
    /// Goalie, one attacker, everyone else between ball and goal.
    Defensive,
    /// Nobody moves (a team that stands still).
    Idle,
}

impl std::str::FromStr for OpponentStyle {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "balanced" => OpponentStyle::Balanced,
            "aggressive" => OpponentStyle::Aggressive,
            "defensive" => OpponentStyle::Defensive,
            "idle" => OpponentStyle::Idle,
            other => return Err(format!("{other:?} is not a style: balanced, aggressive, defensive or idle")),
        })
    }
}

/// Distance robots keep from the ball when they must, millimetres (rules: 500).
const KEEP_AWAY_MM: f64 = 600.0;
/// How far out a spot must be, in clearances, to be driven to round the ball: beyond the circle
/// the way round follows (1.25 clearances), with room to leave it.
const ROUNDING_REACH: f64 = 1.4;
/// How far from the ball robots wait in the half-time break, at least, millimetres: out of the
/// way round it.
const HALF_TIME_SPOT_MM: f64 = 1100.0;

/// The commands for every robot of `team`, in the order of `physics.robots`
/// filtered to that team (by robot id).
pub fn plan(
    team: Team,
    style: OpponentStyle,
    physics: &Physics,
    play: PlayState,
    stage: GameState,
) -> Vec<(u8, DriveCommand)> {
    let ours: Vec<&RobotBody> = physics.robots.iter().filter(|r| r.team == team && r.active).collect();
    if style == OpponentStyle::Idle || matches!(play, PlayState::Halt) || ours.is_empty() {
        return ours.iter().map(|r| (r.robot_id, DriveCommand::default())).collect();
    }
    let f = &physics.field;
    let own = defended_side(team, stage);
    let own_goal = V2::new(own.sign() * f.half_length_mm(), 0.0);
    let their_goal = -own_goal;
    let ball = physics.ball.pos;
    let spec = &physics.robot_spec;
    let goalie_id = ours.iter().map(|r| r.robot_id).min().unwrap_or(0);

    // The field robots nearest the ball chase it (two when aggressive).
    let mut by_distance: Vec<&RobotBody> = ours.iter().copied().filter(|r| r.robot_id != goalie_id).collect();
    by_distance.sort_by(|a, b| a.pos.dist(ball).total_cmp(&b.pos.dist(ball)).then(a.robot_id.cmp(&b.robot_id)));
    let attackers = if style == OpponentStyle::Aggressive { 2 } else { 1 };
    let shoot_range_mm = if style == OpponentStyle::Aggressive { 3500.0 } else { 2500.0 };

    let mut out = Vec::new();
    for r in &ours {
        let rank = by_distance.iter().position(|b| b.robot_id == r.robot_id);
        let cmd = match play {
            // The half-time break: over to the other end, round the ball, to the kick-off places.
            PlayState::Stop if stage == GameState::HalfTime => {
                let spot = if r.robot_id == goalie_id {
                    own_goal - own_goal.unit() * 150.0
                } else {
                    let kickoff = kickoff_spot(
                        r,
                        own,
                        f.half_length_mm(),
                        f.half_width_mm(),
                        f.centre_circle_radius_mm,
                        ours.len() as u8,
                    );
                    ball + (kickoff - ball).unit() * kickoff.dist(ball).max(HALF_TIME_SPOT_MM)
                };
                keep_away(r, ball, spot, spec.max_speed_mm_per_s * 0.5)
            }
            PlayState::Stop => {
                keep_away(r, ball, hold_spot(r, own_goal, ball, f.half_length_mm()), spec.max_speed_mm_per_s * 0.5)
            }
            PlayState::PrepareKickoff(kicker) | PlayState::Kickoff(kicker) => {
                let ours_to_kick = kicker == team;
                if ours_to_kick && rank == Some(0) {
                    if matches!(play, PlayState::Kickoff(_)) {
                        attack(r, ball, their_goal, physics, f64::INFINITY, true)
                    } else {
                        let behind = ball + (ball - their_goal).unit() * (spec.radius_mm + 120.0);
                        // Round the ball, not through it: a ball knocked before the start is a
                        // kick-off taken early, and it rolls into the other team's robots.
                        let clearance = spec.radius_mm + physics.ball_spec.radius_mm + 60.0;
                        let target = round_the_ball(r.pos, ball, behind, clearance);
                        go_to(r, target, (their_goal - ball).angle(), spec.max_speed_mm_per_s)
                    }
                } else {
                    // Own half, outside the centre circle.
                    let mut spot = kickoff_spot(
                        r,
                        own,
                        f.half_length_mm(),
                        f.half_width_mm(),
                        f.centre_circle_radius_mm,
                        ours.len() as u8,
                    );
                    if r.robot_id == goalie_id {
                        spot = own_goal - own_goal.unit() * 150.0;
                    }
                    // Round the ball, not through it: only the kicker may touch it.
                    keep_away(r, ball, spot, spec.max_speed_mm_per_s)
                }
            }
            PlayState::FreeKick(kicker) if kicker != team => {
                keep_away(r, ball, hold_spot(r, own_goal, ball, f.half_length_mm()), spec.max_speed_mm_per_s)
            }
            PlayState::FreeKick(_) | PlayState::Running => {
                if r.robot_id == goalie_id {
                    goalie(r, physics, own_goal)
                } else if rank.is_some_and(|k| k < attackers) {
                    attack(r, ball, their_goal, physics, shoot_range_mm, rank == Some(0))
                } else if style == OpponentStyle::Defensive || rank == Some(attackers) {
                    // Block the line from the ball to our goal, outside the defence area.
                    let back = (f.defence_depth_mm + spec.radius_mm + 150.0).max(ball.dist(own_goal) * 0.4);
                    let spot = own_goal
                        + (ball - own_goal).unit()
                            * back.min(ball.dist(own_goal) - 300.0).max(f.defence_depth_mm + 150.0);
                    go_to(r, spot, (ball - r.pos).angle(), spec.max_speed_mm_per_s)
                } else {
                    let spot = support_spot(r, ball, their_goal, f.half_width_mm());
                    go_to(r, spot, (ball - r.pos).angle(), spec.max_speed_mm_per_s)
                }
            }
            PlayState::Halt => DriveCommand::default(),
        };
        let cmd = if r.robot_id == goalie_id { cmd } else { keep_out_of_defence_areas(r, cmd, physics) };
        out.push((r.robot_id, cmd));
    }
    out
}

/// Field players may not enter either defence area (the rules): the part of
/// a command that would carry the robot into one within 0.2 s is taken out.
fn keep_out_of_defence_areas(r: &RobotBody, mut cmd: DriveCommand, physics: &Physics) -> DriveCommand {
    let f = &physics.field;
    let v_world = V2::new(cmd.forward_mm_per_s, cmd.left_mm_per_s).rotate(r.heading_rad);
    let ahead = r.pos + v_world * 0.2;
    let margin = physics.robot_spec.radius_mm + 20.0;
    let half_w = f.defence_width_mm / 2.0 + margin;
    let inner_x = f.half_length_mm() - f.defence_depth_mm - margin;
    if ahead.x.abs() <= inner_x || ahead.y.abs() >= half_w {
        return cmd;
    }
    // The outward normal of the area edge the robot is nearest to.
    let normal = if ahead.x.abs() - inner_x < half_w - ahead.y.abs() {
        V2::new(-ahead.x.signum(), 0.0)
    } else {
        V2::new(0.0, ahead.y.signum())
    };
    let inwards = -v_world.dot(normal);
    if inwards > 0.0 {
        let v = (v_world + normal * inwards).rotate(-r.heading_rad);
        cmd.forward_mm_per_s = v.x;
        cmd.left_mm_per_s = v.y;
    }
    cmd
}

/// The next point on the way from `from` to `to` that keeps `clearance_mm` from `ball`: `to`
/// itself when the straight line does; else, from further out, the point where the line from
/// `from` touches a circle a little wider than the clearance, and on that circle a point a step
/// further round it (the shorter way to `to`).
fn round_the_ball(from: V2, ball: V2, to: V2, clearance_mm: f64) -> V2 {
    let leg = to - from;
    let along = if leg.norm2() > 0.0 { ((ball - from).dot(leg) / leg.norm2()).clamp(0.0, 1.0) } else { 0.0 };
    if (from + leg * along).dist(ball) >= clearance_mm {
        return to;
    }
    let circle_mm = clearance_mm * 1.25;
    let (out, r) = ((from - ball).unit(), from.dist(ball));
    let at_rad = out.angle();
    let turn = wrap_angle((to - ball).angle() - at_rad);
    let sign = if turn >= 0.0 { 1.0 } else { -1.0 };
    if r > circle_mm * 1.02 {
        let touch_rad = (circle_mm / r).acos();
        return ball + V2::from_angle(at_rad + sign * touch_rad) * circle_mm;
    }
    // On the circle: round it, pulled back onto it from either side.
    let along_circle = V2::new(-out.y, out.x) * sign;
    let back_onto = out * ((circle_mm - r) / (0.1 * circle_mm));
    from + (along_circle + back_onto).unit() * 200.0
}

/// Drives towards `target` (field frame) facing `face_rad`, slowing to stop there.
fn go_to(r: &RobotBody, target: V2, face_rad: f64, max_speed: f64) -> DriveCommand {
    let d = target - r.pos;
    let dist = d.norm();
    // Speed that still stops in time at 2.5 m/s², and a gentle finish.
    let speed = (2.0 * 2500.0 * dist).sqrt().min(max_speed).min(dist * 4.0);
    let v_world = d.unit() * speed;
    let v_body = v_world.rotate(-r.heading_rad);
    let turn = wrap_angle(face_rad - r.heading_rad);
    DriveCommand {
        forward_mm_per_s: v_body.x,
        left_mm_per_s: v_body.y,
        omega_rad_per_s: (turn * 5.0).clamp(-6.0, 6.0),
        kick_mm_per_s: 0.0,
        dribble: false,
    }
}

fn keep_away(r: &RobotBody, ball: V2, spot: V2, max_speed: f64) -> DriveCommand {
    let away = r.pos - ball;
    if away.norm() < KEEP_AWAY_MM {
        let out = ball + away.unit() * (KEEP_AWAY_MM + 100.0);
        return go_to(r, out, (ball - r.pos).angle(), max_speed);
    }
    if spot.dist(ball) < KEEP_AWAY_MM {
        return go_to(r, r.pos, (ball - r.pos).angle(), max_speed);
    }
    // A spot beyond the ball (the other end, at half time) is reached round it, not through it;
    // not one within the circle the way round follows, which would be circled for ever.
    let clearance_mm = KEEP_AWAY_MM + 50.0;
    let target = if spot.dist(ball) > ROUNDING_REACH * clearance_mm {
        round_the_ball(r.pos, ball, spot, clearance_mm)
    } else {
        spot
    };
    go_to(r, target, (ball - r.pos).angle(), max_speed)
}

/// Get behind the ball, take it on the dribbler, turn to goal and shoot.
fn attack(r: &RobotBody, ball: V2, goal: V2, physics: &Physics, shoot_range_mm: f64, lead: bool) -> DriveCommand {
    let spec = &physics.robot_spec;
    let to_goal = (goal - ball).unit();
    let has_ball = physics.ball.held_by == Some((r.team, r.robot_id));
    if has_ball {
        // Aim at the middle of the goal, or at either half of it, whichever has a clear line.
        let half_mouth = physics.field.goal_width_mm / 2.0 - physics.ball_spec.radius_mm - 40.0;
        let aims = [goal, goal + V2::new(0.0, half_mouth * 0.6), goal - V2::new(0.0, half_mouth * 0.6)];
        let clear = aims.into_iter().find(|&a| line_is_clear(physics, r, ball, a));
        let target = clear.unwrap_or(goal);
        let aim = wrap_angle((target - r.pos).angle() - r.heading_rad);
        // Towards goal while dribbling; slower while turning so the ball stays on.
        let mut cmd = go_to(r, goal, (target - r.pos).angle(), spec.max_speed_mm_per_s * 0.5);
        cmd.dribble = true;
        if clear.is_some() && r.pos.dist(goal) < shoot_range_mm && aim.abs() < 0.06 {
            cmd.kick_mm_per_s = spec.max_kick_mm_per_s;
        }
        return cmd;
    }
    if !lead {
        // The second attacker waits for a rebound a metre off the ball, goal side.
        return go_to(
            r,
            ball + to_goal * 1000.0 + V2::new(0.0, 400.0),
            (ball - r.pos).angle(),
            spec.max_speed_mm_per_s,
        );
    }
    let behind = ball - to_goal * (spec.front_mm + physics.ball_spec.radius_mm + 60.0);
    let facing = (ball - r.pos).angle();
    let aligned = wrap_angle(to_goal.angle() - r.heading_rad).abs() < 0.25;
    let lateral = (r.pos - ball).cross(to_goal).abs();
    let on_line = (ball - r.pos).dot(to_goal) > 0.0 && lateral < 60.0;
    if on_line && aligned {
        // Drive through the ball with the dribbler on.
        let mut cmd = go_to(r, ball + to_goal * 50.0, to_goal.angle(), spec.max_speed_mm_per_s * 0.5);
        cmd.dribble = true;
        return cmd;
    }
    // Circle round to the spot behind the ball, keeping clear of it.
    let detour = if (r.pos - ball).dot(to_goal) > 0.0 {
        let side = if (r.pos - ball).cross(to_goal) > 0.0 { 1.0 } else { -1.0 };
        ball + to_goal.rotate(side * std::f64::consts::FRAC_PI_2) * 300.0
    } else {
        behind
    };
    go_to(r, detour, if detour == behind { to_goal.angle() } else { facing }, spec.max_speed_mm_per_s)
}

/// Whether a kick from `from` to `to` passes clear of every other robot.
fn line_is_clear(physics: &Physics, shooter: &RobotBody, from: V2, to: V2) -> bool {
    let d = to - from;
    let len = d.norm();
    let dir = d.unit();
    let margin = physics.robot_spec.radius_mm + physics.ball_spec.radius_mm + 20.0;
    physics.robots.iter().filter(|o| o.active && !(o.team == shooter.team && o.robot_id == shooter.robot_id)).all(|o| {
        let along = (o.pos - from).dot(dir);
        along < 0.0 || along > len || (o.pos - from).cross(dir).abs() > margin
    })
}

fn goalie(r: &RobotBody, physics: &Physics, own_goal: V2) -> DriveCommand {
    let f = &physics.field;
    let ball = physics.ball.pos;
    let ball_vel = physics.ball.vel;
    // Where the ball crosses our goal line if it keeps going, else where it is.
    let mut y = ball.y;
    if ball_vel.x * own_goal.x.signum() > 100.0 {
        let t = (own_goal.x - ball.x) / ball_vel.x;
        if t > 0.0 && t < 2.0 {
            y = ball.y + ball_vel.y * t;
        }
    }
    let reach = (f.goal_width_mm / 2.0 - 60.0).max(0.0);
    let y = y.clamp(-reach, reach);
    let line_x = own_goal.x - own_goal.x.signum() * (physics.robot_spec.radius_mm + 40.0);
    let slow_in_area = ball_vel.norm() < 300.0 && f.in_defence_area(defended_side_of(own_goal), ball.point());
    if slow_in_area {
        // Clear a ball that sits in our area.
        let away = V2::new(-own_goal.x.signum(), 0.0);
        let mut cmd = go_to(
            r,
            ball - away * (physics.robot_spec.front_mm + 30.0),
            away.angle(),
            physics.robot_spec.max_speed_mm_per_s,
        );
        if r.pos.dist(ball) < physics.robot_spec.front_mm + 60.0 {
            cmd = go_to(r, ball + away * 40.0, away.angle(), 1000.0);
            cmd.kick_mm_per_s = physics.robot_spec.max_kick_mm_per_s * 0.8;
        }
        return cmd;
    }
    go_to(r, V2::new(line_x, y), (ball - r.pos).angle(), physics.robot_spec.max_speed_mm_per_s)
}

fn defended_side_of(own_goal: V2) -> pipeline::Side {
    if own_goal.x < 0.0 { pipeline::Side::Negative } else { pipeline::Side::Positive }
}

fn hold_spot(r: &RobotBody, own_goal: V2, ball: V2, half_length: f64) -> V2 {
    // Stay where we are, but on our side of the ball.
    let mut spot = r.pos;
    if (spot.x - ball.x) * own_goal.x.signum() < 0.0 {
        spot.x = ball.x + own_goal.x.signum() * 300.0;
    }
    spot.x = spot.x.clamp(-half_length, half_length);
    spot
}

fn kickoff_spot(
    r: &RobotBody,
    own: pipeline::Side,
    half_length: f64,
    half_width: f64,
    circle: f64,
    per_team: u8,
) -> V2 {
    let row = f64::from(r.robot_id);
    let x = own.sign() * (circle + 300.0 + 350.0 * (row % 2.0)).min(half_length - 400.0).max(250.0);
    // Spread across the field's width, whatever the team size.
    let spacing = (2.0 * half_width - 400.0) / f64::from(per_team.max(2) - 1);
    let y = (row - f64::from(per_team.max(1) - 1) / 2.0) * spacing.min(450.0);
    V2::new(x, y)
}

fn support_spot(r: &RobotBody, ball: V2, their_goal: V2, half_width: f64) -> V2 {
    let lane = if r.robot_id.is_multiple_of(2) { 1.0 } else { -1.0 };
    let forward = (their_goal - ball).unit();
    let spot = ball + forward * 900.0 + forward.rotate(std::f64::consts::FRAC_PI_2) * (lane * 1000.0);
    let edge = (half_width - 200.0).max(0.0);
    V2::new(spot.x, spot.y.clamp(-edge, edge))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Walking the way round the ball step by step never comes closer than the clearance, and a
    /// clear straight line is taken as it is.
    #[test]
    fn the_way_round_the_ball_keeps_clear_of_it() {
        let (ball, to, clearance) = (V2::new(0.0, 0.0), V2::new(-210.0, 0.0), 170.0);
        assert_eq!(round_the_ball(V2::new(-900.0, 300.0), ball, to, clearance), to);
        for start in [V2::new(600.0, 0.0), V2::new(400.0, -50.0), V2::new(250.0, 200.0)] {
            let mut at = start;
            for _ in 0..400 {
                let next = round_the_ball(at, ball, to, clearance);
                at = at + (next - at).clamp_norm(10.0);
                assert!(at.dist(ball) >= clearance - 1e-9, "from {start:?} at {at:?}");
            }
            assert!(at.dist(to) < 1e-6, "from {start:?} ends at {at:?}");
        }
    }
}
