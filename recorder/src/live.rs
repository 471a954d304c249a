//! Playing live: the simulator paced to the wall clock as the camera and
//! referee source, our [`Pipeline`] ticking at the command interval, the
//! radio and the log, each on its own thread, joined by bounded channels.
//!
//! ```text
//!  sim thread ──(entry, arrival)──▶ tick thread ──packet──▶ radio thread ──▶ sim robots | serial port
//!  (1 ms steps at wall time)         │ feeds inputs in receive order,            │
//!                                    │ ticks with now = sim clock                │
//!                                    ◀────────────── written, counts ────────────┘
//!                                    └──▶ LogWriter (try_write: a full queue is a counted drop) + sinks
//! ```
//!
//! The tick thread is the only writer of the log, so the file holds every
//! message in the order the pipeline saw it: at a tick with `now = t` it
//! feeds every input received at or before `t` (holding back later ones for
//! the next tick), then the tick and its outputs. That is the order
//! `wingers check` reads (receive time, then file order), so a live log
//! re-runs exactly like a lockstep one. Inputs the control path had to drop
//! (a full queue) were never fed, so they are simply absent from the log too.
//!
//! Wall-clock figures go to `/timing`, one message per tick: how old the
//! newest input was when the tick began, the tick itself, the radio write,
//! and drop counters; never compared by check.

use crate::camera::FrameSource;
use crate::play::{Match, MatchSetup, match_calibration, match_vision};
use crate::radio::{Delivery, LinkCounts, RadioLink, RadioTarget, SerialRadio};
use crate::sim::{LightScenario, Simulation, TeamControl};
use crate::{LogEntry, LogMeta, LogWriter, RecorderError};
use crossbeam_channel::{Receiver, RecvTimeoutError, Sender, TryRecvError, TrySendError, bounded};
use pipeline::vision::ColourCalibration;
use pipeline::{
    DropCount, GameState, Message, Pipeline, RefereeCommand, RefereeUpdate, StageLatency, Team, Tick, TimeNs, Timing,
};
use std::collections::{BTreeMap, VecDeque};
use std::fmt;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A live match: who plays, for how long, where the radio goes.
#[derive(Debug, Clone)]
pub struct LiveSetup {
    /// The simulated world and our pipeline; `our_team` must be set.
    pub game: MatchSetup,
    /// Stop after this much match time (`None`: the whole match).
    pub duration: Option<TimeNs>,
    /// Where the pipeline's packets go.
    pub radio: RadioTarget,
    /// For rendered frames, the colour calibration vision starts from.
    pub calibration: Option<ColourCalibration>,
    /// Real cameras by name (`v4l:/dev/video0`), camera 0 first, for the metadata; their sources go in
    /// [`LiveOptions::cameras`].
    pub cameras: Vec<String>,
}

impl LiveSetup {
    /// A live match of `game`; for rendered frames the calibration is voted from the simulator's truth, once.
    pub fn new(game: MatchSetup, duration: Option<TimeNs>, radio: RadioTarget) -> LiveSetup {
        let calibration = game.sim.frames.is_some().then(|| match_calibration(&game.sim.preset, game.sim.seed));
        LiveSetup { game, duration, radio, calibration, cameras: Vec::new() }
    }

    /// `base` with everything `wingers check` needs to re-run the log and `check --bless` to play it again
    /// (the same keys as `wingers sim match` writes), plus how it was played.
    pub fn meta(&self, mut base: LogMeta, realtime: bool) -> Result<LogMeta, RecorderError> {
        let game = &self.game;
        let Some(our_team) = game.our_team else { return Err(no_team()) };
        let bad = |what: &str, e: String| RecorderError::Config { path: format!("log metadata ({what})"), reason: e };
        base.config_toml = toml::to_string(&game.sim.preset).map_err(|e| bad("preset", e.to_string()))?;
        let control = |c: TeamControl| match c {
            TeamControl::External => "wingers".to_owned(),
            TeamControl::Builtin(style) => format!("{style:?}").to_lowercase(),
        };
        let rendered = game.sim.frames.is_some();
        let extra = &mut base.extra;
        if self.cameras.is_empty() {
            extra.insert("blue".into(), control(game.sim.blue));
            extra.insert("yellow".into(), control(game.sim.yellow));
            extra.insert("vision".into(), if rendered { "rendered" } else { "detections" }.into());
        } else {
            // Real cameras and real robots: there is no simulated match to play again (check re-runs it,
            // bless cannot).
            let (ours, theirs) = match our_team {
                Team::Blue => ("blue", "yellow"),
                Team::Yellow => ("yellow", "blue"),
            };
            extra.insert(ours.into(), "wingers".into());
            extra.insert(theirs.into(), "real".into());
            extra.insert("vision".into(), "cameras".into());
            extra.insert("cameras".into(), self.cameras.join(" "));
        }
        extra.insert("scenario".into(), game.sim.frames.unwrap_or(LightScenario::Uniform).name().into());
        extra.insert("stability".into(), game.sim.stability.to_string());
        extra.insert("truth_per_frame".into(), game.sim.truth_per_frame.to_string());
        extra.insert("frame_drop".into(), game.sim.frame_drop.to_string());
        if let Some(d) = self.duration {
            extra.insert("duration_ns".into(), d.0.to_string());
        }
        extra.insert("our_team".into(), format!("{our_team:?}").to_lowercase());
        extra.insert(
            "pipeline_config".into(),
            serde_json::to_string(&game.pipeline).map_err(|e| bad("pipeline configuration", e.to_string()))?,
        );
        extra.insert("played".into(), if realtime { "realtime" } else { "lockstep" }.into());
        extra.insert("radio".into(), self.radio.to_string());
        if let Some(calibration) = &self.calibration {
            base.calibration_toml =
                toml::to_string(calibration).map_err(|e| bad("colour calibration", e.to_string()))?;
        }
        Ok(base)
    }
}

fn no_team() -> RecorderError {
    RecorderError::Config {
        path: "live match".into(),
        reason: "no team is ours: live play needs our pipeline on one side".into(),
    }
}

/// Another consumer of everything the log gets (a viewer), offered each entry on the tick thread.
pub trait LiveSink: Send {
    /// The sink's name in drop counters, e.g. `viewer`.
    fn name(&self) -> &str;
    /// Takes the entry, or drops it and returns `false` when it has fallen behind; must not block.
    fn offer(&mut self, entry: &LogEntry) -> bool;
    /// Called once the match has ended: waits for what the sink still holds, and says what went wrong.
    fn finish(&mut self) -> Option<String> {
        None
    }
}

