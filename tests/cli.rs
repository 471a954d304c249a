//! The real `wingers` binary, end to end: what unit tests cannot show —
//! argument parsing, exit codes, the messages a user sees for bad input,
//! and a writer process killed with SIGKILL mid-stream whose log is then
//! read and recovered by separate processes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn wingers(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wingers")).args(args).output().expect("the wingers binary runs")
}

fn text(out: &[u8]) -> String {
    String::from_utf8_lossy(out).into_owned()
}

#[track_caller]
fn ok(args: &[&str]) -> String {
    let out = wingers(args);
    assert!(out.status.success(), "wingers {args:?} failed:\n{}{}", text(&out.stdout), text(&out.stderr));
    text(&out.stdout)
}

#[track_caller]
fn fails(args: &[&str]) -> String {
    let out = wingers(args);
    assert!(!out.status.success(), "wingers {args:?} should fail:\n{}", text(&out.stdout));
    let err = text(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    err
}

fn sample(dir: &Path, name: &str, duration: &str) -> PathBuf {
    let path = dir.join(name);
    ok(&["log", "sample", "--out", path.to_str().unwrap(), "--duration", duration, "--width", "96", "--height", "72"]);
    path
}

#[test]
fn info_lists_every_topic_with_rates() {
    let dir = tempfile::tempdir().unwrap();
    let log = sample(dir.path(), "s.mcap", "2s");
    let table = ok(&["log", "info", log.to_str().unwrap()]);
    for topic in ["/camera/0/image", "/camera/1/detections", "/tick", "/world", "/ai/decision", "/radio/tx", "/timing"]
    {
        assert!(table.contains(topic), "{topic} missing from:\n{table}");
    }
    assert!(table.contains("complete") && table.contains("foxglove.RawImage (protobuf, protobuf)"), "{table}");
    let json: serde_json::Value = serde_json::from_str(&ok(&["log", "info", log.to_str().unwrap(), "--json"])).unwrap();
    let image = json["topics"].as_array().unwrap().iter().find(|t| t["topic"] == "/camera/0/image").unwrap();
    assert_eq!(image["messages"], 121, "frames at 0, 1/60, ... 120/60 s");
    assert!((image["rate_hz"].as_f64().unwrap() - 60.0).abs() < 0.1, "{image}");
    assert!(json["compression_ratio"].as_f64().unwrap() > 1.2);
    assert_eq!(json["seed"], 1);
    assert!(json["latency"].as_array().unwrap().iter().any(|l| l["stage"] == "capture_to_radio"));
}

#[test]
fn export_gives_readable_positions() {
    let dir = tempfile::tempdir().unwrap();
    let log = sample(dir.path(), "s.mcap", "1s");
    let csv_path = dir.path().join("world.csv");
    ok(&[
        "log",
        "export",
        log.to_str().unwrap(),
        "--topic",
        "/world",
        "--format",
        "csv",
        "--out",
        csv_path.to_str().unwrap(),
    ]);
    let csv = std::fs::read_to_string(&csv_path).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.starts_with("receive_ns,capture_ns,now_ns,robots.team,robots.robot_id,robots.x_mm"), "{header}");
    // Ticks at 0, 33.3, ... 999.99 ms: 31 of them, ten robots each.
    assert_eq!(csv.lines().count(), 1 + 31 * 10);
    let jsonl = ok(&["log", "export", log.to_str().unwrap(), "--topic", "/camera/1/image", "--to", "100ms"]);
    let first: serde_json::Value = serde_json::from_str(jsonl.lines().next().unwrap()).unwrap();
    assert_eq!(first["message"]["width_px"], 96);
    assert_eq!(first["message"]["data_bytes"], 96 * 72 * 3);
    let err = fails(&["log", "export", log.to_str().unwrap(), "--topic", "/nope"]);
    assert!(err.contains("no topic \"/nope\"") && err.contains("/world"), "{err}");
}

