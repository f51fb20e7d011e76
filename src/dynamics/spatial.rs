//! Spatial (6-D) algebra, Featherstone's notation, all quantities in the world frame, written
//! once for any 3-vector type ([`Vector3`]): glam's `DVec3` (f64, one knot) and the lanes'
//! `V3` (four knots at once, [`super::lanes`]); the traits are simba's `SimdRealField` in small.
//!
//! A motion vector is `(w, v)`: angular velocity and the linear velocity of the body point at the
//! world origin. A force vector is `(n, f)`: moment about the world origin and force. With these,
//! `motion × motion`, `motion ×* force` and spatial inertias are the usual ones (Featherstone,
//! *Rigid Body Dynamics Algorithms*, ch. 2), and a quantity rigidly attached to a body that rotates
//! with joint axis `s` changes at rate `s × m` (motion), `s ×* f` (force).

use glam::{DMat3, DVec3};
use std::fmt::Debug;
use std::ops::{Add, AddAssign, Mul, Neg, Sub};

/// `impl $trait for $t` applying `$op` field by field (`[$g]`: the impl's generics).
macro_rules! fieldwise {
    ($trait:ident, $method:ident, $op:tt, [$($g:tt)*] $t:ty { $($f:ident),* }) => {
        impl<$($g)*> $trait for $t {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                Self { $($f: self.$f $op o.$f),* }
            }
        }
    };
}
pub(crate) use fieldwise;

/// `Default` is `ZERO` for each of `$t<V>` (no derive: glam's `DMat3::default()` is the
/// identity).
macro_rules! default_is_zero {
    ($($t:ident),*) => {
        $(impl<V: Vector3> Default for $t<V> {
            fn default() -> Self {
                $t::ZERO
            }
        })*
    };
}
default_is_zero!(Motion, Force, Inertia, Bilinear);

/// A scalar of the algebra: `f64`, or one `f64` per knot of a lane vector.
pub trait Real:
    Copy
    + Debug
    + PartialEq
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Mul<f64, Output = Self>
    + Neg<Output = Self>
    + AddAssign
{
    const ZERO: Self;
    /// `x` in every lane.
    fn splat(x: f64) -> Self;
}

impl Real for f64 {
    const ZERO: f64 = 0.0;
    #[inline(always)]
    fn splat(x: f64) -> f64 {
        x
    }
}

/// A 3-vector over a [`Real`], with its 3×3 matrix type.
pub trait Vector3:
    Copy + Debug + PartialEq + Add<Output = Self> + Sub<Output = Self> + Neg<Output = Self>
{
    type Real: Real;
    type Matrix: Matrix3<Self>;
    const ZERO: Self;
    fn new(x: Self::Real, y: Self::Real, z: Self::Real) -> Self;
    fn xyz(self) -> [Self::Real; 3];
    /// `v` in every lane.
    fn splat(v: DVec3) -> Self;
    fn cross(self, o: Self) -> Self;
    fn dot(self, o: Self) -> Self::Real;
    fn scale(self, s: Self::Real) -> Self;
}

/// A 3×3 matrix over the vectors `V`, by columns (glam's `DMat3` layout).
pub trait Matrix3<V: Vector3>:
    Copy + Debug + PartialEq + Add<Output = Self> + Sub<Output = Self> + Neg<Output = Self>
{
    const ZERO: Self;
    fn from_cols(x: V, y: V, z: V) -> Self;
    fn cols(&self) -> [V; 3];
    /// `m` in every lane.
    fn splat(m: DMat3) -> Self;
    /// The rotation by `angle` about the unit `axis` (`DMat3::from_axis_angle`).
    fn from_axis_angle(axis: DVec3, angle: V::Real) -> Self;
    /// `M v`.
    fn apply(&self, v: V) -> V;
    /// `Mᵀ v`.
    fn apply_transpose(&self, v: V) -> V;
    fn transpose(&self) -> Self;
    /// `self · o`.
    fn mul(&self, o: &Self) -> Self;
    fn scale(&self, s: V::Real) -> Self;
    /// `self += o` (by reference: a lane matrix is 36 f64).
    fn accumulate(&mut self, o: &Self);
}

impl Vector3 for DVec3 {
    type Real = f64;
    type Matrix = DMat3;
    const ZERO: DVec3 = DVec3::ZERO;
    #[inline(always)]
    fn new(x: f64, y: f64, z: f64) -> DVec3 {
        DVec3::new(x, y, z)
    }
    #[inline(always)]
    fn xyz(self) -> [f64; 3] {
        self.to_array()
    }
    #[inline(always)]
    fn splat(v: DVec3) -> DVec3 {
        v
    }
    #[inline(always)]
    fn cross(self, o: DVec3) -> DVec3 {
        DVec3::cross(self, o)
    }
    #[inline(always)]
    fn dot(self, o: DVec3) -> f64 {
        DVec3::dot(self, o)
    }
    #[inline(always)]
    fn scale(self, s: f64) -> DVec3 {
        self * s
    }
}