/// Knobs of the live loop.
pub struct LiveOptions {
    /// Set (by a Ctrl-C handler) to end the match early; the log is finished as usual.
    pub stop: Arc<AtomicBool>,
    /// Camera and referee messages between the simulator and the tick thread.
    pub input_queue: usize,
    /// Packets between the tick thread and the radio.
    pub radio_queue: usize,
    /// How long before the simulator's command tick ours runs, so the packet reaches the simulated
    /// robots' firmware in the same command interval.
    pub tick_lead: Duration,
    /// How often the status callback is called.
    pub status_interval: Duration,
    /// How often a lost serial port is tried again.
    pub reopen_interval: Duration,
    /// Further sinks beside the log.
    pub sinks: Vec<Box<dyn LiveSink>>,
    /// Real cameras, camera 0 first: when given, they are the source instead of the simulator (the robots
    /// are real too, so the radio must be a serial port, and vision needs the setup's calibration).
    pub cameras: Vec<Box<dyn FrameSource>>,
    /// With real cameras and no referee: the command the match starts with (`None`: halted, robots still).
    pub start_command: Option<RefereeCommand>,
}

impl Default for LiveOptions {
    fn default() -> LiveOptions {
        LiveOptions {
            stop: Arc::new(AtomicBool::new(false)),
            input_queue: 1024,
            radio_queue: 8,
            tick_lead: Duration::from_millis(2),
            status_interval: Duration::from_millis(250),
            reopen_interval: Duration::from_millis(500),
            sinks: Vec::new(),
            cameras: Vec::new(),
            start_command: None,
        }
    }
}

/// What the status line shows, about four times a second.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LiveStatus {
    /// Match time, seconds.
    pub match_time_s: f64,
    /// Blue's goals.
    pub score_blue: u32,
    /// Yellow's goals.
    pub score_yellow: u32,
    /// Camera messages per second over the last interval, by camera id.
    pub fps_by_camera: Vec<(u8, f64)>,
    /// Median receive → radio written over the last interval, milliseconds.
    pub latency_median_ms: Option<f64>,
    /// Messages dropped so far: inputs, log, radio queue and sinks.
    pub drops: u64,
    /// Radio packets not delivered so far.
    pub radio_lost: u64,
}

impl fmt::Display for LiveStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:6.1} s  blue {} : {} yellow  vision", self.match_time_s, self.score_blue, self.score_yellow)?;
        for (camera, fps) in &self.fps_by_camera {
            write!(f, " cam{camera} {fps:.0} fps")?;
        }
        match self.latency_median_ms {
            Some(ms) => write!(f, "  latency {ms:.2} ms")?,
            None => write!(f, "  latency -")?,
        }
        write!(f, "  drops {}  radio lost {}", self.drops, self.radio_lost)
    }
}

/// Median, tail and worst of one latency, milliseconds.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LatencyFigures {
    /// Samples (ticks).
    pub samples: usize,
    /// Median.
    pub median_ms: f64,
    /// 99th percentile.
    pub p99_ms: f64,
    /// Worst.
    pub max_ms: f64,
}

impl LatencyFigures {
    fn of(samples_ns: &mut [i64]) -> Option<LatencyFigures> {
        if samples_ns.is_empty() {
            return None;
        }
        samples_ns.sort_unstable();
        let n = samples_ns.len();
        let ms = |ns: i64| ns as f64 / 1e6;
        let p99 = samples_ns[((n as f64 * 0.99).ceil() as usize).clamp(1, n) - 1];
        Some(LatencyFigures {
            samples: n,
            median_ms: ms(samples_ns[n / 2]),
            p99_ms: ms(p99),
            max_ms: ms(samples_ns[n - 1]),
        })
    }
}

impl fmt::Display for LatencyFigures {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "median {:.2} ms, p99 {:.2} ms, max {:.2} ms", self.median_ms, self.p99_ms, self.max_ms)
    }
}

/// How a played match went: the summary printed at the end.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct LiveSummary {
    /// The log written.
    pub log: String,
    /// `realtime` or `lockstep`.
    pub played: String,
    /// Where the radio went.
    pub radio: String,
    /// Match time played, seconds.
    pub match_time_s: f64,
    /// Wall time it took, seconds.
    pub wall_s: f64,
    /// Blue's goals.
    pub score_blue: u32,
    /// Yellow's goals.
    pub score_yellow: u32,
    /// Our goals.
    pub goals_for: u32,
    /// Their goals.
    pub goals_against: u32,
    /// Ticks the pipeline ran.
    pub ticks: u64,
    /// Ticks left out because the tick thread woke too late or the simulation clock had not moved.
    pub late_ticks: u64,
    /// Camera and referee messages fed to the pipeline.
    pub inputs: u64,
    /// Camera messages per match second, by camera id.
    pub fps_by_camera: BTreeMap<u8, f64>,
    /// Wall time from the newest input's arrival to its tick's radio packet written (real time only).
    pub receive_to_radio: Option<LatencyFigures>,
    /// Wall time from a tick's start (inputs drained) to its radio packet written.
    pub tick_to_radio: Option<LatencyFigures>,
    /// From the capture time of the newest frame a tick used to its radio packet written (real time only).
    pub capture_to_radio: Option<LatencyFigures>,
    /// Inputs dropped before the pipeline because the tick thread fell behind.
    pub input_drops: u64,
    /// Messages the log writer dropped because its queue was full (a slow disk).
    pub log_dropped: u64,
    /// Messages offered to the log (held plus dropped, unless it failed).
    pub log_offered: u64,
    /// Messages the log holds.
    pub log_messages: u64,
    /// Messages the log writer could not encode (not finite) and left out.
    pub log_rejected: u64,
    /// Why the log stopped taking messages (a full disk), if it did; play went on.
    pub log_error: Option<String>,
    /// Entries each further sink dropped.
    pub sink_drops: BTreeMap<String, u64>,
    /// Why a further sink (the viewer) stopped taking entries, by sink; play went on.
    pub sink_errors: BTreeMap<String, String>,
    /// Radio packets written.
    pub radio_sent: u64,
    /// Radio packets not written: link down, write failed or queue full.
    pub radio_lost: u64,
    /// Radio writes and reopenings that failed.
    pub radio_errors: u64,
    /// Times the radio link came back.
    pub radio_reconnects: u64,
    /// The first radio errors.
    pub radio_error_messages: Vec<String>,
    /// Frames our vision could not use.
    pub vision_errors: u64,
    /// Real cameras: failed opens and reads (each camera is reopened and play goes on).
    pub camera_errors: u64,
    /// The first camera errors.
    pub camera_error_messages: Vec<String>,
    /// Whether the match was ended early (Ctrl-C).
    pub stopped: bool,
}

