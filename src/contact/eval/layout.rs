//! Where the variables of a contact problem live ([`VariableLayout`], [`fixed_mask`]) and the
//! block-tridiagonal normal equations the residuals are summed into ([`Normal`]).

use crate::contact::ContactProblem;
use crate::dynamics::configuration::retract_trajectory;
use crate::dynamics::with_avx2_copy;
use crate::model::Model;

/// Where each number lives in a point x and in a step δ (and in the block-tridiagonal matrix).
///
/// A point holds the configurations (nq a knot, MuJoCo's qpos) and the logits, `P nq + K` a
/// block; a step, the normal matrix and the fixed mask hold the tangent increments (nv a knot)
/// and the logits, `P nv + K` a block. [`VariableLayout::retract`] applies a step to a point
/// (`q ⊕ δ`, `s + δ_s`). For hinge and slide models nq = nv and the two layouts coincide.
#[derive(Clone, Copy, Debug)]
pub struct VariableLayout {
    /// Configuration dimension.
    pub nq: usize,
    /// Tangent dimension (dofs).
    pub nv: usize,
    /// K: contact sites, one logit each per phase.
    pub sites: usize,
    /// P: knots per contact phase (and per block).
    pub phase_knots: usize,
    /// T: knots are 0..=T.
    pub horizon: usize,
    /// Variables per block, `P nv + K`.
    pub block: usize,
    /// Numbers of a point per block, `P nq + K`.
    pub point_block: usize,
    /// Blocks (= phases), `⌈(T + 1) / P⌉`.
    pub blocks: usize,
}

impl VariableLayout {
    /// The layout for a model of `nq` coordinates and `nv` dofs with `sites` sites over knots
    /// 0..=`horizon`, `phase_knots` knots a phase.
    pub fn new(nq: usize, nv: usize, sites: usize, phase_knots: usize, horizon: usize) -> Self {
        let blocks = (horizon + 1).div_ceil(phase_knots);
        VariableLayout {
            nq,
            nv,
            sites,
            phase_knots,
            horizon,
            block: phase_knots * nv + sites,
            point_block: phase_knots * nq + sites,
            blocks,
        }
    }

    /// The layout of `cp`.
    pub fn of(cp: &ContactProblem) -> Self {
        let model = &cp.problem.model;
        VariableLayout::new(
            model.nq(),
            model.nv(),
            cp.contact.sites.len(),
            cp.contact.phase_knots,
            cp.problem.horizon,
        )
    }

    /// Number of variables (length of a step, the gradient and the fixed mask), padding
    /// included.
    pub fn len(&self) -> usize {
        self.blocks * self.block
    }

    /// Length of a point x, padding included.
    pub fn point_len(&self) -> usize {
        self.blocks * self.point_block
    }

    /// No blocks.
    pub fn is_empty(&self) -> bool {
        self.blocks == 0
    }

    /// Index of `q_t[0]` in a point.
    pub fn q(&self, t: usize) -> usize {
        (t / self.phase_knots) * self.point_block + (t % self.phase_knots) * self.nq
    }

    /// Index of the logit of site k in phase b, in a point.
    pub fn s(&self, phase: usize, k: usize) -> usize {
        phase * self.point_block + self.phase_knots * self.nq + k
    }

    /// Index of `δ_t[0]`, knot t's tangent increment, among the variables.
    pub fn dq(&self, t: usize) -> usize {
        (t / self.phase_knots) * self.block + (t % self.phase_knots) * self.nv
    }

    /// Index of the logit of site k in phase b among the variables.
    pub fn ds(&self, phase: usize, k: usize) -> usize {
        phase * self.block + self.phase_knots * self.nv + k
    }

    /// The phase of knot t.
    pub fn phase(&self, t: usize) -> usize {
        t / self.phase_knots
    }

    /// q_t, the nq entries of a point from [`VariableLayout::q`].
    pub fn configuration<'a>(&self, x: &'a [f64], t: usize) -> &'a [f64] {
        &x[self.q(t)..self.q(t) + self.nq]
    }

    /// `out = x ⊕ δ`: each block's knots retracted on the configuration manifold
    /// ([`retract_trajectory`]; the plain sum for hinges and slides), the logits added.
    /// Padding knots past T are copied (they are fixed, and hold no configuration).
    pub fn retract(&self, model: &Model, x: &[f64], delta: &[f64], out: &mut [f64]) {
        let (p, nq, nv) = (self.phase_knots, self.nq, self.nv);
        out.copy_from_slice(x);
        for b in 0..self.blocks {
            let knots = (self.horizon + 1 - b * p).min(p);
            let (xb, db) = (b * self.point_block, b * self.block);
            retract_trajectory(
                model,
                &x[xb..xb + knots * nq],
                &delta[db..db + knots * nv],
                &mut out[xb..xb + knots * nq],
            );
            for k in 0..self.sites {
                out[self.s(b, k)] = x[self.s(b, k)] + delta[self.ds(b, k)];
            }
        }
    }
}

