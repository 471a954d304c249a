//! The whole team brain wired together: vision → tracking and world →
//! behaviours → planning and motion control → radio.
//!
//! A [`Pipeline`] is driven only by its inputs: camera frames or ready
//! detections, referee updates and ticks. Each [`tick`](Pipeline::tick)
//! predicts the world to the tick's `now`, lets the AI choose, plans every
//! robot's path with its own seeded ERRT planner, turns paths into velocity
//! commands within the robots' limits, and encodes the radio packet, which
//! it also remembers as sent so the world model predicts our robots by it.
//!
//! ```
//! use pipeline::{Pipeline, PipelineConfig, Team, Tick, TimeNs};
//!
//! let mut brain = Pipeline::new(PipelineConfig::division_b(Team::Blue, 7));
//! let out = brain.tick(&Tick { tick_seq: 0, now_ns: TimeNs::ZERO });
//! assert_eq!(out.radio.packet_seq, 0);
//! assert!(pipeline::radio::decode(&out.radio.bytes).is_ok());
//! ```

use crate::ai::{Ai, AiConfig, Intent};
use crate::geom::{Vec2, wrap_angle};
use crate::planning::{
    DefenceAreas, ErrtConfig, ErrtPlanner, KeepOutBox, MotionLimits, Obstacle, PlanRequest, brake_short_of,
    keep_off_robot, velocity_towards,
};
use crate::vision::Vision;
use crate::world::{WorldConfig, WorldModel};
use crate::{
    CameraFrame, Decision, Detections, FieldGeometry, PipelineError, RadioPacket, RefereeUpdate, RobotCommand,
    RobotCommands, RobotState, Side, Team, Tick, TimeNs, WorldState,
};
use std::collections::BTreeMap;

/// Turn rate per radian of heading error. Vision and radio are some 70 ms late, which would
/// make a gain above about 1/(2·70 ms) ring; the world model predicts our robots' headings from
/// the commands they were sent, which takes most of that delay out, and 8 per second settles
/// without ringing in the simulator (12 rang).
const TURN_GAIN_PER_S: f64 = 8.0;
/// Within this distance of a moving target the robot takes on all of its velocity.
const FOLLOW_TARGET_WITHIN_MM: f64 = 1500.0;
/// A robot whose tracked velocity is this far from its last command is ramped from the tracked one.
const RAMP_TRUST_MM_PER_S: f64 = 600.0;
/// Speed per millimetre left to go near the end of a path, for the same reason.
const POSITION_GAIN_PER_S: f64 = 6.0;
/// How far beyond touching a defence area a field robot's momentum is stopped, millimetres.
const DEFENCE_AREA_CLEARANCE_MM: f64 = 25.0;
/// The least speed at which a field robot found inside a defence area's keep-out leaves it.
const ESCAPE_AREA_MM_PER_S: f64 = 600.0;
/// From a tick to its command moving the robot, seconds: in the simulator a robot's velocity
/// trails the commands by some two intervals.
const COMMAND_TAKES_EFFECT_S: f64 = 0.07;
/// Room kept between a robot of ours and an opponent it comes up to, millimetres: the world model's
/// positions are a few millimetres out, and touching at speed is already a push.
const ROBOT_CONTACT_MARGIN_MM: f64 = 40.0;
/// The share of an opponent's speed away that a robot of ours close behind it may follow at: the
/// world model's velocity lags one that slows down, and our robot's own speed lags its command, so
/// following at the whole of it ends up leaning on the opponent.
const FOLLOW_OPPONENT_SHARE: f64 = 0.5;
/// How far beyond the field lines a robot's centre may run, millimetres: the cameras see that far,
/// and not into the corners behind the goals, where a robot lost from view is driven blind.
const IN_SIGHT_BEYOND_LINES_MM: f64 = 120.0;

