//! Least-squares identification of the inertial parameters from samples (q, v, a, τ).
//!
//! Each sample gives nv rows `Y δ = τ − τ_prior`, δ = π − π_prior the correction to the prior
//! model's parameters (so armature, damping, springs and tendons, which the regressor does not
//! carry, cancel out). The rows are folded into the triangular factor R of `[Y | r]` as they
//! come (QR of R stacked on the new rows), so memory stays (p + 1)² whatever the count.
//!
//! At the end the columns of R are scaled to unit norm (D) — the rank decision must not depend
//! on the parameters' units — and the thin SVD `R D = U S Vᵀ` reveals the base parameters: the
//! r singular values above `rank_tolerance · s_max` span the combinations the data determine.
//! The estimate is
//!
//! ```text
//!     δ = D Σ_i v_i s_i / (s_i² + w) (u_iᵀ z)        over the r kept directions
//! ```
//!
//! that is, with w = 0 the least-squares fit closest to the prior in the scaled norm (the
//! combinations the data cannot see keep the prior's values), with w > 0 Tikhonov
//! regularization toward the prior: the squared τ that each parameter's deviation would cause on
//! its own (its column's mean square) weighed by w against the mean squared residual per row.

use super::regressor::{with_parameters, Regressor};
use super::{IdentifyError, Sample};
use crate::model::Model;
use faer::Mat;

/// Rows gathered before they are folded into the factor.
const CHUNK_ROWS: usize = 512;

/// A regressor column whose norm is below this times the largest column's carries no
/// information (rounding only).
const ZERO_COLUMN: f64 = 1e-10;

/// A parameter counts as identifiable on its own when its unit vector's component in the null
/// space (scaled coordinates) is below this: rounding, not a direction the data miss.
const NULL_COMPONENT: f64 = 1e-6;

/// What [`Identification::fit`] needs beyond the samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitSettings {
    /// Weight of the pull toward the prior (0: only along what the data cannot see).
    pub prior_weight: f64,
    /// Singular values of the column-scaled regressor below this times the largest count as
    /// zero (directions the data do not determine).
    pub rank_tolerance: f64,
}

impl Default for FitSettings {
    fn default() -> Self {
        FitSettings {
            prior_weight: 0.0,
            rank_tolerance: 1e-10,
        }
    }
}

/// The identified parameters and how well they explain the samples.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    /// π, 10 per body ([`super::PER_BODY`] order).
    pub parameters: Vec<f64>,
    /// Per parameter: whether the samples determine it on its own (not only in a combination
    /// with others); the rest keep (a combination with) the prior's value.
    pub identifiable: Vec<bool>,
    /// How many independent combinations the samples determine (the base parameters).
    pub rank: usize,
    /// Root mean square of `Y π − (τ − passive)` over the rows, N·m or N.
    pub rms_residual: f64,
    /// `‖Y π − (τ − passive)‖ / ‖τ − passive‖` (0 when τ − passive is zero).
    pub relative_residual: f64,
}

impl Fit {
    /// The prior model with the identified inertials ([`with_parameters`]): fails when a body's
    /// identified parameters are not physically consistent.
    pub fn model(&self, prior: &Model) -> Result<Model, IdentifyError> {
        with_parameters(prior, &self.parameters)
    }
}

/// Samples gathered for a least-squares fit of the inertial parameters of a prior model.
pub struct Identification {
    regressor: Regressor,
    /// Rows of `[Y | r]` not yet folded, row-major, p + 1 wide.
    pending: Vec<f64>,
    /// The triangular factor of every folded row of `[Y | r]`.
    factor: Mat<f64>,
    rows: usize,
    samples: usize,
    /// ‖τ − passive‖² over the rows.
    target_norm2: f64,
}

impl Identification {
    /// An empty fit for `prior`'s parameters (the model also gives the tree and the passive
    /// terms). Fails for a model with a fluid medium.
    pub fn new(prior: &Model) -> Result<Self, IdentifyError> {
        let regressor = Regressor::new(prior)?;
        let width = regressor.parameters().len() + 1;
        Ok(Identification {
            regressor,
            pending: Vec::with_capacity(CHUNK_ROWS * width),
            factor: Mat::zeros(0, width),
            rows: 0,
            samples: 0,
            target_norm2: 0.0,
        })
    }

    /// Number of parameters p (10 per body).
    pub fn parameter_count(&self) -> usize {
        self.regressor.parameters().len()
    }

    /// Samples added so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Rows added so far (nv per sample).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Adds one sample. Fails on wrong lengths or a number that is not finite; the fit is
    /// unchanged then.
    pub fn add(&mut self, sample: Sample<'_>) -> Result<(), IdentifyError> {
        sample.check(self.regressor.model().nv())?;
        self.regressor.at(sample.q, sample.v, sample.a)?;
        let tau = sample.tau;
        let (p, regressor) = (self.parameter_count(), &self.regressor);
        let rows = regressor
            .y()
            .chunks_exact(p)
            .zip(tau.iter().zip(regressor.tau()));
        for (row, (measured, prior)) in rows {
            let prior_rigid: f64 = row
                .iter()
                .zip(regressor.parameters())
                .map(|(y, pi)| y * pi)
                .sum();
            // τ − passive, the passive part being the prior's τ less its rigid-body part.
            let target = measured - (prior - prior_rigid);
            self.target_norm2 += target * target;
            self.pending.extend_from_slice(row);
            self.pending.push(measured - prior);
        }
        self.rows += tau.len();
        self.samples += 1;
        if self.pending.len() >= CHUNK_ROWS * (p + 1) {
            self.fold();
        }
        Ok(())
    }

