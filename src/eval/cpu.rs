//! The native evaluator: f64 Rust, one instance per rayon task, analytic Jacobians through the
//! chain rule of the finite differences ([`crate::problem::transcription`]).

// Index loops over rows and columns read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

pub(crate) mod curvature;
mod manifold;
mod passes;

use super::bands::{control_reference, fix_pinned, scatter_any, worst};
use super::terms::{add_residuals, TermScratch};
use super::{Bands, Device, Evaluation, Evaluator, Layout, Multipliers, Request};
use crate::dynamics::lanes::{LaneWorkspace, F4, LANES};
use crate::dynamics::{Derivatives, Workspace};
use crate::problem::transcription::collocation_jacobian_sized;
use crate::problem::{Enforcement, Problem};
use crate::residual::transcription::collocation_jacobian_on_manifold;
use curvature::{knot_window, tau_hessians};
use passes::{derivative_pass, force_pass};
use rayon::prelude::*;

/// Per-thread scratch space.
pub struct Scratch {
    ws: Workspace,
    d: Derivatives,
    tau: Vec<f64>,
    /// ∂tau/∂(q_{t−1}, q_t, q_{t+1}), nv × 3nv row-major.
    dtau: Vec<f64>,
    /// One knot's residual rows, by the row of tau each is a multiple of: Σ coef² and
    /// Σ coef · value per joint ([`push_tau_row`]). `row_linear` starts as `weights` does, but
    /// SQP then moves `weights` to the Lagrangian's λ (the curvature's weights), not the gradient.
    row_square: Vec<f64>,
    row_linear: Vec<f64>,
    /// One column of ∂tau scaled by `row_square` ([`normal_equations`]).
    dtau_tw: Vec<f64>,
    /// The 3nv × 3nv window of JᵀJ and its 3nv gradient.
    hw: Vec<f64>,
    gw: Vec<f64>,
    /// The derivative pass of every knot, four knots at a time ([`derivative_pass`]): at the
    /// knots (T − 1), and for the curvature at q_t + ε_k e_k for each dof k (`d2` and `eps`,
    /// k-major: entry `k (T − 1) + t − 1`) with the exact (v, v) columns (`vv`, n² each, same
    /// order); lane buffers (made at the first bands evaluation) and the lanes' q, v, a.
    lanes: Option<LaneWorkspace>,
    knot_d: Vec<Derivatives>,
    /// tau_t of every knot for a merit-only evaluation ([`force_pass`]).
    knot_tau: Vec<f64>,
    knot_d2: Vec<Derivatives>,
    knot_eps: Vec<f64>,
    knot_vv: Vec<f64>,
    lane_q: Vec<F4>,
    lane_v: Vec<F4>,
    lane_a: Vec<F4>,
    pass_v: Vec<f64>,
    pass_a: Vec<f64>,
    /// Second-order terms: W_j = Σ r ∂r/∂tau_j and the (q, v, a) and knot-window Hessians of
    /// Wᵀtau.
    weights: Vec<f64>,
    /// (q, v, a) Hessians of tau's rows when the bands keep no cache, n × (3n)².
    tensors: Vec<f64>,
    /// Their weighted sum Σ W_j ∇²tau_j (3n × 3n) and its product with the window map P.
    hqva: Vec<f64>,
    hqva_p: Vec<f64>,
    /// When recording ([`Scratch::recording_forces`]): tau_t of every knot of the last
    /// evaluation, (T−1) × nv row-major.
    forces: Option<Vec<f64>>,
    /// Buffers of the residual-trait terms.
    terms: TermScratch,
    /// Models with ball or free joints ([`manifold`]): v_{t+1}, the first dof of each rotation
    /// group, and the difference blocks of every knot pair (s − 1 major) and of one pair.
    next_v: Vec<f64>,
    on_manifold: bool,
    /// Whether the four-knot lanes model this model's forces (no fluid, no passive tendon):
    /// [`manifold`] then runs its passes four knots at a time.
    lanes_fit: bool,
    groups: Vec<usize>,
    diff: Vec<[glam::DMat3; 2]>,
    diff_knot: Vec<[glam::DMat3; 2]>,
    /// [`manifold::add_curvature`]'s buffers: the retracted window, the direction, the pass
    /// there, its difference blocks and Jacobian, Wᵀ dtau at the window, the window Hessian.
    curv_q: Vec<f64>,
    curv_e: Vec<f64>,
    curv_d: Vec<Derivatives>,
    curv_blocks: Vec<[glam::DMat3; 2]>,
    curv_dtau: Vec<f64>,
    curv_g0: Vec<f64>,
    curv_h: Vec<f64>,
}

