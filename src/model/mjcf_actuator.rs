//! MJCF actuators: `<motor>`, `<general>`, `<position>` and `<velocity>` on hinge and slide
//! joints and on fixed tendons, with MuJoCo's semantics.
//!
//! MuJoCo keeps one actuator default per class (an `mjsActuator`); each shortcut element, in a
//! `<default>` or in `<actuator>`, starts from its class's and rewrites it as `mjs_setToMotor`,
//! `mjs_setToPosition` and `mjs_setToVelocity` do (`user_api.cc`). [`ActuatorSpec`] is that
//! state. The compiled actuator's force is MuJoCo's
//!
//! ```text
//! force = gainprm[0] · (ctrl or act) + biasprm[0] + biasprm[1] · L + biasprm[2] · dL/dt
//! ```
//!
//! with L the actuator length (gear times the joint position or tendon length); any other gain
//! or bias type, and activation dynamics other than none, filter, filterexact and integrator,
//! are refused.

use roxmltree::Node;

use super::mjcf::Compiler;
use super::mjcf::LengthRangeOptions;
use super::mjcf_attrs::{elements, invalid, line_of, tag, AttrMap, Attrs, Count, Notes, Result};
use super::mjcf_body::refuse_element;
use super::mjcf_defaults::Defaults;
use super::mjcf_schema as schema;
use super::{Activation, Actuator, Joint, Muscle, Transmission};

/// MuJoCo's `mjNDYN`, `mjNGAIN`, `mjNBIAS`.
const NPRM: usize = 10;

/// An actuator as a default class or an element leaves it (MuJoCo's `mjsActuator`, the fields
/// that matter here). The attributes shared by all kinds stay as text in `attrs`.
#[derive(Clone, Debug)]
pub(super) struct ActuatorSpec {
    pub(crate) attrs: AttrMap,
    dyntype: &'static str,
    gaintype: &'static str,
    biastype: &'static str,
    dynprm: [f64; NPRM],
    gainprm: [f64; NPRM],
    biasprm: [f64; NPRM],
    inheritrange: f64,
}

impl Default for ActuatorSpec {
    /// MuJoCo's defaults: a unit-gain motor.
    fn default() -> Self {
        let mut gainprm = [0.0; NPRM];
        gainprm[0] = 1.0;
        ActuatorSpec {
            attrs: AttrMap::new(),
            dyntype: "none",
            gaintype: "fixed",
            biastype: "none",
            dynprm: dynprm_default(),
            gainprm,
            biasprm: [0.0; NPRM],
            inheritrange: 0.0,
        }
    }
}

/// MuJoCo's default `dynprm`: a time constant of 1.
fn dynprm_default() -> [f64; NPRM] {
    let mut dynprm = [0.0; NPRM];
    dynprm[0] = 1.0;
    dynprm
}

/// Whether `kind` is an actuator element this loader reads.
pub(super) fn is_supported(kind: &str) -> bool {
    matches!(
        kind,
        "motor" | "general" | "position" | "velocity" | "muscle"
    )
}

/// The attributes an actuator of `kind` may carry (in `<default>` when `in_default`).
pub(super) fn known_attributes(kind: &str, in_default: bool) -> Vec<&'static str> {
    let mut known = schema::ACTUATOR_COMMON.to_vec();
    known.extend(schema::actuator_specific(kind));
    if !in_default {
        known.extend(schema::ACTUATOR_TARGETS);
    }
    known
}

