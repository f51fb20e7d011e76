//! The XML side of the URDF reader ([`super::urdf`]): every `<link>` and `<joint>` checked
//! with roxmltree, which knows where each element is written, before urdf-rs reads the values;
//! what is accepted but not modelled collected as notes; and the text urdf-rs is given, with
//! everything the model is not built from blanked out.

use roxmltree::{Document, Node};

use super::{ModelError, Pos};

/// The XML of a URDF, checked: the `<link>` and `<joint>` elements in document order, and
/// the notes on what is accepted but not modelled.
pub(super) struct Source<'a, 'input> {
    pub(super) robot: Node<'a, 'input>,
    pub(super) links: Vec<Node<'a, 'input>>,
    pub(super) joints: Vec<Node<'a, 'input>>,
    /// Where and what: `<dynamics> joint 'knee': friction 0.5 ignored (...)`.
    pub(super) notes: Vec<(Pos, String)>,
}

impl<'a, 'input> Source<'a, 'input> {
    /// Check every element the model is built from, so that what urdf-rs reads is what is meant.
    pub(super) fn check(doc: &'a Document<'input>) -> Result<Self, ModelError> {
        let robot = doc.root_element();
        if robot.tag_name().name() != "robot" {
            return Err(invalid(
                robot,
                None,
                "the root element of a URDF must be <robot>",
            ));
        }
        let version = robot
            .attribute("version")
            .and_then(|v| {
                let (major, minor) = v.trim().split_once('.')?;
                Some((major.parse::<u32>().ok()?, minor.parse::<u32>().ok()?))
            })
            .unwrap_or((1, 0));
        let mut source = Source {
            robot,
            links: Vec::new(),
            joints: Vec::new(),
            notes: Vec::new(),
        };
        for node in robot.children().filter(Node::is_element) {
            match node.tag_name().name() {
                "link" => {
                    check_link(node, version)?;
                    source.links.push(node);
                }
                "joint" => {
                    check_joint(node, version, &mut source.notes)?;
                    source.joints.push(node);
                }
                _ => {}
            }
        }
        Ok(source)
    }

    /// The `<link>` or `<joint>` element that urdf-rs read as entry `index` named `name`.
    pub(super) fn find(&self, joints: bool, index: usize, name: &str) -> Node<'a, 'input> {
        let nodes = if joints { &self.joints } else { &self.links };
        nodes
            .get(index)
            .filter(|n| n.attribute("name") == Some(name))
            .or_else(|| nodes.iter().find(|n| n.attribute("name") == Some(name)))
            .copied()
            .unwrap_or(self.robot)
    }
}

fn check_link(link: Node, version: (u32, u32)) -> Result<(), ModelError> {
    let what = format!("link '{}'", required_attribute(link, "name", "link")?);
    at_most_one(link, &["inertial"], &what)?;
    let Some(inertial) = child(link, "inertial") else {
        return Ok(());
    };
    at_most_one(inertial, &["origin", "mass", "inertia"], &what)?;
    if let Some(origin) = child(inertial, "origin") {
        check_origin(origin, version, &what)?;
    }
    let mass = required_child(inertial, "mass", &what)?;
    let [m] = required_numbers::<1>(mass, "value", &what)?;
    if m < 0.0 {
        return Err(invalid(
            mass,
            Some("value"),
            format!("{what}: mass {m} is negative"),
        ));
    }
    // Whether the inertia is physical depends on whether the link moves: `urdf::build` checks.
    let inertia = required_child(inertial, "inertia", &what)?;
    for attribute in ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"] {
        required_numbers::<1>(inertia, attribute, &what)?;
    }
    Ok(())
}

