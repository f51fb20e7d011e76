//! Second derivatives of site positions: the derivative of `J(q)ᵀ f` in the contact inner solve
//! and the Newton curvature of site targets.
//!
//! The site Jacobian's column j is the point velocity of dof j's world motion axis at the site,
//! `col_j = S_j.point_velocity(p)`; the columns are with respect to qvel, which is the tangent
//! increment δ of `q ⊕ δ` ([`crate::dynamics::configuration::integrate`]). What the inner solve
//! needs is the derivative of each column along each increment, `∂col_j/∂δ_i` at δ = 0. For two
//! dofs i and j on the site's chain, let a be the nearer the root and b the other (a = b
//! allowed). Moving a moves everything below it rigidly, so `col_b` rotates with a's angular
//! axis; moving b (a strictly above it) moves only the site point, so `col_a` changes by
//! `ω_a × col_b`. Either way
//!
//! ```text
//!     ∂col_j/∂δ_i = ∂col_i/∂δ_j = ω_a × col_b       (zero when a translates, ω_a = 0)
//! ```
//!
//! and zero when i or j is not on the chain: for hinges and slides the symmetric Hessian
//! `∂²p/∂q_i∂q_j`. Within one rotation group (a ball joint, a free joint's rotations) the
//! increment turns the body frame, `R ← R exp(δ)`, which also turns the group's other axes
//! (`∂ω_j/∂δ_i = ω_i × ω_j`); with `col_j = ω_j × d` (d from the joint's centre to the site)
//! and Jacobi's identity,
//!
//! ```text
//!     ∂col_j/∂δ_i = (ω_i × ω_j) × d + ω_j × (ω_i × d) = ω_i × col_j     (i, j in one group)
//! ```
//!
//! which is not symmetric: the second derivative on the manifold is not a Hessian of
//! coordinates. (A free joint's translations are world-fixed and nearer the root than its
//! rotations, so the first rule covers them.)

use super::kinematics::{site_position, Workspace};
use crate::model::Model;

/// `out[(c * nv + j) * nv + i] = ∂J_cj/∂δ_i`, the derivative of component c of site `s`'s
/// Jacobian column j along the tangent increment of dof i (for hinges and slides
/// `∂² p_c / ∂q_j ∂q_i`), after [`crate::dynamics::forward_kinematics`]. `out` has length
/// `3 nv²`.
pub fn site_hessian(model: &Model, ws: &Workspace, s: usize, out: &mut [f64]) {
    let nv = ws.nv();
    debug_assert_eq!(out.len(), 3 * nv * nv);
    out.fill(0.0);
    let p = site_position(model, ws, s);
    let Some(dof) = model.sites[s].body.and_then(|b| ws.body_dof[b]) else {
        return;
    };
    // Nearest first: a larger position is nearer the root.
    let chain = ws.self_and_ancestors(dof);
    for (pj, &j) in chain.iter().enumerate() {
        for (pi, &i) in chain.iter().enumerate() {
            let same_group = ws.rot_group[i].is_some() && ws.rot_group[i] == ws.rot_group[j];
            let (a, b) = if same_group || pi >= pj {
                (i, j)
            } else {
                (j, i)
            };
            let h = ws.axis[a].w.cross(ws.axis[b].point_velocity(p));
            for (c, value) in [h.x, h.y, h.z].into_iter().enumerate() {
                out[(c * nv + j) * nv + i] = value;
            }
        }
    }
}
