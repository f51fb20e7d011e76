//! A [`Model`] written back as MJCF: the body tree with its frames, joints, inertials and
//! sites, the fixed tendons and the actuators, everything [`super::load`] reads into a model
//! with the same dynamics. There are no geoms (the model holds none), so MuJoCo and dircol
//! both take the inertials as written (`inertiafromgeom="false"`).

use super::{Activation, JointKind, Model, Transmission};
use glam::{DQuat, DVec3};
use std::fmt::Write;

/// The model as an MJCF document (angles in radians).
pub fn to_mjcf(model: &Model) -> String {
    let mut out = String::new();
    let g = model.gravity;
    let _ = writeln!(out, "<mujoco model=\"{}\">", escape(&model.name));
    out.push_str("  <compiler angle=\"radian\" autolimits=\"true\" inertiafromgeom=\"false\"/>\n");
    let _ = write!(
        out,
        "  <option timestep=\"{}\" gravity=\"{}\"",
        model.timestep,
        vec3(g)
    );
    if model.fluid.is_active() {
        let f = model.fluid;
        let _ = write!(
            out,
            " density=\"{}\" viscosity=\"{}\" wind=\"{}\"",
            f.density,
            f.viscosity,
            vec3(f.wind)
        );
    }
    out.push_str("/>\n  <worldbody>\n");
    for site in model.sites.iter().filter(|s| s.body.is_none()) {
        site_line(&mut out, 2, &site.name, site.pos, site.quat);
    }
    for (b, body) in model.bodies.iter().enumerate() {
        if body.parent.is_none() {
            write_body(&mut out, model, b, 2);
        }
    }
    out.push_str("  </worldbody>\n");
    if !model.tendons.is_empty() {
        out.push_str("  <tendon>\n");
        for t in &model.tendons {
            let [lo, hi] = t.springlength;
            let _ = writeln!(
                out,
                "    <fixed name=\"{}\" stiffness=\"{}\" springlength=\"{lo} {hi}\" \
                 damping=\"{}\" armature=\"{}\">",
                escape(&t.name),
                t.stiffness,
                t.damping,
                t.armature
            );
            for &(j, coef) in &t.joints {
                let _ = writeln!(
                    out,
                    "      <joint joint=\"{}\" coef=\"{coef}\"/>",
                    escape(&model.joints[j].name)
                );
            }
            out.push_str("    </fixed>\n");
        }
        out.push_str("  </tendon>\n");
    }
    if !model.actuators.is_empty() {
        out.push_str("  <actuator>\n");
        for a in &model.actuators {
            let target = match a.transmission {
                Transmission::Joint(j) => format!("joint=\"{}\"", escape(&model.joints[j].name)),
                Transmission::Tendon(t) => {
                    format!("tendon=\"{}\"", escape(&model.tendons[t].name))
                }
            };
            let _ = write!(
                out,
                "    <general name=\"{}\" {target} gear=\"{}\"",
                escape(&a.name),
                a.gear,
            );
            if a.muscle.is_none() {
                let _ = write!(out, " gainprm=\"{}\"", a.gain);
            }
            if a.bias != [0.0; 3] {
                let [b0, b1, b2] = a.bias;
                let _ = write!(out, " biastype=\"affine\" biasprm=\"{b0} {b1} {b2}\"");
            }
            match a.activation {
                Activation::None => {}
                Activation::Filter { timeconst } => {
                    let _ = write!(out, " dyntype=\"filter\" dynprm=\"{timeconst}\"");
                }
                Activation::FilterExact { timeconst } => {
                    let _ = write!(out, " dyntype=\"filterexact\" dynprm=\"{timeconst}\"");
                }
                Activation::Integrator => out.push_str(" dyntype=\"integrator\""),
                Activation::Muscle {
                    activation,
                    deactivation,
                    smoothing,
                } => {
                    let _ = write!(
                        out,
                        " dyntype=\"muscle\" dynprm=\"{activation} {deactivation} {smoothing}\""
                    );
                }
            }
            if let Some(m) = &a.muscle {
                let prm = format!(
                    "{} {} {} {} {} {} {} {} {}",
                    m.range[0],
                    m.range[1],
                    m.force,
                    m.scale,
                    m.lmin,
                    m.lmax,
                    m.vmax,
                    m.fpmax,
                    m.fvmax
                );
                let [lo, hi] = m.lengthrange;
                let _ = write!(
                    out,
                    " gaintype=\"muscle\" biastype=\"muscle\" gainprm=\"{prm}\" biasprm=\"{prm}\" \
                     lengthrange=\"{lo} {hi}\""
                );
            }
            if let Some([lo, hi]) = a.ctrlrange {
                let _ = write!(out, " ctrllimited=\"true\" ctrlrange=\"{lo} {hi}\"");
            }
            if let Some([lo, hi]) = a.forcerange {
                let _ = write!(out, " forcelimited=\"true\" forcerange=\"{lo} {hi}\"");
            }
            out.push_str("/>\n");
        }
        out.push_str("  </actuator>\n");
    }
    out.push_str("</mujoco>\n");
    out
}

