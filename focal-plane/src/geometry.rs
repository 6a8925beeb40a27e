//! Plane geometry in focal-plane millimetres.

use std::ops::{Add, Mul, Sub};

/// A point or vector in the focal plane (mm).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point {
    /// x (mm).
    pub x: f64,
    /// y (mm).
    pub y: f64,
}

impl Point {
    /// A point from Cartesian coordinates.
    pub const fn new(x: f64, y: f64) -> Point {
        Point { x, y }
    }

    /// A point from polar coordinates (mm, degrees), the layout files' convention.
    pub fn from_polar(r: f64, theta_deg: f64) -> Point {
        let t = theta_deg.to_radians();
        Point::new(r * t.cos(), r * t.sin())
    }

    /// Distance from the origin (a plain square root: focal-plane millimetres never come
    /// near the overflow `hypot` guards against, and it is several times faster).
    pub fn norm(self) -> f64 {
        (self.x * self.x + self.y * self.y).sqrt()
    }

    /// Polar angle in degrees, −180..180.
    pub fn angle_deg(self) -> f64 {
        self.y.atan2(self.x).to_degrees()
    }

    /// Distance to another point.
    pub fn distance(self, other: Point) -> f64 {
        (self - other).norm()
    }
}

impl Add for Point {
    type Output = Point;
    fn add(self, o: Point) -> Point {
        Point::new(self.x + o.x, self.y + o.y)
    }
}

impl Sub for Point {
    type Output = Point;
    fn sub(self, o: Point) -> Point {
        Point::new(self.x - o.x, self.y - o.y)
    }
}

impl Mul<f64> for Point {
    type Output = Point;
    fn mul(self, k: f64) -> Point {
        Point::new(self.x * k, self.y * k)
    }
}
