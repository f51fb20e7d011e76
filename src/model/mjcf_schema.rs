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

/// The actuator kinds this loader reads (`<motor>`, `<general>`, `<position>`, `<velocity>`),
/// inside `<default>` and inside `<actuator>`: every attribute MuJoCo 4 knows for them.
/// MuJoCo keeps one actuator default per class, applied by each kind in its own way.
pub(super) const ACTUATOR_COMMON: &[&str] = &[
    "group",
    "nsample",
    "interp",
    "delay",
    "ctrlrange",
    "user",
    "ctrllimited",
    "forcelimited",
    "forcerange",
    "gear",
    "damping",
    "armature",
    "cranklength",
];

/// The attributes of `kind` beyond [`ACTUATOR_COMMON`].
pub(super) fn actuator_specific(kind: &str) -> &'static [&'static str] {
    match kind {
        "general" => &[
            "actlimited",
            "actrange",
            "actdim",
            "input",
            "velrange",
            "ffrange",
            "dyntype",
            "gaintype",
            "biastype",
            "dynprm",
            "gainprm",
            "biasprm",
            "actearly",
        ],
        "position" => &["inheritrange", "kp", "kv", "dampratio", "timeconst"],
        "velocity" => &["kv"],
        "muscle" => &[
            "timeconst",
            "tausmooth",
            "range",
            "force",
            "scale",
            "lmin",
            "lmax",
            "vmax",
            "fpmax",
            "fvmax",
        ],
        _ => &[],
    }
}

/// The transmission attributes of an actuator inside `<actuator>` (with `name` and `class`).
pub(super) const ACTUATOR_TARGETS: &[&str] = &[
    "name",
    "class",
    "lengthrange",
    "joint",
    "jointinparent",
    "tendon",
    "slidersite",
    "cranksite",
    "site",
    "refsite",
    "body",
];

/// `<tendon>` inside `<default>`.
pub(super) const TENDON_DEFAULT: &[&str] = &[
    "group",
    "limited",
    "actuatorfrclimited",
    "range",
    "actuatorfrcrange",
    "solreflimit",
    "solimplimit",
    "solreffriction",
    "solimpfriction",
    "frictionloss",
    "springlength",
    "width",
    "material",
    "margin",
    "stiffness",
    "damping",
    "armature",
    "rgba",
    "user",
];

/// `list` plus the element's own `name` and `class`.
pub(super) fn with_name_and_class(list: &[&'static str]) -> Vec<&'static str> {
    let mut all = list.to_vec();
    all.extend(["name", "class"]);
    all
}

/// Elements of `<mujoco>` that hold nothing a `Model` uses and are skipped whole, silently.
pub(super) const IGNORED_SECTIONS: &[&str] = &["size"];

/// Elements of `<mujoco>` whose physics the smooth inverse dynamics leaves out: accepted, and
/// noted as ignored (why).
pub(super) const NOTED_SECTIONS: &[(&str, &str)] = &[
    (
        "contact",
        "contact pairs and excludes ignored (no contacts in the smooth dynamics)",
    ),
    (
        "equality",
        "equality constraints ignored (no constraints in the smooth dynamics)",
    ),
    (
        "sensor",
        "sensors ignored (they do not change the dynamics)",
    ),
    (
        "keyframe",
        "keyframes ignored (they do not change the dynamics)",
    ),
    (
        "asset",
        "assets ignored (meshes, textures and materials: no dynamics here)",
    ),
    ("visual", "visual settings ignored (no dynamics)"),
    ("statistic", "statistics ignored (no dynamics)"),
    (
        "custom",
        "custom numeric and text data ignored (no dynamics)",
    ),
];

/// Why an element that MuJoCo knows but this loader does not support is refused, if it is one.
pub(super) fn refusal(element: &str) -> Option<&'static str> {
    Some(match element {
        "extension" | "plugin" => "plugins are not supported",
        "deformable" | "flexcomp" | "composite" => {
            "deformable and composite objects are not supported"
        }
        "frame" => "<frame> is not supported yet: put its pose on the bodies and geoms inside",
        "replicate" => "<replicate> is not supported: write the copies out",
        "attach" => "<attach> is not supported: copy the attached model in",
        "intvelocity" | "damper" | "cylinder" | "adhesion" | "orientation" | "pid" | "dcmotor" => {
            "only <motor>, <general>, <position>, <velocity> and <muscle> actuators are supported \
             (their force is gain * control + an affine bias in the transmission's length and \
             velocity, or MuJoCo's muscle)"
        }
        _ => return None,
    })
}
