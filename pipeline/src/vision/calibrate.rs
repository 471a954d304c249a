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
///
/// A camera looking straight down at one plane cannot tell its focal length
/// from its height (only their ratio shows), so a point off the carpet is
/// placed wrongly; [`tsai_two_heights`] adds raised points that settle it.
pub fn tsai_coplanar(
    camera_id: u8,
    size_px: (u32, u32),
    field_mm: &[[f64; 2]],
    image_px: &[(f64, f64)],
) -> Result<Calibration, String> {
    let points: Vec<[f64; 3]> = field_mm.iter().map(|p| [p[0], p[1], 0.0]).collect();
    tsai_two_heights(camera_id, size_px, &points, image_px)
}

/// Tsai's method with points at more than one height: the radial alignment
/// on the points at z = 0 (at least 8), then focal length and height from
/// every point, then the joint refinement over every point.
pub fn tsai_two_heights(
    camera_id: u8,
    (width_px, height_px): (u32, u32),
    points_mm: &[[f64; 3]],
    image_px: &[(f64, f64)],
) -> Result<Calibration, String> {
    if points_mm.len() != image_px.len() {
        return Err(format!("{} field points but {} image points", points_mm.len(), image_px.len()));
    }
    let all: Vec<([f64; 3], (f64, f64))> = points_mm.iter().copied().zip(image_px.iter().copied()).collect();
    let ground: Vec<([f64; 3], (f64, f64))> = all.iter().copied().filter(|(p, _)| p[2] == 0.0).collect();
    let field_mm: Vec<[f64; 2]> = ground.iter().map(|(p, _)| [p[0], p[1]]).collect();
    let image_px: Vec<(f64, f64)> = ground.iter().map(|(_, q)| *q).collect();
    let n = field_mm.len();
    if n < 8 {
        return Err(format!("{n} points on the carpet: Tsai's method needs at least 8 here"));
    }
    if points_mm.iter().flatten().chain(all.iter().flat_map(|(_, q)| [&q.0, &q.1])).any(|v| !v.is_finite()) {
        return Err("a point is NaN or infinite".into());
    }
    let (cx, cy) = (f64::from(width_px) / 2.0, f64::from(height_px) / 2.0);
    // 1. Radial alignment: [Yd xw, Yd yw, Yd, −Xd xw, −Xd yw] · (r1, r2, Tx, r4, r5) / Ty = Xd.
    let mut a = DMatrix::<f64>::zeros(n, 5);
    let mut b = DVector::<f64>::zeros(n);
    for (i, (p, q)) in field_mm.iter().zip(&image_px).enumerate() {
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
    // 3–5. The signs Tsai's closed form leaves open (of Ty, and of the third
    // column of the rotation) are settled by trying each: the candidate with a
    // positive focal length and height that reprojects best is kept.
    let ty_abs = ty2.sqrt();
    let mut best: Option<(f64, Matrix3<f64>, f64, f64, f64, f64)> = None;
    for ty in [ty_abs, -ty_abs] {
        let (r1, r2, tx, r4, r5) = (a1 * ty, a2 * ty, a3 * ty, a4 * ty, a5 * ty);
        let c3 = (1.0 - r1 * r1 - r2 * r2).max(0.0).sqrt();
        let c6 = (1.0 - r4 * r4 - r5 * r5).max(0.0).sqrt();
        for (r3, r6) in [(c3, c6), (c3, -c6), (-c3, c6), (-c3, -c6)] {
            let u = Vector3::new(r1, r2, r3);
            let v = Vector3::new(r4, r5, r6);
            let rot = Matrix3::from_rows(&[u.transpose(), v.transpose(), u.cross(&v).transpose()]);
            // f and Tz, linear, without distortion; raised points enter with the
            // rotation's third column, and they are what separates f from Tz.
            let mut m = DMatrix::<f64>::zeros(all.len(), 2);
            let mut rhs = DVector::<f64>::zeros(all.len());
            for (i, (p, q)) in all.iter().enumerate() {
                let yi = rot[(1, 0)] * p[0] + rot[(1, 1)] * p[1] + rot[(1, 2)] * p[2] + ty;
                let wi = rot[(2, 0)] * p[0] + rot[(2, 1)] * p[1] + rot[(2, 2)] * p[2];
                let yd = q.1 - cy;
                m[(i, 0)] = yi;
                m[(i, 1)] = -yd;
                rhs[i] = wi * yd;
            }
            let Ok(sol) = m.svd(true, true).solve(&rhs, 1e-12) else { continue };
            let (f, tz) = (sol[0], sol[1]);
            if !(f.is_finite() && f > 0.0 && tz.is_finite() && tz > 0.0) {
                continue;
            }
            let mut err = 0.0;
            let mut ok = true;
            for (p, q) in &all {
                let c = rot * Vector3::new(p[0], p[1], p[2]) + Vector3::new(tx, ty, tz);
                if c[2] <= 0.0 {
                    ok = false;
                    break;
                }
                err += (cx + f * c[0] / c[2] - q.0).powi(2) + (cy + f * c[1] / c[2] - q.1).powi(2);
            }
            if ok && best.as_ref().is_none_or(|b| err < b.0) {
                best = Some((err, rot, tx, ty, tz, f));
            }
        }
    }
    let (_, rot, tx, ty, tz, f) = best.ok_or(
        "no plausible first estimate (focal length and height both positive): are the points spread over the image?",
    )?;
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
            camera_from_field_rotation: CameraModel::rotation_rows(r),
            position_mm: [c[0], c[1], c[2]],
        }
    };
    let residuals = |m: &CameraModel| -> Option<DVector<f64>> {
        let mut r = DVector::zeros(2 * all.len());
        for (i, (p, q)) in all.iter().enumerate() {
            let (u, v) = m.project(*p)?;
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
        let mut jac = DMatrix::<f64>::zeros(2 * all.len(), 8);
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
    let count = all.len();
    let errors: Vec<f64> = (0..count).map(|i| current[2 * i].hypot(current[2 * i + 1])).collect();
    let rms_px = (errors.iter().map(|e| e * e).sum::<f64>() / count as f64).sqrt();
    let max_px = errors.iter().copied().fold(0.0, f64::max);
    Ok(Calibration { model, rms_px, max_px, points: count })
}

/// Centres of the calibration dots in an RGB frame: white discs on black
/// squares laid on the field. White pixels are grouped 4-connected; each
/// group's centre is weighted by how far above the threshold its pixels are,
/// which puts it within a fraction of a pixel where edges are anti-aliased.
/// Only round groups count (bounding box near square and about π/4 full),
/// of `min_area_px` to `max_area_px` pixels, so field lines are not taken
/// for dots. Sorted by y, then x.
pub fn find_calibration_dots(rgb: &[u8], width_px: usize, min_area_px: usize, max_area_px: usize) -> Vec<(f64, f64)> {
    if width_px == 0 {
        return Vec::new();
    }
    let height = rgb.len() / (3 * width_px);
    let threshold = 150.0f64;
    let weight = |i: usize| {
        let m = f64::from(rgb[i * 3].min(rgb[i * 3 + 1]).min(rgb[i * 3 + 2]));
        (m - threshold).max(0.0)
    };
    let mut seen = vec![false; width_px * height];
    let mut dots = Vec::new();
    let mut stack = Vec::new();
    for start in 0..width_px * height {
        if seen[start] || weight(start) <= 0.0 {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let (mut sw, mut sx, mut sy, mut count) = (0.0, 0.0, 0.0, 0usize);
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        while let Some(i) = stack.pop() {
            let w = weight(i);
            let (x, y) = (i % width_px, i / width_px);
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            sw += w;
            sx += w * (x as f64 + 0.5);
            sy += w * (y as f64 + 0.5);
            count += 1;
            let mut push = |j: usize| {
                if !seen[j] && weight(j) > 0.0 {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if x > 0 {
                push(i - 1);
            }
            if x + 1 < width_px {
                push(i + 1);
            }
            if y > 0 {
                push(i - width_px);
            }
            if y + 1 < height {
                push(i + width_px);
            }
        }
        let (bw, bh) = ((x1 - x0 + 1) as f64, (y1 - y0 + 1) as f64);
        let fill = count as f64 / (bw * bh);
        let round = (0.7..=1.4).contains(&(bw / bh)) && (0.55..=0.95).contains(&fill);
        if (min_area_px..=max_area_px).contains(&count) && round && sw > 0.0 {
            dots.push((sx / sw, sy / sw));
        }
    }
    dots.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.total_cmp(&b.0)));
    dots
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
    fn a_camera_looking_straight_down_needs_raised_points() {
        let cam = CameraModel::looking_down(1, [-2250.0, 1500.0, 4000.0], 0.0, (640, 480), 512.0, -0.12);
        let (mut points, mut image) = (Vec::new(), Vec::new());
        for i in -20..20 {
            for j in -20..20 {
                for z in [0.0, 150.0] {
                    let p = [350.0 * f64::from(i) + z, 350.0 * f64::from(j) + z, z];
                    if let Some(px) =
                        cam.project(p).filter(|px| px.0 > 25.0 && px.1 > 25.0 && px.0 < 615.0 && px.1 < 455.0)
                    {
                        points.push(p);
                        image.push(px);
                    }
                }
            }
        }
        let cal = tsai_two_heights(1, (640, 480), &points, &image).unwrap();
        assert!(cal.rms_px < 1e-3, "{cal:?}");
        assert!((cal.model.position_mm[2] - 4000.0).abs() < 1.0, "{:?}", cal.model.position_mm);
        assert!((cal.model.focal_px - 512.0).abs() < 0.2);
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
