//! Which attributes each MJCF element may carry (MuJoCo's schema, `xml_native_reader.cc`).
//!
//! Every attribute MuJoCo knows for a supported element is listed, so that a typo is refused as
//! unknown rather than ignored. Attributes that change the dynamics but are outside the subset
//! (frictionloss, gravcomp, forcerange, ...) are listed too: the loader reads them and refuses a
//! value that would have an effect. The rest (rgba, contype, solref, ...) only matter for
//! rendering or contacts, which a `Model` does not hold, and are ignored.

pub(super) const MUJOCO: &[&str] = &["model"];

pub(super) const COMPILER: &[&str] = &[
    "autolimits",
    "boundmass",
    "boundinertia",
    "settotalmass",
    "balanceinertia",
    "strippath",
    "coordinate",
    "angle",
    "fitaabb",
    "eulerseq",
    "meshdir",
    "texturedir",
    "assetdir",
    "discardvisual",
    "convexhull",
    "usethread",
    "fusestatic",
    "inertiafromgeom",
    "inertiagrouprange",
    "exactmeshinertia",
    "saveinertial",
    "alignfree",
];

pub(super) const OPTION: &[&str] = &[
    "timestep",
    "apirate",
    "impratio",
    "tolerance",
    "ls_tolerance",
    "noslip_tolerance",
    "mpr_tolerance",
    "ccd_tolerance",
    "sleep_tolerance",
    "gravity",
    "wind",
    "magnetic",
    "density",
    "viscosity",
    "o_margin",
    "o_solref",
    "o_solimp",
    "o_friction",
    "integrator",
    "collision",
    "cone",
    "jacobian",
    "solver",
    "iterations",
    "ls_iterations",
    "noslip_iterations",
    "mpr_iterations",
    "ccd_iterations",
    "sdf_iterations",
    "sdf_initpoints",
    "actuatorgroupdisable",
];

/// `<option><flag>`: every flag is "enable" or "disable".
pub(super) const FLAG: &[&str] = &[
    "constraint",
    "equality",
    "frictionloss",
    "limit",
    "contact",
    "passive",
    "spring",
    "damper",
    "gravity",
    "clampctrl",
    "warmstart",
    "filterparent",
    "actuation",
    "refsafe",
    "sensor",
    "midphase",
    "eulerdamp",
    "autoreset",
    "nativeccd",
    "island",
    "override",
    "energy",
    "fwdinv",
    "invdiscrete",
    "multiccd",
    "sleep",
];

pub(super) const BODY: &[&str] = &[
    "name",
    "childclass",
    "pos",
    "quat",
    "mocap",
    "axisangle",
    "xyaxes",
    "zaxis",
    "euler",
    "gravcomp",
    "sleep",
    "user",
];

pub(super) const INERTIAL: &[&str] = &[
    "pos",
    "quat",
    "mass",
    "diaginertia",
    "axisangle",
    "xyaxes",
    "zaxis",
    "euler",
    "fullinertia",
];

/// `<joint>` inside `<default>` (no name, no class).
pub(super) const JOINT_DEFAULT: &[&str] = &[
    "type",
    "group",
    "pos",
    "axis",
    "springdamper",
    "limited",
    "actuatorfrclimited",
    "solreflimit",
    "solimplimit",
    "solreffriction",
    "solimpfriction",
    "stiffness",
    "range",
    "actuatorfrcrange",
    "actuatorgravcomp",
    "margin",
    "ref",
    "springref",
    "armature",
    "damping",
    "frictionloss",
    "user",
];

/// `<geom>` inside `<default>` (no name, no class).
pub(super) const GEOM_DEFAULT: &[&str] = &[
    "type",
    "pos",
    "quat",
    "contype",
    "conaffinity",
    "condim",
    "group",
    "priority",
    "size",
    "material",
    "friction",
    "mass",
    "density",
    "shellinertia",
    "solmix",
    "solref",
    "solimp",
    "margin",
    "gap",
    "fromto",
    "axisangle",
    "xyaxes",
    "zaxis",
    "euler",
    "hfield",
    "mesh",
    "fitscale",
    "rgba",
    "fluidshape",
    "fluidcoef",
    "user",
];

