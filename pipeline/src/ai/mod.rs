//! The behaviour AI of the seed: a hybrid of state machines and behaviour
//! objects, layered dynamically, with robots assigned by success estimates.
//!
//! Single-robot behaviours ([`skills`]: go to a point, get the ball,
//! dribble, kick, receive, block, mark, goalie) produce an [`Intent`] per
//! robot. Behaviours that may take several robots (attack, passing game,
//! defence, marking) weigh how many robots to take and which, each option
//! with a success estimate, and hand them on recursively. The split
//! between attack and defence is weighted by the game situation (offence or
//! defence), the current assignment wins ties by a margin so roles do not
//! thrash, and a [`Policy`] can scale each behaviour's estimate by a prior
//! learnt from past matches. Every tick's choice comes out as a
//! [`Decision`] tree: behaviour, robots, estimate, the alternatives and why
//! the winner won.
//!
//! ```
//! use pipeline::ai::{Ai, AiConfig};
//! use pipeline::{FieldGeometry, Possession, Side, Team, TimeNs, WorldState};
//!
//! let mut ai = Ai::new(AiConfig::new(Team::Blue, Side::Negative, FieldGeometry::division_b()));
//! let world = WorldState {
//!     now_ns: TimeNs::ZERO, robots: vec![], ball: None, possession: Possession::Free, stale_camera_ids: vec![],
//! };
//! let out = ai.tick(&world);
//! assert_eq!(out.decision.root.behaviour, "halt");
//! ```

mod eval;
mod game;
mod plays;
mod policy;
pub mod skills;

pub use eval::{Shot, ball_after, best_shot, lane_clearance, travel_time_s};
pub use game::{GameTracker, Phase};
pub use policy::{
    ArmChoice, BetaPosterior, CreditConfig, Draws, Epoch, ExperienceTracker, Learner, Outcome, Play, Policy, Sampling,
    arm_key, arm_name, named_arm_key, score_state,
};
pub use skills::Intent;

use crate::geom::Vec2;
use crate::{Decision, FieldGeometry, RefereeUpdate, Side, Team, TimeNs, WorldState};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;

/// The robots' and ball's dimensions and limits the behaviours plan with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotGeometry {
    /// Robot radius, millimetres.
    pub radius_mm: f64,
    /// Centre to the flat front (dribbler), millimetres.
    pub front_mm: f64,
    /// Ball radius, millimetres.
    pub ball_radius_mm: f64,
    /// Top speed, millimetres per second.
    pub max_speed_mm_per_s: f64,
    /// Acceleration, millimetres per second squared.
    pub max_accel_mm_per_s2: f64,
    /// Fastest kick, millimetres per second.
    pub max_kick_mm_per_s: f64,
}

impl RobotGeometry {
    /// A Division B robot and ball.
    pub fn division_b() -> RobotGeometry {
        RobotGeometry {
            radius_mm: 90.0,
            front_mm: 73.0,
            ball_radius_mm: 21.5,
            max_speed_mm_per_s: 3000.0,
            max_accel_mm_per_s2: 4000.0,
            max_kick_mm_per_s: 6500.0,
        }
    }
}

/// How the AI plays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AiConfig {
    /// Our team colour.
    pub our_team: Team,
    /// The side whose goal we defend in the first half.
    pub first_half_side: Side,
    /// Our goalie's robot id (the lowest id on the field if it is missing).
    pub goalie_id: u8,
    /// The field.
    pub field: FieldGeometry,
    /// Robot and ball.
    pub robot: RobotGeometry,
    /// The ball's rolling deceleration, millimetres per second squared.
    pub ball_roll_decel_mm_per_s2: f64,
    /// The margin by which the current assignment must be beaten to change.
    pub hysteresis: f64,
    /// Learnt priors.
    pub policy: Policy,
    /// Behaviours switched off (by name), to measure what each layer buys.
    pub disabled: BTreeSet<String>,
}

impl AiConfig {
    /// Defaults for a Division B team.
    pub fn new(our_team: Team, first_half_side: Side, field: FieldGeometry) -> AiConfig {
        AiConfig {
            our_team,
            first_half_side,
            goalie_id: 0,
            field,
            robot: RobotGeometry::division_b(),
            ball_roll_decel_mm_per_s2: 350.0,
            hysteresis: 0.04,
            policy: Policy::default(),
            disabled: BTreeSet::new(),
        }
    }

    /// Whether a behaviour may be used.
    pub fn enabled(&self, behaviour: &str) -> bool {
        !self.disabled.contains(behaviour)
    }

    /// `p` kept inside the walls, `margin_mm` in from them.
    pub fn field_clamp(&self, p: Vec2, margin_mm: f64) -> Vec2 {
        let f = &self.field;
        let hx = (f.half_length_mm() + f.boundary_mm - margin_mm).max(0.0);
        let hy = (f.half_width_mm() + f.boundary_mm - margin_mm).max(0.0);
        Vec2::new(p.x.clamp(-hx, hx), p.y.clamp(-hy, hy))
    }
}

/// A robot as the behaviours see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Robot id.
    pub robot_id: u8,
    /// Position.
    pub pos: Vec2,
    /// Velocity, millimetres per second.
    pub vel: Vec2,
    /// Heading, radians.
    pub heading_rad: f64,
}

