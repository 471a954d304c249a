//! Vision: from a camera frame to blobs, robots and balls.
//!
//! So far: the colour calibration of the seed — an HSV table of labels that
//! a person draws per saturation slice, the RGB lookup table built from it
//! once, and the fully mapped nearest-region table that gives every HSV
//! cell a label.

mod colour;

pub use colour::{
    ColourLabel, HsvCell, HsvRegion, HsvTable, LabelId, NO_LABEL, NearestRegionTable, RgbLut, rgb_to_hsv,
};
