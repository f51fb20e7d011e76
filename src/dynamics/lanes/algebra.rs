//! The lane types of [`super`]: f64 × 4 ([`F4`]), 3-vectors and 3×3 matrices of it ([`V3`],
//! [`M3`]: glam's `DVec3` / `DMat3` with every scalar a lane vector). The spatial algebra over
//! them is `spatial.rs`'s, written once for both ([`Motion4`] is `Motion<V3>`, ...).

use super::super::spatial::{fieldwise, Bilinear, Force, Inertia, Matrix3, Motion, Real, Vector3};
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
    pub const ZERO: F4 = F4([0.0; LANES]);

    #[inline(always)]
    pub fn splat(x: f64) -> F4 {
        F4([x; LANES])
    }
}

impl Real for F4 {
    const ZERO: F4 = F4::ZERO;
    #[inline(always)]
    fn splat(x: f64) -> F4 {
        F4::splat(x)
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
pub struct V3 {
    pub x: F4,
    pub y: F4,
    pub z: F4,
}

impl V3 {
    pub const ZERO: V3 = V3 {
        x: F4::ZERO,
        y: F4::ZERO,
        z: F4::ZERO,
    };

    #[inline(always)]
    pub(super) fn set_lane(&mut self, lane: usize, v: DVec3) {
        self.x.0[lane] = v.x;
        self.y.0[lane] = v.y;
        self.z.0[lane] = v.z;
    }
}

impl Vector3 for V3 {
    type Real = F4;
    type Matrix = M3;
    const ZERO: V3 = V3::ZERO;

    #[inline(always)]
    fn new(x: F4, y: F4, z: F4) -> V3 {
        V3 { x, y, z }
    }

    #[inline(always)]
    fn xyz(self) -> [F4; 3] {
        [self.x, self.y, self.z]
    }

    #[inline(always)]
    fn splat(v: DVec3) -> V3 {
        V3 {
            x: F4::splat(v.x),
            y: F4::splat(v.y),
            z: F4::splat(v.z),
        }
    }

    #[inline(always)]
    fn cross(self, o: V3) -> V3 {
        V3 {
            x: self.y * o.z - o.y * self.z,
            y: self.z * o.x - o.z * self.x,
            z: self.x * o.y - o.x * self.y,
        }
    }

    #[inline(always)]
    fn dot(self, o: V3) -> F4 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    #[inline(always)]
    fn scale(self, s: F4) -> V3 {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
}

fieldwise!(Add, add, +, [] V3 { x, y, z });
fieldwise!(Sub, sub, -, [] V3 { x, y, z });

impl Neg for V3 {
    type Output = V3;
    #[inline(always)]
    fn neg(self) -> V3 {
        V3 {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }
}

/// A 3×3 matrix of lanes, by columns (glam's `DMat3` layout).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct M3 {
    pub c: [V3; 3],
}

impl M3 {
    pub const ZERO: M3 = M3 { c: [V3::ZERO; 3] };

    /// Each column through `f`.
    #[inline(always)]
    fn map(&self, f: impl Fn(V3) -> V3) -> M3 {
        M3 {
            c: [f(self.c[0]), f(self.c[1]), f(self.c[2])],
        }
    }

    /// Columns of `self` and `o` through `f`.
    #[inline(always)]
    fn zip(&self, o: &M3, f: impl Fn(V3, V3) -> V3) -> M3 {
        M3 {
            c: [
                f(self.c[0], o.c[0]),
                f(self.c[1], o.c[1]),
                f(self.c[2], o.c[2]),
            ],
        }
    }
}

impl Matrix3<V3> for M3 {
    const ZERO: M3 = M3::ZERO;

    #[inline(always)]
    fn from_cols(x: V3, y: V3, z: V3) -> M3 {
        M3 { c: [x, y, z] }
    }

    #[inline(always)]
    fn cols(&self) -> [V3; 3] {
        self.c
    }

    #[inline(always)]
    fn splat(m: DMat3) -> M3 {
        M3 {
            c: [
                V3::splat(m.x_axis),
                V3::splat(m.y_axis),
                V3::splat(m.z_axis),
            ],
        }
    }

    /// `DMat3::from_axis_angle` per lane (`sin_cos` taken lane by lane).
    #[inline(always)]
    fn from_axis_angle(axis: DVec3, angle: F4) -> M3 {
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
    fn apply(&self, v: V3) -> V3 {
        self.c[0].scale(v.x) + self.c[1].scale(v.y) + self.c[2].scale(v.z)
    }

    #[inline(always)]
    fn apply_transpose(&self, v: V3) -> V3 {
        V3 {
            x: self.c[0].dot(v),
            y: self.c[1].dot(v),
            z: self.c[2].dot(v),
        }
    }

    #[inline(always)]
    fn transpose(&self) -> M3 {
        let [a, b, c] = self.c;
        M3 {
            c: [
                V3::new(a.x, b.x, c.x),
                V3::new(a.y, b.y, c.y),
                V3::new(a.z, b.z, c.z),
            ],
        }
    }

    #[inline(always)]
    fn mul(&self, o: &M3) -> M3 {
        o.map(|c| self.apply(c))
    }

    #[inline(always)]
    fn scale(&self, s: F4) -> M3 {
        self.map(|c| c.scale(s))
    }

    #[inline(always)]
    fn accumulate(&mut self, o: &M3) {
        for (x, y) in self.c.iter_mut().zip(&o.c) {
            x.x += y.x;
            x.y += y.y;
            x.z += y.z;
        }
    }
}

impl Add for M3 {
    type Output = M3;
    #[inline(always)]
    fn add(self, o: M3) -> M3 {
        self.zip(&o, |a, b| a + b)
    }
}

impl Sub for M3 {
    type Output = M3;
    #[inline(always)]
    fn sub(self, o: M3) -> M3 {
        self.zip(&o, |a, b| a - b)
    }
}

impl Neg for M3 {
    type Output = M3;
    #[inline(always)]
    fn neg(self) -> M3 {
        self.map(|c| -c)
    }
}

/// A spatial motion `(w, v)` per lane.
pub type Motion4 = Motion<V3>;
/// A spatial force `(n, f)` per lane.
pub type Force4 = Force<V3>;
/// A spatial inertia per lane.
pub type Inertia4 = Inertia<V3>;
/// The bilinear map of [`Inertia::velocity_derivative`] per lane.
pub type Bilinear4 = Bilinear<V3>;

impl Motion4 {
    #[inline(always)]
    pub(super) fn set_lane(&mut self, lane: usize, m: Motion) {
        self.w.set_lane(lane, m.w);
        self.v.set_lane(lane, m.v);
    }
}

impl Inertia4 {
    #[inline(always)]
    pub(super) fn set_lane(&mut self, lane: usize, i: &Inertia) {
        self.mass.0[lane] = i.mass;
        self.h.set_lane(lane, i.h);
        self.rot.c[0].set_lane(lane, i.rot.x_axis);
        self.rot.c[1].set_lane(lane, i.rot.y_axis);
        self.rot.c[2].set_lane(lane, i.rot.z_axis);
    }
}