impl ActuatorSpec {
    /// Apply element `attrs` of `kind` (motor, general, position, velocity) on top of this
    /// spec, as MuJoCo's reader does.
    pub(crate) fn apply(&mut self, kind: &str, attrs: &Attrs) -> Result<()> {
        for name in schema::ACTUATOR_COMMON
            .iter()
            .chain(schema::actuator_specific("general"))
        {
            if let Some(value) = attrs.map.get(*name) {
                self.attrs.insert(name.to_string(), value.clone());
            }
        }
        match kind {
            "general" => {
                let dyn_types = [
                    "none",
                    "integrator",
                    "filter",
                    "filterexact",
                    "muscle",
                    "user",
                    "pid",
                ];
                if let Some(t) = attrs.keyword("dyntype", &dyn_types)? {
                    self.dyntype = t;
                }
                let gain_types = ["fixed", "affine", "muscle", "user", "dcmotor"];
                if let Some(t) = attrs.keyword("gaintype", &gain_types)? {
                    self.gaintype = t;
                }
                let bias_types = ["none", "affine", "muscle", "user", "dcmotor"];
                if let Some(t) = attrs.keyword("biastype", &bias_types)? {
                    self.biastype = t;
                }
                for (name, target) in [
                    ("dynprm", &mut self.dynprm),
                    ("gainprm", &mut self.gainprm),
                    ("biasprm", &mut self.biasprm),
                ] {
                    if let Some(values) = attrs.floats(name, Count::UpTo(NPRM))? {
                        target[..values.len()].copy_from_slice(&values);
                    }
                }
            }
            "motor" => {
                // mjs_setToMotor
                self.gainprm[0] = 1.0;
                (self.dyntype, self.gaintype, self.biastype) = ("none", "fixed", "none");
            }
            "position" => {
                // mjs_setToPosition
                let kp = attrs.f64_or("kp", self.gainprm[0])?;
                let kv = attrs.f64("kv")?;
                let dampratio = attrs.f64("dampratio")?;
                self.gainprm[0] = kp;
                self.biasprm[1] = -kp;
                match (kv, dampratio) {
                    (Some(_), Some(_)) => {
                        let message = "kv and dampratio cannot both be defined";
                        return Err(attrs.invalid(Some("dampratio"), message));
                    }
                    (Some(kv), None) if kv < 0.0 => {
                        return Err(attrs.invalid(Some("kv"), "kv cannot be negative"))
                    }
                    (Some(kv), None) => self.biasprm[2] = -kv,
                    (None, Some(d)) if d < 0.0 => {
                        let message = "dampratio cannot be negative";
                        return Err(attrs.invalid(Some("dampratio"), message));
                    }
                    // Positive: a damping ratio, turned into kv by MuJoCo's mj_setConst.
                    (None, Some(d)) => self.biasprm[2] = d,
                    (None, None) => {}
                }
                if let Some(tc) = attrs.f64("timeconst")? {
                    if tc < 0.0 {
                        let message = "timeconst cannot be negative";
                        return Err(attrs.invalid(Some("timeconst"), message));
                    }
                    self.dynprm[0] = tc;
                    self.dyntype = if tc == 0.0 { "none" } else { "filterexact" };
                }
                self.inheritrange = attrs.f64_or("inheritrange", self.inheritrange)?;
                (self.gaintype, self.biastype) = ("fixed", "affine");
            }
            "velocity" => {
                // mjs_setToVelocity
                let kv = attrs.f64_or("kv", self.gainprm[0])?;
                self.biasprm = [0.0; NPRM];
                self.gainprm[0] = kv;
                self.biasprm[2] = -kv;
                (self.dyntype, self.gaintype, self.biastype) = ("none", "fixed", "affine");
            }
            "muscle" => self.set_to_muscle(attrs)?,
            _ => unreachable!("only supported kinds are applied"),
        }
        Ok(())
    }
}

impl ActuatorSpec {
    /// `mjs_setToMuscle` with the attributes of a `<muscle>` element: MuJoCo's muscle defaults
    /// where the class left the global ones, then what the element gives (a negative number
    /// keeps what was there), and `biasprm = gainprm`.
    fn set_to_muscle(&mut self, attrs: &Attrs) -> Result<()> {
        if self.dynprm[0] == 1.0 {
            self.dynprm[0] = 0.01;
        }
        if self.dynprm[1] == 0.0 {
            self.dynprm[1] = 0.04;
        }
        // (global default, muscle default) of gainprm[0..9]: range, force, scale, lmin,
        // lmax, vmax, fpmax, fvmax.
        let defaults = [
            (1.0, 0.75),
            (0.0, 1.05),
            (0.0, -1.0),
            (0.0, 200.0),
            (0.0, 0.5),
            (0.0, 1.6),
            (0.0, 1.5),
            (0.0, 1.3),
            (0.0, 1.2),
        ];
        for (p, (global, muscle)) in self.gainprm.iter_mut().zip(defaults) {
            if *p == global {
                *p = muscle;
            }
        }
        let tausmooth = attrs.f64_or("tausmooth", self.dynprm[2])?;
        if tausmooth < 0.0 {
            let message = "muscle tausmooth cannot be negative";
            return Err(attrs.invalid(Some("tausmooth"), message));
        }
        self.dynprm[2] = tausmooth;
        let given = |p: &mut f64, x: f64| {
            if x >= 0.0 {
                *p = x;
            }
        };
        if let Some(timeconst) = attrs.floats("timeconst", Count::UpTo(2))? {
            for (p, x) in self.dynprm.iter_mut().zip(timeconst) {
                given(p, x);
            }
        }
        if let Some(range) = attrs.floats("range", Count::UpTo(2))? {
            for (p, x) in self.gainprm.iter_mut().zip(range) {
                given(p, x);
            }
        }
        let scalars = ["force", "scale", "lmin", "lmax", "vmax", "fpmax", "fvmax"];
        for (i, name) in scalars.into_iter().enumerate() {
            if let Some(x) = attrs.f64(name)? {
                given(&mut self.gainprm[2 + i], x);
            }
        }
        self.biasprm[..9].copy_from_slice(&self.gainprm[..9]);
        (self.dyntype, self.gaintype, self.biastype) = ("muscle", "muscle", "muscle");
        Ok(())
    }
}

