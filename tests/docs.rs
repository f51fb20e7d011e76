//! The documentation cannot drift from the program.
//!
//! - Every relative link and `#anchor` in `README.md`, `CHANGELOG.md` and `docs/**/*.md`
//!   resolves (anchors by GitHub's heading slugs), and every page under `docs/` can be reached
//!   from the README.
//! - Every ```toml, ```sh and ```rust block carries a `<!-- check: ... -->` marker on the line
//!   before it, and is checked as the marker says (see `docs/README.md`): problem files are
//!   parsed by the library's own loaders, refused files must give the quoted error, shell
//!   commands are run with the built binary, Rust blocks must be doctests or example files.
//! - The reference lists exactly the keys the parser accepts (read from the parser's own
//!   "unknown field" error), the defaults the parser fills in, the fields the commands write,
//!   and the options `--help` prints.
//!
//! The README stays at most 200 lines and keeps the quick-start commands.

use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const DIRCOL: &str = env!("CARGO_BIN_EXE_dircol");

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

// ---------------------------------------------------------------------------------------------
// Reading Markdown: fenced blocks, headings, links and marker comments (the subset these pages
// use; no Markdown crate is a dependency).

/// A fenced code block.
struct Block {
    lang: String,
    text: String,
    /// 1-based line of the opening fence.
    line: usize,
    /// The `<!-- check: ... -->` on the last non-blank line before the fence, without the
    /// comment delimiters and the `check:` prefix.
    marker: Option<String>,
}

struct Page {
    path: PathBuf,
    /// The path relative to the repository root, for messages.
    name: String,
    text: String,
    blocks: Vec<Block>,
    /// Heading anchors, as GitHub makes them.
    anchors: BTreeSet<String>,
    /// (line, target) of every inline link and image outside code.
    links: Vec<(usize, String)>,
}

/// GitHub's heading anchor: the rendered text lower-cased, every character that is not a
/// letter, mark, number, `_`, `-` or space removed, spaces turned into `-`.
fn slug(heading: &str) -> String {
    // Links render as their text; code spans and emphasis markers vanish with the punctuation.
    let mut text = String::new();
    let mut rest = heading;
    while let Some(open) = rest.find('[') {
        let close = rest[open..].find("](").map(|c| open + c);
        let end = close.and_then(|c| rest[c..].find(')').map(|e| c + e));
        match (close, end) {
            (Some(c), Some(e)) => {
                text.push_str(&rest[..open]);
                text.push_str(&rest[open + 1..c]);
                rest = &rest[e + 1..];
            }
            _ => break,
        }
    }
    text.push_str(rest);
    text.trim()
        .chars()
        .flat_map(char::to_lowercase)
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '_' || c == '-' => Some(c),
            _ => None,
        })
        .collect()
}

/// `line` with its code spans removed (links inside them are not links).
fn without_code_spans(line: &str) -> String {
    let mut out = String::new();
    let mut inside = false;
    for c in line.chars() {
        if c == '`' {
            inside = !inside;
        } else if !inside {
            out.push(c);
        }
    }
    out
}

/// The targets of `[text](target)` and `![alt](target)` in `line`.
fn link_targets(line: &str) -> Vec<String> {
    let line = without_code_spans(line);
    let mut out = Vec::new();
    let mut rest = line.as_str();
    while let Some(i) = rest.find("](") {
        let after = &rest[i + 2..];
        let Some(end) = after.find(')') else { break };
        out.push(after[..end].trim().to_string());
        rest = &after[end + 1..];
    }
    out
}

fn marker_of(line: &str) -> Option<String> {
    let inner = line
        .trim()
        .strip_prefix("<!--")?
        .strip_suffix("-->")?
        .trim();
    Some(inner.strip_prefix("check:")?.trim().to_string())
}

fn page(path: &Path) -> Page {
    let text = read(path);
    let name = path
        .strip_prefix(root())
        .unwrap_or(path)
        .display()
        .to_string();
    let mut blocks = Vec::new();
    let mut anchors = BTreeSet::new();
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut links = Vec::new();
    let mut open: Option<(String, usize, Option<String>, String)> = None;
    let mut last_non_blank = String::new();
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        if let Some((fence, start, marker, mut body)) = open.take() {
            if trimmed.starts_with(&fence) && trimmed.trim_end().chars().all(|c| c == '`') {
                let lang = blocks_lang(&text, start);
                blocks.push(Block {
                    lang,
                    text: body,
                    line: start,
                    marker,
                });
                last_non_blank = line.to_string();
            } else {
                body.push_str(line);
                body.push('\n');
                open = Some((fence, start, marker, body));
            }
            continue;
        }
        if trimmed.starts_with("```") {
            let fence: String = trimmed.chars().take_while(|&c| c == '`').collect();
            open = Some((fence, i + 1, marker_of(&last_non_blank), String::new()));
            continue;
        }
        if !line.trim().is_empty() {
            last_non_blank = line.to_string();
        }
        let hashes = line.chars().take_while(|&c| c == '#').count();
        if (1..=6).contains(&hashes) && line[hashes..].starts_with(' ') {
            let base = slug(&line[hashes..]);
            let n = seen.entry(base.clone()).or_insert(0);
            anchors.insert(if *n == 0 {
                base.clone()
            } else {
                format!("{base}-{n}")
            });
            *n += 1;
        }
        for target in link_targets(line) {
            links.push((i + 1, target));
        }
    }
    assert!(open.is_none(), "{name}: a code fence is never closed");
    Page {
        path: path.to_path_buf(),
        name,
        text,
        blocks,
        anchors,
        links,
    }
}

