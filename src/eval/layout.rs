//! Index bookkeeping shared by all evaluators: which joints are actuated, which rows are
//! constraints, which knots are pinned, how knots pair into blocks.

use crate::problem::{Enforcement, Problem};

/// Derived sizes and index maps of one problem.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// Variables per knot: the model's nv (tangent increments; for hinge and slide models this
    /// is also the configuration's nq, and the two are the same numbers). The trajectory itself
    /// holds the model's nq numbers a knot.
    pub nq: usize,
    /// Actuator count.
    pub nu: usize,
    /// T.
    pub horizon: usize,
    /// Joint of each actuator and its gear.
    pub actuated_joint: Vec<usize>,
    /// Gear of each actuator.
    pub gear: Vec<f64>,
    /// Joints without a motor: their rows of tau are the dynamics residual.
    pub unactuated: Vec<usize>,
    /// Whether the dynamics residual is a hard constraint (else a soft term).
    pub hard_dynamics: bool,
    /// Bound rows per knot that are hard constraints (2 per actuator when bounds are hard).
    pub hard_bounds: bool,
    /// Knot pairs (block count): ceil((T+1)/2).
    pub pairs: usize,
    /// Pinned knots.
    pub pinned: Vec<bool>,
}

impl Layout {
    /// The layout of `problem`.
    pub fn new(problem: &Problem) -> Self {
        let model = &problem.model;
        let (actuated_joint, by_joint) = problem.actuation();
        let unactuated = (0..model.nv()).filter(|&j| by_joint[j].is_none()).collect();
        let mut pinned = vec![false; problem.horizon + 1];
        // A pin past the horizon is `Problem::validate`'s error; the layout just leaves it out.
        for p in &problem.pins {
            if let Some(slot) = pinned.get_mut(p.knot) {
                *slot = true;
            }
        }
        Layout {
            nq: model.nv(),
            nu: model.nu(),
            horizon: problem.horizon,
            gear: model.actuators.iter().map(|a| a.gear).collect(),
            actuated_joint,
            unactuated,
            hard_dynamics: problem.dynamics == Enforcement::Hard,
            hard_bounds: matches!(
                problem.control_bounds,
                Some(ref b) if b.enforcement == Enforcement::Hard
            ),
            pairs: (problem.horizon + 2) / 2,
            pinned,
        }
    }

    /// Hard-constraint rows at each knot 1..T-1: the equality rows first, then the bound rows.
    pub fn constraints_per_knot(&self) -> usize {
        let bounds = if self.hard_bounds { 2 * self.nu } else { 0 };
        self.equality_rows_per_knot() + bounds
    }

    /// The hard equality rows (unactuated dynamics) at each knot, the first of its
    /// [`Layout::constraints_per_knot`].
    pub fn equality_rows_per_knot(&self) -> usize {
        if self.hard_dynamics {
            self.unactuated.len()
        } else {
            0
        }
    }

    /// Total hard-constraint rows.
    pub fn constraint_count(&self) -> usize {
        self.constraints_per_knot() * (self.horizon - 1)
    }

    /// Length of the variable vector, (T+1)·nq (pinned knots included, with zero steps).
    pub fn variables(&self) -> usize {
        (self.horizon + 1) * self.nq
    }

    /// Unknowns after pairing (a padding knot when T+1 is odd).
    pub fn paired_variables(&self) -> usize {
        2 * self.pairs * self.nq
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::random::random_tree;
    use std::sync::Arc;

    #[test]
    fn a_pin_past_the_horizon_is_left_out_not_a_panic() {
        let model = Arc::new(random_tree(3, 1));
        let nq = model.nq();
        let problem = Problem::new(model, 10)
            .with_pin(2, vec![0.0; nq])
            .with_pin(15, vec![0.0; nq]);
        assert!(problem.validate().is_err());
        let layout = Layout::new(&problem);
        let pinned: Vec<usize> = (0..=10).filter(|&k| layout.pinned[k]).collect();
        assert_eq!(pinned, [2]);
    }
}
