//! The host (f64) side of a GPU evaluation: the per-knot inputs of the kernels, and the terms
//! added to the bands after readback. Twins of the corresponding parts of
//! [`crate::eval::cpu::evaluate_instance`], kept line for line in the same order.
//!
//! Every residual row of knot t that depends on tau_t is `coef · dtau_t[j, :]` for one joint j,
//! so the knot's Gauss-Newton terms are `Σ_j w_j dtau[j]ᵀ dtau[j]` and `Σ_j s_j dtau[j]` with
//!
//! ```text
//!     w_j = Σ_rows coef²,   s_j = Σ_rows coef · r
//! ```
//!
//! summed over the effort, unactuated-dynamics and bound rows on joint j. Forming r (and so s)
//! in f64 matters: the augmented-Lagrangian rows are `√ρ (c + λ/ρ)`, and an f32 c times a
//! penalty of 1e4..1e8 would swamp the multiplier.

use crate::dynamics::unchecked::inverse_dynamics;
use crate::dynamics::JointState;
use crate::dynamics::Workspace;
use crate::eval::bands::{control_reference, fix_pinned};
use crate::eval::terms::{add_residuals, TermScratch};
use crate::eval::{Bands, Layout, Multipliers};
use crate::problem::transcription::knot_state;
use crate::problem::{Enforcement, Problem};

/// Per-thread scratch for the host side.
pub(crate) struct HostScratch {
    pub(crate) ws: Workspace,
    v: Vec<f64>,
    a: Vec<f64>,
    tau: Vec<f64>,
    w: Vec<f64>,
    s: Vec<f64>,
    terms: TermScratch,
}

impl HostScratch {
    pub(crate) fn new(problem: &Problem) -> Self {
        let n = problem.model.nv();
        HostScratch {
            ws: Workspace::new(&problem.model),
            v: vec![0.0; n],
            a: vec![0.0; n],
            tau: vec![0.0; n],
            w: vec![0.0; n],
            s: vec![0.0; n],
            terms: TermScratch::default(),
        }
    }

    pub(crate) fn fits(&self, problem: &Problem) -> bool {
        self.ws.nv() == problem.model.nv() && self.ws.fits(&problem.model)
    }
}

/// Writes the knot records (q_t, v_t, a_t, w, s as f32, knots 1..T−1) of one instance into
/// `out` ((T−1)·5nv floats). The residuals come from `forces` (tau_t of knots 1..T−1 from the
/// df64 kernel) where given, else from the host's inverse dynamics.
pub(crate) fn knot_inputs(
    problem: &Problem,
    layout: &Layout,
    q: &[f64],
    mult: &Multipliers,
    forces: Option<&[f64]>,
    sc: &mut HostScratch,
    out: &mut [f32],
) {
    let model = &*problem.model;
    let (n, h) = (layout.nq, problem.timestep);
    let per_knot = layout.constraints_per_knot();
    let rho = mult.rho;
    let bounds = problem.control_bounds.as_ref();
    for (t, rec) in (1..layout.horizon).zip(out.chunks_exact_mut(5 * n)) {
        knot_state(q, n, t, h, &mut sc.v, &mut sc.a);
        let q_t = &q[t * n..(t + 1) * n];
        match forces {
            Some(f) => sc.tau.copy_from_slice(&f[(t - 1) * n..t * n]),
            None => inverse_dynamics(
                model,
                &mut sc.ws,
                JointState::new(q_t, &sc.v, &sc.a),
                &mut sc.tau,
            ),
        }
        sc.w.fill(0.0);
        sc.s.fill(0.0);
        let (w, s, tau) = (&mut sc.w, &mut sc.s, &sc.tau);
        let mut push = |j: usize, value: f64, coef: f64| {
            w[j] += coef * coef;
            s[j] += coef * value;
        };
        for k in 0..layout.nu {
            let j = layout.actuated_joint[k];
            let coef = (h * problem.effort[k]).sqrt() / layout.gear[k];
            let reference = layout.gear[k] * control_reference(problem, t, k);
            push(j, coef * (tau[j] - reference), coef);
        }
        let l_knot = &mult.lambda[(t - 1) * per_knot..t * per_knot];
        let mut c_row = 0;
        for &j in &layout.unactuated {
            let c = tau[j];
            match problem.dynamics {
                Enforcement::Hard => {
                    let shifted = c + l_knot[c_row] / rho;
                    c_row += 1;
                    push(j, rho.sqrt() * shifted, rho.sqrt());
                }
                Enforcement::Soft(wt) => push(j, wt.sqrt() * c, wt.sqrt()),
            }
        }
        if let Some(b) = bounds {
            for k in 0..layout.nu {
                let j = layout.actuated_joint[k];
                let u = tau[j] / layout.gear[k];
                for (side, sign, limit) in [(0, 1.0, b.upper[k]), (1, -1.0, b.lower[k])] {
                    if !limit.is_finite() {
                        continue;
                    }
                    let g = sign * (u - limit);
                    let coef = sign / layout.gear[k];
                    match b.enforcement {
                        Enforcement::Hard => {
                            let lambda = l_knot[c_row + 2 * k + side];
                            let shifted = (g + lambda / rho).max(0.0);
                            if shifted > 0.0 {
                                push(j, rho.sqrt() * shifted, rho.sqrt() * coef);
                            }
                        }
                        Enforcement::Soft(wt) => {
                            if g > 0.0 {
                                push(j, wt.sqrt() * g, wt.sqrt() * coef);
                            }
                        }
                    }
                }
            }
        }
        let fields = [q_t, &sc.v[..], &sc.a[..], &sc.w[..], &sc.s[..]];
        for (dst, src) in rec.chunks_exact_mut(n).zip(fields) {
            for (d, &x) in dst.iter_mut().zip(src) {
                *d = x as f32;
            }
        }
    }
}

