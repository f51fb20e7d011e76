//! The URDF loader against models derived by hand, frames against rotation matrices built
//! independently here, error messages, a mutation test, and inverse dynamics against MJCF.

use std::path::PathBuf;

use dircol::model::{self, urdf, JointKind, Model, ModelError};
use glam::{DMat3, DQuat, DVec3};
use proptest::prelude::*;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/urdf")
        .join(name)
}

fn load(name: &str) -> Model {
    model::load(data(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn assert_vec(actual: DVec3, expected: [f64; 3], tol: f64, what: &str) {
    let expected = DVec3::from(expected);
    assert!(
        (actual - expected).abs().max_element() <= tol,
        "{what}: {actual} != {expected}"
    );
}

/// `rows` is row-major, as matrices are written on paper.
fn assert_mat(actual: DMat3, rows: [[f64; 3]; 3], tol: f64, what: &str) {
    for (r, row) in rows.iter().enumerate() {
        for (c, &expected) in row.iter().enumerate() {
            let value = actual.col(c)[r];
            assert!(
                (value - expected).abs() <= tol,
                "{what}[{r}][{c}]: {value} != {expected}\n{actual}"
            );
        }
    }
}

fn matmul(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut out = [[0.0; 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, value) in row.iter_mut().enumerate() {
            *value = (0..3).map(|k| a[r][k] * b[k][c]).sum();
        }
    }
    out
}

fn transpose(a: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut out = [[0.0; 3]; 3];
    for (r, row) in a.iter().enumerate() {
        for (c, &value) in row.iter().enumerate() {
            out[c][r] = value;
        }
    }
    out
}

/// R = Rz(yaw) Ry(pitch) Rx(roll), from the elementary rotations written out.
fn rpy_matrix(roll: f64, pitch: f64, yaw: f64) -> [[f64; 3]; 3] {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    let rx = [[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]];
    let ry = [[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]];
    let rz = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]];
    matmul(rz, matmul(ry, rx))
}

fn robot(body: &str) -> String {
    format!("<robot name=\"test\">\n{body}\n</robot>\n")
}

fn joint(name: &str, kind: &str, parent: &str, child: &str, extra: &str) -> String {
    let ends = format!(r#"<parent link="{parent}"/><child link="{child}"/>"#);
    format!(r#"<joint name="{name}" type="{kind}">{ends}{extra}</joint>"#) + "\n"
}

fn links(names: &[&str]) -> String {
    names
        .iter()
        .map(|n| format!("<link name=\"{n}\"/>\n"))
        .collect()
}

fn error(text: &str) -> ModelError {
    match urdf::parse(text) {
        Ok(m) => panic!(
            "expected an error, got a model with {} bodies",
            m.bodies.len()
        ),
        Err(e) => e,
    }
}

/// The error's message contains every one of `parts`.
fn assert_error(text: &str, parts: &[&str]) -> ModelError {
    let e = error(text);
    let message = e.to_string();
    for part in parts {
        assert!(
            message.contains(part),
            "'{message}' does not mention '{part}'"
        );
    }
    e
}

#[test]
fn double_pendulum_matches_hand_derived_model() {
    let m = load("pendulum2.urdf");
    assert_eq!(m.name, "pendulum2");
    assert_eq!(m.timestep, 0.002);
    assert_eq!(m.gravity, DVec3::new(0.0, 0.0, -9.81));
    assert_eq!((m.nq(), m.nv(), m.nu()), (2, 2, 2));

    let names: Vec<&str> = m.bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, ["base", "upper", "lower"]);
    let base = &m.bodies[0];
    assert_eq!(base.parent, None);
    assert_eq!(
        (base.pos, base.quat, base.mass),
        (DVec3::ZERO, DQuat::IDENTITY, 0.0)
    );
    assert_eq!(base.inertia, DMat3::ZERO);
    assert!(
        base.joints.is_empty(),
        "the root link is welded to the world"
    );

    let upper = &m.bodies[1];
    assert_eq!(upper.parent, Some(0));
    assert_vec(upper.pos, [0.0, 0.0, 2.0], 0.0, "upper.pos");
    assert_eq!(upper.quat, DQuat::IDENTITY);
    assert_eq!(upper.mass, 1.0);
    assert_vec(upper.com, [0.0, 0.0, -0.5], 0.0, "upper.com");
    assert_mat(
        upper.inertia,
        [[0.0833, 0.0, 0.0], [0.0, 0.0833, 0.0], [0.0, 0.0, 0.001]],
        1e-15,
        "upper.inertia",
    );
    assert_eq!(upper.joints, [0]);

    let lower = &m.bodies[2];
    assert_eq!(lower.parent, Some(1));
    assert_vec(lower.pos, [0.0, 0.0, -1.0], 0.0, "lower.pos");
    assert_eq!(lower.mass, 2.0);
    assert_vec(lower.com, [0.0, 0.0, -0.5], 0.0, "lower.com");
    // Rolled by 90°: the inertial frame's y (0.002) is the link's z, its z (0.1) the link's -y.
    assert_mat(
        lower.inertia,
        [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.002]],
        1e-15,
        "lower.inertia",
    );
    assert_eq!(lower.joints, [1]);

    let shoulder = &m.joints[0];
    assert_eq!(
        (shoulder.name.as_str(), shoulder.kind, shoulder.body),
        ("shoulder", JointKind::Hinge, 1)
    );
    assert_vec(
        shoulder.axis,
        [0.0, 1.0, 0.0],
        0.0,
        "axis (0 2 0) normalized",
    );
    assert_eq!(shoulder.pos, DVec3::ZERO);
    assert_eq!(shoulder.range, Some([-3.0, 3.0]));
    assert_eq!(shoulder.damping, 0.1);
    assert_eq!(
        (shoulder.reference, shoulder.armature, shoulder.stiffness),
        (0.0, 0.0, 0.0)
    );

    let elbow = &m.joints[1];
    assert_eq!(
        (elbow.name.as_str(), elbow.kind, elbow.body),
        ("elbow", JointKind::Hinge, 2)
    );
    assert_vec(elbow.axis, [0.0, 1.0, 0.0], 0.0, "elbow axis");
    assert_eq!(elbow.range, None, "continuous joints are unlimited");
    assert_eq!(elbow.damping, 0.0);

    // One motor per moving joint; the transmission adds nothing.
    let motors: Vec<_> = m
        .actuators
        .iter()
        .map(|a| (a.name.as_str(), a.joint().unwrap(), a.gear, a.ctrlrange))
        .collect();
    assert_eq!(
        motors,
        [
            ("shoulder", 0, 1.0, Some([-10.0, 10.0])),
            ("elbow", 1, 1.0, None)
        ]
    );
    assert_eq!(m.actuation_matrix(), [1.0, 0.0, 0.0, 1.0]);

    // The one leaf link carries a site at its origin.
    assert_eq!(m.sites.len(), 1);
    assert_eq!(
        (m.sites[0].name.as_str(), m.sites[0].body),
        ("lower", Some(2))
    );
    assert_eq!(
        (m.sites[0].pos, m.sites[0].quat),
        (DVec3::ZERO, DQuat::IDENTITY)
    );
    assert_eq!(m.total_mass(), 3.0);
}

#[test]
fn rpy_is_fixed_axis_roll_pitch_yaw() {
    let (roll, pitch, yaw) = (0.3, -0.7, 1.1);
    let inertia = [[0.3, 0.01, -0.02], [0.01, 0.4, 0.03], [-0.02, 0.03, 0.5]];
    let text = robot(&format!(
        r#"{}<link name="b"><inertial>
             <origin xyz="0.1 0.2 0.3" rpy="{roll} {pitch} {yaw}"/><mass value="2"/>
             <inertia ixx="0.3" ixy="0.01" ixz="-0.02" iyy="0.4" iyz="0.03" izz="0.5"/>
           </inertial></link>
           {}"#,
        links(&["a"]),
        joint(
            "j",
            "revolute",
            "a",
            "b",
            &format!(
                r#"<origin xyz="1 -2 3" rpy="{roll} {pitch} {yaw}"/><axis xyz="1 1 0"/>
               <limit lower="-1" upper="1" velocity="1"/>"#
            )
        ),
    ));
    let m = urdf::parse(&text).unwrap();
    let r = rpy_matrix(roll, pitch, yaw);
    let b = &m.bodies[1];
    assert_vec(b.pos, [1.0, -2.0, 3.0], 0.0, "pos");
    assert_mat(DMat3::from_quat(b.quat), r, 1e-14, "joint origin rotation");
    assert_mat(
        DMat3::from_quat(urdf::rpy_to_quat([roll, pitch, yaw])),
        r,
        1e-14,
        "rpy_to_quat",
    );
    // The inertia is given in the rotated inertial frame: in the link frame it is R I Rᵀ.
    assert_mat(
        b.inertia,
        matmul(r, matmul(inertia, transpose(r))),
        1e-14,
        "inertia",
    );
    assert_vec(b.com, [0.1, 0.2, 0.3], 0.0, "com");
    let h = std::f64::consts::FRAC_1_SQRT_2;
    assert_vec(
        m.joints[0].axis,
        [h, h, 0.0],
        1e-15,
        "axis, in the child frame, normalized",
    );
    assert_eq!(m.joints[0].range, Some([-1.0, 1.0]));
}

#[test]
fn quat_xyzw_is_exact_near_gimbal_lock() {
    // Pitch 3 mrad short of 90°: urdf-rs's conversion to rpy snaps this to exactly 90°.
    let (roll, pitch, yaw) = (0.2, std::f64::consts::FRAC_PI_2 - 0.003, 0.4);
    let (sr, cr) = (roll / 2.0f64).sin_cos();
    let (sp, cp) = (pitch / 2.0f64).sin_cos();
    let (sy, cy) = (yaw / 2.0f64).sin_cos();
    let w = cr * cp * cy + sr * sp * sy;
    let x = sr * cp * cy - cr * sp * sy;
    let y = cr * sp * cy + sr * cp * sy;
    let z = cr * cp * sy - sr * sp * cy;
    let text = format!(
        "<robot name=\"q\" version=\"1.1\">{}{}</robot>",
        links(&["a", "b"]),
        joint(
            "j",
            "continuous",
            "a",
            "b",
            &format!("<origin quat_xyzw=\"{x:e} {y:e} {z:e} {w:e}\"/>")
        ),
    );
    let m = urdf::parse(&text).unwrap();
    assert_mat(
        DMat3::from_quat(m.bodies[1].quat),
        rpy_matrix(roll, pitch, yaw),
        1e-14,
        "quat_xyzw",
    );
    assert_eq!(m.joints[0].axis, DVec3::X, "URDF's default axis");

    // The same quaternion in a URDF 1.0 file would be silently dropped by urdf-rs.
    let old = text.replace(" version=\"1.1\"", "");
    assert_error(&old, &["quat_xyzw", "version", "joint 'j'"]);
}

#[test]
fn axes_are_normalized_without_overflow() {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    for (xyz, expected) in [
        ("0 1e-200 0", [0.0, 1.0, 0.0]),
        ("1e300 -1e300 0", [h, -h, 0.0]),
        ("0 0 -1e-320", [0.0, 0.0, -1.0]),
    ] {
        let extra = format!(r#"<axis xyz="{xyz}"/>"#);
        let text = robot(&(links(&["a", "b"]) + &joint("j", "continuous", "a", "b", &extra)));
        let m = urdf::parse(&text).unwrap();
        assert_vec(m.joints[0].axis, expected, 1e-15, xyz);
    }
}

#[test]
fn continuous_and_revolute_limits() {
    let limit = "<limit lower=\"-1\" upper=\"2\" effort=\"5\" velocity=\"1\"/>";
    let text = robot(&format!(
        "{}{}{}{}{}{}",
        links(&["a", "b", "c", "d", "e", "f"]),
        joint("limited", "revolute", "a", "b", limit),
        joint("endless", "continuous", "b", "c", limit),
        joint("unlimited", "revolute", "c", "d", ""),
        joint(
            "zero_effort",
            "revolute",
            "d",
            "e",
            "<limit lower=\"0\" upper=\"1\" effort=\"0\" velocity=\"1\"/>"
        ),
        joint(
            "slider",
            "prismatic",
            "e",
            "f",
            "<axis xyz=\"0 0 -3\"/><limit upper=\"0.5\" effort=\"7\" velocity=\"1\"/>"
        ),
    ));
    let m = urdf::parse(&text).unwrap();
    let ranges: Vec<_> = m
        .joints
        .iter()
        .map(|j| (j.name.as_str(), j.kind, j.range))
        .collect();
    assert_eq!(
        ranges,
        [
            ("limited", JointKind::Hinge, Some([-1.0, 2.0])),
            ("endless", JointKind::Hinge, None),
            ("unlimited", JointKind::Hinge, None),
            ("zero_effort", JointKind::Hinge, Some([0.0, 1.0])),
            // Before URDF 1.2 a missing lower bound is 0, as urdfdom reads it.
            ("slider", JointKind::Slide, Some([0.0, 0.5])),
        ]
    );
    assert_vec(m.joints[4].axis, [0.0, 0.0, -1.0], 0.0, "slide axis");
    let controls: Vec<_> = m.actuators.iter().map(|a| a.ctrlrange).collect();
    assert_eq!(
        controls,
        [
            Some([-5.0, 5.0]),
            Some([-5.0, 5.0]),
            None,
            None,
            Some([-7.0, 7.0])
        ]
    );

    // URDF 1.2: omitted bounds and effort are infinite, i.e. absent; one-sided limits are refused.
    let v12 = |extra: &str| {
        format!(
            "<robot name=\"t\" version=\"1.2\">{}{}</robot>",
            links(&["a", "b"]),
            joint("j", "revolute", "a", "b", extra)
        )
    };
    let m = urdf::parse(&v12("<limit velocity=\"1\"/>")).unwrap();
    assert_eq!((m.joints[0].range, m.actuators[0].ctrlrange), (None, None));
    let e = assert_error(
        &v12("<limit upper=\"1\" velocity=\"1\"/>"),
        &["joint 'j'", "one-sided"],
    );
    assert!(matches!(e, ModelError::Unsupported { .. }), "{e:?}");
}

#[test]
fn fixed_joints_weld_and_bodies_come_parents_first() {
    let m = load("gripper_arm.urdf");
    let names: Vec<&str> = m.bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(
        names,
        ["base", "arm", "wrist", "finger_right", "finger_left"]
    );
    let parents: Vec<_> = m.bodies.iter().map(|b| b.parent).collect();
    assert_eq!(parents, [None, Some(0), Some(1), Some(2), Some(2)]);

    let wrist = &m.bodies[2];
    assert!(wrist.joints.is_empty(), "a fixed joint welds");
    assert_vec(wrist.pos, [0.5, 0.0, 0.0], 0.0, "wrist.pos");
    assert_mat(
        DMat3::from_quat(wrist.quat),
        [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]],
        1e-15,
        "wrist.quat",
    );
    assert_eq!(wrist.mass, 0.3);
    assert_vec(wrist.com, [0.0, 0.0, 0.02], 0.0, "wrist.com");

    let joints: Vec<_> = m
        .joints
        .iter()
        .map(|j| (j.name.as_str(), j.kind, j.body))
        .collect();
    assert_eq!(
        joints,
        [
            ("yaw", JointKind::Hinge, 1),
            ("finger_right_slide", JointKind::Slide, 3),
            ("finger_left_slide", JointKind::Slide, 4),
        ]
    );
    for (b, body) in m.bodies.iter().enumerate() {
        assert!(
            body.parent.is_none_or(|p| p < b),
            "body {b} comes before its parent"
        );
        for &j in &body.joints {
            assert_eq!(m.joints[j].body, b);
        }
    }
    assert_vec(m.joints[1].axis, [0.0, -1.0, 0.0], 0.0, "right finger axis");
    let motors: Vec<_> = m
        .actuators
        .iter()
        .map(|a| (a.name.as_str(), a.joint().unwrap(), a.ctrlrange))
        .collect();
    assert_eq!(
        motors,
        [
            ("yaw", 0, None),
            ("finger_right_slide", 1, Some([-20.0, 20.0])),
            ("finger_left_slide", 2, Some([-20.0, 20.0]))
        ]
    );
    let sites: Vec<_> = m.sites.iter().map(|s| (s.name.as_str(), s.body)).collect();
    assert_eq!(sites, [("finger_right", Some(3)), ("finger_left", Some(4))]);
    assert!((m.total_mass() - 6.9).abs() < 1e-12);
}

#[test]
fn a_single_link_is_a_welded_body_with_a_site() {
    let m = urdf::parse(&robot(&links(&["only"]))).unwrap();
    assert_eq!((m.bodies.len(), m.nv(), m.nu()), (1, 0, 0));
    assert_eq!(
        (m.sites[0].name.as_str(), m.sites[0].body),
        ("only", Some(0))
    );
}

#[test]
fn unsupported_joints_are_refused_by_name() {
    for kind in ["floating", "planar", "spherical"] {
        let text = robot(&format!(
            "{}{}",
            links(&["a", "b"]),
            joint("free_base", kind, "a", "b", "")
        ));
        let e = assert_error(
            &text,
            &["joint 'free_base'", kind, "line 4", "not supported"],
        );
        assert!(matches!(e, ModelError::Unsupported { .. }), "{e:?}");
    }
    // `<mimic>` and `<dynamics friction>` were refused here; issue 15 accepts them with a note
    // (tests/urdf_lenient.rs).
    let text = robot(&format!(
        "{}{}",
        links(&["a", "b"]),
        joint("j", "ball", "a", "b", "")
    ));
    assert_error(&text, &["joint 'j'", "unknown type 'ball'"]);
}

#[test]
fn trees_only() {
    // Two roots.
    let text = robot(&format!(
        "{}{}",
        links(&["a", "b", "c"]),
        joint("j", "revolute", "a", "b", "")
    ));
    assert_error(&text, &["'a'", "'c'", "root link"]);
    // A cycle through every link: no root.
    let text = robot(&format!(
        "{}{}{}",
        links(&["a", "b"]),
        joint("ab", "revolute", "a", "b", ""),
        joint("ba", "revolute", "b", "a", "")
    ));
    assert_error(&text, &["no root link", "cycle"]);
    // A cycle beside a proper root.
    let text = robot(&format!(
        "{}{}{}",
        links(&["root", "b", "c"]),
        joint("bc", "revolute", "b", "c", ""),
        joint("cb", "revolute", "c", "b", "")
    ));
    assert_error(&text, &["link 'b'", "not connected", "'root'", "cycle"]);
    // Two parents.
    let text = robot(&format!(
        "{}{}{}",
        links(&["a", "b", "c"]),
        joint("ac", "revolute", "a", "c", ""),
        joint("bc", "revolute", "b", "c", "")
    ));
    assert_error(&text, &["link 'c'", "joint 'ac'", "joint 'bc'", "tree"]);
    // A joint onto itself.
    let text = robot(&format!(
        "{}{}",
        links(&["a"]),
        joint("aa", "revolute", "a", "a", "")
    ));
    assert_error(&text, &["joint 'aa'", "itself"]);
    // Unknown links.
    let text = robot(&format!(
        "{}{}",
        links(&["a", "b"]),
        joint("j", "revolute", "ghost", "b", "")
    ));
    assert_error(
        &text,
        &["joint 'j'", "unknown parent link 'ghost'", "line 4"],
    );
    let text = robot(&format!(
        "{}{}",
        links(&["a", "b"]),
        joint("j", "revolute", "a", "phantom", "")
    ));
    assert_error(&text, &["joint 'j'", "unknown child link 'phantom'"]);
    // A missing parent element.
    let text = robot(&format!(
        "{}<joint name=\"j\" type=\"fixed\"><child link=\"b\"/></joint>",
        links(&["a", "b"])
    ));
    assert_error(&text, &["joint 'j'", "missing <parent>"]);
    // Duplicate names.
    let text = robot(&links(&["a", "a"]));
    assert_error(&text, &["link 'a'", "twice", "line 2"]);
    let text = robot(&format!(
        "{}{}{}",
        links(&["a", "b", "c"]),
        joint("j", "revolute", "a", "b", ""),
        joint("j", "revolute", "b", "c", "")
    ));
    assert_error(&text, &["joint 'j'", "twice", "line 5", "line 6"]);
    // Nothing at all.
    assert_error(&robot(""), &["no <link>"]);
    assert_error("<mujoco/>", &["<robot>"]);
}

#[test]
fn malformed_xml_reports_its_position() {
    let text = "<robot name=\"r\">\n  <link name=\"a\">\n</robot>\n";
    let e = error(text);
    assert!(matches!(e, ModelError::Xml { line: 3, .. }), "{e:?}");
    assert!(matches!(error(""), ModelError::Xml { .. }));
    assert!(matches!(
        error("<robot name=\"r\"><link name=\"a\"/>"),
        ModelError::Xml { .. }
    ));
}

#[test]
fn bad_numbers_are_invalid_and_named() {
    let two = |extra: &str| {
        robot(&format!(
            "{}{}",
            links(&["a", "b"]),
            joint("j", "revolute", "a", "b", extra)
        ))
    };
    let cases: &[(&str, &[&str])] = &[
        ("<origin xyz=\"0 NaN 0\"/>", &["joint 'j'", "'xyz'", "NaN"]),
        (
            "<origin xyz=\"1 abc 2 3\"/>",
            &["joint 'j'", "3 finite numbers", "1 abc 2 3"],
        ),
        ("<origin rpy=\"0 0\"/>", &["joint 'j'", "'rpy'"]),
        ("<origin xyz=\"0 0 inf\"/>", &["joint 'j'", "inf"]),
        ("<axis xyz=\"0 0 0\"/>", &["joint 'j'", "axis is zero"]),
        ("<axis/>", &["joint 'j'", "missing attribute 'xyz'"]),
        (
            "<limit lower=\"1\" upper=\"-1\" velocity=\"1\"/>",
            &["joint 'j'", "exceeds"],
        ),
        (
            "<limit lower=\"0\" upper=\"1\"/>",
            &["joint 'j'", "'velocity'"],
        ),
        (
            "<limit lower=\"0\" upper=\"1\" effort=\"-3\" velocity=\"1\"/>",
            &["joint 'j'", "effort -3 is negative"],
        ),
        (
            "<dynamics damping=\"-1\"/>",
            &["joint 'j'", "damping -1 is negative"],
        ),
        ("<dynamics damping=\"x\"/>", &["joint 'j'", "'damping'"]),
        (
            "<origin xyz=\"0 0 0\"/><origin xyz=\"1 0 0\"/>",
            &["joint 'j'", "more than one <origin>"],
        ),
    ];
    for (extra, parts) in cases {
        let e = assert_error(&two(extra), parts);
        assert!(
            matches!(e, ModelError::Invalid { line, .. } if line.line == 4 && line.column > 1),
            "{extra}: {e:?}"
        );
    }

    let inertial = |body: &str| {
        robot(&format!(
            "<link name=\"a\"><inertial>{body}</inertial></link>"
        ))
    };
    let ok_inertia = "<inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/>";
    let cases: &[(String, &[&str])] = &[
        (
            format!("<mass value=\"nan\"/>{ok_inertia}"),
            &["link 'a'", "'value'"],
        ),
        (
            format!("<mass value=\"-1\"/>{ok_inertia}"),
            &["link 'a'", "negative"],
        ),
        (ok_inertia.to_string(), &["link 'a'", "missing <mass>"]),
        (
            "<mass value=\"1\"/>".to_string(),
            &["link 'a'", "missing <inertia>"],
        ),
        (
            r#"<mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" izz="1"/>"#.into(),
            &["link 'a'", "missing attribute 'iyz'"],
        ),
        (
            format!(r#"<origin xyz="0 0 1e400"/><mass value="1"/>{ok_inertia}"#),
            &["link 'a'", "1e400"],
        ),
    ];
    for (body, parts) in cases {
        let e = assert_error(&inertial(body), parts);
        assert!(matches!(e, ModelError::Invalid { .. }), "{body}: {e:?}");
    }
    // A link or joint needs a name, a joint a type.
    assert_error(&robot("<link/>"), &["<link>", "'name'"]);
    assert_error(
        &robot(&format!(
            "{}<joint name=\"j\"><parent link=\"a\"/><child link=\"b\"/></joint>",
            links(&["a", "b"])
        )),
        &["joint 'j'", "'type'"],
    );
}

#[test]
fn equivalent_urdf_and_mjcf_have_the_same_inverse_dynamics() {
    use dircol::dynamics::{inverse_dynamics, Workspace};
    let from_urdf = load("acrobot.urdf");
    let from_mjcf = model::load(data("acrobot.xml")).expect("acrobot.xml");
    assert_eq!((from_urdf.nv(), from_mjcf.nv()), (2, 2));
    let (mut ws_urdf, mut ws_mjcf) = (Workspace::new(&from_urdf), Workspace::new(&from_mjcf));
    let states = [
        ([0.0, 0.0], [0.0, 0.0], [0.0, 0.0]),
        ([0.3, -1.2], [0.5, 2.0], [-1.0, 0.7]),
        ([2.5, 0.9], [-3.0, 1.5], [4.0, -2.0]),
        ([-1.7, 3.0], [0.1, -0.4], [0.0, 9.0]),
    ];
    for (q, v, a) in states {
        let (mut tau_urdf, mut tau_mjcf) = ([0.0; 2], [0.0; 2]);
        inverse_dynamics(&from_urdf, &mut ws_urdf, &q, &v, &a, &mut tau_urdf).unwrap();
        inverse_dynamics(&from_mjcf, &mut ws_mjcf, &q, &v, &a, &mut tau_mjcf).unwrap();
        for k in 0..2 {
            assert!(
                (tau_urdf[k] - tau_mjcf[k]).abs() < 1e-12,
                "q {q:?} v {v:?} a {a:?}: {tau_urdf:?} != {tau_mjcf:?}"
            );
        }
    }
    // The MJCF tip site and the URDF's leaf-link site are the same point.
    let tip = from_urdf
        .site_index("tip")
        .expect("a site on the leaf link");
    let body = from_urdf.sites[tip].body.unwrap();
    assert_eq!(from_urdf.bodies[body].name, "tip");
    assert_vec(
        from_urdf.bodies[body].pos,
        [0.0, 0.0, -1.0],
        0.0,
        "tip weld",
    );
}

/// Mutations of a valid URDF: delete, insert or replace a span of text.
fn mutation() -> impl Strategy<Value = (prop::sample::Index, usize, u8, String)> {
    (
        any::<prop::sample::Index>(),
        0usize..12,
        0u8..3,
        "[<>/=\" a-z0-9.eE+\\-&;#!?]{0,10}",
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 384, ..ProptestConfig::default() })]

    #[test]
    fn mutated_urdf_never_panics(mutations in prop::collection::vec(mutation(), 1..5)) {
        let mut text = std::fs::read_to_string(data("pendulum2.urdf")).unwrap();
        for (at, len, op, insert) in mutations {
            let start = at.index(text.len() + 1);
            let end = (start + len).min(text.len());
            match op {
                0 => text.replace_range(start..end, ""),
                1 => text.insert_str(start, &insert),
                _ => text.replace_range(start..end, &insert),
            }
        }
        // Ok or Err, both fine; a panic fails the test.
        let _ = urdf::parse(&text);
    }

    #[test]
    fn numbers_in_attributes_never_panic(value in prop_oneof![
        "-?[0-9]{0,3}(\\.[0-9]{0,3})?([eE][+-]?[0-9]{1,3})?",
        Just("nan".to_string()),
        Just("-inf".to_string()),
        Just("".to_string()),
        Just("1 2".to_string()),
    ], slot in 0usize..10) {
        let template = std::fs::read_to_string(data("pendulum2.urdf")).unwrap();
        let targets = [
            "\"0.0833\"", "\"-3\"", "\"10\"", "\"0.1\"", "\"1\"",
            "\"2\"", "\"0.002\"", "\"5\"", "\"0.001\"",
        ];
        let text = if slot < targets.len() {
            template.replacen(targets[slot], &format!("\"{value}\""), 1)
        } else {
            // Axes far from unit length are normalized without over- or underflow.
            template.replacen("xyz=\"0 2 0\"", &format!("xyz=\"{value} {value} 0\""), 1)
        };
        if let Ok(m) = urdf::parse(&text) {
            for b in &m.bodies {
                prop_assert!(b.mass.is_finite() && b.mass >= 0.0);
                prop_assert!(b.inertia.is_finite() && b.pos.is_finite() && b.com.is_finite());
            }
            for j in &m.joints {
                prop_assert!(j.axis.is_finite() && (j.axis.length() - 1.0).abs() < 1e-12);
            }
        }
    }
}