impl LiveSummary {
    /// Every message dropped anywhere.
    pub fn total_drops(&self) -> u64 {
        self.input_drops + self.log_dropped + self.sink_drops.values().sum::<u64>()
    }
}

impl fmt::Display for LiveSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let stopped = if self.stopped { ", stopped early" } else { "" };
        writeln!(
            f,
            "{}: {:.1} s of match in {:.1} s ({}, radio {}{stopped}), blue {} : {} yellow",
            self.log, self.match_time_s, self.wall_s, self.played, self.radio, self.score_blue, self.score_yellow
        )?;
        write!(f, "  {} ticks ({} late), {} inputs", self.ticks, self.late_ticks, self.inputs)?;
        for (camera, fps) in &self.fps_by_camera {
            write!(f, ", camera {camera} {fps:.1} fps")?;
        }
        writeln!(f)?;
        if let Some(l) = &self.receive_to_radio {
            writeln!(f, "  latency receive -> radio written: {l}")?;
        }
        if let Some(l) = &self.tick_to_radio {
            writeln!(f, "  latency tick -> radio written:    {l}")?;
        }
        if let Some(l) = &self.capture_to_radio {
            writeln!(f, "  latency capture -> radio written: {l}")?;
        }
        writeln!(
            f,
            "  drops: inputs {}, log {} (and {} left out as not finite){}; radio: {} sent, {} lost, {} errors, {} reconnects",
            self.input_drops,
            self.log_dropped,
            self.log_rejected,
            self.sink_drops.iter().map(|(s, n)| format!(", {s} {n}")).collect::<String>(),
            self.radio_sent,
            self.radio_lost,
            self.radio_errors,
            self.radio_reconnects
        )?;
        for e in &self.radio_error_messages {
            writeln!(f, "  radio error: {e}")?;
        }
        if let Some(e) = &self.log_error {
            writeln!(f, "  log error: {e}")?;
        }
        if self.camera_errors > 0 {
            writeln!(f, "  camera errors: {}", self.camera_errors)?;
        }
        for e in &self.camera_error_messages {
            writeln!(f, "  camera error: {e}")?;
        }
        for (sink, e) in &self.sink_errors {
            writeln!(f, "  {sink} error: {e}")?;
        }
        Ok(())
    }
}

/// Plays `setup` in lockstep as fast as the machine allows, every message to `writer` (waiting for it, so
/// nothing is dropped). `progress` is told the match time about once a match second.
pub fn play_lockstep(
    setup: &LiveSetup,
    writer: LogWriter,
    mut viewer: Option<&mut crate::viz::Viz>,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(TimeNs),
) -> Result<LiveSummary, RecorderError> {
    let wall = Instant::now();
    let path = writer.path().to_owned();
    let mut game = Match::new(setup.game.clone())?;
    let until = setup.duration.unwrap_or(TimeNs::from_secs(1_000_000));
    let rendered = setup.game.sim.frames.is_some();
    let (mut inputs, mut frames_by_camera) = (0u64, BTreeMap::<u8, u64>::new());
    let mut viewer_error = None;
    let mut sink = |entry: LogEntry| {
        match &entry.message {
            // Detections of a rendered match are vision's output, not inputs.
            Message::Detections(d) if !rendered => {
                inputs += 1;
                *frames_by_camera.entry(d.camera_id).or_default() += 1;
            }
            Message::CameraFrame(f) => {
                inputs += 1;
                *frames_by_camera.entry(f.camera_id).or_default() += 1;
            }
            Message::Referee(_) => inputs += 1,
            _ => {}
        }
        // The viewer is waited for (nothing is dropped in lockstep); once it fails it is let go.
        if let Some(viz) = viewer.as_deref_mut().filter(|_| viewer_error.is_none())
            && let Err(e) = viz.log(&entry)
        {
            viewer_error = Some(e.to_string());
        }
        writer.write(entry)
    };
    while game.now() < until && !game.finished() && !stop.load(Ordering::Relaxed) {
        let next = (game.now() + TimeNs::from_secs(1)).min(until);
        game.run_until(next, &mut sink)?;
        progress(game.now());
    }
    let report = writer.finish()?;
    let r = game.result();
    let match_s = r.match_time_s.max(1e-9);
    Ok(LiveSummary {
        log: path,
        played: "lockstep".into(),
        radio: setup.radio.to_string(),
        match_time_s: r.match_time_s,
        wall_s: wall.elapsed().as_secs_f64(),
        score_blue: r.score_blue,
        score_yellow: r.score_yellow,
        goals_for: r.goals_for,
        goals_against: r.goals_against,
        ticks: r.ticks,
        inputs,
        fps_by_camera: frames_by_camera.into_iter().map(|(c, n)| (c, n as f64 / match_s)).collect(),
        log_offered: report.messages() + report.rejected,
        log_messages: report.messages(),
        log_rejected: report.rejected,
        radio_sent: r.ticks,
        vision_errors: r.vision_errors,
        radio_errors: r.radio_errors,
        stopped: stop.load(Ordering::Relaxed),
        sink_errors: viewer_error.map(|e| ("viewer".to_owned(), e)).into_iter().collect(),
        ..LiveSummary::default()
    })
}

/// One message from the simulator and when it arrived on the wall clock.
struct Arrival {
    entry: LogEntry,
    at: Instant,
}

/// A packet for the radio thread, with the tick's wall-clock times.
struct RadioJob {
    now_ns: TimeNs,
    bytes: Vec<u8>,
    tick_start: Instant,
    tick_done: Instant,
    newest_input: Option<Instant>,
    /// The newest frame's capture time on the loop's clock.
    newest_capture: Option<TimeNs>,
}

/// What the radio thread did with a job.
struct RadioReport {
    job: RadioJob,
    written: Instant,
    counts: LinkCounts,
}

/// State the threads share for the status line and the simulation clock.
#[derive(Default)]
struct Shared {
    /// The simulation time up to which every message has been handed to the tick thread.
    sim_clock_ns: AtomicI64,
    score_blue: AtomicU32,
    score_yellow: AtomicU32,
    input_drops: AtomicU64,
    camera_errors: AtomicU64,
    camera_error_messages: Mutex<Vec<String>>,
    board: Mutex<Board>,
}

/// What the tick thread posts for the status line.
#[derive(Default, Clone)]
struct Board {
    frames_by_camera: BTreeMap<u8, u64>,
    recent_latency_ns: Vec<i64>,
    drops: u64,
    radio_lost: u64,
}

/// How the simulator thread ended.
struct SimEnd {
    match_time: TimeNs,
    score_blue: u32,
    score_yellow: u32,
    radio_decode_errors: u64,
}

