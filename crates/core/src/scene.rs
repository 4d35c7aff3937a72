//! The renderable scene: geometry (triangle meshes and analytic spheres in one BVH), materials,
//! emitters, camera and film settings. Immutable and `Sync` while rendering.
//!
//! Conventions: all geometry is stored in world space. Triangle winding defines the geometric
//! normal `ng = normalize((p1 − p0) × (p2 − p0))`; `flip_normals` flips it and the shading normal.
//! Sphere normals point outwards unless flipped. Shading normals come from interpolated vertex
//! normals when a mesh has them (and `face_normals` is off), else they equal `ng`.

use crate::camera::Camera;
use crate::film::Filter;
use crate::light::Light;
use crate::material::Material;
use bslc_accel::{offset_ray_origin, GeometryBvh, Ray, Sphere};
use bslc_math::{Frame, Vec2, Vec3};

/// A triangle mesh in world space.
#[derive(Clone, Debug, Default)]
pub struct MeshShape {
    pub positions: Vec<Vec3>,
    pub normals: Option<Vec<Vec3>>,
    pub uvs: Option<Vec<Vec2>>,
    pub triangles: Vec<[u32; 3]>,
}

impl MeshShape {
    /// Area of triangle `t` (vertex indices into `positions`).
    #[inline]
    pub fn triangle_area(&self, t: &[u32; 3]) -> f32 {
        let (a, b, c) = (
            self.positions[t[0] as usize],
            self.positions[t[1] as usize],
            self.positions[t[2] as usize],
        );
        0.5 * (b - a).cross(c - a).length()
    }
}

/// Geometry of one shape.
#[derive(Clone, Debug)]
pub enum ShapeGeometry {
    Mesh(MeshShape),
    Sphere { center: Vec3, radius: f32 },
}

/// A shape with its material and optional area emitter.
#[derive(Clone, Debug)]
pub struct Shape {
    pub geometry: ShapeGeometry,
    pub material: u32,
    /// Index into `Scene::lights` of the area emitter attached to this shape.
    pub emitter: Option<u32>,
    pub flip_normals: bool,
    /// Index of the first BVH primitive of this shape.
    pub first_prim: u32,
    /// Whether anything evaluated at a hit reads its uv (a textured material or area emitter;
    /// [`crate::material::Material::uses_uv`]). When false, sphere hits skip the uv (an atan2
    /// and an acos, a few per cent of a short path's cost) and leave it (0, 0): nothing reads it.
    pub uv_used: bool,
    /// Human-readable name (the XML id) for diagnostics.
    pub name: String,
}

/// A ray–surface intersection with its local geometry.
#[derive(Clone, Copy, Debug)]
pub struct Interaction {
    pub p: Vec3,
    pub t: f32,
    /// Geometric normal (unit, after flip_normals).
    pub ng: Vec3,
    /// Shading frame (normal = interpolated shading normal, tangent from dp/du when known).
    pub frame: Frame,
    pub uv: Vec2,
    pub shape: u32,
    /// Primitive index within the shape (triangle index; 0 for spheres).
    pub prim: u32,
}

impl Interaction {
    /// A ray origin for leaving this point in direction `w` without self-intersection.
    #[inline]
    pub fn spawn_point(&self, w: Vec3) -> Vec3 {
        offset_ray_origin(self.p, self.ng, w)
    }
}

/// The scene.
pub struct Scene {
    pub shapes: Vec<Shape>,
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    pub camera: Camera,
    pub filter: Filter,
    /// Default samples per pixel from the scene file.
    pub spp: u32,
    pub bvh: GeometryBvh,
    /// BVH primitive → shape index (one entry per triangle; spheres follow all triangles).
    prim_shape: Vec<u32>,
    sphere_shape: Vec<u32>,
    num_triangles: u32,
    /// Bounding sphere of the scene geometry (for distant lights).
    pub bounds_center: Vec3,
    pub bounds_radius: f32,
    /// Index of the environment emitter, if any (hit by escaping rays).
    pub environment: Option<u32>,
    /// Power-proportional light selection for NEE and light subpaths.
    pub light_selection: crate::light::LightSelection,
}

impl Scene {
    /// Assembles a scene and builds its BVH. Shapes' `first_prim` fields are assigned here.
    pub fn new(
        mut shapes: Vec<Shape>,
        materials: Vec<Material>,
        lights: Vec<Light>,
        camera: Camera,
        filter: Filter,
        spp: u32,
    ) -> Scene {
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        let mut spheres = Vec::new();
        let mut prim_shape = Vec::new();
        let mut sphere_shape = Vec::new();
        for (si, s) in shapes.iter_mut().enumerate() {
            if let ShapeGeometry::Mesh(m) = &s.geometry {
                s.first_prim = triangles.len() as u32;
                let base = positions.len() as u32;
                positions.extend_from_slice(&m.positions);
                for t in &m.triangles {
                    triangles.push([t[0] + base, t[1] + base, t[2] + base]);
                    prim_shape.push(si as u32);
                }
            }
        }
        let num_triangles = triangles.len() as u32;
        for (si, s) in shapes.iter_mut().enumerate() {
            if let ShapeGeometry::Sphere { center, radius } = s.geometry {
                s.first_prim = num_triangles + spheres.len() as u32;
                spheres.push(Sphere { center, radius });
                sphere_shape.push(si as u32);
            }
        }
        let bvh = GeometryBvh::build(&positions, &triangles, &spheres);
        let b = bvh.bounds();
        let (bounds_center, bounds_radius) = if b.min.x <= b.max.x {
            let c = (b.min + b.max) * 0.5;
            (c, (b.max - c).length().max(1e-3))
        } else {
            (Vec3::ZERO, 1.0)
        };
        let environment = lights
            .iter()
            .position(|l| l.is_environment())
            .map(|i| i as u32);
        let light_selection = crate::light::LightSelection::by_power(&lights, bounds_radius);
        Scene {
            environment,
            light_selection,
            shapes,
            materials,
            lights,
            camera,
            filter,
            spp,
            bvh,
            prim_shape,
            sphere_shape,
            num_triangles,
            bounds_center,
            bounds_radius,
        }
    }

