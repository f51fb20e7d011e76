//! The residual layer: every built-in residual's Jacobian against central differences, the
//! evaluator's fused per-knot pass against the residual definitions it fuses, residuals from
//! outside the crate plugged into a problem (same optimum as the built-in term they mirror,
//! Newton curvature from the trait), and the checks of a residual's window.

use dircol::dynamics::Workspace;
use dircol::eval::{Bands, CpuEvaluator, Evaluation, Evaluator, Layout, Multipliers, Request};
use dircol::model::{self, Model};
use dircol::problem::{ControlBounds, Enforcement, Problem, SiteTarget, StateTarget};
use dircol::residual::dynamics::{motors, KnotDynamics};
use dircol::residual::targets::{configuration, velocity};
use dircol::residual::{Knots, Residual, Window};
use dircol::solver::{solve_batch, Settings, Status};
use std::sync::Arc;

fn load(name: &str) -> Arc<Model> {
    Arc::new(model::load(format!("{}/models/{name}.xml", env!("CARGO_MANIFEST_DIR"))).unwrap())
}

/// A reproducible pseudo-random vector in [−scale, scale] (an LCG: no dependency needed).
fn noise(n: usize, seed: u64, scale: f64) -> Vec<f64> {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            scale * (2.0 * ((x >> 11) as f64 / (1u64 << 53) as f64) - 1.0)
        })
        .collect()
}

/// Value and Jacobian of `r` at the window configurations `q`.
fn evaluate(r: &dyn Residual, model: &Model, h: f64, q: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut ws = Workspace::new(model);
    let mut at = Knots::new(model, h, r.window().first, q, &mut ws).unwrap();
    let (mut value, mut jac) = (vec![0.0; r.rows()], vec![f64::NAN; r.rows() * q.len()]);
    r.evaluate(&mut at, &mut value, Some(&mut jac));
    (value, jac)
}

/// Largest |J − J_fd| over max(1, max |J|), J_fd by central differences of step 1e-6.
fn jacobian_error(r: &dyn Residual, model: &Model, h: f64, q: &[f64]) -> f64 {
    let (_, jac) = evaluate(r, model, h, q);
    let (rows, cols) = (r.rows(), q.len());
    let scale = jac.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    let mut worst = 0.0f64;
    for c in 0..cols {
        let eps = 1e-6;
        let (mut up, mut down) = (q.to_vec(), q.to_vec());
        up[c] += eps;
        down[c] -= eps;
        let (ru, _) = evaluate(r, model, h, &up);
        let (rd, _) = evaluate(r, model, h, &down);
        for row in 0..rows {
            let fd = (ru[row] - rd[row]) / (2.0 * eps);
            worst = worst.max((fd - jac[row * cols + c]).abs() / scale);
        }
    }
    worst
}

#[test]
fn builtin_residual_jacobians_match_finite_differences() {
    let h = 0.02;
    for name in ["cartpole", "acrobot", "arm7"] {
        let model = load(name);
        let (nq, nu) = (model.nq(), model.nu());
        let q3 = noise(3 * nq, nq as u64, 0.8);
        let state = StateTarget {
            knot: 1,
            target: noise(nq, 3, 1.0),
            weights: noise(nq, 4, 1.0).iter().map(|w| w.abs() + 0.1).collect(),
        };
        let unactuated: Vec<usize> = (0..model.nv()).filter(|&j| !model.is_actuated(j)).collect();
        // Bounds tight enough that some controls of the random window exceed them.
        let u_scale = 5.0;
        // Each kind of row alone, then all together.
        let effort = KnotDynamics {
            knot: 1,
            motors: motors(&model),
            effort: vec![0.7; nu],
            reference: noise(nu, 5, 1.0),
            ..Default::default()
        };
        let dynamics = KnotDynamics {
            knot: 1,
            unactuated: unactuated.clone(),
            dynamics_weight: 3.0,
            ..Default::default()
        };
        let bounds = KnotDynamics {
            knot: 1,
            motors: motors(&model),
            lower: vec![-u_scale; nu],
            upper: vec![0.1; nu],
            bound_weight: 2.0,
            ..Default::default()
        };
        let all = KnotDynamics {
            unactuated,
            dynamics_weight: 3.0,
            lower: bounds.lower.clone(),
            upper: bounds.upper.clone(),
            bound_weight: 2.0,
            ..effort.clone()
        };
        for r in [&effort, &dynamics, &bounds, &all] {
            if r.rows() == 0 {
                continue;
            }
            let e = jacobian_error(r, &model, h, &q3);
            assert!(e < 1e-6, "{name}: {r:?} Jacobian off by {e:.2e}");
        }
        let (value, _) = evaluate(&bounds, &model, h, &q3);
        assert!(
            value.iter().any(|&r| r > 0.0),
            "{name}: some bound is exceeded in the test window"
        );
        let e = jacobian_error(&configuration(&state), &model, h, &q3[..nq]);
        assert!(e < 1e-8, "{name}: configuration Jacobian off by {e:.2e}");
        let e = jacobian_error(&velocity(&state), &model, h, &q3[..2 * nq]);
        assert!(e < 1e-8, "{name}: velocity Jacobian off by {e:.2e}");
        if !model.sites.is_empty() {
            let site = SiteTarget {
                knot: 0,
                site: 0,
                pos: [0.1, 0.2, 0.3],
                weight: 5.0,
            };
            let e = jacobian_error(&site, &model, h, &q3[..nq]);
            assert!(e < 1e-7, "{name}: site Jacobian off by {e:.2e}");
        }
    }
}

