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

use crate::dynamics::{
    forward_kinematics, inverse_dynamics, site_jacobian, site_position, Workspace,
};
use crate::eval::cpu::{control_reference, fix_pinned, knot_state, scatter};
use crate::eval::{Bands, Layout, Multipliers};
use crate::problem::{Enforcement, Problem};

/// Per-thread scratch for the host side.
pub(crate) struct HostScratch {
    pub(crate) ws: Workspace,
    v: Vec<f64>,
    a: Vec<f64>,
    tau: Vec<f64>,
    w: Vec<f64>,
    s: Vec<f64>,
    site_jac: Vec<f64>,
    hw: Vec<f64>,
    gw: Vec<f64>,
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
            site_jac: vec![0.0; 3 * n],
            hw: vec![0.0; 4 * n * n],
            gw: vec![0.0; 2 * n],
        }
    }

    pub(crate) fn fits(&self, problem: &Problem) -> bool {
        self.ws.nv() == problem.model.nv() && self.hw.len() == 4 * self.ws.nv() * self.ws.nv()
    }
}

/// Writes the knot records (q_t, v_t, a_t, w, s as f32, knots 1..T−1) of one instance into
/// `out` ((T−1)·5nv floats).
pub(crate) fn knot_inputs(
    problem: &Problem,
    layout: &Layout,
    q: &[f64],
    mult: &Multipliers,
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
        inverse_dynamics(model, &mut sc.ws, q_t, &sc.v, &sc.a, &mut sc.tau);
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
    let model = &*problem.model;
    let (n, h) = (layout.nq, problem.timestep);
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

    for target in &problem.configuration_targets {
        let q_t = &q[target.knot * n..(target.knot + 1) * n];
        let terms = q_t.iter().zip(&target.target).zip(&target.weights);
        for (i, ((&q_i, &target_i), &w)) in terms.enumerate() {
            let e = q_i - target_i;
            bands.gradient[target.knot * n + i] += w * e;
            let (p, o) = (target.knot / 2, (target.knot % 2) * n);
            bands.hessian.diagonal_blocks_mut()[p * block + (o + i) + (o + i) * 2 * n] += w;
        }
    }
    for target in &problem.velocity_targets {
        let t = target.knot;
        sc.hw[..4 * n * n].fill(0.0);
        sc.gw[..2 * n].fill(0.0);
        for i in 0..n {
            let w = target.weights[i];
            let e = (q[t * n + i] - q[(t - 1) * n + i]) / h - target.target[i];
            let (w2, row) = (w / (h * h), 2 * n);
            sc.gw[i] -= w * e / h;
            sc.gw[n + i] += w * e / h;
            sc.hw[i * row + i] += w2;
            sc.hw[(n + i) * row + n + i] += w2;
            sc.hw[(n + i) * row + i] -= w2;
        }
        scatter(layout, bands, t - 1, 2, &sc.hw, &sc.gw);
    }
    for target in &problem.site_targets {
        let t = target.knot;
        forward_kinematics(model, &mut sc.ws, &q[t * n..(t + 1) * n]);
        let p = site_position(model, &sc.ws, target.site);
        let e = [
            p.x - target.pos[0],
            p.y - target.pos[1],
            p.z - target.pos[2],
        ];
        let w = target.weight;
        site_jacobian(model, &sc.ws, target.site, &mut sc.site_jac);
        sc.hw[..n * n].fill(0.0);
        sc.gw[..n].fill(0.0);
        for i in 0..n {
            for (r, e_r) in e.iter().enumerate() {
                sc.gw[i] += w * sc.site_jac[r * n + i] * e_r;
            }
            for j in 0..=i {
                let acc: f64 = (0..3)
                    .map(|r| sc.site_jac[r * n + i] * sc.site_jac[r * n + j])
                    .sum();
                sc.hw[i * n + j] += w * acc;
            }
        }
        scatter(layout, bands, t, 1, &sc.hw, &sc.gw);
    }
    fix_pinned(layout, bands);
}
