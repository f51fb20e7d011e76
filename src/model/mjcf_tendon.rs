//! MJCF `<tendon>`: fixed tendons (`<fixed>` with `<joint joint coef>`) into
//! [`super::Tendon`], with MuJoCo's passive spring (dead band `springlength`), damper and
//! armature; spatial tendons accepted only when they exert no smooth force.

use roxmltree::Node;

use super::mjcf::Flags;
use super::mjcf_actuator::TendonNames;
use super::mjcf_attrs::{elements, invalid, line_of, tag, Attrs, Count, Notes, Result};
use super::mjcf_body::refuse_element;
use super::mjcf_defaults::Defaults;
use super::mjcf_schema::{self as schema, with_name_and_class};
use super::{Joint, Tendon};

/// What reading the tendon sections needs from the rest of the model.
pub(super) struct TendonContext<'a> {
    pub(crate) joints: &'a [Joint],
    pub(crate) defaults: &'a Defaults,
    pub(crate) flags: &'a Flags,
    pub(crate) autolimits: bool,
    pub(crate) notes: &'a Notes,
}

/// Read one `<tendon>` section into `tendons` (fixed ones) and `names` (all).
pub(super) fn read_tendons(
    node: Node,
    context: &TendonContext,
    tendons: &mut Vec<Tendon>,
    names: &mut TendonNames,
) -> Result<()> {
    Attrs::new(node, &[])?;
    let known = with_name_and_class(schema::TENDON_DEFAULT);
    for child in elements(node) {
        let kind = tag(child)?;
        if kind != "fixed" && kind != "spatial" {
            return Err(refuse_element(child, kind));
        }
        let own = Attrs::new(child, &known)?;
        let class =
            context
                .defaults
                .class(own.str("class").unwrap_or("main"), kind, "class", own.line)?;
        let attrs = own.with_defaults(&class.tendon);
        let name = attrs.str("name").unwrap_or_default().to_string();
        if !name.is_empty() && names.fixed.iter().chain(&names.spatial).any(|n| *n == name) {
            let message = format!("repeated tendon name '{name}'");
            return Err(attrs.invalid(Some("name"), message));
        }
        let stiffness = linear_coefficient(&attrs, "stiffness")?;
        let damping = linear_coefficient(&attrs, "damping")?;
        let armature = attrs.non_negative_or("armature", 0.0)?;
        if attrs
            .limits("actuatorfrclimited", "actuatorfrcrange", context.autolimits)?
            .is_some()
        {
            let reason = "tendon actuator force limits are not supported";
            return Err(attrs.unsupported(Some("actuatorfrcrange"), reason));
        }
        note_ignored(&attrs, kind, &name, context)?;
        let stiffness = if context.flags.spring { stiffness } else { 0.0 };
        let damping = if context.flags.damper { damping } else { 0.0 };
        if kind == "spatial" {
            if stiffness > 0.0 || damping > 0.0 || armature > 0.0 {
                let reason = "spatial tendons with stiffness, damping or armature are not \
                              supported (only fixed tendons exert forces here)";
                return Err(attrs.unsupported(None, reason));
            }
            context.notes.add(
                "spatial",
                attrs.line,
                format!(
                    "<spatial> '{name}': spatial tendon ignored (no stiffness, damping or \
                     armature: it exerts no smooth force)"
                ),
            );
            names.spatial.push(name);
            continue;
        }
        let joints = fixed_path(child, context.joints)?;
        if joints.is_empty() {
            return Err(attrs.invalid(None, "a fixed tendon needs at least one <joint>"));
        }
        // MuJoCo (mj_setConst): springlength "-1 -1", the default, is the length at
        // qpos_spring (each joint at its springref).
        let springlength = match attrs.floats("springlength", Count::UpTo(2))?.as_deref() {
            None | Some([-1.0]) | Some([-1.0, -1.0]) => {
                let length: f64 = joints
                    .iter()
                    .map(|&(j, coef)| coef * context.joints[j].springref)
                    .sum();
                [length, length]
            }
            Some([x]) => [*x, *x],
            Some([lo, hi]) if lo > hi => {
                let message = "springlength[0] must not be larger than springlength[1]";
                return Err(attrs.invalid(Some("springlength"), message));
            }
            Some(&[lo, hi]) => [lo, hi],
            Some(_) => unreachable!("at most two numbers"),
        };
        let limit = attrs.limits("limited", "range", context.autolimits)?;
        names.fixed.push(name.clone());
        names.limits.push(limit);
        names.extents.push(extent(&joints, context.joints, limit));
        tendons.push(Tendon {
            name,
            joints,
            stiffness,
            springlength,
            damping,
            armature,
        });
    }
    Ok(())
}

