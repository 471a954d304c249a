//! The real-time loop against the deterministic re-run: a match played live
//! (simulator, tick loop, radio and log each on their own thread, paced to
//! the wall clock) must pass `check` exactly like a lockstep one, and a log
//! or viewer that falls behind costs counted drops, never the match.

use pipeline::{Team, TimeNs};
use recorder::live::{LiveOptions, LiveSetup, LiveSink, play_live};
use recorder::play::MatchSetup;
use recorder::radio::RadioTarget;
use recorder::sim::{OpponentStyle, Preset};
use recorder::{LogEntry, LogMeta, LogWriter, WriterOptions};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

fn setup(seconds: i64) -> LiveSetup {
    let preset = Preset::load("small-2005").unwrap();
    let game = MatchSetup::new(preset, 5, Team::Blue, OpponentStyle::Balanced);
    LiveSetup::new(game, Some(TimeNs::from_secs(seconds)), RadioTarget::Sim)
}

fn writer(setup: &LiveSetup, path: &Path, queue_depth: usize) -> LogWriter {
    let meta = setup.meta(LogMeta::new("0.1.0", "test", 5), true).unwrap();
    LogWriter::create(path, &meta, WriterOptions { queue_depth, ..WriterOptions::default() }).unwrap()
}

#[test]
fn a_match_played_in_real_time_checks_identical() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.mcap");
    let setup = setup(3);
    let mut statuses = Vec::new();
    let wall = std::time::Instant::now();
    let summary =
        play_live(&setup, writer(&setup, &path, 4096), LiveOptions::default(), &mut |s| statuses.push(s.clone()))
            .unwrap();
    let wall_s = wall.elapsed().as_secs_f64();
    // Paced to the wall clock, never faster; a loaded machine may lag behind it.
    assert!((2.9..8.0).contains(&wall_s), "3 s of match took {wall_s} s of wall time");
    assert!((summary.match_time_s - 3.0).abs() < 0.01, "{summary}");
    // About 30 ticks a second; a loaded machine (tests in parallel, a debug build) may leave some out.
    assert!(summary.ticks >= 30 && summary.ticks <= 91, "{summary}");
    assert_eq!(summary.log_error, None);
    assert_eq!(summary.log_messages + summary.log_dropped + summary.log_rejected, summary.log_offered, "{summary}");
    assert!(summary.radio_sent + 2 >= summary.ticks, "{summary}");
    for (camera, fps) in &summary.fps_by_camera {
        assert!((40.0..=61.0).contains(fps), "camera {camera}: {fps} fps");
    }
    assert!(summary.receive_to_radio.as_ref().is_some_and(|l| l.samples as u64 + 5 >= summary.ticks), "{summary}");
    assert!(statuses.len() >= 6, "a status about four times a second, got {}", statuses.len());
    assert!(statuses.last().unwrap().to_string().contains("cam0"), "{}", statuses.last().unwrap());

    let report = analyzer::check_log(&path, &analyzer::CheckOptions::default(), &|_| {}).unwrap();
    assert!(report.identical(), "{report}");
    assert!(report.compared >= 4 * summary.ticks, "{report}");
}

/// A sink that takes nothing, as a viewer that cannot keep up.
struct Refuses;

impl LiveSink for Refuses {
    fn name(&self) -> &str {
        "viewer"
    }
    fn offer(&mut self, _entry: &LogEntry) -> bool {
        false
    }
}

#[test]
fn a_stop_ends_the_match_cleanly_and_slow_sinks_only_count_drops() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("stopped.mcap");
    let setup = setup(30);
    let stop = Arc::new(AtomicBool::new(false));
    let options = LiveOptions { stop: Arc::clone(&stop), sinks: vec![Box::new(Refuses)], ..LiveOptions::default() };
    let stopper = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(1500));
            stop.store(true, Ordering::Relaxed);
        })
    };
    // A one-message writer queue stands in for a slow disk.
    let summary = play_live(&setup, writer(&setup, &path, 1), options, &mut |_| {}).unwrap();
    stopper.join().unwrap();
    assert!(summary.stopped && summary.match_time_s < 3.0, "{summary}");
    // About 45 ticks in the 1.5 s, fewer on a loaded machine.
    assert!(summary.ticks >= 10, "play went on whatever the log did: {summary}");
    assert_eq!(summary.sink_drops["viewer"], summary.log_offered, "{summary}");
    assert_eq!(summary.log_messages + summary.log_dropped + summary.log_rejected, summary.log_offered, "{summary}");
    // The log is complete and readable whatever was dropped from it.
    let reader = recorder::LogReader::open(&path, recorder::ReadOptions::default()).unwrap();
    assert_eq!(reader.count() as u64, summary.log_messages);
}

/// A camera that films the simulator's field as it stands at kick-off, 60 frames a second, like a real
/// camera would through the driver; `vanish` makes it fail between those frame numbers (unplugged).
struct StillCamera {
    /// The frame it films, rendered once (a debug build renders slowly).
    frame: pipeline::CameraFrame,
    index: usize,
    frame_seq: u32,
    next_at: std::time::Instant,
    vanish: Option<std::ops::Range<u32>>,
    gone: bool,
}

impl recorder::camera::FrameSource for StillCamera {
    fn name(&self) -> String {
        format!("still:{}", self.index)
    }

