//! Rigid-body dynamics in f64 for hinge/slide trees: forward kinematics, RNEA inverse dynamics,
//! the mass matrix (composite rigid bodies), site positions and Jacobians, and the derivative
//! blocks ∂τ/∂q and ∂τ/∂v.
//!
//! Everything is computed in the world frame (as Pinocchio's derivative algorithms do,
//! Carpentier & Mansard, "Analytical derivatives of rigid body dynamics algorithms", RSS 2018),
//! which makes the derivative of any body-fixed quantity with respect to an ancestor joint a
//! single spatial cross product. Callers own a [`Workspace`] made once per model topology;
//! nothing here allocates.
//!
//! Sign conventions follow MuJoCo's `mj_inverse`:
//!
//! ```text
//!     tau = M(q) a + bias(q, v) − passive(q, v)
//!     bias    = Coriolis, centrifugal and gravity forces (MuJoCo's qfrc_bias)
//!     passive = −damping v − stiffness (q − springref)
//! ```
//!
//! with the joint armature added to the diagonal of M.

/// A function whose body is compiled twice: once for AVX2 (without FMA, so with the same
/// roundings), which runs where the CPU has it (checked at run time, x86-64 only), and once
/// portable. The body is inlined into both copies, so what it calls with `#[inline(always)]`
/// is compiled for AVX2 too.
macro_rules! with_avx2_copy {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $body:block) => {
        $(#[$m])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name($($arg: $ty),*) {
            #[allow(clippy::too_many_arguments)]
            #[inline(always)]
            fn body($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            #[allow(clippy::too_many_arguments)]
            #[target_feature(enable = "avx2")]
            unsafe fn avx2($($arg: $ty),*) {
                body($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                return unsafe { avx2($($arg),*) };
            }
            body($($arg),*)
        }
    };
}
pub(crate) use with_avx2_copy;

/// The operators of a struct whose arithmetic is its fields' arithmetic:
/// `fieldwise!(#[inline] Force { n, f }: Add, AddAssign, Scale)` writes `impl Add for Force`
/// (`Force { n: self.n + o.n, f: self.f + o.f }`), `impl AddAssign` (`self.n += o.n; ...`) and
/// `impl Mul<f64>` (`Scale`: every field times the scalar); `Sub` and `Neg` likewise. Each
/// operator method gets the attribute given (`#[inline]`, `#[inline(always)]` in the lanes).
macro_rules! fieldwise {
    (#[$m:meta] $t:ident $fields:tt: $($op:ident),+) => {
        $(fieldwise!(@$op #[$m] $t $fields);)+
    };
    (@Add #[$m:meta] $t:ident { $($f:ident),+ }) => {
        impl std::ops::Add for $t {
            type Output = $t;
            #[$m]
            fn add(self, o: $t) -> $t {
                $t { $($f: self.$f + o.$f),+ }
            }
        }
    };
    (@Sub #[$m:meta] $t:ident { $($f:ident),+ }) => {
        impl std::ops::Sub for $t {
            type Output = $t;
            #[$m]
            fn sub(self, o: $t) -> $t {
                $t { $($f: self.$f - o.$f),+ }
            }
        }
    };
    (@Neg #[$m:meta] $t:ident { $($f:ident),+ }) => {
        impl std::ops::Neg for $t {
            type Output = $t;
            #[$m]
            fn neg(self) -> $t {
                $t { $($f: -self.$f),+ }
            }
        }
    };
    (@Scale #[$m:meta] $t:ident { $($f:ident),+ }) => {
        impl std::ops::Mul<f64> for $t {
            type Output = $t;
            #[$m]
            fn mul(self, s: f64) -> $t {
                $t { $($f: self.$f * s),+ }
            }
        }
    };
    (@AddAssign #[$m:meta] $t:ident { $($f:ident),+ }) => {
        impl std::ops::AddAssign for $t {
            #[$m]
            fn add_assign(&mut self, o: $t) {
                $(self.$f += o.$f;)+
            }
        }
    };
}

pub mod actuation;
mod checked;
pub mod configuration;
pub mod derivatives;
mod fluid;
pub mod kinematics;
pub mod lanes;
pub mod rnea;
pub mod simulate;
pub mod site_hessian;
pub(crate) mod spatial;

pub use actuation::Actuation;
pub use checked::{
    bias_force, forward_kinematics, inverse_dynamics, inverse_dynamics_derivatives,
    inverse_dynamics_derivatives_at_same_q, mass_matrix, site_jacobian, site_position,
    velocity_hessian_column, DynamicsError,
};
pub use derivatives::Derivatives;
pub use kinematics::Workspace;

/// The joint state a pass runs at: positions q (nq), velocities v and accelerations a (nv
/// each), the three slices every inverse-dynamics entry point reads.
#[derive(Clone, Copy, Debug)]
pub(crate) struct JointState<'a> {
    pub(crate) q: &'a [f64],
    pub(crate) v: &'a [f64],
    pub(crate) a: &'a [f64],
}

impl<'a> JointState<'a> {
    /// The state (q, v, a).
    #[inline]
    pub(crate) fn new(q: &'a [f64], v: &'a [f64], a: &'a [f64]) -> Self {
        JointState { q, v, a }
    }
}

/// The same entry points without their argument checks, for the crate's hot loops, which size
/// their buffers once per model: a wrong length there is a bug (`debug_assert`s catch it in
/// tests), not an input error.
pub(crate) mod unchecked {
    pub(crate) use super::derivatives::inverse_dynamics_derivatives;
    pub(crate) use super::kinematics::{forward_kinematics, site_jacobian, site_position};
    pub(crate) use super::rnea::inverse_dynamics;
}