/// Read one `<actuator>` section.
pub(super) fn read_actuators(
    node: Node,
    joints: &[Joint],
    tendons: &TendonNames,
    defaults: &Defaults,
    compiler: &Compiler,
    notes: &Notes,
    actuators: &mut Vec<Actuator>,
) -> Result<()> {
    Attrs::new(node, &[])?;
    let mut names: std::collections::HashSet<String> =
        actuators.iter().map(|a| a.name.clone()).collect();
    for child in elements(node) {
        let kind = tag(child)?;
        if !is_supported(kind) {
            return Err(refuse_element(child, kind));
        }
        let actuator = read_actuator(child, kind, joints, tendons, defaults, compiler, notes)?;
        if !actuator.name.is_empty() && !names.insert(actuator.name.clone()) {
            let message = format!("repeated actuator name '{}'", actuator.name);
            return Err(invalid(kind, Some("name"), line_of(child), message));
        }
        actuators.push(actuator);
    }
    Ok(())
}

/// The tendons an actuator may name: the fixed ones by index into `Model::tendons`, the
/// spatial ones only to refuse them. For a muscle's length range, each fixed tendon's limits
/// (`range`, when limited) and the lengths its joints' limits allow ([`Self::extents`]).
#[derive(Default)]
pub(super) struct TendonNames {
    pub(crate) fixed: Vec<String>,
    pub(crate) spatial: Vec<String>,
    pub(crate) limits: Vec<Option<[f64; 2]>>,
    /// The tendon lengths within every joint's limits and the tendon's own; `None` where a
    /// joint is unlimited.
    pub(crate) extents: Vec<Option<[f64; 2]>>,
}

