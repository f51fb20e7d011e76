//! MJCF loader: MuJoCo's XML format, read into a [`Model`] with MuJoCo's semantics.
//!
//! Supported: `<include>` (see [`parse_at`]), `<compiler>` (angle, eulerseq, inertiafromgeom,
//! inertiagrouprange, autolimits, settotalmass), `<option>` (timestep, gravity; integrator
//! accepted; `<flag>` gravity, spring, damper, limit and constraint), `<default>` classes with
//! `childclass`, `<worldbody>` with nested bodies, hinge, slide, ball and free joints,
//! `<inertial>`, geoms (sphere, capsule, cylinder, ellipsoid, box; their inertia as MuJoCo
//! computes it), sites, fixed tendons, and `<motor>`, `<general>`, `<position>`, `<velocity>`
//! actuators on joints and fixed tendons (gain, affine bias, activation dynamics).
//!
//! What the smooth inverse dynamics leaves out (dry friction, tendon limits, contacts,
//! equality constraints, sensors, keyframes, assets, visuals, spatial tendons that exert no
//! force) is accepted and recorded in [`Model::notes`]. Anything else that would change the
//! dynamics (fluid forces, mesh inertia, other actuators, ...) is refused with the element,
//! attribute and line; unknown elements and attributes too. User input never panics.
//!
//! Where MuJoCo versions differ, this follows MuJoCo 4 (massless geoms take no part in a body's
//! inertia; a moving body may take its mass from any body welded to it). `tests/mjcf.rs`
//! checks the loader against what MuJoCo 4.0.1 compiles random models into. Deliberately
//! stricter than MuJoCo: a reversed "auto" range (MuJoCo quietly leaves it unlimited) and
//! negative damping, stiffness or armature are refused.
//!
//! # Example
//!
//! ```
//! let model = dircol::model::mjcf::parse(r#"
//!     <mujoco model="pendulum">
//!       <worldbody>
//!         <body name="pole">
//!           <joint name="hinge" axis="0 1 0" range="-90 90"/>
//!           <geom type="capsule" fromto="0 0 0 0 0 -1" size="0.05"/>
//!         </body>
//!       </worldbody>
//!       <actuator><motor joint="hinge" gear="2" ctrlrange="-1 1"/></actuator>
//!     </mujoco>"#).unwrap();
//! assert_eq!(model.nv(), 1);
//! // Degrees by default: the range is stored in radians.
//! assert!((model.joints[0].range.unwrap()[1] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
//! assert_eq!(model.actuators[0].gear, 2.0);
//! ```

use std::collections::HashSet;
use std::path::Path;

use glam::DVec3;
use roxmltree::Node;

use super::mjcf_actuator::{read_actuators, TendonNames};
use super::mjcf_attrs::{elements, invalid, line_of, tag, Attrs, Notes, Result};
use super::mjcf_body::{refuse_element, Tree};
use super::mjcf_defaults::Defaults;
use super::mjcf_include::{parse_document, Source};
use super::mjcf_schema as schema;
use super::mjcf_tendon::{read_tendons, TendonContext};
use super::orientation::AngleConvention;
use super::{Model, ModelError};

/// When a body's inertia comes from its geoms (`<compiler inertiafromgeom>`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum InertiaFromGeom {
    /// Never: bodies without `<inertial>` have no mass.
    False,
    /// Always, replacing any `<inertial>`.
    True,
    /// For bodies without `<inertial>` (MuJoCo's default).
    Auto,
}

/// The `<compiler>` settings that matter for the dynamics.
#[derive(Clone, Copy, Debug)]
pub(super) struct Compiler {
    pub angles: AngleConvention,
    pub inertia_from_geom: InertiaFromGeom,
    /// Only geoms whose group is in this range give inertia.
    pub inertia_group_range: [i64; 2],
    /// "auto" limits are on when a range is given.
    pub autolimits: bool,
    /// The total mass the bodies are scaled to, when positive.
    pub settotalmass: Option<f64>,
    /// `<compiler><lengthrange>`: how muscles get their length range.
    pub lengthrange: LengthRangeOptions,
}

/// MuJoCo's `mjLROpt`, the parts that decide a muscle's length range without simulating:
/// `mode` (`none` computes nothing), `useexisting` (a given `lengthrange` wins), `uselimit`
/// (a limited joint's or tendon's range is copied).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct LengthRangeOptions {
    pub compute: bool,
    pub useexisting: bool,
    pub uselimit: bool,
}

