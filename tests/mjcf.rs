//! The MJCF loader against the shared models, closed-form geom inertias derived here, default
//! classes, orientation forms, error messages, and a fuzz test (parsing never panics).

use std::f64::consts::PI;
use std::path::PathBuf;

use dircol::model::{load, mjcf::parse, Body, JointKind, Model, ModelError};
use glam::{DMat3, DQuat, DVec3};
use proptest::prelude::*;

fn data(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(path)
}

fn model(path: &str) -> Model {
    load(data(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn body<'m>(model: &'m Model, name: &str) -> &'m Body {
    &model.bodies[model
        .body_index(name)
        .unwrap_or_else(|| panic!("no body {name}"))]
}

/// |got − want| ≤ 1e-12 |want| entrywise, relative to the largest entry of `want`.
fn assert_close(got: &[f64], want: &[f64], what: &str) {
    assert_within(got, want, 1e-12, what);
}

fn assert_within(got: &[f64], want: &[f64], tolerance: f64, what: &str) {
    let scale = want.iter().fold(0.0f64, |m, w| m.max(w.abs()));
    assert_eq!(got.len(), want.len(), "{what}");
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g - w).abs() <= tolerance * scale,
            "{what}: got {got:?}, want {want:?}"
        );
    }
}

fn assert_vec(got: DVec3, want: DVec3, what: &str) {
    assert_close(&got.to_array(), &want.to_array(), what);
}

fn assert_mat(got: DMat3, want: DMat3, what: &str) {
    assert_close(&got.to_cols_array(), &want.to_cols_array(), what);
}

fn rx(a: f64) -> DMat3 {
    let (s, c) = a.sin_cos();
    DMat3::from_cols(
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(0.0, c, s),
        DVec3::new(0.0, -s, c),
    )
}

fn ry(a: f64) -> DMat3 {
    let (s, c) = a.sin_cos();
    DMat3::from_cols(
        DVec3::new(c, 0.0, -s),
        DVec3::new(0.0, 1.0, 0.0),
        DVec3::new(s, 0.0, c),
    )
}

fn rz(a: f64) -> DMat3 {
    let (s, c) = a.sin_cos();
    DMat3::from_cols(
        DVec3::new(c, s, 0.0),
        DVec3::new(-s, c, 0.0),
        DVec3::new(0.0, 0.0, 1.0),
    )
}

/// The rotation matrix of the quaternion (w, x, y, z), normalized here.
fn quat_matrix([w, x, y, z]: [f64; 4]) -> DMat3 {
    let n = (w * w + x * x + y * y + z * z).sqrt();
    let (w, x, y, z) = (w / n, x / n, y / n, z / n);
    DMat3::from_cols(
        DVec3::new(
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y + w * z),
            2.0 * (x * z - w * y),
        ),
        DVec3::new(
            2.0 * (x * y - w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z + w * x),
        ),
        DVec3::new(
            2.0 * (x * z + w * y),
            2.0 * (y * z - w * x),
            1.0 - 2.0 * (x * x + y * y),
        ),
    )
}

/// R diag(principal) Rᵀ.
fn rotated(r: DMat3, principal: [f64; 3]) -> DMat3 {
    r * DMat3::from_diagonal(DVec3::from_array(principal)) * r.transpose()
}

fn diag(principal: [f64; 3]) -> DMat3 {
    DMat3::from_diagonal(DVec3::from_array(principal))
}

// ---------------------------------------------------------------- the shared models

#[test]
fn cartpole_is_a_slide_then_a_hinge_with_one_motor() {
    let m = model("cartpole.xml");
    assert_eq!((m.name.as_str(), m.timestep), ("cartpole", 0.02));
    assert_eq!(m.gravity, DVec3::new(0.0, 0.0, -9.81));
    let names: Vec<_> = m
        .bodies
        .iter()
        .map(|b| (b.name.as_str(), b.parent))
        .collect();
    assert_eq!(names, [("cart", None), ("pole", Some(0))]);
    let kinds: Vec<_> = m
        .joints
        .iter()
        .map(|j| (j.name.as_str(), j.kind, j.body, j.axis))
        .collect();
    assert_eq!(
        kinds,
        [
            ("slider", JointKind::Slide, 0, DVec3::X),
            ("hinge", JointKind::Hinge, 1, DVec3::Y)
        ]
    );
    assert!(m
        .joints
        .iter()
        .all(|j| j.range.is_none() && j.damping == 0.0));
    assert_eq!(m.actuators.len(), 1);
    let push = &m.actuators[0];
    assert_eq!(
        (
            push.name.as_str(),
            push.joint().unwrap(),
            push.gear,
            push.ctrlrange
        ),
        ("push", 0, 1.0, None)
    );
    assert_eq!(
        (m.sites[0].name.as_str(), m.sites[0].body),
        ("tip", Some(1))
    );
    assert_eq!(m.sites[0].pos, DVec3::new(0.0, 0.0, -1.0));
    let pole = body(&m, "pole");
    assert_eq!((pole.mass, pole.com), (0.3, DVec3::new(0.0, 0.0, -0.5)));
    assert_mat(pole.inertia, diag([0.001; 3]), "pole inertia");
}

#[test]
fn acrobot_drives_only_the_elbow() {
    let m = model("acrobot.xml");
    assert_eq!(body(&m, "lower").parent, Some(0));
    assert_eq!(body(&m, "lower").pos, DVec3::new(0.0, 0.0, -1.0));
    let joints: Vec<_> = m
        .joints
        .iter()
        .map(|j| (j.name.as_str(), j.kind, j.axis))
        .collect();
    assert_eq!(
        joints,
        [
            ("shoulder", JointKind::Hinge, DVec3::Y),
            ("elbow", JointKind::Hinge, DVec3::Y)
        ]
    );
    assert_eq!((m.nu(), m.actuators[0].joint().unwrap()), (1, 1));
    assert!(!m.is_actuated(0) && m.is_actuated(1));
    assert_eq!(
        (m.sites[0].name.as_str(), m.sites[0].body),
        ("tip", Some(1))
    );
}

