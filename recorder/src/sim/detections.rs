//! Detection-level vision: what a good vision system reports, without
//! rendering — truth plus noise, misses and delay (design §5 figures).

use super::geom::V2;
use pipeline::{BallDetection, CameraModel, Detections, RobotDetection, SeededRng, SimTruth, TimeNs};

/// Noise of detection-level vision.
#[derive(Debug, Clone, PartialEq)]
pub struct VisionNoise {
    /// Robot position noise, one sigma, millimetres.
    pub robot_sigma_mm: f64,
    /// Robot heading noise, one sigma, radians.
    pub heading_sigma_rad: f64,
    /// Ball position noise, one sigma, millimetres.
    pub ball_sigma_mm: f64,
    /// Share of robots missed in a frame.
    pub robot_miss: f64,
    /// Share of balls missed in a frame.
    pub ball_miss: f64,
    /// Capture to delivery.
    pub delay: TimeNs,
}

impl VisionNoise {
    /// The ER-Force simulator's "Realistic" figures.
    pub fn realistic() -> VisionNoise {
        VisionNoise {
            robot_sigma_mm: 1.3,
            heading_sigma_rad: 0.01,
            ball_sigma_mm: 1.0,
            robot_miss: 0.02,
            ball_miss: 0.05,
            delay: TimeNs::from_millis(35),
        }
    }

    /// What `camera` reports of `truth` in frame `frame_seq` (robot tops at `robot_height_mm`).
    pub fn observe(
        &self,
        camera: &CameraModel,
        frame_seq: u32,
        capture_ns: TimeNs,
        truth: &SimTruth,
        robot_height_mm: f64,
        rng: &mut SeededRng,
    ) -> Detections {
        let mut robots = Vec::new();
        for r in &truth.robots {
            if !r.visible_to_cameras.contains(&camera.camera_id) || rng.chance(self.robot_miss) {
                continue;
            }
            let p = V2::new(r.x_mm + rng.gaussian(self.robot_sigma_mm), r.y_mm + rng.gaussian(self.robot_sigma_mm));
            let (u, v) = camera.project([p.x, p.y, robot_height_mm]).unwrap_or((0.0, 0.0));
            robots.push(RobotDetection {
                team: r.team,
                robot_id: r.robot_id,
                x_mm: p.x,
                y_mm: p.y,
                heading_rad: super::geom::wrap_angle(r.heading_rad + rng.gaussian(self.heading_sigma_rad)),
                confidence: 1.0,
                image_x_px: u,
                image_y_px: v,
            });
        }
        let mut balls = Vec::new();
        let b = &truth.ball;
        if b.visible_to_cameras.contains(&camera.camera_id) && !rng.chance(self.ball_miss) {
            let p = V2::new(b.x_mm + rng.gaussian(self.ball_sigma_mm), b.y_mm + rng.gaussian(self.ball_sigma_mm));
            let (u, v) = camera.project([p.x, p.y, b.z_mm]).unwrap_or((0.0, 0.0));
            balls.push(BallDetection {
                x_mm: p.x,
                y_mm: p.y,
                confidence: 1.0,
                area_px: 0,
                image_x_px: u,
                image_y_px: v,
            });
        }
        robots.sort_by_key(|r| (r.team, r.robot_id));
        Detections { camera_id: camera.camera_id, frame_seq, capture_ns, blobs: Vec::new(), robots, balls }
    }
}
