//! Inertial-parameter identification: the regressor against inverse dynamics on random trees
//! (hinges, slides, ball and free joints), the parameter map's round trip, and the fits against
//! MuJoCo's inverse dynamics (tests/data/identify/*.json, written by
//! tools/identification_samples.py).

use dircol::dynamics::{inverse_dynamics, Workspace};
use dircol::identify::{
    parameters, with_parameters, FitSettings, Identification, IdentifyError,
    RecursiveIdentification, RecursiveSettings, Regressor, Sample, PER_BODY,
};
use dircol::model::random::{random_tree, with_rotation_groups};
use dircol::model::{self, Model};
use glam::DVec3;
use serde_json::Value;

/// The same tree without armature, dampers or springs: its τ is the rigid-body part alone.
fn without_passive_terms(mut model: Model) -> Model {
    for joint in &mut model.joints {
        joint.armature = 0.0;
        joint.damping = 0.0;
        joint.stiffness = 0.0;
    }
    model.tendons.clear();
    model
}

fn state(model: &Model, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let wave = |i: usize, k: f64| ((seed as f64 + 1.0) * 0.37 * k + i as f64 * 0.53).sin();
    let q = (0..model.nq()).map(|i| 1.5 * wave(i, 1.0)).collect();
    let v = (0..model.nv()).map(|i| 2.0 * wave(i, 2.0)).collect();
    let a = (0..model.nv()).map(|i| 3.0 * wave(i, 3.0)).collect();
    (q, v, a)
}

fn matvec(y: &[f64], pi: &[f64]) -> Vec<f64> {
    y.chunks_exact(pi.len())
        .map(|row| row.iter().zip(pi).map(|(a, b)| a * b).sum())
        .collect()
}

#[test]
fn the_regressor_times_the_parameters_is_the_inverse_dynamics() {
    let mut with_groups = 0;
    for seed in 0..60u64 {
        let tree = without_passive_terms(random_tree(1 + seed as usize % 7, seed));
        let model = if seed < 20 {
            tree
        } else {
            with_rotation_groups(tree, seed)
        };
        with_groups += usize::from(model.joints.iter().any(|j| !j.kind.is_scalar()));
        let mut ws = Workspace::new(&model);
        let (q, v, a) = state(&model, seed);
        let nv = model.nv();
        let mut regressor = Regressor::new(&model).unwrap();
        regressor.at(&q, &v, &a).unwrap();
        let tau = regressor.tau();
        let mut expected = vec![0.0; nv];
        inverse_dynamics(&model, &mut ws, &q, &v, &a, &mut expected).unwrap();
        let predicted = matvec(regressor.y(), &parameters(&model));
        for (j, (p, e)) in predicted.iter().zip(&expected).enumerate() {
            assert!(
                (p - e).abs() <= 1e-12 * (1.0 + e.abs()),
                "seed {seed}, dof {j}: Y π = {p}, inverse dynamics {e}"
            );
            assert_eq!(
                tau[j], *e,
                "seed {seed}: the regressor's τ is inverse_dynamics'"
            );
        }
    }
    assert!(
        with_groups >= 20,
        "{with_groups} trees with ball or free joints"
    );
}

/// `random_tree` with inertias a real mass distribution can have (principal moments that obey
/// the triangle inequality: pairwise sums of three positive numbers).
fn physical(mut model: Model) -> Model {
    for (b, body) in model.bodies.iter_mut().enumerate() {
        let s = |k: f64| 0.01 + 0.05 * ((b as f64 + 1.0) * k).sin().abs();
        let (x, y, z) = (s(1.3), s(2.9), s(4.1));
        let r = glam::DMat3::from_quat(glam::DQuat::from_euler(
            glam::EulerRot::XYZ,
            b as f64,
            0.5,
            -0.3 * b as f64,
        ));
        body.inertia =
            r * glam::DMat3::from_diagonal(DVec3::new(x + y, y + z, x + z)) * r.transpose();
    }
    model
}

#[test]
fn parameters_round_trip_through_a_model() {
    for seed in 0..20u64 {
        let model = physical(random_tree(1 + seed as usize % 7, seed));
        let back = with_parameters(&model, &parameters(&model)).unwrap();
        for (a, b) in model.bodies.iter().zip(&back.bodies) {
            assert!((a.mass - b.mass).abs() <= 1e-12 * a.mass);
            assert!((a.com - b.com).length() <= 1e-12);
            let d = (a.inertia - b.inertia).to_cols_array();
            assert!(d.iter().all(|x| x.abs() <= 1e-12), "{}: {d:?}", a.name);
        }
    }
}

