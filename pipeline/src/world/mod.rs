//! The predictive world model: the tracker's filtered tracks carried to the
//! tick time. Every detection is late (capture to processing); the AI wants
//! the world as it is *now*.
//!
//! [`WorldModel`] owns a [`Tracker`]. At each tick,
//! [`predict`](WorldModel::predict) extrapolates every track from the
//! capture time of its last detection to `now_ns`: opponents at their
//! observed velocity; our own robots by the commands they were sent since
//! ([`on_commands`](WorldModel::on_commands)), reached under the robots'
//! acceleration limits; the ball sliding then rolling, bouncing off the walls
//! and robots, or carried on a dribbler. The same commands are the control
//! input of our robots' filters as their detections come in. It reports uncertainties, ages,
//! which cameras saw what, who has the ball, and which cameras have stalled.
//!
//! ```
//! use pipeline::world::{WorldConfig, WorldModel};
//! use pipeline::{Detections, FieldGeometry, RobotCommand, RobotCommands, RobotDetection, Team, TimeNs};
//!
//! let mut world = WorldModel::new(WorldConfig::new(Team::Blue, FieldGeometry::small_2005()));
//! for k in 0..10u32 {
//!     let robot = RobotDetection {
//!         team: Team::Blue, robot_id: 3, x_mm: 100.0, y_mm: 0.0, heading_rad: 0.0,
//!         confidence: 1.0, image_x_px: 0.0, image_y_px: 0.0,
//!     };
//!     let capture_ns = TimeNs(i64::from(k) * 16_666_667);
//!     world.on_detections(&Detections { camera_id: 0, frame_seq: k, capture_ns, blobs: vec![], robots: vec![robot], balls: vec![] });
//! }
//! // Told to drive forward at 1 m/s from the last frame on:
//! let command = RobotCommand {
//!     robot_id: 3, forward_mm_per_s: 1000.0, left_mm_per_s: 0.0, omega_rad_per_s: 0.0,
//!     kick_mm_per_s: 0.0, dribble: false, path: vec![],
//! };
//! world.on_commands(&RobotCommands { now_ns: TimeNs(150_000_000), commands: vec![command] });
//! let state = world.predict(TimeNs(200_000_000));
//! let me = &state.robots[0];
//! assert!(me.x_mm > 100.5 && me.vx_mm_per_s > 100.0, "{me:?}");
//! assert_eq!(world.counters().births, 1);
//! ```

mod ball;

use crate::geom::Vec2;
use crate::tracking::{
    BallTrack, CommandedShift, RobotTrack, Tracker, TrackingConfig, TrackingCounters, seconds_between, wrap_angle,
};
use crate::{BallState, Detections, FieldGeometry, Possession, RobotCommands, RobotState, Team, TimeNs, WorldState};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, VecDeque};

/// The robots' build and limits, as the world model predicts them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotLimits {
    /// Radius of the body, millimetres.
    pub radius_mm: f64,
    /// Centre to the flat front (the dribbler), millimetres.
    pub front_mm: f64,
    /// Top speed, millimetres per second.
    pub max_speed_mm_per_s: f64,
    /// Acceleration limit, millimetres per second squared.
    pub max_accel_mm_per_s2: f64,
    /// Top turn rate, radians per second.
    pub max_omega_rad_per_s: f64,
    /// Angular acceleration limit, radians per second squared.
    pub max_alpha_rad_per_s2: f64,
}

impl Default for RobotLimits {
    /// The seed's robots (the simulator's small-2005 preset).
    fn default() -> RobotLimits {
        RobotLimits {
            radius_mm: 90.0,
            front_mm: 73.0,
            max_speed_mm_per_s: 2000.0,
            max_accel_mm_per_s2: 3000.0,
            max_omega_rad_per_s: 8.0,
            max_alpha_rad_per_s2: 40.0,
        }
    }
}

/// The ball's build, for its predicted bounces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BallBuild {
    /// Radius, millimetres.
    pub radius_mm: f64,
    /// Share of normal speed kept off a wall.
    pub wall_restitution: f64,
    /// Share of normal speed kept off a robot.
    pub robot_restitution: f64,
}

impl Default for BallBuild {
    fn default() -> BallBuild {
        BallBuild { radius_mm: 21.5, wall_restitution: 0.6, robot_restitution: 0.35 }
    }
}

