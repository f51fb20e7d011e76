//! `dircol inverse`: MuJoCo-style `mj_inverse`, `mj_fullM`, `mj_jacSite` for a list of samples.
//!
//! The input is streamed twice: once to check every sample (all errors at once, each with its
//! line and column), then to evaluate and write them one at a time. Memory stays that of one
//! sample, whatever the count (a million samples is a 300 MB file).

use crate::output::AtomicFile;
use crate::CliError;
use dircol::dynamics::{
    bias_force, inverse_dynamics_derivatives, site_jacobian, site_position, Derivatives,
    DynamicsError, Workspace,
};
use dircol::model::{self, Model};
use serde::de::{self, DeserializeSeed, IgnoredAny, MapAccess, SeqAccess, Visitor};
use serde_json::{json, Map, Value};
use std::cell::Cell;
use std::fmt;
use std::fs::File;
use std::io::{BufReader, Read, Write};
use std::path::{Path, PathBuf};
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

/// Receives each sample's (q, v, a).
type Each<'a> = &'a mut dyn FnMut(&[f64], &[f64], &[f64]) -> Result<(), CliError>;

/// What to do with each well-formed sample.
enum Pass<'a> {
    /// Collect the errors of every sample.
    Check { errors: Vec<String>, count: usize },
    /// Hand each sample's (q, v, a) on.
    Evaluate(Each<'a>),
}

struct Reader<'a> {
    position: Rc<Cell<(usize, usize)>>,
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
        f.write_str("\"samples\" to be a list of {\"q\", \"v\", \"a\"} objects")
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
            "samples[{}] to be an object {{\"q\", \"v\", \"a\"}}",
            self.1
        )
    }
    fn visit_map<M: MapAccess<'de>>(self, mut map: M) -> Result<(), M::Error> {
        let Sample(reader, i) = self;
        let start = reader.at(1);
        let mut fields: [Option<Result<Vec<f64>, String>>; 3] = [None, None, None];
        while let Some(key) = map.next_key::<String>()? {
            let slot = match key.as_str() {
                "q" => 0,
                "v" => 1,
                "a" => 2,
                _ => {
                    map.next_value::<IgnoredAny>()?;
                    continue;
                }
            };
            // The key's opening quote (keys with escapes are off by their escapes).
            let at = reader.at(key.chars().count() + 2);
            let value: Value = map.next_value()?;
            let n = if slot == 0 { reader.nq } else { reader.nv };
            fields[slot] = Some(read_vector(&value, i, &key, n).map_err(|m| format!("{at}: {m}")));
        }
        let mut errors = Vec::new();
        let mut vectors = Vec::with_capacity(3);
        for (field, name) in fields.into_iter().zip(["q", "v", "a"]) {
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
                } else if let Err(e) = each(&vectors[0], &vectors[1], &vectors[2]) {
                    reader.failure = Some(e);
                }
            }
        }
        Ok(())
    }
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

