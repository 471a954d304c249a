//! Camera parameters as SSL-Vision publishes them (`SSL_GeometryCameraCalibration`),
//! so a calibration moves between wingers and SSL-Vision.
//!
//! SSL-Vision's model differs from ours in two places. Its rotation is a
//! quaternion taking field to camera, stored as q0, q1, q2 (vector part) and
//! q3 (scalar part), with `tx, ty, tz` the field origin in the camera frame.
//! Its distortion runs the other way: `undistorted = distorted · (1 + d r_d²)`
//! on normalised coordinates, where ours is `distorted = undistorted · (1 +
//! κ₁ r_u²)`. The conversion fits one to the other by least squares over the
//! radii of the image and says how far apart the two end up, in pixels.

use crate::CameraModel;
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// SSL-Vision's camera calibration message, field for field (millimetres, pixels).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct SslVisionCamera {
    /// Camera id.
    pub camera_id: u32,
    /// Focal length, pixels.
    pub focal_length: f64,
    /// Principal point x, pixels.
    pub principal_point_x: f64,
    /// Principal point y, pixels.
    pub principal_point_y: f64,
    /// Radial distortion, SSL-Vision's sense.
    pub distortion: f64,
    /// Quaternion x.
    pub q0: f64,
    /// Quaternion y.
    pub q1: f64,
    /// Quaternion z.
    pub q2: f64,
    /// Quaternion w.
    pub q3: f64,
    /// Field origin in the camera frame, x.
    pub tx: f64,
    /// Field origin in the camera frame, y.
    pub ty: f64,
    /// Field origin in the camera frame, z.
    pub tz: f64,
    /// Camera position in the field, x.
    pub derived_camera_world_tx: f64,
    /// Camera position in the field, y.
    pub derived_camera_world_ty: f64,
    /// Camera position in the field, z.
    pub derived_camera_world_tz: f64,
    /// Image width.
    pub pixel_image_width: u32,
    /// Image height.
    pub pixel_image_height: u32,
}

/// The radii (normalised) the distortion conversion is fitted over: out to the image corner.
fn radii(m: (u32, u32, f64)) -> Vec<f64> {
    let corner = (f64::from(m.0).hypot(f64::from(m.1)) / 2.0) / m.2;
    (1..=64).map(|k| corner * f64::from(k) / 64.0).collect()
}

/// Converts a camera, and returns the largest pixel gap the distortion conversion leaves.
pub fn to_ssl_vision(model: &CameraModel) -> (SslVisionCamera, f64) {
    let r = model.rotation();
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_eps(&r, 1e-12, 100, Rotation3::identity()));
    let c = Vector3::from_column_slice(&model.position_mm);
    let t = -(r * c);
    // d with r_u = r_d (1 + d r_d²) for r_d = r_u (1 + κ r_u²): least squares over the image.
    let (mut num, mut den) = (0.0, 0.0);
    for ru in radii((model.width_px, model.height_px, model.focal_px)) {
        let rd = ru * (1.0 + model.kappa1 * ru * ru);
        // ru − rd = d · rd³
        num += (ru - rd) * rd.powi(3);
        den += rd.powi(6);
    }
    let d = if den > 0.0 { num / den } else { 0.0 };
    let gap = radii((model.width_px, model.height_px, model.focal_px))
        .into_iter()
        .map(|ru| {
            let rd = ru * (1.0 + model.kappa1 * ru * ru);
            (rd * (1.0 + d * rd * rd) - ru).abs() * model.focal_px
        })
        .fold(0.0, f64::max);
    let cam = SslVisionCamera {
        camera_id: u32::from(model.camera_id),
        focal_length: model.focal_px,
        principal_point_x: model.principal_x_px,
        principal_point_y: model.principal_y_px,
        distortion: d,
        q0: q.i,
        q1: q.j,
        q2: q.k,
        q3: q.w,
        tx: t[0],
        ty: t[1],
        tz: t[2],
        derived_camera_world_tx: c[0],
        derived_camera_world_ty: c[1],
        derived_camera_world_tz: c[2],
        pixel_image_width: model.width_px,
        pixel_image_height: model.height_px,
    };
    (cam, gap)
}

