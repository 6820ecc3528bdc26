//! Small plane geometry in the field frame (millimetres, radians), and the field regions the
//! behaviours respect: the playable interior and our own goal area.
//!
//! Every function here is total: non-finite input gives non-finite or clamped output, never
//! a panic. Callers sanitise what they send to the wheels.

use core::f32::consts::PI;
use core::ops::{Add, Mul, Neg, Sub};

use shared_types::{FieldGeometry, ROBOT_SIZE_MM};

/// A point or a vector in the field frame, millimetres.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Vec2 {
    /// Along the field, towards the goal we attack.
    pub x: f32,
    /// Across the field, to the left when looking along +x.
    pub y: f32,
}

impl Vec2 {
    /// The origin.
    pub const ZERO: Vec2 = Vec2 { x: 0.0, y: 0.0 };

    /// A vector from its components.
    pub const fn new(x: f32, y: f32) -> Vec2 {
        Vec2 { x, y }
    }

    /// From an `[x, y]` pair.
    pub const fn from_array(a: [f32; 2]) -> Vec2 {
        Vec2 { x: a[0], y: a[1] }
    }

    /// As an `[x, y]` pair.
    pub const fn to_array(self) -> [f32; 2] {
        [self.x, self.y]
    }

    /// The unit vector at `angle_rad` from +x, counter-clockwise.
    pub fn from_angle(angle_rad: f32) -> Vec2 {
        let (s, c) = angle_rad.sin_cos();
        Vec2 { x: c, y: s }
    }

    /// Dot product.
    pub fn dot(self, o: Vec2) -> f32 {
        self.x * o.x + self.y * o.y
    }

    /// z component of the cross product: positive when `o` is counter-clockwise of `self`.
    pub fn cross(self, o: Vec2) -> f32 {
        self.x * o.y - self.y * o.x
    }

    /// Length. For finite vectors this is the expression glibc's `hypotf` evaluates
    /// (`sqrt` of the sum of squares in `f64`, rounded to `f32`), inline: the library call
    /// was 3 % of a headless match. `tests::norm_is_hypot` checks it against `f32::hypot`.
    pub fn norm(self) -> f32 {
        if self.x.is_finite() && self.y.is_finite() {
            let (x, y) = (self.x as f64, self.y as f64);
            (x * x + y * y).sqrt() as f32
        } else {
            self.x.hypot(self.y)
        }
    }

    /// Distance to another point.
    pub fn dist(self, o: Vec2) -> f32 {
        (self - o).norm()
    }

    /// Angle from +x, counter-clockwise, in (-π, π].
    pub fn angle(self) -> f32 {
        self.y.atan2(self.x)
    }

    /// The unit vector along `self`, or `fallback` when `self` is (nearly) zero or not finite.
    pub fn normalized_or(self, fallback: Vec2) -> Vec2 {
        let n = self.norm();
        if n.is_finite() && n > 1e-6 {
            Vec2::new(self.x / n, self.y / n)
        } else {
            fallback
        }
    }

    /// `self` turned 90° counter-clockwise.
    pub fn perp(self) -> Vec2 {
        Vec2::new(-self.y, self.x)
    }