/// Evaluates `problem` at `q` on the CPU with Gauss-Newton bands.
fn bands_at(problem: &Problem, q: &[f64], second_order: bool) -> (Bands, Evaluation) {
    let layout = Layout::new(problem);
    let mult = Multipliers::new(&layout, 1.0);
    let mut bands = Bands::without_curvature_cache(&layout);
    let mut out = Evaluation::default();
    CpuEvaluator.evaluate(&mut [Request {
        problem,
        layout: &layout,
        q,
        multipliers: &mult,
        bands: Some(&mut bands),
        second_order,
        out: &mut out,
    }]);
    (bands, out)
}

/// The fused per-knot pass (effort with a reference, soft unactuated rows, soft bounds) and the
/// trait's targets give the same cost, gradient and Gauss-Newton Hessian as the sum of the
/// residual definitions, each assembled here densely from its value and Jacobian.
#[test]
fn fused_evaluation_matches_the_residual_definitions() {
    for name in ["cartpole", "acrobot", "arm7"] {
        let model = load(name);
        let (nq, nu, t_max, h) = (model.nq(), model.nu(), 11, 0.02);
        let reference = noise((t_max - 1) * nu, 11, 2.0);
        let bounds = ControlBounds {
            lower: vec![-1.0; nu],
            upper: vec![0.5; nu],
            enforcement: Enforcement::Soft(40.0),
        };
        let mut problem = Problem::new(model.clone(), t_max)
            .with_timestep(h)
            .with_effort(vec![0.3; nu])
            .with_control_reference(reference.clone())
            .with_dynamics(Enforcement::Soft(25.0))
            .with_control_bounds(Some(bounds.clone()))
            .with_configuration_target(t_max, vec![0.4; nq], vec![3.0; nq])
            .with_velocity_target(4, vec![0.1; nq], vec![0.5; nq]);
        if !model.sites.is_empty() {
            problem = problem.with_site_target(7, 0, [0.2, 0.1, 0.4], 6.0);
        }
        // No pins: every knot is free, and T + 1 = 12 knots pair without padding.
        let q = noise((t_max + 1) * nq, 21, 0.7);
        let (bands, out) = bands_at(&problem, &q, false);

        let unactuated: Vec<usize> = (0..model.nv()).filter(|&j| !model.is_actuated(j)).collect();
        let mut residuals: Vec<Box<dyn Residual + '_>> = (1..t_max)
            .map(|t| {
                Box::new(KnotDynamics {
                    knot: t,
                    motors: motors(&model),
                    effort: problem.effort.clone(),
                    reference: reference[(t - 1) * nu..t * nu].to_vec(),
                    unactuated: unactuated.clone(),
                    dynamics_weight: 25.0,
                    lower: bounds.lower.clone(),
                    upper: bounds.upper.clone(),
                    bound_weight: 40.0,
                }) as Box<dyn Residual>
            })
            .collect();
        for t in &problem.configuration_targets {
            residuals.push(Box::new(configuration(t)));
        }
        for t in &problem.velocity_targets {
            residuals.push(Box::new(velocity(t)));
        }
        for t in &problem.site_targets {
            residuals.push(Box::new(t.clone()));
        }
        let n = (t_max + 1) * nq;
        let (mut cost, mut gradient, mut hessian) = (0.0, vec![0.0; n], vec![0.0; n * n]);
        for r in &residuals {
            let w = r.window();
            let cols = w.first * nq..(w.last() + 1) * nq;
            let (value, jac) = evaluate(r.as_ref(), &model, h, &q[cols.clone()]);
            let width = cols.len();
            for (row, v) in value.iter().enumerate() {
                cost += v * v;
                for a in 0..width {
                    let ja = jac[row * width + a];
                    gradient[cols.start + a] += ja * v;
                    for b in 0..width {
                        hessian[(cols.start + a) * n + cols.start + b] += ja * jac[row * width + b];
                    }
                }
            }
        }
        assert!(
            (out.cost - cost).abs() <= 1e-10 * cost.max(1.0),
            "{name}: cost {} against {cost}",
            out.cost
        );
        assert_eq!(out.merit, out.cost, "{name}: all terms are soft");
        let g_scale = gradient.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        for (i, (a, b)) in bands.gradient.iter().zip(&gradient).enumerate() {
            assert!(
                (a - b).abs() <= 1e-9 * g_scale,
                "{name}: g[{i}] = {a} against {b}"
            );
        }
        let dense = bands.hessian.to_dense();
        let h_scale = hessian.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        for r in 0..n {
            for c in 0..n {
                let (a, b) = (dense[(r, c)], hessian[r * n + c]);
                assert!(
                    (a - b).abs() <= 1e-9 * h_scale,
                    "{name}: H[{r}, {c}] = {a} against {b}"
                );
            }
        }
    }
}