#[test]
fn bad_input_gets_a_clear_error_and_a_failing_exit() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.mcap");
    let err = fails(&["log", "info", missing.to_str().unwrap()]);
    assert!(err.contains("missing.mcap") && err.contains("cannot open"), "{err}");
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"{\"not\": \"a log\"}").unwrap();
    let err = fails(&["log", "info", junk.to_str().unwrap()]);
    assert!(err.contains("not an MCAP file"), "{err}");
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    assert!(fails(&["log", "info", empty.to_str().unwrap()]).contains("empty"));
    let log = sample(dir.path(), "s.mcap", "1s");
    assert!(fails(&["log", "recover", log.to_str().unwrap(), log.to_str().unwrap()]).contains("overwrite its input"));
    assert!(fails(&["log", "sample", "--out", "x.mcap", "--duration", "soon"]).contains("like 2s"));
}

#[test]
fn a_truncated_log_is_read_with_a_hint_and_recovered() {
    let dir = tempfile::tempdir().unwrap();
    let log = sample(dir.path(), "s.mcap", "3s");
    let bytes = std::fs::read(&log).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let info = ok(&["log", "info", cut.to_str().unwrap()]);
    assert!(info.contains("truncated at byte") && info.contains("wingers log recover"), "{info}");
    let fixed = dir.path().join("fixed.mcap");
    let said = ok(&["log", "recover", cut.to_str().unwrap(), fixed.to_str().unwrap()]);
    assert!(said.contains("kept") && said.contains("input cut at byte"), "{said}");
    let info = ok(&["log", "info", fixed.to_str().unwrap(), "--json"]);
    let info: serde_json::Value = serde_json::from_str(&info).unwrap();
    assert_eq!(info["complete"], true);
    assert!(info["warnings"].as_array().unwrap().is_empty());
    assert!(info["duration_s"].as_f64().unwrap() > 1.5);
}

/// SIGKILL mid-stream: the reader yields every complete chunk and recover
/// keeps everything older than a second before the kill.
#[test]
fn sigkill_mid_stream_loses_at_most_the_last_second() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("killed.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_wingers"))
        .args(["log", "sample", "--realtime", "--duration", "1h", "--width", "96", "--height", "72"])
        .args(["--out", log.to_str().unwrap()])
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    while !log.exists() {
        assert!(Instant::now() < deadline, "the writer never created its log");
        std::thread::sleep(Duration::from_millis(2));
    }
    let started = Instant::now();
    std::thread::sleep(Duration::from_millis(3000));
    child.kill().unwrap(); // SIGKILL on Unix
    let stream_s_at_kill = started.elapsed().as_secs_f64();
    child.wait().unwrap();

    let info: serde_json::Value = serde_json::from_str(&ok(&["log", "info", log.to_str().unwrap(), "--json"])).unwrap();
    assert_eq!(info["complete"], false);
    let fixed = dir.path().join("fixed.mcap");
    let said: serde_json::Value =
        serde_json::from_str(&ok(&["log", "recover", log.to_str().unwrap(), fixed.to_str().unwrap(), "--json"]))
            .unwrap();
    let last_s = said["last_log_time_ns"].as_f64().unwrap() * 1e-9;
    assert!(
        last_s >= stream_s_at_kill - 1.0,
        "recovered up to {last_s:.3} s of a stream killed at {stream_s_at_kill:.3} s"
    );
    assert_eq!(said["messages_kept"], info["messages"], "recover keeps what the reader reads");
    let fixed_info: serde_json::Value =
        serde_json::from_str(&ok(&["log", "info", fixed.to_str().unwrap(), "--json"])).unwrap();
    assert_eq!(fixed_info["complete"], true);
}

#[test]
fn help_describes_every_command() {
    let help = ok(&["--help"]);
    assert!(help.contains("log") && help.contains("bench"));
    let log_help = ok(&["log", "--help"]);
    for sub in ["info", "recover", "export", "sample"] {
        assert!(log_help.contains(sub), "{log_help}");
    }
}