impl Default for Compiler {
    fn default() -> Self {
        Compiler {
            angles: AngleConvention::default(),
            inertia_from_geom: InertiaFromGeom::Auto,
            inertia_group_range: [0, 5],
            autolimits: true,
            settotalmass: None,
            lengthrange: LengthRangeOptions {
                compute: true,
                useexisting: true,
                uselimit: false,
            },
        }
    }
}

/// `<option><flag>` switches that change what the model holds (true = enabled).
#[derive(Clone, Copy, Debug)]
pub(super) struct Flags {
    pub gravity: bool,
    pub spring: bool,
    pub damper: bool,
    /// Joint limits (off with `limit` or `constraint` disabled).
    pub limit: bool,
}

impl Default for Flags {
    fn default() -> Self {
        Flags {
            gravity: true,
            spring: true,
            damper: true,
            limit: true,
        }
    }
}

/// Parse an MJCF document (the text of a `.xml` file) into a [`Model`]. Its `<include>`s
/// resolve against the current directory; [`parse_at`] resolves them against a file's.
pub fn parse(text: &str) -> std::result::Result<Model, ModelError> {
    let source = Source::compose(text.to_string(), None)?;
    read_source(&source)
}

/// Parse `text`, the content of the MJCF file at `path`: its `<include>`s are relative to the
/// including file, and an error inside an included file is a [`ModelError::Included`] naming
/// it. ([`crate::model::load`] reads the file and calls this.)
pub fn parse_at(text: &str, path: &Path) -> std::result::Result<Model, ModelError> {
    let source = Source::compose(text.to_string(), Some(path))?;
    read_source(&source)
}

/// Read the composed document; errors and notes point into the file they are about.
fn read_source(source: &Source) -> std::result::Result<Model, ModelError> {
    let notes = Notes::default();
    let mut model = read_document(&source.text, &notes).map_err(|e| source.relocate(e))?;
    model.notes = notes.finish(|pos| source.describe(pos));
    Ok(model)
}

fn read_document(text: &str, notes: &Notes) -> Result<Model> {
    let doc = parse_document(text)?;
    let root = doc.root_element();
    let root_name = tag(root)?;
    if root_name != "mujoco" {
        let message = "the root element of an MJCF file must be <mujoco>";
        return Err(invalid(root_name, None, line_of(root), message));
    }
    let name = Attrs::new(root, schema::MUJOCO)?
        .str("model")
        .unwrap_or("MuJoCo Model")
        .to_string();

    // MuJoCo reads the sections in this order wherever they are in the file.
    let sections: Vec<Node> = elements(root).collect();
    for section in &sections {
        match tag(*section)? {
            "compiler" | "option" | "default" | "worldbody" | "tendon" | "actuator" => {}
            ignored if schema::IGNORED_SECTIONS.contains(&ignored) => {}
            other => match schema::NOTED_SECTIONS.iter().find(|(n, _)| *n == other) {
                Some((_, why)) => notes.add(other, line_of(*section), format!("<{other}>: {why}")),
                None => return Err(refuse_element(*section, other)),
            },
        }
    }
    let named = |wanted: &'static str| {
        sections
            .iter()
            .filter(move |s| s.tag_name().name() == wanted)
    };
    let mut compiler = Compiler::default();
    for section in named("compiler") {
        read_compiler(*section, &mut compiler)?;
    }
    let (mut timestep, mut gravity, mut flags) =
        (0.002, DVec3::new(0.0, 0.0, -9.81), Flags::default());
    let mut fluid = crate::model::Fluid::default();
    for section in named("option") {
        read_option(
            *section,
            &mut timestep,
            &mut gravity,
            &mut flags,
            &mut fluid,
        )?;
    }
    // MuJoCo skips all passive forces, the fluid's included, when springs and dampers are
    // both disabled.
    if !flags.spring && !flags.damper {
        fluid = crate::model::Fluid::default();
    }
    let mut defaults = Defaults::default();
    for section in named("default") {
        defaults.read_top_level(*section)?;
    }
    let mut tree = Tree::new(&compiler, &flags, &defaults, notes);
    let worlds: Vec<Node> = named("worldbody").copied().collect();
    tree.world(&worlds)?;
    tree.check_moving_bodies()?;
    let mut tendons = Vec::new();
    let mut tendon_names = TendonNames::default();
    let context = TendonContext {
        joints: &tree.joints,
        defaults: &defaults,
        flags: &flags,
        autolimits: compiler.autolimits,
        notes,
    };
    for section in named("tendon") {
        read_tendons(*section, &context, &mut tendons, &mut tendon_names)?;
    }
    let mut actuators = Vec::new();
    for section in named("actuator") {
        read_actuators(
            *section,
            &tree.joints,
            &tendon_names,
            &defaults,
            &compiler,
            notes,
            &mut actuators,
        )?;
    }

    let (mut bodies, mut joints, mut sites) = (tree.bodies, tree.joints, tree.sites);
    if let Some(total) = compiler.settotalmass {
        set_total_mass(&mut bodies, total);
    }
    fill_names(bodies.iter_mut().map(|b| &mut b.name), "body");
    fill_names(joints.iter_mut().map(|j| &mut j.name), "joint");
    fill_names(tendons.iter_mut().map(|t| &mut t.name), "tendon");
    fill_names(sites.iter_mut().map(|s| &mut s.name), "site");
    fill_names(actuators.iter_mut().map(|a| &mut a.name), "actuator");
    Ok(Model {
        name,
        timestep,
        gravity: if flags.gravity { gravity } else { DVec3::ZERO },
        bodies,
        joints,
        tendons,
        fluid,
        notes: Vec::new(),
        sites,
        actuators,
    })
}

