//! `wingers eval tracking`: the world model over simulated matches with
//! detection-level vision, against the simulator's truth. Side by side: the
//! raw detections, the filter without prediction (each track at the capture
//! time of its last detection), and the filter predicted to the tick time.
//! Blue is "our" team: the world model is told the commands its robots obey.

use super::{COMMAND_INTERVAL, Preset, SimConfig, Simulation, wrap_angle};
use crate::RecorderError;
use pipeline::world::{BallBuild, RobotLimits, WorldConfig, WorldModel};
use pipeline::{Message, RobotCommand, RobotCommands, SeededRng, SimTruth, Team, TimeNs};
use serde::Serialize;
use std::collections::BTreeMap;

/// What to run.
#[derive(Debug, Clone)]
pub struct TrackingEvalOptions {
    /// Simulated seconds per seed.
    pub seconds: f64,
    /// Seeds (matches).
    pub seeds: u64,
    /// Each camera's detections are shifted by this much in a seeded direction (a calibration residual).
    pub camera_offset_mm: f64,
    /// A TOML file of pipeline settings laid over the defaults (`[world.tracking]` and the rest of
    /// `[world]` are what this evaluation uses), so filter settings can be tried without a rebuild.
    pub config: Option<std::path::PathBuf>,
}

/// Errors of one estimate kind against the truth.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ErrorRow {
    /// Robot position RMSE, millimetres.
    pub robot_position_rmse_mm: f64,
    /// Robot velocity RMSE, millimetres per second (none for raw detections).
    pub robot_velocity_rmse_mm_per_s: Option<f64>,
    /// Robot heading RMSE, degrees.
    pub robot_heading_rmse_deg: f64,
    /// Ball position RMSE, millimetres.
    pub ball_position_rmse_mm: f64,
}

/// What a robot was doing at a detection, from the truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Motion {
    /// Slower than 20 mm/s and not speeding up.
    Standing,
    /// Moving, its velocity changing by less than 500 mm/s².
    Cruising,
    /// Its velocity changing by 500 mm/s² or more.
    Accelerating,
}

impl Motion {
    const ALL: [Motion; 3] = [Motion::Standing, Motion::Cruising, Motion::Accelerating];
    const STANDING_MM_PER_S: f64 = 20.0;
    const ACCELERATING_MM_PER_S2: f64 = 500.0;

    fn of(speed_mm_per_s: f64, accel_mm_per_s2: f64) -> Motion {
        if accel_mm_per_s2 >= Motion::ACCELERATING_MM_PER_S2 {
            Motion::Accelerating
        } else if speed_mm_per_s < Motion::STANDING_MM_PER_S {
            Motion::Standing
        } else {
            Motion::Cruising
        }
    }
}

/// The filtered over raw position ratio of one team's robots doing one thing.
#[derive(Debug, Clone, Serialize)]
pub struct MotionRatio {
    /// Our robots (true) or the opponents.
    pub ours: bool,
    /// What they were doing.
    pub motion: Motion,
    /// Share of that team's detections.
    pub share: f64,
    /// Filtered position RMSE over raw.
    pub ratio: f64,
    /// Share of all the filter's squared position error at capture.
    pub error_share: f64,
}

