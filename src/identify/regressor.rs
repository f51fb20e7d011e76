//! The inertial-parameter regressor `τ_rigid = Y(q, v, a) π` and the map between a model's
//! inertials and its parameter vector π.
//!
//! Per body b with pose (R, p) in the world, a parameter vector in the body frame, about the
//! body frame's origin, maps linearly to the body's world spatial inertia about the world
//! origin (the [`Inertia`] the RNEA uses):
//!
//! ```text
//!     mass  = m
//!     h     = m p + R h_b
//!     rot   = R I_b Rᵀ + m (|p|² 1 − p pᵀ) + 2 (p · R h_b) 1 − p (R h_b)ᵀ − (R h_b) pᵀ
//! ```
//!
//! and the body's force `f = I a + v ×* I v` is linear in the spatial inertia. So column k of
//! body b's ten columns is `S_j · f(e_k)` on every dof j that supports the body (the body's dof
//! and its ancestors), with v and a the body's spatial velocity and acceleration from the RNEA
//! forward pass (gravity entering as the root's acceleration, as in [`crate::dynamics`]).

use super::IdentifyError;
use crate::dynamics::spatial::{outer, Force, Inertia};
use crate::dynamics::{inverse_dynamics, Workspace};
use crate::model::{inertia, Model};
use glam::{DMat3, DVec3};

/// Parameters per body: `[m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`, the inertia
/// about the body frame's origin in the body frame (Pinocchio's `Inertia::toDynamicParameters`
/// order).
pub const PER_BODY: usize = 10;

/// The names of a body's ten parameters, in [`PER_BODY`] order.
pub const PARAMETER_NAMES: [&str; PER_BODY] = [
    "m", "mcx", "mcy", "mcz", "ixx", "ixy", "iyy", "ixz", "iyz", "izz",
];

/// The (row, column) entries of the inertia matrix that parameters 4..10 stand for.
const INERTIA_ENTRIES: [(usize, usize); 6] = [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)];

/// The model's parameter vector π (length `10 × bodies`): per body its mass, first moment
/// `m c` and rotational inertia about the body frame's origin, in [`PER_BODY`] order.
pub fn parameters(model: &Model) -> Vec<f64> {
    let mut pi = Vec::with_capacity(PER_BODY * model.bodies.len());
    for body in &model.bodies {
        let about_origin = Inertia::from_com(body.mass, body.com, body.inertia);
        let h = about_origin.h;
        pi.extend([body.mass, h.x, h.y, h.z]);
        pi.extend(INERTIA_ENTRIES.map(|(r, c)| about_origin.rot.col(c)[r]));
    }
    pi
}

/// `model` with its inertials replaced by those of the parameter vector `pi` ([`parameters`]'
/// layout). Fails unless every body's parameters are physically consistent: a positive mass
/// and a rotational inertia about the centre of mass whose principal moments are ≥ 0 and obey
/// the triangle inequality (to a relative 1e-9), or all ten are zero (a massless body).
pub fn with_parameters(model: &Model, pi: &[f64]) -> Result<Model, IdentifyError> {
    let expected = PER_BODY * model.bodies.len();
    if pi.len() != expected {
        return Err(IdentifyError::Length {
            argument: "parameters",
            expected,
            actual: pi.len(),
        });
    }
    let mut out = model.clone();
    for (body, p) in out.bodies.iter_mut().zip(pi.chunks_exact(PER_BODY)) {
        let (mass, com, inertia) = inertial(&body.name, p)?;
        body.mass = mass;
        body.com = com;
        body.inertia = inertia;
    }
    Ok(out)
}

/// One body's mass, centre of mass and rotational inertia about the centre of mass (body frame)
/// from its ten parameters, when they are physically consistent (see [`with_parameters`]);
/// `body` names it in the error.
pub fn inertial(body: &str, p: &[f64]) -> Result<(f64, DVec3, DMat3), IdentifyError> {
    if p.len() != PER_BODY {
        return Err(IdentifyError::Length {
            argument: "parameters",
            expected: PER_BODY,
            actual: p.len(),
        });
    }
    if let Some(bad) = p.iter().find(|x| !x.is_finite()) {
        return Err(inconsistent(body, format!("a parameter is {bad}")));
    }
    if p.iter().all(|&x| x == 0.0) {
        return Ok((0.0, DVec3::ZERO, DMat3::ZERO));
    }
    let mass = p[0];
    if mass <= 0.0 {
        return Err(inconsistent(
            body,
            format!("the mass is {mass}, not positive"),
        ));
    }
    let com = DVec3::new(p[1], p[2], p[3]) / mass;
    let shift = DMat3::from_diagonal(DVec3::splat(com.length_squared())) - outer(com, com);
    let inertia = symmetric(&p[4..]) - shift * mass;
    // Principal moments ≥ 0 obeying A + B ≥ C: what a real mass distribution has.
    let principal = inertia::symmetric_eigenvalues(&inertia);
    if let Some(defect) = inertia::defect(principal, inertia::ROUNDING) {
        let reason = format!("the inertia about the centre of mass: {defect}");
        return Err(inconsistent(body, reason));
    }
    Ok((mass, com, inertia))
}

