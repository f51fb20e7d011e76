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
//! - The root link (the one link that is no joint's child) is a body welded to the world, or
//!   with [`Root::Free`] a floating base: a free joint named `root_joint` (Pinocchio's name for
//!   a floating base; `root_joint_free` if a URDF joint has that name), MuJoCo's `<freejoint>`,
//!   with the root link's frame at the world origin in the reference configuration.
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
//! # Accepted with a note
//!
//! As Pinocchio and MuJoCo users expect, these load and add one line each to [`Model::notes`]
//! (`line L, column C: <element> joint 'name': ... ignored (why)`):
//! - `<dynamics friction>` (dry friction): not part of τ (Pinocchio keeps it aside too; MuJoCo
//!   would make it `frictionloss`, a constraint). The note carries the value.
//! - `<mimic>`: on a fixed joint it means nothing. On a moving joint the coordinates stay
//!   independent, each joint with its motor: q_follower = multiplier · q_leader + offset is not
//!   enforced. Pinocchio's `buildModel(..., mimic=True)` reduces them to one coordinate; dircol
//!   does not yet.
//! - Inertias that are not those of a body: principal moments negative or violating the
//!   triangle inequality A + B ≥ C, by more than max(1e-9 · trace, 1e-14 kg·m²) (the floor lets
//!   rounding noise such as 4e-18 on a zero inertia pass). On a link welded to a fixed root (the
//!   root itself, and links below it through fixed joints only) the inertia never matters, so it
//!   is ignored; on a moving link it is kept as given, or with [`LoadOptions::balance_inertia`]
//!   repaired as MuJoCo's `balanceinertia` does (every principal moment set to their mean). The
//!   note says what is wrong and by how much.
//!
//! # Refused
//!
//! As [`ModelError::Unsupported`], because ignoring them would change the dynamics: `floating`,
//! `planar` and `spherical` joints, one-sided limits (URDF 1.2), and `quat_xyzw` in a URDF
//! older than 1.1 (urdf-rs would drop it).
//!
//! As [`ModelError::Invalid`]: numbers that are not finite, wrong counts, negative mass, damping
//! or effort, zero axes, `lower > upper`, missing or repeated elements, duplicate names, unknown
//! links, and anything that is not one tree.
//!
//! # Ignored
//!
//! Everything the model is not built from — `<visual>`, `<collision>`, `<material>`,
//! `<texture>`, `<gazebo>`, `<transmission>`, `<calibration>`, `<safety_controller>`, and any
//! other element — is blanked out of the text before urdf-rs reads it (line and column kept), so
//! it never makes the robot fail to load.

use std::collections::HashMap;

use glam::{DMat3, DQuat, DVec3};
use roxmltree::{Document, Node};

use super::inertia::{self, Defect, Tolerance};
use super::urdf_source::{child, for_urdf_rs, invalid, line, Source};
use super::{
    Actuator, Body, Joint, JointKind, LoadOptions, Model, ModelError, Root, Site, Transmission,
};

/// Gravity of a URDF model, which cannot specify one (MuJoCo's default).
pub const GRAVITY: DVec3 = DVec3::new(0.0, 0.0, -9.81);

/// Timestep of a URDF model, which cannot specify one (MuJoCo's default).
pub const TIMESTEP: f64 = 0.002;

/// Slack of the physical-validity test on URDF inertias, which are often printed with few
/// digits or are placeholders.
const INERTIA_TOLERANCE: Tolerance = super::inertia::ROUNDING;

/// Name of the free joint of a floating base ([`Root::Free`]), as Pinocchio names it.
pub const ROOT_JOINT: &str = "root_joint";

/// Parse URDF text into a [`Model`] with the root welded to the world; see the module docs.
pub fn parse(text: &str) -> Result<Model, ModelError> {
    parse_with(text, &LoadOptions::default())
}

