//! Basic ray-tracing value types: [`Ray`], axis-aligned boxes [`Aabb`] and intersection records
//! [`Hit`].
//!
//! Conventions: rays are `o + t d` for `t` in the open interval `(0, tmax)`; `d` need not be unit
//! length (then `t` is in units of `|d|`). Callers avoid self-intersection by offsetting origins with
//! [`crate::offset_ray_origin`] instead of using a `tmin`. An empty box has `min = +inf`,
//! `max = -inf`, so that union/grow need no special cases.

use glam::Vec3;

/// A ray `o + t d`, `0 < t < tmax`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Origin.
    pub o: Vec3,
    /// Direction (not necessarily normalised).
    pub d: Vec3,
    /// Exclusive upper bound of the parametric distance.
    pub tmax: f32,
}

impl Ray {
    /// A ray with the given origin, direction and maximum distance.
    #[inline]
    pub fn new(o: Vec3, d: Vec3, tmax: f32) -> Ray {
        Ray { o, d, tmax }
    }

    /// The point at parameter `t`.
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.o + self.d * t
    }
}

/// Closest-hit record. For triangles `u`, `v` are the barycentric weights of the second and third
/// vertex (`p = (1-u-v) p0 + u p1 + v p2`); for spheres they are 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// Primitive id (see [`crate::GeometryBvh::intersect`] for the numbering).
    pub prim: u32,
    /// Barycentric weight of vertex 1.
    pub u: f32,
    /// Barycentric weight of vertex 2.
    pub v: f32,
}

/// Axis-aligned bounding box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Minimum corner.
    pub min: Vec3,
    /// Maximum corner.
    pub max: Vec3,
}

impl Default for Aabb {
    fn default() -> Self {
        Aabb::EMPTY
    }
}

impl Aabb {
    /// The empty box (identity of [`Aabb::union`]).
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    /// Box from two corners (taken as given).
    #[inline]
    pub fn new(min: Vec3, max: Vec3) -> Aabb {
        Aabb { min, max }
    }

    /// Degenerate box around a single point.
    #[inline]
    pub fn from_point(p: Vec3) -> Aabb {
        Aabb { min: p, max: p }
    }

    /// Smallest box containing both boxes.
    #[inline]
    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    /// Smallest box containing this box and the point `p`.
    #[inline]
    pub fn grow(&self, p: Vec3) -> Aabb {
        Aabb {
            min: self.min.min(p),
            max: self.max.max(p),
        }
    }

    /// True when the box contains no point.
    #[inline]
    pub fn is_empty(&self) -> bool {
        !(self.min.x <= self.max.x && self.min.y <= self.max.y && self.min.z <= self.max.z)
    }

    /// `max - min` (zero for an empty box).
    #[inline]
    pub fn extent(&self) -> Vec3 {
        if self.is_empty() {
            Vec3::ZERO
        } else {
            self.max - self.min
        }
    }

    /// Surface area (0 for empty and for flat boxes' missing faces).
    #[inline]
    pub fn surface_area(&self) -> f32 {
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    /// Centre of the box.
    #[inline]
    pub fn centroid(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Index of the longest axis (0, 1, 2).
    #[inline]
    pub fn largest_axis(&self) -> usize {
        let e = self.extent();
        if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        }
    }

    /// True when `p` lies inside or on the box.
    #[inline]
    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// True when `o` lies inside or on this box.
    #[inline]
    pub fn contains_box(&self, o: &Aabb) -> bool {
        o.is_empty() || (self.contains(o.min) && self.contains(o.max))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aabb_basics() {
        let b = Aabb::EMPTY
            .grow(Vec3::new(1.0, 2.0, 3.0))
            .grow(Vec3::new(2.0, 4.0, 6.0));
        assert_eq!(b.extent(), Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(b.surface_area(), 2.0 * (2.0 + 6.0 + 3.0));
        assert_eq!(b.centroid(), Vec3::new(1.5, 3.0, 4.5));
        assert_eq!(b.largest_axis(), 2);
        assert!(Aabb::EMPTY.is_empty());
        assert_eq!(Aabb::EMPTY.surface_area(), 0.0);
        assert_eq!(Aabb::EMPTY.union(&b), b);
        assert!(b.contains(Vec3::new(1.5, 2.0, 6.0)));
        assert!(!b.contains(Vec3::new(0.5, 2.0, 6.0)));
        assert_eq!(Aabb::from_point(Vec3::ONE).surface_area(), 0.0);
    }
}
