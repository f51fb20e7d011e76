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

pub mod contact;
pub mod dynamics;
pub mod ensemble;
pub mod eval;
pub mod linalg;
pub mod model;
pub mod policy;
pub mod problem;
pub mod residual;
pub mod settings;
pub mod solver;