/// A configuration target written outside the crate, as a user would.
#[derive(Debug)]
struct MyTarget {
    knot: usize,
    target: Vec<f64>,
    weight: f64,
}

impl Residual for MyTarget {
    fn name(&self) -> &str {
        "my target"
    }
    fn window(&self) -> Window {
        Window::knot(self.knot)
    }
    fn rows(&self) -> usize {
        self.target.len()
    }
    fn evaluate(&self, at: &mut Knots<'_>, value: &mut [f64], jacobian: Option<&mut [f64]>) {
        let w = self.weight.sqrt();
        for (i, (q, t)) in at.q(0).iter().zip(&self.target).enumerate() {
            value[i] = w * (q - t);
        }
        if let Some(j) = jacobian {
            j.fill(0.0);
            let n = self.target.len();
            (0..n).for_each(|i| j[i * n + i] = w);
        }
    }
}

fn swingup(model: Arc<Model>, t: usize) -> Problem {
    Problem::new(model, t)
        .with_timestep(0.04)
        .with_pin(0, vec![0.0, 0.0])
        .with_pin(1, vec![0.0, 0.0])
}

/// The cart-pole swing-up with its end as a configuration target: the built-in term and the
/// same term written as an outside residual reach the same optimum.
#[test]
fn outside_residual_reaches_the_builtin_terms_optimum() {
    let model = load("cartpole");
    let t = 50;
    let up = vec![0.0, std::f64::consts::PI];
    let builtin = swingup(model.clone(), t)
        .with_configuration_target(t - 1, up.clone(), vec![1e3; 2])
        .with_configuration_target(t, up.clone(), vec![1e3; 2]);
    let outside = swingup(model, t)
        .with_residual(MyTarget {
            knot: t - 1,
            target: up.clone(),
            weight: 1e3,
        })
        .with_residual(MyTarget {
            knot: t,
            target: up,
            weight: 1e3,
        });
    let solutions = solve_batch(
        &[builtin, outside],
        &Settings::default(),
        &CpuEvaluator,
        None,
    );
    for s in &solutions {
        assert_eq!(s.status, Status::Converged);
    }
    let (a, b) = (solutions[0].cost, solutions[1].cost);
    assert!((a - b).abs() <= 1e-9 * a, "costs {a} and {b}");
    assert!(a > 1.0, "the target costs something: {a}");
}

/// r = 300 (q_{t,0}² − 1) at one knot: nonlinear, its curvature ∇²r = 600 e₀e₀ᵀ from the trait
/// (scaled so that the term matters beside the dynamics rows' M/h⁴).
#[derive(Debug)]
struct Squared {
    knot: usize,
    with_curvature: bool,
}

impl Residual for Squared {
    fn name(&self) -> &str {
        "squared"
    }
    fn window(&self) -> Window {
        Window::knot(self.knot)
    }
    fn rows(&self) -> usize {
        1
    }
    fn evaluate(&self, at: &mut Knots<'_>, value: &mut [f64], jacobian: Option<&mut [f64]>) {
        let x = at.q(0)[0];
        value[0] = 300.0 * (x * x - 1.0);
        if let Some(j) = jacobian {
            j.fill(0.0);
            j[0] = 600.0 * x;
        }
    }
    fn curvature(&self, _at: &mut Knots<'_>, weights: &[f64], hessian: &mut [f64]) -> bool {
        if self.with_curvature {
            hessian[0] += weights[0] * 600.0;
        }
        self.with_curvature
    }
}

