//! Attribute values of MJCF elements: reading them (numbers, keywords, orientations) with an
//! error that names element, attribute and line, and merging them with default classes.

use std::collections::BTreeMap;

use glam::{DQuat, DVec3};
use roxmltree::Node;

use super::orientation::{self, AngleConvention, Orientation};
use super::{ModelError, Pos};

pub(super) type Result<T> = std::result::Result<T, ModelError>;

/// One attribute's text and the line it was written on (in the element or in a default class).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct AttrValue {
    pub(crate) value: String,
    pub(crate) line: Pos,
}

/// Attributes by name.
pub(super) type AttrMap = BTreeMap<String, AttrValue>;

/// The attributes that give a frame's orientation; an element may use at most one.
pub(super) const ORIENTATION: [&str; 5] = ["quat", "axisangle", "xyaxes", "zaxis", "euler"];

/// Where `node` starts.
pub(super) fn line_of(node: Node) -> Pos {
    Pos::of(node)
}

pub(super) fn invalid(
    element: &str,
    attribute: Option<&str>,
    line: Pos,
    message: impl Into<String>,
) -> ModelError {
    ModelError::Invalid {
        element: element.to_string(),
        attribute: attribute.map(str::to_string),
        line,
        message: message.into(),
    }
}

pub(super) fn unsupported(
    element: &str,
    attribute: Option<&str>,
    line: Pos,
    reason: impl Into<String>,
) -> ModelError {
    ModelError::Unsupported {
        element: element.to_string(),
        attribute: attribute.map(str::to_string),
        line,
        reason: reason.into(),
    }
}

/// The child elements of `node` (comments, text and processing instructions skipped).
pub(super) fn elements<'a, 'i>(node: Node<'a, 'i>) -> impl Iterator<Item = Node<'a, 'i>> {
    node.children().filter(Node::is_element)
}

/// The element's tag, refusing namespaced tags (MJCF has none).
pub(super) fn tag<'a>(node: Node<'a, '_>) -> Result<&'a str> {
    let name = node.tag_name();
    match name.namespace() {
        None => Ok(name.name()),
        Some(_) => Err(invalid(name.name(), None, line_of(node), "unknown element")),
    }
}

/// How many numbers an attribute holds.
#[derive(Clone, Copy, Debug)]
pub(super) enum Count {
    Exactly(usize),
    /// Between 1 and this many (MJCF lets `size` and `gear` leave trailing values out).
    UpTo(usize),
}

/// The attributes of one element, after merging in its default class.
#[derive(Clone, Debug)]
pub(super) struct Attrs {
    pub(crate) element: String,
    pub(crate) line: Pos,
    pub(crate) map: AttrMap,
}

impl Attrs {
    /// The element's own attributes; any not in `known` is refused as unknown.
    pub(crate) fn new(node: Node, known: &[&str]) -> Result<Self> {
        let element = tag(node)?.to_string();
        let mut map = AttrMap::new();
        for attr in node.attributes() {
            let line = Pos::in_document(node.document(), attr.range().start);
            if attr.namespace().is_some() || !known.contains(&attr.name()) {
                return Err(invalid(
                    &element,
                    Some(attr.name()),
                    line,
                    "unknown attribute",
                ));
            }
            let value = AttrValue {
                value: attr.value().to_string(),
                line,
            };
            map.insert(attr.name().to_string(), value);
        }
        Ok(Attrs {
            element,
            line: line_of(node),
            map,
        })
    }

    /// Fill in what the element leaves out from its class. An orientation of the element's own
    /// replaces the class's, whichever form each uses (as in MuJoCo's `ReadAlternative`).
    pub(crate) fn with_defaults(mut self, class: &AttrMap) -> Self {
        let own_orientation = ORIENTATION.iter().any(|k| self.map.contains_key(*k));
        for (name, value) in class {
            if own_orientation && ORIENTATION.contains(&name.as_str()) {
                continue;
            }
            self.map
                .entry(name.clone())
                .or_insert_with(|| value.clone());
        }
        self
    }

    pub(crate) fn has(&self, name: &str) -> bool {
        self.map.contains_key(name)
    }

    pub(crate) fn str(&self, name: &str) -> Option<&str> {
        self.map.get(name).map(|v| v.value.as_str())
    }

    fn line_for(&self, name: &str) -> Pos {
        self.map.get(name).map_or(self.line, |v| v.line)
    }

