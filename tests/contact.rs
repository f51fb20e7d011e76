//! Contact-invariant optimization: derivatives against finite differences, the inner solve's
//! properties, and the walker example's figures.

use dircol::contact::eval::{
    dynamics_knot, evaluate, fixed_mask, site_pass, Normal, Scratch, StageWeights, VariableLayout,
};
use dircol::contact::figures::{Figures, Thresholds};
use dircol::contact::{file, solve_contact, ContactProblem};
use dircol::dynamics::site_hessian::site_hessian;
use dircol::dynamics::{forward_kinematics, site_jacobian, Workspace};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn walker() -> ContactProblem {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/walker_cio.toml");
    file::load(path).unwrap().problems.remove(0)
}

/// A generic point: standing plus seeded noise in q (every knot, including pinned ones, so
/// that no knot sits at a kink of a one-sided term), random logits.
fn random_point(cp: &ContactProblem, layout: &VariableLayout, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut x = vec![0.0; layout.len()];
    for t in 0..=cp.problem.horizon {
        for i in 0..layout.nq {
            x[layout.q(t) + i] = rng.random_range(-0.05..0.05) + if i == 1 { 0.02 } else { 0.0 };
        }
    }
    for b in 0..layout.blocks {
        for k in 0..layout.sites {
            x[layout.s(b, k)] = rng.random_range(-2.0..2.0);
        }
    }
    x
}

#[test]
fn site_hessian_matches_finite_differences_of_the_site_jacobian() {
    let cp = walker();
    let model = &cp.problem.model;
    let nv = model.nv();
    let mut ws = Workspace::new(model);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let q: Vec<f64> = (0..nv).map(|_| rng.random_range(-0.8..0.8)).collect();
    for &s in &cp.contact.sites {
        forward_kinematics(model, &mut ws, &q).unwrap();
        let mut hess = vec![0.0; 3 * nv * nv];
        site_hessian(model, &ws, s, &mut hess);
        let eps = 1e-6;
        for i in 0..nv {
            let (mut jp, mut jm) = (vec![0.0; 3 * nv], vec![0.0; 3 * nv]);
            let mut qq = q.clone();
            qq[i] += eps;
            forward_kinematics(model, &mut ws, &qq).unwrap();
            site_jacobian(model, &ws, s, &mut jp).unwrap();
            qq[i] -= 2.0 * eps;
            forward_kinematics(model, &mut ws, &qq).unwrap();
            site_jacobian(model, &ws, s, &mut jm).unwrap();
            for c in 0..3 {
                for j in 0..nv {
                    let fd = (jp[c * nv + j] - jm[c * nv + j]) / (2.0 * eps);
                    let an = hess[(c * nv + j) * nv + i];
                    assert!(
                        (fd - an).abs() < 1e-7,
                        "site {s} c {c} j {j} i {i}: {fd} vs {an}"
                    );
                }
            }
        }
    }
}

