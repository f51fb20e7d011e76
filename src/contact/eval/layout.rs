//! Where the variables of a contact problem live ([`VariableLayout`], [`fixed_mask`]) and the
//! block-tridiagonal normal equations the residuals are summed into ([`Normal`]).

use crate::contact::ContactProblem;
use crate::dynamics::configuration::retract_trajectory;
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
    /// [`Normal::add`]'s buffers: the free columns and their transposed entries.
    free: Vec<usize>,
    columns: Vec<f64>,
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
            columns: Vec::new(),
        }
    }

    pub(super) fn clear(&mut self) {
        self.diagonal.fill(0.0);
        self.sub_diagonal.fill(0.0);
        self.gradient.fill(0.0);
    }

    /// Adds rows `r` with Jacobian `jac` (`rows × cols.len()`, row-major) over the variables
    /// `cols`; columns marked fixed are skipped.
    pub(super) fn add(&mut self, cols: &[usize], jac: &[f64], r: &[f64], fixed: &[bool]) {
        let (n, nc, rows) = (self.n, cols.len(), r.len());
        // The free columns, transposed (contiguous per column) for the dot products.
        let (mut free, mut columns) = (
            std::mem::take(&mut self.free),
            std::mem::take(&mut self.columns),
        );
        free.clear();
        free.extend((0..nc).filter(|&a| !fixed[cols[a]]));
        columns.clear();
        columns.resize(free.len() * rows, 0.0);
        for row in 0..rows {
            for (p, &a) in free.iter().enumerate() {
                columns[p * rows + row] = jac[row * nc + a];
            }
        }
        let column = |p: usize| &columns[p * rows..(p + 1) * rows];
        for (p, &a) in free.iter().enumerate() {
            let ga = cols[a];
            let ca = column(p);
            self.gradient[ga] += dot(ca, r);
            for (q, &b) in free.iter().enumerate() {
                let gb = cols[b];
                if gb > ga {
                    continue;
                }
                let v = dot(ca, column(q));
                if v == 0.0 {
                    continue;
                }
                let (ba, bb) = (ga / n, gb / n);
                let (ia, ib) = (ga % n, gb % n);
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
        (self.free, self.columns) = (free, columns);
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

/// `Σ a_i b_i` in four interleaved partial sums (so that it vectorizes).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}
