//! Single-robot behaviours: go to a point, face, get the ball, dribble,
//! kick, receive, block, mark and the goalie. Each turns the situation into
//! an [`Intent`] that the planner and motion control carry out.

use super::Ctx;
use super::eval::{Shot, ball_after, best_shot, travel_time_s};
use crate::Side;
use crate::geom::{Vec2, wrap_angle};

/// What one robot is to do this tick, before path planning.
#[derive(Debug, Clone, PartialEq)]
pub struct Intent {
    /// The robot.
    pub robot_id: u8,
    /// Where to go, field frame.
    pub target: Vec2,
    /// Heading to turn to, radians.
    pub face_rad: f64,
    /// Speed limit for this move, millimetres per second.
    pub max_speed_mm_per_s: f64,
    /// Kick speed if the ball is on the kicker, millimetres per second; 0 for none.
    pub kick_mm_per_s: f64,
    /// Dribbler on.
    pub dribble: bool,
    /// Clearance to keep from the ball, millimetres (0: the ball may be touched).
    pub avoid_ball_mm: f64,
    /// Keep out of both defence areas (everyone but the goalie).
    pub avoid_defence_areas: bool,
    /// The half to stay in on the way (our own, before a kick-off), or `None` for the whole field.
    pub keep_to_half: Option<Side>,
    /// Drive straight at the target without planning (the last push onto the ball).
    pub direct: bool,
    /// Stop now (halt).
    pub halt: bool,
    /// How fast the target itself moves, field frame, millimetres per second (a rolling ball
    /// being chased): added to the command so the robot does not brake for a point that moves on.
    pub target_vel: Vec2,
    /// What the skill is doing, for the decision log.
    pub action: &'static str,
}

impl Intent {
    /// Go to `target` facing `face_rad` at full speed, keeping out of the defence areas.
    pub fn go_to(ctx: &Ctx, robot_id: u8, target: Vec2, face_rad: f64, action: &'static str) -> Intent {
        Intent {
            robot_id,
            target: ctx.legal_spot(target),
            face_rad,
            max_speed_mm_per_s: ctx.speed_limit(),
            kick_mm_per_s: 0.0,
            dribble: false,
            avoid_ball_mm: ctx.ball_clearance(),
            avoid_defence_areas: true,
            keep_to_half: ctx.kickoff_positions().then_some(ctx.own_side),
            direct: false,
            halt: false,
            target_vel: Vec2::ZERO,
            action,
        }
    }

    /// Stand still.
    pub fn halt(robot_id: u8, at: Vec2, heading_rad: f64) -> Intent {
        Intent {
            robot_id,
            target: at,
            face_rad: heading_rad,
            max_speed_mm_per_s: 0.0,
            kick_mm_per_s: 0.0,
            dribble: false,
            avoid_ball_mm: 0.0,
            avoid_defence_areas: true,
            keep_to_half: None,
            direct: true,
            halt: true,
            target_vel: Vec2::ZERO,
            action: "halt",
        }
    }
}

/// Where a ball handler sends the ball.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Aim {
    /// At the goal, through the widest open interval.
    Shot(Shot),
    /// To a team mate at a point, arriving at a receivable speed.
    Pass {
        /// Where the receiver waits.
        to: Vec2,
    },
    /// Just move it away from our goal.
    Clear {
        /// Somewhere up the field.
        to: Vec2,
    },
}

impl Aim {
    fn point(&self) -> Vec2 {
        match *self {
            Aim::Shot(s) => s.aim,
            Aim::Pass { to } | Aim::Clear { to } => to,
        }
    }
}

/// Whether robot `id` has the ball on its dribbler.
pub fn has_ball(ctx: &Ctx, id: u8) -> bool {
    let (Some(r), Some(ball)) = (ctx.our(id), ctx.ball) else { return false };
    let local = (ball - r.pos).rotate(-r.heading_rad);
    let g = &ctx.cfg.robot;
    local.x >= g.front_mm - 10.0 && local.x <= g.front_mm + g.ball_radius_mm + 12.0 && local.y.abs() <= 40.0
}

