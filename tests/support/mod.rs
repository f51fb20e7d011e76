//! Shared by tests/reference.rs and tests/real_models.rs: dircol against MuJoCo's reference
//! samples (tests/data/reference/*.json): τ, M, bias, site positions and Jacobians, 1e-9
//! relative or 1e-10 absolute near zero.

#![allow(dead_code)]

use dircol::dynamics::{
    bias_force, inverse_dynamics_derivatives, site_jacobian, site_position, Derivatives, Workspace,
};
use dircol::model::Model;
use serde_json::Value;

/// Every number in `v` (nested lists flattened).
pub fn numbers(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(items) => items.iter().flat_map(numbers).collect(),
        Value::Number(x) => vec![x.as_f64().unwrap()],
        other => panic!("not a number: {other}"),
    }
}

/// `got` equals `want` entrywise to 1e-9 relative or 1e-10 absolute.
pub fn check(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let ok = (g - w).abs() <= 1e-9 * w.abs() || (g - w).abs() <= 1e-10;
        assert!(ok, "{what}[{i}]: dircol {g:.17e} vs MuJoCo {w:.17e}");
    }
}

/// Check every sample of `reference` on `model`; returns the number of samples.
pub fn check_samples(name: &str, model: &Model, reference: &Value) -> usize {
    let nv = model.nv();
    let mut ws = Workspace::new(model);
    let mut d = Derivatives::new(nv);
    let (mut bias, mut jac) = (vec![0.0; nv], vec![0.0; 3 * nv]);
    let samples = reference["samples"].as_array().unwrap();
    for (i, sample) in samples.iter().enumerate() {
        let [q, v, a] = ["q", "v", "a"].map(|k| numbers(&sample[k]));
        let what = |x: &str| format!("{name} sample {i} {x}");
        inverse_dynamics_derivatives(model, &mut ws, &q, &v, &a, &mut d).unwrap();
        check(&what("tau"), &d.tau, &numbers(&sample["tau"]));
        check(&what("M"), &d.mass_matrix, &numbers(&sample["mass_matrix"]));
        bias_force(model, &mut ws, &q, &v, &mut bias).unwrap();
        check(&what("bias"), &bias, &numbers(&sample["bias"]));
        let sites = sample["sites"].as_object().unwrap();
        assert_eq!(sites.len(), model.sites.len(), "{name}: sites");
        for (site, want) in sites {
            let s = model.site_index(site).expect("site in model");
            let p = site_position(model, &ws, s).unwrap();
            check(
                &what(&format!("site {site} pos")),
                &p.to_array(),
                &numbers(&want["pos"]),
            );
            site_jacobian(model, &ws, s, &mut jac).unwrap();
            check(
                &what(&format!("site {site} jacp")),
                &jac,
                &numbers(&want["jacp"]),
            );
        }
    }
    samples.len()
}