/// The Gauss-Newton normal equations `JᵀJ`, `Jᵀr` in block-tridiagonal layout (column-major
/// blocks, as [`crate::linalg::BlockTridiagonal`] stores them).
pub struct Normal {
    /// Block size n ([`VariableLayout::block`]).
    pub n: usize,
    /// The diagonal blocks of `JᵀJ`, n × n each.
    pub diagonal: Vec<f64>,
    /// The blocks below the diagonal, n × n each, block b + 1's rows against block b's columns.
    pub sub_diagonal: Vec<f64>,
    /// `Jᵀr`, blocks × n.
    pub gradient: Vec<f64>,
    /// [`Normal::add`]'s buffers: the free columns, their packed entries, their JᵀJ and Jᵀr,
    /// and each one's (variable, block, row in the block).
    free: Vec<usize>,
    packed: Vec<f64>,
    local: Vec<f64>,
    place: Vec<(usize, usize, usize)>,
}

impl Normal {
    /// Zeros for `layout`.
    pub fn new(layout: &VariableLayout) -> Self {
        let (n, nb) = (layout.block, layout.blocks);
        Normal {
            n,
            diagonal: vec![0.0; nb * n * n],
            sub_diagonal: vec![0.0; nb.saturating_sub(1) * n * n],
            gradient: vec![0.0; nb * n],
            free: Vec::new(),
            packed: Vec::new(),
            local: Vec::new(),
            place: Vec::new(),
        }
    }

    pub(super) fn clear(&mut self) {
        self.diagonal.fill(0.0);
        self.sub_diagonal.fill(0.0);
        self.gradient.fill(0.0);
    }

    /// Adds rows `r` with Jacobian `jac` (`rows × cols.len()`, row-major) over the variables
    /// `cols` (distinct); columns marked fixed are skipped.
    pub(super) fn add(&mut self, cols: &[usize], jac: &[f64], r: &[f64], fixed: &[bool]) {
        let (n, nc, rows) = (self.n, cols.len(), r.len());
        debug_assert!(
            (1..nc).all(|a| !cols[..a].contains(&cols[a])),
            "a residual's columns are distinct"
        );
        let (mut free, mut packed, mut local, mut place) = (
            std::mem::take(&mut self.free),
            std::mem::take(&mut self.packed),
            std::mem::take(&mut self.local),
            std::mem::take(&mut self.place),
        );
        free.clear();
        free.extend((0..nc).filter(|&a| !fixed[cols[a]]));
        let nf = free.len();
        // The free columns packed row by row, then their JᵀJ (lower triangle) and Jᵀr from
        // row updates over contiguous memory; then one scatter into the blocks.
        packed.resize(rows * nf, 0.0);
        if nf > 0 {
            for (row, out) in packed.chunks_exact_mut(nf).enumerate() {
                for (o, &a) in out.iter_mut().zip(&free) {
                    *o = jac[row * nc + a];
                }
            }
        }
        local.clear();
        local.resize(nf * nf + nf, 0.0);
        let (hess, grad) = local.split_at_mut(nf * nf);
        packed_normal_equations(&packed, r, nf, hess, grad);
        // Each free column's block and row within it, divided out once (not per pair).
        place.clear();
        place.extend(free.iter().map(|&a| (cols[a], cols[a] / n, cols[a] % n)));
        for (p, &(global, _, _)) in place.iter().enumerate() {
            self.gradient[global] += grad[p];
            for q in 0..=p {
                let v = hess[p * nf + q];
                if v == 0.0 {
                    continue;
                }
                // The entry below the diagonal: the larger global index is the row.
                let (row, col) = if place[p].0 >= place[q].0 {
                    (place[p], place[q])
                } else {
                    (place[q], place[p])
                };
                let ((_, ba, ia), (_, bb, ib)) = (row, col);
                if ba == bb {
                    let base = ba * n * n;
                    self.diagonal[base + ia + ib * n] += v;
                    if ia != ib {
                        self.diagonal[base + ib + ia * n] += v;
                    }
                } else {
                    debug_assert_eq!(ba, bb + 1, "residual spans non-neighbouring blocks");
                    self.sub_diagonal[bb * n * n + ia + ib * n] += v;
                }
            }
        }
        (self.free, self.packed, self.local, self.place) = (free, packed, local, place);
    }
}

