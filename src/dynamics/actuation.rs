//! Actuator forces as MuJoCo's `mj_fwdActuation` computes them, for every actuator the loader
//! reads: motors and servos (a fixed gain and an affine bias) and muscles
//! ([`crate::model::muscle`]).
//!
//! ```text
//! L_k      = gear_k · q_j               or gear_k · Σ coef_i q_i   (fixed tendon)
//! force_k  = gain_k(L, dL/dt) · w_k + bias_k(L, dL/dt),   clamped to forcerange
//! qfrc     = Σ_k moment_k · force_k,    moment_k = ∂L_k/∂q
//! ```
//!
//! where w_k is the actuator's activation when it has activation dynamics, else its control
//! (clamped to a limited `ctrlrange`, as MuJoCo does). A muscle whose peak force is `scale /
//! acc0` needs MuJoCo's `actuator_acc0`, ‖M(qpos0)⁻¹ moment_k‖, which [`Actuation::new`]
//! computes once.
//!
//! Trajectory optimization with muscles (`crate::muscle`) evaluates the same law per knot.

use super::checked::length;
use super::kinematics::Workspace;
use super::rnea;
use super::DynamicsError;
use crate::linalg::dense::{cholesky_in_place, cholesky_solve};
use crate::model::{Model, Transmission};

/// The actuators' transmissions and compile-time constants of one model.
#[derive(Clone, Debug, PartialEq)]
pub struct Actuation {
    /// Per actuator, (coordinate, dof, ∂L/∂q) of each joint it spans.
    paths: Vec<Vec<(usize, usize, f64)>>,
    acc0: Vec<f64>,
    nq: usize,
    nv: usize,
}

impl Actuation {
    /// The transmissions of `model`'s actuators and their `acc0` from the mass matrix at the
    /// reference configuration. `Err(SingularMassMatrix)` when that matrix is not positive
    /// definite and an actuator needs acc0.
    pub fn new(model: &Model) -> Result<Self, DynamicsError> {
        let (qpos, dof) = (model.qpos_addresses(), model.dof_addresses());
        let paths: Vec<Vec<(usize, usize, f64)>> = model
            .actuators
            .iter()
            .map(|a| match a.transmission {
                Transmission::Joint(j) => vec![(qpos[j], dof[j], a.gear)],
                Transmission::Tendon(t) => model.tendons[t]
                    .joints
                    .iter()
                    .map(|&(j, coef)| (qpos[j], dof[j], coef * a.gear))
                    .collect(),
            })
            .collect();
        let mut actuation = Actuation {
            paths,
            acc0: vec![0.0; model.nu()],
            nq: model.nq(),
            nv: model.nv(),
        };
        if model.nu() > 0 {
            actuation.acc0 = actuation.compute_acc0(model)?;
        }
        Ok(actuation)
    }

    /// MuJoCo's `actuator_acc0`: per actuator, ‖M(qpos0)⁻¹ moment‖ (the acceleration a unit
    /// force gives at the reference configuration).
    pub fn acc0(&self) -> &[f64] {
        &self.acc0
    }

    fn compute_acc0(&self, model: &Model) -> Result<Vec<f64>, DynamicsError> {
        let n = self.nv;
        let mut ws = Workspace::new(model);
        let mut mass = vec![0.0; n * n];
        rnea::mass_matrix(model, &mut ws, &model.reference_configuration(), &mut mass);
        // Symmetric, so row-major is column-major.
        cholesky_in_place(&mut mass, n).map_err(|_| DynamicsError::SingularMassMatrix)?;
        let mut column = vec![0.0; n];
        Ok((0..self.paths.len())
            .map(|k| {
                self.moment(k, &mut column);
                cholesky_solve(&mass, n, &mut column);
                column.iter().map(|x| x * x).sum::<f64>().sqrt()
            })
            .collect())
    }

    /// Actuator `k`'s moment ∂L/∂q into `out` (nv).
    fn moment(&self, k: usize, out: &mut [f64]) {
        out.fill(0.0);
        for &(_, d, m) in &self.paths[k] {
            out[d] += m;
        }
    }

    /// The actuator moments, nv × nu row-major (MuJoCo's `actuator_moment`, transposed).
    pub fn moments(&self) -> Vec<f64> {
        let nu = self.paths.len();
        let mut out = vec![0.0; self.nv * nu];
        for (k, path) in self.paths.iter().enumerate() {
            for &(_, d, m) in path {
                out[d * nu + k] += m;
            }
        }
        out
    }

    /// Actuator lengths L at `q` and velocities dL/dt at `v` (MuJoCo's `actuator_length` and
    /// `actuator_velocity`), nu each.
    pub fn lengths(
        &self,
        q: &[f64],
        v: &[f64],
        lengths: &mut [f64],
        velocities: &mut [f64],
    ) -> Result<(), DynamicsError> {
        let nu = self.paths.len();
        length("q", q, self.nq)?;
        length("v", v, self.nv)?;
        length("lengths", lengths, nu)?;
        length("velocities", velocities, nu)?;
        for (k, path) in self.paths.iter().enumerate() {
            lengths[k] = path.iter().map(|&(i, _, m)| m * q[i]).sum();
            velocities[k] = path.iter().map(|&(_, d, m)| m * v[d]).sum();
        }
        Ok(())
    }

    /// The scalar actuator forces (MuJoCo's `actuator_force`) at (q, v) for `inputs` (nu):
    /// each actuator's activation when it has activation dynamics, else its control.
    pub fn forces(
        &self,
        model: &Model,
        q: &[f64],
        v: &[f64],
        inputs: &[f64],
        out: &mut [f64],
    ) -> Result<(), DynamicsError> {
        let nu = self.paths.len();
        if model.nu() != nu || model.nv() != self.nv {
            return Err(DynamicsError::Length {
                argument: "model.actuators",
                expected: nu,
                actual: model.nu(),
            });
        }
        length("inputs", inputs, nu)?;
        let mut velocities = vec![0.0; nu];
        self.lengths(q, v, out, &mut velocities)?;
        for (k, a) in model.actuators.iter().enumerate() {
            let w = match (a.activation, a.ctrlrange) {
                (crate::model::Activation::None, Some([lo, hi])) => inputs[k].max(lo).min(hi),
                _ => inputs[k],
            };
            out[k] = a.force(out[k], velocities[k], w, self.acc0[k]);
        }
        Ok(())
    }

    /// The generalized actuator force Σ_k moment_k · force_k (MuJoCo's `qfrc_actuator`,
    /// without the per-joint `actuatorfrcrange` clamp, which the loader refuses), nv.
    pub fn generalized(&self, forces: &[f64], out: &mut [f64]) -> Result<(), DynamicsError> {
        length("forces", forces, self.paths.len())?;
        length("out", out, self.nv)?;
        out.fill(0.0);
        for (path, f) in self.paths.iter().zip(forces) {
            for &(_, d, m) in path {
                out[d] += m * f;
            }
        }
        Ok(())
    }
}