/// Where the ball can be met: the first point of its rolling path that a
/// robot at `from` reaches no later than the ball does (or where it stops).
pub fn intercept(ctx: &Ctx, from: Vec2) -> Vec2 {
    let Some(ball) = ctx.ball else { return from };
    let g = &ctx.cfg.robot;
    if ctx.ball_vel.norm() < 100.0 {
        return ball;
    }
    let mut last = ball;
    for k in 0..=40 {
        let t = f64::from(k) * 0.075;
        let at = ctx.cfg.field_clamp(ball_after(ball, ctx.ball_vel, ctx.cfg.ball_roll_decel_mm_per_s2, t), 0.0);
        if travel_time_s(from, at, g.max_speed_mm_per_s, g.max_accel_mm_per_s2) <= t + 0.05 {
            return at;
        }
        last = at;
    }
    last
}

/// Get the ball onto the dribbler, turn to the aim and kick: the ball
/// handler's state machine, whose state is read from the world every tick
/// (approach, push, aim, kick), so a lost ball simply starts it over.
pub fn handle_ball(ctx: &Ctx, id: u8, aim: Aim) -> Intent {
    let Some(r) = ctx.our(id) else { return Intent::halt(id, Vec2::ZERO, 0.0) };
    let Some(ball_now) = ctx.ball else {
        return Intent::go_to(ctx, id, r.pos, r.heading_rad, "search");
    };
    let g = &ctx.cfg.robot;
    if has_ball(ctx, id) {
        let target = aim.point();
        let face = (target - r.pos).angle();
        let error = wrap_angle(face - r.heading_rad).abs();
        let (kick, tolerance, action) = match aim {
            Aim::Shot(s) => (g.max_kick_mm_per_s, (s.open_rad * 0.4).clamp(0.02, 0.1), "shoot"),
            Aim::Pass { to } => {
                // Arrive at about 1.5 m/s after rolling the distance.
                let d = to.dist(r.pos);
                let v = libm::sqrt(1500.0 * 1500.0 + 2.0 * ctx.cfg.ball_roll_decel_mm_per_s2 * d * 1.6);
                (v.min(g.max_kick_mm_per_s), 0.05, "pass")
            }
            Aim::Clear { .. } => (g.max_kick_mm_per_s * CLEAR_KICK_SHARE, 0.3, "clear"),
        };
        // Keep the ball pressed to the front, where the kicker reaches it.
        let contact = ball_now - Vec2::from_angle(r.heading_rad) * (g.front_mm + g.ball_radius_mm - 8.0);
        let mut intent = Intent::go_to(ctx, id, contact, face, action);
        intent.target = contact;
        intent.avoid_ball_mm = 0.0;
        intent.dribble = true;
        intent.direct = true;
        intent.max_speed_mm_per_s = 600.0;
        if error <= tolerance {
            intent.kick_mm_per_s = kick;
        } else {
            intent.action = "aim";
        }
        return intent;
    }
    let reach = g.front_mm + g.ball_radius_mm;
    if let Some(holder) = opponent_on_ball(ctx) {
        return tackle(ctx, id, holder);
    }
    // Meet the ball a little ahead of where it is, but never further than half a second: a
    // far intercept point puts the robot in front of a ball that is still rolling towards it.
    let g_time = travel_time_s(r.pos, ball_now, g.max_speed_mm_per_s, g.max_accel_mm_per_s2).min(0.5);
    let ball = ctx.cfg.field_clamp(ball_after(ball_now, ctx.ball_vel, ctx.cfg.ball_roll_decel_mm_per_s2, g_time), 0.0);
    // Come in from the side away from where the ball goes next. The aim is taken once the
    // ball is on the dribbler, so a changing aim does not send the robot round and round.
    let goal_dir = (ctx.their_goal - ball).unit();
    let mut dir = match aim {
        Aim::Shot(_) => (aim.point() - ball).unit(),
        Aim::Pass { .. } | Aim::Clear { .. } => {
            let to_aim = (aim.point() - ball).unit();
            // Between the aim and the goal, so the robot can turn to either without losing it.
            (to_aim + goal_dir).unit()
        }
    };
    if dir == Vec2::ZERO {
        dir = goal_dir;
    }
    let behind = ball - dir * (reach + 70.0);
    let to_ball = ball - r.pos;
    let lateral = to_ball.cross(dir).abs();
    let aligned = wrap_angle(dir.angle() - r.heading_rad).abs() < 0.3;
    let behind_ball = to_ball.dot(dir) > reach * 0.5;
    if behind_ball && aligned && lateral < 70.0 && to_ball.norm() < reach + 250.0 {
        // On the line and facing the aim: drive through the ball with the dribbler on, faster
        // than it rolls away.
        let away_mm_per_s = ctx.ball_vel.dot(dir).max(0.0);
        let mut intent = Intent::go_to(ctx, id, ball_now + dir * 60.0, dir.angle(), "push");
        intent.target = ball_now + dir * (60.0 + away_mm_per_s * 0.2);
        intent.avoid_ball_mm = 0.0;
        intent.dribble = true;
        intent.direct = true;
        intent.max_speed_mm_per_s = 1200.0 + away_mm_per_s;
        intent.target_vel = ctx.ball_vel;
        return intent;
    }
    // Circle round the ball to the spot behind it; the planner keeps clear of the ball on the way.
    // Far from it, face where the robot is going: turning on the way only slows it.
    let face = if to_ball.norm() > 700.0 { (behind - r.pos).angle() } else { dir.angle() };
    let mut intent = Intent::go_to(ctx, id, behind, face, "approach");
    intent.avoid_ball_mm = if behind_ball && lateral < 150.0 { 0.0 } else { g.radius_mm + 60.0 };
    intent.dribble = to_ball.norm() < 400.0;
    // Moving with the ball, unless the spot behind it is in a defence area: the spot the robot
    // is sent to instead stays put, and the ball's velocity added to the command would carry the
    // robot after the ball into the area.
    let f = &ctx.cfg.field;
    if ![Side::Negative, Side::Positive]
        .into_iter()
        .any(|s| f.near_defence_area(s, behind.point(), ctx.area_margin_mm()))
    {
        intent.target_vel = ctx.ball_vel;
    }
    intent
}

