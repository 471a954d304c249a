//! The camera model: a pinhole with one radial distortion coefficient, as
//! Tsai's calibration and SSL-Vision use, mapping field points (millimetres,
//! z up from the carpet) to image pixels and back at a given height.
//!
//! Frames: `camera_from_field` takes field coordinates to the camera frame
//! (x right in the image, y down, z along the optical axis). Distortion acts
//! on normalised image coordinates and runs forward, from the ideal point to
//! the one the sensor sees: `distorted = undistorted · (1 + κ₁ r_u²)`. Tsai
//! writes the inverse (`undistorted = distorted · (1 + κ₁ r_d²)`), so a κ₁
//! from a Tsai calibration converts before it is used here; to first order it
//! only changes sign. With κ₁ < 0 (barrel) the forward map turns back at
//! r_u² = 1/(3|κ₁|); points beyond that do not project.

use serde::{Deserialize, Serialize};

/// A calibrated camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CameraModel {
    /// Camera id.
    pub camera_id: u8,
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Focal length, pixels.
    pub focal_px: f64,
    /// Principal point x, pixels.
    pub principal_x_px: f64,
    /// Principal point y, pixels.
    pub principal_y_px: f64,
    /// Radial distortion coefficient on normalised coordinates.
    pub kappa1: f64,
    /// Rotation from the field frame to the camera frame, row-major 3×3.
    pub camera_from_field_rotation: [f64; 9],
    /// Optical centre in the field frame, millimetres.
    pub position_mm: [f64; 3],
}

impl CameraModel {
    /// A camera at `position_mm` looking straight down. With `yaw_rad` 0 the
    /// image x axis runs along field x and image y along field −y (the field
    /// seen from above); a yaw turns the image axes counter-clockwise.
    pub fn looking_down(
        camera_id: u8,
        position_mm: [f64; 3],
        yaw_rad: f64,
        (width_px, height_px): (u32, u32),
        focal_px: f64,
        kappa1: f64,
    ) -> CameraModel {
        let (s, c) = libm::sincos(yaw_rad);
        CameraModel {
            camera_id,
            width_px,
            height_px,
            focal_px,
            principal_x_px: f64::from(width_px) / 2.0,
            principal_y_px: f64::from(height_px) / 2.0,
            kappa1,
            // Camera x = (c, s, 0), camera y = (s, −c, 0), camera z = down.
            camera_from_field_rotation: [c, s, 0.0, s, -c, 0.0, 0.0, 0.0, -1.0],
            position_mm,
        }
    }

    /// The rotation from field to camera as a matrix.
    pub fn rotation(&self) -> nalgebra::Matrix3<f64> {
        nalgebra::Matrix3::from_row_slice(&self.camera_from_field_rotation)
    }

    /// Sets the rotation from field to camera.
    pub fn set_rotation(&mut self, r: &nalgebra::Matrix3<f64>) {
        self.camera_from_field_rotation = CameraModel::rotation_rows(r);
    }

    /// A rotation matrix as the row-major array this model stores.
    pub fn rotation_rows(r: &nalgebra::Matrix3<f64>) -> [f64; 9] {
        [r[(0, 0)], r[(0, 1)], r[(0, 2)], r[(1, 0)], r[(1, 1)], r[(1, 2)], r[(2, 0)], r[(2, 1)], r[(2, 2)]]
    }

    /// Field point to camera frame.
    pub fn camera_from_field(&self, p: [f64; 3]) -> [f64; 3] {
        let d = [p[0] - self.position_mm[0], p[1] - self.position_mm[1], p[2] - self.position_mm[2]];
        let r = &self.camera_from_field_rotation;
        [
            r[0] * d[0] + r[1] * d[1] + r[2] * d[2],
            r[3] * d[0] + r[4] * d[1] + r[5] * d[2],
            r[6] * d[0] + r[7] * d[1] + r[8] * d[2],
        ]
    }