#[test]
fn inner_residual_jacobian_matches_finite_differences() {
    let cp = walker();
    let layout = VariableLayout::new(9, 9, 4, cp.contact.phase_knots, cp.problem.horizon);
    let mut scratch = Scratch::new(&cp);
    let mut checked_active = 0;
    for (seed, t) in [(1, 5), (2, 20), (3, 47), (4, 80)] {
        let x = random_point(&cp, &layout, seed);
        site_pass(&cp, &layout, &x, &mut scratch);
        let (rho, jac, force, _) = dynamics_knot(&cp, &layout, &x, t, &mut scratch, true)
            .unwrap()
            .into_parts(&cp);
        let jac = jac.unwrap();
        let m = rho.len();
        let mut cols: Vec<usize> = Vec::new();
        for tt in [t - 1, t, t + 1] {
            cols.extend(layout.q(tt)..layout.q(tt) + 9);
        }
        cols.extend((0..4).map(|k| layout.s(layout.phase(t), k)));
        let nx = cols.len();
        let eps = 1e-6;
        for (a, &col) in cols.iter().enumerate() {
            let mut xp = x.clone();
            xp[col] += eps;
            site_pass(&cp, &layout, &xp, &mut scratch);
            let (rp, ..) = dynamics_knot(&cp, &layout, &xp, t, &mut scratch, false)
                .unwrap()
                .into_parts(&cp);
            let mut xm = x.clone();
            xm[col] -= eps;
            site_pass(&cp, &layout, &xm, &mut scratch);
            let (rm, ..) = dynamics_knot(&cp, &layout, &xm, t, &mut scratch, false)
                .unwrap()
                .into_parts(&cp);
            for r in 0..m {
                let fd = (rp[r] - rm[r]) / (2.0 * eps);
                let an = jac[r * nx + a];
                let tol = 1e-5 * (1.0 + an.abs().max(fd.abs()));
                assert!(
                    (fd - an).abs() < tol,
                    "t {t} row {r} var {a}: fd {fd} vs {an}"
                );
            }
        }
        // At least some points must have forces on the cone's edge or zero (an active set).
        checked_active += force
            .chunks(3)
            .filter(|f| (f[0].abs() - cp.contact.friction * f[2]).abs() < 1e-9)
            .count();
    }
    assert!(
        checked_active > 0,
        "no knot exercised an active cone constraint"
    );
}