/// The opponent holding the ball on its dribbler, if one is.
pub fn opponent_on_ball(ctx: &Ctx) -> Option<Vec2> {
    opponent_holding(ctx).map(|b| b.pos)
}

/// The opponent holding the ball on its dribbler, with its heading, if one is.
pub(super) fn opponent_holding<'a>(ctx: &'a Ctx) -> Option<&'a super::Body> {
    let ball = ctx.ball?;
    let g = &ctx.cfg.robot;
    ctx.theirs.iter().find(|b| {
        let local = (ball - b.pos).rotate(-b.heading_rad);
        local.x > 0.0 && local.x <= g.front_mm + g.ball_radius_mm + 30.0 && local.y.abs() <= 50.0
    })
}

/// Win the ball from an opponent who holds it: come round to the side of
/// our goal, then drive into the ball (a touch knocks it off a dribbler).
fn tackle(ctx: &Ctx, id: u8, holder: Vec2) -> Intent {
    let Some(r) = ctx.our(id) else { return Intent::halt(id, Vec2::ZERO, 0.0) };
    let ball = ctx.ball.unwrap_or(holder);
    let g = &ctx.cfg.robot;
    let guard = (ctx.own_goal - ball).unit();
    let goal_side = (r.pos - ball).dot(guard) > 0.0;
    let face = (ball - r.pos).angle();
    if goal_side && (r.pos - ball).unit().dot(guard) > 0.5 {
        let mut intent = Intent::go_to(ctx, id, ball, face, "tackle");
        intent.target = ball + (ball - r.pos).unit() * 40.0;
        intent.avoid_ball_mm = 0.0;
        intent.dribble = true;
        intent.direct = true;
        return intent;
    }
    // Meet it ahead, on its way to our goal: it moves while we get there.
    let holder_vel = ctx.theirs.iter().find(|b| b.pos == holder).map(|b| b.vel).unwrap_or(Vec2::ZERO);
    let lead_s = (r.pos.dist(ball) / g.max_speed_mm_per_s).min(0.6);
    let spot = ball + holder_vel * lead_s + guard * (g.radius_mm + g.front_mm + 150.0);
    let mut intent = Intent::go_to(ctx, id, spot, face, "tackle");
    intent.avoid_ball_mm = 0.0;
    intent
}

