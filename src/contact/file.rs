//! Contact problem files: a problem file ([`crate::problem::file`]) plus a `[contact]` table.
//!
//! ```toml
//! [contact]
//! sites = ["heel_r", "toe_r", "heel_l", "toe_l"]   # contact sites; ground is z = 0; each
//!                             # listed once, each moved by some joint
//! friction = 1.0              # μ: |f_t| ≤ μ f_z
//! cone_edges = 8              # friction pyramid's edges for models that move in space (≥ 8;
//!                             # planar models use the exact cone)
//! initial_activity = 0.5      # c everywhere in the initial guess
//! phase_knots = 2             # c constant over phases of this many knots (2 ..= horizon)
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
//! min_root_height = 0.2       # the same for the root body's lowest height (m)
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
//! The contact table's values keep their spans, so its errors too read
//! `file:line:column: field: message` ([`crate::problem::file::line_column`]).
//!
//! Two plain keys are refused rather than ignored: `dynamics` (the contact solver never
//! enforces the dynamics rows, hard or soft: the inner solve's residual is a cost weighted by
//! each stage's `physics`) and `[solver]` (the stages set the iterations, `tolerance` the stop).

use super::{ContactProblem, ContactSpec, JointLimit, Stage, DYNAMICS_WITH_CONTACTS};
use crate::problem::file::{self, Location, ProblemFile};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::Path;
use toml::Spanned;

/// `$m!(…)` over the plain scalar keys of the `[contact]` table and their types: the one list
/// that declares them in [`ContactTable`], finds their spans and copies their values.
macro_rules! with_scalar_keys {
    ($m:ident) => {
        $m! {
            friction: f64,
            cone_edges: usize,
            initial_activity: f64,
            phase_knots: usize,
            force_weight: f64,
            force_steepness: f64,
            distance_weight: f64,
            slip_weight: f64,
            penetration_weight: f64,
            limit_weight: f64,
            activity_smoothness: f64,
            seed: u64,
            tolerance: f64
        }
    };
}

// Every value keeps its span (`toml::Spanned`), so that a value found wrong after reading (an
// unknown site, a phase longer than the horizon) is reported at its line and column.

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StageTable {
    physics: Spanned<f64>,
    consistency: Option<Spanned<f64>>,
    iterations: Spanned<usize>,
    perturbation: Option<Spanned<f64>>,
}

/// `[contact.limits]`: joint name = [lower, upper].
type Limits = BTreeMap<Spanned<String>, Spanned<[f64; 2]>>;

/// Declares [`ContactTable`] with the scalar keys of [`with_scalar_keys`].
macro_rules! contact_table {
    ($($f:ident: $t:ty),*) => {
        /// The `[contact]` table as written.
        #[derive(Clone, Debug, Deserialize)]
        #[serde(deny_unknown_fields)]
        struct ContactTable {
            sites: Spanned<Vec<Spanned<String>>>,
            $($f: Option<Spanned<$t>>,)*
            limits: Option<Spanned<Limits>>,
            stages: Option<Spanned<Vec<StageTable>>>,
            /// A number, or one number per instance (read by [`per_instance`]).
            min_advance: Option<Spanned<toml::Value>>,
            /// A number, or one number per instance (read by [`per_instance`]).
            min_root_height: Option<Spanned<toml::Value>>,
        }
    };
}
with_scalar_keys!(contact_table);

/// The keys of the plain part that a contact problem reads differently, with their spans (the
/// plain part itself is read by [`file::parse_as`]); other keys are ignored here.
#[derive(Clone, Debug, Default, Deserialize)]
struct PlainKeys {
    model: Option<Spanned<toml::Value>>,
    effort: Option<Spanned<toml::Value>>,
    bounds: Option<Spanned<toml::Value>>,
    dynamics: Option<Spanned<toml::Value>>,
    solver: Option<Spanned<toml::Value>>,
    velocity_targets: Option<Spanned<toml::Value>>,
}

/// The file's `[contact]` table and its `[[instances]]` entries' plain keys (the top level's
/// are read separately as [`PlainKeys`]: `serde(flatten)` would lose the spans).
#[derive(Deserialize)]
struct Outer {
    contact: Option<Spanned<ContactTable>>,
    instances: Option<Vec<PlainKeys>>,
}

