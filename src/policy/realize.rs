//! A desired next state turned into controls: the collocation inverse of the lecture's
//! interactive policies. A next-state policy ([`super::Output::NextState`]) outputs the
//! acceleration ā_t = (v̄_{t+1} − v_t)/h that reaches its desired next state
//! (v̄_{t+1} = v_t + h ā_t, q̄_{t+1} = q_t ⊕ h v̄_{t+1}); the controls that realize it under a model
//! are `u* = argmin_u ‖M⁻¹(B u − b) − ā‖²` (exact when the model is fully actuated, least
//! squares in acceleration on the unactuated rows), from the model's linearization in a at the
//! current state, τ(q, v, a) = M a + b.

use super::mlp;
use super::{Output, Policy};
use crate::dynamics::{inverse_dynamics, Workspace};
use crate::linalg::dense::{cholesky_in_place, cholesky_solve};
use crate::model::Model;

/// A model's dynamics at one state, `τ = M a + b`, with M's Cholesky factor.
pub(crate) struct Linearized {
    factor: Vec<f64>,
    b: Vec<f64>,
}

impl Linearized {
    /// The linearization of `tau(a, out)` (τ at the state for acceleration a; false when it
    /// fails) from nv + 1 evaluations (exact: τ is affine in a); `None` when τ fails or M is not
    /// positive definite (a learned estimate early on can be off).
    pub(crate) fn of(nv: usize, mut tau: impl FnMut(&[f64], &mut [f64]) -> bool) -> Option<Self> {
        let (mut e, mut column) = (vec![0.0; nv], vec![0.0; nv]);
        let mut b = vec![0.0; nv];
        let mut factor = vec![0.0; nv * nv]; // column-major
        if !tau(&e, &mut b) {
            return None;
        }
        for i in 0..nv {
            e[i] = 1.0;
            if !tau(&e, &mut column) {
                return None;
            }
            e[i] = 0.0;
            for (r, c) in column.iter().enumerate() {
                factor[i * nv + r] = c - b[r];
            }
        }
        cholesky_in_place(&mut factor, nv).ok()?;
        Some(Linearized { factor, b })
    }

    /// The acceleration `M⁻¹(B u − b)` (`actuation` B, nv × nu row-major) into `a`.
    pub(crate) fn acceleration(&self, actuation: &[f64], u: &[f64], a: &mut [f64]) {
        let (nv, nu) = (self.b.len(), u.len());
        for (r, a) in a.iter_mut().enumerate().take(nv) {
            *a = (0..nu).map(|k| actuation[r * nu + k] * u[k]).sum::<f64>() - self.b[r];
        }
        cholesky_solve(&self.factor, nv, a);
    }

    /// `argmin_u ‖M⁻¹(B u − b) − ā‖²` into `u` (nu long); false when the least-squares system
    /// is singular or the controls are not finite.
    pub(crate) fn realizing_controls(
        &self,
        actuation: &[f64],
        target: &[f64],
        u: &mut [f64],
    ) -> bool {
        let (nv, nu) = (self.b.len(), u.len());
        // G = M⁻¹ B column by column, and r = ā + M⁻¹ b: minimize ‖G u − r‖².
        let mut g = vec![0.0; nv * nu]; // column-major, nv × nu
        for k in 0..nu {
            let column = &mut g[k * nv..(k + 1) * nv];
            for (r, c) in column.iter_mut().enumerate() {
                *c = actuation[r * nu + k];
            }
            cholesky_solve(&self.factor, nv, column);
        }
        let mut r = self.b.clone();
        cholesky_solve(&self.factor, nv, &mut r);
        r.iter_mut().zip(target).for_each(|(r, t)| *r += t);
        let mut normal = vec![0.0; nu * nu];
        for i in 0..nu {
            let gi = &g[i * nv..(i + 1) * nv];
            u[i] = gi.iter().zip(&r).map(|(a, b)| a * b).sum();
            for j in 0..nu {
                normal[j * nu + i] = gi
                    .iter()
                    .zip(&g[j * nv..(j + 1) * nv])
                    .map(|(a, b)| a * b)
                    .sum();
            }
        }
        if cholesky_in_place(&mut normal, nu).is_err() {
            return false;
        }
        cholesky_solve(&normal, nu, u);
        u.iter().all(|x| x.is_finite())
    }
}

/// A known model with its workspace and actuation matrix: what a controller inverts.
pub(crate) struct Known {
    model: Model,
    ws: Workspace,
    /// B, nv × nu row-major.
    pub(crate) actuation: Vec<f64>,
}

impl Known {
    pub(crate) fn new(model: &Model) -> Self {
        Known {
            model: model.clone(),
            ws: Workspace::new(model),
            actuation: model.actuation_matrix(),
        }
    }

    /// The model's linearization at (q, v).
    pub(crate) fn linearize(&mut self, q: &[f64], v: &[f64]) -> Option<Linearized> {
        let Known { model, ws, .. } = self;
        Linearized::of(v.len(), |a, out| {
            inverse_dynamics(model, ws, q, v, a, out).is_ok()
        })
    }

    /// `u = argmin ‖M⁻¹(B u − b) − ā‖²` at (q, v); false when it cannot be solved.
    pub(crate) fn realize(&mut self, q: &[f64], v: &[f64], target: &[f64], u: &mut [f64]) -> bool {
        match self.linearize(q, v) {
            Some(m) => m.realizing_controls(&self.actuation, target, u),
            None => false,
        }
    }

    /// The acceleration `M⁻¹(B u − b)` at (q, v) into `a`; false when M is not positive
    /// definite there.
    pub(crate) fn accelerate(&mut self, q: &[f64], v: &[f64], u: &[f64], a: &mut [f64]) -> bool {
        match self.linearize(q, v) {
            Some(m) => {
                m.acceleration(&self.actuation, u, a);
                a.iter().all(|x| x.is_finite())
            }
            None => false,
        }
    }
}

/// A policy driving one model: the network's controls as they are, or its desired next state
/// realized under the model.
pub(crate) struct Controller<'a> {
    policy: &'a Policy,
    ws: mlp::Workspace,
    x: Vec<f64>,
    out: Vec<f64>,
    known: Option<Known>,
}

impl<'a> Controller<'a> {
    /// `policy` on `model` (the model is used only by a next-state policy).
    pub(crate) fn new(policy: &'a Policy, model: &Model) -> Self {
        Controller {
            policy,
            ws: policy.net.workspace(),
            x: vec![0.0; policy.nq + policy.nv],
            out: vec![0.0; policy.width()],
            known: (policy.output == Output::NextState).then(|| Known::new(model)),
        }
    }

    /// The controls at (q, v) into `u`; false (u set to NaN) when a next state cannot be
    /// realized (the model's mass matrix is singular there).
    pub(crate) fn controls(&mut self, q: &[f64], v: &[f64], u: &mut [f64]) -> bool {
        match &mut self.known {
            None => {
                self.policy.control(q, v, &mut self.x, &mut self.ws, u);
                true
            }
            Some(known) => {
                self.policy
                    .control(q, v, &mut self.x, &mut self.ws, &mut self.out);
                let ok = known.realize(q, v, &self.out, u);
                if !ok {
                    u.fill(f64::NAN);
                }
                ok
            }
        }
    }
}
