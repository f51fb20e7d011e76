//! URDF loader: a `<robot>` description into a [`Model`].
//!
//! The values are read by [`urdf_rs`]. The text is also read with roxmltree first, for what
//! urdf-rs cannot do: give every error a line number and the name of its link or joint (urdf-rs
//! says only "missing field `parent`"); check numbers strictly (urdf-rs drops words that are not
//! numbers from vectors, so `xyz="1 abc 2 3"` would read as (1, 2, 3)); and read `quat_xyzw`
//! exactly (urdf-rs turns it into roll-pitch-yaw, which is off by up to ~5 mrad near pitch ±90°).
//!
//! # Mapping
//!
//! As MuJoCo imports a URDF:
//! - The root link (the one link that is no joint's child) is a body welded to the world.
//!   Gravity is (0, 0, −9.81) m/s² and the timestep MuJoCo's default 0.002 s ([`GRAVITY`],
//!   [`TIMESTEP`]); URDF has neither.
//! - Every other link is a body whose frame, relative to its parent link, is the joint's
//!   `<origin xyz rpy>`, with `rpy` fixed-axis roll-pitch-yaw: R = Rz(yaw)·Ry(pitch)·Rx(roll).
//! - `revolute` and `continuous` joints are hinges, `prismatic` joints slides, with the joint's
//!   (normalized) `<axis>` in the child frame and the anchor at the child frame's origin. `fixed`
//!   joints weld the child to the parent: a body with no joint, which is dynamically the same as
//!   merging its inertia into the parent.
//! - `<inertial>` gives the mass, the centre of mass (its `origin xyz`) and the inertia about the
//!   centre of mass, given in the inertial frame and rotated here into the link frame (R I Rᵀ).
//!   A link without `<inertial>` has no mass.
//! - `<limit lower upper>` is the range of revolute and prismatic joints; continuous joints, and
//!   revolute or prismatic joints without `<limit>`, are unlimited. Before URDF 1.2 a missing
//!   `lower` or `upper` is 0 (as urdfdom reads it). `<dynamics damping>` is viscous damping.
//! - Bodies are ordered depth-first from the root, children in document order, as the same tree
//!   written in MJCF would be; each joint follows its body.
//!
//! Not as MuJoCo, which creates no actuators or sites from a URDF:
//! - **Actuators**: every revolute, continuous and prismatic joint gets a motor named after the
//!   joint, gear 1, with control range ±`effort` when `<limit effort>` is positive and unlimited
//!   otherwise: URDF users expect every joint to be driven. To model a passive joint, remove its
//!   motor from the model. `<transmission>` elements are ignored.
//! - **Sites**: every leaf link (a link with no child joint) gets a site at its frame origin,
//!   named after the link, as a handle for end-effector terms.
//!
//! # Refused
//!
//! As [`ModelError::Unsupported`], because ignoring them would change the dynamics: `floating`,
//! `planar` and `spherical` joints, `<mimic>`, non-zero `<dynamics friction>`, one-sided limits
//! (URDF 1.2), and `quat_xyzw` in a URDF older than 1.1 (urdf-rs would drop it).
//!
//! As [`ModelError::Invalid`]: numbers that are not finite, wrong counts, negative mass, damping
//! or effort, inertias that violate the triangle inequality, zero axes, `lower > upper`, missing
//! or repeated elements, duplicate names, unknown links, and anything that is not one tree.
//!
//! Visuals, collisions, materials, calibration and safety controllers are ignored; urdf-rs still
//! reads them, and a malformed one gives [`ModelError::Urdf`].

use std::collections::HashMap;

use glam::{DMat3, DQuat, DVec3};
use roxmltree::{Document, Node};

use super::{Actuator, Body, Joint, JointKind, Model, ModelError, Site, Transmission};

/// Gravity of a URDF model, which cannot specify one (MuJoCo's default).
pub const GRAVITY: DVec3 = DVec3::new(0.0, 0.0, -9.81);

/// Timestep of a URDF model, which cannot specify one (MuJoCo's default).
pub const TIMESTEP: f64 = 0.002;

/// Parse URDF text into a [`Model`]; see the module docs for the mapping.
pub fn parse(text: &str) -> Result<Model, ModelError> {
    let doc = Document::parse(text).map_err(|e| ModelError::Xml {
        line: e.pos().row,
        column: e.pos().col,
        message: e.to_string(),
    })?;
    let source = Source::check(&doc)?;
    let robot = urdf_rs::read_from_string(text).map_err(|e| ModelError::Urdf(e.to_string()))?;
    if robot.links.len() != source.links.len() || robot.joints.len() != source.joints.len() {
        return Err(ModelError::Urdf(format!(
            "urdf-rs read {} links and {} joints where the XML has {} and {}",
            robot.links.len(),
            robot.joints.len(),
            source.links.len(),
            source.joints.len()
        )));
    }
    build(&robot, &source)
}

