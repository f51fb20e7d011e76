//! The exact Gauss-Newton step of the coupled robust problem ([`super::coupled`]) by
//! elimination onto the shared controls.
//!
//! With only the start pinned, each sample's dynamics Jacobian `A^s = ∂c^s/∂x^s` is square and
//! block lower-triangular in knots: constraint t touches q_{t−1}, q_t and q_{t+1}, and its block on
//! q_{t+1} is M(q_t)/h² (positive definite). So `A x = b` is a forward sweep (the linearized
//! simulation) and `Aᵀ y = g` a backward (adjoint) sweep, each one n × n Cholesky solve per knot.
//! The per-sample Gauss-Newton problem in x for a fixed control step δu,
//!
//! ```text
//!     min_x  σ² |d + A x − B δu|² + |r_T + T x|²        (T: task Jacobian, m rows)
//! ```
//!
//! has, with `G = T A⁻¹` (m adjoint sweeps), `r̃ = r_T − G d` and `P = G B`, the minimum
//!
//! ```text
//!     (r̃ + P δu)ᵀ K (r̃ + P δu),     K = (I + G Gᵀ/σ²)⁻¹ = C⁻ᵀ C⁻¹
//! ```
//!
//! (substitute z = d + A x − B δu, minimize over z, push-through identity), where C comes from
//! the QR factorization of `[Gᵀ/σ; I]` (not the Cholesky factor of the formed matrix, whose
//! condition number squares that of the sensitivities). This is exactly the
//! Schur complement of the coupled normal matrix onto u, in factored form: summed over samples,
//!
//! ```text
//!     (Σ_s Q^sᵀ Q^s + E + shift) δu = −(Σ_s Q^sᵀ w^s + e),    Q^s = C⁻¹ P,  w^s = C⁻¹ r̃
//! ```
//!
//! with E, e the effort and bound terms. It is dense ((T−1)·nu square: the controls at every knot
//! move every later state, so it is not banded) but its per-sample part has rank m, so forming
//! it costs S·m·((T−1)·nu)² flops, one faer matrix product, and the dense Cholesky
//! ((T−1)·nu)³/3. Back-substitution per sample: `x = A⁻¹(z − d + B δu)`,
//! `z = Gᵀα = A⁻ᵀ Tᵀ α`, `α = −K (r̃ + P δu)/σ²`.
//!
//! No per-sample normal matrix is formed or factored: the square triangular A does the work a
//! block-tridiagonal factorization of `σ² AᵀA + TᵀT` would, at the cost of m + 2 sweeps. The
//! price is that task rows at many knots (m large, e.g. a velocity cost at every knot) make the
//! Schur complement full rank per sample: the method suits tasks stated at a few knots.
//!
//! On the feasible path (σ = ∞, [`super::solve::Method::FeasiblePath`]) `K = I`, `Q = P`,
//! `w = r_T`, and the step is the Gauss-Newton step of the open-loop objective
//! `Σ_s |r_T(sim_s(u))|² + effort`, with `P = T A⁻¹ B` its exact Jacobian (adjoint sensitivities).
//!
//! On the configuration manifold (ball and free joints) the variables are tangent increments and
//! the block on δ_{t+1} is `M(q_t) B_{t+1}/h²`, B_{t+1} = ∂(q_{t+1} ⊖ q_t)/∂δ_{t+1} (the inverse
//! right Jacobian of SO(3) on each rotation group, the identity elsewhere): the sweeps solve
//! with M and then with B (forward) or Bᵀ then M (backward), 3 × 3 blocks per rotation group.
//!
//! Levenberg-Marquardt damping: `μ (σ² |A δx − B δu|² + δuᵀ D δu)` with D Marquardt's diagonal
//! of the Schur complement. The first part damps the change of every dynamics residual (not the
//! configurations themselves, which must follow the controls), and keeps the structure: it is
//! the undamped elimination with σ'² = (1 + μ) σ² and d' = d/(1 + μ), so a rejected step
//! re-eliminates without new derivatives. As μ grows the step follows the linearized dynamics
//! exactly (a shooting step) and shrinks. The predicted decrease of the undamped model,
//! `−Σ (Jδ)(2r + Jδ)`, is summed row by row from `A δx − B δu` and `T δx` directly.