/// Everything the world model needs to know.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldConfig {
    /// Our team: its robots are predicted from the commands they were sent.
    pub our_team: Team,
    /// The field (walls for the ball's bounces, limits for absurd detections).
    pub field: FieldGeometry,
    /// Filters and gates.
    pub tracking: TrackingConfig,
    /// Robot build and limits.
    pub robot: RobotLimits,
    /// Ball build.
    pub ball: BallBuild,
    /// A command older than this is no longer obeyed (the firmware's link timeout).
    pub command_timeout_ns: TimeNs,
    /// From sending a command to the robot acting on it.
    pub command_latency_ns: TimeNs,
    /// A camera without a frame for this long is stale.
    pub stale_camera_ns: TimeNs,
    /// Gap between a robot's front and the ball within which the robot has it, millimetres.
    pub possession_gap_mm: f64,
}

impl WorldConfig {
    /// Defaults for the seed's robots and the simulator's vision, with `our_team` on `field`.
    pub fn new(our_team: Team, field: FieldGeometry) -> WorldConfig {
        WorldConfig {
            our_team,
            field,
            tracking: TrackingConfig::default(),
            robot: RobotLimits::default(),
            ball: BallBuild::default(),
            command_timeout_ns: TimeNs::from_millis(250),
            command_latency_ns: TimeNs::ZERO,
            stale_camera_ns: TimeNs::from_millis(200),
            possession_gap_mm: 50.0,
        }
    }
}

/// A command as the world model keeps it: field-independent robot frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sent {
    at_ns: TimeNs,
    forward_mm_per_s: f64,
    left_mm_per_s: f64,
    omega_rad_per_s: f64,
}

/// Commands older than this are forgotten.
const COMMAND_MEMORY_NS: i64 = 2_000_000_000;
/// Integration step of the ball's prediction, seconds (the simulator's physics step).
const BALL_PREDICT_STEP_S: f64 = 0.001;
/// Longest integration step of our robots' prediction from their commands, seconds. A step also
/// ends where the next command takes over, so each command drives for its own time. With that, four
/// physics steps predict as well as two to the hundredth of a millimetre (`wingers eval tracking`:
/// 3.49 mm RMSE either way, median 0.86 against 0.85 mm) in fewer steps; the ball's prediction,
/// kept at the physics step, moved by tenths when its step was lengthened.
const ROBOT_PREDICT_STEP_S: f64 = 0.004;

/// How long one of our robots out of every camera's view is kept by dead reckoning from its
/// commands, from its last detection: long enough to be driven back into view when the reckoning
/// has gone wrong and the way back takes searching (a robot pushed against a wall the cameras do
/// not see stays there for good once it is dropped), short enough that a robot taken off the
/// field does not linger.
const UNSEEN_MEMORY_NS: i64 = 30_000_000_000;
/// How fast the position uncertainty of a robot out of view grows, millimetres per second of dead
/// reckoning: wheel slip and pushes are not in its commands.
const UNSEEN_SIGMA_GROWTH_MM_PER_S: f64 = 200.0;

/// One of our robots as last predicted, to be carried on from its commands once out of view.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LastKnown {
    motion: Motion,
    /// Capture time of its last detection.
    seen_ns: TimeNs,
    position_sigma_mm: f64,
    heading_sigma_rad: f64,
}

/// The tracked world and its prediction to the tick time.
#[derive(Debug, Clone)]
pub struct WorldModel {
    config: WorldConfig,
    tracker: Tracker,
    commands: BTreeMap<u8, VecDeque<Sent>>,
    last_known: BTreeMap<u8, LastKnown>,
}

impl WorldModel {
    /// An empty world.
    pub fn new(config: WorldConfig) -> WorldModel {
        let tracker = Tracker::new(config.tracking.clone(), config.field.clone());
        WorldModel { config, tracker, commands: BTreeMap::new(), last_known: BTreeMap::new() }
    }

    /// The configuration.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// The tracker underneath (tracks at their own times, camera offsets).
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// Everything refused or repaired so far.
    pub fn counters(&self) -> &TrackingCounters {
        self.tracker.counters()
    }

    /// Takes one camera frame's detections. Our robots' filters predict with the commands they
    /// were sent, as [`predict`](WorldModel::predict) does.
    pub fn on_detections(&mut self, d: &Detections) {
        let (config, commands) = (&self.config, &self.commands);
        self.tracker.on_detections_commanded(d, &|t, to| commanded_shift(config, commands, t, to));
    }

