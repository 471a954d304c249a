use crate::{Team, TimeNs};
use serde::{Deserialize, Serialize};

/// Vision output for one camera frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Detections {
    /// The camera that took the frame.
    pub camera_id: u8,
    /// The frame's sequence number.
    pub frame_seq: u32,
    /// The frame's capture time.
    pub capture_ns: TimeNs,
    /// Colour blobs kept after filtering, sorted by label then area (largest first).
    pub blobs: Vec<Blob>,
    /// Robots matched from marker patterns, sorted by team then robot id.
    pub robots: Vec<RobotDetection>,
    /// Ball candidates, most confident first.
    pub balls: Vec<BallDetection>,
}

/// A connected region of one colour label.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Blob {
    /// Colour label name from the calibration (for example `orange`, `pink`).
    pub label: String,
    /// Sub-pixel centroid, image x in pixels.
    pub centroid_x_px: f64,
    /// Sub-pixel centroid, image y in pixels.
    pub centroid_y_px: f64,
    /// Pixel count.
    pub area_px: u32,
    /// Bounding box, inclusive, image pixels: left, top, right, bottom.
    pub bbox_px: [u32; 4],
}

/// A robot found in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RobotDetection {
    /// Team, from the centre marker.
    pub team: Team,
    /// Robot id, from the marker pattern.
    pub robot_id: u8,
    /// Field x of the robot centre, millimetres.
    pub x_mm: f64,
    /// Field y of the robot centre, millimetres.
    pub y_mm: f64,
    /// Heading in the field frame, radians in (-π, π].
    pub heading_rad: f64,
    /// Pattern match confidence in [0, 1].
    pub confidence: f64,
    /// Image x of the centre marker, pixels.
    pub image_x_px: f64,
    /// Image y of the centre marker, pixels.
    pub image_y_px: f64,
}

/// A ball candidate found in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct BallDetection {
    /// Field x, millimetres, at ball-centre height.
    pub x_mm: f64,
    /// Field y, millimetres, at ball-centre height.
    pub y_mm: f64,
    /// Confidence in [0, 1].
    pub confidence: f64,
    /// Blob area, pixels.
    pub area_px: u32,
    /// Image x, pixels.
    pub image_x_px: f64,
    /// Image y, pixels.
    pub image_y_px: f64,
}