/// With Newton steps the Hessian includes the residual's curvature: its column at the
/// residual's coordinate equals the central difference of the gradient (and without the
/// curvature method it does not).
#[test]
fn newton_hessian_includes_the_residual_curvature() {
    let model = load("cartpole");
    let t = 9; // 10 knots, 5 pairs, no padding
    let knot = 4;
    for with_curvature in [true, false] {
        let problem = Problem::new(model.clone(), t)
            .with_timestep(0.05)
            .with_dynamics(Enforcement::Soft(10.0))
            .with_residual(Squared {
                knot,
                with_curvature,
            });
        let q = noise((t + 1) * 2, 5, 0.9);
        let (bands, _) = bands_at(&problem, &q, true);
        let column = knot * 2;
        let eps = 1e-6;
        let (mut up, mut down) = (q.clone(), q.clone());
        up[column] += eps;
        down[column] -= eps;
        let (gu, gd) = (
            bands_at(&problem, &up, true).0,
            bands_at(&problem, &down, true).0,
        );
        let dense = bands.hessian.to_dense();
        let fd = (gu.gradient[column] - gd.gradient[column]) / (2.0 * eps);
        let error = (dense[(column, column)] - fd).abs() / fd.abs().max(1.0);
        let r = 300.0 * (q[column] * q[column] - 1.0);
        if with_curvature {
            assert!(error < 1e-5, "H = {} against {fd}", dense[(column, column)]);
        } else {
            // Gauss-Newton for this term: off by exactly its curvature 600 r.
            assert!(error > 1e-3, "the curvature matters here: {error:.2e}");
            assert!(
                ((dense[(column, column)] + 600.0 * r) - fd).abs() < 1e-5 * fd.abs().max(1.0),
                "H = {} against {fd} − 600 r = {}",
                dense[(column, column)],
                fd - 600.0 * r
            );
        }
    }
}

#[derive(Debug)]
struct Wide(Window, usize);

impl Residual for Wide {
    fn name(&self) -> &str {
        "wide"
    }
    fn window(&self) -> Window {
        self.0
    }
    fn rows(&self) -> usize {
        self.1
    }
    fn check(&self, model: &Model) -> Result<(), String> {
        if model.nq() == 2 && self.1 == 7 {
            return Err("seven rows are refused".into());
        }
        Ok(())
    }
    fn evaluate(&self, _at: &mut Knots<'_>, value: &mut [f64], jacobian: Option<&mut [f64]>) {
        value.fill(0.0);
        if let Some(j) = jacobian {
            j.fill(0.0);
        }
    }
}

#[test]
fn residual_windows_are_checked() {
    let model = load("cartpole");
    let base = swingup(model, 20);
    let cases = [
        (
            Wide(Window { first: 3, knots: 4 }, 1),
            "residuals[0]: residual 'wide': window of 4 knots from knot 3: a residual touches 1 to 3 consecutive knots",
        ),
        (
            Wide(Window { first: 19, knots: 3 }, 1),
            "residuals[0]: residual 'wide': window of 3 knots from knot 19: ends past the last knot 20",
        ),
        (
            Wide(Window { first: 2, knots: 0 }, 1),
            "residuals[0]: residual 'wide': window of 0 knots from knot 2: a residual touches 1 to 3 consecutive knots",
        ),
        (Wide(Window::knot(2), 0), "residuals[0]: residual 'wide' has no rows"),
        (
            Wide(Window::knot(2), 7),
            "residuals[0]: residual 'wide': seven rows are refused",
        ),
    ];
    for (residual, message) in cases {
        let problem = base.clone().with_residual(residual);
        assert_eq!(problem.validate().unwrap_err().to_string(), message);
    }
    let ok = base.with_residual(Wide(Window::collocation(19), 2));
    assert!(ok.validate().is_ok());
}

#[test]
fn knots_new_checks_sizes() {
    let model = load("cartpole");
    let mut ws = Workspace::new(&model);
    for len in [0, 3, 8] {
        let q = vec![0.0; len];
        assert!(
            Knots::new(&model, 0.02, 0, &q, &mut ws).is_err(),
            "{len} numbers"
        );
    }
    let q = vec![0.0; 6];
    let at = Knots::new(&model, 0.02, 4, &q, &mut ws).unwrap();
    assert_eq!((at.len(), at.first(), at.q(2)), (3, 4, &[0.0, 0.0][..]));
}

#[test]
fn robust_problems_refuse_outside_residuals() {
    let model = load("cartpole");
    let problem = swingup(model.clone(), 20).with_residual(MyTarget {
        knot: 20,
        target: vec![0.0, 1.0],
        weight: 1.0,
    });
    let err = dircol::ensemble::RobustProblem::new(problem, vec![model]).unwrap_err();
    assert!(
        err.to_string().contains("residuals"),
        "the message names the field: {err}"
    );
}