    /// The commands just sent to our robots (robot frame: forward and left), in force from
    /// `commands.now_ns` plus the command latency.
    pub fn on_commands(&mut self, commands: &RobotCommands) {
        let at_ns = commands.now_ns + self.config.command_latency_ns;
        for c in &commands.commands {
            let finite = c.forward_mm_per_s.is_finite() && c.left_mm_per_s.is_finite() && c.omega_rad_per_s.is_finite();
            if !finite {
                continue;
            }
            let sent = self.commands.entry(c.robot_id).or_default();
            // Time only moves forward; a command stamped earlier than the last replaces nothing before it.
            if sent.back().is_some_and(|s| s.at_ns > at_ns) {
                continue;
            }
            sent.push_back(Sent {
                at_ns,
                forward_mm_per_s: c.forward_mm_per_s,
                left_mm_per_s: c.left_mm_per_s,
                omega_rad_per_s: c.omega_rad_per_s,
            });
            while sent.len() > 2 && sent.get(1).is_some_and(|s| at_ns.0 - s.at_ns.0 > COMMAND_MEMORY_NS) {
                sent.pop_front();
            }
        }
    }

    /// Cameras without a frame for longer than the stale time at `now_ns`, sorted.
    pub fn stale_camera_ids(&self, now_ns: TimeNs) -> Vec<u8> {
        let limit = self.config.stale_camera_ns.0;
        self.tracker.camera_capture_ns().filter(|(_, t)| now_ns.0 - t.0 > limit).map(|(id, _)| id).collect()
    }

    fn alive(&self, time_ns: TimeNs, now_ns: TimeNs) -> bool {
        now_ns.0 - time_ns.0 <= self.config.tracking.track_timeout_ns.0
    }

    /// The world predicted to `now_ns`. Our robots out of view since the last
    /// [`remember`](WorldModel::remember) are in it too, marked `unseen`, carried on by their commands.
    pub fn predict(&self, now_ns: TimeNs) -> WorldState {
        let mut robots: Vec<RobotState> = self
            .tracker
            .robots()
            .filter(|t| self.alive(t.time_ns(), now_ns))
            .map(|t| self.predict_robot(t, now_ns))
            .collect();
        let ball = self
            .tracker
            .ball()
            .filter(|b| self.alive(b.time_ns(), now_ns))
            .map(|b| ball::predict(b, now_ns, &self.config, &robots, &self.tracker));
        let tracked = robots.len();
        for (&robot_id, known) in &self.last_known {
            let ours = |r: &RobotState| r.team == self.config.our_team && r.robot_id == robot_id;
            if now_ns.0 - known.seen_ns.0 <= UNSEEN_MEMORY_NS && !robots[..tracked].iter().any(ours) {
                robots.push(self.reckon(robot_id, known, now_ns));
            }
        }
        if robots.len() > tracked {
            robots.sort_by_key(|r| (r.team, r.robot_id));
        }
        self.state(now_ns, robots, ball)
    }

    /// Keeps where our robots are in `world` (the latest [`predict`](WorldModel::predict)), so that
    /// one that goes out of every camera's view is carried on from there by its commands.
    pub fn remember(&mut self, world: &WorldState) {
        self.last_known.clear();
        for r in world.robots.iter().filter(|r| r.team == self.config.our_team) {
            let motion = Motion {
                at_ns: world.now_ns,
                pos: [r.x_mm, r.y_mm],
                vel: [r.vx_mm_per_s, r.vy_mm_per_s],
                heading_rad: r.heading_rad,
                omega_rad_per_s: r.omega_rad_per_s,
            };
            let known = LastKnown {
                motion,
                seen_ns: TimeNs(world.now_ns.0 - r.age_ns.0),
                position_sigma_mm: r.position_sigma_mm,
                heading_sigma_rad: r.heading_sigma_rad,
            };
            self.last_known.insert(r.robot_id, known);
        }
    }

