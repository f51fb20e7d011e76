//! Problem files: one problem, or a batch of instances, in TOML.
//!
//! ```toml
//! name = "cartpole_swingup"        # optional; default: the file's stem
//! model = "../models/cartpole.xml" # MJCF (.xml) or URDF (.urdf), relative to this file
//! root = "fixed"                   # URDF only: "fixed" (default) or "free" (a floating base)
//! horizon = 100                    # T: knots 0..=T
//! timestep = 0.02                  # h; default: the model's <option timestep>
//! dynamics = "hard"                # unactuated rows of tau: "hard" (default) or { soft = 1000.0 }
//! effort = 1.0                     # R: cost h Σ_t Σ_k R_k u_tk²; scalar or one per actuator
//! initial_guess = "linear"         # straight line between the first and last pin (default),
//!                                  # or a list of T+1 configurations
//!
//! [pins.start]                     # q_t = q exactly at these knots; any name
//! knots = [0, 1]                   # "all", one knot or a list; -1 is T, -2 is T-1
//! q = [0.0, 0.0]
//! [pins.goal]
//! knots = [-2, -1]
//! q = [0.0, 3.141592653589793]
//!
//! [targets.upright]                # cost Σ_i w_i (q_ti − q_i)² at each knot
//! knots = "all"
//! q = [0.0, 3.14159]
//! weight = 1.0                     # scalar or one per coordinate; default 1
//! [velocity_targets.rest]          # cost Σ_i w_i (v_ti − v_i)², knots 1..=T
//! knots = [-1]
//! v = [0.0, 0.0]
//! [site_targets.tip]               # cost w |p_site(q_t) − pos|²
//! site = "tip"
//! knots = [-1]
//! pos = [0.0, 0.0, 1.0]
//! weight = 100.0
//!
//! [bounds]                         # default: the model's ctrlrange, hard; `bounds = false`: none
//! lower = -10.0                    # scalar or one per actuator; absent: the model's (or −∞)
//! upper = 10.0
//! mode = "hard"                    # or { soft = 100.0 }
//!
//! [bodies.pole]                    # model-parameter overrides (per instance)
//! mass = 0.3                       # the inertia scales with it (same shape, new density)
//! com = [0.0, 0.0, -0.5]           # optional
//! inertia = [0.001, 0.001, 0.001]  # optional: diagonal, or ixx iyy izz ixy ixz iyz
//!
//! [solver]                         # optional overrides of solver::Settings (whole file)
//! max_iterations = 3000
//! sqp = true                       # false: augmented Lagrangian for the dynamics rows too
//! ```
//!
//! A batch is either a **sampled family** or a **list of instances** (not both):
//!
//! ```toml
//! [batch]
//! count = 1024
//! seed = 1                         # default 0; the same seed gives the same instances
//! [batch.uniform]                  # "path" = [lo, hi]: paths into this file's own tables
//! "pins.goal.q[0]" = [-1.0, 1.0]
//! [batch.normal]                   # "path" = [mean, std]
//! "bodies.pole.mass" = [0.3, 0.03]
//! ```
//!
//! ```toml
//! [[instances]]                    # partial tables, each deep-merged over the rest of the file
//! pins.goal.q = [0.5, 3.141592653589793]
//! [[instances]]
//! horizon = 80                     # negative knots resolve per instance
//! ```
//!
//! A family draws (ChaCha8, seeded) instance by instance, the `uniform` paths then the `normal`
//! ones, each in sorted order; a path must name a number that the file itself states. Each
//! instance is checked like a written file. Errors name the file, line and column, the field
//! (`pins.goal.q`), and, within a batch, the instance; unknown keys are errors.
//!
//! # Example
//!
//! ```
//! let text = r#"
//!     model = "models/cartpole.xml"
//!     horizon = 100
//!     bounds = false
//!     [pins.start]
//!     knots = [0, 1]
//!     q = [0.0, 0.0]
//!     [pins.goal]
//!     knots = [-2, -1]
//!     q = [0.0, 3.141592653589793]
//!     [batch]
//!     count = 4
//!     [batch.uniform]
//!     "pins.goal.q[0]" = [-1.0, 1.0]
//! "#;
//! let file = dircol::problem::file::parse(text, env!("CARGO_MANIFEST_DIR")).unwrap();
//! assert_eq!(file.problems.len(), 4);
//! // -1 is the last knot, T = 100.
//! assert_eq!(file.problems[0].pins.iter().map(|p| p.knot).max(), Some(100));
//!
//! let err = dircol::problem::file::parse("model = 'models/cartpole.xml'\nhorizon = 'ten'\n", ".")
//!     .unwrap_err();
//! assert!(err.to_string().contains("2:11: horizon: invalid type"), "{err}");
//! ```

