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
    #[error("line {line}: <{element}>{}: not supported: {reason}", attribute.as_ref().map(|a| format!(" attribute '{a}'")).unwrap_or_default())]
    Unsupported {
        element: String,
        attribute: Option<String>,
        line: u32,
        reason: String,
    },
    /// A supported construct with a bad value (wrong count, not a number, negative mass, ...).
    #[error("line {line}: <{element}>{}: {message}", attribute.as_ref().map(|a| format!(" attribute '{a}'")).unwrap_or_default())]
    Invalid {
        element: String,
        attribute: Option<String>,
        line: u32,
        message: String,
    },
    #[error("URDF: {0}")]
    Urdf(String),
    #[error("unknown model format for {path}: expected a .xml (MJCF) or .urdf file")]
    UnknownFormat { path: String },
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
