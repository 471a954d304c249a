//! Rigid-body physics of robots and ball at a fixed step.
//!
//! Robots are omni-directional discs with a flat front (the dribbler and
//! kicker sit there), limited in speed and acceleration, and their wheels
//! slip: each robot has its own wheel imbalance that turns it in proportion
//! to its speed and a slip that swings its path sideways, plus noise — what
//! the firmware's stability control (see `firmware`) measures and corrects.
//! The ball slides after a kick (losing speed fast) until it rolls at 5/7 of
//! its kick speed, as a solid sphere does, then rolls to a stop; it bounces
//! off walls, goal nets and robots.

use super::geom::{V2, wrap_angle};
use super::preset::{BallSpec, RobotSpec};
use pipeline::{FieldGeometry, SeededRng, Side, Team};

/// Thickness of the goal walls, millimetres.
const GOAL_WALL_MM: f64 = 20.0;
/// Share of speed the ball keeps off the goal net.
const NET_RESTITUTION: f64 = 0.2;

/// What a robot's motors are told each step, in the robot's frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorCommand {
    /// Forward velocity target, millimetres per second.
    pub forward_mm_per_s: f64,
    /// Leftward velocity target, millimetres per second.
    pub left_mm_per_s: f64,
    /// Turn rate target, radians per second.
    pub omega_rad_per_s: f64,
    /// Kick now at this speed if the ball is at the front; 0 for none.
    pub kick_mm_per_s: f64,
    /// Dribbler on.
    pub dribble: bool,
}

/// A robot's body.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotBody {
    /// Team.
    pub team: Team,
    /// Robot id.
    pub robot_id: u8,
    /// Centre, field frame.
    pub pos: V2,
    /// Heading, radians.
    pub heading_rad: f64,
    /// Velocity, field frame, millimetres per second.
    pub vel: V2,
    /// Turn rate, radians per second.
    pub omega_rad_per_s: f64,
    /// Acceleration over the last step, field frame (what an accelerometer sees).
    pub accel: V2,
    /// This robot's wheel imbalance: turn rate per speed, rad/s per mm/s.
    pub yaw_drift_rad_per_mm: f64,
    /// This robot's slip: path angle per speed, rad per mm/s.
    pub slip_rad_per_mm_per_s: f64,
    /// On the field (robots can be taken off).
    pub active: bool,
    /// Seconds since a robot of the other team last drove into this one (infinite: never).
    pub shoved_s_ago: f64,
}

/// The ball.
#[derive(Debug, Clone, PartialEq)]
pub struct BallBody {
    /// Centre on the carpet, field frame.
    pub pos: V2,
    /// Velocity, millimetres per second.
    pub vel: V2,
    /// Sliding (just kicked) rather than rolling.
    pub sliding: bool,
    /// Speed at which sliding turns into rolling.
    pub roll_below_mm_per_s: f64,
    /// The robot holding it with its dribbler.
    pub held_by: Option<(Team, u8)>,
    /// A robot whose dribbler lost its grip to a knock, and the seconds until it may grip again.
    pub knocked_off: Option<((Team, u8), f64)>,
}

impl BallBody {
    /// A ball lying still at `pos`, on nobody's dribbler.
    fn at_rest(pos: V2) -> BallBody {
        BallBody { pos, vel: V2::ZERO, sliding: false, roll_below_mm_per_s: 0.0, held_by: None, knocked_off: None }
    }
}

/// How long a dribbler that had the ball knocked off cannot grip it again, seconds. Without
/// it the holder takes the ball back in the same step and a dribbled ball cannot be tackled.
const REGRIP_AFTER_KNOCK_S: f64 = 0.3;

