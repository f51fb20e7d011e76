//! `dircol._dircol`: the Rust half of the `dircol` Python package (python/dircol/ is the rest).
//!
//! A thin layer over the library's public API: [`solve`] reads a problem as `dircol solve`
//! does and returns RESULT.json's instances as dicts of numpy arrays; [`inverse`] evaluates
//! what `dircol inverse` writes for each sample; `identify_json` fits inertial parameters as
//! `dircol identify` does; [`load_model`] names a model's parts. Invalid
//! input raises `ValueError` with the library's message (`file:line:column: field: message`).

mod identify;
mod inverse;
mod policy;
mod robust;
mod solve;
mod table;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::path::Path;

/// A `ValueError` with `message`.
fn invalid(message: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(message.to_string())
}

/// The model at `path`, or a `ValueError` naming the file (as `dircol inverse` does).
fn read_model(path: &Path) -> PyResult<dircol::model::Model> {
    dircol::model::load(path).map_err(|e| invalid(e.in_file(path)))
}

/// `dircol.load_model(path)`: the model's name, sizes and the names of its parts.
#[pyfunction]
fn load_model<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let model = read_model(&path)?;
    let out = pyo3::types::PyDict::new(py);
    out.set_item("name", &model.name)?;
    out.set_item("path", path.display().to_string())?;
    out.set_item("nq", model.nq())?;
    out.set_item("nv", model.nv())?;
    out.set_item("nu", model.nu())?;
    out.set_item("timestep", model.timestep)?;
    out.set_item("qpos", model.qpos_names())?;
    out.set_item("dofs", model.dof_names())?;
    let names = |v: Vec<&String>| v.into_iter().cloned().collect::<Vec<String>>();
    out.set_item(
        "bodies",
        names(model.bodies.iter().map(|b| &b.name).collect()),
    )?;
    out.set_item(
        "joints",
        names(model.joints.iter().map(|j| &j.name).collect()),
    )?;
    out.set_item(
        "actuators",
        names(model.actuators.iter().map(|a| &a.name).collect()),
    )?;
    out.set_item(
        "sites",
        names(model.sites.iter().map(|s| &s.name).collect()),
    )?;
    out.set_item("notes", &model.notes)?;
    Ok(out.into_any())
}

#[pymodule]
fn _dircol(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(solve::solve, m)?)?;
    m.add_function(wrap_pyfunction!(solve::solve_slice, m)?)?;
    m.add_function(wrap_pyfunction!(solve::count, m)?)?;
    m.add_function(wrap_pyfunction!(inverse::inverse, m)?)?;
    m.add_function(wrap_pyfunction!(identify::identify_json, m)?)?;
    m.add_function(wrap_pyfunction!(robust::robust_json, m)?)?;
    m.add_function(wrap_pyfunction!(policy::policy_eval_json, m)?)?;
    m.add_function(wrap_pyfunction!(load_model, m)?)?;
    Ok(())
}
