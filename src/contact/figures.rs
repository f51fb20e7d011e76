//! The figures a contact solution is judged by (the acceptance figures), computed from a
//! [`ContactSolution`] alone, so the CLI's `--check`, the tests and the README agree.

use super::{ContactProblem, ContactSolution};
use crate::dynamics::configuration::differentiate;
use crate::dynamics::kinematics::{forward_kinematics, Workspace};
use crate::model::JointKind;

/// Thresholds: a site "carries" load above `loaded_force`; "inactive" below `inactive_activity`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds {
    /// |f| above which a site carries load (N).
    pub loaded_force: f64,
    /// c below which a site is inactive.
    pub inactive_activity: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            loaded_force: 5.0,
            inactive_activity: 0.1,
        }
    }
}

/// Summary figures of a solution.
#[derive(Clone, Debug, PartialEq)]
pub struct Figures {
    /// x advance of the root body's origin from knot 0 to knot T (m).
    pub advance: f64,
    /// Total mass × |g| (N).
    pub body_weight: f64,
    /// max over knots 1..T−1 of |τ − Bu − Σ Jᵀf| (N, N·m).
    pub max_unexplained: f64,
    /// max |f_k| over (knot, site) with c < 0.1 (N); 0 when there are none.
    pub max_inactive_force: f64,
    /// max |d| over (knot, site) with |f| > 5 N (m).
    pub max_loaded_distance: f64,
    /// max tangential site speed |(ṗ_x, ṗ_y)| over the same loaded (knot, site) pairs (m/s).
    pub max_loaded_slip: f64,
    /// max over sites and knots of max(|f_t| − μ f_z, −f_z) (N), against the exact cone
    /// (f_t = (f_x, f_y)): ≤ 0 inside it.
    pub max_cone_violation: f64,
    /// The largest fraction of the exact cone's friction μ f_z that the inner solve's cone
    /// cannot use (0: planar, exact; `1 − cos(π / N)` for the pyramid of N edges,
    /// [`super::cone::Cone::friction_loss`]).
    pub cone_friction_loss: f64,
    /// Lowest height of the root body's origin over knots 0..=T (m): checked against
    /// `contact.min_root_height` where the file sets it.
    pub min_root_height: f64,
    /// Deepest site below the ground plane over every site and knot, loaded or not (m; 0 when
    /// none penetrates). Reported so an unloaded foot sunk into the floor cannot hide.
    pub max_penetration: f64,
    /// "End at rest": the root body origin's linear speed |p_T − p_{T−1}|/h at the last knot
    /// (m/s).
    pub final_root_speed: f64,
    /// "End at rest": the largest angular speed of a dof at the last knot, from
    /// `(q_T ⊖ q_{T−1})/h` over the hinges and the rotations of ball and free joints (the
    /// walker's torso pitch and every joint, rad/s).
    pub final_max_angular_speed: f64,
    /// Per site, one character per knot 1..T−1: '#' loaded (|f| > 5 N), '.' not.
    pub schedule: Vec<String>,
}

/// The "end at rest" thresholds `misses` applies: root linear speed (m/s) and hinge speed
/// (rad/s) at the last knot.
pub const REST_LINEAR_SPEED: f64 = 0.05;
/// See [`REST_LINEAR_SPEED`].
pub const REST_ANGULAR_SPEED: f64 = 0.1;