/// Something that happened in a step, for the referee and the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PhysicsEvent {
    /// A robot kicked the ball.
    Kick {
        /// Team.
        team: Team,
        /// Robot.
        robot_id: u8,
        /// Ball speed after the kick.
        speed_mm_per_s: f64,
    },
    /// A robot touched the ball.
    Touch {
        /// Team.
        team: Team,
        /// Robot.
        robot_id: u8,
    },
    /// The ball went into the goal on `side`.
    Goal {
        /// The side whose goal it entered.
        side: Side,
    },
    /// A robot drove into a robot of the other team and moved it more than [`PUSHING_MM`] (the
    /// rules' pushing foul).
    Push {
        /// The pushing robot's team.
        team: Team,
        /// The pushing robot.
        robot_id: u8,
        /// The robot pushed (of the other team).
        pushed_id: u8,
    },
}

/// How far a robot may move an opponent it drives into before that is a pushing foul, millimetres
/// (the rules' 0.2 m).
pub const PUSHING_MM: f64 = 200.0;

/// How far apart two robots may be and still count as touching, millimetres: after a collision they
/// are parted to just touching, and a push held at a steady speed leaves them so from step to step.
const TOUCHING_SLACK_MM: f64 = 5.0;

/// One robot driving into another of the other team, and how far the one pushed has been moved: the
/// way it went along the push beyond the way its own wheels were taking it (a robot running beside
/// another that leans on it is not pushing it along).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pushing {
    pusher: usize,
    pushed: usize,
    moved_mm: f64,
    /// Still touching in this step.
    touching: bool,
}

/// The simulated world's bodies and rules of motion.
#[derive(Debug, Clone)]
pub struct Physics {
    /// Field geometry.
    pub field: FieldGeometry,
    /// Robot build.
    pub robot_spec: RobotSpec,
    /// Ball properties.
    pub ball_spec: BallSpec,
    /// Every robot, sorted by team then id.
    pub robots: Vec<RobotBody>,
    /// The ball.
    pub ball: BallBody,
    /// Who touched the ball last.
    pub last_touch: Option<(Team, u8)>,
    /// Wheel slip and drift on (turning it off gives ideal wheels).
    pub slip: bool,
    rng: SeededRng,
    ball_in_goal: bool,
    goal_reported: bool,
    pushing: Vec<Pushing>,
}

impl Physics {
    /// Places `per_team` robots of each team on their halves and the ball on the centre spot.
    /// Blue defends the negative side.
    pub fn new(field: FieldGeometry, robot_spec: RobotSpec, ball_spec: BallSpec, per_team: u8, seed: u64) -> Physics {
        let mut rng = SeededRng::new(seed, 0x5117);
        let mut robots = Vec::new();
        for team in [Team::Blue, Team::Yellow] {
            let side = if team == Team::Blue { -1.0 } else { 1.0 };
            for robot_id in 0..per_team {
                let row = f64::from(robot_id);
                let pos = V2::new(
                    side * (field.half_length_mm() * 0.25 + 250.0 * (row % 2.0)),
                    (row - f64::from(per_team - 1) / 2.0) * 400.0,
                );
                robots.push(RobotBody {
                    team,
                    robot_id,
                    pos,
                    heading_rad: if side < 0.0 { 0.0 } else { std::f64::consts::PI },
                    vel: V2::ZERO,
                    omega_rad_per_s: 0.0,
                    accel: V2::ZERO,
                    // About 3° of heading per metre travelled, either way, and a 2° path slip at 1 m/s.
                    yaw_drift_rad_per_mm: rng.uniform(-1.0, 1.0) * 0.05e-3,
                    slip_rad_per_mm_per_s: rng.uniform(-1.0, 1.0) * 0.035e-3,
                    active: true,
                    shoved_s_ago: f64::INFINITY,
                });
            }
        }
        Physics {
            field,
            robot_spec,
            ball_spec,
            robots,
            ball: BallBody::at_rest(V2::ZERO),
            last_touch: None,
            slip: true,
            rng,
            ball_in_goal: false,
            goal_reported: false,
            pushing: Vec::new(),
        }
    }

    /// The index of a robot in `robots`.
    pub fn index_of(&self, team: Team, robot_id: u8) -> Option<usize> {
        self.robots.iter().position(|r| r.team == team && r.robot_id == robot_id)
    }