/// Everything a behaviour looks at during one tick.
pub struct Ctx<'a> {
    /// The configuration.
    pub cfg: &'a AiConfig,
    /// The tick time.
    pub now_ns: TimeNs,
    /// The phase of play.
    pub phase: Phase,
    /// The stop ends in a kick-off, so robots go home already.
    pub kickoff_next: bool,
    /// The side we defend.
    pub own_side: Side,
    /// Our goal's centre.
    pub own_goal: Vec2,
    /// Their goal's centre.
    pub their_goal: Vec2,
    /// The ball, if seen.
    pub ball: Option<Vec2>,
    /// Ball velocity (zero if unseen).
    pub ball_vel: Vec2,
    /// Our robots on the field, by id.
    pub ours: Vec<Body>,
    /// Theirs, by id.
    pub theirs: Vec<Body>,
    /// This epoch's draws from the learnt posteriors (none without an adaptive policy).
    pub draws: Option<&'a Draws>,
}

impl Ctx<'_> {
    /// Our robot `id`.
    pub fn our(&self, id: u8) -> Option<&Body> {
        self.ours.iter().find(|b| b.robot_id == id)
    }

    /// Speed limit for the phase, millimetres per second (the rules cap it at 1.5 m/s while
    /// stopped; we keep 1.3 m/s for a margin).
    pub fn speed_limit(&self) -> f64 {
        match self.phase {
            Phase::Stop => 1300.0,
            _ => self.cfg.robot.max_speed_mm_per_s,
        }
    }

    /// How far to keep from the ball in this phase, millimetres (the rules say 500 mm when stopped or
    /// at the other side's restart; we keep 650 mm for a margin).
    pub fn ball_clearance(&self) -> f64 {
        match self.phase {
            Phase::Stop
            | Phase::FreeKick { ours: false }
            | Phase::PrepareKickoff { .. }
            | Phase::Kickoff { ours: false }
            | Phase::PreparePenalty { .. }
            | Phase::Penalty { ours: false } => 650.0,
            _ => 0.0,
        }
    }

    /// Whether field robots keep to our half, outside the centre circle: before and at their
    /// kick-off, and in the stop before any kick-off, which is the time there is to get home.
    pub fn kickoff_positions(&self) -> bool {
        matches!(self.phase, Phase::PrepareKickoff { .. } | Phase::Kickoff { ours: false })
            || (self.phase == Phase::Stop && self.kickoff_next)
    }

    /// How far a field robot's centre stays from the defence areas: its radius and
    /// [`AREA_KEEP_OUT_MM`], millimetres.
    pub(crate) fn area_margin_mm(&self) -> f64 {
        self.cfg.robot.radius_mm + AREA_KEEP_OUT_MM
    }

    /// `target` made legal for a field robot: inside the walls, out of both
    /// defence areas, clear of the ball when the phase says so, and in our
    /// half outside the centre circle before a kick-off.
    pub fn legal_spot(&self, target: Vec2) -> Vec2 {
        let g = &self.cfg.robot;
        let f = &self.cfg.field;
        let mut p = if target.is_finite() { target } else { Vec2::ZERO };
        p = self.cfg.field_clamp(p, f.boundary_mm);
        if self.kickoff_positions() {
            let s = self.own_side.sign();
            if p.x * s < g.radius_mm + 50.0 {
                p.x = s * (g.radius_mm + 50.0);
            }
            let r = f.centre_circle_radius_mm + g.radius_mm + 80.0;
            if p.norm() < r {
                p = if p.norm() > 1.0 { p.unit() * r } else { Vec2::new(s * r, 0.0) };
            }
        }
        p = keep_out_of_defence_areas(f, p, self.area_margin_mm());
        // No further out than the field lines: beyond them the cameras lose sight of a robot,
        // and a robot nobody sees cannot be sent back.
        p = self.cfg.field_clamp(p, f.boundary_mm);
        // The distance from the ball last, since the steps above can move a point back towards it:
        // of the points just outside that distance, the legal one nearest the target.
        if let Some(ball) = self.ball {
            let keep = self.ball_clearance();
            if keep > 0.0 && p.dist(ball) < keep {
                let kickoff = self.kickoff_positions();
                let legal = |q: Vec2| {
                    q == self.cfg.field_clamp(q, f.boundary_mm)
                        && q == keep_out_of_defence_areas(f, q, self.area_margin_mm())
                        && (!kickoff || q.x * self.own_side.sign() >= g.radius_mm + 50.0)
                };
                let best = (0..32)
                    .map(|k| ball + Vec2::from_angle(f64::from(k) * std::f64::consts::TAU / 32.0) * (keep + 20.0))
                    .filter(|q| legal(*q))
                    .min_by(|a, b| a.dist(p).total_cmp(&b.dist(p)));
                if let Some(q) = best {
                    p = q;
                }
            }
        }
        p
    }

    /// The spot on the line from `threat` to our goal, just outside our
    /// defence area, moved `offset_mm` sideways.
    pub fn block_spot(&self, threat: Vec2, offset_mm: f64) -> Vec2 {
        let f = &self.cfg.field;
        let g = &self.cfg.robot;
        let dir = (threat - self.own_goal).unit();
        let dir = if dir == Vec2::ZERO { -self.own_goal.unit() } else { dir };
        // Distance out of the goal centre to the defence area's edge along `dir`, plus a robot.
        let depth = f.defence_depth_mm;
        let half_w = f.defence_width_mm / 2.0;
        let along_x = if dir.x.abs() > 1e-9 { depth / dir.x.abs() } else { f64::INFINITY };
        let along_y = if dir.y.abs() > 1e-9 { half_w / dir.y.abs() } else { f64::INFINITY };
        let edge = along_x.min(along_y) + g.radius_mm + 60.0;
        // Step out to meet a threat up to a metre and a half beyond the area: a wall right in
        // front of the ball covers the most of the goal, and a dribbler runs into it.
        let out = ((threat - self.own_goal).norm() - (g.radius_mm + g.front_mm + 120.0)).clamp(edge, edge + 1500.0);
        let spot = self.own_goal + dir * out + dir.perp() * offset_mm;
        self.legal_spot(spot)
    }
}

