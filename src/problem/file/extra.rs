//! A problem file with one extra table (`[robust]`, `[policy]`) that the plain reader is given
//! blanked out ([`super::without_table`]): the table read from the whole text, the problem
//! checked to be one problem, and the errors of both located as `file:line:column: field:
//! message`. The robust and the policy readers share this.

use super::{Location, ProblemFile, Spans};
use serde::de::DeserializeOwned;

/// A field of a problem file's extra table, or the file's problem as that kind of problem, at
/// fault. Displays as `file:line:column: field: message`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{file}{}: {}{message}", .location.map(|l| format!(":{l}")).unwrap_or_default(), super::field_prefix(.field))]
pub struct TableError {
    /// The problem file, as named in messages.
    pub file: String,
    /// Where the field is written, when it is in the text.
    pub location: Option<Location>,
    /// The field at fault (`robust.bootstrap`, `policy.success.from`), empty for the file.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

/// The text of a problem file with an extra table, and the name its errors give the file.
pub(crate) struct ExtraTable<'a> {
    text: &'a str,
    file: &'a str,
    spans: Spans<'a>,
}

impl<'a> ExtraTable<'a> {
    /// `text`, named `file` in messages.
    pub(crate) fn new(text: &'a str, file: &'a str) -> Self {
        ExtraTable {
            text,
            file,
            spans: Spans::new(text),
        }
    }

    /// Whether the text is TOML at all (when not, the problem reader words the syntax error).
    pub(crate) fn is_toml(&self) -> bool {
        self.spans.is_toml()
    }

    /// `message` about `field`, located where the field (or its longest written prefix) is
    /// written.
    pub(crate) fn at(&self, field: String, message: String) -> TableError {
        self.error(self.spans.locate(&field), field, message)
    }

    fn error(&self, location: Option<Location>, field: String, message: String) -> TableError {
        TableError {
            file: self.file.to_string(),
            location,
            field,
            message,
        }
    }

    /// The extra table: `pick` takes it from the file read as `O`; otherwise where and what is
    /// wrong (`missing` where there is no such table).
    pub(crate) fn read<O: DeserializeOwned, T>(
        &self,
        pick: impl FnOnce(O) -> Option<T>,
        missing: &str,
    ) -> Result<T, TableError> {
        let outer: O = toml::from_str(self.text).map_err(|e| {
            let (location, field, message) = self.spans.locate_error(&e);
            self.error(location, field, message)
        })?;
        pick(outer).ok_or_else(|| self.error(self.spans.locate(""), String::new(), missing.into()))
    }

    /// `Ok` where `problem` is one problem; for a batch, the error of a `kind` (robust, policy)
    /// problem file, at the field that makes the batch.
    pub(crate) fn one_problem(&self, kind: &str, problem: &ProblemFile) -> Result<(), TableError> {
        let n = problem.problems.len();
        if n == 1 {
            return Ok(());
        }
        let field = ["batch", "instances"]
            .into_iter()
            .find(|k| self.spans.locate(k).is_some())
            .unwrap_or_default();
        let message = format!("a {kind} problem file states one problem, not a batch of {n}");
        Err(self.at(field.to_string(), message))
    }
}
