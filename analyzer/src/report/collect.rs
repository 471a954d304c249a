//! One pass over a log, gathering what the report's plots and tables show.
//!
//! Everything is accumulated while the reader streams the log, so memory
//! grows with the match length only by a few numbers per tick and frame,
//! never by the messages themselves. Camera frames are counted, not decoded.

use crate::AnalyzerError;
use pipeline::{
    Decision, DecisionNode, Detections, GameState, Message, Possession, RefereeCommand, SimTruth, Team, Timing,
    WorldState,
};
use recorder::{LogReader, ReadOptions, RecorderError, ScanEnd};
use std::collections::{BTreeMap, VecDeque};
use std::path::Path;

/// A referee update on the match clock.
#[derive(Debug, Clone)]
pub(crate) struct RefereePoint {
    /// Log time since the start, seconds.
    pub t_s: f64,
    /// Blue goals after it.
    pub blue: u32,
    /// Yellow goals after it.
    pub yellow: u32,
    /// The command.
    pub command: RefereeCommand,
    /// The phase of the match after it.
    pub stage: GameState,
}

impl RefereePoint {
    /// Whether play runs after this command (a restart that may be taken, or free play).
    pub fn play_runs(&self) -> bool {
        matches!(self.command, RefereeCommand::NormalStart | RefereeCommand::ForceStart | RefereeCommand::FreeKick(_))
    }
}

/// Who had the ball at one tick, as the world model estimated it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Holder {
    /// A blue robot.
    Blue,
    /// A yellow robot.
    Yellow,
    /// Robots of both teams on it.
    Contested,
    /// Nobody near it.
    Free,
}

impl Holder {
    fn of(possession: &Possession) -> Holder {
        match possession {
            Possession::Free => Holder::Free,
            Possession::Contested => Holder::Contested,
            Possession::Robot { team: Team::Blue, .. } => Holder::Blue,
            Possession::Robot { team: Team::Yellow, .. } => Holder::Yellow,
        }
    }

    /// Place in plot order: blue, yellow, contested, free.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// One behaviour's use over the log.
#[derive(Debug, Clone, Default)]
pub(crate) struct BehaviourUse {
    /// Decisions (ticks) whose tree held it at least once.
    pub ticks: u64,
    /// Robots it held, summed over ticks (a robot-tick each).
    pub robot_ticks: u64,
    /// Its success estimate each time it was chosen.
    pub estimates: Vec<f64>,
    /// Smallest depth it was seen at (0 = the root).
    pub depth: usize,
}

/// One camera's detections.
#[derive(Debug, Clone, Default)]
pub(crate) struct CameraUse {
    /// Frames with detections.
    pub frames: u64,
    /// Robots detected, summed over frames.
    pub robots: u64,
    /// Frames with at least one ball candidate.
    pub frames_with_ball: u64,
    /// Receive minus capture per frame, milliseconds.
    pub latency_ms: Vec<f64>,
    /// Per frame: log time since the start (s) and robots detected.
    pub robots_at: Vec<(f64, u32)>,
}

/// World against truth at one tick.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TrackError {
    /// Log time since the start, seconds.
    pub t_s: f64,
    /// Mean position error of the robots tracked and true, millimetres.
    pub robot_mean_mm: Option<f64>,
    /// Ball position error, millimetres, when both world and truth have the ball.
    pub ball_mm: Option<f64>,
}

/// A radio packet's place on the link.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RadioPoint {
    /// Log time since the start, seconds.
    pub t_s: f64,
    /// Packets missing in the sequence just before this one.
    pub missing_before: u64,
    /// Bytes on the wire.
    pub bytes: usize,
}