    /// Folds the pending rows into the factor.
    fn fold(&mut self) {
        let width = self.parameter_count() + 1;
        let pending = self.pending.len() / width;
        if pending == 0 {
            return;
        }
        let held = self.factor.nrows();
        let stacked = Mat::from_fn(held + pending, width, |i, j| {
            if i < held {
                self.factor[(i, j)]
            } else {
                self.pending[(i - held) * width + j]
            }
        });
        self.factor = stacked.qr().thin_R().to_owned();
        self.pending.clear();
    }

    /// The least-squares fit of everything added so far (see the module docs).
    pub fn fit(&mut self, settings: &FitSettings) -> Result<Fit, IdentifyError> {
        let FitSettings {
            prior_weight,
            rank_tolerance,
        } = *settings;
        if !(prior_weight.is_finite() && prior_weight >= 0.0) {
            return Err(IdentifyError::Setting {
                name: "prior_weight",
                value: prior_weight,
            });
        }
        if !(rank_tolerance.is_finite() && rank_tolerance > 0.0 && rank_tolerance < 1.0) {
            return Err(IdentifyError::Setting {
                name: "rank_tolerance",
                value: rank_tolerance,
            });
        }
        if self.samples == 0 {
            return Err(IdentifyError::NoSamples);
        }
        self.fold();
        let p = self.parameter_count();
        let r = &self.factor;
        let k = r.nrows();
        // Column scales: 1 / ‖Y_j‖ (the factor's column norms are the regressor's). A column
        // at rounding level (a body's mass on its own rotation axis, say) is zero: scaled to
        // unit norm, its rounding noise would pass for a direction the data determine.
        let norms: Vec<f64> = (0..p)
            .map(|j| (0..k).map(|i| r[(i, j)] * r[(i, j)]).sum::<f64>().sqrt())
            .collect();
        let largest = norms.iter().copied().fold(0.0, f64::max);
        let scale: Vec<f64> = norms
            .iter()
            .map(|&n| {
                if n > ZERO_COLUMN * largest {
                    1.0 / n
                } else {
                    0.0
                }
            })
            .collect();
        let scaled = Mat::from_fn(k, p, |i, j| r[(i, j)] * scale[j]);
        let z: Vec<f64> = (0..k).map(|i| r[(i, p)]).collect();
        // The full SVD: V is p × p even with fewer rows than parameters, so its columns past
        // the kept ones span the whole null space.
        let svd = scaled.svd().map_err(|_| IdentifyError::Factorization)?;
        let (u, vt, s) = (svd.U(), svd.V(), svd.S().column_vector());
        let s_max = (0..s.nrows()).map(|i| s[i]).fold(0.0, f64::max);
        let kept: Vec<usize> = (0..s.nrows())
            .filter(|&i| s_max > 0.0 && s[i] > rank_tolerance * s_max)
            .collect();
        let mut y = vec![0.0; p];
        for &i in &kept {
            let uz: f64 = (0..k).map(|row| u[(row, i)] * z[row]).sum();
            let gain = s[i] / (s[i] * s[i] + prior_weight) * uz;
            for (j, yj) in y.iter_mut().enumerate() {
                *yj += gain * vt[(j, i)];
            }
        }
        // Parameter j is determined on its own when no direction the data miss moves it: e_j
        // has no component in the null space (V's columns past the kept ones, and all of them
        // for a parameter whose column is zero).
        let identifiable = (0..p)
            .map(|j| {
                let missed: f64 = (0..p)
                    .filter(|i| !kept.contains(i))
                    .map(|i| vt[(j, i)] * vt[(j, i)])
                    .sum();
                scale[j] > 0.0 && missed.sqrt() <= NULL_COMPONENT
            })
            .collect();
        // ‖R D y − z‖ is the residual of the rows (Q has orthonormal columns).
        let residual2: f64 = (0..k)
            .map(|i| {
                let fitted: f64 = (0..p).map(|j| scaled[(i, j)] * y[j]).sum();
                (fitted - z[i]).powi(2)
            })
            .sum();
        let parameters = self
            .regressor
            .parameters()
            .iter()
            .zip(y.iter().zip(&scale))
            .map(|(pi, (yj, d))| pi + d * yj)
            .collect();
        Ok(Fit {
            parameters,
            identifiable,
            rank: kept.len(),
            rms_residual: (residual2 / self.rows as f64).sqrt(),
            relative_residual: if self.target_norm2 > 0.0 {
                (residual2 / self.target_norm2).sqrt()
            } else {
                0.0
            },
        })
    }
}
