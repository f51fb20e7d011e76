//! The lane types of [`super`]: f64 × 4 ([`F4`]) and the spatial algebra over it, the same
//! formulas as `spatial.rs` and glam's `DVec3` / `DMat3` with every scalar a lane vector.

use super::super::spatial::{Inertia, Motion};
use glam::{DMat3, DVec3};
use std::ops::{Add, AddAssign, Mul, Neg, Sub};

/// Knots per lane vector.
pub const LANES: usize = 4;

/// Four f64 lanes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct F4(pub [f64; LANES]);

macro_rules! lanewise {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for F4 {
            type Output = F4;
            #[inline(always)]
            fn $method(self, o: F4) -> F4 {
                let (a, b) = (self.0, o.0);
                F4([a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3]])
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);

impl F4 {
    /// Zero in every lane.
    pub const ZERO: F4 = F4([0.0; LANES]);

    /// `x` in every lane.
    #[inline(always)]
    pub fn splat(x: f64) -> F4 {
        F4([x; LANES])
    }
}

impl Mul<f64> for F4 {
    type Output = F4;
    #[inline(always)]
    fn mul(self, s: f64) -> F4 {
        self * F4::splat(s)
    }
}

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        F4::ZERO - self
    }
}

impl AddAssign for F4 {
    #[inline(always)]
    fn add_assign(&mut self, o: F4) {
        *self = *self + o;
    }
}

/// A 3-vector of lanes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct V3 {
    pub x: F4,
    pub y: F4,
    pub z: F4,
}

fieldwise!(#[inline(always)] V3 { x, y, z }: Add, Sub, Neg);

impl V3 {
    pub const ZERO: V3 = V3 {
        x: F4::ZERO,
        y: F4::ZERO,
        z: F4::ZERO,
    };

    #[inline(always)]
    pub(super) fn cross(self, o: V3) -> V3 {
        V3 {
            x: self.y * o.z - o.y * self.z,
            y: self.z * o.x - o.z * self.x,
            z: self.x * o.y - o.x * self.y,
        }
    }

    #[inline(always)]
    pub(super) fn dot(self, o: V3) -> F4 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    #[inline(always)]
    pub(super) fn scale(self, s: F4) -> V3 {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }

    #[inline(always)]
    pub(super) fn splat(v: DVec3) -> V3 {
        V3 {
            x: F4::splat(v.x),
            y: F4::splat(v.y),
            z: F4::splat(v.z),
        }
    }

    #[inline(always)]
    pub(super) fn set_lane(&mut self, lane: usize, v: glam::DVec3) {
        self.x.0[lane] = v.x;
        self.y.0[lane] = v.y;
        self.z.0[lane] = v.z;
    }
}

/// A 3×3 matrix of lanes, by columns (glam's `DMat3` layout).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct M3 {
    pub c: [V3; 3],
}

impl M3 {
    pub const ZERO: M3 = M3 { c: [V3::ZERO; 3] };

    /// `M v`.
    #[inline(always)]
    pub(super) fn apply(&self, v: V3) -> V3 {
        self.c[0].scale(v.x) + self.c[1].scale(v.y) + self.c[2].scale(v.z)
    }

    /// `Mᵀ v`.
    #[inline(always)]
    pub(super) fn apply_transpose(&self, v: V3) -> V3 {
        V3 {
            x: self.c[0].dot(v),
            y: self.c[1].dot(v),
            z: self.c[2].dot(v),
        }
    }

    #[inline(always)]
    pub(super) fn transpose(&self) -> M3 {
        let c = &self.c;
        M3 {
            c: [
                V3 {
                    x: c[0].x,
                    y: c[1].x,
                    z: c[2].x,
                },
                V3 {
                    x: c[0].y,
                    y: c[1].y,
                    z: c[2].y,
                },
                V3 {
                    x: c[0].z,
                    y: c[1].z,
                    z: c[2].z,
                },
            ],
        }
    }

    /// The skew matrix `[a]` with `[a] b = a × b`.
    #[inline(always)]
    pub(super) fn skew(a: V3) -> M3 {
        let z = F4::ZERO;
        M3 {
            c: [
                V3 {
                    x: z,
                    y: a.z,
                    z: -a.y,
                },
                V3 {
                    x: -a.z,
                    y: z,
                    z: a.x,
                },
                V3 { x: a.y, y: -a.x, z },
            ],
        }
    }

    /// `a bᵀ`.
    #[inline(always)]
    pub(super) fn outer(a: V3, b: V3) -> M3 {
        M3 {
            c: [a.scale(b.x), a.scale(b.y), a.scale(b.z)],
        }
    }