    /// Puts the ball at rest at `pos` (referee placement).
    pub fn place_ball(&mut self, pos: V2) {
        self.ball = BallBody::at_rest(pos);
        self.ball_in_goal = false;
        self.goal_reported = false;
    }

    /// Advances by `dt_s`; `motors[i]` drives `robots[i]`.
    pub fn step(&mut self, dt_s: f64, motors: &[MotorCommand], events: &mut Vec<PhysicsEvent>) {
        let spec = self.robot_spec.clone();
        // Where each robot's wheels are taking it, for telling a push from its own way.
        let mut wanted = vec![V2::ZERO; self.robots.len()];
        for (i, robot) in self.robots.iter_mut().enumerate() {
            if !robot.active {
                continue;
            }
            robot.shoved_s_ago += dt_s;
            let m = motors.get(i).copied().unwrap_or_default();
            let target_body = V2::new(m.forward_mm_per_s, m.left_mm_per_s).clamp_norm(spec.max_speed_mm_per_s);
            let mut target = target_body.rotate(robot.heading_rad);
            let speed = robot.vel.norm();
            let mut omega_target = m.omega_rad_per_s.clamp(-spec.max_omega_rad_per_s, spec.max_omega_rad_per_s);
            if self.slip {
                // Wheels slip more the faster the robot goes.
                target =
                    target.rotate(robot.slip_rad_per_mm_per_s * speed + self.rng.gaussian_fast(0.002) * speed * 1e-3);
                omega_target += robot.yaw_drift_rad_per_mm * speed + self.rng.gaussian_fast(0.01);
            }
            wanted[i] = target;
            let dv = (target - robot.vel).clamp_norm(spec.max_accel_mm_per_s2 * dt_s);
            robot.accel = dv * (1.0 / dt_s);
            robot.vel += dv;
            let dw = (omega_target - robot.omega_rad_per_s)
                .clamp(-spec.max_alpha_rad_per_s2 * dt_s, spec.max_alpha_rad_per_s2 * dt_s);
            robot.omega_rad_per_s += dw;
            robot.pos += robot.vel * dt_s;
            robot.heading_rad = wrap_angle(robot.heading_rad + robot.omega_rad_per_s * dt_s);
        }
        let driven: Vec<V2> = self.robots.iter().map(|r| r.vel).collect();
        self.collide_robots(dt_s, &wanted, events);
        self.keep_robots_inside();
        // An accelerometer feels a bump or a wall as much as the wheels' push: without that, the
        // firmware's integrated velocity keeps every knock as a lasting error.
        for (robot, before) in self.robots.iter_mut().zip(driven) {
            robot.accel += (robot.vel - before) * (1.0 / dt_s);
        }
        self.step_ball(dt_s, motors, events);
    }

