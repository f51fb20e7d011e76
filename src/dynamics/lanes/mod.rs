//! The derivative pass of [`super::derivatives`] for four knots at once: every scalar of the
//! spatial algebra becomes a 4-lane vector ([`F4`]), one lane per knot, so the loops over the
//! tree, the index arithmetic and the bounds checks are paid once for four knots and the
//! arithmetic compiles to packed SIMD.
//!
//! There is one implementation of each algorithm: forward kinematics, RNEA, the derivative pass
//! and the velocity Hessian column are written over any [`super::spatial::Vector3`] (glam's
//! `DVec3` for one knot, [`V3`] here for four; simba's `SimdRealField` is the model), and this
//! module instantiates them with lanes. What is left here is what only lanes have: loading and
//! spreading lanes, the copies compiled per size and for AVX2. Going generic cost no speed (the
//! per-knot `cargo bench --bench dynamics` medians before and after are in the change that made
//! it; the code the compiler sees is the same).
//!
//! Forward kinematics runs in lanes too ([`forward_kinematics_lanes`]; its branches depend on
//! the tree only, and `sincos` is taken per lane), or a lane's joint axes and lumped inertias
//! are loaded from a [`Workspace`] after [`super::forward_kinematics`] ([`LaneWorkspace::load`]).
//! The tests check the lanes against the scalar code to rounding on random trees.

// Index loops over dofs read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

mod algebra;

use super::derivatives::{derivative_pass, velocity_column_sized, Blocks, Derivatives};
use super::kinematics::{kinematics_with, Workspace};
use super::rnea::{joint_force, rnea_passes_sized};
use crate::model::Model;
pub use algebra::{Bilinear4, Force4, Inertia4, Motion4, F4, LANES, M3, V3};

/// Per-dof lane buffers of the derivative pass; make one per thread with
/// [`LaneWorkspace::new`] (nothing allocates afterwards).
#[derive(Clone, Debug)]
pub struct LaneWorkspace {
    /// The tree (a copy of the scalar workspace's), body frames and per-dof state in lanes.
    ws: Workspace<V3>,
    /// Outputs before they are spread over the lanes' [`Derivatives`].
    tau: Vec<F4>,
    dq: Vec<F4>,
    dv: Vec<F4>,
    mass: Vec<F4>,
}

impl LaneWorkspace {
    pub fn new(model: &Model) -> Self {
        let nv = model.nv();
        LaneWorkspace {
            ws: Workspace::for_model(model),
            tau: vec![F4::ZERO; nv],
            dq: vec![F4::ZERO; nv * nv],
            dv: vec![F4::ZERO; nv * nv],
            mass: vec![F4::ZERO; nv * nv],
        }
    }

    /// Number of degrees of freedom this workspace was made for.
    pub fn nv(&self) -> usize {
        self.ws.nv()
    }

    /// Takes lane `lane`'s joint axes and lumped inertias from `ws` after
    /// [`super::forward_kinematics`].
    #[inline(always)]
    pub fn load(&mut self, lane: usize, ws: &Workspace) {
        for j in 0..self.nv() {
            self.ws.axis[j].set_lane(lane, ws.axis[j]);
            self.ws.inertia[j].set_lane(lane, &ws.inertia[j]);
        }
    }
}

/// [`super::forward_kinematics`] at configurations `q` (per dof, a knot per lane): the joint
/// axes and lumped inertias [`derivatives_lanes`] reads. Rotations that are exactly the identity
/// (which depends on the tree, not on q) skip their products as there. `ws` is the scalar
/// workspace of the same model (the lanes keep a copy of its tree).
pub fn forward_kinematics_lanes(model: &Model, ws: &Workspace, lw: &mut LaneWorkspace, q: &[F4]) {
    debug_assert_eq!(ws.nv(), lw.nv());
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { avx2::forward_kinematics(model, lw, q) };
    }
    kinematics_with(model, &mut lw.ws, q)
}

/// τ(q, v, a), ∂τ/∂q, ∂τ/∂v and M for each loaded lane ([`super::inverse_dynamics_derivatives`]),
/// with q, v, a given per dof as lanes; lane l's results go to `out[l]` (`out` may be shorter
/// than [`LANES`]: the remaining lanes are computed and dropped). `ws` as for
/// [`forward_kinematics_lanes`].
///
/// Where the CPU has AVX2 (checked at run time) this runs a copy compiled for it: a lane
/// vector is then one register, and the pass costs about half the time per knot of the scalar
/// one on the cart-pole (`cargo bench --bench dynamics`); without it, little is gained.
pub fn derivatives_lanes(
    model: &Model,
    ws: &Workspace,
    lw: &mut LaneWorkspace,
    q: &[F4],
    v: &[F4],
    a: &[F4],
    out: &mut [Derivatives],
) {
    debug_assert_eq!(ws.nv(), lw.nv());
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { avx2::derivatives(model, lw, q, v, a, out) };
    }
    derivatives_by_size(model, lw, q, v, a, out)
}

