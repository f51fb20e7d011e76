//! The friction cone as the inner solve sees it: edges whose non-negative combinations are the
//! admissible contact forces, and the rows that regularize a force.
//!
//! - **Planar models** (every hinge turns about the world y axis, every slide moves in the x–z
//!   plane, gravity in that plane: [`is_planar`]) push and pull only in x and z. Their cone
//!   `|f_x| ≤ μ f_z` is exactly the non-negative combinations of the two edges `(±μ, 0, 1)`.
//! - **Everything else** gets the inscribed pyramid of N edges
//!   `(μ cos θ_e, μ sin θ_e, 1)`, `θ_e = 2π e / N` (`contact.cone_edges`, at least 8). Every
//!   combination lies inside the exact cone `|f_t| ≤ μ f_z`, so a solution never leaves it; what
//!   the pyramid loses is tangential capacity between its edges, at most the fraction
//!   `1 − cos(π / N)` of μ f_z (7.6 % for 8 edges, 1.9 % for 16): [`Cone::friction_loss`],
//!   reported with the figures.
//!
//! The force regularization `w(c) |f|²` of a site is `w(c) |L α|²` with L the rows of
//! [`Cone::rows`]: the force's components (x, z in the plane; x, y, z in space). With N > 3
//! edges the α of a force is not unique, but the force is (the inner problem is strictly convex
//! in f), and so is everything the outer problem sees (`Jᵀ f`, `√w(c) f`). The active-set solve
//! ([`super::inner::bounded_least_squares`], Lawson & Hanson) keeps the columns of its free set
//! linearly independent, so it picks a basic representation (at most three edges of a site
//! free) whose normal matrix is well conditioned; should round-off ever make it singular,
//! [`super::eval::dynamics_knot`] solves again with the small extra rows `√ε α`,
//! ε = [`EDGE_REGULARIZATION`], which make the problem strictly convex in α too.

use crate::dynamics::kinematics::{forward_kinematics, Workspace};
use crate::model::{JointKind, Model};

/// ε of the fallback edge regularization `ε w(c) |α|²` in space (see the module docs): small
/// enough to move forces by a negligible fraction, large enough for a Cholesky factor.
pub const EDGE_REGULARIZATION: f64 = 1e-8;

/// Fewest edges of the pyramid in space (the "at least 8").
pub const MIN_EDGES: usize = 8;

/// Most edges of the pyramid: beyond 64 the friction loss (1.2e-3) is below any modelling
/// error of μ, and the inner problem only grows.
pub const MAX_EDGES: usize = 64;

/// The edges and regularization rows of one site's cone (the same for every site).
#[derive(Clone, Debug, PartialEq)]
pub struct Cone {
    /// Edge directions in world coordinates (x, y, z); forces are `Σ_e α_e edge_e`, α ≥ 0.
    pub edges: Vec<[f64; 3]>,
    /// Regularization rows, each of `edges.len()` entries: `w(c) |L α|²` is the force cost.
    pub rows: Vec<Vec<f64>>,
    /// Whether the model is planar (two edges, exact cone).
    pub planar: bool,
}

impl Cone {
    /// The cone of a model with friction μ: exact in the plane, a pyramid of `edges` edges in
    /// space.
    pub fn new(model: &Model, friction: f64, edges: usize) -> Cone {
        if is_planar(model) {
            let edges = vec![[friction, 0.0, 1.0], [-friction, 0.0, 1.0]];
            let rows = vec![vec![friction, -friction], vec![1.0, 1.0]];
            return Cone {
                edges,
                rows,
                planar: true,
            };
        }
        let n = edges;
        let edges = pyramid(friction, n);
        let rows: Vec<Vec<f64>> = (0..3)
            .map(|d| edges.iter().map(|e| e[d]).collect())
            .collect();
        Cone {
            edges,
            rows,
            planar: false,
        }
    }

    /// Regularization rows per site.
    pub fn rows_per_site(&self) -> usize {
        self.rows.len()
    }

    /// The same cone with the rows `√ε α` added to each site's regularization
    /// ([`EDGE_REGULARIZATION`]): the fallback for a singular inner problem.
    pub fn regularized(&self) -> Cone {
        let n = self.edges.len();
        let mut rows = self.rows.clone();
        for e in 0..n {
            let mut row = vec![0.0; n];
            row[e] = EDGE_REGULARIZATION.sqrt();
            rows.push(row);
        }
        Cone {
            edges: self.edges.clone(),
            rows,
            planar: self.planar,
        }
    }

    /// The largest fraction of the exact cone's tangential capacity μ f_z that the edges lose,
    /// over all directions: 0 for the planar cone, `1 − cos(π / N)` for the pyramid.
    pub fn friction_loss(&self) -> f64 {
        if self.planar {
            0.0
        } else {
            1.0 - (std::f64::consts::PI / self.edges.len() as f64).cos()
        }
    }
}

/// The N edges `(μ cos θ_e, μ sin θ_e, 1)`, `θ_e = 2π e / N`.
fn pyramid(friction: f64, n: usize) -> Vec<[f64; 3]> {
    (0..n)
        .map(|e| {
            let theta = 2.0 * std::f64::consts::PI * e as f64 / n as f64;
            [friction * theta.cos(), friction * theta.sin(), 1.0]
        })
        .collect()
}

/// Whether the model moves only in the world x–z plane whatever its configuration: no ball or
/// free joint, every hinge axis along world y and every slide axis across it at the reference
/// configuration (rotations about y keep both true everywhere), and gravity without a y part.
pub fn is_planar(model: &Model) -> bool {
    if model.gravity.y != 0.0 {
        return false;
    }
    let mut ws = Workspace::new(model);
    forward_kinematics(model, &mut ws, &model.reference_configuration());
    model.joints.iter().all(|j| {
        let axis = ws.body_rotation(j.body) * j.axis;
        let tol = 1e-12 * axis.length().max(1.0);
        match j.kind {
            JointKind::Hinge => axis.x.abs() <= tol && axis.z.abs() <= tol,
            JointKind::Slide => axis.y.abs() <= tol,
            JointKind::Ball | JointKind::Free => false,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every edge combination of the pyramid lies in the exact cone, and the worst direction
    /// (halfway between two edges) reaches exactly `(1 − loss) μ f_z`.
    #[test]
    fn the_pyramid_lies_inside_the_cone_and_loses_what_it_reports() {
        let mu = 0.8;
        let n = 8;
        let edges = pyramid(mu, n);
        // Midpoint of edges 0 and 1: tangential norm μ cos(π/8) per unit f_z.
        let mid: Vec<f64> = (0..3).map(|d| 0.5 * (edges[0][d] + edges[1][d])).collect();
        let ratio = mid[0].hypot(mid[1]) / (mu * mid[2]);
        let cone = Cone {
            edges: edges.clone(),
            rows: Vec::new(),
            planar: false,
        };
        let loss = cone.friction_loss();
        assert!((ratio - (1.0 - loss)).abs() < 1e-14, "{ratio} vs {loss}");
        // Any combination: tangential ≤ μ normal.
        let alpha = [0.3, 0.0, 1.2, 0.7, 0.0, 0.1, 2.0, 0.4];
        let f: Vec<f64> = (0..3)
            .map(|d| (0..n).map(|e| alpha[e] * edges[e][d]).sum())
            .collect();
        assert!(f[0].hypot(f[1]) <= mu * f[2]);
    }
}