#[test]
fn unphysical_parameters_and_bad_samples_are_refused() {
    let model = random_tree(3, 7);
    let mut pi = parameters(&model);
    pi[PER_BODY] = -1.0; // body 1's mass
    match with_parameters(&model, &pi) {
        Err(IdentifyError::NotPhysical { body, reason }) => {
            assert_eq!(body, model.bodies[1].name);
            assert!(reason.contains("mass"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    let mut pi = parameters(&model);
    pi[4] = -10.0; // body 0's Ixx about its origin: no mass distribution has it
    assert!(matches!(
        with_parameters(&model, &pi),
        Err(IdentifyError::NotPhysical { .. })
    ));
    assert!(matches!(
        with_parameters(&model, &pi[1..]),
        Err(IdentifyError::Length { .. })
    ));

    let mut fit = Identification::new(&model).unwrap();
    assert_eq!(
        fit.fit(&FitSettings::default()),
        Err(IdentifyError::NoSamples)
    );
    let (q, v, a) = state(&model, 1);
    let nv = model.nv();
    let mut tau = vec![0.0; nv];
    assert!(matches!(
        fit.add(Sample {
            q: &q,
            v: &v,
            a: &a,
            tau: &tau[1..]
        }),
        Err(IdentifyError::Length {
            argument: "tau",
            ..
        })
    ));
    assert!(matches!(
        fit.add(Sample {
            q: &q[1..],
            v: &v,
            a: &a,
            tau: &tau
        }),
        Err(IdentifyError::Dynamics(_))
    ));
    tau[0] = f64::NAN;
    assert_eq!(
        fit.add(Sample {
            q: &q,
            v: &v,
            a: &a,
            tau: &tau
        }),
        Err(IdentifyError::NotFinite {
            argument: "tau",
            index: 0
        })
    );
    assert_eq!(fit.samples(), 0, "refused samples are not counted");
    let settings = FitSettings {
        prior_weight: -1.0,
        ..FitSettings::default()
    };
    assert!(matches!(
        fit.fit(&settings),
        Err(IdentifyError::Setting {
            name: "prior_weight",
            ..
        })
    ));

    let fluid = model::load("tests/data/fluid.xml").unwrap();
    assert_eq!(
        Identification::new(&fluid).err(),
        Some(IdentifyError::Fluid)
    );
}

struct Measured {
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    tau: Vec<f64>,
}

impl Measured {
    fn sample(&self) -> Sample<'_> {
        Sample {
            q: &self.q,
            v: &self.v,
            a: &self.a,
            tau: &self.tau,
        }
    }
}

fn numbers(x: &Value) -> Vec<f64> {
    x.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The model and its fitted and fresh samples from tests/data/identify/NAME.json.
fn mujoco_data(name: &str) -> (Model, Vec<Measured>, Vec<Measured>) {
    let text = std::fs::read_to_string(format!("tests/data/identify/{name}.json")).unwrap();
    let data: Value = serde_json::from_str(&text).unwrap();
    let model = model::load(data["model"].as_str().unwrap()).unwrap();
    let list = |key: &str| {
        data[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| Measured {
                q: numbers(&s["q"]),
                v: numbers(&s["v"]),
                a: numbers(&s["a"]),
                tau: numbers(&s["tau"]),
            })
            .collect::<Vec<_>>()
    };
    (model, list("samples"), list("fresh"))
}

/// The model with every body's mass off by 20–50% and its centre of mass moved by 3 cm: a prior
/// that predicts MuJoCo's τ badly.
fn perturbed(model: &Model) -> Model {
    let mut out = model.clone();
    for (b, body) in out.bodies.iter_mut().enumerate() {
        let scale = 1.2 + 0.3 * ((b as f64) * 1.7).sin().abs();
        body.mass *= scale;
        body.inertia *= scale;
        body.com += DVec3::new(0.03, -0.02, 0.01);
    }
    out
}

/// max over the fresh samples of ‖τ_predicted − τ_MuJoCo‖ / ‖τ_MuJoCo‖, τ predicted by the
/// prior's inverse dynamics corrected by `Y (π − π_prior)`.
fn worst_relative_error(prior: &Model, pi: &[f64], fresh: &[Measured]) -> f64 {
    let mut regressor = Regressor::new(prior).unwrap();
    let nv = prior.nv();
    let delta: Vec<f64> = pi
        .iter()
        .zip(parameters(prior))
        .map(|(p, p0)| p - p0)
        .collect();
    fresh
        .iter()
        .map(|s| {
            regressor.at(&s.q, &s.v, &s.a).unwrap();
            let (tau, correction) = (regressor.tau(), matvec(regressor.y(), &delta));
            let err: f64 = (0..nv)
                .map(|j| (tau[j] + correction[j] - s.tau[j]).powi(2))
                .sum::<f64>()
                .sqrt();
            let norm: f64 = s.tau.iter().map(|t| t * t).sum::<f64>().sqrt();
            err / norm
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_fit_predicts_mujoco_on_fresh_samples() {
    for name in ["arm7", "freeball", "quadruped"] {
        let (truth, fitted, fresh) = mujoco_data(name);
        let prior = perturbed(&truth);
        let before = worst_relative_error(&prior, &parameters(&prior), &fresh);
        let mut identification = Identification::new(&prior).unwrap();
        for s in &fitted {
            identification.add(s.sample()).unwrap();
        }
        let fit = identification.fit(&FitSettings::default()).unwrap();
        let after = worst_relative_error(&prior, &fit.parameters, &fresh);
        assert!(before > 1e-2, "{name}: the prior must be off ({before:e})");
        assert!(
            after <= 1e-8,
            "{name}: fresh τ predicted to {after:e} relative (prior {before:e}), rank {}",
            fit.rank
        );
        assert!(fit.relative_residual <= 1e-10, "{name}: {fit:?}");
        assert!(
            fit.rank < fit.parameters.len(),
            "{name}: some parameters are not identifiable"
        );
        // What the data determine alone is MuJoCo's value; what they do not is not claimed.
        let true_pi = parameters(&truth);
        let mut identified = 0;
        for (k, ok) in fit.identifiable.iter().enumerate() {
            if *ok {
                identified += 1;
                let scale = true_pi[PER_BODY * (k / PER_BODY)].max(1e-3);
                assert!(
                    (fit.parameters[k] - true_pi[k]).abs() <= 1e-7 * scale,
                    "{name}: parameter {k} identified as {} (MuJoCo {})",
                    fit.parameters[k],
                    true_pi[k]
                );
            }
        }
        assert!(identified > 0, "{name}: no parameter identified on its own");
    }
}

#[test]
fn the_recursive_estimate_is_the_regularized_least_squares_fit() {
    let (truth, fitted, fresh) = mujoco_data("arm7");
    let prior = perturbed(&truth);
    let mut rls = RecursiveIdentification::new(&prior, &RecursiveSettings::default()).unwrap();
    let p = PER_BODY * prior.bodies.len();
    let nv = prior.nv();
    // The same estimate in one batch: (YᵀY + P₀⁻¹) δ = Yᵀ r over all rows.
    let mut normal = vec![0.0; p * p];
    let mut rhs = vec![0.0; p];
    for (k, s) in rls.prior_deviations().iter().enumerate() {
        normal[k * p + k] = 1.0 / (s * s);
    }
    let mut regressor = Regressor::new(&prior).unwrap();
    for s in &fitted {
        rls.update(s.sample()).unwrap();
        regressor.at(&s.q, &s.v, &s.a).unwrap();
        let (tau, y) = (regressor.tau(), regressor.y());
        for j in 0..nv {
            let row = &y[j * p..(j + 1) * p];
            let r = s.tau[j] - tau[j];
            for i in 0..p {
                rhs[i] += row[i] * r;
                for k in 0..p {
                    normal[i * p + k] += row[i] * row[k];
                }
            }
        }
    }
    let batch = solve_dense(normal, rhs, p);
    let estimate = rls.parameters();
    let pi0 = parameters(&prior);
    for k in 0..p {
        let expected = pi0[k] + batch[k];
        assert!(
            (estimate[k] - expected).abs() <= 1e-6 * (1.0 + expected.abs()),
            "parameter {k}: recursive {} batch {expected}",
            estimate[k]
        );
    }
    // And it has learned: fresh τ far closer than the prior's.
    let before = worst_relative_error(&prior, &pi0, &fresh);
    let after = worst_relative_error(&prior, &estimate, &fresh);
    assert!(
        after < 1e-2 * before,
        "recursive: {after:e} (prior {before:e})"
    );
    let mut predicted = vec![0.0; nv];
    let s = &fresh[0];
    rls.predict(&s.q, &s.v, &s.a, &mut predicted).unwrap();
    let norm: f64 = s.tau.iter().map(|t| t * t).sum::<f64>().sqrt();
    let err: f64 = predicted
        .iter()
        .zip(&s.tau)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(err / norm < 1e-2 * before, "predict: {:e}", err / norm);
}

/// Gaussian elimination with partial pivoting (the test's own solver, independent of the
/// crate's).
fn solve_dense(mut a: Vec<f64>, mut b: Vec<f64>, n: usize) -> Vec<f64> {
    for c in 0..n {
        let pivot = (c..n)
            .max_by(|&i, &j| a[i * n + c].abs().total_cmp(&a[j * n + c].abs()))
            .unwrap();
        for k in 0..n {
            a.swap(c * n + k, pivot * n + k);
        }
        b.swap(c, pivot);
        for r in c + 1..n {
            let f = a[r * n + c] / a[c * n + c];
            for k in c..n {
                a[r * n + k] -= f * a[c * n + k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|k| a[r * n + k] * x[k]).sum();
        x[r] = (b[r] - s) / a[r * n + r];
    }
    x
}

/// τ of `model` at a state given per joint name, in `other`'s dof order (a written model may
/// order its bodies differently).
fn tau_by_joint_names(model: &Model, other: &Model, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let (q, v, a) = state(model, seed);
    let mut ws = Workspace::new(model);
    let mut tau = vec![0.0; model.nv()];
    inverse_dynamics(model, &mut ws, &q, &v, &a, &mut tau).unwrap();
    // The same state in `other`'s order: joint by joint.
    let (qa, da) = (model.qpos_addresses(), model.dof_addresses());
    let (oqa, oda) = (other.qpos_addresses(), other.dof_addresses());
    let (mut oq, mut ov, mut oa) = (
        vec![0.0; other.nq()],
        vec![0.0; other.nv()],
        vec![0.0; other.nv()],
    );
    let mut back = vec![0usize; model.nv()];
    for (j, joint) in model.joints.iter().enumerate() {
        let k = other.joint_index(&joint.name).unwrap();
        for i in 0..joint.kind.nq() {
            oq[oqa[k] + i] = q[qa[j] + i];
        }
        for i in 0..joint.kind.nv() {
            ov[oda[k] + i] = v[da[j] + i];
            oa[oda[k] + i] = a[da[j] + i];
            back[da[j] + i] = oda[k] + i;
        }
    }
    let mut ows = Workspace::new(other);
    let mut otau = vec![0.0; other.nv()];
    inverse_dynamics(other, &mut ows, &oq, &ov, &oa, &mut otau).unwrap();
    (tau, back.iter().map(|&d| otau[d]).collect())
}

#[test]
fn a_written_model_reads_back_with_the_same_dynamics() {
    let mut models: Vec<(String, Model)> = ["arm7", "freeball", "quadruped"]
        .iter()
        .map(|name| (name.to_string(), mujoco_data(name).0))
        .collect();
    models.push((
        "panda".into(),
        model::load("tests/data/urdf/panda.urdf").unwrap(),
    ));
    for seed in 0..6 {
        let tree = physical(random_tree(2 + seed as usize, seed));
        models.push((format!("random {seed}"), tree));
    }
    for (name, original) in &models {
        let text = model::to_mjcf(original);
        let back = model::mjcf::parse(&text).unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
        assert_eq!(back.nv(), original.nv(), "{name}");
        assert_eq!(back.actuators.len(), original.actuators.len(), "{name}");
        assert_eq!(back.tendons.len(), original.tendons.len(), "{name}");
        assert_eq!(back.sites.len(), original.sites.len(), "{name}");
        for seed in 0..4 {
            let (expected, got) = tau_by_joint_names(original, &back, seed);
            for (e, g) in expected.iter().zip(&got) {
                assert!(
                    (e - g).abs() <= 1e-10 * (1.0 + e.abs()),
                    "{name}: τ {g} read back, {e} written"
                );
            }
        }
        let b = original.actuation_matrix();
        let nu = original.nu();
        let back_b = back.actuation_matrix();
        let back_dofs = back.dof_addresses();
        for (j, joint) in original.joints.iter().enumerate() {
            let k = back.joint_index(&joint.name).unwrap();
            if joint.kind.is_scalar() {
                let d = original.dof_addresses()[j];
                for u in 0..nu {
                    let bu = back
                        .actuators
                        .iter()
                        .position(|a| a.name == original.actuators[u].name)
                        .unwrap();
                    assert_eq!(b[d * nu + u], back_b[back_dofs[k] * nu + bu], "{name}: B");
                }
            }
        }
    }
}
