//! The elementary transforms of Mitsuba's `<transform>` element, in double precision.
//!
//! Conventions (checked against Mitsuba 3's `Transform` and `dr::rotate`):
//! * Elements compose by left multiplication: for `<translate/><rotate/>` the result is
//!   `R · T`, i.e. later elements apply after earlier ones to a point.
//! * `rotate(axis, degrees)` is the Rodrigues matrix `cos·I + (1 − cos)·a·aᵀ + sin·[a]×` with the
//!   axis used *as given*: Mitsuba does not normalise it, so a non-unit axis also scales.
//! * `look_at(origin, target, up)`: columns are `left = normalize(up × dir)`, `new_up = dir × left`,
//!   `dir = normalize(target − origin)` and `origin`, so local +z maps to the view direction and
//!   local +x to `up × dir`. A missing or zero `up` is replaced by the first vector of
//!   [`coordinate_system`]`(dir)`.
//! * `<matrix>` values are row-major; 9 values fill the upper-left 3×3 block.

use glam::{DMat4, DVec3, DVec4};

pub fn translate(v: DVec3) -> DMat4 {
    DMat4::from_translation(v)
}

pub fn scale(v: DVec3) -> DMat4 {
    DMat4::from_scale(v)
}

/// Rotation by `degrees` around `axis` (not normalised, as in Mitsuba).
pub fn rotate(axis: DVec3, degrees: f64) -> DMat4 {
    let (s, c) = degrees.to_radians().sin_cos();
    let c1 = 1.0 - c;
    let a = axis;
    // Rows of the 3×3 block.
    let r0 = [
        a.x * a.x * c1 + c,
        a.x * a.y * c1 - a.z * s,
        a.x * a.z * c1 + a.y * s,
    ];
    let r1 = [
        a.x * a.y * c1 + a.z * s,
        a.y * a.y * c1 + c,
        a.y * a.z * c1 - a.x * s,
    ];
    let r2 = [
        a.x * a.z * c1 - a.y * s,
        a.y * a.z * c1 + a.x * s,
        a.z * a.z * c1 + c,
    ];
    DMat4::from_cols(
        DVec4::new(r0[0], r1[0], r2[0], 0.0),
        DVec4::new(r0[1], r1[1], r2[1], 0.0),
        DVec4::new(r0[2], r1[2], r2[2], 0.0),
        DVec4::W,
    )
}