/// One actuator element. Its class is its own or "main" (actuators are outside bodies, so no
/// childclass applies).
fn read_actuator(
    node: Node,
    kind: &str,
    joints: &[Joint],
    tendons: &TendonNames,
    defaults: &Defaults,
    compiler: &Compiler,
    notes: &Notes,
) -> Result<Actuator> {
    let own = Attrs::new(node, &known_attributes(kind, false))?;
    let class = defaults.class(own.str("class").unwrap_or("main"), kind, "class", own.line)?;
    let mut spec = class.actuator.clone();
    spec.apply(kind, &own)?;
    let attrs = own.clone().with_defaults(&spec.attrs);
    let name = attrs.str("name").unwrap_or_default().to_string();
    for target in ["slidersite", "cranksite", "site", "refsite", "body"] {
        if attrs.has(target) {
            let reason = "only actuators on joints and fixed tendons are supported";
            return Err(attrs.unsupported(Some(target), reason));
        }
    }
    let targets: Vec<&str> = ["joint", "jointinparent", "tendon"]
        .into_iter()
        .filter(|t| attrs.has(t))
        .collect();
    let transmission = match targets.as_slice() {
        [] => return Err(attrs.invalid(None, "an actuator needs a 'joint' or a 'tendon'")),
        [_, second, ..] => {
            let message = format!("only one of {} can be given", targets.join(", "));
            return Err(attrs.invalid(Some(second), message));
        }
        ["tendon"] => {
            let wanted = attrs.str("tendon").unwrap_or_default();
            match tendons
                .fixed
                .iter()
                .position(|t| !t.is_empty() && t == wanted)
            {
                Some(t) => Transmission::Tendon(t),
                None if tendons.spatial.iter().any(|t| t == wanted) => {
                    let reason = "actuators on spatial tendons are not supported";
                    return Err(attrs.unsupported(Some("tendon"), reason));
                }
                None => {
                    let message = format!("unknown tendon '{wanted}'");
                    return Err(attrs.invalid(Some("tendon"), message));
                }
            }
        }
        [target] => {
            let wanted = attrs.str(target).unwrap_or_default();
            let j = joints
                .iter()
                .position(|j| !j.name.is_empty() && j.name == wanted)
                .ok_or_else(|| attrs.invalid(Some(target), format!("unknown joint '{wanted}'")))?;
            if !joints[j].kind.is_scalar() {
                let reason = format!(
                    "actuators on {} joints are not supported yet",
                    joints[j].kind.as_str()
                );
                return Err(attrs.unsupported(Some(target), reason));
            }
            // For hinge and slide joints, jointinparent is the same as joint.
            Transmission::Joint(j)
        }
    };
    let gear = attrs.floats("gear", Count::UpTo(6))?.map_or(1.0, |g| g[0]);
    attrs.refuse_nonzero("damping", "actuator damping is not supported")?;
    attrs.refuse_nonzero("armature", "actuator armature is not supported")?;
    attrs.refuse_nonzero("delay", "actuator delay is not supported")?;
    let mut ctrlrange = attrs.limits("ctrllimited", "ctrlrange", compiler.autolimits)?;
    if spec.inheritrange > 0.0 {
        if attrs.has("ctrlrange") {
            let message = "ctrlrange and inheritrange cannot both be defined";
            return Err(attrs.invalid(Some("inheritrange"), message));
        }
        let range = match transmission {
            Transmission::Joint(j) => joints[j].range,
            Transmission::Tendon(_) => None,
        };
        let Some([lo, hi]) = range else {
            let reason = "inheritrange is supported only on a limited joint";
            return Err(attrs.unsupported(Some("inheritrange"), reason));
        };
        // MuJoCo (mjCActuator::Compile): the joint range about its centre, scaled.
        let (center, half) = ((lo + hi) / 2.0, (hi - lo) / 2.0 * spec.inheritrange);
        ctrlrange = Some([center - half, center + half]);
    }
    let forcerange = attrs.limits("forcelimited", "forcerange", compiler.autolimits)?;
    let muscle = match (spec.gaintype, spec.biastype) {
        ("muscle", "muscle") if spec.gainprm[..9] != spec.biasprm[..9] => {
            let reason = "a muscle with different gainprm and biasprm is not supported";
            return Err(attrs.unsupported(Some("biasprm"), reason));
        }
        ("muscle", "muscle") => {
            let p = &spec.gainprm;
            let lengthrange = muscle_lengthrange(
                &attrs,
                transmission,
                gear,
                joints,
                tendons,
                &compiler.lengthrange,
                notes,
            )?;
            Some(Muscle {
                range: [p[0], p[1]],
                force: p[2],
                scale: p[3],
                lmin: p[4],
                lmax: p[5],
                vmax: p[6],
                fpmax: p[7],
                fvmax: p[8],
                lengthrange,
            })
        }
        ("muscle", _) | (_, "muscle") => {
            let reason = "a muscle gain needs a muscle bias and the other way round (the \
                          <muscle> element sets both)";
            let attribute = if spec.gaintype == "muscle" {
                "biastype"
            } else {
                "gaintype"
            };
            return Err(attrs.unsupported(Some(attribute), reason));
        }
        _ => None,
    };
    if !matches!(spec.gaintype, "fixed" | "muscle") {
        let reason = format!(
            "gaintype '{}' is not supported (only fixed and muscle)",
            spec.gaintype
        );
        return Err(attrs.unsupported(Some("gaintype"), reason));
    }
    let bias = match spec.biastype {
        "none" | "muscle" => [0.0; 3],
        "affine" => [spec.biasprm[0], spec.biasprm[1], spec.biasprm[2]],
        other => {
            let reason =
                format!("biastype '{other}' is not supported (only none, affine and muscle)");
            return Err(attrs.unsupported(Some("biastype"), reason));
        }
    };
    // MuJoCo's mj_setConst reads a positive biasprm[2] of a position-like actuator (gain =
    // -biasprm[1]) as a damping ratio, turned into kv from the mass matrix at qpos0.
    if spec.gainprm[0] == -bias[1] && bias[2] > 0.0 {
        let reason = "a damping ratio (dampratio, or a positive biasprm[2] on a position-like \
                      actuator) is not supported: give kv";
        let attribute = if kind == "position" {
            "dampratio"
        } else {
            "biasprm"
        };
        return Err(attrs.unsupported(Some(attribute), reason));
    }
    let timeconst = spec.dynprm[0];
    let activation = match spec.dyntype {
        "none" => Activation::None,
        "integrator" => Activation::Integrator,
        "filter" | "filterexact" if timeconst < 0.0 => {
            let message = "the filter's time constant (dynprm[0]) cannot be negative";
            return Err(attrs.invalid(Some("dynprm"), message));
        }
        "filter" => Activation::Filter { timeconst },
        "filterexact" => Activation::FilterExact { timeconst },
        "muscle" => Activation::Muscle {
            activation: spec.dynprm[0],
            deactivation: spec.dynprm[1],
            smoothing: spec.dynprm[2],
        },
        other => {
            let reason = format!(
                "dyntype '{other}' is not supported (only none, integrator, filter, filterexact, \
                 muscle)"
            );
            return Err(attrs.unsupported(Some("dyntype"), reason));
        }
    };
    if activation != Activation::None {
        if attrs
            .limits("actlimited", "actrange", compiler.autolimits)?
            .is_some()
        {
            notes.add(
                "actrange",
                attrs.line,
                format!("<{kind}> '{name}': actrange (activation clamping) ignored"),
            );
        }
        if attrs.bool("actearly")? == Some(true) {
            notes.add(
                "actearly",
                attrs.line,
                format!("<{kind}> '{name}': actearly ignored (a discrete-time detail)"),
            );
        }
    }
    if attrs.int("actdim")?.is_some_and(|n| n > 1) {
        let reason = "more than one activation per actuator is not supported";
        return Err(attrs.unsupported(Some("actdim"), reason));
    }
    Ok(Actuator {
        name,
        transmission,
        gear,
        ctrlrange,
        gain: if muscle.is_some() {
            0.0
        } else {
            spec.gainprm[0]
        },
        bias,
        activation,
        forcerange,
        muscle,
    })
}