/// The info string of the fence on 1-based `line` of `text`.
fn blocks_lang(text: &str, line: usize) -> String {
    let fence = text.lines().nth(line - 1).unwrap_or("").trim();
    fence.trim_start_matches('`').trim().to_string()
}

fn markdown_under(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            markdown_under(&path, out);
        } else if path.extension().is_some_and(|x| x == "md") {
            out.push(path);
        }
    }
}

/// README.md, CHANGELOG.md and every page under docs/.
fn pages() -> Vec<Page> {
    let mut paths = vec![root().join("README.md"), root().join("CHANGELOG.md")];
    markdown_under(&root().join("docs"), &mut paths);
    paths.iter().map(|p| page(p)).collect()
}

fn find_page<'a>(pages: &'a [Page], name: &str) -> &'a Page {
    pages
        .iter()
        .find(|p| p.name == name)
        .unwrap_or_else(|| panic!("no page {name}"))
}

/// The rows (cells, `\|` unescaped) of the Markdown table after the line `<!-- KIND: NAME -->`.
fn table_after(page: &Page, kind: &str, name: &str) -> Vec<Vec<String>> {
    let comment = format!("<!-- {kind}: {name} -->");
    let lines: Vec<&str> = page.text.lines().collect();
    let start = lines
        .iter()
        .position(|l| l.trim() == comment)
        .unwrap_or_else(|| panic!("{}: no `{comment}`", page.name));
    let rows: Vec<Vec<String>> = lines[start + 1..]
        .iter()
        .skip_while(|l| l.trim().is_empty())
        .take_while(|l| l.trim_start().starts_with('|'))
        .map(|l| {
            l.replace("\\|", "\u{1}")
                .trim()
                .trim_matches('|')
                .split('|')
                .map(|c| c.replace('\u{1}', "|").trim().to_string())
                .collect()
        })
        .collect();
    assert!(
        rows.len() > 2,
        "{}: `{comment}` is not followed by a table",
        page.name
    );
    rows[2..].to_vec()
}

/// The first `code span` of a cell.
fn code_span(cell: &str) -> Option<&str> {
    let start = cell.find('`')? + 1;
    let end = cell[start..].find('`')? + start;
    Some(&cell[start..end])
}

/// The names (first code span of the first cell) documented in the table after the marker.
fn documented(page: &Page, kind: &str, name: &str) -> BTreeSet<String> {
    table_after(page, kind, name)
        .iter()
        .map(|row| {
            code_span(&row[0])
                .unwrap_or_else(|| {
                    panic!("{}: {kind} {name}: row {row:?} names nothing", page.name)
                })
                .to_string()
        })
        .collect()
}

/// Every `<!-- KIND: NAME -->` name in a page.
fn marked(page: &Page, kind: &str) -> Vec<String> {
    let prefix = format!("<!-- {kind}: ");
    page.text
        .lines()
        .filter_map(|l| Some(l.trim().strip_prefix(&prefix)?.strip_suffix("-->")?.trim()))
        .map(str::to_string)
        .collect()
}

fn assert_same(what: &str, documented: &BTreeSet<String>, actual: &BTreeSet<String>) {
    let missing: Vec<_> = actual.difference(documented).collect();
    let extra: Vec<_> = documented.difference(actual).collect();
    assert!(
        missing.is_empty() && extra.is_empty(),
        "{what}: not documented {missing:?}; documented but not in the program {extra:?}"
    );
}

// ---------------------------------------------------------------------------------------------
// Pages and links.

