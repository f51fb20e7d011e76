//! The library's layers point down (docs/design/layers.md): every reference from a file of
//! `src/` (not the binary) to another top-level module, through `use crate::…` (groups too), an
//! inline path `crate::x::y`, or a `super::` chain that leaves its top-level module, must name a
//! module of the same layer or below. Comments, doc comments and string literals do not count.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The layers, bottom first; modules on one line share a layer. The same table is in
/// docs/design/layers.md.
const LAYERS: &[&[&str]] = &[
    &["linalg"],
    &["settings"],
    &["model"],
    &["dynamics"],
    &["residual", "identify"],
    &["problem", "muscle"],
    &["eval"],
    &["solver"],
    &["ensemble", "contact"],
    &["policy"],
];

/// Upward references allowed for now: (file prefix, referenced path).
const KNOWN: &[(&str, &str)] = &[];

fn rank(module: &str) -> Option<usize> {
    LAYERS.iter().position(|layer| layer.contains(&module))
}

/// `text` with comments, string and character literals blanked to spaces (line breaks kept, so
/// line numbers stay).
fn code_only(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let blank = |out: &mut String, ch: char| out.push(if ch == '\n' { '\n' } else { ' ' });
    let ident = |ch: char| ch.is_alphanumeric() || ch == '_';
    let mut i = 0;
    while i < c.len() {
        let next = c.get(i + 1).copied();
        if c[i] == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                blank(&mut out, c[i]);
                i += 1;
            }
        } else if c[i] == '/' && next == Some('*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    blank(&mut out, c[i]);
                    i += 1;
                }
            }
        } else if (c[i] == 'r' || (c[i] == 'b' && next == Some('r')))
            && (i == 0 || !ident(c[i - 1]))
            && {
                let start = if c[i] == 'b' { i + 2 } else { i + 1 };
                let hashes = c[start..].iter().take_while(|&&h| h == '#').count();
                c.get(start + hashes) == Some(&'"')
            }
        {
            // Raw string r#"…"#: ends at a quote followed by as many hashes.
            let start = if c[i] == 'b' { i + 2 } else { i + 1 };
            let hashes = c[start..].iter().take_while(|&&h| h == '#').count();
            let body = start + hashes + 1;
            let mut j = body;
            while j < c.len() {
                if c[j] == '"'
                    && c[j + 1..]
                        .iter()
                        .take(hashes)
                        .filter(|&&h| h == '#')
                        .count()
                        == hashes
                {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            for &ch in &c[i..j.min(c.len())] {
                blank(&mut out, ch);
            }
            i = j;
        } else if c[i] == '"' {
            blank(&mut out, c[i]);
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    blank(&mut out, c[i]);
                    i += 1;
                }
                if i < c.len() {
                    blank(&mut out, c[i]);
                    i += 1;
                }
            }
            if i < c.len() {
                blank(&mut out, c[i]);
                i += 1;
            }
        } else if c[i] == '\'' {
            // A character literal ('x', '\n', '\u{1F}'), or else a lifetime (left as is).
            let end = if next == Some('\\') {
                c[i + 3..]
                    .iter()
                    .position(|&q| q == '\'')
                    .map(|p| i + 3 + p)
            } else if c.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(end) => {
                    for &ch in &c[i..=end] {
                        blank(&mut out, ch);
                    }
                    i = end + 1;
                }
                None => {
                    out.push(c[i]);
                    i += 1;
                }
            }
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// The module path of a file under `src/`: `src/a/b.rs` and `src/a/b/mod.rs` are `[a, b]`.
fn module_path(relative: &Path) -> Vec<String> {
    let mut parts: Vec<String> = relative
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().expect("a file name");
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" && stem != "lib" {
        parts.push(stem.to_string());
    }
    parts
}

/// One reference to another part of the crate: the line, and the path from the crate root
/// (`solver::Settings`).
#[derive(Debug, PartialEq)]
struct Reference {
    line: usize,
    path: String,
}

/// The paths that start at `code[at..]` (just after `crate::` or a super chain that reached the
/// root), each with the index where it starts: one path, or each item of a `{…}` group (nested
/// groups give their first segment).
fn paths_at(code: &[char], at: usize) -> Vec<(usize, String)> {
    let path_char = |ch: char| ch.is_alphanumeric() || ch == '_' || ch == ':';
    let mut i = at;
    while i < code.len() && code[i].is_whitespace() {
        i += 1;
    }
    if code.get(i) != Some(&'{') {
        let end = (i..code.len())
            .find(|&j| !path_char(code[j]))
            .unwrap_or(code.len());
        let path: String = code[i..end].iter().collect();
        return vec![(i, path.trim_end_matches(':').to_string())];
    }
    let mut items = Vec::new();
    let (mut depth, mut item, mut item_start) = (0, String::new(), i);
    for (j, &ch) in code.iter().enumerate().skip(i) {
        if item.is_empty() && !ch.is_whitespace() && ch != ',' && depth == 1 {
            item_start = j;
        }
        match ch {
            '{' => {
                depth += 1;
                if depth > 1 {
                    item.push('{');
                }
            }
            '}' => {
                depth -= 1;
                if depth == 0 {
                    items.push((item_start, std::mem::take(&mut item)));
                    break;
                }
                item.push('}');
            }
            ',' if depth == 1 => items.push((item_start, std::mem::take(&mut item))),
            _ if ch.is_whitespace() => {}
            _ => item.push(ch),
        }
    }
    items
        .into_iter()
        .map(|(start, item)| {
            let first = item.split('{').next().unwrap_or("");
            (start, first.trim_end_matches(':').to_string())
        })
        .filter(|(_, item)| !item.is_empty())
        .collect()
}

