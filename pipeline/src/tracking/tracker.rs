//! Detections in, tracks out: validation, deduplication, association with
//! gating, track birth and death, id confusion, per-camera offsets.

use super::filter::{AxisFilter, AxisStep, ModeSetup, seconds_between, wrap_angle};
use crate::geom::Vec2;
use crate::{BallDetection, Detections, FieldGeometry, RobotDetection, Team, TimeNs};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};

/// How the tracker filters and gates; every figure is configurable, the defaults suit the
/// simulator's "Realistic" vision and the 2005 robots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrackingConfig {
    /// Robot position measurement noise, one sigma, millimetres.
    pub robot_position_sigma_mm: f64,
    /// Robot heading measurement noise, one sigma, radians.
    pub robot_heading_sigma_rad: f64,
    /// Ball position measurement noise, one sigma, millimetres.
    pub ball_position_sigma_mm: f64,
    /// Robot process noise while manoeuvring: random acceleration, one sigma, millimetres per second squared.
    pub robot_accel_sigma_mm_per_s2: f64,
    /// Robot process noise while cruising or standing (the quiet model of the two-model filter on x and y),
    /// millimetres per second squared; negative for one model only.
    pub robot_quiet_accel_sigma_mm_per_s2: f64,
    /// Mean time a robot's motion stays quiet, then manoeuvring, before it switches, seconds.
    pub robot_mode_sojourn_s: [f64; 2],
    /// Jerk noise of the ramping model of the filter on x and y (a robot speeding up or slowing down at a
    /// steady rate), millimetres per second cubed; negative for no ramping model.
    pub robot_ramp_jerk_sigma_mm_per_s3: f64,
    /// Mean time a robot's motion keeps ramping before it changes, seconds.
    pub robot_ramp_sojourn_s: f64,
    /// How unsure of a robot's acceleration the quiet and manoeuvring models are, which the ramping model
    /// starts from when it takes over, millimetres per second squared.
    pub robot_unknown_accel_sigma_mm_per_s2: f64,
    /// Robot turn process noise: random angular acceleration, one sigma, radians per second squared.
    pub robot_alpha_sigma_rad_per_s2: f64,
    /// Process noise of the quiet model of our own robots' x and y filters, which becomes the robot
    /// doing as it was told: the world model adds the commanded motion to its prediction, so only
    /// the slip and what the firmware made of the command are left to chance (the manoeuvring model
    /// takes the command too but keeps its own large noise, for a robot held or bumped); millimetres
    /// per second squared.
    pub robot_commanded_accel_sigma_mm_per_s2: f64,
    /// Process noise of our own robots' heading filters, which take the commanded turn; radians per
    /// second squared.
    pub robot_commanded_alpha_sigma_rad_per_s2: f64,
    /// Ball process noise: random acceleration, one sigma, millimetres per second squared.
    pub ball_accel_sigma_mm_per_s2: f64,
    /// Gate: a detection further than this many sigmas (Mahalanobis) from its track is an outlier.
    pub gate_sigmas: f64,
    /// Consistent detections needed before a track is born.
    pub birth_hits: u32,
    /// Consistent outliers that move a track to where they are (a robot put down elsewhere).
    pub relocate_hits: u32,
    /// A track without an update for this long dies.
    pub track_timeout_ns: TimeNs,
    /// A detection captured up to this much before its track's time is carried forward and used;
    /// older ones are dropped and counted.
    pub max_reorder_ns: TimeNs,
    /// Detections further than this outside the walls are absurd, millimetres.
    pub field_margin_mm: f64,
    /// Fastest a robot moves, millimetres per second (birth and relocation consistency).
    pub robot_max_speed_mm_per_s: f64,
    /// Fastest a ball moves, millimetres per second (a kick beyond the gate is still followed within this).
    pub ball_max_speed_mm_per_s: f64,
    /// Ball sliding deceleration, millimetres per second squared (as the simulator's ball).
    pub ball_slide_decel_mm_per_s2: f64,
    /// Ball rolling deceleration, millimetres per second squared.
    pub ball_roll_decel_mm_per_s2: f64,
    /// Learn per-camera offsets from objects seen by two cameras.
    pub learn_camera_offsets: bool,
    /// Slowest learning rate of the camera offsets (the first samples are averaged).
    pub offset_rate: f64,
    /// A track counts as seen by a camera that updated it within this window.
    pub seen_window_ns: TimeNs,
}

impl Default for TrackingConfig {
    fn default() -> TrackingConfig {
        TrackingConfig {
            // As the simulator's "Realistic" vision (`VisionNoise::realistic`).
            robot_position_sigma_mm: 1.3,
            robot_heading_sigma_rad: 0.01,
            ball_position_sigma_mm: 1.0,
            robot_accel_sigma_mm_per_s2: 4000.0,
            robot_quiet_accel_sigma_mm_per_s2: 100.0,
            robot_mode_sojourn_s: [3.0, 0.2],
            robot_ramp_jerk_sigma_mm_per_s3: 2000.0,
            robot_ramp_sojourn_s: 0.6,
            robot_unknown_accel_sigma_mm_per_s2: 1000.0,
            robot_alpha_sigma_rad_per_s2: 40.0,
            robot_commanded_accel_sigma_mm_per_s2: 10.0,
            robot_commanded_alpha_sigma_rad_per_s2: 10.0,
            ball_accel_sigma_mm_per_s2: 1500.0,
            gate_sigmas: 6.0,
            birth_hits: 3,
            relocate_hits: 3,
            track_timeout_ns: TimeNs::from_millis(1000),
            max_reorder_ns: TimeNs::from_millis(25),
            field_margin_mm: 300.0,
            robot_max_speed_mm_per_s: 3000.0,
            ball_max_speed_mm_per_s: 8000.0,
            ball_slide_decel_mm_per_s2: 3400.0,
            ball_roll_decel_mm_per_s2: 350.0,
            learn_camera_offsets: true,
            offset_rate: 0.01,
            seen_window_ns: TimeNs::from_millis(40),
        }
    }
}

