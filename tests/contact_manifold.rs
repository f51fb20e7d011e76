//! Contact-invariant optimization with floating bases, tendon forces and fluid: derivatives with
//! respect to tangent increments against central differences on the manifold, and the free-root
//! walker (tests/data/walker_free.xml) against its planar twin (tests/data/walker.xml) on one
//! contact problem.

use dircol::contact::eval::{
    dynamics_knot, evaluate, fixed_mask, site_pass, Normal, Scratch, StageWeights, VariableLayout,
};
use dircol::contact::{file, solve_contact, ContactProblem, ContactSolution};
use dircol::dynamics::configuration::integrate;
use dircol::dynamics::site_hessian::site_hessian;
use dircol::dynamics::{forward_kinematics, site_jacobian, Workspace};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");

/// Standing height of the torso origin (walker.xml's torso `pos`).
const TORSO_HEIGHT: f64 = 1.05;

/// How the walker's root is written in a problem file.
#[derive(Clone, Copy, PartialEq)]
enum Root {
    /// walker.xml: slides x, z and hinge y; q = [x, z, θ, 6 hinges], v likewise.
    Planar,
    /// walker_free.xml: q = [x, y, z, qw, qx, qy, qz, 6 hinges], v = [v (world), ω (body), 6].
    Free,
}

impl Root {
    /// A planar configuration [x, z, θ, hinges] (z from standing) as this root's qpos.
    fn q(self, planar: &[f64; 9]) -> Vec<f64> {
        match self {
            Root::Planar => planar.to_vec(),
            Root::Free => {
                let half = 0.5 * planar[2];
                let mut q = vec![planar[0], 0.0, TORSO_HEIGHT + planar[1]];
                q.extend([half.cos(), 0.0, half.sin(), 0.0]);
                q.extend_from_slice(&planar[3..]);
                q
            }
        }
    }

    /// Planar per-dof numbers [x, z, θ, hinges] as this root's (zero out of the plane).
    fn v(self, planar: &[f64; 9]) -> Vec<f64> {
        match self {
            Root::Planar => planar.to_vec(),
            Root::Free => {
                let mut v = vec![planar[0], 0.0, planar[1], 0.0, planar[2], 0.0];
                v.extend_from_slice(&planar[3..]);
                v
            }
        }
    }

    fn model(self) -> &'static str {
        match self {
            Root::Planar => "walker.xml",
            Root::Free => "walker_free.xml",
        }
    }
}

