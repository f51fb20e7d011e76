//! Judging plans: execute a control trajectory open loop on held-out models, measure the task
//! error at the final knot, summarize the distribution, and compare two plans by the ratio of
//! their median errors with a paired bootstrap interval (Efron & Tibshirani, *An Introduction to
//! the Bootstrap*, 1993, ch. 13: percentile interval).

use crate::dynamics::configuration::differentiate;
use crate::dynamics::simulate::{simulate_batch, OpenLoop};
use crate::dynamics::unchecked::{forward_kinematics, site_position};
use crate::dynamics::Workspace;
use crate::model::Model;
use crate::problem::Problem;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::sync::Arc;

/// What "task error" means for a problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorMeasure {
    /// Mean distance (m) of the sites targeted at knot T to their targets.
    Site,
    /// `sqrt(Σ (q_T,i − q*_i)² + Σ (v_T,i − v*_i)²)` over the coordinates that the
    /// configuration and velocity targets at knot T weight (unweighted: metres, radians, per s).
    /// With ball or free joints the differences are tangent (`q_T ⊖ q*`, `(q_T ⊖ q_{T−1})/h`).
    State,
}

impl ErrorMeasure {
    /// Site error when the problem targets a site at knot T, else the final-state error.
    pub fn for_problem(problem: &Problem) -> Self {
        if problem
            .site_targets
            .iter()
            .any(|s| s.knot == problem.horizon)
        {
            ErrorMeasure::Site
        } else {
            ErrorMeasure::State
        }
    }

    /// The error of trajectory `q` ((T+1) × nq) on `model`.
    pub fn error(self, problem: &Problem, model: &Model, q: &[f64]) -> f64 {
        let (n, t, h) = (model.nq(), problem.horizon, problem.timestep);
        let nv = model.nv();
        if q.len() != (t + 1) * n || q.iter().any(|x| !x.is_finite()) {
            return f64::INFINITY;
        }
        let q_t = &q[t * n..(t + 1) * n];
        match self {
            ErrorMeasure::Site => {
                let mut ws = Workspace::new(model);
                forward_kinematics(model, &mut ws, q_t);
                let targets: Vec<_> = problem
                    .site_targets
                    .iter()
                    .filter(|s| s.knot == t)
                    .collect();
                let total: f64 = targets
                    .iter()
                    .map(|s| {
                        (site_position(model, &ws, s.site) - glam::DVec3::from_array(s.pos))
                            .length()
                    })
                    .sum();
                total / targets.len().max(1) as f64
            }
            ErrorMeasure::State if !model.is_scalar() => {
                let (mut sum, mut d) = (0.0, vec![0.0; nv]);
                let q_prev = &q[(t - 1) * n..t * n];
                for s in problem.configuration_targets.iter().filter(|s| s.knot == t) {
                    differentiate(model, &s.target, q_t, 1.0, &mut d);
                    sum += weighted_squares(&s.weights, &d, None);
                }
                for s in problem.velocity_targets.iter().filter(|s| s.knot == t) {
                    differentiate(model, q_prev, q_t, h, &mut d);
                    sum += weighted_squares(&s.weights, &d, Some(&s.target));
                }
                sum.sqrt()
            }
            ErrorMeasure::State => {
                let mut sum = 0.0;
                for s in problem.configuration_targets.iter().filter(|s| s.knot == t) {
                    for i in (0..n).filter(|&i| s.weights[i] > 0.0) {
                        sum += (q_t[i] - s.target[i]).powi(2);
                    }
                }
                for s in problem.velocity_targets.iter().filter(|s| s.knot == t) {
                    for i in (0..n).filter(|&i| s.weights[i] > 0.0) {
                        let v = (q_t[i] - q[(t - 1) * n + i]) / h;
                        sum += (v - s.target[i]).powi(2);
                    }
                }
                sum.sqrt()
            }
        }
    }
}

/// Σ (d_i − target_i)² over the dofs i with a positive weight (target zero when `None`).
fn weighted_squares(weights: &[f64], d: &[f64], target: Option<&[f64]>) -> f64 {
    (0..d.len())
        .filter(|&i| weights[i] > 0.0)
        .map(|i| (d[i] - target.map_or(0.0, |x| x[i])).powi(2))
        .sum()
}

/// Executes controls `u` ((T−1) × nu) open loop from the problem's pinned start on every model;
/// a simulation that fails gives NaN configurations (and an infinite error).
pub fn execute(problem: &Problem, models: &[Arc<Model>], u: &[f64]) -> Vec<Vec<f64>> {
    let n = problem.model.nq();
    let start = |k: usize| {
        problem
            .pins
            .iter()
            .rev()
            .find(|p| p.knot == k)
            .map_or_else(|| vec![0.0; n], |p| p.q.clone())
    };
    let (t, h) = (problem.horizon, problem.timestep);
    let (q0, q1) = (start(0), start(1));
    let run = OpenLoop {
        q0: &q0,
        q1: &q1,
        u,
        h,
        horizon: t,
    };
    simulate_batch(models, run)
        .into_iter()
        .map(|r| r.unwrap_or_else(|_| vec![f64::NAN; (t + 1) * n]))
        .collect()
}