    /// Both components finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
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

impl Neg for Vec2 {
    type Output = Vec2;
    fn neg(self) -> Vec2 {
        Vec2::new(-self.x, -self.y)
    }
}

impl Mul<f32> for Vec2 {
    type Output = Vec2;
    fn mul(self, k: f32) -> Vec2 {
        Vec2::new(self.x * k, self.y * k)
    }
}

pub use shared_types::wrap_angle_f32 as wrap_angle;

/// `a` wrapped into (-π/2, π/2]: the angle error when either end of the robot may lead.
pub fn wrap_half_turn(a: f32) -> f32 {
    let mut r = wrap_angle(a);
    if r > PI / 2.0 {
        r -= PI;
    } else if r <= -PI / 2.0 {
        r += PI;
    }
    r
}

/// `v` clamped to `[lo, hi]`; NaN gives `lo`. Never panics, even for `lo > hi` (gives `lo`).
pub fn clampf(v: f32, lo: f32, hi: f32) -> f32 {
    if v.is_nan() || v < lo {
        lo
    } else if v > hi {
        hi.max(lo)
    } else {
        v
    }
}

/// Distance from point `p` to the segment `a`–`b`.
pub fn dist_to_segment(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = b - a;
    let len2 = ab.dot(ab);
    let t = if len2 > 1e-9 {
        clampf((p - a).dot(ab) / len2, 0.0, 1.0)
    } else {
        0.0
    };
    p.dist(a + ab * t)
}

/// Half the robot's side: the closest a robot centre gets to a wall.
pub const ROBOT_HALF_MM: f32 = ROBOT_SIZE_MM / 2.0;

/// Clearance kept between a robot centre target and the walls.
pub const WALL_MARGIN_MM: f32 = ROBOT_HALF_MM + 10.0;

/// `p` clamped into the field's rectangle shrunk by `margin_mm` on every side (the goals'
/// insides are not part of it).
pub fn clamp_to_field(g: &FieldGeometry, p: Vec2, margin_mm: f32) -> Vec2 {
    let hx = (g.half_length_mm() - margin_mm).max(0.0);
    let hy = (g.half_width_mm() - margin_mm).max(0.0);
    Vec2::new(clampf(p.x, -hx, hx), clampf(p.y, -hy, hy))
}

/// Whether `p` lies in our own goal area grown by `margin_mm` (the area in front of the goal
/// at -x).
pub fn in_own_goal_area(g: &FieldGeometry, p: Vec2, margin_mm: f32) -> bool {
    p.x < -g.half_length_mm() + g.goal_area_depth_mm + margin_mm
        && p.y.abs() < g.goal_area_width_mm / 2.0 + margin_mm
}

/// `p` moved out of our own goal area grown by `margin_mm`, to the nearest edge (front or
/// side). Points outside are returned unchanged.
pub fn out_of_own_goal_area(g: &FieldGeometry, p: Vec2, margin_mm: f32) -> Vec2 {
    if !in_own_goal_area(g, p, margin_mm) {
        return p;
    }
    let front_x = -g.half_length_mm() + g.goal_area_depth_mm + margin_mm;
    let side_y = g.goal_area_width_mm / 2.0 + margin_mm;
    let to_front = front_x - p.x;
    let to_side = side_y - p.y.abs();
    if to_front <= to_side {
        Vec2::new(front_x, p.y)
    } else {
        Vec2::new(p.x, side_y.copysign(if p.y == 0.0 { 1.0 } else { p.y }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn norm_is_hypot() {
        // A fixed xorshift sweep over magnitudes from 1e-3 to 1e5 mm, both signs, plus the
        // special values.
        let mut rng = prng::XorShift64::new(0x9E37_79B9_7F4A_7C15);
        let mut next = || {
            let s = rng.next_u64();
            let m = (s >> 40) as f32 / (1u64 << 24) as f32;
            let e = ((s >> 8) % 9) as i32 - 3;
            let sign = if s & 1 == 0 { 1.0 } else { -1.0 };
            sign * m * 10f32.powi(e)
        };
        for _ in 0..200_000 {
            let v = Vec2::new(next(), next());
            assert_eq!(v.norm().to_bits(), v.x.hypot(v.y).to_bits(), "{v:?}");
        }
        for (x, y) in [
            (0.0, 0.0),
            (-0.0, 3.0),
            (f32::INFINITY, f32::NAN),
            (f32::NAN, 1.0),
            (f32::MAX, f32::MAX),
            (f32::MIN_POSITIVE, 1e-45),
        ] {
            let v = Vec2::new(x, y);
            assert_eq!(v.norm().to_bits(), x.hypot(y).to_bits(), "{v:?}");
        }
    }

    #[test]
    fn wrap_angle_stays_in_range() {
        for k in -20..=20 {
            let a = k as f32 * 0.7;
            let w = wrap_angle(a);
            assert!(w > -PI - 1e-5 && w <= PI + 1e-5, "{a} -> {w}");
            assert!((w.sin() - a.sin()).abs() < 1e-3 && (w.cos() - a.cos()).abs() < 1e-3);
            let h = wrap_half_turn(a);
            assert!(h.abs() <= PI / 2.0 + 1e-5);
        }
        assert_eq!(wrap_angle(f32::NAN), 0.0);
    }

    #[test]
    fn clamp_handles_nan_and_inverted_bounds() {
        assert_eq!(clampf(f32::NAN, -1.0, 1.0), -1.0);
        assert_eq!(clampf(5.0, 2.0, 1.0), 2.0);
        assert_eq!(clampf(0.5, 0.0, 1.0), 0.5);
    }

    #[test]
    fn goal_area_push_out() {
        let g = FieldGeometry::FIVE_A_SIDE;
        let p = out_of_own_goal_area(&g, Vec2::new(-1050.0, 10.0), 0.0);
        assert!(!in_own_goal_area(&g, p, -0.1));
        let q = Vec2::new(0.0, 0.0);
        assert_eq!(out_of_own_goal_area(&g, q, 0.0), q);
    }
}