mod batch;
mod extra;
mod spans;
mod spec;

use crate::model::ModelError;
use crate::problem::{Problem, ProblemError};
use crate::settings::Settings;
use batch::FieldPath;
pub(crate) use extra::ExtraTable;
pub use extra::TableError;
pub use spans::Spans;
use spec::{BuildError, Models, Spec};
use std::fmt;
use std::path::{Path, PathBuf};

/// A problem file read: its name, the instances, and the solver settings for all of them.
#[derive(Clone, Debug)]
pub struct ProblemFile {
    /// The file's `name`, or the default (the file's stem).
    pub name: String,
    /// The instances: one, or every instance of the batch, in order.
    pub problems: Vec<Problem>,
    /// The `[solver]` settings, for every instance.
    pub settings: Settings,
}

/// A 1-based line and column in the problem file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Location {
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
}

impl From<Location> for (usize, usize) {
    fn from(l: Location) -> Self {
        (l.line, l.column)
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.column)
    }
}

/// Why a problem file could not be read. Displays as `file:line:column: field: message`;
/// [`std::error::Error::source`] gives the error underneath where there is one: the
/// `std::io::Error` of [`FileError::Io`], the (boxed) `toml::de::Error` of
/// [`FileError::Syntax`] and `ModelError` of [`FileError::Model`].
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file could not be read.
    #[error("cannot read problem file {}: {error}", .path.display())]
    Io {
        /// The file's path.
        path: PathBuf,
        /// Why reading it failed.
        #[source]
        error: std::io::Error,
    },
    /// Malformed TOML.
    #[error("{file}:{location}: invalid TOML: {message}")]
    Syntax {
        /// The problem file, as named in messages.
        file: String,
        /// Where the TOML breaks.
        location: Location,
        /// toml's message.
        message: String,
        /// toml's own error, whose message `message` is (boxed: it would double the size of
        /// every `Result` that carries a `FileError`).
        source: Box<toml::de::Error>,
    },
    /// A missing, unknown, mistyped or out-of-range value; `field` is its path (`pins.goal.q`).
    #[error("{}{}{message}", prefix(.file, .location, .instance), field_prefix(.field))]
    Invalid {
        /// The problem file, as named in messages.
        file: String,
        /// The value's path in the file.
        field: String,
        /// Where the value is written, when it is in the text.
        location: Option<Location>,
        /// The batch instance, when the problem is only in one instance.
        instance: Option<usize>,
        /// What is wrong with the value.
        message: String,
    },
    /// The model file (at `path`, resolved against the problem file's folder) failed to load.
    #[error("{}{}", prefix(.file, .location, .instance), model_message(.path, .error))]
    Model {
        /// The problem file, as named in messages.
        file: String,
        /// The model file's resolved path.
        path: PathBuf,
        /// Where the `model` value is written.
        location: Option<Location>,
        /// The batch instance, when the model is only in one instance.
        instance: Option<usize>,
        /// Why the model failed to load.
        #[source]
        error: Box<ModelError>,
    },
}