/// The XML of a URDF, checked: the `<link>` and `<joint>` elements in document order.
struct Source<'a, 'input> {
    robot: Node<'a, 'input>,
    links: Vec<Node<'a, 'input>>,
    joints: Vec<Node<'a, 'input>>,
}

impl<'a, 'input> Source<'a, 'input> {
    /// Check every element the model is built from, so that what urdf-rs reads is what is meant.
    fn check(doc: &'a Document<'input>) -> Result<Self, ModelError> {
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
        };
        for node in robot.children().filter(Node::is_element) {
            match node.tag_name().name() {
                "link" => {
                    check_link(node, version)?;
                    source.links.push(node);
                }
                "joint" => {
                    check_joint(node, version)?;
                    source.joints.push(node);
                }
                _ => {}
            }
        }
        Ok(source)
    }

    /// The `<link>` or `<joint>` element that urdf-rs read as entry `index` named `name`.
    fn find(&self, joints: bool, index: usize, name: &str) -> Node<'a, 'input> {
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
    let inertia = required_child(inertial, "inertia", &what)?;
    let mut i = [0.0; 6];
    for (value, attribute) in i.iter_mut().zip(["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]) {
        [*value] = required_numbers::<1>(inertia, attribute, &what)?;
    }
    if !is_physical_inertia(&i) {
        return Err(invalid(
            inertia,
            None,
            format!(
                "{what}: inertia {i:?} is not that of a body: its principal moments must be \
                 non-negative and satisfy the triangle inequality"
            ),
        ));
    }
    Ok(())
}

fn check_joint(joint: Node, version: (u32, u32)) -> Result<(), ModelError> {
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
        return Err(unsupported(
            mimic,
            None,
            format!(
                "{what} mimics joint '{}': coupled joints would change the dynamics",
                mimic.attribute("joint").unwrap_or("?")
            ),
        ));
    }
    if let Some(origin) = child(joint, "origin") {
        check_origin(origin, version, &what)?;
    }
    if let Some(axis) = child(joint, "axis") {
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
                return Err(unsupported(
                    dynamics,
                    Some("friction"),
                    format!(
                        "{what} has friction {friction}: dry friction would change the dynamics"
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

/// Whether the symmetric matrix (ixx ixy ixz iyy iyz izz) is the inertia of some mass
/// distribution: I = tr(S) E − S for a positive semi-definite second moment S = ∫ r rᵀ dm. So
/// S = tr(I)/2 E − I must be positive semi-definite, which holds exactly when the principal
/// moments are non-negative and satisfy the triangle inequality (Traversaro et al., "Identification
/// of fully physical consistent inertial parameters", IROS 2016).
fn is_physical_inertia(&[ixx, ixy, ixz, iyy, iyz, izz]: &[f64; 6]) -> bool {
    let half_trace = 0.5 * (ixx + iyy + izz);
    let (sxx, syy, szz) = (half_trace - ixx, half_trace - iyy, half_trace - izz);
    let (sxy, sxz, syz) = (-ixy, -ixz, -iyz);
    // S is PSD iff all its principal minors are non-negative; allow rounding relative to the scale.
    let scale = half_trace.abs();
    let tol = 1e-9;
    let minors1 = [sxx, syy, szz];
    let minors2 = [
        sxx * syy - sxy * sxy,
        sxx * szz - sxz * sxz,
        syy * szz - syz * syz,
    ];
    let det = sxx * (syy * szz - syz * syz) - sxy * (sxy * szz - syz * sxz)
        + sxz * (sxy * syz - syy * sxz);
    minors1.iter().all(|&m| m >= -tol * scale)
        && minors2.iter().all(|&m| m >= -tol * scale * scale)
        && det >= -tol * scale * scale * scale
}

/// Assemble the checked URDF into bodies, joints, actuators and sites.
fn build(robot: &urdf_rs::Robot, source: &Source) -> Result<Model, ModelError> {
    let link_line = |i: usize| line(source.find(false, i, &robot.links[i].name));
    let joint_node = |j: usize| source.find(true, j, &robot.joints[j].name);

    let mut link_index = HashMap::new();
    for (i, link) in robot.links.iter().enumerate() {
        if let Some(first) = link_index.insert(link.name.as_str(), i) {
            return Err(invalid(
                source.find(false, i, &link.name),
                Some("name"),
                format!(
                    "link '{}' is defined twice (first at {})",
                    link.name,
                    link_line(first)
                ),
            ));
        }
    }
    let mut joint_index = HashMap::new();
    for (j, joint) in robot.joints.iter().enumerate() {
        if let Some(first) = joint_index.insert(joint.name.as_str(), j) {
            return Err(invalid(
                joint_node(j),
                Some("name"),
                format!(
                    "joint '{}' is defined twice (first at {})",
                    joint.name,
                    line(joint_node(first))
                ),
            ));
        }
    }
    if robot.links.is_empty() {
        return Err(invalid(source.robot, None, "the robot has no <link>"));
    }

    // The tree: each link's parent joint and each link's child joints, in document order.
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut child_joints: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    let mut child_link = Vec::with_capacity(robot.joints.len());
    for (j, joint) in robot.joints.iter().enumerate() {
        let end = |element: &str, name: &str| {
            link_index.get(name).copied().ok_or_else(|| {
                let node = child(joint_node(j), element).unwrap_or(joint_node(j));
                invalid(
                    node,
                    Some("link"),
                    format!("joint '{}': unknown {element} link '{name}'", joint.name),
                )
            })
        };
        let parent = end("parent", &joint.parent.link)?;
        let child_index = end("child", &joint.child.link)?;
        if parent == child_index {
            return Err(invalid(
                joint_node(j),
                None,
                format!(
                    "joint '{}' connects link '{}' to itself",
                    joint.name, joint.parent.link
                ),
            ));
        }
        if let Some(other) = parent_joint[child_index] {
            let node = child(joint_node(j), "child").unwrap_or(joint_node(j));
            return Err(invalid(
                node,
                Some("link"),
                format!(
                    "link '{}' is the child of both joint '{}' (line {}) and joint '{}': \
                     a URDF must be a tree",
                    joint.child.link,
                    robot.joints[other].name,
                    line(joint_node(other)),
                    joint.name
                ),
            ));
        }
        parent_joint[child_index] = Some(j);
        child_joints[parent].push(j);
        child_link.push(child_index);
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&i| parent_joint[i].is_none())
        .collect();
    let root = match roots[..] {
        [root] => root,
        [] => {
            return Err(invalid(
                source.robot,
                None,
                "no root link: every link is some joint's child, so the joints form a cycle",
            ))
        }
        [first, second, ..] => {
            return Err(invalid(
                source.find(false, second, &robot.links[second].name),
                None,
                format!(
                    "links '{}' (line {}) and '{}' are both no joint's child: a URDF must \
                     have exactly one root link ({} found)",
                    robot.links[first].name,
                    link_line(first),
                    robot.links[second].name,
                    roots.len()
                ),
            ))
        }
    };

    // Depth-first from the root, so that parents come first and subtrees stay together.
    let mut model = Model {
        name: robot.name.clone(),
        timestep: TIMESTEP,
        gravity: GRAVITY,
        bodies: Vec::with_capacity(robot.links.len()),
        joints: Vec::new(),
        tendons: Vec::new(),
        notes: Vec::new(),
        sites: Vec::new(),
        actuators: Vec::new(),
    };
    let mut reached = vec![false; robot.links.len()];
    let mut stack: Vec<(usize, Option<(usize, usize)>)> = vec![(root, None)];
    while let Some((link_i, parent)) = stack.pop() {
        reached[link_i] = true;
        let link = &robot.links[link_i];
        let link_node = source.find(false, link_i, &link.name);
        let body_i = model.bodies.len();
        let (pos, quat) = match parent {
            Some((_, j)) => pose(&robot.joints[j].origin, child(joint_node(j), "origin")),
            None => (DVec3::ZERO, DQuat::IDENTITY),
        };
        let inertial_origin = child(link_node, "inertial").and_then(|n| child(n, "origin"));
        let (com, inertial_quat) = pose(&link.inertial.origin, inertial_origin);
        let rotation = DMat3::from_quat(inertial_quat);
        let i = &link.inertial.inertia;
        let inertia_local = DMat3::from_cols_array(&[
            i.ixx, i.ixy, i.ixz, //
            i.ixy, i.iyy, i.iyz, //
            i.ixz, i.iyz, i.izz,
        ]);
        let mut body = Body {
            name: link.name.clone(),
            parent: parent.map(|(b, _)| b),
            pos,
            quat,
            mass: link.inertial.mass.value,
            com,
            inertia: rotation * inertia_local * rotation.transpose(),
            joints: Vec::new(),
        };
        if let Some((_, j)) = parent {
            if let Some((joint, actuator)) =
                convert_joint(&robot.joints[j], joint_node(j), body_i, model.joints.len())
            {
                body.joints.push(model.joints.len());
                model.joints.push(joint);
                model.actuators.push(actuator);
            }
        }
        model.bodies.push(body);
        if child_joints[link_i].is_empty() {
            model.sites.push(Site {
                name: link.name.clone(),
                body: Some(body_i),
                pos: DVec3::ZERO,
                quat: DQuat::IDENTITY,
            });
        }
        for &j in child_joints[link_i].iter().rev() {
            stack.push((child_link[j], Some((body_i, j))));
        }
    }
    if let Some(lost) = reached.iter().position(|&r| !r) {
        return Err(invalid(
            source.find(false, lost, &robot.links[lost].name),
            None,
            format!(
                "link '{}' is not connected to the root link '{}': \
                 the joints above it form a cycle",
                robot.links[lost].name, robot.links[root].name
            ),
        ));
    }
    Ok(model)
}

/// The degree of freedom and motor of a checked URDF joint, `None` for a fixed joint.
fn convert_joint(
    joint: &urdf_rs::Joint,
    node: Node,
    body: usize,
    index: usize,
) -> Option<(Joint, Actuator)> {
    let kind = match joint.joint_type {
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointKind::Hinge,
        urdf_rs::JointType::Prismatic => JointKind::Slide,
        // Floating, planar and spherical joints were refused by `check_joint`.
        _ => return None,
    };
    // Without a <limit> element urdf-rs reports lower = upper = 0, which is no limit at all.
    let limit = child(node, "limit").map(|_| &joint.limit);
    let range = match limit {
        Some(l)
            if joint.joint_type != urdf_rs::JointType::Continuous
                && l.lower.is_finite()
                && l.upper.is_finite() =>
        {
            Some([l.lower, l.upper])
        }
        _ => None,
    };
    let ctrlrange = limit
        .filter(|l| l.effort > 0.0 && l.effort.is_finite())
        .map(|l| [-l.effort, l.effort]);
    let dof = Joint {
        name: joint.name.clone(),
        kind,
        body,
        axis: DVec3::from(unit(joint.axis.xyz.0)),
        pos: DVec3::ZERO,
        reference: 0.0,
        armature: 0.0,
        damping: joint.dynamics.as_ref().map_or(0.0, |d| d.damping),
        stiffness: 0.0,
        springref: 0.0,
        range,
    };
    let motor = Actuator::motor(
        joint.name.clone(),
        Transmission::Joint(index),
        1.0,
        ctrlrange,
    );
    Some((dof, motor))
}

/// Position and orientation of a URDF `<origin>`; `quat_xyzw`, when given, is read from the XML
/// itself rather than from urdf-rs's roll-pitch-yaw, which is inexact near pitch = ±90°.
fn pose(origin: &urdf_rs::Pose, node: Option<Node>) -> (DVec3, DQuat) {
    let quat = match node
        .and_then(|n| n.attribute("quat_xyzw"))
        .and_then(parse_numbers::<4>)
    {
        Some(xyzw) => DQuat::from_vec4(unit(xyzw).into()),
        None => rpy_to_quat(origin.rpy.0),
    };
    (DVec3::from(origin.xyz.0), quat)
}

/// Fixed-axis roll, pitch, yaw (the URDF convention) as a quaternion:
/// R = Rz(yaw)·Ry(pitch)·Rx(roll).
pub fn rpy_to_quat([roll, pitch, yaw]: [f64; 3]) -> DQuat {
    DQuat::from_rotation_z(yaw) * DQuat::from_rotation_y(pitch) * DQuat::from_rotation_x(roll)
}

/// `v / |v|` for a non-zero `v`, scaled first so that neither 1e-200 nor 1e200 under- or
/// overflows.
fn unit<const N: usize>(v: [f64; N]) -> [f64; N] {
    let largest = v.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    let scaled = v.map(|c| c / largest);
    let norm = scaled.iter().map(|c| c * c).sum::<f64>().sqrt();
    scaled.map(|c| c / norm)
}

fn line(node: Node) -> super::Pos {
    super::Pos::of(node)
}

fn unsupported(node: Node, attribute: Option<&str>, reason: impl Into<String>) -> ModelError {
    super::mjcf_attrs::unsupported(node.tag_name().name(), attribute, line(node), reason)
}

fn invalid(node: Node, attribute: Option<&str>, message: impl Into<String>) -> ModelError {
    super::mjcf_attrs::invalid(node.tag_name().name(), attribute, line(node), message)
}

fn child<'a, 'input>(node: Node<'a, 'input>, name: &str) -> Option<Node<'a, 'input>> {
    node.children()
        .find(|c| c.is_element() && c.tag_name().name() == name)
}

fn required_child<'a, 'input>(
    node: Node<'a, 'input>,
    name: &str,
    what: &str,
) -> Result<Node<'a, 'input>, ModelError> {
    child(node, name).ok_or_else(|| invalid(node, None, format!("{what}: missing <{name}>")))
}

fn required_attribute<'a>(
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

fn at_most_one(node: Node, names: &[&str], what: &str) -> Result<(), ModelError> {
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
fn parse_numbers<const N: usize>(text: &str) -> Option<[f64; N]> {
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

fn numbers<const N: usize>(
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

fn required_numbers<const N: usize>(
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