#[test]
fn a_simulated_match_is_recorded_and_readable() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("match.mcap");
    let said: serde_json::Value = serde_json::from_str(&ok(&[
        "sim",
        "match",
        "--duration",
        "30s",
        "--blue",
        "idle",
        // A seed whose first attack is not called back for pushing one of the idle robots.
        "--seed",
        "2",
        "--out",
        log.to_str().unwrap(),
        "--json",
    ]))
    .unwrap();
    assert!(said["score_yellow"].as_u64().unwrap() >= 1, "the built-in team scores against idle robots: {said}");
    let info: serde_json::Value = serde_json::from_str(&ok(&["log", "info", log.to_str().unwrap(), "--json"])).unwrap();
    let topics: Vec<&str> = info["topics"].as_array().unwrap().iter().map(|t| t["topic"].as_str().unwrap()).collect();
    for topic in ["/referee", "/sim/truth", "/camera/0/detections", "/camera/1/detections"] {
        assert!(topics.contains(&topic), "{topic} missing: {topics:?}");
    }
    assert!(info["duration_s"].as_f64().unwrap() > 29.0);
    // The preset that made it travels in the log.
    let meta = ok(&["log", "export", log.to_str().unwrap(), "--topic", "/referee"]);
    assert!(meta.contains("\"goal\""), "a goal was given");
}

/// `eval match` gives each match's seed, and `sim match` with that seed plays the same match:
/// what the eval's listing of violations tells a user to run to watch one.
#[test]
fn an_eval_match_is_played_again_by_sim_match_from_its_seed() {
    let eval: serde_json::Value = serde_json::from_str(&ok(&[
        "eval",
        "match",
        "--preset",
        "small-2005",
        "--matches",
        "2",
        "--first-seed",
        "1017",
        "--duration",
        "8s",
        "--json",
    ]))
    .unwrap();
    let second = &eval["matches"][1];
    assert_eq!(second["seed"], 1018, "{second}");
    let first_shot_s = second["first_shot_s"].as_f64().expect("a kick within 8 s");
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("again.mcap");
    let log = log.to_str().unwrap();
    ok(&["sim", "match", "--preset", "small-2005", "--seed", "1018", "--duration", "8s", "--out", log]);
    let commands = ok(&["log", "export", log, "--topic", "/ai/commands"]);
    let first_kick_ns = commands
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .find(|e| {
            e["message"]["commands"].as_array().unwrap().iter().any(|c| c["kick_mm_per_s"].as_f64().unwrap() > 0.0)
        })
        .map(|e| e["receive_ns"].as_i64().unwrap())
        .expect("the recorded match kicks too");
    assert_eq!(first_kick_ns, (first_shot_s * 1e9).round() as i64, "the same match, the same first kick");
}

#[test]
fn sim_render_writes_a_png_and_refuses_a_missing_camera() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("frame.png");
    let said = ok(&["sim", "render", "--scenario", "shadows", "--time", "2s", "--out", png.to_str().unwrap()]);
    assert!(said.contains("640x480"), "{said}");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let err = fails(&["sim", "render", "--camera", "7", "--out", png.to_str().unwrap()]);
    assert!(err.contains("no camera 7"), "{err}");
    let err = fails(&["sim", "render", "--scenario", "disco", "--out", png.to_str().unwrap()]);
    assert!(err.contains("lights-off"), "{err}");
    let err = fails(&["sim", "match", "--preset", "div-c", "--out", png.to_str().unwrap()]);
    assert!(err.contains("small-2005, div-b"), "{err}");
}

#[test]
fn sim_match_in_real_time_takes_the_wall_clock_it_plays() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("rt.mcap");
    let start = Instant::now();
    ok(&["sim", "match", "--realtime", "--duration", "1500ms", "--out", log.to_str().unwrap()]);
    let took = start.elapsed().as_secs_f64();
    assert!(took >= 1.5, "a 1.5 s match paced to the wall clock took {took:.3} s");
}

#[test]
fn eval_vision_reports_every_figure_per_finder() {
    let out: serde_json::Value =
        serde_json::from_str(&ok(&["eval", "vision", "--scenario", "uniform", "--frames", "4", "--json"])).unwrap();
    let rows = out.as_array().unwrap();
    assert_eq!(rows.len(), 2, "adaptive and lookup table");
    for row in rows {
        for key in ["robot_recall", "id_correct", "false_robots_per_frame", "ball_recall", "median_position_error_mm"] {
            assert!(row[key].is_number(), "{key} in {row}");
        }
        assert!(row["robot_recall"].as_f64().unwrap() > 0.9, "{row}");
    }
    assert!(fails(&["eval", "vision", "--scenario", "disco"]).contains("lights-off"));
}

