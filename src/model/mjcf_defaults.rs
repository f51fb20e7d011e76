//! MJCF default classes (`<default>`), MuJoCo's cascading attribute defaults.
//!
//! The top-level `<default>` is class "main"; a nested `<default class="X">` starts from a copy
//! of its parent and overrides what it sets. As in MuJoCo's reader, a class's own elements are
//! read before its nested classes, so a nested class sees all of its parent whatever the order
//! in the file.

use std::collections::HashMap;

use roxmltree::Node;

use super::mjcf_actuator::{self, ActuatorSpec};
use super::mjcf_attrs::{
    elements, invalid, line_of, tag, unsupported, AttrMap, Attrs, Result, ORIENTATION,
};
use super::mjcf_schema as schema;

/// Nesting limit for `<default>` (and bodies): deep enough for any real model, shallow enough
/// that malformed input cannot exhaust the stack.
pub(super) const MAX_DEPTH: usize = 200;

/// The attribute defaults one class gives each kind of element.
#[derive(Clone, Debug, Default)]
pub(super) struct Class {
    pub(crate) joint: AttrMap,
    pub(crate) geom: AttrMap,
    pub(crate) site: AttrMap,
    pub(crate) tendon: AttrMap,
    /// Shared by all actuator kinds, as in MuJoCo.
    pub(crate) actuator: ActuatorSpec,
}

/// All default classes by name; "main" always exists.
#[derive(Clone, Debug)]
pub(super) struct Defaults {
    classes: HashMap<String, Class>,
}

impl Default for Defaults {
    fn default() -> Self {
        let classes = HashMap::from([("main".to_string(), Class::default())]);
        Defaults { classes }
    }
}

impl Defaults {
    /// The class called `name`, or an error naming it (for the element at `line`).
    pub(crate) fn class(
        &self,
        name: &str,
        element: &str,
        attribute: &str,
        line: super::Pos,
    ) -> Result<&Class> {
        self.classes.get(name).ok_or_else(|| {
            invalid(
                element,
                Some(attribute),
                line,
                format!("unknown default class '{name}'"),
            )
        })
    }

    /// Read a top-level `<default>` into class "main" and its nested classes.
    pub(crate) fn read_top_level(&mut self, node: Node) -> Result<()> {
        let attrs = Attrs::new(node, &["class"])?;
        if let Some(name) = attrs.str("class") {
            if name != "main" {
                return Err(attrs.invalid(
                    Some("class"),
                    "the top-level default class is 'main' and cannot be renamed",
                ));
            }
        }
        let mut main = self.classes["main"].clone();
        read_elements(node, &mut main)?;
        self.classes.insert("main".to_string(), main.clone());
        self.read_nested(node, &main, 1)
    }

    fn read_nested(&mut self, node: Node, parent: &Class, depth: usize) -> Result<()> {
        for child in elements(node).filter(|c| c.tag_name().name() == "default") {
            if depth >= MAX_DEPTH {
                return Err(invalid(
                    "default",
                    None,
                    line_of(child),
                    "defaults nested too deeply",
                ));
            }
            let attrs = Attrs::new(child, &["class"])?;
            let name = match attrs.str("class") {
                Some(name) if !name.is_empty() => name.to_string(),
                _ => {
                    return Err(attrs.invalid(Some("class"), "a nested default needs a class name"))
                }
            };
            if self.classes.contains_key(&name) {
                let message = format!("repeated default class name '{name}'");
                return Err(attrs.invalid(Some("class"), message));
            }
            let mut class = parent.clone();
            read_elements(child, &mut class)?;
            self.classes.insert(name, class.clone());
            self.read_nested(child, &class, depth + 1)?;
        }
        Ok(())
    }
}

/// Read the non-`<default>` children of one `<default>` into `class`.
fn read_elements(node: Node, class: &mut Class) -> Result<()> {
    let mut seen: Vec<&str> = Vec::new();
    for child in elements(node) {
        let name = tag(child)?;
        let line = line_of(child);
        if name == "default" {
            continue;
        }
        if seen.contains(&name) {
            let message = format!("a default class may hold only one <{name}>");
            return Err(invalid(name, None, line, message));
        }
        if mjcf_actuator::is_supported(name) {
            seen.push(name);
            let attrs = Attrs::new(child, &mjcf_actuator::known_attributes(name, true))?;
            class.actuator.apply(name, &attrs)?;
            continue;
        }
        let (target, known) = match name {
            "joint" => (&mut class.joint, schema::JOINT_DEFAULT),
            "geom" => (&mut class.geom, schema::GEOM_DEFAULT),
            "site" => (&mut class.site, schema::SITE_DEFAULT),
            "tendon" => (&mut class.tendon, schema::TENDON_DEFAULT),
            // Defaults for assets, cameras, lights, contact pairs, equalities: nothing a Model
            // holds.
            "mesh" | "material" | "camera" | "light" | "pair" | "equality" | "flex" => continue,
            other => {
                return Err(match schema::refusal(other) {
                    Some(reason) => unsupported(other, None, line, reason),
                    None => invalid(other, None, line, "unknown element in <default>"),
                })
            }
        };
        seen.push(name);
        let attrs = Attrs::new(child, known)?;
        // An orientation of this class replaces its parent's, whichever form each uses.
        if ORIENTATION.iter().any(|k| attrs.has(k)) {
            target.retain(|key, _| !ORIENTATION.contains(&key.as_str()));
        }
        for (key, value) in attrs.map {
            target.insert(key, value);
        }
    }
    Ok(())
}
