//! One camera's vision: a frame in, detections out.

use super::blobs::{GrowLimits, HsvLut, adaptive_blobs, lut_blobs};
use super::colour::{ColourCalibration, HsvTable, NearestRegionTable, RgbLut};
use super::patterns::{MatchLimits, PatternLabels, match_patterns};
use crate::{CameraFrame, CameraModel, Detections, PatternLayout, PipelineError, PixelFormat};

/// Which blob finder to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum BlobMode {
    /// The seed's optimistically expanding blobs.
    Adaptive,
    /// Plain lookup-table segmentation and connected components.
    LookupTable,
}

/// Vision for a set of cameras, with its tables built once.
pub struct Vision {
    table: HsvTable,
    lut: RgbLut,
    nearest: NearestRegionTable,
    hsv: HsvLut,
    labels: PatternLabels,
    cameras: Vec<CameraModel>,
    layout: PatternLayout,
    /// Growth limits of the adaptive finder.
    pub grow: GrowLimits,
    /// Pattern matcher limits.
    pub matching: MatchLimits,
    /// The blob finder in use.
    pub mode: BlobMode,
}

impl Vision {
    /// Builds the tables from a calibration.
    pub fn new(
        calibration: &ColourCalibration,
        cameras: Vec<CameraModel>,
        layout: PatternLayout,
    ) -> Result<Vision, String> {
        let table = calibration.table()?;
        let lut = RgbLut::build(&table);
        let nearest = NearestRegionTable::build(&table);
        let hsv = HsvLut::build(&table);
        let labels = PatternLabels::from_table(&table)?;
        Ok(Vision {
            table,
            lut,
            nearest,
            hsv,
            labels,
            cameras,
            layout,
            grow: GrowLimits::default(),
            matching: MatchLimits::default(),
            mode: BlobMode::Adaptive,
        })
    }

    /// Detections of several frames (one per camera, say), processed in
    /// parallel. Each frame is independent of the others and the results come
    /// back in the order of `frames`, so the thread count never changes them.
    pub fn process_all(&self, frames: &[&CameraFrame]) -> Vec<Result<Detections, PipelineError>> {
        use rayon::prelude::*;
        frames.par_iter().map(|f| self.process(f)).collect()
    }

    /// Blobs, robots and balls of one frame.
    pub fn process(&self, frame: &CameraFrame) -> Result<Detections, PipelineError> {
        frame.validate()?;
        if frame.pixel_format != PixelFormat::Rgb8 {
            return Err(PipelineError::UnsupportedFrame {
                camera_id: frame.camera_id,
                reason: format!("vision reads rgb8 frames, this one is {}", frame.pixel_format.name()),
            });
        }
        let camera = self.cameras.iter().find(|c| c.camera_id == frame.camera_id).ok_or_else(|| {
            PipelineError::UnsupportedFrame {
                camera_id: frame.camera_id,
                reason: "no calibration for this camera".into(),
            }
        })?;
        if (camera.width_px, camera.height_px) != (frame.width_px, frame.height_px) {
            return Err(PipelineError::UnsupportedFrame {
                camera_id: frame.camera_id,
                reason: format!(
                    "frame is {}x{}, the camera was calibrated at {}x{}",
                    frame.width_px, frame.height_px, camera.width_px, camera.height_px
                ),
            });
        }
        let w = frame.width_px as usize;
        let blobs = match self.mode {
            BlobMode::Adaptive => adaptive_blobs(&frame.data, w, &self.hsv, &self.table, &self.nearest, &self.grow),
            BlobMode::LookupTable => lut_blobs(&frame.data, w, &self.lut, self.grow.min_area_px),
        };
        let (blobs, robots, balls) =
            match_patterns(&blobs, camera, &self.table, self.labels, &self.layout, &self.matching);
        Ok(Detections {
            camera_id: frame.camera_id,
            frame_seq: frame.frame_seq,
            capture_ns: frame.capture_ns,
            blobs,
            robots,
            balls,
        })
    }
}
