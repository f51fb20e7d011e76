//! `dircol.identify`: `dircol identify`'s fit of a model's inertial parameters to samples, its
//! PARAMS.json as text (the Python side turns it into a dict).

use crate::inverse::samples;
use crate::{invalid, read_model};
use dircol::identify::{params_json, FitSettings, Identification, Sample};
use numpy::{PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use std::path::PathBuf;

/// The fit of `model_path`'s inertial parameters to N samples `q` (N, nq), `v`, `a`, `tau`
/// (N, nv) with `prior_weight`: PARAMS.json of `dircol identify` as text. The GIL is released
/// during the fit.
#[pyfunction]
pub fn identify_json<'py>(
    py: Python<'py>,
    model_path: PathBuf,
    q: PyReadonlyArray2<'py, f64>,
    v: PyReadonlyArray2<'py, f64>,
    a: PyReadonlyArray2<'py, f64>,
    tau: PyReadonlyArray2<'py, f64>,
    prior_weight: f64,
) -> PyResult<String> {
    let model = read_model(&model_path)?;
    let (nq, nv) = (model.nq(), model.nv());
    let n = q.shape()[0];
    for (name, x) in [("v", &v), ("a", &a), ("tau", &tau)] {
        if x.shape()[0] != n {
            return Err(invalid(format!(
                "{name} has {} samples, q has {n}",
                x.shape()[0]
            )));
        }
    }
    if n == 0 {
        return Err(invalid("no samples to identify from"));
    }
    let (q, v, a, tau) = (
        samples("q", &q, nq)?,
        samples("v", &v, nv)?,
        samples("a", &a, nv)?,
        samples("tau", &tau, nv)?,
    );
    let fit = move || -> Result<String, String> {
        let at = |e: dircol::identify::IdentifyError| format!("{}: {e}", model_path.display());
        let mut identification = Identification::new(&model).map_err(at)?;
        for i in 0..n {
            let sample = Sample {
                q: &q[i * nq..(i + 1) * nq],
                v: &v[i * nv..(i + 1) * nv],
                a: &a[i * nv..(i + 1) * nv],
                tau: &tau[i * nv..(i + 1) * nv],
            };
            identification
                .add(sample)
                .map_err(|e| format!("samples[{i}]: {e}"))?;
        }
        let settings = FitSettings {
            prior_weight,
            ..FitSettings::default()
        };
        let fit = identification.fit(&settings).map_err(at)?;
        let report = params_json(&model, &fit, &identification, &settings);
        serde_json::to_string(&report).map_err(|e| e.to_string())
    };
    py.detach(fit).map_err(invalid)
}
