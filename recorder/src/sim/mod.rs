//! The simulated field: the embedded default when no cameras or robots are
//! attached, and the ground truth every accuracy figure is measured against.
//!
//! A [`Simulation`] steps physics at a fixed 1 ms, runs each robot's
//! firmware, the auto-referee and the built-in teams at the seed's 33 ms
//! command interval, and emits what the cameras would deliver at 60 fps per
//! camera: detections with realistic noise, misses and delay. It is
//! lockstep and deterministic from its seed; pacing it to the wall clock is
//! the caller's choice.

mod autocal;
mod detections;
pub mod eval;
pub mod eval_tracking;
mod firmware;
mod geom;
mod opponent;
mod physics;
mod preset;
mod referee;
mod render;

pub use autocal::auto_calibration;
pub use detections::VisionNoise;
pub use firmware::{DriveCommand, Firmware, LINK_TIMEOUT_S};
pub use geom::{V2, wrap_angle};
pub use opponent::OpponentStyle;
pub use physics::{BallBody, MotorCommand, PUSHING_MM, Physics, PhysicsEvent, RobotBody};
pub use preset::{BUILTIN_PRESETS, BallSpec, CameraMount, Preset, RobotSpec};
pub use referee::{AutoReferee, PlayState, PushingFoul, defended_side};
pub use render::{
    CALIBRATION_DOT_RADIUS_MM, CALIBRATION_SQUARE_MM, LightScenario, Renderer, render_calibration, write_png,
};

use crate::LogEntry;
use pipeline::{BallTruth, CameraModel, Message, RobotTruth, SeededRng, SimTruth, Team, TimeNs};
use std::collections::VecDeque;

/// Physics step.
pub const PHYSICS_STEP: TimeNs = TimeNs::from_millis(1);
/// Capture to delivery of a rendered frame.
pub const FRAME_TRANSFER: TimeNs = TimeNs::from_millis(2);
/// The seed's command interval (30 packets a second).
pub const COMMAND_INTERVAL: TimeNs = TimeNs(33_333_333);

/// Who drives a team.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TeamControl {
    /// The simulator's built-in team.
    Builtin(OpponentStyle),
    /// Commands come from outside through [`Simulation::send`] (our pipeline).
    External,
}

/// What to simulate.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Field, robots, ball, cameras.
    pub preset: Preset,
    /// Seed of every random draw.
    pub seed: u64,
    /// Blue team (defends negative x in the first half, kicks off).
    pub blue: TeamControl,
    /// Yellow team.
    pub yellow: TeamControl,
    /// Firmware stability control on.
    pub stability: bool,
    /// Wheel slip and drift on.
    pub slip: bool,
    /// Radio packets lost, as a share.
    pub radio_loss: f64,
    /// Camera frames per second per camera.
    pub fps: u32,
    /// Detection noise, misses and delay; `None` for no camera output.
    pub vision: Option<VisionNoise>,
    /// Ground truth at every camera frame as well as every command tick.
    pub truth_per_frame: bool,
    /// Render camera frames under this light (`None`: no frames).
    pub frames: Option<LightScenario>,
    /// Share of camera frames lost before delivery (a busy USB bus).
    pub frame_drop: f64,
}

impl SimConfig {
    /// A match of two built-in teams on `preset`.
    pub fn new(preset: Preset, seed: u64) -> SimConfig {
        SimConfig {
            preset,
            seed,
            blue: TeamControl::Builtin(OpponentStyle::Balanced),
            yellow: TeamControl::Builtin(OpponentStyle::Balanced),
            stability: true,
            slip: true,
            radio_loss: 0.03,
            fps: 60,
            vision: Some(VisionNoise::realistic()),
            truth_per_frame: false,
            frames: None,
            frame_drop: 0.0,
        }
    }
}

