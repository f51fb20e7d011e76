//! Batched direct-collocation trajectory optimization of articulated robots and characters.
//!
//! dircol optimizes over the configurations q_0..q_T of a [`model::Model`] (MJCF or URDF): the
//! velocities and accelerations come from finite differences of neighbouring knots, inverse
//! dynamics gives the controls, and whatever the motors cannot explain is a residual (a hard
//! constraint by default). A [`problem::Problem`] holds the terms (effort, pins, targets,
//! bounds); [`solver::solve`] and [`solver::solve_batch`] solve one or thousands of instances.
//! Problem files ([`problem::file`]) describe the same in TOML, for the `dircol` command line.
//! Robust plans ([`ensemble`]), contact-invariant optimization ([`contact`]) and feedback
//! policies ([`policy`]) build on the same pieces.
//!
//! The user guide, the problem-file reference and the design notes are in `docs/` of the
//! repository (start at `docs/README.md`).
//!
//! # Layers
//!
//! Data flows one way; a module imports from its own layer or the ones below it, never above:
//!
//! ```text
//!   bin/dircol (the command line)                    feature `cli`
//!     ▲
//!   policy                 feedback policies learned with many trajectories
//!     ▲
//!   ensemble, contact      robust plans over model samples; contact-invariant optimization
//!     ▲
//!   solver                 damped Gauss-Newton with augmented-Lagrangian constraints, batches
//!     ▲
//!   eval (cpu | gpu)       residuals, Jacobian blocks and Gauss-Newton bands per knot
//!     ▲                    (`eval::gpu`: feature `gpu`)
//!   residual, identify     the cost and constraint terms, one knot window each;
//!     ▲                    inertial parameters identified from data
//!   problem                problems, their transcription (knot states) and problem files
//!     ▲
//!   dynamics               RNEA, mass matrix, sites, derivatives, forward simulation
//!     ▲
//!   model                  the kinematic tree and its MJCF / URDF loaders
//!
//!   settings, linalg       leaves: solver settings; the block-tridiagonal and dense factors
//! ```
//!
//! # Modules
//!
//! - [`model`]: load a [`model::Model`] from MJCF or URDF ([`model::load`]).
//! - [`dynamics`]: inverse dynamics and its derivatives, the mass matrix, site positions and
//!   Jacobians, forward simulation of a control sequence.
//! - [`problem`]: a trajectory-optimization [`problem::Problem`] built in code, or read from a
//!   TOML problem file ([`problem::file`]).
//! - [`eval`]: the [`eval::Evaluator`] trait and its CPU implementation ([`eval::CpuEvaluator`]);
//!   the GPU one is `eval::gpu` (feature `gpu`).
//! - [`identify`]: inertial parameters (mass, centre of mass, inertia per body) fitted to
//!   measured samples (q, v, a, τ): the regressor, batch and recursive least squares.
//! - [`linalg`]: the block-tridiagonal Cholesky factor the Gauss-Newton step solves with.
//! - [`solver`]: [`solver::solve`] one problem or [`solver::solve_batch`] many, and their
//!   [`solver::Solution`]s.
//! - [`ensemble`]: robust plans, one trajectory for many sampled models (`dircol robust`).
//! - [`contact`]: contact-invariant optimization (a walker that finds its own footfalls).
//! - [`policy`]: feedback policies trained jointly with trajectory optimization, their
//!   closed-loop rollouts and files.
//!
//! # Features
//!
//! Both are on by default; `cargo build --lib --no-default-features` builds the library with
//! neither (no wgpu, clap, indicatif or plotters).
//!
//! - `gpu`: the GPU evaluator `eval::gpu` (wgpu, WGSL compute shaders; a hardware adapter, else
//!   Mesa's software one) and the `dircol bench` command.
//! - `cli`: the `dircol` binary (clap, indicatif progress bars, plotters SVG figures). Without
//!   `gpu` it builds too, and `--backend gpu` says it was built without the gpu feature.
//!
//! # Example
//!
//! The cart-pole swing-up, from hanging at rest to upright at rest in 2 s with the least
//! effort h Σ u²:
//!
//! ```
//! use dircol::model;
//! use dircol::problem::Problem;
//! use std::f64::consts::PI;
//!
//! let model = model::load("models/cartpole.xml")?;
//! let t = 100; // knots 0..=100, h = 0.02 s
//! let problem = Problem::new(model.into(), t)
//!     .with_timestep(0.02)
//!     .with_pin(0, vec![0.0, 0.0]) // hanging, at rest
//!     .with_pin(1, vec![0.0, 0.0])
//!     .with_pin(t - 1, vec![0.0, PI]) // upright, at rest
//!     .with_pin(t, vec![0.0, PI]);
//! let solution = dircol::solver::solve(&problem);
//! assert!(solution.converged());
//! assert!((solution.cost - 68.2252).abs() < 1e-3); // CasADi + IPOPT's optimum
//! println!("cost {:.4} in {} iterations", solution.cost, solution.iterations);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

pub mod contact;
pub mod dynamics;
pub mod ensemble;
pub mod eval;
pub mod identify;
pub mod linalg;
pub mod model;
pub mod muscle;
pub mod policy;
pub mod problem;
pub mod residual;
pub mod settings;
pub mod solver;