/// Everything the report shows about one log.
#[derive(Debug, Clone, Default)]
pub(crate) struct LogData {
    /// The file, as given.
    pub path: String,
    /// File size.
    pub file_bytes: u64,
    /// Whether the whole file could be read: footer and summary present, no corrupt chunk.
    pub complete: bool,
    /// Damage and anything skipped, in words.
    pub warnings: Vec<String>,
    /// Preset name from the metadata.
    pub preset: Option<String>,
    /// Who played blue and yellow (`wingers` or a built-in style).
    pub blue: Option<String>,
    /// Who played yellow.
    pub yellow: Option<String>,
    /// Which team our pipeline was.
    pub our_team: Option<String>,
    /// `realtime` or `lockstep` for `wingers play`; absent for `sim match`.
    pub played: Option<String>,
    /// The seed.
    pub seed: Option<u64>,
    /// The command that made the log.
    pub command: Option<String>,
    /// First log time, ns.
    pub start_ns: u64,
    /// Last log time, ns.
    pub end_ns: u64,
    /// Messages read, every topic.
    pub messages: u64,
    /// Messages per topic.
    pub topics: BTreeMap<String, u64>,
    /// Referee updates in order.
    pub referee: Vec<RefereePoint>,
    /// Possession per world message: (seconds, holder).
    pub possession: Vec<(f64, Holder)>,
    /// Decisions read.
    pub decisions: u64,
    /// Per behaviour name.
    pub behaviours: BTreeMap<String, BehaviourUse>,
    /// Median tick interval seen in decisions, seconds.
    pub tick_interval_s: f64,
    /// Per camera id.
    pub cameras: BTreeMap<u8, CameraUse>,
    /// `/timing` stages, milliseconds per sample.
    pub stages: BTreeMap<String, Vec<f64>>,
    /// `/timing` drop counters at the end of the log.
    pub drops: BTreeMap<String, u64>,
    /// `/timing` messages read.
    pub timing_messages: u64,
    /// Radio losses counted by `/timing`: log time (s) and packets newly lost (increase of `radio_lost`).
    pub radio_lost_at: Vec<(f64, u64)>,
    /// Radio packets in order.
    pub radio: Vec<RadioPoint>,
    /// Truth messages read.
    pub truth_messages: u64,
    /// World against truth, per matched tick.
    pub tracking: Vec<TrackError>,
    /// Every robot position error, millimetres (for the distribution).
    pub robot_errors_mm: Vec<f64>,
    /// The same per team: blue, then yellow.
    pub team_errors_mm: [Vec<f64>; 2],
    /// Every robot heading error, radians.
    pub heading_errors_rad: Vec<f64>,
    /// Robots of the truth that the world did not track, summed over matched ticks.
    pub robots_untracked: u64,
    /// Robots in the truth, summed over matched ticks.
    pub robots_true: u64,
}

impl LogData {
    /// End minus start, seconds.
    pub fn duration_s(&self) -> f64 {
        (self.end_ns.saturating_sub(self.start_ns)) as f64 * 1e-9
    }

    /// The last score, if the log has referee updates.
    pub fn score(&self) -> Option<(u32, u32)> {
        self.referee.last().map(|r| (r.blue, r.yellow))
    }

    /// Who played a colour, with "(ours)" for our pipeline.
    pub fn team_label(&self, team: Team) -> String {
        let (colour, who) = match team {
            Team::Blue => ("blue", &self.blue),
            Team::Yellow => ("yellow", &self.yellow),
        };
        match who {
            Some(w) => format!("{colour} ({w})"),
            None => colour.to_owned(),
        }
    }

    /// A one-line name for the match.
    pub fn match_name(&self) -> String {
        let mut name = self.preset.clone().unwrap_or_else(|| "no preset recorded".to_owned());
        if let (Some(b), Some(y)) = (&self.blue, &self.yellow) {
            name.push_str(&format!(": {b} (blue) v {y} (yellow)"));
        }
        if let Some(p) = &self.played {
            name.push_str(&format!(", played {p}"));
        }
        name
    }

    /// Seconds since the first message.
    fn t_s(&self, log_time_ns: u64) -> f64 {
        log_time_ns.saturating_sub(self.start_ns) as f64 * 1e-9
    }
}

/// Opens a log for the report, with an error that says what to do.
fn open(path: &Path) -> Result<LogReader<std::io::BufReader<std::fs::File>>, AnalyzerError> {
    let name = path.display().to_string();
    if !path.exists() {
        return Err(AnalyzerError::ReportInput {
            path: name,
            reason: "no such file".to_owned(),
            hint: "give the path of a match log (.mcap): `wingers sim match --out FILE` and `wingers play --out FILE` write one, logs/ holds the golden corpus",
        });
    }
    if path.is_dir() {
        return Err(AnalyzerError::ReportInput {
            path: name,
            reason: "is a folder".to_owned(),
            hint: "give the log files inside it, e.g. DIR/*.mcap",
        });
    }
    LogReader::open(path, ReadOptions::default()).map_err(|e| AnalyzerError::ReportInput {
        path: name,
        reason: e.to_string(),
        hint: "`wingers log info` shows what the file holds, and `wingers log recover IN OUT` rewrites a damaged log so it can be read",
    })
}