use super::coupled::{Sample, Scratch, Shape};
use super::EnsembleError;
use crate::linalg::dense::cholesky_solve;
use faer::Mat;
use glam::{DMat3, DVec3};

/// `x ← blocks[g] x` on each rotation group's three dofs (`transpose`: `blocks[g]ᵀ x`); the
/// other dofs are left (their block is the identity).
fn apply_groups(blocks: &[DMat3], groups: &[usize], transpose: bool, x: &mut [f64]) {
    for (b, &g) in blocks.iter().zip(groups) {
        let v = DVec3::new(x[g], x[g + 1], x[g + 2]);
        let out = if transpose { b.transpose() * v } else { *b * v };
        x[g..g + 3].copy_from_slice(&out.to_array());
    }
}

impl Sample {
    /// B_{t+1} of constraint t (1..T−1) per rotation group, or its inverse.
    fn next_blocks<'a>(&'a self, shape: &Shape, t: usize, inverse: bool) -> &'a [DMat3] {
        let ng = shape.ng();
        let blocks = if inverse {
            &self.b_next_inv
        } else {
            &self.b_next
        };
        &blocks[(t - 1) * ng..t * ng]
    }

    /// `A x = b` (b over constraints 1..T−1, x over knots 2..T; both nx long).
    fn forward_solve(&self, shape: &Shape, b: &[f64], x: &mut [f64], tmp: &mut [f64]) {
        let (n, h2) = (shape.n(), shape.h * shape.h);
        for t in 1..shape.horizon() {
            let rhs = &mut tmp[..n];
            rhs.copy_from_slice(&b[(t - 1) * n..t * n]);
            let blk = (t - 1) * n * n;
            // Known neighbours: x_t (knot t ≥ 2, index t − 2) and x_{t−1} (knot t − 1 ≥ 2).
            if t >= 2 {
                sub_mat_vec(
                    &self.a_mid[blk..blk + n * n],
                    &x[(t - 2) * n..(t - 1) * n],
                    rhs,
                    n,
                );
            }
            if t >= 3 {
                sub_mat_vec(
                    &self.a_prev[blk..blk + n * n],
                    &x[(t - 3) * n..(t - 2) * n],
                    rhs,
                    n,
                );
            }
            cholesky_solve(&self.chol_m[blk..blk + n * n], n, rhs);
            let xt = &mut x[(t - 1) * n..t * n];
            for (xi, r) in xt.iter_mut().zip(rhs.iter()) {
                *xi = h2 * r;
            }
            apply_groups(self.next_blocks(shape, t, true), &shape.groups, false, xt);
        }
    }

    /// `Aᵀ y = g` (g over knots 2..T, y over constraints 1..T−1), with g zero beyond knot
    /// `last` (so y_t = 0 for t ≥ last).
    fn backward_solve(
        &self,
        shape: &Shape,
        g: &[f64],
        y: &mut [f64],
        last: usize,
        tmp: &mut [f64],
    ) {
        let (n, h2, t_max) = (shape.n(), shape.h * shape.h, shape.horizon());
        let last = last.min(t_max);
        if last < 2 {
            y.fill(0.0);
            return;
        }
        y[(last - 1) * n..].fill(0.0);
        // Equation of knot k (2..T): M_{k−1}/h² y_{k−1} + mid_kᵀ y_k + prev_{k+1}ᵀ y_{k+1} = g_k.
        for k in (2..=last).rev() {
            let rhs = &mut tmp[..n];
            rhs.copy_from_slice(&g[(k - 2) * n..(k - 1) * n]);
            if k < t_max {
                let blk = (k - 1) * n * n;
                sub_mat_t_vec(
                    &self.a_mid[blk..blk + n * n],
                    &y[(k - 1) * n..k * n],
                    rhs,
                    n,
                );
            }
            if k + 1 < t_max {
                let blk = k * n * n;
                sub_mat_t_vec(
                    &self.a_prev[blk..blk + n * n],
                    &y[k * n..(k + 1) * n],
                    rhs,
                    n,
                );
            }
            // The block of knot k in constraint k − 1 is M B_k/h²: Bᵀ first, then M.
            apply_groups(
                self.next_blocks(shape, k - 1, true),
                &shape.groups,
                true,
                rhs,
            );
            let blk = (k - 2) * n * n;
            cholesky_solve(&self.chol_m[blk..blk + n * n], n, rhs);
            for (yi, r) in y[(k - 2) * n..(k - 1) * n].iter_mut().zip(rhs.iter()) {
                *yi = h2 * r;
            }
        }
    }

    /// `out = A x` (constraint-shaped).
    pub fn multiply(&self, shape: &Shape, x: &[f64], out: &mut [f64], tmp: &mut [f64]) {
        let (n, ih2) = (shape.n(), 1.0 / (shape.h * shape.h));
        for t in 1..shape.horizon() {
            let blk = (t - 1) * n * n;
            let o = &mut out[(t - 1) * n..t * n];
            // M_t B_{t+1} x_{t+1} / h² = G (Gᵀ B x) / h², G(i, k) at l[i + k n].
            let l = &self.chol_m[blk..blk + n * n];
            let (lt, bx) = tmp[..2 * n].split_at_mut(n);
            bx.copy_from_slice(&x[(t - 1) * n..t * n]);
            apply_groups(self.next_blocks(shape, t, false), &shape.groups, false, bx);
            let xn = &*bx;
            for i in 0..n {
                lt[i] = (i..n).map(|k| l[k + i * n] * xn[k]).sum();
            }
            for i in 0..n {
                o[i] = ih2 * (0..=i).map(|k| l[i + k * n] * lt[k]).sum::<f64>();
            }
            if t >= 2 {
                add_mat_vec(
                    &self.a_mid[blk..blk + n * n],
                    &x[(t - 2) * n..(t - 1) * n],
                    o,
                    n,
                );
            }
            if t >= 3 {
                add_mat_vec(
                    &self.a_prev[blk..blk + n * n],
                    &x[(t - 3) * n..(t - 2) * n],
                    o,
                    n,
                );
            }
        }
    }

    /// `out = Aᵀ y` (variable-shaped).
    pub fn multiply_transpose(&self, shape: &Shape, y: &[f64], out: &mut [f64], tmp: &mut [f64]) {
        let (n, ih2, t_max) = (shape.n(), 1.0 / (shape.h * shape.h), shape.horizon());
        out.fill(0.0);
        for t in 1..t_max {
            let blk = (t - 1) * n * n;
            let yt = &y[(t - 1) * n..t * n];
            let l = &self.chol_m[blk..blk + n * n];
            let lt = &mut tmp[..n];
            for i in 0..n {
                lt[i] = (i..n).map(|k| l[k + i * n] * yt[k]).sum();
            }
            let (lt, my) = tmp[..2 * n].split_at_mut(n);
            for i in 0..n {
                my[i] = ih2 * (0..=i).map(|k| l[i + k * n] * lt[k]).sum::<f64>();
            }
            apply_groups(self.next_blocks(shape, t, false), &shape.groups, true, my);
            let o = &mut out[(t - 1) * n..t * n];
            for (oi, mi) in o.iter_mut().zip(my.iter()) {
                *oi += mi;
            }
            if t >= 2 {
                let o = &mut out[(t - 2) * n..(t - 1) * n];
                add_mat_t_vec(&self.a_mid[blk..blk + n * n], yt, o, n);
            }
            if t >= 3 {
                let o = &mut out[(t - 3) * n..(t - 2) * n];
                add_mat_t_vec(&self.a_prev[blk..blk + n * n], yt, o, n);
            }
        }
    }

    /// Adds `coef · (Tᵀ e_i)` into the variable-shaped `g` (pinned knots dropped).
    fn add_task_row_transpose(&self, shape: &Shape, i: usize, coef: f64, g: &mut [f64]) {
        let n = shape.n();
        let k = shape.rows[i].knot;
        let jac = &self.task_jac[i * 2 * n..(i + 1) * 2 * n];
        if k >= 2 {
            for c in 0..n {
                g[(k - 2) * n + c] += coef * jac[c];
            }
        }
        if k >= 3 {
            for c in 0..n {
                g[(k - 3) * n + c] += coef * jac[n + c];
            }
        }
    }

    /// (T x)_i for the variable-shaped x.
    fn task_row_times(&self, shape: &Shape, i: usize, x: &[f64]) -> f64 {
        let n = shape.n();
        let k = shape.rows[i].knot;
        let jac = &self.task_jac[i * 2 * n..(i + 1) * 2 * n];
        let mut acc = 0.0;
        if k >= 2 {
            acc += (0..n).map(|c| jac[c] * x[(k - 2) * n + c]).sum::<f64>();
        }
        if k >= 3 {
            acc += (0..n).map(|c| jac[n + c] * x[(k - 3) * n + c]).sum::<f64>();
        }
        acc
    }

    /// Schur pieces after a linearization, for damping `mu` (see the module doc): C, w, and
    /// this sample's Qᵀ block (`qt`, column-major (T−1)·nu × m: column i contiguous). The
    /// damping adds `μ σ² |A δx − B δu|²`, which is the undamped elimination with
    /// σ'² = (1 + μ) σ² and d' = d/(1 + μ). Fails when C cannot be formed (non-finite data).
    pub fn eliminate(
        &mut self,
        shape: &Shape,
        rho: f64,
        mu: f64,
        qt: &mut [f64],
        s: &mut Scratch,
    ) -> Result<(), EnsembleError> {
        let (n, nx, m, nu, ndu) = (shape.n(), shape.nx(), shape.m(), shape.nu(), shape.ndu());
        let sigma2 = (1.0 + mu) * shape.sigma2(rho);
        for i in 0..m {
            s.g.fill(0.0);
            self.add_task_row_transpose(shape, i, 1.0, &mut s.g);
            let (y, tmp) = (&mut s.y[i * nx..(i + 1) * nx], &mut s.tmp);
            self.backward_solve(shape, &s.g, y, shape.rows[i].knot, tmp);
        }
        // r̃ = r_T − Yᵀd'.
        for i in 0..m {
            let yi = &s.y[i * nx..(i + 1) * nx];
            let gd: f64 = (0..nx).map(|r| yi[r] * self.shifted(shape, rho, r)).sum();
            s.row[i] = self.task_r[i] - gd / (1.0 + mu);
        }
        // C Cᵀ = I + YᵀY/σ'² from the QR factorization of [Y/σ'; I] (C = Rᵀ), which keeps the
        // accuracy that forming YᵀY would square away when the sensitivities are large.
        let (scale, ld) = (1.0 / sigma2.sqrt(), nx + m);
        for i in 0..m {
            let col = &mut s.w[i * ld..(i + 1) * ld];
            for (x, y) in col.iter_mut().zip(&s.y[i * nx..(i + 1) * nx]) {
                *x = scale * y;
            }
            col[nx..].fill(0.0);
            col[nx + i] = 1.0;
        }
        householder_lower(&mut s.w, ld, m, &mut self.chol_k)
            .map_err(|()| EnsembleError::NonFinite("the task sensitivities".into()))?;
        lower_solve(&self.chol_k, m, &mut s.row);
        self.w.copy_from_slice(&s.row[..m]);
        // P[i, (t, k)] = gear_k y_i[t, joint_k];  Q = C⁻¹ P, stored transposed.
        for col in 0..ndu {
            let (t, a) = (col / nu, col % nu);
            let p = &mut s.tmp[..m];
            for (i, pi) in p.iter_mut().enumerate() {
                *pi = shape.layout.gear[a] * s.y[i * nx + t * n + shape.layout.actuated_joint[a]];
            }
            lower_solve(&self.chol_k, m, p);
            for i in 0..m {
                qt[i * ndu + col] = p[i];
            }
        }
        Ok(())
    }

    /// Back-substitution after [`eliminate`](Self::eliminate) with the same `mu`: the
    /// configuration step `dx` for the control step `du`, given this sample's Qᵀ block. Returns
    /// this sample's part of the undamped model change, Σ over its rows of (Jδ)(2r + Jδ).
    pub fn back_substitute(
        &mut self,
        shape: &Shape,
        rho: f64,
        mu: f64,
        qt: &[f64],
        du: &[f64],
        s: &mut Scratch,
    ) -> f64 {
        let (n, nx, m, nu, ndu) = (shape.n(), shape.nx(), shape.m(), shape.nu(), shape.ndu());
        let sigma2 = shape.sigma2(rho);
        // α = −C⁻ᵀ (w + Q δu)/σ'² (zero on the feasible path, σ = ∞).
        let alpha = &mut s.row[..m];
        for i in 0..m {
            let q_du: f64 = qt[i * ndu..(i + 1) * ndu]
                .iter()
                .zip(du)
                .map(|(a, b)| a * b)
                .sum();
            alpha[i] = -(self.w[i] + q_du) / ((1.0 + mu) * sigma2);
        }
        lower_transpose_solve(&self.chol_k, m, alpha);
        // z = A⁻ᵀ Tᵀ α;  z' = z − d' = A δx − B δu.
        s.g.fill(0.0);
        let last = shape.rows.iter().map(|r| r.knot).max().unwrap_or(0);
        for i in 0..m {
            let a_i = s.row[i];
            self.add_task_row_transpose(shape, i, a_i, &mut s.g);
        }
        let (z, tmp) = (&mut s.b, &mut s.tmp);
        self.backward_solve(shape, &s.g, z, last, tmp);
        let mut change = 0.0;
        for (r, zr) in z.iter_mut().enumerate().take(nx) {
            let d = self.shifted(shape, rho, r);
            *zr -= d / (1.0 + mu);
            // Dynamics row σ d, with Jδ = σ z' (on the feasible path these rows are not in
            // the merit: the trial point is re-simulated).
            if !shape.feasible {
                change += sigma2 * *zr * (2.0 * d + *zr);
            }
        }
        // δx = A⁻¹(z' + B δu).
        for t in 0..shape.horizon() - 1 {
            for (a, &j) in shape.layout.actuated_joint.iter().enumerate() {
                z[t * n + j] += shape.layout.gear[a] * du[t * nu + a];
            }
        }
        let mut dx = std::mem::take(&mut self.dx);
        self.forward_solve(shape, &s.b, &mut dx, &mut s.tmp);
        self.dx = dx;
        for i in 0..m {
            let jd = self.task_row_times(shape, i, &self.dx);
            change += jd * (2.0 * self.task_r[i] + jd);
        }
        change
    }

    /// Half the merit gradient in x, in its two parts: σ² Aᵀ d (dynamics rows) into `dynamics`
    /// and Tᵀ r_T (task rows) into `task` (variable-shaped).
    pub fn gradient(
        &self,
        shape: &Shape,
        rho: f64,
        dynamics: &mut [f64],
        task: &mut [f64],
        s: &mut Scratch,
    ) {
        let sigma2 = if shape.hard() { rho } else { shape.soft_weight };
        for r in 0..shape.nx() {
            s.b[r] = sigma2 * self.shifted(shape, rho, r);
        }
        self.multiply_transpose(shape, &s.b, dynamics, &mut s.tmp);
        task.fill(0.0);
        for i in 0..shape.m() {
            self.add_task_row_transpose(shape, i, self.task_r[i], task);
        }
    }
}

