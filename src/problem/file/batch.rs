//! Batches in problem files: dotted paths into a TOML table, deep merges of `[[instances]]`
//! over the base, and seeded sampled families (`[batch]`).
//!
//! A family edits the base file's table at each path and then reads every edited table as an
//! ordinary problem, so a sampled value goes through exactly the checks a written one does.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;
use toml::{Table, Value};

/// One step of a path: a table key or an array index.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) enum Segment {
    Key(String),
    Index(usize),
}

/// A path into a TOML document, written `pins.goal.q[0]`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(crate) struct FieldPath(pub Vec<Segment>);

impl fmt::Display for FieldPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, s) in self.0.iter().enumerate() {
            match s {
                Segment::Key(k) if i == 0 => write!(f, "{k}")?,
                Segment::Key(k) => write!(f, ".{k}")?,
                Segment::Index(n) => write!(f, "[{n}]")?,
            }
        }
        Ok(())
    }
}

impl FieldPath {
    /// Parses `a.b[2].c`: keys of letters, digits, `_` and `-`, each optionally followed by
    /// indices.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = || format!("'{text}' is not a path like pins.goal.q[0]");
        let mut segments = Vec::new();
        for part in text.split('.') {
            let (key, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
            let key_ok = !key.is_empty()
                && key
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
            if !key_ok {
                return Err(bad());
            }
            segments.push(Segment::Key(key.to_string()));
            while !rest.is_empty() {
                let close = rest.find(']').ok_or_else(bad)?;
                let index = rest[1..close].parse::<usize>().map_err(|_| bad())?;
                segments.push(Segment::Index(index));
                rest = &rest[close + 1..];
                if !(rest.is_empty() || rest.starts_with('[')) {
                    return Err(bad());
                }
            }
        }
        Ok(FieldPath(segments))
    }

    pub fn key(mut self, key: &str) -> Self {
        self.0.push(Segment::Key(key.to_string()));
        self
    }

    pub fn index(mut self, index: usize) -> Self {
        self.0.push(Segment::Index(index));
        self
    }
}

/// The number at `path` in `table`, as a mutable reference; an error says which step is missing.
fn number_at<'a>(table: &'a mut Table, path: &FieldPath) -> Result<&'a mut Value, String> {
    let mut segments = path.0.iter();
    let Some(Segment::Key(first)) = segments.next() else {
        return Err("a path starts with a key".into());
    };
    let mut done = FieldPath::default().key(first);
    let missing = |done: &FieldPath| format!("{done} does not exist in the problem file");
    let mut here = table.get_mut(first).ok_or_else(|| missing(&done))?;
    for segment in segments {
        let next = match (here, segment) {
            (Value::Table(t), Segment::Key(k)) => t.get_mut(k),
            (Value::Array(a), Segment::Index(i)) => {
                if *i >= a.len() {
                    return Err(format!("{done} has {} elements, no index {i}", a.len()));
                }
                a.get_mut(*i)
            }
            (_, Segment::Key(_)) => return Err(format!("{done} is not a table")),
            (_, Segment::Index(_)) => return Err(format!("{done} is not an array")),
        };
        done.0.push(segment.clone());
        here = next.ok_or_else(|| missing(&done))?;
    }
    match here {
        v @ (Value::Float(_) | Value::Integer(_)) => Ok(v),
        v => Err(format!("{done} is a {}, not a number", v.type_str())),
    }
}

/// Recursively merges `over` into `base`: tables merge key by key, everything else replaces.
pub(crate) fn deep_merge(base: &mut Table, over: &Table) {
    for (key, value) in over {
        match (base.get_mut(key), value) {
            (Some(Value::Table(b)), Value::Table(o)) => deep_merge(b, o),
            _ => {
                base.insert(key.clone(), value.clone());
            }
        }
    }
}

/// `[batch]`: `count` instances whose values at the given paths are drawn, reproducibly from
/// `seed`, uniformly from `[lo, hi]` or normally with `[mean, std]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct BatchSpec {
    pub count: usize,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub uniform: BTreeMap<String, Vec<f64>>,
    #[serde(default)]
    pub normal: BTreeMap<String, Vec<f64>>,
}

/// Largest batch a file may ask for.
pub(crate) const MAX_COUNT: usize = 1_000_000;

#[derive(Clone, Copy)]
enum Distribution {
    Uniform { lo: f64, hi: f64 },
    Normal { mean: f64, std: f64 },
}

impl Distribution {
    fn draw(self, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            Distribution::Uniform { lo, hi } if lo == hi => lo,
            Distribution::Uniform { lo, hi } => rng.random_range(lo..=hi),
            Distribution::Normal { mean, std } => {
                // Box–Muller (Box & Muller, 1958); u1 in (0, 1] keeps the logarithm finite.
                let u1 = 1.0 - rng.random::<f64>();
                let u2 = rng.random::<f64>();
                mean + std * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
            }
        }
    }
}

/// A sampled family's failure: the field of the file at fault (relative to `[batch]`) and why.
pub(crate) struct BatchError {
    pub field: FieldPath,
    pub message: String,
}

fn batch_error(field: FieldPath, message: impl Into<String>) -> BatchError {
    BatchError {
        field,
        message: message.into(),
    }
}

/// A family's draws, one instance at a time: `base` with each path replaced by a draw. Draws go
/// instance by instance, and within one instance through the `uniform` paths, then the
/// `normal` ones, each in sorted order, so instance i is the same whether the family is drawn
/// whole or streamed.
#[derive(Clone)]
pub(crate) struct Sampler {
    base: Table,
    draws: Vec<(FieldPath, Distribution)>,
    rng: ChaCha8Rng,
    pub count: usize,
}