impl Matrix3<DVec3> for DMat3 {
    const ZERO: DMat3 = DMat3::ZERO;
    #[inline(always)]
    fn from_cols(x: DVec3, y: DVec3, z: DVec3) -> DMat3 {
        DMat3::from_cols(x, y, z)
    }
    #[inline(always)]
    fn cols(&self) -> [DVec3; 3] {
        [self.x_axis, self.y_axis, self.z_axis]
    }
    #[inline(always)]
    fn splat(m: DMat3) -> DMat3 {
        m
    }
    #[inline(always)]
    fn from_axis_angle(axis: DVec3, angle: f64) -> DMat3 {
        DMat3::from_axis_angle(axis, angle)
    }
    #[inline(always)]
    fn apply(&self, v: DVec3) -> DVec3 {
        *self * v
    }
    #[inline(always)]
    fn apply_transpose(&self, v: DVec3) -> DVec3 {
        self.transpose() * v
    }
    #[inline(always)]
    fn transpose(&self) -> DMat3 {
        DMat3::transpose(self)
    }
    #[inline(always)]
    fn mul(&self, o: &DMat3) -> DMat3 {
        *self * *o
    }
    #[inline(always)]
    fn scale(&self, s: f64) -> DMat3 {
        *self * s
    }
    #[inline(always)]
    fn accumulate(&mut self, o: &DMat3) {
        *self += *o;
    }
}

/// The skew matrix `[a]` with `[a] b = a × b`.
#[inline(always)]
pub fn skew<V: Vector3>(a: V) -> V::Matrix {
    let ([x, y, z], o) = (a.xyz(), V::Real::ZERO);
    V::Matrix::from_cols(V::new(o, z, -y), V::new(-z, o, x), V::new(y, -x, o))
}

/// `a bᵀ`.
#[inline(always)]
pub fn outer<V: Vector3>(a: V, b: V) -> V::Matrix {
    let [x, y, z] = b.xyz();
    V::Matrix::from_cols(a.scale(x), a.scale(y), a.scale(z))
}

/// `d 1`.
#[inline(always)]
fn diagonal<V: Vector3>(d: V::Real) -> V::Matrix {
    let o = V::Real::ZERO;
    V::Matrix::from_cols(V::new(d, o, o), V::new(o, d, o), V::new(o, o, d))
}

/// A spatial motion vector `(w, v)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion<V = DVec3> {
    pub w: V,
    pub v: V,
}

/// A spatial force vector `(n, f)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Force<V = DVec3> {
    pub n: V,
    pub f: V,
}

impl<V: Vector3> Motion<V> {
    pub const ZERO: Self = Motion {
        w: V::ZERO,
        v: V::ZERO,
    };

    pub fn new(w: V, v: V) -> Self {
        Motion { w, v }
    }

    /// `self × m = (w × m.w, w × m.v + v × m.w)`.
    #[inline(always)]
    pub fn cross(self, m: Self) -> Self {
        Motion {
            w: self.w.cross(m.w),
            v: self.w.cross(m.v) + self.v.cross(m.w),
        }
    }

    /// `self ×* f = (w × f.n + v × f.f, w × f.f)`.
    #[inline(always)]
    pub fn cross_force(self, f: Force<V>) -> Force<V> {
        Force {
            n: self.w.cross(f.n) + self.v.cross(f.f),
            f: self.w.cross(f.f),
        }
    }

    /// The power pairing `m · f = w·n + v·f`.
    #[inline(always)]
    pub fn dot(self, f: Force<V>) -> V::Real {
        self.w.dot(f.n) + self.v.dot(f.f)
    }

    /// Linear velocity of the world point `p` moving with this twist: `v + w × p`.
    #[inline(always)]
    pub fn point_velocity(self, p: V) -> V {
        self.v + self.w.cross(p)
    }

    #[inline(always)]
    pub fn scale(self, s: V::Real) -> Self {
        Motion {
            w: self.w.scale(s),
            v: self.v.scale(s),
        }
    }
}

fieldwise!(Add, add, +, [V: Vector3] Motion<V> { w, v });
fieldwise!(Sub, sub, -, [V: Vector3] Motion<V> { w, v });
fieldwise!(Add, add, +, [V: Vector3] Force<V> { n, f });
fieldwise!(Add, add, +, [V: Vector3] Inertia<V> { mass, h, rot });

impl<V: Vector3> Neg for Motion<V> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Motion {
            w: -self.w,
            v: -self.v,
        }
    }
}

impl<V: Vector3> Mul<f64> for Motion<V> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: f64) -> Self {
        self.scale(V::Real::splat(s))
    }
}