    /// Closest intersection along `ray`.
    pub fn intersect(&self, ray: &Ray) -> Option<Interaction> {
        crate::integrator::count_ray();
        let hit = self.bvh.intersect(ray)?;
        Some(self.interaction(ray, hit.t, hit.prim, hit.u, hit.v))
    }

    /// Whether anything blocks the open segment from `p0` to `p1` (both already offset).
    pub fn occluded_segment(&self, p0: Vec3, p1: Vec3) -> bool {
        let d = p1 - p0;
        let len = d.length();
        if !(len > 0.0) {
            return false;
        }
        // Shorten slightly so that the far end's own surface is not hit.
        crate::integrator::count_ray();
        self.bvh
            .occluded(&Ray::new(p0, d / len, len * (1.0 - 1e-4)))
    }

    /// Whether anything blocks the ray (up to its tmax).
    pub fn occluded(&self, ray: &Ray) -> bool {
        crate::integrator::count_ray();
        self.bvh.occluded(ray)
    }

    fn interaction(&self, ray: &Ray, t: f32, prim: u32, u: f32, v: f32) -> Interaction {
        if prim < self.num_triangles {
            let si = self.prim_shape[prim as usize];
            let shape = &self.shapes[si as usize];
            let local = prim - shape.first_prim;
            let ShapeGeometry::Mesh(m) = &shape.geometry else {
                unreachable!("triangle prim of a non-mesh shape")
            };
            let [i0, i1, i2] = m.triangles[local as usize];
            let (p0, p1, p2) = (
                m.positions[i0 as usize],
                m.positions[i1 as usize],
                m.positions[i2 as usize],
            );
            let w = 1.0 - u - v;
            // Barycentric interpolation is more accurate than o + t·d for the hit point.
            let p = p0 * w + p1 * u + p2 * v;
            let e1 = p1 - p0;
            let e2 = p2 - p0;
            let mut ng = e1.cross(e2).normalize_or_zero();
            let (uv, dpdu) = match &m.uvs {
                Some(uvs) => {
                    let (t0, t1, t2) = (uvs[i0 as usize], uvs[i1 as usize], uvs[i2 as usize]);
                    let uv = t0 * w + t1 * u + t2 * v;
                    let (du1, du2) = (t1 - t0, t2 - t0);
                    let det = du1.x * du2.y - du1.y * du2.x;
                    let dpdu = if det.abs() > 1e-20 {
                        (e1 * du2.y - e2 * du1.y) / det
                    } else {
                        Vec3::ZERO
                    };
                    (uv, dpdu)
                }
                None => (Vec2::new(u, v), Vec3::ZERO),
            };
            let mut ns = match &m.normals {
                Some(n) => {
                    let s = n[i0 as usize] * w + n[i1 as usize] * u + n[i2 as usize] * v;
                    let s = s.normalize_or_zero();
                    if s == Vec3::ZERO {
                        ng
                    } else {
                        s
                    }
                }
                None => ng,
            };
            if shape.flip_normals {
                ng = -ng;
                ns = -ns;
            }
            Interaction {
                p,
                t,
                ng,
                frame: Frame::from_normal_tangent(ns, dpdu),
                uv,
                shape: si,
                prim: local,
            }
        } else {
            let k = (prim - self.num_triangles) as usize;
            let si = self.sphere_shape[k];
            let shape = &self.shapes[si as usize];
            let ShapeGeometry::Sphere { center, radius } = shape.geometry else {
                unreachable!("sphere prim of a non-sphere shape")
            };
            let sph = Sphere { center, radius };
            let p = sph.reproject(ray.o + ray.d * t);
            let mut n = ((p - center) / radius).normalize_or_zero();
            // Mitsuba's sphere uv: u = φ/2π, v = θ/π in the local frame (z up).
            let uv = if shape.uv_used {
                let phi = n.y.atan2(n.x);
                let phi = if phi < 0.0 {
                    phi + 2.0 * std::f32::consts::PI
                } else {
                    phi
                };
                let theta = n.z.clamp(-1.0, 1.0).acos();
                Vec2::new(
                    phi * 0.5 * std::f32::consts::FRAC_1_PI,
                    theta * std::f32::consts::FRAC_1_PI,
                )
            } else {
                Vec2::ZERO
            };
            let dpdu = Vec3::new(-n.y, n.x, 0.0);
            if shape.flip_normals {
                n = -n;
            }
            Interaction {
                p,
                t,
                ng: n,
                frame: Frame::from_normal_tangent(n, dpdu),
                uv,
                shape: si,
                prim: 0,
            }
        }
    }

    /// Surface area of a shape (world space).
    pub fn shape_area(&self, shape: u32) -> f32 {
        match &self.shapes[shape as usize].geometry {
            ShapeGeometry::Mesh(m) => m.triangles.iter().map(|t| m.triangle_area(t)).sum(),
            ShapeGeometry::Sphere { radius, .. } => 4.0 * std::f32::consts::PI * radius * radius,
        }
    }
}
