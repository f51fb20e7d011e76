//! Forward simulation of the collocation discretization: semi-implicit Euler,
//!
//! ```text
//!     v_t     = (q_t ⊖ q_{t−1}) / h
//!     a_t     = M(q_t)⁻¹ (B u_t − bias(q_t, v_t) + passive(q_t, v_t))
//!     v_{t+1} = v_t + h a_t,      q_{t+1} = q_t ⊕ h v_{t+1}
//! ```
//!
//! (⊕ and ⊖ of [`super::configuration`]: plain sums for hinges and slides, MuJoCo's
//! `mj_integratePos` and `mj_differentiatePos` for ball and free joints)
//!
//! for t = 1..T−1 from the given q_0, q_1 and controls u_1..u_{T−1}. This is exactly the inverse of
//! the map of [`crate::problem`]: the inverse dynamics of the simulated trajectory at knot t gives
//! back `B u_t` (and zero on the unactuated rows), so a plan executed open loop on its own model
//! reproduces its configurations up to rounding. `bias − passive` is the inverse dynamics at zero
//! acceleration; M (armature included) is factored by the dense Cholesky of [`crate::linalg`] (nv is small).

use super::configuration::{differentiate, integrate};
use super::kinematics::forward_kinematics;
use super::rnea::{
    add_tendon_armature, add_tendon_forces, composite_inertias, fill_mass_matrix, rnea_passes,
    spring,
};
use super::JointState;
use super::Workspace;
use crate::linalg::dense::{cholesky_in_place, cholesky_solve};
use crate::model::Model;
use rayon::prelude::*;
use std::borrow::Borrow;

/// Why a simulation stopped.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SimulateError {
    /// The initial configurations, the controls or the output `q` ((T + 1) · nq) have the wrong
    /// length.
    #[error("q0, q1 and u have lengths {q0}, {q1} and {u}; expected nq = {nq}, nq and (T−1)·nu = {expected_u}")]
    Size {
        /// Length of `q0`.
        q0: usize,
        /// Length of `q1`.
        q1: usize,
        /// Length of `u`.
        u: usize,
        /// The model's nq (expected for `q0` and `q1`).
        nq: usize,
        /// (T − 1) · nu, expected for `u`.
        expected_u: usize,
    },
    /// The Cholesky factorization of M(q_t) failed.
    #[error("the mass matrix is not positive definite at knot {knot}")]
    NotPositiveDefinite {
        /// t, the knot whose mass matrix failed.
        knot: usize,
    },
    /// The step from knot t gave a NaN or infinite q_{t+1}.
    #[error("the state became non-finite at knot {knot}")]
    NonFinite {
        /// t, the knot whose step failed.
        knot: usize,
    },
    /// The model has a muscle: the open-loop controls here are joint forces `B u`, which a
    /// muscle's state-dependent force is not.
    #[error("actuator '{actuator}' is a muscle; open-loop simulation drives motors only")]
    Muscle {
        /// The muscle's name.
        actuator: String,
    },
}

/// What an open-loop run starts from and is driven by: q_0 and q_1 (nq each), the controls
/// u_1..u_{T−1} ((T−1) × nu row-major), the step h and the horizon T (the run fills knots
/// 0..=T).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OpenLoop<'a> {
    /// q_0, nq.
    pub q0: &'a [f64],
    /// q_1, nq.
    pub q1: &'a [f64],
    /// The controls at knots 1..T−1, (T−1) × nu row-major.
    pub u: &'a [f64],
    /// The step h (s).
    pub h: f64,
    /// T.
    pub horizon: usize,
}

/// Reusable scratch for simulating models of one topology (no allocation per step).
#[derive(Clone, Debug)]
pub struct Simulator {
    ws: Workspace,
    mass: Vec<f64>,
    force: Vec<f64>,
    v: Vec<f64>,
    zero: Vec<f64>,
    actuation: Vec<f64>,
}