/// Plays `setup` in real time, recording to `writer`; `on_status` is called on this thread every
/// `options.status_interval` until the match ends (the duration, the end of the match, or `options.stop`).
pub fn play_live(
    setup: &LiveSetup,
    writer: LogWriter,
    options: LiveOptions,
    on_status: &mut dyn FnMut(&LiveStatus),
) -> Result<LiveSummary, RecorderError> {
    let game = &setup.game;
    let our_team = game.our_team.ok_or_else(no_team)?;
    let real = !options.cameras.is_empty();
    if real && matches!(setup.radio, RadioTarget::Sim) {
        return Err(RecorderError::Config {
            path: "live match".into(),
            reason: "real cameras see real robots: give their radio with --radio serial:PATH[@BAUD]".into(),
        });
    }
    if real && setup.calibration.is_none() {
        return Err(RecorderError::Config {
            path: "live match".into(),
            reason: "real cameras need a colour calibration: give --calibration FILE (made with `wingers calibrate`)"
                .into(),
        });
    }
    let pipeline = match &setup.calibration {
        Some(calibration) => Pipeline::with_vision(game.pipeline.clone(), match_vision(&game.sim.preset, calibration)?),
        None if game.sim.frames.is_some() => {
            let calibration = match_calibration(&game.sim.preset, game.sim.seed);
            Pipeline::with_vision(game.pipeline.clone(), match_vision(&game.sim.preset, &calibration)?)
        }
        None => Pipeline::new(game.pipeline.clone()),
    };
    let (sim_radio_tx, sim_radio_rx) = bounded::<Vec<u8>>(options.radio_queue.max(1));
    let link: Box<dyn RadioLink> = match &setup.radio {
        RadioTarget::Sim => Box::new(SimRadio { tx: sim_radio_tx, counts: LinkCounts::default() }),
        RadioTarget::Serial { path, baud } => {
            let mut serial = SerialRadio::open(path, *baud)?;
            serial.reopen_interval = options.reopen_interval;
            Box::new(serial)
        }
    };
    let sim_radio = matches!(setup.radio, RadioTarget::Sim).then_some(sim_radio_rx);
    let sim = Simulation::new(game.sim.clone());
    let until = setup.duration.unwrap_or(TimeNs::from_secs(1_000_000));
    let interval = game.pipeline.command_interval_ns;
    let path = writer.path().to_owned();

    let shared = Arc::new(Shared::default());
    let (input_tx, input_rx) = bounded::<Arrival>(options.input_queue.max(1));
    let (job_tx, job_rx) = bounded::<RadioJob>(options.radio_queue.max(1));
    let (report_tx, report_rx) = bounded::<RadioReport>(options.radio_queue.max(1) + 64);
    let epoch = Instant::now();
    let spawn_error = |e| RecorderError::io(&path, "start a thread of the live loop for", e);

    let sim_thread = {
        let (shared, stop) = (Arc::clone(&shared), Arc::clone(&options.stop));
        if real {
            let cameras = options.cameras;
            let (reopen, start) = (options.reopen_interval, options.start_command);
            std::thread::Builder::new()
                .name("cameras".into())
                .spawn(move || run_cameras(cameras, start, until, reopen, input_tx, &shared, &stop, epoch))
                .map_err(spawn_error)?
        } else {
            std::thread::Builder::new()
                .name("sim".into())
                .spawn(move || run_sim(sim, our_team, until, sim_radio, input_tx, &shared, &stop, epoch))
                .map_err(spawn_error)?
        }
    };
    let radio_thread = std::thread::Builder::new()
        .name("radio".into())
        .spawn(move || run_radio(link, job_rx, report_tx))
        .map_err(spawn_error)?;
    let ticker = Ticker {
        pipeline,
        writer,
        sinks: options.sinks,
        sink_drops: BTreeMap::new(),
        log_error: None,
        log_offered: 0,
        last_log_ns: TimeNs::ZERO,
        held: VecDeque::new(),
        tick_seq: 0,
        last_now: None,
        last_fed_ns: TimeNs(i64::MIN),
        shared: Arc::clone(&shared),
        board: Board::default(),
        epoch,
        frames_by_camera: BTreeMap::new(),
        receive_to_radio_ns: Vec::new(),
        capture_to_radio_ns: Vec::new(),
        tick_to_radio_ns: Vec::new(),
        ticks: 0,
        late_ticks: 0,
        inputs: 0,
        vision_errors: 0,
        radio_queue_drops: 0,
        link: LinkCounts::default(),
        wall_clock: real,
        frames: FrameCadence::default(),
    };
    let tick_thread = {
        let lead = options.tick_lead;
        std::thread::Builder::new()
            .name("tick".into())
            .spawn(move || ticker.run(input_rx, job_tx, report_rx, interval, lead))
            .map_err(spawn_error)?
    };

    let mut last_status = (Instant::now(), BTreeMap::<u8, u64>::new());
    while !tick_thread.is_finished() {
        std::thread::sleep(Duration::from_millis(20));
        let elapsed = last_status.0.elapsed();
        if elapsed < options.status_interval {
            continue;
        }
        let board = match shared.board.lock() {
            Ok(mut b) => {
                let snapshot = b.clone();
                b.recent_latency_ns.clear();
                snapshot
            }
            Err(_) => continue,
        };
        let fps_by_camera = board
            .frames_by_camera
            .iter()
            .map(|(&camera, &n)| {
                let before = last_status.1.get(&camera).copied().unwrap_or(0);
                (camera, (n - before) as f64 / elapsed.as_secs_f64())
            })
            .collect();
        let mut recent = board.recent_latency_ns;
        let status = LiveStatus {
            match_time_s: TimeNs(shared.sim_clock_ns.load(Ordering::Acquire)).as_secs_f64(),
            score_blue: shared.score_blue.load(Ordering::Relaxed),
            score_yellow: shared.score_yellow.load(Ordering::Relaxed),
            fps_by_camera,
            latency_median_ms: LatencyFigures::of(&mut recent).map(|l| l.median_ms),
            drops: board.drops,
            radio_lost: board.radio_lost,
        };
        on_status(&status);
        last_status = (Instant::now(), board.frames_by_camera);
    }
    let ticked = tick_thread.join().map_err(|_| RecorderError::LiveThread { thread: "tick" })?;
    let sim_end = sim_thread.join().map_err(|_| RecorderError::LiveThread { thread: "sim" })?;
    let radio_errors = radio_thread.join().map_err(|_| RecorderError::LiveThread { thread: "radio" })?;
    let mut t = ticked;
    let sink_errors = t.sinks.iter_mut().filter_map(|s| Some((s.name().to_owned(), s.finish()?))).collect();
    let log_dropped = t.writer.dropped();
    let (log_messages, log_rejected, log_error) = match t.writer.finish() {
        Ok(report) => (report.messages(), report.rejected, t.log_error),
        Err(e) => (0, 0, t.log_error.or(Some(e.to_string()))),
    };
    let match_s = sim_end.match_time.as_secs_f64();
    let (goals_for, goals_against) = match our_team {
        Team::Blue => (sim_end.score_blue, sim_end.score_yellow),
        Team::Yellow => (sim_end.score_yellow, sim_end.score_blue),
    };
    Ok(LiveSummary {
        log: path,
        played: "realtime".into(),
        radio: setup.radio.to_string(),
        match_time_s: match_s,
        wall_s: epoch.elapsed().as_secs_f64(),
        score_blue: sim_end.score_blue,
        score_yellow: sim_end.score_yellow,
        goals_for,
        goals_against,
        ticks: t.ticks,
        late_ticks: t.late_ticks,
        inputs: t.inputs,
        fps_by_camera: t.frames_by_camera.iter().map(|(&c, &n)| (c, n as f64 / match_s.max(1e-9))).collect(),
        receive_to_radio: LatencyFigures::of(&mut t.receive_to_radio_ns),
        capture_to_radio: LatencyFigures::of(&mut t.capture_to_radio_ns),
        tick_to_radio: LatencyFigures::of(&mut t.tick_to_radio_ns),
        input_drops: shared.input_drops.load(Ordering::Relaxed),
        log_dropped,
        log_offered: t.log_offered,
        log_messages,
        log_rejected,
        log_error,
        sink_drops: t.sink_drops,
        sink_errors,
        radio_sent: t.link.sent,
        radio_lost: t.link.lost + t.radio_queue_drops,
        radio_errors: t.link.errors + sim_end.radio_decode_errors,
        radio_reconnects: t.link.reconnects,
        radio_error_messages: radio_errors,
        vision_errors: t.vision_errors,
        camera_errors: shared.camera_errors.load(Ordering::Relaxed),
        camera_error_messages: shared.camera_error_messages.lock().map(|m| m.clone()).unwrap_or_default(),
        stopped: options.stop.load(Ordering::Relaxed),
    })
}