/// The lengths a fixed tendon can take within its joints' limits and its own: `None` when a
/// joint is unlimited.
fn extent(path: &[(usize, f64)], joints: &[Joint], limit: Option<[f64; 2]>) -> Option<[f64; 2]> {
    let mut span = [0.0, 0.0];
    for &(j, coef) in path {
        let [lo, hi] = joints[j].range?;
        span[0] += (coef * lo).min(coef * hi);
        span[1] += (coef * lo).max(coef * hi);
    }
    Some(match limit {
        Some([lo, hi]) => [span[0].max(lo), span[1].min(hi)],
        None => span,
    })
}

/// The linear coefficient of a `stiffness` or `damping` attribute; MuJoCo 4 lets it carry
/// polynomial terms after the first number, which are refused unless zero.
fn linear_coefficient(attrs: &Attrs, name: &str) -> Result<f64> {
    let Some(values) = attrs.floats(name, Count::UpTo(8))? else {
        return Ok(0.0);
    };
    if values[1..].iter().any(|v| *v != 0.0) {
        let reason = format!("polynomial tendon {name} (more than one number) is not supported");
        return Err(attrs.unsupported(Some(name), reason));
    }
    if values[0] < 0.0 {
        return Err(attrs.invalid(Some(name), "must not be negative"));
    }
    Ok(values[0])
}

/// Limits and dry friction of a tendon: accepted, noted as ignored.
fn note_ignored(attrs: &Attrs, kind: &str, name: &str, context: &TendonContext) -> Result<()> {
    if context.flags.limit
        && attrs
            .limits("limited", "range", context.autolimits)?
            .is_some()
    {
        context.notes.add(
            "tendon range",
            attrs.line,
            format!(
                "<{kind}> '{name}': range (tendon limit) ignored (no constraints in the smooth \
                 dynamics)"
            ),
        );
    }
    if attrs.f64_or("frictionloss", 0.0)? > 0.0 {
        context.notes.add(
            "tendon frictionloss",
            attrs.line,
            format!(
                "<{kind}> '{name}': frictionloss ignored (dry friction is not in the smooth \
                 dynamics)"
            ),
        );
    }
    Ok(())
}

/// The `<joint joint coef>` children of a `<fixed>`: (joint index, coefficient).
fn fixed_path(node: Node, joints: &[Joint]) -> Result<Vec<(usize, f64)>> {
    let mut path = Vec::new();
    for child in elements(node) {
        let kind = tag(child)?;
        if kind != "joint" {
            let message = "a fixed tendon holds only <joint> elements";
            return Err(invalid(kind, None, line_of(child), message));
        }
        let attrs = Attrs::new(child, &["joint", "coef"])?;
        let Some(wanted) = attrs.str("joint") else {
            return Err(attrs.invalid(None, "missing attribute 'joint'"));
        };
        let coef = attrs
            .f64("coef")?
            .ok_or_else(|| attrs.invalid(None, "missing attribute 'coef'"))?;
        let j = joints
            .iter()
            .position(|j| !j.name.is_empty() && j.name == wanted)
            .ok_or_else(|| attrs.invalid(Some("joint"), format!("unknown joint '{wanted}'")))?;
        if !joints[j].kind.is_scalar() {
            let message = "a fixed tendon can only use hinge and slide joints";
            return Err(attrs.invalid(Some("joint"), message));
        }
        path.push((j, coef));
    }
    Ok(path)
}
