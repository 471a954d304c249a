//! Tracking: detection frames from every camera become one set of robot and
//! ball tracks, each degree of freedom (x, y, heading; the ball's x, y) its
//! own linear Kalman filter on position and velocity ([`AxisFilter`], built
//! on `adskalman`), as the 2005 Wingers tracker did.
//!
//! [`Tracker`] takes [`Detections`](crate::Detections) one frame at a time
//! and refuses, and counts in [`TrackingCounters`], what would corrupt a
//! filter: repeated frames (same camera and frame number), frames older than
//! the camera's last, NaN and infinite numbers, positions far outside the
//! walls, detections outside their track's Mahalanobis gate, and one id read
//! on top of another robot's track. A track is born after a few consistent
//! detections, dies after a timeout without any, and moves when several
//! consistent outliers say it is elsewhere. Detections from two cameras in
//! their overlap update the same track; each camera's small offset from the
//! others is learned there, so a robot crossing the seam does not jump.
//!
//! [`smooth_detections`] runs a whole log through the tracker and smooths
//! every track backwards (Rauch–Tung–Striebel), for match statistics.
//! Prediction to the tick time lives in [`crate::world`].

mod filter;
mod smooth;
mod tracker;

pub(crate) use filter::seconds_between;
pub use filter::{AxisFilter, FilterRejection, wrap_angle};
pub use smooth::{SmoothedLog, SmoothedSample, SmoothedTrack, smooth_detections};
pub use tracker::{BallTrack, CommandedMotion, CommandedShift, RobotTrack, Tracker, TrackingConfig, TrackingCounters};
