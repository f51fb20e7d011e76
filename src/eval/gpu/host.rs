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
    /// [`add_curvature`]: one knot's (q, v, a) Hessian, its product with the window map, the
    /// window, and a zero gradient.
    hqva: Vec<f64>,
    hqva_p: Vec<f64>,
    window: Vec<f64>,
    zeros: Vec<f64>,
    /// [`df64_gradient`]: one knot's (q, v, a) derivatives of s·τ, and the whole gradient.
    dx: Vec<f64>,
    gradient: Vec<f64>,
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
            hqva: vec![0.0; 9 * n * n],
            hqva_p: vec![0.0; 9 * n * n],
            window: vec![0.0; 9 * n * n],
            zeros: vec![0.0; 3 * n],
            dx: vec![0.0; 3 * n],
            gradient: Vec::new(),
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
        knot_weights(problem, layout, mult, t, &sc.tau, &mut sc.w, &mut sc.s);
        let fields = [q_t, &sc.v[..], &sc.a[..], &sc.w[..], &sc.s[..]];
        for (dst, src) in rec.chunks_exact_mut(n).zip(fields) {
            for (d, &x) in dst.iter_mut().zip(src) {
                *d = x as f32;
            }
        }
    }
}

/// The residual weights of knot t from its tau: w_j = Σ coef², s_j = Σ coef · r over the
/// effort, unactuated-dynamics and bound rows on joint j (see the module documentation).
pub(crate) fn knot_weights(
    problem: &Problem,
    layout: &Layout,
    mult: &Multipliers,
    t: usize,
    tau: &[f64],
    w: &mut [f64],
    s: &mut [f64],
) {
    let h = problem.timestep;
    let per_knot = layout.constraints_per_knot();
    let rho = mult.rho;
    let bounds = problem.control_bounds.as_ref();
    w.fill(0.0);
    s.fill(0.0);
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
    let model = &*problem.model;
    let (n, h) = (layout.nq, problem.timestep);
    let stride = super::kernels::wide_knot_stride(n);
    for (t, rec) in (1..layout.horizon).zip(out.chunks_exact_mut(stride)) {
        knot_state(q, n, t, h, &mut sc.v, &mut sc.a);
        let q_t = &q[t * n..(t + 1) * n];
        for (j, dof) in rec.chunks_exact_mut(10).enumerate() {
            wide_dof(&model.joints[j], q_t[j], sc.v[j], sc.a[j], dof);
        }
    }
}

/// One dof's five df64 pairs of a `wide_knots` record at (q, v, a).
fn wide_dof(joint: &crate::model::Joint, q: f64, v: f64, a: f64, dof: &mut [f32]) {
    let x = q - joint.reference;
    let (p0, p1) = match joint.kind {
        crate::model::JointKind::Hinge => {
            let half = (0.5 * x).sin();
            (x.sin(), 2.0 * half * half)
        }
        _ => (x, 0.0),
    };
    let values = [p0, p1, v, a, q - joint.springref];
    for (pair, value) in dof.chunks_exact_mut(2).zip(values) {
        pair.copy_from_slice(&super::kernels::split(value));
    }
}

/// The df64 gradient's knot states: per knot 1..T−1, 6nv `wide_knots` records, (q, v, a) with
/// one coordinate x moved by +d then −d, for x = q_k, v_k, a_k (k-major within q, then v, then
/// a), into `out`; the f64 widths x₊ − x₋ into `steps` ((T−1)·3nv). d = 1e-4 max(1, |q_k|) in
/// q (central differences: truncation ~1e-9 relative, rounding ~1e-10), 1e-3 max(1, |x|) in v
/// and a (tau is quadratic in v and linear in a: central differences are exact there but for
/// rounding).
pub(crate) fn gradient_wide_inputs(
    problem: &Problem,
    layout: &Layout,
    q: &[f64],
    sc: &mut HostScratch,
    out: &mut [f32],
    steps: &mut [f64],
) {
    let model = &*problem.model;
    let (n, h) = (layout.nq, problem.timestep);
    let stride = super::kernels::wide_knot_stride(n);
    let knots = out.chunks_exact_mut(6 * n * stride);
    for ((t, group), widths) in (1..layout.horizon)
        .zip(knots)
        .zip(steps.chunks_exact_mut(3 * n))
    {
        knot_state(q, n, t, h, &mut sc.v, &mut sc.a);
        let q_t = &q[t * n..(t + 1) * n];
        let mut records = group.chunks_exact_mut(stride);
        for (var, width) in widths.iter_mut().enumerate() {
            let (field, k) = (var / n, var % n);
            let base = [q_t[k], sc.v[k], sc.a[k]][field];
            let d = base.abs().max(1.0) * if field == 0 { 1e-4 } else { 1e-3 };
            let (plus, minus) = (base + d, base - d);
            *width = plus - minus;
            for moved in [plus, minus] {
                let rec = records.next().expect("6n records a knot");
                for (j, dof) in rec.chunks_exact_mut(10).enumerate() {
                    let mut x = [q_t[j], sc.v[j], sc.a[j]];
                    if j == k {
                        x[field] = moved;
                    }
                    wide_dof(&model.joints[j], x[0], x[1], x[2], dof);
                }
            }
        }
    }
}