/// The figures.
#[derive(Debug, Clone, Serialize)]
pub struct TrackingFigures {
    /// Preset name.
    pub preset: String,
    /// Seeds run.
    pub seeds: u64,
    /// Simulated seconds per seed.
    pub seconds: f64,
    /// Camera offset applied, millimetres.
    pub camera_offset_mm: f64,
    /// The settings file laid over the defaults, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub config: Option<String>,
    /// Ticks evaluated.
    pub ticks: u64,
    /// Raw detections at their capture time.
    pub raw_at_capture: ErrorRow,
    /// The filter at the capture time of each detection.
    pub filter_at_capture: ErrorRow,
    /// Filtered over raw robot position RMSE at capture (target ≤ 0.5).
    pub position_ratio: f64,
    /// The same ratio for our robots alone, whose filters take their commands.
    pub own_position_ratio: f64,
    /// The same ratio for the opponents alone.
    pub opponent_position_ratio: f64,
    /// The ratio by what the robot was doing (from the truth), ours and theirs.
    pub position_ratio_by_motion: Vec<MotionRatio>,
    /// The same ratio for the Rauch–Tung–Striebel smoother over each whole match, told no commands
    /// (ours, theirs): what the filter's models make of every detection, the later ones too. A filter
    /// sees only the earlier ones, so this is about as low as its ratio can go with these models.
    pub smoothed_position_ratio: [f64; 2],
    /// At the tick time: the newest raw detection of each object.
    pub raw_at_now: ErrorRow,
    /// At the tick time: the filter without prediction.
    pub filter_at_now: ErrorRow,
    /// At the tick time: the filter predicted to now.
    pub predicted_at_now: ErrorRow,
    /// Mean age of the newest detection at a tick (the live latency), milliseconds.
    pub mean_latency_ms: f64,
    /// Prediction to now of our robots (under command), RMSE, millimetres (target ≤ 5).
    pub own_prediction_rmse_mm: f64,
    /// Their median, millimetres.
    pub own_prediction_median_mm: f64,
    /// The same prediction without the commands (observed velocity only), RMSE, millimetres.
    pub own_prediction_without_commands_rmse_mm: f64,
    /// Prediction to now of the opponents, RMSE, millimetres.
    pub opponent_prediction_rmse_mm: f64,
    /// Prediction to now of a rolling ball (free and unbounced from 150 ms before its last detection
    /// to now), RMSE, millimetres (target ≤ 5).
    pub rolling_ball_prediction_rmse_mm: f64,
    /// Rolling-ball ticks measured.
    pub rolling_ball_ticks: u64,
    /// Largest shift of a robot's filtered error (mean over the 6 updates after against the 6 before) when
    /// the cameras seeing it change, millimetres (target ≤ 5).
    pub seam_jump_max_mm: f64,
    /// Mean of those steps, millimetres.
    pub seam_jump_mean_mm: f64,
    /// Camera changes measured.
    pub seam_events: u64,
    /// Times a track followed another robot than its id: its filtered estimate, at the capture time of its
    /// last update, more than 150 mm from its own robot then (target 0).
    pub id_swaps: u64,
    /// Times a track's prediction to now came more than 150 mm from its robot, mostly a robot reappearing
    /// after seconds hidden behind a goal line (kept out of the prediction RMSEs).
    pub lost_predictions: u64,
    /// Everything the tracker refused or repaired, summed over seeds.
    pub counters: pipeline::tracking::TrackingCounters,
}

#[derive(Debug, Clone, Copy, Default)]
struct Rms {
    sum_sq: f64,
    n: u64,
}