/// The lane functions compiled for AVX2.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn derivatives(
        model: &Model,
        lw: &mut LaneWorkspace,
        q: &[F4],
        v: &[F4],
        a: &[F4],
        out: &mut [Derivatives],
    ) {
        derivatives_by_size(model, lw, q, v, a, out)
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn forward_kinematics(model: &Model, lw: &mut LaneWorkspace, q: &[F4]) {
        kinematics_with(model, &mut lw.ws, q)
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn inverse_dynamics(
        model: &Model,
        lw: &mut LaneWorkspace,
        q: &[F4],
        v: &[F4],
        a: &[F4],
        out: &mut [f64],
    ) {
        inverse_dynamics_by_size(model, lw, q, v, a, out)
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn velocity_column(lw: &mut LaneWorkspace, k: usize, out: &mut [f64]) {
        velocity_column_by_size(lw, k, out)
    }
}

/// Small trees get a copy compiled for their size (unrolled dof loops).
#[inline(always)]
fn derivatives_by_size(
    model: &Model,
    lw: &mut LaneWorkspace,
    q: &[F4],
    v: &[F4],
    a: &[F4],
    out: &mut [Derivatives],
) {
    by_size!(lw.nv(), derivatives_lanes_with(model, lw, q, v, a, out))
}

/// [`super::inverse_dynamics`] for each loaded lane (after [`forward_kinematics_lanes`] or
/// [`LaneWorkspace::load`]): lane l's tau goes to `out[l nv .. (l + 1) nv]` (`out` may hold
/// fewer than [`LANES`]). `ws` as for [`forward_kinematics_lanes`].
pub fn inverse_dynamics_lanes(
    model: &Model,
    ws: &Workspace,
    lw: &mut LaneWorkspace,
    q: &[F4],
    v: &[F4],
    a: &[F4],
    out: &mut [f64],
) {
    debug_assert_eq!(ws.nv(), lw.nv());
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { avx2::inverse_dynamics(model, lw, q, v, a, out) };
    }
    inverse_dynamics_by_size(model, lw, q, v, a, out)
}

#[inline(always)]
fn inverse_dynamics_by_size(
    model: &Model,
    lw: &mut LaneWorkspace,
    q: &[F4],
    v: &[F4],
    a: &[F4],
    out: &mut [f64],
) {
    by_size!(lw.nv(), inverse_dynamics_with(model, lw, q, v, a, out))
}

#[inline(always)]
fn inverse_dynamics_with(
    nv: usize,
    model: &Model,
    lw: &mut LaneWorkspace,
    q: &[F4],
    v: &[F4],
    a: &[F4],
    out: &mut [f64],
) {
    rnea_passes_sized(nv, model, &mut lw.ws, v, Some(a));
    for j in 0..nv {
        lw.tau[j] = joint_force(model, &lw.ws, j, q, v, a);
    }
    for (lane, tau) in out.chunks_exact_mut(nv).enumerate() {
        spread(lane, &lw.tau[..nv], tau);
    }
}

/// Lane `lane` of `from` into `to`.
#[inline(always)]
fn spread(lane: usize, from: &[F4], to: &mut [f64]) {
    for (x, y) in to.iter_mut().zip(from) {
        *x = y.0[lane];
    }
}

#[inline(always)]
fn derivatives_lanes_with(
    nv: usize,
    model: &Model,
    lw: &mut LaneWorkspace,
    q: &[F4],
    v: &[F4],
    a: &[F4],
    out: &mut [Derivatives],
) {
    let blocks = Blocks {
        tau: &mut lw.tau,
        dq: &mut lw.dq,
        dv: &mut lw.dv,
        mass: &mut lw.mass,
    };
    derivative_pass(nv, model, &mut lw.ws, q, v, a, blocks);
    let n2 = nv * nv;
    for (lane, d) in out.iter_mut().enumerate() {
        spread(lane, &lw.tau[..nv], &mut d.tau);
        spread(lane, &lw.dq[..n2], &mut d.dtau_dq);
        spread(lane, &lw.dv[..n2], &mut d.dtau_dv);
        spread(lane, &lw.mass[..n2], &mut d.mass_matrix);
    }
}

/// [`super::velocity_hessian_column`] for each lane, after [`derivatives_lanes`] at the same
/// configurations: lane l's column goes to `out[l n² .. (l + 1) n²]` (`out` may hold fewer
/// than [`LANES`] columns). `ws` as for [`forward_kinematics_lanes`].
pub fn velocity_hessian_column_lanes(
    ws: &Workspace,
    lw: &mut LaneWorkspace,
    k: usize,
    out: &mut [f64],
) {
    debug_assert_eq!(ws.nv(), lw.nv());
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { avx2::velocity_column(lw, k, out) };
    }
    velocity_column_by_size(lw, k, out)
}

#[inline(always)]
fn velocity_column_by_size(lw: &mut LaneWorkspace, k: usize, out: &mut [f64]) {
    by_size!(lw.nv(), velocity_column_with(lw, k, out))
}

