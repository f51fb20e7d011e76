//! Recursive least squares with forgetting: the parameters updated after every sample, cheap
//! enough to run at every control step (O(p² nv) per update, p = 10 per body).
//!
//! The estimate is the correction δ = π − π_prior with a Gaussian prior δ ~ N(0, P₀),
//! P₀ = diag(σ²) with σ per body `spread · [m, m ℓ, m ℓ, m ℓ, m ℓ², …]` (m the prior's mass, ℓ
//! its radius of gyration or centre-of-mass offset, whichever is larger, at least 1 cm). Each
//! sample's nv rows `Y δ = τ − τ_prior` update it by the textbook multi-output rule
//!
//! ```text
//!     S = λ 1 + Y P Yᵀ,   K = P Yᵀ S⁻¹,   δ += K (r − Y δ),   P = (P − K Y P) / λ
//! ```
//!
//! With λ = 1 this is exactly the minimizer of `‖Y δ − r‖² + δᵀ P₀⁻¹ δ` over the samples seen;
//! λ < 1 forgets old samples geometrically (a time-varying model), at the price of P growing
//! along directions the motion does not excite.

use super::regressor::{Regressor, PER_BODY};
use super::{IdentifyError, Sample};
use crate::linalg::dense::{cholesky_in_place, cholesky_solve};
use crate::model::Model;

/// How the recursive estimate weighs the prior and old samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecursiveSettings {
    /// λ in (0, 1]: each update scales the weight of the samples before it by λ (1: no
    /// forgetting).
    pub forgetting: f64,
    /// The prior's relative standard deviation (1: a parameter is as uncertain as its size).
    pub prior_spread: f64,
}

impl Default for RecursiveSettings {
    fn default() -> Self {
        RecursiveSettings {
            forgetting: 1.0,
            prior_spread: 1.0,
        }
    }
}

/// The running estimate of a model's inertial parameters.
pub struct RecursiveIdentification {
    regressor: Regressor,
    deviations: Vec<f64>,
    forgetting: f64,
    /// δ = π − π_prior.
    delta: Vec<f64>,
    /// P, p × p row-major.
    covariance: Vec<f64>,
    samples: usize,
    scratch: Scratch,
}

/// The buffers of one update, sized once.
struct Scratch {
    /// P Yᵀ, p × nv.
    pyt: Vec<f64>,
    /// S = λ1 + Y P Yᵀ and then its Cholesky factor, nv × nv.
    s: Vec<f64>,
    /// K = P Yᵀ S⁻¹, p × nv.
    gain: Vec<f64>,
    /// r − Y δ, nv.
    innovation: Vec<f64>,
}

impl RecursiveIdentification {
    /// Starts at `prior`'s parameters. Fails for a fluid medium or settings out of range.
    pub fn new(prior: &Model, settings: &RecursiveSettings) -> Result<Self, IdentifyError> {
        let RecursiveSettings {
            forgetting,
            prior_spread,
        } = *settings;
        if !(forgetting > 0.0 && forgetting <= 1.0) {
            return Err(IdentifyError::Setting {
                name: "forgetting",
                value: forgetting,
            });
        }
        if !(prior_spread.is_finite() && prior_spread > 0.0) {
            return Err(IdentifyError::Setting {
                name: "prior_spread",
                value: prior_spread,
            });
        }
        let regressor = Regressor::new(prior)?;
        let deviations = prior_deviations(prior, prior_spread);
        let p = deviations.len();
        let mut covariance = vec![0.0; p * p];
        for (k, s) in deviations.iter().enumerate() {
            covariance[k * p + k] = s * s;
        }
        Ok(RecursiveIdentification {
            regressor,
            deviations,
            forgetting,
            delta: vec![0.0; p],
            covariance,
            samples: 0,
            scratch: Scratch {
                pyt: vec![0.0; p * prior.nv()],
                s: vec![0.0; prior.nv() * prior.nv()],
                gain: vec![0.0; p * prior.nv()],
                innovation: vec![0.0; prior.nv()],
            },
        })
    }

    /// The prior's standard deviation per parameter (P₀ = diag(σ²)).
    pub fn prior_deviations(&self) -> &[f64] {
        &self.deviations
    }

    /// The current parameter estimate π (10 per body).
    pub fn parameters(&self) -> Vec<f64> {
        self.regressor
            .parameters()
            .iter()
            .zip(&self.delta)
            .map(|(p, d)| p + d)
            .collect()
    }

