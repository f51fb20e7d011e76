//! The streaming reader of sample files, `{"samples": [{"q": [...], "v": [...], ...}, ...]}`,
//! shared by `dircol inverse` and `dircol identify`.
//!
//! The input is streamed twice: once to check every sample (all errors at once, each with its
//! line and column), then to evaluate them one at a time. Memory stays that of one sample,
//! whatever the count (a million samples is a 300 MB file).

use crate::CliError;
use dircol::model::Model;
use serde::de::{self, DeserializeSeed, IgnoredAny, MapAccess, SeqAccess, Visitor};
use serde_json::Value;
use std::cell::Cell;
use std::fmt;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;
use std::rc::Rc;

/// Errors listed before the rest are only counted.
const MAX_LISTED_ERRORS: usize = 20;

/// A reader that knows the line and column (1-based) of the next byte it hands out. serde_json
/// reads a `Read` one byte at a time, so this is where the parser is.
struct Tracked<R> {
    inner: R,
    position: Rc<Cell<(usize, usize)>>,
}

impl<R: Read> Read for Tracked<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        let (mut line, mut column) = self.position.get();
        for &b in &buf[..n] {
            if b == b'\n' {
                line += 1;
                column = 1;
            } else if b & 0xC0 != 0x80 {
                // Count characters, not UTF-8 continuation bytes.
                column += 1;
            }
        }
        self.position.set((line, column));
        Ok(n)
    }
}

/// Receives each sample's vectors, in the order of the fields read.
pub type Each<'a> = &'a mut dyn FnMut(&[Vec<f64>]) -> Result<(), CliError>;

/// The fields a sample must have: `q` has nq numbers, the others nv.
pub const STATE: &[&str] = &["q", "v", "a"];

/// What to do with each well-formed sample.
pub enum Pass<'a> {
    /// Collect the errors of every sample.
    Check { errors: Vec<String>, count: usize },
    /// Hand each sample's vectors on.
    Evaluate(Each<'a>),
}

struct Reader<'a> {
    position: Rc<Cell<(usize, usize)>>,
    fields: &'static [&'static str],
    nq: usize,
    nv: usize,
    pass: Pass<'a>,
    samples: usize,
    /// A failure of the evaluation callback (a write error), which ends the pass.
    failure: Option<CliError>,
}

impl Reader<'_> {
    /// `line:column` of what the parser read last, `back` characters before where it is now
    /// (the parser stands just after a key, or just after a sample's `{`).
    fn at(&self, back: usize) -> String {
        let (line, column) = self.position.get();
        format!("{line}:{}", column.saturating_sub(back).max(1))
    }
}

/// `DeserializeSeed` for visitors that read their value themselves: the seed hands the
/// deserializer the visitor, asking for a map or a sequence (a generic impl could not choose).
macro_rules! seeds_of_visitors {
    ($($visitor:ident: $method:ident -> $value:ty),+ $(,)?) => {$(
        impl<'de> DeserializeSeed<'de> for $visitor<'_, '_> {
            type Value = $value;
            fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<$value, D::Error> {
                d.$method(self)
            }
        }
    )+};
}

seeds_of_visitors!(
    Root: deserialize_map -> bool,
    Samples: deserialize_seq -> (),
    Sample: deserialize_map -> (),
);

/// The top-level object: its `samples` list, other keys ignored.
struct Root<'r, 'a>(&'r mut Reader<'a>);

impl<'de> Visitor<'de> for Root<'_, '_> {
    type Value = bool;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an object with a \"samples\" list")
    }
    fn visit_map<M: MapAccess<'de>>(self, mut map: M) -> Result<bool, M::Error> {
        let mut found = false;
        while let Some(key) = map.next_key::<String>()? {
            if key == "samples" && !found {
                found = true;
                map.next_value_seed(Samples(&mut *self.0))?;
            } else {
                map.next_value::<IgnoredAny>()?;
            }
        }
        Ok(found)
    }
}

struct Samples<'r, 'a>(&'r mut Reader<'a>);

impl<'de> Visitor<'de> for Samples<'_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(
            f,
            "\"samples\" to be a list of {{{}}} objects",
            quoted(self.0.fields)
        )
    }
    fn visit_seq<S: SeqAccess<'de>>(self, mut seq: S) -> Result<(), S::Error> {
        loop {
            let i = self.0.samples;
            if seq.next_element_seed(Sample(&mut *self.0, i))?.is_none() {
                return Ok(());
            }
            self.0.samples += 1;
            if self.0.failure.is_some() {
                return Err(de::Error::custom("stopped"));
            }
        }
    }
}

struct Sample<'r, 'a>(&'r mut Reader<'a>, usize);