    /// Our robot `robot_id` out of view, carried from where it was last known to `now_ns` by the
    /// commands in force (or at its last velocity before any).
    fn reckon(&self, robot_id: u8, known: &LastKnown, now_ns: TimeNs) -> RobotState {
        let m = known.motion;
        let dt_s = seconds_between(m.at_ns, now_ns).max(0.0);
        let (pos, vel, heading_rad, omega_rad_per_s) = match self.commands.get(&robot_id) {
            Some(sent) if !sent.is_empty() && now_ns > m.at_ns => drive(&self.config, m, now_ns, sent),
            _ => {
                let (pos, vel, heading_rad) = coast(&self.config, m, dt_s);
                (pos, vel, heading_rad, m.omega_rad_per_s)
            }
        };
        RobotState {
            team: self.config.our_team,
            robot_id,
            x_mm: pos[0],
            y_mm: pos[1],
            heading_rad: wrap_angle(heading_rad),
            vx_mm_per_s: vel[0],
            vy_mm_per_s: vel[1],
            omega_rad_per_s,
            position_sigma_mm: known.position_sigma_mm + UNSEEN_SIGMA_GROWTH_MM_PER_S * dt_s,
            heading_sigma_rad: known.heading_sigma_rad,
            age_ns: TimeNs((now_ns.0 - known.seen_ns.0).max(0)),
            seen_by_cameras: Vec::new(),
            unseen: true,
        }
    }

    /// The filter without prediction: every track at the capture time of its last detection
    /// (`now_ns` is the newest capture time).
    pub fn estimate(&self) -> WorldState {
        let now_ns = self.tracker.latest_capture_ns().unwrap_or(TimeNs::ZERO);
        let robots: Vec<RobotState> = self
            .tracker
            .robots()
            .filter(|t| self.alive(t.time_ns(), now_ns))
            .map(|t| self.robot_state(t, t.time_ns(), [t.x.position(), t.y.position()], None, t.heading.position()))
            .collect();
        let ball = self.tracker.ball().filter(|b| self.alive(b.time_ns(), now_ns)).map(|b| self.ball_state(b));
        self.state(now_ns, robots, ball)
    }

    fn state(&self, now_ns: TimeNs, robots: Vec<RobotState>, ball: Option<BallState>) -> WorldState {
        let possession = ball.as_ref().map_or(Possession::Free, |b| self.possession(&robots, b));
        WorldState { now_ns, robots, ball, possession, stale_camera_ids: self.stale_camera_ids(now_ns) }
    }

    fn ball_state(&self, b: &BallTrack) -> BallState {
        BallState {
            x_mm: b.x.position(),
            y_mm: b.y.position(),
            vx_mm_per_s: b.x.velocity(),
            vy_mm_per_s: b.y.velocity(),
            position_sigma_mm: libm::sqrt((b.x.position_sigma().powi(2) + b.y.position_sigma().powi(2)) / 2.0),
            age_ns: TimeNs::ZERO,
            seen_by_cameras: b.seen_by(self.config.tracking.seen_window_ns),
        }
    }

    /// A track as a state at `now_ns` with the given position, velocity (filter's if `None`) and heading.
    fn robot_state(
        &self,
        t: &RobotTrack,
        now_ns: TimeNs,
        pos: [f64; 2],
        motion: Option<([f64; 2], f64)>,
        heading_rad: f64,
    ) -> RobotState {
        let c = &self.config.tracking;
        let (_, _, var_x) = t.x.predicted(now_ns, c.robot_accel_sigma_mm_per_s2);
        let (_, _, var_y) = t.y.predicted(now_ns, c.robot_accel_sigma_mm_per_s2);
        let (_, _, var_h) = t.heading.predicted(now_ns, c.robot_alpha_sigma_rad_per_s2);
        let (vel, omega) = motion.unwrap_or(([t.x.velocity(), t.y.velocity()], t.heading.velocity()));
        RobotState {
            team: t.team,
            robot_id: t.robot_id,
            x_mm: pos[0],
            y_mm: pos[1],
            heading_rad: wrap_angle(heading_rad),
            vx_mm_per_s: vel[0],
            vy_mm_per_s: vel[1],
            omega_rad_per_s: omega,
            position_sigma_mm: libm::sqrt((var_x + var_y).max(0.0) / 2.0),
            heading_sigma_rad: libm::sqrt(var_h.max(0.0)),
            age_ns: TimeNs((now_ns.0 - t.time_ns().0).max(0)),
            seen_by_cameras: t.seen_by(c.seen_window_ns),
            unseen: false,
        }
    }

    fn predict_robot(&self, t: &RobotTrack, now_ns: TimeNs) -> RobotState {
        let dt = seconds_between(t.time_ns(), now_ns);
        let ours = t.team == self.config.our_team;
        let sent = self.commands.get(&t.robot_id).filter(|s| ours && !s.is_empty());
        match sent {
            Some(sent) if dt > 0.0 => {
                let (pos, vel, heading, omega) = drive(&self.config, Motion::of_track(t), now_ns, sent);
                self.robot_state(t, now_ns, pos, Some((vel, omega)), heading)
            }
            _ => {
                let (pos, vel, heading) = coast(&self.config, Motion::of_track(t), dt);
                let motion = (vel != [t.x.velocity(), t.y.velocity()]).then_some((vel, t.heading.velocity()));
                self.robot_state(t, now_ns, pos, motion, heading)
            }
        }
    }