impl Sampler {
    /// Checks the family (count, pairs, and every path against `base`) before any draw.
    pub fn new(base: &Table, spec: &BatchSpec) -> Result<Self, BatchError> {
        let root = FieldPath::default().key("batch");
        if spec.count == 0 || spec.count > MAX_COUNT {
            return Err(batch_error(
                root.key("count"),
                format!("must be between 1 and {MAX_COUNT}, got {}", spec.count),
            ));
        }
        let mut draws = Vec::new();
        for (kind, entries) in [("uniform", &spec.uniform), ("normal", &spec.normal)] {
            for (text, pair) in entries {
                let field = root.clone().key(kind).key(text);
                let path = FieldPath::parse(text).map_err(|m| batch_error(field.clone(), m))?;
                let (a, b) = match pair[..] {
                    [a, b] if a.is_finite() && b.is_finite() && (b - a).is_finite() => (a, b),
                    _ => {
                        let what = if kind == "uniform" {
                            "[lo, hi]"
                        } else {
                            "[mean, std]"
                        };
                        return Err(batch_error(
                            field,
                            format!("must be two finite numbers {what}"),
                        ));
                    }
                };
                let distribution = if kind == "uniform" {
                    if a > b {
                        return Err(batch_error(field, format!("needs lo ≤ hi, got [{a}, {b}]")));
                    }
                    Distribution::Uniform { lo: a, hi: b }
                } else {
                    if b < 0.0 {
                        return Err(batch_error(field, format!("std must be ≥ 0, got {b}")));
                    }
                    Distribution::Normal { mean: a, std: b }
                };
                // Check the path once on the base, so a typo fails before any sampling.
                number_at(&mut base.clone(), &path).map_err(|m| batch_error(field.clone(), m))?;
                draws.push((path, distribution));
            }
        }
        Ok(Sampler {
            base: base.clone(),
            draws,
            rng: ChaCha8Rng::seed_from_u64(spec.seed),
            count: spec.count,
        })
    }

    /// The next instance's table.
    pub fn next_table(&mut self) -> Table {
        let mut table = self.base.clone();
        for (path, distribution) in &self.draws {
            let x = distribution.draw(&mut self.rng);
            // Every path was found in the base by `new`, and the base's shape never changes.
            if let Ok(slot) = number_at(&mut table, path) {
                *slot = Value::Float(x);
            }
        }
        table
    }
}

/// The `count` tables of a family at once (see [`Sampler`]).
#[cfg(test)]
pub(crate) fn sample_tables(base: &Table, spec: &BatchSpec) -> Result<Vec<Table>, BatchError> {
    let mut sampler = Sampler::new(base, spec)?;
    Ok((0..spec.count).map(|_| sampler.next_table()).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_round_trip() {
        for text in ["pins.goal.q[0]", "bodies.pole.mass", "a[1][2].b", "horizon"] {
            assert_eq!(FieldPath::parse(text).unwrap().to_string(), text);
        }
        for bad in ["", "a..b", "a[", "a[x]", "a[1]b", ".a", "a b"] {
            assert!(FieldPath::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn merge_replaces_leaves_and_keeps_siblings() {
        let mut base: Table = toml::from_str("[p]\nq = [1, 2]\nk = 3\n[r]\nx = 1").unwrap();
        let over: Table = toml::from_str("p.q = [5]\nh = 2").unwrap();
        deep_merge(&mut base, &over);
        assert_eq!(base["p"]["q"].as_array().unwrap().len(), 1);
        assert_eq!(base["p"]["k"].as_integer(), Some(3));
        assert_eq!(base["h"].as_integer(), Some(2));
        assert!(base.contains_key("r"));
    }

    #[test]
    fn sampling_is_seeded_and_in_range() {
        let base: Table = toml::from_str("[p]\nq = [0.0, 2.0]").unwrap();
        let spec = |seed| BatchSpec {
            count: 50,
            seed,
            uniform: [("p.q[0]".to_string(), vec![-1.0, 1.0])].into(),
            normal: [("p.q[1]".to_string(), vec![3.0, 0.0])].into(),
        };
        let tables = |seed| sample_tables(&base, &spec(seed)).ok().unwrap();
        let x = |t: &Table| t["p"]["q"][0].as_float().unwrap();
        let (a, b, c) = (tables(1), tables(1), tables(2));
        assert!(a.iter().zip(&b).all(|(s, t)| x(s) == x(t)));
        assert!(a.iter().zip(&c).any(|(s, t)| x(s) != x(t)));
        assert!(a.iter().all(|t| (-1.0..=1.0).contains(&x(t))));
        assert!(a.iter().all(|t| t["p"]["q"][1].as_float() == Some(3.0)));
    }

    #[test]
    fn missing_paths_are_named() {
        let base: Table = toml::from_str("[p]\nq = [0.0]\nname = 'x'").unwrap();
        let err = |path: &str| {
            let spec = BatchSpec {
                count: 2,
                seed: 0,
                uniform: [(path.to_string(), vec![0.0, 1.0])].into(),
                normal: BTreeMap::new(),
            };
            sample_tables(&base, &spec).err().unwrap().message
        };
        assert!(err("p.r").contains("p.r does not exist"));
        assert!(err("p.q[3]").contains("p.q has 1 elements"));
        assert!(err("p.name").contains("not a number"));
    }
}
