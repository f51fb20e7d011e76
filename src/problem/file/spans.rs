//! Where things are written in a TOML file: field paths (`pins.goal.q[1]`) to lines and
//! columns and back, from the spans of [`toml::de::DeTable`]. Every reader of a problem file
//! (plain, `[robust]`, `[policy]`) locates its messages with this, so that each says
//! `file:line:column: field: message`.

use super::batch::{FieldPath, Segment};
use super::{line_column, Location};
use toml::de::{DeArray, DeTable, DeValue};
use toml::Spanned;

/// A file's text with its spans (parsed once).
pub struct Spans<'a> {
    text: &'a str,
    root: Option<Spanned<DeTable<'a>>>,
}

impl<'a> Spans<'a> {
    /// The text's spans; text that is not TOML locates nothing (its syntax error comes first).
    pub fn new(text: &'a str) -> Self {
        Spans {
            text,
            root: DeTable::parse(text).ok(),
        }
    }

    /// The text's spans, or its syntax error.
    pub fn parse(text: &'a str) -> Result<Self, toml::de::Error> {
        let root = DeTable::parse(text)?;
        Ok(Spans {
            text,
            root: Some(root),
        })
    }

    /// Whether the text is TOML at all.
    pub fn is_toml(&self) -> bool {
        self.root.is_some()
    }

    /// Line and column of byte `offset`.
    pub fn at(&self, offset: usize) -> Location {
        line_column(self.text, offset)
    }

    /// Where `field` (`policy.success.from`, `robust.bodies[1]`) is written, or else its
    /// longest written prefix (a missing key points at its table); `None` when not even the
    /// first key is in the file, or `field` is not a path.
    pub fn locate(&self, field: &str) -> Option<Location> {
        let path = FieldPath::parse(field).ok()?;
        self.locate_path(&path).map(|(at, _)| at)
    }

    /// Where `path`, or its longest prefix present in the file, is written; and whether that is
    /// the whole path.
    pub(crate) fn locate_path(&self, path: &FieldPath) -> Option<(Location, bool)> {
        let mut found = None;
        let mut table = Some(self.root.as_ref()?.get_ref());
        let mut array: Option<&DeArray<'_>> = None;
        for (depth, segment) in path.0.iter().enumerate() {
            let value = match (segment, table, array) {
                (Segment::Key(k), Some(t), _) => {
                    t.iter().find(|(x, _)| x.get_ref() == k).map(|(_, v)| v)
                }
                (Segment::Index(i), _, Some(a)) => a.get(*i),
                _ => None,
            };
            let Some(value) = value else { break };
            found = Some((value.span().start, depth + 1 == path.0.len()));
            table = value.get_ref().as_table();
            array = value.get_ref().as_array();
        }
        found.map(|(offset, whole)| (line_column(self.text, offset), whole))
    }

    /// A deserialization error of this text: where it is, the field it is about and its
    /// message. A missing key is named with its table's path (`pins.start.q`, or `horizon` at
    /// the top level) and located at that table, since serde's span for it is the whole table.
    pub fn locate_error(&self, e: &toml::de::Error) -> (Option<Location>, String, String) {
        let offset = e.span().map_or(0, |s| s.start);
        let (field, message) = match super::missing_key(e.message()) {
            Some(key) => {
                let table = e
                    .span()
                    .and_then(|span| self.table_with_span(&span))
                    .unwrap_or_else(|| self.path_at(offset));
                (table.key(key), "is required but missing".to_string())
            }
            None => (self.path_at(offset), e.message().to_string()),
        };
        (
            e.span().map(|_| self.at(offset)),
            field.to_string(),
            message,
        )
    }

    /// The path (`policy.success.from`) of the innermost key or value whose span contains
    /// `offset` (empty when none does).
    pub fn field_at(&self, offset: usize) -> String {
        self.path_at(offset).to_string()
    }

    /// [`Spans::field_at`] as a path.
    pub(crate) fn path_at(&self, offset: usize) -> FieldPath {
        fn visit_table(table: &DeTable<'_>, offset: usize, path: &mut FieldPath) -> bool {
            for (k, v) in table.iter() {
                path.0.push(Segment::Key(k.get_ref().to_string()));
                if visit(v, offset, path) || k.span().contains(&offset) {
                    return true;
                }
                path.0.pop();
            }
            false
        }
        fn visit(value: &Spanned<DeValue<'_>>, offset: usize, path: &mut FieldPath) -> bool {
            match value.get_ref() {
                DeValue::Table(t) if visit_table(t, offset, path) => return true,
                DeValue::Array(a) => {
                    for (i, v) in a.iter().enumerate() {
                        path.0.push(Segment::Index(i));
                        if visit(v, offset, path) {
                            return true;
                        }
                        path.0.pop();
                    }
                }
                _ => {}
            }
            value.span().contains(&offset)
        }
        let mut path = FieldPath::default();
        if let Some(root) = &self.root {
            visit_table(root.get_ref(), offset, &mut path);
        }
        path
    }

    /// The path of the deepest table whose span is `span` (the file itself is the empty path):
    /// serde reports a missing key with the span of its table.
    pub(crate) fn table_with_span(&self, span: &std::ops::Range<usize>) -> Option<FieldPath> {
        fn visit(
            table: &DeTable<'_>,
            span: &std::ops::Range<usize>,
            path: &mut FieldPath,
        ) -> Option<FieldPath> {
            for (k, v) in table.iter() {
                path.0.push(Segment::Key(k.get_ref().to_string()));
                let found = match v.get_ref() {
                    DeValue::Table(t) => {
                        visit(t, span, path).or_else(|| (v.span() == *span).then(|| path.clone()))
                    }
                    DeValue::Array(a) => a.iter().enumerate().find_map(|(i, item)| {
                        let DeValue::Table(t) = item.get_ref() else {
                            return None;
                        };
                        path.0.push(Segment::Index(i));
                        let found = visit(t, span, path)
                            .or_else(|| (item.span() == *span).then(|| path.clone()));
                        path.0.pop();
                        found
                    }),
                    _ => None,
                };
                path.0.pop();
                if found.is_some() {
                    return found;
                }
            }
            None
        }
        let root = self.root.as_ref()?;
        if root.span() == *span {
            return Some(FieldPath::default());
        }
        visit(root.get_ref(), span, &mut FieldPath::default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str =
        "model = 'm.xml'\n[policy]\nhidden = [8, 16]\n[policy.success]\nfrom = 4.5\n";

    #[test]
    fn fields_are_found_with_their_lines_and_columns() {
        let s = Spans::new(TEXT);
        let at = |f: &str| s.locate(f).map(|l| (l.line, l.column));
        assert_eq!(at("model"), Some((1, 9)));
        assert_eq!(at("policy.hidden"), Some((3, 10)));
        assert_eq!(at("policy.hidden[1]"), Some((3, 14)));
        assert_eq!(at("policy.success.from"), Some((5, 8)));
        // Missing: the longest prefix that is written (the table's header).
        assert_eq!(at("policy.success.target").map(|l| l.0), Some(4));
        assert_eq!(at("policy.hidden[7]"), Some((3, 10)));
        assert_eq!(at("robust.seed"), None);
        assert_eq!(at("not a [path"), None);
    }

    #[test]
    fn offsets_map_back_to_field_paths() {
        let s = Spans::new(TEXT);
        assert_eq!(s.field_at(TEXT.find("4.5").unwrap()), "policy.success.from");
        assert_eq!(s.field_at(TEXT.find("16").unwrap()), "policy.hidden[1]");
        assert_eq!(s.field_at(0), "model");
    }
}