impl Simulator {
    /// Scratch for `model` and any model of the same topology.
    pub fn new(model: &Model) -> Self {
        let nv = model.nv();
        Simulator {
            ws: Workspace::new(model),
            mass: vec![0.0; nv * nv],
            force: vec![0.0; nv],
            v: vec![0.0; nv],
            zero: vec![0.0; nv],
            actuation: model.actuation_matrix(),
        }
    }

    fn fits(&self, model: &Model) -> bool {
        self.ws.fits(model)
    }

    /// Simulates `run` into `q` ((T+1) × nq row-major): q_0 and q_1 are copied, then q_2..q_T
    /// follow from the controls with step h. On an error the knots from the failing one on are
    /// NaN.
    ///
    /// # Example
    ///
    /// ```
    /// use dircol::dynamics::simulate::{OpenLoop, Simulator};
    /// use dircol::model::mjcf;
    ///
    /// // A 1 kg point on a vertical slide, pushed up by exactly its weight: it stays put.
    /// let xml = r#"<mujoco><worldbody><body><joint name="z" type="slide" axis="0 0 1"/>
    ///     <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body></worldbody>
    ///     <actuator><motor joint="z"/></actuator></mujoco>"#;
    /// let model = mjcf::parse(xml).unwrap();
    /// let (t, h) = (10, 0.01);
    /// let mut q = vec![0.0; t + 1];
    /// let u = vec![9.81; t - 1];
    /// let run = OpenLoop { q0: &[0.5], q1: &[0.5], u: &u, h, horizon: t };
    /// Simulator::new(&model).run(&model, run, &mut q).unwrap();
    /// assert!(q.iter().all(|z| (z - 0.5).abs() < 1e-12));
    /// ```
    pub fn run(
        &mut self,
        model: &Model,
        run: OpenLoop,
        q: &mut [f64],
    ) -> Result<(), SimulateError> {
        let OpenLoop {
            q0,
            q1,
            u,
            h,
            horizon,
        } = run;
        let (nq, nu) = (model.nq(), model.nu());
        let expected_u = horizon.saturating_sub(1) * nu;
        if q0.len() != nq
            || q1.len() != nq
            || u.len() != expected_u
            || q.len() != (horizon + 1) * nq
        {
            return Err(SimulateError::Size {
                q0: q0.len(),
                q1: q1.len(),
                u: u.len(),
                nq,
                expected_u,
            });
        }
        if let Some(a) = model.actuators.iter().find(|a| a.muscle.is_some()) {
            return Err(SimulateError::Muscle {
                actuator: a.name.clone(),
            });
        }
        if !self.fits(model) {
            *self = Simulator::new(model);
        } else {
            self.actuation = model.actuation_matrix();
        }
        q[..nq].copy_from_slice(q0);
        if horizon >= 1 {
            q[nq..2 * nq].copy_from_slice(q1);
        }
        for t in 1..horizon {
            if let Err(e) = self.step(model, q, t, &u[(t - 1) * nu..t * nu], h) {
                q[(t + 1) * nq..].fill(f64::NAN);
                return Err(e);
            }
        }
        Ok(())
    }

    /// Fills q_{t+1} from q_{t−1}, q_t and u_t.
    fn step(
        &mut self,
        model: &Model,
        q: &mut [f64],
        t: usize,
        u_t: &[f64],
        h: f64,
    ) -> Result<(), SimulateError> {
        let (n, nq) = (model.nv(), model.nq());
        let (past, future) = q.split_at_mut((t + 1) * nq);
        let (q_prev, q_t) = (&past[(t - 1) * nq..t * nq], &past[t * nq..]);
        differentiate(model, q_prev, q_t, h, &mut self.v);
        // bias − passive (the inverse dynamics at a = 0) and M(q_t) from one kinematics pass.
        forward_kinematics(model, &mut self.ws, q_t);
        rnea_passes(model, &mut self.ws, &self.v, None);
        for j in 0..n {
            let joint = &model.joints[self.ws.dof_joint[j]];
            self.force[j] = self.ws.axis[j].dot(self.ws.force[j])
                + joint.damping * self.v[j]
                + spring(joint, q_t, self.ws.dof_qpos[j]);
        }
        add_tendon_forces(
            model,
            &self.ws,
            JointState::new(q_t, &self.v, &self.zero),
            &mut self.force,
        );
        if model.fluid.is_active() {
            super::fluid::add_fluid_forces(model, &self.ws, &model.fluid, &mut self.force);
        }
        let nu = model.nu();
        for (j, force) in self.force.iter_mut().enumerate() {
            let pushed: f64 = (0..nu).map(|k| self.actuation[j * nu + k] * u_t[k]).sum();
            *force = pushed - *force;
        }
        composite_inertias(&mut self.ws);
        fill_mass_matrix(model, &self.ws, &mut self.mass);
        add_tendon_armature(model, &self.ws, &mut self.mass);
        cholesky_in_place(&mut self.mass, n)
            .map_err(|_| SimulateError::NotPositiveDefinite { knot: t })?;
        cholesky_solve(&self.mass, n, &mut self.force);
        for i in 0..n {
            self.v[i] += h * self.force[i];
        }
        let next = &mut future[..nq];
        next.copy_from_slice(q_t);
        integrate(model, next, &self.v, h);
        if next.iter().any(|x| !x.is_finite()) {
            return Err(SimulateError::NonFinite { knot: t });
        }
        Ok(())
    }
}

