//! A synthetic match-rate message stream, for the recorder benchmark, test
//! fixtures and the first stored log, until the simulator makes real matches.
//!
//! It is deterministic from its seed: robots circle, the ball drifts, frames
//! are a textured carpet with sensor noise and robot tops drawn on it, and
//! every structured family appears at its match rate (frames and detections
//! per camera at the camera rate, the rest at the seed's 33 ms command
//! interval). Nothing in it is a measurement; it exists to exercise the log.

use crate::LogEntry;
use pipeline::{
    Alternative, BallDetection, BallState, BallTruth, Blob, CameraFrame, Decision, DecisionNode, Detections, DropCount,
    GameState, Message, PixelFormat, Point2Mm, Possession, RadioCommand, RadioPacket, RefereeCommand, RefereeUpdate,
    RobotCommand, RobotCommands, RobotDetection, RobotState, RobotTruth, SimTruth, StageLatency, Team, Tick, TimeNs,
    Timing, WorldState,
};

/// What stream to make.
#[derive(Debug, Clone)]
pub struct SampleSpec {
    /// Cameras, each seeing one half of the field.
    pub cameras: u8,
    /// Frames per second per camera.
    pub fps: u32,
    /// Frame width in pixels.
    pub width_px: u32,
    /// Frame height in pixels.
    pub height_px: u32,
    /// Command interval (the seed's 33 ms).
    pub tick_interval: TimeNs,
    /// Robots per team.
    pub robots_per_team: u8,
    /// Stream length; `None` streams for ever.
    pub duration: Option<TimeNs>,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for SampleSpec {
    fn default() -> Self {
        SampleSpec {
            cameras: 2,
            fps: 60,
            width_px: 640,
            height_px: 480,
            tick_interval: TimeNs::from_micros(33_333),
            robots_per_team: 5,
            duration: Some(TimeNs::from_secs(1)),
            seed: 1,
        }
    }
}

const FIELD_LENGTH_MM: f64 = 4900.0;
const FIELD_WIDTH_MM: f64 = 3400.0;
/// Frame delivery time after capture.
const TRANSFER_NS: i64 = 2_000_000;
/// Vision time after delivery.
const VISION_NS: i64 = 300_000;

/// The stream; an iterator of entries in receive-time order (ties by camera).
pub struct SampleStream {
    spec: SampleSpec,
    frame_index: Vec<u64>,
    tick_index: u64,
    rng: u64,
    queue: std::collections::VecDeque<LogEntry>,
    referee_seq: u32,
}

impl SampleStream {
    /// Starts a stream; sizes of zero are raised to one.
    pub fn new(mut spec: SampleSpec) -> SampleStream {
        spec.cameras = spec.cameras.max(1);
        spec.fps = spec.fps.max(1);
        spec.width_px = spec.width_px.max(1);
        spec.height_px = spec.height_px.max(1);
        spec.robots_per_team = spec.robots_per_team.max(1);
        spec.tick_interval = TimeNs(spec.tick_interval.0.max(1_000_000));
        let rng = spec.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        SampleStream {
            frame_index: vec![0; usize::from(spec.cameras)],
            spec,
            tick_index: 0,
            rng,
            queue: Default::default(),
            referee_seq: 0,
        }
    }

    fn frame_time(&self, camera: usize) -> TimeNs {
        // Cameras are not in sync: each is offset by a fraction of a frame.
        let period = 1_000_000_000 / i64::from(self.spec.fps.max(1));
        TimeNs(self.frame_index[camera] as i64 * period + camera as i64 * period / 3)
    }

    fn tick_time(&self) -> TimeNs {
        TimeNs(self.tick_index as i64 * self.spec.tick_interval.0)
    }

    fn within(&self, t: TimeNs) -> bool {
        self.spec.duration.is_none_or(|d| t < d)
    }

