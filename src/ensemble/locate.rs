//! Where a field of a command's own table (`[robust]`, `[policy]`) is written in its problem
//! file, for messages of the form `file:line:column: field: message`.
//!
//! [`crate::problem::file`] has the same walk inside its (private) `Document`; this is the
//! smallest public-API version of it (spans from [`toml::de::DeTable`], lines and columns from
//! [`crate::problem::file::line_column`]). When `problem::file` exposes its locator, this module
//! should go.

use crate::problem::file::{line_column, Location};
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// One step of a field path `a.b[2]`.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Step<'f> {
    Key(&'f str),
    Index(usize),
}

/// The steps of `policy.initial_state.q_low[0]`; `None` for text that is not such a path.
fn steps(field: &str) -> Option<Vec<Step<'_>>> {
    let mut out = Vec::new();
    for part in field.split('.') {
        let (key, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
        if key.is_empty() {
            return None;
        }
        out.push(Step::Key(key));
        while let Some(inner) = rest.strip_prefix('[') {
            let close = inner.find(']')?;
            out.push(Step::Index(inner[..close].parse().ok()?));
            rest = &inner[close + 1..];
        }
        if !rest.is_empty() {
            return None;
        }
    }
    Some(out)
}

/// A problem file's text, parsed once for its spans.
pub(crate) struct Source<'a> {
    text: &'a str,
    root: Option<Spanned<DeTable<'a>>>,
}

impl<'a> Source<'a> {
    /// The text's spans; text that is not TOML locates nothing (its syntax error comes first).
    pub(crate) fn new(text: &'a str) -> Self {
        Source {
            text,
            root: DeTable::parse(text).ok(),
        }
    }

    /// Whether the text is TOML at all.
    pub(crate) fn is_toml(&self) -> bool {
        self.root.is_some()
    }

    /// Where `field` is written, or else its longest written prefix (a missing key points at
    /// its table); `None` when not even the first key is in the file.
    pub(crate) fn locate(&self, field: &str) -> Option<Location> {
        let steps = steps(field)?;
        let mut table = Some(self.root.as_ref()?.get_ref());
        let mut array: Option<&toml::de::DeArray<'_>> = None;
        let mut found = None;
        for step in &steps {
            let value = match (step, table, array) {
                (Step::Key(k), Some(t), _) => {
                    t.iter().find(|(x, _)| x.get_ref() == k).map(|(_, v)| v)
                }
                (Step::Index(i), _, Some(a)) => a.get(*i),
                _ => None,
            };
            let Some(value) = value else { break };
            found = Some(value.span().start);
            table = value.get_ref().as_table();
            array = value.get_ref().as_array();
        }
        found.map(|offset| line_column(self.text, offset))
    }

    /// Line and column of byte `offset`.
    pub(crate) fn at(&self, offset: usize) -> Location {
        line_column(self.text, offset)
    }

    /// The path (`policy.success.from`) of the innermost key or value whose span contains
    /// `offset` (empty when none does).
    pub(crate) fn field_at(&self, offset: usize) -> String {
        fn visit_table(table: &DeTable<'_>, offset: usize, path: &mut String) -> bool {
            for (k, v) in table.iter() {
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k.get_ref());
                if visit(v, offset, path) || k.span().contains(&offset) {
                    return true;
                }
                path.truncate(len);
            }
            false
        }
        fn visit(value: &Spanned<DeValue<'_>>, offset: usize, path: &mut String) -> bool {
            match value.get_ref() {
                DeValue::Table(t) if visit_table(t, offset, path) => return true,
                DeValue::Array(a) => {
                    for (i, v) in a.iter().enumerate() {
                        let len = path.len();
                        path.push_str(&format!("[{i}]"));
                        if visit(v, offset, path) {
                            return true;
                        }
                        path.truncate(len);
                    }
                }
                _ => {}
            }
            value.span().contains(&offset)
        }
        let mut path = String::new();
        if let Some(root) = &self.root {
            visit_table(root.get_ref(), offset, &mut path);
        }
        path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str =
        "model = 'm.xml'\n[policy]\nhidden = [8, 16]\n[policy.success]\nfrom = 4.5\n";

    #[test]
    fn fields_are_found_with_their_lines_and_columns() {
        let s = Source::new(TEXT);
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
        let s = Source::new(TEXT);
        assert_eq!(s.field_at(TEXT.find("4.5").unwrap()), "policy.success.from");
        assert_eq!(s.field_at(TEXT.find("16").unwrap()), "policy.hidden[1]");
        assert_eq!(s.field_at(0), "model");
    }
}