#[test]
fn arm7_normalizes_quaternions_and_rotates_inertias() {
    let m = model("arm7.xml");
    assert_eq!((m.bodies.len(), m.nv(), m.nu()), (7, 7, 7));
    for (i, b) in m.bodies.iter().enumerate() {
        assert_eq!(b.parent, i.checked_sub(1), "{}", b.name);
        assert_eq!(b.joints, [i]);
        assert!((b.quat.length() - 1.0).abs() < 1e-15);
    }
    let axes: Vec<DVec3> = m.joints.iter().map(|j| j.axis).collect();
    assert_eq!(
        axes,
        [
            DVec3::Z,
            DVec3::Y,
            DVec3::Z,
            -DVec3::Y,
            DVec3::Z,
            DVec3::Y,
            DVec3::Z
        ]
    );
    for (k, a) in m.actuators.iter().enumerate() {
        assert_eq!(
            (a.name.clone(), a.joint().unwrap(), a.gear),
            (format!("actuator{k}"), k, 1.0)
        );
    }
    // compiler angle="radian": euler="0.3 0 0" and "0 0.2 0.1" (intrinsic xyz).
    assert_mat(DMat3::from_quat(body(&m, "l4").quat), rx(0.3), "l4 frame");
    assert_mat(
        DMat3::from_quat(body(&m, "l6").quat),
        ry(0.2) * rz(0.1),
        "l6 frame",
    );
    let l1 = body(&m, "l1");
    let want = rotated(quat_matrix([0.98, 0.1, 0.05, 0.15]), [0.10, 0.09, 0.02]);
    assert_mat(l1.inertia, want, "l1 inertia");
    assert_eq!((l1.mass, l1.com), (4.0, DVec3::new(0.0, -0.03, 0.12)));
    assert_eq!(
        (m.sites[0].name.as_str(), m.sites[0].body),
        ("hand", Some(6))
    );
}

#[test]
fn chain5_particle_and_walker_match_their_files() {
    let chain = model("chain5.xml");
    assert_eq!((chain.bodies.len(), chain.nv(), chain.nu()), (5, 5, 5));
    let masses: Vec<f64> = chain.bodies.iter().map(|b| b.mass).collect();
    assert_eq!(masses, [1.0, 0.9, 0.8, 0.7, 0.6]);
    assert!(chain
        .actuators
        .iter()
        .enumerate()
        .all(|(k, a)| a.joint() == Some(k) && a.name == format!("m{k}")));
    assert_eq!(chain.sites[0].body, Some(4));

    let particle = model("particle.xml");
    assert_eq!(particle.bodies.len(), 1);
    let axes: Vec<_> = particle
        .joints
        .iter()
        .map(|j| (j.kind, j.axis, j.body))
        .collect();
    assert_eq!(
        axes,
        [
            (JointKind::Slide, DVec3::X, 0),
            (JointKind::Slide, DVec3::Z, 0)
        ]
    );
    assert_eq!(particle.actuation_matrix(), [1.0, 0.0, 0.0, 1.0]);

    let walker = model("walker.xml");
    let parents: Vec<_> = walker.bodies.iter().map(|b| b.parent).collect();
    assert_eq!(
        parents,
        [None, Some(0), Some(1), Some(2), Some(0), Some(4), Some(5)]
    );
    assert_eq!(walker.bodies[0].joints, [0, 1, 2]);
    let driven: Vec<usize> = walker
        .actuators
        .iter()
        .map(|a| a.joint().unwrap())
        .collect();
    assert_eq!(driven, [3, 4, 5, 6, 7, 8]);
    assert_eq!(walker.joint_index("ankle_l"), Some(8));
    assert_eq!(walker.sites.len(), 4);
    assert_eq!(
        walker.site_index("toe_l").map(|s| walker.sites[s].body),
        Some(Some(6))
    );
    assert!((walker.total_mass() - 26.0).abs() < 1e-12);
    assert_eq!(body(&walker, "torso").pos, DVec3::new(0.0, 0.0, 1.05));
}

// ---------------------------------------------------------------- geom inertia

/// Capsule of radius r and cylinder length l, density rho: mass and principal (across, along).
/// Derived from a cylinder and two hemispheres, each hemisphere with its centre of mass 3r/8
/// from its face and moment 83/320 m r² across about that centre.
fn capsule(rho: f64, r: f64, l: f64) -> (f64, f64, f64) {
    let cylinder = rho * PI * r * r * l;
    let hemisphere = rho * 2.0 / 3.0 * PI * r * r * r;
    let offset = l / 2.0 + 3.0 * r / 8.0;
    let across = cylinder * (3.0 * r * r + l * l) / 12.0
        + 2.0 * (83.0 / 320.0 * hemisphere * r * r + hemisphere * offset * offset);
    let along = cylinder * r * r / 2.0 + 2.0 * (2.0 / 5.0 * hemisphere * r * r);
    (cylinder + 2.0 * hemisphere, across, along)
}

/// Solid box of full edge lengths (x, y, z): principal moments m (y² + z²)/12, ...
fn box_moments(m: f64, [x, y, z]: [f64; 3]) -> [f64; 3] {
    [
        m * (y * y + z * z) / 12.0,
        m * (x * x + z * z) / 12.0,
        m * (x * x + y * y) / 12.0,
    ]
}

#[test]
fn capsules_by_size_and_by_fromto() {
    let m = model("mjcf/geoms.xml");
    let b = body(&m, "capsule_size");
    let (mass, across, along) = capsule(800.0, 0.1, 0.6);
    assert_close(&[b.mass], &[mass], "capsule mass");
    assert_vec(b.com, DVec3::new(0.1, 0.2, 0.3), "capsule com");
    assert_mat(b.inertia, diag([across, across, along]), "capsule inertia");

    let b = body(&m, "capsule_fromto");
    let (mass, across, along) = capsule(1000.0, 0.05, 0.5);
    assert_close(&[b.mass], &[mass], "fromto mass");
    assert_vec(b.com, DVec3::new(0.25, 0.2, 0.0), "fromto com");
    let axis = DVec3::new(0.6, 0.8, 0.0);
    let outer = DMat3::from_cols(axis * axis.x, axis * axis.y, axis * axis.z);
    let want = (DMat3::IDENTITY - outer) * across + outer * along;
    assert_mat(b.inertia, want, "fromto inertia");
}

