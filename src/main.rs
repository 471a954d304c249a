//! The `wingers` command line: parses arguments and dispatches to the
//! libraries, which do the work and format the results.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use pipeline::{Team, TimeNs};
use std::path::PathBuf;
use std::process::ExitCode;

// The pipeline makes and drops many small values a tick (decision trees, paths, messages); the
// system allocator spends a tenth of a check in them.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// wingers: a RoboCup Small Size League team that records, replays and checks every match.
#[derive(Parser)]
#[command(version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Play a simulated match in real time (or --fast, lockstep) with our pipeline, recording everything.
    Play {
        /// Field preset: small-2005, div-b, or a preset .toml file.
        #[arg(long, default_value = "small-2005")]
        preset: String,
        /// The built-in team we play: balanced, aggressive, defensive or idle.
        #[arg(long, default_value = "balanced")]
        opponent: recorder::sim::OpponentStyle,
        /// Our team's colour.
        #[arg(long, value_enum, default_value_t = TeamColour::Blue)]
        team: TeamColour,
        /// What the cameras deliver.
        #[arg(long, value_enum, default_value_t = VisionMode::Detections)]
        vision: VisionMode,
        /// Lighting of rendered frames.
        #[arg(long, default_value = "uniform")]
        scenario: recorder::sim::LightScenario,
        /// Share of camera frames dropped before delivery (0 to 1): a camera that stalls now and then.
        #[arg(long, default_value_t = 0.0)]
        frame_drop: f64,
        /// Stop after this much match time (default: the whole match, two halves).
        #[arg(long, value_parser = parse_time)]
        duration: Option<TimeNs>,
        /// Lockstep, as fast as the machine allows, instead of real time.
        #[arg(long)]
        fast: bool,
        /// Seed of every random draw.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Where the radio packets go: sim (the simulated robots) or `serial:PATH[@BAUD]` (real robots).
        #[arg(long, default_value = "sim")]
        radio: recorder::radio::RadioTarget,
        /// The log to write (default: logs/local/play-YYYYmmdd-HHMMSS.mcap).
        #[arg(long, short)]
        out: Option<PathBuf>,
        /// Messages the log writer may hold before live play drops them (a slow disk).
        #[arg(long, default_value_t = 4096, hide = true)]
        log_queue: usize,
        /// A policy file (`wingers learn`): learnt success rates bias the split between attack and defence.
        #[arg(long)]
        policy: Option<PathBuf>,
        /// Update the policy's success rates from the match as it is played.
        #[arg(long)]
        online: bool,
        /// The viewer: spawn (a `rerun` viewer), connect[=URL], save=FILE.rrd, off, or auto (spawn when a
        /// viewer and a display are there, else save LOG.rrd beside the log).
        #[arg(long, default_value = "auto", value_name = "TARGET")]
        rerun: recorder::viz::RerunTarget,
        /// A real camera, `v4l:/dev/videoN[@WIDTHxHEIGHT]`; repeat for camera 1 and on (build with
        /// --features v4l). The robots are then real: give --radio serial:PATH and --calibration.
        #[arg(long = "camera", value_name = "v4l:DEVICE")]
        cameras: Vec<recorder::camera::CameraSpec>,
        /// The colour calibration vision starts from (a file from `wingers calibrate`); by default, for
        /// rendered frames, one voted from the simulator's truth.
        #[arg(long, value_name = "FILE.toml")]
        calibration: Option<PathBuf>,
        /// With real cameras and no referee: start the match running instead of halted.
        #[arg(long, requires = "cameras")]
        force_start: bool,
        /// A TOML file of pipeline settings laid over the defaults (any subset, e.g. `[ai]` `hysteresis = 0.1`;
        /// the fields `check --set` takes). It goes into the log, so check re-runs with it.
        #[arg(long, value_name = "FILE.toml")]
        config: Option<PathBuf>,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Stream a stored match to the rerun viewer, as it looked live.
    Replay {
        /// The log.
        log: PathBuf,
        /// The viewer: spawn, connect[=URL], save=FILE.rrd, or auto (spawn when a viewer and a display
        /// are there, else save LOG.rrd beside the log).
        #[arg(long, default_value = "auto", value_name = "TARGET")]
        rerun: recorder::viz::RerunTarget,
        /// Start at this log time (e.g. 30s).
        #[arg(long, value_parser = parse_time)]
        from: Option<TimeNs>,
        /// End at this log time.
        #[arg(long, value_parser = parse_time)]
        to: Option<TimeNs>,
        /// Match seconds per wall second.
        #[arg(long, default_value_t = 1.0, conflicts_with = "max")]
        speed: f64,
        /// As fast as the viewer takes it.
        #[arg(long)]
        max: bool,
        /// Only this topic (as `wingers log info` lists them). Repeatable.
        #[arg(long = "topic", value_name = "TOPIC")]
        topics: Vec<String>,
        /// Another log shown beside this one (e.g. the NEW.mcap of `check --write`), under `beside/`.
        #[arg(long, value_name = "LOG")]
        beside: Option<PathBuf>,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Inspect, repair and export match logs (MCAP files).
    #[command(subcommand)]
    Log(LogCommand),
    /// Fit behaviour success over match logs into a policy file (Beta posteriors per split and situation).
    Learn {
        /// The match logs (made by `wingers sim match` or `wingers play`), read in parallel.
        #[arg(required = true)]
        logs: Vec<PathBuf>,
        /// The policy file to write (JSON).
        #[arg(long, short)]
        out: PathBuf,
        /// How strongly the AI follows the learnt success rates (exponent on a split's draw over the others').
        #[arg(long, default_value_t = pipeline::ai::Policy::default().gain)]
        gain: f64,
        /// At most this much evidence per arm goes into the AI's prior, so online updates can still move it.
        #[arg(long, default_value_t = analyzer::learn::LearnOptions::default().prior_cap)]
        prior_cap: f64,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Measure a part of wingers on this machine.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// The simulated field: play a lockstep match of built-in teams.
    #[command(subcommand)]
    Sim(SimCommand),
    /// Accuracy figures against the simulator's ground truth.
    #[command(subcommand)]
    Eval(EvalCommand),
    /// Re-run the pipeline over stored matches and compare every output with the recorded one;
    /// exit 0 only if all are identical.
    Check {
        /// The logs (logs that our pipeline did not play are skipped, saying so).
        #[arg(required = true)]
        logs: Vec<PathBuf>,
        /// Compare a field within an absolute tolerance instead of exactly: FAMILY.FIELD=VALUE without
        /// array indices, e.g. world.robots.x_mm=0.01 (a name covers what is below it). Repeatable.
        #[arg(long = "tolerance", value_name = "FIELD=VALUE")]
        tolerances: Vec<String>,
        /// Change the pipeline configuration read from each log before the re-run, e.g.
        /// ai.hysteresis=0.1 (the value is JSON): what a change would do to stored matches. Repeatable.
        #[arg(long = "set", value_name = "FIELD=VALUE")]
        set: Vec<String>,
        /// Write the inputs, the truth and the new outputs to this log (one LOG only).
        #[arg(long, value_name = "NEW.mcap")]
        write: Option<PathBuf>,
        /// Play each log's match again from its metadata with this build, put the new log in its
        /// place, and say what changed (for the commit message).
        #[arg(long, conflicts_with_all = ["write", "set", "tolerances"])]
        bless: bool,
        /// Print the reports as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Draw one HTML page over stored matches: score, possession, behaviours, vision and loop latency,
    /// detections per camera, tracking error against the truth, radio rate and losses.
    Report {
        /// The logs (one section each, read in parallel).
        #[arg(required = true)]
        logs: Vec<PathBuf>,
        /// The folder to write index.html and its SVG plots to (made if missing).
        #[arg(long, short)]
        out: PathBuf,
        /// Print what was written as JSON.
        #[arg(long)]
        json: bool,
    },
    /// The colour calibration window: sample the camera image, draw label regions on the hue × value
    /// plane per saturation slice, watch vision's live preview, save the calibration file.
    Calibrate {
        /// A PNG of a camera frame (e.g. from `wingers sim render`).
        #[arg(long, required_unless_present = "log", conflicts_with = "log")]
        image: Option<PathBuf>,
        /// A log with camera frames (a rendered match).
        #[arg(long)]
        log: Option<PathBuf>,
        /// Which camera: of the log, or of the preset, that took the image.
        #[arg(long, default_value_t = 0)]
        camera: u8,
        /// The log's frame at or after this log time (e.g. 1.2s).
        #[arg(long, value_parser = parse_time, default_value = "0s")]
        time: TimeNs,
        /// The field preset whose camera took the image: small-2005, div-b or a .toml file (a log names its own).
        #[arg(long, default_value = "small-2005")]
        preset: String,
        /// The calibration file: edited if it exists, else started empty (or from the log's); Save writes it.
        #[arg(long, default_value = "calibration.toml")]
        calibration: PathBuf,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum, PartialEq)]
enum VisionMode {
    /// Detections with realistic noise, misses and delay; no frames (fast).
    Detections,
    /// Rendered camera frames (and no detections: vision makes those).
    Rendered,
}

/// A team colour on the command line.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq)]
enum TeamColour {
    /// Blue centre markers.
    Blue,
    /// Yellow centre markers.
    Yellow,
}

/// Who plays a team in a simulated match.
#[derive(Debug, Clone, Copy, PartialEq)]
enum TeamArg {
    /// Our pipeline.
    Wingers,
    /// A built-in team of the simulator.
    Builtin(recorder::sim::OpponentStyle),
}

impl std::str::FromStr for TeamArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "wingers" {
            return Ok(TeamArg::Wingers);
        }
        s.parse().map(TeamArg::Builtin).map_err(|e| format!("{e}, or wingers for our own team"))
    }
}

impl std::fmt::Display for TeamArg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TeamArg::Wingers => f.write_str("wingers"),
            TeamArg::Builtin(style) => write!(f, "{}", format!("{style:?}").to_lowercase()),
        }
    }
}

