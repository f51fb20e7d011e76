//! MJCF `<include file="...">`: the children of the included file's `<mujoco>` replace the
//! `<include>` element, wherever it is (MuJoCo's semantics), before the document is read.
//!
//! The files are spliced as text into one document, with a map from each stretch of it back to
//! the file and byte it came from, so that an error or note about an included element names
//! that file, line and column. Paths are relative to the directory of the including file (of
//! the current directory for a document given as a string); an include cycle is refused, and
//! so is nesting deeper than [`MAX_INCLUDE_DEPTH`].

use std::path::{Path, PathBuf};

use roxmltree::Document;

use super::mjcf_attrs::{invalid, Attrs, Result};
use super::{ModelError, Pos};

/// Deep enough for any real model, shallow enough that a chain of files cannot exhaust memory.
const MAX_INCLUDE_DEPTH: usize = 32;

/// One file that took part, and its text.
struct SourceFile {
    /// The path as shown: the main file's, or an included file's relative to the main file's
    /// directory (`common/materials.xml`).
    path: PathBuf,
    text: String,
}

/// A stretch of the combined text copied from one file.
#[derive(Clone, Copy, Debug)]
struct Segment {
    /// Where it starts in the combined text.
    at: usize,
    /// Index into [`Source::files`].
    file: usize,
    /// Where it starts in that file.
    from: usize,
}

/// The combined document and where each part of it came from.
pub(super) struct Source {
    /// The main file's text with every include spliced in.
    pub(crate) text: String,
    files: Vec<SourceFile>,
    segments: Vec<Segment>,
    /// Byte offset of the start of each line of `text`.
    line_starts: Vec<usize>,
}

