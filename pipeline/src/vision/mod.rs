//! Vision: from a camera frame to blobs, robots and balls.
//!
//! So far: the colour calibration of the seed — an HSV table of labels that
//! a person draws per saturation slice, the RGB lookup table built from it
//! once, and the fully mapped nearest-region table that gives every HSV
//! cell a label — and blobs, found both the plain lookup-table way and the
//! seed's optimistically expanding way.

mod blobs;
mod calibrate;
mod colour;
mod patterns;
mod pipeline;
mod ssl_vision;

pub use blobs::{BlobStats, GrowLimits, HsvLut, RingBlob, adaptive_blobs, lut_blobs, ring_blobs};
pub use calibrate::{Calibration, find_calibration_dots, tsai_coplanar, tsai_two_heights};
pub use colour::{
    ColourCalibration, ColourLabel, HsvCell, HsvRegion, HsvTable, LabelId, NO_LABEL, NearestRegionTable, RgbLut,
    rgb_to_hsv,
};
pub use patterns::{MatchLimits, PatternLabels, match_patterns};
pub use pipeline::{BlobMode, Vision};
pub use ssl_vision::{SslVisionCamera, from_ssl_vision, to_ssl_vision};