/// Every reference of `text` (a file at module path `module`) that names a top-level module
/// other than its own.
fn references(text: &str, module: &[String]) -> Vec<Reference> {
    let code: Vec<char> = code_only(text).chars().collect();
    let ident = |ch: char| ch.is_alphanumeric() || ch == '_' || ch == '$';
    let at_word = |i: usize, word: &str| {
        word.chars()
            .enumerate()
            .all(|(k, w)| code.get(i + k) == Some(&w))
            && (i == 0 || !ident(code[i - 1]))
    };
    let own = module.first().cloned().unwrap_or_default();
    let mut found = Vec::new();
    // Inline `mod name {` blocks open at these brace depths; a super chain starts inside them.
    let (mut depth, mut inline_mods) = (0usize, Vec::<usize>::new());
    let mut line = 1;
    let mut i = 0;
    while i < code.len() {
        match code[i] {
            '\n' => line += 1,
            '{' => depth += 1,
            '}' => {
                depth = depth.saturating_sub(1);
                if inline_mods.last() == Some(&depth) {
                    inline_mods.pop();
                }
            }
            _ => {}
        }
        if at_word(i, "mod ") {
            let rest: String = code[i + 4..code.len().min(i + 200)].iter().collect();
            let name_len = rest.chars().take_while(|&ch| ident(ch)).count();
            if rest[name_len..].trim_start().starts_with('{') {
                inline_mods.push(depth);
            }
        }
        let start = if at_word(i, "crate::") {
            Some(i + 7)
        } else if at_word(i, "super::") {
            let mut j = i;
            let mut supers = 0;
            while code[j..].starts_with(&['s', 'u', 'p', 'e', 'r', ':', ':']) {
                supers += 1;
                j += 7;
            }
            // Each inline module is one more level to climb before leaving the file's module.
            let levels = module.len() + inline_mods.len();
            let chain_end = j;
            i = chain_end - 1;
            (supers >= levels).then_some(chain_end)
        } else {
            None
        };
        if let Some(at) = start {
            for (start, path) in paths_at(&code, at) {
                let top = path.split("::").next().unwrap_or("");
                if top != own && top != "self" && !top.is_empty() {
                    let line = line + code[i..start].iter().filter(|&&ch| ch == '\n').count();
                    found.push(Reference { line, path });
                }
            }
        }
        i += 1;
    }
    found
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("src/ is readable") {
        let path = entry.expect("a directory entry").path();
        if path.is_dir() {
            if path.file_name().is_some_and(|n| n != "bin") {
                sources(&path, out);
            }
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Every upward reference of the library, as `file:line: <layer> imports <layer above>`.
fn violations(root: &Path) -> Vec<String> {
    let mut files = Vec::new();
    sources(&root.join("src"), &mut files);
    files.sort();
    let mut problems = Vec::new();
    for file in files {
        let relative = file.strip_prefix(root.join("src")).expect("under src/");
        let shown = format!("src/{}", relative.display());
        let module = module_path(relative);
        let Some(own) = module.first() else {
            continue; // lib.rs, the crate root, sits above every layer
        };
        let Some(own_rank) = rank(own) else {
            problems.push(format!("{shown}: module `{own}` is not in the layer table"));
            continue;
        };
        let text = std::fs::read_to_string(&file).expect("a readable source file");
        for r in references(&text, &module) {
            let top = r.path.split("::").next().unwrap_or("");
            let known = KNOWN
                .iter()
                .any(|(prefix, path)| shown.starts_with(prefix) && r.path.starts_with(path));
            match rank(top) {
                Some(target) if target > own_rank && !known => problems.push(format!(
                    "{shown}:{}: {own} imports {top} (crate::{})",
                    r.line, r.path
                )),
                Some(_) => {}
                None => problems.push(format!(
                    "{shown}:{}: {own} refers to crate::{}, which is not in the layer table",
                    r.line, r.path
                )),
            }
        }
    }
    problems
}

#[test]
fn the_library_layers_point_down() {
    let problems = violations(Path::new(env!("CARGO_MANIFEST_DIR")));
    assert!(
        problems.is_empty(),
        "upward references (the layers are in docs/design/layers.md):\n{}",
        problems.join("\n")
    );
}

#[test]
fn the_design_page_lists_every_layer() {
    let page = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/design/layers.md"),
    )
    .expect("docs/design/layers.md");
    let named: BTreeSet<&str> = LAYERS.iter().flat_map(|l| l.iter().copied()).collect();
    for module in named {
        assert!(
            page.contains(&format!("`{module}`")),
            "layers.md does not name `{module}`"
        );
    }
}

#[test]
fn the_scanner_finds_uses_groups_inline_paths_and_supers() {
    let text = r#"//! [`crate::solver::solve`] in a doc comment does not count.
use crate::model::Model;
use crate::{
    linalg::dense,
    solver::{Settings, Status},
};
use super::super::policy::Policy;
use super::Local;
/* crate::contact::x in a block comment */
fn f() -> usize {
    let s = "crate::ensemble in a string";
    let c = '{';
    crate::eval::cpu::evaluate(1)
}
#[cfg(test)]
mod tests {
    use super::*;
    use super::super::super::contact::Stage;
}
"#;
    let module = vec!["problem".to_string(), "file".to_string()];
    let found: Vec<(usize, String)> = references(text, &module)
        .into_iter()
        .map(|r| (r.line, r.path))
        .collect();
    let expected: Vec<(usize, String)> = [
        (2, "model::Model"),
        (4, "linalg::dense"),
        (5, "solver"),
        (7, "policy::Policy"),
        (13, "eval::cpu::evaluate"),
        (18, "contact::Stage"),
    ]
    .iter()
    .map(|&(l, p)| (l, p.to_string()))
    .collect();
    assert_eq!(found, expected);
}
