//! The transcription: velocities and accelerations of a knot from finite differences of its
//! neighbours, and the collocation Jacobian of the inverse dynamics through them.
//!
//! For knot t (1 ≤ t ≤ T−1) and step h:
//!
//! ```text
//!     v_t = (q_t − q_{t−1}) / h
//!     a_t = (q_{t+1} − 2 q_t + q_{t−1}) / h²
//! ```
//!
//! so by the chain rule of tau_t = ID(q_t, v_t, a_t)
//!
//! ```text
//!     ∂tau_t/∂q_{t−1} = −Dv/h + M/h²
//!     ∂tau_t/∂q_t     =  Dq + Dv/h − 2M/h²
//!     ∂tau_t/∂q_{t+1} =  M/h²
//! ```
//!
//! with Dq = ∂tau/∂q, Dv = ∂tau/∂v and M = ∂tau/∂a at (q_t, v_t, a_t). Every evaluator (CPU,
//! GPU host, contacts, ensembles, policy gains) builds its dynamics rows on these two functions.

pub(crate) use crate::residual::transcription::{
    collocation_jacobian, collocation_jacobian_sized, knot_state, knot_state_on_manifold,
};

use super::{invalid, Problem, ProblemError};
use crate::dynamics::unchecked::inverse_dynamics;
use crate::dynamics::JointState;
use crate::dynamics::Workspace;

/// Generalized forces tau_t at knots 1..T-1, (T−1) × nv row-major, of the trajectory `q`
/// ((T+1) × nq row-major). An invalid problem or a `q` of another length is an `Err`.
pub fn knot_forces(problem: &Problem, q: &[f64]) -> Result<Vec<f64>, ProblemError> {
    problem.validate()?;
    let (nq, nv) = (problem.model.nq(), problem.model.nv());
    let t_max = problem.horizon;
    if q.len() != (t_max + 1) * nq {
        return Err(invalid(
            "q",
            format!(
                "has {} numbers, expected (T+1)·nq = {}",
                q.len(),
                (t_max + 1) * nq
            ),
        ));
    }
    let mut ws = Workspace::new(&problem.model);
    let (mut v, mut a, mut next) = (vec![0.0; nv], vec![0.0; nv], vec![0.0; nv]);
    let mut tau = vec![0.0; (t_max - 1) * nv];
    let scalar = problem.model.is_scalar();
    for t in 1..t_max {
        if scalar {
            knot_state(q, nv, t, problem.timestep, &mut v, &mut a);
        } else {
            let h = problem.timestep;
            knot_state_on_manifold(&problem.model, q, t, h, &mut v, &mut a, &mut next);
        }
        let q_t = &q[t * nq..(t + 1) * nq];
        inverse_dynamics(
            &problem.model,
            &mut ws,
            JointState::new(q_t, &v, &a),
            &mut tau[(t - 1) * nv..t * nv],
        );
    }
    Ok(tau)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::simulate::OpenLoop;
    use crate::model::random::random_tree;
    use std::sync::Arc;

    #[test]
    fn knot_forces_check_their_input_and_invert_the_simulation() {
        let model = Arc::new(random_tree(3, 2));
        let (nq, nu, t, h) = (model.nq(), model.nu(), 8, 0.01);
        let u: Vec<f64> = (0..(t - 1) * nu).map(|i| (i as f64).cos()).collect();
        let start = vec![0.2; nq];
        let run = OpenLoop {
            q0: &start,
            q1: &start,
            u: &u,
            h,
            horizon: t,
        };
        let q = crate::dynamics::simulate::simulate(&model, run).unwrap();
        let problem = Problem::new(model.clone(), t).with_timestep(h);
        let tau = knot_forces(&problem, &q).unwrap();
        for k in 1..t {
            for (i, act) in model.actuators.iter().enumerate() {
                let want = act.gear * u[(k - 1) * nu + i];
                assert!(
                    (tau[(k - 1) * nq + act.joint().unwrap()] - want).abs() < 1e-6,
                    "knot {k}"
                );
            }
        }
        let e = knot_forces(&problem, &q[..q.len() - 1]).unwrap_err();
        assert!(e.to_string().starts_with("q: has"), "{e}");
        assert!(knot_forces(&Problem::new(model, 1), &q).is_err());
    }
}