/// Dense copy of one sample's Jacobian blocks (for tests): A (nx × nx) and T (m × nx).
pub(crate) fn dense_blocks(shape: &Shape, sample: &Sample) -> (Mat<f64>, Mat<f64>) {
    let nx = shape.nx();
    let mut s_tmp = vec![0.0; 2 * shape.n()];
    let mut a = Mat::zeros(nx, nx);
    let mut e = vec![0.0; nx];
    let mut col = vec![0.0; nx];
    for j in 0..nx {
        e.fill(0.0);
        e[j] = 1.0;
        sample.multiply(shape, &e, &mut col, &mut s_tmp);
        for i in 0..nx {
            a[(i, j)] = col[i];
        }
    }
    let mut t = Mat::zeros(shape.m(), nx);
    for i in 0..shape.m() {
        for j in 0..nx {
            e.fill(0.0);
            e[j] = 1.0;
            t[(i, j)] = sample.task_row_times(shape, i, &e);
        }
    }
    (a, t)
}

fn sub_mat_vec(a: &[f64], x: &[f64], out: &mut [f64], n: usize) {
    for i in 0..n {
        out[i] -= (0..n).map(|k| a[i * n + k] * x[k]).sum::<f64>();
    }
}

fn add_mat_vec(a: &[f64], x: &[f64], out: &mut [f64], n: usize) {
    for i in 0..n {
        out[i] += (0..n).map(|k| a[i * n + k] * x[k]).sum::<f64>();
    }
}