#[test]
fn eval_calibration_finds_the_knocked_cameras() {
    let out: serde_json::Value = serde_json::from_str(&ok(&["eval", "calibration", "--json"])).unwrap();
    for cam in out.as_array().unwrap() {
        assert!(cam["rms_reprojection_px"].as_f64().unwrap() < 0.5, "{cam}");
        assert!(cam["max_field_error_mm"].as_f64().unwrap() < 2.0, "{cam}");
        assert!(cam["max_field_error_at_robot_height_mm"].as_f64().unwrap() < 2.0, "{cam}");
    }
}

/// `eval tracking --config` lays filter settings over the defaults: a noisier filter gives other
/// figures and says which file it took; a setting that does not exist is refused, naming it.
#[test]
fn eval_tracking_takes_filter_settings_from_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let run = |config: Option<&Path>| -> serde_json::Value {
        let mut args = vec!["eval", "tracking", "--seeds", "1", "--seconds", "3", "--json"];
        if let Some(c) = config {
            args.extend(["--config", c.to_str().unwrap()]);
        }
        serde_json::from_str(&ok(&args)).unwrap()
    };
    let noisy = dir.path().join("noisy.toml");
    std::fs::write(&noisy, "[world.tracking]\nrobot_position_sigma_mm = 4.0\n").unwrap();
    let plain = run(None);
    let changed = run(Some(&noisy));
    assert!(plain.get("config").is_none());
    assert_eq!(changed["config"], noisy.display().to_string());
    let ratio = |v: &serde_json::Value| v["position_ratio"].as_f64().unwrap();
    assert_ne!(ratio(&plain), ratio(&changed));
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[world.tracking]\nrobot_sigma = 4.0\n").unwrap();
    let err = fails(&["eval", "tracking", "--seeds", "1", "--seconds", "1", "--config", bad.to_str().unwrap()]);
    assert!(err.contains("world.tracking.robot_sigma: no such setting"), "{err}");
}

/// The smoother over the whole match sees the later detections too: for the opponents, whose
/// commands neither is told, it beats the live filter.
#[test]
fn eval_tracking_gives_the_smoother_beside_the_filter() {
    let out: serde_json::Value =
        serde_json::from_str(&ok(&["eval", "tracking", "--seeds", "1", "--seconds", "5", "--json"])).unwrap();
    let smoothed = out["smoothed_position_ratio"].as_array().unwrap();
    assert_eq!(smoothed.len(), 2, "ours and theirs: {out}");
    let theirs = smoothed[1].as_f64().unwrap();
    assert!(theirs > 0.0 && theirs < out["opponent_position_ratio"].as_f64().unwrap(), "{out}");
    assert!(smoothed[0].as_f64().unwrap() > 0.0, "{out}");
}

#[test]
fn bench_planner_reports_both_planners_as_json() {
    let out: serde_json::Value =
        serde_json::from_str(&ok(&["bench", "planner", "--scenarios", "200", "--json"])).unwrap();
    assert_eq!(out["scenarios"], 200);
    for planner in ["errt_warm", "errt_cold", "rrt"] {
        let p = &out[planner];
        assert_eq!(p["colliding_paths"], 0, "{p}");
        for key in ["median_us", "p99_us", "success_rate", "median_length_ratio", "p95_length_ratio"] {
            assert!(p[key].is_number(), "{key} in {p}");
        }
    }
    assert!(fails(&["bench", "planner", "--scenarios", "0"]).contains("--scenarios"));
}

#[test]
fn a_fresh_match_checks_identical_and_blessing_it_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("m.mcap");
    let log_arg = log.to_str().unwrap();
    ok(&["sim", "match", "--preset", "div-b", "--seed", "4", "--duration", "3s", "--out", log_arg]);
    let text = ok(&["check", log_arg]);
    assert!(text.contains("identical") && text.contains("0 differ, 0 missing, 0 extra"), "{text}");
    assert!(text.contains("match s per wall s"), "{text}");
    let json: serde_json::Value = serde_json::from_str(&ok(&["check", log_arg, "--json"])).unwrap();
    assert_eq!(json[0]["differing"], 0);
    assert!(json[0]["compared"].as_u64().unwrap() >= 4 * 90, "{json}");
    let blessed = ok(&["check", "--bless", log_arg]);
    assert!(blessed.contains("no message changed"), "{blessed}");
    assert!(ok(&["check", log_arg]).contains("identical"));
    // The bench of it says what each stage cost and how fast these cores could go with that.
    let bench: serde_json::Value =
        serde_json::from_str(&ok(&["bench", "check", log_arg, "--runs", "1", "--json"])).unwrap();
    let b = &bench[0];
    assert_eq!(b["identical"], true, "{b}");
    assert!(b["cpu_median_s"]["pipeline_s"].as_f64().unwrap() > 0.0, "{b}");
    assert!(b["ceiling"].as_f64().unwrap() > 0.0 && b["ceiling_without_pipeline"].as_f64().is_some(), "{b}");
    let text = ok(&["bench", "check", log_arg, "--runs", "1"]);
    assert!(text.contains("CPU per run") && text.contains("with a pipeline that took no time"), "{text}");
    assert!(fails(&["bench", "check", log_arg, "--runs", "0"]).contains("--runs"));
}