/// Everything that sets how the team plays.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PipelineConfig {
    /// Seed of the planners' random draws.
    pub seed: u64,
    /// The world model.
    pub world: WorldConfig,
    /// The behaviours.
    pub ai: AiConfig,
    /// The path planner.
    pub planner: ErrtConfig,
    /// Motion limits of our robots.
    pub motion: MotionLimits,
    /// Top turn rate, radians per second.
    pub max_omega_rad_per_s: f64,
    /// Angular acceleration, radians per second squared.
    pub max_alpha_rad_per_s2: f64,
    /// The interval between ticks (and radio packets).
    pub command_interval_ns: TimeNs,
}

impl PipelineConfig {
    /// Defaults for `our_team` on a Division B field, defending negative x in the first half as blue does.
    pub fn division_b(our_team: Team, seed: u64) -> PipelineConfig {
        PipelineConfig::new(our_team, FieldGeometry::division_b(), seed)
    }

    /// Defaults for `our_team` on `field`; blue defends negative x in the first half.
    pub fn new(our_team: Team, field: FieldGeometry, seed: u64) -> PipelineConfig {
        let first_half_side = if our_team == Team::Blue { Side::Negative } else { Side::Positive };
        let ai = AiConfig::new(our_team, first_half_side, field.clone());
        let motion = MotionLimits {
            max_speed_mm_per_s: ai.robot.max_speed_mm_per_s,
            max_accel_mm_per_s2: ai.robot.max_accel_mm_per_s2 * 0.85,
            // Paths are planned again every tick, so running wide of a corner by a little more
            // than a robot radius costs nothing; slowing to a crawl at every bend costs races.
            corner_overshoot_mm: 120.0,
            ..MotionLimits::default()
        };
        PipelineConfig {
            seed,
            world: WorldConfig::new(our_team, field),
            planner: ErrtConfig { robot_radius_mm: ai.robot.radius_mm, ..ErrtConfig::default() },
            ai,
            motion,
            max_omega_rad_per_s: 8.0,
            max_alpha_rad_per_s2: 40.0,
            command_interval_ns: TimeNs(33_333_333),
        }
    }
}

/// The stages of a tick, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum TickStage {
    /// The world predicted to the tick's time.
    World,
    /// The behaviours decided and assigned.
    Ai,
    /// Paths planned and turned into velocity commands.
    Planning,
    /// The radio packet encoded and the commands handed to the world model.
    Radio,
}

impl TickStage {
    /// The stage's name in benchmarks.
    pub fn name(self) -> &'static str {
        match self {
            TickStage::World => "world",
            TickStage::Ai => "ai",
            TickStage::Planning => "planning",
            TickStage::Radio => "radio",
        }
    }
}

/// What one tick produced, in the order it was made.
#[derive(Debug, Clone, PartialEq)]
pub struct TickOutput {
    /// The world predicted to the tick time.
    pub world: WorldState,
    /// The behaviour tree chosen.
    pub decision: Decision,
    /// Every robot's command and planned path.
    pub commands: RobotCommands,
    /// The radio packet carrying them.
    pub radio: RadioPacket,
}

/// The team brain's state.
pub struct Pipeline {
    config: PipelineConfig,
    vision: Option<Vision>,
    world: WorldModel,
    ai: Ai,
    planners: BTreeMap<u8, ErrtPlanner>,
    /// The field-frame velocity each robot was last told: the ramp starts there.
    last_velocity: BTreeMap<u8, LastVelocity>,
    packet_seq: u32,
}

/// A robot's last commanded field-frame velocity, mm/s: the path's part of it (ramped under the
/// acceleration limit) and all of it as sent (with a moving target's velocity on top).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct LastVelocity {
    ramped: (f64, f64),
    sent: (f64, f64),
}

impl Pipeline {
    /// A fresh brain without vision (it takes ready detections).
    pub fn new(config: PipelineConfig) -> Pipeline {
        Pipeline {
            world: WorldModel::new(config.world.clone()),
            ai: Ai::with_seed(config.ai.clone(), config.seed),
            vision: None,
            planners: BTreeMap::new(),
            last_velocity: BTreeMap::new(),
            packet_seq: 0,
            config,
        }
    }

    /// A fresh brain that segments camera frames itself.
    pub fn with_vision(config: PipelineConfig, vision: Vision) -> Pipeline {
        Pipeline { vision: Some(vision), ..Pipeline::new(config) }
    }

