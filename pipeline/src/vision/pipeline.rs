//! One camera's vision: a frame in, detections out.

use super::blobs::{BlobStats, GrowLimits, HsvLut, adaptive_blobs, lut_blobs, ring_blobs};
use super::colour::{ColourCalibration, HsvCell, HsvTable, LabelId, NearestRegionTable, RgbLut};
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
    /// Circular mean hue of the cells drawn pink and green, degrees: how a marker found by the
    /// second look is told pink from green when its average colour has no marker label.
    marker_hues_deg: [(LabelId, f64); 2],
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
        let defined = table.defined_cells();
        let mean_hue = |label: LabelId| {
            let (x, y) = defined.iter().filter(|(_, l)| *l == label).fold((0.0, 0.0), |(x, y), (c, _)| {
                let a = (f64::from(c.hue) + 0.5) / 64.0 * std::f64::consts::TAU;
                let (s, c) = libm::sincos(a);
                (x + c, y + s)
            });
            libm::atan2(y, x).to_degrees().rem_euclid(360.0)
        };
        let marker_hues_deg = [(labels.pink, mean_hue(labels.pink)), (labels.green, mean_hue(labels.green))];
        Ok(Vision {
            table,
            lut,
            nearest,
            hsv,
            labels,
            marker_hues_deg,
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
        let (mut blob_msgs, mut robots, mut balls) =
            match_patterns(&blobs, camera, &self.table, self.labels, &self.layout, &self.matching);
        if self.mode == BlobMode::Adaptive
            && let Some(again) = self.second_look(&frame.data, w, camera, &blobs, &robots)
        {
            (blob_msgs, robots, balls) =
                match_patterns(&again, camera, &self.table, self.labels, &self.layout, &self.matching);
        }
        Ok(Detections {
            camera_id: frame.camera_id,
            frame_seq: frame.frame_seq,
            capture_ns: frame.capture_ns,
            blobs: blob_msgs,
            robots,
            balls,
        })
    }

    /// The blobs again, with the markers regrown in a ring around each team dot that no robot
    /// came of (see [`ring_blobs`]); `None` when every dot gave a robot.
    fn second_look(
        &self,
        rgb: &[u8],
        width_px: usize,
        camera: &CameraModel,
        blobs: &[BlobStats],
        robots: &[crate::RobotDetection],
    ) -> Option<Vec<BlobStats>> {
        let l = self.labels;
        let h = self.matching.robot_height_mm;
        let layout = &self.layout;
        let distance_mm = layout.markers[0].distance_mm;
        // Between the dot's rim and the markers' inner edge, and just past their outer edge.
        let inner_mm = 0.5 * (layout.team_dot_radius_mm + distance_mm - layout.marker_radius_mm);
        let outer_mm = distance_mm + layout.marker_radius_mm + 3.0;
        let mut rings: Vec<((f64, f64), f64, Vec<BlobStats>)> = Vec::new();
        for dot in blobs.iter().filter(|b| b.label == l.blue || b.label == l.yellow) {
            let c = dot.centroid_px();
            if robots.iter().any(|r| (r.image_x_px - c.0).hypot(r.image_y_px - c.1) < 1.0) {
                continue;
            }
            let Some(p) = camera.unproject(c, h) else { continue };
            // The image scale around the dot, least and most over four directions, so the ring
            // stays on the robot top wherever it is in the image.
            let scales: Vec<f64> = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]
                .iter()
                .filter_map(|d| camera.project([p[0] + 100.0 * d[0], p[1] + 100.0 * d[1], h]))
                .map(|q| (q.0 - c.0).hypot(q.1 - c.1) / 100.0)
                .collect();
            if scales.len() < 4 {
                continue;
            }
            let (least, most) = scales.iter().fold((f64::INFINITY, 0.0f64), |(a, b), s| (a.min(*s), b.max(*s)));
            let (inner_px, outer_px) = (inner_mm * most, outer_mm * least);
            let found = ring_blobs(rgb, width_px, &self.hsv, c, inner_px, outer_px, &self.grow)
                .into_iter()
                .map(|rb| {
                    let mut b = rb.stats;
                    let (hue, sat, value) = rb.hsv;
                    let drawn = self.table.get(HsvCell::of(hue, sat, value));
                    b.label = if drawn == l.pink || drawn == l.green {
                        drawn
                    } else {
                        let off = |m: f64| (hue - m + 540.0).rem_euclid(360.0) - 180.0;
                        let [(a, ha), (b2, hb)] = self.marker_hues_deg;
                        if off(ha).abs() <= off(hb).abs() { a } else { b2 }
                    };
                    b
                })
                .collect();
            rings.push((c, outer_px, found));
        }
        if rings.is_empty() {
            return None;
        }
        // The markers the first pass found inside a ring give way to the ring's own.
        let mut out: Vec<BlobStats> = blobs
            .iter()
            .filter(|b| {
                !((b.label == l.pink || b.label == l.green)
                    && rings.iter().any(|(c, r, _)| {
                        let m = b.centroid_px();
                        (m.0 - c.0).hypot(m.1 - c.1) <= *r
                    }))
            })
            .cloned()
            .collect();
        out.extend(rings.into_iter().flat_map(|(_, _, found)| found));
        Some(out)
    }
}
