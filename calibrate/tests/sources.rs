//! Where frames come from: PNG files as `wingers sim render` writes them, and
//! camera frames of a recorded log with the preset and calibration of its
//! metadata; and the errors that name what is wrong.

mod common;

use calibrate::{Options, open};
use pipeline::TimeNs;
use std::path::PathBuf;

fn options() -> Options {
    Options {
        image: None,
        log: None,
        camera_id: 0,
        time: TimeNs(0),
        preset: "small-2005".into(),
        calibration: PathBuf::from("/nonexistent/calibration.toml"),
    }
}

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join(path)
}

#[test]
fn a_rendered_png_reads_back_as_the_frame_that_was_written() {
    let (frame, _, _) = common::lights_off_frame();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lights-off.png");
    recorder::sim::write_png(&frame, &path).unwrap();
    let read = calibrate::load_png(&path, 0).unwrap();
    assert_eq!((read.width_px, read.height_px), (640, 480));
    assert_eq!(read.data, frame.data);
    let session = open(&Options { image: Some(path), ..options() }).unwrap();
    assert!(session.calibration().regions.is_empty(), "no file: an empty calibration");
    assert_eq!(session.calibration().labels.len(), 8);
}

#[test]
fn a_logged_frame_comes_with_its_preset_and_calibration() {
    let log = repo("logs/rendered-small-centre-1s.mcap");
    let mut session =
        open(&Options { log: Some(log), camera_id: 1, time: TimeNs::from_millis(500), ..options() }).unwrap();
    let f = session.frame();
    assert_eq!((f.camera_id, f.width_px, f.height_px), (1, 160, 120));
    assert!(f.capture_ns >= TimeNs::from_millis(500));
    assert!(!session.calibration().cells.is_empty() || !session.calibration().regions.is_empty());
    let preview = session.preview();
    assert!(preview.vision_error.is_none(), "{:?}", preview.vision_error);
    assert!(!preview.detections.as_ref().unwrap().blobs.is_empty());
}

#[test]
fn bad_sources_are_errors_that_say_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let err = open(&options()).unwrap_err().to_string();
    assert!(err.contains("--image") && err.contains("--log"), "{err}");
    let missing = dir.path().join("missing.png");
    let err = open(&Options { image: Some(missing), ..options() }).unwrap_err().to_string();
    assert!(err.contains("missing.png") && err.contains("cannot read"), "{err}");
    let not_png = dir.path().join("text.png");
    std::fs::write(&not_png, "hello").unwrap();
    let err = open(&Options { image: Some(not_png), ..options() }).unwrap_err().to_string();
    assert!(err.contains("text.png") && err.contains("PNG"), "{err}");
    let detections_only = repo("logs/small-2005-yellow-12s.mcap");
    let err = open(&Options { log: Some(detections_only), ..options() }).unwrap_err().to_string();
    assert!(err.contains("/camera/0/image") && err.contains("detection-level"), "{err}");
    let log = repo("logs/rendered-small-centre-1s.mcap");
    let err =
        open(&Options { log: Some(log), time: TimeNs::from_millis(60_000), ..options() }).unwrap_err().to_string();
    assert!(err.contains("at or after 60.000 s") && err.contains("/camera/1/image"), "{err}");
}