/// The simulator's radio: packets go to the simulator thread, which hands them to our robots' firmware.
struct SimRadio {
    tx: Sender<Vec<u8>>,
    counts: LinkCounts,
}

impl RadioLink for SimRadio {
    fn send(&mut self, bytes: &[u8]) -> Delivery {
        match self.tx.try_send(bytes.to_vec()) {
            Ok(()) => {
                self.counts.sent += 1;
                Delivery::Sent
            }
            Err(_) => {
                self.counts.lost += 1;
                Delivery::Lost
            }
        }
    }

    fn counts(&self) -> LinkCounts {
        self.counts.clone()
    }
}

/// The simulator thread: steps at the wall clock, hands every message over as it falls due.
#[allow(clippy::too_many_arguments)]
fn run_sim(
    mut sim: Simulation,
    our_team: Team,
    until: TimeNs,
    radio: Option<Receiver<Vec<u8>>>,
    inputs: Sender<Arrival>,
    shared: &Shared,
    stop: &AtomicBool,
    epoch: Instant,
) -> SimEnd {
    let mut batch = Vec::new();
    let mut radio_decode_errors = 0;
    let step = TimeNs::from_millis(1);
    while sim.now() < until && !sim.finished() && !stop.load(Ordering::Relaxed) {
        if let Some(radio) = &radio {
            while let Ok(bytes) = radio.try_recv() {
                // Our own encoder made it; a packet the firmware cannot read is counted, not fatal.
                if sim.send_radio(our_team, &bytes).is_err() {
                    radio_decode_errors += 1;
                }
            }
        }
        // A step ending at t delivers what is due at t, so it runs once the wall clock reaches t.
        let due = Duration::from_nanos((sim.now() + step).as_mcap_ns());
        if let Some(wait) = due.checked_sub(epoch.elapsed()) {
            std::thread::sleep(wait);
            continue;
        }
        sim.step(&mut batch);
        let at = Instant::now();
        for entry in batch.drain(..) {
            match inputs.try_send(Arrival { entry, at }) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => {
                    shared.input_drops.fetch_add(1, Ordering::Relaxed);
                }
                Err(TrySendError::Disconnected(_)) => return sim_end(&sim, radio_decode_errors),
            }
        }
        // Published after the messages, so whoever reads this clock finds every message up to it queued.
        shared.sim_clock_ns.store(sim.now().0, Ordering::Release);
        shared.score_blue.store(sim.referee.score_blue, Ordering::Relaxed);
        shared.score_yellow.store(sim.referee.score_yellow, Ordering::Relaxed);
    }
    // The tick thread learns the match is over when this closes; packets still on their way are taken
    // until the radio thread ends, so the last one is not counted lost to a finished match.
    drop(inputs);
    if let Some(radio) = radio {
        for _late in radio.iter() {}
    }
    sim_end(&sim, radio_decode_errors)
}

fn sim_end(sim: &Simulation, radio_decode_errors: u64) -> SimEnd {
    SimEnd {
        match_time: sim.now(),
        score_blue: sim.referee.score_blue,
        score_yellow: sim.referee.score_yellow,
        radio_decode_errors,
    }
}

/// How long a camera read waits before the loop looks at the clock and the stop flag again.
const CAMERA_POLL: Duration = Duration::from_millis(100);