impl Figures {
    /// The figures of `sol`, a solution of `cp`, judged by `th`.
    pub fn of(cp: &ContactProblem, sol: &ContactSolution, th: Thresholds) -> Figures {
        let model = &cp.problem.model;
        let (kk, big_t) = (cp.contact.sites.len(), cp.problem.horizon);
        let nq = model.nq();
        let mut ws = Workspace::new(model);
        forward_kinematics(model, &mut ws, &sol.q[..nq]);
        let x0 = ws.body_position(0).x;
        let mut min_root_height = f64::INFINITY;
        for t in 0..=big_t {
            forward_kinematics(model, &mut ws, &sol.q[t * nq..(t + 1) * nq]);
            min_root_height = min_root_height.min(ws.body_position(0).z);
        }
        let advance = ws.body_position(0).x - x0;
        let h = cp.problem.timestep;
        let p_end = ws.body_position(0);
        let (q_prev, q_end) = (
            &sol.q[(big_t - 1) * nq..big_t * nq],
            &sol.q[big_t * nq..(big_t + 1) * nq],
        );
        forward_kinematics(model, &mut ws, q_prev);
        let final_root_speed = (p_end - ws.body_position(0)).length() / h;
        let mut v_end = vec![0.0; model.nv()];
        differentiate(model, q_prev, q_end, h, &mut v_end);
        let dofs = model.dof_addresses();
        let final_max_angular_speed = model
            .joints
            .iter()
            .zip(&dofs)
            .flat_map(|(j, &d)| match j.kind {
                JointKind::Hinge => d..d + 1,
                JointKind::Ball => d..d + 3,
                JointKind::Free => d + 3..d + 6,
                JointKind::Slide => d..d,
            })
            .map(|d| v_end[d].abs())
            .fold(0.0, f64::max);
        let mu = cp.contact.friction;
        let mut f = Figures {
            advance,
            body_weight: model.total_mass() * model.gravity.length(),
            max_unexplained: sol.unexplained.iter().fold(0.0, |m, &u| m.max(u)),
            max_inactive_force: 0.0,
            max_loaded_distance: 0.0,
            max_loaded_slip: 0.0,
            max_cone_violation: f64::NEG_INFINITY,
            cone_friction_loss: super::cone::Cone::new(model, mu, cp.contact.cone_edges)
                .friction_loss(),
            min_root_height,
            max_penetration: sol.distance.iter().fold(0.0, |m, &d| m.max(-d)),
            final_root_speed,
            final_max_angular_speed,
            schedule: vec![String::new(); kk],
        };
        for t in 1..big_t {
            for k in 0..kk {
                let at = ((t - 1) * kk + k) * 3;
                let (fx, fy, fz) = (sol.force[at], sol.force[at + 1], sol.force[at + 2]);
                let tangential = fx.hypot(fy);
                let norm = tangential.hypot(fz);
                let c = sol.activity[t * kk + k];
                if c < th.inactive_activity {
                    f.max_inactive_force = f.max_inactive_force.max(norm);
                }
                let loaded = norm > th.loaded_force;
                if loaded {
                    f.max_loaded_distance =
                        f.max_loaded_distance.max(sol.distance[t * kk + k].abs());
                    f.max_loaded_slip = f.max_loaded_slip.max(sol.slip[t * kk + k]);
                }
                f.max_cone_violation = f.max_cone_violation.max((tangential - mu * fz).max(-fz));
                f.schedule[k].push(if loaded { '#' } else { '.' });
            }
        }
        f
    }

    /// Lines of the targets that these figures miss (empty: all met), "end at rest"
    /// included. `advance` is the required advance and `root_height` the lowest root-body
    /// height allowed, in metres (−∞: no requirement). Every test is written so that a NaN
    /// figure misses (`!(figure <= limit)`), never passes.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn misses(&self, advance: f64, root_height: f64) -> Vec<String> {
        let mut out = Vec::new();
        if !(self.advance >= advance) {
            out.push(format!("advance {:.4} m < {advance} m", self.advance));
        }
        if !(self.min_root_height >= root_height) {
            out.push(format!(
                "the root body's origin drops to {:.4} m (< {root_height} m)",
                self.min_root_height
            ));
        }
        if !(self.max_unexplained <= 0.01 * self.body_weight) {
            out.push(format!(
                "unexplained force {:.3} N > 1% of body weight ({:.3} N)",
                self.max_unexplained,
                0.01 * self.body_weight
            ));
        }
        if !(self.max_inactive_force <= 1.0) {
            out.push(format!(
                "force {:.3} N where c < 0.1 (> 1 N)",
                self.max_inactive_force
            ));
        }
        if !(self.max_loaded_distance <= 0.01) {
            out.push(format!(
                "a loaded site {:.4} m from the ground (> 1 cm)",
                self.max_loaded_distance
            ));
        }
        if !(self.max_loaded_slip < 0.05) {
            out.push(format!(
                "a loaded site slips {:.4} m/s (≥ 5 cm/s)",
                self.max_loaded_slip
            ));
        }
        if !(self.max_cone_violation <= 1e-9) {
            out.push(format!(
                "a force leaves the friction cone by {:.3e} N",
                self.max_cone_violation
            ));
        }
        if !(self.final_root_speed <= REST_LINEAR_SPEED) {
            out.push(format!(
                "not at rest: torso moves {:.4} m/s at the last knot (> {REST_LINEAR_SPEED} m/s)",
                self.final_root_speed
            ));
        }
        if !(self.final_max_angular_speed <= REST_ANGULAR_SPEED) {
            out.push(format!(
                "not at rest: a joint turns {:.4} rad/s at the last knot \
                 (> {REST_ANGULAR_SPEED} rad/s)",
                self.final_max_angular_speed
            ));
        }
        out
    }
}