    fn open(&mut self) -> Result<(), recorder::RecorderError> {
        if self.gone && self.vanish.as_ref().is_some_and(|v| self.frame_seq < v.end) {
            self.frame_seq += 10;
            return Err(recorder::RecorderError::Camera {
                camera: self.name(),
                action: "open".into(),
                reason: "no such device".into(),
                hint: "plug it in".into(),
            });
        }
        self.gone = false;
        self.next_at = std::time::Instant::now();
        Ok(())
    }

    fn next_frame(
        &mut self,
        timeout: std::time::Duration,
    ) -> Result<Option<recorder::camera::Captured>, recorder::RecorderError> {
        if self.vanish.as_ref().is_some_and(|v| v.contains(&self.frame_seq)) {
            self.gone = true;
            return Err(recorder::RecorderError::Camera {
                camera: self.name(),
                action: "read a frame from".into(),
                reason: "the device went away".into(),
                hint: "plug it in".into(),
            });
        }
        let now = std::time::Instant::now();
        if self.next_at > now + timeout {
            std::thread::sleep(timeout);
            return Ok(None);
        }
        std::thread::sleep(self.next_at.saturating_duration_since(now));
        self.next_at += std::time::Duration::from_micros(16_667);
        self.frame_seq += 1;
        let frame = pipeline::CameraFrame { frame_seq: self.frame_seq, ..self.frame.clone() };
        Ok(Some(recorder::camera::Captured { frame, age: std::time::Duration::from_millis(4) }))
    }
}

#[test]
fn real_cameras_drive_the_loop_a_vanished_one_is_reopened_and_the_log_checks_identical() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cameras.mcap");
    // Small frames at full-size pixel pitch, as the golden rendered log, so vision keeps up in a debug build.
    let preset = Preset::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../logs/small-2005-centre-160x120.toml")).unwrap();
    let mut game = MatchSetup::new(preset.clone(), 5, Team::Blue, OpponentStyle::Balanced);
    game.sim.frames = Some(recorder::sim::LightScenario::Uniform);
    game.sim.vision = None;
    let mut setup = LiveSetup::new(game, Some(TimeNs::from_secs(3)), RadioTarget::Sim);
    setup.cameras = vec!["still:0".into(), "still:1".into()];

    // The robots' radio: a pseudo-terminal whose far end is drained as a radio would take the bytes.
    let (mut master, slave) = serialport::TTYPort::pair().expect("a pseudo-terminal pair");
    let pts = serialport::SerialPort::name(&slave).unwrap();
    setup.radio = RadioTarget::Serial { path: pts, baud: 115_200 };
    let drained = std::thread::spawn(move || {
        use std::io::Read;
        let (mut bytes, mut buf) = (0usize, [0u8; 4096]);
        let until = std::time::Instant::now() + std::time::Duration::from_secs(5);
        while std::time::Instant::now() < until {
            match master.read(&mut buf) {
                Ok(n) => bytes += n,
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(_) => break,
            }
        }
        bytes
    });

    let mut sim = recorder::sim::Simulation::new(setup.game.sim.clone());
    let renderer = recorder::sim::Renderer::new(&preset, sim.cameras(), recorder::sim::LightScenario::Uniform, 5);
    let mut sink = Vec::new();
    sim.run_until(TimeNs::from_millis(100), &mut sink);
    let truth = sim.truth();
    let camera = |index: usize, vanish| -> Box<dyn recorder::camera::FrameSource> {
        Box::new(StillCamera {
            frame: renderer.render(index, 0, TimeNs::ZERO, &truth),
            index,
            frame_seq: 0,
            next_at: std::time::Instant::now(),
            vanish,
            gone: false,
        })
    };
    let options = LiveOptions {
        cameras: vec![camera(0, None), camera(1, Some(60..90))],
        start_command: Some(pipeline::RefereeCommand::ForceStart),
        reopen_interval: std::time::Duration::from_millis(100),
        ..LiveOptions::default()
    };
    let summary = play_live(&setup, writer(&setup, &path, 4096), options, &mut |_| {}).unwrap();
    drop(slave);
    assert!(drained.join().unwrap() > 0, "packets reached the radio");
    assert!((summary.match_time_s - 3.0).abs() < 0.05, "{summary}");
    assert!(summary.ticks >= 60, "{summary}");
    assert_eq!(summary.vision_errors, 0, "{summary}");
    assert!(summary.camera_errors >= 2, "the vanished camera's read and reopenings count: {summary}");
    let fps = &summary.fps_by_camera;
    assert!(fps[&0] > 50.0 && fps[&1] > 30.0 && fps[&1] < fps[&0] - 5.0, "camera 1 was gone for a while: {summary}");

    // The world went on with camera 0, marked camera 1 stale while it was gone, and took it back.
    let stale: Vec<bool> = recorder::LogReader::open(&path, recorder::ReadOptions::default())
        .unwrap()
        .filter_map(|e| match e.unwrap().message {
            pipeline::Message::World(w) => Some(w.stale_camera_ids.contains(&1)),
            _ => None,
        })
        .collect();
    let first_stale = stale.iter().position(|&s| s).expect("camera 1 marked stale");
    assert!(stale[first_stale..].iter().any(|&s| !s), "camera 1 back in the world after it returned");

    let report = analyzer::check_log(&path, &analyzer::CheckOptions::default(), &|_| {}).unwrap();
    assert!(report.identical(), "{report}");
}