#[test]
fn boxes_rotated_by_euler_degrees_and_by_fromto() {
    let m = model("mjcf/geoms.xml");
    let b = body(&m, "box_euler");
    assert_eq!(b.mass, 3.0);
    let want = rotated(rz(30f64.to_radians()), box_moments(3.0, [0.2, 0.4, 0.6]));
    assert_mat(b.inertia, want, "box inertia");
    // fromto on a box: square cross-section of half-width size[0], half the length in size[2].
    let b = body(&m, "box_fromto");
    assert_mat(
        b.inertia,
        diag(box_moments(2.0, [0.2, 0.2, 1.0])),
        "box fromto inertia",
    );
}

#[test]
fn cylinder_sphere_and_ellipsoid() {
    let m = model("mjcf/geoms.xml");
    let b = body(&m, "cylinder");
    let (r, l) = (0.15, 0.8);
    let mass = 2000.0 * PI * r * r * l;
    let across = mass * (3.0 * r * r + l * l) / 12.0;
    assert_close(&[b.mass], &[mass], "cylinder mass");
    assert_mat(
        b.inertia,
        diag([across, across, mass * r * r / 2.0]),
        "cylinder inertia",
    );

    let b = body(&m, "sphere_mass");
    assert_eq!(b.mass, 2.5);
    assert_mat(b.inertia, diag([0.4 * 2.5 * 0.04; 3]), "sphere inertia");

    let b = body(&m, "ellipsoid");
    let [x, y, z] = [0.1, 0.2, 0.3];
    let mass = 1000.0 * 4.0 / 3.0 * PI * x * y * z;
    let want = diag([y * y + z * z, x * x + z * z, x * x + y * y]) * (mass / 5.0);
    assert_close(&[b.mass], &[mass], "ellipsoid mass");
    assert_mat(b.inertia, want, "ellipsoid inertia");
}

#[test]
fn two_geoms_combine_by_the_parallel_axis_theorem() {
    let m = model("mjcf/geoms.xml");
    let b = body(&m, "two_geoms");
    let parts = [
        (2.0, DVec3::new(0.3, 0.0, 0.0), diag([0.4 * 2.0 * 0.01; 3])),
        (
            1.0,
            DVec3::new(-0.2, 0.1, 0.0),
            rotated(rx(PI / 2.0), box_moments(1.0, [0.2, 0.2, 0.4])),
        ),
    ];
    let com = (parts[0].1 * 2.0 + parts[1].1) / 3.0;
    let mut want = DMat3::ZERO;
    for (mass, pos, inertia) in parts {
        let d = (pos - com).to_array();
        let mut shift = [[0.0; 3]; 3];
        for (i, row) in shift.iter_mut().enumerate() {
            for (j, entry) in row.iter_mut().enumerate() {
                let delta = if i == j {
                    d.iter().map(|x| x * x).sum()
                } else {
                    0.0
                };
                *entry = mass * (delta - d[i] * d[j]);
            }
        }
        want += inertia + DMat3::from_cols_array_2d(&shift);
    }
    assert_eq!(b.mass, 3.0);
    assert_vec(b.com, com, "combined com");
    assert_mat(b.inertia, want, "combined inertia");
}