impl Rms {
    fn add(&mut self, e: f64) {
        if e.is_finite() {
            self.sum_sq += e * e;
            self.n += 1;
        }
    }
    fn value(&self) -> f64 {
        if self.n == 0 { f64::NAN } else { (self.sum_sq / self.n as f64).sqrt() }
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct Row {
    pos: Rms,
    vel: Rms,
    heading: Rms,
    ball: Rms,
}

impl Row {
    fn figures(&self, with_velocity: bool) -> ErrorRow {
        ErrorRow {
            robot_position_rmse_mm: self.pos.value(),
            robot_velocity_rmse_mm_per_s: with_velocity.then(|| self.vel.value()),
            robot_heading_rmse_deg: self.heading.value().to_degrees(),
            ball_position_rmse_mm: self.ball.value(),
        }
    }
}

fn dist(ax: f64, ay: f64, bx: f64, by: f64) -> f64 {
    (ax - bx).hypot(ay - by)
}

/// A world model configured from the preset, our team blue.
pub fn world_config(preset: &Preset) -> WorldConfig {
    let mut c = WorldConfig::new(Team::Blue, preset.field.clone());
    let r = &preset.robot;
    c.robot = RobotLimits {
        radius_mm: r.radius_mm,
        front_mm: r.front_mm,
        max_speed_mm_per_s: r.max_speed_mm_per_s,
        max_accel_mm_per_s2: r.max_accel_mm_per_s2,
        max_omega_rad_per_s: r.max_omega_rad_per_s,
        max_alpha_rad_per_s2: r.max_alpha_rad_per_s2,
    };
    let b = &preset.ball;
    c.ball = BallBuild {
        radius_mm: b.radius_mm,
        wall_restitution: b.wall_restitution,
        robot_restitution: b.robot_restitution,
    };
    c.tracking.ball_slide_decel_mm_per_s2 = b.slide_decel_mm_per_s2;
    c.tracking.ball_roll_decel_mm_per_s2 = b.roll_decel_mm_per_s2;
    c
}

/// Runs `options.seeds` matches of `options.seconds` on `preset`; `progress` gets the share done.
pub fn tracking(
    preset: &Preset,
    options: &TrackingEvalOptions,
    progress: &mut dyn FnMut(f64),
) -> Result<TrackingFigures, RecorderError> {
    if options.seeds == 0 || !(options.seconds.is_finite() && options.seconds > 0.0) {
        return Err(RecorderError::Config {
            path: "eval tracking".into(),
            reason: "--seeds and --seconds must be positive".into(),
        });
    }
    let mut wc = world_config(preset);
    if let Some(path) = &options.config {
        let mut base = crate::play::pipeline_config(preset, Team::Blue, 0);
        base.world = wc;
        wc = crate::play::overlay_config(&base, path)?.world;
    }
    let mut acc = Acc::default();
    let mut counters = pipeline::tracking::TrackingCounters::default();
    for seed in 0..options.seeds {
        let c = run_seed(preset, &wc, options, seed, &mut acc, &mut |share| {
            progress((seed as f64 + share) / options.seeds as f64)
        });
        add_counters(&mut counters, &c);
    }
    let seam_mean = if acc.seam_events == 0 { 0.0 } else { acc.seam_sum / acc.seam_events as f64 };
    let mut own = acc.own_errors.clone();
    own.sort_by(f64::total_cmp);
    Ok(TrackingFigures {
        preset: preset.name.clone(),
        seeds: options.seeds,
        seconds: options.seconds,
        camera_offset_mm: options.camera_offset_mm,
        config: options.config.as_ref().map(|p| p.display().to_string()),
        ticks: acc.ticks,
        raw_at_capture: acc.raw_capture.figures(false),
        filter_at_capture: acc.filter_capture.figures(true),
        position_ratio: acc.filter_capture.pos.value() / acc.raw_capture.pos.value(),
        own_position_ratio: acc.team_capture[0][1].value() / acc.team_capture[0][0].value(),
        opponent_position_ratio: acc.team_capture[1][1].value() / acc.team_capture[1][0].value(),
        position_ratio_by_motion: by_motion(&acc),
        smoothed_position_ratio: acc.smoothed_capture.map(|[raw, smoothed]| smoothed.value() / raw.value()),
        raw_at_now: acc.raw_now.figures(false),
        filter_at_now: acc.filter_now.figures(true),
        predicted_at_now: acc.predicted_now.figures(true),
        mean_latency_ms: if acc.latency_n == 0 { 0.0 } else { acc.latency_sum_ms / acc.latency_n as f64 },
        own_prediction_rmse_mm: acc.own.value(),
        own_prediction_median_mm: own.get(own.len() / 2).copied().unwrap_or(f64::NAN),
        own_prediction_without_commands_rmse_mm: acc.own_cv.value(),
        opponent_prediction_rmse_mm: acc.opponent.value(),
        rolling_ball_prediction_rmse_mm: acc.rolling.value(),
        rolling_ball_ticks: acc.rolling.n,
        seam_jump_max_mm: acc.seam_max,
        seam_jump_mean_mm: seam_mean,
        seam_events: acc.seam_events,
        id_swaps: acc.id_swaps,
        lost_predictions: acc.lost_predictions,
        counters,
    })
}

fn by_motion(acc: &Acc) -> Vec<MotionRatio> {
    let total_sq = acc.filter_capture.pos.sum_sq;
    let mut rows = Vec::new();
    for (side, classes) in acc.motion_capture.iter().enumerate() {
        let team_n: u64 = classes.iter().map(|c| c[0].n).sum();
        for (motion, [raw, filtered]) in Motion::ALL.into_iter().zip(classes) {
            rows.push(MotionRatio {
                ours: side == 0,
                motion,
                share: raw.n as f64 / team_n.max(1) as f64,
                ratio: filtered.value() / raw.value(),
                error_share: filtered.sum_sq / total_sq,
            });
        }
    }
    rows
}

fn add_counters(sum: &mut pipeline::tracking::TrackingCounters, c: &pipeline::tracking::TrackingCounters) {
    // Through JSON, so a counter added later is summed without being listed here.
    let (Ok(serde_json::Value::Object(a)), Ok(serde_json::Value::Object(b))) =
        (serde_json::to_value(&*sum), serde_json::to_value(c))
    else {
        return;
    };
    let added: serde_json::Map<String, serde_json::Value> = a
        .iter()
        .map(|(k, v)| {
            let total = v.as_u64().unwrap_or(0) + b.get(k).and_then(|x| x.as_u64()).unwrap_or(0);
            (k.clone(), serde_json::Value::from(total))
        })
        .collect();
    if let Ok(s) = serde_json::from_value(serde_json::Value::Object(added)) {
        *sum = s;
    }
}

#[derive(Default)]
struct Acc {
    ticks: u64,
    raw_capture: Row,
    filter_capture: Row,
    /// Per team (ours, theirs): raw and filtered position at capture.
    team_capture: [[Rms; 2]; 2],
    /// Per team and motion: raw and filtered position at capture.
    motion_capture: [[[Rms; 2]; 3]; 2],
    /// Per team (ours, theirs): raw and smoothed position at capture.
    smoothed_capture: [[Rms; 2]; 2],
    raw_now: Row,
    filter_now: Row,
    predicted_now: Row,
    latency_sum_ms: f64,
    latency_n: u64,
    own: Rms,
    own_cv: Rms,
    own_errors: Vec<f64>,
    opponent: Rms,
    rolling: Rms,
    seam_max: f64,
    seam_sum: f64,
    seam_events: u64,
    id_swaps: u64,
    lost_predictions: u64,
}

/// Updates averaged on each side of a camera change: a jump is a shift of the mean error, not one noisy step.
const SEAM_WINDOW: usize = 6;

/// A camera change waiting for its after-window: the mean error before it, and the errors since.
type PendingSeam = ((f64, f64), Vec<(f64, f64)>);

/// Per robot: the cameras that saw it at its last update, its recent filtered errors, and a change
/// waiting for its after-window (the mean error before it, and the errors since).
#[derive(Default)]
struct SeamState {
    cameras: Vec<u8>,
    recent: std::collections::VecDeque<(f64, f64)>,
    pending: Option<PendingSeam>,
}

fn mean(errors: impl Iterator<Item = (f64, f64)>) -> (f64, f64) {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for (x, y) in errors {
        sx += x;
        sy += y;
        n += 1.0;
    }
    if n > 0.0 { (sx / n, sy / n) } else { (0.0, 0.0) }
}

/// Farther than this from its robot's truth, a track follows something else, millimetres.
const SWAP_MM: f64 = 150.0;

/// Per robot at the last tick: whether its track followed another robot, and whether its prediction was lost.
#[derive(Debug, Clone, Copy, Default)]
struct Flags {
    swapped: bool,
    lost: bool,
}

fn run_seed(
    preset: &Preset,
    wc: &WorldConfig,
    options: &TrackingEvalOptions,
    seed: u64,
    acc: &mut Acc,
    progress: &mut dyn FnMut(f64),
) -> pipeline::tracking::TrackingCounters {
    let mut config = SimConfig::new(preset.clone(), seed);
    config.truth_per_frame = true;
    let mut sim = Simulation::new(config);
    let mut world = WorldModel::new(wc.clone());
    // The same world told nothing of the commands, for the comparison.
    let mut blind = WorldModel::new(wc.clone());
    let mut rng = SeededRng::new(seed, 0x0FF5);
    let offsets: BTreeMap<u8, (f64, f64)> = preset
        .cameras
        .iter()
        .map(|c| {
            let a = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
            (c.camera_id, (options.camera_offset_mm * a.cos(), options.camera_offset_mm * a.sin()))
        })
        .collect();
    let mut truths: BTreeMap<TimeNs, SimTruth> = BTreeMap::new();
    let mut last_raw: BTreeMap<(Team, u8), (f64, f64, f64)> = BTreeMap::new();
    let mut last_raw_ball: Option<(f64, f64)> = None;
    let mut seam: BTreeMap<(Team, u8), SeamState> = BTreeMap::new();
    let mut swapped: BTreeMap<(Team, u8), Flags> = BTreeMap::new();
    let end = TimeNs((options.seconds * 1e9) as i64);
    let mut out = Vec::new();
    let mut next_tick = TimeNs::ZERO;
    let mut next_report = TimeNs::ZERO;
    // For the smoother over the whole match: every frame as fed, and each robot detection with its truth.
    let mut frames = Vec::new();
    let mut detected: Vec<Detected> = Vec::new();
    while sim.now() < end && !sim.finished() {
        out.clear();
        // A step that starts at or after a command time runs the command tick first, with the truth at its start.
        let before = sim.now();
        let mut command_step = before >= next_tick;
        if command_step {
            next_tick = next_tick + COMMAND_INTERVAL;
        }
        sim.step(&mut out);
        for e in out.drain(..) {
            match e.message {
                Message::SimTruth(t) => {
                    let at = t.sim_ns;
                    let tick = command_step && at == before;
                    truths.insert(at, t);
                    if tick {
                        command_step = false;
                        let commands: Vec<RobotCommand> = sim
                            .robot_commands()
                            .into_iter()
                            .filter(|(team, _, _)| *team == Team::Blue)
                            .map(|(_, robot_id, c)| RobotCommand {
                                robot_id,
                                forward_mm_per_s: c.forward_mm_per_s,
                                left_mm_per_s: c.left_mm_per_s,
                                omega_rad_per_s: c.omega_rad_per_s,
                                kick_mm_per_s: c.kick_mm_per_s,
                                dribble: c.dribble,
                                path: Vec::new(),
                            })
                            .collect();
                        world.on_commands(&RobotCommands { now_ns: at, commands });
                        if let Some(truth) = truths.get(&at) {
                            evaluate_tick(acc, &world, &blind, truth, &truths, &last_raw, last_raw_ball, &mut swapped);
                        }
                    }
                    // Truth older than a second is no longer needed.
                    let keep = TimeNs(at.0 - 1_000_000_000);
                    truths = truths.split_off(&keep);
                }
                Message::Detections(mut d) => {
                    let (ox, oy) = offsets.get(&d.camera_id).copied().unwrap_or((0.0, 0.0));
                    for r in &mut d.robots {
                        r.x_mm += ox;
                        r.y_mm += oy;
                    }
                    for b in &mut d.balls {
                        b.x_mm += ox;
                        b.y_mm += oy;
                    }
                    world.on_detections(&d);
                    blind.on_detections(&d);
                    if let Some(truth) = truths.get(&d.capture_ns) {
                        let before = truths.range(..d.capture_ns).next_back().map(|(_, t)| t);
                        capture_errors(acc, &world, &d, truth, before, &mut seam);
                        for r in &d.robots {
                            last_raw.insert((r.team, r.robot_id), (r.x_mm, r.y_mm, r.heading_rad));
                            if let Some(t) = truth.robots.iter().find(|t| t.team == r.team && t.robot_id == r.robot_id)
                            {
                                detected.push(Detected {
                                    key: (r.team, r.robot_id, d.capture_ns),
                                    raw_mm: dist(r.x_mm, r.y_mm, t.x_mm, t.y_mm),
                                    truth_mm: (t.x_mm, t.y_mm),
                                });
                            }
                        }
                        if let Some(b) = d.balls.first() {
                            last_raw_ball = Some((b.x_mm, b.y_mm));
                        }
                    }
                    frames.push(d);
                }
                _ => {}
            }
        }
        if sim.now() >= next_report {
            progress(sim.now().as_secs_f64() / options.seconds);
            next_report = sim.now() + TimeNs::from_millis(500);
        }
    }
    smoothed_errors(acc, wc, &frames, &detected);
    world.counters().clone()
}

/// A robot detection at its capture time: raw error and the truth there, for the smoother's comparison.
struct Detected {
    key: (Team, u8, TimeNs),
    raw_mm: f64,
    truth_mm: (f64, f64),
}

/// Raw and smoothed errors at every robot detection the smoother has a sample for.
fn smoothed_errors(acc: &mut Acc, wc: &WorldConfig, frames: &[pipeline::Detections], detected: &[Detected]) {
    let log = pipeline::tracking::smooth_detections(&wc.tracking, &wc.field, frames);
    let smoothed: BTreeMap<(Team, u8, TimeNs), (f64, f64)> = log
        .tracks
        .iter()
        .filter_map(|track| track.robot.map(|robot| (robot, track)))
        .flat_map(|((team, id), track)| track.samples.iter().map(move |s| ((team, id, s.t_ns), (s.x_mm, s.y_mm))))
        .collect();
    for d in detected {
        if let Some(&(x, y)) = smoothed.get(&d.key) {
            let side = &mut acc.smoothed_capture[usize::from(d.key.0 != wc.our_team)];
            side[0].add(d.raw_mm);
            side[1].add(dist(x, y, d.truth_mm.0, d.truth_mm.1));
        }
    }
}

/// Raw and filtered errors at a frame's capture time, and the seam steps.
fn capture_errors(
    acc: &mut Acc,
    world: &WorldModel,
    d: &pipeline::Detections,
    truth: &SimTruth,
    before: Option<&SimTruth>,
    seam: &mut BTreeMap<(Team, u8), SeamState>,
) {
    let window = world.config().tracking.seen_window_ns;
    for r in &d.robots {
        let Some(t) = truth.robots.iter().find(|t| t.team == r.team && t.robot_id == r.robot_id) else { continue };
        let side = usize::from(r.team != world.config().our_team);
        acc.raw_capture.pos.add(dist(r.x_mm, r.y_mm, t.x_mm, t.y_mm));
        acc.raw_capture.heading.add(wrap_angle(r.heading_rad - t.heading_rad));
        let Some(track) = world
            .tracker()
            .robots()
            .find(|k| k.team == r.team && k.robot_id == r.robot_id && k.time_ns() == d.capture_ns)
        else {
            continue;
        };
        let (x, y) = (track.x.position(), track.y.position());
        acc.filter_capture.pos.add(dist(x, y, t.x_mm, t.y_mm));
        acc.team_capture[side][0].add(dist(r.x_mm, r.y_mm, t.x_mm, t.y_mm));
        acc.team_capture[side][1].add(dist(x, y, t.x_mm, t.y_mm));
        let earlier = before.and_then(|b| {
            b.robots.iter().find(|e| e.team == r.team && e.robot_id == r.robot_id).map(|e| (b.sim_ns, e))
        });
        if let Some((then, e)) = earlier {
            let dt = (truth.sim_ns.0 - then.0) as f64 * 1e-9;
            let accel = dist(t.vx_mm_per_s, t.vy_mm_per_s, e.vx_mm_per_s, e.vy_mm_per_s) / dt;
            let class = Motion::of(t.vx_mm_per_s.hypot(t.vy_mm_per_s), accel) as usize;
            acc.motion_capture[side][class][0].add(dist(r.x_mm, r.y_mm, t.x_mm, t.y_mm));
            acc.motion_capture[side][class][1].add(dist(x, y, t.x_mm, t.y_mm));
        }
        acc.filter_capture.vel.add(dist(track.x.velocity(), track.y.velocity(), t.vx_mm_per_s, t.vy_mm_per_s));
        acc.filter_capture.heading.add(wrap_angle(track.heading.position() - t.heading_rad));
        let err = (x - t.x_mm, y - t.y_mm);
        let cams = track.seen_by(window);
        let st = seam.entry((r.team, r.robot_id)).or_default();
        if let Some((before, after)) = &mut st.pending {
            after.push(err);
            if after.len() >= SEAM_WINDOW {
                let a = mean(after.iter().copied());
                let step = dist(a.0, a.1, before.0, before.1);
                acc.seam_max = acc.seam_max.max(step);
                acc.seam_sum += step;
                acc.seam_events += 1;
                st.pending = None;
            }
        } else if !st.cameras.is_empty() && st.cameras != cams && st.recent.len() >= SEAM_WINDOW {
            st.pending = Some((mean(st.recent.iter().copied()), vec![err]));
        }
        st.cameras = cams;
        st.recent.push_back(err);
        if st.recent.len() > SEAM_WINDOW {
            st.recent.pop_front();
        }
    }
    if let (Some(b), Some(track)) = (d.balls.first(), world.tracker().ball()) {
        acc.raw_capture.ball.add(dist(b.x_mm, b.y_mm, truth.ball.x_mm, truth.ball.y_mm));
        if track.time_ns() == d.capture_ns {
            acc.filter_capture.ball.add(dist(track.x.position(), track.y.position(), truth.ball.x_mm, truth.ball.y_mm));
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn evaluate_tick(
    acc: &mut Acc,
    world: &WorldModel,
    blind: &WorldModel,
    truth: &SimTruth,
    truths: &BTreeMap<TimeNs, SimTruth>,
    last_raw: &BTreeMap<(Team, u8), (f64, f64, f64)>,
    last_raw_ball: Option<(f64, f64)>,
    swapped: &mut BTreeMap<(Team, u8), Flags>,
) {
    let now = truth.sim_ns;
    let predicted = world.predict(now);
    let without = blind.predict(now);
    let estimate = world.estimate();
    acc.ticks += 1;
    for t in truth.robots.iter().filter(|t| !t.visible_to_cameras.is_empty()) {
        let key = (t.team, t.robot_id);
        let find = |s: &pipeline::WorldState| s.robots.iter().find(|r| (r.team, r.robot_id) == key).cloned();
        let (Some(p), Some(f)) = (find(&predicted), find(&estimate)) else { continue };
        let e = dist(p.x_mm, p.y_mm, t.x_mm, t.y_mm);
        // A swap is judged where the filter is (its last update), so that a robot hidden for a while and
        // predicted astray is not taken for one.
        let then =
            world.tracker().robots().find(|k| (k.team, k.robot_id) == key).and_then(|k| truths.get(&k.time_ns()));
        let own_then = then.and_then(|s| s.robots.iter().find(|r| (r.team, r.robot_id) == key));
        let now_flags = Flags {
            swapped: own_then.is_some_and(|o| dist(f.x_mm, f.y_mm, o.x_mm, o.y_mm) > SWAP_MM),
            lost: e > SWAP_MM,
        };
        let was = swapped.insert(key, now_flags).unwrap_or_default();
        if now_flags.swapped && !was.swapped {
            acc.id_swaps += 1;
        }
        if now_flags.lost {
            if !was.lost {
                acc.lost_predictions += 1;
            }
            continue;
        }
        acc.predicted_now.pos.add(e);
        acc.predicted_now.vel.add(dist(p.vx_mm_per_s, p.vy_mm_per_s, t.vx_mm_per_s, t.vy_mm_per_s));
        acc.predicted_now.heading.add(wrap_angle(p.heading_rad - t.heading_rad));
        acc.filter_now.pos.add(dist(f.x_mm, f.y_mm, t.x_mm, t.y_mm));
        acc.filter_now.vel.add(dist(f.vx_mm_per_s, f.vy_mm_per_s, t.vx_mm_per_s, t.vy_mm_per_s));
        acc.filter_now.heading.add(wrap_angle(f.heading_rad - t.heading_rad));
        if let Some(&(x, y, h)) = last_raw.get(&key) {
            acc.raw_now.pos.add(dist(x, y, t.x_mm, t.y_mm));
            acc.raw_now.heading.add(wrap_angle(h - t.heading_rad));
        }
        acc.latency_sum_ms += p.age_ns.0 as f64 * 1e-6;
        acc.latency_n += 1;
        if t.team == Team::Blue {
            acc.own.add(e);
            acc.own_errors.push(e);
            if let Some(w) = find(&without) {
                acc.own_cv.add(dist(w.x_mm, w.y_mm, t.x_mm, t.y_mm));
            }
        } else {
            acc.opponent.add(e);
        }
    }
    let b = &truth.ball;
    if b.visible_to_cameras.is_empty() {
        return;
    }
    if let (Some(p), Some(f)) = (&predicted.ball, &estimate.ball) {
        acc.predicted_now.ball.add(dist(p.x_mm, p.y_mm, b.x_mm, b.y_mm));
        acc.filter_now.ball.add(dist(f.x_mm, f.y_mm, b.x_mm, b.y_mm));
        let seen_at = world.tracker().ball().map(|k| k.time_ns());
        // Rolling since well before the last detection too, so the filter has seen it roll.
        let before = seen_at.and_then(|t| truths.range(..=TimeNs(t.0 - ROLLING_BEFORE_NS)).next_back());
        if let Some(then) = seen_at.and_then(|t| truths.get(&t))
            && let Some((_, earlier)) = before
            && rolling(earlier, then)
            && rolling(then, truth)
        {
            acc.rolling.add(dist(p.x_mm, p.y_mm, b.x_mm, b.y_mm));
        }
    }
    if let Some((x, y)) = last_raw_ball {
        acc.raw_now.ball.add(dist(x, y, b.x_mm, b.y_mm));
    }
}

/// A rolling ball must have rolled this long before its last detection, nanoseconds.
const ROLLING_BEFORE_NS: i64 = 150_000_000;

/// Whether the ball rolled freely from `then` to `now`: moving, slowing gently (not sliding),
/// not turned by a bounce, and no robot near it.
fn rolling(then: &SimTruth, now: &SimTruth) -> bool {
    let (a, b) = (&then.ball, &now.ball);
    let (sa, sb) = (a.vx_mm_per_s.hypot(a.vy_mm_per_s), b.vx_mm_per_s.hypot(b.vy_mm_per_s));
    let dt = (now.sim_ns.0 - then.sim_ns.0) as f64 * 1e-9;
    if sa < 100.0 || sb < 100.0 || dt <= 0.0 {
        return false;
    }
    let decel = (sa - sb) / dt;
    let turn = (a.vx_mm_per_s * b.vy_mm_per_s - a.vy_mm_per_s * b.vx_mm_per_s)
        .atan2(a.vx_mm_per_s * b.vx_mm_per_s + a.vy_mm_per_s * b.vy_mm_per_s);
    let clear = now.robots.iter().all(|r| dist(r.x_mm, r.y_mm, b.x_mm, b.y_mm) > 250.0);
    (0.0..1000.0).contains(&decel) && turn.abs() < 0.02 && clear
}