#[test]
fn links_and_anchors_resolve() {
    let pages = pages();
    let mut failures = Vec::new();
    for p in &pages {
        for (line, target) in &p.links {
            if target.starts_with("https://") || target.starts_with("http://") {
                continue;
            }
            let (file, anchor) = target.split_once('#').unwrap_or((target, ""));
            let resolved = if file.is_empty() {
                p.path.clone()
            } else {
                p.path.parent().unwrap().join(file)
            };
            if !resolved.exists() {
                failures.push(format!("{}:{line}: {target}: no such file", p.name));
                continue;
            }
            if anchor.is_empty() {
                continue;
            }
            let resolved = resolved.canonicalize().unwrap();
            match pages
                .iter()
                .find(|q| q.path.canonicalize().unwrap() == resolved)
            {
                Some(q) if q.anchors.contains(anchor) => {}
                Some(q) => failures.push(format!(
                    "{}:{line}: {target}: {} has no heading #{anchor}",
                    p.name, q.name
                )),
                None => failures.push(format!(
                    "{}:{line}: {target}: anchors are checked in Markdown pages only",
                    p.name
                )),
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_page_can_be_reached_from_the_readme() {
    let pages = pages();
    let index: BTreeMap<PathBuf, &Page> = pages
        .iter()
        .map(|p| (p.path.canonicalize().unwrap(), p))
        .collect();
    let mut reached = BTreeSet::new();
    let mut todo = vec![root().join("README.md").canonicalize().unwrap()];
    while let Some(path) = todo.pop() {
        if !reached.insert(path.clone()) {
            continue;
        }
        let Some(p) = index.get(&path) else { continue };
        for (_, target) in &p.links {
            let file = target.split('#').next().unwrap();
            if file.is_empty() || file.contains("://") {
                continue;
            }
            if let Ok(next) = p.path.parent().unwrap().join(file).canonicalize() {
                todo.push(next);
            }
        }
    }
    let orphans: Vec<&str> = pages
        .iter()
        .filter(|p| !reached.contains(&p.path.canonicalize().unwrap()))
        .map(|p| p.name.as_str())
        .collect();
    assert!(
        orphans.is_empty(),
        "pages no link leads to from README.md: {orphans:?}"
    );
}

#[test]
fn readme_is_short_and_keeps_the_quick_start() {
    let pages = pages();
    let readme = find_page(&pages, "README.md");
    let lines = readme.text.lines().count();
    assert!(lines <= 200, "README.md has {lines} lines (at most 200)");
    let quick_start = readme
        .blocks
        .iter()
        .find(|b| b.lang == "sh" && b.text.contains("solve examples/cartpole_swingup.toml"))
        .expect("the README's quick start");
    let commands: Vec<&str> = quick_start.text.lines().map(str::trim).collect();
    for command in [
        "cargo run --release -- solve examples/cartpole_swingup.toml",
        "cargo test --release",
    ] {
        assert!(
            commands.contains(&command),
            "the quick start lacks `{command}`"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Code blocks.

/// The kinds a marker may have for each checked language.
fn marker_kinds(lang: &str) -> Option<&'static [&'static str]> {
    match lang {
        "toml" => Some(&[
            "problem", "robust", "policy", "contact", "fragment", "error", "skip",
        ]),
        "sh" => Some(&["run", "ci", "skip"]),
        "rust" => Some(&["doctest", "example", "skip"]),
        _ => None,
    }
}

#[test]
fn every_checked_block_has_a_marker() {
    let mut failures = Vec::new();
    for p in pages() {
        for b in &p.blocks {
            let at = format!("{}:{}", p.name, b.line);
            match (marker_kinds(&b.lang), &b.marker) {
                (Some(_), None) => failures.push(format!(
                    "{at}: a ```{} block needs a <!-- check: ... --> marker",
                    b.lang
                )),
                (Some(kinds), Some(m)) => {
                    let kind = m.split_whitespace().next().unwrap_or("");
                    if !kinds.contains(&kind) {
                        failures.push(format!("{at}: marker `{m}` is not one of {kinds:?}"));
                    }
                    if ["skip", "fragment", "example"].contains(&kind)
                        && m.split_whitespace().count() < 2
                    {
                        failures.push(format!(
                            "{at}: `{kind}` needs an argument (a reason, a model, an example)"
                        ));
                    }
                }
                (None, Some(m)) => failures.push(format!(
                    "{at}: marker `{m}` on a ```{} block, which is never checked",
                    b.lang
                )),
                (None, None) => {}
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Every block of `lang` whose marker's first word is `kind`, with its page.
fn blocks_marked<'a>(pages: &'a [Page], lang: &str, kind: &str) -> Vec<(&'a Page, &'a Block)> {
    pages
        .iter()
        .flat_map(|p| p.blocks.iter().map(move |b| (p, b)))
        .filter(|(_, b)| {
            b.lang == lang
                && b.marker
                    .as_deref()
                    .is_some_and(|m| m.split_whitespace().next() == Some(kind))
        })
        .collect()
}

/// Where documented problem files are read from: as if saved in `examples/` (so a model is
/// `../models/NAME.xml`). Integration tests run in the package root.
const DOC_FILE: &str = "examples/doc-example.toml";

/// Reads `text` with the loader `kind` names; the error message if it refuses it.
fn load_as(kind: &str, text: &str) -> Result<(), String> {
    let path = Path::new(DOC_FILE);
    match kind {
        "problem" | "fragment" | "error" => dircol::problem::file::parse_as(text, path)
            .map(|_| ())
            .map_err(|e| e.to_string()),
        "robust" => dircol::ensemble::file::parse(text, "examples", DOC_FILE)
            .map(|_| ())
            .map_err(|e| e.to_string()),
        "policy" => dircol::policy::file::parse_as(text, path)
            .map(|_| ())
            .map_err(|e| e.to_string()),
        "contact" => dircol::contact::file::parse_as(text, path)
            .map(|_| ())
            .map_err(|e| e.to_string()),
        _ => unreachable!("{kind}"),
    }
}

/// A fragment's text as a whole file: `model` from the marker, and `horizon = 50` unless the
/// fragment sets one.
fn fragment_file(marker: &str, fragment: &str) -> String {
    let model = marker.split_whitespace().nth(1).unwrap();
    let horizon = if fragment
        .lines()
        .any(|l| l.trim_start().starts_with("horizon"))
    {
        ""
    } else {
        "horizon = 50\n"
    };
    format!("model = \"../models/{model}.xml\"\n{horizon}{fragment}")
}

#[test]
fn toml_examples_are_read_as_documented() {
    let pages = pages();
    let mut failures = Vec::new();
    let mut checked = 0;
    for kind in ["problem", "robust", "policy", "contact", "fragment"] {
        for (p, b) in blocks_marked(&pages, "toml", kind) {
            let marker = b.marker.as_deref().unwrap();
            let text = if kind == "fragment" {
                fragment_file(marker, &b.text)
            } else {
                b.text.clone()
            };
            if let Err(e) = load_as(kind, &text) {
                failures.push(format!("{}:{}: {e}", p.name, b.line));
            }
            checked += 1;
        }
    }
    // A refused file: the ```text block right after it quotes (part of) the message.
    for (p, b) in blocks_marked(&pages, "toml", "error") {
        checked += 1;
        let at = format!("{}:{}", p.name, b.line);
        let next = p.blocks.iter().find(|n| n.line > b.line);
        let Some(expected) = next.filter(|n| n.lang == "text") else {
            failures.push(format!(
                "{at}: an `error` block must be followed by a ```text block with the message"
            ));
            continue;
        };
        match load_as("error", &b.text) {
            Ok(()) => failures.push(format!("{at}: documented as refused, but it reads")),
            Err(e) if e.contains(expected.text.trim()) => {}
            Err(e) => failures.push(format!(
                "{at}: the message is\n  {e}\nnot\n  {}",
                expected.text.trim()
            )),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(checked >= 20, "only {checked} TOML examples found");
}

/// The visible lines of every doc comment under `src/`, one text per file (hidden doctest lines
/// `# ...` removed).
fn doc_comments() -> Vec<String> {
    fn visit(dir: &Path, out: &mut Vec<String>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                visit(&path, out);
            } else if path.extension().is_some_and(|x| x == "rs") {
                let text: String = read(&path)
                    .lines()
                    .filter_map(|l| {
                        let l = l.trim_start();
                        let rest = l.strip_prefix("//!").or_else(|| l.strip_prefix("///"))?;
                        Some(rest.strip_prefix(' ').unwrap_or(rest).to_string())
                    })
                    .filter(|l| !(l == "#" || l.starts_with("# ")))
                    .map(|l| l + "\n")
                    .collect();
                out.push(text);
            }
        }
    }
    let mut out = Vec::new();
    visit(&root().join("src"), &mut out);
    out
}

#[test]
fn rust_examples_are_doctests_or_example_programs() {
    let pages = pages();
    let docs = doc_comments();
    let mut failures = Vec::new();
    for (p, b) in blocks_marked(&pages, "rust", "doctest") {
        if !docs.iter().any(|d| d.contains(&b.text)) {
            failures.push(format!(
                "{}:{}: not the visible part of any doctest under src/ (cargo test runs those)",
                p.name, b.line
            ));
        }
    }
    for (p, b) in blocks_marked(&pages, "rust", "example") {
        let name = b
            .marker
            .as_deref()
            .unwrap()
            .split_whitespace()
            .nth(1)
            .unwrap();
        let path = root().join("examples").join(format!("{name}.rs"));
        if !path.exists() || !read(&path).contains(&b.text) {
            failures.push(format!(
                "{}:{}: not a part of examples/{name}.rs",
                p.name, b.line
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Splits a shell line into words: single and double quotes, `\` escapes, `#` comments.
fn shell_words(line: &str) -> Vec<String> {
    let mut words = Vec::new();
    let mut word: Option<String> = None;
    let mut chars = line.chars();
    let mut quote = None;
    while let Some(c) = chars.next() {
        match (quote, c) {
            (None, '#') if word.is_none() => break,
            (None, c) if c.is_whitespace() => words.extend(word.take()),
            (None, '\'' | '"') => {
                quote = Some(c);
                word.get_or_insert_with(String::new);
            }
            (Some(q), c) if c == q => quote = None,
            (None | Some('"'), '\\') => {
                if let Some(n) = chars.next() {
                    word.get_or_insert_with(String::new).push(n);
                }
            }
            (_, c) => word.get_or_insert_with(String::new).push(c),
        }
    }
    words.extend(word);
    words
}

/// The commands of a shell block: lines joined at a trailing `\`, blank and comment lines
/// dropped.
fn shell_commands(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut current = String::new();
    for line in text.lines() {
        if let Some(head) = line.trim_end().strip_suffix('\\') {
            current.push_str(head);
            current.push(' ');
            continue;
        }
        current.push_str(line);
        let command = std::mem::take(&mut current);
        if !shell_words(&command).is_empty() {
            out.push(command.trim().to_string());
        }
    }
    out
}

/// The arguments of `dircol ARGS` or `cargo run --release -- ARGS`.
fn dircol_args(command: &str) -> Option<Vec<String>> {
    let words = shell_words(command);
    match words.iter().map(String::as_str).collect::<Vec<_>>()[..] {
        ["dircol", ..] => Some(words[1..].to_vec()),
        ["cargo", "run", "--release", "--", ..] => Some(words[4..].to_vec()),
        _ => None,
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let path = entry.unwrap().path();
        let target = to.join(path.file_name().unwrap());
        if path.is_dir() {
            copy_dir(&path, &target);
        } else {
            std::fs::copy(&path, &target).unwrap();
        }
    }
}

/// A scratch copy of what the documented commands read (models, examples, test data), so that
/// the files they write land outside the source tree.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("docs_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    for sub in ["models", "examples", "tests/data"] {
        copy_dir(&root().join(sub), &dir.join(sub));
    }
    std::fs::create_dir_all(dir.join("docs")).unwrap();
    dir
}

fn dircol_in(dir: &Path, args: &[String]) -> Output {
    Command::new(DIRCOL)
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn shell_examples_run() {
    let pages = pages();
    let dir = scratch("shell");
    let mut failures = Vec::new();
    let mut ran = 0;
    for (p, b) in blocks_marked(&pages, "sh", "run") {
        for command in shell_commands(&b.text) {
            let at = format!("{}:{}: `{command}`", p.name, b.line);
            let Some(args) = dircol_args(&command) else {
                failures.push(format!(
                    "{at}: a `run` block holds dircol commands only (mark other blocks `skip` with a reason)"
                ));
                continue;
            };
            let out = dircol_in(&dir, &args);
            ran += 1;
            if !out.status.success() {
                failures.push(format!(
                    "{at}: exit {:?}\n{}{}",
                    out.status.code(),
                    text(&out.stdout),
                    text(&out.stderr)
                ));
            }
        }
    }
    // `ci` blocks: CI runs each command (possibly with more options after it).
    let ci = read(&root().join(".ci/run"));
    let ci_lines: Vec<&str> = ci.lines().map(str::trim).collect();
    for (p, b) in blocks_marked(&pages, "sh", "ci") {
        for command in shell_commands(&b.text) {
            let command = shell_words(&command).join(" ");
            if !ci_lines
                .iter()
                .any(|l| *l == command || l.starts_with(&format!("{command} ")))
            {
                failures.push(format!(
                    "{}:{}: `{command}` is marked `ci` but .ci/run does not run it",
                    p.name, b.line
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(ran >= 10, "only {ran} commands ran");
}

// ---------------------------------------------------------------------------------------------
// The problem-file reference against the parser.

const REFERENCE: &str = "docs/reference/problem-file.md";

/// The names in backticks after "expected" in a serde "unknown field" message (or the parser's
/// own "unknown key ..., expected `a`, `b` or `c`").
fn accepted_keys(message: &str) -> BTreeSet<String> {
    let Some((_, list)) = message.split_once("expected") else {
        panic!("not an unknown-key error listing the accepted keys: {message}");
    };
    let names: BTreeSet<String> = list
        .split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect();
    assert!(!names.is_empty(), "no keys listed in: {message}");
    names
}

const UNKNOWN: &str = "zzz_undocumented = 1";

/// `text` with `line` inserted after the line `header` (at the top when `None`).
fn insert_after(text: &str, header: Option<&str>, line: &str) -> String {
    let Some(header) = header else {
        return format!("{line}\n{text}");
    };
    let mut out = String::new();
    let mut found = false;
    for l in text.lines() {
        out.push_str(l);
        out.push('\n');
        if !found && l.trim() == header {
            out.push_str(line);
            out.push('\n');
            found = true;
        }
    }
    assert!(found, "no line {header} in\n{text}");
    out
}

/// A plain file with every table of the format.
const PLAIN: &str = r#"model = "../models/cartpole.xml"
horizon = 20
[pins.start]
knots = [0, 1]
q = [0.0, 0.0]
[targets.t]
knots = [-1]
q = [0.0, 3.0]
[velocity_targets.v]
knots = [-1]
v = [0.0, 0.0]
[site_targets.s]
site = "tip"
knots = [-1]
pos = [0.0, 0.0, 1.0]
[bounds]
upper = 10.0
[bodies.pole]
mass = 0.3
[solver]
max_iterations = 10
"#;

const FAMILY: &str = "[batch]\ncount = 2\n[batch.uniform]\n\"pins.start.q[0]\" = [-0.1, 0.1]\n";

/// A small muscle-driven problem (the elbow).
const MUSCLES: &str = r#"model = "../models/elbow_muscles.xml"
horizon = 8
timestep = 0.02
[pins.start]
knots = [0, 1]
q = [0.2]
[muscles]
effort = 1.0
"#;

/// A small contact problem (the walker's feet).
const CONTACT: &str = r#"model = "../models/walker.xml"
horizon = 8
timestep = 0.02
effort = 1e-3
bounds = false
[pins.start]
knots = [0, 1]
q = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
[contact]
sites = ["heel_r", "toe_r"]
[[contact.stages]]
physics = 1.0
iterations = 3
"#;

fn refusal(kind: &str, text: &str) -> String {
    match load_as(kind, text) {
        Ok(()) => panic!("an unknown key was accepted:\n{text}"),
        Err(e) => e,
    }
}

#[test]
fn reference_lists_every_key_the_parser_accepts() {
    let pages = pages();
    let reference = find_page(&pages, REFERENCE);
    let example = |name: &str| read(&root().join("examples").join(name));
    let family = format!("{PLAIN}{FAMILY}");
    let listed = format!("{PLAIN}[[instances]]\nhorizon = 30\n");
    let robust = example("cartpole_robust.toml");
    let policy = example("cartpole_policy.toml");
    for (kind, text) in [
        ("problem", family.as_str()),
        ("problem", listed.as_str()),
        ("robust", robust.as_str()),
        ("policy", policy.as_str()),
        ("contact", CONTACT),
        ("problem", MUSCLES),
    ] {
        load_as(kind, text).unwrap_or_else(|e| panic!("the base file must read: {e}"));
    }
    let tables: [(&str, &str, &str, Option<&str>); 17] = [
        ("top", "problem", &family, None),
        ("pins.NAME", "problem", &family, Some("[pins.start]")),
        ("targets.NAME", "problem", &family, Some("[targets.t]")),
        (
            "velocity_targets.NAME",
            "problem",
            &family,
            Some("[velocity_targets.v]"),
        ),
        (
            "site_targets.NAME",
            "problem",
            &family,
            Some("[site_targets.s]"),
        ),
        ("bounds", "problem", &family, Some("[bounds]")),
        ("muscles", "problem", MUSCLES, Some("[muscles]")),
        ("bodies.NAME", "problem", &family, Some("[bodies.pole]")),
        ("solver", "problem", &family, Some("[solver]")),
        ("batch", "problem", &family, Some("[batch]")),
        ("robust", "robust", &robust, Some("[robust]")),
        ("policy", "policy", &policy, Some("[policy]")),
        (
            "policy.initial_state",
            "policy",
            &policy,
            Some("[policy.initial_state]"),
        ),
        (
            "policy.success",
            "policy",
            &policy,
            Some("[policy.success]"),
        ),
        ("contact", "contact", CONTACT, Some("[contact]")),
        (
            "contact.stages",
            "contact",
            CONTACT,
            Some("[[contact.stages]]"),
        ),
        ("instances", "problem", &listed, Some("[[instances]]")),
    ];
    let mut top = BTreeSet::new();
    for (table, kind, base, header) in tables {
        let message = refusal(kind, &insert_after(base, header, UNKNOWN));
        assert!(
            message.contains("zzz_undocumented"),
            "{table}: the error does not name the unknown key: {message}"
        );
        let mut accepted = accepted_keys(&message);
        if table == "top" {
            top = accepted.clone();
        }
        if table == "instances" {
            // An entry is merged over the file and read as a whole file: the same keys, less
            // the ones that describe the whole file, which an entry may not set.
            assert_eq!(
                accepted, top,
                "an [[instances]] entry is read like the file"
            );
            let whole_file: BTreeSet<String> = top
                .iter()
                .filter(|key| {
                    let entry = insert_after(&listed, Some("[[instances]]"), &format!("{key} = 1"));
                    load_as("problem", &entry)
                        .err()
                        .is_some_and(|e| e.contains("applies to the whole file"))
                })
                .cloned()
                .collect();
            assert!(whole_file.contains("batch"), "{whole_file:?}");
            accepted = &accepted - &whole_file;
        }
        assert_same(
            &format!("{REFERENCE}: keys of {table}"),
            &documented(reference, "keys", table),
            &accepted,
        );
    }
    // Every key table of the reference was checked.
    let checked: BTreeSet<String> = tables.iter().map(|t| t.0.to_string()).collect();
    let marked: BTreeSet<String> = marked(reference, "keys").into_iter().collect();
    assert_same(&format!("{REFERENCE}: key tables"), &marked, &checked);
}

/// The `name: value` pairs of a struct's `Debug` text, at the top level (`Some(x)` is `x`).
fn debug_fields(debug: &str) -> BTreeMap<String, String> {
    let inner = &debug[debug.find('{').expect("a struct") + 1..debug.rfind('}').unwrap()];
    let mut fields = Vec::new();
    let (mut depth, mut quoted, mut start) = (0i32, false, 0);
    for (i, c) in inner.char_indices() {
        match c {
            '"' => quoted = !quoted,
            '(' | '[' | '{' if !quoted => depth += 1,
            ')' | ']' | '}' if !quoted => depth -= 1,
            ',' if !quoted && depth == 0 => {
                fields.push(&inner[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    fields.push(&inner[start..]);
    fields
        .iter()
        .filter_map(|f| {
            let (k, v) = f.split_once(':')?;
            let v = v.trim();
            let v = v
                .strip_prefix("Some(")
                .and_then(|v| v.strip_suffix(')'))
                .unwrap_or(v);
            Some((k.trim().to_string(), v.to_string()))
        })
        .collect()
}

/// Whether a documented default (a number, a boolean or a list of numbers) equals the program's.
fn same_value(documented: &str, program: &str) -> Option<bool> {
    if documented.starts_with('[') {
        let numbers = |s: &str| -> Option<Vec<f64>> {
            let inner = s.trim().strip_prefix('[')?.strip_suffix(']')?;
            inner
                .split(',')
                .filter(|x| !x.trim().is_empty())
                .map(|x| x.trim().parse().ok())
                .collect()
        };
        return Some(numbers(documented)? == numbers(program)?);
    }
    if let (Ok(a), Ok(b)) = (documented.parse::<f64>(), program.parse::<f64>()) {
        return Some(a == b);
    }
    if let Ok(a) = documented.parse::<bool>() {
        return Some(program.parse::<bool>() == Ok(a));
    }
    if documented.parse::<f64>().is_ok() {
        return Some(false);
    }
    None
}

#[test]
fn reference_defaults_match_the_parser() {
    let pages = pages();
    let reference = find_page(&pages, REFERENCE);
    let policy: dircol::policy::file::PolicySpec = toml::from_str(
        "[initial_state]\nq_low = [0.0]\nq_high = [0.0]\nv_low = [0.0]\nv_high = [0.0]\n\
         [success]\ntarget = [0.0]\ntolerance = [0.0]\nfrom = 0.0\n",
    )
    .unwrap();
    let robust: dircol::ensemble::file::RobustSpec = toml::from_str("").unwrap();
    let defaults = [
        (
            "solver",
            format!("{:?}", dircol::solver::Settings::default()),
        ),
        ("robust", format!("{robust:?}")),
        ("policy", format!("{policy:?}")),
        (
            "contact",
            format!("{:?}", dircol::contact::ContactSpec::default()),
        ),
    ];
    let mut compared = 0;
    let mut failures = Vec::new();
    for (table, debug) in &defaults {
        let program = debug_fields(debug);
        for row in table_after(reference, "keys", table) {
            let key = code_span(&row[0]).unwrap();
            let Some(value) = code_span(&row[2]) else {
                continue;
            };
            let Some(actual) = program.get(key) else {
                if value.parse::<f64>().is_ok() {
                    failures.push(format!(
                        "{table}.{key}: documented default {value}, no such field in {debug}"
                    ));
                }
                continue;
            };
            match same_value(value, actual) {
                Some(true) => compared += 1,
                Some(false) => failures.push(format!(
                    "{table}.{key}: documented default {value}, the parser's {actual}"
                )),
                None => {}
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(compared >= 30, "only {compared} defaults compared");
}

// ---------------------------------------------------------------------------------------------
// The output reference against the files the commands write.

const OUTPUTS: &str = "docs/reference/outputs.md";

fn keys(value: &Value, what: &str) -> BTreeSet<String> {
    value
        .as_object()
        .unwrap_or_else(|| panic!("{what} is not an object: {value}"))
        .keys()
        .cloned()
        .collect()
}

fn run_ok(dir: &Path, args: &[&str]) {
    let args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
    let out = dircol_in(dir, &args);
    assert!(
        out.status.success(),
        "dircol {args:?}: {}{}",
        text(&out.stdout),
        text(&out.stderr)
    );
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&read(path)).unwrap()
}

#[test]
fn output_reference_matches_the_written_files() {
    let pages = pages();
    let outputs = find_page(&pages, OUTPUTS);
    let dir = scratch("outputs");
    std::fs::write(dir.join("examples/contact.toml"), CONTACT).unwrap();
    let robust = read(&root().join("examples/cartpole_robust.toml")).replace(
        "[robust]",
        "[robust]\nsite_spread = 0.01\nsites = [\"tip\"]",
    );
    std::fs::write(dir.join("examples/robust.toml"), robust).unwrap();
    run_ok(
        &dir,
        &[
            "solve",
            "examples/cartpole_swingup.toml",
            "--out",
            "solve.json",
        ],
    );
    run_ok(
        &dir,
        &["solve", "examples/contact.toml", "--out", "contact.json"],
    );
    run_ok(
        &dir,
        &[
            "robust",
            "examples/robust.toml",
            "--train-samples",
            "4",
            "--eval-samples",
            "8",
            "--out",
            "robust.json",
        ],
    );
    run_ok(
        &dir,
        &[
            "policy",
            "train",
            "examples/cartpole_policy.toml",
            "--trajectories",
            "4",
            "--iterations",
            "2",
            "--epochs",
            "1",
            "--out",
            "tiny.policy",
            "--curve",
            "curve.json",
        ],
    );
    run_ok(
        &dir,
        &[
            "policy",
            "eval",
            "tiny.policy",
            "examples/cartpole_policy.toml",
            "--initial-states",
            "4",
            "--out",
            "eval.json",
        ],
    );
    run_ok(
        &dir,
        &[
            "inverse",
            "--model",
            "models/arm7.xml",
            "--input",
            "tests/data/reference/arm7.json",
            "--out",
            "inverse.json",
        ],
    );
    run_ok(
        &dir,
        &[
            "policy",
            "eval",
            "tiny.policy",
            "examples/cartpole_policy.toml",
            "--online",
            "--initial-states",
            "3",
            "--out",
            "online.json",
        ],
    );
    let online = json(&dir.join("online.json"));
    run_ok(
        &dir,
        &[
            "solve",
            "examples/elbow_muscles.toml",
            "--out",
            "muscles.json",
        ],
    );
    let muscles = json(&dir.join("muscles.json"))["instances"][0]["muscles"].clone();
    run_ok(
        &dir,
        &[
            "identify",
            "--model",
            "tests/data/identify/arm7_prior.xml",
            "--input",
            "tests/data/identify/arm7.json",
            "--out",
            "identify.json",
        ],
    );
    let identify = json(&dir.join("identify.json"));
    let solve = json(&dir.join("solve.json"));
    let contact = json(&dir.join("contact.json"));
    let robust = json(&dir.join("robust.json"));
    let curve = json(&dir.join("curve.json"));
    let eval = json(&dir.join("eval.json"));
    let inverse = json(&dir.join("inverse.json"));
    let first = |v: &Value| v.as_object().unwrap().values().next().unwrap().clone();
    let objects: Vec<(&str, Value)> = vec![
        ("solve", solve.clone()),
        ("solve.evaluations", solve["evaluations"].clone()),
        ("solve.instances", solve["instances"][0].clone()),
        ("solve.instances.muscles", muscles.clone()),
        (
            "solve.instances.muscles.actuators.NAME",
            first(&muscles["actuators"]),
        ),
        ("contact", contact.clone()),
        ("contact.instances", contact["instances"][0].clone()),
        (
            "contact.instances.contacts.SITE",
            first(&contact["instances"][0]["contacts"]),
        ),
        (
            "contact.instances.stages",
            contact["instances"][0]["stages"][0].clone(),
        ),
        (
            "contact.instances.figures",
            contact["instances"][0]["figures"].clone(),
        ),
        ("robust", robust.clone()),
        ("robust.perturbation", robust["perturbation"].clone()),
        ("robust.nominal", robust["nominal"].clone()),
        ("robust.robust", robust["robust"].clone()),
        (
            "robust.train_parameters",
            robust["train_parameters"][0].clone(),
        ),
        (
            "robust.train_parameters.bodies",
            robust["train_parameters"][0]["bodies"][0].clone(),
        ),
        (
            "robust.train_parameters.sites",
            robust["train_parameters"][0]["sites"][0].clone(),
        ),
        ("robust.nominal_summary", robust["nominal_summary"].clone()),
        ("robust.median_ratio", robust["median_ratio"].clone()),
        ("eval", eval.clone()),
        ("eval.initial_states", eval["initial_states"][0].clone()),
        ("curve", curve.clone()),
        ("curve.iterations", curve["iterations"][0].clone()),
        ("inverse", inverse.clone()),
        ("inverse.samples", inverse["samples"][0].clone()),
        (
            "inverse.samples.sites.SITE",
            first(&inverse["samples"][0]["sites"]),
        ),
        ("online", online["online"].clone()),
        ("identify", identify.clone()),
        ("identify.bodies.BODY", first(&identify["bodies"])),
    ];
    // Objects documented once for several places in the file.
    let alike = [
        ("robust.nominal_summary", robust["robust_summary"].clone()),
        (
            "robust.train_parameters",
            robust["eval_parameters"][0].clone(),
        ),
    ];
    for (name, value) in objects.iter().chain(alike.iter()) {
        let actual = keys(value, name);
        // A field whose type cell says "optional" is written only in some cases (a failed
        // instance's message, say), so these small runs may lack it; no other may be missing.
        let optional: BTreeSet<String> = table_after(outputs, "fields", name)
            .iter()
            .filter(|row| row[1].contains("optional"))
            .filter_map(|row| code_span(&row[0]).map(str::to_string))
            .collect();
        let expected: BTreeSet<String> = documented(outputs, "fields", name)
            .into_iter()
            .filter(|f| !optional.contains(f) || actual.contains(f))
            .collect();
        assert_same(&format!("{OUTPUTS}: fields of {name}"), &expected, &actual);
    }
    let checked: BTreeSet<String> = objects.iter().map(|o| o.0.to_string()).collect();
    let marked: BTreeSet<String> = marked(outputs, "fields").into_iter().collect();
    assert_same(&format!("{OUTPUTS}: field tables"), &marked, &checked);

    // The policy file: safetensors' header is an 8-byte length and JSON.
    let bytes = std::fs::read(dir.join("tiny.policy")).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header: Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    let tensors: BTreeSet<String> = keys(&header, "the header")
        .into_iter()
        .filter(|k| k != "__metadata__")
        .map(|k| {
            k.split('.')
                .map(|part| {
                    if part.parse::<usize>().is_ok() {
                        "L"
                    } else {
                        part
                    }
                })
                .collect::<Vec<_>>()
                .join(".")
        })
        .collect();
    let policy_page = find_page(&pages, "docs/reference/policy-file.md");
    assert_same(
        "policy-file.md: tensors",
        &documented(policy_page, "fields", "policy.tensors"),
        &tensors,
    );
    assert_same(
        "policy-file.md: metadata",
        &documented(policy_page, "fields", "policy.metadata"),
        &keys(&header["__metadata__"], "the metadata"),
    );
}

// ---------------------------------------------------------------------------------------------
// The command-line reference against `--help`.

/// The long options `dircol ARGS --help` lists (without --help and --version).
fn help_options(args: &[&str]) -> BTreeSet<String> {
    let out = Command::new(DIRCOL)
        .args(args)
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success(), "{args:?} --help");
    text(&out.stdout)
        .lines()
        .map(str::trim_start)
        .filter(|l| l.starts_with('-'))
        .filter_map(|l| {
            let l = l
                .strip_prefix("-h, ")
                .or_else(|| l.strip_prefix("-V, "))
                .unwrap_or(l);
            let option: String = l.chars().take_while(|c| !c.is_whitespace()).collect();
            option.starts_with("--").then_some(option)
        })
        .filter(|o| o != "--help" && o != "--version")
        .collect()
}

/// The commands `dircol ARGS --help` lists (without help).
fn help_commands(args: &[&str]) -> Vec<String> {
    let out = Command::new(DIRCOL)
        .args(args)
        .arg("--help")
        .output()
        .unwrap();
    text(&out.stdout)
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

#[test]
fn cli_reference_lists_every_command_and_option() {
    let pages = pages();
    let cli = find_page(&pages, "docs/reference/cli.md");
    let mut commands = BTreeSet::new();
    for command in help_commands(&[]) {
        let subcommands = help_commands(&[&command]);
        if subcommands.is_empty() {
            commands.insert(command);
        } else {
            commands.extend(subcommands.iter().map(|s| format!("{command} {s}")));
        }
    }
    let marked: BTreeSet<String> = marked(cli, "options").into_iter().collect();
    assert_same("cli.md: commands", &marked, &commands);
    for command in &commands {
        let args: Vec<&str> = command.split(' ').collect();
        let options: BTreeSet<String> = documented(cli, "options", command);
        assert_same(
            &format!("cli.md: options of {command}"),
            &options,
            &help_options(&args),
        );
    }
}
