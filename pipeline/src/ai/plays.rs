//! Behaviours that may take several robots (the match, attack, passing
//! game, defence, marking, set pieces), and the assignment of robots to
//! them by success estimates with hysteresis.

use super::eval::{best_shot, lane_clearance, logistic, travel_time_s};
use super::skills::{self, Aim, Intent};
use super::{Body, Ctx, Phase, Play};
use crate::geom::{Vec2, wrap_angle};
use crate::{Alternative, DecisionNode, Side, TimeNs};
use std::collections::BTreeMap;

/// A pass in flight: the receiver keeps the ball-handling role until it arrives.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pass {
    receiver: u8,
    spot: Vec2,
    kicked_ns: TimeNs,
}

/// Longest a pass is waited for before it counts as lost.
const PASS_TIMEOUT: TimeNs = TimeNs::from_millis(2500);
/// Seconds of head start the current ball handler gets over a challenger.
const HANDLER_STICKINESS_S: f64 = 0.35;
/// Cost, in metres of travel, of giving a robot a different role.
const ROLE_CHANGE_COST_M: f64 = 0.6;

/// A role to fill: its name, its spot, and the opponent it watches (markers).
type Role = (&'static str, Vec2, Option<Vec2>);

/// What the behaviours remember from one tick to the next.
#[derive(Debug, Clone, Default)]
pub(super) struct Memory {
    handler: Option<u8>,
    attackers: Option<usize>,
    roles: BTreeMap<u8, &'static str>,
    receive_spots: Vec<Vec2>,
    pass: Option<Pass>,
}

fn node(behaviour: &str, robot_ids: &[u8], success_estimate: f64, reason: String) -> DecisionNode {
    let mut robot_ids = robot_ids.to_vec();
    robot_ids.sort_unstable();
    DecisionNode {
        behaviour: behaviour.to_string(),
        robot_ids,
        success_estimate: if success_estimate.is_finite() { success_estimate.clamp(0.0, 1.0) } else { 0.0 },
        reason,
        alternatives: vec![],
        children: vec![],
    }
}

fn leaf(intent: &Intent, estimate: f64) -> DecisionNode {
    node(intent.action, &[intent.robot_id], estimate, String::new())
}

/// The whole team for one tick: the root of the decision tree.
pub(super) fn root(ctx: &Ctx, mem: &mut Memory) -> (DecisionNode, Vec<Intent>) {
    let all: Vec<u8> = ctx.ours.iter().map(|b| b.robot_id).collect();
    let mut intents = Vec::new();
    if ctx.phase == Phase::Halt || all.is_empty() {
        for b in &ctx.ours {
            intents.push(Intent::halt(b.robot_id, b.pos, b.heading_rad));
        }
        return (node("halt", &all, 1.0, "the referee halted play".into()), intents);
    }
    let goalie_id = if all.contains(&ctx.cfg.goalie_id) { ctx.cfg.goalie_id } else { all[0] };
    let use_goalie = ctx.cfg.enabled("goalie");
    let field: Vec<u8> = all.iter().copied().filter(|&id| !use_goalie || id != goalie_id).collect();
    let mut children = Vec::new();
    if use_goalie {
        let g = skills::goalie(ctx, goalie_id);
        children.push(leaf(&g, goal_coverage(ctx, &[])));
        intents.push(g);
        mem.roles.insert(goalie_id, "goalie");
    }
    let (behaviour, reason) = match ctx.phase {
        Phase::Running
        | Phase::FreeKick { ours: true }
        | Phase::Kickoff { ours: true }
        | Phase::Penalty { ours: true } => {
            let (play, mut its) = running(ctx, mem, &field);
            children.push(play);
            intents.append(&mut its);
            ("match", format!("{}: the ball is ours to play", ctx.phase.name()))
        }
        _ => {
            let (play, mut its) = set_piece(ctx, mem, &field);
            children.push(play);
            intents.append(&mut its);
            ("match", format!("{}: positions for the restart", ctx.phase.name()))
        }
    };
    // Field players never drive straight into a defence area, whatever a skill asked.
    for intent in intents.iter_mut().filter(|i| i.avoid_defence_areas && !i.halt) {
        let legal = super::keep_out_of_defence_areas(&ctx.cfg.field, intent.target, ctx.area_margin_mm());
        if legal != intent.target {
            intent.target = legal;
            intent.direct = false;
            intent.kick_mm_per_s = 0.0;
            intent.target_vel = Vec2::ZERO;
        }
    }
    let estimate = children.iter().map(|c| c.success_estimate).fold(0.0, f64::max);
    let mut root = node(behaviour, &all, estimate, reason);
    root.children = children;
    (root, intents)
}

/// How far inside the field lines a robot out of view is sent, millimetres: well within the
/// cameras' sight, whatever its dead reckoning got wrong.
const BACK_IN_VIEW_INSET_MM: f64 = 300.0;
/// The speed it goes there at, millimetres per second: slow enough that its wheels do as told.
const BACK_IN_VIEW_MM_PER_S: f64 = 1000.0;

/// How far ahead of a robot reckoned in view, yet unseen, its target is set, millimetres: a point
/// it never reaches, so it keeps going until it is seen.
const SEARCH_AHEAD_MM: f64 = 500.0;
/// How long such a robot drives each leg of its search, seconds.
const SEARCH_LEG_S: f64 = 1.5;

/// Our robots out of every camera's view (each with the time since it was last seen): each drives
/// by dead reckoning to the nearest legal spot a little inside the field lines, where the cameras
/// see it again, facing as it is (a turn would add to the reckoning's error); still on a halt. A
/// robot the reckoning already puts there is not where it is reckoned, or not facing as reckoned
/// (a wall or a goal held it, or a collision turned it): pushed into the pocket between a goal
/// and the wall behind it, its commands taken the wrong way round held it there for good. It
/// searches instead: legs a quarter turn apart, the first towards the centre spot, so whatever its
/// heading is off by, one leg leads within 45 degrees of the way into the field.
pub(super) fn back_into_view(ctx: &Ctx, unseen: &[(Body, TimeNs)]) -> (DecisionNode, Vec<Intent>) {
    let ids: Vec<u8> = unseen.iter().map(|(b, _)| b.robot_id).collect();
    let intents = unseen
        .iter()
        .map(|(b, age)| {
            if ctx.phase == Phase::Halt {
                return Intent::halt(b.robot_id, b.pos, b.heading_rad);
            }
            let mut spot = ctx.cfg.field_clamp(b.pos, ctx.cfg.field.boundary_mm + BACK_IN_VIEW_INSET_MM);
            let mut action = "back into view";
            if spot.dist(b.pos) < ctx.cfg.robot.radius_mm {
                let leg = (age.as_secs_f64() / SEARCH_LEG_S) as u32 % 4;
                let way = (-b.pos).unit().rotate(f64::from(leg) * std::f64::consts::FRAC_PI_2);
                spot = b.pos + way * SEARCH_AHEAD_MM;
                action = "search for a way into view";
            }
            let go = Intent::go_to(ctx, b.robot_id, spot, b.heading_rad, action);
            Intent { max_speed_mm_per_s: go.max_speed_mm_per_s.min(BACK_IN_VIEW_MM_PER_S), ..go }
        })
        .collect();
    let longest_s = unseen.iter().map(|(_, age)| age.as_secs_f64()).fold(0.0, f64::max);
    let reason = format!("out of every camera's view (up to {longest_s:.1} s): driven back into it by dead reckoning");
    (node("back_into_view", &ids, 1.0, reason), intents)
}

/// A field player's intent, unless it would touch the ball while partly inside a defence area
/// (a foul): then it holds off a little way back. A ball on our own area's edge is the goalie's.
/// Near the ball the touch is judged where the ball will be in half a second (a second while an
/// opponent dribbles it, as it keeps coming), and where the robot's own speed carries it before
/// it can stop: a robot that meets a ball rolling into an area, or runs at one beside it, cannot
/// break off at the last moment, least of all while an opponent shoves it along.
fn without_foul(ctx: &Ctx, intent: Intent) -> Intent {
    let (Some(ball), Some(me)) = (ctx.ball, ctx.our(intent.robot_id)) else { return intent };
    if !intent.avoid_defence_areas || intent.halt || intent.avoid_ball_mm > 0.0 {
        return intent;
    }
    let g = &ctx.cfg.robot;
    let reach = g.front_mm + g.ball_radius_mm;
    // Where the robot stands when it meets the ball: on it when close, else at its target; and,
    // driving straight through the ball, where that drive ends.
    let close = me.pos.dist(ball) < 400.0;
    let contact = if close { ball - (ball - me.pos).unit() * reach } else { intent.target };
    let near_area = |p: Vec2| {
        [Side::Negative, Side::Positive]
            .into_iter()
            .any(|side| ctx.cfg.field.near_defence_area(side, p.point(), g.radius_mm + FOUL_MARGIN_MM))
    };
    // A ball an opponent dribbles keeps coming: it is followed further, so that the robot holds off
    // before it is caught between that opponent and the area, not once it is.
    let carried_s = if skills::opponent_holding(ctx).is_some() { DRIBBLED_S } else { CARRIED_S };
    let carried_in = close && near_area(contact + ctx.ball_vel * carried_s);
    // Braking at the full rate from its speed now, the robot stops v² / 2a further on.
    let stopping_s = me.vel.norm() / (2.0 * g.max_accel_mm_per_s2.max(1.0));
    let run_in = close && near_area(contact + me.vel * stopping_s);
    let fouls = near_area(contact) || carried_in || run_in || (intent.direct && near_area(intent.target));
    if !fouls {
        return intent;
    }
    // Straight back from the ball, unless that is in the area (a robot caught between the ball
    // and the area, often pushed there): then the nearest spot round the ball clear of the areas,
    // not the legal point nearest the spot behind, which may lie across the ball.
    let away = (me.pos - ball).unit();
    let around =
        |k: usize| ball + away.rotate(k as f64 * std::f64::consts::TAU / HOLD_OFF_SPOTS as f64) * (reach + 300.0);
    let spot = (0..HOLD_OFF_SPOTS)
        .map(around)
        .filter(|q| ctx.legal_spot(*q).dist(*q) < 1.0)
        .min_by(|a, b| a.dist(me.pos).total_cmp(&b.dist(me.pos)))
        .unwrap_or_else(|| around(0));
    let mut held = Intent::go_to(ctx, intent.robot_id, spot, (ball - spot).angle(), "hold_off");
    held.avoid_ball_mm = held.avoid_ball_mm.max(g.radius_mm + 60.0);
    held
}

/// How far beyond the robot's radius a touch is kept from the defence areas, millimetres: what
/// vision's lag, a ball pushed on and a robot braking late take it further in.
const FOUL_MARGIN_MM: f64 = 30.0;
/// How far ahead, seconds, the ball's way is followed for a robot near it: about what a robot
/// carried along at the ball's speed needs to brake and turn away.
const CARRIED_S: f64 = 0.5;
/// [`CARRIED_S`] for a ball an opponent dribbles, seconds.
const DRIBBLED_S: f64 = 1.0;
/// Spots round the ball a robot holding off may take.
const HOLD_OFF_SPOTS: usize = 16;

/// The estimated chance that we get to the ball first.
fn ball_chance(ctx: &Ctx, handler: Option<u8>) -> f64 {
    let Some(ball) = ctx.ball else { return 0.5 };
    if handler.is_some_and(|h| skills::has_ball(ctx, h)) {
        return 0.95;
    }
    let g = &ctx.cfg.robot;
    let time = |p: Vec2| travel_time_s(p, ball, g.max_speed_mm_per_s, g.max_accel_mm_per_s2);
    let t_us = handler.and_then(|h| ctx.our(h)).map(|b| time(b.pos)).unwrap_or(f64::INFINITY);
    let t_them = ctx.theirs.iter().map(|b| time(b.pos)).fold(f64::INFINITY, f64::min);
    if t_us.is_infinite() {
        return 0.0;
    }
    if t_them.is_infinite() {
        return 0.95;
    }
    logistic((t_them - t_us) / 0.3).clamp(0.02, 0.95)
}

/// The value of a shot from `from`: the open share of the mouth, less with distance.
fn shot_quality(ctx: &Ctx, from: Vec2, shooter: Option<u8>) -> f64 {
    shot_quality_among(ctx, from, &skills::shot_blockers(ctx, shooter))
}

/// [`shot_quality`] with the blockers of [`skills::shot_blockers`] given, for many shots from one world.
fn shot_quality_among(ctx: &Ctx, from: Vec2, blockers: &[Vec2]) -> f64 {
    let shot = skills::shot_among(ctx, from, blockers);
    shot.open_share() * goal_distance_factor(ctx, from)
}

/// How a shot's quality falls off with its distance from their goal.
fn goal_distance_factor(ctx: &Ctx, from: Vec2) -> f64 {
    libm::exp(-from.dist(ctx.their_goal) / 3500.0)
}

/// The share of our goal's mouth the goalie and `blockers` cover from the ball.
fn goal_coverage(ctx: &Ctx, blockers: &[Vec2]) -> f64 {
    let Some(ball) = ctx.ball else { return 1.0 };
    let f = &ctx.cfg.field;
    let g = &ctx.cfg.robot;
    let half_mouth = f.goal_width_mm / 2.0;
    let post_a = ctx.own_goal + Vec2::new(0.0, -half_mouth);
    let post_b = ctx.own_goal + Vec2::new(0.0, half_mouth);
    let goalie_spot = ctx.own_goal + (ball - ctx.own_goal).unit() * (g.radius_mm + 40.0);
    let mut all = vec![goalie_spot];
    all.extend_from_slice(blockers);
    1.0 - best_shot(ball, post_a, post_b, &all, g.radius_mm + g.ball_radius_mm).open_share()
}

/// Spots where a team mate could take a pass and shoot, best first, at
/// least 1.2 m apart, near last tick's spots where they are as good.
///
/// The spots are a grid over the field, each scored by its shot, its distance
/// from the ball, its pass lane and the room around it. The shot is most of the
/// work, and most spots are never chosen: each spot is first scored as if its
/// shot were wide open (its open share is at most 1, and rounding keeps the
/// product no larger), and the spots are taken best first from a heap in which
/// a spot's true score replaces that bound once it comes to the top. The
/// result is the very list a full sort of the true scores would give.
fn receive_spots(ctx: &Ctx, mem: &Memory, count: usize) -> Vec<(Vec2, f64)> {
    let Some(ball) = ctx.ball else { return vec![] };
    let others: Vec<Vec2> = ctx.theirs.iter().map(|b| b.pos).collect();
    let blockers = skills::shot_blockers(ctx, None);
    let mut heap = std::collections::BinaryHeap::with_capacity(56);
    for spot in receive_grid(ctx) {
        let d_ball = spot.dist(ball);
        let far_enough = d_ball > 700.0;
        if !far_enough {
            continue; // too near the ball to be chosen, whatever its score
        }
        let reach = if (1000.0..4500.0).contains(&d_ball) { 1.0 } else { 0.3 };
        let lane = lane_clearance(ball, spot, &others, ctx.cfg.robot.radius_mm, 250.0);
        let crowd = others.iter().map(|o| o.dist(spot)).fold(f64::INFINITY, f64::min);
        let free = (crowd / 600.0).clamp(0.2, 1.0);
        let spot_score = SpotScore {
            distance_factor: goal_distance_factor(ctx, spot),
            rest: [reach, 0.3 + 0.7 * lane, free],
            near_last: mem.receive_spots.iter().any(|p| p.dist(spot) < 400.0),
        };
        heap.push(Scored { spot, q: spot_score.with_open_share(1.0), score: Some(spot_score) });
    }
    let mut chosen: Vec<(Vec2, f64)> = Vec::new();
    while chosen.len() < count
        && let Some(mut top) = heap.pop()
    {
        // Spots only come out of the heap in the order of their true scores, so one near a
        // spot already chosen is passed over now, as it would be once scored.
        if !chosen.iter().all(|(c, _)| c.dist(top.spot) >= 1200.0) {
            continue;
        }
        match top.score.take() {
            Some(score) => {
                let open = skills::shot_among(ctx, top.spot, &blockers).open_share();
                top.q = score.with_open_share(open);
                heap.push(top);
            }
            None => chosen.push((top.spot, top.q)),
        }
    }
    chosen
}

/// The grid of receiving spots, 8 along the field from just behind the centre line and 7 across,
/// each moved to where it is legal.
fn receive_grid<'a>(ctx: &'a Ctx<'a>) -> impl Iterator<Item = Vec2> + 'a {
    let f = &ctx.cfg.field;
    let s = (ctx.their_goal.x).signum();
    (0..8).flat_map(move |xi| {
        (0..7).map(move |yi| {
            let x = s * (-0.1 + 0.95 * f64::from(xi) / 7.0) * f.half_length_mm();
            let y = (-0.8 + 1.6 * f64::from(yi) / 6.0) * f.half_width_mm();
            ctx.legal_spot(Vec2::new(x, y))
        })
    })
}

/// A receiving spot's score but for its shot's open share.
#[derive(Debug, Clone, Copy)]
struct SpotScore {
    /// [`goal_distance_factor`] of the spot, as [`shot_quality_among`] multiplies it in.
    distance_factor: f64,
    /// Reach from the ball, pass lane, room around it: multiplied in in this order.
    rest: [f64; 3],
    /// Near one of last tick's spots: a head start.
    near_last: bool,
}

impl SpotScore {
    fn with_open_share(&self, open_share: f64) -> f64 {
        let mut q = open_share * self.distance_factor;
        for factor in self.rest {
            q *= factor;
        }
        if self.near_last { q + 0.03 } else { q }
    }
}

/// A receiving spot in the heap: its true score, or while `score` is still there, a bound of it.
#[derive(Debug, Clone, Copy)]
struct Scored {
    spot: Vec2,
    q: f64,
    score: Option<SpotScore>,
}

impl Ord for Scored {
    /// The better score first, and of equal scores the smaller x, then the smaller y.
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.q.total_cmp(&other.q).then(other.spot.x.total_cmp(&self.spot.x)).then(other.spot.y.total_cmp(&self.spot.y))
    }
}