fn inconsistent(body: &str, reason: String) -> IdentifyError {
    IdentifyError::NotPhysical {
        body: body.to_string(),
        reason,
    }
}

/// The symmetric matrix of the six entries `[xx, xy, yy, xz, yz, zz]`.
fn symmetric(e: &[f64]) -> DMat3 {
    let mut m = [[0.0; 3]; 3];
    for (&(r, c), &x) in INERTIA_ENTRIES.iter().zip(e) {
        m[c][r] = x;
        m[r][c] = x;
    }
    DMat3::from_cols_array_2d(&m)
}

/// The regressor of one model, evaluated state by state: after [`Regressor::at`], [`Regressor::y`]
/// holds Y (nv × 10·bodies, row-major) and [`Regressor::tau`] the model's inverse dynamics, so
/// that `tau − Y π_model` is the part of τ that does not depend on the inertial parameters
/// (armature, damping, springs, tendons).
pub struct Regressor {
    model: Model,
    ws: Workspace,
    parameters: Vec<f64>,
    tau: Vec<f64>,
    y: Vec<f64>,
}

impl Regressor {
    /// The regressor of `model`. Fails for a model with a fluid medium (whose forces depend on
    /// the inertias nonlinearly).
    pub fn new(model: &Model) -> Result<Self, IdentifyError> {
        if model.fluid.is_active() {
            return Err(IdentifyError::Fluid);
        }
        let (nv, columns) = (model.nv(), PER_BODY * model.bodies.len());
        Ok(Regressor {
            model: model.clone(),
            ws: Workspace::new(model),
            parameters: parameters(model),
            tau: vec![0.0; nv],
            y: vec![0.0; nv * columns],
        })
    }

    /// The model (tree, passive terms, and the parameters [`Regressor::parameters`]).
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The model's parameter vector π ([`parameters`]).
    pub fn parameters(&self) -> &[f64] {
        &self.parameters
    }

    /// Y after [`Regressor::at`]: nv rows of 10·bodies, row-major.
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    /// The model's τ after [`Regressor::at`].
    pub fn tau(&self) -> &[f64] {
        &self.tau
    }

    /// Evaluates Y and τ at (q, v, a) (lengths nq, nv, nv; checked).
    pub fn at(&mut self, q: &[f64], v: &[f64], a: &[f64]) -> Result<(), IdentifyError> {
        let (model, ws, y) = (&self.model, &mut self.ws, &mut self.y);
        // The checked call sizes q, v and a, and leaves the forward pass in the workspace.
        inverse_dynamics(model, ws, q, v, a, &mut self.tau)?;
        let columns = self.parameters.len();
        y.fill(0.0);
        for b in 0..model.bodies.len() {
            let Some(dof) = ws.body_dof[b] else {
                continue; // welded to the world: no force reaches a dof
            };
            let (vel, acc) = (ws.vel[dof], ws.acc[dof]);
            for (k, inertia) in unit_inertias(ws.body_rot[b], ws.body_pos[b])
                .iter()
                .enumerate()
            {
                let f: Force = inertia.apply(acc) + vel.cross_force(inertia.apply(vel));
                let column = PER_BODY * b + k;
                for &j in ws.self_and_ancestors(dof) {
                    y[j * columns + column] = ws.axis[j].dot(f);
                }
            }
        }
        Ok(())
    }
}

/// The world spatial inertias (about the world origin) of a body at pose (`r`, `p`) for each
/// unit parameter vector e_k, k < 10.
fn unit_inertias(r: DMat3, p: DVec3) -> [Inertia; PER_BODY] {
    let mut out = [Inertia::ZERO; PER_BODY];
    out[0] = Inertia {
        mass: 1.0,
        h: p,
        rot: DMat3::from_diagonal(DVec3::splat(p.length_squared())) - outer(p, p),
    };
    for i in 0..3 {
        let h = r.col(i);
        out[1 + i] = Inertia {
            mass: 0.0,
            h,
            rot: DMat3::from_diagonal(DVec3::splat(2.0 * p.dot(h))) - outer(p, h) - outer(h, p),
        };
    }
    for k in 0..6 {
        let mut e = [0.0; 6];
        e[k] = 1.0;
        out[4 + k] = Inertia {
            mass: 0.0,
            h: DVec3::ZERO,
            rot: r * symmetric(&e) * r.transpose(),
        };
    }
    out
}