/// Converts SSL-Vision's parameters into a camera, and returns the largest
/// pixel gap the distortion conversion leaves.
pub fn from_ssl_vision(cam: &SslVisionCamera) -> Result<(CameraModel, f64), String> {
    let camera_id = u8::try_from(cam.camera_id)
        .map_err(|_| format!("camera id {} does not fit wingers' 0..=255", cam.camera_id))?;
    let values = [
        cam.focal_length,
        cam.principal_point_x,
        cam.principal_point_y,
        cam.distortion,
        cam.q0,
        cam.q1,
        cam.q2,
        cam.q3,
        cam.tx,
        cam.ty,
        cam.tz,
    ];
    if values.iter().any(|v| !v.is_finite())
        || cam.focal_length <= 0.0
        || cam.pixel_image_width == 0
        || cam.pixel_image_height == 0
    {
        return Err(format!(
            "camera {}: parameters must be finite, with a positive focal length and image size",
            cam.camera_id
        ));
    }
    let q = nalgebra::Quaternion::new(cam.q3, cam.q0, cam.q1, cam.q2);
    if q.norm() < 1e-9 {
        return Err(format!("camera {}: the rotation quaternion is zero", cam.camera_id));
    }
    let r = UnitQuaternion::from_quaternion(q).to_rotation_matrix().into_inner();
    let t = Vector3::new(cam.tx, cam.ty, cam.tz);
    let c = -(r.transpose() * t);
    // κ with r_d = r_u (1 + κ r_u²) for r_u = r_d (1 + d r_d²).
    let (mut num, mut den) = (0.0, 0.0);
    let rs = radii((cam.pixel_image_width, cam.pixel_image_height, cam.focal_length));
    for &rd in &rs {
        let ru = rd * (1.0 + cam.distortion * rd * rd);
        num += (rd - ru) * ru.powi(3);
        den += ru.powi(6);
    }
    let kappa1 = if den > 0.0 { num / den } else { 0.0 };
    let gap = rs
        .iter()
        .map(|&rd| {
            let ru = rd * (1.0 + cam.distortion * rd * rd);
            (ru * (1.0 + kappa1 * ru * ru) - rd).abs() * cam.focal_length
        })
        .fold(0.0, f64::max);
    let model = CameraModel {
        camera_id,
        width_px: cam.pixel_image_width,
        height_px: cam.pixel_image_height,
        focal_px: cam.focal_length,
        principal_x_px: cam.principal_point_x,
        principal_y_px: cam.principal_point_y,
        kappa1,
        camera_from_field_rotation: CameraModel::rotation_rows(&r),
        position_mm: [c[0], c[1], c[2]],
    };
    Ok((model, gap))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// There and back, for lenses of moderate distortion: the same camera,
        /// and pixels within half a pixel. (Stronger barrel lenses convert
        /// with a larger gap, which the conversion reports.)
        #[test]
        fn round_trip_keeps_the_camera(
            x in -3000.0f64..3000.0, y in -2000.0f64..2000.0, z in 3000.0f64..5000.0,
            yaw in -3.1f64..3.1, kappa in -0.06f64..0.0, f in 550.0f64..800.0,
        ) {
            let cam = CameraModel::looking_down(2, [x, y, z], yaw, (640, 480), f, kappa);
            let (ssl, gap_out) = to_ssl_vision(&cam);
            let (back, gap_in) = from_ssl_vision(&ssl).unwrap();
            prop_assert!(gap_out < 0.5 && gap_in < 0.5, "conversion gaps {gap_out} {gap_in} px");
            for k in 0..3 {
                prop_assert!((back.position_mm[k] - cam.position_mm[k]).abs() < 1e-6);
            }
            for (a, b) in back.camera_from_field_rotation.iter().zip(cam.camera_from_field_rotation) {
                prop_assert!((a - b).abs() < 1e-9);
            }
            // A field point lands within half a pixel through both.
            let p = [x + 700.0, y - 500.0, 0.0];
            if let (Some(a), Some(b)) = (cam.project(p), back.project(p)) {
                prop_assert!((a.0 - b.0).hypot(a.1 - b.1) < 0.5);
            }
        }
    }

    #[test]
    fn the_reported_gap_is_the_real_one() {
        // The simulator's strong lens: the gap is not small, and it is what projecting shows.
        let cam = CameraModel::looking_down(0, [0.0, 0.0, 4000.0], 0.0, (640, 480), 640.0, -0.12);
        let (ssl, gap) = to_ssl_vision(&cam);
        let (back, _) = from_ssl_vision(&ssl).unwrap();
        let mut seen: f64 = 0.0;
        for k in 0..=40 {
            let x = f64::from(k) * 60.0;
            if let (Some(a), Some(b)) = (cam.project([x, x * 0.75, 0.0]), back.project([x, x * 0.75, 0.0]))
                && cam.in_image(a)
            {
                seen = seen.max((a.0 - b.0).hypot(a.1 - b.1));
            }
        }
        assert!(seen <= 2.0 * gap + 0.05, "projection gap {seen:.3} px, reported {gap:.3} px");
    }

    #[test]
    fn bad_parameters_are_refused() {
        let (mut ssl, _) =
            to_ssl_vision(&CameraModel::looking_down(0, [0.0, 0.0, 4000.0], 0.0, (640, 480), 600.0, -0.1));
        ssl.q0 = f64::NAN;
        assert!(from_ssl_vision(&ssl).unwrap_err().contains("finite"));
        ssl.q0 = 0.0;
        ssl.q1 = 0.0;
        ssl.q2 = 0.0;
        ssl.q3 = 0.0;
        assert!(from_ssl_vision(&ssl).unwrap_err().contains("quaternion is zero"));
        ssl.camera_id = 300;
        assert!(from_ssl_vision(&ssl).unwrap_err().contains("300"));
    }
}