    /// A bad value of attribute `name` (or of the element, for `None`).
    pub(crate) fn invalid(&self, name: Option<&str>, message: impl Into<String>) -> ModelError {
        let line = name.map_or(self.line, |n| self.line_for(n));
        invalid(&self.element, name, line, message)
    }

    /// A construct outside the supported subset.
    pub(crate) fn unsupported(&self, name: Option<&str>, reason: impl Into<String>) -> ModelError {
        let line = name.map_or(self.line, |n| self.line_for(n));
        unsupported(&self.element, name, line, reason)
    }

    /// The numbers of attribute `name`, all finite, as many as `count` allows.
    pub(crate) fn floats(&self, name: &str, count: Count) -> Result<Option<Vec<f64>>> {
        let Some(text) = self.str(name) else {
            return Ok(None);
        };
        let mut values = Vec::new();
        for word in text.split_ascii_whitespace() {
            let value: f64 = word
                .parse()
                .map_err(|_| self.invalid(Some(name), format!("'{word}' is not a number")))?;
            if !value.is_finite() {
                return Err(self.invalid(Some(name), format!("'{word}' is not finite")));
            }
            values.push(value);
        }
        let fits = match count {
            Count::Exactly(n) => values.len() == n,
            Count::UpTo(n) => (1..=n).contains(&values.len()),
        };
        if !fits {
            let expected = match count {
                Count::Exactly(n) => format!("{n}"),
                Count::UpTo(n) => format!("1 to {n}"),
            };
            let message = format!("expected {expected} numbers, found {}", values.len());
            return Err(self.invalid(Some(name), message));
        }
        Ok(Some(values))
    }

    pub(crate) fn array<const N: usize>(&self, name: &str) -> Result<Option<[f64; N]>> {
        Ok(self
            .floats(name, Count::Exactly(N))?
            .map(|v| std::array::from_fn(|i| v[i])))
    }

    pub(crate) fn f64(&self, name: &str) -> Result<Option<f64>> {
        Ok(self.array::<1>(name)?.map(|[x]| x))
    }

    pub(crate) fn f64_or(&self, name: &str, default: f64) -> Result<f64> {
        Ok(self.f64(name)?.unwrap_or(default))
    }

    /// A number that must not be negative (damping, armature, mass, ...).
    pub(crate) fn non_negative_or(&self, name: &str, default: f64) -> Result<f64> {
        let value = self.f64_or(name, default)?;
        if value < 0.0 {
            return Err(self.invalid(Some(name), "must not be negative"));
        }
        Ok(value)
    }

    pub(crate) fn vec3_or(&self, name: &str, default: DVec3) -> Result<DVec3> {
        Ok(self.array::<3>(name)?.map_or(default, DVec3::from_array))
    }

    pub(crate) fn int(&self, name: &str) -> Result<Option<i64>> {
        let Some(text) = self.str(name) else {
            return Ok(None);
        };
        text.trim()
            .parse()
            .map(Some)
            .map_err(|_| self.invalid(Some(name), format!("'{text}' is not an integer")))
    }

    /// One of the keywords in `allowed`.
    pub(crate) fn keyword(
        &self,
        name: &str,
        allowed: &[&'static str],
    ) -> Result<Option<&'static str>> {
        let Some(text) = self.str(name) else {
            return Ok(None);
        };
        match allowed.iter().find(|k| **k == text.trim()) {
            Some(k) => Ok(Some(*k)),
            None => Err(self.invalid(
                Some(name),
                format!("'{text}' is not one of: {}", allowed.join(", ")),
            )),
        }
    }

    pub(crate) fn bool(&self, name: &str) -> Result<Option<bool>> {
        Ok(self.keyword(name, &["false", "true"])?.map(|k| k == "true"))
    }

    /// Refuse attribute `name` unless it is absent or all its numbers are zero.
    pub(crate) fn refuse_nonzero(&self, name: &str, reason: &str) -> Result<()> {
        match self.floats(name, Count::UpTo(64))? {
            Some(values) if values.iter().any(|v| *v != 0.0) => {
                Err(self.unsupported(Some(name), reason))
            }
            _ => Ok(()),
        }
    }

    /// Refuse a boolean attribute `name` when it is true.
    pub(crate) fn refuse_true(&self, name: &str, reason: &str) -> Result<()> {
        match self.bool(name)? {
            Some(true) => Err(self.unsupported(Some(name), reason)),
            _ => Ok(()),
        }
    }