impl PartialOrd for Scored {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl PartialEq for Scored {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other).is_eq()
    }
}

impl Eq for Scored {}

/// Opponents who could receive and shoot, most dangerous first (the one on the ball excluded).
fn threats(ctx: &Ctx) -> Vec<Vec2> {
    let Some(ball) = ctx.ball else { return vec![] };
    let on_ball = ctx.theirs.iter().min_by(|a, b| a.pos.dist(ball).total_cmp(&b.pos.dist(ball))).map(|b| b.robot_id);
    let mut t: Vec<(f64, Vec2)> = ctx
        .theirs
        .iter()
        .filter(|b| Some(b.robot_id) != on_ball && b.pos.dist(ctx.own_goal) < ctx.cfg.field.half_length_mm() * 1.1)
        .map(|b| (b.pos.dist(ctx.own_goal), b.pos))
        .collect();
    t.sort_by(|a, b| a.0.total_cmp(&b.0));
    t.into_iter().map(|(_, p)| p).collect()
}

/// The defence's spots for `k` robots: up to two blockers on the shot line, then markers.
fn defence_spots(ctx: &Ctx, k: usize, threats: &[Vec2]) -> Vec<(Vec2, &'static str, Option<Vec2>)> {
    let ball = ctx.ball.unwrap_or(Vec2::ZERO);
    let r = ctx.cfg.robot.radius_mm;
    let blockers = if ctx.cfg.enabled("marking") { k.min(2) } else { k };
    let mut spots = Vec::new();
    for i in 0..blockers {
        let offset = match (blockers, i) {
            (1, _) => 0.0,
            (_, 0) => r + 5.0,
            (_, 1) => -(r + 5.0),
            (_, i) => (i as f64 - 0.5) * 2.0 * r * if i % 2 == 0 { 1.0 } else { -1.0 },
        };
        spots.push((ctx.block_spot(ball, offset), "block", None));
    }
    for t in threats.iter().take(k - blockers) {
        spots.push((Vec2::ZERO, "mark", Some(*t)));
    }
    // Without threats enough, spare defenders stand on the shot line further out. Before a
    // kick-off that line ends at the ball on the centre spot, so they spread across our half
    // instead: robots coming home from the other half need not pass the ball to reach them.
    while spots.len() < k {
        let n = spots.len();
        let spot = if ctx.kickoff_positions() {
            let side = if n % 2 == 0 { 1.0 } else { -1.0 };
            let spacing = ctx.cfg.field.width_mm / 2.0 * KICKOFF_COVER_SPACING;
            let across = (ball - ctx.own_goal).unit().perp() * (side * spacing * (1 + n / 2) as f64);
            ctx.legal_spot(ctx.own_goal + (ball - ctx.own_goal) * 0.75 + across)
        } else {
            ctx.legal_spot(ctx.own_goal + (ball - ctx.own_goal) * (0.45 + 0.1 * n as f64))
        };
        spots.push((spot, "cover", None));
    }
    spots
}

