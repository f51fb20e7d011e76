//! `dircol.inverse`: what `dircol inverse` writes for each sample, as arrays over the samples.

use crate::{invalid, read_model};
use dircol::dynamics::{
    bias_force, inverse_dynamics_derivatives, site_jacobian, site_position, Derivatives, Workspace,
};
use dircol::model::Model;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// The outputs of every sample, row-major, sample after sample.
struct Outputs {
    tau: Vec<f64>,
    mass_matrix: Vec<f64>,
    bias: Vec<f64>,
    /// Per site: positions (N × 3) and translational Jacobians (N × 3 × nv).
    sites: Vec<(Vec<f64>, Vec<f64>)>,
}

/// `name`'s rows as vectors of `columns` finite numbers, or a `ValueError` naming the first
/// entry that is not.
pub(crate) fn samples(
    name: &str,
    array: &PyReadonlyArray2<'_, f64>,
    columns: usize,
) -> PyResult<Vec<f64>> {
    let shape = array.shape();
    if shape[1] != columns {
        return Err(invalid(format!(
            "{name} has shape ({}, {}), the model needs ({}, {columns})",
            shape[0], shape[1], shape[0]
        )));
    }
    let view = array.as_array();
    if let Some(((i, k), x)) = view.indexed_iter().find(|(_, x)| !x.is_finite()) {
        return Err(invalid(format!(
            "{name}[{i}][{k}] must be a finite number, got {x}"
        )));
    }
    Ok(view.iter().copied().collect())
}

fn evaluate(model: &Model, q: &[f64], v: &[f64], a: &[f64]) -> Result<Outputs, String> {
    let (nq, nv) = (model.nq(), model.nv());
    let n = q.len() / nq.max(1);
    let mut out = Outputs {
        tau: Vec::with_capacity(n * nv),
        mass_matrix: Vec::with_capacity(n * nv * nv),
        bias: Vec::with_capacity(n * nv),
        sites: vec![(Vec::with_capacity(3 * n), Vec::with_capacity(3 * nv * n)); model.sites.len()],
    };
    let mut ws = Workspace::new(model);
    let mut d = Derivatives::new(nv);
    let mut bias = vec![0.0; nv];
    let mut jac = vec![0.0; 3 * nv];
    for i in 0..n {
        let (q, v, a) = (
            &q[i * nq..(i + 1) * nq],
            &v[i * nv..(i + 1) * nv],
            &a[i * nv..(i + 1) * nv],
        );
        let failed = |e: dircol::dynamics::DynamicsError| format!("samples[{i}]: {e}");
        inverse_dynamics_derivatives(model, &mut ws, q, v, a, &mut d).map_err(failed)?;
        bias_force(model, &mut ws, q, v, &mut bias).map_err(failed)?;
        out.tau.extend_from_slice(&d.tau);
        out.mass_matrix.extend_from_slice(&d.mass_matrix);
        out.bias.extend_from_slice(&bias);
        for (s, (pos, jacp)) in out.sites.iter_mut().enumerate() {
            site_jacobian(model, &ws, s, &mut jac).map_err(failed)?;
            let p = site_position(model, &ws, s).map_err(failed)?;
            pos.extend_from_slice(&[p.x, p.y, p.z]);
            jacp.extend_from_slice(&jac);
        }
    }
    Ok(out)
}

fn array<'py>(py: Python<'py>, values: Vec<f64>, shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, values).reshape(shape)?.into_any())
}

/// Inverse dynamics, mass matrix, bias force and site positions and Jacobians of N samples, as
/// `dircol inverse` computes them: `q` (N, nq), `v` and `a` (N, nv) in; `tau` (N, nv),
/// `mass_matrix` (N, nv, nv), `bias` (N, nv), `sites` {name: {`pos` (N, 3), `jacp` (N, 3, nv)}}
/// out.
#[pyfunction]
pub fn inverse<'py>(
    py: Python<'py>,
    model_path: PathBuf,
    q: PyReadonlyArray2<'py, f64>,
    v: PyReadonlyArray2<'py, f64>,
    a: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let model = read_model(&model_path)?;
    let (nq, nv) = (model.nq(), model.nv());
    let n = q.shape()[0];
    for (name, x) in [("v", &v), ("a", &a)] {
        if x.shape()[0] != n {
            return Err(invalid(format!(
                "{name} has {} samples, q has {n}",
                x.shape()[0]
            )));
        }
    }
    let (q, v, a) = (
        samples("q", &q, nq)?,
        samples("v", &v, nv)?,
        samples("a", &a, nv)?,
    );
    let outputs = py
        .detach(|| evaluate(&model, &q, &v, &a))
        .map_err(invalid)?;
    let out = PyDict::new(py);
    out.set_item("dofs", model.dof_names())?;
    out.set_item("tau", array(py, outputs.tau, &[n, nv])?)?;
    out.set_item("mass_matrix", array(py, outputs.mass_matrix, &[n, nv, nv])?)?;
    out.set_item("bias", array(py, outputs.bias, &[n, nv])?)?;
    let sites = PyDict::new(py);
    for (site, (pos, jacp)) in model.sites.iter().zip(outputs.sites) {
        let entry = PyDict::new(py);
        entry.set_item("pos", array(py, pos, &[n, 3])?)?;
        entry.set_item("jacp", array(py, jacp, &[n, 3, nv])?)?;
        sites.set_item(&site.name, entry)?;
    }
    out.set_item("sites", sites)?;
    Ok(out)
}
