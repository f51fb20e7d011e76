//! Mass properties from MJCF: `<inertial>` elements, geom masses (density or mass, MuJoCo's
//! closed forms in [`super::inertia`]) and their sum per body, with MuJoCo's checks.

use glam::{DMat3, DQuat, DVec3};
use roxmltree::Node;

use super::inertia::{self, MassProperties, Shape};
use super::mjcf_attrs::{Attrs, Result};
use super::mjcf_schema as schema;
use super::orientation::AngleConvention;

/// MuJoCo's `mjEPS`.
pub(super) const EPS: f64 = 1e-14;

/// Relative slack for the inertia triangle inequality, for round-off in rotated inertias.
const TRIANGLE_TOLERANCE: f64 = 1e-12;

/// Mass, centre of mass and inertia of a body in its frame, with the principal moments.
#[derive(Clone, Copy, Debug)]
pub(super) struct Inertial {
    pub(crate) mass: f64,
    pub(crate) com: DVec3,
    pub(crate) inertia: DMat3,
    pub(crate) principal: [f64; 3],
}

const NO_MASS: Inertial = Inertial {
    mass: 0.0,
    com: DVec3::ZERO,
    inertia: DMat3::ZERO,
    principal: [0.0; 3],
};

/// One geom's share of its body's mass, in the body frame.
#[derive(Clone, Copy, Debug)]
pub(super) struct GeomMass {
    mass: f64,
    pos: DVec3,
    quat: DQuat,
    principal: DVec3,
}

/// An `<inertial>`: mass, centre of mass and the inertia about it in the body frame.
pub(super) fn inertial(node: Node, angles: AngleConvention) -> Result<Inertial> {
    let attrs = Attrs::new(node, schema::INERTIAL)?;
    let required = |name: &str| attrs.invalid(None, format!("missing attribute '{name}'"));
    let com = DVec3::from_array(attrs.array::<3>("pos")?.ok_or_else(|| required("pos"))?);
    let mass = attrs.f64("mass")?.ok_or_else(|| required("mass"))?;
    if mass < 0.0 {
        return Err(attrs.invalid(Some("mass"), "mass cannot be negative"));
    }
    let quat = attrs.orientation(angles)?;
    let full = attrs.array::<6>("fullinertia")?;
    let diagonal = attrs.array::<3>("diaginertia")?;
    let (inertia, principal) = match (full, diagonal) {
        (Some(_), Some(_)) => {
            let message = "fullinertia and diaginertia cannot both be given";
            return Err(attrs.invalid(Some("fullinertia"), message));
        }
        (Some([xx, yy, zz, xy, xz, yz]), None) => {
            // fullinertia is in the body frame; MuJoCo derives the principal frame from it
            // and refuses an orientation beside it.
            if quat.is_some() {
                let message = "fullinertia is in the body frame and cannot have an orientation";
                return Err(attrs.invalid(Some("fullinertia"), message));
            }
            let m = DMat3::from_cols(
                DVec3::new(xx, xy, xz),
                DVec3::new(xy, yy, yz),
                DVec3::new(xz, yz, zz),
            );
            let principal = inertia::symmetric_eigenvalues(&m);
            if principal[0] < EPS {
                let message = "inertia must have positive eigenvalues";
                return Err(attrs.invalid(Some("fullinertia"), message));
            }
            (m, principal)
        }
        (None, diagonal) => {
            let diagonal = diagonal.unwrap_or([0.0; 3]);
            if diagonal.iter().any(|d| *d < 0.0) {
                return Err(attrs.invalid(Some("diaginertia"), "inertia cannot be negative"));
            }
            let rotation = quat.unwrap_or(DQuat::IDENTITY);
            let inertia = inertia::rotate_principal(rotation, DVec3::from_array(diagonal));
            (inertia, diagonal)
        }
    };
    Ok(Inertial {
        mass,
        com,
        inertia,
        principal,
    })
}

