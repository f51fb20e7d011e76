//! Frame orientations as MJCF writes them, turned into unit quaternions the way MuJoCo does
//! (`ResolveOrientation` and `mjuu_z2quat` in MuJoCo's `user_objects.cc` / `user_util.cc`).
//!
//! Quaternions are `(w, x, y, z)` in MJCF and [`DQuat`] here; `q1 * q2` is the Hamilton product
//! in both, so "rotate by q2, then by q1" reads the same way.

use glam::{DMat3, DQuat, DVec3};

/// MuJoCo's `mjEPS`: vectors shorter than this cannot be normalized.
const EPS: f64 = 1e-14;

/// One of the five ways MJCF gives a frame's orientation, angles still in the file's unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Orientation {
    /// `quat="w x y z"`, normalized by MuJoCo.
    Quat([f64; 4]),
    /// `axisangle="x y z a"`: rotation by `a` about the (normalized) axis.
    AxisAngle([f64; 4]),
    /// `xyaxes="x0 x1 x2 y0 y1 y2"`: the frame's x and y axes; y is made orthogonal to x,
    /// z = x × y.
    XyAxes([f64; 6]),
    /// `zaxis="x y z"`: the minimal rotation taking (0, 0, 1) to this direction.
    ZAxis([f64; 3]),
    /// `euler="a b c"`: three rotations about the axes named by the compiler's `eulerseq`.
    Euler([f64; 3]),
}

/// The compiler settings that affect orientations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct AngleConvention {
    /// Angles in degrees (MuJoCo's default) rather than radians.
    pub(crate) degree: bool,
    /// Euler axis sequence, e.g. `b"xyz"`: lower case rotates about the moving (intrinsic) axes
    /// (post-multiply), upper case about the fixed (extrinsic) axes (pre-multiply).
    pub(crate) eulerseq: [u8; 3],
}

impl Default for AngleConvention {
    fn default() -> Self {
        AngleConvention {
            degree: true,
            eulerseq: *b"xyz",
        }
    }
}

impl AngleConvention {
    /// An angle of the file in radians.
    pub(crate) fn radians(&self, angle: f64) -> f64 {
        if self.degree {
            angle.to_radians()
        } else {
            angle
        }
    }
}

/// The unit quaternion of `orientation`, or why it has none (a zero-length axis, ...).
pub(crate) fn resolve(
    orientation: Orientation,
    convention: AngleConvention,
) -> Result<DQuat, &'static str> {
    match orientation {
        Orientation::Quat([w, x, y, z]) => {
            let scale = [w, x, y, z].iter().fold(0.0f64, |m, c| m.max(c.abs()));
            let q = DQuat::from_xyzw(x, y, z, w) / scale.max(f64::MIN_POSITIVE);
            if q.length() * scale < EPS {
                return Err("quaternion has zero length");
            }
            Ok(q.normalize())
        }
        Orientation::AxisAngle([x, y, z, angle]) => {
            let axis = unit(DVec3::new(x, y, z)).ok_or("axisangle axis too small")?;
            Ok(DQuat::from_axis_angle(axis, convention.radians(angle)))
        }
        Orientation::XyAxes([x0, x1, x2, y0, y1, y2]) => {
            let x = unit(DVec3::new(x0, x1, x2)).ok_or("xaxis too small")?;
            // Scaling y first does not change the direction MuJoCo gets, and cannot overflow.
            let y = unit(DVec3::new(y0, y1, y2)).ok_or("yaxis too small")?;
            let y = unit(y - x * x.dot(y)).ok_or("yaxis parallel to xaxis")?;
            let z = unit(x.cross(y)).ok_or("cross(xaxis, yaxis) too small")?;
            Ok(DQuat::from_mat3(&DMat3::from_cols(x, y, z)).normalize())
        }
        Orientation::ZAxis([x, y, z]) => {
            let axis = unit(DVec3::new(x, y, z)).ok_or("zaxis too small")?;
            Ok(z_to_quat(axis))
        }
        Orientation::Euler(angles) => {
            let mut q = DQuat::IDENTITY;
            for (angle, &axis) in angles.iter().zip(&convention.eulerseq) {
                let angle = convention.radians(*angle);
                let rotation = match axis.to_ascii_lowercase() {
                    b'x' => DQuat::from_rotation_x(angle),
                    b'y' => DQuat::from_rotation_y(angle),
                    b'z' => DQuat::from_rotation_z(angle),
                    _ => return Err("euler sequence can only contain x, y, z, X, Y, Z"),
                };
                q = if axis.is_ascii_lowercase() {
                    q * rotation
                } else {
                    rotation * q
                };
            }
            Ok(q.normalize())
        }
    }
}

/// `v / |v|`, or `None` when |v| < 1e-14 (MuJoCo's `mjEPS`); no overflow for huge `v`.
pub(crate) fn unit(v: DVec3) -> Option<DVec3> {
    let scale = v.abs().max_element();
    if scale.is_nan() || scale <= 0.0 {
        return None;
    }
    let scaled = v / scale;
    let length = scaled.length();
    (length * scale >= EPS).then(|| scaled / length)
}

/// The minimal rotation taking (0, 0, 1) to the unit vector `to` (MuJoCo's `mjuu_z2quat`):
/// axis = z × to normalized, angle = atan2(|z × to|, to_z). Antiparallel: half a turn about x.
pub(crate) fn z_to_quat(to: DVec3) -> DQuat {
    let cross = DVec3::Z.cross(to);
    let s = cross.length();
    let axis = if s < 1e-10 { DVec3::X } else { cross / s };
    DQuat::from_axis_angle(axis, s.atan2(to.z))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn radians() -> AngleConvention {
        AngleConvention {
            degree: false,
            eulerseq: *b"xyz",
        }
    }

    #[test]
    fn quaternion_is_normalized() {
        let q = resolve(Orientation::Quat([2.0, 0.0, 0.0, 0.0]), radians()).unwrap();
        assert!(q.abs_diff_eq(DQuat::IDENTITY, 1e-15));
        assert!(resolve(Orientation::Quat([0.0; 4]), radians()).is_err());
    }

    #[test]
    fn zaxis_takes_z_to_the_axis() {
        for to in [
            DVec3::X,
            DVec3::Y,
            -DVec3::Z,
            DVec3::new(1.0, -2.0, 0.5).normalize(),
        ] {
            let q = z_to_quat(to);
            assert!((q * DVec3::Z).abs_diff_eq(to, 1e-14), "{to:?}");
        }
    }

    #[test]
    fn intrinsic_and_extrinsic_euler_are_reversed_orders() {
        let a = [0.3, -0.5, 1.1];
        let intrinsic = resolve(Orientation::Euler(a), radians()).unwrap();
        let extrinsic = resolve(
            Orientation::Euler([a[2], a[1], a[0]]),
            AngleConvention {
                degree: false,
                eulerseq: *b"ZYX",
            },
        )
        .unwrap();
        assert!(intrinsic.abs_diff_eq(extrinsic, 1e-14));
    }
}