    /// The robot nearest the ball with the ball at its front within the gap; contested if robots of
    /// both teams have it there.
    fn possession(&self, robots: &[RobotState], ball: &BallState) -> Possession {
        let lim = &self.config.robot;
        let reach = lim.front_mm + self.config.ball.radius_mm + self.config.possession_gap_mm;
        // A robot out of view is only where its commands would have taken it: it holds nothing.
        let mut holders: Vec<(f64, Team, u8)> = robots
            .iter()
            .filter(|r| !r.unseen)
            .filter_map(|r| {
                let (dx, dy) = (ball.x_mm - r.x_mm, ball.y_mm - r.y_mm);
                let (s, c) = libm::sincos(r.heading_rad);
                let (fwd, side) = (c * dx + s * dy, -s * dx + c * dy);
                // In front of the dribbler: ahead of the flat face and within its width (plus the ball).
                let front = fwd > 0.0 && fwd <= reach && side.abs() <= lim.radius_mm * 0.8;
                front.then(|| (Vec2::new(dx, dy).norm(), r.team, r.robot_id))
            })
            .collect();
        holders.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
        match holders.first() {
            None => Possession::Free,
            Some(first) if holders.iter().any(|h| h.1 != first.1) => Possession::Contested,
            Some(&(_, team, robot_id)) => Possession::Robot { team, robot_id },
        }
    }
}

/// A robot's centre held a radius inside the boundary walls, its velocity into a wall it reached stopped:
/// a robot hidden behind a goal line is not predicted through the wall.
fn inside_walls(config: &WorldConfig, pos: [f64; 2], vel: &mut [f64; 2]) -> [f64; 2] {
    let f = &config.field;
    let r = config.robot.radius_mm;
    let limits = [f.half_length_mm() + f.boundary_mm - r, f.half_width_mm() + f.boundary_mm - r];
    let mut out = pos;
    for axis in 0..2 {
        if out[axis].abs() > limits[axis] {
            out[axis] = limits[axis].copysign(out[axis]);
            if vel[axis] * out[axis] > 0.0 {
                vel[axis] = 0.0;
            }
        }
    }
    out
}

/// Where one of our robots is and how it moves at one moment: where a prediction from its
/// commands starts.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Motion {
    at_ns: TimeNs,
    pos: [f64; 2],
    vel: [f64; 2],
    heading_rad: f64,
    omega_rad_per_s: f64,
}

impl Motion {
    /// A track's filtered state at its own time.
    fn of_track(t: &RobotTrack) -> Motion {
        Motion {
            at_ns: t.time_ns(),
            pos: [t.x.position(), t.y.position()],
            vel: [t.x.velocity(), t.y.velocity()],
            heading_rad: t.heading.position(),
            omega_rad_per_s: t.heading.velocity(),
        }
    }
}

/// A robot carried `dt_s` on from `start` at its velocity and turn rate, stopped at the walls:
/// (position, velocity, heading).
fn coast(config: &WorldConfig, start: Motion, dt_s: f64) -> ([f64; 2], [f64; 2], f64) {
    let pos = [start.pos[0] + start.vel[0] * dt_s, start.pos[1] + start.vel[1] * dt_s];
    let heading_rad = start.heading_rad + start.omega_rad_per_s * dt_s;
    let mut vel = start.vel;
    let pos = inside_walls(config, pos, &mut vel);
    (pos, vel, heading_rad)
}