fn write_body(out: &mut String, model: &Model, b: usize, depth: usize) {
    let body = &model.bodies[b];
    let pad = "  ".repeat(depth);
    let _ = writeln!(
        out,
        "{pad}<body name=\"{}\" pos=\"{}\" quat=\"{}\">",
        escape(&body.name),
        vec3(body.pos),
        quat(body.quat)
    );
    for &j in &body.joints {
        let joint = &model.joints[j];
        let name = escape(&joint.name);
        if joint.kind == JointKind::Free {
            let _ = writeln!(out, "{pad}  <freejoint name=\"{name}\"/>");
            continue;
        }
        let _ = write!(
            out,
            "{pad}  <joint name=\"{name}\" type=\"{}\" pos=\"{}\"",
            joint.kind.as_str(),
            vec3(joint.pos)
        );
        if joint.kind.is_scalar() {
            let _ = write!(
                out,
                " axis=\"{}\" ref=\"{}\" springref=\"{}\" stiffness=\"{}\"",
                vec3(joint.axis),
                joint.reference,
                joint.springref,
                joint.stiffness
            );
        }
        let _ = write!(
            out,
            " armature=\"{}\" damping=\"{}\"",
            joint.armature, joint.damping
        );
        if let Some([lo, hi]) = joint.range {
            let _ = write!(out, " limited=\"true\" range=\"{lo} {hi}\"");
        }
        out.push_str("/>\n");
    }
    if body.mass > 0.0 {
        let i = body.inertia;
        let c = |r: usize, k: usize| i.col(k)[r];
        let _ = writeln!(
            out,
            "{pad}  <inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{} {} {} {} {} {}\"/>",
            vec3(body.com),
            body.mass,
            c(0, 0),
            c(1, 1),
            c(2, 2),
            c(0, 1),
            c(0, 2),
            c(1, 2)
        );
    }
    for site in model.sites.iter().filter(|s| s.body == Some(b)) {
        site_line(out, depth + 1, &site.name, site.pos, site.quat);
    }
    for (child, c) in model.bodies.iter().enumerate() {
        if c.parent == Some(b) {
            write_body(out, model, child, depth + 1);
        }
    }
    let _ = writeln!(out, "{pad}</body>");
}

fn site_line(out: &mut String, depth: usize, name: &str, pos: DVec3, q: DQuat) {
    let _ = writeln!(
        out,
        "{}<site name=\"{}\" pos=\"{}\" quat=\"{}\"/>",
        "  ".repeat(depth),
        escape(name),
        vec3(pos),
        quat(q)
    );
}

/// Numbers as Rust prints f64: the shortest text that reads back to the same value.
fn vec3(v: DVec3) -> String {
    format!("{} {} {}", v.x, v.y, v.z)
}

/// MJCF's (w, x, y, z).
fn quat(q: DQuat) -> String {
    format!("{} {} {} {}", q.w, q.x, q.y, q.z)
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