    /// The configuration.
    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// The world model (for its counters).
    pub fn world(&self) -> &WorldModel {
        &self.world
    }

    /// The AI (for the game state it follows).
    pub fn ai(&self) -> &Ai {
        &self.ai
    }

    /// A camera frame: vision finds what it shows and the world takes it.
    pub fn on_frame(&mut self, frame: &CameraFrame) -> Result<Detections, PipelineError> {
        let Some(vision) = &self.vision else {
            return Err(PipelineError::UnsupportedFrame {
                camera_id: frame.camera_id,
                reason: "this pipeline was made without vision: build it with a colour calibration".into(),
            });
        };
        let detections = vision.process(frame)?;
        self.world.on_detections(&detections);
        Ok(detections)
    }

    /// Frames from several cameras at once, processed in parallel; results in input order.
    pub fn on_frames(&mut self, frames: &[&CameraFrame]) -> Vec<Result<Detections, PipelineError>> {
        let Some(vision) = &self.vision else {
            return frames.iter().map(|f| self.on_frame(f)).collect();
        };
        let results = vision.process_all(frames);
        for d in results.iter().flatten() {
            self.world.on_detections(d);
        }
        results
    }

    /// Detections from a camera (a detection-level source, or vision run elsewhere).
    pub fn on_detections(&mut self, detections: &Detections) {
        self.world.on_detections(detections);
    }

    /// A referee command.
    pub fn on_referee(&mut self, update: &RefereeUpdate) {
        self.ai.on_referee(update);
    }

    /// One step of the control loop at `tick.now_ns`.
    pub fn tick(&mut self, tick: &Tick) -> TickOutput {
        self.tick_staged(tick, &mut |_| {})
    }

    /// [`Pipeline::tick`], calling `done` as each stage ends, so a benchmark can read its clock there
    /// (the pipeline reads none).
    pub fn tick_staged(&mut self, tick: &Tick, done: &mut dyn FnMut(TickStage)) -> TickOutput {
        let now_ns = tick.now_ns;
        let world = self.world.predict(now_ns);
        self.world.remember(&world);
        done(TickStage::World);
        let ai = self.ai.tick(&world);
        done(TickStage::Ai);
        let mut commands = Vec::with_capacity(ai.intents.len());
        for intent in &ai.intents {
            let Some(me) =
                world.robots.iter().find(|r| r.team == self.config.ai.our_team && r.robot_id == intent.robot_id)
            else {
                continue;
            };
            commands.push(self.command_for(intent, me, &world));
        }
        commands.sort_by_key(|c| c.robot_id);
        let commands = RobotCommands { now_ns, commands };
        done(TickStage::Planning);
        let decoded: Vec<_> = commands.commands.iter().map(crate::radio::quantise).collect();
        // Ids above 127 cannot be carried; such robots are left out of the packet rather than failing the tick.
        let carried: Vec<_> =
            decoded.into_iter().filter(|c| c.robot_id < 0x80).take(crate::radio::MAX_ROBOTS).collect();
        let bytes = crate::radio::encode(self.packet_seq as u8, &carried).unwrap_or_default();
        let radio = RadioPacket { now_ns, packet_seq: self.packet_seq, bytes, decoded: carried };
        self.packet_seq = self.packet_seq.wrapping_add(1);
        self.world.on_commands(&commands);
        done(TickStage::Radio);
        TickOutput { world, decision: ai.decision, commands, radio }
    }