    fn collide_robots(&mut self, dt_s: f64, wanted: &[V2], events: &mut Vec<PhysicsEvent>) {
        /// Speed towards another robot at contact above which it counts as driven into, not touched.
        const SHOVE_MM_PER_S: f64 = 200.0;
        let r2 = 2.0 * self.robot_spec.radius_mm;
        for p in &mut self.pushing {
            p.touching = false;
        }
        for i in 0..self.robots.len() {
            for j in i + 1..self.robots.len() {
                let (a, b) = (&self.robots[i], &self.robots[j]);
                if !a.active || !b.active {
                    continue;
                }
                let d = b.pos - a.pos;
                let dist = d.norm();
                if dist >= r2 {
                    if a.team != b.team && dist < r2 + TOUCHING_SLACK_MM {
                        for p in &mut self.pushing {
                            p.touching |= (p.pusher, p.pushed) == (i, j) || (p.pusher, p.pushed) == (j, i);
                        }
                    }
                    continue;
                }
                // Two robots on one spot: part them along x, the lower index to the left.
                let n = if dist > 1e-9 { d * (1.0 / dist) } else { V2::new(1.0, 0.0) };
                let push = n * ((r2 - dist) / 2.0);
                let closing = (a.vel - b.vel).dot(n);
                let (a, b) = split_pair(&mut self.robots, i, j);
                if a.team != b.team {
                    // Who drove into whom: the one coming at the other faster than a nudge.
                    if b.vel.dot(n) < -SHOVE_MM_PER_S {
                        a.shoved_s_ago = 0.0;
                    }
                    if a.vel.dot(n) > SHOVE_MM_PER_S {
                        b.shoved_s_ago = 0.0;
                    }
                }
                // Who is pushing whom: one coming at the other faster than the other gives way.
                let (a_pushes, b_pushes) = (closing > 0.0 && a.vel.dot(n) > 0.0, closing > 0.0 && b.vel.dot(n) < 0.0);
                let cross_team = a.team != b.team;
                a.pos -= push;
                b.pos += push;
                if closing > 0.0 {
                    // Perfectly inelastic along the normal: both end with the mean normal speed.
                    a.vel -= n * (closing / 2.0);
                    b.vel += n * (closing / 2.0);
                }
                if cross_team {
                    let ids = [(a.team, a.robot_id), (b.team, b.robot_id)];
                    // How much faster each goes along the push than its own wheels would take it that way
                    // (one whose wheels drive back into the pusher and which is held is not moved at all).
                    let moved = |vel: V2, wanted: V2, away: V2| vel.dot(away) - wanted.dot(away).max(0.0);
                    let (a_off, b_off) = (moved(a.vel, wanted[i], n * -1.0), moved(b.vel, wanted[j], n));
                    for (pusher, pushed, pushes, off_mm_per_s) in [(i, j, a_pushes, b_off), (j, i, b_pushes, a_off)] {
                        let held = self.pushing.iter().position(|p| p.pusher == pusher && p.pushed == pushed);
                        let k = match (held, pushes) {
                            (Some(k), _) => k,
                            (None, true) => {
                                self.pushing.push(Pushing { pusher, pushed, moved_mm: 0.0, touching: true });
                                self.pushing.len() - 1
                            }
                            (None, false) => continue,
                        };
                        let p = &mut self.pushing[k];
                        p.touching = true;
                        if pushes {
                            p.moved_mm = (p.moved_mm + off_mm_per_s * dt_s).max(0.0);
                        }
                        if p.moved_mm > PUSHING_MM {
                            let (who, whom) = if pusher == i { (ids[0], ids[1]) } else { (ids[1], ids[0]) };
                            events.push(PhysicsEvent::Push { team: who.0, robot_id: who.1, pushed_id: whom.1 });
                            p.moved_mm = 0.0;
                        }
                    }
                }
            }
        }
        self.pushing.retain(|p| p.touching);
    }

    /// The solid box of one goal (net and walls), as (x0, x1, y0, y1) in field millimetres.
    fn goal_box(&self, side: Side) -> (f64, f64, f64, f64) {
        let f = &self.field;
        let (near, far) = (f.half_length_mm(), f.half_length_mm() + f.goal_depth_mm + GOAL_WALL_MM);
        let half_w = f.goal_width_mm / 2.0 + GOAL_WALL_MM;
        match side {
            Side::Positive => (near, far, -half_w, half_w),
            Side::Negative => (-far, -near, -half_w, half_w),
        }
    }

    /// The walls of both goals as boxes: two sides and a back each.
    fn goal_walls(&self) -> Vec<(f64, f64, f64, f64)> {
        let f = &self.field;
        let (near, back) = (f.half_length_mm(), f.half_length_mm() + f.goal_depth_mm);
        let (inner, outer) = (f.goal_width_mm / 2.0, f.goal_width_mm / 2.0 + GOAL_WALL_MM);
        let mut walls = Vec::new();
        for sign in [-1.0, 1.0] {
            let span = |a: f64, b: f64| if sign > 0.0 { (a, b) } else { (-b, -a) };
            let (x0, x1) = span(near, back + GOAL_WALL_MM);
            walls.push((x0, x1, inner, outer));
            walls.push((x0, x1, -outer, -inner));
            let (bx0, bx1) = span(back, back + GOAL_WALL_MM);
            walls.push((bx0, bx1, -outer, outer));
        }
        walls
    }