impl<'de> Visitor<'de> for Sample<'_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(
            f,
            "samples[{}] to be an object {{{}}}",
            self.1,
            quoted(self.0.fields)
        )
    }
    fn visit_map<M: MapAccess<'de>>(self, mut map: M) -> Result<(), M::Error> {
        let Sample(reader, i) = self;
        let start = reader.at(1);
        let mut fields: Vec<Option<Result<Vec<f64>, String>>> = vec![None; reader.fields.len()];
        while let Some(key) = map.next_key::<String>()? {
            let Some(slot) = reader.fields.iter().position(|f| *f == key) else {
                map.next_value::<IgnoredAny>()?;
                continue;
            };
            // The key's opening quote (keys with escapes are off by their escapes).
            let at = reader.at(key.chars().count() + 2);
            let value: Value = map.next_value()?;
            let n = if key == "q" { reader.nq } else { reader.nv };
            fields[slot] = Some(read_vector(&value, i, &key, n).map_err(|m| format!("{at}: {m}")));
        }
        let mut errors = Vec::new();
        let mut vectors = Vec::with_capacity(fields.len());
        for (field, name) in fields.into_iter().zip(reader.fields) {
            match field {
                Some(Ok(x)) => vectors.push(x),
                Some(Err(e)) => errors.push(e),
                None => errors.push(format!("{start}: samples[{i}].{name} is missing")),
            }
        }
        match &mut reader.pass {
            Pass::Check { errors: all, count } => {
                for e in errors {
                    *count += 1;
                    if all.len() < MAX_LISTED_ERRORS {
                        all.push(e);
                    }
                }
            }
            Pass::Evaluate(each) => {
                if !errors.is_empty() {
                    // The file changed between the passes.
                    reader.failure = Some(CliError(errors.join("; ")));
                } else if let Err(e) = each(&vectors) {
                    reader.failure = Some(e);
                }
            }
        }
        Ok(())
    }
}

/// `"q", "v", "a"`.
fn quoted(fields: &[&str]) -> String {
    fields
        .iter()
        .map(|f| format!("\"{f}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Reads `samples[i].<field>` as a vector of `n` finite numbers.
fn read_vector(list: &Value, i: usize, field: &str, n: usize) -> Result<Vec<f64>, String> {
    let name = format!("samples[{i}].{field}");
    let list = list
        .as_array()
        .ok_or_else(|| format!("{name} must be a list of {n} numbers"))?;
    if list.len() != n {
        return Err(format!(
            "{name} has {} numbers, the model needs {n}",
            list.len()
        ));
    }
    list.iter()
        .enumerate()
        .map(|(k, x)| match x.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(format!("{name}[{k}] must be a finite number, got {x}")),
        })
        .collect()
}

/// One pass over the input file, reading `fields` of every sample.
pub fn read_samples<'a>(
    input: &Path,
    model: &Model,
    fields: &'static [&'static str],
    pass: Pass<'a>,
) -> Result<Pass<'a>, CliError> {
    let file =
        File::open(input).map_err(|e| CliError(format!("cannot read {}: {e}", input.display())))?;
    let position = Rc::new(Cell::new((1, 1)));
    let tracked = Tracked {
        inner: BufReader::with_capacity(1 << 16, file),
        position: position.clone(),
    };
    let mut reader = Reader {
        position,
        fields,
        nq: model.nq(),
        nv: model.nv(),
        pass,
        samples: 0,
        failure: None,
    };
    let mut de = serde_json::Deserializer::from_reader(tracked);
    let parsed = Root(&mut reader).deserialize(&mut de).and_then(|found| {
        de.end()?;
        Ok(found)
    });
    if let Some(e) = reader.failure {
        return Err(e);
    }
    match parsed {
        Ok(true) => Ok(reader.pass),
        Ok(false) => Err(CliError(format!(
            "{}: expected an object with a \"samples\" list",
            input.display()
        ))),
        Err(e) => {
            // serde_json ends its messages with " at line L column C"; the location goes first.
            let text = e.to_string();
            let message = text.rsplit_once(" at line ").map_or(&text[..], |(m, _)| m);
            let what = if e.is_data() { "" } else { "not valid JSON: " };
            Err(CliError(format!(
                "{}:{}:{}: {what}{message}",
                input.display(),
                e.line(),
                e.column()
            )))
        }
    }
}

/// The first pass: every sample's `fields` checked, all errors reported at once (each with its
/// line and column).
pub fn check_samples(
    input: &Path,
    model: &Model,
    fields: &'static [&'static str],
) -> Result<(), CliError> {
    let checked = read_samples(
        input,
        model,
        fields,
        Pass::Check {
            errors: Vec::new(),
            count: 0,
        },
    )?;
    if let Pass::Check { errors, count } = checked {
        if count > 0 {
            let more = if count > errors.len() {
                format!(" (and {} more)", count - errors.len())
            } else {
                String::new()
            };
            return Err(CliError(format!(
                "{}: {} bad sample field{}:\n  {}{more}",
                input.display(),
                count,
                if count == 1 { "" } else { "s" },
                errors
                    .iter()
                    .map(|e| format!("{}:{e}", input.display()))
                    .collect::<Vec<_>>()
                    .join("\n  ")
            )));
        }
    }
    Ok(())
}