/// Reads the whole log once. `progress(bytes)` is called with increments of the file read.
pub(crate) fn collect(path: &Path, progress: &(dyn Fn(u64) + Sync)) -> Result<LogData, AnalyzerError> {
    let mut reader = open(path)?;
    let index = reader.index().clone();
    let mut data = LogData {
        path: path.display().to_string(),
        file_bytes: index.file_len,
        complete: index.is_complete(),
        ..LogData::default()
    };
    if let Some(meta) = reader.meta() {
        data.preset = toml::from_str::<toml::Table>(&meta.config_toml)
            .ok()
            .and_then(|t| t.get("name").and_then(|n| n.as_str()).map(str::to_owned));
        let extra = |key: &str| meta.extra.get(key).cloned();
        data.blue = extra("blue");
        data.yellow = extra("yellow");
        data.our_team = extra("our_team");
        data.played = extra("played");
        data.command = extra("command");
        data.seed = Some(meta.seed);
    }
    let mut acc = Accumulator::default();
    let mut reported_bytes = 0u64;
    let mut decode_warnings = 0u64;
    let mut first_decode_warning = None;
    let mut first = true;
    while let Some(raw) = reader.next_raw() {
        let raw = match raw {
            Ok(raw) => raw,
            Err(e) => {
                // The reader stops after an error it cannot read past; what was read stays.
                data.warnings.push(format!("reading stopped: {e}"));
                data.complete = false;
                break;
            }
        };
        // The reader gives messages in log-time order, so the first is the earliest.
        if first {
            data.start_ns = raw.log_time_ns;
            first = false;
        }
        data.messages += 1;
        data.end_ns = data.end_ns.max(raw.log_time_ns);
        *data.topics.entry(raw.channel.topic.clone()).or_default() += 1;
        if data.messages.is_multiple_of(1024) && raw.block_offset > reported_bytes {
            progress(raw.block_offset - reported_bytes);
            reported_bytes = raw.block_offset;
        }
        // Frames are large and the report needs only their count.
        if raw.schema.as_ref().is_some_and(|s| s.name == pipeline::Family::CameraFrame.schema_name()) {
            continue;
        }
        let receive_ns = raw.log_time_ns;
        match reader.decode(raw) {
            Ok(Some(entry)) => {
                let t_s = data.t_s(receive_ns);
                let latency_ms = (entry.receive_ns.0 - entry.capture_ns.0) as f64 * 1e-6;
                acc.add(&mut data, t_s, latency_ms, entry.message);
            }
            Ok(None) => {}
            Err(e) => {
                decode_warnings += 1;
                first_decode_warning.get_or_insert_with(|| e.to_string());
            }
        }
    }
    progress(index.file_len.saturating_sub(reported_bytes));
    acc.finish(&mut data);

    if let ScanEnd::Truncated { .. } | ScanEnd::MissingEndMagic = index.end {
        data.complete = false;
    }
    // A corrupt chunk loses data as a cut tail does; an unknown topic or one message does not.
    if reader.stats().blocks_corrupt > 0 {
        data.complete = false;
    }
    data.warnings.extend(reader.warnings().iter().map(RecorderError::to_string));
    if let Some(w) = first_decode_warning {
        data.warnings.push(if decode_warnings > 1 {
            format!("{decode_warnings} messages could not be decoded and were left out; the first: {w}")
        } else {
            format!("a message could not be decoded and was left out: {w}")
        });
    }
    Ok(data)
}

/// State carried between messages while reading.
#[derive(Default)]
struct Accumulator {
    last_packet_seq: Option<u32>,
    last_radio_lost: u64,
    decision_times_s: Vec<f64>,
    /// Worlds waiting for a truth at or after their tick (with their log time, s), oldest first.
    worlds: VecDeque<(f64, WorldState)>,
    /// The latest truths, oldest first.
    truths: VecDeque<SimTruth>,
}

/// A world is compared with the truth nearest its tick, if that is this close. Live play
/// ticks a few milliseconds before the simulator's truth, so they never share a time.
const PAIR_WITHIN_NS: i64 = 20_000_000;
/// Truths kept for pairing, behind the newest.
const TRUTH_KEPT_NS: i64 = 100_000_000;