    /// Field point to distorted pixel, or `None` behind the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<(f64, f64)> {
        let c = self.camera_from_field(p);
        if c[2] <= 1e-6 {
            return None;
        }
        let (xn, yn) = (c[0] / c[2], c[1] / c[2]);
        let r2 = xn * xn + yn * yn;
        if self.kappa1 < 0.0 && r2 * 3.0 * -self.kappa1 >= 1.0 {
            // Past the turning point the lens would fold the point back into the image.
            return None;
        }
        let k = 1.0 + self.kappa1 * r2;
        Some((self.principal_x_px + self.focal_px * xn * k, self.principal_y_px + self.focal_px * yn * k))
    }

    /// Whether a pixel lies inside the image.
    pub fn in_image(&self, (u, v): (f64, f64)) -> bool {
        u >= 0.0 && v >= 0.0 && u < f64::from(self.width_px) && v < f64::from(self.height_px)
    }

    /// Undistorts normalised coordinates by Newton's method on the radius.
    fn undistort(&self, xd: f64, yd: f64) -> (f64, f64) {
        let rd = (xd * xd + yd * yd).sqrt();
        if rd < 1e-12 || self.kappa1 == 0.0 {
            return (xd, yd);
        }
        // Solve ru (1 + κ ru²) = rd.
        let mut ru = rd;
        for _ in 0..20 {
            let f = ru * (1.0 + self.kappa1 * ru * ru) - rd;
            let df = 1.0 + 3.0 * self.kappa1 * ru * ru;
            let step = f / df;
            ru -= step;
            if step.abs() < 1e-14 {
                break;
            }
        }
        let s = ru / rd;
        (xd * s, yd * s)
    }

    /// Pixel to the field point at height `z_mm` seen there, or `None` if the
    /// ray does not reach that plane.
    pub fn unproject(&self, (u, v): (f64, f64), z_mm: f64) -> Option<[f64; 2]> {
        let (xn, yn) =
            self.undistort((u - self.principal_x_px) / self.focal_px, (v - self.principal_y_px) / self.focal_px);
        // Ray direction in the field frame: Rᵀ · (xn, yn, 1).
        let r = &self.camera_from_field_rotation;
        let d = [r[0] * xn + r[3] * yn + r[6], r[1] * xn + r[4] * yn + r[7], r[2] * xn + r[5] * yn + r[8]];
        if d[2].abs() < 1e-12 {
            return None;
        }
        let t = (z_mm - self.position_mm[2]) / d[2];
        if t <= 0.0 {
            return None;
        }
        Some([self.position_mm[0] + t * d[0], self.position_mm[1] + t * d[1]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn camera() -> CameraModel {
        CameraModel::looking_down(0, [-1225.0, 0.0, 4000.0], 0.3, (640, 480), 560.0, -0.12)
    }

    #[test]
    fn the_point_below_the_camera_is_the_principal_point() {
        let (u, v) = camera().project([-1225.0, 0.0, 0.0]).unwrap();
        assert!((u - 320.0).abs() < 1e-9 && (v - 240.0).abs() < 1e-9);
        let straight = CameraModel::looking_down(0, [0.0, 0.0, 4000.0], 0.0, (640, 480), 560.0, 0.0);
        let (u, v) = straight.project([100.0, 0.0, 0.0]).unwrap();
        assert!(u > 320.0 && (v - 240.0).abs() < 1e-9, "field x grows to the right of the image");
        let turned =
            CameraModel::looking_down(0, [0.0, 0.0, 4000.0], std::f64::consts::FRAC_PI_2, (640, 480), 560.0, 0.0);
        let (u, v) = turned.project([100.0, 0.0, 0.0]).unwrap();
        assert!((u - 320.0).abs() < 1e-9 && v > 240.0, "turned a quarter, field x runs down the image");
    }

    proptest! {
        /// Projecting and unprojecting at the same height gives the point back.
        #[test]
        fn project_unproject_round_trip(x in -2400.0f64..0.0, y in -1700.0f64..1700.0, z in 0.0f64..150.0) {
            let cam = camera();
            let px = cam.project([x, y, z]).unwrap();
            let back = cam.unproject(px, z).unwrap();
            prop_assert!((back[0] - x).abs() < 1e-6 && (back[1] - y).abs() < 1e-6, "{back:?} vs {x} {y}");
        }
    }
}