    /// The frame orientation, if the element gives one (at most one of [`ORIENTATION`]).
    pub(crate) fn orientation(&self, convention: AngleConvention) -> Result<Option<DQuat>> {
        let given: Vec<&str> = ORIENTATION.into_iter().filter(|k| self.has(k)).collect();
        let name = match given.as_slice() {
            [] => return Ok(None),
            [name] => *name,
            [_, second, ..] => {
                return Err(self.invalid(
                    Some(second),
                    format!(
                        "multiple orientation specifiers are not allowed ({})",
                        given.join(", ")
                    ),
                ))
            }
        };
        let form = match name {
            "quat" => self.array(name)?.map(Orientation::Quat),
            "axisangle" => self.array(name)?.map(Orientation::AxisAngle),
            "xyaxes" => self.array(name)?.map(Orientation::XyAxes),
            "zaxis" => self.array(name)?.map(Orientation::ZAxis),
            _ => self.array(name)?.map(Orientation::Euler),
        };
        let Some(form) = form else {
            return Ok(None);
        };
        orientation::resolve(form, convention)
            .map(Some)
            .map_err(|why| self.invalid(Some(name), why))
    }

    /// Whether a `limited`-style attribute switches limits on, and the range they hold.
    ///
    /// MuJoCo: "true" limits, "false" does not, "auto" (the default) limits when `autolimits`
    /// is on and a range is given; "auto" with a range but without `autolimits` is an error.
    /// A limited range must be increasing. (MuJoCo quietly leaves an "auto" joint with a
    /// decreasing range unlimited; that is refused here as almost certainly a mistake.)
    pub(crate) fn limits(
        &self,
        limited: &str,
        range: &str,
        autolimits: bool,
    ) -> Result<Option<[f64; 2]>> {
        let given = self.array::<2>(range)?;
        let keyword = self.keyword(limited, &["false", "true", "auto"])?;
        let on = match keyword.unwrap_or("auto") {
            "true" => true,
            "false" => false,
            _ => match given {
                Some(r) if r != [0.0, 0.0] && !autolimits => {
                    return Err(self.invalid(
                        Some(range),
                        format!(
                            "'{range}' without '{limited}': set the compiler's autolimits=\"true\" \
                             or give '{limited}' explicitly"
                        ),
                    ))
                }
                Some(r) => r != [0.0, 0.0],
                None => false,
            },
        };
        if !on {
            return Ok(None);
        }
        let r = given.unwrap_or([0.0, 0.0]);
        if r[0] >= r[1] {
            let message = format!("{range}[0] must be smaller than {range}[1] when limited");
            return Err(self.invalid(Some(if given.is_some() { range } else { limited }), message));
        }
        Ok(Some(r))
    }
}

/// What the loader accepts but does not model, for [`super::Model::notes`]: one entry per kind
/// of thing (`key`), at its first occurrence, counting the others.
#[derive(Debug, Default)]
pub(super) struct Notes {
    entries: std::cell::RefCell<Vec<Note>>,
}

#[derive(Debug)]
struct Note {
    key: String,
    line: Pos,
    text: String,
    more: usize,
}

impl Notes {
    /// Note `text` (`<element> 'name': what ignored (why)`) about the element at `line`, unless a
    /// note of the same `key` exists: then count it there.
    pub(crate) fn add(&self, key: &str, line: Pos, text: impl Into<String>) {
        let mut entries = self.entries.borrow_mut();
        match entries.iter_mut().find(|n| n.key == key) {
            Some(note) => note.more += 1,
            None => entries.push(Note {
                key: key.to_string(),
                line,
                text: text.into(),
                more: 0,
            }),
        }
    }

    /// The notes as lines, `describe` turning a position into `line L, column C` (with the
    /// file, for an included one).
    pub(crate) fn finish(self, describe: impl Fn(Pos) -> String) -> Vec<String> {
        self.entries
            .into_inner()
            .into_iter()
            .map(|n| {
                let more = match n.more {
                    0 => String::new(),
                    1 => " (and 1 more like it)".to_string(),
                    k => format!(" (and {k} more like it)"),
                };
                format!("{}: {}{more}", describe(n.line), n.text)
            })
            .collect()
    }
}
