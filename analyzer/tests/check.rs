//! `check` on the golden corpus in `logs/`: that it can fail (a changed
//! pipeline constant, one altered message) and says where, that it passes
//! when nothing changed, that blessing is deterministic, and that logs it
//! cannot re-run are refused or skipped with the reason.
//!
//! The tests take a golden log blessed afresh into a temporary folder, so
//! they hold while the pipeline is being changed and the corpus awaits its
//! re-blessing; that the stored logs themselves are current is what CI's
//! `wingers check logs/*.mcap` step shows. Matches made by the binary are
//! checked in `tests/cli.rs`.

use analyzer::{AnalyzerError, CheckOptions, Tolerances, bless_log, check_log, check_logs};
use pipeline::Message;
use recorder::{LogEntry, LogMeta, LogReader, LogWriter, ReadOptions, WriterOptions};
use std::path::{Path, PathBuf};

/// The detection-level Small Size 2005 match (our team yellow).
const SMALL: &str = "small-2005-yellow-12s.mcap";
/// The rendered match.
const RENDERED: &str = "rendered-small-centre-1s.mcap";

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../logs").join(name)
}

fn quiet(_: i64) {}

/// A golden log played again by this build, in `dir`.
fn fresh(dir: &Path, name: &str) -> PathBuf {
    let log = dir.join(name);
    std::fs::copy(golden(name), &log).unwrap();
    bless_log(&log, "0.0.0", "test", &quiet).unwrap();
    log
}

/// Copies a log message by message, letting `meta` and `alter` change it on the way.
fn copy(src: &Path, dst: &Path, meta: impl FnOnce(&mut LogMeta), mut alter: impl FnMut(&mut LogEntry)) {
    let mut reader = LogReader::open(src, ReadOptions::default()).unwrap();
    let mut m = reader.meta().cloned().unwrap();
    meta(&mut m);
    let writer = LogWriter::create(dst, &m, WriterOptions::default()).unwrap();
    for entry in &mut reader {
        let mut entry = entry.unwrap();
        alter(&mut entry);
        writer.write(entry).unwrap();
    }
    writer.finish().unwrap();
}

/// The `/world` messages of a log, in order.
fn worlds(path: &Path) -> Vec<LogEntry> {
    let options = ReadOptions { topics: Some(["/world".to_owned()].into()), ..ReadOptions::default() };
    LogReader::open(path, options).unwrap().map(Result::unwrap).collect()
}

#[test]
fn a_changed_kalman_noise_fails_at_the_first_changed_message() {
    let dir = tempfile::tempdir().unwrap();
    let log = fresh(dir.path(), SMALL);
    let new_log = dir.path().join("new.mcap");
    let sigma = pipeline::tracking::TrackingConfig::default().robot_position_sigma_mm;
    let options = CheckOptions {
        config_edits: vec![("world.tracking.robot_position_sigma_mm".into(), (sigma * 4.0).into())],
        write: Some(new_log.clone()),
        ..CheckOptions::default()
    };
    let report = check_log(&log, &options, &quiet).unwrap();
    assert!(!report.identical(), "{report}");
    let (topic, first) = report.first_divergence().unwrap();
    // The filter's noise changes the world first; what the AI and planner make of it follows.
    assert_eq!(topic, "/world", "{report}");
    assert!(first.at.starts_with("tick "), "{report}");
    assert!(first.field.path.starts_with("robots[") || first.field.path.starts_with("ball"), "{report}");
    assert_ne!(first.field.old, first.field.new);
    // Independently: the first /world message that differs between the log and the re-run is the one named.
    let (old, new) = (worlds(&log), worlds(&new_log));
    assert_eq!(old.len(), new.len());
    let changed = old.iter().zip(&new).find(|(a, b)| a.message != b.message).unwrap().0;
    assert_eq!(changed.receive_ns.0, first.receive_ns, "{report}");
    let text = report.to_string();
    assert!(
        text.contains("DIFFERS") && text.contains(&format!("first divergence: /world {}", first.field.path)),
        "{text}"
    );
    // The constant restored: the same log passes.
    let restored = check_log(&log, &CheckOptions::default(), &quiet).unwrap();
    assert!(restored.identical(), "{restored}");
}

