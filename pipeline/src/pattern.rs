//! Robot top patterns: a team dot in the centre and four id markers around
//! it, laid out like the SSL standard pattern (two front markers further
//! apart than the two back ones, so the layout gives the heading) and
//! coloured pink or green to spell one of 16 ids. Shared by the simulator,
//! which paints them, and vision, which reads them.

use serde::{Deserialize, Serialize};

/// Where one id marker sits on the robot top.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct MarkerSpot {
    /// Angle from the robot's heading, counter-clockwise, radians.
    pub angle_rad: f64,
    /// Distance from the robot centre, millimetres.
    pub distance_mm: f64,
}

/// A pattern layout and its id table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PatternLayout {
    /// Radius of the centre team dot, millimetres.
    pub team_dot_radius_mm: f64,
    /// Radius of each id marker, millimetres.
    pub marker_radius_mm: f64,
    /// The four marker spots: front-left, back-left, back-right, front-right.
    pub markers: [MarkerSpot; 4],
    /// For each id, which markers are pink (the others green), in marker order.
    pub pink: Vec<[bool; 4]>,
}

impl PatternLayout {
    /// The SSL-style layout: 25 mm team dot, 20 mm markers 65 mm out, front
    /// pair at ±57°, back pair at ±135°; id k is pink where bit i of k is set.
    pub fn standard() -> PatternLayout {
        let spot = |deg: f64| MarkerSpot { angle_rad: deg.to_radians(), distance_mm: 65.0 };
        PatternLayout {
            team_dot_radius_mm: 25.0,
            marker_radius_mm: 20.0,
            markers: [spot(57.0), spot(135.0), spot(-135.0), spot(-57.0)],
            pink: (0..16u8).map(|k| [k & 1 != 0, k & 2 != 0, k & 4 != 0, k & 8 != 0]).collect(),
        }
    }

    /// The id whose colours these are, if any.
    pub fn id_of(&self, pink: [bool; 4]) -> Option<u8> {
        self.pink.iter().position(|p| *p == pink).and_then(|i| u8::try_from(i).ok())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_id_has_its_own_colours() {
        let p = PatternLayout::standard();
        for id in 0..16u8 {
            assert_eq!(p.id_of(p.pink[usize::from(id)]), Some(id));
        }
        // The front pair is further apart than the back pair, which gives the heading.
        let at = |m: MarkerSpot| (m.distance_mm * m.angle_rad.cos(), m.distance_mm * m.angle_rad.sin());
        let chord = |a: MarkerSpot, b: MarkerSpot| (at(a).0 - at(b).0).hypot(at(a).1 - at(b).1);
        let (front, back) = (chord(p.markers[0], p.markers[3]), chord(p.markers[1], p.markers[2]));
        assert!(front > back + 10.0, "front {front} mm, back {back} mm");
    }
}