/// `<compiler settotalmass>` as MuJoCo's `mj_setTotalmass`: every body's mass and inertia
/// scaled by `total / Σ mass` (both guarded by `mjMINVAL`).
fn set_total_mass(bodies: &mut [super::Body], total: f64) {
    const MINVAL: f64 = 1e-15;
    let current: f64 = bodies.iter().map(|b| b.mass).sum();
    let scale = (total / current.max(MINVAL)).max(MINVAL);
    for body in bodies {
        body.mass *= scale;
        body.inertia *= scale;
    }
}

/// Give every unnamed element `{prefix}{index}` (MuJoCo leaves them empty), avoiding the names
/// already used.
fn fill_names<'a>(names: impl Iterator<Item = &'a mut String>, prefix: &str) {
    let mut names: Vec<&mut String> = names.collect();
    let mut taken: HashSet<String> = names.iter().map(|n| n.to_string()).collect();
    for (index, name) in names.iter_mut().enumerate() {
        if name.is_empty() {
            let mut generated = format!("{prefix}{index}");
            while taken.contains(&generated) {
                generated.push('_');
            }
            taken.insert(generated.clone());
            **name = generated;
        }
    }
}

fn read_compiler(node: Node, compiler: &mut Compiler) -> Result<()> {
    let attrs = Attrs::new(node, schema::COMPILER)?;
    if let Some(angle) = attrs.keyword("angle", &["degree", "radian"])? {
        compiler.angles.degree = angle == "degree";
    }
    if let Some(seq) = attrs.str("eulerseq") {
        let bytes = seq.as_bytes();
        if bytes.len() != 3 || !bytes.iter().all(|b| b"xyzXYZ".contains(b)) {
            let message = "eulerseq must be three of x, y, z, X, Y, Z";
            return Err(attrs.invalid(Some("eulerseq"), message));
        }
        compiler.angles.eulerseq = [bytes[0], bytes[1], bytes[2]];
    }
    if let Some(mode) = attrs.keyword("inertiafromgeom", &["false", "true", "auto"])? {
        compiler.inertia_from_geom = match mode {
            "false" => InertiaFromGeom::False,
            "true" => InertiaFromGeom::True,
            _ => InertiaFromGeom::Auto,
        };
    }
    if let Some([low, high]) = attrs.array::<2>("inertiagrouprange")? {
        if low.fract() != 0.0 || high.fract() != 0.0 {
            let message = "inertiagrouprange must be two integers";
            return Err(attrs.invalid(Some("inertiagrouprange"), message));
        }
        compiler.inertia_group_range = [low as i64, high as i64];
    }
    if let Some(on) = attrs.bool("autolimits")? {
        compiler.autolimits = on;
    }
    if attrs.keyword("coordinate", &["local", "global"])? == Some("global") {
        let reason = "global coordinates are not supported (MuJoCo dropped them too)";
        return Err(attrs.unsupported(Some("coordinate"), reason));
    }
    attrs.refuse_nonzero("boundmass", "boundmass changes body masses")?;
    attrs.refuse_nonzero("boundinertia", "boundinertia changes body inertias")?;
    if let Some(total) = attrs.f64("settotalmass")?.filter(|m| *m > 0.0) {
        compiler.settotalmass = Some(total);
    }
    attrs.refuse_true("balanceinertia", "balanceinertia changes body inertias")?;
    attrs.refuse_true("fusestatic", "fusestatic merges bodies")?;
    for child in elements(node) {
        match tag(child)? {
            "lengthrange" => read_lengthrange(child, &mut compiler.lengthrange)?,
            other => return Err(refuse_element(child, other)),
        }
    }
    Ok(())
}

