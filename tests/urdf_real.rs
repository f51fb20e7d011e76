//! Public robot URDFs (tests/data/urdf, licences in tests/data/urdf/LICENSE): each shows one of
//! the blockers of issue 15 and loads with its notes; a floating-base quadruped's inverse
//! dynamics and mass matrix agree with MuJoCo's (tests/data/reference/solo12_free.json, from
//! tools/urdf_reference.py: MuJoCo reads the same URDF and a free joint is added to its root).

use std::path::PathBuf;

use dircol::dynamics::{inverse_dynamics_derivatives, Derivatives, Workspace};
use dircol::model::{self, JointKind, LoadOptions, Model, Root};
use serde_json::Value;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn load(name: &str, root: Root) -> Model {
    let options = LoadOptions {
        root,
        ..LoadOptions::default()
    };
    model::load_with(data(&format!("urdf/{name}")), &options)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn notes_with(m: &Model, part: &str) -> usize {
    m.notes.iter().filter(|n| n.contains(part)).count()
}

#[test]
fn unitree_z1_with_dry_friction_gazebo_and_materials() {
    let m = load("z1.urdf", Root::Fixed);
    assert_eq!((m.nv(), m.nu()), (7, 7), "six arm joints and the gripper");
    assert_eq!(m.notes.len(), 7, "{:#?}", m.notes);
    assert_eq!(notes_with(&m, "<dynamics> joint '"), 7);
    // The first: joint1, `<dynamics damping="1.0" friction="1.0"/>` on line 64.
    assert!(
        m.notes[0].starts_with("line 64, column 5: <dynamics> joint 'joint1': friction 1 ignored"),
        "{}",
        m.notes[0]
    );
    assert_eq!(m.joints[0].damping, 1.0, "damping is still modelled");
}

#[test]
fn franka_panda_with_a_mimic_finger() {
    let m = load("panda.urdf", Root::Fixed);
    assert_eq!(m.nv(), 9, "seven arm joints and two independent fingers");
    assert_eq!(m.notes.len(), 1, "{:#?}", m.notes);
    assert!(m.notes[0].contains(
        "<mimic> joint 'panda_finger_joint2': mimic of joint 'panda_finger_joint1' ignored"
    ));
}

#[test]
fn unitree_b1_with_a_placeholder_base_inertia() {
    // The base link's inertia is 1e-6 in all six entries (principal moments 0, 0, 3e-6).
    let fixed = load("b1.urdf", Root::Fixed);
    assert_eq!(fixed.nv(), 12);
    assert_eq!(fixed.notes.len(), 1, "{:#?}", fixed.notes);
    assert!(fixed.notes[0].contains("<inertia> link 'base': inertia ignored"));
    let free = load("b1.urdf", Root::Free);
    assert_eq!((free.nq(), free.nv(), free.nu()), (19, 18, 12));
    assert_eq!(free.notes.len(), 1, "{:#?}", free.notes);
    assert!(free.notes[0].contains("<inertia> link 'base'"));
    assert!(free.notes[0].contains("kept as given"));
}

fn numbers(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(items) => items.iter().flat_map(numbers).collect(),
        Value::Number(x) => vec![x.as_f64().unwrap()],
        other => panic!("not a number: {other}"),
    }
}

fn check(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let ok = (g - w).abs() <= 1e-9 * w.abs() || (g - w).abs() <= 1e-10;
        assert!(ok, "{what}[{i}]: dircol {g:.17e} vs MuJoCo {w:.17e}");
    }
}

#[test]
fn solo12_with_a_floating_base_agrees_with_mujoco() {
    let m = load("solo12.urdf", Root::Free);
    assert!(m.notes.is_empty(), "{:#?}", m.notes);
    let text = std::fs::read_to_string(data("reference/solo12_free.json")).unwrap();
    let reference: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(reference["nq"].as_u64(), Some(m.nq() as u64));
    assert_eq!(reference["nv"].as_u64(), Some(m.nv() as u64));
    // Same joints in the same order: MuJoCo's qpos order is dircol's.
    let names: Vec<&str> = m.joints.iter().map(|j| j.name.as_str()).collect();
    let mujoco_names: Vec<&str> = reference["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    assert_eq!(names, mujoco_names);
    assert_eq!(m.joints[0].kind, JointKind::Free);

    let mut ws = Workspace::new(&m);
    let mut d = Derivatives::new(m.nv());
    let samples = reference["samples"].as_array().unwrap();
    assert!(samples.len() >= 8);
    for (i, sample) in samples.iter().enumerate() {
        let (q, v, a) = (
            numbers(&sample["q"]),
            numbers(&sample["v"]),
            numbers(&sample["a"]),
        );
        inverse_dynamics_derivatives(&m, &mut ws, &q, &v, &a, &mut d).unwrap();
        check(&format!("sample {i} tau"), &d.tau, &numbers(&sample["tau"]));
        check(
            &format!("sample {i} M"),
            &d.mass_matrix,
            &numbers(&sample["mass_matrix"]),
        );
    }
}
