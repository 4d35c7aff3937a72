//! Perspective pinhole camera with Mitsuba 3's conventions, plus the inverse mapping (world point →
//! raster position, importance and pdfs) that light tracing and BPT need.
//!
//! Conventions:
//! - Camera space: +z looks forward, +y is up, +x is *left* (Mitsuba's `look_at` builds the frame
//!   [left, up, dir]); raster x grows to the right and raster y downwards, so raster (0, 0) is the
//!   top-left corner of the image.
//! - `fov_axis`: `x`, `y`, `diagonal`, `smaller`, `larger` select the image extent that `fov` spans.
//! - Importance (Veach 1997 §8.1, pbrt-v4 §5.2.3): with the image plane at distance 1 of area A
//!   (camera-space units) and W×H pixels, the pixel-normalised importance is
//!   `We(ω) = (W·H / A) / cos⁴θ`, and the per-pixel solid-angle density of a primary ray is
//!   `(W·H / A) / cos³θ`. With these, a light vertex x contributes `β · f · G(x, c) · We` to the pixel
//!   it projects into (per light path), which estimates the same box-filtered pixel integral as the
//!   camera rays.

use bslc_math::Vec3;

/// Which image axis the field of view spans.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FovAxis {
    X,
    Y,
    Diagonal,
    Smaller,
    Larger,
}

impl FovAxis {
    /// Parses Mitsuba's names.
    pub fn parse(s: &str) -> Option<FovAxis> {
        Some(match s {
            "x" => FovAxis::X,
            "y" => FovAxis::Y,
            "diagonal" => FovAxis::Diagonal,
            "smaller" => FovAxis::Smaller,
            "larger" => FovAxis::Larger,
            _ => return None,
        })
    }
}

/// A perspective pinhole camera.
#[derive(Clone, Debug)]
pub struct Camera {
    pub origin: Vec3,
    /// World-space camera axes (orthonormal): local +x (left), +y (up), +z (forward).
    pub left: Vec3,
    pub up: Vec3,
    pub forward: Vec3,
    pub width: u32,
    pub height: u32,
    /// tan of the half field of view along x and y.
    pub tan_half_x: f32,
    pub tan_half_y: f32,
    pub near_clip: f32,
    pub far_clip: f32,
    /// Area of the image rectangle on the plane z = 1 (camera space).
    plane_area: f32,
    /// Construction parameters (to rebuild at another resolution).
    to_world: glam::Mat4,
    fov_degrees: f32,
    fov_axis: FovAxis,
}

/// A primary ray with its direction density.
#[derive(Clone, Copy, Debug)]
pub struct CameraRay {
    pub origin: Vec3,
    pub dir: Vec3,
    /// Cosine between the ray and the camera's forward axis.
    pub cos_theta: f32,
}

/// The camera seen from a world point (for light tracing and MIS).
#[derive(Clone, Copy, Debug)]
pub struct CameraProjection {
    /// Raster position (pixels, top-left origin).
    pub raster: [f32; 2],
    /// Unit direction from the camera to the point.
    pub dir: Vec3,
    pub distance: f32,
    pub cos_theta: f32,
    /// Pixel-normalised importance `We` (per unit solid angle).
    pub importance: f32,
}

impl Camera {
    /// Builds a camera from a camera-to-world affine matrix (columns: left, up, forward, origin;
    /// non-orthonormal matrices are orthonormalised, keeping their handedness), a field of view in
    /// degrees and its axis.
    pub fn new(
        to_world: glam::Mat4,
        fov_degrees: f32,
        fov_axis: FovAxis,
        width: u32,
        height: u32,
        near_clip: f32,
        far_clip: f32,
    ) -> Camera {
        let origin = to_world.transform_point3(Vec3::ZERO);
        let forward = to_world.transform_vector3(Vec3::Z).normalize();
        let up_raw = to_world.transform_vector3(Vec3::Y);
        let up = (up_raw - forward * forward.dot(up_raw)).normalize();
        let left_raw = to_world.transform_vector3(Vec3::X);
        // Keep the matrix's handedness: Bitterli-style scenes mirror x with a negative scale.
        let left = if left_raw.dot(up.cross(forward)) >= 0.0 {
            up.cross(forward)
        } else {
            forward.cross(up)
        };
        let aspect = width as f32 / height as f32;
        let t = (0.5 * fov_degrees.to_radians()).tan();
        let (tx, ty) = match fov_axis {
            FovAxis::X => (t, t / aspect),
            FovAxis::Y => (t * aspect, t),
            FovAxis::Diagonal => {
                let d = (1.0 + 1.0 / (aspect * aspect)).sqrt();
                let tx = t / d;
                (tx, tx / aspect)
            }
            FovAxis::Smaller => {
                if aspect >= 1.0 {
                    (t * aspect, t)
                } else {
                    (t, t / aspect)
                }
            }
            FovAxis::Larger => {
                if aspect >= 1.0 {
                    (t, t / aspect)
                } else {
                    (t * aspect, t)
                }
            }
        };
        Camera {
            origin,
            left,
            up,
            forward,
            width,
            height,
            tan_half_x: tx,
            tan_half_y: ty,
            near_clip,
            far_clip,
            plane_area: 4.0 * tx * ty,
            to_world,
            fov_degrees,
            fov_axis,
        }
    }