/// Duff et al. 2017 orthonormal basis as used by Mitsuba's `coordinate_system(n)`; returns the two
/// tangent vectors `(s, t)`.
pub fn coordinate_system(n: DVec3) -> (DVec3, DVec3) {
    let sign = 1f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        DVec3::new(n.x * n.x * a * sign + 1.0, b * sign, -n.x * sign),
        DVec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// Mitsuba's `Transform4d::look_at`. Returns `None` when the result contains NaN (origin equal to
/// target, or `up` parallel to the view direction).
pub fn look_at(origin: DVec3, target: DVec3, up: Option<DVec3>) -> Option<DMat4> {
    let dir = (target - origin).normalize();
    let up = match up {
        Some(u) if u != DVec3::ZERO => u,
        _ => coordinate_system(dir).0,
    };
    let left = up.cross(dir).normalize();
    let new_up = dir.cross(left);
    let m = DMat4::from_cols(
        left.extend(0.0),
        new_up.extend(0.0),
        dir.extend(0.0),
        origin.extend(1.0),
    );
    if m.is_nan() {
        None
    } else {
        Some(m)
    }
}

/// Matrix from 16 (4×4) or 9 (3×3) row-major values; `None` for any other count.
pub fn from_row_major(values: &[f64]) -> Option<DMat4> {
    match values.len() {
        16 => {
            let mut a = [0.0; 16];
            a.copy_from_slice(values);
            Some(DMat4::from_cols_array(&a).transpose())
        }
        9 => {
            let mut m = DMat4::IDENTITY;
            for i in 0..3 {
                for j in 0..3 {
                    m.col_mut(j)[i] = values[i * 3 + j];
                }
            }
            Some(m)
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Compares against row-major reference rows, absolute tolerance `tol`.
    pub(crate) fn assert_rows(m: DMat4, rows: [[f64; 4]; 4], tol: f64) {
        for (i, row) in rows.iter().enumerate() {
            for (j, want) in row.iter().enumerate() {
                let got = m.col(j)[i];
                assert!(
                    (got - want).abs() <= tol,
                    "m[{i}][{j}] = {got}, want {want}\n{m:?}"
                );
            }
        }
    }

    // Reference matrices: Mitsuba 3.9.1 Python API, `mi.set_variant('scalar_rgb')`,
    // `mi.ScalarTransform4d.look_at(origin=[1,2,3], target=[-2,0.5,7], up=[0.3,1,0.2]).matrix`,
    // `mi.ScalarTransform4d.rotate([1,2,3], 33).matrix` and `.rotate([0,1,0], 120)`, printed as
    // Python floats (rows). These are double-precision results, so the tolerance is 1e-12.

    #[test]
    fn look_at_matches_mitsuba() {
        let m = look_at(
            DVec3::new(1.0, 2.0, 3.0),
            DVec3::new(-2.0, 0.5, 7.0),
            Some(DVec3::new(0.3, 1.0, 0.2)),
        )
        .unwrap();
        assert_rows(
            m,
            [
                [
                    0.8092706446900414,
                    0.12167906264089358,
                    -0.5746957711326908,
                    1.0,
                ],
                [
                    -0.3387644559167615,
                    0.8959184315929496,
                    -0.2873478855663454,
                    2.0,
                ],
                [
                    0.47991631254874545,
                    0.42722870882802627,
                    0.7662610281769211,
                    3.0,
                ],
                [0.0, 0.0, 0.0, 1.0],
            ],
            1e-12,
        );
    }

    #[test]
    fn look_at_without_up_matches_mitsuba() {
        // Mitsuba XML <lookat origin="1, 2, 3" target="-2, 0.5, 7"/> (no up) in a perspective sensor,
        // read back with mi.traverse (single precision, hence the 1e-6 tolerance).
        let m = look_at(DVec3::new(1.0, 2.0, 3.0), DVec3::new(-2.0, 0.5, 7.0), None).unwrap();
        assert_rows(
            m,
            [
                [
                    0.09349558502435684,
                    0.8130088448524475,
                    -0.5746957659721375,
                    1.0,
                ],
                [
                    -0.9532521963119507,
                    -0.09349558502435684,
                    -0.2873478829860687,
                    2.0,
                ],
                [
                    -0.2873478829860687,
                    0.5746957659721375,
                    0.7662610411643982,
                    3.0,
                ],
                [0.0, 0.0, 0.0, 1.0],
            ],
            1e-6,
        );
        assert!(look_at(DVec3::ONE, DVec3::ONE, None).is_none());
        assert!(look_at(DVec3::ZERO, DVec3::Z, Some(DVec3::Z)).is_none());
    }

    #[test]
    fn rotate_matches_mitsuba() {
        assert_rows(
            rotate(DVec3::new(1.0, 2.0, 3.0), 33.0),
            [
                [1.0, -1.3112582409359295, 1.573266366193782, 0.0],
                [
                    1.9565759691542333,
                    1.4839882961637278,
                    0.4233375573124286,
                    0.0,
                ],
                [
                    -0.6052897738663263,
                    1.5126156273424827,
                    2.2906354564366076,
                    0.0,
                ],
                [0.0, 0.0, 0.0, 1.0],
            ],
            1e-12,
        );
        assert_rows(
            rotate(DVec3::Y, 120.0),
            [
                [-0.4999999999999998, 0.0, 0.8660254037844388, 0.0],
                [0.0, 1.0, 0.0, 0.0],
                [-0.8660254037844388, 0.0, -0.4999999999999998, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ],
            1e-12,
        );
    }

    #[test]
    fn coordinate_system_matches_mitsuba() {
        // mi.coordinate_system([-0.6, 0, 0.8]) -> ([0.8, 0, 0.6], [0, 1, -0]).
        let (s, t) = coordinate_system(DVec3::new(-0.6, 0.0, 0.8));
        assert!((s - DVec3::new(0.8, 0.0, 0.6)).length() < 1e-12);
        assert!((t - DVec3::new(0.0, 1.0, 0.0)).length() < 1e-12);
    }

    #[test]
    fn matrix_row_major() {
        let v: Vec<f64> = (1..=16).map(f64::from).collect();
        let m = from_row_major(&v).unwrap();
        assert_eq!(m.col(3)[0], 4.0);
        assert_eq!(m.col(0)[1], 5.0);
        let m3 = from_row_major(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]).unwrap();
        assert_eq!(m3.col(2)[0], 3.0);
        assert_eq!(m3.col(3), DVec4::W);
        assert!(from_row_major(&[1.0; 5]).is_none());
    }
}