/// The camera threads, one per camera, until `until` of wall time or `stop`; each frame is stamped with the
/// time the driver captured it and handed over as it arrives. A camera that fails is reopened every `reopen`
/// while the others go on.
#[allow(clippy::too_many_arguments)]
fn run_cameras(
    cameras: Vec<Box<dyn FrameSource>>,
    start: Option<RefereeCommand>,
    until: TimeNs,
    reopen: Duration,
    inputs: Sender<Arrival>,
    shared: &Shared,
    stop: &AtomicBool,
    epoch: Instant,
) -> SimEnd {
    let since_start = |at: Instant| TimeNs(at.duration_since(epoch).as_nanos() as i64);
    if let Some(command) = start {
        let update = RefereeUpdate {
            command_seq: 0,
            command,
            stage: GameState::FirstHalf,
            stage_remaining_ns: until,
            score_blue: 0,
            score_yellow: 0,
            designated_position: None,
        };
        let at = Instant::now();
        let _ = inputs.send(Arrival { entry: LogEntry::at(since_start(at), Message::Referee(update)), at });
    }
    let over = || stop.load(Ordering::Relaxed) || since_start(Instant::now()) >= until;
    let note = |e: RecorderError| {
        shared.camera_errors.fetch_add(1, Ordering::Relaxed);
        if let Ok(mut m) = shared.camera_error_messages.lock()
            && m.len() < 8
        {
            m.push(e.to_string());
        }
    };
    std::thread::scope(|scope| {
        for (camera_id, mut source) in cameras.into_iter().enumerate() {
            let inputs = inputs.clone();
            let camera_id = camera_id as u8;
            scope.spawn(move || {
                let mut open = true;
                while !over() {
                    if !open {
                        std::thread::sleep(reopen);
                        match source.open() {
                            Ok(()) => open = true,
                            Err(e) => note(e),
                        }
                        continue;
                    }
                    match source.next_frame(CAMERA_POLL) {
                        Ok(Some(mut captured)) => {
                            let at = Instant::now();
                            let receive_ns = since_start(at);
                            let age = TimeNs(captured.age.as_nanos() as i64);
                            captured.frame.camera_id = camera_id;
                            // The log holds no time before the start (MCAP times are unsigned).
                            captured.frame.capture_ns = (receive_ns - age).max(TimeNs::ZERO);
                            let entry = LogEntry {
                                receive_ns,
                                capture_ns: captured.frame.capture_ns,
                                message: Message::CameraFrame(captured.frame),
                            };
                            match inputs.try_send(Arrival { entry, at }) {
                                Ok(()) => {}
                                Err(TrySendError::Full(_)) => {
                                    shared.input_drops.fetch_add(1, Ordering::Relaxed);
                                }
                                Err(TrySendError::Disconnected(_)) => return,
                            }
                        }
                        // A stalled camera: the world model marks it stale; frames resume when it does.
                        Ok(None) => {}
                        Err(e) => {
                            note(e);
                            open = false;
                        }
                    }
                }
            });
        }
        drop(inputs);
    });
    SimEnd {
        match_time: since_start(Instant::now()).min(until),
        score_blue: 0,
        score_yellow: 0,
        radio_decode_errors: 0,
    }
}

/// The radio thread: writes each packet and reports when; returns the link's first errors.
fn run_radio(mut link: Box<dyn RadioLink>, jobs: Receiver<RadioJob>, reports: Sender<RadioReport>) -> Vec<String> {
    for job in jobs {
        // A lost packet shows in the counts; its write time is still what the tick waited for.
        let _delivery = link.send(&job.bytes);
        let written = Instant::now();
        if reports.send(RadioReport { job, written, counts: link.counts() }).is_err() {
            break;
        }
    }
    link.errors()
}

/// When each camera's frames come, from what was fed: so the tick may come right after the last frame
/// before its deadline (the cameras need not be synchronised).
#[derive(Default)]
struct FrameCadence {
    last_capture: BTreeMap<u8, TimeNs>,
    last_receive: BTreeMap<u8, TimeNs>,
    period_ns: BTreeMap<u8, i64>,
    /// The newest capture time fed since the last tick.
    newest_capture: Option<TimeNs>,
}

impl FrameCadence {
    fn saw(&mut self, camera_id: u8, capture_ns: TimeNs, receive_ns: TimeNs) {
        if let Some(&last) = self.last_capture.get(&camera_id) {
            if capture_ns <= last {
                return;
            }
            let step = (capture_ns - last).0;
            let period = self.period_ns.entry(camera_id).or_insert(step);
            // A running mean, so one dropped frame does not halve the rate.
            *period = (*period * 7 + step) / 8;
        }
        self.last_capture.insert(camera_id, capture_ns);
        self.last_receive.insert(camera_id, receive_ns);
        self.newest_capture = Some(self.newest_capture.map_or(capture_ns, |n| n.max(capture_ns)));
    }

    /// Whether no camera still delivering will bring another frame before `deadline`.
    fn last_before(&self, clock: TimeNs, deadline: TimeNs) -> bool {
        if self.period_ns.is_empty() {
            return false;
        }
        self.last_receive.iter().all(|(camera_id, &received)| match self.period_ns.get(camera_id) {
            // A camera quiet for two periods has stalled: it does not hold the tick back.
            Some(&period) => (clock - received).0 > 2 * period || received + TimeNs(period) > deadline,
            None => true,
        })
    }
}

/// Keeps an input for its tick, in receive order: two camera threads can stamp frames in one
/// order and send them in the other.
fn hold_in_order(held: &mut VecDeque<Arrival>, a: Arrival) {
    let at = held.partition_point(|h| h.entry.receive_ns <= a.entry.receive_ns);
    held.insert(at, a);
}

/// The time an input received at `receive_ns` is logged at, after the last tick's `now` and the
/// last input fed: no earlier than any input fed before it, since check feeds the log in time
/// order and must meet each input where the pipeline did. One stamped at or before that tick but
/// fed only after it (a camera thread held up between its stamp and its send, on a busy machine)
/// goes 1 ns after the tick and after every input fed since; one of the same time as the last
/// input fed keeps it (check keeps file order within a time).
fn log_stamp(receive_ns: TimeNs, last_now: Option<TimeNs>, last_fed_ns: TimeNs) -> TimeNs {
    let after_tick = last_now.is_some_and(|now| receive_ns <= now);
    if after_tick || receive_ns < last_fed_ns {
        let floor = last_now.map_or(last_fed_ns, |now| now.max(last_fed_ns));
        TimeNs(floor.0 + 1)
    } else {
        receive_ns
    }
}

/// The tick thread's state: the pipeline, the log and the figures.
struct Ticker {
    pipeline: Pipeline,
    writer: LogWriter,
    sinks: Vec<Box<dyn LiveSink>>,
    sink_drops: BTreeMap<String, u64>,
    log_error: Option<String>,
    log_offered: u64,
    /// The latest log time written, so everything goes to the log in time order.
    last_log_ns: TimeNs,
    /// Inputs received after the last tick's `now`, for the next tick.
    held: VecDeque<Arrival>,
    tick_seq: u64,
    last_now: Option<TimeNs>,
    /// The receive time of the last input fed ([`Ticker::stamped`]).
    last_fed_ns: TimeNs,
    shared: Arc<Shared>,
    board: Board,
    epoch: Instant,
    frames_by_camera: BTreeMap<u8, u64>,
    receive_to_radio_ns: Vec<i64>,
    capture_to_radio_ns: Vec<i64>,
    tick_to_radio_ns: Vec<i64>,
    ticks: u64,
    late_ticks: u64,
    inputs: u64,
    vision_errors: u64,
    radio_queue_drops: u64,
    link: LinkCounts,
    /// Real cameras: `now` is the wall clock since the start, not the simulator's.
    wall_clock: bool,
    /// When each camera's frames come, to tick right after a frame set.
    frames: FrameCadence,
}

