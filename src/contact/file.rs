//! Contact problem files: a problem file ([`crate::problem::file`]) plus a `[contact]` table.
//!
//! ```toml
//! [contact]
//! sites = ["heel_r", "toe_r", "heel_l", "toe_l"]   # contact sites; ground is z = 0
//! friction = 1.0              # μ: |f_x| ≤ μ f_z
//! initial_activity = 0.5      # c everywhere in the initial guess
//! phase_knots = 2             # c constant over phases of this many knots (≥ 2)
//! force_weight = 1e-3         # w_on in w(c) = w_on e^{κ (1 − c)}
//! force_steepness = 12.0      # κ
//! distance_weight = 1e4       # contact consistency c (w_d d² + w_s ṗ_x²)
//! slip_weight = 1e2
//! penetration_weight = 1e5    # min(p_z, 0)² at every site and knot
//! limit_weight = 1e3          # soft joint limits below
//! activity_smoothness = 0.0   # (c_b − c_{b−1})² between phases
//! seed = 0                    # stage perturbations (ChaCha8)
//! tolerance = 1e-9            # a stage ends when a step predicts less relative decrease
//! min_advance = 1.0           # what `dircol solve --check` requires (or one per instance)
//! [contact.limits]            # joint = [lower, upper], soft
//! rootz = [-0.13, 0.2]
//! [[contact.stages]]          # continuation stages, in order
//! physics = 1e-3              # w_phys: dynamics-consistency weight
//! consistency = 1.0           # scale on distance_weight and slip_weight
//! iterations = 100
//! perturbation = 0.0          # ± uniform noise on the free configurations before the stage
//! ```
//!
//! The rest of the file is read by [`crate::problem::file::parse_as`] with the `[contact]` table
//! blanked out line by line, so its errors keep their lines and columns; a batch
//! (`[batch]` or `[[instances]]`) gives one contact problem per instance, all with this table.

use super::{ContactProblem, ContactSpec, JointLimit, Stage};
use crate::problem::file::{self, ProblemFile};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StageTable {
    physics: f64,
    #[serde(default = "one")]
    consistency: f64,
    iterations: usize,
    #[serde(default)]
    perturbation: f64,
}