#[test]
fn cost_gradient_matches_finite_differences() {
    let cp = walker();
    let layout = VariableLayout::new(9, 9, 4, cp.contact.phase_knots, cp.problem.horizon);
    let fixed = fixed_mask(&cp, &layout);
    let mut scratch = Scratch::new(&cp);
    let mut normal = Normal::new(&layout);
    let x = random_point(&cp, &layout, 11);
    let w = StageWeights {
        physics: 1.0,
        consistency: 1.0,
    };
    let cost = evaluate(
        &cp,
        &layout,
        &x,
        w,
        &fixed,
        &mut scratch,
        Some(&mut normal),
        None,
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..40 {
        let i = rng.random_range(0..layout.len());
        if fixed[i] {
            continue;
        }
        let eps = 1e-6;
        let mut xp = x.clone();
        xp[i] += eps;
        let cp_ = evaluate(&cp, &layout, &xp, w, &fixed, &mut scratch, None, None).unwrap();
        let mut xm = x.clone();
        xm[i] -= eps;
        let cm = evaluate(&cp, &layout, &xm, w, &fixed, &mut scratch, None, None).unwrap();
        let fd = (cp_ - cm) / (2.0 * eps);
        let an = 2.0 * normal.gradient[i];
        // Round-off of the difference quotient: about cost · 1e-16 / eps (the random point
        // has a large cost); truncation is O(eps²).
        assert!(
            (fd - an).abs() < 1e-6 * an.abs() + 1e-8 * cost / eps,
            "variable {i}: fd {fd} vs 2Jᵀr {an}"
        );
    }
}

#[test]
fn inner_solve_keeps_forces_in_the_cone_and_off_inactive_sites() {
    let cp = walker();
    let layout = VariableLayout::new(9, 9, 4, cp.contact.phase_knots, cp.problem.horizon);
    let mut scratch = Scratch::new(&cp);
    let mu = cp.contact.friction;
    // Standing still with the right foot's sites inactive (c ≈ 3e-4) and the left active
    // (c ≈ 1): the left foot must carry the weight, the right nothing.
    let mut x = vec![0.0; layout.len()];
    for b in 0..layout.blocks {
        for (k, s) in [-8.0, -8.0, 8.0, 8.0].into_iter().enumerate() {
            x[layout.s(b, k)] = s;
        }
    }
    // A forward lean of the torso, so friction is needed as well.
    for t in 0..=cp.problem.horizon {
        x[layout.q(t)] = 1e-4 * (t as f64).powi(2);
    }
    site_pass(&cp, &layout, &x, &mut scratch);
    let weight = cp.problem.model.total_mass() * 9.81;
    for t in [10, 50, 90] {
        let (rho, _, force, _) = dynamics_knot(&cp, &layout, &x, t, &mut scratch, false)
            .unwrap()
            .into_parts(&cp);
        for f in force.chunks(3) {
            assert!(
                f[1] == 0.0 && f[2] >= 0.0 && f[0].abs() <= mu * f[2] + 1e-9,
                "outside the cone: {f:?}"
            );
        }
        let inactive = (force[0].hypot(force[2])).max(force[3].hypot(force[5]));
        let active: f64 = force[8] + force[11];
        assert!(
            inactive < 1e-3 * weight,
            "inactive sites carry {inactive} N"
        );
        assert!(
            (active - weight).abs() < 0.02 * weight,
            "active sites carry {active} N of {weight} N"
        );
        let unexplained = rho[..9].iter().map(|r| r * r).sum::<f64>().sqrt();
        assert!(unexplained < 0.02 * weight, "unexplained {unexplained} N");
    }
}

/// The shipped example meets the figures (about 10–25 s in release on 2 cores), with
/// the torso origin above 0.9 m, no site sunk more than 1 cm into the floor, at rest at the
/// end, and a gait: each foot carries load in several separate stance phases, alternating with
/// the other foot.
#[test]
fn walker_example_walks_with_consistent_contacts() {
    let cp = walker();
    let sol = solve_contact(&cp).unwrap();
    let f = Figures::of(&cp, &sol, Thresholds::default());
    let misses = f.misses(1.0, 0.9);
    assert!(misses.is_empty(), "{misses:?}\n{:#?}", f.schedule);
    assert!(
        f.min_root_height > 0.9,
        "torso origin at {} m",
        f.min_root_height
    );
    assert!(
        f.max_penetration < 0.01,
        "a site {} m below ground",
        f.max_penetration
    );
    // "End at rest" (also one of `misses`): the torso and every hinge still at the last knot.
    assert!(
        f.final_root_speed <= 0.05 && f.final_max_angular_speed <= 0.1,
        "not at rest: torso {} m/s, max hinge {} rad/s",
        f.final_root_speed,
        f.final_max_angular_speed
    );
    // Per foot (sites 0, 1: right; 2, 3: left), loaded when either site is; count the stance
    // phases that start after the initial double support.
    let foot = |a: usize, b: usize| -> Vec<bool> {
        let (sa, sb) = (f.schedule[a].as_bytes(), f.schedule[b].as_bytes());
        (0..sa.len())
            .map(|t| sa[t] == b'#' || sb[t] == b'#')
            .collect()
    };
    let (right, left) = (foot(0, 1), foot(2, 3));
    let stances = |s: &[bool]| (1..s.len()).filter(|&t| s[t] && !s[t - 1]).count();
    assert!(
        stances(&right) >= 3 && stances(&left) >= 3,
        "not a gait: {} right and {} left stance phases\n{:#?}",
        stances(&right),
        stances(&left),
        f.schedule
    );
}

/// r = 5 (q_{t−1,2} q_{t,3} − 0.1): a residual from outside the crate, over two knots.
#[derive(Debug)]
struct Coupling {
    knot: usize,
}

impl dircol::residual::Residual for Coupling {
    fn name(&self) -> &str {
        "coupling"
    }
    fn window(&self) -> dircol::residual::Window {
        dircol::residual::Window::velocity(self.knot)
    }
    fn rows(&self) -> usize {
        1
    }
    fn evaluate(
        &self,
        at: &mut dircol::residual::Knots<'_>,
        value: &mut [f64],
        jacobian: Option<&mut [f64]>,
    ) {
        let (a, b) = (at.q(0)[2], at.q(1)[3]);
        value[0] = 5.0 * (a * b - 0.1);
        if let Some(j) = jacobian {
            j.fill(0.0);
            j[2] = 5.0 * b;
            j[at.model().nq() + 3] = 5.0 * a;
        }
    }
}

/// The contact evaluator sums a problem's own residuals: the cost grows by exactly |r|², and
/// the gradient at the residual's variables still matches central differences.
#[test]
fn contact_cost_includes_outside_residuals() {
    let plain = walker();
    let mut cp = walker();
    let knot = 40;
    cp.problem = cp.problem.with_residual(Coupling { knot });
    let layout = VariableLayout::new(9, 9, 4, cp.contact.phase_knots, cp.problem.horizon);
    let fixed = fixed_mask(&cp, &layout);
    let mut scratch = Scratch::new(&cp);
    let mut normal = Normal::new(&layout);
    let x = random_point(&cp, &layout, 3);
    let w = StageWeights {
        physics: 1.0,
        consistency: 1.0,
    };
    let cost = evaluate(
        &cp,
        &layout,
        &x,
        w,
        &fixed,
        &mut scratch,
        Some(&mut normal),
        None,
    )
    .unwrap();
    let mut plain_scratch = Scratch::new(&plain);
    let base = evaluate(
        &plain,
        &layout,
        &x,
        w,
        &fixed,
        &mut plain_scratch,
        None,
        None,
    )
    .unwrap();
    let (a, b) = (x[layout.q(knot - 1) + 2], x[layout.q(knot) + 3]);
    let r = 5.0 * (a * b - 0.1);
    assert!(
        (cost - base - r * r).abs() < 1e-9 * cost,
        "cost {cost} = {base} + {}",
        r * r
    );
    for i in [layout.q(knot - 1) + 2, layout.q(knot) + 3] {
        let eps = 1e-6;
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[i] += eps;
        xm[i] -= eps;
        let cp_ = evaluate(&cp, &layout, &xp, w, &fixed, &mut scratch, None, None).unwrap();
        let cm = evaluate(&cp, &layout, &xm, w, &fixed, &mut scratch, None, None).unwrap();
        let (fd, an) = ((cp_ - cm) / (2.0 * eps), 2.0 * normal.gradient[i]);
        assert!(
            (fd - an).abs() < 1e-6 * an.abs() + 1e-8 * cost / eps,
            "variable {i}: fd {fd} vs 2Jᵀr {an}"
        );
    }
}

// ---- 3-D: a free-floating quadruped, the friction pyramid, slip in x and y ----

/// The quadruped trot example (a free root, 12 hinges, four point feet: the 8-edge pyramid).
fn quadruped() -> ContactProblem {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/quadruped_trot.toml");
    file::load(path).unwrap().problems.remove(0)
}

/// Standing (the example's start) moved along a seeded random tangent step at every knot, with
/// random logits: quaternions stay unit, no knot sits at a kink of a one-sided term.
fn random_point_3d(cp: &ContactProblem, layout: &VariableLayout, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let model = &cp.problem.model;
    let q0 = cp.problem.initial_trajectory();
    let mut base = vec![0.0; layout.point_len()];
    for t in 0..=cp.problem.horizon {
        let at = layout.q(t);
        base[at..at + layout.nq].copy_from_slice(&q0[t * layout.nq..(t + 1) * layout.nq]);
    }
    let mut step = vec![0.0; layout.len()];
    for t in 0..=cp.problem.horizon {
        for i in 0..layout.nv {
            step[layout.dq(t) + i] = rng.random_range(-0.05..0.05);
        }
    }
    let mut x = base.clone();
    layout.retract(model, &base, &step, &mut x);
    for b in 0..layout.blocks {
        for k in 0..layout.sites {
            x[layout.s(b, k)] = rng.random_range(-2.0..2.0);
        }
    }
    x
}

/// `x ⊕ eps e_i` (i a step index: a tangent direction of a knot, or a logit).
fn moved(cp: &ContactProblem, layout: &VariableLayout, x: &[f64], i: usize, eps: f64) -> Vec<f64> {
    let mut step = vec![0.0; layout.len()];
    step[i] = eps;
    let mut out = x.to_vec();
    layout.retract(&cp.problem.model, x, &step, &mut out);
    out
}

#[test]
fn a_free_floating_model_gets_the_friction_pyramid_and_a_planar_one_the_exact_cone() {
    use dircol::contact::cone::{is_planar, Cone};
    let (quad, walk) = (quadruped(), walker());
    assert!(!is_planar(&quad.problem.model));
    assert!(is_planar(&walk.problem.model));
    let pyramid = Cone::new(&quad.problem.model, 0.8, 8);
    assert_eq!(pyramid.edges.len(), 8);
    assert!((pyramid.friction_loss() - (1.0 - (std::f64::consts::PI / 8.0).cos())).abs() < 1e-15);
    let exact = Cone::new(&walk.problem.model, 0.8, 8);
    assert_eq!(exact.edges.len(), 2);
    assert_eq!(exact.friction_loss(), 0.0);
}

#[test]
fn inner_residual_jacobian_in_3d_matches_finite_differences() {
    let cp = quadruped();
    let layout = VariableLayout::of(&cp);
    let mut scratch = Scratch::new(&cp);
    let (nv, kk) = (layout.nv, layout.sites);
    let mu = cp.contact.friction;
    let mut on_boundary = 0;
    for (seed, t) in [(1, 5), (2, 20), (3, 47), (4, 80)] {
        let x = random_point_3d(&cp, &layout, seed);
        site_pass(&cp, &layout, &x, &mut scratch);
        let (rho, jac, force, _) = dynamics_knot(&cp, &layout, &x, t, &mut scratch, true)
            .unwrap()
            .into_parts(&cp);
        let jac = jac.unwrap();
        let m = rho.len();
        let mut cols: Vec<usize> = Vec::new();
        for tt in [t - 1, t, t + 1] {
            cols.extend(layout.dq(tt)..layout.dq(tt) + nv);
        }
        cols.extend((0..kk).map(|k| layout.ds(layout.phase(t), k)));
        let nx = cols.len();
        assert_eq!(nx, 3 * nv + kk);
        let eps = 1e-6;
        for (a, &col) in cols.iter().enumerate() {
            let xp = moved(&cp, &layout, &x, col, eps);
            site_pass(&cp, &layout, &xp, &mut scratch);
            let (rp, ..) = dynamics_knot(&cp, &layout, &xp, t, &mut scratch, false)
                .unwrap()
                .into_parts(&cp);
            let xm = moved(&cp, &layout, &x, col, -eps);
            site_pass(&cp, &layout, &xm, &mut scratch);
            let (rm, ..) = dynamics_knot(&cp, &layout, &xm, t, &mut scratch, false)
                .unwrap()
                .into_parts(&cp);
            for r in 0..m {
                let fd = (rp[r] - rm[r]) / (2.0 * eps);
                let an = jac[r * nx + a];
                let tol = 1e-5 * (1.0 + an.abs().max(fd.abs()));
                assert!(
                    (fd - an).abs() < tol,
                    "t {t} row {r} var {a}: fd {fd} vs {an}"
                );
            }
        }
        // Forces inside the exact cone; the random accelerations (~100 m/s²) ask for more
        // than friction gives, so some sit on the pyramid's boundary (an active set).
        for f in force.chunks(3) {
            assert!(f[2] >= 0.0 && f[0].hypot(f[1]) <= mu * f[2] + 1e-9, "{f:?}");
            if f[0].hypot(f[1]) > 0.9 * mu * f[2] || f[2] == 0.0 {
                on_boundary += 1;
            }
        }
    }
    assert!(on_boundary > 0, "no force exercised the pyramid's bounds");
}

/// Standing still on two diagonal feet (fl, hr active; fr, hl at c ≈ 3e-4): the active pair
/// carries the weight with almost no friction, the inactive pair nothing, and little is left
/// unexplained (the centre of mass lies near the diagonal).
#[test]
fn a_quadruped_stands_on_a_diagonal_pair_inside_the_cone() {
    let cp = quadruped();
    let layout = VariableLayout::of(&cp);
    let mut scratch = Scratch::new(&cp);
    let mut x = random_point_3d(&cp, &layout, 0);
    let q0 = cp.problem.initial_trajectory();
    for t in 0..=cp.problem.horizon {
        let at = layout.q(t);
        x[at..at + layout.nq].copy_from_slice(&q0[..layout.nq]);
    }
    for b in 0..layout.blocks {
        for (k, s) in [8.0, -8.0, -8.0, 8.0].into_iter().enumerate() {
            x[layout.s(b, k)] = s;
        }
    }
    site_pass(&cp, &layout, &x, &mut scratch);
    let weight = cp.problem.model.total_mass() * 9.81;
    let (rho, _, force, _) = dynamics_knot(&cp, &layout, &x, 50, &mut scratch, false)
        .unwrap()
        .into_parts(&cp);
    let f: Vec<&[f64]> = force.chunks(3).collect();
    for k in [1, 2] {
        assert!(f[k][2] < 0.01, "inactive site {k} carries {:?}", f[k]);
    }
    assert!(
        (f[0][2] + f[3][2] - weight).abs() < 0.01 * weight,
        "the active pair carries {} + {} of {weight} N",
        f[0][2],
        f[3][2]
    );
    // The legs' masses sit a little behind their hips, so the centre of mass is slightly off
    // the diagonal: the split is uneven and a little torque stays unexplained.
    for k in [0, 3] {
        assert!(
            (0.4 * weight..0.6 * weight).contains(&f[k][2]),
            "site {k} carries {:?} of {weight} N",
            f[k]
        );
        assert!(
            f[k][0].hypot(f[k][1]) < 0.01 * weight,
            "site {k}: {:?}",
            f[k]
        );
    }
    let unexplained = rho[..layout.nv].iter().map(|r| r * r).sum::<f64>().sqrt();
    assert!(unexplained < 0.02 * weight, "unexplained {unexplained} N");
}

#[test]
fn cost_gradient_in_3d_matches_finite_differences() {
    let cp = quadruped();
    let layout = VariableLayout::of(&cp);
    let fixed = fixed_mask(&cp, &layout);
    let mut scratch = Scratch::new(&cp);
    let mut normal = Normal::new(&layout);
    let x = random_point_3d(&cp, &layout, 11);
    let w = StageWeights {
        physics: 1.0,
        consistency: 1.0,
    };
    let cost = evaluate(
        &cp,
        &layout,
        &x,
        w,
        &fixed,
        &mut scratch,
        Some(&mut normal),
        None,
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut checked = 0;
    while checked < 40 {
        let i = rng.random_range(0..layout.len());
        if fixed[i] {
            continue;
        }
        checked += 1;
        let eps = 1e-6;
        let xp = moved(&cp, &layout, &x, i, eps);
        let xm = moved(&cp, &layout, &x, i, -eps);
        let cp_ = evaluate(&cp, &layout, &xp, w, &fixed, &mut scratch, None, None).unwrap();
        let cm = evaluate(&cp, &layout, &xm, w, &fixed, &mut scratch, None, None).unwrap();
        let fd = (cp_ - cm) / (2.0 * eps);
        let an = 2.0 * normal.gradient[i];
        assert!(
            (fd - an).abs() < 1e-6 * an.abs() + 1e-8 * cost / eps,
            "variable {i}: fd {fd} vs 2Jᵀr {an}"
        );
    }
}

/// The 3-D examples load as contact problems in space: the quadruped (and its batch of three
/// gaits) and the dm_control humanoid with its four sole sites.
#[test]
fn the_3d_examples_load_with_the_pyramid() {
    use dircol::contact::cone::is_planar;
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/examples");
    for (name, instances, nv, sites) in [
        ("quadruped_trot.toml", 1, 18, 4),
        ("quadruped_trot_batch.toml", 3, 18, 4),
        ("humanoid_walk.toml", 1, 27, 4),
    ] {
        let f = file::load(format!("{dir}/{name}")).unwrap();
        assert_eq!(f.problems.len(), instances, "{name}");
        for cp in &f.problems {
            assert_eq!(cp.problem.model.nv(), nv, "{name}");
            assert_eq!(cp.contact.sites.len(), sites, "{name}");
            assert_eq!(cp.contact.cone_edges, 8, "{name}");
            assert!(!is_planar(&cp.problem.model), "{name}");
        }
        assert!(f.min_root_height.iter().all(Option::is_some), "{name}");
    }
}
