//! Policies on disk: safetensors (an 8-byte little-endian header length, a JSON header naming
//! each tensor's dtype, shape and byte range, then the raw little-endian data), readable from
//! Python with `safetensors.numpy.load_file`.
//!
//! Tensors (all F64): `layers.{l}.weight` (out × in), `layers.{l}.bias` (out), `input_mean`,
//! `input_std` (nq + nv), `output_mean`, `output_std` (nu, or nv for a next-state policy).
//! Metadata: `format = "dircol-policy"`, `version = "2"`, `activation = "tanh"`, `nq`, `nv`
//! (absent in files written before floating bases, which are hinge and slide models: nv = nq),
//! `nu`, `inputs = "q,v"` (qpos as is, quaternions included, then qvel), `output` (`controls`
//! or `next-state`, [`super::Output`]; absent in older files: controls), and the model the
//! policy is for ([`super::ModelIdentity`]): `model` (its name) and `model_topology` (16 hex
//! digits, a hash of the joints' kinds, axes and bodies, the body tree and the actuators).
//!
//! Version 1 files (before model identity) still read ([`load`], with `Policy::model` =
//! `None`), but [`load_for`] refuses them: nothing in them says which model they drive, and
//! an acrobot policy runs on a cart-pole (both nq = 2, nu = 1) without an error. Retraining is
//! the only way to know; a warning would let exactly that mistake through.

use super::mlp::Mlp;
use super::{ModelIdentity, Output, Policy, PolicyError};
use crate::model::Model;
use safetensors::tensor::{Dtype, TensorView};
use safetensors::SafeTensors;
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

const FORMAT: &str = "dircol-policy";
const VERSION: &str = "2";
/// The version before model identity.
const VERSION_WITHOUT_MODEL: &str = "1";