/// Writes the df64 knot records of kernel `knot_forces` (knots 1..T−1, layout `wide_knots` in
/// forces.wgsl) of one instance into `out` ((T−1)·10nv floats): per dof the hinge's sine and
/// versine of q − ref (a slide's q − ref and 0), v, a and q − springref, each as a
/// [`split`](super::kernels::split) pair, all formed in f64.
pub(crate) fn wide_knot_inputs(
    problem: &Problem,
    layout: &Layout,
    q: &[f64],
    sc: &mut HostScratch,
    out: &mut [f32],
) {
    use super::kernels::split;
    let model = &*problem.model;
    let (n, h) = (layout.nq, problem.timestep);
    let stride = super::kernels::wide_knot_stride(n);
    for (t, rec) in (1..layout.horizon).zip(out.chunks_exact_mut(stride)) {
        knot_state(q, n, t, h, &mut sc.v, &mut sc.a);
        let q_t = &q[t * n..(t + 1) * n];
        for (j, dof) in rec.chunks_exact_mut(10).enumerate() {
            let joint = &model.joints[j];
            let x = q_t[j] - joint.reference;
            let (p0, p1) = match joint.kind {
                crate::model::JointKind::Hinge => {
                    let half = (0.5 * x).sin();
                    (x.sin(), 2.0 * half * half)
                }
                _ => (x, 0.0),
            };
            let values = [p0, p1, sc.v[j], sc.a[j], q_t[j] - joint.springref];
            for (pair, value) in dof.chunks_exact_mut(2).zip(values) {
                pair.copy_from_slice(&split(value));
            }
        }
    }
}

/// Copies one instance's bands from the kernels' f32 output (`raw`, layout of
/// [`super::kernels::band_len`]) and adds the terms the kernels leave out: configuration,
/// velocity and site targets, then the identity rows of pinned knots.
pub(crate) fn finish_bands(
    problem: &Problem,
    layout: &Layout,
    q: &[f64],
    raw: &[f32],
    bands: &mut Bands,
    sc: &mut HostScratch,
) {
    let n = layout.nq;
    let block = 4 * n * n;
    let (d_len, l_len) = (layout.pairs * block, (layout.pairs - 1) * block);
    let widen = |dst: &mut [f64], src: &[f32]| {
        for (d, &x) in dst.iter_mut().zip(src) {
            *d = x as f64;
        }
    };
    widen(bands.hessian.diagonal_blocks_mut(), &raw[..d_len]);
    widen(
        bands.hessian.sub_diagonal_blocks_mut(),
        &raw[d_len..d_len + l_len],
    );
    widen(&mut bands.gradient, &raw[d_len + l_len..]);

    add_residuals(
        problem,
        layout,
        q,
        &mut sc.ws,
        &mut sc.terms,
        Some(bands),
        false,
    );
    fix_pinned(layout, bands);
}