/// Simulates one model open loop (see [`Simulator::run`]); returns (T+1) × nq configurations.
pub fn simulate(model: &Model, run: OpenLoop) -> Result<Vec<f64>, SimulateError> {
    let mut q = vec![0.0; (run.horizon + 1) * model.nq()];
    Simulator::new(model).run(model, run, &mut q)?;
    Ok(q)
}

/// Simulates the same start and controls on every model (samples of one topology), in parallel.
/// Each result is that model's (T+1) × nq trajectory or why it stopped.
pub fn simulate_batch<M: Borrow<Model> + Sync>(
    models: &[M],
    run: OpenLoop,
) -> Vec<Result<Vec<f64>, SimulateError>> {
    models
        .par_iter()
        .map_init(
            || None::<Simulator>,
            |slot, model| {
                let model = model.borrow();
                let sim = slot.get_or_insert_with(|| Simulator::new(model));
                let mut q = vec![0.0; (run.horizon + 1) * model.nq()];
                sim.run(model, run, &mut q).map(|()| q)
            },
        )
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::random::random_tree;

    #[test]
    fn inverse_dynamics_of_the_simulation_gives_back_the_controls() {
        let model = random_tree(5, 3);
        let (nq, nu, t, h) = (model.nq(), model.nu(), 20, 0.005);
        let q0 = vec![0.1; nq];
        let q1: Vec<f64> = (0..nq).map(|i| 0.1 + 0.001 * i as f64).collect();
        let u: Vec<f64> = (0..(t - 1) * nu).map(|i| (i as f64 * 0.37).sin()).collect();
        let run = OpenLoop {
            q0: &q0,
            q1: &q1,
            u: &u,
            h,
            horizon: t,
        };
        let q = simulate(&model, run).unwrap();
        let mut ws = Workspace::new(&model);
        use crate::dynamics::unchecked::inverse_dynamics;
        let (mut v, mut a, mut tau) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
        for k in 1..t {
            // The finite differences of the transcription (dynamics sits below problem).
            for i in 0..nq {
                let (prev, cur, next) = (q[(k - 1) * nq + i], q[k * nq + i], q[(k + 1) * nq + i]);
                v[i] = (cur - prev) / h;
                a[i] = (next - 2.0 * cur + prev) / (h * h);
            }
            inverse_dynamics(
                &model,
                &mut ws,
                JointState::new(&q[k * nq..(k + 1) * nq], &v, &a),
                &mut tau,
            );
            let mut expected = vec![0.0; nq];
            for (i, act) in model.actuators.iter().enumerate() {
                expected[act.joint().unwrap()] += act.gear * u[(k - 1) * nu + i];
            }
            for j in 0..nq {
                assert!(
                    (tau[j] - expected[j]).abs() < 1e-6 * (1.0 + expected[j].abs()),
                    "knot {k} joint {j}: {} vs {}",
                    tau[j],
                    expected[j]
                );
            }
        }
    }
}
