//! Offline: the whole log's detections through the tracker, then a
//! Rauch–Tung–Striebel pass backwards over every track, for match statistics.

use super::filter::smooth_axis;
use super::tracker::{Tracker, TrackingConfig, TrackingCounters};
use crate::{Detections, FieldGeometry, Team, TimeNs};
use serde::{Deserialize, Serialize};

/// One smoothed moment of a track.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SmoothedSample {
    /// Capture time of the detection it stands at.
    pub t_ns: TimeNs,
    /// Field x, millimetres.
    pub x_mm: f64,
    /// Field y, millimetres.
    pub y_mm: f64,
    /// Velocity along x, millimetres per second.
    pub vx_mm_per_s: f64,
    /// Velocity along y, millimetres per second.
    pub vy_mm_per_s: f64,
    /// Heading, radians in (-π, π] (0 for the ball).
    pub heading_rad: f64,
    /// Turn rate, radians per second (0 for the ball).
    pub omega_rad_per_s: f64,
    /// One-sigma position uncertainty, millimetres.
    pub position_sigma_mm: f64,
}

/// One life of a track (from birth to death or relocation), smoothed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SmoothedTrack {
    /// The robot (team, id), or `None` for the ball.
    pub robot: Option<(Team, u8)>,
    /// Samples in time order.
    pub samples: Vec<SmoothedSample>,
}

/// A whole log's tracks, smoothed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SmoothedLog {
    /// Every track life, robots by team and id then ball lives, each in time order.
    pub tracks: Vec<SmoothedTrack>,
    /// What the forward pass refused or repaired.
    pub counters: TrackingCounters,
}

/// Runs the tracker over `detections` (in the order they were received) and smooths every track.
///
/// ```
/// use pipeline::tracking::{TrackingConfig, smooth_detections};
/// use pipeline::{Detections, FieldGeometry, RobotDetection, Team, TimeNs};
///
/// let frames: Vec<Detections> = (0..30)
///     .map(|k| Detections {
///         camera_id: 0,
///         frame_seq: k,
///         capture_ns: TimeNs(i64::from(k) * 16_666_667),
///         blobs: vec![],
///         robots: vec![RobotDetection {
///             team: Team::Blue, robot_id: 1, x_mm: 10.0 * f64::from(k), y_mm: 0.0, heading_rad: 0.0,
///             confidence: 1.0, image_x_px: 0.0, image_y_px: 0.0,
///         }],
///         balls: vec![],
///     })
///     .collect();
/// let log = smooth_detections(&TrackingConfig::default(), &FieldGeometry::small_2005(), &frames);
/// assert_eq!(log.tracks.len(), 1);
/// assert!((log.tracks[0].samples[10].vx_mm_per_s - 600.0).abs() < 1.0);
/// ```
pub fn smooth_detections(config: &TrackingConfig, field: &FieldGeometry, detections: &[Detections]) -> SmoothedLog {
    let mut tracker = Tracker::new(config.clone(), field.clone());
    tracker.record();
    for d in detections {
        tracker.on_detections(d);
    }
    let counters = tracker.counters().clone();
    let mut tracks: Vec<SmoothedTrack> = tracker
        .take_histories()
        .into_iter()
        .filter_map(|h| {
            let wraps = [false, false, true];
            let axes: Vec<_> = h.axes.iter().enumerate().map(|(i, a)| smooth_axis(a, wraps[i])).collect();
            let times: Vec<TimeNs> = h.axes.first()?.iter().map(|s| s.time_ns).collect();
            let samples = times
                .iter()
                .enumerate()
                .map(|(k, t)| {
                    let (x, px) = axes[0][k];
                    let (y, py) = axes[1][k];
                    let (heading, omega) = axes.get(2).map_or((0.0, 0.0), |a| (a[k].0[0], a[k].0[1]));
                    SmoothedSample {
                        t_ns: *t,
                        x_mm: x[0],
                        y_mm: y[0],
                        vx_mm_per_s: x[1],
                        vy_mm_per_s: y[1],
                        heading_rad: heading,
                        omega_rad_per_s: omega,
                        position_sigma_mm: libm::sqrt((px[(0, 0)] + py[(0, 0)]).max(0.0) / 2.0),
                    }
                })
                .collect();
            Some(SmoothedTrack { robot: h.robot, samples })
        })
        .collect();
    // Robots by team and id then balls, each life by its start: the same order whatever the finishing order was.
    tracks.sort_by_key(|t| (t.robot.is_none(), t.robot, t.samples.first().map(|s| s.t_ns)));
    SmoothedLog { tracks, counters }
}