fn list(xs: &[f64]) -> String {
    let items: Vec<String> = xs.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// A short crouch: from standing still (pinned at knots 0 and 1) the torso origin 5 cm ahead
/// and 5 cm lower after 0.4 s, upright, at rest at the end, the feet free to stay or move (the
/// activities start at 0.5). One stage with the physics on: from a standing start this
/// converges, where the walking stages stop at their iteration budgets in one of many local
/// minima — and the two roots' paths part there (the damping floor is relative to the largest
/// diagonal of JᵀJ, which the free root's out-of-plane rows change), so only a converged
/// optimum can be compared.
fn step_text(root: Root, model: &str) -> String {
    let zero = [0.0; 9];
    let mut end = zero;
    end[0] = 0.05;
    end[1] = -0.05;
    let mut end_weight = zero;
    end_weight[0] = 3e4;
    end_weight[1] = 1e4;
    let mut pitch_weight = zero;
    pitch_weight[2] = 10.0;
    let mut hinge_weight = [1.0; 9];
    hinge_weight[..3].fill(0.0);
    format!(
        r#"model = "{model}"
horizon = 20
timestep = 0.02
effort = 1e-3
bounds = false
[pins.start]
knots = [0, 1]
q = {stand}
[targets.end]
knots = [-1]
q = {end}
weight = {end_weight}
[targets.upright]
knots = "all"
q = {stand}
weight = {pitch_weight}
[velocity_targets.rest]
knots = [-2, -1]
v = {still}
weight = 1e4
[velocity_targets.smooth]
knots = "all"
v = {still}
weight = {hinge_weight}
[contact]
sites = ["heel_r", "toe_r", "heel_l", "toe_l"]
penetration_weight = 1e7
limit_weight = 1e6
[contact.limits]
hip_r = [-1.4, 0.8]
hip_l = [-1.4, 0.8]
knee_r = [0.0, 2.2]
knee_l = [0.0, 2.2]
[[contact.stages]]
physics = 10.0
iterations = 300
"#,
        stand = list(&root.q(&zero)),
        end = list(&root.q(&end)),
        end_weight = list(&root.v(&end_weight)),
        pitch_weight = list(&root.v(&pitch_weight)),
        still = list(&root.v(&zero)),
        hinge_weight = list(&root.v(&hinge_weight)),
    )
}

fn parse(text: &str) -> ContactProblem {
    let path = format!("{DATA}/step.toml");
    match file::parse_as(text, &path) {
        Ok(mut f) => f.problems.remove(0),
        Err(e) => panic!("{e}"),
    }
}

fn step(root: Root) -> ContactProblem {
    parse(&step_text(root, root.model()))
}

/// walker_free.xml with a fixed tendon spring and damper on the right knee and ankle and a
/// fluid medium (MuJoCo's inertia-box model), written to a temporary directory.
fn free_walker_with_tendon_and_fluid(name: &str) -> String {
    let text = std::fs::read_to_string(format!("{DATA}/walker_free.xml")).unwrap();
    let text = text
        .replace(
            r#"<option timestep="0.02""#,
            r#"<option density="1000" viscosity="0.1" timestep="0.02""#,
        )
        .replace(
            "  <actuator>",
            r#"  <tendon>
    <fixed name="heel_cord" stiffness="40" damping="2" springlength="0.1">
      <joint joint="knee_r" coef="1"/><joint joint="ankle_r" coef="-0.5"/>
    </fixed>
  </tendon>
  <actuator>"#,
        );
    write_temporary(name, &text)
}

/// Writes `text` to a file of the process's temporary directory; returns its path.
fn write_temporary(name: &str, text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("dircol-contact-manifold-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

/// A generic point of a free-root problem, off the plane: each knot the standing pose moved
/// along a smooth tangent curve (all 12 dofs, so the quaternion leaves the y-rotations), plus
/// seeded noise; random logits.
fn manifold_point(cp: &ContactProblem, layout: &VariableLayout, seed: u64) -> Vec<f64> {
    let model = &cp.problem.model;
    let nv = model.nv();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let stand = Root::Free.q(&[0.0; 9]);
    let mut x = vec![0.0; layout.point_len()];
    for t in 0..=layout.horizon {
        let s = t as f64 / layout.horizon as f64;
        let turn: Vec<f64> = (0..nv)
            .map(|i| 0.2 * (3.0 * s + i as f64).sin() + rng.random_range(-0.02..0.02))
            .collect();
        let mut q = stand.clone();
        q[2] -= 0.1; // feet near the floor, some below it (penetration rows)
        integrate(model, &mut q, &turn, 1.0);
        x[layout.q(t)..layout.q(t) + layout.nq].copy_from_slice(&q);
    }
    for b in 0..layout.blocks {
        for k in 0..layout.sites {
            x[layout.s(b, k)] = rng.random_range(-2.0..2.0);
        }
    }
    x
}

/// Both stages' weights 1.
const UNIT: StageWeights = StageWeights {
    physics: 1.0,
    consistency: 1.0,
};

/// The cost at x (weights [`UNIT`]) and its half gradient Jᵀr over the variables.
fn cost_and_gradient(cp: &ContactProblem, layout: &VariableLayout, x: &[f64]) -> (f64, Vec<f64>) {
    let fixed = fixed_mask(cp, layout);
    let (mut scratch, mut normal) = (Scratch::new(cp), Normal::new(layout));
    let at = Some(&mut normal);
    let cost = evaluate(cp, layout, x, UNIT, &fixed, &mut scratch, at, None).unwrap();
    (cost, normal.gradient)
}

/// `x ⊕ ε e_i` for variable i.
fn moved(cp: &ContactProblem, layout: &VariableLayout, x: &[f64], i: usize, eps: f64) -> Vec<f64> {
    let mut step = vec![0.0; layout.len()];
    step[i] = eps;
    let mut out = vec![0.0; x.len()];
    layout.retract(&cp.problem.model, x, &step, &mut out);
    out
}

/// The site Jacobian's derivative along each tangent increment of a free root, against
/// central differences of the site Jacobian at `q ⊕ ±ε e_i` (this fails with the symmetric
/// coordinate Hessian: a rotation group's axes turn with its own increments).
#[test]
fn site_hessian_is_the_jacobian_derivative_along_tangent_increments() {
    let cp = step(Root::Free);
    let model = &cp.problem.model;
    let nv = model.nv();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut q = Root::Free.q(&[0.0; 9]);
    let turn: Vec<f64> = (0..nv).map(|_| rng.random_range(-0.8..0.8)).collect();
    integrate(model, &mut q, &turn, 1.0);
    let mut ws = Workspace::new(model);
    let mut worst_group = 0.0_f64;
    for &s in &cp.contact.sites {
        forward_kinematics(model, &mut ws, &q).unwrap();
        let mut hess = vec![0.0; 3 * nv * nv];
        site_hessian(model, &ws, s, &mut hess);
        let eps = 1e-6;
        for i in 0..nv {
            let (mut jp, mut jm) = (vec![0.0; 3 * nv], vec![0.0; 3 * nv]);
            let mut e = vec![0.0; nv];
            e[i] = 1.0;
            let (mut qp, mut qm) = (q.clone(), q.clone());
            integrate(model, &mut qp, &e, eps);
            integrate(model, &mut qm, &e, -eps);
            forward_kinematics(model, &mut ws, &qp).unwrap();
            site_jacobian(model, &ws, s, &mut jp).unwrap();
            forward_kinematics(model, &mut ws, &qm).unwrap();
            site_jacobian(model, &ws, s, &mut jm).unwrap();
            for c in 0..3 {
                for j in 0..nv {
                    let fd = (jp[c * nv + j] - jm[c * nv + j]) / (2.0 * eps);
                    let an = hess[(c * nv + j) * nv + i];
                    assert!(
                        (fd - an).abs() < 1e-7,
                        "site {s} c {c} column {j} along {i}: {fd} vs {an}"
                    );
                    if (3..6).contains(&i) && (3..6).contains(&j) {
                        worst_group = worst_group.max(fd.abs());
                    }
                }
            }
        }
    }
    // The group's own terms are exercised (not all zero).
    assert!(worst_group > 0.1, "rotation-group terms {worst_group}");
}

/// The inner solve's residual Jacobian (`[δ_{t−1}, δ_t, δ_{t+1}, s]`) and the whole cost's
/// gradient on a free-root model with a tendon spring and fluid forces, against central
/// differences along retracted directions.
#[test]
fn contact_jacobians_match_central_differences_on_the_manifold() {
    let model = free_walker_with_tendon_and_fluid("walker_free_tendon_fluid.xml");
    let cp = parse(&step_text(Root::Free, &model));
    assert!(!cp.problem.model.is_scalar() && cp.problem.model.fluid.is_active());
    let layout = VariableLayout::of(&cp);
    assert_eq!((layout.nq, layout.nv, layout.block), (13, 12, 2 * 12 + 4));
    let mut scratch = Scratch::new(&cp);
    let eps = 1e-6;
    for (seed, t) in [(1, 5), (2, 12), (3, 18)] {
        let x = manifold_point(&cp, &layout, seed);
        site_pass(&cp, &layout, &x, &mut scratch);
        let (rho, jac, ..) = dynamics_knot(&cp, &layout, &x, t, &mut scratch, true)
            .unwrap()
            .into_parts(&cp);
        let jac = jac.unwrap();
        let mut cols: Vec<usize> = Vec::new();
        for tt in [t - 1, t, t + 1] {
            cols.extend(layout.dq(tt)..layout.dq(tt) + layout.nv);
        }
        cols.extend((0..4).map(|k| layout.ds(layout.phase(t), k)));
        let nx = cols.len();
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
            for r in 0..rho.len() {
                let fd = (rp[r] - rm[r]) / (2.0 * eps);
                let an = jac[r * nx + a];
                let tol = 1e-5 * (1.0 + an.abs().max(fd.abs()));
                assert!(
                    (fd - an).abs() < tol,
                    "t {t} row {r} variable {a}: fd {fd} vs {an}"
                );
            }
        }
    }
    let (fixed, w) = (fixed_mask(&cp, &layout), UNIT);
    let x = manifold_point(&cp, &layout, 11);
    let (cost, gradient) = cost_and_gradient(&cp, &layout, &x);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut checked = 0;
    while checked < 60 {
        let i = rng.random_range(0..layout.len());
        if fixed[i] {
            continue;
        }
        checked += 1;
        let xp = moved(&cp, &layout, &x, i, eps);
        let xm = moved(&cp, &layout, &x, i, -eps);
        let cp_ = evaluate(&cp, &layout, &xp, w, &fixed, &mut scratch, None, None).unwrap();
        let cm = evaluate(&cp, &layout, &xm, w, &fixed, &mut scratch, None, None).unwrap();
        let (fd, an) = ((cp_ - cm) / (2.0 * eps), 2.0 * gradient[i]);
        assert!(
            (fd - an).abs() < 1e-6 * an.abs() + 1e-8 * cost / eps,
            "variable {i}: fd {fd} vs 2Jᵀr {an}"
        );
    }
}

/// The in-plane part of a free-root trajectory as planar coordinates [x, z, θ, hinges], with
/// the largest out-of-plane number seen (y, and the quaternion's x and z).
fn planar_part(q: &[f64]) -> ([f64; 9], f64) {
    let mut p = [0.0; 9];
    p[0] = q[0];
    p[1] = q[2] - TORSO_HEIGHT;
    p[2] = 2.0 * q[5].atan2(q[3]);
    p[3..].copy_from_slice(&q[7..13]);
    (p, q[1].abs().max(q[4].abs()).max(q[6].abs()))
}

fn solve(cp: &ContactProblem) -> ContactSolution {
    match solve_contact(cp) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    }
}

/// The strong check: one contact problem, written for the planar walker and for the walker
/// with a free root, solved from the same guess, has the same optimum — the same cost, the
/// same in-plane trajectory, controls and contact forces, nothing out of the plane (the
/// quaternion stays a rotation about y).
#[test]
fn free_root_walker_finds_the_planar_walkers_optimum() {
    let (planar, free) = (step(Root::Planar), step(Root::Free));
    assert_eq!((free.problem.model.nq(), free.problem.model.nv()), (13, 12));
    let (a, b) = (solve(&planar), solve(&free));
    let big_t = planar.problem.horizon;
    // The step is a real motion with contacts, not a trivial optimum.
    assert!(
        a.converged() && b.converged(),
        "{:?}\n{:?}",
        a.stages,
        b.stages
    );
    let (advance, drop) = (a.q[big_t * 9] - a.q[0], a.q[big_t * 9 + 1]);
    assert!(
        advance > 0.03 && drop < -0.005,
        "advance {advance} m, height {drop} m"
    );
    let carried: f64 = a.force.chunks(3).map(|f| f[2]).sum::<f64>() / (big_t - 1) as f64;
    let weight = planar.problem.model.total_mass() * 9.81;
    assert!(
        carried > 0.5 * weight,
        "feet carry {carried} N of {weight} N"
    );
    assert!(
        (a.cost - b.cost).abs() <= 1e-7 * a.cost,
        "cost: planar {} vs free {}",
        a.cost,
        b.cost
    );
    let mut off_plane = 0.0_f64;
    let mut in_plane = 0.0_f64;
    for t in 0..=big_t {
        let (p, off) = planar_part(&b.q[t * 13..(t + 1) * 13]);
        off_plane = off_plane.max(off);
        for (i, &pi) in p.iter().enumerate() {
            in_plane = in_plane.max((pi - a.q[t * 9 + i]).abs());
        }
    }
    let (du, df) = (
        max_difference(&a.u, &b.u),
        max_difference(&a.force, &b.force),
    );
    let da = max_difference(&a.activity, &b.activity);
    assert!(off_plane < 1e-8, "out of the plane by {off_plane}");
    // Both stop where a step predicts less than 1e-9 relative decrease: ~1e-5 apart here.
    assert!(
        in_plane < 1e-4,
        "in-plane trajectories differ by {in_plane}"
    );
    assert!(
        du < 1e-2 && df < 1e-2,
        "controls differ by {du} N·m, forces by {df} N"
    );
    assert!(da < 1e-5, "activities differ by {da}");
}

fn max_difference(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Tendon forces are in the contact path: a fixed tendon on one joint with coefficient 1 is
/// that joint's spring and damper (MuJoCo's passive forces), so the contact cost and its
/// gradient equal those of the model with the joint spring, and the inner solve's knee motor
/// takes the tendon's force over.
#[test]
fn tendon_spring_is_the_joint_spring_in_the_contact_cost() {
    let walker = std::fs::read_to_string(format!("{DATA}/walker.xml")).unwrap();
    let knee = r#"<joint name="knee_r" type="hinge" axis="0 1 0"/>"#;
    assert!(walker.contains(knee));
    let tendon = walker.replace(
        "  <actuator>",
        r#"  <tendon>
    <fixed name="knee_spring" stiffness="60" damping="3" springlength="0.3">
      <joint joint="knee_r" coef="1"/>
    </fixed>
  </tendon>
  <actuator>"#,
    );
    let spring = walker.replace(
        knee,
        r#"<joint name="knee_r" type="hinge" axis="0 1 0" stiffness="60" damping="3" springref="0.3"/>"#,
    );
    let problem = |name: &str, text: &str| {
        let model = write_temporary(name, text);
        parse(&step_text(Root::Planar, &model))
    };
    let with_tendon = problem("walker_tendon.xml", &tendon);
    let with_spring = problem("walker_spring.xml", &spring);
    let without = problem("walker_plain.xml", &walker);
    assert_eq!(with_tendon.problem.model.tendons.len(), 1);
    let layout = VariableLayout::of(&without);
    // A slow crouch (the knee bending at 1 rad/s, so the damper acts too), random logits.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut x = vec![0.0; layout.point_len()];
    for t in 0..=layout.horizon {
        let s = t as f64 * 0.02;
        let pose = [
            0.01 * s,
            -0.02 * s,
            0.05,
            -0.2 - s,
            0.4 + s,
            -0.2,
            -0.1,
            0.3,
            -0.2,
        ];
        x[layout.q(t)..layout.q(t) + 9].copy_from_slice(&pose);
    }
    for b in 0..layout.blocks {
        for k in 0..4 {
            x[layout.s(b, k)] = rng.random_range(-2.0..2.0);
        }
    }
    let cost = |cp: &ContactProblem| cost_and_gradient(cp, &layout, &x);
    let ((ct, gt), (cs, gs), (c0, _)) = (cost(&with_tendon), cost(&with_spring), cost(&without));
    assert!(
        (ct - cs).abs() < 1e-9 * cs,
        "tendon {ct} vs joint spring {cs}"
    );
    let dg = max_difference(&gt, &gs);
    let scale = gs.iter().fold(0.0_f64, |m, g| m.max(g.abs()));
    assert!(dg < 1e-9 * scale, "gradients differ by {dg} (of {scale})");
    assert!(ct != c0);
    // The knee motor takes the tendon's force over: u_knee grows by about k (q − L) + b q̇
    // (the contacts take the rest).
    let knot = 10;
    let u_knee = |cp: &ContactProblem| {
        let mut scratch = Scratch::new(cp);
        site_pass(cp, &layout, &x, &mut scratch);
        let (.., u) = dynamics_knot(cp, &layout, &x, knot, &mut scratch, false)
            .unwrap()
            .into_parts(cp);
        u[1]
    };
    let (knee, knee_rate) = (x[layout.q(knot) + 4], 1.0);
    let tendon_force = 60.0 * (knee - 0.3) + 3.0 * knee_rate;
    let du = u_knee(&with_tendon) - u_knee(&without);
    assert!(
        (du - tendon_force).abs() < 0.05 * tendon_force,
        "the knee motor changes by {du} N·m for a tendon force of {tendon_force} N·m"
    );
}