/// A problem file with its `[contact]` table: one contact problem per instance.
#[derive(Clone, Debug)]
pub struct ContactFile {
    /// The file's `name`, or the default (the file's stem).
    pub name: String,
    /// The instances, in order.
    pub problems: Vec<ContactProblem>,
    /// Per instance, the advance `dircol solve --check` requires (`contact.min_advance`; none:
    /// no advance check).
    pub min_advance: Vec<Option<f64>>,
    /// Per instance, the lowest root-body height `--check` allows (`contact.min_root_height`;
    /// none: no height check).
    pub min_root_height: Vec<Option<f64>>,
}

/// Why a contact problem file could not be read. Displays as
/// `file:line:column: [instance i: ]field: message`, like [`file::FileError`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ContactFileError {
    /// The plain part of the file (everything but `[contact]`), or the file could not be read
    /// ([`file::FileError::Io`]).
    #[error(transparent)]
    Problem(#[from] file::FileError),
    /// A value of the `[contact]` table, or a plain key that contact problems refuse.
    #[error(
        "{file}{}: {}{field}: {message}",
        .location.map(|l| format!(":{l}")).unwrap_or_default(),
        .instance.map(|i| format!("instance {i}: ")).unwrap_or_default()
    )]
    Invalid {
        /// The problem file, as named in messages.
        file: String,
        /// Where the field is written (its line and column), when it is written at all.
        location: Option<Location>,
        /// The batch instance, when the problem is only in one instance.
        instance: Option<usize>,
        /// The field's path (`contact.sites[1]`, `contact.stages.physics`, `effort[0]`).
        field: String,
        /// What is wrong with the value.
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

/// The dotted key path toml's deserializer records for an error (`contact.stages.physics`;
/// array indices are not part of it, the line and column are). Without the input, the error's
/// text ends with the line "in `path`".
fn error_keys(e: &toml::de::Error) -> Option<String> {
    let mut bare = e.clone();
    bare.set_input(None);
    let text = bare.to_string();
    text.lines()
        .rev()
        .find_map(|l| Some(l.strip_prefix("in `")?.strip_suffix('`')?.to_string()))
}

/// The index in `field` = `name[i]...`, when `field` starts so.
fn index_in(field: &str, name: &str) -> Option<(usize, String)> {
    let rest = field.strip_prefix(name)?.strip_prefix('[')?;
    let (i, tail) = rest.split_once(']')?;
    Some((i.parse().ok()?, tail.trim_start_matches('.').to_string()))
}

impl ContactTable {
    /// Where the field named `field` (a path as [`super::ContactError`] names it,
    /// `contact.…`) is written; `None` when the file leaves it out.
    fn span_of(&self, field: &str) -> Option<Range<usize>> {
        let rest = field.strip_prefix("contact.")?;
        if let Some((i, _)) = index_in(rest, "sites") {
            return self.sites.get_ref().get(i).map(Spanned::span);
        }
        if let Some(joint) = rest.strip_prefix("limits.") {
            let limits = self.limits.as_ref()?.get_ref();
            return limits
                .iter()
                .find(|(k, _)| k.get_ref() == joint)
                .map(|(_, v)| v.span());
        }
        if let Some((i, key)) = index_in(rest, "stages") {
            let stage = self.stages.as_ref()?.get_ref().get(i)?;
            return match key.as_str() {
                "physics" => Some(stage.physics.span()),
                "iterations" => Some(stage.iterations.span()),
                "consistency" => stage.consistency.as_ref().map(Spanned::span),
                "perturbation" => stage.perturbation.as_ref().map(Spanned::span),
                _ => None,
            };
        }
        macro_rules! scalar {
            ($($f:ident: $t:ty),*) => {
                match rest {
                    "sites" => Some(self.sites.span()),
                    "limits" => self.limits.as_ref().map(Spanned::span),
                    "stages" => self.stages.as_ref().map(Spanned::span),
                    "min_advance" => self.min_advance.as_ref().map(Spanned::span),
                    "min_root_height" => self.min_root_height.as_ref().map(Spanned::span),
                    $(stringify!($f) => self.$f.as_ref().map(Spanned::span),)*
                    _ => None,
                }
            };
        }
        with_scalar_keys!(scalar)
    }
}

impl PlainKeys {
    /// Where the plain field `field` (`effort[0]`, `bounds`) is written, in these keys.
    fn span_of(&self, field: &str) -> Option<Range<usize>> {
        let key = field.split(['[', '.']).next().unwrap_or(field);
        let value = match key {
            "model" => &self.model,
            "effort" => &self.effort,
            "bounds" => &self.bounds,
            "dynamics" => &self.dynamics,
            "solver" => &self.solver,
            "velocity_targets" => &self.velocity_targets,
            _ => return None,
        };
        value.as_ref().map(Spanned::span)
    }
}

/// The file being read, for locating its errors.
struct Located<'a> {
    text: &'a str,
    file: String,
    table: Spanned<ContactTable>,
    plain: PlainKeys,
    entries: Vec<PlainKeys>,
}