/// A training match that explores the splits checks identical (the exploring policy goes into the log's
/// configuration), and `learn` fits it into a policy file.
#[test]
fn an_exploring_match_is_learnt_from_and_checks_identical() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("explore.mcap");
    let log_arg = log.to_str().unwrap();
    ok(&["sim", "match", "--preset", "div-b", "--seed", "5", "--duration", "8s", "--explore", "--out", log_arg]);
    assert!(ok(&["check", log_arg]).contains("identical"));
    let policy = dir.path().join("policy.json");
    let fitted = ok(&["learn", log_arg, "--out", policy.to_str().unwrap()]);
    assert!(fitted.contains("1 logs"), "{fitted}");
    assert!(std::fs::read_to_string(&policy).unwrap().contains("\"format\": \"wingers-policy\""));
}

#[test]
fn a_fresh_rendered_match_checks_identical_and_writes_its_new_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/small-2005-centre-160x120.toml");
    let (log, new) = (dir.path().join("r.mcap"), dir.path().join("new.mcap"));
    let (log_arg, new_arg) = (log.to_str().unwrap(), new.to_str().unwrap());
    let preset_arg = preset.to_str().unwrap();
    ok(&["sim", "match", "--preset", preset_arg, "--vision", "rendered", "--duration", "0.3s", "--out", log_arg]);
    let text = ok(&["check", log_arg, "--write", new_arg]);
    assert!(text.contains("identical") && text.contains("new outputs written"), "{text}");
    let info = ok(&["log", "info", new_arg]);
    for topic in ["/camera/0/image", "/camera/1/detections", "/world", "/ai/commands", "/radio/tx", "/tick"] {
        assert!(info.contains(topic), "{topic} missing from:\n{info}");
    }
    assert!(ok(&["check", new_arg]).contains("identical"));
}