fn bytes(values: &[f64]) -> Vec<u8> {
    values.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The policy as safetensors bytes. Refuses a policy that records no model (its file could
/// not be checked against a problem) and one with non-finite numbers.
pub fn to_bytes(policy: &Policy) -> Result<Vec<u8>, PolicyError> {
    let net = &policy.net;
    let Some(model) = &policy.model else {
        return Err(PolicyError::invalid(
            "model",
            "the policy records no model; make it with Policy::for_model (or set Policy::model)",
        ));
    };
    let inputs = net.sizes.first().copied().unwrap_or(0);
    if model.nq != policy.nq || model.nu != policy.nu || inputs != policy.nq + policy.nv {
        return Err(PolicyError::invalid(
            "model",
            format!(
                "model {model} does not match the policy's nq = {}, nv = {}, nu = {} (or the \
                 network's {} inputs are not nq + nv)",
                policy.nq, policy.nv, policy.nu, inputs
            ),
        ));
    }
    let outputs = net.sizes.last().copied().unwrap_or(0);
    if outputs != policy.width() {
        return Err(PolicyError::invalid(
            "net",
            format!(
                "has {outputs} outputs; a {} policy outputs {}",
                policy.output.as_str(),
                policy.width()
            ),
        ));
    }
    net.validate()?;
    let mut owned: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    let mut at = 0;
    for (l, w) in net.sizes.windows(2).enumerate() {
        let (n_in, n_out) = (w[0], w[1]);
        owned.push((
            format!("layers.{l}.weight"),
            vec![n_out, n_in],
            bytes(&net.params[at..at + n_in * n_out]),
        ));
        at += n_in * n_out;
        owned.push((
            format!("layers.{l}.bias"),
            vec![n_out],
            bytes(&net.params[at..at + n_out]),
        ));
        at += n_out;
    }
    for (name, v) in [
        ("input_mean", &net.input_mean),
        ("input_std", &net.input_std),
        ("output_mean", &net.output_mean),
        ("output_std", &net.output_std),
    ] {
        owned.push((name.to_string(), vec![v.len()], bytes(v)));
    }
    let views = owned
        .iter()
        .map(|(name, shape, data)| {
            TensorView::new(Dtype::F64, shape.clone(), data).map(|view| (name.clone(), view))
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| PolicyError::Format(e.to_string()))?;
    let metadata: HashMap<String, String> = [
        ("format", FORMAT.to_string()),
        ("version", VERSION.to_string()),
        ("activation", "tanh".to_string()),
        ("inputs", "q,v".to_string()),
        ("nq", policy.nq.to_string()),
        ("nv", policy.nv.to_string()),
        ("nu", policy.nu.to_string()),
        ("output", policy.output.as_str().to_string()),
        ("model", model.name.clone()),
        ("model_topology", model.topology.clone()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    safetensors::serialize(views, Some(metadata)).map_err(|e| PolicyError::Format(e.to_string()))
}

fn tensor(st: &SafeTensors<'_>, name: &str, shape: &[usize]) -> Result<Vec<f64>, PolicyError> {
    let view = st
        .tensor(name)
        .map_err(|_| PolicyError::invalid(name, "missing tensor"))?;
    if view.dtype() != Dtype::F64 {
        return Err(PolicyError::invalid(
            name,
            format!("dtype {:?}, expected F64", view.dtype()),
        ));
    }
    if view.shape() != shape {
        return Err(PolicyError::invalid(
            name,
            format!("shape {:?}, expected {shape:?}", view.shape()),
        ));
    }
    Ok(view
        .data()
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("chunks of 8 bytes")))
        .collect())
}

/// Reads a policy from safetensors bytes; every problem names the tensor or metadata key.
pub fn from_bytes(data: &[u8]) -> Result<Policy, PolicyError> {
    let (_, header) =
        SafeTensors::read_metadata(data).map_err(|e| PolicyError::Format(e.to_string()))?;
    let st = SafeTensors::deserialize(data).map_err(|e| PolicyError::Format(e.to_string()))?;
    let empty = HashMap::new();
    let meta = header.metadata().as_ref().unwrap_or(&empty);
    let key = |k: &str| {
        meta.get(k)
            .ok_or_else(|| PolicyError::invalid(format!("metadata.{k}"), "missing"))
    };
    if key("format")? != FORMAT {
        return Err(PolicyError::invalid(
            "metadata.format",
            format!("is \"{}\", expected \"{FORMAT}\"", key("format")?),
        ));
    }
    let version = key("version")?;
    if version != VERSION && version != VERSION_WITHOUT_MODEL {
        return Err(PolicyError::invalid(
            "metadata.version",
            format!(
                "{version} is not supported (this build reads {VERSION_WITHOUT_MODEL} and \
                 {VERSION})"
            ),
        ));
    }
    if key("activation")? != "tanh" {
        return Err(PolicyError::invalid(
            "metadata.activation",
            "only tanh is supported",
        ));
    }
    let count = |k: &str| -> Result<usize, PolicyError> {
        key(k)?
            .parse::<usize>()
            .ok()
            .filter(|&n| (1..=1 << 16).contains(&n))
            .ok_or_else(|| PolicyError::invalid(format!("metadata.{k}"), "not a positive count"))
    };
    let (nq, nu) = (count("nq")?, count("nu")?);
    // Files from before floating bases have no nv: hinge and slide models, nv = nq.
    let nv = if meta.contains_key("nv") {
        count("nv")?
    } else {
        nq
    };
    if nv > nq {
        return Err(PolicyError::invalid(
            "metadata.nv",
            format!("{nv} velocities for {nq} coordinates (nv ≤ nq)"),
        ));
    }
    let model = if version == VERSION {
        let topology = key("model_topology")?;
        if topology.len() != 16 || !topology.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(PolicyError::invalid(
                "metadata.model_topology",
                format!("\"{topology}\" is not 16 hex digits"),
            ));
        }
        Some(ModelIdentity {
            name: key("model")?.clone(),
            nq,
            nu,
            topology: topology.to_ascii_lowercase(),
        })
    } else {
        None
    };
    // Files from before next-state policies have no output: controls.
    let output = match meta.get("output") {
        None => Output::Controls,
        Some(name) => Output::parse(name).ok_or_else(|| {
            PolicyError::invalid(
                "metadata.output",
                format!("is \"{name}\", expected \"controls\" or \"next-state\""),
            )
        })?,
    };
    let width = output.width(nu, nv);
    let layers = st
        .names()
        .iter()
        .filter(|n| n.starts_with("layers.") && n.ends_with(".weight"))
        .count();
    if layers == 0 {
        return Err(PolicyError::invalid("layers.0.weight", "missing tensor"));
    }
    let mut sizes = vec![nq + nv];
    let mut params = Vec::new();
    for l in 0..layers {
        let name = format!("layers.{l}.weight");
        let shape = st
            .tensor(&name)
            .map_err(|_| PolicyError::invalid(&name, "missing tensor"))?
            .shape()
            .to_vec();
        if shape.len() != 2 || shape[1] != sizes[l] || shape[0] == 0 {
            return Err(PolicyError::invalid(
                &name,
                format!("shape {shape:?}, expected [width, {}]", sizes[l]),
            ));
        }
        params.extend(tensor(&st, &name, &shape)?);
        params.extend(tensor(&st, &format!("layers.{l}.bias"), &shape[..1])?);
        sizes.push(shape[0]);
    }
    if sizes[layers] != width {
        let expected = match output {
            Output::Controls => format!("metadata.nu is {nu}"),
            Output::NextState => format!("a next-state policy outputs nv = {nv}"),
        };
        return Err(PolicyError::invalid(
            format!("layers.{}.weight", layers - 1),
            format!("has {} outputs, {expected}", sizes[layers]),
        ));
    }
    let net = Mlp {
        input_mean: tensor(&st, "input_mean", &[nq + nv])?,
        input_std: tensor(&st, "input_std", &[nq + nv])?,
        output_mean: tensor(&st, "output_mean", &[width])?,
        output_std: tensor(&st, "output_std", &[width])?,
        sizes,
        params,
    };
    net.validate()?;
    Ok(Policy {
        net,
        nq,
        nv,
        nu,
        model,
        output,
    })
}

/// A temporary path beside `target` (same folder, so the rename cannot cross file systems).
fn temp_path(target: &Path) -> PathBuf {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut name = std::ffi::OsString::from(".");
    name.push(target.file_name().unwrap_or_default());
    name.push(format!(".{}-{n}.tmp", std::process::id()));
    target.with_file_name(name)
}

/// Writes the policy to `path` atomically: to a temporary file in the same folder, synced,
/// then renamed over `path`, so a failure at any point leaves an old file at `path` whole.
pub fn save(policy: &Policy, path: impl AsRef<Path>) -> Result<(), PolicyError> {
    let path = path.as_ref();
    let bytes = to_bytes(policy)?;
    let io = |e| PolicyError::io(path, e);
    let temp = temp_path(path);
    let written = std::fs::File::create(&temp).and_then(|mut f| {
        f.write_all(&bytes)?;
        f.sync_all()
    });
    if let Err(e) = written.and_then(|()| std::fs::rename(&temp, path)) {
        let _ = std::fs::remove_file(&temp);
        return Err(io(e));
    }
    Ok(())
}

/// Reads a policy from `path`; errors name the file. The policy may record no model (a
/// version 1 file); [`load_for`] reads one for a given model.
pub fn load(path: impl AsRef<Path>) -> Result<Policy, PolicyError> {
    let path = path.as_ref();
    let data = std::fs::read(path).map_err(|e| PolicyError::io(path, e))?;
    from_bytes(&data).map_err(|e| PolicyError::File {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Reads a policy from `path` to drive `model`: refuses a policy trained on another model
/// (the message names both) and one that records no model.
pub fn load_for(path: impl AsRef<Path>, model: &Model) -> Result<Policy, PolicyError> {
    let path = path.as_ref();
    let policy = load(path)?;
    policy.check_model(model).map_err(|e| PolicyError::File {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    Ok(policy)
}