impl Located<'_> {
    fn error(
        &self,
        field: impl Into<String>,
        span: Option<Range<usize>>,
        instance: Option<usize>,
        message: impl Into<String>,
    ) -> ContactFileError {
        ContactFileError::Invalid {
            file: self.file.clone(),
            location: span.map(|s| file::line_column(self.text, s.start)),
            instance,
            field: field.into(),
            message: message.into(),
        }
    }

    /// Where `field` is written: in the contact table (else at its `[contact]` header), or,
    /// for a plain key, in `[[instances]]` entry `entry` when that states it, else at the top
    /// level; control bounds not written come from the model, so they point at `model`.
    fn span_of(&self, field: &str, entry: Option<usize>) -> Option<Range<usize>> {
        if field.starts_with("contact.") {
            return self
                .table
                .get_ref()
                .span_of(field)
                .or_else(|| Some(self.table.span()));
        }
        let in_entry = entry
            .and_then(|i| self.entries.get(i))
            .and_then(|e| e.span_of(field));
        in_entry
            .or_else(|| self.plain.span_of(field))
            .or_else(|| (field == "bounds").then(|| self.plain.span_of("model"))?)
    }
}

/// Reads a contact problem file from its text; `path` names it in messages and resolves the
/// model path.
pub fn parse_as(text: &str, path: impl AsRef<Path>) -> Result<ContactFile, ContactFileError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    // The plain part first: its errors (with lines) come before the contact table's.
    let ProblemFile {
        name: problem_name,
        problems,
        ..
    } = file::parse_as(&file::without_table(text, "contact"), path)?;
    let serde_error = |e: toml::de::Error| ContactFileError::Invalid {
        file: name.clone(),
        location: e.span().map(|s| file::line_column(text, s.start)),
        instance: None,
        field: error_keys(&e).unwrap_or_else(|| "contact".into()),
        message: e.message().to_string(),
    };
    let outer: Outer = toml::from_str(text).map_err(serde_error)?;
    let plain: PlainKeys = toml::from_str(text).map_err(serde_error)?;
    let Some(table) = outer.contact else {
        return Err(ContactFileError::Invalid {
            file: name,
            location: None,
            instance: None,
            field: "contact".into(),
            message: "no [contact] table (sites, stages, ...)".into(),
        });
    };
    let doc = Located {
        text,
        file: name,
        table,
        plain,
        entries: outer.instances.unwrap_or_default(),
    };
    // Keys of the plain problem that the contact solver has no use for: refused rather than
    // ignored, so that no setting is silently dropped.
    let refused = [
        ("dynamics", DYNAMICS_WITH_CONTACTS),
        (
            "solver",
            "does not apply with contacts: the contact solver runs `iterations` per \
             [[contact.stages]] entry and stops a stage by `contact.tolerance`; leave [solver] out",
        ),
    ];
    for (key, message) in refused {
        if let Some(span) = doc.plain.span_of(key) {
            return Err(doc.error(key, Some(span), None, message));
        }
        for (i, entry) in doc.entries.iter().enumerate() {
            if let Some(span) = entry.span_of(key) {
                return Err(doc.error(key, Some(span), Some(i), message));
            }
        }
    }
    let table = doc.table.get_ref();
    let min_advance = per_instance(&doc, "min_advance", &table.min_advance, problems.len())?;
    let min_root_height = per_instance(
        &doc,
        "min_root_height",
        &table.min_root_height,
        problems.len(),
    )?;
    let batch = problems.len() > 1;
    let mut out = Vec::with_capacity(problems.len());
    for (i, problem) in problems.into_iter().enumerate() {
        let instance = batch.then_some(i);
        let spec = spec_for(doc.table.get_ref(), &problem.model)
            .map_err(|(field, span, message)| doc.error(field, Some(span), instance, message))?;
        let cp = ContactProblem {
            problem,
            contact: spec,
        };
        cp.validate().map_err(|e| {
            let span = doc.span_of(e.field(), instance);
            doc.error(e.field(), span, instance, e.message())
        })?;
        out.push(cp);
    }
    Ok(ContactFile {
        name: problem_name,
        problems: out,
        min_advance,
        min_root_height,
    })
}

