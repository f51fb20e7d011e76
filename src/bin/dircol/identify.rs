//! `dircol identify`: the inertial parameters of a model fitted to samples (q, v, a, τ) by least
//! squares ([`dircol::identify`]), written as PARAMS.json and optionally as an MJCF model.

use crate::output::{write_atomic, AtomicFile};
use crate::samples::{check_samples, read_samples, Pass};
use crate::CliError;
use dircol::identify::{params_json, FitSettings, Identification, Sample};
use dircol::model;
use std::io::Write;
use std::path::Path;

/// The fields each sample must have.
const FIELDS: &[&str] = &["q", "v", "a", "tau"];

/// The command's arguments.
pub struct IdentifyArgs<'a> {
    pub model: &'a Path,
    pub input: &'a Path,
    pub prior_weight: f64,
    pub out: Option<&'a Path>,
    pub model_out: Option<&'a Path>,
}

pub fn run(args: &IdentifyArgs) -> Result<(), CliError> {
    crate::output::preflight([("--out", args.out), ("--model-out", args.model_out)])?;
    if !(args.prior_weight.is_finite() && args.prior_weight >= 0.0) {
        return Err(CliError(format!(
            "--prior-weight must be a finite number ≥ 0, got {}",
            args.prior_weight
        )));
    }
    let prior = model::load(args.model).map_err(|e| CliError(e.in_file(args.model)))?;
    for line in &prior.notes {
        note!("{}: {line}", args.model.display());
    }
    let mut identification = Identification::new(&prior)
        .map_err(|e| CliError(format!("{}: {e}", args.model.display())))?;
    check_samples(args.input, &prior, FIELDS)?;
    let mut index = 0usize;
    let mut each = |x: &[Vec<f64>]| -> Result<(), CliError> {
        identification
            .add(Sample {
                q: &x[0],
                v: &x[1],
                a: &x[2],
                tau: &x[3],
            })
            .map_err(|e| CliError(format!("{}: samples[{index}]: {e}", args.input.display())))?;
        index += 1;
        Ok(())
    };
    read_samples(args.input, &prior, FIELDS, Pass::Evaluate(&mut each))?;
    if identification.samples() == 0 {
        return Err(CliError(format!(
            "{}: \"samples\" is empty: nothing to identify from",
            args.input.display()
        )));
    }
    let settings = FitSettings {
        prior_weight: args.prior_weight,
        ..FitSettings::default()
    };
    let fit = identification
        .fit(&settings)
        .map_err(|e| CliError(format!("{}: {e}", args.input.display())))?;
    let report = params_json(&prior, &fit, &identification, &settings);
    let text = serde_json::to_string_pretty(&report)? + "\n";
    if let Some(path) = args.model_out {
        let identified = fit.model(&prior).map_err(|e| {
            CliError(format!(
                "--model-out {}: the identified parameters are not a model: {e} (a prior \
                 weight > 0 pulls what the samples determine poorly toward the prior)",
                path.display()
            ))
        })?;
        write_atomic(path, model::to_mjcf(&identified).as_bytes())?;
    }
    match args.out {
        Some(path) => {
            let mut file = AtomicFile::create(path)?;
            file.write_all(text.as_bytes())
                .map_err(|e| CliError(format!("cannot write {}: {e}", path.display())))?;
            file.commit()?;
            say!(
                "{} parameters from {} samples: {} identifiable combinations, relative residual \
                 {:.2e}; wrote {}",
                fit.parameters.len(),
                identification.samples(),
                fit.rank,
                fit.relative_residual,
                path.display()
            );
        }
        None => crate::output::print_stdout(&text),
    }
    if let Some(path) = args.model_out {
        // Standard output may hold the JSON: the line goes to standard error then.
        if args.out.is_some() {
            say!("wrote the identified model to {}", path.display());
        } else {
            note!("wrote the identified model to {}", path.display());
        }
    }
    Ok(())
}
