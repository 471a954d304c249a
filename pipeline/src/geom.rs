//! Plane geometry on the field, millimetres: the small vector type every
//! stage after vision computes with. Angles go through `libm`, so results
//! are the same on every machine.

use crate::Point2Mm;
use std::ops::{Add, Mul, Neg, Sub};

/// A point or displacement in the field frame, millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vec2 {
    /// x, millimetres.
    pub x: f64,
    /// y, millimetres.
    pub y: f64,
}

impl Vec2 {
    /// The origin.
    pub const ZERO: Vec2 = Vec2 { x: 0.0, y: 0.0 };

    /// A vector from its parts.
    pub const fn new(x: f64, y: f64) -> Vec2 {
        Vec2 { x, y }
    }

    /// The unit vector at `angle_rad` from the x axis.
    pub fn from_angle(angle_rad: f64) -> Vec2 {
        let (s, c) = libm::sincos(angle_rad);
        Vec2::new(c, s)
    }

    /// Length. Field lengths and speeds are far from where squaring over- or underflows, so the root of
    /// the sum of squares: within a rounding of `hypot`, at a fraction of its work.
    pub fn norm(self) -> f64 {
        libm::sqrt(self.norm_sq())
    }

    /// Squared length.
    pub fn norm_sq(self) -> f64 {
        self.x * self.x + self.y * self.y
    }

    /// Distance to `other`.
    pub fn dist(self, other: Vec2) -> f64 {
        (self - other).norm()
    }

    /// The same direction with length one; zero stays zero.
    pub fn unit(self) -> Vec2 {
        let n = self.norm();
        if n > 1e-12 { self * (1.0 / n) } else { Vec2::ZERO }
    }

    /// Dot product.
    pub fn dot(self, other: Vec2) -> f64 {
        self.x * other.x + self.y * other.y
    }

    /// z of the cross product: positive when `other` is counter-clockwise of `self`.
    pub fn cross(self, other: Vec2) -> f64 {
        self.x * other.y - self.y * other.x
    }

    /// Angle from the x axis, radians in (-π, π].
    pub fn angle(self) -> f64 {
        libm::atan2(self.y, self.x)
    }

    /// Rotated counter-clockwise by `angle_rad`.
    pub fn rotate(self, angle_rad: f64) -> Vec2 {
        let (s, c) = libm::sincos(angle_rad);
        Vec2::new(c * self.x - s * self.y, s * self.x + c * self.y)
    }

    /// Rotated a quarter turn counter-clockwise.
    pub fn perp(self) -> Vec2 {
        Vec2::new(-self.y, self.x)
    }

    /// The message form.
    pub fn point(self) -> Point2Mm {
        Point2Mm { x_mm: self.x, y_mm: self.y }
    }

    /// Whether both parts are finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

impl From<Point2Mm> for Vec2 {
    fn from(p: Point2Mm) -> Vec2 {
        Vec2::new(p.x_mm, p.y_mm)
    }
}

impl Add for Vec2 {
    type Output = Vec2;
    fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }
}

impl Sub for Vec2 {
    type Output = Vec2;
    fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }
}

impl Mul<f64> for Vec2 {
    type Output = Vec2;
    fn mul(self, k: f64) -> Vec2 {
        Vec2::new(self.x * k, self.y * k)
    }
}

impl Neg for Vec2 {
    type Output = Vec2;
    fn neg(self) -> Vec2 {
        Vec2::new(-self.x, -self.y)
    }
}

/// `angle_rad` wrapped into (-π, π]; a non-finite angle comes back as it went in, so the
/// caller's own check for NaN still sees it.
pub fn wrap_angle(angle_rad: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    // Already inside: the remainder below would give it back unchanged (the quotient rounds to 0).
    if angle_rad > -PI && angle_rad <= PI {
        return angle_rad;
    }
    if !angle_rad.is_finite() {
        return angle_rad;
    }
    // IEEE remainder is exact, so even a huge angle lands in [-π, π].
    let w = libm::remainder(angle_rad, TAU);
    if w <= -PI { w + TAU } else { w.min(PI) }
}

/// Distance from `p` to the segment from `a` to `b`.
pub fn segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let ab = b - a;
    let len_sq = ab.norm_sq();
    let t = if len_sq > 0.0 { ((p - a).dot(ab) / len_sq).clamp(0.0, 1.0) } else { 0.0 };
    p.dist(a + ab * t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Sine and cosine taken together (one argument reduction) are the very numbers taken apart, so
    /// using them together changes no output: any value, the smallest ones (where the two take
    /// different short cuts) and whole turns included.
    #[test]
    fn sine_and_cosine_together_are_those_apart() {
        let same = |x: f64| {
            let (s, c) = libm::sincos(x);
            assert_eq!((s.to_bits(), c.to_bits()), (libm::sin(x).to_bits(), libm::cos(x).to_bits()), "{x:e}");
        };
        let mut rng = crate::SeededRng::new(5, 0);
        for _ in 0..200_000 {
            same(f64::from_bits(rng.next_u64()));
            same(rng.uniform(-50.0, 50.0));
        }
        for k in -2000..=2000 {
            same(f64::from(k) * std::f64::consts::FRAC_PI_4);
        }
        let mut x = 1e-5;
        while x > 1e-320 {
            same(x);
            same(-x);
            x *= 0.9;
        }
        for x in [0.0, -0.0, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, f64::MIN_POSITIVE, f64::MAX] {
            same(x);
        }
    }

    proptest! {
        /// Wrapping lands in (-π, π] and changes the angle by whole turns only.
        #[test]
        fn wrap_angle_is_in_range_and_equivalent(a in -1e4f64..1e4) {
            let w = wrap_angle(a);
            prop_assert!(w > -std::f64::consts::PI && w <= std::f64::consts::PI);
            let turns = (a - w) / std::f64::consts::TAU;
            prop_assert!((turns - turns.round()).abs() < 1e-9);
        }

        /// The length as the root of the squares is `hypot`'s within a few roundings, from a
        /// micrometre to far beyond any field or speed, and zero at zero.
        #[test]
        fn length_is_hypot_within_a_few_roundings(x in -1e9f64..1e9, y in -1e9f64..1e9, scale in -9i32..0) {
            let v = Vec2::new(x, y) * 10f64.powi(scale);
            let (n, h) = (v.norm(), libm::hypot(v.x, v.y));
            prop_assert!((n - h).abs() <= 4.0 * f64::EPSILON * h, "{v:?}: {n} against {h}");
            prop_assert_eq!(Vec2::ZERO.norm(), 0.0);
        }

        /// Rotation keeps length and adds angles.
        #[test]
        fn rotation_keeps_length(x in -1e4f64..1e4, y in -1e4f64..1e4, a in -7.0f64..7.0) {
            let v = Vec2::new(x, y);
            prop_assert!((v.rotate(a).norm() - v.norm()).abs() < 1e-6);
        }
    }

    /// A point beside a segment is its perpendicular distance away; past an end, the end's.
    #[test]
    fn segment_distance_cases() {
        let (a, b) = (Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0));
        assert_eq!(segment_distance(Vec2::new(5.0, 3.0), a, b), 3.0);
        assert_eq!(segment_distance(Vec2::new(13.0, 4.0), a, b), 5.0);
        assert_eq!(segment_distance(Vec2::new(1.0, 1.0), a, a), 2f64.sqrt());
    }
}