/// `contact.KEY` (`min_advance`, `min_root_height`, in metres): one finite number for every
/// instance, or one per instance.
fn per_instance(
    doc: &Located<'_>,
    key: &str,
    value: &Option<Spanned<toml::Value>>,
    instances: usize,
) -> Result<Vec<Option<f64>>, ContactFileError> {
    let Some(value) = value else {
        return Ok(vec![None; instances]);
    };
    let field = format!("contact.{key}");
    let fail = |field: String, message: String| doc.error(field, Some(value.span()), None, message);
    let number = |field: String, v: &toml::Value| match v {
        toml::Value::Float(x) if x.is_finite() => Ok(*x),
        toml::Value::Integer(n) => Ok(*n as f64),
        toml::Value::Float(x) => Err(fail(field, format!("must be a finite number, got {x}"))),
        other => Err(fail(
            field,
            format!("must be a number (metres), got {}", other.type_str()),
        )),
    };
    match value.get_ref() {
        toml::Value::Array(list) if list.len() == instances => list
            .iter()
            .enumerate()
            .map(|(i, v)| number(format!("{field}[{i}]"), v).map(Some))
            .collect(),
        toml::Value::Array(list) => Err(fail(
            field.clone(),
            format!(
                "lists {} values for {instances} instance{}",
                list.len(),
                if instances == 1 { "" } else { "s" }
            ),
        )),
        v => Ok(vec![Some(number(field.clone(), v)?); instances]),
    }
}

/// The contact spec of one instance (`model` resolves the names); an error is (field, span,
/// message). The values are checked by [`ContactProblem::validate`].
#[allow(clippy::field_reassign_with_default)]
fn spec_for(
    table: &ContactTable,
    model: &crate::model::Model,
) -> Result<ContactSpec, (String, Range<usize>, String)> {
    let mut spec = ContactSpec::default();
    spec.sites = table
        .sites
        .get_ref()
        .iter()
        .enumerate()
        .map(|(i, s)| {
            model.site_index(s.get_ref()).ok_or_else(|| {
                let known: Vec<&str> = model.sites.iter().map(|s| s.name.as_str()).collect();
                (
                    format!("contact.sites[{i}]"),
                    s.span(),
                    format!(
                        "no site '{}' in the model (sites: {})",
                        s.get_ref(),
                        if known.is_empty() {
                            "none".into()
                        } else {
                            known.join(", ")
                        }
                    ),
                )
            })
        })
        .collect::<Result<_, _>>()?;
    macro_rules! set {
        ($($f:ident: $t:ty),*) => {$(if let Some(v) = &table.$f { spec.$f = *v.get_ref(); })*};
    }
    with_scalar_keys!(set);
    if let Some(limits) = &table.limits {
        spec.limits = limits
            .get_ref()
            .iter()
            .map(|(joint, bounds)| {
                let name = joint.get_ref();
                let j = model.joint_index(name).ok_or_else(|| {
                    (
                        format!("contact.limits.{name}"),
                        joint.span(),
                        format!("no joint '{name}' in the model"),
                    )
                })?;
                let [lower, upper] = *bounds.get_ref();
                Ok(JointLimit {
                    joint: j,
                    lower,
                    upper,
                })
            })
            .collect::<Result<_, _>>()?;
    }
    if let Some(stages) = &table.stages {
        spec.stages = stages
            .get_ref()
            .iter()
            .map(|s| Stage {
                physics: *s.physics.get_ref(),
                consistency: s.consistency.as_ref().map_or(1.0, |c| *c.get_ref()),
                iterations: *s.iterations.get_ref(),
                perturbation: s.perturbation.as_ref().map_or(0.0, |p| *p.get_ref()),
            })
            .collect();
    }
    Ok(spec)
}

/// Reads a contact problem file; relative model paths resolve against the file's folder.
pub fn load(path: impl AsRef<Path>) -> Result<ContactFile, ContactFileError> {
    let path = path.as_ref();
    let text = file::read_text(path)?;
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