#[derive(Subcommand)]
enum SimCommand {
    /// Render what a camera sees at a moment of a simulated match, as a PNG.
    Render {
        /// Field preset: small-2005, div-b, or a preset .toml file.
        #[arg(long, default_value = "small-2005")]
        preset: String,
        /// Lighting: uniform, gradient, shadows, lights-off, dim, warm.
        #[arg(long, default_value = "uniform")]
        scenario: recorder::sim::LightScenario,
        /// Match time of the frame.
        #[arg(long, value_parser = parse_time, default_value = "10s")]
        time: TimeNs,
        /// Which camera.
        #[arg(long, default_value_t = 0)]
        camera: u8,
        /// Seed of the match.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The PNG to write.
        #[arg(long, short)]
        out: PathBuf,
    },
    /// Play a match as fast as possible (lockstep, deterministic from the seed) and record it.
    Match {
        /// Field preset: small-2005, div-b, or a preset .toml file.
        #[arg(long, default_value = "small-2005")]
        preset: String,
        /// Seed of every random draw.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Stop after this much match time (default: the whole match, two halves).
        #[arg(long, value_parser = parse_time)]
        duration: Option<TimeNs>,
        /// Who plays blue: wingers (our pipeline) or a built-in style (balanced, aggressive, defensive, idle).
        #[arg(long, default_value = "wingers")]
        blue: TeamArg,
        /// Who plays yellow.
        #[arg(long, default_value = "balanced")]
        yellow: TeamArg,
        /// Turn the firmware's stability control off.
        #[arg(long)]
        no_stability: bool,
        /// Record ground truth at every camera frame, not only every command tick.
        #[arg(long)]
        truth_per_frame: bool,
        /// What the cameras deliver.
        #[arg(long, value_enum, default_value_t = VisionMode::Detections)]
        vision: VisionMode,
        /// Lighting of rendered frames.
        #[arg(long, default_value = "uniform")]
        scenario: recorder::sim::LightScenario,
        /// Share of camera frames dropped before delivery (0 to 1).
        #[arg(long, default_value_t = 0.0)]
        frame_drop: f64,
        /// Pace the match to the wall clock instead of running it as fast as possible.
        #[arg(long)]
        realtime: bool,
        /// A policy file (`wingers learn`) for our team; it goes into the log's configuration.
        #[arg(long)]
        policy: Option<PathBuf>,
        /// Update the policy's success rates from the match as it is played.
        #[arg(long)]
        online: bool,
        /// Try every split between attack and defence and both plays: arms with little or no experience
        /// draw their success rate from the prior (training matches for `wingers learn`).
        #[arg(long)]
        explore: bool,
        /// The log to write.
        #[arg(long, short)]
        out: PathBuf,
        /// The viewer as well: spawn, connect[=URL], save=FILE.rrd, off, or auto (see `wingers play`).
        #[arg(long, default_value = "off", value_name = "TARGET")]
        rerun: recorder::viz::RerunTarget,
        /// Print the result as JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum EvalCommand {
    /// Our team against the simulator's built-in team over many detection-level matches, in parallel.
    Match {
        /// Field preset: small-2005, div-b, or a preset .toml file.
        #[arg(long, default_value = "div-b")]
        preset: String,
        /// Matches to play (seeds 1000, 1001, ...).
        #[arg(long, default_value_t = 20)]
        matches: u64,
        /// First seed.
        #[arg(long, default_value_t = 1000)]
        first_seed: u64,
        /// The opponent's style: balanced, aggressive, defensive or idle; with --policy or --curve a comma
        /// separated list, each played in turn.
        #[arg(long, default_value = "balanced", value_delimiter = ',')]
        opponent: Vec<recorder::sim::OpponentStyle>,
        /// Match length (default: the preset's two halves).
        #[arg(long, value_parser = parse_time)]
        duration: Option<TimeNs>,
        /// Behaviours to switch off, comma separated (goalie, passing_game, defence, marking).
        #[arg(long, value_delimiter = ',')]
        disable: Vec<String>,
        /// A policy file (`wingers learn`): play it and the baseline on the same seeds, per style, and compare.
        #[arg(long)]
        policy: Option<PathBuf>,
        /// What the learned side is compared with: none (no policy) or policy (the same policy, no online updates).
        #[arg(long, value_enum, default_value_t = Baseline::None)]
        baseline: Baseline,
        /// The learned side updates its success rates during each match.
        #[arg(long)]
        online: bool,
        /// Write the learning curve (goal difference against training matches per style) as SVG; needs --train.
        #[arg(long, value_name = "FILE.svg", requires = "train")]
        curve: Option<PathBuf>,
        /// The training logs the curve's policies are fitted on (the first N of each opponent).
        #[arg(long, value_name = "LOG", num_args = 1..)]
        train: Vec<PathBuf>,
        /// Training matches per opponent at the curve's points (0: no policy).
        #[arg(long, value_delimiter = ',', default_value = "0,10,25,50,100")]
        curve_points: Vec<usize>,
        /// Print the result as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Camera calibration from rendered frames of dots, against the true (knocked-off) camera.
    Calibration {
        /// Field preset.
        #[arg(long, default_value = "small-2005")]
        preset: String,
        /// Seed of the knock.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Vision against ground truth: rendered frames per lighting scenario, both blob finders.
    Vision {
        /// Field preset.
        #[arg(long, default_value = "small-2005")]
        preset: String,
        /// A lighting scenario, or `all`.
        #[arg(long, default_value = "all")]
        scenario: String,
        /// Frames per scenario (spread over the cameras).
        #[arg(long, default_value_t = 200)]
        frames: u32,
        /// Colour calibration: `auto` (voted from the simulator's truth), `default`
        /// (hand-drawn boxes for even light), or a calibration .toml file.
        #[arg(long, default_value = "auto")]
        calibration: String,
        /// Seed of the match.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// The world model (tracking and prediction) over simulated matches against ground truth.
    Tracking {
        /// Field preset.
        #[arg(long, default_value = "small-2005")]
        preset: String,
        /// Simulated seconds per match.
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
        /// Matches (seeds 0..N).
        #[arg(long, default_value_t = 2)]
        seeds: u64,
        /// Shift each camera's detections by this much in a seeded direction (a calibration residual), mm.
        #[arg(long, default_value_t = 0.0)]
        camera_offset_mm: f64,
        /// A TOML file of pipeline settings laid over the defaults, as `sim match --config` takes (its
        /// `[world]` part, e.g. `[world.tracking]` `robot_quiet_accel_sigma_mm_per_s2 = 50.0`).
        #[arg(long, value_name = "FILE.toml")]
        config: Option<PathBuf>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Heading and path drift of robots driving straight, stability control on and off.
    Drift {
        /// Field preset.
        #[arg(long, default_value = "div-b")]
        preset: String,
        /// Seeds (each gives the wheels another imbalance).
        #[arg(long, default_value_t = 10)]
        seeds: u64,
        /// Speed, mm/s.
        #[arg(long, default_value_t = 1500.0)]
        speed: f64,
        /// Seconds driven.
        #[arg(long, default_value_t = 2.0)]
        seconds: f64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum LogCommand {
    /// Topics, schemas, message counts and rates, duration, size, compression and damage.
    Info {
        /// The log.
        log: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Rewrite a truncated or damaged log into a complete, indexed one, keeping every intact chunk.
    Recover {
        /// The damaged log.
        input: PathBuf,
        /// Where to write the repaired log (must differ from the input).
        output: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Write one topic as JSON lines or CSV (for example `/world` positions, one row per robot).
    Export {
        /// The log.
        log: PathBuf,
        /// The topic, for example `/world` or `/camera/0/detections`.
        #[arg(long)]
        topic: String,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Jsonl)]
        format: Format,
        /// Write here instead of standard output.
        #[arg(long, short)]
        out: Option<PathBuf>,
        /// CSV: the list field that becomes one row per element (default `robots`).
        #[arg(long)]
        rows: Option<String>,
        /// Only messages from this log time on (for example `12.5s`).
        #[arg(long, value_parser = parse_time)]
        from: Option<TimeNs>,
        /// Only messages before this log time.
        #[arg(long, value_parser = parse_time)]
        to: Option<TimeNs>,
    },
    /// Write a synthetic match-rate stream (every topic, rendered-looking frames) to a log.
    Sample {
        /// The log to write.
        #[arg(long, short)]
        out: PathBuf,
        /// Length of the stream (for example `2s`, `500ms`, `1h`).
        #[arg(long, value_parser = parse_time, default_value = "1s")]
        duration: TimeNs,
        /// Frame width in pixels.
        #[arg(long, default_value_t = 640)]
        width: u32,
        /// Frame height in pixels.
        #[arg(long, default_value_t = 480)]
        height: u32,
        /// Cameras.
        #[arg(long, default_value_t = 2)]
        cameras: u8,
        /// Seed of the synthetic noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Pace the stream to the wall clock instead of writing as fast as possible.
        #[arg(long)]
        realtime: bool,
        /// Also write a JSON manifest of what was written (counts, first and last message per topic).
        #[arg(long)]
        manifest: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Vision per frame, one thread, at 640x480 and 1920x1080, against an OpenCV baseline in the same run.
    Vision {
        /// Field preset.
        #[arg(long, default_value = "small-2005")]
        preset: String,
        /// Frames at 640x480 (a quarter as many at 1920x1080).
        #[arg(long, default_value_t = 200)]
        frames: usize,
        /// The Python with opencv-python-headless for the baseline.
        #[arg(long, default_value = "python3")]
        python: String,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Simulator speed: physics against real time, and a whole detection-level match.
    Sim {
        /// Field preset.
        #[arg(long, default_value = "div-b")]
        preset: String,
        /// Simulated seconds of physics to time.
        #[arg(long, default_value_t = 60.0)]
        physics_seconds: f64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// ERRT and plain RRT among 11 moving robots, against the visibility-graph optimum.
    Planner {
        /// Random scenes.
        #[arg(long, default_value_t = 10_000)]
        scenarios: u32,
        /// Seed of the scenes and planners.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// The per-stage budget of the live control path (vision, tracking, world, behaviours, planning,
    /// radio) on a simulated match with rendered cameras.
    Pipeline {
        /// Field preset (small-2005: two cameras at 640x480, 60 fps).
        #[arg(long, default_value = "small-2005")]
        preset: String,
        /// Match time to play.
        #[arg(long, value_parser = parse_time, default_value = "10s")]
        duration: TimeNs,
        /// Lighting of the rendered frames.
        #[arg(long, default_value = "uniform")]
        scenario: recorder::sim::LightScenario,
        /// Seed of the match.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// `wingers check` speed: each log re-run several times in turn, match seconds per wall second.
    Check {
        /// Logs of our pipeline (detection-level or with frames).
        #[arg(required = true)]
        logs: Vec<PathBuf>,
        /// Runs of each log (the median is reported).
        #[arg(long, default_value_t = 5)]
        runs: u32,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Throughput of the log writer against the bare mcap writer and a plain file.
    Recorder {
        /// Seconds of match per run.
        #[arg(long, default_value_t = 4)]
        seconds: u32,
        /// Runs of each writer (medians are reported).
        #[arg(long, default_value_t = 5)]
        repetitions: u32,
        /// zstd level (negative levels trade ratio for speed).
        #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
        zstd_level: i32,
        /// Threads compressing chunks (zstd threads for the bare mcap writer).
        #[arg(long, default_value_t = 2)]
        compression_threads: usize,
        /// Target uncompressed chunk size in KiB.
        #[arg(long, default_value_t = 1024)]
        chunk_kib: u64,
        /// Directory for the files written (default: the system temporary directory).
        #[arg(long)]
        dir: Option<PathBuf>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum Format {
    Jsonl,
    Csv,
}

/// Parses `1.5s`, `250ms`, `2m`, `1h` or plain seconds.
fn parse_time(text: &str) -> Result<TimeNs, String> {
    let t = text.trim();
    let (number, scale) = if let Some(n) = t.strip_suffix("ms") {
        (n, 1e6)
    } else if let Some(n) = t.strip_suffix("us") {
        (n, 1e3)
    } else if let Some(n) = t.strip_suffix("ns") {
        (n, 1.0)
    } else if let Some(n) = t.strip_suffix('s') {
        (n, 1e9)
    } else if let Some(n) = t.strip_suffix('m') {
        (n, 60e9)
    } else if let Some(n) = t.strip_suffix('h') {
        (n, 3600e9)
    } else {
        (t, 1e9)
    };
    let value: f64 =
        number.trim().parse().map_err(|_| format!("{text:?} is not a time; write it like 2s, 250ms, 1.5m or 1h"))?;
    if !value.is_finite() || value < 0.0 {
        return Err(format!("{text:?} must be a non-negative time"));
    }
    Ok(TimeNs((value * scale).round() as i64))
}

fn progress(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {percent}% {elapsed}/{eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(what.to_owned());
    bar
}

/// `logs/local/play-YYYYmmdd-HHMMSS.mcap`, in UTC.
fn default_play_log() -> PathBuf {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (days, rest) = ((secs / 86_400) as i64, secs % 86_400);
    // Days since 1970-01-01 to a civil date (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    let (h, m, s) = (rest / 3600, rest / 60 % 60, rest % 60);
    PathBuf::from(format!("logs/local/play-{year:04}{month:02}{day:02}-{h:02}{m:02}{s:02}.mcap"))
}

/// Tells where the viewer stream went and, for a file, how to open it.
fn say_where_the_viewer_went(target: &recorder::viz::RerunTarget) {
    match target {
        recorder::viz::RerunTarget::Save(file) => {
            eprintln!("viewer stream saved to {}: open it with `rerun {}`", file.display(), file.display())
        }
        recorder::viz::RerunTarget::Off => {}
        other => eprintln!("viewer stream sent ({other})"),
    }
}

/// The viewer for a run that writes `log`, named after it; `None` when off.
fn open_viewer(
    target: &recorder::viz::RerunTarget,
    log: &std::path::Path,
    meta: &recorder::LogMeta,
) -> Result<Option<recorder::viz::Viz>> {
    let name = log.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "match".into());
    Ok(recorder::viz::Viz::open(target, &name, recorder::viz::VizSetup::from_meta(meta))?)
}

fn meta(seed: u64) -> recorder::LogMeta {
    let mut meta = recorder::LogMeta::new(env!("CARGO_PKG_VERSION"), env!("WINGERS_GIT_COMMIT"), seed);
    meta.extra.insert("command".into(), std::env::args().collect::<Vec<_>>().join(" "));
    meta
}

/// What `eval match --policy` compares the learned side with.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq)]
enum Baseline {
    /// No policy: the team as it plays without learning.
    None,
    /// The same policy without online updates.
    Policy,
}

/// The policy of `--policy FILE` (and `--online`, `--explore`) against `opponent`; `None` when none is given.
fn policy_arg(
    path: Option<&std::path::Path>,
    online: bool,
    explore: bool,
    opponent: recorder::sim::OpponentStyle,
) -> Result<Option<pipeline::ai::Policy>> {
    let mut policy = match path {
        Some(p) => {
            let file = analyzer::learn::PolicyFile::read(p)?;
            let mut policy = file.policy_for(Some(&analyzer::learn::eval::style_name(opponent)));
            policy.source = format!("{}: {}", p.display(), policy.source);
            policy
        }
        None if online || explore => pipeline::ai::Policy::default(),
        None => return Ok(None),
    };
    policy.online = online;
    policy.explore = explore;
    Ok(Some(policy))
}

/// `wingers learn`.
fn learn(logs: &[PathBuf], out: &std::path::Path, gain: f64, prior_cap: f64, json: bool) -> Result<ExitCode> {
    let usable = gain.is_finite() && gain >= 0.0 && prior_cap.is_finite() && prior_cap > 0.0;
    if !usable {
        bail!("--gain must be zero or more and --prior-cap more than zero");
    }
    let options = analyzer::learn::LearnOptions { gain, prior_cap, ..analyzer::learn::LearnOptions::default() };
    let bar = progress(logs.len() as u64, "reading logs");
    let file =
        analyzer::learn::learn(logs, &options, env!("CARGO_PKG_VERSION"), env!("WINGERS_GIT_COMMIT"), &|done, _| {
            bar.set_position(done as u64)
        })?;
    bar.finish_and_clear();
    file.write(out)?;
    let epochs: usize = file.sources.iter().map(|s| s.epochs).sum();
    if json {
        let tables: std::collections::BTreeMap<&String, usize> =
            file.tables.iter().map(|(k, v)| (k, v.len())).collect();
        let summary = serde_json::json!({"out": out.display().to_string(), "logs": file.sources.len(), "epochs": epochs, "arms_per_table": tables});
        println!("{}", serde_json::to_string_pretty(&summary)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("{}: {} logs, {epochs} decision epochs", out.display(), file.sources.len());
    for (name, arms) in &file.tables {
        println!("  {name}: {} arms and situations; the most tried:", arms.len());
        let mut most: Vec<_> = arms.iter().collect();
        most.sort_by(|a, b| b.1.epochs.cmp(&a.1.epochs).then(a.0.cmp(b.0)));
        for (key, s) in most.iter().take(6) {
            println!(
                "    {key:<40} {:>6} epochs  success {:.3} (95 % CI {:.3}–{:.3})",
                s.epochs, s.mean, s.ci95.0, s.ci95.1
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `wingers eval match --policy ... | --online | --curve ...`.
fn eval_policy(
    grid: &analyzer::learn::eval::Grid,
    policy: Option<&std::path::Path>,
    baseline: Baseline,
    online: bool,
    curve: Option<(PathBuf, Vec<PathBuf>, Vec<usize>)>,
    json: bool,
) -> Result<ExitCode> {
    use analyzer::learn::eval::{Variant, evaluate, learning_curve};
    let mut report = serde_json::Map::new();
    if policy.is_some() || online {
        let sides = |online: bool| -> Result<Vec<Option<pipeline::ai::Policy>>> {
            grid.styles.iter().map(|s| policy_arg(policy, online, false, *s)).collect()
        };
        let learned = Variant { name: "learned".into(), policies: sides(online)? };
        let base = match baseline {
            Baseline::None => Variant { name: "baseline".into(), policies: vec![None; grid.styles.len()] },
            Baseline::Policy => Variant { name: "baseline".into(), policies: sides(false)? },
        };
        let bar = progress((2 * grid.styles.len() * grid.seeds.len()) as u64, "matches");
        let comparisons = evaluate(grid, &learned, &base, &|done, _| bar.set_position(done as u64))?;
        bar.finish_and_clear();
        if !json {
            let what = match (policy, online) {
                (Some(p), true) => format!("{} with online updates", p.display()),
                (Some(p), false) => p.display().to_string(),
                (None, _) => "online updates from no prior".into(),
            };
            println!("learned: {what}; baseline: {baseline:?} (seeds {}.., {})", grid.seeds[0], grid.preset.name);
            for c in &comparisons {
                print!("{c}");
            }
        }
        report.insert("comparisons".into(), serde_json::to_value(&comparisons)?);
    }
    if let Some((svg, train, points)) = curve {
        let options = analyzer::learn::LearnOptions::default();
        let bar = progress(train.len() as u64, "reading training logs");
        let experience =
            analyzer::learn::read_experience(&train, &options.credit, &|done, _| bar.set_position(done as u64))?;
        bar.finish_and_clear();
        let bar = progress((points.len() * grid.styles.len() * grid.seeds.len()) as u64, "curve matches");
        let curve =
            learning_curve(grid, &experience, &options, &points, online, &|done, _| bar.set_position(done as u64))?;
        bar.finish_and_clear();
        analyzer::learn::eval::curve_svg(&curve, &svg)?;
        if !json {
            println!("learning curve ({} held-out seeds per point) written to {}:", grid.seeds.len(), svg.display());
            for p in &curve {
                println!(
                    "  {:>4} training matches, vs {:<10} goal difference {:+.2} (95 % CI {:+.2} to {:+.2}), win rate {:.1} %",
                    p.training_matches,
                    p.opponent,
                    p.goal_difference_mean,
                    p.goal_difference_ci95.0,
                    p.goal_difference_ci95.1,
                    100.0 * p.win_rate
                );
            }
        }
        report.insert("curve".into(), serde_json::to_value(&curve)?);
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(ExitCode::SUCCESS)
}

/// `wingers check`: 0 when every checked log is identical, 1 when one differs, 2 when one could not be checked.
fn check(
    logs: &[PathBuf],
    tolerances: &[String],
    set: &[String],
    write: Option<PathBuf>,
    bless: bool,
    json: bool,
) -> Result<ExitCode> {
    use rayon::prelude::*;
    // Unusable options exit 2, as clap's own argument errors do; 1 is kept for "differs".
    let usage = |e: String| {
        eprintln!("error: {e}");
        Ok(ExitCode::from(2))
    };
    if write.is_some() && logs.len() != 1 {
        return usage(format!("--write takes one LOG, not {}: check the others without it", logs.len()));
    }
    let tolerances = match analyzer::Tolerances::parse(tolerances) {
        Ok(t) => t,
        Err(e) => return usage(e.to_string()),
    };
    let config_edits = match set.iter().map(|t| analyzer::parse_config_edit(t)).collect::<Result<_, _>>() {
        Ok(edits) => edits,
        Err(e) => return usage(e.to_string()),
    };
    let options = analyzer::CheckOptions { tolerances, config_edits, write };
    // The bar counts match milliseconds over all logs; a log that cannot be read counts nothing here
    // and reports its error below.
    let total_ms: i64 =
        logs.iter().filter_map(|p| analyzer::log_span_ns(p).ok()).map(|(s, e)| (e - s) / 1_000_000).sum();
    let bar = progress(total_ms.max(0) as u64, if bless { "re-recording" } else { "checking" });
    let step = |ns: i64| bar.inc((ns / 1_000_000).max(0) as u64);
    let name = |p: &PathBuf| p.display().to_string();
    let mut failed = false;
    let mut differs = false;
    let mut checked = 0;
    let mut out = Vec::new();
    if bless {
        let (version, commit) = (env!("CARGO_PKG_VERSION"), env!("WINGERS_GIT_COMMIT"));
        let results: Vec<_> = logs.par_iter().map(|p| analyzer::bless_log(p, version, commit, &step)).collect();
        bar.finish_and_clear();
        for (path, result) in logs.iter().zip(results) {
            match result {
                Ok(report) => {
                    out.push(serde_json::to_value(&report)?);
                    if !json {
                        print!("{report}");
                    }
                }
                Err(e) => {
                    failed = true;
                    out.push(serde_json::json!({ "log": name(path), "error": e.to_string() }));
                    eprintln!("error: {e}");
                }
            }
        }
    } else {
        let results: Vec<_> = logs.par_iter().map(|p| analyzer::check_log(p, &options, &step)).collect();
        bar.finish_and_clear();
        for (path, result) in logs.iter().zip(results) {
            match result {
                Ok(report) => {
                    if report.skipped.is_none() {
                        checked += 1;
                        differs |= !report.identical();
                    }
                    out.push(serde_json::to_value(&report)?);
                    if !json {
                        print!("{report}");
                    }
                }
                Err(e) => {
                    failed = true;
                    out.push(serde_json::json!({ "log": name(path), "error": e.to_string() }));
                    eprintln!("error: {e}");
                }
            }
        }
        if checked == 0 && !failed {
            eprintln!("error: none of the {} logs was played by our pipeline, so nothing was checked", logs.len());
            failed = true;
        }
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(if failed {
        ExitCode::from(2)
    } else if differs {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

fn main() -> ExitCode {
    quiet_on_a_closed_pipe();
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", error_text(&e));
            ExitCode::FAILURE
        }
    }
}

/// An error and its causes, each cause once: the library errors already say their cause in their
/// own message, which `{:#}` would print a second time.
fn error_text(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let cause = cause.to_string();
        if !text.contains(&cause) {
            text = format!("{text}: {cause}");
        }
    }
    text
}

/// `wingers … | head` closes our stdout early; printing then fails, which `println!` turns into a
/// panic. A reader that has seen enough is no error: end quietly with the shell's code for SIGPIPE.
fn quiet_on_a_closed_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let text = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if text.contains("failed printing to stdout") && text.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Log(LogCommand::Info { log, json }) => {
            let bar = progress(0, "reading");
            let info = analyzer::log_info(&log, |done, total| {
                bar.set_length(total);
                bar.set_position(done);
            })?;
            bar.finish_and_clear();
            if json {
                println!("{}", serde_json::to_string_pretty(&info)?);
            } else {
                print!("{info}");
            }
        }
        Command::Log(LogCommand::Recover { input, output, json }) => {
            let bar = progress(0, "recovering");
            let report = recorder::recover(&input, &output, |done, total| {
                bar.set_length(total);
                bar.set_position(done);
            })?;
            bar.finish_and_clear();
            for w in &report.warnings {
                eprintln!("warning: {w}");
            }
            if json {
                let value = serde_json::json!({
                    "output": output.display().to_string(),
                    "messages_kept": report.messages(),
                    "messages_by_topic": report.messages_by_topic,
                    "chunks_kept": report.blocks_kept,
                    "chunks_lost": report.blocks_lost,
                    "cut_at_byte": report.cut.as_ref().map(|c| c.offset),
                    "cut_reason": report.cut.as_ref().map(|c| c.reason.clone()),
                    "bytes_lost": report.bytes_lost,
                    "last_log_time_ns": report.last_log_time_ns,
                    "warnings": report.warnings.iter().map(|w| w.to_string()).collect::<Vec<_>>(),
                });
                println!("{}", serde_json::to_string_pretty(&value)?);
            } else {
                println!(
                    "{}: kept {} messages in {} chunks; {} corrupt chunks left out",
                    output.display(),
                    report.messages(),
                    report.blocks_kept,
                    report.blocks_lost
                );
                match &report.cut {
                    Some(cut) => println!(
                        "input cut at byte {} ({}); {} bytes after it dropped",
                        cut.offset, cut.reason, report.bytes_lost
                    ),
                    None => println!("input was complete up to its footer"),
                }
                if let Some(t) = report.last_log_time_ns {
                    println!("last message kept at log time {}", TimeNs::from_mcap_ns(t));
                }
            }
        }
        Command::Log(LogCommand::Export { log, topic, format, out, rows, from, to }) => {
            let options = analyzer::ExportOptions { start_ns: from, end_ns: to, rows_field: rows };
            let format = match format {
                Format::Jsonl => analyzer::ExportFormat::Jsonl,
                Format::Csv => analyzer::ExportFormat::Csv,
            };
            let report = match &out {
                Some(path) => {
                    // Written beside the target and renamed at the end, so a failed
                    // export leaves no half file under the name asked for.
                    let partial = path.with_extension("partial");
                    let file = std::fs::File::create(&partial)
                        .with_context(|| format!("cannot create {}", partial.display()))?;
                    let mut w = std::io::BufWriter::new(file);
                    match analyzer::export(&log, &topic, format, &options, &mut w) {
                        Ok(report) => {
                            drop(w);
                            std::fs::rename(&partial, path).with_context(|| {
                                format!("cannot rename {} to {}", partial.display(), path.display())
                            })?;
                            report
                        }
                        Err(e) => {
                            drop(w);
                            let _ = std::fs::remove_file(&partial);
                            return Err(e.into());
                        }
                    }
                }
                None => {
                    let stdout = std::io::stdout();
                    let mut w = std::io::BufWriter::new(stdout.lock());
                    analyzer::export(&log, &topic, format, &options, &mut w)?
                }
            };
            for w in &report.warnings {
                eprintln!("warning: {w}");
            }
            eprintln!("exported {} messages of {topic} as {} rows", report.messages, report.rows);
        }
        Command::Log(LogCommand::Sample { out, duration, width, height, cameras, seed, realtime, manifest }) => {
            if width == 0 || height == 0 || cameras == 0 {
                bail!("--width, --height and --cameras must be at least 1");
            }
            let spec = recorder::sample::SampleSpec {
                cameras,
                width_px: width,
                height_px: height,
                duration: Some(duration),
                seed,
                ..Default::default()
            };
            let writer = recorder::LogWriter::create(&out, &meta(seed), recorder::WriterOptions::default())?;
            let mut manifest_acc = manifest.as_ref().map(|_| recorder::sample::Manifest::default());
            let bar = progress(duration.0.max(0) as u64 / 1_000_000, "writing");
            let start = std::time::Instant::now();
            for entry in recorder::sample::SampleStream::new(spec) {
                if realtime {
                    let due = std::time::Duration::from_nanos(entry.receive_ns.as_mcap_ns());
                    if let Some(wait) = due.checked_sub(start.elapsed()) {
                        std::thread::sleep(wait);
                    }
                }
                bar.set_position(entry.receive_ns.0.max(0) as u64 / 1_000_000);
                if let Some(m) = manifest_acc.as_mut() {
                    m.add(&entry);
                }
                writer.write(entry)?;
            }
            let report = writer.finish()?;
            bar.finish_and_clear();
            if let (Some(path), Some(m)) = (&manifest, manifest_acc) {
                std::fs::write(path, serde_json::to_vec_pretty(&m)?)
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
            println!(
                "{}: {} messages ({} camera frames, {:.1} MB of pixels), {:.2} MB on disk",
                out.display(),
                report.messages(),
                report.messages_by_topic.iter().filter(|(t, _)| t.ends_with("/image")).map(|(_, n)| n).sum::<u64>(),
                report.frame_bytes as f64 / 1e6,
                report.file_bytes as f64 / 1e6
            );
        }
        Command::Bench(BenchCommand::Recorder {
            seconds,
            repetitions,
            zstd_level,
            compression_threads,
            chunk_kib,
            dir,
            json,
        }) => {
            if seconds == 0 || repetitions == 0 {
                bail!("--seconds and --repetitions must be at least 1");
            }
            let dir = dir.unwrap_or_else(std::env::temp_dir);
            let spec = recorder::bench::RecorderBenchSpec {
                seconds,
                repetitions,
                writer: recorder::WriterOptions {
                    zstd_level,
                    compression_workers: compression_threads,
                    chunk_bytes: chunk_kib << 10,
                    ..Default::default()
                },
                ..Default::default()
            };
            let bar = progress(u64::from(repetitions) * 3, "benchmarking");
            let report = recorder::bench::bench_recorder(&spec, &dir, |done, total| {
                bar.set_length(total);
                bar.set_position(done);
            })?;
            bar.finish_and_clear();
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{report}");
            }
        }
        Command::Sim(SimCommand::Match {
            preset,
            seed,
            duration,
            blue,
            yellow,
            no_stability,
            truth_per_frame,
            vision,
            scenario,
            frame_drop,
            realtime,
            policy,
            online,
            explore,
            out,
            rerun,
            json,
        }) => {
            use recorder::play::{Match, MatchSetup};
            use recorder::sim::{OpponentStyle, Preset, TeamControl};
            if !(0.0..=1.0).contains(&frame_drop) {
                bail!("--frame-drop {frame_drop}: give a share from 0 to 1");
            }
            let preset = Preset::load(&preset)?;
            let (our_team, opponent) = match (blue, yellow) {
                (TeamArg::Wingers, TeamArg::Wingers) => {
                    bail!("--blue and --yellow are both wingers: one team is ours, the other a built-in style")
                }
                (TeamArg::Wingers, TeamArg::Builtin(style)) => (Some(Team::Blue), style),
                (TeamArg::Builtin(style), TeamArg::Wingers) => (Some(Team::Yellow), style),
                (TeamArg::Builtin(_), TeamArg::Builtin(_)) => (None, OpponentStyle::Balanced),
            };
            let mut setup = MatchSetup::new(preset.clone(), seed, our_team.unwrap_or(Team::Blue), opponent);
            setup.our_team = our_team;
            let control = |t: TeamArg| match t {
                TeamArg::Wingers => TeamControl::External,
                TeamArg::Builtin(style) => TeamControl::Builtin(style),
            };
            setup.sim.blue = control(blue);
            setup.sim.yellow = control(yellow);
            setup.sim.stability = !no_stability;
            setup.sim.truth_per_frame = truth_per_frame;
            setup.sim.frame_drop = frame_drop;
            if our_team.is_some()
                && let Some(p) = policy_arg(policy.as_deref(), online, explore, opponent)?
            {
                setup.pipeline.ai.policy = p;
            }
            if vision == VisionMode::Rendered {
                setup.sim.vision = None;
                setup.sim.frames = Some(scenario);
            }
            let mut meta = meta(seed);
            meta.config_toml = toml::to_string(&preset).context("cannot write the preset as TOML")?;
            meta.extra.insert("blue".into(), blue.to_string());
            meta.extra.insert("yellow".into(), yellow.to_string());
            meta.extra.insert("vision".into(), format!("{vision:?}").to_lowercase());
            // What `wingers check --bless` needs to play the same match again.
            meta.extra.insert("scenario".into(), scenario.name().into());
            meta.extra.insert("stability".into(), (!no_stability).to_string());
            meta.extra.insert("truth_per_frame".into(), truth_per_frame.to_string());
            meta.extra.insert("frame_drop".into(), frame_drop.to_string());
            if let Some(d) = duration {
                meta.extra.insert("duration_ns".into(), d.0.to_string());
            }
            if vision == VisionMode::Rendered && our_team.is_some() {
                // The calibration the pipeline's vision starts from, so check rebuilds it from the log alone.
                let calibration = recorder::play::match_calibration(&preset, seed);
                meta.calibration_toml =
                    toml::to_string(&calibration).context("cannot write the calibration as TOML")?;
            }
            if let Some(team) = our_team {
                // Everything a re-run of the pipeline needs beyond the recorded inputs.
                meta.extra.insert("our_team".into(), format!("{team:?}").to_lowercase());
                meta.extra.insert(
                    "pipeline_config".into(),
                    serde_json::to_string(&setup.pipeline).context("cannot write the pipeline configuration")?,
                );
            }
            let writer = recorder::LogWriter::create(&out, &meta, recorder::WriterOptions::default())?;
            let rerun = rerun.resolve(&out);
            let mut viewer = open_viewer(&rerun, &out, &meta)?;
            let mut game = Match::new(setup)?;
            let total_s = duration.map(|d| d.as_secs_f64()).unwrap_or(2.0 * preset.half_duration_s + 5.0);
            let bar = progress(total_s as u64, "simulating");
            let until = duration.unwrap_or(TimeNs::from_secs(1_000_000));
            let wall_start = std::time::Instant::now();
            // Lockstep runs a second of match per batch; real time paces every 10 ms.
            let batch_len = if realtime { TimeNs::from_millis(10) } else { TimeNs::from_secs(1) };
            let mut sink = |entry: recorder::LogEntry| -> Result<(), recorder::RecorderError> {
                if let Some(viz) = viewer.as_mut() {
                    viz.log(&entry)?;
                }
                writer.write(entry)
            };
            while game.now() < until && !game.finished() {
                let next = (game.now() + batch_len).min(until);
                game.run_until(next, &mut sink)?;
                if realtime {
                    let due = std::time::Duration::from_nanos(game.now().as_mcap_ns());
                    if let Some(wait) = due.checked_sub(wall_start.elapsed()) {
                        std::thread::sleep(wait);
                    }
                }
                bar.set_position(game.now().as_secs_f64() as u64);
            }
            let report = writer.finish()?;
            if let Some(viz) = viewer {
                viz.finish()?;
                say_where_the_viewer_went(&rerun);
            }
            bar.finish_and_clear();
            let r = game.result();
            let result = serde_json::json!({
                "log": out.display().to_string(),
                "match_time_s": r.match_time_s,
                "score_blue": r.score_blue,
                "score_yellow": r.score_yellow,
                "messages": report.messages(),
                "ticks": r.ticks,
                "radio_sent": r.radio_sent,
                "radio_lost": r.radio_lost,
                "violations": r.violations,
            });
            if json {
                println!("{}", serde_json::to_string_pretty(&result)?);
            } else {
                println!(
                    "{}: {:.1} s of match, blue ({blue}) {} : {} yellow ({yellow}), {} messages recorded",
                    out.display(),
                    r.match_time_s,
                    r.score_blue,
                    r.score_yellow,
                    report.messages()
                );
            }
        }
        Command::Play {
            preset,
            opponent,
            team,
            vision,
            scenario,
            frame_drop,
            duration,
            fast,
            seed,
            radio,
            out,
            log_queue,
            policy,
            online,
            rerun,
            cameras,
            calibration,
            force_start,
            config,
            json,
        } => {
            if !cameras.is_empty() && fast {
                bail!("--fast plays lockstep in the simulator; real cameras play in real time (leave out --fast)");
            }
            if !(0.0..=1.0).contains(&frame_drop) {
                bail!("--frame-drop {frame_drop}: give a share from 0 to 1");
            }
            if fast && radio != recorder::radio::RadioTarget::Sim {
                bail!(
                    "--fast plays lockstep against the simulated robots; a serial radio needs real time (leave out --fast)"
                );
            }
            let preset = recorder::sim::Preset::load(&preset)?;
            let team = match team {
                TeamColour::Blue => Team::Blue,
                TeamColour::Yellow => Team::Yellow,
            };
            let mut game = recorder::play::MatchSetup::new(preset, seed, team, opponent);
            if let Some(p) = policy_arg(policy.as_deref(), online, false, opponent)? {
                game.pipeline.ai.policy = p;
            }
            game.sim.frame_drop = frame_drop;
            if let Some(file) = &config {
                game.pipeline = recorder::play::overlay_config(&game.pipeline, file)?;
            }
            if vision == VisionMode::Rendered || !cameras.is_empty() {
                game.sim.vision = None;
                game.sim.frames = Some(scenario);
            }
            let mut setup = recorder::live::LiveSetup::new(game, duration, radio);
            if let Some(file) = &calibration {
                setup.calibration = Some(recorder::calibration::load(file)?);
            } else if !cameras.is_empty() {
                bail!(
                    "real cameras need a colour calibration: give --calibration FILE (made with `wingers calibrate`)"
                );
            }
            setup.cameras = cameras.iter().map(ToString::to_string).collect();
            // Opened before the log is made, so a camera that is not there costs no empty log.
            let sources = cameras.iter().map(recorder::camera::open_source).collect::<Result<Vec<_>, _>>()?;
            let out = out.unwrap_or_else(default_play_log);
            let meta = setup.meta(meta(seed), !fast)?;
            let options = recorder::WriterOptions { queue_depth: log_queue, ..recorder::WriterOptions::default() };
            let writer = recorder::LogWriter::create(&out, &meta, options)?;
            let rerun = rerun.resolve(&out);
            let mut viewer = open_viewer(&rerun, &out, &meta)?;
            let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
            let on_ctrl_c = std::sync::Arc::clone(&stop);
            ctrlc::set_handler(move || on_ctrl_c.store(true, std::sync::atomic::Ordering::Relaxed))
                .context("cannot install the Ctrl-C handler")?;
            let summary = if fast {
                let total_s = duration.map(|d| d.as_secs_f64()).unwrap_or(2.0 * setup.game.sim.preset.half_duration_s);
                let bar = progress(total_s as u64, "playing");
                let summary = recorder::live::play_lockstep(&setup, writer, viewer.as_mut(), &stop, &mut |t| {
                    bar.set_position(t.as_secs_f64() as u64)
                })?;
                if let Some(viz) = viewer
                    && let Err(e) = viz.finish()
                {
                    eprintln!("viewer: {e}");
                }
                bar.finish_and_clear();
                summary
            } else {
                use std::io::{IsTerminal, Write};
                let terminal = std::io::stderr().is_terminal();
                let mut sinks: Vec<Box<dyn recorder::live::LiveSink>> = Vec::new();
                if let Some(viz) = viewer {
                    // A second of entries may wait for the viewer; beyond that they are dropped and counted.
                    sinks.push(Box::new(recorder::viz::VizSink::start(viz, 2048)?));
                }
                let options = recorder::live::LiveOptions {
                    stop,
                    sinks,
                    cameras: sources,
                    start_command: force_start.then_some(pipeline::RefereeCommand::ForceStart),
                    ..recorder::live::LiveOptions::default()
                };
                let summary = recorder::live::play_live(&setup, writer, options, &mut |status| {
                    if terminal {
                        eprint!("\r\x1b[2K{status}");
                        let _ = std::io::stderr().flush();
                    }
                })?;
                if terminal {
                    eprint!("\r\x1b[2K");
                }
                summary
            };
            if json {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                print!("{summary}");
            }
            say_where_the_viewer_went(&rerun);
            if let Some(e) = &summary.log_error {
                bail!("the match was played but its log is incomplete: {e}");
            }
        }
        Command::Replay { log, rerun, from, to, speed, max, topics, beside, json } => {
            let options =
                analyzer::ReplayOptions { from_ns: from, to_ns: to, speed: (!max).then_some(speed), topics, beside };
            let report = analyzer::replay(&log, &rerun, &options)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                println!(
                    "{}: {} entries ({} from beside) over {:.1} s of match in {:.1} s to {}",
                    report.log,
                    report.entries,
                    report.beside_entries,
                    report.match_time_s,
                    report.wall_s,
                    report.target
                );
                for w in &report.warnings {
                    println!("  warning: {w}");
                }
            }
        }
        Command::Calibrate { image, log, camera, time, preset, calibration } => {
            let options = calibrate::Options { image, log, camera_id: camera, time, preset, calibration };
            calibrate::run_window(calibrate::open(&options)?)?;
        }
        Command::Learn { logs, out, gain, prior_cap, json } => return learn(&logs, &out, gain, prior_cap, json),
        Command::Check { logs, tolerances, set, write, bless, json } => {
            return check(&logs, &tolerances, &set, write, bless, json);
        }
        Command::Report { logs, out, json } => {
            let total_bytes: u64 = logs.iter().filter_map(|p| std::fs::metadata(p).ok()).map(|m| m.len()).sum();
            let bar = progress(total_bytes, "reading");
            let summary = analyzer::report(&logs, &out, &|bytes| bar.inc(bytes))?;
            bar.finish_and_clear();
            if json {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                print!("{summary}");
            }
        }
        Command::Sim(SimCommand::Render { preset, scenario, time, camera, seed, out }) => {
            use recorder::sim::{Preset, Renderer, SimConfig, Simulation};
            let preset = Preset::load(&preset)?;
            let mut sim = Simulation::new(SimConfig::new(preset.clone(), seed));
            let index = sim
                .cameras()
                .iter()
                .position(|c| c.camera_id == camera)
                .with_context(|| format!("preset {} has no camera {camera}", preset.name))?;
            let mut sink = Vec::new();
            sim.run_until(time, &mut sink);
            let renderer = Renderer::new(&preset, sim.cameras(), scenario, seed);
            let frame = renderer.render(index, 0, sim.now(), &sim.truth());
            recorder::sim::write_png(&frame, &out)?;
            println!(
                "{}: camera {camera} of {} at {:.3} s under {}, {}x{}",
                out.display(),
                preset.name,
                sim.now().as_secs_f64(),
                scenario.name(),
                frame.width_px,
                frame.height_px
            );
        }
        Command::Eval(EvalCommand::Match {
            preset,
            matches,
            first_seed,
            opponent,
            duration,
            disable,
            policy,
            baseline,
            online,
            curve,
            train,
            curve_points,
            json,
        }) => {
            if policy.is_some() || online || curve.is_some() {
                let grid = analyzer::learn::eval::Grid {
                    preset: recorder::sim::Preset::load(&preset)?,
                    styles: opponent,
                    seeds: (first_seed..first_seed + matches).collect(),
                    duration,
                    disabled: disable.into_iter().collect(),
                };
                let curve = curve.map(|c| (c, train, curve_points));
                return eval_policy(&grid, policy.as_deref(), baseline, online, curve, json);
            }
            let [opponent] = opponent[..] else {
                bail!("--opponent: give one style without --policy (with --policy each style is compared in turn)")
            };
            use rayon::prelude::*;
            use recorder::play::{MatchSetup, play_unrecorded, summarise};
            const KNOWN: [&str; 4] = ["goalie", "passing_game", "defence", "marking"];
            if let Some(bad) = disable.iter().find(|d| !KNOWN.contains(&d.as_str())) {
                bail!("--disable {bad}: not a behaviour that can be switched off; choose from {}", KNOWN.join(", "));
            }
            // The preset as given (a name or a file), for the command that plays a match again.
            let preset_arg = preset.clone();
            let preset = recorder::sim::Preset::load(&preset)?;
            let bar = progress(matches, "matches");
            let results: Vec<recorder::play::MatchResult> = (0..matches)
                .into_par_iter()
                .map(|k| {
                    let mut setup = MatchSetup::new(preset.clone(), first_seed + k, Team::Blue, opponent);
                    setup.pipeline.ai.disabled = disable.iter().cloned().collect();
                    let r = play_unrecorded(setup, duration);
                    bar.inc(1);
                    r
                })
                .collect::<Result<_, _>>()?;
            bar.finish_and_clear();
            let summary = summarise(&results);
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&serde_json::json!({"summary": summary, "matches": results}))?
                );
            } else {
                let s = &summary;
                println!(
                    "{} matches against {:?} on {}{}:",
                    s.matches,
                    opponent,
                    preset.name,
                    if disable.is_empty() { String::new() } else { format!(" with {} off", disable.join(", ")) }
                );
                println!(
                    "  won {} drawn {} lost {}: win rate {:.1} % (95 % CI {:.1}–{:.1} %)",
                    s.wins,
                    s.draws,
                    s.losses,
                    100.0 * s.win_rate,
                    100.0 * s.win_rate_ci95.0,
                    100.0 * s.win_rate_ci95.1
                );
                println!(
                    "  goals for {:.2}, against {:.2} per match; difference {:+.2} (95 % CI {:+.2} to {:+.2})",
                    s.goals_for_mean,
                    s.goals_against_mean,
                    s.goal_difference_mean,
                    s.goal_difference_ci95.0,
                    s.goal_difference_ci95.1
                );
                let total: u64 = s.violations.values().sum();
                println!(
                    "  rule violations: {total} {:?}: {:.3} per match (95 % CI {:.3}–{:.3})",
                    s.violations, s.violations_per_match, s.violations_per_match_ci95.0, s.violations_per_match_ci95.1
                );
                let after_shove: u64 = s.violations_after_shove.values().sum();
                println!(
                    "    of them {after_shove} within {} s of a robot of theirs driving into ours {:?}",
                    recorder::play::SHOVED_RECENTLY_S,
                    s.violations_after_shove
                );
                print_violation_events(&results, &preset_arg, opponent, !disable.is_empty());
                println!(
                    "  the other team was called for pushing {} times ({:.3} per match)",
                    s.their_pushing_fouls,
                    s.their_pushing_fouls as f64 / s.matches.max(1) as f64
                );
                if let Some(t) = s.first_shot_median_s {
                    println!("  first kick after {t:.1} s (median)");
                }
            }
        }
        Command::Eval(EvalCommand::Vision { preset, scenario, frames, calibration, seed, json }) => {
            let calibration_name = calibration.clone();
            use recorder::sim::LightScenario;
            let preset = recorder::sim::Preset::load(&preset)?;
            let scenarios: Vec<LightScenario> = if scenario == "all" {
                LightScenario::ALL.to_vec()
            } else {
                vec![scenario.parse().map_err(anyhow::Error::msg)?]
            };
            if frames == 0 {
                bail!("--frames must be at least 1");
            }
            let calibration = match calibration.as_str() {
                // Voted on other moments of another match than the one evaluated.
                "auto" => recorder::sim::auto_calibration(&preset, &recorder::sim::LightScenario::ALL, 6, seed + 1000),
                "default" => pipeline::vision::ColourCalibration::ssl_default(),
                path => recorder::calibration::load(std::path::Path::new(path))?,
            };
            let bar = progress(scenarios.len() as u64, "evaluating");
            let mut all = Vec::new();
            for (i, sc) in scenarios.iter().enumerate() {
                all.extend(recorder::sim::eval::vision(&preset, *sc, frames, &calibration, seed)?);
                bar.set_position(i as u64 + 1);
            }
            bar.finish_and_clear();
            if json {
                println!("{}", serde_json::to_string_pretty(&all)?);
            } else {
                println!(
                    "vision on {} rendered frames per scenario ({} preset, {} calibration):",
                    all.first().map(|f| f.frames).unwrap_or(0),
                    preset.name,
                    calibration_name
                );
                println!(
                    "  {:11} {:13} {:>8} {:>8} {:>9} {:>8} {:>9} {:>8} {:>9}",
                    "scenario", "finder", "recall", "id ok", "false/fr", "ball", "pos mm", "p95 mm", "head deg"
                );
                for f in &all {
                    println!(
                        "  {:11} {:13} {:>7.2}% {:>7.2}% {:>9.3} {:>7.2}% {:>9.2} {:>8.2} {:>9.2}",
                        f.scenario,
                        f.mode,
                        100.0 * f.robot_recall,
                        100.0 * f.id_correct,
                        f.false_robots_per_frame,
                        100.0 * f.ball_recall,
                        f.median_position_error_mm,
                        f.p95_position_error_mm,
                        f.median_heading_error_deg
                    );
                }
            }
        }
        Command::Eval(EvalCommand::Calibration { preset, seed, json }) => {
            let preset = recorder::sim::Preset::load(&preset)?;
            let figures = recorder::sim::eval::calibration(&preset, seed)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&figures)?);
            } else {
                println!(
                    "camera calibration from rendered dot frames ({} preset, Tsai, dots on the carpet and on 150 mm boxes):",
                    preset.name
                );
                for f in &figures {
                    println!(
                        "  camera {}: {} of {} dots used ({} found); reprojection rms {:.3} px, max {:.3} px; field error median {:.2} mm, max {:.2} mm (at robot height max {:.2} mm)",
                        f.camera_id,
                        f.dots_used,
                        f.dots_placed,
                        f.dots_found,
                        f.rms_reprojection_px,
                        f.max_reprojection_px,
                        f.median_field_error_mm,
                        f.max_field_error_mm,
                        f.max_field_error_at_robot_height_mm
                    );
                }
            }
        }
        Command::Eval(EvalCommand::Tracking { preset, seconds, seeds, camera_offset_mm, config, json }) => {
            let preset = recorder::sim::Preset::load(&preset)?;
            if !camera_offset_mm.is_finite() || camera_offset_mm < 0.0 {
                bail!("--camera-offset-mm must be a non-negative number of millimetres");
            }
            let options =
                recorder::sim::eval_tracking::TrackingEvalOptions { seconds, seeds, camera_offset_mm, config };
            let bar = progress(1000, "tracking");
            let f = recorder::sim::eval_tracking::tracking(&preset, &options, &mut |share| {
                bar.set_position((share * 1000.0) as u64)
            })?;
            bar.finish_and_clear();
            if json {
                println!("{}", serde_json::to_string_pretty(&f)?);
            } else {
                println!(
                    "tracking over {} x {:.0} s of simulated match ({} preset, detection-level vision, cameras offset {:.1} mm), {} ticks:",
                    f.seeds, f.seconds, f.preset, f.camera_offset_mm, f.ticks
                );
                if let Some(config) = &f.config {
                    println!("  with the settings of {config} laid over the defaults");
                }
                println!("  {:28} {:>10} {:>12} {:>10} {:>10}", "", "robot mm", "robot mm/s", "head deg", "ball mm");
                let rows = [
                    ("raw, at capture", &f.raw_at_capture),
                    ("filter, at capture", &f.filter_at_capture),
                    ("raw, at now", &f.raw_at_now),
                    ("filter, at now", &f.filter_at_now),
                    ("filter + prediction, at now", &f.predicted_at_now),
                ];
                for (name, r) in rows {
                    let vel = r.robot_velocity_rmse_mm_per_s.map_or("-".to_owned(), |v| format!("{v:.1}"));
                    println!(
                        "  {:28} {:>10.2} {:>12} {:>10.3} {:>10.2}",
                        name, r.robot_position_rmse_mm, vel, r.robot_heading_rmse_deg, r.ball_position_rmse_mm
                    );
                }
                println!("  (RMSE; live latency {:.1} ms on average)", f.mean_latency_ms);
                let mark = |ok: bool| if ok { "ok" } else { "MISSED" };
                let vel = f.filter_at_capture.robot_velocity_rmse_mm_per_s.unwrap_or(f64::NAN);
                println!(
                    "  position ratio filter/raw  {:8.3}   (target <= 0.5)  {}",
                    f.position_ratio,
                    mark(f.position_ratio <= 0.5)
                );
                println!(
                    "    ours (commands known) {:8.3}, theirs {:.3}",
                    f.own_position_ratio, f.opponent_position_ratio
                );
                for m in &f.position_ratio_by_motion {
                    println!(
                        "      {:6} {:12} {:8.3}   ({:4.1} % of the team's detections, {:4.1} % of all squared error)",
                        if m.ours { "ours" } else { "theirs" },
                        format!("{:?}", m.motion).to_lowercase(),
                        m.ratio,
                        100.0 * m.share,
                        100.0 * m.error_share
                    );
                }
                println!(
                    "    smoothed over the whole match, no commands: ours {:.3}, theirs {:.3} (the same models with the later detections too)",
                    f.smoothed_position_ratio[0], f.smoothed_position_ratio[1]
                );
                println!("  velocity RMSE              {:8.1} mm/s (target <= 80) {}", vel, mark(vel <= 80.0));
                println!(
                    "  own robots predicted       {:8.2} mm  (target <= 5)   {}   median {:.2} mm; {:.2} mm without commands",
                    f.own_prediction_rmse_mm,
                    mark(f.own_prediction_rmse_mm <= 5.0),
                    f.own_prediction_median_mm,
                    f.own_prediction_without_commands_rmse_mm
                );
                println!("  opponents predicted        {:8.2} mm", f.opponent_prediction_rmse_mm);
                println!(
                    "  rolling ball predicted     {:8.2} mm  (target <= 5)   {}   over {} ticks",
                    f.rolling_ball_prediction_rmse_mm,
                    mark(f.rolling_ball_prediction_rmse_mm <= 5.0),
                    f.rolling_ball_ticks
                );
                println!(
                    "  largest seam jump          {:8.2} mm  (target <= 5)   {}   mean {:.2} mm over {} camera changes",
                    f.seam_jump_max_mm,
                    mark(f.seam_jump_max_mm <= 5.0),
                    f.seam_jump_mean_mm,
                    f.seam_events
                );
                println!("  id swaps                   {:8}     (target 0)    {}", f.id_swaps, mark(f.id_swaps == 0));
                let c = &f.counters;
                println!(
                    "  refused: {} duplicate frames, {} out of order, {} late, {} outliers, {} NaN, {} absurd, {} id confusions; {} births, {} deaths, {} relocations, {} ball kicks followed",
                    c.duplicate_frames,
                    c.out_of_order_frames,
                    c.late_detections,
                    c.outliers,
                    c.non_finite,
                    c.absurd,
                    c.id_confusions,
                    c.births,
                    c.deaths,
                    c.relocations,
                    c.ball_maneuvers
                );
            }
        }
        Command::Eval(EvalCommand::Drift { preset, seeds, speed, seconds, json }) => {
            let preset = recorder::sim::Preset::load(&preset)?;
            if seeds == 0 || !(speed.is_finite() && speed > 0.0) || !(seconds.is_finite() && seconds > 0.0) {
                bail!("--seeds, --speed and --seconds must be positive");
            }
            let off = recorder::sim::eval::drift(&preset, false, seeds, speed, seconds)?;
            let on = recorder::sim::eval::drift(&preset, true, seeds, speed, seconds)?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&serde_json::json!({ "stability_off": off, "stability_on": on }))?
                );
            } else {
                println!(
                    "drift over {} robot runs, {:.0} mm/s for {:.1} s ({} preset):",
                    on.runs, speed, seconds, preset.name
                );
                println!(
                    "  stability off: heading {:6.2} deg, path {:7.1} mm",
                    off.heading_drift_deg, off.path_drift_mm
                );
                println!("  stability on:  heading {:6.2} deg, path {:7.1} mm", on.heading_drift_deg, on.path_drift_mm);
                println!(
                    "  reduction:     heading {:.1}x, path {:.1}x",
                    off.heading_drift_deg / on.heading_drift_deg.max(1e-9),
                    off.path_drift_mm / on.path_drift_mm.max(1e-9)
                );
            }
        }
        Command::Bench(BenchCommand::Vision { preset, frames, python, json }) => {
            let preset = recorder::sim::Preset::load(&preset)?;
            if frames == 0 {
                bail!("--frames must be at least 1");
            }
            let timings = recorder::sim::eval::vision_bench(&preset, frames, &python, &std::env::temp_dir())?;
            if json {
                println!("{}", serde_json::to_string_pretty(&timings)?);
            } else {
                println!("vision bench, one thread, rendered frames (shadows):");
                for t in &timings {
                    let ratio =
                        t.opencv_median_ms.map(|o| format!("{:.1}x", o / t.adaptive_median_ms)).unwrap_or("-".into());
                    println!(
                        "  {}x{} ({} frames): adaptive median {:.3} ms p99 {:.3} ms | lookup table median {:.3} ms p99 {:.3} ms | copy {:.4} ms | OpenCV {} | OpenCV / adaptive {}",
                        t.size_px.0,
                        t.size_px.1,
                        t.frames,
                        t.adaptive_median_ms,
                        t.adaptive_p99_ms,
                        t.lookup_median_ms,
                        t.lookup_p99_ms,
                        t.copy_median_ms,
                        t.opencv_median_ms
                            .map(|m| format!("{m:.3} ms"))
                            .unwrap_or_else(|| t.opencv_note.clone().unwrap_or_default()),
                        ratio
                    );
                }
            }
        }
        Command::Bench(BenchCommand::Pipeline { preset, duration, scenario, seed, json }) => {
            let preset = recorder::sim::Preset::load(&preset)?;
            let spec = recorder::pipeline_bench::PipelineBenchSpec { preset, duration, scenario, seed };
            let bar = progress(duration.as_secs_f64().ceil() as u64, "playing");
            let report =
                recorder::pipeline_bench::bench_pipeline(&spec, &mut |t| bar.set_position(t.as_secs_f64() as u64))?;
            bar.finish_and_clear();
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{report}");
            }
        }
        Command::Bench(BenchCommand::Planner { scenarios, seed, json }) => {
            if scenarios == 0 {
                bail!("--scenarios must be at least 1");
            }
            let spec = recorder::planner_bench::PlannerBenchSpec { scenarios, seed, ..Default::default() };
            let bar = progress(u64::from(scenarios), "planning");
            let report = recorder::planner_bench::bench_planner(&spec, |done, total| {
                bar.set_length(total);
                bar.set_position(done);
            });
            bar.finish_and_clear();
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{report}");
            }
        }
        Command::Bench(BenchCommand::Check { logs, runs, json }) => {
            if runs == 0 {
                bail!("--runs 0: give at least one run");
            }
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
            let mut results = Vec::new();
            for log in &logs {
                let mut speeds = Vec::new();
                let mut cpus = Vec::new();
                let mut last = None;
                for _ in 0..runs {
                    let report = analyzer::check_log(log, &analyzer::CheckOptions::default(), &|_| {})
                        .with_context(|| format!("cannot check {}", log.display()))?;
                    if let Some(reason) = &report.skipped {
                        bail!("{}: skipped by check, {reason}; bench a log that check re-runs", log.display());
                    }
                    speeds.push(report.speed());
                    cpus.push(report.cpu);
                    last = Some(report);
                }
                let report = last.expect("at least one run");
                speeds.sort_by(f64::total_cmp);
                let (min, max) = (speeds[0], speeds[speeds.len() - 1]);
                let median = analyzer::median(speeds);
                let cpu = analyzer::StageCpu::median(&cpus);
                let ceiling = cpu.ceiling(report.match_s, cores);
                let without_pipeline = analyzer::StageCpu { pipeline_s: 0.0, ..cpu }.ceiling(report.match_s, cores);
                results.push(serde_json::json!({
                    "log": log.display().to_string(),
                    "match_s": report.match_s,
                    "identical": report.identical(),
                    "runs": runs,
                    "speed_median": median,
                    "speed_min": min,
                    "speed_max": max,
                    "cpu_median_s": cpu,
                    "cores": cores,
                    "ceiling": ceiling,
                    "ceiling_without_pipeline": without_pipeline,
                }));
                if !json {
                    println!(
                        "{}: {:.1} s of match, {}; {} runs: median {:.0}, min {:.0}, max {:.0} match s per wall s",
                        log.display(),
                        report.match_s,
                        if report.identical() { "identical" } else { "DIFFERS" },
                        runs,
                        median,
                        min,
                        max
                    );
                    if let (Some(ceiling), Some(without)) = (ceiling, without_pipeline) {
                        let ms = |s: f64| s * 1e3;
                        println!(
                            "  CPU per run (medians): setup {:.0} ms, read {:.0} ms, vision {:.0} ms, pipeline {:.0} ms, compare {:.0} ms; \
                             on {cores} cores at most {ceiling:.0} match s per wall s, {without:.0} with a pipeline that took no time",
                            ms(cpu.setup_s),
                            ms(cpu.read_s),
                            ms(cpu.vision_s),
                            ms(cpu.pipeline_s),
                            ms(cpu.compare_s),
                        );
                    }
                }
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&results)?);
            }
        }
        Command::Bench(BenchCommand::Sim { preset, physics_seconds, json }) => {
            let preset = recorder::sim::Preset::load(&preset)?;
            if !(physics_seconds.is_finite() && physics_seconds > 0.0) {
                bail!("--physics-seconds must be positive");
            }
            let b = recorder::sim::eval::bench(&preset, physics_seconds, 1)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&b)?);
            } else {
                println!("simulator bench ({} preset, {} robots, one thread):", preset.name, b.robots);
                println!("  physics + firmware + referee + teams: {:.0}x real time", b.physics_x_real_time);
                println!(
                    "  detection-level match: {:.0} s of match in {:.3} s ({:.0}x real time), {} messages, score {}:{}",
                    b.match_sim_s,
                    b.match_wall_s,
                    b.match_sim_s / b.match_wall_s,
                    b.match_messages,
                    b.score.0,
                    b.score.1
                );
                println!(
                    "  rendering {}x{} (shadows): median {:.3} ms, p99 {:.3} ms per frame",
                    b.render_size_px.0, b.render_size_px.1, b.render_ms_median, b.render_ms_p99
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Violations listed for `eval match` at most, in seed order.
const VIOLATIONS_LISTED: usize = 12;

/// The first violations of `eval match`, each with its match's seed, and how to watch one: the same
/// seed in `sim match` plays the same match, recorded.
fn print_violation_events(
    results: &[recorder::play::MatchResult],
    preset: &str,
    opponent: recorder::sim::OpponentStyle,
    behaviours_off: bool,
) {
    let events: Vec<(u64, &recorder::play::ViolationEvent)> =
        results.iter().flat_map(|m| m.violation_events.iter().map(move |e| (m.seed, e))).collect();
    let Some(&(first_seed, first)) = events.first() else { return };
    for (seed, e) in events.iter().take(VIOLATIONS_LISTED) {
        let shove = e.shoved_s_ago.map_or(String::new(), |s| format!(", {s:.1} s after a shove"));
        println!(
            "    seed {seed} at {:.1} s: {} by robot {} at ({:.0}, {:.0}) mm{shove}",
            e.time_s, e.kind, e.robot_id, e.x_mm, e.y_mm
        );
    }
    if events.len() > VIOLATIONS_LISTED {
        println!("    ... {} more (the JSON lists each match's first ones)", events.len() - VIOLATIONS_LISTED);
    }
    if behaviours_off {
        // `sim match` plays the whole team, so its match would not be this one.
        println!("    (with behaviours switched off, `sim match` cannot play these matches again)");
        return;
    }
    let opponent = analyzer::learn::eval::style_name(opponent);
    let until_s = first.time_s.ceil() + 1.0;
    let from_s = (first.time_s - 5.0).max(0.0).floor();
    println!(
        "    to watch the first: wingers sim match --preset {preset} --seed {first_seed} --yellow {opponent} --duration {until_s}s --out violation.mcap, then wingers replay violation.mcap --from {from_s}s"
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_parse_in_every_unit() {
        assert_eq!(parse_time("2s"), Ok(TimeNs::from_secs(2)));
        assert_eq!(parse_time("250ms"), Ok(TimeNs::from_millis(250)));
        assert_eq!(parse_time("1.5m"), Ok(TimeNs::from_secs(90)));
        assert_eq!(parse_time("1h"), Ok(TimeNs::from_secs(3600)));
        assert_eq!(parse_time("3"), Ok(TimeNs::from_secs(3)));
        assert!(parse_time("soon").unwrap_err().contains("like 2s"));
        assert!(parse_time("-1s").is_err());
    }

    /// A library error that names its cause is printed with the cause once; a context over it adds it.
    #[test]
    fn an_error_says_its_cause_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = anyhow::Error::from(recorder::RecorderError::Io {
            path: "a.toml".into(),
            action: "read".into(),
            source: io,
        });
        assert_eq!(error_text(&e), "a.toml: cannot read: no such file");
        let e = anyhow::anyhow!("no such file").context("cannot load the preset");
        assert_eq!(error_text(&e), "cannot load the preset: no such file");
    }

    #[test]
    fn command_line_is_well_formed() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