fn prefix(file: &str, location: &Option<Location>, instance: &Option<usize>) -> String {
    let at = location.map(|l| format!(":{l}")).unwrap_or_default();
    let which = instance
        .map(|i| format!("instance {i}: "))
        .unwrap_or_default();
    format!("{file}{at}: {which}")
}

fn field_prefix(field: &str) -> String {
    if field.is_empty() {
        String::new()
    } else {
        format!("{field}: ")
    }
}

fn model_message(path: &Path, error: &ModelError) -> String {
    match error {
        ModelError::Io { source: e, .. } => {
            format!("model: cannot read model file {}: {e}", path.display())
        }
        e => format!("model: {}", e.in_file(path)),
    }
}

/// The text of the problem file at `path` ([`FileError::Io`] where it cannot be read); the
/// readers of plain, contact and robust files all start here.
pub fn read_text(path: &Path) -> Result<String, FileError> {
    std::fs::read_to_string(path).map_err(|error| FileError::Io {
        path: path.to_path_buf(),
        error,
    })
}

/// Reads a problem file; relative model paths resolve against the file's folder.
pub fn load(path: impl AsRef<Path>) -> Result<ProblemFile, FileError> {
    let path = path.as_ref();
    let text = read_text(path)?;
    parse_as(&text, path)
}

/// Reads a problem file from text; relative model paths resolve against `base_dir`. Errors name
/// the file `<problem>`.
pub fn parse(text: &str, base_dir: impl AsRef<Path>) -> Result<ProblemFile, FileError> {
    read(text, base_dir.as_ref(), "<problem>", "problem")
}

/// Reads the text of the problem file at `path` (for callers that preprocess the file): models
/// resolve against its folder, errors name it, and the default name is its stem.
pub fn parse_as(text: &str, path: impl AsRef<Path>) -> Result<ProblemFile, FileError> {
    let path = path.as_ref();
    let base_dir = path.parent().unwrap_or(Path::new(""));
    let stem = path
        .file_stem()
        .map_or("problem".into(), |s| s.to_string_lossy());
    read(text, base_dir, &path.display().to_string(), &stem)
}

/// The parsed document with its spans, for turning field paths into lines and columns.
struct Document<'a> {
    file: &'a str,
    spans: Spans<'a>,
}

/// The text with every line of the table `[name]` (and its sub-tables `[name.…]`) blanked, so
/// that a command with its own table (`[robust]`, `[contact]`, `[policy]`) can hand the rest to
/// [`parse`], which refuses unknown keys. Line numbers are kept, so messages still point at the
/// user's lines.
pub fn without_table(text: &str, name: &str) -> String {
    let mut inside = false;
    let mut out = String::with_capacity(text.len());
    for line in text.split_inclusive('\n') {
        let trimmed = line.trim_start();
        if trimmed.starts_with('[') {
            let header = trimmed.trim_start_matches('[').trim_start();
            inside = header
                .strip_prefix(name)
                .is_some_and(|rest| rest.starts_with([']', '.', ' ']));
        }
        if inside {
            if line.ends_with('\n') {
                out.push('\n');
            }
        } else {
            out.push_str(line);
        }
    }
    out
}

/// Line and column (1-based, in characters) of byte `offset` in `text`.
pub fn line_column(text: &str, offset: usize) -> Location {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    Location {
        line: before.matches('\n').count() + 1,
        column: before[line_start..].chars().count() + 1,
    }
}

/// The key of serde's "missing field `key`" message.
fn missing_key(message: &str) -> Option<&str> {
    message
        .strip_prefix("missing field `")?
        .split_once('`')
        .map(|(key, _)| key)
}

impl<'a> Document<'a> {
    fn new(text: &'a str, file: &'a str) -> Result<Self, FileError> {
        let spans = Spans::parse(text).map_err(|e| FileError::Syntax {
            file: file.to_string(),
            location: line_column(text, e.span().map_or(0, |s| s.start)),
            message: e.message().to_string(),
            source: Box::new(e),
        })?;
        Ok(Document { file, spans })
    }