/// The mass of a geom of type `kind` (sized, placed and checked already) from its `mass` or
/// `density` attribute (default 1000).
pub(super) fn geom_mass(
    attrs: &Attrs,
    kind: &str,
    size: [f64; 3],
    pos: DVec3,
    quat: DQuat,
) -> Result<GeomMass> {
    let shape = match kind {
        "sphere" => Some(Shape::Sphere { radius: size[0] }),
        "capsule" => Some(Shape::Capsule {
            radius: size[0],
            half_length: size[1],
        }),
        "cylinder" => Some(Shape::Cylinder {
            radius: size[0],
            half_length: size[1],
        }),
        "ellipsoid" => Some(Shape::Ellipsoid {
            radii: DVec3::from_array(size),
        }),
        "box" => Some(Shape::Box {
            half_sizes: DVec3::from_array(size),
        }),
        _ => None, // a plane in a static body: no volume, no mass
    };
    let volume = shape.map_or(0.0, |s| s.volume());
    // MuJoCo (mjCGeom::Compile): an explicit mass overrides density; a geom too small to
    // have a volume keeps mass zero.
    let mass = match attrs.f64("mass")? {
        Some(m) if m < 0.0 => return Err(attrs.invalid(Some("mass"), "mass cannot be negative")),
        Some(m) if volume > EPS => m,
        Some(_) => 0.0,
        None => attrs.non_negative_or("density", 1000.0)? * volume,
    };
    let principal = shape.map_or(DVec3::ZERO, |s| s.principal_inertia(mass));
    Ok(GeomMass {
        mass,
        pos,
        quat,
        principal,
    })
}

/// A body's mass properties: from its counting geoms when there are any, else from its
/// `<inertial>`; refused when negative, not finite, or not a physical inertia (MuJoCo checks
/// A + B >= C on the principal moments).
pub(super) fn body_mass(
    parts: &[GeomMass],
    explicit: Option<Inertial>,
    body: &Attrs,
) -> Result<Inertial> {
    let mass = sum_of_parts(parts, explicit, body)?;
    let finite = mass.mass.is_finite()
        && mass.com.is_finite()
        && mass.inertia.is_finite()
        && mass.principal.iter().all(|p| p.is_finite());
    if !finite {
        let message = "mass properties overflow (sizes or densities too large)";
        return Err(body.invalid(None, message));
    }
    if mass.mass < 0.0 || mass.principal.iter().any(|p| *p < 0.0) {
        return Err(body.invalid(None, "mass and inertia cannot be negative"));
    }
    if !inertia::satisfies_triangle_inequality(mass.principal, TRIANGLE_TOLERANCE) {
        let message = format!(
            "principal inertia {:?} must satisfy A + B >= C (balanceinertia is not supported)",
            mass.principal
        );
        return Err(body.invalid(None, message));
    }
    Ok(mass)
}

/// The geoms' masses summed (one geom is copied: MuJoCo's `InertiaFromGeom`). As in MuJoCo 4,
/// geoms without mass take no part, and when none has mass the `<inertial>` (if any) stays.
fn sum_of_parts(parts: &[GeomMass], explicit: Option<Inertial>, body: &Attrs) -> Result<Inertial> {
    let massive: Vec<GeomMass> = parts.iter().filter(|g| g.mass > 0.0).copied().collect();
    match massive.as_slice() {
        [] => Ok(explicit.unwrap_or(NO_MASS)),
        [one] => Ok(Inertial {
            mass: one.mass,
            com: one.pos,
            inertia: inertia::rotate_principal(one.quat, one.principal),
            principal: one.principal.to_array(),
        }),
        many => {
            if many.iter().map(|g| g.mass).sum::<f64>() < EPS {
                return Ok(explicit.unwrap_or(NO_MASS));
            }
            let props: Vec<MassProperties> = many
                .iter()
                .map(|g| MassProperties {
                    mass: g.mass,
                    com: g.pos,
                    inertia: inertia::rotate_principal(g.quat, g.principal),
                })
                .collect();
            let Some(total) = inertia::combine(&props) else {
                return Ok(explicit.unwrap_or(NO_MASS));
            };
            let principal = inertia::symmetric_eigenvalues(&total.inertia);
            if principal[0] < EPS {
                let message = "the inertia of the body's geoms must have positive eigenvalues";
                return Err(body.invalid(None, message));
            }
            Ok(Inertial {
                mass: total.mass,
                com: total.com,
                inertia: total.inertia,
                principal,
            })
        }
    }
}
