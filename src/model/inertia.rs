//! Mass properties of primitive geoms, as MuJoCo computes them (`mjCGeom::GetVolume` and
//! `mjCGeom::SetInertia` in MuJoCo's `user_objects.cc`, solid "volume" inertia), and the
//! parallel-axis sum that gives a body's inertia from several geoms (`mjCBody::InertiaFromGeom`).
//!
//! Every shape is centred at its frame's origin with its symmetry axis along z; the diagonal
//! inertias are about the centre, in the shape's own frame.
//!
//! Also the physical-validity test on principal moments ([`defect`], with a relative and an
//! absolute slack; the MJCF reader uses [`satisfies_triangle_inequality`], relative only, as
//! before) and MuJoCo's `balanceinertia` repair ([`balanced`]).

use glam::{DMat3, DQuat, DVec3};
use std::f64::consts::PI;

/// A primitive solid, sized the way MJCF's `size` attribute sizes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Shape {
    Sphere {
        radius: f64,
    },
    /// A cylinder of half-length `half_length` along z, capped by two hemispheres.
    Capsule {
        radius: f64,
        half_length: f64,
    },
    Cylinder {
        radius: f64,
        half_length: f64,
    },
    Ellipsoid {
        radii: DVec3,
    },
    Box {
        half_sizes: DVec3,
    },
}

impl Shape {
    /// Volume.
    ///
    /// sphere 4/3 π r³; capsule π r² h + 4/3 π r³ with h = 2 half_length; cylinder π r² h;
    /// ellipsoid 4/3 π a b c; box 8 a b c (a, b, c the radii or half-sizes).
    pub(crate) fn volume(&self) -> f64 {
        match *self {
            Shape::Sphere { radius: r } => 4.0 * PI * r * r * r / 3.0,
            Shape::Capsule {
                radius: r,
                half_length,
            } => PI * (r * r * 2.0 * half_length + 4.0 * r * r * r / 3.0),
            Shape::Cylinder {
                radius: r,
                half_length,
            } => PI * r * r * 2.0 * half_length,
            Shape::Ellipsoid { radii: s } => 4.0 * PI * s.x * s.y * s.z / 3.0,
            Shape::Box { half_sizes: s } => 8.0 * s.x * s.y * s.z,
        }
    }

    /// Principal moments of inertia (Ixx, Iyy, Izz) of a solid of mass `mass`, about its centre.
    ///
    /// - sphere: 2/5 m r² on every axis.
    /// - cylinder (h = 2 half_length): Ixx = Iyy = m (3r² + h²)/12, Izz = m r²/2.
    /// - capsule, MuJoCo's closed form: the two hemispheres together are a sphere of mass
    ///   ms = m · 4r / (4r + 3h) (their share of the volume), the cylinder has mc = m − ms. Then
    ///   Ixx = Iyy = mc (3r² + h²)/12 + 2/5 ms r² + ms h (3r + 2h)/8 and Izz = mc r²/2 + 2/5 ms r².
    ///   The last term of Ixx moves each hemisphere (centre of mass 3r/8 from its flat face) out
    ///   to the cylinder's end: ms ((h/2)² + 2 (h/2)(3r/8)) = ms h (3r + 2h)/8.
    /// - ellipsoid (radii a, b, c): Ixx = m (b² + c²)/5, Iyy = m (a² + c²)/5, Izz = m (a² + b²)/5.
    /// - box (half-sizes a, b, c): Ixx = m (b² + c²)/3, Iyy = m (a² + c²)/3, Izz = m (a² + b²)/3.
    pub(crate) fn principal_inertia(&self, mass: f64) -> DVec3 {
        match *self {
            Shape::Sphere { radius: r } => DVec3::splat(2.0 * mass * r * r / 5.0),
            Shape::Capsule {
                radius: r,
                half_length,
            } => {
                let h = 2.0 * half_length;
                let sphere_mass = mass * 4.0 * r / (4.0 * r + 3.0 * h);
                let cylinder_mass = mass - sphere_mass;
                let sphere = 2.0 * sphere_mass * r * r / 5.0;
                let across = cylinder_mass * (3.0 * r * r + h * h) / 12.0
                    + sphere
                    + sphere_mass * h * (3.0 * r + 2.0 * h) / 8.0;
                let along = cylinder_mass * r * r / 2.0 + sphere;
                DVec3::new(across, across, along)
            }
            Shape::Cylinder {
                radius: r,
                half_length,
            } => {
                let h = 2.0 * half_length;
                let across = mass * (3.0 * r * r + h * h) / 12.0;
                DVec3::new(across, across, mass * r * r / 2.0)
            }
            Shape::Ellipsoid { radii: s } => {
                let s2 = s * s;
                DVec3::new(s2.y + s2.z, s2.x + s2.z, s2.x + s2.y) * (mass / 5.0)
            }
            Shape::Box { half_sizes: s } => {
                let s2 = s * s;
                DVec3::new(s2.y + s2.z, s2.x + s2.z, s2.x + s2.y) * (mass / 3.0)
            }
        }
    }
}

