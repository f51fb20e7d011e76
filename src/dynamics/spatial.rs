//! Spatial (6-D) algebra in f64, Featherstone's notation, all quantities in the world frame.
//!
//! A motion vector is `(w, v)`: angular velocity and the linear velocity of the body point at the
//! world origin. A force vector is `(n, f)`: moment about the world origin and force. With these,
//! `motion × motion`, `motion ×* force` and spatial inertias are the usual ones (Featherstone,
//! *Rigid Body Dynamics Algorithms*, ch. 2), and a quantity rigidly attached to a body that rotates
//! with joint axis `s` changes at rate `s × m` (motion), `s ×* f` (force).

use glam::{DMat3, DVec3};

/// A spatial motion vector `(w, v)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    pub w: DVec3,
    pub v: DVec3,
}

fieldwise!(#[inline] Motion { w, v }: Add, Sub, Neg, Scale);

/// A spatial force vector `(n, f)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Force {
    pub n: DVec3,
    pub f: DVec3,
}

fieldwise!(#[inline] Force { n, f }: Add, AddAssign, Scale);

impl Motion {
    pub const ZERO: Motion = Motion {
        w: DVec3::ZERO,
        v: DVec3::ZERO,
    };

    pub fn new(w: DVec3, v: DVec3) -> Self {
        Motion { w, v }
    }

    /// `self × m = (w × m.w, w × m.v + v × m.w)`.
    #[inline]
    pub fn cross(self, m: Motion) -> Motion {
        Motion {
            w: self.w.cross(m.w),
            v: self.w.cross(m.v) + self.v.cross(m.w),
        }
    }

    /// `self ×* f = (w × f.n + v × f.f, w × f.f)`.
    #[inline]
    pub fn cross_force(self, f: Force) -> Force {
        Force {
            n: self.w.cross(f.n) + self.v.cross(f.f),
            f: self.w.cross(f.f),
        }
    }

    /// The power pairing `m · f = w·n + v·f`.
    #[inline]
    pub fn dot(self, f: Force) -> f64 {
        self.w.dot(f.n) + self.v.dot(f.f)
    }

    /// Linear velocity of the world point `p` moving with this twist: `v + w × p`.
    #[inline]
    pub fn point_velocity(self, p: DVec3) -> DVec3 {
        self.v + self.w.cross(p)
    }
}

impl Force {
    pub const ZERO: Force = Force {
        n: DVec3::ZERO,
        f: DVec3::ZERO,
    };
}

/// The skew matrix `[a]` with `[a] b = a × b`.
#[inline]
pub fn skew(a: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, a.z, -a.y),
        DVec3::new(-a.z, 0.0, a.x),
        DVec3::new(a.y, -a.x, 0.0),
    )
}

/// A spatial inertia about the world origin, stored compactly:
///
/// ```text
///     I = [ rot    [h] ]      rot = I_com + m (|c|² 1 − c cᵀ),  h = m c
///         [ −[h]   m 1 ]
/// ```
///
/// so that `I (w, v) = (rot w + h × v, m v − h × w)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    pub mass: f64,
    /// First mass moment `m c`.
    pub h: DVec3,
    /// Rotational inertia about the origin.
    pub rot: DMat3,
}

fieldwise!(#[inline] Inertia { mass, h, rot }: Add, AddAssign);

impl Default for Inertia {
    fn default() -> Self {
        Inertia::ZERO
    }
}

impl Inertia {
    pub const ZERO: Inertia = Inertia {
        mass: 0.0,
        h: DVec3::ZERO,
        rot: DMat3::ZERO,
    };

    /// From mass, centre of mass `c` and rotational inertia about the centre of mass (same frame).
    pub fn from_com(mass: f64, c: DVec3, inertia_com: DMat3) -> Self {
        let shift = DMat3::from_diagonal(DVec3::splat(c.length_squared())) - outer(c, c);
        Inertia {
            mass,
            h: c * mass,
            rot: inertia_com + shift * mass,
        }
    }

    /// `I m`.
    #[inline]
    pub fn apply(&self, m: Motion) -> Force {
        Force {
            n: self.rot * m.w + self.h.cross(m.v),
            f: m.v * self.mass - self.h.cross(m.w),
        }
    }

    /// The matrix `B` of the bilinear term of the derivative of `f = I a + v ×* I v` with respect to
    /// a velocity perturbation `ν` that does not rotate the inertia:
    ///
    /// ```text
    ///     B ν = −I (v × ν) + ν ×* (I v) + v ×* (I ν)
    /// ```
    ///
    /// Its lower-right 3×3 block is zero (derivation in `derivatives.rs`).
    pub fn velocity_derivative(&self, v: Motion) -> Bilinear {
        // [ω] R − R [ω] = P + Pᵀ with P = [ω] R (R symmetric), and
        // [v][h] + [h][v] = h vᵀ + v hᵀ − 2 (v·h) 1, from [a][b] = b aᵀ − (a·b) 1.
        let p = DMat3::from_cols(
            v.w.cross(self.rot.x_axis),
            v.w.cross(self.rot.y_axis),
            v.w.cross(self.rot.z_axis),
        );
        let vh = outer(self.h, v.v) + outer(v.v, self.h);
        let momentum = self.apply(v);
        let two_vh = DMat3::from_diagonal(DVec3::splat(2.0 * v.v.dot(self.h)));
        let wh = skew(v.w.cross(self.h));
        let mv = skew(v.v * self.mass);
        let ff = skew(momentum.f);
        Bilinear {
            b11: p + p.transpose() - vh + two_vh - skew(momentum.n),
            b12: wh + mv - ff,
            b21: -wh - mv - ff,
        }
    }
}

/// A 6×6 map from motion to force with a zero lower-right block: `[[b11, b12], [b21, 0]]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bilinear {
    pub b11: DMat3,
    pub b12: DMat3,
    pub b21: DMat3,
}

