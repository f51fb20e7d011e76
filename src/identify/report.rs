//! PARAMS.json: what `dircol identify` writes, built here so that the command line and the
//! Python package write the same.

use super::{inertial, Fit, FitSettings, Identification, PARAMETER_NAMES, PER_BODY};
use crate::model::Model;
use serde_json::{json, Map, Value};

/// PARAMS.json of `dircol identify` (and `dircol.identify` in Python): the fit's figures and
/// per body its identified inertial, which parameters the samples determine on their own, and
/// whether the parameters are physical.
pub fn params_json(
    prior: &Model,
    fit: &Fit,
    data: &Identification,
    settings: &FitSettings,
) -> Value {
    let mut bodies = Map::new();
    for (b, body) in prior.bodies.iter().enumerate() {
        let p = &fit.parameters[PER_BODY * b..PER_BODY * (b + 1)];
        let determined = &fit.identifiable[PER_BODY * b..PER_BODY * (b + 1)];
        let mut entry = Map::new();
        match inertial(&body.name, p) {
            Ok((mass, com, inertia)) => {
                let c = |i: usize, j: usize| inertia.col(j)[i];
                entry.insert("mass".into(), json!(mass));
                entry.insert("com".into(), json!([com.x, com.y, com.z]));
                entry.insert(
                    "inertia".into(),
                    json!([c(0, 0), c(1, 1), c(2, 2), c(0, 1), c(0, 2), c(1, 2)]),
                );
                entry.insert("physical".into(), json!(true));
            }
            Err(e) => {
                entry.insert("mass".into(), json!(p[0]));
                entry.insert("com".into(), Value::Null);
                entry.insert("inertia".into(), Value::Null);
                entry.insert("physical".into(), json!(false));
                entry.insert("problem".into(), json!(e.to_string()));
            }
        }
        entry.insert("parameters".into(), json!(p));
        entry.insert(
            "identifiable".into(),
            json!(PARAMETER_NAMES
                .iter()
                .zip(determined)
                .filter(|(_, ok)| **ok)
                .map(|(name, _)| *name)
                .collect::<Vec<_>>()),
        );
        bodies.insert(body.name.clone(), Value::Object(entry));
    }
    json!({
        "model": prior.name,
        "samples": data.samples(),
        "rows": data.rows(),
        "parameters": fit.parameters.len(),
        "parameter_order": PARAMETER_NAMES,
        "rank": fit.rank,
        "prior_weight": settings.prior_weight,
        "rms_residual": fit.rms_residual,
        "relative_residual": fit.relative_residual,
        "bodies": Value::Object(bodies),
    })
}