/// Writes the perturbed knot records of the Newton curvature (kernel `knot_curvature`) of one
/// instance into `out` ((T−1)·3nv records): per knot, its record (from `base`, the instance's
/// records of [`knot_inputs`]) with q_k + ε_k (k < nv), q_k − ε_k and v_k + δ_k, where
/// ε_k = 4e-3 max(1, |q_k|) (central differences in f32: truncation ~ε², rounding ~6e-8/ε) and
/// δ_k = max(1, |v_k|) (∂τ/∂v is linear in v, so any δ is exact but for rounding).
pub(crate) fn curvature_inputs(nv: usize, base: &[f32], out: &mut [f32]) {
    let stride = super::kernels::knot_stride(nv);
    for (rec, group) in base
        .chunks_exact(stride)
        .zip(out.chunks_exact_mut(3 * nv * stride))
    {
        for (m, dst) in group.chunks_exact_mut(stride).enumerate() {
            dst.copy_from_slice(rec);
            let k = m % nv;
            match m / nv {
                0 | 1 => {
                    let q = rec[k];
                    let eps = 4e-3 * q.abs().max(1.0);
                    dst[k] = if m < nv { q + eps } else { q - eps };
                }
                _ => {
                    let v = rec[nv + k];
                    dst[nv + k] = v + v.abs().max(1.0);
                }
            }
        }
    }
}

/// Adds the Newton curvature of the dynamics rows to `bands` from kernel `knot_curvature`'s
/// columns (`raw`: per knot 1..T−1, 3nv rows × 2nv columns): the q and (v, v) columns made
/// symmetric and completed as [`crate::eval::cpu`]'s `tau_hessians` does (the (q, v), (q, a)
/// rows from the q columns; a enters linearly), zero for dofs on which tau is affine (slides
/// below no hinge), mapped to the knot window and scattered into the bands.
pub(crate) fn add_curvature(
    problem: &Problem,
    layout: &Layout,
    raw: &[f32],
    bands: &mut Bands,
    sc: &mut HostScratch,
) {
    let n = layout.nq;
    let (w3, width) = (3 * n, 2 * n);
    let h = problem.timestep;
    for t in 1..layout.horizon {
        let cols = &raw[(t - 1) * w3 * width..t * w3 * width];
        let hq = &mut sc.hqva;
        hq.fill(0.0);
        for k in 0..n {
            if sc.ws.translation_only[k] {
                continue;
            }
            for r in 0..w3 {
                hq[r * w3 + k] = cols[r * width + k] as f64;
            }
            for i in 0..n {
                hq[(n + i) * w3 + n + k] = cols[(n + i) * width + n + k] as f64;
            }
        }
        // The (v, v) block made symmetric (f32 columns), then as the CPU completes its own.
        for i in 0..n {
            for c in 0..i {
                let (a, b) = ((n + i) * w3 + n + c, (n + c) * w3 + n + i);
                let m = 0.5 * (hq[a] + hq[b]);
                hq[a] = m;
                hq[b] = m;
            }
        }
        crate::eval::cpu::curvature::complete_qva(hq, n);
        sc.window.fill(0.0);
        crate::eval::cpu::curvature::knot_window(hq, n, h, &mut sc.hqva_p, &mut sc.window);
        crate::eval::bands::scatter_any(n, bands, t - 1, 3, &sc.window, &sc.zeros);
    }
}

/// Copies one instance's bands from the kernels' f32 output (`raw`, layout of
/// [`super::kernels::band_len`]) and adds the terms the kernels leave out: the Newton
/// curvature of the dynamics rows from kernel `knot_curvature` where given ([`add_curvature`]),
/// configuration, velocity and site targets (with their second-order terms then), and the
/// identity rows of pinned knots. Returns [`gradient_noise`].
pub(crate) fn finish_bands(
    problem: &Problem,
    layout: &Layout,
    q: &[f64],
    raw: &[f32],
    curvature: Option<&[f32]>,
    bands: &mut Bands,
    sc: &mut HostScratch,
) -> f64 {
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
    let g_len = bands.gradient.len();
    let (gradient, magnitudes) = raw[d_len + l_len..].split_at(g_len);
    widen(&mut bands.gradient, gradient);
    if let Some(curvature) = curvature {
        add_curvature(problem, layout, curvature, bands, sc);
        // Fresh at every evaluation here: a cache the CPU filled earlier is stale now.
        bands.curvature_valid = false;
    }

    add_residuals(
        problem,
        layout,
        q,
        &mut sc.ws,
        &mut sc.terms,
        Some(bands),
        curvature.is_some(),
    );
    fix_pinned(layout, bands);
    gradient_noise(layout, &bands.gradient, magnitudes, F32_GRADIENT_ROUNDING)
}