    fn keep_robots_inside(&mut self) {
        let lim_x = self.field.half_length_mm() + self.field.boundary_mm - self.robot_spec.radius_mm;
        let lim_y = self.field.half_width_mm() + self.field.boundary_mm - self.robot_spec.radius_mm;
        let boxes = [self.goal_box(Side::Negative), self.goal_box(Side::Positive)];
        let radius = self.robot_spec.radius_mm;
        for r in &mut self.robots {
            // Goals are solid: a robot can reach the mouth but not drive into the net.
            for (x0, x1, y0, y1) in boxes {
                let nearest = V2::new(r.pos.x.clamp(x0, x1), r.pos.y.clamp(y0, y1));
                let d = r.pos - nearest;
                let dist = d.norm();
                if dist < radius {
                    let out = if dist > 1e-9 { d * (1.0 / dist) } else { V2::new(-nearest.x.signum(), 0.0) };
                    r.pos = nearest + out * radius;
                    let into = r.vel.dot(out);
                    if into < 0.0 {
                        r.vel -= out * into;
                    }
                }
            }
            if r.pos.x.abs() > lim_x {
                r.pos.x = r.pos.x.clamp(-lim_x, lim_x);
                r.vel.x = 0.0;
            }
            if r.pos.y.abs() > lim_y {
                r.pos.y = r.pos.y.clamp(-lim_y, lim_y);
                r.vel.y = 0.0;
            }
        }
    }

    /// Where a held ball sits on a robot.
    fn front_point(&self, r: &RobotBody) -> V2 {
        r.pos + V2::from_angle(r.heading_rad) * (self.robot_spec.front_mm + self.ball_spec.radius_mm)
    }

    fn step_ball(&mut self, dt_s: f64, motors: &[MotorCommand], events: &mut Vec<PhysicsEvent>) {
        let br = self.ball_spec.radius_mm;
        let spec = self.robot_spec.clone();
        let before = self.ball.pos;
        if let Some((_, left_s)) = &mut self.ball.knocked_off {
            *left_s -= dt_s;
            if *left_s <= 0.0 {
                self.ball.knocked_off = None;
            }
        }
        // A held ball follows its robot until the dribbler stops, the robot kicks,
        // or something knocks it off: another robot, a wall or a goal.
        if let Some((team, id)) = self.ball.held_by {
            let Some(i) = self.index_of(team, id) else {
                self.ball.held_by = None;
                return;
            };
            let m = motors.get(i).copied().unwrap_or_default();
            let robot = self.robots[i].clone();
            self.ball.pos = self.front_point(&robot);
            self.ball.vel = robot.vel;
            let bumped = self
                .robots
                .iter()
                .enumerate()
                .any(|(j, o)| j != i && o.active && o.pos.dist(self.ball.pos) < spec.radius_mm + br);
            let knocked = bumped || !self.ball_fits(self.ball.pos);
            if bumped && m.kick_mm_per_s <= 0.0 {
                self.ball.knocked_off = Some(((team, id), REGRIP_AFTER_KNOCK_S));
            }
            if m.kick_mm_per_s > 0.0 && !knocked {
                self.kick(i, m.kick_mm_per_s, events);
            } else if !m.dribble || knocked {
                self.ball.held_by = None;
                if knocked {
                    // Back onto the front face, where the collisions below take over.
                    self.ball.pos = robot.pos + V2::from_angle(robot.heading_rad) * (spec.front_mm + br);
                }
            }
            if self.ball.held_by.is_some() {
                self.update_goal(before, events);
                return;
            }
        }

        let speed = self.ball.vel.norm();
        if speed > 0.0 {
            if self.ball.sliding && speed <= self.ball.roll_below_mm_per_s {
                self.ball.sliding = false;
            }
            let decel = if self.ball.sliding {
                self.ball_spec.slide_decel_mm_per_s2
            } else {
                self.ball_spec.roll_decel_mm_per_s2
            };
            let new_speed = (speed - decel * dt_s).max(0.0);
            self.ball.vel = self.ball.vel * (new_speed / speed);
        }
        self.ball.pos += self.ball.vel * dt_s;

        for i in 0..self.robots.len() {
            let r = self.robots[i].clone();
            if !r.active {
                continue;
            }
            let local = (self.ball.pos - r.pos).rotate(-r.heading_rad);
            let m = motors.get(i).copied().unwrap_or_default();
            let half_w = spec.front_half_width_mm();
            let at_front =
                local.x >= spec.front_mm - 1.0 && local.x <= spec.front_mm + br + 2.0 && local.y.abs() <= half_w;
            if at_front {
                self.touch(i, events);
                if m.kick_mm_per_s > 0.0 {
                    self.kick(i, m.kick_mm_per_s, events);
                    continue;
                }
                let regrip_blocked = self.ball.knocked_off.is_some_and(|(who, _)| who == (r.team, r.robot_id));
                if m.dribble && !regrip_blocked {
                    self.ball.held_by = Some((r.team, r.robot_id));
                    self.ball.pos = self.front_point(&r);
                    self.ball.vel = r.vel;
                    continue;
                }
                // Bounce off the flat face.
                let n = V2::from_angle(r.heading_rad);
                self.bounce(r.pos + n * spec.front_mm + n * br, n, r.vel, self.ball_spec.robot_restitution);
                continue;
            }
            let d = self.ball.pos - r.pos;
            let dist = d.norm();
            if dist < spec.radius_mm + br && dist > 1e-9 && local.x < spec.front_mm {
                let n = d * (1.0 / dist);
                self.touch(i, events);
                self.bounce(r.pos + n * (spec.radius_mm + br), n, r.vel, self.ball_spec.robot_restitution);
            }
        }
        self.collide_ball_walls();
        self.update_goal(before, events);
    }