    fn command_for(&mut self, intent: &Intent, me: &RobotState, world: &WorldState) -> RobotCommand {
        let here = Vec2::new(me.x_mm, me.y_mm);
        let stop = RobotCommand {
            robot_id: intent.robot_id,
            forward_mm_per_s: 0.0,
            left_mm_per_s: 0.0,
            omega_rad_per_s: 0.0,
            kick_mm_per_s: 0.0,
            dribble: false,
            path: vec![here.point()],
        };
        // A target that is not a number (a skill fed an unusable ball) holds the robot where it is.
        let intent = &Intent {
            target: if intent.target.is_finite() { intent.target } else { here },
            target_vel: if intent.target_vel.is_finite() { intent.target_vel } else { Vec2::ZERO },
            face_rad: if intent.face_rad.is_finite() { intent.face_rad } else { me.heading_rad },
            ..intent.clone()
        };
        if intent.halt {
            self.last_velocity.insert(intent.robot_id, LastVelocity::default());
            return stop;
        }
        let path = if intent.direct {
            vec![here.point(), intent.target.point()]
        } else {
            let mut obstacles: Vec<Obstacle> = world
                .robots
                .iter()
                .filter(|r| !(r.team == me.team && r.robot_id == me.robot_id))
                .map(|r| Obstacle {
                    x_mm: r.x_mm,
                    y_mm: r.y_mm,
                    vx_mm_per_s: r.vx_mm_per_s,
                    vy_mm_per_s: r.vy_mm_per_s,
                    radius_mm: self.config.ai.robot.radius_mm,
                })
                .collect();
            if intent.avoid_ball_mm > 0.0
                && let Some(ball) = &world.ball
            {
                obstacles.push(Obstacle {
                    x_mm: ball.x_mm,
                    y_mm: ball.y_mm,
                    vx_mm_per_s: 0.0,
                    vy_mm_per_s: 0.0,
                    radius_mm: (intent.avoid_ball_mm - self.config.planner.robot_radius_mm)
                        .max(self.config.ai.robot.ball_radius_mm),
                });
            }
            let defence_areas = if intent.avoid_defence_areas {
                DefenceAreas::AvoidBoth
            } else {
                DefenceAreas::AvoidOnly(self.ai.game().our_side().opposite())
            };
            let req = PlanRequest {
                start: here.point(),
                goal: intent.target.point(),
                obstacles: &obstacles,
                defence_areas,
                keep_to_half: intent.keep_to_half,
            };
            let (field, planner_config, seed) = (&self.config.ai.field, &self.config.planner, self.config.seed);
            let planner = self.planners.entry(intent.robot_id).or_insert_with(|| {
                ErrtPlanner::new(field.clone(), planner_config.clone(), seed, u64::from(intent.robot_id))
            });
            planner.plan(&req).path
        };
        let dt_s = self.config.command_interval_ns.as_secs_f64();
        let limits = MotionLimits {
            max_speed_mm_per_s: intent.max_speed_mm_per_s.min(self.config.motion.max_speed_mm_per_s),
            ..self.config.motion.clone()
        };
        // Ramp from what the robot was last told, not from the tracked velocity: that lags a
        // tick behind, and ramping from it would halve the acceleration. A robot far off its
        // command (blocked, pushed) ramps from where it really is.
        let measured = (me.vx_mm_per_s, me.vy_mm_per_s);
        // Ramped from the path's own part of the last command, without the moving target's velocity
        // that went on top of it: ramped from the sum, that velocity would be added again every
        // interval, and a robot after a rolling ball would speed up along it without end.
        let current = match self.last_velocity.get(&intent.robot_id) {
            Some(last)
                if Vec2::new(last.sent.0 - measured.0, last.sent.1 - measured.1).norm() < RAMP_TRUST_MM_PER_S =>
            {
                last.ramped
            }
            _ => measured,
        };
        let (mut vx, mut vy) = velocity_towards(&path, current, &limits, dt_s);
        // Near the end, no faster than the position gain allows: vision and the radio are late, and
        // closing the whole gap in one interval would overshoot and oscillate.
        let left_mm = crate::planning::path_length_mm(&path);
        let speed = Vec2::new(vx, vy).norm();
        let cap = left_mm * POSITION_GAIN_PER_S + 30.0;
        if speed > cap && speed > 0.0 {
            (vx, vy) = (vx * cap / speed, vy * cap / speed);
        }
        let ramped = (vx, vy);
        // A moving target: as much of its own velocity on top as goes our way along the path
        // (a ball kicked away must not drag the robot off its path), within the speed limit.
        // Close to the target the whole of it: the robot then moves with the ball it lines up on.
        let heading_along = path.get(1).map(|p| (Vec2::from(*p) - here).unit()).unwrap_or(Vec2::ZERO);
        let along_mm_per_s = intent.target_vel.dot(heading_along);
        let push =
            if left_mm < FOLLOW_TARGET_WITHIN_MM { intent.target_vel } else { heading_along * along_mm_per_s.max(0.0) };
        if push.is_finite() && push != Vec2::ZERO {
            (vx, vy) = (vx + push.x, vy + push.y);
            let total = Vec2::new(vx, vy).norm();
            if total > limits.max_speed_mm_per_s && total > 0.0 {
                let k = limits.max_speed_mm_per_s / total;
                (vx, vy) = (vx * k, vy * k);
            }
        }
        // From where the robot will be when this command takes effect: until then it goes on as it
        // goes now.
        let ahead = here + Vec2::new(measured.0, measured.1) * COMMAND_TAKES_EFFECT_S;
        let ahead = if ahead.is_finite() { ahead } else { here };
        let accel = limits.max_accel_mm_per_s2;
        // Never into an opponent: whatever the path or the target's pull, a robot of ours brakes to a
        // stop touching one, not through it (the planner's obstacles are late and can be left out,
        // as by a start already inside one).
        let contact_mm = 2.0 * self.config.ai.robot.radius_mm + ROBOT_CONTACT_MARGIN_MM;
        for r in world.robots.iter().filter(|r| r.team != me.team) {
            let at = Vec2::new(r.x_mm, r.y_mm) + Vec2::new(r.vx_mm_per_s, r.vy_mm_per_s) * COMMAND_TAKES_EFFECT_S;
            (vx, vy) = keep_off_robot(
                ahead.point(),
                (vx, vy),
                at.point(),
                (r.vx_mm_per_s * FOLLOW_OPPONENT_SHARE, r.vy_mm_per_s * FOLLOW_OPPONENT_SHARE),
                contact_mm,
                accel,
                dt_s,
            );
        }
        // Out of sight a robot only stops going further: its path brings it back, and a push back
        // from behind a goal would be a push into the defence area.
        for keep_out in out_of_sight(&self.config.ai.field) {
            (vx, vy) = brake_short_of(&keep_out, ahead.point(), (vx, vy), measured, accel, dt_s, 0.0);
        }
        if intent.avoid_defence_areas {
            for side in [Side::Negative, Side::Positive] {
                let keep_out = defence_area_keep_out(&self.config.ai.field, side, self.config.ai.robot.radius_mm);
                (vx, vy) =
                    brake_short_of(&keep_out, ahead.point(), (vx, vy), measured, accel, dt_s, ESCAPE_AREA_MM_PER_S);
            }
        }
        let omega = self.turn_rate(wrap_angle(intent.face_rad - me.heading_rad));
        // Into the robot's frame at the middle of the interval, as it turns while it drives.
        let mid_heading = me.heading_rad + omega * dt_s * 0.5;
        let body = Vec2::new(vx, vy).rotate(-mid_heading);
        let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
        let last = LastVelocity { ramped: (finite(ramped.0), finite(ramped.1)), sent: (finite(vx), finite(vy)) };
        self.last_velocity.insert(intent.robot_id, last);
        RobotCommand {
            robot_id: intent.robot_id,
            forward_mm_per_s: finite(body.x),
            left_mm_per_s: finite(body.y),
            omega_rad_per_s: finite(omega),
            kick_mm_per_s: finite(intent.kick_mm_per_s),
            dribble: intent.dribble,
            path,
        }
    }