    #[inline(always)]
    pub(super) fn splat(m: DMat3) -> M3 {
        M3 {
            c: [
                V3::splat(m.x_axis),
                V3::splat(m.y_axis),
                V3::splat(m.z_axis),
            ],
        }
    }

    /// `self · o` (glam's column-by-column product).
    #[inline(always)]
    pub(super) fn mul(&self, o: &M3) -> M3 {
        M3 {
            c: [self.apply(o.c[0]), self.apply(o.c[1]), self.apply(o.c[2])],
        }
    }

    /// The rotation by `angle` (per lane) about the unit `axis` ([`DMat3::from_axis_angle`]).
    #[inline(always)]
    pub(super) fn from_axis_angle(axis: DVec3, angle: F4) -> M3 {
        let (mut sin, mut cos) = (F4::ZERO, F4::ZERO);
        for lane in 0..LANES {
            (sin.0[lane], cos.0[lane]) = angle.0[lane].sin_cos();
        }
        let (xsin, ysin, zsin) = (sin * axis.x, sin * axis.y, sin * axis.z);
        let (x, y, z) = (axis.x, axis.y, axis.z);
        let omc = F4::splat(1.0) - cos;
        let (xyomc, xzomc, yzomc) = (omc * (x * y), omc * (x * z), omc * (y * z));
        M3 {
            c: [
                V3 {
                    x: omc * (x * x) + cos,
                    y: xyomc + zsin,
                    z: xzomc - ysin,
                },
                V3 {
                    x: xyomc - zsin,
                    y: omc * (y * y) + cos,
                    z: yzomc + xsin,
                },
                V3 {
                    x: xzomc + ysin,
                    y: yzomc - xsin,
                    z: omc * (z * z) + cos,
                },
            ],
        }
    }

    #[inline(always)]
    pub(super) fn diagonal(d: F4) -> M3 {
        let z = F4::ZERO;
        M3 {
            c: [
                V3 { x: d, y: z, z },
                V3 { x: z, y: d, z },
                V3 { x: z, y: z, z: d },
            ],
        }
    }
}

impl Add for M3 {
    type Output = M3;
    #[inline(always)]
    fn add(self, o: M3) -> M3 {
        M3 {
            c: [self.c[0] + o.c[0], self.c[1] + o.c[1], self.c[2] + o.c[2]],
        }
    }
}

impl Sub for M3 {
    type Output = M3;
    #[inline(always)]
    fn sub(self, o: M3) -> M3 {
        M3 {
            c: [self.c[0] - o.c[0], self.c[1] - o.c[1], self.c[2] - o.c[2]],
        }
    }
}

impl Neg for M3 {
    type Output = M3;
    #[inline(always)]
    fn neg(self) -> M3 {
        M3 {
            c: [-self.c[0], -self.c[1], -self.c[2]],
        }
    }
}

/// A spatial motion `(w, v)` per lane ([`Motion`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Motion4 {
    pub w: V3,
    pub v: V3,
}

fieldwise!(#[inline(always)] Motion4 { w, v }: Add, Sub);

/// A spatial force `(n, f)` per lane ([`crate::dynamics::spatial::Force`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Force4 {
    pub n: V3,
    pub f: V3,
}

fieldwise!(#[inline(always)] Force4 { n, f }: Add);

impl Motion4 {
    pub const ZERO: Motion4 = Motion4 {
        w: V3::ZERO,
        v: V3::ZERO,
    };

    #[inline(always)]
    pub(super) fn splat(m: Motion) -> Motion4 {
        let mut out = Motion4::ZERO;
        for lane in 0..LANES {
            out.set_lane(lane, m);
        }
        out
    }

    #[inline(always)]
    pub(super) fn set_lane(&mut self, lane: usize, m: Motion) {
        self.w.set_lane(lane, m.w);
        self.v.set_lane(lane, m.v);
    }

    #[inline(always)]
    pub(super) fn cross(self, m: Motion4) -> Motion4 {
        Motion4 {
            w: self.w.cross(m.w),
            v: self.w.cross(m.v) + self.v.cross(m.w),
        }
    }

    #[inline(always)]
    pub(super) fn cross_force(self, f: Force4) -> Force4 {
        Force4 {
            n: self.w.cross(f.n) + self.v.cross(f.f),
            f: self.w.cross(f.f),
        }
    }

    #[inline(always)]
    pub(super) fn dot(self, f: Force4) -> F4 {
        self.w.dot(f.n) + self.v.dot(f.f)
    }

    #[inline(always)]
    pub(super) fn scale(self, s: F4) -> Motion4 {
        Motion4 {
            w: self.w.scale(s),
            v: self.v.scale(s),
        }
    }
}

impl AddAssign for Force4 {
    #[inline(always)]
    fn add_assign(&mut self, o: Force4) {
        *self = *self + o;
    }
}

impl Force4 {
    pub const ZERO: Force4 = Force4 {
        n: V3::ZERO,
        f: V3::ZERO,
    };
}

/// A spatial inertia per lane ([`Inertia`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Inertia4 {
    pub mass: F4,
    pub h: V3,
    pub rot: M3,
}