impl Ticker {
    fn run(
        mut self,
        inputs: Receiver<Arrival>,
        jobs: Sender<RadioJob>,
        reports: Receiver<RadioReport>,
        interval: TimeNs,
        lead: Duration,
    ) -> Ticker {
        let interval = Duration::from_nanos(interval.as_mcap_ns().max(1));
        let mut k: u32 = 0;
        let mut ended = false;
        while !ended {
            let due = (interval * k).saturating_sub(lead);
            let elapsed = self.epoch.elapsed();
            if elapsed > due && elapsed - due > interval {
                // Woken more than an interval late (a stalled machine): the missed ticks are left out.
                let next = ((elapsed + lead).as_nanos() / interval.as_nanos()) as u32 + 1;
                self.late_ticks += u64::from(next - k - 1);
                k = next - 1;
                continue;
            }
            // Until the deadline, inputs are fed as they arrive (vision on each frame then, off the tick's
            // path); the tick comes right after the last frame before the deadline, so its
            // packet carries the newest frames a moment after they arrived.
            let mut newest_input = None;
            while let Some(wait) = due.checked_sub(self.epoch.elapsed()) {
                // Inputs held back for the clock are looked at again shortly.
                let wait = if self.held.is_empty() { wait } else { wait.min(Duration::from_micros(200)) };
                match inputs.recv_timeout(wait) {
                    Ok(a) => hold_in_order(&mut self.held, a),
                    Err(RecvTimeoutError::Timeout) if self.held.is_empty() => break,
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => {
                        ended = true;
                        break;
                    }
                }
                let clock = self.clock();
                let (due_now, gone) = self.due(&inputs, clock);
                ended |= gone;
                if due_now.is_empty() {
                    continue;
                }
                newest_input = due_now.iter().map(|a| a.at).max().or(newest_input);
                self.feed(due_now);
                if ended || self.frames.last_before(clock, TimeNs(due.as_nanos() as i64)) {
                    break;
                }
            }
            k += 1;
            self.take_reports(&reports, false);
            let clock = self.clock();
            let (due_now, gone) = self.due(&inputs, clock);
            ended |= gone;
            if ended {
                // The rest of what the simulator sent is fed too, without a tick, as check will feed it.
                let rest: Vec<Arrival> = due_now.into_iter().chain(self.held.drain(..)).collect();
                self.feed(rest);
                break;
            }
            newest_input = due_now.iter().map(|a| a.at).max().or(newest_input);
            self.feed(due_now);
            if self.last_now.is_some_and(|last| clock <= last) {
                self.late_ticks += 1;
                continue;
            }
            self.tick(clock, Instant::now(), newest_input, &jobs);
        }
        drop(jobs);
        self.take_reports(&reports, true);
        self
    }

    /// Now on the loop's clock: the simulator's, or for real cameras the wall clock since the start.
    fn clock(&self) -> TimeNs {
        if self.wall_clock {
            TimeNs(self.epoch.elapsed().as_nanos() as i64)
        } else {
            TimeNs(self.shared.sim_clock_ns.load(Ordering::Acquire))
        }
    }