/// Wait at `spot` facing the ball; when the ball comes this way, step onto its line to take it.
pub fn receive(ctx: &Ctx, id: u8, spot: Vec2) -> Intent {
    let Some(r) = ctx.our(id) else { return Intent::halt(id, spot, 0.0) };
    let Some(ball) = ctx.ball else { return Intent::go_to(ctx, id, spot, 0.0, "wait") };
    let v = ctx.ball_vel;
    if v.norm() > 400.0 && (r.pos - ball).dot(v) > 0.0 {
        // The closest point of the ball's path to us.
        let dir = v.unit();
        let along = (r.pos - ball).dot(dir);
        let meet = ball + dir * along;
        let mut intent = Intent::go_to(ctx, id, meet, (-dir).angle(), "receive");
        intent.avoid_ball_mm = 0.0;
        intent.dribble = true;
        return intent;
    }
    Intent::go_to(ctx, id, spot, (ball - spot).angle(), "wait")
}

/// Stay between an opponent and the ball, goal side, to deny a pass and a shot.
pub fn mark(ctx: &Ctx, id: u8, opponent: Vec2) -> Intent {
    let ball = ctx.ball.unwrap_or(ctx.their_goal);
    let towards = ((ball - opponent).unit() + (ctx.own_goal - opponent).unit()).unit();
    let spot = opponent + towards * (ctx.cfg.robot.radius_mm * 2.0 + 120.0);
    Intent::go_to(ctx, id, spot, (ball - spot).angle(), "mark")
}

/// How far outside our defence area a slow ball is still the goalie's to clear, millimetres:
/// a field player touching it there would be partly inside the area.
const GOALIE_CLEARS_BEYOND_AREA_MM: f64 = 250.0;

/// The share of the kicker's top speed a clearance is kicked with.
const CLEAR_KICK_SHARE: f64 = 0.7;
/// How much nearer the ball than its own radius and the ball's the goalie comes out, millimetres:
/// no closer, or it runs into the robot holding the ball.
const GOALIE_BALL_GAP_MM: f64 = 80.0;
/// How far in front of the goal line the goalie comes out at most, millimetres (and never
/// beyond its defence area).
const GOALIE_MAX_OUT_MM: f64 = 500.0;
/// Over this much further out than allowed, the spot that would hide the goal fades back to
/// the line, millimetres: the goalie comes out as the ball comes near, not all at once.
const GOALIE_FADE_MM: f64 = 150.0;