/// A simulated match in progress.
pub struct Simulation {
    config: SimConfig,
    /// Bodies and motion.
    pub physics: Physics,
    /// The referee.
    pub referee: AutoReferee,
    firmware: Vec<Firmware>,
    cameras: Vec<CameraModel>,
    now: TimeNs,
    next_command: TimeNs,
    next_frame: Vec<TimeNs>,
    frame_seq: Vec<u32>,
    /// Separate streams, so switching one kind of noise on or off leaves the others' draws alone.
    radio_rng: SeededRng,
    drop_rng: SeededRng,
    vision_rngs: Vec<SeededRng>,
    renderer: Option<Renderer>,
    delayed: VecDeque<LogEntry>,
    external: Vec<(Team, u8, DriveCommand)>,
    events: Vec<PhysicsEvent>,
    motors: Vec<MotorCommand>,
    /// Radio packets sent and lost, for the record.
    pub radio_sent: u64,
    /// Radio packets lost.
    pub radio_lost: u64,
}

impl Simulation {
    /// Sets up the match; the first step starts the first half.
    pub fn new(config: SimConfig) -> Simulation {
        let p = &config.preset;
        let mut physics =
            Physics::new(p.field.clone(), p.robot.clone(), p.ball.clone(), p.robots_per_team, config.seed);
        physics.slip = config.slip;
        let firmware =
            (0..physics.robots.len()).map(|i| Firmware::new(config.stability, config.seed, i as u64)).collect();
        let cameras: Vec<CameraModel> = p.cameras.iter().map(CameraMount::model).collect();
        let period = 1_000_000_000 / i64::from(config.fps.max(1));
        // Cameras are not synchronised: each starts a fraction of a frame later.
        let next_frame = (0..cameras.len()).map(|i| TimeNs(i as i64 * period / cameras.len().max(1) as i64)).collect();
        let renderer = config.frames.map(|scenario| Renderer::new(p, &cameras, scenario, config.seed));
        Simulation {
            renderer,
            referee: AutoReferee::new(p.half_duration_s, Team::Blue),
            motors: vec![MotorCommand::default(); physics.robots.len()],
            physics,
            firmware,
            frame_seq: vec![0; cameras.len()],
            cameras,
            now: TimeNs::ZERO,
            next_command: TimeNs::ZERO,
            next_frame,
            radio_rng: SeededRng::new(config.seed, 0xCA3E),
            drop_rng: SeededRng::new(config.seed, 0xD809),
            vision_rngs: (0..p.cameras.len() as u64).map(|i| SeededRng::new(config.seed, 0x7150 + i)).collect(),
            delayed: VecDeque::new(),
            external: Vec::new(),
            events: Vec::new(),
            radio_sent: 0,
            radio_lost: 0,
            config,
        }
    }

    /// Simulation time.
    pub fn now(&self) -> TimeNs {
        self.now
    }

    /// The camera models (the truth a calibration should find).
    pub fn cameras(&self) -> &[CameraModel] {
        &self.cameras
    }

    /// The command each robot's firmware obeys now (zero once its link timed out), in the order of
    /// `physics.robots`: what a team's world model knows its robots were told.
    pub fn robot_commands(&self) -> Vec<(Team, u8, DriveCommand)> {
        self.physics.robots.iter().zip(&self.firmware).map(|(r, fw)| (r.team, r.robot_id, fw.command())).collect()
    }

    /// Whether the match is over.
    pub fn finished(&self) -> bool {
        self.referee.stage() == pipeline::GameState::PostGame
    }

    /// Commands for an externally driven team, taken at the next command tick.
    pub fn send(&mut self, team: Team, robot_id: u8, command: DriveCommand) {
        self.external.retain(|(t, id, _)| !(*t == team && *id == robot_id));
        self.external.push((team, robot_id, command));
    }