/// `<compiler><lengthrange>`. The simulation's parameters (accel, maxforce, timeconst,
/// timestep, inttotal, interval, tolrange) are read and unused: the loader does not simulate
/// (see [`super::mjcf_actuator`]).
fn read_lengthrange(node: Node, options: &mut LengthRangeOptions) -> Result<()> {
    let simulation = [
        "accel",
        "maxforce",
        "timeconst",
        "timestep",
        "inttotal",
        "interval",
        "tolrange",
    ];
    let mut known = vec!["mode", "useexisting", "uselimit"];
    known.extend(simulation);
    let attrs = Attrs::new(node, &known)?;
    for name in simulation {
        attrs.f64(name)?;
    }
    let modes = ["none", "muscle", "muscleuser", "all"];
    if let Some(mode) = attrs.keyword("mode", &modes)? {
        options.compute = mode != "none";
    }
    if let Some(on) = attrs.bool("useexisting")? {
        options.useexisting = on;
    }
    if let Some(on) = attrs.bool("uselimit")? {
        options.uselimit = on;
    }
    match elements(node).next() {
        Some(child) => Err(refuse_element(child, tag(child)?)),
        None => Ok(()),
    }
}

fn read_option(
    node: Node,
    timestep: &mut f64,
    gravity: &mut DVec3,
    flags: &mut Flags,
    fluid: &mut crate::model::Fluid,
) -> Result<()> {
    let attrs = Attrs::new(node, schema::OPTION)?;
    if let Some(h) = attrs.f64("timestep")? {
        if h <= 0.0 {
            return Err(attrs.invalid(Some("timestep"), "timestep must be positive"));
        }
        *timestep = h;
    }
    *gravity = attrs.vec3_or("gravity", *gravity)?;
    // MuJoCo's inertia-box fluid model ([`crate::dynamics`]).
    fluid.density = attrs.non_negative_or("density", fluid.density)?;
    fluid.viscosity = attrs.non_negative_or("viscosity", fluid.viscosity)?;
    fluid.wind = attrs.vec3_or("wind", fluid.wind)?;
    // The model holds no integrator: every MuJoCo integrator is accepted.
    attrs.keyword("integrator", &["Euler", "RK4", "implicit", "implicitfast"])?;
    if attrs
        .str("actuatorgroupdisable")
        .is_some_and(|s| !s.trim().is_empty())
    {
        let reason = "disabling actuator groups is not supported";
        return Err(attrs.unsupported(Some("actuatorgroupdisable"), reason));
    }
    for child in elements(node) {
        match tag(child)? {
            "flag" => read_flags(child, flags)?,
            other => return Err(refuse_element(child, other)),
        }
    }
    Ok(())
}

fn read_flags(node: Node, flags: &mut Flags) -> Result<()> {
    let attrs = Attrs::new(node, schema::FLAG)?;
    for name in schema::FLAG {
        let Some(value) = attrs.keyword(name, &["enable", "disable"])? else {
            continue;
        };
        let on = value == "enable";
        match *name {
            "gravity" => flags.gravity = on,
            "spring" => flags.spring = on,
            "damper" => flags.damper = on,
            "passive" => (flags.spring, flags.damper) = (on, on),
            "limit" | "constraint" => flags.limit = on,
            "actuation" | "clampctrl" if !on => {
                let reason = format!("disabling {name} is not supported");
                return Err(attrs.unsupported(Some(name), reason));
            }
            _ => {} // contacts, solver and sensor switches: nothing a Model holds
        }
    }
    Ok(())
}
