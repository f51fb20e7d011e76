//! `dircol inverse`: MuJoCo-style `mj_inverse`, `mj_fullM`, `mj_jacSite` for a list of samples.

use crate::{write_output, CliError};
use dircol::dynamics::{
    bias_force, inverse_dynamics_derivatives, site_jacobian, site_position, Derivatives, Workspace,
};
use dircol::model::{self, Model};
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};

/// Reads `samples[i].<field>` as a vector of `n` finite numbers.
fn read_vector(sample: &Value, i: usize, field: &str, n: usize) -> Result<Vec<f64>, String> {
    let name = format!("samples[{i}].{field}");
    let list = sample
        .get(field)
        .ok_or_else(|| format!("{name} is missing"))?
        .as_array()
        .ok_or_else(|| format!("{name} must be a list of {n} numbers"))?;
    if list.len() != n {
        return Err(format!(
            "{name} has {} numbers, the model needs {n}",
            list.len()
        ));
    }
    list.iter()
        .enumerate()
        .map(|(k, x)| match x.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(format!("{name}[{k}] must be a finite number, got {x}")),
        })
        .collect()
}

fn rows(m: &[f64], ncols: usize) -> Value {
    Value::Array(m.chunks(ncols.max(1)).map(|r| json!(r)).collect())
}

/// Evaluates one sample; `ws` and `d` are reused across samples.
fn evaluate(
    model: &Model,
    ws: &mut Workspace,
    d: &mut Derivatives,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> Map<String, Value> {
    let nv = model.nv();
    inverse_dynamics_derivatives(model, ws, q, v, a, d);
    let mut bias = vec![0.0; nv];
    bias_force(model, ws, q, v, &mut bias);
    let mut sites = Map::new();
    let mut jac = vec![0.0; 3 * nv];
    for (s, site) in model.sites.iter().enumerate() {
        site_jacobian(model, ws, s, &mut jac);
        let p = site_position(model, ws, s);
        sites.insert(
            site.name.clone(),
            json!({"pos": [p.x, p.y, p.z], "jacp": rows(&jac, nv)}),
        );
    }
    let mut out = Map::new();
    out.insert("q".into(), json!(q));
    out.insert("v".into(), json!(v));
    out.insert("a".into(), json!(a));
    out.insert("tau".into(), json!(d.tau));
    out.insert("mass_matrix".into(), rows(&d.mass_matrix, nv));
    out.insert("bias".into(), json!(bias));
    out.insert("sites".into(), Value::Object(sites));
    out
}

pub fn run(model_path: &Path, input: &Path, out: Option<&PathBuf>) -> Result<(), CliError> {
    crate::output::preflight([("--out", out.map(PathBuf::as_path))])?;
    let model =
        model::load(model_path).map_err(|e| CliError(format!("{}: {e}", model_path.display())))?;
    let text = std::fs::read_to_string(input)
        .map_err(|e| CliError(format!("cannot read {}: {e}", input.display())))?;
    let doc: Value = serde_json::from_str(&text)
        .map_err(|e| CliError(format!("{}: not valid JSON: {e}", input.display())))?;
    let samples = doc
        .get("samples")
        .and_then(Value::as_array)
        .ok_or_else(|| {
            CliError(format!(
                "{}: expected an object with a \"samples\" list",
                input.display()
            ))
        })?;

    let nv = model.nv();
    let mut errors = Vec::new();
    let mut parsed = Vec::with_capacity(samples.len());
    for (i, sample) in samples.iter().enumerate() {
        let q = read_vector(sample, i, "q", model.nq());
        let v = read_vector(sample, i, "v", nv);
        let a = read_vector(sample, i, "a", nv);
        match (q, v, a) {
            (Ok(q), Ok(v), Ok(a)) => parsed.push((q, v, a)),
            (q, v, a) => errors.extend([q.err(), v.err(), a.err()].into_iter().flatten()),
        }
    }
    if !errors.is_empty() {
        return Err(CliError(format!(
            "{}: {}",
            input.display(),
            errors.join("; ")
        )));
    }

    let mut ws = Workspace::new(&model);
    let mut d = Derivatives::new(nv);
    let results: Vec<Value> = parsed
        .iter()
        .map(|(q, v, a)| Value::Object(evaluate(&model, &mut ws, &mut d, q, v, a)))
        .collect();
    let doc = json!({
        "model": model.name,
        "nq": model.nq(),
        "nv": nv,
        "nu": model.nu(),
        "samples": results,
    });
    write_output(out, &serde_json::to_string_pretty(&doc)?)
}