/// Mass, centre of mass and rotational inertia about the centre of mass, all in one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct MassProperties {
    pub(crate) mass: f64,
    pub(crate) com: DVec3,
    pub(crate) inertia: DMat3,
}

/// The inertia matrix R diag(principal) Rᵀ of principal moments `principal` along the axes of
/// the frame rotated by `quat`.
pub(crate) fn rotate_principal(quat: DQuat, principal: DVec3) -> DMat3 {
    let r = DMat3::from_quat(quat);
    r * DMat3::from_diagonal(principal) * r.transpose()
}

/// The mass properties of several rigid parts welded together, all given in one frame.
///
/// m = Σ mᵢ, c = Σ mᵢ cᵢ / m, and by the parallel-axis theorem
/// I = Σ Iᵢ + mᵢ (|dᵢ|² E − dᵢ dᵢᵀ) with dᵢ = cᵢ − c. Returns `None` when the total mass is
/// not positive (the centre of mass is undefined).
pub(crate) fn combine(parts: &[MassProperties]) -> Option<MassProperties> {
    let mass: f64 = parts.iter().map(|p| p.mass).sum();
    if mass <= 0.0 || !mass.is_finite() {
        return None;
    }
    let com = parts.iter().map(|p| p.com * p.mass).sum::<DVec3>() / mass;
    let inertia = parts.iter().fold(DMat3::ZERO, |sum, p| {
        let d = p.com - com;
        let shift = DMat3::from_diagonal(DVec3::splat(d.length_squared()))
            - DMat3::from_cols(d * d.x, d * d.y, d * d.z);
        sum + p.inertia + shift * p.mass
    });
    Some(MassProperties { mass, com, inertia })
}

/// Eigenvalues of a symmetric 3×3 matrix, ascending (closed form: Smith, "Eigenvalues of a
/// symmetric 3 × 3 matrix", Comm. ACM 4(4), 1961).
///
/// With q = tr(A)/3, p = sqrt(tr((A − qE)²)/6), B = (A − qE)/p and φ = acos(det(B)/2)/3, the
/// eigenvalues are q + 2p cos(φ + 2πk/3), k = 0, 1, 2.
pub(crate) fn symmetric_eigenvalues(a: &DMat3) -> [f64; 3] {
    let off = a.y_axis.x * a.y_axis.x + a.z_axis.x * a.z_axis.x + a.z_axis.y * a.z_axis.y;
    let diagonal = [a.x_axis.x, a.y_axis.y, a.z_axis.z];
    if off == 0.0 {
        let mut d = diagonal;
        d.sort_by(f64::total_cmp);
        return d;
    }
    let q = (diagonal[0] + diagonal[1] + diagonal[2]) / 3.0;
    let p2 = diagonal.iter().map(|d| (d - q) * (d - q)).sum::<f64>() + 2.0 * off;
    let p = (p2 / 6.0).sqrt();
    let b = (*a - DMat3::from_diagonal(DVec3::splat(q))) * (1.0 / p);
    let phi = (b.determinant() / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    let largest = q + 2.0 * p * phi.cos();
    let smallest = q + 2.0 * p * (phi + 2.0 * PI / 3.0).cos();
    [smallest, 3.0 * q - largest - smallest, largest]
}

/// Whether principal moments can belong to a real body: each is at most the sum of the other
/// two (A + B ≥ C), up to `tolerance` relative to their sum.
pub(crate) fn satisfies_triangle_inequality(principal: [f64; 3], tolerance: f64) -> bool {
    triangle_excess(principal) <= tolerance * principal.iter().sum::<f64>().abs()
}

/// How far the largest principal moment exceeds the sum of the other two: max(C − A − B) over
/// the three choices of C; positive exactly when the triangle inequality fails.
fn triangle_excess([a, b, c]: [f64; 3]) -> f64 {
    (c - a - b).max(b - a - c).max(a - b - c)
}

/// Slack of the physical-validity test [`defect`]: a violation counts only when it exceeds
/// `max(relative · |A + B + C|, absolute)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Tolerance {
    /// Relative to the trace (rounding in rotated or printed inertias).
    pub(crate) relative: f64,
    /// An absolute floor in kg·m², so that rounding noise on a zero inertia (a trace of 0 and
    /// entries of 4e-18) passes, where a purely relative slack would be 0.
    pub(crate) absolute: f64,
}

/// The slack for inertias that went through printing or arithmetic (URDF files, identified
/// parameters): relative to the trace, with an absolute floor (MuJoCo's `mjEPS`).
pub(crate) const ROUNDING: Tolerance = Tolerance {
    relative: 1e-9,
    absolute: 1e-14,
};

/// What keeps principal moments (A, B, C) from being those of a real body, and by how much.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Defect {
    /// The smallest moment is negative (by more than the tolerance).
    Negative {
        /// The moment.
        moment: f64,
    },
    /// The largest moment exceeds the sum of the other two by `excess`.
    Triangle {
        /// C − A − B.
        excess: f64,
    },
}

