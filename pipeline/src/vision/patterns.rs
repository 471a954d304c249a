//! From blobs to robots and balls: pattern matching and ball selection.
//!
//! A team dot with four marker blobs around it at the layout's distance is a
//! robot (of more candidates, the four that fit the layout best). The widest angular gap between neighbouring markers is the front
//! (the layout puts the front pair furthest apart), which gives the heading
//! roughly; the circular mean of every marker's offset from its layout angle
//! then refines it, and the markers' colours in layout order give the id.
//! Positions are the blob centroids unprojected through the camera model at
//! the height where they are: the robot top, or the ball's centre.

use super::blobs::BlobStats;
use super::colour::{HsvTable, LabelId};
use crate::{BallDetection, Blob, CameraModel, PatternLayout, RobotDetection, Team};

/// Heights and tolerances of the matcher.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct MatchLimits {
    /// Height of the robot tops, millimetres.
    pub robot_height_mm: f64,
    /// Height of the ball's centre, millimetres.
    pub ball_height_mm: f64,
    /// How far a marker may be from its layout distance, millimetres.
    pub marker_distance_tolerance_mm: f64,
    /// Smallest team dot, as a share of its expected image area.
    pub min_dot_area_share: f64,
}

impl Default for MatchLimits {
    fn default() -> Self {
        MatchLimits {
            robot_height_mm: 150.0,
            ball_height_mm: 21.5,
            marker_distance_tolerance_mm: 18.0,
            min_dot_area_share: 0.35,
        }
    }
}

/// The label ids the matcher looks for.
#[derive(Debug, Clone, Copy)]
pub struct PatternLabels {
    /// Blue team dot.
    pub blue: LabelId,
    /// Yellow team dot.
    pub yellow: LabelId,
    /// Pink marker.
    pub pink: LabelId,
    /// Green marker.
    pub green: LabelId,
    /// Ball.
    pub orange: LabelId,
}