    fn locate(&self, path: &FieldPath) -> Option<(Location, bool)> {
        self.spans.locate_path(path)
    }

    /// A field error located in the file; for `[[instances]]` entry `i`, inside the entry when
    /// it states the field.
    fn invalid(
        &self,
        field: FieldPath,
        message: String,
        instance: Option<usize>,
        in_entry: bool,
    ) -> FileError {
        let inside = instance.filter(|_| in_entry).and_then(|i| {
            let mut inside = FieldPath::default().key("instances").index(i);
            inside.0.extend(field.0.iter().cloned());
            self.locate(&inside)
        });
        let location = match (inside, self.locate(&field)) {
            (Some((here, true)), _) => Some(here),
            (_, Some((there, _))) => Some(there),
            (Some((here, false)), None) => Some(here),
            (None, None) => None,
        };
        FileError::Invalid {
            file: self.file.to_string(),
            field: field.to_string(),
            location,
            instance,
            message,
        }
    }

    fn build_error(&self, e: BuildError, instance: Option<usize>, in_entry: bool) -> FileError {
        match e {
            BuildError::Field { field, message } => {
                self.invalid(field, message, instance, in_entry)
            }
            BuildError::Model { path, error } => {
                let model = FieldPath::default().key("model");
                let location = match self.invalid(model, String::new(), instance, in_entry) {
                    FileError::Invalid { location, .. } => location,
                    _ => None,
                };
                FileError::Model {
                    file: self.file.to_string(),
                    path,
                    location,
                    instance,
                    error: Box::new(error),
                }
            }
            // A field the file states (`model`, `effort`, `pins.goal.q[1]`) is located there;
            // others (`actuator 'slider'`) belong to the model.
            BuildError::Problem(ProblemError::Invalid { field, message }) => {
                match FieldPath::parse(&field) {
                    Ok(path) => self.invalid(path, message, instance, in_entry),
                    Err(_) => FileError::Invalid {
                        file: self.file.to_string(),
                        field,
                        location: self.locate(&FieldPath::default().key("model")).map(|l| l.0),
                        instance,
                        message,
                    },
                }
            }
        }
    }

    /// A deserialization error of the file's own text, located by its span. A missing key is
    /// named with the path of its table (`pins.start.q`, or `horizon` at the top level) and
    /// located at that table, since serde's span for it is the whole table.
    fn serde_error(&self, e: &toml::de::Error) -> FileError {
        let (location, field, message) = self.spans.locate_error(e);
        FileError::Invalid {
            file: self.file.to_string(),
            field,
            location,
            instance: None,
            message,
        }
    }

    /// A deserialization error of an edited table (a batch instance): the table is written back
    /// to text and read again, which gives the span and so the field.
    fn instance_error(
        &self,
        table: &toml::Table,
        e: &toml::de::Error,
        instance: usize,
        in_entry: bool,
    ) -> FileError {
        let field = toml::to_string(table).ok().and_then(|text| {
            let span = toml::from_str::<Spec>(&text).err()?.span()?;
            Some(Spans::parse(&text).ok()?.path_at(span.start))
        });
        self.invalid(
            field.unwrap_or_default(),
            e.message().to_string(),
            Some(instance),
            in_entry,
        )
    }
}

/// Keys an `[[instances]]` entry may not set, since they describe the whole file.
const FILE_WIDE: [&str; 4] = ["name", "solver", "batch", "instances"];

fn read(
    text: &str,
    base_dir: &Path,
    file: &str,
    default_name: &str,
) -> Result<ProblemFile, FileError> {
    let source = Source::new(text.to_string(), base_dir, file, default_name)?;
    let problems = source.instances().collect::<Result<Vec<_>, _>>()?;
    Ok(ProblemFile {
        name: source.name,
        problems,
        settings: source.settings,
    })
}

