//! Real models against MuJoCo 4.1 (tests/data/reference/{ant,quadruped,floating_tendons}.json,
//! written by tools/references.py): gymnasium's ant (a free joint), dm_control's quadruped
//! (`<include>`, a free joint, fixed tendons, tendon actuators with activation dynamics and an
//! affine bias) and dircol's own floating_tendons (free and ball joints, fixed tendons with
//! springs, dead bands, dampers and armature). τ (mj_inverse, constraints disabled), the mass
//! matrix (mj_fullM), the bias force and every site's position and Jacobian (mj_jacSite) agree
//! to 1e-9 relative (1e-10 absolute near zero); the compiled actuators' force laws agree.

mod support;

use dircol::model::{Activation, Model};
use serde_json::Value;
use support::{check, numbers};

fn reference(name: &str) -> (Model, Value) {
    let root = env!("CARGO_MANIFEST_DIR");
    let text = std::fs::read_to_string(format!("{root}/tests/data/reference/{name}.json")).unwrap();
    let reference: Value = serde_json::from_str(&text).unwrap();
    let path = format!("{root}/{}", reference["model"].as_str().unwrap());
    let model = dircol::model::load(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let count = |key: &str| reference[key].as_u64().unwrap() as usize;
    assert_eq!(
        (count("nq"), count("nv"), count("nu")),
        (model.nq(), model.nv(), model.nu()),
        "{name}: nq, nv, nu"
    );
    (model, reference)
}

/// Every sample of `name`'s reference: τ, M, bias, site positions and Jacobians.
fn agrees_with_mujoco(name: &str) {
    let (model, reference) = reference(name);
    assert!(support::check_samples(name, &model, &reference) > 0);
}

#[test]
fn gymnasium_ant_agrees_with_mujoco() {
    agrees_with_mujoco("ant");
}

#[test]
fn dm_control_quadruped_with_includes_and_tendons_agrees_with_mujoco() {
    agrees_with_mujoco("quadruped");
}

#[test]
fn free_ball_and_tendon_springs_agree_with_mujoco() {
    agrees_with_mujoco("floating_tendons");
}

/// The loader's actuators are MuJoCo's compiled ones: gear, gain, affine bias, activation
/// dynamics and control range (defaults shared across actuator kinds, shortcuts' rewriting).
#[test]
fn actuator_force_laws_match_mujoco() {
    for name in ["ant", "quadruped", "floating_tendons"] {
        let (model, reference) = reference(name);
        let wanted = reference["actuators"].as_array().unwrap();
        for (act, want) in model.actuators.iter().zip(wanted) {
            let what = format!("{name} actuator {}", act.name);
            let wanted_name = want["name"].as_str().unwrap_or_default();
            if !wanted_name.is_empty() {
                assert_eq!(act.name, wanted_name, "{what}");
            }
            check(
                &format!("{what} gear"),
                &[act.gear],
                &[want["gear"].as_f64().unwrap()],
            );
            check(
                &format!("{what} gain"),
                &[act.gain],
                &[want["gain"].as_f64().unwrap()],
            );
            check(&format!("{what} bias"), &act.bias, &numbers(&want["bias"]));
            let timeconst = want["timeconst"].as_f64().unwrap();
            let activation = match want["dyntype"].as_str().unwrap() {
                "none" => Activation::None,
                "filter" => Activation::Filter { timeconst },
                "filterexact" => Activation::FilterExact { timeconst },
                "integrator" => Activation::Integrator,
                other => panic!("{what}: dyntype {other}"),
            };
            assert_eq!(act.activation, activation, "{what}");
            let range = want["ctrlrange"]
                .as_array()
                .map(|_| numbers(&want["ctrlrange"]));
            assert_eq!(act.ctrlrange.map(|r| r.to_vec()), range, "{what} ctrlrange");
        }
        assert_eq!(model.actuators.len(), wanted.len(), "{name}");
    }
}

/// What the quadruped has and dircol does not model is noted once each, with its place; the
/// notes about the included files name them.
#[test]
fn quadruped_notes_what_it_ignores() {
    let (model, _) = reference("quadruped");
    let notes = model.notes.join("\n");
    for expected in ["<equality>", "<sensor>", "<geom>", "line "] {
        assert!(notes.contains(expected), "{expected} not in:\n{notes}");
    }
    assert!(
        notes.contains("\ncommon/visual.xml, line 2, column 3: <visual>"),
        "the included asset section names its file:\n{notes}"
    );
    let geoms = model.notes.iter().filter(|n| n.contains("<geom>")).count();
    assert_eq!(geoms, 1, "one note for all geoms:\n{notes}");
}

/// `dircol inverse` on a free-floating model: q rows take nq numbers (v and a nv), the output
/// names the dofs and has nv-sized τ and an nv × nv mass matrix, the notes go to stderr once,
/// and a q row of nv numbers is refused with the count the model needs.
#[test]
fn dircol_inverse_takes_nq_numbers_and_names_the_dofs() {
    let (model, reference) = reference("quadruped");
    let sample = &reference["samples"][0];
    let dir = std::env::temp_dir().join(format!("dircol-real-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run = |input: &Value| {
        let path = dir.join("samples.json");
        std::fs::write(&path, input.to_string()).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_dircol"))
            .args(["inverse", "--model"])
            .arg(format!(
                "{}/{}",
                env!("CARGO_MANIFEST_DIR"),
                reference["model"].as_str().unwrap()
            ))
            .arg("--input")
            .arg(&path)
            .output()
            .unwrap();
        let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
        (out.status.code(), text(&out.stdout), text(&out.stderr))
    };
    let pick = |s: &Value| serde_json::json!({"q": s["q"], "v": s["v"], "a": s["a"]});
    let (code, stdout, stderr) = run(&serde_json::json!({"samples": [pick(sample)]}));
    assert_eq!(code, Some(0), "{stderr}");
    let out: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(out["nq"], 30);
    assert_eq!(out["nv"], 28);
    let dofs: Vec<&str> = out["dofs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d.as_str().unwrap())
        .collect();
    assert_eq!(dofs, model.dof_names());
    assert_eq!(
        dofs[..6],
        ["root:tx", "root:ty", "root:tz", "root:rx", "root:ry", "root:rz"]
    );
    let got = &out["samples"][0];
    check("cli tau", &numbers(&got["tau"]), &numbers(&sample["tau"]));
    check(
        "cli M",
        &numbers(&got["mass_matrix"]),
        &numbers(&sample["mass_matrix"]),
    );
    assert_eq!(stderr.matches("<equality>").count(), 1, "{stderr}");
    let mut short = pick(sample);
    short["q"] = short["v"].clone();
    let (code, _, stderr) = run(&serde_json::json!({"samples": [short]}));
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("samples[0].q has 28 numbers, the model needs 30"),
        "{stderr}"
    );
}
