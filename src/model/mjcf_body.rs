//! The MJCF kinematic tree: `<worldbody>`, nested `<body>` elements and their joints, sites,
//! inertials and geoms (which give a body its inertia when it has no `<inertial>`).

use std::collections::HashSet;

use glam::{DMat3, DQuat, DVec3};
use roxmltree::Node;

use super::mjcf::{Compiler, Flags, InertiaFromGeom};
use super::mjcf_attrs::{elements, invalid, line_of, tag, unsupported, Attrs, Count, Result};
use super::mjcf_defaults::{Class, Defaults, MAX_DEPTH};
use super::mjcf_mass::{self, body_mass, geom_mass, GeomMass};
use super::mjcf_schema::{self as schema, with_name_and_class};
use super::orientation::{unit, z_to_quat};
use super::{Body, Joint, JointKind, ModelError, Site};

/// The `type`s of MJCF geoms and sites (a site takes the geom types).
const GEOM_TYPES: [&str; 9] = [
    "sphere",
    "capsule",
    "ellipsoid",
    "cylinder",
    "box",
    "plane",
    "hfield",
    "mesh",
    "sdf",
];

/// MuJoCo's `mjMINVAL`: the least mass and inertia of a moving body.
const MINVAL: f64 = 1e-15;

/// Where a geom sits, which decides what its mass means.
#[derive(Clone, Copy, Debug)]
struct GeomRole {
    /// The body's inertia comes from its geoms.
    from_geoms: bool,
    /// The body moves (it or an ancestor has a joint).
    moving: bool,
}

/// The bodies, joints and sites read so far, in MuJoCo's order (bodies depth-first, parents
/// first; joints and sites by body, then in document order).
pub(super) struct Tree<'a> {
    compiler: &'a Compiler,
    flags: &'a Flags,
    defaults: &'a Defaults,
    pub(crate) bodies: Vec<Body>,
    pub(crate) joints: Vec<Joint>,
    pub(crate) sites: Vec<Site>,
    /// Per body: its line and principal moments, for [`Tree::check_moving_bodies`].
    body_lines: Vec<super::Pos>,
    principal: Vec<[f64; 3]>,
    /// Names given so far, per kind: bodies, joints, sites.
    names: [HashSet<String>; 3],
    joint_known: Vec<&'static str>,
    geom_known: Vec<&'static str>,
    site_known: Vec<&'static str>,
}

impl<'a> Tree<'a> {
    pub(crate) fn new(compiler: &'a Compiler, flags: &'a Flags, defaults: &'a Defaults) -> Self {
        Tree {
            compiler,
            flags,
            defaults,
            bodies: Vec::new(),
            joints: Vec::new(),
            sites: Vec::new(),
            body_lines: Vec::new(),
            principal: Vec::new(),
            names: [
                HashSet::from(["world".to_string()]),
                HashSet::new(),
                HashSet::new(),
            ],
            joint_known: with_name_and_class(schema::JOINT_DEFAULT),
            geom_known: with_name_and_class(schema::GEOM_DEFAULT),
            site_known: with_name_and_class(schema::SITE_DEFAULT),
        }
    }

    /// Read the `<worldbody>` sections, which MuJoCo merges into one world body: its sites
    /// (and geoms) first, then the bodies.
    pub(crate) fn world(&mut self, sections: &[Node]) -> Result<()> {
        let world = GeomRole {
            from_geoms: false,
            moving: false,
        };
        for section in sections {
            if let Some(attr) = section.attributes().next() {
                let line = super::Pos::in_document(section.document(), attr.range().start);
                let message = "the world body cannot have attributes";
                return Err(invalid("worldbody", Some(attr.name()), line, message));
            }
            for child in elements(*section) {
                match tag(child)? {
                    "geom" => {
                        self.geom(child, "main", world)?;
                    }
                    "site" => self.site(child, None, "main")?,
                    "body" | "camera" | "light" => {}
                    name @ ("joint" | "freejoint" | "inertial") => {
                        let message = format!("the world body cannot have a <{name}>");
                        return Err(invalid(name, None, line_of(child), message));
                    }
                    other => return Err(refuse_element(child, other)),
                }
            }
        }
        for section in sections {
            for child in elements(*section).filter(|c| c.tag_name().name() == "body") {
                self.body(child, None, "main", 1, false)?;
            }
        }
        Ok(())
    }

