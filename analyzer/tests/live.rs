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
    assert!((2.9..5.0).contains(&wall_s), "3 s of match took {wall_s} s of wall time");
    assert!((summary.match_time_s - 3.0).abs() < 0.01, "{summary}");
    // About 30 ticks a second; a loaded machine (tests in parallel, a debug build) may leave some out.
    assert!(summary.ticks >= 60 && summary.ticks <= 91, "{summary}");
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
    assert!(summary.ticks >= 25, "play went on whatever the log did: {summary}");
    assert_eq!(summary.sink_drops["viewer"], summary.log_offered, "{summary}");
    assert_eq!(summary.log_messages + summary.log_dropped + summary.log_rejected, summary.log_offered, "{summary}");
    // The log is complete and readable whatever was dropped from it.
    let reader = recorder::LogReader::open(&path, recorder::ReadOptions::default()).unwrap();
    assert_eq!(reader.count() as u64, summary.log_messages);
}