impl Scratch {
    /// Buffers sized for `problem`, not recording forces.
    pub fn new(problem: &Problem) -> Self {
        let nv = problem.model.nv();
        Scratch {
            ws: Workspace::new(&problem.model),
            d: Derivatives::new(nv),
            tau: vec![0.0; nv],
            dtau: vec![0.0; nv * 3 * nv],
            row_square: vec![0.0; nv],
            row_linear: vec![0.0; nv],
            dtau_tw: vec![0.0; nv],
            hw: vec![0.0; 9 * nv * nv],
            gw: vec![0.0; 3 * nv],
            lanes: None,
            knot_d: Vec::new(),
            knot_tau: Vec::new(),
            knot_d2: Vec::new(),
            knot_eps: Vec::new(),
            knot_vv: Vec::new(),
            lane_q: vec![F4::ZERO; problem.model.nq()],
            lane_v: vec![F4::ZERO; nv],
            lane_a: vec![F4::ZERO; nv],
            pass_v: vec![0.0; nv],
            pass_a: vec![0.0; nv],
            weights: vec![0.0; nv],
            tensors: vec![0.0; 9 * nv * nv * nv],
            hqva: vec![0.0; 9 * nv * nv],
            hqva_p: vec![0.0; 9 * nv * nv],
            forces: None,
            terms: TermScratch::default(),
            next_v: vec![0.0; nv],
            on_manifold: needs_manifold(&problem.model),
            lanes_fit: lanes_fit(&problem.model),
            groups: crate::dynamics::configuration::rotation_groups(&problem.model),
            diff: Vec::new(),
            diff_knot: Vec::new(),
            curv_q: Vec::new(),
            curv_e: Vec::new(),
            curv_d: vec![Derivatives::new(nv); LANES],
            curv_blocks: Vec::new(),
            curv_dtau: vec![0.0; nv * 3 * nv],
            curv_g0: Vec::new(),
            curv_h: Vec::new(),
        }
    }

    /// Scratch whose evaluations also keep the generalized forces tau_t of every knot (read
    /// them with [`Scratch::forces`]): a report needs them with the cost, and this saves a
    /// second pass of inverse dynamics.
    pub fn recording_forces(problem: &Problem) -> Self {
        Scratch {
            forces: Some(vec![0.0; (problem.horizon - 1) * problem.model.nv()]),
            ..Scratch::new(problem)
        }
    }

    /// tau_t at knots 1..T−1 of the last evaluation, (T−1) × nv row-major, if recording.
    pub fn forces(&self) -> Option<&[f64]> {
        self.forces.as_deref()
    }
}

/// Accumulates a residual row `value` with Jacobian `coef * dtau[j, :]`. Every row of a knot is
/// a multiple of a row of ∂tau, so only Σ coef² and Σ coef · value per joint are kept
/// ([`normal_equations`]).
#[inline(always)]
fn push_tau_row(s: &mut Scratch, value: f64, coef: f64, j: usize) {
    s.weights[j] += value * coef;
    s.row_linear[j] += value * coef;
    s.row_square[j] += coef * coef;
}

