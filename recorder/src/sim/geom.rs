//! 2-D vectors in millimetres for the simulator's physics. Transcendentals
//! come from `libm`, so a seed plays the same match on every machine.

use pipeline::Point2Mm;
use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

/// A vector or point in the field frame, millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct V2 {
    /// x, millimetres.
    pub x: f64,
    /// y, millimetres.
    pub y: f64,
}

impl V2 {
    /// The zero vector.
    pub const ZERO: V2 = V2 { x: 0.0, y: 0.0 };

    /// From components.
    pub const fn new(x: f64, y: f64) -> V2 {
        V2 { x, y }
    }

    /// The unit vector at `angle_rad`.
    pub fn from_angle(angle_rad: f64) -> V2 {
        V2 { x: libm::cos(angle_rad), y: libm::sin(angle_rad) }
    }

    /// Length.
    pub fn norm(self) -> f64 {
        (self.x * self.x + self.y * self.y).sqrt()
    }

    /// Squared length.
    pub fn norm2(self) -> f64 {
        self.x * self.x + self.y * self.y
    }

    /// Dot product.
    pub fn dot(self, o: V2) -> f64 {
        self.x * o.x + self.y * o.y
    }

    /// z of the cross product.
    pub fn cross(self, o: V2) -> f64 {
        self.x * o.y - self.y * o.x
    }

    /// Direction, or zero for the zero vector.
    pub fn unit(self) -> V2 {
        let n = self.norm();
        if n > 1e-12 { self * (1.0 / n) } else { V2::ZERO }
    }

    /// Rotated by `angle_rad` counter-clockwise.
    pub fn rotate(self, angle_rad: f64) -> V2 {
        let (s, c) = (libm::sin(angle_rad), libm::cos(angle_rad));
        V2 { x: c * self.x - s * self.y, y: s * self.x + c * self.y }
    }

    /// Angle from the x axis, radians in (-π, π].
    pub fn angle(self) -> f64 {
        libm::atan2(self.y, self.x)
    }

    /// Capped to length `max`.
    pub fn clamp_norm(self, max: f64) -> V2 {
        let n = self.norm();
        if n > max && n > 0.0 { self * (max / n) } else { self }
    }

    /// Distance to another point.
    pub fn dist(self, o: V2) -> f64 {
        (self - o).norm()
    }

    /// As a message point.
    pub fn point(self) -> Point2Mm {
        Point2Mm { x_mm: self.x, y_mm: self.y }
    }
}

impl From<Point2Mm> for V2 {
    fn from(p: Point2Mm) -> V2 {
        V2 { x: p.x_mm, y: p.y_mm }
    }
}

impl Add for V2 {
    type Output = V2;
    fn add(self, o: V2) -> V2 {
        V2 { x: self.x + o.x, y: self.y + o.y }
    }
}
impl AddAssign for V2 {
    fn add_assign(&mut self, o: V2) {
        *self = *self + o;
    }
}
impl Sub for V2 {
    type Output = V2;
    fn sub(self, o: V2) -> V2 {
        V2 { x: self.x - o.x, y: self.y - o.y }
    }
}
impl SubAssign for V2 {
    fn sub_assign(&mut self, o: V2) {
        *self = *self - o;
    }
}
impl Mul<f64> for V2 {
    type Output = V2;
    fn mul(self, k: f64) -> V2 {
        V2 { x: self.x * k, y: self.y * k }
    }
}
impl Neg for V2 {
    type Output = V2;
    fn neg(self) -> V2 {
        V2 { x: -self.x, y: -self.y }
    }
}

/// An angle wrapped into (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let mut w = a - tau * libm::floor((a + std::f64::consts::PI) / tau);
    if w <= -std::f64::consts::PI {
        w += tau;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Wrapped angles land in (-π, π] and differ from the input by whole turns.
        #[test]
        fn wrap_is_in_range_and_whole_turns(a in -1000.0f64..1000.0) {
            let w = wrap_angle(a);
            prop_assert!(w > -std::f64::consts::PI - 1e-12 && w <= std::f64::consts::PI + 1e-12);
            let turns = (a - w) / std::f64::consts::TAU;
            prop_assert!((turns - turns.round()).abs() < 1e-9);
        }

        /// Rotation keeps length.
        #[test]
        fn rotation_keeps_length(x in -1e4f64..1e4, y in -1e4f64..1e4, a in -10.0f64..10.0) {
            let v = V2::new(x, y);
            prop_assert!((v.rotate(a).norm() - v.norm()).abs() < 1e-6);
        }
    }
}