    /// Refuse a body whose joints move nothing: MuJoCo needs mass and inertia above
    /// `mjMINVAL` in every moving body, or in a body welded to it (a descendant reached
    /// through bodies without joints).
    pub(crate) fn check_moving_bodies(&self) -> Result<()> {
        let carries = |i: usize| {
            self.bodies[i].mass >= MINVAL && self.principal[i].iter().all(|p| *p >= MINVAL)
        };
        // The moving body each body is welded to (itself if it has joints), None for the world.
        let mut anchor: Vec<Option<usize>> = Vec::with_capacity(self.bodies.len());
        for (i, body) in self.bodies.iter().enumerate() {
            let welded_to = body.parent.and_then(|p| anchor[p]);
            anchor.push(if body.joints.is_empty() {
                welded_to
            } else {
                Some(i)
            });
        }
        let mut carried = vec![false; self.bodies.len()];
        for (i, a) in anchor.iter().enumerate() {
            if let Some(a) = a {
                carried[*a] |= carries(i);
            }
        }
        for (i, body) in self.bodies.iter().enumerate() {
            if !body.joints.is_empty() && !carried[i] {
                let message = format!(
                    "mass and inertia of moving body '{}' must be larger than 1e-15 (MuJoCo's \
                     mjMINVAL): give it an <inertial> or geoms with mass",
                    body.name
                );
                return Err(invalid("body", None, self.body_lines[i], message));
            }
        }
        Ok(())
    }