/// `hw = JᵀJ = ∂tauᵀ diag(Σ coef²) ∂tau` (lower triangle; the strict upper triangle is zeroed
/// for the curvature, which adds to whole rows) and `gw = Jᵀr = ∂tauᵀ (Σ coef · value)` for the
/// rows [`push_tau_row`] gathered. Row a of hw is `Σ_j (coef²_j ∂tau_ja) ∂tau_j`, four columns
/// at a time in independent accumulators over the contiguous rows of ∂tau (the row-by-row
/// update it replaces read and wrote every entry once per row, and took 12% of the arm7 batch).
#[inline(always)]
fn normal_equations(s: &mut Scratch, n: usize) {
    let width = 3 * n;
    let dtau = &s.dtau[..n * width];
    for a in 0..width {
        let mut g = 0.0;
        for j in 0..n {
            let x = dtau[j * width + a];
            s.dtau_tw[j] = s.row_square[j] * x;
            g += s.row_linear[j] * x;
        }
        s.gw[a] = g;
        let scaled = &s.dtau_tw[..n];
        let hrow = &mut s.hw[a * width..(a + 1) * width];
        let mut b = 0;
        while b <= a {
            if b + 4 <= width {
                let mut acc = [0.0; 4];
                for (j, &w) in scaled.iter().enumerate() {
                    let d = &dtau[j * width + b..j * width + b + 4];
                    for k in 0..4 {
                        acc[k] += w * d[k];
                    }
                }
                hrow[b..b + 4].copy_from_slice(&acc);
                b += 4;
            } else {
                hrow[b] = scaled
                    .iter()
                    .enumerate()
                    .map(|(j, &w)| w * dtau[j * width + b])
                    .sum();
                b += 1;
            }
        }
        hrow[a + 1..].fill(0.0);
    }
}

/// Evaluates one instance: merit, cost, constraints and (when `bands` is given) the bands;
/// `out.device` becomes [`Device::Cpu`].
#[allow(clippy::too_many_arguments)]
pub fn evaluate_instance(
    problem: &Problem,
    layout: &Layout,
    q: &[f64],
    mult: &Multipliers,
    bands: Option<&mut Bands>,
    second_order: bool,
    out: &mut Evaluation,
    s: &mut Scratch,
) {
    out.device = Device::Cpu;
    // Small models get a copy compiled for their size (the per-knot loops unroll; a cart-pole
    // evaluation spent more on loop control than on arithmetic with run-time sizes).
    let args = (problem, layout, q, mult, bands, second_order, out, s, None);
    dispatch_sized(layout.nq, args)
}

/// The merit-only [`evaluate_instance`] with tau_t of every knot 1..T−1 given ((T−1) × nv
/// row-major, e.g. from the GPU's df64 kernel) in place of the evaluation's own inverse
/// dynamics; `out.device` becomes [`Device::Cpu`] (the caller says where `forces` came from).
/// Models with ball or free joints or non-lane forces are not taken (they need their own pass).
#[allow(clippy::too_many_arguments)]
pub(crate) fn evaluate_merit_from_forces(
    problem: &Problem,
    layout: &Layout,
    q: &[f64],
    mult: &Multipliers,
    forces: &[f64],
    out: &mut Evaluation,
    s: &mut Scratch,
) {
    debug_assert!(
        !s.on_manifold,
        "merits from given forces need a scalar model"
    );
    debug_assert_eq!(forces.len(), (layout.horizon - 1) * layout.nq);
    out.device = Device::Cpu;
    let args = (problem, layout, q, mult, None, false, out, s, Some(forces));
    dispatch_sized(layout.nq, args)
}

fn dispatch_sized(nq: usize, args: EvaluateArgs<'_, '_>) {
    match nq {
        1 => evaluate_sized::<1>(args),
        2 => evaluate_sized::<2>(args),
        3 => evaluate_sized::<3>(args),
        4 => evaluate_sized::<4>(args),
        n => evaluate_with(n, args),
    }
}