/// Replaces the dynamics rows' f32 gradient `g32` (from [`raw_gradient`], already in
/// `bands.gradient`) by the df64 one: Σ_t ∂(s_t·τ_t)/∂(q_{t−1}, q_t, q_{t+1}) with s_t the f64
/// weights of the knot's tau (`forces`), the (q, v, a) derivatives by central differences of the
/// df64 kernel's tau at the states of [`gradient_wide_inputs`] (`moved`, per knot 6nv × nv;
/// `steps` their widths) and the chain rule of the finite differences. Pinned knots keep zero.
#[allow(clippy::too_many_arguments)]
pub(crate) fn df64_gradient(
    problem: &Problem,
    layout: &Layout,
    mult: &Multipliers,
    forces: &[f64],
    moved: &[f64],
    steps: &[f64],
    g32: &[f32],
    bands: &mut Bands,
    sc: &mut HostScratch,
) {
    let n = layout.nq;
    let h = problem.timestep;
    let (ih, ih2) = (1.0 / h, 1.0 / (h * h));
    let g = &mut sc.gradient;
    g.clear();
    g.resize((layout.horizon + 1) * n, 0.0);
    for t in 1..layout.horizon {
        let tau = &forces[(t - 1) * n..t * n];
        knot_weights(problem, layout, mult, t, tau, &mut sc.w, &mut sc.s);
        let states = &moved[(t - 1) * 6 * n * n..t * 6 * n * n];
        let widths = &steps[(t - 1) * 3 * n..t * 3 * n];
        let s_t = &sc.s;
        let dot = |m: usize| -> f64 {
            s_t.iter()
                .zip(&states[m * n..(m + 1) * n])
                .map(|(a, b)| a * b)
                .sum()
        };
        for (var, d) in sc.dx.iter_mut().enumerate() {
            *d = (dot(2 * var) - dot(2 * var + 1)) / widths[var];
        }
        let dx = &sc.dx;
        for k in 0..n {
            let (gq, gv, ga) = (dx[k], dx[n + k], dx[2 * n + k]);
            g[(t - 1) * n + k] += -gv * ih + ga * ih2;
            g[t * n + k] += gq + gv * ih - 2.0 * ga * ih2;
            g[(t + 1) * n + k] += ga * ih2;
        }
    }
    for k in (0..=layout.horizon).filter(|&k| !layout.pinned[k]) {
        for i in k * n..(k + 1) * n {
            bands.gradient[i] += g[i] - g32[i] as f64;
        }
    }
}

/// The relative rounding of the f32 gradient: the derivative blocks' f32 error is ≤ 1e-5 of
/// each block's largest entry on the shipped models (tests/gpu.rs), with the products and sums
/// after them.
pub(crate) const F32_GRADIENT_ROUNDING: f64 = 1e-5;

/// The same for the df64 gradient of [`df64_gradient`]: central differences of s·τ with steps
/// of 1e-4 (q) and 1e-3 (v, a), truncation ~2e-9 and rounding ~1e-10 of the terms.
pub(crate) const DF64_GRADIENT_ROUNDING: f64 = 1e-8;

/// The gradient's part from kernel `assemble_bands` in one instance's output `raw`: the
/// dynamics rows' Jᵀr ((T+1)·nv, f32) and each entry's Σ|terms|.
pub(crate) fn raw_gradient<'a>(layout: &Layout, raw: &'a [f32]) -> (&'a [f32], &'a [f32]) {
    let n = layout.nq;
    let blocks = (2 * layout.pairs - 1) * 4 * n * n;
    let g_len = (layout.horizon + 1) * n;
    raw[blocks..blocks + 2 * g_len].split_at(g_len)
}

/// How much of the gradient rounding may have left uncertain: ‖δg‖ / ‖g‖ over the free knots,
/// with δg_i = `rounding` Σ|terms_i| (`magnitudes`, from kernel `assemble_bands`). Infinite when
/// g = 0.
pub(crate) fn gradient_noise(
    layout: &Layout,
    gradient: &[f64],
    magnitudes: &[f32],
    rounding: f64,
) -> f64 {
    let n = layout.nq;
    let (mut noise, mut norm) = (0.0f64, 0.0f64);
    for k in (0..=layout.horizon).filter(|&k| !layout.pinned[k]) {
        for i in k * n..(k + 1) * n {
            noise += (rounding * magnitudes[i] as f64).powi(2);
            norm += gradient[i] * gradient[i];
        }
    }
    if norm > 0.0 {
        (noise / norm).sqrt()
    } else {
        f64::INFINITY
    }
}
