//! The field: its size and markings, in the field frame (millimetres, origin
//! at the centre spot, x towards the yellow goal's side as seen by the
//! cameras, y to the left of x).

use crate::Point2Mm;
use serde::{Deserialize, Serialize};

/// Field dimensions, as a rule book gives them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FieldGeometry {
    /// Touch line to touch line along x (between the goal lines), millimetres.
    pub length_mm: f64,
    /// Goal line length (along y), millimetres.
    pub width_mm: f64,
    /// Width of the painted lines, millimetres.
    pub line_width_mm: f64,
    /// Distance from the field lines to the walls, millimetres.
    pub boundary_mm: f64,
    /// Inner width of each goal (between the posts), millimetres.
    pub goal_width_mm: f64,
    /// Inner depth of each goal behind the goal line, millimetres.
    pub goal_depth_mm: f64,
    /// Centre circle radius, millimetres.
    pub centre_circle_radius_mm: f64,
    /// Defence area depth from the goal line into the field, millimetres.
    pub defence_depth_mm: f64,
    /// Defence area width along the goal line, millimetres.
    pub defence_width_mm: f64,
    /// Distance of the penalty mark from the defended goal line, millimetres.
    pub penalty_mark_mm: f64,
}

/// One side of the field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// x < 0.
    Negative,
    /// x > 0.
    Positive,
}

impl Side {
    /// +1 for the positive side, -1 for the negative.
    pub fn sign(self) -> f64 {
        match self {
            Side::Negative => -1.0,
            Side::Positive => 1.0,
        }
    }

    /// The other side.
    pub fn opposite(self) -> Side {
        match self {
            Side::Negative => Side::Positive,
            Side::Positive => Side::Negative,
        }
    }
}

impl FieldGeometry {
    /// Half the length.
    pub fn half_length_mm(&self) -> f64 {
        self.length_mm / 2.0
    }

    /// Half the width.
    pub fn half_width_mm(&self) -> f64 {
        self.width_mm / 2.0
    }

    /// Whether a point is inside the field lines (lines count as inside).
    pub fn contains(&self, p: Point2Mm) -> bool {
        p.x_mm.abs() <= self.half_length_mm() && p.y_mm.abs() <= self.half_width_mm()
    }

    /// Whether a point is inside the walls.
    pub fn inside_walls(&self, p: Point2Mm) -> bool {
        p.x_mm.abs() <= self.half_length_mm() + self.boundary_mm
            && p.y_mm.abs() <= self.half_width_mm() + self.boundary_mm
    }

    /// The centre of the goal on `side`.
    pub fn goal_centre(&self, side: Side) -> Point2Mm {
        Point2Mm { x_mm: side.sign() * self.half_length_mm(), y_mm: 0.0 }
    }

    /// Whether a point lies inside the goal on `side` (behind the goal line, between the posts).
    pub fn in_goal(&self, side: Side, p: Point2Mm) -> bool {
        let behind = p.x_mm * side.sign() - self.half_length_mm();
        behind > 0.0 && behind <= self.goal_depth_mm && p.y_mm.abs() < self.goal_width_mm / 2.0
    }

    /// Whether a point lies within the defence area on `side` grown by `margin_mm` on its
    /// three field sides (a rectangle, as a robot partly inside one is judged).
    pub fn near_defence_area(&self, side: Side, p: Point2Mm, margin_mm: f64) -> bool {
        let depth = self.half_length_mm() - p.x_mm * side.sign();
        depth <= self.defence_depth_mm + margin_mm && p.y_mm.abs() <= self.defence_width_mm / 2.0 + margin_mm
    }

    /// Whether a point lies in the defence area on `side`.
    pub fn in_defence_area(&self, side: Side, p: Point2Mm) -> bool {
        let depth = self.half_length_mm() - p.x_mm * side.sign();
        (0.0..=self.defence_depth_mm).contains(&depth) && p.y_mm.abs() <= self.defence_width_mm / 2.0
    }

    /// The 2005-era small field (4.9 m × 3.4 m inside the lines, as the seed played on).
    pub fn small_2005() -> FieldGeometry {
        FieldGeometry {
            length_mm: 4900.0,
            width_mm: 3400.0,
            line_width_mm: 10.0,
            boundary_mm: 300.0,
            goal_width_mm: 700.0,
            goal_depth_mm: 180.0,
            centre_circle_radius_mm: 500.0,
            defence_depth_mm: 500.0,
            defence_width_mm: 1000.0,
            penalty_mark_mm: 450.0,
        }
    }

    /// Today's Division B field (9 m × 6 m).
    pub fn division_b() -> FieldGeometry {
        FieldGeometry {
            length_mm: 9000.0,
            width_mm: 6000.0,
            line_width_mm: 10.0,
            boundary_mm: 300.0,
            goal_width_mm: 1000.0,
            goal_depth_mm: 180.0,
            centre_circle_radius_mm: 500.0,
            defence_depth_mm: 1000.0,
            defence_width_mm: 2000.0,
            penalty_mark_mm: 6000.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goals_and_defence_areas_are_on_their_sides() {
        let f = FieldGeometry::division_b();
        let p = |x_mm, y_mm| Point2Mm { x_mm, y_mm };
        assert!(f.in_goal(Side::Positive, p(4550.0, 0.0)));
        assert!(!f.in_goal(Side::Positive, p(4550.0, 600.0)), "outside the posts");
        assert!(!f.in_goal(Side::Negative, p(4550.0, 0.0)));
        assert!(f.in_defence_area(Side::Negative, p(-4000.0, 900.0)));
        assert!(!f.in_defence_area(Side::Negative, p(-3400.0, 0.0)), "1.1 m from the goal line");
        assert!(f.near_defence_area(Side::Negative, p(-3400.0, 0.0), 100.0), "within the margin");
        assert!(!f.near_defence_area(Side::Negative, p(-3400.0, 0.0), 90.0));
        assert!(f.near_defence_area(Side::Positive, p(4400.0, -1080.0), 90.0), "beside it");
        assert!(!f.near_defence_area(Side::Positive, p(-4400.0, 0.0), 90.0), "the other side");
        assert!(f.contains(p(4500.0, -3000.0)) && !f.contains(p(4501.0, 0.0)));
        assert!(f.inside_walls(p(4700.0, 3200.0)) && !f.inside_walls(p(4900.0, 0.0)));
    }
}