/// Where the goalie hides as much of the goal mouth from `ball` as it can. On the bisector of
/// the angle the posts make from the ball, the whole mouth is hidden where a disc of the robot's
/// radius and the ball's just fills that angle; the goalie goes there when that is no further out
/// than [`GOALIE_MAX_OUT_MM`] and its defence area allow, and no nearer the ball than
/// [`GOALIE_BALL_GAP_MM`]. A ball further off moves the spot back towards `on_line` over
/// [`GOALIE_FADE_MM`] of the distance it would have to come out more; further still, `on_line`.
/// A ball one of our field players is nearer than any opponent is not faced: the goalie would
/// only stand in its way; nor one inside our defence area, where opponents may not play it and
/// the goalie, clearing it or back on its line, is better placed.
fn narrowing_spot(ctx: &Ctx, goalie_id: u8, ball: Vec2, on_line: Vec2) -> Vec2 {
    let f = &ctx.cfg.field;
    let g = &ctx.cfg.robot;
    let nearest_mm = |bodies: &[super::Body], but: Option<u8>| {
        bodies.iter().filter(|b| Some(b.robot_id) != but).map(|b| b.pos.dist(ball)).fold(f64::INFINITY, f64::min)
    };
    if nearest_mm(&ctx.ours, Some(goalie_id)) < nearest_mm(&ctx.theirs, None)
        || f.in_defence_area(ctx.own_side, ball.point())
    {
        return on_line;
    }
    let out = -ctx.own_goal.unit();
    let (u1, u2) = post_rays(ctx.own_goal, ball, f.goal_width_mm / 2.0 - g.ball_radius_mm);
    let bisector = (u1 + u2).unit();
    let sin_half = libm::sqrt(((1.0 - u1.dot(u2)) / 2.0).max(0.0));
    let along_out = bisector.dot(out);
    let ball_out_mm = (ball - ctx.own_goal).dot(out);
    let line_out_mm = (on_line - ctx.own_goal).dot(out);
    if sin_half < 1e-6 || along_out > -1e-6 || ball_out_mm <= line_out_mm {
        return on_line;
    }
    let block_mm = g.radius_mm + g.ball_radius_mm;
    let from_ball_mm = (block_mm / sin_half).max(block_mm + GOALIE_BALL_GAP_MM);
    let cover_out_mm = ball_out_mm + from_ball_mm * along_out;
    let max_out_mm = GOALIE_MAX_OUT_MM.min(f.defence_depth_mm - g.radius_mm - 20.0);
    let weight = (1.0 - (cover_out_mm - max_out_mm).max(0.0) / GOALIE_FADE_MM).clamp(0.0, 1.0);
    let spot_out_mm = cover_out_mm.min(max_out_mm);
    if weight <= 0.0 || spot_out_mm <= line_out_mm {
        return on_line;
    }
    let spot = ball + bisector * ((ball_out_mm - spot_out_mm) / -along_out);
    on_line + (spot - on_line) * weight
}

/// The unit rays from `ball` to the two posts of the goal centred on `goal`, taken
/// `half_width_mm` either side of its centre.
fn post_rays(goal: Vec2, ball: Vec2, half_width_mm: f64) -> (Vec2, Vec2) {
    ((goal + Vec2::new(0.0, -half_width_mm) - ball).unit(), (goal + Vec2::new(0.0, half_width_mm) - ball).unit())
}