/// Everything the tracker refused or repaired, counted.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrackingCounters {
    /// Detection frames received.
    pub frames: u64,
    /// Frames seen before (same camera, same frame number), ignored.
    pub duplicate_frames: u64,
    /// Frames captured before the camera's previous frame, ignored.
    pub out_of_order_frames: u64,
    /// Frames whose capture time leapt far ahead of every camera, ignored until confirmed.
    pub time_leaps: u64,
    /// Detections captured a little before their track's time, carried forward and used.
    pub reordered_detections: u64,
    /// Detections captured too long before their track's time, dropped.
    pub late_detections: u64,
    /// Detections with NaN or infinite numbers, dropped.
    pub non_finite: u64,
    /// Detections outside the walls by more than the margin, or with an impossible id, dropped.
    pub absurd: u64,
    /// Detections outside their track's gate, dropped.
    pub outliers: u64,
    /// Detections of one id that sit on another robot's track (a misread pattern), dropped.
    pub id_confusions: u64,
    /// A second detection of the same robot in one frame, dropped.
    pub repeated_in_frame: u64,
    /// Tracks born.
    pub births: u64,
    /// Tracks that died of silence.
    pub deaths: u64,
    /// Tracks moved to where their consistent outliers were.
    pub relocations: u64,
    /// Ball updates beyond the gate but within reach (kicks, bounces), followed with a loosened filter.
    pub ball_maneuvers: u64,
    /// Robot updates beyond the gate but within a collision's reach, followed with a loosened velocity.
    pub robot_bumps: u64,
}

/// What the commands sent to one of our robots make of its motion up to a time, beyond what the
/// constant-velocity model carries it to: the control input of its filters' prediction.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CommandedShift {
    /// Position, field frame, millimetres.
    pub position_mm: [f64; 2],
    /// Velocity, field frame, millimetres per second.
    pub velocity_mm_per_s: [f64; 2],
    /// Heading, radians.
    pub heading_rad: f64,
    /// Turn rate, radians per second.
    pub omega_rad_per_s: f64,
}

/// The commanded shift of a track up to a time, where commands are known (see
/// [`Tracker::on_detections_commanded`]).
pub type CommandedMotion<'a> = dyn Fn(&RobotTrack, TimeNs) -> Option<CommandedShift> + 'a;

/// One robot's filters.
#[derive(Debug, Clone)]
pub struct RobotTrack {
    /// Team.
    pub team: Team,
    /// Robot id.
    pub robot_id: u8,
    /// Field x.
    pub x: AxisFilter,
    /// Field y.
    pub y: AxisFilter,
    /// Heading.
    pub heading: AxisFilter,
    /// Last update time per camera.
    pub camera_seen_ns: BTreeMap<u8, TimeNs>,
    /// Each camera's last detection of this robot as it saw it (before its offset), when the robot was
    /// slow enough to learn offsets from: time and field position, millimetres.
    raw_seen: BTreeMap<u8, (TimeNs, [f64; 2])>,
    relocation: Option<Pending>,
}

/// The ball's filters.
#[derive(Debug, Clone)]
pub struct BallTrack {
    /// Field x.
    pub x: AxisFilter,
    /// Field y.
    pub y: AxisFilter,
    /// Last update time per camera.
    pub camera_seen_ns: BTreeMap<u8, TimeNs>,
    /// Below this speed a sliding ball rolls; `None` when rolling.
    pub sliding_above_mm_per_s: Option<f64>,
    /// Time of the last kick-like jump, while the ball still slides from it.
    kick_ns: Option<TimeNs>,
    relocation: Option<Pending>,
}

impl RobotTrack {
    /// Time of the estimate.
    pub fn time_ns(&self) -> TimeNs {
        self.x.time_ns()
    }

    /// Cameras that updated it within `window_ns` of its last update, sorted.
    pub fn seen_by(&self, window_ns: TimeNs) -> Vec<u8> {
        seen_by(&self.camera_seen_ns, self.time_ns(), window_ns)
    }
}

impl BallTrack {
    /// Time of the estimate.
    pub fn time_ns(&self) -> TimeNs {
        self.x.time_ns()
    }

    /// Cameras that updated it within `window_ns` of its last update, sorted.
    pub fn seen_by(&self, window_ns: TimeNs) -> Vec<u8> {
        seen_by(&self.camera_seen_ns, self.time_ns(), window_ns)
    }