type EvaluateArgs<'a, 'b> = (
    &'a Problem,
    &'a Layout,
    &'a [f64],
    &'a Multipliers,
    Option<&'b mut Bands>,
    bool,
    &'b mut Evaluation,
    &'b mut Scratch,
    Option<&'a [f64]>,
);

fn evaluate_sized<const N: usize>(args: EvaluateArgs<'_, '_>) {
    evaluate_with(N, args)
}

/// [`evaluate_instance`] for `n = layout.nq` (a constant in the sized copies).
#[inline(always)]
fn evaluate_with(n: usize, args: EvaluateArgs<'_, '_>) {
    let (problem, layout, q, mult, mut bands, second_order, out, s, given_forces) = args;
    let model = &*problem.model;
    // Ball and free joints, fluid forces and tendon forces: see `manifold`.
    let on_manifold = s.on_manifold;
    let (h, t_max) = (problem.timestep, layout.horizon);
    let width = 3 * n;
    let rho = mult.rho;
    let per_knot = layout.constraints_per_knot();
    out.constraints.resize(layout.constraint_count(), 0.0);
    let (mut merit, mut cost, mut violation, mut penalty) = (0.0, 0.0, 0.0f64, 0.0);
    let n_eq = if layout.hard_dynamics {
        layout.unactuated.len()
    } else {
        0
    };
    let record_jacobian = mult.sqp && bands.is_some();
    if record_jacobian {
        out.constraint_jacobian
            .resize((t_max - 1) * n_eq * width, 0.0);
    }
    if let Some(b) = bands.as_deref_mut() {
        b.hessian.set_zero();
        b.gradient.fill(0.0);
    }
    let bounds = problem.control_bounds.as_ref();
    // Curvature is computed at this evaluation unless a cache serves it.
    let fresh_curvature = second_order
        && !on_manifold
        && bands
            .as_deref()
            .is_some_and(|b| b.curvature.is_empty() || b.refresh_curvature || !b.curvature_valid);
    match (bands.is_some(), on_manifold) {
        (true, false) => derivative_pass(n, model, q, h, t_max, fresh_curvature, s),
        (false, false) => match given_forces {
            Some(forces) => {
                s.knot_tau.clear();
                s.knot_tau.extend_from_slice(forces);
            }
            None => force_pass(n, model, q, h, t_max, s),
        },
        (true, true) => manifold::derivative_pass(model, q, h, t_max, s),
        (false, true) => manifold::force_pass(model, q, h, t_max, s),
    }
    for t in 1..t_max {
        if bands.is_some() {
            // This knot's derivatives (the pass's slot gets the old ones: it is refilled at
            // every evaluation).
            std::mem::swap(&mut s.d, &mut s.knot_d[t - 1]);
            s.tau.copy_from_slice(&s.d.tau);
            if on_manifold {
                let g = s.groups.len();
                collocation_jacobian_on_manifold(
                    &s.d,
                    h,
                    &s.groups,
                    &s.diff[(t - 1) * g..t * g],
                    &s.diff[t * g..(t + 1) * g],
                    width,
                    &mut s.dtau,
                );
            } else {
                collocation_jacobian_sized(n, &s.d, h, width, &mut s.dtau);
            }
        } else {
            s.tau[..n].copy_from_slice(&s.knot_tau[(t - 1) * n..t * n]);
        }
        if let Some(forces) = s.forces.as_mut() {
            forces[(t - 1) * n..t * n].copy_from_slice(&s.tau[..n]);
        }
        s.weights[..n].fill(0.0);
        s.row_square[..n].fill(0.0);
        s.row_linear[..n].fill(0.0);
        // Effort: sqrt(h R_k) u_k with u_k = tau_j / gear_k.
        for k in 0..layout.nu {
            let j = layout.actuated_joint[k];
            let coef = (h * problem.effort[k]).sqrt() / layout.gear[k];
            let r = coef * (s.tau[j] - layout.gear[k] * control_reference(problem, t, k));
            cost += r * r;
            merit += r * r;
            if bands.is_some() {
                push_tau_row(s, r, coef, j);
            }
        }
        let c_knot = &mut out.constraints[(t - 1) * per_knot..t * per_knot];
        let l_knot = &mult.lambda[(t - 1) * per_knot..t * per_knot];
        let mut c_row = 0;
        // Unactuated dynamics rows.
        for &j in &layout.unactuated {
            let c = s.tau[j];
            match problem.dynamics {
                Enforcement::Hard => {
                    let lambda = l_knot[c_row];
                    c_knot[c_row] = c;
                    c_row += 1;
                    violation = worst(violation, c.abs());
                    let shifted = c + lambda / rho;
                    merit += rho * shifted * shifted - lambda * lambda / rho;
                    penalty += rho * c * c + 2.0 * lambda * c;
                    if bands.is_some() {
                        push_tau_row(s, rho.sqrt() * shifted, rho.sqrt(), j);
                    }
                    if record_jacobian {
                        // Lagrangian curvature: λ ∇²c rather than (λ + ρ c) ∇²c.
                        s.weights[j] -= rho * c;
                        let row = ((t - 1) * n_eq + c_row - 1) * width;
                        out.constraint_jacobian[row..row + width]
                            .copy_from_slice(&s.dtau[j * width..(j + 1) * width]);
                    }
                }
                Enforcement::Soft(w) => {
                    let r = w.sqrt() * c;
                    cost += r * r;
                    merit += r * r;
                    if bands.is_some() {
                        push_tau_row(s, r, w.sqrt(), j);
                    }
                }
            }
        }
        // Control bounds: upper u − hi ≤ 0, lower lo − u ≤ 0.
        if let Some(b) = bounds.filter(|b| mult.bounds_active || b.enforcement != Enforcement::Hard)
        {
            for k in 0..layout.nu {
                let j = layout.actuated_joint[k];
                let u = s.tau[j] / layout.gear[k];
                for (side, sign, limit) in [(0, 1.0, b.upper[k]), (1, -1.0, b.lower[k])] {
                    let g = if limit.is_finite() {
                        sign * (u - limit)
                    } else {
                        f64::NEG_INFINITY
                    };
                    let coef = sign / layout.gear[k];
                    match b.enforcement {
                        Enforcement::Hard => {
                            let idx = c_row + 2 * k + side;
                            let lambda = l_knot[idx];
                            c_knot[idx] = if g.is_finite() { g } else { -1e300 };
                            if g.is_nan() {
                                // u is NaN: the violation is unknown, not zero.
                                violation = f64::NAN;
                            } else if g.is_finite() {
                                violation = worst(violation, g);
                                let shifted = (g + lambda / rho).max(0.0);
                                merit += rho * shifted * shifted - lambda * lambda / rho;
                                if shifted > 0.0 && bands.is_some() {
                                    push_tau_row(s, rho.sqrt() * shifted, rho.sqrt() * coef, j);
                                }
                            }
                        }
                        Enforcement::Soft(w) => {
                            if g > 0.0 {
                                let r = w.sqrt() * g;
                                cost += r * r;
                                merit += r * r;
                                if bands.is_some() {
                                    push_tau_row(s, r, w.sqrt() * coef, j);
                                }
                            }
                        }
                    }
                }
            }
        }
        if let Some(b) = bands.as_deref_mut() {
            normal_equations(s, n);
            if second_order && on_manifold {
                manifold::add_curvature(model, q, t, h, s);
            } else if second_order {
                let block = width * width;
                let cached = !b.curvature.is_empty();
                let mut fresh = std::mem::take(&mut s.tensors);
                let slot = if cached {
                    &mut b.curvature[(t - 1) * n * block..t * n * block]
                } else {
                    &mut fresh[..]
                };
                if fresh_curvature {
                    tau_hessians(n, s, t, slot);
                }
                // Σ_j W_j ∇²tau_j, the first term setting the sum (no fill first).
                let mut empty = true;
                for (j, &w) in s.weights.iter().enumerate() {
                    if w != 0.0 {
                        let tensor = &slot[j * block..(j + 1) * block];
                        let sum = s.hqva[..block].iter_mut().zip(tensor);
                        if empty {
                            sum.for_each(|(hw, c)| *hw = w * c);
                        } else {
                            sum.for_each(|(hw, c)| *hw += w * c);
                        }
                        empty = false;
                    }
                }
                if empty {
                    s.hqva[..block].fill(0.0);
                }
                knot_window(&s.hqva, n, h, &mut s.hqva_p, &mut s.hw);
                s.tensors = fresh;
            }
            scatter_any(n, b, t - 1, 3, &s.hw, &s.gw);
        }
    }

    // Targets and the problem's own residuals, through the residual trait.
    let terms = add_residuals(
        problem,
        layout,
        q,
        &mut s.ws,
        &mut s.terms,
        bands.as_deref_mut(),
        second_order,
    );
    cost += terms;
    merit += terms;

    if let Some(b) = bands {
        if second_order && !b.curvature.is_empty() {
            b.curvature_valid = true;
            b.refresh_curvature = false;
        }
        fix_pinned(layout, b);
    }
    out.merit = merit;
    out.cost = cost;
    out.violation = violation;
    out.penalty = penalty;
}