/// Median, quartiles, worst and mean of a list of errors.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// The 0.5-[`quantile`].
    pub median: f64,
    /// The 0.25-quantile.
    pub lower_quartile: f64,
    /// The 0.75-quantile.
    pub upper_quartile: f64,
    /// The largest error.
    pub worst: f64,
    /// The arithmetic mean.
    pub mean: f64,
}

/// The p-quantile (0 ≤ p ≤ 1) of sorted values, linearly interpolated (type 7 of Hyndman & Fan).
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let x = p.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (i, frac) = (x.floor() as usize, x - x.floor());
    let next = sorted[(i + 1).min(sorted.len() - 1)];
    if frac == 0.0 {
        sorted[i]
    } else {
        sorted[i] + frac * (next - sorted[i])
    }
}

impl Summary {
    /// The summary of `values` (in any order).
    pub fn of(values: &[f64]) -> Self {
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        Summary {
            median: quantile(&v, 0.5),
            lower_quartile: quantile(&v, 0.25),
            upper_quartile: quantile(&v, 0.75),
            worst: v.last().copied().unwrap_or(f64::NAN),
            mean: v.iter().sum::<f64>() / v.len().max(1) as f64,
        }
    }
}

/// `median(robust) / median(nominal)` with a percentile bootstrap interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RatioInterval {
    /// The ratio of the medians of the full lists.
    pub ratio: f64,
    /// Lower end of the percentile interval.
    pub lower: f64,
    /// Upper end of the percentile interval.
    pub upper: f64,
    /// Confidence level of [lower, upper], e.g. 0.95.
    pub level: f64,
    /// B: bootstrap resamples drawn.
    pub resamples: usize,
    /// Seed of the resampling.
    pub seed: u64,
}

/// Paired bootstrap of the ratio of medians: both error lists come from the same held-out
/// models, so each resample draws model indices with replacement and takes both plans' errors
/// there. Seeded (ChaCha8).
///
/// # Example
///
/// ```
/// use dircol::ensemble::experiment::median_ratio_interval;
///
/// let nominal: Vec<f64> = (1..=101).map(|i| i as f64).collect();
/// let robust: Vec<f64> = nominal.iter().map(|e| 0.5 * e).collect();
/// let r = median_ratio_interval(&nominal, &robust, 1000, 0.95, 3);
/// assert!((r.ratio - 0.5).abs() < 1e-12 && (r.lower - 0.5).abs() < 1e-12);
/// ```
pub fn median_ratio_interval(
    nominal: &[f64],
    robust: &[f64],
    resamples: usize,
    level: f64,
    seed: u64,
) -> RatioInterval {
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        quantile(v, 0.5)
    };
    let len = nominal.len().min(robust.len());
    let ratio = median(&mut robust[..len].to_vec()) / median(&mut nominal[..len].to_vec());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut ratios = Vec::with_capacity(resamples);
    let (mut a, mut b) = (vec![0.0; len], vec![0.0; len]);
    if len > 0 {
        for _ in 0..resamples {
            for k in 0..len {
                let i = rng.random_range(0..len);
                a[k] = nominal[i];
                b[k] = robust[i];
            }
            ratios.push(median(&mut b) / median(&mut a));
        }
    }
    ratios.sort_by(f64::total_cmp);
    let tail = 0.5 * (1.0 - level);
    RatioInterval {
        ratio,
        lower: quantile(&ratios, tail),
        upper: quantile(&ratios, 1.0 - tail),
        level,
        resamples,
        seed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.5), 2.5);
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 1.0), 4.0);
        let s = Summary::of(&[3.0, 1.0, 2.0]);
        assert_eq!((s.median, s.worst, s.mean), (2.0, 3.0, 2.0));
    }

    #[test]
    fn the_interval_contains_the_ratio_and_is_reproducible() {
        let nominal: Vec<f64> = (0..50)
            .map(|i| 1.0 + (i as f64 * 0.7).sin().abs())
            .collect();
        let robust: Vec<f64> = (0..50)
            .map(|i| 0.4 + 0.3 * (i as f64 * 1.3).cos().abs())
            .collect();
        let r = median_ratio_interval(&nominal, &robust, 500, 0.95, 1);
        assert!(r.lower <= r.ratio && r.ratio <= r.upper, "{r:?}");
        assert_eq!(r, median_ratio_interval(&nominal, &robust, 500, 0.95, 1));
    }
}