    /// Whether the ball at `p` is clear of walls and goal boxes (or inside a goal it entered).
    fn ball_fits(&self, p: V2) -> bool {
        let f = &self.field;
        let br = self.ball_spec.radius_mm;
        let inside_walls =
            p.x.abs() <= f.half_length_mm() + f.boundary_mm - br && p.y.abs() <= f.half_width_mm() + f.boundary_mm - br;
        let clear_of_goals = self.goal_walls().iter().all(|&(x0, x1, y0, y1)| {
            let nearest = V2::new(p.x.clamp(x0, x1), p.y.clamp(y0, y1));
            nearest.dist(p) >= br
        });
        inside_walls && clear_of_goals
    }

    /// Moves the ball out to `surface` along `normal` and reflects its velocity relative to `surface_vel`.
    fn bounce(&mut self, surface: V2, normal: V2, surface_vel: V2, restitution: f64) {
        let depth = (surface - self.ball.pos).dot(normal);
        if depth > 0.0 {
            self.ball.pos += normal * depth;
        }
        let rel = self.ball.vel - surface_vel;
        let vn = rel.dot(normal);
        if vn < 0.0 {
            self.ball.vel = surface_vel + rel - normal * ((1.0 + restitution) * vn);
        }
    }

    fn touch(&mut self, i: usize, events: &mut Vec<PhysicsEvent>) {
        let r = &self.robots[i];
        if self.last_touch != Some((r.team, r.robot_id)) {
            events.push(PhysicsEvent::Touch { team: r.team, robot_id: r.robot_id });
        }
        self.last_touch = Some((r.team, r.robot_id));
    }

