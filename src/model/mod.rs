//! Models: the kinematic tree ([`Model`]) and its loaders (MJCF, URDF).

pub mod inertia;
pub mod mjcf;
mod mjcf_attrs;
mod mjcf_body;
mod mjcf_defaults;
mod mjcf_mass;
mod mjcf_schema;
#[allow(clippy::module_inception)]
mod model;
mod orientation;
pub mod random;
pub mod urdf;

pub use model::{Actuator, Body, Joint, JointKind, Model, Site};

use std::path::Path;

/// Why a model could not be loaded. Every variant says where (file, element, attribute, line).
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("cannot read model file {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("malformed XML at line {line}, column {column}: {message}")]
    Xml {
        line: u32,
        column: u32,
        message: String,
    },
    /// A construct outside the supported subset, which would change the dynamics if ignored.
    #[error("{line}: <{element}>{}: not supported: {reason}", attribute.as_ref().map(|a| format!(" attribute '{a}'")).unwrap_or_default())]
    Unsupported {
        element: String,
        attribute: Option<String>,
        line: Pos,
        reason: String,
    },
    /// A supported construct with a bad value (wrong count, not a number, negative mass, ...).
    #[error("{line}: <{element}>{}: {message}", attribute.as_ref().map(|a| format!(" attribute '{a}'")).unwrap_or_default())]
    Invalid {
        element: String,
        attribute: Option<String>,
        line: Pos,
        message: String,
    },
    #[error("URDF: {0}")]
    Urdf(String),
    #[error("unknown model format for {path}: expected a .xml (MJCF) or .urdf file")]
    UnknownFormat { path: String },
}

/// Where in a model file an element or attribute is written (1-based line and column, in
/// characters). Displays as `line L, column C`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pos {
    pub line: u32,
    pub column: u32,
}

impl std::fmt::Display for Pos {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "line {}, column {}", self.line, self.column)
    }
}

impl Pos {
    /// The position of byte `offset` of the document.
    pub(crate) fn in_document(doc: &roxmltree::Document, offset: usize) -> Self {
        let p = doc.text_pos_at(offset);
        Pos {
            line: p.row,
            column: p.col,
        }
    }

    /// Where `node` starts.
    pub(crate) fn of(node: roxmltree::Node) -> Self {
        Self::in_document(node.document(), node.range().start)
    }
}

impl ModelError {
    /// Where in the model file the error is, when it is about a place in it.
    pub fn position(&self) -> Option<Pos> {
        match self {
            ModelError::Xml { line, column, .. } => Some(Pos {
                line: *line,
                column: *column,
            }),
            ModelError::Unsupported { line, .. } | ModelError::Invalid { line, .. } => Some(*line),
            _ => None,
        }
    }

    /// The message for the model file at `path`: `path:line:column: <element> attribute 'a':
    /// message` when the error has a place, else `path: message`.
    pub fn in_file(&self, path: &Path) -> String {
        let text = self.to_string();
        match (self, self.position()) {
            (ModelError::Xml { message, .. }, Some(p)) => {
                format!(
                    "{}:{}:{}: malformed XML: {message}",
                    path.display(),
                    p.line,
                    p.column
                )
            }
            (_, Some(p)) => {
                let rest = text.split_once(": ").map_or(&text[..], |(_, r)| r);
                format!("{}:{}:{}: {rest}", path.display(), p.line, p.column)
            }
            (ModelError::Io { .. }, None) => text,
            (_, None) => format!("{}: {text}", path.display()),
        }
    }
}

/// Load a model from an MJCF (`.xml`) or URDF (`.urdf`) file, chosen by extension.
pub fn load(path: impl AsRef<Path>) -> Result<Model, ModelError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
        path: path.display().to_string(),
        source,
    })?;
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("xml") | Some("mjcf") => mjcf::parse(&text),
        Some("urdf") => urdf::parse(&text),
        _ => Err(ModelError::UnknownFormat {
            path: path.display().to_string(),
        }),
    }
}