    /// The deceleration in force at `speed_mm_per_s`.
    pub fn decel_mm_per_s2(&self, speed_mm_per_s: f64, config: &TrackingConfig) -> f64 {
        match self.sliding_above_mm_per_s {
            Some(roll_below) if speed_mm_per_s > roll_below => config.ball_slide_decel_mm_per_s2,
            _ => config.ball_roll_decel_mm_per_s2,
        }
    }
}

fn seen_by(seen: &BTreeMap<u8, TimeNs>, at: TimeNs, window_ns: TimeNs) -> Vec<u8> {
    seen.iter().filter(|(_, t)| at.0 - t.0 <= window_ns.0).map(|(c, _)| *c).collect()
}

/// Consistent detections waiting to become (or move) a track.
#[derive(Debug, Clone, Copy)]
struct Pending {
    hits: u32,
    first: (TimeNs, f64, f64),
    last: (TimeNs, f64, f64),
    heading_rad: f64,
}

impl Pending {
    fn new(t: TimeNs, x: f64, y: f64, heading_rad: f64) -> Pending {
        Pending { hits: 1, first: (t, x, y), last: (t, x, y), heading_rad }
    }

    /// Adds a detection if it is where the last one could have moved to; starts afresh otherwise.
    fn push(&mut self, t: TimeNs, x: f64, y: f64, heading_rad: f64, max_speed: f64, window: TimeNs) {
        let dt = seconds_between(self.last.0, t);
        let reach = max_speed * dt.max(0.0) + 30.0;
        if dt >= 0.0 && t.0 - self.last.0.0 <= window.0 && Vec2::new(x - self.last.1, y - self.last.2).norm() <= reach {
            self.hits += 1;
            self.last = (t, x, y);
            self.heading_rad = heading_rad;
        } else {
            *self = Pending::new(t, x, y, heading_rad);
        }
    }

    fn velocity(&self) -> (f64, f64) {
        let dt = seconds_between(self.first.0, self.last.0);
        if dt > 1e-3 { ((self.last.1 - self.first.1) / dt, (self.last.2 - self.first.2) / dt) } else { (0.0, 0.0) }
    }
}

/// What the tracker knows of one camera.
#[derive(Debug, Clone, Default)]
struct CameraState {
    last_capture_ns: Option<TimeNs>,
    /// Frame numbers recently seen, for deduplication (bounded).
    recent_seqs: BTreeSet<u32>,
    seq_order: std::collections::VecDeque<u32>,
    /// This camera's detections sit this far from the other cameras' (their offsets sum to zero), millimetres.
    offset_mm: [f64; 2],
    /// A capture time far ahead of everything, waiting for a second frame to confirm it.
    leap_ns: Option<TimeNs>,
}

/// A finished or living track's recorded history, for smoothing.
#[derive(Debug, Clone)]
pub(crate) struct TrackHistory {
    pub robot: Option<(Team, u8)>,
    pub axes: Vec<Vec<AxisStep>>,
}

/// Frames seen per camera for deduplication.
const SEQ_MEMORY: usize = 256;
/// A capture this far beyond every camera's newest frame is suspect.
const TIME_LEAP_NS: i64 = 10_000_000_000;
/// The largest offset a camera may be learned to have, millimetres.
const MAX_OFFSET_MM: f64 = 60.0;
/// Offsets are learned only from robots slower than this (filter lag would read as offset).
const OFFSET_MAX_SPEED_MM_PER_S: f64 = 800.0;
/// Two cameras' detections of a robot this close in time are compared for their offsets, nanoseconds.
const OFFSET_PAIR_WINDOW_NS: i64 = 20_000_000;
/// Only a track updated this recently can claim another id's detection as a misread, nanoseconds.
const CONFUSION_FRESH_NS: i64 = 100_000_000;
/// A misread id lies on the robot it belongs to: within this of its track, millimetres.
const CONFUSION_RADIUS_MM: f64 = 90.0;
/// Beyond the distance a robot's top speed covers, this much more is still a bump, millimetres.
const ROBOT_BUMP_MARGIN_MM: f64 = 10.0;
/// Pattern ids run 0..16.
const MAX_ROBOT_ID: u8 = 15;

/// Turns detection frames from every camera into robot and ball tracks.
#[derive(Debug, Clone)]
pub struct Tracker {
    config: TrackingConfig,
    field: FieldGeometry,
    robots: BTreeMap<(Team, u8), RobotTrack>,
    births: BTreeMap<(Team, u8), Pending>,
    ball: Option<BallTrack>,
    ball_birth: Option<Pending>,
    cameras: BTreeMap<u8, CameraState>,
    /// Offset samples taken per camera pair (lower id first).
    offset_pair_samples: BTreeMap<(u8, u8), u64>,
    latest_capture_ns: Option<TimeNs>,
    counters: TrackingCounters,
    recording: bool,
    finished: Vec<TrackHistory>,
}

impl Tracker {
    /// An empty tracker on `field`.
    pub fn new(config: TrackingConfig, field: FieldGeometry) -> Tracker {
        Tracker {
            config,
            field,
            robots: BTreeMap::new(),
            births: BTreeMap::new(),
            ball: None,
            ball_birth: None,
            cameras: BTreeMap::new(),
            offset_pair_samples: BTreeMap::new(),
            latest_capture_ns: None,
            counters: TrackingCounters::default(),
            recording: false,
            finished: Vec::new(),
        }
    }