    /// The inputs received at or before `clock`, oldest first; and whether the simulator has ended.
    fn due(&mut self, inputs: &Receiver<Arrival>, clock: TimeNs) -> (Vec<Arrival>, bool) {
        let mut ended = false;
        loop {
            match inputs.try_recv() {
                Ok(a) => hold_in_order(&mut self.held, a),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    ended = true;
                    break;
                }
            }
        }
        let n = self.held.partition_point(|a| a.entry.receive_ns <= clock);
        (self.held.drain(..n).collect(), ended)
    }

    /// Feeds inputs to the pipeline in order and records them (and what vision made of frames).
    fn feed(&mut self, due: Vec<Arrival>) {
        let due: Vec<LogEntry> = due.into_iter().map(|a| self.stamped(a.entry)).collect();
        let mut due = due.into_iter().peekable();
        while let Some(entry) = due.next() {
            if !matches!(entry.message, Message::CameraFrame(_)) {
                match &entry.message {
                    Message::Detections(d) => {
                        self.inputs += 1;
                        *self.frames_by_camera.entry(d.camera_id).or_default() += 1;
                        self.frames.saw(d.camera_id, d.capture_ns, entry.receive_ns);
                        self.pipeline.on_detections(d);
                    }
                    Message::Referee(u) => {
                        self.inputs += 1;
                        self.pipeline.on_referee(u);
                    }
                    _ => {}
                }
                self.record(entry);
                continue;
            }
            // Consecutive frames (one per camera, usually) go through vision in parallel, results in order.
            let mut frames = vec![entry];
            while let Some(next) = due.next_if(|e| matches!(e.message, Message::CameraFrame(_))) {
                frames.push(next);
            }
            let refs: Vec<_> = frames
                .iter()
                .filter_map(|e| match &e.message {
                    Message::CameraFrame(f) => Some(f),
                    _ => None,
                })
                .collect();
            let made = self.pipeline.on_frames(&refs);
            for (frame, made) in frames.into_iter().zip(made) {
                self.inputs += 1;
                let (receive_ns, capture_ns) = (frame.receive_ns, frame.capture_ns);
                if let Message::CameraFrame(f) = &frame.message {
                    *self.frames_by_camera.entry(f.camera_id).or_default() += 1;
                    self.frames.saw(f.camera_id, f.capture_ns, receive_ns);
                }
                self.record(frame);
                match made {
                    Ok(d) => self.record(LogEntry { receive_ns, capture_ns, message: Message::Detections(d) }),
                    Err(_) => self.vision_errors += 1,
                }
            }
        }
    }

    /// An input as the log keeps it ([`log_stamp`]).
    fn stamped(&mut self, mut entry: LogEntry) -> LogEntry {
        entry.receive_ns = log_stamp(entry.receive_ns, self.last_now, self.last_fed_ns);
        self.last_fed_ns = entry.receive_ns;
        entry
    }

    fn tick(&mut self, now_ns: TimeNs, tick_start: Instant, newest_input: Option<Instant>, jobs: &Sender<RadioJob>) {
        let tick = Tick { tick_seq: self.tick_seq, now_ns };
        self.tick_seq += 1;
        self.ticks += 1;
        self.last_now = Some(now_ns);
        let out = self.pipeline.tick(&tick);
        let job = RadioJob {
            now_ns,
            bytes: out.radio.bytes.clone(),
            tick_start,
            tick_done: Instant::now(),
            newest_input,
            newest_capture: self.frames.newest_capture.take(),
        };
        // The packet goes out before anything is recorded: the robots wait on it, the log does not.
        if jobs.try_send(job).is_err() {
            self.radio_queue_drops += 1;
        }
        self.record(LogEntry::at(now_ns, Message::Tick(tick)));
        self.record(LogEntry::at(now_ns, Message::World(out.world)));
        self.record(LogEntry::at(now_ns, Message::Decision(out.decision)));
        self.record(LogEntry::at(now_ns, Message::Commands(out.commands)));
        self.record(LogEntry::at(now_ns, Message::Radio(out.radio)));
        self.post();
    }

    /// Records the radio thread's reports as `/timing`; `all` waits for every outstanding one.
    fn take_reports(&mut self, reports: &Receiver<RadioReport>, all: bool) {
        loop {
            let report = if all { reports.recv().ok() } else { reports.try_recv().ok() };
            let Some(r) = report else { break };
            self.link = r.counts.clone();
            let ns = |d: Duration| TimeNs(d.as_nanos() as i64);
            let job = &r.job;
            let mut stages = vec![
                StageLatency { stage: "tick".into(), duration_ns: ns(job.tick_done - job.tick_start) },
                StageLatency { stage: "radio".into(), duration_ns: ns(r.written - job.tick_done) },
                StageLatency { stage: "tick_to_radio".into(), duration_ns: ns(r.written - job.tick_start) },
            ];
            self.tick_to_radio_ns.push(ns(r.written - job.tick_start).0);
            if let Some(arrived) = job.newest_input {
                let e2e = ns(r.written - arrived);
                stages.push(StageLatency { stage: "input_wait".into(), duration_ns: ns(job.tick_start - arrived) });
                stages.push(StageLatency { stage: "receive_to_radio".into(), duration_ns: e2e });
                self.receive_to_radio_ns.push(e2e.0);
                self.board.recent_latency_ns.push(e2e.0);
            }
            if let Some(capture) = job.newest_capture {
                // The loop's clock is the wall clock since the start (or the simulator's, paced to it).
                let e2e = ns(r.written - self.epoch) - capture;
                stages.push(StageLatency { stage: "capture_to_radio".into(), duration_ns: e2e });
                self.capture_to_radio_ns.push(e2e.0);
            }
            let timing = Timing { wall_ns: ns(r.written - self.epoch), stages, drops: self.drops() };
            // Stamped no earlier than what is already written, so the log stays in time order.
            let at = job.now_ns.max(self.last_log_ns);
            self.record(LogEntry::at(at, Message::Timing(timing)));
        }
        self.post();
    }

    fn drops(&self) -> Vec<DropCount> {
        let mut drops = vec![
            DropCount { sink: "inputs".into(), dropped: self.shared.input_drops.load(Ordering::Relaxed) },
            DropCount { sink: "log".into(), dropped: self.writer.dropped() },
            DropCount { sink: "radio_queue".into(), dropped: self.radio_queue_drops },
            DropCount { sink: "radio_lost".into(), dropped: self.link.lost },
            DropCount { sink: "radio_errors".into(), dropped: self.link.errors },
        ];
        drops.extend(self.sink_drops.iter().map(|(s, &n)| DropCount { sink: s.clone(), dropped: n }));
        drops
    }

    /// Hands every entry to the further sinks and the log, never waiting for either.
    fn record(&mut self, entry: LogEntry) {
        for sink in &mut self.sinks {
            if !sink.offer(&entry) {
                *self.sink_drops.entry(sink.name().to_owned()).or_default() += 1;
            }
        }
        self.last_log_ns = self.last_log_ns.max(entry.receive_ns);
        self.log_offered += 1;
        if self.log_error.is_none()
            && let Err(e) = self.writer.try_write(entry)
        {
            // A failed writer (a full disk) refuses everything after; play goes on without the log.
            self.log_error = Some(e.to_string());
        }
    }

    /// Posts the figures for the status line.
    fn post(&mut self) {
        self.board.frames_by_camera.clone_from(&self.frames_by_camera);
        self.board.drops = self.shared.input_drops.load(Ordering::Relaxed)
            + self.writer.dropped()
            + self.radio_queue_drops
            + self.sink_drops.values().sum::<u64>();
        self.board.radio_lost = self.link.lost + self.radio_queue_drops;
        if let Ok(mut b) = self.shared.board.lock() {
            let recent = std::mem::take(&mut self.board.recent_latency_ns);
            b.recent_latency_ns.extend(recent);
            b.frames_by_camera.clone_from(&self.board.frames_by_camera);
            b.drops = self.board.drops;
            b.radio_lost = self.board.radio_lost;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latency_figures_take_the_median_and_the_tail() {
        let mut ns: Vec<i64> = (1..=100).map(|i| i * 1_000_000).collect();
        let l = LatencyFigures::of(&mut ns).unwrap();
        assert_eq!((l.samples, l.median_ms, l.p99_ms, l.max_ms), (100, 51.0, 99.0, 100.0));
        assert_eq!(LatencyFigures::of(&mut []), None);
    }

    fn arrival(receive_ns: i64) -> Arrival {
        Arrival {
            entry: LogEntry::at(TimeNs(receive_ns), Message::Tick(Tick { tick_seq: 0, now_ns: TimeNs(0) })),
            at: Instant::now(),
        }
    }

    #[test]
    fn inputs_sent_out_of_stamp_order_wait_in_stamp_order() {
        let mut held = VecDeque::new();
        for ns in [20, 10, 30, 10, 15] {
            hold_in_order(&mut held, arrival(ns));
        }
        let order: Vec<i64> = held.iter().map(|a| a.entry.receive_ns.0).collect();
        assert_eq!(order, [10, 10, 15, 20, 30]);
    }

    #[test]
    fn an_input_fed_after_a_later_one_or_after_its_tick_is_logged_after_both() {
        // In order, and a tie with the last input fed: kept.
        assert_eq!(log_stamp(TimeNs(50), Some(TimeNs(40)), TimeNs(45)), TimeNs(50));
        assert_eq!(log_stamp(TimeNs(45), Some(TimeNs(40)), TimeNs(45)), TimeNs(45));
        // Fed after a later-stamped input.
        assert_eq!(log_stamp(TimeNs(42), Some(TimeNs(40)), TimeNs(45)), TimeNs(46));
        assert_eq!(log_stamp(TimeNs(5), None, TimeNs(9)), TimeNs(10));
        // Fed after the tick it predates, with or without inputs fed since.
        assert_eq!(log_stamp(TimeNs(38), Some(TimeNs(40)), TimeNs(30)), TimeNs(41));
        assert_eq!(log_stamp(TimeNs(40), Some(TimeNs(40)), TimeNs(41)), TimeNs(42));
    }
}