/// Within this far beyond the distance to keep from a restart's ball, robots slow down, millimetres.
const NEAR_RESTART_BALL_MM: f64 = 600.0;
/// Of the turn towards our goal that would keep a robot clearing off from a restart's ball at
/// the same distance, the share it takes.
const CLEAR_OFF_TURN_SHARE: f64 = 0.5;
/// How far from the walls a robot clearing off from a restart's ball aims, millimetres.
const CLEAR_OFF_WALL_MM: f64 = 60.0;
/// The step between the turns tried, either way, when the way out of a restart's ball is into a
/// wall, radians.
const CLEAR_OFF_TURN_STEP_RAD: f64 = std::f64::consts::PI / 12.0;
/// How many of those steps are tried at most, either way (a half turn).
const CLEAR_OFF_TURNS: u32 = 12;
/// The speed they slow to, millimetres per second (the stop's limit).
const NEAR_RESTART_BALL_MM_PER_S: f64 = 1300.0;
/// The braking they plan with on the way there, mm/s²: half what the robots can, for the lag.
const NEAR_RESTART_BRAKE_MM_PER_S2: f64 = 2000.0;

/// How far apart spare defenders stand across our half before a kick-off, as a share of the
/// field's half width.
const KICKOFF_COVER_SPACING: f64 = 0.27;