    /// The default class of an element: its own `class`, else the enclosing `childclass`.
    fn class_for(&self, own: &Attrs, inherited: &str) -> Result<&'a Class> {
        let defaults: &'a Defaults = self.defaults;
        match own.str("class") {
            Some(name) => defaults.class(name, &own.element, "class", own.line),
            None => defaults.class(inherited, &own.element, "class", own.line),
        }
    }

    /// Record a given name of kind `kind` (0 bodies, 1 joints, 2 sites), refusing repeats.
    fn claim(&mut self, kind: usize, attrs: &Attrs) -> Result<String> {
        let name = attrs.str("name").unwrap_or_default().to_string();
        if !name.is_empty() && !self.names[kind].insert(name.clone()) {
            let what = ["body", "joint", "site"][kind];
            return Err(attrs.invalid(Some("name"), format!("repeated {what} name '{name}'")));
        }
        Ok(name)
    }

    fn body(
        &mut self,
        node: Node,
        parent: Option<usize>,
        inherited: &str,
        depth: usize,
        parent_moving: bool,
    ) -> Result<()> {
        let attrs = Attrs::new(node, schema::BODY)?;
        if depth > MAX_DEPTH {
            return Err(attrs.invalid(None, format!("bodies nested deeper than {MAX_DEPTH}")));
        }
        let childclass = match attrs.str("childclass") {
            Some(name) => {
                self.defaults
                    .class(name, "body", "childclass", attrs.line)?;
                name.to_string()
            }
            None => inherited.to_string(),
        };
        attrs.refuse_true("mocap", "mocap bodies are not supported")?;
        attrs.refuse_nonzero("gravcomp", "gravity compensation is not supported")?;
        let pos = attrs.vec3_or("pos", DVec3::ZERO)?;
        let quat = attrs
            .orientation(self.compiler.angles)?
            .unwrap_or(DQuat::IDENTITY);
        let name = self.claim(0, &attrs)?;
        let index = self.bodies.len();
        self.bodies.push(Body {
            name,
            parent,
            pos,
            quat,
            mass: 0.0,
            com: DVec3::ZERO,
            inertia: DMat3::ZERO,
            joints: Vec::new(),
        });
        self.body_lines.push(attrs.line);
        self.principal.push([0.0; 3]);

        // Joints first: whether the body moves decides what its geoms may be.
        let mut inertial = None;
        let mut geoms = Vec::new();
        for child in elements(node) {
            match tag(child)? {
                "inertial" if inertial.is_some() => {
                    return Err(invalid(
                        "inertial",
                        None,
                        line_of(child),
                        "repeated <inertial>",
                    ))
                }
                "inertial" => inertial = Some(child),
                "joint" => self.joint(child, index, &childclass)?,
                "freejoint" => self.free_joint(child, index)?,
                "geom" => geoms.push(child),
                "site" => self.site(child, Some(index), &childclass)?,
                "body" | "camera" | "light" => {}
                other => return Err(refuse_element(child, other)),
            }
        }
        let moving = parent_moving || !self.bodies[index].joints.is_empty();
        let explicit = inertial
            .map(|n| mjcf_mass::inertial(n, self.compiler.angles))
            .transpose()?;
        let role = GeomRole {
            from_geoms: match self.compiler.inertia_from_geom {
                InertiaFromGeom::True => true,
                InertiaFromGeom::Auto => explicit.is_none(),
                InertiaFromGeom::False => false,
            },
            moving,
        };
        let mut parts = Vec::new();
        for geom in geoms {
            parts.extend(self.geom(geom, &childclass, role)?);
        }
        let mass = body_mass(&parts, explicit, &attrs)?;
        let body = &mut self.bodies[index];
        (body.mass, body.com, body.inertia) = (mass.mass, mass.com, mass.inertia);
        self.principal[index] = mass.principal;

        for child in elements(node).filter(|c| c.tag_name().name() == "body") {
            self.body(child, Some(index), &childclass, depth + 1, moving)?;
        }
        Ok(())
    }

    fn joint(&mut self, node: Node, body: usize, inherited: &str) -> Result<()> {
        let own = Attrs::new(node, &self.joint_known)?;
        let attrs = own
            .clone()
            .with_defaults(&self.class_for(&own, inherited)?.joint);
        let kind = match attrs.keyword("type", &["hinge", "slide", "ball", "free"])? {
            None | Some("hinge") => JointKind::Hinge,
            Some("slide") => JointKind::Slide,
            Some("ball") => JointKind::Ball,
            Some(_) => JointKind::Free,
        };
        let autolimits = self.compiler.autolimits;
        attrs.refuse_nonzero(
            "frictionloss",
            "dry friction (frictionloss) is not supported",
        )?;
        attrs.refuse_nonzero(
            "springdamper",
            "springdamper is not supported: give stiffness and damping",
        )?;
        attrs.refuse_true(
            "actuatorgravcomp",
            "actuator gravity compensation is not supported",
        )?;
        if attrs
            .limits("actuatorfrclimited", "actuatorfrcrange", autolimits)?
            .is_some()
        {
            let reason = "joint actuator force limits are not supported";
            return Err(attrs.unsupported(Some("actuatorfrcrange"), reason));
        }
        // MuJoCo converts hinge angles (range, ref, springref) from degrees; slides are lengths.
        let angle = |x: f64| match kind {
            JointKind::Hinge | JointKind::Ball => self.compiler.angles.radians(x),
            JointKind::Slide | JointKind::Free => x,
        };
        let (axis, reference, springref) = if kind.is_scalar() {
            let axis = unit(attrs.vec3_or("axis", DVec3::Z)?)
                .ok_or_else(|| attrs.invalid(Some("axis"), "axis too small"))?;
            let reference = angle(attrs.f64_or("ref", 0.0)?);
            (axis, reference, angle(attrs.f64_or("springref", 0.0)?))
        } else {
            // MuJoCo ignores the axis, ref and springref of ball and free joints.
            (DVec3::Z, 0.0, 0.0)
        };
        let range = attrs
            .limits("limited", "range", autolimits)?
            .map(|[lo, hi]| [angle(lo), angle(hi)])
            .filter(|_| self.flags.limit && kind.is_scalar());
        let stiffness = attrs.non_negative_or("stiffness", 0.0)?;
        if stiffness > 0.0 && !kind.is_scalar() && self.flags.spring {
            let reason = "a spring on a ball or free joint is not supported yet";
            return Err(attrs.unsupported(Some("stiffness"), reason));
        }
        let damping = attrs.non_negative_or("damping", 0.0)?;
        let pos = match kind {
            JointKind::Free => DVec3::ZERO,
            _ => attrs.vec3_or("pos", DVec3::ZERO)?,
        };
        let joint = Joint {
            name: self.claim(1, &attrs)?,
            kind,
            body,
            axis,
            pos,
            reference,
            armature: attrs.non_negative_or("armature", 0.0)?,
            damping: if self.flags.damper { damping } else { 0.0 },
            stiffness: if self.flags.spring { stiffness } else { 0.0 },
            springref,
            range,
        };
        self.add_joint(joint, &attrs)
    }

    /// `<freejoint name align group>`: a free joint.
    fn free_joint(&mut self, node: Node, body: usize) -> Result<()> {
        let attrs = Attrs::new(node, &["name", "group", "align"])?;
        attrs.refuse_true("align", "align=\"true\" (a free body frame moved to its inertial frame) is not supported")?;
        let joint = Joint {
            name: self.claim(1, &attrs)?,
            kind: JointKind::Free,
            body,
            axis: DVec3::Z,
            pos: DVec3::ZERO,
            reference: 0.0,
            armature: 0.0,
            damping: 0.0,
            stiffness: 0.0,
            springref: 0.0,
            range: None,
        };
        self.add_joint(joint, &attrs)
    }

    /// Appends a joint to its body, checking the rules for ball and free joints.
    fn add_joint(&mut self, joint: Joint, attrs: &Attrs) -> Result<()> {
        let body = joint.body;
        let existing = &self.bodies[body].joints;
        let dofs: usize = existing.iter().map(|&j| self.joints[j].kind.nv()).sum();
        if dofs + joint.kind.nv() > 6 {
            return Err(attrs.invalid(None, "more than 6 degrees of freedom in one body"));
        }
        if joint.kind == JointKind::Free {
            if self.bodies[body].parent.is_some() {
                let message = "a free joint must be in a child of the world body";
                return Err(attrs.invalid(Some("type"), message));
            }
            if !existing.is_empty() {
                let message = "a free joint must be the only joint of its body";
                return Err(attrs.invalid(Some("type"), message));
            }
        }
        if let Some(&last) = existing.last() {
            if !self.joints[last].kind.is_scalar() {
                // MuJoCo takes a ball joint's axes from the body's final frame: with joints after
                // it, that convention would have to be copied exactly. Refused instead.
                let message = format!(
                    "a joint after the {} joint '{}' in the same body: a ball or free joint \
                     must be its body's last joint",
                    self.joints[last].kind.as_str(),
                    self.joints[last].name
                );
                return Err(attrs.invalid(None, message));
            }
        }
        self.bodies[body].joints.push(self.joints.len());
        self.joints.push(joint);
        Ok(())
    }

    /// Check a geom; return its mass properties when they count towards its body.
    fn geom(&self, node: Node, inherited: &str, role: GeomRole) -> Result<Option<GeomMass>> {
        let own = Attrs::new(node, &self.geom_known)?;
        let attrs = own
            .clone()
            .with_defaults(&self.class_for(&own, inherited)?.geom);
        let kind = attrs.keyword("type", &GEOM_TYPES)?.unwrap_or("sphere");
        attrs.refuse_true("shellinertia", "shell inertia is not supported")?;
        let group = attrs.int("group")?.unwrap_or(0);
        let [low, high] = self.compiler.inertia_group_range;
        let counts = role.from_geoms && (low..=high).contains(&group);
        if matches!(kind, "mesh" | "hfield" | "sdf") {
            if counts {
                let reason = format!(
                    "the inertia of {kind} geoms is not supported yet: give the body an <inertial>"
                );
                return Err(attrs.unsupported(Some("type"), reason));
            }
            return Ok(None);
        }
        if kind == "plane" && role.moving {
            let message = "a plane is only allowed in the world or in bodies welded to it";
            return Err(attrs.invalid(Some("type"), message));
        }
        if counts && (attrs.has("mesh") || attrs.has("hfield")) {
            let reason =
                "fitting a primitive geom to a mesh is not supported: give the body an <inertial>";
            return Err(attrs.unsupported(Some("mesh"), reason));
        }
        let mut size = [0.0; 3];
        let (pos, quat) = self.frame(&attrs, kind, &mut size)?;
        if !counts {
            return Ok(None);
        }
        geom_mass(&attrs, kind, size, pos, quat).map(Some)
    }

    fn site(&mut self, node: Node, body: Option<usize>, inherited: &str) -> Result<()> {
        let own = Attrs::new(node, &self.site_known)?;
        let attrs = own
            .clone()
            .with_defaults(&self.class_for(&own, inherited)?.site);
        let kind = attrs.keyword("type", &GEOM_TYPES)?.unwrap_or("sphere");
        if matches!(kind, "plane" | "hfield" | "mesh" | "sdf") {
            let message = "meshes, height fields and planes are not allowed in sites";
            return Err(attrs.invalid(Some("type"), message));
        }
        let mut size = [0.005; 3];
        let (pos, quat) = self.frame(&attrs, kind, &mut size)?;
        let name = self.claim(2, &attrs)?;
        self.sites.push(Site {
            name,
            body,
            pos,
            quat,
        });
        Ok(())
    }

    /// Size, position and orientation of a geom or site (`size` starts at the defaults).
    ///
    /// `fromto` (capsule, cylinder, ellipsoid, box) puts the centre at the midpoint and the z
    /// axis along the segment (the minimal rotation to from − to, as MuJoCo does), with half
    /// the length in size[1] — in size[2] for ellipsoids and boxes, whose size[1] becomes
    /// size[0]. It overrides any orientation and cannot be combined with a non-zero pos.
    fn frame(&self, attrs: &Attrs, kind: &str, size: &mut [f64; 3]) -> Result<(DVec3, DQuat)> {
        if let Some(given) = attrs.floats("size", Count::UpTo(3))? {
            size[..given.len()].copy_from_slice(&given);
        }
        let pos = attrs.vec3_or("pos", DVec3::ZERO)?;
        let quat = attrs.orientation(self.compiler.angles)?;
        let frame = match attrs.array::<6>("fromto")? {
            None => (pos, quat.unwrap_or(DQuat::IDENTITY)),
            Some(_) if !matches!(kind, "capsule" | "cylinder" | "ellipsoid" | "box") => {
                let message = "fromto needs a capsule, cylinder, ellipsoid or box";
                return Err(attrs.invalid(Some("fromto"), message));
            }
            Some(_) if pos != DVec3::ZERO => {
                return Err(attrs.invalid(Some("pos"), "both pos and fromto are given"))
            }
            Some([x0, y0, z0, x1, y1, z1]) => {
                // Halves first, so that huge coordinates cannot overflow.
                let (from, to) = (DVec3::new(x0, y0, z0) / 2.0, DVec3::new(x1, y1, z1) / 2.0);
                let half_vector = from - to;
                let direction = unit(half_vector)
                    .ok_or_else(|| attrs.invalid(Some("fromto"), "fromto points too close"))?;
                let half = half_vector.dot(direction);
                if matches!(kind, "ellipsoid" | "box") {
                    (size[1], size[2]) = (size[0], half);
                } else {
                    size[1] = half;
                }
                (from + to, z_to_quat(direction))
            }
        };
        let needed = match kind {
            "sphere" => 1,
            "capsule" | "cylinder" => 2,
            "ellipsoid" | "box" => 3,
            _ => 0,
        };
        if kind == "plane" && size[2] <= 0.0 {
            return Err(attrs.invalid(Some("size"), "size[2] of a plane must be positive"));
        }
        if let Some(i) = (0..needed).find(|i| size[*i] <= 0.0) {
            let message = format!("size[{i}] of a {kind} must be positive");
            return Err(attrs.invalid(Some("size"), message));
        }
        Ok(frame)
    }
}

/// The error for an element that is refused (known to MuJoCo, outside the subset) or unknown.
pub(super) fn refuse_element(node: Node, name: &str) -> ModelError {
    let line = line_of(node);
    match schema::refusal(name) {
        Some(reason) => unsupported(name, None, line, reason),
        None => invalid(name, None, line, "unknown element"),
    }
}
