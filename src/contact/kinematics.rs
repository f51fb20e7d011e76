//! Second derivatives of site positions, for the derivative of `J(q)ᵀ f` in the inner solve.
//!
//! The site Jacobian's column j is the point velocity of joint j's world motion axis at the
//! site, `col_j = S_j.point_velocity(p)`. For two dofs i and j on the site's chain, let a be the
//! nearer the root and b the other (a = b allowed). Moving a moves everything below it rigidly,
//! so `col_b` rotates with a's angular axis; moving b (a strictly above it) moves only the site
//! point, so `col_a` changes by `ω_a × col_b`. Either way
//!
//! ```text
//!     ∂² p / ∂q_i ∂q_j = ω_a × col_b          (zero when a is a slide, ω_a = 0)
//! ```
//!
//! and zero when i or j is not on the chain. Symmetric in i and j, as a Hessian must be.

use crate::dynamics::kinematics::{site_position, Workspace};
use crate::model::Model;

/// `out[(c * nv + j) * nv + i] = ∂² p_c / ∂q_j ∂q_i` for site `s`, after
/// [`crate::dynamics::forward_kinematics`]. `out` has length `3 nv²`.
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
            let (a, b) = if pi >= pj { (i, j) } else { (j, i) };
            let h = ws.axis[a].w.cross(ws.axis[b].point_velocity(p));
            for (c, value) in [h.x, h.y, h.z].into_iter().enumerate() {
                out[(c * nv + j) * nv + i] = value;
            }
        }
    }
}
