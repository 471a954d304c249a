//! Tsai's camera calibration (R. Y. Tsai, "A versatile camera calibration
//! technique for high-accuracy 3D machine vision metrology using
//! off-the-shelf TV cameras and lenses", 1987), coplanar case: points on the
//! field plane and where the image shows them give the camera's rotation,
//! position, focal length and radial distortion.
//!
//! The radial alignment constraint — distortion moves a point along the ray
//! from the principal point, so the direction of each image point fixes five
//! of the unknowns up to scale — is solved by linear least squares; the
//! focal length and height follow linearly; then every parameter is refined
//! together by Levenberg–Marquardt on the reprojection error, in this
//! crate's forward distortion model (see [`CameraModel`]).

use crate::CameraModel;
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3};

/// What a calibration found and how well it fits.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The camera.
    pub model: CameraModel,
    /// Root-mean-square reprojection error, pixels.
    pub rms_px: f64,
    /// Largest reprojection error, pixels.
    pub max_px: f64,
    /// Points used.
    pub points: usize,
}

/// Calibrates `camera_id` of `width_px` × `height_px` from field points on
/// the carpet (x, y in millimetres, z = 0) and the pixels showing them. The
/// principal point is taken at the image centre. Needs at least 8 points
/// spread over the image, not all on one line.
pub fn tsai_coplanar(
    camera_id: u8,
    (width_px, height_px): (u32, u32),
    field_mm: &[[f64; 2]],
    image_px: &[(f64, f64)],
) -> Result<Calibration, String> {
    let n = field_mm.len();
    if n != image_px.len() {
        return Err(format!("{} field points but {} image points", n, image_px.len()));
    }
    if n < 8 {
        return Err(format!("{n} points: Tsai's method needs at least 8 here"));
    }
    if field_mm.iter().flatten().chain(image_px.iter().flat_map(|p| [&p.0, &p.1])).any(|v| !v.is_finite()) {
        return Err("a point is NaN or infinite".into());
    }
    let (cx, cy) = (f64::from(width_px) / 2.0, f64::from(height_px) / 2.0);
    // 1. Radial alignment: [Yd xw, Yd yw, Yd, −Xd xw, −Xd yw] · (r1, r2, Tx, r4, r5) / Ty = Xd.
    let mut a = DMatrix::<f64>::zeros(n, 5);
    let mut b = DVector::<f64>::zeros(n);
    for (i, (p, q)) in field_mm.iter().zip(image_px).enumerate() {
        let (xd, yd) = (q.0 - cx, q.1 - cy);
        a.set_row(i, &nalgebra::RowDVector::from_row_slice(&[yd * p[0], yd * p[1], yd, -xd * p[0], -xd * p[1]]));
        b[i] = xd;
    }
    let sol = a.clone().svd(true, true).solve(&b, 1e-12).map_err(|e| format!("radial alignment: {e}"))?;
    let (a1, a2, a3, a4, a5) = (sol[0], sol[1], sol[2], sol[3], sol[4]);
    // 2. |Ty| from the 2×2 block.
    let sr = a1 * a1 + a2 * a2 + a4 * a4 + a5 * a5;
    let det = a1 * a5 - a4 * a2;
    let ty2 = if det.abs() > 1e-12 {
        (sr - (sr * sr - 4.0 * det * det).max(0.0).sqrt()) / (2.0 * det * det)
    } else {
        1.0 / sr
    };
    let mut ty = ty2.sqrt();
    // 3. Its sign: the point furthest from the centre must come out on its own side.
    let far = (0..n).max_by(|&i, &j| {
        let d = |k: usize| (image_px[k].0 - cx).hypot(image_px[k].1 - cy);
        d(i).total_cmp(&d(j))
    });
    let far = far.ok_or("no points")?;
    let x = (a1 * field_mm[far][0] + a2 * field_mm[far][1] + a3) * ty;
    let y = (a4 * field_mm[far][0] + a5 * field_mm[far][1]) * ty + ty;
    if x.signum() != (image_px[far].0 - cx).signum() || y.signum() != (image_px[far].1 - cy).signum() {
        ty = -ty;
    }
    let (r1, r2, tx, r4, r5) = (a1 * ty, a2 * ty, a3 * ty, a4 * ty, a5 * ty);
    // 4. The rest of the rotation; the sign of r3 is settled by the focal length below.
    let mut r3 = (1.0 - r1 * r1 - r2 * r2).max(0.0).sqrt();
    let mut r6 = -(r1 * r4 + r2 * r5).signum() * (1.0 - r4 * r4 - r5 * r5).max(0.0).sqrt();
    let rows = |r3: f64, r6: f64| {
        let u = Vector3::new(r1, r2, r3);
        let v = Vector3::new(r4, r5, r6);
        let w = u.cross(&v);
        Matrix3::from_rows(&[u.transpose(), v.transpose(), w.transpose()])
    };
    let mut rot = rows(r3, r6);
    // 5. f and Tz, linear, without distortion.
    let solve_f_tz = |rot: &Matrix3<f64>| -> Option<(f64, f64)> {
        let mut m = DMatrix::<f64>::zeros(n, 2);
        let mut rhs = DVector::<f64>::zeros(n);
        for (i, (p, q)) in field_mm.iter().zip(image_px).enumerate() {
            let yi = rot[(1, 0)] * p[0] + rot[(1, 1)] * p[1] + ty;
            let wi = rot[(2, 0)] * p[0] + rot[(2, 1)] * p[1];
            let yd = q.1 - cy;
            m[(i, 0)] = yi;
            m[(i, 1)] = -yd;
            rhs[i] = wi * yd;
        }
        let s = m.svd(true, true).solve(&rhs, 1e-12).ok()?;
        Some((s[0], s[1]))
    };
    let (mut f, mut tz) = solve_f_tz(&rot).ok_or("focal length and height: singular")?;
    if f < 0.0 {
        r3 = -r3;
        r6 = -r6;
        rot = rows(r3, r6);
        (f, tz) = solve_f_tz(&rot).ok_or("focal length and height: singular")?;
    }
    if !(f.is_finite() && f > 0.0 && tz.is_finite()) {
        return Err(format!("no plausible focal length ({f:.1} px): are the points spread over the image?"));
    }
    // Re-orthonormalise the rotation before refining.
    let rot = Rotation3::from_matrix_eps(&rot, 1e-12, 100, Rotation3::identity());
    let translation = Vector3::new(tx, ty, tz);
    // 6. Levenberg–Marquardt over rotation (as a small-angle update), translation, f and κ1.
    let model_of = |rot: &Rotation3<f64>, t: &Vector3<f64>, f: f64, k: f64| {
        let r = rot.matrix();
        let c = -(r.transpose() * t);
        CameraModel {
            camera_id,
            width_px,
            height_px,
            focal_px: f,
            principal_x_px: cx,
            principal_y_px: cy,
            kappa1: k,
            camera_from_field_rotation: [
                r[(0, 0)],
                r[(0, 1)],
                r[(0, 2)],
                r[(1, 0)],
                r[(1, 1)],
                r[(1, 2)],
                r[(2, 0)],
                r[(2, 1)],
                r[(2, 2)],
            ],
            position_mm: [c[0], c[1], c[2]],
        }
    };
    let residuals = |m: &CameraModel| -> Option<DVector<f64>> {
        let mut r = DVector::zeros(2 * n);
        for (i, (p, q)) in field_mm.iter().zip(image_px).enumerate() {
            let (u, v) = m.project([p[0], p[1], 0.0])?;
            r[2 * i] = u - q.0;
            r[2 * i + 1] = v - q.1;
        }
        Some(r)
    };
    let (mut rot, mut t, mut f, mut k) = (rot, translation, f, 0.0f64);
    let apply = |rot: &Rotation3<f64>, t: &Vector3<f64>, f: f64, k: f64, d: &DVector<f64>| {
        let turn = Rotation3::from_scaled_axis(Vector3::new(d[0], d[1], d[2]));
        (turn * rot, t + Vector3::new(d[3], d[4], d[5]), f + d[6], k + d[7])
    };
    let mut current = residuals(&model_of(&rot, &t, f, k)).ok_or("the first estimate puts points behind the camera")?;
    let mut lambda = 1e-3;
    for _ in 0..200 {
        // Numeric Jacobian, steps scaled to each parameter.
        let steps = [1e-6, 1e-6, 1e-6, 1e-3, 1e-3, 1e-3, 1e-3, 1e-7];
        let mut jac = DMatrix::<f64>::zeros(2 * n, 8);
        for (c, h) in steps.iter().enumerate() {
            let mut d = DVector::zeros(8);
            d[c] = *h;
            let (r2, t2, f2, k2) = apply(&rot, &t, f, k, &d);
            let Some(res) = residuals(&model_of(&r2, &t2, f2, k2)) else { continue };
            jac.set_column(c, &((res - &current) / *h));
        }
        let jt = jac.transpose();
        let jtj = &jt * &jac;
        let g = &jt * &current;
        let mut improved = false;
        for _ in 0..10 {
            let mut damped = jtj.clone();
            for i in 0..8 {
                damped[(i, i)] += lambda * jtj[(i, i)].max(1e-9);
            }
            let Some(step) = damped.lu().solve(&(-&g)) else { break };
            let (r2, t2, f2, k2) = apply(&rot, &t, f, k, &step);
            if let Some(res) = residuals(&model_of(&r2, &t2, f2, k2))
                && res.norm_squared() < current.norm_squared()
            {
                let gain = current.norm_squared() - res.norm_squared();
                (rot, t, f, k, current) = (r2, t2, f2, k2, res);
                lambda = (lambda * 0.3).max(1e-12);
                improved = gain > 1e-14;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let model = model_of(&rot, &t, f, k);
    let errors: Vec<f64> = (0..n).map(|i| current[2 * i].hypot(current[2 * i + 1])).collect();
    let rms_px = (errors.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt();
    let max_px = errors.iter().copied().fold(0.0, f64::max);
    Ok(Calibration { model, rms_px, max_px, points: n })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SeededRng;

    /// A camera like the simulator's, tilted a little, and a grid of dots it sees.
    fn truth() -> (CameraModel, Vec<[f64; 2]>, Vec<(f64, f64)>) {
        let mut cam = CameraModel::looking_down(0, [-1225.0, 40.0, 4000.0], 1.5, (640, 480), 640.0, -0.12);
        let tilt = Rotation3::from_euler_angles(0.03, -0.02, 0.0);
        let r = nalgebra::Matrix3::from_row_slice(&cam.camera_from_field_rotation) * tilt.matrix();
        cam.camera_from_field_rotation =
            [r[(0, 0)], r[(0, 1)], r[(0, 2)], r[(1, 0)], r[(1, 1)], r[(1, 2)], r[(2, 0)], r[(2, 1)], r[(2, 2)]];
        let mut field = Vec::new();
        let mut image = Vec::new();
        for i in 0..9 {
            for j in 0..7 {
                let p = [-2600.0 + 300.0 * f64::from(i), -1500.0 + 500.0 * f64::from(j)];
                if let Some(px) = cam.project([p[0], p[1], 0.0]).filter(|px| cam.in_image(*px)) {
                    field.push(p);
                    image.push(px);
                }
            }
        }
        (cam, field, image)
    }

    #[test]
    fn recovers_a_known_camera_from_exact_points() {
        let (cam, field, image) = truth();
        assert!(field.len() > 30);
        let cal = tsai_coplanar(0, (640, 480), &field, &image).unwrap();
        assert!(cal.rms_px < 1e-3, "{cal:?}");
        assert!((cal.model.focal_px - cam.focal_px).abs() < 0.05, "f {} vs {}", cal.model.focal_px, cam.focal_px);
        assert!((cal.model.kappa1 - cam.kappa1).abs() < 1e-4, "κ {} vs {}", cal.model.kappa1, cam.kappa1);
        for k in 0..3 {
            assert!(
                (cal.model.position_mm[k] - cam.position_mm[k]).abs() < 0.5,
                "{:?} vs {:?}",
                cal.model.position_mm,
                cam.position_mm
            );
        }
    }

    #[test]
    fn noisy_points_give_sub_pixel_reprojection_and_millimetre_field_error() {
        let (cam, field, image) = truth();
        let mut rng = SeededRng::new(4, 0);
        let noisy: Vec<(f64, f64)> = image.iter().map(|p| (p.0 + rng.gaussian(0.2), p.1 + rng.gaussian(0.2))).collect();
        let cal = tsai_coplanar(0, (640, 480), &field, &noisy).unwrap();
        assert!(cal.rms_px < 0.5, "{cal:?}");
        // Field error: pixels back to the carpet through both models.
        let mut worst: f64 = 0.0;
        for px in &image {
            let a = cam.unproject(*px, 0.0).unwrap();
            let b = cal.model.unproject(*px, 0.0).unwrap();
            worst = worst.max((a[0] - b[0]).hypot(a[1] - b[1]));
        }
        assert!(worst < 2.0, "field error up to {worst:.2} mm");
    }

    #[test]
    fn too_few_or_bad_points_are_errors() {
        let (_, field, image) = truth();
        assert!(tsai_coplanar(0, (640, 480), &field[..5], &image[..5]).unwrap_err().contains("at least 8"));
        assert!(tsai_coplanar(0, (640, 480), &field, &image[..10]).unwrap_err().contains("image points"));
        let mut bad = image.clone();
        bad[0].0 = f64::NAN;
        assert!(tsai_coplanar(0, (640, 480), &field, &bad).unwrap_err().contains("NaN"));
    }
}