impl std::fmt::Display for Defect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Defect::Negative { moment } => {
                write!(f, "a principal moment is negative ({moment:.3e})")
            }
            Defect::Triangle { excess } => write!(
                f,
                "the largest principal moment exceeds the sum of the other two by {excess:.3e} \
                 (triangle inequality A + B ≥ C)"
            ),
        }
    }
}

/// Why `principal` (ascending, as [`symmetric_eigenvalues`] gives them) cannot be the
/// principal moments of a body, or `None` when they can: all non-negative and A + B ≥ C, the
/// condition for S = tr(I)/2 E − I = ∫ r rᵀ dm to be positive semi-definite (Traversaro et al.,
/// "Identification of fully physical consistent inertial parameters", IROS 2016), up to
/// `tolerance`.
pub(crate) fn defect(principal: [f64; 3], tolerance: Tolerance) -> Option<Defect> {
    let sum: f64 = principal.iter().sum();
    let slack = (tolerance.relative * sum.abs()).max(tolerance.absolute);
    let smallest = principal.iter().copied().fold(f64::INFINITY, f64::min);
    let excess = triangle_excess(principal);
    if smallest < -slack {
        Some(Defect::Negative { moment: smallest })
    } else if excess > slack {
        Some(Defect::Triangle { excess })
    } else {
        None
    }
}

/// MuJoCo's `balanceinertia` (`mjCBody::Compile`): the principal moments replaced by their
/// mean, so the inertia becomes (A + B + C)/3 · E, which has the same trace and is physical.
pub(crate) fn balanced(principal: [f64; 3]) -> DMat3 {
    DMat3::from_diagonal(DVec3::splat(principal.iter().sum::<f64>() / 3.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300)
    }

    #[test]
    fn capsule_of_zero_length_is_a_sphere() {
        let capsule = Shape::Capsule {
            radius: 0.3,
            half_length: 0.0,
        };
        let sphere = Shape::Sphere { radius: 0.3 };
        assert!(close(capsule.volume(), sphere.volume()));
        let (c, s) = (
            capsule.principal_inertia(2.0),
            sphere.principal_inertia(2.0),
        );
        assert!(close(c.x, s.x) && close(c.z, s.z));
    }

    #[test]
    fn eigenvalues_of_a_rotated_diagonal() {
        let q = DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -1.2, 0.7);
        let m = rotate_principal(q, DVec3::new(3.0, 1.0, 2.0));
        let e = symmetric_eigenvalues(&m);
        for (got, want) in e.iter().zip([1.0, 2.0, 3.0]) {
            assert!((got - want).abs() < 1e-13, "{e:?}");
        }
    }

    #[test]
    fn parallel_axis_of_two_points() {
        let point = |x: f64| MassProperties {
            mass: 1.0,
            com: DVec3::new(x, 0.0, 0.0),
            inertia: DMat3::ZERO,
        };
        let both = combine(&[point(-1.0), point(1.0)]).unwrap();
        assert_eq!(both.com, DVec3::ZERO);
        assert_eq!(
            both.inertia,
            DMat3::from_diagonal(DVec3::new(0.0, 2.0, 2.0))
        );
        assert!(combine(&[]).is_none());
    }

    #[test]
    fn triangle_inequality() {
        assert!(satisfies_triangle_inequality([1.0, 1.0, 2.0], 0.0));
        assert!(!satisfies_triangle_inequality([1.0, 1.0, 2.1], 0.0));
    }

    #[test]
    fn defects_say_what_and_by_how_much() {
        let strict = Tolerance {
            relative: 0.0,
            absolute: 0.0,
        };
        assert_eq!(defect([1.0, 1.0, 2.0], strict), None);
        let Some(Defect::Triangle { excess }) = defect([1.0, 1.0, 2.5], strict) else {
            panic!("not a triangle violation");
        };
        assert!((excess - 0.5).abs() < 1e-15);
        assert_eq!(
            defect([-0.25, 1.0, 1.0], strict),
            Some(Defect::Negative { moment: -0.25 })
        );
        assert!(balanced([1.0, 1.0, 4.0]) == DMat3::from_diagonal(DVec3::splat(2.0)));
    }

    #[test]
    fn rounding_noise_on_a_zero_inertia_passes_the_absolute_floor() {
        // A zero inertia written with noise: the trace is ~0, so a relative slack alone is 0.
        let noisy = DMat3::from_cols_array(&[0.0, 4e-18, 0.0, 4e-18, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let principal = symmetric_eigenvalues(&noisy);
        let relative_only = Tolerance {
            relative: 1e-9,
            absolute: 0.0,
        };
        assert!(defect(principal, relative_only).is_some(), "{principal:?}");
        let floored = Tolerance {
            relative: 1e-9,
            absolute: 1e-14,
        };
        assert_eq!(defect(principal, floored), None);
    }
}