impl PatternLabels {
    /// Looks the names up in a calibration table.
    pub fn from_table(table: &HsvTable) -> Result<PatternLabels, String> {
        let id = |name: &str| {
            table.label_id(name).ok_or_else(|| format!("the calibration has no label {name:?}, which patterns need"))
        };
        Ok(PatternLabels {
            blue: id("blue")?,
            yellow: id("yellow")?,
            pink: id("pink")?,
            green: id("green")?,
            orange: id("orange")?,
        })
    }
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let w = (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI { w + t } else { w }
}

/// How four markers (angle from the dot, distance, pink) fit the layout: the summed angular
/// residual, the heading and the colours in layout order.
fn fit_markers(mut around: Vec<(f64, f64, bool)>, layout: &PatternLayout) -> (f64, f64, [bool; 4]) {
    around.sort_by(|a, b| a.0.total_cmp(&b.0));
    // The front is the widest gap between neighbours.
    let gap = |i: usize| wrap(around[(i + 1) % 4].0 - around[i].0).rem_euclid(std::f64::consts::TAU);
    let widest = (0..4).max_by(|&a, &b| gap(a).total_cmp(&gap(b))).unwrap_or(0);
    let rough = wrap(around[widest].0 + gap(widest) / 2.0);
    // Markers counter-clockwise from the front: front-left is just past the gap.
    let ordered: Vec<(f64, f64, bool)> = (0..4).map(|k| around[(widest + 1 + k) % 4]).collect();
    let (mut sx, mut sy) = (0.0, 0.0);
    let mut residual = 0.0;
    for (k, m) in ordered.iter().enumerate() {
        let offset = wrap(m.0 - layout.markers[k].angle_rad);
        let (s, c) = libm::sincos(offset);
        sx += c;
        sy += s;
        residual += wrap(m.0 - (rough + layout.markers[k].angle_rad)).abs();
    }
    (residual, libm::atan2(sy, sx), std::array::from_fn(|k| ordered[k].2))
}

/// Robots and balls seen by `camera` in `blobs`, with the blobs as messages.
pub fn match_patterns(
    blobs: &[BlobStats],
    camera: &CameraModel,
    table: &HsvTable,
    labels: PatternLabels,
    layout: &PatternLayout,
    limits: &MatchLimits,
) -> (Vec<Blob>, Vec<RobotDetection>, Vec<BallDetection>) {
    // Expected image size of a team dot near the image centre.
    let px_per_mm = camera.focal_px / (camera.position_mm[2] - limits.robot_height_mm).max(1.0);
    let dot_area = std::f64::consts::PI * (layout.team_dot_radius_mm * px_per_mm).powi(2);
    let marker_area = std::f64::consts::PI * (layout.marker_radius_mm * px_per_mm).powi(2);
    let at_height = |b: &BlobStats, z: f64| camera.unproject(b.centroid_px(), z);

    let markers: Vec<([f64; 2], bool)> = blobs
        .iter()
        .filter(|b| (b.label == labels.pink || b.label == labels.green) && f64::from(b.area_px) >= marker_area * 0.3)
        .filter_map(|b| Some((at_height(b, limits.robot_height_mm)?, b.label == labels.pink)))
        .collect();

    let mut robots = Vec::new();
    for dot in blobs.iter().filter(|b| b.label == labels.blue || b.label == labels.yellow) {
        if f64::from(dot.area_px) < dot_area * limits.min_dot_area_share || f64::from(dot.area_px) > dot_area * 3.0 {
            continue;
        }
        let Some(centre) = at_height(dot, limits.robot_height_mm) else { continue };
        let layout_mm = layout.markers[0].distance_mm;
        let around: Vec<(f64, f64, bool)> = markers
            .iter()
            .filter_map(|(p, pink)| {
                let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
                let d = dx.hypot(dy);
                ((d - layout_mm).abs() <= limits.marker_distance_tolerance_mm).then(|| (libm::atan2(dy, dx), d, *pink))
            })
            .collect();
        // Four markers, or the four of a few candidates that fit the layout best (a patch of carpet
        // beside the flat front, say, can pass for a fifth).
        if !(4..=7).contains(&around.len()) {
            continue;
        }
        let n = around.len();
        let Some((residual, heading_rad, pink)) = (0u32..1 << n)
            .filter(|m| m.count_ones() == 4)
            .map(|m| {
                let four: Vec<(f64, f64, bool)> = (0..n).filter(|i| m >> i & 1 != 0).map(|i| around[i]).collect();
                fit_markers(four, layout)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
        else {
            continue;
        };
        let Some(robot_id) = layout.id_of(pink) else { continue };
        let (u, v) = dot.centroid_px();
        robots.push(RobotDetection {
            team: if dot.label == labels.blue { Team::Blue } else { Team::Yellow },
            robot_id,
            x_mm: centre[0],
            y_mm: centre[1],
            heading_rad,
            confidence: (1.0 - residual / 4.0 / 0.5).clamp(0.0, 1.0),
            image_x_px: u,
            image_y_px: v,
        });
    }
    robots.sort_by(|a, b| (a.team, a.robot_id).cmp(&(b.team, b.robot_id)).then(b.confidence.total_cmp(&a.confidence)));
    // Two sightings of one id: keep the more confident.
    robots.dedup_by(|later, earlier| later.team == earlier.team && later.robot_id == earlier.robot_id);

    let ball_px_per_mm = camera.focal_px / (camera.position_mm[2] - limits.ball_height_mm).max(1.0);
    let ball_area = std::f64::consts::PI * (21.5 * ball_px_per_mm).powi(2);
    let mut balls: Vec<BallDetection> = blobs
        .iter()
        .filter(|b| {
            b.label == labels.orange
                && f64::from(b.area_px) >= ball_area * 0.25
                && f64::from(b.area_px) <= ball_area * 4.0
        })
        .filter_map(|b| {
            let p = at_height(b, limits.ball_height_mm)?;
            let (u, v) = b.centroid_px();
            let size_match = (f64::from(b.area_px) / ball_area).ln().abs();
            Some(BallDetection {
                x_mm: p[0],
                y_mm: p[1],
                confidence: (1.0 - size_match / 2.0).clamp(0.05, 1.0) * b.fill().clamp(0.5, 1.0),
                area_px: b.area_px,
                image_x_px: u,
                image_y_px: v,
            })
        })
        .collect();
    balls.sort_by(|a, b| b.confidence.total_cmp(&a.confidence));

    let blobs_out = blobs
        .iter()
        .map(|b| {
            let (x, y) = b.centroid_px();
            Blob {
                label: table.label_name(b.label).unwrap_or("unlabelled").to_owned(),
                centroid_x_px: x,
                centroid_y_px: y,
                area_px: b.area_px,
                bbox_px: b.bbox_px,
            }
        })
        .collect();
    (blobs_out, robots, balls)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The markers of `id` seen from the dot of a robot heading `heading_rad`: (angle, distance, pink).
    fn markers(layout: &PatternLayout, id: usize, heading_rad: f64) -> Vec<(f64, f64, bool)> {
        layout
            .markers
            .iter()
            .zip(layout.pink[id])
            .map(|(m, pink)| (wrap(heading_rad + m.angle_rad), m.distance_mm, pink))
            .collect()
    }

    #[test]
    fn four_markers_give_the_heading_and_the_colours() {
        let layout = PatternLayout::standard();
        for (id, heading) in [(0usize, 0.0), (5, 1.0), (11, -2.5), (15, 3.1)] {
            let (residual, heading_rad, pink) = fit_markers(markers(&layout, id, heading), &layout);
            assert!(residual < 1e-9, "id {id}: {residual}");
            assert!(wrap(heading_rad - heading).abs() < 1e-9, "id {id}: {heading_rad} for {heading}");
            assert_eq!(layout.id_of(pink), Some(id as u8));
        }
    }

    #[test]
    fn a_fifth_candidate_in_the_front_gap_fits_worse_than_the_true_four() {
        let layout = PatternLayout::standard();
        let mut five = markers(&layout, 6, 0.7);
        // Carpet beside the flat front, found as a green blob.
        five.push((0.7, 78.0, false));
        let best = (0u32..32)
            .filter(|m| m.count_ones() == 4)
            .map(|m| fit_markers((0..5).filter(|i| m >> i & 1 != 0).map(|i| five[i]).collect(), &layout))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap();
        assert!(best.0 < 1e-9);
        assert!(wrap(best.1 - 0.7).abs() < 1e-9);
        assert_eq!(layout.id_of(best.2), Some(6));
    }
}