fieldwise!(#[inline(always)] Inertia4 { mass, h, rot }: Add);

impl Inertia4 {
    #[inline(always)]
    pub(super) fn set_lane(&mut self, lane: usize, i: &Inertia) {
        self.mass.0[lane] = i.mass;
        self.h.set_lane(lane, i.h);
        self.rot.c[0].set_lane(lane, i.rot.x_axis);
        self.rot.c[1].set_lane(lane, i.rot.y_axis);
        self.rot.c[2].set_lane(lane, i.rot.z_axis);
    }

    #[inline(always)]
    pub(super) fn apply(&self, m: Motion4) -> Force4 {
        Force4 {
            n: self.rot.apply(m.w) + self.h.cross(m.v),
            f: m.v.scale(self.mass) - self.h.cross(m.w),
        }
    }

    /// [`Inertia::from_com`] with the mass the same in every lane.
    #[inline(always)]
    pub(super) fn from_com(mass: f64, c: V3, inertia_com: M3) -> Inertia4 {
        let shift = M3::diagonal(c.dot(c)) - M3::outer(c, c);
        let m = F4::splat(mass);
        Inertia4 {
            mass: m,
            h: c.scale(m),
            rot: inertia_com
                + M3 {
                    c: [
                        shift.c[0].scale(m),
                        shift.c[1].scale(m),
                        shift.c[2].scale(m),
                    ],
                },
        }
    }

    /// [`Inertia::velocity_derivative`].
    #[inline(always)]
    pub(super) fn velocity_derivative(&self, v: Motion4) -> Bilinear4 {
        let p = M3 {
            c: [
                v.w.cross(self.rot.c[0]),
                v.w.cross(self.rot.c[1]),
                v.w.cross(self.rot.c[2]),
            ],
        };
        let vh = M3::outer(self.h, v.v) + M3::outer(v.v, self.h);
        let momentum = self.apply(v);
        let two_vh = M3::diagonal(v.v.dot(self.h) * 2.0);
        let wh = M3::skew(v.w.cross(self.h));
        let mv = M3::skew(v.v.scale(self.mass));
        let ff = M3::skew(momentum.f);
        Bilinear4 {
            b11: p + p.transpose() - vh + two_vh - M3::skew(momentum.n),
            b12: wh + mv - ff,
            b21: -wh - mv - ff,
        }
    }
}

/// The bilinear map per lane ([`crate::dynamics::spatial::Bilinear`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Bilinear4 {
    pub b11: M3,
    pub b12: M3,
    pub b21: M3,
}

impl Bilinear4 {
    pub const ZERO: Bilinear4 = Bilinear4 {
        b11: M3::ZERO,
        b12: M3::ZERO,
        b21: M3::ZERO,
    };

    #[inline(always)]
    pub(super) fn apply(&self, m: Motion4) -> Force4 {
        Force4 {
            n: self.b11.apply(m.w) + self.b12.apply(m.v),
            f: self.b21.apply(m.w),
        }
    }

    #[inline(always)]
    pub(super) fn apply_transpose(&self, m: Motion4) -> Force4 {
        Force4 {
            n: self.b11.apply_transpose(m.w) + self.b21.apply_transpose(m.v),
            f: self.b12.apply_transpose(m.w),
        }
    }
}

impl AddAssign<&Bilinear4> for Bilinear4 {
    #[inline(always)]
    fn add_assign(&mut self, o: &Bilinear4) {
        for (x, y) in [
            (&mut self.b11, &o.b11),
            (&mut self.b12, &o.b12),
            (&mut self.b21, &o.b21),
        ] {
            *x += y;
        }
    }
}

impl AddAssign<&M3> for M3 {
    #[inline(always)]
    fn add_assign(&mut self, o: &M3) {
        for (x, y) in self.c.iter_mut().zip(&o.c) {
            x.x += y.x;
            x.y += y.y;
            x.z += y.z;
        }
    }
}

impl AddAssign<&Inertia4> for Inertia4 {
    #[inline(always)]
    fn add_assign(&mut self, o: &Inertia4) {
        self.mass += o.mass;
        self.h.x += o.h.x;
        self.h.y += o.h.y;
        self.h.z += o.h.z;
        self.rot += &o.rot;
    }
}