#[test]
fn check_exits_1_on_a_difference_and_2_when_it_cannot_check() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("m.mcap");
    let log_arg = log.to_str().unwrap();
    ok(&["sim", "match", "--preset", "small-2005", "--duration", "2s", "--out", log_arg]);
    let out = wingers(&["check", log_arg, "--set", "world.tracking.robot_position_sigma_mm=20"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    let report = text(&out.stdout);
    assert!(report.contains("DIFFERS") && report.contains("first divergence: /world robots["), "{report}");
    let code = |args: &[&str]| wingers(args).status.code();
    assert_eq!(code(&["check", log_arg, "--tolerance", "world.robots.x_mm"]), Some(2));
    assert_eq!(code(&["check", log_arg, "--set", "ai.no_such_weight=1"]), Some(2));
    let sample = sample(dir.path(), "s.mcap", "0.2s");
    let err = fails(&["check", sample.to_str().unwrap()]);
    assert!(err.contains("nothing was checked"), "{err}");
    assert!(ok(&["check", sample.to_str().unwrap(), log_arg]).contains("skipped, not a match of our pipeline"));
    assert!(fails(&["check", "missing.mcap"]).contains("missing.mcap"));
}

/// The far end of a serial radio: reads a pseudo-terminal's master side and finds the packets in
/// the bytes, as a robot's receiver does, until told to stop.
struct RobotEmulator {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    received: std::sync::Arc<std::sync::atomic::AtomicUsize>,
    thread: std::thread::JoinHandle<(Vec<pipeline::radio::Packet>, pipeline::radio::DeframeCounts)>,
}

impl RobotEmulator {
    fn start(mut master: serialport::TTYPort) -> RobotEmulator {
        use std::io::Read;
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let told = std::sync::Arc::clone(&stop);
        let received = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let count = std::sync::Arc::clone(&received);
        let thread = std::thread::spawn(move || {
            let mut deframer = pipeline::radio::Deframer::new();
            let mut packets = Vec::new();
            let mut buf = [0u8; 4096];
            while !told.load(std::sync::atomic::Ordering::Relaxed) {
                match master.read(&mut buf) {
                    Ok(n) => deframer.push(&buf[..n]),
                    // Nothing within the port's timeout, or no one has the other end open yet.
                    Err(_) => std::thread::sleep(Duration::from_millis(5)),
                }
                while let Some(p) = deframer.next_packet() {
                    packets.push(p);
                }
                count.store(packets.len(), std::sync::atomic::Ordering::Relaxed);
            }
            (packets, deframer.counts())
        });
        RobotEmulator { stop, received, thread }
    }

    /// Waits until `n` packets have arrived (a loaded machine starts the binary slowly).
    fn wait_for(&self, n: usize) {
        let start = Instant::now();
        loop {
            let received = self.received.load(std::sync::atomic::Ordering::Relaxed);
            if received >= n {
                break;
            }
            assert!(start.elapsed() < Duration::from_secs(60), "{received} packets, not {n}, within 60 s");
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Stops reading and closes the master side (the far end goes away).
    fn finish(self) -> (Vec<pipeline::radio::Packet>, pipeline::radio::DeframeCounts) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        self.thread.join().unwrap()
    }
}

/// A new pseudo-terminal pair behind `link` (a symbolic link, re-pointed atomically), so the binary
/// reopening `link` finds the new far end as it would a replugged radio.
fn radio_pair(link: &Path) -> (serialport::TTYPort, serialport::TTYPort) {
    let (master, slave) = serialport::TTYPort::pair().expect("a pseudo-terminal pair");
    // The pair's descriptors would be inherited by the binary, which would then hold the far end
    // open itself; copies closed on exec keep the far end ours alone.
    let (master, slave) = (master.try_clone_native().unwrap(), slave.try_clone_native().unwrap());
    let pts = serialport::SerialPort::name(&slave).expect("the slave side has a path");
    let tmp = link.with_extension("new");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(&pts, &tmp).unwrap();
    std::fs::rename(&tmp, link).unwrap();
    (master, slave)
}

fn play_serial(dir: &Path, duration: &str) -> std::process::Child {
    let link = dir.join("radio");
    let log = dir.join("serial.mcap");
    Command::new(env!("CARGO_BIN_EXE_wingers"))
        .args(["play", "--duration", duration, "--json", "--out", log.to_str().unwrap()])
        .arg(format!("--radio=serial:{}@115200", link.display()))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the wingers binary runs")
}

fn summary_of(child: std::process::Child) -> serde_json::Value {
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "wingers play failed:\n{}{}", text(&out.stdout), text(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&out.stdout)))
}

/// The recorded radio packets of a log, as (sequence, robot ids).
fn recorded_packets(log: &Path) -> Vec<(u8, Vec<u8>)> {
    let reader = recorder::LogReader::open(log, recorder::ReadOptions::default()).unwrap();
    reader
        .filter_map(|e| match e.unwrap().message {
            pipeline::Message::Radio(r) => {
                Some((r.packet_seq as u8, r.decoded.iter().map(|c| c.robot_id).collect::<Vec<_>>()))
            }
            _ => None,
        })
        .collect()
}