/// A problem file opened for streaming: everything about the file itself is checked when it is
/// opened ([`open`]), and its instances are built one at a time by [`Source::instances`], so a
/// batch of a million instances never needs a million problems in memory.
///
/// Errors of the file itself (syntax, unknown keys, a bad `[batch]`, an `[[instances]]` entry
/// that does not build, a family whose written values do not build) come from [`open`]. A
/// sampled instance that is invalid only because of its draws (a negative mass from a wide
/// normal) comes as an `Err` of that instance from the iterator; the others are unaffected.
///
/// ```
/// let text = r#"
///     model = "models/cartpole.xml"
///     horizon = 20
///     [bodies.pole]
///     mass = 0.3
///     [batch]
///     count = 64
///     [batch.normal]
///     "bodies.pole.mass" = [0.3, 0.3]
/// "#;
/// let source = dircol::problem::file::Source::new(
///     text.to_string(), env!("CARGO_MANIFEST_DIR").as_ref(), "family.toml", "family",
/// ).unwrap();
/// assert_eq!(source.count(), 64);
/// let (valid, invalid): (Vec<_>, Vec<_>) = source.instances().partition(|p| p.is_ok());
/// assert!(!valid.is_empty() && !invalid.is_empty()); // some draws are negative masses
/// let e = invalid[0].as_ref().unwrap_err().to_string();
/// assert!(e.contains("bodies.pole.mass") && e.contains("instance"), "{e}");
/// ```
pub struct Source {
    text: String,
    file: String,
    /// The models loaded while checking the file, shared by every iteration.
    models: Models,
    /// The file's `name`, or the default (the file's stem).
    pub name: String,
    /// The `[solver]` settings, for every instance.
    pub settings: Settings,
    kind: Kind,
}

enum Kind {
    /// No batch: the one problem.
    Single(Box<Problem>),
    /// `[batch]`: instances drawn in order.
    Family(Box<batch::Sampler>),
    /// `[[instances]]`: each entry merged over the rest of the file (checked at open).
    Entries(Vec<toml::Table>),
}

/// Opens the problem file at `path` for streaming (see [`Source`]).
pub fn open(path: impl AsRef<Path>) -> Result<Source, FileError> {
    let path = path.as_ref();
    let text = read_text(path)?;
    open_as(text, path)
}

/// [`open`] for a file's text already read: models resolve against `path`'s folder, errors
/// name it, and the default name is its stem.
pub fn open_as(text: String, path: impl AsRef<Path>) -> Result<Source, FileError> {
    let path = path.as_ref();
    let base_dir = path.parent().unwrap_or(Path::new(""));
    let stem = path
        .file_stem()
        .map_or("problem".into(), |s| s.to_string_lossy());
    Source::new(text, base_dir, &path.display().to_string(), &stem)
}