    /// The same camera rendering at another resolution (the field of view keeps its meaning).
    pub fn with_resolution(&self, width: u32, height: u32) -> Camera {
        Camera::new(
            self.to_world,
            self.fov_degrees,
            self.fov_axis,
            width,
            height,
            self.near_clip,
            self.far_clip,
        )
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Primary ray through raster position (x, y) in pixels.
    #[inline]
    pub fn generate_ray(&self, raster_x: f32, raster_y: f32) -> CameraRay {
        let nx = raster_x / self.width as f32 * 2.0 - 1.0;
        let ny = raster_y / self.height as f32 * 2.0 - 1.0;
        // raster right = camera -x (left axis), raster down = camera -y.
        let local = Vec3::new(-nx * self.tan_half_x, -ny * self.tan_half_y, 1.0);
        let inv_len = 1.0 / local.length();
        let dir = (self.left * local.x + self.up * local.y + self.forward) * inv_len;
        let dir = dir.normalize();
        CameraRay {
            origin: self.origin,
            dir,
            cos_theta: inv_len,
        }
    }

    /// Per-pixel solid-angle density of a primary ray with the given cosine to the forward axis.
    #[inline]
    pub fn pdf_direction(&self, cos_theta: f32) -> f32 {
        let pixels = self.pixel_count() as f32;
        pixels / (self.plane_area * cos_theta * cos_theta * cos_theta)
    }

    /// Pixel-normalised importance for a direction with the given cosine.
    #[inline]
    pub fn importance(&self, cos_theta: f32) -> f32 {
        self.pdf_direction(cos_theta) / cos_theta
    }

    /// Projects a world point into the image. Returns `None` behind the camera, outside the image
    /// or outside the clip range.
    pub fn project(&self, p: Vec3) -> Option<CameraProjection> {
        let v = p - self.origin;
        let distance = v.length();
        if !(distance > 0.0) {
            return None;
        }
        let dir = v / distance;
        let z = dir.dot(self.forward);
        if z <= 0.0 {
            return None;
        }
        let lx = dir.dot(self.left) / z;
        let ly = dir.dot(self.up) / z;
        let nx = -lx / self.tan_half_x;
        let ny = -ly / self.tan_half_y;
        let rx = (nx + 1.0) * 0.5 * self.width as f32;
        let ry = (ny + 1.0) * 0.5 * self.height as f32;
        if !(rx >= 0.0 && rx < self.width as f32 && ry >= 0.0 && ry < self.height as f32) {
            return None;
        }
        let depth = distance * z;
        if depth < self.near_clip || depth > self.far_clip {
            return None;
        }
        Some(CameraProjection {
            raster: [rx, ry],
            dir,
            distance,
            cos_theta: z,
            importance: self.importance(z),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bslc_math::Pcg32;

    fn look_at(origin: Vec3, target: Vec3, up: Vec3) -> glam::Mat4 {
        // Mitsuba's look_at: columns [left, up', dir, origin], left = normalize(up × dir).
        let dir = (target - origin).normalize();
        let left = up.cross(dir).normalize();
        let new_up = dir.cross(left);
        glam::Mat4::from_cols(
            left.extend(0.0),
            new_up.extend(0.0),
            dir.extend(0.0),
            origin.extend(1.0),
        )
    }

    fn test_camera() -> Camera {
        let m = look_at(Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.0, 0.5, -1.0), Vec3::Y);
        Camera::new(m, 40.0, FovAxis::Smaller, 64, 48, 1e-2, 1e4)
    }

    #[test]
    fn project_inverts_generate_ray() {
        let cam = test_camera();
        let mut rng = Pcg32::new(1, 2);
        for _ in 0..1000 {
            let rx = rng.next_f32() * 64.0;
            let ry = rng.next_f32() * 48.0;
            let ray = cam.generate_ray(rx, ry);
            let p = ray.origin + ray.dir * (0.5 + 10.0 * rng.next_f32());
            let proj = cam.project(p).expect("point in view");
            assert!((proj.raster[0] - rx).abs() < 2e-3 && (proj.raster[1] - ry).abs() < 2e-3);
            assert!((proj.cos_theta - ray.cos_theta).abs() < 1e-5);
        }
    }

    #[test]
    fn raster_orientation_matches_mitsuba() {
        // Looking down -z from +z with y up: the top-left pixel sees (-x, +y), i.e. left is -x.
        let m = look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y);
        let cam = Camera::new(m, 90.0, FovAxis::X, 100, 100, 1e-3, 1e3);
        let tl = cam.generate_ray(0.0, 0.0).dir;
        assert!(tl.x < 0.0 && tl.y > 0.0 && tl.z < 0.0, "{tl:?}");
        let center = cam.generate_ray(50.0, 50.0).dir;
        assert!((center - Vec3::new(0.0, 0.0, -1.0)).length() < 1e-6);
        // fov 90 along x: the right edge ray is at 45 degrees.
        let right = cam.generate_ray(100.0, 50.0).dir;
        assert!((right.x - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-5);
    }

    #[test]
    fn direction_pdf_integrates_to_pixel_count() {
        // ∫ pdf_direction dω over the image = number of pixels (it is a per-pixel density).
        let cam = test_camera();
        let mut rng = Pcg32::new(3, 4);
        let n = 200_000;
        let mut sum = 0.0f64;
        for _ in 0..n {
            // sample the image plane uniformly: dω = cos³θ dA, so E[pdf · cos³θ · A] = Σ.
            let ray = cam.generate_ray(rng.next_f32() * 64.0, rng.next_f32() * 48.0);
            let c = ray.cos_theta;
            sum += (cam.pdf_direction(c) * c * c * c * cam.plane_area) as f64;
        }
        let avg = sum / n as f64;
        assert!((avg - 64.0 * 48.0).abs() / (64.0 * 48.0) < 1e-4, "{avg}");
    }
}