    /// A radio packet for an externally driven team, as its robots' receivers
    /// decode it; the commands are taken at the next command tick. Returns how
    /// many robots it addressed.
    pub fn send_radio(&mut self, team: Team, bytes: &[u8]) -> Result<usize, pipeline::PipelineError> {
        let packet = pipeline::radio::decode(bytes)?;
        for c in &packet.commands {
            let command = DriveCommand {
                forward_mm_per_s: f64::from(c.forward_mm_per_s),
                left_mm_per_s: f64::from(c.left_mm_per_s),
                omega_rad_per_s: f64::from(c.omega_mrad_per_s) / 1000.0,
                kick_mm_per_s: f64::from(c.kick_cm_per_s) * 10.0,
                dribble: c.dribble,
            };
            self.send(team, c.robot_id, command);
        }
        Ok(packet.commands.len())
    }

    /// The ground truth now.
    pub fn truth(&self) -> SimTruth {
        let p = &self.physics;
        let robots = p
            .robots
            .iter()
            .filter(|r| r.active)
            .map(|r| RobotTruth {
                team: r.team,
                robot_id: r.robot_id,
                x_mm: r.pos.x,
                y_mm: r.pos.y,
                heading_rad: r.heading_rad,
                vx_mm_per_s: r.vel.x,
                vy_mm_per_s: r.vel.y,
                omega_rad_per_s: r.omega_rad_per_s,
                visible_to_cameras: self.seen_by(r.pos, p.robot_spec.height_mm, p.robot_spec.radius_mm),
            })
            .collect();
        SimTruth {
            sim_ns: self.now,
            robots,
            ball: BallTruth {
                x_mm: p.ball.pos.x,
                y_mm: p.ball.pos.y,
                z_mm: p.ball_spec.radius_mm,
                vx_mm_per_s: p.ball.vel.x,
                vy_mm_per_s: p.ball.vel.y,
                visible_to_cameras: self.ball_seen_by(),
            },
        }
    }

    /// Cameras that see the ball: in the image, and its centre not hidden
    /// under a robot's top (a ball on a dribbler often is, seen at an angle).
    fn ball_seen_by(&self) -> Vec<u8> {
        let p = &self.physics;
        let (ball, z) = (p.ball.pos, p.ball_spec.radius_mm);
        let top = p.robot_spec.height_mm;
        self.seen_by(ball, z, p.ball_spec.radius_mm)
            .into_iter()
            .filter(|&id| {
                let Some(cam) = self.cameras.iter().find(|c| c.camera_id == id) else { return false };
                let Some(px) = cam.project([ball.x, ball.y, z]) else { return false };
                // Where the pixel's ray crosses the height of the robot tops.
                let Some(at_top) = cam.unproject(px, top) else { return true };
                !p.robots.iter().any(|r| {
                    let d = V2::new(at_top[0], at_top[1]) - r.pos;
                    let forward = d.dot(V2::from_angle(r.heading_rad));
                    r.active && d.norm() <= p.robot_spec.radius_mm && forward <= p.robot_spec.front_mm
                })
            })
            .collect()
    }

    /// Cameras whose image holds the whole disc of `radius_mm` at `height_mm` around `pos`, sorted.
    fn seen_by(&self, pos: V2, height_mm: f64, radius_mm: f64) -> Vec<u8> {
        self.cameras
            .iter()
            .filter(|c| {
                // The disc's image radius, from the centre's distance below the camera.
                let margin_px = c.focal_px * radius_mm / (c.position_mm[2] - height_mm).max(1.0);
                c.project([pos.x, pos.y, height_mm]).is_some_and(|(u, v)| {
                    u >= margin_px
                        && v >= margin_px
                        && u < f64::from(c.width_px) - margin_px
                        && v < f64::from(c.height_px) - margin_px
                })
            })
            .map(|c| c.camera_id)
            .collect::<std::collections::BTreeSet<u8>>()
            .into_iter()
            .collect()
    }