    fn kick(&mut self, i: usize, kick_mm_per_s: f64, events: &mut Vec<PhysicsEvent>) {
        let r = self.robots[i].clone();
        let speed = kick_mm_per_s.min(self.robot_spec.max_kick_mm_per_s);
        let dir = V2::from_angle(r.heading_rad);
        self.ball.held_by = None;
        self.ball.pos = self.front_point(&r) + dir * 1.0;
        self.ball.vel = r.vel + dir * speed;
        self.ball.sliding = true;
        self.ball.roll_below_mm_per_s = self.ball.vel.norm() * 5.0 / 7.0;
        self.touch(i, events);
        events.push(PhysicsEvent::Kick { team: r.team, robot_id: r.robot_id, speed_mm_per_s: self.ball.vel.norm() });
    }

    fn collide_ball_walls(&mut self) {
        let f = self.field.clone();
        let br = self.ball_spec.radius_mm;
        let e = self.ball_spec.wall_restitution;
        let hl = f.half_length_mm();
        if self.ball_in_goal {
            // Inside a goal: its net and walls hold the ball and take most of its speed.
            let back = hl + f.goal_depth_mm - br;
            let side = f.goal_width_mm / 2.0 - br;
            if self.ball.pos.x.abs() > back {
                self.ball.pos.x = back * self.ball.pos.x.signum();
                self.ball.vel.x = -self.ball.vel.x * NET_RESTITUTION;
            }
            if self.ball.pos.y.abs() > side {
                self.ball.pos.y = side * self.ball.pos.y.signum();
                self.ball.vel.y = -self.ball.vel.y * NET_RESTITUTION;
            }
            return;
        }
        // Outside the goals, their side walls and back wall are solid; the mouth is open.
        for wall in self.goal_walls() {
            let (x0, x1, y0, y1) = wall;
            let nearest = V2::new(self.ball.pos.x.clamp(x0, x1), self.ball.pos.y.clamp(y0, y1));
            let d = self.ball.pos - nearest;
            let dist = d.norm();
            if dist < br {
                let out = if dist > 1e-9 { d * (1.0 / dist) } else { V2::new(-nearest.x.signum(), 0.0) };
                self.ball.pos = nearest + out * br;
                let vn = self.ball.vel.dot(out);
                if vn < 0.0 {
                    self.ball.vel -= out * ((1.0 + e) * vn);
                }
            }
        }
        let lim_x = hl + f.boundary_mm - br;
        let lim_y = f.half_width_mm() + f.boundary_mm - br;
        if self.ball.pos.x.abs() > lim_x {
            self.ball.pos.x = lim_x * self.ball.pos.x.signum();
            self.ball.vel.x = -self.ball.vel.x * e;
        }
        if self.ball.pos.y.abs() > lim_y {
            self.ball.pos.y = lim_y * self.ball.pos.y.signum();
            self.ball.vel.y = -self.ball.vel.y * e;
        }
    }

    /// Tracks the ball into and out of the goals: it is in a goal once it
    /// crossed the goal line through the mouth, a goal once wholly over the
    /// line, and out again when it comes back over the line.
    fn update_goal(&mut self, before: V2, events: &mut Vec<PhysicsEvent>) {
        let f = &self.field;
        let (hl, br) = (f.half_length_mm(), self.ball_spec.radius_mm);
        let p = self.ball.pos;
        if !self.ball_in_goal && before.x.abs() <= hl && p.x.abs() > hl && p.y.abs() < f.goal_width_mm / 2.0 {
            self.ball_in_goal = true;
        }
        if self.ball_in_goal && p.x.abs() <= hl {
            self.ball_in_goal = false;
            self.goal_reported = false;
        }
        if self.ball_in_goal && !self.goal_reported && p.x.abs() > hl + br {
            self.goal_reported = true;
            let side = if p.x > 0.0 { Side::Positive } else { Side::Negative };
            events.push(PhysicsEvent::Goal { side });
        }
    }

    /// Whether the ball is inside a goal.
    pub fn ball_in_goal(&self) -> bool {
        self.ball_in_goal
    }
}

fn split_pair<T>(v: &mut [T], i: usize, j: usize) -> (&mut T, &mut T) {
    debug_assert!(i < j);
    let (lo, hi) = v.split_at_mut(j);
    (&mut lo[i], &mut hi[0])
}