/// How far beyond a robot's radius field players' targets stay from the defence areas,
/// millimetres: room for what a robot overshoots and is pushed by before it is partly inside.
const AREA_KEEP_OUT_MM: f64 = 120.0;

/// `p` moved out of both defence areas, grown by `margin_mm`.
fn keep_out_of_defence_areas(f: &FieldGeometry, p: Vec2, margin_mm: f64) -> Vec2 {
    let p = push_out_of_defence_area(f, Side::Negative, p, margin_mm);
    push_out_of_defence_area(f, Side::Positive, p, margin_mm)
}

/// `p` moved to the nearest point outside the defence area on `side`, grown by `margin_mm`.
fn push_out_of_defence_area(f: &FieldGeometry, side: Side, p: Vec2, margin_mm: f64) -> Vec2 {
    let s = side.sign();
    let depth = f.half_length_mm() - p.x * s;
    let inner = f.defence_depth_mm + margin_mm;
    let half_w = f.defence_width_mm / 2.0 + margin_mm;
    if depth > inner || p.y.abs() > half_w || depth < -f.boundary_mm {
        return p;
    }
    let to_front = inner - depth;
    let to_side = half_w - p.y.abs();
    if to_front <= to_side {
        Vec2::new(s * (f.half_length_mm() - inner), p.y)
    } else {
        Vec2::new(p.x, if p.y >= 0.0 { half_w } else { -half_w })
    }
}

/// What the AI decided at one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct AiOutput {
    /// The behaviour tree, for the log.
    pub decision: Decision,
    /// One intent per robot of ours on the field, by robot id.
    pub intents: Vec<Intent>,
}

/// The AI's state between ticks.
#[derive(Debug, Clone)]
pub struct Ai {
    config: AiConfig,
    game: GameTracker,
    memory: plays::Memory,
    /// The ball when last tracked, for when the tracker loses it.
    last_ball: Option<LastBall>,
    /// Sampling from and learning into the policy's posteriors (only for an adaptive policy).
    learner: Option<Learner>,
}

/// Where the ball was last tracked, who had it, and when.
#[derive(Debug, Clone, Copy)]
struct LastBall {
    at: Vec2,
    holder: Option<(Team, u8)>,
    seen_ns: TimeNs,
}

/// How long a lost ball is looked for where it was last seen (or on the robot that had it).
const LOST_BALL_MEMORY: TimeNs = TimeNs::from_millis(3000);

impl Ai {
    /// A fresh AI; an adaptive policy draws from seed 0.
    pub fn new(config: AiConfig) -> Ai {
        Ai::with_seed(config, 0)
    }

    /// A fresh AI whose policy draws come from `seed`.
    pub fn with_seed(config: AiConfig, seed: u64) -> Ai {
        let learner = config.policy.adaptive().then(|| Learner::new(&config.policy, config.our_team, seed));
        Ai {
            game: GameTracker::new(config.our_team, config.first_half_side),
            memory: plays::Memory::default(),
            last_ball: None,
            learner,
            config,
        }
    }

    /// The learning state, with an adaptive policy.
    pub fn learner(&self) -> Option<&Learner> {
        self.learner.as_ref()
    }

    /// The configuration.
    pub fn config(&self) -> &AiConfig {
        &self.config
    }

    /// The referee's view of the match.
    pub fn game(&self) -> &GameTracker {
        &self.game
    }

    /// Takes a referee command.
    pub fn on_referee(&mut self, update: &RefereeUpdate) {
        self.game.on_referee(update);
        if let Some(l) = &mut self.learner {
            l.on_referee(update);
        }
    }

