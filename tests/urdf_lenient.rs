//! The URDF reader's leniency (issue 15): what real URDFs contain that the model does not use
//! loads, with a located note where it changes nothing silently; floating roots.

use std::path::PathBuf;

use dircol::model::{self, urdf, JointKind, LoadOptions, Model, Root};
use glam::{DMat3, DVec3};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/urdf")
        .join(name)
}

fn parse(text: &str) -> Model {
    urdf::parse(text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

fn parse_with(text: &str, options: &LoadOptions) -> Model {
    urdf::parse_with(text, options).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

fn free() -> LoadOptions {
    LoadOptions {
        root: Root::Free,
        ..LoadOptions::default()
    }
}

/// The one note of `m`, which must contain every one of `parts`.
fn only_note<'a>(m: &'a Model, parts: &[&str]) -> &'a str {
    assert_eq!(m.notes.len(), 1, "{:#?}", m.notes);
    let note = &m.notes[0];
    for part in parts {
        assert!(note.contains(part), "'{note}' does not mention '{part}'");
    }
    note
}

/// Line 1 `<robot>`, then one element per line: links `a`, `b` (1 kg, unit inertia), then
/// `joint` (line 4).
fn two_links(joint: &str, b_inertia: &str) -> String {
    format!(
        "<robot name=\"t\">\n<link name=\"a\"/>\n<link name=\"b\"><inertial><mass value=\"1\"/>\
         {b_inertia}</inertial></link>\n{joint}\n</robot>\n"
    )
}

const UNIT: &str = r#"<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>"#;

fn hinge(extra: &str) -> String {
    format!(
        "<joint name=\"j\" type=\"continuous\"><parent link=\"a\"/><child link=\"b\"/>\
         <axis xyz=\"0 0 1\"/>{extra}</joint>"
    )
}

#[test]
fn dry_friction_is_noted_not_refused() {
    let m = parse(&two_links(
        &hinge(r#"<dynamics damping="0.3" friction="0.5"/>"#),
        UNIT,
    ));
    assert_eq!(m.joints[0].damping, 0.3);
    only_note(
        &m,
        &[
            "line 4, column ",
            "<dynamics> joint 'j'",
            "friction 0.5 ignored",
        ],
    );
    // Zero friction is nothing to note.
    let m = parse(&two_links(&hinge(r#"<dynamics friction="0"/>"#), UNIT));
    assert!(m.notes.is_empty(), "{:?}", m.notes);
}

#[test]
fn mimic_is_dropped_on_fixed_joints_and_independent_on_moving_ones() {
    let fixed = r#"<joint name="w" type="fixed"><parent link="a"/><child link="b"/>
                   <mimic joint="j"/></joint>"#;
    let m = parse(&two_links(fixed, UNIT));
    assert_eq!(m.nv(), 0);
    only_note(&m, &["line 5, column ", "<mimic> joint 'w'", "fixed joint"]);

    let m = parse(&two_links(
        &hinge(r#"<mimic joint="leader" multiplier="2" offset="0.1"/>"#),
        UNIT,
    ));
    // The follower keeps its own coordinate and motor.
    assert_eq!((m.nq(), m.nv(), m.nu()), (1, 1, 1));
    only_note(
        &m,
        &[
            "<mimic> joint 'j'",
            "joint 'leader' ignored",
            "q = 2 q_leader + 0.1",
            "independent",
        ],
    );
}

#[test]
fn invalid_inertias_are_ignored_when_welded_and_noted_when_moving() {
    // Violates A + B >= C by 1: izz = 3 > 1 + 1.
    let bad = r#"<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="3"/>"#;
    let welded = r#"<joint name="w" type="fixed"><parent link="a"/><child link="b"/></joint>"#;
    let m = parse(&two_links(welded, bad));
    only_note(
        &m,
        &["line 3, column ", "<inertia> link 'b'", "ignored", "welded"],
    );

    let m = parse(&two_links(&hinge(""), bad));
    let note = only_note(
        &m,
        &["<inertia> link 'b'", "triangle inequality", "kept as given"],
    );
    assert!(note.contains("by 1.000e0"), "the excess is 1: {note}");
    assert_eq!(m.bodies[1].inertia.z_axis.z, 3.0);

    // On request, repaired as MuJoCo's balanceinertia: every moment the mean, 5/3.
    let balance = LoadOptions {
        balance_inertia: true,
        ..LoadOptions::default()
    };
    let m = parse_with(&two_links(&hinge(""), bad), &balance);
    only_note(&m, &["<inertia> link 'b'", "balanced"]);
    let mean = 5.0 / 3.0;
    assert!(
        (m.bodies[1].inertia - DMat3::from_diagonal(DVec3::splat(mean)))
            .abs_diff_eq(DMat3::ZERO, 1e-15),
        "{}",
        m.bodies[1].inertia
    );

    // A negative moment is said to be one.
    let negative = r#"<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="-0.5"/>"#;
    let m = parse(&two_links(&hinge(""), negative));
    only_note(&m, &["negative (-5.000e-1)"]);
}

#[test]
fn rounding_noise_and_placeholders_on_the_root() {
    // Rounding noise on a zero inertia (trace 0): within the absolute floor, no note.
    let noise = r#"<inertia ixx="0" ixy="4e-18" ixz="0" iyy="0" iyz="0" izz="0"/>"#;
    let m = parse(&two_links(&hinge(""), noise));
    assert!(m.notes.is_empty(), "{:?}", m.notes);

    // The placeholder inertia of many legged robots' base links (all six entries 1e-6, principal
    // moments 0, 0, 3e-6): the fixed root never moves, so it is ignored.
    let text = r#"<robot name="t">
<link name="base"><inertial><mass value="1e-6"/>
  <inertia ixx="1e-6" ixy="1e-6" ixz="1e-6" iyy="1e-6" iyz="1e-6" izz="1e-6"/></inertial></link>
</robot>"#;
    only_note(&parse(text), &["line 3, column 3", "link 'base'", "welded"]);
    // A floating root moves: the same inertia is kept, with a note.
    only_note(
        &parse_with(text, &free()),
        &[
            "link 'base'",
            "exceeds the sum of the other two by 3.000e-6",
            "kept",
        ],
    );
}

#[test]
fn visuals_materials_textures_gazebo_and_transmissions_never_fail_the_load() {
    // Each of these made urdf-rs refuse the robot: `<texture/>` without a filename, a visual
    // with two materials, a gazebo block of arbitrary XML, a transmission with no joint.
    let extras = r#"<robot name="t">
<material name="shiny"><texture/></material>
<link name="a">
  <visual><geometry><box size="1 1 1"/></geometry>
    <material name="red"/><material name="blue"><color rgba="1 0 0"/></material>
  </visual>
  <collision><geometry><mesh/></geometry></collision>
</link>
<gazebo reference="a"><sensor type="camera"><anything/></sensor></gazebo>
<transmission name="t1"><type>SimpleTransmission</type></transmission>
<link name="b"/>
<joint name="j" type="fixed"><parent link="a"/><child link="b"/><axis/>
  <calibration rising="x"/><safety_controller/></joint>
</robot>"#;
    let m = parse(extras);
    assert_eq!((m.bodies.len(), m.nv()), (2, 0));
    assert!(m.notes.is_empty(), "{:?}", m.notes);
    // An error after the blanked elements is still located where it is written.
    let broken = extras.replace(r#"<child link="b"/>"#, r#"<child link="c"/>"#);
    let e = urdf::parse(&broken).unwrap_err();
    let at = e.position().expect("located");
    assert_eq!((at.line, at.column), (12, 48), "{e}");
    assert!(e.to_string().contains("unknown child link 'c'"), "{e}");
}

#[test]
fn a_floating_root_is_a_free_joint_at_the_origin() {
    let text = std::fs::read_to_string(data("pendulum2.urdf")).unwrap();
    let fixed = parse(&text);
    let m = parse_with(&text, &free());
    assert_eq!(m.joints[0].kind, JointKind::Free);
    assert_eq!(
        (m.joints[0].name.as_str(), m.joints[0].body),
        ("root_joint", 0)
    );
    assert_eq!(m.bodies[0].joints, [0]);
    assert_eq!((m.nq(), m.nv()), (fixed.nq() + 7, fixed.nv() + 6));
    assert_eq!(m.nq(), m.nv() + 1);
    // Unactuated: the motors are the URDF joints', driving the same joints.
    assert_eq!(m.nu(), fixed.nu());
    let names: Vec<_> = m.actuators.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, ["shoulder", "elbow"]);
    assert_eq!(m.joints[m.actuators[0].joint().unwrap()].name, "shoulder");
    let q0 = m.reference_configuration();
    assert_eq!(&q0[..7], &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    assert_eq!(m.dof_names()[0], "root_joint:tx");
    // The default is the fixed root, as URDF means it.
    assert_eq!(model::load(data("pendulum2.urdf")).unwrap(), fixed);

    // A URDF joint already named root_joint keeps its name.
    let taken = two_links(
        &hinge("").replace("name=\"j\"", "name=\"root_joint\""),
        UNIT,
    );
    let m = parse_with(&taken, &free());
    let names: Vec<_> = m.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["root_joint_free", "root_joint"]);
}

#[test]
fn load_with_honours_the_root_option() {
    let m = model::load_with(data("pendulum2.urdf"), &free()).unwrap();
    assert_eq!(m.nq(), m.nv() + 1);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 128, ..Default::default() })]

    /// Mutations of a real URDF full of visuals, materials and gazebo blocks (the text that is
    /// blanked before urdf-rs reads it): loads or fails, never panics, and a located error lies
    /// inside the text.
    #[test]
    fn mutated_real_urdf_never_panics(
        at in proptest::prelude::any::<proptest::sample::Index>(),
        len in 0usize..40,
        insert in "[<>/=\" a-zé0-9.\n-]{0,12}",
    ) {
        let mut text = std::fs::read_to_string(data("z1.urdf")).unwrap();
        let mut start = at.index(text.len() + 1);
        while !text.is_char_boundary(start) {
            start -= 1;
        }
        let mut end = (start + len).min(text.len());
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        text.replace_range(start..end, &insert);
        if let Err(e) = urdf::parse(&text) {
            if let Some(at) = e.position() {
                proptest::prop_assert!(at.line as usize <= text.lines().count() + 1, "{e}");
            }
        }
    }
}