    fn next_event(&mut self) -> bool {
        let mut best: Option<(TimeNs, Option<usize>)> = None;
        for camera in 0..self.frame_index.len() {
            let t = self.frame_time(camera) + TimeNs(TRANSFER_NS);
            if best.is_none_or(|(b, _)| t < b) {
                best = Some((t, Some(camera)));
            }
        }
        let t = self.tick_time();
        if best.is_none_or(|(b, _)| t < b) {
            best = Some((t, None));
        }
        match best {
            Some((_, Some(camera))) => {
                let capture = self.frame_time(camera);
                if !self.within(capture) {
                    return false;
                }
                self.frame_index[camera] += 1;
                self.emit_frame(camera, capture);
            }
            Some((t, None)) => {
                if !self.within(t) {
                    return false;
                }
                self.tick_index += 1;
                self.emit_tick(t);
            }
            None => return false,
        }
        true
    }

    fn next_u64(&mut self) -> u64 {
        // xorshift64*: fast and good enough for texture noise.
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn emit_frame(&mut self, camera: usize, capture: TimeNs) {
        let spec = self.spec.clone();
        let (w, h) = (spec.width_px as usize, spec.height_px as usize);
        let mut data = vec![0u8; w * h * 3];
        for (y, row) in data.chunks_exact_mut(w * 3).enumerate() {
            let stripe = if (y / 24) % 2 == 0 { 6 } else { 0 };
            for px in row.chunks_exact_mut(24) {
                let noise = self.next_u64().to_le_bytes();
                for (i, p) in px.chunks_exact_mut(3).enumerate() {
                    let n = noise[i] & 7;
                    p[0] = 28 + n;
                    p[1] = 112 + stripe + (noise[i] >> 5);
                    p[2] = 40 + (n >> 1);
                }
            }
            for p in row.chunks_exact_mut(3).skip(w - w % 8) {
                p.copy_from_slice(&[28, 112 + stripe, 40]);
            }
        }
        let scale = (w as f64 / (FIELD_LENGTH_MM / f64::from(spec.cameras.max(1)))).min(h as f64 / FIELD_WIDTH_MM);
        let x0 = -FIELD_LENGTH_MM / 2.0 + camera as f64 * FIELD_LENGTH_MM / f64::from(spec.cameras.max(1));
        let to_px = |x_mm: f64, y_mm: f64| ((x_mm - x0) * scale, (FIELD_WIDTH_MM / 2.0 - y_mm) * scale);
        let mut robots = Vec::new();
        let mut blobs = Vec::new();
        for (team, id, x, y, heading) in robot_poses(&spec, capture) {
            let (px, py) = to_px(x, y);
            if px < 0.0 || px >= w as f64 || py < 0.0 || py >= h as f64 {
                continue;
            }
            disc(&mut data, w, h, px, py, 90.0 * scale, [20, 20, 20]);
            let centre = if team == Team::Blue { [30, 60, 220] } else { [230, 210, 30] };
            disc(&mut data, w, h, px, py, 25.0 * scale, centre);
            let label = if team == Team::Blue { "blue" } else { "yellow" };
            blobs.push(Blob {
                label: label.into(),
                centroid_x_px: px,
                centroid_y_px: py,
                area_px: (std::f64::consts::PI * (25.0 * scale).powi(2)) as u32,
                bbox_px: [
                    (px - 25.0 * scale) as u32,
                    (py - 25.0 * scale) as u32,
                    (px + 25.0 * scale) as u32,
                    (py + 25.0 * scale) as u32,
                ],
            });
            robots.push(RobotDetection {
                team,
                robot_id: id,
                x_mm: x,
                y_mm: y,
                heading_rad: heading,
                confidence: 0.98,
                image_x_px: px,
                image_y_px: py,
            });
        }
        let (bx, by) = ball_position(capture);
        let (bpx, bpy) = to_px(bx, by);
        let mut balls = Vec::new();
        if bpx >= 0.0 && bpx < w as f64 && bpy >= 0.0 && bpy < h as f64 {
            disc(&mut data, w, h, bpx, bpy, 21.5 * scale, [250, 120, 20]);
            balls.push(BallDetection {
                x_mm: bx,
                y_mm: by,
                confidence: 0.95,
                area_px: 12,
                image_x_px: bpx,
                image_y_px: bpy,
            });
        }
        blobs.sort_by(|a, b| a.label.cmp(&b.label).then(b.area_px.cmp(&a.area_px)));
        robots.sort_by_key(|r| (r.team, r.robot_id));
        let camera_id = camera as u8;
        let frame_seq = (self.frame_index[camera] - 1) as u32;
        let receive = capture + TimeNs(TRANSFER_NS);
        self.queue.push_back(LogEntry {
            receive_ns: receive,
            capture_ns: capture,
            message: Message::CameraFrame(CameraFrame {
                camera_id,
                frame_seq,
                capture_ns: capture,
                width_px: spec.width_px,
                height_px: spec.height_px,
                pixel_format: PixelFormat::Rgb8,
                data: data.into(),
            }),
        });
        self.queue.push_back(LogEntry {
            receive_ns: receive + TimeNs(VISION_NS),
            capture_ns: capture,
            message: Message::Detections(Detections {
                camera_id,
                frame_seq,
                capture_ns: capture,
                blobs,
                robots,
                balls,
            }),
        });
    }

    fn emit_tick(&mut self, now: TimeNs) {
        let spec = self.spec.clone();
        let tick_seq = self.tick_index - 1;
        let push = |q: &mut std::collections::VecDeque<LogEntry>, m: Message| q.push_back(LogEntry::at(now, m));
        if tick_seq == 0 || tick_seq % 300 == 30 {
            let command =
                if tick_seq == 0 { RefereeCommand::PrepareKickoff(Team::Blue) } else { RefereeCommand::NormalStart };
            self.referee_seq += 1;
            push(
                &mut self.queue,
                Message::Referee(RefereeUpdate {
                    command_seq: self.referee_seq,
                    command,
                    stage: GameState::FirstHalf,
                    stage_remaining_ns: TimeNs::from_secs(300) - now,
                    score_blue: 0,
                    score_yellow: 0,
                    designated_position: None,
                }),
            );
        }
        push(&mut self.queue, Message::Tick(Tick { tick_seq, now_ns: now }));
        let poses = robot_poses(&spec, now);
        let (bx, by) = ball_position(now);
        let robots: Vec<RobotState> = poses
            .iter()
            .map(|&(team, robot_id, x_mm, y_mm, heading_rad)| RobotState {
                team,
                robot_id,
                x_mm,
                y_mm,
                heading_rad,
                vx_mm_per_s: -y_mm * 0.3,
                vy_mm_per_s: x_mm * 0.3,
                omega_rad_per_s: 0.3,
                position_sigma_mm: 1.5,
                heading_sigma_rad: 0.01,
                age_ns: TimeNs::from_millis(12),
                seen_by_cameras: vec![u8::from(x_mm > 0.0) % spec.cameras.max(1)],
                unseen: false,
            })
            .collect();
        push(
            &mut self.queue,
            Message::World(WorldState {
                now_ns: now,
                robots,
                ball: Some(BallState {
                    x_mm: bx,
                    y_mm: by,
                    vx_mm_per_s: 200.0,
                    vy_mm_per_s: 0.0,
                    position_sigma_mm: 1.0,
                    age_ns: TimeNs::from_millis(10),
                    seen_by_cameras: vec![0],
                }),
                possession: Possession::Free,
                stale_camera_ids: Vec::new(),
            }),
        );
        let ours: Vec<u8> = (0..spec.robots_per_team).collect();
        push(
            &mut self.queue,
            Message::Decision(Decision {
                now_ns: now,
                root: DecisionNode {
                    behaviour: "play".into(),
                    robot_ids: ours.clone(),
                    success_estimate: 0.5,
                    reason: "only root behaviour".into(),
                    alternatives: vec![],
                    children: vec![
                        DecisionNode {
                            behaviour: "goalie".into(),
                            robot_ids: vec![0],
                            success_estimate: 0.8,
                            reason: "closest to own goal".into(),
                            alternatives: vec![Alternative {
                                behaviour: "goalie".into(),
                                robot_ids: vec![1],
                                success_estimate: 0.6,
                            }],
                            children: vec![],
                        },
                        DecisionNode {
                            behaviour: "attack".into(),
                            robot_ids: ours[1..].to_vec(),
                            success_estimate: 0.4,
                            reason: "ball in opponent half".into(),
                            alternatives: vec![Alternative {
                                behaviour: "defence".into(),
                                robot_ids: ours[1..].to_vec(),
                                success_estimate: 0.3,
                            }],
                            children: vec![],
                        },
                    ],
                },
            }),
        );
        let commands: Vec<RobotCommand> = poses
            .iter()
            .filter(|p| p.0 == Team::Blue)
            .map(|&(_, robot_id, x, y, _)| RobotCommand {
                robot_id,
                forward_mm_per_s: 500.0,
                left_mm_per_s: 0.0,
                omega_rad_per_s: 0.3,
                kick_mm_per_s: 0.0,
                dribble: false,
                path: vec![Point2Mm { x_mm: x, y_mm: y }, Point2Mm { x_mm: bx, y_mm: by }],
            })
            .collect();
        let decoded: Vec<RadioCommand> = commands.iter().map(pipeline::radio::quantise).collect();
        let bytes = pipeline::radio::encode(tick_seq as u8, &decoded).expect("a sample team fits one packet");
        push(&mut self.queue, Message::Commands(RobotCommands { now_ns: now, commands }));
        push(&mut self.queue, Message::Radio(RadioPacket { now_ns: now, packet_seq: tick_seq as u32, bytes, decoded }));
        push(
            &mut self.queue,
            Message::SimTruth(SimTruth {
                sim_ns: now,
                robots: poses
                    .iter()
                    .map(|&(team, robot_id, x_mm, y_mm, heading_rad)| RobotTruth {
                        team,
                        robot_id,
                        x_mm,
                        y_mm,
                        heading_rad,
                        vx_mm_per_s: -y_mm * 0.3,
                        vy_mm_per_s: x_mm * 0.3,
                        omega_rad_per_s: 0.3,
                        visible_to_cameras: vec![u8::from(x_mm > 0.0) % spec.cameras.max(1)],
                    })
                    .collect(),
                ball: BallTruth {
                    x_mm: bx,
                    y_mm: by,
                    z_mm: 21.5,
                    vx_mm_per_s: 200.0,
                    vy_mm_per_s: 0.0,
                    visible_to_cameras: vec![0],
                },
            }),
        );
        push(
            &mut self.queue,
            Message::Timing(Timing {
                wall_ns: now,
                stages: vec![
                    StageLatency { stage: "vision/0".into(), duration_ns: TimeNs(VISION_NS) },
                    StageLatency {
                        stage: "capture_to_radio".into(),
                        duration_ns: TimeNs(TRANSFER_NS + VISION_NS + 150_000),
                    },
                ],
                drops: vec![DropCount { sink: "log".into(), dropped: 0 }],
            }),
        );
    }
}

impl Iterator for SampleStream {
    type Item = LogEntry;