impl Source {
    /// The document `text` of the file `path` (None: a string, whose includes resolve against
    /// the current directory), with its includes spliced in.
    pub(crate) fn compose(text: String, path: Option<&Path>) -> Result<Source> {
        let main = path.map_or_else(|| PathBuf::from("<string>"), Path::to_path_buf);
        let mut source = Source {
            text: String::new(),
            files: vec![SourceFile {
                path: main.clone(),
                text,
            }],
            segments: Vec::new(),
            line_starts: Vec::new(),
        };
        let dir = match path {
            Some(p) => p.parent().map(Path::to_path_buf).unwrap_or_default(),
            None => PathBuf::new(),
        };
        let mut stack = vec![canonical(&main)];
        let length = source.files[0].text.len();
        source.splice(0, 0..length, &dir, &mut stack)?;
        source.line_starts = std::iter::once(0)
            .chain(source.text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        Ok(source)
    }

    /// Copy `range` of file `file` into the combined text, replacing each `<include>` in it by
    /// the included file's content.
    fn splice(
        &mut self,
        file: usize,
        range: std::ops::Range<usize>,
        dir: &Path,
        stack: &mut Vec<PathBuf>,
    ) -> Result<()> {
        // The file's own text is borrowed by its document while included files are added.
        let text = std::mem::take(&mut self.files[file].text);
        let result = self.splice_text(file, &text, range, dir, stack);
        self.files[file].text = text;
        result
    }

    fn splice_text(
        &mut self,
        file: usize,
        text: &str,
        range: std::ops::Range<usize>,
        dir: &Path,
        stack: &mut Vec<PathBuf>,
    ) -> Result<()> {
        let doc = parse_document(text).map_err(|e| self.in_file(file, e))?;
        let includes: Vec<roxmltree::Node> = doc
            .descendants()
            .filter(|n| n.is_element() && n.tag_name().name() == "include")
            .filter(|n| n.tag_name().namespace().is_none())
            .filter(|n| range.contains(&n.range().start))
            .collect();
        let mut copied = range.start;
        for include in includes {
            self.copy(file, text, copied..include.range().start);
            copied = include.range().end;
            let attrs = Attrs::new(include, &["file"]).map_err(|e| self.in_file(file, e))?;
            let line = attrs.line;
            if include.has_children() {
                let message = "an <include> element cannot have children";
                return Err(self.in_file(file, attrs.invalid(None, message)));
            }
            let Some(name) = attrs.str("file") else {
                let message = "an <include> needs a 'file'";
                return Err(self.in_file(file, attrs.invalid(None, message)));
            };
            let path = dir.join(name);
            let shown = tidy(&self.files[file].path.parent().map_or_else(
                || PathBuf::from(name),
                |p| {
                    if file == 0 {
                        PathBuf::from(name)
                    } else {
                        p.join(name)
                    }
                },
            ));
            let key = canonical(&path);
            if stack.contains(&key) {
                let message = format!(
                    "include cycle: '{}' is already being included",
                    path.display()
                );
                return Err(self.bad_include(file, line, message));
            }
            if stack.len() > MAX_INCLUDE_DEPTH {
                let message = format!("includes nested deeper than {MAX_INCLUDE_DEPTH}");
                return Err(self.bad_include(file, line, message));
            }
            let included = match std::fs::read_to_string(&path) {
                Ok(text) => text,
                Err(e) => {
                    let message = format!("cannot read '{}': {e}", path.display());
                    return Err(self.bad_include(file, line, message));
                }
            };
            let index = self.files.len();
            self.files.push(SourceFile {
                path: shown,
                text: included,
            });
            let inner = self.content_range(index)?;
            stack.push(key);
            let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
            self.splice(index, inner, &dir, stack)?;
            stack.pop();
        }
        self.copy(file, text, copied..range.end);
        Ok(())
    }

    /// The range of file `file` between its `<mujoco>` root's tags (what an include inserts).
    fn content_range(&self, file: usize) -> Result<std::ops::Range<usize>> {
        let text = &self.files[file].text;
        let doc = parse_document(text).map_err(|e| self.in_file(file, e))?;
        let root = doc.root_element();
        if root.tag_name().name() != "mujoco" || root.tag_name().namespace().is_some() {
            let message = "the root element of an included file must be <mujoco>";
            let e = invalid(root.tag_name().name(), None, Pos::of(root), message);
            return Err(self.in_file(file, e));
        }
        Ok(match (root.first_child(), root.last_child()) {
            (Some(first), Some(last)) => first.range().start..last.range().end,
            _ => 0..0,
        })
    }

    fn copy(&mut self, file: usize, text: &str, range: std::ops::Range<usize>) {
        if range.is_empty() {
            return;
        }
        self.segments.push(Segment {
            at: self.text.len(),
            file,
            from: range.start,
        });
        self.text.push_str(&text[range]);
    }

    /// A refused `<include>` of file `file`, at `line` (its `file` attribute).
    fn bad_include(&self, file: usize, line: Pos, message: String) -> ModelError {
        self.in_file(file, invalid("include", Some("file"), line, message))
    }

    /// An error about file `file` whose position is already in that file's coordinates.
    fn in_file(&self, file: usize, error: ModelError) -> ModelError {
        if file == 0 {
            return error;
        }
        ModelError::Included {
            path: self.files[file].path.display().to_string(),
            source: Box::new(error),
        }
    }

    /// The file and position in it of position `pos` of the combined text.
    pub(crate) fn locate(&self, pos: Pos) -> (Option<&Path>, Pos) {
        let Some(&start) = self.line_starts.get(pos.line.saturating_sub(1) as usize) else {
            return (None, pos);
        };
        let line = &self.text[start..];
        let offset = start
            + line
                .char_indices()
                .nth(pos.column.saturating_sub(1) as usize)
                .map_or(line.len(), |(i, _)| i);
        let segment = self.segments.iter().rev().find(|s| s.at <= offset).copied();
        let Some(segment) = segment else {
            return (None, pos);
        };
        let file = &self.files[segment.file];
        let local = (segment.from + (offset - segment.at)).min(file.text.len());
        let before = &file.text[..local];
        let line = before.matches('\n').count() as u32 + 1;
        let column = before
            .rsplit_once('\n')
            .map_or(before, |(_, tail)| tail)
            .chars()
            .count() as u32
            + 1;
        let path = (segment.file != 0).then_some(file.path.as_path());
        (path, Pos { line, column })
    }

    /// `error` (positioned in the combined text) positioned in the file it is about, wrapped in
    /// [`ModelError::Included`] when that is an included file.
    pub(crate) fn relocate(&self, error: ModelError) -> ModelError {
        let Some(pos) = error.position() else {
            return error;
        };
        let (path, local) = self.locate(pos);
        let moved = match error {
            ModelError::Xml { message, .. } => ModelError::Xml {
                line: local.line,
                column: local.column,
                message,
            },
            ModelError::Unsupported {
                element,
                attribute,
                reason,
                ..
            } => ModelError::Unsupported {
                element,
                attribute,
                line: local,
                reason,
            },
            ModelError::Invalid {
                element,
                attribute,
                message,
                ..
            } => ModelError::Invalid {
                element,
                attribute,
                line: local,
                message,
            },
            other => other,
        };
        match path {
            Some(path) => ModelError::Included {
                path: path.display().to_string(),
                source: Box::new(moved),
            },
            None => moved,
        }
    }

    /// `line L, column C` of `pos`, with the file first when it is an included one.
    pub(crate) fn describe(&self, pos: Pos) -> String {
        match self.locate(pos) {
            (Some(path), local) => format!("{}, {local}", path.display()),
            (None, local) => local.to_string(),
        }
    }
}

/// Parse `text` as XML.
pub(super) fn parse_document(text: &str) -> Result<Document<'_>> {
    Document::parse(text).map_err(|e| ModelError::Xml {
        line: e.pos().row,
        column: e.pos().col,
        message: e.to_string(),
    })
}

/// `path` without `.` components.
fn tidy(path: &Path) -> PathBuf {
    path.components()
        .filter(|c| !matches!(c, std::path::Component::CurDir))
        .collect()
}

/// A path's identity for cycle detection (itself when it cannot be resolved).
fn canonical(path: &Path) -> PathBuf {
    std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
}
