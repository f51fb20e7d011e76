//! Where the variables of a contact problem live ([`VariableLayout`], [`fixed_mask`]) and the
//! block-tridiagonal normal equations the residuals are summed into ([`Normal`]).

use crate::contact::ContactProblem;

/// Where each variable lives in x (and in the block-tridiagonal matrix).
#[derive(Clone, Copy, Debug)]
pub struct VariableLayout {
    /// Configuration dimension.
    pub nq: usize,
    /// K: contact sites, one logit each per phase.
    pub sites: usize,
    /// P: knots per contact phase (and per block).
    pub phase_knots: usize,
    /// T: knots are 0..=T.
    pub horizon: usize,
    /// Variables per block, `P nq + K`.
    pub block: usize,
    /// Blocks (= phases), `⌈(T + 1) / P⌉`.
    pub blocks: usize,
}

impl VariableLayout {
    /// The layout for `sites` sites over knots 0..=`horizon`, `phase_knots` knots a phase.
    pub fn new(nq: usize, sites: usize, phase_knots: usize, horizon: usize) -> Self {
        let blocks = (horizon + 1).div_ceil(phase_knots);
        VariableLayout {
            nq,
            sites,
            phase_knots,
            horizon,
            block: phase_knots * nq + sites,
            blocks,
        }
    }

    /// Length of x, padding included.
    pub fn len(&self) -> usize {
        self.blocks * self.block
    }

    /// No blocks.
    pub fn is_empty(&self) -> bool {
        self.blocks == 0
    }

    /// Index of `q_t[0]`.
    pub fn q(&self, t: usize) -> usize {
        (t / self.phase_knots) * self.block + (t % self.phase_knots) * self.nq
    }

    /// Index of the logit of site k in phase b.
    pub fn s(&self, phase: usize, k: usize) -> usize {
        phase * self.block + self.phase_knots * self.nq + k
    }

    /// The phase of knot t.
    pub fn phase(&self, t: usize) -> usize {
        t / self.phase_knots
    }

    /// q_t, the nq entries of x from [`VariableLayout::q`].
    pub fn configuration<'a>(&self, x: &'a [f64], t: usize) -> &'a [f64] {
        &x[self.q(t)..self.q(t) + self.nq]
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
        let (n, nc) = (self.n, cols.len());
        for (a, &ga) in cols.iter().enumerate() {
            if fixed[ga] {
                continue;
            }
            let mut g = 0.0;
            for (row, ri) in r.iter().enumerate() {
                g += jac[row * nc + a] * ri;
            }
            self.gradient[ga] += g;
            for (b, &gb) in cols.iter().enumerate() {
                if fixed[gb] || gb > ga {
                    continue;
                }
                let mut v = 0.0;
                for row in 0..r.len() {
                    v += jac[row * nc + a] * jac[row * nc + b];
                }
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
    }
}

/// The fixed-variable mask: pinned knots and padding.
pub fn fixed_mask(cp: &ContactProblem, layout: &VariableLayout) -> Vec<bool> {
    let mut fixed = vec![false; layout.len()];
    for b in 0..layout.blocks {
        for slot in 0..layout.phase_knots {
            let t = b * layout.phase_knots + slot;
            if t > layout.horizon {
                let start = b * layout.block + slot * layout.nq;
                fixed[start..start + layout.nq].fill(true);
            }
        }
    }
    for pin in &cp.problem.pins {
        let start = layout.q(pin.knot);
        fixed[start..start + layout.nq].fill(true);
    }
    fixed
}