    /// The turn rate that closes `error_rad` as fast as the limits allow without overshooting.
    /// It is not ramped from the tracked turn rate, which is too noisy for that: the firmware
    /// limits the turn acceleration itself.
    fn turn_rate(&self, error_rad: f64) -> f64 {
        let (w_max, alpha) = (self.config.max_omega_rad_per_s, self.config.max_alpha_rad_per_s2);
        let braking = libm::sqrt(2.0 * alpha * 0.8 * error_rad.abs());
        (error_rad.abs() * TURN_GAIN_PER_S).min(braking).min(w_max) * error_rad.signum()
    }
}

/// Where no robot's centre may run: beyond each field line by more than the cameras see.
fn out_of_sight(field: &FieldGeometry) -> [KeepOutBox; 4] {
    let (x, y) = (field.half_length_mm() + IN_SIGHT_BEYOND_LINES_MM, field.half_width_mm() + IN_SIGHT_BEYOND_LINES_MM);
    let (inf, neg) = (f64::INFINITY, f64::NEG_INFINITY);
    [
        KeepOutBox { min_x_mm: x, min_y_mm: neg, max_x_mm: inf, max_y_mm: inf },
        KeepOutBox { min_x_mm: neg, min_y_mm: neg, max_x_mm: -x, max_y_mm: inf },
        KeepOutBox { min_x_mm: neg, min_y_mm: y, max_x_mm: inf, max_y_mm: inf },
        KeepOutBox { min_x_mm: neg, min_y_mm: neg, max_x_mm: inf, max_y_mm: -y },
    ]
}