#[test]
fn serial_radio_delivers_every_packet_to_a_robot_emulator() {
    let dir = tempfile::tempdir().unwrap();
    let (master, _slave) = radio_pair(&dir.path().join("radio"));
    let emulator = RobotEmulator::start(master);
    let summary = summary_of(play_serial(dir.path(), "3s"));
    std::thread::sleep(Duration::from_millis(100));
    let (packets, counts) = emulator.finish();
    let ticks = summary["ticks"].as_u64().unwrap();
    // About 30 ticks a second for 3 s, never more; a loaded machine leaves out the ticks it woke too late for.
    assert!((1..=91).contains(&ticks), "at most 30 ticks a second for 3 s: {summary}");
    assert_eq!(summary["radio_sent"], ticks, "{summary}");
    assert_eq!((summary["radio_lost"].as_u64(), summary["radio_errors"].as_u64()), (Some(0), Some(0)), "{summary}");
    assert_eq!(packets.len() as u64, ticks, "every packet written arrived: {counts:?}");
    assert_eq!((counts.lost_packets, counts.bad_crc, counts.skipped_bytes), (0, 0, 0), "{counts:?}");
    // What arrived is what the log says was sent, packet by packet.
    let arrived: Vec<(u8, Vec<u8>)> =
        packets.iter().map(|p| (p.seq, p.commands.iter().map(|c| c.robot_id).collect())).collect();
    assert_eq!(arrived, recorded_packets(&dir.path().join("serial.mcap")));
    assert!(packets.iter().any(|p| !p.commands.is_empty()), "commands for our robots");
    // Serial play is live play like any other: its log re-runs exactly.
    ok(&["check", dir.path().join("serial.mcap").to_str().unwrap()]);
}

#[test]
fn serial_radio_reconnects_when_the_far_end_comes_back_and_counts_what_was_lost() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("radio");
    let (master, slave) = radio_pair(&link);
    let first = RobotEmulator::start(master);
    // Play lasts until told to stop, so a slow machine changes only how long the test takes.
    let child = play_serial(dir.path(), "60s");
    first.wait_for(25);
    // The far end goes away: both sides of the first pair close, the binary's writes fail.
    let (before, _) = first.finish();
    drop(slave);
    std::thread::sleep(Duration::from_millis(800));
    let (master, _slave) = radio_pair(&link);
    let second = RobotEmulator::start(master);
    second.wait_for(30);
    let interrupted = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(interrupted.success());
    let summary = summary_of(child);
    assert_eq!(summary["stopped"], true, "{summary}");
    std::thread::sleep(Duration::from_millis(100));
    let (after, counts) = second.finish();
    let (sent, lost) = (summary["radio_sent"].as_u64().unwrap(), summary["radio_lost"].as_u64().unwrap());
    assert!(before.len() >= 25, "packets before the far end went: {}", before.len());
    assert!(after.len() >= 30, "packets after it came back: {} ({summary})", after.len());
    assert!(summary["radio_reconnects"].as_u64().unwrap() >= 1, "{summary}");
    assert!(summary["radio_errors"].as_u64().unwrap() >= 1, "{summary}");
    // The packets of the 0.8 s gap are lost; how many a stalled machine ticks in it varies.
    assert!(lost >= 1, "packets of the gap counted lost: {summary}");
    assert_eq!(sent + lost, summary["ticks"].as_u64().unwrap(), "every tick's packet sent or counted lost");
    // Around the moment the first pair closed a written packet may go unread, or one may arrive whose
    // flush then failed (counted lost); none goes astray beyond that.
    let arrived = (before.len() + after.len()) as u64;
    assert!(arrived.abs_diff(sent) <= 3, "{arrived} arrived of {sent} sent");
    assert!(counts.lost_packets == 0, "the second far end sees a gap-free stream after its first packet");
    let messages = summary["radio_error_messages"].as_array().unwrap();
    assert!(messages[0].as_str().unwrap().contains("radio "), "{summary}");
    // The log's timing records the losses too.
    let log = dir.path().join("serial.mcap");
    let reader = recorder::LogReader::open(&log, recorder::ReadOptions::default()).unwrap();
    let last_lost = reader
        .filter_map(|e| match e.unwrap().message {
            pipeline::Message::Timing(t) => t.drops.iter().find(|d| d.sink == "radio_lost").map(|d| d.dropped),
            _ => None,
        })
        .last()
        .unwrap();
    assert_eq!(last_lost, lost);
}