fn check_joint(
    joint: Node,
    version: (u32, u32),
    notes: &mut Vec<(Pos, String)>,
) -> Result<(), ModelError> {
    let name = required_attribute(joint, "name", "joint")?;
    let what = format!("joint '{name}'");
    let kind = required_attribute(joint, "type", &what)?;
    match kind {
        "revolute" | "continuous" | "prismatic" | "fixed" => {}
        "floating" | "planar" | "spherical" => {
            let reason = format!(
                "{what} is {kind}; supported are revolute, continuous, prismatic and fixed"
            );
            return Err(unsupported(joint, Some("type"), reason));
        }
        _ => {
            return Err(invalid(
                joint,
                Some("type"),
                format!(
                    "{what} has unknown type '{kind}' (expected revolute, continuous, \
                     prismatic, fixed, floating, planar or spherical)"
                ),
            ))
        }
    }
    let singles = [
        "origin",
        "parent",
        "child",
        "axis",
        "limit",
        "dynamics",
        "mimic",
        "calibration",
        "safety_controller",
    ];
    at_most_one(joint, &singles, &what)?;
    for end in ["parent", "child"] {
        required_attribute(required_child(joint, end, &what)?, "link", &what)?;
    }
    if let Some(mimic) = child(joint, "mimic") {
        let leader = mimic.attribute("joint").unwrap_or("?");
        let why = if kind == "fixed" {
            "a fixed joint has no coordinate to couple".to_string()
        } else {
            // Pinocchio's `mimic=True` would reduce the coordinates: q = multiplier q_leader +
            // offset. dircol keeps both, each with its motor; a term or pin couples them.
            let multiplier = mimic.attribute("multiplier").unwrap_or("1");
            let offset = mimic.attribute("offset").unwrap_or("0");
            format!(
                "q = {multiplier} q_{leader} + {offset} is not enforced: the two coordinates \
                 stay independent"
            )
        };
        notes.push((
            line(mimic),
            format!("<mimic> {what}: mimic of joint '{leader}' ignored ({why})"),
        ));
    }
    if let Some(origin) = child(joint, "origin") {
        check_origin(origin, version, &what)?;
    }
    // A fixed joint's axis means nothing (urdfdom does not read it): not checked, not passed on.
    if let Some(axis) = child(joint, "axis").filter(|_| kind != "fixed") {
        let xyz = required_numbers::<3>(axis, "xyz", &what)?;
        if kind != "fixed" && xyz.iter().all(|&c| c == 0.0) {
            return Err(invalid(
                axis,
                Some("xyz"),
                format!("{what}: the axis is zero"),
            ));
        }
    }
    if let Some(limit) = child(joint, "limit") {
        let lower = numbers::<1>(limit, "lower", &what)?;
        let upper = numbers::<1>(limit, "upper", &what)?;
        if let (Some([lower]), Some([upper])) = (lower, upper) {
            if lower > upper {
                return Err(invalid(
                    limit,
                    None,
                    format!("{what}: lower limit {lower} exceeds upper limit {upper}"),
                ));
            }
        }
        // Before URDF 1.2 a missing bound is 0 (as urdfdom reads it); from 1.2 it is no bound.
        let bounded = matches!(kind, "revolute" | "prismatic");
        if bounded && version >= (1, 2) && lower.is_some() != upper.is_some() {
            return Err(unsupported(
                limit,
                Some(if lower.is_some() { "upper" } else { "lower" }),
                format!("{what} has a one-sided limit: give both lower and upper, or neither"),
            ));
        }
        for attribute in ["effort", "velocity"] {
            if let Some([value]) = numbers::<1>(limit, attribute, &what)? {
                if value < 0.0 {
                    return Err(invalid(
                        limit,
                        Some(attribute),
                        format!("{what}: {attribute} {value} is negative"),
                    ));
                }
            }
        }
        // urdf-rs requires it (as the URDF specification does), with a message naming no joint.
        required_attribute(limit, "velocity", &what)?;
    }
    if let Some(dynamics) = child(joint, "dynamics") {
        if let Some([damping]) = numbers::<1>(dynamics, "damping", &what)? {
            if damping < 0.0 {
                return Err(invalid(
                    dynamics,
                    Some("damping"),
                    format!("{what}: damping {damping} is negative"),
                ));
            }
        }
        if let Some([friction]) = numbers::<1>(dynamics, "friction", &what)? {
            if friction != 0.0 {
                notes.push((
                    line(dynamics),
                    format!(
                        "<dynamics> {what}: friction {friction} ignored (dry friction is not \
                         part of the smooth dynamics, as in Pinocchio, which keeps it aside)"
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn check_origin(origin: Node, version: (u32, u32), what: &str) -> Result<(), ModelError> {
    numbers::<3>(origin, "xyz", what)?;
    numbers::<3>(origin, "rpy", what)?;
    if let Some(q) = numbers::<4>(origin, "quat_xyzw", what)? {
        if version < (1, 1) {
            return Err(unsupported(
                origin,
                Some("quat_xyzw"),
                format!("{what}: quat_xyzw needs <robot version=\"1.1\"> or later"),
            ));
        }
        if origin.attribute("rpy").is_some() {
            return Err(invalid(
                origin,
                None,
                format!("{what}: give either rpy or quat_xyzw, not both"),
            ));
        }
        if q.iter().all(|&c| c == 0.0) {
            return Err(invalid(
                origin,
                Some("quat_xyzw"),
                format!("{what}: the quaternion is zero"),
            ));
        }
    }
    Ok(())
}

pub(super) fn line(node: Node) -> Pos {
    Pos::of(node)
}

pub(super) fn unsupported(
    node: Node,
    attribute: Option<&str>,
    reason: impl Into<String>,
) -> ModelError {
    super::mjcf_attrs::unsupported(node.tag_name().name(), attribute, line(node), reason)
}

pub(super) fn invalid(
    node: Node,
    attribute: Option<&str>,
    message: impl Into<String>,
) -> ModelError {
    super::mjcf_attrs::invalid(node.tag_name().name(), attribute, line(node), message)
}

pub(super) fn child<'a, 'input>(node: Node<'a, 'input>, name: &str) -> Option<Node<'a, 'input>> {
    node.children()
        .find(|c| c.is_element() && c.tag_name().name() == name)
}

pub(super) fn required_child<'a, 'input>(
    node: Node<'a, 'input>,
    name: &str,
    what: &str,
) -> Result<Node<'a, 'input>, ModelError> {
    child(node, name).ok_or_else(|| invalid(node, None, format!("{what}: missing <{name}>")))
}

pub(super) fn required_attribute<'a>(
    node: Node<'a, '_>,
    attribute: &str,
    what: &str,
) -> Result<&'a str, ModelError> {
    node.attribute(attribute).ok_or_else(|| {
        invalid(
            node,
            Some(attribute),
            format!("{what}: missing attribute '{attribute}'"),
        )
    })
}

pub(super) fn at_most_one(node: Node, names: &[&str], what: &str) -> Result<(), ModelError> {
    for name in names {
        let mut found = node
            .children()
            .filter(|c| c.is_element() && c.tag_name().name() == *name);
        if let (Some(_), Some(second)) = (found.next(), found.next()) {
            return Err(invalid(
                second,
                None,
                format!("{what}: more than one <{name}>"),
            ));
        }
    }
    Ok(())
}

/// Exactly `N` finite numbers separated by whitespace.
pub(super) fn parse_numbers<const N: usize>(text: &str) -> Option<[f64; N]> {
    let mut values = [0.0; N];
    let mut words = text.split_whitespace();
    for value in values.iter_mut() {
        *value = words
            .next()?
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())?;
    }
    words.next().is_none().then_some(values)
}

pub(super) fn numbers<const N: usize>(
    node: Node,
    attribute: &str,
    what: &str,
) -> Result<Option<[f64; N]>, ModelError> {
    let Some(text) = node.attribute(attribute) else {
        return Ok(None);
    };
    parse_numbers::<N>(text).map(Some).ok_or_else(|| {
        let expected = if N == 1 {
            "a finite number".to_string()
        } else {
            format!("{N} finite numbers")
        };
        invalid(
            node,
            Some(attribute),
            format!("{what}: expected {expected}, got '{text}'"),
        )
    })
}

pub(super) fn required_numbers<const N: usize>(
    node: Node,
    attribute: &str,
    what: &str,
) -> Result<[f64; N], ModelError> {
    numbers::<N>(node, attribute, what)?.ok_or_else(|| {
        invalid(
            node,
            Some(attribute),
            format!("{what}: missing attribute '{attribute}'"),
        )
    })
}

/// The elements urdf-rs is given, by parent: the model is built from these alone.
const READ_BY_URDF_RS: [(&str, &[&str]); 4] = [
    ("robot", &["link", "joint"]),
    ("link", &["inertial"]),
    ("inertial", &["origin", "mass", "inertia"]),
    (
        "joint",
        &["origin", "parent", "child", "axis", "limit", "dynamics"],
    ),
];

/// `text` with every element that the model is not built from (`<visual>`, `<collision>`,
/// `<material>`, `<texture>`, `<gazebo>`, `<transmission>`, `<mimic>`, `<calibration>`, ...)
/// blanked out, so that urdf-rs never refuses the robot for one. Blanking keeps every other
/// character at its line and column: newlines stay, every other blanked character becomes one
/// space.
pub(super) fn for_urdf_rs(doc: &Document, text: &str) -> String {
    let mut blank = Vec::new();
    let mut parents = vec![doc.root_element()];
    while let Some(parent) = parents.pop() {
        let kept = READ_BY_URDF_RS
            .iter()
            .find(|(name, _)| *name == parent.tag_name().name())
            .map_or(&[][..], |(_, kept)| *kept);
        let fixed =
            parent.tag_name().name() == "joint" && parent.attribute("type") == Some("fixed");
        for node in parent.children().filter(Node::is_element) {
            let name = node.tag_name().name();
            if kept.contains(&name) && !(fixed && name == "axis") {
                parents.push(node);
            } else {
                blank.push(node.range());
            }
        }
    }
    if blank.is_empty() {
        return text.to_string();
    }
    blank.sort_by_key(|r| r.start);
    let mut out = String::with_capacity(text.len());
    let mut ranges = blank.iter().peekable();
    for (offset, c) in text.char_indices() {
        while ranges.peek().is_some_and(|r| r.end <= offset) {
            ranges.next();
        }
        let blanked = ranges.peek().is_some_and(|r| r.start <= offset);
        out.push(if blanked && c != '\n' && c != '\r' {
            ' '
        } else {
            c
        });
    }
    out
}