#[inline(always)]
fn velocity_column_with(nv: usize, lw: &mut LaneWorkspace, k: usize, out: &mut [f64]) {
    velocity_column_sized(nv, &mut lw.ws, k, &mut lw.dv);
    for (lane, column) in out.chunks_exact_mut(nv * nv).enumerate() {
        spread(lane, &lw.dv[..nv * nv], column);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::{
        forward_kinematics, inverse_dynamics_derivatives, velocity_hessian_column,
    };
    use crate::model::random::random_tree;

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + x.abs().max(y.abs())))
    }

    /// Every lane agrees with the scalar pass (to rounding) on random trees with hinges and
    /// slides, four different states at once, fewer outputs than lanes included.
    #[test]
    fn lanes_match_the_scalar_pass() {
        for seed in 0..40u64 {
            let model = random_tree(1 + seed as usize % 6, seed);
            let nv = model.nv();
            let mut ws = Workspace::new(&model);
            let mut lw = LaneWorkspace::new(&model);
            let mut lw_fk = LaneWorkspace::new(&model);
            let state = |lane: usize, i: usize, kind: f64| {
                ((seed as f64 + 1.0) * 0.37 * kind + lane as f64 * 0.91 + i as f64 * 0.53).sin()
            };
            let (mut q4, mut v4, mut a4) =
                (vec![F4::ZERO; nv], vec![F4::ZERO; nv], vec![F4::ZERO; nv]);
            let mut expected = Vec::new();
            let mut expected_vv = Vec::new();
            for lane in 0..LANES {
                let q: Vec<f64> = (0..nv).map(|i| state(lane, i, 1.0)).collect();
                let v: Vec<f64> = (0..nv).map(|i| 2.0 * state(lane, i, 2.0)).collect();
                let a: Vec<f64> = (0..nv).map(|i| 3.0 * state(lane, i, 3.0)).collect();
                for i in 0..nv {
                    (q4[i].0[lane], v4[i].0[lane], a4[i].0[lane]) = (q[i], v[i], a[i]);
                }
                let mut d = Derivatives::new(nv);
                inverse_dynamics_derivatives(&model, &mut ws, &q, &v, &a, &mut d).unwrap();
                let columns: Vec<Vec<f64>> = (0..nv)
                    .map(|k| {
                        let mut vv = vec![0.0; nv * nv];
                        velocity_hessian_column(&mut ws, k, &mut vv).unwrap();
                        vv
                    })
                    .collect();
                expected.push(d);
                expected_vv.push(columns);
                forward_kinematics(&model, &mut ws, &q).unwrap();
                lw.load(lane, &ws);
            }
            // Forward kinematics in lanes gives what the scalar one gives, lane by lane.
            forward_kinematics_lanes(&model, &ws, &mut lw_fk, &q4);
            for j in 0..nv {
                for (x, y) in [
                    (lw_fk.ws.axis[j].w, lw.ws.axis[j].w),
                    (lw_fk.ws.axis[j].v, lw.ws.axis[j].v),
                    (lw_fk.ws.inertia[j].h, lw.ws.inertia[j].h),
                    (lw_fk.ws.inertia[j].rot.c[0], lw.ws.inertia[j].rot.c[0]),
                    (lw_fk.ws.inertia[j].rot.c[1], lw.ws.inertia[j].rot.c[1]),
                    (lw_fk.ws.inertia[j].rot.c[2], lw.ws.inertia[j].rot.c[2]),
                ] {
                    for (a, b) in [(x.x, y.x), (x.y, y.y), (x.z, y.z)] {
                        assert!(close(&a.0, &b.0), "seed {seed}: kinematics of dof {j}");
                    }
                }
                assert!(close(&lw_fk.ws.inertia[j].mass.0, &lw.ws.inertia[j].mass.0));
            }
            let used = 1 + (seed as usize % LANES);
            let mut taus = vec![0.0; used * nv];
            inverse_dynamics_lanes(&model, &ws, &mut lw, &q4, &v4, &a4, &mut taus);
            for (got, want) in taus.chunks_exact(nv).zip(&expected) {
                assert!(close(got, &want.tau), "seed {seed}: inverse dynamics");
            }
            let mut out = vec![Derivatives::new(nv); used];
            derivatives_lanes(&model, &ws, &mut lw, &q4, &v4, &a4, &mut out);
            for (got, want) in out.iter().zip(&expected) {
                assert!(close(&got.tau, &want.tau), "seed {seed}: tau");
                assert!(close(&got.dtau_dq, &want.dtau_dq), "seed {seed}: dtau_dq");
                assert!(close(&got.dtau_dv, &want.dtau_dv), "seed {seed}: dtau_dv");
                assert!(close(&got.mass_matrix, &want.mass_matrix), "seed {seed}: M");
            }
            for k in 0..nv {
                let mut columns = vec![0.0; used * nv * nv];
                velocity_hessian_column_lanes(&ws, &mut lw, k, &mut columns);
                for (got, want) in columns.chunks_exact(nv * nv).zip(&expected_vv) {
                    assert!(close(got, &want[k]), "seed {seed}: (v, v) column {k}");
                }
            }
        }
    }
}