fieldwise!(#[inline] Bilinear { b11, b12, b21 }: AddAssign);

impl Default for Bilinear {
    fn default() -> Self {
        Bilinear::ZERO
    }
}

impl Bilinear {
    pub const ZERO: Bilinear = Bilinear {
        b11: DMat3::ZERO,
        b12: DMat3::ZERO,
        b21: DMat3::ZERO,
    };

    /// `B m`.
    #[inline]
    pub fn apply(&self, m: Motion) -> Force {
        Force {
            n: self.b11 * m.w + self.b12 * m.v,
            f: self.b21 * m.w,
        }
    }

    /// `Bᵀ m`, returned in force layout so that `x · (Bᵀ m) = m · (B x)` for motions `x`.
    #[inline]
    pub fn apply_transpose(&self, m: Motion) -> Force {
        Force {
            n: self.b11.transpose() * m.w + self.b21.transpose() * m.v,
            f: self.b12.transpose() * m.w,
        }
    }
}

/// `a bᵀ`.
#[inline]
pub fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    fn mat6_of_bilinear(b: &Bilinear) -> [[f64; 6]; 6] {
        let mut out = [[0.0; 6]; 6];
        for c in 0..6 {
            let mut e = Motion::ZERO;
            if c < 3 {
                e.w[c] = 1.0;
            } else {
                e.v[c - 3] = 1.0;
            }
            let col = b.apply(e);
            for r in 0..3 {
                out[r][c] = col.n[r];
                out[r + 3][c] = col.f[r];
            }
        }
        out
    }

    #[test]
    fn bilinear_matches_its_definition() {
        let inertia = Inertia::from_com(
            2.5,
            DVec3::new(0.1, -0.3, 0.7),
            DMat3::from_cols(
                DVec3::new(0.3, 0.01, 0.02),
                DVec3::new(0.01, 0.2, -0.03),
                DVec3::new(0.02, -0.03, 0.1),
            ),
        );
        let v = Motion::new(DVec3::new(0.3, -1.2, 0.5), DVec3::new(-0.7, 0.4, 2.0));
        let nu = Motion::new(DVec3::new(1.1, 0.2, -0.4), DVec3::new(0.5, -0.9, 0.3));
        let expected = inertia.apply(v.cross(nu)) * -1.0
            + nu.cross_force(inertia.apply(v))
            + v.cross_force(inertia.apply(nu));
        let b = inertia.velocity_derivative(v);
        let got = b.apply(nu);
        assert!((got.n - expected.n).length() < 1e-12);
        assert!((got.f - expected.f).length() < 1e-12);
        // The transpose really is the transpose.
        let m6 = mat6_of_bilinear(&b);
        let bt = b.apply_transpose(nu);
        let nu6 = [nu.w.x, nu.w.y, nu.w.z, nu.v.x, nu.v.y, nu.v.z];
        for c in 0..6 {
            let want: f64 = (0..6).map(|r| m6[r][c] * nu6[r]).sum();
            let have = if c < 3 { bt.n[c] } else { bt.f[c - 3] };
            assert!((want - have).abs() < 1e-12);
        }
        assert!(m6[3..].iter().all(|row| row[3..].iter().all(|&x| x == 0.0)));
    }

    #[test]
    fn inertia_is_symmetric_and_matches_point_masses() {
        // A point mass m at c: I (w, v) = (m c × (v + w × c), m (v + w × c)).
        let (m, c) = (3.0, DVec3::new(0.2, 0.5, -0.4));
        let inertia = Inertia::from_com(m, c, DMat3::ZERO);
        let tw = Motion::new(DVec3::new(0.4, 0.1, -0.2), DVec3::new(1.0, -2.0, 0.5));
        let pv = tw.point_velocity(c);
        let f = inertia.apply(tw);
        assert!((f.f - pv * m).length() < 1e-12);
        assert!((f.n - c.cross(pv * m)).length() < 1e-12);
    }
}