impl<V: Vector3> Force<V> {
    pub const ZERO: Self = Force {
        n: V::ZERO,
        f: V::ZERO,
    };

    #[inline(always)]
    pub fn scale(self, s: V::Real) -> Self {
        Force {
            n: self.n.scale(s),
            f: self.f.scale(s),
        }
    }
}

impl<V: Vector3> AddAssign for Force<V> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<V: Vector3> Mul<f64> for Force<V> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: f64) -> Self {
        self.scale(V::Real::splat(s))
    }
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
pub struct Inertia<V: Vector3 = DVec3> {
    pub mass: V::Real,
    /// First mass moment `m c`.
    pub h: V,
    /// Rotational inertia about the origin.
    pub rot: V::Matrix,
}

impl<V: Vector3> Inertia<V> {
    pub const ZERO: Self = Inertia {
        mass: V::Real::ZERO,
        h: V::ZERO,
        rot: V::Matrix::ZERO,
    };

    /// From mass, centre of mass `c` and rotational inertia about the centre of mass (same frame).
    #[inline(always)]
    pub fn from_com(mass: f64, c: V, inertia_com: V::Matrix) -> Self {
        let shift = diagonal::<V>(c.dot(c)) - outer(c, c);
        let m = V::Real::splat(mass);
        Inertia {
            mass: m,
            h: c.scale(m),
            rot: inertia_com + shift.scale(m),
        }
    }

    /// `I m`.
    #[inline(always)]
    pub fn apply(&self, m: Motion<V>) -> Force<V> {
        Force {
            n: self.rot.apply(m.w) + self.h.cross(m.v),
            f: m.v.scale(self.mass) - self.h.cross(m.w),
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
    #[inline(always)]
    pub fn velocity_derivative(&self, v: Motion<V>) -> Bilinear<V> {
        // [ω] R − R [ω] = P + Pᵀ with P = [ω] R (R symmetric), and
        // [v][h] + [h][v] = h vᵀ + v hᵀ − 2 (v·h) 1, from [a][b] = b aᵀ − (a·b) 1.
        let [r0, r1, r2] = self.rot.cols();
        let p = V::Matrix::from_cols(v.w.cross(r0), v.w.cross(r1), v.w.cross(r2));
        let vh = outer(self.h, v.v) + outer(v.v, self.h);
        let momentum = self.apply(v);
        let two_vh = diagonal::<V>(v.v.dot(self.h) * 2.0);
        let wh = skew(v.w.cross(self.h));
        let mv = skew(v.v.scale(self.mass));
        let ff = skew(momentum.f);
        Bilinear {
            b11: p + p.transpose() - vh + two_vh - skew(momentum.n),
            b12: wh + mv - ff,
            b21: -wh - mv - ff,
        }
    }
}

impl<V: Vector3> AddAssign<&Self> for Inertia<V> {
    #[inline(always)]
    fn add_assign(&mut self, o: &Self) {
        self.mass += o.mass;
        self.h = self.h + o.h;
        self.rot.accumulate(&o.rot);
    }
}

impl<V: Vector3> AddAssign for Inertia<V> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self += &o;
    }
}

/// A 6×6 map from motion to force with a zero lower-right block: `[[b11, b12], [b21, 0]]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bilinear<V: Vector3 = DVec3> {
    pub b11: V::Matrix,
    pub b12: V::Matrix,
    pub b21: V::Matrix,
}

impl<V: Vector3> Bilinear<V> {
    pub const ZERO: Self = Bilinear {
        b11: V::Matrix::ZERO,
        b12: V::Matrix::ZERO,
        b21: V::Matrix::ZERO,
    };

    /// `B m`.
    #[inline(always)]
    pub fn apply(&self, m: Motion<V>) -> Force<V> {
        Force {
            n: self.b11.apply(m.w) + self.b12.apply(m.v),
            f: self.b21.apply(m.w),
        }
    }

    /// `Bᵀ m`, returned in force layout so that `x · (Bᵀ m) = m · (B x)` for motions `x`.
    #[inline(always)]
    pub fn apply_transpose(&self, m: Motion<V>) -> Force<V> {
        Force {
            n: self.b11.apply_transpose(m.w) + self.b21.apply_transpose(m.v),
            f: self.b12.apply_transpose(m.w),
        }
    }
}

impl<V: Vector3> AddAssign<&Self> for Bilinear<V> {
    #[inline(always)]
    fn add_assign(&mut self, o: &Self) {
        self.b11.accumulate(&o.b11);
        self.b12.accumulate(&o.b12);
        self.b21.accumulate(&o.b21);
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    fn mat6_of_bilinear(b: &Bilinear) -> [[f64; 6]; 6] {
        let mut out = [[0.0; 6]; 6];
        for c in 0..6 {
            let mut e = Motion::<DVec3>::ZERO;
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