    /// Advances one physics step, appending every message now due to `out`
    /// (referee updates, truth, delayed detections), in receive-time order.
    pub fn step(&mut self, out: &mut Vec<LogEntry>) {
        let dt_s = PHYSICS_STEP.as_secs_f64();
        if self.now >= self.next_command {
            self.command_tick(out);
            self.next_command = self.next_command + COMMAND_INTERVAL;
        }
        for (i, fw) in self.firmware.iter_mut().enumerate() {
            self.motors[i] = fw.motors(&self.physics.robots[i], dt_s);
        }
        self.events.clear();
        self.physics.step(dt_s, &self.motors, &mut self.events);
        self.now = self.now + PHYSICS_STEP;
        let mut updates = Vec::new();
        self.referee.step(self.now, &mut self.physics, &self.events, &mut updates);
        for u in updates {
            out.push(LogEntry::at(self.now, Message::Referee(u)));
        }
        for cam in 0..self.cameras.len() {
            if self.now >= self.next_frame[cam] {
                self.capture(cam, out);
                self.next_frame[cam] = self.next_frame[cam] + TimeNs(1_000_000_000 / i64::from(self.config.fps.max(1)));
            }
        }
        while self.delayed.front().is_some_and(|e| e.receive_ns <= self.now) {
            if let Some(e) = self.delayed.pop_front() {
                out.push(e);
            }
        }
    }

    fn command_tick(&mut self, out: &mut Vec<LogEntry>) {
        let play = self.referee.play();
        let stage = self.referee.stage();
        for (team, control) in [(Team::Blue, self.config.blue), (Team::Yellow, self.config.yellow)] {
            let commands: Vec<(u8, DriveCommand)> = match control {
                TeamControl::Builtin(style) => opponent::plan(team, style, &self.physics, play, stage),
                TeamControl::External => {
                    // Each command goes out in one packet; without a new one the firmware's link timeout stops the robot.
                    let mine =
                        self.external.iter().filter(|(t, _, _)| *t == team).map(|(_, id, c)| (*id, *c)).collect();
                    self.external.retain(|(t, _, _)| *t != team);
                    mine
                }
            };
            for (robot_id, command) in commands {
                self.radio_sent += 1;
                if self.radio_rng.chance(self.config.radio_loss) {
                    self.radio_lost += 1;
                    continue;
                }
                if let Some(i) = self.physics.index_of(team, robot_id) {
                    self.firmware[i].receive(command);
                }
            }
        }
        out.push(LogEntry::at(self.now, Message::SimTruth(self.truth())));
    }

    fn capture(&mut self, cam: usize, out: &mut Vec<LogEntry>) {
        let capture = self.now;
        if self.config.truth_per_frame {
            out.push(LogEntry::at(capture, Message::SimTruth(self.truth())));
        }
        let seq = self.frame_seq[cam];
        self.frame_seq[cam] = seq.wrapping_add(1);
        // A dropped frame leaves a gap in the camera's frame numbers, as a real one does.
        if self.config.frame_drop > 0.0 && self.drop_rng.chance(self.config.frame_drop) {
            return;
        }
        let truth = self.truth();
        if let Some(renderer) = &self.renderer {
            let frame = renderer.render(cam, seq, capture, &truth);
            // USB transfer of a frame takes a couple of milliseconds.
            let receive = capture + FRAME_TRANSFER;
            let entry = LogEntry { receive_ns: receive, capture_ns: capture, message: Message::CameraFrame(frame) };
            let at = self.delayed.partition_point(|e| e.receive_ns <= entry.receive_ns);
            self.delayed.insert(at, entry);
        }
        let Some(noise) = self.config.vision.clone() else { return };
        let height_mm = self.physics.robot_spec.height_mm;
        let detections = noise.observe(&self.cameras[cam], seq, capture, &truth, height_mm, &mut self.vision_rngs[cam]);
        let receive = capture + noise.delay;
        self.delayed.push_back(LogEntry {
            receive_ns: receive,
            capture_ns: capture,
            message: Message::Detections(detections),
        });
    }

    /// Runs until `until` (or the end of the match), appending messages to `out`.
    pub fn run_until(&mut self, until: TimeNs, out: &mut Vec<LogEntry>) {
        while self.now < until && !self.finished() {
            self.step(out);
        }
    }
}