/// Where a field robot's centre must not be: the defence area on `side` grown by the robot's
/// radius, since a robot partly inside may not touch the ball, and by a little more for what
/// vision's lag hides; and everything behind it, so that the way out of it never leads into the
/// wall behind the goal.
fn defence_area_keep_out(field: &FieldGeometry, side: Side, robot_radius_mm: f64) -> KeepOutBox {
    let grow_mm = robot_radius_mm + DEFENCE_AREA_CLEARANCE_MM;
    let front = field.half_length_mm() - field.defence_depth_mm;
    let (min_x_mm, max_x_mm) = match side {
        Side::Positive => (front - grow_mm, f64::INFINITY),
        Side::Negative => (f64::NEG_INFINITY, -front + grow_mm),
    };
    let half_w = field.defence_width_mm / 2.0 + grow_mm;
    KeepOutBox { min_x_mm, min_y_mm: -half_w, max_x_mm, max_y_mm: half_w }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BallDetection, GameState, RefereeCommand, RobotDetection};

    fn detections(frame_seq: u32, capture_ns: TimeNs) -> Detections {
        let robot = |team, robot_id: u8, x_mm: f64| RobotDetection {
            team,
            robot_id,
            x_mm,
            y_mm: 200.0 * f64::from(robot_id),
            heading_rad: 0.0,
            confidence: 1.0,
            image_x_px: 0.0,
            image_y_px: 0.0,
        };
        let mut robots: Vec<RobotDetection> = (0..3).map(|id| robot(Team::Blue, id, -1500.0)).collect();
        robots.extend((0..3).map(|id| robot(Team::Yellow, id, 1500.0)));
        Detections {
            camera_id: 0,
            frame_seq,
            capture_ns,
            blobs: vec![],
            robots,
            balls: vec![BallDetection {
                x_mm: 300.0,
                y_mm: -200.0,
                confidence: 1.0,
                area_px: 20,
                image_x_px: 0.0,
                image_y_px: 0.0,
            }],
        }
    }

    fn run() -> Vec<TickOutput> {
        let mut brain = Pipeline::new(PipelineConfig::division_b(Team::Blue, 3));
        brain.on_referee(&RefereeUpdate {
            command_seq: 1,
            command: RefereeCommand::ForceStart,
            stage: GameState::FirstHalf,
            stage_remaining_ns: TimeNs::from_secs(300),
            score_blue: 0,
            score_yellow: 0,
            designated_position: None,
        });
        let mut outs = Vec::new();
        for k in 0..30u32 {
            let now_ns = TimeNs(i64::from(k) * 16_666_667);
            brain.on_detections(&detections(k, now_ns));
            if k % 2 == 0 {
                outs.push(brain.tick(&Tick { tick_seq: u64::from(k / 2), now_ns: now_ns + TimeNs::from_millis(5) }));
            }
        }
        outs
    }

    /// Every tick's radio packet decodes to exactly the commands it records, one per seen robot
    /// of ours, and the sequence numbers count up.
    #[test]
    fn radio_carries_the_commands() {
        let outs = run();
        for (k, out) in outs.iter().enumerate() {
            let packet = crate::radio::decode(&out.radio.bytes).unwrap();
            assert_eq!(packet.commands, out.radio.decoded);
            assert_eq!(usize::from(packet.seq), k);
            let ids: Vec<u8> = out.commands.commands.iter().map(|c| c.robot_id).collect();
            if k > 2 {
                assert_eq!(ids, vec![0, 1, 2], "tick {k}");
            }
            for c in &out.commands.commands {
                assert!(c.forward_mm_per_s.is_finite() && c.omega_rad_per_s.is_finite());
                assert!(libm::hypot(c.forward_mm_per_s, c.left_mm_per_s) <= 3000.0 + 1e-6);
            }
        }
    }

    /// Our robot 1 on the x axis, facing +x, moving along it, tracked.
    fn our_robot_1(x_mm: f64, vx_mm_per_s: f64) -> RobotState {
        RobotState {
            team: Team::Blue,
            robot_id: 1,
            x_mm,
            y_mm: 0.0,
            heading_rad: 0.0,
            vx_mm_per_s,
            vy_mm_per_s: 0.0,
            omega_rad_per_s: 0.0,
            position_sigma_mm: 1.0,
            heading_sigma_rad: 0.01,
            age_ns: TimeNs::ZERO,
            seen_by_cameras: vec![0],
            unseen: false,
        }
    }

    /// A field robot racing at a defence area after a target inside it (a ball rolling in) is
    /// told to brake so that it stops before touching the area; the goalie is not held back.
    #[test]
    fn a_field_robot_is_braked_short_of_a_defence_area() {
        let mut brain = Pipeline::new(PipelineConfig::division_b(Team::Blue, 3));
        let f = brain.config.ai.field.clone();
        let front_x = f.half_length_mm() - f.defence_depth_mm;
        let me = our_robot_1(front_x - 500.0, 2000.0);
        let world = WorldState {
            now_ns: TimeNs::ZERO,
            robots: vec![me.clone()],
            ball: None,
            possession: crate::Possession::Free,
            stale_camera_ids: vec![],
        };
        let mut intent = Intent::halt(1, Vec2::new(front_x + 300.0, 0.0), 0.0);
        (intent.halt, intent.direct, intent.max_speed_mm_per_s) = (false, true, 2500.0);
        intent.target_vel = Vec2::new(1500.0, 0.0);
        let field_vx = |c: &RobotCommand| c.forward_mm_per_s; // heading 0: forward is +x
        let field_player = brain.command_for(&intent, &me, &world);
        // Where the robot is when the command acts, and the stop that must fit before the area.
        let ahead_mm = front_x - 500.0 + 2000.0 * COMMAND_TAKES_EFFECT_S;
        let gap_mm = front_x - brain.config.ai.robot.radius_mm - DEFENCE_AREA_CLEARANCE_MM - ahead_mm;
        let (v, a, dt) = (field_vx(&field_player), brain.config.motion.max_accel_mm_per_s2, 1.0 / 30.0);
        assert!(v > 0.0 && v * dt + v * v / (2.0 * a) <= gap_mm + 1e-6, "v {v} gap {gap_mm}");
        intent.avoid_defence_areas = false;
        let goalie = brain.command_for(&intent, &me, &world);
        assert!(field_vx(&goalie) > v + 100.0, "goalie {} field player {v}", field_vx(&goalie));
    }

    /// A robot racing after a target beyond the goal line, beside the goal, is braked so that it
    /// stops within sight of the cameras; one already beyond that goes no further out, and is not
    /// pushed back either (its path brings it back).
    #[test]
    fn a_robot_is_braked_within_sight() {
        let mut brain = Pipeline::new(PipelineConfig::division_b(Team::Blue, 3));
        let f = brain.config.ai.field.clone();
        let y_mm = f.half_width_mm() - 300.0;
        let beyond_x = f.half_length_mm() + f.boundary_mm - 100.0;
        let world = |me: &RobotState| WorldState {
            now_ns: TimeNs::ZERO,
            robots: vec![me.clone()],
            ball: None,
            possession: crate::Possession::Free,
            stale_camera_ids: vec![],
        };
        let mut intent = Intent::halt(1, Vec2::new(beyond_x, y_mm), 0.0);
        (intent.halt, intent.direct, intent.max_speed_mm_per_s) = (false, true, 3000.0);
        let racing = RobotState { y_mm, ..our_robot_1(f.half_length_mm() - 600.0, 2500.0) };
        let c = brain.command_for(&intent, &racing, &world(&racing));
        let ahead_mm = racing.x_mm + racing.vx_mm_per_s * COMMAND_TAKES_EFFECT_S;
        let gap_mm = f.half_length_mm() + IN_SIGHT_BEYOND_LINES_MM - ahead_mm;
        let (v, a, dt) = (c.forward_mm_per_s, brain.config.motion.max_accel_mm_per_s2, 1.0 / 30.0);
        assert!(v > 0.0 && v * dt + v * v / (2.0 * a) <= gap_mm + 1e-6, "v {v} gap {gap_mm}");
        let out = RobotState { y_mm, ..our_robot_1(f.half_length_mm() + IN_SIGHT_BEYOND_LINES_MM + 50.0, 0.0) };
        let c = brain.command_for(&intent, &out, &world(&out));
        assert!(c.forward_mm_per_s.abs() < 1e-9, "{c:?}");
    }

    /// A robot after a target that moves across its path (a rolling ball it comes round) takes on
    /// the target's velocity once, not once more every interval: driven as told for a second, it
    /// moves along with the target no faster than the target does.
    #[test]
    fn a_moving_target_s_velocity_is_added_once() {
        let mut brain = Pipeline::new(PipelineConfig::division_b(Team::Blue, 3));
        let mut me = our_robot_1(0.0, 0.0);
        let target_vel = Vec2::new(500.0, 0.0);
        let dt_s = brain.config.command_interval_ns.as_secs_f64();
        for k in 0..30 {
            let t_s = f64::from(k) * dt_s;
            let world = WorldState {
                now_ns: TimeNs((t_s * 1e9) as i64),
                robots: vec![me.clone()],
                ball: None,
                possession: crate::Possession::Free,
                stale_camera_ids: vec![],
            };
            let mut intent = Intent::halt(1, Vec2::new(target_vel.x * t_s, -1000.0), 0.0);
            (intent.halt, intent.direct, intent.max_speed_mm_per_s, intent.target_vel) =
                (false, true, 2500.0, target_vel);
            let c = brain.command_for(&intent, &me, &world);
            // Heading 0 throughout: forward is +x, left is +y. The robot does as it is told.
            (me.vx_mm_per_s, me.vy_mm_per_s) = (c.forward_mm_per_s, c.left_mm_per_s);
            (me.x_mm, me.y_mm) = (me.x_mm + me.vx_mm_per_s * dt_s, me.y_mm + me.vy_mm_per_s * dt_s);
            assert!(me.vx_mm_per_s <= target_vel.x + 1.0, "tick {k}: {me:?}");
        }
        assert!(me.vy_mm_per_s < -100.0 || (me.y_mm + 1000.0).abs() < 50.0, "{me:?}");
    }

    /// A field robot caught behind the goal line beside the goal leaves the keep-out sideways,
    /// not into the wall behind it.
    #[test]
    fn the_way_out_from_behind_the_goal_is_sideways() {
        let f = FieldGeometry::division_b();
        let behind = crate::Point2Mm { x_mm: f.half_length_mm() + f.boundary_mm - 90.0, y_mm: -609.0 };
        let keep_out = defence_area_keep_out(&f, Side::Positive, 90.0);
        let (vx, vy) =
            brake_short_of(&keep_out, behind, (0.0, 0.0), (0.0, 0.0), 3000.0, 1.0 / 30.0, ESCAPE_AREA_MM_PER_S);
        assert!(vx.abs() < 1e-9 && vy <= -ESCAPE_AREA_MM_PER_S + 1e-9, "({vx}, {vy})");
    }

    /// The same inputs give the same outputs, field for field (the determinism contract).
    #[test]
    fn same_inputs_same_outputs() {
        assert_eq!(run(), run());
    }
}