impl Accumulator {
    fn add(&mut self, data: &mut LogData, t_s: f64, latency_ms: f64, message: Message) {
        match message {
            Message::Referee(r) => data.referee.push(RefereePoint {
                t_s,
                blue: r.score_blue,
                yellow: r.score_yellow,
                command: r.command,
                stage: r.stage,
            }),
            Message::World(w) => {
                data.possession.push((t_s, Holder::of(&w.possession)));
                self.worlds.push_back((t_s, w));
            }
            Message::SimTruth(truth) => {
                data.truth_messages += 1;
                let now = truth.sim_ns.0;
                self.truths.push_back(truth);
                self.truths.retain(|t| now - t.sim_ns.0 <= TRUTH_KEPT_NS);
                // Worlds up to this truth's time have seen every truth that could be nearest.
                while let Some((_, w)) = self.worlds.front()
                    && w.now_ns.0 <= now
                {
                    if let Some((world_t_s, world)) = self.worlds.pop_front() {
                        self.pair(data, world_t_s, &world);
                    }
                }
            }
            Message::Decision(d) => self.decision(data, t_s, &d),
            Message::Detections(d) => camera(data, t_s, latency_ms, &d),
            Message::Timing(timing) => self.timing(data, t_s, &timing),
            Message::Radio(packet) => {
                let missing_before = match self.last_packet_seq {
                    // A sequence that goes back is a restarted link, not a loss.
                    Some(last) if packet.packet_seq > last => u64::from(packet.packet_seq - last - 1),
                    _ => 0,
                };
                self.last_packet_seq = Some(packet.packet_seq);
                data.radio.push(RadioPoint { t_s, missing_before, bytes: packet.bytes.len() });
            }
            Message::CameraFrame(_) | Message::Tick(_) | Message::Commands(_) => {}
        }
    }

    fn decision(&mut self, data: &mut LogData, t_s: f64, decision: &Decision) {
        data.decisions += 1;
        self.decision_times_s.push(t_s);
        let mut seen: Vec<&str> = Vec::new();
        fn walk<'a>(node: &'a DecisionNode, depth: usize, data: &mut LogData, seen: &mut Vec<&'a str>) {
            let entry = data
                .behaviours
                .entry(node.behaviour.clone())
                .or_insert_with(|| BehaviourUse { depth, ..BehaviourUse::default() });
            entry.depth = entry.depth.min(depth);
            entry.robot_ticks += node.robot_ids.len() as u64;
            if node.success_estimate.is_finite() {
                entry.estimates.push(node.success_estimate);
            }
            if !seen.contains(&node.behaviour.as_str()) {
                seen.push(&node.behaviour);
                entry.ticks += 1;
            }
            for child in &node.children {
                walk(child, depth + 1, data, seen);
            }
        }
        walk(&decision.root, 0, data, &mut seen);
    }

    fn timing(&mut self, data: &mut LogData, t_s: f64, timing: &Timing) {
        data.timing_messages += 1;
        for s in &timing.stages {
            data.stages.entry(s.stage.clone()).or_default().push(s.duration_ns.0 as f64 * 1e-6);
        }
        for d in &timing.drops {
            data.drops.insert(d.sink.clone(), d.dropped);
            if d.sink == "radio_lost" {
                let new = d.dropped.saturating_sub(self.last_radio_lost);
                self.last_radio_lost = d.dropped;
                if new > 0 {
                    data.radio_lost_at.push((t_s, new));
                }
            }
        }
    }

    /// Compares a world with the nearest truth, moved to the world's tick by its velocities.
    fn pair(&self, data: &mut LogData, t_s: f64, world: &WorldState) {
        let now = world.now_ns.0;
        let nearest = self.truths.iter().min_by_key(|t| (t.sim_ns.0 - now).abs());
        if let Some(truth) = nearest.filter(|t| (t.sim_ns.0 - now).abs() <= PAIR_WITHIN_NS) {
            track_error(data, t_s, world, &advance(truth, now));
        }
    }

    fn finish(&mut self, data: &mut LogData) {
        while let Some((t_s, world)) = self.worlds.pop_front() {
            self.pair(data, t_s, &world);
        }
        let mut gaps: Vec<f64> = self.decision_times_s.windows(2).map(|w| w[1] - w[0]).filter(|g| *g > 0.0).collect();
        gaps.sort_by(f64::total_cmp);
        data.tick_interval_s = gaps.get(gaps.len() / 2).copied().unwrap_or(0.0);
    }
}

fn camera(data: &mut LogData, t_s: f64, latency_ms: f64, d: &Detections) {
    let cam = data.cameras.entry(d.camera_id).or_default();
    cam.frames += 1;
    cam.robots += d.robots.len() as u64;
    cam.frames_with_ball += u64::from(!d.balls.is_empty());
    cam.latency_ms.push(latency_ms);
    cam.robots_at.push((t_s, d.robots.len() as u32));
}

