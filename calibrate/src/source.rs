//! Where the frame to calibrate comes from: a PNG file, or a camera frame of
//! a recorded log (with the preset and calibration in its metadata).

use crate::CalibrateError;
use crate::session::FrameSource;
use pipeline::vision::ColourCalibration;
use pipeline::{CameraFrame, Message, PixelFormat, TimeNs};
use recorder::sim::Preset;
use recorder::{LogReader, ReadOptions};
use std::path::Path;

/// Reads an 8-bit PNG (RGB, RGBA, grey, palette) into an RGB frame of camera `camera_id`.
pub fn load_png(path: &Path, camera_id: u8) -> Result<CameraFrame, CalibrateError> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| CalibrateError::Io {
        path: name.clone(),
        action: "read",
        source,
    })?;
    let bad = |reason: String| CalibrateError::BadImage { path: name.clone(), reason };
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::normalize_to_color8());
    let mut reader = decoder.read_info().map_err(|e| bad(e.to_string()))?;
    let size = reader.output_buffer_size().ok_or_else(|| bad("the image is too large".into()))?;
    let mut buf = vec![0; size];
    let info = reader.next_frame(&mut buf).map_err(|e| bad(e.to_string()))?;
    let bytes = &buf[..info.buffer_size()];
    let data: Vec<u8> = match info.color_type {
        png::ColorType::Rgb => bytes.to_vec(),
        png::ColorType::Rgba => bytes.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect(),
        png::ColorType::Grayscale => bytes.iter().flat_map(|&g| [g, g, g]).collect(),
        png::ColorType::GrayscaleAlpha => bytes.chunks_exact(2).flat_map(|p| [p[0], p[0], p[0]]).collect(),
        other => return Err(bad(format!("colour type {other:?} after expansion"))),
    };
    if info.width == 0 || info.height == 0 {
        return Err(bad("the image is empty".into()));
    }
    Ok(CameraFrame {
        camera_id,
        frame_seq: 0,
        capture_ns: TimeNs(0),
        width_px: info.width,
        height_px: info.height,
        pixel_format: PixelFormat::Rgb8,
        data: data.into(),
    })
}

/// A PNG of camera `camera_id` of `preset` (a built-in name or a preset file).
pub fn from_image(path: &Path, preset: &str, camera_id: u8) -> Result<(CameraFrame, FrameSource), CalibrateError> {
    let frame = load_png(path, camera_id)?;
    let preset = Preset::load(preset)?;
    let description =
        path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| path.display().to_string());
    Ok((frame, FrameSource { description, preset }))
}

/// The first frame of camera `camera_id` at or after `time` in a log, the
/// preset from its metadata and the colour calibration it was recorded
/// with (if it holds one).
pub fn from_log(
    path: &Path,
    camera_id: u8,
    time: TimeNs,
) -> Result<(CameraFrame, FrameSource, Option<ColourCalibration>), CalibrateError> {
    let name = path.display().to_string();
    let topic = format!("/camera/{camera_id}/image");
    let options = ReadOptions { topics: Some([topic.clone()].into()), start_ns: Some(time), end_ns: None };
    let mut reader = LogReader::open(path, options)?;
    let meta = reader.meta().cloned().ok_or_else(|| CalibrateError::NoFrame {
        path: name.clone(),
        reason: "the log has no wingers metadata record, so its cameras are unknown".into(),
    })?;
    let preset = Preset::from_toml(&meta.config_toml, &format!("{name}: metadata config"))?;
    let calibration = if meta.calibration_toml.trim().is_empty() {
        None
    } else {
        Some(recorder::calibration::parse(&meta.calibration_toml, &format!("{name}: metadata calibration"))?)
    };
    let frame = loop {
        match reader.next() {
            None => {
                let cameras: Vec<String> = reader
                    .channels()
                    .values()
                    .filter(|c| c.topic.ends_with("/image"))
                    .map(|c| c.topic.clone())
                    .collect();
                return Err(CalibrateError::NoFrame {
                    path: name,
                    reason: format!(
                        "no frame on {topic} at or after {:.3} s; its image topics: {}",
                        time.as_secs_f64(),
                        if cameras.is_empty() {
                            "none (a detection-level log?)".to_owned()
                        } else {
                            cameras.join(", ")
                        }
                    ),
                });
            }
            Some(entry) => {
                if let Message::CameraFrame(frame) = entry?.message {
                    break frame;
                }
            }
        }
    };
    let description = format!(
        "{} camera {camera_id} at {:.3} s",
        path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or(name),
        frame.capture_ns.as_secs_f64()
    );
    Ok((frame, FrameSource { description, preset }, calibration))
}