#[test]
fn ctrl_c_ends_play_cleanly_with_a_complete_log_that_checks_identical() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("interrupted.mcap");
    let child = Command::new(env!("CARGO_BIN_EXE_wingers"))
        .args(["play", "--duration", "60s", "--json", "--out", log.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let killed = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(killed.success());
    let summary = summary_of(child);
    assert_eq!(summary["stopped"], true, "{summary}");
    assert!(summary["match_time_s"].as_f64().unwrap() < 5.0, "{summary}");
    let info = ok(&["log", "info", log.to_str().unwrap()]);
    assert!(info.contains("complete"), "{info}");
    ok(&["check", log.to_str().unwrap()]);
}

#[test]
fn play_fast_records_a_lockstep_match_that_checks_identical() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("fast.mcap");
    let summary: serde_json::Value = serde_json::from_str(&ok(&[
        "play",
        "--fast",
        "--duration",
        "5s",
        "--team",
        "yellow",
        "--json",
        "--out",
        log.to_str().unwrap(),
    ]))
    .unwrap();
    assert_eq!(summary["played"], "lockstep");
    assert!(summary["ticks"].as_u64().unwrap() >= 150, "{summary}");
    ok(&["check", log.to_str().unwrap()]);
    let err = fails(&["play", "--fast", "--radio", "serial:/dev/null", "--out", log.to_str().unwrap()]);
    assert!(err.contains("serial radio needs real time"), "{err}");
    let err = fails(&["play", "--radio", "serial:/dev/no-such-radio", "--out", log.to_str().unwrap()]);
    assert!(err.contains("/dev/no-such-radio") && err.contains("cannot open"), "{err}");
}

#[test]
fn a_real_camera_needs_a_calibration_a_serial_radio_and_a_build_with_v4l() {
    let e = fails(&["play", "--camera", "v4l:/dev/video0", "--radio", "serial:/dev/null"]);
    assert!(e.contains("--calibration"), "{e}");
    let e = fails(&["play", "--camera", "usb0"]);
    assert!(e.contains("v4l:/dev/videoN"), "{e}");
    let e = fails(&["play", "--camera", "v4l:/dev/video0", "--fast"]);
    assert!(e.contains("real time"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let calibration = dir.path().join("colours.toml");
    let preset = recorder::sim::Preset::load("small-2005").unwrap();
    recorder::calibration::save(&recorder::play::match_calibration(&preset, 1), &calibration).unwrap();
    let out = dir.path().join("never.mcap");
    let e = fails(&[
        "play",
        "--camera",
        "v4l:/dev/wingers-no-such-camera",
        "--radio",
        "serial:/dev/null",
        "--calibration",
        calibration.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    // Built with v4l the device is missing; built without, the build is: either way it says what to do.
    assert!(e.contains("--features v4l") || e.contains("wingers-no-such-camera"), "{e}");
    assert!(!out.exists(), "no log for a match that never started");
}

/// A filesystem of `size` that fills up, mounted for the test's life (needs root; `None` without).
struct SmallDisk(PathBuf);

impl SmallDisk {
    fn mount(dir: &Path, size: &str) -> Option<SmallDisk> {
        let point = dir.join("small-disk");
        std::fs::create_dir_all(&point).unwrap();
        let out =
            Command::new("mount").args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"]).arg(&point).output();
        match out {
            Ok(o) if o.status.success() => Some(SmallDisk(point)),
            _ => None,
        }
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_disk_that_fills_up_mid_match_ends_the_log_with_the_error_and_play_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let Some(disk) = SmallDisk::mount(dir.path(), "320k") else {
        eprintln!("no tmpfs mount here (not root): the full-disk path is covered by the writer's unit test only");
        return;
    };
    let log = disk.0.join("match.mcap");
    let out = wingers(&["play", "--duration", "6s", "--rerun", "off", "--json", "--out", log.to_str().unwrap()]);
    assert!(!out.status.success(), "an incomplete log is an error");
    let err = text(&out.stderr);
    assert!(err.contains("log is incomplete") && err.contains("No space left"), "{err}");
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Six seconds of match at 30 ticks a second, whatever the disk did.
    assert!(summary["ticks"].as_u64().unwrap() >= 150, "{summary}");
    assert!(summary["radio_sent"].as_u64().unwrap() >= 150, "{summary}");
    assert!(summary["log_error"].as_str().is_some_and(|e| e.contains("No space left")), "{summary}");
    // What reached the disk before it filled is kept: recover makes it a complete log.
    let fixed = dir.path().join("recovered.mcap");
    ok(&["log", "recover", log.to_str().unwrap(), fixed.to_str().unwrap()]);
    let kept = recorder::LogReader::open(&fixed, recorder::ReadOptions::default()).unwrap().count();
    assert!(kept > 200, "the messages that fitted are kept: {kept}");
}