impl Source {
    /// Opens the text of a problem file: relative model paths resolve against `base_dir`,
    /// errors name `file`, and `default_name` is the name when the file gives none.
    pub fn new(
        text: String,
        base_dir: &Path,
        file: &str,
        default_name: &str,
    ) -> Result<Self, FileError> {
        let doc = Document::new(&text, file)?;
        let spec: Spec = toml::from_str(&text).map_err(|e| doc.serde_error(&e))?;
        let settings = match &spec.solver {
            Some(s) => s
                .settings()
                .map_err(|(field, message)| doc.invalid(field, message, None, false))?,
            None => Settings::default(),
        };
        let name = spec
            .name
            .clone()
            .unwrap_or_else(|| default_name.to_string());
        let mut models = Models::new(base_dir);
        let mut base: toml::Table = toml::from_str(&text).map_err(|e| doc.serde_error(&e))?;
        base.remove("batch");
        base.remove("instances");
        let kind = match (&spec.batch, &spec.instances) {
            (None, None) => Kind::Single(Box::new(
                spec.build(&mut models)
                    .map_err(|e| doc.build_error(e, None, false))?,
            )),
            (Some(_), Some(_)) => {
                return Err(doc.invalid(
                    FieldPath::default().key("instances"),
                    "a file gives either [batch] or [[instances]], not both".into(),
                    None,
                    false,
                ))
            }
            (Some(family), None) => {
                let sampler = batch::Sampler::new(&base, family)
                    .map_err(|e| doc.invalid(e.field, e.message, None, false))?;
                // The values the file writes must make a problem themselves: what fails there
                // fails every instance, and is the file's error, not the draws'.
                spec.build(&mut models)
                    .map_err(|e| doc.build_error(e, None, false))?;
                Kind::Family(Box::new(sampler))
            }
            (None, Some(entries)) => {
                if entries.is_empty() {
                    return Err(doc.invalid(
                        FieldPath::default().key("instances"),
                        "lists no instances".into(),
                        None,
                        false,
                    ));
                }
                let mut tables = Vec::with_capacity(entries.len());
                for (i, entry) in entries.iter().enumerate() {
                    if let Some(k) = entry.keys().find(|k| FILE_WIDE.contains(&k.as_str())) {
                        return Err(doc.invalid(
                            FieldPath::default().key("instances").index(i).key(k),
                            format!(
                                "`{k}` applies to the whole file; set it outside [[instances]]"
                            ),
                            Some(i),
                            false,
                        ));
                    }
                    let mut table = base.clone();
                    batch::deep_merge(&mut table, entry);
                    // Written by the user, so checked now: an entry that does not build is an
                    // error of the file.
                    build_table(&doc, &table, i, true, &mut models)?;
                    tables.push(table);
                }
                Kind::Entries(tables)
            }
        };
        drop(doc);
        Ok(Source {
            text,
            file: file.to_string(),
            models,
            name,
            settings,
            kind,
        })
    }

    /// How many instances the file describes.
    pub fn count(&self) -> usize {
        match &self.kind {
            Kind::Single(_) => 1,
            Kind::Family(s) => s.count,
            Kind::Entries(t) => t.len(),
        }
    }

    /// The instances in order, each built when it is reached. Only a sampled instance can be
    /// an `Err` (see [`Source`]).
    pub fn instances(&self) -> Instances<'_> {
        Instances {
            source: self,
            models: self.models.clone(),
            sampler: match &self.kind {
                Kind::Family(s) => Some((**s).clone()),
                _ => None,
            },
            next: 0,
        }
    }
}

/// The iterator of [`Source::instances`].
pub struct Instances<'s> {
    source: &'s Source,
    models: Models,
    sampler: Option<batch::Sampler>,
    next: usize,
}

impl Iterator for Instances<'_> {
    type Item = Result<Problem, FileError>;

    fn next(&mut self) -> Option<Self::Item> {
        let i = self.next;
        if i >= self.source.count() {
            return None;
        }
        self.next += 1;
        let source = self.source;
        let from_table =
            |table: &toml::Table, in_entry: bool, models: &mut Models| match Document::new(
                &source.text,
                &source.file,
            ) {
                Ok(doc) => build_table(&doc, table, i, in_entry, models),
                Err(e) => Err(e),
            };
        Some(match &source.kind {
            Kind::Single(p) => Ok((**p).clone()),
            Kind::Entries(tables) => from_table(&tables[i], true, &mut self.models),
            Kind::Family(_) => {
                let sampler = self.sampler.as_mut().expect("a family has a sampler");
                from_table(&sampler.next_table(), false, &mut self.models)
            }
        })
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.source.count() - self.next;
        (left, Some(left))
    }
}

/// Builds instance `i` from its table; errors are located in `doc` (inside the `[[instances]]`
/// entry when `in_entry`).
fn build_table(
    doc: &Document<'_>,
    table: &toml::Table,
    i: usize,
    in_entry: bool,
    models: &mut Models,
) -> Result<Problem, FileError> {
    let spec: Spec = table
        .clone()
        .try_into()
        .map_err(|e| doc.instance_error(table, &e, i, in_entry))?;
    spec.build(models)
        .map_err(|e| doc.build_error(e, Some(i), in_entry))
}