    fn next(&mut self) -> Option<LogEntry> {
        while self.queue.is_empty() {
            if !self.next_event() {
                return None;
            }
        }
        self.queue.pop_front()
    }
}

/// What a sample run wrote, for checking a log with another reader: per
/// topic the count and the first and last message, as the log stores them
/// (frames as their shape, time stamps, first pixel bytes and byte sum).
#[derive(Debug, Default, serde::Serialize)]
pub struct Manifest {
    /// Per topic, sorted.
    pub topics: std::collections::BTreeMap<String, ManifestTopic>,
}

/// One topic of a [`Manifest`].
#[derive(Debug, serde::Serialize)]
pub struct ManifestTopic {
    /// Schema name.
    pub schema: String,
    /// Messages written.
    pub count: u64,
    /// The first message.
    pub first: serde_json::Value,
    /// The last message.
    pub last: serde_json::Value,
}

impl Manifest {
    /// Notes one entry about to be written.
    pub fn add(&mut self, entry: &LogEntry) {
        let value = serde_json::json!({
            "log_time": entry.receive_ns.0,
            "publish_time": entry.capture_ns.0,
            "message": match &entry.message {
                Message::CameraFrame(f) => serde_json::json!({
                    "camera_id": f.camera_id,
                    "sequence": f.frame_seq,
                    "width": f.width_px,
                    "height": f.height_px,
                    "encoding": f.pixel_format.name(),
                    "step": f.row_bytes(),
                    "first_bytes": f.data.iter().take(16).copied().collect::<Vec<u8>>(),
                    "byte_sum": f.data.iter().map(|&b| u64::from(b)).sum::<u64>(),
                }),
                other => other
                    .to_json()
                    .ok()
                    .and_then(|j| serde_json::from_slice(&j).ok())
                    .unwrap_or(serde_json::Value::Null),
            },
        });
        let topic = crate::topics::topic_of(&entry.message);
        match self.topics.get_mut(&topic) {
            Some(t) => {
                t.count += 1;
                t.last = value;
            }
            None => {
                self.topics.insert(
                    topic,
                    ManifestTopic {
                        schema: entry.message.family().schema_name().to_owned(),
                        count: 1,
                        first: value.clone(),
                        last: value,
                    },
                );
            }
        }
    }
}

fn robot_poses(spec: &SampleSpec, t: TimeNs) -> Vec<(Team, u8, f64, f64, f64)> {
    let s = t.as_secs_f64();
    let mut poses = Vec::new();
    for (k, team) in [Team::Blue, Team::Yellow].into_iter().enumerate() {
        for id in 0..spec.robots_per_team {
            let phase = f64::from(id) * 1.1 + k as f64 * 0.5;
            let radius = 500.0 + 250.0 * f64::from(id);
            let angle = 0.3 * s + phase;
            let cx = if k == 0 { -900.0 } else { 900.0 };
            let heading =
                (angle + std::f64::consts::FRAC_PI_2).sin().atan2((angle + std::f64::consts::FRAC_PI_2).cos());
            poses.push((team, id, cx + radius * angle.cos(), 0.6 * radius * angle.sin(), heading));
        }
    }
    poses
}

fn ball_position(t: TimeNs) -> (f64, f64) {
    let s = t.as_secs_f64();
    (2000.0 * libm::sin(0.2 * s), 1200.0 * libm::cos(0.13 * s))
}

fn disc(data: &mut [u8], w: usize, h: usize, cx: f64, cy: f64, r: f64, rgb: [u8; 3]) {
    let (x_lo, x_hi) = ((cx - r).floor().max(0.0) as usize, ((cx + r).ceil() as usize).min(w.saturating_sub(1)));
    let (y_lo, y_hi) = ((cy - r).floor().max(0.0) as usize, ((cy + r).ceil() as usize).min(h.saturating_sub(1)));
    for y in y_lo..=y_hi {
        for x in x_lo..=x_hi {
            let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
            if dx * dx + dy * dy <= r * r {
                let i = (y * w + x) * 3;
                data[i..i + 3].copy_from_slice(&rgb);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stream_is_deterministic_and_in_receive_order() {
        let spec =
            SampleSpec { width_px: 64, height_px: 48, duration: Some(TimeNs::from_millis(190)), ..Default::default() };
        let a: Vec<LogEntry> = SampleStream::new(spec.clone()).collect();
        let b: Vec<LogEntry> = SampleStream::new(spec).collect();
        assert_eq!(a, b);
        let frames = a.iter().filter(|e| matches!(e.message, Message::CameraFrame(_))).count();
        assert_eq!(frames, 2 * 12, "two cameras at 60 fps for 190 ms");
        let ticks = a.iter().filter(|e| matches!(e.message, Message::Tick(_))).count();
        assert_eq!(ticks, 6, "33.3 ms ticks in 190 ms");
    }
}