with_avx2_copy! {
    /// `hess += Jᵀ J` (lower triangle, row-major `nf × nf`) and `grad += Jᵀ r` for the packed
    /// rows `packed` (`r.len() × nf`, row-major): one update per row over contiguous memory.
    fn packed_normal_equations(
        packed: &[f64],
        r: &[f64],
        nf: usize,
        hess: &mut [f64],
        grad: &mut [f64],
    ) {
        for (row, &rv) in r.iter().enumerate() {
            let jr = &packed[row * nf..(row + 1) * nf];
            for (p, &x) in jr.iter().enumerate() {
                if x == 0.0 {
                    continue;
                }
                grad[p] += x * rv;
                for (h, &y) in hess[p * nf..p * nf + p + 1].iter_mut().zip(&jr[..=p]) {
                    *h += x * y;
                }
            }
        }
    }
}

/// The fixed-variable mask (over the variables, [`VariableLayout::len`]): pinned knots and
/// padding.
pub fn fixed_mask(cp: &ContactProblem, layout: &VariableLayout) -> Vec<bool> {
    let mut fixed = vec![false; layout.len()];
    for b in 0..layout.blocks {
        for slot in 0..layout.phase_knots {
            let t = b * layout.phase_knots + slot;
            if t > layout.horizon {
                let start = b * layout.block + slot * layout.nv;
                fixed[start..start + layout.nv].fill(true);
            }
        }
    }
    for pin in &cp.problem.pins {
        let start = layout.dq(pin.knot);
        fixed[start..start + layout.nv].fill(true);
    }
    fixed
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `add` over columns in two neighbouring blocks, out of order and with fixed ones, against
    /// the dense JᵀJ and Jᵀr of the same rows.
    #[test]
    fn add_scatters_the_dense_normal_equations() {
        let layout = VariableLayout::new(2, 2, 1, 2, 3); // blocks of 2·2 + 1 = 5, two blocks
        let mut normal = Normal::new(&layout);
        let dim = layout.blocks * layout.block;
        let cols = [7, 2, 5, 0, 9, 3];
        let mut fixed = vec![false; dim];
        fixed[0] = true;
        let rows = 4;
        let jac: Vec<f64> = (0..rows * cols.len())
            .map(|k| ((k * 37 % 11) as f64 - 5.0) / 3.0)
            .collect();
        let r = [0.5, -1.0, 2.0, 0.25];
        normal.add(&cols, &jac, &r, &fixed);
        normal.add(&cols[..2], &jac[..2], &r[..1], &fixed);
        let (mut hess, mut grad) = (vec![0.0; dim * dim], vec![0.0; dim]);
        let mut dense = |cols: &[usize], jac: &[f64], r: &[f64]| {
            for (row, &rv) in r.iter().enumerate() {
                for (a, &ca) in cols.iter().enumerate().filter(|&(_, &c)| !fixed[c]) {
                    let ja = jac[row * cols.len() + a];
                    grad[ca] += ja * rv;
                    for (b, &cb) in cols.iter().enumerate().filter(|&(_, &c)| !fixed[c]) {
                        hess[ca * dim + cb] += ja * jac[row * cols.len() + b];
                    }
                }
            }
        };
        dense(&cols, &jac, &r);
        dense(&cols[..2], &jac[..2], &r[..1]);
        let n = layout.block;
        for i in 0..dim {
            assert!((normal.gradient[i] - grad[i]).abs() < 1e-12, "gradient {i}");
            for j in 0..=i {
                let (bi, bj) = (i / n, j / n);
                let got = if bi == bj {
                    normal.diagonal[bi * n * n + i % n + (j % n) * n]
                } else if bi == bj + 1 {
                    normal.sub_diagonal[bj * n * n + i % n + (j % n) * n]
                } else {
                    0.0
                };
                assert!((got - hess[i * dim + j]).abs() < 1e-12, "H({i}, {j})");
            }
        }
        assert!(normal.diagonal.iter().any(|&v| v != 0.0));
        assert!(normal.sub_diagonal.iter().any(|&v| v != 0.0));
    }
}