/// Whether `model` needs the evaluation of [`manifold`]: ball or free joints (the manifold),
/// or forces that the lanes do not model (which [`manifold`] then evaluates knot by knot).
fn needs_manifold(model: &crate::model::Model) -> bool {
    !model.is_scalar() || !lanes_fit(model)
}

/// Whether the four-knot lanes model every force of `model`: no fluid forces and no tendon
/// with a spring, damper or armature.
fn lanes_fit(model: &crate::model::Model) -> bool {
    !model.fluid.is_active()
        && !model
            .tendons
            .iter()
            .any(|t| t.stiffness != 0.0 || t.damping != 0.0 || t.armature != 0.0)
}

/// The native evaluator: every request on the rayon pool, one scratch per task.
#[derive(Clone, Copy, Debug, Default)]
pub struct CpuEvaluator;

impl Evaluator for CpuEvaluator {
    fn describe(&self) -> String {
        format!("cpu (native f64, {} threads)", rayon::current_num_threads())
    }

    fn supports_sqp(&self) -> bool {
        true
    }

    /// Bands cost about three merit evaluations here (derivatives against RNEA alone), and with
    /// the SQP filter nearly every step is accepted.
    fn speculative_bands(&self) -> bool {
        true
    }

    fn evaluate(&self, requests: &mut [Request<'_>]) {
        requests.par_iter_mut().for_each(|req| {
            SCRATCH.with(|cell| {
                let mut slot = cell.borrow_mut();
                // The scratch serves every problem of the same shape and tree.
                let model = &req.problem.model;
                let fits = slot.as_ref().is_some_and(|s| {
                    s.tau.len() == model.nv()
                        && s.groups.len()
                            == crate::dynamics::configuration::rotation_groups(model).len()
                        && s.on_manifold == needs_manifold(model)
                        && s.lanes_fit == lanes_fit(model)
                        && s.ws.fits(model)
                });
                if !fits {
                    *slot = Some(Scratch::new(req.problem));
                }
                let scratch = slot.as_mut().expect("scratch was just made");
                evaluate_instance(
                    req.problem,
                    req.layout,
                    req.q,
                    req.multipliers,
                    req.bands.as_deref_mut(),
                    req.second_order,
                    req.out,
                    scratch,
                );
            })
        });
    }
}

thread_local! {
    /// Each worker thread's scratch, kept between calls: rayon's `for_each_init` makes one per
    /// split job (hundreds per solve of a batch), and with the lane buffers and per-knot
    /// derivative storage that cost 2% of a swing-up batch.
    static SCRATCH: std::cell::RefCell<Option<Scratch>> = const { std::cell::RefCell::new(None) };
}