/// One pass over the input file.
fn read_samples<'a>(input: &Path, model: &Model, pass: Pass<'a>) -> Result<Pass<'a>, CliError> {
    let file =
        File::open(input).map_err(|e| CliError(format!("cannot read {}: {e}", input.display())))?;
    let position = Rc::new(Cell::new((1, 1)));
    let tracked = Tracked {
        inner: BufReader::with_capacity(1 << 16, file),
        position: position.clone(),
    };
    let mut reader = Reader {
        position,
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

fn rows(m: &[f64], ncols: usize) -> Value {
    Value::Array(m.chunks(ncols.max(1)).map(|r| json!(r)).collect())
}

/// Evaluates one sample; `ws` and `d` are reused across samples. Returns the sample's object
/// and the names of its outputs that are not finite (written as null).
fn evaluate(
    model: &Model,
    ws: &mut Workspace,
    d: &mut Derivatives,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> Result<(Map<String, Value>, Vec<String>), DynamicsError> {
    let nv = model.nv();
    inverse_dynamics_derivatives(model, ws, q, v, a, d)?;
    let mut bias = vec![0.0; nv];
    bias_force(model, ws, q, v, &mut bias)?;
    let finite = |x: &[f64]| x.iter().all(|x| x.is_finite());
    let mut non_finite = Vec::new();
    for (name, x) in [
        ("tau", &d.tau[..]),
        ("mass_matrix", &d.mass_matrix[..]),
        ("bias", &bias[..]),
    ] {
        if !finite(x) {
            non_finite.push(name.to_string());
        }
    }
    let mut sites = Map::new();
    let mut jac = vec![0.0; 3 * nv];
    for (s, site) in model.sites.iter().enumerate() {
        site_jacobian(model, ws, s, &mut jac)?;
        let p = site_position(model, ws, s)?;
        if !(finite(&jac) && p.is_finite()) {
            non_finite.push(format!("sites.{}", site.name));
        }
        sites.insert(
            site.name.clone(),
            json!({"pos": [p.x, p.y, p.z], "jacp": rows(&jac, nv)}),
        );
    }
    let mut out = Map::new();
    out.insert("q".into(), json!(q));
    out.insert("v".into(), json!(v));
    out.insert("a".into(), json!(a));
    out.insert("tau".into(), json!(d.tau));
    out.insert("mass_matrix".into(), rows(&d.mass_matrix, nv));
    out.insert("bias".into(), json!(bias));
    out.insert("sites".into(), Value::Object(sites));
    if !non_finite.is_empty() {
        out.insert("non_finite".into(), json!(non_finite));
    }
    Ok((out, non_finite))
}

/// Where the result goes: a file (replaced atomically when complete) or standard output.
enum Sink {
    File(AtomicFile, PathBuf),
    Stdout(String),
}

impl Sink {
    fn write(&mut self, text: &str) -> Result<(), CliError> {
        match self {
            Sink::File(f, path) => f
                .write_all(text.as_bytes())
                .map_err(|e| CliError(format!("cannot write {}: {e}", path.display()))),
            Sink::Stdout(buffer) => {
                buffer.push_str(text);
                if buffer.len() >= 1 << 16 {
                    crate::output::print_stdout(buffer);
                    buffer.clear();
                }
                Ok(())
            }
        }
    }

    fn finish(self) -> Result<(), CliError> {
        match self {
            Sink::File(f, _) => f.commit(),
            Sink::Stdout(buffer) => {
                crate::output::print_stdout(&buffer);
                Ok(())
            }
        }
    }
}

/// `text` with every line but the first indented by `indent`.
fn indented(text: &str, indent: &str) -> String {
    text.replace('\n', &format!("\n{indent}"))
}

pub fn run(model_path: &Path, input: &Path, out: Option<&PathBuf>) -> Result<(), CliError> {
    crate::output::preflight([("--out", out.map(PathBuf::as_path))])?;
    let model = model::load(model_path).map_err(|e| CliError(e.in_file(model_path)))?;
    for line in &model.notes {
        note!("{}: {line}", model_path.display());
    }
    let checked = read_samples(
        input,
        &model,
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

    let nv = model.nv();
    let mut sink = match out {
        Some(path) => Sink::File(AtomicFile::create(path)?, path.clone()),
        None => Sink::Stdout(String::new()),
    };
    sink.write(&format!(
        "{{\n  \"model\": {},\n  \"nq\": {},\n  \"nu\": {},\n  \"nv\": {nv},\n  \"dofs\": {},\n  \"samples\": [",
        json!(model.name),
        model.nq(),
        model.nu(),
        json!(model.dof_names())
    ))?;
    let mut ws = Workspace::new(&model);
    let mut d = Derivatives::new(nv);
    let mut index = 0usize;
    let mut non_finite: Vec<String> = Vec::new();
    let mut non_finite_count = 0usize;
    let mut each = |q: &[f64], v: &[f64], a: &[f64]| -> Result<(), CliError> {
        let (sample, bad) = evaluate(&model, &mut ws, &mut d, q, v, a)
            .map_err(|e| CliError(format!("samples[{index}]: {e}")))?;
        if !bad.is_empty() {
            non_finite_count += 1;
            if non_finite.len() < 5 {
                non_finite.push(format!("samples[{index}]: {}", bad.join(", ")));
            }
        }
        let text = serde_json::to_string_pretty(&Value::Object(sample))?;
        let sep = if index == 0 { "\n    " } else { ",\n    " };
        index += 1;
        sink.write(sep)?;
        sink.write(&indented(&text, "    "))?;
        if out.is_none() && crate::output::stdout_closed() {
            // Nobody reads any more (`| head`): stop computing.
            return Err(CliError(String::new()));
        }
        Ok(())
    };
    match read_samples(input, &model, Pass::Evaluate(&mut each)) {
        Ok(_) => {}
        Err(CliError(m)) if m.is_empty() => return Ok(()),
        Err(e) => return Err(e),
    }
    let close = if index == 0 { "]\n}\n" } else { "\n  ]\n}\n" };
    sink.write(close)?;
    sink.finish()?;
    if non_finite_count > 0 {
        note!(
            "warning: {non_finite_count} of {index} samples have outputs that are not finite \
             (written as null and listed in the sample's \"non_finite\"): the inputs are finite \
             but too large for the dynamics in f64; first: {}",
            non_finite.join("; ")
        );
    }
    Ok(())
}