    /// Records every filter step from now on, for smoothing.
    pub(crate) fn record(&mut self) {
        self.recording = true;
    }

    /// The configuration.
    pub fn config(&self) -> &TrackingConfig {
        &self.config
    }

    /// Everything refused or repaired so far.
    pub fn counters(&self) -> &TrackingCounters {
        &self.counters
    }

    /// Living robot tracks, by team then id.
    pub fn robots(&self) -> impl Iterator<Item = &RobotTrack> {
        self.robots.values()
    }

    /// The ball track, if there is one.
    pub fn ball(&self) -> Option<&BallTrack> {
        self.ball.as_ref()
    }

    /// The newest capture time of any accepted frame.
    pub fn latest_capture_ns(&self) -> Option<TimeNs> {
        self.latest_capture_ns
    }

    /// Each camera's newest capture time, by camera id.
    pub fn camera_capture_ns(&self) -> impl Iterator<Item = (u8, TimeNs)> + '_ {
        self.cameras.iter().filter_map(|(id, c)| c.last_capture_ns.map(|t| (*id, t)))
    }

    /// Each camera's learned offset (its detections against the other cameras'; the offsets sum to zero),
    /// millimetres, by camera id.
    pub fn camera_offsets_mm(&self) -> impl Iterator<Item = (u8, [f64; 2])> + '_ {
        self.cameras.iter().map(|(id, c)| (*id, c.offset_mm))
    }

    /// Takes one camera frame's detections.
    pub fn on_detections(&mut self, d: &Detections) {
        self.on_detections_commanded(d, &|_, _| None);
    }

    /// Takes one camera frame's detections, with `commanded` telling how the commands sent to a
    /// robot move it from its track's time to a later one (`None` for a robot whose commands are
    /// not known); such a robot's filters predict with it and with the smaller commanded noise.
    pub fn on_detections_commanded(&mut self, d: &Detections, commanded: &CommandedMotion<'_>) {
        self.counters.frames += 1;
        let t = d.capture_ns;
        let cam = self.cameras.entry(d.camera_id).or_default();
        if cam.recent_seqs.contains(&d.frame_seq) {
            self.counters.duplicate_frames += 1;
            return;
        }
        if cam.last_capture_ns.is_some_and(|last| t < last) {
            self.counters.out_of_order_frames += 1;
            return;
        }
        if let Some(latest) = self.latest_capture_ns
            && t.0.saturating_sub(latest.0) > TIME_LEAP_NS
        {
            // A second frame near the leap confirms that time moved on (a restart); one alone is a bad clock.
            let confirmed = cam.leap_ns.is_some_and(|l| (t.0 - l.0).abs() < 1_000_000_000);
            if !confirmed {
                cam.leap_ns = Some(t);
                self.counters.time_leaps += 1;
                return;
            }
        }
        cam.leap_ns = None;
        cam.recent_seqs.insert(d.frame_seq);
        cam.seq_order.push_back(d.frame_seq);
        if cam.seq_order.len() > SEQ_MEMORY
            && let Some(old) = cam.seq_order.pop_front()
        {
            cam.recent_seqs.remove(&old);
        }
        cam.last_capture_ns = Some(t);
        let offset = cam.offset_mm;
        self.latest_capture_ns = Some(self.latest_capture_ns.map_or(t, |l| l.max(t)));

        self.expire(t);
        let robots = self.valid_robots(&d.robots, offset);
        let updated: BTreeSet<(Team, u8)> = robots.iter().map(|r| (r.team, r.robot_id)).collect();
        for r in &robots {
            self.robot_detection(d.camera_id, t, r, &updated, offset, commanded);
        }
        self.ball_detection(d.camera_id, t, &d.balls, offset);
    }

    /// Tracks not updated within the timeout before `now` die.
    pub fn expire(&mut self, now: TimeNs) {
        let timeout = self.config.track_timeout_ns;
        let dead: Vec<(Team, u8)> =
            self.robots.iter().filter(|(_, tr)| now.0 - tr.time_ns().0 > timeout.0).map(|(k, _)| *k).collect();
        for key in dead {
            if let Some(track) = self.robots.remove(&key) {
                self.counters.deaths += 1;
                self.finish_robot(track);
            }
        }
        if self.ball.as_ref().is_some_and(|b| now.0 - b.time_ns().0 > timeout.0)
            && let Some(ball) = self.ball.take()
        {
            self.counters.deaths += 1;
            self.finish_ball(ball);
        }
    }

    fn finish_robot(&mut self, mut track: RobotTrack) {
        if self.recording {
            let axes = vec![track.x.take_history(), track.y.take_history(), track.heading.take_history()];
            self.finished.push(TrackHistory { robot: Some((track.team, track.robot_id)), axes });
        }
    }

    fn finish_ball(&mut self, mut ball: BallTrack) {
        if self.recording {
            let axes = vec![ball.x.take_history(), ball.y.take_history()];
            self.finished.push(TrackHistory { robot: None, axes });
        }
    }

    /// Every track's history, finished and living, for the smoother.
    pub(crate) fn take_histories(&mut self) -> Vec<TrackHistory> {
        let robots = std::mem::take(&mut self.robots);
        for (_, track) in robots {
            self.finish_robot(track);
        }
        if let Some(ball) = self.ball.take() {
            self.finish_ball(ball);
        }
        std::mem::take(&mut self.finished)
    }

    fn plausible(&self, x: f64, y: f64) -> bool {
        let f = &self.field;
        x.abs() <= f.half_length_mm() + f.boundary_mm + self.config.field_margin_mm
            && y.abs() <= f.half_width_mm() + f.boundary_mm + self.config.field_margin_mm
    }

    /// Finite, plausible robot detections of this frame, offset-corrected, one per robot (the most confident).
    fn valid_robots(&mut self, robots: &[RobotDetection], offset: [f64; 2]) -> Vec<RobotDetection> {
        let mut best: BTreeMap<(Team, u8), RobotDetection> = BTreeMap::new();
        for r in robots {
            if !(r.x_mm.is_finite() && r.y_mm.is_finite() && r.heading_rad.is_finite() && r.confidence.is_finite()) {
                self.counters.non_finite += 1;
                continue;
            }
            if r.robot_id > MAX_ROBOT_ID || !self.plausible(r.x_mm, r.y_mm) {
                self.counters.absurd += 1;
                continue;
            }
            let mut r = r.clone();
            r.x_mm -= offset[0];
            r.y_mm -= offset[1];
            r.heading_rad = wrap_angle(r.heading_rad);
            match best.get(&(r.team, r.robot_id)) {
                Some(b) if b.confidence >= r.confidence => self.counters.repeated_in_frame += 1,
                Some(_) => {
                    self.counters.repeated_in_frame += 1;
                    best.insert((r.team, r.robot_id), r);
                }
                None => {
                    best.insert((r.team, r.robot_id), r);
                }
            }
        }
        best.into_values().collect()
    }

    /// Squared Mahalanobis distance of a position from a robot track at `t`.
    fn robot_distance2(&self, track: &RobotTrack, t: TimeNs, x: f64, y: f64) -> f64 {
        let (a, s) = (self.config.robot_accel_sigma_mm_per_s2, self.config.robot_position_sigma_mm);
        let (nx, sx) = track.x.innovation(t, a, x, s);
        let (ny, sy) = track.y.innovation(t, a, y, s);
        nx * nx / sx + ny * ny / sy
    }

    fn robot_detection(
        &mut self,
        camera_id: u8,
        t: TimeNs,
        r: &RobotDetection,
        in_frame: &BTreeSet<(Team, u8)>,
        offset: [f64; 2],
        commanded: &CommandedMotion<'_>,
    ) {
        let key = (r.team, r.robot_id);
        let gate2 = self.config.gate_sigmas * self.config.gate_sigmas;
        // A detection on top of another robot of the same team that this frame did not report is a misread id.
        // Only a recently updated track can claim it: a stale one's gate has grown over half the field and
        // would swallow every detection of its neighbours (and a misread lies on the robot, within a radius).
        let confused = |me: &Tracker| {
            me.robots.iter().any(|(k, tr)| {
                k.0 == r.team
                    && *k != key
                    && !in_frame.contains(k)
                    && t.0 - tr.time_ns().0 <= CONFUSION_FRESH_NS
                    && me.robot_distance2(tr, t, r.x_mm, r.y_mm) <= gate2
                    && {
                        let a = me.config.robot_accel_sigma_mm_per_s2;
                        let (px, py) = (tr.x.predicted(t, a).0, tr.y.predicted(t, a).0);
                        Vec2::new(r.x_mm - px, r.y_mm - py).norm() <= CONFUSION_RADIUS_MM
                    }
            })
        };
        let Some(track) = self.robots.get(&key) else {
            if confused(self) {
                self.counters.id_confusions += 1;
                return;
            }
            self.birth(key, t, r);
            return;
        };
        let track_t = track.time_ns();
        if t.0 < track_t.0 - self.config.max_reorder_ns.0 {
            self.counters.late_detections += 1;
            return;
        }
        // A detection a little older than the track (another camera's frame arrived later) is carried
        // forward along the track's velocity and used at the track's time.
        let (at, x, y, heading) = if t < track_t {
            self.counters.reordered_detections += 1;
            let dt = seconds_between(t, track_t);
            (
                track_t,
                r.x_mm + track.x.velocity() * dt,
                r.y_mm + track.y.velocity() * dt,
                r.heading_rad + track.heading.velocity() * dt,
            )
        } else {
            (t, r.x_mm, r.y_mm, r.heading_rad)
        };
        let d2 = self.robot_distance2(track, at, x, y);
        let mut bumped = false;
        if d2 > gate2 {
            if confused(self) {
                self.counters.id_confusions += 1;
                return;
            }
            // Beyond the gate but where a collision could have knocked it: followed with a loosened velocity.
            let a = self.config.robot_accel_sigma_mm_per_s2;
            let (px, py) = (track.x.predicted(at, a).0, track.y.predicted(at, a).0);
            let dt = seconds_between(track_t, at).max(1.0 / 120.0);
            let reach = self.config.robot_max_speed_mm_per_s * dt + ROBOT_BUMP_MARGIN_MM;
            if Vec2::new(x - px, y - py).norm() > reach {
                self.counters.outliers += 1;
                self.relocate(key, at, x, y, heading);
                return;
            }
            bumped = true;
        }
        let shift = commanded(track, at);
        let c = self.config.clone();
        let Some(track) = self.robots.get_mut(&key) else { return };
        // Offsets: this camera's view of a slow robot against another camera's view of it a moment ago,
        // both as the cameras saw them. Raw against raw, not against the fused track (which this
        // camera's own corrected detections feed), so nothing is learned where no offset is.
        let slow = Vec2::new(track.x.velocity(), track.y.velocity()).norm() < OFFSET_MAX_SPEED_MM_PER_S;
        let mut pairs = Vec::new();
        if c.learn_camera_offsets && slow {
            let raw = [x + offset[0], y + offset[1]];
            let (vx, vy) = (track.x.velocity(), track.y.velocity());
            for (&other, &(seen, p)) in &track.raw_seen {
                if other != camera_id && (at.0 - seen.0).abs() <= OFFSET_PAIR_WINDOW_NS {
                    let dt = seconds_between(seen, at);
                    pairs.push((other, [raw[0] - (p[0] + vx * dt), raw[1] - (p[1] + vy * dt)]));
                }
            }
            track.raw_seen.insert(camera_id, (at, raw));
        } else {
            track.raw_seen.clear();
        }
        let snapshots = [track.x.snapshot(), track.y.snapshot(), track.heading.snapshot()];
        let (accel, alpha) = (c.robot_accel_sigma_mm_per_s2, c.robot_alpha_sigma_rad_per_s2);
        if let Some(s) = shift {
            let (ca, cw) = (c.robot_commanded_accel_sigma_mm_per_s2, c.robot_commanded_alpha_sigma_rad_per_s2);
            track.x.predict_commanded(at, accel, ca, s.position_mm[0], s.velocity_mm_per_s[0]);
            track.y.predict_commanded(at, accel, ca, s.position_mm[1], s.velocity_mm_per_s[1]);
            track.heading.predict_commanded(at, alpha, cw, s.heading_rad, s.omega_rad_per_s);
        } else {
            track.x.predict_to(at, accel, 0.0, 0.0);
            track.y.predict_to(at, accel, 0.0, 0.0);
            track.heading.predict_to(at, alpha, 0.0, 0.0);
        }
        if bumped {
            track.x.loosen_velocity(c.robot_max_speed_mm_per_s / 2.0);
            track.y.loosen_velocity(c.robot_max_speed_mm_per_s / 2.0);
        }
        let ok = track.x.update(x, c.robot_position_sigma_mm).is_ok()
            && track.y.update(y, c.robot_position_sigma_mm).is_ok()
            && track.heading.update(heading, c.robot_heading_sigma_rad).is_ok();
        if !ok {
            track.x.restore(snapshots[0]);
            track.y.restore(snapshots[1]);
            track.heading.restore(snapshots[2]);
            self.counters.non_finite += 1;
            return;
        }
        track.camera_seen_ns.insert(camera_id, at);
        track.relocation = None;
        if bumped {
            self.counters.robot_bumps += 1;
        }
        for (other, difference) in pairs {
            self.learn_offset(camera_id, other, difference);
        }
    }

    /// One sample of camera `a`'s detections minus camera `b`'s of the same robot: the two offsets move
    /// apart or together by what their difference misses, half each, so their sum (and the mean of all
    /// offsets, which no camera pair can see) stays zero. The first samples of a pair are averaged.
    fn learn_offset(&mut self, a: u8, b: u8, difference_mm: [f64; 2]) {
        let (Some(oa), Some(ob)) =
            (self.cameras.get(&a).map(|c| c.offset_mm), self.cameras.get(&b).map(|c| c.offset_mm))
        else {
            return;
        };
        let samples = self.offset_pair_samples.entry((a.min(b), a.max(b))).or_default();
        *samples += 1;
        let rate = (1.0 / *samples as f64).max(self.config.offset_rate);
        let step = |k: usize| rate * (difference_mm[k] - (oa[k] - ob[k])) / 2.0;
        let step = [step(0), step(1)];
        for (id, sign) in [(a, 1.0), (b, -1.0)] {
            if let Some(cam) = self.cameras.get_mut(&id) {
                for (o, s) in cam.offset_mm.iter_mut().zip(step) {
                    *o = (*o + sign * s).clamp(-MAX_OFFSET_MM, MAX_OFFSET_MM);
                }
            }
        }
    }

    fn new_robot_track(&self, key: (Team, u8), t: TimeNs, p: &Pending) -> RobotTrack {
        let c = &self.config;
        let (vx, vy) = p.velocity();
        let mut track = RobotTrack {
            team: key.0,
            robot_id: key.1,
            x: self.robot_axis(t, p.last.1, vx),
            y: self.robot_axis(t, p.last.2, vy),
            heading: AxisFilter::new(t, p.heading_rad, 0.0, c.robot_heading_sigma_rad, 3.0, true),
            camera_seen_ns: BTreeMap::new(),
            raw_seen: BTreeMap::new(),
            relocation: None,
        };
        if self.recording {
            track.x.record();
            track.y.record();
            track.heading.record();
        }
        track
    }

    /// A robot's x or y filter: two models unless the quiet one is switched off.
    fn robot_axis(&self, t: TimeNs, position: f64, velocity: f64) -> AxisFilter {
        let c = &self.config;
        let f = AxisFilter::new(t, position, velocity, c.robot_position_sigma_mm, 500.0, false);
        if c.robot_quiet_accel_sigma_mm_per_s2 >= 0.0 {
            f.with_modes(ModeSetup {
                quiet_accel_sigma: c.robot_quiet_accel_sigma_mm_per_s2,
                ramp_jerk_sigma: c.robot_ramp_jerk_sigma_mm_per_s3,
                unknown_accel_sigma: c.robot_unknown_accel_sigma_mm_per_s2,
                sojourn_s: [c.robot_mode_sojourn_s[0], c.robot_ramp_sojourn_s, c.robot_mode_sojourn_s[1]],
            })
        } else {
            f
        }
    }

    fn birth(&mut self, key: (Team, u8), t: TimeNs, r: &RobotDetection) {
        let (speed, window, hits) =
            (self.config.robot_max_speed_mm_per_s, self.config.track_timeout_ns, self.config.birth_hits);
        let p = match self.births.get_mut(&key) {
            Some(p) => {
                p.push(t, r.x_mm, r.y_mm, r.heading_rad, speed, window);
                *p
            }
            None => *self.births.entry(key).or_insert(Pending::new(t, r.x_mm, r.y_mm, r.heading_rad)),
        };
        if p.hits >= hits {
            self.births.remove(&key);
            let track = self.new_robot_track(key, t, &p);
            self.robots.insert(key, track);
            self.counters.births += 1;
        }
    }

    fn relocate(&mut self, key: (Team, u8), t: TimeNs, x: f64, y: f64, heading: f64) {
        let (speed, window, hits) =
            (self.config.robot_max_speed_mm_per_s, self.config.track_timeout_ns, self.config.relocate_hits);
        let Some(track) = self.robots.get_mut(&key) else { return };
        let pending = match track.relocation.as_mut() {
            Some(p) => {
                p.push(t, x, y, heading, speed, window);
                *p
            }
            None => *track.relocation.insert(Pending::new(t, x, y, heading)),
        };
        if pending.hits >= hits {
            let fresh = self.new_robot_track(key, t, &pending);
            if let Some(old) = self.robots.insert(key, fresh) {
                self.finish_robot(old);
            }
            self.counters.relocations += 1;
        }
    }

    /// Carries the ball's filters to `t` under the friction model.
    fn predict_ball_to(&self, ball: &mut BallTrack, t: TimeNs) {
        let c = &self.config;
        let [dx, dy, dvx, dvy] = friction_shift(ball, t, c);
        ball.x.predict_to(t, c.ball_accel_sigma_mm_per_s2, dx, dvx);
        ball.y.predict_to(t, c.ball_accel_sigma_mm_per_s2, dy, dvy);
    }

    fn ball_detection(&mut self, camera_id: u8, t: TimeNs, balls: &[BallDetection], offset: [f64; 2]) {
        let mut valid = Vec::new();
        for b in balls {
            if !(b.x_mm.is_finite() && b.y_mm.is_finite() && b.confidence.is_finite()) {
                self.counters.non_finite += 1;
            } else if !self.plausible(b.x_mm, b.y_mm) {
                self.counters.absurd += 1;
            } else {
                valid.push((b.x_mm - offset[0], b.y_mm - offset[1]));
            }
        }
        if valid.is_empty() {
            return;
        }
        let c = self.config.clone();
        let Some(mut ball) = self.ball.take() else {
            // Birth from the first (most confident) candidate.
            let (x, y) = valid[0];
            let p = match self.ball_birth.as_mut() {
                Some(p) => {
                    p.push(t, x, y, 0.0, c.ball_max_speed_mm_per_s, TimeNs::from_millis(200));
                    *p
                }
                None => *self.ball_birth.insert(Pending::new(t, x, y, 0.0)),
            };
            if p.hits >= c.birth_hits.min(2) {
                self.ball_birth = None;
                self.ball = Some(self.new_ball(t, &p));
                self.counters.births += 1;
            }
            return;
        };
        let ball_t = ball.time_ns();
        if t.0 < ball_t.0 - c.max_reorder_ns.0 {
            self.counters.late_detections += 1;
            self.ball = Some(ball);
            return;
        }
        let at = t.max(ball_t);
        let snapshots = [ball.x.snapshot(), ball.y.snapshot()];
        let (vx0, vy0) = (ball.x.velocity(), ball.y.velocity());
        self.predict_ball_to(&mut ball, at);
        let shift = seconds_between(t, at);
        if shift > 0.0 {
            self.counters.reordered_detections += 1;
        }
        let s = c.ball_position_sigma_mm;
        let (px, py) = (ball.x.position(), ball.y.position());
        let var = (ball.x.position_sigma().powi(2) + s * s, ball.y.position_sigma().powi(2) + s * s);
        // The candidate nearest the prediction.
        let nearest = valid
            .iter()
            .map(|&(x, y)| {
                let (x, y) = (x + vx0 * shift, y + vy0 * shift);
                (x, y, (x - px).powi(2) / var.0 + (y - py).powi(2) / var.1)
            })
            .min_by(|a, b| a.2.total_cmp(&b.2));
        let Some((x, y, d2)) = nearest else {
            self.ball = Some(ball);
            return;
        };
        let gate2 = c.gate_sigmas * c.gate_sigmas;
        if d2 > gate2 {
            // Beyond the gate but within reach of the ball's top speed: a kick or a bounce.
            let dt = seconds_between(ball_t, at).max(1.0 / 120.0);
            let reach = c.ball_max_speed_mm_per_s * dt + 60.0;
            if Vec2::new(x - px, y - py).norm() > reach {
                ball.x.restore(snapshots[0]);
                ball.y.restore(snapshots[1]);
                self.ball = Some(ball);
                self.counters.outliers += 1;
                self.relocate_ball(t, x, y);
                return;
            }
            self.counters.ball_maneuvers += 1;
            ball.x.loosen_velocity(c.ball_max_speed_mm_per_s / 2.0);
            ball.y.loosen_velocity(c.ball_max_speed_mm_per_s / 2.0);
            ball.kick_ns = Some(at);
        }
        if ball.x.update(x, s).is_err() || ball.y.update(y, s).is_err() {
            ball.x.restore(snapshots[0]);
            ball.y.restore(snapshots[1]);
            self.ball = Some(ball);
            self.counters.non_finite += 1;
            return;
        }
        let speed = Vec2::new(ball.x.velocity(), ball.y.velocity()).norm();
        // After a kick the ball slides until it has lost 2/7 of its kick speed (a solid sphere). The
        // filter's speed trails a kick by a few frames, so the kick speed is taken again at every
        // detection of the slide, as the speed now and what sliding has taken off since the kick:
        // taken once, early, it came out low, and the ball was counted sliding long after it rolled.
        if let Some(kick) = ball.kick_ns {
            let since_s = seconds_between(kick, at);
            let kick_speed = speed + c.ball_slide_decel_mm_per_s2 * since_s;
            let roll_below = kick_speed * 5.0 / 7.0;
            // No ball slides longer than its top speed's slide lasts.
            let longest_slide_s = c.ball_max_speed_mm_per_s * 2.0 / 7.0 / c.ball_slide_decel_mm_per_s2.max(1.0);
            ball.sliding_above_mm_per_s =
                (since_s <= longest_slide_s).then(|| ball.sliding_above_mm_per_s.unwrap_or(0.0).max(roll_below));
        }
        if ball.sliding_above_mm_per_s.is_some_and(|r| speed <= r) {
            ball.sliding_above_mm_per_s = None;
        }
        if ball.sliding_above_mm_per_s.is_none() {
            ball.kick_ns = None;
        }
        ball.camera_seen_ns.insert(camera_id, at);
        ball.relocation = None;
        self.ball = Some(ball);
    }

    fn new_ball(&self, t: TimeNs, p: &Pending) -> BallTrack {
        let c = &self.config;
        let (vx, vy) = p.velocity();
        let mut ball = BallTrack {
            x: AxisFilter::new(t, p.last.1, vx, c.ball_position_sigma_mm, 1000.0, false),
            y: AxisFilter::new(t, p.last.2, vy, c.ball_position_sigma_mm, 1000.0, false),
            camera_seen_ns: BTreeMap::new(),
            sliding_above_mm_per_s: None,
            kick_ns: None,
            relocation: None,
        };
        if self.recording {
            ball.x.record();
            ball.y.record();
        }
        ball
    }

    fn relocate_ball(&mut self, t: TimeNs, x: f64, y: f64) {
        let (speed, hits) = (self.config.ball_max_speed_mm_per_s, self.config.relocate_hits);
        let Some(ball) = self.ball.as_mut() else { return };
        let pending = match ball.relocation.as_mut() {
            Some(p) => {
                p.push(t, x, y, 0.0, speed, TimeNs::from_millis(200));
                *p
            }
            None => *ball.relocation.insert(Pending::new(t, x, y, 0.0)),
        };
        if pending.hits >= hits {
            let fresh = self.new_ball(t, &pending);
            if let Some(old) = self.ball.replace(fresh) {
                self.finish_ball(old);
            }
            self.counters.relocations += 1;
        }
    }
}

/// What the friction model adds to a constant-velocity step of the ball to `t`: [dx, dy, dvx, dvy].
pub(crate) fn friction_shift(ball: &BallTrack, t: TimeNs, config: &TrackingConfig) -> [f64; 4] {
    let dt = seconds_between(ball.time_ns(), t).max(0.0);
    let (vx, vy) = (ball.x.velocity(), ball.y.velocity());
    let speed = Vec2::new(vx, vy).norm();
    if speed < 1e-6 || dt <= 0.0 {
        return [0.0; 4];
    }
    let decel = ball.decel_mm_per_s2(speed, config).max(1e-6);
    let t_stop = (speed / decel).min(dt);
    // Friction slows it along its motion until it stops.
    let travel = speed * t_stop - 0.5 * decel * t_stop * t_stop;
    let (ux, uy) = (vx / speed, vy / speed);
    let end_speed = speed - decel * t_stop;
    [travel * ux - vx * dt, travel * uy - vy * dt, end_speed * ux - vx, end_speed * uy - vy]
}