    /// Samples seen.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Updates the estimate with one sample. Fails on wrong lengths or numbers that are not
    /// finite (the estimate is unchanged then).
    pub fn update(&mut self, sample: Sample<'_>) -> Result<(), IdentifyError> {
        let nv = self.regressor.model().nv();
        sample.check(nv)?;
        self.regressor.at(sample.q, sample.v, sample.a)?;
        let tau = sample.tau;
        let p = self.delta.len();
        let (y, model_tau) = (self.regressor.y(), self.regressor.tau());
        let cov = &self.covariance;
        let Scratch {
            pyt,
            s,
            gain,
            innovation,
        } = &mut self.scratch;
        // P Yᵀ (p × nv, row-major) and S = λ1 + Y P Yᵀ (nv × nv).
        for i in 0..p {
            for j in 0..nv {
                pyt[i * nv + j] = (0..p).map(|k| cov[i * p + k] * y[j * p + k]).sum();
            }
        }
        for i in 0..nv {
            for j in 0..nv {
                s[i * nv + j] = (0..p).map(|k| y[i * p + k] * pyt[k * nv + j]).sum::<f64>()
                    + if i == j { self.forgetting } else { 0.0 };
            }
        }
        if cholesky_in_place(s, nv).is_err() {
            return Err(IdentifyError::Factorization);
        }
        // The gain K = P Yᵀ S⁻¹ row by row (S is symmetric).
        gain.copy_from_slice(pyt);
        for row in gain.chunks_exact_mut(nv) {
            cholesky_solve(s, nv, row);
        }
        // δ += K (r − Y δ), with the innovation of the estimate before the update.
        for (j, e) in innovation.iter_mut().enumerate() {
            let predicted: f64 = (0..p).map(|k| y[j * p + k] * self.delta[k]).sum();
            *e = tau[j] - model_tau[j] - predicted;
        }
        for (d, k) in self.delta.iter_mut().zip(gain.chunks_exact(nv)) {
            *d += k
                .iter()
                .zip(innovation.iter())
                .map(|(k, e)| k * e)
                .sum::<f64>();
        }
        // P −= K (P Yᵀ)ᵀ, then symmetrized and divided by λ.
        for i in 0..p {
            for k in 0..p {
                let update: f64 = (0..nv).map(|j| gain[i * nv + j] * pyt[k * nv + j]).sum();
                self.covariance[i * p + k] -= update;
            }
        }
        for i in 0..p {
            for k in 0..i {
                let mean = 0.5 * (self.covariance[i * p + k] + self.covariance[k * p + i]);
                self.covariance[i * p + k] = mean;
                self.covariance[k * p + i] = mean;
            }
        }
        if self.forgetting < 1.0 {
            let inv = 1.0 / self.forgetting;
            self.covariance.iter_mut().for_each(|c| *c *= inv);
        }
        self.samples += 1;
        Ok(())
    }

    /// The inverse dynamics τ at (q, v, a) under the current estimate (the prior's passive
    /// terms included), into `tau` (nv).
    pub fn predict(
        &mut self,
        q: &[f64],
        v: &[f64],
        a: &[f64],
        tau: &mut [f64],
    ) -> Result<(), IdentifyError> {
        let nv = self.regressor.model().nv();
        if tau.len() != nv {
            return Err(IdentifyError::Length {
                argument: "tau",
                expected: nv,
                actual: tau.len(),
            });
        }
        self.regressor.at(q, v, a)?;
        let rows = self.regressor.y().chunks_exact(self.delta.len());
        for ((t, row), model_tau) in tau.iter_mut().zip(rows).zip(self.regressor.tau()) {
            *t = model_tau + row.iter().zip(&self.delta).map(|(y, d)| y * d).sum::<f64>();
        }
        Ok(())
    }
}

/// σ per parameter: `spread · [m, m ℓ ×3, m ℓ² ×6]` per body (see the module docs); a massless
/// body takes the mean body mass.
fn prior_deviations(model: &Model, spread: f64) -> Vec<f64> {
    let mean_mass = (model.total_mass() / model.bodies.len().max(1) as f64).max(1e-6);
    let mut out = Vec::with_capacity(PER_BODY * model.bodies.len());
    for body in &model.bodies {
        let m = if body.mass > 0.0 {
            body.mass
        } else {
            mean_mass
        };
        let trace = body.inertia.x_axis.x + body.inertia.y_axis.y + body.inertia.z_axis.z;
        let gyration = (trace.max(0.0) / (2.0 * m)).sqrt();
        let l = gyration.max(body.com.length()).max(0.01);
        out.push(spread * m);
        out.extend([spread * m * l; 3]);
        out.extend([spread * m * l * l; 6]);
    }
    out
}