/// [`parse`] with options: [`LoadOptions::root`] and [`LoadOptions::balance_inertia`].
pub fn parse_with(text: &str, options: &LoadOptions) -> Result<Model, ModelError> {
    let doc = Document::parse(text).map_err(|e| ModelError::Xml {
        line: e.pos().row,
        column: e.pos().col,
        message: e.to_string(),
    })?;
    let source = Source::check(&doc)?;
    let robot = urdf_rs::read_from_string(&for_urdf_rs(&doc, text))
        .map_err(|e| ModelError::Urdf(e.to_string()))?;
    if robot.links.len() != source.links.len() || robot.joints.len() != source.joints.len() {
        return Err(ModelError::Urdf(format!(
            "urdf-rs read {} links and {} joints where the XML has {} and {}",
            robot.links.len(),
            robot.joints.len(),
            source.links.len(),
            source.joints.len()
        )));
    }
    build(&robot, &source, options)
}

/// Assemble the checked URDF into bodies, joints, actuators and sites.
fn build(
    robot: &urdf_rs::Robot,
    source: &Source,
    options: &LoadOptions,
) -> Result<Model, ModelError> {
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
        fluid: Default::default(),
        notes: Vec::new(),
        sites: Vec::new(),
        actuators: Vec::new(),
    };
    let mut notes = source.notes.clone();
    // Whether each body is welded to the world: the fixed root and links below it through fixed
    // joints only. Their inertias never enter the dynamics.
    let mut welded = Vec::with_capacity(robot.links.len());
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
        match parent {
            Some((_, j)) => {
                if let Some((joint, actuator)) =
                    convert_joint(&robot.joints[j], joint_node(j), body_i, model.joints.len())
                {
                    body.joints.push(model.joints.len());
                    model.joints.push(joint);
                    model.actuators.push(actuator);
                }
            }
            None if options.root == Root::Free => {
                body.joints.push(model.joints.len());
                model.joints.push(free_joint(robot, body_i));
            }
            None => {}
        }
        welded.push(match parent {
            Some((parent_body, _)) => welded[parent_body] && body.joints.is_empty(),
            None => body.joints.is_empty(),
        });
        if let Some(inertia_node) = child(link_node, "inertial").and_then(|n| child(n, "inertia")) {
            let what = format!("<inertia> link '{}'", link.name);
            let note = check_inertia(&mut body, welded[body_i], options, &what);
            notes.extend(note.map(|n| (line(inertia_node), n)));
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
    notes.sort_by_key(|(pos, _)| (pos.line, pos.column));
    model.notes = notes
        .into_iter()
        .map(|(pos, note)| format!("{pos}: {note}"))
        .collect();
    Ok(model)
}

/// The free joint of a floating base on the root body `body`: named [`ROOT_JOINT`], or
/// `root_joint_free` when a URDF joint already has that name.
fn free_joint(robot: &urdf_rs::Robot, body: usize) -> Joint {
    let taken = robot.joints.iter().any(|j| j.name == ROOT_JOINT);
    let name = if taken {
        format!("{ROOT_JOINT}_free")
    } else {
        ROOT_JOINT.to_string()
    };
    Joint::free(name, body)
}

/// The physical-validity test on a link's inertia ([`inertia::defect`]): the note to make when it
/// fails, `None` when it passes. `what` names the element (`<inertia> link 'base'`). A welded
/// body's inertia is ignored; a moving one's kept, or balanced on request.
fn check_inertia(
    body: &mut Body,
    welded: bool,
    options: &LoadOptions,
    what: &str,
) -> Option<String> {
    let principal = inertia::symmetric_eigenvalues(&body.inertia);
    let defect = inertia::defect(principal, INERTIA_TOLERANCE)?;
    let moments = format!(
        "principal moments [{:.3e}, {:.3e}, {:.3e}]",
        principal[0], principal[1], principal[2]
    );
    Some(if welded {
        format!(
            "{what}: inertia ignored (the link is welded to the world and never moves); its \
             {moments} are not a body's: {defect}"
        )
    } else if options.balance_inertia && matches!(defect, Defect::Triangle { .. }) {
        body.inertia = inertia::balanced(principal);
        format!(
            "{what}: {moments} are not a body's: {defect}; balanced to {:.3e} each \
             (balance_inertia, MuJoCo's balanceinertia)",
            body.inertia.x_axis.x
        )
    } else {
        format!("{what}: {moments} are not a body's: {defect}; kept as given")
    })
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
        .and_then(super::urdf_source::parse_numbers::<4>)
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