fn defence_estimate(ctx: &Ctx, spots: &[(Vec2, &'static str, Option<Vec2>)], threats: &[Vec2]) -> f64 {
    let blocks: Vec<Vec2> = spots.iter().filter(|s| s.1 == "block").map(|s| s.0).collect();
    let marks = spots.iter().filter(|s| s.1 == "mark").count();
    let marked = if threats.is_empty() { 1.0 } else { marks as f64 / threats.len() as f64 };
    0.65 * goal_coverage(ctx, &blocks) + 0.35 * marked
}

/// The ball in play: one ball handler, an attack of `k` robots (handler,
/// passing game, support) and a defence with the rest, `k` chosen by the
/// success estimates weighted by whether we are on offence or defence.
fn running(ctx: &Ctx, mem: &mut Memory, field: &[u8]) -> (DecisionNode, Vec<Intent>) {
    let mut intents = Vec::new();
    if field.is_empty() {
        return (node("attack", &[], 0.0, "no field robots".into()), intents);
    }
    if let Some(p) = mem.pass
        && (ctx.now_ns - p.kicked_ns > PASS_TIMEOUT
            || !field.contains(&p.receiver)
            || skills::has_ball(ctx, p.receiver))
    {
        mem.pass = None;
    }
    // The ball handler: whoever meets the ball soonest, the current one with a head start.
    let g = &ctx.cfg.robot;
    let handler = best_handler(ctx, mem, field).unwrap_or(field[0]);
    let p_ball = ball_chance(ctx, Some(handler));
    let ball = ctx.ball.unwrap_or(Vec2::ZERO);
    let direct_q = shot_quality(ctx, ball, Some(handler));
    let spots = receive_spots(ctx, mem, field.len().saturating_sub(1));
    mem.receive_spots = spots.iter().map(|s| s.0).collect();
    let threats = threats(ctx);
    let in_their_half = ball.dot(-ctx.own_goal) > 0.0;
    let (offence_weight, situation) = if p_ball > 0.6 {
        (if in_their_half { 0.7 } else { 0.6 }, "offence")
    } else if p_ball < 0.4 {
        (if in_their_half { 0.45 } else { 0.35 }, "defence")
    } else {
        (0.5, "contest")
    };
    let zone = zone_name(ctx, ball);
    let situation_key = format!("{situation}_{zone}");
    // The play: passing unless experience says direct play does better here; a pass in flight is
    // played out.
    let play = if !ctx.cfg.enabled("passing_game") {
        Play::Direct
    } else if mem.pass.is_some() {
        Play::Passing
    } else {
        ctx.draws.map_or(Play::Passing, |d| d.play(&situation_key))
    };
    let passing = play == Play::Passing;
    let attack_prior = ctx.cfg.policy.factor("attack", &situation_key);
    let defence_prior = ctx.cfg.policy.factor("defence", &situation_key);
    let n = field.len();
    // Weigh every split of the field robots between attack and defence.
    let min_attack = 1;
    // With the ball in our half, two robots always stand in the wall (when there are enough).
    let wall = if ctx.cfg.enabled("defence") && !in_their_half { 2.min(n.saturating_sub(1)) } else { 0 };
    let max_attack = if ctx.cfg.enabled("defence") { n - wall } else { n.max(1) };
    let mut options: Vec<(usize, f64, f64, f64)> = Vec::new();
    for k in min_attack..=max_attack {
        let mut miss = 1.0 - direct_q;
        for (_, q) in spots.iter().take(k - 1) {
            miss *= 1.0 - if passing { 0.7 * q } else { 0.2 * q };
        }
        let attack = (p_ball * (1.0 - miss) * attack_prior).clamp(0.0, 1.0);
        let defence = if ctx.cfg.enabled("defence") {
            let ds = defence_spots(ctx, n - k, &threats);
            (defence_estimate(ctx, &ds, &threats) * defence_prior).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let score = offence_weight * attack + (1.0 - offence_weight) * defence;
        options.push((k, score, attack, defence));
    }
    // Learnt experience: each split's estimate scaled by its drawn success rate against the others'.
    let mut learnt = Vec::new();
    if let Some(draws) = ctx.draws {
        let ks: Vec<usize> = options.iter().map(|o| o.0).collect();
        learnt = draws.factors(&situation_key, &ks);
        for (o, f) in options.iter_mut().zip(&learnt) {
            o.1 *= f;
        }
    }
    // The current split wins unless another beats it by the hysteresis margin.
    let biased = |o: &(usize, f64, f64, f64)| o.1 + if mem.attackers == Some(o.0) { ctx.cfg.hysteresis } else { 0.0 };
    let best = options
        .iter()
        .copied()
        .max_by(|a, b| biased(a).total_cmp(&biased(b)).then(b.0.cmp(&a.0)))
        .unwrap_or((1, 0.0, 0.0, 0.0));
    // Kept by the margin: the current split won only thanks to its bonus.
    let unbiased_best = options.iter().map(|o| o.1).fold(f64::NEG_INFINITY, f64::max);
    let kept = mem.attackers == Some(best.0) && best.1 < unbiased_best;
    let (k_attack, score, attack_est, defence_est) = best;
    mem.attackers = Some(k_attack);
    mem.handler = Some(handler);

    // Spots for everyone but the handler, and who goes where.
    let mut roles: Vec<Role> = Vec::new();
    for (spot, _) in spots.iter().take(k_attack - 1) {
        roles.push((if passing { "receive" } else { "support" }, *spot, None));
    }
    let d_spots = if ctx.cfg.enabled("defence") { defence_spots(ctx, n - k_attack, &threats) } else { vec![] };
    for (spot, name, threat) in &d_spots {
        roles.push((name, *spot, *threat));
    }
    let others: Vec<u8> = field.iter().copied().filter(|&id| id != handler).collect();
    // Robots left over (no attack spot found) support near the ball.
    while roles.len() < others.len() {
        let spot =
            ctx.legal_spot(ball + (ctx.their_goal - ball).unit() * 1500.0 + Vec2::new(0.0, 600.0 * roles.len() as f64));
        roles.push(("support", spot, None));
    }
    let assignment = assign(ctx, mem, &others, &roles);

    // The handler's aim: a shot, or a pass to the best receiver when that is clearly better.
    let mut aim = Aim::Shot(skills::shot_from(ctx, ball, Some(handler)));
    let mut aim_reason = format!("shot quality {direct_q:.2}");
    let mut pass_to = None;
    let kickoff = ctx.phase == Phase::Kickoff { ours: true };
    let blockers: Vec<Vec2> = ctx.theirs.iter().map(|b| b.pos).collect();
    if passing {
        let best_receiver = assignment
            .iter()
            .filter(|(_, role)| role.0 == "receive")
            .map(|(id, role)| {
                let lane = lane_clearance(ball, role.1, &blockers, g.radius_mm, 250.0);
                (*id, role.1, 0.7 * lane * shot_quality(ctx, role.1, Some(*id)))
            })
            .max_by(|a, b| a.2.total_cmp(&b.2).then(b.0.cmp(&a.0)));
        if let Some((receiver, spot, value)) = best_receiver
            && !kickoff
            && value > 0.2
            && value > direct_q * 2.0
            && direct_q < 0.06
        {
            aim = Aim::Pass { to: spot };
            aim_reason = format!("pass to {receiver}: value {value:.2} over shot {direct_q:.2}");
            pass_to = Some(receiver);
        }
    }
    if kickoff {
        // The receivers wait in our half until the ball is in play: play it forward into space.
        let forward = (ctx.their_goal - ball).unit();
        let side = if receive_side(ctx, &assignment) >= 0.0 { 1.0 } else { -1.0 };
        let to = ctx.legal_spot(ball + forward * 1200.0 + forward.perp() * (side * 700.0));
        aim = Aim::Pass { to };
        aim_reason = "kick-off: play it forward".into();
    } else if direct_q < 0.02 && ball.dist(ctx.their_goal) > 2500.0 && !matches!(aim, Aim::Pass { .. }) {
        // Nothing open from here: carry it forward first.
        let to = ctx.legal_spot(ball + (ctx.their_goal - ball).unit() * 800.0);
        aim = Aim::Pass { to };
        aim_reason = "no open shot: play it forward".into();
    }
    let handler_intent = without_foul(ctx, skills::handle_ball(ctx, handler, aim));
    let mut handler_node = leaf(&handler_intent, attack_est);
    handler_node.behaviour = "ball_handler".into();
    handler_node.reason = format!("{}: {aim_reason}", handler_intent.action);
    // Once the pass is kicked, the receiver becomes the ball handler until it has the ball.
    if handler_intent.kick_mm_per_s > 0.0
        && let (Aim::Pass { to }, Some(receiver)) = (aim, pass_to)
    {
        mem.pass = Some(Pass { receiver, spot: to, kicked_ns: ctx.now_ns });
    }
    intents.push(handler_intent);
    mem.roles.insert(handler, "ball_handler");

    let mut attack_children = vec![handler_node];
    let mut passing_node: Option<DecisionNode> = None;
    let mut defence_children = Vec::new();
    let mut defence_ids = Vec::new();
    let mut attack_ids = vec![handler];
    for (id, (role, spot, threat)) in &assignment {
        let intent = match *role {
            "receive" => {
                let spot = match mem.pass {
                    Some(p) if p.receiver == *id => p.spot,
                    _ => *spot,
                };
                skills::receive(ctx, *id, spot)
            }
            "support" => skills::receive(ctx, *id, *spot),
            "block" | "cover" => {
                let mut i = Intent::go_to(ctx, *id, *spot, (ball - *spot).angle(), role);
                i.target = *spot;
                i
            }
            _ => skills::mark(ctx, *id, threat.unwrap_or(*spot)),
        };
        let mut intent = without_foul(ctx, intent);
        if kickoff {
            let s = ctx.own_side.sign();
            if intent.target.x * s < g.radius_mm + 50.0 {
                intent.target.x = s * (g.radius_mm + 50.0);
            }
        }
        mem.roles.insert(*id, role);
        let est = match *role {
            "receive" | "support" => spots.iter().find(|s| s.0 == *spot).map(|s| s.1).unwrap_or(0.0),
            _ => defence_est,
        };
        let child = leaf(&intent, est);
        match *role {
            "receive" => {
                attack_ids.push(*id);
                passing_node.get_or_insert_with(|| node("passing_game", &[], 0.0, String::new())).children.push(child);
            }
            "support" => {
                attack_ids.push(*id);
                attack_children.push(child);
            }
            _ => {
                defence_ids.push(*id);
                defence_children.push(child);
            }
        }
        intents.push(intent);
    }
    if let Some(mut p) = passing_node {
        let mut ids: Vec<u8> = p.children.iter().flat_map(|c| c.robot_ids.clone()).collect();
        ids.push(handler);
        ids.sort_unstable();
        p.robot_ids = ids;
        p.success_estimate = p.children.iter().map(|c| c.success_estimate).fold(0.0, f64::max).clamp(0.0, 1.0);
        p.reason = format!("{} receivers ready; handler {handler}", p.children.len());
        attack_children.push(p);
    }
    let mut attack = node(
        "attack",
        &attack_ids,
        attack_est,
        format!(
            "handler {handler} reaches the ball first with p {p_ball:.2}; play {}; situation {situation_key}",
            play.word()
        ),
    );
    attack.children = attack_children;
    let mut defence = node(
        "defence",
        &defence_ids,
        defence_est,
        format!("{} threats, goal coverage {:.2}", threats.len(), goal_coverage(ctx, &[])),
    );
    defence.children = defence_children;
    let mut split = node(
        "attack_defence",
        field,
        score.clamp(0.0, 1.0),
        format!(
            "{k_attack} attacking, {} defending scored {score:.3} ({situation}, offence weight {offence_weight:.2}{}{})",
            n - k_attack,
            if options.len() == 1 {
                ", the only option"
            } else if kept {
                ", kept: no other split beats it by the hysteresis margin"
            } else {
                ""
            },
            match options.iter().position(|o| o.0 == k_attack).and_then(|i| learnt.get(i)) {
                Some(f) if *f != 1.0 => format!("; learnt factor {f:.2}"),
                _ => String::new(),
            }
        ),
    );
    let mut alternatives: Vec<Alternative> = options
        .iter()
        .filter(|o| o.0 != k_attack)
        .map(|o| Alternative {
            behaviour: format!("attack {} + defence {}", o.0, n - o.0),
            robot_ids: field.to_vec(),
            success_estimate: if o.1.is_finite() { o.1.clamp(0.0, 1.0) } else { 0.0 },
        })
        .collect();
    alternatives.sort_by(|a, b| b.success_estimate.total_cmp(&a.success_estimate).then(a.behaviour.cmp(&b.behaviour)));
    split.alternatives = alternatives;
    split.children = vec![attack];
    if !defence_ids.is_empty() {
        split.children.push(defence);
    }
    (split, intents)
}

/// Which side (+ left of the attacking direction, − right) our receivers mostly stand.
fn receive_side(ctx: &Ctx, assignment: &[(u8, Role)]) -> f64 {
    let ball = ctx.ball.unwrap_or(Vec2::ZERO);
    let forward = (ctx.their_goal - ball).unit();
    assignment
        .iter()
        .filter(|(_, r)| r.0 == "receive" || r.0 == "support")
        .filter_map(|(id, _)| ctx.our(*id))
        .map(|b| (b.pos - ball).dot(forward.perp()))
        .sum()
}

fn zone_name(ctx: &Ctx, ball: Vec2) -> &'static str {
    let third = ctx.cfg.field.length_mm / 3.0;
    let from_own = ball.dist(ctx.own_goal).min(ctx.cfg.field.length_mm);
    if from_own < third {
        "own_third"
    } else if from_own < 2.0 * third {
        "middle"
    } else {
        "their_third"
    }
}

/// The robot of `ids` with the lowest handler cost (the lower id on a tie).
fn best_handler(ctx: &Ctx, mem: &Memory, ids: &[u8]) -> Option<u8> {
    ids.iter().copied().min_by(|&a, &b| handler_cost(ctx, mem, a).total_cmp(&handler_cost(ctx, mem, b)).then(a.cmp(&b)))
}

fn handler_cost(ctx: &Ctx, mem: &Memory, id: u8) -> f64 {
    let Some(b) = ctx.our(id) else { return f64::INFINITY };
    if mem.pass.is_some_and(|p| p.receiver == id) {
        return -10.0;
    }
    let g = &ctx.cfg.robot;
    let holder = skills::opponent_holding(ctx);
    let contested = holder.is_some();
    // Against a ball on an opponent's dribbler the race is to the goal side of it, where the
    // dribbler will be: it comes on towards a robot in front of it and gets away from one beside
    // or behind it, so a robot waiting in its way meets it first.
    let mut t = match (holder, ctx.ball) {
        (Some(h), Some(ball)) => {
            let meet = ball + (ctx.own_goal - ball).unit() * 300.0;
            meet_moving_s(b.pos, meet, h.vel, g.max_speed_mm_per_s, g.max_accel_mm_per_s2)
        }
        _ => travel_time_s(b.pos, skills::intercept(ctx, b.pos), g.max_speed_mm_per_s, g.max_accel_mm_per_s2),
    };
    if let Some(ball) = ctx.ball {
        let dir = (ctx.their_goal - ball).unit();
        // Coming from the goal side of a loose ball costs a detour round it.
        if !contested && (b.pos - ball).dot(dir) > 0.0 {
            t += 0.4;
        }
        if ctx.cfg.field.in_defence_area(ctx.own_side, ball.point()) {
            t += 5.0;
        }
        // A blocker leaves the shot line only for a ball close to it: the wall in front of the
        // defence area is what stops shots. A dribbler coming at it is met further out: a wall
        // that only gives way before it lets it walk up to the area and shoot.
        let reach_mm = if contested && (b.pos - ball).dot(-dir) > 0.0 { BLOCKER_MEETS_DRIBBLER_MM } else { 600.0 };
        if mem.roles.get(&id).is_some_and(|r| *r == "block") && b.pos.dist(ball) > reach_mm {
            t += 2.0;
        }
    }
    if mem.handler == Some(id) {
        t -= HANDLER_STICKINESS_S;
    }
    t
}

/// How close a dribbler coming at a blocker gets before the blocker goes out to it, millimetres.
const BLOCKER_MEETS_DRIBBLER_MM: f64 = 1500.0;

/// When a robot at `from` can be at a point that starts at `start` and moves at `vel`: the
/// first of 50 ms steps up to 3 s at which the way there takes no longer (3 s and beyond: the
/// travel time to where the point is then).
fn meet_moving_s(from: Vec2, start: Vec2, vel: Vec2, speed_mm_per_s: f64, accel_mm_per_s2: f64) -> f64 {
    const STEP_S: f64 = 0.05;
    for k in 0..=60 {
        let t = f64::from(k) * STEP_S;
        if travel_time_s(from, start + vel * t, speed_mm_per_s, accel_mm_per_s2) <= t {
            return t;
        }
    }
    3.0 + travel_time_s(from, start + vel * 3.0, speed_mm_per_s, accel_mm_per_s2)
}

/// Robots to roles at the least total travel, a role change costing extra;
/// exhaustive for the team sizes we play (at most 7! orders), greedy beyond.
fn assign(ctx: &Ctx, mem: &Memory, robots: &[u8], roles: &[Role]) -> Vec<(u8, Role)> {
    let n = robots.len().min(roles.len());
    let spot_of = |r: &Role| r.2.unwrap_or(r.1);
    let cost = |robot: u8, role: &Role| {
        let Some(b) = ctx.our(robot) else { return 1e9 };
        let change = if mem.roles.get(&robot).is_some_and(|r| *r == role.0) { 0.0 } else { ROLE_CHANGE_COST_M };
        b.pos.dist(spot_of(role)) / 1000.0 + change
    };
    // Every robot's cost for every role, once: the search below visits each pair many times.
    let m = roles.len();
    let costs: Vec<f64> =
        robots[..n].iter().flat_map(|&robot| roles.iter().map(move |role| cost(robot, role))).collect();
    let cost = |i: usize, role: usize| costs[i * m + role];
    let mut order: Vec<usize> = (0..roles.len()).collect();
    let mut best: Vec<usize> = (0..n).collect();
    if robots.len() <= 7 && roles.len() <= 7 {
        let mut best_cost = f64::INFINITY;
        cheapest(&mut order, 0, n, -0.0, &cost, &mut best, &mut best_cost);
    } else {
        let mut free: Vec<usize> = (0..roles.len()).collect();
        best.clear();
        for r in 0..n {
            let (i, _) = free
                .iter()
                .enumerate()
                .min_by(|a, b| cost(r, *a.1).total_cmp(&cost(r, *b.1)))
                .map(|(i, &role)| (i, role))
                .unwrap_or((0, 0));
            best.push(free.remove(i));
        }
    }
    (0..n).map(|i| (robots[i], roles[best[i]])).collect()
}

/// The order of the first `n` places of `items` (role indices, the robots' in turn) of least total
/// `cost`, into `best`; of orders within 1e-9 of each other the first met. Orders are met as
/// swapping each place with each later one in turn gives them, adding the costs place by place from
/// `spent` (the sum so far). A start that already costs as much as the best is not gone on with:
/// costs are never negative, so the places after it cannot bring the sum down, and the orders left
/// are met as they would have been.
fn cheapest(
    items: &mut [usize],
    k: usize,
    n: usize,
    spent: f64,
    cost: &impl Fn(usize, usize) -> f64,
    best: &mut [usize],
    best_cost: &mut f64,
) {
    if k == n {
        if spent < *best_cost - 1e-9 {
            *best_cost = spent;
            best.copy_from_slice(&items[..n]);
        }
        return;
    }
    if spent >= *best_cost - 1e-9 {
        return;
    }
    for i in k..items.len() {
        items.swap(k, i);
        cheapest(items, k + 1, n, spent + cost(k, items[k]), cost, best, best_cost);
        items.swap(k, i);
    }
}

/// The kicker's speed when it reaches its spot behind the ball, millimetres per second, and how
/// much faster it may go per millimetre still to go (per second).
const LINE_UP_SPEED_MM_PER_S: f64 = 500.0;
const LINE_UP_SPEED_PER_S: f64 = 1.5;

/// Stopped play and the other side's restarts: a defensive shape clear of
/// the ball; for our own restarts a kicker lines up behind it.
fn set_piece(ctx: &Ctx, mem: &mut Memory, field: &[u8]) -> (DecisionNode, Vec<Intent>) {
    let mut intents = Vec::new();
    let ball = ctx.ball.unwrap_or(Vec2::ZERO);
    let g = &ctx.cfg.robot;
    let ours_to_take = matches!(ctx.phase, Phase::PrepareKickoff { ours: true } | Phase::PreparePenalty { ours: true });
    let mut remaining: Vec<u8> = field.to_vec();
    let mut children = Vec::new();
    if ours_to_take && !remaining.is_empty() {
        let kicker = best_handler(ctx, mem, &remaining).unwrap_or(remaining[0]);
        remaining.retain(|&id| id != kicker);
        let dir = (ctx.their_goal - ball).unit();
        let mut spot = ball - dir * (g.front_mm + g.ball_radius_mm + 150.0);
        // The kicker may go into the centre circle before our kick-off, not into their half: a ball
        // knocked away before the restart is put back on the centre spot, so it is not followed.
        if matches!(ctx.phase, Phase::PrepareKickoff { ours: true }) && spot.x * ctx.own_side.sign() < 0.0 {
            spot.x = 0.0;
        }
        let mut intent = Intent::go_to(ctx, kicker, spot, dir.angle(), "line_up");
        intent.target = spot;
        intent.avoid_ball_mm = g.radius_mm + 40.0;
        // Slow on the last metre: the spot is a hand's width from the ball, and a robot that
        // arrives at speed overshoots by what vision and the radio lag and knocks the ball away
        // before the restart.
        if let Some(me) = ctx.our(kicker) {
            let slow = LINE_UP_SPEED_MM_PER_S + LINE_UP_SPEED_PER_S * me.pos.dist(spot);
            intent.max_speed_mm_per_s = intent.max_speed_mm_per_s.min(slow);
        }
        children.push(leaf(&intent, 0.5));
        intents.push(intent);
        mem.handler = Some(kicker);
        mem.roles.insert(kicker, "ball_handler");
    }
    let threats = threats(ctx);
    let spots = defence_spots(ctx, remaining.len(), &threats);
    let roles: Vec<Role> = spots
        .into_iter()
        .map(|(spot, name, threat)| match threat {
            Some(t) => (name, ctx.legal_spot(t + (ctx.own_goal - t).unit() * 300.0), Some(t)),
            None => (name, spot, None),
        })
        .collect();
    for (id, (name, spot, _)) in assign(ctx, mem, &remaining, &roles) {
        let mut intent = Intent::go_to(ctx, id, spot, (ball - spot).angle(), name);
        let keep = ctx.ball_clearance();
        if let Some(me) = ctx.our(id)
            && keep > 0.0
        {
            let dist_mm = me.pos.dist(ball);
            // Near a ball to keep clear of, slowly: a robot that comes past it fast cannot turn
            // round the distance in time. Further out, no faster than still brakes to that speed
            // by then, since a robot crossing the field at full speed needs metres to slow down.
            let braking_mm_per_s = libm::sqrt(
                NEAR_RESTART_BALL_MM_PER_S * NEAR_RESTART_BALL_MM_PER_S
                    + 2.0 * NEAR_RESTART_BRAKE_MM_PER_S2 * (dist_mm - keep - NEAR_RESTART_BALL_MM).max(0.0),
            );
            intent.max_speed_mm_per_s = intent.max_speed_mm_per_s.min(braking_mm_per_s);
            // Inside the distance to keep: out first, turned towards our own goal rather than
            // straight away from the ball (which near the centre spot would be into the other
            // half), but by half of what would keep the straight way out at the same distance:
            // at that whole turn the robot circles the ball, and what it lags behind its commands
            // takes it further in.
            if dist_mm < keep {
                let out_mm = keep + 80.0;
                let to_goal = (ctx.own_goal - ball).unit();
                let radial = (me.pos - ball).unit();
                let away = if radial == Vec2::ZERO {
                    to_goal
                } else {
                    let most = CLEAR_OFF_TURN_SHARE * libm::acos((dist_mm / out_mm).min(1.0));
                    radial.rotate(wrap_angle(to_goal.angle() - radial.angle()).clamp(-most, most))
                };
                // Against a wall (a ball restarted near a corner), that way is into it: then the
                // nearest turn that leads out into the room there is.
                let room = |p: Vec2| p == ctx.cfg.field_clamp(p, g.radius_mm + CLEAR_OFF_WALL_MM);
                let away = (0..=CLEAR_OFF_TURNS)
                    .flat_map(|k| [1.0, -1.0].map(|s| away.rotate(s * f64::from(k) * CLEAR_OFF_TURN_STEP_RAD)))
                    .find(|&a| room(ball + a * out_mm))
                    .unwrap_or(away);
                intent.target = ball + away * out_mm;
                intent.direct = true;
                intent.action = "clear_off";
            }
        }
        mem.roles.insert(id, name);
        children.push(leaf(&intent, 0.5));
        intents.push(intent);
    }
    mem.pass = None;
    let mut n = node(
        "set_piece",
        field,
        0.5,
        format!("{}: keep {:.0} mm from the ball", ctx.phase.name(), ctx.ball_clearance()),
    );
    n.children = children;
    (n, intents)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ai::{AiConfig, Body};
    use crate::rng::SeededRng;
    use crate::{FieldGeometry, Team};

    /// Every order of the first `n` places, as swapping each place with each later one gives them.
    fn every_order(items: &mut [usize], k: usize, n: usize, visit: &mut impl FnMut(&[usize])) {
        if k == n {
            visit(items);
            return;
        }
        for i in k..items.len() {
            items.swap(k, i);
            every_order(items, k + 1, n, visit);
            items.swap(k, i);
        }
    }

    proptest::proptest! {
        /// The pruned search picks the very order the exhaustive one does, ties (costs in steps of
        /// 0.1, and many equal) and unequal team sizes included, at the same total to the bit.
        #[test]
        fn the_cheapest_order_is_the_one_every_order_would_give(
            robots in 0usize..=7,
            roles in 0usize..=7,
            steps in proptest::collection::vec(0u8..6, 49),
        ) {
            let n = robots.min(roles);
            let cost = |i: usize, role: usize| f64::from(steps[i * 7 + role]) * 0.1;
            let mut want = (0..n).collect::<Vec<_>>();
            let mut want_cost = f64::INFINITY;
            every_order(&mut (0..roles).collect::<Vec<_>>(), 0, n, &mut |perm| {
                let c: f64 = (0..n).map(|i| cost(i, perm[i])).sum();
                if c < want_cost - 1e-9 {
                    want_cost = c;
                    want.copy_from_slice(&perm[..n]);
                }
            });
            let mut got = (0..n).collect::<Vec<_>>();
            let mut got_cost = f64::INFINITY;
            cheapest(&mut (0..roles).collect::<Vec<_>>(), 0, n, -0.0, &cost, &mut got, &mut got_cost);
            proptest::prop_assert_eq!(&got, &want);
            proptest::prop_assert_eq!(got_cost.to_bits(), want_cost.to_bits());
        }
    }

    /// The spots as first written: every spot scored in full, sorted, then taken in order.
    fn receive_spots_by_full_sort(ctx: &Ctx, mem: &Memory, count: usize) -> Vec<(Vec2, f64)> {
        let Some(ball) = ctx.ball else { return vec![] };
        let others: Vec<Vec2> = ctx.theirs.iter().map(|b| b.pos).collect();
        let blockers = skills::shot_blockers(ctx, None);
        let mut candidates = Vec::new();
        for spot in receive_grid(ctx) {
            let d_ball = spot.dist(ball);
            let reach = if (1000.0..4500.0).contains(&d_ball) { 1.0 } else { 0.3 };
            let lane = lane_clearance(ball, spot, &others, ctx.cfg.robot.radius_mm, 250.0);
            let crowd = others.iter().map(|o| o.dist(spot)).fold(f64::INFINITY, f64::min);
            let free = (crowd / 600.0).clamp(0.2, 1.0);
            let mut q = shot_quality_among(ctx, spot, &blockers) * reach * (0.3 + 0.7 * lane) * free;
            if mem.receive_spots.iter().any(|p| p.dist(spot) < 400.0) {
                q += 0.03;
            }
            candidates.push((spot, q));
        }
        candidates.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.x.total_cmp(&b.0.x)).then(a.0.y.total_cmp(&b.0.y)));
        let mut chosen: Vec<(Vec2, f64)> = Vec::new();
        for (spot, q) in candidates {
            if chosen.len() == count {
                break;
            }
            if chosen.iter().all(|(c, _)| c.dist(spot) >= 1200.0) && spot.dist(ball) > 700.0 {
                chosen.push((spot, q));
            }
        }
        chosen
    }

    fn body(robot_id: u8, rng: &mut SeededRng, half: (f64, f64)) -> Body {
        let pos = Vec2::new(rng.uniform(-half.0, half.0), rng.uniform(-half.1, half.1));
        Body { robot_id, pos, vel: Vec2::ZERO, heading_rad: 0.0 }
    }

    /// A point moving away is met later than one standing, one coming closer sooner, and the
    /// meeting time is when the travel there takes no longer.
    #[test]
    fn a_moving_point_is_met_where_it_will_be() {
        let (v, a) = (3000.0, 3000.0);
        let start = Vec2::new(1000.0, 0.0);
        let standing = meet_moving_s(Vec2::ZERO, start, Vec2::ZERO, v, a);
        let coming = meet_moving_s(Vec2::ZERO, start, Vec2::new(-1500.0, 0.0), v, a);
        let going = meet_moving_s(Vec2::ZERO, start, Vec2::new(1500.0, 0.0), v, a);
        assert!(coming < standing && standing < going, "{coming} {standing} {going}");
        assert!((standing - travel_time_s(Vec2::ZERO, start, v, a)).abs() <= 0.05);
        for (t, vel) in [(coming, -1500.0), (going, 1500.0)] {
            let there = start + Vec2::new(vel, 0.0) * t;
            assert!(travel_time_s(Vec2::ZERO, there, v, a) <= t, "{t}");
            let earlier = start + Vec2::new(vel, 0.0) * (t - 0.05);
            assert!(travel_time_s(Vec2::ZERO, earlier, v, a) > t - 0.05, "{t}");
        }
        // Out of reach in 3 s: 3 s and the way to where it is then.
        assert!(meet_moving_s(Vec2::ZERO, start, Vec2::new(5000.0, 0.0), v, a) > 3.0);
    }

    /// A dribbler coming up the field at a blocker in front of it is met by that blocker, not
    /// chased by the robot level with it, which it would get away from.
    #[test]
    fn a_blocker_in_its_way_meets_a_dribbler() {
        let field = FieldGeometry::division_b();
        let cfg = AiConfig::new(Team::Blue, Side::Negative, field.clone());
        let own_goal = Vec2::from(field.goal_centre(Side::Negative));
        // Their robot at x = -900 carrying the ball towards our goal (-x) at 1.5 m/s.
        let carrier = Body {
            robot_id: 5,
            pos: Vec2::new(-900.0, 300.0),
            vel: Vec2::new(-1500.0, 0.0),
            heading_rad: std::f64::consts::PI,
        };
        let ball = carrier.pos + Vec2::new(-(cfg.robot.front_mm + cfg.robot.ball_radius_mm), 0.0);
        let beside = Body {
            robot_id: 1,
            pos: ball + Vec2::new(0.0, 320.0),
            vel: Vec2::new(-1500.0, 0.0),
            heading_rad: std::f64::consts::PI,
        };
        let blocker = Body { robot_id: 2, pos: Vec2::new(-2000.0, 250.0), vel: Vec2::ZERO, heading_rad: 0.0 };
        let ctx = Ctx {
            cfg: &cfg,
            now_ns: TimeNs::from_secs(1),
            phase: Phase::Running,
            kickoff_next: false,
            own_side: Side::Negative,
            own_goal,
            their_goal: -own_goal,
            ball: Some(ball),
            ball_vel: carrier.vel,
            ours: vec![beside, blocker],
            theirs: vec![carrier],
            draws: None,
        };
        let mut mem = Memory::default();
        mem.roles.insert(2, "block");
        mem.handler = Some(1);
        assert_eq!(best_handler(&ctx, &mem, &[1, 2]), Some(2));
        // Far off, the blocker keeps the line.
        let far = Body { pos: Vec2::new(-3300.0, 250.0), ..blocker };
        let ctx = Ctx { ours: vec![beside, far], ..ctx };
        assert_eq!(best_handler(&ctx, &mem, &[1, 2]), Some(1));
    }

    /// Taking the spots best first, scoring each only when it could be next, gives exactly the
    /// spots and scores (to the bit) of scoring all of them and sorting, over random worlds with
    /// last tick's spots carried over, on both fields and both sides.
    #[test]
    fn receive_spots_match_a_full_sort() {
        let mut rng = SeededRng::new(11, 0);
        for (field, side) in [
            (FieldGeometry::division_b(), Side::Negative),
            (FieldGeometry::division_b(), Side::Positive),
            (FieldGeometry::small_2005(), Side::Negative),
        ] {
            let cfg = AiConfig::new(Team::Blue, side, field.clone());
            let half = (field.half_length_mm() + 200.0, field.half_width_mm() + 200.0);
            let own_goal = Vec2::from(field.goal_centre(side));
            let mut mem = Memory::default();
            for round in 0..300 {
                let n = 1 + round % 6;
                let ctx = Ctx {
                    cfg: &cfg,
                    now_ns: TimeNs::from_secs(1),
                    phase: Phase::Running,
                    kickoff_next: false,
                    own_side: side,
                    own_goal,
                    their_goal: -own_goal,
                    ball: Some(Vec2::new(rng.uniform(-half.0, half.0), rng.uniform(-half.1, half.1))),
                    ball_vel: Vec2::ZERO,
                    ours: (0..n as u8).map(|id| body(id, &mut rng, half)).collect(),
                    theirs: (0..n as u8).map(|id| body(id, &mut rng, half)).collect(),
                    draws: None,
                };
                let count = round % 6;
                let spots = receive_spots(&ctx, &mem, count);
                let expected = receive_spots_by_full_sort(&ctx, &mem, count);
                let bits = |s: &[(Vec2, f64)]| -> Vec<[u64; 3]> {
                    s.iter().map(|(p, q)| [p.x.to_bits(), p.y.to_bits(), q.to_bits()]).collect()
                };
                assert_eq!(bits(&spots), bits(&expected), "round {round}");
                mem.receive_spots = spots.iter().map(|s| s.0).collect();
            }
        }
    }
}