/// Our robot from `start` to `now_ns`: each command in force, reached under the limits.
fn drive(config: &WorldConfig, start: Motion, now_ns: TimeNs, sent: &VecDeque<Sent>) -> ([f64; 2], [f64; 2], f64, f64) {
    let lim = &config.robot;
    let [mut px, mut py] = start.pos;
    let [mut vx, mut vy] = start.vel;
    let (mut heading, mut omega) = (start.heading_rad, start.omega_rad_per_s);
    let mut at = start.at_ns;
    let step_ns = (ROBOT_PREDICT_STEP_S * 1e9) as i64;
    // The same command and heading from one step to the next give the same target and turn:
    // kept by their bits, so a step computes them only when they change.
    let mut target_of: Option<([u64; 2], (f64, f64))> = None;
    let mut turn_of: Option<(u64, (f64, f64))> = None;
    // The first command sent after `at`; the commands are in time order, so it only moves on.
    let mut newer = sent.partition_point(|s| s.at_ns <= at);
    while at < now_ns {
        // The command in force during this step: the newest sent before it, unless the link timed out.
        while sent.get(newer).is_some_and(|s| s.at_ns <= at) {
            newer += 1;
        }
        // A step ends where the next command takes over, so that each drives for its own time.
        let until_ns = sent.get(newer).map_or(now_ns.0, |s| s.at_ns.0.min(now_ns.0));
        let h_ns = step_ns.min(until_ns - at.0);
        let h = h_ns as f64 * 1e-9;
        let command = match newer.checked_sub(1).map(|i| &sent[i]) {
            Some(s) if at.0 - s.at_ns.0 <= config.command_timeout_ns.0 => {
                Some((s.forward_mm_per_s, s.left_mm_per_s, s.omega_rad_per_s))
            }
            Some(_) => Some((0.0, 0.0, 0.0)),
            // Nothing sent before this moment: the observed motion goes on.
            None => None,
        };
        if let Some((fwd, left, w)) = command {
            let key = [fwd.to_bits(), left.to_bits()];
            let (mut tx, mut ty) = match target_of {
                Some((k, t)) if k == key => t,
                _ => {
                    let t = clamp_norm(fwd, left, lim.max_speed_mm_per_s);
                    target_of = Some((key, t));
                    t
                }
            };
            let (s, c) = match turn_of {
                Some((k, sc)) if k == heading.to_bits() => sc,
                _ => {
                    let sc = libm::sincos(heading);
                    turn_of = Some((heading.to_bits(), sc));
                    sc
                }
            };
            (tx, ty) = (c * tx - s * ty, s * tx + c * ty);
            let (dvx, dvy) = clamp_norm(tx - vx, ty - vy, lim.max_accel_mm_per_s2 * h);
            vx += dvx;
            vy += dvy;
            let w_target = w.clamp(-lim.max_omega_rad_per_s, lim.max_omega_rad_per_s);
            omega += (w_target - omega).clamp(-lim.max_alpha_rad_per_s2 * h, lim.max_alpha_rad_per_s2 * h);
        }
        px += vx * h;
        py += vy * h;
        heading += omega * h;
        let mut v = [vx, vy];
        [px, py] = inside_walls(config, [px, py], &mut v);
        [vx, vy] = v;
        at = TimeNs(at.0 + h_ns);
    }
    ([px, py], [vx, vy], wrap_angle(heading), omega)
}

/// How the commands sent to our robot `t` move it from its track's time to `to_ns`, beyond the
/// constant-velocity model; `None` for another team's robot or before any command was in force.
fn commanded_shift(
    config: &WorldConfig,
    commands: &BTreeMap<u8, VecDeque<Sent>>,
    t: &RobotTrack,
    to_ns: TimeNs,
) -> Option<CommandedShift> {
    if t.team != config.our_team || to_ns <= t.time_ns() {
        return None;
    }
    let sent = commands.get(&t.robot_id)?;
    sent.front().filter(|s| s.at_ns <= t.time_ns())?;
    let dt = seconds_between(t.time_ns(), to_ns);
    let (pos, vel, heading, omega) = drive(config, Motion::of_track(t), to_ns, sent);
    let (vx, vy, w) = (t.x.velocity(), t.y.velocity(), t.heading.velocity());
    Some(CommandedShift {
        position_mm: [pos[0] - (t.x.position() + vx * dt), pos[1] - (t.y.position() + vy * dt)],
        velocity_mm_per_s: [vel[0] - vx, vel[1] - vy],
        heading_rad: wrap_angle(heading - (t.heading.position() + w * dt)),
        omega_rad_per_s: omega - w,
    })
}

fn clamp_norm(x: f64, y: f64, max: f64) -> (f64, f64) {
    // Well inside the limit by the squared norm (its rounding is far below the margin), the vector
    // is returned as it is, as the exact test below would return it.
    if (1e-100..=1e100).contains(&max) && x * x + y * y <= max * max * (1.0 - 1e-9) {
        return (x, y);
    }
    // Speeds and their changes are far from where squaring over- or underflows, so no hypot.
    let n = libm::sqrt(x * x + y * y);
    if n > max && n > 0.0 { (x * max / n, y * max / n) } else { (x, y) }
}

#[cfg(test)]
mod tests;