/// `<site>` inside `<default>` (no name, no class).
pub(super) const SITE_DEFAULT: &[&str] = &[
    "type",
    "group",
    "pos",
    "quat",
    "material",
    "size",
    "fromto",
    "axisangle",
    "xyaxes",
    "zaxis",
    "euler",
    "rgba",
    "user",
];

/// `<motor>` inside `<default>`.
pub(super) const MOTOR_DEFAULT: &[&str] = &[
    "ctrllimited",
    "forcelimited",
    "ctrlrange",
    "forcerange",
    "gear",
    "cranklength",
    "user",
    "group",
];

/// The other actuator shortcuts inside `<default>` (general, position, velocity, ...), all
/// their attributes together. MuJoCo keeps one actuator default per class, so their common
/// attributes (ctrlrange, gear, ...) also become the defaults of `<motor>`.
pub(super) const ACTUATOR_DEFAULT: &[&str] = &[
    "ctrllimited",
    "forcelimited",
    "actlimited",
    "ctrlrange",
    "forcerange",
    "actrange",
    "gear",
    "cranklength",
    "user",
    "group",
    "actdim",
    "dyntype",
    "gaintype",
    "biastype",
    "dynprm",
    "gainprm",
    "biasprm",
    "actearly",
    "inheritrange",
    "kp",
    "kv",
    "dampratio",
    "timeconst",
    "area",
    "diameter",
    "bias",
    "range",
    "force",
    "scale",
    "lmin",
    "lmax",
    "vmax",
    "fpmax",
    "fvmax",
    "gain",
];

/// The actuator attributes that a default class passes on to `<motor>`; the shortcut-specific
/// ones (gains, biases, dynamics) are reset by the motor shortcut (`mjs_setToMotor`).
pub(super) const MOTOR_INHERITED: &[&str] = &[
    "ctrllimited",
    "forcelimited",
    "ctrlrange",
    "forcerange",
    "gear",
];

/// `<motor>` inside `<actuator>`.
pub(super) const MOTOR: &[&str] = &[
    "name",
    "class",
    "group",
    "ctrllimited",
    "forcelimited",
    "ctrlrange",
    "forcerange",
    "lengthrange",
    "gear",
    "cranklength",
    "user",
    "joint",
    "jointinparent",
    "tendon",
    "slidersite",
    "cranksite",
    "site",
    "refsite",
    "body",
];

/// `list` plus the element's own `name` and `class`.
pub(super) fn with_name_and_class(list: &[&'static str]) -> Vec<&'static str> {
    let mut all = list.to_vec();
    all.extend(["name", "class"]);
    all
}

/// Elements of `<mujoco>` that hold nothing a `Model` uses and are skipped whole.
pub(super) const IGNORED_SECTIONS: &[&str] = &[
    "asset",
    "visual",
    "statistic",
    "size",
    "contact",
    "sensor",
    "keyframe",
    "custom",
];

/// Why an element that MuJoCo knows but this loader does not support is refused, if it is one.
pub(super) fn refusal(element: &str) -> Option<&'static str> {
    Some(match element {
        "include" => "<include> is not supported: inline the included file",
        "tendon" => "tendons are not supported",
        "equality" => "equality constraints are not supported",
        "extension" | "plugin" => "plugins are not supported",
        "deformable" | "flexcomp" | "composite" => {
            "deformable and composite objects are not supported"
        }
        "frame" => "<frame> is not supported yet: put its pose on the bodies and geoms inside",
        "replicate" => "<replicate> is not supported: write the copies out",
        "attach" => "<attach> is not supported: copy the attached model in",
        "general" | "position" | "velocity" | "intvelocity" | "damper" | "cylinder" | "muscle"
        | "adhesion" => "only <motor> actuators are supported",
        _ => return None,
    })
}