#[test]
fn unchanged_golden_logs_pass_and_foreign_ones_are_skipped_in_input_order() {
    let dir = tempfile::tempdir().unwrap();
    let logs = [golden("sample-2cam-160x120.mcap"), fresh(dir.path(), SMALL)];
    let results = check_logs(&logs, &CheckOptions::default(), &quiet);
    let sample = results[0].as_ref().unwrap();
    assert!(sample.skipped.as_ref().is_some_and(|r| r.contains("pipeline_config")), "{sample}");
    assert!(!sample.identical());
    let small = results[1].as_ref().unwrap();
    assert!(small.identical(), "{small}");
    assert!(small.compared > 1000 && small.inputs > 1000, "{small}");
    assert!(small.topics.iter().any(|t| t.topic == "/ai/commands" && t.compared > 300), "{small}");
    assert!(small.to_string().contains("identical"));
    // Each stage's thread has its CPU time taken (Linux gives every thread its own clock).
    let cpu = small.cpu;
    assert!(cpu.read_s > 0.0 && cpu.pipeline_s > 0.0 && cpu.compare_s > 0.0 && cpu.vision_s == 0.0, "{cpu:?}");
    assert!(cpu.ceiling(small.match_s, 2).is_some_and(|c| c.is_finite() && c > 0.0), "{cpu:?}");
}

#[test]
fn one_altered_output_message_fails_at_that_message_and_a_tolerance_covers_it() {
    let dir = tempfile::tempdir().unwrap();
    let altered = dir.path().join("altered.mcap");
    let mut seen = 0;
    let mut changed = None;
    copy(
        &fresh(dir.path(), SMALL),
        &altered,
        |_| {},
        |entry| {
            if let Message::Commands(c) = &mut entry.message {
                seen += 1;
                if seen >= 100 && changed.is_none() && c.commands.len() > 1 {
                    c.commands[1].forward_mm_per_s += 0.25;
                    changed = Some((entry.receive_ns, c.commands[1].forward_mm_per_s));
                }
            }
        },
    );
    let (at_ns, value) = changed.unwrap();
    let report = check_log(&altered, &CheckOptions::default(), &quiet).unwrap();
    assert_eq!((report.differing, report.missing, report.extra), (1, 0, 0), "{report}");
    let (topic, first) = report.first_divergence().unwrap();
    assert_eq!((topic, first.field.path.as_str()), ("/ai/commands", "commands[1].forward_mm_per_s"));
    assert_eq!(first.receive_ns, at_ns.0);
    assert_eq!(first.field.old, Some(value.into()));
    assert_eq!(first.field.new.as_ref().and_then(|v| v.as_f64()), Some(value - 0.25));

    let tolerances = Tolerances::parse(&["commands.commands.forward_mm_per_s=0.3"]).unwrap();
    let loose = check_log(&altered, &CheckOptions { tolerances, ..CheckOptions::default() }, &quiet).unwrap();
    assert!(loose.identical(), "{loose}");
}

#[test]
fn another_log_format_is_refused_naming_both_versions() {
    let dir = tempfile::tempdir().unwrap();
    let newer = dir.path().join("newer.mcap");
    copy(&golden(SMALL), &newer, |m| m.format_version = recorder::LOG_FORMAT_VERSION + 1, |_| {});
    let err = check_log(&newer, &CheckOptions::default(), &quiet).unwrap_err();
    assert!(matches!(err, AnalyzerError::FormatVersion { .. }), "{err}");
    let text = err.to_string();
    let (found, reads) = (recorder::LOG_FORMAT_VERSION + 1, recorder::LOG_FORMAT_VERSION);
    assert!(
        text.contains("newer.mcap") && text.contains(&format!("format {found}, this build reads {reads}")),
        "{text}"
    );
}

#[test]
fn a_rendered_log_without_its_calibration_is_refused_with_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let bare = dir.path().join("bare.mcap");
    copy(&golden(RENDERED), &bare, |m| m.calibration_toml.clear(), |_| {});
    let text = check_log(&bare, &CheckOptions::default(), &quiet).unwrap_err().to_string();
    assert!(text.contains("bare.mcap") && text.contains("calibration") && text.contains("--bless"), "{text}");
}

#[test]
fn bless_without_the_match_recipe_fails_and_keeps_the_old_log() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("old.mcap");
    copy(&golden(SMALL), &log, |m| drop(m.extra.remove("stability")), |_| {});
    let before = std::fs::read(&log).unwrap();
    let text = bless_log(&log, "0.0.0", "test", &quiet).unwrap_err().to_string();
    assert!(text.contains("old.mcap") && text.contains("extra.stability"), "{text}");
    assert_eq!(std::fs::read(&log).unwrap(), before);
    let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(leftovers.len(), 1, "{leftovers:?}");
}

#[test]
fn blessing_twice_changes_no_message() {
    let dir = tempfile::tempdir().unwrap();
    let log = fresh(dir.path(), SMALL);
    let report = bless_log(&log, "0.0.0", "test", &quiet).unwrap();
    assert_eq!(report.changed(), 0, "{report}");
    assert!(report.topics.iter().any(|t| t.topic == "/sim/truth" && t.compared > 300), "{report}");
    assert!(report.to_string().contains("no message changed"), "{report}");
}