/// The goalie: on the goal line where the ball would cross it, out to
/// narrow the angle, and clearing a slow ball in the defence area.
pub fn goalie(ctx: &Ctx, id: u8) -> Intent {
    let f = &ctx.cfg.field;
    let g = &ctx.cfg.robot;
    let Some(r) = ctx.our(id) else { return Intent::halt(id, ctx.own_goal, 0.0) };
    let ball = ctx.ball.unwrap_or(Vec2::ZERO);
    let v = ctx.ball_vel;
    let out = -ctx.own_goal.unit();
    let holder = opponent_holding(ctx);
    // A ball on the area's edge too: no field player may touch it there.
    let slow_in_area = v.norm() < 400.0
        && (f.in_defence_area(ctx.own_side, ball.point())
            || (holder.is_none() && f.near_defence_area(ctx.own_side, ball.point(), GOALIE_CLEARS_BEYOND_AREA_MM)));
    let mut intent = if slow_in_area && ctx.ball.is_some() {
        let to = Vec2::new(0.0, if ball.y >= 0.0 { f.half_width_mm() * 0.8 } else { -f.half_width_mm() * 0.8 });
        let mut intent = handle_ball(ctx, id, Aim::Clear { to });
        // The goalie may go into its own area, where the field players' spots are pushed out of.
        if intent.action == "approach" {
            let dir = (to - ball).unit();
            intent.target = ball - dir * (g.front_mm + g.ball_radius_mm + 70.0);
        }
        intent
    } else {
        let reach = f.goal_width_mm / 2.0 - g.radius_mm * 0.5;
        let line_x = ctx.own_goal.x + out.x * (g.radius_mm + 40.0);
        let free_rolling = holder.is_none() && v.norm() > 1000.0;
        let crossing = (v.x.abs() > 1e-6).then(|| (line_x - ball.x) / v.x).filter(|t| *t > 0.0 && *t < 1.5);
        let on_its_way = free_rolling && v.dot(-out) > 300.0;
        // A robot can only kick the way it faces: where its heading crosses our line.
        let faced = holder.and_then(|h| {
            let dir = Vec2::from_angle(h.heading_rad);
            (dir.x * out.x < -0.2).then(|| ball.y + dir.y * (line_x - ball.x) / dir.x)
        });
        let y = match (crossing, faced) {
            // A ball already on its way: be where it crosses the line.
            (Some(t), _) if on_its_way => ball.y + v.y * t,
            (_, Some(y)) if y.abs() < f.goal_width_mm / 2.0 + g.radius_mm => y,
            // Otherwise on the bisector of the angle the posts make from the ball.
            _ => {
                let (u1, u2) = post_rays(ctx.own_goal, ball, f.goal_width_mm / 2.0);
                let bisector = (u1 + u2).unit();
                if bisector.x.abs() > 1e-6 { ball.y + bisector.y * (line_x - ball.x) / bisector.x } else { 0.0 }
            }
        };
        let on_line = Vec2::new(line_x, y.clamp(-reach, reach));
        // A ball already on its way is met where it crosses the line; any other is faced from
        // out in front, where the goalie hides more of the goal.
        let spot = if crossing.is_some() && on_its_way { on_line } else { narrowing_spot(ctx, id, ball, on_line) };
        let mut intent = Intent::go_to(ctx, id, spot, (ball - r.pos).angle(), "guard");
        intent.target = spot;
        // The goalie keeps the distance from the ball in stops like everyone (its way back to
        // goal at half time crosses the centre spot).
        intent.avoid_ball_mm = ctx.ball_clearance();
        intent
    };
    intent.avoid_defence_areas = false;
    if ctx.ball_clearance() > 0.0 {
        intent.kick_mm_per_s = 0.0;
    }
    intent
}

/// The best shot at the goal from `from`, with every robot but the shooter as a blocker.
pub fn shot_from(ctx: &Ctx, from: Vec2, shooter: Option<u8>) -> Shot {
    shot_among(ctx, from, &shot_blockers(ctx, shooter))
}

/// The robots that may block a shot by `shooter`: theirs, then ours but the shooter.
pub(super) fn shot_blockers(ctx: &Ctx, shooter: Option<u8>) -> Vec<Vec2> {
    ctx.theirs
        .iter()
        .map(|b| b.pos)
        .chain(ctx.ours.iter().filter(|b| Some(b.robot_id) != shooter).map(|b| b.pos))
        .collect()
}

/// The best shot at the goal from `from` past `blockers`.
pub(super) fn shot_among(ctx: &Ctx, from: Vec2, blockers: &[Vec2]) -> Shot {
    let f = &ctx.cfg.field;
    let half_mouth = f.goal_width_mm / 2.0 - ctx.cfg.robot.ball_radius_mm - 20.0;
    let post_a = ctx.their_goal + Vec2::new(0.0, -half_mouth);
    let post_b = ctx.their_goal + Vec2::new(0.0, half_mouth);
    best_shot(from, post_a, post_b, blockers, ctx.cfg.robot.radius_mm + ctx.cfg.robot.ball_radius_mm)
}
