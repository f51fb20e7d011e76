//! `dircol inverse`: MuJoCo-style `mj_inverse`, `mj_fullM`, `mj_jacSite` for a list of samples.
//!
//! The input is streamed twice ([`crate::samples`]): once to check every sample, then to
//! evaluate and write them one at a time.

use crate::output::AtomicFile;
use crate::samples::{check_samples, read_samples, Pass, STATE};
use crate::CliError;
use dircol::dynamics::{
    bias_force, inverse_dynamics_derivatives, site_jacobian, site_position, Derivatives,
    DynamicsError, Workspace,
};
use dircol::model::{self, Model};
use serde_json::{json, Map, Value};
use std::io::Write;
use std::path::{Path, PathBuf};

fn rows(m: &[f64], ncols: usize) -> Value {
    Value::Array(m.chunks(ncols.max(1)).map(|r| json!(r)).collect())
}

/// Evaluates one sample; `ws` and `d` are reused across samples. Returns the sample's object
/// and the names of its outputs that are not finite (written as null).
fn evaluate(
    model: &Model,
    ws: &mut Workspace,
    d: &mut Derivatives,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> Result<(Map<String, Value>, Vec<String>), DynamicsError> {
    let nv = model.nv();
    inverse_dynamics_derivatives(model, ws, q, v, a, d)?;
    let mut bias = vec![0.0; nv];
    bias_force(model, ws, q, v, &mut bias)?;
    let finite = |x: &[f64]| x.iter().all(|x| x.is_finite());
    let mut non_finite = Vec::new();
    for (name, x) in [
        ("tau", &d.tau[..]),
        ("mass_matrix", &d.mass_matrix[..]),
        ("bias", &bias[..]),
    ] {
        if !finite(x) {
            non_finite.push(name.to_string());
        }
    }
    let mut sites = Map::new();
    let mut jac = vec![0.0; 3 * nv];
    for (s, site) in model.sites.iter().enumerate() {
        site_jacobian(model, ws, s, &mut jac)?;
        let p = site_position(model, ws, s)?;
        if !(finite(&jac) && p.is_finite()) {
            non_finite.push(format!("sites.{}", site.name));
        }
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
    if !non_finite.is_empty() {
        out.insert("non_finite".into(), json!(non_finite));
    }
    Ok((out, non_finite))
}

/// Where the result goes: a file (replaced atomically when complete) or standard output.
enum Sink {
    File(AtomicFile, PathBuf),
    Stdout(String),
}

impl Sink {
    fn write(&mut self, text: &str) -> Result<(), CliError> {
        match self {
            Sink::File(f, path) => f
                .write_all(text.as_bytes())
                .map_err(|e| CliError(format!("cannot write {}: {e}", path.display()))),
            Sink::Stdout(buffer) => {
                buffer.push_str(text);
                if buffer.len() >= 1 << 16 {
                    crate::output::print_stdout(buffer);
                    buffer.clear();
                }
                Ok(())
            }
        }
    }

    fn finish(self) -> Result<(), CliError> {
        match self {
            Sink::File(f, _) => f.commit(),
            Sink::Stdout(buffer) => {
                crate::output::print_stdout(&buffer);
                Ok(())
            }
        }
    }
}

/// `text` with every line but the first indented by `indent`.
fn indented(text: &str, indent: &str) -> String {
    text.replace('\n', &format!("\n{indent}"))
}

pub fn run(model_path: &Path, input: &Path, out: Option<&PathBuf>) -> Result<(), CliError> {
    crate::output::preflight([("--out", out.map(PathBuf::as_path))])?;
    let model = model::load(model_path).map_err(|e| CliError(e.in_file(model_path)))?;
    for line in &model.notes {
        note!("{}: {line}", model_path.display());
    }
    check_samples(input, &model, STATE)?;

    let nv = model.nv();
    let mut sink = match out {
        Some(path) => Sink::File(AtomicFile::create(path)?, path.clone()),
        None => Sink::Stdout(String::new()),
    };
    sink.write(&format!(
        "{{\n  \"model\": {},\n  \"nq\": {},\n  \"nu\": {},\n  \"nv\": {nv},\n  \"dofs\": {},\n  \"samples\": [",
        json!(model.name),
        model.nq(),
        model.nu(),
        json!(model.dof_names())
    ))?;
    let mut ws = Workspace::new(&model);
    let mut d = Derivatives::new(nv);
    let mut index = 0usize;
    let mut non_finite: Vec<String> = Vec::new();
    let mut non_finite_count = 0usize;
    let mut each = |x: &[Vec<f64>]| -> Result<(), CliError> {
        let (sample, bad) = evaluate(&model, &mut ws, &mut d, &x[0], &x[1], &x[2])
            .map_err(|e| CliError(format!("samples[{index}]: {e}")))?;
        if !bad.is_empty() {
            non_finite_count += 1;
            if non_finite.len() < 5 {
                non_finite.push(format!("samples[{index}]: {}", bad.join(", ")));
            }
        }
        let text = serde_json::to_string_pretty(&Value::Object(sample))?;
        let sep = if index == 0 { "\n    " } else { ",\n    " };
        index += 1;
        sink.write(sep)?;
        sink.write(&indented(&text, "    "))?;
        if out.is_none() && crate::output::stdout_closed() {
            // Nobody reads any more (`| head`): stop computing.
            return Err(CliError(String::new()));
        }
        Ok(())
    };
    match read_samples(input, &model, STATE, Pass::Evaluate(&mut each)) {
        Ok(_) => {}
        Err(CliError(m)) if m.is_empty() => return Ok(()),
        Err(e) => return Err(e),
    }
    let close = if index == 0 { "]\n}\n" } else { "\n  ]\n}\n" };
    sink.write(close)?;
    sink.finish()?;
    if non_finite_count > 0 {
        note!(
            "warning: {non_finite_count} of {index} samples have outputs that are not finite \
             (written as null and listed in the sample's \"non_finite\"): the inputs are finite \
             but too large for the dynamics in f64; first: {}",
            non_finite.join("; ")
        );
    }
    Ok(())
}