/// A muscle's `actuator_lengthrange` as MuJoCo's compiler leaves it (`mj_setLengthRange`):
/// with `mode="none"` what the element gives (else 0 0); a given `lengthrange` (lo < hi)
/// when `useexisting`; with `uselimit`, a limited joint's or tendon's range, copied as it is
/// (MuJoCo does not multiply a joint's range by the gear). Otherwise MuJoCo finds the range by
/// simulating the model pushed both ways; this loader takes the actuator lengths at the
/// transmission's limits instead (what that simulation converges to, but for how far the
/// soft limits let the joints through, about 1e-5 here) and says so in a note. Without limits
/// it cannot, and asks for `lengthrange`.
fn muscle_lengthrange(
    attrs: &Attrs,
    transmission: Transmission,
    gear: f64,
    joints: &[Joint],
    tendons: &TendonNames,
    options: &LengthRangeOptions,
    notes: &Notes,
) -> Result<[f64; 2]> {
    let given = attrs.array::<2>("lengthrange")?.unwrap_or([0.0, 0.0]);
    if !options.compute || (options.useexisting && given[0] < given[1]) {
        return Ok(given);
    }
    let (limit, extent) = match transmission {
        Transmission::Joint(j) => (joints[j].range, joints[j].range),
        Transmission::Tendon(t) => (tendons.limits[t], tendons.extents[t]),
    };
    if let (true, Some(range)) = (options.uselimit, limit) {
        return Ok(range);
    }
    let name = attrs.str("name").unwrap_or_default();
    let Some([lo, hi]) = extent else {
        let message = format!(
            "muscle '{name}': its length range cannot be found without simulating (an unlimited \
             joint): give lengthrange=\"lo hi\" (MuJoCo's model.actuator_lengthrange)"
        );
        return Err(attrs.unsupported(Some("lengthrange"), message));
    };
    let (a, b) = (gear * lo, gear * hi);
    notes.add(
        "muscle lengthrange",
        attrs.line,
        format!(
            "muscle '{name}': lengthrange taken at the transmission's limits, where MuJoCo \
             simulates (its range differs by the soft limits' give, ~1e-4 relative); give \
             lengthrange or <compiler><lengthrange uselimit=\"true\"/> for MuJoCo's exact forces"
        ),
    );
    Ok([a.min(b), a.max(b)])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_spec_is_a_unit_motor() {
        let spec = ActuatorSpec::default();
        assert_eq!((spec.gainprm[0], spec.dynprm[0]), (1.0, 1.0));
        assert_eq!(
            (spec.dyntype, spec.gaintype, spec.biastype),
            ("none", "fixed", "none")
        );
    }
}