    /// Chooses what every robot of ours does, given the world predicted to now.
    pub fn tick(&mut self, world: &WorldState) -> AiOutput {
        let mut ball = world.ball.as_ref().map(|b| Vec2::new(b.x_mm, b.y_mm));
        let ball_speed = world.ball.as_ref().map_or(0.0, |b| Vec2::new(b.vx_mm_per_s, b.vy_mm_per_s).norm());
        self.game.on_ball(ball, ball_speed);
        let holder = match world.possession {
            crate::Possession::Robot { team, robot_id } => Some((team, robot_id)),
            _ => None,
        };
        match ball {
            Some(at) => self.last_ball = Some(LastBall { at, holder, seen_ns: world.now_ns }),
            None => {
                // A ball hidden on a dribbler is still there: in front of the robot that had it.
                if let Some(LastBall { at, holder, seen_ns }) = self.last_ball
                    && world.now_ns - seen_ns < LOST_BALL_MEMORY
                {
                    let on_robot = holder.and_then(|(team, id)| {
                        world.robots.iter().find(|r| r.team == team && r.robot_id == id).map(|r| {
                            Vec2::new(r.x_mm, r.y_mm)
                                + Vec2::from_angle(r.heading_rad)
                                    * (self.config.robot.front_mm + self.config.robot.ball_radius_mm)
                        })
                    });
                    ball = Some(on_robot.unwrap_or(at));
                }
            }
        }
        let mut ball_vel = world.ball.as_ref().map(|b| Vec2::new(b.vx_mm_per_s, b.vy_mm_per_s)).unwrap_or(Vec2::ZERO);
        // A ball knocked away before our kick-off is put back on the centre spot for the kick:
        // line up for that, not for where it rolls.
        if matches!(self.game.phase(), Phase::PrepareKickoff { ours: true }) {
            ball = Some(Vec2::ZERO);
            ball_vel = Vec2::ZERO;
        }
        let body = |r: &crate::RobotState| Body {
            robot_id: r.robot_id,
            pos: Vec2::new(r.x_mm, r.y_mm),
            vel: Vec2::new(r.vx_mm_per_s, r.vy_mm_per_s),
            heading_rad: r.heading_rad,
        };
        // Out of every camera's view: only driven back into it, never given a part in the play.
        let (unseen, seen): (Vec<&crate::RobotState>, Vec<&crate::RobotState>) =
            world.robots.iter().filter(|r| r.team == self.config.our_team).partition(|r| r.unseen);
        let mut ours: Vec<Body> = seen.into_iter().map(body).collect();
        let unseen: Vec<(Body, TimeNs)> = unseen.into_iter().map(|r| (body(r), r.age_ns)).collect();
        let mut theirs: Vec<Body> = world.robots.iter().filter(|r| r.team != self.config.our_team).map(body).collect();
        ours.sort_by_key(|b| b.robot_id);
        theirs.sort_by_key(|b| b.robot_id);
        let own_side = self.game.our_side();
        let own_goal = Vec2::from(self.config.field.goal_centre(own_side));
        if let Some(l) = &mut self.learner {
            l.before_decision(world, own_side, &self.config.field);
        }
        let ctx = Ctx {
            cfg: &self.config,
            now_ns: world.now_ns,
            phase: self.game.phase(),
            kickoff_next: self.game.kickoff_next(),
            own_side,
            own_goal,
            their_goal: -own_goal,
            ball,
            ball_vel,
            ours,
            theirs,
            draws: self.learner.as_ref().map(Learner::draws),
        };
        let (mut root, mut intents) = plays::root(&ctx, &mut self.memory);
        if !unseen.is_empty() {
            let (node, mut back) = plays::back_into_view(&ctx, &unseen);
            root.children.push(node);
            intents.append(&mut back);
        }
        intents.sort_by_key(|i| i.robot_id);
        let decision = Decision { now_ns: world.now_ns, root };
        if let Some(l) = &mut self.learner {
            l.after_decision(&decision);
        }
        AiOutput { decision, intents }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BallState, DecisionNode, GameState, Possession, RefereeCommand, RobotState};

    fn robot(team: Team, robot_id: u8, x_mm: f64, y_mm: f64) -> RobotState {
        RobotState {
            team,
            robot_id,
            x_mm,
            y_mm,
            heading_rad: 0.0,
            vx_mm_per_s: 0.0,
            vy_mm_per_s: 0.0,
            omega_rad_per_s: 0.0,
            position_sigma_mm: 1.0,
            heading_sigma_rad: 0.01,
            age_ns: TimeNs::ZERO,
            seen_by_cameras: vec![0],
            unseen: false,
        }
    }

    fn world(ball: (f64, f64)) -> WorldState {
        let mut robots = Vec::new();
        for id in 0..6u8 {
            robots.push(robot(Team::Blue, id, -4000.0 + 700.0 * f64::from(id), 300.0 * f64::from(id) - 900.0));
            robots.push(robot(Team::Yellow, id, 4000.0 - 700.0 * f64::from(id), 900.0 - 300.0 * f64::from(id)));
        }
        WorldState {
            now_ns: TimeNs::from_secs(10),
            robots,
            ball: Some(BallState {
                x_mm: ball.0,
                y_mm: ball.1,
                vx_mm_per_s: 0.0,
                vy_mm_per_s: 0.0,
                position_sigma_mm: 1.0,
                age_ns: TimeNs::ZERO,
                seen_by_cameras: vec![0],
            }),
            possession: Possession::Free,
            stale_camera_ids: vec![],
        }
    }

    fn referee(command: RefereeCommand) -> RefereeUpdate {
        RefereeUpdate {
            command_seq: 1,
            command,
            stage: GameState::FirstHalf,
            stage_remaining_ns: TimeNs::from_secs(100),
            score_blue: 0,
            score_yellow: 0,
            designated_position: None,
        }
    }

    fn ai() -> Ai {
        Ai::new(AiConfig::new(Team::Blue, Side::Negative, FieldGeometry::division_b()))
    }