fn sub_mat_t_vec(a: &[f64], y: &[f64], out: &mut [f64], n: usize) {
    for k in 0..n {
        let yk = y[k];
        if yk != 0.0 {
            for i in 0..n {
                out[i] -= a[k * n + i] * yk;
            }
        }
    }
}

fn add_mat_t_vec(a: &[f64], y: &[f64], out: &mut [f64], n: usize) {
    for k in 0..n {
        let yk = y[k];
        for i in 0..n {
            out[i] += a[k * n + i] * yk;
        }
    }
}

/// From W ((ld × m), column-major, overwritten) of full column rank, the lower-triangular
/// row-major m × m matrix `c = Rᵀ` of its QR factorization, so that `c cᵀ = WᵀW`, with a
/// positive diagonal. Householder reflections (Golub & Van Loan, *Matrix Computations*, §5.2.1):
/// backward stable, unlike the Cholesky factor of the formed WᵀW.
fn householder_lower(w: &mut [f64], ld: usize, m: usize, c: &mut [f64]) -> Result<(), ()> {
    c.fill(0.0);
    for j in 0..m {
        let (left, right) = w.split_at_mut((j + 1) * ld);
        let v = &mut left[j * ld + j..];
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            return Err(());
        }
        let beta = if v[0] > 0.0 { -norm } else { norm };
        v[0] -= beta;
        let tau = 2.0 / v.iter().map(|x| x * x).sum::<f64>();
        // R[j][j] = beta; row j is flipped so that the diagonal is positive.
        let sign = if beta < 0.0 { -1.0 } else { 1.0 };
        c[j * m + j] = sign * beta;
        for k in j + 1..m {
            let col = &mut right[(k - j - 1) * ld + j..(k - j) * ld];
            let s = tau * v.iter().zip(col.iter()).map(|(a, b)| a * b).sum::<f64>();
            col.iter_mut()
                .zip(v.iter())
                .for_each(|(x, vi)| *x -= s * vi);
            c[k * m + j] = sign * col[0];
        }
    }
    Ok(())
}

/// `L y = b` in place (L lower, row-major m × m).
fn lower_solve(l: &[f64], m: usize, b: &mut [f64]) {
    for i in 0..m {
        let s: f64 = (0..i).map(|k| l[i * m + k] * b[k]).sum();
        b[i] = (b[i] - s) / l[i * m + i];
    }
}

/// `Lᵀ x = b` in place.
fn lower_transpose_solve(l: &[f64], m: usize, b: &mut [f64]) {
    for i in (0..m).rev() {
        let s: f64 = (i + 1..m).map(|k| l[k * m + i] * b[k]).sum();
        b[i] = (b[i] - s) / l[i * m + i];
    }
}