#[test]
fn which_geoms_count() {
    let m = model("mjcf/geoms.xml");
    let b = body(&m, "group_filter");
    assert_eq!((b.mass, b.com), (1.0, DVec3::ZERO));
    let b = body(&m, "with_inertial");
    assert_eq!((b.mass, b.com), (4.0, DVec3::new(0.0, 0.0, 0.1)));
    assert_mat(b.inertia, diag([0.1, 0.2, 0.25]), "explicit inertia");
    assert_eq!(
        (body(&m, "carrier").mass, body(&m, "bracket").mass),
        (0.0, 0.0)
    );
    assert_close(
        &[body(&m, "payload").mass],
        &[4.0 / 3.0 * PI],
        "payload mass",
    );
    assert_eq!(body(&m, "static").mass, 0.0);
    assert_eq!(m.sites[0].body, m.body_index("static"));

    let with = |compiler: &str| {
        let xml = format!(
            r#"<mujoco><compiler {compiler}/><worldbody><body><joint/>
               <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
               <geom size="0.5" mass="2"/></body></worldbody></mujoco>"#
        );
        parse(&xml).unwrap().bodies[0].mass
    };
    assert_eq!(with(r#"inertiafromgeom="auto""#), 1.0);
    assert_eq!(with(r#"inertiafromgeom="true""#), 2.0);
    assert_eq!(with(r#"inertiafromgeom="false""#), 1.0);
}

#[test]
fn inertial_orientations_and_full_inertia() {
    let inertial = |attrs: &str| {
        let xml = format!(
            r#"<mujoco><worldbody><body><joint/><inertial pos="0 0 0" mass="1" {attrs}/>
               </body></worldbody></mujoco>"#
        );
        parse(&xml)
            .unwrap_or_else(|e| panic!("{attrs}: {e}"))
            .bodies[0]
            .inertia
    };
    let principal = [0.1, 0.2, 0.25];
    let want = rotated(rz(PI / 2.0), principal);
    assert_mat(
        inertial(r#"diaginertia="0.1 0.2 0.25" euler="0 0 90""#),
        want,
        "euler",
    );
    assert_mat(
        inertial(r#"diaginertia="0.1 0.2 0.25" axisangle="0 0 1 90""#),
        want,
        "axisangle",
    );
    let full = inertial(r#"fullinertia="0.3 0.2 0.25 0.01 -0.02 0.03""#);
    assert_mat(
        full,
        DMat3::from_cols_array(&[0.3, 0.01, -0.02, 0.01, 0.2, 0.03, -0.02, 0.03, 0.25]),
        "full",
    );
}

/// The loader against MuJoCo itself: `mjcf/mujoco/reference.json` holds what MuJoCo 4.0.1
/// compiles the random models beside it into (written by `reference.py` there). MuJoCo's
/// inertia passes through an eigen-decomposition, hence the looser tolerance on it.
#[test]
fn random_models_match_mujoco() {
    use serde_json::Value;
    let text = std::fs::read_to_string(data("mjcf/mujoco/reference.json")).unwrap();
    let reference: Value = serde_json::from_str(&text).unwrap();
    let numbers = |v: &Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let index = |v: &Value| v.as_u64().map(|i| i as usize);
    let rotation = |q: &Value| quat_matrix(numbers(q).try_into().unwrap());
    let rotation_of = |q: DQuat| DMat3::from_quat(q).to_cols_array();
    let models = reference["models"].as_array().unwrap();
    assert_eq!(models.len(), 16);
    for want in models {
        let file = want["file"].as_str().unwrap();
        let m = model(&format!("mjcf/mujoco/{file}"));
        let what = |part: &str, i: usize| format!("{file} {part} {i}");
        assert_close(&[m.timestep], &[want["timestep"].as_f64().unwrap()], file);
        assert_close(&m.gravity.to_array(), &numbers(&want["gravity"]), file);
        let bodies = want["bodies"].as_array().unwrap();
        assert_eq!(m.bodies.len(), bodies.len(), "{file}");
        for (i, (got, b)) in m.bodies.iter().zip(bodies).enumerate() {
            assert_eq!(got.parent, index(&b["parent"]), "{}", what("parent", i));
            assert_close(&got.pos.to_array(), &numbers(&b["pos"]), &what("pos", i));
            let frame = rotation(&b["quat"]).to_cols_array();
            assert_close(&rotation_of(got.quat), &frame, &what("quat", i));
            assert_close(
                &[got.mass],
                &[b["mass"].as_f64().unwrap()],
                &what("mass", i),
            );
            if got.mass > 0.0 {
                assert_close(&got.com.to_array(), &numbers(&b["com"]), &what("com", i));
                let inertia = got.inertia.to_cols_array(); // symmetric: rows = columns
                assert_within(
                    &inertia,
                    &numbers(&b["inertia"]),
                    1e-10,
                    &what("inertia", i),
                );
            }
        }
        let joints = want["joints"].as_array().unwrap();
        assert_eq!(m.joints.len(), joints.len(), "{file}");
        for (i, (got, j)) in m.joints.iter().zip(joints).enumerate() {
            let slide = j["slide"].as_bool().unwrap();
            assert_eq!(got.kind == JointKind::Slide, slide, "{}", what("kind", i));
            assert_eq!(Some(got.body), index(&j["body"]), "{}", what("body", i));
            assert_close(&got.axis.to_array(), &numbers(&j["axis"]), &what("axis", i));
            assert_close(&got.pos.to_array(), &numbers(&j["pos"]), &what("pos", i));
            let scalars = [
                got.reference,
                got.springref,
                got.armature,
                got.damping,
                got.stiffness,
            ];
            let keys = ["ref", "springref", "armature", "damping", "stiffness"];
            for (value, key) in scalars.iter().zip(keys) {
                assert_close(&[*value], &[j[key].as_f64().unwrap()], &what(key, i));
            }
            let range = j["range"].as_array().map(|_| numbers(&j["range"]));
            assert_eq!(
                got.range.is_some(),
                range.is_some(),
                "{}",
                what("limited", i)
            );
            if let (Some(got), Some(range)) = (got.range, range) {
                assert_close(&got, &range, &what("range", i));
            }
        }
        let sites = want["sites"].as_array().unwrap();
        assert_eq!(m.sites.len(), sites.len(), "{file}");
        for (i, (got, s)) in m.sites.iter().zip(sites).enumerate() {
            assert_eq!(got.body, index(&s["body"]), "{}", what("site body", i));
            assert_close(
                &got.pos.to_array(),
                &numbers(&s["pos"]),
                &what("site pos", i),
            );
            let frame = rotation(&s["quat"]).to_cols_array();
            assert_close(&rotation_of(got.quat), &frame, &what("site quat", i));
        }
        let actuators = want["actuators"].as_array().unwrap();
        assert_eq!(m.actuators.len(), actuators.len(), "{file}");
        for (i, (got, a)) in m.actuators.iter().zip(actuators).enumerate() {
            assert_eq!(got.joint(), index(&a["joint"]), "{}", what("actuator", i));
            assert_close(
                &[got.gear],
                &[a["gear"].as_f64().unwrap()],
                &what("gear", i),
            );
            let range = a["ctrlrange"].as_array().map(|_| numbers(&a["ctrlrange"]));
            assert_eq!(
                got.ctrlrange.map(Vec::from),
                range,
                "{}",
                what("ctrlrange", i)
            );
        }
    }
}

// ---------------------------------------------------------------- default classes

#[test]
fn default_classes_cascade() {
    let m = model("mjcf/defaults.xml");
    let joint = |name: &str| &m.joints[m.joint_index(name).unwrap_or_else(|| panic!("{name}"))];
    let passive = |name: &str| {
        (
            joint(name).stiffness,
            joint(name).damping,
            joint(name).armature,
        )
    };
    assert_eq!(passive("a_main"), (0.0, 0.1, 0.01));
    assert_eq!(passive("b_stiff"), (5.0, 0.5, 0.01), "childclass");
    assert_eq!(
        passive("c_stiff"),
        (5.0, 0.5, 0.01),
        "childclass inherited by a nested body"
    );
    assert_eq!(passive("c_stiffer"), (50.0, 0.5, 0.01), "nested class");
    assert_eq!(
        passive("c_own"),
        (9.0, 0.5, 0.01),
        "own attribute over class"
    );
    assert_eq!(
        passive("d_joint"),
        (50.0, 0.5, 0.01),
        "childclass of a nested body"
    );
    let slider = joint("c_slider");
    assert_eq!(
        (slider.kind, slider.axis, slider.range),
        (JointKind::Slide, DVec3::X, Some([-0.5, 0.5]))
    );
    assert_eq!(
        passive("c_slider"),
        (0.0, 0.1, 0.01),
        "class override of childclass"
    );

    let sphere = |r: f64| 500.0 * 4.0 / 3.0 * PI * r * r * r;
    for (name, r) in [("a", 0.1), ("b", 0.2), ("c", 0.1), ("d", 0.1)] {
        assert_close(&[body(&m, name).mass], &[sphere(r)], name);
    }

    let site = |name: &str| &m.sites[m.site_index(name).unwrap()];
    assert_eq!(site("a_site").pos, DVec3::new(0.0, 0.0, 0.5));
    assert_eq!(site("d_site").pos, DVec3::new(0.0, 0.0, 0.25));
    assert_mat(
        DMat3::from_quat(site("d_site").quat),
        rz(1.5),
        "class euler",
    );
    assert_eq!(
        (site("d_main").pos, site("d_main").quat),
        (DVec3::new(0.0, 0.0, 0.5), DQuat::IDENTITY)
    );
    assert_eq!(site("d_own").pos, DVec3::new(0.0, 0.0, 0.25));
    assert_mat(
        DMat3::from_quat(site("d_own").quat),
        rx(PI),
        "own quat replaces class euler",
    );

    let motors: Vec<_> = m
        .actuators
        .iter()
        .map(|a| (a.name.as_str(), a.gear, a.ctrlrange))
        .collect();
    assert_eq!(
        motors,
        [
            ("m_main", 2.0, Some([-1.0, 1.0])),
            ("m_stiffer", 7.0, Some([-1.0, 1.0])),
            ("m_own", 3.0, None),
            ("m_slider", 0.5, Some([-3.0, 3.0])),
        ]
    );
}

// ---------------------------------------------------------------- orientation forms

/// The rotation of a body given `attrs`, under `compiler` settings.
fn frame(compiler: &str, attrs: &str) -> DMat3 {
    let xml = format!(
        r#"<mujoco><compiler {compiler}/><worldbody><body {attrs}><geom size="0.1"/></body>
           </worldbody></mujoco>"#
    );
    DMat3::from_quat(
        parse(&xml)
            .unwrap_or_else(|e| panic!("{attrs}: {e}"))
            .bodies[0]
            .quat,
    )
}

#[test]
fn euler_sequences_degrees_and_radians() {
    let (a, b, c) = (30f64.to_radians(), -45f64.to_radians(), 60f64.to_radians());
    assert_mat(
        frame("", r#"euler="30 -45 60""#),
        rx(a) * ry(b) * rz(c),
        "intrinsic xyz, degrees",
    );
    let radians = r#"angle="radian""#;
    assert_mat(
        frame(radians, r#"euler="0.5 -0.25 1""#),
        rx(0.5) * ry(-0.25) * rz(1.0),
        "radians",
    );
    let extrinsic = r#"eulerseq="XYZ""#;
    assert_mat(
        frame(extrinsic, r#"euler="30 -45 60""#),
        rz(c) * ry(b) * rx(a),
        "extrinsic XYZ",
    );
    let zyx = r#"eulerseq="zyx""#;
    assert_mat(
        frame(zyx, r#"euler="30 -45 60""#),
        rz(a) * ry(b) * rx(c),
        "intrinsic zyx",
    );
    let mixed = r#"eulerseq="zXy""#;
    assert_mat(
        frame(mixed, r#"euler="30 -45 60""#),
        rx(b) * rz(a) * ry(c),
        "mixed zXy",
    );
}

#[test]
fn axisangle_xyaxes_zaxis_and_quat() {
    // Rodrigues: R = cos θ E + sin θ [k]× + (1 − cos θ) k kᵀ.
    let k = DVec3::new(1.0, 1.0, 0.0).normalize();
    let (s, c) = 70f64.to_radians().sin_cos();
    let cross = DMat3::from_cols(
        DVec3::new(0.0, k.z, -k.y),
        DVec3::new(-k.z, 0.0, k.x),
        DVec3::new(k.y, -k.x, 0.0),
    );
    let outer = DMat3::from_cols(k * k.x, k * k.y, k * k.z);
    let want = DMat3::IDENTITY * c + cross * s + outer * (1.0 - c);
    assert_mat(
        frame("", r#"axisangle="1 1 0 70""#),
        want,
        "axisangle degrees",
    );
    assert_mat(
        frame(r#"angle="radian""#, r#"axisangle="0 2 0 0.4""#),
        ry(0.4),
        "axisangle radians",
    );
    // y is made orthogonal to x: (-1, 0.5, 0) loses its x component.
    let want = DMat3::from_cols(DVec3::Y, -DVec3::X, DVec3::Z);
    assert_mat(frame("", r#"xyaxes="0 1 0 -1 0.5 0""#), want, "xyaxes");
    assert_mat(frame("", r#"zaxis="1 0 1""#), ry(PI / 4.0), "zaxis");
    assert_mat(
        frame("", r#"zaxis="0 0 -3""#),
        rx(PI),
        "zaxis antiparallel: half a turn about x",
    );
    assert_mat(
        frame("", r#"quat="2 0 0 2""#),
        rz(PI / 2.0),
        "quat normalized",
    );
}

// ---------------------------------------------------------------- errors

fn error(xml: &str) -> String {
    match parse(xml) {
        Ok(_) => panic!("accepted:\n{xml}"),
        Err(e) => e.to_string(),
    }
}

/// Every case of `tests/data/mjcf/errors.txt` (a document and the texts its error must contain)
/// is refused with those texts: element, attribute, line and reason.
#[test]
fn errors_name_element_attribute_and_line() {
    let cases = std::fs::read_to_string(data("mjcf/errors.txt")).unwrap();
    let mut count = 0;
    for case in cases.split("\n=== ").skip(1) {
        let (title, rest) = case.split_once('\n').unwrap();
        let (xml, expected) = rest.split_once("\n--- ").unwrap();
        let message = error(xml);
        for part in expected.lines().next().unwrap().split(" | ") {
            assert!(
                message.contains(part),
                "{title}: {message:?} lacks {part:?}"
            );
        }
        count += 1;
    }
    assert_eq!(count, 38);
}

#[test]
fn malformed_xml_is_an_xml_error() {
    for xml in [
        "<mujoco><worldbody></mujoco>",
        "",
        "<mujoco",
        "<mujoco a='1' a='2'/>",
        "<mujoco>&bogus;</mujoco>",
    ] {
        match parse(xml) {
            Err(e @ ModelError::Xml { .. }) => {
                assert!(e.to_string().starts_with("malformed XML at line 1"))
            }
            other => panic!("{xml:?}: {other:?}"),
        }
    }
}

#[test]
fn options_flags_and_joint_units() {
    let xml = r#"<mujoco><option timestep="0.005" integrator="RK4" viscosity="0"><flag gravity="disable"/></option>
        <worldbody><body><geom size="0.1"/>
          <joint name="h" range="-90 90" ref="45" springref="180"/>
          <joint name="s" type="slide" range="-90 90" ref="45"/>
          <joint name="free" limited="false" range="-1 1"/>
        </body></worldbody></mujoco>"#;
    let m = parse(xml).unwrap();
    assert_eq!((m.timestep, m.gravity), (0.005, DVec3::ZERO));
    let h = &m.joints[0];
    assert_close(
        &h.range.unwrap(),
        &[-PI / 2.0, PI / 2.0],
        "hinge range in radians",
    );
    assert_close(
        &[h.reference, h.springref],
        &[PI / 4.0, PI],
        "hinge ref in radians",
    );
    assert_eq!(
        (m.joints[1].range, m.joints[1].reference),
        (Some([-90.0, 90.0]), 45.0)
    );
    assert_eq!(m.joints[2].range, None);
    let defaults = parse("<mujoco/>").unwrap();
    assert_eq!(
        (defaults.name.as_str(), defaults.timestep),
        ("MuJoCo Model", 0.002)
    );
    assert_eq!(defaults.gravity, DVec3::new(0.0, 0.0, -9.81));
}

// ---------------------------------------------------------------- fuzz

const SHARED: [&str; 6] = [
    "acrobot.xml",
    "arm7.xml",
    "cartpole.xml",
    "chain5.xml",
    "particle.xml",
    "walker.xml",
];

fn shared_texts() -> Vec<String> {
    SHARED
        .iter()
        .map(|f| std::fs::read_to_string(data(f)).unwrap())
        .collect()
}

/// Whatever parses is a well-formed model: parents first, unit quaternions and axes, finite
/// symmetric inertias, actuators on existing joints.
fn check_invariants(m: &Model) {
    for (i, b) in m.bodies.iter().enumerate() {
        assert!(b.parent.is_none_or(|p| p < i));
        assert!((b.quat.length() - 1.0).abs() < 1e-9 && b.mass >= 0.0 && b.mass.is_finite());
        assert!(
            b.inertia.is_finite()
                && b.inertia.abs_diff_eq(
                    b.inertia.transpose(),
                    1e-9 * b
                        .inertia
                        .abs()
                        .to_cols_array()
                        .iter()
                        .fold(0.0, |a, x| a + x)
                )
        );
    }
    for j in &m.joints {
        assert!(j.body < m.bodies.len() && (j.axis.length() - 1.0).abs() < 1e-9);
        assert!(j.range.is_none_or(|[lo, hi]| lo < hi));
    }
    assert!(m
        .actuators
        .iter()
        .all(|a| a.joint().unwrap() < m.joints.len() && a.gear.is_finite()));
}

#[derive(Clone, Debug)]
enum Edit {
    Delete(prop::sample::Index, usize),
    Duplicate(prop::sample::Index, usize),
    Replace(prop::sample::Index, usize, String),
}

fn edit() -> impl Strategy<Value = Edit> {
    let token = prop::sample::select(vec![
        "<",
        ">",
        "/>",
        "\"",
        "=",
        " ",
        "<body>",
        "</body>",
        "<joint/>",
        "<geom size=\"0.1\"/>",
        "<default>",
        "class=\"a\"",
        "type=\"slide\"",
        "-1",
        "0",
        "1e308",
        "nan",
        "x",
        "quat=\"0 0 0 0\"",
        "fromto=\"0 0 0 0 0 0\"",
        "<inertial pos=\"0 0 0\" mass=\"0\"/>",
        "euler=\"1 2 3\" quat=\"1 0 0 0\"",
    ]);
    prop_oneof![
        (any::<prop::sample::Index>(), 1..40usize).prop_map(|(i, n)| Edit::Delete(i, n)),
        (any::<prop::sample::Index>(), 1..200usize).prop_map(|(i, n)| Edit::Duplicate(i, n)),
        (
            any::<prop::sample::Index>(),
            0..20usize,
            prop::collection::vec(token, 1..4)
        )
            .prop_map(|(i, n, t)| Edit::Replace(i, n, t.concat())),
    ]
}

fn apply(text: &mut String, edit: &Edit) {
    let len = text.len().max(1);
    match edit {
        Edit::Delete(at, n) => {
            let start = at.index(len).min(text.len());
            text.replace_range(start..(start + n).min(text.len()), "");
        }
        Edit::Duplicate(at, n) => {
            let start = at.index(len).min(text.len());
            let copy = text[start..(start + n).min(text.len())].to_string();
            text.insert_str(start, &copy);
        }
        Edit::Replace(at, n, with) => {
            let start = at.index(len).min(text.len());
            text.replace_range(start..(start + n).min(text.len()), with);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_text_never_panics(text in any::<String>()) {
        let _ = parse(&text);
    }

    #[test]
    fn xml_like_text_never_panics(text in "(<mujoco>|<worldbody>|<body( pos=\"[0-9 .-]{0,8}\")?>|</body>|<joint( type=\"(slide|ball)\")?/>|<geom( size=\"[0-9 .e-]{0,6}\")?/>|<default( class=\"a\")?>|</default>|<motor joint=\"[a-z]\"/>|[<>/=\" a-z0-9.-])*") {
        if let Ok(m) = parse(&text) {
            check_invariants(&m);
        }
    }

    #[test]
    fn mutated_shared_models_never_panic(which in 0..6usize, edits in prop::collection::vec(edit(), 1..6)) {
        let mut text = shared_texts().swap_remove(which);
        for e in &edits {
            apply(&mut text, e);
        }
        if let Ok(m) = parse(&text) {
            check_invariants(&m);
        }
    }

    #[test]
    fn random_attribute_values_never_panic(
        which in 0..6usize,
        picks in prop::collection::vec((any::<prop::sample::Index>(), "(-?[0-9]{1,3}(\\.[0-9]{0,3})?(e-?[0-9]{1,3})? ?){0,7}|[a-z]{0,6}|inf|nan"), 1..6),
    ) {
        let mut text = shared_texts().swap_remove(which);
        for (at, value) in &picks {
            let quotes: Vec<usize> = text.match_indices("=\"").map(|(i, _)| i + 2).collect();
            let start = quotes[at.index(quotes.len())];
            let end = start + text[start..].find('"').unwrap();
            text.replace_range(start..end, value);
        }
        if let Ok(m) = parse(&text) {
            check_invariants(&m);
        }
    }
}

// ---------------------------------------------------------------- issue 15: real-model features

/// Includes at the top and in a body, nested and relative to the including file: the included
/// elements are where the `<include>` was, and a note about an included element names its file.
#[test]
fn includes_splice_files_relative_to_the_includer() {
    let m = model("mjcf/include/main.xml");
    assert_eq!(m.timestep, 0.005, "option from parts/options.xml");
    let hinge = &m.joints[m.joint_index("hinge").unwrap()];
    assert_eq!(hinge.damping, 0.5, "default class from an included file");
    assert_eq!(m.bodies[hinge.body].parent, m.body_index("base"));
    let hand = m
        .site_index("hand")
        .expect("site from parts/hand.xml, included by arm.xml");
    assert_eq!(m.sites[hand].body, m.body_index("arm"));
    let note = m.notes.iter().find(|n| n.contains("frictionloss")).unwrap();
    assert!(
        note.starts_with("parts/arm.xml, line 3, column 5: <joint> 'hinge': frictionloss ignored"),
        "{note}"
    );
}

/// An error inside an included file names that file, its line and column; a cycle is refused
/// at the `<include>` that closes it.
#[test]
fn include_errors_name_the_included_file() {
    let path = data("mjcf/include/bad_main.xml");
    let e = load(&path).unwrap_err();
    assert!(matches!(e, ModelError::Included { .. }), "{e:?}");
    let message = e.in_file(&path);
    assert!(
        message.starts_with("parts/bad_part.xml:4:12: <joint> attribute 'dampnig'"),
        "{message}"
    );
    let path = data("mjcf/include/cycle_a.xml");
    let message = load(&path).unwrap_err().in_file(&path);
    assert!(
        message.contains("cycle_b.xml:3:3: <include> attribute 'file': include cycle"),
        "{message}"
    );
}

/// A string's includes resolve against the current directory (the crate root under cargo).
#[test]
fn parse_resolves_includes_against_the_current_directory() {
    let m = parse(
        r#"<mujoco><worldbody><body><joint/><geom size="0.1"/>
           <include file="tests/data/mjcf/include/parts/hand.xml"/></body></worldbody></mujoco>"#,
    )
    .unwrap();
    assert_eq!(m.sites.len(), 1);
}

/// `<compiler settotalmass>` scales every body's mass and inertia by the same factor
/// (MuJoCo's mj_setTotalmass).
#[test]
fn settotalmass_scales_masses_and_inertias() {
    let body = r#"<worldbody><body name="a"><joint/><geom size="0.1"/>
        <body name="b" pos="0 0 -1"><joint/><geom type="box" size="0.1 0.2 0.3"/></body>
        </body></worldbody></mujoco>"#;
    let plain = parse(&format!("<mujoco>{body}")).unwrap();
    let scaled = parse(&format!(r#"<mujoco><compiler settotalmass="7"/>{body}"#)).unwrap();
    assert_close(&[scaled.total_mass()], &[7.0], "total mass");
    let factor = 7.0 / plain.total_mass();
    for (p, s) in plain.bodies.iter().zip(&scaled.bodies) {
        assert_close(&[s.mass], &[p.mass * factor], "mass");
        assert_mat(s.inertia, p.inertia * factor, "inertia");
        assert_vec(s.com, p.com, "centre of mass");
    }
}

/// Fixed tendons: coefficients, springlength forms (none: the length at springref; one
/// number; a dead band), defaults, the spring and damper flags; limits and friction noted.
#[test]
fn fixed_tendons_and_their_spring_lengths() {
    let xml = r#"<mujoco><option><flag damper="disable"/></option>
        <default><tendon stiffness="2" damping="1"/></default>
        <worldbody><body><joint name="a" springref="0.5" ref="0.2"/><geom size="0.1"/>
          <body><joint name="b" type="slide" springref="0.25"/><geom size="0.1"/></body>
        </body></worldbody>
        <tendon>
          <fixed name="rest" armature="0.1"><joint joint="a" coef="2"/><joint joint="b" coef="-1"/></fixed>
          <fixed name="one" springlength="0.3" range="-1 1" frictionloss="0.5"><joint joint="a" coef="1"/></fixed>
          <fixed name="band" springlength="-0.1 0.2" stiffness="4"><joint joint="b" coef="3"/></fixed>
        </tendon>
        <actuator><motor tendon="band" gear="2"/></actuator></mujoco>"#;
    let m = parse(xml).unwrap();
    let names: Vec<&str> = m.tendons.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, ["rest", "one", "band"]);
    let (a, b) = (m.joint_index("a").unwrap(), m.joint_index("b").unwrap());
    let rest = &m.tendons[0];
    assert_eq!(rest.joints, vec![(a, 2.0), (b, -1.0)]);
    // 2 · 0.5 − 0.25, in radians for the hinge's springref (degrees by default).
    let length = 2.0 * 0.5f64.to_radians() - 0.25;
    assert_close(
        &rest.springlength,
        &[length, length],
        "springlength at springref",
    );
    assert_eq!(
        (rest.stiffness, rest.damping, rest.armature),
        (2.0, 0.0, 0.1)
    );
    assert_eq!(m.tendons[1].springlength, [0.3, 0.3]);
    assert_eq!(
        (m.tendons[2].springlength, m.tendons[2].stiffness),
        ([-0.1, 0.2], 4.0)
    );
    assert_eq!(
        m.actuators[0].transmission,
        dircol::model::Transmission::Tendon(2)
    );
    let b_column: Vec<f64> = m.actuation_matrix();
    assert_eq!(
        b_column,
        vec![0.0, 6.0],
        "coef · gear on the tendon's joint"
    );
    let notes = m.notes.join("\n");
    assert!(
        notes.contains("<fixed> 'one': range (tendon limit) ignored"),
        "{notes}"
    );
    assert!(
        notes.contains("<fixed> 'one': frictionloss ignored"),
        "{notes}"
    );
}

/// Actuator shortcuts as MuJoCo rewrites them: `<position>` (kp, kv, timeconst), `<velocity>`,
/// `<general>` with a class default shared across kinds, and `<motor>` resetting the gain.
#[test]
fn actuator_shortcuts_and_their_force_laws() {
    use dircol::model::Activation;
    let xml = r#"<mujoco>
        <default><general gainprm="5" biastype="affine" biasprm="1 -5 -0.5" dyntype="filter" dynprm="0.2"/>
          <default class="servo"><position kp="10" kv="1" timeconst="0.05"/></default>
        </default>
        <worldbody><body><joint name="j" range="-1 3"/><geom size="0.1"/></body></worldbody>
        <actuator>
          <general name="g" joint="j"/>
          <position name="p" joint="j" class="servo"/>
          <position name="inherit" joint="j" kp="3" inheritrange="0.5"/>
          <velocity name="v" joint="j" kv="4" gear="2"/>
          <motor name="m" joint="j"/>
        </actuator></mujoco>"#;
    let m = parse(xml).unwrap();
    let laws: Vec<(f64, [f64; 3], Activation)> = m
        .actuators
        .iter()
        .map(|a| (a.gain, a.bias, a.activation))
        .collect();
    let filter = Activation::Filter { timeconst: 0.2 };
    assert_eq!(laws[0], (5.0, [1.0, -5.0, -0.5], filter));
    let exact = Activation::FilterExact { timeconst: 0.05 };
    assert_eq!(laws[1], (10.0, [1.0, -10.0, -1.0], exact));
    assert_eq!(
        laws[2],
        (3.0, [1.0, -3.0, -0.5], filter),
        "keeps the class's dynamics"
    );
    assert_close(
        &m.actuators[2].ctrlrange.unwrap(),
        &[
            1.0f64.to_radians() - 1.0f64.to_radians(),
            2.0f64.to_radians(),
        ],
        "inheritrange: the joint range about its centre, halved",
    );
    assert_eq!(laws[3], (4.0, [0.0, 0.0, -4.0], Activation::None));
    assert_eq!(
        laws[4],
        (1.0, [0.0; 3], Activation::None),
        "a motor has no bias"
    );
    assert!(m.actuators[4].is_plain_motor());
    assert_eq!(m.actuation_matrix(), vec![5.0, 10.0, 3.0, 8.0, 1.0]);
}

/// Fluid forces are refused with a message naming them; frictionloss and the sections a Model
/// does not hold are accepted and noted once each, with their line.
#[test]
fn fluids_read_and_unmodelled_physics_noted() {
    let m =
        parse(r#"<mujoco><option density="1.2" viscosity="0.1" wind="1 0 0"/></mujoco>"#).unwrap();
    let fluid = dircol::model::Fluid {
        density: 1.2,
        viscosity: 0.1,
        wind: DVec3::X,
    };
    assert_eq!(m.fluid, fluid);
    let m = parse(
        r#"<mujoco>
        <worldbody><body><joint name="a" frictionloss="1"/><joint name="b" frictionloss="1"/>
          <geom size="0.1"/></body></worldbody>
        <equality><joint joint1="a" joint2="b"/></equality>
        <sensor><jointpos joint="a"/></sensor>
        <keyframe><key qpos="0 0"/></keyframe>
        </mujoco>"#,
    )
    .unwrap();
    let notes = m.notes.join("\n");
    for expected in [
        "line 2, column 26: <joint> 'a': frictionloss ignored (dry friction is not in the smooth \
         dynamics) (and 1 more like it)",
        "line 4, column 9: <equality>: equality constraints ignored",
        "line 5, column 9: <sensor>",
        "line 6, column 9: <keyframe>",
        "<geom> '': contacts ignored",
    ] {
        assert!(notes.contains(expected), "{expected:?} not in:\n{notes}");
    }
}

/// A model without joints loads (dm_control's lqr has none until its generator adds them).
#[test]
fn a_model_without_joints_loads() {
    let m = parse(r#"<mujoco><worldbody><geom type="plane" size="1 1 1"/></worldbody></mujoco>"#)
        .unwrap();
    assert_eq!((m.nq(), m.nv(), m.nu()), (0, 0, 0));
}