fn one() -> f64 {
    1.0
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ContactTable {
    sites: Vec<String>,
    friction: Option<f64>,
    initial_activity: Option<f64>,
    phase_knots: Option<usize>,
    force_weight: Option<f64>,
    force_steepness: Option<f64>,
    distance_weight: Option<f64>,
    slip_weight: Option<f64>,
    penetration_weight: Option<f64>,
    limit_weight: Option<f64>,
    activity_smoothness: Option<f64>,
    seed: Option<u64>,
    tolerance: Option<f64>,
    #[serde(default)]
    limits: BTreeMap<String, [f64; 2]>,
    stages: Option<Vec<StageTable>>,
    min_advance: Option<MinAdvance>,
}

/// `min_advance`: one number for every instance, or one per instance.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
enum MinAdvance {
    All(f64),
    Each(Vec<f64>),
}

/// A problem file with its `[contact]` table: one contact problem per instance.
#[derive(Clone, Debug)]
pub struct ContactFile {
    pub name: String,
    pub problems: Vec<ContactProblem>,
    /// Per instance, the advance `dircol solve --check` requires (`contact.min_advance`; none:
    /// no advance check).
    pub min_advance: Vec<Option<f64>>,
}

/// Why a contact problem file could not be read; displays as `file[:line:column]: message`.
#[derive(Debug, thiserror::Error)]
pub enum ContactFileError {
    #[error("cannot read problem file {path}: {error}")]
    Io { path: String, error: std::io::Error },
    #[error(transparent)]
    Problem(#[from] file::FileError),
    #[error("{file}{}: {message}", .location.map(|(l, c)| format!(":{l}:{c}")).unwrap_or_default())]
    Contact {
        file: String,
        location: Option<(usize, usize)>,
        message: String,
    },
}

/// Whether the text of a problem file has a `[contact]` table (for `dircol solve` to dispatch).
pub fn has_contact_table(text: &str) -> bool {
    #[derive(Deserialize)]
    struct Probe {
        contact: Option<toml::Value>,
    }
    toml::from_str::<Probe>(text).is_ok_and(|p| p.contact.is_some())
}

/// Reads a contact problem file from its text; `path` names it in messages and resolves the
/// model path.
pub fn parse_as(text: &str, path: impl AsRef<Path>) -> Result<ContactFile, ContactFileError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    #[derive(Deserialize)]
    struct Outer {
        contact: Option<ContactTable>,
    }
    let contact_error = |location, message: String| ContactFileError::Contact {
        file: name.clone(),
        location,
        message,
    };
    // The plain part first: its errors (with lines) come before the contact table's.
    let ProblemFile {
        name: problem_name,
        problems,
        ..
    } = file::parse_as(&file::without_table(text, "contact"), path)?;
    let outer: Outer = toml::from_str(text).map_err(|e| {
        contact_error(
            e.span().map(|s| file::line_column(text, s.start).into()),
            format!("contact: {}", e.message()),
        )
    })?;
    let table = outer
        .contact
        .ok_or_else(|| contact_error(None, "no [contact] table (sites, stages, ...)".into()))?;
    let min_advance = match &table.min_advance {
        None => vec![None; problems.len()],
        Some(MinAdvance::All(a)) => vec![Some(*a); problems.len()],
        Some(MinAdvance::Each(list)) if list.len() == problems.len() => {
            list.iter().map(|a| Some(*a)).collect()
        }
        Some(MinAdvance::Each(list)) => {
            return Err(contact_error(
                None,
                format!(
                    "contact.min_advance: lists {} values for {} instances",
                    list.len(),
                    problems.len()
                ),
            ))
        }
    };
    let mut out = Vec::with_capacity(problems.len());
    for (i, problem) in problems.into_iter().enumerate() {
        let which = if i > 0 {
            format!("instance {i}: ")
        } else {
            String::new()
        };
        let spec = spec_for(&table, &problem.model)
            .map_err(|m| contact_error(None, format!("{which}{m}")))?;
        let cp = ContactProblem {
            problem,
            contact: spec,
        };
        cp.validate()
            .map_err(|e| contact_error(None, format!("{which}{e}")))?;
        out.push(cp);
    }
    Ok(ContactFile {
        name: problem_name,
        problems: out,
        min_advance,
    })
}

// `!(a <= b)` also rejects NaN, deliberately.
#[allow(clippy::neg_cmp_op_on_partial_ord, clippy::field_reassign_with_default)]
fn spec_for(table: &ContactTable, model: &crate::model::Model) -> Result<ContactSpec, String> {
    let mut spec = ContactSpec::default();
    spec.sites = table
        .sites
        .iter()
        .map(|s| {
            model.site_index(s).ok_or_else(|| {
                let known: Vec<&str> = model.sites.iter().map(|s| s.name.as_str()).collect();
                format!(
                    "contact.sites: no site '{s}' in the model (sites: {})",
                    known.join(", ")
                )
            })
        })
        .collect::<Result<_, _>>()?;
    macro_rules! set {
        ($($f:ident),*) => {$(if let Some(v) = table.$f { spec.$f = v; })*};
    }
    set!(
        friction,
        initial_activity,
        phase_knots,
        force_weight,
        force_steepness,
        distance_weight,
        slip_weight,
        penetration_weight,
        limit_weight,
        activity_smoothness,
        seed,
        tolerance
    );
    spec.limits = table
        .limits
        .iter()
        .map(|(joint, [lo, hi])| {
            let j = model.joint_index(joint).ok_or_else(|| {
                format!("contact.limits.{joint}: no joint '{joint}' in the model")
            })?;
            if !(lo <= hi) {
                return Err(format!("contact.limits.{joint}: need lower ≤ upper"));
            }
            Ok(JointLimit {
                joint: j,
                lower: *lo,
                upper: *hi,
            })
        })
        .collect::<Result<_, _>>()?;
    if let Some(stages) = &table.stages {
        spec.stages = stages
            .iter()
            .map(|s| Stage {
                physics: s.physics,
                consistency: s.consistency,
                iterations: s.iterations,
                perturbation: s.perturbation,
            })
            .collect();
    }
    Ok(spec)
}

/// Reads a contact problem file; relative model paths resolve against the file's folder.
pub fn load(path: impl AsRef<Path>) -> Result<ContactFile, ContactFileError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|error| ContactFileError::Io {
        path: path.display().to_string(),
        error,
    })?;
    parse_as(&text, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_contact_table_is_blanked_keeping_lines() {
        let text =
            "a = 1\n[contact]\nsites = []\n[[contact.stages]]\nphysics = 1\n[pins.s]\nq = 1\n";
        assert_eq!(
            file::without_table(text, "contact"),
            "a = 1\n\n\n\n\n[pins.s]\nq = 1\n"
        );
        assert!(has_contact_table(text));
        assert!(!has_contact_table("a = 1\n"));
    }
}