/// The truth moved to `now_ns` at its velocities (a few milliseconds at most).
fn advance(truth: &SimTruth, now_ns: i64) -> SimTruth {
    let dt_s = (now_ns - truth.sim_ns.0) as f64 * 1e-9;
    let mut moved = truth.clone();
    for r in &mut moved.robots {
        r.x_mm += r.vx_mm_per_s * dt_s;
        r.y_mm += r.vy_mm_per_s * dt_s;
        r.heading_rad += r.omega_rad_per_s * dt_s;
    }
    moved.ball.x_mm += moved.ball.vx_mm_per_s * dt_s;
    moved.ball.y_mm += moved.ball.vy_mm_per_s * dt_s;
    moved
}

fn track_error(data: &mut LogData, t_s: f64, world: &WorldState, truth: &SimTruth) {
    let mut sum_mm = 0.0;
    let mut matched = 0u32;
    for true_robot in &truth.robots {
        data.robots_true += 1;
        let tracked = world.robots.iter().find(|r| r.team == true_robot.team && r.robot_id == true_robot.robot_id);
        let Some(tracked) = tracked else {
            data.robots_untracked += 1;
            continue;
        };
        let error_mm = (tracked.x_mm - true_robot.x_mm).hypot(tracked.y_mm - true_robot.y_mm);
        let heading = pipeline::geom::wrap_angle(tracked.heading_rad - true_robot.heading_rad).abs();
        data.robot_errors_mm.push(error_mm);
        data.team_errors_mm[usize::from(true_robot.team == Team::Yellow)].push(error_mm);
        data.heading_errors_rad.push(heading);
        sum_mm += error_mm;
        matched += 1;
    }
    let ball_mm = world.ball.as_ref().map(|b| (b.x_mm - truth.ball.x_mm).hypot(b.y_mm - truth.ball.y_mm));
    data.tracking.push(TrackError { t_s, robot_mean_mm: (matched > 0).then(|| sum_mm / f64::from(matched)), ball_mm });
}

#[cfg(test)]
mod tests {
    use super::*;
    use pipeline::{BallTruth, RobotState, RobotTruth, TimeNs};

    fn world(now_ms: i64, x_mm: f64) -> Message {
        Message::World(WorldState {
            now_ns: TimeNs::from_millis(now_ms),
            robots: vec![RobotState {
                team: Team::Blue,
                robot_id: 1,
                x_mm,
                y_mm: 0.0,
                heading_rad: 0.0,
                vx_mm_per_s: 0.0,
                vy_mm_per_s: 0.0,
                omega_rad_per_s: 0.0,
                position_sigma_mm: 1.0,
                heading_sigma_rad: 0.01,
                age_ns: TimeNs::ZERO,
                seen_by_cameras: vec![0],
                unseen: false,
            }],
            ball: None,
            possession: Possession::Free,
            stale_camera_ids: vec![],
        })
    }

    fn truth(sim_ms: i64, x_mm: f64, vx_mm_per_s: f64) -> Message {
        Message::SimTruth(SimTruth {
            sim_ns: TimeNs::from_millis(sim_ms),
            robots: vec![RobotTruth {
                team: Team::Blue,
                robot_id: 1,
                x_mm,
                y_mm: 0.0,
                heading_rad: 0.0,
                vx_mm_per_s,
                vy_mm_per_s: 0.0,
                omega_rad_per_s: 0.0,
                visible_to_cameras: vec![0],
            }],
            ball: BallTruth {
                x_mm: 0.0,
                y_mm: 0.0,
                z_mm: 21.5,
                vx_mm_per_s: 0.0,
                vy_mm_per_s: 0.0,
                visible_to_cameras: vec![],
            },
        })
    }

    /// Live play ticks 3 ms before the simulator's truth: a world is compared with the
    /// nearest truth moved to its tick, so it waits for a truth after its tick before choosing.
    #[test]
    fn a_world_is_compared_with_the_nearest_truth_at_its_tick() {
        let mut data = LogData::default();
        let mut acc = Accumulator::default();
        acc.add(&mut data, 0.0, 0.0, truth(0, 0.0, 0.0));
        acc.add(&mut data, 0.018, 0.0, world(18, 18.0));
        acc.add(&mut data, 0.020, 0.0, truth(20, 20.0, 1000.0));
        // Too far from any truth (30 ms), so not compared.
        acc.add(&mut data, 0.050, 0.0, world(50, 70.0));
        acc.finish(&mut data);
        assert_eq!(data.tracking.len(), 1);
        assert_eq!(data.robot_errors_mm.len(), 1);
        assert!(data.robot_errors_mm[0].abs() < 1e-9, "paired with the truth at 20 ms: {:?}", data.robot_errors_mm);
        assert_eq!(data.tracking[0].t_s, 0.018);
    }
}