    fn leaves<'a>(n: &'a DecisionNode, out: &mut Vec<&'a DecisionNode>) {
        if n.children.is_empty() {
            out.push(n);
        }
        for c in &n.children {
            leaves(c, out);
        }
    }

    /// On halt every robot is told to stand still.
    #[test]
    fn halt_stops_everyone() {
        let mut ai = ai();
        ai.on_referee(&referee(RefereeCommand::Halt));
        let out = ai.tick(&world((0.0, 0.0)));
        assert_eq!(out.intents.len(), 6);
        assert!(out.intents.iter().all(|i| i.halt));
        assert_eq!(out.decision.root.behaviour, "halt");
    }

    /// Our robot out of every camera's view (behind their goal line, against the wall) takes no part
    /// in the play: it is driven back to a legal spot inside the field lines, slowly, facing as it
    /// is; the others share the roles; on a halt it stands still too.
    #[test]
    fn a_robot_out_of_view_is_driven_back_into_it() {
        let f = FieldGeometry::division_b();
        let mut ai = ai();
        ai.on_referee(&referee(RefereeCommand::ForceStart));
        let mut w = world((1000.0, 0.0));
        let lost = w.robots.iter_mut().find(|r| r.team == Team::Blue && r.robot_id == 4).expect("robot 4");
        let wall_x_mm = f.half_length_mm() + f.boundary_mm - 90.0;
        (lost.x_mm, lost.y_mm, lost.heading_rad) = (wall_x_mm, 1300.0, 0.5);
        (lost.unseen, lost.seen_by_cameras, lost.age_ns) = (true, vec![], TimeNs::from_millis(2500));
        let out = ai.tick(&w);
        assert_eq!(out.intents.len(), 6);
        let back = out.intents.iter().find(|i| i.robot_id == 4).expect("an intent for robot 4");
        assert_eq!(back.action, "back into view");
        assert!(back.target.x < f.half_length_mm() - 250.0, "{:?}", back.target);
        assert!(!f.near_defence_area(Side::Positive, back.target.point(), 90.0), "{:?}", back.target);
        assert!(back.max_speed_mm_per_s <= 1000.0 && (back.face_rad - 0.5).abs() < 1e-9);
        let node = out.decision.root.children.iter().find(|c| c.behaviour == "back_into_view").expect("node");
        assert_eq!(node.robot_ids, vec![4]);
        assert!(node.reason.contains("2.5 s"), "{}", node.reason);
        // Nobody else is given robot 4, and the root's robots are the ones in play.
        let mut in_play = Vec::new();
        leaves(&out.decision.root.children[1], &mut in_play);
        assert!(in_play.iter().all(|n| !n.robot_ids.contains(&4)));
        assert!(!out.decision.root.robot_ids.contains(&4));

        // Reckoned back inside the field lines yet still not seen, it searches: towards the centre
        // first, a quarter turn further each leg.
        let from = Vec2::new(1500.0, 1300.0);
        let to_centre = (Vec2::ZERO - from).unit();
        for (age_ms, way) in [(1000, to_centre), (2000, to_centre.rotate(std::f64::consts::FRAC_PI_2))] {
            let lost = w.robots.iter_mut().find(|r| r.team == Team::Blue && r.robot_id == 4).expect("robot 4");
            (lost.x_mm, lost.y_mm, lost.age_ns) = (from.x, from.y, TimeNs::from_millis(age_ms));
            let out = ai.tick(&w);
            let on = out.intents.iter().find(|i| i.robot_id == 4).expect("an intent for robot 4");
            assert_eq!(on.action, "search for a way into view");
            assert!(on.target.dist(from + way * 500.0) < 1e-6, "{on:?}");
            assert!(on.max_speed_mm_per_s <= 1000.0 && (on.face_rad - 0.5).abs() < 1e-9);
        }

        ai.on_referee(&RefereeUpdate { command_seq: 2, ..referee(RefereeCommand::Halt) });
        let out = ai.tick(&w);
        assert!(out.intents.iter().all(|i| i.halt));
        assert_eq!(out.intents.len(), 6);
    }

    /// When play is stopped no robot is sent within 500 mm of the ball.
    #[test]
    fn stop_keeps_the_distance() {
        let mut ai = ai();
        ai.on_referee(&referee(RefereeCommand::Stop));
        let ball = Vec2::new(-1000.0, 400.0);
        let out = ai.tick(&world((ball.x, ball.y)));
        assert_eq!(out.intents.len(), 6);
        for i in &out.intents {
            assert!(i.target.dist(ball) >= 500.0, "robot {} sent to {:?}", i.robot_id, i.target);
        }
    }

    /// A robot caught near a ball restarted by a corner is sent out into the field, clear of the
    /// ball, not on into the walls, whichever robot and corner.
    #[test]
    fn clearing_off_from_a_ball_by_a_corner_leads_out_into_the_field() {
        let f = FieldGeometry::division_b();
        let (room_x, room_y) = (f.half_length_mm() + f.boundary_mm - 90.0, f.half_width_mm() + f.boundary_mm - 90.0);
        for (sx, sy) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
            let ball = Vec2::new(sx * (f.half_length_mm() - 200.0), sy * (f.half_width_mm() - 200.0));
            let caught = ball + Vec2::new(sx * 250.0, sy * 150.0);
            let mut ai = ai();
            ai.on_referee(&referee(RefereeCommand::Stop));
            let mut w = world((ball.x, ball.y));
            let me = w.robots.iter_mut().find(|r| r.team == Team::Blue && r.robot_id == 3).unwrap();
            (me.x_mm, me.y_mm) = (caught.x, caught.y);
            let out = ai.tick(&w);
            let i = out.intents.iter().find(|i| i.robot_id == 3).unwrap();
            assert!(i.target.x.abs() <= room_x && i.target.y.abs() <= room_y, "corner {sx},{sy}: {:?}", i.target);
            assert!(i.target.dist(ball) >= 650.0, "corner {sx},{sy}: {:?}", i.target);
        }
    }

    /// Before our kick-off every robot is sent to our half, the kicker too when the ball has been
    /// knocked into theirs (it is put back on the centre spot before the kick).
    #[test]
    fn before_our_kickoff_nobody_is_sent_into_their_half() {
        for ball in [(0.0, 0.0), (2500.0, 300.0)] {
            let mut ai = ai();
            ai.on_referee(&referee(RefereeCommand::PrepareKickoff(Team::Blue)));
            let out = ai.tick(&world(ball));
            assert_eq!(out.intents.len(), 6);
            for i in &out.intents {
                // Our side is negative x.
                assert!(i.target.x <= 0.0, "ball at {ball:?}: robot {} sent to {:?}", i.robot_id, i.target);
            }
        }
    }

    /// In the stop after a goal robots go home already, spread across our half and clear of the
    /// centre circle: the kick-off's preparation is too short to come back from the far end.
    #[test]
    fn the_stop_after_a_goal_sends_everyone_home() {
        let mut ai = ai();
        let mut goal = referee(RefereeCommand::Goal(Team::Blue));
        goal.command_seq = 1;
        ai.on_referee(&goal);
        let mut stop = referee(RefereeCommand::Stop);
        stop.command_seq = 2;
        stop.designated_position = Some(crate::Point2Mm { x_mm: 0.0, y_mm: 0.0 });
        ai.on_referee(&stop);
        let out = ai.tick(&world((0.0, 0.0)));
        assert_eq!(out.intents.len(), 6);
        for i in &out.intents {
            assert!(i.target.x < 0.0, "robot {} sent to {:?}", i.robot_id, i.target);
            assert!(i.target.norm() >= 650.0, "robot {} sent to {:?}", i.robot_id, i.target);
        }
        let on_the_axis = out.intents.iter().filter(|i| i.target.y.abs() < 1.0).count();
        assert!(on_the_axis <= 2, "{:?}", out.intents.iter().map(|i| i.target).collect::<Vec<_>>());
    }

    /// In play: one ball handler, the goalie in goal, every robot in exactly one leaf, field
    /// players' targets out of the defence areas, and the alternatives recorded.
    #[test]
    fn running_assigns_every_robot_once() {
        let mut ai = ai();
        ai.on_referee(&referee(RefereeCommand::ForceStart));
        let out = ai.tick(&world((500.0, -300.0)));
        let mut ls = Vec::new();
        leaves(&out.decision.root, &mut ls);
        let mut ids: Vec<u8> = ls.iter().flat_map(|l| l.robot_ids.clone()).collect();
        ids.sort_unstable();
        assert_eq!(ids, vec![0, 1, 2, 3, 4, 5], "{:#?}", out.decision.root);
        assert_eq!(ls.iter().filter(|l| l.behaviour == "ball_handler").count(), 1);
        let goalie = out.intents.iter().find(|i| i.robot_id == 0).unwrap();
        assert!(goalie.target.x < -4300.0, "{goalie:?}");
        let f = FieldGeometry::division_b();
        for i in out.intents.iter().filter(|i| i.robot_id != 0) {
            for side in [Side::Negative, Side::Positive] {
                assert!(!f.in_defence_area(side, i.target.point()), "{i:?}");
            }
        }
        let split = &out.decision.root.children[1];
        assert_eq!(split.behaviour, "attack_defence");
        assert!(!split.alternatives.is_empty() && !split.reason.is_empty());
    }

    /// Against an opponent with the ball near our goal, the goalie stands where the opponent's
    /// heading crosses the goal line: a robot can only kick the way it faces.
    #[test]
    fn the_goalie_covers_the_corner_the_ball_holder_faces() {
        let goalie_y = |aim_y: f64| {
            let mut ai = ai();
            ai.on_referee(&referee(RefereeCommand::ForceStart));
            let holder = Vec2::new(-3200.0, 0.0);
            let heading = (Vec2::new(-4500.0, aim_y) - holder).angle();
            let ball = holder + Vec2::from_angle(heading) * 94.0;
            let mut w = world((ball.x, ball.y));
            let r = w.robots.iter_mut().find(|r| r.team == Team::Yellow && r.robot_id == 1).unwrap();
            (r.x_mm, r.y_mm, r.heading_rad) = (holder.x, holder.y, heading);
            let out = ai.tick(&w);
            out.intents.iter().find(|i| i.robot_id == 0).unwrap().target.y
        };
        assert!(goalie_y(350.0) > 250.0, "{}", goalie_y(350.0));
        assert!(goalie_y(-350.0) < -250.0, "{}", goalie_y(-350.0));
        // Facing the middle, the goalie stays in the middle.
        assert!(goalie_y(0.0).abs() < 60.0, "{}", goalie_y(0.0));
    }

    /// An opponent with the ball in front of our defence area (on the seed's small field, whose
    /// area is shallow enough) faces a goalie come out along the bisector far enough to hide the
    /// whole mouth, and a little less far when the ball is further off; the same ball at our own
    /// field player's feet leaves the goalie on its line, out of that player's way.
    #[test]
    fn the_goalie_comes_out_to_hide_the_goal_from_a_near_opponent() {
        let f = FieldGeometry::small_2005();
        let cfg = AiConfig::new(Team::Blue, Side::Negative, f.clone());
        let at_feet = |holder: Vec2| holder + Vec2::from_angle(std::f64::consts::PI) * 94.0;
        let goalie_target = |holder_team: Team, holder: Vec2| {
            let ball = at_feet(holder);
            let mut ai = Ai::new(cfg.clone());
            ai.on_referee(&referee(RefereeCommand::ForceStart));
            let mut w = world((ball.x, ball.y));
            for r in w.robots.iter_mut() {
                let k = f64::from(r.robot_id);
                (r.x_mm, r.y_mm, r.heading_rad) = match (r.team, r.robot_id) {
                    (Team::Blue, 0) => (-2320.0, 0.0, 0.0),
                    (t, 1) if t == holder_team => (holder.x, holder.y, std::f64::consts::PI),
                    (Team::Blue, _) => (-600.0 + 300.0 * k, 1200.0, 0.0),
                    _ => (600.0 + 300.0 * k, -1200.0, std::f64::consts::PI),
                };
            }
            let out = ai.tick(&w);
            out.intents.iter().find(|i| i.robot_id == 0).unwrap().target
        };
        let holder = Vec2::new(-1840.0, 0.0);
        let ball = at_feet(holder);
        let spot = goalie_target(Team::Yellow, holder);
        assert!(spot.x > -2250.0 && spot.x < ball.x && spot.y.abs() < 1.0, "{spot:?}");
        // Out there the robot (and the ball's radius) covers both rays from the ball to the posts.
        let block_mm = cfg.robot.radius_mm + cfg.robot.ball_radius_mm;
        for post_y in [-1.0, 1.0] {
            let post = Vec2::new(-2450.0, post_y * (f.goal_width_mm / 2.0 - cfg.robot.ball_radius_mm));
            let ray = (post - ball).unit();
            assert!((spot - ball).cross(ray).abs() <= block_mm + 1.0, "{spot:?} leaves the post at {post:?} open");
        }
        // Further out (nearer the area the goalie clears the ball itself): ours leaves the goalie
        // on its line, theirs still draws it out.
        let spot = goalie_target(Team::Blue, Vec2::new(-1600.0, 0.0));
        assert!(spot.x < -2300.0, "{spot:?}");
        let spot = goalie_target(Team::Yellow, Vec2::new(-1600.0, 0.0));
        assert!(spot.x > -2300.0, "{spot:?}");
    }

    /// A ball just outside their defence area can only be touched from inside its margin (a
    /// foul): the ball handler holds off a little way back instead of driving onto it.
    #[test]
    fn nobody_touches_a_ball_on_the_edge_of_a_defence_area() {
        let mut ai = ai();
        ai.on_referee(&referee(RefereeCommand::ForceStart));
        let ball = Vec2::new(3550.0, 0.0);
        let mut w = world((ball.x, ball.y));
        // Our robot 1 right behind the ball, facing their goal: it would push the ball on.
        let r = w.robots.iter_mut().find(|r| r.team == Team::Blue && r.robot_id == 1).unwrap();
        (r.x_mm, r.y_mm, r.heading_rad) = (ball.x - 160.0, 0.0, 0.0);
        let out = ai.tick(&w);
        let f = FieldGeometry::division_b();
        for i in out.intents.iter().filter(|i| i.robot_id != 0) {
            let touches = i.avoid_ball_mm == 0.0 && i.target.dist(ball) < 300.0;
            assert!(!touches, "robot {} goes onto the ball: {i:?}", i.robot_id);
            assert!(!f.in_defence_area(Side::Positive, i.target.point()), "{i:?}");
        }
        let handler = out.intents.iter().find(|i| i.robot_id == 1).unwrap();
        assert_eq!(handler.action, "hold_off", "{handler:?}");
        assert!(handler.avoid_ball_mm > 0.0);

        // Caught between the area's front and the ball an opponent holds (pushed there), it holds
        // off beside the ball, clear of the area, not behind itself deeper in.
        let ball = Vec2::new(3330.0, 300.0);
        let mut w = world((ball.x, ball.y));
        let r = w.robots.iter_mut().find(|r| r.team == Team::Blue && r.robot_id == 1).unwrap();
        (r.x_mm, r.y_mm, r.heading_rad) = (ball.x + 112.0, 300.0, std::f64::consts::PI);
        let r = w.robots.iter_mut().find(|r| r.team == Team::Yellow && r.robot_id == 1).unwrap();
        (r.x_mm, r.y_mm, r.heading_rad) = (ball.x - 94.0, 300.0, 0.0);
        let out = ai.tick(&w);
        let handler = out.intents.iter().find(|i| i.robot_id == 1).unwrap();
        assert_eq!(handler.action, "hold_off", "{handler:?}");
        let cfg = AiConfig::new(Team::Blue, Side::Negative, FieldGeometry::division_b());
        let clear = cfg.robot.radius_mm + AREA_KEEP_OUT_MM;
        assert!(!f.near_defence_area(Side::Positive, handler.target.point(), clear - 1.0), "{handler:?}");
        assert!(handler.target.dist(ball) > 300.0 && handler.target.x < 3500.0, "{handler:?}");
    }

    /// Near the ball a touch is judged half a second ahead (a second for a ball an opponent
    /// dribbles) and where the robot's own speed carries it. Our robot tackles an opponent that has the ball beside our area: a ball dribbled
    /// towards the area is left alone before it gets there (the opponent could shove our robot in
    /// along with it), and so is a still ball our robot runs at so fast that it would stop only
    /// inside. A ball held still or going away, met at a speed that stops in time, is gone for.
    #[test]
    fn a_robot_leaves_a_ball_it_would_meet_inside_an_area() {
        let action_with = |ball_vx_mm_per_s: f64, our_vx_mm_per_s: f64| {
            let mut ai = ai();
            ai.on_referee(&referee(RefereeCommand::ForceStart));
            // Our area's front is at x = -3500: the ball is 525 mm out, our robot beside it.
            let mut w = world((-2975.0, 0.0));
            if let Some(b) = w.ball.as_mut() {
                b.vx_mm_per_s = ball_vx_mm_per_s;
            }
            let r = w.robots.iter_mut().find(|r| r.team == Team::Blue && r.robot_id == 1).unwrap();
            (r.x_mm, r.y_mm, r.heading_rad) = (-3060.0, -150.0, 1.0);
            r.vx_mm_per_s = our_vx_mm_per_s;
            // Their robot 3 has the ball, moving with it.
            let r = w.robots.iter_mut().find(|r| r.team == Team::Yellow && r.robot_id == 3).unwrap();
            (r.x_mm, r.y_mm, r.heading_rad) = (-2880.0, 0.0, std::f64::consts::PI);
            r.vx_mm_per_s = ball_vx_mm_per_s;
            let out = ai.tick(&w);
            out.intents.iter().find(|i| i.robot_id == 1).unwrap().action
        };
        assert_eq!(action_with(-900.0, 0.0), "hold_off");
        // Dribbled slower, the ball would reach the area's margin only after half a second: as the
        // opponent keeps driving it, it is followed for a whole second.
        assert_eq!(action_with(-600.0, 0.0), "hold_off");
        assert_eq!(action_with(0.0, -2000.0), "hold_off");
        assert_eq!(action_with(0.0, 0.0), "tackle");
        assert_eq!(action_with(900.0, 0.0), "tackle");
        assert_eq!(action_with(0.0, -500.0), "tackle");
    }

    /// In a stop the goalie keeps the distance from the ball too (at half time it crosses the
    /// field past the ball), and before our kick-off the kicker slows as it reaches the ball.
    #[test]
    fn the_goalie_keeps_clear_in_a_stop_and_the_kicker_lines_up_slowly() {
        let mut stopped = ai();
        stopped.on_referee(&referee(RefereeCommand::Stop));
        let out = stopped.tick(&world((0.0, 0.0)));
        let goalie = out.intents.iter().find(|i| i.robot_id == 0).unwrap();
        assert!(goalie.avoid_ball_mm >= 500.0, "{goalie:?}");

        let mut kickoff = ai();
        kickoff.on_referee(&referee(RefereeCommand::PrepareKickoff(Team::Blue)));
        let mut w = world((0.0, 0.0));
        let r = w.robots.iter_mut().find(|r| r.team == Team::Blue && r.robot_id == 3).unwrap();
        (r.x_mm, r.y_mm) = (-450.0, 0.0);
        let out = kickoff.tick(&w);
        let kicker = out.intents.iter().find(|i| i.action == "line_up").expect("a kicker lines up");
        assert!(kicker.max_speed_mm_per_s < 1200.0, "{kicker:?}");
    }

    /// Before their kick-off, a robot on its way home past the ball is held to a speed it can
    /// still brake from before the distance to keep: slower the nearer it gets, full speed only
    /// far away. Without it, robots crossing at half time came into the centre circle.
    #[test]
    fn robots_near_a_restart_ball_go_no_faster_than_they_can_brake() {
        let speed_at = |x_mm: f64, y_mm: f64| {
            let mut ai = ai();
            ai.on_referee(&referee(RefereeCommand::PrepareKickoff(Team::Yellow)));
            let mut w = world((0.0, 0.0));
            let r = w.robots.iter_mut().find(|r| r.team == Team::Blue && r.robot_id == 3).unwrap();
            (r.x_mm, r.y_mm) = (x_mm, y_mm);
            let out = ai.tick(&w);
            out.intents.iter().find(|i| i.robot_id == 3).unwrap().max_speed_mm_per_s
        };
        let (near, mid, far) = (speed_at(600.0, 500.0), speed_at(2000.0, 900.0), speed_at(4000.0, 900.0));
        assert!(near <= 1300.0 + 1e-9, "{near}");
        assert!(near < mid && mid < far, "{near} {mid} {far}");
        assert!(mid < 3000.0, "{mid}");
    }

    /// The same world twice gives the same roles: the current assignment is kept.
    #[test]
    fn roles_do_not_thrash_on_a_still_world() {
        let mut ai = ai();
        ai.on_referee(&referee(RefereeCommand::ForceStart));
        let w = world((500.0, -300.0));
        let roles = |out: &AiOutput| {
            let mut ls = Vec::new();
            leaves(&out.decision.root, &mut ls);
            ls.iter().map(|l| (l.behaviour.clone(), l.robot_ids.clone())).collect::<Vec<_>>()
        };
        let first = ai.tick(&w);
        for _ in 0..5 {
            let next = ai.tick(&w);
            assert_eq!(roles(&next), roles(&first));
            assert_eq!(next.intents, first.intents);
        }
    }

    /// A learnt prior against the defence moves robots from defence to attack.
    #[test]
    fn a_policy_prior_shifts_the_split() {
        let count = |factor: f64| {
            let mut config = AiConfig::new(Team::Blue, Side::Negative, FieldGeometry::division_b());
            config.policy.factors.insert("defence".into(), factor);
            let mut ai = Ai::new(config);
            ai.on_referee(&referee(RefereeCommand::ForceStart));
            let out = ai.tick(&world((500.0, -300.0)));
            out.decision.root.children[1].children[0].robot_ids.len()
        };
        assert!(count(0.1) > count(1.0), "{} vs {}", count(0.1), count(1.0));
    }

    /// With experience that direct play does better in the situation, the attack plays direct (no
    /// receivers, no passing game); without a policy, and with the passing game switched off, as the
    /// decision says.
    #[test]
    fn a_policy_chooses_the_play() {
        let attack = |arms: &[(&str, f64, f64)], disable: &[&str]| {
            let mut config = AiConfig::new(Team::Blue, Side::Negative, FieldGeometry::division_b());
            for (arm, alpha, beta) in arms {
                config.policy.arms.insert((*arm).into(), BetaPosterior::new(*alpha, *beta));
            }
            config.disabled = disable.iter().map(|b| b.to_string()).collect();
            let mut ai = Ai::new(config);
            ai.on_referee(&referee(RefereeCommand::ForceStart));
            let out = ai.tick(&world((500.0, -300.0)));
            let attack = out.decision.root.children[1].children[0].clone();
            let situation = attack.reason.rsplit_once("situation ").unwrap().1.to_owned();
            (attack, situation)
        };
        let (plain, situation) = attack(&[], &[]);
        assert!(plain.reason.contains("; play passing;"), "{}", plain.reason);
        let key = |play: Play| named_arm_key(&play.arm_name(), &situation, "level");
        let (learnt, _) = attack(&[(&key(Play::Passing), 300.0, 700.0), (&key(Play::Direct), 700.0, 300.0)], &[]);
        assert!(learnt.reason.contains("; play direct;"), "{}", learnt.reason);
        let receivers = |n: &DecisionNode| n.children.iter().any(|c| c.behaviour == "passing_game");
        assert!(receivers(&plain) && !receivers(&learnt), "{plain:?}\n{learnt:?}");
        let (off, _) = attack(&[], &["passing_game"]);
        assert!(off.reason.contains("; play direct;"), "{}", off.reason);
    }
}
